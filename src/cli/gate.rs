//! `topocert verify` as a CI gate: several specs or folders, one summary
//! table, JSON Lines, GitHub Actions annotations and a JUnit report, and the
//! most severe exit code of them all ([`most_severe`]).

use super::verify::{Args, Format, Outcome, PictureFormat, Policy, Stage, verify_one};
use super::{VerifyExit, out, report_diag, write_atomic};
use std::path::{Path, PathBuf};

/// How severe a spec's exit code is for the gate: bad input or
/// `invalid-spec` (2) over a ruled-out policy (1) over inconclusive (3)
/// over a verdict (0).
fn rank(c: VerifyExit) -> u8 {
    match c {
        VerifyExit::BadInput => 3,
        VerifyExit::RuledOut => 2,
        VerifyExit::Inconclusive => 1,
        VerifyExit::Verdict => 0,
    }
}

/// The gate's exit code: the most severe of the specs' (2 > 1 > 3 > 0).
pub(super) fn most_severe(codes: impl IntoIterator<Item = VerifyExit>) -> VerifyExit {
    codes
        .into_iter()
        .max_by_key(|c| rank(*c))
        .unwrap_or(VerifyExit::Verdict)
}

/// The spec files the arguments name: a file as given, a folder as every
/// `*.toml` entry in it (not its subfolders), sorted by name. A folder
/// without one, or that cannot be read, is an error: a gate over nothing
/// must not pass.
fn expand(args: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut specs = Vec::new();
    for arg in args {
        if !arg.is_dir() {
            specs.push(arg.clone());
            continue;
        }
        let entries = std::fs::read_dir(arg)
            .map_err(|e| format!("cannot read folder {}: {e}", arg.display()))?;
        let mut found: Vec<PathBuf> = Vec::new();
        for entry in entries {
            let entry = entry.map_err(|e| format!("cannot read folder {}: {e}", arg.display()))?;
            let p = entry.path();
            if p.extension().is_some_and(|e| e == "toml") && !p.is_dir() {
                found.push(p);
            }
        }
        if found.is_empty() {
            return Err(format!(
                "folder {} holds no *.toml spec (subfolders are not read)",
                arg.display()
            ));
        }
        found.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
        specs.extend(found);
    }
    Ok(specs)
}

/// A `--cert` or `--render` of a gate must be an existing folder.
fn folder(flag: &str, p: Option<&Path>) -> Result<(), String> {
    match p {
        Some(d) if !d.is_dir() => Err(format!(
            "{flag} {}: with several specs or a folder, {flag} names an existing folder (one file per spec in it), and this is not one",
            d.display()
        )),
        _ => Ok(()),
    }
}

/// Where one spec's certificate and picture go.
struct Planned {
    spec: PathBuf,
    cert: Option<PathBuf>,
    render: Option<PathBuf>,
}

/// Every output path of the gate, checked before any work.
fn plan(a: &Args) -> Result<Vec<Planned>, String> {
    folder("--cert", a.cert.as_deref())?;
    folder("--render", a.render.as_deref())?;
    let specs = expand(&a.specs)?;
    let ext = a.render_format.unwrap_or(PictureFormat::Svg).ext();
    let mut planned: Vec<Planned> = Vec::new();
    for spec in specs {
        let stem = spec
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .ok_or_else(|| format!("{}: not a file name", spec.display()))?;
        let cert = a.cert.as_ref().map(|d| d.join(format!("{stem}.cert.json")));
        let render = a.render.as_ref().map(|d| d.join(format!("{stem}.{ext}")));
        for (flag, out) in [("--cert", &cert), ("--render", &render)] {
            let Some(out) = out else { continue };
            if let Some(other) = planned
                .iter()
                .find(|p| [&p.cert, &p.render].contains(&&Some(out.clone())))
            {
                return Err(format!(
                    "{} and {} would both write {} ({flag} writes <spec-stem>.* per spec): rename one",
                    other.spec.display(),
                    spec.display(),
                    out.display()
                ));
            }
        }
        planned.push(Planned { spec, cert, render });
    }
    let mut outputs: Vec<(&str, &Path)> = Vec::new();
    if let Some(j) = a.json.as_deref().filter(|j| *j != "-") {
        outputs.push(("--json", Path::new(j)));
    }
    if let Some(j) = &a.junit {
        outputs.push(("--junit", j));
    }
    for p in &planned {
        if let Some(c) = &p.cert {
            outputs.push(("--cert", c));
        }
        if let Some(r) = &p.render {
            outputs.push(("--render", r));
        }
    }
    super::check_outputs(&outputs)?;
    Ok(planned)
}

