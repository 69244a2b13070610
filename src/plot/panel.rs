//! What one panel of a figure shows, in physical units: a heat map of a scalar over a plane
//! (or none: a vector or scatter plot), with arrows, markers, dots, lines and a legend. The
//! drawing (`draw.rs`) turns it into pixels or SVG; nothing here knows about either.

/// An RGB colour.
pub type Rgb = [u8; 3];

/// Colour scale of a heat map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    /// Linear in the value.
    #[default]
    Linear,
    /// Linear in log10 of the value (values must be positive).
    Log10,
}

/// An arrow over the map: centred at (u, v) (data units), along (du, dv), `length` px long.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arrow {
    /// Centre, data units.
    pub u: f64,
    /// Centre, data units.
    pub v: f64,
    /// Direction (normalised when drawn).
    pub du: f64,
    /// Direction.
    pub dv: f64,
    /// Colour.
    pub colour: Rgb,
    /// Length, px.
    pub length: f64,
}

/// The shape of a marker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// A "+".
    Plus,
    /// A "x".
    Cross,
    /// A filled circle with a black rim.
    Disc,
}

/// A marker at a point (data units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker {
    /// Position.
    pub u: f64,
    /// Position.
    pub v: f64,
    /// Colour.
    pub colour: Rgb,
    /// Shape.
    pub shape: Shape,
}

/// A polyline (data units), e.g. a contour or a path.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// Points (u, v).
    pub points: Vec<[f64; 2]>,
    /// Colour.
    pub colour: Rgb,
    /// Width, px.
    pub width: u32,
}

/// How a legend entry is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Swatch {
    /// A short line.
    Line(Rgb),
    /// A marker.
    Marker(Rgb, Shape),
    /// An arrow.
    Arrow(Rgb),
    /// A filled square (a colour of the map, e.g. masked cells).
    Patch(Rgb),
    /// Three dots.
    Dots(Rgb),
}

/// One legend entry.
#[derive(Debug, Clone, PartialEq)]
pub struct LegendEntry {
    /// Its swatch.
    pub swatch: Swatch,
    /// What it means.
    pub label: String,
}

/// The grey of masked (NaN) cells.
pub const MASK: Rgb = [150, 150, 150];

/// Everything one panel shows. `values` is `nu * nv`, i fastest, j = 0 at `v_range[0]` (the
/// bottom); NaN cells are drawn grey (`MASK`; say what grey means in the legend). Empty
/// `values` give a white plot area without a colour bar.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Values in SI units.
    pub values: Vec<f64>,
    /// Samples along u.
    pub nu: usize,
    /// Samples along v.
    pub nv: usize,
    /// u extent, data units (m for maps).
    pub u_range: [f64; 2],
    /// v extent.
    pub v_range: [f64; 2],
    /// Horizontal axis label with units, e.g. "x (cm)".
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
    /// Colour of values above the range, if not the top colour (with its legend entry).
    pub above: Option<Rgb>,
    /// Arrows.
    pub arrows: Vec<Arrow>,
    /// Markers.
    pub markers: Vec<Marker>,
    /// Dots: (u, v, colour), for paths (2 px squares) and scatter plots.
    pub dots: Vec<(f64, f64, Rgb)>,
    /// Diameter of a dot, px: 2 draws squares (paths), more draws discs (scatter plots).
    pub dot_size: u32,
    /// Lines, drawn under the dots (contours, outlines).
    pub lines: Vec<Line>,
    /// Lines drawn over the dots (a planned path over the paths that follow it).
    pub overlay: Vec<Line>,
    /// Legend entries, drawn below the axes.
    pub legend: Vec<LegendEntry>,
    /// Factor from the data's units to the axis labels' (100 for m -> cm).
    pub axis_factor: f64,
    /// Height / width of the plot area; `None`: equal scales on both axes (a map).
    pub plot_aspect: Option<f64>,
    /// Width of the plot area, px.
    pub width: u32,
    /// At most this many labelled ticks on the u axis (plotters picks round steps): a count
    /// axis (goal 0, 1, 2, ...) sets it to its count, so that it is labelled at whole numbers.
    pub u_ticks: usize,
}

