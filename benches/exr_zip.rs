//! Criterion bench of the EXR ZIP block coding (`output::exr_zip::zip_block_bytes`) at levels
//! 0 (magswarm's coder of repeated channel lines, the default), deflate's 1, 4 (the exr crate's
//! own) and 9, on one 16-line block of a
//! real map: B and the Jacobian (13 float32 channels) of the default scene's bench plane, the
//! 16 rows through its middle, f64 CPU field rounded to float32 and laid out as the file lays
//! out a block (line by line, each line's channels one after another). It prints each level's
//! compressed size beside the raw size: the size a level buys, and criterion the time
//! (docs/output.md, "`zip` and `zips`: magswarm's own coder"). Under `CI` or `MAGSWARM_BENCH_QUICK` the block
//! narrows so that CI only smoke-runs it.

mod setup;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

use magswarm::eval::eval_points_cpu;
use magswarm::grid::bench_plane;
use magswarm::output::exr_zip::zip_block_bytes;
use magswarm::scene::Scene;

fn block(width: usize) -> Vec<u8> {
    let grid = bench_plane(width, width);
    let points = grid.points();
    let lines = 16;
    let first = width / 2 - lines / 2;
    let rows = &points[first * width..(first + lines) * width];
    let samples = eval_points_cpu(&Scene::default_scene().actuator, rows);
    let mut bytes = Vec::with_capacity(rows.len() * 13 * 4);
    for line in samples.chunks(width) {
        let mut channels: Vec<Vec<f32>> = vec![Vec::new(); 13];
        for s in line {
            let mut values = s.b.to_array().to_vec();
            values.push(s.magnitude());
            values.extend(s.jacobian_rows().iter().flatten());
            for (c, v) in channels.iter_mut().zip(values) {
                c.push(v as f32);
            }
        }
        for c in channels {
            bytes.extend(c.iter().flat_map(|v| v.to_le_bytes()));
        }
    }
    bytes
}

fn bench(c: &mut Criterion) {
    let quick = setup::quick();
    let width = if quick { 64 } else { 1024 };
    let raw = block(width);
    let mut g = c.benchmark_group("exr_zip_block");
    g.throughput(Throughput::Bytes(raw.len() as u64));
    if quick {
        g.sample_size(10);
    }
    for level in [0u8, 1, 4, 9] {
        let size = zip_block_bytes(&raw, level, 4 * width).len();
        println!(
            "level {level}: {size} of {} bytes ({:.4})",
            raw.len(),
            size as f64 / raw.len() as f64
        );
        g.bench_function(BenchmarkId::new("level", level), |b| {
            b.iter(|| zip_block_bytes(&raw, level, 4 * width))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
