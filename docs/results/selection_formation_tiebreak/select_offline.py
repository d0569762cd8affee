"""Offline replay of checkpoint selection on validation.csv files (docs/results seed folders or run
directories). `cur` is the trainer's rule (`scripts/validation_stats.py: pick_best`, at the
approach-2 recipe's `train.validate_max_dist_rmse` of 6 m); the `*-comb` rules take, of the
checkpoints that qualify there, those within a tolerance of the best validation success and pick
the lowest dist / 2 m + angle / 8 deg.

    python3 docs/results/selection_formation_tiebreak/select_offline.py DIR...
"""
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[3] / "scripts"))
from validation_stats import pick_best, rows  # noqa: E402

MAX_DIST = 6.0
RULES = [("tie-comb", 0.0), ("1ep-comb", 1 / 256 + 1e-9), ("1pt-comb", 0.01), ("2pt-comb", 0.02)]


def comb(r):
    return r["formation_dist_rmse_m"] / 2.0 + r["formation_angle_rmse_deg"] / 8.0


def pick_within(rs, tol):
    ok = [r for r in rs if r["formation_dist_rmse_m"] <= MAX_DIST]
    best = max(r["success_rate"] for r in ok)
    return min((r for r in ok if r["success_rate"] >= best - tol - 1e-12), key=comb)


def show(name, r):
    return (f"{name}:{int(r['step'])}({r['success_rate'] * 100:.1f},"
            f"{r['formation_dist_rmse_m']:.2f},{r['formation_angle_rmse_deg']:.2f})")


for d in sys.argv[1:]:
    rs = rows(d)
    out = [pathlib.Path(d).name, show("cur", pick_best(rs, MAX_DIST))]
    out += [show(name, pick_within(rs, tol)) for name, tol in RULES]
    print(" ".join(out))
