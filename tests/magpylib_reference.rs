//! The f64 cuboid field and Jacobian against magpylib 6.3 (tests/fixtures, made by
//! tools/make_fixtures.py): an independent implementation of the same closed form.
//!
//! Tolerances are the foundation issue's: B to 1e-9 relative out to 20 magnet sizes and 1e-7
//! out to 200 (beyond ~20 sizes both closed forms lose digits to the cancellation of corner
//! terms, about eps * (distance/size)^3); the Jacobian to 1e-6 of its norm within 3 sizes and
//! 1e-5 within 10, against Richardson-extrapolated central differences of magpylib's B (whose
//! own error grows with distance, which is why it is not used farther out).

use crate::common::{fro, load_fixtures, v3, FixtureCase, FixturePoint};

/// The largest relative error seen in each distance band, and how many points were checked.
struct Bands<const N: usize> {
    worst: [f64; N],
    count: usize,
}

impl<const N: usize> Bands<N> {
    fn new() -> Self {
        Self {
            worst: [0.0; N],
            count: 0,
        }
    }

    /// Records `rel` in `band` and fails when it exceeds `tol`; `detail` says what was compared.
    fn check(
        &mut self,
        case: &FixtureCase,
        pt: &FixturePoint,
        band: usize,
        rel: f64,
        tol: f64,
        detail: &dyn Fn() -> String,
    ) {
        self.worst[band] = self.worst[band].max(rel);
        assert!(
            rel <= tol,
            "{} {} point {:?} at {:.2} sizes: {}, relative error {rel:e} > {tol:e}",
            case.name,
            pt.kind,
            pt.p,
            pt.distance_sizes,
            detail()
        );
        self.count += 1;
    }
}

#[test]
fn b_matches_magpylib_by_distance_band() {
    let cases = load_fixtures();
    let mut bands = Bands::<4>::new(); // inside, <=20, <=200, edge_ext
    for case in &cases {
        for pt in &case.points {
            let b = case.actuator.field(pt.p).b;
            let rel = (b - pt.b).length() / pt.b.length();
            let (band, tol) = if pt.inside {
                (0, 1e-9)
            } else if pt.kind == "edge_ext" {
                (3, 1e-9)
            } else if pt.distance_sizes <= 20.0 {
                (1, 1e-9)
            } else {
                (2, 1e-7)
            };
            bands.check(case, pt, band, rel, tol, &|| {
                format!("B = {b:?}, magpylib {:?}", pt.b)
            });
        }
    }
    let Bands { worst, count } = bands;
    assert!(count > 400, "fixture too small: {count} points");
    println!(
        "max relative error of B vs magpylib: inside {:e}, outside <=20 sizes {:e}, 20-200 sizes {:e}, edge extensions {:e} ({count} points)",
        worst[0], worst[1], worst[2], worst[3]
    );
}

#[test]
fn jacobian_matches_richardson_differences_of_magpylib() {
    let cases = load_fixtures();
    let mut bands = Bands::<2>::new(); // <=3, <=10 sizes
    for case in &cases {
        for pt in &case.points {
            let Some(j_ref) = pt.jacobian_fd else {
                continue;
            };
            let j = case.actuator.field(pt.p).jacobian;
            let rel = fro(j - j_ref) / fro(j_ref);
            let (band, tol) = if pt.distance_sizes <= 3.0 {
                (0, 1e-6)
            } else if pt.distance_sizes <= 10.0 {
                (1, 1e-5)
            } else {
                continue;
            };
            bands.check(case, pt, band, rel, tol, &|| {
                format!("Jacobian (error relative to its norm)\nours {j:?}\nref  {j_ref:?}\n")
            });
        }
    }
    let Bands { worst, count } = bands;
    assert!(count > 200, "too few Jacobian references: {count}");
    println!(
        "max ||J - J_fd|| / ||J_fd||: <=3 sizes {:e}, 3-10 sizes {:e} ({count} points)",
        worst[0], worst[1]
    );
}

/// Near edges (1e-9 to 1e-1 sizes away, inside and outside), against the corner sum evaluated
/// with mpmath at 50 digits (tests/fixtures/mpmath_near_edge.json). The stable rewrite of
/// `ln(w + R)` keeps full double precision there; the direct formula (and magpylib 6.3) lose
/// up to ~1e-4 relative. 1e-13 allows eps times the size of the log terms (~40) with margin.
#[test]
fn b_near_edges_matches_high_precision_reference() {
    use magswarm::physics::cuboid::cuboid_field_local;
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/mpmath_near_edge.json"
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut worst = 0.0f64;
    let points = doc["points"].as_array().unwrap();
    assert!(points.len() >= 50);
    for pt in points {
        let b = cuboid_field_local(v3(&pt["dimension"]), v3(&pt["polarization"]), v3(&pt["p"])).b;
        let b_ref = v3(&pt["b"]);
        let rel = (b - b_ref).length() / b_ref.length();
        worst = worst.max(rel);
        assert!(
            rel <= 1e-13,
            "{:e} sizes from an edge: B = {b:?}, 50-digit reference {b_ref:?}, relative error {rel:e}",
            pt["edge_distance_sizes"].as_f64().unwrap()
        );
    }
    println!("max relative error of B near edges vs 50-digit reference: {worst:e}");
}
