//! `magswarm calibrate` with a distortion model chosen in the rig file (`distortion = [...]`
//! of a sensor, docs/vision.md "Distortion models"): the terms travel from the synthetic
//! rig's truth into `rig.toml` and `calibration.toml`, a calibration from the point lists
//! estimates the same terms, and bad lists and folding truths are refused naming the key.

use crate::common::assert_says;
use crate::common::cli;

fn paper_rig() -> String {
    std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/vision_paper_rig.toml"),
    )
    .unwrap()
}

/// The paper rig with the camera's true k3 set to `k3` and `extra` lines after it.
fn camera_with(k3: f64, extra: &str) -> String {
    let rig = paper_rig();
    let old = "p2 = -0.0002\nk3 = 0.0\n";
    assert!(rig.contains(old), "the paper rig's camera changed");
    rig.replacen(old, &format!("p2 = -0.0002\nk3 = {k3:?}\n{extra}"), 1)
}

fn table(p: &std::path::Path) -> toml::Table {
    std::fs::read_to_string(p).unwrap().parse().unwrap()
}

/// `calibrate --synthetic --noise-px 0` of the rig `text`, written to `dir/name.toml`, into
/// `dir/name`; its calibration.toml.
fn calibrate_noise_free(dir: &std::path::Path, name: &str, text: &str) -> toml::Table {
    let spec = dir.join(format!("{name}.toml"));
    std::fs::write(&spec, text).unwrap();
    let out = dir.join(name);
    cli("calibrate --synthetic --noise-px 0")
        .flag("--spec", &spec)
        .out(&out)
        .ok();
    table(&out.join("calibration.toml"))
}

fn camera_map_error(dir: &std::path::Path) -> f64 {
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("report.json")).unwrap()).unwrap();
    j["errors_vs_truth"]["sensors"]["camera"]["map_max_px"]
        .as_f64()
        .unwrap()
}

