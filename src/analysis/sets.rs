//! The topology stage's decision: contractibility of X_init and X_goal
//! (with witnesses), reachability of the goal, and what they prove without
//! the class analysis (Theorem 2, `goal-unreachable`).

use super::{Decision, Reason, ReasonKind, SetReport, Verdict, WitnessReport};
use crate::certificate::{self, Claim, Method, Set, rect_arr};
use crate::geometry::{Aabb, Shape};
use crate::grid::{Cstr, Grid, Member};
use crate::spec::{Dynamics, Problem};
use crate::topology::{self, Contractibility, Proof, Witness, label::Labels};

/// Contractibility of X_init or X_goal: exact for curves, grid-based for regions.
pub fn contractibility(p: &Problem, g: &Grid, which: Set) -> Contractibility {
    let s = match which {
        Set::Init => &p.init,
        Set::Goal => &p.goal,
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
        for (c, r) in m.closed_pixels(&bb).into_iter().flatten() {
            if m.is_obstacle(c, r) {
                cands.push((m.pixel_center(c, r), "map".into()));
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
pub fn unreachable_claim(p: &Problem, g: &Grid, free: &Labels) -> Option<Claim> {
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

/// What topology decides: the verdict, or that the class analysis decides.
pub enum TopologyDecision<'a> {
    Decided(Box<Decision>),
    /// No obstruction from topology, the goal is reachable from every
    /// start, and the spec has dynamics: the classes of trajectories decide.
    Classes(&'a Dynamics),
}

/// The verdict of the topology stage, from its findings: an unreachable
/// start (`infeasible`), Theorem 2 (`continuous-infeasible`), an undecided
/// set or reachability (`inconclusive`), or no obstruction (without
/// `[dynamics]`). The contractibility claims come last, after any class
/// claims the pipeline adds.
pub fn decide_topology<'a>(
    p: &'a Problem,
    g: &Grid,
    unreachable: Option<Claim>,
    ic: &Contractibility,
    gc: &Contractibility,
) -> TopologyDecision<'a> {
    if let Some(claim) = unreachable {
        let Claim::Unreachable { start, .. } = &claim else {
            unreachable!("unreachable_claim makes Unreachable claims")
        };
        let detail = format!(
            "the start {start:?} lies in a part of the free space that X_goal does not meet: no trajectory of any policy reaches the goal from there"
        );
        return TopologyDecision::Decided(Box::new(Decision::new(
            Verdict::Infeasible,
            None,
            Reason::new(ReasonKind::GoalUnreachable, detail),
            vec![claim],
        )));
    }
    let finer = g.h / 2.0;
    let undecided = |kind, detail: String| {
        Decision::new(
            Verdict::Inconclusive,
            None,
            Reason::new(kind, detail),
            set_claims(ic, gc),
        )
    };
    let dec = match (ic, gc) {
        (Contractibility::Noncontractible(w), Contractibility::Contractible(_)) => {
            theorem_2(w, set_claims(ic, gc))
        }
        (Contractibility::Noncontractible(_), Contractibility::Undecided(why)) => undecided(
            ReasonKind::GoalUndecided,
            format!(
                "X_init is noncontractible, but the contractibility of X_goal is undecided at cell {}: {why}; try --cell {finer}",
                g.h
            ),
        ),
        (Contractibility::Undecided(why), _) => undecided(
            ReasonKind::InitUndecided,
            format!(
                "the contractibility of X_init is undecided at cell {}: {why}; try --cell {finer}",
                g.h
            ),
        ),
        _ => match (reachable(g), &p.dynamics) {
            (Err(why), _) => undecided(
                ReasonKind::ReachabilityUndecided,
                format!(
                    "no topological obstruction was found, but {why} at cell {}; try --cell {finer}",
                    g.h
                ),
            ),
            (Ok(()), Some(d)) => return TopologyDecision::Classes(d),
            (Ok(()), None) => {
                let why = match ic {
                    Contractibility::Contractible(_) => {
                        "X_init is contractible, so Theorem 2 does not apply"
                    }
                    _ => "X_init is noncontractible, but so is X_goal, so Theorem 2 does not apply",
                };
                Decision::new(
                    Verdict::NoObstruction,
                    Some(1),
                    Reason::new(ReasonKind::NoObstruction, why),
                    set_claims(ic, gc),
                )
            }
        },
    };
    TopologyDecision::Decided(Box::new(dec))
}

/// X_init winds around an obstacle (`w`) and X_goal is contractible.
fn theorem_2(w: &Witness, claims: Vec<Claim>) -> Decision {
    let detail = format!(
        "X_init contains a loop that winds {} time{} around obstacle `{}` and X_goal is contractible, so every continuous policy violates a constraint or misses the goal from some start (Theorem 2); at least 2 policy modes are needed",
        w.winding.abs(),
        if w.winding.abs() == 1 { "" } else { "s" },
        w.obstacle
    );
    Decision::new(
        Verdict::ContinuousInfeasible,
        Some(2),
        Reason::new(ReasonKind::Theorem2, detail),
        claims,
    )
}

/// The claims of the two sets' contractibility (none where undecided).
pub fn set_claims(ic: &Contractibility, gc: &Contractibility) -> Vec<Claim> {
    [(ic, Set::Init), (gc, Set::Goal)]
        .into_iter()
        .filter_map(|(c, set)| claim_of(c, set))
        .collect()
}

fn method_of(proof: &Proof) -> Method {
    match proof {
        Proof::OpenCurve => Method::OpenCurve,
        Proof::LoopWindsZero => Method::LoopWindsZero,
        Proof::Rects(_) => Method::Rectangles,
    }
}

pub fn set_report(c: &Contractibility) -> SetReport {
    match c {
        Contractibility::Contractible(proof) => SetReport {
            contractible: Some(true),
            witness: None,
            proof: Some(method_of(proof)),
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

pub fn claim_of(c: &Contractibility, set: Set) -> Option<Claim> {
    match c {
        Contractibility::Contractible(proof) => Some(Claim::Contractible {
            id: format!("{set}-contractible"),
            set,
            method: method_of(proof),
            rects: match proof {
                Proof::Rects(r) => r.iter().map(rect_arr).collect(),
                _ => vec![],
            },
        }),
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
