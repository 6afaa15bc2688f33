//! `topocert train` and `topocert act` end to end: the verifier gate, a
//! seeded quick MUPO run that must learn, resume, and rollouts.

mod common;

use common::topocert;
use serde::Deserialize;

#[derive(Debug, Deserialize)]
struct Gate {
    verdict: String,
    forced: bool,
    required_modes: Option<u32>,
}

#[derive(Debug, Deserialize)]
struct Config {
    algo: String,
    seed: u64,
    gate: Option<Gate>,
}

#[derive(Debug, Deserialize)]
struct Progress {
    iteration: u64,
}

#[derive(Debug, Deserialize)]
struct RunFile {
    config: Config,
    progress: Progress,
}

fn run_file(dir: &std::path::Path) -> RunFile {
    let text = std::fs::read_to_string(dir.join("checkpoint/run.json")).expect("run.json");
    serde_json::from_str(&text).expect("run file")
}

/// (iteration, mean_return, worst_h, goal_rate, safe_rate) rows.
fn eval_rows(dir: &std::path::Path) -> Vec<[f64; 5]> {
    let text = std::fs::read_to_string(dir.join("eval.csv")).expect("eval.csv");
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("iteration,mean_return,worst_h,goal_rate,safe_rate")
    );
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
            [v[0], v[1], v[2], v[3], v[4]]
        })
        .collect()
}

