#!/usr/bin/env bash
# Runs the main commands on the default scene with two magswarm binaries and compares every
# output file byte for byte (manifest.json and summary timings aside: they hold timings and the
# command line). Used to show that a refactor changes no output (the engine-layer issue).
#   tools/compare_outputs.sh OLD_BINARY NEW_BINARY [BACKEND]
set -u
old=$1 new=$2 backend=${3:-cpu}
root=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
runs=(
  "cpoint --backend $backend --json"
  "field --backend $backend --resolution 256x256 --quantities b,jacobian,grad,force --out OUT"
  "field --backend $backend --box -0.02,0.02,-0.01,0.01,0.03,0.07 --resolution 32x16x8 --out OUT"
  "demo --backend $backend --out OUT"
  "swarm --backend $backend --duration 2 --out OUT"
  "swarm --backend $backend --scene $root/scenes/bristles_slab.toml --duration 1 --out OUT"
  "basin --backend $backend --resolution 24x16 --duration 4 --out OUT"
  "calibrate --synthetic --views 8 --out OUT"
)
# Steering on the f64 path (GPU ensembles are newer than some revisions compared).
if [ "$backend" = cpu ]; then
  runs+=(
    "steer --backend cpu --scene $root/scenes/steer_fig18_closed_loop.toml --robots 4 --out OUT"
    "steer --backend cpu --scene $root/scenes/steer_fig16_rectangle.toml --robots 2 --out OUT"
    "steer --backend cpu --scene $root/scenes/steer_fig17_rectangle.toml --out OUT"
  )
fi
status=0
for r in "${runs[@]}"; do
  for which in old new; do
    bin=$old; [ $which = new ] && bin=$new
    out="$work/$which"; rm -rf "$out"; mkdir -p "$out"
    # shellcheck disable=SC2086
    "$bin" ${r//OUT/$out/o} > "$out/stdout.txt" 2> "$out/stderr.txt" || { echo "FAIL ($which): $r"; cat "$out/stderr.txt"; status=1; }
  done
  diffs=0
  while IFS= read -r f; do
    rel=${f#"$work/old/"}
    case "$rel" in *manifest.json|*stderr.txt) continue ;; esac
    if ! cmp -s "$f" "$work/new/$rel"; then
      # summary.json files hold timings: compare them without the timing keys.
      if [[ "$rel" == *.json ]] && python3 - "$f" "$work/new/$rel" <<'PY'
import json, sys
def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if 'time' not in k and 'per_second' not in k and k not in ('command', 'wall_s', 'seconds') and not k.endswith('_seconds')}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v
a, b = (strip(json.load(open(p))) for p in sys.argv[1:])
sys.exit(0 if a == b else 1)
PY
      then continue; fi
      # Reports and stdout name the calibration's wall time: compare without that line.
      if [[ "$rel" == *.md || "$rel" == *stdout.txt ]] && cmp -s <(grep -v '^Calibration time:' "$f") <(grep -v '^Calibration time:' "$work/new/$rel")
      then continue; fi
      echo "DIFFERS: $rel  ($r)"; diffs=$((diffs + 1)); status=1
    fi
  done < <(find "$work/old" -type f | sort)
  n=$(find "$work/old" -type f | wc -l)
  echo "$([ $diffs = 0 ] && echo same || echo DIFFERENT): $n files  <- $r"
done
exit $status
