#!/usr/bin/env python3
"""Fails when a number in README.md's status table does not appear in docs/benchmarks.md.

The status table lies between the `<!-- status:begin` and `<!-- status:end -->` markers; a
number there is a decimal (3.78, 0.541, 9.2x counts as 9.2) optionally followed by " M". Each
must appear in docs/benchmarks.md, which tools/benchmarks.sh generates, so that no quoted speed
outlives the measurement behind it.
Usage: python3 tools/check_readme_numbers.py [README.md] [docs/benchmarks.md]
"""

import re
import sys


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


def main():
    readme_path = sys.argv[1] if len(sys.argv) > 1 else "README.md"
    bench_path = sys.argv[2] if len(sys.argv) > 2 else "docs/benchmarks.md"
    readme = open(readme_path).read()
    bench = open(bench_path).read()
    numbers = status_numbers(readme)
    if not numbers:
        sys.exit(f"{readme_path}: the status table holds no number")
    missing = [n for n in numbers if not re.search(r"(?<![\d.])" + re.escape(n) + r"(?![\d])", bench)]
    if missing:
        sys.exit(f"{readme_path} quotes {', '.join(missing)}, not in {bench_path}: rerun "
                 "tools/benchmarks.sh and copy the numbers it measured")
    print(f"{len(numbers)} numbers of {readme_path}'s status table found in {bench_path}")


if __name__ == "__main__":
    main()
