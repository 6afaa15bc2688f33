//! The paper's three-degree-of-freedom vehicle (REFERENCE.md, "Vehicle
//! model" and "Tasks"), with the semi-implicit discretization of Ge et al.
//! (2021) and the two-disc collision model.

use super::{Mode, SimError, State, Step};
use crate::geometry::{Aabb, Pt, Shape};
use crate::kernel::policy::real::wrap_f64 as wrap;
use crate::kernel::policy::vehicle as model;
use crate::spec::{Dynamics, Problem};

pub use model::{DT, MAX_ACCEL, MAX_STEER, OBS_DIM, REF_SPEED, Task, dynamics};
pub const PENALTY: f64 = 10.0;
pub const FAIL_REWARD: f64 = -100.0;

#[derive(Debug, Clone)]
pub struct Vehicle {
    pub task: Task,
    pub init: Shape,
    pub goal: Shape,
    goal_box: Aabb,
    /// Bypass: the range the parked car's distance ahead of the ego's start
    /// is drawn from in each training and evaluation episode (the published
    /// code draws 10 to 25 m); None for the Encounter.
    pub car_distance: Option<[f64; 2]>,
    /// The spec's `[dynamics]` envelope (for the abstraction monitor) and
    /// which of the vehicle's world axes is its control axis.
    envelope: Option<(Dynamics, usize)>,
    steps: u32,
    /// The margin delta of training: [`Mode::Train`] penalizes h > -delta
    /// (judged before the step).
    pub(super) margin: f64,
}

impl Vehicle {
    pub fn new(p: &Problem) -> Result<Vehicle, SimError> {
        p.train.as_ref().ok_or(SimError::NoTrain)?;
        let model::VehicleParams {
            task,
            steps,
            car_distance,
        } = model::VehicleParams::of(p).map_err(SimError::Setup)?;
        // The vehicle's world axes: bypass uses the spec's (x, y) plane
        // directly; encounter's spec plane is (t, s) and s is the world x.
        let envelope = p.dynamics.clone().map(|d| {
            let control = 1 - d.progress_axis;
            let world_axis = match task {
                Task::Bypass { .. } => control,
                Task::Encounter => 0,
            };
            (d, world_axis)
        });
        Ok(Vehicle {
            task,
            car_distance,
            init: p.init.clone(),
            goal: p.goal.clone(),
            goal_box: p.goal.bbox(),
            envelope,
            steps,
            margin: super::DEFAULT_CONSTRAINT_MARGIN,
        })
    }

    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// The ego starts at heading 0 and 3 m/s; bypass: at the start point
    /// (x, y), with the reference starting level with it; encounter: at x =
    /// the start's control coordinate (the offset dx0 in [-8, 8]), y = 0,
    /// with the reference starting at the origin, as the published
    /// implementation places it (the crossing car is 13 m ahead of the
    /// reference, not of the ego). The reference runs at 3 m/s along y = 0.
    pub fn reset(&self, start: Pt) -> State {
        let (x, y, anchor) = match self.task {
            Task::Bypass { .. } => (start[0], start[1], start[0]),
            Task::Encounter => (start[1], 0.0, 0.0),
        };
        State {
            x: [x, y, 0.0, REF_SPEED, 0.0, 0.0],
            t: 0,
            anchor,
            car_x: None,
        }
    }

    /// As [`Vehicle::reset`], with the Bypass car `d` ahead of the ego's
    /// start, `d` uniform in the configured range (one draw from `rng`, none
    /// for the Encounter).
    pub fn reset_episode<R: rand::Rng>(&self, start: Pt, rng: &mut R) -> State {
        let mut s = self.reset(start);
        if let Some([lo, hi]) = self.car_distance {
            let u: f64 = rng.random();
            s.car_x = Some(s.anchor + lo + u * (hi - lo));
        }
        s
    }

    /// Position in the spec's plane: (x, y) for bypass, (t, x) for encounter.
    pub fn plane_position(&self, s: &State) -> Pt {
        match self.task {
            Task::Bypass { .. } => [s.x[0], s.x[1]],
            Task::Encounter => [s.t as f64 * DT, s.x[0]],
        }
    }

    fn reference(&self, s: &State, ahead: u32) -> [f64; 4] {
        [
            model::reference_x(s.anchor, s.t, ahead),
            0.0,
            0.0,
            REF_SPEED,
        ]
    }

    /// The other car's pose and speed in state `s`: (x, y, heading, speed).
    pub fn other(&self, s: &State) -> [f64; 4] {
        model::other(&self.task, s.t, s.car_x)
    }

