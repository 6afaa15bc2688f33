//! The interval DAG over the progress axis (DESIGN.md, "Homotopy classes
//! with dynamics"): in every grid column the non-`Blocked` runs of cells
//! are the column's intervals, and intervals of adjacent columns whose
//! closed extents meet (a shared edge or a corner) are joined. A trajectory
//! that advances along the progress axis and stays out of X_viol visits,
//! column by column, one interval each (inside a column it cannot cross a
//! `Blocked` run), so it follows a source-to-sink path of this graph.
//!
//! A path's *signature* says, for every bounded `Blocked` component (hole)
//! it passes, whether it ran below it, above it, or between two of its runs.
//! Two different paths from one source to one sink enclose a bounded region
//! whose `Blocked` cells cannot reach the border, so they differ in the
//! signature: signatures are the homotopy classes of the paths, and the
//! classes this module reports are the distinct signatures of the graph's
//! source-to-sink paths. They are found by one pass in reverse column order
//! that keeps, per interval, the set of signatures of the paths from it to a
//! sink (stopping once more than `max` exist), so an exponential number of
//! paths is never enumerated one by one.
//!
//! The convex programs of [`super`] decide classes by walls (sides per
//! chain); [`DagClasses::matches`] maps each graph class to the side vectors
//! it is compatible with, which the report uses to say how many homotopy
//! classes every analyzed class stands for, and which obstacles the walls
//! miss (a hole that lies between two time steps).

use super::{Cols, Dynamics, progress_at, pt, steps};
use crate::geometry::Pt;
use crate::grid::{Cstr, Grid, Member};
use crate::spec::Problem;
use crate::topology::label::Labels;
use petgraph::Direction;
use petgraph::graph::{DiGraph, NodeIndex};
use std::collections::{BTreeMap, BTreeSet};

/// A run of non-`Blocked` cells (rows `r0..=r1`) of one grid column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Interval {
    pub col: usize,
    pub r0: usize,
    pub r1: usize,
}

/// Below a hole, above it, or both (between two of its runs).
pub const BELOW: u8 = 1;
pub const ABOVE: u8 = 2;

/// A class of paths: for every hole passed (by component id), the sides.
pub type Signature = Vec<(u32, u8)>;

/// The interval graph of one start set.
#[derive(Debug, Clone)]
pub struct IntervalDag {
    pub graph: DiGraph<Interval, ()>,
    /// Intervals holding a point of X_init.
    pub sources: Vec<NodeIndex>,
    /// Intervals, in a column the starts' final progress falls in, that
    /// may meet the goal.
    pub sinks: Vec<NodeIndex>,
    /// Columns spanned.
    pub columns: usize,
    /// The `Blocked` runs (r0, r1, hole) of each spanned column (in the
    /// order of `first..`), bounded components only.
    hole_runs: Vec<Vec<(usize, usize, u32)>>,
    first: usize,
}

/// The classes of the graph's source-to-sink paths.
#[derive(Debug, Clone, PartialEq)]
pub struct DagClasses {
    /// Source-to-sink paths (saturating).
    pub paths: u128,
    /// Distinct signatures, sorted.
    pub classes: Vec<Signature>,
    /// A name per hole passed (the obstacle its cells lie in), in the order
    /// the trajectories meet them.
    pub names: Vec<(u32, String)>,
}

/// What the report tells of the graph.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub columns: usize,
    pub intervals: usize,
    pub edges: usize,
    pub sources: usize,
    pub sinks: usize,
    pub classes: DagClasses,
    /// Time to build the graph and find its classes.
    pub ms: f64,
}

/// More than `max` classes: how many (`None` when over 16 `max`, where the
/// count stops), and the number of paths (saturating).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TooMany {
    pub max: usize,
    pub count: Option<usize>,
    pub paths: u128,
}

impl std::fmt::Display for TooMany {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.count {
            Some(c) => write!(f, "{c} homotopy classes")?,
            None => write!(
                f,
                "more than {} homotopy classes",
                self.max.saturating_mul(16)
            )?,
        }
        write!(f, " ({} source-to-sink paths)", self.paths)
    }
}

