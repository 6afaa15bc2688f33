//! The paper's three-degree-of-freedom vehicle (REFERENCE.md, "Vehicle
//! model" and "Tasks"): its constants, its task layouts, and the step, the
//! observation and the two-disc constraint written once over [`Real`]. The
//! simulator runs them in `f64`; the policy bound runs the same expressions
//! in affine forms ([`super::real`]), so both speak about one model.

use super::real::Real;
use crate::spec::Problem;

pub const OBS_DIM: usize = 14;
pub const DT: f64 = 0.1;
pub const K_F: f64 = -128915.5;
pub const K_R: f64 = -85943.6;
pub const L_F: f64 = 1.06;
pub const L_R: f64 = 1.85;
pub const MASS: f64 = 1412.0;
pub const I_Z: f64 = 1536.7;
pub const MAX_STEER: f64 = 0.5;
pub const MAX_ACCEL: f64 = 1.5;
pub const REF_SPEED: f64 = 3.0;
/// Disc centres sit this far ahead of and behind the vehicle's centre.
pub const DISC_OFFSET: f64 = 1.4;
/// sqrt(2)/2 * width (2.0 m).
pub const DISC_RADIUS: f64 = std::f64::consts::SQRT_2;
/// The published Bypass draws the parked car's distance ahead of the ego
/// uniformly from this range at every episode.
pub const CAR_DISTANCE: [f64; 2] = [10.0, 25.0];

/// Which of the paper's two layouts the spec describes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Task {
    /// A car parked on the reference at `car_x` (the ego starts at x = 0,
    /// lateral offset from the spec's X_init).
    Bypass { car_x: f64, car_y: f64 },
    /// A car crossing from the left (13 m ahead, 15 m to the left, heading
    /// -pi/2 at 3 m/s); the ego starts on y = 0 at an offset along the road.
    Encounter,
}

impl Task {
    /// The episode fails (ends) when the ego is farther than these from
    /// the reference along and across the road.
    pub fn road_limits(&self) -> (f64, f64) {
        match self {
            Task::Bypass { .. } => (20.0, 10.0),
            // the published Encounter ends also 20 m from the reference
            // along the road (judge_done of pyth_encounter_data.py)
            Task::Encounter => (20.0, 2.0),
        }
    }
}

/// What a spec's `[train]` says about the vehicle: the task, the episode
/// length and the Bypass car's distance range.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleParams {
    pub task: Task,
    pub steps: u32,
    /// Bypass: the range the parked car's distance ahead of the ego's start
    /// is drawn from in training and evaluation episodes; None for the
    /// Encounter.
    pub car_distance: Option<[f64; 2]>,
}

impl VehicleParams {
    pub fn of(p: &Problem) -> Result<VehicleParams, String> {
        let train = p.train.clone().unwrap_or_default();
        let task = match train.task.as_deref() {
            None | Some("bypass") => {
                let first = p.obstacles.first().ok_or_else(|| {
                    "vehicle-3dof bypass needs an obstacle: the parked car is placed at the \
                     centre of the first obstacle"
                        .to_string()
                })?;
                let c = first.shape.bbox().center();
                Task::Bypass {
                    car_x: c[0],
                    car_y: c[1],
                }
            }
            Some("encounter") => Task::Encounter,
            Some(other) => {
                return Err(format!(
                    "unknown vehicle-3dof task {other:?}: expected \"bypass\" or \"encounter\""
                ));
            }
        };
        let (lo, hi) = (
            train.float("car_distance_min"),
            train.float("car_distance_max"),
        );
        let car_distance = match task {
            Task::Bypass { .. } => {
                let d = [lo.unwrap_or(CAR_DISTANCE[0]), hi.unwrap_or(CAR_DISTANCE[1])];
                if d[0] > d[1] {
                    return Err(format!(
                        "[train] car_distance_min ({}) exceeds car_distance_max ({}); set both to \
                         the same value for a fixed car",
                        d[0], d[1]
                    ));
                }
                Some(d)
            }
            Task::Encounter => {
                if lo.is_some() || hi.is_some() {
                    return Err(
                        "[train] car_distance_min / car_distance_max apply to the bypass task only"
                            .into(),
                    );
                }
                None
            }
        };
        let steps = match train.int("episode_steps") {
            Some(s) => u32::try_from(s)
                .ok()
                .filter(|&s| s > 0)
                .ok_or_else(|| format!("[train] episode_steps must be positive, got {s}"))?,
            None => match task {
                Task::Bypass { .. } => 300,
                Task::Encounter => 150,
            },
        };
        Ok(VehicleParams {
            task,
            steps,
            car_distance,
        })
    }
}

