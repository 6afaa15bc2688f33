//! `topocert check CERT [--json PATH|-]`

use super::{CheckExit, out, write_atomic};
use std::path::PathBuf;
use topocert::certificate::{CheckReport, check_report};

#[derive(clap::Args)]
#[command(
    about = "Re-verify a certificate from its spec with exact geometry (no grid)",
    after_help = "Examples:\n  topocert verify specs/ring.toml --cert ring.cert.json\n  topocert check ring.cert.json\n  topocert check ring.cert.json --json - | jq .verdict_verified\n  for c in proofs/certs/*.cert.json; do topocert check \"$c\"; done\n\nA valid certificate of a proved verdict (continuous-infeasible, infeasible,\ninvalid-spec) proves it. For a report verdict (no-obstruction,\ncontinuous-suboptimal, inconclusive) only its claims are re-verified: the\nverdict itself is not a proof, and --json says verdict_verified: false.\n\nExit codes: 0 valid, 1 invalid (names the claim that failed), 2 unreadable."
)]
pub struct Args {
    /// The certificate file.
    cert: PathBuf,
    /// Also write what was checked as JSON (each claim's outcome,
    /// `verdict_verified`) to PATH, or `-` for stdout (then only JSON there).
    #[arg(long, value_name = "PATH|-")]
    json: Option<String>,
}

pub fn run(a: Args) -> CheckExit {
    if let Some(j) = a.json.as_deref().filter(|j| *j != "-")
        && let Err(e) = super::check_outputs(&[("--json", std::path::Path::new(j))])
    {
        eprintln!("error: {e}");
        return CheckExit::Unreadable;
    }
    let r = match check_report(&a.cert) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return CheckExit::Unreadable;
        }
    };
    let human = summary(&r);
    match a.json.as_deref() {
        Some("-") => out(&to_json(&r)),
        Some(path) => {
            if let Err(e) = write_atomic(std::path::Path::new(path), to_json(&r).as_bytes()) {
                eprintln!("error: cannot write {path}: {e}");
                return CheckExit::Unreadable;
            }
            out(&human);
        }
        None => out(&human),
    }
    if r.valid {
        CheckExit::Valid
    } else {
        CheckExit::Invalid
    }
}

fn to_json(r: &CheckReport) -> String {
    // the report holds strings, counts and booleans only
    format!(
        "{}\n",
        serde_json::to_string_pretty(r).unwrap_or_else(|_| "{}".into())
    )
}

/// The human line: valid or not, and whether the verdict is proved.
fn summary(r: &CheckReport) -> String {
    let verdict = r.verdict.as_deref().unwrap_or("?");
    match &r.failure {
        None if r.verdict_verified => format!(
            "{}: valid ({} claims re-verified); the verdict {verdict} is proved\n",
            r.certificate,
            r.claims.len()
        ),
        None => format!(
            "{}: valid ({} claims re-verified); the verdict {verdict} is a report, NOT verified: no claim proves it\n",
            r.certificate,
            r.claims.len()
        ),
        Some(f) => format!(
            "{}: INVALID: claim `{}` fails: {}\n",
            r.certificate, f.claim, f.why
        ),
    }
}
