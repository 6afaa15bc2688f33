//! Three-axis specs (SPEC-FORMAT.md, "Three axes"): the plane times a
//! heading circle (x, y, theta) or times time (x, y, t). Obstacles stay 2-D
//! shapes in the first two axes; on a time axis they move and may exist for
//! an interval only, on a heading axis a rect or polygon footprint rotates
//! with the heading. Validation collects every problem, located, as the
//! plane's does.

use super::error::Problems;
use super::raw::{
    Arr, RawCell, RawFootprint, RawHeading, RawObstacle, RawShape, RawSpace, RawSpec,
};
use super::validate::{finite_pt, finite_pts, positive, shape, vertices};
use super::{LoadOptions, SpecError};
use crate::geometry::{Aabb, Pt, Region, Shape};
use geo::Validation;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// What the third axis is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Third {
    /// A heading on the circle: the axis is periodic with period `hi - lo`.
    Heading,
    /// Time: obstacles may move along it.
    Time,
}

/// The robot's footprint at heading 0, about its reference point.
#[derive(Debug, Clone, PartialEq)]
pub enum Footprint3 {
    Point,
    Disc(f64),
    /// A simple polygon; `rotates` on a heading axis. `pieces` are convex
    /// polygons whose union it is (itself when convex, else triangles).
    Polygon {
        pts: Vec<Pt>,
        rotates: bool,
        pieces: Vec<Vec<Pt>>,
    },
}

impl Footprint3 {
    /// The largest distance of a footprint point from the reference point.
    pub fn reach(&self) -> f64 {
        match self {
            Footprint3::Point => 0.0,
            Footprint3::Disc(r) => *r,
            Footprint3::Polygon { pts, .. } => {
                pts.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max)
            }
        }
    }
}

/// How an obstacle moves along a time axis. The shape as written is its
/// place at t = 0 (`velocity`), or at the first waypoint's time
/// (`waypoints`, which move its reference by `w(t) - w(t_first)` and hold it
/// still before the first and after the last waypoint).
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    Fixed,
    Velocity(Pt),
    /// `[t, x, y]`, times strictly increasing.
    Waypoints(Vec<[f64; 3]>),
}

impl Motion {
    /// The displacement of the shape at time `t`.
    pub fn offset(&self, t: f64) -> Pt {
        match self {
            Motion::Fixed => [0.0, 0.0],
            Motion::Velocity(v) => [v[0] * t, v[1] * t],
            Motion::Waypoints(w) => {
                let first = w[0];
                let at = |k: usize| [w[k][1] - first[1], w[k][2] - first[2]];
                if t <= w[0][0] {
                    return [0.0, 0.0];
                }
                let last = w.len() - 1;
                if t >= w[last][0] {
                    return at(last);
                }
                let k = w.partition_point(|q| q[0] <= t) - 1;
                let s = (t - w[k][0]) / (w[k + 1][0] - w[k][0]);
                let (a, b) = (at(k), at(k + 1));
                [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]
            }
        }
    }

    /// The times strictly inside (a, b) where the motion changes velocity:
    /// found by bisection in the sorted waypoint times, so a cell pays for
    /// the waypoints inside its time span, not for all of them.
    pub fn breaks(&self, a: f64, b: f64) -> Vec<f64> {
        match self {
            Motion::Waypoints(w) => {
                let from = w.partition_point(|q| q[0] <= a);
                let to = w.partition_point(|q| q[0] < b);
                w[from..to.max(from)].iter().map(|q| q[0]).collect()
            }
            _ => Vec::new(),
        }
    }

    /// The closed box holding every offset for t in [a, b]: the path is
    /// piecewise linear, so its ends and breaks span it.
    pub fn offset_box(&self, a: f64, b: f64) -> Aabb {
        let mut bb = Aabb::empty();
        bb.add(self.offset(a));
        bb.add(self.offset(b));
        for t in self.breaks(a, b) {
            bb.add(self.offset(t));
        }
        bb
    }
}

/// An obstacle of a three-axis spec.
#[derive(Debug, Clone)]
pub struct Obstacle3 {
    pub name: String,
    pub shape: Shape,
    pub motion: Motion,
    /// The closed interval of times it exists (time axis only); always when `None`.
    pub exists: Option<[f64; 2]>,
}

impl Obstacle3 {
    /// The part of [a, b] in which the obstacle exists, if any.
    pub fn alive(&self, a: f64, b: f64) -> Option<[f64; 2]> {
        match self.exists {
            None => Some([a, b]),
            Some([e0, e1]) => {
                let (lo, hi) = (a.max(e0), b.min(e1));
                (lo <= hi).then_some([lo, hi])
            }
        }
    }

