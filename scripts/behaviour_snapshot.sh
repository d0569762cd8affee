#!/usr/bin/env bash
# Records what the reorganisation (issue 12) must not change, with one `trainer` binary, so two
# binaries (before / after) can be compared byte for byte:
#   bash scripts/behaviour_snapshot.sh BINARY OUT_DIR        # record
#   bash scripts/behaviour_snapshot.sh --compare DIR_A DIR_B # diff (exit 1 on any difference)
# Recorded: `eval --episodes 1000 --json` of both shipped policies and of the baseline, a scenario
# group with its figures (PNG, SVG, trace CSV), two tables, a small training (`metrics.csv` without the
# wall-clock SPS column, `eval.json`, the training figure), `simulate` on a fixed schedule, and
# `rollout` (without its throughput line).
set -euo pipefail
if [ "${1:-}" = "--compare" ]; then
  a=$2; b=$3
  if diff -r "$a" "$b" > /dev/null; then
    echo "identical: $(find "$a" -type f | wc -l) files"
  else
    diff -rq "$a" "$b" || true
    exit 1
  fi
  exit 0
fi
T=$(realpath "$1"); OUT=$2
cd "$(dirname "$0")/.."
rm -rf "$OUT"; mkdir -p "$OUT"
for a in 1 2; do
  "$T" eval --approach "$a" --episodes 1000 --json > "$OUT/eval_a$a.json"
done
"$T" eval --baseline --episodes 1000 --json > "$OUT/eval_baseline.json"
"$T" eval --approach 1 --scenario fig11 --plots "$OUT/fig11" --json > "$OUT/fig11.json"
"$T" eval --approach 2 --scenario fig15 > "$OUT/fig15_table.txt"
"$T" eval --baseline --episodes 200 --current > "$OUT/baseline_current_table.txt"

runs=$(mktemp -d)
"$T" train --device cpu --config scripts/snapshot_train.toml --envs 16 --steps 400 --seed 5 --out "$runs" > /dev/null 2>&1
run=$(ls -d "$runs"/*/)
# Drop the wall-clock column (charts/SPS, the second).
cut -d, -f1,3- "$run/metrics.csv" > "$OUT/train_metrics.csv"
cp "$run/eval.json" "$OUT/train_eval.json"
# The figure's title names the run directory: plot from a fixed name.
fixed=$(dirname "$runs")/shoal-snapshot-run
rm -rf "$fixed"; mkdir -p "$fixed"; cp "$run/metrics.csv" "$fixed/"
"$T" plot --run "$fixed" --out "$OUT/train_plot" > /dev/null
rm -rf "$runs" "$fixed"
printf 't_end,x_prop,rudder_deg\n20,13,0\n40,6,12\n60,9,-15\n' > "$OUT/schedule.csv"
"$T" simulate --actions "$OUT/schedule.csv" --current 0.2,45 > "$OUT/simulate.csv"
"$T" rollout --envs 256 --steps 200 --seed 3 | grep -v '^throughput' > "$OUT/rollout.txt"
echo "recorded $(find "$OUT" -type f | wc -l) files in $OUT"
