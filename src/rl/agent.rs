//! MUPO, SAC and DSAC: the policy (a mixture of tanh-squashed Gaussians,
//! one component for the baselines), twin critics (distributional DSAC-T
//! critics for MUPO and DSAC, plain ones for SAC), and one update.

use super::config::{Algo, FwdKl, Hyper, LOG_STD_MIN};
use super::nn::{Adam, Mlp};
use candle_core::{D, Device, Result, Tensor, Var};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

const GATE_CLAMP: f64 = 10.0;
const Q_LOG_STD_MIN: f64 = -0.1;
const Q_LOG_STD_MAX: f64 = 4.0;
const DSAC_BIAS: f64 = 0.1;
const HALF_LOG_2PI: f64 = 0.918_938_533_204_672_7;

/// A mixture of `k` tanh-squashed Gaussians over `d` action dimensions.
pub struct Policy {
    /// `k` logits (absent when k = 1).
    pub gate: Option<Mlp>,
    /// `k * 2d` outputs: per component the means then the log stds.
    pub sub: Mlp,
    pub k: usize,
    pub d: usize,
    /// Upper clamp of the log stds.
    pub log_std_max: f64,
    /// `Hyper::mode_blend`.
    pub mode_blend: Option<[f64; 2]>,
    /// Factor on the sub-policy's mean outputs (`Hyper::lipschitz` with
    /// `lipschitz_mean_only`, else 1).
    pub mean_scale: f64,
}

/// The policy's outputs for a batch.
pub struct Heads {
    /// Raw gate logits `[B, k]` (None for one component).
    pub logits: Option<Tensor>,
    /// `[B, k, d]`.
    pub mean: Tensor,
    /// `[B, k, d]`, clamped.
    pub log_std: Tensor,
}

impl Policy {
    pub fn heads(&self, obs: &Tensor, frozen: bool) -> Result<Heads> {
        let b = obs.dim(0)?;
        let out = self
            .sub
            .forward(obs, frozen)?
            .reshape((b, self.k, 2 * self.d))?;
        let mean = out.narrow(2, 0, self.d)?;
        let mean = if self.mean_scale == 1.0 {
            mean
        } else {
            (mean * self.mean_scale)?
        };
        let log_std = out
            .narrow(2, self.d, self.d)?
            .clamp(LOG_STD_MIN, self.log_std_max)?;
        let logits = match &self.gate {
            Some(g) => Some(g.forward(obs, frozen)?),
            None => None,
        };
        Ok(Heads {
            logits,
            mean,
            log_std,
        })
    }

    /// Gate probabilities `[B, k]` (ones for one component).
    pub fn gate_probs(&self, h: &Heads) -> Result<Tensor> {
        match &h.logits {
            None => Tensor::ones((h.mean.dim(0)?, 1), h.mean.dtype(), h.mean.device()),
            Some(l) => softmax(&l.clamp(-GATE_CLAMP, GATE_CLAMP)?),
        }
    }

    /// Plain numbers of a batch's heads: (gate probs, means, log stds), each
    /// flattened row-major.
    pub fn numbers(&self, obs: &Tensor) -> Result<(Vec<f32>, Vec<f32>, Vec<f32>)> {
        let h = self.heads(obs, true)?;
        let g = self.gate_probs(&h)?.flatten_all()?.to_vec1()?;
        let m = h.mean.flatten_all()?.to_vec1()?;
        let s = h.log_std.flatten_all()?.to_vec1()?;
        Ok((g, m, s))
    }

    /// Deterministic actions: tanh of the mean of the component with the
    /// largest gate probability (the first on ties), blended with the
    /// runner-up near gate ties as [`mode_action`] says, and that component.
    pub fn act(&self, obs: &Tensor) -> Result<(Vec<Vec<f64>>, Vec<usize>)> {
        let (g, m, _) = self.numbers(obs)?;
        let (k, d) = (self.k, self.d);
        let b = g.len() / k;
        let mut acts = Vec::with_capacity(b);
        let mut modes = Vec::with_capacity(b);
        for i in 0..b {
            let (a, c) = mode_action(
                &g[i * k..(i + 1) * k],
                &m[i * k * d..(i + 1) * k * d],
                self.mode_blend,
            );
            acts.push(a);
            modes.push(c);
        }
        Ok((acts, modes))
    }

    /// Samples one action per state from the mixture (component by the gate,
    /// then a reparameterized Gaussian, squashed), with the mixture's log
    /// density at it (tanh Jacobian included). No gradient.
    pub fn sample(&self, obs: &Tensor, rng: &mut ChaCha8Rng) -> Result<(Vec<f32>, Vec<f64>)> {
        let (g, m, s) = self.numbers(obs)?;
        let (k, d) = (self.k, self.d);
        let b = g.len() / k;
        let mut acts = Vec::with_capacity(b * d);
        let mut logp = Vec::with_capacity(b);
        let mut z = vec![0.0f64; d];
        for i in 0..b {
            let gi = &g[i * k..(i + 1) * k];
            let u: f32 = rng.random();
            let mut c = k - 1;
            let mut acc = 0.0;
            for (j, p) in gi.iter().enumerate() {
                acc += p;
                if u < acc {
                    c = j;
                    break;
                }
            }
            for (j, zj) in z.iter_mut().enumerate() {
                let e: f64 = StandardNormal.sample(rng);
                let idx = (i * k + c) * d + j;
                *zj = m[idx] as f64 + (s[idx] as f64).exp() * e;
            }
            let lp = mixture_log_density(
                gi,
                &m[i * k * d..(i + 1) * k * d],
                &s[i * k * d..(i + 1) * k * d],
                &z,
            );
            for zj in &z {
                acts.push(zj.tanh() as f32);
            }
            logp.push(lp);
        }
        Ok((acts, logp))
    }

    pub fn vars(&self) -> Vec<Var> {
        let mut v = self.sub.vars();
        if let Some(g) = &self.gate {
            v.extend(g.vars());
        }
        v
    }

    /// A copy with its own parameters (the behaviour policy).
    pub fn duplicate(&self) -> Result<Policy> {
        Ok(Policy {
            gate: match &self.gate {
                Some(g) => Some(g.duplicate()?),
                None => None,
            },
            sub: self.sub.duplicate()?,
            ..*self
        })
    }

    /// Named tensors (`prefix.sub...`, `prefix.gate...`).
    pub fn named(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut t = self.sub.named(&format!("{prefix}.sub"));
        if let Some(g) = &self.gate {
            t.extend(g.named(&format!("{prefix}.gate")));
        }
        t
    }

    /// Restores what [`Policy::named`] wrote.
    pub fn load(
        &mut self,
        prefix: &str,
        t: &std::collections::HashMap<String, Tensor>,
    ) -> Result<()> {
        self.sub.load(&format!("{prefix}.sub"), t)?;
        if let Some(g) = &mut self.gate {
            g.load(&format!("{prefix}.gate"), t)?;
        }
        Ok(())
    }
}

