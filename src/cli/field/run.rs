//! One map of `magswarm field`: its inputs checked, the device opened (or found open), the map
//! evaluated and streamed into `field.exr` while the heat map's frame is built beside it, then
//! the figure, the manifest and the one-line summary.

use std::io::IsTerminal;
use std::time::Instant;

use anyhow::Context;

use magswarm::engine::{Engine, FieldEngine};
use magswarm::fieldmap::{
    slices_per_chunk, BoxRows, MapHeader, PlaneRows, Quantity, RobotModel, RowTimings,
};
use magswarm::figures::FieldMapFrame;
use magswarm::grid::PlaneGrid;
use magswarm::output::checkpoint::Checkpoint;
use magswarm::output::exr_map::{write_exr_with, ExrLayer, ExrOptions};
use magswarm::output::exr_zip::DEFAULT_ZIP_LEVEL;
use magswarm::output::staged::StagedDir;
use magswarm::scene::Scene;

use super::checkpoint::open_checkpoint;
use super::{
    check_disk, field_engine, map_chunk, map_grid, quantities_of, robot_of, zip_level_of,
    FieldArgs, MapGrid, SharedDevice,
};

/// A map's inputs, checked before anything is opened or written.
struct MapInputs {
    scene: Scene,
    map: MapGrid,
    quantities: Vec<Quantity>,
    robot: RobotModel,
    zip_level: Option<u8>,
}

impl MapInputs {
    fn of(args: &FieldArgs) -> anyhow::Result<Self> {
        let inputs = Self {
            scene: crate::cli::load_scene(args.scene.as_deref())?,
            map: map_grid(args)?,
            quantities: quantities_of(args)?,
            robot: robot_of(args)?,
            zip_level: zip_level_of(args)?,
        };
        check_disk(args, &inputs.quantities, &inputs.map)?;
        Ok(inputs)
    }
}

/// How a map was evaluated: its chunks, the EXR's channels and where the time went.
struct MapRecord {
    names: Vec<String>,
    units: String,
    plane_desc: String,
    rows_per_chunk: usize,
    slices: usize,
    files: Vec<String>,
    resumed: Option<serde_json::Value>,
    timings: serde_json::Value,
}

