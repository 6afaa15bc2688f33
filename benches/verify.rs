//! `verify` end to end on the shipped specs, with the class stage.
//!
//! usage: cargo bench --bench verify -- [SPEC ...] [--reps N]
//! Prints, per spec: median and min wall time of the whole in-process
//! verification, the median of each stage, and convex solves per second.

use std::path::Path;
use topocert::analysis::verify;
use topocert::spec::{LoadOptions, load};

fn main() {
    let mut args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let mut reps = 5;
    if let Some(i) = args.iter().position(|a| a == "--reps") {
        reps = args.get(i + 1).and_then(|r| r.parse().ok()).unwrap_or(5);
        args.drain(i..(i + 2).min(args.len()));
    }
    if args.is_empty() {
        args = [
            "bypass",
            "encounter",
            "bypass-far",
            "slalom",
            "ring",
            "office",
        ]
        .iter()
        .map(|s| format!("specs/{s}.toml"))
        .collect();
    }
    println!(
        "{:<24} {:>10} {:>10} {:>12} {:>12} {:>10}",
        "spec", "median ms", "min ms", "classes ms", "solves", "solves/s"
    );
    for spec in &args {
        let p = match load(Path::new(spec), &LoadOptions::default()) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(2);
            }
        };
        let mut total = Vec::new();
        let mut classes = Vec::new();
        let mut solves = 0u64;
        for _ in 0..reps {
            let a = verify(&p);
            total.push(a.report.timings_ms.get("total").copied().unwrap_or(0.0));
            classes.push(a.report.timings_ms.get("classes").copied().unwrap_or(0.0));
            solves = a.report.class_stats.as_ref().map_or(0, |s| s.solves as u64);
        }
        total.sort_by(f64::total_cmp);
        classes.sort_by(f64::total_cmp);
        let cm = classes[reps / 2];
        let rate = if cm > 0.0 {
            solves as f64 / (cm / 1e3)
        } else {
            0.0
        };
        println!(
            "{:<24} {:>10.1} {:>10.1} {:>12.1} {:>12} {:>10.0}",
            spec,
            total[reps / 2],
            total[0],
            cm,
            solves,
            rate
        );
    }
}
