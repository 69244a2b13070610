//! Every shader parses and validates with naga (no GPU needed), and every struct shared with
//! WGSL has the size and member offsets naga's layouter gives the WGSL struct of that name.

use magswarm::gpu::layout::{
    DeriveParams, DispatchParams, GpuDesign, GpuMagnet, GpuPopulation, SwarmParams,
};
use magswarm::gpu::shaders::{all_sources, validate};

#[test]
fn all_shaders_validate() {
    for (name, src) in all_sources() {
        validate(name, &src).unwrap_or_else(|e| panic!("{e}"));
    }
}

fn wgsl_layout(module: &naga::Module, name: &str) -> (u32, Vec<(String, u32)>) {
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    for (handle, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                let _ = layouter[handle];
                return (
                    *span,
                    members
                        .iter()
                        .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                        .collect(),
                );
            }
        }
    }
    panic!("struct {name} not found");
}

macro_rules! check {
    ($module:expr, $wgsl:literal, $rust:ty, [$($field:ident),*]) => {{
        let (size, members) = wgsl_layout($module, $wgsl);
        assert_eq!(size as usize, std::mem::size_of::<$rust>(), "size of {}", $wgsl);
        let rust: Vec<(String, u32)> = vec![$((stringify!($field).to_string(), std::mem::offset_of!($rust, $field) as u32)),*];
        assert_eq!(members, rust, "member offsets of {}", $wgsl);
    }};
}

#[test]
fn shared_structs_match_wgsl_layout() {
    let sources = all_sources();
    let field = validate("field", &sources[0].1).unwrap();
    let derive = validate("derive", &sources[1].1).unwrap();
    check!(
        &derive,
        "DeriveParams",
        DeriveParams,
        [
            moment,
            n_points,
            model,
            volume,
            ms,
            chi_over_mu0,
            groups_x,
            _pad0,
            _pad1
        ]
    );
    check!(
        &field,
        "Magnet",
        GpuMagnet,
        [rot_x, rot_y, rot_z, center, half, pol]
    );
    check!(
        &field,
        "DispatchParams",
        DispatchParams,
        [n_points, n_items, groups_x, tile_base]
    );
    let swarm = validate("swarm", &sources[2].1).unwrap();
    check!(
        &swarm,
        "SwarmParams",
        SwarmParams,
        [
            origin,
            eu,
            ev,
            en,
            cp,
            bound,
            tile_lo,
            tile_scale,
            tile_counts,
            n_robots,
            n_obstacles,
            n_magnets,
            flags,
            seed_lo,
            seed_hi,
            groups_x,
            list_stride,
            dt,
            n_lists,
            items_per_group,
            dummy_group,
            node_first,
            n_points,
            groups_per_design,
            pad1
        ]
    );
    check!(
        &swarm,
        "Design",
        GpuDesign,
        [cp, magnets, tile_scale, tiles, orders]
    );
    check!(
        &swarm,
        "Population",
        GpuPopulation,
        [moment, weight, mag, motion, noise]
    );
}

/// The values of the `var<private> NAME: array<f32, N> = array<f32, N>(...)` (or `const NAME`)
/// line of `src`.
fn private_array(src: &str, name: &str) -> Vec<f64> {
    let line = src
        .lines()
        .find(|l| {
            l.starts_with(&format!("var<private> {name}:"))
                || l.starts_with(&format!("const {name}:"))
        })
        .unwrap_or_else(|| panic!("{name} not found"));
    let inner = &line[line.rfind('(').unwrap() + 1..line.rfind(')').unwrap()];
    inner
        .split(',')
        .map(|v| v.trim().parse().unwrap())
        .collect()
}

