//! Hostile input and flags (issue 13): exit 2 with a located message, never
//! a panic, a hang, unbounded memory or a lost output.

mod common;
use common::*;
use std::path::Path;

const BASE: &str = SMALL_SPEC;

/// Runs topocert in `dir`.
fn run_in(dir: &Path, args: &[&str]) -> Run {
    topocert_in(dir, args)
}

fn write(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).expect("write");
}

/// Asserts exit 2 and that stderr contains every needle (miette's line
/// wrapping undone).
fn refused(r: &Run, needles: &[&str]) {
    assert_eq!(r.code, 2, "exit 2: {}{}", r.stdout, r.stderr);
    let flat = |s: &str| {
        s.replace('│', " ")
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ")
    };
    let text = flat(&r.stderr);
    for n in needles {
        assert!(text.contains(&flat(n)), "names {n:?}: {}", r.stderr);
    }
}

#[test]
fn absurd_counts_are_usage_errors() {
    let dir = tempfile::tempdir().expect("tempdir");
    write(dir.path(), "s.toml", BASE);
    for (flag, value) in [
        ("--starts", "18446744073709551615"),
        ("--starts", "1000000000"),
        ("--starts", "1"),
        ("--max-cells", "18446744073709551615"),
        ("--max-vertices", "0"),
        ("--max-steps", "1000000000"),
        ("--max-classes", "0"),
    ] {
        let r = run_in(dir.path(), &["verify", "s.toml", flag, value]);
        refused(&r, &[flag]);
    }
    for (cmd, flag) in [
        (&["train", "s.toml", "--threads", "100000"][..], "--threads"),
        (&["confirm", "s.toml", "--threads", "0"][..], "--threads"),
        (
            &[
                "falsify",
                "s.toml",
                "--policy",
                "x",
                "--starts",
                "1000000000",
            ][..],
            "--starts",
        ),
    ] {
        let r = run_in(dir.path(), cmd);
        refused(&r, &[flag]);
    }
}

#[test]
fn devices_fifos_and_huge_files_are_not_read() {
    let dir = tempfile::tempdir().expect("tempdir");
    let r = run_in(dir.path(), &["verify", "/dev/zero"]);
    refused(&r, &["/dev/zero", "not a regular file"]);
    let fifo = dir.path().join("fifo.toml");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .expect("mkfifo");
    assert!(made.success());
    let r = run_in(dir.path(), &["verify", "fifo.toml"]);
    refused(&r, &["not a regular file"]);
    // a spec over the 16 MiB limit
    let big = format!("{BASE}\n# {}\n", "x".repeat(17 << 20));
    write(dir.path(), "big.toml", &big);
    let r = run_in(dir.path(), &["verify", "big.toml"]);
    refused(&r, &["limit of"]);
    // a map image that is a device or a FIFO: located at map.image
    for image in ["/dev/zero", "fifo.toml"] {
        let text = BASE.replace(
            "[init]",
            &format!("[map]\nimage = \"{image}\"\nresolution = 0.1\norigin = [0.0, 0.0]\n\n[init]"),
        );
        write(dir.path(), "m.toml", &text);
        let r = run_in(dir.path(), &["verify", "m.toml"]);
        refused(&r, &["map.image", "not a regular file"]);
    }
    // a certificate naming /dev/zero as its spec
    write(dir.path(), "ok.toml", BASE);
    let r = run_in(dir.path(), &["verify", "ok.toml", "--cert", "c.cert.json"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let mut v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("c.cert.json")).expect("read"),
    )
    .expect("json");
    v["spec"]["path"] = serde_json::json!("/dev/zero");
    write(dir.path(), "z.cert.json", &v.to_string());
    let r = run_in(dir.path(), &["check", "z.cert.json"]);
    refused(&r, &["not a regular file"]);
    let r = run_in(dir.path(), &["check", "/dev/zero"]);
    refused(&r, &["not a regular file"]);
}

/// `BASE` with line `from` replaced by `to`; asserts exit 2 naming the line and key.
fn bad_line(from: &str, to: &str, key: &str) -> String {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = BASE.replacen(from, to, 1);
    assert_ne!(text, BASE, "{from} is in BASE");
    write(dir.path(), "bad.toml", &text);
    let r = run_in(dir.path(), &["verify", "bad.toml"]);
    let line = text
        .lines()
        .position(|l| l == to.lines().next().unwrap_or(to))
        .expect("line")
        + 1;
    refused(&r, &[&format!("bad.toml:{line}"), &format!("`{key}`")]);
    r.stderr
}

