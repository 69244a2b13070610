//! Figures: one style for every command's plots (`docs/figures.md`). A [`Figure`] is one or
//! more [`Panel`]s, each a description in physical units (heat map, arrows, markers, lines,
//! legend); `draw.rs` lays it out with plotters and draws it on plotters' bitmap backend (PNG)
//! or on `svg.rs` (SVG with real text), in the embedded DejaVu Sans. The same figure gives
//! the same bytes on every run.

pub mod contour;
mod draw;
pub mod font;
pub mod font_subset;
pub mod panel;
mod png;
pub mod svg;

pub use contour::{contour_lines, last_closed_level};
pub use panel::{
    nice_ticks, tick_label, viridis, Arrow, LegendEntry, Line, Marker, Panel, Rgb, Scale, Shape,
    Swatch, MASK,
};

/// A figure could not be drawn or encoded (never a user error: a bug or out of memory).
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// plotters failed.
    #[error("drawing the figure failed: {0}")]
    Draw(String),
    /// The PNG encoder failed.
    #[error("encoding the PNG failed: {0}")]
    Png(#[from] image::ImageError),
    /// The embedded font did not load.
    #[error("the embedded font did not load (a broken build)")]
    Font,
}

/// An image file format of figures (`--format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Format {
    /// PNG, for screens and slides.
    Png,
    /// SVG, text as text, for papers.
    Svg,
}

impl Format {
    /// The file extension.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }

    /// Parses a comma-separated list ("png", "svg", "png,svg"); an error names the bad entry.
    pub fn parse_list(s: &str) -> Result<Vec<Format>, String> {
        let mut out = Vec::new();
        for part in s.split(',').map(str::trim) {
            let f = match part.to_ascii_lowercase().as_str() {
                "png" => Format::Png,
                "svg" => Format::Svg,
                other => {
                    return Err(format!(
                        "unknown figure format {other:?}: use png, svg or png,svg"
                    ))
                }
            };
            if !out.contains(&f) {
                out.push(f);
            }
        }
        Ok(out)
    }
}

/// One or more panels laid out in a grid, `columns` wide, row by row.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// The panels.
    pub panels: Vec<Panel>,
    /// Panels per row.
    pub columns: usize,
}

impl From<Panel> for Figure {
    fn from(p: Panel) -> Self {
        Figure {
            panels: vec![p],
            columns: 1,
        }
    }
}

impl Figure {
    /// Panels side by side.
    pub fn row(panels: Vec<Panel>) -> Self {
        let columns = panels.len().max(1);
        Figure { panels, columns }
    }

    /// Panels one above the other.
    pub fn column(panels: Vec<Panel>) -> Self {
        Figure { panels, columns: 1 }
    }

    /// Width and height in px.
    pub fn size(&self) -> (u32, u32) {
        let l = draw::layout(self);
        (l.width, l.height)
    }

    /// The figure as RGB bytes, row 0 at the top.
    pub fn rgb(&self) -> Result<(u32, u32, Vec<u8>), FigureError> {
        draw::rgb_image(self)
    }

    /// The figure as PNG bytes.
    pub fn png(&self) -> Result<Vec<u8>, FigureError> {
        let (w, h, rgb) = self.rgb()?;
        png_of_rgb(w, h, rgb)
    }

    /// The figure as an SVG document.
    pub fn svg(&self) -> Result<String, FigureError> {
        draw::svg(self)
    }

    /// The figure in `format`.
    pub fn encode(&self, format: Format) -> Result<Vec<u8>, FigureError> {
        match format {
            Format::Png => self.png(),
            Format::Svg => Ok(self.svg()?.into_bytes()),
        }
    }

    /// Every title, label and legend text of the figure (not tick labels).
    pub fn texts(&self) -> Vec<String> {
        self.panels.iter().flat_map(Panel::texts).collect()
    }
}

/// PNG bytes of an RGB buffer (deterministic: the same pixels, the same bytes).
pub fn png_of_rgb(width: u32, height: u32, rgb: Vec<u8>) -> Result<Vec<u8>, FigureError> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder as _;
    if rgb.len() as u64 != width as u64 * height as u64 * 3 {
        return Err(FigureError::Draw(format!(
            "an RGB buffer of the wrong size for {width} x {height}"
        )));
    }
    // Fast deflate: figures are mostly flat colour, so it costs little in size and keeps a
    // figure's encoding a small part of any run. The Paeth filter on every row: as small as
    // the adaptive choice per row on our figures (a field map 193,157 bytes against 192,809, a
    // steering figure 220,239 against 227,370) and 1.3-2x faster (docs/figures.md, measured).
    let mut out = Vec::new();
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Paeth).write_image(
        &rgb,
        width,
        height,
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(out)
}
