//! `topocert check CERT`

use super::{CheckExit, out};
use std::path::PathBuf;
use topocert::certificate::{CheckOutcome, check_file};

#[derive(clap::Args)]
#[command(
    about = "Re-verify a certificate from its spec with exact geometry (no grid)",
    after_help = "Examples:\n  topocert verify specs/ring.toml --cert ring.cert.json\n  topocert check ring.cert.json\n  for c in proofs/certs/*.cert.json; do topocert check \"$c\"; done\n\nExit codes: 0 valid, 1 invalid (names the claim that failed), 2 unreadable."
)]
pub struct Args {
    /// The certificate file.
    cert: PathBuf,
}

pub fn run(a: Args) -> CheckExit {
    match check_file(&a.cert) {
        Ok(CheckOutcome::Valid { claims }) => {
            out(&format!(
                "{}: valid ({claims} claims re-verified)\n",
                a.cert.display()
            ));
            CheckExit::Valid
        }
        Ok(CheckOutcome::Invalid { claim, why }) => {
            out(&format!(
                "{}: INVALID: claim `{claim}` fails: {why}\n",
                a.cert.display()
            ));
            CheckExit::Invalid
        }
        Err(e) => {
            eprintln!("error: {e}");
            CheckExit::Unreadable
        }
    }
}
