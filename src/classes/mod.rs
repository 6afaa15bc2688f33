//! Homotopy classes with dynamics: walls, classes, per-(start, class)
//! convex programs, sweeps along X_init, and the class verdicts.
//!
//! Trajectories advance along the progress axis at a fixed rate, so at step k
//! every trajectory from a start with progress p0 sits at progress
//! p_k = p0 + rate k dt. A *wall* is a segment {p_k} x [lo, hi] certainly in
//! X_viol (cut from a column of `Blocked` cells of one hole, re-checked with
//! exact geometry): a feasible trajectory is strictly above or below it, and
//! under a continuous policy that side cannot change along a connected start
//! set. Walls of one hole at consecutive steps are joined by a *spine*, a
//! segment in X_viol from one wall to the next; a trajectory cannot be above
//! one and below the next without crossing it. A *chain* is a run of joined
//! walls, a *class* a side for every chain.

pub mod dag;
pub mod lp;
pub mod prefix;

pub use crate::kernel::exact;
pub use crate::kernel::model::{
    check_trajectory, cost_of, crossing, pc, progress_at, pt, reached_within, simulate,
    slant_slack, steps, time_at,
};
pub use crate::kernel::rows::outer_rows;
pub use crate::kernel::walls::{Wall, sides_hold};

use crate::grid::{Cstr, Grid, Member};
use crate::kernel::rows::Rows;
use crate::spec::{Dynamics, Problem};
use crate::topology::label::Labels;
use lp::Outcome;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The class structure of a problem for starts at progress `p0`.
#[derive(Debug, Clone)]
pub struct Classes {
    pub p0: f64,
    pub steps: usize,
    pub walls: Vec<Wall>,
    /// Per wall: the Blocked component (hole) it was cut from.
    pub holes: Vec<u32>,
    /// Per wall: the obstacle it lies in.
    pub wall_obstacle: Vec<String>,
    /// Indices into `walls`, by increasing step.
    pub chains: Vec<Vec<usize>>,
    /// Human names for each chain's obstacle.
    pub chain_obstacle: Vec<String>,
}

/// A class: for every chain, true = the side of larger control values.
pub type Sides = Vec<bool>;

/// Words for the two sides of an obstacle.
pub fn side_word(p: &Problem, d: &Dynamics, up: bool) -> String {
    let ctrl = &p.axes[1 - d.progress_axis];
    // with (progress, control) right-handed, larger control is on the left
    let left = (d.progress_axis == 0) == up;
    format!(
        "{} ({}{ctrl})",
        if left { "left" } else { "right" },
        if up { "+" } else { "-" }
    )
}

pub fn class_label(p: &Problem, d: &Dynamics, cl: &Classes, sides: &[bool]) -> String {
    if sides.is_empty() {
        return "free".into();
    }
    cl.chain_obstacle
        .iter()
        .zip(sides)
        .map(|(o, s)| format!("{o}: {}", side_word(p, d, *s)))
        .collect::<Vec<_>>()
        .join(", ")
}

struct Cols<'a> {
    g: &'a Grid,
    pa: usize,
}

impl Cols<'_> {
    fn ncols(&self) -> usize {
        if self.pa == 0 { self.g.nx } else { self.g.ny }
    }
    fn nrows(&self) -> usize {
        if self.pa == 0 { self.g.ny } else { self.g.nx }
    }
    fn cstr(&self, col: usize, r: usize) -> Cstr {
        if self.pa == 0 {
            self.g.cstr(col, r)
        } else {
            self.g.cstr(r, col)
        }
    }
    fn goal(&self, col: usize, r: usize) -> Member {
        if self.pa == 0 {
            self.g.goal(col, r)
        } else {
            self.g.goal(r, col)
        }
    }
    /// Global (i, j) of (column, row).
    fn ij(&self, col: usize, r: usize) -> (i64, i64) {
        if self.pa == 0 {
            (col as i64, r as i64)
        } else {
            (r as i64, col as i64)
        }
    }
    fn lo(&self, axis_pc: usize) -> f64 {
        // axis_pc 0: progress, 1: control
        let a = if axis_pc == 0 { self.pa } else { 1 - self.pa };
        self.g.origin[a]
    }
    /// Columns whose closed extent contains progress values in [a, b].
    fn cols_spanning(&self, a: f64, b: f64) -> Option<(usize, usize)> {
        let h = self.g.h;
        let lo = self.lo(0);
        let nc = self.ncols() as f64;
        let (fa, fb) = ((a - lo) / h, (b - lo) / h);
        if fa < -1e-9
            || fb > nc + 1e-9
            || fa.partial_cmp(&fb) == Some(std::cmp::Ordering::Greater)
            || fa.is_nan()
            || fb.is_nan()
        {
            return None;
        }
        // closed columns: a value on a column edge belongs to both neighbours
        let c0 = (fa - 1e-9).floor().clamp(0.0, nc - 1.0);
        let c1 = (fb + 1e-9).floor().clamp(0.0, nc - 1.0);
        Some((c0 as usize, c1 as usize))
    }
    /// Runs (r0, r1) of cells in column `col` satisfying `f`.
    fn runs(&self, col: usize, f: impl Fn(Cstr) -> bool) -> Vec<(usize, usize)> {
        let mut v = Vec::new();
        let mut start = None;
        for r in 0..=self.nrows() {
            let on = r < self.nrows() && f(self.cstr(col, r));
            match (on, start) {
                (true, None) => start = Some(r),
                (false, Some(s)) => {
                    v.push((s, r - 1));
                    start = None;
                }
                _ => {}
            }
        }
        v
    }
    fn row_lo(&self, r: usize) -> f64 {
        self.lo(1) + r as f64 * self.g.h
    }
    fn row_hi(&self, r: usize) -> f64 {
        self.lo(1) + (r + 1) as f64 * self.g.h
    }
}

/// Walls and chains from the grid, each piece re-checked with exact geometry.
pub fn build(p: &Problem, d: &Dynamics, g: &Grid, p0: f64) -> Classes {
    build_until(p, d, g, p0, None)
}

