//! Field maps over plane grids: which quantities, their channels and units, and a row source
//! that evaluates the grid chunk by chunk (GPU or CPU) so that memory stays bounded.

use glam::DVec3;

use crate::engine::{ChunkField, Evaluator, Wanted};
use crate::gpu::derive::GpuDerivedValue;
use crate::gpu::field::{to_sample, GpuFieldValue};
use crate::grid::{BoxGrid, PlaneGrid};
use crate::output::checkpoint::{Checkpoint, Part};
use crate::output::exr_map::{ExrLayer, RowSource};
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

/// Rows of a plane grid for the EXR writer: line y = 0 is the top (v maximal), so the image
/// reads like a plot. Evaluates `rows_per_chunk` rows at a time, and keeps |B| on a display
/// subgrid (nearest samples, see [`display_index`]) for the heat map, so memory stays bounded
/// by one chunk whatever the grid's size.
///
/// A 32 x 32 map of B over the paper's xz workspace plane, written as a float32 EXR:
///
/// ```
/// use magswarm::analysis::Plane;
/// use magswarm::engine::{Engine, FieldEngine};
/// use magswarm::fieldmap::{PlaneRows, Quantity, RobotModel};
/// use magswarm::grid::PlaneGrid;
/// use magswarm::output::exr_map::{write_exr, ExrLayer};
/// use magswarm::physics::MagnetizationModel;
/// use magswarm::scene::Scene;
///
/// let scene = Scene::default_scene();
/// let grid = PlaneGrid {
///     plane: Plane::xz(0.0),
///     u_range: [-0.03, 0.03],
///     v_range: [0.02, 0.10],
///     nu: 32,
///     nv: 32,
/// };
/// let engine = Engine::Cpu;
/// let field = FieldEngine::new(&engine)?;
/// let evaluator = field.evaluator(&scene.actuator, grid.len())?;
/// let robot = RobotModel {
///     volume: 6.5e-11,
///     model: MagnetizationModel::SaturatedAligned { ms: 1e6 },
/// };
/// let mut rows = PlaneRows::new(grid, evaluator, vec![Quantity::B], robot, grid.len(), (32, 32));
/// let names: Vec<String> = Quantity::B.channels().into_iter().map(|c| c.0).collect();
/// let layer = ExrLayer { name: "field".into(), attributes: Vec::new() };
/// let mut exr = std::io::Cursor::new(Vec::new());
/// write_exr(&mut exr, 32, 32, &names, &[layer], &mut rows)?;
/// assert!(rows.magnitude.iter().all(|b| *b > 0.0)); // |B| for the heat map, in T
/// assert!(exr.get_ref().len() > 1000);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct PlaneRows<'a> {
    grid: PlaneGrid,
    evaluator: Evaluator<'a>,
    quantities: Vec<Quantity>,
    robot: RobotModel,
    channels: usize,
    rows_per_chunk: usize,
    /// The rows held in `data`, one segment after another.
    cached: Vec<Segment>,
    data: Vec<f32>,
    /// The chunk's points and |B| (T), kept so that the next chunk reuses their memory.
    points: Vec<DVec3>,
    mags: Vec<f32>,
    /// |B| on the display subgrid (i fastest, j = 0 at v min).
    pub magnitude: Vec<f32>,
    display: (usize, usize),
    /// The only layer whose rows fill `magnitude` (a box's middle slice); every layer if None.
    display_layer: Option<usize>,
    progress: Option<Box<dyn FnMut(usize) + 'a>>,
    done_rows: usize,
    checkpoint: Option<&'a mut Checkpoint>,
    /// Seconds spent so far in the evaluator and in packing its results into channels (the
    /// writer's time is the rest of its wall time; `field`'s manifest reports both).
    pub timings: RowTimings,
}

/// Rows `j_lo..j_end` of one layer's grid: a chunk is one segment (rows of a plane), or
/// several whole slices of a box evaluated together ([`BoxRows`]).
#[derive(Debug, Clone, Copy)]
struct Segment {
    layer: usize,
    grid: PlaneGrid,
    j_lo: usize,
    j_end: usize,
}

impl Segment {
    fn points(&self) -> usize {
        (self.j_end - self.j_lo) * self.grid.nu
    }
}

/// Where a [`PlaneRows`] spent its time, s.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RowTimings {
    /// In the evaluator (the field, and the derived quantities), s.
    pub evaluate: f64,
    /// Of `evaluate`: the first dispatch of each GPU pipeline, timed alone (0 on the CPU).
    pub first_dispatch: f64,
    /// Turning samples into channels, |B| for the heat map, the checkpoint, s.
    pub pack: f64,
}

