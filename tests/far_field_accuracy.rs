//! The field at every distance: the f64 reference against an 80-digit evaluation of the
//! closed form (tests/fixtures/mpmath_far_field.json, made by
//! tools/make_far_field_fixtures.py) from 1.2 to 1e7 magnet sizes, against point dipoles far
//! out, continuity at the f64 switch, and the float32 GPU path on the same points.
//!
//! Goal: 1e-12 relative at any distance in f64. The plain closed form is
//! printed beside it, to show why the switch exists (its error grows like eps (d/size)^3).

use glam::DVec3;
use magswarm::physics::cuboid::cuboid_field_local;
use magswarm::physics::dipole::dipole_field;
use magswarm::physics::far_field_f64::f64_switch_distance;
use magswarm::physics::{Actuator, CuboidMagnet};
use serde_json::Value;

use crate::common;
use crate::common::{fro, v3};

struct Point {
    dimension: DVec3,
    polarization: DVec3,
    p: DVec3,
    distance_sizes: f64,
    b: DVec3,
    jacobian: glam::DMat3,
}

fn load() -> Vec<Point> {
    let text = include_str!("fixtures/mpmath_far_field.json");
    let doc: Value = serde_json::from_str(text).unwrap();
    doc["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let rows: Vec<DVec3> = p["jacobian"].as_array().unwrap().iter().map(v3).collect();
            Point {
                dimension: v3(&p["dimension"]),
                polarization: v3(&p["polarization"]),
                p: v3(&p["p"]),
                distance_sizes: p["distance_sizes"].as_f64().unwrap(),
                b: v3(&p["b"]),
                // rows[i][k] = dB_i/dx_k; the matrix's columns are k.
                jacobian: glam::DMat3::from_cols_array_2d(&[
                    [rows[0].x, rows[1].x, rows[2].x],
                    [rows[0].y, rows[1].y, rows[2].y],
                    [rows[0].z, rows[1].z, rows[2].z],
                ]),
            }
        })
        .collect()
}

const BANDS: [f64; 9] = [1.0, 5.0, 20.0, 100.0, 1e3, 1e4, 1e5, 1e6, 1e7 + 1.0];

fn band(d: f64) -> usize {
    BANDS
        .windows(2)
        .position(|w| d >= w[0] && d < w[1])
        .unwrap()
}

fn print_table(title: &str, rows: &[[f64; 4]]) {
    println!("{title}");
    println!("| distance (sizes) | B reference | J reference | B closed form only | J closed form only |");
    for (i, r) in rows.iter().enumerate() {
        println!(
            "| {:.0e}-{:.0e} | {:.1e} | {:.1e} | {:.1e} | {:.1e} |",
            BANDS[i],
            BANDS[i + 1],
            r[0],
            r[1],
            r[2],
            r[3]
        );
    }
}

#[test]
fn f64_reference_is_within_1e_12_at_every_distance() {
    let points = load();
    assert!(points.len() >= 100);
    let mut worst = vec![[0.0f64; 4]; BANDS.len() - 1];
    for pt in &points {
        let m = CuboidMagnet::axis_aligned(pt.dimension, pt.polarization, DVec3::ZERO);
        let f = m.field(pt.p);
        let closed = cuboid_field_local(pt.dimension, pt.polarization, pt.p);
        let eb = (f.b - pt.b).length() / pt.b.length();
        let ej = fro(f.jacobian - pt.jacobian) / fro(pt.jacobian);
        let cb = (closed.b - pt.b).length() / pt.b.length();
        let cj = fro(closed.jacobian - pt.jacobian) / fro(pt.jacobian);
        let w = &mut worst[band(pt.distance_sizes)];
        *w = [w[0].max(eb), w[1].max(ej), w[2].max(cb), w[3].max(cj)];
        assert!(
            eb <= 1e-12 && ej <= 1e-12,
            "at {:.3e} sizes ({:?}): B error {eb:.2e}, J error {ej:.2e} (goal 1e-12)",
            pt.distance_sizes,
            pt.p
        );
    }
    print_table(
        "f64 against the 80-digit closed form (max relative error; J relative to its norm):",
        &worst,
    );
    // The plain closed form must really fail far out, or the test proves nothing.
    assert!(
        worst[6][2] > 1e-6,
        "closed form unexpectedly accurate at 1e5 sizes"
    );
}

