//! Repair of a bifurcated policy from what the falsifier finds: train on,
//! from the policy, with a stated share of the episodes starting near its
//! failing starts and mode switches, judge the result on starts no round
//! trained near, and repeat until it is clean or the rounds run out.
//!
//! The judging grid of round k is the sweep grid moved by frac(k phi) of a
//! grid step (phi the golden ratio): none of its starts is one of the
//! confirmation's own grid, which supplied round 1's starts, nor of an
//! earlier round's grid, which supplied the later ones, so a round is never
//! judged on the very starts it was sent to. (Its starts do lie inside the
//! neighbourhoods it trained in, where the judgement matters.) Each round's
//! failures (swept, bisected, and both sides of every mode switch) are
//! added to the starts the next round trains near; the earlier ones stay,
//! so a round does not undo the last. At most [`MAX_ROUNDS`] rounds: the
//! offsets of the first ten are at least 0.055 of a step from each other
//! and from the confirmation's grid; later ones come closer.
//!
//! The training itself is behind [`Retrain`], so that the loop is tested
//! with scripted controllers and run by `confirm` with real training.

use super::{Examined, PolicyResult, examine_held_out};
use crate::falsify::Piece;
use crate::geometry::{Pt, dist};
use crate::rl::starts::{MAX_FOCUS, StartMix};
use crate::rl::train::{TrainError, WarmStart};
use crate::sim::Sim;
use crate::spec::Problem;
use serde::Serialize;

/// The most rounds a repair may have ([`offset`]'s spacing).
pub const MAX_ROUNDS: usize = 10;

/// How a repair runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Options {
    /// The most rounds (each a training run and a judgement).
    pub rounds: usize,
    /// Iterations of each round's training.
    pub iterations: u64,
    /// Share of a round's episodes that start near the focus starts.
    pub share: f64,
    /// Neighbourhood radius about each focus start ([`StartMix`]).
    pub radius: f64,
    /// Starts per piece of the judging sweep (as the confirmation's).
    pub starts: usize,
    /// Bisection tolerance, a fraction of the piece's length.
    pub tol: f64,
}

/// The training of one round, by whoever trains ([`Retrain`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RoundTraining {
    /// Where the round's run (and so its policy) is kept.
    pub run: String,
    pub iterations: u64,
    pub wall_s: f64,
    /// What the round continued from, and whether the optimizer and replay
    /// came with it.
    pub warm_start: Option<WarmStart>,
    /// The round's run was already complete on disk and was used as it is.
    pub reused: bool,
}

/// Why a repair stopped without a result.
#[derive(Debug, Clone, PartialEq)]
pub enum RepairError {
    /// A round's training diverged (a non-finite loss): a result about the
    /// policy, like a diverged training, not bad input.
    Diverged(String),
    /// Anything else (files, the simulator, a round of other settings).
    Failed(String),
}

impl From<String> for RepairError {
    fn from(s: String) -> RepairError {
        RepairError::Failed(s)
    }
}

impl std::fmt::Display for RepairError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RepairError::Diverged(s) | RepairError::Failed(s) => f.write_str(s),
        }
    }
}

/// What trains a round, and the policy it leaves.
pub trait Retrain {
    /// Trains round `round` (from 1) on from the current policy, with
    /// episodes starting from `mix`; the trained policy becomes current.
    fn round(&mut self, round: usize, mix: &StartMix) -> Result<RoundTraining, RepairError>;

    /// Makes round `round`'s policy current again (0: the policy the
    /// repair started from), for the next round to continue from.
    fn restart_from(&mut self, round: usize) -> Result<(), String>;

    /// Calls `f` with the current policy.
    fn judge(
        &self,
        f: &mut dyn FnMut(&Examined) -> Result<PolicyResult, TrainError>,
    ) -> Result<PolicyResult, TrainError>;
}

