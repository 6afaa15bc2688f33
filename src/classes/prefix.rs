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
//!
//! Then each start's cheapest class is found by branch and bound over the
//! same prefixes, pruned by lower bounds that the programs' dual points
//! certify ([`lp::dual_bound`]): a bound from one start is a bound, as a
//! function of c_0, from every start of the same across piece, so the
//! starts after the first prune most prefixes without solving them.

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

/// How many starts' witnesses extend the prefix `c`.
fn backing(witness: &[Option<Vec<bool>>], c: &[bool]) -> usize {
    witness
        .iter()
        .filter(|w| w.as_ref().is_some_and(|w| w.starts_with(c)))
        .count()
}

/// Searches the prefixes of `cl`'s chains for refutations from the sampled
/// starts of `pieces`, solving at most `budget` outer LPs. Once it has
/// solved `after` LPs, it asks `witnesses` for each start's witness:
/// `witness[i]`, where given, is a full class (sides in the kernel's chain
/// order) with a checked trajectory from start i. No ray can refute a
/// prefix of it from there, so that start's LP is not solved for its
/// prefixes, and the walk goes first where most witnesses go. A prefix is
/// closed exactly when some start refutes it, so a search that closes every
/// prefix closes the same ones with witnesses or without.
#[allow(clippy::too_many_arguments)]
pub fn search(
    p: &Problem,
    d: &Dynamics,
    cl: Classes,
    pieces: &[StartPiece],
    slack: f64,
    coarse: usize,
    budget: usize,
    after: usize,
    witnesses: impl FnOnce(&Classes) -> Vec<Option<Vec<bool>>>,
) -> PrefixSearch {
    let mut witnesses = Some(witnesses);
    let mut witness: Vec<Option<Vec<bool>>> = Vec::new();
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
        if solves >= after
            && let Some(make) = witnesses.take()
        {
            witness = make(&cl);
            // what is left to walk: the prefixes most witnesses extend
            // first (on top; a stable sort keeps the order otherwise)
            stack.push(prefix.clone());
            stack.sort_by_key(|c| backing(&witness, c));
            let Some(top) = stack.pop() else {
                break Ended::AllClosed;
            };
            if top != prefix {
                stack.push(top);
                continue;
            }
        }
        for i in trial_order(starts.len(), hint) {
            if witness
                .get(i)
                .is_some_and(|w| w.as_ref().is_some_and(|w| w.starts_with(&prefix)))
            {
                continue;
            }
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
        // the child more witnesses extend on top (the search then reaches
        // the witnesses' class first), else the `false` child, so that
        // without witnesses the tree is walked in the order of its side
        // vectors
        let kids = [true, false].map(|side| {
            let mut child = prefix.clone();
            child.push(side);
            child
        });
        if backing(&witness, &kids[0]) > backing(&witness, &kids[1]) {
            stack.extend(kids.into_iter().rev());
        } else {
            stack.extend(kids);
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

/// Each sampled start's [`First`] class (one to three programs), then
/// [`search`] with those as witnesses (a start's LP is not solved for a
/// prefix of its witness, and the search goes first where most witnesses
/// go), and where a class stayed open, the cheapest class from every
/// sampled start ([`optimum_from`], `per_start` programs each). First
/// classes and optima run in two halves of the starts in parallel, each
/// half in order with one [`Memo`] and each start seeded with its
/// neighbour's class, so the result does not depend on the threads.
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
    let starts = sample_starts(pieces, coarse);
    // each start's first class, in two halves in parallel, each start
    // seeded with its neighbour's (neighbours mostly share it); made once
    // the search has solved three LPs per start, so that a search that
    // closes every prefix near the root pays nothing for them
    let firsts_of = |cl: &Classes| -> Vec<First> {
        in_halves(
            &starts,
            || None::<Vec<bool>>,
            |seed, &(p0, c0)| {
                let f = first_class(p, d, g, cl, p0, c0, slack, seed.as_deref());
                if let Some(b) = &f.best {
                    *seed = Some(b.0.clone());
                }
                f
            },
        )
    };
    let mut made: Option<Vec<First>> = None;
    let mut s = search(
        p,
        d,
        cl,
        pieces,
        slack,
        coarse,
        budget,
        3 * starts.len(),
        |cl: &Classes| {
            let firsts = firsts_of(cl);
            let witness = firsts
                .iter()
                .map(|f| f.best.as_ref().map(|b| b.0.clone()))
                .collect();
            made = Some(firsts);
            witness
        },
    );
    if let Ended::Open(_) = s.ended {
        // the optima count their first classes' programs
        let firsts = match made {
            Some(f) => f,
            None => firsts_of(&s.classes),
        };
        let cl = &s.classes;
        let order = crate::kernel::walls::chain_order(&cl.walls, &cl.chains);
        // in the same halves, each start given its neighbour's cheapest
        // class too, where that differs from its first and is cheaper
        let jobs: Vec<((f64, f64), First)> = starts.iter().copied().zip(firsts).collect();
        s.optima = in_halves(
            &jobs,
            || (None::<Vec<bool>>, Memo::for_pieces(pieces, slack)),
            |(seed, memo), ((p0, c0), f)| {
                let mut f = f.clone();
                if let Some(sd) = seed
                    .as_ref()
                    .filter(|sd| f.root.is_some() && f.best.as_ref().is_none_or(|b| &b.0 != *sd))
                {
                    f.solves += 1;
                    if let Some(t) = inner_class(p, d, g, cl, &order, sd, *p0, *c0)
                        && f.best.as_ref().is_none_or(|b| t.cost < b.1.cost)
                    {
                        f.best = Some((sd.clone(), t));
                    }
                }
                let o = optimum_from(p, d, g, cl, *p0, *c0, slack, per_start, f, memo);
                if let Some(b) = &o.best {
                    *seed = Some(b.0.clone());
                }
                o
            },
        );
        s.solves += s.optima.iter().map(|o| o.solves).sum::<usize>();
    } else {
        s.solves += made.iter().flatten().map(|f| f.solves).sum::<usize>();
    }
    s
}

/// `f` over `items` in two halves in parallel, each half in order with its
/// own state (`state` makes it), so that the results do not depend on the
/// threads.
fn in_halves<T: Sync, S, R: Send>(
    items: &[T],
    state: impl Fn() -> S + Sync,
    f: impl Fn(&mut S, &T) -> R + Sync,
) -> Vec<R> {
    use rayon::prelude::*;
    let half = items.len().div_ceil(2).max(1);
    items
        .par_chunks(half)
        .map(|chunk| {
            let mut st = state();
            chunk.iter().map(|x| f(&mut st, x)).collect::<Vec<_>>()
        })
        .collect::<Vec<_>>()
        .into_iter()
        .flatten()
        .collect()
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

/// A lower bound on a prefix's cost from every start at one progress:
/// value + slope t + curvature t^2 / 2 at c_0 = c0 + t.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Line {
    c0: f64,
    value: f64,
    slope: f64,
    curvature: f64,
}

impl Line {
    pub(crate) fn at(&self, c0: f64) -> f64 {
        let t = c0 - self.c0;
        self.value + self.slope * t + 0.5 * self.curvature * t * t
    }
}

/// A prefix's lower bound from one start.
#[derive(Debug, Clone)]
pub(crate) struct Bound {
    /// Below the cost of every trajectory of the prefix from the start.
    value: f64,
    /// Positions c_0..c_N of the program's minimizer (empty: no answer).
    xs: Vec<f64>,
    /// The bound as a function of the start's c_0, valid for every start
    /// at the same progress: (c0, value there, slope, curvature). Only for
    /// starts on an across piece (no slack).
    pub(crate) line: Option<Line>,
}

/// What the branch and bound from one start leaves for the next starts on
/// the same across piece: each prefix's certified lower bounds as
/// functions of c_0 ([`Line`]), and where each full class's inner program
/// can succeed. One per half of the starts, filled in the starts' order,
/// so that nothing depends on the threads.
#[derive(Debug, Default)]
pub struct Memo {
    /// The across piece (p0, lo, hi) the starts lie on; `None`: nothing is
    /// kept (slanted pieces: their starts' rows differ in more than c_0).
    piece: Option<(f64, f64, f64)>,
    lines: std::collections::HashMap<Vec<bool>, Vec<Line>>,
    /// Per full class: `Some(None)` its inner program succeeds from no
    /// start of the piece; `Some(Some(range))` only within the range;
    /// `None`: not known.
    inner: std::collections::HashMap<Vec<bool>, Option<Option<(f64, f64)>>>,
}

impl Memo {
    /// A memo for starts on `pieces` (one across piece, or nothing kept).
    pub fn for_pieces(pieces: &[StartPiece], slack: f64) -> Memo {
        let piece = match pieces {
            [one] if !one.is_slanted() && slack == 0.0 => {
                let (lo, hi) = one.range();
                Some((one.a.0, lo, hi))
            }
            _ => None,
        };
        Memo {
            piece,
            ..Memo::default()
        }
    }

    fn keeps(&self, p0: f64) -> bool {
        self.piece.is_some_and(|pc| pc.0 == p0)
    }

    /// Does the memo show the inner program of the full class `prefix`
    /// (prepared at progress `own`) failing from (p0, c0)?
    fn fails(&self, prefix: &[bool], p0: f64, c0: f64, own: f64) -> bool {
        if !(self.keeps(p0) && p0 == own) {
            return false;
        }
        match self.inner.get(prefix) {
            Some(Some(None)) => true,
            Some(Some(Some((a, b)))) => c0 < *a || c0 > *b,
            _ => false,
        }
    }

    /// The best bound the kept lines give `prefix` at (p0, c0).
    fn bound(&self, prefix: &[bool], p0: f64, c0: f64) -> f64 {
        if !self.keeps(p0) {
            return f64::NEG_INFINITY;
        }
        self.lines.get(prefix).map_or(f64::NEG_INFINITY, |ls| {
            ls.iter()
                .map(|l| l.at(c0))
                .fold(f64::NEG_INFINITY, f64::max)
        })
    }
}

/// A lower bound on the cost of every trajectory from (p0, c0) that passes
/// the first chains on the sides of `prefix`: the inner program's cost
/// minimized over the outer LP of the prefix (which holds every such
/// motion's samples), with a_k = (v_{k+1} - v_k) / dt, certified by the
/// program's dual point ([`lp::dual_bound`], over the box the rows imply:
/// the space's control bounds, the velocity bounds or what the
/// accelerations allow, the acceleration bounds). `None` when the prefix
/// is infeasible; a value of -inf when the solver gives no answer.
#[allow(clippy::too_many_arguments)]
pub(crate) fn lower_bound(
    p: &Problem,
    d: &Dynamics,
    cl: &Classes,
    chains: &[Vec<usize>],
    prefix: &[bool],
    p0: f64,
    c0: f64,
    slack: f64,
) -> Option<Bound> {
    let (mut rows, _) = outer_rows(p, d, p0, &cl.walls, chains, prefix, c0, slack);
    let n = super::steps(d);
    let (vi, ai) = (|k: usize| n + 1 + k, |k: usize| 2 * (n + 1) + k);
    rows.n = 3 * n + 2;
    for k in 0..n {
        rows.eq(vec![(ai(k), d.dt), (vi(k + 1), -1.0), (vi(k), 1.0)], 0.0);
    }
    let (pd, q, constant) = super::cost_terms(d, n);
    let none = Bound {
        value: f64::NEG_INFINITY,
        xs: vec![],
        line: None,
    };
    let (x, z) = match lp::solve_with_dual(&rows, &pd, &q) {
        (lp::Outcome::Solved(x), Some(z)) => (x, z),
        (lp::Outcome::Infeasible(_), _) => return None,
        _ => return Some(none),
    };
    let boxes = bound_box(p, d, n, c0, slack);
    let xs = x[..=n].to_vec();
    if slack > 0.0 {
        // c_0 within the slack: no row fixes it, the bound is this start's
        return Some(match lp::dual_value(&rows, &pd, &q, &z, &boxes) {
            Some(v) => Bound {
                value: v + constant,
                xs,
                line: None,
            },
            None => none,
        });
    }
    // the row c_0 = c0 is the first (no slack: `outer_rows`)
    Some(match lp::dual_bound(&rows, &pd, &q, &z, &boxes, (0, 0)) {
        Some((v, slope, curvature)) => Bound {
            value: v + constant,
            xs,
            line: Some(Line {
                c0,
                value: v + constant,
                slope,
                curvature,
            }),
        },
        None => none,
    })
}

/// A box holding every point of [`lower_bound`]'s rows: c_0 within the
/// start's slack, c_k within the space's control bounds, v_0 the initial
/// velocity, v_k within the velocity bounds and k steps of the largest
/// acceleration, a_k within the acceleration bounds (each widened by 1e-9
/// for the rows' outward rounding).
fn bound_box(p: &Problem, d: &Dynamics, n: usize, c0: f64, slack: f64) -> Vec<(f64, f64)> {
    let ca = 1 - d.progress_axis;
    let (blo, bhi) = (p.bounds.lo[ca], p.bounds.hi[ca]);
    let wide = |x: f64| 1e-9 * (x.abs() + 1.0);
    let (lo, hi) = (d.accel_bounds[0], d.accel_bounds[1]);
    let amax = lo.abs().max(hi.abs());
    let v0 = d.initial_velocity;
    let mut b = Vec::with_capacity(3 * n + 2);
    b.push((c0 - slack, c0 + slack));
    b.extend((1..=n).map(|_| (blo - wide(blo), bhi + wide(bhi))));
    b.push((v0, v0));
    b.extend((1..=n).map(|k| {
        let reach = k as f64 * amax * d.dt;
        let reach = reach + wide(reach) + wide(v0);
        let vlo = (v0 - reach).max(d.velocity_bounds[0] - wide(d.velocity_bounds[0]));
        let vhi = (v0 + reach).min(d.velocity_bounds[1] + wide(d.velocity_bounds[1]));
        (vlo, vhi)
    }));
    b.extend((0..n).map(|_| (lo - wide(lo), hi + wide(hi))));
    b
}

/// A full class's sides by chain index, from its sides in the kernel's
/// chain order `order` (`None` when the lengths differ).
pub fn by_chain(order: &[usize], in_order: &[bool]) -> Option<Vec<bool>> {
    if in_order.len() != order.len() {
        return None;
    }
    let mut sides = vec![false; order.len()];
    for (&j, &side) in order.iter().zip(in_order) {
        *sides.get_mut(j)? = side;
    }
    Some(sides)
}

/// The inner program of the class `sides` (by chain index), prepared as
/// `pr`, from (p0, c0), its trajectory checked against the class's walls.
#[allow(clippy::too_many_arguments)]
fn inner_of(
    p: &Problem,
    d: &Dynamics,
    cl: &Classes,
    pr: &super::Prepared,
    sides: &[bool],
    p0: f64,
    c0: f64,
) -> Option<super::Trajectory> {
    super::inner_prepared(p, d, cl, pr, p0, c0)
        .filter(|t| super::sides_hold(d, p0, c0, &t.accel, &cl.walls, &cl.chains, sides).is_ok())
}

/// The inner program of the full class `prefix` (sides in the kernel's
/// chain order `order`) from (p0, c0), its trajectory checked against the
/// class's walls.
#[allow(clippy::too_many_arguments)]
fn inner_class(
    p: &Problem,
    d: &Dynamics,
    g: &crate::grid::Grid,
    cl: &Classes,
    order: &[usize],
    prefix: &[bool],
    p0: f64,
    c0: f64,
) -> Option<super::Trajectory> {
    let sides = by_chain(order, prefix)?;
    let pr = super::prepare(p, d, g, cl, g.blocked_labels(), &sides, p0)?;
    inner_of(p, d, cl, &pr, &sides, p0, c0)
}

/// The full class `prefix`'s inner program from (p0, c0), and the programs
/// solved: none where the memo shows it cannot succeed from c0. Its first
/// failure on the memo's piece finds, with two LPs, where it can.
#[allow(clippy::too_many_arguments)]
fn leaf(
    p: &Problem,
    d: &Dynamics,
    g: &crate::grid::Grid,
    cl: &Classes,
    order: &[usize],
    prefix: &[bool],
    p0: f64,
    c0: f64,
    memo: &mut Memo,
) -> (Option<super::Trajectory>, usize) {
    if memo.fails(prefix, p0, c0, cl.p0) {
        return (None, 0);
    }
    let Some(sides) = by_chain(order, prefix) else {
        return (None, 0);
    };
    // prepared once, for the inner program and, at its first failure on
    // the memo's piece, for the range where it can succeed
    let pr = super::prepare(p, d, g, cl, g.blocked_labels(), &sides, p0);
    let t = pr
        .as_ref()
        .and_then(|pr| inner_of(p, d, cl, pr, &sides, p0, c0));
    let mut solves = 1;
    if t.is_none()
        && memo.keeps(p0)
        && p0 == cl.p0
        && !memo.inner.contains_key(prefix)
        && let Some((_, lo, hi)) = memo.piece
    {
        let known = match &pr {
            None => Some(None),
            Some(pr) => {
                let (range, n) = super::inner_range(p, d, cl, pr, (lo, hi));
                solves += n;
                range
            }
        };
        memo.inner.insert(prefix.to_vec(), known);
    }
    (t, solves)
}

/// A start's first feasible class, found with one to three programs: the
/// class `seed` (a neighbouring start's), else the class of the motion that
/// ignores every obstacle (the root's bound: its minimizer's side of each
/// chain's first wall).
#[derive(Debug, Clone)]
pub struct First {
    /// The root's bound: `None` when no motion from the start reaches the
    /// goal at all (its outer LP is infeasible), -inf when not solved.
    pub root: Option<f64>,
    /// The class (sides in the kernel's chain order) and its trajectory.
    pub best: Option<(Vec<bool>, super::Trajectory)>,
    pub solves: usize,
}

/// [`First`] from (p0, c0).
#[allow(clippy::too_many_arguments)]
pub fn first_class(
    p: &Problem,
    d: &Dynamics,
    g: &crate::grid::Grid,
    cl: &Classes,
    p0: f64,
    c0: f64,
    slack: f64,
    seed: Option<&[bool]>,
) -> First {
    use crate::kernel::walls::chain_order;
    let m = cl.chains.len();
    let order = chain_order(&cl.walls, &cl.chains);
    let mut solves = 0;
    if let Some(sd) = seed.filter(|sd| sd.len() == m) {
        solves += 1;
        if let Some(t) = inner_class(p, d, g, cl, &order, sd, p0, c0) {
            return First {
                root: Some(f64::NEG_INFINITY),
                best: Some((sd.to_vec(), t)),
                solves,
            };
        }
    }
    solves += 1;
    let Some(Bound {
        value: root, xs, ..
    }) = lower_bound(p, d, cl, &[], &[], p0, c0, slack)
    else {
        return First {
            root: None,
            best: None,
            solves,
        };
    };
    let guess: Option<Vec<bool>> = order
        .iter()
        .map(|&j| {
            let w = cl.walls.get(*cl.chains[j].first()?)?;
            let (k, _) = super::crossing(d, p0, w)?;
            Some(*xs.get(k)? > 0.5 * (w.lo + w.hi))
        })
        .collect();
    let best = guess
        .filter(|x| Some(x.as_slice()) != seed)
        .and_then(|sides| {
            solves += 1;
            inner_class(p, d, g, cl, &order, &sides, p0, c0).map(|t| (sides, t))
        });
    First {
        root: Some(root),
        best,
        solves,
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
    let first = first_class(p, d, g, cl, p0, c0, slack, seed);
    optimum_from(
        p,
        d,
        g,
        cl,
        p0,
        c0,
        slack,
        budget,
        first,
        &mut Memo::default(),
    )
}

/// [`optimum`] from a start's [`First`] class, with what earlier starts on
/// the same piece left in `memo`: a prefix whose kept certified bound at c0
/// lies above the best cost is dropped without a program, and a class's
/// inner program is not solved where its kept range shows it fails.
#[allow(clippy::too_many_arguments)]
pub fn optimum_from(
    p: &Problem,
    d: &Dynamics,
    g: &crate::grid::Grid,
    cl: &Classes,
    p0: f64,
    c0: f64,
    slack: f64,
    budget: usize,
    first: First,
    memo: &mut Memo,
) -> Optimum {
    use crate::kernel::walls::chain_order;
    let m = cl.chains.len();
    let order = chain_order(&cl.walls, &cl.chains);
    let by_k: Vec<Vec<Vec<usize>>> = (0..=m)
        .map(|k| prefix_chains(&cl.walls, &cl.chains, k))
        .collect();
    let mut solves = first.solves;
    let Some(root) = first.root else {
        return Optimum {
            p0,
            c0,
            best: None,
            certain: true,
            undecided: 0,
            solves,
        };
    };
    let mut best = first.best;
    let mut certain = true;
    // undecided leaves and unbounded prefixes, with their bounds: they
    // leave the optimum uncertain if cheaper than the best at the end
    let mut open_bounds: Vec<f64> = Vec::new();
    let ub = |best: &Option<(Vec<bool>, super::Trajectory)>| {
        best.as_ref().map_or(f64::INFINITY, |b| b.1.cost)
    };
    let above = super::above;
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
            let (t, n) = leaf(p, d, g, cl, &order, &prefix, p0, c0, memo);
            solves += n;
            match t {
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
            if best.as_ref().is_some_and(|b| b.0.starts_with(&child)) {
                // the best class so far extends it, so its own bound lies
                // below the best cost and cannot prune it: it keeps its
                // parent's bound (a bound for it too: its motions are among
                // the parent's), and no program is solved for it
                kids.push((child, lb));
                continue;
            }
            // earlier starts' certified bounds first
            let kept = memo.bound(&child, p0, c0).max(lb);
            if above(kept, ub(&best)) {
                continue;
            }
            // a full class whose inner program the memo shows failing from
            // here is undecided whatever its own bound: counted with the
            // bound known (at most one too many), no program solved
            if k + 1 == m && memo.fails(&child, p0, c0, cl.p0) {
                open_bounds.push(kept);
                continue;
            }
            solves += 1;
            if let Some(b) = lower_bound(p, d, cl, &by_k[k + 1], &child, p0, c0, slack) {
                if let Some(l) = b.line.filter(|_| memo.keeps(p0)) {
                    memo.lines.entry(child.clone()).or_default().push(l);
                }
                kids.push((child, b.value.max(kept)));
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