    /// Does it exist for all of [a, b]?
    pub fn alive_throughout(&self, a: f64, b: f64) -> bool {
        self.exists.is_none_or(|[e0, e1]| e0 <= a && b <= e1)
    }
}

/// The third-axis part of X_init or X_goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Extent {
    /// The whole third axis (`heading = "any"`, or no key).
    Whole,
    /// One time slice (`at_time`).
    At(f64),
    /// A closed heading interval (`heading = [lo, hi]`).
    Interval([f64; 2]),
}

/// X_init or X_goal: a 2-D shape times an extent of the third axis.
#[derive(Debug, Clone)]
pub struct Set3 {
    pub shape: Shape,
    pub extent: Extent,
}

/// A validated three-axis problem.
#[derive(Debug, Clone)]
pub struct Problem3 {
    pub name: String,
    pub description: Option<String>,
    pub axes: [String; 3],
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub cell: [f64; 3],
    pub third: Third,
    pub footprint: Footprint3,
    pub obstacles: Vec<Obstacle3>,
    pub init: Set3,
    pub goal: Set3,
    /// `[dynamics]` was given: the class analysis does not cover three axes.
    pub has_dynamics: bool,
    /// Things the user should know that are not errors.
    pub warnings: Vec<String>,
    pub source: Source3,
}

/// Where a three-axis problem came from.
#[derive(Debug, Clone)]
pub struct Source3 {
    pub path: PathBuf,
    pub text: String,
    pub sha256: String,
    pub init_span: Range<usize>,
    pub goal_span: Range<usize>,
    pub axes_span: Range<usize>,
}

impl Problem3 {
    /// The first two axes' box.
    pub fn plane(&self) -> Aabb {
        Aabb::new([self.lo[0], self.lo[1]], [self.hi[0], self.hi[1]])
    }

    /// The outward tolerance of every conservative predicate: 1e-9 of the
    /// larger plane extent, as in the plane.
    pub fn tolerance(&self) -> f64 {
        super::tolerance_for(&self.plane())
    }

    /// The period of a heading axis.
    pub fn period(&self) -> Option<f64> {
        (self.third == Third::Heading).then(|| self.hi[2] - self.lo[2])
    }

    pub fn set(&self, which: crate::verdict::Set) -> &Set3 {
        match which {
            crate::verdict::Set::Init => &self.init,
            crate::verdict::Set::Goal => &self.goal,
        }
    }

    /// X_init / X_goal not inside X_cstr as a located spec error: each
    /// message at its set's table, as the plane's [`super::Problem::set_error`].
    pub fn set_error(&self, problems: &[(crate::verdict::Set, String)]) -> SpecError {
        let s = &self.source;
        super::set_error_in(&s.path, &s.text, [&s.init_span, &s.goal_span], problems)
    }

    /// The closed third-axis interval a set spans.
    pub fn extent_range(&self, e: Extent) -> [f64; 2] {
        match e {
            Extent::Whole => [self.lo[2], self.hi[2]],
            Extent::At(t) => [t, t],
            Extent::Interval(r) => r,
        }
    }
}

const TWO_PI: f64 = std::f64::consts::TAU;

/// How far a heading axis's bounds may span from 2 pi: pi to 14 digits.
pub const PERIOD_SLACK: f64 = 1e-13;

