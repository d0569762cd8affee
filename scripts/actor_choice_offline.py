#!/usr/bin/env python3
"""Offline experiment (issue 13, item 2/5): the online actor against TD3's Polyak-averaged target
actor (`actor_target.bpk`, tau per actor update; `train.eval_actor`) at every checkpoint of finished runs, on the same
validation episodes. No training: each checkpoint already stores both actors.

    scripts/actor_choice_offline.py --out docs/results/actor_choice/rows.csv RUN_DIR...

Writes one row per (run, step, actor) with success, collision and formation RMS errors, and prints
a summary: mean success after convergence and the share of consecutive checkpoint pairs within
+-5 points (the stability measure of scripts/validation_stats.py).
"""
import argparse, csv, json, os, re, subprocess, sys, tempfile
from pathlib import Path

from validation_stats import after_convergence

ROLES = ("leader", "left", "right")


def actor_copy(run: Path, ck: Path, actor: str, tmp: Path) -> Path:
    """A copy of checkpoint `ck` (symlinks) whose run config names `actor` as `train.eval_actor`."""
    dst_run = tmp / actor / run.name
    (dst_run / "checkpoints").mkdir(parents=True, exist_ok=True)
    cfg = dst_run / "config.toml"
    if not cfg.exists():
        text = (run / "config.toml").read_text()
        text = re.sub(r"(?m)^eval_actor = .*\n", "", text)
        assert "\n[train]\n" in text, f"{run}/config.toml has no [train] table"
        cfg.write_text(text.replace("\n[train]\n", f'\n[train]\neval_actor = "{actor}"\n', 1))
    dst = dst_run / "checkpoints" / ck.name
    if not dst.exists():
        os.symlink(ck.resolve(), dst)
    return dst


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--episodes", type=int, default=512)
    ap.add_argument("--seed", type=int, default=4242)
    ap.add_argument("--trainer", default=os.environ.get("TRAINER", "target/release/trainer"))
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        for run in a.runs:
            cks = sorted((run / "checkpoints").glob("step_*"), key=lambda p: int(p.name[5:]))
            for ck in cks:
                for actor in ("online", "target"):
                    path = actor_copy(run, ck, actor, tmp)
                    out = subprocess.run(
                        [a.trainer, "eval", "--policy", str(path), "--episodes", str(a.episodes),
                         "--seed", str(a.seed), "--json"],
                        check=True, capture_output=True, text=True).stdout
                    j = json.loads(out)
                    rows.append(dict(run=run.name, seed=int(run.name.split("__")[1]),
                                     step=int(ck.name[5:]), actor=actor,
                                     success=j["success_rate"], collisions=j["collision_rate"],
                                     dist_rmse=j["formation_dist_rmse_m"],
                                     angle_rmse=j["formation_angle_rmse_deg"],
                                     rudder_rate=j["mean_rudder_rate_deg_s"]))
                print(run.name, ck.name, [r["success"] for r in rows[-2:]], file=sys.stderr, flush=True)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    with open(a.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    summarize(rows)


def summarize(rows):
    for actor in ("online", "target"):
        for run in sorted({r["run"] for r in rows}):
            s = [r for r in rows if r["run"] == run and r["actor"] == actor]
            conv = after_convergence([r["success"] for r in s])
            if conv is None:
                print(f"{actor:6} {run}: never >= 90 %")
                continue
            first, d = conv
            tail = s[first:]
            within = sum(x <= 5 for x in d)
            mean = sum(r["success"] for r in tail) / len(tail)
            worst = max(d) / 100 if d else 0
            print(f"{actor:6} {run}: from step {tail[0]['step']}: mean success {mean:.3f}, "
                  f"{within}/{len(d)} pairs within 5 points, largest swing {worst:.3f}")


if __name__ == "__main__":
    main()
