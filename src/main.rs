//! The `magswarm` command line.

mod cli;

use clap::{Parser, Subcommand};

/// magswarm: permanent-magnet actuators and the microrobot swarms they steer.
#[derive(Debug, Parser)]
#[command(name = "magswarm", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Compile the GPU kernels afresh, without reading or writing the pipeline cache (under
    /// the user's cache folder; docs/gpu.md, "Fixed costs of a run").
    #[arg(long, global = true)]
    no_pipeline_cache: bool,
    /// Leave out the library's notes (such as a killed run's leftovers removed); warnings and
    /// errors stay.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Also print debug notes and the GPU libraries' (wgpu, naga) warnings.
    #[arg(short, long, global = true)]
    verbose: bool,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Field B and Jacobian dB_i/dx_k of the scene's magnets at points from a CSV file.
    Eval(cli::eval::EvalArgs),
    /// Field maps over a plane: EXR (float32 channels), PNG heat map, manifest.
    Field(cli::field::FieldArgs),
    /// Convergence points: local maxima of |B| within a plane, with curvatures.
    Cpoint(cli::cpoint::CpointArgs),
    /// The paper's field figures (Fig. 2-4) as PNG, from the scenes under scenes/.
    Demo(cli::demo::DemoArgs),
    /// Robots under eq. 20 in the actuator's field: final states, trajectories, summary, figure.
    Swarm(cli::swarm::SwarmArgs),
    /// Convergence basin over the workspace: one robot per cell; PNG, EXR, summary.
    Basin(cli::basin::BasinArgs),
    /// Steering along a path with the moving actuator (section 4, Fig. 15-19), or a replay.
    Steer(cli::steer::SteerArgs),
    /// Design sweeps over a base scene: metrics per design, resumable, sharded; `sweep merge`.
    Sweep(cli::sweep::SweepArgs),
    /// Particle-swarm search of a design space for the best objective; restartable.
    Optimize(cli::optimize::OptimizeArgs),
    /// Hybrid vision calibration (camera + two microscopes, bundle adjustment; Table 1).
    Calibrate(cli::calibrate::CalibrateArgs),
    /// GPU adapters and the one the environment selects.
    Info,
    /// Benchmarks that print points per second (JSON with --json).
    #[command(subcommand)]
    Bench(cli::bench::BenchCommand),
}

/// On SIGINT or SIGTERM: remove the run's partial outputs (staging folders, temporary files,
/// folders it created) and exit with 128 + the signal's number (130, 143), as shells do.
fn remove_partial_outputs_on_interrupt() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        return; // no handler: the default action (exit) stays, as before
    };
    std::thread::spawn(move || {
        if let Some(sig) = signals.forever().next() {
            let removed = magswarm::output::cleanup::remove_registered();
            let name = if sig == SIGINT { "SIGINT" } else { "SIGTERM" };
            // A resumable run (sweep, optimize, field --resume) keeps its finished work on
            // purpose; its note says what and how to resume, so "nothing was written" would
            // be false there.
            match magswarm::output::cleanup::interrupt_note() {
                Some(note) => eprintln!(
                    "\ninterrupted ({name}): removed {removed} partial output(s); kept for resume: {note}"
                ),
                None => eprintln!(
                    "\ninterrupted ({name}): removed {removed} partial output(s); nothing was written"
                ),
            }
            std::process::exit(128 + sig);
        }
    });
}

fn main() -> std::process::ExitCode {
    // Mesa's implicit Vulkan layer VK_LAYER_MESA_device_select probes for a window system and
    // prints "error: XDG_RUNTIME_DIR is invalid" twice on a headless machine, which reads like
    // a failure. magswarm is headless and chooses its adapter itself (WGPU_ADAPTER_NAME), so
    // the layer is switched off unless the user set the variable. Set before any thread starts.
    if std::env::var_os("NODEVICE_SELECT").is_none() {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
    // Rust ignores SIGPIPE, so `magswarm cpoint | head -1` would panic on its next print once
    // `head` has gone; the default action ends the process quietly, as other Unix tools do.
    // Set before any thread starts. Partial outputs a killed run leaves are removed by the next
    // run into the same folder (docs/output.md).
    #[cfg(unix)]
    // SAFETY: called on the main thread before any other starts; SIG_DFL is a valid action.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    cli::logger::install(if cli.quiet { -1 } else { i8::from(cli.verbose) });
    if cli.no_pipeline_cache {
        magswarm::engine::pipeline_cache::disable();
    }
    remove_partial_outputs_on_interrupt();
    let result = match &cli.command {
        Command::Eval(a) => cli::eval::run(a),
        Command::Cpoint(a) => cli::cpoint::run(a),
        Command::Field(a) => cli::field_batch::run(a),
        Command::Bench(c) => cli::bench::run(c),
        Command::Info => cli::info::run(),
        Command::Demo(a) => cli::demo::run(a),
        Command::Calibrate(a) => cli::calibrate::run(a),
        Command::Swarm(a) => cli::swarm::run(a),
        Command::Sweep(a) => cli::sweep::run(a),
        Command::Optimize(a) => cli::optimize::run(a),
        Command::Steer(a) => cli::steer::run(a),
        Command::Basin(a) => cli::basin::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // Its outputs are written: a result, but one a script must be able to tell apart.
            if let Some(g) = e.downcast_ref::<cli::steer_run::GoalsNotReached>() {
                eprintln!("steer: {g}");
                return std::process::ExitCode::from(cli::steer_run::GoalsNotReached::EXIT_CODE);
            }
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