/// The deterministic action of one state from its gate probabilities `g`
/// (k) and pre-tanh means (k x d, row-major), and the argmax component c1
/// (the first on ties). With `blend = Some([lo, hi])` and the runner-up c2:
/// `dist = |tanh mu_c1 - tanh mu_c2| / 2` (the width of [-1, 1] is 2),
/// `gamma = clamp((dist - lo) / (hi - lo), 0, 1)`, `w = p1 + (1 - p1) gamma`,
/// and the action `w tanh mu_c1 + (1 - w) tanh mu_c2` (the published
/// `MixedTanGaussDistribution.mode`).
pub fn mode_action(g: &[f32], mean: &[f32], blend: Option<[f64; 2]>) -> (Vec<f64>, usize) {
    let k = g.len();
    let d = mean.len() / k.max(1);
    let mut c1 = 0;
    for j in 1..k {
        if g[j] > g[c1] {
            c1 = j;
        }
    }
    let squash = |c: usize| -> Vec<f64> {
        mean[c * d..(c + 1) * d]
            .iter()
            .map(|&x| (x as f64).tanh())
            .collect()
    };
    let a1 = squash(c1);
    let Some([lo, hi]) = blend else {
        return (a1, c1);
    };
    if k < 2 {
        return (a1, c1);
    }
    let mut c2 = usize::from(c1 == 0);
    for j in 0..k {
        if j != c1 && g[j] > g[c2] {
            c2 = j;
        }
    }
    let a2 = squash(c2);
    let dist = a1
        .iter()
        .zip(&a2)
        .map(|(x, y)| ((x - y) / 2.0).powi(2))
        .sum::<f64>()
        .sqrt();
    let gamma = ((dist - lo) / (hi - lo)).clamp(0.0, 1.0);
    let p1 = g[c1] as f64;
    let w = p1 + (1.0 - p1) * gamma;
    let a = a1
        .iter()
        .zip(&a2)
        .map(|(x, y)| w * x + (1.0 - w) * y)
        .collect();
    (a, c1)
}

/// Log density of the squashed mixture at the action `tanh(z)`: gate
/// probabilities `g` (k), means and log stds (k x d, row-major), with the
/// tanh Jacobian.
pub fn mixture_log_density(g: &[f32], mean: &[f32], log_std: &[f32], z: &[f64]) -> f64 {
    let d = z.len();
    let terms: Vec<f64> = g
        .iter()
        .enumerate()
        .map(|(c, &p)| {
            let mut lp = (p as f64).max(1e-30).ln();
            for (j, zj) in z.iter().enumerate() {
                let ls = log_std[c * d + j] as f64;
                let e = (zj - mean[c * d + j] as f64) / ls.exp();
                lp += -0.5 * e * e - ls - HALF_LOG_2PI;
            }
            lp
        })
        .collect();
    let mx = terms.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let mut lp = mx + terms.iter().map(|t| (t - mx).exp()).sum::<f64>().ln();
    for zj in z {
        lp -= tanh_log_jacobian(*zj);
    }
    lp
}

/// log(1 - tanh(z)^2), stably: 2 (log 2 - z - softplus(-2 z)).
pub fn tanh_log_jacobian(z: f64) -> f64 {
    let x = -2.0 * z;
    let softplus = x.max(0.0) + (-x.abs()).exp().ln_1p();
    2.0 * (std::f64::consts::LN_2 - z - softplus)
}

fn softmax(x: &Tensor) -> Result<Tensor> {
    let mx = x.max_keepdim(D::Minus1)?.detach();
    let e = x.broadcast_sub(&mx)?.exp()?;
    e.broadcast_div(&e.sum_keepdim(D::Minus1)?)
}

fn softplus(x: &Tensor) -> Result<Tensor> {
    x.relu()? + (x.abs()?.neg()?.exp()? + 1.0)?.log()?
}

/// Twin critics and their targets.
pub struct Critics {
    /// The mean networks (with the log std as a second output when the
    /// critics are distributional and not split).
    pub q: [Mlp; 2],
    pub target: [Mlp; 2],
    /// Split distributional critics: the log-std networks and their targets.
    pub log_std: Option<[Mlp; 2]>,
    pub target_log_std: Option<[Mlp; 2]>,
    pub distributional: bool,
}

/// The published soft bound of a critic's log std into
/// `[Q_LOG_STD_MIN, Q_LOG_STD_MAX]`: with `t = tanh(x / max(|min|, max))`,
/// `max * relu(t) - |min| * relu(-t)`.
pub fn soft_bound_log_std(x: &Tensor) -> Result<Tensor> {
    let den = Q_LOG_STD_MIN.abs().max(Q_LOG_STD_MAX);
    let t = (x / den)?.tanh()?;
    (t.relu()? * Q_LOG_STD_MAX)? - (t.neg()?.relu()? * Q_LOG_STD_MIN.abs())?
}

impl Critics {
    /// (means, stds) of critic `j` (its target with `target`) on a batch
    /// `[B, in]`; stds are None for plain critics.
    pub fn eval(
        &self,
        j: usize,
        target: bool,
        x: &Tensor,
        frozen: bool,
    ) -> Result<(Tensor, Option<Tensor>)> {
        let (net, ls) = if target {
            (&self.target[j], self.target_log_std.as_ref().map(|l| &l[j]))
        } else {
            (&self.q[j], self.log_std.as_ref().map(|l| &l[j]))
        };
        let out = net.forward(x, frozen)?;
        let mean = out.narrow(1, 0, 1)?.squeeze(1)?;
        if !self.distributional {
            return Ok((mean, None));
        }
        let log_std = match ls {
            Some(l) => soft_bound_log_std(&l.forward(x, frozen)?.squeeze(1)?)?,
            None => out
                .narrow(1, 1, 1)?
                .squeeze(1)?
                .clamp(Q_LOG_STD_MIN, Q_LOG_STD_MAX)?,
        };
        Ok((mean, Some(log_std.exp()?)))
    }

    /// The online networks' parameters (the critic optimizer's).
    pub fn vars(&self) -> Vec<Var> {
        let mut v = self.q[0].vars();
        v.extend(self.q[1].vars());
        if let Some(l) = &self.log_std {
            v.extend(l[0].vars());
            v.extend(l[1].vars());
        }
        v
    }

    /// Polyak averaging of every target network toward its online network.
    pub fn polyak(&self, tau: f64) -> Result<()> {
        for j in 0..2 {
            self.target[j].polyak(&self.q[j], tau)?;
            if let (Some(t), Some(l)) = (&self.target_log_std, &self.log_std) {
                t[j].polyak(&l[j], tau)?;
            }
        }
        Ok(())
    }
}

/// One training batch.
pub struct Batch {
    pub obs: Tensor,
    pub act: Tensor,
    pub rew: Vec<f32>,
    pub next: Tensor,
    /// 1 where the transition ended the episode by failure (no bootstrap).
    pub terminal: Vec<f32>,
}

/// Critic targets of one batch.
pub struct Targets {
    pub y: Vec<f64>,
    /// DSAC-T's sampled target (equal to `y` for SAC).
    pub y_sample: Vec<f64>,
}

/// The policy loss and what it reports.
pub struct ActorLoss {
    pub loss: Tensor,
    pub fwd_kl: Option<f64>,
    /// Mean over the batch of sum_i g_i log p(a_i), p the mixture or the
    /// component (`Hyper::mixture_entropy`), for the temperature.
    pub mean_logp: f64,
}

/// Loss values of one update (for logs).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Losses {
    pub critic: f64,
    pub actor: Option<f64>,
    pub alpha: f64,
    pub fwd_kl: Option<f64>,
}

/// The learning state of one run.
pub struct Agent {
    pub algo: Algo,
    pub hyper: Hyper,
    pub policy: Policy,
    pub critics: Critics,
    pub log_alpha: f64,
    pub alpha_m: f64,
    pub alpha_v: f64,
    pub policy_opt: Adam,
    pub critic_opt: Adam,
    /// DSAC-T running means of the two critics' stds.
    pub mean_std: [Option<f64>; 2],
    pub updates: u64,
    pub obs_dim: usize,
    /// With `Hyper::physical_actions` and a box set: the half widths and
    /// centres `[d]` that map an action in [-1, 1] to the critics' input.
    act_map: Option<(Tensor, Tensor)>,
    /// `sum_j log(half width_j)`, subtracted from every log density (0
    /// without the map).
    pub log_scale: f64,
    dev: Device,
}

