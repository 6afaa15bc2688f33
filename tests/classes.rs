//! The class analysis on double-integrator cases with closed-form answers.

mod common;
use common::{Expect, assert_decides};
use std::path::Path;
use topocert::analysis::ReasonKind;
use topocert::analysis::{Verdict, verify};
use topocert::classes::{Status, check_trajectory, simulate};
use topocert::spec::{LoadOptions, load_bytes};

/// Loads spec text as if from `name`.
fn load(name: &str, text: &str) -> topocert::spec::Problem {
    load_bytes(Path::new(name), text.as_bytes(), &LoadOptions::default()).expect("spec")
}

/// The standard gate of these tests: an obstacle over x in [3, 4], y in [0, 5];
/// progress x = t (rate 1); starts at x = 0 with y0 in [lo, hi], at rest,
/// |a| <= 1. Passing below needs y(3) = y0 - 4.5 < 0 at best: feasible iff y0 < 4.5.
fn standard_gate(lo: f64, hi: f64) -> String {
    gate(3.0, 0.0, 5.0, lo, hi, 0.0, false)
}

/// The class analysis of a gate spec and the indices of its classes below
/// and above the gate.
fn gate_classes(a: &topocert::analysis::Analysis) -> (&topocert::classes::Analysis, usize, usize) {
    let Some(topocert::analysis::ClassOutcome::Done(cl)) = &a.classes else {
        panic!("class analysis ran")
    };
    let below = cl
        .sides
        .iter()
        .position(|s| s == &vec![false])
        .expect("below class");
    (cl, below, 1 - below)
}

#[test]
fn certified_boundaries_bracket_the_closed_form_threshold() {
    let p = load("gate.toml", &standard_gate(3.0, 6.0));
    let a = verify(&p);
    let (cl, below, above) = gate_classes(&a);
    let feasible: Vec<f64> = cl
        .samples
        .iter()
        .filter(|s| matches!(s.status[below], Status::Feasible(_)))
        .map(|s| s.c0)
        .collect();
    let infeasible: Vec<f64> = cl
        .samples
        .iter()
        .filter(|s| matches!(s.status[below], Status::Infeasible(_)))
        .map(|s| s.c0)
        .collect();
    assert!(!feasible.is_empty() && !infeasible.is_empty());
    let fmax = feasible.iter().cloned().fold(f64::MIN, f64::max);
    let imin = infeasible.iter().cloned().fold(f64::MAX, f64::min);
    // sound on both sides of the true threshold 4.5 ...
    assert!(
        fmax < 4.5,
        "inner-feasible start {fmax} beyond the threshold"
    );
    assert!(
        imin > 4.5,
        "outer-infeasible start {imin} below the threshold"
    );
    // ... and tight within the discretization (a few steps' worth)
    assert!(imin - fmax < 0.8, "bracket [{fmax}, {imin}]");
    // passing above works from every start
    assert!(
        cl.samples
            .iter()
            .all(|s| matches!(s.status[above], Status::Feasible(_)))
    );
    // one class everywhere, the optimal one switches: suboptimal, not infeasible
    let e = Expect {
        verdict: Verdict::ContinuousSuboptimal,
        modes: Some(1),
        kind: ReasonKind::ClassSwitch,
        detail: &[],
    };
    assert_decides(&p, &a, &e);
}

