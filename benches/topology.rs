//! Rasterize + topology on the deterministic occupancy maps of
//! `../shared/bench/make_maps.py` (run by `benches/compare.py`).
//!
//! usage: cargo bench --bench topology -- MAPDIR SIZE [REPS]
//! Prints one JSON line: cells, min and median seconds of the whole pass
//! (rasterize the map into three-valued cells, label the free set and its
//! holes), b0, b1, and the process's peak resident memory.

use std::path::Path;
use std::time::Instant;
use topocert::grid::rasterize;
use topocert::spec::{LoadOptions, load};
use topocert::topology::{betti, free_labels};

fn peak_rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    if args.len() < 2 {
        eprintln!("usage: cargo bench --bench topology -- MAPDIR SIZE [REPS]");
        std::process::exit(2);
    }
    let dir = Path::new(&args[0]);
    let n: usize = args[1].parse().expect("SIZE is an integer");
    let reps: usize = args.get(2).and_then(|r| r.parse().ok()).unwrap_or(5);
    let spec = dir.join(format!("grid_{n}.toml"));
    let problem = match load(&spec, &LoadOptions::default()) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let rss_loaded = peak_rss_kib();
    let mut times = Vec::new();
    let mut result = (0, 0);
    for _ in 0..reps {
        let t = Instant::now();
        let g = rasterize(&problem);
        let labels = free_labels(&g);
        let b = betti(&g, &labels);
        times.push(t.elapsed().as_secs_f64());
        result = (b.components, b.holes);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{{\"tool\": \"topocert\", \"threads\": {}, \"cells\": {}, \"min_s\": {:.6}, \"median_s\": {:.6}, \"b0\": {}, \"b1\": {}, \"peak_rss_kib\": {}, \"rss_after_load_kib\": {}}}",
        rayon::current_num_threads(),
        n * n,
        times[0],
        times[times.len() / 2],
        result.0,
        result.1,
        peak_rss_kib(),
        rss_loaded
    );
}
