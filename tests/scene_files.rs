//! Scene parsing: the default scene, and one test per kind of bad input, each checking that
//! the message names the key path (and the value) that the user must change.

use crate::common::assert_says;
use glam::{DQuat, DVec3};
use magswarm::scene::{Scene, SceneError, DEFAULT_SCENE_TOML};

const MAGNET: &str = r#"
[[actuator.magnet]]
dimension = [0.02, 0.02, 0.01]
polarization = [0.0, 0.0, 1.3]
position = [0.0179, 0.0, 0.0]
orientation = { axis = [0.0, 1.0, 0.0], angle_deg = -74.8 }
"#;

fn parse(text: &str) -> Result<Scene, SceneError> {
    Scene::from_toml_str(text, "test.toml")
}

/// Parses `text`, expects an error at `key`, and checks that the message contains every
/// fragment in `mentions`.
fn expect_error(text: &str, key: &str, mentions: &[&str]) {
    let err = parse(text).expect_err("scene should be rejected");
    let msg = err.to_string();
    assert_eq!(err.key(), Some(key), "wrong key in: {msg}");
    assert!(msg.contains(key), "message does not name `{key}`: {msg}");
    for m in mentions {
        assert!(msg.contains(m), "message does not mention `{m}`: {msg}");
    }
}

/// `expect_error` for each edit of the one-magnet scene: (old text, new text, the key the
/// error must name, what it must mention).
fn expect_edit_errors(edits: &[(&str, &str, &str, &[&str])]) {
    for (old, new, key, mentions) in edits {
        assert!(MAGNET.contains(old), "no `{old}` in the scene to edit");
        expect_error(&MAGNET.replace(old, new), key, mentions);
    }
}

#[test]
fn paper_scene_is_the_design_actuator() {
    let s = Scene::paper_scene();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    assert_eq!(s.actuator.magnets.len(), 4);
    let m = &s.actuator.magnets[0];
    assert_eq!(m.dimension, DVec3::new(0.02, 0.02, 0.01));
    assert_eq!(m.position, DVec3::new(0.0179, 0.0, 0.0));
    let expected = DQuat::from_axis_angle(DVec3::Y, (-74.8f64).to_radians());
    assert!(m.orientation.abs_diff_eq(expected, 1e-15));
    // Systems 1 and 2 are mirror images across the yz-plane.
    let (r, l) = (&s.actuator.magnets[2], &s.actuator.magnets[3]);
    assert_eq!(r.position.x, -l.position.x);
    assert_eq!(r.polarization.z, -l.polarization.z);
    // The file on disk is the embedded text.
    let disk = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/paper_actuator.toml"
    ))
    .unwrap();
    assert_eq!(disk, magswarm::scene::PAPER_SCENE_TOML);
}

/// The default scene is the optimised actuator: the file on disk, without warnings, its two
/// systems mirror images across the yz-plane, its robots and workspace the paper scene's.
#[test]
fn default_scene_is_the_optimised_actuator() {
    let s = Scene::default_scene();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    let disk = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/optimized_actuator.toml"
    ))
    .unwrap();
    assert_eq!(disk, DEFAULT_SCENE_TOML);
    for (r, l) in [(0, 1), (2, 3)] {
        let (r, l) = (&s.actuator.magnets[r], &s.actuator.magnets[l]);
        assert_eq!(r.position.x, -l.position.x);
        assert_eq!(r.position.z, l.position.z);
        assert_eq!(r.polarization.z, -l.polarization.z);
    }
    let paper = Scene::paper_scene();
    assert_eq!(s.swarm, paper.swarm);
}

#[test]
fn quaternion_and_axis_angle_agree() {
    let q = DQuat::from_axis_angle(DVec3::Y, (-74.8f64).to_radians());
    let text = format!(
        "[[actuator.magnet]]\ndimension = [0.02, 0.02, 0.01]\npolarization = [0, 0, 1.3]\norientation = {{ quaternion = [{}, {}, {}, {}] }}\n",
        q.x, q.y, q.z, q.w
    );
    let a = parse(&text).unwrap();
    let b = parse(MAGNET).unwrap();
    assert!(a.actuator.magnets[0]
        .orientation
        .abs_diff_eq(b.actuator.magnets[0].orientation, 1e-15));
    assert_eq!(
        a.actuator.magnets[0].position,
        DVec3::ZERO,
        "position defaults to the origin"
    );
}

#[test]
fn non_unit_quaternion_is_normalised_with_a_warning() {
    let s = parse("[[actuator.magnet]]\ndimension = [1, 1, 1]\npolarization = [0, 0, 1]\norientation = { quaternion = [0, 0, 0, 2] }\n").unwrap();
    assert_eq!(s.actuator.magnets[0].orientation, DQuat::IDENTITY);
    assert!(s
        .warnings
        .iter()
        .any(|w| w.contains("actuator.magnet[0].orientation.quaternion")));
}

#[test]
fn overlapping_magnets_warn_but_load() {
    let text = format!("{MAGNET}{MAGNET}");
    let s = parse(&text).unwrap();
    assert_eq!(s.warnings.len(), 1);
    assert!(
        s.warnings[0].contains("actuator.magnet[0]")
            && s.warnings[0].contains("actuator.magnet[1]")
    );
    // Touching faces are not an overlap.
    let touching = "[[actuator.magnet]]\ndimension = [0.01, 0.01, 0.01]\npolarization = [0, 0, 1]\n[[actuator.magnet]]\ndimension = [0.01, 0.01, 0.01]\npolarization = [0, 0, 1]\nposition = [0.01, 0, 0]\n";
    assert!(parse(touching).unwrap().warnings.is_empty());
}