impl Agent {
    pub fn new(
        algo: Algo,
        hyper: &Hyper,
        obs_dim: usize,
        act_dim: usize,
        rng: &mut ChaCha8Rng,
        dev: &Device,
    ) -> Result<Agent> {
        let k = if algo == Algo::Mupo {
            hyper.components
        } else {
            1
        };
        let (h, l) = (hyper.hidden, hyper.layers);
        let mut sub = Mlp::new(obs_dim, h, l, k * 2 * act_dim, rng, dev)?;
        let mean_scale = match algo {
            Algo::Mupo if hyper.lipschitz_mean_only => hyper.lipschitz,
            Algo::Dsac => hyper.dsac_mean_scale,
            _ => 1.0,
        };
        if algo == Algo::Mupo {
            // published: spectral_norm on every layer (norm 1), the mean
            // outputs then times the Lipschitz constant
            let bound = if hyper.lipschitz_mean_only {
                1.0
            } else {
                hyper.lipschitz
            };
            sub.spectral_normalize(bound, rng)?;
            if k > 1 && hyper.component_spread > 0.0 {
                Self::spread_components(&sub, k, act_dim, hyper.component_spread / mean_scale)?;
            }
        }
        let gate = if k > 1 {
            Some(Mlp::new(obs_dim, h, l, k, rng, dev)?)
        } else {
            None
        };
        let dist = algo.distributional();
        let split = dist && hyper.critic_split;
        let q_out = if dist && !split { 2 } else { 1 };
        let q1 = Mlp::new(obs_dim + act_dim, h, l, q_out, rng, dev)?;
        let q2 = Mlp::new(obs_dim + act_dim, h, l, q_out, rng, dev)?;
        let target = [q1.duplicate()?, q2.duplicate()?];
        let log_std = if split {
            Some([
                Mlp::new(obs_dim + act_dim, h, l, 1, rng, dev)?,
                Mlp::new(obs_dim + act_dim, h, l, 1, rng, dev)?,
            ])
        } else {
            None
        };
        let target_log_std = match &log_std {
            Some([a, b]) => Some([a.duplicate()?, b.duplicate()?]),
            None => None,
        };
        let policy = Policy {
            gate,
            sub,
            k,
            d: act_dim,
            log_std_max: hyper.log_std_max,
            mode_blend: hyper.mode_blend,
            mean_scale,
        };
        let policy_opt = Adam::new(policy.vars(), hyper.beta1, hyper.beta2)?;
        let critics = Critics {
            q: [q1, q2],
            target,
            log_std,
            target_log_std,
            distributional: dist,
        };
        let critic_opt = Adam::new(critics.vars(), hyper.beta1, hyper.beta2)?;
        Ok(Agent {
            algo,
            hyper: hyper.clone(),
            policy,
            critics,
            log_alpha: hyper.init_alpha.ln(),
            alpha_m: 0.0,
            alpha_v: 0.0,
            policy_opt,
            critic_opt,
            mean_std: [None, None],
            updates: 0,
            obs_dim,
            act_map: None,
            log_scale: 0.0,
            dev: dev.clone(),
        })
    }

    /// The simulator's physical action box (`Sim::action_box`); with
    /// `Hyper::physical_actions` the critics see actions in it and log
    /// densities are the physical action's. Without the option: nothing.
    pub fn set_action_box(&mut self, bounds: &[[f64; 2]]) -> Result<()> {
        if !self.hyper.physical_actions {
            return Ok(());
        }
        if bounds.len() != self.policy.d
            || bounds
                .iter()
                .any(|b| b[1].partial_cmp(&b[0]) != Some(std::cmp::Ordering::Greater))
        {
            candle_core::bail!(
                "action box {bounds:?} does not fit {} actions",
                self.policy.d
            );
        }
        let half: Vec<f32> = bounds
            .iter()
            .map(|b| ((b[1] - b[0]) / 2.0) as f32)
            .collect();
        let mid: Vec<f32> = bounds
            .iter()
            .map(|b| ((b[1] + b[0]) / 2.0) as f32)
            .collect();
        self.log_scale = bounds.iter().map(|b| ((b[1] - b[0]) / 2.0).ln()).sum();
        let d = half.len();
        self.act_map = Some((
            Tensor::from_vec(half, d, &self.dev)?,
            Tensor::from_vec(mid, d, &self.dev)?,
        ));
        Ok(())
    }

    /// Actions `[.., d]` in [-1, 1] as the critics see them.
    pub fn critic_action(&self, a: &Tensor) -> Result<Tensor> {
        match &self.act_map {
            None => Ok(a.clone()),
            Some((half, mid)) => a.broadcast_mul(half)?.broadcast_add(mid),
        }
    }

    pub fn alpha(&self) -> f64 {
        self.log_alpha.exp()
    }

    pub fn device(&self) -> &Device {
        &self.dev
    }

    /// One update at iteration `it` (0-based): critics always; policy,
    /// gate, temperature and target networks every `delay` iterations. The
    /// policy loss is computed only on the iterations that apply it.
    pub fn update(&mut self, batch: &Batch, it: u64, rng: &mut ChaCha8Rng) -> Result<Losses> {
        let lr_f = self.hyper.lr_factor_for(self.algo, it);
        if self.policy.sub.is_normalized() {
            let steps = if self.hyper.lipschitz_mean_only { 3 } else { 1 };
            self.policy.sub.power_iteration(steps)?;
        }
        let policy_turn = it.is_multiple_of(self.hyper.delay);
        // published order: the policy's gradient from the critics before
        // their step, both steps applied after
        let early = if policy_turn && self.hyper.actor_first {
            Some(self.actor_grads(batch, it, rng)?)
        } else {
            None
        };
        let critic = self.critic_step(batch, lr_f, rng)?;
        let mut losses = Losses {
            critic,
            alpha: self.alpha(),
            ..Losses::default()
        };
        if policy_turn {
            let (actor, fwd, logp, grads) = match early {
                Some(e) => e,
                None => self.actor_grads(batch, it, rng)?,
            };
            self.policy_opt.step(&grads, self.hyper.lr * lr_f)?;
            self.alpha_step(logp, self.hyper.alpha_lr_at(it));
            self.critics.polyak(self.hyper.tau)?;
            losses.actor = Some(actor);
            losses.fwd_kl = fwd;
            losses.alpha = self.alpha();
        }
        self.updates += 1;
        Ok(losses)
    }

    fn pairs(&self, obs: &Tensor, act: &Tensor) -> Result<Tensor> {
        Tensor::cat(&[obs, &self.critic_action(act)?], 1)
    }

    fn critic_step(&mut self, b: &Batch, lr_f: f64, rng: &mut ChaCha8Rng) -> Result<f64> {
        let t = self.critic_targets(b, rng)?;
        let mut ms = self.mean_std;
        let (loss, value) = self.critic_loss(b, &t, &mut ms)?;
        self.mean_std = ms;
        let grads = loss.backward()?;
        self.critic_opt.step(&grads, self.hyper.lr * lr_f)?;
        Ok(value)
    }

    /// Critic targets, without gradient: the next action is sampled from the
    /// current policy; DSAC-T also draws a target sample of the smaller
    /// target critic's return distribution (noise clamped to 3 stds).
    pub fn critic_targets(&self, b: &Batch, rng: &mut ChaCha8Rng) -> Result<Targets> {
        let n = b.rew.len();
        let d = self.policy.d;
        let gamma = self.hyper.gamma;
        let alpha = self.alpha();
        let (next_act, next_logp) = self.policy.sample(&b.next, rng)?;
        let next_act = Tensor::from_vec(next_act, (n, d), &self.dev)?;
        let x_next = self.pairs(&b.next, &next_act)?;
        let dist = self.critics.distributional;
        let (m1, s1) = self.critics.eval(0, true, &x_next, true)?;
        let (m2, s2) = self.critics.eval(1, true, &x_next, true)?;
        let m1: Vec<f32> = m1.to_vec1()?;
        let m2: Vec<f32> = m2.to_vec1()?;
        let (s1, s2): (Vec<f32>, Vec<f32>) = match (s1, s2) {
            (Some(a), Some(b)) => (a.to_vec1()?, b.to_vec1()?),
            _ => (vec![0.0; n], vec![0.0; n]),
        };
        let mut y = Vec::with_capacity(n);
        let mut y_sample = Vec::with_capacity(n);
        for i in 0..n {
            let boot = gamma * (1.0 - b.terminal[i] as f64);
            let r = b.rew[i] as f64;
            let (q, qs) = if dist {
                let z1: f64 = StandardNormal.sample(rng);
                let z2: f64 = StandardNormal.sample(rng);
                let (z1, z2) = (z1.clamp(-3.0, 3.0), z2.clamp(-3.0, 3.0));
                if m1[i] < m2[i] {
                    (m1[i] as f64, m1[i] as f64 + z1 * s1[i] as f64)
                } else {
                    (m2[i] as f64, m2[i] as f64 + z2 * s2[i] as f64)
                }
            } else {
                let q = (m1[i] as f64).min(m2[i] as f64);
                (q, q)
            };
            let lp = next_logp[i] - self.log_scale;
            y.push(r + boot * (q - alpha * lp));
            y_sample.push(r + boot * (qs - alpha * lp));
        }
        Ok(Targets { y, y_sample })
    }