/// [`build`], keeping only the steps that starts at p0 and at progress
/// `behind` both pass within their horizon (the guard of [`reached_within`]):
/// on a slanted piece of X_init (starts from p0 to `behind`), the walls
/// every start reaches, as `check` asks.
pub fn build_until(p: &Problem, d: &Dynamics, g: &Grid, p0: f64, behind: Option<f64>) -> Classes {
    let cols = Cols {
        g,
        pa: d.progress_axis,
    };
    let n = steps(d);
    let blocked: &Labels = g.blocked_labels();
    let mut walls: Vec<Wall> = Vec::new();
    let mut holes: Vec<u32> = Vec::new();
    let mut wall_obstacle: Vec<String> = Vec::new();
    for k in 1..=n {
        let pk = progress_at(d, p0, k);
        if behind.is_some_and(|b| !(reached_within(d, b, pk) && reached_within(d, p0, pk))) {
            continue;
        }
        // a column whose closed extent holds p_k (the lower one on an edge);
        // the wall is re-checked at p_k itself, so either column would do
        let Some((col, _)) = cols.cols_spanning(pk, pk) else {
            continue;
        };
        for (r0, r1) in cols.runs(col, |c| c == Cstr::Blocked) {
            let (i, j) = cols.ij(col, r0);
            let Some(hole) = blocked.component_at(i, j) else {
                continue;
            };
            if blocked.touches_border[hole as usize] {
                continue;
            }
            let (lo, hi) = (cols.row_lo(r0), cols.row_hi(r1));
            if let Some(name) = p.segment_violation(pt(d, pk, lo), pt(d, pk, hi)) {
                walls.push(Wall {
                    step: k,
                    p: pk,
                    lo,
                    hi,
                });
                holes.push(hole);
                wall_obstacle.push(name);
            }
        }
    }
    // chains: join a hole's single wall at step k to its single wall at step k-1
    let mut chains: Vec<Vec<usize>> = Vec::new();
    let mut chain_of: Vec<usize> = vec![usize::MAX; walls.len()];
    for w in 0..walls.len() {
        let (k, hole) = (walls[w].step, holes[w]);
        let same_now = (0..walls.len())
            .filter(|&x| walls[x].step == k && holes[x] == hole)
            .count();
        let prev: Vec<usize> = (0..w)
            .filter(|&x| walls[x].step + 1 == k && holes[x] == hole)
            .collect();
        let mut joined = false;
        if same_now == 1 && prev.len() == 1 {
            let a = &walls[prev[0]];
            let b = &walls[w];
            let (ma, mb) = (a.mid(d), b.mid(d));
            if p.segment_violation(ma, mb).is_some() {
                let c = chain_of[prev[0]];
                chains[c].push(w);
                chain_of[w] = c;
                joined = true;
            }
        }
        if !joined {
            chain_of[w] = chains.len();
            chains.push(vec![w]);
        }
    }
    let chain_obstacle = chains.iter().map(|c| wall_obstacle[c[0]].clone()).collect();
    Classes {
        p0,
        steps: n,
        walls,
        holes,
        wall_obstacle,
        chains,
        chain_obstacle,
    }
}

impl Classes {
    /// The same classes with one chain per hole (the one with the most
    /// walls, the first on a tie), the other chains' walls dropped. Sound
    /// whatever the grid says: fewer walls give coarser classes, each still
    /// constant under a continuous policy (THEOREMS.md, section 6). It pays
    /// when a hole's walls cannot be joined into one chain (two runs of
    /// the hole at one step, e.g. a cup's arms) while the interval graph
    /// shows every path passing the hole on one side: the side vectors that
    /// mix its chains then have no corridor, yet would be counted and solved.
    /// Unchanged when every hole has one chain.
    pub fn one_chain_per_hole(&self) -> Classes {
        let mut keep: Vec<usize> = Vec::new();
        for (i, c) in self.chains.iter().enumerate() {
            let h = self.holes[c[0]];
            match keep
                .iter()
                .position(|&k| self.holes[self.chains[k][0]] == h)
            {
                Some(at) if self.chains[keep[at]].len() < c.len() => keep[at] = i,
                Some(_) => {}
                None => keep.push(i),
            }
        }
        if keep.len() == self.chains.len() {
            return self.clone();
        }
        keep.sort();
        self.keep_chains(&keep)
    }

    /// The same classes without the chains of the holes in `drop` (sound
    /// for the same reason as [`Classes::one_chain_per_hole`]). Unchanged
    /// when no chain lies on them.
    pub fn without_holes(&self, drop: &std::collections::BTreeSet<u32>) -> Classes {
        let keep: Vec<usize> = (0..self.chains.len())
            .filter(|&i| !drop.contains(&self.holes[self.chains[i][0]]))
            .collect();
        if keep.len() == self.chains.len() {
            return self.clone();
        }
        self.keep_chains(&keep)
    }

    /// The chains `keep` (indices, increasing) with their walls.
    fn keep_chains(&self, keep: &[usize]) -> Classes {
        let mut picked: Vec<usize> = Vec::new();
        let mut chains = Vec::new();
        for &k in keep {
            let c = &self.chains[k];
            chains.push((picked.len()..picked.len() + c.len()).collect());
            picked.extend(c.iter().copied());
        }
        let walls: Vec<Wall> = picked.iter().map(|&w| self.walls[w]).collect();
        // walls by step, as `build` makes them
        let mut order: Vec<usize> = (0..walls.len()).collect();
        order.sort_by_key(|&w| walls[w].step);
        let mut at = vec![0; walls.len()];
        for (new, &old) in order.iter().enumerate() {
            at[old] = new;
        }
        let chains: Vec<Vec<usize>> = chains
            .into_iter()
            .map(|c: Vec<usize>| c.into_iter().map(|w| at[w]).collect())
            .collect();
        let old: Vec<usize> = order.iter().map(|&w| picked[w]).collect();
        let wall_obstacle: Vec<String> =
            old.iter().map(|&w| self.wall_obstacle[w].clone()).collect();
        Classes {
            p0: self.p0,
            steps: self.steps,
            chain_obstacle: chains.iter().map(|c| wall_obstacle[c[0]].clone()).collect(),
            walls: old.iter().map(|&w| self.walls[w]).collect(),
            holes: old.iter().map(|&w| self.holes[w]).collect(),
            wall_obstacle,
            chains,
        }
    }
}

/// Every class (side vector), in a fixed order.
pub fn all_classes(cl: &Classes) -> Vec<Sides> {
    let m = cl.chains.len();
    (0..1u64 << m)
        .map(|bits| (0..m).map(|j| bits >> j & 1 == 1).collect())
        .collect()
}

/// A trajectory of the exact zero-order-hold dynamics.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub c0: f64,
    pub accel: Vec<f64>,
    pub cost: f64,
}

/// A piece of the inner corridor: during [ta, tb] of its step, the control
/// value must stay in [lo, hi] (a run of `Free` cells of one column).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Piece {
    ta: f64,
    tb: f64,
    lo: f64,
    hi: f64,
}

