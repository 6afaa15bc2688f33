//! Confirmation of a verdict by trained policies: every piece of X_init
//! swept in closed loop, the falsifier's bisection between classes, a
//! mixture's mode switches located and both sides checked, and what the
//! results say ([`Finding`]): confirmed, or which of the ways it was not.
//! The CLI's `falsify` and `confirm` are argument handling and printing
//! around [`examine`], [`Finding::of`] and the reports here.

pub mod repair;
pub mod report;

use crate::falsify::{self, Falsified, Outcome, Piece, Switch};
use crate::geometry::{Pt, dist, dist_point_segment};
use crate::rl::run::Convergence;
use crate::rl::train::{Controller, GateRule, TraceStep, TrainError, rollouts};
use crate::sim::Sim;
use crate::spec::Problem;
use serde::Serialize;
use std::path::Path;

/// One policy's sweep of one piece.
#[derive(Debug, Clone, Serialize)]
pub struct PieceResult {
    pub source: String,
    pub length: f64,
    pub starts: usize,
    pub ok: usize,
    pub unsafe_starts: usize,
    pub missed_goal: usize,
    pub falsified: Falsified,
    pub switches: Vec<Switch>,
    /// The failing side of each mode switch that is not safe on both
    /// sides, rolled out: where along it the gate changes mode.
    pub switch_failures: Vec<GateTrace>,
    #[serde(skip)]
    pub sweep: Vec<Outcome>,
}

/// A trajectory from one start, and where along it the gate changes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GateTrace {
    pub s: f64,
    pub start: Pt,
    pub safe: bool,
    pub reached_goal: bool,
    /// The gate rule of the rollout: under hysteresis the changes are the
    /// latch's switches.
    pub gate: GateRule,
    /// (time, position, mode before, mode after) of every change.
    pub changes: Vec<GateChange>,
    pub trajectory: Vec<TraceStep>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GateChange {
    pub t: f64,
    pub position: Pt,
    pub from: usize,
    pub to: usize,
}

/// Which policy a result is about.
#[derive(Debug, Clone, Serialize)]
pub struct PolicyResult {
    pub run: String,
    pub algo: String,
    pub iteration: u64,
    /// The gate rule its rollouts ran under.
    pub gate: GateRule,
    pub pieces: Vec<PieceResult>,
}

impl PolicyResult {
    /// Failing starts found by the sweeps and bisections.
    pub fn failures(&self) -> usize {
        self.pieces.iter().map(|p| p.falsified.failures.len()).sum()
    }

    /// Safe and at the goal from every swept start and on both sides of
    /// every mode switch, with no failing start found between the swept
    /// ones by bisection.
    pub fn all_ok(&self) -> bool {
        self.pieces.iter().all(|p| {
            p.ok == p.starts
                && p.switches.iter().all(|s| s.both_safe)
                && p.falsified.failures.is_empty()
        })
    }

    /// The one mode the gate picks at every swept start, if it never picks
    /// another.
    pub fn one_mode(&self) -> Option<usize> {
        let mut all = self.pieces.iter().flat_map(|p| &p.sweep);
        let first = all.next()?.first_mode;
        all.all(|o| o.first_mode == first).then_some(first)
    }

    /// The one class the successful swept starts take, if they all take
    /// the same.
    pub fn one_class(&self) -> Option<&str> {
        let mut ok = self.pieces.iter().flat_map(|p| &p.sweep).filter(|o| o.ok());
        let first = ok.next()?;
        ok.all(|o| o.class == first.class)
            .then_some(first.class.as_str())
    }
}

/// A policy to examine: how it acts, how many modes its gate has, and
/// where it comes from.
pub struct Examined<'a> {
    pub ctrl: &'a dyn Controller,
    pub modes: usize,
    pub run: &'a Path,
    pub algo: &'a str,
    pub iteration: u64,
}

/// Sweeps `n` starts of every piece (and the verifier's `critical` states
/// that lie on it), falsifies between classes to `tol`, and for a mixture
/// locates its mode switches and rolls out the failing side of each that
/// fails.
pub fn examine(
    p: &Problem,
    sim: &Sim,
    critical: &[Pt],
    pieces: &[Piece],
    policy: &Examined,
    n: usize,
    tol: f64,
) -> Result<PolicyResult, TrainError> {
    examine_grid(p, sim, critical, pieces, policy, (n, 0.0), tol)
}

/// [`examine`] on the sweep grid of `n` starts moved by `offset` of a grid
/// step ([`falsify::grid`]), without the critical states: starts a sweep of
/// that density never rolled out, for judging a policy on starts it was
/// not repaired on.
pub fn examine_held_out(
    p: &Problem,
    sim: &Sim,
    pieces: &[Piece],
    policy: &Examined,
    n: usize,
    offset: f64,
    tol: f64,
) -> Result<PolicyResult, TrainError> {
    examine_grid(p, sim, &[], pieces, policy, (n, offset), tol)
}

