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
pub mod onnx;
pub mod real;
pub mod vehicle;

use crate::geometry::Pt;
use crate::spec::Problem;

pub use bound::{Gap, Loop, Proven, Starts};
pub use net::{Gate, PolicyNet};
pub use onnx::OnnxNet;

/// A policy as the bound reads it: a run of `train` (its network and gate
/// rule) or an ONNX MLP (its first output is the action).
#[derive(Debug, Clone)]
pub enum Policy {
    Run(PolicyNet),
    Onnx(OnnxNet),
}

impl Policy {
    pub fn obs_dim(&self) -> usize {
        match self {
            Policy::Run(n) => n.obs_dim,
            Policy::Onnx(n) => n.obs_dim,
        }
    }

    pub fn act_dim(&self) -> usize {
        match self {
            Policy::Run(n) => n.d,
            Policy::Onnx(n) => n.act_dim,
        }
    }

    /// The run's gate (none for an ONNX policy).
    pub fn gate(&self) -> Option<Gate> {
        match self {
            Policy::Run(n) => Some(n.gate),
            Policy::Onnx(_) => None,
        }
    }

    /// The rule certificates name: the run's gate rule, or
    /// [`onnx::RULE`].
    pub fn rule(&self) -> String {
        match self {
            Policy::Run(n) => n.gate.rule(),
            Policy::Onnx(_) => onnx::RULE.into(),
        }
    }

    /// Every action the policy's deterministic rule may give (one per gate
    /// branch), for inputs that enclose the f32 observation, as the
    /// simulator takes it: in `[-1, 1]`. A run squashes its means with
    /// libm's tanh (inside `[-1, 1]`, so the simulator's clamp does
    /// nothing), with its gate's candidates as branches and the blend
    /// near ties; an ONNX policy's output is clamped to `[-1, 1]` as the
    /// simulator does. Needs `act_dim() == 2`.
    pub fn actions<const N: usize>(&self, obs: &[affine::Af<N>]) -> Vec<[affine::Af<N>; 2]> {
        match self {
            Policy::Onnx(n) => {
                let out = n.eval(obs);
                let clip = |x: &affine::Af<N>| onnx::piecewise_linear(x, -1.0, 1.0);
                vec![[clip(&out[0]), clip(&out[1])]]
            }
            Policy::Run(net) => {
                let means = net.means(obs);
                let logits = net.logits(obs);
                let comps = match &logits {
                    None => vec![0],
                    Some(l) => net::candidates(l),
                };
                let d = net.d;
                let squash =
                    |c: usize| [net::tanh64(&means[c * d]), net::tanh64(&means[c * d + 1])];
                comps
                    .iter()
                    .map(|&c| match (net.gate, &logits) {
                        (Gate::Blend { lo, hi }, Some(l)) => {
                            let p1 = net::argmax_probability(l, c);
                            net::blend(squash(c), squash(1 - c), p1, lo, hi)
                        }
                        _ => squash(c),
                    })
                    .collect()
            }
        }
    }
}

/// The point mass's observation: position and velocity scaled to the box
/// and the speed bound, and the offset to the goal's centre.
pub const OBS_DIM: usize = 6;
/// Deepest split of X_init a piece may have (its parameters stay exact).
pub const MAX_DEPTH: u32 = 30;

/// X_init as `prove` partitions it into dyadic pieces `(depth, index)`:
/// the children of `(d, i)` are `(d + 1, 2 i)` and `(d + 1, 2 i + 1)`, so
/// pieces are nested or disjoint, and a piece of depth `d` is `2^-d` of
/// X_init's measure (its length or area).
#[derive(Debug, Clone, PartialEq)]
pub enum Init {
    /// A segment: piece `(d, i)` is `s` in [`params`]`(d, i)`.
    Segment(Pt, Pt),
    /// A polyline, by arc length: piece `(d, i)` is the points at arc
    /// length `u` in `params(d, i)` times the length (the f64 sums of its
    /// segments' lengths, `cum`). A piece on one segment is that
    /// segment's part; a piece over a vertex, the box around its points.
    Polyline { pts: Vec<Pt>, cum: Vec<f64> },
    /// An axis-aligned rectangle `[lo, hi]` (a `rect` of angle 0): each
    /// split halves a piece along its longer side, x on ties (all pieces
    /// of one depth have the same sides, so the axis is a function of the
    /// depth alone), and `index`'s bits, most significant first, choose
    /// the halves.
    Rect(Pt, Pt),
}

