//! Heat-map figures of a scalar over a plane: axes in physical units, a colour bar with units,
//! a title, optional direction arrows and markers (the style of the paper's Fig. 2-4).

use super::canvas::{viridis, Canvas, Rgb, BLACK, WHITE};

/// Colour scale of a heat map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Linear in the value.
    Linear,
    /// Linear in log10 of the value (values must be positive).
    Log10,
}

/// An arrow drawn over the map: at (u, v) m, along the in-plane direction (du, dv).
#[derive(Debug, Clone, Copy)]
pub struct Arrow {
    /// Position, m.
    pub u: f64,
    /// Position, m.
    pub v: f64,
    /// Direction (normalised when drawn).
    pub du: f64,
    /// Direction.
    pub dv: f64,
    /// Colour.
    pub colour: Rgb,
    /// Length in px.
    pub length: f64,
}

/// Everything a heat map shows. `values` is `nu * nv`, i fastest, j = 0 at `v_range[0]`
/// (the bottom); NaN cells are drawn grey (masked, e.g. inside a magnet). Empty `values` give
/// a white plot area without a colour bar (a vector plot).
#[derive(Debug, Clone)]
pub struct HeatMap<'a> {
    /// Values in SI units.
    pub values: &'a [f64],
    /// Samples along u.
    pub nu: usize,
    /// Samples along v.
    pub nv: usize,
    /// u extent, m.
    pub u_range: [f64; 2],
    /// v extent, m.
    pub v_range: [f64; 2],
    /// Horizontal axis label, e.g. "x (cm)".
    pub u_label: String,
    /// Vertical axis label.
    pub v_label: String,
    /// Title.
    pub title: String,
    /// Colour-bar label with units, e.g. "|B| (mT)".
    pub bar_label: String,
    /// Factor from SI to the bar's units (1e3 for T -> mT).
    pub bar_factor: f64,
    /// Colour scale.
    pub scale: Scale,
    /// Value range in SI units; None = from the data (1st-99th percentile for log scales).
    pub range: Option<[f64; 2]>,
    /// Arrows.
    pub arrows: Vec<Arrow>,
    /// Markers: (u, v, colour).
    pub markers: Vec<(f64, f64, Rgb)>,
    /// Dots (2 x 2 px): (u, v, colour), for scatter plots.
    pub dots: Vec<(f64, f64, Rgb)>,
    /// Factor from the data's units to the axis labels' (100 for m -> cm).
    pub axis_factor: f64,
    /// Height / width of the plot area; `None`: equal scales on both axes (a map).
    pub plot_aspect: Option<f64>,
}

/// "Nice" tick positions covering [lo, hi], about `n` of them.
pub fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if hi.is_nan() || lo.is_nan() || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let start = (lo / step).ceil() as i64;
    let end = (hi / step).floor() as i64;
    (start..=end).map(|k| k as f64 * step).collect()
}

