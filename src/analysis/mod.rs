//! The verifier: from a [`Problem`] to a verdict, the report and the
//! certificate. Every certified claim is re-checked with
//! [`certificate::check_claim`] before it is used, so a claim the
//! independent checker would reject never reaches a verdict.

mod report;

pub use report::{Reason, Report, SetReport, TopologyReport, Verdict, WitnessReport};

use crate::certificate::{self, Certificate, Claim, SpecRef, rect_arr};
use crate::classes::{self, Status};
use crate::geometry::{Aabb, Shape};
use crate::grid::{self, Cstr, Grid, Member};
use crate::spec::Dynamics;
use crate::spec::Problem;
use crate::topology::{self, Contractibility, Proof, Which, Witness, label::Labels};
use std::collections::BTreeMap;
use std::time::Instant;

/// Everything the verifier found.
pub struct Analysis {
    pub report: Report,
    pub certificate: Certificate,
    pub grid: Option<Grid>,
    pub init: Option<Contractibility>,
    pub goal: Option<Contractibility>,
    /// The class analysis, when [dynamics] was analyzed.
    pub classes: Option<ClassOutcome>,
}

/// The class stage's result.
#[derive(Debug, Clone)]
pub enum ClassOutcome {
    Done(Box<classes::Analysis>),
    Skipped(String),
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Contractibility of X_init or X_goal: exact for curves, grid-based for regions.
pub fn contractibility(p: &Problem, g: &Grid, which: Which) -> Contractibility {
    let s = match which {
        Which::Init => &p.init,
        Which::Goal => &p.goal,
    };
    match s {
        Shape::Point(_) | Shape::Segment(..) | Shape::Polyline(_) => {
            Contractibility::Contractible(Proof::OpenCurve)
        }
        Shape::Loop(pts) => match certificate::loop_winds_zero(p, pts) {
            Ok(()) => Contractibility::Contractible(Proof::LoopWindsZero),
            Err(_) => loop_witness(p, pts),
        },
        _ => topology::region_contractibility(p, g, which),
    }
}

/// The witness for a loop-shaped set: the loop itself and a violation point
/// it winds around.
fn loop_witness(p: &Problem, pts: &[[f64; 2]]) -> Contractibility {
    use crate::geometry::{Winding, winding_number};
    let mut cands: Vec<([f64; 2], String)> = Vec::new();
    for ob in &p.obstacles {
        for q in ob.shape.defining_points() {
            cands.push((q, ob.name.clone()));
        }
    }
    if let Some(m) = &p.map {
        let mut bb = Aabb::empty();
        pts.iter().for_each(|q| bb.add(*q));
        if let (Some((c0, c1)), Some((r0, r1))) = (
            m.closed_range(0, bb.lo[0], bb.hi[0]),
            m.closed_range(1, bb.lo[1], bb.hi[1]),
        ) {
            for r in r0..=r1 {
                for c in c0..=c1 {
                    if m.is_obstacle(c, r) {
                        cands.push((m.pixel_center(c, r), "map".into()));
                    }
                }
            }
        }
    }
    for (q, name) in cands {
        if let Winding::Number(w) = winding_number(pts, q)
            && w != 0
            && p.violation_at(q).is_some()
        {
            return Contractibility::Noncontractible(Witness {
                loop_pts: pts.to_vec(),
                point: q,
                winding: w,
                obstacle: name,
                raw_vertices: pts.len(),
            });
        }
    }
    Contractibility::Undecided(
        "the loop winds around an obstacle but no point of it is certainly in X_viol".into(),
    )
}

/// Part of X_init certainly in a component of the outer approximation of
/// X_cstr that X_goal cannot meet: the proof of `goal-unreachable`.
fn unreachable_claim(p: &Problem, g: &Grid, free: &Labels) -> Option<Claim> {
    let mut goal_comps: Vec<u32> = Vec::new();
    for j in 0..g.ny {
        for i in 0..g.nx {
            if g.goal(i, j) != Member::Out
                && let Some(c) = free.component_at(i as i64, j as i64)
                && !goal_comps.contains(&c)
            {
                goal_comps.push(c);
            }
        }
    }
    for start in p.init.defining_points() {
        let Some((i, j)) = g.cell_of(start) else {
            continue;
        };
        let Some(c) = free.component_at(i as i64, j as i64) else {
            continue;
        };
        if goal_comps.contains(&c) {
            continue;
        }
        let runs = free.runs_of(c);
        let region = topology::merge_runs(g, &runs);
        // walls: Blocked cells 8-adjacent to the component
        let mut wall_runs: Vec<(i64, i64, i64)> = Vec::new();
        let mut mark = std::collections::BTreeSet::new();
        for &(j, a, b) in &runs {
            for jj in j - 1..=j + 1 {
                for ii in a - 1..=b + 1 {
                    if ii < 0 || jj < 0 || ii as usize >= g.nx || jj as usize >= g.ny {
                        continue;
                    }
                    if g.cstr(ii as usize, jj as usize) == Cstr::Blocked {
                        mark.insert((jj, ii));
                    }
                }
            }
        }
        let mut it = mark.into_iter().peekable();
        while let Some((j, i)) = it.next() {
            let mut end = i;
            while let Some(&(j2, i2)) = it.peek() {
                if j2 == j && i2 == end + 1 {
                    end = i2;
                    it.next();
                } else {
                    break;
                }
            }
            wall_runs.push((j, i, end));
        }
        // split wall runs so each rectangle lies in one obstacle (check per cell run)
        let walls: Vec<Aabb> = split_walls(p, g, &wall_runs);
        let claim = Claim::Unreachable {
            id: "goal-unreachable".into(),
            start,
            region: region.iter().map(rect_arr).collect(),
            walls: walls.iter().map(rect_arr).collect(),
        };
        if certificate::check_claim(p, &claim).is_ok() {
            return Some(claim);
        }
    }
    None
}

/// Cuts runs of Blocked cells into rectangles that each lie in X_viol as a
/// whole (one obstacle or map pixels), greedily from the left.
fn split_walls(p: &Problem, g: &Grid, runs: &[(i64, i64, i64)]) -> Vec<Aabb> {
    let mut out = Vec::new();
    for &(j, a, b) in runs {
        let mut s = a;
        while s <= b {
            let mut e = s;
            let cell = |i0: i64, i1: i64| {
                let lo = g.cell_box(i0 as usize, j as usize).lo;
                let hi = g.cell_box(i1 as usize, j as usize).hi;
                Aabb::new(lo, hi)
            };
            while e < b && p.box_violation(&cell(s, e + 1)).is_some() {
                e += 1;
            }
            out.push(cell(s, e));
            s = e + 1;
        }
    }
    out
}

/// Is every start joined to the goal inside X_cstr? Proved when every cell
/// that may meet X_init or X_goal is `Free` and all of them lie in one
/// 8-component of `Free` cells (closed cells touching at a corner share it,
/// and every closed `Free` cell lies in X_cstr).
fn reachable(g: &Grid) -> Result<(), String> {
    use crate::topology::label::{Window, label};
    let w = Window {
        x0: 0,
        y0: 0,
        w: g.nx,
        h: g.ny,
    };
    let free = label(w, true, |i, j| g.cstr(i as usize, j as usize) == Cstr::Free);
    let mut comp: Option<u32> = None;
    for j in 0..g.ny {
        for i in 0..g.nx {
            if g.init(i, j) == Member::Out && g.goal(i, j) == Member::Out {
                continue;
            }
            let Some(c) = free.component_at(i as i64, j as i64) else {
                return Err(
                    "X_init or X_goal comes too close to an obstacle to prove the goal reachable"
                        .into(),
                );
            };
            match comp {
                None => comp = Some(c),
                Some(c0) if c0 != c => {
                    return Err("the goal could not be shown reachable from every start".into());
                }
                _ => {}
            }
        }
    }
    Ok(())
}

fn set_report(c: &Contractibility) -> SetReport {
    match c {
        Contractibility::Contractible(proof) => SetReport {
            contractible: Some(true),
            witness: None,
            proof: Some(
                match proof {
                    Proof::OpenCurve => "open-curve",
                    Proof::LoopWindsZero => "loop-winds-zero",
                    Proof::Rects(_) => "rectangles",
                }
                .into(),
            ),
            undecided: None,
        },
        Contractibility::Noncontractible(w) => SetReport {
            contractible: Some(false),
            witness: Some(WitnessReport {
                loop_pts: w.loop_pts.clone(),
                point: w.point,
                winding: w.winding,
                obstacle: w.obstacle.clone(),
                raw_vertices: w.raw_vertices,
            }),
            proof: None,
            undecided: None,
        },
        Contractibility::Undecided(why) => SetReport {
            contractible: None,
            witness: None,
            proof: None,
            undecided: Some(why.clone()),
        },
    }
}

fn claim_of(c: &Contractibility, which: Which) -> Option<Claim> {
    let set = which.name().to_string();
    match c {
        Contractibility::Contractible(proof) => {
            let (method, rects) = match proof {
                Proof::OpenCurve => ("open-curve", vec![]),
                Proof::LoopWindsZero => ("loop-winds-zero", vec![]),
                Proof::Rects(r) => ("rectangles", r.iter().map(rect_arr).collect()),
            };
            Some(Claim::Contractible {
                id: format!("{set}-contractible"),
                set,
                method: method.into(),
                rects,
            })
        }
        Contractibility::Noncontractible(w) => Some(Claim::Noncontractible {
            id: format!("{set}-noncontractible"),
            set,
            loop_pts: w.loop_pts.clone(),
            point: w.point,
            winding: w.winding,
            obstacle: w.obstacle.clone(),
        }),
        Contractibility::Undecided(_) => None,
    }
}

/// Runs the whole verification.
pub fn verify(p: &Problem) -> Analysis {
    verify_with(p, &Options::default())
}

/// Knobs of the analysis (CLI flags).
#[derive(Debug, Clone)]
pub struct Options {
    /// Beyond this many classes the verdict is `inconclusive`.
    pub max_classes: usize,
    /// Starts in the coarse sweep along X_init.
    pub coarse_starts: usize,
    /// Bisection tolerance along the control axis, as a fraction of the cell.
    pub bisect_cells: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_classes: 64,
            coarse_starts: 21,
            bisect_cells: 0.1,
        }
    }
}

