//! Sweeps of X_init in closed loop, and the falsifier: where a continuous
//! policy's trajectories change class between two neighbouring starts, it
//! must violate a constraint (or miss the goal) from some start in between;
//! bisection finds that start. For a bifurcated policy the same bisection
//! locates its mode switch and checks both sides of it.
//!
//! The class of a trajectory is, per obstacle, the angle it sweeps around
//! the obstacle's centre (from the start point, then every step). Two
//! trajectories whose angles differ by more than pi around some obstacle
//! pass it on different sides; along a continuous family of safe
//! trajectories the angles vary continuously, so such a pair brackets a
//! start whose trajectory is unsafe, misses the goal, or jumps.

#[cfg(feature = "onnx")]
pub mod onnx;

use crate::analysis::Report;
use crate::classes::side_word;
use crate::geometry::{Pt, dist};
use crate::kernel::starts::StartSet;
use crate::rl::train::{Controller, Rollout, TraceStep, TrainError, rollouts};
use crate::sim::Sim;
use crate::spec::Problem;
use serde::{Deserialize, Serialize};

/// A curve of X_init to sweep: a chain of points, closed or open.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Piece {
    pub points: Vec<Pt>,
    pub closed: bool,
    /// Where the piece comes from (`init` or `witness loop`).
    pub source: String,
}

impl Piece {
    pub fn length(&self) -> f64 {
        let mut l: f64 = self.points.windows(2).map(|w| dist(w[0], w[1])).sum();
        if self.closed && self.points.len() > 1 {
            l += dist(self.points[self.points.len() - 1], self.points[0]);
        }
        l
    }

    /// The point at fraction `s` of the length (wrapping when closed).
    pub fn at(&self, s: f64) -> Pt {
        let mut pts = self.points.clone();
        let s = if self.closed {
            pts.push(self.points[0]);
            s.rem_euclid(1.0)
        } else {
            s.clamp(0.0, 1.0)
        };
        crate::sim::point_along(&pts, s)
    }
}

/// The curves of X_init to sweep: X_init itself when it is a curve (each
/// part of a union of curves), else the verifier's witness loop inside it,
/// else (a region with `[dynamics]`) its slices across the control axis,
/// the one its class analysis used first.
pub fn pieces(p: &Problem, report: &Report) -> Result<Vec<Piece>, String> {
    if let Some(curves) = StartSet::new(&p.init, p.dynamics.as_ref()).curves() {
        return Ok(curves
            .into_iter()
            .map(|(points, closed)| Piece {
                points,
                closed,
                source: "init".into(),
            })
            .collect());
    }
    if let Some(w) = &report.init.witness {
        return Ok(vec![Piece {
            points: w.loop_pts.clone(),
            closed: true,
            source: "witness loop".into(),
        }]);
    }
    // a region with [dynamics]: its slices across the control axis, first
    // the one the class analysis decided on (where its critical states lie)
    if let Some(d) = &p.dynamics
        && let Some(slices) = crate::analysis::init_slices(p, d, p.cell)
    {
        let pa = d.progress_axis;
        let used = report
            .critical_states
            .first()
            .and_then(|c| slices.iter().find(|s| s.0 == c[pa]))
            .or(slices.first());
        if let Some(&first) = used {
            // the certified slice first (the pictures show it), then the
            // region's other slices, so the sweep covers its depth too
            let order =
                std::iter::once(first).chain(slices.iter().copied().filter(|s| *s != first));
            return Ok(order
                .map(|(p0, lo, hi)| {
                    let certified = if (p0, lo, hi) == first && !report.critical_states.is_empty() {
                        ", certified"
                    } else {
                        ""
                    };
                    Piece {
                        points: vec![crate::classes::pt(d, p0, lo), crate::classes::pt(d, p0, hi)],
                        closed: false,
                        source: format!("slice {}0 = {p0:.3} of X_init{certified}", p.axes[pa]),
                    }
                })
                .collect());
        }
    }
    Err(
        "X_init is a region without a noncontractible witness loop or a slice across the control axis; sweeps need a curve (give X_init as a segment, polyline or loop)"
            .into(),
    )
}

/// One start of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// Fraction of the piece's length.
    pub s: f64,
    pub start: Pt,
    pub safe: bool,
    pub reached_goal: bool,
    pub worst_h: f64,
    pub ret: f64,
    /// Readable class (the verifier's words with `[dynamics]`).
    pub class: String,
    /// Angle swept around each obstacle's centre (radians).
    pub angles: Vec<f64>,
    pub first_mode: usize,
    pub action0: [f64; 2],
    /// Fraction of the rollout's steps outside the `[dynamics]`
    /// acceleration envelope the verifier's model assumes (0 without).
    pub envelope_exceeded: f64,
}

