#!/usr/bin/env python3
"""Copies the small files a screen's numbers rest on into docs/results (issue 13): for each arm
NAME=RUN,RUN,... the runs' config.toml and validation.csv, and metrics.csv thinned to the rows at
multiples of --every steps (the 100-step log of a 165 000-step run is 1.2 MB), into
OUT/NAME/seed_S/ (S read from the run's config.toml).

    scripts/arm_evidence.py --out docs/results/paper_forward [--every 1000] A=RUN1,RUN2 B=...
"""
import argparse, csv, re, shutil
from pathlib import Path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--every", type=int, default=1000)
    ap.add_argument("groups", nargs="+", help="NAME=RUN,RUN,...")
    a = ap.parse_args()
    for g in a.groups:
        name, runs = g.split("=", 1)
        for run in map(Path, runs.split(",")):
            seed = re.search(r"^seed = (\d+)", (run / "config.toml").read_text(), re.M).group(1)
            dst = a.out / name / f"seed_{seed}"
            dst.mkdir(parents=True, exist_ok=True)
            for f in ("config.toml", "validation.csv"):
                shutil.copy(run / f, dst / f)
            with open(run / "metrics.csv") as src, open(dst / "metrics.csv", "w", newline="") as out:
                r = csv.reader(src)
                w = csv.writer(out)
                w.writerow(next(r))
                for row in r:
                    if int(row[0]) % a.every == 0:
                        w.writerow(row)
            print(dst)


if __name__ == "__main__":
    main()
