#!/usr/bin/env bash
# Regenerates docs/benchmarks.md and docs/benchmarks.json: builds the release binary, then runs
# every benchmark the README and docs quote (tools/benchmarks.py; about 7 minutes on 2 cores with
# lavapipe) and writes the README's status table from them (tools/readme_status.py). Arguments
# go to tools/benchmarks.py (--only ID,... for some rows, --out DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
python3 tools/benchmarks.py --bin target/release/magswarm "$@"
python3 tools/readme_status.py README.md docs/benchmarks.json
