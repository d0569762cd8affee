#!/usr/bin/env python3
"""How much the checkpoint choice moves a metric: every checkpoint whose validation success is
within WITHIN of its run's best among those that qualify (formation distance RMS within
`train.validate_max_dist_rmse`, 3 m by default: the candidates the selection rule chooses among,
ties of 256 validation episodes apart), each evaluated on a scenario group, with the median and
range per run.

    python3 scripts/near_best_spread.py [--within 0.01] [--scenario obstacle_free | --random N] \
        [--max-step N] [--max-dist 3.0] [--rank-clear N] [--trainer BIN] RUN...

With `--random N` each candidate flies `trainer eval`'s N random episodes (the evaluation seed)
instead of a scenario group. Each run's summary also names the candidate with the lowest angle on
validation itself (`formation_angle_rmse_deg` of validation.csv) and what it flies: a selection
rule that breaks the ties by the validation angle, tried offline without any other episodes.

With `--rank-clear N` each candidate also runs N random episodes of the run's own distribution
without obstacles or current, on its validation seed (run seed + 500 009, which no evaluation
uses), and the candidate with the lowest angle RMS there is named: a selection rule that breaks
the ties of validation success by the formation in clear water, tried offline.

A run is a training run directory (`validation.csv` and `checkpoints/step_*`). `--max-step` reads
only the validations up to that step (a budget matched to another run). The trainer is
`$SHOAL_TRAINER`, else `target/release/trainer`. Prints one line per checkpoint
(`seed step success angle distance`) and one summary line per run; bad input is one error line
naming the file or argument, exit code 2, before any output.
"""
import csv, json, math, os, statistics, subprocess, sys
from pathlib import Path


def fail(msg):
    print(f"near_best_spread.py: {msg}", file=sys.stderr)
    sys.exit(2)


def parse_args(argv):
    opts = {"within": 0.01, "scenario": None, "max_step": None, "max_dist": 3.0,
            "rank_clear": 0, "random": 0,
            "trainer": os.environ.get("SHOAL_TRAINER", "target/release/trainer")}
    runs, i = [], 0
    usage = ("usage: near_best_spread.py [--within W] [--scenario S | --random N] [--max-step N] "
             "[--max-dist M] [--rank-clear N] [--trainer BIN] RUN...")
    while i < len(argv):
        a = argv[i]
        if a in ("--within", "--scenario", "--max-step", "--max-dist", "--rank-clear", "--random",
                 "--trainer"):
            if i + 1 >= len(argv):
                fail(f"{a}: needs a value; {usage}")
            v = argv[i + 1]
            i += 2
            if a == "--within":
                try:
                    opts["within"] = float(v)
                except ValueError:
                    fail(f"--within: `{v}` is not a number")
                if not 0.0 <= opts["within"] <= 1.0:
                    fail(f"--within: must be in [0, 1] (a success-rate difference), got {v}")
            elif a == "--max-dist":
                try:
                    opts["max_dist"] = float(v)
                except ValueError:
                    fail(f"--max-dist: `{v}` is not a number")
            elif a in ("--max-step", "--rank-clear", "--random"):
                if not v.isdigit() or (a == "--random" and int(v) == 0):
                    fail(f"{a}: `{v}` is not a whole number" + (" above 0" if a == "--random" else ""))
                opts[a[2:].replace("-", "_")] = int(v)
            else:
                opts[a[2:]] = v
        elif a.startswith("--"):
            fail(f"unknown option {a}; {usage}")
        else:
            runs.append(Path(a))
            i += 1
    if not runs:
        fail(usage)
    if opts["random"] and opts["scenario"]:
        fail("--random and --scenario: give one of them")
    if not opts["random"] and not opts["scenario"]:
        opts["scenario"] = "obstacle_free"
    return opts, runs


def read_validation(run, max_step):
    """(step, success, distance RMS, angle RMS) rows of `run/validation.csv` up to `max_step`
    (the angle NaN where the file has no `formation_angle_rmse_deg`)."""
    path = run / "validation.csv"
    try:
        text = path.read_text()
    except OSError as e:
        fail(f"{path}: {e.strerror or e}")
    rows = []
    for n, r in enumerate(csv.DictReader(text.splitlines()), start=2):
        try:
            step, success = int(r["step"]), float(r["success_rate"])
            dist = float(r["formation_dist_rmse_m"])
            angle = float(r.get("formation_angle_rmse_deg") or "nan")
        except (KeyError, TypeError, ValueError):
            fail(f"{path}: line {n}: `step`, `success_rate`, `formation_dist_rmse_m` and "
                 "`formation_angle_rmse_deg` must be numbers")
        if max_step is None or step <= max_step:
            rows.append((step, success, dist, angle))
    if not rows:
        fail(f"{path}: no validation rows" + (f" up to step {max_step}" if max_step else ""))
    return rows


