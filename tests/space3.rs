//! Three-axis specs (x, y, theta) and (x, y, t): the shipped specs give
//! their verdicts and their certificates check; `check` rejects every way a
//! witness can lie; the grid's cells agree with an independent collision
//! model (geo polygons, closed-form motion); random walkers get the verdict
//! a closed form predicts, unchanged under translation; bad keys are located
//! errors.

mod common;
use common::*;
use proptest::prelude::*;
use std::path::Path;
use topocert::analysis::space3::verify3;
use topocert::analysis::{ReasonKind, Verdict};
use topocert::certificate::CheckOutcome;
use topocert::certificate::space3::{Certificate3, check3};
use topocert::grid::Cstr;
use topocert::grid::grid3::rasterize3;
use topocert::spec::{self, AnyProblem, LoadOptions, Problem3};

fn load3_text(text: &str) -> Result<Problem3, spec::SpecError> {
    match spec::load_bytes_any(
        Path::new("specs/test.toml"),
        text.as_bytes(),
        &LoadOptions::default(),
    )? {
        AnyProblem::Space(p) => Ok(*p),
        AnyProblem::Plane(_) => panic!("a three-axis spec"),
    }
}

fn load3(name: &str) -> Problem3 {
    let text = std::fs::read_to_string(root().join("specs").join(name)).expect("spec");
    load3_text(&text).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn shipped_three_axis_specs_give_their_verdicts_and_their_certificates_check() {
    let cases = [
        (
            "park-any-heading.toml",
            Verdict::ContinuousInfeasible,
            Some(2),
            "heading-loop",
        ),
        (
            "straddle-any-heading.toml",
            Verdict::ContinuousInfeasible,
            Some(2),
            "heading-loop",
        ),
        (
            "walker.toml",
            Verdict::ContinuousInfeasible,
            Some(2),
            "linking-loop",
        ),
        (
            "barrier-removed.toml",
            Verdict::NoObstruction,
            Some(1),
            "lifted",
        ),
    ];
    for (name, verdict, modes, witness) in cases {
        let p = load3(name);
        let a = verify3(&p);
        assert_eq!(a.report.verdict, verdict, "{name}: {:?}", a.report.reasons);
        assert_eq!(a.report.required_modes, modes, "{name}");
        let kinds: Vec<String> = a
            .certificate
            .claims
            .iter()
            .map(|c| {
                serde_json::to_value(c).expect("ser")["kind"]
                    .as_str()
                    .expect("kind")
                    .to_string()
            })
            .collect();
        assert!(kinds.iter().any(|k| k == witness), "{name}: {kinds:?}");
        assert_eq!(
            check3(&p, &a.certificate),
            CheckOutcome::Valid { claims: 4 },
            "{name}"
        );
        let g = a.grid.as_ref().expect("grid");
        let t = &a.report.topology;
        assert_eq!(t.cells, g.n);
        assert_eq!(t.free_cells + t.mixed_cells + t.blocked_cells, g.len());
        assert!(t.free_cells > 0 && t.blocked_cells > 0, "{name}: {t:?}");
    }
    // the linking witness follows the person until it leaves the box
    let a = verify3(&load3("walker.toml"));
    let Some(topocert::analysis::space3::Witness3::Linking {
        sigma,
        winding,
        obstacle,
        ..
    }) = &a.report.init.witness
    else {
        panic!("a linking witness: {:?}", a.report.init);
    };
    assert_eq!((obstacle.as_str(), winding.abs()), ("person", 1));
    assert_eq!(sigma.first(), Some(&[3.0, 3.0, 0.0]));
    assert!(sigma.last().is_some_and(|v| v[1] >= 6.0), "{sigma:?}");
    // the lift goes just past the barrier's removal at t = 5
    let a = verify3(&load3("barrier-removed.toml"));
    assert!(
        a.report.init.lift_time.is_some_and(|t| t > 5.0 && t < 5.5),
        "{:?}",
        a.report.init
    );
}

#[test]
fn the_cli_verifies_checks_and_gates_three_axis_specs() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, code) in [
        ("walker", 1),
        ("park-any-heading", 1),
        ("barrier-removed", 0),
    ] {
        let cert = dir.path().join(format!("{name}.cert.json"));
        let pic = dir.path().join(format!("{name}.svg"));
        let spec = format!("specs/{name}.toml");
        let r = topocert(&[
            "verify",
            &spec,
            "--policy",
            "continuous",
            "--cert",
            cert.to_str().expect("utf8"),
            "--render",
            pic.to_str().expect("utf8"),
        ]);
        assert_eq!(r.code, code, "{name}: {}{}", r.stdout, r.stderr);
        let svg = std::fs::read_to_string(&pic).expect("picture");
        assert!(svg.contains("<svg") && svg.len() > 10_000, "{name}");
        let c = topocert(&["check", cert.to_str().expect("utf8")]);
        assert_eq!(c.code, 0, "{name}: {}", c.stdout);
        let j = topocert(&["verify", &spec, "--json", "-"]);
        let v: serde_json::Value = serde_json::from_str(&j.stdout).expect("json");
        assert_eq!(v["topology"]["cells"].as_array().map(Vec::len), Some(3));
        assert!(v["init"]["contractible"].is_boolean(), "{name}: {v}");
    }
    // two-axis commands refuse a three-axis spec, clearly
    let r = topocert(&[
        "train",
        "specs/walker.toml",
        "--algo",
        "mupo",
        "--iterations",
        "1",
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("three axes"), "{}", r.stderr);
}

/// Writes `name`'s certificate into `dir` (its spec path relative to it).
fn cert_of(dir: &Path, name: &str) -> serde_json::Value {
    let cert = dir.join(format!("{name}.cert.json"));
    let r = topocert(&[
        "verify",
        &format!("specs/{name}.toml"),
        "--cert",
        cert.to_str().expect("utf8"),
    ]);
    assert!(r.code == 0 || r.code == 1, "{}", r.stderr);
    serde_json::from_str(&std::fs::read_to_string(&cert).expect("cert")).expect("json")
}

#[test]
fn check_rejects_every_tampered_linking_witness() {
    let dir = tempfile::tempdir().expect("tempdir");
    let v = cert_of(dir.path(), "walker");
    assert_eq!(v["claims"][2]["kind"], "linking-loop");
    let sigma =
        |s: serde_json::Value| move |v: &mut serde_json::Value| v["claims"][2]["sigma"] = s.clone();
    let cases: Vec<Tamper> = vec![
        // sigma dips down in t
        (
            "init-noncontractible",
            Box::new(sigma(serde_json::json!([
                [3.0, 3.0, 0.0],
                [7.0, 3.0, 4.0],
                [7.0, 3.5, 3.5],
                [7.0, 7.0, 7.0]
            ]))),
        ),
        // a sigma segment outside the person: at t = 4 it is at (7, 3)
        (
            "init-noncontractible",
            Box::new(sigma(serde_json::json!([
                [3.0, 3.0, 0.0],
                [5.0, 3.0, 4.0],
                [7.0, 7.0, 7.0]
            ]))),
        ),
        // sigma stops inside the box
        (
            "init-noncontractible",
            Box::new(sigma(serde_json::json!([[3.0, 3.0, 0.0], [7.0, 3.0, 4.0]]))),
        ),
        // sigma does not start at the loop's point
        (
            "init-noncontractible",
            Box::new(sigma(serde_json::json!([
                [3.1, 3.0, 0.0],
                [7.1, 3.0, 4.0],
                [7.1, 7.0, 7.0]
            ]))),
        ),
        (
            "init-noncontractible",
            Box::new(|v| v["claims"][2]["winding"] = serde_json::json!(2)),
        ),
        (
            "init-noncontractible",
            Box::new(|v| v["claims"][2]["at_time"] = serde_json::json!(1.0)),
        ),
        // a loop vertex moved onto the person
        (
            "init-noncontractible",
            Box::new(|v| v["claims"][2]["loop"][0] = serde_json::json!([3.2, 3.0])),
        ),
        // the verdict says more or less than the claims prove
        (
            "verdict",
            Box::new(|v| v["verdict"] = serde_json::json!("no-obstruction")),
        ),
        (
            "verdict",
            Box::new(|v| v["required_modes"] = serde_json::json!(1)),
        ),
        (
            "verdict",
            Box::new(|v| {
                v["claims"].as_array_mut().expect("claims").remove(3);
            }),
        ),
        (
            "verdict",
            Box::new(|v| v["reason"] = serde_json::json!("class-disjoint")),
        ),
        // a lift of X_init up through the walking person
        (
            "fake-lift",
            Box::new(|v| {
                v["claims"]
                    .as_array_mut()
                    .expect("claims")
                    .push(serde_json::json!(
                        {"kind": "lifted", "id": "fake-lift", "set": "init", "lift_time": 5.0}
                    ))
            }),
        ),
    ];
    assert_tampering_caught(dir.path(), &v, &cases);
}

