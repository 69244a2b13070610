#!/usr/bin/env bash
# Regenerates docs/benchmarks.md and docs/benchmarks.json: builds the release binary, then runs
# every benchmark the README and docs quote (tools/benchmarks.py; about 10 minutes on 2 cores with
# lavapipe). Arguments go to tools/benchmarks.py (--only ID,... for some rows, --out DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
exec python3 tools/benchmarks.py --bin target/release/magswarm "$@"
