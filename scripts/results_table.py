"""Markdown tables from the JSON files scripts/results.sh writes (stdlib only)."""
import json
import re
import pathlib
import sys

out = pathlib.Path(sys.argv[1])
# Scenario rows in the registry's order.
registry = pathlib.Path(__file__).resolve().parent.parent / "scenarios" / "paper.toml"
order = re.findall(r'^name = "([^"]+)"', registry.read_text(), re.M)


def pct(m, k):
    lo, hi = m[k + "_ci95"]
    return f"{100 * m[k]:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]"


def num(m, k, d=2):
    v = m[k]
    return "—" if v is None else f"{v:.{d}f}"


for a in (1, 2):
    print(f"\n#### Approach {a}, random episodes\n")
    print("| condition | controller | episodes | success % [95 % CI] | collisions % | obstacle % | AUV % | time-outs % | formation RMS m | formation RMS ° | time to target s | path m | effort | rudder °/s |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for cond in ("nominal", "current", "delay_nav"):
        for ctl in ("learned", "baseline"):
            f = out / f"a{a}_{cond}_{ctl}.json"
            if not f.exists():
                continue
            m = json.loads(f.read_text())
            print(f"| {cond.replace('_', ' + ')} | {ctl} | {m['episodes']} | {pct(m, 'success_rate')} | {100 * m['collision_rate']:.1f} | "
                  f"{100 * m['obstacle_collision_rate']:.1f} | {100 * m['auv_collision_rate']:.1f} | {100 * m['timeout_rate']:.1f} | "
                  f"{num(m, 'formation_dist_rmse_m')} | {num(m, 'formation_angle_rmse_deg', 1)} | {num(m, 'mean_time_to_target_s', 0)} | "
                  f"{num(m, 'mean_path_length_m', 0)} | {num(m, 'mean_control_effort')} | {num(m, 'mean_rudder_rate_deg_s', 1)} |")
    print(f"\n#### Approach {a}, the paper's scenarios (learned / baseline)\n")
    print("| scenario | episodes | success % | formation RMS m | formation RMS ° |")
    print("|---|---:|---:|---:|---:|")
    l = out / f"a{a}_scenarios_learned.json"
    b = out / f"a{a}_scenarios_baseline.json"
    if l.exists() and b.exists():
        L = json.loads(l.read_text())["scenarios"]
        B = json.loads(b.read_text())["scenarios"]
        for name in sorted(L, key=lambda n: order.index(n) if n in order else len(order)):
            x, y = L[name], B[name]
            print(f"| {name} | {x['episodes']} | {100 * x['success_rate']:.0f} / {100 * y['success_rate']:.0f} | "
                  f"{num(x, 'formation_dist_rmse_m')} / {num(y, 'formation_dist_rmse_m')} | "
                  f"{num(x, 'formation_angle_rmse_deg', 1)} / {num(y, 'formation_angle_rmse_deg', 1)} |")