#[test]
fn check_rejects_every_tampered_heading_witness_and_lift() {
    let dir = tempfile::tempdir().expect("tempdir");
    let v = cert_of(dir.path(), "park-any-heading");
    assert_eq!(v["claims"][2]["kind"], "heading-loop");
    let lp = |l: serde_json::Value, d: i64| {
        move |v: &mut serde_json::Value| {
            v["claims"][2]["loop"] = l.clone();
            v["claims"][2]["degree"] = serde_json::json!(d);
        }
    };
    let cases: Vec<Tamper> = vec![
        // a heading loop of degree 0: there and back
        (
            "init-noncontractible",
            Box::new(lp(
                serde_json::json!([
                    [4.0, 4.0, 0.0],
                    [4.0, 4.0, 0.5],
                    [4.0, 4.0, 1.0],
                    [4.0, 4.0, 0.5]
                ]),
                0,
            )),
        ),
        (
            "init-noncontractible",
            Box::new(|v| v["claims"][2]["degree"] = serde_json::json!(2)),
        ),
        // pieces that turn by a third of the circle: their direction is ambiguous
        (
            "init-noncontractible",
            Box::new(lp(
                serde_json::json!([
                    [4.0, 4.0, 0.0],
                    [4.0, 4.0, 2.0943951],
                    [4.0, 4.0, -2.0943951]
                ]),
                1,
            )),
        ),
        // a loop off X_init
        (
            "init-noncontractible",
            Box::new(|v| v["claims"][2]["loop"][3] = serde_json::json!([4.5, 4.0, -1.9634954])),
        ),
        (
            "fake-convex",
            Box::new(|v| {
                v["claims"]
                    .as_array_mut()
                    .expect("claims")
                    .push(serde_json::json!(
                        {"kind": "convex", "id": "fake-convex", "set": "init"}
                    ))
            }),
        ),
        ("axes", Box::new(|v| v["axes"] = serde_json::json!(2))),
    ];
    assert_tampering_caught(dir.path(), &v, &cases);

    let v = cert_of(dir.path(), "barrier-removed");
    assert_eq!(v["claims"][2]["kind"], "lifted");
    let cases: Vec<Tamper> = vec![
        // before the removal, the convex cover holds the barrier
        (
            "init-contractible",
            Box::new(|v| v["claims"][2]["lift_time"] = serde_json::json!(4.0)),
        ),
        (
            "init-contractible",
            Box::new(|v| v["claims"][2]["lift_time"] = serde_json::json!(12.0)),
        ),
        (
            "verdict",
            Box::new(|v| {
                v["verdict"] = serde_json::json!("continuous-infeasible");
                v["reason"] = serde_json::json!("theorem-2");
                v["required_modes"] = serde_json::json!(2);
            }),
        ),
        // the class analysis is the plane's; three axes have none
        (
            "verdict",
            Box::new(|v| {
                v["verdict"] = serde_json::json!("continuous-suboptimal");
                v["reason"] = serde_json::json!("class-switch");
                v["required_modes"] = serde_json::json!(1);
                v["claims"] = serde_json::json!([]);
            }),
        ),
        // three-axis specs have no map image
        (
            "spec",
            Box::new(|v| v["spec"]["map_sha256"] = serde_json::json!("00".repeat(32))),
        ),
        // a linking path through the barrier, which is gone after t = 5
        (
            "fake-link",
            Box::new(|v| {
                v["claims"].as_array_mut().expect("claims").push(serde_json::json!({
                    "kind": "linking-loop", "id": "fake-link",
                    "loop": [[6.4, 3.0], [5.989949, 3.989949], [5.0, 4.4], [4.010051, 3.989949], [3.6, 3.0], [4.010051, 2.010051], [5.0, 1.6], [5.989949, 2.010051]],
                    "at_time": 0.0, "point": [5.0, 3.0], "winding": 1,
                    "sigma": [[5.0, 3.0, 0.0], [5.0, 3.0, 10.0]]
                }))
            }),
        ),
    ];
    assert_tampering_caught(dir.path(), &v, &cases);
}

