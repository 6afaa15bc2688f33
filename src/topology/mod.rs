//! Topology of the grid: components and holes of the free set, and
//! three-valued contractibility of X_init and X_goal with witnesses.
//!
//! Digital topology is (8,4): a set of closed cells is 8-connected (closed
//! squares that share only a corner share that point), and its complement is
//! 4-connected (open cells that meet only at a corner do not touch, because
//! the corner belongs to the closed set). `label` does the counting.

pub mod cubical3;

pub use crate::kernel::label;

use crate::geometry::{Aabb, Pt, Winding, winding_number};
use crate::grid::{Cstr, Grid, Member};
use crate::spec::Problem;
use label::{Labels, Window, label};
use petgraph::graph::{NodeIndex, UnGraph};

/// b0 and b1 of the outer approximation of X_cstr (closed non-Blocked cells).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Betti {
    pub components: usize,
    pub holes: usize,
}

/// Labels of the non-Blocked cells (8-adjacency) over the whole grid.
pub fn free_labels(g: &Grid) -> Labels {
    let w = Window {
        x0: 0,
        y0: 0,
        w: g.nx,
        h: g.ny,
    };
    label(w, true, |i, j| {
        g.cstr(i as usize, j as usize) != Cstr::Blocked
    })
}

/// b0, b1 of the closed non-Blocked cells: components, and bounded
/// 4-components of the Blocked cells (those not touching the grid border,
/// beyond which lies the unbounded outside).
pub fn betti(g: &Grid, free: &Labels) -> Betti {
    Betti {
        components: free.count,
        holes: g.blocked_labels().bounded_count(),
    }
}

use crate::verdict::Set;

/// The membership of cell (i, j) in the set.
fn member(which: Set, g: &Grid, i: usize, j: usize) -> Member {
    match which {
        Set::Init => g.init(i, j),
        Set::Goal => g.goal(i, j),
    }
}

/// A loop inside the set that winds around a point certainly in X_viol.
#[derive(Debug, Clone, PartialEq)]
pub struct Witness {
    pub loop_pts: Vec<Pt>,
    pub point: Pt,
    pub winding: i64,
    pub obstacle: String,
    /// Vertices of the staircase loop before simplification.
    pub raw_vertices: usize,
}

/// Why a set is contractible.
#[derive(Debug, Clone, PartialEq)]
pub enum Proof {
    /// A point, segment or polyline: contractible in itself.
    OpenCurve,
    /// A simple loop that winds zero times around every obstacle part.
    LoopWindsZero,
    /// Closed rectangles inside X_cstr whose union has no hole and covers the set.
    Rects(Vec<Aabb>),
}

/// Three-valued contractibility.
#[derive(Debug, Clone, PartialEq)]
pub enum Contractibility {
    Contractible(Proof),
    Noncontractible(Witness),
    Undecided(String),
}

fn bbox_window(g: &Grid, pred: impl Fn(usize, usize) -> bool) -> Option<Window> {
    let (mut i0, mut j0, mut i1, mut j1) = (usize::MAX, usize::MAX, 0usize, 0usize);
    for j in 0..g.ny {
        for i in 0..g.nx {
            if pred(i, j) {
                i0 = i0.min(i);
                i1 = i1.max(i);
                j0 = j0.min(j);
                j1 = j1.max(j);
            }
        }
    }
    (i0 != usize::MAX).then(|| Window {
        x0: i0 as i64 - 1,
        y0: j0 as i64 - 1,
        w: i1 - i0 + 3,
        h: j1 - j0 + 3,
    })
}

/// Candidate points certainly in X_viol, with the cell they lie in.
fn violation_candidates(p: &Problem, g: &Grid, win: &Window) -> Vec<(Pt, String)> {
    let mut out = Vec::new();
    for ob in &p.obstacles {
        for q in ob.shape.defining_points() {
            out.push((q, ob.name.clone()));
        }
    }
    if let Some(m) = &p.map {
        let lo = [
            g.origin[0] + win.x0 as f64 * g.h,
            g.origin[1] + win.y0 as f64 * g.h,
        ];
        let hi = [lo[0] + win.w as f64 * g.h, lo[1] + win.h as f64 * g.h];
        for (c, r) in m.closed_pixels(&Aabb::new(lo, hi)).into_iter().flatten() {
            if m.is_obstacle(c, r) {
                out.push((m.pixel_center(c, r), "map".into()));
            }
        }
    }
    out
}

