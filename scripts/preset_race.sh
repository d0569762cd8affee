#!/usr/bin/env bash
# Which learner preset reaches a given training success rate sooner in wall-clock time (issue 4)?
# Trains the same task (configs/cpu_quick.toml's: approach 1, 6 obstacles, extended observation,
# desired speed 2 m/s) twice for MINUTES each, one after the other on the same machine:
#   paper     — 32 envs, batch 256, 2 updates per step, one OU scale (cpu_quick's learner)
#   parallel  — PARALLEL_ENVS envs, batch 4096, 2 updates per step, OU scales 0.05–0.4 across
#               the environments, learning rates 3e-4 (configs/parallel.toml's learner)
# then prints, per preset, the wall time at which the training success rate (metrics.csv,
# `charts/success_rate`, pooled over the last >= 200 ended episodes) first reached 10 / 25 / 50 %,
# and the final deterministic evaluation.
#   bash scripts/preset_race.sh [MINUTES=10] [DEVICE=cpu] [PARALLEL_ENVS=1024]
set -euo pipefail
cd "$(dirname "$0")/.."
MIN=${1:-10}
DEV=${2:-cpu}
PENVS=${3:-1024}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/shoal-target}
T=${TRAINER:-$CARGO_TARGET_DIR/release/trainer}
[ -x "$T" ] || { cargo build --release --quiet; }
W=${OUT:-$(mktemp -d)}/preset_race
mkdir -p "$W"
common='observation = "extended"
[env]
desired_speed = 2.0
randomize_start = true'
cat > "$W/paper.toml" <<TOML
envs = 32
$common
[train]
learning_starts = 5000
updates_per_step = 2
log_every = 200
checkpoint_every = 1000000
eval_episodes = 256
replay_size = 500000
ou_sigma = 0.2
ou_sigma_max = 0.2
[train.td3]
hidden = [128, 128]
critic_lr = 0.001
batch_size = 256
gamma = 0.97
TOML
cat > "$W/parallel.toml" <<TOML
envs = $PENVS
$common
[train]
learning_starts = 20000
updates_per_step = 2
log_every = 20
checkpoint_every = 1000000
eval_episodes = 256
replay_size = 1000000
ou_sigma = 0.05
ou_sigma_max = 0.4
[train.td3]
hidden = [128, 128]
critic_lr = 0.0003
actor_lr = 0.0003
batch_size = 4096
gamma = 0.97
TOML
for p in paper parallel; do
  "$T" train --config "$W/$p.toml" --device "$DEV" --minutes "$MIN" --out "$W/runs_$p" 2> "$W/$p.log" || { tail -5 "$W/$p.log"; exit 1; }
done
python3 - "$W" <<'PY'
import csv, glob, json, sys
w = sys.argv[1]
print("| preset | envs | batch | batched steps | transitions per agent | time to 10 % | to 25 % | to 50 % | final eval success (256 eps) |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
for p in ("paper", "parallel"):
    run = glob.glob(f"{w}/runs_{p}/*")[0]
    cfg = open(f"{w}/{p}.toml").read()
    envs = int(cfg.split("envs = ")[1].split()[0]); batch = int(cfg.split("batch_size = ")[1].split()[0])
    rows = list(csv.DictReader(open(f"{run}/metrics.csv")))
    wall, prev, reach, window = 0.0, 0.0, {}, []
    for r in rows:
        step, sps = float(r["step"]), float(r["charts/SPS"])
        if step > prev and sps > 0:
            wall += (step - prev) * envs / sps
        prev = step
        n = float(r["charts/episodes"] or 0)
        if n > 0:
            window.append((n, n * float(r["charts/success_rate"])))
        while len(window) > 1 and sum(e for e, _ in window[1:]) >= 200:
            window.pop(0)
        eps = sum(e for e, _ in window)
        if eps < 200:
            continue
        s = sum(k for _, k in window) / eps
        for t in (0.10, 0.25, 0.50):
            if s >= t and t not in reach:
                reach[t] = wall
    ev = json.load(open(f"{run}/eval.json"))
    fmt = lambda t: f"{reach[t] / 60:.1f} min" if t in reach else "not reached"
    steps = int(prev)
    print(f"| {p} | {envs} | {batch} | {steps} | {steps * envs} | {fmt(0.10)} | {fmt(0.25)} | {fmt(0.50)} | {100 * ev['success_rate']:.1f} % |")
PY