fn examine_grid(
    p: &Problem,
    sim: &Sim,
    critical: &[Pt],
    pieces: &[Piece],
    policy: &Examined,
    (n, offset): (usize, f64),
    tol: f64,
) -> Result<PolicyResult, TrainError> {
    let ctrl = policy.ctrl;
    let mut res = PolicyResult {
        run: policy.run.display().to_string(),
        algo: policy.algo.into(),
        iteration: policy.iteration,
        gate: ctrl.gate_rule(),
        pieces: Vec::new(),
    };
    for piece in pieces {
        let mut sweep = falsify::sweep_shifted(p, sim, ctrl, piece, n, offset)?;
        let extra: Vec<f64> = critical
            .iter()
            .filter_map(|c| fraction_on(piece, *c))
            .collect();
        if !extra.is_empty() {
            sweep.extend(sweep_at(p, sim, ctrl, piece, &extra)?);
            sweep.sort_by(|x, y| x.s.total_cmp(&y.s));
        }
        let falsified = falsify::falsify(p, sim, ctrl, piece, &sweep, tol)?;
        let switches = if policy.modes > 1 {
            falsify::mode_switches(p, sim, ctrl, piece, &sweep, tol)?
        } else {
            Vec::new()
        };
        let mut switch_failures = Vec::new();
        for w in switches.iter().filter(|w| !w.both_safe) {
            let side = if w.left.ok() { &w.right } else { &w.left };
            switch_failures.push(gate_trace(sim, ctrl, side)?);
        }
        res.pieces.push(PieceResult {
            source: piece.source.clone(),
            length: piece.length(),
            starts: sweep.len(),
            ok: sweep.iter().filter(|o| o.ok()).count(),
            unsafe_starts: sweep.iter().filter(|o| !o.safe).count(),
            missed_goal: sweep.iter().filter(|o| !o.reached_goal).count(),
            falsified,
            switches,
            switch_failures,
            sweep,
        });
    }
    Ok(res)
}

/// The trajectory from `o`'s start and the gate's changes along it.
pub fn gate_trace(sim: &Sim, ctrl: &dyn Controller, o: &Outcome) -> Result<GateTrace, TrainError> {
    let r = rollouts(sim, ctrl, &[o.start], true)?.remove(0);
    let trajectory = r.trace.unwrap_or_default();
    let changes = crate::rl::train::mode_changes(&trajectory)
        .map(|(t, position, from, to)| GateChange {
            t,
            position,
            from,
            to,
        })
        .collect();
    Ok(GateTrace {
        s: o.s,
        start: o.start,
        safe: r.safe,
        reached_goal: r.reached_goal,
        gate: ctrl.gate_rule(),
        changes,
        trajectory,
    })
}

/// One start at each fraction `ss` of the piece.
fn sweep_at(
    p: &Problem,
    sim: &Sim,
    ctrl: &dyn Controller,
    piece: &Piece,
    ss: &[f64],
) -> Result<Vec<Outcome>, TrainError> {
    let mut v = Vec::new();
    for &s in ss {
        let sub = Piece {
            points: vec![piece.at(s)],
            closed: false,
            source: piece.source.clone(),
        };
        let mut first = falsify::sweep(p, sim, ctrl, &sub, 2)?.remove(0);
        first.s = s;
        v.push(first);
    }
    Ok(v)
}

/// Where on the piece (fraction of its length) a point lies, if on it.
pub fn fraction_on(piece: &Piece, q: Pt) -> Option<f64> {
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
        let l = dist(w[0], w[1]);
        if dist_point_segment(q, w[0], w[1]) <= 1e-9 * total.max(1.0) {
            let t = if l > 0.0 { dist(w[0], q) / l } else { 0.0 };
            return Some((acc + t * l) / total);
        }
        acc += l;
    }
    None
}