/// Several specs or a folder: each verified in turn (a spec that fails
/// does not stop the others), then the table, JSON Lines, annotations or
/// JUnit report, and the most severe exit code.
pub(super) fn run(a: &Args) -> VerifyExit {
    let planned = match plan(a) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return VerifyExit::BadInput;
        }
    };
    let json_stdout = a.json.as_deref() == Some("-");
    let mut outcomes: Vec<Outcome> = Vec::with_capacity(planned.len());
    let mut lines = String::new();
    for p in &planned {
        let mut o = verify_one(a, &p.spec, p.cert.as_deref(), p.render.as_deref());
        if let Some(d) = o.diag.take() {
            report_diag(d);
        }
        let line = o.doc.line(&o.path);
        if json_stdout {
            out(&line);
        } else if a.format == Format::Github {
            out(&annotations(&o, a.policy));
        }
        lines.push_str(&line);
        outcomes.push(o);
    }
    let mut code = most_severe(outcomes.iter().map(|o| o.code));
    if let Some(path) = a.json.as_deref().filter(|j| *j != "-")
        && let Err(e) = write_atomic(Path::new(path), lines.as_bytes())
    {
        eprintln!("error: cannot write {path}: {e}");
        code = VerifyExit::BadInput;
    }
    if a.format == Format::Junit || a.junit.is_some() {
        let xml = junit(&outcomes, a.policy);
        if a.format == Format::Junit {
            out(&xml);
        }
        if let Some(j) = &a.junit
            && let Err(e) = write_atomic(j, xml.as_bytes())
        {
            eprintln!("error: cannot write {}: {e}", j.display());
            code = VerifyExit::BadInput;
        }
    }
    if a.format == Format::Human && !json_stdout {
        out(&table(&outcomes, a.policy, code));
    }
    code
}

/// `at least K`, `none` (infeasible: no policy suffices) or `-`.
fn modes(o: &Outcome) -> String {
    match o.required_modes {
        Some(k) => k.to_string(),
        None if o.verdict == topocert::analysis::Verdict::Infeasible => "none".into(),
        None => "-".into(),
    }
}

/// The reasons' kinds, each once, in order.
fn kinds(o: &Outcome) -> String {
    let mut ks: Vec<&str> = Vec::new();
    for (k, _) in &o.reasons {
        if !ks.contains(&k.as_str()) {
            ks.push(k);
        }
    }
    if ks.is_empty() {
        return "-".into();
    }
    ks.join(",")
}

