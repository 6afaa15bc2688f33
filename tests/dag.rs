//! The interval DAG over the progress axis: its homotopy classes, how they
//! map onto the classes the convex programs decide, and the limits.

mod common;
use common::{Expect, assert_decides};
use std::path::Path;
use topocert::analysis::ReasonKind;
use topocert::analysis::{ClassOutcome, Options, Verdict, verify, verify_with};
use topocert::spec::{LoadOptions, load_bytes};

fn load(name: &str, text: &str) -> topocert::spec::Problem {
    load_bytes(Path::new(name), text.as_bytes(), &LoadOptions::default()).expect("spec")
}

/// A double integrator along x (rate 1, |a| <= 2, 6 s) from the segment
/// x = 0, y in [-1, 1] to x = 6, with `obstacles` (TOML) and step `dt`.
fn spec(obstacles: &str, dt: f64) -> String {
    format!(
        r#"version = 1
name = "dag"
[space]
axes = ["x", "y"]
bounds = [[0.0, 6.5], [-5.0, 5.0]]
cell = 0.05
{obstacles}
[init]
kind = "segment"
from = [0.0, -1.0]
to = [0.0, 1.0]
[goal]
kind = "rect"
center = [6.0, 0.0]
size = [0.4, 9.0]
[dynamics]
model = "double-integrator"
progress_axis = "x"
progress_rate = 1.0
control_axis = "y"
initial_velocity = 0.0
accel_bounds = [-2.0, 2.0]
dt = {dt}
horizon = 6.0
reference = 0.0
"#
    )
}

fn rect(name: &str, cx: f64, cy: f64, w: f64, h: f64) -> String {
    format!(
        "[[obstacles]]\nname = \"{name}\"\nkind = \"rect\"\ncenter = [{cx}, {cy}]\nsize = [{w}, {h}]\n"
    )
}

/// Three separate obstacles a, b, c one after the other, dt = 0.1.
fn three_obstacles() -> topocert::spec::Problem {
    let obs = [
        rect("a", 1.5, 0.0, 0.4, 0.6),
        rect("b", 3.0, 0.3, 0.4, 0.6),
        rect("c", 4.5, -0.2, 0.4, 0.6),
    ]
    .concat();
    load("three.toml", &spec(&obs, 0.1))
}

fn analysis(a: &topocert::analysis::Analysis) -> &topocert::classes::Analysis {
    match &a.classes {
        Some(ClassOutcome::Done(cl)) => cl,
        other => panic!("class analysis did not run: {other:?}"),
    }
}

#[test]
fn separate_obstacles_give_two_to_the_k_classes_each_matching_one_side_vector() {
    let p = three_obstacles();
    let a = verify(&p);
    let cl = analysis(&a);
    let gr = cl.graph.as_ref().expect("interval graph");
    assert_eq!(gr.classes.classes.len(), 8);
    assert_eq!(
        gr.classes.paths, 8,
        "one path per class from a point-like start column"
    );
    let names: Vec<&str> = gr.classes.names.iter().map(|x| x.1.as_str()).collect();
    assert_eq!(names, ["a", "b", "c"], "named in the order met");
    // every analyzed class (a side per chain of walls) stands for exactly one
    assert_eq!(cl.sides.len(), 8);
    let m = gr.classes.matches(&cl.classes, &cl.sides);
    assert!(m.iter().all(|ks| ks.len() == 1), "{m:?}");
    let mut hit: Vec<usize> = m.iter().map(|ks| ks[0]).collect();
    hit.sort();
    hit.dedup();
    assert_eq!(hit.len(), 8, "a bijection");
    // the labels agree with the walls' labels
    for (row, _) in a.report.classes.iter().zip(&cl.sides) {
        let hc = row.homotopy_classes.as_ref().expect("homotopy_classes");
        assert_eq!(hc.as_slice(), std::slice::from_ref(&row.label), "{row:?}");
    }
    let st = a.report.class_stats.as_ref().expect("class_stats");
    assert_eq!(st.graph.as_ref().map(|g| g.homotopy_classes), Some(8));
}

#[test]
fn a_dead_end_pocket_adds_no_class() {
    // a cup open toward the starts: paths may enter it but cannot leave
    let obs = "[[obstacles]]\nname = \"cup\"\nkind = \"polygon\"\npoints = [[2.0, 1.0], [3.2, 1.0], [3.2, -1.0], [2.0, -1.0], [2.0, -0.8], [3.0, -0.8], [3.0, 0.8], [2.0, 0.8]]\n";
    let p = load("cup.toml", &spec(obs, 0.1));
    let a = verify(&p);
    let gr = analysis(&a).graph.as_ref().expect("interval graph");
    assert_eq!(gr.classes.classes.len(), 2, "{:?}", gr.classes.classes);
    assert_eq!(gr.classes.paths, 2);
    // the pocket: columns x in [2, 3] have a third interval, inside the cup,
    // from which no path reaches a sink
    assert!(gr.intervals >= gr.columns + 2 * 20, "{gr:?}");
    // the arms' walls (two runs of the cup at one step) do not join into one
    // chain; with one side per hole in every path, one chain per hole is
    // kept, so there are two classes to solve instead of 2^21
    let cl = analysis(&a);
    assert_eq!(cl.classes.chains.len(), 1);
    assert_eq!(cl.sides.len(), 2);
    // (the cup is symmetric about y = 0: both sides feasible from every
    // start, the cheaper one switching at y0 = 0)
    assert_eq!(
        a.report.verdict,
        Verdict::ContinuousSuboptimal,
        "{:?}",
        a.report.reasons
    );
    assert!(cl.samples.iter().all(|s| s.feasible().len() == 2));
    assert!(
        cl.critical.iter().any(|c| c.1.abs() < 0.01),
        "{:?}",
        cl.critical
    );
    // whatever the verdict, its certificate checks from the spec alone
    assert!(
        matches!(
            topocert::certificate::check(&p, &a.certificate),
            topocert::certificate::CheckOutcome::Valid { .. }
        ),
        "{:?}",
        topocert::certificate::check(&p, &a.certificate)
    );
}