#[test]
fn f64_switch_is_continuous() {
    let mut rng = common::Rng::fresh("f64_switch_is_continuous");
    let mut worst = 0.0f64;
    for _ in 0..200 {
        let size = rng.uniform(0.002, 0.03);
        let m = rng.magnet(size, 0.0);
        let r = f64_switch_distance(m.dimension);
        let u = rng.unit_vector();
        let inside = m.field(m.position + u * r * (1.0 - 1e-14));
        let outside = m.field(m.position + u * r * (1.0 + 1e-14));
        // Moving by 2e-14 relative changes B and J by at most 4 x that (J ~ r^-4).
        let jump_b = (inside.b - outside.b).length() / inside.b.length();
        let jump_j = fro(inside.jacobian - outside.jacobian) / fro(inside.jacobian);
        worst = worst.max(jump_b).max(jump_j);
    }
    println!("largest jump across the f64 switch: {worst:.2e} (relative)");
    assert!(worst < 1e-12, "jump {worst:e}");
}

#[test]
fn far_field_tends_to_point_dipoles() {
    // Far out the cuboid is its dipole up to (size/d)^2 (the next non-vanishing multipole).
    let mut rng = common::Rng::fresh("far_field_tends_to_point_dipoles");
    for _ in 0..100 {
        let size = rng.uniform(0.002, 0.03);
        let m = rng.magnet(size, 0.05);
        let d_sizes = 10f64.powf(rng.uniform(3.0, 7.0));
        let r = rng.unit_vector() * d_sizes * m.size();
        let f = m.field(m.position + r);
        let dip = dipole_field(m.moment(), r);
        let tol = 3.0 / (d_sizes * d_sizes) + 1e-13;
        let eb = (f.b - dip.b).length() / dip.b.length();
        let ej = fro(f.jacobian - dip.jacobian) / fro(dip.jacobian);
        assert!(
            eb < tol && ej < 2.0 * tol,
            "{d_sizes:.2e} sizes: {eb:e} {ej:e}"
        );
    }
    // The case: the paper's actuator on its axis, 1e3 and 1e4 m away (magpylib 6.3 and
    // the plain closed form are off by percents at 1e3 m and of the wrong sign at 1e4 m).
    let act: Actuator = magswarm::scene::Scene::paper_scene().actuator;
    for d in [1e2, 1e3, 1e4] {
        let p = DVec3::new(0.0, 0.0, d);
        let b = act.b(p);
        let dip: DVec3 = act
            .magnets
            .iter()
            .map(|m| dipole_field(m.moment(), p - m.position).b)
            .sum();
        let rel = (b - dip).length() / dip.length();
        println!("default actuator at z = {d:e} m: B = {b:?}, dipoles {dip:?}, relative difference {rel:.2e}");
        assert!(rel < 1e-6, "z = {d} m: {rel:e}");
        assert!(b.dot(dip) > 0.0);
    }
}

#[test]
fn gpu_far_field_on_the_same_points() {
    let Some(ctx) = common::gpu("gpu_far_field_on_the_same_points") else {
        return;
    };
    let points = load();
    let pipeline = magswarm::gpu::FieldPipeline::new(&ctx).unwrap();
    let mut worst = vec![[0.0f64; 2]; BANDS.len() - 1];
    for pt in &points {
        let act = Actuator {
            magnets: vec![CuboidMagnet::axis_aligned(
                pt.dimension,
                pt.polarization,
                DVec3::ZERO,
            )],
        };
        let s = magswarm::gpu::eval_points_gpu(&ctx, &pipeline, &act, &[pt.p]).unwrap()[0];
        let eb = (s.b - pt.b).length() / pt.b.length();
        let ej = fro(s.jacobian - pt.jacobian) / fro(pt.jacobian);
        let w = &mut worst[band(pt.distance_sizes)];
        *w = [w[0].max(eb), w[1].max(ej)];
        // The GPU field issue's tolerances beyond 2 sizes.
        if pt.distance_sizes > 2.0 {
            assert!(
                eb <= 1e-5 && ej <= 1e-4,
                "GPU at {:.3e} sizes: B {eb:e}, J {ej:e}",
                pt.distance_sizes
            );
        }
    }
    println!("float32 GPU against the 80-digit closed form:");
    println!("| distance (sizes) | B max | J max |");
    for (i, r) in worst.iter().enumerate() {
        println!(
            "| {:.0e}-{:.0e} | {:.1e} | {:.1e} |",
            BANDS[i],
            BANDS[i + 1],
            r[0],
            r[1]
        );
    }
}
