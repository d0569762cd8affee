"""Sweeps and seeds beyond one machine: ``python -m shoal.sweep --spec FILE.toml``.

A sweep is a set of trials; a trial is one point of the search space (config-key paths, as
``trainer --set``) trained with every seed of the spec. Each seed is a real ``trainer train``
process with its own run directory under the sweep's folder. Ray Tune schedules the trials (local
Ray by default, an existing cluster with ``--address``), limits how many run at once, and stops bad
ones early with ASHA on the validation success the runs write to ``validation.csv`` (the mean over
the trial's seeds at each checkpoint). When a trial ends, its seeds are evaluated together with
``trainer eval --policy … --json``: each seed's metrics, the IQM across seeds and the bootstrap
interval.

Nothing lives only in the driver: each trial's state is a file (``trials/<id>/trial.json``), a
trial's id is a hash of its point, and every ``trainer`` launch is logged (``launches.jsonl``). A
restarted sweep skips finished and early-stopped trials and resumes the others from their run
directories' checkpoints (``trainer train --resume``), so no trial runs twice. A crashed or killed
trial is reported as failed; the next invocation resumes it.

Spec (TOML; every key in ``[sweep]`` but ``config`` optional)::

    [sweep]
    name = "critic_lr"
    config = "configs/main_cpu.toml"   # base config, relative to the spec file
    seeds = [1, 2, 3]
    minutes = 10.0                     # wall-time budget of each seed's training (train.minutes)
    search = "grid"                    # grid | random | optuna
    samples = 1                        # random/optuna: points drawn (random: per grid point)
    search_seed = 0
    max_concurrent = 1                 # trials at once
    cpus_per_seed = 1                  # Ray resources of a trial: cpus_per_seed × len(seeds)
    parallel_seeds = true              # a trial's seeds train at once (false: one after another;
                                       # then ASHA sees a trial only once its last seed trains)
    eval_episodes = 1000               # trainer eval of the trial's seeds on the same episodes
    eval_seed = 20261212
    metric = "success_rate"            # which across-seed IQM ranks the trials
    timeout_factor = 2.0               # a seed still running after factor × minutes (+ 2 min) fails
    [sweep.asha]                       # early stopping; absent = none
    grace_period = 3                   # validation checkpoints before a trial can be stopped
    reduction_factor = 2
    max_t = 100
    [set]                              # fixed overrides for every trial
    "train.validate_episodes" = 128
    [space]                            # the search space
    "train.td3.critic_lr" = { grid = [1e-3, 3e-4] }
    "train.ou_sigma" = { uniform = [0.1, 0.3] }
    "train.td3.actor_lr" = { loguniform = [1e-4, 1e-3] }
    "train.td3.hidden" = { choice = [[64, 64], [128, 128]] }

Commands::

    python -m shoal.sweep --spec S.toml [--address ray://host:10001] [--num-cpus N] [--out DIR]
    python -m shoal.sweep --spec S.toml --report    # summary.md, summary.csv, summary.svg
    python -m shoal.sweep --spec S.toml --slurm     # an sbatch array script for the same trials
    python -m shoal.sweep --spec S.toml --run-trial INDEX   # one trial without Ray (Slurm)
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
import os
import pathlib
import random
import shlex
import shutil
import signal
import subprocess
import sys
import time
import tomllib

SPEC_KEYS = {
    "name", "config", "seeds", "minutes", "search", "samples", "search_seed", "max_concurrent",
    "cpus_per_seed", "parallel_seeds", "eval_episodes", "eval_seed", "metric", "timeout_factor",
    "asha", "trainer", "out",
}
DIMENSIONS = {"grid", "choice", "uniform", "loguniform", "randint"}
# Statuses in trial.json: finished ones are never run again.
FINAL = {"done", "stopped"}


class SpecError(Exception):
    """Bad input: one line naming the file and the key."""


# ── the spec ────────────────────────────────────────────────────────────────────────────────────


def load_spec(path, out=None, trainer=None):
    path = pathlib.Path(path).resolve()
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SpecError(f"{path}: no such spec file")
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise SpecError(f"{path}: not TOML: {e}")
    for top in raw:
        if top not in ("sweep", "set", "space"):
            raise SpecError(f"{path}: unknown table `{top}` (expected [sweep], [set], [space])")
    sw = raw.get("sweep")
    if not isinstance(sw, dict):
        raise SpecError(f"{path}: key `sweep`: a [sweep] table is required")
    for k in sw:
        if k not in SPEC_KEYS:
            raise SpecError(f"{path}: key `sweep.{k}`: unknown (expected one of {sorted(SPEC_KEYS)})")

    def get(key, kind, default, check=None, what=""):
        v = sw.get(key, default)
        if v is None or not isinstance(v, kind) or isinstance(v, bool) and kind is not bool:
            raise SpecError(f"{path}: key `sweep.{key}`: expected {what or kind.__name__} (got {v!r})")
        if check and not check(v):
            raise SpecError(f"{path}: key `sweep.{key}`: expected {what} (got {v!r})")
        return v

    spec = {"path": str(path)}
    spec["name"] = get("name", str, path.stem, lambda v: v.strip() != "", "a non-empty string")
    cfg = get("config", str, None, None, "a config file path")
    cfg_path = (path.parent / cfg).resolve()
    if not cfg_path.is_file():
        raise SpecError(f"{path}: key `sweep.config`: {cfg_path}: no such file")
    spec["config"] = str(cfg_path)
    seeds = get("seeds", list, [1], lambda v: len(v) > 0, "a non-empty list of seeds")
    if not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds) or \
            len(set(seeds)) != len(seeds):
        raise SpecError(f"{path}: key `sweep.seeds`: expected distinct integers ≥ 0 (got {seeds!r})")
    spec["seeds"] = seeds
    spec["minutes"] = float(get("minutes", (int, float), 10.0, lambda v: 0 < v <= 1e5, "minutes in (0, 1e5]"))
    spec["search"] = get("search", str, "grid", lambda v: v in ("grid", "random", "optuna"),
                         '"grid", "random" or "optuna"')
    spec["samples"] = get("samples", int, 1, lambda v: 1 <= v <= 100000, "an integer in [1, 100000]")
    spec["search_seed"] = get("search_seed", int, 0, lambda v: v >= 0, "an integer ≥ 0")
    spec["max_concurrent"] = get("max_concurrent", int, 1, lambda v: 1 <= v <= 10000, "an integer in [1, 10000]")
    spec["cpus_per_seed"] = float(get("cpus_per_seed", (int, float), 1, lambda v: 0 < v <= 1024, "CPUs in (0, 1024]"))
    spec["parallel_seeds"] = get("parallel_seeds", bool, True)
    spec["eval_episodes"] = get("eval_episodes", int, 1000, lambda v: 1 <= v <= 1000000, "an integer in [1, 1000000]")
    spec["eval_seed"] = get("eval_seed", int, 20261212, lambda v: v >= 0, "an integer ≥ 0")
    spec["metric"] = get("metric", str, "success_rate", lambda v: v != "", "a metric of trainer eval --json")
    spec["timeout_factor"] = float(get("timeout_factor", (int, float), 2.0, lambda v: v >= 1, "a number ≥ 1"))
    asha = sw.get("asha")
    if asha is not None:
        if not isinstance(asha, dict):
            raise SpecError(f"{path}: key `sweep.asha`: expected a table")
        for k in asha:
            if k not in ("grace_period", "reduction_factor", "max_t"):
                raise SpecError(f"{path}: key `sweep.asha.{k}`: unknown (grace_period, reduction_factor, max_t)")
        a = {"grace_period": asha.get("grace_period", 3), "reduction_factor": asha.get("reduction_factor", 2),
             "max_t": asha.get("max_t", 100)}
        for k, v in a.items():
            if not isinstance(v, int) or isinstance(v, bool) or v < 1 or (k == "reduction_factor" and v < 2):
                raise SpecError(f"{path}: key `sweep.asha.{k}`: expected an integer ≥ {2 if k == 'reduction_factor' else 1} (got {v!r})")
        spec["asha"] = a
    else:
        spec["asha"] = None
    fixed = raw.get("set", {})
    if not isinstance(fixed, dict):
        raise SpecError(f"{path}: key `set`: expected a table of config-key paths")
    spec["set"] = dict(fixed)
    space = raw.get("space", {})
    if not isinstance(space, dict):
        raise SpecError(f"{path}: key `space`: expected a table of config-key paths")
    for key, dim in space.items():
        if not isinstance(dim, dict) or len(dim) != 1 or next(iter(dim)) not in DIMENSIONS:
            raise SpecError(f"{path}: key `space.\"{key}\"`: expected one of "
                            f"{{ grid = [...] }}, {{ choice = [...] }}, {{ uniform = [lo, hi] }}, "
                            f"{{ loguniform = [lo, hi] }}, {{ randint = [lo, hi] }} (got {dim!r})")
        kind, vals = next(iter(dim.items()))
        if not isinstance(vals, list) or not vals:
            raise SpecError(f"{path}: key `space.\"{key}\".{kind}`: expected a non-empty list")
        if kind in ("uniform", "loguniform", "randint"):
            ok = len(vals) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals) \
                and vals[0] < vals[1] and (kind != "loguniform" or vals[0] > 0)
            if not ok:
                raise SpecError(f"{path}: key `space.\"{key}\".{kind}`: expected [lo, hi] with lo < hi"
                                f"{' and lo > 0' if kind == 'loguniform' else ''} (got {vals!r})")
        if kind != "grid" and spec["search"] == "grid":
            raise SpecError(f"{path}: key `space.\"{key}\"`: `{kind}` needs search = \"random\" or \"optuna\"")
        if key in spec["set"]:
            raise SpecError(f"{path}: key `space.\"{key}\"`: also fixed in [set]")
    spec["space"] = dict(space)
    # Like trainer's run directories: under runs/ of the working directory unless --out says.
    spec["out"] = str(pathlib.Path(out).resolve() if out else (pathlib.Path.cwd() / "runs" / "sweeps" / spec["name"]).resolve())
    spec["trainer"] = str(trainer or _trainer_path())
    return spec


def _trainer_path():
    exe = os.environ.get("SHOAL_TRAINER")
    if exe:
        return pathlib.Path(exe).resolve()
    root = pathlib.Path(__file__).resolve().parents[2]
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", root / "target"))
    for cand in (target / "release" / "trainer", root / "target" / "release" / "trainer"):
        if cand.exists():
            return cand
    found = subprocess.run(["which", "trainer"], capture_output=True, text=True).stdout.strip()
    return pathlib.Path(found) if found else target / "release" / "trainer"


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def points(spec):
    """The trials' points of a grid or random search, in a fixed order (optuna: none; the sampler
    proposes them)."""
    grid_keys = [k for k, d in spec["space"].items() if "grid" in d]
    grid = [dict(zip(grid_keys, vals)) for vals in
            itertools.product(*(spec["space"][k]["grid"] for k in grid_keys))]
    if spec["search"] == "grid":
        return grid
    if spec["search"] == "optuna":
        return []
    rng = random.Random(spec["search_seed"])
    out = []
    for g in grid:
        for _ in range(spec["samples"]):
            p = dict(g)
            for k, d in spec["space"].items():
                kind, vals = next(iter(d.items()))
                if kind == "choice":
                    p[k] = vals[rng.randrange(len(vals))]
                elif kind == "uniform":
                    p[k] = rng.uniform(*vals)
                elif kind == "loguniform":
                    p[k] = math.exp(rng.uniform(math.log(vals[0]), math.log(vals[1])))
                elif kind == "randint":
                    p[k] = rng.randint(int(vals[0]), int(vals[1]))
            out.append(p)
    return out


def trial_id(spec, point):
    """A trial's name: a hash of everything that decides what it trains."""
    key = json.dumps({"config": spec["config"], "set": spec["set"], "point": point,
                      "seeds": spec["seeds"], "minutes": spec["minutes"]}, sort_keys=True)
    return hashlib.sha1(key.encode()).hexdigest()[:12]


