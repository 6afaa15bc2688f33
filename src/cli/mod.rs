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
use std::path::{Path, PathBuf};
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

/// A count flag within `[LO, HI]`: a clear usage error (exit 2) instead of
/// an allocation failure or a hang on absurd values.
pub fn count_in<const LO: u64, const HI: u64>(s: &str) -> Result<usize, String> {
    let n: u64 = s
        .trim()
        .parse()
        .map_err(|_| format!("expected a whole number from {LO} to {HI}, got {s:?}"))?;
    if !(LO..=HI).contains(&n) {
        return Err(format!("{n} is outside {LO}..={HI}"));
    }
    usize::try_from(n).map_err(|_| format!("{n} does not fit this machine"))
}

/// [`count_in`] for budgets kept as u64.
pub fn budget_in<const LO: u64, const HI: u64>(s: &str) -> Result<u64, String> {
    count_in::<LO, HI>(s).map(|n| n as u64)
}

/// The most threads a subcommand starts.
pub const MAX_THREADS: u64 = 256;

/// The spec budgets of `verify` and `render`, checked before any work.
#[derive(clap::Args, Debug, Clone)]
pub struct Budgets {
    /// Refuse grids with more cells than this (at most 2^31).
    #[arg(long, value_name = "N", default_value_t = topocert::spec::DEFAULT_CELL_BUDGET,
          value_parser = budget_in::<1, { topocert::spec::MAX_CELL_BUDGET }>)]
    pub max_cells: u64,
    /// Refuse specs whose shapes have more vertices than this in all (at most 1,000,000).
    #[arg(long, value_name = "N", default_value_t = topocert::spec::DEFAULT_VERTEX_BUDGET,
          value_parser = budget_in::<1, { topocert::spec::MAX_VERTEX_BUDGET }>)]
    pub max_vertices: u64,
    /// Refuse a horizon of more time steps (horizon / dt) than this (at most 100,000).
    #[arg(long, value_name = "N", default_value_t = topocert::spec::DEFAULT_STEP_BUDGET,
          value_parser = budget_in::<1, { topocert::spec::MAX_STEP_BUDGET }>)]
    pub max_steps: u64,
}

impl Budgets {
    pub fn load_options(&self, cell: Option<f64>) -> topocert::spec::LoadOptions {
        topocert::spec::LoadOptions {
            cell,
            cell_budget: self.max_cells,
            vertex_budget: self.max_vertices,
            step_budget: self.max_steps,
        }
    }
}

/// A subcommand family's exit statuses (DESIGN.md), one enum each, so a
/// subcommand can only return what its `--help` lists.
macro_rules! exit_status {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $v:ident = $n:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum $name {
            $($(#[$vm])* $v = $n),+
        }
        impl From<$name> for ExitCode {
            fn from(e: $name) -> ExitCode {
                ExitCode::from(e as u8)
            }
        }
    };
}

exit_status!(
    /// `verify`.
    VerifyExit {
        /// A verdict (and `--policy` not ruled out).
        Verdict = 0,
        /// `--policy` is ruled out.
        RuledOut = 1,
        /// Bad input or `invalid-spec`.
        BadInput = 2,
        /// Inconclusive at this resolution.
        Inconclusive = 3,
    }
);
exit_status!(
    /// `check`.
    CheckExit {
        Valid = 0,
        /// A claim or the verdict does not check (named).
        Invalid = 1,
        /// The certificate or its spec cannot be read.
        Unreadable = 2,
    }
);
exit_status!(
    /// `render`.
    RenderExit { Written = 0, BadInput = 2 }
);
exit_status!(
    /// `train`.
    TrainExit {
        Trained = 0,
        /// Refused by the verifier's gate.
        Refused = 1,
        BadInput = 2,
        /// A loss became non-finite.
        Diverged = 3,
    }
);
exit_status!(
    /// `act`.
    ActExit {
        /// Safe and at the goal.
        Safe = 0,
        /// Violated a constraint or missed the goal.
        Failed = 1,
        BadInput = 2,
    }
);
exit_status!(
    /// `falsify`.
    FalsifyExit {
        /// A failing start was found.
        Found = 0,
        NoneFound = 1,
        BadInput = 2,
    }
);
exit_status!(
    /// `confirm`.
    ConfirmExit { Confirmed = 0, NotConfirmed = 1, BadInput = 2 }
);

pub fn run() -> ExitCode {
    install_signal_cleanup();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    let code: ExitCode = match cli.cmd {
        Cmd::Verify(a) => verify::run(a).into(),
        Cmd::Check(a) => check::run(a).into(),
        Cmd::Render(a) => render::run(a).into(),
        Cmd::Train(a) => train::run(a).into(),
        Cmd::Act(a) => act::run(a).into(),
        Cmd::Falsify(a) => confirm::run_falsify(a).into(),
        Cmd::Confirm(a) => confirm::run_confirm(a).into(),
    };
    if STDOUT_FAILED.load(std::sync::atomic::Ordering::SeqCst) {
        // every family's bad-input status
        return ExitCode::from(2);
    }
    code
}

/// Set when stdout could not be written (other than a closed pipe).
static STDOUT_FAILED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Writes to stdout. A closed pipe (`| head`) is not an error: the
/// subcommand goes on and keeps its exit code, so a ruled-out verdict stays
/// exit 1 for a CI gate with pipefail. Any other write error (a full disk,
/// `> /dev/full`) is reported and the process exits 2.
pub fn out(s: &str) {
    let mut o = std::io::stdout().lock();
    match o.write_all(s.as_bytes()).and_then(|_| o.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {}
        Err(e) => {
            if !STDOUT_FAILED.swap(true, std::sync::atomic::Ordering::SeqCst) {
                eprintln!("error: cannot write to stdout: {e}");
            }
        }
        Ok(()) => {}
    }
}

/// Prints a diagnostic on stderr with miette's renderer (honours NO_COLOR).
pub fn report_diag(d: impl miette::Diagnostic + Send + Sync + 'static) {
    eprintln!("{:?}", miette::Report::new(d));
}

/// A picture path must end in .svg or .png (checked before any work).
pub fn check_picture(flag: &str, path: &Path) -> Result<(), String> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("svg" | "png") => Ok(()),
        _ => Err(format!(
            "{flag} {}: the picture format comes from the extension, .svg or .png",
            path.display()
        )),
    }
}