#[test]
fn inner_solutions_resimulated_densely_never_touch_the_obstacle() {
    let p = load("gate.toml", &standard_gate(3.0, 6.0));
    let d = p.dynamics.clone().expect("dynamics");
    let a = verify(&p);
    let Some(topocert::analysis::ClassOutcome::Done(cl)) = &a.classes else {
        panic!("class analysis ran")
    };
    let mut checked = 0;
    for s in &cl.samples {
        for st in &s.status {
            if let Status::Feasible(t) = st {
                assert!(check_trajectory(&p, &d, 0.0, t.c0, &t.accel).is_ok());
                let (c, v) = simulate(&d, t.c0, &t.accel);
                for k in 0..t.accel.len() {
                    for j in 0..=50 {
                        let tau = d.dt * j as f64 / 50.0;
                        let y = c[k] + v[k] * tau + 0.5 * t.accel[k] * tau * tau;
                        let x = (k as f64 * d.dt) + tau;
                        let inside = (3.0..=4.0).contains(&x) && (0.0..=5.0).contains(&y);
                        assert!(
                            !inside,
                            "trajectory from {} touches the gate at ({x}, {y})",
                            t.c0
                        );
                    }
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 10);
}

#[test]
fn mirroring_the_spec_mirrors_the_classes() {
    let p = load("g.toml", &standard_gate(3.0, 6.0));
    let q = load("m.toml", &gate(3.0, 0.0, 5.0, 3.0, 6.0, 0.0, true));
    let (a, b) = (verify(&p), verify(&q));
    assert_eq!(a.report.verdict, b.report.verdict);
    let count = |r: &topocert::analysis::Report, side: bool| {
        r.classes
            .iter()
            .find(|c| c.sides[0] == side)
            .map(|c| (c.feasible, c.infeasible))
    };
    assert_eq!(count(&a.report, false), count(&b.report, true));
    assert_eq!(count(&a.report, true), count(&b.report, false));
}

#[test]
fn an_unavoidable_wall_is_infeasible_from_every_class() {
    // the gate spans the whole reachable band: y0 in [0.5, 1] cannot go around
    let p = load("w.toml", &gate(3.0, -8.5, 8.5, 0.5, 1.0, 0.0, false));
    let e = Expect {
        verdict: Verdict::Infeasible,
        modes: None,
        kind: ReasonKind::NoClassFeasible,
        detail: &[],
    };
    assert_decides(&p, &verify(&p), &e);
}

/// A gate over x in [x0, x0 + 1], y in [y_lo, y_hi], starts y0 in [s_lo, s_hi];
/// the whole spec shifted by `shift` along y, or mirrored (y -> -y) when `flip`.
fn gate(x0: f64, y_lo: f64, y_hi: f64, s_lo: f64, s_hi: f64, shift: f64, flip: bool) -> String {
    let f = |y: f64| if flip { -y } else { y } + shift;
    let (glo, ghi) = (f(y_lo).min(f(y_hi)), f(y_lo).max(f(y_hi)));
    let (ilo, ihi) = (f(s_lo), f(s_hi));
    format!(
        r#"version = 1
name = "gate"
[space]
axes = ["x", "y"]
bounds = [[0.0, 6.5], [{}, {}]]
cell = 0.05
[[obstacles]]
kind = "rect"
center = [{}, {}]
size = [1.0, {}]
[init]
kind = "segment"
from = [0.0, {ilo}]
to = [0.0, {ihi}]
[goal]
kind = "rect"
center = [6.0, {}]
size = [0.4, 19.0]
[dynamics]
model = "double-integrator"
progress_axis = "x"
progress_rate = 1.0
control_axis = "y"
initial_velocity = 0.0
accel_bounds = [-1.0, 1.0]
dt = 0.1
horizon = 6.0
reference = {}
"#,
        -10.0 + shift,
        10.0 + shift,
        x0 + 0.5,
        0.5 * (glo + ghi),
        ghi - glo,
        shift,
        shift
    )
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 5, ..Default::default() })]

    #[test]
    fn translating_along_the_control_axis_or_mirroring_keeps_the_verdict(
        x0 in 2.5..3.5f64, y_lo in -1.0..1.0f64, h in 2.0..5.0f64, k in -20i32..20,
    ) {
        let (s_lo, s_hi) = (y_lo - 1.0, y_lo + h + 1.0);
        let base = gate(x0, y_lo, y_lo + h, s_lo, s_hi, 0.0, false);
        let moved = gate(x0, y_lo, y_lo + h, s_lo, s_hi, k as f64 * 0.05, false);
        let mirrored = gate(x0, y_lo, y_lo + h, s_lo, s_hi, 0.0, true);
        let (a, b, c) = (verify(&load("g.toml", &base)), verify(&load("g.toml", &moved)), verify(&load("g.toml", &mirrored)));
        proptest::prop_assert_eq!(a.report.verdict, b.report.verdict);
        proptest::prop_assert_eq!(a.report.verdict, c.report.verdict);
        proptest::prop_assert_eq!(a.report.required_modes, b.report.required_modes);
        proptest::prop_assert_eq!(a.report.required_modes, c.report.required_modes);
        // the interval graph's homotopy classes: as many, and mirrored sides
        let graph = |an: &topocert::analysis::Analysis, flip: bool| {
            let Some(topocert::analysis::ClassOutcome::Done(cl)) = &an.classes else { return None };
            let gr = cl.graph.as_ref()?;
            let mut sides: Vec<Vec<u8>> = gr.classes.classes.iter()
                .map(|sig| sig.iter().map(|x| if flip { 3 - x.1 } else { x.1 }).collect())
                .collect();
            sides.sort();
            Some((gr.classes.paths, sides))
        };
        let ga = graph(&a, false);
        proptest::prop_assert!(ga.as_ref().is_some_and(|g| g.1.len() == 2), "{:?}", ga);
        proptest::prop_assert_eq!(&ga, &graph(&b, false));
        proptest::prop_assert_eq!(&ga, &graph(&c, true));
        // where each class is certified impossible moves with the spec (the
        // optimal-class switch is a cost comparison and may move with noise)
        let bounds = |an: &topocert::analysis::Analysis, shift: f64, flip: bool| -> Vec<(bool, Option<(f64, f64)>)> {
            let Some(topocert::analysis::ClassOutcome::Done(cl)) = &an.classes else { return vec![] };
            let mut v: Vec<(bool, Option<(f64, f64)>)> = (0..cl.sides.len())
                .map(|i| {
                    let xs: Vec<f64> = cl
                        .samples
                        .iter()
                        .filter(|s| matches!(s.status[i], Status::Infeasible(_)))
                        .map(|s| if flip { -(s.c0 - shift) } else { s.c0 - shift })
                        .collect();
                    let r = (!xs.is_empty()).then(|| {
                        (xs.iter().cloned().fold(f64::MAX, f64::min), xs.iter().cloned().fold(f64::MIN, f64::max))
                    });
                    (cl.sides[i][0] != flip, r)
                })
                .collect();
            v.sort_by_key(|x| x.0);
            v
        };
        let ba = bounds(&a, 0.0, false);
        for other in [bounds(&b, k as f64 * 0.05, false), bounds(&c, 0.0, true)] {
            proptest::prop_assert_eq!(ba.len(), other.len());
            for (x, y) in ba.iter().zip(&other) {
                proptest::prop_assert_eq!(x.0, y.0);
                match (x.1, y.1) {
                    (Some(p), Some(q)) => proptest::prop_assert!(
                        (p.0 - q.0).abs() <= 0.011 && (p.1 - q.1).abs() <= 0.011,
                        "{:?} vs {:?}", ba, other
                    ),
                    (None, None) => {}
                    _ => proptest::prop_assert!(false, "{:?} vs {:?}", ba, other),
                }
            }
        }
    }

    #[test]
    fn refining_the_cell_never_flips_a_certified_class_verdict(x0 in 2.5..3.5f64, y_lo in -1.0..1.0f64, h in 2.0..5.0f64) {
        let text = gate(x0, y_lo, y_lo + h, y_lo - 1.0, y_lo + h + 1.0, 0.0, false);
        let coarse = load_bytes(Path::new("g.toml"), text.as_bytes(), &LoadOptions { cell: Some(0.1), ..Default::default() }).expect("spec");
        let fine = load_bytes(Path::new("g.toml"), text.as_bytes(), &LoadOptions { cell: Some(0.05), ..Default::default() }).expect("spec");
        let (a, b) = (verify(&coarse), verify(&fine));
        let certified = |v: Verdict| matches!(v, Verdict::ContinuousInfeasible | Verdict::Infeasible);
        if certified(a.report.verdict) {
            proptest::prop_assert!(!matches!(b.report.verdict, Verdict::NoObstruction | Verdict::ContinuousSuboptimal), "{:?} then {:?}", a.report.verdict, b.report.verdict);
        }
        if certified(b.report.verdict) {
            proptest::prop_assert!(!matches!(a.report.verdict, Verdict::NoObstruction | Verdict::ContinuousSuboptimal));
        }
    }
}

