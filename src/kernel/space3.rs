//! The trusted predicates of three-axis specs: boxes of (x, y, third) that
//! lie certainly in X_cstr or certainly in X_viol, and the witnesses of
//! THEOREMS.md §7 (heading degree, linking, lifting), each checked from the
//! spec with exact geometry. The 3-D grid, the analysis and `check` all use
//! these functions, so the producer and the checker cannot disagree.
//!
//! Conservative sweeps: over a cell's time interval a moving obstacle's
//! displacement lies in the box spanned by its path's ends and breaks; over
//! a heading interval of width w, every footprint point v moves by at most
//! |v| w / 2 from its place at the middle heading (chord <= arc).

use crate::geometry::{Aabb, Pt, Region, Shape, Side, Winding, winding_number};
use crate::spec::{Extent, Footprint3, Obstacle3, Problem3, Third};

/// A point (x, y, third).
pub type P3 = [f64; 3];

/// A closed axis-aligned box of (x, y, third).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Box3 {
    pub lo: P3,
    pub hi: P3,
}

impl Box3 {
    pub fn new(lo: P3, hi: P3) -> Box3 {
        Box3 { lo, hi }
    }

    /// The smallest box holding both points.
    pub fn spanning(a: P3, b: P3) -> Box3 {
        Box3 {
            lo: std::array::from_fn(|k| a[k].min(b[k])),
            hi: std::array::from_fn(|k| a[k].max(b[k])),
        }
    }

    pub fn plane(&self) -> Aabb {
        Aabb::new([self.lo[0], self.lo[1]], [self.hi[0], self.hi[1]])
    }

    /// The two halves across axis `a`.
    fn split(&self, a: usize) -> [Box3; 2] {
        let m = 0.5 * (self.lo[a] + self.hi[a]);
        let (mut l, mut r) = (*self, *self);
        l.hi[a] = m;
        r.lo[a] = m;
        [l, r]
    }
}

