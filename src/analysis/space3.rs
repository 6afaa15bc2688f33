//! The verifier for three-axis specs (SPEC-FORMAT.md, "Three axes"): X_init
//! and X_goal inside X_cstr (box covers), the 3-D grid and its Betti
//! numbers, the Theorem-2 witnesses of THEOREMS.md §7 (a heading loop of
//! nonzero degree; a loop in a time slice linked by a path through moving
//! obstacles; a lift that contracts X_init), the verdict and its
//! certificate. Every claim goes through [`check_claim3`] before it is
//! used, and the certificate through [`check3`], so a verdict whose proof
//! the checker would reject is never reported.

use super::{Reason, ReasonKind, Verdict};
use crate::certificate::space3::{Certificate3, Claim3, check_claim3, check3};
use crate::certificate::{Envelope, Set, SpecRef};
use crate::geometry::Pt;
use crate::grid::grid3::{Grid3, rasterize3};
use crate::kernel::space3::{self as k3, P3};
use crate::spec::{self, Extent, Footprint3, Problem, Problem3, Third};
use crate::topology::Contractibility;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::Instant;

/// The topology of the grid, as seen at this resolution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Topology3 {
    pub cells: [usize; 3],
    pub cell: [f64; 3],
    /// The third axis wraps around (a heading).
    pub periodic: bool,
    /// b0, b1, b2 of the closed non-`Blocked` cells.
    pub components: usize,
    pub holes: usize,
    pub voids: usize,
    pub free_cells: usize,
    pub mixed_cells: usize,
    pub blocked_cells: usize,
}

/// The witness of a noncontractible X_init.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Witness3 {
    /// A loop `[x, y, heading]` of nonzero heading degree.
    HeadingDegree {
        #[serde(rename = "loop")]
        loop_pts: Vec<P3>,
        degree: i64,
    },
    /// A loop in the slice `at_time` winding around `point`, linked by
    /// `sigma` through `obstacle`.
    Linking {
        #[serde(rename = "loop")]
        loop_pts: Vec<Pt>,
        at_time: f64,
        point: Pt,
        winding: i64,
        obstacle: String,
        sigma: Vec<P3>,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct SetReport3 {
    pub contractible: Option<bool>,
    pub witness: Option<Witness3>,
    /// How contractibility was proved: `convex` or `lifted`.
    pub proof: Option<String>,
    /// With `lifted`: the time the set is lifted to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lift_time: Option<f64>,
    /// What is undecided, when `contractible` is null.
    pub undecided: Option<String>,
}

/// The JSON report of a three-axis spec: the contract's fields, with the
/// topology of three axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report3 {
    pub version: u32,
    pub tool_version: String,
    pub spec: String,
    pub axes: [String; 3],
    pub third: String,
    pub verdict: Verdict,
    pub reasons: Vec<Reason>,
    pub topology: Topology3,
    pub init: SetReport3,
    pub goal: SetReport3,
    pub classes: Vec<serde_json::Value>,
    pub critical_states: Vec<Pt>,
    pub required_modes: Option<u32>,
    pub certificate: Option<String>,
    pub warnings: Vec<String>,
    pub tolerance: f64,
    pub timings_ms: BTreeMap<String, f64>,
}

