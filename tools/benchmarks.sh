#!/usr/bin/env bash
# Regenerates docs/benchmarks.md and docs/benchmarks.json: builds the release binary, then runs
# every benchmark the README and docs quote (tools/benchmarks.py; about 12 minutes on 2 cores with
# lavapipe, and up to 7 GB of scratch disk for the 512^3 box map) and writes the README's status
# table from them (tools/readme_status.py). Arguments go to tools/benchmarks.py (--only ID,...
# for some rows, `results` for the tables of outcomes and of measurements within one run; --out
# DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
python3 tools/benchmarks.py --bin target/release/magswarm "$@"
python3 tools/readme_status.py README.md docs/benchmarks.json
