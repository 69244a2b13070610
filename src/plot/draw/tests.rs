//! Tests of `plot::draw`.

use super::*;

fn map(du: f64, dv: f64) -> Panel {
    Panel {
        u_range: [-0.3 * du, 0.7 * du],
        v_range: [0.1, 0.1 + dv],
        width: 620,
        ..Panel::default()
    }
}

/// A map's plot area has the view's aspect to the pixel, whatever its shape within 60:1:
/// the steering figure of Fig. 19 (a 1.5 x 6.5 mm view) drew its bristle posts as
/// ellipses when the height bound squeezed only the height.
#[test]
fn maps_keep_equal_scales() {
    let mut rng = crate::rng::SplitMix64::fresh("maps_keep_equal_scales");
    for _ in 0..500 {
        let aspect = 10f64.powf(3.5 * rng.unit() - 1.75);
        let du = 10f64.powf(-4.0 * rng.unit());
        let (w, h) = plot_size(&map(du, du * aspect));
        assert!(
            (40..=3 * 620).contains(&w) && (8..=4 * 620).contains(&h),
            "{w} x {h}"
        );
        // Rounding of w and of h: at most half a pixel each, the first scaled by aspect.
        let err = (w as f64 * aspect - h as f64).abs();
        assert!(
            err <= 0.5 * aspect + 0.5 + 1e-9,
            "aspect {aspect}: {w} x {h}"
        );
    }
    // Views the height bounds allow keep the panel's width (the figures of before).
    assert_eq!(plot_size(&map(1.0, 1.0)), (620, 620));
    assert_eq!(plot_size(&map(1.0, 1.5)), (620, 930));
    // A tall view is narrower, a flat one wider.
    assert_eq!(plot_size(&map(1.5, 6.5)), (286, 1240));
    assert_eq!(plot_size(&map(8.0, 1.0)), (1280, 160));
    // A plot with its own aspect keeps its width.
    let p = Panel {
        plot_aspect: Some(0.3),
        ..map(1.0, 1.0)
    };
    assert_eq!(plot_size(&p), (620, 186));
}

/// A count axis with `u_ticks` set to its count is labelled at whole numbers only: one goal
/// was labelled -0.4, -0.2, 0, 0.2, 0.4 (steer's error plot of Fig. 15).
#[test]
fn a_count_axis_is_labelled_at_whole_numbers() {
    for n in [1usize, 2, 3, 5, 11, 40] {
        let p = Panel {
            u_range: [-0.5, n as f64 - 0.5],
            // v ticks (1000 to 2000) out of the u range, so the labels in it are u's.
            v_range: [1000.0, 2000.0],
            plot_aspect: Some(0.3),
            u_label: "goal point".into(),
            u_ticks: n.clamp(1, 7),
            ..Panel::default()
        };
        let svg = crate::plot::Figure::column(vec![p]).svg().unwrap();
        let texts: Vec<&str> = svg
            .split("<text")
            .skip(1)
            .filter_map(|t| t.split('>').nth(1)?.split('<').next())
            .collect();
        let ticks: Vec<f64> = texts
            .iter()
            .filter_map(|t| t.parse().ok())
            .filter(|v: &f64| *v >= -0.5 && *v <= n as f64 - 0.5)
            .collect();
        assert!(!ticks.is_empty(), "{n} goals: no tick label in {texts:?}");
        assert!(
            ticks.iter().all(|v| v.fract() == 0.0),
            "{n} goals: {ticks:?}"
        );
    }
}