impl Report3 {
    /// A summary for people.
    pub fn human(&self) -> String {
        let mut s = format!(
            "{}: {}  (axes ({}, {}, {}), the third a {})\n",
            self.spec,
            self.verdict.as_str(),
            self.axes[0],
            self.axes[1],
            self.axes[2],
            self.third
        );
        for r in &self.reasons {
            s.push_str(&format!("  {} - {}\n", r.kind, r.detail));
        }
        for w in &self.warnings {
            s.push_str(&format!("  warning: {w}\n"));
        }
        let t = &self.topology;
        if t.cells[0] > 0 {
            s.push_str(&format!(
                "grid {} x {} x {} cells{}: {} free, {} mixed, {} blocked; free space (outer approximation) b0 = {}, b1 = {}, b2 = {}\n",
                t.cells[0],
                t.cells[1],
                t.cells[2],
                if t.periodic { " (third axis periodic)" } else { "" },
                t.free_cells,
                t.mixed_cells,
                t.blocked_cells,
                t.components,
                t.holes,
                t.voids
            ));
        }
        for (name, set) in [("X_init", &self.init), ("X_goal", &self.goal)] {
            let what = match (set.contractible, &set.witness) {
                (Some(false), Some(Witness3::HeadingDegree { degree, loop_pts })) => format!(
                    "noncontractible: a loop of {} vertices with heading degree {degree}",
                    loop_pts.len()
                ),
                (
                    Some(false),
                    Some(Witness3::Linking {
                        winding,
                        obstacle,
                        at_time,
                        sigma,
                        ..
                    }),
                ) => format!(
                    "noncontractible: a loop at t = {at_time} winds {winding} time(s) around `{obstacle}`, whose path (sigma, {} vertices) links it",
                    sigma.len()
                ),
                (Some(true), _) => match set.lift_time {
                    Some(t) => format!("contractible (lifted to t = {t}, where it shrinks)"),
                    None => format!(
                        "contractible ({})",
                        set.proof.as_deref().unwrap_or("proved")
                    ),
                },
                _ => format!(
                    "undecided{}",
                    set.undecided
                        .as_ref()
                        .map(|u| format!(": {u}"))
                        .unwrap_or_default()
                ),
            };
            s.push_str(&format!("{name}: {what}\n"));
        }
        match self.required_modes {
            Some(1) => {
                s.push_str("policy modes needed: 1 (a continuous policy is not ruled out)\n")
            }
            Some(k) => s.push_str(&format!("policy modes needed: at least {k}\n")),
            None => {}
        }
        if let Some(c) = &self.certificate {
            s.push_str(&format!("certificate: {c}\n"));
        }
        if let Some(t) = self.timings_ms.get("total") {
            s.push_str(&format!("time: {t:.1} ms\n"));
        }
        s
    }
}

/// Everything the three-axis verifier found.
pub struct Analysis3 {
    pub report: Report3,
    pub certificate: Certificate3,
    pub grid: Option<Grid3>,
    /// With `invalid-spec`: the sets not inside X_cstr, and why ("X_init is
    /// not inside X_cstr: ...", as the plane's `Analysis::outside`).
    pub outside: Vec<(Set, String)>,
}

use super::ms;

