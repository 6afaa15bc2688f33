//! `topocert falsify` (sweep and bisect one policy) and `topocert confirm`
//! (verify, train or load MUPO and a continuous baseline, sweep both, and
//! check the certified prediction).

use super::train::{self, load_spec, set_threads};
use super::{ConfirmExit, FalsifyExit, TrainExit, out, write_atomic};
use clap::Parser;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use topocert::analysis::{self, Analysis, Verdict};
use topocert::falsify::{self, Falsified, Outcome, Piece, Switch};
use topocert::render::sweep::{PolicyView, sweep_picture, training_picture};
use topocert::rl::train::{Loaded, load_policy, load_policy_on, rollouts};
use topocert::rl::{Algo, Preset};
use topocert::spec::Problem;

#[derive(Parser)]
#[command(
    about = "Sweep X_init with a trained policy and bisect to the starts where it fails",
    after_help = "Examples:\n  topocert falsify specs/bypass.toml --policy runs/bypass-sac-s0\n  topocert falsify specs/ring.toml --policy runs/ring-mupo-s0 --starts 2001 --json -\n\nAlong each piece of X_init (the curve itself, or the verifier's witness loop inside a\nregion), N starts are rolled out in closed loop; between neighbouring starts whose\ntrajectories pass an obstacle on different sides, bisection (to 1e-9 of the piece's\nlength) finds a start from which the policy violates a constraint or misses the goal.\nThe verifier's critical states are swept too. Exit codes: 0 a failing start was found,\n1 none was found, 2 bad input."
)]
pub struct FalsifyArgs {
    pub spec: PathBuf,
    /// Run directory of the policy (or its checkpoint/ folder).
    #[arg(long)]
    pub policy: PathBuf,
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
}

#[derive(Parser)]
#[command(
    about = "Confirm the verifier's prediction: the bifurcated policy succeeds where a continuous one must fail",
    after_help = "Examples:\n  topocert confirm specs/bypass.toml --preset quick\n  topocert confirm specs/ring.toml --preset quick --out proofs/experiments/ring\n  topocert confirm specs/bypass.toml --mupo runs/bypass-mupo-s0 --baseline runs/bypass-sac-s0\n\nVerifies the spec; trains (or loads) MUPO and a continuous baseline (SAC by default); sweeps\nX_init densely with both in closed loop; bisects to the failing start of the continuous\npolicy and to MUPO's mode switch. Writes DIR/report.json, DIR/report.md, DIR/sweep.svg|png\nand DIR/training.svg. Exit codes: 0 confirmed (MUPO safe and at the goal from every swept\nstart, a failing start of the continuous policy found, as certified), 1 not confirmed,\n2 bad input."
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
    /// Preset for the runs trained here: paper or quick.
    #[arg(long, default_value = "paper")]
    pub preset: String,
    /// Iterations of the runs trained here.
    #[arg(long)]
    pub iterations: Option<u64>,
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
}

/// One policy's sweep of one piece.
#[derive(Debug, Serialize)]
pub struct PieceResult {
    pub source: String,
    pub length: f64,
    pub starts: usize,
    pub ok: usize,
    pub unsafe_starts: usize,
    pub missed_goal: usize,
    pub falsified: Falsified,
    pub switches: Vec<Switch>,
    #[serde(skip)]
    pub sweep: Vec<Outcome>,
}

#[derive(Debug, Serialize)]
pub struct PolicyResult {
    pub run: String,
    pub algo: String,
    pub iteration: u64,
    pub pieces: Vec<PieceResult>,
}

impl PolicyResult {
    fn failures(&self) -> usize {
        self.pieces.iter().map(|p| p.falsified.failures.len()).sum()
    }
    fn all_ok(&self) -> bool {
        self.pieces
            .iter()
            .all(|p| p.ok == p.starts && p.switches.iter().all(|s| s.both_safe))
    }
}

