#!/usr/bin/env python3
"""Runs the benchmarks that README.md and docs/ quote and writes docs/benchmarks.md and
docs/benchmarks.json (the command behind every number, the machine, the adapter, the date).

Usage: python3 tools/benchmarks.py [--bin target/release/magswarm] [--out docs] [--only ID,...]

Each entry runs the same work on the GPU and on the f64 CPU path one right after the other, so
that the ratio is measured side by side on a shared, noisy machine (docs/testing.md). Whole runs
(`swarm`, `basin`, `steer`) are timed by their wall time around the process; benches report
their own rates (`--json`). tools/check_readme_numbers.py checks that every number in the
README's status table appears in the generated file.
"""

import argparse
import datetime
import json
import math
import os
import platform
import re
import subprocess
import sys
import tempfile
import time

# (id, what is measured, arguments after the binary with {backend} and {out}, how to read the
# result: a JSON key of the bench's output, or "wall" for a whole run's seconds, unit, whether
# larger is better).
def swarm_bench(robots, what, suffix="", scene=""):
    """`bench swarm` of `robots` robots x 10^4 steps (of `scene`: ` --scene ...`)."""
    return (f"swarm-{robots}{suffix}", what,
            f"bench swarm --robots {robots} --steps 10000 --field-resolution none --min-time 0"
            f"{scene} --backend {{backend}} --json", "robot_steps_per_second", "robot steps/s",
            True)


def whole_run(id_, what, args):
    """A command's whole run, seconds, median of 3."""
    return (id_, what + ", whole run, median of 3", args + " --backend {backend} --out {out}",
            "wall", "s", False)


def steer_bench(worlds, label, note=""):
    """`bench steer` of `worlds` (written `label`) closed-loop worlds x 2 s."""
    return (f"steer-{worlds}", f"`bench steer`, {label} closed-loop worlds x 2 s{note}",
            f"bench steer --worlds {worlds} --backend {{backend}} --json",
            "world_steps_per_second", "world steps/s", True)


ENTRIES = [
    ("field", "B + Jacobian over the default scene's 1024 x 1024 xz-plane",
     "bench field --backend {backend} --json", "points_per_second", "points/s", True),
    ("field-b-only", "B alone over the same plane (Python's getB kernel)",
     "bench field --backend {backend} --b-only --json", "points_per_second", "points/s", True),
    swarm_bench(1000, "1000 robots x 10^4 steps, the default scene"),
    swarm_bench(200, "200 robots x 10^4 steps (the default scene's swarm size)"),
    swarm_bench(1000, "as `swarm-1000`, with Brownian kicks (the default scene with "
                "`simulation.brownian = true`)", "-brownian", " --scene {brownian}"),
    whole_run("swarm-run", "`swarm` on the default scene (200 robots, 10 s)", "swarm"),
    whole_run("basin-32", "`basin --resolution 32x32` (10 s)", "basin --resolution 32x32"),
    ("sweep-batched", "batched basins of 8 designs, 8 x 6 cells, 10 s",
     "bench sweep --design scenes/designs/paper_neighbourhood.toml --designs 64 "
     "--basin-designs 8 --basin-resolution 8x6 --batched-only --backend {backend} --json",
     "basin.batched.designs_per_s", "designs/s", True),
    whole_run("steer-fig18", "`steer` on the Fig. 18 closed loop with 16 worlds",
              "steer --scene scenes/steer_fig18_closed_loop.toml --robots 16"),
    whole_run("steer-fig16", "`steer` on the Fig. 16 rectangle (open loop, a perturbation "
              "magnet) with 16 worlds", "steer --scene scenes/steer_fig16_rectangle.toml --robots 16"),
    steer_bench(64, "64", " (below `auto`'s 256-world threshold)"),
    steer_bench(256, "256"),
    steer_bench(10000, "10^4"),
]

# GPU only: a ratio within one run (the swarm's robot steps against the field bench's points).
GPU_ONLY = [
    ("swarm-1e6", "10^6 robots x 20 steps against the field bench in the same process",
     "bench swarm --robots 1000000 --backend gpu --json", "ratio_to_field", "ratio", True),
]