#[test]
fn extra_array_elements_and_infinities_are_refused_at_their_key() {
    bad_line(
        "bounds = [[0.0, 10.0], [0.0, 10.0]]",
        "bounds = [[0.0, 10.0], [0.0, 10.0], \"anything\"]",
        "space.bounds[2]",
    );
    bad_line("at = [1.0, 1.0]", "at = [1, 1, \"z\"]", "init.at[2]");
    bad_line("at = [1.0, 1.0]", "at = [1.0, 1.0, 3.0]", "init.at");
    bad_line(
        "center = [5.0, 5.0]",
        "center = [8, 8, [1, 2]]",
        "obstacles[0].center[2]",
    );
    let e = bad_line(
        "size = [1.0, 1.0]",
        "size = [1.0, 1.0, 1.0]",
        "obstacles[0].size",
    );
    assert!(e.contains("exactly 2"), "{e}");
    bad_line("cell = 0.1", "cell = \"big\"", "space.cell");
    bad_line("version = 1", "version = 100000000000000000000", "version");
    let dynamics = "[dynamics]\nmodel = \"double-integrator\"\nprogress_axis = \"x\"\nprogress_rate = 1.0\ncontrol_axis = \"y\"\naccel_bounds = [-1.0, 1.0]\ndt = 0.1\nhorizon = 8.0\n";
    let with = |extra: &str| format!("{BASE}\n{dynamics}{extra}");
    for (extra, key) in [
        (
            "velocity_bounds = [-3.0, inf]\n",
            "dynamics.velocity_bounds",
        ),
        (
            "velocity_bounds = [-3.0, 3.0, 4.0]\n",
            "dynamics.velocity_bounds",
        ),
    ] {
        let dir = tempfile::tempdir().expect("tempdir");
        let text = with(extra);
        write(dir.path(), "bad.toml", &text);
        let r = run_in(dir.path(), &["verify", "bad.toml"]);
        let line = text
            .lines()
            .position(|l| l == extra.trim_end())
            .expect("line")
            + 1;
        refused(&r, &[&format!("bad.toml:{line}"), key]);
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let text = with("").replace(
        "accel_bounds = [-1.0, 1.0]",
        "accel_bounds = [-1.0, 1.0, 2.0]",
    );
    write(dir.path(), "bad.toml", &text);
    refused(
        &run_in(dir.path(), &["verify", "bad.toml"]),
        &["dynamics.accel_bounds"],
    );
}

#[test]
fn invalid_utf8_and_overlaps_are_located() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut bytes = BASE.as_bytes().to_vec();
    let at = BASE.find("name = \"block\"").expect("name") + 8;
    bytes[at] = 0xff;
    std::fs::write(dir.path().join("u.toml"), &bytes).expect("write");
    let r = run_in(dir.path(), &["verify", "u.toml"]);
    let line = BASE[..at].lines().count();
    refused(&r, &[&format!("u.toml:{line}:"), &format!("line {line}")]);
    // X_init inside the obstacle: the message points at [init]
    let text = BASE.replace("at = [1.0, 1.0]", "at = [5.2, 5.0]");
    write(dir.path(), "o.toml", &text);
    let r = run_in(dir.path(), &["verify", "o.toml"]);
    let line = text.lines().position(|l| l == "[init]").expect("line") + 1;
    refused(&r, &[&format!("o.toml:{line}"), "`init`", "block"]);
}

#[test]
fn vertex_and_step_budgets_are_checked_before_the_work() {
    let dir = tempfile::tempdir().expect("tempdir");
    // a 20,000-vertex polygon: refused at its points, with the flag to raise it
    let n = 20_000;
    let pts: Vec<String> = (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            format!("[{:.9}, {:.9}]", 5.0 + 0.5 * a.cos(), 5.0 + 0.5 * a.sin())
        })
        .collect();
    let text = BASE.replace(
        "kind = \"rect\"\ncenter = [5.0, 5.0]\nsize = [1.0, 1.0]",
        &format!("kind = \"polygon\"\npoints = [{}]", pts.join(", ")),
    );
    write(dir.path(), "v.toml", &text);
    let t = std::time::Instant::now();
    let r = run_in(dir.path(), &["verify", "v.toml"]);
    refused(
        &r,
        &["obstacles[0].points", "20000 vertices", "--max-vertices"],
    );
    assert!(t.elapsed().as_secs() < 30, "refused before rasterizing");
    // steps: 8.0 / 0.001 = 8000 steps, above the default budget of 2000
    let text = format!(
        "{BASE}\n[dynamics]\nmodel = \"double-integrator\"\nprogress_axis = \"x\"\nprogress_rate = 1.0\ncontrol_axis = \"y\"\naccel_bounds = [-1.0, 1.0]\ndt = 0.001\nhorizon = 8.0\n"
    );
    write(dir.path(), "s.toml", &text);
    let r = run_in(dir.path(), &["verify", "s.toml"]);
    refused(&r, &["dynamics.horizon", "8000 steps", "--max-steps"]);
}

