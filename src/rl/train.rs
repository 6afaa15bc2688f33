//! The training loop: vector environments, warm-up, updates, evaluation on
//! fixed starts, CSV logs, checkpoints and resume.

use super::agent::{Agent, Losses, Policy};
use super::buffer::Replay;
use super::config::{Algo, Hyper};
use super::fpu::Flush;
use super::starts::StartMix;
use crate::geometry::Pt;
use crate::sim::{self, Mode, Sim, State};
use crate::spec::Problem;
use candle_core::{Device, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum TrainError {
    #[error(transparent)]
    Sim(#[from] sim::SimError),
    #[error("tensor error: {0}")]
    Tensor(#[from] candle_core::Error),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{0}")]
    Checkpoint(String),
    #[error("bad hyper-parameters: {0}")]
    Hyper(String),
    /// A controller given from outside (a Python callable, an ONNX file)
    /// failed or answered in the wrong shape.
    #[error("the policy failed: {0}")]
    Policy(String),
    /// The run-time gate rule cannot be applied to this controller.
    #[error("{0}")]
    Gate(String),
    #[error(
        "training diverged at iteration {iteration}: {what} is not finite; the last good checkpoint (iteration {kept}) is kept"
    )]
    NotFinite {
        iteration: u64,
        what: String,
        kept: u64,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// What the gate (the verifier run before training) said.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GateRecord {
    pub verdict: String,
    pub reasons: Vec<String>,
    pub required_modes: Option<u32>,
    /// Training went ahead although the verdict rules this policy out.
    pub forced: bool,
}

/// Everything that defines a run (written once, checked on resume).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    pub tool_version: String,
    pub spec: String,
    pub spec_sha256: String,
    pub env: String,
    pub algo: Algo,
    pub seed: u64,
    pub threads: usize,
    pub preset: String,
    pub hyper: Hyper,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub gate: Option<GateRecord>,
    /// Where episodes start, when not uniformly over X_init (a repair
    /// round's mixture).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub starts: Option<StartMix>,
    /// The trained policy this run continued from (a repair round), and
    /// what of its training state came with it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_start: Option<WarmStart>,
}

/// A run that began from another run's networks ([`Trainer::warm_start`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WarmStart {
    /// The checkpoint folder the networks came from, its iteration, and
    /// the sha256 of its `policy.safetensors`.
    pub from: String,
    pub from_iteration: u64,
    pub policy_sha256: String,
    /// The optimizer moments and the replay buffer came from that
    /// checkpoint's `state.safetensors`. False: it had none, so the
    /// optimizers start fresh and the buffer starts empty.
    pub state_restored: bool,
    /// Transitions of the loaded policy collected before the first update
    /// (what the buffer lacks of the run's warm-up).
    pub warmup: usize,
}

/// What a run continued from another one changes ([`Trainer::warm_start`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Continuation {
    pub iterations: u64,
    pub seed: u64,
    pub threads: usize,
    pub starts: Option<StartMix>,
    /// Transitions of the loaded policy collected before the first update
    /// when the buffer starts empty (at least the run's own warm-up).
    pub warmup: usize,
}

/// The seeded generator's position.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RngState {
    pub seed: u64,
    pub stream: u64,
    /// Word position, as a decimal string (u128 does not fit JSON numbers).
    pub word_pos: String,
}

fn rng_state(r: &ChaCha8Rng, seed: u64) -> RngState {
    RngState {
        seed,
        stream: r.get_stream(),
        word_pos: r.get_word_pos().to_string(),
    }
}

fn rng_restore(s: &RngState) -> Result<ChaCha8Rng, TrainError> {
    let mut r = ChaCha8Rng::seed_from_u64(s.seed);
    r.set_stream(s.stream);
    let pos: u128 = s
        .word_pos
        .parse()
        .map_err(|_| TrainError::Checkpoint(format!("bad rng word position {}", s.word_pos)))?;
    r.set_word_pos(pos);
    Ok(r)
}

/// The progress part of a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    pub iteration: u64,
    pub env_steps: u64,
    pub episodes: u64,
    pub updates: u64,
    pub rng: RngState,
    pub envs: Vec<State>,
    pub env_return: Vec<f64>,
    pub env_worst_h: Vec<f64>,
    pub replay_len: usize,
    pub replay_pos: usize,
    pub log_alpha: f64,
    pub alpha_m: f64,
    pub alpha_v: f64,
    pub policy_adam_step: u64,
    pub critic_adam_step: u64,
    pub mean_std: [Option<f64>; 2],
    pub last_eval: Option<EvalSummary>,
    /// The iteration the behaviour policy was last synced at
    /// (`Hyper::sync_every`).
    #[serde(default)]
    pub behaviour_synced: u64,
}

/// The format of `run.json` this version writes. From version 1 on, a run
/// file carries `checksums` and a file without them is refused; a file
/// without `format_version` (written before it) loads with a warning
/// ([`RunFile::unverified`]). Version 2 is written only by runs with a
/// start mixture or a warm start (`config.starts`, `config.warm_start`), so
/// that a version of topocert that cannot honour them refuses such a run
/// rather than resuming it with uniform starts; every other run stays 1.
pub const RUN_FORMAT_VERSION: u32 = 2;

/// `checkpoint/run.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub format_version: Option<u32>,
    pub config: RunConfig,
    pub progress: Progress,
    /// sha256 of the checkpoint's tensor files (absent in runs written
    /// before checksums; those load unchecked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checksums: Option<Checksums>,
}

impl RunFile {
    /// What a run file written before `format_version` leaves unchecked,
    /// as a warning to print; `None` when every file is verified.
    pub fn unverified(&self) -> Option<String> {
        match (self.format_version, &self.checksums) {
            (None, None) => Some(
                "the run file predates format_version 1 and has no checksums: its tensor files (policy.safetensors, state.safetensors) are loaded unverified".into(),
            ),
            _ => None,
        }
    }
}

/// sha256 of `policy.safetensors` and `state.safetensors`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checksums {
    pub policy: String,
    pub state: String,
}

/// Largest observation or action dimension a run file may declare.
const MAX_DIM: usize = 4096;