/// A closed disc of the plane meets a polygon (independent of the kernel).
fn disc_meets_polygon(c: [f64; 2], r: f64, poly: &[[f64; 2]]) -> bool {
    use geo::Contains;
    let gp = geo::Polygon::new(
        geo::LineString::from(poly.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>()),
        vec![],
    );
    if gp.contains(&geo::Point::new(c[0], c[1])) {
        return true;
    }
    (0..poly.len()).any(|i| {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let s = (((c[0] - a[0]) * dx + (c[1] - a[1]) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
        (a[0] + s * dx - c[0]).hypot(a[1] + s * dy - c[1]) <= r
    })
}

fn rect(c: [f64; 2], s: [f64; 2]) -> Vec<[f64; 2]> {
    let (a, b) = (s[0] / 2.0, s[1] / 2.0);
    vec![
        [c[0] - a, c[1] - b],
        [c[0] + a, c[1] - b],
        [c[0] + a, c[1] + b],
        [c[0] - a, c[1] + b],
    ]
}

/// Random points of each `Free` and `Blocked` cell must be collision-free
/// and colliding in `collides`, a model written here from the spec's numbers.
fn cells_agree(name: &str, collides: impl Fn(f64, f64, f64) -> bool) {
    use rand::{Rng, SeedableRng};
    let p = load3(name);
    let g = rasterize3(&p);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let (mut free, mut blocked) = (0, 0);
    for _ in 0..20_000 {
        let (i, j, k) = (
            rng.random_range(0..g.n[0]),
            rng.random_range(0..g.n[1]),
            rng.random_range(0..g.n[2]),
        );
        let c = g.cstr(i, j, k);
        if c == Cstr::Mixed {
            continue;
        }
        let b = g.cell_box(i, j, k);
        let pt: Vec<f64> = (0..3)
            .map(|a| b.lo[a] + rng.random::<f64>() * (b.hi[a] - b.lo[a]))
            .collect();
        let hit = collides(pt[0], pt[1], pt[2]);
        match c {
            Cstr::Free => {
                free += 1;
                assert!(!hit, "{name}: a Free cell {b:?} collides at {pt:?}");
            }
            _ => {
                blocked += 1;
                assert!(hit, "{name}: a Blocked cell {b:?} is free at {pt:?}");
            }
        }
    }
    assert!(
        free > 1000 && blocked > 100,
        "{name}: {free} free, {blocked} blocked sampled"
    );
}

#[test]
fn grid_cells_agree_with_an_independent_collision_model() {
    // walker: a disc robot (0.2) against the person (0.3) on its waypoints
    // and a square pillar
    cells_agree("walker.toml", |x, y, t| {
        let (px, py) = if t <= 4.0 {
            (3.0 + t, 3.0)
        } else if t <= 7.0 {
            (7.0, 3.0 + 4.0 * (t - 4.0) / 3.0)
        } else {
            (7.0, 7.0)
        };
        (x - px).hypot(y - py) <= 0.5
            || disc_meets_polygon([x, y], 0.2, &rect([8.5, 4.5], [0.6, 0.6]))
    });
    // park: the car rotated by theta, against three rectangles
    let car = |x: f64, y: f64, th: f64, size: [f64; 2]| -> Vec<[f64; 2]> {
        let (s, c) = th.sin_cos();
        rect([0.0, 0.0], size)
            .iter()
            .map(|v| [x + c * v[0] - s * v[1], y + s * v[0] + c * v[1]])
            .collect()
    };
    let poly = |v: &[[f64; 2]]| {
        geo::Polygon::new(
            geo::LineString::from(v.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>()),
            vec![],
        )
    };
    cells_agree("park-any-heading.toml", |x, y, th| {
        use geo::Intersects;
        let f = poly(&car(x, y, th, [1.6, 0.8]));
        [
            rect([9.0, 6.1], [1.8, 1.0]),
            rect([9.0, 1.9], [1.8, 1.0]),
            rect([11.6, 4.0], [0.8, 8.0]),
        ]
        .iter()
        .any(|o| f.intersects(&poly(o)))
    });
    // straddle: the U-shaped carrier, non-convex, against the post and the wall
    let u = [
        [-0.6, -0.6],
        [0.6, -0.6],
        [0.6, 0.6],
        [-0.6, 0.6],
        [-0.6, 0.25],
        [0.25, 0.25],
        [0.25, -0.25],
        [-0.6, -0.25],
    ];
    cells_agree("straddle-any-heading.toml", |x, y, th| {
        use geo::Intersects;
        let (s, c) = th.sin_cos();
        let f: Vec<[f64; 2]> = u
            .iter()
            .map(|v| [x + c * v[0] - s * v[1], y + s * v[0] + c * v[1]])
            .collect();
        disc_meets_polygon([3.0, 4.0], 0.12, &f)
            || poly(&f).intersects(&poly(&rect([5.0, 7.7], [10.0, 0.6])))
    });
}

#[test]
fn the_straddle_carrier_needs_its_non_convex_footprint() {
    // the post lies inside the U's convex hull: with a convex footprint of
    // the same outline, X_init is not inside X_cstr at all
    let text =
        std::fs::read_to_string(root().join("specs/straddle-any-heading.toml")).expect("spec");
    let hull = text.replace(
        "points = [[-0.6, -0.6], [0.6, -0.6], [0.6, 0.6], [-0.6, 0.6], [-0.6, 0.25], [0.25, 0.25], [0.25, -0.25], [-0.6, -0.25]]",
        "points = [[-0.6, -0.6], [0.6, -0.6], [0.6, 0.6], [-0.6, 0.6]]",
    );
    assert_ne!(hull, text);
    let a = verify3(&load3_text(&hull).expect("spec"));
    assert_eq!(
        a.report.verdict,
        Verdict::InvalidSpec,
        "{:?}",
        a.report.reasons
    );
    assert_eq!(a.report.reasons[0].kind, ReasonKind::Overlap);
}

const BASE3: &str = r#"version = 1
name = "bad3"

[space]
axes = ["x", "y", "t"]
bounds = [[0.0, 10.0], [0.0, 6.0], [0.0, 10.0]]
time_axis = "t"
cell = 0.25

[[obstacles]]
name = "person"
kind = "disc"
center = [3.0, 3.0]
radius = 0.3
motion = { velocity = [1.0, 0.0] }

[init]
kind = "annulus"
center = [3.0, 3.0]
inner = 0.9
outer = 1.3
at_time = 0.0

[goal]
kind = "rect"
center = [9.0, 1.0]
size = [1.0, 1.0]
at_time = 10.0
"#;

fn expect_error3(text: &str, needle: &str, key: &str) {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("bad.toml"), text).expect("write");
    let r = topocert_in(dir.path(), &["verify", "bad.toml", "--cert", "out.json"]);
    assert_eq!(r.code, 2, "{key}: {}{}", r.stdout, r.stderr);
    let line = text
        .lines()
        .position(|l| l.contains(needle))
        .unwrap_or_else(|| panic!("needle {needle:?}"))
        + 1;
    assert!(
        r.stderr.contains(&format!("bad.toml:{line}")),
        "{key}: names line {line}: {}",
        r.stderr
    );
    assert!(r.stderr.contains(key), "{key}: {}", r.stderr);
    assert!(
        !dir.path().join("out.json").exists(),
        "{key}: nothing written"
    );
}

#[test]
fn every_bad_three_axis_key_is_a_located_error() {
    let heading = BASE3
        .replace(
            "axes = [\"x\", \"y\", \"t\"]",
            "axes = [\"x\", \"y\", \"theta\"]",
        )
        .replace(
            "[0.0, 10.0]]\ntime_axis = \"t\"",
            "[-3.141592653589793, 3.141592653589793]]\nperiodic = [false, false, true]",
        )
        .replace("motion = { velocity = [1.0, 0.0] }\n", "")
        .replace("at_time = 0.0", "heading = \"any\"")
        .replace("at_time = 10.0", "heading = [-0.2, 0.2]");
    assert!(
        load3_text(BASE3).is_ok() && load3_text(&heading).is_ok(),
        "{heading}"
    );
    let cases: Vec<(String, &str, &str)> = vec![
        (
            heading.replace("periodic = [false, false, true]", "periodic = [true, false, true]"),
            "periodic =",
            "space.periodic",
        ),
        (
            heading.replace("periodic = [false, false, true]", "periodic = [true, false, false]"),
            "periodic =",
            "space.periodic",
        ),
        (
            heading.replace("periodic = [false, false, true]", "periodic = [false, false, true]\ntime_axis = \"theta\""),
            "time_axis",
            "space.time_axis",
        ),
        (BASE3.replace("time_axis = \"t\"", "time_axis = \"x\""), "time_axis", "space.time_axis"),
        (BASE3.replace("time_axis = \"t\"\n", ""), "axes =", "space.axes"),
        (
            heading.replace("3.141592653589793]]", "3.0]]"),
            "bounds =",
            "space.bounds",
        ),
        (
            heading.replace("radius = 0.3\n", "radius = 0.3\nmotion = { velocity = [1.0, 0.0] }\n"),
            "motion =",
            "obstacles[0].motion",
        ),
        (
            heading.replace("radius = 0.3\n", "radius = 0.3\nexists = [0.0, 5.0]\n"),
            "exists =",
            "obstacles[0].exists",
        ),
        (
            BASE3.replace(
                "motion = { velocity = [1.0, 0.0] }",
                "motion = { waypoints = [[0.0, 3.0, 3.0], [5.0, 4.0, 3.0], [4.0, 5.0, 3.0]] }",
            ),
            "motion =",
            "obstacles[0].motion.waypoints",
        ),
        (
            BASE3.replace(
                "motion = { velocity = [1.0, 0.0] }",
                "motion = { velocity = [1.0, 0.0], waypoints = [[0.0, 3.0, 3.0], [5.0, 4.0, 3.0]] }",
            ),
            "motion =",
            "obstacles[0].motion",
        ),
        (BASE3.replace("at_time = 0.0", "at_time = 11.0"), "at_time = 11", "init.at_time"),
        (BASE3.replace("at_time = 0.0", "heading = \"any\""), "heading =", "init.heading"),
        (heading.replace("heading = \"any\"", "at_time = 0.0"), "at_time", "init.at_time"),
        (heading.replace("heading = \"any\"", "heading = \"all\""), "heading =", "init.heading"),
        (
            heading.replace("heading = [-0.2, 0.2]", "heading = [0.2, -0.2]"),
            "heading = [0.2",
            "goal.heading",
        ),
        (
            BASE3.replace("[0.0, 6.0], [0.0, 10.0]]", "[0.0, 6.0]]"),
            "bounds =",
            "space.bounds",
        ),
        (BASE3.replace("cell = 0.25", "cell = [0.25, 0.25]"), "cell =", "space.cell"),
        (
            BASE3.replace("[[obstacles]]", "[footprint]\nkind = \"rect\"\n\n[[obstacles]]"),
            "kind = \"rect\"",
            "footprint.size",
        ),
        (
            BASE3.replace("[[obstacles]]", "[footprint]\nkind = \"polygon\"\npoints = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]\n\n[[obstacles]]"),
            "points = [[0.0, 0.0], [1.0, 1.0]",
            "footprint.points",
        ),
    ];
    for (text, needle, key) in &cases {
        expect_error3(text, needle, key);
    }
    // the plane rejects every three-axis key, located
    let plane: Vec<(String, &str, &str)> = vec![
        (
            SMALL_SPEC.replace(
                "size = [1.0, 1.0]",
                "size = [1.0, 1.0]\nmotion = { velocity = [1.0, 0.0] }",
            ),
            "motion =",
            "obstacles[0].motion",
        ),
        (
            SMALL_SPEC.replace(
                "size = [1.0, 1.0]",
                "size = [1.0, 1.0]\nexists = [0.0, 1.0]",
            ),
            "exists =",
            "obstacles[0].exists",
        ),
        (
            SMALL_SPEC.replace("at = [1.0, 1.0]", "at = [1.0, 1.0]\nat_time = 0.0"),
            "at_time",
            "init.at_time",
        ),
        (
            SMALL_SPEC.replace("at = [9.0, 9.0]", "at = [9.0, 9.0]\nheading = \"any\""),
            "heading",
            "goal.heading",
        ),
        (
            SMALL_SPEC.replace("cell = 0.1", "cell = 0.1\nperiodic = [false, true]"),
            "periodic",
            "space.periodic",
        ),
        (
            SMALL_SPEC.replace("cell = 0.1", "cell = 0.1\ntime_axis = \"y\""),
            "time_axis",
            "space.time_axis",
        ),
        (
            SMALL_SPEC.replace(
                "[[obstacles]]",
                "[footprint]\nkind = \"rect\"\nsize = [1.0, 0.5]\n\n[[obstacles]]",
            ),
            "size = [1.0, 0.5]",
            "footprint.size",
        ),
    ];
    for (text, needle, key) in &plane {
        expect_error3(text, needle, key);
    }
    // the cell budget holds in three axes: 100 x 60 x 40 cells is too many for 1,000
    let r = topocert(&["verify", "specs/walker.toml", "--max-cells", "1000"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr.contains("space.cell") && r.stderr.contains("above the budget"),
        "{}",
        r.stderr
    );
    // a footprint that cannot rotate is allowed, with a warning
    let fixed = BASE3.replace(
        "[[obstacles]]",
        "[footprint]\nkind = \"rect\"\nsize = [0.4, 0.2]\n\n[[obstacles]]",
    );
    let p = load3_text(&fixed).expect("valid");
    assert!(
        p.warnings.iter().any(|w| w.contains("does not rotate")),
        "{:?}",
        p.warnings
    );
}

/// A walker spec: a disc person at `c` moving with `v`, existing until
/// `until` (or always); a ring of starts around it at t = 0; a goal in a
/// corner at t = 10; everything moved by `shift` in the plane.
fn walker_text(c: [f64; 2], v: [f64; 2], until: Option<f64>, shift: [f64; 2]) -> String {
    let mut s = format!(
        "version = 1\nname = \"w\"\n[space]\naxes = [\"x\", \"y\", \"t\"]\nbounds = [[{}, {}], [{}, {}], [0.0, 10.0]]\ntime_axis = \"t\"\ncell = [0.25, 0.25, 0.5]\n[footprint]\nkind = \"disc\"\nradius = 0.2\n[[obstacles]]\nname = \"person\"\nkind = \"disc\"\ncenter = [{}, {}]\nradius = 0.3\n",
        shift[0],
        10.0 + shift[0],
        shift[1],
        6.0 + shift[1],
        c[0] + shift[0],
        c[1] + shift[1]
    );
    if v != [0.0, 0.0] {
        s += &format!("motion = {{ velocity = [{}, {}] }}\n", v[0], v[1]);
    }
    if let Some(e) = until {
        s += &format!("exists = [0.0, {e}]\n");
    }
    s += &format!(
        "[init]\nkind = \"annulus\"\ncenter = [{}, {}]\ninner = 0.9\nouter = 1.3\nat_time = 0.0\n[goal]\nkind = \"rect\"\ncenter = [{}, {}]\nsize = [0.5, 0.5]\nat_time = 10.0\n",
        c[0] + shift[0],
        c[1] + shift[1],
        9.5 + shift[0],
        0.5 + shift[1]
    );
    s
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    /// The verdict a closed form predicts: the person's path reaches the
    /// box's boundary while it exists (it exists until the top, or its
    /// centre leaves the plane box first) gives theorem-2; a person that
    /// stands still and is removed inside the box gives a lift. And the
    /// verdict and the grid's Betti numbers do not change when everything
    /// moves by whole cells.
    #[test]
    fn random_walkers_get_the_verdict_a_closed_form_predicts(
        cx in 2.0f64..8.0,
        cy in 2.0f64..4.0,
        speed in prop_oneof![Just(0.0), 0.2f64..1.5],
        heading in 0.0f64..std::f64::consts::TAU,
        until in prop_oneof![Just(None), (1.0f64..9.0).prop_map(Some)],
        sx in -3i32..3,
        sy in -3i32..3,
    ) {
        let v = [speed * heading.cos(), speed * heading.sin()];
        // the centre's first exit from the open plane box [0, 10] x [0, 6]
        let exit = |p: f64, d: f64, hi: f64| {
            if d > 0.0 { (hi - p) / d } else if d < 0.0 { -p / d } else { f64::INFINITY }
        };
        let t_exit = exit(cx, v[0], 10.0).min(exit(cy, v[1], 6.0));
        let alive_end = until.unwrap_or(10.0).min(10.0);
        // the goal (a corner box at t = 10) must be clear of the person
        let at_end = [cx + v[0] * 10.0, cy + v[1] * 10.0];
        prop_assume!(until.is_some_and(|e| e < 10.0) || (at_end[0] - 9.5).hypot(at_end[1] - 0.5) > 1.5);
        // the ring must be clear of the box's sides
        prop_assume!(cx > 1.6 && cx < 8.4 && cy > 1.6 && cy < 4.4);
        let expect = if until.is_none() || t_exit < alive_end - 1e-6 {
            Some(Verdict::ContinuousInfeasible)
        } else if speed == 0.0 {
            Some(Verdict::NoObstruction)
        } else {
            None
        };
        let text = walker_text([cx, cy], v, until, [0.0, 0.0]);
        let p = load3_text(&text).expect("spec");
        let a = verify3(&p);
        if let Some(e) = expect {
            prop_assert_eq!(a.report.verdict, e, "{:?}\n{}", a.report.reasons, text);
        } else {
            prop_assert!(
                matches!(a.report.verdict, Verdict::Inconclusive | Verdict::NoObstruction),
                "{:?}", a.report.reasons
            );
        }
        let valid = matches!(check3(&p, &a.certificate), CheckOutcome::Valid { .. });
        prop_assert!(valid, "the certificate checks");
        // moved by whole cells (0.25 divides 1): the same verdict, the same topology
        let moved = load3_text(&walker_text([cx, cy], v, until, [sx as f64, sy as f64])).expect("spec");
        let b = verify3(&moved);
        prop_assert_eq!(b.report.verdict, a.report.verdict);
        prop_assert_eq!(
            (b.report.topology.components, b.report.topology.holes, b.report.topology.voids),
            (a.report.topology.components, a.report.topology.holes, a.report.topology.voids)
        );
    }

    /// Reflecting the time axis (a static obstacle that exists for an
    /// interval) leaves the grid's Betti numbers unchanged.
    #[test]
    fn time_reflection_keeps_the_betti_numbers(
        cx in 2.0f64..8.0,
        cy in 2.0f64..4.0,
        a in 0.0f64..5.0,
        len in 0.5f64..5.0,
    ) {
        // interval ends off the cell boundaries (cells of 0.5 in t)
        let a = (a * 2.0).floor() / 2.0 + 0.2;
        let b = (a + len).min(9.7);
        let spec = |e0: f64, e1: f64| {
            walker_text([cx, cy], [0.0, 0.0], None, [0.0, 0.0])
                .replace("radius = 0.3\n", &format!("radius = 0.3\nexists = [{e0}, {e1}]\n"))
        };
        let betti = topocert::topology::cubical3::grid_betti;
        let g1 = betti(&rasterize3(&load3_text(&spec(a, b)).expect("spec")));
        let g2 = betti(&rasterize3(&load3_text(&spec(10.0 - b, 10.0 - a)).expect("spec")));
        prop_assert_eq!(g1, g2);
    }
}

#[test]
fn dynamics_in_three_axes_is_inconclusive_unless_theorem_2_decides() {
    let dynamics = "\n[dynamics]\nmodel = \"double-integrator\"\nprogress_axis = \"x\"\nprogress_rate = 3.0\ncontrol_axis = \"y\"\naccel_bounds = [-1.69, 1.69]\ndt = 0.1\nhorizon = 3.3\n";
    for (name, verdict) in [
        ("barrier-removed.toml", Verdict::Inconclusive),
        ("walker.toml", Verdict::ContinuousInfeasible),
    ] {
        let text =
            std::fs::read_to_string(root().join("specs").join(name)).expect("spec") + dynamics;
        let p = load3_text(&text).expect("spec");
        assert!(p.has_dynamics);
        let a = verify3(&p);
        assert_eq!(a.report.verdict, verdict, "{name}: {:?}", a.report.reasons);
        if verdict == Verdict::Inconclusive {
            assert_eq!(a.report.reasons[0].kind, ReasonKind::ClassesNotAnalyzed);
        }
        assert!(matches!(
            check3(&p, &a.certificate),
            CheckOutcome::Valid { .. }
        ));
    }
}

#[test]
fn sigma_hands_over_to_a_wall_the_person_walks_into() {
    // the person walks into the east wall (which touches the box's side)
    // and is gone at t = 6 inside it: sigma follows the person, then runs
    // through the wall to the box's side, and still links the ring's loop
    let text = walker_text([4.0, 3.0], [0.8, 0.0], Some(6.0), [0.0, 0.0]).replace(
        "[init]",
        "[[obstacles]]\nname = \"east-wall\"\nkind = \"rect\"\ncenter = [9.25, 3.75]\nsize = [1.5, 4.5]\n[init]",
    );
    let p = load3_text(&text).expect("spec");
    let a = verify3(&p);
    assert_eq!(
        a.report.verdict,
        Verdict::ContinuousInfeasible,
        "{:?}",
        a.report.reasons
    );
    let Some(topocert::analysis::space3::Witness3::Linking { sigma, .. }) = &a.report.init.witness
    else {
        panic!("a linking witness: {:?}", a.report.init);
    };
    let last = sigma.last().expect("sigma");
    assert_eq!(last[0], 10.0, "sigma ends on the east side: {sigma:?}");
    assert!(matches!(
        check3(&p, &a.certificate),
        CheckOutcome::Valid { .. }
    ));
    // without the wall the person is removed inside the box: no linking
    // path, and the moving person blocks the ring's tube, so no lift either
    let alone =
        load3_text(&walker_text([4.0, 3.0], [0.8, 0.0], Some(6.0), [0.0, 0.0])).expect("spec");
    assert_eq!(verify3(&alone).report.verdict, Verdict::Inconclusive);
}

#[test]
fn a_heading_interval_of_a_whole_period_is_not_convex() {
    // [-pi, pi] as an interval is the whole circle: no convex claim, so
    // no theorem-2 from a goal that turns all the way round
    let text = std::fs::read_to_string(root().join("specs/park-any-heading.toml"))
        .expect("spec")
        .replace(
            "heading = [-0.2, 0.2]",
            "heading = [-3.141592653589793, 3.141592653589793]",
        );
    let p = load3_text(&text).expect("spec");
    let a = verify3(&p);
    assert_eq!(a.report.goal.contractible, None, "{:?}", a.report.goal);
    assert_ne!(a.report.verdict, Verdict::ContinuousInfeasible);
    let claim = topocert::certificate::space3::Claim3::Convex {
        id: "goal-contractible".into(),
        set: topocert::certificate::Set::Goal,
    };
    assert!(topocert::certificate::space3::check_claim3(&p, &claim).is_err());
}

/// An annulus obstacle around a disc X_init (time axis, X_init at t = 0):
/// a gap of `inner - 1` between them.
fn ring_around_init(inner: f64) -> Problem3 {
    load3_text(&format!(
        r#"version = 1
name = "ring-around"

[space]
axes = ["x", "y", "t"]
bounds = [[0.0, 10.0], [0.0, 10.0], [0.0, 10.0]]
time_axis = "t"
cell = 0.25

[[obstacles]]
name = "ring"
kind = "annulus"
center = [5.0, 5.0]
inner = {inner}
outer = 2.0

[init]
kind = "disc"
center = [5.0, 5.0]
radius = 1.0
at_time = 0.0

[goal]
kind = "rect"
center = [9.0, 9.0]
size = [1.0, 1.0]
at_time = 10.0
"#
    ))
    .expect("spec")
}

#[test]
fn invalid_spec_needs_a_point_shown_in_an_obstacle() {
    let invalid = |p: &Problem3, a: &topocert::analysis::space3::Analysis3| {
        let mut c = a.certificate.clone();
        c.verdict = "invalid-spec".into();
        c.reason = Some("overlap".into());
        c.required_modes = None;
        c.claims.clear();
        check3(p, &c)
    };
    // X_init overlaps the ring: the verdict, and a certificate that checks
    let p = ring_around_init(0.9);
    let a = verify3(&p);
    assert_eq!(
        a.report.verdict,
        Verdict::InvalidSpec,
        "{:?}",
        a.report.reasons
    );
    assert!(matches!(invalid(&p, &a), CheckOutcome::Valid { .. }));
    // a gap of 1e-5 (10,000 tolerances): X_init is inside X_cstr, but the
    // box cover runs out of budget along the circle. Undecided is not an
    // overlap: neither the verdict nor `check` may say invalid-spec
    let p = ring_around_init(1.00001);
    let a = verify3(&p);
    assert_ne!(
        a.report.verdict,
        Verdict::InvalidSpec,
        "{:?}",
        a.report.reasons
    );
    assert_eq!(a.report.reasons[0].kind, ReasonKind::InitUndecided);
    let CheckOutcome::Invalid { claim, why, .. } = invalid(&p, &a) else {
        panic!("an undecided cover accepted as an overlap");
    };
    assert_eq!(claim, "verdict");
    assert!(why.contains("no point of X_init or X_goal"), "{why}");
}

#[test]
fn a_heading_axis_is_two_pi_to_1e_13_and_an_arc_is_shorter_than_the_true_circle() {
    let text = std::fs::read_to_string(root().join("specs/park-any-heading.toml")).expect("spec");
    let (lo, hi) = ("-3.141592653589793", "3.141592653589793");
    assert!(text.contains(lo));
    // pi to 11 digits: the period is 4e-13 longer than 2 pi
    let loose = text
        .replace(lo, "-3.14159265359")
        .replace(hi, "3.14159265359");
    let e = load3_text(&loose).expect_err("bounds not 2 pi");
    assert!(format!("{e:?}").contains("2 pi to 1e-13"), "{e:?}");
    // an interval one ulp short of the f64 period is not an arc either:
    // it is shorter than the bounds but not than the circle by the margin
    let near = text.replace(
        "heading = [-0.2, 0.2]",
        "heading = [-3.141592653589793, 3.1415926535897927]",
    );
    let p = load3_text(&near).expect("spec");
    let claim = topocert::certificate::space3::Claim3::Convex {
        id: "goal-contractible".into(),
        set: topocert::certificate::Set::Goal,
    };
    assert!(topocert::certificate::space3::check_claim3(&p, &claim).is_err());
    // and an interval 1e-9 short of it is an arc
    let arc = text.replace(
        "heading = [-0.2, 0.2]",
        "heading = [-3.1415926535, 3.1415926535]",
    );
    let p = load3_text(&arc).expect("spec");
    assert!(topocert::certificate::space3::check_claim3(&p, &claim).is_ok());
}

#[test]
fn coordinates_farther_than_1000_widths_from_the_origin_are_a_located_error() {
    // a wall whose waypoints carry it 1e12 m: its rounding there (1e-4 m)
    // would be 10,000 times the tolerance
    let far = BASE3.replace(
        "motion = { velocity = [1.0, 0.0] }",
        "motion = { waypoints = [[0.0, 0.0, 0.0], [1.0, 1e12, 0.0]] }",
    );
    expect_error3(&far, "[[obstacles]]", "obstacles[0]");
    // a box far from the origin
    let shifted = BASE3.replace(
        "bounds = [[0.0, 10.0], [0.0, 6.0], [0.0, 10.0]]",
        "bounds = [[1e6, 1000010.0], [0.0, 6.0], [0.0, 10.0]]",
    );
    let e = load3_text(&shifted).expect_err("far box");
    assert!(format!("{e:?}").contains("more than 1000 times"), "{e:?}");
    // the plane too: an obstacle vertex at 1e9 with a 10 m box
    let text = std::fs::read_to_string(root().join("specs/pillar-point.toml")).expect("spec");
    let e = spec::load_bytes_any(
        Path::new("specs/far.toml"),
        format!("{text}\n[[obstacles]]\nname = \"far\"\nkind = \"polygon\"\npoints = [[0.0, 0.0], [1e9, 0.0], [0.0, 1.0]]\n").as_bytes(),
        &LoadOptions::default(),
    )
    .expect_err("far vertex");
    assert!(format!("{e:?}").contains("more than 1000 times"), "{e:?}");
}

/// `specs/barrier-removed.toml` with the barrier's `exists` and X_init's
/// time replaced.
fn barrier_text(exists: &str, init_time: f64) -> String {
    let text = std::fs::read_to_string(root().join("specs/barrier-removed.toml")).expect("spec");
    let text = text.replace("exists = [0.0, 5.0]", &format!("exists = {exists}"));
    let init = "outer = 1.6\nat_time = 0.0";
    assert!(text.contains(init));
    text.replace(init, &format!("outer = 1.6\nat_time = {init_time:?}"))
}

/// A Theorem-2 certificate of the barrier spec: both sets inside X_cstr, a
/// 12-gon of radius 1.4 about the barrier's centre (5, 3) in X_init's slice
/// linked by `sigma`, the goal convex, and `extra` claims.
fn barrier_cert(
    p: &Problem3,
    sigma: serde_json::Value,
    extra: &[serde_json::Value],
) -> Certificate3 {
    let spec::Extent::At(t0) = p.init.extent else {
        panic!("a slice X_init")
    };
    let gon: Vec<[f64; 2]> = (0..12)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / 12.0;
            [5.0 + 1.4 * a.cos(), 3.0 + 1.4 * a.sin()]
        })
        .collect();
    let mut claims = vec![
        serde_json::json!({"kind": "inside-cstr", "id": "init-inside-cstr", "set": "init"}),
        serde_json::json!({"kind": "inside-cstr", "id": "goal-inside-cstr", "set": "goal"}),
        serde_json::json!({"kind": "linking-loop", "id": "link", "loop": gon, "at_time": t0,
            "point": [5.0, 3.0], "winding": 1, "sigma": sigma}),
        serde_json::json!({"kind": "convex", "id": "goal-convex", "set": "goal"}),
    ];
    claims.extend_from_slice(extra);
    serde_json::from_value(serde_json::json!({
        "schema": "topocert-certificate", "schema_version": 1, "tool_version": "0.1.0",
        "axes": 3, "spec": {"path": "x.toml", "sha256": "0", "map_sha256": null},
        "verdict": "continuous-infeasible", "reason": "theorem-2", "required_modes": 2,
        "tolerance": p.tolerance(), "claims": claims
    }))
    .expect("a certificate")
}

