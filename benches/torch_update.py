#!/usr/bin/env python3
"""Time one training update of MUPO, SAC and DSAC-T in PyTorch on the CPU, at
the paper's sizes, as the reference for the Rust (candle) implementation.

usage: python benches/torch_update.py --threads 1 2 --iters 20 --repeats 5 [--precision f32 bf16] [--json out.json]
(run `bash benches/setup_torch_venv.sh` first and use benches/.venv-torch/bin/python)

Sizes. Observation x in R^14, action u in [-1, 1]^2 (tanh of a Gaussian
sample y), batch B = 256, float32. Every network is an MLP with 3 hidden layers
of 256 and exact (erf) GELU. Adam, betas (0.99, 0.999), no weight decay, lr
1e-3; log_alpha (init 1.0) has its own Adam with lr 2e-4; target entropy -2;
gamma 0.99; Polyak tau 0.05. One fixed random batch (x, u, r, x', d) is reused
by every update of every algorithm.

Densities. A tanh-Gaussian with pre-tanh sample y = m + s * eps has
  log pi(u) = sum_d [log N(y_d; m_d, s_d) - log(1 - tanh(y_d)^2)],
with log(1 - tanh(y)^2) = 2 (log 2 - y - softplus(-2y)); log s is clamped to
[-20, 2]. The MUPO mixture has gate probabilities g = softmax(clamp(logits,
-10, 10)) over k = 2 components, and
  log pi(u) = logsumexp_i [log g_i + sum_d log N(y_d; m_id, s_id)] - sum_d log(1 - tanh(y_d)^2).

DSAC-T critic (MUPO and DSAC). Critics Q_j(x, u) -> (q_j, s_j), with
s_j = exp(clamp(log_std, -0.1, 4)). Next action u' ~ pi(.|x') from the current
policy (a component drawn from g, then a reparameterized sample of it), no grad.
From the target critics (m_j', s_j') at (x', u') and z_j ~ N(0, 1) clamped to [-3, 3]:
  q_next        = min(m1', m2'),
  q_next_sample = m1' + z1 s1' if m1' < m2' else m2' + z2 s2',
  target_q      = r + gamma (1 - d) (q_next        - alpha log pi(u'|x')),
  target_sample = r + gamma (1 - d) (q_next_sample - alpha log pi(u'|x')).
With q, s detached written q^, s^, bound_j = q^_j + clamp(target_sample - q^_j,
-3 s^_j, 3 s^_j), running mean_std_j <- 0.95 mean_std_j + 0.05 mean(s^_j) (the
first batch's mean at the start), bias b = 0.1:
  loss_j = (mean_std_j^2 + b) mean[ -(target_q - q^_j) / (s^_j^2 + b) q_j
                                    - ((q^_j - bound_j)^2 - s^_j^2) / (s^_j^3 + b) s_j ],
and one Adam step on both critics for loss_1 + loss_2.

MUPO policy. Gate net x -> 2 logits; sub-policy net x -> (m_i, log s_i) for
each component and action dimension (8 outputs), every Linear layer spectrally
normalized (one power iteration per forward). Per component a reparameterized
sample a_i with log density lp_i, Q_i = min(q1, q2)(x, a_i) (critics frozen):
  actor    = mean_batch sum_i g_i (alpha lp_i - Q_i),
  gate_reg = 0.5 |mean(logits)| + (mean(logits^2) if that exceeds 25),
  grid     = mean_batch relu(min_i ||tanh(m_i) - u*||^2 - 2/64),
where u* is the argmax of q1 (no grad) over a 9 x 9 grid of actions in
[-1, 1]^2 for every state (B * 81 critic rows; 2/64 is the squared distance
from a grid cell's centre to its corner). One Adam step on gate and sub-policy
for actor + gate_reg + 1.0 * grid, one on log_alpha for
  alpha_loss = -log_alpha mean(sum_i g_i lp_i + target_entropy) (the factor detached),
then the Polyak update of the target critics and the target policy (the
target policy is maintained but never evaluated: u' comes from the current one).
  mupo-reference: the policy and alpha losses and their gradients on every
    iteration, the steps and Polyak update on every second one (as the
    published implementation does);
  mupo-lean: the policy part only on every second iteration.

SAC. Critics output the mean only; target r + gamma (1 - d) (min(Q1', Q2')(x', u')
- alpha log pi(u'|x')), loss MSE(Q1, target) + MSE(Q2, target). Every second
iteration: actor = mean(alpha log pi(a|x) - min(Q1, Q2)(x, a)), the alpha loss
above with one component, Polyak update of the target critics.

DSAC. The DSAC-T critic above with SAC's single tanh-Gaussian policy; every
second iteration SAC's actor and alpha steps (Q = min of the critics' means)
and the Polyak update of the target critics and the target policy.

Timing. For each thread count (torch.set_num_threads), each algorithm gets
fresh networks (same seed), a warm-up of one cycle, then --repeats runs of
--iters iterations (an even number, so each run holds whole two-iteration
cycles); ms per update = run time / iters, median (and min) over the runs.
"grid pass" times grid_best_actions alone (the B * 81-row q1 pass and argmax).

Precision. `--precision bf16` runs every update (forward, backward and the
optimizer steps) under torch.autocast("cpu", dtype=torch.bfloat16): the
Linear layers and matrix products compute in bfloat16 with float32
accumulation through oneDNN, which uses this CPU's AMX tiles and AVX-512 BF16
(`cpu_capability` and `amx` in the output say what it found); parameters,
Adam moments and the losses' reductions stay float32. This is PyTorch's
strongest CPU form of the same update, the peer for a reduced-precision
kernel.
"""
import argparse
import contextlib
import copy
import itertools
import json
import math
import os
import platform
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F
from torch.nn.utils.parametrizations import spectral_norm

