//! Algorithms and hyper-parameters: the paper's defaults (REFERENCE.md),
//! the `quick` preset, and overrides from `[train]` and the command line.

use crate::spec::Train;

/// Lower clamp of the policy's log std.
pub const LOG_STD_MIN: f64 = -20.0;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    /// Gaussian-mixture policy (the paper's bifurcated policy).
    Mupo,
    /// Soft actor-critic with one tanh-Gaussian (continuous baseline).
    Sac,
    /// DSAC-T: distributional critics, one tanh-Gaussian (continuous baseline).
    Dsac,
}

impl Algo {
    pub fn parse(s: &str) -> Option<Algo> {
        match s {
            "mupo" => Some(Algo::Mupo),
            "sac" => Some(Algo::Sac),
            "dsac" => Some(Algo::Dsac),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Algo::Mupo => "mupo",
            Algo::Sac => "sac",
            Algo::Dsac => "dsac",
        }
    }

    /// Distributional (DSAC-T) critics?
    pub fn distributional(self) -> bool {
        self != Algo::Sac
    }
}

/// How MUPO finds the action the forward-KL term pulls a component toward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FwdKl {
    /// Best of a (8 + 1)^dim grid of actions under Q1 (default, dim <= 3).
    Grid,
    /// Langevin ascent on Q1 / alpha from each component mean (any dim).
    Langevin,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    Paper,
    Quick,
    /// Quick's schedule with 3 x 128 networks, for policies the quick
    /// 2 x 64 ones cannot hold clean at a mode switch (the point-mass
    /// Bypass, specs/bypass-point.toml: docs/results.md gives the seeds).
    Wide,
}

impl Preset {
    pub const ALL: [Preset; 3] = [Preset::Paper, Preset::Quick, Preset::Wide];

    /// The name `--preset` takes and run.json records.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Quick => "quick",
            Preset::Wide => "wide",
        }
    }

    /// `--preset`'s value (one parser for `train` and `confirm`).
    pub fn parse(s: &str) -> Result<Preset, String> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| format!("expected paper, quick or wide, got {s:?}"))
    }
}

