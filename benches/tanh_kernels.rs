//! Every f32 through each of tract's f32 tanh kernels that this CPU runs,
//! against libm's f64 tanh: the measurement behind
//! `kernel::policy::onnx::TANH_REL` and `TANH_ABS` (the bound `prove` and
//! `check` take for an ONNX policy's Tanh nodes), with flush-to-zero off
//! and on (`act` and `falsify` run with it on).
//!
//!     cargo bench --bench tanh_kernels            # all 2^32 bit patterns, about 1 min per kernel
//!     cargo bench --bench tanh_kernels -- 97      # every 97th pattern
//!
//! Prints, per kernel and mode, the worst `(e - TANH_ABS) / |tanh x|` with
//! `e = |kernel(x) - tanh(x)|`, where it occurs, and whether every result
//! lies in [-1, 1]; exits 1 if any exceeds `TANH_REL`. libm's tanh is
//! within 1 ulp of the exact value, far below the 1e-7 measured.

use topocert::kernel::policy::onnx::{TANH_ABS, TANH_REL};
use tract_linalg::element_wise::ElementWise;
use tract_onnx::prelude::tract_linalg;

fn main() {
    let step: u32 = std::env::args()
        .skip(1)
        .find_map(|s| s.parse().ok())
        .unwrap_or(1);
    let isa = tract_linalg::isa::native();
    println!(
        "cpu: {}; every {step}th f32 bit pattern; bound {TANH_REL:e} |tanh x| + {TANH_ABS:e}",
        cpu_model()
    );
    let mut over = false;
    for r in tract_linalg::routines::declared() {
        if !(r.name().contains("tanh_f32") && r.runnable_on(&isa)) {
            continue;
        }
        let tract_linalg::routines::RoutineFactory::F32(make) = r.factory else {
            continue;
        };
        let k: Box<dyn ElementWise<f32>> = make();
        for flush in [false, true] {
            let _mode = topocert::fpu::Flush::here(flush);
            let t0 = std::time::Instant::now();
            let (mut worst, mut at, mut inside) = (0f64, 0f32, true);
            let mut buf: Vec<f32> = Vec::with_capacity(1 << 20);
            let mut xs: Vec<f32> = Vec::with_capacity(1 << 20);
            let end = f32::INFINITY.to_bits();
            for sign in [1f32, -1.0] {
                let mut bits = 0u32;
                while bits < end {
                    buf.clear();
                    xs.clear();
                    while bits < end && buf.len() < (1 << 20) {
                        let x = sign * f32::from_bits(bits);
                        buf.push(x);
                        xs.push(x);
                        bits = bits.saturating_add(step);
                    }
                    k.run(&mut buf).expect("kernel");
                    for (x, y) in xs.iter().zip(&buf) {
                        let t = (*x as f64).tanh();
                        let e = (*y as f64 - t).abs();
                        let rel = (e - TANH_ABS).max(0.0) / t.abs().max(1e-300);
                        if rel > worst {
                            worst = rel;
                            at = *x;
                        }
                        inside &= y.abs() <= 1.0;
                    }
                }
            }
            over |= worst > TANH_REL || !inside;
            println!(
                "{:<22} flush {:<5}: worst {worst:.3e} at x = {at:e}, results in [-1, 1]: {inside} ({:.1} s)",
                r.name(),
                flush,
                t0.elapsed().as_secs_f64()
            );
        }
    }
    if over {
        println!("a kernel exceeds the stated bound");
        std::process::exit(1);
    }
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}
