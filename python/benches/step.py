#!/usr/bin/env python3
"""Python against Rust: formation-steps per second of FormationVecEnv.step at N environments
(default 4096), against `trainer bench --device cpu` on the same machine and config, measured in
the same run, alternating (Rust, Python, Rust, Python, ...) so that both see the same load.

    python python/benches/step.py [--envs 4096] [--secs 5] [--rounds 3] [--trainer PATH]

Both step the CPU reference on every core with a few pre-drawn batches of uniform random actions;
Python adds the array copies across the boundary and the per-vehicle observation views (the array
path of `step`; the dictionary path is measured too). Prints one JSON object.
"""

import argparse
import json
import os
import pathlib
import subprocess
import time

import numpy as np

import shoal

ROOT = pathlib.Path(__file__).resolve().parents[2]


def python_rate(n, secs, dict_actions):
    env = shoal.FormationVecEnv(num_envs=n, seed=0)
    env.reset()
    batches = [shoal.random_actions(0, k, n, env.nveh) for k in range(1, 9)]
    if dict_actions:
        batches = [{name: b[:, v, :] for v, name in enumerate(env.vehicles)} for b in batches]
    for b in batches[:2]:
        env.step(b)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < secs or steps < 5:
        env.step(batches[steps % len(batches)])
        steps += 1
    return n * steps / (time.perf_counter() - start)


def rust_rate(trainer, n, secs):
    out = subprocess.run([trainer, "bench", "--device", "cpu", "--envs", str(n), "--secs", str(secs),
                          "--json"], capture_output=True, text=True, check=True, cwd=ROOT).stdout
    rows = json.loads(out)["results"]
    row = next(r for r in rows if r["backend"] == "cpu" and r["envs"] == n)
    return row["formation_steps_per_s"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--envs", type=int, default=4096)
    ap.add_argument("--secs", type=float, default=5.0)
    ap.add_argument("--rounds", type=int, default=3)
    default = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release" / "trainer"
    ap.add_argument("--trainer", default=str(default))
    a = ap.parse_args()
    rust, py, py_dict = [], [], []
    for _ in range(a.rounds):
        rust.append(rust_rate(a.trainer, a.envs, a.secs))
        py.append(python_rate(a.envs, a.secs, False))
        py_dict.append(python_rate(a.envs, a.secs, True))
    med = lambda xs: float(np.median(xs))
    print(json.dumps({
        "envs": a.envs,
        "cores": os.cpu_count(),
        "rust_formation_steps_per_s": rust,
        "python_formation_steps_per_s": py,
        "python_dict_actions_formation_steps_per_s": py_dict,
        "median_ratio_python_to_rust": med(py) / med(rust),
        "median_ratio_python_dict_to_rust": med(py_dict) / med(rust),
    }, indent=1))


if __name__ == "__main__":
    main()