#[test]
fn gate_refuses_policies_the_verifier_rules_out() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("run");
    let out_s = out.to_str().expect("utf8");
    // ring: Theorem 2, so a continuous policy is refused
    for algo in ["sac", "dsac"] {
        let r = topocert(&["train", "specs/ring.toml", "--algo", algo, "--out", out_s]);
        assert_eq!(r.code, 1, "{}", r.stderr);
        assert!(
            r.stderr.contains("refused") && r.stderr.contains("continuous-infeasible"),
            "{}",
            r.stderr
        );
        assert!(!out.exists(), "a refused run writes nothing");
    }
    // a one-component mixture is a continuous policy
    let r = topocert(&[
        "train",
        "specs/ring.toml",
        "--algo",
        "mupo",
        "--components",
        "1",
        "--out",
        out_s,
    ]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    // bypass: class-disjoint, also refused
    let r = topocert(&[
        "train",
        "specs/bypass.toml",
        "--algo",
        "sac",
        "--out",
        out_s,
    ]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(
        r.stderr.contains("class-disjoint") || r.stderr.contains("only"),
        "{}",
        r.stderr
    );
    // --force trains it anyway and records it
    let r = topocert(&[
        "train",
        "specs/ring.toml",
        "--algo",
        "sac",
        "--force",
        "--preset",
        "quick",
        "--iterations",
        "30",
        "--out",
        out_s,
        "--quiet",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stderr.contains("warning: --force"), "{}", r.stderr);
    let run = run_file(&out);
    let gate = run.config.gate.expect("gate recorded");
    assert!(gate.forced);
    assert_eq!(gate.verdict, "continuous-infeasible");
    assert_eq!(gate.required_modes, Some(2));
    assert_eq!(run.config.algo, "sac");
    // the same directory is not overwritten
    let r = topocert(&["train", "specs/ring.toml", "--algo", "mupo", "--out", out_s]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("--resume"), "{}", r.stderr);
}

#[test]
fn quick_mupo_on_the_ring_learns_and_its_policy_rolls_out() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("ring");
    let out_s = out.to_str().expect("utf8");
    let r = topocert(&[
        "train",
        "specs/ring.toml",
        "--algo",
        "mupo",
        "--preset",
        "quick",
        "--iterations",
        "2000",
        "--seed",
        "1",
        "--out",
        out_s,
        "--quiet",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let run = run_file(&out);
    assert_eq!(
        (
            run.config.seed,
            run.progress.iteration,
            run.config.algo.as_str()
        ),
        (1, 2000, "mupo")
    );
    // resume to 3000 iterations: the log goes on from the checkpoint
    let r = topocert(&[
        "train",
        "specs/ring.toml",
        "--resume",
        out_s,
        "--iterations",
        "3000",
        "--quiet",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(run_file(&out).progress.iteration, 3000);
    let rows = eval_rows(&out);
    let its: Vec<u64> = rows.iter().map(|r| r[0] as u64).collect();
    assert_eq!(its, vec![0, 500, 1000, 1500, 2000, 2500, 3000]);
    let (untrained, trained) = (rows[0], rows[rows.len() - 1]);
    // the learned policy must be clearly better than the untrained one on
    // the fixed evaluation starts (a violation ends the episode, so returns
    // lie in about [-30, 17]), and safe from most of them
    assert!(
        trained[1] > untrained[1] + 10.0,
        "return {} -> {}",
        untrained[1],
        trained[1]
    );
    assert!(
        untrained[4] < 0.5 && trained[4] >= 0.8,
        "safe rate {} -> {}",
        untrained[4],
        trained[4]
    );
    let train_csv = std::fs::read_to_string(out.join("train.csv")).expect("train.csv");
    assert_eq!(train_csv.lines().count(), 1 + 30, "{train_csv}");

    // act: one rollout, JSON and exit code agree
    let r = topocert(&[
        "act",
        out_s,
        "--spec",
        "specs/ring.toml",
        "--start",
        "-1.75,0",
        "--json",
        "-",
    ]);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).expect("json");
    let ok = v["safe"].as_bool().expect("safe") && v["reached_goal"].as_bool().expect("goal");
    assert_eq!(r.code, if ok { 0 } else { 1 }, "{}", r.stdout);
    let traj = v["trajectory"].as_array().expect("trajectory");
    assert_eq!(traj.len() as u64, v["steps"].as_u64().expect("steps"));
    let worst = traj
        .iter()
        .map(|s| s["h"].as_f64().expect("h"))
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(worst, v["worst_h"].as_f64().expect("worst"));
    // bad input: a start that is not two numbers, a missing checkpoint
    let r = topocert(&["act", out_s, "--spec", "specs/ring.toml", "--start", "1"]);
    assert_eq!(r.code, 2);
    let r = topocert(&[
        "act",
        "/nonexistent",
        "--spec",
        "specs/ring.toml",
        "--start",
        "1,0",
    ]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("no checkpoint"), "{}", r.stderr);
    // another spec is refused; with --other-spec, one for another
    // simulator still is (its observations differ)
    let r = topocert(&[
        "act",
        out_s,
        "--spec",
        "specs/bypass.toml",
        "--start",
        "0,0",
    ]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("trained on another spec"), "{}", r.stderr);
    let r = topocert(&[
        "act",
        out_s,
        "--spec",
        "specs/bypass.toml",
        "--start",
        "0,0",
        "--other-spec",
    ]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("trained on point-mass"), "{}", r.stderr);
}

/// The evaluation starts a run was trained with (its last checkpoint).
fn eval_starts_of(dir: &std::path::Path) -> u64 {
    let text = std::fs::read_to_string(dir.join("checkpoint/run.json")).expect("run.json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v["config"]["hyper"]["eval_starts"]
        .as_u64()
        .expect("eval_starts")
}

#[test]
fn evaluation_starts_come_from_the_flag_then_the_spec_then_the_default() {
    let dir = tempfile::tempdir().expect("tmp");
    let spec = std::fs::read_to_string("specs/pillar-point.toml").expect("spec");
    assert!(spec.contains("[train]"));
    let with_five = dir.path().join("pp5.toml");
    std::fs::write(
        &with_five,
        spec.replace("[train]", "[train]\neval_starts = 5"),
    )
    .expect("w");
    let with_five = with_five.to_str().expect("utf8");
    // train: 10 (the published code's) unless told
    for (flag, want) in [(None, 10), (Some("7"), 7)] {
        let out = dir.path().join(format!("train-{want}"));
        let mut args = vec![
            "train",
            "specs/pillar-point.toml",
            "--algo",
            "mupo",
            "--preset",
            "quick",
            "--iterations",
            "500",
            "--quiet",
            "--out",
            out.to_str().expect("utf8"),
        ];
        if let Some(n) = flag {
            args.extend(["--eval-starts", n]);
        }
        let r = topocert(&args);
        assert_eq!(r.code, 0, "{}", r.stderr);
        assert_eq!(eval_starts_of(&out), want);
        // the untrained policy and the one at 500 were evaluated
        assert_eq!(eval_rows(&out).len(), 2);
    }
    // confirm: the flag, else the spec's [train], else 101 (a short budget:
    // "not confirmed" is expected, the runs' settings are what is tested)
    for (spec, flag, want) in [
        ("specs/pillar-point.toml", None, 101),
        (with_five, None, 5),
        (with_five, Some("3"), 3),
    ] {
        let out = dir.path().join(format!("confirm-{want}"));
        let mut args = vec![
            "confirm",
            spec,
            "--preset",
            "quick",
            "--iterations",
            "500",
            "--no-repair",
            "--out",
            out.to_str().expect("utf8"),
        ];
        if let Some(n) = flag {
            args.extend(["--eval-starts", n]);
        }
        let r = topocert(&args);
        assert!(r.code == 0 || r.code == 1, "{}", r.stderr);
        for algo in ["mupo", "sac"] {
            assert_eq!(
                eval_starts_of(&out.join(algo)),
                want,
                "{spec} {flag:?} {algo}"
            );
        }
    }
    for cmd in [
        vec![
            "train",
            "specs/pillar-point.toml",
            "--algo",
            "mupo",
            "--eval-starts",
            "0",
        ],
        vec!["confirm", "specs/pillar-point.toml", "--eval-starts", "0"],
    ] {
        let r = topocert(&cmd);
        assert_eq!(r.code, 2, "{}", r.stderr);
        assert!(r.stderr.contains("--eval-starts"), "{}", r.stderr);
    }
}

#[test]
fn spec_without_train_section_is_a_clear_error() {
    let r = topocert(&["train", "specs/two-rings.toml", "--algo", "mupo"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("no [train] section"), "{}", r.stderr);
}

#[test]
fn quick_confirm_bifurcated_policy_is_safe_everywhere_and_the_baseline_fails() {
    // the CI experiment: a seeded quick confirm on a small point-mass
    // spec (about 3 minutes on one core)
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("confirm");
    let out_s = out.to_str().expect("utf8");
    let r = topocert(&[
        "confirm",
        "specs/pillar-point.toml",
        "--preset",
        "quick",
        "--iterations",
        "16000",
        "--seed",
        "0",
        "--out",
        out_s,
    ]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("report"))
            .expect("json");
    assert_eq!(rep["confirmed"].as_bool(), Some(true));
    assert_eq!(rep["verdict"], "continuous-infeasible");
    // prove ran on the mixture (whether it proves all of X_init depends on
    // the CPU's training; it did on this project's machines), and the
    // report says which result it gives
    assert!(rep["proof"]["not_proved"].is_null(), "{}", rep["proof"]);
    assert_eq!(rep["proved"], rep["proof"]["proved"]);
    // MUPO: safe and at the goal from every one of the 1,001 swept starts
    // and the verifier's 5 critical states
    let mupo = &rep["mupo"]["pieces"][0];
    assert_eq!(mupo["starts"].as_u64(), Some(1006));
    assert_eq!(mupo["ok"].as_u64(), Some(1006), "{}", r.stdout);
    assert!(
        mupo["falsified"]["failures"]
            .as_array()
            .expect("f")
            .is_empty()
    );
    // its mode switch is located and both sides of it are safe
    let switches = mupo["switches"].as_array().expect("switches");
    assert!(!switches.is_empty());
    assert!(
        switches.iter().all(|s| s["both_safe"] == true),
        "{switches:?}"
    );
    // the certificate says every continuous policy fails from some start of
    // this segment; the falsifier must find one for the SAC baseline
    let base = &rep["baseline"]["pieces"][0];
    assert_eq!(base["starts"].as_u64(), Some(1006));
    let failures = base["falsified"]["failures"].as_array().expect("failures");
    assert!(!failures.is_empty(), "{}", r.stdout);
    let f = &failures[0];
    assert!(f["safe"] == false || f["reached_goal"] == false);
    for name in ["report.md", "sweep.svg", "sweep.png", "training.svg"] {
        assert!(out.join(name).is_file(), "{name}");
    }
    // both runs were judged from confirm's 101 evaluation starts, and MUPO
    // stopped early, well inside the budget
    for algo in ["mupo", "sac"] {
        assert_eq!(eval_starts_of(&out.join(algo)), 101, "{algo}");
    }
    assert!(
        rep["mupo_training"]["converged"] == true,
        "{}",
        rep["mupo_training"]
    );
    assert!(rep["mupo_training"]["iteration"].as_u64().expect("it") < 16_000);
    // falsify alone on the same baseline: a failing start, exit 0
    let sac = out.join("sac");
    let r = topocert(&[
        "falsify",
        "specs/pillar-point.toml",
        "--policy",
        sac.to_str().expect("utf8"),
        "--starts",
        "101",
        "--json",
        "-",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).expect("json");
    assert!(
        !v["policy"]["pieces"][0]["falsified"]["failures"]
            .as_array()
            .expect("failures")
            .is_empty()
    );
    // a spec without [train] has no simulator to sweep in
    let r = topocert(&[
        "falsify",
        "specs/hallway.toml",
        "--policy",
        sac.to_str().expect("utf8"),
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("no [train] section"), "{}", r.stderr);
}

#[test]
fn a_baseline_that_leaves_the_dynamics_envelope_is_named_as_the_mismatch() {
    // proofs/seeds/bypass-s4: the quick SAC on the vehicle crosses over in
    // front of the parked car from every start, with lateral accelerations
    // beyond the spec's [dynamics] accel_bounds in a few steps, which the
    // certificate's model excludes
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("confirm");
    let r = topocert(&[
        "confirm",
        "specs/bypass.toml",
        "--mupo",
        "proofs/seeds/bypass-s4/mupo",
        "--baseline",
        "proofs/seeds/bypass-s4/sac",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(r.code, 1, "{}\n{}", r.stdout, r.stderr);
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("report"))
            .expect("json");
    assert_eq!(rep["finding"]["kind"], "baseline-never-fails");
    assert_eq!(rep["baseline"]["pieces"][0]["ok"].as_u64(), Some(1006));
    let env = rep["finding"]["envelope_exceeded"]
        .as_f64()
        .expect("envelope");
    assert!(env > 0.0 && env < 0.1, "{env}");
    assert!(
        r.stdout.contains("POSSIBLE VERIFIER OR SIMULATOR MISMATCH")
            && r.stdout
                .contains("leave the [dynamics] acceleration envelope"),
        "{}",
        r.stdout
    );
}

#[test]
fn act_falsify_and_confirm_take_a_latched_gate() {
    // the committed quick pillar-point runs (proofs/experiments/pillar-point-default)
    let (mupo, sac) = (
        "proofs/experiments/pillar-point-default/mupo",
        "proofs/experiments/pillar-point-default/sac",
    );
    let act = |gate: &[&str]| {
        let mut args = vec![
            "act",
            mupo,
            "--spec",
            "specs/pillar-point.toml",
            "--start",
            "0,-0.089",
            "--json",
            "-",
        ];
        args.extend(gate);
        let r = topocert(&args);
        let v: serde_json::Value = serde_json::from_str(&r.stdout).expect("json");
        let ok = v["safe"].as_bool().expect("safe") && v["reached_goal"].as_bool().expect("goal");
        assert_eq!(r.code, if ok { 0 } else { 1 }, "{}", r.stderr);
        v
    };
    let modes = |v: &serde_json::Value| -> Vec<u64> {
        v["trajectory"]
            .as_array()
            .expect("trajectory")
            .iter()
            .map(|s| s["mode"].as_u64().expect("mode"))
            .collect()
    };
    let blend = act(&[]);
    assert_eq!(blend["gate"], serde_json::json!({"rule": "blend"}));
    let latched = act(&["--gate", "hysteresis:0.1"]);
    assert_eq!(
        latched["gate"],
        serde_json::json!({"rule": "hysteresis", "eps": 0.1})
    );
    // the JSON's count is the trajectory's, and the latch starts where the
    // gate's argmax does
    for v in [&blend, &latched] {
        let m = modes(v);
        let changes = m.windows(2).filter(|w| w[0] != w[1]).count() as u64;
        assert_eq!(v["mode_changes"].as_u64(), Some(changes));
        assert_eq!(v["first_mode"].as_u64(), Some(m[0]));
    }
    assert_eq!(latched["first_mode"], blend["first_mode"]);
    // falsify and confirm record the rule they swept with
    let r = topocert(&[
        "falsify",
        "specs/pillar-point.toml",
        "--policy",
        mupo,
        "--gate",
        "hysteresis:0.1",
        "--json",
        "-",
    ]);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).expect("json");
    assert_eq!(v["policy"]["gate"]["rule"], "hysteresis");
    let found = v["policy"]["pieces"][0]["falsified"]["failures"]
        .as_array()
        .expect("failures")
        .len();
    assert_eq!(r.code, if found > 0 { 0 } else { 1 }, "{}", r.stderr);
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("confirm");
    let r = topocert(&[
        "confirm",
        "specs/pillar-point.toml",
        "--mupo",
        mupo,
        "--baseline",
        sac,
        "--gate",
        "hysteresis:0.1",
        "--no-repair",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("report"))
            .expect("json");
    let confirmed = rep["confirmed"].as_bool().expect("confirmed");
    assert_eq!(r.code, if confirmed { 0 } else { 1 }, "{}", r.stderr);
    for who in ["mupo", "baseline"] {
        assert_eq!(
            rep[who]["gate"],
            serde_json::json!({"rule": "hysteresis", "eps": 0.1})
        );
    }
    assert!(r.stdout.contains("gate hysteresis:0.1)"), "{}", r.stdout);
    // an ONNX policy gives no gate weights: refused, with the way out
    #[cfg(feature = "onnx")]
    {
        let r = topocert(&[
            "falsify",
            "specs/pillar-point.toml",
            "--policy",
            "tests/data/pillar-point-mlp.onnx",
            "--gate",
            "hysteresis:0.1",
        ]);
        assert_eq!(r.code, 2, "{}", r.stderr);
        assert!(
            r.stderr
                .contains("--gate hysteresis needs the gate's weights")
                && r.stderr.contains("use --gate blend"),
            "{}",
            r.stderr
        );
    }
    // bad rules are usage errors, with what is expected
    for (cmd, spec_flag) in [("act", true), ("falsify", false), ("confirm", false)] {
        for bad in ["hysteresis:1", "hysteresis:-0.1", "latch"] {
            let mut args = vec![cmd];
            if spec_flag {
                args.extend([mupo, "--spec", "specs/pillar-point.toml", "--start", "0,0"]);
            } else if cmd == "falsify" {
                args.extend(["specs/pillar-point.toml", "--policy", mupo]);
            } else {
                args.extend(["specs/pillar-point.toml", "--mupo", mupo, "--baseline", sac]);
            }
            args.extend(["--gate", bad]);
            let r = topocert(&args);
            assert_eq!(r.code, 2, "{cmd} {bad}: {}", r.stderr);
            assert!(
                r.stderr.contains("must be a number in [0, 1)")
                    || r.stderr.contains("expected `blend` or `hysteresis:EPS`"),
                "{cmd} {bad}: {}",
                r.stderr
            );
        }
    }
}
