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

mod layout;
mod legend;

pub(crate) use layout::layout;
use layout::*;
use legend::*;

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
    if has_map {
        draw_heat_map(p, b, root, (tlo, thi))?;
    }
    draw_axes(p, b, root)?;
    for line in &p.lines {
        draw_line(root, &fr, line)?;
    }
    for a in &p.arrows {
        draw_arrow_of(root, &fr, a)?;
    }
    draw_dots(p, &fr, root)?;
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

/// The map, nearest sample per pixel, over the plot area; `(tlo, thi)` the colour range as the
/// scale transforms it.
fn draw_heat_map<DB: DrawingBackend>(
    p: &Panel,
    b: &PanelBox,
    root: &DrawingArea<DB, Shift>,
    (tlo, thi): (f64, f64),
) -> DrawResult {
    let (x0, y0) = b.plot_origin();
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
    Ok(())
}

/// The axes: plotters' mesh on an area of exactly the plot plus its label areas.
fn draw_axes<DB: DrawingBackend>(
    p: &Panel,
    b: &PanelBox,
    root: &DrawingArea<DB, Shift>,
) -> DrawResult {
    let (_, y0) = b.plot_origin();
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
    Ok(())
}

/// The panel's dots (robots), squares of 2 px or discs of `dot_size`.
fn draw_dots<DB: DrawingBackend>(
    p: &Panel,
    fr: &Frame,
    root: &DrawingArea<DB, Shift>,
) -> DrawResult {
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
    Ok(())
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

#[cfg(test)]
mod tests;
