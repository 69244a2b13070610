//! The rows of a field map for the EXR writer: a plane's rows evaluated a chunk at a time
//! (read back from a checkpoint where it holds them), and a box's slices through them.

use glam::DVec3;

use super::{b_channels, display_index, slices_per_chunk, write_channels, write_record_channels};
use super::{Quantity, RobotModel};
use crate::engine::{ChunkField, Evaluator, Wanted};
use crate::gpu::derive::GpuDerivedValue;
use crate::grid::{BoxGrid, PlaneGrid};
use crate::output::checkpoint::{Checkpoint, Part};
use crate::output::exr_map::RowSource;

/// Rows of a plane grid for the EXR writer: line y = 0 is the top (v maximal), so the image
/// reads like a plot. Evaluates `rows_per_chunk` rows at a time, and keeps |B| on a display
/// subgrid (nearest samples, see [`display_index`]) for the heat map, so memory stays bounded
/// by one chunk whatever the grid's size.
///
/// A 32 x 32 map of B over the paper's xz workspace plane, written as a float32 EXR:
///
/// ```
/// use magswarm::engine::{Engine, FieldEngine};
/// use magswarm::fieldmap::{PlaneRows, Quantity, RobotModel};
/// use magswarm::grid::PlaneGrid;
/// use magswarm::output::exr_map::{write_exr_with, ExrLayer, ExrOptions};
/// use magswarm::physics::MagnetizationModel;
/// use magswarm::scene::Scene;
///
/// let scene = Scene::default_scene();
/// let grid = PlaneGrid::xz([-0.03, 0.03], [0.02, 0.10], 32, 32);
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
/// write_exr_with(&mut exr, 32, 32, &names, &[layer], &mut rows, ExrOptions::default())?;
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
    fn fill_segments(&mut self, segments: Vec<Segment>) -> std::io::Result<()> {
        match self.stored(&segments) {
            Some((values, mags)) => {
                self.data = values;
                self.mags = mags;
            }
            None => self.evaluate_segments(&segments)?,
        }
        self.show_segments(&segments);
        self.cached = segments;
        if let Some(p) = self.progress.as_mut() {
            p(self.done_rows);
        }
        Ok(())
    }

    /// The channels and |B| of `segments` from the checkpoint, where it holds all of them.
    fn stored(&mut self, segments: &[Segment]) -> Option<(Vec<f32>, Vec<f32>)> {
        let ch = self.channels;
        self.checkpoint.as_mut().and_then(|c| {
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
        })
    }

    /// Evaluates `segments` into `data` and `mags` and stores them in the checkpoint.
    fn evaluate_segments(&mut self, segments: &[Segment]) -> std::io::Result<()> {
        // The chunk's points, row after row, on all cores (each from its indices alone).
        use rayon::prelude::*;
        self.points.clear();
        for s in segments {
            let (grid, nu, j_lo) = (&s.grid, s.grid.nu, s.j_lo);
            self.points.par_extend(
                (0..s.points())
                    .into_par_iter()
                    .with_min_len(4096)
                    .map(|k| grid.point(k % nu, j_lo + k / nu)),
            );
        }
        let t = std::time::Instant::now();
        // B alone: the Jacobian is neither computed nor read (write_channels takes only B for
        // Quantity::B).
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
        pack(
            &field,
            derived.as_deref(),
            (&self.quantities, &self.robot),
            self.channels,
            (&mut self.data, &mut self.mags),
        );
        if let Some(c) = self.checkpoint.as_mut() {
            let (ch, mut at) = (self.channels, 0);
            for s in segments {
                let n = s.points();
                let (values, mags) = (&self.data[at * ch..(at + n) * ch], &self.mags[at..at + n]);
                c.store(s.layer, s.j_lo, s.j_end - 1, values, mags)
                    .map_err(|e| std::io::Error::other(format!("{e:#}")))?;
                at += n;
            }
        }
        self.timings.pack += t.elapsed().as_secs_f64();
        self.timings.first_dispatch = self.evaluator.first_dispatch_seconds();
        Ok(())
    }

    /// |B| of `segments` onto the display subgrid (where their layer is the one shown), and
    /// their rows counted as done.
    fn show_segments(&mut self, segments: &[Segment]) {
        let (du, dv) = self.display;
        let mut at = 0;
        for s in segments {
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

/// The evaluated chunk's channels into `data` and |B| into `mags`: each point into its own
/// place, on all cores, the same values whatever the number of threads, widened from the
/// records one point at a time (docs/output.md, "How a map is written"). Every value of
/// `data` and `mags` is written, so the kept buffers are only resized, never cleared.
fn pack(
    field: &ChunkField,
    derived: Option<&[GpuDerivedValue]>,
    (qs, robot): (&[Quantity], &RobotModel),
    ch: usize,
    (data, mags): (&mut Vec<f32>, &mut Vec<f32>),
) {
    use rayon::prelude::*;
    data.resize(field.len() * ch, 0.0);
    mags.resize(field.len(), 0.0);
    let points = data
        .par_chunks_mut(ch)
        .zip(mags.par_iter_mut())
        .enumerate()
        .with_min_len(4096);
    match field {
        ChunkField::Records(r) => points.for_each(|(k, (out, m))| {
            let d = derived.map(|d| &d[k]);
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
            let d = derived.map(|d| &d[k]);
            write_channels(&s, d, qs, robot, out);
            *m = s.magnitude() as f32;
        }),
    }
}

impl RowSource for PlaneRows<'_> {
    fn row(&mut self, layer: usize, y: usize) -> std::io::Result<&[f32]> {
        let (grid, j) = (self.grid, self.grid.nv - 1 - y);
        self.row_from(layer, j, |rows| vec![rows.rows_ending_at(layer, grid, j)])
    }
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
