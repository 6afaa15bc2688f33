//! The spec: reading a TOML file (SPEC-FORMAT.md, version 1) into a typed
//! [`Problem`]. Stage one (`raw`) mirrors the TOML with spans; stage two
//! (`validate`) checks meaning and reports every problem at once.

mod error;
mod map;
mod raw;
mod space3;
mod validate;
pub(crate) use space3::time_too_far;
pub use space3::{
    Extent, Footprint3, Motion, Obstacle3, PERIOD_SLACK, Problem3, Set3, Source3, Third,
};
pub use validate::whole_steps;

pub use error::{SpecError, SpecProblem};
pub use map::{MapCell, OccupancyMap};

use crate::geometry::{Aabb, Shape};
use sha2::{Digest, Sha256};
use std::ops::Range;
use std::path::{Path, PathBuf};

/// A validated constrained optimal-control problem in the plane.
#[derive(Debug, Clone)]
pub struct Problem {
    pub name: String,
    pub description: Option<String>,
    pub axes: [String; 2],
    pub bounds: Aabb,
    pub cell: f64,
    /// Every obstacle is inflated by this radius (0 for a point footprint).
    pub footprint_radius: f64,
    pub obstacles: Vec<Obstacle>,
    pub map: Option<OccupancyMap>,
    pub init: Shape,
    pub goal: Shape,
    pub dynamics: Option<Dynamics>,
    pub train: Option<Train>,
    pub source: Source,
}

#[derive(Debug, Clone)]
pub struct Obstacle {
    /// The spec's name, or `obstacle-<index>` (1-based) when none was given.
    pub name: String,
    pub shape: Shape,
}

/// Where the problem came from, for error labels and certificate hashes.
#[derive(Debug, Clone)]
pub struct Source {
    pub path: PathBuf,
    pub text: String,
    pub sha256: String,
    pub map_path: Option<PathBuf>,
    pub map_sha256: Option<String>,
    pub init_span: Range<usize>,
    pub goal_span: Range<usize>,
    pub obstacle_spans: Vec<Range<usize>>,
    pub cell_span: Range<usize>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Cost {
    pub track: f64,
    pub speed: f64,
    pub effort: f64,
}

/// `[dynamics]`: progress along one axis at a fixed rate, a double
/// integrator along the other. Parsed and validated here; used by the class
/// analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct Dynamics {
    /// Index (0 or 1) of the progress axis; the control axis is the other.
    pub progress_axis: usize,
    pub progress_rate: f64,
    pub initial_velocity: f64,
    pub velocity_bounds: [f64; 2],
    pub accel_bounds: [f64; 2],
    pub dt: f64,
    pub horizon: f64,
    pub reference: f64,
    pub speed_reference: f64,
    pub cost: Cost,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrainEnv {
    PointMass,
    Vehicle3Dof,
}

/// `[train]`: the environment and any hyper-parameter overrides.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Train {
    pub env: Option<TrainEnv>,
    /// `task` for `vehicle-3dof`: `bypass` (default) or `encounter`.
    pub task: Option<String>,
    pub ints: Vec<(String, i64)>,
    pub floats: Vec<(String, f64)>,
    /// Keys this version does not know (kept for the trainer; reported as warnings).
    pub unknown: Vec<String>,
}

impl Train {
    /// An integer override from `[train]`.
    pub fn int(&self, key: &str) -> Option<i64> {
        self.ints.iter().find(|(k, _)| k == key).map(|(_, v)| *v)
    }

    /// A number override from `[train]`.
    pub fn float(&self, key: &str) -> Option<f64> {
        self.floats.iter().find(|(k, _)| k == key).map(|(_, v)| *v)
    }
}