impl<'a> PlaneRows<'a> {
    /// A row source over `grid`.
    pub fn new(
        grid: PlaneGrid,
        evaluator: Evaluator<'a>,
        quantities: Vec<Quantity>,
        robot: RobotModel,
        chunk_points: usize,
        display: (usize, usize),
    ) -> Self {
        let channels = quantities.iter().map(|q| q.channels().len()).sum();
        Self {
            rows_per_chunk: (chunk_points / grid.nu).max(1),
            grid,
            evaluator,
            quantities,
            robot,
            channels,
            cached: Vec::new(),
            data: Vec::new(),
            points: Vec::new(),
            mags: Vec::new(),
            magnitude: vec![0.0; display.0 * display.1],
            display,
            display_layer: None,
            progress: None,
            done_rows: 0,
            checkpoint: None,
            timings: RowTimings::default(),
        }
    }

    /// Reads finished chunks from `checkpoint` and stores every chunk evaluated into it, so an
    /// interrupted map resumes (`field --resume`, [`crate::output::checkpoint`]).
    pub fn with_checkpoint(mut self, checkpoint: &'a mut Checkpoint) -> Self {
        self.checkpoint = Some(checkpoint);
        self
    }

    /// The rows of one chunk: `rows_per_chunk` rows, the evaluation's unit (and the unit a
    /// resumed map reuses).
    pub fn rows_per_chunk(&self) -> usize {
        self.rows_per_chunk
    }

    /// Called with the number of rows done so far (over all layers of a box) after each chunk.
    pub fn on_progress(&mut self, f: impl FnMut(usize) + 'a) {
        self.progress = Some(Box::new(f));
    }

    /// The chunk of [`Self::rows_per_chunk`] rows of `grid` (layer `layer`) that ends at row
    /// `j_hi`.
    fn rows_ending_at(&self, layer: usize, grid: PlaneGrid, j_hi: usize) -> Segment {
        Segment {
            layer,
            grid,
            j_lo: (j_hi + 1).saturating_sub(self.rows_per_chunk),
            j_end: j_hi + 1,
        }
    }

    /// Row `j` of `layer`, from the chunk held or else from the chunk `chunk` names, which
    /// is evaluated (or read back) first.
    fn row_from(
        &mut self,
        layer: usize,
        j: usize,
        chunk: impl FnOnce(&Self) -> Vec<Segment>,
    ) -> std::io::Result<&[f32]> {
        if self.cached_row(layer, j).is_none() {
            let segments = chunk(self);
            self.fill_segments(segments)?;
        }
        self.cached_row(layer, j)
            .ok_or_else(|| std::io::Error::other("a field-map row was not evaluated"))
    }