/// Stage two for a spec whose `space.axes` has three names.
pub(super) fn validate3(
    path: &Path,
    text: String,
    sha256: String,
    opts: &LoadOptions,
    raw: RawSpec,
    mut probs: Problems,
) -> Result<Problem3, SpecError> {
    // `validate` checked the version and the name before branching here
    let name = raw.name.get_ref().clone();
    let space = raw.space.get_ref();
    let axes3 = space_axes3(space, &mut probs);
    let (lo, hi, bounds_ok) = space_bounds3(space, &mut probs);
    let third_kind = third_axis(space, &axes3, (lo, hi, bounds_ok), &mut probs);
    let cell = cells3(space, opts, (lo, hi, bounds_ok), &mut probs);
    let mut warnings = Vec::new();
    let footprint = raw.footprint.as_ref().map_or(Footprint3::Point, |fp| {
        footprint3(fp.get_ref(), third_kind, &mut warnings, &mut probs)
    });
    if let Some(m) = &raw.map {
        probs.push(
            m.span(),
            "map",
            "occupancy maps are read in two-axis specs only",
            Some("give the obstacles as shapes".into()),
        );
    }
    if over_vertex_budget3(&raw, opts, &mut probs) {
        return Err(probs.into_error(path));
    }
    let frame = frame3(
        &raw,
        (lo, hi, bounds_ok),
        third_kind,
        &footprint,
        &mut probs,
    );
    let mut obstacles = Vec::new();
    let mut names: Vec<String> = Vec::new();
    for (i, ob) in raw.obstacles.into_iter().enumerate() {
        if let Some(o) = obstacle3(i, ob, &mut names, &frame, &mut probs) {
            obstacles.push(o);
        }
    }
    let (init_span, goal_span) = (raw.init.span(), raw.goal.span());
    let init = set3("init", raw.init.get_ref(), &init_span, &frame, &mut probs);
    let goal = set3("goal", raw.goal.get_ref(), &goal_span, &frame, &mut probs);
    if let Some(t) = &raw.train {
        train_ignored(t, &mut warnings, &mut probs);
    }
    if !probs.is_empty() {
        return Err(probs.into_error(path));
    }
    let (Some(init), Some(goal)) = (init, goal) else {
        return Err(probs.into_error(path));
    };
    Ok(Problem3 {
        name,
        description: raw.description.map(|d| d.into_inner()),
        axes: axes3,
        lo,
        hi,
        cell: cell.unwrap_or([1.0; 3]),
        third: third_kind,
        footprint,
        obstacles,
        init,
        goal,
        has_dynamics: raw.dynamics.is_some(),
        warnings,
        source: Source3 {
            path: path.to_path_buf(),
            text,
            sha256,
            init_span,
            goal_span,
            axes_span: space.axes.span(),
        },
    })
}

/// What the obstacles and sets are checked against, once the plane's and
/// the footprint's bounds are checked to be near (every operand bounded).
fn frame3(
    raw: &RawSpec,
    (lo, hi, mut bounds_ok): Bounds3,
    third_kind: Third,
    footprint: &Footprint3,
    probs: &mut Problems,
) -> Frame {
    let space = raw.space.get_ref();
    let plane = Aabb::new([lo[0], lo[1]], [hi[0], hi[1]]);
    if bounds_ok {
        bounds_ok = axes_near(space, &plane, (lo, hi), probs);
    }
    // every operand of the geometry is bounded, not only what it computes
    // (THEOREMS.md §7, "Rounding"): the footprint's size too
    if bounds_ok && let Some(fp) = &raw.footprint {
        footprint_near(fp, footprint, &plane, probs);
    }
    Frame {
        lo,
        hi,
        plane,
        bounds_ok,
        third: third_kind,
        reach: footprint.reach(),
    }
}

/// The box of a three-axis space, and whether its bounds were good.
type Bounds3 = ([f64; 3], [f64; 3], bool);

/// `space.axes` of a three-axis space.
fn space_axes3(space: &RawSpace, probs: &mut Problems) -> [String; 3] {
    let axes: Vec<String> = space
        .axes
        .get_ref()
        .iter()
        .map(|a| a.get_ref().clone())
        .collect();
    let distinct = axes[0] != axes[1] && axes[1] != axes[2] && axes[0] != axes[2];
    if !distinct || axes.iter().any(|a| a.is_empty()) {
        probs.add(
            space.axes.span(),
            "space.axes",
            "the three axes must be distinct, non-empty names",
        );
    }
    [axes[0].clone(), axes[1].clone(), axes[2].clone()]
}

/// `space.bounds` of a three-axis space (a unit box where they are bad).
fn space_bounds3(space: &RawSpace, probs: &mut Problems) -> Bounds3 {
    let bb = space.bounds.get_ref();
    let mut lo = [0.0, 0.0, 0.0];
    let mut hi = [1.0, 1.0, 1.0];
    let mut bounds_ok = bb.len() == 3;
    if bb.len() != 3 {
        probs.add(
            space.bounds.span(),
            "space.bounds",
            format!(
                "bounds must have one [min, max] per axis: 3 for a three-axis space, got {}",
                bb.len()
            ),
        );
    } else {
        for (k, r) in bb.iter().enumerate() {
            if !(r[0].is_finite() && r[1].is_finite()) || r[0] >= r[1] {
                probs.add(
                    space.bounds.span(),
                    "space.bounds",
                    format!(
                        "bounds of axis {k} must be finite with min < max, got [{}, {}]",
                        r[0], r[1]
                    ),
                );
                bounds_ok = false;
            } else {
                lo[k] = r[0];
                hi[k] = r[1];
            }
        }
    }

    (lo, hi, bounds_ok)
}

