#!/usr/bin/env python3
"""Markdown table of the stress registry (scenarios/stress.toml): per scenario, success and
formation RMS of the learned policy and the baseline, for both approaches, from the JSON files
of `trainer eval --scenarios scenarios/stress.toml --json` in docs/results/stress/.

    python3 scripts/stress_table.py [DIR]
"""
import json
import pathlib
import sys

d = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "docs/results/stress")
runs = {(a, k): json.loads((d / f"a{a}_{k}.json").read_text()) for a in (1, 2) for k in ("learned", "baseline")}
names = list(runs[(1, "learned")]["scenarios"])
print("| scenario | episodes | A1 learned | A1 baseline | A2 learned | A2 baseline |")
print("|---|---:|---|---|---|---|")


def cell(m):
    s, d_, a = m["success_rate"], m["formation_dist_rmse_m"], m["formation_angle_rmse_deg"]
    rms = "–" if d_ is None or a is None else f"{d_:.1f} m, {a:.0f}°"  # no episode lasted 60 s
    return f"{100 * s:.0f} % · {rms}"


for n in names:
    eps = runs[(1, "learned")]["scenarios"][n]["episodes"]
    print(f"| {n} | {eps} | " + " | ".join(cell(runs[(a, k)]["scenarios"][n]) for a in (1, 2) for k in ("learned", "baseline")) + " |")
print("| **pooled** | " + str(runs[(1, "learned")]["episodes"]) + " | " +
      " | ".join(cell(runs[(a, k)]) for a in (1, 2) for k in ("learned", "baseline")) + " |")
