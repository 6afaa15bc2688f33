//! The closed loop of a policy and the point mass with `[dynamics]`,
//! bounded over a piece of X_init (THEOREMS.md §8). From every start of the
//! piece, every step: the f64 observation and its f32 rounding, the f32
//! network ([`super::net`]), the gate's choice (every component it may
//! pick is carried as its own branch), libm's tanh, the simulator's f64
//! step (the velocity bound's braking included), and the motion within the
//! step: both the parabola the held acceleration traces and the chord that
//! `act` checks must stay clear of every obstacle (inflated by the
//! footprint) and inside the box. After the last step, the position must
//! lie in X_goal. This is the code `check` runs; the search over pieces in
//! the prove module is not trusted (it imports this one, never the reverse).

use super::PointMassParams;
use super::Policy;
use super::affine::{self, NS_POINT, U32, U64};

/// The point mass's affine forms.
type Af = affine::Af<NS_POINT>;
use super::bound_vehicle::VehicleLoop;
use crate::geometry::{Aabb, Pt, Shape};
use crate::spec::{Dynamics, Problem, TrainEnv};

/// Most branches (gate choices) one piece may carry at once.
pub const MAX_BRANCHES: usize = 8;
/// Sub-intervals of a step tried for the motion within it.
const SPLITS: [usize; 3] = [1, 4, 16];

/// Why a piece was not proven.
#[derive(Debug, Clone, PartialEq)]
pub enum Gap {
    /// The motion in step `step` (1-based) may meet this obstacle, or leave
    /// the box (`"space.bounds"`).
    Unsafe { step: u32, what: String },
    /// The position after the last step may lie outside X_goal.
    MissesGoal,
    /// The gate may pick more components than [`MAX_BRANCHES`] allows.
    Branches { step: u32 },
    /// The enclosure stopped being finite.
    Diverged { step: u32 },
}

impl Gap {
    pub fn words(&self) -> String {
        match self {
            Gap::Unsafe { step, what } => format!("step {step} may meet {what}"),
            Gap::MissesGoal => "the last position may lie outside X_goal".into(),
            Gap::Branches { step } => {
                format!("the gate may switch on too many branches by step {step}")
            }
            Gap::Diverged { step } => format!("the enclosure diverged at step {step}"),
        }
    }
}

/// What a proven piece ends with: a box holding every final position, and
/// the most branches it carried.
#[derive(Debug, Clone, PartialEq)]
pub struct Proven {
    pub goal_box: Aabb,
    pub branches: usize,
}

/// The state of one branch: positions and velocities on the plane's axes.
#[derive(Debug, Clone, Copy)]
struct State {
    p: [Af; 2],
    v: [Af; 2],
}

/// The closed loop of a policy and the spec's simulator: the point mass
/// (here) or the vehicle ([`super::bound_vehicle`]).
pub enum Loop<'a> {
    Point(PointLoop<'a>),
    Vehicle(VehicleLoop<'a>),
}

impl<'a> Loop<'a> {
    /// The loop of `net` on the simulator `[train] env` names. Refuses what
    /// the bound does not model.
    pub fn new(p: &'a Problem, net: &'a Policy) -> Result<Loop<'a>, String> {
        match p.train.as_ref().and_then(|t| t.env) {
            Some(TrainEnv::PointMass) => PointLoop::new(p, net).map(Loop::Point),
            Some(TrainEnv::Vehicle3Dof) => VehicleLoop::new(p, net).map(Loop::Vehicle),
            None => Err(
                "prove bounds the spec's simulator: add [train] with env = \"point-mass\" or \"vehicle-3dof\""
                    .into(),
            ),
        }
    }

    /// The episode's steps.
    pub fn steps(&self) -> u32 {
        match self {
            Loop::Point(l) => l.steps,
            Loop::Vehicle(l) => l.steps,
        }
    }

    /// Bounds the loop from every start `a + s (b - a)`, `s` in `[s0, s1]`.
    pub fn bound(&self, a: Pt, b: Pt, s0: f64, s1: f64) -> Result<Proven, Gap> {
        self.bound_starts(&Starts::Segment { a, b, s: [s0, s1] })
    }

    /// Bounds the loop from every start of a piece of X_init.
    pub fn bound_starts(&self, st: &Starts) -> Result<Proven, Gap> {
        self.tube_with(st, false).0
    }

    /// [`Loop::tube`] from every start of a piece of X_init.
    pub fn tube_starts(&self, st: &Starts) -> (Result<Proven, Gap>, Vec<Aabb>) {
        self.tube_with(st, true)
    }

    fn tube_with(&self, st: &Starts, tube: bool) -> (Result<Proven, Gap>, Vec<Aabb>) {
        let mut t = Vec::new();
        let out = tube.then_some(&mut t);
        let r = match (self, *st) {
            (Loop::Point(l), _) => l.bound_with(st, out),
            (Loop::Vehicle(l), Starts::Segment { a, b, s }) => {
                return if tube {
                    l.tube(a, b, s[0], s[1])
                } else {
                    (l.bound(a, b, s[0], s[1]), t)
                };
            }
            // VehicleLoop::new refuses an X_init other than a segment, and
            // the pieces come from the spec's own X_init ([`Init::of`])
            (Loop::Vehicle(_), Starts::Box { .. }) => Err(Gap::Diverged { step: 0 }),
        };
        (r, t)
    }

    /// [`Loop::bound`], with the box of every step's positions in the
    /// spec's plane (over all branches), as far as the bound got.
    pub fn tube(&self, a: Pt, b: Pt, s0: f64, s1: f64) -> (Result<Proven, Gap>, Vec<Aabb>) {
        self.tube_starts(&Starts::Segment { a, b, s: [s0, s1] })
    }

    /// May a proven piece's goal box be this box? The point mass ends
    /// inside X_goal; the vehicle's box (its positions where the goal was
    /// met) meets X_goal.
    pub fn goal_box_admissible(&self, b: &Aabb) -> bool {
        match self {
            Loop::Point(l) => l.p.goal.contains_box(b, 0.0, l.tol),
            Loop::Vehicle(l) => l.meets_goal(b),
        }
    }
}

