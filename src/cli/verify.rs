//! `topocert verify SPEC...`: one spec file as always, or a CI gate over
//! several specs and folders ([`super::gate`]: the summary table, JSON
//! Lines, GitHub annotations, JUnit). Both verify each spec with
//! [`verify_one`].

use super::{VerifyExit, out, render_atomic, report_diag, write_atomic};
use std::path::{Path, PathBuf};
use topocert::analysis::{self, Verdict};
use topocert::spec;

#[derive(clap::Args)]
#[command(
    about = "Verify specs: contractibility of X_init and X_goal, verdict, certificate; a CI gate over several",
    after_help = "Examples:\n  topocert verify specs/ring.toml\n  topocert verify specs/ring.toml --policy continuous   # exit 1: ruled out\n  topocert verify specs/ring.toml --json - | jq .verdict\n  topocert verify specs/ring.toml --cert ring.cert.json --render ring.svg\n  topocert verify specs/park-any-heading.toml   # three axes (x, y, theta): heading degree\n  topocert verify specs/walker.toml --render walker.png   # (x, y, t): linking, 8 slices\n\nAs a CI gate (several specs, or a folder: every *.toml in it by name, not its subfolders):\n  topocert verify specs/ --policy continuous                      # one summary table\n  topocert verify specs/ --json - | jq -c '[.spec, .verdict]'     # JSON Lines, one report a line\n  topocert verify a.toml b.toml --cert certs/ --render pics/ --render-format png\n  topocert verify specs/ --policy continuous --format github --junit topocert.xml\n  topocert verify specs/ --format junit > topocert.xml\n\nExit codes: 0 verdict reached (and --policy not ruled out), 1 --policy ruled out,\n2 bad input or invalid-spec, 3 inconclusive at this resolution.\nWith several specs, the most severe of theirs: 2 > 1 > 3 > 0 (a spec that does not\nload counts as 2 and the others are still verified).\n\nWith several specs or a folder, --cert DIR and --render DIR name existing folders\n(DIR/<spec-stem>.cert.json, DIR/<spec-stem>.svg or .png by --render-format) and\n--json writes JSON Lines. --format github prints workflow commands (::error for a\nspec error at its line, invalid-spec or a ruled-out --policy; ::warning for\ninconclusive; ::notice otherwise); --format junit prints a JUnit XML report (a\ntestcase per spec: <failure> for exit 1 and 2, <skipped> for inconclusive);\n--junit FILE writes that report to FILE whatever --format prints."
)]
pub struct Args {
    /// Spec files (SPEC-FORMAT.md, version 1) or folders of them (every *.toml in a folder, by name; subfolders are not read).
    #[arg(required = true, value_name = "SPEC|DIR")]
    pub(super) specs: Vec<PathBuf>,
    /// Write the JSON report to PATH, or to stdout with `-` (then no summary is printed). With several specs: JSON Lines, one compact report a line.
    #[arg(long, value_name = "PATH|-")]
    pub(super) json: Option<String>,
    /// Write the certificate to PATH (re-check it with `topocert check PATH`). With several specs: an existing folder, one <spec-stem>.cert.json each.
    #[arg(long, value_name = "PATH|DIR")]
    pub(super) cert: Option<PathBuf>,
    /// Draw a picture (.svg or .png). With several specs: an existing folder, one <spec-stem>.svg (or .png, --render-format) each.
    #[arg(long, value_name = "PATH|DIR")]
    pub(super) render: Option<PathBuf>,
    /// The picture format in a --render folder (several specs or a folder): svg (default) or png.
    #[arg(long, value_name = "svg|png", value_enum, requires = "render")]
    pub(super) render_format: Option<PictureFormat>,
    /// What stdout shows: `human` (the summary; a table with several specs), `github` (GitHub Actions workflow commands) or `junit` (a JUnit XML report).
    #[arg(long, value_name = "human|github|junit", value_enum, default_value_t = Format::Human)]
    pub(super) format: Format,
    /// Write the JUnit XML report to FILE as well (atomically), whatever --format shows.
    #[arg(long, value_name = "FILE")]
    pub(super) junit: Option<PathBuf>,
    /// Ask whether a policy class is ruled out: `continuous` or `mixture:K`.
    #[arg(long, value_name = "continuous|mixture:K", value_parser = parse_policy)]
    pub(super) policy: Option<Policy>,
    /// Grid cell edge length (overrides space.cell).
    #[arg(long, value_name = "H")]
    cell: Option<f64>,
    #[command(flatten)]
    budgets: super::Budgets,
    /// With [dynamics]: beyond this many homotopy classes (start-to-goal paths of the interval graph, or wall classes) the verdict is inconclusive (at most 65,536).
    #[arg(long, value_name = "N", default_value_t = 64, value_parser = super::count_in::<1, 65_536>)]
    max_classes: usize,
    /// With [dynamics]: starts in the coarse sweep along X_init, 2 to 10,000 (bisection refines).
    #[arg(long, value_name = "N", default_value_t = 21, value_parser = super::count_in::<2, 10_000>)]
    starts: usize,
    /// Threads for the convex programs and the grid, 1 to 256 [default: one per core]. The
    /// report is the same for every count.
    #[arg(long, value_name = "N", value_parser = super::count_in::<1, { super::MAX_THREADS }>)]
    threads: Option<usize>,
}

