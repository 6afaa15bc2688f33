//! A planar double integrator with bounded acceleration, for any spec: the
//! obstacles, X_init and X_goal are the spec's own. Without `[dynamics]` both
//! axes are actuated (|a_i| <= max_accel, speed <= max_speed). With
//! `[dynamics]` it is exactly the verifier's model: the progress axis moves at
//! the fixed rate, the control axis is a double integrator with the spec's
//! acceleration and velocity bounds (the action's second number is unused),
//! and the episode lasts the horizon, so the verifier's certificates speak
//! about this simulator directly.

use super::{Mode, SimError, State, Step};
use crate::geometry::{Aabb, Pt, Shape};
use crate::kernel::policy::PointMassParams;
use crate::spec::Problem;

pub const OBS_DIM: usize = crate::kernel::policy::OBS_DIM;
/// Without `[dynamics]`, every step costs this much: the goal is a
/// minimum-time target, so waiting next to it is worse than entering it.
const TIME_COST: f64 = 0.05;

#[derive(Debug, Clone)]
pub struct PointMass {
    pub init: Shape,
    pub goal: Shape,
    goal_box: Aabb,
    obstacles: Vec<Shape>,
    footprint: f64,
    bounds: Aabb,
    map: Option<crate::spec::OccupancyMap>,
    cell: f64,
    pub dt: f64,
    pub max_accel: f64,
    pub max_speed: f64,
    pub steps: u32,
    /// The spec's `[dynamics]`, when the simulator follows it.
    follow: Option<crate::spec::Dynamics>,
    penalty: f64,
    /// The margin delta of training: [`Mode::Train`] penalizes h > -delta.
    pub(super) margin: f64,
    /// Bonus for reaching the goal (which ends the episode).
    goal_reward: f64,
    v0: Pt,
    goal_center: Pt,
    /// How close to a curve goal counts as reaching it.
    goal_tol: f64,
}

impl PointMass {
    pub fn new(p: &Problem) -> Result<PointMass, SimError> {
        let train = p.train.as_ref().ok_or(SimError::NoTrain)?;
        let dynamics = p.dynamics.as_ref();
        let PointMassParams {
            dt,
            max_accel,
            max_speed,
            steps,
            v0,
            goal_center,
        } = PointMassParams::of(p).map_err(SimError::Setup)?;
        Ok(PointMass {
            init: p.init.clone(),
            goal: p.goal.clone(),
            goal_box: p.goal.bbox(),
            obstacles: p.obstacles.iter().map(|o| o.shape.clone()).collect(),
            footprint: p.footprint_radius,
            bounds: p.bounds,
            map: p.map.clone(),
            cell: p.cell,
            dt,
            max_accel,
            max_speed,
            steps,
            follow: dynamics.cloned(),
            penalty: train.float("penalty").unwrap_or(10.0),
            margin: super::DEFAULT_CONSTRAINT_MARGIN,
            goal_reward: train.float("goal_reward").unwrap_or(10.0),
            v0,
            goal_center,
            goal_tol: 0.5 * max_speed * dt,
        })
    }

    pub fn reset(&self, start: Pt) -> State {
        State {
            x: [start[0], start[1], self.v0[0], self.v0[1], 0.0, 0.0],
            t: 0,
            anchor: 0.0,
            car_x: None,
        }
    }

    fn half_extent(&self) -> Pt {
        [
            0.5 * (self.bounds.hi[0] - self.bounds.lo[0]),
            0.5 * (self.bounds.hi[1] - self.bounds.lo[1]),
        ]
    }

    pub fn observe(&self, s: &State, out: &mut [f32]) {
        let c = self.bounds.center();
        let e = self.half_extent();
        let p = [s.x[0], s.x[1]];
        out[0] = ((p[0] - c[0]) / e[0]) as f32;
        out[1] = ((p[1] - c[1]) / e[1]) as f32;
        out[2] = (s.x[2] / self.max_speed) as f32;
        out[3] = (s.x[3] / self.max_speed) as f32;
        out[4] = ((self.goal_center[0] - p[0]) / e[0]) as f32;
        out[5] = ((self.goal_center[1] - p[1]) / e[1]) as f32;
    }

