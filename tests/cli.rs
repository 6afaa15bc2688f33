//! The binary on every shipped spec: verdicts, exit codes, JSON, pictures,
//! certificates and `check` (including tampered certificates).

mod common;
use common::*;

/// (spec, verdict, exit code without --policy, exit code with --policy continuous)
const SHIPPED: &[(&str, &str, i32, i32)] = &[
    ("specs/ring.toml", "continuous-infeasible", 0, 1),
    ("specs/thin-wall.toml", "continuous-infeasible", 0, 1),
    ("specs/office.toml", "continuous-infeasible", 0, 1),
    ("specs/walled-garden.toml", "infeasible", 0, 1),
    ("specs/two-rings.toml", "no-obstruction", 0, 0),
    ("specs/hallway.toml", "no-obstruction", 0, 0),
    ("specs/bypass.toml", "continuous-infeasible", 0, 1),
    ("specs/bypass-point.toml", "continuous-infeasible", 0, 1),
    ("specs/encounter.toml", "continuous-infeasible", 0, 1),
    ("specs/bypass-far.toml", "continuous-suboptimal", 0, 0),
    ("specs/slalom.toml", "no-obstruction", 0, 0),
    ("specs/pillar-point.toml", "continuous-infeasible", 0, 1),
    ("specs/pillar-region.toml", "continuous-infeasible", 0, 1),
    ("specs/pillar-slanted.toml", "continuous-infeasible", 0, 1),
];

#[test]
fn every_shipped_spec_has_its_verdict_and_exit_codes() {
    for (spec, verdict, code, code_cont) in SHIPPED {
        let (r, rep) = report(spec, &[]);
        assert_eq!(rep.verdict, *verdict, "{spec}");
        assert_eq!(r.code, *code, "{spec}: {}", r.stderr);
        assert_eq!(rep.version, 1);
        assert!(!rep.reasons.is_empty(), "{spec} gives a reason");
        assert!(rep.timings_ms.contains_key("total"));
        assert!(rep.topology.cells[0] > 0 && rep.topology.cell > 0.0);
        let (r2, _) = report(spec, &["--policy", "continuous"]);
        assert_eq!(r2.code, *code_cont, "{spec} --policy continuous");
        // the human summary names the verdict
        let h = topocert(&["verify", spec]);
        assert!(h.stdout.contains(verdict), "{spec}: {}", h.stdout);
    }
}

#[test]
fn ring_is_theorem_2_around_the_pillar() {
    let (_, rep) = report("specs/ring.toml", &[]);
    assert_eq!(rep.reasons[0].kind, "theorem-2");
    assert!(rep.reasons[0].detail.contains("pillar"));
    assert_eq!(rep.init.contractible, Some(false));
    assert_eq!(rep.goal.contractible, Some(true));
    assert_eq!(rep.required_modes, Some(2));
    assert_eq!(rep.topology.components, 1);
    assert_eq!(rep.topology.holes, 1);
    let w = rep.init.witness.expect("witness");
    assert_eq!(w.winding.abs(), 1);
    assert_eq!(w.obstacle, "pillar");
    // the witness point is in the pillar, every loop vertex in the ring
    assert!(w.point[0].hypot(w.point[1]) <= 0.5);
    for q in &w.loop_pts {
        let r = q[0].hypot(q[1]);
        assert!((1.5..=2.0).contains(&r), "vertex {q:?} at radius {r}");
    }
    // simplified: far fewer vertices than the ~190 cells of the staircase
    assert!(w.loop_pts.len() < 40, "{} vertices", w.loop_pts.len());
    assert!(rep.critical_states.is_empty() && rep.classes.is_empty());
}

#[test]
fn mixture_policies_are_ruled_out_below_required_modes() {
    assert_eq!(
        topocert(&["verify", "specs/ring.toml", "--policy", "mixture:1"]).code,
        1
    );
    assert_eq!(
        topocert(&["verify", "specs/ring.toml", "--policy", "mixture:2"]).code,
        0
    );
    assert_eq!(
        topocert(&[
            "verify",
            "specs/walled-garden.toml",
            "--policy",
            "mixture:8"
        ])
        .code,
        1
    );
    assert_eq!(
        topocert(&["verify", "specs/hallway.toml", "--policy", "mixture:1"]).code,
        0
    );
    let bad = topocert(&["verify", "specs/ring.toml", "--policy", "mixture:x"]);
    assert_eq!(bad.code, 2);
    assert!(bad.stderr.contains("mixture:K"));
}

