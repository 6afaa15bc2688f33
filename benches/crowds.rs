//! Three-axis scenes at users' scale (issue 28, item 3): a 40 x 24 m hall
//! over 20 s (cells 0.1 x 0.1 x 0.25, 7.7 M cells) with 10, 40 and 160
//! walkers on 5 random waypoints each, and a 30 x 18 m parking lot (cells
//! 0.1 x 0.1 x 2 pi / 64, 3.5 M cells) with 19, 39 and 79 cars parked at random headings
//! around a car that turns. `rasterize3` (the obstacle index by tiles)
//! against `rasterize3_plain` (every obstacle for every cell), in one run.
//!
//! usage: cargo bench --bench crowds -- [REPS] [PLAIN_UP_TO]
//! prints one JSON line per scene: cells, the median and min seconds of
//! each over REPS runs (default 3), and their ratio; the plain one only for
//! scenes with at most PLAIN_UP_TO obstacles (default 40), since it takes
//! about cells x obstacles.

#[path = "../tests/common/scenes.rs"]
mod scenes;

use std::path::Path;
use std::time::Instant;
use topocert::grid::grid3::{rasterize3, rasterize3_plain};
use topocert::spec::{self, AnyProblem, LoadOptions, Problem3};

fn load(text: &str) -> Problem3 {
    match spec::load_bytes_any(
        Path::new("scene.toml"),
        text.as_bytes(),
        &LoadOptions::default(),
    )
    .expect("a valid scene")
    {
        AnyProblem::Space(p) => *p,
        AnyProblem::Plane(_) => panic!("a three-axis scene"),
    }
}

fn time(reps: usize, f: &dyn Fn() -> usize) -> (f64, f64, usize) {
    let mut v = Vec::new();
    let mut cells = 0;
    for _ in 0..reps {
        let t0 = Instant::now();
        cells = f();
        v.push(t0.elapsed().as_secs_f64());
    }
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[0], cells)
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let reps: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(3);
    let plain_up_to: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(40);
    let scenes: Vec<(String, usize, String)> = [10, 40, 160]
        .iter()
        .map(|&n| {
            (
                "hall".to_string(),
                n,
                scenes::hall(n, 0, [40.0, 24.0, 20.0], 1.0),
            )
        })
        .chain(
            [19, 39, 79]
                .iter()
                .map(|&n| ("lot".to_string(), n, scenes::lot(n, 0, [30.0, 18.0], 1.0))),
        )
        .collect();
    for (kind, n, text) in scenes {
        let p = load(&text);
        let (med, min, cells) = time(reps, &|| rasterize3(&p).len());
        let plain = (n <= plain_up_to).then(|| time(reps, &|| rasterize3_plain(&p).len()));
        println!(
            "{{\"scene\": \"{kind}\", \"obstacles\": {n}, \"cells\": {cells}, \"indexed_median_s\": {med:.3}, \"indexed_min_s\": {min:.3}, \"plain_median_s\": {}, \"plain_over_indexed\": {}}}",
            plain.map_or("null".into(), |p| format!("{:.3}", p.0)),
            plain.map_or("null".into(), |p| format!("{:.1}", p.0 / med)),
        );
    }
}
