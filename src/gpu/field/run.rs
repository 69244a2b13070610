//! A field run's buffers for one scene and chunk capacity, and the evaluation of chunks of
//! points through them: plan, upload, encode, dispatch and readback.

use glam::DVec3;
use rayon::prelude::*;

use crate::gpu::bindings::field as bind;
use crate::gpu::device::GpuContext;
use crate::gpu::error::GpuError;
use crate::gpu::kernel::Kernel;
use crate::gpu::layout::{DispatchParams, GpuMagnet};
use crate::gpu::pipeline::{bind_group, slice, ALIGN};
use crate::gpu::readback::{buffer, dispatch_dims, read_staging};
use crate::gpu::shared::GROUP;
use crate::physics::far_field::GL_MAX_ORDER;
use crate::physics::interp::{INTERP_NODES, LONG_ROW_NODES, TILE_MIN_ROWS};
use crate::physics::Actuator;

use super::dispatch::{Dispatch, Dispatches};
use super::*;

/// Work items per workgroup of the specialised pipelines (override `ITEMS_PER_GROUP`) on
/// a CPU device such as lavapipe, where workgroups run one after another on each core and
/// their fixed cost matters (measured on lavapipe, 1024^2 bench plane, interleaved runs: 16
/// items per workgroup 1.3-1.5x faster than 1, slightly ahead of 4). On GPUs one item per
/// workgroup keeps the occupancy.
pub const CPU_DEVICE_ITEMS_PER_GROUP: u32 = 16;

/// Distinct Gauss-Legendre order triples one magnet can need: the orders fall monotonically
/// with distance on each axis, so the triples over all distances form a chain of at most
/// 3 (GL_MAX_ORDER - 1) + 1.
const ORDER_TRIPLES_PER_MAGNET: usize = 3 * (GL_MAX_ORDER as usize - 1) + 1;

/// Dispatches of a chunk at most: per magnet near, interpolated near nodes of rows of 8 and
/// of 16 nodes and near tile nodes of tiles of 8 and 16 along the rows (five), and per order
/// triple one far, one mixed, two interpolated far nodes (8 and 16 a row) and two far tile
/// nodes dispatches; then three expansions of the tiles (rows of 8 from tiles of 8, of 16 from
/// 8 and from 16) and per node count of the rows one interpolation of the summed nodes.
fn dispatch_slots(n_magnets: usize) -> usize {
    (5 + 6 * ORDER_TRIPLES_PER_MAGNET) * n_magnets + 5
}

/// Buffers for one scene and a fixed chunk capacity.
pub struct FieldRun {
    capacity: usize,
    params: wgpu::Buffer,
    magnets: wgpu::Buffer,
    items: wgpu::Buffer,
    points: wgpu::Buffer,
    out: wgpu::Buffer,
    nodes: wgpu::Buffer,
    staging: wgpu::Buffer,
    /// The pipelines this run has dispatched, and the seconds their first dispatches took.
    first_use: std::sync::Mutex<FirstUse>,
}

/// The first dispatch of each pipeline of a run, timed apart (docs/gpu.md, "Fixed costs of a
/// run"): llvmpipe finishes compiling a pipeline at its first dispatch, a cost of the device's
/// first use that the steady evaluation does not have.
#[derive(Debug, Default)]
struct FirstUse {
    seen: std::collections::HashSet<wgpu::ComputePipeline>,
    seconds: f64,
}

/// Bytes per point of the largest buffer a chunk of a scene with `n_magnets` magnets binds:
/// the results (32), or the work items (16 bytes per group and magnet), which grow with the
/// number of magnets (the interpolation nodes are summed over magnets: 8 bytes per point).
pub fn bytes_per_point(n_magnets: usize) -> u64 {
    let items = ((n_magnets + 2) * 16).div_ceil(GROUP) as u64;
    OUT_BYTES_PER_POINT.max(items)
}

/// Bytes of the interpolation nodes of `points` points: 2 vec4 per node and group, room for
/// the [`LONG_ROW_NODES`] of a long row in every group (the `ROW_SLOT` of shaders/field.wgsl).
fn nodes_bytes(points: usize) -> u64 {
    (points.div_ceil(GROUP) * 2 * LONG_ROW_NODES) as u64 * 16
}

