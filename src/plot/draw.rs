//! Lays a [`Figure`] out and draws it on any plotters backend: the bitmap backend for PNG and
//! [`SvgBackend`] for SVG run the same code, so both formats show the same figure. plotters
//! draws the axes (ticks, tick labels, axis descriptions); the heat map, colour bar, overlays,
//! titles and legends are drawn here in pixel coordinates of the plot area.
//!
//! The style (`docs/figures.md`): one text size per role, the same in every figure; viridis;
//! grey for masked cells; the colour bar's labels never touch their ticks.

use plotters::coord::Shift;
use plotters::element::{BitMapElement, Circle, PathElement, Polygon, Rectangle};
use plotters::prelude::{ChartBuilder, DrawingArea, DrawingBackend, IntoDrawingArea, IntoFont};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{Color, FontTransform, RGBColor, ShapeStyle, TextStyle};

use super::font::{self, text_width, wrap, FAMILY};
use super::panel::{viridis, Arrow, Line, Panel, Rgb, Scale, Shape, Swatch, MASK};
use super::png::PngBackend;
use super::svg::SvgBackend;
use super::{Figure, FigureError};

/// Title text size, px (plotters' size: ascent - descent).
pub const TITLE: f64 = 20.0;
/// Axis and colour-bar label size.
pub const LABEL: f64 = 17.0;
/// Tick label size.
pub const TICK: f64 = 15.0;
/// Legend text size.
pub const LEGEND: f64 = 15.0;

const MARGIN: u32 = 14;
const Y_LABELS: u32 = 74;
const X_LABELS: u32 = 52;
const BAR_GAP: u32 = 18;
const BAR_W: u32 = 20;
const LEGEND_ROW: u32 = 24;
const SWATCH: u32 = 26;

/// Where one panel goes.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PanelBox {
    x: i32,
    y: i32,
    width: u32,
    title_lines: usize,
    plot_w: u32,
    plot_h: u32,
    right: u32,
    legend_rows: u32,
    /// The colour range (SI), computed once: from the data it takes a pass over the values.
    range: [f64; 2],
}

/// The layout of a figure.
pub(crate) struct Layout {
    pub width: u32,
    pub height: u32,
    boxes: Vec<PanelBox>,
}

/// The plot area's width and height, px. A map (`plot_aspect` None) keeps equal scales on both
/// axes: its height is `width` x the view's aspect within 160 px and twice `width`, and where
/// that bound binds the width gives way instead (a tall view is drawn narrower, a flat one
/// wider, up to three times `width`), so circles stay circles (bristle posts, Fig. 19). Only
/// views more than about 60:1 (width 40 px to 4 x `width` tall, or 3 x `width` to 8 px flat)
/// are drawn off scale. Other plots take `plot_aspect` within the height bounds.
pub(crate) fn plot_size(p: &Panel) -> (u32, u32) {
    let width = p.width.max(80) as f64;
    let (lo, hi) = (160.0, 2.0 * width);
    let du = p.u_range[1] - p.u_range[0];
    let dv = p.v_range[1] - p.v_range[0];
    let aspect = p.plot_aspect.unwrap_or(dv / du);
    let aspect = if aspect.is_finite() && aspect > 0.0 {
        aspect
    } else {
        1.0
    };
    let h = width * aspect;
    if p.plot_aspect.is_some() || (lo..=hi).contains(&h) {
        return (width as u32, h.round().clamp(lo, hi) as u32);
    }
    let w = (h.clamp(lo, hi) / aspect).clamp(40.0, 3.0 * width);
    (
        w.round() as u32,
        (w * aspect).clamp(8.0, 4.0 * width).round() as u32,
    )
}