/// The inner corridor per step for a class, from `Free` runs, one piece per
/// column the step crosses (merged where the run is the same).
fn corridor(
    d: &Dynamics,
    g: &Grid,
    cl: &Classes,
    sides: &[bool],
    blocked: &Labels,
    p0: f64,
) -> Option<Vec<Vec<Piece>>> {
    let cols = Cols {
        g,
        pa: d.progress_axis,
    };
    let n = cl.steps;
    let mut hole_side: Vec<(u32, bool)> = Vec::new();
    for (chain, up) in cl.chains.iter().zip(sides) {
        let h = cl.holes[chain[0]];
        match hole_side.iter().find(|(x, _)| *x == h) {
            Some((_, s)) if s != up => return None,
            Some(_) => {}
            None => hole_side.push((h, *up)),
        }
    }
    // the Free runs a column offers to this class, and whether a hole of the
    // class fixes the side there
    let column = |col: usize| -> (bool, Vec<(f64, f64)>) {
        let blocked_runs: Vec<(usize, usize, Option<bool>)> = cols
            .runs(col, |c| c == Cstr::Blocked)
            .into_iter()
            .map(|(r0, r1)| {
                let (i, j) = cols.ij(col, r0);
                let side = blocked
                    .component_at(i, j)
                    .and_then(|h| hole_side.iter().find(|(x, _)| *x == h).map(|(_, s)| *s));
                (r0, r1, side)
            })
            .collect();
        let constrained = blocked_runs.iter().any(|b| b.2.is_some());
        let cands = cols
            .runs(col, |c| c == Cstr::Free)
            .into_iter()
            .filter(|&(r0, r1)| {
                blocked_runs.iter().all(|&(b0, b1, side)| match side {
                    Some(true) => r0 > b1,
                    Some(false) => r1 < b0,
                    None => true,
                })
            })
            .map(|(r0, r1)| (cols.row_lo(r0), cols.row_hi(r1)))
            .collect();
        (constrained, cands)
    };
    let widest = |c: &[(f64, f64)]| {
        c.iter()
            .copied()
            .max_by(|x, y| (x.1 - x.0).total_cmp(&(y.1 - y.0)))
    };
    let best = |c: &[(f64, f64)], r: (f64, f64)| {
        let overlap = |x: &(f64, f64)| x.1.min(r.1) - x.0.max(r.0);
        c.iter()
            .copied()
            .filter(|x| overlap(x) > 0.0)
            .max_by(|x, y| overlap(x).total_cmp(&overlap(y)))
    };
    let (first, _) = cols.cols_spanning(progress_at(d, p0, 0), progress_at(d, p0, 0))?;
    let (_, last) = cols.cols_spanning(progress_at(d, p0, n), progress_at(d, p0, n))?;
    let info: Vec<(bool, Vec<(f64, f64)>)> = (first..=last).map(column).collect();
    // constrained columns pick their widest admissible run
    let fixed: Vec<Option<(f64, f64)>> = info
        .iter()
        .map(|(c, cands)| if *c { widest(cands) } else { None })
        .collect();
    let reach = ((d.progress_rate * d.dt / g.h).ceil() as usize).max(1) * 2;
    let mut pick: Vec<Option<(f64, f64)>> = vec![None; info.len()];
    let mut prev: Option<(f64, f64)> = None;
    for (off, (constrained, cands)) in info.iter().enumerate() {
        let choice = if *constrained {
            fixed[off]
        } else {
            // the nearest constrained column within reach sets the side
            let near = (1..=reach).find_map(|dd| {
                fixed
                    .get(off + dd)
                    .copied()
                    .flatten()
                    .or_else(|| off.checked_sub(dd).and_then(|o| fixed[o]))
            });
            match near.or(prev) {
                Some(r) => best(cands, r).or_else(|| widest(cands)),
                None => widest(cands),
            }
        };
        pick[off] = choice;
        if choice.is_some() {
            prev = choice;
        }
    }
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let (pa, pb) = (progress_at(d, p0, k), progress_at(d, p0, k + 1));
        let (c0, c1) = cols.cols_spanning(pa, pb)?;
        let picks: Vec<Option<(f64, f64)>> = (c0..=c1)
            .map(|c| pick.get(c.checked_sub(first)?).copied().flatten())
            .collect();
        let plo = cols.lo(0);
        let mut pieces: Vec<Piece> = Vec::new();
        for (off, pick) in picks.iter().enumerate() {
            let (lo, hi) = (*pick)?;
            let col = c0 + off;
            let (xa, xb) = (plo + col as f64 * g.h, plo + (col + 1) as f64 * g.h);
            let ta = ((xa - pa) / d.progress_rate).clamp(0.0, d.dt);
            let tb = ((xb - pa) / d.progress_rate).clamp(0.0, d.dt);
            match pieces.last_mut() {
                Some(last) if last.lo == lo && last.hi == hi => last.tb = tb,
                _ => pieces.push(Piece { ta, tb, lo, hi }),
            }
        }
        out.push(pieces);
    }
    Some(out)
}

/// The goal interval along the control axis at progress `pn`, from `In` cells.
fn goal_interval(p: &Problem, d: &Dynamics, g: &Grid, pn: f64) -> Option<(f64, f64)> {
    // a goal segment across the control axis at the final progress
    if let crate::geometry::Shape::Segment(a, b) = &p.goal {
        let (pa, ca) = (d.progress_axis, 1 - d.progress_axis);
        if a[pa] == b[pa] && (a[pa] - pn).abs() <= 0.5 * p.tolerance() {
            let gm = 4.0 * p.tolerance();
            return Some((a[ca].min(b[ca]) + gm, a[ca].max(b[ca]) - gm)).filter(|(l, h)| l < h);
        }
    }
    let cols = Cols {
        g,
        pa: d.progress_axis,
    };
    let (c0, c1) = cols.cols_spanning(pn, pn)?;
    let mut best: Option<(f64, f64)> = None;
    for col in c0..=c1 {
        let mut start = None;
        for r in 0..=cols.nrows() {
            let on = r < cols.nrows() && cols.goal(col, r) == Member::In;
            match (on, start) {
                (true, None) => start = Some(r),
                (false, Some(s)) => {
                    let iv = (cols.row_lo(s), cols.row_hi(r - 1));
                    if best.is_none_or(|b| iv.1 - iv.0 > b.1 - b.0) {
                        best = Some(iv);
                    }
                    start = None;
                }
                _ => {}
            }
        }
    }
    best
}

/// What the inner QP of a class needs that does not depend on the start.
#[derive(Debug, Clone)]
pub struct Prepared {
    corridor: Vec<Vec<Piece>>,
    goal: (f64, f64),
}

/// The corridor and goal interval of a class for starts at progress `p0`
/// (None: no inner program).
pub fn prepare(
    p: &Problem,
    d: &Dynamics,
    g: &Grid,
    cl: &Classes,
    blocked: &Labels,
    sides: &[bool],
    p0: f64,
) -> Option<Prepared> {
    let corridor = corridor(d, g, cl, sides, blocked, p0)?;
    let goal = goal_interval(p, d, g, progress_at(d, p0, cl.steps))?;
    Some(Prepared { corridor, goal })
}

/// The inner program of one start and class as rows over
/// (c_0..c_n, v_0..v_n, a_0..a_{n-1}); its first row is c_0 = c0.
fn inner_rows(p: &Problem, d: &Dynamics, cl: &Classes, prep: &Prepared, c0: f64) -> Rows {
    let n = cl.steps;
    let corr = &prep.corridor;
    let (glo, ghi) = prep.goal;
    let (lo, hi) = (d.accel_bounds[0], d.accel_bounds[1]);
    let dt = d.dt;
    let amax = lo.abs().max(hi.abs());
    let ci = |k: usize| k;
    let vi = |k: usize| n + 1 + k;
    let ai = |k: usize| 2 * (n + 1) + k;
    let mut r = Rows::new(3 * n + 2);
    r.eq(vec![(ci(0), 1.0)], c0);
    r.eq(vec![(vi(0), 1.0)], d.initial_velocity);
    for (k, pieces) in corr.iter().enumerate().take(n) {
        r.eq(vec![(vi(k + 1), 1.0), (vi(k), -1.0), (ai(k), -dt)], 0.0);
        r.eq(
            vec![
                (ci(k + 1), 1.0),
                (ci(k), -1.0),
                (vi(k), -dt),
                (ai(k), -0.5 * dt * dt),
            ],
            0.0,
        );
        r.le(vec![(ai(k), 1.0)], hi);
        r.le(vec![(ai(k), -1.0)], -lo);
        // c(tau) = c_k + v_k tau + a_k tau^2 / 2 within each piece, at both ends,
        // shrunk by the most a parabola can bulge over the piece
        // one pair of rows per piece end; a time shared by two pieces gets
        // the tighter of their bounds
        let mut ends: Vec<(f64, f64, f64)> = Vec::with_capacity(pieces.len() + 1);
        for pc in pieces {
            let sigma = pc.tb - pc.ta;
            let bulge = amax * sigma * sigma / 8.0 * (1.0 + 1e-9) + 2.0 * p.tolerance();
            let (lo_b, hi_b) = (pc.lo + bulge, pc.hi - bulge);
            for tau in [pc.ta, pc.tb] {
                match ends.iter_mut().find(|e| e.0 == tau) {
                    Some(e) => {
                        e.1 = e.1.max(lo_b);
                        e.2 = e.2.min(hi_b);
                    }
                    None => ends.push((tau, lo_b, hi_b)),
                }
            }
        }
        for (tau, lo_b, hi_b) in ends {
            let row = vec![(ci(k), 1.0), (vi(k), tau), (ai(k), 0.5 * tau * tau)];
            r.le(row.clone(), hi_b);
            r.le(row.into_iter().map(|(j, v)| (j, -v)).collect(), -lo_b);
        }
    }
    for k in 1..=n {
        if d.velocity_bounds[1].is_finite() {
            r.le(vec![(vi(k), 1.0)], d.velocity_bounds[1]);
        }
        if d.velocity_bounds[0].is_finite() {
            r.le(vec![(vi(k), -1.0)], -d.velocity_bounds[0]);
        }
    }
    let gm = 2.0 * p.tolerance();
    r.le(vec![(ci(n), 1.0)], ghi - gm);
    r.le(vec![(ci(n), -1.0)], -(glo + gm));
    r
}