OBS, ACT, HIDDEN, K, BATCH = 14, 2, 256, 2, 256
GAMMA, TAU = 0.99, 0.05
LR, ALPHA_LR, BETAS = 1e-3, 2e-4, (0.99, 0.999)
LOG_ALPHA_INIT, TARGET_ENTROPY = 1.0, -float(ACT)
CRITIC_LOG_STD = (-0.1, 4.0)
POLICY_LOG_STD = (-20.0, 2.0)
GATE_CLAMP = 10.0
DSAC_BIAS, DSAC_TAU_B, DSAC_CLIP = 0.1, 0.05, 3.0
GRID_N, GRID_LAMBDA, GRID_TOL = 9, 1.0, 2.0 / 64
GATE_REG_THRESHOLD = 25.0
LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)

_axis = torch.linspace(-1.0, 1.0, GRID_N)
GRID = torch.cartesian_prod(_axis, _axis)  # (81, 2)


def mlp(n_in, n_out, spectral=False):
    """n_in -> 256 -> 256 -> 256 -> n_out with GELU between the Linear layers."""
    dims = [n_in, HIDDEN, HIDDEN, HIDDEN, n_out]
    layers = []
    for i, (a, b) in enumerate(zip(dims[:-1], dims[1:])):
        linear = nn.Linear(a, b)
        layers.append(spectral_norm(linear) if spectral else linear)
        if i < len(dims) - 2:
            layers.append(nn.GELU())
    return nn.Sequential(*layers)


def gauss_logp(y, mean, log_std):
    return -0.5 * ((y - mean) / log_std.exp()) ** 2 - log_std - LOG_SQRT_2PI


def tanh_log_det(y):
    """log(1 - tanh(y)^2), computed stably."""
    return 2.0 * (math.log(2.0) - y - F.softplus(-2.0 * y))


class Critic(nn.Module):
    """Q(x, u): the mean (SAC), or the mean and std (DSAC-T), each (B, 1)."""

    def __init__(self, distributional):
        super().__init__()
        self.distributional = distributional
        self.net = mlp(OBS + ACT, 2 if distributional else 1)

    def forward(self, obs, act):
        out = self.net(torch.cat([obs, act], dim=-1))
        if not self.distributional:
            return out
        mean, log_std = out.chunk(2, dim=-1)
        return mean, log_std.clamp(*CRITIC_LOG_STD).exp()

    def mean(self, obs, act):
        return self(obs, act)[0] if self.distributional else self(obs, act)


class GaussPolicy(nn.Module):
    """SAC/DSAC policy: x -> reparameterized tanh-Gaussian action and its log density (B, 1)."""

    def __init__(self):
        super().__init__()
        self.net = mlp(OBS, 2 * ACT)

    def forward(self, obs):
        mean, log_std = self.net(obs).chunk(2, dim=-1)
        log_std = log_std.clamp(*POLICY_LOG_STD)
        y = mean + log_std.exp() * torch.randn_like(mean)
        logp = (gauss_logp(y, mean, log_std) - tanh_log_det(y)).sum(-1, keepdim=True)
        return torch.tanh(y), logp


