//! Exact-where-it-matters planar geometry: shapes of the spec, distances
//! between them and axis-aligned boxes (grid cells), conservative containment,
//! and exact winding numbers.
//!
//! Sign decisions (does a segment cross another, which side of a line, is a
//! point inside a polygon) use robust predicates (`robust::orient2d`, geo's
//! robust kernel); metric distances between segments come from parry2d.
//! Every "certainly" predicate keeps an explicit margin `tol` so that the
//! rounding of distance computations (far below `tol`) cannot flip it.

mod winding;

pub use winding::{Winding, winding_number};

use geo::{Coord, LineString, Polygon};
use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::shape::Segment;

/// A point `[a0, a1]` in axis order.
pub type Pt = [f64; 2];

/// A closed axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub lo: Pt,
    pub hi: Pt,
}

impl Aabb {
    pub fn new(lo: Pt, hi: Pt) -> Self {
        Aabb { lo, hi }
    }
    pub fn empty() -> Self {
        Aabb {
            lo: [f64::INFINITY; 2],
            hi: [f64::NEG_INFINITY; 2],
        }
    }
    pub fn add(&mut self, p: Pt) {
        for (k, v) in p.iter().enumerate() {
            self.lo[k] = self.lo[k].min(*v);
            self.hi[k] = self.hi[k].max(*v);
        }
    }
    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb {
            lo: [self.lo[0].min(o.lo[0]), self.lo[1].min(o.lo[1])],
            hi: [self.hi[0].max(o.hi[0]), self.hi[1].max(o.hi[1])],
        }
    }
    pub fn inflate(&self, r: f64) -> Aabb {
        Aabb {
            lo: [self.lo[0] - r, self.lo[1] - r],
            hi: [self.hi[0] + r, self.hi[1] + r],
        }
    }
    pub fn intersects(&self, o: &Aabb) -> bool {
        self.lo[0] <= o.hi[0]
            && o.lo[0] <= self.hi[0]
            && self.lo[1] <= o.hi[1]
            && o.lo[1] <= self.hi[1]
    }
    /// `o` lies inside this closed box.
    pub fn contains_box(&self, o: &Aabb) -> bool {
        self.lo[0] <= o.lo[0]
            && o.hi[0] <= self.hi[0]
            && self.lo[1] <= o.lo[1]
            && o.hi[1] <= self.hi[1]
    }
    pub fn contains(&self, p: Pt) -> bool {
        self.lo[0] <= p[0] && p[0] <= self.hi[0] && self.lo[1] <= p[1] && p[1] <= self.hi[1]
    }
    pub fn center(&self) -> Pt {
        [
            0.5 * (self.lo[0] + self.hi[0]),
            0.5 * (self.lo[1] + self.hi[1]),
        ]
    }
    pub fn corners(&self) -> [Pt; 4] {
        [
            self.lo,
            [self.hi[0], self.lo[1]],
            self.hi,
            [self.lo[0], self.hi[1]],
        ]
    }
    pub fn half_diagonal(&self) -> f64 {
        0.5 * ((self.hi[0] - self.lo[0]).hypot(self.hi[1] - self.lo[1]))
    }
    /// Distance from a point to the closed box (0 inside).
    pub fn dist_point(&self, p: Pt) -> f64 {
        let dx = (self.lo[0] - p[0]).max(0.0).max(p[0] - self.hi[0]);
        let dy = (self.lo[1] - p[1]).max(0.0).max(p[1] - self.hi[1]);
        dx.hypot(dy)
    }
    /// Largest distance from a point to a point of the box.
    pub fn max_dist_point(&self, p: Pt) -> f64 {
        self.corners()
            .iter()
            .map(|c| dist(*c, p))
            .fold(0.0, f64::max)
    }
    pub fn is_finite(&self) -> bool {
        self.lo.iter().chain(self.hi.iter()).all(|v| v.is_finite())
    }
}

pub fn dist(a: Pt, b: Pt) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Distance from point `p` to the closed segment `ab`.
pub fn dist_point_segment(p: Pt, a: Pt, b: Pt) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    if l2 == 0.0 {
        return dist(p, a);
    }
    let t = (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0);
    dist(p, [a[0] + t * d[0], a[1] + t * d[1]])
}