# Outcomes the README quotes (not speeds), each from one run on the GPU: (id, what, arguments,
# the file in {out} to read or None for stdout's JSON, [(label, key, scale, unit, format)]).
RESULTS = [
    ("cpoint-default", "the default actuator's convergence point", "cpoint --json", None,
     [("z", "convergence_points.0.position_m.2", 1.0, "m", ".6f"),
      ("\\|B\\|", "convergence_points.0.b_magnitude_t", 1e3, "mT", ".6f")]),
    ("cpoint-paper", "the paper's actuator's convergence point",
     "cpoint --scene scenes/paper_actuator.toml --json", None,
     [("z", "convergence_points.0.position_m.2", 1.0, "m", ".6f"),
      ("\\|B\\|", "convergence_points.0.b_magnitude_t", 1e3, "mT", ".6f")]),
    ("swarm-default", "`swarm` on the default scene: 200 robots, 10 s", "swarm --out {out}",
     "summary.json",
     [("converged", "converged", 1.0, "robots", "g"),
      ("median time to converge", "t_converge_median_s", 1.0, "s", ".3g")]),
    ("basin-default", "`basin --resolution 64x64` on the default scene",
     "basin --resolution 64x64 --out {out}", "summary.json",
     [("cells converged", "cells_converged", 1.0, "", "g"),
      ("of", "cells_in_workspace", 1.0, "cells", "g")]),
    ("basin-paper", "`basin --resolution 64x64` on the paper's actuator",
     "basin --resolution 64x64 --scene scenes/paper_actuator.toml --out {out}", "summary.json",
     [("cells converged", "cells_converged", 1.0, "", "g"),
      ("of", "cells_in_workspace", 1.0, "cells", "g"),
      ("fraction", "fraction_of_workspace_cells", 100.0, "%", ".3g")]),
]


def shown(unit, *pairs):
    """The fields a row shows: (label, key) pairs of one unit, three significant digits."""
    return [(label, key, 1.0, unit, "fmt") for label, key in pairs]


def timings(*keys):
    """A field map's manifest timings, seconds."""
    return shown("s", *[(k, "timings_s." + k) for k in keys])


# The box maps of docs/output.md's EXR table, m.
BOX = "-0.02,0.02,-0.02,0.02,0.03,0.07"
# The maps docs/output.md measures: (id, what, grid arguments).
MAPS = (
    ("1024", "1024 x 1024 map", "--resolution 1024x1024"),
    ("4096", "4096 x 4096 map", "--resolution 4096x4096"),
    ("8192", "8192 x 8192 map", "--resolution 8192x8192"),
    ("box-256", "256^3 box", "--box " + BOX + " --resolution 256x256x256"),
    ("box-512", "512^3 box", "--box " + BOX + " --resolution 512x512x512"))
MAP_1024 = "--resolution 1024x1024 --quantities b,jacobian --backend gpu -q --out {out}"


def field_map(grid, flag=""):
    """`field`'s B + Jacobian map of `grid` on the GPU with `flag`: one command for every row
    that times it, so that result_rows runs it once."""
    return f"field {grid} --quantities b,jacobian{flag} --backend gpu -q --out {{out}}"


FIXED = ("open_device", "compile_pipelines", "first_dispatch", "evaluate_steady", "total")

