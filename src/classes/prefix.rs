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
    }
}