fn rejected(out: CheckOutcome, claim: &str, words: &str) {
    match out {
        CheckOutcome::Invalid { claim: c, why, .. } => {
            assert_eq!(c, claim, "{why}");
            assert!(why.contains(words), "{why}");
        }
        v => panic!("accepted: {v:?}"),
    }
}

#[test]
fn a_linking_path_must_cross_its_slice_not_only_touch_it() {
    use serde_json::json;
    // D1: the barrier exists from t = -1, before the time axis; sigma rises
    // from below to (q, 0), its last vertex on the low face, and the arc
    // closing it outside the box returns below: not linked. A continuous
    // policy waits until t = 5 and succeeds; the tool says no-obstruction.
    let p = load3_text(&barrier_text("[-1.0, 5.0]", 0.0)).expect("valid");
    let touch = json!([[5.0, 3.0, -1.0], [5.0, 3.0, 0.0]]);
    rejected(
        check3(&p, &barrier_cert(&p, touch.clone(), &[])),
        "link",
        "only touches",
    );
    // the same claim beside the tool's own (valid) lift: a contradiction,
    // refused before either claim is believed
    let lift = json!({"kind": "lifted", "id": "lift", "set": "init", "lift_time": 6.0});
    let with_lift = barrier_cert(&p, touch.clone(), std::slice::from_ref(&lift));
    rejected(check3(&p, &with_lift), "lift", "contradiction");
    assert_eq!(verify3(&p).report.verdict, Verdict::NoObstruction);
    // an obstacle that exists only at the instant t = lo inside the box
    let p = load3_text(&barrier_text("[-1.0, 0.0]", 0.0)).expect("valid");
    rejected(
        check3(&p, &barrier_cert(&p, touch, &[])),
        "link",
        "only touches",
    );
    // the mirror: X_init at the high end t = 10, sigma's first vertex there
    let p = load3_text(&barrier_text("[5.0, 11.0]", 10.0)).expect("valid");
    let up = json!([[5.0, 3.0, 10.0], [5.0, 3.0, 11.0]]);
    rejected(
        check3(&p, &barrier_cert(&p, up, &[])),
        "link",
        "only touches",
    );
    // the sound forms still check: a barrier there throughout, sigma from
    // the low face to the high face, or through (q, 0) as an interior vertex
    let p = load3_text(&barrier_text("[-1.0, 11.0]", 0.0)).expect("valid");
    for sigma in [
        json!([[5.0, 3.0, 0.0], [5.0, 3.0, 10.0]]),
        json!([[5.0, 3.0, -1.0], [5.0, 3.0, 0.0], [5.0, 3.0, 10.0]]),
    ] {
        assert_eq!(
            check3(&p, &barrier_cert(&p, sigma.clone(), &[])),
            CheckOutcome::Valid { claims: 4 },
            "{sigma}"
        );
    }
    // an end at (q, t0) inside the open box is refused, naming why
    let p = load3_text(&barrier_text("[-1.0, 5.0]", 2.0)).expect("valid");
    let inside = json!([[5.0, 3.0, -1.0], [5.0, 3.0, 2.0]]);
    rejected(
        check3(&p, &barrier_cert(&p, inside, &[])),
        "link",
        "interior vertex",
    );
    // the shipped walker certificate: sigma starts at (q, 0) on the low
    // face, the sound form, and keeps checking
    let walker = root().join("proofs/certs/walker.cert.json");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&walker).expect("cert")).expect("json");
    let link = &v["claims"][2];
    assert_eq!(link["kind"], "linking-loop");
    assert_eq!(link["sigma"][0][2], 0.0);
    assert_eq!(link["sigma"][0][0], link["point"][0]);
    assert!(matches!(
        topocert::certificate::check_file(&walker).expect("checks"),
        CheckOutcome::Valid { .. }
    ));
}