# ── the trial store ─────────────────────────────────────────────────────────────────────────────


def trial_dir(spec, tid):
    return pathlib.Path(spec["out"]) / "trials" / tid


def read_trial(spec, tid):
    f = trial_dir(spec, tid) / "trial.json"
    try:
        return json.loads(f.read_text())
    except FileNotFoundError:
        return None


def write_trial(spec, tid, state):
    d = trial_dir(spec, tid)
    d.mkdir(parents=True, exist_ok=True)
    tmp = d / ".trial.json.tmp"
    tmp.write_text(json.dumps(state, indent=1, sort_keys=True))
    os.replace(tmp, d / "trial.json")


def log_launch(spec, entry):
    p = pathlib.Path(spec["out"]) / "launches.jsonl"
    p.parent.mkdir(parents=True, exist_ok=True)
    with open(p, "a") as f:
        f.write(json.dumps(entry) + "\n")


def _die_with_parent():
    # The trainer goes when the process that started it goes (a killed Ray worker or driver).
    try:
        import ctypes
        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass
    os.setpgrp()


def _run_dirs(seed_dir):
    return sorted(p for p in pathlib.Path(seed_dir).glob("approach*__*") if p.is_dir())


def _validation(run):
    rows = []
    try:
        lines = (run / "validation.csv").read_text().splitlines()[1:]
    except FileNotFoundError:
        return rows
    for line in lines:
        f = line.split(",")
        try:
            rows.append(float(f[3]))
        except (IndexError, ValueError):
            break
    return rows