/// Rotation of `v` by `th`.
fn rot(v: Pt, th: f64) -> Pt {
    let (s, c) = th.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// The convex hull of points as a polygon shape, or `None` when they are
/// collinear (no region).
pub fn hull_polygon(pts: &[Pt]) -> Option<Shape> {
    use geo::ConvexHull;
    let mp: geo::MultiPoint<f64> = pts.iter().map(|p| geo::Point::new(p[0], p[1])).collect();
    let hull = mp.convex_hull();
    let mut ring: Vec<Pt> = hull.exterior().points().map(|p| [p.x(), p.y()]).collect();
    if ring.len() > 1 && ring.first() == ring.last() {
        ring.pop();
    }
    if ring.len() < 3 {
        return None;
    }
    Some(Shape::Polygon(Region::new(ring, vec![])))
}

/// The greatest `n . x` over the shape's points, for a unit `n`.
fn support(shape: &Shape, n: Pt) -> f64 {
    let dot = |q: &Pt| n[0] * q[0] + n[1] * q[1];
    let most = |pts: &[Pt]| pts.iter().map(dot).fold(f64::NEG_INFINITY, f64::max);
    match shape {
        Shape::Point(q) => dot(q),
        Shape::Segment(a, b) => dot(a).max(dot(b)),
        Shape::Polyline(pts) | Shape::Loop(pts) => most(pts),
        Shape::Rect { region, .. } | Shape::Polygon(region) => most(&region.outer),
        Shape::Disc { center, radius } => dot(center) + radius,
        Shape::Capsule { a, b, radius } => dot(a).max(dot(b)) + radius,
        Shape::Annulus { center, outer, .. } => dot(center) + outer,
        Shape::Union(parts) => parts
            .iter()
            .map(|x| support(x, n))
            .fold(f64::NEG_INFINITY, f64::max),
    }
}

/// Are the shape and the convex hull of `pts` certainly more than `gap`
/// apart? On some unit line their projections lie more than `gap` apart,
/// which bounds their distance from below; the lines tried are the axes,
/// the normals of the shape's polygon edges and of the hull's candidate
/// edges (`normals_of`, the footprint piece's at this heading), and the
/// line between the two centres. By a margin of 1e-9 of the coordinates'
/// size, far above the rounding of either side.
fn separated(shape: &Shape, pts: &[Pt], normals_of: &[Pt], gap: f64) -> bool {
    let bb = shape.bbox();
    let (mut plo, mut phi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for q in pts {
        for a in 0..2 {
            plo[a] = plo[a].min(q[a]);
            phi[a] = phi[a].max(q[a]);
        }
    }
    let size = [bb.lo, bb.hi, plo, phi]
        .iter()
        .flatten()
        .fold(1.0f64, |m, v| m.max(v.abs()));
    if !size.is_finite() {
        return false;
    }
    let need = gap + 1e-9 * size;
    // the axes first: the boxes' gap, with no division
    if (0..2).any(|a| plo[a] - bb.hi[a] > need || bb.lo[a] - phi[a] > need) {
        return true;
    }
    let apart = |n: Pt| -> bool {
        let len = (n[0] * n[0] + n[1] * n[1]).sqrt();
        if !len.is_finite() || len <= 0.0 {
            return false;
        }
        let n = [n[0] / len, n[1] / len];
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for q in pts {
            let d = n[0] * q[0] + n[1] * q[1];
            lo = lo.min(d);
            hi = hi.max(d);
        }
        let (top, bottom) = (support(shape, n), support(shape, [-n[0], -n[1]]));
        lo - top > need || -bottom - hi > need
    };
    let normal = |ring: &[Pt], i: usize| {
        let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
        [b[1] - a[1], a[0] - b[0]]
    };
    let own: &[Pt] = match shape {
        Shape::Rect { region, .. } => &region.outer,
        Shape::Polygon(region) if region.outer.len() <= 16 => &region.outer,
        _ => &[],
    };
    let k = pts.len() as f64;
    let centres = [
        pts.iter().map(|q| q[0]).sum::<f64>() / k - 0.5 * (bb.lo[0] + bb.hi[0]),
        pts.iter().map(|q| q[1]).sum::<f64>() / k - 0.5 * (bb.lo[1] + bb.hi[1]),
    ];
    (0..own.len()).any(|i| apart(normal(own, i)))
        || (0..normals_of.len()).any(|i| apart(normal(normals_of, i)))
        || apart(centres)
}

/// Is `q` inside the rectangle by more than `depth` plus 1e-9 of the
/// coordinates' size (far above the rounding of the frame change)? The
/// frame is the rectangle's own first edge, so no trigonometry. Other
/// shapes: not known here, false.
fn deep_inside(shape: &Shape, q: Pt, depth: f64) -> bool {
    let Shape::Rect {
        center,
        size,
        region,
        ..
    } = shape
    else {
        return false;
    };
    let o = &region.outer;
    if o.len() != 4 || size[0].is_nan() || size[0] <= 0.0 {
        return false;
    }
    let (cs, sn) = ((o[1][0] - o[0][0]) / size[0], (o[1][1] - o[0][1]) / size[0]);
    // the first edge is the rectangle's first side (as `Shape::rect` makes
    // it): a unit direction, else no frame to judge by
    if (cs * cs + sn * sn - 1.0).abs() > 1e-9 {
        return false;
    }
    let (dx, dy) = (q[0] - center[0], q[1] - center[1]);
    let (u, v) = (cs * dx + sn * dy, -sn * dx + cs * dy);
    let m = depth
        + 1e-9
            * [q[0], q[1], center[0], center[1], size[0], size[1]]
                .iter()
                .fold(1.0f64, |a, x| a.max(x.abs()));
    u.abs() < 0.5 * size[0] - m && v.abs() < 0.5 * size[1] - m
}

/// The heading interval a box sweeps, as (middle, half width); none on a
/// time axis or for a footprint that does not rotate.
fn turn(p: &Problem3, b: &Box3) -> (f64, f64) {
    match &p.footprint {
        Footprint3::Polygon { rotates: true, .. } if p.third == Third::Heading => {
            (0.5 * (b.lo[2] + b.hi[2]), 0.5 * (b.hi[2] - b.lo[2]))
        }
        _ => (0.0, 0.0),
    }
}

/// The time interval of a box on a time axis (the whole line otherwise).
fn times(p: &Problem3, b: &Box3) -> Option<[f64; 2]> {
    (p.third == Third::Time).then_some([b.lo[2], b.hi[2]])
}

/// Every position of the reference point relative to the obstacle's shape
/// as written, for the box's points and times: `b - offsets`, widened by
/// the tolerance for the rounding of the offsets.
fn relative(ob: &Obstacle3, b: &Box3, t: Option<[f64; 2]>, tol: f64) -> Aabb {
    let off = match t {
        Some([a, c]) => ob.motion.offset_box(a, c),
        None => Aabb::new([0.0, 0.0], [0.0, 0.0]),
    };
    Aabb::new(
        [b.lo[0] - off.hi[0], b.lo[1] - off.hi[1]],
        [b.hi[0] - off.lo[0], b.hi[1] - off.lo[1]],
    )
    .inflate(tol)
}

/// Is the closed box certainly inside X_cstr: the reference point stays in
/// the box of the first two axes (and the time bounds), and the footprint,
/// at every heading and time of the box, meets no obstacle?
pub fn box_is_free(p: &Problem3, b: &Box3) -> bool {
    box_is_free_among(p, b, p.obstacles.iter())
}

/// [`box_is_free`] with only the obstacles `obs` (the same answer as with
/// all of them when every other obstacle's [`touch_box`] misses the box).
pub fn box_is_free_among<'a>(
    p: &Problem3,
    b: &Box3,
    obs: impl Iterator<Item = &'a Obstacle3>,
) -> bool {
    let tol = p.tolerance();
    if !(0..2).all(|a| p.lo[a] <= b.lo[a] && b.hi[a] <= p.hi[a]) {
        return false;
    }
    if p.third == Third::Time && !(p.lo[2] <= b.lo[2] && b.hi[2] <= p.hi[2]) {
        return false;
    }
    if !b.lo.iter().chain(&b.hi).all(|v| v.is_finite()) {
        return false;
    }
    let (mid, half) = turn(p, b);
    let reach = p.footprint.reach();
    // per footprint piece, its vertices turned to the box's mid heading and
    // how far they move over its heading interval: the same for every
    // obstacle, so made once per box
    let turned: Vec<(Vec<Pt>, f64)> = match &p.footprint {
        Footprint3::Polygon { pieces, .. } => pieces
            .iter()
            .map(|piece| {
                let sweep = piece.iter().map(|v| v[0].hypot(v[1])).fold(0.0, f64::max) * half;
                (piece.iter().map(|v| rot(*v, mid)).collect(), sweep)
            })
            .collect(),
        _ => vec![],
    };
    for ob in obs {
        let t = match times(p, b) {
            Some([a, c]) => match ob.alive(a, c) {
                None => continue,
                Some(iv) => Some(iv),
            },
            None => None,
        };
        let rel = relative(ob, b, t, tol);
        let sweep = reach * half;
        if !ob
            .shape
            .bbox()
            .inflate(reach + sweep + 2.0 * tol)
            .intersects(&rel)
        {
            continue;
        }
        let clear = match &p.footprint {
            Footprint3::Point => ob.shape.dist_box(&rel) > tol,
            Footprint3::Disc(r) => ob.shape.dist_box(&rel) > r + tol,
            Footprint3::Polygon { .. } => turned.iter().all(|(turned, sweep)| {
                // the piece turns about the reference point: its points
                // move by at most their distance times the half width
                let sweep = *sweep;
                let mut all = Vec::with_capacity(4 * turned.len());
                for c in rel.corners() {
                    for w in turned {
                        all.push([c[0] + w[0], c[1] + w[1]]);
                    }
                }
                // far apart on some line: that gap is at most their
                // distance, so the exact distance below would clear it too
                // (the margin covers its rounding)
                if separated(&ob.shape, &all, turned, sweep + tol) {
                    return true;
                }
                // a footprint corner deep inside the obstacle: distance 0,
                // which the exact distance below would find too
                if all.iter().any(|q| deep_inside(&ob.shape, *q, 0.0)) {
                    return false;
                }
                match hull_polygon(&all) {
                    Some(h) => ob.shape.dist_shape(&h) > sweep + tol,
                    None => false,
                }
            }),
        };
        if !clear {
            return false;
        }
    }
    true
}

/// If the closed box certainly lies in X_viol (one obstacle, existing at
/// every time of the box, holds a footprint point at every point of it),
/// that obstacle's name.
pub fn box_violation(p: &Problem3, b: &Box3) -> Option<String> {
    box_violation_among(p, b, p.obstacles.iter())
}

/// [`box_violation`] with only the obstacles `obs` (see
/// [`box_is_free_among`]).
pub fn box_violation_among<'a>(
    p: &Problem3,
    b: &Box3,
    obs: impl Iterator<Item = &'a Obstacle3>,
) -> Option<String> {
    let tol = p.tolerance();
    let (mid, half) = turn(p, b);
    // the footprint's probe points are the box's, whichever obstacle: made
    // once, when an obstacle first needs them
    let probe_pts: std::cell::OnceCell<Vec<Pt>> = std::cell::OnceCell::new();
    for ob in obs {
        let t = times(p, b);
        if let Some([a, c]) = t
            && !ob.alive_throughout(a, c)
        {
            continue;
        }
        // `relative` widens by tol; containment wants the exact set
        let rel = relative(ob, b, t, 0.0);
        let bbox = ob.shape.bbox();
        let inside = match &p.footprint {
            Footprint3::Point => ob.shape.contains_box(&rel, 0.0, tol),
            Footprint3::Disc(r) => ob.shape.contains_box(&rel, *r, tol),
            Footprint3::Polygon { pts, .. } => {
                probe_pts.get_or_init(|| probes(pts)).iter().any(|v| {
                    let w = rot(*v, mid);
                    let d = v[0].hypot(v[1]) * half;
                    let moved = Aabb::new(
                        [rel.lo[0] + w[0], rel.lo[1] + w[1]],
                        [rel.hi[0] + w[0], rel.hi[1] + w[1]],
                    )
                    .inflate(d);
                    // a box the shape contains lies in the shape's box; a box
                    // whose corners are deeper than tol in a rectangle is
                    // inside it by tol everywhere (the rectangle is convex)
                    bbox.contains_box(&moved)
                        && (moved
                            .corners()
                            .iter()
                            .all(|c| deep_inside(&ob.shape, *c, tol))
                            || ob.shape.contains_box(&moved, 0.0, tol))
                })
            }
        };
        if inside {
            return Some(ob.name.clone());
        }
    }
    None
}