#[test]
fn a_heading_or_linking_loop_beside_a_contractibility_claim_is_a_contradiction() {
    // the walker's valid certificate plus a convex claim of X_init: refused
    // as a contradiction, before the convex claim is checked on its own
    let dir = tempfile::tempdir().expect("tempdir");
    let mut v = cert_of(dir.path(), "walker");
    v["claims"]
        .as_array_mut()
        .expect("claims")
        .push(serde_json::json!({"kind": "convex", "id": "init-convex", "set": "init"}));
    let p = load3("walker.toml");
    let cert: Certificate3 = serde_json::from_value(v).expect("cert");
    rejected(check3(&p, &cert), "init-convex", "contradiction");
    // the plane: a winding loop and a rectangles proof of one set
    let ring = root().join("proofs/certs/ring.cert.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&ring).expect("cert")).expect("json");
    let goal_rects = v["claims"]
        .as_array()
        .expect("claims")
        .iter()
        .find(|c| c["kind"] == "contractible")
        .expect("a contractible claim")
        .clone();
    let mut fake = goal_rects.clone();
    fake["set"] = "init".into();
    fake["id"] = "init-contractible".into();
    v["claims"].as_array_mut().expect("claims").push(fake);
    let text = std::fs::read_to_string(root().join("specs/ring.toml")).expect("spec");
    let AnyProblem::Plane(p) = spec::load_bytes_any(
        Path::new("specs/ring.toml"),
        text.as_bytes(),
        &LoadOptions::default(),
    )
    .expect("ring") else {
        panic!("a plane spec")
    };
    let cert: topocert::certificate::Certificate = serde_json::from_value(v).expect("cert");
    rejected(
        topocert::certificate::check(&p, &cert),
        "init-contractible",
        "contradiction",
    );
}

#[test]
fn invalid_spec_beside_an_inside_claim_of_the_overlapping_set_is_a_contradiction() {
    // a 0.9 annulus around a pillar of 1 + footprint: X_init overlaps it
    let p = ring_around_init(0.9);
    let a = verify3(&p);
    assert_eq!(a.report.verdict, Verdict::InvalidSpec);
    let mut v = serde_json::to_value(&a.certificate).expect("json");
    assert_eq!(v["claims"].as_array().expect("claims").len(), 0);
    assert_eq!(
        check3(&p, &serde_json::from_value(v.clone()).expect("c")),
        CheckOutcome::Valid { claims: 0 }
    );
    v["claims"]
        .as_array_mut()
        .expect("claims")
        .push(serde_json::json!({"kind": "inside-cstr", "id": "init-inside-cstr", "set": "init"}));
    rejected(
        check3(&p, &serde_json::from_value(v).expect("cert")),
        "init-inside-cstr",
        "contradiction",
    );
}

/// The offset of a waypoint motion at `t`, in exact rationals from the
/// same f64 inputs (an independent model of `Motion::offset`).
fn exact_offset(w: &[[f64; 3]], t: f64) -> [num_rational::BigRational; 2] {
    use num_rational::BigRational as Q;
    let q = |x: f64| Q::from_float(x).expect("finite");
    let k = w.iter().rposition(|p| p[0] <= t).expect("after the first");
    let s = (q(t) - q(w[k][0])) / (q(w[k + 1][0]) - q(w[k][0]));
    let at = |i: usize, a: usize| q(w[i][a]) - q(w[0][a]);
    [1, 2].map(|a| at(k, a) + s.clone() * (at(k + 1, a) - at(k, a)))
}

#[test]
fn waypoints_far_outside_the_time_window_are_refused_and_would_round_by_thousands_of_tolerances() {
    use num_traits::ToPrimitive;
    // D2: x = 5 + 0.01 t exactly, through waypoints 1e14 s away
    let far = [
        [-3e14, 5.0, 5.0],
        [-1e14, 5.0 - 1e12, 5.0],
        [1e14, 5.0 + 1e12, 5.0],
    ];
    let tol = 1e-8; // 1e-9 of the 10 m box
    let m = spec::Motion::Waypoints(far.to_vec());
    let err = |w: &[[f64; 3]], m: &spec::Motion, t: f64| {
        let e = exact_offset(w, t);
        let o = m.offset(t);
        (0..2)
            .map(|a| (e[a].to_f64().expect("f64") - o[a]).abs())
            .fold(0.0, f64::max)
    };
    let worst = (0..=100)
        .map(|i| err(&far, &m, i as f64 * 0.1))
        .fold(0.0, f64::max);
    assert!(worst > 1e4 * tol, "rounding {worst}");
    // bounded operands (1000 spans and 1000 widths) round within the tolerance
    let near = [
        [-1e4, 5.0, 5.0],
        [-9e3, 5.0 - 9e3, 5.0],
        [1e4, 5.0 + 1e4, 5.0 - 1e4],
    ];
    let m = spec::Motion::Waypoints(near.to_vec());
    let worst = (0..=100)
        .map(|i| err(&near, &m, i as f64 * 0.1))
        .fold(0.0, f64::max);
    assert!(worst < 1e-2 * tol, "rounding {worst}");
    // such a drifter beside X_init (for `inside-cstr`) and between two
    // obstacles (for a hand-over of sigma) is a located error, naming the
    // waypoints, and nothing is written
    let wp = "motion = { waypoints = [[-3e14, 5.0, 5.0], [-1e14, -999999999995.0, 5.0], [1e14, 1000000000005.0, 5.0]] }";
    let drifter = format!(
        "\n[[obstacles]]\nname = \"drifter\"\nkind = \"disc\"\ncenter = [1.15, 3.0]\nradius = 0.05\n{wp}\n"
    );
    let beside = BASE3.replace("\n[init]", &format!("{drifter}\n[init]"));
    expect_error3(
        &beside,
        "waypoints = [[-3e14",
        "obstacles[1].motion.waypoints",
    );
    let handover = BASE3.replace(
        "motion = { velocity = [1.0, 0.0] }",
        &format!("exists = [0.0, 4.0]\n{drifter}exists = [4.0, 10.0]"),
    );
    expect_error3(
        &handover,
        "waypoints = [[-3e14",
        "obstacles[1].motion.waypoints",
    );
    // far times alone, far coordinates alone, a far `exists`, a huge footprint
    for (text, needle, key) in [
        (
            BASE3.replace(
                "motion = { velocity = [1.0, 0.0] }",
                "motion = { waypoints = [[-1e9, 0.0, 0.0], [10.0, 1.0, 0.0]] }",
            ),
            "waypoints",
            "obstacles[0].motion.waypoints",
        ),
        (
            BASE3.replace(
                "motion = { velocity = [1.0, 0.0] }",
                "motion = { waypoints = [[0.0, 0.0, 0.0], [10.0, 1.0, 0.0], [20.0, 1e6, 0.0]] }",
            ),
            "waypoints",
            "obstacles[0].motion.waypoints",
        ),
        (
            BASE3.replace("motion = { velocity = [1.0, 0.0] }", "exists = [-1e9, 5.0]"),
            "exists",
            "obstacles[0].exists",
        ),
        (
            BASE3.replace(
                "[[obstacles]]",
                "[footprint]\nkind = \"disc\"\nradius = 1e9\n\n[[obstacles]]",
            ),
            "radius = 1e9",
            "footprint.radius",
        ),
    ] {
        expect_error3(&text, needle, key);
    }
}

#[test]
fn an_x_init_in_an_obstacle_is_a_located_error_in_three_axes_too() {
    // G16: the three-axis invalid-spec names the file, the line of [init]
    // and the key, as the plane's does
    let text = BASE3.replace(
        "kind = \"annulus\"\ncenter = [3.0, 3.0]\ninner = 0.9\nouter = 1.3",
        "kind = \"disc\"\ncenter = [3.0, 3.0]\nradius = 1.0",
    );
    assert_ne!(text, BASE3);
    expect_error3(&text, "[init]", "init");
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("bad.toml"), &text).expect("write");
    let r = topocert_in(dir.path(), &["verify", "bad.toml"]);
    assert!(
        r.stderr
            .contains("bad.toml:17: `init`: X_init is not inside X_cstr"),
        "{}",
        r.stderr
    );
}

