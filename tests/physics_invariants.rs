//! Physical invariants and closed-form limits of the f64 field, on fresh random inputs
//! (the seed is printed; set MAGSWARM_TEST_SEED to rerun one).

use crate::common::{fro, richardson_jacobian, surface_distance, Rng};
use glam::{DMat3, DQuat, DVec3};
use magswarm::physics::cuboid::cuboid_field_local;
use magswarm::physics::dipole::dipole_field;
use magswarm::physics::{Actuator, CuboidMagnet, MU0};

fn random_actuator(rng: &mut Rng, size: f64) -> Actuator {
    let n = 1 + (rng.next_u64() % 4) as usize;
    Actuator {
        magnets: (0..n).map(|_| rng.magnet(size, 2.0 * size)).collect(),
    }
}

fn outside_point(rng: &mut Rng, a: &Actuator, size: f64, lo: f64, hi: f64) -> DVec3 {
    loop {
        let p = rng.unit_vector() * size * rng.uniform(lo, hi);
        if !a.contains(p)
            && a.magnets
                .iter()
                .all(|m| surface_distance(m, p) > 1e-3 * size)
        {
            return p;
        }
    }
}

/// curl B = 0 and div B = 0 outside magnets: J symmetric and traceless. Both hold by
/// construction of the local tensor; this checks the assembly, the octant reflection and the
/// rotation into the parent frame, to rounding (1e-9 leaves room for the cancellation near
/// edges).
#[test]
fn jacobian_is_symmetric_and_traceless_outside_magnets() {
    let mut rng = Rng::fresh("invariants");
    for _ in 0..2000 {
        let size = rng.uniform(1e-3, 0.05);
        let a = random_actuator(&mut rng, size);
        let p = outside_point(&mut rng, &a, size, 0.0, 30.0);
        let j = a.field(p).jacobian;
        let n = fro(j);
        let trace = j.x_axis.x + j.y_axis.y + j.z_axis.z;
        assert!(
            trace.abs() <= 1e-9 * n,
            "trace {trace:e} vs |J| {n:e} at {p:?}"
        );
        assert!(
            fro(j - j.transpose()) <= 1e-9 * n,
            "asymmetric J at {p:?}: {j:?}"
        );
    }
}

/// Inside a magnet J is constant, so the Jacobian of B equals that of mu0 H, which is also
/// curl- and divergence-free there.
#[test]
fn jacobian_inside_is_symmetric_and_traceless() {
    let mut rng = Rng::fresh("inside");
    for _ in 0..500 {
        let m = rng.magnet(0.01, 0.0);
        let p = rng.inside(&m, 0.95);
        let f = m.field(p);
        let n = fro(f.jacobian);
        let trace = f.jacobian.x_axis.x + f.jacobian.y_axis.y + f.jacobian.z_axis.z;
        assert!(trace.abs() <= 1e-9 * n);
        assert!(fro(f.jacobian - f.jacobian.transpose()) <= 1e-9 * n);
    }
}

/// The analytic Jacobian against Richardson differences of our own B (an independent check of
/// the derivative formulas, inside and outside, at 1e-3 to 30 sizes from the surface).
#[test]
fn jacobian_matches_differences_of_b() {
    let mut rng = Rng::fresh("jacobian-fd");
    for k in 0..1000 {
        let size = 0.01;
        let a = random_actuator(&mut rng, size);
        let p = if k % 5 == 0 {
            rng.inside(&a.magnets[0], 0.9)
        } else {
            outside_point(&mut rng, &a, size, 0.0, 30.0)
        };
        let d = a
            .magnets
            .iter()
            .map(|m| surface_distance(m, p))
            .fold(f64::INFINITY, f64::min);
        if d < 1e-3 * size || a.magnets.iter().filter(|m| m.contains(p)).count() > 1 {
            continue;
        }
        let j = a.field(p).jacobian;
        let j_fd = richardson_jacobian(|x| a.b(x), p, 2e-3 * d);
        let rel = fro(j - j_fd) / fro(j_fd);
        assert!(rel < 1e-6, "Jacobian vs differences: {rel:e} at {p:?}");
    }
}