/// For the boxes whose third axis spans `[lo, hi]` (one layer of the
/// grid): a plane box that a box's first two axes must meet for
/// [`box_is_free`] or [`box_violation`] to look at `ob` past their cheap
/// tests; `None` when neither looks at it for any such box (on a time
/// axis, an obstacle that does not exist then).
///
/// It is the bound [`box_is_free`] skips by, solved for the box instead of
/// the obstacle: the obstacle's box inflated by the footprint's reach, its
/// heading sweep and twice the tolerance, moved by the offsets over the
/// interval the obstacle lives in, widened by the tolerance, and padded by
/// `1e-9` of its magnitude so that rounding cannot make it smaller than
/// the predicate's. [`box_violation`] looks only at obstacles alive over
/// all of the interval whose shape, moved by a footprint point (within the
/// reach), meets the box: inside the same bound.
pub fn touch_box(p: &Problem3, ob: &Obstacle3, lo: f64, hi: f64) -> Option<Aabb> {
    let tol = p.tolerance();
    let layer = Box3::new([0.0, 0.0, lo], [0.0, 0.0, hi]);
    let (_, half) = turn(p, &layer);
    let off = match times(p, &layer) {
        Some([a, c]) => {
            let [a, c] = ob.alive(a, c)?;
            ob.motion.offset_box(a, c)
        }
        None => Aabb::new([0.0, 0.0], [0.0, 0.0]),
    };
    let reach = p.footprint.reach();
    let x = ob.shape.bbox().inflate(reach + reach * half + 2.0 * tol);
    let q = Aabb::new(
        [x.lo[0] + off.lo[0] - tol, x.lo[1] + off.lo[1] - tol],
        [x.hi[0] + off.hi[0] + tol, x.hi[1] + off.hi[1] + tol],
    );
    let size = q.lo.iter().chain(&q.hi).fold(1.0f64, |m, v| m.max(v.abs()));
    if !q.lo.iter().chain(&q.hi).all(|v| v.is_finite()) {
        // nothing to index by: the obstacle may touch every box
        return Some(Aabb::new(
            [f64::NEG_INFINITY, f64::NEG_INFINITY],
            [f64::INFINITY, f64::INFINITY],
        ));
    }
    Some(q.inflate(1e-9 * size))
}