/// Default limit on the number of grid cells (about 2^28).
pub const DEFAULT_CELL_BUDGET: u64 = 1 << 28;
/// The largest cell budget accepted: the grid keeps a byte per cell and
/// labels beside it, so 2^31 cells is already several GiB.
pub const MAX_CELL_BUDGET: u64 = 1 << 31;
/// Default limit on the vertices of all shapes together (obstacles, X_init,
/// X_goal): rasterizing tests every cell near a polygon against its edges.
pub const DEFAULT_VERTEX_BUDGET: u64 = 10_000;
/// The largest vertex budget accepted.
pub const MAX_VERTEX_BUDGET: u64 = 1_000_000;
/// Default limit on the time steps horizon / dt: every (start, class) pair
/// solves convex programs of that many steps.
pub const DEFAULT_STEP_BUDGET: u64 = 2_000;
/// The largest step budget accepted.
pub const MAX_STEP_BUDGET: u64 = 100_000;

/// Options that change how a spec is read.
#[derive(Debug, Clone)]
pub struct LoadOptions {
    /// Replace `space.cell`.
    pub cell: Option<f64>,
    /// Refuse grids with more cells than this.
    pub cell_budget: u64,
    /// Refuse specs whose shapes have more vertices than this in all.
    pub vertex_budget: u64,
    /// Refuse a horizon of more time steps than this.
    pub step_budget: u64,
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions {
            cell: None,
            cell_budget: DEFAULT_CELL_BUDGET,
            vertex_budget: DEFAULT_VERTEX_BUDGET,
            step_budget: DEFAULT_STEP_BUDGET,
        }
    }
}

impl LoadOptions {
    /// The budgets `check` reads a certificate's spec with: the largest
    /// accepted, so a certificate made under raised budgets still checks
    /// (check never rasterizes, so the cell budget does not apply).
    pub fn for_check() -> Self {
        LoadOptions {
            cell: None,
            cell_budget: u64::MAX,
            vertex_budget: MAX_VERTEX_BUDGET,
            step_budget: MAX_STEP_BUDGET,
        }
    }
}

/// Hex sha256 of some bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    let mut s = String::with_capacity(64);
    for b in digest.iter() {
        s.push_str(&format!("{b:02x}"));
    }
    s
}

/// A validated spec of either kind.
#[derive(Debug, Clone)]
pub enum AnyProblem {
    /// Two axes: everything topocert does.
    Plane(Box<Problem>),
    /// Three axes (SPEC-FORMAT.md, "Three axes"): `verify`, `check` and `render`.
    Space(Box<Problem3>),
}

/// Reads and validates a two-axis spec file; a three-axis spec is a located
/// error naming the commands that read it.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Problem, SpecError> {
    let bytes = crate::files::read_bounded(path, crate::files::MAX_SPEC_BYTES)
        .map_err(|e| SpecError::io(path, e))?;
    load_bytes(path, &bytes, opts)
}

/// Validates two-axis spec bytes as if read from `path` (maps resolve relative to it).
pub fn load_bytes(path: &Path, bytes: &[u8], opts: &LoadOptions) -> Result<Problem, SpecError> {
    match load_bytes_any(path, bytes, opts)? {
        AnyProblem::Plane(p) => Ok(*p),
        AnyProblem::Space(p) => {
            let mut probs = error::Problems::new(path, &p.source.text);
            probs.push(
                p.source.axes_span.clone(),
                "space.axes",
                "this command reads two-axis specs; this spec has three axes",
                Some("`topocert verify`, `check` and `render` read three-axis specs".into()),
            );
            Err(probs.into_error(path))
        }
    }
}

/// Reads and validates a spec file with two or three axes.
pub fn load_any(path: &Path, opts: &LoadOptions) -> Result<AnyProblem, SpecError> {
    let bytes = crate::files::read_bounded(path, crate::files::MAX_SPEC_BYTES)
        .map_err(|e| SpecError::io(path, e))?;
    load_bytes_any(path, &bytes, opts)
}