fn merge(a: &[(u32, u8)], b: &[(u32, u8)]) -> Signature {
    let mut m: BTreeMap<u32, u8> = a.iter().copied().collect();
    for &(h, s) in b {
        *m.entry(h).or_insert(0) |= s;
    }
    m.into_iter().collect()
}

/// Points along X_init (its vertices `pts`, joined in order) at most a
/// quarter cell apart.
fn samples(pts: &[Pt], h: f64) -> Vec<Pt> {
    let mut out = vec![pts[0]];
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let n = ((len / (0.25 * h)).ceil() as usize).clamp(1, 1 << 20);
        out.extend((1..=n).map(|i| {
            let t = i as f64 / n as f64;
            [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
        }));
    }
    out
}

impl IntervalDag {
    /// The graph for starts on the polyline `pts` (a point, a segment across
    /// the control axis or a slanted polyline), over the columns from the
    /// starts to their progress at the horizon. `None` when those columns
    /// leave the grid.
    pub fn build(d: &Dynamics, g: &Grid, blocked: &Labels, pts: &[Pt]) -> Option<IntervalDag> {
        let cols = Cols {
            g,
            pa: d.progress_axis,
        };
        let (pa, ca) = (d.progress_axis, 1 - d.progress_axis);
        let n = steps(d);
        let starts = samples(pts, g.h);
        let span = |q: f64| cols.cols_spanning(q, q);
        let mut lo = usize::MAX;
        let mut hi = 0;
        for q in &starts {
            for c in [q[pa], progress_at(d, q[pa], n)] {
                let (a, b) = span(c)?;
                lo = lo.min(a);
                hi = hi.max(b);
            }
        }
        let forward = d.progress_rate > 0.0;
        let order: Vec<usize> = if forward {
            (lo..=hi).collect()
        } else {
            (lo..=hi).rev().collect()
        };
        let mut graph = DiGraph::new();
        let mut nodes: Vec<Vec<NodeIndex>> = vec![vec![]; hi - lo + 1];
        let mut hole_runs = vec![vec![]; hi - lo + 1];
        for col in lo..=hi {
            for (r0, r1) in cols.runs(col, |c| c != Cstr::Blocked) {
                nodes[col - lo].push(graph.add_node(Interval { col, r0, r1 }));
            }
            for (r0, r1) in cols.runs(col, |c| c == Cstr::Blocked) {
                let (i, j) = cols.ij(col, r0);
                if let Some(h) = blocked.component_at(i, j)
                    && !blocked.touches_border[h as usize]
                {
                    hole_runs[col - lo].push((r0, r1, h));
                }
            }
        }
        for w in order.windows(2) {
            let (a, b) = (w[0] - lo, w[1] - lo);
            for &u in &nodes[a] {
                for &v in &nodes[b] {
                    let (x, y) = (graph[u], graph[v]);
                    // closed extents meet: rows overlap or touch at a corner
                    if x.r0 <= y.r1 + 1 && y.r0 <= x.r1 + 1 {
                        graph.add_edge(u, v, ());
                    }
                }
            }
        }
        let row_of = |c: f64| ((c - cols.lo(1)) / g.h).floor();
        let holding = |col: usize, c: f64| -> Vec<NodeIndex> {
            // a value on a row edge belongs to both rows
            let (a, b) = (row_of(c - 1e-9 * g.h), row_of(c + 1e-9 * g.h));
            nodes[col - lo]
                .iter()
                .copied()
                .filter(|&u| {
                    let x = graph[u];
                    (x.r0 as f64) <= b && a <= x.r1 as f64
                })
                .collect()
        };
        // a progress value on a column edge is in both columns: a start
        // there enters the one ahead, a trajectory ends in the one behind
        let ahead = |(a, b): (usize, usize)| if forward { b } else { a };
        let behind = |(a, b): (usize, usize)| if forward { a } else { b };
        let mut sources = BTreeSet::new();
        for q in &starts {
            sources.extend(holding(ahead(span(q[pa])?), q[ca]));
        }
        let mut sinks = BTreeSet::new();
        let (mut plo, mut phi) = (f64::INFINITY, f64::NEG_INFINITY);
        for q in &starts {
            let pn = progress_at(d, q[pa], n);
            plo = plo.min(pn);
            phi = phi.max(pn);
        }
        let (a, b) = (behind(span(plo)?), behind(span(phi)?));
        for col in a.min(b)..=a.max(b) {
            for &u in &nodes[col - lo] {
                let x = graph[u];
                if (x.r0..=x.r1).any(|r| cols.goal(col, r) != Member::Out) {
                    sinks.insert(u);
                }
            }
        }
        Some(IntervalDag {
            graph,
            sources: sources.into_iter().collect(),
            sinks: sinks.into_iter().collect(),
            columns: hi - lo + 1,
            hole_runs,
            first: lo,
        })
    }