def near_best(rows, within, max_dist):
    """(step, success, validation angle) of the qualified rows (distance RMS <= `max_dist`; all
    rows while none qualifies) whose success is within `within` of the best, in step order."""
    qualified = [r for r in rows if r[2] <= max_dist] or rows
    best = max(r[1] for r in qualified)
    return [(st, s, va) for st, s, _, va in qualified if s >= best - within - 1e-12]


def evaluate(cmd):
    """(angle, distance, success or None) of one `trainer eval --json`; any failure is the one
    error line."""
    try:
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        j = json.loads(out)
        success = j.get("success_rate")
        return (float(j["formation_angle_rmse_deg"]), float(j["formation_dist_rmse_m"]),
                None if success is None else float(success))
    except (OSError, subprocess.CalledProcessError, ValueError, KeyError) as e:
        fail(f"{' '.join(cmd)}: {getattr(e, 'stderr', None) or e}".strip().replace("\n", " "))


VALIDATION_SALT = 500_009


def run_seed(run):
    cfg = run / "config.toml"
    try:
        for line in cfg.read_text().splitlines():
            if line.startswith("seed"):
                return line.split("=", 1)[1].strip()
    except OSError:
        pass
    return run.name


def main():
    opts, runs = parse_args(sys.argv[1:])
    plans = []
    for run in runs:
        picked = near_best(read_validation(run, opts["max_step"]), opts["within"], opts["max_dist"])
        for st, _, _ in picked:
            ck = run / "checkpoints" / f"step_{st}"
            if not ck.is_dir():
                fail(f"{ck}: missing (the run must keep its checkpoints)")
        plans.append((run, picked))
    for run, picked in plans:
        seed, angles, dists = run_seed(run), [], []
        clear = []
        label = f"random ({opts['random']} episodes)" if opts["random"] else opts["scenario"]
        where = (["--episodes", str(opts["random"])] if opts["random"]
                 else ["--scenario", opts["scenario"]])
        flown = []
        for st, s, va in picked:
            ck = str(run / "checkpoints" / f"step_{st}")
            a, d, es = evaluate([opts["trainer"], "eval", "--policy", ck, *where, "--json"])
            angles.append(a)
            dists.append(d)
            flown.append((va, st, a, d, es))
            line = f"seed {seed} step {st} success {100 * s:.2f} % angle {a:.3f} deg distance {d:.3f} m"
            if es is not None:
                line += f" ({label} success {100 * es:.1f} %)"
            if opts["rank_clear"]:
                vseed = (int(seed) if seed.isdigit() else 0) + VALIDATION_SALT
                ca, _, _ = evaluate([opts["trainer"], "eval", "--policy", ck, "--episodes",
                                     str(opts["rank_clear"]), "--seed", str(vseed), "--set",
                                     "obstacles.count=0", "--set", "obstacles.count_min=0", "--set",
                                     "obstacles.on_path=0", "--set", "current.enabled=false", "--json"])
                clear.append((ca, st, a, d))
                line += f" clear-water angle {ca:.3f} deg"
            print(line)
        print(f"seed {seed}: {len(picked)} checkpoints within {100 * opts['within']:g} points of the "
              f"best; {label} angle median {statistics.median(angles):.2f} deg "
              f"[{min(angles):.2f}, {max(angles):.2f}], distance median "
              f"{statistics.median(dists):.2f} m [{min(dists):.2f}, {max(dists):.2f}]")
        if clear:
            ca, st, a, d = min(clear)
            print(f"seed {seed}: lowest clear-water angle {ca:.2f} deg at step {st}: "
                  f"{label} angle {a:.2f} deg, distance {d:.2f} m")
        named = [f for f in flown if not math.isnan(f[0])]   # NaN: no validation angle
        if named:
            va, st, a, d, es = min(named)
            tail = "" if es is None else f", success {100 * es:.1f} %"
            print(f"seed {seed}: lowest validation angle {va:.2f} deg at step {st}: "
                  f"{label} angle {a:.2f} deg, distance {d:.2f} m{tail}")

if __name__ == "__main__":
    main()
