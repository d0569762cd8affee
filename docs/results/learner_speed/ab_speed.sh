#!/usr/bin/env bash
# A/B of trainer binaries: resume a run's checkpoint STEP for N steps with each binary, alternating, R rounds.
# ab_speed.sh RUN_DIR STEP N ROUNDS OUT LABEL=BIN...
set -u
run=$1; step=$2; n=$3; rounds=$4; out=$5; shift 5
for r in $(seq 1 $rounds); do for lb in "$@"; do
  label=${lb%%=*}; bin=${lb#*=}
  d=/var/tmp/ab/${label}_$r; rm -rf $d; mkdir -p $d/checkpoints
  cp $run/config.toml $d/; cp -r $run/checkpoints/step_$step $d/checkpoints/
  printf step_$step > $d/checkpoints/latest
  cp $run/metrics.csv $run/validation.csv $d/ 2>/dev/null
  $bin train --resume $d --steps $((step+n)) --set train.validate_episodes=0 --set train.eval_episodes=0 > $d.out 2>&1
  echo "$label round $r: $(grep '^trained' $d.out)" >> $out
done; done