impl RunFile {
    /// A run file is input like a spec: every value is checked before it
    /// sizes an allocation or a loop.
    fn validate(&self) -> Result<(), String> {
        match self.format_version {
            Some(v) if v > RUN_FORMAT_VERSION => {
                return Err(format!(
                    "format_version {v}: this topocert reads run files up to version {RUN_FORMAT_VERSION}"
                ));
            }
            Some(v) if self.checksums.is_none() => {
                return Err(format!(
                    "format_version {v} needs `checksums` (sha256 of the tensor files), and they are missing: the file was edited or is incomplete"
                ));
            }
            _ => {}
        }
        let c = &self.config;
        c.hyper
            .check()
            .map_err(|e| format!("bad hyper-parameters: {e}"))?;
        if !(1..=MAX_DIM).contains(&c.obs_dim) || !(1..=MAX_DIM).contains(&c.act_dim) {
            return Err(format!(
                "obs_dim {} and act_dim {} must be in 1..={MAX_DIM}",
                c.obs_dim, c.act_dim
            ));
        }
        let p = &self.progress;
        if p.iteration > c.hyper.iterations {
            return Err(format!(
                "progress.iteration {} is beyond the run's {} iterations",
                p.iteration, c.hyper.iterations
            ));
        }
        if p.envs.len() != c.hyper.envs
            || p.env_return.len() != c.hyper.envs
            || p.env_worst_h.len() != c.hyper.envs
        {
            return Err(format!(
                "{} environment states for envs = {}",
                p.envs.len(),
                c.hyper.envs
            ));
        }
        if p.replay_len > c.hyper.buffer || p.replay_pos >= c.hyper.buffer.max(1) {
            return Err(format!(
                "replay_len {} / replay_pos {} do not fit buffer {}",
                p.replay_len, p.replay_pos, c.hyper.buffer
            ));
        }
        Ok(())
    }
}

/// Verifies a tensor file against the run file's checksum, when it has one.
fn verify_checksum(path: &Path, want: Option<&str>) -> Result<(), TrainError> {
    let Some(want) = want else {
        return Ok(());
    };
    let bytes = std::fs::read(path).map_err(io(path))?;
    let got = crate::spec::sha256_hex(&bytes);
    if got != want {
        return Err(TrainError::Checkpoint(format!(
            "{}: sha256 {}… does not match run.json's {}… (the file was changed or is incomplete)",
            path.display(),
            &got[..12],
            &want[..12.min(want.len())]
        )));
    }
    Ok(())
}

/// The JSON document of `topocert act --json`: one rollout of a trained
/// policy from one start (keys sorted).
#[derive(Debug, Clone, Serialize)]
pub struct ActDocument<'a> {
    pub checkpoint: String,
    pub algo: &'a str,
    pub iteration: u64,
    pub spec: String,
    pub start: Pt,
    pub reached_goal: bool,
    pub safe: bool,
    pub worst_h: f64,
    #[serde(rename = "return")]
    pub ret: f64,
    pub steps: u32,
    pub terminal: bool,
    pub first_mode: usize,
    pub gate: GateRule,
    pub mode_changes: usize,
    pub envelope_exceeded: f64,
    pub trajectory: Option<&'a [TraceStep]>,
}

impl ActDocument<'_> {
    /// Pretty JSON with a final newline.
    pub fn json(&self) -> String {
        crate::files::sorted_json(self)
    }
}

/// One closed-loop rollout of the deterministic policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    pub start: Pt,
    pub ret: f64,
    pub worst_h: f64,
    pub reached_goal: bool,
    pub safe: bool,
    pub terminal: bool,
    pub steps: u32,
    /// Fraction of steps outside the `[dynamics]` acceleration envelope.
    pub envelope_exceeded: f64,
    /// The component the gate picked at the start.
    pub first_mode: usize,
    pub trace: Option<Vec<TraceStep>>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceStep {
    pub t: f64,
    pub position: Pt,
    pub action: [f64; 2],
    pub mode: usize,
    pub h: f64,
    pub reward: f64,
}

/// Where the gate changes mode along a trace: (time, position, mode before,
/// mode after). A step's mode chose the action that ends at its position,
/// so the gate picked the later step's mode at the earlier step's state.
pub fn mode_changes(steps: &[TraceStep]) -> impl Iterator<Item = (f64, Pt, usize, usize)> + '_ {
    steps
        .windows(2)
        .filter(|w| w[0].mode != w[1].mode)
        .map(|w| (w[0].t, w[0].position, w[0].mode, w[1].mode))
}

/// Evaluation on the fixed starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalSummary {
    pub iteration: u64,
    pub mean_return: f64,
    pub worst_h: f64,
    pub goal_rate: f64,
    pub safe_rate: f64,
}

/// How a rollout turns a gated controller's outputs into its action, at
/// run time (the trained networks are the same either way).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "lowercase")]
pub enum GateRule {
    /// The controller's own [`Controller::act`]: for a trained agent the
    /// published `mode()`, the argmax component's mean blended with the
    /// runner-up's near gate ties. State feedback, no memory.
    Blend,
    /// A latched mode, one discrete memory per trajectory: the initial mode
    /// is the gate's argmax at t = 0 (ties to the lower index); the active
    /// mode changes only when another component's gate weight exceeds the
    /// active one's by more than `eps` (to the largest, ties to the lower
    /// index); the action is the active component's mean, never a blend.
    Hysteresis { eps: f64 },
}

impl GateRule {
    /// `blend` or `hysteresis:EPS` with EPS in [0, 1) (gate weights are
    /// probabilities, so a margin of 1 or more would never switch).
    pub fn parse(s: &str) -> Result<GateRule, String> {
        let s = s.trim();
        if s == "blend" {
            return Ok(GateRule::Blend);
        }
        let Some(eps) = s.strip_prefix("hysteresis:") else {
            return Err(format!(
                "expected `blend` or `hysteresis:EPS` (EPS in [0, 1), e.g. hysteresis:0.1), got {s:?}"
            ));
        };
        match eps.trim().parse::<f64>() {
            Ok(e) if (0.0..1.0).contains(&e) => Ok(GateRule::Hysteresis { eps: e }),
            _ => Err(format!(
                "the hysteresis margin EPS must be a number in [0, 1), got {eps:?}"
            )),
        }
    }
}

impl std::fmt::Display for GateRule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GateRule::Blend => write!(f, "blend"),
            GateRule::Hysteresis { eps } => write!(f, "hysteresis:{eps}"),
        }
    }
}

/// A gated controller's parts for a batch of `n` rows: each row's gate
/// weights and each component's own deterministic action.
#[derive(Debug, Clone, PartialEq)]
pub struct Components {
    /// Components per row (at least 1).
    pub k: usize,
    /// `n * k` gate weights, row-major.
    pub weights: Vec<f64>,
    /// `n * k` actions in [-1, 1]^2, row-major.
    pub actions: Vec<[f64; 2]>,
}