/// Sweeps, falsifies and (for mixtures) locates mode switches on every piece.
fn examine(
    p: &Problem,
    a: &Analysis,
    pieces: &[Piece],
    l: &Loaded,
    run: &Path,
    n: usize,
    tol: f64,
) -> Result<PolicyResult, String> {
    let mut res = PolicyResult {
        run: run.display().to_string(),
        algo: l.run.config.algo.name().into(),
        iteration: l.run.progress.iteration,
        pieces: Vec::new(),
    };
    for piece in pieces {
        let mut sweep = falsify::sweep(p, &l.sim, &l.agent, piece, n).map_err(|e| e.to_string())?;
        // the verifier's critical states on this piece, swept as well
        let extra: Vec<f64> = a
            .report
            .critical_states
            .iter()
            .filter_map(|c| fraction_on(piece, *c))
            .collect();
        if !extra.is_empty() {
            let more = falsify_at(p, l, piece, &extra)?;
            sweep.extend(more);
            sweep.sort_by(|x, y| x.s.total_cmp(&y.s));
        }
        let f =
            falsify::falsify(p, &l.sim, &l.agent, piece, &sweep, tol).map_err(|e| e.to_string())?;
        let switches = if l.agent.policy.k > 1 {
            falsify::mode_switches(p, &l.sim, &l.agent, piece, &sweep, tol)
                .map_err(|e| e.to_string())?
        } else {
            Vec::new()
        };
        res.pieces.push(PieceResult {
            source: piece.source.clone(),
            length: piece.length(),
            starts: sweep.len(),
            ok: sweep.iter().filter(|o| o.ok()).count(),
            unsafe_starts: sweep.iter().filter(|o| !o.safe).count(),
            missed_goal: sweep.iter().filter(|o| !o.reached_goal).count(),
            falsified: f,
            switches,
            sweep,
        });
    }
    Ok(res)
}

fn falsify_at(p: &Problem, l: &Loaded, piece: &Piece, ss: &[f64]) -> Result<Vec<Outcome>, String> {
    let mut v = Vec::new();
    for &s in ss {
        let sub = Piece {
            points: vec![piece.at(s)],
            closed: false,
            source: piece.source.clone(),
        };
        let mut o = falsify::sweep(p, &l.sim, &l.agent, &sub, 2).map_err(|e| e.to_string())?;
        let mut first = o.remove(0);
        first.s = s;
        v.push(first);
    }
    Ok(v)
}

/// Where on the piece (fraction of its length) a point lies, if on it.
fn fraction_on(piece: &Piece, q: [f64; 2]) -> Option<f64> {
    let mut pts = piece.points.clone();
    if piece.closed {
        pts.push(piece.points[0]);
    }
    let total = piece.length();
    if total <= 0.0 {
        return None;
    }
    let mut acc = 0.0;
    for w in pts.windows(2) {
        let l = topocert::geometry::dist(w[0], w[1]);
        if topocert::geometry::dist_point_segment(q, w[0], w[1]) <= 1e-9 * total.max(1.0) {
            let t = if l > 0.0 {
                topocert::geometry::dist(w[0], q) / l
            } else {
                0.0
            };
            return Some((acc + t * l) / total);
        }
        acc += l;
    }
    None
}

