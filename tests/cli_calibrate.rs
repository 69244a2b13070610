//! `magswarm calibrate` end to end: the synthetic rig's files calibrate again from the point
//! lists to the same result, and bad inputs fail with messages naming the key or line.

use crate::common::{assert_says, cli, magswarm};

use crate::common;

/// `calibrate --images IMAGES --out OUT`, which must succeed; its report.md.
fn calibrate_images(images: &std::path::Path, out: &std::path::Path) -> String {
    cli("calibrate").flag("--images", images).out(out).ok();
    std::fs::read_to_string(out.join("report.md")).unwrap()
}

/// `calibrate --synthetic --render --views 4` with `extra` flags into `dir/a`, which must
/// succeed: the folder and its images.
fn rendered_rig(dir: &std::path::Path, extra: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let a = dir.join("a");
    cli("calibrate --synthetic --render --views 4")
        .words(extra)
        .out(&a)
        .ok();
    let images = a.join("images");
    (a, images)
}

#[test]
fn synthetic_then_point_lists_give_the_same_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    cli("calibrate --synthetic --views 12 --format png,svg")
        .out(&a)
        .ok();
    for when in ["before", "after"] {
        common::assert_svg_says(
            &a.join(format!("residuals_{when}.svg")),
            &["du (px)", "dv (px)", "microscope 1", "microscope 2", when],
        );
    }
    let report = std::fs::read_to_string(a.join("report.md")).unwrap();
    assert_says(&report, &["| microscope 1 |", "cam_T_mic2"]);
    for f in [
        "calibration.toml",
        "report.json",
        "residuals_before.png",
        "residuals_after.png",
        "rig.toml",
        "observations.csv",
        "truth.toml",
        "true_poses.csv",
        "manifest.json",
    ] {
        assert!(a.join(f).exists(), "{f} missing");
    }
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("report.json")).unwrap()).unwrap();
    let (b, af) = (
        j["before_ba"]["mic1"]["mean_px"].as_f64().unwrap(),
        j["after_ba"]["mic1"]["mean_px"].as_f64().unwrap(),
    );
    assert!(af < 0.1 * b, "{b} -> {af}");
    let b2 = dir.path().join("b");
    cli("calibrate").points(&a).out(&b2).ok();
    // The same numbers, to the solver's tolerance (the rig file's quaternion is normalised on
    // reading, which changes the last bits of M_T_m).
    let read = |p: &std::path::Path| -> toml::Table {
        std::fs::read_to_string(p).unwrap().parse().unwrap()
    };
    let (ta, tb) = (
        read(&a.join("calibration.toml")),
        read(&b2.join("calibration.toml")),
    );
    for sensor in ["camera", "mic1", "mic2"] {
        for key in ["fx", "fy", "cx", "cy", "k1"] {
            let (x, y) = (
                ta[sensor][key].as_float().unwrap(),
                tb[sensor][key].as_float().unwrap(),
            );
            // k1 of a microscope is barely observable (r^2 ~ 1e-3 over its field): absolute.
            let tol = if key == "k1" {
                1e-5
            } else {
                1e-6 * x.abs().max(1.0)
            };
            assert!((x - y).abs() <= tol, "{sensor}.{key}: {x} vs {y}");
        }
    }
}

#[test]
fn bad_inputs_name_the_key_or_line() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    cli("calibrate --synthetic --views 6").out(&a).ok();
    let rig = std::fs::read_to_string(a.join("rig.toml")).unwrap();
    let bad = dir.path().join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::copy(a.join("observations.csv"), bad.join("observations.csv")).unwrap();
    let run = |rig_text: &str, fragment: &str| {
        std::fs::write(bad.join("rig.toml"), rig_text).unwrap();
        let out = dir.path().join("o");
        let err = cli("calibrate").points(&bad).out(&out).fails();
        assert!(err.contains(fragment), "message lacks `{fragment}`: {err}");
        assert!(!out.exists(), "output written despite the error");
    };
    run(
        &rig.replace("pitch = 0.02\n", "pitch = -0.02\n"),
        "pattern.big.pitch",
    );
    run(&rig.replace("cols = 9", "cols = 9.5"), "pattern.big.cols");
    run(
        &rig.replace("[pattern.link]", "[pattern.lnk]"),
        "pattern.lnk",
    );
    // A pattern description that does not match the points.
    run(
        &rig.replace("cols = 9", "cols = 8"),
        "point 48 does not exist: the camera pattern has 48 points",
    );
    std::fs::write(bad.join("rig.toml"), &rig).unwrap();
    std::fs::write(
        bad.join("observations.csv"),
        "sensor,view,point,u,v\ncamera,0,0,1.0,2.0\nmic3,0,0,1,2\n",
    )
    .unwrap();
    let o = cli("calibrate")
        .points(&bad)
        .out(dir.path().join("o").to_str().unwrap())
        .run();
    assert!(String::from_utf8_lossy(&o.stderr).contains("line 3: unknown sensor `mic3`"));
    let o = cli("calibrate")
        .points(dir.path().join("nowhere").to_str().unwrap())
        .out(dir.path().join("o").to_str().unwrap())
        .run();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("cannot read"));
}

