#!/usr/bin/env bash
# The Python package as a user gets it: a throwaway virtual environment, `pip install ./python`
# (maturin builds the extension against this checkout, reusing $CARGO_TARGET_DIR's build of the
# root crate and burn: scripts/check_features.py keeps their features equal), then its pytest
# suite, which also runs the CLI (`trainer rollout`, `simulate`, `export`) for the equality tests.
# SHOAL_PY_EXTRA names more packages to install (CI: "ray[tune]==2.61.0" for the sweep tests, which
# are skipped without Ray).
#   bash scripts/python_tests.sh [pytest args]       (needs PyPI)
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/shoal-target}
python3 scripts/check_features.py
cargo build --release --quiet            # the trainer binary the CLI-equality tests run
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
python3 -m venv "$W/venv"
"$W/venv/bin/pip" install --quiet --disable-pip-version-check -r python/requirements-ci.txt ${SHOAL_PY_EXTRA:-}
start=$(date +%s)
"$W/venv/bin/pip" install --quiet --disable-pip-version-check ./python
echo "python_tests: pip install ./python took $(( $(date +%s) - start )) s"
"$W/venv/bin/python" -m pytest -q python/tests "$@"