/// Makes the map of `args.scene` into `args.output.out`, on the device `shared` holds (opened by the
/// run's first map).
pub fn run_map<'e>(args: &FieldArgs, shared: &mut SharedDevice<'e>) -> anyhow::Result<()> {
    let t_start = Instant::now();
    let inputs = MapInputs::of(args)?;
    let (scene, map) = (&inputs.scene, &inputs.map);
    let (grid, (nu, nv)) = (map.grid, (map.grid.nu, map.grid.nv));
    // The first map of a run opens the device and reports it; the others find it open.
    let (engine, first, device_s) = open_engine(args, shared)?;
    let mut staged =
        crate::cli::staged_out(&args.output.out, &crate::cli::scene_inputs(&args.scene))?;

    // Evaluate and stream the EXR (the field engine's compilation a part of it).
    let t_eval = Instant::now();
    if shared.field.is_none() {
        shared.field = Some(field_engine(args, engine, &inputs.quantities)?);
    }
    let field = shared.field.as_ref().expect("made above");
    // This map's compilation: all of the engine's for the first map, its plans' after.
    let compile_base = if first { 0.0 } else { field.compile_seconds() };
    let chunk = map_chunk(
        args,
        field,
        scene.actuator.magnets.len(),
        (nu, grid.len() * map.layers()),
    )?;
    // Pipelines a chunk's plan needs are compiled when it first needs them, inside the
    // evaluation: what was compiled before it is subtracted from the steady time below.
    let compiled_before = field.compile_seconds();
    let rows_per_chunk = (chunk / nu).max(1);
    // A box evaluates whole slices together where several fit in a chunk (BoxRows).
    let slices = slices_per_chunk(rows_per_chunk, nv, map.layers());
    // The GPU's buffers are made for one chunk (or the whole grid, or those slices, if
    // smaller).
    let evaluator = field.evaluator(&scene.actuator, chunk.min(grid.len() * slices))?;
    let mut checkpoint = open_checkpoint(
        args,
        scene,
        engine,
        &grid,
        &map.box_z,
        (rows_per_chunk, slices),
    )?;
    let header = MapHeader::new(
        &scene.origin,
        &grid,
        map.box_z.as_deref(),
        &inputs.quantities,
        engine.precision(),
    );
    let rows = plane_rows(&inputs, evaluator, chunk, checkpoint.as_mut());
    // The plane the heat map shows (a box's middle slice) and its description.
    let shown = shown_plane(grid, &map.box_z, &map.desc);
    let evaluated = evaluate_with_frame(args, &inputs, &mut staged, rows, (&header, &shown));
    let (magnitude, stages, frame, frame_s) = match evaluated {
        Ok(r) => r,
        Err(e) => {
            if let Some(c) = &checkpoint {
                log::info!(
                    "{} finished chunk(s) of this map are kept in {}; rerun the same \
                     command with --resume to continue",
                    c.reused() + c.stored(),
                    c.dir().display()
                );
            }
            return Err(e);
        }
    };
    let eval_s = t_eval.elapsed().as_secs_f64();

    // Heat map of |B|, on the frame built beside the map, with the maxima its |B| shows.
    let t_png = Instant::now();
    let fig = frame.with_magnitude(&magnitude);
    let written =
        crate::cli::figure_out::write_figure(&mut staged, "bmag", &fig, &args.output.format)?;
    let png_s = t_png.elapsed().as_secs_f64();

    let compiled = field.compile_seconds();
    let record = MapRecord {
        names: header.names,
        units: header.units,
        plane_desc: shown.1,
        rows_per_chunk,
        slices,
        files: std::iter::once("field.exr".to_string())
            .chain(written.files.iter().cloned())
            .chain(std::iter::once("manifest.json".to_string()))
            .collect(),
        resumed: checkpoint.as_ref().map(
            |c| serde_json::json!({ "chunks_reused": c.reused(), "chunks_evaluated": c.stored() }),
        ),
        timings: serde_json::json!({
            "open_device": device_s,
            // This map's: the engine's own (the first map of a run) and its plans'.
            "compile_pipelines": compiled - compile_base,
            // Each pipeline's first dispatch, timed alone (inside "evaluate").
            "first_dispatch": stages.first_dispatch,
            "evaluate_and_write_exr": eval_s,
            "evaluate": stages.evaluate,
            // The evaluation less the pipelines compiled during it and their first
            // dispatches: what the map's points cost once the device is warm.
            "evaluate_steady": (stages.evaluate - (compiled - compiled_before)
                - stages.first_dispatch)
                .max(0.0),
            "pack_channels": stages.pack,
            "waiting_for_compression_and_disk": (eval_s - stages.evaluate - stages.pack).max(0.0),
            "heat_map": png_s,
            "heat_map_draw_and_encode": written.seconds,
            "heat_map_frame_beside_the_map": frame_s,
            "total": t_start.elapsed().as_secs_f64(),
        }),
    };
    let manifest = map_manifest(args, &inputs, engine, field, &record);
    finish_map(args, map, engine, (staged, &manifest), checkpoint, t_start)
}

/// The run's engine, opened by its first map (`true`, with the seconds it took) and found
/// open by the others.
fn open_engine<'e>(
    args: &FieldArgs,
    shared: &SharedDevice<'e>,
) -> anyhow::Result<(&'e Engine, bool, f64)> {
    let t_device = Instant::now();
    let first = shared.engine.get().is_none();
    if first {
        let _ = shared.engine.set(crate::cli::engine(args.backend)?);
    }
    let engine: &'e Engine = shared.engine.get().expect("opened above");
    let device_s = if first {
        t_device.elapsed().as_secs_f64()
    } else {
        0.0
    };
    Ok((engine, first, device_s))
}

