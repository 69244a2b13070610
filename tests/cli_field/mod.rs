//! `magswarm field` end to end: the EXR holds exactly the computed samples (read back with the
//! exr crate), the PNG is deterministic, and bad requests fail with clear errors and no files.

use crate::common;
use crate::common::{cli, magswarm};

use std::path::Path;
use std::process::Command;

use exr::prelude::*;
use magswarm::analysis::Plane;
use magswarm::grid::{bench_plane, PlaneGrid};
use magswarm::scene::Scene;

fn channel<'a>(layer: &'a Layer<AnyChannels<FlatSamples>>, name: &str) -> &'a [f32] {
    let c = layer
        .channel_data
        .list
        .iter()
        .find(|c| c.name == *name)
        .unwrap_or_else(|| panic!("no channel {name}"));
    match &c.sample_data {
        FlatSamples::F32(v) => v,
        _ => panic!("{name} is not f32"),
    }
}

/// B's channel suffixes, and the Jacobian's.
const AXES_B: [&str; 3] = ["x", "y", "z"];
const AXES_J: [&str; 9] = ["xx", "xy", "xz", "yx", "yy", "yz", "zx", "zy", "zz"];

/// The Euclidean distance between two maps' vectors `prefix.{axes}` at pixel `i`.
fn channel_distance(
    a: &Layer<AnyChannels<FlatSamples>>,
    b: &Layer<AnyChannels<FlatSamples>>,
    prefix: &str,
    axes: &[&str],
    i: usize,
) -> f64 {
    let squares = axes.iter().map(|ax| {
        let n = format!("{prefix}.{ax}");
        (channel(a, &n)[i] as f64 - channel(b, &n)[i] as f64).powi(2)
    });
    squares.sum::<f64>().sqrt()
}

#[test]
fn exr_holds_the_cpu_samples_and_png_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("map");
    let args = [
        "field",
        "--backend",
        "cpu",
        "--resolution",
        "40x30",
        "--quantities",
        "b,jacobian,grad,force",
        "--format",
        "png,svg",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = magswarm(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let png1 = std::fs::read(out.join("bmag.png")).unwrap();
    // The default scene's point (5.90 cm up) is in the view, and marked.
    common::assert_svg_says(
        &out.join("bmag.svg"),
        &[
            "x (cm)",
            "z (cm)",
            "|B| (mT)",
            "direction of B in the plane",
            "convergence point (max of |B| in the plane), 0.2",
        ],
    );
    let manifest = common::read_manifest(&out);
    assert_eq!(manifest["backend"], "cpu");
    assert_eq!(manifest["precision"], "f64");
    assert!(manifest["timings_s"]["total"].as_f64().unwrap() > 0.0);
    let image = read_all_flat_layers_from_file(out.join("field.exr")).unwrap();
    let layer = &image.layer_data[0];
    assert_eq!(layer.size, Vec2(40, 30));
    let attrs = &layer.attributes.other;
    let text = |k: &str| match attrs.get(&Text::from(k)) {
        Some(AttributeValue::Text(t)) => t.to_string(),
        other => panic!("attribute {k}: {other:?}"),
    };
    assert!(text("units").contains("Bmag: T") && text("units").contains("F.x: N"));
    assert!(text("u_range_m").starts_with("-3e-2"));
    // The grid of `magswarm field` without --plane, --u-range, --v-range.
    let grid = bench_plane(40, 30);
    let a = Scene::default_scene().actuator;
    let (bx, jxy, bmag) = (
        channel(layer, "B.x"),
        channel(layer, "J.xy"),
        channel(layer, "Bmag"),
    );
    for y in 0..30 {
        for x in 0..40 {
            let f = a.field(grid.point(x, 29 - y));
            let k = y * 40 + x;
            assert_eq!(bx[k], f.b.x as f32, "B.x at pixel ({x}, {y})");
            assert_eq!(jxy[k], f.jacobian_rows()[0][1] as f32);
            assert_eq!(bmag[k], f.magnitude() as f32);
        }
    }
    // Same inputs, same PNG bytes.
    let o = magswarm(&args);
    assert!(o.status.success());
    assert_eq!(std::fs::read(out.join("bmag.png")).unwrap(), png1);
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 4, "stray files: {names:?}");
}

fn fails_with(args: &[&str], fragment: &str, out: &Path) {
    let o = magswarm(args);
    assert!(!o.status.success(), "{args:?} should fail");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(fragment),
        "{args:?}: message lacks `{fragment}`: {err}"
    );
    let files: Vec<_> = std::fs::read_dir(out)
        .map(|d| d.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default();
    assert!(files.is_empty(), "partial files left: {files:?}");
}

