//! Where a figure's panels go: each panel's plot area, colour bar and legend rows, and the
//! figure's grid of panels.

use super::*;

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

pub(super) fn bar_labels(p: &Panel, [lo, hi]: [f64; 2]) -> Vec<(f64, String)> {
    match p.scale {
        Scale::Linear => {
            let t = crate::plot::nice_ticks(lo * p.bar_factor, hi * p.bar_factor, 6);
            let labels = crate::plot::panel::tick_labels(&t);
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
                        out.push((shown / p.bar_factor, crate::plot::tick_label(shown)));
                    }
                }
            }
            if out.len() < 3 {
                // Fewer than three of 1, 2, 5 x 10^k on the bar: linear nice ticks instead,
                // placed on the log bar.
                let t = crate::plot::nice_ticks(lo * p.bar_factor, hi * p.bar_factor, 5);
                let labels = crate::plot::panel::tick_labels(&t);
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

pub(super) fn right_block(p: &Panel, range: [f64; 2]) -> u32 {
    if p.values.is_empty() {
        return MARGIN;
    }
    let widest = bar_labels(p, range)
        .iter()
        .map(|(_, s)| text_width(TICK, s))
        .fold(0.0, f64::max);
    BAR_GAP + BAR_W + 6 + 5 + widest.ceil() as u32 + 12 + LABEL as u32 + MARGIN
}

pub(super) fn legend_rows(p: &Panel, avail: f64) -> Vec<Vec<usize>> {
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

pub(super) fn panel_box(p: &Panel) -> PanelBox {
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
    pub(super) fn title_h(&self) -> u32 {
        MARGIN + self.title_lines as u32 * (TITLE as u32 + 6) + 6
    }
    pub(super) fn height(&self) -> u32 {
        let legend = if self.legend_rows > 0 {
            self.legend_rows * LEGEND_ROW + 6
        } else {
            0
        };
        self.title_h() + self.plot_h + X_LABELS + legend + MARGIN
    }
    /// Top-left pixel of the plot area.
    pub(super) fn plot_origin(&self) -> (i32, i32) {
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