fn summary_lines(name: &str, r: &PolicyResult) -> String {
    let mut s = String::new();
    for pc in &r.pieces {
        s.push_str(&format!(
            "{name} ({}, iteration {}): {}/{} swept starts safe and at the goal ({} unsafe, {} missed the goal) along the {} ({:.3} long)\n",
            r.algo, r.iteration, pc.ok, pc.starts, pc.unsafe_starts, pc.missed_goal, pc.source, pc.length
        ));
        for f in pc.falsified.failures.iter().take(4) {
            s.push_str(&format!(
                "  fails from start ({:.9}, {:.9}) [s = {:.9}]: {}{}, worst h {:+.4} (found by {})\n",
                f.start[0],
                f.start[1],
                f.s,
                if f.safe { "safe but misses the goal" } else { "violates the constraint" },
                match (f.violation_time, f.violation_place) {
                    (Some(t), Some(q)) => format!(" at t = {t:.2} s, at ({:.3}, {:.3})", q[0], q[1]),
                    _ => String::new(),
                },
                f.worst_h,
                f.found_by
            ));
        }
        for j in &pc.falsified.jumps {
            s.push_str(&format!(
                "  jumps between s = {:.9} ({}) and {:.9} ({}) with no failing start found in between\n",
                j.left.s, j.left.class, j.right.s, j.right.class
            ));
        }
        for w in &pc.switches {
            s.push_str(&format!(
                "  mode switch between s = {:.9} (mode {}, {}) and {:.9} (mode {}, {}): {}\n",
                w.left.s,
                w.left.first_mode,
                w.left.class,
                w.right.s,
                w.right.first_mode,
                w.right.class,
                if w.both_safe {
                    "both sides safe and at the goal"
                } else {
                    "a side FAILS"
                }
            ));
        }
    }
    s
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

/// (label, positions, safe and at the goal) of one rollout in a picture.
type Trajectory = (String, Vec<[f64; 2]>, bool);

/// Rollouts from a few starts around `s` for the pictures.
fn views_around(l: &Loaded, piece: &Piece, s: f64) -> Result<Vec<Trajectory>, String> {
    let d = 0.01 / piece.length().max(1e-9);
    let ss = if piece.closed {
        [s - d, s, s + d]
    } else {
        let c = s.clamp(d, 1.0 - d);
        [c - d, c, c + d]
    };
    let starts: Vec<[f64; 2]> = ss.iter().map(|&x| piece.at(x)).collect();
    let rs = rollouts(&l.sim, &l.agent, &starts, true).map_err(|e| e.to_string())?;
    Ok(rs
        .iter()
        .map(|r| {
            let mut pts = vec![r.start];
            pts.extend(r.trace.iter().flatten().map(|t| t.position));
            (
                format!("start ({:.3}, {:.3})", r.start[0], r.start[1]),
                pts,
                r.safe && r.reached_goal,
            )
        })
        .collect())
}

/// Where to look in the pictures: a mixture's mode switch where the class
/// changes (the paper's Fig. 4g/h), else any mode switch, else a failing
/// start found by bisection, else any failing start, else the middle.
fn focus(pols: &[(&str, &Loaded, &PolicyResult)]) -> f64 {
    let first = |f: &dyn Fn(&PieceResult) -> Option<f64>| {
        pols.iter()
            .find_map(|(_, _, r)| r.pieces.first().and_then(f))
    };
    let mid = |w: &Switch| 0.5 * (w.left.s + w.right.s);
    first(&|pc| {
        pc.switches
            .iter()
            .find(|w| w.left.class != w.right.class)
            .map(mid)
    })
    .or_else(|| first(&|pc| pc.switches.first().map(mid)))
    .or_else(|| {
        first(&|pc| {
            pc.falsified
                .failures
                .iter()
                .find(|f| f.found_by != "sweep")
                .map(|f| f.s)
        })
    })
    .or_else(|| first(&|pc| pc.falsified.failures.first().map(|f| f.s)))
    .unwrap_or(0.5)
}

fn pictures(
    p: &Problem,
    pieces: &[Piece],
    pols: &[(&str, &Loaded, &PolicyResult)],
    dir: &Path,
) -> Result<Vec<String>, String> {
    let mut views = Vec::new();
    let s = focus(pols);
    for (name, l, r) in pols {
        views.push(PolicyView {
            name,
            sweep: &r.pieces[0].sweep,
            trajectories: views_around(l, &pieces[0], s)?,
        });
    }
    let mut written = Vec::new();
    for ext in ["svg", "png"] {
        let path = dir.join(format!("sweep.{ext}"));
        sweep_picture(p, &views, &path).map_err(|e| e.to_string())?;
        written.push(path.display().to_string());
    }
    Ok(written)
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
    let l = match load_policy_on(&a.policy, &p, a.other_spec) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return FalsifyExit::BadInput;
        }
    };
    let t0 = Instant::now();
    let r = match examine(&p, &analysis, &pieces, &l, &a.policy, a.starts, a.tol) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return FalsifyExit::BadInput;
        }
    };
    if let Some(dir) = &a.out
        && let Err(e) = std::fs::create_dir_all(dir)
            .map_err(|e| e.to_string())
            .and_then(|_| pictures(&p, &pieces, &[(l.run.config.algo.name(), &l, &r)], dir))
    {
        eprintln!("error: {e}");
        return FalsifyExit::BadInput;
    }
    let wall = t0.elapsed().as_secs_f64();
    let text = summary_lines("policy", &r);
    let json = serde_json::json!({
        "spec": a.spec.display().to_string(),
        "verdict": analysis.report.verdict.as_str(),
        "critical_states": analysis.report.critical_states,
        "policy": r,
        "wall_s": wall,
    });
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

