//! Betti numbers of 3-D bitmaps (`topology::cubical3`), timed on the
//! bitmaps that `benches/cubical3_gudhi.py` also hands to GUDHI.
//!
//! usage: cargo bench --bench cubical3 -- OUTDIR SIZE [REPS]
//! Writes OUTDIR/<name>_<SIZE>.u8 (SIZE^3 bytes, 1 = in the set, x fastest)
//! for each bitmap and prints one JSON line per bitmap: its name, voxels,
//! min and median seconds of `betti3` over REPS runs, and b0, b1, b2.
//! Run it with RAYON_NUM_THREADS=1 for one core.
//!
//! Bitmaps (deterministic): `rooms`, a box with 24 ball obstacles of
//! radius SIZE/12 at seeded places (free space around obstacles, as a
//! grid of X_cstr is); `foam`, the box minus 400 small balls (many voids
//! and tunnels); `noise`, each voxel set with probability 0.6 (many small
//! features: the worst case for run labeling).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::Write;
use std::path::Path;
use std::time::Instant;
use topocert::topology::cubical3::{Bitmap3, betti3};

fn balls(n: usize, count: usize, radius: f64, seed: u64) -> Vec<bool> {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let centers: Vec<[f64; 3]> = (0..count)
        .map(|_| [0; 3].map(|_: i32| r.random::<f64>() * n as f64))
        .collect();
    let r2 = radius * radius;
    let mut bits = vec![true; n * n * n];
    for c in &centers {
        let lo = |a: f64| ((a - radius).floor().max(0.0)) as usize;
        let hi = |a: f64| ((a + radius).ceil() as usize).min(n - 1);
        for k in lo(c[2])..=hi(c[2]) {
            for j in lo(c[1])..=hi(c[1]) {
                for i in lo(c[0])..=hi(c[0]) {
                    let d = [i, j, k]
                        .iter()
                        .zip(c)
                        .map(|(&v, &w)| (v as f64 + 0.5 - w).powi(2))
                        .sum::<f64>();
                    if d <= r2 {
                        bits[i + n * (j + n * k)] = false;
                    }
                }
            }
        }
    }
    bits
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    if args.len() < 2 {
        eprintln!("usage: cargo bench --bench cubical3 -- OUTDIR SIZE [REPS]");
        std::process::exit(2);
    }
    let dir = Path::new(&args[0]);
    let n: usize = args[1].parse().expect("SIZE is an integer");
    let reps: usize = args.get(2).and_then(|r| r.parse().ok()).unwrap_or(5);
    std::fs::create_dir_all(dir).expect("OUTDIR can be created");
    let mut noise_rng = ChaCha8Rng::seed_from_u64(3);
    let maps = [
        ("rooms", balls(n, 24, n as f64 / 12.0, 1)),
        ("foam", balls(n, 400, n as f64 / 40.0, 2)),
        (
            "noise",
            (0..n * n * n)
                .map(|_| noise_rng.random::<f64>() < 0.6)
                .collect(),
        ),
    ];
    for (name, bits) in maps {
        let bytes: Vec<u8> = bits.iter().map(|&b| u8::from(b)).collect();
        let mut f = std::fs::File::create(dir.join(format!("{name}_{n}.u8"))).expect("bitmap file");
        f.write_all(&bytes).expect("bitmap written");
        let map = Bitmap3::new([n; 3], [false; 3], bits).expect("a valid bitmap");
        let mut times = Vec::new();
        let mut b = None;
        for _ in 0..reps {
            let t = Instant::now();
            b = Some(betti3(&map));
            times.push(t.elapsed().as_secs_f64());
        }
        times.sort_by(f64::total_cmp);
        let b = b.expect("REPS >= 1");
        println!(
            "{{\"tool\": \"topocert\", \"map\": \"{name}\", \"threads\": {}, \"voxels\": {}, \"min_s\": {:.6}, \"median_s\": {:.6}, \"b0\": {}, \"b1\": {}, \"b2\": {}}}",
            rayon::current_num_threads(),
            n * n * n,
            times[0],
            times[times.len() / 2],
            b.b0,
            b.b1,
            b.b2
        );
    }
}