#[test]
fn image_folders_without_images_or_rig_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("imgs");
    std::fs::create_dir_all(&empty).unwrap();
    let out = dir.path().join("o");
    let o = cli("calibrate").flag("--images", &empty).out(&out).run();
    assert!(String::from_utf8_lossy(&o.stderr).contains("rig.toml"));
    let a = dir.path().join("a");
    cli("calibrate --synthetic --views 4").out(&a).ok();
    std::fs::copy(a.join("rig.toml"), empty.join("rig.toml")).unwrap();
    let o = cli("calibrate").flag("--images", &empty).out(&out).run();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no images named <sensor>_<view>.png"));
    assert!(!out.exists());
}

/// Rendered images through the image path: detections are reported, a missing image is a
/// reported skip, and too few views left is a clear error.
#[test]
fn rendered_images_calibrate_and_missing_images_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let (a, images) = rendered_rig(dir.path(), "");
    assert_eq!(std::fs::read_dir(&images).unwrap().count(), 12);
    // From detected corners the bundle adjustment still cuts the microscopes' error by 90 %.
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("report.json")).unwrap()).unwrap();
    for m in ["mic1", "mic2"] {
        let (b, af) = (
            j["before_ba"][m]["mean_px"].as_f64().unwrap(),
            j["after_ba"][m]["mean_px"].as_f64().unwrap(),
        );
        assert!(af < 0.1 * b, "{m}: {b} -> {af}");
    }
    std::fs::copy(a.join("rig.toml"), images.join("rig.toml")).unwrap();
    std::fs::remove_file(images.join("mic2_003.png")).unwrap();
    let report = calibrate_images(&images, &dir.path().join("b"));
    assert_says(&report, &["mic2_003.png: no such image; view skipped"]);
    std::fs::remove_file(images.join("mic2_002.png")).unwrap();
    let o = cli("calibrate")
        .flag("--images", &images)
        .out(dir.path().join("c").to_str().unwrap())
        .run();
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("mic2: only 2 view(s) show the whole pattern")
    );
}

/// Calibration input the reliability issue found accepted or blamed on the wrong thing: an image
/// of another size than rig.toml declares (an error naming file and sizes), a broken image
/// (skipped and reported like a view without the pattern), a board with cols + rows even (an
/// error naming the file and key, not "0 views"), detection notes of a failed run on stderr,
/// and absurd synthetic noise (named as the cause).
#[test]
fn calibration_inputs_are_checked_and_failures_name_their_cause() {
    let dir = tempfile::tempdir().unwrap();
    let (a, images) = rendered_rig(dir.path(), "");
    std::fs::copy(a.join("rig.toml"), images.join("rig.toml")).unwrap();
    let run = |out: &str| {
        cli("calibrate")
            .flag("--images", &images)
            .out(dir.path().join(out).to_str().unwrap())
            .run()
    };
    // A broken image among the others: skipped and reported.
    let good = std::fs::read(images.join("mic1_001.png")).unwrap();
    std::fs::write(images.join("mic1_001.png"), b"not a png").unwrap();
    let o = run("broken");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = std::fs::read_to_string(dir.path().join("broken/report.md")).unwrap();
    assert_says(&report, &["mic1_001.png: cannot be read as an image"]);
    // Said on the terminal too, with the views each sensor used: view 1 is lost for mic1.
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_says(&e, &["note: ", "mic1_001.png: cannot be read as an image"]);
    let counts = "used by camera 4, mic1 3, mic2 4; by every sensor 3";
    assert!(
        e.contains(counts) && report.contains(counts),
        "{e}\n{report}"
    );
    // An image of another size: an error naming the file, its size and the declared one.
    let img = image::load_from_memory(&good).unwrap();
    let small = img.resize_exact(
        img.width() / 2,
        img.height() / 2,
        image::imageops::FilterType::Triangle,
    );
    small.save(images.join("mic1_001.png")).unwrap();
    let o = run("resized");
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_says(&e, &["mic1_001.png", "rig.toml declares"]);
    std::fs::write(images.join("mic1_001.png"), &good).unwrap();
    // A failed run prints its detection notes (report.md is not written).
    for v in 1..4 {
        std::fs::remove_file(images.join(format!("mic2_{v:03}.png"))).unwrap();
    }
    let o = run("failed");
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_says(&e, &["note: ", "mic2_001.png: no such image"]);
    // A board that detection cannot orient.
    let rig = std::fs::read_to_string(images.join("rig.toml")).unwrap();
    let even = rig.replacen("cols = 9", "cols = 8", 1);
    assert_ne!(even, rig, "rig.toml has no `cols = 9`: {rig}");
    std::fs::write(images.join("rig.toml"), even).unwrap();
    let o = run("even");
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_says(&e, &["rig.toml", "cols + rows"]);
    // A key error in rig.toml names the file.
    std::fs::write(
        images.join("rig.toml"),
        rig.replacen("cols = 9", "cols = -9", 1),
    )
    .unwrap();
    let o = run("badkey");
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success() && e.contains("rig.toml"), "{e}");
    // Absurd synthetic noise is named as the cause.
    let o = cli("calibrate --synthetic --noise-px 100")
        .out(dir.path().join("noisy").to_str().unwrap())
        .run();
    if !o.status.success() {
        let e = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_says(&e, &["--noise-px 100"]);
    }
}

