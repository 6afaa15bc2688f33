//! `topocert verify` as a CI gate over several specs and folders: the exit
//! code's precedence (2 > 1 > 3 > 0), the summary table, JSON Lines,
//! certificate and picture folders, GitHub annotations and the JUnit file.

mod common;
use common::*;
use serde::Deserialize;
use std::path::Path;

/// A spec file of a gate folder and its exit code alone with
/// `--policy continuous`.
type Spec = (&'static str, i32);
const RING: Spec = ("ring.toml", 1);
const TWO_RINGS: Spec = ("two-rings.toml", 0);
const COARSE: Spec = ("coarse.toml", 3);
const BAD: Spec = ("bad.toml", 2);
const INSIDE: Spec = ("inside.toml", 2);

/// SMALL_SPEC with two broken lines: a zero size and an unknown goal kind.
fn bad_text() -> String {
    let t = SMALL_SPEC.replacen("size = [1.0, 1.0]", "size = [0.0, 1.0]", 1);
    let goal = t.find("[goal]").expect("goal");
    format!(
        "{}{}",
        &t[..goal],
        t[goal..].replacen("kind = \"point\"", "kind = \"nope\"", 1)
    )
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .unwrap_or_else(|| panic!("{needle:?} not in the spec"))
        + 1
}

/// A folder with a certified ring (ruled out for a continuous policy), a
/// no-obstruction spec, the ring on a grid too coarse to decide
/// (inconclusive), a spec that does not load (two located problems) and
/// one whose X_init meets an obstacle (`invalid-spec`).
fn gate_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("tempdir");
    let ring = std::fs::read_to_string(root().join("specs/ring.toml")).expect("ring");
    std::fs::write(dir.path().join(RING.0), &ring).expect("write");
    std::fs::copy(
        root().join("specs/two-rings.toml"),
        dir.path().join(TWO_RINGS.0),
    )
    .expect("copy");
    let coarse = ring.replacen("cell = 0.05", "cell = 1.0", 1);
    assert_ne!(coarse, ring);
    std::fs::write(dir.path().join(COARSE.0), coarse).expect("write");
    std::fs::write(dir.path().join(BAD.0), bad_text()).expect("write");
    let inside = SMALL_SPEC.replacen("at = [1.0, 1.0]", "at = [5.0, 5.0]", 1);
    assert_ne!(inside, SMALL_SPEC);
    std::fs::write(dir.path().join(INSIDE.0), inside).expect("write");
    dir
}

/// One row of the summary table, split on runs of two or more spaces.
#[derive(Debug)]
struct Row {
    spec: String,
    verdict: String,
    modes: String,
    reason: String,
    exit: i32,
    time: String,
}

/// The table's rows under its header, and its closing line.
fn table(stdout: &str) -> (Vec<Row>, String) {
    let lines: Vec<&str> = stdout.lines().collect();
    let cells = |l: &str| -> Vec<String> {
        l.split("  ")
            .map(str::trim)
            .filter(|c| !c.is_empty())
            .map(String::from)
            .collect()
    };
    assert_eq!(
        cells(lines[0]),
        ["spec", "verdict", "modes", "reason", "exit", "time"],
        "{stdout}"
    );
    let rows = lines[1..lines.len() - 1]
        .iter()
        .map(|l| {
            let c = cells(l);
            assert_eq!(c.len(), 6, "{l}");
            Row {
                spec: c[0].clone(),
                verdict: c[1].clone(),
                modes: c[2].clone(),
                reason: c[3].clone(),
                exit: c[4].parse().expect("exit"),
                time: c[5].clone(),
            }
        })
        .collect();
    (rows, lines[lines.len() - 1].to_string())
}

fn run_gate(dir: &Path, specs: &[&str], extra: &[&str]) -> Run {
    let mut args = vec!["verify"];
    args.extend_from_slice(specs);
    args.extend_from_slice(extra);
    topocert_in(dir, &args)
}