class MixturePolicy(nn.Module):
    """MUPO policy: x -> raw gate logits (B, K), log g (B, K), means and log stds (B, K, ACT)."""

    def __init__(self):
        super().__init__()
        self.gate = mlp(OBS, K)
        self.sub = mlp(OBS, K * 2 * ACT, spectral=True)

    def forward(self, obs):
        logits = self.gate(obs)
        log_g = F.log_softmax(logits.clamp(-GATE_CLAMP, GATE_CLAMP), dim=-1)
        mean, log_std = self.sub(obs).view(-1, K, 2 * ACT).chunk(2, dim=-1)
        return logits, log_g, mean, log_std.clamp(*POLICY_LOG_STD)

    def sample(self, obs):
        """An action from the mixture and its mixture log density (B, 1)."""
        _, log_g, mean, log_std = self(obs)
        comp = torch.multinomial(log_g.exp(), 1)[:, :, None].expand(-1, 1, ACT)
        m, ls = mean.gather(1, comp).squeeze(1), log_std.gather(1, comp).squeeze(1)
        y = m + ls.exp() * torch.randn_like(m)
        comp_logp = gauss_logp(y[:, None], mean, log_std).sum(-1)
        logp = torch.logsumexp(log_g + comp_logp, dim=-1, keepdim=True)
        return torch.tanh(y), logp - tanh_log_det(y).sum(-1, keepdim=True)


@contextlib.contextmanager
def frozen(*modules):
    """Record no gradient for these modules' parameters (the critics in the actor loss)."""
    params = [p for m in modules for p in m.parameters()]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


def grid_best_actions(q1, obs):
    """Per state, the action of the 9 x 9 grid with the largest q1 mean (no grad), (B, ACT)."""
    with torch.no_grad():
        b = obs.shape[0]
        x = obs[:, None].expand(b, GRID.shape[0], OBS).reshape(-1, OBS)
        u = GRID.expand(b, -1, -1).reshape(-1, ACT)
        q = q1.mean(x, u).view(b, -1)
        return GRID[q.argmax(dim=1)]


def make_batch():
    g = torch.Generator().manual_seed(1)
    obs = torch.randn(BATCH, OBS, generator=g)
    act = torch.rand(BATCH, ACT, generator=g) * 2 - 1
    rew = torch.randn(BATCH, 1, generator=g)
    next_obs = torch.randn(BATCH, OBS, generator=g)
    done = (torch.rand(BATCH, 1, generator=g) < 0.05).float()
    return obs, act, rew, next_obs, done


def adam(params, lr=LR):
    return torch.optim.Adam(params, lr=lr, betas=BETAS, weight_decay=0.0)


class Agent:
    """Twin critics with targets, a policy (with a target copy if asked), log_alpha, optimizers."""

    def __init__(self, batch, policy, distributional, target_policy):
        self.batch = batch
        self.q1, self.q2 = Critic(distributional), Critic(distributional)
        self.policy = policy
        self.log_alpha = torch.tensor(LOG_ALPHA_INIT, requires_grad=True)
        self.q_opt = adam(itertools.chain(self.q1.parameters(), self.q2.parameters()))
        self.pi_opt = adam(policy.parameters())
        self.alpha_opt = adam([self.log_alpha], lr=ALPHA_LR)
        self.polyak_pairs = []
        self.q1_t, self.q2_t = self.target(self.q1), self.target(self.q2)
        self.policy_t = self.target(policy) if target_policy else None
        self.mean_std = [None, None]

    def target(self, net):
        copy_ = copy.deepcopy(net).requires_grad_(False)
        self.polyak_pairs += zip(net.parameters(), copy_.parameters())
        return copy_

    def alpha(self):
        return self.log_alpha.exp().detach()

    def step(self, opt, loss):
        opt.zero_grad()
        loss.backward()
        opt.step()

    def polyak(self):
        with torch.no_grad():
            for p, p_t in self.polyak_pairs:
                p_t.lerp_(p, TAU)

    def dsac_critic_loss(self, next_act, next_logp):
        """loss_1 + loss_2 of the DSAC-T critic (module docstring); updates mean_std."""
        obs, act, rew, next_obs, done = self.batch
        with torch.no_grad():
            (m1, s1), (m2, s2) = self.q1_t(next_obs, next_act), self.q2_t(next_obs, next_act)
            z1 = torch.randn_like(m1).clamp(-DSAC_CLIP, DSAC_CLIP)
            z2 = torch.randn_like(m2).clamp(-DSAC_CLIP, DSAC_CLIP)
            q_next = torch.min(m1, m2)
            q_next_sample = torch.where(m1 < m2, m1 + z1 * s1, m2 + z2 * s2)
            discount = GAMMA * (1.0 - done)
            soft = self.alpha() * next_logp
            target_q = rew + discount * (q_next - soft)
            target_sample = rew + discount * (q_next_sample - soft)
        loss = 0.0
        for j, critic in enumerate((self.q1, self.q2)):
            q, s = critic(obs, act)
            q_d, s_d = q.detach(), s.detach()
            ms = self.mean_std[j]
            ms = s_d.mean() if ms is None else (1 - DSAC_TAU_B) * ms + DSAC_TAU_B * s_d.mean()
            self.mean_std[j] = ms
            bound = q_d + torch.clamp(target_sample - q_d, -DSAC_CLIP * s_d, DSAC_CLIP * s_d)
            mean_grad = -(target_q - q_d) / (s_d**2 + DSAC_BIAS)
            std_grad = -((q_d - bound) ** 2 - s_d**2) / (s_d**3 + DSAC_BIAS)
            loss = loss + (ms**2 + DSAC_BIAS) * (mean_grad * q + std_grad * s).mean()
        return loss

    def gauss_policy_losses(self):
        """SAC/DSAC actor and alpha losses at the batch states."""
        obs = self.batch[0]
        a, logp = self.policy(obs)
        with frozen(self.q1, self.q2):
            q = torch.min(self.q1.mean(obs, a), self.q2.mean(obs, a))
        actor = (self.alpha() * logp - q).mean()
        alpha_loss = -(self.log_alpha * (logp + TARGET_ENTROPY).detach()).mean()
        return actor, alpha_loss

    def apply_policy(self, actor, alpha_loss):
        self.step(self.pi_opt, actor)
        self.step(self.alpha_opt, alpha_loss)
        self.polyak()


