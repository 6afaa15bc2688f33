#!/usr/bin/env bash
# Creates benches/.venv-safety with Safety-Gymnasium 1.0.0 for
# benches/safety_gym_steps.py. It needs Python 3.10: safety-gymnasium 1.0.0
# pins pygame 2.1.0 (no wheel for 3.11, and its source build needs SDL2
# headers) and its dataclasses use mutable defaults that Python 3.11 refuses.
#
# usage: bash benches/setup_safety_venv.sh        (PYTHON310=/path/to/python3.10)
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=benches/.venv-safety
PY=${PYTHON310:-$(command -v python3.10 || true)}
if [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c "import safety_gymnasium" 2>/dev/null; then
  echo "$VENV already imports safety_gymnasium"
  exit 0
fi
if [ -z "$PY" ]; then
  echo "error: Python 3.10 is needed (set PYTHON310); safety-gymnasium 1.0.0 does not run on 3.11" >&2
  exit 2
fi
"$PY" -m venv "$VENV"
"$VENV/bin/pip" install -q --disable-pip-version-check "safety-gymnasium==1.0.0"
"$VENV/bin/python" -c "import safety_gymnasium; safety_gymnasium.make('SafetyPointGoal1-v0').reset(seed=0); print('ok')"
