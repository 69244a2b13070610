//! Corner accuracy of each refinement method on fresh renders of the paper rig against the
//! exact projections of the corners, and the renderer against a closed form.

use magswarm::vision::camera::{Distortion, DistortionTerms, Intrinsics, Sensor};
use magswarm::vision::detect::{detect_corners, CornerMethod};
use magswarm::vision::render::{render_view, RenderOptions};
use magswarm::vision::rig::{PlanarGrid, SensorId, SyntheticRig};

/// Over every corner of `views` views of each sensor: the RMS distance (px) of the gradient
/// and the model corners to the exact projections, and the RMS of the model's reported
/// 1-sigma radius `sqrt(cov_xx + cov_yy)`.
fn corner_rms(opts: RenderOptions, views: usize, seed: u64) -> (f64, f64, f64) {
    let syn = SyntheticRig::paper(views, seed);
    let rig = &syn.truth;
    let (mut sg, mut sm, mut ss, mut n) = (0.0, 0.0, 0.0, 0usize);
    for id in SensorId::ALL {
        for (v, view) in syn.views.iter().enumerate() {
            let t = rig.sensor_t_grid(id, view);
            let grid = rig.grid(id);
            let o = RenderOptions {
                seed: opts.seed ^ (7 * v as u64 + id as u64),
                ..opts
            };
            let img = render_view(rig.sensor(id), &t, grid, &o);
            let g = detect_corners(&img, grid, CornerMethod::Gradient).unwrap();
            let m = detect_corners(&img, grid, CornerMethod::Model).unwrap();
            for k in 0..grid.len() {
                let exact = rig.sensor(id).project_from(&t, grid.point(k)).unwrap();
                sg += (g.points[k] - exact).length_squared();
                sm += (m.points[k] - exact).length_squared();
                let f = m.fits[k].expect("every corner of a clean render is fitted");
                ss += f.covariance[0] + f.covariance[2];
                n += 1;
            }
        }
    }
    let n = n as f64;
    ((sg / n).sqrt(), (sm / n).sqrt(), (ss / n).sqrt())
}

/// At the rig's noise (blur 0.8 px, 2 grey levels): the model corners within the goal of
/// 0.015 px RMS (measured 0.011 on seeds 11 and 12), better than the gradient corners (0.024),
/// and their reported covariance the size of their actual error (within a factor 1.5; the
/// renderer's own error, 0.002 px, and the model's small misfit at oblique junctions are not
/// in it).
#[test]
fn model_corners_reach_a_hundredth_of_a_pixel_at_the_rig_noise() {
    let seed = magswarm::rng::SplitMix64::fresh_seed() % 1000;
    let (g, m, s) = corner_rms(
        RenderOptions {
            seed,
            ..Default::default()
        },
        2,
        seed,
    );
    println!("seed {seed}: gradient {g:.4} px, model {m:.4} px, reported {s:.4} px");
    assert!(m <= 0.015, "model corners {m} px RMS (seed {seed})");
    assert!(g <= 0.05, "gradient corners {g} px RMS (seed {seed})");
    assert!(
        m < 0.7 * g,
        "model {m} not clearly better than gradient {g}"
    );
    assert!(
        (1.0 / 1.5..=1.5).contains(&(s / m)),
        "reported {s} against actual {m}"
    );
}

/// Without noise the model corners are limited by the renderer and the model alone: measured
/// 0.0017 px RMS; bound 0.004.
#[test]
fn noise_free_model_corners_are_within_the_renderer_bound() {
    let (_, m, _) = corner_rms(
        RenderOptions {
            noise: 0.0,
            ..Default::default()
        },
        1,
        5,
    );
    println!("noise-free model corners: {m:.5} px RMS");
    assert!(m <= 0.004, "noise-free model corners {m} px RMS");
}