    fn goal_distance(&self, p: Pt) -> f64 {
        self.goal.signed_dist_point(p).max(0.0)
    }

    /// The step from `a` to `b` meets X_goal (a curve goal: comes within
    /// `goal_tol` of it), so a fast step cannot jump over a thin goal.
    fn in_goal(&self, a: Pt, b: Pt) -> bool {
        let tol = if self.goal.is_curve() {
            self.goal_tol
        } else {
            0.0
        };
        super::step_meets_goal(&self.goal, &self.goal_box, a, b, tol)
    }

    /// Constraint value of the motion from `a` to `b` (one step): the
    /// footprint radius minus the clearance of the swept segment from the
    /// nearest obstacle, positive when the segment meets an inflated obstacle
    /// or ends outside the space.
    pub fn constraint(&self, a: Pt, b: Pt) -> f64 {
        let mut h = f64::NEG_INFINITY;
        for o in &self.obstacles {
            let d = o.dist_segment(a, b);
            let hi = if d > 0.0 {
                self.footprint - d
            } else {
                self.footprint + (-o.signed_dist_point(b)).max(1e-9)
            };
            h = h.max(hi);
        }
        let lo = self.bounds.lo;
        let hi = self.bounds.hi;
        h = h.max(
            (lo[0] - b[0])
                .max(b[0] - hi[0])
                .max((lo[1] - b[1]).max(b[1] - hi[1])),
        );
        if let Some(m) = &self.map
            && let Some((c, r)) = m.pixel_at(b, 0.0)
            && m.is_obstacle(c, r)
        {
            h = h.max(self.cell);
        }
        h
    }

    /// The physical range of each action: the control axis's acceleration
    /// bounds with `[dynamics]` (the second action unused, kept at [-1, 1]),
    /// else +-max_accel on both axes.
    pub fn action_box(&self) -> [[f64; 2]; 2] {
        match &self.follow {
            Some(d) => [d.accel_bounds, [-1.0, 1.0]],
            None => [[-self.max_accel, self.max_accel]; 2],
        }
    }

    /// The acceleration an action asks for, and the step without speed limits.
    fn accelerate(&self, s: &State, a: [f64; 2]) -> ([f64; 2], [f64; 2], [f64; 2]) {
        let dt = self.dt;
        let p0 = [s.x[0], s.x[1]];
        let acc = match &self.follow {
            Some(d) => {
                let (lo, hi) = (d.accel_bounds[0], d.accel_bounds[1]);
                let mut acc = [0.0; 2];
                acc[1 - d.progress_axis] = lo + 0.5 * (a[0].clamp(-1.0, 1.0) + 1.0) * (hi - lo);
                acc
            }
            None => [
                self.max_accel * a[0].clamp(-1.0, 1.0),
                self.max_accel * a[1].clamp(-1.0, 1.0),
            ],
        };
        let v = [s.x[2] + acc[0] * dt, s.x[3] + acc[1] * dt];
        let p1 = [
            p0[0] + s.x[2] * dt + 0.5 * acc[0] * dt * dt,
            p0[1] + s.x[3] * dt + 0.5 * acc[1] * dt * dt,
        ];
        (acc, v, p1)
    }