/// Runs the whole verification of a three-axis spec.
pub fn verify3(p: &Problem3) -> Analysis3 {
    let all = Instant::now();
    let mut timings = BTreeMap::new();
    let mut report = Report3 {
        version: 1,
        tool_version: env!("CARGO_PKG_VERSION").into(),
        spec: p.name.clone(),
        axes: p.axes.clone(),
        third: match p.third {
            Third::Heading => "heading".into(),
            Third::Time => "time".into(),
        },
        verdict: Verdict::Inconclusive,
        reasons: vec![],
        topology: Topology3::default(),
        init: SetReport3::default(),
        goal: SetReport3::default(),
        classes: vec![],
        critical_states: vec![],
        required_modes: None,
        certificate: None,
        warnings: p.warnings.clone(),
        tolerance: p.tolerance(),
        timings_ms: BTreeMap::new(),
    };

    // X_init, X_goal inside X_cstr
    let t = Instant::now();
    let mut claims = Vec::new();
    let mut outside = Vec::new();
    for set in Set::BOTH {
        let c = Claim3::InsideCstr {
            id: format!("{set}-inside-cstr"),
            set,
        };
        match check_claim3(p, &c) {
            Ok(()) => claims.push(c),
            Err(why) => outside.push((set, why)),
        }
    }
    timings.insert("membership".to_string(), ms(t));
    if !outside.is_empty() {
        let overlap: Vec<&(Set, String)> = outside
            .iter()
            .filter(|(s, _)| {
                let set = p.set(*s);
                k3::overlap_witness(p, &set.shape, set.extent).is_some()
            })
            .collect();
        if !overlap.is_empty() {
            let said = |s: &Set, why: &String| format!("X_{s} is not inside X_cstr: {why}");
            report.verdict = Verdict::InvalidSpec;
            report.reasons = overlap
                .iter()
                .map(|(s, why)| Reason::new(ReasonKind::Overlap, said(s, why)))
                .collect();
            let outside = outside.iter().map(|(s, why)| (*s, said(s, why))).collect();
            return finish(p, report, vec![], None, outside, timings, all);
        }
        let (set, why) = &outside[0];
        report.reasons.push(Reason::new(
            if *set == Set::Init {
                ReasonKind::InitUndecided
            } else {
                ReasonKind::GoalUndecided
            },
            format!("X_{set} could not be shown inside X_cstr: {why}"),
        ));
        return finish(p, report, claims, None, vec![], timings, all);
    }

    // the grid and its topology
    let t = Instant::now();
    let g = rasterize3(p);
    timings.insert("rasterize".to_string(), ms(t));
    let t = Instant::now();
    let betti = crate::topology::cubical3::grid_betti(&g);
    let counts = g.counts();
    timings.insert("topology".to_string(), ms(t));
    report.topology = Topology3 {
        cells: g.n,
        cell: g.h,
        periodic: g.periodic,
        components: betti.b0,
        holes: betti.b1,
        voids: betti.b2,
        free_cells: counts[0],
        mixed_cells: counts[1],
        blocked_cells: counts[2],
    };

    // X_goal: convex sets are contractible
    let t = Instant::now();
    let goal_claim = Claim3::Convex {
        id: "goal-contractible".into(),
        set: Set::Goal,
    };
    let goal_ok = check_claim3(p, &goal_claim).is_ok();
    if goal_ok {
        report.goal.contractible = Some(true);
        report.goal.proof = Some("convex".into());
    } else {
        report.goal.undecided = Some(format!(
            "X_goal is a {} times {}; in three axes only convex goals are proved contractible",
            p.goal.shape.kind(),
            extent_words(p, p.goal.extent)
        ));
    }

    // X_init: a witness of noncontractibility, or a contraction
    let init = init_contractibility(p);
    timings.insert("contractibility".to_string(), ms(t));
    let mut init_claim = None;
    match &init {
        Init::Noncontractible(c, w) => {
            report.init.contractible = Some(false);
            report.init.witness = Some(w.clone());
            init_claim = Some(c.clone());
        }
        Init::Contractible(c) => {
            report.init.contractible = Some(true);
            match c {
                Claim3::Lifted { lift_time, .. } => {
                    report.init.proof = Some("lifted".into());
                    report.init.lift_time = Some(*lift_time);
                }
                _ => report.init.proof = Some("convex".into()),
            }
            init_claim = Some(c.clone());
        }
        Init::Undecided(why) => report.init.undecided = Some(why.clone()),
    }

    // the verdict; reachability (a labeling of the Free cells) only matters,
    // and is computed once, when X_init is contractible
    let unreached = match &init {
        Init::Contractible(_) => reachable3(p, &g).err(),
        _ => None,
    };
    match (&init, goal_ok) {
        (Init::Noncontractible(_, w), true) => {
            report.verdict = Verdict::ContinuousInfeasible;
            report.required_modes = Some(2);
            let how = match w {
                Witness3::HeadingDegree { degree, .. } => format!(
                    "X_init contains a loop whose heading turns {degree} time(s) around the circle"
                ),
                Witness3::Linking {
                    winding, obstacle, ..
                } => format!(
                    "X_init contains a loop that winds {winding} time(s) around `{obstacle}` and is linked by the obstacle's path out of the box"
                ),
            };
            report.reasons.push(Reason::new(
                ReasonKind::Theorem2,
                format!(
                    "{how}, so it does not contract in X_cstr; X_goal is convex. Every continuous policy violates a constraint or misses the goal from some start (Theorem 2); at least 2 policy modes are needed"
                ),
            ));
            claims.extend(init_claim);
            claims.push(goal_claim);
        }
        (Init::Noncontractible(..), false) => {
            report.reasons.push(Reason::new(
                ReasonKind::GoalUndecided,
                format!(
                    "X_init is noncontractible, but {}",
                    report.goal.undecided.clone().unwrap_or_default()
                ),
            ));
            claims.extend(init_claim);
        }
        (Init::Contractible(_), _) if p.has_dynamics => {
            report.reasons.push(Reason::new(
                ReasonKind::ClassesNotAnalyzed,
                "X_init is contractible in X_cstr, so Theorem 2 does not apply; the class analysis with [dynamics] does not cover three axes yet",
            ));
            claims.extend(init_claim);
            if goal_ok {
                claims.push(goal_claim);
            }
        }
        (Init::Contractible(_), _) if unreached.is_some() => {
            let why = unreached.clone().unwrap_or_default();
            report.reasons.push(Reason::new(
                ReasonKind::ReachabilityUndecided,
                format!(
                    "X_init is contractible in X_cstr, so Theorem 2 does not apply, but {why}; try a finer cell"
                ),
            ));
            claims.extend(init_claim);
            if goal_ok {
                claims.push(goal_claim);
            }
        }
        (Init::Contractible(c), _) => {
            report.verdict = Verdict::NoObstruction;
            report.required_modes = Some(1);
            let how = match c {
                Claim3::Lifted { lift_time, .. } => format!(
                    "X_init is contractible in X_cstr: its tube up to t = {lift_time} and its convex cover there are free, so it slides up and shrinks"
                ),
                _ => "X_init is convex and inside X_cstr, so it is contractible".to_string(),
            };
            report.reasons.push(Reason::new(
                ReasonKind::NoObstruction,
                format!(
                    "{how}, so Theorem 2 does not apply; every cell X_init or X_goal may meet is free and in one component of free cells"
                ),
            ));
            claims.extend(init_claim);
            if goal_ok {
                claims.push(goal_claim);
            }
        }
        (Init::Undecided(why), _) => {
            report.reasons.push(Reason::new(
                ReasonKind::InitUndecided,
                format!("the contractibility of X_init is undecided: {why}"),
            ));
            if goal_ok {
                claims.push(goal_claim);
            }
        }
    }
    finish(p, report, claims, Some(g), vec![], timings, all)
}

