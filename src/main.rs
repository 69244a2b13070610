//! The `magswarm` command line.

mod cli;

use clap::{Parser, Subcommand};

/// magswarm: permanent-magnet actuators and the microrobot swarms they steer.
#[derive(Debug, Parser)]
#[command(name = "magswarm", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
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
    /// Hybrid vision calibration (camera + two microscopes, bundle adjustment; Table 1).
    Calibrate(cli::calibrate::CalibrateArgs),
    /// GPU adapters and the one the environment selects.
    Info,
    /// Benchmarks that print points per second (JSON with --json).
    #[command(subcommand)]
    Bench(cli::bench::BenchCommand),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Eval(a) => cli::eval::run(a),
        Command::Cpoint(a) => cli::cpoint::run(a),
        Command::Field(a) => cli::field::run(a),
        Command::Bench(c) => cli::bench::run(c),
        Command::Info => cli::info::run(),
        Command::Demo(a) => cli::demo::run(a),
        Command::Calibrate(a) => cli::calibrate::run(a),
        Command::Swarm(a) => cli::swarm::run(a),
        Command::Basin(a) => cli::basin::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
