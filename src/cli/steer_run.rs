//! The steering run behind `magswarm steer` and `magswarm demo --steering`: set-up, plan,
//! worlds, files (path.csv, errors.csv, summary.json, steer.png, manifest.json). Shared by
//! the two subcommands, not one itself.

use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context};
use glam::DVec3;

use magswarm::output::write_atomic;
use magswarm::scene::Scene;
use magswarm::steer::ensemble::ensemble_summary;
use magswarm::steer::figure::{force_background, goals_view, steer_figure, ForceSource};
use magswarm::steer::files;
use magswarm::steer::run::{Ensemble, Plan};
use magswarm::steer::schedule::Schedule;
use magswarm::steer::spec::Control;
use magswarm::steer::stats::RunSummary;
use magswarm::steer::SteerSetup;

use super::choices::Backend;
use magswarm::engine::Engine;
use magswarm::gpu::swarm::SwarmPipeline;
use magswarm::steer::gpu::run_worlds_on;

use super::args::swarm_spec;
use super::progress::Progress;

/// What a run may change of the scene's steering.
#[derive(Debug, Default)]
pub struct SteerOptions {
    /// Replay this schedule instead of the controller.
    pub schedule: Option<Schedule>,
    /// Length of a replay, s.
    pub duration: Option<f64>,
    /// Independent worlds.
    pub robots: usize,
    /// Worlds recorded in path.csv and drawn.
    pub record: usize,
    /// Calibrate the convergence point first (section 4.1).
    pub calibrate_cp: bool,
    /// No compensation of workspace motion.
    pub no_compensate: bool,
    /// Closed-loop law override.
    pub law: Option<String>,
    /// The tracking law's speed instead of `steering.speed` (with `--law track`), m/s.
    pub speed: Option<f64>,
    /// Leave out the scene's `[[steering.disturbance]]` (the undisturbed twin of a run).
    pub no_disturbances: bool,
    /// Where to write an open-loop tracking plan as well (the `--schedule` format).
    pub plan_out: Option<std::path::PathBuf>,
    /// Engine of the worlds' physics.
    pub backend: Backend,
    /// Figure formats of steer.png / steer.svg.
    pub format: super::figure_out::Formats,
    /// Skip the check of the outputs' size against the free disk.
    pub no_disk_check: bool,
}

/// A run that ended at `steering.max_time` before its path, plan or replay: its outputs are
/// written, and `magswarm` exits with [`GoalsNotReached::EXIT_CODE`] so that a script sees it.
#[derive(Debug, thiserror::Error)]
#[error(
    "{stopped} of {worlds} world(s) stopped at steering.max_time = {max_time} s before the end \
     of their path, plan or replay ({reached} of {goals} goal events reached; errors.csv lists \
     them); the outputs were written to {out}. A closed loop that never sees its robot again (out of \
     the microscopes' view, held by a magnet) ends this way"
)]
pub struct GoalsNotReached {
    /// Worlds stopped.
    pub stopped: usize,
    /// Worlds.
    pub worlds: usize,
    /// The limit, s.
    pub max_time: f64,
    /// Goal events reached over every world.
    pub reached: usize,
    /// Goal events over every world.
    pub goals: usize,
    /// The output folder.
    pub out: String,
}

impl GoalsNotReached {
    /// The exit status of such a run (1 is any other error).
    pub const EXIT_CODE: u8 = 3;

    /// The worlds of `records` that `max_time` stopped, if any (outputs written to `out`).
    fn of(
        records: &[magswarm::steer::world::WorldRecord],
        max_time: f64,
        out: &Path,
    ) -> Option<Self> {
        let stopped = records.iter().filter(|r| r.stopped_at_max_time).count();
        (stopped > 0).then(|| Self {
            stopped,
            worlds: records.len(),
            max_time,
            reached: records
                .iter()
                .map(|r| r.goals.iter().filter(|g| g.reached).count())
                .sum(),
            goals: records.iter().map(|r| r.goals.len()).sum(),
            out: out.display().to_string(),
        })
    }
}

/// The number of worlds: `--robots`, or for a replay of a scene whose first `[[robots]]`
/// population holds several starts, one world per robot (each from its own start, under the
/// same actuator motion; `spec.world_starts` set). A steered run of such a scene is refused:
/// its controller follows one robot.
fn swarm_worlds(
    spec: &mut magswarm::steer::spec::SteerSpec,
    args: &SteerOptions,
) -> anyhow::Result<usize> {
    let n = spec.robot_starts.len();
    if n <= 1 {
        return Ok(args.robots);
    }
    if args.schedule.is_none() {
        bail!(
            "robots[0] holds {n} starts (robots.positions or count): a steered run follows one \
             robot from the path's start (steering.start_offset), so give one start, or replay \
             an actuator schedule with --schedule to move all {n} robots under it"
        );
    }
    if args.robots != 1 && args.robots != n {
        bail!(
            "--robots {} with a replay of robots[0]'s {n} starts: a swarm replay runs one world \
             per robot; leave --robots out",
            args.robots
        );
    }
    spec.world_starts = spec.robot_starts.clone();
    Ok(n)
}

