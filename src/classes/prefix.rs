//! Branch and bound over the chains' side prefixes, for class-disjointness
//! where the classes are too many to enumerate (a forest: 2^n classes for
//! n trees in a row).
//!
//! The outer LP of a class is the side-free rows plus one block of rows
//! per chain (`kernel::rows::outer_rows`), so the LP over the first k
//! chains (in `kernel::walls::chain_order`) with their sides is a subset
//! of every extension's rows: a Farkas ray for it proves every class that
//! extends the prefix infeasible from that start. The search walks the
//! prefixes depth first over a fixed set of sampled starts and closes a
//! prefix as soon as one start refutes it. When every prefix closes, every
//! class is infeasible from some start: class-disjoint, with one
//! `prefix-infeasible` claim per closed prefix. A full class no sampled
//! start refutes ends the search: class-disjointness is not shown there.

use super::{Classes, StartPiece, exact, lp, outer_rows};
use crate::kernel::walls::prefix_chains;
use crate::spec::{Dynamics, Problem};

/// A prefix refuted from a start, with its ray.
#[derive(Debug, Clone, PartialEq)]
pub struct Closed {
    /// Sides of the first chains in the kernel's chain order.
    pub sides: Vec<bool>,
    pub p0: f64,
    pub c0: f64,
    pub ray: Vec<f64>,
}

/// How the search ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Ended {
    /// Every prefix closed: every class is infeasible from some start.
    AllClosed,
    /// A full class (sides in chain order) that no sampled start refutes.
    Open(Vec<bool>),
    /// The program budget ran out.
    Budget,
}

/// What the search found.
#[derive(Debug, Clone)]
pub struct PrefixSearch {
    pub classes: Classes,
    pub closed: Vec<Closed>,
    pub ended: Ended,
    /// The sampled starts (progress, control).
    pub starts: Vec<(f64, f64)>,
    /// Outer LPs solved.
    pub solves: usize,
    /// Where a class stayed open: the cheapest class from each sampled
    /// start ([`optimum`]), for the no-obstruction / Theorem 1 decision.
    pub optima: Vec<Optimum>,
}

/// `coarse` starts evenly along each piece.
pub fn sample_starts(pieces: &[StartPiece], coarse: usize) -> Vec<(f64, f64)> {
    let n = coarse.max(2);
    let mut out = Vec::new();
    for piece in pieces {
        let (lo, hi) = piece.range();
        if hi > lo {
            // the same points as the enumerating sweep's coarse starts
            out.extend((0..n).map(|i| {
                piece.at(if i + 1 == n {
                    hi
                } else {
                    lo + (hi - lo) * i as f64 / (n - 1) as f64
                })
            }));
        } else {
            out.push(piece.at(lo));
        }
    }
    out
}

/// The order in which starts are tried at a node: the one that closed the
/// last node first (neighbouring prefixes tend to fail from the same side),
/// then from both ends of the piece inwards.
fn trial_order(n: usize, hint: Option<usize>) -> Vec<usize> {
    let mut order: Vec<usize> = hint.into_iter().collect();
    let (mut a, mut b) = (0usize, n);
    while a < b {
        for i in [a, b - 1] {
            if !order.contains(&i) {
                order.push(i);
            }
        }
        a += 1;
        b -= 1;
    }
    order
}

/// Searches the prefixes of `cl`'s chains for refutations from the sampled
/// starts of `pieces`, solving at most `budget` outer LPs.
pub fn search(
    p: &Problem,
    d: &Dynamics,
    cl: Classes,
    pieces: &[StartPiece],
    slack: f64,
    coarse: usize,
    budget: usize,
) -> PrefixSearch {
    let m = cl.chains.len();
    let starts = sample_starts(pieces, coarse);
    let by_k: Vec<Vec<Vec<usize>>> = (0..=m)
        .map(|k| prefix_chains(&cl.walls, &cl.chains, k))
        .collect();
    let mut closed = Vec::new();
    let mut solves = 0;
    let mut hint = None;
    // depth first; a node's `false` child first, so the tree is walked in
    // the order of its side vectors
    let mut stack: Vec<Vec<bool>> = vec![vec![]];
    let ended = 'walk: loop {
        let Some(prefix) = stack.pop() else {
            break Ended::AllClosed;
        };
        let k = prefix.len();
        let mut refuted = false;
        for i in trial_order(starts.len(), hint) {
            if solves >= budget {
                break 'walk Ended::Budget;
            }
            let (p0, c0) = starts[i];
            let (rows, bounds) = outer_rows(p, d, p0, &cl.walls, &by_k[k], &prefix, c0, slack);
            solves += 1;
            if let lp::Outcome::Infeasible(y) = lp::solve(&rows, &[], &[])
                && exact::verify_ray(&rows, &y, &bounds).is_ok()
            {
                closed.push(Closed {
                    sides: prefix.clone(),
                    p0,
                    c0,
                    ray: y,
                });
                hint = Some(i);
                refuted = true;
                break;
            }
        }
        if refuted {
            continue;
        }
        if k == m {
            break Ended::Open(prefix);
        }
        for side in [true, false] {
            let mut child = prefix.clone();
            child.push(side);
            stack.push(child);
        }
    };
    PrefixSearch {
        classes: cl,
        closed,
        ended,
        starts,
        solves,
        optima: vec![],
    }
}