fn extent_words(p: &Problem3, e: Extent) -> String {
    match (e, p.third) {
        (Extent::Whole, Third::Heading) => "every heading".into(),
        (Extent::Whole, Third::Time) => "all times".into(),
        (Extent::At(t), _) => format!("the slice t = {t}"),
        (Extent::Interval([a, b]), _) => format!("headings [{a}, {b}]"),
    }
}

/// Is every start joined to the goal inside X_cstr? As in the plane: every
/// cell that may meet X_init or X_goal is `Free`, and all of them lie in one
/// component of `Free` cells (a path through closed free cells, not a
/// trajectory: time need not increase along it).
fn reachable3(p: &Problem3, g: &Grid3) -> Result<(), String> {
    let labels = g.free_components();
    let tol = p.tolerance();
    let mut comp = None;
    for set in [&p.init, &p.goal] {
        let [a, b] = p.extent_range(set.extent);
        let bb = set.shape.bbox();
        let lo = |v: f64, o: f64, h: f64| ((v - o) / h).floor().max(0.0) as usize;
        let (i0, j0) = (lo(bb.lo[0], g.lo[0], g.h[0]), lo(bb.lo[1], g.lo[1], g.h[1]));
        let (i1, j1) = (
            lo(bb.hi[0], g.lo[0], g.h[0]).min(g.n[0] - 1),
            lo(bb.hi[1], g.lo[1], g.h[1]).min(g.n[1] - 1),
        );
        for k in 0..g.n[2] {
            let cb = g.cell_box(0, 0, k);
            if cb.hi[2] < a || cb.lo[2] > b {
                continue;
            }
            for j in j0.saturating_sub(1)..=(j1 + 1).min(g.n[1] - 1) {
                for i in i0.saturating_sub(1)..=(i1 + 1).min(g.n[0] - 1) {
                    let c = g.cell_box(i, j, k);
                    if set.shape.dist_box(&c.plane()) > tol {
                        continue;
                    }
                    let l = labels[i + g.n[0] * (j + g.n[1] * k)];
                    if l == u32::MAX {
                        return Err(
                            "X_init or X_goal comes too close to an obstacle to prove the goal reachable"
                                .into(),
                        );
                    }
                    match comp {
                        None => comp = Some(l),
                        Some(c0) if c0 != l => {
                            return Err(
                                "the goal could not be shown reachable from every start".into()
                            );
                        }
                        _ => {}
                    }
                }
            }
        }
    }
    Ok(())
}