/// The interpolation constants written into shaders/field.wgsl are the Rust twin's.
#[test]
fn interpolation_constants_match_the_cpu_twin() {
    use magswarm::physics::interp::{
        chebyshev_inv_denominators, chebyshev_nodes, long_row_inv_denominators, long_row_nodes,
        INTERP_NODES, LONG_ROW_NODES,
    };
    let src = magswarm::gpu::shaders::FIELD_WGSL;
    let values = |name: &str| private_array(src, name);
    assert!(src.contains(&format!("const INTERP_NODES: u32 = {INTERP_NODES}u;")));
    // Tiles of rows (docs/gpu.md, "Tiles of rows"): the shader loops over a tile's own rows
    // (its item's third field), so it holds no row count; a tile's slot holds the 16 x 8
    // nodes of a tile of long rows.
    let tile_slot = LONG_ROW_NODES * INTERP_NODES;
    assert!(src.contains(&format!("const TILE_SLOT: u32 = {tile_slot}u;")));
    // Long rows (docs/gpu.md, "Long rows: 16 nodes"): every group's node slot holds 16.
    assert!(src.contains(&format!("const ROW_SLOT: u32 = {LONG_ROW_NODES}u;")));
    for (name, want) in [
        ("CHEB_X", chebyshev_nodes().to_vec()),
        ("CHEB_INV_DEN", chebyshev_inv_denominators().to_vec()),
        ("CHEB16_X", long_row_nodes().to_vec()),
        ("CHEB16_INV_DEN", long_row_inv_denominators().to_vec()),
    ] {
        assert_same_constants(name, &values(name), &want);
    }
}

/// A shader's array constant `name` is the Rust twin's `want`, to the 1e-12 (relative, or
/// absolute below 1) that its printed digits keep.
fn assert_same_constants(name: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{name}");
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g - w).abs() <= 1e-12 * w.abs().max(1.0),
            "{name}: {g} vs {w}"
        );
    }
}

/// The tile interpolation constants written into shaders/swarm.wgsl are the Rust twin's.
#[test]
fn tile_constants_match_the_cpu_twin() {
    use magswarm::physics::interp::{chebyshev_point_denominators, chebyshev_points};
    use magswarm::swarm::field_tiles::{SLAB_NODES, TILE_NODES};
    let src = magswarm::gpu::shaders::SWARM_WGSL;
    assert!(src.contains(&format!("const TILE_NODES: u32 = {TILE_NODES}u;")));
    for (name, want) in [
        ("TILE_X", chebyshev_points::<TILE_NODES>().to_vec()),
        (
            "TILE_INV_DEN",
            chebyshev_point_denominators::<TILE_NODES>().to_vec(),
        ),
        ("SLAB_X", chebyshev_points::<SLAB_NODES>().to_vec()),
        (
            "SLAB_INV_DEN",
            chebyshev_point_denominators::<SLAB_NODES>().to_vec(),
        ),
    ] {
        assert_same_constants(name, &private_array(src, name), &want);
    }
}

