//! `topocert render SPEC -o PATH`

use super::{RenderExit, render_atomic, report_diag};
use std::path::PathBuf;
use topocert::spec;

#[derive(clap::Args)]
#[command(
    about = "Draw a spec: box, obstacles, X_init, X_goal, undecided cells, holes, witness loop",
    after_help = "Examples:\n  topocert render specs/ring.toml -o ring.svg\n  topocert render specs/office.toml -o office.png --cell 0.1\n  topocert render specs/walker.toml -o walker.png   # three axes: 8 slices of t"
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
    let written = match spec::load_any(&a.spec, &a.budgets.load_options(a.cell)) {
        Ok(spec::AnyProblem::Plane(problem)) => {
            let analysis = topocert::analysis::verify(&problem);
            render_atomic(&problem, &analysis, &a.output)
        }
        Ok(spec::AnyProblem::Space(problem)) => {
            // small multiples of slices of the third axis
            let analysis = topocert::analysis::space3::verify3(&problem);
            super::render3_atomic(&problem, &analysis, &a.output)
        }
        Err(e) => {
            report_diag(e);
            return RenderExit::BadInput;
        }
    };
    match written {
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