/// Validates spec bytes with two or three axes as if read from `path`.
pub fn load_bytes_any(
    path: &Path,
    bytes: &[u8],
    opts: &LoadOptions,
) -> Result<AnyProblem, SpecError> {
    let text = match std::str::from_utf8(bytes) {
        Ok(t) => t.to_string(),
        Err(e) => return Err(SpecError::not_utf8(path, bytes, e.valid_up_to())),
    };
    validate::validate(path, text, sha256_hex(bytes), opts)
}

impl Problem {
    /// A located error about X_init (`init`) or X_goal (`goal`), pointing at
    /// its table in the spec, as validation's errors do.
    pub fn set_error(&self, problems: &[(crate::verdict::Set, String)]) -> SpecError {
        let s = &self.source;
        set_error_in(&s.path, &s.text, [&s.init_span, &s.goal_span], problems)
    }

    /// Length scale used for geometric tolerances.
    pub fn scale(&self) -> f64 {
        let w = self.bounds.hi[0] - self.bounds.lo[0];
        let h = self.bounds.hi[1] - self.bounds.lo[1];
        w.abs().max(h.abs()).max(1e-300)
    }

    /// The outward tolerance used by every conservative predicate.
    pub fn tolerance(&self) -> f64 {
        tolerance_for(&self.bounds)
    }
}

/// Problems of X_init / X_goal (a set with a message) as a located spec
/// error at each set's table, for both kinds of spec.
pub(crate) fn set_error_in(
    path: &Path,
    text: &str,
    [init, goal]: [&Range<usize>; 2],
    problems: &[(crate::verdict::Set, String)],
) -> SpecError {
    let mut probs = error::Problems::new(path, text);
    for (set, message) in problems {
        let span = match set {
            crate::verdict::Set::Init => init,
            crate::verdict::Set::Goal => goal,
        };
        probs.add(span.clone(), set.as_str(), message.clone());
    }
    probs.into_error(path)
}

/// How far from the origin, in widths of the plane box (its larger
/// extent), any coordinate of a spec may lie. An operation on coordinates
/// of that size rounds by at most 1000 x 2^-52 widths, 2.2e-13, more than
/// 4,000 times below the tolerance (1e-9 widths), so the exact predicates
/// and distances the claims rest on keep their margin.
pub const MAX_WIDTHS: f64 = 1000.0;

/// The problem with coordinates spanning `bb` when they reach farther than
/// [`MAX_WIDTHS`] widths of `plane` from the origin.
pub(crate) fn too_far(bb: &Aabb, plane: &Aabb, what: &str) -> Option<String> {
    let w = width_of(plane);
    let m = bb
        .lo
        .iter()
        .chain(&bb.hi)
        .fold(0.0f64, |a, v| a.max(v.abs()));
    (m.is_nan() || m > MAX_WIDTHS * w).then(|| {
        format!(
            "{what} reaches {m:e}, more than {MAX_WIDTHS} times the plane box's width ({w}) from the origin; f64 rounding there would exceed the tolerance (1e-9 of the width): move the origin near the box"
        )
    })
}

/// The outward tolerance for a box: 1e-9 of its larger extent.
pub fn tolerance_for(b: &Aabb) -> f64 {
    1e-9 * width_of(b).max(1e-300)
}

/// The larger extent of a box: the unit of the tolerance and of
/// [`MAX_WIDTHS`].
fn width_of(b: &Aabb) -> f64 {
    (b.hi[0] - b.lo[0]).abs().max((b.hi[1] - b.lo[1]).abs())
}

/// Exact-geometry questions about a problem, shared by the analysis and by
/// `check` (neither needs the grid for these).
impl Problem {
    /// Is the closed box certainly inside X_cstr (box, obstacles, map)?
    pub fn box_is_free(&self, b: &Aabb) -> bool {
        let tol = self.tolerance();
        let r = self.footprint_radius;
        if !self.bounds.contains_box(b) {
            return false;
        }
        for ob in &self.obstacles {
            if ob.shape.bbox().inflate(r + tol).intersects(b) && ob.shape.dist_box(b) <= r + tol {
                return false;
            }
        }
        match &self.map {
            Some(m) => !map_box(m, b, r).0,
            None => true,
        }
    }