/// The third axis: a heading (`periodic`) or a time (`time_axis`).
fn third_axis(
    space: &RawSpace,
    axes: &[String; 3],
    (lo, hi, bounds_ok): Bounds3,
    probs: &mut Problems,
) -> Third {
    let mut third = None;
    if let Some(per) = &space.periodic {
        let v = per.get_ref();
        if v.len() != 3 {
            probs.add(
                per.span(),
                "space.periodic",
                format!("periodic needs one flag per axis (3), got {}", v.len()),
            );
        } else if v.iter().filter(|&&b| b).count() > 1 {
            probs.add(
                per.span(),
                "space.periodic",
                "at most one axis may be periodic",
            );
        } else if v[0] || v[1] {
            probs.push(
                per.span(),
                "space.periodic",
                "only the third axis may be periodic",
                Some("obstacles are shapes in the first two axes; put the heading third".into()),
            );
        } else if v[2] {
            third = Some(Third::Heading);
            // to 1e-13: the footprint turns by the true angle, so a period
            // that is not 2 pi would break the wrap-around by that much
            if bounds_ok && ((hi[2] - lo[2]) - TWO_PI).abs() > PERIOD_SLACK {
                probs.push(
                    space.bounds.span(),
                    "space.bounds",
                    format!(
                        "a periodic heading axis spans one period, 2 pi to 1e-13; got [{}, {}] (length {})",
                        lo[2],
                        hi[2],
                        hi[2] - lo[2]
                    ),
                    Some("use [-3.141592653589793, 3.141592653589793]".into()),
                );
            }
        }
    }
    if let Some(t) = &space.time_axis {
        match axes.iter().position(|a| a == t.get_ref()) {
            None => probs.add(
                t.span(),
                "space.time_axis",
                format!("{:?} is not one of space.axes {:?}", t.get_ref(), axes),
            ),
            Some(i) if i != 2 => probs.push(
                t.span(),
                "space.time_axis",
                "the time axis must be the third axis",
                Some("obstacles are shapes in the first two axes".into()),
            ),
            Some(_) if third == Some(Third::Heading) => probs.push(
                t.span(),
                "space.time_axis",
                "a periodic time axis: time does not wrap around, and one space has either a heading or a time",
                Some("remove `periodic` or `time_axis`".into()),
            ),
            Some(_) => third = Some(Third::Time),
        }
    }
    if third.is_none() && space.time_axis.is_none() && probs.is_empty() {
        probs.push(
            space.axes.span(),
            "space.axes",
            "a third axis must be a heading (`periodic = [false, false, true]`) or a time (`time_axis`)",
            Some("SPEC-FORMAT.md, \"Three axes\"".into()),
        );
    }
    third.unwrap_or(Third::Time)
}

/// `space.cell` (or `--cell`): one edge or three, within the cell budget.
fn cells3(
    space: &RawSpace,
    opts: &LoadOptions,
    (lo, hi, bounds_ok): Bounds3,
    probs: &mut Problems,
) -> Option<[f64; 3]> {
    let cell = match (opts.cell, space.cell.get_ref()) {
        (Some(c), _) => Some([c; 3]),
        (None, RawCell::One(c)) => Some([*c; 3]),
        (None, RawCell::PerAxis(v)) if v.len() == 3 => Some([v[0], v[1], v[2]]),
        (None, RawCell::PerAxis(v)) => {
            probs.add(
                space.cell.span(),
                "space.cell",
                format!("cell needs one edge or three, got {}", v.len()),
            );
            None
        }
    };
    if let Some(c) = cell {
        if !c.iter().all(|x| x.is_finite() && *x > 0.0) {
            probs.add(
                space.cell.span(),
                "space.cell",
                format!("cell edges must be finite numbers > 0, got {c:?}"),
            );
        } else if bounds_ok {
            let n: Vec<f64> = (0..3).map(|a| ((hi[a] - lo[a]) / c[a]).ceil()).collect();
            let cells = n[0] * n[1] * n[2];
            if cells > opts.cell_budget as f64 {
                probs.push(
                    space.cell.span(),
                    "space.cell",
                    format!(
                        "cells {c:?} make a grid of {} x {} x {} = {cells:.3e} cells, above the budget of {} cells",
                        n[0], n[1], n[2], opts.cell_budget
                    ),
                    Some("use larger cells (--cell), or raise the budget with --max-cells".into()),
                );
            }
        }
    }

    cell
}

/// A key that a footprint of `kind` does not take, where present.
fn stray(probs: &mut Problems, kind: &str, k: &str, sp: Option<Range<usize>>) {
    if let Some(sp) = sp {
        probs.add(
            sp,
            &format!("footprint.{k}"),
            format!("a {kind} footprint takes no `{k}`"),
        );
    }
}