/// What was found about X_init.
enum Init {
    Noncontractible(Claim3, Witness3),
    Contractible(Claim3),
    Undecided(String),
}

fn init_contractibility(p: &Problem3) -> Init {
    let convex = Claim3::Convex {
        id: "init-contractible".into(),
        set: Set::Init,
    };
    if check_claim3(p, &convex).is_ok() {
        return Init::Contractible(convex);
    }
    match p.third {
        Third::Heading => match heading_witness(p) {
            Some(found) => found,
            None => Init::Undecided(match p.init.extent {
                Extent::Whole => {
                    "no point of X_init was found whose whole heading circle is certainly free"
                        .into()
                }
                _ => format!(
                    "X_init is a {} times a heading interval; only convex shapes are proved contractible there",
                    p.init.shape.kind()
                ),
            }),
        },
        Third::Time => {
            let Extent::At(t0) = p.init.extent else {
                return Init::Undecided(
                    "X_init spans all times; linking and lifting need X_init in one time slice (at_time)".into(),
                );
            };
            let link = linking_witness(p, t0);
            if let Ok(found) = link {
                return found;
            }
            if let Some(lift) = lift_witness(p, t0) {
                return Init::Contractible(lift);
            }
            Init::Undecided(match link {
                Err(why) => format!("no linking witness ({why}), and no lift of X_init shrinks it"),
                Ok(_) => unreachable!("returned above"),
            })
        }
    }
}

/// A loop over the whole heading circle at one point of X_init.
fn heading_witness(p: &Problem3) -> Option<Init> {
    if p.init.extent != Extent::Whole {
        return None;
    }
    let period = p.period()?;
    let tol = p.tolerance();
    let mut cands = p.init.shape.defining_points();
    cands.push(p.init.shape.bbox().center());
    const N: usize = 16;
    for c in cands {
        if !k3::shape_holds_segment(&p.init.shape, c, c, tol) {
            continue;
        }
        let pts: Vec<P3> = (0..N)
            .map(|k| [c[0], c[1], p.lo[2] + period * k as f64 / N as f64])
            .collect();
        if let Ok(degree) = k3::check_heading_loop(p, &pts) {
            let claim = Claim3::HeadingLoop {
                id: "init-noncontractible".into(),
                loop_pts: pts.clone(),
                degree,
            };
            return Some(Init::Noncontractible(
                claim,
                Witness3::HeadingDegree {
                    loop_pts: pts,
                    degree,
                },
            ));
        }
    }
    None
}