fn bar_labels(p: &Panel, [lo, hi]: [f64; 2]) -> Vec<(f64, String)> {
    match p.scale {
        Scale::Linear => {
            let t = super::nice_ticks(lo * p.bar_factor, hi * p.bar_factor, 6);
            let labels = super::panel::tick_labels(&t);
            t.iter()
                .zip(labels)
                .map(|(v, s)| (v / p.bar_factor, s))
                .collect()
        }
        Scale::Log10 => {
            let (a, b) = (
                (lo * p.bar_factor).max(1e-300).log10(),
                (hi * p.bar_factor).max(1e-300).log10(),
            );
            // Decades, and 2 and 5 between them when the bar spans less than two.
            let steps: &[f64] = if b - a < 2.0 {
                &[1.0, 2.0, 5.0]
            } else {
                &[1.0]
            };
            let mut out = Vec::new();
            for k in (a.floor() as i32 - 1)..=(b.ceil() as i32) {
                for m in steps {
                    let shown = m * 10f64.powi(k);
                    let t = shown.log10();
                    if t >= a - 1e-9 && t <= b + 1e-9 {
                        out.push((shown / p.bar_factor, super::tick_label(shown)));
                    }
                }
            }
            if out.len() < 3 {
                // Fewer than three of 1, 2, 5 x 10^k on the bar: linear nice ticks instead,
                // placed on the log bar.
                let t = super::nice_ticks(lo * p.bar_factor, hi * p.bar_factor, 5);
                let labels = super::panel::tick_labels(&t);
                out = t
                    .iter()
                    .zip(labels)
                    .filter(|(v, _)| **v > 0.0)
                    .map(|(v, s)| (v / p.bar_factor, s))
                    .collect();
            }
            out
        }
    }
}

fn right_block(p: &Panel, range: [f64; 2]) -> u32 {
    if p.values.is_empty() {
        return MARGIN;
    }
    let widest = bar_labels(p, range)
        .iter()
        .map(|(_, s)| text_width(TICK, s))
        .fold(0.0, f64::max);
    BAR_GAP + BAR_W + 6 + 5 + widest.ceil() as u32 + 12 + LABEL as u32 + MARGIN
}

fn legend_rows(p: &Panel, avail: f64) -> Vec<Vec<usize>> {
    let mut rows: Vec<Vec<usize>> = Vec::new();
    let mut x = 0.0;
    for (k, e) in p.legend.iter().enumerate() {
        let w = (SWATCH + 6) as f64 + text_width(LEGEND, &e.label) + 18.0;
        if rows.is_empty() || (x + w > avail && x > 0.0) {
            rows.push(Vec::new());
            x = 0.0;
        }
        if let Some(r) = rows.last_mut() {
            r.push(k);
        }
        x += w;
    }
    rows
}

fn panel_box(p: &Panel) -> PanelBox {
    let (plot_w, plot_h) = plot_size(p);
    let range = if p.values.is_empty() {
        [0.0, 1.0]
    } else {
        p.colour_range()
    };
    let right = right_block(p, range);
    let width = MARGIN + Y_LABELS + plot_w + right;
    let title_lines = if p.title.is_empty() {
        0
    } else {
        wrap(TITLE, &p.title, (width - 2 * MARGIN) as f64).len()
    };
    let legend_rows = legend_rows(p, (plot_w + Y_LABELS / 2 + right) as f64).len() as u32;
    PanelBox {
        x: 0,
        y: 0,
        width,
        title_lines,
        plot_w,
        plot_h,
        right,
        legend_rows,
        range,
    }
}

impl PanelBox {
    fn title_h(&self) -> u32 {
        MARGIN + self.title_lines as u32 * (TITLE as u32 + 6) + 6
    }
    fn height(&self) -> u32 {
        let legend = if self.legend_rows > 0 {
            self.legend_rows * LEGEND_ROW + 6
        } else {
            0
        };
        self.title_h() + self.plot_h + X_LABELS + legend + MARGIN
    }
    /// Top-left pixel of the plot area.
    fn plot_origin(&self) -> (i32, i32) {
        (
            self.x + (MARGIN + Y_LABELS) as i32,
            self.y + self.title_h() as i32,
        )
    }
}

