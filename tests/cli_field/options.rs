//! bench field on boxes and its breakdown; EXR compressions, zip levels and figure formats.

use super::*;
use crate::common::assert_says;

/// `bench field --box`: the points of `field --box` with the same flags (the grid and count in
/// the JSON; that they are the map's points in its order is
/// `engine::bench::tests::a_box_is_timed_in_chunks_of_its_own_points`), on the CPU and, where
/// there is one, the GPU. A plane's resolution with `--box`, a box side of 0 or -3 samples, and
/// `--breakdown` with `--box` are refused naming the flags.
#[test]
fn bench_field_box_times_the_box_map_s_points() {
    let mut backends = vec!["cpu"];
    if common::gpu("cli_bench_field_box").is_some() {
        backends.push("gpu");
    }
    let bench = |extra: &[&str]| {
        let mut args = vec!["bench", "field", "--box=-0.02,0.02,-0.015,0.015,0.03,0.07"];
        args.extend_from_slice(extra);
        magswarm(&args)
    };
    for backend in backends {
        let o = bench(&[
            "--backend",
            backend,
            "--resolution",
            "40x30x5",
            "--min-time",
            "0",
            "--json",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["grid"], "box", "{v}");
        assert_eq!(v["points"], 6000, "{v}");
        assert_eq!(v["resolution"], serde_json::json!([40, 30, 5]), "{v}");
        assert_eq!(
            v["box_m"],
            serde_json::json!([-0.02, 0.02, -0.015, 0.015, 0.03, 0.07])
        );
        assert!(v["runs"].as_u64().unwrap() >= 1 && v["median_seconds"].as_f64().unwrap() > 0.0);
    }
    let o = bench(&[
        "--backend",
        "cpu",
        "--resolution",
        "40x30",
        "--min-time",
        "0",
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_says(&err, &["NXxNYxNZ", "40x30"]);
    for (res, says) in [("40x30x0", "NZ must be 1 to 65536"), ("40x-3x5", "NY `-3`")] {
        let o = bench(&["--backend", "cpu", "--resolution", res, "--min-time", "0"]);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_says(&err, &[says, res]);
    }
    let o = bench(&["--resolution", "40x30x5", "--min-time", "0", "--breakdown"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_says(&err, &["--breakdown", "--box"]);
}

/// `bench field --breakdown`: one more run timed stage by stage and kernel by kernel. The
/// kernels' seconds add up to the device's, the stages to the total, and the work items
/// account for the plan: every group of 64 points once per magnet in the field and node
/// kernels, and at most once in the one interpolation of the summed nodes (used on the paper
/// actuator's plane, whose rows far from a magnet are interpolated). The CPU backend, which has
/// no stages, is refused naming the flag.
#[test]
fn bench_field_breakdown_accounts_for_the_plan() {
    if common::gpu("cli_bench_field_breakdown").is_none() {
        return;
    }
    let scene = format!("{}/scenes/paper_actuator.toml", env!("CARGO_MANIFEST_DIR"));
    let o = cli("bench field --backend gpu")
        .scene(&scene)
        .words("--resolution 256x64 --min-time 0 --breakdown --json")
        .ok();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let b = &v["breakdown"];
    let secs = |k: &str| b[k].as_f64().unwrap();
    let kernels = b["kernels"].as_array().unwrap();
    let device: f64 = kernels.iter().map(|k| k["seconds"].as_f64().unwrap()).sum();
    assert!(
        (device - secs("device_seconds")).abs() <= 1e-9 * device.max(1.0),
        "{b}"
    );
    let stages: f64 = ["upload", "plan", "encode", "device", "readback"]
        .iter()
        .map(|s| secs(&format!("{s}_seconds")))
        .sum();
    assert!((stages - secs("total_seconds")).abs() <= 1e-9, "{b}");
    let groups = 256 * 64 / 64;
    let items = |interp: bool| -> u64 {
        kernels
            .iter()
            .filter(|k| {
                let name = k["kernel"].as_str().unwrap();
                name.starts_with("row interpolation") == interp
            })
            .map(|k| k["items"].as_u64().unwrap())
            .sum()
    };
    assert_eq!(items(false), 4 * groups, "{b}");
    let interpolated = items(true);
    assert!(interpolated > 0 && interpolated <= groups, "{b}");
    // Every kernel's pipeline was compiled by the bench's own pipeline object (its warm-up),
    // and the compile took time on its thread.
    for k in kernels {
        let c = k["compile_seconds"].as_f64();
        assert!(c.is_some_and(|c| c > 0.0), "{k}");
    }
    let err = cli("bench field --backend cpu --resolution 64x64 --min-time 0 --breakdown").fails();
    assert_says(&err, &["--breakdown", "--backend gpu"]);
}

/// `--exr-compression`: every choice (zip at its default level 0, magswarm's coder of repeated
/// channel lines, and at deflate's 1 and 9) writes a map whose channels read back equal to
/// those of the uncompressed one (all are lossless), the manifest names it (and the level of
/// zip and zips) and says where the time went, zip is smaller than none (level 0 by at least
/// what the three Jacobian channels of 13 that repeat others are worth, less a twentieth; that
/// level 0 matches such channels is checked by `output::exr_map`'s
/// `level_0_stores_repeated_channels_as_matches`), and level 9 no larger than level 1.
#[test]
fn every_exr_compression_reads_back_the_same_map() {
    let dir = tempfile::tempdir().unwrap();
    let run = |c: &str, level: Option<&str>| {
        let out = dir.path().join(format!("{c}{}", level.unwrap_or("")));
        let mut line = cli("field --backend cpu --resolution 64x48 --quantities b,jacobian")
            .flag("--exr-compression", c)
            .out(&out);
        if let Some(level) = level {
            line = line.flag("--exr-zip-level", level);
        }
        line.ok();
        let manifest = common::read_manifest(&out);
        assert_eq!(manifest["exr_compression"], c);
        let expect_level = match (c, level) {
            ("zip" | "zips", Some(l)) => serde_json::json!(l.parse::<u8>().unwrap()),
            ("zip" | "zips", None) => serde_json::json!(0),
            _ => serde_json::Value::Null,
        };
        assert_eq!(manifest["exr_zip_level"], expect_level, "{c}");
        for k in [
            "open_device",
            "compile_pipelines",
            "evaluate",
            "pack_channels",
            "waiting_for_compression_and_disk",
        ] {
            assert!(
                manifest["timings_s"][k].as_f64().unwrap() >= 0.0,
                "{c}: {k}"
            );
        }
        out.join("field.exr")
    };
    let plain = run("none", None);
    let reference = read_all_flat_layers_from_file(&plain).unwrap();
    let size = |p: &Path| std::fs::metadata(p).unwrap().len();
    let mut zip_sizes = Vec::new();
    for (c, level) in [
        ("rle", None),
        ("zips", None),
        ("zip", None),
        ("zip", Some("1")),
        ("zip", Some("9")),
        ("zips", Some("4")),
        ("piz", None),
    ] {
        let p = run(c, level);
        let image = read_all_flat_layers_from_file(&p).unwrap();
        for name in ["B.x", "B.z", "Bmag", "J.xx", "J.yz"] {
            let (a, b) = (
                channel(&image.layer_data[0], name),
                channel(&reference.layer_data[0], name),
            );
            assert!(
                a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "{c}: {name}"
            );
        }
        if c == "zip" {
            assert!(
                size(&p) < size(&plain),
                "zip {} vs none {}",
                size(&p),
                size(&plain)
            );
            zip_sizes.push(size(&p));
        }
    }
    assert!(
        zip_sizes[2] <= zip_sizes[1],
        "zip level 9 vs 1: {zip_sizes:?}"
    );
    let saved = 1.0 - zip_sizes[0] as f64 / size(&plain) as f64;
    assert!(
        saved >= 3.0 / 13.0 - 0.05,
        "zip level 0 saved {saved:.3} of none's {} bytes",
        size(&plain)
    );
}

/// A deflate level is refused where it cannot apply or is out of range, naming the flag,
/// and nothing is written.
#[test]
fn a_zip_level_without_zip_or_out_of_range_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    for (i, extra) in [
        &["--exr-compression", "piz", "--exr-zip-level", "9"][..],
        &["--exr-compression", "none", "--exr-zip-level", "1"][..],
        &["--exr-zip-level=-1"][..],
        &["--exr-zip-level", "10"][..],
    ]
    .iter()
    .enumerate()
    {
        let out = dir.path().join(format!("f{i}"));
        let mut args = vec![
            "field",
            "--backend",
            "cpu",
            "--resolution",
            "16x16",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra.iter());
        let o = magswarm(&args);
        assert!(!o.status.success(), "{extra:?} accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("--exr-zip-level"), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?} wrote {}", out.display());
    }
}

#[test]
fn a_bad_figure_format_names_the_flag_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f");
    let err = cli("field --format png,jpg --backend cpu")
        .out(&out)
        .fails();
    assert_says(&err, &["--format", "\"jpg\""]);
    assert!(!out.exists());
}