/// Formats a tick value compactly.
pub fn tick_label(v: f64) -> String {
    let v = if v.abs() < 1e-12 { 0.0 } else { v };
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

fn data_range(values: &[f64], scale: Scale) -> [f64; 2] {
    let mut v: Vec<f64> = values
        .iter()
        .copied()
        .filter(|x| x.is_finite() && (scale == Scale::Linear || *x > 0.0))
        .collect();
    if v.is_empty() {
        return [0.0, 1.0];
    }
    v.sort_by(f64::total_cmp);
    let (lo, hi) = match scale {
        Scale::Linear => (v[0], v[v.len() - 1]),
        Scale::Log10 => (v[v.len() / 100], v[(v.len() * 99) / 100]),
    };
    if hi > lo {
        [lo, hi]
    } else {
        [lo, lo + 1e-30f64.max(lo.abs() * 1e-6)]
    }
}

const LEFT: i64 = 96;
const RIGHT: i64 = 150;
const TOP: i64 = 44;
const BOTTOM: i64 = 64;
const MASK: Rgb = [150, 150, 150];

/// Renders the heat map; the plot area keeps the physical aspect ratio, `width` px wide.
pub fn render(h: &HeatMap, width: u32) -> Canvas {
    let du = h.u_range[1] - h.u_range[0];
    let dv = h.v_range[1] - h.v_range[0];
    let pw = width as i64;
    let aspect = h.plot_aspect.unwrap_or(dv / du);
    let ph = ((pw as f64 * aspect).round() as i64).clamp(160, 2 * pw);
    let mut c = Canvas::new(
        (LEFT + pw + RIGHT) as u32,
        (TOP + ph + BOTTOM) as u32,
        WHITE,
    );
    let [lo, hi] = h.range.unwrap_or_else(|| data_range(h.values, h.scale));
    let (tlo, thi) = match h.scale {
        Scale::Linear => (lo, hi),
        Scale::Log10 => (lo.max(1e-300).log10(), hi.max(1e-300).log10()),
    };
    let norm = |v: f64| -> Option<f64> {
        if !v.is_finite() {
            return None;
        }
        let t = match h.scale {
            Scale::Linear => v,
            Scale::Log10 => {
                if v <= 0.0 {
                    return Some(0.0);
                }
                v.log10()
            }
        };
        Some((t - tlo) / (thi - tlo))
    };
    let has_map = !h.values.is_empty();
    // The map, nearest sample per pixel.
    for py in (0..ph).filter(|_| has_map) {
        let j = (((ph - 1 - py) as f64 + 0.5) / ph as f64 * h.nv as f64) as usize;
        for px in 0..pw {
            let i = ((px as f64 + 0.5) / pw as f64 * h.nu as f64) as usize;
            let v = h.values[j.min(h.nv - 1) * h.nu + i.min(h.nu - 1)];
            let col = norm(v).map(viridis).unwrap_or(MASK);
            c.put(LEFT + px, TOP + py, col);
        }
    }
    let to_px = |u: f64, v: f64| {
        (
            LEFT as f64 + (u - h.u_range[0]) / du * pw as f64,
            TOP as f64 + (h.v_range[1] - v) / dv * ph as f64,
        )
    };
    for a in &h.arrows {
        let n = (a.du * a.du + a.dv * a.dv).sqrt();
        if n > 0.0 && n.is_finite() {
            let (x, y) = to_px(a.u, a.v);
            c.arrow(
                x - 0.5 * a.length * a.du / n,
                y + 0.5 * a.length * a.dv / n,
                a.du / n,
                -a.dv / n,
                a.length,
                a.colour,
            );
        }
    }
    for &(u, v, col) in &h.dots {
        let (x, y) = to_px(u, v);
        c.fill_rect(x as i64 - 1, y as i64 - 1, 2, 2, col);
    }
    for &(u, v, col) in &h.markers {
        let (x, y) = to_px(u, v);
        c.line(x - 7.0, y, x + 7.0, y, 3, col);
        c.line(x, y - 7.0, x, y + 7.0, 3, col);
    }
    // Frame and axes (ticks in cm for lengths in m).
    c.outline(LEFT, TOP, pw, ph, BLACK);
    let cm = h.axis_factor;
    for t in nice_ticks(h.u_range[0] * cm, h.u_range[1] * cm, 6) {
        let (x, _) = to_px(t / cm, h.v_range[0]);
        c.line(x, (TOP + ph) as f64, x, (TOP + ph + 5) as f64, 1, BLACK);
        let s = tick_label(t);
        c.text(
            x as i64 - Canvas::text_width(&s, 1) / 2,
            TOP + ph + 9,
            &s,
            1,
            BLACK,
        );
    }
    for t in nice_ticks(h.v_range[0] * cm, h.v_range[1] * cm, 6) {
        let (_, y) = to_px(h.u_range[0], t / cm);
        c.line((LEFT - 5) as f64, y, LEFT as f64, y, 1, BLACK);
        let s = tick_label(t);
        c.text(
            LEFT - 8 - Canvas::text_width(&s, 1),
            y as i64 - 4,
            &s,
            1,
            BLACK,
        );
    }
    c.text(
        LEFT + pw / 2 - Canvas::text_width(&h.u_label, 2) / 2,
        TOP + ph + 30,
        &h.u_label,
        2,
        BLACK,
    );
    c.text_vertical(
        20,
        TOP + ph / 2 + Canvas::text_width(&h.v_label, 2) / 2,
        &h.v_label,
        2,
        BLACK,
    );
    let title_scale = if Canvas::text_width(&h.title, 2) <= LEFT + pw + RIGHT - 10 {
        2
    } else {
        1
    };
    c.text(
        ((LEFT + pw + RIGHT) - Canvas::text_width(&h.title, title_scale)) / 2,
        12,
        &h.title,
        title_scale,
        BLACK,
    );
    if !has_map {
        return c;
    }
    // Colour bar.
    let bx = LEFT + pw + 24;
    let bw = 22;
    for py in 0..ph {
        let t = 1.0 - (py as f64 + 0.5) / ph as f64;
        let col = viridis(t);
        for px in 0..bw {
            c.put(bx + px, TOP + py, col);
        }
    }
    c.outline(bx, TOP, bw, ph, BLACK);
    let bar_y = |t: f64| TOP as f64 + (1.0 - (t - tlo) / (thi - tlo)) * ph as f64;
    let ticks: Vec<(f64, f64)> = match h.scale {
        Scale::Linear => nice_ticks(lo * h.bar_factor, hi * h.bar_factor, 6)
            .into_iter()
            .map(|v| (v / h.bar_factor, v))
            .collect(),
        Scale::Log10 => {
            let (a, b) = (
                (tlo + h.bar_factor.log10()).ceil() as i64,
                (thi + h.bar_factor.log10()).floor() as i64,
            );
            let mut t: Vec<(f64, f64)> = (a..=b)
                .map(|k| (10f64.powi(k as i32) / h.bar_factor, 10f64.powi(k as i32)))
                .collect();
            if t.len() < 2 {
                t = vec![(lo, lo * h.bar_factor), (hi, hi * h.bar_factor)];
            }
            t
        }
    };
    for (si, shown) in ticks {
        let t = match h.scale {
            Scale::Linear => si,
            Scale::Log10 => si.log10(),
        };
        let y = bar_y(t);
        if y < TOP as f64 - 0.5 || y > (TOP + ph) as f64 + 0.5 {
            continue;
        }
        c.line((bx + bw) as f64, y, (bx + bw + 4) as f64, y, 1, BLACK);
        let s = if shown.abs() >= 1e4 || (shown != 0.0 && shown.abs() < 1e-3) {
            format!("{shown:.0e}")
        } else {
            tick_label(shown)
        };
        c.text(bx + bw + 7, y as i64 - 4, &s, 1, BLACK);
    }
    c.text_vertical(
        bx + bw + 64,
        TOP + ph / 2 + Canvas::text_width(&h.bar_label, 2) / 2,
        &h.bar_label,
        2,
        BLACK,
    );
    c
}
