//! The `--resume` checkpoint of a field map.

use anyhow::Context;

use magswarm::engine::Engine;
use magswarm::grid::PlaneGrid;
use magswarm::output::checkpoint::Checkpoint;
use magswarm::scene::Scene;

use super::FieldArgs;

/// The `--resume` checkpoint of this map ([`magswarm::output::checkpoint`]): opened with a key
/// of every parameter the values depend on, so that only the same map resumes. Without
/// `--resume`, a checkpoint left in the folder is mentioned and left alone.
pub(super) fn open_checkpoint(
    args: &FieldArgs,
    scene: &Scene,
    engine: &Engine,
    grid: &PlaneGrid,
    box_z: &Option<Vec<f64>>,
    (rows_per_chunk, slices_per_chunk): (usize, usize),
) -> anyhow::Result<Option<Checkpoint>> {
    use magswarm::output::checkpoint::{existing, Found};
    if !args.resume {
        if let Some(d) = existing(&args.output.out) {
            log::info!(
                "{} holds the finished chunks of an interrupted `field --resume` run; \
                 this run does not use them (add --resume to continue that map, or delete the folder)",
                d.display()
            );
        }
        return Ok(None);
    }
    // Debug output of f64 is the shortest text that reads back to the same bits, so equal keys
    // mean equal inputs.
    let key = format!(
        "magswarm {}\nactuator {:?}\ngrid {:?}\nbox_z {:?}\nquantities {}\nrobot {} {}\n\
         engine {} {} {}\nrows_per_chunk {}\nslices_per_chunk {}\nplan {}\n",
        env!("CARGO_PKG_VERSION"),
        scene.actuator,
        grid,
        box_z,
        args.quantities,
        args.robot_radius,
        args.robot_ms,
        engine.backend_name(),
        engine.adapter(),
        engine.precision(),
        rows_per_chunk,
        slices_per_chunk,
        args.plan.name(),
    );
    let (c, found) = Checkpoint::open(&args.output.out, &key)
        .context("--resume: cannot use the checkpoint folder")?;
    match found {
        Found::Nothing => {}
        Found::Matching(n) => eprintln!(
            "field: resuming from {} ({n} finished chunk(s) on disk)",
            c.dir().display()
        ),
        Found::Discarded(n) => log::info!(
            "--resume: {} held {n} chunk(s) of a map with other parameters (scene, grid, \
             quantities, engine, chunk size or plan); they were discarded and this map starts \
             afresh",
            c.dir().display()
        ),
    }
    magswarm::output::cleanup::set_interrupt_note(Some(format!(
        "the finished chunks of this map are kept in {}; rerun the same command with --resume \
         to continue",
        c.dir().display()
    )));
    Ok(Some(c))
}