/// The point mass with `[dynamics]`: everything its bound needs from the
/// spec and the simulator.
pub struct PointLoop<'a> {
    p: &'a Problem,
    d: &'a Dynamics,
    net: &'a Policy,
    pub steps: u32,
    dt: f64,
    /// The observation's scaling (`PointMass::observe`).
    center: Pt,
    half: Pt,
    max_speed: f64,
    goal_center: Pt,
    v0: Pt,
    tol: f64,
}

impl<'a> PointLoop<'a> {
    /// The loop of `net` on `p`'s point mass. Refuses what the bound does
    /// not model.
    pub fn new(p: &'a Problem, net: &'a Policy) -> Result<PointLoop<'a>, String> {
        let Some(d) = p.dynamics.as_ref() else {
            return Err(
                "prove needs [dynamics] (the point mass that follows the verifier's model)".into(),
            );
        };
        if p.map.is_some() {
            return Err("prove does not bound motion over an occupancy map yet".into());
        }
        if let Some(super::net::Gate::Blend { .. }) = net.gate() {
            return Err(
                "the run blends its components near gate ties (mode_blend, the paper preset); the point mass's bound takes the argmax gate only"
                    .into(),
            );
        }
        let pm = PointMassParams::of(p)?;
        if pm.dt != d.dt {
            return Err(format!(
                "[train] dt = {} differs from [dynamics] dt = {}: prove speaks about the verifier's model",
                pm.dt, d.dt
            ));
        }
        let n = d.horizon / d.dt;
        if (n - n.round()).abs() > 1e-9 * n.max(1.0) || n.round() as u32 != pm.steps {
            return Err(format!(
                "the horizon {} is not the simulator's {} steps of {} s",
                d.horizon, pm.steps, d.dt
            ));
        }
        if net.obs_dim() != super::OBS_DIM || net.act_dim() != 2 {
            return Err(format!(
                "the policy reads {} numbers and writes {}: the point mass's are {} and 2",
                net.obs_dim(),
                net.act_dim(),
                super::OBS_DIM
            ));
        }
        let b = p.bounds;
        Ok(PointLoop {
            p,
            d,
            net,
            steps: pm.steps,
            dt: pm.dt,
            center: b.center(),
            half: [0.5 * (b.hi[0] - b.lo[0]), 0.5 * (b.hi[1] - b.lo[1])],
            max_speed: pm.max_speed,
            goal_center: pm.goal_center,
            v0: pm.v0,
            tol: p.tolerance(),
        })
    }

    /// The loop from every start of `st`, with the box of every step's
    /// positions (over all branches) pushed to `tube`, as far as the bound
    /// got: the reach tube the pictures draw.
    fn bound_with(&self, st: &Starts, mut tube: Option<&mut Vec<Aabb>>) -> Result<Proven, Gap> {
        let _fpu = crate::fpu::Flush::here(false);
        let mut branches = vec![State {
            p: st.forms(),
            v: [Af::exact(self.v0[0]), Af::exact(self.v0[1])],
        }];
        let mut most = 1;
        let mut record = |bs: &[State]| {
            if let Some(t) = tube.as_deref_mut() {
                let mut bx = Aabb::empty();
                for s in bs {
                    bx = bx.union(&box_of(&s.p[0], &s.p[1]));
                }
                t.push(bx);
            }
        };
        record(&branches);
        for k in 1..=self.steps {
            let mut next = Vec::with_capacity(branches.len());
            for s in &branches {
                // the state's remainders as symbols of their own for this step
                let mut s = *s;
                for (slot, x) in s.p.iter_mut().chain(s.v.iter_mut()).enumerate() {
                    x.symbolize(slot + 1);
                }
                let s = &s;
                let obs = self.observe(s);
                for a in self.net.actions(&obs) {
                    let mut e = self.step(s, &a[0], k)?;
                    for x in e.p.iter_mut().chain(e.v.iter_mut()) {
                        x.fold();
                    }
                    next.push(e);
                }
            }
            if next.len() > MAX_BRANCHES {
                return Err(Gap::Branches { step: k });
            }
            most = most.max(next.len());
            branches = next;
            record(&branches);
        }
        let mut goal_box = Aabb::empty();
        for s in &branches {
            let bx = box_of(&s.p[0], &s.p[1]);
            if !self.p.goal.contains_box(&bx, 0.0, self.tol) {
                return Err(Gap::MissesGoal);
            }
            goal_box = goal_box.union(&bx);
        }
        Ok(Proven {
            goal_box,
            branches: most,
        })
    }

    /// `PointMass::observe` in f64, then rounded to f32.
    fn observe(&self, s: &State) -> Vec<Af> {
        let f32of = |x: Af| x.widen(U32 * x.mag() + f32::MIN_POSITIVE as f64);
        // (x - shift) / by as lin's (1/by) x - shift/by: the two rounded
        // coefficients err by at most 4 u (|x| + |shift|) / |by| together,
        // which may exceed 4 u |result| where x is close to shift; then the
        // simulator's own two roundings (lin's gamma covers them)
        let coef = |x: &Af, shift: f64, by: f64| 4.0 * U64 * (x.mag() + shift.abs()) / by.abs();
        let scaled = |x: &Af, shift: f64, by: f64| {
            let y = affine::lin(&[(1.0 / by, *x)], -shift / by);
            f32of(y.widen(coef(x, shift, by)))
        };
        let gap = |x: &Af, from: f64, by: f64| {
            // (from - x) / by
            let y = affine::lin(&[(-1.0 / by, *x)], from / by);
            f32of(y.widen(coef(x, from, by)))
        };
        vec![
            scaled(&s.p[0], self.center[0], self.half[0]),
            scaled(&s.p[1], self.center[1], self.half[1]),
            scaled(&s.v[0], 0.0, self.max_speed),
            scaled(&s.v[1], 0.0, self.max_speed),
            gap(&s.p[0], self.goal_center[0], self.half[0]),
            gap(&s.p[1], self.goal_center[1], self.half[1]),
        ]
    }

    /// One simulator step under the action `a` (the first action, in
    /// `[-1, 1]`: [`Policy::actions`]; the second is unused with
    /// `[dynamics]`), and the motion within it.
    fn step(&self, s: &State, a: &Af, k: u32) -> Result<State, Gap> {
        let d = self.d;
        let dt = self.dt;
        let (ca, pa) = (1 - d.progress_axis, d.progress_axis);
        let a = *a;
        // acc = lo + 0.5 (a + 1) (hi - lo); the action is inside [-1, 1],
        // so the clamp does nothing
        let (lo, hi) = (d.accel_bounds[0], d.accel_bounds[1]);
        let w = 0.5 * (hi - lo);
        let acc = affine::lin(&[(w, a)], lo + w);
        let acc = acc.widen(8.0 * U64 * (lo.abs() + hi.abs()));
        // the progress axis: p + v dt, v unchanged
        let xp = affine::lin(&[(1.0, s.p[pa]), (dt, s.v[pa])], 0.0);
        let vc = s.v[ca];
        let v1 = affine::lin(&[(1.0, vc), (dt, acc)], 0.0);
        let (vlo, vhi) = (d.velocity_bounds[0], d.velocity_bounds[1]);
        let (v1l, v1h) = v1.range();
        let mut out = *s;
        out.p[pa] = xp;
        if v1l >= vlo && v1h <= vhi {
            // no braking: the exact parabola
            let yc = affine::lin(&[(1.0, s.p[ca]), (dt, vc), (0.5 * dt * dt, acc)], 0.0);
            out.p[ca] = yc;
            out.v[ca] = v1;
            self.motion_clear(s, &out, &acc, k)?;
        } else {
            // the velocity may reach its bound within the step: it then
            // stays there, so v(t) lies between v and the clamped end
            // velocity, and p moves by dt times a value between them
            let (vl, vh) = vc.range();
            let vend = (v1l.clamp(vlo, vhi), v1h.clamp(vlo, vhi));
            let (ml, mh) = (vl.min(vend.0), vh.max(vend.1));
            let yc = affine::lin(&[(1.0, s.p[ca])], 0.0);
            let moved =
                Af::interval(dt * ml, dt * mh).widen(4.0 * U64 * dt * (ml.abs() + mh.abs()));
            out.p[ca] = affine::lin(&[(1.0, yc), (1.0, moved)], 0.0);
            out.v[ca] = Af::interval(vend.0, vend.1);
            // one box for the step: the start's range and dt times any
            // velocity in [min(0, ml), max(0, mh)] about it
            let (yl, yh) = s.p[ca].range();
            let (ya, yb) = (yl + dt * ml.min(0.0), yh + dt * mh.max(0.0));
            let (xl, xh) = hull(s.p[pa].range(), xp.range());
            let mut bx = Aabb::new([0.0; 2], [0.0; 2]);
            bx.lo[pa] = xl;
            bx.hi[pa] = xh;
            bx.lo[ca] = ya - 1e-12 * (ya.abs() + 1.0);
            bx.hi[ca] = yb + 1e-12 * (yb.abs() + 1.0);
            self.box_clear(&bx, k)?;
        }
        if !(out.p.iter().chain(&out.v).all(Af::is_finite)) {
            return Err(Gap::Diverged { step: k });
        }
        Ok(out)
    }

    /// The motion from `s` to `e` under the held acceleration `acc` (no
    /// braking): on each sub-interval of the step, the parabola lies
    /// within its end points' hull widened by `|acc| dtau^2 / 8`, and the
    /// chord from `s` to `e` within its end points' hull.
    fn motion_clear(&self, s: &State, e: &State, acc: &Af, k: u32) -> Result<(), Gap> {
        let d = self.d;
        let dt = self.dt;
        let (ca, pa) = (1 - d.progress_axis, d.progress_axis);
        let amax = acc.mag();
        let mut last = None;
        'splits: for &n in &SPLITS {
            let at = |sigma: f64| {
                let tau = sigma * dt;
                let x = affine::lin(&[(1.0, s.p[pa]), (tau, s.v[pa])], 0.0);
                let par = affine::lin(
                    &[(1.0, s.p[ca]), (tau, s.v[ca]), (0.5 * tau * tau, *acc)],
                    0.0,
                );
                let chord = affine::lin(&[(1.0 - sigma, s.p[ca]), (sigma, e.p[ca])], 0.0);
                (x.range(), par.range(), chord.range())
            };
            let over = amax * (dt / n as f64).powi(2) / 8.0;
            let mut prev = at(0.0);
            for j in 1..=n {
                let cur = at(j as f64 / n as f64);
                let (xl, xh) = hull(prev.0, cur.0);
                let (pl, ph) = hull(prev.1, cur.1);
                let (cl, ch) = hull(prev.2, cur.2);
                let (yl, yh) = ((pl - over).min(cl), (ph + over).max(ch));
                let mut bx = Aabb::new([0.0; 2], [0.0; 2]);
                bx.lo[pa] = xl;
                bx.hi[pa] = xh;
                bx.lo[ca] = yl - 1e-12 * (yl.abs() + 1.0);
                bx.hi[ca] = yh + 1e-12 * (yh.abs() + 1.0);
                if let Err(g) = self.box_clear(&bx, k) {
                    last = Some(g);
                    continue 'splits;
                }
                prev = cur;
            }
            return Ok(());
        }
        Err(last.unwrap_or(Gap::Diverged { step: k }))
    }

    /// The closed box lies inside the space's box and keeps more than the
    /// footprint (plus the tolerance) from every obstacle.
    fn box_clear(&self, bx: &Aabb, k: u32) -> Result<(), Gap> {
        let p = self.p;
        if !bx.is_finite() {
            return Err(Gap::Diverged { step: k });
        }
        let inner = p.bounds.inflate(-self.tol);
        if !inner.contains_box(bx) {
            return Err(Gap::Unsafe {
                step: k,
                what: "space.bounds".into(),
            });
        }
        let r = p.footprint_radius + self.tol;
        for o in &p.obstacles {
            if o.shape.bbox().inflate(r).intersects(bx) && o.shape.dist_box(bx) <= r {
                return Err(Gap::Unsafe {
                    step: k,
                    what: format!("obstacle {:?}", o.name),
                });
            }
        }
        Ok(())
    }
}