pub(crate) fn layout(f: &Figure) -> Layout {
    let cols = f.columns.max(1);
    let mut boxes: Vec<PanelBox> = f.panels.iter().map(panel_box).collect();
    let rows = boxes.len().div_ceil(cols);
    let mut col_w = vec![0u32; cols];
    let mut row_h = vec![0u32; rows];
    for (k, b) in boxes.iter().enumerate() {
        col_w[k % cols] = col_w[k % cols].max(b.width);
        row_h[k / cols] = row_h[k / cols].max(b.height());
    }
    for (k, b) in boxes.iter_mut().enumerate() {
        let (c, r) = (k % cols, k / cols);
        b.x = col_w[..c].iter().sum::<u32>() as i32;
        b.y = row_h[..r].iter().sum::<u32>() as i32;
    }
    Layout {
        width: col_w.iter().sum::<u32>().max(1),
        height: row_h.iter().sum::<u32>().max(1),
        boxes,
    }
}

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

fn text_style(size: f64) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&RGBColor(0, 0, 0))
}

type DrawResult = Result<(), FigureError>;

fn err<E: std::fmt::Debug>(e: E) -> FigureError {
    FigureError::Draw(format!("{e:?}"))
}

pub(crate) fn rgb_image(f: &Figure) -> Result<(u32, u32, Vec<u8>), FigureError> {
    if !font::register() {
        return Err(FigureError::Font);
    }
    let l = layout(f);
    let mut buf = vec![255u8; (l.width * l.height * 3) as usize];
    {
        let root = PngBackend(plotters::backend::BitMapBackend::with_buffer(
            &mut buf,
            (l.width, l.height),
        ))
        .into_drawing_area();
        draw_figure(f, &l, &root)?;
        root.present().map_err(err)?;
    }
    Ok((l.width, l.height, buf))
}

pub(crate) fn svg(f: &Figure) -> Result<String, FigureError> {
    if !font::register() {
        return Err(FigureError::Font);
    }
    let l = layout(f);
    let mut body = super::svg::SvgBody::default();
    {
        let root = SvgBackend::new(l.width, l.height, &mut body).into_drawing_area();
        draw_figure(f, &l, &root)?;
        root.present().map_err(err)?;
    }
    Ok(SvgBackend::document(l.width, l.height, &body))
}

fn draw_figure<DB: DrawingBackend>(
    f: &Figure,
    l: &Layout,
    root: &DrawingArea<DB, Shift>,
) -> DrawResult {
    root.fill(&RGBColor(255, 255, 255)).map_err(err)?;
    for (p, b) in f.panels.iter().zip(&l.boxes) {
        draw_panel(p, b, root)?;
    }
    Ok(())
}

/// The colour of a value: viridis over the range, `above` past `top` (SI), grey for NaN.
fn colour_of(p: &Panel, lo: f64, hi: f64, top: f64, v: f64) -> [u8; 3] {
    if !v.is_finite() {
        return MASK;
    }
    if let Some(a) = p.above {
        if v > top {
            return a;
        }
    }
    let t = match p.scale {
        Scale::Linear => v,
        Scale::Log10 => {
            if v <= 0.0 {
                return viridis(0.0);
            }
            v.log10()
        }
    };
    viridis((t - lo) / (hi - lo))
}

fn transformed_range(p: &Panel, [lo, hi]: [f64; 2]) -> (f64, f64) {
    match p.scale {
        Scale::Linear => (lo, hi),
        Scale::Log10 => (lo.max(1e-300).log10(), hi.max(1e-300).log10()),
    }
}

struct Frame {
    x0: i32,
    y0: i32,
    w: u32,
    h: u32,
    u: [f64; 2],
    v: [f64; 2],
}

impl Frame {
    fn px(&self, u: f64, v: f64) -> (f64, f64) {
        (
            self.x0 as f64 + (u - self.u[0]) / (self.u[1] - self.u[0]) * self.w as f64,
            self.y0 as f64 + (self.v[1] - v) / (self.v[1] - self.v[0]) * self.h as f64,
        )
    }
    fn inside(&self, (x, y): (f64, f64)) -> bool {
        x >= self.x0 as f64 - 0.5
            && x <= (self.x0 + self.w as i32) as f64 + 0.5
            && y >= self.y0 as f64 - 0.5
            && y <= (self.y0 + self.h as i32) as f64 + 0.5
    }
}

