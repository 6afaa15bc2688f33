//! Random "forests" for the class stage (issue 25): n discs ("trees") of
//! radius 0.2-0.5 m at seeded random places on an 80 m road, with the car
//! and `[dynamics]` of `specs/slalom.toml` (disc footprint of radius 1 m,
//! 3 m/s, lateral acceleration up to 1.69 m/s^2, dt 0.1) and its horizon
//! scaled to the road: 26 s (78 m), X_init the 4 m segment x = 0,
//! y in [-2, 2], X_goal the slalom's 0.6 x 3 m rect at x = 78.
//!
//! usage: cargo bench --bench forests -- [N ...] [--max-classes M] [--seed S] [--out OUTDIR]
//! For each N (default 6 10 14 20 30) it builds the forest of N trees
//! (ChaCha8 seeded with (S << 32) | N, S = 0 unless given), writes it to
//! OUTDIR/forest-N.toml when OUTDIR is given (for timing `topocert verify`
//! as a whole command), runs `analysis::verify_with` in-process with the
//! CLI's defaults (`--max-classes 64 --starts 21`; `--max-classes`
//! overrides) and prints one JSON line: n, seed, verdict, reason kinds,
//! chains of walls, classes analyzed, the interval graph's homotopy
//! classes, starts, convex programs solved (outer LPs and inner QPs), the
//! class stage's and the whole verification's milliseconds, wall seconds,
//! and the certificate's size in bytes (compact JSON, and pretty as
//! `verify --cert` writes it). Run it with RAYON_NUM_THREADS=1 for one
//! core, and record `lscpu`'s model name beside the output.
//!
//! Trees: centre x uniform in [0, 80], y uniform in [-3.5, 3.5] (a car
//! fits beside a tree on both sides of the 12 m wide box unless trees
//! crowd), radius uniform in [0.2, 0.5]. A tree whose disc inflated by the
//! footprint and a 0.5 m margin meets X_init or X_goal is drawn again from
//! the same stream. Trees may overlap each other (clumps merge into one
//! obstacle component, as on a real road).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::time::Instant;
use topocert::analysis::{self, verify_with};
use topocert::certificate::Claim;
use topocert::spec::{LoadOptions, load_bytes};

/// The car's footprint radius (slalom).
const FOOTPRINT: f64 = 1.0;
/// Clearance kept between an inflated tree and X_init or X_goal.
const MARGIN: f64 = 0.5;
/// X_init: the segment x = 0, y in [-2, 2].
const INIT: ([f64; 2], [f64; 2]) = ([0.0, -2.0], [0.0, 2.0]);
/// X_goal: the rect of centre (78, 0), size 0.6 x 3.
const GOAL: ([f64; 2], [f64; 2]) = ([77.7, -1.5], [78.3, 1.5]);

fn dist_point_segment(q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((q[0] - a[0] - t * dx).powi(2) + (q[1] - a[1] - t * dy).powi(2)).sqrt()
}

fn dist_point_rect(q: [f64; 2], lo: [f64; 2], hi: [f64; 2]) -> f64 {
    let dx = (lo[0] - q[0]).max(0.0).max(q[0] - hi[0]);
    let dy = (lo[1] - q[1]).max(0.0).max(q[1] - hi[1]);
    (dx * dx + dy * dy).sqrt()
}

/// The trees of forest `n`: (centre, radius), in the order drawn.
fn trees(n: usize, seed: u64) -> Vec<([f64; 2], f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64((seed << 32) | n as u64);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let c = [rng.random_range(0.0..80.0), rng.random_range(-3.5..3.5)];
        let r: f64 = rng.random_range(0.2..0.5);
        let keep = r + FOOTPRINT + MARGIN;
        if dist_point_segment(c, INIT.0, INIT.1) <= keep
            || dist_point_rect(c, GOAL.0, GOAL.1) <= keep
        {
            continue;
        }
        out.push((c, r));
    }
    out
}