fn hull(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    (a.0.min(b.0), a.1.max(b.1))
}

fn box_of(x: &Af, y: &Af) -> Aabb {
    let (xl, xh) = x.range();
    let (yl, yh) = y.range();
    Aabb::new([xl, yl], [xh, yh])
}

/// Coordinate `i` of the starts `a + s (b - a)`, `s` in `[s0, s1]`, as a
/// form in the start's symbol `e_0`: the f64 start `act` is given lies
/// within rounding of the segment's point.
pub fn segment_start<const N: usize>(a: Pt, b: Pt, s0: f64, s1: f64, i: usize) -> affine::Af<N> {
    let sm = 0.5 * s0 + 0.5 * s1;
    let sh = 0.5 * s1 - 0.5 * s0;
    let c = a[i] + sm * (b[i] - a[i]);
    let g = sh * (b[i] - a[i]);
    let r = affine::up(8.0 * U64 * (a[i].abs() + b[i].abs() + c.abs()) + 1e-300);
    affine::Af::on_start(c, g, r)
}

/// The starts of one piece of X_init ([`super::Init::starts`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Starts {
    /// `a + s (b - a)` for `s` in `[s[0], s[1]]`.
    Segment { a: Pt, b: Pt, s: [f64; 2] },
    /// `lo + (s (hi - lo)_0, t (hi - lo)_1)` for `s` in `[s[0], s[1]]` and
    /// `t` in `[t[0], t[1]]`: a box of an axis-aligned rectangle X_init.
    Box {
        lo: Pt,
        hi: Pt,
        s: [f64; 2],
        t: [f64; 2],
    },
}