    /// The sides of the holes in an interval's own column.
    fn local(&self, u: NodeIndex) -> Signature {
        let x = self.graph[u];
        let mut m: BTreeMap<u32, u8> = BTreeMap::new();
        for &(b0, b1, h) in &self.hole_runs[x.col - self.first] {
            let side = if x.r0 > b1 {
                ABOVE
            } else if x.r1 < b0 {
                BELOW
            } else {
                continue;
            };
            *m.entry(h).or_insert(0) |= side;
        }
        m.into_iter().collect()
    }

    /// The distinct signatures of the source-to-sink paths, or [`TooMany`]
    /// when more than `max` appear (counted up to 16 `max`). Hole names come from the exact
    /// geometry (the obstacle a run's segment lies in).
    pub fn classes(
        &self,
        p: &Problem,
        d: &Dynamics,
        g: &Grid,
        max: usize,
    ) -> Result<DagClasses, TooMany> {
        let nn = self.graph.node_count();
        let sink: Vec<bool> = {
            let mut v = vec![false; nn];
            for s in &self.sinks {
                v[s.index()] = true;
            }
            v
        };
        // edges run from each column to the next, so nodes in reverse
        // column-visiting order are a reverse topological order
        let forward = d.progress_rate > 0.0;
        let mut by_col: Vec<NodeIndex> = self.graph.node_indices().collect();
        by_col.sort_by_key(|&u| {
            let c = self.graph[u].col;
            if forward { usize::MAX - c } else { c }
        });
        // only intervals a start reaches count (free space cut off from the
        // starts, e.g. below a wall from the border, adds no class)
        let mut reached = vec![false; nn];
        let mut todo: Vec<NodeIndex> = self.sources.clone();
        while let Some(u) = todo.pop() {
            if !std::mem::replace(&mut reached[u.index()], true) {
                todo.extend(self.graph.neighbors_directed(u, Direction::Outgoing));
            }
        }
        let cap = max.saturating_mul(16);
        let mut sets: Vec<BTreeSet<Signature>> = vec![BTreeSet::new(); nn];
        let mut counts: Vec<u128> = vec![0; nn];
        let mut too_many = false;
        for &u in by_col.iter().filter(|u| reached[u.index()]) {
            let here = self.local(u);
            let mut set = BTreeSet::new();
            let mut count: u128 = 0;
            if sink[u.index()] {
                set.insert(here.clone());
                count = 1;
            }
            for w in self.graph.neighbors_directed(u, Direction::Outgoing) {
                count = count.saturating_add(counts[w.index()]);
                if !too_many {
                    for s in &sets[w.index()] {
                        set.insert(merge(&here, s));
                    }
                }
            }
            if set.len() > cap {
                too_many = true;
            }
            counts[u.index()] = count;
            sets[u.index()] = set;
        }
        let paths = self
            .sources
            .iter()
            .fold(0u128, |a, s| a.saturating_add(counts[s.index()]));
        let classes: BTreeSet<Signature> = self
            .sources
            .iter()
            .flat_map(|s| sets[s.index()].iter().cloned())
            .collect();
        if too_many || classes.len() > max {
            return Err(TooMany {
                max,
                count: (!too_many).then_some(classes.len()),
                paths,
            });
        }
        let cols = Cols {
            g,
            pa: d.progress_axis,
        };
        let used: BTreeSet<u32> = classes.iter().flatten().map(|x| x.0).collect();
        let mut names: Vec<(u32, String)> = Vec::new();
        let mut offs: Vec<usize> = (0..self.hole_runs.len()).collect();
        if !forward {
            offs.reverse();
        }
        for off in offs {
            let col = self.first + off;
            let mid = cols.lo(0) + (col as f64 + 0.5) * g.h;
            for &(r0, r1, h) in &self.hole_runs[off] {
                if !used.contains(&h) {
                    continue;
                }
                let at = names.iter().position(|x| x.0 == h);
                if at.is_some_and(|i| !names[i].1.is_empty()) {
                    continue;
                }
                let name = p
                    .segment_violation(pt(d, mid, cols.row_lo(r0)), pt(d, mid, cols.row_hi(r1)))
                    .unwrap_or_default();
                match at {
                    Some(i) => names[i].1 = name,
                    None => names.push((h, name)),
                }
            }
        }
        for (h, n) in names.iter_mut() {
            if n.is_empty() {
                *n = format!("obstacle cells #{h}");
            }
        }
        Ok(DagClasses {
            paths,
            classes: classes.into_iter().collect(),
            names,
        })
    }
}

