//! Writing figures: every command's `--format png,svg` and the render times that go into its
//! manifest.

use std::time::Instant;

use anyhow::Context as _;
use magswarm::output::staged::StagedDir;
use magswarm::output::write_atomic;
use magswarm::plot::{Figure, Format};

/// The figure formats of `--format` (a comma-separated list: png, svg).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Formats(pub Vec<Format>);

impl Default for Formats {
    fn default() -> Self {
        Formats(vec![Format::Png])
    }
}

impl std::str::FromStr for Formats {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Format::parse_list(s).map(Formats)
    }
}

/// One written figure: its files and the wall seconds it took to draw and encode them.
#[derive(Debug, Clone)]
pub struct WrittenFigure {
    /// File names, in the output folder.
    pub files: Vec<String>,
    /// Seconds spent drawing and encoding (all formats).
    pub seconds: f64,
}

/// Writes `fig` as `stem.png` and/or `stem.svg` into the staged folder, atomically.
pub fn write_figure(
    staged: &mut StagedDir,
    stem: &str,
    fig: &Figure,
    formats: &Formats,
) -> anyhow::Result<WrittenFigure> {
    // The formats drawn side by side (each on its own core), then written in order.
    use rayon::prelude::*;
    let t = Instant::now();
    let encoded: Vec<_> = formats.0.par_iter().map(|&f| (f, fig.encode(f))).collect();
    let seconds = t.elapsed().as_secs_f64();
    let mut files = Vec::new();
    for (f, bytes) in encoded {
        let name = format!("{stem}.{}", f.extension());
        let bytes = bytes.with_context(|| format!("cannot draw {name}"))?;
        write_atomic(&staged.file(&name), |w| w.write_all(&bytes))?;
        files.push(name);
    }
    Ok(WrittenFigure { files, seconds })
}