/// `[footprint]` of a three-axis space (a point where it is bad).
fn footprint3(
    fp: &RawFootprint,
    third_kind: Third,
    warnings: &mut Vec<String>,
    probs: &mut Problems,
) -> Footprint3 {
    let mut footprint = Footprint3::Point;
    let kind = fp.kind.get_ref().as_str();
    match kind {
        "point" => {
            stray(probs, kind, "radius", fp.radius.as_ref().map(|r| r.span()));
            stray(probs, kind, "size", fp.size.as_ref().map(|r| r.span()));
            stray(probs, kind, "points", fp.points.as_ref().map(|r| r.span()));
        }
        "disc" => {
            stray(probs, kind, "size", fp.size.as_ref().map(|r| r.span()));
            stray(probs, kind, "points", fp.points.as_ref().map(|r| r.span()));
            match &fp.radius {
                Some(r) => {
                    if let Some(r) = positive(r, "footprint.radius", probs) {
                        footprint = Footprint3::Disc(r);
                    }
                }
                None => probs.add(
                    fp.kind.span(),
                    "footprint.radius",
                    "a disc footprint needs `radius`",
                ),
            }
        }
        "rect" | "polygon" => {
            if let Some(f) = polygon_footprint(fp, kind, third_kind, warnings, probs) {
                footprint = f;
            }
        }
        other => probs.push(
            fp.kind.span(),
            "footprint.kind",
            format!("unknown footprint kind {other:?}"),
            Some("expected \"point\", \"disc\", \"rect\" or \"polygon\"".into()),
        ),
    }
    footprint
}

/// A rect or polygon footprint, turning with a heading axis.
fn polygon_footprint(
    fp: &RawFootprint,
    kind: &str,
    third_kind: Third,
    warnings: &mut Vec<String>,
    probs: &mut Problems,
) -> Option<Footprint3> {
    stray(probs, kind, "radius", fp.radius.as_ref().map(|r| r.span()));
    let pts = if kind == "rect" {
        stray(probs, kind, "points", fp.points.as_ref().map(|r| r.span()));
        match &fp.size {
            None => {
                probs.add(
                    fp.kind.span(),
                    "footprint.size",
                    "a rect footprint needs `size`",
                );
                None
            }
            Some(s) => {
                let v = s.get_ref().0;
                if v.iter().all(|x| x.is_finite() && *x > 0.0) {
                    let (a, b) = (0.5 * v[0], 0.5 * v[1]);
                    Some(vec![[-a, -b], [a, -b], [a, b], [-a, b]])
                } else {
                    probs.add(
                        s.span(),
                        "footprint.size",
                        format!("size must be finite and > 0, got {v:?}"),
                    );
                    None
                }
            }
        }
    } else {
        stray(probs, kind, "size", fp.size.as_ref().map(|r| r.span()));
        match &fp.points {
            None => {
                probs.add(
                    fp.kind.span(),
                    "footprint.points",
                    "a polygon footprint needs `points`",
                );
                None
            }
            Some(p) => finite_pts(p, "footprint.points", 3, probs).and_then(|v| {
                let r = Region::new(v.clone(), vec![]);
                match r.geo().validation_errors().first() {
                    Some(e) => {
                        probs.add(
                            p.span(),
                            "footprint.points",
                            format!("invalid polygon: {e}"),
                        );
                        None
                    }
                    None => Some(v),
                }
            }),
        }
    };
    if let Some(pts) = pts {
        let rotates = third_kind == Third::Heading;
        if !rotates {
            warnings.push(format!(
                "the {kind} footprint does not rotate: the space has no heading axis, so it keeps heading 0"
            ));
        }
        let pieces = Region::new(pts.clone(), vec![]).convex_pieces();
        return Some(Footprint3::Polygon {
            pts,
            rotates,
            pieces,
        });
    }
    None
}

