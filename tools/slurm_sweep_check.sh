#!/usr/bin/env bash
# The sharding check of docs/sweeps.md on a real one-node Slurm (tools/slurm_local.sh):
#  1. a 4-task array sweep (each task's shard from SLURM_ARRAY_TASK_ID/COUNT), merged, equals
#     the same sweep run in one process, byte for byte;
#  2. a second array whose task 2 is killed outright (SIGKILL) mid-run: the merge reports the
#     missing designs; task 2 resubmitted alone computes only those; the merge then equals (1).
# Usage: tools/slurm_sweep_check.sh path/to/magswarm   (as root; CI runs it)
set -euo pipefail
BIN=$(realpath "${1:?usage: $0 path/to/magswarm}")
HERE=$(cd "$(dirname "$0")" && pwd)
W=$(mktemp -d /tmp/magswarm-slurm.XXXXXX)
fail() { echo "*** slurm_sweep_check: FAILED: $*" >&2; exit 1; }

"$HERE/slurm_local.sh" start || fail "cannot start Slurm (slurmctld, slurmd, munge): the check did not run"
trap '"$HERE/slurm_local.sh" stop >/dev/null 2>&1 || true' EXIT

# 40 designs with a small basin each (about 0.4 s apiece on the CPU path): the parameters the CLI
# tests sweep (tests/fixtures/designs/spacing_tilt.toml), its objective replaced by the basin's.
{
    sed '/^\[objective\]/,$d' "$HERE/../tests/fixtures/designs/spacing_tilt.toml"
    cat <<'TOML'
[metrics]
basin = { resolution = "6x4", duration = 8.0 }
[objective]
terms = [{ metric = "basin_fraction" }]
TOML
} > "$W/design.toml"
# Around the paper's actuator (the design sets its keys; the embedded default is the optimised one).
SWEEP="$BIN sweep --design $W/design.toml --scene $HERE/../scenes/paper_actuator.toml --samples 40 --backend cpu"

echo "== one process"
$SWEEP --out "$W/one" 2>"$W/one.log" || { cat "$W/one.log"; fail "the one-process sweep failed"; }

wait_job() { while squeue -h -j "$1" 2>/dev/null | grep -q .; do sleep 0.3; done; }

echo "== a 4-task array"
sbatch --wait --array=0-3 -o "$W/array_%a.out" --wrap "$SWEEP --out $W/array" >/dev/null \
    || { cat "$W"/array_*.out; fail "the array job failed"; }
for i in 0 1 2 3; do grep -q "shard $i/4" "$W/array_$i.out" || fail "task $i did not take shard $i/4: $(cat "$W/array_$i.out")"; done
"$BIN" sweep merge "$W/array" --out "$W/merged" || fail "merge of the array failed"
cmp "$W/merged/results.csv" "$W/one/results.csv" || fail "the merged array differs from the one-process sweep"
echo "merged 4 shards = one process ($(($(wc -l < "$W/one/results.csv") - 1)) designs)"

echo "== kill task 2 mid-run, resubmit it"
job=$(sbatch --parsable --array=0-3 -o "$W/kill_%a.out" --wrap "$SWEEP --out $W/again")
d2="$W/again/shard-2-of-4/designs"
n2() { find "$d2" -maxdepth 1 -name '[0-9]*.json' 2>/dev/null | wc -l; }
for _ in $(seq 1 600); do [ "$(n2)" -ge 1 ] && break; sleep 0.1; done
[ "$(n2)" -ge 1 ] || fail "task 2 wrote no design within 60 s"
scancel --signal=KILL "${job}_2"
wait_job "$job"
k=$(n2)
[ "$k" -lt 10 ] || fail "task 2 finished ($k designs) before it was killed"
if "$BIN" sweep merge "$W/again" --out "$W/merged_partial" 2>"$W/partial.log"; then
    fail "merge accepted a sweep with missing designs"
fi
grep -q "of 40 designs are missing" "$W/partial.log" || fail "merge did not report the missing designs: $(cat "$W/partial.log")"
[ ! -e "$W/merged_partial" ] || fail "a failed merge wrote its folder"
echo "killed task 2 after $k of its 10 designs; merge reports: $(cut -c1-80 "$W/partial.log")"
# Resubmitted alone, the task names its shard (SLURM_ARRAY_TASK_COUNT is 1 in a one-task array).
sbatch --wait --array=2 -o "$W/resubmit_%a.out" --wrap "$SWEEP --shard \$SLURM_ARRAY_TASK_ID/4 --out $W/again" >/dev/null \
    || { cat "$W"/resubmit_*.out; fail "the resubmitted task failed"; }
grep -q "$k already done, $((10 - k)) computed" "$W/resubmit_2.out" \
    || fail "the resubmitted task did not compute only the $((10 - k)) missing designs: $(cat "$W/resubmit_2.out")"
"$BIN" sweep merge "$W/again" --out "$W/merged_again" || fail "merge after the resubmission failed"
cmp "$W/merged_again/results.csv" "$W/one/results.csv" || fail "the resumed array differs from the one-process sweep"
echo "resubmitted task 2 computed $((10 - k)) designs, reused $k; merged = one process"
rm -rf "$W"
echo "== slurm_sweep_check passed"
