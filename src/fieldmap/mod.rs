//! Field maps over plane grids: which quantities, their channels and units, and a row source
//! that evaluates the grid chunk by chunk (GPU or CPU) so that memory stays bounded.

use glam::DVec3;

use crate::gpu::derive::GpuDerivedValue;
use crate::gpu::field::{to_sample, GpuFieldValue};
use crate::grid::PlaneGrid;
use crate::output::exr_map::ExrLayer;
use crate::physics::{force, FieldSample};

/// A quantity of a field map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// B (T) and |B| (T).
    B,
    /// The Jacobian dB_i/dx_k (T/m), all nine entries.
    Jacobian,
    /// grad |B| (T/m).
    Grad,
    /// Force on the robot (N), docs/swarm.md.
    Force,
}

impl Quantity {
    /// Parses `b`, `jacobian`, `grad` or `force`.
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "b" => Some(Self::B),
            "jacobian" | "j" => Some(Self::Jacobian),
            "grad" => Some(Self::Grad),
            "force" | "f" => Some(Self::Force),
            _ => None,
        }
    }

    /// Whether `qs` asks for B alone (no channel needs the Jacobian: the GPU's B-only kernel
    /// serves such a map).
    pub fn only_b(qs: &[Quantity]) -> bool {
        qs.iter().all(|q| *q == Quantity::B)
    }

    /// Channel names and units.
    pub fn channels(self) -> Vec<(String, &'static str)> {
        let xyz = ["x", "y", "z"];
        match self {
            Self::B => {
                let mut v: Vec<_> = xyz.iter().map(|c| (format!("B.{c}"), "T")).collect();
                v.push(("Bmag".into(), "T"));
                v
            }
            Self::Jacobian => xyz
                .iter()
                .flat_map(|i| xyz.iter().map(move |k| (format!("J.{i}{k}"), "T/m")))
                .collect(),
            Self::Grad => xyz
                .iter()
                .map(|c| (format!("gradBmag.{c}"), "T/m"))
                .collect(),
            Self::Force => xyz.iter().map(|c| (format!("F.{c}"), "N")).collect(),
        }
    }
}

/// The robot whose force is mapped (defined with the force laws, so that the engines need not
/// import the field maps).
pub use crate::physics::force::RobotModel;

mod rows;
pub use rows::{BoxRows, PlaneRows, RowTimings};

/// Writes the channels of `qs` for one sample into `out` (exactly as many values as the
/// quantities have channels, in their order), so that a chunk's points are packed on all
/// cores, each into its own place. grad |B| and the force come from `derived` (the GPU's
/// derive kernel) when given, else from the f64 twin.
pub fn write_channels(
    s: &FieldSample,
    derived: Option<&GpuDerivedValue>,
    qs: &[Quantity],
    robot: &RobotModel,
    out: &mut [f32],
) {
    let mut k = 0;
    let mut put = |values: &[f32]| {
        out[k..k + values.len()].copy_from_slice(values);
        k += values.len();
    };
    for q in qs {
        match q {
            Quantity::B => {
                put(&s.b.to_array().map(|v| v as f32));
                put(&[s.magnitude() as f32]);
            }
            Quantity::Jacobian => {
                for row in s.jacobian_rows() {
                    put(&row.map(|v| v as f32));
                }
            }
            Quantity::Grad => match derived {
                Some(d) => put(&d[1..4]),
                None => put(&s.grad_magnitude().to_array().map(|v| v as f32)),
            },
            Quantity::Force => match derived {
                Some(d) => put(&d[4..7]),
                None => put(&force(&robot.model, robot.volume, s)
                    .to_array()
                    .map(|v| v as f32)),
            },
        }
    }
}

/// [`write_channels`] for one record of the GPU's B and Jacobian kernel, read as float32 as
/// it is instead of widened to an f64 sample and narrowed back: the same values, bit for bit
/// (`fieldmap::tests::record_channels_are_the_sample_channels`), at a fraction of the cost
/// (docs/output.md, "How a map is written"). |B| and J.zz = -(J.xx + J.yy)
/// are computed in f64 as the sample computes them. Quantities that need f64 (grad |B| and
/// the force without the GPU's derived values) fall back to the sample.
pub fn write_record_channels(
    r: &GpuFieldValue,
    derived: Option<&GpuDerivedValue>,
    qs: &[Quantity],
    robot: &RobotModel,
    out: &mut [f32],
) {
    let mut k = 0;
    for q in qs {
        let n = match (q, derived) {
            (Quantity::B, _) => {
                out[k..k + 4].copy_from_slice(&b_channels(r));
                4
            }
            (Quantity::Jacobian, _) => {
                let [_, _, _, jxx, jxy, jxz, jyy, jyz] = *r;
                let jzz = (-(f64::from(jxx) + f64::from(jyy))) as f32;
                out[k..k + 9].copy_from_slice(&[jxx, jxy, jxz, jxy, jyy, jyz, jxz, jyz, jzz]);
                9
            }
            (Quantity::Grad, Some(d)) => {
                out[k..k + 3].copy_from_slice(&d[1..4]);
                3
            }
            (Quantity::Force, Some(d)) => {
                out[k..k + 3].copy_from_slice(&d[4..7]);
                3
            }
            (Quantity::Grad | Quantity::Force, None) => {
                let one = std::slice::from_ref(q);
                write_channels(&to_sample(r), None, one, robot, &mut out[k..k + 3]);
                3
            }
        };
        k += n;
    }
}

