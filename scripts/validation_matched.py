#!/usr/bin/env python3
"""Validation of two recipes at matched steps (issue 13, screens): for each seed, the mean success,
collisions, formation distance and angle RMS over the validations (256 episodes each) both runs
made in each window of steps, and the checkpoint each run kept. Folders hold seed_S/validation.csv
(the layout of docs/results/NAME/); LABELS="a,b" names the two columns.

    LABELS="base,new" python3 scripts/validation_matched.py BASE_DIR NEW_DIR SEED...
"""
import csv, os, sys


def fail(msg):
    """Bad input: one line naming the file or argument, exit code 2."""
    print(f"error: validation_matched.py: {msg}", file=sys.stderr)
    sys.exit(2)


labels = os.environ.get("LABELS", "base,new").split(",")
if len(labels) != 2:
    fail(f"LABELS=`{os.environ.get('LABELS')}` must name two columns, `a,b`")
LA, LB = labels
if len(sys.argv) < 4:
    fail("usage: validation_matched.py BASE_DIR NEW_DIR SEED...")
base, new, seeds = sys.argv[1], sys.argv[2], sys.argv[3:]
NEED = ("step", "best", "success_rate", "collision_rate", "formation_dist_rmse_m", "formation_angle_rmse_deg")


KEPT = {}


def load(d, s):
    """seed_S/validation.csv of folder d, by step; checked whole, so bad input stops before output."""
    path = f"{d}/seed_{s}/validation.csv"
    try:
        with open(path) as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        fail(f"{path}: {e.strerror}")
    if not rows:
        fail(f"{path}: no validation rows")
    for c in NEED:
        if c not in rows[0]:
            fail(f"{path}: no column `{c}`")
    for i, r in enumerate(rows, start=2):
        for c in NEED:
            try:
                float(r[c])
            except (TypeError, ValueError):
                fail(f"{path}: line {i}, `{c}` = `{r[c]}` is not a number")
    if not any(r["best"] == "1" for r in rows):
        fail(f"{path}: no checkpoint marked best")
    by_step = {int(float(r["step"])): r for r in rows}
    # The checkpoint the run keeps: seed_S/best_checkpoint.txt (the run's checkpoints/best) where
    # it was copied, since the clear-water tie rule can return the pointer to an earlier row;
    # else the last row marked best.
    kept = max(k for k, r in by_step.items() if r["best"] == "1")
    bc = f"{d}/seed_{s}/best_checkpoint.txt"
    if os.path.exists(bc):
        text = open(bc).read().strip()
        if not text.startswith("step_") or not text[5:].isdigit() or int(text[5:]) not in by_step:
            fail(f"{bc}: `{text}` is not `step_<a validated step>`")
        kept = int(text[5:])
    KEPT[(d, s)] = kept
    return by_step


cols = [("success_rate", 100, "%"), ("collision_rate", 100, "%"), ("formation_dist_rmse_m", 1, "m"), ("formation_angle_rmse_deg", 1, "deg")]
windows = [(10000, 27500), (30000, 47500), (50000, 67500), (70000, 87500), (90000, 107500), (110000, 120000)]
data = {s: (load(base, s), load(new, s)) for s in seeds}
for s in seeds:
    b, n = data[s]
    common = sorted(set(b) & set(n))
    print(f"seed {s}: {len(common)} matched validations, last step {common[-1] if common else '-'}")
    for lo, hi in windows:
        st = [k for k in common if lo <= k <= hi]
        if not st: continue
        def mean(rows, c, k): return sum(float(rows[x][c]) for x in st) / len(st) * k
        bs = " / ".join(f"{mean(b, c, k):.2f}" for c, k, _ in cols)
        ns = " / ".join(f"{mean(n, c, k):.2f}" for c, k, _ in cols)
        print(f"  steps {lo:>6}-{hi:<6} ({len(st):2d})  {LA}: {bs}   {LB}: {ns}")
    for name, d, folder in ((LA, b, base), (LB, n, new)):
        best = d[KEPT[(folder, s)]]   # the checkpoint the run keeps
        print(f"  kept checkpoint {name}: step {best['step']} {float(best['success_rate'])*100:.1f} % success, {float(best['collision_rate'])*100:.1f} % collisions, {float(best['formation_dist_rmse_m']):.2f} m, {float(best['formation_angle_rmse_deg']):.2f} deg")
print("columns: success % / collisions % / distance RMS m / angle RMS deg, mean over the window's matched validations (256 episodes each)")
