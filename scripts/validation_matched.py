#!/usr/bin/env python3
"""Validation of two recipes at matched steps (issue 13, screens): for each seed, the mean success,
collisions, formation distance and angle RMS over the validations (256 episodes each) both runs
made in each window of steps, and the checkpoint each run kept. Folders hold seed_S/validation.csv
(the layout of docs/results/NAME/); LABELS="a,b" names the two columns.

    LABELS="base,new" python3 scripts/validation_matched.py BASE_DIR NEW_DIR SEED...
"""
import os
LA, LB = os.environ.get("LABELS", "without,parent_rate").split(",")
import csv, sys
base, new, seeds = sys.argv[1], sys.argv[2], sys.argv[3:]
def load(d, s):
    with open(f"{d}/seed_{s}/validation.csv") as f:
        return {int(r["step"]): r for r in csv.DictReader(f)}
cols = [("success_rate", 100, "%"), ("collision_rate", 100, "%"), ("formation_dist_rmse_m", 1, "m"), ("formation_angle_rmse_deg", 1, "deg")]
windows = [(10000, 27500), (30000, 47500), (50000, 67500), (70000, 87500), (90000, 107500), (110000, 120000)]
for s in seeds:
    b, n = load(base, s), load(new, s)
    common = sorted(set(b) & set(n))
    print(f"seed {s}: {len(common)} matched validations, last step {common[-1] if common else '-'}")
    for lo, hi in windows:
        st = [k for k in common if lo <= k <= hi]
        if not st: continue
        def mean(rows, c, k): return sum(float(rows[x][c]) for x in st) / len(st) * k
        bs = " / ".join(f"{mean(b, c, k):.2f}" for c, k, _ in cols)
        ns = " / ".join(f"{mean(n, c, k):.2f}" for c, k, _ in cols)
        print(f"  steps {lo:>6}-{hi:<6} ({len(st):2d})  {LA}: {bs}   {LB}: {ns}")
    for name, d in ((LA, b), (LB, n)):
        best = [d[k] for k in sorted(d) if d[k]["best"] == "1"][-1]   # the checkpoint the run keeps
        print(f"  kept checkpoint {name}: step {best['step']} {float(best['success_rate'])*100:.1f} % success, {float(best['collision_rate'])*100:.1f} % collisions, {float(best['formation_dist_rmse_m']):.2f} m, {float(best['formation_angle_rmse_deg']):.2f} deg")
print("columns: success % / collisions % / distance RMS m / angle RMS deg, mean over the window's matched validations (256 episodes each)")