pub(crate) fn inner_prepared(
    p: &Problem,
    d: &Dynamics,
    cl: &Classes,
    prep: &Prepared,
    p0: f64,
    c0: f64,
) -> Option<Trajectory> {
    let r = inner_rows(p, d, cl, prep, c0);
    let (pd, q, _) = cost_terms(d, cl.steps);
    inner_trajectory(p, d, cl.steps, p0, c0, lp::solve(&r, &pd, &q))
}

/// The inner program's trajectory from its solution: accelerations clamped
/// to their bounds, re-simulated and checked against the spec.
fn inner_trajectory(
    p: &Problem,
    d: &Dynamics,
    n: usize,
    p0: f64,
    c0: f64,
    solved: Outcome,
) -> Option<Trajectory> {
    let (lo, hi) = (d.accel_bounds[0], d.accel_bounds[1]);
    let Outcome::Solved(x) = solved else {
        return None;
    };
    let accel: Vec<f64> = (0..n).map(|k| x[2 * (n + 1) + k].clamp(lo, hi)).collect();
    check_trajectory(p, d, p0, c0, &accel).ok()?;
    let (c, v) = simulate(d, c0, &accel);
    Some(Trajectory {
        c0,
        cost: cost_of(d, &c, &v, &accel),
        accel,
    })
}

impl Shared<'_> {
    /// [`Span::find_inner`] for the classes marked in `which`, in parallel.
    fn find_inner(
        &mut self,
        p: &Problem,
        d: &Dynamics,
        cl: &Classes,
        prep: &[Option<Prepared>],
        which: &[bool],
    ) {
        let (p0, range) = (self.piece.a.0, self.piece.range());
        let count = self.count;
        self.spans
            .par_iter_mut()
            .zip(prep.par_iter())
            .zip(which.par_iter())
            .filter(|(_, w)| **w)
            .for_each(|((span, pr), _)| span.find_inner(p, d, cl, pr.as_ref(), p0, range, count));
    }
}

/// Set-up inner programs of each class, for starts at the classes' own
/// progress, whose programs differ only in c_0's row (a pool per class, so
/// each thread of a sweep takes its own).
struct Pools(Vec<std::sync::Mutex<Pool>>);

/// One class's set-up programs, and the right-hand side they share but for
/// its first entry, c_0's row (made with the first program).
#[derive(Default)]
struct Pool {
    rhs: Option<Vec<f64>>,
    free: Vec<lp::Program>,
}

impl Pools {
    fn new(classes: usize) -> Pools {
        Pools((0..classes).map(|_| Default::default()).collect())
    }

    /// Class `i`'s inner program from start c0, on a set-up program of the
    /// pool when one is free.
    #[allow(clippy::too_many_arguments)]
    fn inner(
        &self,
        i: usize,
        p: &Problem,
        d: &Dynamics,
        cl: &Classes,
        prep: &Prepared,
        p0: f64,
        c0: f64,
    ) -> Option<Trajectory> {
        let pool = &self.0[i];
        let kept = pool
            .lock()
            .ok()
            .and_then(|mut x| Some((x.free.pop()?, x.rhs.clone()?)));
        let (mut program, mut b) = match kept {
            Some(x) => x,
            None => {
                let rows = inner_rows(p, d, cl, prep, c0);
                let (pd, q, _) = cost_terms(d, cl.steps);
                match lp::Program::new(&rows, &pd, &q) {
                    Ok(pr) => {
                        let b = lp::rhs(&rows);
                        if let Ok(mut x) = pool.lock() {
                            x.rhs.get_or_insert_with(|| b.clone());
                        }
                        (pr, b)
                    }
                    Err(why) => {
                        return inner_trajectory(p, d, cl.steps, p0, c0, Outcome::Unknown(why));
                    }
                }
            }
        };
        // the rows' first entry is c_0 = c0 (`inner_rows`)
        b[0] = c0;
        let solved = program.solve_with(b);
        if let Ok(mut x) = pool.lock() {
            x.free.push(program);
        }
        inner_trajectory(p, d, cl.steps, p0, c0, solved)
    }
}

/// The inner programs' cost over (c_0..c_n, v_0..v_n, a_0..a_{n-1}) as
/// 1/2 x^T diag(pd) x + q^T x + constant, which equals
/// [`cost_of`]: dt sum_k (track (c_k - ref)^2 + speed (v_k - vref)^2 +
/// effort a_k^2).
pub(crate) fn cost_terms(d: &Dynamics, n: usize) -> (Vec<f64>, Vec<f64>, f64) {
    let (ci, vi, ai) = (
        |k: usize| k,
        |k: usize| n + 1 + k,
        |k: usize| 2 * (n + 1) + k,
    );
    let (w, dt) = (&d.cost, d.dt);
    let mut pd = vec![0.0; 3 * n + 2];
    let mut q = vec![0.0; 3 * n + 2];
    let mut constant = 0.0;
    for k in 0..n {
        pd[ci(k)] = 2.0 * dt * w.track;
        q[ci(k)] = -2.0 * dt * w.track * d.reference;
        pd[vi(k)] = 2.0 * dt * w.speed;
        q[vi(k)] = -2.0 * dt * w.speed * d.speed_reference;
        pd[ai(k)] = 2.0 * dt * w.effort;
        constant += dt * (w.track * d.reference.powi(2) + w.speed * d.speed_reference.powi(2));
    }
    (pd, q, constant)
}

/// What is known about one (start, class).
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    Feasible(Trajectory),
    Infeasible(Vec<f64>),
    Undecided,
    /// Its inner program was not solved: a certified lower bound on the
    /// cost of every trajectory of the class from this start (the value,
    /// [`prefix::lower_bound`]) lies above the cost of a class feasible
    /// from it, so the class is not this start's optimum, whether it is
    /// feasible or not. Only where every sample has one optimal class
    /// ([`sweep`]).
    Dominated(f64),
}

/// Two costs of one start closer than this times the least of them (or
/// than this, below cost 1) are equal for [`Sample::optimal`]: far above
/// the rounding between two equal costs (4e-13 relative at Bypass's
/// y0 = 0, where the scene's symmetry makes them equal), far below the
/// closest distinct costs of the shipped specs (1.7e-7, bypass-far).
pub const COST_TIE: f64 = 1e-9;

/// One sampled start and its per-class results.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The start's progress (the piece's p0, or on a slanted piece its
    /// progress at c0) and control value.
    pub p0: f64,
    pub c0: f64,
    pub status: Vec<Status>,
}