fn orient(a: Pt, b: Pt, c: Pt) -> f64 {
    robust::orient2d(
        robust::Coord { x: a[0], y: a[1] },
        robust::Coord { x: b[0], y: b[1] },
        robust::Coord { x: c[0], y: c[1] },
    )
}

fn on_segment(p: Pt, a: Pt, b: Pt) -> bool {
    p[0] >= a[0].min(b[0])
        && p[0] <= a[0].max(b[0])
        && p[1] >= a[1].min(b[1])
        && p[1] <= a[1].max(b[1])
}

/// Do the closed segments `ab` and `cd` share a point? Exact (robust orientation).
pub fn segments_intersect(a: Pt, b: Pt, c: Pt, d: Pt) -> bool {
    let d1 = orient(c, d, a);
    let d2 = orient(c, d, b);
    let d3 = orient(a, b, c);
    let d4 = orient(a, b, d);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on_segment(a, c, d))
        || (d2 == 0.0 && on_segment(b, c, d))
        || (d3 == 0.0 && on_segment(c, a, b))
        || (d4 == 0.0 && on_segment(d, a, b))
}

/// Distance between closed segments: exactly 0 when they meet (robust test),
/// else parry2d's segment-segment distance.
pub fn dist_segment_segment(a: Pt, b: Pt, c: Pt, d: Pt) -> f64 {
    if segments_intersect(a, b, c, d) {
        return 0.0;
    }
    if a == b {
        return dist_point_segment(a, c, d);
    }
    if c == d {
        return dist_point_segment(c, a, b);
    }
    let s1 = Segment::new(Vector::new(a[0], a[1]), Vector::new(b[0], b[1]));
    let s2 = Segment::new(Vector::new(c[0], c[1]), Vector::new(d[0], d[1]));
    let pd = parry2d_f64::query::details::distance_segment_segment(&Pose::IDENTITY, &s1, &s2);
    // parry's closest points are exact up to rounding; never report more than
    // the endpoint distances (which are exact minima over a superset of pairs).
    let ends = dist_point_segment(a, c, d)
        .min(dist_point_segment(b, c, d))
        .min(dist_point_segment(c, a, b))
        .min(dist_point_segment(d, a, b));
    if pd.is_finite() { pd.min(ends) } else { ends }
}

/// Where a point lies relative to a region.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Inside,
    Boundary,
    Outside,
}

/// A filled polygon with holes, prepared for queries.
#[derive(Debug, Clone)]
pub struct Region {
    pub outer: Vec<Pt>,
    pub holes: Vec<Vec<Pt>>,
    poly: Polygon<f64>,
    bbox: Aabb,
    /// No holes and a convex outline (decided with robust orientation).
    convex: bool,
}

impl Region {
    pub fn new(outer: Vec<Pt>, holes: Vec<Vec<Pt>>) -> Self {
        let ring = |pts: &[Pt]| {
            LineString::from(
                pts.iter()
                    .map(|p| Coord { x: p[0], y: p[1] })
                    .collect::<Vec<_>>(),
            )
        };
        let poly = Polygon::new(ring(&outer), holes.iter().map(|h| ring(h)).collect());
        let mut bbox = Aabb::empty();
        for p in &outer {
            bbox.add(*p);
        }
        let n = outer.len();
        let turns: Vec<f64> = (0..n)
            .map(|i| orient(outer[i], outer[(i + 1) % n], outer[(i + 2) % n]))
            .collect();
        let convex = holes.is_empty()
            && (turns.iter().all(|t| *t >= 0.0) || turns.iter().all(|t| *t <= 0.0));
        Region {
            outer,
            holes,
            poly,
            bbox,
            convex,
        }
    }
    /// No holes and a convex outline (robust orientation tests).
    pub fn is_convex(&self) -> bool {
        self.convex
    }

