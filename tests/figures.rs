//! The figure layer: every figure says what it shows (titles, axis labels with
//! units, legends), renders to the same bytes on every run in PNG and SVG, SVG is XML with its
//! text as text, nothing is drawn outside the axes, and the physics the paper's figures
//! show is there: closed |B| contours around the convergence point (Fig. 2, 3) and a
//! zero-force arc where the pull towards the point vanishes (Fig. 4), both checked against
//! the f64 field directly.

use crate::common::assert_says;
use glam::DVec3;
use magswarm::engine::{Engine, FieldEngine};
use magswarm::figures::{
    basin_figure, convergence_point, field_magnitude_figure, force_figure, inside_magnets,
    mark_maximum, system_vectors_figure, workspace_axes, FieldMapFrame,
};
use magswarm::grid::PlaneGrid;
use magswarm::physics::{force, MagnetizationModel};
use magswarm::plot::{contour_lines, Figure, Format, Panel, Scale, Swatch};
use magswarm::scene::Scene;

use crate::common;

const SYSTEM1: &str = include_str!("../scenes/fig2a_system1.toml");
const SYSTEM2: &str = include_str!("../scenes/fig2b_system2.toml");

/// Renders both formats twice; checks determinism, XML, and that every title, label and
/// legend text is a `<text>` element; returns the texts.
fn check_figure(name: &str, fig: &Figure) -> Vec<String> {
    let png = fig.encode(Format::Png).unwrap();
    assert_eq!(
        fig.encode(Format::Png).unwrap(),
        png,
        "{name}: PNG not deterministic"
    );
    let img = image::load_from_memory(&png).unwrap();
    assert_eq!((img.width(), img.height()), fig.size(), "{name}");
    let svg = fig.svg().unwrap();
    assert_eq!(fig.svg().unwrap(), svg, "{name}: SVG not deterministic");
    assert!(!svg.contains("<path"), "{name}: text must not be outlines");
    let texts = common::svg_text_nodes(&svg);
    common::assert_svg_font_covers(name, &svg, &texts);
    for t in fig.texts() {
        assert!(
            texts.contains(&t),
            "{name}: {t:?} is not a <text> of the SVG"
        );
    }
    texts
}

fn has(texts: &[String], needle: &str) -> bool {
    texts.iter().any(|t| t.contains(needle))
}

#[test]
fn the_paper_field_figures_say_what_they_show() {
    let paper = Scene::paper_scene();
    let s1 = Scene::from_toml_str(SYSTEM1, "fig2a").unwrap();
    let s2 = Scene::from_toml_str(SYSTEM2, "fig2b").unwrap();
    let cp = convergence_point(&paper.actuator).expect("the paper's point");
    let c = cp.position;
    let engine = Engine::Cpu;
    let field = FieldEngine::new(&engine).unwrap();
    let mut ev = field.small_evaluator(&paper.actuator).unwrap();
    let zoom = field_magnitude_figure(
        &mut ev,
        &paper.actuator,
        "Fig. 2(d)",
        [c.x - 0.015, c.x + 0.015],
        [c.z - 0.015, c.z + 0.015],
        Scale::Linear,
        Some((c, cp.b_magnitude)),
        true,
    )
    .unwrap();
    let t = check_figure("fig2d", &zoom);
    for needle in [
        "Fig. 2(d)",
        "x (cm)",
        "z (cm)",
        "|B| (mT)",
        "convergence point, |B| = 0.32",
        "last closed contour (saddle)",
        "|B| contours between the saddle and the point",
        "|B| above the point's",
        "direction of B in the plane",
    ] {
        assert!(has(&t, needle), "fig2d lacks {needle:?}: {t:?}");
    }
    let wide = field_magnitude_figure(
        &mut ev,
        &paper.actuator,
        "Fig. 2(c)",
        [-0.06, 0.06],
        [-0.02, 0.10],
        Scale::Log10,
        Some((c, cp.b_magnitude)),
        false,
    )
    .unwrap();
    let t = check_figure("fig2c", &wide);
    assert!(has(&t, "magnet (cut by the plane)"), "{t:?}");
    let fig3 = system_vectors_figure(&s1.actuator, &s2.actuator, c);
    assert_eq!(fig3.panels.len(), 2, "Fig. 3: the systems and their sum");
    let t = check_figure("fig3", &fig3);
    for needle in [
        "system 1",
        "system 2",
        "system 1 + system 2",
        "longest arrow",
        "|B| of the sum (mT)",
    ] {
        assert!(has(&t, needle), "fig3 lacks {needle:?}: {t:?}");
    }
    let radius: f64 = 250e-6;
    let volume = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
    let model = MagnetizationModel::SaturatedAligned { ms: 1.0e6 };
    let f4 = force_figure(&mut ev, &paper.actuator, volume, model, c, radius).unwrap();
    let t = check_figure("fig4", &f4);
    for needle in [
        "Fig. 4",
        "250 µm",
        "|F| in the plane (µN)",
        "zero-force arc",
        "force direction",
    ] {
        assert!(has(&t, needle), "fig4 lacks {needle:?}: {t:?}");
    }
}

