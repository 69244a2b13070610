#!/usr/bin/env python3
"""Every steering scene under the paper's rule, the lead law and the tracking law: runs
`magswarm steer` (f64 CPU path) and prints the markdown table of docs/steering.md, "Every scene
under each law". Usage: tools/steer_law_table.py [--bin target/release/magswarm]
[--speed 4e-4]. Open-loop scenes take no closed-loop law: their row under `paper` is the
scene's own open loop (goals held until the planner's robot arrives), under `track` the
open-loop tracking plan."""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

SCENES = [
    "steer_fig16_rectangle",
    "steer_fig16_spiral",
    "steer_fig17_rectangle",
    "steer_fig17_spiral",
    "steer_fig18_closed_loop",
    "steer_fig19_bristles",
    "steer_track_closed",
    "steer_track_open",
]


def run(binary, scene, args, out):
    cmd = [binary, "-q", "steer", "--scene", f"scenes/{scene}.toml", "--backend", "cpu",
           "--out", str(out)] + args
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode not in (0, 3):
        return None, " ".join(cmd[1:]), p.stderr.strip().splitlines()[-1:]
    s = json.loads((out / "summary.json").read_text())
    return s, " ".join(cmd[2:]), None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/magswarm")
    ap.add_argument("--speed", default="4e-4")
    a = ap.parse_args()
    print("| scene | law | path error mean / p95 / max (um) | goal error mean (um) | time (s) |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        for scene in SCENES:
            text = Path(f"scenes/{scene}.toml").read_text()
            closed = 'control = "closed_loop"' in text
            tracking = 'law = "track"' in text
            laws = [("scene", [])]
            if closed and not tracking:
                laws = [("paper", ["--law", "paper"]), ("lead", ["--law", "lead"])]
            if not tracking:
                laws.append(("track", ["--law", "track", "--speed", a.speed]))
            for name, args in laws:
                s, cmd, err = run(a.bin, scene, args, Path(d) / f"{scene}_{name}")
                if s is None:
                    print(f"| `{scene}` | {name} | refused: {err} | | |")
                    continue
                pe = s["path_error_world0"]
                label = s["control"] if name == "scene" else name
                print(f"| `{scene}` | {label} | {pe['mean_um']:.1f} / {pe['p95_um']:.1f} / "
                      f"{pe['max_um']:.1f} | {s['goal_error']['mean_um']:.1f} | "
                      f"{s['time_s']['max']:.1f} |")
                sys.stdout.flush()


if __name__ == "__main__":
    main()
