//! A plotters drawing backend that writes SVG: text stays text (`<text>` in the embedded
//! font's family, placed where the PNG backend puts its glyphs), heat-map rasters become one
//! `<image>` each (PNG, base64) instead of a rectangle per pixel, and every number is printed
//! the same way on every run, so the same figure is the same bytes.

use std::collections::BTreeSet;
use std::fmt::Write as _;

use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
    FontTransform,
};

use super::font;

/// The error type of the backend (it writes to memory; only a raster's PNG encoding can fail).
#[derive(Debug, thiserror::Error)]
#[error("SVG backend: {0}")]
pub struct SvgError(pub String);

/// What a drawing has produced so far: its SVG elements, and every character of its text
/// (the embedded font subset holds their glyphs).
#[derive(Debug, Default)]
pub struct SvgBody {
    /// The elements, one per line.
    pub elements: String,
    /// Every character drawn as text.
    pub chars: BTreeSet<char>,
}

/// An SVG document being drawn, `width` x `height` px, its elements appended to `body`
/// (plotters owns the backend while it draws; the caller keeps the body).
pub struct SvgBackend<'a> {
    width: u32,
    height: u32,
    body: &'a mut SvgBody,
}

impl<'a> SvgBackend<'a> {
    /// A drawing that appends to `body`.
    pub fn new(width: u32, height: u32, body: &'a mut SvgBody) -> Self {
        Self {
            width,
            height,
            body,
        }
    }

    /// The document of a `width` x `height` drawing whose elements are `body`, with the font
    /// subset of its characters embedded (`@font-face`, a base64 TrueType `data:` URL:
    /// `font_subset`), so that any SVG viewer draws its text in DejaVu Sans at the widths the
    /// layout measured; `sans-serif` remains the fallback of a viewer without web fonts.
    pub fn document(width: u32, height: u32, body: &SvgBody) -> String {
        let font = font::subset(&body.chars);
        let mut s = String::with_capacity(body.elements.len() + 600 + 4 * font.len() / 3);
        let _ = write!(
            s,
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" xmlns:xlink=\"http://www.w3.org/1999/xlink\" \
             version=\"1.1\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" \
             font-family=\"{f}, sans-serif\">\n",
            w = width,
            h = height,
            f = font::FAMILY
        );
        if !font.is_empty() {
            let _ = writeln!(
                s,
                "<defs><style type=\"text/css\">@font-face {{ font-family: \"{f}\"; \
                 src: url(\"data:font/ttf;base64,{b}\") format(\"truetype\"); }}</style></defs>",
                f = font::FAMILY,
                b = base64(&font)
            );
        }
        s.push_str(&body.elements);
        s.push_str("</svg>\n");
        s
    }
}

fn colour(c: BackendColor) -> String {
    format!("#{:02x}{:02x}{:02x}", c.rgb.0, c.rgb.1, c.rgb.2)
}

/// ` fill-opacity`/`stroke-opacity` only where the colour is not opaque.
fn opacity(attr: &str, c: BackendColor) -> String {
    if c.alpha >= 1.0 {
        String::new()
    } else {
        format!(" {attr}=\"{:.3}\"", c.alpha.clamp(0.0, 1.0))
    }
}

/// A shape's paint: filled, or outlined `width` px wide.
fn paint(c: BackendColor, fill: bool, width: u32) -> String {
    if fill {
        format!("fill=\"{}\"{}", colour(c), opacity("fill-opacity", c))
    } else {
        format!(
            "fill=\"none\" stroke=\"{}\"{} stroke-width=\"{width}\"",
            colour(c),
            opacity("stroke-opacity", c)
        )
    }
}

/// An SVG `points` list.
fn points(pts: impl IntoIterator<Item = BackendCoord>) -> String {
    let mut s = String::new();
    for p in pts {
        if !s.is_empty() {
            s.push(' ');
        }
        let _ = write!(s, "{},{}", p.0, p.1);
    }
    s
}

fn escape(text: &str) -> String {
    let mut s = String::with_capacity(text.len());
    for ch in text.chars() {
        match ch {
            '<' => s.push_str("&lt;"),
            '>' => s.push_str("&gt;"),
            '&' => s.push_str("&amp;"),
            '"' => s.push_str("&quot;"),
            '\'' => s.push_str("&apos;"),
            c => s.push(c),
        }
    }
    s
}

fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