impl Starts {
    /// The start positions as forms: a segment's along the start symbol
    /// `e_0`; a box's x along `e_0` and its y along the last symbol, the
    /// second start symbol, which the steps never renew (both hold the f64
    /// rounding of `lo + s (hi - lo)` at the piece's ends, so that
    /// neighbouring pieces meet and the outer ones reach the rectangle's
    /// sides).
    pub fn forms<const N: usize>(&self) -> [affine::Af<N>; 2] {
        match *self {
            Starts::Segment { a, b, s } => [
                segment_start(a, b, s[0], s[1], 0),
                segment_start(a, b, s[0], s[1], 1),
            ],
            Starts::Box { lo, hi, s, t } => {
                let x = segment_start::<N>(lo, hi, s[0], s[1], 0);
                let mut y = segment_start::<N>(lo, hi, t[0], t[1], 1);
                y.g[N - 1] = y.g[0];
                y.g[0] = 0.0;
                [x, y]
            }
        }
    }

    /// The piece's first and last start: a segment piece's ends, a box's
    /// lower and upper corners (as `lo + s (hi - lo)` at its parameters).
    pub fn ends(&self) -> (Pt, Pt) {
        let at = |a: f64, b: f64, s: f64| a + s * (b - a);
        match *self {
            Starts::Segment { a, b, s } => (
                [at(a[0], b[0], s[0]), at(a[1], b[1], s[0])],
                [at(a[0], b[0], s[1]), at(a[1], b[1], s[1])],
            ),
            Starts::Box { lo, hi, s, t } => (
                [at(lo[0], hi[0], s[0]), at(lo[1], hi[1], t[0])],
                [at(lo[0], hi[0], s[1]), at(lo[1], hi[1], t[1])],
            ),
        }
    }

    /// The piece's middle start.
    pub fn middle(&self) -> Pt {
        let at = |a: f64, b: f64, s: [f64; 2]| a + (0.5 * s[0] + 0.5 * s[1]) * (b - a);
        match *self {
            Starts::Segment { a, b, s } => [at(a[0], b[0], s), at(a[1], b[1], s)],
            Starts::Box { lo, hi, s, t } => [at(lo[0], hi[0], s), at(lo[1], hi[1], t)],
        }
    }
}

/// The segment X_init's ends, when X_init is one segment.
pub fn segment(p: &Problem) -> Option<(Pt, Pt)> {
    match &p.init {
        Shape::Segment(a, b) => Some((*a, *b)),
        _ => None,
    }
}