    /// Two-disc constraint: 2 r - (least distance between disc centres).
    pub fn constraint(&self, s: &State) -> f64 {
        model::constraint(&s.x, self.other(s))
    }

    pub fn observe(&self, s: &State, out: &mut [f32]) {
        let o = model::observe(&s.x, s.t, s.anchor, self.other(s));
        for (slot, v) in out.iter_mut().zip(o) {
            *slot = v as f32;
        }
    }

    pub fn step(&self, s: &mut State, a: [f64; 2], mode: Mode) -> Step {
        let delta = MAX_STEER * a[0].clamp(-1.0, 1.0);
        let ax = MAX_ACCEL * a[1].clamp(-1.0, 1.0);
        let before = world_velocity(&s.x);
        let p_before = self.plane_position(s);
        let r = self.reference(s, 0);
        // reward of the state the action is applied in (REFERENCE.md)
        let (dx, dy) = (s.x[0] - r[0], s.x[1] - r[1]);
        let dphi = wrap(s.x[2] - r[2]);
        let du = s.x[3] - r[3];
        let w0 = s.x[5];
        // the penalty judges the state the action is applied in, as the
        // published compute_reward does (it runs before the dynamics)
        let h_before = self.constraint(s);
        let mut reward = match self.task {
            Task::Bypass { .. } => {
                0.5 - 0.01
                    * (2.0 * dx * dx
                        + 2.0 * dy * dy
                        + 500.0 * dphi * dphi
                        + 50.0 * du * du
                        + 1000.0 * w0 * w0
                        + 1000.0 * delta * delta
                        + 50.0 * ax * ax)
            }
            // the published Encounter reward: no dx term (the ego may pass
            // first or yield), |dy| instead of dy^2, a tenth of the speed weight
            Task::Encounter => {
                0.5 - 0.01
                    * (50.0 * dy.abs()
                        + 500.0 * dphi * dphi
                        + 5.0 * du * du
                        + 1000.0 * w0 * w0
                        + 1000.0 * delta * delta
                        + 50.0 * ax * ax)
            }
        };
        s.x = dynamics(&s.x, delta, ax);
        s.t += 1;
        let h = self.constraint(s);
        if h_before > mode.threshold(self.margin) {
            reward -= PENALTY;
        }
        let (dx, dy) = model::road_offsets(&s.x, s.t, s.anchor);
        let (along, across) = self.task.road_limits();
        let terminal = dx.abs() > along || dy.abs() > across;
        if terminal {
            reward += FAIL_REWARD;
        }
        let after = world_velocity(&s.x);
        let outside_envelope = self.envelope.as_ref().is_some_and(|(d, axis)| {
            let acc = (after[*axis] - before[*axis]) / DT;
            let slack = 1e-9 * d.accel_bounds[1].abs().max(d.accel_bounds[0].abs());
            acc < d.accel_bounds[0] - slack || acc > d.accel_bounds[1] + slack
        });
        Step {
            reward,
            h,
            terminal,
            absorbing: terminal,
            done: terminal || s.t >= self.steps,
            // the step's segment meets X_goal: a car at 8 m/s moves 0.8 m a
            // step and would jump over a thinner goal strip between samples
            in_goal: super::step_meets_goal(
                &self.goal,
                &self.goal_box,
                p_before,
                self.plane_position(s),
                0.0,
            ),
            outside_envelope,
        }
    }
}