/// The map's row source on `evaluator`: `chunk` points an evaluation, reading and writing
/// `checkpoint`, its progress shown on a terminal.
fn plane_rows<'a>(
    inputs: &MapInputs,
    evaluator: magswarm::engine::Evaluator<'a>,
    chunk: usize,
    checkpoint: Option<&'a mut Checkpoint>,
) -> PlaneRows<'a> {
    let grid = inputs.map.grid;
    let display = display_size(&grid);
    let mut rows = PlaneRows::new(
        grid,
        evaluator,
        inputs.quantities.clone(),
        inputs.robot,
        chunk,
        display,
    );
    if let Some(c) = checkpoint {
        rows = rows.with_checkpoint(c);
    }
    let terminal = std::io::stderr().is_terminal();
    let all = grid.nv * inputs.map.layers();
    rows.on_progress(move |done| {
        if terminal {
            eprint!(
                "\rfield: {:5.1} % of {all} rows",
                100.0 * done as f64 / all as f64
            );
        }
    });
    rows
}

/// The heat map's size: the map's, at most 1024 a side.
fn display_size(grid: &PlaneGrid) -> (usize, usize) {
    (grid.nu.min(1024), grid.nv.min(1024))
}

/// Evaluates `rows` into `field.exr` while the heat map's frame (the magnet mask, the arrows,
/// the legend: the scene and the grid alone) is built on a thread beside it; returns |B| on
/// the heat map's grid, where the rows spent their time, the frame and its seconds. The maxima
/// of |B| are then found from the map's own |B| (`FieldMapFrame::with_magnitude`).
fn evaluate_with_frame(
    args: &FieldArgs,
    inputs: &MapInputs,
    staged: &mut StagedDir,
    rows: PlaneRows<'_>,
    (header, (shown_grid, plane_desc)): (&MapHeader, &(PlaneGrid, String)),
) -> anyhow::Result<(Vec<f32>, RowTimings, FieldMapFrame, f64)> {
    let map = &inputs.map;
    let grid = map.grid;
    let options = ExrOptions {
        compression: args.exr_compression,
        zip_level: inputs.zip_level.unwrap_or(DEFAULT_ZIP_LEVEL),
        threads: 0,
    };
    let prepare_frame = || {
        let t = Instant::now();
        let frame = FieldMapFrame::new(
            &inputs.scene.actuator,
            inputs.scene.name.as_deref(),
            shown_grid,
            display_size(&grid),
            plane_desc,
            &map.u_label,
            &map.v_label,
        );
        (frame, t.elapsed().as_secs_f64())
    };
    let (result, frame) = std::thread::scope(|s| {
        let frame = s.spawn(prepare_frame);
        let result = write_map(
            staged,
            (grid.nu, grid.nv),
            (&header.names, &header.layers),
            rows,
            &map.box_z,
            options,
        );
        (result, frame.join())
    });
    let (frame, frame_s) =
        frame.map_err(|_| anyhow::anyhow!("internal error: the heat map's frame panicked"))?;
    let (magnitude, stages) = result?;
    if std::io::stderr().is_terminal() {
        eprintln!();
    }
    Ok((magnitude, stages, frame, frame_s))
}

/// The map's `manifest.json`.
fn map_manifest(
    args: &FieldArgs,
    inputs: &MapInputs,
    engine: &Engine,
    field: &FieldEngine<'_>,
    r: &MapRecord,
) -> serde_json::Value {
    let (map, grid) = (&inputs.map, inputs.map.grid);
    let plane = grid.plane;
    let rows = r.rows_per_chunk.min(grid.nv);
    crate::cli::manifest(
        &inputs.scene,
        engine,
        serde_json::json!({
            "grid": {
                "kind": if map.box_z.is_some() { "box" } else { "plane" },
                "box_z_slices_m": map.box_z,
                "description": r.plane_desc,
                "origin_m": plane.origin.to_array(),
                "u_axis": plane.u.to_array(),
                "v_axis": plane.v.to_array(),
                "u_range_m": grid.u_range,
                "v_range_m": grid.v_range,
                "resolution": [grid.nu, grid.nv],
                "sampling": "pixel centres",
            },
            "quantities": args.quantities,
            "channels": r.names,
            "units": r.units,
            "robot_for_force": { "radius_m": args.robot_radius, "ms_a_per_m": args.robot_ms, "model": "saturated, aligned" },
            "files": r.files,
            "resume": r.resumed,
            "exr_compression": args.exr_compression.name(),
            "exr_zip_level": inputs.zip_level,
            "plan": if engine.gpu().is_some() { Some(args.plan.name()) } else { None },
            "pipelines_compiled": field.pipelines_compiled(),
            // What one evaluation covers: whole rows of a slice, or whole slices of a box.
            "chunk": {
                "points": rows * grid.nu * r.slices,
                "rows": rows,
                "slices": r.slices,
            },
            "timings_s": r.timings,
        }),
    )
}

