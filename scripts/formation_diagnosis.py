#!/usr/bin/env python3
"""Splits the obstacle-free formation angle error into the leader's weave and the followers' bias.

For each policy (a run directory, policy folder or checkpoint) it flies the paper's four
obstacle-free scenarios (`trainer eval --scenario free_qN --plots DIR`) and reads the trace CSVs.
From 60 s after the start (`eval::FORM_UP_S`) to the end it reports, pooled over the scenarios:
- `leader_weave_deg`: the RMS of the leader's heading about its own 20 s moving mean — a limit
  cycle of the leader's course, which moves every follower off its bearing at once;
- `follower_bias_deg`: the RMS over followers and scenarios of each follower's mean signed bearing
  error — a follower holding station beside its slot;
- `follower_angle_rms_deg`: the RMS of the followers' bearing errors, the metric itself;
- `follower_astern_deg`: the mean bearing error toward the leader's stern (F1's error and F2's
  negated: the paper's triangle has F1 at +150°, F2 at −150°), > 0 for a formation narrower than
  its slots.

Usage: scripts/formation_diagnosis.py [--trainer BIN] POLICY...   (prints one JSON object)
A policy the trainer cannot evaluate is one error line naming it, exit code 2.
"""
import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tempfile

SCENARIOS = ["free_q1", "free_q2", "free_q3", "free_q4"]
FORM_UP_S = 60.0
WINDOW_S = 20.0


def fail(msg):
    """Bad input: one line on stderr, exit code 2."""
    print(f"error: formation_diagnosis: {msg}", file=sys.stderr)
    sys.exit(2)


def trace(trainer, policy, scenario, out):
    cmd = [trainer, "eval", "--policy", policy, "--scenario", scenario, "--plots", out]
    try:
        r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    except OSError as e:
        fail(f"cannot run the trainer `{trainer}` (--trainer or SHOAL_TRAINER): {e.strerror}")
    if r.returncode != 0:
        why = (r.stderr.strip().splitlines() or [f"exit code {r.returncode}"])[-1]
        fail(f"policy {policy}: {why}")
    with open(os.path.join(out, f"{scenario}_learned_trace.csv")) as f:
        return [r for r in csv.DictReader(f) if float(r["t"]) >= FORM_UP_S]


def unwrap(angles):
    out, prev = [], None
    for a in angles:
        if prev is not None:
            while a - prev > math.pi:
                a -= 2 * math.pi
            while a - prev < -math.pi:
                a += 2 * math.pi
        out.append(a)
        prev = a
    return out


def diagnose(trainer, policy):
    weave_sq, weave_n, bias_sq, bias_n, err_sq, err_n = 0.0, 0, 0.0, 0, 0.0, 0
    astern = []
    with tempfile.TemporaryDirectory() as tmp:
        for s in SCENARIOS:
            rows = trace(trainer, policy, s, tmp)
            if len(rows) < 2:
                continue
            dt = float(rows[1]["t"]) - float(rows[0]["t"])
            half = max(1, int(round(WINDOW_S / dt / 2)))
            psi = [math.degrees(a) for a in unwrap([float(r["L_psi"]) for r in rows])]
            for i in range(half, len(psi) - half):
                mean = sum(psi[i - half : i + half + 1]) / (2 * half + 1)
                weave_sq += (psi[i] - mean) ** 2
                weave_n += 1
            for f, sign in (("F1", 1.0), ("F2", -1.0)):
                e = [float(r[f"{f}_angle_err_deg"]) for r in rows]
                bias_sq += (sum(e) / len(e)) ** 2
                astern.append(sign * sum(e) / len(e))
                bias_n += 1
                err_sq += sum(x * x for x in e)
                err_n += len(e)
    rms = lambda sq, n: math.sqrt(sq / n) if n else float("nan")
    return {
        "policy": policy,
        "leader_weave_deg": rms(weave_sq, weave_n),
        "follower_bias_deg": rms(bias_sq, bias_n),
        "follower_angle_rms_deg": rms(err_sq, err_n),
        "follower_astern_deg": sum(astern) / len(astern) if astern else float("nan"),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trainer", default=os.environ.get("SHOAL_TRAINER", "trainer"))
    ap.add_argument("policies", nargs="+")
    a = ap.parse_args()
    print(json.dumps({"scenarios": SCENARIOS, "from_s": FORM_UP_S,
                      "policies": [diagnose(a.trainer, p) for p in a.policies]}, indent=1))


if __name__ == "__main__":
    main()
