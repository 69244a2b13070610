//! The paper's field figures (Fig. 2-4) and the swarm and basin figures, built from scenes:
//! heat maps of |B| with contours that show the convergence point as a maximum within the
//! plane, the field vectors of the two magnet systems and their sum, and the in-plane force
//! with the zero-force arc. Pure computation into [`Figure`]s; the CLI writes the files
//! (`docs/figures.md` says what each shows).

use crate::plot::Rgb;
pub use crate::swarm::basin::workspace_grid;

/// Red, for system 1.
pub const RED: Rgb = [210, 30, 30];
/// Blue, for system 2.
pub const BLUE: Rgb = [30, 60, 220];
/// The convergence point's marker.
pub const CP_COLOUR: Rgb = [255, 60, 60];
/// The zero-force arc.
pub const ARC_COLOUR: Rgb = [255, 150, 0];
/// Contours of |B|.
pub const CONTOUR_COLOUR: Rgb = [255, 255, 255];

/// The last closed contour of |B| around the point (through its saddle).
pub const SADDLE_COLOUR: Rgb = [255, 110, 200];

/// Where between the saddle's |B| and the point's Fig. 2 and 3 draw contours: closed rings
/// around the point are what make it a maximum within the plane.
pub const CONTOUR_FRACTIONS: [f64; 4] = [0.2, 0.4, 0.6, 0.8];

mod field_map;
mod overlays;
mod paper;
mod workspace;

pub use field_map::*;
pub use overlays::*;
pub use paper::*;
pub use workspace::*;

#[cfg(test)]
mod tests;
