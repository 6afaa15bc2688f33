//! Helpers shared by the integration tests: run the real binary, read its
//! JSON with our own types (as a consumer would).
#![allow(dead_code)]

pub mod scenes;

use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub struct Run {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

pub fn topocert(args: &[&str]) -> Run {
    topocert_in(&root(), args)
}

pub fn topocert_in(dir: &Path, args: &[&str]) -> Run {
    let out: Output = Command::new(env!("CARGO_BIN_EXE_topocert"))
        .args(args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .output()
        .expect("binary runs");
    let r = Run {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    };
    assert!(
        !r.stderr.contains("panicked"),
        "the binary panicked: {}",
        r.stderr
    );
    r
}

#[derive(Debug, Deserialize)]
pub struct Reason {
    pub kind: String,
    pub detail: String,
}

#[derive(Debug, Deserialize)]
pub struct Topology {
    pub cells: [usize; 2],
    pub cell: f64,
    pub components: usize,
    pub holes: usize,
}

#[derive(Debug, Deserialize)]
pub struct Witness {
    #[serde(rename = "loop")]
    pub loop_pts: Vec<[f64; 2]>,
    pub point: [f64; 2],
    pub winding: i64,
    pub obstacle: String,
}

#[derive(Debug, Deserialize)]
pub struct SetInfo {
    pub contractible: Option<bool>,
    pub witness: Option<Witness>,
}

#[derive(Debug, Deserialize)]
pub struct Report {
    pub version: u32,
    pub spec: String,
    pub verdict: String,
    pub reasons: Vec<Reason>,
    pub topology: Topology,
    pub init: SetInfo,
    pub goal: SetInfo,
    pub classes: Vec<serde_json::Value>,
    pub critical_states: Vec<[f64; 2]>,
    pub required_modes: Option<u32>,
    pub certificate: Option<String>,
    /// With [dynamics]: starts, classes, solves, the interval graph.
    #[serde(default)]
    pub class_stats: Option<serde_json::Value>,
    pub timings_ms: std::collections::BTreeMap<String, f64>,
}

pub fn report(spec: &str, extra: &[&str]) -> (Run, Report) {
    let mut args = vec!["verify", spec, "--json", "-"];
    args.extend_from_slice(extra);
    let r = topocert(&args);
    let rep: Report =
        serde_json::from_str(&r.stdout).unwrap_or_else(|e| panic!("bad JSON ({e}): {}", r.stdout));
    (r, rep)
}

/// A change to a certificate's JSON and the claim id (prefix) `check` must name.
pub type Tamper<'a> = (&'a str, Box<dyn Fn(&mut serde_json::Value) + 'a>);

/// Writes each tampered copy of `original` into `dir` and asserts that
/// `topocert check` rejects it (exit 1) naming the expected claim.
pub fn assert_tampering_caught(dir: &Path, original: &serde_json::Value, cases: &[Tamper]) {
    for (n, (expect, tamper)) in cases.iter().enumerate() {
        let mut v = original.clone();
        tamper(&mut v);
        let name = format!("t{n}.cert.json");
        std::fs::write(dir.join(&name), serde_json::to_string(&v).expect("ser")).expect("write");
        let r = topocert_in(dir, &["check", &name]);
        assert_eq!(r.code, 1, "case {n}: {}", r.stdout);
        assert!(
            r.stdout.contains(&format!("`{expect}")),
            "case {n} names {expect}: {}",
            r.stdout
        );
    }
}

/// A small valid spec (a box, one block, point X_init and X_goal) that the
/// bad-input tests break one line at a time.
pub const SMALL_SPEC: &str = r#"version = 1
name = "bad"

[space]
axes = ["x", "y"]
bounds = [[0.0, 10.0], [0.0, 10.0]]
cell = 0.1

[[obstacles]]
name = "block"
kind = "rect"
center = [5.0, 5.0]
size = [1.0, 1.0]

[init]
kind = "point"
at = [1.0, 1.0]

[goal]
kind = "point"
at = [9.0, 9.0]
"#;

/// What the analysis of a spec must decide: the data-driven form of the
/// verdict tests ([`assert_decides`]).
pub struct Expect<'a> {
    pub verdict: topocert::analysis::Verdict,
    pub modes: Option<u32>,
    /// A reason of this kind is given ...
    pub kind: topocert::analysis::ReasonKind,
    /// ... and its detail contains each of these.
    pub detail: &'a [&'a str],
}

/// Asserts that `a`, the analysis of `p`, decides what `e` says, and that
/// `check` accepts its certificate from the spec alone.
pub fn assert_decides(p: &topocert::spec::Problem, a: &topocert::analysis::Analysis, e: &Expect) {
    let r = &a.report;
    assert_eq!(r.verdict, e.verdict, "{:?}", r.reasons);
    assert_eq!(r.required_modes, e.modes, "{:?}", r.reasons);
    let reason = r
        .reasons
        .iter()
        .find(|x| x.kind == e.kind)
        .unwrap_or_else(|| panic!("no {} reason in {:?}", e.kind, r.reasons));
    for part in e.detail {
        assert!(
            reason.detail.contains(part),
            "{part:?} not in {}",
            reason.detail
        );
    }
    assert_eq!(
        topocert::certificate::check(p, &a.certificate),
        topocert::certificate::CheckOutcome::Valid {
            claims: a.certificate.claims.len()
        }
    );
}

