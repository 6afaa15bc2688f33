//! `topocert train`: the verifier as a gate, then MUPO / SAC / DSAC.

use super::verify::{Policy, ruled_out};
use super::{TrainExit, out, report_diag};
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use topocert::analysis::{self, Verdict};
use topocert::rl::run::Progress;
use topocert::rl::train::{GateRecord, TrainError};
use topocert::rl::{Algo, FwdKl, Hyper, Preset, Trainer};
use topocert::spec::{self, LoadOptions, Problem};

#[derive(Parser)]
#[command(
    about = "Train a policy on the spec's simulator (MUPO, or the SAC / DSAC baselines)",
    after_help = "Examples:\n  topocert train specs/bypass.toml --algo mupo\n  topocert train specs/ring.toml --algo mupo --preset quick --out runs/ring\n  topocert train specs/bypass.toml --algo sac --force          # a baseline the verifier rules out\n  topocert train specs/bypass.toml --resume runs/bypass-mupo-s0  # go on after an interruption\n\nBefore training, the verifier runs as a gate: a continuous policy (sac, dsac) on a spec\ncertified continuous-infeasible, or a mixture with fewer components than required_modes,\nis refused unless --force (recorded in the run).\n\nWrites DIR/train.csv, DIR/eval.csv and DIR/checkpoint/ (run.json, policy.safetensors,\nstate.safetensors; the networks open in PyTorch with safetensors.torch.load_file), and with
--keep-best DIR/best/ (the best policy by evaluation). --stop-after-ok-evals K ends the run
early once K evaluations in a row were safe and at the goal from every fixed start.\n\nExit codes: 0 trained, 1 refused by the gate, 2 bad input, 3 training diverged."
)]
pub struct Args {
    /// The spec (TOML) with a [train] section.
    pub spec: PathBuf,
    /// Algorithm: mupo (Gaussian mixture, bifurcated), sac or dsac (continuous baselines).
    #[arg(long, value_parser = parse_algo, required_unless_present = "resume")]
    pub algo: Option<Algo>,
    /// Iterations (each steps every environment once, then one update). With
    /// --resume, the new total.
    #[arg(long)]
    pub iterations: Option<u64>,
    /// Seed of every random number of the run.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run directory [default: runs/<spec>-<algo>-s<seed>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run saved in this directory.
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    /// Hyper-parameter preset: paper (the paper's table), quick (small nets, short run), or
    /// wide (quick with 3x128 nets).
    #[arg(long, default_value = "paper", value_parser = Preset::parse)]
    pub preset: Preset,
    /// Mixture components for mupo [default: 2].
    #[arg(long)]
    pub components: Option<usize>,
    /// How MUPO's forward-KL term finds its target action.
    #[arg(long, value_parser = parse_fwd_kl)]
    pub fwd_kl: Option<FwdKl>,
    /// Train even when the verifier rules this policy class out.
    #[arg(long)]
    pub force: bool,
    /// Stop once K consecutive evaluations were safe and at the goal from
    /// every fixed start (0: run every iteration) [default: 0, or [train] stop_after_ok_evals].
    #[arg(long, value_name = "K")]
    pub stop_after_ok_evals: Option<u32>,
    /// Keep the best policy by evaluation in DIR/best/.
    #[arg(long)]
    pub keep_best: bool,
    /// Fixed evaluation starts, evenly spaced along X_init (1 to 100,000)
    /// [default: 10, as the published code, or [train] eval_starts].
    #[arg(long, value_name = "N", value_parser = super::count_in::<1, 100_000>)]
    pub eval_starts: Option<usize>,
    /// Threads for the tensor kernels, 1 to 256 (1 is fastest when other work shares the cores).
    #[arg(long, default_value_t = 1, value_parser = super::count_in::<1, { super::MAX_THREADS }>)]
    pub threads: usize,
    /// No progress bar (one line per evaluation instead).
    #[arg(long)]
    pub quiet: bool,
}

fn parse_algo(s: &str) -> Result<Algo, String> {
    Algo::parse(s).ok_or_else(|| format!("expected mupo, sac or dsac, got {s:?}"))
}

fn parse_fwd_kl(s: &str) -> Result<FwdKl, String> {
    match s {
        "grid" => Ok(FwdKl::Grid),
        "langevin" => Ok(FwdKl::Langevin),
        _ => Err(format!("expected grid or langevin, got {s:?}")),
    }
}

/// Sets the thread count of rayon and of candle's kernels (both read
/// RAYON_NUM_THREADS) once, first thing in the subcommand, before any thread
/// exists; later calls (confirm trains through `train::run`) change nothing.
pub fn set_threads(n: usize) {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let n = n.clamp(1, super::MAX_THREADS as usize);
        // candle's CPU kernels size their work by RAYON_NUM_THREADS
        // (`candle_core::utils::get_num_threads`), not by rayon's pool, so
        // both are set, once. SAFETY: the first call runs before any other
        // thread is started (the subcommands call this before any work).
        unsafe { std::env::set_var("RAYON_NUM_THREADS", n.to_string()) };
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global();
    });
}