fn world_velocity(x: &[f64; 6]) -> [f64; 2] {
    let (sn, cs) = x[2].sin_cos();
    [x[3] * cs - x[4] * sn, x[3] * sn + x[4] * cs]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{self, LoadOptions};
    use model::DISC_RADIUS;
    use std::path::Path;

    fn bypass() -> Vehicle {
        let p = spec::load(Path::new("specs/bypass.toml"), &LoadOptions::default())
            .expect("bypass spec");
        Vehicle::new(&p).expect("vehicle")
    }

    #[test]
    fn straight_ahead_step_matches_the_equations_by_hand() {
        // heading 0, u = 3, v = w = 0, delta = 0, a_x = 1.5:
        // x+ = 0 + 0.1 * 3 = 0.3, u+ = 3.15, v+ = w+ = 0.
        let x = dynamics(&[0.0, 0.0, 0.0, 3.0, 0.0, 0.0], 0.0, 1.5);
        let want = [0.3, 0.0, 0.0, 3.15, 0.0, 0.0];
        for (a, b) in x.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{x:?}");
        }
    }

    #[test]
    fn steering_step_matches_the_equations_by_hand() {
        // delta = 0.1, u = 3, v = w = 0:
        // v+ = (-dt k_f delta u) / (m u - dt (k_f + k_r))
        //    = (0.1 * 128915.5 * 0.1 * 3) / (1412 * 3 + 0.1 * 214859.1)
        // w+ = (-dt l_f k_f delta u) / (I_z u - dt (l_f^2 k_f + l_r^2 k_r))
        let x = dynamics(&[0.0, 0.0, 0.0, 3.0, 0.0, 0.0], 0.1, 0.0);
        let v = 0.1 * 128915.5 * 0.1 * 3.0 / (1412.0 * 3.0 + 0.1 * 214859.1);
        let w = 0.1 * 1.06 * 128915.5 * 0.1 * 3.0
            / (1536.7 * 3.0 + 0.1 * (1.06f64.powi(2) * 128915.5 + 1.85f64.powi(2) * 85943.6));
        assert!((x[4] - v).abs() < 1e-12, "{} vs {v}", x[4]);
        assert!((x[5] - w).abs() < 1e-12, "{} vs {w}", x[5]);
        // left steer turns left (positive yaw rate and lateral speed)
        assert!(x[4] > 0.0 && x[5] > 0.0);
        // position and heading use the state before the step
        assert!((x[0] - 0.3).abs() < 1e-12 && x[1] == 0.0 && x[2] == 0.0);
    }

    #[test]
    fn two_disc_constraint_is_the_capsule_of_reference_md() {
        let v = bypass();
        assert_eq!(
            v.task,
            Task::Bypass {
                car_x: 10.0,
                car_y: 0.0
            }
        );
        let at = |x: f64, y: f64| State {
            x: [x, y, 0.0, 3.0, 0.0, 0.0],
            t: 0,
            anchor: 0.0,
            car_x: None,
        };
        // beside the car centre: violated inside 2 * 1.414, safe outside
        assert!(v.constraint(&at(10.0, 2.8)) > 0.0);
        assert!(v.constraint(&at(10.0, 2.9)) < 0.0);
        // far behind: ego front disc at x + 1.4 vs car rear disc at 8.6
        let h = v.constraint(&at(0.0, 0.0));
        assert!((h - (2.0 * DISC_RADIUS - 7.2)).abs() < 1e-12, "{h}");
    }

    #[test]
    fn a_fast_step_across_the_thin_goal_strip_reaches_it() {
        // X_goal: x in [29.7, 30.3], |y| <= 1.5; at 8 m/s a step is 0.8 m,
        // so both ends of this step lie outside the strip
        let v = bypass();
        let at = |x: f64| State {
            x: [x, 0.0, 0.0, 8.0, 0.0, 0.0],
            t: 0,
            anchor: 0.0,
            car_x: None,
        };
        let mut s = at(29.6);
        let st = v.step(&mut s, [0.0, 0.0], Mode::Eval);
        assert!(s.x[0] > 30.3 && st.in_goal, "{}", s.x[0]);
        let mut s = at(28.0);
        assert!(!v.step(&mut s, [0.0, 0.0], Mode::Eval).in_goal);
    }

    #[test]
    fn reward_of_the_reference_state_and_penalty() {
        let v = bypass();
        let mut s = v.reset([0.0, 0.0]);
        let st = v.step(&mut s, [0.0, 0.0], Mode::Eval);
        assert!((st.reward - 0.5).abs() < 1e-12);
        assert!(!st.done && !st.terminal && st.h < 0.0);
        // 1 m off the reference with full steering: 0.5 - 0.01 (2 + 1000 * 0.25)
        let mut s = v.reset([0.0, 1.0]);
        let st = v.step(&mut s, [1.0, 0.0], Mode::Eval);
        assert!((st.reward - (0.5 - 0.01 * (2.0 + 250.0))).abs() < 1e-12);
        // inside the car: penalty 10
        let mut s = v.reset([10.0, 0.0]);
        s.anchor = 10.0;
        let st = v.step(&mut s, [0.0, 0.0], Mode::Eval);
        assert!(st.h > 0.0 && (st.reward - (0.5 - PENALTY)).abs() < 1e-12);
    }

    fn encounter() -> Vehicle {
        let p = spec::load(Path::new("specs/encounter.toml"), &LoadOptions::default())
            .expect("encounter spec");
        Vehicle::new(&p).expect("vehicle")
    }

    #[test]
    fn encounter_reward_is_the_published_formula() {
        let v = encounter();
        // the reference starts at the origin, not at the ego's start
        let s = v.reset([0.0, -5.0]);
        assert_eq!((s.x[0], s.x[1], s.anchor), (-5.0, 0.0, 0.0));
        // a constructed state: 5 m behind the reference, 0.4 m left of it,
        // heading 0.1, 3.5 m/s, yaw rate 0.05; action (0.2, -0.4) in [-1, 1]
        let mut s = State {
            x: [-5.0, 0.4, 0.1, 3.5, 0.02, 0.05],
            t: 0,
            anchor: 0.0,
            car_x: None,
        };
        let st = v.step(&mut s, [0.2, -0.4], Mode::Eval);
        let (delta, ax) = (0.2 * 0.5, -0.4 * 1.5);
        // 0.5 - 0.01 (50 |dy| + 500 dphi^2 + 5 du^2 + 1000 w^2 + 1000 delta^2 + 50 a_x^2),
        // no dx term: 5 m behind costs nothing
        let want = 0.5
            - 0.01
                * (50.0 * 0.4
                    + 500.0 * 0.01
                    + 5.0 * 0.25
                    + 1000.0 * 0.0025
                    + 1000.0 * delta * delta
                    + 50.0 * ax * ax);
        assert!((st.reward - want).abs() < 1e-12, "{} vs {want}", st.reward);
        assert!(st.h < 0.0 && !st.terminal);
        // the Bypass formula at the same state would charge 2 dx^2 = 50 for dx = -5
        let bypass = 0.5
            - 0.01
                * (2.0 * 25.0
                    + 2.0 * 0.16
                    + 500.0 * 0.01
                    + 50.0 * 0.25
                    + 1000.0 * 0.0025
                    + 1000.0 * delta * delta
                    + 50.0 * ax * ax);
        assert!(st.reward - bypass > 0.4, "{} vs {bypass}", st.reward);
    }

    #[test]
    fn encounter_ends_twenty_metres_from_the_reference() {
        let v = encounter();
        let at = |x: f64| State {
            x: [x, 0.0, 0.0, 3.0, 0.0, 0.0],
            t: 0,
            anchor: 0.0,
            car_x: None,
        };
        // after the step the reference is at 0.3 and the ego at x + 0.3
        let mut s = at(-20.05);
        let st = v.step(&mut s, [0.0, 0.0], Mode::Eval);
        assert!(st.terminal && st.done && st.reward < -99.0);
        let mut s = at(-19.95);
        assert!(!v.step(&mut s, [0.0, 0.0], Mode::Eval).terminal);
        let mut s = at(20.05);
        assert!(v.step(&mut s, [0.0, 0.0], Mode::Eval).terminal);
        // and 2 m off the road, as before
        let mut s = State {
            x: [0.0, 2.05, 0.0, 3.0, 0.0, 0.0],
            ..at(0.0)
        };
        assert!(v.step(&mut s, [0.0, 0.0], Mode::Eval).terminal);
    }

    #[test]
    fn the_penalty_judges_the_state_before_the_step() {
        let v = bypass();
        // heading 0 at 3 m/s on the reference behind the car: h = 2 r - 7.2 + x
        let at = |x: f64| State {
            x: [x, 0.0, 0.0, 3.0, 0.0, 0.0],
            t: 0,
            anchor: x,
            car_x: None,
        };
        // x = 4.2: h = -0.172 before (beyond the training margin -0.1), +0.128 after
        let mut s = at(4.2);
        let st = v.step(&mut s, [0.0, 0.0], Mode::Train);
        assert!(
            (st.h - (2.0 * DISC_RADIUS - 7.2 + 4.5)).abs() < 1e-9,
            "{}",
            st.h
        );
        assert!(
            st.h > 0.0 && (st.reward - 0.5).abs() < 1e-12,
            "{}",
            st.reward
        );
        // x = 4.5: violated before the step, penalized
        let mut s = at(4.5);
        let st = v.step(&mut s, [0.0, 0.0], Mode::Eval);
        assert!((st.reward - (0.5 - PENALTY)).abs() < 1e-12, "{}", st.reward);
        // x = 4.3: h = -0.072 before, inside the training margin only
        let mut s = at(4.3);
        assert!((v.step(&mut s, [0.0, 0.0], Mode::Train).reward - (0.5 - PENALTY)).abs() < 1e-12);
        let mut s = at(4.3);
        assert!((v.step(&mut s, [0.0, 0.0], Mode::Eval).reward - 0.5).abs() < 1e-12);
    }

    /// The bypass spec with extra `[train]` lines (its last section).
    fn bypass_with(extra: &str) -> Result<Vehicle, SimError> {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("bypass.toml");
        let text = std::fs::read_to_string("specs/bypass.toml").expect("spec");
        std::fs::write(&path, format!("{text}{extra}\n")).expect("write");
        let p = spec::load(&path, &LoadOptions::default()).expect("spec loads");
        let t = p.train.as_ref().expect("train");
        assert!(t.unknown.is_empty(), "{:?}", t.unknown);
        Vehicle::new(&p)
    }

    #[test]
    fn bypass_car_distance_is_drawn_per_episode_and_can_be_fixed() {
        use rand::SeedableRng;
        let v = bypass();
        assert_eq!(v.car_distance, Some([10.0, 25.0]));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let xs: Vec<f64> = (0..2000)
            .map(|_| v.reset_episode([0.0, 0.5], &mut rng).car_x.expect("drawn"))
            .collect();
        assert!(xs.iter().all(|x| (10.0..=25.0).contains(x)));
        let lo = xs.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        assert!(
            lo < 10.1 && hi > 24.9 && (mean - 17.5).abs() < 0.3,
            "{lo} {hi} {mean}"
        );
        // the episode's car is the one the constraint and observation see
        let mut s = v.reset([0.0, 0.0]);
        s.car_x = Some(20.0);
        let mut o = [0f32; OBS_DIM];
        v.observe(&s, &mut o);
        assert_eq!(o[10], 20.0);
        assert!((v.constraint(&s) - (2.0 * DISC_RADIUS - 17.2)).abs() < 1e-12);
        // reset (the sweeps) keeps the spec's car at 10 m, its worst case
        assert_eq!(v.reset([0.0, 0.3]).car_x, None);
        assert!((v.constraint(&v.reset([0.0, 0.0])) - (2.0 * DISC_RADIUS - 7.2)).abs() < 1e-12);
        // both ends set equal: a fixed car
        let fixed = bypass_with("car_distance_min = 10.0\ncar_distance_max = 10.0").expect("fixed");
        for _ in 0..20 {
            assert_eq!(fixed.reset_episode([0.0, 1.0], &mut rng).car_x, Some(10.0));
        }
        let e = bypass_with("car_distance_min = 30.0").expect_err("30 > 25");
        assert!(e.to_string().contains("exceeds car_distance_max"), "{e}");
        // the Encounter draws nothing
        let enc = encounter();
        let before = rng.clone();
        assert_eq!(enc.reset_episode([0.0, 1.0], &mut rng).car_x, None);
        assert_eq!(rng, before);
    }

    #[test]
    fn leaving_the_road_ends_the_episode() {
        let v = bypass();
        let mut s = v.reset([0.0, 10.5]);
        let st = v.step(&mut s, [1.0, 0.0], Mode::Eval);
        assert!(st.terminal && st.done && st.reward < -99.0);
    }

    #[test]
    fn observation_in_the_ego_frame() {
        let v = bypass();
        let s = v.reset([0.0, 1.0]);
        let mut o = [0f32; OBS_DIM];
        v.observe(&s, &mut o);
        // reference at (0, 0): 1 m to the right of the ego
        assert_eq!(&o[..6], &[0.0, -1.0, 0.0, 0.0, 0.0, 0.0]);
        // next reference point 0.3 m ahead
        assert!((o[6] - 0.3).abs() < 1e-6 && (o[7] + 1.0).abs() < 1e-6);
        // parked car 10 m ahead, 1 m to the right, speed 0
        assert_eq!(&o[10..], &[10.0, -1.0, 0.0, 0.0]);
    }

    #[test]
    fn monitor_counts_lateral_accelerations_beyond_the_envelope() {
        let v = bypass();
        // full steering at 3 m/s gives far more than 1.69 m/s^2 in one step
        let mut s = v.reset([0.0, 0.0]);
        let mut outside = 0;
        for _ in 0..10 {
            outside += v.step(&mut s, [1.0, 0.0], Mode::Eval).outside_envelope as u32;
        }
        assert!(outside > 0);
        let mut s = v.reset([0.0, 0.0]);
        for _ in 0..10 {
            assert!(!v.step(&mut s, [0.0, 0.0], Mode::Eval).outside_envelope);
        }
    }
}
