//! The closed loop of a policy and the three-degree-of-freedom vehicle
//! (`[train] env = "vehicle-3dof"`: Bypass and Encounter), bounded over a
//! piece of X_init (THEOREMS.md §8). The property is the simulator's own:
//! from every start of the piece, at every one of the episode's steps, the
//! two-disc constraint holds at the step's end state (`h <= 0`, what `act`
//! checks; the motion between step states is not enclosed), the ego stays
//! within the road limits that would end the episode, and at some step
//! the step's segment meets X_goal as the simulator judges it. The step,
//! observation and constraint are the simulator's own code
//! ([`super::vehicle`]) run in affine forms ([`super::real`]). This is the
//! code `check` runs.

use super::Policy;
use super::affine::{NS_VEHICLE as NS, U32};
use super::bound::{Gap, MAX_BRANCHES, Proven};
use super::real::Real;
use super::vehicle::{self as model, MAX_ACCEL, MAX_STEER, Task, VehicleParams};
use crate::geometry::{Aabb, Pt, Shape};
use crate::spec::Problem;

/// The vehicle's affine forms.
type Af = super::affine::Af<NS>;

/// Steps whose actions keep symbols of their own (two each, after the
/// state's six): the noise of the network's rounding in the last WINDOW
/// steps is carried exactly, as a zonotope; the oldest pair is folded
/// into the state's six symbols ([`super::affine::reorient`]) when its
/// slots come round again, after WINDOW steps of the closed loop have
/// shrunk it.
const WINDOW: u32 = ((NS - 7) / 2) as u32;
/// The state's own symbols.
const STATE_SLOTS: [usize; 6] = [1, 2, 3, 4, 5, 6];

/// One branch (a sequence of gate choices): the state, the reference's
/// anchor, and the box of the step's end positions where the goal was met.
#[derive(Debug, Clone, Copy)]
struct Branch {
    x: [Af; 6],
    anchor: Af,
    reached: Option<Aabb>,
}

/// Everything the vehicle bound needs from the spec.
pub struct VehicleLoop<'a> {
    p: &'a Problem,
    net: &'a Policy,
    task: Task,
    pub steps: u32,
    tol: f64,
}