# Comparisons made within one run (one engine, or the same points two ways), read from the
# run's JSON or its manifest as RESULTS are: the rates and costs docs/ quote beside the rows
# above.
MEASURES = [
    ("sweep-points-256", "a sweep's point metrics, 256 designs of `paper_symmetric` (f64 CPU)",
     "bench sweep --designs 256 --basin-designs 0 --backend cpu --json", None,
     shown("designs/s", ("one at a time", "point_metrics.one_at_a_time.designs_per_s"),
           ("batched", "point_metrics.batched.designs_per_s"))
     + shown("", ("batched / one at a time", "point_metrics.batched_over_one_at_a_time"))),
    ("sweep-basins-gpu", "basins of 8 `paper_neighbourhood` designs, 8 x 6 cells, 10 s, on the GPU "
     "three ways (rows checked identical)",
     "bench sweep --design scenes/designs/paper_neighbourhood.toml --designs 64 "
     "--basin-designs 8 --basin-resolution 8x6 --backend gpu --json", None,
     shown("designs/s", *[(label, f"basin.{key}.designs_per_s") for label, key in
                          (("the basin command's path", "basin_command_path"),
                           ("batches of one", "batches_of_one"), ("batched", "batched"))])),
    ("field-map-1024", "`field` B + Jacobian map of 1024 x 1024 on the GPU: the manifest's timings",
     field_map(MAPS[0][2]), "manifest.json", timings(*FIXED)),
    ("field-map-4096", "the same map at 4096 x 4096", field_map(MAPS[1][2]), "manifest.json",
     timings(*FIXED)),
    ("field-map-4096-raw", "the 4096 x 4096 map written without compression",
     field_map(MAPS[1][2], " --exr-compression none"), "manifest.json",
     timings("evaluate_steady", "total")),
    ("field-one-paper", "one 1024 x 1024 B + Jacobian map of the paper's actuator, whole run",
     "field --scene scenes/paper_actuator.toml " + MAP_1024, "wall", shown("s", ("", "wall"))),
    ("field-16-paper", "16 copies of that scene in one `field` run (`--scene FOLDER`), whole run",
     "field --scene {scenes16} " + MAP_1024, "wall", shown("s", ("", "wall"))),
    ("field-breakdown", "`bench field --breakdown` on the default 1024 x 1024 plane: one run, "
     "each stage submitted and waited for alone", "bench field --backend gpu --breakdown --json",
     None, shown("s", *[(k, f"breakdown.{k}_seconds") for k in
                        ("device", "plan", "upload", "readback", "total")])),
    ("swarm-breakdown", "`bench swarm --breakdown`, 1000 robots x 1000 steps on the GPU: one run, "
     "each dispatch alone, beside the timed runs' median",
     "bench swarm --robots 1000 --steps 1000 --field-resolution none --min-time 0 --backend gpu "
     "--breakdown --json", None,
     shown("s", ("tile nodes' field", "breakdown.stages.0.seconds"),
           ("fused steps", "breakdown.stages.1.seconds"),
           ("pipelined", "breakdown.pipelined_seconds"))),
] + [
    (f"steer-breakdown-{n}", f"`bench steer --breakdown`, {label} closed-loop worlds on the GPU: "
     "per segment between exposures", f"bench steer --worlds {n} --backend gpu --breakdown --json",
     None, shown("ms", *[(name, "breakdown.per_segment_ms." + key) for name, key in
                         (("device round trip", "device_round_trips"),
                          ("host controllers", "host_controllers"),
                          ("host records", "host_records"))]))
    for n, label in ((16, "16"), (10000, "10^4"))
] + [
    (f"exr-{size}-{name}", f"`field` B + Jacobian {what} on the GPU, EXR {how}: the manifest's "
     "total and the file's size",
     field_map(grid, flag), "manifest.json", shown("s", ("total", "timings_s.total"))
     + [("field.exr", "bytes.field.exr", 1e-6, "MB", "fmt")])
    for size, what, grid in MAPS
    for name, how, flag in (
        ("none", "`none`", " --exr-compression none"),
        ("zip", "`zip` (level 0, the default)", ""),
        ("zip1", "`zip --exr-zip-level 1`", " --exr-zip-level 1"))
    if (size, name) != ("box-512", "zip1")
] + [
    (f"{ident}-{n}", f"{what} of {n} magnets (`tools/replicated_scene.py {n}`; the design "
     "files of tools/benchmarks.py)",
     f"bench sweep --design {{{design}}} --scene {{r{n}}} {args} --json", None,
     shown("designs/s", field))
    for ident, what, design, args, field in (
        ("sweep-magnets", "batched basins on the GPU of 8 `inert` designs, 8 x 6 cells, 10 s,",
         "inert", "--designs 8 --basin-designs 8 --basin-resolution 8x6 --batched-only "
         "--backend gpu", ("batched", "basin.batched.designs_per_s")),
        ("sweep-points-magnets", "a sweep's point metrics, one at a time, 64 `nudge` designs "
         "(f64 CPU),", "nudge", "--designs 64 --basin-designs 0 --backend cpu",
         ("one at a time", "point_metrics.one_at_a_time.designs_per_s")))
    for n in (4, 16, 64)
] + [
    (f"field-{size}", f"`bench field` on the {what}'s points", f"bench field {grid} --backend gpu "
     "--json", None,
     shown("points/s", ("", "points_per_second")) + shown("s", ("median", "median_seconds")))
    for size, what, grid in MAPS[1:]  # the 1024 x 1024 plane's is the row `field`
]