/// Runs the whole verification with options.
pub fn verify_with(p: &Problem, opts: &Options) -> Analysis {
    let t_all = Instant::now();
    let mut timings = BTreeMap::new();
    let tol = p.tolerance();
    let mut claims = Vec::new();
    let mut reasons = Vec::new();
    let mut class_data: Option<ClassOutcome> = None;

    // membership: X_init and X_goal inside X_cstr (exact geometry)
    let t = Instant::now();
    let mut invalid = Vec::new();
    for which in [Which::Init, Which::Goal] {
        let claim = Claim::InsideCstr {
            id: format!("{}-inside-cstr", which.name()),
            set: which.name().into(),
        };
        match certificate::check_claim(p, &claim) {
            Ok(()) => claims.push(claim),
            Err(why) => invalid.push(format!("X_{} is not inside X_cstr: {why}", which.name())),
        }
    }
    timings.insert("membership".to_string(), ms(t));
    let mut report = Report::new(p, tol);
    if !invalid.is_empty() {
        report.verdict = Verdict::InvalidSpec;
        for d in invalid {
            reasons.push(Reason {
                kind: "overlap".into(),
                detail: d,
            });
        }
        report.reasons = reasons;
        timings.insert("total".into(), ms(t_all));
        report.timings_ms = timings;
        let certificate = make_cert(p, &report, vec![]);
        return Analysis {
            report,
            certificate,
            grid: None,
            init: None,
            goal: None,
            classes: None,
        };
    }

    let t = Instant::now();
    let g = grid::rasterize(p);
    timings.insert("rasterize".into(), ms(t));

    let t = Instant::now();
    let free = topology::free_labels(&g);
    let betti = topology::betti(&g, &free);
    timings.insert("topology".into(), ms(t));
    let counts = g.cstr_counts();
    report.topology = TopologyReport {
        cells: [g.nx, g.ny],
        cell: g.h,
        components: betti.components,
        holes: betti.holes,
        free_cells: counts[0],
        mixed_cells: counts[1],
        blocked_cells: counts[2],
    };

    let t = Instant::now();
    let unreachable = unreachable_claim(p, &g, &free);
    timings.insert("reachability".into(), ms(t));

    let t = Instant::now();
    let mut ic = contractibility(p, &g, Which::Init);
    let mut gc = contractibility(p, &g, Which::Goal);
    // self-check every claim with the independent checker before use
    for (c, which) in [(&mut ic, Which::Init), (&mut gc, Which::Goal)] {
        if let Some(claim) = claim_of(c, which)
            && let Err(why) = certificate::check_claim(p, &claim)
        {
            *c = Contractibility::Undecided(format!(
                "the grid suggested a proof that exact geometry rejects ({why})"
            ));
        }
    }
    timings.insert("contractibility".into(), ms(t));
    report.init = set_report(&ic);
    report.goal = set_report(&gc);

    let finer = g.h / 2.0;
    if let Some(claim) = unreachable {
        if let Claim::Unreachable { start, .. } = &claim {
            reasons.push(Reason {
                kind: "goal-unreachable".into(),
                detail: format!(
                    "the start {:?} lies in a part of the free space that X_goal does not meet: no trajectory of any policy reaches the goal from there",
                    start
                ),
            });
        }
        claims.push(claim);
        report.verdict = Verdict::Infeasible;
        report.required_modes = None;
    } else {
        match (&ic, &gc) {
            (Contractibility::Noncontractible(w), Contractibility::Contractible(_)) => {
                report.verdict = Verdict::ContinuousInfeasible;
                report.required_modes = Some(2);
                reasons.push(Reason {
                    kind: "theorem-2".into(),
                    detail: format!(
                        "X_init contains a loop that winds {} time{} around obstacle `{}` and X_goal is contractible, so every continuous policy violates a constraint or misses the goal from some start (Theorem 2); at least 2 policy modes are needed",
                        w.winding.abs(),
                        if w.winding.abs() == 1 { "" } else { "s" },
                        w.obstacle
                    ),
                });
            }
            (Contractibility::Noncontractible(_), Contractibility::Undecided(why)) => {
                report.verdict = Verdict::Inconclusive;
                reasons.push(Reason {
                    kind: "goal-undecided".into(),
                    detail: format!("X_init is noncontractible, but the contractibility of X_goal is undecided at cell {}: {why}; try --cell {finer}", g.h),
                });
            }
            (Contractibility::Undecided(why), _) => {
                report.verdict = Verdict::Inconclusive;
                reasons.push(Reason {
                    kind: "init-undecided".into(),
                    detail: format!("the contractibility of X_init is undecided at cell {}: {why}; try --cell {finer}", g.h),
                });
            }
            _ => {
                if let Err(why) = reachable(&g) {
                    report.verdict = Verdict::Inconclusive;
                    reasons.push(Reason {
                        kind: "reachability-undecided".into(),
                        detail: format!("no topological obstruction was found, but {why} at cell {}; try --cell {finer}", g.h),
                    });
                } else if let Some(d) = &p.dynamics {
                    let t = Instant::now();
                    class_data = Some(match &p.init {
                        Shape::Union(parts) => union_classes(
                            p,
                            d,
                            &g,
                            opts,
                            parts,
                            &mut report,
                            &mut reasons,
                            &mut claims,
                        ),
                        _ => set_classes(p, d, &g, opts, &mut report, &mut reasons, &mut claims),
                    });
                    timings.insert("classes".into(), ms(t));
                } else {
                    report.verdict = Verdict::NoObstruction;
                    report.required_modes = Some(1);
                    let why = match (&ic, &gc) {
                        (Contractibility::Contractible(_), _) => {
                            "X_init is contractible, so Theorem 2 does not apply"
                        }
                        _ => {
                            "X_init is noncontractible, but so is X_goal, so Theorem 2 does not apply"
                        }
                    };
                    reasons.push(Reason {
                        kind: "no-obstruction".into(),
                        detail: why.into(),
                    });
                }
            }
        }
        for (c, which) in [(&ic, Which::Init), (&gc, Which::Goal)] {
            if let Some(cl) = claim_of(c, which) {
                claims.push(cl);
            }
        }
    }
    report.reasons = reasons;
    timings.insert("total".into(), ms(t_all));
    report.timings_ms = timings;
    let mut certificate = make_cert(p, &report, claims);
    // the whole certificate goes through the independent checker once more:
    // a verdict whose proof it would reject is not reported
    if let certificate::CheckOutcome::Invalid { claim, why } = certificate::check(p, &certificate) {
        report.verdict = Verdict::Inconclusive;
        report.required_modes = None;
        report.reasons.insert(
            0,
            Reason {
                kind: "self-check-failed".into(),
                detail: format!("claim `{claim}` did not re-check ({why})"),
            },
        );
        certificate = make_cert(p, &report, vec![]);
    }
    Analysis {
        report,
        certificate,
        grid: Some(g),
        init: Some(ic),
        goal: Some(gc),
        classes: class_data,
    }
}

