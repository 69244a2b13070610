//! The swarm sections of scene files: defaults, placements, and bad values that must be
//! rejected with the key named.

use magswarm::scene::{Scene, SceneError, DEFAULT_SCENE_TOML};
use magswarm::swarm::model::{Boundary, Confinement, Dynamics};

const MAGNET: &str = r#"
[[actuator.magnet]]
dimension = [0.02, 0.02, 0.01]
polarization = [0.0, 0.0, 1.3]
position = [0.0, 0.0, 0.0]
"#;

fn scene(robots: &str, workspace: &str, extra: &str) -> Result<Scene, SceneError> {
    let text = format!(
        "{MAGNET}\n[[robots]]\nradius = 250e-6\ndensity = 7500.0\nmodel = \"saturated\"\nms = 1.0e6\n{robots}\n\n[workspace]\n{workspace}\n{extra}"
    );
    Scene::from_toml_str(&text, "test")
}

const WS: &str = r#"origin = [0.0, 0.0, 0.05]
normal = [0.0, -1.0, 0.0]
boundary = { shape = "rectangle", size = [0.03, 0.02] }"#;

fn expect_error(r: Result<Scene, SceneError>, key: &str, mentions: &[&str]) {
    let e = match r {
        Ok(_) => panic!("expected an error at `{key}`"),
        Err(e) => e,
    };
    assert_eq!(e.key(), Some(key), "{e}");
    let msg = e.to_string();
    for m in mentions {
        assert!(msg.contains(m), "`{msg}` should mention `{m}`");
    }
}

#[test]
fn default_scene_has_the_paper_swarm() {
    let s = Scene::from_toml_str(DEFAULT_SCENE_TOML, "default").unwrap();
    let sw = s.swarm.expect("default scene has a workspace");
    assert_eq!(sw.robot_count(), 200);
    assert_eq!(sw.medium.viscosity, 17.288e-4);
    assert_eq!(sw.workspace.confinement, Confinement::Plane);
    assert_eq!(
        sw.workspace.boundary,
        Boundary::Rectangle { size: [0.03, 0.02] }
    );
    // In-plane axes u = x, v = z (normal -y).
    assert!((sw.workspace.plane.u - glam::DVec3::X).length() < 1e-15);
    assert!((sw.workspace.plane.v - glam::DVec3::Z).length() < 1e-15);
    assert_eq!(sw.simulation.dynamics, Dynamics::Inertial);
    // Random starts are reproducible and inside the boundary.
    let again = Scene::default_scene().swarm.unwrap();
    assert_eq!(sw.populations[0].starts, again.populations[0].starts);
    for p in &sw.populations[0].starts {
        let q = sw.workspace.to_plane(*p);
        assert!(q.x.abs() <= 0.0145 && q.y.abs() <= 0.0095 && q.z.abs() < 1e-15);
    }
}

#[test]
fn grid_and_list_placements() {
    let s = scene(
        "grid = { u = [-0.01, 0.01], v = [-0.005, 0.005], counts = [5, 3] }",
        WS,
        "",
    )
    .unwrap();
    let sw = s.swarm.unwrap();
    assert_eq!(sw.robot_count(), 15);
    let q = sw.workspace.to_plane(sw.populations[0].starts[14]);
    assert!((q.x - 0.01).abs() < 1e-15 && (q.y - 0.005).abs() < 1e-15);
    let s = scene(
        "positions = [[0.001, 0.0, 0.05], [0.0, 0.0, 0.052]]",
        WS,
        "",
    )
    .unwrap();
    assert_eq!(s.swarm.unwrap().robot_count(), 2);
}

#[test]
fn robot_inside_a_magnet_is_rejected() {
    let ws = r#"origin = [0.0, 0.0, 0.0]
normal = [0.0, -1.0, 0.0]
boundary = { shape = "rectangle", size = [0.1, 0.1] }"#;
    expect_error(
        scene(
            "positions = [[0.0, 0.0, 0.03], [0.001, 0.0, 0.002]]",
            ws,
            "",
        ),
        "robots[0].positions[1]",
        &["actuator.magnet[0]"],
    );
}

#[test]
fn robot_outside_the_boundary_or_plane_is_rejected() {
    expect_error(
        scene("positions = [[0.016, 0.0, 0.05]]", WS, ""),
        "robots[0].positions[0]",
        &["outside the workspace boundary"],
    );
    expect_error(
        scene("positions = [[0.0, 0.001, 0.05]]", WS, ""),
        "robots[0].positions[0]",
        &["off the workspace plane"],
    );
}