/// Bytes of the node slots of `tiles` tiles of rows: 2 vec4 per node, room for the
/// [`LONG_ROW_NODES`] x [`INTERP_NODES`] nodes of a tile of long rows in every slot (the
/// `TILE_SLOT` of shaders/field.wgsl).
fn tile_nodes_bytes(tiles: usize) -> u64 {
    (tiles * 2 * LONG_ROW_NODES * INTERP_NODES) as u64 * 16
}

/// Tiles of a chunk of `points` points at most: each holds at least [`TILE_MIN_ROWS`] groups
/// and no two share one.
fn max_tiles(points: usize) -> usize {
    (points / GROUP).div_ceil(TILE_MIN_ROWS)
}

/// Default points per chunk: 1 Mi points (16 MiB of points, 32 MiB of results) for small
/// scenes, fewer where `n_magnets` magnets make any buffer outgrow the device's binding limit.
pub fn default_chunk(ctx: &GpuContext, n_magnets: usize) -> usize {
    let by_binding = (ctx.max_binding_bytes() / bytes_per_point(n_magnets)) as usize;
    (1usize << 20).min(by_binding / GROUP * GROUP).max(GROUP)
}

impl FieldRun {
    /// Allocates buffers for `actuator` and chunks of at most `capacity` points (see
    /// [`default_chunk`] for a capacity that fits the device).
    pub fn new(
        ctx: &GpuContext,
        pipeline: &FieldPipeline,
        actuator: &Actuator,
        capacity: usize,
    ) -> Result<Self, GpuError> {
        ctx.checked("the field buffers", || {
            Self::new_unchecked(ctx, pipeline, actuator, capacity)
        })
    }

