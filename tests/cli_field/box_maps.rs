//! Box maps: one EXR layer per z slice, whole slices per chunk on the GPU.

use super::*;

#[test]
fn box_maps_have_one_exr_layer_per_z_slice() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("box");
    cli("field --backend cpu --box=-0.02,0.02,-0.01,0.01,0.03,0.07 --resolution 8x6x4 --quantities b").out(&out).ok();
    let image = read_all_flat_layers_from_file(out.join("field.exr")).unwrap();
    assert_eq!(image.layer_data.len(), 4);
    let a = Scene::default_scene().actuator;
    for (k, layer) in image.layer_data.iter().enumerate() {
        assert_eq!(layer.size, Vec2(8, 6));
        let z = 0.03 + (k as f64 + 0.5) * 0.01;
        let grid = PlaneGrid {
            plane: Plane {
                origin: glam::DVec3::new(0.0, 0.0, z),
                u: glam::DVec3::X,
                v: glam::DVec3::Y,
            },
            u_range: [-0.02, 0.02],
            v_range: [-0.01, 0.01],
            nu: 8,
            nv: 6,
        };
        let bz = channel(layer, "B.z");
        for y in 0..6 {
            for x in 0..8 {
                assert_eq!(
                    bz[y * 8 + x],
                    a.b(grid.point(x, 5 - y)).z as f32,
                    "slice {k} pixel ({x}, {y})"
                );
            }
        }
    }
    let bad = cli("field --box=0,1,0,1").out(&out).run();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--box must be six numbers"));
}

/// Box maps evaluate several whole slices in one chunk where they fit (`fieldmap::BoxRows`). A
/// box whose slices are whole groups of 64 points and whole bands of 32 rows (64 x 32) gives
/// the same files in one chunk of 6 slices as in chunks of one slice (`--chunk-points 2048`),
/// and the manifest says which. A box whose slices are not (50 x 30: groups of points straddle
/// two slices, and the plan evaluates those as it does any scattered points) matches the f64
/// CPU map within the float32 tolerances near magnets, summed over the magnets (B 2e-4 and J
/// 1e-3 of each magnet's |B| and |J|), in chunks of 5 slices and of one. A slice read from
/// another's place in the chunk would be off by the field's change over a centimetre.
#[test]
fn gpu_box_maps_in_chunks_of_whole_slices() {
    use magswarm::grid::BoxGrid;
    if common::gpu("cli_field_gpu_box_slices").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, res: &str, backend: &str, chunk: Option<&str>| {
        let out = dir.path().join(name);
        let mut c = cli(&format!(
            "field --backend {backend} --box=-0.02,0.02,-0.015,0.015,0.03,0.07 --resolution {res} \
             --quantities b,jacobian"
        ))
        .out(&out);
        if let Some(n) = chunk {
            c = c.flag("--chunk-points", n);
        }
        c.ok();
        let slices = common::read_manifest(&out)["chunk"]["slices"]
            .as_u64()
            .unwrap();
        let image = read_all_flat_layers_from_file(out.join("field.exr")).unwrap();
        (out, slices, image)
    };
    let (together, n, _) = run("together", "64x32x6", "gpu", None);
    assert_eq!(n, 6);
    let (apart, n, _) = run("apart", "64x32x6", "gpu", Some("2048"));
    assert_eq!(n, 1);
    for f in ["field.exr", "bmag.png"] {
        assert!(
            std::fs::read(together.join(f)).unwrap() == std::fs::read(apart.join(f)).unwrap(),
            "{f}: 6 slices per chunk and 1 differ"
        );
    }

    let (_, _, cpu) = run("cpu", "50x30x5", "cpu", None);
    let a = Scene::default_scene().actuator;
    let bx = BoxGrid::new([-0.02, 0.02], [-0.015, 0.015], [0.03, 0.07], [50, 30, 5]);
    for (name, chunk, slices) in [("gpu5", None, 5), ("gpu1", Some("1500"), 1)] {
        let (_, n, g) = run(name, "50x30x5", "gpu", chunk);
        assert_eq!(n, slices);
        assert_eq!(g.layer_data.len(), 5);
        for (k, (lg, lc)) in g.layer_data.iter().zip(&cpu.layer_data).enumerate() {
            let diff =
                |prefix: &str, axes: &[&str], i: usize| channel_distance(lg, lc, prefix, axes, i);
            for y in 0..30 {
                for x in 0..50 {
                    let p = bx.slice(k).point(x, 29 - y);
                    let (mut tol_b, mut tol_j) = (0.0, 0.0);
                    for m in &a.magnets {
                        let f = m.field(p);
                        tol_b += 2e-4 * f.b.length();
                        tol_j += 1e-3 * common::fro(f.jacobian);
                    }
                    let i = y * 50 + x;
                    let (db, dj) = (diff("B", &AXES_B, i), diff("J", &AXES_J, i));
                    assert!(
                        db <= tol_b && dj <= tol_j,
                        "slice {k} pixel ({x}, {y}), {name}: B off by {db:e} (allowed \
                         {tol_b:e}), J by {dj:e} (allowed {tol_j:e})"
                    );
                }
            }
        }
    }
}