impl Sample {
    pub fn feasible(&self) -> Vec<usize> {
        (0..self.status.len())
            .filter(|&i| matches!(self.status[i], Status::Feasible(_)))
            .collect()
    }
    /// The class of least cost among the feasible ones. Costs within
    /// [`COST_TIE`] of the least are a tie, which the lowest class index
    /// wins: the solver's own tolerance cannot order them, and on a
    /// symmetric scene (Bypass at y0 = 0) the order of two equal costs
    /// would otherwise be the solver's rounding.
    pub fn optimal(&self) -> Option<usize> {
        let cost = |i: usize| match &self.status[i] {
            Status::Feasible(t) => t.cost,
            _ => f64::INFINITY,
        };
        let feasible = self.feasible();
        let least = feasible
            .iter()
            .map(|&i| cost(i))
            .fold(f64::INFINITY, f64::min);
        feasible
            .into_iter()
            .find(|&i| cost(i) <= least + COST_TIE * least.abs().max(1.0))
    }
    fn signature(&self) -> (Vec<u8>, Option<usize>) {
        let s = self
            .status
            .iter()
            .map(|x| match x {
                Status::Feasible(_) => 0u8,
                Status::Infeasible(_) => 1,
                Status::Undecided => 2,
                // not shown infeasible, and not the optimum: as a feasible
                // class is for the bisection (it looks for changes of the
                // optimum and of what is proven infeasible)
                Status::Dominated(_) => 0,
            })
            .collect();
        (s, self.optimal())
    }
}

/// A straight piece of X_init, (progress, control) at its two ends: across
/// the control axis (both ends at one progress) or slanted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartPiece {
    pub a: (f64, f64),
    pub b: (f64, f64),
}

impl StartPiece {
    /// Across the control axis at progress p0, control in [lo, hi].
    pub fn across(p0: f64, lo: f64, hi: f64) -> StartPiece {
        StartPiece {
            a: (p0, lo),
            b: (p0, hi),
        }
    }
    pub fn is_slanted(&self) -> bool {
        self.a.0 != self.b.0
    }
    /// The progress of the piece's start with control value c0 (the piece
    /// must not run along the progress axis).
    pub fn p0_at(&self, c0: f64) -> f64 {
        if !self.is_slanted() {
            return self.a.0;
        }
        self.a.0 + (c0 - self.a.1) * (self.b.0 - self.a.0) / (self.b.1 - self.a.1)
    }
    /// Is the sweep's parameter the starts' progress rather than their
    /// control value? When the piece spans more progress than control (a
    /// piece along the progress axis has one control value): its samples and
    /// bisection brackets are then spaced along the longer extent.
    pub fn by_progress(&self) -> bool {
        (self.b.0 - self.a.0).abs() > (self.b.1 - self.a.1).abs()
    }
    /// The sweep's parameter of a start: its control value, or its
    /// progress ([`StartPiece::by_progress`]).
    pub fn param(&self, p0: f64, c0: f64) -> f64 {
        if self.by_progress() { p0 } else { c0 }
    }
    /// The start (progress, control) at parameter `u`.
    pub fn at(&self, u: f64) -> (f64, f64) {
        if self.by_progress() {
            let c = self.a.1 + (u - self.a.0) * (self.b.1 - self.a.1) / (self.b.0 - self.a.0);
            (u, c)
        } else {
            (self.p0_at(u), u)
        }
    }
    /// The parameter's range over the piece.
    pub fn range(&self) -> (f64, f64) {
        let (x, y) = if self.by_progress() {
            (self.a.0, self.b.0)
        } else {
            (self.a.1, self.b.1)
        };
        (x.min(y), x.max(y))
    }
}

/// Everything the class analysis found along X_init (one piece, or the
/// straight pieces of a slanted polyline in order).
#[derive(Debug, Clone)]
pub struct Analysis {
    pub classes: Classes,
    /// Are the starts at different progress (a slanted segment or polyline)?
    pub slanted: bool,
    pub sides: Vec<Sides>,
    /// Sorted within each piece by its parameter ([`StartPiece::param`]).
    pub samples: Vec<Sample>,
    /// Starts (progress, control) where the feasible set or the optimal
    /// class changes.
    pub critical: Vec<(f64, f64)>,
    /// Convex programs solved (outer LPs and inner QPs).
    pub solves: usize,
    /// The interval graph's homotopy classes, where the caller computed them.
    pub graph: Option<Box<dag::Summary>>,
}

/// The grid data the per-start programs of a sweep share.
struct Shared<'a> {
    g: &'a Grid,
    blocked: &'a Labels,
    piece: StartPiece,
    slack: f64,
    count: &'a AtomicUsize,
    /// Per class, what its programs over the whole piece showed (empty:
    /// nothing, every start solves its own programs).
    spans: Vec<Span>,
    pools: Pools,
}

/// What a class's programs over a range of starts show, on a piece across
/// the control axis (every start at one progress, so one set of walls and
/// one corridor). Both the outer LP and the inner program are linear in
/// the start's c_0 jointly with the trajectory, so the starts from which
/// each is feasible form an interval: one LP per end finds it, and one
/// Farkas ray per side proves the outer LP infeasible from every start
/// beyond it. The sweep's samples then skip the programs whose outcome the
/// span already shows; a sample's own ray is the range's ray restricted to
/// it ([`ray_at_start`]), verified exactly before it is used, and the
/// spans' ends carry a margin, so a sample near an end solves its programs
/// as before.
#[derive(Debug, Clone, Default)]
struct Span {
    /// The outer LP is feasible from every start in this interval.
    outer: Option<(f64, f64)>,
    /// Ranges (lo, hi) of starts with no feasible outer LP, with a ray of
    /// the range's rows ([`over_range`]) verified exactly.
    rays: Vec<(f64, f64, Vec<f64>)>,
    /// Outside this interval the inner program has no solution (the solver
    /// found its LP infeasible there); `None`: not known.
    inner: Option<(f64, f64)>,
    /// The inner program's LP has no solution from any start of the piece.
    inner_nowhere: bool,
    /// The outer LPs over the range found its ends.
    solved: bool,
    /// `inner` and `inner_nowhere` were looked for ([`Span::find_inner`]).
    ranged: bool,
    /// A certified lower bound on the class's cost from every start of the
    /// piece, from one program in the middle of `outer` (only where the
    /// sweep bounds classes, [`Shortcuts::Bounds`]).
    bound: Option<prefix::Line>,
}

/// What a sweep spares its samples ([`sweep_with`]).
#[doc(hidden)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shortcuts {
    /// Every sample solves every class's programs (the oracle).
    Plain,
    /// Each class's [`Span`] shows some programs' outcome for every sample.
    Spans,
    /// The spans, and a certified lower bound per class over the piece: a
    /// sample leaves a class [`Status::Dominated`] instead of solving its
    /// inner program when the bound lies above a feasible class's cost,
    /// as long as every sample has one optimal class.
    Bounds,
}

/// A start range's version of a start's rows, whose first row is
/// c_0 = c0: that row becomes the two rows c_0 <= hi and -c_0 <= -lo,
/// appended last.
fn over_range(mut r: Rows, lo: f64, hi: f64) -> Rows {
    r.eq.remove(0);
    r.le.push((vec![(0, 1.0)], hi));
    r.le.push((vec![(0, -1.0)], -lo));
    r
}

/// A ray `y` of [`over_range`]'s rows over [lo, hi], as a ray of the rows
/// of one start c0 in [lo, hi]: the row c_0 = c0 takes y_hi - y_lo. A^T y is
/// unchanged, and b^T y changes by (y_hi - y_lo) c0 - (y_hi hi - y_lo lo)
/// <= 0 since y_hi, y_lo >= 0, so the ray still proves infeasibility.
fn ray_at_start(y: &[f64]) -> Vec<f64> {
    let m = y.len();
    let mut out = Vec::with_capacity(m - 1);
    out.push(y[m - 2] - y[m - 1]);
    out.extend_from_slice(&y[..m - 2]);
    out
}