/// The gate of `gate(3, 0, 5, ..)` with a rectangular X_init: x in [0.1, 0.4],
/// y0 in [lo, hi], and the goal widened to x in [5.5, 6.5] so that every
/// start of the box is at the goal's progress at T = 6.
fn gate_region(lo: f64, hi: f64) -> String {
    gate_region_of(lo, hi, false)
}

/// `gate_region`, or its mirror image (y -> -y) when `flip`.
fn gate_region_of(lo: f64, hi: f64, flip: bool) -> String {
    let seg = gate(3.0, 0.0, 5.0, lo, hi, 0.0, flip);
    let from = seg.find("[init]").expect("init");
    let to = seg.find("[goal]").expect("goal");
    let centre = if flip {
        -0.5 * (lo + hi)
    } else {
        0.5 * (lo + hi)
    };
    let goal = seg[to..].replace("size = [0.4, 19.0]", "size = [1.0, 19.0]");
    assert_ne!(goal, seg[to..], "the goal is widened");
    format!(
        "{}[init]\nkind = \"rect\"\ncenter = [0.25, {}]\nsize = [0.3, {}]\n{}",
        &seg[..from],
        centre,
        hi - lo,
        goal
    )
}

/// The claim `topocert check`'s library form rejects in the certificate for
/// `p`, and why (panics when it accepts).
fn rejection(
    p: &topocert::spec::Problem,
    cert: &topocert::certificate::Certificate,
) -> (String, String) {
    match topocert::certificate::check(p, cert) {
        topocert::certificate::CheckOutcome::Invalid { claim, why, .. } => (claim, why),
        other => panic!("accepted: {other:?}"),
    }
}