/// What `verify` prints on stdout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Human,
    Github,
    Junit,
}

/// The picture type of a `--render` folder.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PictureFormat {
    Svg,
    Png,
}

impl PictureFormat {
    pub(super) fn ext(self) -> &'static str {
        match self {
            PictureFormat::Svg => "svg",
            PictureFormat::Png => "png",
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub enum Policy {
    Continuous,
    Mixture(u32),
}

/// The flag's own spelling: `continuous` or `mixture:K`.
impl std::fmt::Display for Policy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Policy::Continuous => f.write_str("continuous"),
            Policy::Mixture(k) => write!(f, "mixture:{k}"),
        }
    }
}

fn parse_policy(s: &str) -> Result<Policy, String> {
    if s == "continuous" {
        return Ok(Policy::Continuous);
    }
    if let Some(k) = s.strip_prefix("mixture:") {
        return match k.parse::<u32>() {
            Ok(k) if k >= 1 => Ok(Policy::Mixture(k)),
            _ => Err(format!("mixture:K needs an integer K >= 1, got {k:?}")),
        };
    }
    Err(format!("expected `continuous` or `mixture:K`, got {s:?}"))
}

/// Is the policy class ruled out by this verdict?
pub fn ruled_out(policy: Policy, verdict: Verdict, required_modes: Option<u32>) -> bool {
    match verdict {
        Verdict::Infeasible => true,
        Verdict::ContinuousInfeasible => match policy {
            Policy::Continuous => true,
            Policy::Mixture(k) => required_modes.is_some_and(|m| k < m),
        },
        _ => match policy {
            Policy::Continuous => false,
            Policy::Mixture(k) => required_modes.is_some_and(|m| k < m),
        },
    }
}

fn json_stdout(a: &Args) -> bool {
    a.json.as_deref() == Some("-")
}

/// How far the work on one spec got.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Stage {
    /// The spec did not load (its error is in `Outcome::diag`).
    NotLoaded,
    /// The verdict is `invalid-spec` (located in `Outcome::diag`).
    InvalidSpec,
    /// A verdict, but its certificate or picture could not be written.
    OutputFailed,
    /// A verdict, its outputs written.
    Verdict,
}

/// The JSON report of one spec, of whichever kind.
#[derive(serde::Serialize)]
#[serde(untagged)]
pub(super) enum Doc {
    Plane(Box<analysis::Report>),
    Space(Box<analysis::space3::Report3>),
    SpecError(Box<analysis::SpecErrorReport>),
}

impl Doc {
    /// The one pretty document that `verify SPEC --json` writes, newline-terminated.
    pub(super) fn text(&self) -> String {
        match serde_json::to_string_pretty(self) {
            Ok(s) => s + "\n",
            Err(e) => format!("{{\"error\": \"cannot serialize report: {e}\"}}\n"),
        }
    }