/// The span of one class over the across piece [lo, hi] at progress p0.
#[allow(clippy::too_many_arguments)]
fn span_of(
    p: &Problem,
    d: &Dynamics,
    cl: &Classes,
    sides: &[bool],
    prep: Option<&Prepared>,
    p0: f64,
    (lo, hi): (f64, f64),
    count: &AtomicUsize,
    with_bound: bool,
) -> Span {
    // the ends' margin: far above the solver's tolerance on c_0, far below
    // any bisection step
    let e = 1e-6 * (hi - lo);
    let far = if lo.abs() > hi.abs() { lo } else { hi };
    let outer = |a: f64, b: f64| {
        let (rows, bounds) = outer_rows(p, d, p0, &cl.walls, &cl.chains, sides, far, 0.0);
        (over_range(rows, a, b), bounds)
    };
    // the least and the greatest c_0 of a range's rows (None: no solution)
    let ends = |rows: &Rows| -> Result<(f64, f64), Option<Vec<f64>>> {
        let mut q = vec![0.0; rows.n];
        let mut at = [0.0; 2];
        for (i, sign) in [1.0, -1.0].into_iter().enumerate() {
            q[0] = sign;
            count.fetch_add(1, Ordering::Relaxed);
            match lp::solve(rows, &[], &q) {
                Outcome::Solved(x) => at[i] = x[0],
                Outcome::Infeasible(y) => return Err(Some(y)),
                Outcome::Unknown(_) => return Err(None),
            }
        }
        Ok((at[0], at[1]))
    };
    let mut span = Span::default();
    let (rows, bounds) = outer(lo, hi);
    match ends(&rows) {
        Ok((olo, ohi)) => {
            if ohi - olo > 2.0 * e {
                span.outer = Some((olo + e, ohi - e));
            }
            for (a, b) in [(lo, olo - e), (ohi + e, hi)] {
                if b - a > e {
                    let (rows, bounds) = outer(a, b);
                    count.fetch_add(1, Ordering::Relaxed);
                    if let Outcome::Infeasible(y) = lp::solve(&rows, &[], &[])
                        && exact::verify_ray(&rows, &y, &bounds).is_ok()
                    {
                        span.rays.push((a, b, y));
                    }
                }
            }
        }
        Err(Some(y)) => {
            if exact::verify_ray(&rows, &y, &bounds).is_ok() {
                span.rays.push((lo, hi, y));
            }
            return span;
        }
        Err(None) => return span,
    }
    // the class's cost bound, certified by the dual point and valid from
    // every start of the piece, from a start inside the outer span
    if let Some((a, b)) = span.outer.filter(|_| with_bound) {
        count.fetch_add(1, Ordering::Relaxed);
        span.bound = prefix::lower_bound(p, d, cl, &cl.chains, sides, p0, 0.5 * (a + b), 0.0)
            .and_then(|b| b.line);
    }
    span.solved = true;
    if !with_bound {
        span.find_inner(p, d, cl, prep, p0, (lo, hi), count);
    }
    span
}

impl Span {
    /// Does the span show the inner program with no solution from c0?
    fn inner_fails(&self, c0: f64) -> bool {
        self.inner_nowhere || self.inner.is_some_and(|(a, b)| c0 < a || c0 > b)
    }

    /// Where the class's inner program can succeed ([`inner_range`]), for
    /// a span whose outer LPs were solved, at the classes' own progress
    /// (the starts' corridor is the classes' own, as in [`solve_start`]).
    #[allow(clippy::too_many_arguments)]
    fn find_inner(
        &mut self,
        p: &Problem,
        d: &Dynamics,
        cl: &Classes,
        prep: Option<&Prepared>,
        p0: f64,
        (lo, hi): (f64, f64),
        count: &AtomicUsize,
    ) {
        if self.ranged {
            return;
        }
        self.ranged = true;
        if let Some(pr) = prep.filter(|_| self.solved && p0 == cl.p0) {
            let (range, solves) = inner_range(p, d, cl, pr, (lo, hi));
            count.fetch_add(solves, Ordering::Relaxed);
            match range {
                Some(Some(r)) => self.inner = Some(r),
                Some(None) => self.inner_nowhere = true,
                None => {}
            }
        }
    }
}

/// Where the inner program of a class (prepared at its own progress) can
/// succeed from starts in [lo, hi]: two LPs over the range's rows give the
/// least and the greatest c_0 of its constraints, widened by 1e-6 of the
/// range. `Some(None)`: from no start of the range; `None`: no answer.
/// Also the LPs solved. Nothing rests on it but which inner programs are
/// solved: a start outside the range is left undecided, as a failed inner
/// program leaves it.
fn inner_range(
    p: &Problem,
    d: &Dynamics,
    cl: &Classes,
    pr: &Prepared,
    (lo, hi): (f64, f64),
) -> (Option<Option<(f64, f64)>>, usize) {
    let e = 1e-6 * (hi - lo);
    let rows = over_range(inner_rows(p, d, cl, pr, lo), lo, hi);
    let mut q = vec![0.0; rows.n];
    let mut at = [0.0; 2];
    for (i, sign) in [1.0, -1.0].into_iter().enumerate() {
        q[0] = sign;
        match lp::solve(&rows, &[], &q) {
            Outcome::Solved(x) => at[i] = x[0],
            Outcome::Infeasible(_) => return (Some(None), i + 1),
            Outcome::Unknown(_) => return (None, i + 1),
        }
    }
    (Some(Some((at[0] - e, at[1] + e))), 2)
}

/// The status of class `i` from (p0, c0) that the spans and the outer LP
/// settle without its inner program (`None`: the inner program decides).
/// With `bounded`, only what costs no program: the range's verified ray;
/// the bound and then the outer LP come next ([`solve_start`]).
#[allow(clippy::too_many_arguments)]
fn settled(
    p: &Problem,
    d: &Dynamics,
    cl: &Classes,
    s: &Sides,
    sh: &Shared,
    i: usize,
    (p0, c0): (f64, f64),
    bounded: bool,
) -> Option<Status> {
    let none = Span::default();
    let span = sh.spans.get(i).unwrap_or(&none);
    let inside = |r: Option<(f64, f64)>| r.is_some_and(|(a, b)| a <= c0 && c0 <= b);
    if !inside(span.outer) {
        let (rows, bounds) = outer_rows(p, d, p0, &cl.walls, &cl.chains, s, c0, sh.slack);
        let from_range = span
            .rays
            .iter()
            .find(|r| r.0 <= c0 && c0 <= r.1)
            .map(|r| ray_at_start(&r.2))
            .filter(|y| exact::verify_ray(&rows, y, &bounds).is_ok());
        if let Some(y) = from_range {
            return Some(Status::Infeasible(y));
        }
        if bounded {
            return None;
        }
        // the outer LP is cheap: when it proves a class impossible, skip the QP
        if let Some(y) = outer_ray(sh, &rows, &bounds) {
            return Some(Status::Infeasible(y));
        }
    }
    if span.inner_fails(c0) {
        return Some(Status::Undecided);
    }
    None
}

/// The outer LP's ray, verified exactly, where it is infeasible.
fn outer_ray(sh: &Shared, rows: &Rows, bounds: &[f64]) -> Option<Vec<f64>> {
    sh.count.fetch_add(1, Ordering::Relaxed);
    match lp::solve(rows, &[], &[]) {
        Outcome::Infeasible(y) if exact::verify_ray(rows, &y, bounds).is_ok() => Some(y),
        _ => None,
    }
}