fn make_cert(p: &Problem, r: &Report, claims: Vec<Claim>) -> Certificate {
    Certificate {
        schema: certificate::SCHEMA.into(),
        schema_version: certificate::SCHEMA_VERSION,
        tool_version: env!("CARGO_PKG_VERSION").into(),
        spec: SpecRef {
            path: p.source.path.to_string_lossy().into_owned(),
            sha256: p.source.sha256.clone(),
            map_sha256: p.source.map_sha256.clone(),
        },
        verdict: r.verdict.as_str().into(),
        reason: r.reasons.first().map(|x| x.kind.clone()),
        required_modes: r.required_modes,
        tolerance: p.tolerance(),
        claims,
    }
}

fn record_class_stats(report: &mut Report, outcome: &ClassOutcome, class_ms: f64) {
    if let ClassOutcome::Done(a) = outcome {
        let mut st = serde_json::json!({
            "starts": a.samples.len(),
            "classes": a.sides.len(),
            "solves": a.solves,
            "solves_per_s": a.solves as f64 / (class_ms / 1e3).max(1e-9),
        });
        if let Some(gr) = &a.graph {
            st["graph"] = serde_json::json!({
                "columns": gr.columns,
                "intervals": gr.intervals,
                "edges": gr.edges,
                "sources": gr.sources,
                "sinks": gr.sinks,
                "paths": u64::try_from(gr.classes.paths).unwrap_or(u64::MAX),
                "homotopy_classes": gr.classes.classes.len(),
                "ms": gr.ms,
            });
        }
        report.class_stats = Some(st);
    }
}