pub fn load_spec(path: &Path) -> Option<Problem> {
    match spec::load(path, &LoadOptions::default()) {
        Ok(p) => {
            if p.train.is_none() {
                eprintln!(
                    "error: {}: no [train] section; add one with env = \"point-mass\" or \"vehicle-3dof\" (SPEC-FORMAT.md)",
                    path.display()
                );
                return None;
            }
            Some(p)
        }
        Err(e) => {
            report_diag(e);
            None
        }
    }
}

/// Runs the verifier and decides whether this policy may be trained.
fn gate(problem: &Problem, algo: Algo, k: usize, force: bool) -> Result<GateRecord, TrainExit> {
    let a = analysis::verify(problem);
    let r = &a.report;
    let policy = match algo {
        Algo::Mupo if k > 1 => Policy::Mixture(k as u32),
        _ => Policy::Continuous,
    };
    let what = match policy {
        Policy::Continuous => "a continuous policy".to_string(),
        Policy::Mixture(k) => format!("a {k}-component mixture"),
    };
    let mut record = GateRecord {
        verdict: r.verdict.as_str().into(),
        reasons: r.reasons.iter().map(|x| x.detail.clone()).collect(),
        required_modes: r.required_modes,
        forced: false,
    };
    match r.verdict {
        Verdict::InvalidSpec => {
            for x in &r.reasons {
                eprintln!("error: {}", x.detail);
            }
            return Err(TrainExit::BadInput);
        }
        Verdict::Inconclusive => eprintln!(
            "warning: the verifier is inconclusive on this spec; training without a certified verdict"
        ),
        _ => {}
    }
    if ruled_out(policy, r.verdict, r.required_modes) {
        let modes = r
            .required_modes
            .map(|m| format!(" (required_modes {m})"))
            .unwrap_or_default();
        let reasons = record.reasons.join("; ");
        if !force {
            eprintln!(
                "refused: the verifier certifies `{}`{modes}: {reasons}\n\
                 {what} ({}) is ruled out on this spec: it must violate a constraint or miss the goal from some start.\n\
                 Train `--algo mupo` (with at least {} components), or pass --force to train it anyway as a baseline.",
                r.verdict.as_str(),
                algo.name(),
                r.required_modes.unwrap_or(2).max(2)
            );
            return Err(TrainExit::Refused);
        }
        eprintln!(
            "warning: --force: training {what} ({}) although the verifier certifies `{}`{modes}; recorded in the run",
            algo.name(),
            r.verdict.as_str()
        );
        record.forced = true;
    }
    Ok(record)
}

/// Prints what a run file written before `format_version` leaves
/// unverified (nothing for a current run).
pub fn warn_unverified(dir: &std::path::Path, run: &topocert::rl::train::RunFile) {
    if let Some(w) = run.unverified() {
        eprintln!("warning: {}: {w}", dir.display());
    }
}

