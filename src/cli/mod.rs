//! Subcommands, one file each. The CLI owns stdout (results) and stderr
//! (diagnostics); exit codes follow DESIGN.md.

mod act;
mod check;
mod confirm;
mod gate;
mod prove;
mod render;
mod repair;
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
    Prove(prove::Args),
    #[command(name = "merge-proofs")]
    MergeProofs(prove::MergeArgs),
    /// Internal: loads an ONNX policy under a memory and time budget
    /// (run by `falsify` in a child process).
    #[cfg(feature = "onnx")]
    #[command(name = "probe-onnx", hide = true)]
    ProbeOnnx(confirm::ProbeArgs),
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
    /// `prove`.
    ProveExit {
        /// All of X_init is proven.
        Proved = 0,
        /// `act` fails from a start found.
        Fails = 1,
        BadInput = 2,
        /// Pieces are undecided and none was shown to fail.
        Undecided = 3,
    }
);
exit_status!(
    /// `confirm`.
    ConfirmExit { Confirmed = 0, NotConfirmed = 1, BadInput = 2 }
);

/// Was fd 1 closed when the process started? Rust's runtime reopens a
/// closed stdout on /dev/null before `main`, where every write then
/// succeeds, so this is read earlier: by a constructor in `.init_array`,
/// which the C runtime calls before `main` (Linux; elsewhere never set).
static STDOUT_CLOSED_AT_START: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(false);

#[cfg(target_os = "linux")]
#[used]
#[unsafe(link_section = ".init_array")]
static STDOUT_PROBE: extern "C" fn() = {
    extern "C" fn probe() {
        // SAFETY: fcntl(F_GETFD) reads a descriptor's flags, touches no memory
        if unsafe { libc::fcntl(1, libc::F_GETFD) } == -1 {
            STDOUT_CLOSED_AT_START.store(true, std::sync::atomic::Ordering::SeqCst);
        }
    }
    probe
};

pub fn run() -> ExitCode {
    install_signal_cleanup();
    // a gate run with `>&-` would otherwise pass with no output: refuse it
    if STDOUT_CLOSED_AT_START.load(std::sync::atomic::Ordering::SeqCst) {
        eprintln!("error: stdout is closed (fd 1 is not open); give it a file or a pipe");
        return ExitCode::from(2);
    }
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    // the README test checks that a documented command parses, without
    // running it (a paper training, a benchmark)
    if std::env::var_os("TOPOCERT_PARSE_ONLY").is_some() {
        return ExitCode::SUCCESS;
    }
    let code: ExitCode = match cli.cmd {
        Cmd::Verify(a) => verify::run(a).into(),
        Cmd::Check(a) => check::run(a).into(),
        Cmd::Render(a) => render::run(a).into(),
        Cmd::Train(a) => train::run(a).into(),
        Cmd::Act(a) => act::run(a).into(),
        Cmd::Falsify(a) => confirm::run_falsify(a).into(),
        Cmd::Confirm(a) => confirm::run_confirm(a).into(),
        Cmd::Prove(a) => prove::run(a).into(),
        Cmd::MergeProofs(a) => prove::run_merge(a).into(),
        #[cfg(feature = "onnx")]
        Cmd::ProbeOnnx(a) => confirm::run_probe(a),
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

/// On SIGINT, SIGTERM or SIGHUP: remove the temporary files being written
/// ([`topocert::files::remove_temps`]) and exit 130, so an interrupted write
/// leaves neither a half-written output nor a temporary file. The CLI's
/// alone: Python keeps its own Ctrl-C (KeyboardInterrupt).
pub fn install_signal_cleanup() {
    let _ = ctrlc::set_handler(|| {
        topocert::files::remove_temps();
        std::process::exit(130);
    });
}

use topocert::files::Temp;
pub use topocert::files::{check_outputs, write_atomic};

/// Renders to a temp path beside `path`, then renames it into place.
pub fn render_atomic(
    p: &topocert::spec::Problem,
    a: &topocert::analysis::Analysis,
    path: &Path,
) -> Result<(), String> {
    let tmp = Temp::beside(path);
    topocert::render::render(p, a, tmp.path()).map_err(|e| e.to_string())?;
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
    topocert::render::slices::render3(p, a, tmp.path()).map_err(|e| e.to_string())?;
    tmp.persist(path)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}
