//! `magswarm swarm`: the scene's robots under eq. 20 in the actuator's field, confined to the
//! workspace; final states, trajectories (binary, all robots; CSV, a subsample), a summary and
//! a Fig. 4 / Fig. 15 style figure.

use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;

use magswarm::engine::simulate;
use magswarm::figures::swarm_figure;
use magswarm::output::swarm_files::{frame_record, write_final_csv, write_trajectories_csv};
use magswarm::output::write_atomic;

use magswarm::swarm::run::{convergence_times, quantile, SwarmSetup};
use magswarm::swarm::step::RobotState;

use super::args::load_swarm;
use super::progress::Progress;

/// Arguments of `magswarm swarm`.
#[derive(Debug, Args)]
pub struct SwarmArgs {
    /// Scene file (TOML) with `[workspace]` and `[[robots]]`; the embedded default if omitted.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Overrides `simulation.duration`, s.
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Overrides `simulation.seed` (Brownian kicks; random starts are drawn at load time).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Robots written to trajectories.csv and drawn (evenly spaced indices).
    #[arg(long, default_value_t = 64)]
    pub subsample: usize,
    /// The engine.
    #[command(flatten)]
    pub engine: super::args::SwarmEngineArgs,
    /// The output folder and the figures' formats.
    #[command(flatten)]
    pub output: super::args::OutputArgs,
    /// Skip the check that trajectories.bin (24 bytes per robot and frame) fits the free disk
    /// space.
    #[arg(long)]
    pub no_disk_check: bool,
}

/// Indices of `k` robots evenly spread over `n`.
pub fn subsample(n: usize, k: usize) -> Vec<usize> {
    let k = k.min(n);
    (0..k).map(|i| i * n / k.max(1)).collect()
}

/// Runs `magswarm swarm`.
pub fn run(args: &SwarmArgs) -> anyhow::Result<()> {
    let t_start = Instant::now();
    let (scene, mut spec) = load_swarm(args.scene.as_deref(), args.duration)?;
    if let Some(s) = args.seed {
        spec.simulation.seed = s;
    }
    if let Some(m) = spec.no_robots_message(&scene.origin) {
        bail!("{m}");
    }
    let actuator = &scene.actuator;
    let ws = spec.workspace.clone();
    let (setup, cp) = SwarmSetup::prepare(actuator, &spec, None);
    if cp.is_none() {
        eprintln!(
            "warning: no local maximum of |B| inside the workspace; no robot can count as converged"
        );
    }
    let sim = spec.simulation;
    let steps = sim.steps();
    let n = spec.robot_count();
    let picks = subsample(n, args.subsample);
    check_budgets(args, n, sim.frames(), picks.len())?;
    let engines = args.engine.engines()?;
    let mut staged = super::staged_out(&args.output.out, &super::scene_inputs(&args.scene))?;
    let rec = simulate_to_files(&sim, &engines, actuator, &setup, &picks, &mut staged)?;
    // Figure.
    let t_fig = Instant::now();
    let paths: Vec<Vec<[f64; 2]>> = (0..picks.len())
        .map(|k| {
            rec.sub_frames
                .iter()
                .map(|f| [f[k].q.x, f[k].q.y])
                .collect()
        })
        .collect();
    let pop0 = &spec.populations[0];
    let mut evaluator = engines.evaluator(actuator)?;
    let fig = swarm_figure(
        &mut evaluator,
        actuator,
        &ws,
        pop0.model,
        pop0.volume(),
        cp.map(|c| c.plane_coords),
        &paths,
        &format!(
            "{} robots, {:.2} s: paths of {} over the in-plane force",
            n,
            steps as f64 * sim.dt,
            picks.len()
        ),
    )?;
    super::figure_out::write_figure(&mut staged, "trajectories", &fig, &args.output.format)?;
    let fig_s = t_fig.elapsed().as_secs_f64();

    let times = convergence_times(&rec.last);
    let converged = times.len();
    let summary = summary_json(&spec, cp.as_ref(), &rec, &times);
    super::write_json(&mut staged, "summary.json", &summary)?;
    let manifest = super::manifest(
        &scene,
        engines.effective(),
        serde_json::json!({
            "seed": sim.seed,
            "field_evaluation": rec.field_evaluation,
            "frame": "actuator frame, SI units (m, m/s, s)",
            "trajectories_bin": {
                "dtype": "float32, little-endian",
                "shape": [rec.frame_times.len(), n, 6],
                "fields": ["x", "y", "z", "vx", "vy", "vz"],
                "frame_times_s": rec.frame_times,
            },
            "files": staged.names().iter().chain(["manifest.json".to_string()].iter()).collect::<Vec<_>>(),
            "timings_s": { "simulate": rec.run_s, "figure": fig_s, "total": t_start.elapsed().as_secs_f64() },
        }),
    );
    super::finish_run(staged, &manifest)?;
    eprintln!(
        "swarm: {n} robots, {steps} steps on {} in {:.2} s; {converged} converged ({:.1} %) -> {}",
        engines.effective().backend_name(),
        rec.run_s,
        100.0 * converged as f64 / n as f64,
        args.output.out.display()
    );
    Ok(())
}

