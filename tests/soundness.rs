//! Regression tests for the soundness defects found by adversarial testing
//! (issue 13): each case failed before its fix.

mod common;
use common::*;
use std::path::Path;

/// The issue's counterexample: a disc at (5, 0), starts from (0, -2) to
/// (0, 2), progress 3 m/s, dt 0.1, goal a 0.2 x 4 box centred at `goal_x`.
fn disc_spec(horizon: &str, goal_x: f64) -> String {
    format!(
        r#"version = 1
name = "disc"

[space]
axes = ["x", "y"]
bounds = [[-1.0, 12.0], [-5.0, 5.0]]
cell = 0.05

[[obstacles]]
name = "disc"
kind = "disc"
center = [5.0, 0.0]
radius = 1.0

[init]
kind = "segment"
from = [0.0, -2.0]
to = [0.0, 2.0]

[goal]
kind = "rect"
center = [{goal_x}, 0.0]
size = [0.2, 4.0]

[dynamics]
model = "double-integrator"
progress_axis = "x"
progress_rate = 3.0
control_axis = "y"
initial_velocity = 0.0
velocity_bounds = [-3.0, 3.0]
accel_bounds = [-1.69, 1.69]
dt = 0.1
horizon = {horizon}
"#
    )
}

fn verify_text(dir: &Path, name: &str, text: &str, extra: &[&str]) -> Run {
    std::fs::write(dir.join(name), text).expect("write");
    let mut args = vec!["verify", name, "--json", "-"];
    args.extend_from_slice(extra);
    topocert_in(dir, &args)
}

#[test]
fn a_horizon_that_is_not_whole_steps_is_refused_with_the_nearest_values() {
    let dir = tempfile::tempdir().expect("tempdir");
    for goal_x in [9.75, 9.9] {
        let text = disc_spec("3.25", goal_x);
        let r = verify_text(dir.path(), "h.toml", &text, &["--cert", "h.cert.json"]);
        assert_eq!(r.code, 2, "{}", r.stderr);
        let line = text
            .lines()
            .position(|l| l.starts_with("horizon"))
            .expect("line")
            + 1;
        assert!(r.stderr.contains(&format!("h.toml:{line}")), "{}", r.stderr);
        assert!(r.stderr.contains("dynamics.horizon"), "{}", r.stderr);
        assert!(r.stderr.contains("whole number of steps"), "{}", r.stderr);
        assert!(
            r.stderr.contains("horizon = 3.2 or 3.3"),
            "nearest valid values: {}",
            r.stderr
        );
        assert!(!dir.path().join("h.cert.json").exists());
    }
}