def run_trial(spec, tid, point, report=None):
    """Trains every seed of one trial (resuming what an earlier invocation left), evaluates the
    seeds together, and returns the trial's result. `report(metrics)` gets the across-seed
    validation success at each checkpoint (Ray Tune's report, for ASHA)."""
    state = read_trial(spec, tid) or {"id": tid, "point": point, "seeds": spec["seeds"], "runs": {}}
    if state.get("status") in FINAL:
        return state["result"]
    state.update(status="running", started=state.get("started", time.time()), pids={})
    write_trial(spec, tid, state)
    d = trial_dir(spec, tid)
    sets = [f"{k}={toml_value(v)}" for k, v in {**spec["set"], **point}.items()]
    procs = {}

    def launch(seed):
        seed_dir = d / f"seed_{seed}"
        seed_dir.mkdir(parents=True, exist_ok=True)
        runs = _run_dirs(seed_dir)
        # A run that died before its first checkpoint has nothing to resume: start again.
        for r in runs:
            if not (r / "checkpoints" / "latest").exists():
                shutil.rmtree(r, ignore_errors=True)
        runs = [r for r in runs if r.exists()]
        if runs and _finished(runs[-1]):
            return None
        if runs:
            cmd = [spec["trainer"], "train", "--device", "cpu", "--resume", str(runs[-1]),
                   "--minutes", str(_minutes_left(spec, runs[-1]))]
            mode = "resume"
        else:
            cmd = [spec["trainer"], "train", "--device", "cpu", "--config", spec["config"],
                   "--seed", str(seed), "--minutes", str(spec["minutes"]), "--out", str(seed_dir)]
            for s in sets:
                cmd += ["--set", s]
            mode = "fresh"
        log_launch(spec, {"trial": tid, "seed": seed, "mode": mode, "time": time.time()})
        err = open(seed_dir / f"trainer_{mode}_{int(time.time() * 1000)}.err", "w")
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, preexec_fn=_die_with_parent)
        return p, err

    order = list(spec["seeds"])
    pending = list(order)
    reported = 0
    deadline = time.time() + 60 * spec["minutes"] * spec["timeout_factor"] + 120
    while pending or procs:
        while pending and (spec["parallel_seeds"] or not procs):
            seed = pending.pop(0)
            started = launch(seed)
            if started:
                procs[seed] = started
                deadline = max(deadline, time.time() + 60 * spec["minutes"] * spec["timeout_factor"] + 120)
        state["pids"] = {str(s): p.pid for s, (p, _) in procs.items()}
        write_trial(spec, tid, state)
        time.sleep(0.3)
        for seed, (p, err) in list(procs.items()):
            rc = p.poll()
            if rc is None and time.time() > deadline:
                p.kill()
                rc = p.wait()
                _fail(spec, tid, state, f"seed {seed}: past the trial's time limit")
            if rc is None:
                continue
            err.close()
            del procs[seed]
            if rc != 0:
                for q, e in procs.values():
                    q.terminate()
                for q, e in procs.values():
                    q.wait()
                tail = pathlib.Path(err.name).read_text().strip().splitlines()[-1:] or [""]
                why = f"signal {-rc}" if rc < 0 else f"exit code {rc}"
                _fail(spec, tid, state, f"seed {seed}: trainer ended with {why}: {tail[0][:300]}")
        # Across-seed validation at each checkpoint that every seed has reached, for ASHA.
        if not report:
            continue
        curves = [_validation(r[-1]) if (r := _run_dirs(d / f"seed_{s}")) else [] for s in order]
        k = min(len(c) for c in curves)
        while reported < k:
            vals = [c[reported] for c in curves]
            reported += 1
            report({"val_success": sum(vals) / len(vals), "checkpoints": reported})
    runs = {str(s): str(_run_dirs(d / f"seed_{s}")[-1]) for s in order}
    state["runs"] = runs
    result = evaluate(spec, [runs[str(s)] for s in order])
    state.update(status="done", result=result, finished=time.time(), pids={})
    write_trial(spec, tid, state)
    return result


