#!/usr/bin/env python3
"""Issue 13's goals, met or not, from committed results: the median over the training seeds of
each metric against its line, per approach, as a markdown table.

    python3 scripts/goals.py --a1 DIR [--a2 DIR] [--a2-baseline JSON] [--a2-stress-baseline JSON]

DIR is a results folder written by scripts/main_job_results.sh (`eval_across_seeds_nominal.json`,
`_current`, `_obstacle_free`, `_stress` and `validation_stats.json`, any of them may be missing:
their goals then read "not measured"). The approach-2 baseline files default to
docs/results/a2_nominal_baseline.json and docs/results/stress/a2_baseline.json (the same episodes,
`bash scripts/results.sh`). "Better than the baseline" counts the seeds better on each of success,
collisions and both RMS errors and is met when every seed is. A missing or unreadable file or key
is one error line naming it, exit code 2.
"""
import argparse
import json
import pathlib
import statistics
import sys


def fail(msg):
    print(f"error: goals.py: {msg}", file=sys.stderr)
    sys.exit(2)


def load(path, required=True):
    p = pathlib.Path(path)
    if not p.exists():
        if required:
            fail(f"{p}: no such file")
        return None
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError) as e:
        fail(f"{p}: not JSON ({e})")


def per_seed(doc, path, key):
    try:
        vals = doc["across_seeds"][key]["per_seed"]
    except (KeyError, TypeError):
        fail(f"{path}: no across_seeds.{key}.per_seed")
    if not isinstance(vals, list) or not vals or not all(is_number(v) for v in vals):
        fail(f"{path}: across_seeds.{key}.per_seed must be a non-empty list of numbers")
    return vals


def is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def fmt(v, unit):
    if unit == "%":
        return f"{100 * v:.1f} %"
    if unit == "min":
        return f"{v:.2f} min"
    return f"{v:.2f} {unit}"


def row(goal, vals, unit, line, below, source):
    """One goal: `vals` per seed, met when the median is ≤ `line` (`below`) or ≥ it."""
    if vals is None:
        return f"| {goal} | {'≤' if below else '≥'} {fmt(line, unit)} | – | not measured | {source} |"
    med = statistics.median(vals)
    met = med <= line if below else med >= line
    seeds = " / ".join(fmt(v, unit) for v in vals)
    return (f"| {goal} | {'≤' if below else '≥'} {fmt(line, unit)} | {seeds} | "
            f"**{fmt(med, unit)}** {'MET' if met else 'NOT MET'} | {source} |")


def condition(d, cond):
    path = d / f"eval_across_seeds_{cond}.json"
    return path, load(path, required=False)


def metric(d, cond, key):
    path, doc = condition(d, cond)
    return None if doc is None else per_seed(doc, path, key)


def minutes_to_95(d):
    path = d / "validation_stats.json"
    doc = load(path, required=False)
    if doc is None:
        return None
    if not isinstance(doc, list) or not doc:
        fail(f"{path}: expected a list of runs")
    out = []
    for run in doc:
        first = run.get("first_95") if isinstance(run, dict) else None
        # A seed that never reached 95 % counts as never (infinitely late).
        if first is not None and not (isinstance(first, dict) and is_number(first.get("minutes"))):
            fail(f"{path}: first_95.minutes must be a number")
        out.append(float("inf") if first is None else float(first["minutes"]))
    return out


# Each approach's metric goals: (label, condition, key, unit, line, lower is better).
GOALS = {
    1: [("success", "nominal", "success_rate", "%", 0.97, False),
        ("collisions", "nominal", "collision_rate", "%", 0.01, True),
        ("formation distance RMS", "nominal", "formation_dist_rmse_m", "m", 1.0, True),
        ("formation angle RMS", "nominal", "formation_angle_rmse_deg", "°", 5.0, True),
        ("obstacle-free distance RMS", "obstacle_free", "formation_dist_rmse_m", "m", 0.5, True),
        ("obstacle-free angle RMS", "obstacle_free", "formation_angle_rmse_deg", "°", 2.0, True),
        ("success with current", "current", "success_rate", "%", 0.95, False),
        ("mean rudder rate", "nominal", "mean_rudder_rate_deg_s", "°/s", 4.0, True)],
    2: [("success", "nominal", "success_rate", "%", 0.95, False),
        ("collisions", "nominal", "collision_rate", "%", 0.02, True),
        ("formation distance RMS", "nominal", "formation_dist_rmse_m", "m", 2.0, True),
        ("formation angle RMS", "nominal", "formation_angle_rmse_deg", "°", 8.0, True),
        ("success with current", "current", "success_rate", "%", 0.93, False)],
}


def metric_rows(d, approach):
    for label, cond, key, unit, line, lower in GOALS[approach]:
        yield row(label, metric(d, cond, key), unit, line, lower, str(d))


def approach1(d):
    yield from metric_rows(d, 1)
    yield row("time to 95 % validation success", minutes_to_95(d), "min", 10.0, True, f"{d}/validation_stats.json")


BETTER = [("success_rate", "success", False), ("collision_rate", "collisions", True),
          ("formation_dist_rmse_m", "distance", True), ("formation_angle_rmse_deg", "angle", True)]


def better_than(d, cond, baseline_path, label):
    base = load(baseline_path)
    path, doc = condition(d, cond)
    if doc is None:
        return f"| better than the baseline, {label} | every seed | – | not measured | {d} |"
    cells, every = [], True
    for key, name, lower in BETTER:
        if not isinstance(base, dict) or not is_number(base.get(key)):
            fail(f"{baseline_path}: {key} must be a number")
        vals = per_seed(doc, path, key)
        n = sum((v < base[key]) if lower else (v > base[key]) for v in vals)
        every &= n == len(vals)
        cells.append(f"{name} {n}/{len(vals)}")
    return (f"| better than the baseline, {label} | every seed | {', '.join(cells)} | "
            f"**{'MET' if every else 'NOT MET'}** | {path.name}, {baseline_path} |")


def approach2(d, base_nominal, base_stress):
    yield from metric_rows(d, 2)
    yield better_than(d, "nominal", base_nominal, "random episodes")
    yield better_than(d, "stress", base_stress, "stress registry")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a1", type=pathlib.Path)
    ap.add_argument("--a2", type=pathlib.Path)
    ap.add_argument("--a2-baseline", default="docs/results/a2_nominal_baseline.json")
    ap.add_argument("--a2-stress-baseline", default="docs/results/stress/a2_baseline.json")
    ap.error = lambda msg: fail(msg)  # one error line, exit code 2, not argparse's usage block
    a = ap.parse_args()
    if a.a1 is None and a.a2 is None:
        fail("name --a1 DIR, --a2 DIR or both")
    for flag, d in (("--a1", a.a1), ("--a2", a.a2)):
        if d is not None and not d.is_dir():
            fail(f"{flag} {d}: not a folder")
    # Every row is read before anything is printed: bad input leaves no half table on stdout.
    rows = ["| goal | line | per seed | median seed | files |", "|---|---|---|---|---|"]
    if a.a1 is not None:
        rows.append("| **approach 1** | | | | |")
        rows.extend(approach1(a.a1))
    if a.a2 is not None:
        rows.append("| **approach 2** | | | | |")
        rows.extend(approach2(a.a2, a.a2_baseline, a.a2_stress_baseline))
    print("\n".join(rows))


if __name__ == "__main__":
    main()