    pub fn step(&self, s: &mut State, a: [f64; 2], mode: Mode) -> Step {
        let p0 = [s.x[0], s.x[1]];
        let s_v_before = [s.x[2], s.x[3]];
        let dt = self.dt;
        let (_, mut v, mut p1) = self.accelerate(s, a);
        if let Some(d) = &self.follow {
            // velocity bounds on the control axis: the exact motion that
            // brakes (or coasts) at the bound once it is reached
            let c = 1 - d.progress_axis;
            let (vlo, vhi) = (d.velocity_bounds[0], d.velocity_bounds[1]);
            if v[c] > vhi || v[c] < vlo {
                let bound = if v[c] > vhi { vhi } else { vlo };
                let acc = (v[c] - s.x[2 + c]) / dt;
                let t_hit = if acc != 0.0 {
                    ((bound - s.x[2 + c]) / acc).clamp(0.0, dt)
                } else {
                    0.0
                };
                p1[c] =
                    p0[c] + s.x[2 + c] * t_hit + 0.5 * acc * t_hit * t_hit + bound * (dt - t_hit);
                v[c] = bound;
            }
        }
        let speed = v[0].hypot(v[1]);
        if self.follow.is_none() && speed > self.max_speed {
            v = [v[0] * self.max_speed / speed, v[1] * self.max_speed / speed];
        }
        // the constraint of the motion as it was asked for; leaving the
        // space violates it (h > 0), and the box's walls then stop the mass
        // (the position is clamped and the outward velocity dropped); with
        // `[dynamics]` the episode goes on, so a near miss of a goal by a
        // wall is a penalty per step, not a cliff next to the goal
        let h = self.constraint(p0, p1);
        for i in 0..2 {
            let (lo, hi) = (self.bounds.lo[i], self.bounds.hi[i]);
            if p1[i] < lo || p1[i] > hi {
                p1[i] = p1[i].clamp(lo, hi);
                v[i] = 0.0;
            }
        }
        s.x = [p1[0], p1[1], v[0], v[1], 0.0, 0.0];
        s.t += 1;
        let progress = self.goal_distance(p0) - self.goal_distance(p1);
        let mut reward = match &self.follow {
            // the spec's own running cost (SPEC-FORMAT's [dynamics] cost)
            Some(d) => {
                let c = 1 - d.progress_axis;
                let acc = (v[c] - s_v_before[c]) / dt;
                0.5 * progress / (d.progress_rate.abs().max(1e-9) * dt)
                    - dt * (d.cost.track * (p1[c] - d.reference).powi(2)
                        + d.cost.speed * (v[c] - d.speed_reference).powi(2)
                        + d.cost.effort * acc * acc)
            }
            None => {
                0.5 * progress / (self.max_speed * dt)
                    - 0.01 * (a[0] * a[0] + a[1] * a[1])
                    - TIME_COST
            }
        };
        if h > mode.threshold(self.margin) {
            reward -= self.penalty;
        }
        let in_goal = self.in_goal(p0, p1);
        if in_goal {
            reward += self.goal_reward;
        }
        // Free (no `[dynamics]`): a violation ends the episode, the penalty
        // once. Per-step penalties there let a mass pinned to a wall pile up
        // -10 a step for the rest of the episode; on specs/ring.toml those
        // returns (to -1,200) swamped the critic and SAC and MUPO never
        // learned to enter the goal (0/1001), with the end on violation both
        // reach it from every swept start (30,000 quick iterations). With
        // `[dynamics]` the episode is the verifier's fixed horizon and the
        // penalty stays per step (ending there, pillar-point seed 0 went from
        // safe everywhere to 723/1006).
        let fail = self.follow.is_none() && h > 0.0 && !in_goal;
        Step {
            reward,
            h,
            terminal: fail,
            absorbing: in_goal || fail,
            done: in_goal || fail || s.t >= self.steps,
            in_goal,
            outside_envelope: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{self, LoadOptions};
    use std::path::Path;

    fn ring() -> PointMass {
        let p = spec::load(Path::new("specs/ring.toml"), &LoadOptions::default()).expect("ring");
        PointMass::new(&p).expect("point mass")
    }

    #[test]
    fn one_step_is_the_exact_double_integrator() {
        let m = ring();
        let mut s = m.reset([2.0, 0.0]);
        let st = m.step(&mut s, [1.0, -0.5], Mode::Eval);
        // a = (1, -0.5) m/s^2, dt = 0.1: p = p0 + a dt^2 / 2, v = a dt
        assert!((s.x[0] - 2.005).abs() < 1e-12 && (s.x[1] + 0.0025).abs() < 1e-12);
        assert!((s.x[2] - 0.1).abs() < 1e-12 && (s.x[3] + 0.05).abs() < 1e-12);
        // progress toward the goal box at x = 3.7.. : 0.005 m of 0.2 m possible
        let expect = 0.5 * 0.005 / 0.2 - 0.01 * 1.25 - TIME_COST;
        assert!((st.reward - expect).abs() < 1e-9, "{}", st.reward);
        assert!(st.h < 0.0 && !st.done);
    }

    #[test]
    fn constraint_is_signed_clearance_and_catches_a_jump_through() {
        let m = ring();
        // pillar of radius 0.5 at the origin
        assert!((m.constraint([1.0, 0.0], [1.0, 0.0]) + 0.5).abs() < 1e-12);
        assert!(m.constraint([0.2, 0.0], [0.2, 0.0]) > 0.0);
        // both ends outside, the step passes through the pillar
        assert!(m.constraint([-0.6, 0.0], [0.6, 0.0]) > 0.0);
        // outside the space
        assert!(m.constraint([4.9, 0.0], [5.1, 0.0]) > 0.0);
    }

    #[test]
    fn reaching_the_goal_ends_with_a_bonus() {
        let m = ring();
        let mut s = m.reset([4.0, 0.0]);
        let st = m.step(&mut s, [0.0, 0.0], Mode::Eval);
        assert!(st.in_goal && st.done && !st.terminal && st.reward > 9.0);
        // the goal is absorbing: no value is bootstrapped past it (a learner
        // that did would add the bonus again and again through V(goal))
        assert!(st.absorbing);
        // without [dynamics], a step that leaves the space violates the
        // constraint and ends the episode with the penalty, once
        let mut s = m.reset([4.95, 0.0]);
        s.x[2] = 2.0;
        let st = m.step(&mut s, [1.0, 0.0], Mode::Eval);
        assert!(st.h > 0.0 && st.done && st.terminal && st.absorbing);
        assert!(st.reward < -9.0 && st.reward > -11.0, "{}", st.reward);
        // so does a step into the pillar
        let mut s = m.reset([0.65, 0.0]);
        s.x[2] = -2.0;
        let st = m.step(&mut s, [-1.0, 0.0], Mode::Eval);
        assert!(st.h > 0.0 && st.terminal && st.done);
        // a step that comes near without touching is only penalized in
        // training (the reference's margin h > -0.1) and goes on
        let mut s = m.reset([0.56, 0.0]);
        let st = m.step(&mut s, [0.0, 0.0], Mode::Train);
        assert!(st.h > -0.1 && st.h < 0.0 && !st.done && st.reward < -9.0);
        // running out of steps is not
        let mut s = m.reset([2.0, 0.0]);
        s.t = m.steps - 1;
        let st = m.step(&mut s, [0.0, 0.0], Mode::Eval);
        assert!(st.done && !st.in_goal && !st.absorbing);
    }

    #[test]
    fn with_dynamics_a_wall_stops_the_mass_and_the_episode_goes_on() {
        let p = spec::load(
            Path::new("specs/pillar-point.toml"),
            &LoadOptions::default(),
        )
        .expect("pillar-point");
        let m = PointMass::new(&p).expect("point mass");
        let y_hi = p.bounds.hi[1];
        let mut s = m.reset([0.0, y_hi - 0.01]);
        s.x[3] = 1.0;
        let st = m.step(&mut s, [1.0, 0.0], Mode::Eval);
        assert!(st.h > 0.0 && !st.done && !st.terminal && !st.absorbing);
        assert!(st.reward < -9.0);
        assert!(s.x[1] == y_hi && s.x[3] == 0.0);
    }
}
