#!/usr/bin/env python3
"""Measures a field map's fixed costs against `bench field` on the same points (docs/gpu.md,
"Fixed costs of a run"): for 1024^2 and 4096^2 B + Jacobian maps on the GPU, the manifest's
open_device, compile_pipelines, first_dispatch and evaluate_steady and the whole run, each
beside `bench field` in the same minutes; then a 4096^2 map without compression, and 16 maps
of the paper's actuator in one run against one map alone. Medians of --rounds rounds.

Usage: python3 tools/field_fixed_costs.py [--bin target/release/magswarm] [--rounds 3]
"""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import tempfile
import time

KEYS = ["open_device", "compile_pipelines", "first_dispatch", "evaluate_steady", "total"]
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def run(binary, args):
    """Runs `binary args` and returns its wall time and stdout; exits on a failure."""
    t = time.time()
    done = subprocess.run([binary] + args, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"failed: {binary} {' '.join(args)}\n{done.stderr}")
    return time.time() - t, done.stdout


def map_timings(binary, resolution, extra=()):
    """The manifest's timings of one B + Jacobian GPU map."""
    with tempfile.TemporaryDirectory() as d:
        run(binary, ["field", "--resolution", resolution, "--quantities", "b,jacobian",
                     "--backend", "gpu", "--out", d + "/o", "-q", *extra])
        with open(d + "/o/manifest.json") as f:
            return json.load(f)["timings_s"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=os.path.join(ROOT, "target/release/magswarm"))
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    for res in ["1024x1024", "4096x4096"]:
        rows, bench = [], []
        for _ in range(a.rounds):
            t = map_timings(a.bin, res)
            rows.append([t[k] for k in KEYS])
            _, out = run(a.bin, ["bench", "field", "--resolution", res, "--backend", "gpu", "--json"])
            bench.append(json.loads(out))
        med = dict(zip(KEYS, (statistics.median(c) for c in zip(*rows))))
        bs = statistics.median(b["median_seconds"] for b in bench)
        pps = statistics.median(b["points_per_second"] for b in bench)
        beyond = [r[4] - r[0] - r[1] - r[2] for r in rows]
        print(f"{res}: " + ", ".join(f"{k} {v:.3f} s" for k, v in med.items())
              + f"; bench field {bs:.3f} s ({pps / 1e6:.1f} M points/s); beyond the fixed costs / "
              f"bench {min(beyond) / bs:.2f}-{max(beyond) / bs:.2f}x; whole run / bench "
              f"{min(r[4] for r in rows) / bs:.2f}-{max(r[4] for r in rows) / bs:.2f}x")
    for c in ["none", "zip"]:
        totals = [map_timings(a.bin, "4096x4096", ["--exr-compression", c])["total"]
                  for _ in range(a.rounds)]
        print(f"4096x4096 --exr-compression {c}: whole run {statistics.median(totals):.2f} s")
    with tempfile.TemporaryDirectory() as d:
        scenes = os.path.join(d, "scenes")
        os.mkdir(scenes)
        for i in range(16):
            shutil.copy(os.path.join(ROOT, "scenes/paper_actuator.toml"),
                        os.path.join(scenes, f"s{i:02}.toml"))
        common = ["--resolution", "1024x1024", "--quantities", "b,jacobian", "--backend", "gpu", "-q"]
        for r in range(a.rounds):
            many, _ = run(a.bin, ["field", "--scene", scenes, "--out", f"{d}/many{r}", *common])
            one, _ = run(a.bin, ["field", "--scene", os.path.join(scenes, "s00.toml"),
                                 "--out", f"{d}/one{r}", *common])
            print(f"16 maps of 1024^2 in one run {many:.2f} s, one map alone {one:.2f} s: "
                  f"{many / one:.2f}x")


if __name__ == "__main__":
    main()