impl Default for Panel {
    fn default() -> Self {
        Self {
            values: Vec::new(),
            nu: 1,
            nv: 1,
            u_range: [0.0, 1.0],
            v_range: [0.0, 1.0],
            u_label: String::new(),
            v_label: String::new(),
            title: String::new(),
            bar_label: String::new(),
            bar_factor: 1.0,
            scale: Scale::Linear,
            range: None,
            above: None,
            arrows: Vec::new(),
            markers: Vec::new(),
            dots: Vec::new(),
            dot_size: 2,
            lines: Vec::new(),
            overlay: Vec::new(),
            legend: Vec::new(),
            axis_factor: 1.0,
            plot_aspect: None,
            width: 560,
            u_ticks: 7,
        }
    }
}

impl Panel {
    /// Adds a legend entry.
    pub fn legend(&mut self, swatch: Swatch, label: impl Into<String>) {
        self.legend.push(LegendEntry {
            swatch,
            label: label.into(),
        });
    }

    /// Every text the panel draws besides tick labels (title, axis and bar labels, legend),
    /// for tests and for the figure's manifest.
    pub fn texts(&self) -> Vec<String> {
        let mut t = vec![
            self.title.clone(),
            self.u_label.clone(),
            self.v_label.clone(),
        ];
        if !self.values.is_empty() {
            t.push(self.bar_label.clone());
        }
        t.extend(self.legend.iter().map(|e| e.label.clone()));
        t.retain(|s| !s.is_empty());
        t
    }

    /// The value range the colours span, SI units.
    pub fn colour_range(&self) -> [f64; 2] {
        self.range
            .unwrap_or_else(|| data_range(&self.values, self.scale))
    }
}

/// "Nice" tick positions covering [lo, hi], about `n` of them (steps 1, 2, 2.5, 5 x 10^k).
pub fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(hi.is_finite() && lo.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let start = (lo / step - 1e-9).ceil() as i64;
    let end = (hi / step + 1e-9).floor() as i64;
    (start..=end).map(|k| k as f64 * step).collect()
}

