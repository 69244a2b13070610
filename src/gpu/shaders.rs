//! WGSL sources, assembled from `shaders/` (WGSL has no includes), and their naga validation.

/// Shared cuboid functions (closed form, dipole sum, plan dispatch).
pub const CUBOID_WGSL: &str = include_str!("../../shaders/cuboid.wgsl");
/// The field kernel's entry point.
pub const FIELD_WGSL: &str = include_str!("../../shaders/field.wgsl");
/// Derived quantities: |B|, grad |B|, force.
pub const DERIVE_WGSL: &str = include_str!("../../shaders/derive.wgsl");

/// The swarm kernels (plan, step).
pub const SWARM_WGSL: &str = include_str!("../../shaders/swarm.wgsl");
/// One step of eq. 20 and the fused many-step kernel (appended to the swarm kernels).
pub const SWARM_STEP_WGSL: &str = include_str!("../../shaders/swarm_step.wgsl");
/// The steering ensembles' kernels (appended after the fused kernels).
pub const STEER_STEP_WGSL: &str = include_str!("../../shaders/steer_step.wgsl");

/// The complete source of the swarm kernels (the shared constants of
/// [`super::shared::prelude`] first), its tile copy for subgroups of at least `lanes` lanes,
/// or for none ([`super::tile_copy`]).
pub fn swarm_source(lanes: Option<u32>) -> String {
    format!(
        "{}\n{CUBOID_WGSL}\n{SWARM_WGSL}\n{}\n{SWARM_STEP_WGSL}\n{STEER_STEP_WGSL}",
        super::shared::prelude(),
        super::tile_copy::tile_copy_source(lanes)
    )
}

/// The complete source of the field kernel.
pub fn field_source() -> String {
    format!("{}\n{CUBOID_WGSL}\n{FIELD_WGSL}", super::shared::prelude())
}

/// The complete source of the derived-quantities kernel.
pub fn derive_source() -> String {
    format!("{}\n{DERIVE_WGSL}", super::shared::prelude())
}

/// Every assembled shader, with a name for messages.
pub fn all_sources() -> Vec<(&'static str, String)> {
    vec![
        ("field", field_source()),
        ("derive", derive_source()),
        ("swarm", swarm_source(None)),
        (
            "swarm_subgroups",
            swarm_source(Some(SUBGROUP_LANES_CHECKED)),
        ),
    ]
}

/// The subgroup size the subgroup variant of the swarm kernels is validated for in
/// [`all_sources`] (lavapipe's on a 256-bit CPU; every size generates the same code but for
/// the rounds of the copy).
pub const SUBGROUP_LANES_CHECKED: u32 = 8;

/// Parses and validates WGSL with naga (the same front end wgpu uses), so that a broken shader
/// fails the tests without a GPU. Returns the module for layout checks.
pub fn validate(name: &str, source: &str) -> Result<naga::Module, String> {
    let module = naga::front::wgsl::parse_str(source)
        .map_err(|e| format!("{name}.wgsl: {}", e.emit_to_string(source)))?;
    // Subgroup operations are used only by the subgroup variant of the swarm kernels, which
    // is compiled only on a device that has them (GpuContext::subgroup_lanes).
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::SUBGROUP,
    )
    .subgroup_stages(naga::valid::ShaderStages::COMPUTE)
    .subgroup_operations(naga::valid::SubgroupOperationSet::all())
    .validate(&module)
    .map_err(|e| format!("{name}.wgsl: {}", e.emit_to_string(source)))?;
    Ok(module)
}