    /// A JSON Lines line: `file` (the spec file as given), then the report's
    /// own fields, compact and newline-terminated.
    pub(super) fn line(&self, file: &Path) -> String {
        #[derive(serde::Serialize)]
        struct Line<'a> {
            file: String,
            #[serde(flatten)]
            report: &'a Doc,
        }
        let line = Line {
            file: file.display().to_string(),
            report: self,
        };
        match serde_json::to_string(&line) {
            Ok(s) => s + "\n",
            Err(e) => format!("{{\"error\": \"cannot serialize report: {e}\"}}\n"),
        }
    }
}

/// A spec problem where an annotation can point at it.
pub(super) struct Located {
    pub line: Option<usize>,
    /// The key, for a problem of a spec's contents.
    pub key: Option<String>,
    pub message: String,
    pub help: Option<String>,
}

impl Located {
    /// Every problem of a spec error, or the error itself when it has none
    /// (unreadable; not UTF-8, at its line).
    fn of(e: &spec::SpecError) -> Vec<Located> {
        if e.problems().is_empty() {
            let line = match e {
                spec::SpecError::NotUtf8 { line, .. } => Some(*line),
                _ => None,
            };
            return vec![Located {
                line,
                key: None,
                message: e.to_string(),
                help: None,
            }];
        }
        e.problems()
            .iter()
            .map(|p| Located {
                line: Some(p.line),
                key: Some(p.key.clone()),
                message: p.message.clone(),
                help: p.help.clone(),
            })
            .collect()
    }
}

/// What verifying one spec gave: enough for every output format.
pub(super) struct Outcome {
    /// The spec file as given.
    pub path: PathBuf,
    pub stage: Stage,
    /// Its exit code alone (from `stage`, and the verdict with `--policy`).
    pub code: VerifyExit,
    /// `invalid-spec` for a spec that did not load.
    pub verdict: Verdict,
    /// The spec's `name`, once loaded.
    pub name: Option<String>,
    pub required_modes: Option<u32>,
    /// (kind, detail) of each reason; `spec-error` for each problem of a spec that did not load.
    pub reasons: Vec<(String, String)>,
    /// The problems of a spec that did not load or is `invalid-spec`.
    pub located: Vec<Located>,
    /// Their diagnostic, for the caller to print (so single-spec output keeps its order).
    pub diag: Option<spec::SpecError>,
    /// Why an output was not written (already printed).
    pub error: Option<String>,
    pub doc: Doc,
    /// The human summary, with a verdict.
    pub human: Option<String>,
    /// Wall time of loading, verifying and writing this spec's outputs.
    pub ms: f64,
}

/// Loads and verifies one spec, writes its certificate and picture where
/// asked, and says what happened; warnings and output errors go to stderr
/// at once, the spec's own error is left in `diag` for the caller.
pub(super) fn verify_one(
    a: &Args,
    path: &Path,
    cert: Option<&Path>,
    render: Option<&Path>,
) -> Outcome {
    let t0 = std::time::Instant::now();
    let opts = a.budgets.load_options(a.cell);
    let (doc, diag, error, human) = match spec::load_any(path, &opts) {
        Ok(spec::AnyProblem::Plane(p)) => verify_plane(a, path, &p, cert, render),
        Ok(spec::AnyProblem::Space(p3)) => verify_space(path, &p3, cert, render),
        Err(e) => (
            Doc::SpecError(Box::new(analysis::SpecErrorReport::of(path, &e))),
            Some(e),
            None,
            None,
        ),
    };
    let (stage, verdict, name, required_modes, reasons) = match &doc {
        Doc::Plane(r) => (
            Stage::Verdict,
            r.verdict,
            Some(&r.spec),
            r.required_modes,
            &r.reasons,
        ),
        Doc::Space(r) => (
            Stage::Verdict,
            r.verdict,
            Some(&r.spec),
            r.required_modes,
            &r.reasons,
        ),
        Doc::SpecError(_) => (
            Stage::NotLoaded,
            Verdict::InvalidSpec,
            None,
            None,
            &Vec::new(),
        ),
    };
    let stage = match stage {
        Stage::Verdict if verdict == Verdict::InvalidSpec => Stage::InvalidSpec,
        Stage::Verdict if error.is_some() => Stage::OutputFailed,
        s => s,
    };
    if let Some(e) = &error {
        eprintln!("error: {e}");
    }
    let reasons = match &diag {
        Some(e) if stage == Stage::NotLoaded => Located::of(e)
            .into_iter()
            .map(|l| ("spec-error".to_string(), l.message))
            .collect(),
        _ => reasons
            .iter()
            .map(|r| (r.kind.to_string(), r.detail.clone()))
            .collect(),
    };
    Outcome {
        path: path.to_path_buf(),
        stage,
        code: match stage {
            Stage::Verdict => exit_for(a.policy, verdict, required_modes),
            _ => VerifyExit::BadInput,
        },
        verdict,
        name: name.cloned(),
        required_modes,
        reasons,
        located: diag.as_ref().map(Located::of).unwrap_or_default(),
        diag,
        error,
        human,
        ms: t0.elapsed().as_secs_f64() * 1e3,
        doc,
    }
}