impl Outcome {
    pub fn ok(&self) -> bool {
        self.safe && self.reached_goal
    }

    /// Do the two trajectories pass some obstacle on different sides?
    pub fn other_class(&self, o: &Outcome) -> bool {
        self.angles
            .iter()
            .zip(&o.angles)
            .any(|(a, b)| (a - b).abs() > std::f64::consts::PI)
    }
}

fn centres(p: &Problem) -> Vec<(String, Pt)> {
    p.obstacles
        .iter()
        .map(|o| (o.name.clone(), o.shape.bbox().center()))
        .collect()
}

fn swept_angle(c: Pt, pts: &[Pt]) -> f64 {
    let mut total = 0.0;
    for w in pts.windows(2) {
        let a0 = (w[0][1] - c[1]).atan2(w[0][0] - c[0]);
        let a1 = (w[1][1] - c[1]).atan2(w[1][0] - c[0]);
        let mut d = a1 - a0;
        while d > std::f64::consts::PI {
            d -= std::f64::consts::TAU;
        }
        while d < -std::f64::consts::PI {
            d += std::f64::consts::TAU;
        }
        total += d;
    }
    total
}

/// Class words of a trajectory (positions in the spec's plane).
fn class_words(p: &Problem, pts: &[Pt], angles: &[f64]) -> String {
    let words: Vec<String> = centres(p)
        .iter()
        .zip(angles)
        .filter_map(|((name, c), a)| match &p.dynamics {
            Some(d) => {
                let (pa, ca) = (d.progress_axis, 1 - d.progress_axis);
                let at = pts.iter().find(|q| q[pa] >= c[pa])?;
                Some(format!("{name}: {}", side_word(p, d, at[ca] > c[ca])))
            }
            None if a.abs() >= std::f64::consts::FRAC_PI_2 => Some(format!(
                "{name}: {}",
                if *a > 0.0 {
                    "counter-clockwise"
                } else {
                    "clockwise"
                }
            )),
            None => None,
        })
        .collect();
    if words.is_empty() {
        "direct".into()
    } else {
        words.join(", ")
    }
}

fn outcome(p: &Problem, s: f64, r: &Rollout) -> Outcome {
    let mut pts = vec![r.start];
    if let Some(tr) = &r.trace {
        pts.extend(tr.iter().map(|t| t.position));
    }
    let angles: Vec<f64> = centres(p)
        .iter()
        .map(|(_, c)| swept_angle(*c, &pts))
        .collect();
    Outcome {
        s,
        start: r.start,
        safe: r.safe,
        reached_goal: r.reached_goal,
        worst_h: r.worst_h,
        ret: r.ret,
        class: class_words(p, &pts, &angles),
        angles,
        first_mode: r.first_mode,
        envelope_exceeded: r.envelope_exceeded,
        action0: r
            .trace
            .as_ref()
            .and_then(|t| t.first())
            .map(|t| t.action)
            .unwrap_or([0.0, 0.0]),
    }
}

/// The sim's start for a point of the piece: the same point.
fn run(
    p: &Problem,
    sim: &Sim,
    ctrl: &dyn Controller,
    piece: &Piece,
    ss: &[f64],
) -> Result<(Vec<Outcome>, Vec<Rollout>), TrainError> {
    let starts: Vec<Pt> = ss.iter().map(|&s| piece.at(s)).collect();
    let rs = rollouts(sim, ctrl, &starts, true)?;
    Ok((
        ss.iter().zip(&rs).map(|(&s, r)| outcome(p, s, r)).collect(),
        rs,
    ))
}

/// `n` starts evenly along the piece (the closing point is not repeated).
pub fn sweep(
    p: &Problem,
    sim: &Sim,
    ctrl: &dyn Controller,
    piece: &Piece,
    n: usize,
) -> Result<Vec<Outcome>, TrainError> {
    sweep_shifted(p, sim, ctrl, piece, n, 0.0)
}