/// Class `i`'s inner program from (p0, c0): feasible when its trajectory
/// holds, else undecided.
#[allow(clippy::too_many_arguments)]
fn inner_status(
    p: &Problem,
    d: &Dynamics,
    cl: &Classes,
    s: &Sides,
    pr: Option<&Prepared>,
    sh: &Shared,
    i: usize,
    (p0, c0): (f64, f64),
) -> Status {
    // a start off the classes' own p0 (a slanted piece): the corridor
    // from its own steps
    let own;
    let pr = if p0 == cl.p0 {
        pr
    } else {
        own = prepare(p, d, sh.g, cl, sh.blocked, s, p0);
        own.as_ref()
    };
    if pr.is_some() {
        sh.count.fetch_add(1, Ordering::Relaxed);
    }
    // a safe trajectory counts for the class only on its side of every wall
    let solved = match pr {
        Some(pr) if p0 == cl.p0 => sh.pools.inner(i, p, d, cl, pr, p0, c0),
        Some(pr) => inner_prepared(p, d, cl, pr, p0, c0),
        None => None,
    };
    match solved.filter(|t| sides_hold(d, p0, c0, &t.accel, &cl.walls, &cl.chains, s).is_ok()) {
        Some(t) => Status::Feasible(t),
        None => Status::Undecided,
    }
}

/// Is `lb` above the cost `ub`, by a margin far above the solver's
/// tolerance (1e-6 relative)? The sweep's bounds and the prefix search
/// prune by it.
pub(crate) fn above(lb: f64, ub: f64) -> bool {
    lb > ub + 1e-6 * ub.abs().max(1.0)
}

/// One start's sample at parameter `u` of the piece, with the classes'
/// bounds where `bounded` ([`Shortcuts::Bounds`]).
fn solve_start(run: &Run, sh: &Shared, u: f64, bounded: bool) -> Sample {
    let (p, d, cl, sides, prep) = (run.p, run.d, run.cl, run.sides, run.prep);
    let at = sh.piece.at(u);
    let (p0, c0) = at;
    let pre: Vec<Option<Status>> = sides
        .par_iter()
        .enumerate()
        .map(|(i, s)| settled(p, d, cl, s, sh, i, at, bounded))
        .collect();
    if !bounded {
        let status = pre
            .into_par_iter()
            .enumerate()
            .map(|(i, x)| {
                x.unwrap_or_else(|| inner_status(p, d, cl, &sides[i], prep[i].as_ref(), sh, i, at))
            })
            .collect();
        return Sample { p0, c0, status };
    }
    // the classes by their bound here, least first: a class whose bound
    // lies above the least cost found is dominated, with no program
    // solved; the others' outer LP (outside their span) and inner program
    // are solved as without bounds, so the start's optimum is the one
    // solving all of them gives
    let bound = |i: usize| {
        sh.spans
            .get(i)
            .and_then(|x| x.bound)
            .map_or(f64::NEG_INFINITY, |l| l.at(c0))
    };
    let mut open: Vec<usize> = (0..sides.len()).filter(|&i| pre[i].is_none()).collect();
    open.sort_by(|&a, &b| bound(a).total_cmp(&bound(b)).then(a.cmp(&b)));
    let mut status = pre;
    let mut least = f64::INFINITY;
    for i in open {
        let lb = bound(i);
        let inside = sh.spans[i].outer.is_some_and(|(a, b)| a <= c0 && c0 <= b);
        let st = if above(lb, least) {
            Status::Dominated(lb)
        } else if let Some(y) = (!inside)
            .then(|| outer_rows(p, d, p0, &cl.walls, &cl.chains, &sides[i], c0, sh.slack))
            .and_then(|(rows, bounds)| outer_ray(sh, &rows, &bounds))
        {
            Status::Infeasible(y)
        } else if sh.spans[i].inner_fails(c0) {
            Status::Undecided
        } else {
            inner_status(p, d, cl, &sides[i], prep[i].as_ref(), sh, i, at)
        };
        if let Status::Feasible(t) = &st {
            least = least.min(t.cost);
        }
        status[i] = Some(st);
    }
    let status = status
        .into_iter()
        .map(|x| x.unwrap_or(Status::Undecided))
        .collect();
    Sample { p0, c0, status }
}

/// Solves every dominated pair of `samples` as a sweep without bounds
/// does (the outer LP, the inner range, the inner program), so that they
/// are what that sweep finds.
fn fill_dominated(run: &Run, sh: &Shared, samples: &mut [Sample]) {
    let (p, d, cl, sides, prep) = (run.p, run.d, run.cl, run.sides, run.prep);
    samples.par_iter_mut().for_each(|s| {
        let at = (s.p0, s.c0);
        for (i, st) in s.status.iter_mut().enumerate() {
            if let Status::Dominated(_) = st {
                *st = settled(p, d, cl, &sides[i], sh, i, at, false).unwrap_or_else(|| {
                    inner_status(p, d, cl, &sides[i], prep[i].as_ref(), sh, i, at)
                });
            }
        }
    });
}

/// Do all samples have the same optimal class?
fn one_optimum(samples: &[Sample]) -> bool {
    samples.windows(2).all(|w| w[0].optimal() == w[1].optimal())
}

/// Sweeps straight start pieces one after the other with the same classes
/// (see [`sweep`]) and joins what they found; `slack` as in [`outer_rows`]
/// (> 0 when X_init is slanted, for every piece).
#[allow(clippy::too_many_arguments)]
pub fn sweep_pieces(
    p: &Problem,
    d: &Dynamics,
    g: &Grid,
    cl: Classes,
    pieces: &[StartPiece],
    slack: f64,
    coarse: usize,
    tol: f64,
) -> Analysis {
    let mut all: Option<Analysis> = None;
    for &piece in pieces {
        let a = sweep(p, d, g, cl.clone(), piece, slack, coarse, tol);
        match &mut all {
            None => all = Some(a),
            Some(x) => {
                x.samples.extend(a.samples);
                x.critical.extend(a.critical);
                x.solves += a.solves;
            }
        }
    }
    all.unwrap_or_else(|| Analysis {
        sides: all_classes(&cl),
        classes: cl,
        slanted: slack > 0.0,
        samples: vec![],
        critical: vec![],
        solves: 0,
        graph: None,
    })
}

/// What the bisection of a sweep works with.
struct Run<'a> {
    p: &'a Problem,
    d: &'a Dynamics,
    cl: &'a Classes,
    sides: &'a [Sides],
    prep: &'a [Option<Prepared>],
    piece: StartPiece,
    tol: f64,
}

impl Run<'_> {
    /// Bisects every bracket of `samples` whose ends differ (brackets in
    /// parallel); a bracket can hide several changes, so this repeats until
    /// every change is within `tol`. The samples come back sorted.
    fn bisect(&self, sh: &Shared, mut samples: Vec<Sample>, bounded: bool) -> Vec<Sample> {
        let u = |s: &Sample| self.piece.param(s.p0, s.c0);
        let start = |c: f64| solve_start(self, sh, c, bounded);
        for _round in 0..8 {
            samples.sort_by(|x, y| u(x).total_cmp(&u(y)));
            let brackets: Vec<(Sample, Sample)> = samples
                .windows(2)
                .filter(|w| u(&w[1]) - u(&w[0]) > self.tol && w[0].signature() != w[1].signature())
                .map(|w| (w[0].clone(), w[1].clone()))
                .collect();
            if brackets.is_empty() {
                break;
            }
            let refined: Vec<Vec<Sample>> = brackets
                .into_par_iter()
                .map(|(mut a, mut b)| {
                    let mut extra = Vec::new();
                    while u(&b) - u(&a) > self.tol {
                        let m = start(0.5 * (u(&a) + u(&b)));
                        if m.signature() == a.signature() {
                            a = m.clone();
                        } else {
                            b = m.clone();
                        }
                        extra.push(m);
                    }
                    extra
                })
                .collect();
            for extra in refined {
                samples.extend(extra);
            }
        }
        samples.sort_by(|x, y| u(x).total_cmp(&u(y)));
        samples
    }
}

