#!/usr/bin/env python3
"""Each actor picked by its own validation (issue 13, item 2): from the offline rows of
scripts/actor_choice_offline.py, the best checkpoint per run and actor under the training's rule
(highest success among checkpoints with formation distance RMS <= 3 m), then both sets evaluated
across seeds on 1 000 episodes of the evaluation seed with `trainer eval --policy ... --json`.

    scripts/actor_choice_select.py docs/results/actor_choice/rows.csv OUT_DIR RUN_DIR...
"""
import csv, json, os, re, subprocess, sys, tempfile
from pathlib import Path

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
            ok = [r for r in mine if float(r["dist_rmse"]) <= 3.0] or mine
            best = max(ok, key=lambda r: (float(r["success"]), -int(r["step"])))
            picked.setdefault(actor, {})[run.name] = int(best["step"])
            dst = Path(t) / actor / run.name
            (dst / "checkpoints").mkdir(parents=True)
            text = re.sub(r"(?m)^eval_actor = .*\n", "", (run / "config.toml").read_text())
            (dst / "config.toml").write_text(
                text.replace("\n[train]\n", f'\n[train]\neval_actor = "{actor}"\n', 1))
            ck = dst / "checkpoints" / f"step_{best['step']}"
            os.symlink((run / "checkpoints" / ck.name).resolve(), ck)
            pols += ["--policy", str(ck)]
        for cond, extra in (("nominal", []), ("current", ["--current"])):
            out = subprocess.run([trainer, "eval", *pols, "--episodes", "1000", *extra, "--json"],
                                 check=True, capture_output=True, text=True).stdout
            (out_dir / f"eval_{actor}_{cond}.json").write_text(out)
            a = json.loads(out)["across_seeds"]
            print(actor, cond, "success IQM %.3f %s per seed %s" % (
                a["success_rate"]["iqm"], a["success_rate"]["ci95"], a["success_rate"]["per_seed"]))
(out_dir / "picked.json").write_text(json.dumps(picked, indent=1))
print(json.dumps(picked))