#[test]
fn bad_train_values_are_refused_on_three_axis_specs_too() {
    // G12: [train] is ignored by the three-axis pipeline, but a bad value in
    // it is an error, as on a two-axis spec
    for (train, key) in [
        ("[train]\nenv = \"rover\"\n", "train.env"),
        (
            "[train]\nenv = \"point-mass\"\niterations = \"many\"\n",
            "train.iterations",
        ),
        (
            "[train]\nenv = \"point-mass\"\ngamma = 2.0\n",
            "train.gamma",
        ),
    ] {
        let text = format!("{BASE3}\n{train}");
        let e = load3_text(&text).expect_err(key);
        assert!(format!("{e:?}").contains(key), "{key}: {e:?}");
        let dir = tempfile::tempdir().expect("tempdir");
        std::fs::write(dir.path().join("bad.toml"), &text).expect("write");
        let r = topocert_in(dir.path(), &["verify", "bad.toml"]);
        assert_eq!(r.code, 2, "{key}: {}", r.stderr);
        assert!(r.stderr.contains(key), "{key}: {}", r.stderr);
    }
    // a good [train] is still only a warning
    let p = load3_text(&format!(
        "{BASE3}\n[train]\nenv = \"point-mass\"\niterations = 10\n"
    ))
    .expect("valid");
    assert!(
        p.warnings.iter().any(|w| w.contains("[train] is ignored")),
        "{:?}",
        p.warnings
    );
}