#[test]
fn json_stdout_is_exactly_one_document() {
    let r = topocert(&["verify", "specs/ring.toml", "--json", "-"]);
    let mut de = serde_json::Deserializer::from_str(&r.stdout).into_iter::<serde_json::Value>();
    let first = de.next().expect("one document").expect("valid JSON");
    assert!(de.next().is_none(), "exactly one JSON document");
    for key in [
        "version",
        "spec",
        "verdict",
        "reasons",
        "topology",
        "init",
        "goal",
        "classes",
        "critical_states",
        "required_modes",
        "certificate",
        "timings_ms",
    ] {
        assert!(first.get(key).is_some(), "missing {key}");
    }
}

#[test]
fn certificates_round_trip_and_tampering_is_caught() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = dir.path().join("ring.toml");
    std::fs::copy(root().join("specs/ring.toml"), &spec).expect("copy");
    let cert = dir.path().join("ring.cert.json");
    let r = topocert_in(
        dir.path(),
        &[
            "verify",
            "ring.toml",
            "--cert",
            "ring.cert.json",
            "--json",
            "-",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let rep: Report = serde_json::from_str(&r.stdout).expect("json");
    assert_eq!(rep.certificate.as_deref(), Some("ring.cert.json"));
    assert_eq!(
        topocert_in(dir.path(), &["check", "ring.cert.json"]).code,
        0
    );

    let original: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cert).expect("read")).expect("json");
    let claim = |v: &serde_json::Value, id: &str| -> usize {
        v["claims"]
            .as_array()
            .expect("claims")
            .iter()
            .position(|c| c["id"] == id)
            .expect("claim")
    };
    let cases: Vec<Tamper> = vec![
        (
            "init-noncontractible",
            Box::new(|v| {
                let k = claim(v, "init-noncontractible");
                v["claims"][k]["winding"] = serde_json::json!(2);
            }),
        ),
        (
            "init-noncontractible",
            Box::new(|v| {
                let k = claim(v, "init-noncontractible");
                v["claims"][k]["point"] = serde_json::json!([0.0, 1.7]);
            }),
        ),
        (
            "init-noncontractible",
            Box::new(|v| {
                let k = claim(v, "init-noncontractible");
                v["claims"][k]["loop"][0] = serde_json::json!([0.0, 0.0]);
            }),
        ),
        (
            "goal-contractible",
            Box::new(|v| {
                let k = claim(v, "goal-contractible");
                v["claims"][k]["rects"][0] = serde_json::json!([-1.0, -1.0, 4.0, 1.0]);
            }),
        ),
        (
            "goal-contractible",
            Box::new(|v| {
                let k = claim(v, "goal-contractible");
                v["claims"][k]["rects"] = serde_json::json!([[3.0, -0.1, 3.2, 0.1]]);
            }),
        ),
        (
            "verdict",
            Box::new(|v| {
                let k = claim(v, "goal-contractible");
                v["claims"].as_array_mut().expect("claims").remove(k);
            }),
        ),
        (
            "spec",
            Box::new(|v| {
                v["spec"]["sha256"] = serde_json::json!("00");
            }),
        ),
    ];
    assert_tampering_caught(dir.path(), &original, &cases);
    // editing the spec invalidates the hash
    std::fs::write(
        &spec,
        std::fs::read_to_string(&spec)
            .expect("read")
            .replace("radius = 0.5", "radius = 0.4"),
    )
    .expect("write");
    let r = topocert_in(dir.path(), &["check", "ring.cert.json"]);
    assert_eq!(r.code, 1);
    assert!(r.stdout.contains("`spec`"));
    // unreadable certificates exit 2
    std::fs::write(dir.path().join("junk.json"), b"\x00\x01garbage").expect("write");
    assert_eq!(topocert_in(dir.path(), &["check", "junk.json"]).code, 2);
    assert_eq!(topocert_in(dir.path(), &["check", "missing.json"]).code, 2);
}