/// Footprint points whose presence inside an obstacle means a collision:
/// the vertices, and the reference point when the polygon holds it.
fn probes(pts: &[Pt]) -> Vec<Pt> {
    let mut out = pts.to_vec();
    // points along the edges: a footprint that overlaps an obstacle with
    // an edge but no vertex still collides
    for i in 0..pts.len() {
        let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
        for s in [0.25, 0.5, 0.75] {
            out.push([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]);
        }
    }
    if Region::new(pts.to_vec(), vec![]).side([0.0, 0.0]) == Side::Inside {
        out.push([0.0, 0.0]);
    }
    out
}

/// Is the closed segment `ab` certainly inside X_cstr? Its bounding box is
/// tested, halved up to 2^12 pieces where it is not decided.
pub fn segment_free(p: &Problem3, a: P3, b: P3) -> bool {
    segment_free_depth(p, a, b, 0)
}

fn segment_free_depth(p: &Problem3, a: P3, b: P3, depth: u32) -> bool {
    if box_is_free(p, &Box3::spanning(a, b)) {
        return true;
    }
    if depth >= 12 {
        return false;
    }
    let m: P3 = std::array::from_fn(|k| 0.5 * (a[k] + b[k]));
    segment_free_depth(p, a, m, depth + 1) && segment_free_depth(p, m, b, depth + 1)
}

/// The most boxes a cover may test before giving up.
pub const COVER_BUDGET: usize = 400_000;

/// Is `shape x [t0, t1]` (third axis) certainly inside X_cstr? Covers it
/// by boxes, halving the undecided ones along their longest axis (in cell
/// units); boxes that stay more than the tolerance away from the shape are
/// dropped. `Err` names a point where it stayed undecided.
pub fn cover_free(p: &Problem3, shape: &Shape, range: [f64; 2]) -> Result<(), String> {
    cover(p, shape, range).map_err(|(why, _)| why)
}

/// [`cover_free`], and on failure the smallest box it found lying in an
/// obstacle, if that is where it stopped.
fn cover(p: &Problem3, shape: &Shape, range: [f64; 2]) -> Result<(), (String, Option<Box3>)> {
    let tol = p.tolerance();
    let bb = shape.bbox();
    let mut stack = vec![Box3::new(
        [bb.lo[0], bb.lo[1], range[0]],
        [bb.hi[0], bb.hi[1], range[1]],
    )];
    let mut tested = 0usize;
    let min_edge = 1e-6 * p.cell.iter().fold(f64::INFINITY, |a, &b| a.min(b));
    while let Some(b) = stack.pop() {
        tested += 1;
        if tested > COVER_BUDGET {
            return Err((
                format!(
                    "more than {COVER_BUDGET} boxes did not decide it (near {:?})",
                    b.lo
                ),
                None,
            ));
        }
        if shape.dist_box(&b.plane()) > tol || box_is_free(p, &b) {
            continue;
        }
        let a = (0..3)
            .max_by(|&i, &j| {
                ((b.hi[i] - b.lo[i]) / p.cell[i]).total_cmp(&((b.hi[j] - b.lo[j]) / p.cell[j]))
            })
            .unwrap_or(0);
        if b.hi[a] - b.lo[a] <= min_edge {
            return Err(match box_violation(p, &b) {
                Some(n) => (
                    format!("the box at {:?}..{:?} lies in obstacle `{n}`", b.lo, b.hi),
                    Some(b),
                ),
                None => (
                    format!("undecided at {:?}: it touches the boundary of X_cstr", b.lo),
                    None,
                ),
            });
        }
        stack.extend(b.split(a));
    }
    Ok(())
}