/// Winding number of a closed polyline around a point.
fn winds_around(line: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut angle = 0.0;
    for w in line.windows(2) {
        let a = (w[0][1] - p[1]).atan2(w[0][0] - p[0]);
        let b = (w[1][1] - p[1]).atan2(w[1][0] - p[0]);
        let mut d = b - a;
        while d > std::f64::consts::PI {
            d -= std::f64::consts::TAU;
        }
        while d < -std::f64::consts::PI {
            d += std::f64::consts::TAU;
        }
        angle += d;
    }
    (angle.abs() - std::f64::consts::TAU).abs() < 1e-6
}

#[test]
fn the_convergence_point_sits_inside_closed_contours_of_b() {
    // Independent methods: the point from Newton's method on the analytic gradient, the
    // contours from marching squares over sampled |B|.
    let paper = Scene::paper_scene();
    let cp = convergence_point(&paper.actuator).unwrap();
    let c = cp.position;
    let g = PlaneGrid::xz(
        [c.x - 0.015, c.x + 0.015],
        [c.z - 0.015, c.z + 0.015],
        300,
        300,
    );
    let values: Vec<f64> = g
        .points()
        .iter()
        .map(|p| paper.actuator.b(*p).length())
        .collect();
    let mut panel = Panel::default();
    let saddle = mark_maximum(&mut panel, &values, &g, [c.x, c.z], cp.b_magnitude, true)
        .expect("a maximum within the plane");
    assert!(saddle < cp.b_magnitude, "{saddle} vs {}", cp.b_magnitude);
    let span = |r: [f64; 2], n: usize| {
        let h = (r[1] - r[0]) / n as f64;
        [r[0] + 0.5 * h, r[1] - 0.5 * h]
    };
    let mid = 0.5 * (saddle + cp.b_magnitude);
    let lines = contour_lines(
        &values,
        300,
        300,
        span(g.u_range, 300),
        span(g.v_range, 300),
        mid,
    );
    let around: Vec<_> = lines
        .iter()
        .filter(|l| l.first() == l.last() && winds_around(l, [c.x, c.z]))
        .collect();
    assert_eq!(
        around.len(),
        1,
        "one closed contour halfway up the hill encloses the point"
    );
    // Every one of its points has |B| = mid within the interpolation error, and lies above
    // the saddle everywhere inside: the point is a maximum within the plane.
    for q in around[0] {
        let b = paper.actuator.b(DVec3::new(q[0], 0.0, q[1])).length();
        assert!(
            (b - mid).abs() < 1e-3 * (cp.b_magnitude - saddle),
            "{b} vs {mid}"
        );
    }
    assert!(panel
        .legend
        .iter()
        .any(|e| matches!(e.swatch, Swatch::Line(_))));
}

#[test]
fn the_zero_force_arc_is_where_the_pull_towards_the_point_vanishes() {
    let paper = Scene::paper_scene();
    let cp = convergence_point(&paper.actuator).unwrap();
    let c = cp.position;
    let radius: f64 = 250e-6;
    let volume = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
    let model = MagnetizationModel::SaturatedAligned { ms: 1.0e6 };
    let engine = Engine::Cpu;
    let field = FieldEngine::new(&engine).unwrap();
    let mut ev = field.small_evaluator(&paper.actuator).unwrap();
    let fig = force_figure(&mut ev, &paper.actuator, volume, model, c, radius).unwrap();
    let p = &fig.panels[0];
    let arc: Vec<[f64; 2]> = p
        .lines
        .iter()
        .filter(|l| l.width == 2)
        .flat_map(|l| l.points.clone())
        .collect();
    assert!(arc.len() > 100, "an arc is drawn ({} points)", arc.len());
    // The pull towards the point, g = F . (c - q) / |c - q|, is zero on the arc: each drawn
    // point lies within one grid cell (the figure's 0.1 mm) of the true zero set, measured
    // as |g| / |grad g| with the f64 force and central differences.
    let pull = |u: f64, v: f64| {
        let f = force(&model, volume, &paper.actuator.field(DVec3::new(u, 0.0, v)));
        let r = glam::DVec2::new(c.x - u, c.z - v);
        glam::DVec2::new(f.x, f.z).dot(r / r.length())
    };
    let cell = 0.04 / 400.0;
    let h = cell * 0.1;
    let mut worst: f64 = 0.0;
    for q in &arc {
        let g = pull(q[0], q[1]);
        let gu = (pull(q[0] + h, q[1]) - pull(q[0] - h, q[1])) / (2.0 * h);
        let gv = (pull(q[0], q[1] + h) - pull(q[0], q[1] - h)) / (2.0 * h);
        worst = worst.max(g.abs() / (gu * gu + gv * gv).sqrt());
    }
    assert!(
        worst < cell,
        "an arc point {worst:e} m from the zero set (cell {cell:e} m)"
    );
}