    /// If the closed box certainly lies in X_viol, which obstacle (or `map`) holds it.
    pub fn box_violation(&self, b: &Aabb) -> Option<String> {
        let tol = self.tolerance();
        for ob in &self.obstacles {
            if ob.shape.contains_box(b, self.footprint_radius, tol) {
                return Some(ob.name.clone());
            }
        }
        match &self.map {
            Some(m) if map_box(m, b, self.footprint_radius).1 => Some("map".into()),
            _ => None,
        }
    }

    /// If `p` certainly lies in X_viol, the obstacle (or `map`) it lies in.
    pub fn violation_at(&self, p: [f64; 2]) -> Option<String> {
        let tol = self.tolerance();
        for ob in &self.obstacles {
            if ob.shape.contains_point(p, self.footprint_radius, tol) {
                return Some(ob.name.clone());
            }
        }
        if let Some(m) = &self.map
            && let Some((c, r)) = m.pixel_at(p, tol)
            && m.is_obstacle(c, r)
        {
            return Some("map".into());
        }
        None
    }

    /// If the closed segment `ab` certainly lies in X_viol, the obstacle (or
    /// `map`) holding it; pieces may lie in different obstacles.
    pub fn segment_violation(&self, a: [f64; 2], b: [f64; 2]) -> Option<String> {
        self.segment_violation_depth(a, b, 0)
    }

    fn segment_violation_depth(&self, a: [f64; 2], b: [f64; 2], depth: u32) -> Option<String> {
        let tol = self.tolerance();
        for ob in &self.obstacles {
            if ob
                .shape
                .contains_segment_inflated(a, b, self.footprint_radius, tol)
            {
                return Some(ob.name.clone());
            }
        }
        if let Some(m) = &self.map {
            let seg = Shape::Segment(a, b);
            let bb = seg.bbox();
            let covered = m.extent().contains_box(&bb)
                && m.closed_pixels(&bb).is_some_and(|mut px| {
                    px.all(|(c, r)| m.is_obstacle(c, r) || seg.dist_box(&m.pixel_box(c, r)) > tol)
                });
            if covered {
                return Some("map".into());
            }
        }
        if depth < 8 {
            let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
            let first = self.segment_violation_depth(a, mid, depth + 1)?;
            self.segment_violation_depth(mid, b, depth + 1)?;
            return Some(first);
        }
        None
    }

    /// Obstacles (by name) that a shape meets or comes within `tol` of, and
    /// whether it meets an obstacle pixel of the map.
    pub fn overlaps(&self, s: &Shape) -> Vec<String> {
        let tol = self.tolerance();
        let r = self.footprint_radius;
        let mut out = Vec::new();
        let bb = s.bbox();
        for ob in &self.obstacles {
            if ob.shape.bbox().inflate(r + tol).intersects(&bb)
                && s.dist_shape(&ob.shape) <= r + tol
            {
                out.push(ob.name.clone());
            }
        }
        if let Some(m) = &self.map {
            let near = m.closed_pixels(&bb.inflate(r + tol)).is_some_and(|mut px| {
                px.any(|(c, row)| {
                    m.is_obstacle(c, row) && s.dist_box(&m.pixel_box(c, row)) <= r + tol
                })
            });
            if near {
                out.push("map".into());
            }
        }
        out
    }
}

/// What the map says about a closed box: (meets an obstacle pixel within
/// `r`, lies inside obstacle pixels).
pub fn map_box(m: &OccupancyMap, b: &Aabb, r: f64) -> (bool, bool) {
    let meets = m
        .closed_pixels(&b.inflate(r))
        .is_some_and(|mut px| px.any(|(c, row)| m.is_obstacle(c, row)));
    let inside = meets
        && m.extent().contains_box(b)
        && m.open_pixels(b)
            .is_some_and(|mut px| px.all(|(c, row)| m.is_obstacle(c, row)));
    (meets, inside)
}
