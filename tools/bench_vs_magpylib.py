#!/usr/bin/env python3
"""Field throughput of magswarm against magpylib, measured side by side in one run.

Runs `magswarm bench field` (B + Jacobian) on the f64 CPU path (1 thread and all cores) and on
the float32 GPU path (when an adapter exists; also `--b-only`, B alone, the like-for-like
comparison with getB), and magpylib's getB (B only) on the same points
of the paper actuator's xz-plane (scenes/paper_actuator.toml, built below for magpylib and
passed to magswarm with --scene), then prints the ratios.

Usage: python3 tools/bench_vs_magpylib.py [--resolution 1024x1024] [--magswarm target/release/magswarm]
(needs: pip install magpylib==6.3.0; build magswarm with `cargo build --release` first)
"""

import argparse
import json
import pathlib
import subprocess
import time

import magpylib as magpy
import numpy as np
from scipy.spatial.transform import Rotation as R

# scenes/paper_actuator.toml, which magswarm is given: the same four magnets on both sides.
PAPER_SCENE = pathlib.Path(__file__).resolve().parent.parent / "scenes" / "paper_actuator.toml"
ACTUATOR = [
    ([0.0179, 0, 0], [-0.457394, 0, 1.216877], -74.8),
    ([-0.0179, 0, 0], [-0.457394, 0, -1.216877], 74.8),
    ([0.0433, 0, -0.003], [0.958461, 0, 0.878267], -64.5),
    ([-0.0433, 0, -0.003], [0.958461, 0, -0.878267], 64.5),
]


def plane_points(nu, nv):
    """Pixel centres of x in [-0.03, 0.03], z in [0.02, 0.10] at y = 0 (as magswarm's grid)."""
    u = -0.03 + (np.arange(nu) + 0.5) * 0.06 / nu
    v = 0.02 + (np.arange(nv) + 0.5) * 0.08 / nv
    uu, vv = np.meshgrid(u, v)
    return np.column_stack([uu.ravel(), np.zeros(uu.size), vv.ravel()])


def magpylib_pps(points, min_time):
    coll = magpy.Collection(
        [
            magpy.magnet.Cuboid(dimension=(0.02, 0.02, 0.01), polarization=pol, position=pos,
                                orientation=R.from_euler("y", ang, degrees=True))
            for pos, pol, ang in ACTUATOR
        ]
    )
    coll.getB(points[:1000])  # warm-up
    times, start = [], time.perf_counter()
    while len(times) < 3 or time.perf_counter() - start < min_time:
        t = time.perf_counter()
        coll.getB(points)
        times.append(time.perf_counter() - t)
    return len(points) / float(np.median(times))


def magswarm_pps(exe, resolution, threads, min_time, backend="cpu", b_only=False):
    out = subprocess.run(
        [exe, "bench", "field", "--scene", str(PAPER_SCENE), "--backend", backend,
         "--resolution", resolution,
         "--threads", str(threads), "--min-time", str(min_time), "--json"]
        + (["--b-only"] if b_only else []),
        capture_output=True, text=True,
    )
    if out.returncode != 0:
        return None
    return json.loads(out.stdout)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", default="1024x1024")
    ap.add_argument("--magswarm", default="target/release/magswarm")
    ap.add_argument("--min-time", type=float, default=3.0)
    a = ap.parse_args()
    nu, nv = (int(v) for v in a.resolution.lower().split("x"))
    pts = plane_points(nu, nv)
    mp = magpylib_pps(pts, a.min_time)
    one = magswarm_pps(a.magswarm, a.resolution, 1, a.min_time)
    allc = magswarm_pps(a.magswarm, a.resolution, 0, a.min_time)
    gpu = magswarm_pps(a.magswarm, a.resolution, 0, a.min_time, backend="gpu")
    gpu_b = magswarm_pps(a.magswarm, a.resolution, 0, a.min_time, backend="gpu", b_only=True)
    result = dict(
        points=len(pts),
        magpylib_getB_points_per_second=mp,
        magpylib_version=magpy.__version__,
        magswarm_b_jacobian_1_thread_points_per_second=one["points_per_second"],
        magswarm_b_jacobian_all_threads_points_per_second=allc["points_per_second"],
        all_threads=allc["threads"],
        ratio_1_thread_vs_magpylib=one["points_per_second"] / mp,
        ratio_all_threads_vs_magpylib=allc["points_per_second"] / mp,
    )
    if gpu is not None:
        result.update(
            gpu_adapter=gpu["adapter"],
            magswarm_gpu_f32_points_per_second=gpu["points_per_second"],
            ratio_gpu_vs_magpylib=gpu["points_per_second"] / mp,
            ratio_gpu_vs_cpu_all_threads=gpu["points_per_second"] / allc["points_per_second"],
            magswarm_gpu_f32_b_only_points_per_second=gpu_b["points_per_second"],
            ratio_gpu_b_only_vs_magpylib=gpu_b["points_per_second"] / mp,
        )
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