/// The starts of a certificate's class-infeasible claims.
fn infeasible_starts(cert: &topocert::certificate::Certificate) -> Vec<[f64; 2]> {
    cert.claims
        .iter()
        .filter_map(|c| match c {
            topocert::certificate::Claim::ClassInfeasible { start, .. } => Some(*start),
            _ => None,
        })
        .collect()
}

/// The certificate with its walls claim naming union member `j`.
fn with_member(
    cert: &topocert::certificate::Certificate,
    j: usize,
) -> topocert::certificate::Certificate {
    let mut c = cert.clone();
    for claim in c.claims.iter_mut() {
        if let topocert::certificate::Claim::Walls { member, .. } = claim {
            *member = Some(j);
        }
    }
    c
}

/// Does `topocert check`'s library form accept the certificate for `p`?
fn checks(p: &topocert::spec::Problem, cert: &topocert::certificate::Certificate) -> bool {
    matches!(
        topocert::certificate::check(p, cert),
        topocert::certificate::CheckOutcome::Valid { .. }
    )
}

/// A region spec decided with reason `kind` on the slice nearest the
/// gate (x0 = 0.35).
fn on_the_near_slice(verdict: Verdict, modes: Option<u32>, kind: ReasonKind) -> Expect<'static> {
    Expect {
        verdict,
        modes,
        kind,
        detail: &["on the slice x0 = 0.350"],
    }
}

#[test]
fn a_region_whose_far_end_cannot_reach_the_goal_in_time_is_infeasible() {
    // the gate's own goal, x in [5.8, 6.2] at T = 6: starts with x0 > 0.2
    // are at x = x0 + 6 > 6.2 when the horizon ends, so from them no
    // trajectory of any kind ends in X_goal, and the outer LP says so
    let narrow = gate_region(-1.0, 6.0).replace("size = [1.0, 19.0]", "size = [0.4, 19.0]");
    let p = load("gate-late.toml", &narrow);
    let a = verify(&p);
    let e = on_the_near_slice(Verdict::Infeasible, None, ReasonKind::NoClassFeasible);
    assert_decides(&p, &a, &e);
    // the same certificate against the widened goal no longer checks: the
    // rays relied on the goal being out of reach
    let wide = load("gate-region.toml", &gate_region(-1.0, 6.0));
    assert!(!checks(&wide, &a.certificate));
}

#[test]
fn a_region_of_starts_is_certified_on_a_slice_across_the_control_axis() {
    // the slice nearest the gate is x0 = 0.35 (one cell in from the
    // region's end): 2.65 s to the gate, so passing below needs
    // y0 < 2.65^2 / 2 = 3.51 and passing above y0 > 5 - 3.51 = 1.49
    let p = load("gate-region.toml", &gate_region(-1.0, 6.0));
    let a = verify(&p);
    let e = on_the_near_slice(
        Verdict::ContinuousInfeasible,
        Some(2),
        ReasonKind::ClassDisjoint,
    );
    assert_decides(&p, &a, &e);
    let crit: Vec<f64> = a.report.critical_states.iter().map(|q| q[1]).collect();
    let x0 = a.report.critical_states[0][0];
    assert!((x0 - 0.35).abs() < 1e-9, "slice at {x0}");
    assert!(a.report.critical_states.iter().all(|q| q[0] == x0));
    for truth in [1.49, 3.51] {
        assert!(
            crit.iter().any(|c| (c - truth).abs() < 0.8),
            "no critical state near {truth}: {crit:?}"
        );
    }
    // the certificate re-checks, starts inside the region and joined in it
    assert!(checks(&p, &a.certificate));
    // a start moved off the slice, or out of the region, is rejected
    for (dx, dy) in [(0.01, 0.0), (0.0, 3.0)] {
        let mut cert = a.certificate.clone();
        let moved = cert.claims.iter_mut().find_map(|c| match c {
            topocert::certificate::Claim::ClassInfeasible { start, .. } if start[1] > 4.0 => {
                start[0] += dx;
                start[1] += dy;
                Some(())
            }
            _ => None,
        });
        assert!(moved.is_some());
        assert!(!checks(&p, &cert), "moved by ({dx}, {dy})");
    }
}