/// A segment of X_init across the control axis: (progress p0, lo, hi).
pub type Slice = (f64, f64, f64);

pub use crate::kernel::starts::is_sliced_region;

/// For a region X_init (rect, polygon, disc, annulus) with `[dynamics]`: the slices
/// the class analysis looks at, nearest the obstacles first (the end of the
/// region the progress runs toward), then the middle, then the far end; at
/// each, the longest piece of the line `progress = p0` inside the region,
/// pulled in from the region's boundary so that it lies inside with margin
/// (the certificate checker tests exactly that). `None` when X_init is not a
/// region; an empty list when no slice fits.
pub fn init_slices(p: &Problem, d: &Dynamics, cell: f64) -> Option<Vec<Slice>> {
    let (pa, ca) = (d.progress_axis, 1 - d.progress_axis);
    let chords = |p0: f64| -> Vec<(f64, f64)> {
        match &p.init {
            Shape::Rect { region, .. } | Shape::Polygon(region) => {
                let mut xs: Vec<f64> = region
                    .edges()
                    .filter(|(u, v)| (u[pa] <= p0) != (v[pa] <= p0))
                    .map(|(u, v)| u[ca] + (p0 - u[pa]) / (v[pa] - u[pa]) * (v[ca] - u[ca]))
                    .collect();
                xs.sort_by(f64::total_cmp);
                xs.chunks_exact(2).map(|c| (c[0], c[1])).collect()
            }
            Shape::Disc { center, radius } => {
                let off = p0 - center[pa];
                let h2 = radius * radius - off * off;
                if h2 > 0.0 {
                    vec![(center[ca] - h2.sqrt(), center[ca] + h2.sqrt())]
                } else {
                    vec![]
                }
            }
            Shape::Annulus {
                center,
                inner,
                outer,
            } => {
                // one chord past the hole, two beside it
                let off = p0 - center[pa];
                let (o2, i2) = (outer * outer - off * off, inner * inner - off * off);
                let c = center[ca];
                if o2 <= 0.0 {
                    vec![]
                } else if i2 <= 0.0 {
                    vec![(c - o2.sqrt(), c + o2.sqrt())]
                } else {
                    vec![
                        (c - o2.sqrt(), c - i2.sqrt()),
                        (c + i2.sqrt(), c + o2.sqrt()),
                    ]
                }
            }
            _ => vec![],
        }
    };
    if !is_sliced_region(&p.init) {
        return None;
    }
    let b = p.init.bbox();
    let (lo, hi) = (b.lo[pa], b.hi[pa]);
    let inset = cell.min(0.25 * (hi - lo));
    let (near, far) = if d.progress_rate >= 0.0 {
        (hi - inset, lo + inset)
    } else {
        (lo + inset, hi - inset)
    };
    let tol = p.tolerance();
    let margin = 4.0 * tol;
    let mut out: Vec<Slice> = Vec::new();
    for p0 in [near, 0.5 * (lo + hi), far] {
        if out.iter().any(|s| s.0 == p0) {
            continue;
        }
        // the longest chord, pulled in until it lies inside with margin (a
        // chord near a curved or slanted boundary needs more than the margin
        // along itself: double the pull up to a quarter of its length)
        let inside = |a: f64, b: f64| {
            p.init
                .contains_segment(classes::pt(d, p0, a), classes::pt(d, p0, b), tol)
        };
        let best = chords(p0)
            .into_iter()
            .filter(|(a, b)| b - a > 2.0 * margin)
            .max_by(|x, y| (x.1 - x.0).total_cmp(&(y.1 - y.0)))
            .and_then(|(a, b)| {
                let mut m = margin;
                while m <= 0.25 * (b - a) {
                    if inside(a + m, b - m) {
                        return Some((a + m, b - m));
                    }
                    m *= 2.0;
                }
                None
            });
        if let Some((a, b)) = best {
            out.push((p0, a, b));
        }
    }
    Some(out)
}

/// The class analysis of a point, curve or region X_init (by slices).
fn set_classes(
    p: &Problem,
    d: &Dynamics,
    g: &Grid,
    opts: &Options,
    report: &mut Report,
    reasons: &mut Vec<Reason>,
    claims: &mut Vec<Claim>,
) -> ClassOutcome {
    match init_slices(p, d, g.h) {
        None => {
            let t = Instant::now();
            let outcome = class_stage(p, d, g, opts, None);
            record_class_stats(report, &outcome, ms(t));
            apply_classes(p, d, outcome, report, reasons, claims)
        }
        Some(slices) => region_classes(p, d, g, opts, &slices, report, reasons, claims),
    }
}