/// Sweeps a straight start piece along its parameter (control values, or
/// progress on a piece along the progress axis): a
/// coarse sweep, then bisection wherever the outcome changes, down to `tol`.
/// On a piece across the control axis, each class's [`Span`] first spares
/// the samples the programs whose outcome it shows, and each class's
/// certified cost bound spares them the inner programs of classes that
/// cannot be their optimum ([`Status::Dominated`]) while every sample has
/// the same optimal class. Where the optimum changes, the sweep is the one
/// without bounds: the coarse samples' dominated pairs are solved and the
/// bisection starts again from them, so every cost of a class switch's
/// report is an inner program's.
#[allow(clippy::too_many_arguments)]
pub fn sweep(
    p: &Problem,
    d: &Dynamics,
    g: &Grid,
    cl: Classes,
    piece: StartPiece,
    slack: f64,
    coarse: usize,
    tol: f64,
) -> Analysis {
    sweep_with(p, d, g, cl, piece, slack, coarse, tol, Shortcuts::Bounds)
}

/// [`sweep`] with the `shortcuts` given: [`Shortcuts::Plain`] is the
/// oracle the spans are tested against, [`Shortcuts::Spans`] the one the
/// bounds are.
#[doc(hidden)]
#[allow(clippy::too_many_arguments)]
pub fn sweep_with(
    p: &Problem,
    d: &Dynamics,
    g: &Grid,
    cl: Classes,
    piece: StartPiece,
    slack: f64,
    coarse: usize,
    tol: f64,
    shortcuts: Shortcuts,
) -> Analysis {
    let (lo, hi) = piece.range();
    let u = |s: &Sample| piece.param(s.p0, s.c0);
    let sides = all_classes(&cl);
    let blocked = g.blocked_labels();
    let count = AtomicUsize::new(0);
    let prep: Vec<Option<Prepared>> = sides
        .iter()
        .map(|s| prepare(p, d, g, &cl, blocked, s, cl.p0))
        .collect();
    let across = slack == 0.0 && !piece.is_slanted() && !piece.by_progress();
    let use_spans = shortcuts != Shortcuts::Plain && across && hi > lo;
    // with two classes a bound spares at most one program per start, and
    // costs two (the bounds) plus the inner ranges found late: not worth it
    let bounded = use_spans && shortcuts == Shortcuts::Bounds && sides.len() > 2;
    let spans = if use_spans {
        sides
            .par_iter()
            .zip(prep.par_iter())
            .map(|(s, pr)| {
                span_of(
                    p,
                    d,
                    &cl,
                    s,
                    pr.as_ref(),
                    piece.a.0,
                    (lo, hi),
                    &count,
                    bounded,
                )
            })
            .collect()
    } else {
        Vec::new()
    };
    let mut sh = Shared {
        g,
        blocked,
        piece,
        slack,
        count: &count,
        spans,
        pools: Pools::new(sides.len()),
    };
    let n = coarse.max(2);
    let starts: Vec<f64> = if hi > lo {
        (0..n)
            .map(|i| {
                if i + 1 == n {
                    hi
                } else {
                    lo + (hi - lo) * i as f64 / (n - 1) as f64
                }
            })
            .collect()
    } else {
        vec![lo]
    };
    let run = Run {
        p,
        d,
        cl: &cl,
        sides: &sides,
        prep: &prep,
        piece,
        tol,
    };
    let mut coarse: Vec<Sample> = Vec::with_capacity(starts.len());
    if bounded {
        // the first start alone: where the inner program of each class
        // that failed there can succeed, before the other starts try it
        let first = solve_start(&run, &sh, starts[0], true);
        let failed: Vec<bool> = first
            .status
            .iter()
            .map(|x| matches!(x, Status::Undecided))
            .collect();
        sh.find_inner(p, d, &cl, &prep, &failed);
        coarse.push(first);
    }
    let rest = &starts[coarse.len()..];
    coarse.extend(
        rest.par_iter()
            .map(|&c| solve_start(&run, &sh, c, bounded))
            .collect::<Vec<_>>(),
    );
    let kept = bounded && one_optimum(&coarse);
    let mut samples = if kept {
        run.bisect(&sh, coarse.clone(), true)
    } else {
        Vec::new()
    };
    if !(kept && one_optimum(&samples)) {
        // the optimum changes: the sweep without bounds, from the coarse
        // samples with their dominated pairs solved and the spans' inner
        // ranges found
        if bounded {
            sh.find_inner(p, d, &cl, &prep, &vec![true; sides.len()]);
        }
        let mut full = coarse;
        fill_dominated(&run, &sh, &mut full);
        samples = run.bisect(&sh, full, false);
    }
    let mut critical = Vec::new();
    for w in samples.windows(2) {
        if w[0].signature() != w[1].signature() {
            critical.push(piece.at(0.5 * (u(&w[0]) + u(&w[1]))));
        }
    }
    let solves = count.load(Ordering::Relaxed);
    Analysis {
        classes: cl,
        slanted: slack > 0.0,
        sides,
        samples,
        critical,
        solves,
        graph: None,
    }
}

/// The least number of classes whose feasible sets cover every sample with a
/// feasible class (exhaustive over subsets; at most 64 classes, small in practice).
pub fn min_cover(a: &Analysis) -> Option<usize> {
    let m = a.sides.len();
    let sets: Vec<u64> = a
        .samples
        .iter()
        .map(|s| s.feasible().iter().fold(0u64, |acc, &i| acc | 1 << i))
        .collect();
    if sets.contains(&0) {
        return None;
    }
    if m > 16 {
        // greedy bound for many classes
        let mut left: Vec<u64> = sets.clone();
        let mut used = 0;
        while !left.is_empty() {
            let best = (0..m).max_by_key(|&i| left.iter().filter(|s| *s >> i & 1 == 1).count())?;
            left.retain(|s| s >> best & 1 == 0);
            used += 1;
        }
        return Some(used);
    }
    (1..=m).find(|&k| {
        (0u64..1 << m)
            .filter(|x| x.count_ones() as usize == k)
            .any(|pick| sets.iter().all(|s| s & pick != 0))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dyn_(v0: f64) -> Dynamics {
        Dynamics {
            progress_axis: 0,
            progress_rate: 1.0,
            initial_velocity: v0,
            velocity_bounds: [f64::NEG_INFINITY, f64::INFINITY],
            accel_bounds: [-1.0, 1.0],
            dt: 0.1,
            horizon: 1.0,
            reference: 0.0,
            speed_reference: 0.0,
            cost: crate::spec::Cost {
                track: 1.0,
                speed: 0.0,
                effort: 0.1,
            },
        }
    }

    #[test]
    fn simulate_matches_closed_form() {
        let d = dyn_(0.5);
        let (c, v) = simulate(&d, 1.0, &[1.0; 10]);
        // c(1) = 1 + 0.5 + 0.5
        assert!((c[10] - 2.0).abs() < 1e-12);
        assert!((v[10] - 1.5).abs() < 1e-12);
    }
}