/// Far away every magnet is a dipole of moment J V / mu0: the relative difference of B and of
/// the Jacobian falls like (size/distance)^2 (a cuboid has no quadrupole moment).
#[test]
fn far_field_tends_to_the_dipole_field() {
    let mut rng = Rng::fresh("dipole");
    for _ in 0..200 {
        let m = rng.magnet(0.01, 0.0);
        let a = Actuator { magnets: vec![m] };
        let dir = rng.unit_vector();
        let mut scaled = Vec::new();
        for d in [10.0, 20.0, 40.0, 80.0] {
            let r = dir * d * m.size();
            let exact = a.field(m.position + r);
            let dip = dipole_field(m.moment(), r);
            let eb = (exact.b - dip.b).length() / dip.b.length();
            let ej = fro(exact.jacobian - dip.jacobian) / fro(dip.jacobian);
            // Octupole correction: relative size (edge/2)^2 / r^2 times a shape factor below 3.
            assert!(eb < 3.0 / (d * d), "B vs dipole at {d} sizes: {eb:e}");
            assert!(ej < 6.0 / (d * d), "J vs dipole at {d} sizes: {ej:e}");
            scaled.push(eb * d * d);
        }
        // Falls like d^-2: the scaled error settles (changes by under 10 % from 40 to 80 sizes)
        // unless it is so small that the octupole happens to vanish in this direction.
        if scaled[2] > 1e-3 {
            let change = (scaled[3] - scaled[2]).abs() / scaled[2];
            assert!(change < 0.1, "error does not fall like d^-2: {scaled:?}");
        }
    }
}

/// A uniform magnet's field depends on shape only: scaling every length by s keeps B and
/// divides the Jacobian by s.
#[test]
fn field_is_scale_invariant() {
    let mut rng = Rng::fresh("scale");
    for _ in 0..200 {
        let a = random_actuator(&mut rng, 0.01);
        let p = outside_point(&mut rng, &a, 0.01, 0.0, 10.0);
        let s = rng.uniform(0.01, 100.0);
        let scaled = Actuator {
            magnets: a
                .magnets
                .iter()
                .map(|m| CuboidMagnet {
                    dimension: m.dimension * s,
                    position: m.position * s,
                    ..*m
                })
                .collect(),
        };
        let f = a.field(p);
        let g = scaled.field(p * s);
        assert!((f.b - g.b).length() <= 1e-11 * f.b.length());
        assert!(fro(f.jacobian - g.jacobian * s) <= 1e-9 * fro(f.jacobian));
    }
}

/// Rotating the whole system rotates the field: B'(R p) = R B(p), J' = R J R^T.
#[test]
fn field_is_rotation_covariant() {
    let mut rng = Rng::fresh("rotation");
    for _ in 0..200 {
        let a = random_actuator(&mut rng, 0.01);
        let p = outside_point(&mut rng, &a, 0.01, 0.0, 10.0);
        let q: DQuat = rng.rotation();
        let r = DMat3::from_quat(q);
        let rotated = Actuator {
            magnets: a
                .magnets
                .iter()
                .map(|m| CuboidMagnet {
                    position: q * m.position,
                    orientation: q * m.orientation,
                    ..*m
                })
                .collect(),
        };
        let f = a.field(p);
        let g = rotated.field(q * p);
        assert!((r * f.b - g.b).length() <= 1e-11 * f.b.length());
        assert!(fro(r * f.jacobian * r.transpose() - g.jacobian) <= 1e-9 * fro(f.jacobian));
    }
}

/// Across a face: the normal component of B and the tangential components of H are continuous
/// (div B = 0, curl H = 0), and the value returned on the face is the mean of both sides.
#[test]
fn face_crossing_conditions_and_face_value() {
    let mut rng = Rng::fresh("faces");
    for _ in 0..300 {
        let dim = DVec3::new(
            rng.uniform(0.005, 0.02),
            rng.uniform(0.005, 0.02),
            rng.uniform(0.005, 0.02),
        );
        let pol = rng.unit_vector() * 1.3;
        let axis = (rng.next_u64() % 3) as usize;
        let side = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
        let mut q = DVec3::new(
            rng.uniform(-0.9, 0.9),
            rng.uniform(-0.9, 0.9),
            rng.uniform(-0.9, 0.9),
        ) * 0.5
            * dim;
        q[axis] = side * 0.5 * dim[axis];
        let mut n = DVec3::ZERO;
        n[axis] = side;
        let eps = 1e-9 * dim.max_element();
        let out = cuboid_field_local(dim, pol, q + n * eps);
        let inn = cuboid_field_local(dim, pol, q - n * eps);
        let on = cuboid_field_local(dim, pol, q);
        let scale = pol.length();
        // Normal B continuous; tangential H = (B - J inside) / mu0 continuous.
        assert!((out.b.dot(n) - inn.b.dot(n)).abs() < 1e-6 * scale);
        let h_out = out.b / MU0;
        let h_in = (inn.b - pol) / MU0;
        let t_out = h_out - n * h_out.dot(n);
        let t_in = h_in - n * h_in.dot(n);
        assert!((t_out - t_in).length() * MU0 < 1e-6 * scale);
        // The face value is the mean of the two sides.
        assert!(
            (on.b - 0.5 * (out.b + inn.b)).length() < 1e-6 * scale,
            "face value {on:?}"
        );
        assert!(on.is_finite());
    }
}