/// Checks that trajectories.bin fits the free disk space (unless asked not to) and that the
/// subsampled frames (trajectories.csv and the figure, held until the end) fit the memory.
fn check_budgets(args: &SwarmArgs, n: usize, frames: u64, picks: usize) -> anyhow::Result<()> {
    let hint = "shorten --duration or raise simulation.output_interval";
    if !args.no_disk_check {
        magswarm::output::budget::check_disk(
            &format!("swarm of {n} robots, {frames} frames (trajectories.bin)"),
            &args.output.out,
            frames.saturating_mul(n as u64 * 24),
            hint,
        )?;
    }
    magswarm::output::budget::check_memory(
        &format!("swarm of {frames} frames"),
        frames.saturating_mul(picks as u64 * 48 + 8),
        hint,
    )?;
    Ok(())
}

/// What a run recorded: the final states, the frames' times and the subsampled robots' states
/// of every frame, the run's seconds and how the field was evaluated.
struct Recorded {
    last: Vec<RobotState>,
    frame_times: Vec<f64>,
    sub_frames: Vec<Vec<RobotState>>,
    run_s: f64,
    field_evaluation: String,
}

/// Runs the swarm, streaming every frame into trajectories.bin, then writes final.csv and
/// trajectories.csv (the robots `picks`).
fn simulate_to_files(
    sim: &magswarm::swarm::model::Simulation,
    engines: &magswarm::engine::SwarmEngines,
    actuator: &magswarm::physics::Actuator,
    setup: &SwarmSetup,
    picks: &[usize],
    staged: &mut magswarm::output::staged::StagedDir,
) -> anyhow::Result<Recorded> {
    let ws = &setup.ctx.workspace;
    let bin_path = staged.file("trajectories.bin");
    let mut bin = BufWriter::new(
        std::fs::File::create(&bin_path)
            .with_context(|| format!("cannot create {}", bin_path.display()))?,
    );
    let mut frame_times: Vec<f64> = Vec::new();
    let mut sub_frames: Vec<Vec<RobotState>> = Vec::new();
    let mut engine = super::swarm_engine(engines, actuator, setup)?;
    let mut progress = Progress::new("swarm");
    let t_run = Instant::now();
    let mut frame = |step: u64, states: &[RobotState]| -> std::io::Result<()> {
        frame_times.push(step as f64 * sim.dt);
        bin.write_all(&frame_record(ws, states))?;
        sub_frames.push(picks.iter().map(|&i| states[i]).collect());
        Ok(())
    };
    let field_evaluation = engine.field_evaluation();
    eprintln!("swarm: field {field_evaluation}");
    let last = simulate(
        &mut engine,
        actuator,
        setup,
        sim.steps(),
        sim.frame_every(),
        Some(&mut frame),
        &mut |d, t| progress.update(d, t),
    )?;
    bin.flush()?;
    drop(bin);
    let run_s = t_run.elapsed().as_secs_f64();
    write_atomic(&staged.file("final.csv"), |w| write_final_csv(w, ws, &last))?;
    write_atomic(&staged.file("trajectories.csv"), |w| {
        write_trajectories_csv(w, ws, picks, &sub_frames, &frame_times)
    })?;
    Ok(Recorded {
        last,
        frame_times,
        sub_frames,
        run_s,
        field_evaluation,
    })
}

/// `summary.json`: the run, the convergence point, how many converged and when.
fn summary_json(
    spec: &magswarm::swarm::model::SwarmSpec,
    cp: Option<&magswarm::analysis::convergence::ConvergencePoint>,
    rec: &Recorded,
    times: &[f64],
) -> serde_json::Value {
    let sim = spec.simulation;
    let (n, steps) = (spec.robot_count(), sim.steps());
    let converged = times.len();
    serde_json::json!({
        "robots": n,
        "steps": steps,
        "dt_s": sim.dt,
        "duration_s": steps as f64 * sim.dt,
        "tolerance_m": sim.tolerance,
        "convergence_point_m": cp.map(|c| c.position.to_array()),
        "convergence_point_plane_m": cp.map(|c| c.plane_coords),
        "converged": converged,
        "fraction_converged": converged as f64 / n as f64,
        "t_converge_median_s": quantile(times, 0.5),
        "t_converge_p95_s": quantile(times, 0.95),
        "robot_steps_per_second": (n as f64 * steps as f64) / rec.run_s,
        "field_evaluation": rec.field_evaluation,
        "populations": spec.populations.iter().map(|p| serde_json::json!({
            "name": p.name, "robots": p.starts.len(), "radius_m": p.radius,
            "model": format!("{:?}", p.model),
        })).collect::<Vec<_>>(),
    })
}