/// The plane problem of the slice t = t0: each obstacle that exists then,
/// moved to its place at t0. Its topology finds the loop and the point the
/// linking witness needs (the checker re-checks them in three axes).
fn slice_problem(p: &Problem3, t0: f64) -> Option<Problem> {
    let radius = match p.footprint {
        Footprint3::Point => 0.0,
        Footprint3::Disc(r) => r,
        Footprint3::Polygon { .. } => return None,
    };
    let obstacles = p
        .obstacles
        .iter()
        .filter(|o| o.alive(t0, t0).is_some())
        .map(|o| spec::Obstacle {
            name: o.name.clone(),
            shape: o.shape.translated(o.motion.offset(t0)),
        })
        .collect();
    Some(Problem {
        name: p.name.clone(),
        description: None,
        axes: [p.axes[0].clone(), p.axes[1].clone()],
        bounds: p.plane(),
        cell: p.cell[0].min(p.cell[1]),
        footprint_radius: radius,
        obstacles,
        map: None,
        init: p.init.shape.clone(),
        goal: p.init.shape.clone(),
        dynamics: None,
        train: None,
        source: spec::Source {
            path: p.source.path.clone(),
            text: p.source.text.clone(),
            sha256: p.source.sha256.clone(),
            map_path: None,
            map_sha256: None,
            init_span: p.source.init_span.clone(),
            goal_span: p.source.goal_span.clone(),
            obstacle_spans: vec![],
            cell_span: 0..0,
        },
    })
}

/// A loop of X_init in its slice around a point of an obstacle, and that
/// point carried along by the obstacle's motion until it leaves the box
/// (sigma), both ways in time.
fn linking_witness(p: &Problem3, t0: f64) -> Result<Init, String> {
    let mut slice = slice_problem(p, t0)
        .ok_or("a polygon footprint does not reduce to a plane slice".to_string())?;
    // the plane analysis is cheap: refine its cell until it decides
    let mut found = Err(String::new());
    for _ in 0..3 {
        let g = crate::grid::rasterize(&slice);
        match super::contractibility(&slice, &g, Set::Init) {
            Contractibility::Noncontractible(w) => {
                found = Ok(w);
                break;
            }
            Contractibility::Contractible(_) => {
                return Err(format!("X_init is contractible in the slice t = {t0}"));
            }
            Contractibility::Undecided(why) => {
                found = Err(format!(
                    "in the slice t = {t0} at cell {}: {why}",
                    slice.cell
                ));
                slice.cell /= 2.0;
            }
        }
    }
    let w = found?;
    let ob = p
        .obstacles
        .iter()
        .find(|o| o.name == w.obstacle)
        .ok_or(format!(
            "the point lies in `{}`, not a moving obstacle",
            w.obstacle
        ))?;
    let o0 = ob.motion.offset(t0);
    let rel = [w.point[0] - o0[0], w.point[1] - o0[1]];
    let at = |t: f64| -> P3 {
        let o = ob.motion.offset(t);
        [rel[0] + o[0], rel[1] + o[1], t]
    };
    let outside = |v: P3| (0..3).any(|a| v[a] <= p.lo[a] || v[a] >= p.hi[a]);
    let q0 = [w.point[0], w.point[1], t0];
    // the times of sigma's vertices beyond t0 (upward, or downward), up to
    // the first vertex outside the open box
    // the step in time of a hand-over into a wall
    let dt = 0.5 * p.cell[2];
    let walk = |times: Vec<f64>, dir: &str, sign: f64| -> Result<Vec<P3>, String> {
        let mut out = Vec::new();
        for t in times {
            let v = at(t);
            out.push(v);
            if outside(v) {
                return Ok(out);
            }
        }
        // where the obstacle stops (or stays) inside the box, another one
        // that holds that point may carry sigma out: straight to a side of
        // the box while time moves on by dt (e.g. a person who walks into a wall)
        if let Some(&v) = out.last() {
            let t = (v[2] + sign * dt).clamp(p.lo[2], p.hi[2]);
            let sides = [
                [p.lo[0], v[1], t],
                [p.hi[0], v[1], t],
                [v[0], p.lo[1], t],
                [v[0], p.hi[1], t],
            ];
            for w in sides {
                let (a, b) = if sign > 0.0 { (v, w) } else { (w, v) };
                if t != v[2] && k3::sigma_segment_in_viol(p, a, b).is_ok() {
                    out.push(w);
                    return Ok(out);
                }
            }
        }
        Err(format!(
            "`{}` does not leave the box {dir} from t = {t0} while it exists, and no obstacle holding it there reaches the box's side",
            ob.name
        ))
    };
    let need_up = t0 < p.hi[2];
    let need_down = !outside(q0) || !need_up;
    let mut sigma = Vec::new();
    if need_down {
        let end = ob.exists.map_or(p.lo[2], |[e0, _]| e0.max(p.lo[2]));
        let mut times = ob.motion.breaks(end, t0);
        times.reverse();
        times.push(end);
        times.retain(|&t| t < t0);
        let mut below = walk(times, "downward", -1.0)?;
        below.reverse();
        sigma = below;
    }
    sigma.push(q0);
    if need_up {
        let end = ob.exists.map_or(p.hi[2], |[_, e1]| e1.min(p.hi[2]));
        let mut times = ob.motion.breaks(t0, end);
        times.push(end);
        times.retain(|&t| t > t0);
        sigma.extend(walk(times, "upward", 1.0)?);
    }
    let claim = Claim3::LinkingLoop {
        id: "init-noncontractible".into(),
        loop_pts: w.loop_pts.clone(),
        at_time: t0,
        point: w.point,
        winding: w.winding,
        sigma: sigma.clone(),
    };
    check_claim3(p, &claim).map_err(|e| format!("the witness did not check: {e}"))?;
    Ok(Init::Noncontractible(
        claim,
        Witness3::Linking {
            loop_pts: w.loop_pts,
            at_time: t0,
            point: w.point,
            winding: w.winding,
            obstacle: w.obstacle,
            sigma,
        },
    ))
}