#[test]
fn stdout_errors_keep_the_verdict_or_exit_2() {
    // a closed pipe keeps the ruled-out exit code 1
    let out = std::process::Command::new("bash")
        .arg("-c")
        .arg(format!(
            "set -o pipefail; {} verify specs/ring.toml --policy continuous --json - | head -c 10 >/dev/null",
            env!("CARGO_BIN_EXE_topocert")
        ))
        .current_dir(root())
        .output()
        .expect("bash");
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // a full device loses nothing silently
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_topocert"))
        .args(["verify", "specs/ring.toml", "--json", "-"])
        .current_dir(root())
        .stdout(std::fs::File::create("/dev/full").expect("/dev/full"))
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot write to stdout"));
    // a closed stdout (`>&-`) is exit 2 with a message, not a silent 0;
    // `--help` and a reader that leaves at once (`| true`) still keep theirs
    for (line, code, words) in [
        (
            "\"$0\" verify specs/ring.toml --json - >&-",
            2,
            "stdout is closed",
        ),
        (
            "\"$0\" check proofs/certs/ring.cert.json >&-",
            2,
            "stdout is closed",
        ),
        (
            "set -o pipefail; \"$0\" verify specs/ring.toml --policy continuous --json - | true",
            1,
            "",
        ),
        (
            "set -o pipefail; \"$0\" verify specs/ring.toml --json - | true",
            0,
            "",
        ),
    ] {
        let out = std::process::Command::new("bash")
            .args(["-c", line, env!("CARGO_BIN_EXE_topocert")])
            .current_dir(root())
            .output()
            .expect("bash");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{line}: {err}");
        assert!(err.contains(words), "{line}: {err}");
    }
}

#[test]
fn output_paths_are_checked_before_the_work() {
    let dir = tempfile::tempdir().expect("tempdir");
    write(dir.path(), "s.toml", BASE);
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--json", "x.json", "--cert", "x.json"], "same file"),
        (
            vec!["--cert", "./x.json", "--render", "x.json"],
            "same file",
        ),
        (vec!["--cert", "-"], "--cert -"),
        (vec!["--render", "-"], "--render -"),
        (vec!["--render", "pic.jpg"], ".svg or .png"),
        (vec!["--cert", "no/such/dir/c.json"], "does not exist"),
        (vec!["--cert", "link.json"], "not a regular file"),
        (vec!["--json", "sub"], "not a regular file"),
    ];
    std::os::unix::fs::symlink(dir.path().join("target.json"), dir.path().join("link.json"))
        .expect("symlink");
    std::fs::create_dir(dir.path().join("sub")).expect("mkdir");
    for (extra, needle) in cases {
        let mut args = vec!["verify", "s.toml"];
        args.extend(extra.iter());
        let r = run_in(dir.path(), &args);
        refused(&r, &[needle]);
    }
    assert!(
        !dir.path().join("target.json").exists(),
        "the symlink's target is untouched"
    );
    assert!(!dir.path().join("-").exists());
    let r = run_in(dir.path(), &["render", "s.toml", "-o", "-"]);
    refused(&r, &["--output -"]);
    // nothing temporary is left behind
    let left: Vec<String> = std::fs::read_dir(dir.path())
        .expect("dir")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn an_interrupted_render_leaves_no_temporary_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    // a large grid takes a while to draw: interrupt it with SIGTERM
    write(
        dir.path(),
        "s.toml",
        &BASE.replace("cell = 0.1", "cell = 0.0015"),
    );
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_topocert"))
        .args(["render", "s.toml", "-o", "pic.png"])
        .current_dir(dir.path())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    // wait for the temporary file to appear, then interrupt
    let t = std::time::Instant::now();
    let tmp_exists = || {
        std::fs::read_dir(dir.path())
            .expect("dir")
            .filter_map(|e| e.ok())
            .any(|e| e.file_name().to_string_lossy().contains(".tmp"))
    };
    while !tmp_exists() && t.elapsed().as_secs() < 60 {
        if child.try_wait().expect("wait").is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert!(tmp_exists(), "the render writes through a temporary file");
    let pid = child.id().to_string();
    let _ = std::process::Command::new("kill")
        .args(["-TERM", &pid])
        .status();
    let status = child.wait().expect("wait");
    if status.code() == Some(0) {
        // it finished before the signal: the picture is complete
        assert!(dir.path().join("pic.png").exists());
    } else {
        assert_eq!(status.code(), Some(130), "{status:?}");
        assert!(!dir.path().join("pic.png").exists());
    }
    assert!(!tmp_exists(), "temporary file left behind");
}