#[test]
fn bad_requests_fail_clearly_and_leave_no_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = out.to_str().unwrap();
    fails_with(
        &["field", "--resolution", "0x10", "--out", o],
        "--resolution",
        &out,
    );
    fails_with(
        &["field", "--resolution=-4x10", "--out", o],
        "--resolution",
        &out,
    );
    fails_with(
        &["field", "--u-range", "0.02,-0.02", "--out", o],
        "--u-range",
        &out,
    );
    fails_with(
        &["field", "--v-range", "0.05,0.05", "--out", o],
        "--v-range",
        &out,
    );
    fails_with(
        &[
            "field", "--origin", "0,0,0", "--u-axis", "1,0,0", "--v-axis", "2,0,0", "--out", o,
        ],
        "not parallel",
        &out,
    );
    fails_with(
        &["field", "--quantities", "b,flux", "--out", o],
        "flux",
        &out,
    );
    let blocked = dir.path().join("file");
    std::fs::write(&blocked, "x").unwrap();
    let o2 = cli("field --backend cpu --resolution 4x4")
        .out(blocked.join("sub").to_str().unwrap())
        .run();
    assert!(!o2.status.success());
    assert!(String::from_utf8_lossy(&o2.stderr).contains("cannot create the output folder"));
}

#[test]
fn no_adapter_with_backend_gpu_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args([
            "field",
            "--backend",
            "gpu",
            "--resolution",
            "4x4",
            "--out",
            out.to_str().unwrap(),
        ])
        .env("WGPU_ADAPTER_NAME", "no-such-adapter-anywhere")
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("matches no adapter"));
    assert!(!out.exists() || std::fs::read_dir(&out).unwrap().count() == 0);
}

#[test]
fn demo_writes_the_paper_figures_deterministically() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let run = || {
        cli("demo --backend cpu --format png,svg").out(&out).ok();
    };
    run();
    let names = [
        "fig2a_system1.png",
        "fig2b_system2.png",
        "fig2c_actuator.png",
        "fig2d_convergence_zoom.png",
        "fig3_system_vectors.png",
        "fig4_force.png",
    ];
    for n in names {
        let texts = common::svg_texts(&out.join(n.replace(".png", ".svg"))).len();
        assert!(texts > 10, "{n}: {texts} text elements");
    }
    let first: Vec<Vec<u8>> = names
        .iter()
        .map(|n| std::fs::read(out.join(n)).unwrap())
        .collect();
    for (n, bytes) in names.iter().zip(&first) {
        let img = image::load_from_memory(bytes).unwrap_or_else(|e| panic!("{n}: {e}"));
        assert!(
            img.width() > 400 && img.height() > 300,
            "{n} is {}x{}",
            img.width(),
            img.height()
        );
    }
    let manifest = common::read_manifest(&out);
    let cp = manifest["convergence_point_m"].as_array().unwrap();
    assert!((cp[2].as_f64().unwrap() - 0.05902).abs() < 5e-5);
    run();
    for (n, bytes) in names.iter().zip(&first) {
        assert_eq!(
            &std::fs::read(out.join(n)).unwrap(),
            bytes,
            "{n} changed between identical runs"
        );
    }
}

#[test]
fn demo_scenes_on_disk_are_the_embedded_ones() {
    for (file, _) in [
        ("fig2a_system1.toml", 2),
        ("fig2b_system2.toml", 2),
        ("paper_actuator.toml", 4),
    ] {
        let path = format!("{}/scenes/{file}", env!("CARGO_MANIFEST_DIR"));
        let s = Scene::from_path(Path::new(&path)).unwrap();
        assert!(s.warnings.is_empty());
    }
    // Systems 1 and 2 together are the full actuator.
    let dir = env!("CARGO_MANIFEST_DIR");
    let a = Scene::from_path(Path::new(&format!("{dir}/scenes/fig2a_system1.toml")))
        .unwrap()
        .actuator;
    let b = Scene::from_path(Path::new(&format!("{dir}/scenes/fig2b_system2.toml")))
        .unwrap()
        .actuator;
    // The paper's actuator (demo's Fig. 2(c)), not the optimised default.
    let full = Scene::paper_scene().actuator;
    let mut both = a.magnets.clone();
    both.extend(b.magnets);
    assert_eq!(both, full.magnets);
}

mod box_maps;
mod gpu_maps;
mod options;