    /// The critics' loss for given targets (its gradient is the update) and
    /// a readable value (mean squared TD error over both critics). DSAC-T:
    /// per critic, with running std `ms` (updated here at rate tau) and bias
    /// 0.1, `(ms^2 + b) * mean(-(y - q)/(s^2 + b) * q - ((q - y_b)^2 - s^2)/(s^3 + b) * s)`
    /// with every coefficient detached and `y_b` the sampled target clipped
    /// to within 3 ms of q. SAC: the mean squared error against the min
    /// target per critic (halved with `Hyper::sac_half_mse`).
    pub fn critic_loss(
        &self,
        b: &Batch,
        t: &Targets,
        mean_std: &mut [Option<f64>; 2],
    ) -> Result<(Tensor, f64)> {
        let n = b.rew.len();
        let x = self.pairs(&b.obs, &b.act)?;
        let mut total = Tensor::zeros((), candle_core::DType::F32, &self.dev)?;
        let mut value = 0.0;
        for (j, running) in mean_std.iter_mut().enumerate() {
            if self.critics.distributional {
                let (q, s) = self.critics.eval(j, false, &x, false)?;
                let s = s.expect("distributional");
                let qv: Vec<f32> = q.to_vec1()?;
                let sv: Vec<f32> = s.to_vec1()?;
                let batch_std = sv.iter().map(|&v| v as f64).sum::<f64>() / n as f64;
                let ms = match *running {
                    None => batch_std,
                    Some(m) => (1.0 - self.hyper.tau) * m + self.hyper.tau * batch_std,
                };
                *running = Some(ms);
                let bound = 3.0 * ms;
                let mut c_mean = Vec::with_capacity(n);
                let mut c_std = Vec::with_capacity(n);
                for i in 0..n {
                    let (qd, sd) = (qv[i] as f64, (sv[i] as f64).max(0.0));
                    // max/min, not clamp: a non-finite bound must surface as a non-finite
                    // loss (the NaN guard), not a panic
                    let yb = qd + (t.y_sample[i] - qd).max(-bound).min(bound);
                    c_mean.push((-(t.y[i] - qd) / (sd * sd + DSAC_BIAS)) as f32);
                    c_std.push((-((qd - yb).powi(2) - sd * sd) / (sd.powi(3) + DSAC_BIAS)) as f32);
                    value += 0.5 * (t.y[i] - qd).powi(2) / n as f64;
                }
                let cm = Tensor::from_vec(c_mean, n, &self.dev)?;
                let cs = Tensor::from_vec(c_std, n, &self.dev)?;
                let l = ((q * cm)? + (s * cs)?)?.mean_all()?;
                total = (total + (l * (ms * ms + DSAC_BIAS))?)?;
            } else {
                let y: Vec<f32> = t.y.iter().map(|&v| v as f32).collect();
                let y = Tensor::from_vec(y, n, &self.dev)?;
                let (q, _) = self.critics.eval(j, false, &x, false)?;
                let l = (q - &y)?.sqr()?.mean_all()?;
                value += 0.5 * l.to_scalar::<f32>()? as f64;
                let w = if self.hyper.sac_half_mse { 0.5 } else { 1.0 };
                total = (total + (l * w)?)?;
            }
        }
        Ok((total, value))
    }

    /// Returns (actor loss, forward-KL penalty, mean log density of the
    /// samples, the loss's gradients); nothing is applied.
    #[allow(clippy::type_complexity)]
    fn actor_grads(
        &self,
        b: &Batch,
        it: u64,
        rng: &mut ChaCha8Rng,
    ) -> Result<(f64, Option<f64>, f64, candle_core::backprop::GradStore)> {
        let (n, k, d) = (b.rew.len(), self.policy.k, self.policy.d);
        let eps: Vec<f32> = (0..n * k * d).map(|_| StandardNormal.sample(rng)).collect();
        let eps = Tensor::from_vec(eps, (n, k, d), &self.dev)?;
        let a = self.actor_loss(b, &eps, it, rng)?;
        let actor = a.loss.to_scalar::<f32>()? as f64;
        let grads = a.loss.backward()?;
        Ok((actor, a.fwd_kl, a.mean_logp, grads))
    }

    /// The policy loss for reparameterization noise `eps` `[n, k, d]`:
    /// `mean_b sum_i g_i (alpha log p(a_i) - min(Q1, Q2)(x, a_i))` (p as in
    /// [`Agent::sample_log_densities`]), the
    /// gate regularization, and for MUPO the forward-KL term
    /// `w(it) * mean_b relu(min_i |tanh(mu_i) - a*|^2 - d / 64)` toward the
    /// best action a* under Q1. Critics and temperature are constants.
    pub fn actor_loss(
        &self,
        b: &Batch,
        eps: &Tensor,
        it: u64,
        rng: &mut ChaCha8Rng,
    ) -> Result<ActorLoss> {
        let n = b.rew.len();
        let (k, d) = (self.policy.k, self.policy.d);
        let alpha = self.alpha();
        let h = self.policy.heads(&b.obs, false)?;
        let g = self.policy.gate_probs(&h)?; // [n, k]
        let (a, lp) = self.sample_log_densities(&h, &g, eps)?;
        let lp = if self.log_scale == 0.0 {
            lp
        } else {
            (lp - self.log_scale)?
        };
        // Q at each component's sample, critics frozen
        let obs_rep = b
            .obs
            .unsqueeze(1)?
            .broadcast_as((n, k, self.obs_dim))?
            .reshape((n * k, self.obs_dim))?;
        let x = Tensor::cat(
            &[&obs_rep, &self.critic_action(&a.reshape((n * k, d))?)?],
            1,
        )?;
        let (q1, _) = self.critics.eval(0, false, &x, true)?;
        let (q2, _) = self.critics.eval(1, false, &x, true)?;
        let q = q1.minimum(&q2)?.reshape((n, k))?;
        let per = ((&lp * alpha)? - q)?;
        let mut loss = (&g * per)?.sum(1)?.mean_all()?;
        // gate regularization on the raw logits
        if let Some(logits) = &h.logits {
            let mean = logits.mean_all()?;
            loss = (loss + (mean.abs()? * 0.5)?)?;
            let sq = logits.sqr()?.mean_all()?;
            if sq.to_scalar::<f32>()? > 25.0 {
                loss = (loss + sq)?;
            }
        }
        let w = self.hyper.fwd_kl_weight(it);
        let mut fwd_kl = None;
        if self.algo == Algo::Mupo && w > 0.0 {
            let best = match self.hyper.fwd_kl_method {
                FwdKl::Grid => self.grid_best(&b.obs)?,
                FwdKl::Langevin => self.langevin_best(&b.obs, &h, rng)?,
            };
            let mean_act = h.mean.tanh()?; // [n, k, d]
            let dist2 = mean_act.broadcast_sub(&best.unsqueeze(1)?)?.sqr()?.sum(2)?; // [n, k]
            let closest = dist2.min(1)?; // [n]
            let pen = (closest - d as f64 / 64.0)?.relu()?.mean_all()?;
            fwd_kl = Some(pen.to_scalar::<f32>()? as f64);
            loss = (loss + (pen * w)?)?;
        }
        let mean_logp = (&g.detach() * lp.detach())?.sum(1)?.mean_all()?;
        Ok(ActorLoss {
            loss,
            fwd_kl,
            mean_logp: mean_logp.to_scalar::<f32>()? as f64,
        })
    }