/// The latched mode after one step's gate weights `w`: with no mode yet
/// (t = 0), the argmax (ties to the lower index); else `active` unless the
/// largest other weight exceeds `w[active]` by more than `eps`.
pub fn latch(active: Option<usize>, w: &[f64], eps: f64) -> usize {
    let mut best = 0;
    for j in 1..w.len() {
        if w[j] > w[best] {
            best = j;
        }
    }
    match active {
        Some(m) if m < w.len() && w[best] - w[m] <= eps => m,
        _ => best,
    }
}

/// A deterministic state-feedback controller: a batch of observations
/// (`n` rows of `obs_dim`) to actions in [-1, 1]^2 and the mode used.
pub trait Controller {
    fn act(&self, obs: &[f32], n: usize) -> Result<(Vec<[f64; 2]>, Vec<usize>), TrainError>;

    /// Each row's gate weights and each component's action, for rules
    /// that pick the component themselves ([`GateRule::Hysteresis`]);
    /// None for a controller without a gate (an ONNX file, a Python
    /// callable, a hand-written controller).
    fn components(&self, _obs: &[f32], _n: usize) -> Result<Option<Components>, TrainError> {
        Ok(None)
    }

    /// The gate rule rollouts apply to this controller ([`WithGate`] sets
    /// one).
    fn gate_rule(&self) -> GateRule {
        GateRule::Blend
    }
}

/// A controller rolled out under a chosen [`GateRule`].
pub struct WithGate<'a> {
    pub inner: &'a dyn Controller,
    pub rule: GateRule,
}

impl<'a> WithGate<'a> {
    pub fn new(inner: &'a dyn Controller, rule: GateRule) -> WithGate<'a> {
        WithGate { inner, rule }
    }
}

impl Controller for WithGate<'_> {
    fn act(&self, obs: &[f32], n: usize) -> Result<(Vec<[f64; 2]>, Vec<usize>), TrainError> {
        self.inner.act(obs, n)
    }

    fn components(&self, obs: &[f32], n: usize) -> Result<Option<Components>, TrainError> {
        self.inner.components(obs, n)
    }

    fn gate_rule(&self) -> GateRule {
        self.rule
    }
}

impl Controller for Agent {
    fn act(&self, obs: &[f32], n: usize) -> Result<(Vec<[f64; 2]>, Vec<usize>), TrainError> {
        // in the floating-point mode it was trained in
        let _mode = Flush::here(self.hyper.flush_denormals);
        let t = Tensor::from_slice(obs, (n, obs.len() / n.max(1)), self.device())?;
        let (acts, modes) = self.policy.act(&t)?;
        Ok((acts.iter().map(|a| [a[0], a[1]]).collect(), modes))
    }

    /// The gate's probabilities and each component's squashed mean (the
    /// action [`Policy::act`] takes from a component alone).
    fn components(&self, obs: &[f32], n: usize) -> Result<Option<Components>, TrainError> {
        let _mode = Flush::here(self.hyper.flush_denormals);
        let t = Tensor::from_slice(obs, (n, obs.len() / n.max(1)), self.device())?;
        let (g, m, _) = self.policy.numbers(&t)?;
        let (k, d) = (self.policy.k, self.policy.d);
        let squash = |i: usize| (m[i] as f64).tanh();
        let actions = (0..g.len())
            .map(|c| [squash(c * d), if d > 1 { squash(c * d + 1) } else { 0.0 }])
            .collect();
        Ok(Some(Components {
            k,
            weights: g.iter().map(|&w| w as f64).collect(),
            actions,
        }))
    }
}

/// One step's actions and modes of `rows` (the trajectories' indices) under
/// the controller's gate rule; `latched` keeps each trajectory's mode.
fn gated_actions(
    agent: &dyn Controller,
    obs: &[f32],
    rows: &[usize],
    latched: &mut [Option<usize>],
) -> Result<(Vec<[f64; 2]>, Vec<usize>), TrainError> {
    let n = rows.len();
    let eps = match agent.gate_rule() {
        GateRule::Blend => return agent.act(obs, n),
        GateRule::Hysteresis { eps } => eps,
    };
    let c = agent.components(obs, n)?.ok_or_else(|| {
        TrainError::Gate(
            "--gate hysteresis needs the gate's weights and each component's action, and this policy gives only actions and modes (use --gate blend)".into(),
        )
    })?;
    if c.k == 0 || c.weights.len() != n * c.k || c.actions.len() != n * c.k {
        return Err(TrainError::Policy(format!(
            "{} gate weights and {} component actions for {n} observations of {} components",
            c.weights.len(),
            c.actions.len(),
            c.k
        )));
    }
    let mut acts = Vec::with_capacity(n);
    let mut modes = Vec::with_capacity(n);
    for (j, &i) in rows.iter().enumerate() {
        let m = latch(latched[i], &c.weights[j * c.k..(j + 1) * c.k], eps);
        latched[i] = Some(m);
        acts.push(c.actions[j * c.k + m]);
        modes.push(m);
    }
    Ok((acts, modes))
}

/// Rolls a deterministic controller out from every start, in lockstep,
/// with the spec's own obstacles, under its [`Controller::gate_rule`]
/// (a latched mode is carried from step to step per trajectory).
pub fn rollouts(
    sim: &Sim,
    agent: &dyn Controller,
    starts: &[Pt],
    trace: bool,
) -> Result<Vec<Rollout>, TrainError> {
    let states: Vec<State> = starts.iter().map(|&s| sim.reset(s)).collect();
    rollouts_from(sim, agent, starts, states, trace)
}

/// As [`rollouts`], from given initial states (`states[i]` the reset of
/// `starts[i]`).
pub fn rollouts_from(
    sim: &Sim,
    agent: &dyn Controller,
    starts: &[Pt],
    mut states: Vec<State>,
    trace: bool,
) -> Result<Vec<Rollout>, TrainError> {
    let n = starts.len();
    let od = sim.obs_dim();
    let mut out: Vec<Rollout> = starts
        .iter()
        .map(|&s| Rollout {
            start: s,
            ret: 0.0,
            worst_h: f64::NEG_INFINITY,
            reached_goal: false,
            safe: true,
            terminal: false,
            steps: 0,
            envelope_exceeded: 0.0,
            first_mode: 0,
            trace: trace.then(Vec::new),
        })
        .collect();
    let mut active: Vec<usize> = (0..n).collect();
    let mut outside = vec![0u32; n];
    let mut latched = vec![None; n];
    let mut obs = Vec::new();
    while !active.is_empty() {
        obs.clear();
        obs.resize(active.len() * od, 0.0);
        for (j, &i) in active.iter().enumerate() {
            sim.observe(&states[i], &mut obs[j * od..(j + 1) * od]);
        }
        let (acts, modes) = gated_actions(agent, &obs, &active, &mut latched)?;
        let mut still = Vec::with_capacity(active.len());
        for (j, &i) in active.iter().enumerate() {
            let a = [acts[j][0], acts[j][1]];
            if states[i].t == 0 {
                out[i].first_mode = modes[j];
            }
            let st = sim.step(&mut states[i], a, Mode::Eval);
            let r = &mut out[i];
            r.ret += st.reward;
            r.worst_h = r.worst_h.max(st.h);
            r.reached_goal |= st.in_goal;
            r.steps += 1;
            outside[i] += st.outside_envelope as u32;
            if let Some(tr) = &mut r.trace {
                tr.push(TraceStep {
                    t: states[i].t as f64 * sim.dt(),
                    position: sim.position(&states[i]),
                    action: a,
                    mode: modes[j],
                    h: st.h,
                    reward: st.reward,
                });
            }
            if st.done {
                r.terminal = st.terminal;
            } else {
                still.push(i);
            }
        }
        active = still;
    }
    for (r, o) in out.iter_mut().zip(outside) {
        r.safe = r.worst_h <= 0.0;
        r.envelope_exceeded = o as f64 / r.steps.max(1) as f64;
    }
    Ok(out)
}

/// One training run.
pub struct Trainer {
    pub config: RunConfig,
    pub sim: Sim,
    pub agent: Agent,
    pub replay: Replay,
    rng: ChaCha8Rng,
    envs: Vec<State>,
    env_return: Vec<f64>,
    env_worst_h: Vec<f64>,
    pub iteration: u64,
    pub env_steps: u64,
    pub episodes: u64,
    /// (return, worst h) of recently finished training episodes.
    pub recent: VecDeque<(f64, f64)>,
    pub eval_starts: Vec<Pt>,
    pub last_eval: Option<EvalSummary>,
    /// With `Hyper::sync_every` > 1: the copy of the policy the
    /// environments act with, and the iteration it was taken at.
    pub behaviour: Option<(Policy, u64)>,
}

/// What one iteration did.
#[derive(Debug, Clone, Copy, Default)]
pub struct IterStats {
    pub losses: Option<Losses>,
    pub update_ms: f64,
}

impl Trainer {
    pub fn new(
        problem: &Problem,
        algo: Algo,
        hyper: Hyper,
        seed: u64,
        threads: usize,
        preset: &str,
        gate: Option<GateRecord>,
    ) -> Result<Trainer, TrainError> {
        hyper.check().map_err(TrainError::Hyper)?;
        let mut sim = Sim::from_problem(problem)?;
        // the run's margin, as its run.json records it
        sim.set_constraint_margin(hyper.constraint_margin)?;
        let dev = Device::Cpu;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut agent = Agent::new(algo, &hyper, sim.obs_dim(), sim.act_dim(), &mut rng, &dev)?;
        agent.set_action_box(&sim.action_box())?;
        let replay = Replay::new(hyper.buffer, sim.obs_dim(), sim.act_dim());
        let envs: Vec<State> = (0..hyper.envs)
            .map(|_| {
                let s = sim.sample_start(&mut rng);
                sim.reset_episode(s, &mut rng)
            })
            .collect();
        let config = RunConfig {
            tool_version: env!("CARGO_PKG_VERSION").into(),
            spec: problem.source.path.display().to_string(),
            spec_sha256: problem.source.sha256.clone(),
            env: sim.name().into(),
            algo,
            seed,
            threads,
            preset: preset.into(),
            obs_dim: sim.obs_dim(),
            act_dim: sim.act_dim(),
            hyper: hyper.clone(),
            gate,
            starts: None,
            warm_start: None,
        };
        let eval_starts = sim::even_starts(sim.init(), hyper.eval_starts);
        let behaviour = if hyper.sync_every > 1 {
            Some((agent.policy.duplicate()?, 0))
        } else {
            None
        };
        Ok(Trainer {
            behaviour,
            config,
            env_return: vec![0.0; envs.len()],
            env_worst_h: vec![f64::NEG_INFINITY; envs.len()],
            envs,
            sim,
            agent,
            replay,
            rng,
            iteration: 0,
            env_steps: 0,
            episodes: 0,
            recent: VecDeque::new(),
            eval_starts,
            last_eval: None,
        })
    }

    /// One iteration: each environment steps once (during warm-up uniform
    /// random actions or, with `warmup_policy`, the initial policy's
    /// samples; then samples of the behaviour policy), then one update once
    /// the buffer holds `warmup` transitions.
    pub fn iterate(&mut self) -> Result<IterStats, TrainError> {
        let _mode = Flush::everywhere(self.config.hyper.flush_denormals);
        let od = self.sim.obs_dim();
        let ad = self.sim.act_dim();
        let n = self.envs.len();
        let mut obs = vec![0f32; n * od];
        for (i, s) in self.envs.iter().enumerate() {
            self.sim.observe(s, &mut obs[i * od..(i + 1) * od]);
        }
        let every = self.config.hyper.sync_every;
        if let Some((b, at)) = &mut self.behaviour
            && self.iteration >= *at + every
        {
            *b = self.agent.policy.duplicate()?;
            *at = self.iteration;
        }
        let acts: Vec<f32> =
            if self.replay.len < self.config.hyper.warmup && !self.config.hyper.warmup_policy {
                (0..n * ad)
                    .map(|_| self.rng.random_range(-1.0f32..1.0))
                    .collect()
            } else {
                let t = Tensor::from_slice(&obs, (n, od), self.agent.device())?;
                let policy = match &self.behaviour {
                    Some((b, _)) => b,
                    None => &self.agent.policy,
                };
                policy.sample(&t, &mut self.rng)?.0
            };
        let mut next = vec![0f32; n * od];
        let steps = sim::step_all(&self.sim, &mut self.envs, &acts, Mode::Train, &mut next);
        for (i, st) in steps.iter().enumerate() {
            self.replay.push(
                &obs[i * od..(i + 1) * od],
                &acts[i * ad..(i + 1) * ad],
                st.reward as f32,
                &next[i * od..(i + 1) * od],
                st.absorbing,
            );
            self.env_return[i] += st.reward;
            self.env_worst_h[i] = self.env_worst_h[i].max(st.h);
            self.env_steps += 1;
            if st.done {
                self.recent
                    .push_back((self.env_return[i], self.env_worst_h[i]));
                if self.recent.len() > 50 {
                    self.recent.pop_front();
                }
                self.episodes += 1;
                let s = self.draw_start();
                self.envs[i] = self.sim.reset_episode(s, &mut self.rng);
                self.env_return[i] = 0.0;
                self.env_worst_h[i] = f64::NEG_INFINITY;
            }
        }
        let mut stats = IterStats::default();
        if self.replay.len >= self.config.hyper.warmup.max(self.config.hyper.batch) {
            let t0 = std::time::Instant::now();
            let batch =
                self.replay
                    .sample(self.config.hyper.batch, &mut self.rng, self.agent.device())?;
            let l = self.agent.update(&batch, self.iteration, &mut self.rng)?;
            stats.update_ms = t0.elapsed().as_secs_f64() * 1e3;
            for (what, v) in [
                ("critic loss", Some(l.critic)),
                ("actor loss", l.actor),
                ("temperature", Some(l.alpha)),
            ] {
                if let Some(v) = v
                    && !v.is_finite()
                {
                    return Err(TrainError::NotFinite {
                        iteration: self.iteration,
                        what: what.into(),
                        kept: 0,
                    });
                }
            }
            stats.losses = Some(l);
        }
        self.iteration += 1;
        Ok(stats)
    }

    /// An episode's start: from the run's start mixture if it has one,
    /// else uniformly over X_init.
    fn draw_start(&mut self) -> Pt {
        match &self.config.starts {
            Some(m) => m.draw(self.sim.init(), &mut self.rng).0,
            None => self.sim.sample_start(&mut self.rng),
        }
    }

    /// Starts the run's episodes from `mix` (recorded in run.json): the
    /// running episodes are drawn again from it.
    pub fn with_starts(mut self, mix: StartMix) -> Result<Trainer, TrainError> {
        mix.check(self.sim.init())
            .map_err(|e| TrainError::Hyper(format!("start mixture: {e}")))?;
        self.config.starts = Some(mix);
        for i in 0..self.envs.len() {
            let s = self.draw_start();
            self.envs[i] = self.sim.reset_episode(s, &mut self.rng);
        }
        Ok(self)
    }

    /// A new run that continues the trained policy in `from` (a run
    /// directory or checkpoint folder): its networks and temperature, and
    /// its optimizer moments and replay buffer when the checkpoint has a
    /// `state.safetensors`; else fresh optimizers and an empty buffer that
    /// the loaded policy refills for `c.warmup` transitions. The schedule
    /// is a fine-tuning one: the learning rate stays at the run's final
    /// one, the forward-KL term is off, and the run goes `c.iterations`
    /// to the end (no early stop, no `best/`).
    pub fn warm_start(
        problem: &Problem,
        from: &Path,
        c: &Continuation,
    ) -> Result<Trainer, TrainError> {
        let ck = checkpoint_dir(from)?;
        let run = read_run(&ck)?;
        if run.config.spec_sha256 != problem.source.sha256 {
            return Err(TrainError::Checkpoint(format!(
                "{} was trained on a different spec: a run continues on its own spec",
                ck.display()
            )));
        }
        let mut h = run.config.hyper.clone();
        h.iterations = c.iterations;
        h.lr = h.lr_final;
        h.lr_final_baseline = None;
        h.fwd_kl = 0.0;
        h.stop_after_ok_evals = 0;
        h.keep_best = false;
        h.warmup = h.warmup.max(c.warmup);
        h.warmup_policy = true;
        let mut t = Trainer::new(
            problem,
            run.config.algo,
            h,
            c.seed,
            c.threads,
            &run.config.preset,
            run.config.gate.clone(),
        )?;
        t.load_networks_of(&ck, &run)?;
        let p = &run.progress;
        t.agent.log_alpha = p.log_alpha;
        t.agent.mean_std = p.mean_std;
        let sp = ck.join("state.safetensors");
        let state_restored = sp.is_file();
        if state_restored {
            t.load_state_of(&ck, &run)?;
            t.agent.alpha_m = p.alpha_m;
            t.agent.alpha_v = p.alpha_v;
        }
        // the environments act with the loaded policy from the start
        if let Some((b, _)) = &mut t.behaviour {
            *b = t.agent.policy.duplicate()?;
        }
        // the checksum load_networks_of verified, else (a run file from
        // before checksums) the file's own
        let policy_sha256 = match &run.checksums {
            Some(c) => c.policy.clone(),
            None => {
                let pp = ck.join("policy.safetensors");
                crate::spec::sha256_hex(&std::fs::read(&pp).map_err(io(&pp))?)
            }
        };
        t.config.warm_start = Some(WarmStart {
            from: ck.display().to_string(),
            from_iteration: p.iteration,
            policy_sha256,
            state_restored,
            // the transitions collected before the first update
            warmup: t.config.hyper.warmup.saturating_sub(t.replay.len),
        });
        match &c.starts {
            Some(m) => t.with_starts(m.clone()),
            None => Ok(t),
        }
    }

    /// The running episodes' states, one per environment.
    pub fn env_states(&self) -> &[State] {
        &self.envs
    }

    /// The deterministic policy from the fixed evaluation starts. What an
    /// episode draws besides its start (the Bypass car's distance) comes
    /// from a stream of its own, seeded by the run's seed and the
    /// iteration, so evaluating does not move the training stream.
    pub fn evaluate(&mut self) -> Result<EvalSummary, TrainError> {
        let _mode = Flush::everywhere(self.config.hyper.flush_denormals);
        let mut erng = ChaCha8Rng::seed_from_u64(self.config.seed ^ 0x65_7661_6c00);
        erng.set_stream(self.iteration);
        let states: Vec<State> = self
            .eval_starts
            .iter()
            .map(|&s| self.sim.reset_episode(s, &mut erng))
            .collect();
        let rs = rollouts_from(&self.sim, &self.agent, &self.eval_starts, states, false)?;
        let n = rs.len() as f64;
        let e = EvalSummary {
            iteration: self.iteration,
            mean_return: rs.iter().map(|r| r.ret).sum::<f64>() / n,
            worst_h: rs
                .iter()
                .map(|r| r.worst_h)
                .fold(f64::NEG_INFINITY, f64::max),
            goal_rate: rs.iter().filter(|r| r.reached_goal).count() as f64 / n,
            safe_rate: rs.iter().filter(|r| r.safe).count() as f64 / n,
        };
        self.last_eval = Some(e.clone());
        Ok(e)
    }

    fn progress(&self) -> Progress {
        Progress {
            iteration: self.iteration,
            env_steps: self.env_steps,
            episodes: self.episodes,
            updates: self.agent.updates,
            rng: rng_state(&self.rng, self.config.seed),
            envs: self.envs.clone(),
            env_return: self.env_return.clone(),
            env_worst_h: self
                .env_worst_h
                .iter()
                .map(|h| if h.is_finite() { *h } else { -1e300 })
                .collect(),
            replay_len: self.replay.len,
            replay_pos: self.replay.pos,
            log_alpha: self.agent.log_alpha,
            alpha_m: self.agent.alpha_m,
            alpha_v: self.agent.alpha_v,
            policy_adam_step: self.agent.policy_opt.step,
            critic_adam_step: self.agent.critic_opt.step,
            mean_std: self.agent.mean_std,
            last_eval: self.last_eval.clone(),
            behaviour_synced: self.behaviour.as_ref().map_or(0, |(_, at)| *at),
        }
    }

    /// The networks a policy needs (and the critics), PyTorch-compatible names.
    pub fn network_tensors(agent: &Agent) -> Vec<(String, Tensor)> {
        let mut t = agent.policy.sub.named("policy.sub");
        if let Some(g) = &agent.policy.gate {
            t.extend(g.named("policy.gate"));
        }
        for j in 0..2 {
            t.extend(agent.critics.q[j].named(&format!("critic{}", j + 1)));
            t.extend(agent.critics.target[j].named(&format!("critic{}_target", j + 1)));
            if let (Some(l), Some(lt)) = (&agent.critics.log_std, &agent.critics.target_log_std) {
                t.extend(l[j].named(&format!("critic{}_log_std", j + 1)));
                t.extend(lt[j].named(&format!("critic{}_log_std_target", j + 1)));
            }
        }
        t
    }

    /// Writes `dir/checkpoint/` atomically: the new checkpoint is complete in
    /// `checkpoint.new/` before it replaces the old one.
    pub fn save(&self, dir: &Path) -> Result<(), TrainError> {
        self.save_as(dir, "checkpoint")
    }

    /// The files of a checkpoint, written into the folder `new`.
    fn write_checkpoint(&self, new: &Path) -> Result<(), TrainError> {
        std::fs::create_dir_all(new).map_err(io(new))?;
        let saved = |p: PathBuf| {
            move |e: candle_core::Error| {
                TrainError::Checkpoint(format!("cannot write {}: {e}", p.display()))
            }
        };
        let nets = Self::network_tensors(&self.agent);
        let pp = new.join("policy.safetensors");
        candle_core::safetensors::save(
            &nets
                .into_iter()
                .collect::<std::collections::HashMap<_, _>>(),
            &pp,
        )
        .map_err(saved(pp.clone()))?;
        let mut state = self.agent.policy_opt.named("adam.policy")?;
        state.extend(self.agent.critic_opt.named("adam.critic")?);
        state.extend(self.replay.named(self.agent.device())?);
        if let Some((b, _)) = &self.behaviour {
            state.extend(b.named("behaviour"));
        }
        let sp = new.join("state.safetensors");
        candle_core::safetensors::save(
            &state
                .into_iter()
                .collect::<std::collections::HashMap<_, _>>(),
            &sp,
        )
        .map_err(saved(sp.clone()))?;
        let sum = |name: &str| -> Result<String, TrainError> {
            let p = new.join(name);
            Ok(crate::spec::sha256_hex(&std::fs::read(&p).map_err(io(&p))?))
        };
        let run = RunFile {
            format_version: Some(
                if self.config.starts.is_some() || self.config.warm_start.is_some() {
                    2
                } else {
                    1
                },
            ),
            config: self.config.clone(),
            progress: self.progress(),
            checksums: Some(Checksums {
                policy: sum("policy.safetensors")?,
                state: sum("state.safetensors")?,
            }),
        };
        let json = serde_json::to_string_pretty(&run).expect("run file serializes");
        let p = new.join("run.json");
        std::fs::write(&p, json).map_err(io(&p))?;
        Ok(())
    }

    /// [`Trainer::save`] into `dir/name` (`best` keeps the best policy by
    /// evaluation, loadable and resumable like a checkpoint): written into
    /// `name.new`, then swapped in. A failure (a full disk) names the file
    /// it was writing and leaves no `name.new` behind.
    pub fn save_as(&self, dir: &Path, name: &str) -> Result<(), TrainError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let new = dir.join(format!("{name}.new"));
        let cur = dir.join(name);
        let old = dir.join(format!("{name}.old"));
        if new.exists() {
            std::fs::remove_dir_all(&new).map_err(io(&new))?;
        }
        if let Err(e) = self.write_checkpoint(&new) {
            let _ = std::fs::remove_dir_all(&new);
            return Err(e);
        }
        if old.exists() {
            std::fs::remove_dir_all(&old).map_err(io(&old))?;
        }
        if cur.exists() {
            std::fs::rename(&cur, &old).map_err(io(&cur))?;
        }
        std::fs::rename(&new, &cur).map_err(io(&new))?;
        if old.exists() {
            std::fs::remove_dir_all(&old).map_err(io(&old))?;
        }
        Ok(())
    }

    /// The networks of the checkpoint `ck` (with its run file `run`),
    /// when its observation and action widths are this environment's.
    fn load_networks_of(&mut self, ck: &Path, run: &RunFile) -> Result<(), TrainError> {
        if (self.config.obs_dim, self.config.act_dim) != (run.config.obs_dim, run.config.act_dim) {
            return Err(TrainError::Checkpoint(format!(
                "{} declares observations of {} and actions of {}; this spec's environment has {} and {}",
                ck.display(),
                run.config.obs_dim,
                run.config.act_dim,
                self.config.obs_dim,
                self.config.act_dim
            )));
        }
        load_networks(&mut self.agent, ck, run)
    }

    /// The optimizer moments and the replay buffer of the checkpoint `ck`
    /// (its `state.safetensors`, checked against `run`'s checksum); the
    /// file's tensors for what else it holds (the behaviour policy).
    fn load_state_of(
        &mut self,
        ck: &Path,
        run: &RunFile,
    ) -> Result<std::collections::HashMap<String, Tensor>, TrainError> {
        let (sp, p) = (ck.join("state.safetensors"), &run.progress);
        verify_checksum(&sp, run.checksums.as_ref().map(|c| c.state.as_str()))?;
        let state = candle_core::safetensors::load(&sp, self.agent.device())
            .map_err(|e| TrainError::Checkpoint(format!("{}: {e}", sp.display())))?;
        self.agent
            .policy_opt
            .load("adam.policy", &state, p.policy_adam_step)?;
        self.agent
            .critic_opt
            .load("adam.critic", &state, p.critic_adam_step)?;
        self.replay.load(&state, p.replay_len, p.replay_pos)?;
        Ok(state)
    }

    /// Restores a run from `dir` (a run directory or its `checkpoint/`).
    pub fn resume(dir: &Path, problem: &Problem) -> Result<Trainer, TrainError> {
        let ck = checkpoint_dir(dir)?;
        let run = read_run(&ck)?;
        if run.config.spec_sha256 != problem.source.sha256 {
            return Err(TrainError::Checkpoint(format!(
                "{} was trained on a different spec (sha256 {}…, this spec {}…)",
                ck.display(),
                &run.config.spec_sha256[..12.min(run.config.spec_sha256.len())],
                &problem.source.sha256[..12]
            )));
        }
        let mut t = Trainer::new(
            problem,
            run.config.algo,
            run.config.hyper.clone(),
            run.config.seed,
            run.config.threads,
            &run.config.preset,
            run.config.gate.clone(),
        )?;
        if let Some(m) = &run.config.starts {
            t = t.with_starts(m.clone())?;
        }
        t.config.warm_start = run.config.warm_start.clone();
        t.load_networks_of(&ck, &run)?;
        let p = &run.progress;
        let sp = ck.join("state.safetensors");
        let state = t.load_state_of(&ck, &run)?;
        if let Some((b, at)) = &mut t.behaviour {
            b.load("behaviour", &state)
                .map_err(|e| TrainError::Checkpoint(format!("{}: {e}", sp.display())))?;
            *at = p.behaviour_synced;
        }
        if p.envs.len() != t.envs.len() {
            return Err(TrainError::Checkpoint("environment count differs".into()));
        }
        t.rng = rng_restore(&p.rng)?;
        t.envs = p.envs.clone();
        t.env_return = p.env_return.clone();
        t.env_worst_h = p.env_worst_h.clone();
        t.iteration = p.iteration;
        t.env_steps = p.env_steps;
        t.episodes = p.episodes;
        t.agent.updates = p.updates;
        t.agent.log_alpha = p.log_alpha;
        t.agent.alpha_m = p.alpha_m;
        t.agent.alpha_v = p.alpha_v;
        t.agent.mean_std = p.mean_std;
        t.last_eval = p.last_eval.clone();
        Ok(t)
    }
}

/// The checkpoint folder of a run directory (or the folder itself).
pub fn checkpoint_dir(dir: &Path) -> Result<PathBuf, TrainError> {
    for c in [
        dir.to_path_buf(),
        dir.join("checkpoint"),
        dir.join("checkpoint.old"),
    ] {
        if c.join("run.json").is_file() {
            return Ok(c);
        }
    }
    Err(TrainError::Checkpoint(format!(
        "{}: no checkpoint here (expected run.json in it or in its checkpoint/ folder)",
        dir.display()
    )))
}

pub fn read_run(ck: &Path) -> Result<RunFile, TrainError> {
    let p = ck.join("run.json");
    let text = crate::files::read_bounded(&p, crate::files::MAX_RUN_BYTES).map_err(io(&p))?;
    let run: RunFile = serde_json::from_slice(&text).map_err(|e| {
        TrainError::Checkpoint(format!("{}: not a topocert run file: {e}", p.display()))
    })?;
    run.validate()
        .map_err(|e| TrainError::Checkpoint(format!("{}: {e}", p.display())))?;
    Ok(run)
}

fn load_networks(agent: &mut Agent, ck: &Path, run: &RunFile) -> Result<(), TrainError> {
    let pp = ck.join("policy.safetensors");
    verify_checksum(&pp, run.checksums.as_ref().map(|c| c.policy.as_str()))?;
    let nets = candle_core::safetensors::load(&pp, agent.device())
        .map_err(|e| TrainError::Checkpoint(format!("{}: {e}", pp.display())))?;
    let wrap = |e: candle_core::Error| TrainError::Checkpoint(format!("{}: {e}", pp.display()));
    agent.policy.sub.load("policy.sub", &nets).map_err(wrap)?;
    if let Some(g) = &mut agent.policy.gate {
        g.load("policy.gate", &nets).map_err(wrap)?;
    }
    for j in 0..2 {
        agent.critics.q[j]
            .load(&format!("critic{}", j + 1), &nets)
            .map_err(wrap)?;
        agent.critics.target[j]
            .load(&format!("critic{}_target", j + 1), &nets)
            .map_err(wrap)?;
        if let Some(l) = &mut agent.critics.log_std {
            l[j].load(&format!("critic{}_log_std", j + 1), &nets)
                .map_err(wrap)?;
        }
        if let Some(l) = &mut agent.critics.target_log_std {
            l[j].load(&format!("critic{}_log_std_target", j + 1), &nets)
                .map_err(wrap)?;
        }
    }
    Ok(())
}

/// A trained policy, loaded for rollouts.
pub struct Loaded {
    pub run: RunFile,
    pub sim: Sim,
    pub agent: Agent,
}

/// Loads a checkpoint's networks to roll the policy out on `problem`, which
/// must be the spec the policy was trained on (same sha256).
pub fn load_policy(dir: &Path, problem: &Problem) -> Result<Loaded, TrainError> {
    load_policy_on(dir, problem, false)
}

