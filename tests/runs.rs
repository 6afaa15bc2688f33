//! Run directories as input and as shared state: a lock against two
//! trainings in one folder, the run file's format version and checksums,
//! a resume whose observation size is not the spec's, a full disk during a
//! checkpoint, `confirm` after an interruption, and a mixture refused as
//! the continuous baseline.

mod common;
use common::{root, topocert};
use std::path::Path;
use std::process::Command;

const SPEC: &str = "specs/pillar-point.toml";

/// A quick run of `algo` for `iterations` into `dir`.
fn train(dir: &Path, algo: &str, iterations: u32) {
    let r = topocert(&[
        "train",
        SPEC,
        "--algo",
        algo,
        "--preset",
        "quick",
        "--iterations",
        &iterations.to_string(),
        "--quiet",
        "--force",
        "--out",
        dir.to_str().expect("utf8"),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}

fn edit_run(dir: &Path, f: impl Fn(&mut serde_json::Value)) {
    let p = dir.join("checkpoint/run.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).expect("run.json")).expect("json");
    f(&mut v);
    std::fs::write(&p, serde_json::to_string_pretty(&v).expect("json")).expect("write");
}

fn act(dir: &Path) -> common::Run {
    topocert(&[
        "act",
        dir.to_str().expect("utf8"),
        "--spec",
        SPEC,
        "--start",
        "0,0.5",
    ])
}

#[test]
fn a_second_training_in_a_locked_run_directory_is_refused() {
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path().join("run");
    let mut first = Command::new(env!("CARGO_BIN_EXE_topocert"))
        .args(["train", SPEC, "--algo", "mupo", "--preset", "quick"])
        .args(["--iterations", "1000000", "--quiet", "--out"])
        .arg(&d)
        .current_dir(root())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    // the first holds the lock from before its first file
    let t0 = std::time::Instant::now();
    while !d.join("train.csv").exists() && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(d.join("train.csv").exists(), "the first run never started");
    let ds = d.to_str().expect("utf8");
    let second = topocert(&[
        "train", SPEC, "--algo", "mupo", "--preset", "quick", "--quiet", "--out", ds,
    ]);
    let resume = topocert(&["train", SPEC, "--resume", ds, "--quiet"]);
    let _ = first.kill();
    let _ = first.wait();
    for r in [&second, &resume] {
        assert_eq!(r.code, 2, "{}", r.stderr);
        assert!(
            r.stderr.contains("in use by another topocert process"),
            "{}",
            r.stderr
        );
    }
    // the first's rows are its own: no second header, iterations rising
    let csv = std::fs::read_to_string(d.join("train.csv")).expect("csv");
    assert_eq!(csv.matches("iteration,").count(), 1, "{csv}");
    // once it is gone the lock is free again
    train(&tmp.path().join("other"), "mupo", 200);
}

#[test]
fn a_run_file_of_format_1_needs_its_checksums_and_an_old_one_loads_with_a_warning() {
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path().join("m");
    train(&d, "mupo", 200);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("checkpoint/run.json")).expect("run"))
            .expect("json");
    assert_eq!(v["format_version"], 1);
    assert_eq!(v["checksums"]["policy"].as_str().expect("sha").len(), 64);
    // (an untrained policy: exit 0 or 1, as its rollout goes; 2 is refused)
    let r = act(&d);
    assert!(r.code == 0 || r.code == 1, "{}", r.stderr);
    assert!(!r.stderr.contains("warning"), "{}", r.stderr);
    // deleting the checksums does not turn the check off
    edit_run(&d, |v| {
        v.as_object_mut().expect("obj").remove("checksums");
    });
    let r = act(&d);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("needs `checksums`"), "{}", r.stderr);
    // a run written before format_version loads, saying what it did not verify
    edit_run(&d, |v| {
        v.as_object_mut().expect("obj").remove("format_version");
    });
    let r = act(&d);
    assert!(r.code == 0 || r.code == 1, "{}", r.stderr);
    assert!(r.stderr.contains("loaded unverified"), "{}", r.stderr);
    // a newer format is refused
    edit_run(&d, |v| v["format_version"] = 99.into());
    let r = act(&d);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("format_version 99"), "{}", r.stderr);
}

