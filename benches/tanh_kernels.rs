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

fn main() {
    let step: u32 = std::env::args()
        .skip(1)
        .find_map(|s| s.parse().ok())
        .unwrap_or(1);
    println!(
        "cpu: {}; every {step}th f32 bit pattern; bound {TANH_REL:e} |tanh x| + {TANH_ABS:e}",
        cpu_model()
    );
    let scans = topocert::falsify::onnx::tanh_kernel_errors(step, TANH_ABS);
    for s in &scans {
        println!(
            "{:<22} flush {:<5}: worst {:.3e} at x = {:e}, results in [-1, 1]: {} ({:.1} s)",
            s.kernel, s.flush, s.worst, s.at, s.inside, s.seconds
        );
    }
    if scans.iter().any(|s| s.worst > TANH_REL || !s.inside) {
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