def _finished(run):
    """Whether a run ended on its own: its final evaluation (eval.json) and then summary.json are
    written only at the end of `trainer train`."""
    return (run / "eval.json").exists() and (run / "summary.json").exists()


def _minutes_left(spec, run):
    """The budget a killed run has left: the spec's minutes less the training wall time up to its
    last validated checkpoint (`validation.csv`; the whole budget without one)."""
    try:
        rows = (run / "validation.csv").read_text().splitlines()[1:]
    except FileNotFoundError:
        rows = []
    wall = float(rows[-1].split(",")[1]) if rows else 0.0
    return max(spec["minutes"] - wall / 60.0, 0.05)


class TrialFailed(RuntimeError):
    pass


def _fail(spec, tid, state, why):
    state.update(status="failed", error=why, pids={})
    write_trial(spec, tid, state)
    raise TrialFailed(f"trial {tid}: {why}")


def evaluate(spec, runs):
    """The trial's seeds on the same episodes (`trainer eval --policy … --json`), with each run's
    own final evaluation (its eval.json)."""
    cmd = [spec["trainer"], "eval", "--json", "--episodes", str(spec["eval_episodes"]),
           "--seed", str(spec["eval_seed"])]
    for r in runs:
        cmd += ["--policy", r]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        raise TrialFailed(f"trainer eval: {out.stderr.strip()[:300]}")
    ev = json.loads(out.stdout)
    per_run = {}
    for r in runs:
        try:
            per_run[r] = json.loads((pathlib.Path(r) / "eval.json").read_text())
        except FileNotFoundError:
            per_run[r] = None
    if len(runs) == 1:
        # One seed: its estimates, each `name` with `name_ci95` (the interval over episodes).
        across = {k: {"iqm": v, "ci95": ev[f"{k}_ci95"], "per_seed": [v]}
                  for k, v in ev.items() if f"{k}_ci95" in ev}
    else:
        across = ev["across_seeds"]
    return {"across_seeds": across, "run_eval": per_run, "episodes": spec["eval_episodes"],
            "eval_seed": spec["eval_seed"]}


