//! `prove` on the committed pillar-point policies (issue 29's targets):
//! the MUPO proven on all of X_init, the SAC's failing band, at several
//! depths, and `check` of the certificates, in f32 semantics on one thread;
//! the committed quick Bypass MUPO on the vehicle-3dof (300 steps); the
//! PyTorch MLP of tests/data as an ONNX file; and the pillar-region SAC on
//! its rectangle X_init.
//!
//! usage: cargo bench --bench prove -- [REPS]
//! Prints one JSON line per case: policy, max depth, the fraction proven,
//! pieces bounded, and the median and min seconds over REPS runs (the
//! search with its act rollouts; then the re-check of every proven piece).

use std::path::Path;
use std::time::Instant;
use topocert::kernel::policy::Loop;
use topocert::prove::{self, Options, RunPolicy, Status};

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let reps: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(5);
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global();
    for (spec, name, dir, depths) in [
        (
            "specs/pillar-point.toml",
            "mupo",
            "proofs/experiments/pillar-point-default/mupo",
            vec![12, 18],
        ),
        (
            "specs/pillar-point.toml",
            "sac",
            "proofs/experiments/pillar-point-default/sac",
            vec![16, 18, 20],
        ),
        (
            "specs/bypass.toml",
            "bypass-quick-mupo",
            "proofs/experiments/bypass-quick/mupo",
            vec![16],
        ),
        (
            "specs/pillar-point.toml",
            "pytorch-mlp-onnx",
            "tests/data/pillar-point-mlp.onnx",
            vec![18],
        ),
        (
            "specs/pillar-region.toml",
            "region-sac",
            "proofs/experiments/pillar-region/sac",
            vec![16],
        ),
    ] {
        let p = topocert::spec::load(Path::new(spec), &Default::default()).expect("spec");
        let init = topocert::kernel::policy::Init::of(&p).expect("an X_init prove partitions");
        let pol = RunPolicy::read(Path::new(dir)).expect("policy");
        for depth in depths {
            let opts = Options {
                max_depth: depth,
                ..Default::default()
            };
            let mut times = Vec::new();
            let mut checks = Vec::new();
            let mut last = None;
            for _ in 0..reps {
                let t = Instant::now();
                let proof = prove::prove_run(&p, &pol, &opts, &|_, _| {}).expect("prove");
                times.push(t.elapsed().as_secs_f64());
                // the checker's work: every proven piece bounded again
                let lp = Loop::new(&p, &pol.net).expect("loop");
                let t = Instant::now();
                for x in proof.pieces.iter().filter(|x| x.status == Status::Proven) {
                    lp.bound_starts(&init.starts(x.depth, x.index))
                        .expect("proven again");
                }
                checks.push(t.elapsed().as_secs_f64());
                last = Some(proof);
            }
            let proof = last.expect("a run");
            let med = |v: &mut Vec<f64>| {
                v.sort_by(f64::total_cmp);
                (v[v.len() / 2], v[0])
            };
            let (m, lo) = med(&mut times);
            let (cm, _) = med(&mut checks);
            println!(
                "{{\"policy\": \"{name}\", \"max_depth\": {depth}, \"fraction\": {:.6}, \"bounded\": {}, \"pieces\": {}, \"fails\": {}, \"undecided\": {}, \"median_s\": {m:.3}, \"min_s\": {lo:.3}, \"recheck_median_s\": {cm:.3}}}",
                proof.fraction,
                proof.bounded,
                proof.pieces.len(),
                proof.count(Status::Fails),
                proof.count(Status::Undecided)
            );
        }
    }
}