/// The fractions of [`sweep`]'s grid of `n` starts moved by `offset` of a
/// grid step (in [0, 1)): with an offset above 0 none of them is a start
/// of the grid itself, and an open piece has one start fewer (its end is
/// not passed).
pub fn grid(piece: &Piece, n: usize, offset: f64) -> Vec<f64> {
    let n = n.max(2);
    // i / steps exactly as before offsets existed, so a sweep's starts
    // are bit for bit those of earlier versions
    let steps = if piece.closed { n } else { n - 1 } as f64;
    let m = if piece.closed || offset == 0.0 {
        n
    } else {
        n - 1
    };
    (0..m).map(|i| (i as f64 + offset) / steps).collect()
}

/// [`sweep`] on the grid moved by `offset` of a step ([`grid`]): starts
/// that a sweep of the same density never rolled out.
pub fn sweep_shifted(
    p: &Problem,
    sim: &Sim,
    ctrl: &dyn Controller,
    piece: &Piece,
    n: usize,
    offset: f64,
) -> Result<Vec<Outcome>, TrainError> {
    let ss = grid(piece, n, offset);
    // in chunks, so memory for traces stays small
    let mut out = Vec::with_capacity(ss.len());
    for chunk in ss.chunks(256) {
        out.extend(run(p, sim, ctrl, piece, chunk)?.0);
    }
    Ok(out)
}

/// A start from which the policy fails, with where and when.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    pub s: f64,
    pub start: Pt,
    pub safe: bool,
    pub reached_goal: bool,
    /// First violation: time, place, and the largest h of the episode.
    pub violation_time: Option<f64>,
    pub violation_place: Option<Pt>,
    pub worst_h: f64,
    /// How it was found (in JSON: `sweep` or `bisection between `A` and
    /// `B``).
    pub found_by: FoundBy,
    pub trajectory: Vec<TraceStep>,
}

/// How a failing start was found: in the sweep itself, or by bisecting
/// between two neighbouring swept starts that pass an obstacle in different
/// classes. It reads and writes as the words the reports print.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum FoundBy {
    Sweep,
    Bisection { from: String, to: String },
}

impl std::fmt::Display for FoundBy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FoundBy::Sweep => write!(f, "sweep"),
            FoundBy::Bisection { from, to } => write!(f, "bisection between `{from}` and `{to}`"),
        }
    }
}

impl From<FoundBy> for String {
    fn from(f: FoundBy) -> String {
        f.to_string()
    }
}

impl TryFrom<String> for FoundBy {
    type Error = String;
    fn try_from(s: String) -> Result<FoundBy, String> {
        if s == "sweep" {
            return Ok(FoundBy::Sweep);
        }
        s.strip_prefix("bisection between `")
            .and_then(|r| r.strip_suffix('`'))
            .and_then(|r| r.split_once("` and `"))
            .map(|(a, b)| FoundBy::Bisection {
                from: a.to_string(),
                to: b.to_string(),
            })
            .ok_or_else(|| format!("found_by {s:?} is neither `sweep` nor a bisection"))
    }
}

fn failure(o: &Outcome, r: &Rollout, found_by: FoundBy) -> Failure {
    let tr = r.trace.clone().unwrap_or_default();
    let first = tr.iter().find(|t| t.h > 0.0);
    Failure {
        s: o.s,
        start: o.start,
        safe: o.safe,
        reached_goal: o.reached_goal,
        violation_time: first.map(|t| t.t),
        violation_place: first.map(|t| t.position),
        worst_h: o.worst_h,
        found_by,
        trajectory: tr,
    }
}

/// Two neighbouring starts that the bisection could not separate by a
/// failing start: the trajectory jumps there (a discontinuous policy, or a
/// continuous one steeper than the tolerance resolves).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Jump {
    pub left: Outcome,
    pub right: Outcome,
}

/// What the falsifier found on one piece.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Falsified {
    pub failures: Vec<Failure>,
    pub jumps: Vec<Jump>,
    pub rollouts: usize,
}

/// What a rollout needs: the spec, the simulator, the controller, the piece.
type Ctx<'a> = (&'a Problem, &'a Sim, &'a dyn Controller, &'a Piece);

/// Bisects between `a` and `b` (fractions, b > a; may exceed 1 on a closed
/// piece), keeping the two ends in different classes, until a failing start
/// is found or they are `tol` apart.
fn bisect(
    (p, sim, ctrl, piece): Ctx,
    mut a: Outcome,
    mut b: Outcome,
    tol: f64,
    count: &mut usize,
) -> Result<Result<Jump, (Outcome, Rollout)>, TrainError> {
    while b.s - a.s > tol {
        let m = 0.5 * (a.s + b.s);
        let (mut o, mut r) = run(p, sim, ctrl, piece, &[m])?;
        *count += 1;
        let (o, r) = (o.remove(0), r.remove(0));
        if !o.ok() {
            return Ok(Err((o, r)));
        }
        if o.other_class(&a) {
            b = o;
        } else {
            a = o;
        }
    }
    Ok(Ok(Jump { left: a, right: b }))
}

