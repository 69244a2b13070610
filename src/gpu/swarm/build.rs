//! A swarm run's construction: its inputs checked, the workspace tiling and the field work
//! lists planned, its buffers made and bound, the robots uploaded in their device order.

use super::designs::{self, RunTiles};
use super::*;
use crate::gpu::layout::GpuDesign;
use crate::gpu::swarm_pipeline::Kernel;

/// The float32 constants of one population.
fn gpu_population(pc: &crate::swarm::step::PopConstants) -> GpuPopulation {
    let (model, ms, chi, moment) = force_model_params(&pc.model);
    let f = |x: f64| x as f32;
    GpuPopulation {
        moment: [f(moment.x), f(moment.y), f(moment.z), model as f32],
        weight: [f(pc.weight.x), f(pc.weight.y), f(pc.weight.z), f(pc.radius)],
        mag: [f(pc.volume), f(ms), f(chi), f(pc.inv_gamma)],
        motion: [f(pc.decay), f(pc.relax), f(pc.sigma_v), f(pc.noise_a)],
        noise: [f(pc.noise_b), 0.0, 0.0, 0.0],
    }
}

/// Checks the run's inputs and plans the workspace tiling when the field is interpolated
/// (`simulation.field`, docs/swarm.md): one for the run's magnets, or with `batch` one per
/// design; `interpolated` without a tiling is an error.
fn tiling(
    actuator: &Actuator,
    setup: &SwarmSetup,
    batch: Option<&BatchLayout>,
) -> Result<Option<RunTiles>, GpuError> {
    let n = setup.initial.len();
    if n == 0 {
        return Err(GpuError::NoRobots);
    }
    if n >= 1 << 24 {
        return Err(GpuError::Limits(format!(
            "{n} robots; at most {} per GPU run",
            (1 << 24) - 1
        )));
    }
    if actuator.magnets.is_empty() {
        return Err(GpuError::NoMagnets);
    }
    let min_radius = setup
        .pops
        .iter()
        .map(|p| p.radius)
        .fold(f64::INFINITY, f64::min);
    let ws = &setup.ctx.workspace;
    if let Some(b) = batch {
        return designs::batch_tiles(b, ws, setup.ctx.field, min_radius);
    }
    let tiles = FieldTiles::for_run(actuator, ws, setup.ctx.field, min_radius);
    if tiles.is_none() && setup.ctx.field == FieldEvaluation::Interpolated {
        return Err(GpuError::NoTiling {
            max_nodes: MAX_TILE_NODES,
        });
    }
    Ok(tiles.map(RunTiles::one))
}

/// The buffers every field work list binds.
struct FieldListBuffers<'a> {
    params: &'a wgpu::Buffer,
    magnets: &'a wgpu::Buffer,
    items: &'a wgpu::Buffer,
    points: &'a wgpu::Buffer,
    field: &'a wgpu::Buffer,
}

/// Per work list: the field pipeline specialised to its kernel and a bind group of its
/// magnet's record and its slice of the work items.
fn field_list_binds(
    ctx: &GpuContext,
    pipe: &SwarmPipeline,
    work: &WorkLists,
    b: &FieldListBuffers<'_>,
    list_stride: usize,
) -> Result<Vec<FieldList>, GpuError> {
    // The row interpolation of field maps is not used here (robots are not grid rows):
    // an empty node buffer.
    let no_nodes = buffer(ctx, "swarm no nodes", 16, wgpu::BufferUsages::STORAGE);
    let mut field_lists = Vec::with_capacity(work.specs.len());
    for (list, spec) in work.specs.iter().enumerate() {
        let bind = bind_group(
            ctx,
            "swarm field",
            &pipe.field.layout,
            &[
                (fbind::PARAMS, b.params.as_entire_binding()),
                (
                    fbind::MAGNET,
                    slice(
                        b.magnets,
                        spec.magnet as u64 * ALIGN,
                        std::mem::size_of::<GpuMagnet>() as u64,
                    ),
                ),
                (
                    fbind::ITEMS,
                    slice(
                        b.items,
                        (list * list_stride) as u64 * 16,
                        list_stride as u64 * 16,
                    ),
                ),
                (fbind::POINTS, b.points.as_entire_binding()),
                (fbind::OUT, b.field.as_entire_binding()),
                (fbind::NODES, no_nodes.as_entire_binding()),
            ],
        );
        let pipeline = pipe.field.specialised(ctx, spec.kernel)?;
        field_lists.push(FieldList { pipeline, bind });
    }
    Ok(field_lists)
}