#[test]
fn a_region_without_obstruction_on_its_slices_is_inconclusive_not_cleared() {
    // every start can only pass below, from every slice: with a segment this
    // is no-obstruction, but a slice says nothing about the rest of a region
    let seg = load("gate.toml", &gate(3.0, 0.0, 5.0, -3.0, -2.0, 0.0, false));
    assert_eq!(verify(&seg).report.verdict, Verdict::NoObstruction);
    let p = load("gate-region.toml", &gate_region(-3.0, -2.0));
    let e = Expect {
        verdict: Verdict::Inconclusive,
        modes: None,
        kind: ReasonKind::RegionSlices,
        detail: &["x0 = 0.350", "x0 = 0.150"],
    };
    assert_decides(&p, &verify(&p), &e);
}

#[test]
fn the_checker_wants_the_starts_of_a_region_joined_inside_it() {
    let p = load("gate-region.toml", &gate_region(-1.0, 6.0));
    let a = verify(&p);
    assert_eq!(a.report.verdict, Verdict::ContinuousInfeasible);
    // the same starts in a region with a notch across the slice at
    // y in [2.4, 2.6]: every claimed start still lies inside, but the
    // segment joining them does not, so no path in X_init is shown
    let notched = gate_region(-1.0, 6.0).replace(
        "kind = \"rect\"\ncenter = [0.25, 2.5]\nsize = [0.3, 7]",
        "kind = \"polygon\"\npoints = [[0.1, -1.0], [0.4, -1.0], [0.4, 2.4], [0.3, 2.4], [0.3, 2.6], [0.4, 2.6], [0.4, 6.0], [0.1, 6.0]]",
    );
    assert!(notched.contains("polygon"), "{notched}");
    let q = load("gate-notched.toml", &notched);
    let (claim, why) = rejection(&q, &a.certificate);
    assert_eq!(claim, "verdict");
    assert!(why.contains("joining the starts leaves X_init"), "{why}");
}

#[test]
fn mirroring_a_region_spec_mirrors_its_verdict_and_critical_states() {
    let a = verify(&load("gate-region.toml", &gate_region_of(-1.0, 6.0, false)));
    let b = verify(&load("gate-mirror.toml", &gate_region_of(-1.0, 6.0, true)));
    assert_eq!(a.report.verdict, Verdict::ContinuousInfeasible);
    assert_eq!(a.report.verdict, b.report.verdict);
    assert_eq!(a.report.required_modes, b.report.required_modes);
    let mut ya: Vec<f64> = a.report.critical_states.iter().map(|q| q[1]).collect();
    let mut yb: Vec<f64> = b.report.critical_states.iter().map(|q| -q[1]).collect();
    ya.sort_by(f64::total_cmp);
    yb.sort_by(f64::total_cmp);
    assert_eq!(ya.len(), yb.len(), "{ya:?} vs {yb:?}");
    for (u, v) in ya.iter().zip(&yb) {
        assert!((u - v).abs() < 0.02, "{ya:?} vs mirrored {yb:?}");
    }
    assert!(checks(
        &load("gate-mirror.toml", &gate_region_of(-1.0, 6.0, true)),
        &b.certificate
    ));
}

/// The standard gate with a slanted segment of starts from (0.2, -1) to
/// (0, 6), and the goal widened to x in [5.5, 6.5] so that every start is
/// well inside the goal's progress at T = 6.
fn slanted_gate() -> String {
    standard_gate(-1.0, 6.0)
        .replace("from = [0.0, -1]", "from = [0.2, -1]")
        .replace("size = [0.4, 19.0]", "size = [1.0, 19.0]")
}