/// Every hyper-parameter of a run. Defaults are the paper's; where the
/// paper's table and the published implementation differ, the
/// implementation's value is used (Lipschitz bound 2.0, initial log alpha 1,
/// alpha learning rate 2e-4, Adam betas (0.9, 0.999); REFERENCE.md,
/// "Corrections").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hyper {
    pub iterations: u64,
    /// Parallel environments; each iteration steps each once.
    pub envs: usize,
    pub batch: usize,
    pub buffer: usize,
    /// Transitions collected before updates start (uniform random actions,
    /// or the initial policy's with `warmup_policy`).
    pub warmup: usize,
    /// The warm-up samples the initial policy (the published sampler) rather
    /// than uniform random actions.
    #[serde(default)]
    pub warmup_policy: bool,
    /// The environments act with a copy of the policy refreshed every
    /// `sync_every` iterations (the published sampler's 100); 1: always the
    /// current policy.
    #[serde(default = "one")]
    pub sync_every: u64,
    pub hidden: usize,
    pub layers: usize,
    /// Mixture components (MUPO; 1 for SAC and DSAC).
    pub components: usize,
    pub gamma: f64,
    pub tau: f64,
    pub lr: f64,
    pub lr_final: f64,
    /// SAC's and DSAC's final learning rate where it differs from
    /// `lr_final` (the published baselines decay by 0.01, MUPO by 0.05).
    #[serde(default)]
    pub lr_final_baseline: Option<f64>,
    pub alpha_lr: f64,
    /// The temperature's learning rate decays with the others (false: it
    /// stays `alpha_lr`, as in the published code).
    #[serde(default = "yes")]
    pub alpha_lr_decays: bool,
    pub init_alpha: f64,
    pub beta1: f64,
    pub beta2: f64,
    /// Upper clamp of the policy's log std (the published code: 1; lower
    /// clamp -20).
    #[serde(default = "two")]
    pub log_std_max: f64,
    /// The entropy in the actor and temperature losses uses the mixture's
    /// log-density at each component's sample, log sum_j g_j pi_j(a_i), as
    /// the published code does (false: the component's own log pi_i(a_i)).
    #[serde(default)]
    pub mixture_entropy: bool,
    /// The deterministic action near gate ties (the published `mode()`):
    /// with the top two components' squashed means `[lo, hi]` apart
    /// (normalized by the action box's width, `|tanh mu_1 - tanh mu_2| / 2`),
    /// below `lo` the gate-weighted blend `p_1 a_1 + (1 - p_1) a_2`, above `hi`
    /// the argmax component's `a_1`, linear in between. None: always `a_1`.
    #[serde(default)]
    pub mode_blend: Option<[f64; 2]>,
    /// Distributional critics with separate networks for the mean and the
    /// log std, the log std soft-bounded into [-0.1, 4] by tanh (the
    /// published ActionValueDistri); false: one network with two outputs,
    /// the log std clamped.
    #[serde(default)]
    pub critic_split: bool,
    /// On policy iterations, the actor's gradient is taken from the critics
    /// before their step (the published update computes every gradient,
    /// then steps); false: after it.
    #[serde(default)]
    pub actor_first: bool,
    /// SAC's critic loss is half the squared error per critic (false: the
    /// full squared error, as the published sac.py).
    #[serde(default = "yes")]
    pub sac_half_mse: bool,
    /// The critics see physical actions (the simulator's action box) and
    /// log-probabilities are densities of the physical action, with the
    /// box's scale term `-sum_j log((hi_j - lo_j) / 2)`, as in the published
    /// code; false: actions in [-1, 1] and their densities.
    #[serde(default)]
    pub physical_actions: bool,
    /// Policy, gate, alpha and targets update every `delay` iterations.
    pub delay: u64,
    pub lipschitz: f64,
    /// Factor on DSAC's policy mean outputs: the published dsac2 scripts
    /// set policy_Lipschitz_constant 5.0 without spectral normalization,
    /// which StochaPolicy applies as a plain factor on the mean.
    #[serde(default = "one_f")]
    pub dsac_mean_scale: f64,
    /// How MUPO's sub-policy meets `lipschitz`: true (the published code):
    /// every layer spectrally normalized to 1 and only the mean outputs
    /// scaled by `lipschitz`, three power-iteration steps per update (one
    /// per training forward pass of the published update); false: every
    /// layer to `lipschitz^(1/layers)`, means and log stds alike, one step.
    #[serde(default)]
    pub lipschitz_mean_only: bool,
    /// The constraint margin delta of training: the reward penalizes
    /// h > -delta (`[train] constraint_margin`; the published 0.1, which
    /// run files written before the option read).
    #[serde(default = "published_margin")]
    pub constraint_margin: f64,
    /// Initial forward-KL weight (decays linearly to 0).
    pub fwd_kl: f64,
    pub fwd_kl_method: FwdKl,
    /// Initial separation of the mixture components: component k's mean
    /// (before tanh) starts at radius `component_spread` and angle
    /// pi + 2 pi k / K in the first two action dimensions (0: every
    /// component starts at the network's random output, as in the published
    /// implementation).
    #[serde(default)]
    pub component_spread: f64,
    pub eval_every: u64,
    pub eval_starts: usize,
    pub checkpoint_every: u64,
    /// Flush subnormal floats to zero while training and evaluating
    /// ([`super::fpu`]): the same learning at a steady update time. Runs
    /// saved before the option read false.
    #[serde(default)]
    pub flush_denormals: bool,
    /// Stop once this many consecutive evaluations were safe and at the
    /// goal from every fixed start (0: run to `iterations`).
    #[serde(default)]
    pub stop_after_ok_evals: u32,
    /// Keep the best policy by evaluation in `best/` (safe and at the goal
    /// from every start first, then the higher mean return).
    #[serde(default)]
    pub keep_best: bool,
}

fn yes() -> bool {
    true
}

fn one() -> u64 {
    1
}

fn one_f() -> f64 {
    1.0
}

fn two() -> f64 {
    2.0
}

fn published_margin() -> f64 {
    crate::sim::DEFAULT_CONSTRAINT_MARGIN
}