/// The summary table: one row per spec, then the counts and the exit code.
fn table(outcomes: &[Outcome], policy: Option<Policy>, code: VerifyExit) -> String {
    let head = ["spec", "verdict", "modes", "reason", "exit", "time"];
    let rows: Vec<[String; 6]> = outcomes
        .iter()
        .map(|o| {
            [
                o.path.display().to_string(),
                o.verdict.as_str().to_string(),
                modes(o),
                kinds(o),
                (o.code as u8).to_string(),
                format!("{:.1} ms", o.ms),
            ]
        })
        .collect();
    let mut width = head.map(str::len);
    for r in &rows {
        for (w, c) in width.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cells: &[String]| {
        let mut s = String::new();
        for (i, (c, w)) in cells.iter().zip(width).enumerate() {
            if i + 1 == cells.len() {
                s.push_str(c);
            } else {
                s.push_str(&format!("{c:<w$}  "));
            }
        }
        s.push('\n');
        s
    };
    let mut s = line(&head.map(String::from));
    for r in &rows {
        s.push_str(&line(r));
    }
    let count = |c: VerifyExit| outcomes.iter().filter(|o| o.code == c).count();
    let ruled = match policy {
        Some(p) => format!("ruled out by --policy {p}"),
        None => "ruled out".into(),
    };
    s.push_str(&format!(
        "{} spec{}: {} bad input or invalid-spec (2), {} {ruled} (1), {} inconclusive (3), {} verdict reached (0); exit {}\n",
        outcomes.len(),
        if outcomes.len() == 1 { "" } else { "s" },
        count(VerifyExit::BadInput),
        count(VerifyExit::RuledOut),
        count(VerifyExit::Inconclusive),
        count(VerifyExit::Verdict),
        code as u8
    ));
    s
}

/// GitHub's escaping of a workflow command's message (`escapeData` in
/// @actions/core): `%`, CR and LF.
fn escape_data(s: &str) -> String {
    s.replace('%', "%25")
        .replace('\r', "%0D")
        .replace('\n', "%0A")
}

/// GitHub's escaping of a workflow command's property (`escapeProperty`):
/// as a message, and `:` and `,` too.
fn escape_property(s: &str) -> String {
    escape_data(s).replace(':', "%3A").replace(',', "%2C")
}

/// One workflow command line: `::LEVEL file=F[,line=N],title=T::MESSAGE`.
fn command(level: &str, file: &Path, line: Option<usize>, title: &str, message: &str) -> String {
    let mut props = format!("file={}", escape_property(&file.display().to_string()));
    if let Some(n) = line {
        props.push_str(&format!(",line={n}"));
    }
    props.push_str(&format!(",title={}", escape_property(title)));
    format!("::{level} {props}::{}\n", escape_data(message))
}

/// The verdict and its reasons, one a line, for messages and system-out.
fn verdict_text(o: &Outcome) -> String {
    let name = o
        .name
        .clone()
        .unwrap_or_else(|| o.path.display().to_string());
    let mut s = format!("{name}: {}", o.verdict.as_str());
    match o.required_modes {
        Some(k) => s.push_str(&format!(" (policy modes needed: {k})")),
        None if o.verdict == topocert::analysis::Verdict::Infeasible => {
            s.push_str(" (no policy suffices)")
        }
        None => {}
    }
    for (k, d) in &o.reasons {
        s.push_str(&format!("\n  {k} - {d}"));
    }
    s
}

/// The GitHub Actions workflow commands for one spec: an `::error` at each
/// line of a spec error, an `::error` for `invalid-spec`, an output not
/// written or a ruled-out `--policy`, a `::warning` for inconclusive, and a
/// `::notice` with the verdict otherwise.
pub(super) fn annotations(o: &Outcome, policy: Option<Policy>) -> String {
    let f = &o.path;
    match o.stage {
        Stage::NotLoaded | Stage::InvalidSpec => o
            .located
            .iter()
            .map(|l| {
                let mut m = match &l.key {
                    Some(k) => format!("`{k}`: {}", l.message),
                    None => l.message.clone(),
                };
                if let Some(h) = &l.help {
                    m.push_str(&format!("\nhelp: {h}"));
                }
                command("error", f, l.line, "topocert: invalid-spec", &m)
            })
            .collect(),
        Stage::OutputFailed => command(
            "error",
            f,
            None,
            "topocert: output not written",
            o.error.as_deref().unwrap_or_default(),
        ),
        Stage::Verdict => match (o.code, policy) {
            (VerifyExit::RuledOut, Some(p)) => command(
                "error",
                f,
                None,
                &format!("topocert: --policy {p} ruled out"),
                &format!(
                    "{}\nthe verdict {} rules out --policy {p}",
                    verdict_text(o),
                    o.verdict.as_str()
                ),
            ),
            (VerifyExit::Inconclusive, _) => command(
                "warning",
                f,
                None,
                "topocert: inconclusive",
                &verdict_text(o),
            ),
            _ => command(
                "notice",
                f,
                None,
                &format!("topocert: {}", o.verdict.as_str()),
                &verdict_text(o),
            ),
        },
    }
}

/// Text for XML content and attribute values: the five entities escaped,
/// characters XML 1.0 cannot hold replaced by U+FFFD.
fn xml(s: &str) -> String {
    let mut r = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => r.push_str("&amp;"),
            '<' => r.push_str("&lt;"),
            '>' => r.push_str("&gt;"),
            '"' => r.push_str("&quot;"),
            '\'' => r.push_str("&apos;"),
            '\t' | '\n' | '\r' => r.push(c),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => r.push('\u{FFFD}'),
            c => r.push(c),
        }
    }
    r
}

