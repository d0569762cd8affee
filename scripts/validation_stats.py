#!/usr/bin/env python3
"""Reads the validation.csv of one or more runs (train.validate_episodes) and prints, per run:
the wall time and step at which validation success first reached 90 % and 95 %, the best
checkpoint (checkpoints/best), and the stability after convergence: for consecutive checkpoints
from the first one at ≥ 90 % on, the largest and the median |Δ success| in points and the share of
pairs within ±5 points (issue 13, item 5). Stdlib only; one JSON object with --json.

    python3 scripts/validation_stats.py RUN [RUN ...] [--json]
"""
import math, json
import pathlib
import statistics
import sys


def rows(run):
    lines = (pathlib.Path(run) / "validation.csv").read_text().splitlines()
    head = lines[0].split(",")
    return [dict(zip(head, map(float, l.split(",")))) for l in lines[1:] if l]


def after_convergence(success, level=0.90):
    """The index of the first value >= level and the |Δ| in points between consecutive values
    from it on; None if none reaches it."""
    start = next((i for i, x in enumerate(success) if x >= level), None)
    if start is None:
        return None
    return start, [abs(success[i + 1] - success[i]) * 100 for i in range(start, len(success) - 1)]


def pick_best(rows, max_rmse=3.0, success="success_rate", rmse="formation_dist_rmse_m",
              clear_margin=None, by="clear_angle"):
    """The training's rule (train::validate::best_by): the highest success among rows whose
    formation distance RMS is within max_rmse (the earliest on ties), else the lowest RMS. With
    `clear_margin` (the run's `validate_success_margin`, where ties are broken): among the
    qualified rows within that margin of the best success, the lowest angle of `by` —
    "clear_angle" (`clear_angle_rmse_deg`, the clear-water episodes) or "angle"
    (`formation_angle_rmse_deg`, the validation episodes' own; `train.validate_tie_break`) —
    NaN or missing last, the earliest on ties."""
    column = {"clear_angle": "clear_angle_rmse_deg", "angle": "formation_angle_rmse_deg"}[by]
    ok = [r for r in rows if float(r[rmse]) <= max_rmse]
    if not ok:
        return min(rows, key=lambda r: float(r[rmse]))
    top = max(ok, key=lambda r: (float(r[success]), -int(r["step"])))
    if clear_margin is None:
        return top

    def angle(r):
        a = float(r.get(column, "nan"))
        return math.inf if math.isnan(a) else a
    floor = float(top[success]) - clear_margin - 1e-12
    return min((r for r in ok if float(r[success]) >= floor), key=lambda r: (angle(r), int(r["step"])))


def rule_of(run):
    """The selection rule a run trained under, from its config.toml `[train]` (the defaults of
    src/config.rs where a key is absent): the keyword arguments of `pick_best`. Ties are broken
    with `validate_tie_break = "angle"`, or with the default "clear_angle" where the run flew
    clear-water episodes (`validate_clear_episodes` > 0); otherwise success alone decides."""
    import tomllib
    train = tomllib.loads((pathlib.Path(run) / "config.toml").read_text()).get("train", {})
    by = train.get("validate_tie_break", "clear_angle")
    ties = by == "angle" or train.get("validate_clear_episodes", 0) > 0
    return {"max_rmse": float(train.get("validate_max_dist_rmse", 3.0)),
            "clear_margin": float(train.get("validate_success_margin", 0.01)) if ties else None,
            "by": by}


def stats(run):
    r = rows(run)
    out = {"run": str(run), "checkpoints": len(r)}
    for level in (0.90, 0.95):
        hit = next((x for x in r if x["success_rate"] >= level), None)
        out[f"first_{int(level * 100)}"] = None if hit is None else {
            "step": int(hit["step"]), "minutes": round(hit["wall_s"] / 60, 2)}
    best = (pathlib.Path(run) / "checkpoints" / "best")
    if best.exists():
        step = int(best.read_text().strip().removeprefix("step_"))
        b = next(x for x in r if int(x["step"]) == step)
        out["best"] = {"step": step, "minutes": round(b["wall_s"] / 60, 2),
                       "success": b["success_rate"], "dist_rmse_m": b["formation_dist_rmse_m"]}
    conv = after_convergence([x["success_rate"] for x in r])
    if conv is not None and conv[1]:
        start, d = conv
        out["after_90"] = {"pairs": len(d), "max_abs_delta_points": round(max(d), 2),
                           "median_abs_delta_points": round(statistics.median(d), 2),
                           "share_within_5_points": round(sum(x <= 5 for x in d) / len(d), 3),
                           "min_success": min(x["success_rate"] for x in r[start:])}
    return out


def main(argv):
    js = "--json" in argv
    runs = [a for a in argv if a != "--json"]
    if not runs:
        print(__doc__, file=sys.stderr)
        return 2
    res = [stats(r) for r in runs]
    if js:
        print(json.dumps(res, indent=1))
        return 0
    for s in res:
        f90, f95 = s["first_90"], s["first_95"]
        fmt = lambda f: "never" if f is None else f"step {f['step']} ({f['minutes']} min)"
        print(f"{s['run']}: {s['checkpoints']} checkpoints; ≥90 % first at {fmt(f90)}, ≥95 % at {fmt(f95)}")
        if "best" in s:
            b = s["best"]
            print(f"  best: step {b['step']} ({b['minutes']} min): {100 * b['success']:.1f} %, {b['dist_rmse_m']:.2f} m")
        if "after_90" in s:
            a = s["after_90"]
            print(f"  after first ≥90 %: {a['pairs']} consecutive pairs, |Δ| max {a['max_abs_delta_points']} / "
                  f"median {a['median_abs_delta_points']} points, {100 * a['share_within_5_points']:.0f} % within ±5, "
                  f"lowest {100 * a['min_success']:.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