fn spec_text(n: usize, seed: u64) -> String {
    let mut s = format!(
        "version = 1\nname = \"forest-{n}\"\ndescription = \"\"\"{n} trees (discs of radius 0.2-0.5 m, seeded ChaCha8 ({seed} << 32) | {n}) on an 80 m road, for the slalom's car (disc footprint of radius 1 m, 3 m/s, lateral acceleration up to 1.69 m/s^2) over a 26 s horizon; written by benches/forests.rs.\"\"\"\n\n[space]\naxes = [\"x\", \"y\"]\nbounds = [[-2.0, 82.0], [-6.0, 6.0]]\ncell = 0.05\n\n[footprint]\nkind = \"disc\"\nradius = {FOOTPRINT:?}\n"
    );
    for (i, (c, r)) in trees(n, seed).iter().enumerate() {
        s.push_str(&format!(
            "\n[[obstacles]]\nname = \"tree-{}\"\nkind = \"disc\"\ncenter = [{:.4}, {:.4}]\nradius = {:.4}\n",
            i + 1,
            c[0],
            c[1],
            r
        ));
    }
    s.push_str(&format!(
        "\n[init]\nkind = \"segment\"\nfrom = [{:?}, {:?}]\nto = [{:?}, {:?}]\n\n[goal]\nkind = \"rect\"\ncenter = [78.0, 0.0]\nsize = [0.6, 3.0]\n\n[dynamics]\nmodel = \"double-integrator\"\nprogress_axis = \"x\"\nprogress_rate = 3.0\ncontrol_axis = \"y\"\ninitial_velocity = 0.0\nvelocity_bounds = [-3.0, 3.0]\naccel_bounds = [-1.69, 1.69]\ndt = 0.1\nhorizon = 26.0\nreference = 0.0\n\n[train]\nenv = \"point-mass\"\n",
        INIT.0[0], INIT.0[1], INIT.1[0], INIT.1[1]
    ));
    s
}

/// Takes `--flag VALUE` out of `args`.
fn flag(args: &mut Vec<String>, name: &str) -> Option<String> {
    let i = args.iter().position(|a| a == name)?;
    let v = args.get(i + 1).cloned();
    args.drain(i..(i + 2).min(args.len()));
    if v.is_none() {
        eprintln!("{name} needs a value");
        std::process::exit(2);
    }
    v
}

fn main() {
    let mut args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let usage =
        "usage: cargo bench --bench forests -- [N ...] [--max-classes M] [--seed S] [--out OUTDIR]";
    let parse = |s: &str| -> u64 {
        s.parse().unwrap_or_else(|_| {
            eprintln!("{usage}");
            std::process::exit(2)
        })
    };
    let mut opts = analysis::Options::default();
    if let Some(m) = flag(&mut args, "--max-classes") {
        opts.max_classes = parse(&m) as usize;
    }
    let seed = flag(&mut args, "--seed").map_or(0, |s| parse(&s));
    let out = flag(&mut args, "--out");
    let ns: Vec<usize> = if args.is_empty() {
        vec![6, 10, 14, 20, 30]
    } else {
        args.iter().map(|a| parse(a) as usize).collect()
    };
    for n in ns {
        let text = spec_text(n, seed);
        let name = format!("forest-{n}.toml");
        if let Some(dir) = &out {
            let path = Path::new(dir).join(&name);
            if let Err(e) = std::fs::write(&path, &text) {
                eprintln!("cannot write {}: {e}", path.display());
                std::process::exit(2);
            }
        }
        let p = match load_bytes(Path::new(&name), text.as_bytes(), &LoadOptions::default()) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("{e:?}");
                std::process::exit(2);
            }
        };
        let t = Instant::now();
        let a = verify_with(&p, &opts);
        let wall_s = t.elapsed().as_secs_f64();
        let r = &a.report;
        let chains = a.certificate.claims.iter().find_map(|c| match c {
            Claim::Walls { chains, .. } => Some(chains.len()),
            _ => None,
        });
        let st = r.class_stats.as_ref();
        let line = serde_json::json!({
            "n": n,
            "seed": seed,
            "max_classes": opts.max_classes,
            "verdict": r.verdict.as_str(),
            "reasons": r.reasons.iter().map(|x| x.kind.to_string()).collect::<Vec<_>>(),
            "chains": chains,
            "classes": st.map(|s| s.classes),
            "homotopy_classes": st.and_then(|s| s.graph.as_ref()).map(|g| g.homotopy_classes),
            "starts": st.map(|s| s.starts),
            "programs": st.map_or(0, |s| s.solves),
            "classes_ms": r.timings_ms.get("classes").copied(),
            "total_ms": r.timings_ms.get("total").copied(),
            "wall_s": (wall_s * 1e3).round() / 1e3,
            "cert_bytes": serde_json::to_vec(&a.certificate).map_or(0, |v| v.len()),
            "cert_bytes_pretty": serde_json::to_string_pretty(&a.certificate).map_or(0, |v| v.len() + 1),
            "claims": a.certificate.claims.len(),
            "detail": (r.verdict.as_str() == "inconclusive")
                .then(|| r.reasons.first().map(|x| x.detail.clone()))
                .flatten(),
        });
        println!("{line}");
    }
}