/// A run's buffers, before they are bound.
struct RunBuffers {
    params: wgpu::Buffer,
    fparams: wgpu::Buffer,
    mag_uniform: wgpu::Buffer,
    mag_storage: wgpu::Buffer,
    clock: wgpu::Buffer,
    lists: wgpu::Buffer,
    args: wgpu::Buffer,
    items: wgpu::Buffer,
    points: wgpu::Buffer,
    qpos: wgpu::Buffer,
    qvel: wgpu::Buffer,
    field: wgpu::Buffer,
    pops: wgpu::Buffer,
    posts: wgpu::Buffer,
    staging: wgpu::Buffer,
    tile_items: wgpu::Buffer,
    designs: wgpu::Buffer,
}

impl RunBuffers {
    /// The buffers of a run of `sizes`, those known now filled (parameters, magnets, work
    /// lists, populations, posts, designs); the robots' states and points come in `upload`.
    fn new(
        ctx: &GpuContext,
        setup: &SwarmSetup,
        actuator: &Actuator,
        params: &SwarmParams,
        sizes: &RunSizes,
        work: &WorkLists,
        designs: &[GpuDesign],
    ) -> Self {
        let n = setup.initial.len();
        let (n_points, list_stride, n_lists) = (sizes.n_points, sizes.list_stride, sizes.n_lists);
        let uni = wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST;
        let sto = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let fparams = DispatchParams {
            n_points: n_points as u32,
            n_items: u32::MAX,
            groups_x: 0,
            tile_base: 0,
        };
        let (mu, ms) = magnet_bytes(actuator);
        let pops: Vec<GpuPopulation> = setup.pops.iter().map(gpu_population).collect();
        let posts: Vec<[f32; 4]> = setup
            .ctx
            .workspace
            .obstacles
            .iter()
            .map(|o| [o.center[0] as f32, o.center[1] as f32, o.radius as f32, 0.0])
            .collect();
        let io = sto | wgpu::BufferUsages::COPY_SRC;
        let storage = wgpu::BufferUsages::STORAGE;
        Self {
            params: filled(ctx, "swarm params", bytemuck::bytes_of(params), uni),
            fparams: filled(ctx, "swarm field params", bytemuck::bytes_of(&fparams), uni),
            mag_uniform: filled(ctx, "swarm magnets (uniform)", &mu, uni),
            mag_storage: filled(ctx, "swarm magnets", &ms, sto),
            clock: filled(ctx, "swarm clock", bytemuck::cast_slice(&[0u32; 4]), sto),
            lists: filled(
                ctx,
                "swarm work lists",
                bytemuck::cast_slice(&work.table),
                sto,
            ),
            // One more entry: the tile interpolation's (group, tile) items.
            args: buffer(
                ctx,
                "swarm dispatch args",
                (n_lists + 1) as u64 * 12,
                storage | wgpu::BufferUsages::INDIRECT | wgpu::BufferUsages::COPY_SRC,
            ),
            items: buffer(
                ctx,
                "swarm work items",
                (n_lists * list_stride) as u64 * 16,
                storage,
            ),
            points: buffer(ctx, "swarm points", n_points as u64 * 16, io),
            qpos: buffer(ctx, "swarm positions", n as u64 * 16, io),
            qvel: buffer(ctx, "swarm velocities", n as u64 * 16, io),
            field: buffer(ctx, "swarm field", n_points as u64 * 32, io),
            pops: filled(ctx, "swarm populations", bytemuck::cast_slice(&pops), sto),
            posts: filled(ctx, "swarm posts", bytemuck::cast_slice(&posts), sto),
            staging: buffer(
                ctx,
                "swarm staging",
                n as u64 * 32,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            tile_items: buffer(
                ctx,
                "swarm tile items",
                (MAX_GROUP_TILES * sizes.n_groups + GROUP) as u64 * 16,
                storage,
            ),
            designs: filled(ctx, "swarm designs", bytemuck::cast_slice(designs), sto),
        }
    }

    /// The step kernels' bind group (every buffer) and the tile interpolation's.
    fn bind_groups(
        &self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
    ) -> (wgpu::BindGroup, wgpu::BindGroup) {
        let bufs: [(u32, &wgpu::Buffer); 14] = [
            (bind::PARAMS, &self.params),
            (bind::MAGNETS, &self.mag_storage),
            (bind::CLOCK, &self.clock),
            (bind::ARGS, &self.args),
            (bind::ITEMS, &self.items),
            (bind::POINTS, &self.points),
            (bind::QPOS, &self.qpos),
            (bind::QVEL, &self.qvel),
            (bind::FIELD, &self.field),
            (bind::POPS, &self.pops),
            (bind::POSTS, &self.posts),
            (bind::LISTS, &self.lists),
            (bind::TILE_ITEMS, &self.tile_items),
            (bind::DESIGNS, &self.designs),
        ];
        let whole = |only: Option<&[u32]>| -> Vec<(u32, wgpu::BindingResource<'_>)> {
            bufs.iter()
                .filter(|(i, _)| only.is_none_or(|o| o.contains(i)))
                .map(|(i, b)| (*i, b.as_entire_binding()))
                .collect()
        };
        let bind = bind_group(ctx, "swarm", &pipe.layout, &whole(None));
        let apply_bind = bind_group(
            ctx,
            "swarm tiles",
            &pipe.apply_layout,
            &whole(Some(&bind::TILE_APPLY)),
        );
        (bind, apply_bind)
    }
}

impl SwarmRun {
    /// Uploads the swarm of `setup` in the field of `actuator`. Device errors (a buffer over a
    /// limit not checked here) come back as [`GpuError`], never as a panic.
    pub fn new(
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        actuator: &Actuator,
        setup: &SwarmSetup,
    ) -> Result<Self, GpuError> {
        ctx.checked("the swarm's buffers", || {
            Self::new_unchecked(ctx, pipe, actuator, setup, None, None)
        })
    }

