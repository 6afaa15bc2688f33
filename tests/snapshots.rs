//! Snapshots of what users read, reviewed in the commit that changes them
//! (insta; accept a reviewed change with `INSTA_UPDATE=always cargo test
//! --release --test snapshots`): the human `verify` output of every
//! shipped spec, and one JSON document per command that writes one.
//! Timings are redacted. `verify` and `check` are the same on every CPU
//! (no runtime kernel choice), so their documents are kept whole; `act`,
//! `falsify` and `prove` run a network whose matrix kernels the CPU picks,
//! so theirs keep the keys, strings and booleans, with numbers as `<n>` and
//! each array as its first element.

mod common;
use common::*;
use serde_json::Value;

/// The human output with its timings redacted.
fn human(s: &str) -> String {
    s.lines()
        .map(|l| {
            if l.starts_with("time: ") {
                "time: [redacted]".to_string()
            } else if let Some((head, _)) = l.split_once(" convex programs, ") {
                format!("{head} convex programs, [redacted] solves/s")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Timings out of a report.
fn untimed(mut v: Value) -> Value {
    if let Some(t) = v.get_mut("timings_ms").and_then(Value::as_object_mut) {
        for x in t.values_mut() {
            *x = Value::from("[redacted]");
        }
    }
    if let Some(s) = v.get_mut("class_stats") {
        s["solves_per_s"] = Value::from("[redacted]");
        if let Some(g) = s.get_mut("graph").filter(|g| g.is_object()) {
            g["ms"] = Value::from("[redacted]");
        }
    }
    v
}

/// The document's shape: keys, strings and booleans; numbers as `<n>`;
/// each array as its first element.
fn shape(v: &Value) -> Value {
    match v {
        Value::Number(_) => Value::from("<n>"),
        Value::Array(a) => Value::Array(a.first().map(shape).into_iter().collect()),
        Value::Object(o) => Value::Object(o.iter().map(|(k, x)| (k.clone(), shape(x))).collect()),
        x => x.clone(),
    }
}

fn json_of(args: &[&str]) -> Value {
    let r = topocert(args);
    serde_json::from_str(&r.stdout).unwrap_or_else(|e| panic!("{args:?}: {e}\n{}", r.stderr))
}

fn pretty(v: &Value) -> String {
    serde_json::to_string_pretty(v).expect("json")
}

#[test]
fn the_human_verify_output_of_every_shipped_spec() {
    let mut specs: Vec<_> = std::fs::read_dir(root().join("specs"))
        .expect("specs")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    specs.sort();
    assert!(specs.len() >= 19);
    for spec in specs {
        let name = spec
            .file_stem()
            .expect("stem")
            .to_string_lossy()
            .to_string();
        let r = topocert(&["verify", &format!("specs/{name}.toml")]);
        assert_eq!(r.code, 0, "{name}: {}", r.stderr);
        insta::assert_snapshot!(format!("verify-{name}"), human(&r.stdout));
    }
}

#[test]
fn one_json_document_per_command() {
    insta::assert_snapshot!(
        "verify-json-bypass",
        pretty(&untimed(json_of(&[
            "verify",
            "specs/bypass.toml",
            "--json",
            "-"
        ])))
    );
    insta::assert_snapshot!(
        "check-json-bypass",
        pretty(&json_of(&[
            "check",
            "proofs/certs/bypass.cert.json",
            "--json",
            "-"
        ]))
    );
    let mupo = "proofs/experiments/pillar-point-default/mupo";
    let act = json_of(&[
        "act",
        mupo,
        "--spec",
        "specs/pillar-point.toml",
        "--start",
        "0,0.5",
        "--json",
        "-",
    ]);
    insta::assert_snapshot!("act-json-shape", pretty(&shape(&act)));
    let sac = "proofs/experiments/pillar-point-default/sac";
    let falsify = json_of(&[
        "falsify",
        "specs/pillar-point.toml",
        "--policy",
        sac,
        "--starts",
        "101",
        "--json",
        "-",
    ]);
    insta::assert_snapshot!("falsify-json-shape", pretty(&shape(&falsify)));
    let prove = json_of(&[
        "prove",
        "specs/pillar-point.toml",
        "--policy",
        mupo,
        "--max-depth",
        "8",
        "--json",
        "-",
    ]);
    insta::assert_snapshot!("prove-json-shape", pretty(&shape(&prove)));
}

/// The report of a spec that does not load: every problem with its line
/// and key, and one without a location (a file that is not TOML at all).
#[test]
fn the_json_report_of_a_spec_that_does_not_load() {
    let dir = tempfile::tempdir().expect("tmp");
    let ring = std::fs::read_to_string(root().join("specs/ring.toml")).expect("ring");
    let bad = ring.replacen("radius = ", "radius = -", 1).replacen(
        "kind = \"rect\"",
        "kind = \"blob\"",
        1,
    );
    assert_ne!(bad, ring);
    std::fs::write(dir.path().join("bad.toml"), bad).expect("write");
    std::fs::write(dir.path().join("not-toml.toml"), "this is [not toml").expect("write");
    for name in ["bad", "not-toml"] {
        let r = topocert_in(
            dir.path(),
            &["verify", &format!("{name}.toml"), "--json", "-"],
        );
        assert_eq!(r.code, 2, "{}", r.stderr);
        let v: Value = serde_json::from_str(&r.stdout).expect("json");
        insta::assert_snapshot!(format!("verify-json-{name}"), pretty(&v));
        // the typed report reads it back
        let typed: topocert::analysis::SpecErrorReport =
            serde_json::from_str(&r.stdout).expect("a spec-error report");
        assert_eq!(typed.verdict, topocert::analysis::Verdict::InvalidSpec);
        assert_eq!(typed.reasons.len(), if name == "bad" { 2 } else { 1 });
        assert!(
            typed
                .reasons
                .iter()
                .all(|x| x.line.is_some() && x.key.is_some())
        );
    }
}
