//! A walker with many waypoints: the 3-D rasterization's cost against the
//! number of waypoints (issue 24, G4). Each cell asks for the motion's
//! breaks inside its time span; found by bisection, a cell pays for the
//! waypoints that matter to it, not for all of them.
//!
//! usage: cargo bench --bench waypoints -- [REPS] [OUTDIR]
//! For W in 10, 1,000, 10,000, 100,000 waypoints spread evenly over
//! [-500, 510] s (a 10 s time axis: W/101 of them inside it), prints one
//! JSON line: W, cells, the median and min seconds of `rasterize3` over
//! REPS runs. With OUTDIR it also writes OUTDIR/walker-W.toml, for timing
//! `topocert verify --max-vertices 1000000` as a whole command.

use std::time::Instant;
use topocert::grid::grid3::rasterize3;
use topocert::spec::{self, AnyProblem, LoadOptions};

fn spec_text(w: usize) -> String {
    let pts: Vec<String> = (0..w)
        .map(|i| {
            let t = -500.0 + 1010.0 * i as f64 / (w - 1) as f64;
            // a zig-zag across the hall, one pass per 40 s
            let x = 5.0 + 3.0 * ((t / 20.0).rem_euclid(2.0) - 1.0);
            format!("[{t:.6}, {x:.6}, 3.0]")
        })
        .collect();
    format!(
        "version = 1\nname = \"walker-{w}\"\n[space]\naxes = [\"x\", \"y\", \"t\"]\nbounds = [[0.0, 10.0], [0.0, 6.0], [0.0, 10.0]]\ntime_axis = \"t\"\ncell = [0.1, 0.1, 0.25]\n[footprint]\nkind = \"disc\"\nradius = 0.2\n[[obstacles]]\nname = \"person\"\nkind = \"disc\"\ncenter = [5.0, 3.0]\nradius = 0.3\nmotion = {{ waypoints = [{}] }}\n[init]\nkind = \"rect\"\ncenter = [1.0, 1.0]\nsize = [0.5, 0.5]\nat_time = 0.0\n[goal]\nkind = \"rect\"\ncenter = [9.0, 5.0]\nsize = [0.5, 0.5]\nat_time = 10.0\n",
        pts.join(", ")
    )
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let reps: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(5);
    let out = args.get(1);
    let opts = LoadOptions {
        vertex_budget: spec::MAX_VERTEX_BUDGET,
        ..LoadOptions::default()
    };
    for w in [10, 1_000, 10_000, 100_000] {
        let text = spec_text(w);
        if let Some(dir) = out {
            std::fs::write(format!("{dir}/walker-{w}.toml"), &text).expect("write");
        }
        let p =
            match spec::load_bytes_any(std::path::Path::new("walker.toml"), text.as_bytes(), &opts)
            {
                Ok(AnyProblem::Space(p)) => p,
                Ok(AnyProblem::Plane(_)) => panic!("a three-axis spec"),
                Err(e) => panic!("{e:?}"),
            };
        let mut secs: Vec<f64> = (0..reps)
            .map(|_| {
                let t = Instant::now();
                let g = rasterize3(&p);
                std::hint::black_box(&g);
                t.elapsed().as_secs_f64()
            })
            .collect();
        secs.sort_by(f64::total_cmp);
        let g = rasterize3(&p);
        println!(
            "{{\"waypoints\": {w}, \"cells\": {}, \"median_s\": {:.4}, \"min_s\": {:.4}}}",
            g.len(),
            secs[secs.len() / 2],
            secs[0]
        );
    }
}