fn ipt((x, y): (f64, f64)) -> (i32, i32) {
    (x.round() as i32, y.round() as i32)
}

fn draw_arrow<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (cx, cy): (f64, f64),
    (dx, dy): (f64, f64),
    len: f64,
    colour: [u8; 3],
    width: u32,
) -> DrawResult {
    let (tx, ty) = (cx - 0.5 * len * dx, cy - 0.5 * len * dy);
    let (hx, hy) = (cx + 0.5 * len * dx, cy + 0.5 * len * dy);
    let head = (0.4 * len).clamp(3.0, 7.0);
    let (nx, ny) = (-dy, dx);
    let base = (hx - head * dx, hy - head * dy);
    let style = ShapeStyle {
        color: rgb(colour).to_rgba(),
        filled: false,
        stroke_width: width,
    };
    root.draw(&PathElement::new(vec![ipt((tx, ty)), ipt(base)], style))
        .map_err(err)?;
    root.draw(&Polygon::new(
        vec![
            ipt((hx, hy)),
            ipt((base.0 + 0.45 * head * nx, base.1 + 0.45 * head * ny)),
            ipt((base.0 - 0.45 * head * nx, base.1 - 0.45 * head * ny)),
        ],
        rgb(colour).filled(),
    ))
    .map_err(err)
}

fn draw_marker<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    colour: [u8; 3],
    shape: Shape,
) -> DrawResult {
    let line = |a: (i32, i32), b: (i32, i32), c: RGBColor, w: u32| {
        root.draw(&PathElement::new(
            vec![a, b],
            ShapeStyle {
                color: c.to_rgba(),
                filled: false,
                stroke_width: w,
            },
        ))
        .map_err(err)
    };
    let black = RGBColor(0, 0, 0);
    match shape {
        Shape::Plus => {
            line((x - 9, y), (x + 9, y), black, 5)?;
            line((x, y - 9), (x, y + 9), black, 5)?;
            line((x - 8, y), (x + 8, y), rgb(colour), 3)?;
            line((x, y - 8), (x, y + 8), rgb(colour), 3)
        }
        Shape::Cross => {
            line((x - 7, y - 7), (x + 7, y + 7), black, 5)?;
            line((x - 7, y + 7), (x + 7, y - 7), black, 5)?;
            line((x - 6, y - 6), (x + 6, y + 6), rgb(colour), 3)?;
            line((x - 6, y + 6), (x + 6, y - 6), rgb(colour), 3)
        }
        Shape::Disc => {
            root.draw(&Circle::new((x, y), 6, black.filled()))
                .map_err(err)?;
            root.draw(&Circle::new((x, y), 4, rgb(colour).filled()))
                .map_err(err)
        }
    }
}