/// How strong an obstruction a verdict is: no policy at all, then no
/// continuous one, then no optimal continuous one.
fn strength(v: Verdict) -> u8 {
    match v {
        Verdict::Infeasible => 3,
        Verdict::ContinuousInfeasible => 2,
        Verdict::ContinuousSuboptimal => 1,
        _ => 0,
    }
}

/// What one connected part of X_init (a slice of a region, a member of a
/// union) gave, analyzed on copies of the report so far.
struct Part {
    /// Where it is, in words, for the part list of an `inconclusive`.
    name: String,
    /// Put before the detail of each reason it added, when it decides.
    context: String,
    report: Report,
    reasons: Vec<Reason>,
    claims: Vec<Claim>,
    outcome: ClassOutcome,
}

/// No part had an obstruction: the parts' names and the last outcome.
struct NoPartDecides {
    names: Vec<String>,
    last: Option<ClassOutcome>,
}

/// Each connected part of X_init is a subset of it, and a continuous policy
/// on X_init is one on the part, so an obstruction on a part holds for
/// X_init: the strongest one decides (no policy at all, then no continuous
/// one, then no optimal continuous one; the first part on ties), with its
/// reasons set in context.
fn strongest_part(
    parts: Vec<Part>,
    report: &mut Report,
    reasons: &mut Vec<Reason>,
    claims: &mut Vec<Claim>,
) -> Result<ClassOutcome, Box<NoPartDecides>> {
    let mut best: Option<(u8, Part)> = None;
    let mut names = Vec::new();
    let mut last = None;
    for mut part in parts {
        let k = strength(part.report.verdict);
        if k > 0 && best.as_ref().is_none_or(|b| k > b.0) {
            for reason in part.reasons.iter_mut().skip(reasons.len()) {
                reason.detail = format!("{}: {}", part.context, reason.detail);
            }
            best = Some((k, part));
            continue;
        }
        names.push(part.name);
        last = Some(part.outcome);
    }
    match best {
        Some((_, part)) => {
            *report = part.report;
            *reasons = part.reasons;
            *claims = part.claims;
            Ok(part.outcome)
        }
        None => Err(Box::new(NoPartDecides { names, last })),
    }
}

/// The class analysis of a union X_init, member by member
/// ([`strongest_part`]); the deciding member's walls claim names it, and
/// `check` then takes it as X_init. Without an obstruction on any member
/// the verdict is `inconclusive`: members that meet may together force what
/// none forces alone.
#[allow(clippy::too_many_arguments)]
fn union_classes(
    p: &Problem,
    d: &Dynamics,
    g: &Grid,
    opts: &Options,
    members: &[Shape],
    report: &mut Report,
    reasons: &mut Vec<Reason>,
    claims: &mut Vec<Claim>,
) -> ClassOutcome {
    let parts = members
        .iter()
        .enumerate()
        .map(|(j, shape)| {
            let member = Problem {
                init: shape.clone(),
                ..p.clone()
            };
            let (mut r, mut why, mut cl) = (report.clone(), reasons.clone(), claims.clone());
            let outcome = set_classes(&member, d, g, opts, &mut r, &mut why, &mut cl);
            for c in cl.iter_mut() {
                if let Claim::Walls { member, .. } = c {
                    *member = Some(j);
                }
            }
            let name = format!("member {j} (a {})", shape.kind());
            let said = why
                .get(reasons.len())
                .map_or(String::new(), |x| format!(": {}", x.kind));
            Part {
                context: format!("on {name} of the union X_init (connected, so what no continuous policy can do there it cannot do on X_init)"),
                name: format!("{name}{said}"),
                report: r,
                reasons: why,
                claims: cl,
                outcome,
            }
        })
        .collect();
    let NoPartDecides { names: seen, last } = match strongest_part(parts, report, reasons, claims) {
        Ok(outcome) => return outcome,
        Err(e) => *e,
    };
    report.verdict = Verdict::Inconclusive;
    report.required_modes = None;
    reasons.push(Reason {
        kind: "union-members".into(),
        detail: format!(
            "no obstruction on any member of the union X_init analyzed alone ({}); members that meet may together force one, which this version does not analyze",
            seen.join("; ")
        ),
    });
    last.unwrap_or_else(|| ClassOutcome::Skipped("the union X_init has no members".into()))
}

/// The class analysis of a region X_init, slice by slice
/// ([`strongest_part`]; a region whose far end cannot reach the goal in
/// time is `infeasible` even when its near end is only class-disjoint).
/// Without an obstruction on a slice the verdict is `inconclusive`: a slice
/// without one says nothing about the rest of the region.
#[allow(clippy::too_many_arguments)]
fn region_classes(
    p: &Problem,
    d: &Dynamics,
    g: &Grid,
    opts: &Options,
    slices: &[Slice],
    report: &mut Report,
    reasons: &mut Vec<Reason>,
    claims: &mut Vec<Claim>,
) -> ClassOutcome {
    let axis = |i: usize| p.axes[i].as_str();
    let (pa, ca) = (d.progress_axis, 1 - d.progress_axis);
    let parts = slices
        .iter()
        .map(|&(p0, lo, hi)| {
            let t = Instant::now();
            let outcome = class_stage(p, d, g, opts, Some((p0, lo, hi)));
            let (mut r, mut why, mut cl) = (report.clone(), reasons.clone(), claims.clone());
            record_class_stats(&mut r, &outcome, ms(t));
            let outcome = apply_classes(p, d, outcome, &mut r, &mut why, &mut cl);
            let slice = format!(
                "{}0 = {p0:.3}, {} in [{lo:.3}, {hi:.3}]",
                axis(pa),
                axis(ca)
            );
            Part {
                context: format!(
                    "on the slice {slice} of the X_init {} (a connected part of X_init, so what no continuous policy can do there it cannot do on X_init)",
                    p.init.kind()
                ),
                name: slice,
                report: r,
                reasons: why,
                claims: cl,
                outcome,
            }
        })
        .collect();
    let NoPartDecides { names: seen, last } = match strongest_part(parts, report, reasons, claims) {
        Ok(outcome) => return outcome,
        Err(e) => *e,
    };
    report.verdict = Verdict::Inconclusive;
    report.required_modes = None;
    reasons.push(Reason {
        kind: "region-slices".into(),
        detail: if seen.is_empty() {
            format!(
                "no slice across the control axis fits inside the X_init {} with margin",
                p.init.kind()
            )
        } else {
            format!(
                "no obstruction on the slices of the X_init {} analyzed ({}); a region is decided here only by an obstruction on one of its slices",
                p.init.kind(),
                seen.join("; ")
            )
        },
    });
    last.unwrap_or_else(|| {
        ClassOutcome::Skipped(format!(
            "no slice across the control axis fits inside the X_init {}",
            p.init.kind()
        ))
    })
}