#[test]
fn resume_refuses_a_run_whose_observation_size_is_not_the_specs() {
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path().join("m");
    train(&d, "mupo", 200);
    edit_run(&d, |v| v["config"]["obs_dim"] = 7.into());
    let r = topocert(&[
        "train",
        SPEC,
        "--resume",
        d.to_str().expect("utf8"),
        "--iterations",
        "400",
        "--quiet",
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr.contains("declares observations of 7") && r.stderr.contains("has 6"),
        "{}",
        r.stderr
    );
}

#[test]
fn a_full_disk_during_a_checkpoint_names_the_file_and_leaves_no_checkpoint_new() {
    use std::os::unix::process::CommandExt;
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path().join("m");
    // files may grow to 200 kB: the policy (122 kB) fits, the optimizer
    // and replay state (366 kB) does not, and its write fails with EFBIG
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_topocert"));
    cmd.args(["train", SPEC, "--algo", "mupo", "--preset", "quick"])
        .args(["--iterations", "200", "--quiet", "--out"])
        .arg(&d)
        .current_dir(root());
    // SAFETY: setrlimit and signal are async-signal-safe
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: 200_000,
                rlim_max: 200_000,
            };
            libc::setrlimit(libc::RLIMIT_FSIZE, &lim);
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            Ok(())
        });
    }
    let out = cmd.output().expect("run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("cannot write") && err.contains("checkpoint.new/state.safetensors"),
        "{err}"
    );
    assert!(
        !d.join("checkpoint.new").exists(),
        "checkpoint.new left behind"
    );
    assert!(
        !d.join("checkpoint").exists(),
        "a checkpoint from a failed save"
    );
}