    /// As [`Self::new`] for steering worlds whose field points leave the workspace with their
    /// arms: `tiles` (a tiling of the box those points take, `FieldTiles::plan_in_box`) serves
    /// the steering steps of every segment whose field points lie in it; None: the field
    /// directly at every robot (as with `setup`'s own field setting).
    pub fn new_steering(
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        actuator: &Actuator,
        setup: &SwarmSetup,
        tiles: Option<FieldTiles>,
    ) -> Result<Self, GpuError> {
        ctx.checked("the steering worlds' buffers", || {
            Self::new_unchecked(ctx, pipe, actuator, setup, None, tiles)
        })
    }

    /// Uploads many designs' swarms as one run (design sweeps; docs/sweeps.md, "Batched
    /// basins"): each robot feels only its own design's magnets and converges to its own
    /// design's point; every dispatch serves every design. The field is interpolated over each
    /// design's own workspace tiles (`batch_nodes_main` for its nodes, `multi_step_tiles_main`
    /// for its robots) where every design has a tiling, else evaluated directly at every robot
    /// (the closed form or the dipole sum chosen per point, the dipole sum's orders fixed for
    /// the run by `BatchLayout::far_orders`).
    pub fn new_batch(
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        layout: &BatchLayout,
    ) -> Result<Self, GpuError> {
        ctx.checked("the batched swarm's buffers", || {
            Self::new_unchecked(
                ctx,
                pipe,
                &layout.actuator,
                &layout.setup,
                Some(layout),
                None,
            )
        })
    }