#[test]
fn motion_waypoints_and_footprint_points_count_against_the_vertex_budget() {
    // G4: a walker with 2,000 waypoints, and a 1,500-vertex footprint,
    // against --max-vertices 1000
    let pts: Vec<String> = (0..2000)
        .map(|i| {
            format!(
                "[{:.3}, {:.3}, 0.0]",
                i as f64 * 0.005,
                (i % 7) as f64 * 0.01
            )
        })
        .collect();
    let walker = BASE3.replace(
        "motion = { velocity = [1.0, 0.0] }",
        &format!("motion = {{ waypoints = [{}] }}", pts.join(", ")),
    );
    let ring: Vec<String> = (0..1500)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / 1500.0;
            format!("[{:.6}, {:.6}]", 0.1 * a.cos(), 0.1 * a.sin())
        })
        .collect();
    let footprint = BASE3.replace(
        "[[obstacles]]",
        &format!(
            "[footprint]\nkind = \"polygon\"\npoints = [{}]\n\n[[obstacles]]",
            ring.join(", ")
        ),
    );
    for (text, count) in [(walker, 2000), (footprint, 1500)] {
        let opts = LoadOptions {
            vertex_budget: 1000,
            ..LoadOptions::default()
        };
        let e = spec::load_bytes_any(Path::new("bad.toml"), text.as_bytes(), &opts)
            .expect_err("over the budget");
        let msg: Vec<String> = e.problems().iter().map(|p| p.message.clone()).collect();
        assert!(
            msg.iter()
                .any(|m| m.contains(&format!("have {count} vertices in all"))),
            "{msg:?}"
        );
        let dir = tempfile::tempdir().expect("tempdir");
        std::fs::write(dir.path().join("bad.toml"), &text).expect("write");
        let r = topocert_in(
            dir.path(),
            &["verify", "bad.toml", "--max-vertices", "1000"],
        );
        assert_eq!(r.code, 2, "{}", r.stderr);
        assert!(r.stderr.contains("--max-vertices"), "{}", r.stderr);
        // within the default budget the spec verifies
        let r = topocert_in(dir.path(), &["verify", "bad.toml"]);
        assert_ne!(r.code, 2, "{}", r.stderr);
    }
}