/// A replay's length and what sets it (`--duration`, else the schedule's last time), or None
/// for a steered run; a replay drops the default `max_time`, which bounds a steered run by its
/// path (only a `max_time` the scene sets cuts a replay shorter).
fn replay_length(
    spec: &mut magswarm::steer::spec::SteerSpec,
    args: &SteerOptions,
) -> anyhow::Result<Option<(f64, &'static str)>> {
    match (&args.schedule, args.duration) {
        (_, Some(d)) if !(d.is_finite() && d > 0.0) => {
            bail!("--duration must be a positive number of seconds, got {d}")
        }
        (None, Some(_)) => {
            bail!("--duration applies to --schedule replays; a steered run ends with its path")
        }
        (None, None) => Ok(None),
        (Some(s), d) => {
            if spec.max_time_is_default {
                spec.max_time = f64::INFINITY;
            }
            Ok(Some(match d {
                Some(d) => (d, "--duration"),
                None => (s.end(), "the --schedule's last time"),
            }))
        }
    }
}

/// Refuses, before anything is simulated, a run whose latest end (the replay, the plan's
/// longest end, `steering.max_time`) gives too many steps, or whose records would not fit
/// in memory or on the disk of `out`.
fn check_budget(
    spec: &magswarm::steer::spec::SteerSpec,
    dt: f64,
    sizes: (usize, usize, u64),
    replay: Option<(f64, &str)>,
    (out, disk_check): (&Path, bool),
) -> anyhow::Result<()> {
    use magswarm::output::budget::{check_disk, check_memory};
    let b = magswarm::steer::budget::estimate(spec, dt, sizes, replay);
    b.check_steps(dt).map_err(anyhow::Error::msg)?;
    let what = format!(
        "steering of {} world(s) up to {:e} s ({} steps, {} recorded frames per recorded world)",
        sizes.0, b.end_s, b.steps, b.frames
    );
    let hint = format!(
        "run fewer worlds (--robots), shorten the run ({} sets its end), record fewer worlds \
         (--record) or raise simulation.output_interval",
        b.end_from
    );
    if disk_check {
        check_disk(&what, out, b.disk, &hint)?;
    }
    check_memory(&what, b.memory, &hint)?;
    Ok(())
}

/// The engine of a run of `worlds` worlds, and the swarm kernels when it is a GPU
/// (`engine::steer_engine`, the policy's one place).
pub fn steer_engine(
    backend: Backend,
    worlds: usize,
    magnets: usize,
) -> anyhow::Result<(Engine, Option<SwarmPipeline>)> {
    flagged(magswarm::engine::steer_engine(backend, worlds, magnets))
}

/// As [`steer_engine`], `auto_gpu` saying whether `auto` takes a GPU where there is one
/// (`bench steer` times any size on the GPU).
pub fn open_steer_engine(
    backend: Backend,
    auto_gpu: bool,
    worlds: usize,
    magnets: usize,
) -> anyhow::Result<(Engine, Option<SwarmPipeline>)> {
    flagged(magswarm::engine::steer::steer_engine_with(
        backend, auto_gpu, worlds, magnets,
    ))
}

/// The library's answer, its errors named by the flag to change and its note printed.
fn flagged(
    r: Result<magswarm::engine::SteerEngine, magswarm::engine::steer::SteerEngineError>,
) -> anyhow::Result<(Engine, Option<SwarmPipeline>)> {
    use magswarm::engine::steer::SteerEngineError as E;
    let e = r.map_err(|e| match e {
        E::TooLarge(g) => anyhow::Error::new(g).context("--robots"),
        E::Kernels(g) => anyhow::Error::new(g).context("--backend: the swarm kernels"),
        E::Device(g) => anyhow::Error::new(g).context("--backend"),
    })?;
    if let Some(n) = e.note {
        log::info!("{n}");
    }
    Ok((e.engine, e.swarm))
}

