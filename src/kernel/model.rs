//! The dynamics model every class claim is about: steps of dt = T / N,
//! progress at a fixed rate, the control axis a double integrator under
//! zero-order-hold acceleration; the exact simulation, its cost, when a
//! trajectory crosses a wall, and the continuous-time safety check of a
//! trajectory with exact geometry.

use super::walls::Wall;
use crate::geometry::{Aabb, Pt};
use crate::spec::{Dynamics, Problem};

/// The (progress, control) coordinates of a point.
pub fn pc(d: &Dynamics, q: Pt) -> (f64, f64) {
    (q[d.progress_axis], q[1 - d.progress_axis])
}

/// The plane point at progress `p` and control value `c`.
pub fn pt(d: &Dynamics, p: f64, c: f64) -> Pt {
    if d.progress_axis == 0 { [p, c] } else { [c, p] }
}

/// Number of steps N = horizon / dt: validation refuses a horizon that is
/// not a whole number of steps and sets dt = T / N exactly.
pub fn steps(d: &Dynamics) -> usize {
    crate::spec::whole_steps(d.horizon, d.dt).unwrap_or(1)
}

/// The time of step k; step N is the horizon T itself.
pub fn time_at(d: &Dynamics, k: usize) -> f64 {
    if k >= steps(d) {
        d.horizon
    } else {
        k as f64 * d.dt
    }
}

/// Progress at step k.
pub fn progress_at(d: &Dynamics, p0: f64, k: usize) -> f64 {
    p0 + d.progress_rate * time_at(d, k)
}

/// Does a trajectory from progress `p0` pass progress `q` strictly inside
/// its horizon (with a guard of 1e-9 of the horizon at both ends)?
pub fn reached_within(d: &Dynamics, p0: f64, q: f64) -> bool {
    let horizon = d.horizon;
    let t = (q - p0) / d.progress_rate;
    t >= 1e-9 * horizon && t <= horizon * (1.0 - 1e-9)
}

pub(crate) fn vel_bound(d: &Dynamics, k: usize) -> f64 {
    let amax = d.accel_bounds[0].abs().max(d.accel_bounds[1].abs());
    let vb = d.velocity_bounds[0].abs().max(d.velocity_bounds[1].abs());
    if vb.is_finite() {
        vb.max(d.initial_velocity.abs())
    } else {
        d.initial_velocity.abs() + amax * d.dt * k as f64 + 1.0
    }
}

/// When a trajectory from progress `p0` passes the wall: `(k, tau)` with
/// the crossing at t = k dt + tau, k < N (k = the wall's step and tau = 0
/// when the wall sits at that step from this p0). `None` when the wall is
/// not strictly ahead of the start or lies beyond the horizon.
pub fn crossing(d: &Dynamics, p0: f64, w: &Wall) -> Option<(usize, f64)> {
    let n = steps(d);
    if w.step >= 1 && w.step <= n && progress_at(d, p0, w.step) == w.p {
        return Some((w.step, 0.0));
    }
    let t = (w.p - p0) / d.progress_rate;
    let horizon = d.horizon;
    if !(t > 0.0 && t <= horizon) {
        return None;
    }
    let k = ((t / d.dt).floor() as usize).min(n - 1);
    Some((k, t - k as f64 * d.dt))
}

/// The start uncertainty a claim on a slanted piece of X_init carries: its
/// start is a float within `slant_slack / 2` of the piece (no float point
/// lies exactly on a slanted segment), and its outer LP holds for every
/// start within `slant_slack` of it.
pub fn slant_slack(p: &Problem) -> f64 {
    1e-3 * p.tolerance()
}

/// Re-simulates a trajectory and returns (c_k, v_k) for k = 0..N.
pub fn simulate(d: &Dynamics, c0: f64, accel: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut c = vec![c0];
    let mut v = vec![d.initial_velocity];
    for a in accel {
        let (ck, vk) = (c[c.len() - 1], v[v.len() - 1]);
        c.push(ck + vk * d.dt + 0.5 * a * d.dt * d.dt);
        v.push(vk + a * d.dt);
    }
    (c, v)
}