class Mupo(Agent):
    def __init__(self, batch, lean):
        super().__init__(batch, MixturePolicy(), distributional=True, target_policy=True)
        self.lean = lean

    def policy_losses(self):
        obs = self.batch[0]
        logits, log_g, mean, log_std = self.policy(obs)
        g = log_g.exp()
        y = mean + log_std.exp() * torch.randn_like(mean)
        lp = (gauss_logp(y, mean, log_std) - tanh_log_det(y)).sum(-1)  # (B, K)
        x = obs[:, None].expand(-1, K, -1).reshape(-1, OBS)
        a = torch.tanh(y).reshape(-1, ACT)
        with frozen(self.q1, self.q2):
            q = torch.min(self.q1.mean(x, a), self.q2.mean(x, a)).view(-1, K)
            best = grid_best_actions(self.q1, obs)
        actor = (g * (self.alpha() * lp - q)).sum(-1).mean()
        sq = logits.pow(2).mean()
        gate_reg = 0.5 * logits.mean().abs() + torch.where(sq > GATE_REG_THRESHOLD, sq, 0.0)
        dist2 = (torch.tanh(mean) - best[:, None]).pow(2).sum(-1)  # (B, K)
        grid = F.relu(dist2.min(dim=-1).values - GRID_TOL).mean()
        alpha_loss = -(self.log_alpha * ((g * lp).sum(-1) + TARGET_ENTROPY).detach()).mean()
        return actor + gate_reg + GRID_LAMBDA * grid, alpha_loss

    def update(self, it):
        with torch.no_grad():
            next_act, next_logp = self.policy.sample(self.batch[3])
        self.step(self.q_opt, self.dsac_critic_loss(next_act, next_logp))
        apply = it % 2 == 1
        if self.lean and not apply:
            return
        self.pi_opt.zero_grad()
        self.alpha_opt.zero_grad()
        policy_loss, alpha_loss = self.policy_losses()
        (policy_loss + alpha_loss).backward()  # disjoint parameters: one backward for both
        if apply:
            self.pi_opt.step()
            self.alpha_opt.step()
            self.polyak()


class Sac(Agent):
    def __init__(self, batch):
        super().__init__(batch, GaussPolicy(), distributional=False, target_policy=False)

    def update(self, it):
        obs, act, rew, next_obs, done = self.batch
        with torch.no_grad():
            next_act, next_logp = self.policy(next_obs)
            q_next = torch.min(self.q1_t(next_obs, next_act), self.q2_t(next_obs, next_act))
            target = rew + GAMMA * (1.0 - done) * (q_next - self.alpha() * next_logp)
        loss = F.mse_loss(self.q1(obs, act), target) + F.mse_loss(self.q2(obs, act), target)
        self.step(self.q_opt, loss)
        if it % 2 == 1:
            self.apply_policy(*self.gauss_policy_losses())