/// Verifies a gate spec whose starts lie at progress `x0_of(y0)` and checks
/// it against the closed form at every sampled start: from (x0, y0) at rest
/// with |a| <= 1 the gate's front x = 3 is 3 - x0 seconds away, so below
/// needs y0 < (3 - x0)^2 / 2 and above y0 > 5 - that. Asserts the verdict
/// (class-disjoint, 2 modes), every inner-feasible and outer-infeasible
/// sample on the right side of its own threshold, the critical states on
/// X_init and near each of `thresholds`.
fn assert_gate_closed_form(
    p: &topocert::spec::Problem,
    on_init: impl Fn([f64; 2]) -> bool,
    thresholds: &[[f64; 2]],
) -> topocert::analysis::Analysis {
    let d = p.dynamics.clone().expect("dynamics");
    let a = verify(p);
    assert_eq!(
        a.report.verdict,
        Verdict::ContinuousInfeasible,
        "{:?}",
        a.report.reasons
    );
    assert_eq!(a.report.required_modes, Some(2));
    let (cl, below, above) = gate_classes(&a);
    let reach = |x0: f64| 0.5 * (3.0 - x0) * (3.0 - x0);
    let mut decided = [0usize; 4];
    for s in &cl.samples {
        assert!(on_init([s.p0, s.c0]), "start ({}, {})", s.p0, s.c0);
        let r = reach(s.p0);
        match &s.status[below] {
            Status::Feasible(t) => {
                assert!(s.c0 < r, "below feasible from y0 = {} > {r}", s.c0);
                assert!(check_trajectory(p, &d, s.p0, s.c0, &t.accel).is_ok());
                decided[0] += 1;
            }
            Status::Infeasible(_) => {
                assert!(
                    s.c0 > r,
                    "below certified impossible from y0 = {} < {r}",
                    s.c0
                );
                decided[1] += 1;
            }
            Status::Undecided => {}
            Status::Dominated(_) => panic!("a dominated pair where the optimum changes"),
        }
        match &s.status[above] {
            Status::Feasible(_) => {
                assert!(s.c0 > 5.0 - r, "above feasible from y0 = {}", s.c0);
                decided[2] += 1;
            }
            Status::Infeasible(_) => {
                assert!(
                    s.c0 < 5.0 - r,
                    "above certified impossible from y0 = {}",
                    s.c0
                );
                decided[3] += 1;
            }
            Status::Undecided => {}
            Status::Dominated(_) => panic!("a dominated pair where the optimum changes"),
        }
    }
    assert!(decided.iter().all(|&n| n >= 3), "{decided:?}");
    let crit = &a.report.critical_states;
    for truth in thresholds {
        assert!(
            crit.iter()
                .any(|c| (c[0] - truth[0]).hypot(c[1] - truth[1]) < 0.8),
            "no critical state near {truth:?}: {crit:?}"
        );
    }
    for q in crit {
        assert!(on_init(*q), "{q:?}");
    }
    a
}

/// Is `q` within 1e-9 of the start segment or polyline x0 = `x0_of(y0)`?
fn on_curve(x0_of: impl Fn(f64) -> f64) -> impl Fn([f64; 2]) -> bool {
    move |q| (q[0] - x0_of(q[1])).abs() < 1e-9
}

#[test]
fn a_v_shaped_polyline_of_starts_is_decided_across_its_two_pieces() {
    // starts from (0.2, -1) to (0, 2.5) to (0.2, 6): neither straight piece
    // alone has both classes ruled out (the lower one only rules out
    // passing above, the upper one only passing below), the polyline does
    let text = slanted_gate().replace(
        "kind = \"segment\"\nfrom = [0.2, -1]\nto = [0.0, 6]",
        "kind = \"polyline\"\npoints = [[0.2, -1.0], [0.0, 2.5], [0.2, 6.0]]",
    );
    assert!(text.contains("polyline"), "{text}");
    let p = load("gate-v.toml", &text);
    // thresholds on the pieces: 0.79 (above, lower piece), 4.21 (below, upper)
    let x0 = |y: f64| 0.2 * (y - 2.5).abs() / 3.5;
    let a = assert_gate_closed_form(&p, on_curve(x0), &[[x0(0.79), 0.79], [x0(4.21), 4.21]]);
    assert!(checks(&p, &a.certificate));
    // the class claims come from both pieces
    let starts = infeasible_starts(&a.certificate);
    assert!(
        starts.iter().any(|q| q[1] < 2.5) && starts.iter().any(|q| q[1] > 2.5),
        "{starts:?}"
    );
}

#[test]
fn a_slanted_segment_of_starts_matches_the_closed_form_at_each_start() {
    let text = slanted_gate();
    assert!(
        text.contains("from = [0.2, -1]") && text.contains("[1.0, 19.0]"),
        "{text}"
    );
    let p = load("gate-slanted.toml", &text);
    // the thresholds solved on the segment: y0 = 4.361 (below) and 0.925 (above)
    let x0 = |y: f64| 0.2 - 0.2 * (y + 1.0) / 7.0;
    let a = assert_gate_closed_form(&p, on_curve(x0), &[[x0(0.925), 0.925], [x0(4.361), 4.361]]);
    // the certificate re-checks; a start moved off the segment by 1e-6 is
    // rejected, and so is the certificate against the segment at x0 = 0
    assert!(checks(&p, &a.certificate));
    let mut moved = a.certificate.clone();
    let hit = moved.claims.iter_mut().find_map(|c| match c {
        topocert::certificate::Claim::ClassInfeasible { start, .. } => {
            start[0] += 1e-6;
            Some(())
        }
        _ => None,
    });
    assert!(hit.is_some());
    assert!(!checks(&p, &moved));
    let straight = load("gate.toml", &standard_gate(-1.0, 6.0));
    let (_, why) = rejection(&straight, &a.certificate);
    assert!(why.contains("progress p0"), "{why}");
    // with the upper end moved back to x0 = -2.5 its trajectories end at
    // x = 3.5, before the walls at x in (3.5, 4]: the walls claim fails
    let far_text = text
        .replace("to = [0.0, 6]", "to = [-2.5, 6]")
        .replace("bounds = [[0.0, 6.5]", "bounds = [[-3.0, 6.5]");
    assert!(far_text.contains("[[-3.0, 6.5]") && far_text.contains("[-2.5, 6]"));
    let far = load("gate-far.toml", &far_text);
    let (claim, why) = rejection(&far, &a.certificate);
    assert_eq!(claim, "walls");
    assert!(why.contains("within the horizon"), "{why}");
}