fn neighbours(piece: &Piece, sweep: &[Outcome]) -> Vec<(Outcome, Outcome)> {
    let mut v: Vec<(Outcome, Outcome)> = sweep
        .windows(2)
        .map(|w| (w[0].clone(), w[1].clone()))
        .collect();
    if piece.closed && sweep.len() > 1 {
        let mut last = sweep[0].clone();
        last.s += 1.0;
        v.push((sweep[sweep.len() - 1].clone(), last));
    }
    v
}

/// Failing starts: those of the sweep, and one found by bisection between
/// every pair of neighbouring successful starts in different classes.
/// `tol` is a fraction of the piece's length.
pub fn falsify(
    p: &Problem,
    sim: &Sim,
    ctrl: &dyn Controller,
    piece: &Piece,
    sweep: &[Outcome],
    tol: f64,
) -> Result<Falsified, TrainError> {
    let mut out = Falsified {
        failures: Vec::new(),
        jumps: Vec::new(),
        rollouts: 0,
    };
    // failing sweep starts: report the worst few in full
    let mut failing: Vec<&Outcome> = sweep.iter().filter(|o| !o.ok()).collect();
    failing.sort_by(|x, y| y.worst_h.total_cmp(&x.worst_h));
    for o in failing.iter().take(3) {
        let (mut os, mut rs) = run(p, sim, ctrl, piece, &[o.s])?;
        out.rollouts += 1;
        out.failures
            .push(failure(&os.remove(0), &rs.remove(0), FoundBy::Sweep));
    }
    for (a, b) in neighbours(piece, sweep) {
        if !(a.ok() && b.ok() && a.other_class(&b)) {
            continue;
        }
        let how = FoundBy::Bisection {
            from: a.class.clone(),
            to: b.class.clone(),
        };
        match bisect((p, sim, ctrl, piece), a, b, tol, &mut out.rollouts)? {
            Err((o, r)) => out.failures.push(failure(&o, &r, how)),
            Ok(j) => out.jumps.push(j),
        }
    }
    Ok(out)
}

/// A mode switch of a mixture policy (the argmax gate at the start state
/// changes), located to `tol`, with both sides rolled out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Switch {
    pub left: Outcome,
    pub right: Outcome,
    pub both_safe: bool,
}

pub fn mode_switches(
    p: &Problem,
    sim: &Sim,
    ctrl: &dyn Controller,
    piece: &Piece,
    sweep: &[Outcome],
    tol: f64,
) -> Result<Vec<Switch>, TrainError> {
    let mut out = Vec::new();
    for (mut a, mut b) in neighbours(piece, sweep) {
        if a.first_mode == b.first_mode {
            continue;
        }
        while b.s - a.s > tol {
            let m = 0.5 * (a.s + b.s);
            let (mut o, _) = run(p, sim, ctrl, piece, &[m])?;
            let o = o.remove(0);
            if o.first_mode == a.first_mode {
                a = o;
            } else {
                b = o;
            }
        }
        out.push(Switch {
            both_safe: a.ok() && b.ok(),
            left: a,
            right: b,
        });
    }
    Ok(out)
}

/// The JSON document of `topocert falsify --json` and of the Python
/// `topocert.falsify`: the spec, the verifier's verdict and critical states,
/// what the policy did (`policy`), and the wall time.
#[derive(Debug, Clone, Serialize)]
pub struct Document<'a, P: Serialize> {
    pub spec: String,
    pub verdict: &'a str,
    pub critical_states: &'a [Pt],
    pub policy: &'a P,
    pub wall_s: f64,
}

/// [`Document`] as a JSON value (keys sorted).
pub fn document(
    spec: &std::path::Path,
    report: &Report,
    policy: &impl Serialize,
    wall_s: f64,
) -> serde_json::Value {
    serde_json::to_value(Document {
        spec: spec.display().to_string(),
        verdict: report.verdict.as_str(),
        critical_states: &report.critical_states,
        policy,
        wall_s,
    })
    .unwrap_or_default()
}