impl Hyper {
    pub fn preset(p: Preset) -> Hyper {
        let paper = Hyper {
            iterations: 60_000,
            envs: 32,
            batch: 256,
            buffer: 100_000,
            warmup: 1_000,
            warmup_policy: true,
            sync_every: 100,
            hidden: 256,
            layers: 3,
            components: 2,
            gamma: 0.99,
            tau: 0.05,
            lr: 1e-3,
            lr_final: 5e-5,
            lr_final_baseline: Some(1e-5),
            alpha_lr: 2e-4,
            alpha_lr_decays: false,
            init_alpha: std::f64::consts::E,
            // the published code uses PyTorch's default Adam (0.9, 0.999);
            // the paper's table lists 0.99
            beta1: 0.9,
            beta2: 0.999,
            log_std_max: 1.0,
            mixture_entropy: true,
            mode_blend: Some([0.2, 0.3]),
            critic_split: true,
            actor_first: true,
            sac_half_mse: false,
            physical_actions: true,
            delay: 2,
            lipschitz: 2.0,
            lipschitz_mean_only: true,
            dsac_mean_scale: 5.0,
            constraint_margin: crate::sim::DEFAULT_CONSTRAINT_MARGIN,
            fwd_kl: 1.0,
            fwd_kl_method: FwdKl::Grid,
            component_spread: 0.0,
            eval_every: 2_000,
            eval_starts: 10,
            checkpoint_every: 5_000,
            flush_denormals: true,
            stop_after_ok_evals: 0,
            keep_best: false,
        };
        // Small networks and a short schedule: minutes on 2 cores.
        let quick = Hyper {
            iterations: 3_000,
            envs: 16,
            batch: 128,
            buffer: 50_000,
            warmup: 2_000,
            warmup_policy: false,
            sync_every: 1,
            hidden: 64,
            layers: 2,
            lr: 3e-3,
            lr_final: 3e-4,
            lr_final_baseline: None,
            alpha_lr: 3e-3,
            alpha_lr_decays: true,
            log_std_max: 2.0,
            mixture_entropy: false,
            mode_blend: None,
            critic_split: false,
            actor_first: false,
            sac_half_mse: true,
            physical_actions: false,
            lipschitz_mean_only: false,
            dsac_mean_scale: 1.0,
            init_alpha: 0.2,
            eval_every: 500,
            checkpoint_every: 1_000,
            // measured on specs/pillar-point.toml (16,000 iterations):
            // without it 0 of 2 seeds bifurcate, with it 3 of 4
            component_spread: 1.0,
            ..paper.clone()
        };
        match p {
            Preset::Paper => paper,
            Preset::Quick => quick,
            Preset::Wide => Hyper {
                hidden: 128,
                layers: 3,
                ..quick
            },
        }
    }

    /// Applies `[train]` overrides (keys as in SPEC-FORMAT's `[train]`).
    pub fn apply_train(&mut self, t: &Train) {
        let u = |k: &str| t.int(k).map(|v| v as u64);
        if let Some(v) = u("iterations") {
            self.iterations = v;
        }
        if let Some(v) = u("envs") {
            self.envs = v as usize;
        }
        if let Some(v) = u("batch") {
            self.batch = v as usize;
        }
        if let Some(v) = u("buffer") {
            self.buffer = v as usize;
        }
        if let Some(v) = u("warmup") {
            self.warmup = v as usize;
        }
        if let Some(v) = u("hidden") {
            self.hidden = v as usize;
        }
        if let Some(v) = u("layers") {
            self.layers = v as usize;
        }
        if let Some(v) = u("components") {
            self.components = v as usize;
        }
        if let Some(v) = u("eval_every") {
            self.eval_every = v;
        }
        if let Some(v) = u("eval_starts") {
            self.eval_starts = v as usize;
        }
        if let Some(v) = u("checkpoint_every") {
            self.checkpoint_every = v;
        }
        if let Some(v) = u("stop_after_ok_evals") {
            self.stop_after_ok_evals = u32::try_from(v).unwrap_or(u32::MAX);
        }
        if t.float("lr_final").is_some() {
            // one final rate for every algorithm
            self.lr_final_baseline = None;
        }
        let f = |k: &str| t.float(k);
        for (k, slot) in [
            ("gamma", &mut self.gamma),
            ("tau", &mut self.tau),
            ("lr", &mut self.lr),
            ("lr_final", &mut self.lr_final),
            ("alpha_lr", &mut self.alpha_lr),
            ("init_alpha", &mut self.init_alpha),
            ("lipschitz", &mut self.lipschitz),
            ("fwd_kl", &mut self.fwd_kl),
            ("component_spread", &mut self.component_spread),
            ("constraint_margin", &mut self.constraint_margin),
        ] {
            if let Some(v) = f(k) {
                *slot = v;
            }
        }
    }