    fn new_unchecked(
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        actuator: &Actuator,
        setup: &SwarmSetup,
        batch: Option<&BatchLayout>,
        tiles_given: Option<FieldTiles>,
    ) -> Result<Self, GpuError> {
        let n = setup.initial.len();
        let ws = &setup.ctx.workspace;
        let planned = tiling(actuator, setup, batch)?;
        let run_tiles = tiles_given.map(RunTiles::one).or(planned);
        // The run's tiling (a batched run's: its first design's, for the parameters; its
        // designs' records hold their own).
        let tiles = run_tiles.as_ref().map(|t| t.tilings[0].clone());
        let n_mag = actuator.magnets.len();
        let k = pipe.field.items_per_group as usize;
        // A batched run plans nothing: no work lists (one placeholder entry).
        let work = if batch.is_some() {
            WorkLists {
                specs: Vec::new(),
                table: vec![[0; 4]],
            }
        } else {
            work_lists(actuator, ws)
        };
        let sizes = RunSizes::new(
            n,
            run_tiles.as_ref().map(RunTiles::n_nodes),
            work.specs.len(),
            k,
            n_mag,
            ctx.max_binding_bytes(),
        )?;
        let mut params = swarm_params(setup, actuator, tiles.as_ref(), &sizes, k);
        if let Some(b) = batch {
            params.groups_per_design = (b.per_design / GROUP) as u32;
        }
        let designs = designs::design_records(batch, run_tiles.as_ref(), setup, n_mag, params.cp);
        let b = RunBuffers::new(ctx, setup, actuator, &params, &sizes, &work, &designs);
        let (bind, apply_bind) = b.bind_groups(ctx, pipe);
        let field_lists = field_list_binds(
            ctx,
            pipe,
            &work,
            &FieldListBuffers {
                params: &b.fparams,
                magnets: &b.mag_uniform,
                items: &b.items,
                points: &b.points,
                field: &b.field,
            },
            sizes.list_stride,
        )?;
        let (order, per_design) = match batch {
            Some(b) => (batched_order(b), b.per_design),
            None => (morton_order(setup), n),
        };
        // Where every robot's field is evaluated directly, the fused kernel takes the steps.
        let fused_orders = match batch {
            Some(b) => b.far_orders(),
            None => crate::swarm::batch::far_orders(actuator, ws),
        };
        let n_lists = sizes.n_lists;
        let run = Self {
            n,
            order,
            designs: match batch {
                Some(b) => Some((
                    b.designs.len(),
                    pipe.kernel(ctx, Kernel::BatchField(b.far_orders()))?,
                )),
                None => None,
            },
            per_design,
            n_magnets: n_mag,
            steps_done: 0,
            tiles,
            workspace: ws.clone(),
            max_radius: setup.max_radius(),
            params,
            params_buf: b.params,
            mag_uniform: b.mag_uniform,
            mag_storage: b.mag_storage,
            args: b.args,
            clock: b.clock,
            field: b.field,
            qpos: b.qpos,
            qvel: b.qvel,
            points: b.points,
            staging: b.staging,
            bind,
            apply_bind,
            field_lists,
            n_lists,
            robot_dims: dispatch_dims(sizes.n_groups as u32),
            plan_dims: dispatch_dims(sizes.total_groups.div_ceil(GROUP) as u32),
            list_groups: (n_lists as u32 + 1).div_ceil(GROUP as u32),
            fused_orders,
            nodes_ready: false,
            steps_per_dispatch: None,
            frames: None,
            actuator: actuator.clone(),
            shifts: None,
            disturbers: steer_steps::Disturbers::default(),
            tiled_segments: 0,
            cpu_device: ctx.adapter.get_info().device_type == wgpu::DeviceType::Cpu,
        };
        let nodes = run_tiles.map_or(Vec::new(), |t| t.node_points(ws));
        run.upload(ctx, setup, &nodes);
        Ok(run)
    }

    /// Uploads the robots' states and field points, and the tile nodes `nodes` (every
    /// design's, w = its design) after them.
    fn upload(&self, ctx: &GpuContext, setup: &SwarmSetup, nodes: &[[f32; 4]]) {
        let ws = &setup.ctx.workspace;
        let mut pts = Vec::with_capacity(self.n);
        let mut qp = Vec::with_capacity(self.n);
        let mut qv = Vec::with_capacity(self.n);
        for &i in &self.order {
            let (s, pop) = (&setup.initial[i as usize], setup.pop_of[i as usize]);
            // points.w carries the robot's index in its design (exact in f32 below 2^24) for
            // its noise.
            pts.push(f4(
                ws.from_plane(s.q),
                (i as usize % self.per_design) as f64,
            ));
            qp.push(f4(s.q, pop as f64));
            qv.push(f4(s.vel, s.t_enter));
        }
        if let Some(first) = nodes.first() {
            // The padding of the robots' last group sits at the first node (a harmless,
            // valid point; its sums are never read).
            pts.resize(self.params.node_first as usize, *first);
            pts.extend_from_slice(nodes);
        }
        ctx.queue
            .write_buffer(&self.points, 0, bytemuck::cast_slice(&pts));
        ctx.queue
            .write_buffer(&self.qpos, 0, bytemuck::cast_slice(&qp));
        ctx.queue
            .write_buffer(&self.qvel, 0, bytemuck::cast_slice(&qv));
    }
}
