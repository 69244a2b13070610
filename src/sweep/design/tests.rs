//! Tests of `sweep::design`.

use super::*;
use crate::scene::{Scene, PAPER_SCENE_TOML};

#[test]
fn the_shipped_design_files_parse_and_bind_the_paper_scene() {
    // Their ranges are around the paper's actuator (the scene their comments name).
    let base: Table = PAPER_SCENE_TOML.parse().unwrap();
    let scene = Scene::paper_scene();
    for (name, text) in [
        (
            "paper_symmetric",
            include_str!("../../../scenes/designs/paper_symmetric.toml"),
        ),
        (
            "actuator_search",
            include_str!("../../../scenes/designs/actuator_search.toml"),
        ),
        (
            "paper_neighbourhood",
            include_str!("../../../scenes/designs/paper_neighbourhood.toml"),
        ),
    ] {
        let s = DesignSpace::from_toml_str(text, name).unwrap();
        s.check_against(&base, &scene).unwrap();
        assert!(s.parameters.len() >= 5, "{name}");
        // Mirror pairs are tied with scale = -1.
        assert!(s.parameters.iter().all(|p| p.bindings.len() == 2));
        assert!(s.metrics.basin.is_some() && !s.objective.terms.is_empty());
    }
}

#[test]
fn term_kinds_and_their_conflicts() {
    let base = r#"
[[parameter]]
name = "a"
range = [0.0, 1.0]
bind = [{ key = "x" }]
[objective]
"#;
    let s = DesignSpace::from_toml_str(
        &format!("{base}terms = [{{ metric = \"a\", at_most = 0.5, weight = -2.0 }}]"),
        "t",
    )
    .unwrap();
    assert_eq!(s.objective.terms[0].kind, TermKind::AtMost(0.5));
    let e = DesignSpace::from_toml_str(
        &format!("{base}terms = [{{ metric = \"a\", at_most = 0.5, target = 1.0 }}]"),
        "t",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("objective.terms[0]") && e.contains("at most one"),
        "{e}"
    );
}
