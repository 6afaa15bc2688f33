//! The `topocert` command line: `main → run → ExitCode`.

mod cli;

fn main() -> std::process::ExitCode {
    cli::run()
}
