#!/usr/bin/env python3
"""Each actor picked by its own validation (issue 13, item 2): from the offline rows of
scripts/actor_choice_offline.py, the best checkpoint per run and actor under the training's rule
(highest success among checkpoints with formation distance RMS <= 3 m, else the lowest RMS), then both sets evaluated
across seeds on 1 000 episodes of the evaluation seed with `trainer eval --policy ... --json`.

    scripts/actor_choice_select.py docs/results/actor_choice/rows.csv OUT_DIR RUN_DIR...
"""
import csv, json, os, sys, tempfile
from pathlib import Path

from actor_choice_offline import actor_copy
from matched_budget import evaluate
from validation_stats import pick_best

rows_csv, out_dir, runs = Path(sys.argv[1]), Path(sys.argv[2]), [Path(r) for r in sys.argv[3:]]
trainer = os.environ.get("TRAINER", "target/release/trainer")
rows = list(csv.DictReader(open(rows_csv)))
out_dir.mkdir(parents=True, exist_ok=True)
picked = {}
with tempfile.TemporaryDirectory() as t:
    for actor in ("online", "target"):
        pols = []
        for run in runs:
            mine = [r for r in rows if r["run"] == run.name and r["actor"] == actor]
            best = pick_best(mine, success="success", rmse="dist_rmse")
            picked.setdefault(actor, {})[run.name] = int(best["step"])
            ck = actor_copy(run, run / "checkpoints" / f"step_{best['step']}", actor, Path(t))
            pols += ["--policy", str(ck)]
        for cond, j in evaluate(trainer, pols, out_dir, actor).items():
            a = j["across_seeds"]
            print(actor, cond, "success IQM %.3f %s per seed %s" % (
                a["success_rate"]["iqm"], a["success_rate"]["ci95"], a["success_rate"]["per_seed"]))
(out_dir / "picked.json").write_text(json.dumps(picked, indent=1))
print(json.dumps(picked))
