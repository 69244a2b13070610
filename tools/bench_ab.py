#!/usr/bin/env python3
"""Side by side: the rows of tools/benchmarks.py run with two builds of magswarm, interleaved
(old, new; then new, old; ...), a few rounds each, on one backend; prints each build's values,
their medians and the ratio new / old. For "behaviour unchanged, figures within noise" checks:
a ratio near 1 whose ranges overlap is noise.

Usage: python3 tools/bench_ab.py --old /tmp/magswarm_old --new target/release/magswarm
           [--rows field,swarm-1000,...] [--backend gpu] [--rounds 3]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from benchmarks import ENTRIES  # noqa: E402


def measure(binary, args, key, backend):
    """One run of `binary args`: the value of `key` in its JSON output, or its wall time."""
    with tempfile.TemporaryDirectory() as d:
        cmd = [binary] + args.replace("{backend}", backend).replace("{out}", d + "/o").split()
        t = time.time()
        done = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.time() - t
        if done.returncode:
            sys.exit(f"failed: {' '.join(cmd)}\n{done.stderr}")
        if key == "wall":
            return wall
        value = json.loads(done.stdout)
        for part in key.split("."):
            value = value[part]
        return value


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--old", required=True)
    ap.add_argument("--new", required=True)
    ap.add_argument("--rows", default="field,swarm-1000,swarm-200,basin-32,steer-fig16,sweep-batched")
    ap.add_argument("--backend", default="gpu")
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    os.chdir(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    wanted = a.rows.split(",")
    for ident, _, args, key, unit, _ in ENTRIES:
        if ident not in wanted:
            continue
        values = {"old": [], "new": []}
        for r in range(a.rounds):
            for name in (["old", "new"] if r % 2 == 0 else ["new", "old"]):
                values[name].append(measure(getattr(a, name), args, key, a.backend))
        old, new = statistics.median(values["old"]), statistics.median(values["new"])
        shown = {k: ", ".join(f"{v:.4g}" for v in vs) for k, vs in values.items()}
        print(f"{ident}: old {old:.4g} {unit} ({shown['old']}), new {new:.4g} ({shown['new']}), "
              f"new/old {new / old:.3f}", flush=True)


if __name__ == "__main__":
    main()