    fn new_unchecked(
        ctx: &GpuContext,
        _pipeline: &FieldPipeline,
        actuator: &Actuator,
        capacity: usize,
    ) -> Result<Self, GpuError> {
        if actuator.magnets.is_empty() {
            return Err(GpuError::NoMagnets);
        }
        let capacity = capacity.div_ceil(GROUP) * GROUP;
        let n_mag = actuator.magnets.len();
        let need = capacity as u64 * bytes_per_point(n_mag);
        if need > ctx.max_binding_bytes() {
            return Err(GpuError::Limits(format!(
                "a chunk of {capacity} points of {n_mag} magnets needs a {need}-byte buffer, over \
                 the device's {}-byte binding limit ({} points at most per chunk)",
                ctx.max_binding_bytes(),
                ctx.max_binding_bytes() / bytes_per_point(n_mag) / GROUP as u64 * GROUP as u64
            )));
        }
        // Magnets at a 256-byte stride, so that each can be bound alone as a uniform.
        let mag_bytes = GpuMagnet::aligned_records(actuator, ALIGN as usize);
        let n_groups = capacity / GROUP;
        let usage_s = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let params = buffer(
            ctx,
            "field params",
            dispatch_slots(n_mag) as u64 * ALIGN,
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        let magnets = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("magnets"),
            size: mag_bytes.len() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        ctx.queue.write_buffer(&magnets, 0, &mag_bytes);
        // Every group appears once per magnet (or within one of its tiles) and once in the
        // interpolation list, every tile at most once in the expansion; each list is padded
        // to the alignment.
        let items_bytes =
            (n_groups * (n_mag + 2)) as u64 * 16 + dispatch_slots(n_mag) as u64 * ALIGN;
        let items = buffer(ctx, "work items", items_bytes, usage_s);
        let points = buffer(ctx, "points", capacity as u64 * 16, usage_s);
        let out_bytes = capacity as u64 * OUT_BYTES_PER_POINT;
        let out = buffer(
            ctx,
            "field out",
            out_bytes,
            wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
        );
        // The field at the Chebyshev nodes of interpolated groups, summed over magnets: 2
        // vec4 per node and group; then the slots of the tiles.
        let nodes = buffer(
            ctx,
            "field interpolation nodes",
            nodes_bytes(capacity) + tile_nodes_bytes(max_tiles(capacity)),
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        );
        let staging = buffer(
            ctx,
            "field staging",
            out_bytes,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        Ok(Self {
            capacity,
            params,
            magnets,
            items,
            points,
            out,
            nodes,
            staging,
            first_use: std::sync::Mutex::new(FirstUse::default()),
        })
    }

    /// Seconds the first dispatch of each pipeline took on this run, each submitted and
    /// waited for alone (part of the chunks' evaluation time).
    pub fn first_dispatch_seconds(&self) -> f64 {
        self.first_use
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .seconds
    }

    /// Points per chunk.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The field at any number of points, chunk by chunk; results appended to `out` in order
    /// (B and the Jacobian for a `Vec<GpuFieldValue>`, B alone for a `Vec<GpuBValue>`).
    pub fn run_all<T: FieldRecord>(
        &self,
        ctx: &GpuContext,
        pipeline: &FieldPipeline,
        actuator: &Actuator,
        points: &[DVec3],
        out: &mut Vec<T>,
    ) -> Result<(), GpuError> {
        self.run_chunks(ctx, pipeline, actuator, points, out, None)
    }

    /// As [`Self::run_all`], timing every stage and kernel ([`ChunkProfile`]). Each dispatch
    /// is submitted and waited for alone, so this is for `bench field --breakdown`, not for
    /// production runs.
    pub fn run_all_profiled<T: FieldRecord>(
        &self,
        ctx: &GpuContext,
        pipeline: &FieldPipeline,
        actuator: &Actuator,
        points: &[DVec3],
        out: &mut Vec<T>,
    ) -> Result<ChunkProfile, GpuError> {
        let mut profile = ChunkProfile::default();
        self.run_chunks(ctx, pipeline, actuator, points, out, Some(&mut profile))?;
        for k in &mut profile.kernels {
            k.compile_seconds = pipeline.pipeline_compile_seconds(k.kernel, T::OUTPUT);
        }
        Ok(profile)
    }

    /// Chunk by chunk, each chunk's device errors (validation, out of memory) caught as
    /// its own.
    fn run_chunks<T: FieldRecord>(
        &self,
        ctx: &GpuContext,
        pipeline: &FieldPipeline,
        actuator: &Actuator,
        points: &[DVec3],
        out: &mut Vec<T>,
        mut profile: Option<&mut ChunkProfile>,
    ) -> Result<(), GpuError> {
        for chunk in points.chunks(self.capacity) {
            let profile = profile.as_deref_mut();
            ctx.checked("the field evaluation", || {
                self.run_chunk_unchecked(ctx, pipeline, actuator, chunk, out, profile)
            })?;
        }
        Ok(())
    }

    fn run_chunk_unchecked<T: FieldRecord>(
        &self,
        ctx: &GpuContext,
        pipeline: &FieldPipeline,
        actuator: &Actuator,
        points: &[DVec3],
        out: &mut Vec<T>,
        profile: Option<&mut ChunkProfile>,
    ) -> Result<(), GpuError> {
        let output = T::OUTPUT;
        let n = points.len();
        let profiled = profile.is_some();
        // The stages are timed either way (a few clock reads); kept only when profiling.
        let mut unkept = ChunkProfile::default();
        let stages = profile.unwrap_or(&mut unkept);
        let mut clock = std::time::Instant::now();
        let mut lap = |stage: &mut f64| {
            *stage += clock.elapsed().as_secs_f64();
            clock = std::time::Instant::now();
        };
        let pts: Vec<[f32; 4]> = points
            .par_iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32, 0.0])
            .collect();
        ctx.queue
            .write_buffer(&self.points, 0, bytemuck::cast_slice(&pts));
        lap(&mut stages.upload);
        let chunk = pipeline.plan(actuator, points);
        let tiles = &chunk.tiles;
        lap(&mut stages.plan);
        // One dispatch per magnet, mode and orders, each with a pipeline specialised to them;
        // interpolated groups get their nodes from one dispatch per magnet and orders (summed
        // in the group's node slots), then one interpolation of the sums for all magnets.
        let Dispatches {
            plan, item_lists, ..
        } = Dispatches::of(&chunk, n, pipeline.items_per_group);
        if plan.len() > dispatch_slots(actuator.magnets.len()) {
            return Err(GpuError::Limits(format!(
                "{} field dispatches planned, over the {} slots of {} magnets",
                plan.len(),
                dispatch_slots(actuator.magnets.len()),
                actuator.magnets.len()
            )));
        }
        // Every pipeline of the plan, compiled side by side where missing.
        let kernels: Vec<Kernel> = plan.iter().map(|d| d.kernel).collect();
        pipeline.prepare(ctx, &kernels, output)?;
        let pipelines = kernels
            .iter()
            .map(|k| pipeline.specialised_for(ctx, *k, output))
            .collect::<Result<Vec<_>, _>>()?;
        let dispatches = self.write_dispatches(ctx, &plan, &item_lists, n);
        let binds = self.bind_dispatches(ctx, pipeline, &dispatches);
        let bytes = n as u64 * output.bytes_per_point();
        let rec = Recorder {
            pipelines: &pipelines,
            binds: &binds,
            dispatches: &dispatches,
        };
        let mut enc = encoder(ctx);
        enc.clear_buffer(&self.out, 0, Some(bytes));
        enc.clear_buffer(&self.nodes, 0, Some(nodes_bytes(n)));
        if !tiles.is_empty() {
            enc.clear_buffer(
                &self.nodes,
                nodes_bytes(self.capacity),
                Some(tile_nodes_bytes(tiles.len())),
            );
        }
        if !profiled {
            self.submit_timing_first_uses(ctx, &rec, enc, bytes)?;
        } else {
            // Each dispatch submitted and waited for alone, timed per kernel.
            ctx.queue.submit([enc.finish()]);
            ctx.wait()?;
            lap(&mut stages.encode);
            for (i, d) in plan.iter().enumerate() {
                let mut enc = encoder(ctx);
                rec.record(&mut enc, i..i + 1);
                ctx.queue.submit([enc.finish()]);
                ctx.wait()?;
                let mut seconds = 0.0;
                lap(&mut seconds);
                stages.device += seconds;
                stages.add_kernel(d.kernel, item_lists[d.list].len(), seconds);
            }
            let mut enc = encoder(ctx);
            enc.copy_buffer_to_buffer(&self.out, 0, &self.staging, 0, bytes);
            ctx.queue.submit([enc.finish()]);
        }
        if out.is_empty() {
            read_staging(ctx, &self.staging, bytes, out)?;
        } else {
            let mut chunk: Vec<T> = Vec::new();
            read_staging(ctx, &self.staging, bytes, &mut chunk)?;
            out.extend_from_slice(&chunk);
        }
        lap(&mut stages.readback);
        Ok(())
    }

