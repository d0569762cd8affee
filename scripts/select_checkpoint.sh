#!/usr/bin/env bash
# Model selection: evaluates every checkpoint of a run on the validation seed (777, which the
# published numbers never use) and prints one line per checkpoint — success, collisions, formation
# RMS and rudder rate; with --current also the success under current. Pick by the rule in
# docs/RESULTS.md ("Model selection"), then report the pick on the evaluation seed.
#   bash scripts/select_checkpoint.sh RUN_DIR [FROM_STEP] [EPISODES] [--current]
set -euo pipefail
cd "$(dirname "$0")/.."
# Bad input is one error line and exit code 2. SHOAL_TRAINER=BIN: a trainer binary to use (a
# frozen one) instead of this tree's build.
fail() { echo "error: select_checkpoint.sh: $*" >&2; exit 2; }
[ $# -ge 1 ] && [ $# -le 4 ] || fail "usage: select_checkpoint.sh RUN_DIR [FROM_STEP] [EPISODES] [--current]"
RUN=$1
FROM=${2:-0}
N=${3:-500}
CUR=${4:-}
[[ $FROM =~ ^[0-9]+$ ]] || fail "FROM_STEP \`$FROM\` is not a step number"
[[ $N =~ ^[0-9]+$ ]] && [ "$N" -ge 1 ] || fail "EPISODES \`$N\` is not a positive number"
[ -z "$CUR" ] || [ "$CUR" = --current ] || fail "the fourth argument \`$CUR\` is not --current"
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/shoal-target}
if [ -n "${SHOAL_TRAINER:-}" ]; then
  T=$SHOAL_TRAINER
  { [ -f "$T" ] && [ -x "$T" ]; } || fail "SHOAL_TRAINER=$T is not an executable file"
else
  T=$CARGO_TARGET_DIR/release/trainer
  [ -x "$T" ] || cargo build --release --quiet
fi
[ -d "$RUN/checkpoints" ] || fail "$RUN/checkpoints: no such directory"
ls -d "$RUN"/checkpoints/step_* > /dev/null 2>&1 || fail "$RUN/checkpoints: no step_* checkpoints"
field() { python3 -c "import json,sys; m=json.load(sys.stdin); print(' '.join(f'{m[k]:.3f}' if m[k] is not None else '-' for k in sys.argv[1:]))" "$@"; }
echo "step success collisions dist_rmse_m angle_rmse_deg rudder_deg_s${CUR:+ success_with_current}"
for ck in $(ls -d "$RUN"/checkpoints/step_* | awk -F_ '{print $NF, $0}' | sort -n | cut -d" " -f2); do
  step=${ck##*_}
  [ "$step" -ge "$FROM" ] || continue
  line=$("$T" eval --policy "$ck" --episodes "$N" --seed 777 --json |
    field success_rate collision_rate formation_dist_rmse_m formation_angle_rmse_deg mean_rudder_rate_deg_s)
  if [ -n "$CUR" ]; then
    line="$line $("$T" eval --policy "$ck" --episodes "$N" --seed 777 --current --json | field success_rate)"
  fi
  echo "$step $line"
done