/// The exit code of a verdict reached: 3 inconclusive, 1 `--policy` ruled out, else 0.
fn exit_for(policy: Option<Policy>, verdict: Verdict, required_modes: Option<u32>) -> VerifyExit {
    if verdict == Verdict::Inconclusive {
        return VerifyExit::Inconclusive;
    }
    match policy {
        Some(pol) if ruled_out(pol, verdict, required_modes) => VerifyExit::RuledOut,
        _ => VerifyExit::Verdict,
    }
}

/// A spec's report, the located error of an `invalid-spec` verdict, why an
/// output was not written, and the human summary when all went well.
type Verified = (Doc, Option<spec::SpecError>, Option<String>, Option<String>);

fn verify_plane(
    a: &Args,
    path: &Path,
    problem: &spec::Problem,
    cert: Option<&Path>,
    render: Option<&Path>,
) -> Verified {
    if let Some(t) = &problem.train {
        for k in &t.unknown {
            eprintln!(
                "warning: {}: [train] key `{k}` is not used by this version",
                path.display()
            );
        }
    }
    let opts = analysis::Options {
        max_classes: a.max_classes,
        coarse_starts: a.starts.max(2),
        ..Default::default()
    };
    let mut analysis = analysis::verify_with(problem, &opts);
    if analysis.report.verdict == Verdict::InvalidSpec {
        let diag = problem.set_error(&analysis.outside);
        return (
            Doc::Plane(Box::new(analysis.report)),
            Some(diag),
            None,
            None,
        );
    }
    let mut written = || -> Result<(), String> {
        if let Some(cert_path) = cert {
            analysis.certificate.spec.path = topocert::certificate::spec_path_for(path, cert_path);
            write_cert(cert_path, &analysis.certificate)?;
            analysis.report.certificate = Some(cert_path.display().to_string());
        }
        render.map_or(Ok(()), |pic| render_atomic(problem, &analysis, pic))
    };
    let error = written().err();
    let human = error.is_none().then(|| analysis.report.human(problem));
    (Doc::Plane(Box::new(analysis.report)), None, error, human)
}

/// `verify` of a three-axis spec: the same outputs and exit codes.
fn verify_space(
    path: &Path,
    p: &spec::Problem3,
    cert: Option<&Path>,
    render: Option<&Path>,
) -> Verified {
    for w in &p.warnings {
        eprintln!("warning: {}: {w}", path.display());
    }
    let mut analysis = analysis::space3::verify3(p);
    if analysis.report.verdict == Verdict::InvalidSpec {
        let diag = p.set_error(&analysis.outside);
        return (
            Doc::Space(Box::new(analysis.report)),
            Some(diag),
            None,
            None,
        );
    }
    let mut written = || -> Result<(), String> {
        if let Some(cert_path) = cert {
            analysis.certificate.spec.path = topocert::certificate::spec_path_for(path, cert_path);
            write_cert(cert_path, &analysis.certificate)?;
            analysis.report.certificate = Some(cert_path.display().to_string());
        }
        render.map_or(Ok(()), |pic| super::render3_atomic(p, &analysis, pic))
    };
    let error = written().err();
    let human = error.is_none().then(|| analysis.report.human());
    (Doc::Space(Box::new(analysis.report)), None, error, human)
}

