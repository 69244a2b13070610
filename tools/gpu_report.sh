#!/usr/bin/env bash
# The discrete-GPU check of docs/gpu.md: builds, runs the GPU tests with MAGSWARM_REQUIRE_GPU=1
# (no GPU test may skip), then the benchmarks of the GPU's goals, each beside the f64 CPU path
# in the same run, and writes OUT/gpu_report.json and OUT/gpu_report.md.
#
#   tools/gpu_report.sh [OUT]        (OUT defaults to target/gpu_report; $OUT on a device machine)
#
# Installs nothing but Debian's Vulkan loader when it is missing (the device machines' NVIDIA
# driver brings its own ICD). Every number it writes is measured by the command beside it.
set -uo pipefail
cd "$(dirname "$0")/.."
out="${1:-${OUT:-target/gpu_report}}"
mkdir -p "$out"
log="$out/gpu_report.log"
: > "$log"
step() { echo "== [${SECONDS} s] $*" | tee -a "$log"; }

if ! ldconfig -p 2>/dev/null | grep -q libvulkan.so.1; then
    step "installing the Vulkan loader"
    (apt-get update -q && apt-get install -y -q libvulkan1) >> "$log" 2>&1 || true
fi

step "release build"
cargo build --release >> "$log" 2>&1 || { echo "build failed (see $log)"; exit 1; }
bin=target/release/magswarm
"$bin" info | tee -a "$log"

step "GPU tests (MAGSWARM_REQUIRE_GPU=1)"
tests_ok=true
MAGSWARM_REQUIRE_GPU=1 cargo test --release --test all -- gpu_ swarm_ sweep_batch steering \
    engine_layer >> "$log" 2>&1 || tests_ok=false
grep -E "^test result" "$log" | tail -1 | tee -a "$out/tests.txt"

# One benchmark: its name, then the command; the JSON it prints is kept as is.
results=()
bench() {
    local name="$1"
    shift
    step "$name: $*"
    local json
    json=$("$@" --json 2>> "$log" | tail -1)
    [ -n "$json" ] || json='{"error": "no output"}'
    results+=("{\"name\": \"$name\", \"command\": \"$*\", \"result\": $json}")
}
# A whole command timed (a run that writes files, whose manifest has its timings).
timed() {
    local name="$1"
    shift
    step "$name: $*"
    local t0 t1
    t0=$(date +%s.%N)
    "$@" >> "$log" 2>&1
    local rc=$?
    t1=$(date +%s.%N)
    results+=("{\"name\": \"$name\", \"command\": \"$*\", \"rc\": $rc, \"seconds\": $(echo "$t1 - $t0" | bc)}")
}

for be in gpu cpu; do
    bench "bench swarm 1000 x 10000 ($be)" "$bin" bench swarm --robots 1000 --steps 10000 \
        --backend "$be" --field-resolution none --min-time 2
done
bench "bench swarm 10^6 with the field bench (gpu)" "$bin" bench swarm --robots 1000000 \
    --backend gpu --min-time 2
for be in gpu cpu; do
    timed "swarm default scene ($be)" "$bin" swarm --backend "$be" --out "$out/swarm_$be"
    timed "basin 32x32 10 s ($be)" "$bin" basin --resolution 32x32 --duration 10 \
        --backend "$be" --out "$out/basin_$be"
    timed "steer fig18 16 worlds ($be)" "$bin" steer --scene scenes/steer_fig18_closed_loop.toml \
        --robots 16 --backend "$be" --out "$out/steer_$be"
    bench "bench sweep basins 8 designs 8x6 ($be)" "$bin" bench sweep \
        --design scenes/designs/paper_neighbourhood.toml --designs 64 --basin-designs 8 \
        --basin-resolution 8x6 --backend "$be"
done
for be in gpu cpu; do
    bench "bench steer 10^4 worlds ($be)" "$bin" bench steer --worlds 10000 --backend "$be"
    bench "bench steer 256 worlds ($be)" "$bin" bench steer --worlds 256 --backend "$be"
done
bench "bench steer 10^4 worlds, breakdown (gpu)" "$bin" bench steer --worlds 10000 \
    --backend gpu --breakdown
bench "bench field 1024^2 B+J (gpu)" "$bin" bench field --backend gpu --resolution 1024x1024
# Twice: the second run finds the pipeline cache the first one wrote (the first_dispatch and
# compile_pipelines of each manifest say what it saved).
for run in first second; do
    timed "field 1024^2 b,jacobian, $run run (gpu)" "$bin" field --resolution 1024x1024 \
        --quantities b,jacobian --backend gpu --out "$out/field_1024_$run"
done
timed "field 1024^2 b,jacobian, no pipeline cache (gpu)" "$bin" field --resolution 1024x1024 \
    --quantities b,jacobian --backend gpu --no-pipeline-cache --out "$out/field_1024_nocache"
bench "bench field 4096^2 B+J (gpu)" "$bin" bench field --backend gpu --resolution 4096x4096
timed "field 4096^2 b,jacobian (gpu)" "$bin" field --resolution 4096x4096 \
    --quantities b,jacobian --backend gpu --out "$out/field_4096"
scenes16="$out/scenes16"
mkdir -p "$scenes16"
for i in $(seq -w 1 16); do cp scenes/paper_actuator.toml "$scenes16/s$i.toml"; done
timed "field 16 scenes of 1024^2 in one run (gpu)" "$bin" field --scene "$scenes16" \
    --resolution 1024x1024 --quantities b,jacobian --backend gpu --out "$out/field_16"

{
    echo "{\"tests_passed\": $tests_ok, \"adapter\": \"$("$bin" info 2>&1 | grep -m1 -i chosen | sed 's/"/\\"/g')\", \"runs\": ["
    (IFS=,; echo "${results[*]}")
    echo "]}"
} > "$out/gpu_report.json"
{
    echo "# GPU report"
    echo
    echo "Tests with MAGSWARM_REQUIRE_GPU=1: $tests_ok ($(cat "$out/tests.txt" 2>/dev/null))"
    echo
    echo "| run | result |"
    echo "|---|---|"
    for r in "${results[@]}"; do
        echo "| $(echo "$r" | sed 's/^{"name": "\([^"]*\)".*/\1/') | \`$(echo "$r" | sed 's/.*"result": //; s/.*"seconds": /seconds: /' | cut -c1-160)\` |"
    done
} > "$out/gpu_report.md"
step "wrote $out/gpu_report.json and $out/gpu_report.md"
$tests_ok