#[expect(clippy::too_many_lines, reason = "still to split")]
fn draw_panel<DB: DrawingBackend>(
    p: &Panel,
    b: &PanelBox,
    root: &DrawingArea<DB, Shift>,
) -> DrawResult {
    let (x0, y0) = b.plot_origin();
    let fr = Frame {
        x0,
        y0,
        w: b.plot_w,
        h: b.plot_h,
        u: p.u_range,
        v: p.v_range,
    };
    let has_map = !p.values.is_empty() && p.nu * p.nv == p.values.len();
    let (tlo, thi) = transformed_range(p, b.range);
    // The map, nearest sample per pixel.
    if has_map {
        let top = b.range[1];
        let (w, h) = (b.plot_w as usize, b.plot_h as usize);
        // Each sample's colour once (the logarithm and the colour map are most of the raster's
        // cost, and a sample covers about (w / nu) x (h / nv) pixels), then the nearest sample
        // of each pixel by index tables; rows in parallel. The same bytes as a colour per pixel.
        use rayon::prelude::*;
        let colours: Vec<[u8; 3]> = p
            .values
            .par_iter()
            .with_min_len(4096)
            .map(|&v| colour_of(p, tlo, thi, top, v))
            .collect();
        let columns: Vec<usize> = (0..w)
            .map(|px| (((px as f64 + 0.5) / w as f64 * p.nu as f64) as usize).min(p.nu - 1))
            .collect();
        let mut buf = vec![0u8; w * h * 3];
        buf.par_chunks_mut(w * 3).enumerate().for_each(|(py, row)| {
            let j = ((((h - 1 - py) as f64 + 0.5) / h as f64 * p.nv as f64) as usize).min(p.nv - 1);
            let samples = &colours[j * p.nu..(j + 1) * p.nu];
            for (out, &i) in row.chunks_exact_mut(3).zip(&columns) {
                out.copy_from_slice(&samples[i]);
            }
        });
        let el = BitMapElement::with_owned_buffer((x0, y0), (b.plot_w, b.plot_h), buf)
            .ok_or_else(|| FigureError::Draw("heat-map buffer size".into()))?;
        root.draw(&el).map_err(err)?;
    }
    // Axes: plotters' mesh on an area of exactly the plot plus its label areas.
    let axes = root.clone().shrink(
        (b.x + MARGIN as i32, y0),
        (Y_LABELS + b.plot_w, b.plot_h + X_LABELS),
    );
    let f = p.axis_factor;
    let mut chart = ChartBuilder::on(&axes)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(
            p.u_range[0] * f..p.u_range[1] * f,
            p.v_range[0] * f..p.v_range[1] * f,
        )
        .map_err(err)?;
    let fmt = |v: &f64| super::tick_label(*v);
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(p.u_ticks.max(1))
        .y_labels(7)
        .x_label_formatter(&fmt)
        .y_label_formatter(&fmt)
        .label_style(text_style(TICK))
        .axis_desc_style(text_style(LABEL))
        .x_desc(p.u_label.as_str())
        .y_desc(p.v_label.as_str())
        .draw()
        .map_err(err)?;
    for line in &p.lines {
        draw_line(root, &fr, line)?;
    }
    for a in &p.arrows {
        draw_arrow_of(root, &fr, a)?;
    }
    for &(u, v, c) in &p.dots {
        let q = fr.px(u, v);
        if fr.inside(q) {
            let (x, y) = ipt(q);
            if p.dot_size <= 2 {
                root.draw(&Rectangle::new([(x - 1, y - 1), (x, y)], rgb(c).filled()))
                    .map_err(err)?;
            } else {
                root.draw(&Circle::new((x, y), p.dot_size / 2, rgb(c).filled()))
                    .map_err(err)?;
            }
        }
    }
    for line in &p.overlay {
        draw_line(root, &fr, line)?;
    }
    for m in &p.markers {
        let q = fr.px(m.u, m.v);
        if fr.inside(q) {
            draw_marker(root, ipt(q), m.colour, m.shape)?;
        }
    }
    let frame_style = ShapeStyle {
        color: RGBColor(0, 0, 0).to_rgba(),
        filled: false,
        stroke_width: 1,
    };
    root.draw(&Rectangle::new(
        [(x0, y0), (x0 + b.plot_w as i32, y0 + b.plot_h as i32)],
        frame_style,
    ))
    .map_err(err)?;
    if has_map {
        draw_bar(p, b, root, (tlo, thi))?;
    }
    // Title, centred over the panel, wrapped to its width.
    let lines = wrap(TITLE, &p.title, (b.width - 2 * MARGIN) as f64);
    for (k, line) in lines.iter().enumerate().filter(|_| !p.title.is_empty()) {
        root.draw_text(
            line,
            &text_style(TITLE).pos(Pos::new(HPos::Center, VPos::Top)),
            (
                b.x + b.width as i32 / 2,
                b.y + (MARGIN + k as u32 * (TITLE as u32 + 6)) as i32,
            ),
        )
        .map_err(err)?;
    }
    draw_legend(p, b, root)
}