impl DrawingBackend for SvgBackend<'_> {
    type ErrorType = SvgError;

    fn get_size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<SvgError>> {
        Ok(())
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<SvgError>> {
        Ok(())
    }

    fn draw_pixel(
        &mut self,
        p: BackendCoord,
        c: BackendColor,
    ) -> Result<(), DrawingErrorKind<SvgError>> {
        if c.alpha > 0.0 {
            let _ = writeln!(
                self.body.elements,
                "<rect x=\"{}\" y=\"{}\" width=\"1\" height=\"1\" fill=\"{}\"{}/>",
                p.0,
                p.1,
                colour(c),
                opacity("fill-opacity", c)
            );
        }
        Ok(())
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<SvgError>> {
        let c = style.color();
        if c.alpha > 0.0 {
            let _ = writeln!(
                self.body.elements,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{}\"{} stroke-width=\"{}\"/>",
                a.0,
                a.1,
                b.0,
                b.1,
                colour(c),
                opacity("stroke-opacity", c),
                style.stroke_width()
            );
        }
        Ok(())
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<SvgError>> {
        let c = style.color();
        if c.alpha > 0.0 {
            let (x0, y0, x1, y1) = (a.0.min(b.0), a.1.min(b.1), a.0.max(b.0), a.1.max(b.1));
            let paint = paint(c, fill, style.stroke_width());
            // A filled rectangle covers its corner pixels, as the bitmap backend fills them.
            let extra = i32::from(fill);
            let _ = writeln!(
                self.body.elements,
                "<rect x=\"{x0}\" y=\"{y0}\" width=\"{}\" height=\"{}\" {paint}/>",
                x1 - x0 + extra,
                y1 - y0 + extra
            );
        }
        Ok(())
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<SvgError>> {
        let c = style.color();
        if c.alpha > 0.0 {
            let pts = points(path);
            let _ = writeln!(
                self.body.elements,
                "<polyline fill=\"none\" stroke=\"{}\"{} stroke-width=\"{}\" stroke-linejoin=\"round\" points=\"{}\"/>",
                colour(c),
                opacity("stroke-opacity", c),
                style.stroke_width(),
                pts
            );
        }
        Ok(())
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        centre: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<SvgError>> {
        let c = style.color();
        if c.alpha > 0.0 {
            let paint = paint(c, fill, style.stroke_width());
            let _ = writeln!(
                self.body.elements,
                "<circle cx=\"{}\" cy=\"{}\" r=\"{radius}\" {paint}/>",
                centre.0, centre.1
            );
        }
        Ok(())
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<SvgError>> {
        let c = style.color();
        if c.alpha > 0.0 {
            let pts = points(vert);
            let _ = writeln!(
                self.body.elements,
                "<polygon fill=\"{}\"{} points=\"{}\"/>",
                colour(c),
                opacity("fill-opacity", c),
                pts
            );
        }
        Ok(())
    }

    fn estimate_text_size<T: BackendTextStyle>(
        &self,
        text: &str,
        style: &T,
    ) -> Result<(u32, u32), DrawingErrorKind<SvgError>> {
        Ok(font::text_box(style.size(), text))
    }

    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &T,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<SvgError>> {
        let c = style.color();
        if c.alpha == 0.0 {
            return Ok(());
        }
        // The same placement as the PNG text (`png::text_offset`).
        let (dx, baseline) = super::png::text_offset(style, text);
        self.body.chars.extend(text.chars());
        let rotate = match style.transform() {
            FontTransform::Rotate90 => " rotate(90)",
            FontTransform::Rotate180 => " rotate(180)",
            FontTransform::Rotate270 => " rotate(-90)",
            _ => "",
        };
        let _ = writeln!(
            self.body.elements,
            "<text transform=\"translate({},{}){rotate}\" x=\"{dx:.2}\" y=\"{baseline:.2}\" font-size=\"{:.2}\" fill=\"{}\"{}>{}</text>",
            pos.0,
            pos.1,
            font::em_of_size(style.size()),
            colour(c),
            opacity("fill-opacity", c),
            escape(text)
        );
        Ok(())
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        (w, h): (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<SvgError>> {
        let png = super::png_of_rgb(w, h, src.to_vec())
            .map_err(|e| DrawingErrorKind::DrawingError(SvgError(e.to_string())))?;
        let _ = writeln!(
            self.body.elements,
            "<image x=\"{}\" y=\"{}\" width=\"{w}\" height=\"{h}\" preserveAspectRatio=\"none\" \
             style=\"image-rendering:pixelated\" xlink:href=\"data:image/png;base64,{}\"/>",
            pos.0,
            pos.1,
            base64(&png)
        );
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_rfc_4648_examples() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(raw.as_bytes()), enc);
        }
    }

    #[test]
    fn text_is_escaped() {
        assert_eq!(escape("|B| < 1 & \"x\""), "|B| &lt; 1 &amp; &quot;x&quot;");
    }
}
