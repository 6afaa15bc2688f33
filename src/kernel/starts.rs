//! X_init taken apart once, the same way for the class analysis, the
//! certificate checker and the falsifier: [`StartSet::new`] is the only
//! place that decides whether X_init is a point, a segment across the
//! control axis, a slanted curve, a region taken by slices, or a union.

use crate::geometry::{Pt, Shape};
use crate::spec::Dynamics;

/// How topocert sees X_init.
#[derive(Debug, Clone)]
pub enum StartSet {
    /// A point, or a segment or polyline whose points all lie at progress
    /// `p0` (with `[dynamics]`): the starts at `p0` with control value in
    /// `[lo, hi]`, one connected piece. `points` are X_init's own.
    Across {
        p0: f64,
        lo: f64,
        hi: f64,
        points: Vec<Pt>,
    },
    /// A segment or polyline whose points lie at different progress.
    Slanted(Vec<Pt>),
    /// A rect, polygon, disc or annulus: the class analysis takes it by
    /// slices across the control axis, and a start lies inside it.
    Region(Shape),
    /// The members of a union, each taken apart on its own.
    Union(Vec<StartSet>),
    /// A curve that is not one of the above (a loop, or any curve without
    /// `[dynamics]`): swept by the falsifier, not by the class analysis.
    Curve { points: Vec<Pt>, closed: bool },
    /// A shape none of the above covers (a region without `[dynamics]`, a
    /// union of regions' members aside): its kind in words.
    Other(&'static str),
}

impl StartSet {
    /// Takes `init` apart; `d` is the spec's `[dynamics]`, if any (without
    /// it nothing is across or slanted).
    pub fn new(init: &Shape, d: Option<&Dynamics>) -> StartSet {
        let curve = |points: Vec<Pt>, closed: bool| match d {
            Some(d) if !closed && !points.is_empty() => {
                let (pa, ca) = (d.progress_axis, 1 - d.progress_axis);
                let p0 = points[0][pa];
                if points.iter().all(|q| q[pa] == p0) {
                    let lo = points.iter().map(|q| q[ca]).fold(f64::INFINITY, f64::min);
                    let hi = points
                        .iter()
                        .map(|q| q[ca])
                        .fold(f64::NEG_INFINITY, f64::max);
                    StartSet::Across { p0, lo, hi, points }
                } else {
                    StartSet::Slanted(points)
                }
            }
            _ => StartSet::Curve { points, closed },
        };
        match init {
            Shape::Point(q) => curve(vec![*q], false),
            Shape::Segment(a, b) => curve(vec![*a, *b], false),
            Shape::Polyline(v) => curve(v.clone(), false),
            Shape::Loop(v) => curve(v.clone(), true),
            Shape::Rect { .. } | Shape::Polygon(_) | Shape::Disc { .. } | Shape::Annulus { .. }
                if d.is_some() =>
            {
                StartSet::Region(init.clone())
            }
            Shape::Union(parts) => {
                StartSet::Union(parts.iter().map(|s| StartSet::new(s, d)).collect())
            }
            other => StartSet::Other(other.kind()),
        }
    }

    /// The curves a sweep walks along, each with whether it is closed: the
    /// set's own points, every member's for a union; `None` when some part
    /// is a region (or another shape without a curve).
    pub fn curves(&self) -> Option<Vec<(Vec<Pt>, bool)>> {
        match self {
            StartSet::Across { points, .. } | StartSet::Slanted(points) => {
                Some(vec![(points.clone(), false)])
            }
            StartSet::Curve { points, closed } => Some(vec![(points.clone(), *closed)]),
            StartSet::Union(members) => {
                let mut out = Vec::new();
                for m in members {
                    out.extend(m.curves()?);
                }
                Some(out)
            }
            StartSet::Region(_) | StartSet::Other(_) => None,
        }
    }

    /// The points of a slanted X_init.
    pub fn slanted(&self) -> Option<&[Pt]> {
        match self {
            StartSet::Slanted(pts) => Some(pts),
            _ => None,
        }
    }

    /// A region X_init, taken by slices.
    pub fn region(&self) -> Option<&Shape> {
        match self {
            StartSet::Region(s) => Some(s),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dynamics(progress_axis: usize) -> Dynamics {
        Dynamics {
            progress_axis,
            progress_rate: 2.0,
            initial_velocity: 0.0,
            velocity_bounds: [-1.0, 1.0],
            accel_bounds: [-1.0, 1.0],
            dt: 0.1,
            horizon: 4.0,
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
    fn curves_at_one_progress_are_across_and_others_slanted() {
        let d = dynamics(0);
        let seg = Shape::Segment([0.0, -2.0], [0.0, 2.0]);
        let pts = vec![[0.0, -2.0], [0.0, 2.0]];
        assert!(matches!(
            StartSet::new(&seg, Some(&d)),
            StartSet::Across { p0: 0.0, lo: -2.0, hi: 2.0, points } if points == pts
        ));
        // the same segment with progress along y is slanted
        let slanted = StartSet::new(&seg, Some(&dynamics(1)));
        assert_eq!(slanted.slanted(), Some(&pts[..]));
        let point = StartSet::new(&Shape::Point([1.0, 3.0]), Some(&d));
        assert!(matches!(
            point,
            StartSet::Across {
                p0: 1.0,
                lo: 3.0,
                hi: 3.0,
                ..
            }
        ));
        // without dynamics a segment is only a curve
        assert!(matches!(
            StartSet::new(&seg, None),
            StartSet::Curve { points, closed: false } if points == pts
        ));
    }

    #[test]
    fn regions_need_dynamics_and_unions_split_by_member() {
        let d = dynamics(0);
        let disc = Shape::Disc {
            center: [0.0, 0.0],
            radius: 1.0,
        };
        let set = StartSet::new(&disc, Some(&d));
        assert!(matches!(set.region(), Some(Shape::Disc { radius, .. }) if *radius == 1.0));
        assert_eq!(set.curves(), None);
        assert!(matches!(
            StartSet::new(&disc, None),
            StartSet::Other("disc")
        ));
        let union = Shape::Union(vec![
            Shape::Point([0.0, 0.0]),
            Shape::Loop(vec![[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]]),
        ]);
        let set = StartSet::new(&union, Some(&d));
        assert_eq!(
            set.curves(),
            Some(vec![
                (vec![[0.0, 0.0]], false),
                (vec![[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]], true)
            ])
        );
        let with_region = Shape::Union(vec![Shape::Point([0.0, 0.0]), disc]);
        assert_eq!(StartSet::new(&with_region, Some(&d)).curves(), None);
    }
}