#[test]
fn unknown_keys_are_rejected() {
    expect_error(
        &format!("{MAGNET}colour = \"red\"\n"),
        "actuator.magnet[0].colour",
        &["unknown key", "dimension"],
    );
    expect_error(
        &format!("magnet_count = 4\n{MAGNET}"),
        "magnet_count",
        &["unknown key"],
    );
    expect_edit_errors(&[(
        "angle_deg",
        "angle",
        "actuator.magnet[0].orientation.angle",
        &["unknown key"],
    )]);
}

#[test]
fn missing_fields_are_named() {
    expect_edit_errors(&[
        (
            "dimension = [0.02, 0.02, 0.01]\n",
            "",
            "actuator.magnet[0].dimension",
            &["missing"],
        ),
        (
            "polarization = [0.0, 0.0, 1.3]\n",
            "",
            "actuator.magnet[0].polarization",
            &["missing"],
        ),
    ]);
    expect_error("name = \"x\"\n", "actuator", &["missing"]);
    expect_error("[actuator]\n", "actuator.magnet", &["missing"]);
    expect_edit_errors(&[(
        ", angle_deg = -74.8",
        "",
        "actuator.magnet[0].orientation.angle_deg",
        &["missing"],
    )]);
}

#[test]
fn non_finite_numbers_are_rejected() {
    expect_edit_errors(&[
        (
            "[0.0, 0.0, 1.3]",
            "[0.0, nan, 1.3]",
            "actuator.magnet[0].polarization[1]",
            &["NaN", "finite"],
        ),
        (
            "[0.0179, 0.0, 0.0]",
            "[inf, 0.0, 0.0]",
            "actuator.magnet[0].position[0]",
            &["inf", "finite"],
        ),
        (
            "-74.8",
            "-inf",
            "actuator.magnet[0].orientation.angle_deg",
            &["finite"],
        ),
    ]);
}

#[test]
fn non_positive_dimensions_are_rejected() {
    expect_edit_errors(&[
        (
            "[0.02, 0.02, 0.01]",
            "[0.02, 0.02, -0.01]",
            "actuator.magnet[0].dimension[2]",
            &["-0.01", "positive"],
        ),
        (
            "[0.02, 0.02, 0.01]",
            "[0.0, 0.02, 0.01]",
            "actuator.magnet[0].dimension[0]",
            &["positive"],
        ),
    ]);
}

#[test]
fn degenerate_rotations_are_rejected() {
    expect_edit_errors(&[(
        "axis = [0.0, 1.0, 0.0]",
        "axis = [0.0, 0.0, 0.0]",
        "actuator.magnet[0].orientation.axis",
        &["non-zero"],
    )]);
    let zero_q = "[[actuator.magnet]]\ndimension = [1, 1, 1]\npolarization = [0, 0, 1]\norientation = { quaternion = [0, 0, 0, 0] }\n";
    expect_error(
        zero_q,
        "actuator.magnet[0].orientation.quaternion",
        &["norm"],
    );
    let both = "[[actuator.magnet]]\ndimension = [1, 1, 1]\npolarization = [0, 0, 1]\norientation = { quaternion = [0, 0, 0, 1], axis = [0, 0, 1], angle_deg = 3 }\n";
    expect_error(both, "actuator.magnet[0].orientation", &["not both"]);
}

#[test]
fn wrong_types_and_lengths_are_rejected() {
    expect_edit_errors(&[
        (
            "[0.02, 0.02, 0.01]",
            "[0.02, 0.02]",
            "actuator.magnet[0].dimension",
            &["2 elements", "3"],
        ),
        (
            "[0.0, 0.0, 1.3]",
            "[0.0, \"0\", 1.3]",
            "actuator.magnet[0].polarization[1]",
            &["a number", "a string"],
        ),
        (
            "[0.0179, 0.0, 0.0]",
            "\"origin\"",
            "actuator.magnet[0].position",
            &["array"],
        ),
    ]);
    expect_error("actuator = 3\n", "actuator", &["a table"]);
}

#[test]
fn second_magnet_errors_name_its_index() {
    let text = format!(
        "{MAGNET}{}",
        MAGNET.replace("[0.02, 0.02, 0.01]", "[0.02, -1, 0.01]")
    );
    expect_error(&text, "actuator.magnet[1].dimension[1]", &["-1"]);
}

#[test]
fn toml_syntax_errors_give_the_line() {
    let err = parse("[[actuator.magnet]]\ndimension = [0.02, 0.02\n").unwrap_err();
    assert!(matches!(err, SceneError::Syntax { .. }));
    let msg = err.to_string();
    assert_says(&msg, &["test.toml", "line 2"]);
}

#[test]
fn missing_file_is_a_clear_error() {
    let err = Scene::from_path(std::path::Path::new("/nonexistent/scene.toml")).unwrap_err();
    assert!(err.to_string().contains("/nonexistent/scene.toml"));
}
