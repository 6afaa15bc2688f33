#!/usr/bin/env bash
# Creates benches/.venv-immrax with immrax 0.3.8 and jax 0.10.2 (CPU) for
# benches/immrax_pillar.py, the anchor of `topocert prove` (issue 29).
#
# usage: bash benches/setup_immrax_venv.sh
#
# Idempotent: if the venv already imports immrax at this version, it says
# so and does nothing.
set -euo pipefail

cd "$(dirname "$0")/.."
VENV=benches/.venv-immrax
if [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c 'import immrax, jax, importlib.metadata as m; assert m.version("immrax") == "0.3.8" and jax.__version__ == "0.10.2" and m.version("onnx") == "1.24.0"' 2>/dev/null; then
  echo "$VENV: immrax 0.3.8 and jax 0.10.2 are there"
  exit 0
fi
python3 -m venv "$VENV"
"$VENV/bin/pip" install --quiet "immrax==0.3.8" "jax==0.10.2" "jaxlib==0.10.2" "onnx==1.24.0"
"$VENV/bin/python" -c 'import immrax, jax; print("immrax", immrax.__name__, "jax", jax.__version__)'