#[test]
fn confirm_resumes_an_interrupted_run_and_refuses_a_mixture_as_the_baseline() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("confirm");
    let sac = tmp.path().join("sac");
    train(&sac, "sac", 200);
    // what a Ctrl-C leaves: the run's budget is 400, its checkpoint at 200
    let m = out.join("mupo");
    train(&m, "mupo", 200);
    edit_run(&m, |v| v["config"]["hyper"]["iterations"] = 400.into());
    let r = topocert(&[
        "confirm",
        SPEC,
        "--preset",
        "quick",
        "--iterations",
        "400",
        "--starts",
        "101",
        "--no-repair",
        "--baseline",
        sac.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert!(r.code == 0 || r.code == 1, "{}", r.stderr);
    assert!(
        r.stderr
            .contains(&format!("resuming the unfinished run in {}", m.display())),
        "{}",
        r.stderr
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(m.join("checkpoint/run.json")).expect("run"))
            .expect("json");
    assert_eq!(v["progress"]["iteration"], 400);
    // a finished run is used as it is
    let again = topocert(&[
        "confirm",
        SPEC,
        "--preset",
        "quick",
        "--starts",
        "101",
        "--no-repair",
        "--baseline",
        sac.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert!(again.code == 0 || again.code == 1, "{}", again.stderr);
    assert!(
        again.stderr.contains("using the run already in"),
        "{}",
        again.stderr
    );
    // G17: the MUPO run as the continuous baseline
    let ms = m.to_str().expect("utf8");
    let o = tmp.path().join("g17");
    let r = topocert(&[
        "confirm",
        SPEC,
        "--mupo",
        ms,
        "--baseline",
        ms,
        "--starts",
        "101",
        "--out",
        o.to_str().expect("utf8"),
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr.contains("the baseline must be continuous"),
        "{}",
        r.stderr
    );
}

#[test]
fn confirm_repairs_a_failing_mixture_in_rounds_judged_on_held_out_starts() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (m, sac) = (tmp.path().join("mupo"), tmp.path().join("sac"));
    train(&m, "mupo", 300);
    train(&sac, "sac", 200);
    let out = tmp.path().join("confirm");
    let args = |share: &'static str| {
        vec![
            "confirm".to_string(),
            SPEC.into(),
            "--mupo".into(),
            m.display().to_string(),
            "--baseline".into(),
            sac.display().to_string(),
            "--starts".into(),
            "101".into(),
            "--repair-rounds".into(),
            "2".into(),
            "--repair-iterations".into(),
            "300".into(),
            "--repair-share".into(),
            share.into(),
            "--no-prove".into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let run = |a: &[String]| topocert(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let r = run(&args("0.5"));
    assert!(r.code == 0 || r.code == 1, "{}", r.stderr);
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("report"))
            .expect("json");
    // a 300-iteration mixture fails somewhere: the examination before repair
    // says where, and the rounds train near it
    let before = &rep["mupo_before_repair"];
    assert_eq!(before["run"], m.display().to_string(), "{}", r.stderr);
    let repair = &rep["repair"];
    assert_eq!(repair["options"]["rounds"], 2);
    assert_eq!(repair["options"]["iterations"], 300);
    assert_eq!(repair["options"]["share"], 0.5);
    // pillar-point's X_init is 4 m long: the default radius is 1% of it
    let radius = repair["options"]["radius"].as_f64().expect("radius");
    assert!((radius - 0.04).abs() < 1e-12, "{radius}");
    let rounds = repair["rounds"].as_array().expect("rounds");
    let stop = repair["stop"].as_str().expect("stop");
    assert!(!rounds.is_empty() && rounds.len() <= 2);
    assert_eq!(
        stop == "round-cap",
        rounds.len() == 2 && rounds[1]["clean"] == false
    );
    let mut focus = Vec::new();
    for (k, round) in rounds.iter().enumerate() {
        let rd = out.join(format!("repair/round-{}", k + 1));
        assert_eq!(round["training"]["run"], rd.display().to_string());
        let v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(rd.join("checkpoint/run.json")).expect("round run"),
        )
        .expect("json");
        // the run records its mixture and what it continued from
        focus.extend(round["added"].as_array().expect("added").iter().cloned());
        assert_eq!(
            v["config"]["starts"]["focus"].as_array().expect("f"),
            &focus
        );
        assert_eq!(v["config"]["starts"]["share"], 0.5);
        assert_eq!(v["config"]["starts"]["radius"], round["radius"]);
        assert_eq!(v["config"]["warm_start"]["state_restored"], true);
        // a version that cannot honour the mixture refuses the run
        assert_eq!(v["format_version"], 2);
        assert_eq!(v["progress"]["iteration"], 300);
        assert_eq!(round["focus"].as_u64(), Some(focus.len() as u64));
        let off = round["held_out"]["offset"].as_f64().expect("offset");
        assert!((off - topocert::confirm::repair::offset(k + 1)).abs() < 1e-15);
        assert_eq!(round["held_out"]["starts"], 100);
    }
    // the report confirms the chosen round's policy (the clean one, else
    // the one that judged best) and shows the rounds
    let chosen = repair["chosen"].as_u64().expect("chosen") as usize;
    let best = rounds
        .iter()
        .map(|r| {
            let h = &r["held_out"];
            h["failures"].as_u64().expect("f") + h["switches_failing"].as_u64().expect("s")
        })
        .min()
        .expect("rounds");
    let c = &rounds[chosen - 1];
    assert_eq!(
        c["held_out"]["failures"].as_u64().expect("f")
            + c["held_out"]["switches_failing"].as_u64().expect("s"),
        best
    );
    assert_eq!(rep["mupo"]["run"], c["training"]["run"]);
    let md = std::fs::read_to_string(out.join("report.md")).expect("md");
    assert!(
        md.contains("## Repair") && md.contains("Before repair:"),
        "{md}"
    );
    // a second confirm trains nothing again and judges the same
    let again = run(&args("0.5"));
    assert_eq!(again.code, r.code, "{}", again.stderr);
    assert!(
        again
            .stderr
            .contains("repair round 1: using the finished run"),
        "{}",
        again.stderr
    );
    let rep2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("report"))
            .expect("json");
    assert_eq!(
        rep2["repair"]["rounds"][0]["held_out"],
        rounds[0]["held_out"]
    );
    // other starts, or another round length, in the same folder are
    // refused, not mixed in
    let mut longer = args("0.5");
    let at = longer
        .iter()
        .position(|a| a == "--repair-iterations")
        .expect("flag");
    longer[at + 1] = "400".into();
    let r = run(&longer);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("another length"), "{}", r.stderr);
    let other = run(&args("0.3"));
    assert_eq!(other.code, 2, "{}", other.stderr);
    assert!(
        other
            .stderr
            .contains("holds a repair round of another policy, other starts, another length"),
        "{}",
        other.stderr
    );
}