/// Noise-free points of a camera with k3 = 0.02: with k3 among the terms the truth is
/// recovered (k3 to 1e-6, the camera's map to 1e-4 px); with the default four terms k3 is held
/// at zero and the map is off by more than 0.1 px somewhere (measured 0.42 px). The point lists
/// of the first run calibrate again with the same terms, read from its rig.toml.
#[test]
fn the_rig_file_chooses_the_terms_each_sensor_estimates() {
    let dir = tempfile::tempdir().unwrap();
    let terms = "distortion = [\"k1\", \"k2\", \"p1\", \"p2\", \"k3\"]\n";
    let cal = calibrate_noise_free(dir.path(), "a", &camera_with(0.02, terms));
    let a = dir.path().join("a");
    let names = |t: &toml::Table, s: &str| -> Vec<String> {
        t[s]["distortion"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(names(&cal, "camera"), ["k1", "k2", "p1", "p2", "k3"]);
    assert_eq!(names(&cal, "mic1"), ["k1"]);
    let k3 = cal["camera"]["k3"].as_float().unwrap();
    assert!((k3 - 0.02).abs() < 1e-6, "k3 = {k3}");
    let exact = camera_map_error(&a);
    assert!(exact < 1e-4, "{exact} px");
    let rig = std::fs::read_to_string(a.join("rig.toml")).unwrap();
    assert_says(&rig, &["camera = { width = 1280, height = 1024, distortion = [\"k1\", \"k2\", \"p1\", \"p2\", \"k3\"] }"]);
    let b = dir.path().join("b");
    cli("calibrate").points(&a).out(&b).ok();
    let again = table(&b.join("calibration.toml"));
    assert_eq!(names(&again, "camera"), names(&cal, "camera"));
    let k3b = again["camera"]["k3"].as_float().unwrap();
    assert!((k3b - k3).abs() < 1e-6, "{k3b} against {k3}");

    let held = calibrate_noise_free(dir.path(), "c", &camera_with(0.02, ""));
    let c = dir.path().join("c");
    assert_eq!(names(&held, "camera"), ["k1", "k2", "p1", "p2"]);
    assert_eq!(held["camera"]["k3"].as_float(), Some(0.0));
    let off = camera_map_error(&c);
    assert!(off > 0.1, "{off} px");
}

/// Each a clear error naming the key, and no output folder.
#[test]
fn bad_term_lists_and_folding_truths_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("bad.toml");
    let out = dir.path().join("o");
    let refused = |text: String, fragments: &[&str]| {
        std::fs::write(&spec, text).unwrap();
        let err = cli("calibrate --synthetic --noise-px 0")
            .flag("--spec", &spec)
            .out(&out)
            .fails();
        for f in fragments {
            assert!(err.contains(f), "message lacks `{f}`: {err}");
        }
        assert!(!out.exists(), "output written despite the error");
    };
    refused(
        camera_with(0.0, "distortion = [\"k1\", \"k7\"]\n"),
        &[
            "camera.distortion",
            "`k7` is not a distortion term",
            "k4, k5, k6",
        ],
    );
    refused(
        camera_with(0.0, "distortion = [\"k1\", \"k1\"]\n"),
        &["camera.distortion", "`k1` is named twice"],
    );
    refused(
        camera_with(0.0, "distortion = \"k1\"\n"),
        &["camera.distortion", "an array of strings"],
    );
    refused(
        camera_with(0.0, "distortion = [\"k1\", 2]\n"),
        &["camera.distortion[1]", "a string"],
    );
    // r (1 - 3 r^2) peaks at r = 1/3, inside the image (its corner is at 0.55).
    refused(
        paper_rig().replacen("k1 = -0.12", "k1 = -3.0", 1),
        &["camera.k1", "folds over at 0.33"],
    );
    // rig.toml's sensor line is checked as well.
    let a = dir.path().join("a");
    cli("calibrate --synthetic --views 4").out(&a).ok();
    let rig = std::fs::read_to_string(a.join("rig.toml")).unwrap();
    std::fs::write(
        a.join("rig.toml"),
        rig.replace("distortion = [\"k1\"] }", "distortion = [\"p3\"] }"),
    )
    .unwrap();
    let err = cli("calibrate").points(&a).out(&out).fails();
    assert_says(
        &err,
        &["sensors.mic1.distortion", "`p3` is not a distortion term"],
    );
    assert!(!out.exists());
}

/// A rig whose microscope looks 10 cm beside the small grid: no view of it shows the pattern,
/// which is an error naming the sensor, with or without rendered images, and nothing is
/// written (never a calibration guessed from the other sensors).
#[test]
fn a_sensor_that_cannot_see_its_grid_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    let rig = paper_rig();
    let old = "[frames.cam_T_mic1]\nposition = [0.09";
    assert!(rig.contains(old), "the paper rig's cam_T_mic1 changed");
    let spec = d.path().join("away.toml");
    let away = rig.replacen(old, "[frames.cam_T_mic1]\nposition = [0.19", 1);
    std::fs::write(&spec, away).unwrap();
    for render in ["", "--render"] {
        let out = d.path().join(format!("o{render}"));
        let line = cli("calibrate --synthetic --views 4").words(render);
        let e = line.flag("--spec", &spec).out(&out).fails();
        let said = e.contains("mic1: only 0 view(s) show the whole pattern");
        assert!(said, "{render}: {e}");
        assert!(!out.exists(), "{render}: an output folder was written");
    }
}

/// A 1 x 1 image: beside a rig declaring 1280 x 1024 an error naming the file and both sizes;
/// a rig declaring 1 x 1 is refused naming the key. No output folder either way.
#[test]
fn a_one_pixel_image_is_an_error_naming_its_size() {
    let d = tempfile::tempdir().unwrap();
    let a = d.path().join("a");
    cli("calibrate --synthetic --views 4").out(&a).ok();
    let images = d.path().join("images");
    std::fs::create_dir_all(&images).unwrap();
    let pixel = image::GrayImage::from_pixel(1, 1, image::Luma([128u8]));
    pixel.save(images.join("camera_000.png")).unwrap();
    let rig = std::fs::read_to_string(a.join("rig.toml")).unwrap();
    std::fs::write(images.join("rig.toml"), &rig).unwrap();
    let out = d.path().join("o");
    let fails = || {
        let line = cli("calibrate").flag("--images", &images);
        line.out(&out).fails()
    };
    let e = fails();
    let sizes = e.contains("1 x 1 px") && e.contains("1280 x 1024");
    assert!(e.contains("camera_000.png") && sizes, "{e}");
    let one = "camera = { width = 1, height = 1";
    let declared = rig.replacen("camera = { width = 1280, height = 1024", one, 1);
    assert!(declared.contains(one), "rig.toml's [sensors] line changed");
    std::fs::write(images.join("rig.toml"), declared).unwrap();
    let e = fails();
    let named = e.contains("sensors.camera.width") && e.contains("is 1");
    assert!(named, "{e}");
    assert!(!out.exists());
}