/// The channels of [`Quantity::B`] for a record of either GPU kernel (B first in both):
/// B as it is and |B| in f64, as [`FieldSample::magnitude`] of its sample computes it.
fn b_channels(r: &[f32]) -> [f32; 4] {
    let b = DVec3::new(r[0].into(), r[1].into(), r[2].into());
    [r[0], r[1], r[2], b.length() as f32]
}

/// The grid index shown at display index `k` of `n_display` over `n_grid` samples.
pub fn display_index(k: usize, n_display: usize, n_grid: usize) -> usize {
    ((k * n_grid) / n_display).min(n_grid - 1)
}

/// Chunks a field map is split into by default ([`default_map_chunk`]): a map's chunks are
/// compressed and written while the next ones are evaluated, but the last chunk's are not, so
/// a map in one chunk is evaluated and then written, one after the other. With a sixteenth of
/// the map per chunk the part that nothing overlaps is a sixteenth (docs/output.md, "Chunks
/// of a map").
pub const MAP_CHUNKS: usize = 16;

/// The smallest default chunk of a map, points: chunks have a fixed cost (a plan, a
/// submission, a wait), and below this the maps measured were no faster (docs/output.md).
pub const MIN_MAP_CHUNK_POINTS: usize = 1 << 18;

/// Points per chunk of a field map of `map_points` points where the user names none: a
/// [`MAP_CHUNKS`]th of the map, at least [`MIN_MAP_CHUNK_POINTS`] and at most `largest` (what
/// the engine allows: the device's buffer limits on the GPU).
pub fn default_map_chunk(map_points: usize, largest: usize) -> usize {
    (map_points / MAP_CHUNKS).clamp(MIN_MAP_CHUNK_POINTS.min(largest), largest.max(1))
}

/// Whole slices of a box each chunk evaluates: as many as `rows_per_chunk` rows hold (a
/// box's slices are often far smaller than a chunk, and every chunk has a fixed cost), at most
/// `n_slices`; 1 where a slice needs a chunk of its own or more.
pub fn slices_per_chunk(rows_per_chunk: usize, nv: usize, n_slices: usize) -> usize {
    (rows_per_chunk / nv.max(1)).clamp(1, n_slices.max(1))
}

/// The EXR header of a field map: channel names (in the writer's order), the units line and
/// one layer per plane (a box has one per z slice), each with the text attributes that say
/// where the samples lie (version, scene, plane pose, ranges, sampling, units, frame,
/// precision, slice).
#[derive(Debug, Clone)]
pub struct MapHeader {
    /// Channel names.
    pub names: Vec<String>,
    /// `name: unit; ...` for every channel.
    pub units: String,
    /// The layers.
    pub layers: Vec<ExrLayer>,
}

impl MapHeader {
    /// The header of a map of `quantities` over `grid` (or over the xy-slices of a box at
    /// heights `box_z`, each the grid moved to that z) from `scene`, computed in `precision`.
    pub fn new(
        scene: &str,
        grid: &PlaneGrid,
        box_z: Option<&[f64]>,
        quantities: &[Quantity],
        precision: &str,
    ) -> Self {
        let channels: Vec<(String, &str)> = quantities.iter().flat_map(|q| q.channels()).collect();
        let names: Vec<String> = channels.iter().map(|c| c.0.clone()).collect();
        let units = channels
            .iter()
            .map(|(n, u)| format!("{n}: {u}"))
            .collect::<Vec<_>>()
            .join("; ");
        let v3 = |v: DVec3| format!("{:e}, {:e}, {:e}", v.x, v.y, v.z);
        let (plane, u_range, v_range) = (grid.plane, grid.u_range, grid.v_range);
        let mut attributes = vec![
            (
                "magswarm_version".to_string(),
                env!("CARGO_PKG_VERSION").to_string(),
            ),
            ("scene".into(), scene.to_string()),
            ("plane_u_axis".into(), v3(plane.u)),
            ("plane_v_axis".into(), v3(plane.v)),
            (
                "u_range_m".into(),
                format!("{:e}, {:e}", u_range[0], u_range[1]),
            ),
            (
                "v_range_m".into(),
                format!("{:e}, {:e}", v_range[0], v_range[1]),
            ),
            (
                "sampling".into(),
                "pixel centres; column x = u index, line 0 = largest v (image reads like a plot)"
                    .into(),
            ),
            ("units".into(), units.clone()),
            ("frame".into(), "actuator frame, SI units".into()),
            ("precision".into(), precision.into()),
        ];
        let layers = match box_z {
            None => {
                attributes.push(("plane_origin_m".into(), v3(plane.origin)));
                vec![ExrLayer {
                    name: "field".into(),
                    attributes,
                }]
            }
            Some(z) => z
                .iter()
                .enumerate()
                .map(|(k, zk)| {
                    let mut a = attributes.clone();
                    a.push(("plane_origin_m".into(), v3(DVec3::new(0.0, 0.0, *zk))));
                    a.push(("slice".into(), format!("{k} of {}, z = {zk:e} m", z.len())));
                    ExrLayer {
                        name: format!("z{k:05}"),
                        attributes: a,
                    }
                })
                .collect(),
        };
        Self {
            names,
            units,
            layers,
        }
    }
}

#[cfg(test)]
mod tests;