/// [`search`], and where a class stayed open, the cheapest class from every
/// sampled start ([`optimum`], `per_start` programs each, the starts in
/// parallel).
#[allow(clippy::too_many_arguments)]
pub fn search_and_optimize(
    p: &Problem,
    d: &Dynamics,
    g: &crate::grid::Grid,
    cl: Classes,
    pieces: &[StartPiece],
    slack: f64,
    coarse: usize,
    budget: usize,
    per_start: usize,
) -> PrefixSearch {
    use rayon::prelude::*;
    let mut s = search(p, d, cl, pieces, slack, coarse, budget);
    if matches!(s.ended, Ended::Open(_)) {
        let cl = &s.classes;
        // in two halves in parallel, each start seeded with its neighbour's
        // cheapest class (neighbours mostly share it)
        let half = s.starts.len().div_ceil(2).max(1);
        let runs: Vec<Vec<Optimum>> = s
            .starts
            .par_chunks(half)
            .map(|chunk| {
                let mut seed: Option<Vec<bool>> = None;
                chunk
                    .iter()
                    .map(|&(p0, c0)| {
                        let o = optimum(p, d, g, cl, p0, c0, slack, per_start, seed.as_deref());
                        if let Some(b) = &o.best {
                            seed = Some(b.0.clone());
                        }
                        o
                    })
                    .collect()
            })
            .collect();
        s.optima = runs.into_iter().flatten().collect();
        s.solves += s.optima.iter().map(|o| o.solves).sum::<usize>();
    }
    s
}

/// The cheapest class from one start, found by branch and bound.
#[derive(Debug, Clone)]
pub struct Optimum {
    pub p0: f64,
    pub c0: f64,
    /// Its sides in the kernel's chain order, and its trajectory (the
    /// inner program's, re-simulated: its cost is an upper bound).
    pub best: Option<(Vec<bool>, super::Trajectory)>,
    /// The search finished within its budget: every prefix was solved to a
    /// full class, found infeasible, or bounded above the best cost found,
    /// so `best` is the cheapest of the classes shown feasible (as the
    /// enumeration's optimum is).
    pub certain: bool,
    /// Full classes whose bound lies below the best cost but whose inner
    /// program found no trajectory (undecided pairs, as the enumeration has).
    pub undecided: usize,
    pub solves: usize,
}

/// A lower bound on the cost of every trajectory from (p0, c0) that passes
/// the first chains on the sides of `prefix`: the inner program's cost
/// minimized over the outer LP of the prefix (which holds every such
/// motion's samples), with a_k = (v_{k+1} - v_k) / dt. `None` when the
/// prefix is infeasible; `Some(-inf)` when the solver gives no answer.
#[allow(clippy::too_many_arguments)]
fn lower_bound(
    p: &Problem,
    d: &Dynamics,
    cl: &Classes,
    chains: &[Vec<usize>],
    prefix: &[bool],
    p0: f64,
    c0: f64,
    slack: f64,
) -> Option<f64> {
    let (mut rows, _) = outer_rows(p, d, p0, &cl.walls, chains, prefix, c0, slack);
    let n = super::steps(d);
    let (vi, ai) = (|k: usize| n + 1 + k, |k: usize| 2 * (n + 1) + k);
    rows.n = 3 * n + 2;
    for k in 0..n {
        rows.eq(vec![(ai(k), d.dt), (vi(k + 1), -1.0), (vi(k), 1.0)], 0.0);
    }
    let nv = 3 * n + 2;
    let (pd, q, constant) = super::cost_terms(d, n);
    match lp::solve(&rows, &pd, &q) {
        lp::Outcome::Solved(x) => {
            let obj: f64 = (0..nv)
                .map(|i| 0.5 * pd[i] * x[i] * x[i] + q[i] * x[i])
                .sum();
            Some(obj + constant)
        }
        lp::Outcome::Infeasible(_) => None,
        lp::Outcome::Unknown(_) => Some(f64::NEG_INFINITY),
    }
}