/// A tick value, compactly ("0.25", "3", "1e-05"); never "-0".
pub fn tick_label(v: f64) -> String {
    let v = if v.abs() < 1e-12 { 0.0 } else { v };
    if v != 0.0 && (v.abs() >= 1e5 || v.abs() < 1e-3) {
        return format!("{v:.0e}");
    }
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// Labels for a list of linear ticks: the fewest decimals that print every tick exactly
/// (to a thousandth of the step), so that close ticks never print alike.
pub fn tick_labels(ticks: &[f64]) -> Vec<String> {
    let step = ticks
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(f64::INFINITY, f64::min);
    if !step.is_finite() || step <= 0.0 {
        return ticks.iter().map(|&t| tick_label(t)).collect();
    }
    let big = ticks.iter().any(|t| t.abs() >= 1e5);
    let small = ticks.iter().all(|t| t.abs() < 1e-3);
    if big || small {
        return ticks.iter().map(|&t| tick_label(t)).collect();
    }
    for d in 0..=12usize {
        let exact = ticks.iter().all(|&t| {
            let s = format!("{t:.d$}");
            s.parse::<f64>().is_ok_and(|p| (p - t).abs() <= 1e-3 * step)
        });
        if exact {
            return ticks
                .iter()
                .map(|&t| {
                    let s = format!("{t:.d$}");
                    if s.trim_start_matches('-')
                        .chars()
                        .all(|c| c == '0' || c == '.')
                    {
                        format!("{:.d$}", 0.0)
                    } else {
                        s
                    }
                })
                .collect();
        }
    }
    ticks.iter().map(|&t| tick_label(t)).collect()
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
    // Percentiles by selection (linear time: a map has up to 10^6 values).
    let n = v.len();
    let (lo, hi) = match scale {
        Scale::Linear => (
            v.iter().copied().fold(f64::INFINITY, f64::min),
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        ),
        Scale::Log10 => {
            let lo = *v.select_nth_unstable_by(n / 100, f64::total_cmp).1;
            let hi = *v.select_nth_unstable_by((n * 99) / 100, f64::total_cmp).1;
            (lo, hi)
        }
    };
    if hi > lo {
        [lo, hi]
    } else {
        [lo, lo + 1e-30f64.max(lo.abs() * 1e-6)]
    }
}

/// Entries of the viridis table: a step of 1/4095 in t moves a channel by at most 0.1 of a
/// level (the fit's steepest channel changes by about 380 levels over t in [0, 1]), so a
/// looked-up colour is the fitted one or one level beside it where the fit rounds.
const VIRIDIS_TABLE: usize = 4096;

/// The viridis colour map at t in [0, 1] (NaN reads as 0), from a table of the polynomial fit
/// ([`viridis_fit`]): a heat map colours 10^5-10^6 samples, and the table costs a few
/// nanoseconds a sample where the fit costs about 60 (docs/figures.md, "Cost").
pub fn viridis(t: f64) -> Rgb {
    static TABLE: std::sync::OnceLock<Vec<Rgb>> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(|| {
        (0..VIRIDIS_TABLE)
            .map(|k| viridis_fit(k as f64 / (VIRIDIS_TABLE - 1) as f64))
            .collect()
    });
    // `as usize` saturates: NaN and t < 0 give 0, t > 1 the last entry.
    let k = (t * (VIRIDIS_TABLE - 1) as f64 + 0.5) as usize;
    table[k.min(VIRIDIS_TABLE - 1)]
}

/// The viridis colour map at t in [0, 1] (polynomial fit by M. Zucker, CC0).
pub fn viridis_fit(t: f64) -> Rgb {
    let t = t.clamp(0.0, 1.0);
    let c: [[f64; 3]; 7] = [
        [
            0.277_727_327_223_417_7,
            0.005_407_344_544_966_578,
            0.334_099_805_335_306_1,
        ],
        [
            0.105_093_043_108_577_4,
            1.404_613_529_898_575,
            1.384_590_162_594_685,
        ],
        [
            -0.330_861_828_725_556_3,
            0.214_847_559_468_213,
            0.095_095_163_028_236_59,
        ],
        [
            -4.634_230_498_983_486,
            -5.799_100_973_351_585,
            -19.332_440_956_279_87,
        ],
        [
            6.228_269_936_347_081,
            14.179_933_366_805_09,
            56.690_552_600_681_05,
        ],
        [
            4.776_384_997_670_288,
            -13.745_145_377_746_01,
            -65.353_032_633_372_34,
        ],
        [
            -5.435_455_855_934_631,
            4.645_852_612_178_535,
            26.312_435_249_583_2,
        ],
    ];
    let mut out = [0u8; 3];
    for k in 0..3 {
        let mut v = c[6][k];
        for i in (0..6).rev() {
            v = v * t + c[i][k];
        }
        out[k] = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_table_is_the_fit_within_one_level() {
        let mut rng = crate::rng::SplitMix64::fresh("viridis table");
        let mut off_by_one = 0;
        for k in 0..100_000 {
            let t = if k < 3 { k as f64 / 2.0 } else { rng.unit() };
            let (a, b) = (viridis(t), viridis_fit(t));
            for c in 0..3 {
                let d = (a[c] as i32 - b[c] as i32).abs();
                assert!(d <= 1, "t = {t}: table {a:?}, fit {b:?}");
                off_by_one += d;
            }
        }
        // The ends are exact, and a one-level step is rare (the fit is near a rounding edge).
        assert_eq!(viridis(0.0), viridis_fit(0.0));
        assert_eq!(viridis(1.0), viridis_fit(1.0));
        assert_eq!(viridis(-3.0), viridis_fit(0.0));
        assert_eq!(viridis(7.0), viridis_fit(1.0));
        assert_eq!(viridis(f64::NAN), viridis_fit(0.0));
        assert!(off_by_one < 30_000, "{off_by_one} channels one level off");
    }

    #[test]
    fn ticks_are_nice_and_cover_the_range() {
        assert_eq!(
            nice_ticks(0.0, 1.0, 5),
            vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]
        );
        let t = nice_ticks(-1.5, 1.5, 6);
        assert_eq!(t.first(), Some(&-1.5));
        assert_eq!(t.last(), Some(&1.5));
        assert_eq!(tick_label(-1e-13), "0");
        assert_eq!(tick_label(-1e-10), "-1e-10");
        assert_eq!(tick_label(2.50), "2.5");
        assert_eq!(tick_label(1e-5), "1e-5");
        let close = nice_ticks(0.32285, 0.32382, 5);
        let labels = tick_labels(&close);
        assert_eq!(
            labels,
            vec!["0.3230", "0.3232", "0.3234", "0.3236", "0.3238"]
        );
        assert_eq!(tick_labels(&[-0.5, 0.0, 0.5]), vec!["-0.5", "0.0", "0.5"]);
    }
}