class Dsac(Agent):
    def __init__(self, batch):
        super().__init__(batch, GaussPolicy(), distributional=True, target_policy=True)

    def update(self, it):
        with torch.no_grad():
            next_act, next_logp = self.policy(self.batch[3])
        self.step(self.q_opt, self.dsac_critic_loss(next_act, next_logp))
        if it % 2 == 1:
            self.apply_policy(*self.gauss_policy_losses())


ALGORITHMS = {
    "mupo-reference": lambda batch: Mupo(batch, lean=False),
    "mupo-lean": lambda batch: Mupo(batch, lean=True),
    "sac": Sac,
    "dsac": Dsac,
}


def summarize(ms):
    return {"median_ms": statistics.median(ms), "min_ms": min(ms), "runs_ms": ms}


def precision_context(precision):
    """float32 as written, or bfloat16 autocast on the CPU."""
    if precision == "bf16":
        return torch.autocast("cpu", dtype=torch.bfloat16)
    return contextlib.nullcontext()


def time_algorithm(make, batch, iters, repeats, precision="f32"):
    torch.manual_seed(0)
    agent = make(batch)
    with precision_context(precision):
        for it in range(2):  # warm-up: one two-iteration cycle
            agent.update(it)
        runs = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for it in range(iters):
                agent.update(it)
            runs.append((time.perf_counter() - t0) / iters * 1e3)
    return summarize(runs)


def time_grid(batch, iters, repeats, precision="f32"):
    torch.manual_seed(0)
    q1, obs = Critic(distributional=True), batch[0]
    with precision_context(precision):
        grid_best_actions(q1, obs)
        runs = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(iters):
                grid_best_actions(q1, obs)
            runs.append((time.perf_counter() - t0) / iters * 1e3)
    return summarize(runs)


def machine_facts():
    config = torch.__config__.show()
    libs = [line.strip(" -") for line in config.splitlines()
            if "Math Kernel Library" in line or "MKL-DNN" in line or "OpenMP" in line]
    cpu, amx = "unknown", False
    with open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith("model name") and cpu == "unknown":
                cpu = line.split(":", 1)[1].strip()
            if line.startswith("flags"):
                amx = "amx_bf16" in line.split()
                break
    return {
        "torch": torch.__version__,
        "python": platform.python_version(),
        "mkl": torch.backends.mkl.is_available(),
        "mkldnn": torch.backends.mkldnn.is_available(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "amx_bf16": amx,
        "libraries": libs,
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "loadavg_at_start": os.getloadavg(),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--iters", type=int, default=20, help="iterations per run (even)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--precision", nargs="+", choices=["f32", "bf16"], default=["f32"],
                    help="f32, and/or bf16 autocast (oneDNN: AMX / AVX-512 BF16)")
    ap.add_argument("--json", help="also write the results here")
    args = ap.parse_args()
    if args.iters < 2 or args.iters % 2:
        ap.error("--iters must be a positive even number (whole two-iteration cycles)")

    facts = machine_facts()
    batch = make_batch()
    results = {}
    for threads in args.threads:
        torch.set_num_threads(threads)
        row = {}
        for prec in args.precision:
            tag = "" if prec == "f32" else " bf16"
            for name, make in ALGORITHMS.items():
                row[name + tag] = time_algorithm(make, batch, args.iters, args.repeats, prec)
            row["grid pass" + tag] = time_grid(batch, args.iters, args.repeats, prec)
        results[str(threads)] = row

    print(f"torch {facts['torch']} ({facts['cpu_capability']}, amx_bf16 {facts['amx_bf16']}); " + "; ".join(facts["libraries"]))
    print(f"CPU: {facts['cpu']} x {facts['cpu_count']}; load average at start {facts['loadavg_at_start']}")
    print(f"ms per update, median (min) of {args.repeats} runs of {args.iters} iterations, batch {BATCH}")
    names = list(results[str(args.threads[0])])
    header = f"{'':21}" + "".join(f"{f'{t} thread' + ('s' if t > 1 else ''):>18}" for t in args.threads)
    print(header)
    for name in names:
        cells = "".join(
            f"{results[str(t)][name]['median_ms']:>9.2f} ({results[str(t)][name]['min_ms']:6.2f})"
            for t in args.threads)
        print(f"{name:21}{cells}")

    if args.json:
        out = {"machine": facts,
               "config": {"iters": args.iters, "repeats": args.repeats, "batch": BATCH,
                          "precision": args.precision,
                          "obs": OBS, "act": ACT, "hidden": [HIDDEN] * 3, "components": K},
               "results_ms_per_update": results}
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
