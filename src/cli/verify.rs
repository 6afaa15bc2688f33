//! `topocert verify SPEC`

use super::{VerifyExit, out, render_atomic, report_diag, write_atomic};
use std::path::PathBuf;
use topocert::analysis::{self, Verdict};
use topocert::spec;

#[derive(clap::Args)]
#[command(
    about = "Verify a spec: contractibility of X_init and X_goal, verdict, certificate",
    after_help = "Examples:\n  topocert verify specs/ring.toml\n  topocert verify specs/ring.toml --policy continuous   # exit 1: ruled out\n  topocert verify specs/ring.toml --json - | jq .verdict\n  topocert verify specs/ring.toml --cert ring.cert.json --render ring.svg\n  topocert verify specs/park-any-heading.toml   # three axes (x, y, theta): heading degree\n  topocert verify specs/walker.toml --render walker.png   # (x, y, t): linking, 8 slices\n\nExit codes: 0 verdict reached (and --policy not ruled out), 1 --policy ruled out,\n2 bad input or invalid-spec, 3 inconclusive at this resolution."
)]
pub struct Args {
    /// The spec file (SPEC-FORMAT.md, version 1).
    spec: PathBuf,
    /// Write the JSON report to PATH, or to stdout with `-` (then no summary is printed).
    #[arg(long, value_name = "PATH|-")]
    json: Option<String>,
    /// Write the certificate to PATH (re-check it with `topocert check PATH`).
    #[arg(long, value_name = "PATH")]
    cert: Option<PathBuf>,
    /// Draw a picture (.svg or .png).
    #[arg(long, value_name = "PATH")]
    render: Option<PathBuf>,
    /// Ask whether a policy class is ruled out: `continuous` or `mixture:K`.
    #[arg(long, value_name = "continuous|mixture:K", value_parser = parse_policy)]
    policy: Option<Policy>,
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
}