impl Init {
    /// The spec's X_init, if prove partitions it.
    pub fn of(p: &Problem) -> Result<Init, String> {
        match &p.init {
            crate::geometry::Shape::Segment(a, b) => Ok(Init::Segment(*a, *b)),
            crate::geometry::Shape::Rect {
                center,
                size,
                angle,
                ..
            } if *angle == 0.0 => {
                // the corners as the spec's shape computes them
                let (hx, hy) = (0.5 * size[0], 0.5 * size[1]);
                Ok(Init::Rect(
                    [center[0] - hx, center[1] - hy],
                    [center[0] + hx, center[1] + hy],
                ))
            }
            crate::geometry::Shape::Polyline(pts) if pts.len() >= 2 => {
                let mut cum = vec![0.0];
                for w in pts.windows(2) {
                    let l = crate::geometry::dist(w[0], w[1]);
                    if !(l > 0.0 && l.is_finite()) {
                        return Err("X_init's polyline has a segment of length 0".into());
                    }
                    cum.push(cum[cum.len() - 1] + l);
                }
                Ok(Init::Polyline {
                    pts: pts.clone(),
                    cum,
                })
            }
            other => Err(format!(
                "prove partitions a segment, a polyline or an axis-aligned rectangle X_init; this spec's is a {}",
                other.kind()
            )),
        }
    }

    /// Its length, or area.
    pub fn measure(&self) -> f64 {
        match self {
            Init::Segment(a, b) => crate::geometry::dist(*a, *b),
            Init::Polyline { cum, .. } => cum[cum.len() - 1],
            Init::Rect(lo, hi) => (hi[0] - lo[0]) * (hi[1] - lo[1]),
        }
    }

    /// `length` or `area`.
    pub fn measure_kind(&self) -> &'static str {
        match self {
            Init::Segment(..) | Init::Polyline { .. } => "length",
            Init::Rect(..) => "area",
        }
    }

    /// The starts of piece `(depth, index)`.
    pub fn starts(&self, depth: u32, index: u64) -> bound::Starts {
        match *self {
            Init::Segment(a, b) => bound::Starts::Segment {
                a,
                b,
                s: params(depth, index),
            },
            Init::Polyline { ref pts, ref cum } => polyline_piece(pts, cum, params(depth, index)),
            Init::Rect(lo, hi) => {
                let (mut s, mut t) = ([0.0, 1.0], [0.0, 1.0]);
                let (wx, wy) = (hi[0] - lo[0], hi[1] - lo[1]);
                for level in 0..depth {
                    let bit = (index >> (depth - 1 - level)) & 1;
                    let along_x = wx * (s[1] - s[0]) >= wy * (t[1] - t[0]);
                    let iv = if along_x { &mut s } else { &mut t };
                    let mid = 0.5 * iv[0] + 0.5 * iv[1];
                    if bit == 0 {
                        iv[1] = mid;
                    } else {
                        iv[0] = mid;
                    }
                }
                bound::Starts::Box { lo, hi, s, t }
            }
        }
    }
}

/// The starts of a polyline's piece `s` (a fraction of its length): on one
/// segment, that segment's part, its local parameters widened by their own
/// rounding (so the forms hold every point whose arc length lies in the
/// piece); over a vertex, the box of the piece's ends and the vertices
/// inside, widened by the rounding of the ends' points.
fn polyline_piece(pts: &[Pt], cum: &[f64], s: [f64; 2]) -> bound::Starts {
    let total = cum[cum.len() - 1];
    let (u0, u1) = (s[0] * total, s[1] * total);
    // the segment holding u0 (the last one for u0 = total)
    let i = (0..pts.len() - 1)
        .find(|&i| u0 < cum[i + 1])
        .unwrap_or(pts.len() - 2);
    let len = cum[i + 1] - cum[i];
    // |rounding of (u - cum_i) / len| <= 4 u (|u| + |cum_i|) / len, and
    // more for u itself (s total) and the sums in cum
    let err = |u: f64| 8.0 * affine::U64 * (u.abs() + cum[i].abs() + total) / len;
    if u1 <= cum[i + 1] {
        let t0 = ((u0 - cum[i]) / len - err(u0)).max(0.0);
        let t1 = ((u1 - cum[i]) / len + err(u1)).min(1.0);
        return bound::Starts::Segment {
            a: pts[i],
            b: pts[i + 1],
            s: [t0, t1],
        };
    }
    let at = |u: f64| {
        let j = (0..pts.len() - 1)
            .find(|&j| u <= cum[j + 1])
            .unwrap_or(pts.len() - 2);
        let t = ((u - cum[j]) / (cum[j + 1] - cum[j])).clamp(0.0, 1.0);
        let (a, b) = (pts[j], pts[j + 1]);
        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
    };
    let mut bx = crate::geometry::Aabb::empty();
    bx.add(at(u0));
    bx.add(at(u1));
    for (k, &c) in cum.iter().enumerate() {
        if u0 < c && c < u1 {
            bx.add(pts[k]);
        }
    }
    // an end point's rounding: its parameter's (as above, times the
    // segment's length) and a + t (b - a)'s
    let scale = pts
        .iter()
        .map(|p| p[0].abs().max(p[1].abs()))
        .fold(0.0, f64::max);
    let pad = affine::up(16.0 * affine::U64 * (scale + total));
    bound::Starts::Box {
        lo: [bx.lo[0] - pad, bx.lo[1] - pad],
        hi: [bx.hi[0] + pad, bx.hi[1] + pad],
        s: [0.0, 1.0],
        t: [0.0, 1.0],
    }
}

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
