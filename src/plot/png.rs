//! The PNG side: plotters' bitmap backend, with text drawn by `font::rasterize` (exact glyph
//! bearings and kerning; plotters' own ab_glyph path drops each glyph's left bearing, which
//! spaces "1", "," and "m T" unevenly) and placed by the same anchor rule as the SVG text.

use plotters::prelude::BitMapBackend;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
};

use super::font;

/// Where text goes relative to its anchor point, before rotation: the left end of the
/// baseline is (`dx`, `dy`) from the anchor (shared with the SVG backend).
pub(crate) fn text_offset<T: BackendTextStyle>(style: &T, text: &str) -> (f64, f64) {
    let size = style.size();
    let w = font::text_width(size, text);
    let dx = match style.anchor().h_pos {
        HPos::Left => 0.0,
        HPos::Center => -0.5 * w,
        HPos::Right => -w,
    };
    // The box is `size` tall (ascent - descent); its top is the ascent above the baseline.
    let top = match style.anchor().v_pos {
        VPos::Top => 0.0,
        VPos::Center => -0.5 * size,
        VPos::Bottom => -size,
    };
    (dx, top + font::ascent(size))
}

/// plotters' bitmap backend with the figure layer's text.
pub struct PngBackend<'a>(pub BitMapBackend<'a>);

impl DrawingBackend for PngBackend<'_> {
    type ErrorType = <BitMapBackend<'static> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.0.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.present()
    }
    fn draw_pixel(
        &mut self,
        p: BackendCoord,
        c: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_pixel(p, c)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_line(a, b, s)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_rect(a, b, s, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        s: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_path(path, s)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        c: BackendCoord,
        r: u32,
        s: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_circle(c, r, s, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        v: I,
        s: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.fill_polygon(v, s)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.blit_bitmap(pos, size, src)
    }
    fn estimate_text_size<T: BackendTextStyle>(
        &self,
        text: &str,
        style: &T,
    ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        Ok(font::text_box(style.size(), text))
    }
    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &T,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let colour = style.color();
        if colour.alpha == 0.0 {
            return Ok(());
        }
        let (dx, dy) = text_offset(style, text);
        let (ox, oy) = (dx.round() as i32, dy.round() as i32);
        let trans = style.transform();
        let (w, h) = self.get_size();
        let mut result = Ok(());
        font::rasterize(style.size(), text, |x, y, cov| {
            let (tx, ty) = trans.transform(x + ox, y + oy);
            let (px, py) = (pos.0 + tx, pos.1 + ty);
            if result.is_ok()
                && cov > 0.0
                && px >= 0
                && py >= 0
                && (px as u32) < w
                && (py as u32) < h
            {
                let c = BackendColor {
                    alpha: colour.alpha * cov.min(1.0) as f64,
                    rgb: colour.rgb,
                };
                result = self.0.draw_pixel((px, py), c);
            }
        });
        result
    }
}
