//! The README's commands work: those that run quickly (verify, check,
//! render, a 300-iteration training, act, falsify, prove) run here, in a
//! scratch folder beside the repository's specs and proofs; the others (a
//! quick `confirm` takes minutes) and every command in docs/ must parse
//! (`TOPOCERT_PARSE_ONLY`, which stops after the argument parser).

mod common;
use common::*;
use std::path::Path;
use std::process::Command;

/// The `topocert ...` command lines of a markdown file: the lines of its
/// `sh` blocks (comments cut) and the `$ ` lines of its `console` blocks,
/// with `cargo run --release --` read as `topocert`.
fn commands(md: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut block: Option<String> = None;
    for line in md.lines() {
        if let Some(kind) = line.strip_prefix("```") {
            block = match block {
                None => Some(kind.trim().to_string()),
                Some(_) => None,
            };
            continue;
        }
        let cmd = match block.as_deref() {
            Some("sh") => line.split(" #").next().unwrap_or("").trim(),
            Some("console") => match line.strip_prefix("$ ") {
                Some(c) => c.split(" |").next().unwrap_or("").trim(),
                None => continue,
            },
            _ => continue,
        };
        let cmd = cmd
            .strip_prefix("cargo run --release -- ")
            .map(|c| format!("topocert {c}"))
            .unwrap_or_else(|| cmd.to_string());
        if let Some(rest) = cmd.strip_prefix("topocert ") {
            out.push(split_words(rest));
        } else if let Some(rest) = cmd.strip_prefix("mkdir -p ") {
            // folders a command writes into
            out.push(vec!["mkdir".to_string(), rest.trim().to_string()]);
        }
    }
    out
}

/// Words split as a shell splits these lines (no quotes in them).
fn split_words(s: &str) -> Vec<String> {
    assert!(!s.contains(['"', '\'']), "a quoted README command: {s}");
    s.split_whitespace().map(str::to_string).collect()
}

/// A synopsis line (`SPEC|DIR...`, `[--json PATH|-]`) rather than a command.
fn is_synopsis(args: &[String]) -> bool {
    args.iter().any(|a| {
        a.contains(['[', '|'])
            || a.contains("...")
            || a.chars().any(|c| c.is_ascii_uppercase()) && !a.contains('/') && !a.starts_with('-')
    })
}

fn run_in(dir: &Path, args: &[String], parse_only: bool) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_topocert"));
    c.args(args).current_dir(dir);
    if parse_only {
        c.env("TOPOCERT_PARSE_ONLY", "1");
    }
    c.output().expect("run topocert")
}

#[test]
fn the_readme_commands_run_and_the_docs_commands_parse() {
    let root = root();
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README");
    assert!(
        readme.lines().count() < 200,
        "the README has grown past 200 lines"
    );
    let dir = tempfile::tempdir().expect("tmp");
    for shared in ["specs", "proofs"] {
        std::os::unix::fs::symlink(root.join(shared), dir.path().join(shared)).expect("link");
    }
    let cmds = commands(&readme);
    let mut ran = Vec::new();
    for args in &cmds {
        let sub = args[0].as_str();
        if sub == "mkdir" {
            std::fs::create_dir_all(dir.path().join(&args[1])).expect("mkdir");
            continue;
        }
        // a quick confirm trains two policies for minutes: parse only
        let parse_only = sub == "confirm";
        let out = run_in(dir.path(), args, parse_only);
        let code = out.status.code();
        // verify exits 1 where --policy is ruled out, falsify 0 when it
        // found a failing start, act 1 when the rollout fails
        let ok = match sub {
            "verify" => matches!(code, Some(0 | 1)),
            "act" => matches!(code, Some(0 | 1)),
            _ => code == Some(0),
        };
        assert!(
            ok,
            "topocert {}: exit {code:?}\n{}{}",
            args.join(" "),
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        if !parse_only {
            ran.push(sub.to_string());
        }
    }
    for sub in [
        "verify", "check", "render", "train", "act", "falsify", "prove",
    ] {
        assert!(ran.iter().any(|r| r == sub), "the README runs no `{sub}`");
    }
    // what they wrote
    for f in [
        "ring.cert.json",
        "bypass.svg",
        "runs/pp-sac/checkpoint/run.json",
        "mupo.policy.cert.json",
    ] {
        assert!(dir.path().join(f).is_file(), "{f} was not written");
    }
    // every command of the guides parses
    let mut parsed = 0;
    for entry in std::fs::read_dir(root.join("docs")).expect("docs") {
        let path = entry.expect("entry").path();
        let text = std::fs::read_to_string(&path).expect("doc");
        for args in commands(&text)
            .into_iter()
            .filter(|a| a[0] != "mkdir" && !is_synopsis(a))
        {
            let out = run_in(dir.path(), &args, true);
            assert_eq!(
                out.status.code(),
                Some(0),
                "{}: topocert {} does not parse:\n{}",
                path.display(),
                args.join(" "),
                String::from_utf8_lossy(&out.stderr)
            );
            parsed += 1;
        }
    }
    assert!(parsed >= 20, "only {parsed} commands in docs/");
}