/// Runs the class analysis when X_init is a point, a segment or polyline
/// (across the control axis or slanted), or, given `slice`, on that slice
/// of a region X_init.
fn class_stage(
    p: &Problem,
    d: &Dynamics,
    g: &Grid,
    opts: &Options,
    slice: Option<Slice>,
) -> ClassOutcome {
    let (pa, ca) = (d.progress_axis, 1 - d.progress_axis);
    let pts: Vec<[f64; 2]> = match (&p.init, slice) {
        (_, Some((p0, lo, hi))) => vec![classes::pt(d, p0, lo), classes::pt(d, p0, hi)],
        (Shape::Point(q), None) => vec![*q],
        (Shape::Segment(a, b), None) => vec![*a, *b],
        (Shape::Polyline(v), None) => v.clone(),
        (other, None) => {
            return ClassOutcome::Skipped(format!(
                "the class analysis in this version needs X_init to be a point, segment or polyline, or a rect, polygon, disc or annulus, not a {}",
                other.kind()
            ));
        }
    };
    let n = classes::steps(d);
    for q in &pts {
        let pn = classes::progress_at(d, q[pa], n);
        if pn > p.bounds.hi[pa] || pn < p.bounds.lo[pa] {
            return ClassOutcome::Skipped(format!(
                "progress at the horizon ({pn}) is outside space.bounds"
            ));
        }
    }
    let p0 = pts[0][pa];
    let (cl, pieces, slack) = if pts.iter().all(|q| q[pa] == p0) {
        let lo = pts.iter().map(|q| q[ca]).fold(f64::INFINITY, f64::min);
        let hi = pts.iter().map(|q| q[ca]).fold(f64::NEG_INFINITY, f64::max);
        (
            classes::build(p, d, g, p0),
            vec![classes::StartPiece::across(p0, lo, hi)],
            0.0,
        )
    } else {
        match slanted_pieces(p, d, &pts) {
            Ok((pieces, ahead, behind)) => (
                classes::build_until(p, d, g, ahead, Some(behind)),
                pieces,
                classes::slant_slack(p),
            ),
            Err(why) => return ClassOutcome::Skipped(why),
        }
    };
    // the homotopy classes: source-to-sink paths of the interval graph
    let t = std::time::Instant::now();
    let blocked = crate::topology::blocked_labels(g);
    let graph = match classes::dag::IntervalDag::build(d, g, blocked, &pts) {
        None => None,
        Some(dag) => match dag.classes(p, d, g, opts.max_classes) {
            Ok(c) => Some(Box::new(dag.summary(c, t.elapsed().as_secs_f64() * 1e3))),
            Err(t) => {
                return ClassOutcome::Skipped(format!(
                    "the interval graph has {t}, beyond --max-classes {}",
                    t.max
                ));
            }
        },
    };
    // where the graph shows each hole passed on one side, a hole's walls
    // that do not form one chain need not multiply the classes
    let mut cl = match &graph {
        Some(gr) if gr.classes.one_side_per_hole() => cl.one_chain_per_hole(),
        _ => cl,
    };
    let count_of =
        |cl: &classes::Classes| 1u64.checked_shl(cl.chains.len() as u32).unwrap_or(u64::MAX);
    // too many classes of walls: drop the walls of holes every graph class
    // passes on the same side (they tell no classes apart; fewer walls are
    // sound), e.g. obstacles no start can reach the other side of
    if count_of(&cl) > opts.max_classes as u64
        && let Some(gr) = &graph
    {
        cl = cl.without_holes(&gr.classes.fixed_holes());
    }
    let count = count_of(&cl);
    if count > opts.max_classes as u64 {
        return ClassOutcome::Skipped(format!(
            "{count} classes of walls exceed --max-classes {}",
            opts.max_classes
        ));
    }
    let mut a = classes::sweep_pieces(
        p,
        d,
        g,
        cl,
        &pieces,
        slack,
        opts.coarse_starts,
        g.h * opts.bisect_cells,
    );
    a.graph = graph;
    ClassOutcome::Done(Box::new(a))
}

/// A segment or polyline X_init whose points lie at different progress:
/// its straight pieces in order (each with its end furthest along the
/// progress direction first), and the progress of the vertex furthest along
/// and of the one furthest behind. The walls are cut at the steps of the
/// first and kept where the second also passes them within the horizon, so
/// every start passes every wall (progress is linear along each piece), and
/// one set of classes serves all pieces.
fn slanted_pieces(
    p: &Problem,
    d: &Dynamics,
    pts: &[[f64; 2]],
) -> Result<(Vec<classes::StartPiece>, f64, f64), String> {
    let (pa, ca) = (d.progress_axis, 1 - d.progress_axis);
    let ahead = |q: &[f64; 2]| q[pa] * d.progress_rate.signum();
    let mut pieces = Vec::new();
    for w in pts.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        if a == b {
            return Err("X_init has two equal consecutive points".into());
        }
        let (first, other) = if ahead(a) >= ahead(b) { (a, b) } else { (b, a) };
        pieces.push(classes::StartPiece {
            a: (first[pa], first[ca]),
            b: (other[pa], other[ca]),
        });
    }
    let by = |x: &&[f64; 2], y: &&[f64; 2]| ahead(x).total_cmp(&ahead(y));
    let (Some(front), Some(back)) = (pts.iter().max_by(by), pts.iter().min_by(by)) else {
        return Err("X_init has no points".into());
    };
    let horizon = d.horizon;
    if (front[pa] - back[pa]).abs() >= (d.progress_rate * horizon).abs() {
        return Err(format!(
            "the slanted X_init spans more progress than the horizon covers ({} along {})",
            (front[pa] - back[pa]).abs(),
            p.axes[pa]
        ));
    }
    Ok((pieces, front[pa], back[pa]))
}

