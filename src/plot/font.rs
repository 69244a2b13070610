//! The one typeface of every figure: DejaVu Sans, embedded (`assets/fonts/`, Bitstream Vera
//! licence with DejaVu's public-domain changes), so a figure's text is the same on every
//! machine and needs no system fonts (docs/figures.md).

use std::sync::OnceLock;

use ab_glyph::{Font, FontRef};

/// The font file, unmodified. (The licence allows modified copies only under names without
/// "Bitstream" or "Vera"; the SVG subsets of `font_subset` keep "DejaVu Sans", which has neither.)
pub static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The family name plotters looks the font up by, and SVG files name.
pub const FAMILY: &str = "DejaVu Sans";

static REGISTERED: OnceLock<bool> = OnceLock::new();

/// Registers the font with plotters once per process; false if the embedded bytes do not
/// parse (a broken build, never user input).
pub fn register() -> bool {
    *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FAMILY, plotters::style::FontStyle::Normal, DEJAVU_SANS)
            .is_ok()
    })
}

/// SVG `font-size` (the em) for plotters' text size `size`: ab_glyph scales a font so that
/// ascent - descent is `size` px, while CSS sizes the em.
pub fn em_of_size(size: f64) -> f64 {
    // DejaVu Sans: 2048 units per em, ascent - descent 2384 units.
    let ratio = face()
        .and_then(|f| Some(f.units_per_em()? as f64 / f.height_unscaled() as f64))
        .unwrap_or(2048.0 / 2384.0);
    size * ratio
}

/// The width in px of `text` at plotters' text size `size` (its ab_glyph layout: advances
/// plus kerning), for laying a figure out before drawing it.
pub fn text_width(size: f64, text: &str) -> f64 {
    use ab_glyph::ScaleFont;
    let Some(f) = face() else {
        return 0.6 * size * text.chars().count() as f64;
    };
    let f = f.as_scaled(size as f32);
    let mut w = 0f32;
    let mut prev = None;
    for c in text.chars() {
        let g = f.glyph_id(c);
        w += f.h_advance(g);
        if let Some(p) = prev {
            w += f.kern(p, g);
        }
        prev = Some(g);
    }
    w as f64
}

/// The box plotters lays text out by: its width and its size (ascent - descent), px.
pub fn text_box(size: f64, text: &str) -> (u32, u32) {
    (text_width(size, text).ceil() as u32, size.ceil() as u32)
}

/// Splits `text` at spaces into lines no wider than `max_px` (a word wider than that gets
/// a line of its own).
pub fn wrap(size: f64, text: &str, max_px: f64) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        let candidate = if line.is_empty() {
            word.to_string()
        } else {
            format!("{line} {word}")
        };
        if !line.is_empty() && text_width(size, &candidate) > max_px {
            lines.push(std::mem::take(&mut line));
            line = word.to_string();
        } else {
            line = candidate;
        }
    }
    if !line.is_empty() || lines.is_empty() {
        lines.push(line);
    }
    lines
}

/// The embedded font cut down to the glyphs of `chars` (TrueType bytes, `font_subset`), for an
/// SVG's `@font-face`; empty when there is no text or the subset cannot be made (the SVG then
/// names the family and falls back to the viewer's fonts, as before).
pub fn subset(chars: &std::collections::BTreeSet<char>) -> Vec<u8> {
    let Some(f) = face() else { return Vec::new() };
    if chars.iter().all(|c| c.is_whitespace()) {
        return Vec::new();
    }
    super::font_subset::subset(DEJAVU_SANS, chars, |c| f.glyph_id(c).0).unwrap_or_default()
}

/// The parsed font, once per process.
fn face() -> Option<&'static FontRef<'static>> {
    static FACE: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FACE.get_or_init(|| FontRef::try_from_slice(DEJAVU_SANS).ok())
        .as_ref()
}

/// The ascent (above the baseline, positive) of text of plotters' size `size`, px.
pub fn ascent(size: f64) -> f64 {
    use ab_glyph::ScaleFont;
    face()
        .map(|f| f.as_scaled(size as f32).ascent() as f64)
        .unwrap_or(0.8 * size)
}

/// Rasterises `text` with its baseline's left end at (0, 0): `put(x, y, coverage)` for every
/// touched pixel, glyphs placed at their exact advances (with kerning) and bearings.
pub fn rasterize(size: f64, text: &str, mut put: impl FnMut(i32, i32, f32)) {
    use ab_glyph::ScaleFont;
    let Some(f) = face() else { return };
    let scaled = f.as_scaled(size as f32);
    let mut caret = 0f32;
    let mut prev = None;
    for c in text.chars() {
        let id = scaled.glyph_id(c);
        if let Some(p) = prev {
            caret += scaled.kern(p, id);
        }
        prev = Some(id);
        let glyph = id.with_scale_and_position(size as f32, ab_glyph::point(caret, 0.0));
        caret += scaled.h_advance(id);
        if let Some(outline) = f.outline_glyph(glyph) {
            let bb = outline.px_bounds();
            outline
                .draw(|x, y, cov| put(bb.min.x as i32 + x as i32, bb.min.y as i32 + y as i32, cov));
        }
    }
}