    /// Convex pieces whose union is the region (no holes): the region
    /// itself when convex, else the triangles of an ear-clipping.
    pub fn convex_pieces(&self) -> Vec<Vec<Pt>> {
        use geo::TriangulateEarcut;
        if self.convex {
            return vec![self.outer.clone()];
        }
        self.poly
            .earcut_triangles()
            .iter()
            .map(|t| t.to_array().iter().map(|c| [c.x, c.y]).collect())
            .collect()
    }

    pub fn geo(&self) -> &Polygon<f64> {
        &self.poly
    }
    /// Exact point location (geo's robust kernel).
    pub fn side(&self, p: Pt) -> Side {
        use geo::coordinate_position::{CoordPos, CoordinatePosition};
        if !self.bbox.contains(p) {
            return Side::Outside;
        }
        match self.poly.coordinate_position(&Coord { x: p[0], y: p[1] }) {
            CoordPos::Inside => Side::Inside,
            CoordPos::OnBoundary => Side::Boundary,
            CoordPos::Outside => Side::Outside,
        }
    }
    /// Every boundary edge, outer ring and holes.
    pub fn edges(&self) -> impl Iterator<Item = (Pt, Pt)> + '_ {
        std::iter::once(&self.outer)
            .chain(self.holes.iter())
            .flat_map(|ring| (0..ring.len()).map(move |i| (ring[i], ring[(i + 1) % ring.len()])))
    }
    fn boundary_dist_point(&self, p: Pt) -> f64 {
        self.edges()
            .map(|(a, b)| dist_point_segment(p, a, b))
            .fold(f64::INFINITY, f64::min)
    }
    /// Distance from a point (0 inside or on the boundary).
    pub fn dist_point(&self, p: Pt) -> f64 {
        match self.side(p) {
            Side::Outside => self.boundary_dist_point(p),
            _ => 0.0,
        }
    }
}

fn box_edges(b: &Aabb) -> [(Pt, Pt); 4] {
    let c = b.corners();
    [(c[0], c[1]), (c[1], c[2]), (c[2], c[3]), (c[3], c[0])]
}

/// A shape of the spec (SPEC-FORMAT.md "Shapes"), validated.
#[derive(Debug, Clone)]
pub enum Shape {
    Point(Pt),
    Segment(Pt, Pt),
    Polyline(Vec<Pt>),
    /// A simple closed curve (not a region).
    Loop(Vec<Pt>),
    Rect {
        center: Pt,
        size: Pt,
        angle: f64,
        region: Region,
    },
    Disc {
        center: Pt,
        radius: f64,
    },
    Capsule {
        a: Pt,
        b: Pt,
        radius: f64,
    },
    Polygon(Region),
    Annulus {
        center: Pt,
        inner: f64,
        outer: f64,
    },
    Union(Vec<Shape>),
}

/// The elementary pieces distances are computed between.
enum Atom<'a> {
    /// All points within `r` of segment `ab` (a point when a == b).
    Seg(Pt, Pt, f64),
    Poly(&'a Region),
    Ann(Pt, f64, f64),
}

impl Shape {
    pub fn rect(center: Pt, size: Pt, angle: f64) -> Shape {
        let (s, c) = angle.sin_cos();
        let (hx, hy) = (0.5 * size[0], 0.5 * size[1]);
        let corner = |u: f64, v: f64| [center[0] + c * u - s * v, center[1] + s * u + c * v];
        let pts = if angle == 0.0 {
            vec![
                [center[0] - hx, center[1] - hy],
                [center[0] + hx, center[1] - hy],
                [center[0] + hx, center[1] + hy],
                [center[0] - hx, center[1] + hy],
            ]
        } else {
            vec![
                corner(-hx, -hy),
                corner(hx, -hy),
                corner(hx, hy),
                corner(-hx, hy),
            ]
        };
        Shape::Rect {
            center,
            size,
            angle,
            region: Region::new(pts, vec![]),
        }
    }

