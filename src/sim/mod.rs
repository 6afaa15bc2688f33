//! Simulators built from a spec's `[train]` section.
//!
//! Two environments share one interface ([`Sim`]): `vehicle-3dof`, the
//! paper's three-degree-of-freedom vehicle on its Bypass and Encounter tasks
//! (every constant from REFERENCE.md), and `point-mass`, a planar double
//! integrator for any spec. Actions are in `[-1, 1]^dim`; each simulator
//! scales them to its physical bounds. A start is a point of the spec's plane
//! (a point of X_init); [`Sim::reset`] turns it into a full state.

pub mod point_mass;
mod vehicle;

pub use point_mass::PointMass;
pub use vehicle::{Task, Vehicle};

use crate::geometry::{Aabb, Pt, Shape};
use crate::spec::{Problem, TrainEnv};
use rand::Rng;
use thiserror::Error;

/// Everything a simulator keeps of one running episode.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct State {
    /// Model state (vehicle: x, y, phi, u, v, w; point mass: px, py, vx, vy).
    pub x: [f64; 6],
    /// Steps taken in this episode.
    pub t: u32,
    /// Where the reference (vehicle) starts along its road.
    pub anchor: f64,
    /// Where this episode parks the Bypass car along the road (drawn by
    /// [`Sim::reset_episode`]); None: the spec's own obstacle.
    #[serde(default)]
    pub car_x: Option<f64>,
}

/// What one step returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Reward including the constraint penalty (the vehicle judges the
    /// state before the step, as the published code does; the point mass
    /// whole motion of the step).
    pub reward: f64,
    /// Constraint value after the step: > 0 is a violation.
    pub h: f64,
    /// The episode ended by failure (out of the road, out of bounds).
    pub terminal: bool,
    /// No reward follows this step (failure, or the goal reached where
    /// reaching it ends the episode): the learner's value target does not
    /// bootstrap past it. Running out of steps is not absorbing.
    pub absorbing: bool,
    /// The episode is over (terminal, goal reached, or out of steps).
    pub done: bool,
    /// The position after the step lies in X_goal.
    pub in_goal: bool,
    /// The step's acceleration along the spec's control axis left the
    /// envelope `[dynamics]` declares (always false without `[dynamics]`).
    pub outside_envelope: bool,
}

#[derive(Debug, Error)]
pub enum SimError {
    #[error(
        "spec has no [train] section: add `[train]` with `env = \"point-mass\"` or `env = \"vehicle-3dof\"`"
    )]
    NoTrain,
    #[error("{0}")]
    Setup(String),
}

/// The step from `a` to `b` comes within `tol` of X_goal (meets it for
/// `tol = 0`), so a fast step cannot jump a thin goal between samples.
/// `goal_box` is the goal's bounding box: steps far from it skip the exact
/// distance, which runs on every step of every environment.
pub(crate) fn step_meets_goal(goal: &Shape, goal_box: &Aabb, a: Pt, b: Pt, tol: f64) -> bool {
    let mut step = Aabb::empty();
    step.add(a);
    step.add(b);
    step.intersects(&goal_box.inflate(tol)) && goal.dist_segment(a, b) <= tol
}

/// A simulator (static dispatch over the two environments).
#[derive(Debug, Clone)]
pub enum Sim {
    PointMass(PointMass),
    Vehicle(Vehicle),
}

/// The constraint margin delta of training when `[train]
/// constraint_margin` does not set one: the reference implementation's 0.1.
pub const DEFAULT_CONSTRAINT_MARGIN: f64 = 0.1;

/// How the reward penalizes the constraint: during training from
/// `h > -delta` (the simulator's constraint margin, by default the
/// reference implementation's [`DEFAULT_CONSTRAINT_MARGIN`]), in evaluation
/// from `h > 0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Train,
    Eval,
}

impl Mode {
    /// The value of h above which a step is penalized, for a simulator
    /// whose training margin is `delta`.
    pub fn threshold(self, delta: f64) -> f64 {
        match self {
            Mode::Train => -delta,
            Mode::Eval => 0.0,
        }
    }
}

impl Sim {
    /// Builds the simulator the spec's `[train] env` names.
    /// Its training margin is the spec's `[train] constraint_margin`
    /// (default [`DEFAULT_CONSTRAINT_MARGIN`]); a trainer sets its own run's
    /// with [`Sim::set_constraint_margin`].
    pub fn from_problem(p: &Problem) -> Result<Sim, SimError> {
        let train = p.train.as_ref().ok_or(SimError::NoTrain)?;
        let mut sim = match train.env {
            Some(TrainEnv::PointMass) => Sim::PointMass(PointMass::new(p)?),
            Some(TrainEnv::Vehicle3Dof) => Sim::Vehicle(Vehicle::new(p)?),
            None => return Err(SimError::NoTrain),
        };
        if let Some(delta) = train.float("constraint_margin") {
            sim.set_constraint_margin(delta)?;
        }
        Ok(sim)
    }