/// The JUnit XML report: one testsuite, a testcase per spec (named by its
/// path), a `<failure>` for exit 2 (type `invalid-spec` or
/// `output-not-written`) and exit 1 (type `ruled-out`), `<skipped>` for
/// inconclusive (exit 3: not decided at this resolution, which the gate's
/// exit code still fails), and the verdict in `<system-out>`.
pub(super) fn junit(outcomes: &[Outcome], policy: Option<Policy>) -> String {
    let failures = outcomes
        .iter()
        .filter(|o| matches!(o.code, VerifyExit::BadInput | VerifyExit::RuledOut))
        .count();
    let skipped = outcomes
        .iter()
        .filter(|o| o.code == VerifyExit::Inconclusive)
        .count();
    let secs: f64 = outcomes.iter().map(|o| o.ms).sum::<f64>() / 1e3;
    let counts = format!(
        "tests=\"{}\" failures=\"{failures}\" errors=\"0\" skipped=\"{skipped}\" time=\"{secs:.3}\"",
        outcomes.len()
    );
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    s.push_str(&format!("<testsuites name=\"topocert verify\" {counts}>\n"));
    s.push_str(&format!(
        "  <testsuite name=\"topocert verify\" {counts}>\n"
    ));
    if let Some(p) = policy {
        s.push_str(&format!(
            "    <properties>\n      <property name=\"policy\" value=\"{}\"/>\n    </properties>\n",
            xml(&p.to_string())
        ));
    }
    for o in outcomes {
        let file = xml(&o.path.display().to_string());
        s.push_str(&format!(
            "    <testcase name=\"{file}\" classname=\"topocert.verify\" file=\"{file}\" time=\"{:.3}\">\n",
            o.ms / 1e3
        ));
        let verdict = verdict_text(o);
        match (o.stage, o.code) {
            (Stage::NotLoaded | Stage::InvalidSpec, _) => {
                let body: Vec<String> = o
                    .located
                    .iter()
                    .map(|l| {
                        let at = l.line.map(|n| format!(":{n}")).unwrap_or_default();
                        let key = l
                            .key
                            .as_ref()
                            .map(|k| format!(" `{k}`:"))
                            .unwrap_or_default();
                        format!("{}{at}:{key} {}", o.path.display(), l.message)
                    })
                    .collect();
                s.push_str(&format!(
                    "      <failure type=\"invalid-spec\" message=\"{}\">{}</failure>\n",
                    xml(&format!(
                        "invalid-spec: {} problem{}",
                        o.located.len(),
                        if o.located.len() == 1 { "" } else { "s" }
                    )),
                    xml(&body.join("\n"))
                ));
            }
            (Stage::OutputFailed, _) => {
                let e = o.error.as_deref().unwrap_or_default();
                s.push_str(&format!(
                    "      <failure type=\"output-not-written\" message=\"{}\">{}</failure>\n",
                    xml(e),
                    xml(e)
                ));
            }
            (Stage::Verdict, VerifyExit::RuledOut) => {
                let p = policy.map(|p| p.to_string()).unwrap_or_default();
                s.push_str(&format!(
                    "      <failure type=\"ruled-out\" message=\"{}\">{}</failure>\n",
                    xml(&format!("{} rules out --policy {p}", o.verdict.as_str())),
                    xml(&verdict)
                ));
            }
            (Stage::Verdict, VerifyExit::Inconclusive) => {
                s.push_str(&format!(
                    "      <skipped message=\"{}\"/>\n",
                    xml(&format!("inconclusive: {}", kinds(o)))
                ));
            }
            (Stage::Verdict, _) => {}
        }
        s.push_str(&format!(
            "      <system-out>{}</system-out>\n    </testcase>\n",
            xml(&verdict)
        ));
    }
    s.push_str("  </testsuite>\n</testsuites>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_most_severe_code_wins_in_the_documented_order() {
        use VerifyExit::*;
        let check = |codes: &[VerifyExit], expect: VerifyExit| {
            assert_eq!(most_severe(codes.iter().copied()), expect, "{codes:?}");
        };
        check(&[], Verdict);
        check(&[Verdict, Verdict], Verdict);
        check(&[Verdict, Inconclusive], Inconclusive);
        check(&[Inconclusive, RuledOut], RuledOut);
        check(&[RuledOut, Inconclusive, Verdict], RuledOut);
        check(&[RuledOut, BadInput], BadInput);
        check(&[BadInput, Inconclusive], BadInput);
        check(&[Verdict, RuledOut, Inconclusive, BadInput], BadInput);
    }

    #[test]
    fn github_escapes_data_and_properties() {
        assert_eq!(escape_data("50% a\r\nb: c, d"), "50%25 a%0D%0Ab: c, d");
        assert_eq!(
            escape_property("50% a\r\nb: c, d"),
            "50%25 a%0D%0Ab%3A c%2C d"
        );
        assert_eq!(
            command("error", Path::new("a,b:c.toml"), Some(3), "t: x", "m\n%"),
            "::error file=a%2Cb%3Ac.toml,line=3,title=t%3A x::m%0A%25\n"
        );
    }

    #[test]
    fn xml_text_is_escaped_and_control_characters_replaced() {
        assert_eq!(
            xml("a<b & \"c\" 'd'>\u{1}\n"),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;\u{FFFD}\n"
        );
    }
}