/// The scene's swarm and steering spec with the run's options applied (`--no-compensate`,
/// `--no-disturbances`, `--law`, `--speed`), and `--plan-out` checked against them.
fn steer_spec(
    scene: &Scene,
    args: &SteerOptions,
) -> anyhow::Result<(
    magswarm::swarm::model::SwarmSpec,
    magswarm::steer::spec::SteerSpec,
)> {
    if args.robots == 0 || args.robots > 10_000_000 {
        bail!(
            "--robots must be from 1 to 10^7 worlds, got {}",
            args.robots
        );
    }
    let swarm = swarm_spec(scene)?;
    let mut spec = scene
        .steering_spec()
        .map_err(|e| anyhow::anyhow!("scene `{}`: {e}", scene.origin))?;
    if args.no_compensate {
        spec.compensate = false;
    }
    if args.no_disturbances {
        spec.disturbances.clear();
    }
    super::steer_law::apply_law(&mut spec, args.law.as_deref(), args.speed)?;
    let tracking_plan = matches!(spec.control, Control::OpenLoop { track: Some(_), .. });
    if args.plan_out.is_some() && (!tracking_plan || args.schedule.is_some()) {
        bail!(
            "--plan-out writes an open-loop tracking plan: the scene needs steering.control = \
             \"open_loop\" with law = \"track\", and no --schedule"
        );
    }
    Ok((swarm, spec))
}

/// The set-up of `spec`; with `calibrate` (`--calibrate-cp`), first the convergence-point
/// calibration of section 4.1 (eq. 14), `spec` then steering with the measured `eff_x_cp`
/// (returned for summary.json).
fn steer_setup(
    spec: &mut magswarm::steer::spec::SteerSpec,
    scene: &Scene,
    swarm: &magswarm::swarm::model::SwarmSpec,
    calibrate: bool,
) -> anyhow::Result<(SteerSetup, Option<serde_json::Value>)> {
    let mut setup = SteerSetup::new(spec, &scene.actuator, swarm)?;
    let mut cp_calibration = None;
    if calibrate {
        let (measured, truth) =
            setup.calibrate_convergence_point(DVec3::new(1e-3, 5e-4, 0.0), 20.0);
        eprintln!(
            "steer: eff_x_cp measured ({:.3}, {:.3}, {:.3}) cm, true ({:.3}, {:.3}, {:.3}) cm, error {:.1} um",
            measured.x * 100.0, measured.y * 100.0, measured.z * 100.0,
            truth.x * 100.0, truth.y * 100.0, truth.z * 100.0,
            (measured - truth).length() * 1e6
        );
        spec.eff_x_cp = Some(measured);
        setup = SteerSetup::new(spec, &scene.actuator, swarm)?;
        cp_calibration = Some(serde_json::json!({
            "measured_m": measured.to_array(), "true_m": truth.to_array(),
            "error_m": (measured - truth).length(),
        }));
    }
    Ok((setup, cp_calibration))
}

/// An open-loop tracking plan's effector trajectory: plan.csv in the output folder and, with
/// `--plan-out`, the file it names (both atomically).
fn write_plan(
    staged: &mut magswarm::output::staged::StagedDir,
    plan: Option<&Plan>,
    plan_out: Option<&Path>,
) -> anyhow::Result<()> {
    if let Some(sched) = plan.and_then(|p| p.schedule.as_ref()) {
        let csv = sched.to_csv();
        write_atomic(&staged.file("plan.csv"), |w| w.write_all(csv.as_bytes()))?;
        if let Some(p) = plan_out {
            write_atomic(p, |w| w.write_all(csv.as_bytes()))
                .with_context(|| format!("cannot write --plan-out {}", p.display()))?;
        }
    }
    Ok(())
}

/// The one-line report of a run.
fn report_line(
    control: &str,
    spec: &magswarm::steer::spec::SteerSpec,
    records: &[magswarm::steer::world::WorldRecord],
    run_s: f64,
) -> String {
    let worlds = records.len();
    let stats = RunSummary::of(records);
    let success = spec.uncertainty.map_or(String::new(), |u| {
        let ok = records
            .iter()
            .filter(|r| magswarm::steer::ensemble::succeeded(r, u.success_tolerance))
            .count();
        format!(
            "; {ok} of {worlds} worlds within {:.0} um (p95) and finished",
            u.success_tolerance * 1e6
        )
    });
    format!(
        "{control}, {} world(s), {} goals: goal error mean {:.1} um, p95 {:.1} um, max {:.1} um; \
         {:.2} s simulated in {run_s:.2} s{success}",
        worlds,
        spec.goals.len(),
        stats.goal.mean * 1e6,
        stats.goal.p95 * 1e6,
        stats.goal.max * 1e6,
        stats.time.mean,
    )
}