/// The vertex budget: true (with the located error) when the shapes,
/// motion waypoints and footprint exceed it.
fn over_vertex_budget3(raw: &RawSpec, opts: &LoadOptions, probs: &mut Problems) -> bool {
    let total: usize = raw
        .obstacles
        .iter()
        .map(|o| {
            let o = o.get_ref();
            // a motion's waypoints are vertices of its path in (x, y, t)
            let waypoints = o
                .motion
                .as_ref()
                .and_then(|m| m.get_ref().waypoints.as_ref())
                .map_or(0, |w| w.get_ref().len());
            vertices(&o.points, &o.holes, &o.parts) + waypoints
        })
        .sum::<usize>()
        + [raw.init.get_ref(), raw.goal.get_ref()]
            .iter()
            .map(|r| vertices(&r.points, &r.holes, &r.parts))
            .sum::<usize>()
        + raw
            .footprint
            .as_ref()
            .and_then(|f| f.get_ref().points.as_ref())
            .map_or(0, |p| p.get_ref().len());
    if total as u64 > opts.vertex_budget {
        probs.push(
            raw.space.span(),
            "obstacles",
            format!(
                "the shapes, motion waypoints and footprint have {total} vertices in all, above the budget of {} vertices",
                opts.vertex_budget
            ),
            Some("simplify the shapes, or raise the budget with --max-vertices".into()),
        );
        return true;
    }
    false
}

/// Are the plane's and the third axis's bounds near enough to themselves
/// (every operand bounded)? Each failure is a located error.
fn axes_near(
    space: &RawSpace,
    plane: &Aabb,
    (lo, hi): ([f64; 3], [f64; 3]),
    probs: &mut Problems,
) -> bool {
    let mut bounds_ok = true;
    // the third axis against its own span (a heading's is 2 pi)
    let third = Aabb::new([lo[2], lo[2]], [hi[2], hi[2]]);
    for why in [
        super::too_far(plane, plane, "space.bounds"),
        super::too_far(&third, &third, "the third axis's bounds"),
    ]
    .into_iter()
    .flatten()
    {
        probs.add(space.bounds.span(), "space.bounds", why);
        bounds_ok = false;
    }
    bounds_ok
}

/// The footprint's reach against the plane (every operand bounded).
fn footprint_near(
    fp: &Spanned<RawFootprint>,
    footprint: &Footprint3,
    plane: &Aabb,
    probs: &mut Problems,
) {
    let r = footprint.reach();
    if let Some(why) = super::too_far(&Aabb::new([-r, -r], [r, r]), plane, "the footprint") {
        let f = fp.get_ref();
        let (span, key) = match (&f.radius, &f.size, &f.points) {
            (Some(r), _, _) => (r.span(), "footprint.radius"),
            (_, Some(s), _) => (s.span(), "footprint.size"),
            (_, _, Some(p)) => (p.span(), "footprint.points"),
            _ => (fp.span(), "footprint"),
        };
        probs.add(span, key, why);
    }
}

/// What every obstacle and set of a three-axis space is checked against.
struct Frame {
    lo: [f64; 3],
    hi: [f64; 3],
    plane: Aabb,
    bounds_ok: bool,
    third: Third,
    /// The footprint's reach.
    reach: f64,
}

/// Obstacle `i` of a three-axis space, its name added to `names`.
fn obstacle3(
    i: usize,
    ob: Spanned<RawObstacle>,
    names: &mut Vec<String>,
    frame: &Frame,
    probs: &mut Problems,
) -> Option<Obstacle3> {
    let Frame {
        lo,
        hi,
        plane,
        bounds_ok,
        third: third_kind,
        reach: r,
    } = frame;
    let (lo, hi, bounds_ok, third_kind, r) = (*lo, *hi, *bounds_ok, *third_kind, *r);
    let span = ob.span();
    let mut ob = ob.into_inner();
    let key = format!("obstacles[{i}]");
    let motion_raw = ob.motion.take();
    let exists_raw = ob.exists.take();
    let (oname, shape_raw) = ob.into_shape();
    let name = match &oname {
        Some(n) => {
            let s = n.get_ref().clone();
            if s.is_empty() || names.contains(&s) {
                probs.add(
                    n.span(),
                    &format!("{key}.name"),
                    format!("obstacle name {s:?} is empty or already used"),
                );
            }
            s
        }
        None => format!("obstacle-{}", i + 1),
    };
    names.push(name.clone());
    let motion = motion_of(motion_raw.as_ref(), &key, frame, probs);
    let exists = exists_of(exists_raw.as_ref(), &key, frame, probs);
    if let Some(shape) = shape(&shape_raw, &key, probs) {
        // where it is written, and everywhere it moves to within the
        // time bounds
        let bb = shape.bbox();
        let off = if third_kind == Third::Time {
            motion.offset_box(lo[2], hi[2])
        } else {
            Aabb::new([0.0, 0.0], [0.0, 0.0])
        };
        let moved = Aabb::new(
            [bb.lo[0] + off.lo[0], bb.lo[1] + off.lo[1]],
            [bb.hi[0] + off.hi[0], bb.hi[1] + off.hi[1]],
        );
        if bounds_ok
            && let Some(why) = super::too_far(&bb, plane, "the obstacle")
                .or_else(|| super::too_far(&moved, plane, "the obstacle's motion"))
        {
            probs.add(span.clone(), &key, why);
        }
        if bounds_ok && motion == Motion::Fixed && !shape.bbox().inflate(r).intersects(plane) {
            probs.add(span, &key, "obstacle lies entirely outside space.bounds");
        }
        return Some(Obstacle3 {
            name,
            shape,
            motion,
            exists,
        });
    }
    None
}