    /// Evaluates `segments` as one chunk (their points one after another), or reads them from
    /// the checkpoint where every one of them is stored there (each segment is stored alone).
    #[expect(clippy::too_many_lines, reason = "still to split")]
    fn fill_segments(&mut self, segments: Vec<Segment>) -> std::io::Result<()> {
        let ch = self.channels;
        let stored = self.checkpoint.as_mut().and_then(|c| {
            let parts: Vec<Part> = segments
                .iter()
                .map(|s| Part {
                    layer: s.layer,
                    first: s.j_lo,
                    last: s.j_end - 1,
                    n_values: s.points() * ch,
                    n_mags: s.points(),
                })
                .collect();
            c.load_all(&parts)
        });
        match stored {
            Some((values, mags)) => {
                self.data = values;
                self.mags = mags;
            }
            None => {
                // The chunk's points, row after row, on all cores (each from its indices alone).
                use rayon::prelude::*;
                self.points.clear();
                for s in &segments {
                    let (grid, nu, j_lo) = (&s.grid, s.grid.nu, s.j_lo);
                    self.points.par_extend(
                        (0..s.points())
                            .into_par_iter()
                            .with_min_len(4096)
                            .map(|k| grid.point(k % nu, j_lo + k / nu)),
                    );
                }
                let t = std::time::Instant::now();
                // B alone: the Jacobian is neither computed nor read (write_channels takes
                // only B for Quantity::B).
                let wanted = if Quantity::only_b(&self.quantities) {
                    Wanted::B
                } else {
                    Wanted::BAndJacobian(&self.robot)
                };
                let (field, derived) = self
                    .evaluator
                    .eval_chunk(&self.points, wanted)
                    .map_err(|e| std::io::Error::other(e.to_string()))?;
                self.timings.evaluate += t.elapsed().as_secs_f64();
                let t = std::time::Instant::now();
                // Each point into its own place, on all cores: the same values whatever the
                // number of threads, widened from the records one point at a time
                // (docs/output.md, "How a map is written").
                // Every value of `data` and `mags` is written below, so the kept buffers are
                // only resized, never cleared.
                let (qs, robot) = (&self.quantities, &self.robot);
                self.data.resize(field.len() * ch, 0.0);
                self.mags.resize(field.len(), 0.0);
                let points = self
                    .data
                    .par_chunks_mut(ch)
                    .zip(self.mags.par_iter_mut())
                    .enumerate()
                    .with_min_len(4096);
                match field {
                    ChunkField::Records(r) => points.for_each(|(k, (out, m))| {
                        let d = derived.as_ref().map(|d| &d[k]);
                        write_record_channels(&r[k], d, qs, robot, out);
                        *m = b_channels(&r[k])[3];
                    }),
                    // Quantity::B alone (Wanted::B): its four channels per quantity.
                    ChunkField::BRecords(r) => points.for_each(|(k, (out, m))| {
                        let b = b_channels(&r[k]);
                        *m = b[3];
                        for q in out.chunks_exact_mut(4) {
                            q.copy_from_slice(&b);
                        }
                    }),
                    ChunkField::Samples(_) => points.for_each(|(k, (out, m))| {
                        let s = field.sample(k);
                        let d = derived.as_ref().map(|d| &d[k]);
                        write_channels(&s, d, qs, robot, out);
                        *m = s.magnitude() as f32;
                    }),
                }
                if let Some(c) = self.checkpoint.as_mut() {
                    let mut at = 0;
                    for s in &segments {
                        let n = s.points();
                        let (values, mags) =
                            (&self.data[at * ch..(at + n) * ch], &self.mags[at..at + n]);
                        c.store(s.layer, s.j_lo, s.j_end - 1, values, mags)
                            .map_err(|e| std::io::Error::other(format!("{e:#}")))?;
                        at += n;
                    }
                }
                self.timings.pack += t.elapsed().as_secs_f64();
                self.timings.first_dispatch = self.evaluator.first_dispatch_seconds();
            }
        }
        let (du, dv) = self.display;
        let mut at = 0;
        for s in &segments {
            let nu = s.grid.nu;
            if self.display_layer.is_none_or(|l| l == s.layer) {
                for jj in 0..dv {
                    let gj = display_index(jj, dv, s.grid.nv);
                    if gj < s.j_lo || gj >= s.j_end {
                        continue;
                    }
                    for ii in 0..du {
                        let gi = display_index(ii, du, nu);
                        self.magnitude[jj * du + ii] = self.mags[at + (gj - s.j_lo) * nu + gi];
                    }
                }
            }
            at += s.points();
            self.done_rows += s.j_end - s.j_lo;
        }
        self.cached = segments;
        if let Some(p) = self.progress.as_mut() {
            p(self.done_rows);
        }
        Ok(())
    }

    /// Row `j` of `layer` from the chunk held, if it holds it.
    fn cached_row(&self, layer: usize, j: usize) -> Option<&[f32]> {
        let mut at = 0;
        for s in &self.cached {
            if s.layer == layer && (s.j_lo..s.j_end).contains(&j) {
                let w = s.grid.nu * self.channels;
                let from = at * self.channels + (j - s.j_lo) * w;
                return Some(&self.data[from..from + w]);
            }
            at += s.points();
        }
        None
    }
}

impl RowSource for PlaneRows<'_> {
    fn row(&mut self, layer: usize, y: usize) -> std::io::Result<&[f32]> {
        let (grid, j) = (self.grid, self.grid.nv - 1 - y);
        self.row_from(layer, j, |rows| vec![rows.rows_ending_at(layer, grid, j)])
    }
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

/// Rows of a box: one EXR layer per z slice (an xy-plane at the slice's z, pixel centres),
/// evaluated through one [`PlaneRows`]: [`slices_per_chunk`] whole slices in one chunk where a
/// slice is smaller than a chunk (their points one after another, as `bench field --box`
/// evaluates them; docs/output.md, "Box maps: whole slices per chunk"), else each slice in
/// chunks of rows. Keeps |B| of the middle slice on the display subgrid.
pub struct BoxRows<'a> {
    /// The per-slice source.
    pub rows: PlaneRows<'a>,
    /// The box: `rows`' grid at the z of every slice.
    pub grid: BoxGrid,
    slices_per_chunk: usize,
}

impl<'a> BoxRows<'a> {
    /// A box source of slices at heights `z` (m); `rows` must be set up on the grid of slice 0,
    /// with an evaluator that takes [`slices_per_chunk`] slices in one chunk.
    pub fn new(mut rows: PlaneRows<'a>, z: Vec<f64>) -> Self {
        rows.display_layer = Some(z.len() / 2);
        let slices_per_chunk = slices_per_chunk(rows.rows_per_chunk, rows.grid.nv, z.len());
        let grid = BoxGrid {
            slice0: rows.grid,
            z,
        };
        Self {
            rows,
            grid,
            slices_per_chunk,
        }
    }

