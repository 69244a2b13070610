//! What the benches share: whether to smoke-run them only, and the default plane.

use glam::DVec3;
use magswarm::grid::bench_plane;
use magswarm::physics::Actuator;
use magswarm::scene::Scene;

/// Under `CI` or `MAGSWARM_BENCH_QUICK` a bench only smoke-runs: a small problem, few samples.
pub fn quick() -> bool {
    std::env::var_os("CI").is_some() || std::env::var_os("MAGSWARM_BENCH_QUICK").is_some()
}

/// The `n x n` points of the default scene's xz-plane (the grid of `magswarm field` and
/// `magswarm bench field`) and the default actuator.
#[allow(dead_code)] // not every bench maps the plane
pub fn default_plane(n: usize) -> (Vec<DVec3>, Actuator) {
    (bench_plane(n, n).points(), Scene::default_scene().actuator)
}
