//! What `falsify` and `confirm` write: the sweep pictures around the place
//! worth looking at, the training curves, and the confirmation report as
//! JSON and markdown.

use super::{Finding, PieceResult, PolicyResult, summary_lines};
use crate::analysis::{Reason, Report};
use crate::falsify::{Piece, Switch};
use crate::geometry::Pt;
use crate::render::sweep::{PolicyView, gate_picture, sweep_picture, training_picture};
use crate::rl::run::Convergence;
use crate::rl::train::{Controller, rollouts};
use crate::sim::Sim;
use crate::spec::Problem;
use serde::Serialize;
use std::path::Path;

/// A policy in a picture: its name, how it acts, and its examination.
pub struct Drawn<'a> {
    pub name: &'a str,
    pub sim: &'a Sim,
    pub ctrl: &'a dyn Controller,
    pub result: &'a PolicyResult,
}

/// (label, positions, safe and at the goal) of one rollout in a picture.
type Trajectory = (String, Vec<Pt>, bool);

/// Rollouts from a few starts around `s` for the pictures.
fn views_around(
    sim: &Sim,
    ctrl: &dyn Controller,
    piece: &Piece,
    s: f64,
) -> Result<Vec<Trajectory>, String> {
    let d = 0.01 / piece.length().max(1e-9);
    let ss = if piece.closed {
        [s - d, s, s + d]
    } else {
        let c = s.clamp(d, 1.0 - d);
        [c - d, c, c + d]
    };
    let starts: Vec<Pt> = ss.iter().map(|&x| piece.at(x)).collect();
    let rs = rollouts(sim, ctrl, &starts, true).map_err(|e| e.to_string())?;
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
pub fn focus(results: &[&PolicyResult]) -> f64 {
    let first = |f: &dyn Fn(&PieceResult) -> Option<f64>| {
        results.iter().find_map(|r| r.pieces.first().and_then(f))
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
                .find(|f| f.found_by != crate::falsify::FoundBy::Sweep)
                .map(|f| f.s)
        })
    })
    .or_else(|| first(&|pc| pc.falsified.failures.first().map(|f| f.s)))
    .unwrap_or(0.5)
}