    /// |B| of the middle slice on the display subgrid (call after the EXR is written).
    pub fn middle_magnitude(&self) -> Vec<f32> {
        self.rows.magnitude.clone()
    }
}

impl RowSource for BoxRows<'_> {
    fn row(&mut self, layer: usize, y: usize) -> std::io::Result<&[f32]> {
        let Self {
            rows,
            grid,
            slices_per_chunk,
        } = self;
        let (nv, k) = (grid.slice0.nv, *slices_per_chunk);
        rows.row_from(layer, nv - 1 - y, |rows| {
            if k == 1 {
                // A slice alone, in chunks of its rows where it is larger than a chunk.
                return vec![rows.rows_ending_at(layer, grid.slice(layer), nv - 1 - y)];
            }
            (layer..(layer + k).min(grid.z.len()))
                .map(|l| Segment {
                    layer: l,
                    grid: grid.slice(l),
                    j_lo: 0,
                    j_end: nv,
                })
                .collect()
        })
    }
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
mod tests {
    use super::*;
    use crate::physics::MagnetizationModel;
    use crate::rng::SplitMix64;

    #[test]
    fn a_map_takes_a_sixteenth_per_chunk_within_the_bounds() {
        let mi = 1 << 20;
        // 1024 x 1024: four chunks of the smallest default, not one of 1 Mi points.
        assert_eq!(default_map_chunk(1024 * 1024, mi), MIN_MAP_CHUNK_POINTS);
        // 4096 x 4096: sixteen of 1 Mi; 8192 x 8192: the engine's largest.
        assert_eq!(default_map_chunk(4096 * 4096, mi), mi);
        assert_eq!(default_map_chunk(8192 * 8192, mi), mi);
        assert_eq!(default_map_chunk(3000 * 3000, mi), 3000 * 3000 / MAP_CHUNKS);
        // A small map, or an engine allowing less than the smallest default: the engine's.
        assert_eq!(default_map_chunk(64 * 64, mi), MIN_MAP_CHUNK_POINTS);
        assert_eq!(default_map_chunk(1024 * 1024, 65_536), 65_536);
        assert_eq!(default_map_chunk(0, 0), 0);
    }

    /// A float32 of random sign and magnitude over 10^-12..10^1 (T and T/m of a field map),
    /// now and then an exact zero, a negative zero, a subnormal, an infinity or a NaN.
    fn value(rng: &mut SplitMix64) -> f32 {
        match rng.next_u64() % 40 {
            0 => 0.0,
            1 => -0.0,
            2 => f32::from_bits(1 + (rng.next_u64() % 1000) as u32),
            3 => f32::INFINITY,
            4 => f32::NAN,
            _ => {
                let sign = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
                (sign * 10f64.powf(-12.0 + 13.0 * rng.unit())) as f32
            }
        }
    }

    /// The record path (float32 as it is) writes the channels of the sample path (widened to
    /// f64 and narrowed back) bit for bit, for every quantity in any order, with and without
    /// the GPU's derived values; NaN where the sample path writes NaN.
    #[test]
    fn record_channels_are_the_sample_channels() {
        let mut rng = SplitMix64::fresh("record channels");
        let robot = RobotModel {
            volume: 6.5e-11,
            model: MagnetizationModel::SaturatedAligned { ms: 1e6 },
        };
        let sets: [&[Quantity]; 6] = [
            &[Quantity::B],
            &[Quantity::Jacobian],
            &[Quantity::B, Quantity::Jacobian],
            &[
                Quantity::B,
                Quantity::Jacobian,
                Quantity::Grad,
                Quantity::Force,
            ],
            &[Quantity::Force, Quantity::B, Quantity::Grad],
            &[Quantity::Grad, Quantity::Jacobian],
        ];
        for n in 0..4000 {
            let r: GpuFieldValue = std::array::from_fn(|_| value(&mut rng));
            let d: GpuDerivedValue = std::array::from_fn(|_| value(&mut rng));
            let sample = to_sample(&r);
            assert!(
                b_channels(&r)[3].to_bits() == (sample.magnitude() as f32).to_bits()
                    || sample.magnitude().is_nan(),
                "record {n}: {r:?}"
            );
            for qs in sets {
                let ch: usize = qs.iter().map(|q| q.channels().len()).sum();
                for derived in [None, Some(&d)] {
                    let (mut fast, mut slow) = (vec![7f32; ch], vec![7f32; ch]);
                    write_record_channels(&r, derived, qs, &robot, &mut fast);
                    write_channels(&sample, derived, qs, &robot, &mut slow);
                    for (c, (a, b)) in fast.iter().zip(&slow).enumerate() {
                        assert!(
                            a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                            "record {n} {r:?}, {qs:?}, derived {}: channel {c} {a} against {b}",
                            derived.is_some()
                        );
                    }
                }
            }
        }
    }
}