# ── the driver (Ray Tune) ───────────────────────────────────────────────────────────────────────


def sweep(spec, address=None, num_cpus=None, quiet=False):
    import ray
    from ray import tune

    pts = points(spec)
    ids = [trial_id(spec, p) for p in pts]
    by_id = dict(zip(ids, pts))
    todo = [t for t in ids if (read_trial(spec, t) or {}).get("status") not in FINAL]
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, file=sys.stderr, flush=True))
    say(f"sweep {spec['name']}: {len(ids) or spec['samples']} trials × {len(spec['seeds'])} seeds; "
        f"{len(ids) - len(todo)} already finished; store {spec['out']}")
    if ids and not todo:
        return summary(spec)
    if address:
        ray.init(address=address, log_to_driver=False)
    else:
        ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
    try:
        def trainable(config):
            from ray import tune as t
            point = config.get("point") or by_id[config["trial"]]
            tid = config.get("trial") or trial_id(spec, point)
            res = run_trial(spec, tid, point, report=lambda m: t.report(m))
            flat = {f"{k}_iqm": v["iqm"] for k, v in res["across_seeds"].items()}
            t.report({"val_success": flat.get("success_rate_iqm", 0.0), "done_trial": 1, **flat})

        if spec["search"] == "optuna":
            from ray.tune.search.optuna import OptunaSearch
            space = {"point": {k: _tune_dim(tune, d) for k, d in spec["space"].items()}}
            search_alg = OptunaSearch(metric="val_success", mode="max", seed=spec["search_seed"])
            param_space, num_samples = space, spec["samples"]
        else:
            search_alg = None
            param_space, num_samples = {"trial": tune.grid_search(todo)}, 1
        scheduler = None
        if spec["asha"]:
            from ray.tune.schedulers import ASHAScheduler
            a = spec["asha"]
            scheduler = ASHAScheduler(time_attr="training_iteration", metric="val_success", mode="max",
                                      grace_period=a["grace_period"], reduction_factor=a["reduction_factor"],
                                      max_t=a["max_t"] + 1)
        cpus = spec["cpus_per_seed"] * (len(spec["seeds"]) if spec["parallel_seeds"] else 1)
        tuner = tune.Tuner(
            tune.with_resources(trainable, {"cpu": cpus}),
            param_space=param_space,
            tune_config=tune.TuneConfig(num_samples=num_samples, scheduler=scheduler, search_alg=search_alg,
                                        max_concurrent_trials=spec["max_concurrent"]),
            run_config=tune.RunConfig(name=spec["name"], storage_path=str(pathlib.Path(spec["out"]) / "ray"),
                                      verbose=0, failure_config=tune.FailureConfig(max_failures=0)),
        )
        results = tuner.fit()
        for r in results:
            cfg = r.config or {}
            point = cfg.get("point") or by_id.get(cfg.get("trial"))
            if point is None:
                continue
            tid = cfg.get("trial") or trial_id(spec, point)
            st = read_trial(spec, tid) or {"id": tid, "point": point, "seeds": spec["seeds"]}
            if r.error is not None and st.get("status") != "failed":
                st.update(status="failed", error=str(r.error).strip().splitlines()[-1][:300])
                write_trial(spec, tid, st)
            elif r.error is None and st.get("status") == "running":
                # ASHA stopped it: final, with its seeds' runs kept.
                st.update(status="stopped", pids={}, result=None,
                          stopped_at_checkpoint=(r.metrics or {}).get("checkpoints"))
                write_trial(spec, tid, st)
    finally:
        ray.shutdown()
    return summary(spec)


