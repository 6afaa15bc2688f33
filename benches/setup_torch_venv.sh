#!/usr/bin/env bash
# Creates benches/.venv-torch with PyTorch for CPU use by benches/torch_update.py.
#
# usage: bash benches/setup_torch_venv.sh        (TORCH_VERSION=x.y.z to pick another)
#
# Idempotent: if the venv already imports torch and multiplies on the CPU, it
# says so and does nothing. Otherwise it installs, saying what:
#   1. torch from PyPI with --no-deps, plus the small pure-Python packages it
#      imports (filelock, typing-extensions, sympy, networkx, jinja2, fsspec,
#      setuptools) and numpy;
#   2. only if that torch does not import: the NVIDIA runtime library wheels
#      that torch's own metadata names (cuda-toolkit[...], nvidia-*). PyPI's
#      Linux x86-64 torch wheels (every version, 1.13 on) link libtorch_cpu.so
#      itself against libcudart/libcupti, so torch cannot even be imported
#      without them; they are loaded but never used here (about 3 GiB).
#      triton and cuda-bindings (GPU compiler and Python bindings) are skipped.
set -euo pipefail

cd "$(dirname "$0")/.."
VENV=benches/.venv-torch
PY="$VENV/bin/python"
TORCH_VERSION="${TORCH_VERSION:-2.15.0}"
NEED_GIB=6

works() {
    "$PY" -c 'import torch; torch.randn(3) @ torch.randn(3); print(torch.__version__)' 2>/dev/null
}

if [ -x "$PY" ] && version="$(works)"; then
    echo "$VENV: torch $version imports and runs on the CPU; nothing to do."
    exit 0
fi

avail_gib=$(( $(df --output=avail -k . | tail -1) / 1024 / 1024 ))
echo "disk: ${avail_gib} GiB free here; this install needs up to ${NEED_GIB} GiB."
if [ "$avail_gib" -lt "$NEED_GIB" ]; then
    echo "not enough disk space; stopping." >&2
    exit 1
fi

if [ ! -x "$PY" ]; then
    echo "creating $VENV with $(python3 --version)"
    python3 -m venv "$VENV"
fi
PIP=("$PY" -m pip install --quiet --disable-pip-version-check --no-warn-conflicts)

echo "installing torch==$TORCH_VERSION (--no-deps) and filelock typing-extensions sympy networkx jinja2 fsspec setuptools numpy"
"${PIP[@]}" --no-deps "torch==$TORCH_VERSION"
"${PIP[@]}" filelock typing-extensions sympy networkx jinja2 fsspec "setuptools>=77.0.3" numpy

if ! version="$(works)"; then
    # The requirement lines of torch's metadata that bring shared libraries,
    # environment markers dropped (this script runs on Linux only).
    mapfile -t libs < <("$PY" - <<'EOF'
from importlib.metadata import requires
for req in requires("torch") or []:
    spec = req.split(";")[0].strip()
    if spec.startswith(("cuda-toolkit", "nvidia-")):
        print(spec)
EOF
)
    echo "torch does not import without its NVIDIA runtime libraries; installing: ${libs[*]}"
    "${PIP[@]}" "${libs[@]}"
    version="$(works)" || { echo "torch still does not import:" >&2; "$PY" -c 'import torch' >&2; exit 1; }
fi

echo "$VENV: torch $version ready ($(du -sh "$VENV" | cut -f1))."