pub fn run(a: Args) -> TrainExit {
    set_threads(a.threads);
    let Some(problem) = load_spec(&a.spec) else {
        return TrainExit::BadInput;
    };
    // the run directory is locked before it is read or written
    let lock_of = |dir: &std::path::Path| {
        topocert::files::lock_dir(dir).map_err(|e| {
            eprintln!("error: {e}");
            TrainExit::BadInput
        })
    };
    let mut _lock = None;
    let (mut trainer, dir) = match &a.resume {
        Some(dir) => match lock_of(dir).map(|l| _lock = Some(l)).and_then(|()| {
            if let Ok(run) = topocert::rl::train::checkpoint_dir(dir)
                .and_then(|ck| topocert::rl::train::read_run(&ck))
            {
                warn_unverified(dir, &run);
            }
            Trainer::resume(dir, &problem).map_err(|e| {
                eprintln!("error: {e}");
                TrainExit::BadInput
            })
        }) {
            Ok(mut t) => {
                if let Some(n) = a.iterations {
                    t.config.hyper.iterations = n;
                    t.agent.hyper.iterations = n;
                }
                if t.iteration >= t.config.hyper.iterations {
                    eprintln!(
                        "error: {} is at iteration {} and the run is {} iterations long: resuming would do nothing; give --iterations N with N > {}",
                        dir.display(),
                        t.iteration,
                        t.config.hyper.iterations,
                        t.iteration
                    );
                    return TrainExit::BadInput;
                }
                eprintln!(
                    "resuming {} at iteration {} of {}",
                    dir.display(),
                    t.iteration,
                    t.config.hyper.iterations
                );
                (t, dir.clone())
            }
            // the lock or the resume said why
            Err(code) => return code,
        },
        None => {
            let algo = a.algo.expect("clap requires --algo without --resume");
            let train = problem.train.as_ref().expect("checked in load_spec");
            let mut hyper = Hyper::preset(a.preset);
            hyper.apply_train(train);
            if let Some(n) = a.iterations {
                hyper.iterations = n;
            }
            if let Some(k) = a.components {
                hyper.components = k;
            }
            if let Some(f) = a.fwd_kl {
                hyper.fwd_kl_method = f;
            }
            if let Some(k) = a.stop_after_ok_evals {
                hyper.stop_after_ok_evals = k;
            }
            hyper.keep_best |= a.keep_best;
            if let Some(n) = a.eval_starts {
                hyper.eval_starts = n;
            }
            if let Err(e) = hyper.check() {
                eprintln!("error: bad hyper-parameters: {e}");
                return TrainExit::BadInput;
            }
            let seed = a.seed.or(train.int("seed").map(|s| s as u64)).unwrap_or(0);
            let k = if algo == Algo::Mupo {
                hyper.components
            } else {
                1
            };
            let record = match gate(&problem, algo, k, a.force) {
                Ok(r) => r,
                Err(code) => return code,
            };
            let preset = a.preset.name();
            let dir = a.out.clone().unwrap_or_else(|| {
                PathBuf::from(format!("runs/{}-{}-s{seed}", problem.name, algo.name()))
            });
            _lock = match lock_of(&dir) {
                Ok(l) => Some(l),
                Err(code) => return code,
            };
            if dir.join("checkpoint").exists() {
                eprintln!(
                    "error: {} already holds a run; pass --resume {} to continue it, or another --out",
                    dir.display(),
                    dir.display()
                );
                return TrainExit::BadInput;
            }
            match Trainer::new(&problem, algo, hyper, seed, a.threads, preset, Some(record)) {
                Ok(t) => (t, dir),
                Err(e) => {
                    eprintln!("error: {e}");
                    return TrainExit::BadInput;
                }
            }
        }
    };
    match train_loop(&mut trainer, &dir, a.quiet) {
        Ok(()) => TrainExit::Trained,
        Err(TrainError::NotFinite {
            iteration,
            what,
            kept,
        }) => {
            eprintln!(
                "error: training diverged at iteration {iteration}: {what} is not finite; \
                 the last good checkpoint (iteration {kept}) is kept in {}",
                dir.display()
            );
            TrainExit::Diverged
        }
        Err(e) => {
            eprintln!("error: {e}");
            TrainExit::BadInput
        }
    }
}

fn train_loop(t: &mut Trainer, dir: &Path, quiet: bool) -> Result<(), TrainError> {
    let h = t.config.hyper.clone();
    let total = h.iterations;
    let bar = if quiet || !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} it · {msg} · ETA {eta}",
        )
        .expect("valid template"),
    );
    bar.set_position(t.iteration);
    eprintln!(
        "training {} ({}) on {} [{}]: {} iterations, {} envs, batch {}, {}x{} GELU, seed {}, {} thread(s); run dir {}",
        t.config.algo.name(),
        if t.config.algo == Algo::Mupo {
            format!("{} components", h.components)
        } else {
            "1 Gaussian".into()
        },
        t.config.spec,
        t.config.env,
        total,
        h.envs,
        h.batch,
        h.layers,
        h.hidden,
        t.config.seed,
        t.config.threads,
        dir.display()
    );
    let summary = topocert::rl::run::run(t, dir, &mut |p| show(&bar, p))?;
    bar.finish_and_clear();
    let doc = topocert::rl::run::TrainDocument {
        run: dir.display().to_string(),
        algo: t.config.algo.name(),
        iterations: summary.iterations,
        env_steps: summary.env_steps,
        wall_s: summary.wall_s,
        median_ms_per_update: summary.median_ms_per_update,
        eval: summary.eval.as_ref(),
        converged: summary.converged,
        best: summary.best.as_ref(),
        gate: t.config.gate.as_ref(),
    };
    out(&doc.json());
    Ok(())
}

/// Progress on the bar, or one line per evaluation without one.
pub fn show(bar: &ProgressBar, p: Progress) {
    match p {
        Progress::Log {
            iteration,
            recent_return: ret,
            recent_worst_h: worst,
            ms_per_update,
            last_eval,
            ..
        } => {
            let eval = last_eval
                .map(|e| {
                    format!(
                        "eval return {:.1}, worst h {:+.3}",
                        e.mean_return, e.worst_h
                    )
                })
                .unwrap_or_else(|| "no eval yet".into());
            bar.set_message(format!(
                "return {ret:.1}, worst h {worst:+.3} · {eval} · {ms_per_update:.1} ms/update"
            ));
            bar.set_position(iteration);
        }
        Progress::Eval {
            iteration,
            total,
            eval: e,
            elapsed_s,
        } => {
            let msg = format!(
                "iteration {iteration}/{total}: eval return {:.2}, worst h {:+.3}, goal {:.0}%, safe {:.0}% ({elapsed_s:.0} s)",
                e.mean_return,
                e.worst_h,
                100.0 * e.goal_rate,
                100.0 * e.safe_rate,
            );
            if bar.is_hidden() {
                eprintln!("{msg}");
            } else {
                bar.println(msg);
            }
        }
    }
}