def _tune_dim(tune, d):
    kind, vals = next(iter(d.items()))
    if kind in ("grid", "choice"):
        return tune.choice(vals)
    return {"uniform": tune.uniform, "loguniform": tune.loguniform, "randint": tune.randint}[kind](*vals)


# ── results ─────────────────────────────────────────────────────────────────────────────────────


def all_trials(spec):
    root = pathlib.Path(spec["out"]) / "trials"
    order = [trial_id(spec, p) for p in points(spec)]
    found = sorted(p.name for p in root.glob("*") if (p / "trial.json").exists()) if root.exists() else []
    return [t for t in order if t in found] + [t for t in found if t not in order]


def summary(spec):
    """The trials as rows: point, status, each metric's across-seed IQM and interval."""
    rows = []
    for tid in all_trials(spec):
        st = read_trial(spec, tid)
        row = {"trial": tid, "point": st["point"], "status": st.get("status"), "error": st.get("error")}
        res = st.get("result")
        if res:
            row["across_seeds"] = res["across_seeds"]
        rows.append(row)
    return rows


def report(spec):
    """Writes summary.md, summary.csv and summary.svg into the sweep folder; returns the paths."""
    rows = summary(spec)
    out = pathlib.Path(spec["out"])
    out.mkdir(parents=True, exist_ok=True)
    metrics = ["success_rate", "collision_rate", "formation_dist_rmse_m", "formation_angle_rmse_deg"]
    keys = sorted({k for r in rows for k in r["point"]})
    md = [f"# Sweep `{spec['name']}`: {len(rows)} trials × seeds {spec['seeds']}, "
          f"{spec['minutes']} min each; trainer eval on {spec['eval_episodes']} episodes of seed "
          f"{spec['eval_seed']}: IQM across seeds [95 % bootstrap interval]", "",
          "| trial | " + " | ".join(keys) + " | status | " + " | ".join(metrics) + " |",
          "|---|" + "---|" * len(keys) + "---|" + "---:|" * len(metrics)]
    csv = ["trial," + ",".join(keys) + ",status," + ",".join(f"{m}_iqm,{m}_lo,{m}_hi" for m in metrics)]
    for r in rows:
        a = r.get("across_seeds") or {}
        cells, ccells = [], []
        for m in metrics:
            if m in a and a[m]["iqm"] is not None and None not in a[m]["ci95"]:
                lo, hi = a[m]["ci95"]
                cells.append(f"{a[m]['iqm']:.3f} [{lo:.3f}, {hi:.3f}]")
                ccells += [f"{a[m]['iqm']}", f"{lo}", f"{hi}"]
            else:
                cells.append("–")
                ccells += ["", "", ""]
        vals = [toml_value(r["point"].get(k, "")) for k in keys]
        status = r["status"] + (f" ({r['error']})" if r.get("error") else "")
        md.append(f"| {r['trial']} | " + " | ".join(vals) + f" | {status} | " + " | ".join(cells) + " |")
        csv.append(",".join([r["trial"]] + [json.dumps(v) for v in vals] + [r["status"]] + ccells))
    (out / "summary.md").write_text("\n".join(md) + "\n")
    (out / "summary.csv").write_text("\n".join(csv) + "\n")
    (out / "summary.svg").write_text(_svg(rows, spec["metric"]))
    return [out / "summary.md", out / "summary.csv", out / "summary.svg"]


