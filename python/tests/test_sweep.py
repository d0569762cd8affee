"""`python -m shoal.sweep` on a local Ray instance limited to 2 CPUs: a tiny sweep (2 trials × 2
seeds, seconds each), its results table, a killed trial (failed, then resumed), and a driver
restart that runs no trial twice."""

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest


pytest.importorskip("ray", reason="the sweep tests need Ray (pip install 'ray[tune]')")
import shoal.sweep as sw  # noqa: E402

TINY = """envs = 4
observation = "extended"
[env]
max_steps = 40
[train]
learning_starts = 64
log_every = 25
checkpoint_every = 25
validate_episodes = 4
eval_episodes = 4
[train.td3]
hidden = [16, 16]
batch_size = 32
"""


def write_spec(tmp, minutes, name="tiny", asha=False):
    (tmp / "tiny.toml").write_text(TINY)
    spec = f"""[sweep]
name = "{name}"
config = "tiny.toml"
seeds = [1, 2]
minutes = {minutes}
max_concurrent = 2
cpus_per_seed = 1
parallel_seeds = false
eval_episodes = 8
[set]
"train.updates_per_step" = 1
[space]
"train.td3.actor_lr" = {{ grid = [0.001, 0.0003] }}
"""
    if asha:
        spec += "[sweep.asha]\ngrace_period = 1\nreduction_factor = 2\nmax_t = 50\n"
    (tmp / "spec.toml").write_text(spec)
    return tmp / "spec.toml"