impl<'a> VehicleLoop<'a> {
    pub fn new(p: &'a Problem, net: &'a Policy) -> Result<VehicleLoop<'a>, String> {
        let vp = VehicleParams::of(p)?;
        if net.obs_dim() != model::OBS_DIM || net.act_dim() != 2 {
            return Err(format!(
                "the policy reads {} numbers and writes {}: the vehicle's are {} and 2",
                net.obs_dim(),
                net.act_dim(),
                model::OBS_DIM
            ));
        }
        if super::bound::segment(p).is_none() {
            return Err("prove speaks about a segment X_init".into());
        }
        Ok(VehicleLoop {
            p,
            net,
            task: vp.task,
            steps: vp.steps,
            tol: p.tolerance(),
        })
    }

    /// Does the box meet X_goal?
    pub fn meets_goal(&self, b: &Aabb) -> bool {
        self.p.goal.dist_box(b) <= self.tol
    }

    pub fn bound(&self, a: Pt, b: Pt, s0: f64, s1: f64) -> Result<Proven, Gap> {
        self.bound_with(a, b, s0, s1, None)
    }

    pub fn tube(&self, a: Pt, b: Pt, s0: f64, s1: f64) -> (Result<Proven, Gap>, Vec<Aabb>) {
        let mut t = Vec::new();
        let r = self.bound_with(a, b, s0, s1, Some(&mut t));
        (r, t)
    }

    /// The spec-plane position: (x, y) for Bypass, (t, x) for Encounter
    /// (the time is exact: the same f64 product the simulator forms).
    fn plane(&self, x: &[Af; 6], t: u32) -> Aabb {
        let (xl, xh) = x[0].range();
        match self.task {
            Task::Bypass { .. } => {
                let (yl, yh) = x[1].range();
                Aabb::new([xl, yl], [xh, yh])
            }
            Task::Encounter => {
                let time = t as f64 * model::DT;
                Aabb::new([time, xl], [time, xh])
            }
        }
    }

    fn bound_with(
        &self,
        a: Pt,
        b: Pt,
        s0: f64,
        s1: f64,
        mut tube: Option<&mut Vec<Aabb>>,
    ) -> Result<Proven, Gap> {
        let _fpu = crate::fpu::Flush::here(false);
        let start = |i: usize| super::bound::segment_start::<NS>(a, b, s0, s1, i);
        // Vehicle::reset: heading 0, 3 m/s, no lateral speed or yaw rate
        let (px, py, anchor) = match self.task {
            Task::Bypass { .. } => (start(0), start(1), start(0)),
            Task::Encounter => (start(1), Af::exact(0.0), Af::exact(0.0)),
        };
        let z = Af::exact(0.0);
        let mut x0 = [px, py, z, Af::exact(model::REF_SPEED), z, z];
        super::affine::reorient(&mut x0, &STATE_SLOTS);
        let mut branches = vec![Branch {
            x: x0,
            anchor,
            reached: None,
        }];
        let mut most = 1;
        let (along, across) = self.task.road_limits();
        if let Some(t) = tube.as_deref_mut() {
            t.push(self.plane(&x0, 0));
        }
        for k in 1..=self.steps {
            let t = k - 1;
            let mut next = Vec::with_capacity(branches.len());
            for br in &branches {
                let mut br = *br;
                let slot = 7 + 2 * ((k - 1) % WINDOW) as usize;
                if k > WINDOW {
                    let mut cols = STATE_SLOTS.to_vec();
                    cols.extend([slot, slot + 1]);
                    super::affine::reorient(&mut br.x, &cols);
                }
                let o = model::observe(&br.x, t, br.anchor, model::other(&self.task, t, None));
                let mut obs = Vec::with_capacity(o.len());
                for v in o {
                    // `as f32`: round to nearest, or overflow to infinity
                    if !(v.is_finite() && v.mag() < 1e38) {
                        return Err(Gap::Diverged { step: k });
                    }
                    obs.push(v.widen(U32 * v.mag() + f32::MIN_POSITIVE as f64));
                }
                for a in self.net.actions(&obs) {
                    let act = |j: usize| clamp1(a[j]);
                    let mut delta = Af::c(MAX_STEER) * act(0);
                    let mut ax = Af::c(MAX_ACCEL) * act(1);
                    // the actions' remainders as symbols of their own, so
                    // that the step moves the state numbers together
                    delta.symbolize(slot);
                    ax.symbolize(slot + 1);
                    let x = model::dynamics(&br.x, delta, ax);
                    if !x.iter().all(Af::is_finite) {
                        return Err(Gap::Diverged { step: k });
                    }
                    let h = model::constraint(&x, model::other(&self.task, k, None));
                    let hmax = h.range().1;
                    if hmax.is_nan() || hmax > 0.0 {
                        return Err(Gap::Unsafe {
                            step: k,
                            what: "the other car (two-disc constraint)".into(),
                        });
                    }
                    let (dx, dy) = model::road_offsets(&x, k, br.anchor);
                    let ((dxl, dxh), (dyl, dyh)) = (dx.range(), dy.range());
                    if !(dxl >= -along && dxh <= along && dyl >= -across && dyh <= across) {
                        return Err(Gap::Unsafe {
                            step: k,
                            what: "the road's limits (the episode would end)".into(),
                        });
                    }
                    let mut e = Branch { x, ..br };
                    if e.reached.is_none() {
                        let after = self.plane(&x, k);
                        if surely_meets(&self.p.goal, &after, self.tol) {
                            e.reached = Some(after);
                        }
                    }
                    next.push(e);
                }
            }
            if next.len() > MAX_BRANCHES {
                return Err(Gap::Branches { step: k });
            }
            most = most.max(next.len());
            branches = next;
            if let Some(tb) = tube.as_deref_mut() {
                let mut bx = Aabb::empty();
                for br in &branches {
                    bx = bx.union(&self.plane(&br.x, k));
                }
                tb.push(bx);
            }
        }
        let mut goal_box = Aabb::empty();
        for br in &branches {
            match br.reached {
                Some(bx) => goal_box = goal_box.union(&bx),
                None => return Err(Gap::MissesGoal),
            }
        }
        Ok(Proven {
            goal_box,
            branches: most,
        })
    }
}

