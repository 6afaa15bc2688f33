#!/usr/bin/env python3
"""The anchor of issue 29: immrax on the same closed loop as `topocert prove`
(specs/pillar-point.toml with the committed SAC or MUPO policy), at equal
splitting depth, for benches/README.md.

    bash benches/setup_immrax_venv.sh
    benches/.venv-immrax/bin/python benches/immrax_pillar.py --policy sac --max-depth 18
    benches/.venv-immrax/bin/python benches/immrax_pillar.py --policy onnx --max-depth 12

`--policy onnx` is the PyTorch tanh MLP of tests/data/pillar-point-mlp.onnx
(Gemm and Tanh only: no GELU to register by hand, the loop immrax can
express as it is; topocert proves the same file with `prove --policy
tests/data/pillar-point-mlp.onnx`). Its last Tanh is the action.

The loop, in f64 (immrax's semantics; topocert's is the f32 network act runs):
the state (y, vy) of the point mass with x = 3 t; per step, immrax's `crown`
bounds of the next state (y', vy') as affine functions of (y, vy) over the
step's box, concretized to the next box. immrax has no GELU and no tanh rule,
so both are registered here as linear-bound rules of the same kind as its
sigmoid rule (a chord slope with intercepts that bound the function on the
interval; GELU's are found on a grid with a Lipschitz margin). The gate
(MUPO): where the crown bound of the logit difference does not fix the
argmax, both components are carried as branches (at most 8). A step is safe
when the hull of its two boxes keeps more than the pillar's radius from its
centre, and a piece is proven when every step is safe and the last box lies
in X_goal. Pieces: 16 equal ones, each unproven piece split in two down to
--max-depth, as `prove` does.
"""

from __future__ import annotations

import argparse
import json
import struct
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from jax import lax  # noqa: E402
from jax.extend.core import Primitive  # noqa: E402
from jax.interpreters import mlir  # noqa: E402
from immrax.inclusion import interval  # noqa: E402
from immrax.inclusion.linbp import LinearBound, linbp_registry  # noqa: E402
from immrax.neural import crown  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SQRT1_2 = 0.7071067811865476


def tensors(path: Path) -> dict:
    b = path.read_bytes()
    n = struct.unpack("<Q", b[:8])[0]
    head = json.loads(b[8 : 8 + n])
    out = {}
    for k, v in head.items():
        if k == "__metadata__":
            continue
        s, e = v["data_offsets"]
        out[k] = np.frombuffer(b[8 + n + s : 8 + n + e], dtype=np.float32).reshape(v["shape"]).astype(np.float64)
    return out


# --- GELU as a primitive with a linear-bound rule ---------------------------

def _gelu_np(x):
    from math import erf

    return 0.5 * x * (1.0 + np.vectorize(erf)(x * SQRT1_2))


gelu_p = Primitive("gelu_exact")
gelu_p.def_impl(lambda x: 0.5 * x * (1.0 + lax.erf(x * SQRT1_2)))
gelu_p.def_abstract_eval(lambda x: x)
mlir.register_lowering(
    gelu_p, mlir.lower_fun(lambda x: 0.5 * x * (1.0 + lax.erf(x * SQRT1_2)), multiple_results=False)
)


def gelu(x):
    return gelu_p.bind(x)


def _chord_rule(f, l, u, fl, fu, grid_f, lip):
    """Slope: the chord; intercepts: min and max of f(x) - a x on a grid of
    the interval, widened by the Lipschitz bound of f - a times the half step."""
    deg = jnp.abs(u - l) < 1e-12
    a = jnp.where(deg, 0.0, (fu - fl) / jnp.where(deg, 1.0, u - l))
    n = 33
    t = jnp.linspace(0.0, 1.0, n)
    xs = l[..., None] + (u - l)[..., None] * t
    g = grid_f(xs) - a[..., None] * xs
    h = (u - l) / (n - 1)
    slack = (lip + jnp.abs(a)) * h * 0.5 + 1e-12
    return a, jnp.min(g, -1) - slack, jnp.max(g, -1) + slack