    /// The margin delta of training: [`Mode::Train`] penalizes h > -delta.
    pub fn constraint_margin(&self) -> f64 {
        match self {
            Sim::PointMass(s) => s.margin,
            Sim::Vehicle(s) => s.margin,
        }
    }

    /// Sets the margin delta of training (finite and >= 0).
    pub fn set_constraint_margin(&mut self, delta: f64) -> Result<(), SimError> {
        if !(delta.is_finite() && delta >= 0.0) {
            return Err(SimError::Setup(format!(
                "[train] constraint_margin must be a finite number >= 0, got {delta}"
            )));
        }
        match self {
            Sim::PointMass(s) => s.margin = delta,
            Sim::Vehicle(s) => s.margin = delta,
        }
        Ok(())
    }

    pub fn name(&self) -> &'static str {
        match self {
            Sim::PointMass(_) => "point-mass",
            Sim::Vehicle(_) => "vehicle-3dof",
        }
    }

    pub fn obs_dim(&self) -> usize {
        match self {
            Sim::PointMass(_) => point_mass::OBS_DIM,
            Sim::Vehicle(_) => vehicle::OBS_DIM,
        }
    }

    pub fn act_dim(&self) -> usize {
        2
    }

    /// The physical range `[lo, hi]` each action in `[-1, 1]` maps to
    /// (affinely), per action dimension.
    pub fn action_box(&self) -> [[f64; 2]; 2] {
        match self {
            Sim::PointMass(s) => s.action_box(),
            Sim::Vehicle(_) => [
                [-vehicle::MAX_STEER, vehicle::MAX_STEER],
                [-vehicle::MAX_ACCEL, vehicle::MAX_ACCEL],
            ],
        }
    }

    /// Seconds per step.
    pub fn dt(&self) -> f64 {
        match self {
            Sim::PointMass(s) => s.dt,
            Sim::Vehicle(_) => vehicle::DT,
        }
    }

    /// The start set the simulator draws from.
    pub fn init(&self) -> &Shape {
        match self {
            Sim::PointMass(s) => &s.init,
            Sim::Vehicle(s) => &s.init,
        }
    }

    /// A state at the given start point (a point of the spec's plane), with
    /// the spec's own obstacles (what the sweeps and the verifier judge).
    pub fn reset(&self, start: Pt) -> State {
        match self {
            Sim::PointMass(s) => s.reset(start),
            Sim::Vehicle(s) => s.reset(start),
        }
    }

    /// A state at the given start point for a training or evaluation
    /// episode: as [`Sim::reset`], and on the vehicle's Bypass the parked
    /// car at a distance drawn from `[train] car_distance_min` ..
    /// `car_distance_max` (the published 10 to 25 m by default). Draws
    /// nothing from `rng` where nothing is random.
    pub fn reset_episode<R: Rng>(&self, start: Pt, rng: &mut R) -> State {
        match self {
            Sim::PointMass(s) => s.reset(start),
            Sim::Vehicle(s) => s.reset_episode(start, rng),
        }
    }

    /// Writes the observation of `s` into `out` (`obs_dim` numbers).
    pub fn observe(&self, s: &State, out: &mut [f32]) {
        match self {
            Sim::PointMass(m) => m.observe(s, out),
            Sim::Vehicle(m) => m.observe(s, out),
        }
    }

    /// Advances `s` by one step under the action `a` in `[-1, 1]^2`.
    pub fn step(&self, s: &mut State, a: [f64; 2], mode: Mode) -> Step {
        match self {
            Sim::PointMass(m) => m.step(s, a, mode),
            Sim::Vehicle(m) => m.step(s, a, mode),
        }
    }

    /// The position of the state in the spec's plane.
    pub fn position(&self, s: &State) -> Pt {
        match self {
            Sim::PointMass(_) => [s.x[0], s.x[1]],
            Sim::Vehicle(m) => m.plane_position(s),
        }
    }

    /// Draws a start uniformly from X_init (by length on curves, by area on
    /// regions).
    pub fn sample_start<R: Rng>(&self, rng: &mut R) -> Pt {
        sample_shape(self.init(), rng)
    }
}