/// Runs the worlds (`sizes`: worlds, recorded, record every) on the engine `backend` picks,
/// with progress on a terminal; returns the engine, the records and the seconds taken.
fn run_worlds(
    setup: &SteerSetup,
    backend: Backend,
    (worlds, recorded, record_every): (usize, usize, u64),
    plan: Option<&Plan>,
    sched: Option<(&Schedule, f64)>,
) -> anyhow::Result<(Engine, Vec<magswarm::steer::world::WorldRecord>, f64)> {
    let (engine, pipe) = steer_engine(backend, worlds, setup.actuator.magnets.len())?;
    let progress = Mutex::new(Progress::new("steer"));
    let total = worlds as u64;
    let report = |done: usize| {
        if let Ok(mut p) = progress.lock() {
            p.update(done as u64, total);
        }
    };
    let t_run = Instant::now();
    let ensemble = Ensemble::of(worlds)
        .recording(recorded, record_every)
        .with_plan(plan)
        .with_schedule(sched);
    let records = run_worlds_on(setup, engine.gpu().zip(pipe.as_ref()), &ensemble, &report)?;
    Ok((engine, records, t_run.elapsed().as_secs_f64()))
}

/// summary.json: the run's goal and path errors over every world, its time, its plan, the
/// convergence-point calibration (`extra.1`), an ensemble's spread and success, the engine and
/// the world steps per second.
fn summary_json(
    control: &str,
    spec: &magswarm::steer::spec::SteerSpec,
    records: &[magswarm::steer::world::WorldRecord],
    (plan, cp_calibration): (Option<&Plan>, Option<serde_json::Value>),
    engine: &Engine,
    world_steps_per_second: f64,
) -> serde_json::Value {
    // Statistics over every world: per-goal errors (goal 0 is the initial convergence) and
    // the distance to the planned path.
    let stats = RunSummary::of(records);
    serde_json::json!({
        "control": control,
        "worlds": records.len(),
        "goals": spec.goals.len(),
        "goals_reached": stats.reached,
        "goal_error": stats.goal.json_um(),
        "path_error_mean_per_world": stats.path_mean.json_um(),
        "path_error_max_per_world": stats.path_max.json_um(),
        "path_error_world0": records[0].path_error.json_um(),
        "time_s": { "mean": stats.time.mean, "max": stats.time.max, "min": stats.time_min },
        "plan": plan.map(|p| serde_json::json!({
            "end_s": p.end, "goal_times_s": p.times,
            "effector_rows": p.schedule.as_ref().map(|s| s.t.len()),
        })),
        "cp_calibration": cp_calibration,
        "ensemble": spec.uncertainty.map(|u| ensemble_summary(records, &u)),
        "backend": engine.backend_name(),
        "precision": engine.precision(),
        "world_steps_per_second": world_steps_per_second,
    })
}

/// steer.png's title: the control, the tracking law's speed, the goals.
fn figure_title(control: &str, spec: &magswarm::steer::spec::SteerSpec) -> String {
    format!(
        "{control}{}: {} goal{}",
        spec.control
            .track()
            .map(|p| p.speed)
            .map_or(String::new(), |v| format!(" at {:.2} mm/s", v * 1e3)),
        spec.goals.len(),
        if spec.goals.len() == 1 { "" } else { "s" }
    )
}