#[test]
fn robot_on_an_obstacle_is_rejected() {
    let ws = format!("{WS}\n[[workspace.obstacle]]\ncenter = [0.002, 0.0]\nradius = 5e-4");
    expect_error(
        scene("positions = [[0.0022, 0.0, 0.05]]", &ws, ""),
        "robots[0].positions[0]",
        &["obstacle 0"],
    );
    // Random placement avoids posts.
    let s = scene(
        "count = 50\nrandom = { u = [0.001, 0.003], v = [-0.001, 0.001] }",
        &ws,
        "",
    )
    .unwrap();
    assert_eq!(s.swarm.unwrap().robot_count(), 50);
}

#[test]
fn non_positive_values_are_rejected() {
    let pos = "positions = [[0.0, 0.0, 0.05]]";
    expect_error(
        scene(pos, WS, "[simulation]\ndt = 0.0"),
        "simulation.dt",
        &["positive"],
    );
    expect_error(
        scene(pos, WS, "[simulation]\ndt = -1e-3"),
        "simulation.dt",
        &["-0.001"],
    );
    expect_error(
        scene(pos, WS, "[medium]\nviscosity = 0.0"),
        "medium.viscosity",
        &["positive"],
    );
    let text = format!(
        "{MAGNET}\n[[robots]]\nradius = -1e-4\ndensity = 7500.0\nmodel = \"saturated\"\nms = 1.0e6\n{pos}\n[workspace]\n{WS}"
    );
    expect_error(
        Scene::from_toml_str(&text, "t"),
        "robots[0].radius",
        &["positive"],
    );
}

#[test]
fn zero_normal_and_other_workspace_errors() {
    let pos = "positions = [[0.0, 0.0, 0.05]]";
    expect_error(
        scene(
            pos,
            "origin = [0.0, 0.0, 0.05]\nnormal = [0.0, 0.0, 0.0]\nboundary = { shape = \"circle\", radius = 0.01 }",
            "",
        ),
        "workspace.normal",
        &["non-zero length"],
    );
    expect_error(
        scene(
            pos,
            "origin = [0.0, 0.0, 0.05]\nnormal = [0.0, 1.0, 0.0]\nboundary = { shape = \"hexagon\" }",
            "",
        ),
        "workspace.boundary.shape",
        &["hexagon"],
    );
    expect_error(
        scene(
            pos,
            &format!("{WS}\nconfinement = \"slab\"\ngap = 1e-4"),
            "",
        ),
        "workspace.gap",
        &["diameter"],
    );
    // Robots without a workspace.
    let text = format!(
        "{MAGNET}\n[[robots]]\nradius = 1e-4\ndensity = 7500.0\nmodel = \"saturated\"\nms = 1.0e6\n{pos}"
    );
    expect_error(Scene::from_toml_str(&text, "t"), "workspace", &["robots"]);
    // An unknown model names its key.
    let text = format!(
        "{MAGNET}\n[[robots]]\nradius = 1e-4\ndensity = 7500.0\nmodel = \"ferrofluid\"\n{pos}\n[workspace]\n{WS}"
    );
    expect_error(
        Scene::from_toml_str(&text, "t"),
        "robots[0].model",
        &["ferrofluid"],
    );
}

#[test]
fn field_evaluation_setting() {
    use magswarm::swarm::model::FieldEvaluation;
    let pos = "positions = [[0.0, 0.0, 0.05]]";
    let s = scene(pos, WS, "").unwrap().swarm.unwrap();
    assert_eq!(s.simulation.field, FieldEvaluation::Auto);
    for (name, want) in [
        ("auto", FieldEvaluation::Auto),
        ("interpolated", FieldEvaluation::Interpolated),
        ("direct", FieldEvaluation::Direct),
    ] {
        let extra = format!("[simulation]\nfield = \"{name}\"");
        let s = scene(pos, WS, &extra).unwrap().swarm.unwrap();
        assert_eq!(s.simulation.field, want);
        assert_eq!(want.name(), name);
    }
    expect_error(
        scene(pos, WS, "[simulation]\nfield = \"fast\""),
        "simulation.field",
        &["fast", "interpolated", "direct"],
    );
}