#[test]
fn an_obstacle_between_time_steps_is_not_called_unobstructed() {
    // x in [2.15, 2.35]: between the steps at x = 2.0 and 2.5 of dt = 0.5
    let obs = rect("post", 2.25, 0.0, 0.2, 0.6);
    let coarse_spec = load("post.toml", &spec(&obs, 0.5));
    let coarse = verify(&coarse_spec);
    let cl = analysis(&coarse);
    assert!(cl.classes.chains.is_empty(), "no wall meets the post");
    let gr = cl.graph.as_ref().expect("interval graph");
    assert_eq!(gr.classes.classes.len(), 2);
    assert_eq!(gr.classes.unseen(&cl.classes), ["post"]);
    let e = Expect {
        verdict: Verdict::Inconclusive,
        modes: None,
        kind: ReasonKind::ClassesMerged,
        detail: &["post", "dt"],
    };
    assert_decides(&coarse_spec, &coarse, &e);
    // with dt = 0.1 the walls see it, and each side is its own class
    let fine = verify(&load("post.toml", &spec(&obs, 0.1)));
    let cl = analysis(&fine);
    let gr = cl.graph.as_ref().expect("interval graph");
    assert!(gr.classes.unseen(&cl.classes).is_empty());
    assert_eq!(cl.sides.len(), 2);
    assert!(
        fine.report
            .reasons
            .iter()
            .all(|r| r.kind != ReasonKind::ClassesMerged)
    );
    assert_ne!(
        fine.report.verdict,
        Verdict::Inconclusive,
        "{:?}",
        fine.report.reasons
    );
}

#[test]
fn more_homotopy_classes_than_the_limit_are_searched_by_prefixes_with_the_count() {
    // 8 classes over --max-classes 4: not enumerated but searched by
    // prefixes, which finds what the enumeration finds (the cheapest class
    // changes along X_init), and says why it searched
    let p = three_obstacles();
    let full = verify(&p);
    assert_eq!(full.report.verdict, Verdict::ContinuousSuboptimal);
    let opts = Options {
        max_classes: 4,
        ..Options::default()
    };
    let e = Expect {
        verdict: Verdict::ContinuousSuboptimal,
        modes: Some(1),
        kind: ReasonKind::ClassSwitch,
        detail: &[
            "8 homotopy classes (8 source-to-sink paths)",
            "--max-classes 4",
            "branch and bound over the prefixes",
        ],
    };
    assert_decides(&p, &verify_with(&p, &opts), &e);
}

#[test]
fn beyond_sixteen_times_the_limit_the_count_stops_and_unreached_space_adds_nothing() {
    // five obstacles: 32 classes, over 16 x --max-classes 1, so the count
    // stops and says so
    let five: String = (0..5)
        .map(|k| {
            rect(
                &format!("o{k}"),
                1.0 + k as f64,
                0.3 * (k % 2) as f64,
                0.3,
                0.5,
            )
        })
        .collect();
    let p = load("five.toml", &spec(&five, 0.1));
    let opts = Options {
        max_classes: 1,
        ..Options::default()
    };
    let a = verify_with(&p, &opts);
    let r = &a.report.reasons[0];
    assert!(
        r.detail
            .contains("more than 16 homotopy classes (32 source-to-sink paths)"),
        "{}",
        r.detail
    );
    // the same five obstacles below a wall from beyond the left border to
    // x = 5.5:
    // no start reaches them (paths only advance), so the graph has one
    // class and the walls none
    let below: String = (0..5)
        .map(|k| {
            rect(
                &format!("o{k}"),
                1.0 + k as f64,
                -3.5 + 0.3 * (k % 2) as f64,
                0.3,
                0.5,
            )
        })
        .collect();
    let walled = format!("{}{below}", rect("wall", 2.5, -2.0, 6.0, 0.2));
    let p = load("walled.toml", &spec(&walled, 0.1));
    let a = verify_with(&p, &opts);
    let cl = analysis(&a);
    let gr = cl.graph.as_ref().expect("interval graph");
    assert_eq!(gr.classes.classes.len(), 1, "{:?}", gr.classes);
    assert_eq!(gr.classes.fixed_holes().len(), 5);
    // their walls (32 classes of walls, over the limit) are dropped: they
    // tell no classes apart, and a single class is feasible everywhere
    assert!(cl.classes.chains.is_empty());
    assert!(gr.classes.unseen(&cl.classes).is_empty());
    assert_eq!(
        a.report.verdict,
        Verdict::NoObstruction,
        "{:?}",
        a.report.reasons
    );
}