/// A lift of X_init to a time where its convex cover is free: the slice
/// itself, just after each obstacle stops existing, and the top of the box.
fn lift_witness(p: &Problem3, t0: f64) -> Option<Claim3> {
    let top = p.hi[2];
    let mut times = vec![t0];
    for ob in &p.obstacles {
        if let Some([_, e1]) = ob.exists
            && t0 <= e1
            && e1 < top
        {
            times.push(e1 + (0.5 * p.cell[2]).min(0.5 * (top - e1)));
        }
    }
    times.push(top);
    times.sort_by(f64::total_cmp);
    times.dedup();
    times.into_iter().find_map(|t1| {
        let c = Claim3::Lifted {
            id: "init-contractible".into(),
            set: Set::Init,
            lift_time: t1,
        };
        check_claim3(p, &c).is_ok().then_some(c)
    })
}

/// The certificate, checked once more by the independent checker: a
/// verdict whose proof it rejects is not reported.
fn finish(
    p: &Problem3,
    mut report: Report3,
    claims: Vec<Claim3>,
    grid: Option<Grid3>,
    outside: Vec<(Set, String)>,
    mut timings: BTreeMap<String, f64>,
    all: Instant,
) -> Analysis3 {
    timings.insert("total".into(), ms(all));
    report.timings_ms = timings;
    let cert = make_cert(p, &report, claims);
    let outcome = check3(p, &cert);
    let cert = super::checked_or_withdrawn(
        cert,
        outcome,
        &mut report.verdict,
        &mut report.required_modes,
        &mut report.reasons,
    );
    Analysis3 {
        report,
        certificate: cert,
        grid,
        outside,
    }
}

fn make_cert(p: &Problem3, r: &Report3, claims: Vec<Claim3>) -> Certificate3 {
    Envelope::new(
        SpecRef {
            path: p.source.path.to_string_lossy().into_owned(),
            sha256: p.source.sha256.clone(),
            map_sha256: None,
        },
        Some(3),
        r.verdict,
        r.reasons.first().map(|x| x.kind),
        r.required_modes,
        p.tolerance(),
        claims,
    )
}