impl IntervalDag {
    /// The graph's sizes with its classes.
    pub fn summary(&self, classes: DagClasses, ms: f64) -> Summary {
        Summary {
            columns: self.columns,
            intervals: self.graph.node_count(),
            edges: self.graph.edge_count(),
            sources: self.sources.len(),
            sinks: self.sinks.len(),
            classes,
            ms,
        }
    }
}

impl DagClasses {
    /// A class in words, e.g. `parked-car: left (+y)`.
    pub fn label(&self, p: &Problem, d: &Dynamics, sig: &Signature) -> String {
        if sig.is_empty() {
            return "free".into();
        }
        self.names
            .iter()
            .filter_map(|(h, name)| Some((name, sig.iter().find(|x| x.0 == *h)?.1)))
            .map(|(name, s)| {
                let side = match s {
                    ABOVE => super::side_word(p, d, true),
                    BELOW => super::side_word(p, d, false),
                    _ => "between its parts".into(),
                };
                format!("{name}: {side}")
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// For each side vector of `sides` (one side per chain of walls of
    /// `cl`), the graph classes compatible with it: a class is, at every
    /// chain's hole it passes on one side only, on that side.
    pub fn matches(&self, cl: &super::Classes, sides: &[super::Sides]) -> Vec<Vec<usize>> {
        let holes: Vec<u32> = cl.chains.iter().map(|c| cl.holes[c[0]]).collect();
        sides
            .iter()
            .map(|s| {
                (0..self.classes.len())
                    .filter(|&k| {
                        let sig = &self.classes[k];
                        holes.iter().zip(s).all(|(h, up)| {
                            match sig.iter().find(|x| x.0 == *h).map(|x| x.1) {
                                Some(ABOVE) => *up,
                                Some(BELOW) => !*up,
                                _ => true,
                            }
                        })
                    })
                    .collect()
            })
            .collect()
    }

    /// Does every class pass every hole on one side only?
    pub fn one_side_per_hole(&self) -> bool {
        self.classes
            .iter()
            .all(|sig| sig.iter().all(|&(_, s)| s == ABOVE || s == BELOW))
    }

    /// Holes every class passes on the same one side: they tell no two
    /// classes apart.
    pub fn fixed_holes(&self) -> BTreeSet<u32> {
        let Some(first) = self.classes.first() else {
            return BTreeSet::new();
        };
        first
            .iter()
            .filter(|&&(h, s)| {
                (s == ABOVE || s == BELOW)
                    && self
                        .classes
                        .iter()
                        .all(|sig| sig.iter().any(|&(x, t)| x == h && t == s))
            })
            .map(|x| x.0)
            .collect()
    }

    /// Holes that tell classes apart (not [`DagClasses::fixed_holes`]) on
    /// which no chain of walls lies (an obstacle between two time steps):
    /// their sides are not told apart by the convex programs.
    pub fn unseen(&self, cl: &super::Classes) -> Vec<String> {
        let walled: BTreeSet<u32> = cl.chains.iter().map(|c| cl.holes[c[0]]).collect();
        let fixed = self.fixed_holes();
        self.names
            .iter()
            .filter(|(h, _)| !walled.contains(h) && !fixed.contains(h))
            .map(|(_, n)| n.clone())
            .collect::<BTreeSet<_>>()
            .into_iter()
            .collect()
    }
}