    pub fn kind(&self) -> &'static str {
        match self {
            Shape::Point(_) => "point",
            Shape::Segment(..) => "segment",
            Shape::Polyline(_) => "polyline",
            Shape::Loop(_) => "loop",
            Shape::Rect { .. } => "rect",
            Shape::Disc { .. } => "disc",
            Shape::Capsule { .. } => "capsule",
            Shape::Polygon(_) => "polygon",
            Shape::Annulus { .. } => "annulus",
            Shape::Union(_) => "union",
        }
    }

    fn atoms<'a>(&'a self, out: &mut Vec<Atom<'a>>) {
        match self {
            Shape::Point(p) => out.push(Atom::Seg(*p, *p, 0.0)),
            Shape::Segment(a, b) => out.push(Atom::Seg(*a, *b, 0.0)),
            Shape::Polyline(pts) => {
                for w in pts.windows(2) {
                    out.push(Atom::Seg(w[0], w[1], 0.0));
                }
            }
            Shape::Loop(pts) => {
                for i in 0..pts.len() {
                    out.push(Atom::Seg(pts[i], pts[(i + 1) % pts.len()], 0.0));
                }
            }
            Shape::Rect { region, .. } | Shape::Polygon(region) => out.push(Atom::Poly(region)),
            Shape::Disc { center, radius } => out.push(Atom::Seg(*center, *center, *radius)),
            Shape::Capsule { a, b, radius } => out.push(Atom::Seg(*a, *b, *radius)),
            Shape::Annulus {
                center,
                inner,
                outer,
            } => out.push(Atom::Ann(*center, *inner, *outer)),
            Shape::Union(parts) => {
                for p in parts {
                    p.atoms(out);
                }
            }
        }
    }

    /// True for points, segments, polylines and loops (and unions of them).
    pub fn is_curve(&self) -> bool {
        match self {
            Shape::Point(_) | Shape::Segment(..) | Shape::Polyline(_) | Shape::Loop(_) => true,
            Shape::Union(parts) => parts.iter().all(|p| p.is_curve()),
            _ => false,
        }
    }

    /// Bounding box (closed, slightly enlarged for rotated shapes).
    pub fn bbox(&self) -> Aabb {
        let mut b = Aabb::empty();
        match self {
            Shape::Point(p) => b.add(*p),
            Shape::Segment(p, q) => {
                b.add(*p);
                b.add(*q);
            }
            Shape::Polyline(pts) | Shape::Loop(pts) => pts.iter().for_each(|p| b.add(*p)),
            Shape::Rect { region, .. } | Shape::Polygon(region) => {
                region.outer.iter().for_each(|p| b.add(*p))
            }
            Shape::Disc { center, radius } => {
                b.add(*center);
                b = b.inflate(*radius);
            }
            Shape::Capsule { a, b: q, radius } => {
                b.add(*a);
                b.add(*q);
                b = b.inflate(*radius);
            }
            Shape::Annulus { center, outer, .. } => {
                b.add(*center);
                b = b.inflate(*outer);
            }
            Shape::Union(parts) => {
                for p in parts {
                    b = b.union(&p.bbox());
                }
            }
        }
        b
    }

    /// Points that lie exactly on the shape (vertices, centres), used as
    /// witnesses and as representative points of each connected part.
    pub fn defining_points(&self) -> Vec<Pt> {
        match self {
            Shape::Point(p) => vec![*p],
            Shape::Segment(a, b) => vec![*a, *b],
            Shape::Polyline(pts) | Shape::Loop(pts) => pts.clone(),
            Shape::Rect { center, .. } => vec![*center],
            Shape::Polygon(r) => r.outer.clone(),
            Shape::Disc { center, .. } => vec![*center],
            Shape::Capsule { a, b, .. } => vec![*a, *b],
            Shape::Annulus {
                center,
                inner,
                outer,
            } => vec![[center[0] + 0.5 * (inner + outer), center[1]]],
            Shape::Union(parts) => parts.iter().flat_map(|p| p.defining_points()).collect(),
        }
    }

    /// Distance from the closed box to the shape (0 when they meet).
    pub fn dist_box(&self, b: &Aabb) -> f64 {
        let mut atoms = Vec::new();
        self.atoms(&mut atoms);
        atoms
            .iter()
            .map(|a| atom_dist_box(a, b))
            .fold(f64::INFINITY, f64::min)
    }

    /// Distance between two shapes (0 when they meet).
    pub fn dist_shape(&self, other: &Shape) -> f64 {
        let (mut a1, mut a2) = (Vec::new(), Vec::new());
        self.atoms(&mut a1);
        other.atoms(&mut a2);
        let mut best = f64::INFINITY;
        for x in &a1 {
            for y in &a2 {
                best = best.min(atom_dist(x, y));
            }
        }
        best
    }

    /// Signed distance from a point to the shape: positive outside, negative
    /// inside a region (minus the depth to the nearest atom's boundary), and
    /// the plain distance for curves. For a union the inside depth is that of
    /// the deepest part; the sign is exact, the magnitude is what simulators
    /// use to shape a constraint value.
    pub fn signed_dist_point(&self, p: Pt) -> f64 {
        let mut atoms = Vec::new();
        self.atoms(&mut atoms);
        atoms
            .iter()
            .map(|a| match a {
                Atom::Seg(s, e, rr) => dist_point_segment(p, *s, *e) - rr,
                Atom::Poly(reg) => match reg.side(p) {
                    Side::Outside => reg.boundary_dist_point(p),
                    _ => -reg.boundary_dist_point(p),
                },
                Atom::Ann(c, ri, ro) => {
                    let d = dist(p, *c);
                    (ri - d).max(d - ro)
                }
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Distance from the closed segment `ab` to the shape (0 when they meet).
    pub fn dist_segment(&self, a: Pt, b: Pt) -> f64 {
        self.dist_shape(&Shape::Segment(a, b))
    }

    /// Distance from a point to the shape (0 inside).
    pub fn dist_point(&self, p: Pt) -> f64 {
        self.dist_box(&Aabb::new(p, p))
    }

    /// Is `p` certainly in the shape inflated by `r`? A defining point
    /// counts exactly; any other point needs depth `tol`.
    pub fn contains_point(&self, p: Pt, r: f64, tol: f64) -> bool {
        if self.defining_points().contains(&p) {
            return true;
        }
        let mut atoms = Vec::new();
        self.atoms(&mut atoms);
        atoms.iter().any(|a| match a {
            Atom::Seg(s, e, rr) => dist_point_segment(p, *s, *e) <= rr + r - tol,
            Atom::Poly(reg) => match reg.side(p) {
                Side::Inside => reg.boundary_dist_point(p) > tol || r > 2.0 * tol,
                Side::Boundary => r > 2.0 * tol,
                Side::Outside => reg.boundary_dist_point(p) <= r - tol,
            },
            Atom::Ann(c, ri, ro) => {
                let d = dist(p, *c);
                d <= ro + r - tol && (ri - r <= 0.0 || d >= ri - r + tol)
            }
        })
    }

    /// Is the closed box certainly inside the shape inflated by `r`?
    /// Conservative: `false` may be wrong, `true` is not.
    pub fn contains_box(&self, b: &Aabb, r: f64, tol: f64) -> bool {
        let mut atoms = Vec::new();
        self.atoms(&mut atoms);
        atoms.iter().any(|a| atom_contains_box(a, b, r, tol))
    }

    /// For a cell `b` on the border of the space box `bounds`: is `b ∩ bounds`
    /// certainly inside the shape inflated by `r`? The part of `b` outside
    /// the box is outside X_cstr anyway. A polygon edge lying on a line of the
    /// box may touch the cell: it meets the clipped cell only on the cell's
    /// own boundary, so an obstacle flush with the box border still covers
    /// the cells along it (conservative otherwise, like [`Self::contains_box`]).
    pub fn contains_box_within(&self, b: &Aabb, r: f64, tol: f64, bounds: &Aabb) -> bool {
        let bc = Aabb::new(
            [b.lo[0].max(bounds.lo[0]), b.lo[1].max(bounds.lo[1])],
            [b.hi[0].min(bounds.hi[0]), b.hi[1].min(bounds.hi[1])],
        );
        if !(bc.lo[0] < bc.hi[0] && bc.lo[1] < bc.hi[1]) {
            return false;
        }
        let on_box_line = |u: Pt, v: Pt| {
            (0..2).any(|a| (u[a] == v[a]) && (u[a] == bounds.lo[a] || u[a] == bounds.hi[a]))
        };
        let mut atoms = Vec::new();
        self.atoms(&mut atoms);
        atoms.iter().any(|a| match a {
            // the polygon's boundary misses the open clipped cell, whose
            // centre is inside: the open cell is inside, so is its closure
            Atom::Poly(reg) => {
                reg.side(bc.center()) == Side::Inside
                    && reg
                        .edges()
                        .all(|(u, v)| on_box_line(u, v) || seg_box_dist(u, v, &bc) > tol)
            }
            _ => atom_contains_box(a, &bc, r, tol),
        })
    }

    /// Does the closed segment `pq` lie inside the shape, with margin `tol`?
    /// Used to verify witness loops; regions only (a curve contains no segment
    /// with margin).
    pub fn contains_segment(&self, p: Pt, q: Pt, tol: f64) -> bool {
        self.contains_segment_inflated(p, q, 0.0, tol)
    }

    /// Does the closed segment `pq` lie inside the shape inflated by `r`, with margin `tol`?
    pub fn contains_segment_inflated(&self, p: Pt, q: Pt, r: f64, tol: f64) -> bool {
        self.contains_segment_depth(p, q, r, tol, 0)
    }

    fn contains_segment_depth(&self, p: Pt, q: Pt, r: f64, tol: f64, depth: u32) -> bool {
        let mut atoms = Vec::new();
        self.atoms(&mut atoms);
        if atoms.iter().any(|a| atom_contains_segment(a, p, q, r, tol)) {
            return true;
        }
        if atoms.len() > 1 && depth < 12 {
            let m = [0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1])];
            return self.contains_segment_depth(p, m, r, tol, depth + 1)
                && self.contains_segment_depth(m, q, r, tol, depth + 1);
        }
        false
    }
}

fn atom_contains_segment(a: &Atom, p: Pt, q: Pt, r: f64, tol: f64) -> bool {
    match a {
        Atom::Seg(s, e, rr) => {
            let rad = rr + r;
            rad > 0.0
                && dist_point_segment(p, *s, *e) <= rad - tol
                && dist_point_segment(q, *s, *e) <= rad - tol
        }
        Atom::Poly(reg) => {
            let exact = reg.side(p) == Side::Inside
                && reg.side(q) == Side::Inside
                && reg
                    .edges()
                    .all(|(u, v)| dist_segment_segment(p, q, u, v) > tol);
            // an inflated convex region (rect) is convex: its endpoints suffice
            exact
                || (r > 0.0
                    && reg.convex
                    && reg.dist_point(p) <= r - tol
                    && reg.dist_point(q) <= r - tol)
        }
        Atom::Ann(c, ri, ro) => {
            let (ri, ro) = (ri - r, ro + r);
            dist(p, *c) <= ro - tol
                && dist(q, *c) <= ro - tol
                && (ri <= 0.0 || dist_point_segment(*c, p, q) >= ri + tol)
        }
    }
}

fn atom_contains_box(a: &Atom, b: &Aabb, r: f64, tol: f64) -> bool {
    let corners = b.corners();
    match a {
        Atom::Seg(s, e, rr) => {
            let rad = rr + r;
            rad > 0.0
                && corners
                    .iter()
                    .all(|c| dist_point_segment(*c, *s, *e) <= rad - tol)
        }
        Atom::Poly(reg) => {
            let exact = corners.iter().all(|c| reg.side(*c) == Side::Inside)
                && reg.edges().all(|(u, v)| seg_box_dist(u, v, b) > tol);
            if exact {
                return true;
            }
            if r <= 0.0 {
                return false;
            }
            // Inflated: the ball around the centre covering the box fits.
            let c = b.center();
            reg.dist_point(c) + b.half_diagonal() <= r - tol
        }
        Atom::Ann(c, ri, ro) => {
            let (ri, ro) = (ri - r, ro + r);
            b.max_dist_point(*c) <= ro - tol && (ri <= 0.0 || b.dist_point(*c) >= ri + tol)
        }
    }
}

/// Distance from a closed segment to a closed box.
fn seg_box_dist(p: Pt, q: Pt, b: &Aabb) -> f64 {
    if b.contains(p) || b.contains(q) {
        return 0.0;
    }
    box_edges(b)
        .iter()
        .map(|(u, v)| dist_segment_segment(p, q, *u, *v))
        .fold(f64::INFINITY, f64::min)
}

fn region_box_dist(reg: &Region, b: &Aabb) -> f64 {
    let c = b.corners()[0];
    if reg.side(c) != Side::Outside {
        return 0.0;
    }
    if reg.outer.first().is_some_and(|p| b.contains(*p)) {
        return 0.0;
    }
    reg.edges()
        .map(|(u, v)| seg_box_dist(u, v, b))
        .fold(f64::INFINITY, f64::min)
}

/// Range [lo, hi] of distances from `c` over the atom.
fn dist_range_atom(a: &Atom, c: Pt) -> (f64, f64) {
    match a {
        Atom::Seg(s, e, rr) => (
            (dist_point_segment(c, *s, *e) - rr).max(0.0),
            dist(c, *s).max(dist(c, *e)) + rr,
        ),
        Atom::Poly(reg) => (
            reg.dist_point(c),
            reg.outer.iter().map(|p| dist(*p, c)).fold(0.0, f64::max),
        ),
        Atom::Ann(c2, ri, ro) => {
            let d = dist(c, *c2);
            let lo = if d < *ri {
                ri - d
            } else if d <= *ro {
                0.0
            } else {
                d - ro
            };
            (lo, d + ro)
        }
    }
}

fn annulus_gap(lo: f64, hi: f64, ri: f64, ro: f64) -> f64 {
    if hi < ri {
        ri - hi
    } else if lo > ro {
        lo - ro
    } else {
        0.0
    }
}

fn atom_dist_box(a: &Atom, b: &Aabb) -> f64 {
    match a {
        Atom::Seg(s, e, rr) => (seg_box_dist(*s, *e, b) - rr).max(0.0),
        Atom::Poly(reg) => region_box_dist(reg, b),
        Atom::Ann(c, ri, ro) => annulus_gap(b.dist_point(*c), b.max_dist_point(*c), *ri, *ro),
    }
}

fn atom_dist(x: &Atom, y: &Atom) -> f64 {
    match (x, y) {
        (Atom::Seg(a, b, r1), Atom::Seg(c, d, r2)) => {
            (dist_segment_segment(*a, *b, *c, *d) - r1 - r2).max(0.0)
        }
        (Atom::Seg(a, b, r), Atom::Poly(reg)) | (Atom::Poly(reg), Atom::Seg(a, b, r)) => {
            let d = if reg.side(*a) != Side::Outside || reg.side(*b) != Side::Outside {
                0.0
            } else {
                reg.edges()
                    .map(|(u, v)| dist_segment_segment(*a, *b, u, v))
                    .fold(f64::INFINITY, f64::min)
            };
            (d - r).max(0.0)
        }
        (Atom::Poly(p), Atom::Poly(q)) => {
            if p.outer.iter().any(|v| q.side(*v) != Side::Outside)
                || q.outer.iter().any(|v| p.side(*v) != Side::Outside)
            {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for (a, b) in p.edges() {
                for (c, d) in q.edges() {
                    best = best.min(dist_segment_segment(a, b, c, d));
                }
            }
            best
        }
        (Atom::Ann(c, ri, ro), other) | (other, Atom::Ann(c, ri, ro)) => {
            let (lo, hi) = dist_range_atom(other, *c);
            annulus_gap(lo, hi, *ri, *ro)
        }
    }
}

impl Shape {
    /// The shape moved by `d`.
    pub fn translated(&self, d: Pt) -> Shape {
        let mv = |p: &Pt| [p[0] + d[0], p[1] + d[1]];
        let mvs = |v: &[Pt]| v.iter().map(mv).collect::<Vec<Pt>>();
        match self {
            Shape::Point(p) => Shape::Point(mv(p)),
            Shape::Segment(a, b) => Shape::Segment(mv(a), mv(b)),
            Shape::Polyline(v) => Shape::Polyline(mvs(v)),
            Shape::Loop(v) => Shape::Loop(mvs(v)),
            Shape::Rect {
                center,
                size,
                angle,
                ..
            } => Shape::rect(mv(center), *size, *angle),
            Shape::Disc { center, radius } => Shape::Disc {
                center: mv(center),
                radius: *radius,
            },
            Shape::Capsule { a, b, radius } => Shape::Capsule {
                a: mv(a),
                b: mv(b),
                radius: *radius,
            },
            Shape::Polygon(r) => Shape::Polygon(Region::new(
                mvs(&r.outer),
                r.holes.iter().map(|h| mvs(h)).collect(),
            )),
            Shape::Annulus {
                center,
                inner,
                outer,
            } => Shape::Annulus {
                center: mv(center),
                inner: *inner,
                outer: *outer,
            },
            Shape::Union(parts) => Shape::Union(parts.iter().map(|s| s.translated(d)).collect()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box() -> Aabb {
        Aabb::new([0.0, 0.0], [1.0, 1.0])
    }

    #[test]
    fn disc_box_distances() {
        let d = Shape::Disc {
            center: [3.0, 0.5],
            radius: 1.0,
        };
        assert!((d.dist_box(&unit_box()) - 1.0).abs() < 1e-12);
        assert!(!d.contains_box(&unit_box(), 0.0, 1e-9));
        assert!(d.contains_box(&unit_box(), 2.5, 1e-9));
    }

    #[test]
    fn polygon_with_hole_contains_and_distance() {
        let sq = |lo: f64, hi: f64| vec![[lo, lo], [hi, lo], [hi, hi], [lo, hi]];
        let p = Shape::Polygon(Region::new(sq(-10.0, 10.0), vec![sq(-1.0, 1.0)]));
        let inside = Aabb::new([2.0, 2.0], [3.0, 3.0]);
        assert!(p.contains_box(&inside, 0.0, 1e-9));
        assert_eq!(p.dist_box(&inside), 0.0);
        // a box inside the hole: outside the polygon, at distance 0.5
        let hole = Aabb::new([-0.5, -0.5], [0.5, 0.5]);
        assert!(!p.contains_box(&hole, 0.0, 1e-9));
        assert!((p.dist_box(&hole) - 0.5).abs() < 1e-12);
        // a box containing the whole hole is not inside
        let around = Aabb::new([-2.0, -2.0], [2.0, 2.0]);
        assert!(!p.contains_box(&around, 0.0, 1e-9));
    }

    #[test]
    fn annulus_distances() {
        let a = Shape::Annulus {
            center: [0.0, 0.0],
            inner: 2.0,
            outer: 3.0,
        };
        assert!((a.dist_point([0.5, 0.0]) - 1.5).abs() < 1e-12);
        assert!((a.dist_point([5.0, 0.0]) - 2.0).abs() < 1e-12);
        assert_eq!(a.dist_point([2.5, 0.0]), 0.0);
        assert!(!a.contains_segment([2.5, 0.0], [0.0, 2.5], 1e-9));
        assert!(a.contains_segment([2.5, 0.0], [2.4, 0.3], 1e-9));
        let disc = Shape::Disc {
            center: [0.0, 0.0],
            radius: 1.0,
        };
        assert!((a.dist_shape(&disc) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn segment_distances_are_exact_zero_on_touch() {
        assert_eq!(
            dist_segment_segment([0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]),
            0.0
        );
        assert_eq!(
            dist_segment_segment([0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [2.0, 5.0]),
            0.0
        );
        assert!(
            (dist_segment_segment([0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]) - 1.0).abs()
                < 1e-12
        );
    }

    #[test]
    fn thin_obstacle_vertex_is_contained_exactly() {
        let s = Shape::Segment([1.0, 1.0], [2.0, 1.0]);
        assert!(s.contains_point([1.0, 1.0], 0.0, 1e-9));
        assert!(!s.contains_point([1.5, 1.0], 0.0, 1e-9));
        assert!(s.contains_point([1.5, 1.0], 0.1, 1e-9));
    }
}