/// What a round's judging sweep found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeldOut {
    /// The grid's offset, in grid steps.
    pub offset: f64,
    pub starts: usize,
    pub ok: usize,
    pub unsafe_starts: usize,
    pub missed_goal: usize,
    /// Failing starts: every failing swept start, and every failing start
    /// found by bisection between swept ones (not only the worst few that
    /// the examination keeps in full).
    pub failures: usize,
    pub switches: usize,
    pub switches_failing: usize,
}

/// One round: what it trained near, how, and what its judgement found.
#[derive(Debug, Clone, Serialize)]
pub struct Round {
    pub round: usize,
    /// The round whose policy it continued from (0: the policy as trained).
    pub from_round: usize,
    /// Starts first added this round (from the previous judgement).
    pub added: Vec<Pt>,
    /// Every start the round trained near (the earlier rounds' too).
    pub focus: usize,
    pub share: f64,
    pub radius: f64,
    pub training: RoundTraining,
    pub held_out: HeldOut,
    /// Safe and at the goal from every judged start and on both sides of
    /// every mode switch, with no failing start found by bisection.
    pub clean: bool,
    #[serde(skip)]
    pub result: PolicyResult,
}

impl Round {
    /// One line on how the round judged, for a terminal.
    pub fn line(&self) -> String {
        let h = &self.held_out;
        format!(
            "repair round {}: held-out sweep (grid offset {:.3}): {}/{} safe and at the goal, {} failing start(s), {} of {} mode switch(es) failing{}",
            self.round,
            h.offset,
            h.ok,
            h.starts,
            h.failures,
            h.switches_failing,
            h.switches,
            if self.clean { ": clean" } else { "" }
        )
    }
}

/// Why the repair stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stop {
    /// The examination it started from found no failing start.
    NothingToRepair,
    /// A round's judgement was clean.
    Clean,
    /// The rounds ran out with the last judgement not clean.
    RoundCap,
}

/// A whole repair.
#[derive(Debug, Clone, Serialize)]
pub struct Repair {
    pub options: Options,
    pub rounds: Vec<Round>,
    pub stop: Stop,
    /// The round whose policy is the repaired one: the clean one, else the
    /// one with the fewest failures on its held-out grid (the later on
    /// ties); None without rounds.
    pub chosen: Option<usize>,
}

impl Repair {
    /// The round whose policy is the repaired one ([`Repair::chosen`]).
    pub fn repaired(&self) -> Option<&Round> {
        self.chosen.and_then(|k| self.rounds.get(k - 1))
    }
}

/// How much a judgement fails: its failing starts and failing mode
/// switches (fewer is better).
fn score(h: &HeldOut) -> usize {
    h.failures + h.switches_failing
}

/// The offset, in grid steps, of round `k`'s judging grid: frac(k phi),
/// distinct for every k and never 0 (the confirmation's own grid).
pub fn offset(k: usize) -> f64 {
    const PHI: f64 = 1.618_033_988_749_895;
    (k as f64 * PHI).fract()
}

/// The starts an examination says to train near: both sides of every
/// mode switch that fails, every failing start found by bisection, and
/// every failing swept start (worst first), then every other mode switch;
/// starts closer than `radius / 4` to one already taken are left out.
pub fn focus_of(r: &PolicyResult, radius: f64) -> Vec<Pt> {
    let mut v: Vec<Pt> = Vec::new();
    let mut add = |q: Pt| {
        if v.len() < MAX_FOCUS && v.iter().all(|p| dist(*p, q) >= radius / 4.0) {
            v.push(q);
        }
    };
    for pc in &r.pieces {
        for w in pc.switches.iter().filter(|w| !w.both_safe) {
            add(w.left.start);
            add(w.right.start);
        }
        for f in &pc.falsified.failures {
            add(f.start);
        }
        let mut bad: Vec<_> = pc.sweep.iter().filter(|o| !o.ok()).collect();
        bad.sort_by(|a, b| b.worst_h.total_cmp(&a.worst_h));
        for o in bad {
            add(o.start);
        }
    }
    for pc in &r.pieces {
        for w in pc.switches.iter().filter(|w| w.both_safe) {
            add(w.left.start);
        }
    }
    v
}