    /// Each component's reparameterized sample `a_i = tanh(mu_i + s_i eps_i)`
    /// `[n, k, d]` and the log density the entropy uses there `[n, k]`, with
    /// the tanh Jacobian: the mixture's, `log sum_j g_j pi_j(a_i)`, with
    /// `mixture_entropy` (gradients through the gate, every component and
    /// the sample), else the component's own `log pi_i(a_i)`.
    pub fn sample_log_densities(
        &self,
        h: &Heads,
        g: &Tensor,
        eps: &Tensor,
    ) -> Result<(Tensor, Tensor)> {
        let z = (&h.mean + h.log_std.exp()?.mul(eps)?)?;
        let a = z.tanh()?;
        let jac = ((z.neg()? + std::f64::consts::LN_2)? - softplus(&(z.clone() * -2.0)?)?)?;
        let jac = (jac * 2.0)?; // [n, k, d]
        if !self.hyper.mixture_entropy || self.policy.k == 1 {
            let gauss = ((eps.sqr()? * -0.5)? - &h.log_std)?.affine(1.0, -HALF_LOG_2PI)?;
            return Ok((a, (gauss - jac)?.sum(2)?));
        }
        let jac = jac.sum(2)?; // [n, k]
        // [n, i, j, d]: sample i under component j
        let e = z
            .unsqueeze(2)?
            .broadcast_sub(&h.mean.unsqueeze(1)?)?
            .broadcast_div(&h.log_std.exp()?.unsqueeze(1)?)?;
        let gauss = (e.sqr()? * -0.5)?
            .broadcast_sub(&h.log_std.unsqueeze(1)?)?
            .affine(1.0, -HALF_LOG_2PI)?
            .sum(3)?; // [n, i, j]
        let terms = gauss.broadcast_add(&g.log()?.unsqueeze(1)?)?;
        let mx = terms.max_keepdim(2)?.detach();
        let lse = (terms.broadcast_sub(&mx)?.exp()?.sum_keepdim(2)?.log()? + mx)?.squeeze(2)?;
        Ok((a, (lse - jac)?))
    }

    /// Offsets the output bias of each component's mean so that the
    /// components start apart (radius `r`, angle pi + 2 pi k / K in the first
    /// two action dimensions: for two components, -r and +r on the first
    /// action). The bias is outside the spectral normalization, so the
    /// Lipschitz bound is unchanged.
    fn spread_components(sub: &Mlp, k: usize, d: usize, r: f64) -> Result<()> {
        let last = sub.layers.last().expect("an MLP has layers");
        let mut b: Vec<f32> = last.bias.as_tensor().to_vec1()?;
        for c in 0..k {
            let th = std::f64::consts::PI * (1.0 + 2.0 * c as f64 / k as f64);
            b[c * 2 * d] += (r * th.cos()) as f32;
            if d > 1 {
                b[c * 2 * d + 1] += (r * th.sin()) as f32;
            }
        }
        let t = Tensor::from_vec(b, last.bias.as_tensor().shape(), last.bias.device())?;
        last.bias.set(&t)?;
        Ok(())
    }

    /// The best action of a (8 + 1)^d grid over [-1, 1]^d under Q1, per
    /// state: `[n, d]`.
    pub fn grid_best(&self, obs: &Tensor) -> Result<Tensor> {
        let d = self.policy.d;
        let grid = action_grid(d, 9);
        let na = grid.len() / d;
        let n = obs.dim(0)?;
        let ga = self.critic_action(&Tensor::from_vec(grid.clone(), (na, d), &self.dev)?)?;
        let best_of = |rows: &Tensor| -> Result<Vec<u32>> {
            let m = rows.dim(0)?;
            self.critics.q[0]
                .forward_pairs(rows, &ga, Some(0))?
                .reshape((m, na))?
                .argmax(1)?
                .to_vec1()
        };
        // with several threads, blocks of states in parallel (the products of
        // one block are too small for the matrix kernel's own threading)
        let threads = rayon::current_num_threads();
        let idx: Vec<u32> = if threads > 1 && n >= 32 && obs.device().is_cpu() {
            use rayon::prelude::*;
            let chunk = n.div_ceil(threads);
            let blocks: Vec<(usize, usize)> = (0..n)
                .step_by(chunk)
                .map(|s| (s, chunk.min(n - s)))
                .collect();
            let parts: Vec<Result<Vec<u32>>> = blocks
                .par_iter()
                .map(|&(s, len)| best_of(&obs.narrow(0, s, len)?))
                .collect();
            let mut all = Vec::with_capacity(n);
            for p in parts {
                all.extend(p?);
            }
            all
        } else {
            best_of(obs)?
        };
        let best: Vec<f32> = idx
            .iter()
            .flat_map(|&i| grid[i as usize * d..(i as usize + 1) * d].to_vec())
            .collect();
        Tensor::from_vec(best, (n, d), &self.dev)
    }

    /// Langevin ascent on Q1 / alpha, 10 steps from each component mean;
    /// the chain ending highest under Q1, per state: `[n, d]`.
    fn langevin_best(&self, obs: &Tensor, h: &Heads, rng: &mut ChaCha8Rng) -> Result<Tensor> {
        let (n, k, d) = (obs.dim(0)?, self.policy.k, self.policy.d);
        let obs_rep = obs
            .unsqueeze(1)?
            .broadcast_as((n, k, self.obs_dim))?
            .reshape((n * k, self.obs_dim))?;
        let mut a = h.mean.tanh()?.detach().reshape((n * k, d))?;
        let eta = 0.01;
        let alpha = self.alpha();
        for _ in 0..10 {
            let av = Var::from_tensor(&a)?;
            let x = Tensor::cat(&[&obs_rep, &self.critic_action(av.as_tensor())?], 1)?;
            let (q, _) = self.critics.eval(0, false, &x, true)?;
            let grads = q.sum_all()?.backward()?;
            let g = grads.get(&av).cloned().unwrap_or(a.zeros_like()?);
            let noise: Vec<f32> = (0..n * k * d).map(|_| StandardNormal.sample(rng)).collect();
            let noise = Tensor::from_vec(noise, (n * k, d), &self.dev)?;
            a = ((a + (g * (eta / alpha))?)? + (noise * (2.0f64 * eta).sqrt())?)?
                .clamp(-0.999, 0.999)?;
        }
        let x = Tensor::cat(&[&obs_rep, &self.critic_action(&a)?], 1)?;
        let (q, _) = self.critics.eval(0, false, &x, true)?;
        let q: Vec<f32> = q.to_vec1()?;
        let av: Vec<f32> = a.flatten_all()?.to_vec1()?;
        let mut best = Vec::with_capacity(n * d);
        for i in 0..n {
            let mut c = 0;
            for j in 1..k {
                if q[i * k + j] > q[i * k + c] {
                    c = j;
                }
            }
            best.extend_from_slice(&av[(i * k + c) * d..(i * k + c + 1) * d]);
        }
        Tensor::from_vec(best, (n, d), &self.dev)
    }

