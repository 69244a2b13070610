#!/usr/bin/env python3
"""Fails when a number in README.md's status table, or a rate quoted in docs/, does not appear
in docs/benchmarks.md.

The status table lies between the `<!-- status:begin` and `<!-- status:end -->` markers; a
number there is a decimal (3.78, 0.541, 9.2x counts as 9.2) optionally followed by " M". Each
must appear in docs/benchmarks.md, which tools/benchmarks.sh generates, so that no quoted speed
outlives the measurement behind it.
In docs/ (every .md beside benchmarks.md but decisions.md, whose lines are measurements of
what the code no longer does), a rate is a number followed by its unit: points/s, robot steps/s,
world steps/s, designs/s (with M or k before the unit). Each must appear in docs/benchmarks.md;
a doc names the row (`swarm-1000`) rather than copying a speed that the next regeneration
would leave behind.
Usage: python3 tools/check_readme_numbers.py [README.md] [docs/benchmarks.md]
"""

import glob
import os

import re
import sys

RATE = re.compile(r"(\d[\d,]*(?:\.\d+)?)\s*(?:[Mk]\s*)?(?:points/s|robot[- ]steps/s|"
                  r"world[- ]steps/s|(?:magnet-)?designs/s)")


def status_numbers(readme):
    begin = readme.index("<!-- status:begin")
    end = readme.index("<!-- status:end -->")
    rows = [line for line in readme[begin:end].splitlines() if line.startswith("|")]
    numbers = []
    for row in rows[2:]:  # the header and its rule hold no measurement
        cells = row.strip("|").split("|")
        for cell in cells[1:-1]:  # the first names the use, the last the benchmark's id
            numbers += re.findall(r"\d+(?:\.\d+)?(?: M)?", cell)
    return numbers


def found(number, bench):
    return re.search(r"(?<![\d.])" + re.escape(number) + r"(?![\d])", bench) is not None


def doc_rates(docs_dir, bench):
    """`file:line: quoted rate` for each rate in docs/ that docs/benchmarks.md lacks."""
    missing = []
    for path in sorted(glob.glob(os.path.join(docs_dir, "*.md"))):
        if os.path.basename(path) in ("benchmarks.md", "decisions.md"):
            continue
        with open(path) as f:
            for i, line in enumerate(f, 1):
                missing += [f"{path}:{i}: {m.group(0)}" for m in RATE.finditer(line)
                            if not found(m.group(1), bench)]
    return missing


def main():
    readme_path = sys.argv[1] if len(sys.argv) > 1 else "README.md"
    bench_path = sys.argv[2] if len(sys.argv) > 2 else "docs/benchmarks.md"
    readme = open(readme_path).read()
    bench = open(bench_path).read()
    numbers = status_numbers(readme)
    if not numbers:
        sys.exit(f"{readme_path}: the status table holds no number")
    missing = [n for n in numbers if not found(n, bench)]
    if missing:
        sys.exit(f"{readme_path} quotes {', '.join(missing)}, not in {bench_path}: rerun "
                 "tools/benchmarks.sh and copy the numbers it measured")
    stale = doc_rates(os.path.dirname(bench_path) or ".", bench)
    if stale:
        sys.exit("rates in docs/ not in " + bench_path + " (name its row, or rerun "
                 "tools/benchmarks.sh):\n" + "\n".join(stale))
    print(f"{len(numbers)} numbers of {readme_path}'s status table found in {bench_path}; "
          "every rate in docs/ too")


if __name__ == "__main__":
    main()