/// The corner refiners from the command line: the model's corners.csv (a 1-sigma per corner)
/// and a weighted adjustment with its precision in the report and calibration.toml; the
/// gradient refiner unweighted; a JPEG named .png reported as such and its view skipped; a
/// bad method or render setting an error naming the flag, with no output folder.
#[test]
fn corner_methods_precision_and_image_formats() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let run = |extra: &[&str], out: &std::path::Path| {
        let mut args = vec![
            "calibrate",
            "--synthetic",
            "--render",
            "--views",
            "4",
            "--out",
        ];
        args.push(out.to_str().unwrap());
        args.extend_from_slice(extra);
        magswarm(&args)
    };
    let o = run(&[], &a);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(a.join("corners.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 4 * (54 + 42 + 42));
    for r in &rows {
        let sigma: f64 = r.split(',').nth(5).unwrap().parse().unwrap();
        assert!(sigma > 0.0 && sigma < 0.05, "{r}");
    }
    let report = std::fs::read_to_string(a.join("report.md")).unwrap();
    assert_says(&report, &["Each point weighted by its corner's covariance"]);
    let cal = std::fs::read_to_string(a.join("calibration.toml")).unwrap();
    assert_says(&cal, &["[uncertainty.cam_T_mic1]"]);
    let g = dir.path().join("g");
    let o = run(&["--corners", "gradient"], &g);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        !g.join("corners.csv").exists()
            || std::fs::read_to_string(g.join("corners.csv"))
                .unwrap()
                .contains(",,,,")
    );
    assert!(std::fs::read_to_string(g.join("report.md"))
        .unwrap()
        .contains("Points unweighted"));
    for (flag, value, says) in [
        ("--corners", "subpix", "unknown corner method 'subpix'"),
        ("--render-blur", "=-1", "--render-blur must be from 0 to 50"),
        (
            "--render-noise",
            "nan",
            "--render-noise must be from 0 to 50",
        ),
        (
            "--render-defocus",
            "=-1",
            "--render-defocus must be from 0 to 50",
        ),
    ] {
        let out = dir.path().join(format!("bad{flag}"));
        let o = if let Some(v) = value.strip_prefix('=') {
            run(&[&format!("{flag}={v}")], &out)
        } else {
            run(&[flag, value], &out)
        };
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{flag} {value}: {err}");
        assert!(!out.exists(), "{flag}: an output folder on error");
    }
    // A JPEG with a .png name: a lost view, said as such.
    let images = a.join("images");
    std::fs::copy(a.join("rig.toml"), images.join("rig.toml")).unwrap();
    // The start of a JFIF file.
    let mut jfif = vec![0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x10];
    jfif.extend_from_slice(b"JFIF\0");
    std::fs::write(images.join("mic1_001.png"), jfif).unwrap();
    let report = calibrate_images(&images, &dir.path().join("b"));
    assert_says(
        &report,
        &["mic1_001.png: cannot be read as an image (a JPEG file named .png"],
    );
}

/// Views rendered as JPEG (`--render-jpeg`) are written as `.jpg`, and a folder of them
/// calibrates from the same decoded pixels to the same corners; a quality outside 1-100 is
/// refused naming the flag, with no output folder.
#[test]
fn jpeg_views_are_written_read_and_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let (a, images) = rendered_rig(dir.path(), "--render-jpeg 90");
    let names: Vec<String> = std::fs::read_dir(&images)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 12, "{names:?}");
    assert!(names.iter().all(|n| n.ends_with(".jpg")), "{names:?}");
    let report = std::fs::read_to_string(a.join("report.md")).unwrap();
    assert_says(&report, &["saved as JPEG of quality 90"]);
    std::fs::copy(a.join("rig.toml"), images.join("rig.toml")).unwrap();
    let b = dir.path().join("b");
    let report = calibrate_images(&images, &b);
    assert_says(&report, &["Views: 4 (used by camera 4, mic1 4, mic2 4"]);
    assert_eq!(
        std::fs::read_to_string(a.join("observations.csv")).unwrap(),
        std::fs::read_to_string(b.join("observations.csv")).unwrap(),
        "the folder's JPEGs gave other corners than the rendered ones"
    );
    for q in ["0", "101"] {
        let out = dir.path().join(format!("q{q}"));
        let err = cli("calibrate --synthetic --render --views 3 --render-jpeg")
            .arg(q)
            .out(&out)
            .fails();
        assert_says(&err, &["--render-jpeg is a JPEG quality from 1 to 100"]);
        assert!(!out.exists());
    }
}