/// A polyline, clipped to the plot area: a point outside ends the piece.
fn draw_line<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fr: &Frame,
    line: &Line,
) -> DrawResult {
    let style = ShapeStyle {
        color: rgb(line.colour).to_rgba(),
        filled: false,
        stroke_width: line.width,
    };
    let mut piece: Vec<(i32, i32)> = Vec::new();
    for q in &line.points {
        let px = fr.px(q[0], q[1]);
        if fr.inside(px) && q[0].is_finite() && q[1].is_finite() {
            piece.push(ipt(px));
        } else {
            if piece.len() > 1 {
                root.draw(&PathElement::new(std::mem::take(&mut piece), style))
                    .map_err(err)?;
            }
            piece.clear();
        }
    }
    if piece.len() > 1 {
        root.draw(&PathElement::new(piece, style)).map_err(err)?;
    }
    Ok(())
}

fn draw_arrow_of<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fr: &Frame,
    a: &Arrow,
) -> DrawResult {
    // Direction in pixels: data u right, v up; the scales of u and v may differ.
    let (sx, sy) = (
        fr.w as f64 / (fr.u[1] - fr.u[0]),
        fr.h as f64 / (fr.v[1] - fr.v[0]),
    );
    let (dx, dy) = (a.du * sx, -a.dv * sy);
    let n = (dx * dx + dy * dy).sqrt();
    let c = fr.px(a.u, a.v);
    if n > 0.0 && n.is_finite() && fr.inside(c) {
        draw_arrow(root, c, (dx / n, dy / n), a.length, a.colour, 1)?;
    }
    Ok(())
}

fn draw_bar<DB: DrawingBackend>(
    p: &Panel,
    b: &PanelBox,
    root: &DrawingArea<DB, Shift>,
    (tlo, thi): (f64, f64),
) -> DrawResult {
    let (x0, y0) = b.plot_origin();
    let bx = x0 + (b.plot_w + BAR_GAP) as i32;
    let h = b.plot_h as usize;
    let mut buf = vec![0u8; BAR_W as usize * h * 3];
    for py in 0..h {
        let c = viridis(1.0 - (py as f64 + 0.5) / h as f64);
        for px in 0..BAR_W as usize {
            buf[(py * BAR_W as usize + px) * 3..(py * BAR_W as usize + px) * 3 + 3]
                .copy_from_slice(&c);
        }
    }
    let el = BitMapElement::with_owned_buffer((bx, y0), (BAR_W, b.plot_h), buf)
        .ok_or_else(|| FigureError::Draw("colour-bar buffer size".into()))?;
    root.draw(&el).map_err(err)?;
    let black = ShapeStyle {
        color: RGBColor(0, 0, 0).to_rgba(),
        filled: false,
        stroke_width: 1,
    };
    root.draw(&Rectangle::new(
        [(bx, y0), (bx + BAR_W as i32, y0 + b.plot_h as i32)],
        black,
    ))
    .map_err(err)?;
    let mut last_y = f64::NEG_INFINITY;
    let ticks = bar_labels(p, b.range);
    // Top to bottom, so that a label that would touch the one above is left out.
    let mut placed: Vec<(f64, &String)> = ticks
        .iter()
        .filter_map(|(si, s)| {
            let t = match p.scale {
                Scale::Linear => *si,
                Scale::Log10 => si.max(1e-300).log10(),
            };
            let y = y0 as f64 + (1.0 - (t - tlo) / (thi - tlo)) * b.plot_h as f64;
            (y >= y0 as f64 - 0.5 && y <= (y0 + b.plot_h as i32) as f64 + 0.5).then_some((y, s))
        })
        .collect();
    placed.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (y, s) in placed {
        let yi = y.round() as i32;
        root.draw(&PathElement::new(
            vec![(bx + BAR_W as i32, yi), (bx + BAR_W as i32 + 6, yi)],
            black,
        ))
        .map_err(err)?;
        if y - last_y < TICK + 3.0 {
            continue;
        }
        last_y = y;
        root.draw_text(
            s,
            &text_style(TICK).pos(Pos::new(HPos::Left, VPos::Center)),
            (bx + BAR_W as i32 + 11, yi),
        )
        .map_err(err)?;
    }
    let label_x = (b.x as u32 + b.width - MARGIN - LABEL as u32 / 2) as i32;
    root.draw_text(
        &p.bar_label,
        &text_style(LABEL)
            .transform(FontTransform::Rotate270)
            .pos(Pos::new(HPos::Center, VPos::Center)),
        (label_x, y0 + b.plot_h as i32 / 2),
    )
    .map_err(err)
}

