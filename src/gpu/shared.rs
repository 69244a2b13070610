//! Constants the WGSL kernels and the Rust drivers must agree on, defined once here: every
//! assembled shader starts with [`prelude`], which declares them as WGSL `const`s, so neither
//! side can drift from the other (the shaders in `shaders/` use the names, never the numbers).

use crate::physics::far_field::NEAR_SWITCH_SIZES;
use crate::physics::MagnetizationModel;
use crate::swarm::step::{MAGNET_MARGIN, MIN_IN_PLANE_NORMAL, POST_MARGIN};

/// Invocations per workgroup, and points (or robots) per group of every work list: written
/// once here and given to every shader as `WORKGROUP` (the prelude), which sizes their
/// `@workgroup_size` and their group arithmetic. A field-map row is one group, so rows are 64
/// points (docs/gpu.md, "Interpolated rows").
pub const GROUP: usize = 64;

/// Bits of `SwarmParams.flags`.
pub mod flags {
    /// The workspace is a slab with walls on both sides (else robots stay in the plane).
    pub const SLAB: u32 = 1 << 0;
    /// The boundary is a circle (else a rectangle).
    pub const CIRCLE: u32 = 1 << 1;
    /// Overdamped dynamics (else inertial).
    pub const OVERDAMPED: u32 = 1 << 2;
    /// Brownian kicks.
    pub const BROWNIAN: u32 = 1 << 3;
    /// A convergence point exists (robots can count as converged).
    pub const HAS_CP: u32 = 1 << 4;
    /// The field is interpolated over workspace tiles.
    pub const TILES: u32 = 1 << 5;
    /// Magnets cut by the workspace are obstacles.
    pub const MAGNET_CONTACTS: u32 = 1 << 6;
    /// The plan lists only the tile nodes' groups (the fused steps' node evaluation: the robots
    /// take their field from the nodes themselves).
    pub const NODES_ONLY: u32 = 1 << 7;
    /// The workspace has posts. Only in the step kernels' `STEP_FLAGS` (their counts the
    /// kernels read at run time), never in `SwarmParams::flags`.
    pub const POSTS: u32 = 1 << 8;
    /// The steering worlds have perturbation magnets; as [`POSTS`], only in `STEP_FLAGS`.
    pub const DISTURBERS: u32 = 1 << 9;
    /// The options a step kernel is compiled with (its `STEP_FLAGS` override,
    /// shaders/swarm_step.wgsl): on llvmpipe every `if` runs its body for all lanes, so an
    /// option compiled in costs its time in every step of a run without it (docs/gpu.md,
    /// "Steps specialised to the run").
    pub const STEP_OPTIONS: u32 =
        SLAB | CIRCLE | OVERDAMPED | BROWNIAN | MAGNET_CONTACTS | POSTS | DISTURBERS;
}

/// Values of field.wgsl's `MODE` override (see [`super::kernel::Kernel::mode`]), also the
/// first entry of a plan entry in cuboid.wgsl's `magnet_field`.
pub mod mode {
    /// The closed form.
    pub const NEAR: u32 = 0;
    /// The Gauss-Legendre dipole sum.
    pub const FAR: u32 = 1;
    /// Per point, across the switch.
    pub const MIXED: u32 = 2;
    /// A row interpolated from node values.
    pub const INTERP: u32 = 3;
}

/// Codes of the robot magnetisation models (`DeriveParams.model`, `GpuPopulation.moment.w`).
pub mod force_model {
    /// Saturated, free to align with B.
    pub const SATURATED_ALIGNED: u32 = 0;
    /// A fixed moment.
    pub const FIXED_MOMENT: u32 = 1;
    /// A linear soft sphere with saturation.
    pub const LINEAR_SOFT: u32 = 2;
}