#[test]
fn nothing_is_drawn_outside_the_axes_and_grey_is_explained() {
    let mut p = Panel {
        u_range: [-1.0, 1.0],
        v_range: [-1.0, 1.0],
        u_label: "du (px)".into(),
        v_label: "dv (px)".into(),
        title: "clipping".into(),
        dots: vec![
            (0.0, 0.0, [0, 0, 255]),
            (5.0, 0.3, [255, 0, 0]),
            (0.2, -3.0, [255, 0, 0]),
        ],
        dot_size: 5,
        width: 300,
        ..Panel::default()
    };
    p.legend(Swatch::Dots([0, 0, 255]), "inside");
    let fig: Figure = p.into();
    let (w, h, rgb) = fig.rgb().unwrap();
    let count = |c: [u8; 3]| rgb.chunks(3).filter(|px| *px == c).count();
    assert!(count([0, 0, 255]) > 10, "the dot inside is drawn");
    assert_eq!(
        count([255, 0, 0]),
        0,
        "dots outside the axes are not drawn ({w} x {h})"
    );
    // The basin figure says what grey means and is in the actuator's coordinates.
    let paper = Scene::paper_scene();
    let ws = paper
        .swarm
        .as_ref()
        .expect("the paper scene has a workspace")
        .workspace
        .clone();
    let g = magswarm::figures::workspace_grid(&ws, 20);
    let values: Vec<f64> = (0..g.nu * g.nv)
        .map(|k| {
            if k % 3 == 0 {
                f64::NAN
            } else {
                k as f64 * 0.01
            }
        })
        .collect();
    let fig = basin_figure(&values, &g, &ws, Some([0.0, 0.0]), "basin");
    let t = check_figure("basin", &fig);
    let ([ul, vl], _) = workspace_axes(&ws.plane);
    assert_eq!(
        (ul.as_str(), vl.as_str()),
        ("x (cm)", "z (cm)"),
        "the paper's workspace is xz"
    );
    for needle in [
        "never converged, or no robot fits",
        "time to converge (s)",
        "x (cm)",
        "z (cm)",
    ] {
        assert!(has(&t, needle), "basin lacks {needle:?}: {t:?}");
    }
}

#[test]
fn formats_parse_and_name_the_bad_one() {
    assert_eq!(
        Format::parse_list("png,svg").unwrap(),
        vec![Format::Png, Format::Svg]
    );
    assert_eq!(Format::parse_list("SVG").unwrap(), vec![Format::Svg]);
    let e = Format::parse_list("png,jpg").unwrap_err();
    assert_says(&e, &["\"jpg\""]);
}

/// `magswarm field` marks the maxima that its map's own |B| shows (display samples above their
/// neighbours, refined in f64): on the f64 |B| of a 300 x 400 view rounded to float32 (flat to
/// the last bit within some 20 um of a shallow maximum, so ties must be handled) and with
/// random relative errors of up to 1e-5 (the GPU kernel's tolerance beyond two magnet sizes;
/// fresh each run), the marked points are those of the independent 61 x 61 f64 scan of
/// `find_convergence_points`, for the default actuator and the paper's (whose hill rises
/// 0.9 uT above its saddle).
#[test]
fn field_map_maxima_from_the_map_are_the_f64_points() {
    use magswarm::analysis::find_convergence_points;
    let mut rng = common::Rng::fresh("field map maxima");
    for scene in [Scene::default_scene(), Scene::paper_scene()] {
        // The default view of `magswarm field`.
        let grid = magswarm::grid::bench_plane(300, 400);
        let reference: Vec<_> =
            find_convergence_points(&scene.actuator, &grid.plane, grid.u_range, grid.v_range, 61)
                .into_iter()
                .filter(|m| !scene.actuator.contains(m.position))
                .collect();
        assert_eq!(reference.len(), 1, "{:?}", scene.name);
        let masked = inside_magnets(&scene.actuator, &grid, (300, 400));
        let exact: Vec<f64> = (0..400)
            .flat_map(|j| (0..300).map(move |i| (i, j)))
            .map(|(i, j)| scene.actuator.field(grid.point(i, j)).b.length())
            .collect();
        let frame = FieldMapFrame::new(
            &scene.actuator,
            scene.name.as_deref(),
            &grid,
            (300, 400),
            "xz-plane",
            "x",
            "z",
        );
        for noise in [0.0, 1e-5] {
            let values: Vec<f64> = exact
                .iter()
                .zip(&masked)
                .map(|(&b, &inside)| {
                    let e = noise * (2.0 * rng.unit() - 1.0);
                    if inside {
                        f64::NAN
                    } else {
                        (b * (1.0 + e)) as f32 as f64
                    }
                })
                .collect();
            let found = frame.maxima(&values);
            assert_eq!(found.len(), reference.len(), "noise {noise}: {found:?}");
            for (f, r) in found.iter().zip(&reference) {
                assert!(
                    (f.position - r.position).length() < 1e-7,
                    "noise {noise}: {:?} against {:?}",
                    f.position,
                    r.position
                );
            }
        }
    }
}