    /// Problems with the values, all at once.
    pub fn check(&self) -> Result<(), String> {
        let mut p = Vec::new();
        if self.iterations == 0 {
            p.push("iterations must be positive".to_string());
        }
        for (k, v) in [
            ("envs", self.envs),
            ("batch", self.batch),
            ("buffer", self.buffer),
            ("hidden", self.hidden),
            ("layers", self.layers),
            ("components", self.components),
            ("eval_starts", self.eval_starts),
        ] {
            if v == 0 {
                p.push(format!("{k} must be positive"));
            }
        }
        for (k, v, max) in [
            ("envs", self.envs, 65_536),
            ("batch", self.batch, 65_536),
            ("buffer", self.buffer, 10_000_000),
            ("hidden", self.hidden, 4096),
            ("layers", self.layers, 16),
            ("components", self.components, 16),
            ("eval_starts", self.eval_starts, 100_000),
        ] {
            if v > max {
                p.push(format!("{k} must be at most {max}, got {v}"));
            }
        }
        if self.iterations > 1_000_000_000 {
            p.push(format!(
                "iterations must be at most 1e9, got {}",
                self.iterations
            ));
        }
        if self.batch > self.buffer {
            p.push(format!(
                "batch ({}) must not exceed buffer ({})",
                self.batch, self.buffer
            ));
        }
        for (k, v) in [
            ("lr", self.lr),
            ("lr_final", self.lr_final),
            ("alpha_lr", self.alpha_lr),
            ("init_alpha", self.init_alpha),
            ("lipschitz", self.lipschitz),
            ("dsac_mean_scale", self.dsac_mean_scale),
            (
                "lr_final_baseline",
                self.lr_final_baseline.unwrap_or(self.lr_final),
            ),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                p.push(format!("{k} must be a positive number, got {v}"));
            }
        }
        if !(self.log_std_max.is_finite() && self.log_std_max > LOG_STD_MIN) {
            p.push(format!(
                "log_std_max must be a number above {LOG_STD_MIN}, got {}",
                self.log_std_max
            ));
        }
        if !(self.constraint_margin.is_finite() && self.constraint_margin >= 0.0) {
            p.push(format!(
                "constraint_margin must be a finite number >= 0, got {}",
                self.constraint_margin
            ));
        }
        if let Some([lo, hi]) = self.mode_blend
            && !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi)
        {
            p.push(format!(
                "mode_blend must be two numbers 0 <= lo < hi, got [{lo}, {hi}]"
            ));
        }
        if !(0.0..1.0).contains(&self.gamma) {
            p.push(format!("gamma must be in [0, 1), got {}", self.gamma));
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            p.push(format!("tau must be in (0, 1], got {}", self.tau));
        }
        if self.delay == 0
            || self.eval_every == 0
            || self.checkpoint_every == 0
            || self.sync_every == 0
        {
            p.push("delay, eval_every, checkpoint_every and sync_every must be positive".into());
        }
        if p.is_empty() {
            Ok(())
        } else {
            Err(p.join("; "))
        }
    }

    /// Learning-rate factor at iteration `it`: geometric from 1 to
    /// `lr_final / lr` over the run.
    pub fn lr_factor(&self, it: u64) -> f64 {
        let f = (it as f64 / self.iterations as f64).min(1.0);
        (self.lr_final / self.lr).powf(f)
    }

    /// Learning-rate factor of `algo` at iteration `it`: as
    /// [`Hyper::lr_factor`], toward `lr_final_baseline` for SAC and DSAC
    /// where it is set.
    pub fn lr_factor_for(&self, algo: Algo, it: u64) -> f64 {
        match self.lr_final_baseline {
            Some(last) if algo != Algo::Mupo => {
                let f = (it as f64 / self.iterations as f64).min(1.0);
                (last / self.lr).powf(f)
            }
            _ => self.lr_factor(it),
        }
    }

    /// The temperature's learning rate at iteration `it`.
    pub fn alpha_lr_at(&self, it: u64) -> f64 {
        if self.alpha_lr_decays {
            self.alpha_lr * self.lr_factor(it)
        } else {
            self.alpha_lr
        }
    }

    /// Forward-KL weight at iteration `it`: linear from `fwd_kl` to 0.
    pub fn fwd_kl_weight(&self, it: u64) -> f64 {
        self.fwd_kl * (1.0 - (it as f64 / self.iterations as f64).min(1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_runs_flush_denormals_and_old_run_files_do_not() {
        for p in Preset::ALL {
            assert!(Hyper::preset(p).flush_denormals);
        }
        // a run file written before the option has no key: it resumes as it ran
        let mut v = serde_json::to_value(Hyper::preset(Preset::Paper)).expect("ser");
        v.as_object_mut().expect("object").remove("flush_denormals");
        let old: Hyper = serde_json::from_value(v).expect("an old run's hyper reads");
        assert!(!old.flush_denormals);
    }

    #[test]
    fn the_wide_preset_is_quick_with_three_layers_of_128() {
        let (q, w) = (Hyper::preset(Preset::Quick), Hyper::preset(Preset::Wide));
        assert_eq!((w.hidden, w.layers), (128, 3));
        assert_eq!((q.hidden, q.layers), (64, 2));
        assert_eq!(
            Hyper {
                hidden: 128,
                layers: 3,
                ..q
            },
            w
        );
        assert_eq!(Preset::parse("wide"), Ok(Preset::Wide));
        let e = Preset::parse("huge").expect_err("not a preset");
        assert!(e.contains("paper, quick or wide"), "{e}");
    }

    #[test]
    fn the_constraint_margin_is_the_published_one_unless_set() {
        for p in Preset::ALL {
            assert_eq!(Hyper::preset(p).constraint_margin, 0.1);
        }
        // a run file written before the option reads the margin it trained with
        let mut v = serde_json::to_value(Hyper::preset(Preset::Paper)).expect("ser");
        v.as_object_mut()
            .expect("object")
            .remove("constraint_margin");
        let old: Hyper = serde_json::from_value(v).expect("an old run's hyper reads");
        assert_eq!(old.constraint_margin, 0.1);
        let mut t = Train::default();
        t.floats.push(("constraint_margin".into(), 0.25));
        let mut h = Hyper::preset(Preset::Quick);
        h.apply_train(&t);
        assert_eq!(h.constraint_margin, 0.25);
        assert!(h.check().is_ok());
        for bad in [-0.01, f64::NAN, f64::INFINITY] {
            let e = Hyper {
                constraint_margin: bad,
                ..Hyper::preset(Preset::Paper)
            }
            .check()
            .expect_err("refused");
            assert!(
                e.contains("constraint_margin must be a finite number >= 0"),
                "{e}"
            );
        }
        // 0 is allowed: the penalty from h > 0, as in evaluation
        let zero = Hyper {
            constraint_margin: 0.0,
            ..Hyper::preset(Preset::Paper)
        };
        assert!(zero.check().is_ok());
    }

    #[test]
    fn paper_defaults_and_schedules() {
        let h = Hyper::preset(Preset::Paper);
        assert_eq!(
            (h.iterations, h.batch, h.hidden, h.layers),
            (60_000, 256, 256, 3)
        );
        assert!((h.lr_factor(0) - 1.0).abs() < 1e-12);
        assert!((h.lr * h.lr_factor(60_000) - 5e-5).abs() < 1e-12);
        assert!((h.fwd_kl_weight(30_000) - 0.5).abs() < 1e-12);
        assert!(h.check().is_ok());
        // the published code's Adam: PyTorch's defaults, in both presets
        assert_eq!((h.beta1, h.beta2), (0.9, 0.999));
        let q = Hyper::preset(Preset::Quick);
        assert_eq!((q.beta1, q.beta2), (0.9, 0.999));
        // the temperature's rate stays 2e-4 while the others decay 20x
        for it in [0, 1_000, 30_000, 60_000] {
            assert_eq!(h.alpha_lr_at(it), 2e-4);
        }
        assert!((h.lr * h.lr_factor(30_000) - 1e-3 * 0.05f64.sqrt()).abs() < 1e-12);
        // the published baselines decay by 0.01, MUPO by 0.05
        let end = |a: Algo, h: &Hyper| h.lr * h.lr_factor_for(a, h.iterations);
        assert!((end(Algo::Mupo, &h) - 5e-5).abs() < 1e-15);
        assert!((end(Algo::Sac, &h) - 1e-5).abs() < 1e-15);
        assert!((end(Algo::Dsac, &h) - 1e-5).abs() < 1e-15);
        assert!((h.lr * h.lr_factor_for(Algo::Sac, 30_000) - 1e-4).abs() < 1e-15);
        // quick: one schedule for all
        assert_eq!(end(Algo::Sac, &q), end(Algo::Mupo, &q));
        // the quick preset keeps its decaying temperature rate
        assert!((q.alpha_lr_at(3_000) - 3e-4).abs() < 1e-12);
        assert_eq!(q.alpha_lr_at(0), 3e-3);
        let bad = Hyper {
            batch: 0,
            gamma: 1.5,
            ..h
        };
        let e = bad.check().expect_err("bad values");
        assert!(e.contains("batch") && e.contains("gamma"), "{e}");
    }
}