/// Edges and corners: the field diverges there, and NaN is returned (documented). On the
/// extension of an edge, outside the magnet, the field is finite and continuous.
#[test]
fn edges_are_nan_and_edge_extensions_are_smooth() {
    let dim = DVec3::new(0.02, 0.01, 0.005);
    let pol = DVec3::new(0.3, -0.8, 1.0);
    let h = 0.5 * dim;
    for p in [
        DVec3::new(h.x, h.y, 0.0),
        DVec3::new(-h.x, 0.3 * h.y, h.z),
        DVec3::new(0.1 * h.x, -h.y, -h.z),
        DVec3::new(h.x, -h.y, h.z),
        -h,
    ] {
        let f = cuboid_field_local(dim, pol, p);
        assert!(f.b.is_nan() && f.jacobian.is_nan(), "edge {p:?} gave {f:?}");
    }
    for p in [
        DVec3::new(h.x, h.y, 2.0 * h.z),
        DVec3::new(-h.x, -h.y, -3.0 * h.z),
        DVec3::new(-3.0 * h.x, h.y, -h.z),
        DVec3::new(h.x, 5.0 * h.y, h.z),
    ] {
        let on = cuboid_field_local(dim, pol, p);
        assert!(on.is_finite(), "edge extension {p:?} gave {on:?}");
        let near = cuboid_field_local(dim, pol, p + DVec3::new(1e-11, -1e-11, 1e-11));
        assert!((on.b - near.b).length() < 1e-7 * on.b.length());
        assert!(fro(on.jacobian - near.jacobian) < 1e-6 * fro(on.jacobian));
    }
}

/// Inside a long magnet along its polarization, far from the ends, H -> 0 and B -> J.
#[test]
fn long_rod_interior_limit() {
    let f = cuboid_field_local(
        DVec3::new(0.001, 0.001, 1.0),
        DVec3::new(0.0, 0.0, 1.2),
        DVec3::ZERO,
    );
    assert!((f.b - DVec3::new(0.0, 0.0, 1.2)).length() < 1e-5);
    // A thin plate magnetized across its thickness: B -> 0 inside (H = -M).
    let g = cuboid_field_local(
        DVec3::new(1.0, 1.0, 0.001),
        DVec3::new(0.0, 0.0, 1.2),
        DVec3::ZERO,
    );
    assert!(g.b.length() < 1e-2 * 1.2);
}

/// The f64 twin of the GPU plan: beyond the switch, the Gauss-Legendre dipole sum with the
/// planned orders meets the GPU targets (B 1e-5, Jacobian 1e-4 of its norm) against the
/// closed form, at every distance from the switch out to 1000 sizes.
#[test]
fn planned_dipole_sum_meets_far_field_targets() {
    use magswarm::physics::far_field::{
        field_by_mode, plan_for_ball, FieldMode, NEAR_SWITCH_SIZES,
    };
    let mut rng = Rng::fresh("gl-plan");
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..3000 {
        let m = rng.magnet(0.01, 0.02);
        let d = NEAR_SWITCH_SIZES * (1000.0f64 / NEAR_SWITCH_SIZES).powf(rng.unit().powi(3));
        let p = m.position + rng.unit_vector() * d * m.size() * 1.000001;
        let mode = plan_for_ball(&m, p, 0.0);
        assert!(matches!(mode, FieldMode::Far(_)), "{mode:?} at {d} sizes");
        let exact = m.field(p);
        let approx = field_by_mode(&m, p, mode);
        let eb = (approx.b - exact.b).length() / exact.b.length();
        let ej = fro(approx.jacobian - exact.jacobian) / fro(exact.jacobian);
        // Beyond ~50 sizes the f64 closed form itself carries ~1e-10 relative error.
        assert!(
            eb < 1e-5 && ej < 1e-4,
            "at {d:.2} sizes, orders {mode:?}: B {eb:e}, J {ej:e}"
        );
        worst = (worst.0.max(eb), worst.1.max(ej));
    }
    println!(
        "dipole sum vs closed form beyond the switch: max B {:e}, max J {:e}",
        worst.0, worst.1
    );
}