#[test]
fn the_exit_code_is_the_most_severe_of_the_specs() {
    let dir = gate_dir();
    let cont = ["--policy", "continuous"];
    // (specs, the gate's exit code with --policy continuous)
    let cases: &[(&[Spec], i32)] = &[
        (&[TWO_RINGS, TWO_RINGS], 0),
        (&[TWO_RINGS, COARSE], 3),
        (&[COARSE, TWO_RINGS], 3),
        (&[COARSE, RING], 1),
        (&[RING, COARSE, TWO_RINGS], 1),
        (&[RING, BAD], 2),
        (&[BAD, RING], 2),
        (&[COARSE, BAD], 2),
        (&[TWO_RINGS, BAD], 2),
        (&[TWO_RINGS, INSIDE], 2),
        (&[INSIDE, RING, COARSE], 2),
        (&[RING, COARSE, TWO_RINGS, BAD, INSIDE], 2),
    ];
    for (specs, expect) in cases {
        let names: Vec<&str> = specs.iter().map(|s| s.0).collect();
        // two-rings twice would write one certificate twice: no outputs here
        let r = run_gate(dir.path(), &names, &cont);
        assert_eq!(r.code, *expect, "{names:?}: {}", r.stderr);
        let (rows, last) = table(&r.stdout);
        let got: Vec<(&str, i32)> = rows.iter().map(|w| (w.spec.as_str(), w.exit)).collect();
        assert_eq!(got, specs.to_vec(), "every spec verified, in order");
        assert!(last.ends_with(&format!("exit {expect}")), "{last}");
    }
    // without --policy nothing is ruled out: the ring is 0, inconclusive 3
    let r = run_gate(dir.path(), &[RING.0, TWO_RINGS.0], &[]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let r = run_gate(dir.path(), &[RING.0, COARSE.0], &[]);
    assert_eq!(r.code, 3, "{}", r.stderr);
    // mixture:2 suffices on the ring; walled-garden (infeasible) rules out every policy
    let ring = root().join("specs/ring.toml");
    let garden = root().join("specs/walled-garden.toml");
    let (ring, garden) = (ring.to_str().expect("utf8"), garden.to_str().expect("utf8"));
    let r = run_gate(dir.path(), &[ring, TWO_RINGS.0], &["--policy", "mixture:2"]);
    assert_eq!(r.code, 0, "{}", r.stdout);
    let r = run_gate(dir.path(), &[ring, TWO_RINGS.0], &["--policy", "mixture:1"]);
    assert_eq!(r.code, 1, "{}", r.stdout);
    let r = run_gate(dir.path(), &[ring, garden], &["--policy", "mixture:2"]);
    assert_eq!(r.code, 1, "{}", r.stdout);
    let (rows, _) = table(&r.stdout);
    assert_eq!((rows[0].exit, rows[1].exit), (0, 1));
    assert_eq!(rows[1].verdict, "infeasible");
    assert_eq!(rows[1].modes, "none");
}

#[test]
fn a_spec_that_does_not_load_is_printed_and_the_others_are_verified() {
    let dir = gate_dir();
    let r = run_gate(
        dir.path(),
        &[BAD.0, "missing.toml", RING.0],
        &["--policy", "continuous"],
    );
    assert_eq!(r.code, 2);
    let text = bad_text();
    for needle in ["size = [0.0, 1.0]", "kind = \"nope\""] {
        let want = format!("bad.toml:{}:", line_of(&text, needle));
        assert!(r.stderr.contains(&want), "{want} in {}", r.stderr);
    }
    assert!(
        r.stderr.contains("cannot read missing.toml"),
        "{}",
        r.stderr
    );
    let (rows, _) = table(&r.stdout);
    assert_eq!(rows.len(), 3);
    assert_eq!(
        (rows[2].spec.as_str(), rows[2].verdict.as_str()),
        (RING.0, "continuous-infeasible")
    );
    for row in &rows[..2] {
        assert_eq!(
            (row.verdict.as_str(), row.reason.as_str(), row.exit),
            ("invalid-spec", "spec-error", 2)
        );
    }
}

#[test]
fn the_summary_table_has_a_row_per_spec_and_the_totals() {
    let dir = gate_dir();
    let r = run_gate(dir.path(), &["."], &["--policy", "continuous"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    let (rows, last) = table(&r.stdout);
    // a folder: every *.toml in it, sorted by name
    let specs: Vec<&str> = rows.iter().map(|w| w.spec.as_str()).collect();
    assert_eq!(
        specs,
        [
            "./bad.toml",
            "./coarse.toml",
            "./inside.toml",
            "./ring.toml",
            "./two-rings.toml"
        ]
    );
    let by = |s: &str| rows.iter().find(|w| w.spec.ends_with(s)).expect(s);
    let ring = by(RING.0);
    assert_eq!(
        (
            ring.verdict.as_str(),
            ring.modes.as_str(),
            ring.reason.as_str(),
            ring.exit
        ),
        ("continuous-infeasible", "2", "theorem-2", 1)
    );
    let two = by(TWO_RINGS.0);
    assert_eq!(
        (
            two.verdict.as_str(),
            two.modes.as_str(),
            two.reason.as_str(),
            two.exit
        ),
        ("no-obstruction", "1", "no-obstruction", 0)
    );
    let coarse = by(COARSE.0);
    assert_eq!(
        (coarse.verdict.as_str(), coarse.modes.as_str(), coarse.exit),
        ("inconclusive", "-", 3)
    );
    assert!(coarse.reason.contains("undecided"), "{}", coarse.reason);
    let inside = by(INSIDE.0);
    assert_eq!(
        (inside.verdict.as_str(), inside.reason.as_str(), inside.exit),
        ("invalid-spec", "overlap", 2)
    );
    for w in &rows {
        let ms = w.time.strip_suffix(" ms").expect("ms");
        assert!(ms.parse::<f64>().expect("number") >= 0.0, "{}", w.time);
    }
    assert_eq!(
        last,
        "5 specs: 2 bad input or invalid-spec (2), 1 ruled out by --policy continuous (1), \
         1 inconclusive (3), 1 verdict reached (0); exit 2"
    );
}

#[test]
fn a_folder_is_its_toml_files_by_name_not_its_subfolders() {
    let dir = tempfile::tempdir().expect("tempdir");
    let specs = dir.path().join("specs");
    std::fs::create_dir_all(specs.join("sub")).expect("mkdir");
    let ring = root().join("specs/ring.toml");
    std::fs::copy(&ring, specs.join("b.toml")).expect("copy");
    std::fs::copy(&ring, specs.join("a.toml")).expect("copy");
    std::fs::copy(&ring, specs.join("sub/c.toml")).expect("copy");
    std::fs::write(specs.join("notes.txt"), "not a spec").expect("write");
    let r = topocert_in(dir.path(), &["verify", "specs"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let (rows, _) = table(&r.stdout);
    let got: Vec<&str> = rows.iter().map(|w| w.spec.as_str()).collect();
    assert_eq!(got, ["specs/a.toml", "specs/b.toml"]);
    // a folder of one spec is still a gate (a table), a lone file is not
    std::fs::create_dir(dir.path().join("one")).expect("mkdir");
    std::fs::copy(&ring, dir.path().join("one/ring.toml")).expect("copy");
    let r = topocert_in(dir.path(), &["verify", "one"]);
    assert!(r.stdout.starts_with("spec "), "{}", r.stdout);
    let r = topocert_in(dir.path(), &["verify", "one/ring.toml"]);
    assert!(
        r.stdout.starts_with("ring: continuous-infeasible\n"),
        "{}",
        r.stdout
    );
    // a folder without a spec is refused: a gate over nothing must not pass
    std::fs::create_dir(dir.path().join("empty")).expect("mkdir");
    let r = topocert_in(dir.path(), &["verify", "specs", "empty"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("empty holds no *.toml"), "{}", r.stderr);
    assert!(r.stdout.is_empty(), "refused before any work: {}", r.stdout);
}

/// The fields of a JSON Lines report this test reads, as a consumer would.
#[derive(Debug, Deserialize)]
struct Line {
    /// The spec file as given.
    file: String,
    version: u32,
    spec: String,
    verdict: String,
    reasons: Vec<Reason>,
    required_modes: Option<u32>,
    certificate: Option<String>,
}

fn json_lines(text: &str) -> Vec<Line> {
    text.lines()
        .map(|l| {
            assert!(l.starts_with('{') && l.ends_with('}'), "compact: {l}");
            serde_json::from_str(l).unwrap_or_else(|e| panic!("bad JSON line ({e}): {l}"))
        })
        .collect()
}

#[test]
fn json_lines_hold_one_compact_report_per_spec() {
    let dir = gate_dir();
    let specs = [RING.0, BAD.0, COARSE.0, TWO_RINGS.0, INSIDE.0];
    let r = run_gate(
        dir.path(),
        &specs,
        &["--json", "-", "--policy", "continuous"],
    );
    assert_eq!(r.code, 2);
    assert_eq!(r.stdout.lines().count(), specs.len(), "{}", r.stdout);
    let lines = json_lines(&r.stdout);
    let got: Vec<(&str, &str)> = lines
        .iter()
        .map(|l| (l.spec.as_str(), l.verdict.as_str()))
        .collect();
    assert_eq!(
        got,
        [
            ("ring", "continuous-infeasible"),
            (BAD.0, "invalid-spec"),
            ("ring", "inconclusive"),
            ("two-rings", "no-obstruction"),
            ("bad", "invalid-spec"),
        ]
    );
    let files: Vec<&str> = lines.iter().map(|l| l.file.as_str()).collect();
    assert_eq!(files, specs);
    assert!(lines.iter().all(|l| l.version == 1));
    assert!(
        r.stdout
            .starts_with("{\"file\":\"ring.toml\",\"version\":1,"),
        "{}",
        r.stdout
    );
    assert_eq!(lines[0].required_modes, Some(2));
    assert_eq!(lines[0].reasons[0].kind, "theorem-2");
    assert_eq!(lines[1].reasons.len(), 2, "both problems of bad.toml");
    assert!(lines[1].reasons.iter().all(|r| r.kind == "spec-error"));
    assert_eq!(lines[4].reasons[0].kind, "overlap");
    // to a file: the same lines, atomically, and the table on stdout
    let r = run_gate(dir.path(), &specs, &["--json", "out.jsonl"]);
    assert_eq!(r.code, 2);
    let (rows, _) = table(&r.stdout);
    assert_eq!(rows.len(), specs.len());
    let text = std::fs::read_to_string(dir.path().join("out.jsonl")).expect("jsonl");
    let from_file: Vec<String> = json_lines(&text).into_iter().map(|l| l.verdict).collect();
    let from_stdout: Vec<String> = lines.into_iter().map(|l| l.verdict).collect();
    assert_eq!(from_file, from_stdout);
    let temps: Vec<String> = std::fs::read_dir(dir.path())
        .expect("dir")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp"))
        .collect();
    assert!(temps.is_empty(), "{temps:?}");
}

#[test]
fn cert_folder_holds_a_certificate_per_spec_that_check_accepts() {
    let dir = gate_dir();
    std::fs::create_dir(dir.path().join("certs")).expect("mkdir");
    std::fs::create_dir(dir.path().join("pics")).expect("mkdir");
    let heading = root().join("specs/park-any-heading.toml");
    let heading = heading.to_str().expect("utf8");
    let specs = [RING.0, TWO_RINGS.0, COARSE.0, heading, BAD.0];
    let r = run_gate(
        dir.path(),
        &specs,
        &["--cert", "certs", "--render", "pics", "--json", "-"],
    );
    assert_eq!(r.code, 2, "bad.toml: {}", r.stderr);
    let mut certs: Vec<String> = std::fs::read_dir(dir.path().join("certs"))
        .expect("certs")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    certs.sort();
    assert_eq!(
        certs,
        [
            "coarse.cert.json",
            "park-any-heading.cert.json",
            "ring.cert.json",
            "two-rings.cert.json"
        ],
        "one per spec with a verdict, none for bad.toml"
    );
    for c in &certs {
        let r = topocert_in(dir.path(), &["check", &format!("certs/{c}")]);
        assert_eq!(r.code, 0, "{c}: {}", r.stdout);
        assert!(r.stdout.contains("valid"), "{c}: {}", r.stdout);
    }
    let lines = json_lines(&r.stdout);
    assert_eq!(
        lines[0].certificate.as_deref(),
        Some("certs/ring.cert.json")
    );
    assert_eq!(lines[4].certificate, None);
    for stem in ["ring", "two-rings", "coarse", "park-any-heading"] {
        let svg =
            std::fs::read_to_string(dir.path().join(format!("pics/{stem}.svg"))).expect("svg");
        assert!(svg.contains("<svg"), "{stem}");
    }
    // --render-format png picks the pictures' type
    let r = run_gate(
        dir.path(),
        &[RING.0, TWO_RINGS.0],
        &["--render", "pics", "--render-format", "png"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let png = std::fs::read(dir.path().join("pics/ring.png")).expect("png");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn a_cert_or_render_that_is_not_a_folder_is_refused_before_any_work() {
    let dir = gate_dir();
    std::fs::write(dir.path().join("file.json"), "x").expect("write");
    for flag in ["--cert", "--render"] {
        for target in ["file.json", "no-such-folder"] {
            let r = run_gate(
                dir.path(),
                &[RING.0, TWO_RINGS.0],
                &[flag, target, "--json", "out.jsonl"],
            );
            assert_eq!(r.code, 2, "{flag} {target}");
            assert!(
                r.stderr
                    .contains(&format!("{flag} {target}: with several specs or a folder")),
                "{}",
                r.stderr
            );
            assert!(r.stdout.is_empty(), "{}", r.stdout);
            assert!(!dir.path().join("out.jsonl").exists(), "no work was done");
        }
    }
    assert_eq!(
        std::fs::read_to_string(dir.path().join("file.json")).expect("read"),
        "x"
    );
    // two specs with one stem would write one certificate twice
    std::fs::create_dir(dir.path().join("certs")).expect("mkdir");
    std::fs::create_dir(dir.path().join("other")).expect("mkdir");
    std::fs::copy(dir.path().join(RING.0), dir.path().join("other/ring.toml")).expect("copy");
    let r = run_gate(
        dir.path(),
        &[RING.0, "other/ring.toml"],
        &["--cert", "certs"],
    );
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("would both write"), "{}", r.stderr);
    assert!(r.stdout.is_empty());
    // an existing folder where a certificate goes is not replaced (check_outputs)
    std::fs::create_dir(dir.path().join("certs/ring.cert.json")).expect("mkdir");
    let r = run_gate(dir.path(), &[RING.0, TWO_RINGS.0], &["--cert", "certs"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("not a regular file"), "{}", r.stderr);
    assert!(!dir.path().join("certs/two-rings.cert.json").exists());
    // --json - and an annotation format cannot share stdout
    for f in ["github", "junit"] {
        let r = run_gate(
            dir.path(),
            &[RING.0, TWO_RINGS.0],
            &["--json", "-", "--format", f],
        );
        assert_eq!(r.code, 2, "{f}");
        assert!(r.stderr.contains("both write to stdout"), "{}", r.stderr);
    }
}

/// A workflow command as GitHub documents it:
/// `::LEVEL key=value,key=value::message`, properties escaped with %25,
/// %0D, %0A, %3A, %2C and the message with %25, %0D, %0A.
#[derive(Debug)]
struct Command {
    level: String,
    props: Vec<(String, String)>,
    message: String,
}

/// Undoes GitHub's escaping, refusing any `%` that is not one of `allowed`
/// and any raw character that should have been escaped.
fn unescape(s: &str, allowed: &[(&str, char)], raw_forbidden: &[char]) -> String {
    assert!(
        !s.contains(raw_forbidden),
        "unescaped {raw_forbidden:?} in {s:?}"
    );
    let mut out = String::new();
    let mut rest = s;
    while let Some(i) = rest.find('%') {
        out.push_str(&rest[..i]);
        let tail = &rest[i..];
        let (code, c) = allowed
            .iter()
            .find(|(code, _)| tail.starts_with(code))
            .unwrap_or_else(|| panic!("a bare % in {s:?}"));
        out.push(*c);
        rest = &tail[code.len()..];
    }
    out.push_str(rest);
    out
}

const DATA: &[(&str, char)] = &[("%25", '%'), ("%0D", '\r'), ("%0A", '\n')];
const PROPERTY: &[(&str, char)] = &[
    ("%25", '%'),
    ("%0D", '\r'),
    ("%0A", '\n'),
    ("%3A", ':'),
    ("%2C", ','),
];

/// Parses one line as `^::(error|warning|notice) (file|line|title|col|endLine|endColumn)=[^,:]*(,...)*::[^\r\n]*$`.
fn parse_command(line: &str) -> Command {
    let body = line
        .strip_prefix("::")
        .unwrap_or_else(|| panic!("not a command: {line}"));
    let (head, message) = body
        .split_once("::")
        .unwrap_or_else(|| panic!("no `::` before the message: {line}"));
    let (level, props) = head
        .split_once(' ')
        .unwrap_or_else(|| panic!("no properties: {line}"));
    assert!(
        ["error", "warning", "notice"].contains(&level),
        "level {level}: {line}"
    );
    let props = props
        .split(',')
        .map(|kv| {
            let (k, v) = kv
                .split_once('=')
                .unwrap_or_else(|| panic!("not key=value: {kv}"));
            assert!(
                ["file", "line", "title", "col", "endLine", "endColumn"].contains(&k),
                "key {k}: {line}"
            );
            (
                k.to_string(),
                unescape(v, PROPERTY, &[':', ',', '\r', '\n']),
            )
        })
        .collect();
    Command {
        level: level.to_string(),
        props,
        message: unescape(message, DATA, &['\r', '\n']),
    }
}

impl Command {
    fn prop(&self, k: &str) -> Option<&str> {
        self.props
            .iter()
            .find(|(key, _)| key == k)
            .map(|(_, v)| v.as_str())
    }
}

#[test]
fn github_annotations_follow_the_documented_format() {
    let dir = gate_dir();
    // a file name with %, , and : and a message with % test the escaping
    std::fs::copy(dir.path().join(RING.0), dir.path().join("50%,b:c.toml")).expect("copy");
    let specs = [
        BAD.0,
        COARSE.0,
        INSIDE.0,
        RING.0,
        TWO_RINGS.0,
        "50%,b:c.toml",
        "no%pe.toml",
    ];
    let r = run_gate(
        dir.path(),
        &specs,
        &["--format", "github", "--policy", "continuous"],
    );
    assert_eq!(r.code, 2, "{}", r.stderr);
    let cmds: Vec<Command> = r.stdout.lines().map(parse_command).collect();
    let of =
        |f: &str| -> Vec<&Command> { cmds.iter().filter(|c| c.prop("file") == Some(f)).collect() };
    assert_eq!(cmds.len(), 8, "{}", r.stdout);
    // the bad spec: one error at each broken line
    let text = bad_text();
    let bad = of(BAD.0);
    let lines: Vec<(usize, &str)> = bad
        .iter()
        .map(|c| {
            (
                c.prop("line").expect("line").parse().expect("n"),
                c.level.as_str(),
            )
        })
        .collect();
    assert_eq!(
        lines,
        [
            (line_of(&text, "size = [0.0, 1.0]"), "error"),
            (line_of(&text, "kind = \"nope\""), "error")
        ]
    );
    assert_eq!(bad[0].prop("title"), Some("topocert: invalid-spec"));
    assert!(
        bad[0].message.contains("`obstacles[0].size`"),
        "{}",
        bad[0].message
    );
    assert!(bad[1].message.contains("`goal.kind`"), "{}", bad[1].message);
    assert!(
        bad[1].message.contains("\nhelp: expected one of"),
        "{}",
        bad[1].message
    );
    // invalid-spec: an error at the [init] table
    let inside = of(INSIDE.0);
    assert_eq!(inside.len(), 1);
    assert_eq!(inside[0].level, "error");
    assert_eq!(
        inside[0].prop("line"),
        Some(line_of(SMALL_SPEC, "[init]").to_string().as_str())
    );
    assert!(inside[0].message.contains("X_init is not inside X_cstr"));
    // ruled out: an error; inconclusive: a warning; otherwise a notice
    let ring = of(RING.0);
    assert_eq!((ring.len(), ring[0].level.as_str()), (1, "error"));
    assert_eq!(
        ring[0].prop("title"),
        Some("topocert: --policy continuous ruled out")
    );
    assert!(
        ring[0]
            .message
            .starts_with("ring: continuous-infeasible (policy modes needed: 2)\n  theorem-2 - "),
        "{}",
        ring[0].message
    );
    let coarse = of(COARSE.0);
    assert_eq!((coarse.len(), coarse[0].level.as_str()), (1, "warning"));
    assert!(
        coarse[0].message.starts_with("ring: inconclusive"),
        "{}",
        coarse[0].message
    );
    let two = of(TWO_RINGS.0);
    assert_eq!((two.len(), two[0].level.as_str()), (1, "notice"));
    assert_eq!(two[0].prop("title"), Some("topocert: no-obstruction"));
    assert_eq!(two[0].prop("line"), None);
    let odd = of("50%,b:c.toml");
    assert_eq!(odd.len(), 1, "the file property unescapes to the path");
    assert!(
        odd[0].message.starts_with("ring: continuous-infeasible"),
        "{}",
        odd[0].message
    );
    assert!(
        r.stdout.contains("::error file=50%25%2Cb%3Ac.toml,title=topocert%3A --policy continuous ruled out::ring: "),
        "{}",
        r.stdout
    );
    let missing = of("no%pe.toml");
    assert_eq!((missing.len(), missing[0].prop("line")), (1, None));
    assert!(
        missing[0].message.starts_with("cannot read no%pe.toml: "),
        "{}",
        missing[0].message
    );
    assert!(
        r.stdout.contains("::cannot read no%25pe.toml: "),
        "{}",
        r.stdout
    );
    // one spec file keeps today's human output, but --format github applies to it too
    let r = topocert_in(dir.path(), &["verify", BAD.0, "--format", "github"]);
    assert_eq!(r.code, 2);
    let one: Vec<Command> = r.stdout.lines().map(parse_command).collect();
    assert_eq!(one.len(), 2);
    assert_eq!(one[0].prop("line"), Some(lines[0].0.to_string().as_str()));
}

#[test]
fn the_junit_file_counts_failures_and_skips() {
    let dir = gate_dir();
    let specs = [RING.0, TWO_RINGS.0, COARSE.0, BAD.0];
    let r = run_gate(
        dir.path(),
        &specs,
        &[
            "--format",
            "github",
            "--junit",
            "out.xml",
            "--policy",
            "continuous",
        ],
    );
    assert_eq!(r.code, 2);
    assert_eq!(r.stdout.lines().filter(|l| l.starts_with("::")).count(), 5);
    let xml = std::fs::read_to_string(dir.path().join("out.xml")).expect("xml");
    assert!(xml.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites "));
    assert!(
        xml.contains("tests=\"4\" failures=\"2\" errors=\"0\" skipped=\"1\""),
        "{xml}"
    );
    assert_eq!(xml.matches("<testcase ").count(), 4);
    assert!(xml.contains("<failure type=\"ruled-out\""), "{xml}");
    assert!(xml.contains("<failure type=\"invalid-spec\""), "{xml}");
    assert!(xml.contains("<skipped message=\"inconclusive: "), "{xml}");
    assert!(
        xml.contains("size must be finite and &gt; 0"),
        "escaped: {xml}"
    );
    // --format junit: the same report on stdout
    let r = run_gate(
        dir.path(),
        &specs,
        &["--format", "junit", "--policy", "continuous"],
    );
    assert_eq!(r.code, 2);
    assert!(r.stdout.starts_with("<?xml "), "{}", r.stdout);
    assert_eq!(r.stdout.matches("<testcase ").count(), 4);
}

#[test]
fn help_states_the_gate_and_its_exit_code_rule() {
    let r = topocert(&["verify", "--help"]);
    assert_eq!(r.code, 0);
    for needle in [
        "<SPEC|DIR>...",
        "2 > 1 > 3 > 0",
        "--format <human|github|junit>",
        "--junit <FILE>",
        "--render-format <svg|png>",
        "<skipped> for inconclusive",
    ] {
        assert!(r.stdout.contains(needle), "{needle} in --help");
    }
}