fn held_out(r: &PolicyResult, offset: f64) -> HeldOut {
    let sum = |f: &dyn Fn(&super::PieceResult) -> usize| r.pieces.iter().map(f).sum();
    HeldOut {
        offset,
        starts: sum(&|p| p.starts),
        ok: sum(&|p| p.ok),
        unsafe_starts: sum(&|p| p.unsafe_starts),
        missed_goal: sum(&|p| p.missed_goal),
        failures: sum(&|p| {
            p.starts - p.ok
                + p.falsified
                    .failures
                    .iter()
                    .filter(|f| f.found_by != crate::falsify::FoundBy::Sweep)
                    .count()
        }),
        switches: sum(&|p| p.switches.len()),
        switches_failing: sum(&|p| p.switches.iter().filter(|w| !w.both_safe).count()),
    }
}

/// Repairs the policy `first` examined: rounds of [`Retrain::round`] and
/// a judgement on that round's held-out grid, until one is clean or
/// `opts.rounds` have run. `each` hears of every round as it ends.
pub fn repair(
    p: &Problem,
    sim: &Sim,
    pieces: &[Piece],
    first: &PolicyResult,
    opts: &Options,
    retrain: &mut dyn Retrain,
    each: &mut dyn FnMut(&Round),
) -> Result<Repair, RepairError> {
    let mut rep = Repair {
        options: opts.clone(),
        rounds: Vec::new(),
        stop: Stop::NothingToRepair,
        chosen: None,
    };
    let mut added = focus_of(first, opts.radius);
    if first.all_ok() || added.is_empty() {
        return Ok(rep);
    }
    if !(1..=MAX_ROUNDS).contains(&opts.rounds) {
        return Err(RepairError::Failed(format!(
            "a repair has 1 to {MAX_ROUNDS} rounds, not {}",
            opts.rounds
        )));
    }
    let mut focus: Vec<Pt> = Vec::new();
    // the best round so far (round, score); a round that judges worse than
    // it is not continued from
    let mut best: Option<(usize, usize)> = None;
    let mut from_round = 0;
    for k in 1..=opts.rounds {
        // what the cap leaves is what the round trains near and reports
        added.truncate(MAX_FOCUS - focus.len());
        focus.extend(added.iter().copied());
        let mix = StartMix {
            share: opts.share,
            radius: opts.radius,
            focus: focus.clone(),
        };
        let training = retrain.round(k, &mix)?;
        let off = offset(k);
        let result = retrain
            .judge(&mut |policy| {
                examine_held_out(p, sim, pieces, policy, opts.starts, off, opts.tol)
            })
            .map_err(|e| RepairError::Failed(e.to_string()))?;
        let ok = result.all_ok();
        let round = Round {
            round: k,
            from_round,
            added: std::mem::take(&mut added),
            focus: focus.len(),
            share: opts.share,
            radius: opts.radius,
            training,
            held_out: held_out(&result, off),
            clean: ok,
            result,
        };
        each(&round);
        let next: Vec<Pt> = focus_of(&round.result, opts.radius)
            .into_iter()
            .filter(|q| focus.iter().all(|f| dist(*f, *q) >= opts.radius / 4.0))
            .collect();
        let s = score(&round.held_out);
        rep.rounds.push(round);
        if ok {
            rep.stop = Stop::Clean;
            rep.chosen = Some(k);
            return Ok(rep);
        }
        added = next;
        match best {
            Some((b, bs)) if s > bs => {
                // worse than the best so far: go on from that one
                if k < opts.rounds {
                    retrain.restart_from(b)?;
                }
                from_round = b;
            }
            _ => {
                best = Some((k, s));
                from_round = k;
            }
        }
    }
    rep.stop = Stop::RoundCap;
    let b = best.map_or(opts.rounds, |(b, _)| b);
    if b != opts.rounds {
        retrain.restart_from(b)?;
    }
    rep.chosen = Some(b);
    Ok(rep)
}