/// An obstacle's `motion` (fixed where absent or bad), its waypoints near
/// the space.
fn motion_of(
    motion_raw: Option<&Spanned<super::raw::RawMotion>>,
    key: &str,
    frame: &Frame,
    probs: &mut Problems,
) -> Motion {
    let (lo, hi, plane, bounds_ok, third_kind) = (
        frame.lo,
        frame.hi,
        &frame.plane,
        frame.bounds_ok,
        frame.third,
    );
    match motion_raw {
        None => Motion::Fixed,
        Some(m) if third_kind != Third::Time => {
            probs.push(
                m.span(),
                &format!("{key}.motion"),
                "`motion` needs a time axis",
                Some("name the time axis with space.time_axis".into()),
            );
            Motion::Fixed
        }
        Some(m) => {
            let mv = motion(m, key, probs);
            if bounds_ok && let Motion::Waypoints(w) = &mv {
                let mut bb = Aabb::empty();
                w.iter().for_each(|q| bb.add([q[1], q[2]]));
                let kw = format!("{key}.motion.waypoints");
                let times: Vec<f64> = w.iter().map(|q| q[0]).collect();
                for why in [
                    super::too_far(&bb, plane, "a waypoint"),
                    time_too_far(&times, [lo[2], hi[2]], "a waypoint's time"),
                ]
                .into_iter()
                .flatten()
                {
                    probs.add(m.span(), &kw, why);
                }
            }
            mv
        }
    }
}

/// An obstacle's `exists` interval, on a time axis and near it.
fn exists_of(
    exists_raw: Option<&Spanned<Arr<f64, 2>>>,
    key: &str,
    frame: &Frame,
    probs: &mut Problems,
) -> Option<[f64; 2]> {
    let (lo, hi, bounds_ok, third_kind) = (frame.lo, frame.hi, frame.bounds_ok, frame.third);
    match exists_raw {
        None => None,
        Some(e) if third_kind != Third::Time => {
            probs.add(
                e.span(),
                &format!("{key}.exists"),
                "`exists` needs a time axis",
            );
            None
        }
        Some(e) => {
            let [a, b] = e.get_ref().0;
            let far = bounds_ok
                .then(|| time_too_far(&[a, b], [lo[2], hi[2]], "`exists`"))
                .flatten();
            if let Some(why) = far {
                probs.add(e.span(), &format!("{key}.exists"), why);
                None
            } else if a.is_finite() && b.is_finite() && a <= b {
                Some([a, b])
            } else {
                probs.add(
                    e.span(),
                    &format!("{key}.exists"),
                    format!("exists must be finite [t0, t1] with t0 <= t1, got [{a}, {b}]"),
                );
                None
            }
        }
    }
}

/// `[init]` or `[goal]` (`key`) of a three-axis space, with its extent
/// along the third axis.
fn set3(
    key: &str,
    r: &RawShape,
    span: &Range<usize>,
    frame: &Frame,
    probs: &mut Problems,
) -> Option<Set3> {
    let (plane, bounds_ok) = (&frame.plane, frame.bounds_ok);
    let s = shape(r, key, probs);
    if let Some(s) = &s
        && bounds_ok
        && !plane.contains_box(&s.bbox())
    {
        probs.push(
            span.clone(),
            key,
            format!("[{key}] is not inside space.bounds"),
            Some("X_init and X_goal must lie in the box".into()),
        );
    }
    let extent = extent_of(key, r, frame, probs);
    s.map(|shape| Set3 { shape, extent })
}

