"""Shared helpers: the repository root and the `trainer` binary the CLI-equality tests run."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def trainer():
    """The trainer binary: $SHOAL_TRAINER, else the release build in $CARGO_TARGET_DIR or
    target/ (built with `cargo build --release` if missing)."""
    exe = os.environ.get("SHOAL_TRAINER")
    if not exe:
        target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
        exe = target / "release" / "trainer"
        if not exe.exists():
            subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True)
    return str(exe)


def run(trainer, *args):
    out = subprocess.run([trainer, *map(str, args)], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout
