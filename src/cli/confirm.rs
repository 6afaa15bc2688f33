//! `topocert falsify` (sweep and bisect one policy) and `topocert confirm`
//! (verify, train or load MUPO and a continuous baseline, sweep both, and
//! check the certified prediction).

use super::train::{self, load_spec, set_threads};
use super::{ConfirmExit, FalsifyExit, TrainExit, out, write_atomic};
use clap::Parser;
use std::path::{Path, PathBuf};
use std::time::Instant;
use topocert::analysis::{self, Analysis, Verdict};
use topocert::confirm::repair::{Options as RepairOptions, Repair, RepairError};
use topocert::confirm::report::{
    ConfirmReport, Drawn, gate_pictures, pictures, training_curves, verdict_line,
};
use topocert::confirm::{Examined, Finding, PolicyResult, ProofSummary, examine, summary_lines};
#[cfg(feature = "onnx")]
use topocert::falsify::onnx::OnnxPolicy;
use topocert::falsify::{self, Piece};
use topocert::rl::run::{Convergence, convergence, read_evals};
use topocert::rl::train::{Controller, GateRule, Loaded, WithGate, load_policy, load_policy_on};
use topocert::rl::{Algo, Preset};
use topocert::sim::Sim;
use topocert::spec::Problem;

#[derive(Parser)]
#[command(
    about = "Sweep X_init with a trained policy and bisect to the starts where it fails",
    after_help = "Examples:\n  topocert falsify specs/bypass.toml --policy runs/bypass-sac-s0\n  topocert falsify specs/ring.toml --policy runs/ring-mupo-s0 --starts 2001 --json -\n  topocert falsify specs/pillar-point.toml --policy policy.onnx\n  topocert falsify specs/bypass.toml --policy runs/bypass-mupo-s0 --gate hysteresis:0.1\n\nAlong each piece of X_init (the curve itself, or the verifier's witness loop inside a\nregion), N starts are rolled out in closed loop; between neighbouring starts whose\ntrajectories pass an obstacle on different sides, bisection (to 1e-9 of the piece's\nlength) finds a start from which the policy violates a constraint or misses the goal.\nThe verifier's critical states are swept too. An ONNX policy sees the observation of the\nspec's Gymnasium environment (python/README.md, \"ONNX policies on the CLI\").\nExit codes: 0 a failing start was found, 1 none was found, 2 bad input."
)]
pub struct FalsifyArgs {
    pub spec: PathBuf,
    /// The policy: a run directory (or its checkpoint/ folder), or an ONNX
    /// file (`*.onnx`, e.g. from `torch.onnx.export`) that maps an
    /// `n x obs_dim` float32 observation to `n x 2` actions in [-1, 1],
    /// optionally with a second output of `n` modes.
    #[arg(long)]
    pub policy: PathBuf,
    /// Modes of an ONNX policy that has a mode output [default: 2].
    #[arg(long, value_parser = super::count_in::<1, 64>)]
    pub modes: Option<usize>,
    /// Starts per piece of X_init (2 to 100,000).
    #[arg(long, default_value_t = 1001, value_parser = super::count_in::<2, 100_000>)]
    pub starts: usize,
    /// Bisection tolerance, as a fraction of the piece's length.
    #[arg(long, default_value_t = 1e-9)]
    pub tol: f64,
    /// Write the result as JSON to PATH, or `-` for stdout.
    #[arg(long, value_name = "PATH|-")]
    pub json: Option<String>,
    /// Also write pictures (sweep.svg, sweep.png) into this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Falsify a policy trained on another spec (same observation layout).
    #[arg(long)]
    pub other_spec: bool,
    /// The gate at run time: `blend` (the trained policy's own action) or
    /// `hysteresis:EPS` (a latched mode that changes only when another
    /// component's gate weight exceeds the active one's by EPS, in [0, 1);
    /// a hybrid policy with one discrete memory per trajectory).
    #[arg(long, value_name = "blend|hysteresis:EPS", default_value = "blend", value_parser = GateRule::parse)]
    pub gate: GateRule,
}

#[derive(Parser)]
#[command(
    about = "Confirm the verifier's prediction: the bifurcated policy succeeds where a continuous one must fail",
    after_help = "Examples:\n  topocert confirm specs/bypass.toml --preset quick\n  topocert confirm specs/ring.toml --preset quick --out proofs/experiments/ring\n  topocert confirm specs/bypass.toml --mupo runs/bypass-mupo-s0 --baseline runs/bypass-sac-s0\n  topocert confirm specs/bypass.toml --mupo runs/bypass-mupo-s0 --baseline runs/bypass-sac-s0 --gate hysteresis:0.1\n  topocert confirm specs/bypass.toml --mupo runs/bypass-mupo-s0 --baseline runs/bypass-sac-s0 --repair-rounds 5\n\nVerifies the spec; trains (or loads) MUPO and a continuous baseline (SAC by default), each
until its evaluation converges or the budget runs out, and keeps its best policy; sweeps\nX_init densely with both in closed loop; bisects to the failing start of the continuous\npolicy and to MUPO's mode switch. When MUPO fails, repair rounds (DIR/repair/round-K, up to\n--repair-rounds) train it on with half of its episodes near where it failed, each judged on a\nsweep grid none of whose starts an earlier sweep rolled out (--no-repair to judge it as trained). Writes DIR/report.json, DIR/report.md, DIR/sweep.svg|png\nand DIR/training.svg. Exit codes: 0 confirmed (MUPO safe and at the goal from every swept\nstart, a failing start of the continuous policy found, as certified), 1 not confirmed,\n2 bad input."
)]
pub struct ConfirmArgs {
    pub spec: PathBuf,
    /// A trained MUPO run to use instead of training one.
    #[arg(long)]
    pub mupo: Option<PathBuf>,
    /// A trained continuous run to use instead of training one.
    #[arg(long)]
    pub baseline: Option<PathBuf>,
    /// The continuous baseline to train: sac or dsac.
    #[arg(long, default_value = "sac")]
    pub baseline_algo: String,
    /// Preset for the runs trained here: paper, quick, or wide (quick with
    /// 3x128 networks).
    #[arg(long, default_value = "paper", value_parser = Preset::parse)]
    pub preset: Preset,
    /// Iteration budget of the runs trained here; each stops early once
    /// its evaluation has converged (--stop-after-ok-evals) [default: 60,000].
    #[arg(long)]
    pub iterations: Option<u64>,
    /// The runs trained here stop once K consecutive evaluations were safe
    /// and at the goal from every fixed start; a run given with --mupo or
    /// --baseline is judged converged by the same rule.
    #[arg(long, value_name = "K", default_value_t = 10, value_parser = super::count_in::<1, 1000>)]
    pub stop_after_ok_evals: usize,
    /// Fixed evaluation starts of the runs trained here, evenly spaced
    /// along X_init (1 to 100,000). Dense, so that a policy that fails
    /// between 10 starts does not stop early [default: [train] eval_starts,
    /// else 101].
    #[arg(long, value_name = "N", value_parser = super::count_in::<1, 100_000>)]
    pub eval_starts: Option<usize>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Starts per piece of X_init (2 to 100,000).
    #[arg(long, default_value_t = 1001, value_parser = super::count_in::<2, 100_000>)]
    pub starts: usize,
    /// Report folder [default: runs/confirm-<spec>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Threads for the tensor kernels (1 to 256).
    #[arg(long, default_value_t = 1, value_parser = super::count_in::<1, { super::MAX_THREADS }>)]
    pub threads: usize,
    /// The gate at run time: `blend` (the trained policy's own action) or
    /// `hysteresis:EPS` (a latched mode that changes only when another
    /// component's gate weight exceeds the active one's by EPS, in [0, 1)),
    /// for both policies' sweeps (a continuous baseline has one mode, so its
    /// rollouts are the same either way).
    #[arg(long, value_name = "blend|hysteresis:EPS", default_value = "blend", value_parser = GateRule::parse)]
    pub gate: GateRule,
    /// Do not run `prove` on the mixture (the result then rests on the
    /// sweep alone).
    #[arg(long)]
    pub no_prove: bool,
    /// "confirmed (proved)" needs the undecided pieces of the proof below
    /// this share of X_init (and clean on the sweep) [default: 0.01].
    #[arg(long, value_name = "SHARE", default_value_t = 0.01, value_parser = parse_share)]
    pub unproven_limit: f64,
    /// Seconds `prove` may split for; what is left is undecided [default: 60].
    #[arg(long, value_name = "S", default_value_t = 60.0, value_parser = parse_seconds)]
    pub prove_time_limit: f64,
    /// Judge the mixture as trained: no repair rounds when it fails.
    #[arg(long)]
    pub no_repair: bool,
    /// The most repair rounds: each trains on from the mixture with a share
    /// of its episodes near the failing starts and mode switches, and is
    /// judged on a sweep grid none of whose starts an earlier sweep rolled
    /// out (1 to 10).
    #[arg(long, value_name = "N", default_value_t = 3, value_parser = super::count_in::<1, 10>)]
    pub repair_rounds: usize,
    /// Iterations of each repair round [default: 5,000 for a paper-preset
    /// run, 20,000 for a quick one].
    #[arg(long, value_name = "N", value_parser = super::budget_in::<1, 10_000_000>)]
    pub repair_iterations: Option<u64>,
    /// Share of a repair round's episodes that start near the failing
    /// starts and mode switches; the rest start over X_init as in training.
    #[arg(long, value_name = "SHARE", default_value_t = 0.5, value_parser = parse_share_of_episodes)]
    pub repair_share: f64,
    /// Radius of those neighbourhoods (arc length along X_init, in the
    /// spec's units) [default: 1% of the swept length of X_init].
    #[arg(long, value_name = "R", value_parser = parse_radius)]
    pub repair_radius: Option<f64>,
}

/// A number flag that `ok` accepts, else "expected `what`, got ...".
fn number_where(s: &str, ok: fn(f64) -> bool, what: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if ok(v) => Ok(v),
        _ => Err(format!("expected {what}, got {s:?}")),
    }
}

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

fn parse_share_of_episodes(s: &str) -> Result<f64, String> {
    number_where(
        s,
        |v| v > 0.0 && v <= 1.0,
        "a share of the episodes in (0, 1] (--no-repair for none)",
    )
}

fn parse_radius(s: &str) -> Result<f64, String> {
    number_where(s, positive, "a positive radius")
}

/// Iterations of a repair round of a run of `preset` (its run.json's
/// word). Quick: on the quick Bypass MUPO of seed 0 (754/1006 swept starts
/// clean), three rounds of 1,000 left it at 637/1000 held out, two of
/// 20,000 (about 50 s each on one core) made it clean and confirmed. Wide
/// has quick's schedule.
fn repair_iterations(preset: &str) -> u64 {
    match Preset::parse(preset) {
        Ok(Preset::Quick | Preset::Wide) => 20_000,
        _ => 5_000,
    }
}

fn parse_share(s: &str) -> Result<f64, String> {
    number_where(
        s,
        |v| (0.0..=1.0).contains(&v),
        "a share of X_init in [0, 1]",
    )
}

fn parse_seconds(s: &str) -> Result<f64, String> {
    number_where(s, positive, "a positive number of seconds")
}

/// `prove` on the mixture confirm examined (its best policy), when the
/// gate rule is the run's own; `Err` says why there is no proof.
fn prove_mixture(
    p: &Problem,
    dir: &Path,
    a: &ConfirmArgs,
) -> Result<topocert::prove::Proof, String> {
    if a.no_prove {
        return Err("--no-prove".into());
    }
    if a.gate != GateRule::Blend {
        return Err("prove bounds the run's own gate, not --gate hysteresis".into());
    }
    let pol = topocert::prove::RunPolicy::read(&best_dir(dir))?;
    let opts = topocert::prove::Options {
        time_limit: Some(a.prove_time_limit),
        max_depth: 18,
        ..Default::default()
    };
    topocert::prove::prove_run(p, &pol, &opts, &|_, _| {})
}

/// The folder of the policy confirm examines: `best/` if the run kept one.
fn best_dir(dir: &Path) -> PathBuf {
    let best = dir.join("best");
    if best.join("run.json").is_file() {
        best
    } else {
        dir.to_path_buf()
    }
}

/// The address space an ONNX model may use while it is planned and run on
/// [`topocert::falsify::onnx::MAX_BATCH`] observations (4 GiB).
#[cfg(feature = "onnx")]
const PROBE_BYTES: u64 = 4 << 30;
/// How long that may take (a policy plans in milliseconds).
#[cfg(feature = "onnx")]
const PROBE_SECS: u64 = 30;

#[cfg(feature = "onnx")]
#[derive(clap::Args)]
pub struct ProbeArgs {
    model: PathBuf,
    obs_dim: usize,
    act_dim: usize,
}

/// `topocert probe-onnx MODEL OBS ACT` (internal): exit 0 when the model
/// loads, plans and runs, 2 with the reason on stderr.
#[cfg(feature = "onnx")]
pub fn run_probe(a: ProbeArgs) -> std::process::ExitCode {
    match topocert::falsify::onnx::probe(&a.model, a.obs_dim, a.act_dim) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e}");
            std::process::ExitCode::from(2)
        }
    }
}

/// Plans and runs the model first in a child process limited to
/// [`PROBE_BYTES`] of address space and [`PROBE_SECS`] seconds: an
/// allocation failure aborts a process and a tract call cannot be
/// interrupted, so a hostile model must meet them there, not here. The
/// static checks of `OnnxPolicy::load` come first in the child too.
#[cfg(feature = "onnx")]
fn probe_in_child(model: &Path, obs_dim: usize, act_dim: usize) -> Result<(), String> {
    use std::io::Read;
    use std::os::unix::process::{CommandExt, ExitStatusExt};
    let here = model.display();
    let exe = std::env::current_exe().map_err(|e| format!("cannot find this program: {e}"))?;
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("probe-onnx")
        .arg(model)
        .arg(obs_dim.to_string())
        .arg(act_dim.to_string())
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped());
    // SAFETY: setrlimit is async-signal-safe and touches only its argument
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: PROBE_BYTES as libc::rlim_t,
                rlim_max: PROBE_BYTES as libc::rlim_t,
            };
            if libc::setrlimit(libc::RLIMIT_AS, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let mut child = cmd
        .spawn()
        .map_err(|e| format!("{here}: cannot start the model check: {e}"))?;
    let mut err = child.stderr.take();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(e) = err.as_mut() {
            let _ = e.take(64 << 10).read_to_string(&mut s);
        }
        s
    });
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(PROBE_SECS);
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break s,
            Ok(None) if std::time::Instant::now() > deadline => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!(
                    "{here}: refused: loading and running the model took more than {PROBE_SECS} s"
                ));
            }
            Ok(None) => std::thread::sleep(std::time::Duration::from_millis(10)),
            Err(e) => return Err(format!("{here}: the model check failed: {e}")),
        }
    };
    let msg = reader.join().unwrap_or_default();
    let msg = msg.trim();
    match (status.code(), status.signal()) {
        (Some(0), _) => Ok(()),
        (Some(2), _) if !msg.is_empty() => Err(msg.to_string()),
        (code, signal) => Err(format!(
            "{here}: refused: the model did not load and run within {} GiB of memory ({}){}",
            PROBE_BYTES >> 30,
            match (code, signal) {
                (_, Some(s)) => format!("the check ended by signal {s}"),
                (Some(c), _) => format!("the check exited {c}"),
                _ => "the check ended".into(),
            },
            if msg.is_empty() {
                String::new()
            } else {
                format!(": {}", msg.lines().last().unwrap_or(""))
            }
        )),
    }
}

/// Examines a loaded policy ([`examine`]) under the gate rule `gate`.
#[allow(clippy::too_many_arguments)]
fn examine_loaded(
    p: &Problem,
    a: &Analysis,
    pieces: &[Piece],
    l: &Loaded,
    run: &Path,
    n: usize,
    tol: f64,
    gate: GateRule,
) -> Result<PolicyResult, String> {
    Swept::Run(l).examine(p, a, pieces, run, n, tol, gate)
}

/// The policy `falsify` sweeps: a trained run, or an ONNX file.
enum Swept<'a> {
    Run(&'a Loaded),
    #[cfg(feature = "onnx")]
    Onnx(Box<(Sim, OnnxPolicy, usize)>),
}

impl Swept<'_> {
    fn sim(&self) -> &Sim {
        match self {
            Swept::Run(l) => &l.sim,
            #[cfg(feature = "onnx")]
            Swept::Onnx(o) => &o.0,
        }
    }

    fn ctrl(&self) -> &dyn Controller {
        match self {
            Swept::Run(l) => &l.agent,
            #[cfg(feature = "onnx")]
            Swept::Onnx(o) => &o.1,
        }
    }

    fn name(&self) -> &str {
        match self {
            Swept::Run(l) => l.run.config.algo.name(),
            #[cfg(feature = "onnx")]
            Swept::Onnx(..) => "onnx",
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn examine(
        &self,
        p: &Problem,
        a: &Analysis,
        pieces: &[Piece],
        run: &Path,
        n: usize,
        tol: f64,
        gate: GateRule,
    ) -> Result<PolicyResult, String> {
        let (modes, iteration) = match self {
            Swept::Run(l) => (l.agent.policy.k, l.run.progress.iteration),
            #[cfg(feature = "onnx")]
            Swept::Onnx(o) => (o.2, 0),
        };
        let ctrl = WithGate::new(self.ctrl(), gate);
        let policy = Examined {
            ctrl: &ctrl,
            modes,
            run,
            algo: self.name(),
            iteration,
        };
        let critical = &a.report.critical_states;
        examine(p, self.sim(), critical, pieces, &policy, n, tol).map_err(|e| e.to_string())
    }
}

/// The policy of `falsify --policy`: an ONNX file by its extension, else a run.
fn load_swept<'a>(
    a: &FalsifyArgs,
    p: &Problem,
    run: &'a mut Option<Loaded>,
) -> Result<Swept<'a>, String> {
    let onnx = a
        .policy
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("onnx"));
    if onnx {
        #[cfg(feature = "onnx")]
        {
            let sim = Sim::from_problem(p).map_err(|e| e.to_string())?;
            probe_in_child(&a.policy, sim.obs_dim(), sim.act_dim())?;
            let pol = OnnxPolicy::load(&a.policy, sim.obs_dim(), sim.act_dim())?;
            let modes = match (pol.has_modes(), a.modes) {
                (true, m) => m.unwrap_or(2),
                (false, None | Some(1)) => 1,
                (false, Some(m)) => {
                    return Err(format!(
                        "--modes {m}: {} has no mode output (a second output of n modes)",
                        a.policy.display()
                    ));
                }
            };
            return Ok(Swept::Onnx(Box::new((sim, pol, modes))));
        }
        #[cfg(not(feature = "onnx"))]
        return Err("this topocert was built without the \"onnx\" feature".into());
    }
    if a.modes.is_some() {
        return Err("--modes applies to an ONNX policy only; a run knows its modes".into());
    }
    let l = load_policy_on(&a.policy, p, a.other_spec).map_err(|e| e.to_string())?;
    train::warn_unverified(&a.policy, &l.run);
    Ok(Swept::Run(run.insert(l)))
}

fn drawn<'a>(
    name: &'a str,
    l: &'a Loaded,
    ctrl: &'a dyn Controller,
    result: &'a PolicyResult,
) -> Drawn<'a> {
    Drawn {
        name,
        sim: &l.sim,
        ctrl,
        result,
    }
}

/// `Err` after reporting bad input.
fn verify_and_pieces(p: &Problem) -> Result<(Analysis, Vec<Piece>), ()> {
    let a = analysis::verify(p);
    if a.report.verdict == Verdict::InvalidSpec {
        for r in &a.report.reasons {
            eprintln!("error: {}", r.detail);
        }
        return Err(());
    }
    match falsify::pieces(p, &a.report) {
        Ok(v) => Ok((a, v)),
        Err(e) => {
            eprintln!("error: {e}");
            Err(())
        }
    }
}

pub fn run_falsify(a: FalsifyArgs) -> FalsifyExit {
    set_threads(1);
    if let Some(j) = a.json.as_deref().filter(|j| *j != "-")
        && let Err(e) = super::check_outputs(&[("--json", Path::new(j))])
    {
        eprintln!("error: {e}");
        return FalsifyExit::BadInput;
    }
    let Some(p) = load_spec(&a.spec) else {
        return FalsifyExit::BadInput;
    };
    if !(a.tol > 0.0 && a.tol < 1.0) {
        eprintln!("error: --tol must be in (0, 1), got {}", a.tol);
        return FalsifyExit::BadInput;
    }
    let (analysis, pieces) = match verify_and_pieces(&p) {
        Ok(x) => x,
        Err(()) => return FalsifyExit::BadInput,
    };
    let mut run = None;
    let swept = match load_swept(&a, &p, &mut run) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return FalsifyExit::BadInput;
        }
    };
    let t0 = Instant::now();
    let r = match swept.examine(&p, &analysis, &pieces, &a.policy, a.starts, a.tol, a.gate) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return FalsifyExit::BadInput;
        }
    };
    let ctrl = WithGate::new(swept.ctrl(), a.gate);
    let drawn = Drawn {
        name: swept.name(),
        sim: swept.sim(),
        ctrl: &ctrl,
        result: &r,
    };
    if let Some(dir) = &a.out
        && let Err(e) = std::fs::create_dir_all(dir)
            .map_err(|e| e.to_string())
            .and_then(|_| pictures(&p, &pieces, &[drawn], dir))
    {
        eprintln!("error: {e}");
        return FalsifyExit::BadInput;
    }
    let wall = t0.elapsed().as_secs_f64();
    let text = summary_lines("policy", &r);
    let json = topocert::falsify::document(&a.spec, &analysis.report, &r, wall);
    let js = format!(
        "{}\n",
        serde_json::to_string_pretty(&json).unwrap_or_default()
    );
    match a.json.as_deref() {
        Some("-") => out(&js),
        Some(path) => {
            if let Err(e) = write_atomic(Path::new(path), js.as_bytes()) {
                eprintln!("error: {path}: {e}");
                return FalsifyExit::BadInput;
            }
            out(&text);
        }
        None => out(&text),
    }
    if r.failures() > 0 {
        FalsifyExit::Found
    } else {
        FalsifyExit::NoneFound
    }
}

/// The confirm's settings that are not paths.
fn parse_choices(a: &ConfirmArgs) -> Result<(Algo, Preset), ConfirmExit> {
    let Some(base_algo) = Algo::parse(&a.baseline_algo).filter(|x| *x != Algo::Mupo) else {
        eprintln!(
            "error: --baseline-algo must be sac or dsac, got {:?}",
            a.baseline_algo
        );
        return Err(ConfirmExit::BadInput);
    };
    Ok((base_algo, a.preset))
}

/// The iteration budget of a run trained by `confirm`.
const DEFAULT_BUDGET: u64 = 60_000;

/// The evaluation starts of a run trained by `confirm` when neither the
/// command line nor the spec's `[train]` names them. With the training's 10,
/// the early stop was fooled: on pillar-point seeds 1 and 3 MUPO stopped
/// after 10 clean evaluations and then failed from 26 and 9 of 1,006 swept
/// starts; with 101 both were confirmed (proofs/seeds/dense-eval101).
const DEFAULT_EVAL_STARTS: usize = 101;

/// A run's best policy by evaluation when it kept one, else its checkpoint.
fn load_best(dir: &Path, p: &Problem) -> Result<Loaded, String> {
    let from = best_dir(dir);
    let l = load_policy(&from, p).map_err(|e| e.to_string())?;
    train::warn_unverified(&from, &l.run);
    Ok(l)
}

/// Where a run's evaluation stands against its stopping rule (the
/// confirm's `k` when the run had none).
fn training_of(dir: &Path, l: &Loaded, k: usize) -> Convergence {
    let h = &l.run.config.hyper;
    let needed = if h.stop_after_ok_evals > 0 {
        h.stop_after_ok_evals
    } else {
        k as u32
    };
    convergence(&read_evals(dir), needed, h.eval_every)
}

/// The run of `algo` to confirm with: the one given, the one already in
/// `dir`, or one trained there now (pushed to `trained`).
fn run_dir(
    a: &ConfirmArgs,
    preset: Preset,
    dir: &Path,
    given: &Option<PathBuf>,
    algo: Algo,
    eval_starts: Option<usize>,
    trained: &mut Vec<(String, String)>,
) -> Result<PathBuf, ConfirmExit> {
    if let Some(d) = given {
        return Ok(d.clone());
    }
    let run_dir = dir.join(algo.name());
    // a run left by an interrupted confirm (Ctrl-C) goes on to its budget
    // or its early stop; only a finished one is used as it is
    let mut resume = None;
    if run_dir.join("checkpoint").exists() {
        let run = topocert::rl::train::checkpoint_dir(&run_dir)
            .and_then(|ck| topocert::rl::train::read_run(&ck))
            .map_err(|e| {
                eprintln!("error: {}: {e}", run_dir.display());
                ConfirmExit::BadInput
            })?;
        let h = &run.config.hyper;
        let at = run.progress.iteration;
        let stopped = h.stop_after_ok_evals > 0
            && topocert::rl::run::ok_streak(&read_evals(&run_dir)) >= h.stop_after_ok_evals;
        if at >= h.iterations || stopped {
            eprintln!("using the run already in {}", run_dir.display());
            return Ok(run_dir);
        }
        eprintln!(
            "resuming the unfinished run in {} at iteration {at} of {}",
            run_dir.display(),
            h.iterations
        );
        resume = Some(run_dir.clone());
    }
    let code = train::run(train::Args {
        spec: a.spec.clone(),
        algo: resume.is_none().then_some(algo),
        iterations: if resume.is_some() {
            None
        } else {
            Some(a.iterations.unwrap_or(DEFAULT_BUDGET))
        },
        seed: Some(a.seed),
        out: Some(run_dir.clone()),
        resume,
        preset,
        components: None,
        fwd_kl: None,
        force: algo != Algo::Mupo,
        stop_after_ok_evals: Some(a.stop_after_ok_evals as u32),
        keep_best: true,
        eval_starts,
        threads: a.threads,
        quiet: true,
    });
    match code {
        TrainExit::Trained => {}
        // training said why; a diverged run is a result, not bad input
        TrainExit::Diverged => return Err(ConfirmExit::NotConfirmed),
        TrainExit::Refused | TrainExit::BadInput => return Err(ConfirmExit::BadInput),
    }
    trained.push((algo.name().to_string(), run_dir.display().to_string()));
    Ok(run_dir)
}

/// Repair rounds for the mixture `mupo` (in `mupo_dir`, examined as
/// `mres`) in `dir/repair/`, with a line per round on stderr; the repair,
/// and the repaired policy with its folder when a round was trained.
#[allow(clippy::too_many_arguments)]
fn repair_mixture(
    a: &ConfirmArgs,
    p: &Problem,
    pieces: &[Piece],
    dir: &Path,
    mupo: &Loaded,
    mupo_dir: &Path,
    mres: &PolicyResult,
    tol: f64,
) -> Result<(Repair, Option<(Loaded, PathBuf)>), ConfirmExit> {
    let bad = |e: String| {
        eprintln!("error: {e}");
        ConfirmExit::BadInput
    };
    let opts = RepairOptions {
        rounds: a.repair_rounds,
        iterations: a
            .repair_iterations
            .unwrap_or_else(|| repair_iterations(&mupo.run.config.preset)),
        share: a.repair_share,
        radius: a
            .repair_radius
            .unwrap_or_else(|| 0.01 * pieces.iter().map(Piece::length).sum::<f64>()),
        starts: a.starts,
        tol,
    };
    let from = best_dir(mupo_dir);
    let mut rounds = super::repair::Rounds {
        problem: p,
        dir: dir.join("repair"),
        from: from.clone(),
        origin: from.clone(),
        current: load_best(mupo_dir, p).map_err(bad)?,
        seed: mupo.run.config.seed,
        threads: a.threads,
        iterations: opts.iterations,
        gate: a.gate,
    };
    let rep = topocert::confirm::repair::repair(
        p,
        &mupo.sim,
        pieces,
        mres,
        &opts,
        &mut rounds,
        &mut |round| eprintln!("{}", round.line()),
    )
    .map_err(|e| match e {
        // a diverged round is a result, as a diverged training is
        RepairError::Diverged(why) => {
            eprintln!("error: {why}");
            ConfirmExit::NotConfirmed
        }
        RepairError::Failed(why) => bad(why),
    })?;
    let repaired = rep.repaired().map(|c| PathBuf::from(&c.training.run));
    Ok((rep, repaired.map(|d| (rounds.current, d))))
}

pub fn run_confirm(a: ConfirmArgs) -> ConfirmExit {
    match confirm(&a) {
        Ok(code) | Err(code) => code,
    }
}

fn confirm(a: &ConfirmArgs) -> Result<ConfirmExit, ConfirmExit> {
    set_threads(a.threads);
    let t0 = Instant::now();
    let bad = |e: String| {
        eprintln!("error: {e}");
        ConfirmExit::BadInput
    };
    let p = load_spec(&a.spec).ok_or(ConfirmExit::BadInput)?;
    let (base_algo, preset) = parse_choices(a)?;
    let (analysis, pieces) = verify_and_pieces(&p).map_err(|()| ConfirmExit::BadInput)?;
    let r = &analysis.report;
    eprintln!("{}", verdict_line(r));
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/confirm-{}", p.name)));
    std::fs::create_dir_all(&dir).map_err(|e| bad(format!("{}: {e}", dir.display())))?;
    let mut trained = Vec::new();
    // the command line, else the spec's [train], else the dense default
    let spec_sets = p
        .train
        .as_ref()
        .and_then(|t| t.int("eval_starts"))
        .is_some();
    let starts = a
        .eval_starts
        .or((!spec_sets).then_some(DEFAULT_EVAL_STARTS));
    let mupo_dir = run_dir(a, preset, &dir, &a.mupo, Algo::Mupo, starts, &mut trained)?;
    let base_dir = run_dir(
        a,
        preset,
        &dir,
        &a.baseline,
        base_algo,
        starts,
        &mut trained,
    )?;
    let load = |d: &Path| load_best(d, &p).map_err(bad);
    let (mut mupo, base) = (load(&mupo_dir)?, load(&base_dir)?);
    // the run as trained (its curve is drawn even when repair replaces it)
    let trained_mupo = mupo_dir.clone();
    let mut mupo_dir = mupo_dir;
    let k = a.stop_after_ok_evals;
    let (mupo_training, base_training) = (
        training_of(&mupo_dir, &mupo, k),
        training_of(&base_dir, &base, k),
    );
    if mupo.agent.policy.k < 2 {
        return Err(bad(format!(
            "{} is not a mixture policy (algo {})",
            mupo_dir.display(),
            mupo.run.config.algo.name()
        )));
    }
    // a mixture as the baseline would make its failing start a "verifier
    // mismatch" (baseline-never-fails) when it merely switches modes
    if base.agent.policy.k > 1 || base.run.config.algo == Algo::Mupo {
        return Err(bad(format!(
            "{} is a mixture policy ({}, {} components): the baseline must be continuous (sac or dsac)",
            base_dir.display(),
            base.run.config.algo.name(),
            base.agent.policy.k
        )));
    }
    let t_sweep = Instant::now();
    let tol = 1e-9;
    let ex = |l: &Loaded, d: &Path| {
        examine_loaded(&p, &analysis, &pieces, l, d, a.starts, tol, a.gate).map_err(bad)
    };
    let (mut mres, bres) = (ex(&mupo, &mupo_dir)?, ex(&base, &base_dir)?);
    let sweep_s = t_sweep.elapsed().as_secs_f64();
    let mut repair_s = 0.0;
    let must_fail = r.verdict == Verdict::ContinuousInfeasible;
    let mut finding = Finding::of(
        must_fail,
        r.verdict.as_str(),
        &mres,
        &bres,
        Some(&mupo_training),
    );
    // the mixture fails: train on near where it fails (the baseline's
    // failure is the point and gets no repair)
    let mut before_repair = None;
    let repair = if must_fail && !mres.all_ok() && !a.no_repair {
        let t_repair = Instant::now();
        let (rep, repaired) = repair_mixture(a, &p, &pieces, &dir, &mupo, &mupo_dir, &mres, tol)?;
        if let (Some(chosen), Some((l, d))) = (rep.repaired(), repaired) {
            // the repaired policy is judged like the original, on the
            // confirmation's own grid, and by the proof below
            (mupo, mupo_dir) = (l, d);
            before_repair = Some(std::mem::replace(&mut mres, ex(&mupo, &mupo_dir)?));
            finding = Finding::of(must_fail, r.verdict.as_str(), &mres, &bres, None);
            // a clean sweep of the grid the first round trained on does not
            // overrule failures on the chosen round's held-out starts
            if finding.confirmed() && !chosen.clean {
                finding = Finding::of(must_fail, r.verdict.as_str(), &chosen.result, &bres, None);
            }
        }
        repair_s = t_repair.elapsed().as_secs_f64();
        Some(rep)
    } else {
        None
    };
    let t_prove = Instant::now();
    // a proof can only change a confirmation: where the sweep already
    // failed, there is nothing for it to decide (and an untrained mixture
    // would split to the deepest level everywhere)
    let attempt = if finding.confirmed() {
        prove_mixture(&p, &mupo_dir, a)
    } else {
        Err("the sampled result is already not confirmed".into())
    };
    let proof = match attempt {
        Ok(pr) => {
            let s = ProofSummary::of(
                &pr,
                finding.confirmed(),
                mres.all_ok(),
                a.unproven_limit,
                t_prove.elapsed().as_secs_f64(),
            );
            // a failing start between the swept ones overrules a clean sweep
            if let (true, Some(start)) = (finding.confirmed(), s.failing_start) {
                finding = Finding::ProvedFails {
                    start,
                    length: s.failing * pr.length,
                };
            }
            s
        }
        Err(why) => ProofSummary::none(why, a.unproven_limit),
    };
    let proved = finding.confirmed() && proof.proved;
    let base_name = base.run.config.algo.name();
    let (mctrl, bctrl) = (
        WithGate::new(&mupo.agent, a.gate),
        WithGate::new(&base.agent, a.gate),
    );
    let mut pics = pictures(
        &p,
        &pieces,
        &[
            drawn("mupo", &mupo, &mctrl, &mres),
            drawn(base_name, &base, &bctrl, &bres),
        ],
        &dir,
    )
    .map_err(bad)?;
    if let Finding::SwitchFails { gate } = &finding {
        pics.extend(gate_pictures(&p, gate, &dir).map_err(bad)?);
    }
    let mut curves: Vec<(String, PathBuf)> = vec![
        ("mupo".into(), trained_mupo.clone()),
        (base_name.into(), base_dir.clone()),
    ];
    for round in repair.iter().flat_map(|r| &r.rounds) {
        curves.push((
            format!("mupo repair {}", round.round),
            PathBuf::from(&round.training.run),
        ));
    }
    let curves: Vec<(&str, &Path)> = curves
        .iter()
        .map(|(n, d)| (n.as_str(), d.as_path()))
        .collect();
    training_curves(&curves, &dir).map_err(bad)?;
    // the command as a user types it, whatever path the binary ran from
    let command: Vec<String> = std::iter::once("topocert".to_string())
        .chain(std::env::args().skip(1))
        .collect();
    let report = ConfirmReport {
        version: 1,
        tool_version: env!("CARGO_PKG_VERSION"),
        command: command.join(" "),
        spec: a.spec.display().to_string(),
        spec_sha256: &p.source.sha256,
        seed: a.seed,
        threads: a.threads,
        verdict: r.verdict.as_str(),
        reasons: &r.reasons,
        required_modes: r.required_modes,
        critical_states: &r.critical_states,
        mupo: &mres,
        mupo_before_repair: before_repair.as_ref(),
        repair: repair.as_ref(),
        baseline: &bres,
        confirmed: finding.confirmed(),
        proved,
        finding: &finding,
        proof: &proof,
        mupo_training: &mupo_training,
        baseline_training: &base_training,
        trained_here: trained,
        pictures: pics,
        sweep_s,
        repair_s,
        wall_s: t0.elapsed().as_secs_f64(),
    };
    let (js, md) = (report.json(), report.markdown(&p.name));
    for (name, text) in [("report.json", js.as_str()), ("report.md", md.as_str())] {
        write_atomic(&dir.join(name), text.as_bytes())
            .map_err(|e| bad(format!("{}: {e}", dir.join(name).display())))?;
    }
    out(&format!(
        "{}{}proof of MUPO: {}\n{}: {} (report in {})\n{}\n",
        summary_lines("MUPO", &mres),
        summary_lines("baseline", &bres),
        proof.words(),
        p.name,
        match (finding.confirmed(), proved) {
            (true, true) => "CONFIRMED (proved)",
            (true, false) => "CONFIRMED (sampled)",
            _ => "not confirmed",
        },
        dir.display(),
        finding.words()
    ));
    Ok(if finding.confirmed() {
        ConfirmExit::Confirmed
    } else {
        ConfirmExit::NotConfirmed
    })
}