/// A set's extent along the third axis: `at_time` on a time axis,
/// `heading` on a heading axis, else all of it.
fn extent_of(key: &str, r: &RawShape, frame: &Frame, probs: &mut Problems) -> Extent {
    let (lo, hi, third_kind) = (frame.lo, frame.hi, frame.third);
    let mut extent = Extent::Whole;
    if let Some(t) = &r.at_time {
        let v = *t.get_ref();
        if third_kind != Third::Time {
            probs.add(
                t.span(),
                &format!("{key}.at_time"),
                "`at_time` needs a time axis",
            );
        } else if !(v.is_finite() && lo[2] <= v && v <= hi[2]) {
            probs.add(
                t.span(),
                &format!("{key}.at_time"),
                format!(
                    "at_time {v} is outside the time bounds [{}, {}]",
                    lo[2], hi[2]
                ),
            );
        } else {
            extent = Extent::At(v);
        }
    }
    if let Some(h) = &r.heading {
        let k = format!("{key}.heading");
        if third_kind != Third::Heading {
            probs.push(
                h.span(),
                &k,
                "`heading` needs a heading axis",
                Some("make the third axis periodic".into()),
            );
        } else {
            match h.get_ref() {
                RawHeading::Word(w) if w == "any" => extent = Extent::Whole,
                RawHeading::Word(w) => probs.push(
                    h.span(),
                    &k,
                    format!("unknown heading {w:?}"),
                    Some("expected \"any\" or [lo, hi]".into()),
                ),
                RawHeading::Interval(iv) => {
                    let [a, b] = iv.0;
                    if a.is_finite() && b.is_finite() && lo[2] <= a && a < b && b <= hi[2] {
                        extent = Extent::Interval([a, b]);
                    } else {
                        probs.add(
                            h.span(),
                            &k,
                            format!(
                                "heading interval [{a}, {b}] must have lo < hi inside the axis bounds [{}, {}]",
                                lo[2], hi[2]
                            ),
                        );
                    }
                }
            }
        }
    }
    extent
}

/// `[train]` in a three-axis space: checked as in the plane, so a bad value
/// is an error here too, then ignored (a warning).
fn train_ignored(t: &Spanned<toml::Table>, warnings: &mut Vec<String>, probs: &mut Problems) {
    let tr = super::validate::train(t, probs);
    warnings.push("[train] is ignored: the trainers read two-axis specs only".to_string());
    if !tr.unknown.is_empty() {
        warnings.push(format!(
            "[train] has unknown keys: {}",
            tr.unknown.join(", ")
        ));
    }
}

/// Is a time farther than [`super::MAX_WIDTHS`] spans of the time axis
/// `[lo, hi]` from it? Such a time would enter interpolations (a waypoint)
/// or comparisons (`exists`) with no bearing on the axis; refused, so that
/// every operand of the geometry stays bounded.
pub(crate) fn time_too_far(ts: &[f64], [lo, hi]: [f64; 2], what: &str) -> Option<String> {
    let span = hi - lo;
    let (a, b) = (lo - super::MAX_WIDTHS * span, hi + super::MAX_WIDTHS * span);
    let t = ts.iter().find(|t| !(a <= **t && **t <= b))?;
    Some(format!(
        "{what} {t:e} lies more than {} time spans ({span}) outside the time axis [{lo}, {hi}]; bounded operands keep f64 rounding within the tolerance: keep waypoints, `exists` and witness times near the axis",
        super::MAX_WIDTHS
    ))
}

fn motion(m: &Spanned<super::raw::RawMotion>, key: &str, probs: &mut Problems) -> Motion {
    let r = m.get_ref();
    let k = format!("{key}.motion");
    match (&r.velocity, &r.waypoints) {
        (Some(v), None) => finite_pt(v, &format!("{k}.velocity"), probs)
            .map(Motion::Velocity)
            .unwrap_or(Motion::Fixed),
        (None, Some(w)) => {
            let pts: Vec<[f64; 3]> = w.get_ref().iter().map(|a| a.0).collect();
            let kw = format!("{k}.waypoints");
            if pts.len() < 2 {
                probs.add(
                    w.span(),
                    &kw,
                    "waypoints needs at least two [t, x, y] points",
                );
                return Motion::Fixed;
            }
            if !pts.iter().flatten().all(|x| x.is_finite()) {
                probs.add(w.span(), &kw, "waypoints must be finite numbers");
                return Motion::Fixed;
            }
            if let Some(i) = (1..pts.len()).find(|&i| pts[i][0] <= pts[i - 1][0]) {
                probs.push(
                    w.span(),
                    &kw,
                    format!(
                        "waypoint times must increase: point {i} has t = {} after t = {}",
                        pts[i][0],
                        pts[i - 1][0]
                    ),
                    Some("each waypoint is [t, x, y]".into()),
                );
                return Motion::Fixed;
            }
            Motion::Waypoints(pts)
        }
        _ => {
            probs.push(
                m.span(),
                &k,
                "motion takes exactly one of `velocity` or `waypoints`",
                Some(
                    "motion = { velocity = [vx, vy] } or motion = { waypoints = [[t, x, y], ...] }"
                        .into(),
                ),
            );
            Motion::Fixed
        }
    }
}
