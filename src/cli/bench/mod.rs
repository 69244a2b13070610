//! `magswarm bench`: one file a benchmark (field, swarm, steer, sweep), each steady state after
//! a warm-up, as JSON for scripts that compare paths (docs/benchmarks.md is made from them).

use anyhow::bail;
use clap::Subcommand;

mod field;
mod steer;
mod swarm;
mod sweep;

pub use field::BenchFieldArgs;
pub use steer::BenchSteerArgs;
pub use swarm::BenchSwarmArgs;
pub use sweep::BenchSweepArgs;

/// `magswarm bench ...`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// B and Jacobian of the scene on its xz-plane (x in [-3, 3] cm, z in [2, 10] cm), or at
    /// the points of a `field --box` map (`--box`).
    Field(BenchFieldArgs),
    /// Robot steps per second of the swarm integrator (field + force + step per robot).
    Swarm(BenchSwarmArgs),
    /// World steps per second of closed-loop steering ensembles, beside the swarm's robot
    /// steps per second on the same engine in the same run.
    Steer(BenchSteerArgs),
    /// Designs per second of a design sweep: the convergence-point metrics, and the basin
    /// metric on the chosen engine, one design at a time.
    Sweep(BenchSweepArgs),
}

/// Runs `bench`.
pub fn run(cmd: &BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Field(a) => field::run(a),
        BenchCommand::Swarm(a) => swarm::run(a),
        BenchCommand::Steer(a) => steer::run(a),
        BenchCommand::Sweep(a) => sweep::run(a),
    }
}

pub(super) fn all_threads(threads: usize) -> usize {
    if threads == 0 {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    } else {
        threads
    }
}

pub(super) fn check_min_time(t: f64) -> anyhow::Result<()> {
    if !(t.is_finite() && t >= 0.0) {
        bail!("--min-time must be a non-negative number of seconds, got {t}");
    }
    Ok(())
}

/// Prints a table indented by two spaces, its cells already formatted: the first column
/// left-aligned in its width, the others right-aligned in theirs (the breakdowns).
pub(super) fn print_table(
    widths: &[usize],
    header: &[&str],
    rows: impl Iterator<Item = Vec<String>>,
) {
    let line = |cells: &[String]| {
        let mut text = String::from(" ");
        for (k, (cell, w)) in cells.iter().zip(widths).enumerate() {
            if k == 0 {
                text += &format!(" {cell:<w$}");
            } else {
                text += &format!(" {cell:>w$}");
            }
        }
        println!("{text}");
    };
    line(&header.iter().map(|h| h.to_string()).collect::<Vec<_>>());
    for row in rows {
        line(&row);
    }
}