/// Writes the manifest, moves the map into place, removes its finished checkpoint and prints
/// the summary line.
fn finish_map(
    args: &FieldArgs,
    map: &MapGrid,
    engine: &Engine,
    (staged, manifest): (StagedDir, &serde_json::Value),
    checkpoint: Option<Checkpoint>,
    t_start: Instant,
) -> anyhow::Result<()> {
    let files = crate::cli::finish_run(staged, manifest)?;
    magswarm::output::cleanup::set_interrupt_note(None);
    if let Some(c) = checkpoint {
        if c.reused() > 0 {
            eprintln!(
                "field: resumed: {} chunk(s) read back, {} evaluated",
                c.reused(),
                c.stored()
            );
        }
        c.finish()
            .context("the map was written, but its --resume folder could not be removed")?;
    }
    let (nu, nv) = (map.grid.nu, map.grid.nv);
    eprintln!(
        "field: {} samples of {} on {} ({}) in {:.2} s -> {}",
        match &map.box_z {
            None => format!("{nu}x{nv}"),
            Some(z) => format!("{nu}x{nv}x{}", z.len()),
        },
        args.quantities,
        engine.adapter(),
        engine.precision(),
        t_start.elapsed().as_secs_f64(),
        files
            .iter()
            .map(|f| f.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

/// Writes `field.exr` into the staging folder from `rows` (a plane, or a box of slices);
/// returns |B| on the display subgrid of the plane shown in the heat map ([`shown_plane`])
/// and where the rows spent their time.
fn write_map(
    staged: &mut StagedDir,
    (nu, nv): (usize, usize),
    (names, layers): (&[String], &[ExrLayer]),
    mut rows: PlaneRows<'_>,
    box_z: &Option<Vec<f64>>,
    options: ExrOptions,
) -> anyhow::Result<(Vec<f32>, RowTimings)> {
    let exr_path = staged.file("field.exr");
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create_new(true)
        .open(&exr_path)
        .with_context(|| format!("cannot write {}", exr_path.display()))?;
    Ok(match box_z {
        None => {
            write_exr_with(&mut file, nu, nv, names, layers, &mut rows, options)
                .context("writing field.exr failed")?;
            (std::mem::take(&mut rows.magnitude), rows.timings)
        }
        Some(z) => {
            let mut boxed = BoxRows::new(rows, z.clone());
            write_exr_with(&mut file, nu, nv, names, layers, &mut boxed, options)
                .context("writing field.exr failed")?;
            let timings = boxed.rows.timings;
            (boxed.middle_magnitude(), timings)
        }
    })
}

/// The plane the heat map shows and its description: the map's plane, or a box's middle
/// z slice (the one [`BoxRows::middle_magnitude`] returns).
fn shown_plane(grid: PlaneGrid, box_z: &Option<Vec<f64>>, plane_desc: &str) -> (PlaneGrid, String) {
    match box_z {
        None => (grid, plane_desc.to_string()),
        Some(z) => {
            let mid = z[z.len() / 2];
            let mut g = grid;
            g.plane.origin.z = mid;
            (g, format!("middle xy-slice, z = {:.3} cm", mid * 100.0))
        }
    }
}