pub fn cost_of(d: &Dynamics, c: &[f64], v: &[f64], a: &[f64]) -> f64 {
    let w = &d.cost;
    (0..a.len())
        .map(|k| {
            d.dt * (w.track * (c[k] - d.reference).powi(2)
                + w.speed * (v[k] - d.speed_reference).powi(2)
                + w.effort * a[k] * a[k])
        })
        .sum()
}

/// Is the motion of one step during [ta, tb] inside X_cstr? The box spanned
/// by its progress and its control range (chord range plus the parabola's
/// bulge |a| (tb - ta)^2 / 8) must be free; halves are tried when it is not.
#[allow(clippy::too_many_arguments)]
fn step_is_free(
    p: &Problem,
    d: &Dynamics,
    pk: f64,
    ck: f64,
    vk: f64,
    a: f64,
    ta: f64,
    tb: f64,
    depth: u32,
) -> bool {
    let tol = p.tolerance();
    let at = |t: f64| ck + vk * t + 0.5 * a * t * t;
    let (ca, cb) = (at(ta), at(tb));
    let dev = a.abs() * (tb - ta) * (tb - ta) / 8.0 + tol;
    let (cl, ch) = (ca.min(cb) - dev, ca.max(cb) + dev);
    let (xa, xb) = (pk + d.progress_rate * ta, pk + d.progress_rate * tb);
    let b = if d.progress_axis == 0 {
        Aabb::new([xa, cl], [xb, ch])
    } else {
        Aabb::new([cl, xa], [ch, xb])
    };
    if p.box_is_free(&b) {
        return true;
    }
    if depth >= 10 {
        return false;
    }
    let tm = 0.5 * (ta + tb);
    step_is_free(p, d, pk, ck, vk, a, ta, tm, depth + 1)
        && step_is_free(p, d, pk, ck, vk, a, tm, tb, depth + 1)
}

/// Checks with exact geometry that a trajectory from (p0, c0) is safe in
/// continuous time and ends in X_goal (see [`step_is_free`]).
pub fn check_trajectory(
    p: &Problem,
    d: &Dynamics,
    p0: f64,
    c0: f64,
    accel: &[f64],
) -> Result<(), String> {
    let n = steps(d);
    if accel.len() != n {
        return Err(format!("{} accelerations for {n} steps", accel.len()));
    }
    let tol = p.tolerance();
    let (lo, hi) = (d.accel_bounds[0], d.accel_bounds[1]);
    if let Some(k) = accel
        .iter()
        .position(|a| !a.is_finite() || *a < lo || *a > hi)
    {
        return Err(format!("acceleration {k} is outside accel_bounds"));
    }
    let (c, v) = simulate(d, c0, accel);
    if let Some(k) = v
        .iter()
        .position(|x| *x < d.velocity_bounds[0] - tol || *x > d.velocity_bounds[1] + tol)
    {
        return Err(format!("velocity at step {k} is outside velocity_bounds"));
    }
    for k in 0..n {
        if !step_is_free(
            p,
            d,
            progress_at(d, p0, k),
            c[k],
            v[k],
            accel[k],
            0.0,
            d.dt,
            0,
        ) {
            return Err(format!(
                "step {k} (from progress {:.3}) may leave X_cstr",
                progress_at(d, p0, k)
            ));
        }
    }
    let end = pt(d, progress_at(d, p0, n), c[n]);
    let in_goal = if p.goal.is_curve() {
        p.goal.dist_point(end) <= tol
    } else {
        p.goal.contains_point(end, 0.0, tol)
    };
    if !in_goal {
        return Err(format!("the end point {end:?} is not certainly in X_goal"));
    }
    Ok(())
}