/// What a confirmation found: confirmed, or which case of "not confirmed".
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Finding {
    /// The mixture is safe and at the goal from every swept start and on
    /// both sides of every mode switch; the continuous policy fails from a
    /// start found automatically, as the verdict says it must.
    Confirmed,
    /// The verdict does not say that a continuous policy must fail.
    NotCertified { verdict: String },
    /// The mixture fails somewhere, and its training ran out of budget
    /// before its evaluation converged (by the run's stopping rule).
    BudgetRanOut { training: Convergence },
    /// The mixture fails on a side of a mode switch; `gate` is that side's
    /// trajectory, with where the gate changes along it.
    SwitchFails { gate: Box<GateTrace> },
    /// The mixture's gate picks one mode from every swept start: in effect
    /// a continuous policy, so it fails where one must. `class` is the one
    /// class its successful starts take, if they take one.
    OneClass { mode: usize, class: Option<String> },
    /// The mixture fails from swept starts away from its mode switches.
    MixtureFails { failures: usize },
    /// The sweep was clean, but `prove` found starts between the swept ones
    /// from which the mixture fails under `act`'s own code.
    ProvedFails { start: Pt, length: f64 },
    /// The continuous policy is safe and at the goal from every swept start
    /// and no bisection found a failing start: that contradicts the
    /// certificate (a verifier or simulator mismatch, or a switch finer
    /// than the bisection tolerance: `jumps` counts those).
    BaselineNeverFails {
        jumps: usize,
        /// The largest fraction of a swept trajectory's steps outside the
        /// `[dynamics]` acceleration envelope: above 0, the simulator does
        /// what the verifier's model cannot, which may explain it.
        envelope_exceeded: f64,
    },
}

impl Finding {
    /// Decides from the verdict's obstruction, the two examinations and,
    /// when the mixture was trained to a stopping rule, where its training
    /// stands against it.
    pub fn of(
        continuous_must_fail: bool,
        verdict: &str,
        mupo: &PolicyResult,
        base: &PolicyResult,
        mupo_training: Option<&Convergence>,
    ) -> Finding {
        if !continuous_must_fail {
            return Finding::NotCertified {
                verdict: verdict.into(),
            };
        }
        if !mupo.all_ok() {
            if let Some(c) = mupo_training.filter(|c| c.needed > 0 && !c.converged) {
                return Finding::BudgetRanOut {
                    training: c.clone(),
                };
            }
            let gate = mupo.pieces.iter().flat_map(|pc| &pc.switch_failures).next();
            if let Some(g) = gate {
                return Finding::SwitchFails {
                    gate: Box::new(g.clone()),
                };
            }
            if let Some(mode) = mupo.one_mode() {
                return Finding::OneClass {
                    mode,
                    class: mupo.one_class().map(str::to_string),
                };
            }
            return Finding::MixtureFails {
                failures: mupo.failures(),
            };
        }
        if base.failures() == 0 {
            return Finding::BaselineNeverFails {
                jumps: base.pieces.iter().map(|p| p.falsified.jumps.len()).sum(),
                envelope_exceeded: base
                    .pieces
                    .iter()
                    .flat_map(|p| &p.sweep)
                    .map(|o| o.envelope_exceeded)
                    .fold(0.0, f64::max),
            };
        }
        Finding::Confirmed
    }

    pub fn confirmed(&self) -> bool {
        *self == Finding::Confirmed
    }

    /// One sentence for the reports.
    pub fn words(&self) -> String {
        match self {
            Finding::Confirmed => "the bifurcated policy is safe and reaches the goal from every swept start; the continuous policy fails from a start found automatically, as the verifier certifies it must.".into(),
            Finding::NotCertified { verdict } => format!("the verifier does not certify that a continuous policy must fail on this spec (verdict {verdict})."),
            Finding::BudgetRanOut { training: c } => format!(
                "the bifurcated policy's training ran out of budget at iteration {} before its evaluation converged ({} of {} consecutive evaluations safe and at the goal; last goal rate {:.2}, safe rate {:.2}); {}.",
                c.iteration,
                c.streak,
                c.needed,
                c.goal_rate,
                c.safe_rate,
                match c.estimate {
                    Some(n) => format!("by its evaluation curve it needs about {n} iterations (--iterations {n})"),
                    None => "its evaluation curve is not rising, so a larger budget alone may not help".into(),
                }
            ),
            Finding::SwitchFails { gate } => {
                let at = gate
                    .changes
                    .first()
                    .map(|c| format!("; its gate changes from mode {} to {} at t = {:.2} s at ({:.3}, {:.3}) during the trajectory", c.from, c.to, c.t, c.position[0], c.position[1]))
                    .unwrap_or_else(|| "; its gate keeps one mode along the trajectory".into());
                format!(
                    "the bifurcated policy fails at a mode switch: from start ({:.9}, {:.9}) it {}{at}.",
                    gate.start[0],
                    gate.start[1],
                    if gate.safe { "is safe but misses the goal" } else { "violates the constraint" },
                )
            }
            Finding::OneClass { mode, class } => format!(
                "the bifurcated policy settled on one mode ({mode}) at every swept start{}, so it fails where a continuous policy must (train longer, or with more components).",
                class.as_ref().map(|c| format!(" and one class ({c}) wherever it succeeds")).unwrap_or_default()
            ),
            Finding::MixtureFails { failures } => format!("the bifurcated policy fails from {failures} start(s) away from its mode switches (train longer or with the paper preset)."),
            Finding::ProvedFails { start, length } => format!(
                "the bifurcated policy is safe from every swept start, but prove found starts between them from which it fails (from ({:.9}, {:.9}); {length:.3e} of X_init in failing pieces).",
                start[0], start[1]
            ),
            Finding::BaselineNeverFails { jumps, envelope_exceeded } => format!(
                "POSSIBLE VERIFIER OR SIMULATOR MISMATCH: the continuous policy is safe and at the goal from every swept start and no bisection found a failing start ({jumps} jump(s) between classes finer than the bisection tolerance), yet the certificate says every continuous policy fails somewhere{}",
                if *envelope_exceeded > 0.0 {
                    format!(". Its trajectories leave the [dynamics] acceleration envelope in up to {:.1}% of their steps: the certificate speaks about that model, and this simulator does what the model cannot.", 100.0 * envelope_exceeded)
                } else {
                    ".".into()
                }
            ),
        }
    }
}