fn eval_curve(dir: &Path) -> Vec<[f64; 3]> {
    let Ok(text) = std::fs::read_to_string(dir.join("eval.csv")) else {
        return Vec::new();
    };
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let v: Vec<f64> = l.split(',').filter_map(|x| x.parse().ok()).collect();
            (v.len() >= 3).then(|| [v[0], v[1], v[2]])
        })
        .collect()
}

pub fn run_confirm(a: ConfirmArgs) -> ConfirmExit {
    set_threads(a.threads);
    let t0 = Instant::now();
    let Some(p) = load_spec(&a.spec) else {
        return ConfirmExit::BadInput;
    };
    let Some(base_algo) = Algo::parse(&a.baseline_algo).filter(|x| *x != Algo::Mupo) else {
        eprintln!(
            "error: --baseline-algo must be sac or dsac, got {:?}",
            a.baseline_algo
        );
        return ConfirmExit::BadInput;
    };
    let preset = match a.preset.as_str() {
        "paper" => Preset::Paper,
        "quick" => Preset::Quick,
        other => {
            eprintln!("error: --preset must be paper or quick, got {other:?}");
            return ConfirmExit::BadInput;
        }
    };
    let (analysis, pieces) = match verify_and_pieces(&p) {
        Ok(x) => x,
        Err(()) => return ConfirmExit::BadInput,
    };
    let r = &analysis.report;
    eprintln!(
        "verifier: {}{} — {}",
        r.verdict.as_str(),
        r.required_modes
            .map(|m| format!(", required_modes {m}"))
            .unwrap_or_default(),
        r.reasons
            .iter()
            .map(|x| x.detail.as_str())
            .collect::<Vec<_>>()
            .join("; ")
    );
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/confirm-{}", p.name)));
    if let Err(e) = std::fs::create_dir_all(&dir) {
        eprintln!("error: {}: {e}", dir.display());
        return ConfirmExit::BadInput;
    }
    let mut trained = Vec::new();
    let mut get = |given: &Option<PathBuf>, algo: Algo| -> Result<PathBuf, ConfirmExit> {
        if let Some(d) = given {
            return Ok(d.clone());
        }
        let run_dir = dir.join(algo.name());
        if run_dir.join("checkpoint").exists() {
            eprintln!("using the run already in {}", run_dir.display());
            return Ok(run_dir);
        }
        let code = train::run(train::Args {
            spec: a.spec.clone(),
            algo: Some(algo),
            iterations: a.iterations,
            seed: Some(a.seed),
            out: Some(run_dir.clone()),
            resume: None,
            preset,
            components: None,
            fwd_kl: None,
            force: algo != Algo::Mupo,
            threads: a.threads,
            quiet: true,
        });
        match code {
            TrainExit::Trained => {}
            // training said why; a diverged run is a result, not bad input
            TrainExit::Diverged => return Err(ConfirmExit::NotConfirmed),
            TrainExit::Refused | TrainExit::BadInput => return Err(ConfirmExit::BadInput),
        }
        trained.push((algo.name().to_string(), run_dir.clone()));
        Ok(run_dir)
    };
    let mupo_dir = match get(&a.mupo, Algo::Mupo) {
        Ok(d) => d,
        Err(c) => return c,
    };
    let base_dir = match get(&a.baseline, base_algo) {
        Ok(d) => d,
        Err(c) => return c,
    };
    let load = |d: &Path| load_policy(d, &p).map_err(|e| eprintln!("error: {e}"));
    let (Ok(mupo), Ok(base)) = (load(&mupo_dir), load(&base_dir)) else {
        return ConfirmExit::BadInput;
    };
    if mupo.agent.policy.k < 2 {
        eprintln!(
            "error: {} is not a mixture policy (algo {})",
            mupo_dir.display(),
            mupo.run.config.algo.name()
        );
        return ConfirmExit::BadInput;
    }
    let t_sweep = Instant::now();
    let tol = 1e-9;
    let res = examine(&p, &analysis, &pieces, &mupo, &mupo_dir, a.starts, tol).and_then(|m| {
        examine(&p, &analysis, &pieces, &base, &base_dir, a.starts, tol).map(|b| (m, b))
    });
    let (mres, bres) = match res {
        Ok(x) => x,
        Err(e) => {
            eprintln!("error: {e}");
            return ConfirmExit::BadInput;
        }
    };
    let sweep_s = t_sweep.elapsed().as_secs_f64();
    let continuous_must_fail = r.verdict == Verdict::ContinuousInfeasible;
    let confirmed = continuous_must_fail && mres.all_ok() && bres.failures() > 0;
    let pics = match pictures(
        &p,
        &pieces,
        &[
            ("mupo", &mupo, &mres),
            (base.run.config.algo.name(), &base, &bres),
        ],
        &dir,
    ) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("error: {e}");
            return ConfirmExit::BadInput;
        }
    };
    let curves: Vec<(String, Vec<[f64; 3]>)> = [
        ("mupo".to_string(), mupo_dir.clone()),
        (base.run.config.algo.name().to_string(), base_dir.clone()),
    ]
    .iter()
    .map(|(n, d)| (n.clone(), eval_curve(d)))
    .filter(|(_, c)| !c.is_empty())
    .collect();
    if !curves.is_empty()
        && let Err(e) = training_picture(&curves, &dir.join("training.svg"))
    {
        eprintln!("error: {e}");
        return ConfirmExit::BadInput;
    }
    let wall = t0.elapsed().as_secs_f64();
    // the command as a user types it, whatever path the binary ran from
    let command: Vec<String> = std::iter::once("topocert".to_string())
        .chain(std::env::args().skip(1))
        .collect();
    let json = serde_json::json!({
        "version": 1,
        "tool_version": env!("CARGO_PKG_VERSION"),
        "command": command.join(" "),
        "spec": a.spec.display().to_string(),
        "spec_sha256": p.source.sha256,
        "seed": a.seed,
        "threads": a.threads,
        "verdict": r.verdict.as_str(),
        "reasons": r.reasons,
        "required_modes": r.required_modes,
        "critical_states": r.critical_states,
        "mupo": mres,
        "baseline": bres,
        "confirmed": confirmed,
        "trained_here": trained,
        "pictures": pics,
        "sweep_s": sweep_s,
        "wall_s": wall,
    });
    let js = format!(
        "{}\n",
        serde_json::to_string_pretty(&json).unwrap_or_default()
    );
    let mut md = format!(
        "# confirm: {}\n\nCommand: `{}`  \nSeed {}, {} thread(s), topocert {}; wall time {:.1} s (sweeps and bisections {:.1} s).\n\n\
         ## Verifier\n\n`{}`{}: {}\n\n## Policies\n\n```\n{}{}```\n\n",
        p.name,
        command.join(" "),
        a.seed,
        a.threads,
        env!("CARGO_PKG_VERSION"),
        wall,
        sweep_s,
        r.verdict.as_str(),
        r.required_modes
            .map(|m| format!(" (required_modes {m})"))
            .unwrap_or_default(),
        r.reasons
            .iter()
            .map(|x| x.detail.as_str())
            .collect::<Vec<_>>()
            .join("; "),
        summary_lines("MUPO", &mres),
        summary_lines("baseline", &bres),
    );
    md.push_str(&format!(
        "## Result\n\n**{}**: {}\n\n![sweep](sweep.png)\n\n![training](training.svg)\n",
        if confirmed { "confirmed" } else { "not confirmed" },
        if confirmed {
            "the bifurcated policy is safe and reaches the goal from every swept start; the continuous policy fails from a start found automatically, as the verifier certifies it must."
        } else if !continuous_must_fail {
            "the verifier does not certify that a continuous policy must fail on this spec."
        } else if !mres.all_ok() {
            "the bifurcated policy failed from some swept start (train longer or with the paper preset)."
        } else {
            "no failing start of the continuous policy was found at this sweep density."
        }
    ));
    for (name, text) in [("report.json", js.as_str()), ("report.md", md.as_str())] {
        if let Err(e) = write_atomic(&dir.join(name), text.as_bytes()) {
            eprintln!("error: {}: {e}", dir.join(name).display());
            return ConfirmExit::BadInput;
        }
    }
    out(&format!(
        "{}{}{}: {} (report in {})\n",
        summary_lines("MUPO", &mres),
        summary_lines("baseline", &bres),
        p.name,
        if confirmed {
            "CONFIRMED"
        } else {
            "not confirmed"
        },
        dir.display()
    ));
    if confirmed {
        ConfirmExit::Confirmed
    } else {
        ConfirmExit::NotConfirmed
    }
}