def lookup(report, key):
    """`a.0.b` in nested objects and lists; `bytes.NAME` the size of the run's file NAME."""
    if key.startswith("bytes."):
        return report["bytes"][key[len("bytes."):]]
    value = report
    for part in key.split("."):
        value = value[int(part)] if isinstance(value, list) else value[part]
    return value


def shown_value(x, spec):
    """`x` as `spec` formats it; "fmt": three significant digits, as the speeds' table."""
    return fmt(x) if spec == "fmt" else f"{x:{spec}}"


def result_rows(binary, table):
    rows = []
    # Rows of one command (a map's timings and its size) read one run.
    reports = {}
    for ident, what, args, file, fields in table:
        print(f"{ident} ...", file=sys.stderr, flush=True)
        if file == "wall":  # the whole run's wall time
            wall, _ = invoke(binary, args)
            report = {"wall": wall}
        else:
            if (args, file) not in reports:
                reports[args, file] = invoke(binary, args, file or "stdout")[1]
            report = reports[args, file]
        values = ", ".join(f"{label} {shown_value(lookup(report, key) * scale, spec)} {unit}"
                           .strip() for label, key, scale, unit, spec in fields)
        shown = shown_args(args)
        rows.append(f"| {ident} | {what} | `magswarm {shown}` | {values} |")
    return rows


def fmt(x):
    """Three significant digits, as the README quotes them."""
    if x is None:
        return "n/a"
    if x == 0:
        return "0"
    if abs(x) >= 1e5:
        return fmt(x / 1e6) + " M"
    digits = max(0, 2 - math.floor(math.log10(abs(x))))
    return f"{x:.{digits}f}"


def now():
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def scenes16(tmp):
    """A folder of 16 copies of the paper's actuator, for the batch of maps in one run."""
    folder = os.path.join(tmp, "scenes16")
    if not os.path.isdir(folder):
        os.makedirs(folder)
        with open("scenes/paper_actuator.toml") as f:
            text = f.read()
        for k in range(16):
            with open(os.path.join(folder, f"paper_{k:02}.toml"), "w") as f:
                f.write(text)
    return folder


def brownian_scene(tmp):
    """The default scene with Brownian kicks on."""
    path = os.path.join(tmp, "brownian.toml")
    with open("scenes/optimized_actuator.toml") as f:
        text = f.read()
    if "brownian = false" not in text:
        sys.exit("scenes/optimized_actuator.toml: no `brownian = false` to turn on")
    with open(path, "w") as f:
        f.write(text.replace("brownian = false", "brownian = true"))
    return path


# Design files for the magnet-count rows, on tools/replicated_scene.py's scenes (whose copies
# of the magnets overlap, so overlaps are allowed). `inert`: the designs differ only in the
# fluid's temperature, so with Brownian motion off every design keeps the base scene's field and
# point; `nudge`: the first magnet moved by at most 1 um, so every design has a field of its own
# and still the base scene's point.
DESIGN_TAIL = """
[metrics]
force_offsets = [[0.005, 0.0], [0.0, 0.005]]
basin = { resolution = "8x6", duration = 10.0, tolerance = 1e-4 }

[objective]
sense = "maximize"
terms = [{ metric = "basin_fraction" }]

[constraints]
no_overlap = false
"""
DESIGNS = {
    "inert": """name = "inert"
description = "The base scene at fluid temperatures from 290 to 300 K"

[[parameter]]
name = "temperature"
range = [290.0, 300.0]
bind = [{ key = "medium.temperature" }]
""",
    "nudge": """name = "nudge"
description = "The base scene with its first magnet moved by at most 1 um"

[[parameter]]
name = "dz"
range = [-1e-6, 1e-6]
bind = [{ key = "actuator.magnet[0].position[2]" }]
""",
}


def design_file(name):
    """The maker of design file `name` of DESIGNS."""
    def make(tmp):
        path = os.path.join(tmp, f"{name}.toml")
        with open(path, "w") as f:
            f.write(DESIGNS[name] + DESIGN_TAIL)
        return path
    return make


def replicated(n):
    """The maker of tools/replicated_scene.py's scene of `n` magnets (the paper's actuator
    repeated in place, the same field)."""
    def make(tmp):
        path = os.path.join(tmp, f"r{n}.toml")
        subprocess.run([sys.executable, "tools/replicated_scene.py", str(n), path], check=True)
        return path
    return make