/// The contact constants the swarm kernel shares with the f64 step (POST_MARGIN,
/// MAGNET_MARGIN, MIN_IN_PLANE_NORMAL) and the near/far switch: the assembled shader declares
/// each once (the prelude of src/gpu/shared.rs), with the f64 twin's value, and no file in
/// shaders/ declares its own copy that could drift.
#[test]
fn contact_constants_match_the_cpu_twin() {
    use magswarm::physics::far_field::NEAR_SWITCH_SIZES;
    use magswarm::swarm::step::{MAGNET_MARGIN, MIN_IN_PLANE_NORMAL, POST_MARGIN};
    let src = magswarm::gpu::shaders::swarm_source(None);
    for (name, want) in [
        ("POST_MARGIN", POST_MARGIN),
        ("MAGNET_MARGIN", MAGNET_MARGIN),
        ("MIN_IN_PLANE_NORMAL", MIN_IN_PLANE_NORMAL),
        ("NEAR_SWITCH", NEAR_SWITCH_SIZES),
    ] {
        let decl = format!("const {name}: f32 = ");
        let lines: Vec<&str> = src.lines().filter(|l| l.starts_with(&decl)).collect();
        assert_eq!(lines.len(), 1, "{name} declared {} times", lines.len());
        let got: f64 = lines[0]
            .trim_end_matches(';')
            .rsplit(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(got, want, "{name}");
        for (file, text) in [
            ("cuboid.wgsl", magswarm::gpu::shaders::CUBOID_WGSL),
            ("swarm.wgsl", magswarm::gpu::shaders::SWARM_WGSL),
            ("field.wgsl", magswarm::gpu::shaders::FIELD_WGSL),
            ("derive.wgsl", magswarm::gpu::shaders::DERIVE_WGSL),
        ] {
            assert!(
                !text.contains(&decl),
                "shaders/{file} declares its own {name}"
            );
        }
    }
}

/// Every binding table of `magswarm::gpu::bindings` names the shader's variables with their
/// `@binding` and access, and every bound variable of the shader is in its table: a binding
/// renumbered or retyped on one side only fails here, without a GPU.
#[test]
fn binding_tables_match_the_shaders() {
    use magswarm::gpu::bindings::{derive, field, swarm, Access, Binding};
    use magswarm::gpu::shaders::{derive_source, field_source, swarm_source};
    let cases: [(&str, String, &[Binding]); 4] = [
        ("field", field_source(), &field::TABLE),
        ("derive", derive_source(), &derive::TABLE),
        ("swarm", swarm_source(None), &swarm::TABLE),
        ("swarm_subgroups", swarm_source(Some(8)), &swarm::TABLE),
    ];
    for (name, src, table) in cases {
        let module = validate(name, &src).unwrap();
        let mut bound = Vec::new();
        let mut steering = 0;
        for (_, var) in module.global_variables.iter() {
            let Some(rb) = &var.binding else { continue };
            // Group 1: the fused kernels' output frames (SwarmPipeline's frames layout: one
            // read-write storage buffer at binding 0), nothing else.
            if name.starts_with("swarm") && rb.group == 1 {
                assert_eq!(
                    (var.name.as_deref(), rb.binding),
                    (Some("frame_states"), 0),
                    "swarm group 1"
                );
                assert!(matches!(
                    var.space,
                    naga::AddressSpace::Storage { access } if access.contains(naga::StorageAccess::STORE)
                ));
                continue;
            }
            // Group 2: the steering kernels' shifts, perturbation offsets and perturbation
            // magnets (SwarmPipeline's shifts layout: three read-only storage buffers).
            if name.starts_with("swarm") && rb.group == 2 {
                let expected = ["shifts", "offsets", "disturbers"];
                assert_eq!(
                    var.name.as_deref(),
                    expected.get(rb.binding as usize).copied(),
                    "swarm group 2, binding {}",
                    rb.binding
                );
                steering += 1;
                assert!(matches!(
                    var.space,
                    naga::AddressSpace::Storage { access } if !access.contains(naga::StorageAccess::STORE)
                ));
                continue;
            }
            assert_eq!(rb.group, 0, "{name}: {:?}", var.name);
            let access = match var.space {
                naga::AddressSpace::Uniform => Access::Uniform,
                naga::AddressSpace::Storage { access } => {
                    if access.contains(naga::StorageAccess::STORE) {
                        Access::ReadWrite
                    } else {
                        Access::Read
                    }
                }
                other => panic!("{name}: {:?} in {other:?}", var.name),
            };
            bound.push((var.name.clone().unwrap_or_default(), rb.binding, access));
        }
        for b in table {
            assert!(
                bound.contains(&(b.name.to_string(), b.index, b.access)),
                "{name}: table entry {b:?} not in the shader: {bound:?}"
            );
        }
        assert_eq!(bound.len(), table.len(), "{name}: {bound:?}");
        let want = if name.starts_with("swarm") { 3 } else { 0 };
        assert_eq!(steering, want, "{name}: the steering group's bindings");
    }
    for i in swarm::TILE_APPLY {
        assert!(swarm::TABLE.iter().any(|b| b.index == i));
    }
}
