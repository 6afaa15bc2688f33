//! The policy bound that `prove` searches with and `check` re-runs: affine
//! forms ([`affine`]), the f32 network as `act` runs it, read from the
//! run's files without candle ([`net`]), and the closed loop of the
//! network and the point mass over a piece of X_init ([`bound`]). The
//! simulator's parameters come from [`PointMassParams`], which the
//! simulator itself uses, so the bound and `act` cannot disagree on them.

pub mod affine;
pub mod bound;
pub mod bound_vehicle;
pub mod net;
pub mod real;
pub mod vehicle;

use crate::geometry::Pt;
use crate::spec::Problem;

pub use bound::{Gap, Loop, Proven};
pub use net::{Gate, PolicyNet};

/// The point mass's observation: position and velocity scaled to the box
/// and the speed bound, and the offset to the goal's centre.
pub const OBS_DIM: usize = 6;
/// Deepest split of X_init a piece may have (its parameters stay exact).
pub const MAX_DEPTH: u32 = 30;

/// The parameter interval `[index / 2^depth, (index + 1) / 2^depth]` of a
/// dyadic piece of X_init.
pub fn params(depth: u32, index: u64) -> [f64; 2] {
    let w = 0.5f64.powi(depth as i32);
    [index as f64 * w, (index + 1) as f64 * w]
}

/// The point mass's parameters from a spec with `[train]`: `[train]`
/// overrides first, then `[dynamics]`, then the defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct PointMassParams {
    pub dt: f64,
    pub max_accel: f64,
    pub max_speed: f64,
    pub steps: u32,
    /// The velocity at reset: the progress rate and the initial control
    /// velocity with `[dynamics]`, else at rest.
    pub v0: Pt,
    /// The goal's bounding-box centre, which the observation measures from.
    pub goal_center: Pt,
}

impl PointMassParams {
    pub fn of(p: &Problem) -> Result<PointMassParams, String> {
        let train = p.train.clone().unwrap_or_default();
        let dynamics = p.dynamics.as_ref();
        let max_abs = |b: [f64; 2]| b[0].abs().max(b[1].abs());
        let dt = train.float("dt").or(dynamics.map(|d| d.dt)).unwrap_or(0.1);
        let max_accel = train
            .float("max_accel")
            .or(dynamics.map(|d| max_abs(d.accel_bounds)))
            .unwrap_or(1.0);
        let v0 = match dynamics {
            Some(d) => {
                let mut v = [0.0; 2];
                v[d.progress_axis] = d.progress_rate;
                v[1 - d.progress_axis] = d.initial_velocity;
                v
            }
            None => [0.0, 0.0],
        };
        let max_speed = train
            .float("max_speed")
            .unwrap_or_else(|| 2.0f64.max(1.5 * (v0[0].hypot(v0[1]))));
        let steps = match train.int("episode_steps") {
            Some(s) => u32::try_from(s).unwrap_or(0),
            None => dynamics
                .map(|d| (d.horizon / d.dt).round() as u32)
                .unwrap_or(200),
        };
        for (name, v) in [
            ("dt", dt),
            ("max_accel", max_accel),
            ("max_speed", max_speed),
        ] {
            if v.is_nan() || v <= 0.0 {
                return Err(format!(
                    "[train] {name} must be positive for point-mass, got {v}"
                ));
            }
        }
        if steps == 0 {
            return Err("[train] episode_steps must be positive".into());
        }
        Ok(PointMassParams {
            dt,
            max_accel,
            max_speed,
            steps,
            v0,
            goal_center: p.goal.bbox().center(),
        })
    }
}