/// A start in words: its control value, and its progress when the starts
/// differ in it.
fn fmt_c(p: &Problem, d: &Dynamics, a: &classes::Analysis, (p0, c): (f64, f64)) -> String {
    let ctrl = format!("{}0 = {c:.3}", p.axes[1 - d.progress_axis]);
    if a.slanted {
        format!("{ctrl} ({}0 = {p0:.3})", p.axes[d.progress_axis])
    } else {
        ctrl
    }
}

/// Turns the class analysis into the verdict, reasons, report fields and claims.
fn apply_classes(
    p: &Problem,
    d: &Dynamics,
    outcome: ClassOutcome,
    report: &mut Report,
    reasons: &mut Vec<Reason>,
    claims: &mut Vec<Claim>,
) -> ClassOutcome {
    let a = match &outcome {
        ClassOutcome::Skipped(why) => {
            report.verdict = Verdict::Inconclusive;
            reasons.push(Reason {
                kind: "classes-not-analyzed".into(),
                detail: format!("no topological obstruction; {why}"),
            });
            return outcome;
        }
        ClassOutcome::Done(a) => a,
    };
    let m = a.sides.len();
    let pa = d.progress_axis;
    let point = |(p0, c): (f64, f64)| classes::pt(d, p0, c);
    let labels: Vec<String> = a
        .sides
        .iter()
        .map(|s| classes::class_label(p, d, &a.classes, s))
        .collect();
    // per-class counts
    for (i, label) in labels.iter().enumerate() {
        let count =
            |f: &dyn Fn(&Status) -> bool| a.samples.iter().filter(|s| f(&s.status[i])).count();
        report.classes.push(serde_json::json!({
            "id": i,
            "label": label,
            "sides": a.sides[i],
            "feasible": count(&|x| matches!(x, Status::Feasible(_))),
            "infeasible": count(&|x| matches!(x, Status::Infeasible(_))),
            "undecided": count(&|x| matches!(x, Status::Undecided)),
            "optimal": a.samples.iter().filter(|s| s.optimal() == Some(i)).count(),
        }));
    }
    // the interval graph's homotopy classes each analyzed class stands for
    if let Some(gr) = &a.graph {
        let dc = &gr.classes;
        for (row, ks) in report
            .classes
            .iter_mut()
            .zip(dc.matches(&a.classes, &a.sides))
        {
            row["homotopy_classes"] = ks
                .iter()
                .map(|&k| serde_json::Value::from(dc.label(p, d, &dc.classes[k])))
                .collect();
        }
    }
    report.critical_states = a.critical.iter().map(|&q| point(q)).collect();
    let walls_claim = Claim::Walls {
        id: "walls".into(),
        member: None,
        p0: a.classes.p0,
        walls: a
            .classes
            .walls
            .iter()
            .map(|w| [w.step as f64, w.p, w.lo, w.hi])
            .collect(),
        chains: a.classes.chains.clone(),
    };
    let class_claim = |i: usize, s: &classes::Sample| -> Option<Claim> {
        match &s.status[i] {
            Status::Infeasible(y) => Some(Claim::ClassInfeasible {
                id: format!("class-{i}-infeasible"),
                label: labels[i].clone(),
                sides: a.sides[i].clone(),
                start: point((s.p0, s.c0)),
                ray: y.clone(),
            }),
            _ => None,
        }
    };
    let solves = format!("{} starts x {m} classes", a.samples.len());
    // for every class, one trajectory that shows it feasible (its cheapest)
    let feasible_claims: Vec<Claim> = (0..m)
        .filter_map(|i| {
            let best = a
                .samples
                .iter()
                .filter_map(|s| match &s.status[i] {
                    Status::Feasible(t) => Some((s, t)),
                    _ => None,
                })
                .min_by(|x, y| x.1.cost.total_cmp(&y.1.cost))?;
            Some(Claim::ClassFeasible {
                id: format!("class-{i}-feasible"),
                label: labels[i].clone(),
                sides: a.sides[i].clone(),
                start: point((best.0.p0, best.0.c0)),
                accel: best.1.accel.clone(),
                cost: best.1.cost,
            })
        })
        .collect();
    // a start from which every class is certified infeasible
    if let Some(s) = a
        .samples
        .iter()
        .find(|s| s.status.iter().all(|x| matches!(x, Status::Infeasible(_))))
    {
        report.verdict = Verdict::Infeasible;
        report.required_modes = None;
        reasons.push(Reason {
            kind: "no-class-feasible".into(),
            detail: format!("from the start {} no trajectory of any class reaches the goal safely ({solves} analyzed)", fmt_c(p, d, a, (s.p0, s.c0))),
        });
        claims.push(walls_claim);
        claims.extend((0..m).filter_map(|i| class_claim(i, s)));
        claims.extend(feasible_claims);
        return outcome;
    }
    let witness: Vec<Option<&classes::Sample>> = (0..m)
        .map(|i| {
            a.samples
                .iter()
                .find(|s| matches!(s.status[i], Status::Infeasible(_)))
        })
        .collect();
    // where each class is the only feasible one
    let only: Vec<String> = (0..m)
        .filter_map(|i| {
            let only: Vec<&classes::Sample> = a
                .samples
                .iter()
                .filter(|s| {
                    s.feasible() == vec![i]
                        && (0..m).all(|j| j == i || matches!(s.status[j], Status::Infeasible(_)))
                })
                .collect();
            if only.is_empty() {
                return None;
            }
            let range = |axis: usize, f: &dyn Fn(&classes::Sample) -> f64| {
                let (lo, hi) = only
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |r, s| {
                        (r.0.min(f(s)), r.1.max(f(s)))
                    });
                format!("{} in [{lo:.3}, {hi:.3}]", p.axes[axis])
            };
            let mut at = vec![range(1 - pa, &|s| s.c0)];
            if a.slanted {
                at.insert(0, range(pa, &|s| s.p0));
            }
            Some(format!(
                "starts with {} can only pass as `{}`",
                at.join(" and "),
                labels[i]
            ))
        })
        .collect();
    if witness.iter().all(|w| w.is_some()) && m >= 1 {
        report.verdict = Verdict::ContinuousInfeasible;
        report.required_modes = Some(classes::min_cover(a).unwrap_or(2).max(2) as u32);
        let crit = a
            .critical
            .iter()
            .map(|(_, c)| format!("{c:.3}"))
            .collect::<Vec<_>>()
            .join(", ");
        reasons.push(Reason {
            kind: "class-disjoint".into(),
            detail: format!(
                "no single class of trajectories is feasible from every start: {}; a continuous policy cannot change class along X_init, so it violates a constraint from some start in between (critical {} near {crit}; {solves} analyzed)",
                if only.is_empty() { "every class fails from some start".to_string() } else { only.join("; ") },
                p.axes[1 - pa]
            ),
        });
        claims.push(walls_claim);
        for (i, w) in witness.iter().enumerate() {
            if let Some(s) = w {
                claims.extend(class_claim(i, s));
            }
        }
        claims.extend(feasible_claims);
        return outcome;
    }
    let everywhere: Vec<usize> = (0..m)
        .filter(|&i| {
            a.samples
                .iter()
                .all(|s| matches!(s.status[i], Status::Feasible(_)))
        })
        .collect();
    if everywhere.is_empty() {
        report.verdict = Verdict::Inconclusive;
        reasons.push(Reason {
            kind: "classes-undecided".into(),
            detail: format!(
                "some (start, class) pairs are undecided at cell {}; try a finer --cell",
                p.cell
            ),
        });
        return outcome;
    }
    report.required_modes = Some(1);
    claims.push(walls_claim);
    claims.extend(feasible_claims);
    let opt: Vec<Option<usize>> = a.samples.iter().map(|s| s.optimal()).collect();
    let switches = opt.windows(2).any(|w| w[0] != w[1]);
    if switches {
        // the gap a continuous policy must pay: best single class versus per-start optimum
        let cost = |s: &classes::Sample, i: usize| {
            if let Status::Feasible(t) = &s.status[i] {
                t.cost
            } else {
                f64::INFINITY
            }
        };
        let best = |s: &classes::Sample| {
            s.feasible()
                .iter()
                .map(|&i| cost(s, i))
                .fold(f64::INFINITY, f64::min)
        };
        let gaps: Vec<(usize, f64, f64)> = everywhere
            .iter()
            .map(|&i| {
                let g: Vec<f64> = a.samples.iter().map(|s| cost(s, i) - best(s)).collect();
                (
                    i,
                    g.iter().sum::<f64>() / g.len() as f64,
                    g.iter().cloned().fold(0.0, f64::max),
                )
            })
            .collect();
        let (bi, mean, worst) = gaps
            .iter()
            .cloned()
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap_or((0, 0.0, 0.0));
        report.verdict = Verdict::ContinuousSuboptimal;
        reasons.push(Reason {
            kind: "class-switch".into(),
            detail: format!(
                "every start can pass as `{}`, but the optimal class changes along X_init (near {}): no continuous policy is optimal (Theorem 1); the best single class costs {mean:.4} more on average and {worst:.4} more at worst than the per-start optimum (upper-bound costs from the inner programs)",
                labels[bi],
                a.critical.iter().map(|&q| fmt_c(p, d, a, q)).collect::<Vec<_>>().join(", ")
            ),
        });
        report.gap = Some(serde_json::json!({"class": bi, "mean": mean, "worst": worst}));
    } else if let Some(unseen) = a
        .graph
        .as_ref()
        .map(|gr| gr.classes.unseen(&a.classes))
        .filter(|u| !u.is_empty())
    {
        // the walls cannot tell the sides of an obstacle between two time
        // steps apart, so one analyzed class may hide an obstruction
        report.verdict = Verdict::Inconclusive;
        report.required_modes = None;
        reasons.push(Reason {
            kind: "classes-merged".into(),
            detail: format!(
                "the interval graph has {} homotopy classes, but no wall at a time step meets {} (it lies between two steps of dt = {}), so the convex programs analyze its sides as one class; try a smaller dt",
                a.graph.as_ref().map_or(0, |gr| gr.classes.classes.len()),
                unseen.join(", "),
                d.dt
            ),
        });
    } else {
        report.verdict = Verdict::NoObstruction;
        let best = opt.first().copied().flatten().unwrap_or(everywhere[0]);
        let undecided = a
            .samples
            .iter()
            .map(|s| {
                s.status
                    .iter()
                    .filter(|x| matches!(x, Status::Undecided))
                    .count()
            })
            .sum::<usize>();
        reasons.push(Reason {
            kind: "no-obstruction".into(),
            detail: format!(
                "class `{}` is feasible from every sampled start and optimal among the classes shown feasible there ({solves}; {undecided} pairs undecided): a continuous policy is not ruled out",
                labels[best]
            ),
        });
    }
    outcome
}
