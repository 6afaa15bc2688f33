#!/usr/bin/env python3
"""Export a PyTorch policy to ONNX and falsify it with the CLI, without Python
in the loop: the form a CI job uses to gate a trained policy.

    pip install ./python torch onnx onnxscript stable-baselines3   # once
    cargo build --release                                          # the CLI
    python examples/export_onnx.py                    # an MLP cloned from the analytic controller
    python examples/export_onnx.py --sb3 runs/sb3-sac-pillar-point.zip   # examples/sb3_sac.py's policy

The exported model has one input `obs` (n x obs_dim float32, the
observation of topocert.make_env, batch size free) and one output `action`
(n x 2, in [-1, 1]). Then

    topocert falsify specs/pillar-point.toml --policy policy.onnx

sweeps X_init with it in closed loop and bisects to the start where it
fails. Exit code: the CLI's (0 a failing start was found, 1 none, 2 bad input).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch

import topocert

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from analytic import lane_controller  # noqa: E402
from sweep import default_cli  # noqa: E402


def clone_analytic(spec: str, steps: int, seed: int) -> torch.nn.Module:
    """An MLP (obs_dim -> 64 -> 64 -> 2, tanh out) fitted to the analytic lane
    controller on observations from its own rollouts and from uniformly
    drawn states of the box."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    teacher = lane_controller()
    vec = topocert.make_vec_env(spec, 256)
    obs, _ = vec.reset(seed=seed)
    seen = [obs]
    for _ in range(60):
        obs, *_ = vec.step(teacher(obs) + rng.normal(0.0, 0.3, (256, 2)))
        seen.append(obs)
    wide = rng.uniform(-1.0, 1.0, (20000, obs.shape[1])).astype(np.float32)
    x = torch.from_numpy(np.concatenate(seen + [wide]).astype(np.float32))
    y = torch.from_numpy(teacher(x.numpy()).astype(np.float32))
    net = torch.nn.Sequential(
        torch.nn.Linear(x.shape[1], 64), torch.nn.Tanh(),
        torch.nn.Linear(64, 64), torch.nn.Tanh(),
        torch.nn.Linear(64, 2), torch.nn.Tanh(),
    )
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    for i in range(steps):
        idx = torch.randint(0, x.shape[0], (1024,))
        loss = torch.nn.functional.mse_loss(net(x[idx]), y[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        err = (net(x) - y).abs().max().item()
    print(f"cloned the analytic controller: {steps} Adam steps, largest action error {err:.3f}")
    return net


class Sb3Actor(torch.nn.Module):
    """The deterministic action of a Stable-Baselines3 SAC actor."""

    def __init__(self, actor):
        super().__init__()
        self.actor = actor

    def forward(self, obs):
        return self.actor(obs, deterministic=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default=str(ROOT / "specs" / "pillar-point.toml"))
    ap.add_argument("--sb3", type=Path, help="a Stable-Baselines3 SAC model (.zip) to export")
    ap.add_argument("--steps", type=int, default=3000, help="Adam steps of the cloned MLP")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("policy.onnx"))
    ap.add_argument("--cli", default=default_cli(), help="the topocert binary")
    ap.add_argument("--no-falsify", action="store_true", help="only export")
    ap.add_argument("--io-sample", type=Path,
                    help="also write PyTorch's actions on 64 fixed observations here (JSON), to test a runtime against")
    a = ap.parse_args(argv)

    if a.sb3:
        from stable_baselines3 import SAC

        net = Sb3Actor(SAC.load(a.sb3, device="cpu").policy.actor)
    else:
        net = clone_analytic(a.spec, a.steps, a.seed)
    net.eval()
    obs_dim = topocert.make_env(a.spec).observation_space.shape[0]
    example = torch.zeros(1, obs_dim)
    torch.onnx.export(
        net, (example,), str(a.out), input_names=["obs"], output_names=["action"],
        dynamic_axes={"obs": {0: "n"}, "action": {0: "n"}}, dynamo=False,
    )
    print(f"wrote {a.out} ({a.out.stat().st_size} bytes)")
    if a.io_sample:
        obs = np.random.default_rng(12345).uniform(-1.2, 1.2, (64, obs_dim)).astype(np.float32)
        with torch.no_grad():
            act = net(torch.from_numpy(obs)).numpy()
        doc = {"model": a.out.name, "torch": torch.__version__, "obs": obs.tolist(), "action": act.tolist()}
        a.io_sample.write_text(json.dumps(doc) + "\n")
        print(f"wrote {a.io_sample}")
    if a.no_falsify:
        return 0
    if not a.cli:
        ap.error("no topocert binary: put it on PATH, build it (cargo build --release) or pass --cli")
    cmd = [a.cli, "falsify", a.spec, "--policy", str(a.out)]
    print("$ " + " ".join(cmd), flush=True)
    return subprocess.run(cmd).returncode


if __name__ == "__main__":
    sys.exit(main())