#[test]
fn the_goal_is_placed_at_the_horizon_itself() {
    let dir = tempfile::tempdir().expect("tempdir");
    // 3.3 / 0.1 = 32.999999999999996 in floats: 33 whole steps. Closed form:
    // x(T) = 3 * 3.3 = 9.9, so a goal box [9.8, 10.0] is met and the
    // verdict is the class obstruction of pillar-point ...
    let r = verify_text(dir.path(), "a.toml", &disc_spec("3.3", 9.9), &[]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let rep: Report = serde_json::from_str(&r.stdout).expect("json");
    assert_eq!(rep.verdict, "continuous-infeasible", "{:?}", rep.reasons);
    // ... while [9.65, 9.85] is missed by every trajectory at t = T
    let r = verify_text(
        dir.path(),
        "b.toml",
        &disc_spec("3.3", 9.75),
        &["--cert", "b.cert.json"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let rep: Report = serde_json::from_str(&r.stdout).expect("json");
    assert_eq!(rep.verdict, "infeasible", "{:?}", rep.reasons);
    assert_eq!(topocert_in(dir.path(), &["check", "b.cert.json"]).code, 0);
}

#[test]
fn the_step_is_the_horizon_over_whole_steps() {
    let text = disc_spec("3.3", 9.9);
    let p = topocert::spec::load_bytes(
        Path::new("disc.toml"),
        text.as_bytes(),
        &topocert::spec::LoadOptions::default(),
    )
    .expect("valid");
    let d = p.dynamics.as_ref().expect("dynamics");
    let n = topocert::classes::steps(d);
    assert_eq!(n, 33);
    assert!((d.dt - 0.1).abs() <= 1e-15, "dt {}", d.dt);
    assert_eq!(topocert::classes::time_at(d, n), 3.3);
    assert_eq!(topocert::classes::progress_at(d, 0.0, n), 3.0 * 3.3);
}

/// Writes `cert` (tampered) next to the spec and checks it.
fn check_value(dir: &Path, v: &serde_json::Value) -> Run {
    std::fs::write(
        dir.join("t.cert.json"),
        serde_json::to_string(v).expect("ser"),
    )
    .expect("write");
    topocert_in(dir, &["check", "t.cert.json"])
}

/// A shipped spec and its certificate copied into a fresh folder.
fn shipped(name: &str) -> (tempfile::TempDir, serde_json::Value) {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = format!("{name}.toml");
    std::fs::copy(root().join("specs").join(&spec), dir.path().join(&spec)).expect("copy");
    if name == "office" {
        std::fs::create_dir(dir.path().join("maps")).expect("mkdir");
        for f in ["office.pgm", "office.yaml"] {
            let _ = std::fs::copy(
                root().join("specs/maps").join(f),
                dir.path().join("maps").join(f),
            );
        }
    }
    let r = topocert_in(
        dir.path(),
        &["verify", &spec, "--cert", "c.cert.json", "--json", "-"],
    );
    assert!(r.code == 0, "{name}: {}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("c.cert.json")).expect("read"),
    )
    .expect("json");
    assert_eq!(topocert_in(dir.path(), &["check", "c.cert.json"]).code, 0);
    (dir, v)
}

#[test]
fn check_ties_the_verdict_to_what_the_claims_prove() {
    for name in ["ring", "bypass", "pillar-point", "pillar-slanted"] {
        let (dir, original) = shipped(name);
        let proved = original["verdict"].as_str().expect("verdict").to_string();
        assert_eq!(proved, "continuous-infeasible", "{name}");
        assert_eq!(original["required_modes"], 2, "{name}");
        let lies: Vec<(&str, serde_json::Value)> = vec![
            ("verdict", serde_json::json!("no-obstruction")),
            ("verdict", serde_json::json!("inconclusive")),
            ("verdict", serde_json::json!("banana")),
            ("verdict", serde_json::json!("infeasible")),
            ("verdict", serde_json::json!("continuous-suboptimal")),
            ("required_modes", serde_json::json!(null)),
            ("required_modes", serde_json::json!(1)),
            ("required_modes", serde_json::json!(3)),
            ("required_modes", serde_json::json!(1000)),
            ("reason", serde_json::json!("goal-unreachable")),
            ("reason", serde_json::json!(null)),
        ];
        for (key, value) in lies {
            let mut v = original.clone();
            v[key] = value.clone();
            let r = check_value(dir.path(), &v);
            assert_eq!(r.code, 1, "{name}: {key} = {value} accepted: {}", r.stdout);
            assert!(r.stdout.contains("`verdict`"), "{name}: {}", r.stdout);
        }
    }
}

#[test]
fn check_rejects_an_obstruction_the_claims_do_not_prove() {
    // hallway: no obstruction; its claims prove nothing
    let (dir, original) = shipped("hallway");
    assert_eq!(original["verdict"], "no-obstruction");
    assert_eq!(original["required_modes"], 1);
    for (verdict, reason, modes) in [
        ("continuous-infeasible", "theorem-2", serde_json::json!(2)),
        (
            "continuous-infeasible",
            "class-disjoint",
            serde_json::json!(2),
        ),
        ("infeasible", "goal-unreachable", serde_json::json!(null)),
        ("no-obstruction", "no-obstruction", serde_json::json!(2)),
        ("no-obstruction", "no-obstruction", serde_json::json!(null)),
        ("inconclusive", "init-undecided", serde_json::json!(1)),
        ("invalid-spec", "overlap", serde_json::json!(null)),
        ("banana", "no-obstruction", serde_json::json!(1)),
        // a reason the tool never gives, or none
        ("no-obstruction", "banana", serde_json::json!(1)),
        ("no-obstruction", "", serde_json::json!(1)),
    ] {
        let mut v = original.clone();
        v["verdict"] = serde_json::json!(verdict);
        v["reason"] = serde_json::json!(reason);
        v["required_modes"] = modes.clone();
        let r = check_value(dir.path(), &v);
        assert_eq!(
            r.code, 1,
            "{verdict}/{reason}/{modes} accepted: {}",
            r.stdout
        );
        assert!(r.stdout.contains("`verdict`"), "{}", r.stdout);
    }
    // an honest inconclusive report of the same claims is fine
    let mut v = original.clone();
    v["verdict"] = serde_json::json!("inconclusive");
    v["reason"] = serde_json::json!("init-undecided");
    v["required_modes"] = serde_json::json!(null);
    assert_eq!(check_value(dir.path(), &v).code, 0);
    // a claim about a set or by a method the format does not have is not a certificate
    for (key, value) in [("set", "banana"), ("method", "guess")] {
        let mut v = original.clone();
        let claim = v["claims"]
            .as_array_mut()
            .and_then(|c| c.iter_mut().find(|c| c.get(key).is_some()))
            .expect("a claim with the key");
        claim[key] = serde_json::json!(value);
        let r = check_value(dir.path(), &v);
        assert_eq!(r.code, 2, "{key} = {value}: {}", r.stdout);
        assert!(r.stderr.contains("unknown variant"), "{}", r.stderr);
    }
    // walled-garden proves infeasible: continuous-infeasible understates it
    let (dir, original) = shipped("walled-garden");
    let mut v = original.clone();
    v["verdict"] = serde_json::json!("continuous-infeasible");
    v["required_modes"] = serde_json::json!(2);
    let r = check_value(dir.path(), &v);
    assert_eq!(r.code, 1, "{}", r.stdout);
    assert!(r.stdout.contains("prove infeasible"), "{}", r.stdout);
}

/// A box from (0, 0) to (10, 10) with a wall from y = `y0` to 4 at x in [4, 5].
fn flush_spec(y0: f64, cell: f64) -> String {
    format!(
        r#"version = 1
name = "flush"

[space]
axes = ["x", "y"]
bounds = [[0.0, 10.0], [0.0, 10.0]]
cell = {cell}

[[obstacles]]
name = "wall"
kind = "rect"
center = [4.5, {cy:?}]
size = [1.0, {sy:?}]

[init]
kind = "point"
at = [1.0, 8.0]

[goal]
kind = "rect"
center = [9.0, 8.0]
size = [1.0, 1.0]
"#,
        cy = 0.5 * (y0 + 4.0),
        sy = 4.0 - y0
    )
}

#[test]
fn an_obstacle_flush_with_the_border_makes_no_hole() {
    let dir = tempfile::tempdir().expect("tempdir");
    for cell in [0.5, 0.3, 0.1, 0.07, 0.033] {
        let r = verify_text(dir.path(), "f.toml", &flush_spec(0.0, cell), &[]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let rep: Report = serde_json::from_str(&r.stdout).expect("json");
        assert_eq!(rep.topology.holes, 0, "flush wall at cell {cell}");
        assert_eq!(rep.topology.components, 1);
    }
    // the same wall lifted off the border by 0.2 m is a hole (at every cell
    // small enough to hold a Blocked cell inside the 1 m wide wall)
    for cell in [0.3, 0.1, 0.07, 0.033] {
        let r = verify_text(dir.path(), "g.toml", &flush_spec(0.2, cell), &[]);
        let rep: Report = serde_json::from_str(&r.stdout).expect("json");
        assert_eq!(rep.topology.holes, 1, "lifted wall at cell {cell}");
    }
    // on the other borders too: the wall turned to touch x = 10
    let text = flush_spec(0.0, 0.1)
        .replace("center = [4.5, 2.0]", "center = [8.0, 4.5]")
        .replace("size = [1.0, 4.0]", "size = [4.0, 1.0]")
        .replace("center = [9.0, 8.0]", "center = [9.0, 1.0]");
    let r = verify_text(dir.path(), "h.toml", &text, &[]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let rep: Report = serde_json::from_str(&r.stdout).expect("json");
    assert_eq!(rep.topology.holes, 0, "{text}");
}
