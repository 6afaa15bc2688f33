//! The class decision is a pure function of what the convex programs found
//! per start and class: a table of constructed outcomes and the verdict,
//! reason, modes and claims each must give, with no solving involved.

use topocert::analysis::{ReasonKind, Verdict, decide_classes};
use topocert::certificate::Claim;
use topocert::classes::{Analysis, Classes, Sample, Status, Trajectory};
use topocert::kernel::walls::Wall;
use topocert::spec::{LoadOptions, Problem};

fn problem() -> Problem {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/pillar-point.toml");
    topocert::spec::load(&path, &LoadOptions::default()).expect("pillar-point loads")
}

/// One chain of walls per obstacle name, one wall each.
fn classes(chains: usize) -> Classes {
    Classes {
        p0: 0.0,
        steps: 10,
        walls: (0..chains)
            .map(|k| Wall {
                step: 5,
                p: 5.0,
                lo: k as f64,
                hi: k as f64 + 0.5,
            })
            .collect(),
        holes: (0..chains as u32).collect(),
        wall_obstacle: (0..chains).map(|k| format!("o{k}")).collect(),
        chains: (0..chains).map(|k| vec![k]).collect(),
        chain_obstacle: (0..chains).map(|k| format!("o{k}")).collect(),
    }
}

/// An analysis from one row per start: per class `F<cost>` (feasible at
/// that cost), `I` (certified infeasible) or `U` (undecided).
fn analysis(rows: &[&str]) -> Analysis {
    let m = rows[0].split(' ').count();
    let chains = m.trailing_zeros() as usize;
    assert_eq!(1 << chains, m, "2^chains classes");
    let samples = rows
        .iter()
        .enumerate()
        .map(|(k, row)| Sample {
            p0: 0.0,
            c0: k as f64,
            status: row
                .split(' ')
                .map(|x| match &x[..1] {
                    "F" => Status::Feasible(Trajectory {
                        c0: k as f64,
                        accel: vec![0.0; 10],
                        cost: x[1..].parse().expect("cost"),
                    }),
                    "I" => Status::Infeasible(vec![1.0]),
                    _ => Status::Undecided,
                })
                .collect(),
        })
        .collect();
    Analysis {
        classes: classes(chains),
        slanted: false,
        sides: (0..m)
            .map(|i| (0..chains).map(|j| i >> j & 1 == 1).collect())
            .collect(),
        samples,
        critical: vec![(0.0, 0.5)],
        solves: 2 * m * rows.len(),
        graph: None,
    }
}

struct Case {
    rows: &'static [&'static str],
    verdict: Verdict,
    reason: ReasonKind,
    modes: Option<u32>,
    /// Infeasibility claims, feasibility claims.
    claims: (usize, usize),
}

fn check(case: &Case) {
    let p = problem();
    let d = p.dynamics.as_ref().expect("dynamics");
    let a = analysis(case.rows);
    let dec = decide_classes(&p, d, &a);
    let what = format!("{:?}: {:?}", case.rows, dec.reasons);
    assert_eq!(dec.verdict, case.verdict, "{what}");
    assert_eq!(dec.reasons[0].kind, case.reason, "{what}");
    assert_eq!(dec.required_modes, case.modes, "{what}");
    let count = |f: fn(&Claim) -> bool| dec.claims.iter().filter(|c| f(c)).count();
    let infeasible = count(|c| matches!(c, Claim::ClassInfeasible { .. }));
    let feasible = count(|c| matches!(c, Claim::ClassFeasible { .. }));
    assert_eq!((infeasible, feasible), case.claims, "{what}");
    let walls = count(|c| matches!(c, Claim::Walls { .. }));
    assert_eq!(walls, usize::from(!dec.claims.is_empty()), "{what}");
    // the report rows count each class's outcomes over the starts
    assert_eq!(dec.facts.rows.len(), a.sides.len());
    for (i, row) in dec.facts.rows.iter().enumerate() {
        assert_eq!(
            row.feasible + row.infeasible + row.undecided,
            case.rows.len()
        );
        assert_eq!(row.sides, a.sides[i]);
    }
}

#[test]
fn each_pattern_of_outcomes_gives_its_verdict() {
    let cases = [
        Case {
            rows: &["F1 I", "I I", "I F1"],
            verdict: Verdict::Infeasible,
            reason: ReasonKind::NoClassFeasible,
            modes: None,
            claims: (2, 2),
        },
        Case {
            rows: &["F1 I", "I F1"],
            verdict: Verdict::ContinuousInfeasible,
            reason: ReasonKind::ClassDisjoint,
            modes: Some(2),
            claims: (2, 2),
        },
        // four classes each needed somewhere: the claims prove 2 modes,
        // not the 4 the samples need to cover
        Case {
            rows: &["F1 I I I", "I F1 I I", "I I F1 I", "I I I F1"],
            verdict: Verdict::ContinuousInfeasible,
            reason: ReasonKind::ClassDisjoint,
            modes: Some(2),
            claims: (4, 4),
        },
        Case {
            rows: &["F1 U", "U F1"],
            verdict: Verdict::Inconclusive,
            reason: ReasonKind::ClassesUndecided,
            modes: None,
            claims: (0, 0),
        },
        Case {
            rows: &["F1 F3", "F2 F1"],
            verdict: Verdict::ContinuousSuboptimal,
            reason: ReasonKind::ClassSwitch,
            modes: Some(1),
            claims: (0, 2),
        },
        Case {
            rows: &["F1 I", "F1 U", "F1 F2"],
            verdict: Verdict::NoObstruction,
            reason: ReasonKind::NoObstruction,
            modes: Some(1),
            claims: (0, 2),
        },
    ];
    for case in &cases {
        check(case);
    }
}

#[test]
fn the_gap_is_the_best_single_class_against_the_per_start_optimum() {
    let p = problem();
    let d = p.dynamics.as_ref().expect("dynamics");
    // class 0 gives up 0 and 1 (mean 0.5), class 1 gives up 2 and 0 (mean 1)
    let dec = decide_classes(&p, d, &analysis(&["F1 F3", "F2 F1"]));
    let gap = dec.facts.gap.expect("a gap");
    assert_eq!((gap.class, gap.mean, gap.worst), (0, 0.5, 1.0));
    // the cheapest feasible start is each class's feasibility witness
    let costs: Vec<f64> = dec
        .claims
        .iter()
        .filter_map(|c| match c {
            Claim::ClassFeasible { cost, .. } => Some(*cost),
            _ => None,
        })
        .collect();
    assert_eq!(costs, [1.0, 1.0]);
}

#[test]
fn more_classes_than_two_are_named_in_the_reason_not_in_the_modes() {
    let p = problem();
    let d = p.dynamics.as_ref().expect("dynamics");
    let dec = decide_classes(
        &p,
        d,
        &analysis(&["F1 I I I", "I F1 I I", "I I F1 I", "I I I F1"]),
    );
    assert!(
        dec.reasons[0]
            .detail
            .contains("the sampled starts need 4 classes to cover"),
        "{}",
        dec.reasons[0].detail
    );
}