/// The policy network of a committed run, as `prove` and `check` read it.
pub fn policy_net(run: &str) -> topocert::kernel::policy::PolicyNet {
    let ck = root().join(run).join("checkpoint");
    let rj = std::fs::read(ck.join("run.json")).expect("run.json");
    let st = std::fs::read(ck.join("policy.safetensors")).expect("tensors");
    topocert::kernel::policy::PolicyNet::from_run(&rj, &st).expect("a net")
}

/// The lies every policy certificate must be caught in, whatever its
/// simulator: a shrunken goal box (piece 0's positions leave it), a goal
/// box far from X_goal, two overlapping pieces, another run file (or
/// model), another gate rule.
pub fn policy_cert_tampers() -> Vec<Tamper<'static>> {
    let id = "pieces-proven";
    vec![
        (
            id,
            Box::new(|v| {
                let b = &mut v["claims"][0]["goal_boxes"][0];
                let (x, y) = (b[0].as_f64().unwrap(), b[1].as_f64().unwrap());
                *b = serde_json::json!([x, y, x + 1e-9, y + 1e-9]);
            }),
        ),
        (
            id,
            Box::new(|v| v["claims"][0]["goal_boxes"][0] = serde_json::json!([5.0, 3.0, 5.1, 3.1])),
        ),
        (
            id,
            Box::new(|v| {
                let p = v["claims"][0]["pieces"][0].clone();
                let b = v["claims"][0]["goal_boxes"][0].clone();
                v["claims"][0]["pieces"].as_array_mut().unwrap().push(p);
                v["claims"][0]["goal_boxes"].as_array_mut().unwrap().push(b);
            }),
        ),
        (
            "policy",
            Box::new(|v| {
                // the run file, or an ONNX policy's model
                let key = if v["policy"].get("model").is_some() {
                    "model"
                } else {
                    "run"
                };
                v["policy"][key]["sha256"] = "00".into()
            }),
        ),
        (
            "policy",
            Box::new(|v| {
                // another rule than the one proven
                let other = if v["policy"]["gate"] == "single" {
                    "argmax"
                } else {
                    "single"
                };
                v["policy"]["gate"] = other.into()
            }),
        ),
    ]
}

/// pillar-point with a tall box (y up to 30) and the pillar moved out of
/// the way (a disc of radius 0.2 at y = -4.5): the closed-form reach-set
/// tests of `prove`, which let the point mass climb for 3.3 s.
pub fn wide_pillar_point(dir: &Path) -> topocert::spec::Problem {
    let spec = std::fs::read_to_string(root().join("specs/pillar-point.toml"))
        .expect("spec")
        .replace(
            "bounds = [[-1.0, 12.0], [-5.0, 5.0]]",
            "bounds = [[-1.0, 12.0], [-5.0, 30.0]]",
        )
        .replace(
            "center = [5.0, 0.0]\nradius = 1.0",
            "center = [5.0, -4.5]\nradius = 0.2",
        );
    let sp = dir.join("wide.toml");
    std::fs::write(&sp, spec).expect("write");
    topocert::spec::load(&sp, &Default::default()).expect("spec")
}

/// How far the point mass of pillar-point moves along y in `t` seconds from
/// rest under a constant acceleration `acc > 0`, braking at the velocity
/// bound 3 m/s once reached.
pub fn climb(acc: f64, t: f64) -> f64 {
    let t_star = 3.0 / acc;
    if t <= t_star {
        0.5 * acc * t * t
    } else {
        0.5 * acc * t_star * t_star + 3.0 * (t - t_star)
    }
}

// tests/data/pass-pillar.toml's point mass, for hand-written controllers

/// Position and velocity from an observation: normalized by the space
/// (centre (6, 0), half extents (8, 4)) and the speed limit 2.
pub fn state_of(o: &[f32]) -> (f64, f64, f64, f64) {
    (
        6.0 + 8.0 * o[0] as f64,
        4.0 * o[1] as f64,
        2.0 * o[2] as f64,
        2.0 * o[3] as f64,
    )
}

/// The action that holds 1 m/s along x and steers toward the lane y = target.
pub fn toward(target: f64, y: f64, vx: f64, vy: f64) -> [f64; 2] {
    let ay = (4.0 * (target - y) - 3.0 * vy) / 2.0;
    let ax = (1.0 - vx) * 2.0 / 2.0;
    [ax.clamp(-1.0, 1.0), ay.clamp(-1.0, 1.0)]
}

/// tests/data/pass-pillar.toml, its simulator, and its X_init as one piece
/// (x = 0, y in [-2, 2]).
pub fn pass_pillar() -> (
    topocert::spec::Problem,
    topocert::sim::Sim,
    topocert::falsify::Piece,
) {
    let p = topocert::spec::load(
        Path::new("tests/data/pass-pillar.toml"),
        &Default::default(),
    )
    .expect("spec");
    let sim = topocert::sim::Sim::from_problem(&p).expect("sim");
    let piece = topocert::falsify::Piece {
        points: vec![[0.0, -2.0], [0.0, 2.0]],
        closed: false,
        source: "init".into(),
    };
    (p, sim, piece)
}
