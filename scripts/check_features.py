#!/usr/bin/env python3
"""Fails when the Python package (python/) would build a shared dependency with other features
than the root crate does: then `maturin build` compiles a second copy of burn and its stack.

Compares, for every package in both dependency trees, the features `cargo tree` resolves.
Usage: python3 scripts/check_features.py   (from the repository root)
"""
import subprocess
import sys


def features(package):
    out = subprocess.run(
        ["cargo", "tree", "-p", package, "-e", "normal,build", "--target", "all",
         "--prefix", "none", "-f", "{p}|{f}"],
        check=True, capture_output=True, text=True).stdout
    found = {}
    for line in out.splitlines():
        line = line.replace(" (*)", "").strip()
        if "|" not in line:
            continue
        name, feats = line.split("|", 1)
        found.setdefault(name.strip(), set()).update(f for f in feats.split(",") if f)
    return found


def main():
    root, py = features("shoal"), features("shoal-py")
    forked = [(p, sorted(root[p] ^ py[p])) for p in sorted(set(root) & set(py)) if root[p] != py[p]]
    for p, diff in forked:
        print(f"check_features: {p} differs in {diff} between shoal and shoal-py", file=sys.stderr)
    if forked:
        print("check_features: pin the features in the root Cargo.toml (see its comment)", file=sys.stderr)
        return 1
    print(f"check_features: {len(set(root) & set(py))} shared packages, the same features in both")
    return 0


if __name__ == "__main__":
    sys.exit(main())
