#!/usr/bin/env python3
"""magswarm's Python package against magpylib, side by side in one Python process.

On the default scene's 1024 x 1024 plane (pixel centres of x in [-3, 3] cm, z in [2, 10] cm at
y = 0, the grid of `magswarm field` and `magswarm bench field`), times `magswarm.getB` on the GPU
(float32) and on the f64 CPU path, and magpylib's `getB` on a Collection of the same magnets,
in interleaved rounds (the machine is shared: ratios of one run, not absolute times, are the
result). Then the Python call's overhead on 1,000 points: a `getB` call of 1,000 points against
1,000 times the per-point cost of the large call, and a call of one point.

Usage: python3 tools/bench_python.py [--resolution 1024x1024] [--rounds 3]
(needs: pip install ./python magpylib==6.3.0; prints JSON)
"""

import argparse
import json
import time

import magpylib as magpy
import numpy as np
from scipy.spatial.transform import Rotation

import magswarm


def plane_points(nu, nv):
    u = -0.03 + (np.arange(nu) + 0.5) * 0.06 / nu
    v = 0.02 + (np.arange(nv) + 0.5) * 0.08 / nv
    uu, vv = np.meshgrid(u, v)
    return np.column_stack([uu.ravel(), np.zeros(uu.size), vv.ravel()])


def magpylib_collection(scene):
    """magpylib's Collection of the scene's magnets (dimension, polarization, position,
    quaternion [x, y, z, w] as magswarm stores them)."""
    return magpy.Collection(
        [
            magpy.magnet.Cuboid(
                dimension=m.dimension,
                polarization=m.polarization,
                position=m.position,
                orientation=Rotation.from_quat(m.quaternion),
            )
            for m in scene.actuator.magnets
        ]
    )


def timed(f):
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


def median_call(f, calls):
    return float(np.median([timed(f) for _ in range(calls)]))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", default="1024x1024")
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    nu, nv = (int(v) for v in a.resolution.lower().split("x"))
    scene = magswarm.Scene.default()
    coll = magpylib_collection(scene)
    pts = plane_points(nu, nv)
    try:
        dev = magswarm.Device()
    except magswarm.DeviceError as e:
        dev = None
        print(f"no GPU adapter ({e}); timing the CPU path only")

    # The same field on both sides (a check, not a benchmark: 1e-9 relative on the CPU path).
    check = pts[:: max(1, len(pts) // 1000)]
    ref = coll.getB(check)
    cpu_err = np.abs(magswarm.getB(scene, check, backend="cpu") - ref).max() / np.abs(ref).max()

    paths = {"magpylib": lambda: coll.getB(pts), "cpu": lambda: magswarm.getB(scene, pts, backend="cpu")}
    if dev is not None:
        magswarm.getB(scene, pts[:1000], device=dev)  # compile and warm the kernel
        paths["gpu"] = lambda: magswarm.getB(scene, pts, device=dev)
    times = {k: [] for k in paths}
    for _ in range(a.rounds):
        for k, f in paths.items():
            times[k].append(timed(f))
    best = {k: float(np.median(v)) for k, v in times.items()}
    pps = {k: len(pts) / t for k, t in best.items()}
    result = {
        "points": len(pts),
        "magpylib_version": magpy.__version__,
        "magswarm_version": magswarm.__version__,
        "rounds": a.rounds,
        "cpu_max_relative_difference_to_magpylib": float(cpu_err),
        "seconds_median": best,
        "points_per_second": pps,
        "ratio_cpu_vs_magpylib": pps["cpu"] / pps["magpylib"],
    }
    # Overhead of one Python call on 1,000 points.
    small = pts[:: len(pts) // 1000][:1000]
    for k, kw in [("cpu", {"backend": "cpu"})] + ([("gpu", {"device": dev})] if dev else []):
        t1000 = median_call(lambda: magswarm.getB(scene, small, **kw), 200)
        t1 = median_call(lambda: magswarm.getB(scene, small[:1], **kw), 200)
        result[f"{k}_call_1000_points_s"] = t1000
        result[f"{k}_call_1_point_s"] = t1
        result[f"{k}_overhead_1000_points_s"] = t1000 - 1000 * best[k] / len(pts)
    result["magpylib_call_1000_points_s"] = median_call(lambda: coll.getB(small), 50)
    if dev is not None:
        result["gpu_adapter"] = dev.adapter
        result["ratio_gpu_vs_magpylib"] = pps["gpu"] / pps["magpylib"]
        result["ratio_gpu_vs_cpu"] = pps["gpu"] / pps["cpu"]
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