#[test]
fn shipped_certificates_check() {
    let mut n = 0;
    for e in std::fs::read_dir(root().join("proofs/certs")).expect("proofs/certs") {
        let p = e.expect("entry").path();
        if p.to_string_lossy().ends_with(".cert.json") {
            let r = topocert(&["check", &p.to_string_lossy()]);
            assert_eq!(r.code, 0, "{}: {}", p.display(), r.stdout);
            n += 1;
        }
    }
    assert!(n >= 8, "certificates for the shipped specs ({n})");
}

#[test]
fn pictures_are_written_in_both_formats() {
    let dir = tempfile::tempdir().expect("tempdir");
    for ext in ["svg", "png"] {
        let out = dir.path().join(format!("ring.{ext}"));
        let r = topocert(&[
            "verify",
            "specs/ring.toml",
            "--render",
            &out.to_string_lossy(),
        ]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let bytes = std::fs::read(&out).expect("picture");
        assert!(bytes.len() > 2000);
        if ext == "svg" {
            let s = String::from_utf8_lossy(&bytes);
            assert!(s.contains("<svg") && s.contains("witness loop"));
        } else {
            assert_eq!(&bytes[1..4], b"PNG");
        }
    }
    let out = dir.path().join("bypass.svg");
    assert_eq!(
        topocert(&["render", "specs/bypass.toml", "-o", &out.to_string_lossy()]).code,
        0
    );
    let svg = std::fs::read_to_string(&out).expect("svg");
    assert!(
        svg.contains("optimal cost") && svg.contains("parked-car: left"),
        "class picture"
    );
    let out = dir.path().join("office.png");
    assert_eq!(
        topocert(&["render", "specs/office.toml", "-o", &out.to_string_lossy()]).code,
        0
    );
    assert!(out.exists());
    let bad = dir.path().join("ring.gif");
    let r = topocert(&["render", "specs/ring.toml", "-o", &bad.to_string_lossy()]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("svg"));
    assert!(!bad.exists(), "nothing half-written");
}

#[test]
fn help_and_version() {
    for sub in ["verify", "check", "render"] {
        let r = topocert(&[sub, "--help"]);
        assert_eq!(r.code, 0);
        assert!(r.stdout.contains("Examples"), "{sub} --help shows examples");
    }
    let v = topocert(&["--version"]);
    assert_eq!(v.code, 0);
    assert!(v.stdout.contains(env!("CARGO_PKG_VERSION")));
    assert_eq!(topocert(&[]).code, 2);
}

#[test]
fn cell_override_changes_the_grid_not_the_verdict() {
    let (_, a) = report("specs/ring.toml", &["--cell", "0.1"]);
    assert_eq!(a.topology.cells, [100, 100]);
    assert_eq!(a.verdict, "continuous-infeasible");
    // far too coarse: undecided, never a wrong answer
    let (r, b) = report("specs/ring.toml", &["--cell", "1.0"]);
    assert_eq!(b.verdict, "inconclusive");
    assert_eq!(r.code, 3);
    assert!(b.reasons[0].detail.contains("--cell"));
}

#[test]
fn trainer_keys_we_do_not_know_warn_but_verify() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(root().join("specs/ring.toml"))
        .expect("read")
        .replace(
            "env = \"point-mass\"",
            "env = \"point-mass\"\nalgorithm = \"mupo\"\niterations = 500",
        );
    std::fs::write(dir.path().join("ring.toml"), text).expect("write");
    let r = topocert_in(dir.path(), &["verify", "ring.toml"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr.contains("`algorithm`") && !r.stderr.contains("`iterations`"),
        "{}",
        r.stderr
    );
    // a known key with a bad value is an error
    let bad = std::fs::read_to_string(dir.path().join("ring.toml"))
        .expect("read")
        .replace("iterations = 500", "iterations = -5");
    std::fs::write(dir.path().join("ring.toml"), bad).expect("write");
    let r = topocert_in(dir.path(), &["verify", "ring.toml"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("train.iterations"), "{}", r.stderr);
}

#[test]
fn bypass_is_class_disjoint_with_a_switch_near_zero() {
    let (_, rep) = report("specs/bypass.toml", &[]);
    assert_eq!(rep.reasons[0].kind, "class-disjoint");
    assert_eq!(rep.required_modes, Some(2));
    assert_eq!(rep.classes.len(), 2);
    for c in &rep.classes {
        for key in [
            "id",
            "label",
            "feasible",
            "infeasible",
            "undecided",
            "optimal",
        ] {
            assert!(c.get(key).is_some(), "class field {key}");
        }
        assert!(
            c["infeasible"].as_u64().expect("count") > 0,
            "each class fails from some start"
        );
        assert!(
            c["feasible"].as_u64().expect("count") > 0,
            "each class works from some start"
        );
        // the interval graph's homotopy class this class stands for
        assert_eq!(
            c["homotopy_classes"],
            serde_json::json!([c["label"]]),
            "{c}"
        );
    }
    let st = rep.class_stats.as_ref().expect("class_stats");
    assert_eq!(st["graph"]["homotopy_classes"], 2, "{st}");
    assert_eq!(st["graph"]["paths"], 2, "{st}");
    let labels: Vec<&str> = rep
        .classes
        .iter()
        .map(|c| c["label"].as_str().expect("label"))
        .collect();
    assert!(
        labels.iter().any(|l| l.contains("parked-car: left"))
            && labels.iter().any(|l| l.contains("parked-car: right"))
    );
    // the optimal class switches near y0 = 0, by symmetry
    assert!(
        rep.critical_states
            .iter()
            .any(|q| q[0] == 0.0 && q[1].abs() < 0.05),
        "{:?}",
        rep.critical_states
    );
    // certified infeasibility thresholds bracket the kinematic one (about +-0.54)
    assert!(
        rep.critical_states
            .iter()
            .any(|q| q[1] < -0.54 && q[1] > -1.0),
        "{:?}",
        rep.critical_states
    );
    assert!(rep.timings_ms.contains_key("classes"));
}

#[test]
fn tampered_class_certificates_are_rejected() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::copy(
        root().join("specs/bypass.toml"),
        dir.path().join("bypass.toml"),
    )
    .expect("copy");
    let r = topocert_in(
        dir.path(),
        &["verify", "bypass.toml", "--cert", "b.cert.json"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(topocert_in(dir.path(), &["check", "b.cert.json"]).code, 0);
    let original: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("b.cert.json")).expect("read"),
    )
    .expect("json");
    let class_claim = original["claims"]
        .as_array()
        .expect("claims")
        .iter()
        .position(|c| c["kind"] == "class-infeasible")
        .expect("class claim");
    let walls = original["claims"]
        .as_array()
        .expect("claims")
        .iter()
        .position(|c| c["kind"] == "walls")
        .expect("walls");
    let cases: Vec<Tamper> = vec![
        (
            "class-",
            Box::new(|v| {
                // halved, then one entry moved by the ray's own size, so the
                // residual A^T y is of the ray's scale
                let ray = v["claims"][class_claim]["ray"].as_array_mut().expect("ray");
                let size = ray
                    .iter()
                    .map(|y| y.as_f64().expect("f64").abs())
                    .fold(0.0, f64::max);
                for y in ray.iter_mut() {
                    *y = serde_json::json!(y.as_f64().expect("f64") * 0.5);
                }
                ray[2] = serde_json::json!(ray[2].as_f64().expect("f64") + size);
            }),
        ),
        (
            "class-",
            Box::new(|v| {
                let ray = v["claims"][class_claim]["ray"].as_array_mut().expect("ray");
                for y in ray.iter_mut() {
                    *y = serde_json::json!(0.0);
                }
            }),
        ),
        (
            "class-",
            Box::new(|v| {
                v["claims"][class_claim]["start"][1] = serde_json::json!(9.0);
            }),
        ),
        (
            "walls",
            Box::new(|v| {
                v["claims"][walls]["walls"][0][3] = serde_json::json!(4.0);
            }),
        ),
        (
            "class-",
            Box::new(|v| {
                let k = v["claims"]
                    .as_array()
                    .expect("claims")
                    .iter()
                    .position(|c| c["kind"] == "class-feasible")
                    .expect("feasible claim");
                v["claims"][k]["accel"][40] = serde_json::json!(0.123456);
            }),
        ),
        (
            "class-",
            Box::new(|v| {
                let k = v["claims"]
                    .as_array()
                    .expect("claims")
                    .iter()
                    .position(|c| c["kind"] == "class-feasible")
                    .expect("feasible claim");
                let s = v["claims"][k]["sides"][0].as_bool().expect("side");
                v["claims"][k]["sides"][0] = serde_json::json!(!s);
            }),
        ),
        (
            "walls",
            Box::new(|v| {
                v["claims"][walls]["walls"][0][1] = serde_json::json!(1.0);
            }),
        ),
        (
            "verdict",
            Box::new(|v| {
                v["claims"]
                    .as_array_mut()
                    .expect("claims")
                    .remove(class_claim);
            }),
        ),
    ];
    assert_tampering_caught(dir.path(), &original, &cases);
}

#[test]
fn beyond_max_classes_the_prefix_search_gives_the_enumerations_verdict() {
    // 8 classes, --max-classes 4: the classes are not enumerated; branch
    // and bound over prefixes finds the same cheapest class from every start
    let (r, rep) = report("specs/slalom.toml", &["--max-classes", "4"]);
    let (r0, rep0) = report("specs/slalom.toml", &[]);
    assert_eq!((r.code, r0.code), (0, 0));
    assert_eq!(rep.verdict, "no-obstruction");
    assert_eq!(rep.verdict, rep0.verdict);
    let class = "cone-1: right (-y), cone-2: left (+y), cone-3: right (-y)";
    for d in [&rep.reasons[0].detail, &rep0.reasons[0].detail] {
        assert!(d.contains(class), "{d}");
    }
    assert!(
        rep.reasons[0]
            .detail
            .contains("branch and bound over the prefixes")
            && rep.reasons[0].detail.contains("3 chains (8 classes)"),
        "{}",
        rep.reasons[0].detail
    );
}

#[test]
fn far_bypass_reports_the_gap_of_a_continuous_policy() {
    let r = topocert(&["verify", "specs/bypass-far.toml", "--json", "-"]);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).expect("json");
    assert_eq!(v["verdict"], "continuous-suboptimal");
    assert_eq!(v["reasons"][0]["kind"], "class-switch");
    assert!(v["gap"]["mean"].as_f64().expect("mean") >= 0.0);
    assert!(v["gap"]["worst"].as_f64().expect("worst") >= v["gap"]["mean"].as_f64().expect("mean"));
    assert_eq!(v["required_modes"], 1);
    assert!(
        v["critical_states"]
            .as_array()
            .expect("critical")
            .iter()
            .any(|q| q[1].as_f64().expect("y").abs() < 0.05)
    );
}

/// `verify --threads N`: the report does not depend on the thread count
/// (timings masked), and a count outside 1..=256 is refused.
#[test]
fn verify_gives_the_same_report_on_one_thread_and_on_two() {
    fn masked(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.retain(|k, _| k != "timings_ms" && !k.ends_with("per_s") && k != "ms");
                m.values_mut().for_each(masked);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(masked),
            _ => {}
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let mut docs = Vec::new();
    for t in ["1", "2"] {
        let out = dir.path().join(format!("r{t}.json"));
        let r = common::topocert(&[
            "verify",
            "specs/pillar-point.toml",
            "--threads",
            t,
            "--json",
            out.to_str().unwrap(),
        ]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert_eq!(v["verdict"], "continuous-infeasible");
        // the sweep ran (84 programs, spans included)
        assert!(v["class_stats"]["solves"].as_u64().unwrap() > 50);
        masked(&mut v);
        docs.push(v);
    }
    assert_eq!(docs[0], docs[1]);
    let r = common::topocert(&["verify", "specs/pillar-point.toml", "--threads", "0"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
}