/// One step of the semi-implicit model (REFERENCE.md; every right-hand side
/// uses the state before the step). The speed is kept >= 0: the model has
/// no reverse gear.
pub fn dynamics<T: Real>(x: &[T; 6], delta: T, ax: T) -> [T; 6] {
    let [px, py, phi, u, v, w] = *x;
    let c = T::c;
    let (sn, cs) = phi.sin_cos();
    let lk = L_F * K_F - L_R * K_R;
    let v_next =
        (c(MASS) * v * u + c(DT * lk) * w - c(DT * K_F) * delta * u - c(DT * MASS) * u * u * w)
            / (c(MASS) * u - c(DT * (K_F + K_R)));
    let w_next = (c(I_Z) * w * u + c(DT * lk) * v - c(DT * L_F * K_F) * delta * u)
        / (c(I_Z) * u - c(DT * (L_F * L_F * K_F + L_R * L_R * K_R)));
    [
        px + c(DT) * (u * cs - v * sn),
        py + c(DT) * (u * sn + v * cs),
        phi + c(DT) * w,
        (u + c(DT) * ax).max0(),
        v_next,
        w_next,
    ]
}

/// The reference's position along the road `ahead` steps after step `t`:
/// it starts at `anchor` and runs at 3 m/s along y = 0, heading 0.
pub fn reference_x<T: Real>(anchor: T, t: u32, ahead: u32) -> T {
    let time = (t + ahead) as f64 * DT;
    anchor + T::c(REF_SPEED * time)
}

/// The other car's pose and speed at step `t`: (x, y, heading, speed).
/// `car_x` moves the Bypass car along the road (None: the task's own).
pub fn other(task: &Task, t: u32, car_x: Option<f64>) -> [f64; 4] {
    match *task {
        Task::Bypass { car_x: x, car_y } => [car_x.unwrap_or(x), car_y, 0.0, 0.0],
        Task::Encounter => [
            13.0,
            15.0 - REF_SPEED * t as f64 * DT,
            -std::f64::consts::FRAC_PI_2,
            REF_SPEED,
        ],
    }
}

/// The observation in the ego frame (before its f32 rounding): the
/// reference now and one step ahead (offset, heading error, speed error),
/// the lateral speed and yaw rate, then the other car.
pub fn observe<T: Real>(x: &[T; 6], t: u32, anchor: T, other: [f64; 4]) -> [T; OBS_DIM] {
    let c = T::c;
    let [px, py, phi, u, v, w] = *x;
    let (sn, cs) = phi.sin_cos();
    let ego = |qx: T, qy: T| {
        let (dx, dy) = (qx - px, qy - py);
        (cs * dx + sn * dy, -sn * dx + cs * dy)
    };
    let mut out = [c(0.0); OBS_DIM];
    let mut k = 0;
    let mut put = |val: T| {
        out[k] = val;
        k += 1;
    };
    for ahead in [0, 1] {
        let (dx, dy) = ego(reference_x(anchor, t, ahead), c(0.0));
        put(dx);
        put(dy);
        put((c(0.0) - phi).wrap_pi());
        put(c(REF_SPEED) - u);
        if ahead == 0 {
            put(v);
            put(w);
        }
    }
    let (ox, oy) = ego(c(other[0]), c(other[1]));
    put(ox);
    put(oy);
    put((c(other[2]) - phi).wrap_pi());
    put(c(other[3]));
    out
}

/// Two-disc constraint: 2 r - (least distance between disc centres); > 0
/// is a collision.
pub fn constraint<T: Real>(x: &[T; 6], other: [f64; 4]) -> T {
    let c = T::c;
    let (sn, cs) = x[2].sin_cos();
    let e = [
        [x[0] + c(DISC_OFFSET) * cs, x[1] + c(DISC_OFFSET) * sn],
        [x[0] - c(DISC_OFFSET) * cs, x[1] - c(DISC_OFFSET) * sn],
    ];
    let (osn, ocs) = other[2].sin_cos();
    let q = [
        [other[0] + DISC_OFFSET * ocs, other[1] + DISC_OFFSET * osn],
        [other[0] - DISC_OFFSET * ocs, other[1] - DISC_OFFSET * osn],
    ];
    let mut d: Option<T> = None;
    for p in &e {
        for q in &q {
            let (dx, dy) = (p[0] - c(q[0]), p[1] - c(q[1]));
            let dist = (dx * dx + dy * dy).sqrt();
            d = Some(match d {
                None => dist,
                Some(m) => m.min(dist),
            });
        }
    }
    c(2.0 * DISC_RADIUS) - d.expect("four pairs")
}

/// The ego's offsets from the reference after step `t` (along, across):
/// the episode fails beyond [`Task::road_limits`].
pub fn road_offsets<T: Real>(x: &[T; 6], t: u32, anchor: T) -> (T, T) {
    (x[0] - reference_x(anchor, t, 0), x[1] - T::c(0.0))
}
