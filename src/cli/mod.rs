//! Subcommands, one file each. The CLI owns stdout (results) and stderr
//! (diagnostics); exit codes follow DESIGN.md.

mod act;
mod check;
mod confirm;
mod render;
mod train;
mod verify;

use clap::{Parser, Subcommand};
use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "topocert",
    version,
    about = "Proves, before training, whether a continuous policy can solve a constrained control task",
    long_about = "topocert reads a constrained optimal-control spec (TOML), rasterizes its obstacle-free set \
soundly, decides whether the start set X_init and the goal set X_goal are contractible, and when Theorem 2 \
of the policy-bifurcation paper applies, certifies that every continuous policy must fail from some start.",
    after_help = "Examples:\n  topocert verify specs/ring.toml\n  topocert verify specs/ring.toml --json - --policy continuous\n  topocert verify specs/ring.toml --cert ring.cert.json && topocert check ring.cert.json\n  topocert render specs/ring.toml -o ring.svg\n  topocert train specs/bypass.toml --algo mupo\n  topocert act runs/bypass-mupo-s0 --spec specs/bypass.toml --start 0,0.02"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    Verify(verify::Args),
    Check(check::Args),
    Render(render::Args),
    Train(train::Args),
    Act(act::Args),
    Falsify(confirm::FalsifyArgs),
    Confirm(confirm::ConfirmArgs),
}

/// Exit codes of DESIGN.md.
pub const EXIT_OK: u8 = 0;
pub const EXIT_RULED_OUT: u8 = 1;
pub const EXIT_BAD_INPUT: u8 = 2;
pub const EXIT_INCONCLUSIVE: u8 = 3;

pub fn run() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() {
                EXIT_BAD_INPUT
            } else {
                EXIT_OK
            };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let code = match cli.cmd {
        Cmd::Verify(a) => verify::run(a),
        Cmd::Check(a) => check::run(a),
        Cmd::Render(a) => render::run(a),
        Cmd::Train(a) => train::run(a),
        Cmd::Act(a) => act::run(a),
        Cmd::Falsify(a) => confirm::run_falsify(a),
        Cmd::Confirm(a) => confirm::run_confirm(a),
    };
    ExitCode::from(code)
}

/// Writes to stdout; a closed pipe is not an error.
pub fn out(s: &str) {
    let mut o = std::io::stdout().lock();
    match o.write_all(s.as_bytes()).and_then(|_| o.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::exit(0),
        _ => {}
    }
}

/// Prints a diagnostic on stderr with miette's renderer (honours NO_COLOR).
pub fn report_diag(d: impl miette::Diagnostic + Send + Sync + 'static) {
    eprintln!("{:?}", miette::Report::new(d));
}

/// A temporary path beside `path` with the same extension.
fn temp_beside(path: &Path) -> std::path::PathBuf {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_default();
    dir.join(format!(".{name}.tmp{}.{ext}", std::process::id()))
}

/// Writes a file atomically: a temp file beside it, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temp_beside(path);
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}

/// Renders to a temp path beside `path`, then renames it into place.
pub fn render_atomic(
    p: &topocert::spec::Problem,
    a: &topocert::analysis::Analysis,
    path: &Path,
) -> Result<(), String> {
    let tmp = temp_beside(path);
    topocert::render::render(p, a, &tmp).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        e.to_string()
    })?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("cannot write {}: {e}", path.display())
    })
}
