#!/usr/bin/env bash
# Builds the Python package into a venv (python/.venv) and runs its tests
# against the CLI binary that `cargo test --release` built.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=python/.venv
export PATH="$PWD/$venv/bin:$PATH"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
# onnx builds the ONNX policies that `topocert falsify --policy` runs;
# ray runs examples/sweep.py on a local 2-CPU instance; junitparser reads
# the JUnit report of `verify --format junit` (test_gate.py); mypy checks
# the package's types (test_typing.py) and the package itself, below
"$venv/bin/pip" install -q --disable-pip-version-check "maturin>=1.9,<2" "pytest>=7" "gymnasium>=1.1" "numpy>=1.21" "onnx>=1.15" "ray>=2.9" "junitparser>=3.1" "mypy>=1.10"
# no build isolation: the maturin just installed builds it, into target/
"$venv/bin/pip" install -q --disable-pip-version-check --no-build-isolation --force-reinstall --no-deps ./python
test -x target/release/topocert || cargo build --release
"$venv/bin/python" -m mypy --strict --ignore-missing-imports --follow-imports=silent python/topocert/__init__.py python/topocert/documents.py
cd python/tests && "../../$venv/bin/python" -m pytest -q .
