#!/usr/bin/env python3
"""Compares arms of a screen on their validation curves (validation.csv: 256 episodes of the
validation seed at every checkpoint), at matched steps, without evaluating anything: per arm and
seed the validation success at each of STEPS, the mean over the checkpoints in the second half of
the budget (after STEPS[-1] / 2), and the first step at >= 90 %; across seeds the IQM (a quarter
trimmed at each end, as `trainer eval`) and a 95 % bootstrap interval (10 000 resamples of the
seeds, fixed generator seed). Training is deterministic per seed, so a reference arm may be the
committed validation.csv of earlier runs of the same recipe and seeds. Stdlib only.

    scripts/validation_curves.py --steps 20000,40000,60000 [--json OUT.json] \
        NAME=DIR1,DIR2,DIR3 NAME2=DIR4,DIR5 ...
Each DIR holds a validation.csv (a run directory, or its copy under docs/results/).
"""
import argparse
import csv
import json
import random
from pathlib import Path


def iqm(xs):
    v = sorted(xs)
    cut = len(v) // 4
    mid = v[cut:len(v) - cut]
    return sum(mid) / len(mid)


def across(xs):
    rng = random.Random(0x1A5EED5)
    boots = sorted(iqm([rng.choice(xs) for _ in xs]) for _ in range(10_000))
    return {"iqm": iqm(xs), "ci95": [boots[249], boots[9_749]], "per_seed": xs}


def curve(d: Path):
    rows = list(csv.DictReader(open(d / "validation.csv")))
    return {int(r["step"]): float(r["success_rate"]) for r in rows}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", required=True, help="comma-separated checkpoint steps")
    ap.add_argument("--json", type=Path)
    ap.add_argument("arms", nargs="+", help="NAME=DIR,DIR,...")
    a = ap.parse_args()
    steps = [int(s) for s in a.steps.split(",")]
    last = steps[-1]
    out = {}
    for arm in a.arms:
        name, dirs = arm.split("=", 1)
        curves = [curve(Path(d)) for d in dirs.split(",")]
        missing = [(i, s) for i, c in enumerate(curves) for s in steps if s not in c]
        if missing:
            raise SystemExit(f"{name}: no checkpoint at step {missing[0][1]} in seed {missing[0][0] + 1}")
        res = {"dirs": dirs.split(",")}
        for s in steps:
            res[f"success_at_{s}"] = across([c[s] for c in curves])
        res["mean_success_second_half"] = across(
            [sum(v for k, v in c.items() if last // 2 < k <= last)
             / sum(1 for k in c if last // 2 < k <= last) for c in curves])
        res["first_step_at_90"] = [next((k for k in sorted(c) if k <= last and c[k] >= 0.9), None)
                                   for c in curves]
        out[name] = res
    for name, res in out.items():
        cells = [f"{100 * res[f'success_at_{s}']['iqm']:.1f} %" for s in steps]
        h = res["mean_success_second_half"]
        print(f"{name}: at {a.steps}: {' / '.join(cells)}; second half "
              f"{100 * h['iqm']:.1f} % [{100 * h['ci95'][0]:.1f}, {100 * h['ci95'][1]:.1f}] "
              f"({', '.join(f'{100 * x:.1f}' for x in h['per_seed'])}); "
              f"first >= 90 %: {res['first_step_at_90']}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