/// [`load_policy`]; with `other_spec`, a policy trained on another spec is
/// accepted when its observation and action layout match this one's.
pub fn load_policy_on(
    dir: &Path,
    problem: &Problem,
    other_spec: bool,
) -> Result<Loaded, TrainError> {
    let ck = checkpoint_dir(dir)?;
    let run = read_run(&ck)?;
    if !other_spec && run.config.spec_sha256 != problem.source.sha256 {
        return Err(TrainError::Checkpoint(format!(
            "{} was trained on another spec (sha256 {}…; {} is {}…): a policy answers for the task it was trained on (--other-spec to roll it out here anyway)",
            ck.display(),
            &run.config.spec_sha256[..12.min(run.config.spec_sha256.len())],
            problem.source.path.display(),
            &problem.source.sha256[..12.min(problem.source.sha256.len())]
        )));
    }
    let sim = Sim::from_problem(problem)?;
    if sim.obs_dim() != run.config.obs_dim
        || sim.act_dim() != run.config.act_dim
        || sim.name() != run.config.env
    {
        return Err(TrainError::Checkpoint(format!(
            "{} was trained on {} ({} observations); this spec gives {} ({})",
            ck.display(),
            run.config.env,
            run.config.obs_dim,
            sim.name(),
            sim.obs_dim()
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(run.config.seed);
    let mut agent = Agent::new(
        run.config.algo,
        &run.config.hyper,
        run.config.obs_dim,
        run.config.act_dim,
        &mut rng,
        &Device::Cpu,
    )?;
    agent.set_action_box(&sim.action_box())?;
    load_networks(&mut agent, &ck, &run)?;
    Ok(Loaded { run, sim, agent })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::config::Preset;

    fn ring(edit: impl FnOnce(&mut Hyper)) -> Trainer {
        let p = crate::spec::load(Path::new("specs/ring.toml"), &Default::default()).expect("spec");
        let mut h = Hyper {
            iterations: 40,
            envs: 4,
            batch: 16,
            buffer: 500,
            warmup: 48,
            hidden: 16,
            layers: 1,
            eval_every: 1000,
            eval_starts: 3,
            checkpoint_every: 1000,
            ..Hyper::preset(Preset::Paper)
        };
        edit(&mut h);
        Trainer::new(&p, Algo::Mupo, h, 7, 1, "test", None).expect("trainer")
    }

    fn policy_numbers(p: &Policy) -> Vec<f32> {
        p.named("p")
            .iter()
            .flat_map(|(_, t)| t.flatten_all().expect("f").to_vec1::<f32>().expect("v"))
            .collect()
    }

    fn replay_actions(t: &Trainer) -> Vec<f32> {
        let named = t.replay.named(t.agent.device()).expect("named");
        let (_, a) = named.iter().find(|(k, _)| k == "replay.act").expect("act");
        a.flatten_all().expect("f").to_vec1().expect("v")
    }

    #[test]
    fn the_latch_starts_at_the_argmax_and_switches_only_past_its_margin() {
        // t = 0: the argmax, ties to the lower index
        assert_eq!(latch(None, &[0.3, 0.7], 0.2), 1);
        assert_eq!(latch(None, &[0.5, 0.5], 0.2), 0);
        assert_eq!(latch(None, &[0.2, 0.4, 0.4], 0.0), 1);
        // latched: kept until another weight exceeds the active one's by
        // more than eps (0.75 - 0.25 = 0.5 exactly is not more than 0.5)
        assert_eq!(latch(Some(0), &[0.45, 0.55], 0.2), 0);
        assert_eq!(latch(Some(0), &[0.25, 0.75], 0.5), 0);
        assert_eq!(latch(Some(0), &[0.25, 0.75], 0.25), 1);
        // with three components it switches to the largest
        assert_eq!(latch(Some(2), &[0.6, 0.3, 0.1], 0.4), 0);
        assert_eq!(latch(Some(2), &[0.4, 0.35, 0.25], 0.2), 2);
        // eps = 0: the argmax, but a tie keeps the active mode
        assert_eq!(latch(Some(1), &[0.5, 0.5], 0.0), 1);
        assert_eq!(latch(Some(1), &[0.51, 0.49], 0.0), 0);
        // one component: nothing to switch to
        assert_eq!(latch(Some(0), &[1.0], 0.0), 0);
    }

    #[test]
    fn gate_rules_parse_and_bad_ones_say_why() {
        assert_eq!(GateRule::parse("blend"), Ok(GateRule::Blend));
        assert_eq!(
            GateRule::parse("hysteresis:0.1"),
            Ok(GateRule::Hysteresis { eps: 0.1 })
        );
        assert_eq!(
            GateRule::parse("hysteresis:0"),
            Ok(GateRule::Hysteresis { eps: 0.0 })
        );
        for bad in [
            "hysteresis:1",
            "hysteresis:-0.1",
            "hysteresis:nan",
            "hysteresis:",
        ] {
            let e = GateRule::parse(bad).expect_err(bad);
            assert!(e.contains("must be a number in [0, 1)"), "{bad}: {e}");
        }
        let e = GateRule::parse("latch").expect_err("unknown");
        assert!(e.contains("expected `blend` or `hysteresis:EPS`"), "{e}");
        assert_eq!(
            GateRule::Hysteresis { eps: 0.1 }.to_string(),
            "hysteresis:0.1"
        );
        assert_eq!(
            serde_json::to_value(GateRule::Hysteresis { eps: 0.1 }).expect("json"),
            serde_json::json!({"rule": "hysteresis", "eps": 0.1})
        );
    }

    #[test]
    fn the_behaviour_policy_is_synced_every_n_iterations_and_runs_the_warm_up() {
        assert_eq!(Hyper::preset(Preset::Paper).sync_every, 100);
        assert!(Hyper::preset(Preset::Paper).warmup_policy);
        assert_eq!(Hyper::preset(Preset::Quick).sync_every, 1);
        let mut t = ring(|h| h.sync_every = 7);
        let initial = policy_numbers(&t.agent.policy);
        // the warm-up acts with the initial policy: the first step's actions
        // are its samples from the trainer's stream
        let mut rng = t.rng.clone();
        let od = t.sim.obs_dim();
        let mut obs = vec![0f32; 4 * od];
        for (i, s) in t.envs.iter().enumerate() {
            t.sim.observe(s, &mut obs[i * od..(i + 1) * od]);
        }
        let o = Tensor::from_slice(&obs, (4, od), t.agent.device()).expect("obs");
        let (want, _) = t.agent.policy.sample(&o, &mut rng).expect("sample");
        t.iterate().expect("iterate");
        assert_eq!(replay_actions(&t), want);
        let mut synced = Vec::new();
        for it in 1..30 {
            t.iterate().expect("iterate");
            let (b, at) = t.behaviour.as_ref().expect("behaviour");
            synced.push(*at);
            if it < 7 {
                assert_eq!(policy_numbers(b), initial);
            }
        }
        // synced at 7, 14, 21, 28 (the iteration each sync ran in)
        assert_eq!(synced[5..8], [0, 7, 7]);
        assert_eq!(*synced.last().expect("last"), 28);
        assert!(t.agent.updates > 0);
        // between syncs the behaviour lags the learner
        let (b, _) = t.behaviour.as_ref().expect("behaviour");
        assert_ne!(policy_numbers(b), policy_numbers(&t.agent.policy));
        // uniform random warm-up without the option: other actions
        let mut u = ring(|h| {
            h.sync_every = 7;
            h.warmup_policy = false;
        });
        u.iterate().expect("iterate");
        assert_ne!(replay_actions(&u), want);
    }
}
