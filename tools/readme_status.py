#!/usr/bin/env python3
"""Rewrites the numbers of README.md's status table from docs/benchmarks.json, so that the
README quotes the last regeneration (tools/benchmarks.sh calls it after tools/benchmarks.py).

Each row of the table between the `<!-- status:begin` and `<!-- status:end -->` markers names
its benchmark in its last cell (`swarm-1000`); its GPU, f64 CPU and GPU / CPU cells are written
as docs/benchmarks.md shows them. A row whose id is not in the JSON is left as it is, and said.
Usage: python3 tools/readme_status.py [README.md] [docs/benchmarks.json]
"""

import json
import os
import sys

from benchmarks import fmt


def cells(entry):
    ratio = entry.get("gpu_over_cpu")
    return [fmt(entry["gpu"]), "" if entry.get("cpu") is None else fmt(entry["cpu"]),
            "" if ratio is None else fmt(ratio) + "x"]


def main():
    readme_path = sys.argv[1] if len(sys.argv) > 1 else "README.md"
    json_path = sys.argv[2] if len(sys.argv) > 2 else "docs/benchmarks.json"
    with open(json_path) as f:
        entries = {e["id"]: e for e in json.load(f)["entries"]}
    with open(readme_path) as f:
        lines = f.read().split("\n")
    begin = next(i for i, l in enumerate(lines) if l.startswith("<!-- status:begin"))
    end = next(i for i, l in enumerate(lines) if l.startswith("<!-- status:end"))
    rows = [i for i in range(begin, end) if lines[i].startswith("|")][2:]
    for i in rows:
        parts = lines[i].split("|")  # "", use, gpu, cpu, ratio, row, ""
        ident = parts[5].strip().strip("`")
        if ident not in entries:
            print(f"{readme_path}: row `{ident}` is not in {json_path}; left as it is")
            continue
        parts[2:5] = [f" {c} " if c else " " for c in cells(entries[ident])]
        lines[i] = "|".join(parts)
    tmp = readme_path + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(lines))
    os.replace(tmp, readme_path)
    print(f"{readme_path}: {len(rows)} status rows from {json_path}")


if __name__ == "__main__":
    main()