def start(spec, trainer):
    env = dict(os.environ, SHOAL_TRAINER=trainer)
    return subprocess.Popen([sys.executable, "-m", "shoal.sweep", "--spec", str(spec), "--num-cpus", "2",
                             "--quiet"], cwd=spec.parent, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def launches(out):
    p = out / "launches.jsonl"
    return [json.loads(l) for l in p.read_text().splitlines()] if p.exists() else []


def trials(out):
    return {p.parent.name: json.loads(p.read_text()) for p in (out / "trials").glob("*/trial.json")}


def wait_for(cond, timeout, what):
    end = time.time() + timeout
    while time.time() < end:
        v = cond()
        if v:
            return v
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


def test_a_tiny_sweep_trains_every_trial_and_seed_and_tabulates_across_seeds(trainer, tmp_path):
    spec = write_spec(tmp_path, 0.04)
    p = start(spec, trainer)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    store = tmp_path / "runs" / "sweeps" / "tiny"
    ts = trials(store)
    assert len(ts) == 2 and all(t["status"] == "done" for t in ts.values())
    for t in ts.values():
        a = t["result"]["across_seeds"]["success_rate"]
        assert len(a["per_seed"]) == 2 and a["ci95"][0] <= a["iqm"] <= a["ci95"][1]
        # Each seed is a real run directory with its validation log and its own eval.json.
        for run in t["runs"].values():
            assert (pathlib.Path(run) / "validation.csv").exists()
            assert (pathlib.Path(run) / "eval.json").exists()
    csv = (store / "summary.csv").read_text().splitlines()
    assert len(csv) == 3 and csv[0].startswith("trial,train.td3.actor_lr,status,success_rate_iqm")
    assert "| done |" in out and (store / "summary.svg").read_text().startswith("<svg")
    l = launches(store)
    assert sorted((x["trial"], x["seed"], x["mode"]) for x in l) == sorted(
        (t, s, "fresh") for t in ts for s in (1, 2))
    # A second invocation finds everything finished and runs nothing.
    p = start(spec, trainer)
    p.communicate(timeout=120)
    assert p.returncode == 0 and len(launches(store)) == 4


def test_a_killed_trial_is_reported_failed_and_the_next_invocation_resumes_it(trainer, tmp_path):
    spec = write_spec(tmp_path, 0.25, name="kill")
    store = tmp_path / "runs" / "sweeps" / "kill"
    p = start(spec, trainer)

    def a_trainer_with_a_checkpoint():
        for tid, t in trials(store).items():
            for seed, pid in t.get("pids", {}).items():
                runs = sorted((store / "trials" / tid / f"seed_{seed}").glob("approach*"))
                if runs and (runs[-1] / "checkpoints" / "latest").exists():
                    return tid, int(seed), pid
        return None

    tid, seed, pid = wait_for(a_trainer_with_a_checkpoint, 120, "a trainer with a checkpoint")
    os.kill(pid, signal.SIGKILL)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 1, err
    ts = trials(store)
    assert ts[tid]["status"] == "failed" and "signal 9" in ts[tid]["error"], ts[tid]
    assert f"{tid} |" in out and "failed" in out
    others = [t for t in ts if t != tid]
    before = {t: [x for x in launches(store) if x["trial"] == t] for t in others}
    p = start(spec, trainer)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    ts = trials(store)
    assert all(t["status"] == "done" for t in ts.values())
    mine = [(x["seed"], x["mode"]) for x in launches(store) if x["trial"] == tid]
    assert (seed, "resume") in mine and mine.count((seed, "fresh")) == 1
    for t in others:  # a finished trial is not run again
        assert [x for x in launches(store) if x["trial"] == t] == before[t]


def test_a_restarted_driver_continues_without_running_a_trial_twice(trainer, tmp_path):
    spec = write_spec(tmp_path, 0.2, name="restart")
    store = tmp_path / "runs" / "sweeps" / "restart"
    p = start(spec, trainer)
    wait_for(lambda: any((store / "trials").glob("*/seed_*/approach*/checkpoints/latest")), 120,
             "a first checkpoint")
    os.killpg(p.pid, signal.SIGKILL)   # the driver and everything it started
    p.wait()
    time.sleep(1)
    p = start(spec, trainer)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    ts = trials(store)
    assert len(ts) == 2 and all(t["status"] == "done" for t in ts.values())
    fresh = [(x["trial"], x["seed"]) for x in launches(store) if x["mode"] == "fresh"]
    assert len(fresh) == len(set(fresh)) == 4


def test_the_slurm_script_runs_the_same_trials_and_bad_specs_name_the_key(tmp_path):
    spec = write_spec(tmp_path, 0.05, name="slurm")
    s = sw.load_spec(spec, trainer="/bin/true")
    script = sw.slurm_script(s, spec)
    assert "#SBATCH --array=0-1%2" in script and "--run-trial" in script
    bad = tmp_path / "bad.toml"
    bad.write_text('[sweep]\nconfig = "tiny.toml"\nseeds = []\n')
    with pytest.raises(sw.SpecError, match="sweep.seeds"):
        sw.load_spec(bad)
    bad.write_text('[sweep]\nconfig = "tiny.toml"\nmintues = 3\n')
    with pytest.raises(sw.SpecError, match="sweep.mintues"):
        sw.load_spec(bad)
    bad.write_text('[sweep]\nconfig = "tiny.toml"\n[space]\n"train.ou_sigma" = { uniform = [0.3, 0.1] }\n')
    with pytest.raises(sw.SpecError, match="train.ou_sigma"):
        sw.load_spec(bad)
    r = subprocess.run([sys.executable, "-m", "shoal.sweep", "--spec", str(bad)], capture_output=True,
                       text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "bad.toml" in r.stderr


def test_asha_early_stopping_ends_every_trial_as_done_or_stopped(trainer, tmp_path):
    spec = write_spec(tmp_path, 0.1, name="asha", asha=True)
    p = start(spec, trainer)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    ts = trials(tmp_path / "runs" / "sweeps" / "asha")
    assert len(ts) == 2 and {t["status"] for t in ts.values()} <= {"done", "stopped"}
    # A stopped trial is final: the next invocation runs nothing.
    n = len(launches(tmp_path / "runs" / "sweeps" / "asha"))
    p = start(spec, trainer)
    p.communicate(timeout=120)
    assert p.returncode == 0 and len(launches(tmp_path / "runs" / "sweeps" / "asha")) == n


def test_random_search_draws_the_same_points_for_the_same_search_seed(tmp_path):
    (tmp_path / "tiny.toml").write_text(TINY)
    spec = tmp_path / "r.toml"
    spec.write_text('[sweep]\nconfig = "tiny.toml"\nsearch = "random"\nsamples = 3\n[space]\n'
                    '"train.ou_sigma" = { uniform = [0.1, 0.3] }\n'
                    '"train.td3.actor_lr" = { loguniform = [1e-4, 1e-3] }\n'
                    '"train.td3.hidden" = { choice = [[16, 16], [32, 32]] }\n'
                    '"train.td3.critic_lr" = { grid = [1e-3, 3e-4] }\n')
    a = sw.points(sw.load_spec(spec, trainer="/bin/true"))
    b = sw.points(sw.load_spec(spec, trainer="/bin/true"))
    assert a == b and len(a) == 6
    assert all(0.1 <= p["train.ou_sigma"] <= 0.3 and 1e-4 <= p["train.td3.actor_lr"] <= 1e-3 for p in a)
    assert {p["train.td3.critic_lr"] for p in a} == {1e-3, 3e-4}
    assert len({sw.trial_id(sw.load_spec(spec, trainer="/bin/true"), p) for p in a}) == 6


def test_a_one_seed_trial_reports_its_estimates_with_their_episode_intervals(trainer, tmp_path):
    (tmp_path / "tiny.toml").write_text(TINY)
    spec = tmp_path / "one.toml"
    spec.write_text('[sweep]\nname = "one"\nconfig = "tiny.toml"\nseeds = [3]\nminutes = 0.02\n'
                    'eval_episodes = 8\n')
    s = sw.load_spec(spec, out=tmp_path / "store", trainer=trainer)
    assert sw.points(s) == [{}]
    res = sw.run_trial(s, sw.trial_id(s, {}), {})
    a = res["across_seeds"]["success_rate"]
    assert a["per_seed"] == [a["iqm"]] and a["ci95"][0] <= a["iqm"] <= a["ci95"][1]
    assert sw.read_trial(s, sw.trial_id(s, {}))["status"] == "done"