/// Writes a certificate (plane or three-axis) as pretty JSON, atomically.
fn write_cert(path: &std::path::Path, cert: &impl serde::Serialize) -> Result<(), String> {
    let text = serde_json::to_string_pretty(cert)
        .map_err(|e| format!("cannot serialize the certificate: {e}"))?
        + "\n";
    write_atomic(path, text.as_bytes()).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

pub fn run(a: Args) -> VerifyExit {
    if let Some(n) = a.threads {
        super::train::set_threads(n);
    }
    if json_stdout(&a) && a.format != Format::Human {
        eprintln!(
            "error: --json - and --format {} both write to stdout; give --json a file",
            match a.format {
                Format::Github => "github",
                _ => "junit",
            }
        );
        return VerifyExit::BadInput;
    }
    match a.specs.as_slice() {
        [one] if !one.is_dir() => run_single(&a, one),
        _ => super::gate::run(&a),
    }
}

/// One spec file: the outputs name files, and stdout shows its summary
/// (or its annotations or JUnit report with `--format`).
fn run_single(a: &Args, path: &Path) -> VerifyExit {
    let mut outputs: Vec<(&str, &std::path::Path)> = Vec::new();
    if let Some(j) = a.json.as_deref().filter(|j| *j != "-") {
        outputs.push(("--json", std::path::Path::new(j)));
    }
    if let Some(c) = &a.cert {
        outputs.push(("--cert", c));
    }
    if let Some(r) = &a.render {
        outputs.push(("--render", r));
    }
    if let Some(j) = &a.junit {
        outputs.push(("--junit", j));
    }
    let checked = super::check_outputs(&outputs).and_then(|_| {
        if a.render_format.is_some() {
            return Err("--render-format picks the pictures' type in a --render folder (several specs or a folder); with one spec file the extension of --render PATH does".into());
        }
        a.render
            .as_ref()
            .map_or(Ok(()), |r| super::check_picture("--render", r))
    });
    if let Err(e) = checked {
        eprintln!("error: {e}");
        return VerifyExit::BadInput;
    }
    let mut o = verify_one(a, path, a.cert.as_deref(), a.render.as_deref());
    let mut code = o.code;
    match o.stage {
        Stage::NotLoaded => {
            if json_stdout(a) {
                out(&o.doc.text());
            }
        }
        Stage::InvalidSpec => {}
        Stage::OutputFailed => {}
        Stage::Verdict => {
            if let Some(path) = a.json.as_deref().filter(|j| *j != "-")
                && let Err(e) = write_atomic(Path::new(path), o.doc.text().as_bytes())
            {
                eprintln!("error: cannot write {path}: {e}");
                code = VerifyExit::BadInput;
            }
        }
    }
    if let Some(d) = o.diag.take() {
        report_diag(d);
    }
    match a.format {
        Format::Human => match (o.stage, json_stdout(a)) {
            (Stage::InvalidSpec | Stage::Verdict, true) => out(&o.doc.text()),
            (Stage::Verdict, false) if code != VerifyExit::BadInput => {
                out(o.human.as_deref().unwrap_or_default())
            }
            _ => {}
        },
        Format::Github => out(&super::gate::annotations(&o, a.policy)),
        Format::Junit => out(&super::gate::junit(std::slice::from_ref(&o), a.policy)),
    }
    if let Some(j) = &a.junit
        && let Err(e) = write_atomic(
            j,
            super::gate::junit(std::slice::from_ref(&o), a.policy).as_bytes(),
        )
    {
        eprintln!("error: cannot write {}: {e}", j.display());
        code = VerifyExit::BadInput;
    }
    if code == VerifyExit::RuledOut
        && !json_stdout(a)
        && let Some(pol) = a.policy
    {
        eprintln!(
            "policy {pol:?} is ruled out by the verdict {}",
            o.verdict.as_str()
        );
    }
    code
}