/// Steps every environment once (`actions` row-major, `act_dim` per
/// environment: the trainer's f32, or f64 as the rollouts and the Python
/// environments give them) and writes each one's next observation; in
/// parallel over rayon's threads when there are many, with the same
/// results in the same order either way.
pub fn step_all<A: Copy + Into<f64> + Sync>(
    sim: &Sim,
    states: &mut [State],
    actions: &[A],
    mode: Mode,
    next_obs: &mut [f32],
) -> Vec<Step> {
    use rayon::prelude::*;
    let (od, ad) = (sim.obs_dim(), sim.act_dim());
    let one = |(i, (s, o)): (usize, (&mut State, &mut [f32]))| {
        let a = [actions[i * ad].into(), actions[i * ad + 1].into()];
        let st = sim.step(s, a, mode);
        sim.observe(s, o);
        st
    };
    if states.len() >= 256 {
        states
            .par_iter_mut()
            .zip(next_obs.par_chunks_mut(od))
            .enumerate()
            .with_min_len(64)
            .map(one)
            .collect()
    } else {
        states
            .iter_mut()
            .zip(next_obs.chunks_mut(od))
            .enumerate()
            .map(one)
            .collect()
    }
}

/// A point drawn uniformly from a shape: by arc length on curves, by area
/// (rejection in the bounding box) on regions.
pub fn sample_shape<R: Rng>(shape: &Shape, rng: &mut R) -> Pt {
    if let Some((pts, _)) = chain(shape) {
        return point_along(&pts, rng.random::<f64>());
    }
    if let Shape::Union(parts) = shape
        && parts.iter().all(Shape::is_curve)
    {
        let i = rng.random_range(0..parts.len());
        return sample_shape(&parts[i], rng);
    }
    let bb = shape.bbox();
    for _ in 0..100_000 {
        let p = [
            bb.lo[0] + rng.random::<f64>() * (bb.hi[0] - bb.lo[0]),
            bb.lo[1] + rng.random::<f64>() * (bb.hi[1] - bb.lo[1]),
        ];
        if shape.signed_dist_point(p) <= 0.0 {
            return p;
        }
    }
    bb.center()
}

/// A single curve as a chain of points (a loop's first point repeated at
/// its end) and whether it is closed; None for regions and unions.
pub fn chain(shape: &Shape) -> Option<(Vec<Pt>, bool)> {
    match shape {
        Shape::Point(p) => Some((vec![*p, *p], false)),
        Shape::Segment(a, b) => Some((vec![*a, *b], false)),
        Shape::Polyline(pts) => Some((pts.clone(), false)),
        Shape::Loop(pts) => {
            let mut v = pts.clone();
            v.push(pts[0]);
            Some((v, true))
        }
        _ => None,
    }
}

/// The point at fraction `f` of the chain's length.
pub fn point_along(pts: &[Pt], f: f64) -> Pt {
    let lens: Vec<f64> = pts
        .windows(2)
        .map(|w| crate::geometry::dist(w[0], w[1]))
        .collect();
    let total: f64 = lens.iter().sum();
    let mut left = f.clamp(0.0, 1.0) * total;
    for (w, l) in pts.windows(2).zip(&lens) {
        if left <= *l && *l > 0.0 {
            let s = left / l;
            return [
                w[0][0] + s * (w[1][0] - w[0][0]),
                w[0][1] + s * (w[1][1] - w[0][1]),
            ];
        }
        left -= l;
    }
    *pts.last().expect("a chain has points")
}

/// `n` evaluation starts spread evenly over X_init: along curves by arc
/// length; on regions a deterministic low-discrepancy set.
pub fn even_starts(shape: &Shape, n: usize) -> Vec<Pt> {
    if let Shape::Point(p) = shape {
        return vec![*p; n.max(1)];
    }
    if let Some((pts, closed)) = chain(shape) {
        return (0..n)
            .map(|i| {
                let f = if closed {
                    i as f64 / n as f64
                } else if n == 1 {
                    0.5
                } else {
                    i as f64 / (n - 1) as f64
                };
                point_along(&pts, f)
            })
            .collect();
    }
    // regions: a seeded stream, the same every time
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0x5eed);
    (0..n).map(|_| sample_shape(shape, &mut rng)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn point_along_hits_ends_and_middle() {
        let pts = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]];
        assert_eq!(point_along(&pts, 0.0), [0.0, 0.0]);
        assert_eq!(point_along(&pts, 1.0), [1.0, 1.0]);
        assert_eq!(point_along(&pts, 0.5), [1.0, 0.0]);
        assert_eq!(point_along(&pts, 0.75), [1.0, 0.5]);
    }

    #[test]
    fn region_samples_lie_in_the_region() {
        let ring = Shape::Annulus {
            center: [0.0, 0.0],
            inner: 1.5,
            outer: 2.0,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut angles = Vec::new();
        for _ in 0..500 {
            let p = sample_shape(&ring, &mut rng);
            let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
            assert!((1.5..=2.0).contains(&r), "{p:?}");
            angles.push(p[1].atan2(p[0]));
        }
        // every quadrant is visited
        for q in 0..4 {
            let lo = -std::f64::consts::PI + q as f64 * std::f64::consts::FRAC_PI_2;
            let hi = lo + std::f64::consts::FRAC_PI_2;
            assert!(angles.iter().any(|a| (lo..hi).contains(a)));
        }
    }
}