/// `sweep.svg` and `sweep.png` in `dir`: each policy's sweep of the first
/// piece and a few trajectories around [`focus`]. Returns the paths.
pub fn pictures(
    p: &Problem,
    pieces: &[Piece],
    pols: &[Drawn],
    dir: &Path,
) -> Result<Vec<String>, String> {
    let piece = pieces.first().ok_or("no piece of X_init to draw")?;
    let results: Vec<&PolicyResult> = pols.iter().map(|d| d.result).collect();
    let s = focus(&results);
    let mut views = Vec::new();
    for d in pols {
        let sweep = &d.result.pieces.first().ok_or("no sweep to draw")?.sweep;
        views.push(PolicyView {
            name: d.name,
            sweep,
            trajectories: views_around(d.sim, d.ctrl, piece, s)?,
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

/// `switch.svg` and `switch.png` in `dir`: the trajectory of a
/// `switch-fails` finding, coloured by mode, with where its gate changes
/// and where it violates a constraint. Returns the paths.
pub fn gate_pictures(
    p: &Problem,
    gate: &super::GateTrace,
    dir: &Path,
) -> Result<Vec<String>, String> {
    let n = gate.changes.len();
    let (what, changes) = match gate.gate {
        crate::rl::train::GateRule::Blend => (
            "mixture policy".to_string(),
            if n == 1 {
                "gate change"
            } else {
                "gate changes"
            },
        ),
        g => (
            format!("mixture policy, gate {g},"),
            if n == 1 {
                "latch switch"
            } else {
                "latch switches"
            },
        ),
    };
    let title = format!(
        "{what} beside its mode switch: {} ({n} {changes})",
        match (gate.safe, gate.reached_goal) {
            (false, _) => "violates a constraint",
            (true, false) => "misses the goal",
            (true, true) => "safe and at the goal",
        },
    );
    let mut written = Vec::new();
    for ext in ["svg", "png"] {
        let path = dir.join(format!("switch.{ext}"));
        gate_picture(p, gate.start, &gate.trajectory, &title, &path).map_err(|e| e.to_string())?;
        written.push(path.display().to_string());
    }
    Ok(written)
}

/// A run's evaluation curve (iteration, return, worst h) from its
/// `eval.csv`; empty when it has none.
pub fn eval_curve(dir: &Path) -> Vec<[f64; 3]> {
    crate::rl::run::read_evals(dir)
        .iter()
        .map(|e| [e.iteration as f64, e.mean_return, e.worst_h])
        .collect()
}

/// `training.svg` in `dir` from the runs' evaluation curves, if any has one.
pub fn training_curves(runs: &[(&str, &Path)], dir: &Path) -> Result<(), String> {
    let curves: Vec<(String, Vec<[f64; 3]>)> = runs
        .iter()
        .map(|(n, d)| (n.to_string(), eval_curve(d)))
        .filter(|(_, c)| !c.is_empty())
        .collect();
    if curves.is_empty() {
        return Ok(());
    }
    training_picture(&curves, &dir.join("training.svg")).map_err(|e| e.to_string())
}

/// `report.json` of `confirm` (written through `serde_json::Value`, so its
/// keys come out sorted).
#[derive(Debug, Serialize)]
pub struct ConfirmReport<'a> {
    pub version: u32,
    pub tool_version: &'a str,
    /// The command as a user types it.
    pub command: String,
    pub spec: String,
    pub spec_sha256: &'a str,
    pub seed: u64,
    pub threads: usize,
    pub verdict: &'a str,
    pub reasons: &'a [Reason],
    pub required_modes: Option<u32>,
    pub critical_states: &'a [Pt],
    /// The mixture confirmed: the repaired one when repair ran.
    pub mupo: &'a PolicyResult,
    /// The mixture as trained, when repair ran.
    pub mupo_before_repair: Option<&'a PolicyResult>,
    pub repair: Option<&'a super::repair::Repair>,
    pub baseline: &'a PolicyResult,
    pub confirmed: bool,
    /// `confirmed` rests on `prove`, not only on the sweep.
    pub proved: bool,
    pub finding: &'a Finding,
    /// What `prove` found about the mixture.
    pub proof: &'a super::ProofSummary,
    /// Where each run's evaluation stood against the stopping rule.
    pub mupo_training: &'a Convergence,
    pub baseline_training: &'a Convergence,
    /// (algorithm, run directory) of the runs this command trained.
    pub trained_here: Vec<(String, String)>,
    pub pictures: Vec<String>,
    /// The first sweeps and bisections of both policies.
    pub sweep_s: f64,
    /// The repair rounds: training, judging and the repaired policy's sweep.
    pub repair_s: f64,
    pub wall_s: f64,
}

impl ConfirmReport<'_> {
    pub fn json(&self) -> String {
        crate::files::sorted_json(self)
    }

    /// `report.md`: the command, the verdict, both summaries, the finding
    /// and the pictures.
    pub fn markdown(&self, name: &str) -> String {
        format!(
            "# confirm: {name}\n\nCommand: `{}`  \nSeed {}, {} thread(s), topocert {}; wall time {:.1} s (sweeps and bisections {:.1} s{}).\n\n\
             ## Verifier\n\n`{}`{}: {}\n\n## Policies\n\n```\n{}{}```\n\n{}\
             ## Result\n\n**{}**: {}\n\nProof of the mixture: {}.\n\n{}![sweep](sweep.png)\n\n![training](training.svg)\n",
            self.command,
            self.seed,
            self.threads,
            self.tool_version,
            self.wall_s,
            self.sweep_s,
            if self.repair.is_some() {
                format!(", repair {:.1} s", self.repair_s)
            } else {
                String::new()
            },
            self.verdict,
            self.required_modes
                .map(|m| format!(" (required_modes {m})"))
                .unwrap_or_default(),
            reasons_text(self.reasons),
            summary_lines("MUPO", self.mupo),
            summary_lines("baseline", self.baseline),
            self.repair_text(),
            match (self.confirmed, self.proved) {
                (true, true) => "confirmed (proved)",
                (true, false) => "confirmed (sampled)",
                _ => "not confirmed",
            },
            self.finding.words(),
            self.proof.words(),
            if matches!(self.finding, Finding::SwitchFails { .. }) {
                "![the trajectory beside the mode switch](switch.png)\n\n"
            } else {
                ""
            },
        )
    }
}

impl ConfirmReport<'_> {
    /// The report's repair section: how the rounds ran and what each
    /// found on its held-out starts (empty without repair).
    fn repair_text(&self) -> String {
        let Some(rep) = self.repair else {
            return String::new();
        };
        let o = &rep.options;
        let stop = match rep.stop {
            super::repair::Stop::NothingToRepair => "nothing to repair",
            super::repair::Stop::Clean => "clean on its held-out starts",
            super::repair::Stop::RoundCap => "the round cap, not clean",
        };
        let mut t = format!(
            "## Repair\n\n{} round(s) (cap {}), stopped at: {stop}; the repaired policy is round {}'s. Each round trains {} iterations on from the best round so far (the policy as trained at first), \
             {:.0}% of its episodes starting within {} (arc length along X_init) of the starts listed, the rest over X_init as in training; \
             it is judged on the sweep grid of {} starts moved by frac(k phi) of a step, none of whose starts an earlier sweep rolled out.\n\n",
            rep.rounds.len(),
            o.rounds,
            rep.chosen.unwrap_or(0),
            o.iterations,
            100.0 * o.share,
            o.radius,
            o.starts
        );
        if let Some(b) = self.mupo_before_repair {
            t.push_str(&format!(
                "Before repair:\n\n```\n{}```\n\n",
                summary_lines("MUPO", b)
            ));
        }
        t.push_str("| round | from | starts added | trained near | iterations | state | held-out offset | safe and at the goal | failing starts | switches failing | clean |\n|---|---:|---|---:|---:|---|---:|---:|---:|---:|---|\n");
        for r in &rep.rounds {
            let added: Vec<String> = r
                .added
                .iter()
                .take(6)
                .map(|q| format!("({:.4}, {:.4})", q[0], q[1]))
                .collect();
            let more = r.added.len().saturating_sub(6);
            let state = match &r.training.warm_start {
                Some(w) if w.state_restored => "optimizer and replay restored".to_string(),
                Some(w) => format!("fresh optimizer, {} warm-up transitions", w.warmup),
                None => "-".into(),
            };
            let h = &r.held_out;
            t.push_str(&format!(
                "| {} | {} | {}{} | {} | {}{} | {state} | {:.3} | {}/{} | {} | {}/{} | {} |\n",
                r.round,
                r.from_round,
                added.join(", "),
                if more > 0 {
                    format!(" and {more} more")
                } else {
                    String::new()
                },
                r.focus,
                r.training.iterations,
                if r.training.reused { " (reused)" } else { "" },
                h.offset,
                h.ok,
                h.starts,
                h.failures,
                h.switches_failing,
                h.switches,
                if r.clean { "yes" } else { "no" }
            ));
        }
        t.push('\n');
        t
    }
}

/// The verifier's reasons in one line.
pub fn reasons_text(reasons: &[Reason]) -> String {
    reasons
        .iter()
        .map(|x| x.detail.as_str())
        .collect::<Vec<_>>()
        .join("; ")
}

/// The verifier's verdict in one line, for the start of a confirm.
pub fn verdict_line(r: &Report) -> String {
    format!(
        "verifier: {}{} — {}",
        r.verdict.as_str(),
        r.required_modes
            .map(|m| format!(", required_modes {m}"))
            .unwrap_or_default(),
        reasons_text(&r.reasons)
    )
}