/// The text summary of one policy's examination.
pub fn summary_lines(name: &str, r: &PolicyResult) -> String {
    let mut s = String::new();
    let gate = match r.gate {
        GateRule::Blend => String::new(),
        g => format!(", gate {g}"),
    };
    for pc in &r.pieces {
        s.push_str(&format!(
            "{name} ({}, iteration {}{gate}): {}/{} swept starts safe and at the goal ({} unsafe, {} missed the goal) along the {} ({:.3} long)\n",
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
        for g in &pc.switch_failures {
            for c in &g.changes {
                s.push_str(&format!(
                    "  from s = {:.9} the gate changes from mode {} to {} during the trajectory at t = {:.2} s, at ({:.3}, {:.3})\n",
                    g.s, c.from, c.to, c.t, c.position[0], c.position[1]
                ));
            }
        }
    }
    s
}

/// What `prove` added to a confirmation of the mixture.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProofSummary {
    /// Why no proof was attempted or finished (a policy or spec `prove`
    /// does not bound, `--no-prove`), else None.
    pub not_proved: Option<String>,
    /// Share of X_init proven, undecided, and in failing pieces.
    pub proven: f64,
    pub undecided: f64,
    pub failing: f64,
    /// A start from which `act` fails, found by the proof.
    pub failing_start: Option<Pt>,
    /// The undecided pieces' limit (`--unproven-limit`).
    pub limit: f64,
    /// The confirmation rests on the proof: no piece fails, the undecided
    /// share is below the limit and the sweep (which samples them) is clean.
    pub proved: bool,
    pub stopped_early: bool,
    pub seconds: f64,
}

impl ProofSummary {
    /// A summary of no proof, with the reason.
    pub fn none(why: String, limit: f64) -> ProofSummary {
        ProofSummary {
            not_proved: Some(why),
            proven: 0.0,
            undecided: 0.0,
            failing: 0.0,
            failing_start: None,
            limit,
            proved: false,
            stopped_early: false,
            seconds: 0.0,
        }
    }

    /// From a finished proof: `confirmed` is the sampled result, `clean`
    /// whether the mixture's sweep was clean.
    pub fn of(
        proof: &crate::prove::Proof,
        confirmed: bool,
        clean: bool,
        limit: f64,
        seconds: f64,
    ) -> ProofSummary {
        use crate::prove::Status;
        let share = |s: Status| proof.length_of(s) / proof.length.max(f64::MIN_POSITIVE);
        let (proven, undecided, failing) = (
            proof.fraction,
            share(Status::Undecided),
            share(Status::Fails),
        );
        let failing_start = proof.pieces.iter().find_map(|p| p.start);
        ProofSummary {
            not_proved: None,
            proven,
            undecided,
            failing,
            failing_start,
            limit,
            proved: confirmed && clean && failing_start.is_none() && undecided < limit,
            stopped_early: proof.stopped_early,
            seconds,
        }
    }

    /// "proved on X%, undecided Y% (sampled clean)", or why not.
    pub fn words(&self) -> String {
        match &self.not_proved {
            Some(why) => format!("not proved ({why}): the result rests on the sweep"),
            None => format!(
                "proved on {:.4}% of X_init, undecided {:.4}%{}{}",
                100.0 * self.proven,
                100.0 * self.undecided,
                if self.undecided > 0.0 {
                    " (sampled clean)"
                } else {
                    ""
                },
                if self.failing > 0.0 {
                    format!(", failing {:.4}%", 100.0 * self.failing)
                } else {
                    String::new()
                }
            ),
        }
    }
}