/// Edits `run.json` of the run in `dir` with `f`.
fn edit_run(dir: &Path, f: impl Fn(&mut serde_json::Value)) {
    let p = dir.join("checkpoint/run.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).expect("read")).expect("json");
    f(&mut v);
    std::fs::write(&p, v.to_string()).expect("write");
}

#[test]
fn checkpoints_are_validated_like_specs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = root().join("specs/pillar-point.toml");
    let spec = spec.to_str().expect("utf-8");
    let run = dir.path().join("run");
    let run_s = run.to_str().expect("utf-8");
    let r = topocert(&[
        "train",
        spec,
        "--algo",
        "sac",
        "--force",
        "--preset",
        "quick",
        "--iterations",
        "40",
        "--out",
        run_s,
        "--quiet",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let pristine = std::fs::read(run.join("checkpoint/run.json")).expect("read");
    let v: serde_json::Value = serde_json::from_slice(&pristine).expect("json");
    assert_eq!(v["checksums"]["state"].as_str().map(str::len), Some(64));
    // a resume that would do nothing is refused, not a silent exit 0
    for n in ["40", "20"] {
        let r = topocert(&["train", spec, "--resume", run_s, "--iterations", n]);
        refused(&r, &["would do nothing", "N > 40"]);
    }
    let act = |r: &Path| {
        topocert(&[
            "act",
            r.to_str().expect("utf-8"),
            "--spec",
            spec,
            "--start",
            "0,0",
        ])
    };
    assert!(act(&run).code <= 1, "the pristine run rolls out");
    // absurd sizes in run.json are refused before anything is allocated
    for (key, value, needle) in [
        (
            "hidden",
            serde_json::json!(1_000_000_000u64),
            "hidden must be at most 4096",
        ),
        (
            "envs",
            serde_json::json!(1_000_000_000u64),
            "envs must be at most 65536",
        ),
        ("layers", serde_json::json!(0), "layers must be positive"),
    ] {
        edit_run(&run, |v| v["config"]["hyper"][key] = value.clone());
        refused(&act(&run), &[needle]);
        std::fs::write(run.join("checkpoint/run.json"), &pristine).expect("restore");
    }
    edit_run(&run, |v| {
        v["progress"]["iteration"] = serde_json::json!(1_000_000)
    });
    refused(&act(&run), &["beyond the run's 40 iterations"]);
    std::fs::write(run.join("checkpoint/run.json"), &pristine).expect("restore");
    // a changed state or policy file fails its checksum
    for file in ["state.safetensors", "policy.safetensors"] {
        let p = run.join("checkpoint").join(file);
        let good = std::fs::read(&p).expect("read");
        let mut bad = good.clone();
        let last = bad.len() - 1;
        bad[last] ^= 1;
        std::fs::write(&p, &bad).expect("write");
        let r = topocert(&["train", spec, "--resume", run_s, "--iterations", "60"]);
        refused(&r, &[file, "does not match run.json"]);
        std::fs::write(&p, &good).expect("restore");
    }
    // a policy trained on another spec is refused by act and falsify
    let other = root().join("specs/pillar-slanted.toml");
    let other = other.to_str().expect("utf-8");
    let r = topocert(&["act", run_s, "--spec", other, "--start", "0,0"]);
    refused(&r, &["trained on another spec", "--other-spec"]);
    let r = topocert(&["falsify", other, "--policy", run_s, "--starts", "3"]);
    refused(&r, &["trained on another spec"]);
    let r = topocert(&[
        "act",
        run_s,
        "--spec",
        other,
        "--start",
        "0,0",
        "--other-spec",
    ]);
    assert!(r.code <= 1, "{}", r.stderr);
}
