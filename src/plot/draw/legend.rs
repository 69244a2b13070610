//! A panel's colour bar (its ticks and labels in the panel's units) and its legend of lines,
//! markers and swatches.

use super::*;

pub(super) fn draw_bar<DB: DrawingBackend>(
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

pub(super) fn draw_swatch<DB: DrawingBackend>(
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

pub(super) fn draw_legend<DB: DrawingBackend>(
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