/// `a.clamp(-1.0, 1.0)` for every value the form holds: the clamp moves a
/// value by at most the form's overshoot beyond `[-1, 1]`.
fn clamp1(a: Af) -> Af {
    let (lo, hi) = a.range();
    let over = (hi - 1.0).max(-1.0 - lo);
    if over > 0.0 { a.widen(over) } else { a }
}

/// For every end position in `b`, the simulator's goal test
/// (`step_meets_goal` with tolerance 0: the goal's box meets the step's and
/// the goal's distance to the step's segment is 0) holds, whatever the
/// step's start. Sufficient conditions, decided exactly:
/// - a rectangle or polygon holding `b` with depth `tol`: the end point is
///   then inside the region, which the distance reports as 0 (the region's
///   side test is geo's, with robust predicates);
/// - a segment along a coordinate line on which `b` lies exactly and within
///   the segment's ends: the robust orientation of the three points is
///   exactly 0 and the end point lies on the segment, so the segments
///   meet;
/// - a union: one of its parts.
///
/// Either way the end point lies in the goal's box, so the boxes meet.
pub fn surely_meets(goal: &Shape, b: &Aabb, tol: f64) -> bool {
    match goal {
        Shape::Rect { .. } | Shape::Polygon(_) => tol > 0.0 && goal.contains_box(b, 0.0, tol),
        Shape::Segment(c, d) => (0..2).any(|i| {
            let j = 1 - i;
            c[i] == d[i]
                && b.lo[i] == c[i]
                && b.hi[i] == c[i]
                && b.lo[j] >= c[j].min(d[j])
                && b.hi[j] <= c[j].max(d[j])
        }),
        Shape::Union(parts) => parts.iter().any(|q| surely_meets(q, b, tol)),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_goal_test_is_decided_exactly_on_rectangles_and_segments() {
        let rect = Shape::rect([30.0, 0.0], [0.6, 7.0], 0.0);
        let b = |lo: Pt, hi: Pt| Aabb::new(lo, hi);
        assert!(surely_meets(&rect, &b([29.8, -1.0], [29.9, 1.0]), 1e-9));
        // on the boundary: not by the stated depth
        assert!(!surely_meets(&rect, &b([29.7, -1.0], [29.9, 1.0]), 1e-9));
        assert!(!surely_meets(&rect, &b([29.8, -1.0], [29.9, 1.0]), 0.0));
        let seg = Shape::Segment([15.0, 20.0], [15.0, 80.0]);
        assert!(surely_meets(&seg, &b([15.0, 30.0], [15.0, 40.0]), 1e-9));
        let next = f64::from_bits(15.0f64.to_bits() + 1);
        assert!(!surely_meets(&seg, &b([15.0, 30.0], [next, 40.0]), 1e-9));
        assert!(!surely_meets(&seg, &b([next, 30.0], [next, 40.0]), 1e-9));
        assert!(!surely_meets(&seg, &b([15.0, 70.0], [15.0, 80.5]), 1e-9));
        // a slanted segment has no exact criterion here
        let slant = Shape::Segment([15.0, 20.0], [16.0, 80.0]);
        assert!(!surely_meets(&slant, &b([15.0, 20.0], [15.0, 20.0]), 1e-9));
        let union = Shape::Union(vec![rect.clone(), seg.clone()]);
        assert!(surely_meets(&union, &b([15.0, 30.0], [15.0, 40.0]), 1e-9));
        assert!(surely_meets(&union, &b([29.8, -1.0], [29.9, 1.0]), 1e-9));
        let disc = Shape::Disc {
            center: [30.0, 0.0],
            radius: 2.0,
        };
        assert!(!surely_meets(&disc, &b([30.0, 0.0], [30.0, 0.0]), 1e-9));
        // what the simulator's test says at those points
        for (shape, p) in [(&rect, [29.85, 0.5]), (&seg, [15.0, 35.0])] {
            let bb = shape.bbox();
            assert_eq!(shape.dist_segment([p[0] - 0.3, p[1]], p), 0.0);
            assert!(bb.contains(p));
        }
    }
}
