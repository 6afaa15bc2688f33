//! `topocert render SPEC -o PATH`

use super::{EXIT_BAD_INPUT, EXIT_OK, render_atomic, report_diag};
use std::path::PathBuf;
use topocert::spec::{self, LoadOptions};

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
    /// Refuse grids with more cells than this.
    #[arg(long, value_name = "N", default_value_t = spec::DEFAULT_CELL_BUDGET)]
    max_cells: u64,
}

pub fn run(a: Args) -> u8 {
    let problem = match spec::load(
        &a.spec,
        &LoadOptions {
            cell: a.cell,
            cell_budget: a.max_cells,
        },
    ) {
        Ok(p) => p,
        Err(e) => {
            report_diag(e);
            return EXIT_BAD_INPUT;
        }
    };
    let analysis = topocert::analysis::verify(&problem);
    match render_atomic(&problem, &analysis, &a.output) {
        Ok(()) => {
            eprintln!("wrote {}", a.output.display());
            EXIT_OK
        }
        Err(e) => {
            eprintln!("error: {e}");
            EXIT_BAD_INPUT
        }
    }
}