#[test]
fn witness_vertices_are_bounded_operands_too() {
    use serde_json::json;
    // why: on a sigma piece from t = -1e17 to 1e17 the point at a cut time
    // t = 0.5 is interpolated 0.5 m off (0.5 + 1e17 rounds to 1e17)
    let (a, b, t) = (-1e17_f64, 1e17_f64, 0.5_f64);
    let x = a + (t - a) / (b - a) * (b - a);
    assert!((x - t).abs() > 0.4, "{x}");
    // so a sigma vertex beyond 1000 time spans (or plane widths) is refused
    // before anything is computed from it
    let p = load3_text(&barrier_text("[-1.0, 11.0]", 0.0)).expect("valid");
    for sigma in [
        json!([[5.0, 3.0, -1e17], [5.0, 3.0, 0.0], [5.0, 3.0, 10.0]]),
        json!([[5.0, 3.0, 0.0], [5.0, 3.0, 10.0], [1e9, 3.0, 10.5]]),
    ] {
        rejected(
            check3(&p, &barrier_cert(&p, sigma, &[])),
            "link",
            "a vertex of sigma",
        );
    }
    // the same sigma within the bounds still checks
    let near = json!([[5.0, 3.0, -1e4], [5.0, 3.0, 0.0], [5.0, 3.0, 10.0]]);
    let p = load3_text(&barrier_text("[-1e4, 11.0]", 0.0)).expect("valid");
    assert_eq!(
        check3(&p, &barrier_cert(&p, near, &[])),
        CheckOutcome::Valid { claims: 4 }
    );
}

/// Every cell of the indexed rasterization equals the one that asks every
/// obstacle (`rasterize3_plain`): the index only ever leaves out
/// obstacles the predicates would not look at.
fn assert_same_cells(p: &Problem3) {
    let (a, b) = (rasterize3(p), topocert::grid::grid3::rasterize3_plain(p));
    assert_eq!(a.n, b.n);
    let [nx, ny, nz] = a.n;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                assert_eq!(
                    a.cstr(i, j, k),
                    b.cstr(i, j, k),
                    "{}: cell ({i}, {j}, {k})",
                    p.name
                );
            }
        }
    }
    // the scenes are not trivial: each has cells of all three kinds
    assert!(
        a.counts().iter().all(|&c| c > 0),
        "{}: {:?}",
        p.name,
        a.counts()
    );
}

#[test]
fn the_obstacle_index_gives_the_same_cells_on_shipped_specs_crowds_and_parking_lots() {
    for name in [
        "walker.toml",
        "barrier-removed.toml",
        "park-any-heading.toml",
        "straddle-any-heading.toml",
    ] {
        assert_same_cells(&load3(name));
    }
    // users' scenes, coarser cells so that the oracle stays quick
    for seed in 0..3 {
        let p = load3_text(&scenes::hall(40, seed, [20.0, 12.0, 10.0], 4.0)).expect("hall");
        assert_eq!(p.obstacles.len(), 40);
        assert_same_cells(&p);
        let p = load3_text(&scenes::lot(12, seed, [30.0, 20.0], 4.0)).expect("lot");
        assert_eq!(p.obstacles.len(), 12);
        assert_same_cells(&p);
    }
}