fn draw_swatch<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: Swatch,
    (x, y): (i32, i32),
) -> DrawResult {
    let w = SWATCH as i32;
    // A light line, arrow or dots (drawn over the map) gets the map's dark end behind it, so
    // that it shows on the white page.
    let light = |c: Rgb| c.iter().map(|&v| v as u32).sum::<u32>() > 3 * 190;
    let behind = match s {
        Swatch::Line(c) | Swatch::Arrow(c) | Swatch::Dots(c) => light(c),
        _ => false,
    };
    if behind {
        root.draw(&Rectangle::new(
            [(x - 2, y - 8), (x + w + 2, y + 8)],
            rgb(viridis(0.1)).filled(),
        ))
        .map_err(err)?;
    }
    match s {
        Swatch::Line(c) => root
            .draw(&PathElement::new(
                vec![(x, y), (x + w, y)],
                ShapeStyle {
                    color: rgb(c).to_rgba(),
                    filled: false,
                    stroke_width: 2,
                },
            ))
            .map_err(err),
        Swatch::Marker(c, shape) => draw_marker(root, (x + w / 2, y), c, shape),
        Swatch::Arrow(c) => draw_arrow(
            root,
            ((x + w / 2) as f64, y as f64),
            (1.0, 0.0),
            w as f64,
            c,
            1,
        ),
        Swatch::Patch(c) => {
            root.draw(&Rectangle::new(
                [(x + 4, y - 8), (x + w - 4, y + 8)],
                rgb(c).filled(),
            ))
            .map_err(err)?;
            root.draw(&Rectangle::new(
                [(x + 4, y - 8), (x + w - 4, y + 8)],
                ShapeStyle {
                    color: RGBColor(0, 0, 0).to_rgba(),
                    filled: false,
                    stroke_width: 1,
                },
            ))
            .map_err(err)
        }
        Swatch::Dots(c) => {
            for k in 0..4 {
                let xx = x + 3 + k * (w - 6) / 3;
                root.draw(&Rectangle::new(
                    [(xx - 1, y - 1), (xx + 1, y + 1)],
                    rgb(c).filled(),
                ))
                .map_err(err)?;
            }
            Ok(())
        }
    }
}

fn draw_legend<DB: DrawingBackend>(
    p: &Panel,
    b: &PanelBox,
    root: &DrawingArea<DB, Shift>,
) -> DrawResult {
    if p.legend.is_empty() {
        return Ok(());
    }
    let (_, y0) = b.plot_origin();
    let top = y0 + (b.plot_h + X_LABELS) as i32 + 4;
    let left = b.x + (MARGIN + Y_LABELS / 2) as i32;
    let rows = legend_rows(p, (b.plot_w + Y_LABELS / 2 + b.right) as f64);
    for (r, row) in rows.iter().enumerate() {
        let y = top + (r as u32 * LEGEND_ROW + LEGEND_ROW / 2) as i32;
        let mut x = left;
        for &k in row {
            let e = &p.legend[k];
            draw_swatch(root, e.swatch, (x, y))?;
            let tx = x + (SWATCH + 6) as i32;
            root.draw_text(
                &e.label,
                &text_style(LEGEND).pos(Pos::new(HPos::Left, VPos::Center)),
                (tx, y),
            )
            .map_err(err)?;
            x = tx + (text_width(LEGEND, &e.label) + 18.0).round() as i32;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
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
}