/// The worlds, the recorded worlds and the steps between recorded frames of a run, checked
/// against the memory and the disk before anything runs.
fn run_sizes(
    spec: &mut magswarm::steer::spec::SteerSpec,
    swarm: &magswarm::swarm::model::SwarmSpec,
    args: &SteerOptions,
    replay: Option<(f64, &'static str)>,
    out: &Path,
) -> anyhow::Result<(usize, usize, u64)> {
    let dt = swarm.simulation.dt;
    let record_every = (swarm.simulation.output_interval / dt).round().max(1.0) as u64;
    let worlds = swarm_worlds(spec, args)?;
    let recorded = if spec.world_starts.is_empty() {
        args.record.min(worlds)
    } else {
        worlds
    };
    check_budget(
        spec,
        dt,
        (worlds, recorded, record_every),
        replay,
        (out, !args.no_disk_check),
    )?;
    Ok((worlds, recorded, record_every))
}

/// path.csv (the first `recorded` worlds' frames) and errors.csv (every world's goals).
fn write_tables(
    staged: &mut magswarm::output::staged::StagedDir,
    records: &[magswarm::steer::world::WorldRecord],
    recorded: usize,
) -> anyhow::Result<()> {
    write_atomic(&staged.file("path.csv"), |w| {
        w.write_all(&files::path_csv(&records[..recorded]))
    })?;
    write_atomic(&staged.file("errors.csv"), |w| {
        w.write_all(&files::errors_csv(records))
    })?;
    Ok(())
}

/// Runs the steering of `scene` into the output folder `out` (which must not replace any of
/// `inputs`); returns a one-line report.
pub fn run_scene(
    scene: &Scene,
    inputs: &[&Path],
    args: &SteerOptions,
    out: &Path,
) -> anyhow::Result<String> {
    let t_start = Instant::now();
    let (swarm, mut spec) = steer_spec(scene, args)?;
    let schedule = &args.schedule;
    let replay = replay_length(&mut spec, args)?;
    let duration = replay.map(|r| r.0);
    let dt = swarm.simulation.dt;
    let (worlds, recorded, record_every) = run_sizes(&mut spec, &swarm, args, replay, out)?;
    let (setup, cp_calibration) = steer_setup(&mut spec, scene, &swarm, args.calibrate_cp)?;
    let pop = &swarm.populations[0];
    let force_src = ForceSource {
        actuator: &scene.actuator,
        ws: &swarm.workspace,
        shift: setup.act_x_cp - swarm.workspace.from_plane(spec.goals[0]),
        model: pop.model,
        volume: pop.volume(),
    };
    // The figure's force background (the f64 force at some 10^4 points) on a thread beside the
    // planning and the simulation, over the planned path's view; steer_figure recomputes it
    // only if a robot leaves that view (docs/figures.md, "Cost").
    let background_job = || {
        let t = Instant::now();
        let b = force_background(&force_src, goals_view(&spec.goals));
        (b, t.elapsed().as_secs_f64())
    };
    let (plan, plan_s, mut staged, engine, run_s, records, background) =
        std::thread::scope(|scope| -> anyhow::Result<_> {
            let job = scope.spawn(background_job);
            let t_plan = Instant::now();
            let plan: Option<Plan> = match (&schedule, spec.control) {
                (None, Control::OpenLoop { .. }) => Some(setup.plan()?),
                _ => None,
            };
            let plan_s = t_plan.elapsed().as_secs_f64();
            let staged = super::staged_out(out, inputs)?;
            let sched = schedule.as_ref().zip(duration);
            let sizes = (worlds, recorded, record_every);
            let (engine, records, run_s) =
                run_worlds(&setup, args.backend, sizes, plan.as_ref(), sched)?;
            Ok((
                plan,
                plan_s,
                staged,
                engine,
                run_s,
                records,
                job.join().ok(),
            ))
        })?;
    let steps: u64 = records.iter().map(|r| (r.end / dt).round() as u64).sum();

    let control = if schedule.is_some() {
        "replay"
    } else {
        spec.control.name()
    };
    let summary = summary_json(
        control,
        &spec,
        &records,
        (plan.as_ref(), cp_calibration),
        &engine,
        steps as f64 / run_s,
    );
    super::write_json(&mut staged, "summary.json", &summary)?;
    write_plan(&mut staged, plan.as_ref(), args.plan_out.as_deref())?;
    write_tables(&mut staged, &records, recorded)?;
    let t_fig = Instant::now();
    let (background, background_s) = background.unzip();
    let title = figure_title(control, &spec);
    let scheduled = schedule.is_some() || matches!(spec.control, Control::OpenLoop { .. });
    let (fig, reused) = steer_figure(
        &force_src,
        background,
        &spec.goals,
        &records[..recorded],
        &title,
        scheduled,
    );
    super::figure_out::write_figure(&mut staged, "steer", &fig, &args.format)?;
    let fig_s = t_fig.elapsed().as_secs_f64();
    let manifest = super::manifest(
        scene,
        &engine,
        serde_json::json!({
            "seed": spec.seed,
            "frames": "path.csv: base frame (the robot's base; without [frames] the actuator's start frame), m, s",
            "files": staged.names().iter().chain(["manifest.json".to_string()].iter()).collect::<Vec<_>>(),
            "figure_background": if reused {
                "computed beside the run (the planned path's view)"
            } else {
                "computed after the run (a robot left the planned path's view)"
            },
            "timings_s": { "plan": plan_s, "simulate": run_s, "figure": fig_s, "figure_background_beside_the_run": background_s, "total": t_start.elapsed().as_secs_f64() },
        }),
    );
    super::finish_run(staged, &manifest)?;
    if let Some(e) = GoalsNotReached::of(&records, spec.max_time, out) {
        return Err(e.into());
    }
    Ok(report_line(control, &spec, &records, run_s))
}
