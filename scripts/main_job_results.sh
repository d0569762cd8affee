#!/usr/bin/env bash
# Evidence for the main job's CPU recipe over seeds (issue 13, item 7), from the store of
# `python -m shoal.sweep --spec sweeps/main_cpu_seeds.toml` (default runs/sweeps/main_cpu_seeds):
# copies each seed's small files (config.toml, metrics.csv, validation.csv, eval.json,
# summary.json) and the sweep's trial.json / launches.jsonl into docs/results/NAME/, evaluates
# the seeds together on 1 000 random episodes with and without current and on the paper's
# obstacle-free scenarios (IQM and bootstrap interval across seeds), prints the validation
# statistics and draws validation success against wall time (docs/figures/NAME/).
#   bash scripts/main_job_results.sh [STORE [NAME]]
#   bash scripts/main_job_results.sh --runs NAME RUN...   (run directories of `trainer train`, no sweep)
# NAME (default main_cpu) names the folders docs/results/NAME and docs/figures/NAME, so another
# recipe's sweep gets the same evidence (docs/results/main_cpu: the main job's recipe since
# 2026-12-16; docs/results/main_cpu_standard: the standard-distribution recipe before it).
set -euo pipefail
cd "$(dirname "$0")/.."
# Bad input is one error line and exit code 2, found before anything is copied or written.
fail() { echo "error: main_job_results.sh: $*" >&2; exit 2; }
runs=()
if [ "${1:-}" = --runs ]; then
  [ $# -ge 3 ] || fail "--runs needs a NAME and at least one run directory"
  NAME=$2; shift 2; runs=("$@"); STORE=
else
  STORE=${1:-runs/sweeps/main_cpu_seeds}
  NAME=${2:-main_cpu}
  [ -d "$STORE/trials" ] || fail "$STORE/trials: no sweep store there (or give --runs NAME RUN...)"
fi
case $NAME in ''|*/*|.|..) fail "NAME \`$NAME\` must be a plain folder name" ;; esac
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/shoal-target}
T=${SHOAL_TRAINER:-$CARGO_TARGET_DIR/release/trainer}
{ [ -f "$T" ] && [ -x "$T" ]; } || fail "trainer $T is not an executable file (cargo build --release, or SHOAL_TRAINER=BIN)"
for run in "${runs[@]}"; do
  for f in config.toml checkpoints/best; do
    [ -f "$run/$f" ] || fail "$run/$f: not a run directory of \`trainer train\`"
  done
done
OUT=docs/results/$NAME
FIG=docs/figures/$NAME
mkdir -p "$OUT" "$FIG"
if [ -n "$STORE" ]; then
  trial=$(ls -d "$STORE"/trials/*/ | head -1)
  cp "$trial/trial.json" "$STORE/launches.jsonl" "$OUT/"
  for sd in "$trial"/seed_*; do runs+=("$(ls -d "$sd"/approach* | tail -1)"); done
fi
for run in "${runs[@]}"; do
  seed=$(grep -m1 '^seed' "$run/config.toml" | tr -dc 0-9)
  dst="$OUT/seed_$seed"
  mkdir -p "$dst"
  for f in config.toml metrics.csv validation.csv eval.json summary.json; do
    if [ -f "$run/$f" ]; then cp "$run/$f" "$dst/"; fi   # eval.json: none with eval_episodes = 0
  done
  cat "$run/checkpoints/best" > "$dst/best_checkpoint.txt"
done
pol=(); for r in "${runs[@]}"; do pol+=(--policy "$r"); done
"$T" eval "${pol[@]}" --episodes 1000 --json > "$OUT/eval_across_seeds_nominal.json"
"$T" eval "${pol[@]}" --episodes 1000 --current --set "current.direction_range_deg=[-50.0, 10.0]" --set current.speed_range=[0.0,0.3] --json > "$OUT/eval_across_seeds_current.json"
"$T" eval "${pol[@]}" --scenario obstacle_free --json > "$OUT/eval_across_seeds_obstacle_free.json"
"$T" eval "${pol[@]}" --scenarios scenarios/stress.toml --json > "$OUT/eval_across_seeds_stress.json"
"$T" eval "${pol[@]}" --episodes 1000 > "$OUT/eval_across_seeds_nominal.txt"
python3 scripts/validation_stats.py "${runs[@]}" | tee "$OUT/validation_stats.txt"
python3 scripts/validation_stats.py "${runs[@]}" --json > "$OUT/validation_stats.json"
"$T" plot "${runs[@]/#/--run=}" --out "$FIG" > /dev/null
find "$FIG" -name 'training_*' -delete
ls "$FIG"