    /// Records and submits every dispatch, a pipeline's first dispatch alone and timed
    /// (FirstUse), then the copy of the outputs to the staging buffer; the order of the
    /// dispatches, and so every sum, is the same as in one submission.
    fn submit_timing_first_uses(
        &self,
        ctx: &GpuContext,
        rec: &Recorder<'_>,
        mut enc: wgpu::CommandEncoder,
        bytes: u64,
    ) -> Result<(), GpuError> {
        let mut first = self.first_use.lock().unwrap_or_else(|p| p.into_inner());
        let mut start = 0;
        for (i, p) in rec.pipelines.iter().enumerate() {
            if first.seen.insert(p.clone()) {
                rec.record(&mut enc, start..i);
                ctx.queue.submit([enc.finish()]);
                ctx.wait()?;
                let t = std::time::Instant::now();
                let mut one = encoder(ctx);
                rec.record(&mut one, i..i + 1);
                ctx.queue.submit([one.finish()]);
                ctx.wait()?;
                first.seconds += t.elapsed().as_secs_f64();
                enc = encoder(ctx);
                start = i + 1;
            }
        }
        drop(first);
        rec.record(&mut enc, start..rec.pipelines.len());
        enc.copy_buffer_to_buffer(&self.out, 0, &self.staging, 0, bytes);
        ctx.queue.submit([enc.finish()]);
        Ok(())
    }

