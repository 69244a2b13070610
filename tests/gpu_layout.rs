//! Every shader parses and validates with naga (no GPU needed), and every struct shared with
//! WGSL has the size and member offsets naga's layouter gives the WGSL struct of that name.

use magswarm::gpu::layout::{DeriveParams, DispatchParams, GpuMagnet, GpuPopulation, SwarmParams};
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
        [n_points, n_items, groups_x, node_base]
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
            pad0,
            pad1
        ]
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
    use magswarm::physics::interp::{chebyshev_inv_denominators, chebyshev_nodes, INTERP_NODES};
    let src = magswarm::gpu::shaders::FIELD_WGSL;
    let values = |name: &str| private_array(src, name);
    assert!(src.contains(&format!("const INTERP_NODES: u32 = {INTERP_NODES}u;")));
    for (name, want) in [
        ("CHEB_X", chebyshev_nodes().to_vec()),
        ("CHEB_INV_DEN", chebyshev_inv_denominators().to_vec()),
    ] {
        let got = values(name);
        assert_eq!(got.len(), INTERP_NODES, "{name}");
        for (g, w) in got.iter().zip(&want) {
            assert!(
                (g - w).abs() <= 1e-12 * w.abs().max(1.0),
                "{name}: {g} vs {w}"
            );
        }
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
        let got = private_array(src, name);
        assert_eq!(got.len(), want.len(), "{name}");
        for (g, w) in got.iter().zip(&want) {
            assert!(
                (g - w).abs() <= 1e-12 * w.abs().max(1.0),
                "{name}: {g} vs {w}"
            );
        }
    }
}

/// The contact constants the swarm kernel shares with the f64 step (POST_MARGIN,
/// MAGNET_MARGIN, MIN_IN_PLANE_NORMAL): a change on one side only would make the twins differ.
#[test]
fn contact_constants_match_the_cpu_twin() {
    use magswarm::swarm::step::{MAGNET_MARGIN, MIN_IN_PLANE_NORMAL, POST_MARGIN};
    let src = magswarm::gpu::shaders::SWARM_WGSL;
    for (name, want) in [
        ("POST_MARGIN", POST_MARGIN),
        ("MAGNET_MARGIN", MAGNET_MARGIN),
        ("MIN_IN_PLANE_NORMAL", MIN_IN_PLANE_NORMAL),
    ] {
        let line = src
            .lines()
            .find(|l| l.starts_with(&format!("const {name}: f32 = ")))
            .unwrap_or_else(|| panic!("shaders/swarm.wgsl has no `const {name}: f32`"));
        let got: f64 = line
            .trim_end_matches(';')
            .rsplit(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(got, want, "{name}");
    }
}