#[derive(Clone, Copy, Debug)]
pub enum Policy {
    Continuous,
    Mixture(u32),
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

fn spec_error_json(path: &std::path::Path, e: &spec::SpecError) -> String {
    let reasons: Vec<serde_json::Value> = if e.problems().is_empty() {
        vec![serde_json::json!({"kind": "spec-error", "detail": e.to_string()})]
    } else {
        e.problems()
            .iter()
            .map(|p| serde_json::json!({"kind": "spec-error", "detail": p.to_string(), "line": p.line, "key": p.key}))
            .collect()
    };
    let v = serde_json::json!({
        "version": 1,
        "spec": path.display().to_string(),
        "verdict": "invalid-spec",
        "reasons": reasons,
        "topology": null, "init": null, "goal": null, "classes": [], "critical_states": [],
        "required_modes": null, "certificate": null, "timings_ms": {}
    });
    format!("{}\n", serde_json::to_string_pretty(&v).unwrap_or_default())
}

pub fn run(a: Args) -> VerifyExit {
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
    if let Err(e) = super::check_outputs(&outputs).and_then(|_| {
        a.render
            .as_ref()
            .map_or(Ok(()), |r| super::check_picture("--render", r))
    }) {
        eprintln!("error: {e}");
        return VerifyExit::BadInput;
    }
    let opts = a.budgets.load_options(a.cell);
    let problem = match spec::load_any(&a.spec, &opts) {
        Ok(spec::AnyProblem::Plane(p)) => *p,
        Ok(spec::AnyProblem::Space(p3)) => return run3(&a, &p3),
        Err(e) => {
            if json_stdout(&a) {
                out(&spec_error_json(&a.spec, &e));
            }
            report_diag(e);
            return VerifyExit::BadInput;
        }
    };
    if let Some(t) = &problem.train {
        for k in &t.unknown {
            eprintln!(
                "warning: {}: [train] key `{k}` is not used by this version",
                a.spec.display()
            );
        }
    }
    let opts = analysis::Options {
        max_classes: a.max_classes,
        coarse_starts: a.starts.max(2),
        ..Default::default()
    };
    let mut analysis = analysis::verify_with(&problem, &opts);
    let verdict = analysis.report.verdict;

    if verdict == Verdict::InvalidSpec {
        let located: Vec<(&str, String)> = analysis
            .outside
            .iter()
            .map(|(set, why)| (set.as_str(), why.clone()))
            .collect();
        report_diag(problem.set_error(&located));
        if json_stdout(&a) {
            out(&to_json(&analysis.report));
        }
        return VerifyExit::BadInput;
    }

    if let Some(cert_path) = &a.cert {
        analysis.certificate.spec.path = topocert::certificate::spec_path_for(&a.spec, cert_path);
        if let Err(e) = write_cert(cert_path, &analysis.certificate) {
            eprintln!("error: {e}");
            return VerifyExit::BadInput;
        }
        analysis.report.certificate = Some(cert_path.display().to_string());
    }
    if let Some(pic) = &a.render
        && let Err(e) = render_atomic(&problem, &analysis, pic)
    {
        eprintln!("error: {e}");
        return VerifyExit::BadInput;
    }
    finish_outputs(
        &a,
        verdict,
        analysis.report.required_modes,
        &to_json(&analysis.report),
        &analysis.report.human(&problem),
    )
}

fn to_json(r: &analysis::Report) -> String {
    match serde_json::to_string_pretty(r) {
        Ok(s) => s + "\n",
        Err(e) => format!("{{\"error\": \"cannot serialize report: {e}\"}}\n"),
    }
}

/// `verify` of a three-axis spec: the same outputs and exit codes.
fn run3(a: &Args, p: &spec::Problem3) -> VerifyExit {
    for w in &p.warnings {
        eprintln!("warning: {}: {w}", a.spec.display());
    }
    let mut analysis = analysis::space3::verify3(p);
    let verdict = analysis.report.verdict;
    let to_json3 = |r: &analysis::space3::Report3| match serde_json::to_string_pretty(r) {
        Ok(s) => s + "\n",
        Err(e) => format!("{{\"error\": \"cannot serialize report: {e}\"}}\n"),
    };
    if verdict == Verdict::InvalidSpec {
        let located: Vec<(&str, String)> = analysis
            .outside
            .iter()
            .map(|(set, why)| (set.as_str(), format!("X_{set} is not inside X_cstr: {why}")))
            .collect();
        report_diag(p.set_error(&located));
        if json_stdout(a) {
            out(&to_json3(&analysis.report));
        }
        return VerifyExit::BadInput;
    }
    if let Some(cert_path) = &a.cert {
        analysis.certificate.spec.path = topocert::certificate::spec_path_for(&a.spec, cert_path);
        if let Err(e) = write_cert(cert_path, &analysis.certificate) {
            eprintln!("error: {e}");
            return VerifyExit::BadInput;
        }
        analysis.report.certificate = Some(cert_path.display().to_string());
    }
    if let Some(pic) = &a.render
        && let Err(e) = super::render3_atomic(p, &analysis, pic)
    {
        eprintln!("error: {e}");
        return VerifyExit::BadInput;
    }
    finish_outputs(
        a,
        verdict,
        analysis.report.required_modes,
        &to_json3(&analysis.report),
        &analysis.report.human(),
    )
}

/// Writes a certificate (plane or three-axis) as pretty JSON, atomically.
fn write_cert(path: &std::path::Path, cert: &impl serde::Serialize) -> Result<(), String> {
    let text = serde_json::to_string_pretty(cert)
        .map_err(|e| format!("cannot serialize the certificate: {e}"))?
        + "\n";
    write_atomic(path, text.as_bytes()).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// The report to --json (or stdout) and the summary, then the exit code
/// for the verdict and --policy: shared by both kinds of spec.
fn finish_outputs(
    a: &Args,
    verdict: Verdict,
    required_modes: Option<u32>,
    json: &str,
    human: &str,
) -> VerifyExit {
    match a.json.as_deref() {
        Some("-") => out(json),
        Some(path) => {
            if let Err(e) = write_atomic(std::path::Path::new(path), json.as_bytes()) {
                eprintln!("error: cannot write {path}: {e}");
                return VerifyExit::BadInput;
            }
            out(human);
        }
        None => out(human),
    }
    if verdict == Verdict::Inconclusive {
        return VerifyExit::Inconclusive;
    }
    match a.policy {
        Some(pol) if ruled_out(pol, verdict, required_modes) => {
            if !json_stdout(a) {
                eprintln!(
                    "policy {pol:?} is ruled out by the verdict {}",
                    verdict.as_str()
                );
            }
            VerifyExit::RuledOut
        }
        _ => VerifyExit::Verdict,
    }
}
