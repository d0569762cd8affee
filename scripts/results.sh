#!/usr/bin/env bash
# Regenerates the evaluation tables and figures of docs/RESULTS.md from the shipped policies:
# learned vs baseline, both approaches, nominal / current / delay + navigation error, over N random
# episodes each (default 1000), plus the paper's scenario registry with figures and the stress
# registry (scenarios/stress.toml).
#   [SHOAL_TRAINER=BIN] bash scripts/results.sh [EPISODES]
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-1000}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/shoal-target}
# SHOAL_TRAINER: a trainer binary to use instead of building this tree (a frozen one, as
# scripts/main_job_results.sh takes it).
if [ -n "${SHOAL_TRAINER:-}" ]; then
  T=$SHOAL_TRAINER
  { [ -f "$T" ] && [ -x "$T" ]; } || { echo "error: results.sh: SHOAL_TRAINER=$T is not an executable file" >&2; exit 2; }
else
  cargo build --release --quiet
  T=$CARGO_TARGET_DIR/release/trainer
fi
OUT=docs/results
mkdir -p "$OUT" docs/figures
for a in 1 2; do
  for cond in nominal current delay_nav; do
    case $cond in
      nominal) flags=() ;;
      current) flags=(--current) ;;
      delay_nav) flags=(--delay --nav-error) ;;
    esac
    for ctl in learned baseline; do
      sel=(--approach "$a"); [ "$ctl" = baseline ] && sel+=(--baseline)
      start=$(date +%s.%N)
      "$T" eval "${sel[@]}" --episodes "$N" "${flags[@]}" --json > "$OUT/a${a}_${cond}_${ctl}.json"
      echo "approach $a $cond $ctl: $(python3 -c "print(round($(date +%s.%N)-$start,1))") s"
    done
  done
  for ctl in learned baseline; do
    sel=(--approach "$a"); [ "$ctl" = baseline ] && sel+=(--baseline)
    "$T" eval "${sel[@]}" --scenario all --json > "$OUT/a${a}_scenarios_${ctl}.json"
    # The stress registry (scenarios/stress.toml): situations training never poses.
    mkdir -p "$OUT/stress"
    "$T" eval "${sel[@]}" --scenarios scenarios/stress.toml --json > "$OUT/stress/a${a}_${ctl}.json"
  done
done
# Figures (kept small: trajectories of the learned policies, states for one scenario each, the
# baseline on Fig 11's scenarios for comparison).
F=docs/figures
# Only the folders this script writes (docs/figures/main_cpu* come from main_job_results.sh).
rm -rf "$F"/approach1 "$F"/approach2 "$F"/baseline "$F"/stress && mkdir -p "$F"
for g in fig9 fig10 fig11 fig17 fig19 five_vehicles; do
  "$T" eval --approach 1 --scenario $g --plots "$F/approach1" > /dev/null
done
"$T" eval --approach 2 --scenario fig15 --plots "$F/approach2" > /dev/null
"$T" eval --approach 1 --baseline --scenario fig11 --plots "$F/baseline" > /dev/null
"$T" eval --approach 1 --scenarios scenarios/stress.toml --plots "$F/stress" > /dev/null
find "$F/stress" -type f ! -name 'wall_narrow_gap_learned_trajectory.png' ! -name 'dense_field_learned_trajectory.png' -delete
find "$F" -name '*_trace.csv' -delete
find "$F" -name '*_states.*' ! -name 'obstacles_1_*' ! -name 'approach2_1_*' -delete
"$T" plot --run policies/approach1 --out "$F/approach1" > /dev/null
"$T" plot --run policies/approach2 --out "$F/approach2" > /dev/null
du -sh "$F"
python3 scripts/results_table.py "$OUT"
python3 scripts/stress_table.py "$OUT/stress"
