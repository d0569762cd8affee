#!/usr/bin/env bash
# Installs JAX into a throwaway virtual environment (never a dependency of the tests) and times
# the same-shaped TD3 update as `trainer bench --learner`. Usage: bash benches/jax_td3_peer.sh
set -euo pipefail
venv="$(mktemp -d)/venv"
python3 -m venv "$venv"
"$venv/bin/pip" install -q "jax[cpu]" optax
echo "| batch | device | agents at once | updates/s (all agents) | wall ms per update |"
echo "|---:|---|---:|---:|---:|"
"$venv/bin/python" "$(dirname "$0")/jax_td3_peer.py"
rm -rf "$(dirname "$venv")"
