//! `topocert render SPEC -o PATH`

use super::{RenderExit, render_atomic, report_diag};
use std::path::PathBuf;
use topocert::spec;

#[derive(clap::Args)]
#[command(
    about = "Draw a spec: box, obstacles, X_init, X_goal, undecided cells, holes, witness loop",
    after_help = "Examples:\n  topocert render specs/ring.toml -o ring.svg\n  topocert render specs/office.toml -o office.png --cell 0.1"
)]
pub struct Args {
    /// The spec file.
    spec: PathBuf,
    /// Output picture (.svg or .png).
    #[arg(short, long, value_name = "PATH")]
    output: PathBuf,
    /// Grid cell edge length (overrides space.cell).
    #[arg(long, value_name = "H")]
    cell: Option<f64>,
    #[command(flatten)]
    budgets: super::Budgets,
}

pub fn run(a: Args) -> RenderExit {
    if let Err(e) = super::check_outputs(&[("--output", &a.output)])
        .and_then(|_| super::check_picture("--output", &a.output))
    {
        eprintln!("error: {e}");
        return RenderExit::BadInput;
    }
    let problem = match spec::load(&a.spec, &a.budgets.load_options(a.cell)) {
        Ok(p) => p,
        Err(e) => {
            report_diag(e);
            return RenderExit::BadInput;
        }
    };
    let analysis = topocert::analysis::verify(&problem);
    match render_atomic(&problem, &analysis, &a.output) {
        Ok(()) => {
            eprintln!("wrote {}", a.output.display());
            RenderExit::Written
        }
        Err(e) => {
            eprintln!("error: {e}");
            RenderExit::BadInput
        }
    }
}