def _apply(x: LinearBound, a, bl, bu, lo, hi):
    # a may be negative (GELU below -0.75): swap the sides of x's bound
    ap, an = jnp.clip(a, 0, None), jnp.clip(a, None, 0)
    lA = ap[..., None] * x.lA + an[..., None] * x.uA
    uA = ap[..., None] * x.uA + an[..., None] * x.lA
    lb = ap * x.lb + an * x.ub + bl
    ub = ap * x.ub + an * x.lb + bu
    return LinearBound(lA=lA, lb=lb, uA=uA, ub=ub, l=lo, u=hi)


def _gelu_rule(x, *, relu_mode, **kw):
    l, u = x.l, x.u
    g = lambda z: 0.5 * z * (1.0 + lax.erf(z * SQRT1_2))  # noqa: E731
    a, bl, bu = _chord_rule(None, l, u, g(l), g(u), g, 1.13)
    # concrete range: GELU's minimum is -0.17 at -0.75
    xs = l[..., None] + (u - l)[..., None] * jnp.linspace(0, 1, 33)
    gs = g(xs)
    lo = jnp.minimum(jnp.min(gs, -1) - 1.13 * (u - l) / 64, g(l))
    hi = jnp.max(gs, -1) + 1.13 * (u - l) / 64
    return _apply(x, a, bl, bu, lo, hi)


def _tanh_rule(x, *, relu_mode, **kw):
    l, u = x.l, x.u
    a, bl, bu = _chord_rule(None, l, u, jnp.tanh(l), jnp.tanh(u), jnp.tanh, 1.0)
    return _apply(x, a, bl, bu, jnp.tanh(l), jnp.tanh(u))


linbp_registry[gelu_p] = _gelu_rule
linbp_registry[lax.tanh_p] = _tanh_rule


# --- the networks -----------------------------------------------------------

def layers(t: dict, prefix: str, sn: float | None):
    out = []
    i = 0
    while f"{prefix}.layers.{i}.weight" in t:
        w, b = t[f"{prefix}.layers.{i}.weight"], t[f"{prefix}.layers.{i}.bias"]
        i += 1
        out.append([w, b])
    if sn is not None:
        per = sn ** (1.0 / len(out))
        for j, (w, b) in enumerate(out):
            u, v = t[f"{prefix}.layers.{j}.u"], t[f"{prefix}.layers.{j}.v"]
            sigma = float((u.T @ w @ v).item())
            out[j][0] = w * per / sigma
    return [(jnp.asarray(w), jnp.asarray(b)) for w, b in out]


def mlp(ls, x, act=None):
    for i, (w, b) in enumerate(ls):
        x = w @ x + b
        if i + 1 < len(ls):
            x = (act or gelu)(x)
    return x


def onnx_layers(path: Path):
    """The Gemm layers (transB = 1, torch.nn.Linear) of a Gemm/Tanh chain."""
    import onnx
    from onnx import numpy_helper

    m = onnx.load(str(path))
    init = {t.name: numpy_helper.to_array(t).astype(np.float64) for t in m.graph.initializer}
    out = []
    for n in m.graph.node:
        if n.op_type == "Gemm":
            out.append((jnp.asarray(init[n.input[1]]), jnp.asarray(init[n.input[2]])))
        elif n.op_type != "Tanh":
            raise SystemExit(f"{path}: {n.op_type} is not a Gemm/Tanh chain")
    return out


# --- the loop ---------------------------------------------------------------

DT, STEPS, RATE, AMAX, VMAX = 0.1, 33, 3.0, 1.69, 3.0
CX, EX, CY, EY, MS = 5.5, 6.5, 0.0, 5.0, 4.5
GX, GY = 9.9, 0.0


# the observation is affine in z = (y, vy): A z + b(k) (no slicing: immrax
# bounds dot products, not index operations)
OBS_A = jnp.array([[0, 0], [1 / EY, 0], [0, 0], [0, 1 / MS], [0, 0], [-1 / EY, 0]], dtype=jnp.float64)


def obs(k, z):
    x = RATE * DT * k
    b = jnp.array([(x - CX) / EX, -CY / EY, RATE / MS, 0.0, (GX - x) / EX, GY / EY])
    return OBS_A @ z + b


STEP_P = jnp.array([[1.0, DT], [0.0, 1.0]])
STEP_Q = jnp.array([0.5 * DT * DT, DT])