/// Temporary files being written, removed by the signal handler.
static TEMPS: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// On SIGINT, SIGTERM or SIGHUP: remove the temporary files being written
/// and exit 130, so an interrupted write leaves neither a half-written
/// output nor a temporary file.
pub fn install_signal_cleanup() {
    let _ = ctrlc::set_handler(|| {
        if let Ok(t) = TEMPS.lock() {
            for p in t.iter() {
                let _ = std::fs::remove_file(p);
            }
        }
        std::process::exit(130);
    });
}

/// A temporary file beside its destination, removed when dropped unless
/// renamed into place.
struct Temp(PathBuf);

impl Temp {
    /// Registers the temporary path and creates it at once, so it is
    /// cleaned up from the first moment it could exist.
    fn beside(path: &Path) -> Temp {
        let tmp = temp_beside(path);
        if let Ok(mut t) = TEMPS.lock() {
            t.push(tmp.clone());
        }
        let _ = std::fs::File::create(&tmp);
        Temp(tmp)
    }
    fn persist(self, path: &Path) -> std::io::Result<()> {
        std::fs::rename(&self.0, path)
    }
}

impl Drop for Temp {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
        if let Ok(mut t) = TEMPS.lock() {
            t.retain(|p| *p != self.0);
        }
    }
}

/// Checks the output paths of a subcommand before any work: none is `-`
/// unless stdout is allowed for it, no two are the same file, each one's
/// folder exists, and nothing but a regular file is replaced (a symlink, a
/// device or a folder at the destination is refused).
pub fn check_outputs(outputs: &[(&str, &Path)]) -> Result<(), String> {
    let mut seen: Vec<(PathBuf, &str)> = Vec::new();
    for (flag, path) in outputs {
        if path.as_os_str() == "-" {
            return Err(format!(
                "{flag} -: this output is a file (only --json writes to stdout with `-`)"
            ));
        }
        let name = path
            .file_name()
            .ok_or_else(|| format!("{flag} {}: not a file name", path.display()))?;
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let dir = std::fs::canonicalize(dir)
            .ok()
            .filter(|d| d.is_dir())
            .ok_or_else(|| {
                format!(
                    "{flag} {}: folder {} does not exist",
                    path.display(),
                    dir.display()
                )
            })?;
        if let Ok(m) = std::fs::symlink_metadata(path)
            && !m.file_type().is_file()
        {
            return Err(format!(
                "{flag} {}: exists and is not a regular file (a symlink, device or folder is not replaced)",
                path.display()
            ));
        }
        let full = dir.join(name);
        if let Some((_, other)) = seen.iter().find(|(p, _)| *p == full) {
            return Err(format!(
                "{flag} and {other} name the same file {}",
                path.display()
            ));
        }
        seen.push((full, flag));
    }
    Ok(())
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

/// Writes a file atomically: a temp file beside it, then a rename; the
/// temp file is removed on every exit path (errors, signals).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = Temp::beside(path);
    std::fs::write(&tmp.0, bytes)?;
    tmp.persist(path)
}

/// Renders to a temp path beside `path`, then renames it into place.
pub fn render_atomic(
    p: &topocert::spec::Problem,
    a: &topocert::analysis::Analysis,
    path: &Path,
) -> Result<(), String> {
    let tmp = Temp::beside(path);
    topocert::render::render(p, a, &tmp.0).map_err(|e| e.to_string())?;
    tmp.persist(path)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// Draws a three-axis analysis to `path` through a temporary file beside it.
pub fn render3_atomic(
    p: &topocert::spec::Problem3,
    a: &topocert::analysis::space3::Analysis3,
    path: &Path,
) -> Result<(), String> {
    let tmp = Temp::beside(path);
    topocert::render::slices::render3(p, a, &tmp.0).map_err(|e| e.to_string())?;
    tmp.persist(path)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}
