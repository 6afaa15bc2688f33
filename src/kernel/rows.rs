//! The outer LP of one (start, class) as exact data: rows with f64
//! coefficients built from the spec's numbers and the walls only, so the
//! producer and `check` build the same system; the Farkas ray that proves it
//! infeasible is verified by [`super::exact::verify_ray`].

use super::model::{crossing, progress_at, steps, vel_bound};
use super::walls::Wall;
use crate::spec::{Dynamics, Problem};

/// A linear system `A x (=|<=) b`: `eq` rows first, then `le` rows.
#[derive(Debug, Clone, Default)]
pub struct Rows {
    pub n: usize,
    /// (row entries (var, coeff), rhs)
    pub eq: Vec<(Vec<(usize, f64)>, f64)>,
    pub le: Vec<(Vec<(usize, f64)>, f64)>,
}

impl Rows {
    pub fn new(n: usize) -> Self {
        Rows {
            n,
            ..Default::default()
        }
    }
    pub fn eq(&mut self, row: Vec<(usize, f64)>, rhs: f64) {
        self.eq.push((row, rhs));
    }
    pub fn le(&mut self, row: Vec<(usize, f64)>, rhs: f64) {
        self.le.push((row, rhs));
    }
    pub fn m(&self) -> usize {
        self.eq.len() + self.le.len()
    }
}

/// The outer LP for one start and class, from exact data only (the spec's
/// numbers and the walls). Variables c_0..c_N, v_0..v_N. Returns the rows and
/// a bound |x_i| <= M_i every feasible point satisfies.
///
/// With `slack` e > 0 (starts on a slanted piece) the rows hold for every
/// start within e of (p0, c0) in both coordinates: c_0 in [c0 - e, c0 + e],
/// and each wall's crossing time known within e / |rate|.
#[allow(clippy::too_many_arguments)]
pub fn outer_rows(
    p: &Problem,
    d: &Dynamics,
    p0: f64,
    walls: &[Wall],
    chains: &[Vec<usize>],
    sides: &[bool],
    c0: f64,
    slack: f64,
) -> (Rows, Vec<f64>) {
    let n = steps(d);
    let ci = |k: usize| k;
    let vi = |k: usize| n + 1 + k;
    let mut r = Rows::new(2 * (n + 1));
    let (lo, hi) = (d.accel_bounds[0], d.accel_bounds[1]);
    let dt = d.dt;
    if slack > 0.0 {
        r.le(vec![(ci(0), 1.0)], c0 + slack);
        r.le(vec![(ci(0), -1.0)], -(c0 - slack));
    } else {
        r.eq(vec![(ci(0), 1.0)], c0);
    }
    r.eq(vec![(vi(0), 1.0)], d.initial_velocity);
    // |e| <= w dt^2/4 with e = c1 - c0 - v0 dt/2 - v1 dt/2
    // every right-hand side is rounded outward (relative 1e-12), so the LP
    // with f64 data still contains every real trajectory
    let up = |x: f64| x + x.abs() * 1e-12;
    let w = up(0.5 * (hi - lo) * dt * dt / 4.0);
    let half = 0.5 * dt;
    for k in 0..n {
        r.le(vec![(vi(k + 1), 1.0), (vi(k), -1.0)], up(hi * dt));
        r.le(vec![(vi(k + 1), -1.0), (vi(k), 1.0)], up(-(lo * dt)));
        r.le(
            vec![
                (ci(k + 1), 1.0),
                (ci(k), -1.0),
                (vi(k), -half),
                (vi(k + 1), -half),
            ],
            w,
        );
        r.le(
            vec![
                (ci(k + 1), -1.0),
                (ci(k), 1.0),
                (vi(k), half),
                (vi(k + 1), half),
            ],
            w,
        );
    }
    let ca = 1 - d.progress_axis;
    let (blo, bhi) = (p.bounds.lo[ca], p.bounds.hi[ca]);
    for k in 1..=n {
        r.le(vec![(ci(k), 1.0)], bhi);
        r.le(vec![(ci(k), -1.0)], -blo);
        if d.velocity_bounds[1].is_finite() {
            r.le(vec![(vi(k), 1.0)], d.velocity_bounds[1]);
        }
        if d.velocity_bounds[0].is_finite() {
            r.le(vec![(vi(k), -1.0)], -d.velocity_bounds[0]);
        }
    }
    // the wall sits at the f64 progress of step k; the real trajectory passes
    // it within rounding of t_k, so the side constraint keeps a margin.
    // Between steps (a wall at t = t_k + tau) bounded acceleration gives
    // c_k + v_k tau + lo tau^2/2 <= c(t) <= c_k + v_k tau + hi tau^2/2, so
    // above the wall needs c_k + tau v_k >= hi_w - hi tau^2/2 and below it
    // c_k + tau v_k <= lo_w - lo tau^2/2; a crossing time known within
    // delta = e / |rate| moves these by at most delta (V_k + |a| (tau + delta/2)).
    // A wall the start does not reach within the horizon is left out (fewer
    // rows: still every real trajectory).
    let margin = p.tolerance();
    let delta = slack / d.progress_rate.abs();
    for (chain, above) in chains.iter().zip(sides) {
        for &wi in chain {
            let wl = &walls[wi];
            let Some((k, tau)) = crossing(d, p0, wl) else {
                continue;
            };
            let acc = if *above { hi } else { lo };
            let extra = if delta > 0.0 {
                up(delta * (vel_bound(d, k) + acc.abs() * (tau + delta)))
            } else {
                0.0
            };
            let bend = 0.5 * acc * tau * tau;
            let mut row = vec![(ci(k), 1.0)];
            if tau != 0.0 {
                row.push((vi(k), tau));
            }
            if *above {
                let row = row.into_iter().map(|(j, v)| (j, -v)).collect();
                r.le(row, -(wl.hi - margin - bend - extra));
            } else {
                r.le(row, wl.lo + margin - bend + extra);
            }
        }
    }
    let gb = p.goal.bbox();
    r.le(vec![(ci(n), 1.0)], gb.hi[ca]);
    r.le(vec![(ci(n), -1.0)], -gb.lo[ca]);
    // the progress at T is fixed: outside X_goal's extent along the
    // progress axis (with a margin for the rounding of p0 + rate T), no
    // trajectory ends in X_goal, which the LP says with v_0 <= v0 - 1
    // against the row v_0 = v0
    let pa = d.progress_axis;
    let pn = progress_at(d, p0, n);
    let end_slack = 1e-9 * (1.0 + pn.abs()) + slack;
    if pn < gb.lo[pa] - end_slack || pn > gb.hi[pa] + end_slack {
        r.le(vec![(vi(0), 1.0)], d.initial_velocity - 1.0);
    }
    let cm = blo.abs().max(bhi.abs()).max(c0.abs() + slack);
    let mut bounds = vec![cm; n + 1];
    bounds.extend((0..=n).map(|k| vel_bound(d, k)));
    (r, bounds)
}