/// Contractibility of a region-shaped (or union) X_init / X_goal from the grid.
pub fn region_contractibility(p: &Problem, g: &Grid, which: Set) -> Contractibility {
    let tol = p.tolerance();
    let shape = match which {
        Set::Init => &p.init,
        Set::Goal => &p.goal,
    };
    let is_in = |i: i64, j: i64| {
        i >= 0
            && j >= 0
            && (i as usize) < g.nx
            && (j as usize) < g.ny
            && member(which, g, i as usize, j as usize) == Member::In
    };
    // (a) a hole of the inner approximation that contains a point of X_viol
    if let Some(win) = bbox_window(g, |i, j| member(which, g, i, j) == Member::In) {
        let comp = label(win, false, |i, j| !is_in(i, j));
        if comp.bounded_count() > 0 {
            let mut found: Option<(u32, Pt, String)> = None;
            // exact obstacle points first (they read best), then Blocked cell centres
            {
                for (q, _) in violation_candidates(p, g, &win) {
                    if let Some((i, j)) = g.cell_of(q)
                        && let Some(c) = comp.component_at(i as i64, j as i64)
                        && !comp.touches_border[c as usize]
                        && let Some(name) = p.violation_at(q)
                    {
                        found = Some((c, q, name));
                        break;
                    }
                }
            }
            // Blocked cells inside a hole
            if found.is_none() {
                'holes: for c in 0..comp.count as u32 {
                    if comp.touches_border[c as usize] {
                        continue;
                    }
                    for (i, j) in comp.cells_of(c) {
                        let (iu, ju) = (i as usize, j as usize);
                        if iu < g.nx && ju < g.ny && g.cstr(iu, ju) == Cstr::Blocked {
                            let q = g.center(iu, ju);
                            if let Some(name) = p.violation_at(q) {
                                found = Some((c, q, name));
                                break 'holes;
                            }
                        }
                    }
                }
            }
            if let Some((c, q, name)) = found
                && let Some(w) = witness_loop(g, &comp, c, q, &is_in, tol, shape)
            {
                return Contractibility::Noncontractible(Witness {
                    obstacle: name,
                    ..w
                });
            }
        }
    }
    // (b) fill the holes of the cells that may meet the set; all filled cells Free?
    let maybe = |i: i64, j: i64| {
        i >= 0
            && j >= 0
            && (i as usize) < g.nx
            && (j as usize) < g.ny
            && member(which, g, i as usize, j as usize) != Member::Out
    };
    let Some(win) = bbox_window(g, |i, j| member(which, g, i, j) != Member::Out) else {
        return Contractibility::Undecided(format!("X_{} meets no grid cell", which.as_str()));
    };
    let comp = label(win, false, |i, j| !maybe(i, j));
    let filled = |i: i64, j: i64| {
        maybe(i, j)
            || comp
                .component_at(i, j)
                .is_some_and(|c| !comp.touches_border[c as usize])
    };
    let mut bad = 0usize;
    let mut rows: Vec<(i64, i64, i64)> = Vec::new();
    for lj in 0..win.h {
        let j = win.y0 + lj as i64;
        let mut start: Option<i64> = None;
        for li in 0..=win.w {
            let i = win.x0 + li as i64;
            let on = li < win.w && filled(i, j);
            if on && g.cstr(i as usize, j as usize) != Cstr::Free {
                bad += 1;
            }
            match (on, start) {
                (true, None) => start = Some(i),
                (false, Some(s)) => {
                    rows.push((j, s, i - 1));
                    start = None;
                }
                _ => {}
            }
        }
    }
    if bad > 0 {
        return Contractibility::Undecided(format!(
            "{bad} cells that X_{} may meet (or that its holes enclose) are not certainly free",
            which.as_str()
        ));
    }
    Contractibility::Contractible(Proof::Rects(merge_runs(g, &rows)))
}

/// Merges row runs (j, i0, i1) into rectangles: runs with the same columns in
/// consecutive rows become one rectangle.
pub fn merge_runs(g: &Grid, runs: &[(i64, i64, i64)]) -> Vec<Aabb> {
    // open rectangles keyed by (i0, i1): (j_start, j_last)
    let mut open: Vec<(i64, i64, i64, i64)> = Vec::new(); // i0, i1, j0, j1
    let mut done: Vec<(i64, i64, i64, i64)> = Vec::new();
    let mut k = 0;
    while k < runs.len() {
        let j = runs[k].0;
        let mut row = Vec::new();
        while k < runs.len() && runs[k].0 == j {
            row.push((runs[k].1, runs[k].2));
            k += 1;
        }
        let mut next_open = Vec::new();
        for o in open.drain(..) {
            if o.3 == j - 1 && row.contains(&(o.0, o.1)) {
                next_open.push((o.0, o.1, o.2, j));
            } else {
                done.push(o);
            }
        }
        for r in row {
            if !next_open.iter().any(|o| (o.0, o.1) == r) {
                next_open.push((r.0, r.1, j, j));
            }
        }
        open = next_open;
    }
    done.extend(open);
    done.sort();
    done.iter()
        .map(|&(i0, i1, j0, j1)| {
            Aabb::new(
                [g.origin[0] + i0 as f64 * g.h, g.origin[1] + j0 as f64 * g.h],
                [
                    g.origin[0] + (i1 + 1) as f64 * g.h,
                    g.origin[1] + (j1 + 1) as f64 * g.h,
                ],
            )
        })
        .collect()
}

/// A loop through centres of `In` cells around hole `c`, winding around `q`.
fn witness_loop(
    g: &Grid,
    comp: &Labels,
    c: u32,
    q: Pt,
    is_in: &dyn Fn(i64, i64) -> bool,
    tol: f64,
    shape: &crate::geometry::Shape,
) -> Option<Witness> {
    // window: the hole's bounding box, grown by one cell (its border ring lies there)
    let (mut i0, mut j0, mut i1, mut j1) = (i64::MAX, i64::MAX, i64::MIN, i64::MIN);
    for (j, a, b) in comp.runs_of(c) {
        i0 = i0.min(a);
        i1 = i1.max(b);
        j0 = j0.min(j);
        j1 = j1.max(j);
    }
    let tries = [1i64, 3, i64::MAX];
    for grow in tries {
        let (wi0, wj0, wi1, wj1) = if grow == i64::MAX {
            (0, 0, g.nx as i64 - 1, g.ny as i64 - 1)
        } else {
            (i0 - grow, j0 - grow, i1 + grow, j1 + grow)
        };
        if let Some(raw) = loop_in_window(g, (wi0, wj0, wi1, wj1), q, is_in) {
            let raw_vertices = raw.len();
            let simple = simplify(&raw, shape, tol);
            for cand in [simple, raw] {
                if let Winding::Number(w) = winding_number(&cand, q)
                    && w != 0
                    && (0..cand.len())
                        .all(|k| shape.contains_segment(cand[k], cand[(k + 1) % cand.len()], tol))
                {
                    return Some(Witness {
                        loop_pts: cand,
                        point: q,
                        winding: w,
                        obstacle: String::new(),
                        raw_vertices,
                    });
                }
            }
        }
    }
    None
}

/// Finds a cycle of 8-adjacent `In` cells whose centre polyline crosses the
/// ray from `q` towards +x exactly once: its winding number around `q` is ±1.
fn loop_in_window(
    g: &Grid,
    win: (i64, i64, i64, i64),
    q: Pt,
    is_in: &dyn Fn(i64, i64) -> bool,
) -> Option<Vec<Pt>> {
    let (wi0, wj0, wi1, wj1) = win;
    let w = (wi1 - wi0 + 1) as usize;
    let hgt = (wj1 - wj0 + 1) as usize;
    let mut graph: UnGraph<(i64, i64), ()> = UnGraph::new_undirected();
    let mut node = vec![NodeIndex::end(); w * hgt];
    let at = |i: i64, j: i64| ((j - wj0) as usize) * w + (i - wi0) as usize;
    for j in wj0..=wj1 {
        for i in wi0..=wi1 {
            if is_in(i, j) {
                node[at(i, j)] = graph.add_node((i, j));
            }
        }
    }
    let centre = |i: i64, j: i64| g.center(i as usize, j as usize);
    let crosses = |a: Pt, b: Pt| -> Option<f64> {
        if (a[1] > q[1]) == (b[1] > q[1]) {
            return None;
        }
        let x = a[0] + (q[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
        (x > q[0]).then_some(x)
    };
    let mut cut: Vec<(f64, NodeIndex, NodeIndex)> = Vec::new();
    for j in wj0..=wj1 {
        for i in wi0..=wi1 {
            let a = node[at(i, j)];
            if a == NodeIndex::end() {
                continue;
            }
            for (di, dj) in [(1i64, 0i64), (-1, 1), (0, 1), (1, 1)] {
                let (ni, nj) = (i + di, j + dj);
                if ni < wi0 || ni > wi1 || nj > wj1 {
                    continue;
                }
                let b = node[at(ni, nj)];
                if b == NodeIndex::end() {
                    continue;
                }
                match crosses(centre(i, j), centre(ni, nj)) {
                    Some(x) => cut.push((x, a, b)),
                    None => {
                        graph.add_edge(a, b, ());
                    }
                }
            }
        }
    }
    cut.sort_by(|x, y| x.0.total_cmp(&y.0));
    for &(_, a, b) in cut.iter().take(64) {
        // path b -> a avoiding the cut, then the cut edge a -> b closes it
        if let Some((_, path)) = petgraph::algo::astar(&graph, b, |n| n == a, |_| 1u32, |_| 0u32) {
            let pts: Vec<Pt> = path
                .iter()
                .map(|n| {
                    let (i, j) = graph[*n];
                    centre(i, j)
                })
                .collect();
            return Some(pts);
        }
    }
    None
}

/// Greedy shortcutting: from each kept vertex jump to the farthest later
/// vertex whose chord stays inside the set (checked with exact geometry).
fn simplify(pts: &[Pt], shape: &crate::geometry::Shape, tol: f64) -> Vec<Pt> {
    let n = pts.len();
    if n < 4 {
        return pts.to_vec();
    }
    let mut out = vec![pts[0]];
    let mut i = 0;
    while i < n - 1 {
        let mut best = i + 1;
        let mut j = i + 2;
        while j < n && j - i <= 256 {
            if shape.contains_segment(pts[i], pts[j], tol) {
                best = j;
            } else {
                break;
            }
            j += 1;
        }
        out.push(pts[best]);
        i = best;
    }
    // the last vertex joins the first: drop it if that chord is fine
    while out.len() > 3 {
        let m = out.len();
        if shape.contains_segment(out[m - 2], out[0], tol) {
            out.pop();
        } else {
            break;
        }
    }
    if out.len() >= 3 { out } else { pts.to_vec() }
}