def make_steps(sub, gate, comp, tanh_mlp=False):
    """The next state (y', vy') at step k under component comp's mean (or,
    for the tanh MLP, its first output, already the action)."""

    def f(k):
        out = sub[-1][0].shape[0]
        sel = jnp.zeros((1, out)).at[0, comp * 4].set(1.0)

        def g(z):
            if tanh_mlp:
                acc = AMAX * jnp.tanh(sel @ mlp(sub, obs(k, z), jnp.tanh))
            else:
                m = sel @ mlp(sub, obs(k, z))
                acc = AMAX * jnp.tanh(m)
            return STEP_P @ z + STEP_Q * acc

        return g

    return f


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--policy", choices=("sac", "mupo", "onnx"), default="sac")
    ap.add_argument("--max-depth", type=int, default=18)
    ap.add_argument("--start-depth", type=int, default=4)
    a = ap.parse_args()
    if a.policy == "onnx":
        k, gate = 1, None
        sub = onnx_layers(ROOT / "tests/data/pillar-point-mlp.onnx")
        steps = [make_steps(sub, None, 0, tanh_mlp=True)]
    else:
        run = ROOT / "proofs/experiments/pillar-point-default" / a.policy / "checkpoint"
        t = tensors(run / "policy.safetensors")
        k = 2 if a.policy == "mupo" else 1
        sub = layers(t, "policy.sub", 2.0 if a.policy == "mupo" else None)
        gate = layers(t, "policy.gate", None) if k == 2 else None
        steps = [make_steps(sub, gate, c) for c in range(k)]
    bounders = {}

    def next_box(c, kk, lo, hi):
        key = (c, kk)
        if key not in bounders:
            bounders[key] = jax.jit(lambda l, h: crown(steps[c](kk))(interval(l, h))(interval(l, h)))
        r = bounders[key](lo, hi)
        return np.asarray(r.lower), np.asarray(r.upper)

    gate_fns = {}

    def gate_choice(kk, lo, hi):
        if gate is None:
            return [0]
        if kk not in gate_fns:
            diff = jnp.array([[1.0, -1.0]])
            d = lambda z: diff @ mlp(gate, obs(kk, z))  # noqa: E731
            gate_fns[kk] = jax.jit(lambda l, h: crown(d)(interval(l, h))(interval(l, h)))
        r = gate_fns[kk](lo, hi)
        dl, du = float(r.lower[0]), float(r.upper[0])
        # argmax of the clamped logits, ties to 0: 0 when l0 - l1 >= 0
        if dl > 0:
            return [0]
        if du < 0:
            return [1]
        return [0, 1]

    def safe(x0, x1, lo0, hi0, lo1, hi1):
        xl, xh = min(x0, x1), max(x0, x1)
        yl, yh = min(lo0[0], lo1[0]), max(hi0[0], hi1[0])
        dx = max(xl - 5.0, 0.0, 5.0 - xh)
        dy = max(yl - 0.0, 0.0, 0.0 - yh)
        return (dx * dx + dy * dy) ** 0.5 > 1.0 and yl > -5 and yh < 5

    def prove(s0, s1):
        boxes = [(np.array([-2 + 4 * s0, 0.0]), np.array([-2 + 4 * s1, 0.0]))]
        for kk in range(STEPS):
            nxt = []
            for lo, hi in boxes:
                for c in gate_choice(kk, lo, hi):
                    l2, h2 = next_box(c, kk, lo, hi)
                    if h2[1] > VMAX or l2[1] < -VMAX:
                        return False
                    if not safe(RATE * DT * kk, RATE * DT * (kk + 1), lo, hi, l2, h2):
                        return False
                    nxt.append((l2, h2))
            if len(nxt) > 8:
                return False
            boxes = nxt
        return all(9.6 <= RATE * DT * STEPS <= 10.2 and lo[0] >= -2 and hi[0] <= 2 for lo, hi in boxes)

    t0 = time.time()
    level = [(a.start_depth, i) for i in range(2 ** a.start_depth)]
    proven = 0.0
    bounded = 0
    while level:
        nxt = []
        for d, i in level:
            bounded += 1
            if prove(i / 2**d, (i + 1) / 2**d):
                proven += 0.5**d
            elif d < a.max_depth:
                nxt += [(d + 1, 2 * i), (d + 1, 2 * i + 1)]
        level = nxt
    print(json.dumps({"tool": "immrax 0.3.8", "policy": a.policy, "max_depth": a.max_depth,
                      "fraction": proven, "bounded": bounded, "seconds": round(time.time() - t0, 2)}))


if __name__ == "__main__":
    main()
