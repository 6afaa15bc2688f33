//! Trainer benchmark: milliseconds per update of MUPO, SAC and DSAC at the
//! paper's sizes (3x256 GELU, batch 256, 2 components, 81-action grid) on
//! random batches, and simulator steps per second.
//!
//! `cargo bench --bench train [-- --threads 1 --repeats 5 --iters 20 --algo mupo]`.
//! Medians over repeats; each repeat times `iters` consecutive updates (an
//! even number, so policy updates are half of them, as in training).

/// The allocator the `topocert` binary uses (see `src/main.rs`).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::time::Instant;
use topocert::rl::agent::Batch;
use topocert::rl::{Agent, Algo, Hyper, Preset};
use topocert::sim::{Mode, Sim};

fn arg<T: std::str::FromStr>(name: &str, default: T) -> T {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn batch(rng: &mut ChaCha8Rng, n: usize, od: usize, ad: usize) -> Batch {
    let dev = candle_core::Device::Cpu;
    let mut r = |k: usize| -> Vec<f32> { (0..k).map(|_| rng.random_range(-1.0..1.0)).collect() };
    Batch {
        obs: candle_core::Tensor::from_vec(r(n * od), (n, od), &dev).expect("t"),
        act: candle_core::Tensor::from_vec(r(n * ad), (n, ad), &dev).expect("t"),
        rew: r(n),
        next: candle_core::Tensor::from_vec(r(n * od), (n, od), &dev).expect("t"),
        terminal: vec![0.0; n],
    }
}

fn main() {
    let threads: usize = arg("--threads", 1);
    // SAFETY: before any thread starts.
    unsafe { std::env::set_var("RAYON_NUM_THREADS", threads.to_string()) };
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .expect("thread pool");
    let repeats: usize = arg("--repeats", 5);
    let iters: u64 = arg("--iters", 20);
    let only: String = arg("--algo", "all".to_string());
    let hyper = Hyper::preset(Preset::Paper);
    if only == "micro" {
        micro(repeats);
        return;
    }
    println!(
        "threads {threads}, batch {}, {}x{} GELU, {} components, grid 81",
        hyper.batch, hyper.layers, hyper.hidden, hyper.components
    );
    for algo in [Algo::Mupo, Algo::Sac, Algo::Dsac] {
        if only != "all" && only != algo.name() {
            continue;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut agent =
            Agent::new(algo, &hyper, 14, 2, &mut rng, &candle_core::Device::Cpu).expect("agent");
        let b = batch(&mut rng, hyper.batch, 14, 2);
        for it in 0..4 {
            agent.update(&b, it, &mut rng).expect("update");
        }
        let mut times = Vec::new();
        for _ in 0..repeats {
            let t0 = Instant::now();
            for it in 0..iters {
                agent.update(&b, it, &mut rng).expect("update");
            }
            times.push(t0.elapsed().as_secs_f64() * 1e3 / iters as f64);
        }
        println!(
            "{:5} ms/update median {:.2} (min {:.2}, max {:.2})",
            algo.name(),
            median(times.clone()),
            times.iter().cloned().fold(f64::INFINITY, f64::min),
            times.iter().cloned().fold(0.0, f64::max)
        );
        if algo == Algo::Mupo {
            let mut g = Vec::new();
            for _ in 0..repeats {
                let t0 = Instant::now();
                agent.grid_best(&b.obs).expect("grid");
                g.push(t0.elapsed().as_secs_f64() * 1e3);
            }
            println!("      grid pass alone median {:.2} ms", median(g));
        }
    }
    if only == "all" || only == "sim" {
        for spec in ["specs/bypass.toml", "specs/ring.toml"] {
            let p = topocert::spec::load(Path::new(spec), &Default::default()).expect("spec");
            let sim = Sim::from_problem(&p).expect("sim");
            let mut rng = ChaCha8Rng::seed_from_u64(2);
            let n_env = 4096;
            let rounds = 250;
            let mut states: Vec<_> = (0..n_env)
                .map(|_| sim.reset(sim.sample_start(&mut rng)))
                .collect();
            let acts: Vec<f32> = (0..n_env * 2)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let mut next = vec![0f32; n_env * sim.obs_dim()];
            let mut times = Vec::new();
            for _ in 0..repeats {
                let t0 = Instant::now();
                for _ in 0..rounds {
                    let steps =
                        topocert::sim::step_all(&sim, &mut states, &acts, Mode::Train, &mut next);
                    for (s, st) in states.iter_mut().zip(steps) {
                        if st.done {
                            *s = sim.reset(sim.sample_start(&mut rng));
                        }
                    }
                }
                times.push((n_env * rounds) as f64 / t0.elapsed().as_secs_f64());
            }
            println!(
                "{} ({}): {:.2} M env steps/s ({} envs, median)",
                sim.name(),
                spec,
                median(times) / 1e6,
                n_env
            );
        }
    }
}

/// The grid pass's pieces at its size (20,736 x 256).
fn micro(repeats: usize) {
    use candle_core::{Device, Tensor};
    let dev = Device::Cpu;
    let x = Tensor::randn(0f32, 1.0, (20_736, 256), &dev).expect("t");
    let w = Tensor::randn(0f32, 1.0, (256, 256), &dev).expect("t");
    let wt = w.t().expect("t").contiguous().expect("t");
    let time = |name: &str, f: &dyn Fn()| {
        let mut v = Vec::new();
        for _ in 0..repeats {
            let t0 = Instant::now();
            f();
            v.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        println!("{name:40} {:8.2} ms", median(v));
    };
    time("matmul x @ w (contiguous)", &|| {
        x.matmul(&wt).expect("mm");
    });
    time("matmul x @ w.t() (strided)", &|| {
        x.matmul(&w.t().expect("t")).expect("mm");
    });
    time("gelu (fast erf)", &|| {
        topocert::rl::nn::gelu(&x).expect("gelu");
    });
    time("affine x * 2 + 1 (memory-bound baseline)", &|| {
        x.affine(2.0, 1.0).expect("affine");
    });
    let bias = Tensor::randn(0f32, 1.0, 256, &dev).expect("t");
    time("bias add, then gelu (two passes)", &|| {
        topocert::rl::nn::gelu(&x.broadcast_add(&bias).expect("add")).expect("gelu");
    });
    time("bias + gelu fused", &|| {
        topocert::rl::nn::bias_gelu(&x, &bias).expect("gelu");
    });
    time("gelu_erf (candle)", &|| {
        x.gelu_erf().expect("gelu");
    });
    let a = Tensor::randn(0f32, 1.0, (256, 1, 256), &dev).expect("t");
    let b = Tensor::randn(0f32, 1.0, (1, 81, 256), &dev).expect("t");
    time("broadcast add [256,1,256]+[1,81,256]", &|| {
        a.broadcast_add(&b).expect("add");
    });
    let w2 = Tensor::randn(0f32, 1.0, (2, 256), &dev).expect("t");
    time("matmul x @ w2.t() (256 -> 2)", &|| {
        x.matmul(&w2.t().expect("t")).expect("mm");
    });
    let w1 = w2.narrow(0, 0, 1).expect("t");
    time("matmul x @ w1.t() (256 -> 1)", &|| {
        x.matmul(&w1.t().expect("t")).expect("mm");
    });
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let net = topocert::rl::nn::Mlp::new(16, 256, 3, 2, &mut rng, &dev).expect("mlp");
    let st = Tensor::randn(0f32, 1.0, (256, 14), &dev).expect("t");
    let ac = Tensor::randn(0f32, 1.0, (81, 2), &dev).expect("t");
    time("forward_pairs 256 x 81 (critic)", &|| {
        net.forward_pairs(&st, &ac, Some(0)).expect("fwd");
    });
    let h = Tensor::randn(0f32, 1.0, (20_736, 256), &dev).expect("t");
    time("one hidden layer forward (frozen)", &|| {
        let l = &net.layers[1];
        let w = l.effective_weight(true).expect("w");
        h.matmul(&w.t().expect("t"))
            .expect("mm")
            .broadcast_add(&l.bias.as_tensor().detach())
            .expect("add");
    });
    let bias = Tensor::randn(0f32, 1.0, 256, &dev).expect("t");
    time("broadcast add bias", &|| {
        x.broadcast_add(&bias).expect("add");
    });
}