/// A point that certainly shows `shape x extent` is not inside X_cstr: a
/// point of the closed set whose footprint certainly lies in an obstacle
/// ([`box_violation`] of the degenerate box there), or that lies outside
/// the box of the first two axes. It tries the shape's defining points at
/// the extent's ends and middle, then the middle of the box where the
/// cover stopped inside an obstacle, if the shape certainly holds it.
/// `None` proves nothing: a cover that ran out of budget, or stopped on
/// the boundary of X_cstr, is undecided, not an overlap.
pub fn overlap_witness(p: &Problem3, shape: &Shape, extent: Extent) -> Option<String> {
    let [a, b] = p.extent_range(extent);
    let shown = |q: Pt, t: f64| {
        let at = format!("({}, {}, {t})", q[0], q[1]);
        if !(0..2).all(|k| p.lo[k] <= q[k] && q[k] <= p.hi[k]) {
            return Some(format!("{at} lies outside space.bounds"));
        }
        box_violation(p, &Box3::new([q[0], q[1], t], [q[0], q[1], t]))
            .map(|n| format!("the footprint at {at} lies in obstacle `{n}`"))
    };
    for q in shape.defining_points() {
        for t in [a, 0.5 * (a + b), b] {
            if let Some(w) = shown(q, t) {
                return Some(w);
            }
        }
    }
    let Err((_, Some(bx))) = cover(p, shape, [a, b]) else {
        return None;
    };
    // the box lies in the obstacle, but the cover stops where boxes meet
    // the shape, often on its boundary: its middle or a corner the shape
    // certainly holds; the box's third coordinates lie in [a, b]
    let t = 0.5 * (bx.lo[2] + bx.hi[2]);
    if !(a <= t && t <= b) {
        return None;
    }
    let mid = [0.5 * (bx.lo[0] + bx.hi[0]), 0.5 * (bx.lo[1] + bx.hi[1])];
    let corners = [
        [bx.lo[0], bx.lo[1]],
        [bx.hi[0], bx.lo[1]],
        [bx.lo[0], bx.hi[1]],
        [bx.hi[0], bx.hi[1]],
    ];
    std::iter::once(mid)
        .chain(corners)
        .filter(|&q| shape.contains_point(q, 0.0, p.tolerance()))
        .find_map(|q| shown(q, t))
}

/// Is X_init / X_goal (`shape x extent`) certainly inside X_cstr?
pub fn set_inside(p: &Problem3, shape: &Shape, extent: Extent) -> Result<(), String> {
    cover_free(p, shape, p.extent_range(extent))
}

/// Is the closed segment `ab` of the plane inside the shape? Exactly for a
/// point set (both ends are the point), with margin for a region; a loop
/// in a curve-shaped set is not accepted (a curve holds no segment with
/// margin).
pub fn shape_holds_segment(shape: &Shape, a: Pt, b: Pt, tol: f64) -> bool {
    match shape {
        Shape::Point(q) => a == *q && b == *q,
        _ if shape.is_curve() => false,
        _ => shape.contains_segment(a, b, tol),
    }
}

/// The heading change of a loop piece, wrapped into (-P/2, P/2], and how
/// many periods were taken off; `None` when the piece turns by more than a
/// quarter period (its direction around the circle would be ambiguous).
fn wrapped(d: f64, period: f64) -> Option<(f64, i64)> {
    let w = (d / period).round();
    let r = d - w * period;
    (r.abs() <= 0.25 * period && w.abs() < 1e15).then_some((r, w as i64))
}

/// The degree of a heading loop (closed: the last vertex joins the first)
/// around the circle, and that it lies in X_init and, piece by piece, in
/// X_cstr. Each piece turns by less than a quarter period, so the degree is
/// exactly minus the number of whole periods the wrapping took off.
pub fn check_heading_loop(p: &Problem3, pts: &[P3]) -> Result<i64, String> {
    let Some(period) = p.period() else {
        return Err("a heading loop needs a heading axis".into());
    };
    if p.init.extent != Extent::Whole {
        return Err("X_init spans a heading interval, not the whole circle".into());
    }
    let n = pts.len();
    if n < 3 {
        return Err(format!("a heading loop needs at least 3 vertices, got {n}"));
    }
    if !pts.iter().flatten().all(|v| v.is_finite()) {
        return Err("the loop has a non-finite coordinate".into());
    }
    bounded(p, pts, "the loop")?;
    if let Some(v) = pts.iter().find(|v| !(p.lo[2] <= v[2] && v[2] <= p.hi[2])) {
        return Err(format!(
            "vertex {v:?} has a heading outside the axis bounds"
        ));
    }
    let tol = p.tolerance();
    let mut periods = 0i64;
    for i in 0..n {
        let (a, b) = (pts[i], pts[(i + 1) % n]);
        let Some((d, w)) = wrapped(b[2] - a[2], period) else {
            return Err(format!(
                "the piece from vertex {i} turns by more than a quarter period"
            ));
        };
        periods += w;
        if !shape_holds_segment(&p.init.shape, [a[0], a[1]], [b[0], b[1]], tol) {
            return Err(format!("the piece from vertex {i} leaves X_init"));
        }
        if !segment_free(p, a, [b[0], b[1], a[2] + d]) {
            return Err(format!(
                "the piece from vertex {i} ({a:?} to {b:?}) is not certainly inside X_cstr"
            ));
        }
    }
    let degree = -periods;
    if degree == 0 {
        return Err("the loop has heading degree 0".into());
    }
    Ok(degree)
}

/// Are a witness's vertices within the spec's operand bounds: (x, y)
/// within 1000 plane widths of the origin, the third coordinate within
/// 1000 spans of its axis (THEOREMS.md §7, "Rounding")?
fn bounded(p: &Problem3, pts: &[P3], what: &str) -> Result<(), String> {
    let mut bb = Aabb::empty();
    pts.iter().for_each(|v| bb.add([v[0], v[1]]));
    let third: Vec<f64> = pts.iter().map(|v| v[2]).collect();
    match crate::spec::too_far(&bb, &p.plane(), &format!("a vertex of {what}")).or_else(|| {
        crate::spec::time_too_far(&third, [p.lo[2], p.hi[2]], &format!("a vertex of {what}"))
    }) {
        Some(why) => Err(why),
        None => Ok(()),
    }
}

/// Is `v` outside the open box (on its boundary or beyond)?
fn not_inside_open(p: &Problem3, v: P3) -> bool {
    (0..3).any(|a| v[a] <= p.lo[a] || v[a] >= p.hi[a])
}

/// Does the sigma segment `ab` (time rising) lie certainly in X_viol? It
/// is cut at every break of every motion; on each piece, each obstacle
/// moves linearly, so the reference point's position relative to the
/// obstacle's shape moves along a segment, which must lie inside the
/// (inflated) shape while the obstacle exists.
pub fn sigma_segment_in_viol(p: &Problem3, a: P3, b: P3) -> Result<(), String> {
    let tol = p.tolerance();
    let r = match &p.footprint {
        Footprint3::Point => Some(0.0),
        Footprint3::Disc(r) => Some(*r),
        Footprint3::Polygon { pts, .. } => {
            (Region::new(pts.clone(), vec![]).side([0.0, 0.0]) == Side::Inside).then_some(0.0)
        }
    };
    let Some(r) = r else {
        return Err(
            "the footprint polygon does not hold its reference point, so a point inside an obstacle need not collide"
                .into(),
        );
    };
    let mut cuts = vec![a[2], b[2]];
    for ob in &p.obstacles {
        cuts.extend(ob.motion.breaks(a[2], b[2]));
    }
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let at = |t: f64| -> Pt {
        let s = (t - a[2]) / (b[2] - a[2]);
        [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]
    };
    for w in cuts.windows(2) {
        let (t0, t1) = (w[0], w[1]);
        let (u, v) = (at(t0), at(t1));
        let held = p.obstacles.iter().any(|ob| {
            if !ob.alive_throughout(t0, t1) {
                return false;
            }
            let (o0, o1) = (ob.motion.offset(t0), ob.motion.offset(t1));
            let ru = [u[0] - o0[0], u[1] - o0[1]];
            let rv = [v[0] - o1[0], v[1] - o1[1]];
            if r > 0.0 || !ob.shape.is_curve() {
                ob.shape.contains_segment_inflated(ru, rv, r, tol)
            } else {
                false
            }
        });
        if !held {
            return Err(format!(
                "the piece for t in [{t0}, {t1}] (from {u:?} to {v:?}) is not certainly inside one obstacle"
            ));
        }
    }
    Ok(())
}

/// The linking witness on a time axis: `loop_pts` in the slice `t0` lies in
/// X_init and X_cstr and winds `winding` != 0 times around `q`; `sigma`
/// rises strictly in time, passes through (q, t0), starts and ends outside
/// the open box, and lies certainly in X_viol. The closed curve sigma makes
/// with an arc outside the box then links the loop `winding` times, so the
/// loop does not contract in X_cstr (THEOREMS.md §7).
pub fn check_linking(
    p: &Problem3,
    loop_pts: &[Pt],
    t0: f64,
    q: Pt,
    winding: i64,
    sigma: &[P3],
) -> Result<(), String> {
    if p.third != Third::Time {
        return Err("a linking witness needs a time axis".into());
    }
    if p.init.extent != Extent::At(t0) {
        return Err(format!("X_init is not the slice t = {t0}"));
    }
    let n = loop_pts.len();
    if n < 3 || !loop_pts.iter().flatten().all(|v| v.is_finite()) {
        return Err("the loop needs at least 3 finite vertices".into());
    }
    let flat: Vec<P3> = loop_pts.iter().map(|v| [v[0], v[1], t0]).collect();
    bounded(p, &flat, "the loop")?;
    let tol = p.tolerance();
    for i in 0..n {
        let (a, b) = (loop_pts[i], loop_pts[(i + 1) % n]);
        if !shape_holds_segment(&p.init.shape, a, b, tol) {
            return Err(format!("the loop's piece from vertex {i} leaves X_init"));
        }
        if !segment_free(p, [a[0], a[1], t0], [b[0], b[1], t0]) {
            return Err(format!(
                "the loop's piece from vertex {i} is not certainly inside X_cstr"
            ));
        }
    }
    match winding_number(loop_pts, q) {
        Winding::Number(w) if w == winding && w != 0 => {}
        Winding::Number(w) => {
            return Err(format!(
                "the loop winds {w} times around {q:?}, not {winding} (and it must not be 0)"
            ));
        }
        Winding::OnCurve => return Err(format!("{q:?} lies on the loop")),
    }
    if sigma.len() < 2 || !sigma.iter().flatten().all(|v| v.is_finite()) {
        return Err("sigma needs at least 2 finite vertices".into());
    }
    // sigma may leave the box, but its vertices are operands of every
    // interpolation below: bounded as the spec's are (THEOREMS.md §7,
    // "Rounding"), else a cut time far inside a long piece rounds away
    bounded(p, sigma, "sigma")?;
    if let Some(i) = (1..sigma.len()).find(|&i| sigma[i][2] <= sigma[i - 1][2]) {
        return Err(format!(
            "sigma does not rise strictly in time at vertex {i} (t = {} after {})",
            sigma[i][2],
            sigma[i - 1][2]
        ));
    }
    let Some(at) = sigma.iter().position(|v| *v == [q[0], q[1], t0]) else {
        return Err(format!("sigma does not pass through ({q:?}, {t0})"));
    };
    // sigma must cross the slice there, not only touch it: an interior
    // vertex crosses (time rises strictly); an end vertex crosses only
    // where the closing arc leaves the box on the far side of the slice:
    // the first vertex on the low face (the arc comes from below), the
    // last on the high face. The last vertex on the low face (or the
    // first on the high face) has sigma and the arc on one side.
    let last = sigma.len() - 1;
    if (at == last && t0 <= p.lo[2]) || (at == 0 && t0 >= p.hi[2]) {
        return Err(format!(
            "sigma only touches the slice t = {t0} at its {} vertex ({q:?}, {t0}): from the {} end of the time axis the closing arc returns to the same side, so the loop is not linked",
            if at == 0 { "first" } else { "last" },
            if at == 0 { "high" } else { "low" },
        ));
    }
    if (at == 0 || at == last) && !(t0 <= p.lo[2] || t0 >= p.hi[2]) {
        // q winds inside a loop of the open plane box, so an end vertex at
        // (q, t0) is inside the open box unless t0 is an end of the axis;
        // the end test below refuses it anyway, this names why
        return Err(format!(
            "sigma ends at ({q:?}, {t0}), inside the open box: (point, at_time) must be an interior vertex of sigma, or an end on the face where sigma leaves the box"
        ));
    }
    for (end, v) in [("first", sigma[0]), ("last", sigma[sigma.len() - 1])] {
        if !not_inside_open(p, v) {
            return Err(format!(
                "sigma's {end} vertex {v:?} lies inside the open box: it must end on its boundary or beyond"
            ));
        }
    }
    for (i, w) in sigma.windows(2).enumerate() {
        sigma_segment_in_viol(p, w[0], w[1]).map_err(|e| format!("sigma segment {i}: {e}"))?;
    }
    Ok(())
}

/// A convex shape holding `s`: `s` itself when convex, the outer disc of an
/// annulus, the convex hull of a polygon's, polyline's or loop's vertices.
pub fn convex_cover(s: &Shape) -> Option<Shape> {
    if is_convex(s) {
        return Some(s.clone());
    }
    match s {
        Shape::Annulus { center, outer, .. } => Some(Shape::Disc {
            center: *center,
            radius: *outer,
        }),
        Shape::Polygon(r) => hull_polygon(&r.outer),
        Shape::Polyline(pts) | Shape::Loop(pts) => hull_polygon(pts),
        _ => None,
    }
}

/// Is the shape convex (as a set of the plane)? Polygons: no holes, and
/// every turn of the outline has one sign (exact orientation tests).
pub fn is_convex(s: &Shape) -> bool {
    match s {
        Shape::Point(_)
        | Shape::Segment(..)
        | Shape::Rect { .. }
        | Shape::Disc { .. }
        | Shape::Capsule { .. } => true,
        Shape::Polygon(r) => {
            if !r.holes.is_empty() {
                return false;
            }
            let n = r.outer.len();
            let (mut pos, mut neg) = (false, false);
            for i in 0..n {
                let (a, b, c) = (r.outer[i], r.outer[(i + 1) % n], r.outer[(i + 2) % n]);
                let o = robust::orient2d(
                    robust::Coord { x: a[0], y: a[1] },
                    robust::Coord { x: b[0], y: b[1] },
                    robust::Coord { x: c[0], y: c[1] },
                );
                pos |= o > 0.0;
                neg |= o < 0.0;
            }
            !(pos && neg)
        }
        _ => false,
    }
}

/// Is the set convex in the chart (x, y, third) and so contractible in
/// itself? A convex shape times a slice, a heading interval, or the whole
/// time axis; never the whole heading circle.
pub fn set_is_convex(p: &Problem3, s: &Shape, e: Extent) -> bool {
    let third_ok = match e {
        Extent::At(_) => true,
        // a closed heading interval as long as the period is the whole
        // circle (its ends meet): only a shorter one is an arc, shorter
        // than the axis's period and than the true 2 pi (the footprint
        // turns by the true angle; the bounds may differ from 2 pi by
        // PERIOD_SLACK), with room for the rounding of b - a
        Extent::Interval([a, b]) => p.period().is_none_or(|period| {
            b - a < period.min(std::f64::consts::TAU) - 2.0 * crate::spec::PERIOD_SLACK
        }),
        Extent::Whole => p.third == Third::Time,
    };
    third_ok && is_convex(s)
}

/// The lift of X_init (a slice t0) to `t1`: the tube `shape x [t0, t1]`
/// and a convex cover of the shape at t1 lie in X_cstr, so every loop of
/// X_init slides up the tube and shrinks in the cover: X_init is
/// contractible in X_cstr.
pub fn check_lift(p: &Problem3, t1: f64) -> Result<(), String> {
    if p.third != Third::Time {
        return Err("a lift needs a time axis".into());
    }
    let Extent::At(t0) = p.init.extent else {
        return Err("a lift needs X_init in one time slice (at_time)".into());
    };
    if !(t1.is_finite() && t0 <= t1 && t1 <= p.hi[2]) {
        return Err(format!("the lift time {t1} is not in [{t0}, {}]", p.hi[2]));
    }
    let Some(cover) = convex_cover(&p.init.shape) else {
        return Err(format!(
            "no convex cover is known for a {} X_init",
            p.init.shape.kind()
        ));
    };
    cover_free(p, &p.init.shape, [t0, t1]).map_err(|e| format!("the tube: {e}"))?;
    cover_free(p, &cover, [t1, t1]).map_err(|e| format!("the convex cover at t = {t1}: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The shortcuts of the cell predicates imply what the exact tests
    /// they skip would say, so the cells are the same: on random
    /// rectangles and random footprint hulls around them,
    /// - `separated` only when the exact distance exceeds the gap;
    /// - `deep_inside` only for points the rectangle's region holds (the
    ///   exact distance to any hull through them is 0);
    /// - corners `deep_inside` by tol only for boxes `contains_box` holds;
    /// - `contains_box` only for boxes inside the shape's box.
    #[test]
    fn the_shortcuts_imply_the_exact_answers() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut seps, mut deeps, mut boxes) = (0, 0, 0);
        for _ in 0..4000 {
            let ob = Shape::rect(
                [rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)],
                [rng.random_range(0.5..5.0), rng.random_range(0.5..3.0)],
                rng.random_range(-3.2..3.2),
            );
            // a rotated 4.4 x 1.8 footprint at the corners of a small box
            let a = rng.random_range(-3.2..3.2);
            let piece = [[-2.2, -0.9], [2.2, -0.9], [2.2, 0.9], [-2.2, 0.9]];
            let turned: Vec<Pt> = piece.iter().map(|v| rot(*v, a)).collect();
            let c = [rng.random_range(-9.0..9.0), rng.random_range(-9.0..9.0)];
            let h = rng.random_range(0.01..0.3);
            let cell = Aabb::new(c, [c[0] + h, c[1] + h]);
            let mut all = Vec::new();
            for k in cell.corners() {
                for w in &turned {
                    all.push([k[0] + w[0], k[1] + w[1]]);
                }
            }
            let gap = rng.random_range(0.0..0.5);
            let hull = hull_polygon(&all).expect("a hull");
            let exact = ob.dist_shape(&hull);
            if separated(&ob, &all, &turned, gap) {
                seps += 1;
                assert!(
                    exact > gap,
                    "separated, but the distance is {exact} <= {gap}"
                );
            }
            if all.iter().any(|q| deep_inside(&ob, *q, 0.0)) {
                deeps += 1;
                assert_eq!(exact, 0.0);
            }
            let tol = 1e-9 * 10.0;
            let probe = Aabb::new(c, [c[0] + h, c[1] + h]);
            if probe.corners().iter().all(|k| deep_inside(&ob, *k, tol)) {
                boxes += 1;
                assert!(ob.contains_box(&probe, 0.0, tol));
            }
            if ob.contains_box(&probe, 0.0, tol) {
                assert!(ob.bbox().contains_box(&probe));
            }
        }
        // each shortcut was taken, and left the exact test to some cases
        assert!(seps > 500 && seps < 4000, "{seps}");
        assert!(deeps > 100 && deeps < 4000, "{deeps}");
        assert!(boxes > 10, "{boxes}");
    }
}