    /// Temperature toward the target entropy -dim(U), with Adam on log alpha.
    fn alpha_step(&mut self, logp: f64, lr: f64) {
        let target = -(self.policy.d as f64);
        let grad = -(logp + target);
        let (b1, b2) = (self.hyper.beta1, self.hyper.beta2);
        self.alpha_m = b1 * self.alpha_m + (1.0 - b1) * grad;
        self.alpha_v = b2 * self.alpha_v + (1.0 - b2) * grad * grad;
        let t = (self.policy_opt.step.max(1)) as i32;
        let mh = self.alpha_m / (1.0 - b1.powi(t));
        let vh = self.alpha_v / (1.0 - b2.powi(t));
        self.log_alpha -= lr * mh / (vh.sqrt() + 1e-8);
    }
}

/// `points^d` actions evenly over [-1, 1]^d, row-major.
pub fn action_grid(d: usize, points: usize) -> Vec<f32> {
    let total = points.pow(d as u32);
    let mut out = Vec::with_capacity(total * d);
    for i in 0..total {
        let mut r = i;
        let mut row = vec![0f32; d];
        for j in (0..d).rev() {
            row[j] = -1.0 + 2.0 * (r % points) as f32 / (points - 1) as f32;
            r /= points;
        }
        out.extend(row);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::config::Preset;
    use rand::SeedableRng;

    const OBS: usize = 3;

    /// A paper-preset agent at a tiny size (8 wide, 2 layers).
    fn tiny(algo: Algo, edit: impl FnOnce(&mut Hyper)) -> Agent {
        let mut h = Hyper {
            hidden: 8,
            layers: 2,
            ..Hyper::preset(Preset::Paper)
        };
        edit(&mut h);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        Agent::new(algo, &h, OBS, 2, &mut rng, &Device::Cpu).expect("agent")
    }

    fn obs(n: usize, seed: u64) -> Tensor {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let v: Vec<f32> = (0..n * OBS).map(|_| rng.random_range(-1.0..1.0)).collect();
        Tensor::from_vec(v, (n, OBS), &Device::Cpu).expect("obs")
    }

    /// Adds `by` to the output bias of the sub-policy's log-std outputs.
    fn raise_log_std(a: &Agent, by: f32) {
        let last = a.policy.sub.layers.last().expect("layers");
        let mut b: Vec<f32> = last.bias.as_tensor().to_vec1().expect("bias");
        let d = a.policy.d;
        for c in 0..a.policy.k {
            for j in 0..d {
                b[c * 2 * d + d + j] += by;
            }
        }
        let t = Tensor::from_vec(b, last.bias.as_tensor().shape(), &Device::Cpu).expect("t");
        last.bias.set(&t).expect("set");
    }

    #[test]
    fn entropy_uses_the_mixture_log_density_at_each_sample() {
        let a = tiny(Algo::Mupo, |_| {});
        let n = 5;
        let o = obs(n, 2);
        let h = a.policy.heads(&o, false).expect("heads");
        let g = a.policy.gate_probs(&h).expect("gate");
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let eps: Vec<f32> = (0..n * 2 * 2)
            .map(|_| StandardNormal.sample(&mut rng))
            .collect();
        let eps = Tensor::from_vec(eps.clone(), (n, 2, 2), &Device::Cpu).expect("eps");
        let (_, lp) = a.sample_log_densities(&h, &g, &eps).expect("lp");
        let lp: Vec<Vec<f32>> = lp.to_vec2().expect("lp");
        let (gv, m, s) = a.policy.numbers(&o).expect("numbers");
        let ev: Vec<f32> = eps.flatten_all().expect("f").to_vec1().expect("v");
        let mut differs = 0.0f64;
        for b in 0..n {
            for i in 0..2 {
                let z: Vec<f64> = (0..2)
                    .map(|j| {
                        let idx = (b * 2 + i) * 2 + j;
                        m[idx] as f64 + (s[idx] as f64).exp() * ev[idx] as f64
                    })
                    .collect();
                // log-sum-exp over both components by hand, in f64
                let gb = &gv[b * 2..b * 2 + 2];
                let terms: Vec<f64> = (0..2)
                    .map(|c| {
                        let mut t = (gb[c] as f64).ln();
                        for (j, zj) in z.iter().enumerate() {
                            let ls = s[(b * 2 + c) * 2 + j] as f64;
                            let e = (zj - m[(b * 2 + c) * 2 + j] as f64) / ls.exp();
                            t += -0.5 * e * e - ls - 0.5 * (2.0 * std::f64::consts::PI).ln();
                        }
                        t
                    })
                    .collect();
                let mx = terms[0].max(terms[1]);
                let jac: f64 = z.iter().map(|&zj| (1.0 - zj.tanh().powi(2)).ln()).sum();
                let want = mx + terms.iter().map(|t| (t - mx).exp()).sum::<f64>().ln() - jac;
                assert!(
                    (lp[b][i] as f64 - want).abs() < 1e-4,
                    "{} vs {want}",
                    lp[b][i]
                );
                let gm = mixture_log_density(gb, &m[b * 4..b * 4 + 4], &s[b * 4..b * 4 + 4], &z);
                assert!((gm - want).abs() < 1e-9);
                // the component's own density differs from the mixture's
                differs += (terms[i] - (gb[i] as f64).ln() - jac - want).abs();
            }
        }
        assert!(differs > 1e-3, "{differs}");
        // without the option: the component's own density
        let c = tiny(Algo::Mupo, |h| h.mixture_entropy = false);
        let (_, lpc) = c.sample_log_densities(&h, &g, &eps).expect("lp");
        let lpc: Vec<Vec<f32>> = lpc.to_vec2().expect("lp");
        let z00: Vec<f64> = (0..2)
            .map(|j| m[j] as f64 + (s[j] as f64).exp() * ev[j] as f64)
            .collect();
        let own: f64 = (0..2)
            .map(|j| {
                -0.5 * (ev[j] as f64).powi(2)
                    - s[j] as f64
                    - 0.5 * (2.0 * std::f64::consts::PI).ln()
                    - (1.0 - z00[j].tanh().powi(2)).ln()
            })
            .sum();
        assert!(
            (lpc[0][0] as f64 - own).abs() < 1e-4,
            "{} vs {own}",
            lpc[0][0]
        );
    }

    #[test]
    fn the_deterministic_action_blends_the_top_two_near_a_tie() {
        let blend = Hyper::preset(Preset::Paper).mode_blend;
        assert_eq!(blend, Some([0.2, 0.3]));
        let at = |t: f64| t.atanh() as f32;
        let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6);
        // means 0.2 apart in [-1, 1] (normalized 0.1 < 0.2): the gate-weighted blend
        let g = [0.4f32, 0.6];
        let m = [at(0.1), at(0.0), at(0.3), at(0.0)];
        let (a, c) = mode_action(&g, &m, blend);
        let want = 0.6f32 as f64 * 0.3 + 0.4f32 as f64 * 0.1;
        assert_eq!(c, 1);
        assert!(close(&a, &[want, 0.0]), "{a:?} vs {want}");
        // normalized 0.25: halfway, w = 0.6 + 0.4 * 0.5 = 0.8
        let m = [at(-0.25), at(0.0), at(0.25), at(0.0)];
        let (a, _) = mode_action(&g, &m, blend);
        let w = 0.6f32 as f64 + (1.0 - 0.6f32 as f64) * 0.5;
        assert!(close(&a, &[w * 0.25 - (1.0 - w) * 0.25, 0.0]), "{a:?}");
        // normalized 0.5 (two distinct modes): the argmax component alone
        let m = [at(-0.5), at(0.2), at(0.5), at(-0.2)];
        let (a, _) = mode_action(&g, &m, blend);
        assert!(close(&a, &[0.5, -0.2]), "{a:?}");
        // without blending, the argmax mean even when close
        let m = [at(0.1), at(0.0), at(0.3), at(0.0)];
        assert!(close(&mode_action(&g, &m, None).0, &[0.3, 0.0]));
        // three components: the runner-up, not the last
        let g3 = [0.2f32, 0.5, 0.3];
        let m3 = [at(0.9), at(0.0), at(0.1), at(0.0), at(0.2), at(0.0)];
        let (a, c) = mode_action(&g3, &m3, blend);
        let p1 = 0.5f32 as f64;
        assert_eq!(c, 1);
        assert!(close(&a, &[p1 * 0.1 + (1.0 - p1) * 0.2, 0.0]), "{a:?}");
        // and the policy uses it
        let a = tiny(Algo::Mupo, |_| {});
        let o = obs(3, 4);
        let (gv, mv, _) = a.policy.numbers(&o).expect("numbers");
        let (acts, _) = a.policy.act(&o).expect("act");
        for (i, act) in acts.iter().enumerate() {
            let (want, _) = mode_action(&gv[2 * i..2 * i + 2], &mv[4 * i..4 * i + 4], blend);
            assert_eq!(act, &want);
        }
    }

    /// Sets a network's last layer to the constant `c` (zero weights).
    fn constant_output(net: &Mlp, c: f32) {
        let last = net.layers.last().expect("layers");
        let w = last.weight.as_tensor().zeros_like().expect("zeros");
        last.weight.set(&w).expect("set");
        let b = (last.bias.as_tensor().zeros_like().expect("zeros") + c as f64).expect("b");
        last.bias.set(&b).expect("set");
    }

    #[test]
    fn split_critic_log_std_is_soft_bounded_by_tanh() {
        let a = tiny(Algo::Mupo, |_| {});
        let ls = a.critics.log_std.as_ref().expect("split critics");
        assert_eq!(a.critics.q[0].layers.last().expect("l").bias.dims(), &[1]);
        let x = Tensor::cat(&[&obs(3, 5), &obs(3, 6).narrow(1, 0, 2).expect("a")], 1).expect("x");
        let (m0, _) = a.critics.eval(0, false, &x, true).expect("eval");
        // raw log std 2: 4 tanh(2 / 4); raw -8: 0.1 tanh(-8 / 4); raw 40: near 4
        for (raw, want) in [
            (2.0f32, 4.0 * 0.5f64.tanh()),
            (-8.0, 0.1 * (-2.0f64).tanh()),
            (40.0, 4.0 * 10f64.tanh()),
        ] {
            constant_output(&ls[0], raw);
            let (m, s) = a.critics.eval(0, false, &x, true).expect("eval");
            let s: Vec<f32> = s.expect("std").to_vec1().expect("v");
            for v in s {
                assert!(
                    ((v as f64).ln() - want).abs() < 1e-5,
                    "{raw}: {v} vs {}",
                    want.exp()
                );
            }
            // the mean is its own network: unchanged
            let diff: f32 = (&m - &m0)
                .expect("d")
                .abs()
                .expect("a")
                .max_all()
                .expect("m")
                .to_scalar()
                .expect("s");
            assert_eq!(diff, 0.0);
        }
        // the bound is smooth: the gradient beyond the ends is small but not
        // zero, where a clamp's vanishes
        let v = Var::new(&[12.0f32, -12.0], &Device::Cpu).expect("var");
        let y = soft_bound_log_std(v.as_tensor())
            .expect("b")
            .sum_all()
            .expect("s");
        let g: Vec<f32> = y
            .backward()
            .expect("b")
            .get(&v)
            .expect("g")
            .to_vec1()
            .expect("v");
        assert!(g.iter().all(|&x| x > 1e-4 && x < 0.02), "{g:?}");
        // the quick preset keeps one network with two outputs
        let q = tiny(Algo::Dsac, |h| h.critic_split = false);
        assert!(q.critics.log_std.is_none());
        assert_eq!(q.critics.q[0].layers.last().expect("l").bias.dims(), &[2]);
    }

    #[test]
    fn spectral_norm_one_per_layer_and_only_the_mean_scaled_by_two() {
        let mut a = tiny(Algo::Mupo, |_| {});
        assert_eq!((a.hyper.lipschitz, a.policy.mean_scale), (2.0, 2.0));
        a.policy.sub.power_iteration(300).expect("pi");
        for n in a.policy.sub.layer_norms().expect("norms") {
            assert!((n - 1.0).abs() < 1e-3, "layer norm {n}");
        }
        let o = obs(4, 7);
        let raw = sub_outputs(&a, &o);
        let (_, m, s) = a.policy.numbers(&o).expect("numbers");
        let d = 2;
        for (i, row) in raw.iter().enumerate() {
            for c in 0..2 {
                for j in 0..d {
                    let mean = m[(i * 2 + c) * d + j];
                    let ls = s[(i * 2 + c) * d + j];
                    assert!((mean - 2.0 * row[c * 2 * d + j]).abs() < 1e-6);
                    assert!((ls - row[c * 2 * d + d + j].clamp(-20.0, 1.0)).abs() < 1e-6);
                }
            }
        }
        // the old scheme: 2^(1/3) per layer (3 layers), nothing scaled after
        let mut q = tiny(Algo::Mupo, |h| h.lipschitz_mean_only = false);
        q.policy.sub.power_iteration(300).expect("pi");
        assert_eq!(q.policy.mean_scale, 1.0);
        for n in q.policy.sub.layer_norms().expect("norms") {
            assert!((n - 2f64.powf(1.0 / 3.0)).abs() < 1e-3, "layer norm {n}");
        }
        // the baselines have no spectral norm; SAC no scale
        let b = tiny(Algo::Sac, |_| {});
        assert!(!b.policy.sub.is_normalized() && b.policy.mean_scale == 1.0);
    }

    /// The sub-policy network's raw outputs (before scaling and clamping).
    fn sub_outputs(a: &Agent, o: &Tensor) -> Vec<Vec<f32>> {
        a.policy
            .sub
            .forward(o, true)
            .expect("f")
            .to_vec2()
            .expect("v")
    }

    #[test]
    fn dsac_policy_mean_is_scaled_by_five_as_published() {
        let a = tiny(Algo::Dsac, |_| {});
        assert!(!a.policy.sub.is_normalized());
        let o = obs(3, 8);
        let raw = sub_outputs(&a, &o);
        let (_, m, s) = a.policy.numbers(&o).expect("numbers");
        for (i, row) in raw.iter().enumerate() {
            for j in 0..2 {
                assert!((m[i * 2 + j] - 5.0 * row[j]).abs() < 1e-5);
                assert!((s[i * 2 + j] - row[2 + j].clamp(-20.0, 1.0)).abs() < 1e-6);
            }
        }
        let q = tiny(Algo::Dsac, |h| h.dsac_mean_scale = 1.0);
        assert_eq!(q.policy.mean_scale, 1.0);
    }

    fn batch(n: usize) -> Batch {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let mut r =
            |k: usize| -> Vec<f32> { (0..k).map(|_| rng.random_range(-1.0..1.0)).collect() };
        let dev = Device::Cpu;
        Batch {
            obs: Tensor::from_vec(r(n * OBS), (n, OBS), &dev).expect("t"),
            act: Tensor::from_vec(r(n * 2), (n, 2), &dev).expect("t"),
            rew: r(n),
            next: Tensor::from_vec(r(n * OBS), (n, OBS), &dev).expect("t"),
            terminal: vec![0.0; n],
        }
    }

    fn policy_numbers(a: &Agent) -> Vec<f32> {
        a.policy
            .vars()
            .iter()
            .flat_map(|v| {
                v.as_tensor()
                    .flatten_all()
                    .expect("f")
                    .to_vec1::<f32>()
                    .expect("v")
            })
            .collect()
    }

    #[test]
    fn the_actor_loss_sees_the_critics_before_their_step() {
        let b = batch(8);
        // two updates each: the second (it = 2) is a policy iteration whose
        // critics have been trained once
        let run = |first: bool| {
            let mut a = tiny(Algo::Mupo, |h| h.actor_first = first);
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            a.update(&b, 1, &mut rng).expect("update");
            (a, rng)
        };
        let (mut a, mut ra) = run(true);
        let (mut e, mut re) = run(true);
        a.update(&b, 2, &mut ra).expect("update");
        // by hand: the actor gradient from e's critics as they are, applied
        // before any critic step
        e.policy.sub.power_iteration(3).expect("pi");
        let lr = e.hyper.lr * e.hyper.lr_factor_for(Algo::Mupo, 2);
        let (_, _, _, grads) = e.actor_grads(&b, 2, &mut re).expect("grads");
        e.policy_opt.step(&grads, lr).expect("step");
        assert_eq!(policy_numbers(&a), policy_numbers(&e));
        // the other order gives another policy
        let (mut c, mut rc) = run(false);
        c.update(&b, 2, &mut rc).expect("update");
        let (pa, pc) = (policy_numbers(&a), policy_numbers(&c));
        let diff = pa
            .iter()
            .zip(&pc)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f32, f32::max);
        assert!(diff > 0.0, "{diff}");
        assert!(Hyper::preset(Preset::Paper).actor_first);
        assert!(!Hyper::preset(Preset::Quick).actor_first);
    }

    #[test]
    fn sac_critic_loss_is_the_full_squared_error() {
        let b = batch(6);
        for half in [false, true] {
            let a = tiny(Algo::Sac, |h| h.sac_half_mse = half);
            let t = Targets {
                y: (0..6).map(|i| i as f64 * 0.3 - 0.5).collect(),
                y_sample: vec![0.0; 6],
            };
            let (loss, _) = a.critic_loss(&b, &t, &mut [None, None]).expect("loss");
            let x = Tensor::cat(&[&b.obs, &b.act], 1).expect("x");
            let mut want = 0.0;
            for j in 0..2 {
                let (q, _) = a.critics.eval(j, false, &x, true).expect("eval");
                let q: Vec<f32> = q.to_vec1().expect("v");
                want += q
                    .iter()
                    .zip(&t.y)
                    .map(|(&q, y)| (q as f64 - y).powi(2))
                    .sum::<f64>()
                    / 6.0;
            }
            if half {
                want *= 0.5;
            }
            let got = loss.to_scalar::<f32>().expect("s") as f64;
            assert!((got - want).abs() < 1e-5 * want.max(1.0), "{got} vs {want}");
        }
        assert!(!Hyper::preset(Preset::Paper).sac_half_mse);
    }

    #[test]
    fn critics_see_physical_actions_and_densities_carry_the_box_scale() {
        let vehicle = [[-0.5, 0.5], [-1.5, 1.5]];
        let mut a = tiny(Algo::Mupo, |_| {});
        a.set_action_box(&vehicle).expect("box");
        let plain = tiny(Algo::Mupo, |h| h.physical_actions = false);
        let u = Tensor::new(&[[1.0f32, -1.0], [0.5, 0.2]], &Device::Cpu).expect("u");
        let p: Vec<Vec<f32>> = a.critic_action(&u).expect("map").to_vec2().expect("v");
        assert_eq!(p, vec![vec![0.5, -1.5], vec![0.25, 0.3]]);
        // -log(0.5) - log(1.5) = +0.2877 on every log density
        assert!((a.log_scale - (0.5f64.ln() + 1.5f64.ln())).abs() < 1e-12);
        // same networks (same seed): the critic loss on actions in [-1, 1]
        // equals the unmapped agent's on the physical actions
        let b = batch(6);
        let t = Targets {
            y: (0..6).map(|i| i as f64 * 0.2).collect(),
            y_sample: (0..6).map(|i| i as f64 * 0.25).collect(),
        };
        let phys = Batch {
            act: a.critic_action(&b.act).expect("map"),
            obs: b.obs.clone(),
            next: b.next.clone(),
            rew: b.rew.clone(),
            terminal: b.terminal.clone(),
        };
        let (la, _) = a.critic_loss(&b, &t, &mut [None, None]).expect("loss");
        let (lp, _) = plain
            .critic_loss(&phys, &t, &mut [None, None])
            .expect("loss");
        let (la, lp) = (
            la.to_scalar::<f32>().expect("s"),
            lp.to_scalar::<f32>().expect("s"),
        );
        assert!((la - lp).abs() < 1e-5 * la.abs().max(1.0), "{la} vs {lp}");
        // the entropy the temperature sees shifts by the scale term
        let eps = Tensor::zeros((6, 2, 2), candle_core::DType::F32, &Device::Cpu).expect("eps");
        let ea = a
            .actor_loss(&b, &eps, 0, &mut ChaCha8Rng::seed_from_u64(1))
            .expect("a");
        let ep = plain
            .actor_loss(&b, &eps, 0, &mut ChaCha8Rng::seed_from_u64(1))
            .expect("a");
        let shift = ea.mean_logp - ep.mean_logp;
        assert!((shift - (-(0.75f64).ln())).abs() < 1e-5, "{shift}");
        // without the option the box changes nothing
        let mut q = tiny(Algo::Mupo, |h| h.physical_actions = false);
        q.set_action_box(&vehicle).expect("box");
        assert_eq!(q.log_scale, 0.0);
        let same: Vec<Vec<f32>> = q.critic_action(&u).expect("map").to_vec2().expect("v");
        assert_eq!(same, vec![vec![1.0, -1.0], vec![0.5, 0.2]]);
    }

    #[test]
    fn policy_log_std_is_clamped_at_one_in_the_paper_preset() {
        let a = tiny(Algo::Mupo, |_| {});
        raise_log_std(&a, 5.0);
        let (_, _, s) = a.policy.numbers(&obs(4, 1)).expect("numbers");
        assert!(s.iter().all(|&v| v == 1.0), "{s:?}");
        // the quick preset's bound is 2
        let q = tiny(Algo::Mupo, |h| {
            h.log_std_max = Hyper::preset(Preset::Quick).log_std_max
        });
        raise_log_std(&q, 5.0);
        let (_, _, s) = q.policy.numbers(&obs(4, 1)).expect("numbers");
        assert!(s.iter().all(|&v| v == 2.0), "{s:?}");
        // below the bound the output passes unclamped
        let a = tiny(Algo::Sac, |_| {});
        let (_, _, s) = a.policy.numbers(&obs(4, 1)).expect("numbers");
        assert!(s.iter().all(|&v| v < 1.0) && s.iter().any(|&v| v != 0.0));
    }

    /// The gate's f32 softmax (of two clamped logits) is within 1e-5
    /// relative of the exact probability of its f32 inputs, the margin the
    /// policy bound's blended gate assumes (`kernel::policy::net::
    /// argmax_probability`): the worst of 200,000 random pairs stays under
    /// a quarter of it (1.06e-6 measured on 2026-12-21).
    #[test]
    fn the_gate_softmax_is_within_the_bound_s_stated_error() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 100_000;
        let l: Vec<f32> = (0..2 * n)
            .map(|_| rng.random_range(-12.0f32..12.0))
            .collect();
        let t = Tensor::from_vec(l.clone(), (n, 2), &Device::Cpu).expect("tensor");
        let p: Vec<f32> = softmax(&t.clamp(-GATE_CLAMP, GATE_CLAMP).expect("clamp"))
            .expect("softmax")
            .flatten_all()
            .expect("flat")
            .to_vec1()
            .expect("vec");
        let mut worst = 0.0f64;
        for i in 0..n {
            let c = |x: f32| (x as f64).clamp(-GATE_CLAMP, GATE_CLAMP);
            let (a, b) = (c(l[2 * i]), c(l[2 * i + 1]));
            for (j, d) in [(0, b - a), (1, a - b)] {
                let exact = 1.0 / (1.0 + d.exp());
                worst = worst.max((p[2 * i + j] as f64 - exact).abs() / exact);
            }
        }
        assert!(worst < 2.5e-6, "worst relative error {worst}");
    }
}