/// The renderer against the closed form of a straight edge: levels `a` and `b`, Gaussian blur
/// `sigma`, integrated over a pixel: `b + (a - b) (G(x + 1/2) - G(x - 1/2))` with
/// `G(u) = u Phi(u / sigma) + sigma phi(u / sigma)`, `u` the signed distance to the edge.
/// Tolerance 0.6 grey levels: the 8-bit rounding (0.5) and the renderer's fine grid.
#[test]
fn a_rendered_edge_matches_its_closed_form() {
    let sensor = Sensor {
        k: Intrinsics {
            fx: 1000.0,
            fy: 1000.0,
            cx: 32.0,
            cy: 32.0,
        },
        dist: Distortion::default(),
        model: DistortionTerms::CAMERA,
        width: 64,
        height: 64,
    };
    let grid = PlanarGrid {
        cols: 3,
        rows: 2,
        pitch: 0.01,
    };
    let phi = |z: f64| (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let cdf = |z: f64| 0.5 * (1.0 + libm::erf(z / std::f64::consts::SQRT_2));
    for (offset, sigma) in [(0.3, 0.8), (-0.17, 0.5), (0.05, 1.3)] {
        // Grid point 0 at pixel x = 32 + offset: the edge between the black square at the
        // origin's outer diagonal (x < edge, y < 32 px) and the white one beyond it.
        let t = glam::DAffine3::from_translation(glam::DVec3::new(offset * 1e-3, 0.0, 1.0));
        let img = render_view(
            &sensor,
            &t,
            &grid,
            &RenderOptions {
                noise: 0.0,
                blur_px: sigma,
                ..Default::default()
            },
        );
        let g = |u: f64| u * cdf(u / sigma) + sigma * phi(u / sigma);
        for x in 28..37u32 {
            let u = x as f64 - (32.0 + offset);
            // Row 37, 5 px from the corner and from the next row of squares (y = 42): the edge
            // between white (x < edge) and black.
            let frac_black = g(u + 0.5) - g(u - 0.5);
            let want = 225.0 + (30.0 - 225.0) * frac_black;
            let got = img.get_pixel(x, 37).0[0] as f64;
            assert!(
                (got - want).abs() <= 0.6,
                "offset {offset} sigma {sigma} x {x}: {got} vs {want}"
            );
        }
    }
}

/// Uneven light (the brightness falling by half across each image): a ramp is odd under the
/// point reflection about a corner, so a model without the background's gradient would move
/// the corner; with it the noise-free corners stay within the renderer bound of 0.004 px.
#[test]
fn uneven_illumination_does_not_move_model_corners() {
    let opts = RenderOptions {
        noise: 0.0,
        illumination: 0.5,
        ..Default::default()
    };
    let (_, m, _) = corner_rms(opts, 1, 6);
    assert!(m <= 0.004, "model corners under uneven light {m} px RMS");
}

/// One view of `id` rendered noise-free with `defocus_px`: the model corners' RMS distance to
/// the exact projections, px, and the blur each corner's fit found, px.
fn defocused_corners(id: SensorId, defocus_px: f64) -> (f64, Vec<f64>) {
    let syn = SyntheticRig::paper(1, 8);
    let rig = &syn.truth;
    let t = rig.sensor_t_grid(id, &syn.views[0]);
    let grid = rig.grid(id);
    let opts = RenderOptions {
        noise: 0.0,
        defocus_px,
        seed: 3,
        ..Default::default()
    };
    let img = render_view(rig.sensor(id), &t, grid, &opts);
    let m = detect_corners(&img, grid, CornerMethod::Model).unwrap();
    let mut sq = 0.0;
    let mut blurs = Vec::new();
    for k in 0..grid.len() {
        let exact = rig.sensor(id).project_from(&t, grid.point(k)).unwrap();
        sq += (m.points[k] - exact).length_squared();
        blurs.push(
            m.fits[k]
                .expect("a clean render's corners are fitted")
                .blur_px,
        );
    }
    ((sq / grid.len() as f64).sqrt(), blurs)
}

/// Defocus growing by 1.5 px across each image (a board tilted against a shallow depth of
/// field): the blur the corners' fits find grows with it (nowhere less than in focus, its
/// spread over the board's corners wider: measured 0.003 px in focus, 0.63-0.78 px
/// defocused), and a blur that varies over the image moves the noise-free corners little
/// (measured 0.0025-0.0034 px RMS against 0.0016-0.0018 in focus; bound 0.006, the
/// renderer's and the model's own error at the largest blur with room for another view).
#[test]
fn defocus_across_an_image_is_what_the_corner_fits_find() {
    for id in SensorId::ALL {
        let (e0, b0) = defocused_corners(id, 0.0);
        let (e1, b1) = defocused_corners(id, 1.5);
        let spread = |b: &[f64]| {
            b.iter().cloned().fold(f64::MIN, f64::max) - b.iter().cloned().fold(f64::MAX, f64::min)
        };
        println!(
            "{id:?}: corners {e0:.4} -> {e1:.4} px; fitted blur spread {:.3} -> {:.3} px",
            spread(&b0),
            spread(&b1)
        );
        for (k, (a, b)) in b0.iter().zip(&b1).enumerate() {
            assert!(
                b >= &(a - 0.02),
                "{id:?} corner {k}: blur {a} in focus, {b} defocused"
            );
        }
        assert!(
            spread(&b1) > spread(&b0) + 0.3,
            "{id:?}: the fitted blur does not follow the defocus"
        );
        assert!(e1 <= 0.006, "{id:?}: defocused corners {e1} px RMS");
    }
}