# Inputs a command's arguments name, made in its scratch folder: placeholder -> (the word the
# table shows, the function that makes it).
MADE = {"{scenes16}": ("FOLDER", scenes16), "{brownian}": ("BROWNIAN_SCENE", brownian_scene),
        "{inert}": ("INERT_DESIGN", design_file("inert")),
        "{nudge}": ("NUDGE_DESIGN", design_file("nudge"))}
MADE.update({f"{{r{n}}}": (f"R{n}_SCENE", replicated(n)) for n in (4, 16, 64)})


def shown_args(args):
    """`args` as the tables show them: placeholders as words."""
    args = args.replace("{out}", "OUT")
    for key, (word, _) in MADE.items():
        args = args.replace(key, word)
    return args


def invoke(binary, args, report_from=None):
    """Runs `magswarm args` ({out}: a fresh folder) and returns its wall time in seconds and
    its JSON report: stdout's when `report_from` is "stdout", that file of {out} when it names
    one, else None. A failed run ends the script with the command and its stderr."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "out")
        for key, (_, make) in MADE.items():
            if key in args:
                args = args.replace(key, make(tmp))
        cmd = [binary] + args.replace("{out}", out).split()
        t0 = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if done.returncode != 0:
            sys.exit(f"failed: {' '.join(cmd)}\n{done.stderr}")
        if report_from == "stdout":
            return wall, json.loads(done.stdout[done.stdout.index("{"):])
        if report_from is not None:
            with open(os.path.join(out, report_from)) as f:
                report = json.load(f)
            # The sizes of what the run wrote (read before its folder goes).
            report["bytes"] = {n: os.path.getsize(os.path.join(out, n)) for n in os.listdir(out)}
            return wall, report
    return wall, None


def run(binary, args, key):
    """One run: (value, the JSON or None)."""
    if key == "wall":
        return invoke(binary, args)
    _, report = invoke(binary, args, "stdout")
    return lookup(report, key), report


def adapter(binary):
    done = subprocess.run([binary, "info"], capture_output=True, text=True)
    for line in done.stdout.splitlines():
        if line.startswith("chosen:"):
            return line.split(":", 1)[1].strip()
    return "none"


def machine():
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{os.cpu_count()} cores, {cpu}"


def result_sections(binary):
    """The tables of outcomes and of measurements within one run."""
    head = ["| id | what | command | result |", "|---|---|---|---|"]
    return (["", "## Results the README quotes", "",
             "Outcomes, not speeds: one run each on the GPU, the default backend.", ""]
            + head + result_rows(binary, RESULTS)
            + ["", "## Within one run", "",
               "Rates and costs docs/ quote, each from one run's own report or manifest, or "
               "from one criterion run.", ""]
            + head + result_rows(binary, MEASURES) + criterion_rows())


BENCHER = re.compile(r"^test exr_zip_block/level/(\d+)\s+\.\.\. bench:\s+([\d,]+) ns/iter")
LEVEL_SIZE = re.compile(r"^level (\d+): (\d+) of (\d+) bytes")


def criterion_rows():
    """The EXR ZIP block coder at each level (benches/exr_zip.rs, one criterion run, one core):
    its time a block, throughput and stored size over raw, rows `exr-zip-level-N`."""
    cmd = ["cargo", "bench", "--quiet", "--bench", "exr_zip", "--", "--output-format", "bencher"]
    print("exr-zip-level-* ...", file=sys.stderr, flush=True)
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{done.stderr}")
    sizes, times = {}, {}
    for line in done.stdout.splitlines():
        if m := LEVEL_SIZE.match(line):
            sizes[m.group(1)] = (int(m.group(2)), int(m.group(3)))
        if m := BENCHER.match(line):
            times[m.group(1)] = int(m.group(2).replace(",", "")) * 1e-9
    if not times or set(times) != set(sizes):
        sys.exit(f"{' '.join(cmd)}: no level's time and size in its output:\n{done.stdout}")
    rows = []
    for level in sorted(times, key=int):
        size, raw = sizes[level]
        t = times[level]
        rows.append(f"| exr-zip-level-{level} | the EXR ZIP coder at level {level}, one 16-line "
                    f"block of B + Jacobian (13 channels, {raw / 1e3:.0f} kB), one core | "
                    "`cargo bench --bench exr_zip` | "
                    f"{fmt(t * 1e3)} ms a block, {fmt(raw / t / 2**20)} MiB/s, stored / raw "
                    f"{size / raw:.3f} |")
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default="target/release/magswarm")
    ap.add_argument("--out", default="docs")
    ap.add_argument("--only", default="", help="comma-separated entry ids")
    a = ap.parse_args()
    only = set(filter(None, a.only.split(",")))
    commit = subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True,
                            text=True).stdout.strip()
    kept = {}
    json_path = os.path.join(a.out, "benchmarks.json")
    if only and os.path.exists(json_path):
        # Rows not asked for keep their last measurement (and say when it was taken).
        with open(json_path) as f:
            old = json.load(f)
        kept = {r["id"]: r for r in old["entries"]}
    records = []
    for ident, what, args, key, unit, higher in ENTRIES + GPU_ONLY:
        if only and ident not in only:
            if ident in kept:
                records.append(kept[ident])
            continue
        backends = ["gpu"] if (ident, what, args, key, unit, higher) in GPU_ONLY else ["gpu", "cpu"]
        # Whole runs are short and their wall time noisy: the median of three, the engines
        # taking turns, so that a busy minute of the machine falls on both.
        repeats = 3 if key == "wall" else 1
        samples = {b: [] for b in backends}
        for _ in range(repeats):
            for b in backends:
                print(f"{ident} ({b}) ...", file=sys.stderr, flush=True)
                samples[b].append(run(a.bin, args.replace("{backend}", b), key)[0])
        values = {b: sorted(v)[len(v) // 2] for b, v in samples.items()}
        ratio = None
        if "cpu" in values:
            ratio = values["gpu"] / values["cpu"] if higher else values["cpu"] / values["gpu"]
        shown = args.replace("{backend}", "gpu|cpu" if len(backends) == 2 else "gpu")
        shown = shown_args(shown)
        records.append({"id": ident, "what": what, "command": f"magswarm {shown}", "unit": unit,
                        "gpu": values["gpu"], "cpu": values.get("cpu"),
                        "gpu_over_cpu": ratio, "date": now()})
    # The command's pipe escaped: it stands in a Markdown table.
    rows = [f"| {r['id']} | {r['what']} | `{r['command'].replace('|', chr(92) + '|')}` | "
            f"{fmt(r['gpu'])} | {fmt(r['cpu'])} | "
            f"{r['unit']} | {fmt(r['gpu_over_cpu']) + 'x' if r['gpu_over_cpu'] else ''} | "
            f"{r['date']} |" for r in records]
    date = now()
    head = {"date": date, "commit": commit, "machine": machine(), "adapter": adapter(a.bin)}
    lines = [
        "# Benchmarks",
        "",
        "Generated by `tools/benchmarks.sh` (do not edit by hand); the numbers that README.md",
        "and docs/ quote come from here. Each row ran on the GPU and on the f64 CPU path one",
        "right after the other; the ratio is the GPU's speed over the CPU's (for whole runs, the",
        "CPU's seconds over the GPU's). Single runs on a shared machine: expect 10-30 % from run",
        "to run.",
        "",
        f"- date: {head['date']}",
        f"- commit: {head['commit']}",
        f"- machine: {head['machine']}",
        f"- adapter: {head['adapter']}",
        "",
        "| id | what | command | GPU | f64 CPU | unit | GPU / CPU | measured |",
        "|---|---|---|---|---|---|---|---|",
    ] + rows
    if not only or "results" in only:
        lines += result_sections(a.bin)
    elif os.path.exists(os.path.join(a.out, "benchmarks.md")):
        # Rows of speeds rerun alone keep the results measured before.
        with open(os.path.join(a.out, "benchmarks.md")) as f:
            old_md = f.read()
        if "## Results the README quotes" in old_md:
            lines += ["", "## Results the README quotes" +
                      old_md.split("## Results the README quotes", 1)[1].rstrip("\n")]
    os.makedirs(a.out, exist_ok=True)
    for name, text in [("benchmarks.md", "\n".join(lines) + "\n"),
                       ("benchmarks.json",
                        json.dumps({**head, "entries": records}, indent=1) + "\n")]:
        path = os.path.join(a.out, name)
        with open(path + ".tmp", "w") as f:
            f.write(text)
        os.replace(path + ".tmp", path)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
