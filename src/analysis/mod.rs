//! The verifier: from a [`Problem`] to a verdict, the report and the
//! certificate. Every certified claim is re-checked with
//! [`certificate::check_claim`] before it is used, so a claim the
//! independent checker would reject never reaches a verdict.

mod report;

pub use report::{Reason, Report, SetReport, TopologyReport, Verdict, WitnessReport};

use crate::certificate::{self, Certificate, Claim, SpecRef, rect_arr};
use crate::geometry::{Aabb, Shape};
use crate::grid::{self, Cstr, Grid, Member};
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
    let t_all = Instant::now();
    let mut timings = BTreeMap::new();
    let tol = p.tolerance();
    let mut claims = Vec::new();
    let mut reasons = Vec::new();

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
                } else if p.dynamics.is_some() {
                    report.verdict = Verdict::Inconclusive;
                    reasons.push(Reason {
                        kind: "classes-not-analyzed".into(),
                        detail: "no topological obstruction (Theorem 2 does not apply), but [dynamics] is given and this version does not yet run the homotopy-class analysis that decides it".into(),
                    });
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
    let certificate = make_cert(p, &report, claims);
    Analysis {
        report,
        certificate,
        grid: Some(g),
        init: Some(ic),
        goal: Some(gc),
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