def _svg(rows, metric):
    """One bar per finished trial: the IQM of `metric` across seeds with its interval."""
    done = [r for r in rows if r.get("across_seeds") and metric in r["across_seeds"]
            and r["across_seeds"][metric]["iqm"] is not None and None not in r["across_seeds"][metric]["ci95"]]
    w, h, ml, mb, mt = 120 + 90 * max(len(done), 1), 360, 70, 90, 40
    hi_all = max([r["across_seeds"][metric]["ci95"][1] for r in done] + [1e-9])
    top = 1.0 if hi_all <= 1.0 else hi_all * 1.1
    y = lambda v: mt + (h - mt - mb) * (1 - v / top)
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">',
             f'<rect width="{w}" height="{h}" fill="white"/>',
             f'<text x="{w / 2}" y="20" text-anchor="middle" font-size="14">{metric}: IQM across seeds, 95 % bootstrap interval</text>',
             f'<line x1="{ml}" y1="{y(0)}" x2="{w - 20}" y2="{y(0)}" stroke="black"/>',
             f'<line x1="{ml}" y1="{mt}" x2="{ml}" y2="{y(0)}" stroke="black"/>']
    for t in range(5):
        v = top * t / 4
        parts.append(f'<text x="{ml - 6}" y="{y(v) + 4}" text-anchor="end">{v:.2f}</text>')
    for i, r in enumerate(done):
        a = r["across_seeds"][metric]
        x = ml + 30 + 90 * i
        parts.append(f'<rect x="{x}" y="{y(a["iqm"])}" width="50" height="{y(0) - y(a["iqm"])}" fill="#4c72b0"/>')
        lo, hi = a["ci95"]
        parts.append(f'<line x1="{x + 25}" y1="{y(lo)}" x2="{x + 25}" y2="{y(hi)}" stroke="black" stroke-width="2"/>')
        for s in a.get("per_seed", []):
            if s is None:
                continue
            parts.append(f'<circle cx="{x + 25}" cy="{y(s)}" r="3" fill="#dd8452"/>')
        parts.append(f'<text x="{x + 25}" y="{y(0) + 16}" text-anchor="middle">{r["trial"][:8]}</text>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def slurm_script(spec, spec_arg):
    """An sbatch array script running the same trials without Ray: task i runs trial i of the
    spec's order (`--run-trial i`), against the same trial store."""
    n = len(points(spec))
    if n == 0:
        raise SpecError(f"{spec['path']}: key `sweep.search`: --slurm needs grid or random search (optuna asks as it goes)")
    cpus = math.ceil(spec["cpus_per_seed"] * (len(spec["seeds"]) if spec["parallel_seeds"] else 1))
    limit = math.ceil(spec["minutes"] * len(spec["seeds"]) * spec["timeout_factor"] + 30) \
        if not spec["parallel_seeds"] else math.ceil(spec["minutes"] * spec["timeout_factor"] + 30)
    return "\n".join([
        "#!/bin/bash",
        f"#SBATCH --job-name=shoal-{spec['name']}",
        f"#SBATCH --array=0-{n - 1}%{spec['max_concurrent']}",
        f"#SBATCH --cpus-per-task={cpus}",
        f"#SBATCH --time={limit // 60:02d}:{limit % 60:02d}:00",
        f"#SBATCH --output={spec['out']}/slurm/%A_%a.out",
        "# Generated by `python -m shoal.sweep --slurm`; the same trials, ids and store as the Ray sweep,",
        "# so a trial finished either way is not run again. Summarise with --report.",
        f"export SHOAL_TRAINER={shlex.quote(spec['trainer'])}",
        f"python -m shoal.sweep --spec {shlex.quote(str(spec_arg))} --out {shlex.quote(spec['out'])} "
        f"--run-trial \"$SLURM_ARRAY_TASK_ID\"",
        "",
    ])


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m shoal.sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", required=True)
    ap.add_argument("--out", help="the sweep's folder (default: runs/sweeps/<name>)")
    ap.add_argument("--address", help="an existing Ray cluster (ray://host:10001 or auto)")
    ap.add_argument("--num-cpus", type=int, help="CPUs of the local Ray instance (default: all)")
    ap.add_argument("--trainer", help="the trainer binary (default: $SHOAL_TRAINER or the cargo build)")
    ap.add_argument("--report", action="store_true", help="write summary.md/.csv/.svg and print the table")
    ap.add_argument("--slurm", action="store_true", help="print an sbatch array script for the spec")
    ap.add_argument("--run-trial", type=int, metavar="INDEX", help="run trial INDEX without Ray")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    try:
        spec = load_spec(a.spec, a.out, a.trainer)
        if not pathlib.Path(spec["trainer"]).exists():
            raise SpecError(f"--trainer: {spec['trainer']}: no such file (build it: cargo build --release)")
        if a.slurm:
            print(slurm_script(spec, pathlib.Path(a.spec).resolve()), end="")
            return 0
        if a.run_trial is not None:
            pts = points(spec)
            if not 0 <= a.run_trial < len(pts):
                raise SpecError(f"--run-trial: must be in [0, {len(pts) - 1}] (got {a.run_trial})")
            run_trial(spec, trial_id(spec, pts[a.run_trial]), pts[a.run_trial])
            return 0
        if not a.report:
            sweep(spec, a.address, a.num_cpus, a.quiet)
        paths = report(spec)
        print(paths[0].read_text(), end="")
        failed = [r for r in summary(spec) if r["status"] == "failed"]
        return 1 if failed else 0
    except SpecError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except TrialFailed as e:
        print(f"error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