/// The cheapest class from (p0, c0) by branch and bound over the prefixes
/// in the kernel's chain order: a prefix is dropped when its outer LP is
/// infeasible or its lower bound exceeds the best full class found; the
/// child of the smaller bound is explored first. The full class `seed`
/// (sides in the kernel's chain order: a neighbouring start's cheapest) is
/// tried first, so that its cost prunes from the start. At most `budget`
/// programs.
#[allow(clippy::too_many_arguments)]
pub fn optimum(
    p: &Problem,
    d: &Dynamics,
    g: &crate::grid::Grid,
    cl: &Classes,
    p0: f64,
    c0: f64,
    slack: f64,
    budget: usize,
    seed: Option<&[bool]>,
) -> Optimum {
    use crate::kernel::walls::chain_order;
    let m = cl.chains.len();
    let order = chain_order(&cl.walls, &cl.chains);
    let by_k: Vec<Vec<Vec<usize>>> = (0..=m)
        .map(|k| prefix_chains(&cl.walls, &cl.chains, k))
        .collect();
    let blocked = g.blocked_labels();
    let mut solves = 0;
    let mut best: Option<(Vec<bool>, super::Trajectory)> = None;
    let mut certain = true;
    // undecided leaves and unbounded prefixes, with their bounds: they
    // leave the optimum uncertain if cheaper than the best at the end
    let mut open_bounds: Vec<f64> = Vec::new();
    let ub = |best: &Option<(Vec<bool>, super::Trajectory)>| {
        best.as_ref().map_or(f64::INFINITY, |b| b.1.cost)
    };
    let above = |lb: f64, ub: f64| lb > ub + 1e-6 * ub.abs().max(1.0);
    let inner = |prefix: &[bool]| {
        let mut sides = vec![false; m];
        for (i, &j) in order.iter().enumerate() {
            sides[j] = prefix[i];
        }
        super::prepare(p, d, g, cl, blocked, &sides, p0).and_then(|pr| {
            super::inner_prepared(p, d, cl, &pr, p0, c0).filter(|t| {
                super::sides_hold(d, p0, c0, &t.accel, &cl.walls, &cl.chains, &sides).is_ok()
            })
        })
    };
    if let Some(sd) = seed.filter(|sd| sd.len() == m) {
        solves += 1;
        best = inner(sd).map(|t| (sd.to_vec(), t));
    }
    let Some(root) = lower_bound(p, d, cl, &by_k[0], &[], p0, c0, slack) else {
        return Optimum {
            p0,
            c0,
            best: None,
            certain: true,
            undecided: 0,
            solves: 1,
        };
    };
    solves += 1;
    let mut stack: Vec<(Vec<bool>, f64)> = vec![(vec![], root)];
    while let Some((prefix, lb)) = stack.pop() {
        if above(lb, ub(&best)) {
            continue;
        }
        if solves >= budget {
            certain = false;
            break;
        }
        let k = prefix.len();
        if k == m {
            // the full class: its inner program, in the chains' own order
            if best.as_ref().is_some_and(|b| b.0 == prefix) {
                continue;
            }
            solves += 1;
            match inner(&prefix) {
                Some(t) if t.cost < ub(&best) => best = Some((prefix, t)),
                Some(_) => {}
                None => open_bounds.push(lb),
            }
            continue;
        }
        let mut kids: Vec<(Vec<bool>, f64)> = Vec::new();
        for side in [false, true] {
            let mut child = prefix.clone();
            child.push(side);
            solves += 1;
            if let Some(b) = lower_bound(p, d, cl, &by_k[k + 1], &child, p0, c0, slack) {
                kids.push((child, b.max(lb)));
            }
        }
        // the smaller bound on top of the stack
        kids.sort_by(|a, b| b.1.total_cmp(&a.1));
        stack.extend(kids);
    }
    let final_ub = ub(&best);
    let undecided = open_bounds.iter().filter(|&&b| !above(b, final_ub)).count();
    Optimum {
        p0,
        c0,
        best,
        certain,
        undecided,
        solves,
    }
}
