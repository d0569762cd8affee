#!/usr/bin/env python3
"""Compares runs at a matched step budget (issue 13, screens): for each run, the best checkpoint
up to STEP by its own validation.csv under the rule it trained with (validation_stats.rule_of:
the highest success among checkpoints with formation distance RMS within the line, else the
lowest RMS, and the run's tie-break), then `trainer eval` of those
checkpoints across seeds on the same 1 000 evaluation episodes, with and without current, and the
mean validation success over the checkpoints in the second half of the budget.

    scripts/matched_budget.py --step 120000 --out DIR A=RUN1,RUN2 B=RUN3,RUN4
"""
import argparse, csv, json, os, subprocess
from pathlib import Path

from validation_stats import pick_best, rule_of


def best_upto(run: Path, step: int):
    rows = [r for r in csv.DictReader(open(run / "validation.csv")) if int(r["step"]) <= step]
    best = pick_best(rows, **rule_of(run))
    late = [float(r["success_rate"]) for r in rows if int(r["step"]) > step // 2]
    return int(best["step"]), float(best["success_rate"]), sum(late) / max(len(late), 1)


def evaluate(trainer, pols, out_dir: Path, name: str):
    """`trainer eval` of the policies across seeds on 1 000 evaluation episodes, without and with
    current; writes eval_NAME_{nominal,current}.json and returns the two parsed objects."""
    res = {}
    for cond, extra in (("nominal", []), ("current", ["--current"])):
        out = subprocess.run([trainer, "eval", *pols, "--episodes", "1000", *extra, "--json"],
                             check=True, capture_output=True, text=True).stdout
        (out_dir / f"eval_{name}_{cond}.json").write_text(out)
        res[cond] = json.loads(out)
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--step", type=int, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--trainer", default=os.environ.get("TRAINER", "target/release/trainer"))
    ap.add_argument("groups", nargs="+", help="NAME=RUN,RUN,...")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    summary = {}
    for g in a.groups:
        name, runs = g.split("=", 1)
        runs = [Path(r) for r in runs.split(",")]
        picks = [best_upto(r, a.step) for r in runs]
        pols = []
        for r, (s, _, _) in zip(runs, picks):
            pols += ["--policy", str(r / "checkpoints" / f"step_{s}")]
        res = {"runs": [str(r) for r in runs], "picked_step": [p[0] for p in picks],
               "picked_validation_success": [p[1] for p in picks],
               "mean_validation_success_second_half": [p[2] for p in picks]}
        for cond, j in evaluate(a.trainer, pols, a.out, name).items():
            acc = j["across_seeds"] if "across_seeds" in j else None
            if acc:
                res[cond] = {k: acc[k] for k in ("success_rate", "collision_rate",
                                                 "formation_dist_rmse_m", "formation_angle_rmse_deg")}
            else:
                res[cond] = {k: {"per_seed": [j[k]]} for k in ("success_rate", "collision_rate",
                                                                "formation_dist_rmse_m", "formation_angle_rmse_deg")}
        summary[name] = res
        print(name, json.dumps({k: v for k, v in res.items() if k != "runs"}), flush=True)
    (a.out / "summary.json").write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