#[test]
fn a_piece_of_starts_along_the_progress_axis_is_swept_by_progress() {
    // an L of starts: up the control axis at x0 = 0 from y0 = 6 to 2, then
    // along the progress axis at y0 = 2 from x0 = 0 to 0.9. From (x0, 2),
    // below needs 2 < (3 - x0)^2 / 2 (x0 < 1: everywhere on the leg) and
    // above 2 > 5 - (3 - x0)^2 / 2 (x0 < 3 - sqrt 6 = 0.551); at x0 = 0,
    // below needs y0 < 4.5. Each piece rules out one class: class-disjoint
    let text = slanted_gate()
        .replace(
            "kind = \"segment\"\nfrom = [0.2, -1]\nto = [0.0, 6]",
            "kind = \"polyline\"\npoints = [[0.0, 6.0], [0.0, 2.0], [0.9, 2.0]]",
        )
        .replace("size = [1.0, 19.0]", "size = [2.0, 19.0]")
        .replace("bounds = [[0.0, 6.5]", "bounds = [[0.0, 7.5]");
    assert!(
        text.contains("[0.9, 2.0]") && text.contains("[2.0, 19.0]") && text.contains("[[0.0, 7.5]"),
        "{text}"
    );
    let p = load("gate-l.toml", &text);
    let on_l = |q: [f64; 2]| {
        (q[0] == 0.0 && (2.0..=6.0).contains(&q[1])) || (q[1] == 2.0 && (0.0..=0.9).contains(&q[0]))
    };
    let a = assert_gate_closed_form(&p, on_l, &[[0.0, 4.5], [3.0 - 6f64.sqrt(), 2.0]]);
    let (cl, _, above) = gate_classes(&a);
    // the leg is swept by progress: bisection brackets the threshold 0.551
    let leg: Vec<&topocert::classes::Sample> = cl
        .samples
        .iter()
        .filter(|s| s.c0 == 2.0 && s.p0 > 0.0)
        .collect();
    assert!(leg.len() >= 10, "{}", leg.len());
    let feasible = leg
        .iter()
        .filter(|s| matches!(s.status[above], Status::Feasible(_)))
        .map(|s| s.p0)
        .fold(f64::MIN, f64::max);
    let infeasible = leg
        .iter()
        .filter(|s| matches!(s.status[above], Status::Infeasible(_)))
        .map(|s| s.p0)
        .fold(f64::MAX, f64::min);
    assert!(
        feasible < 0.551 && infeasible > 0.551,
        "{feasible} {infeasible}"
    );
    assert!(infeasible - feasible < 0.3, "{feasible} {infeasible}");
    // the certificate re-checks from the spec alone, its starts on the L
    assert!(checks(&p, &a.certificate));
    // the human reason names the leg by its progress
    let r = &a.report.reasons[0];
    assert!(r.detail.contains("x in ["), "{}", r.detail);
}

