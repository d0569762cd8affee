#!/usr/bin/env bash
# The ONNX export against trainer's own actors: exports both shipped policies as ONNX with N
# recorded observations per role (their own deterministic episodes, `trainer export --parity N`),
# installs onnxruntime and numpy into a throwaway virtual environment, runs every role's model on
# those observations and compares with trainer's actions: max |Δ| must be ≤ 1e-5. Also checks that
# contract.json describes as many observation elements as the models take, and that the
# safetensors-torch export (nn.Linear layout, read with the `safetensors` package into numpy)
# computes the same actions.
#   bash scripts/onnx_parity.sh [N]        (default 10000; needs PyPI)
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-10000}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/shoal-target}
cargo build --release --quiet
T=$CARGO_TARGET_DIR/release/trainer
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
python3 -m venv "$W/venv"
"$W/venv/bin/pip" install --quiet --disable-pip-version-check onnxruntime numpy safetensors
for a in 1 2; do
  "$T" export --run "policies/approach$a" --out "$W/approach$a" --format onnx --parity "$N" > /dev/null
  "$T" export --run "policies/approach$a" --out "$W/approach$a" --format safetensors-torch > /dev/null
done
"$W/venv/bin/python" - "$W" <<'PY'
import json, sys, pathlib
import numpy as np
import onnxruntime as ort
from safetensors.numpy import load_file

root = pathlib.Path(sys.argv[1])
worst = 0.0
for a in (1, 2):
    d = root / f"approach{a}"
    contract = json.loads((d / "contract.json").read_text())
    index = json.loads((d / "parity" / "parity.json").read_text())
    for role, info in index.items():
        rows, dim = info["rows"], info["obs_dim"]
        obs = np.fromfile(d / "parity" / f"{role}.obs.f32", dtype="<f4").reshape(rows, dim)
        want = np.fromfile(d / "parity" / f"{role}.act.f32", dtype="<f4").reshape(rows, 2)
        assert contract["roles"][role]["observation_size"] == dim, (a, role)
        sess = ort.InferenceSession(str(d / f"{role}.onnx"), providers=["CPUExecutionProvider"])
        got = sess.run(["action"], {"obs": obs})[0]
        diff = float(np.abs(got - want).max())
        t = load_file(str(d / f"{role}.torch.safetensors"))
        relu = lambda x: np.maximum(x, 0.0)
        h = relu(obs @ t["l1.weight"].T + t["l1.bias"])
        h = relu(h @ t["l2.weight"].T + t["l2.bias"])
        torch_like = np.tanh(h @ t["l3.weight"].T + t["l3.bias"])
        tdiff = float(np.abs(torch_like - want).max())
        worst = max(worst, diff, tdiff)
        print(f"approach {a} {role:6}: {rows} observations of {dim}, max |onnx - trainer| = {diff:.2e}, max |nn.Linear layout - trainer| = {tdiff:.2e}")
print(f"onnxruntime {ort.__version__}: worst max |Δ| = {worst:.2e} (bound 1e-5)")
sys.exit(0 if worst <= 1e-5 else 1)
PY