    /// Lays out a chunk's item lists (each padded to the alignment) and per-dispatch uniforms
    /// and writes them; per dispatch its magnet, item offset in bytes, item count and grid.
    fn write_dispatches(
        &self,
        ctx: &GpuContext,
        plan: &[Dispatch],
        item_lists: &[Vec<[u32; 4]>],
        n: usize,
    ) -> Vec<DispatchAt> {
        let mut item_data: Vec<[u32; 4]> = Vec::new();
        let mut list_offsets = Vec::with_capacity(item_lists.len());
        for items in item_lists {
            list_offsets.push(item_data.len() as u64 * 16);
            item_data.extend_from_slice(items);
            while (item_data.len() as u64 * 16) % ALIGN != 0 {
                item_data.push([0; 4]);
            }
        }
        let mut params = vec![0u8; plan.len() * ALIGN as usize];
        // The tiles' slots follow every group's slots of a full chunk (in vec4).
        let tile_base = nodes_bytes(self.capacity) / 16;
        let mut dispatches = Vec::with_capacity(plan.len());
        for (slot, d) in plan.iter().enumerate() {
            let count = item_lists[d.list].len();
            let (gx, gy) = dispatch_dims(d.workgroups);
            let p = DispatchParams {
                n_points: n as u32,
                n_items: count as u32,
                groups_x: gx,
                tile_base: tile_base as u32,
            };
            let at = slot * ALIGN as usize;
            params[at..at + 16].copy_from_slice(bytemuck::bytes_of(&p));
            dispatches.push(DispatchAt {
                magnet: d.magnet,
                offset: list_offsets[d.list],
                count,
                grid: (gx, gy),
            });
        }
        ctx.queue
            .write_buffer(&self.items, 0, bytemuck::cast_slice(&item_data));
        ctx.queue.write_buffer(&self.params, 0, &params);
        dispatches
    }

    /// One bind group per dispatch: its uniforms, its magnet and its items.
    fn bind_dispatches(
        &self,
        ctx: &GpuContext,
        pipeline: &FieldPipeline,
        dispatches: &[DispatchAt],
    ) -> Vec<wgpu::BindGroup> {
        let magnet_bytes = std::mem::size_of::<GpuMagnet>() as u64;
        dispatches
            .iter()
            .enumerate()
            .map(|(slot, d)| {
                bind_group(
                    ctx,
                    "field dispatch",
                    &pipeline.layout,
                    &[
                        (bind::PARAMS, slice(&self.params, slot as u64 * ALIGN, 16)),
                        (
                            bind::MAGNET,
                            slice(&self.magnets, d.magnet as u64 * ALIGN, magnet_bytes),
                        ),
                        (
                            bind::ITEMS,
                            slice(&self.items, d.offset, d.count as u64 * 16),
                        ),
                        (bind::POINTS, self.points.as_entire_binding()),
                        (bind::OUT, self.out.as_entire_binding()),
                        (bind::NODES, self.nodes.as_entire_binding()),
                    ],
                )
            })
            .collect()
    }
}

/// Where a dispatch reads: its magnet's slot, its items (offset in bytes and count) and its
/// grid of workgroups.
struct DispatchAt {
    magnet: usize,
    offset: u64,
    count: usize,
    grid: (u32, u32),
}

fn encoder(ctx: &GpuContext) -> wgpu::CommandEncoder {
    ctx.device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("field"),
        })
}

/// A chunk's dispatches ready to record: their pipelines, bind groups and grids.
struct Recorder<'a> {
    pipelines: &'a [wgpu::ComputePipeline],
    binds: &'a [wgpu::BindGroup],
    dispatches: &'a [DispatchAt],
}

impl Recorder<'_> {
    /// Records the dispatches `range` in one compute pass.
    fn record(&self, enc: &mut wgpu::CommandEncoder, range: std::ops::Range<usize>) {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("field"),
            timestamp_writes: None,
        });
        for i in range {
            let (gx, gy) = self.dispatches[i].grid;
            pass.set_pipeline(&self.pipelines[i]);
            pass.set_bind_group(0, &self.binds[i], &[]);
            pass.dispatch_workgroups(gx, gy, 1);
        }
    }
}