#[test]
fn an_annulus_of_starts_is_decided_on_a_slice() {
    // an annulus of starts around (0, 2.5) whose hole is free, so X_init is
    // contractible in X_cstr and Theorem 2 is silent. The slice nearest the
    // gate (x in [5, 6], y in [0, 5]) is x0 = 3.15: 1.85 s before the gate at
    // |a| <= 1, below needs y0 < 1.85^2 / 2 = 1.711 and above y0 > 3.289, but
    // the chord spans y0 in [1.94, 3.06]: no class is feasible from it
    let text = r#"version = 1
name = "gate-annulus"
[space]
axes = ["x", "y"]
bounds = [[-4.0, 22.5], [-12.0, 12.0]]
cell = 0.05
[[obstacles]]
name = "gate"
kind = "rect"
center = [5.5, 2.5]
size = [1.0, 5.0]
[init]
kind = "annulus"
center = [0.0, 2.5]
inner = 0.3
outer = 3.2
[goal]
kind = "annulus"
center = [15.0, 0.0]
inner = 0.5
outer = 7.0
[dynamics]
model = "double-integrator"
progress_axis = "x"
progress_rate = 1.0
control_axis = "y"
initial_velocity = 0.0
accel_bounds = [-1.0, 1.0]
dt = 0.1
horizon = 12.0
reference = 0.0
"#;
    let p = load("gate-annulus.toml", text);
    let a = verify(&p);
    let e = Expect {
        verdict: Verdict::Infeasible,
        modes: None,
        kind: ReasonKind::NoClassFeasible,
        detail: &["x0 = 3.150"],
    };
    assert_decides(&p, &a, &e);
    let starts = infeasible_starts(&a.certificate);
    assert_eq!(starts.len(), 2, "both classes from one start");
    let reach = 0.5 * 1.85f64.powi(2);
    assert!(
        starts
            .iter()
            .all(|q| (q[0] - 3.15).abs() < 1e-9 && q[1] > reach && q[1] < 5.0 - reach),
        "{starts:?}"
    );
    assert!(checks(&p, &a.certificate));
    // the same claims from a start on the slice's line just outside the
    // annulus, above or below the chord, are rejected as not inside X_init
    let x0 = starts[0][0];
    for q in [[x0, 3.5], [x0, 1.5]] {
        let mut moved = a.certificate.clone();
        for c in moved.claims.iter_mut() {
            if let topocert::certificate::Claim::ClassInfeasible { start, .. } = c {
                *start = q;
            }
        }
        let (_, why) = rejection(&p, &moved);
        assert!(why.contains("not inside X_init"), "{q:?}: {why}");
    }
}

#[test]
fn a_union_of_starts_is_decided_on_one_member() {
    // the standard gate's class-disjoint segment of starts (x0 = 0.025, off
    // the grid lines, y0 in [0, 6]: thresholds 0.58 and 4.43) and a short far segment of starts
    // below the gate, where both classes may work
    let text = standard_gate(0.0, 6.0).replace(
        "kind = \"segment\"\nfrom = [0.0, 0]\nto = [0.0, 6]",
        "kind = \"union\"\nparts = [\n  { kind = \"segment\", from = [0.025, -6.3], to = [0.025, -5.7] },\n  { kind = \"segment\", from = [0.025, 0.0], to = [0.025, 6.0] },\n]",
    );
    assert!(text.contains("union"), "{text}");
    let p = load("gate-union.toml", &text);
    let a = verify(&p);
    let e = Expect {
        verdict: Verdict::ContinuousInfeasible,
        modes: Some(2),
        kind: ReasonKind::ClassDisjoint,
        detail: &["member 1 (a segment)"],
    };
    assert_decides(&p, &a, &e);
    let member = a.certificate.claims.iter().find_map(|c| match c {
        topocert::certificate::Claim::Walls { member, .. } => Some(*member),
        _ => None,
    });
    assert_eq!(member, Some(Some(1)));
    assert!(checks(&p, &a.certificate));
    // naming the other member instead: the starts are not on it
    let other = with_member(&a.certificate, 0);
    let (_, why) = rejection(&p, &other);
    assert!(why.contains("is not on X_init"), "{why}");
    // a member that does not exist, or a member on a spec without a union
    let other = with_member(&a.certificate, 2);
    let (claim, why) = rejection(&p, &other);
    assert_eq!(claim, "walls");
    assert!(why.contains("member 2"), "{why}");
    let plain = load("gate.toml", &standard_gate(0.0, 6.0));
    let named = with_member(&a.certificate, 1);
    assert_eq!(rejection(&plain, &named).0, "walls");
    // the far segment alone has no obstruction: a union of two such is inconclusive
    let far = text.replace(
        "{ kind = \"segment\", from = [0.025, 0.0], to = [0.025, 6.0] }",
        "{ kind = \"segment\", from = [0.025, -4.3], to = [0.025, -3.7] }",
    );
    assert!(far.contains("-4.3"), "{far}");
    let far = load("gate-far.toml", &far);
    let e = Expect {
        verdict: Verdict::Inconclusive,
        modes: None,
        kind: ReasonKind::UnionMembers,
        detail: &["member 0 (a segment)", "member 1 (a segment)"],
    };
    assert_decides(&far, &verify(&far), &e);
}
