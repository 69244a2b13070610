#!/usr/bin/env bash
# The magnet-count table: `bench field` (B and Jacobian) and `bench swarm` (field at every robot)
# on scenes of 4 .. 1024 magnets (tools/replicated_scene.py: the paper actuator repeated in
# place, so the cost per magnet-point is the same at every size), GPU and CPU side by side in
# each row. Prints one line per row: magnets, then points/s and magnet-points/s per engine.
#   tools/bench_magnets.sh [BINARY] [RESOLUTION] [ROBOTS]
set -eu
bin=${1:-target/release/magswarm} res=${2:-256x256} robots=${3:-20000}
root=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
printf '%8s %14s %14s %14s %14s %14s %14s\n' magnets gpu_field_pps gpu_mag_pps cpu_field_pps cpu_mag_pps gpu_swarm_rsps cpu_swarm_rsps
for n in 4 16 64 256 1024; do
  python3 "$root/tools/replicated_scene.py" "$n" "$work/s$n.toml"
  row="$n"
  for b in gpu cpu; do
    pps=$("$bin" bench field --scene "$work/s$n.toml" --resolution "$res" --backend "$b" --min-time 1 --json 2>/dev/null |
      python3 -c 'import json,sys; print(json.load(sys.stdin)["points_per_second"])')
    row="$row $pps $(python3 -c "print($pps * $n)")"
  done
  for b in gpu cpu; do
    rsps=$("$bin" bench swarm --scene "$work/s$n.toml" --robots "$robots" --steps 3 --field direct --field-resolution none --backend "$b" --min-time 1 --json 2>/dev/null |
      python3 -c 'import json,sys; print(json.load(sys.stdin)["robot_steps_per_second"])')
    row="$row $rsps"
  done
  # shellcheck disable=SC2086
  printf '%8d %14.4g %14.4g %14.4g %14.4g %14.4g %14.4g\n' $row
done