/// The code of a magnetisation model and its float parameters, as both kernels take them:
/// `(code, ms, chi_eff / mu0, moment)`.
pub fn force_model_params(model: &MagnetizationModel) -> (u32, f64, f64, glam::DVec3) {
    use crate::physics::constants::MU0;
    use crate::physics::force::sphere_effective_susceptibility;
    match *model {
        MagnetizationModel::SaturatedAligned { ms } => {
            (force_model::SATURATED_ALIGNED, ms, 0.0, glam::DVec3::ZERO)
        }
        MagnetizationModel::FixedMoment { moment } => (force_model::FIXED_MOMENT, 0.0, 0.0, moment),
        MagnetizationModel::LinearSoft { chi, ms } => (
            force_model::LINEAR_SOFT,
            ms,
            sphere_effective_susceptibility(chi) / MU0,
            glam::DVec3::ZERO,
        ),
    }
}

/// Every shared constant: name, WGSL type, value.
pub fn constants() -> Vec<(&'static str, &'static str, f64)> {
    vec![
        ("FLAG_SLAB", "u32", flags::SLAB as f64),
        ("FLAG_CIRCLE", "u32", flags::CIRCLE as f64),
        ("FLAG_OVERDAMPED", "u32", flags::OVERDAMPED as f64),
        ("FLAG_BROWNIAN", "u32", flags::BROWNIAN as f64),
        ("FLAG_HAS_CP", "u32", flags::HAS_CP as f64),
        ("FLAG_TILES", "u32", flags::TILES as f64),
        ("FLAG_MAGNET_CONTACTS", "u32", flags::MAGNET_CONTACTS as f64),
        ("FLAG_NODES_ONLY", "u32", flags::NODES_ONLY as f64),
        ("FLAG_POSTS", "u32", flags::POSTS as f64),
        ("FLAG_DISTURBERS", "u32", flags::DISTURBERS as f64),
        ("MODE_NEAR", "u32", mode::NEAR as f64),
        ("MODE_FAR", "u32", mode::FAR as f64),
        ("MODE_MIXED", "u32", mode::MIXED as f64),
        ("MODE_INTERP", "u32", mode::INTERP as f64),
        (
            "MODEL_SATURATED_ALIGNED",
            "u32",
            force_model::SATURATED_ALIGNED as f64,
        ),
        (
            "MODEL_FIXED_MOMENT",
            "u32",
            force_model::FIXED_MOMENT as f64,
        ),
        ("MODEL_LINEAR_SOFT", "u32", force_model::LINEAR_SOFT as f64),
        ("WORKGROUP", "u32", GROUP as f64),
        ("NEAR_SWITCH", "f32", NEAR_SWITCH_SIZES),
        ("POST_MARGIN", "f32", POST_MARGIN),
        ("MAGNET_MARGIN", "f32", MAGNET_MARGIN),
        ("MIN_IN_PLANE_NORMAL", "f32", MIN_IN_PLANE_NORMAL),
    ]
}

/// The WGSL declarations of [`constants`], prepended to every assembled shader.
pub fn prelude() -> String {
    let mut s = String::from("// Generated from src/gpu/shared.rs: constants shared with Rust.\n");
    for (name, ty, v) in constants() {
        match ty {
            "u32" => s.push_str(&format!("const {name}: u32 = {}u;\n", v as u32)),
            _ => s.push_str(&format!("const {name}: f32 = {v:e};\n")),
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_prelude_declares_every_constant_once_with_its_value() {
        let p = prelude();
        for (name, _, v) in constants() {
            let lines: Vec<&str> = p
                .lines()
                .filter(|l| l.starts_with(&format!("const {name}:")))
                .collect();
            assert_eq!(lines.len(), 1, "{name}");
            let text = lines[0].rsplit(' ').next().unwrap().trim_end_matches(';');
            let got: f64 = text.trim_end_matches('u').parse().unwrap();
            assert_eq!(got as f32, v as f32, "{name}");
        }
        // Flag bits are distinct single bits.
        let bits: Vec<u32> = constants()
            .iter()
            .filter(|c| c.0.starts_with("FLAG_"))
            .map(|c| c.2 as u32)
            .collect();
        assert!(bits.iter().all(|b| b.count_ones() == 1));
        assert_eq!(
            bits.iter().fold(0, |a, b| a | b).count_ones() as usize,
            bits.len()
        );
    }
}
