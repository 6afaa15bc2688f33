//! The learning code against independent computations: loss gradients
//! against finite differences, the mixture density against numerical
//! integration, and checkpoint resume against an uninterrupted run.

use candle_core::{Device, Tensor, Var};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use topocert::rl::agent::{Batch, Targets, mixture_log_density};
use topocert::rl::{Agent, Algo, FwdKl, Hyper, Preset, Trainer};

const OBS: usize = 3;

fn tiny(algo: Algo) -> (Agent, Batch, ChaCha8Rng) {
    tiny_with(algo, FwdKl::Grid)
}

/// Paper hyper-parameters at a tiny size (8 wide, 2 layers, 2 components).
fn tiny_hyper() -> Hyper {
    Hyper {
        hidden: 8,
        layers: 2,
        components: 2,
        ..Hyper::preset(Preset::Paper)
    }
}

fn tiny_with(algo: Algo, fwd: FwdKl) -> (Agent, Batch, ChaCha8Rng) {
    let hyper = Hyper {
        fwd_kl_method: fwd,
        ..tiny_hyper()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let agent = Agent::new(algo, &hyper, OBS, 2, &mut rng, &Device::Cpu).expect("agent");
    let n = 6;
    let mut r = |k: usize| -> Vec<f32> { (0..k).map(|_| rng.random_range(-1.0..1.0)).collect() };
    let dev = Device::Cpu;
    let batch = Batch {
        obs: Tensor::from_vec(r(n * OBS), (n, OBS), &dev).expect("t"),
        act: Tensor::from_vec(r(n * 2), (n, 2), &dev).expect("t"),
        rew: r(n),
        next: Tensor::from_vec(r(n * OBS), (n, OBS), &dev).expect("t"),
        terminal: vec![0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
    };
    (agent, batch, ChaCha8Rng::seed_from_u64(5))
}

/// Central difference of `f` in entry `idx` of `var`.
fn fd(var: &Var, idx: usize, h: f32, f: &dyn Fn() -> f64) -> f64 {
    let base: Vec<f32> = var
        .as_tensor()
        .flatten_all()
        .expect("f")
        .to_vec1()
        .expect("v");
    let shape = var.as_tensor().shape().clone();
    let set = |delta: f32| {
        let mut v = base.clone();
        v[idx] += delta;
        var.set(&Tensor::from_vec(v, shape.clone(), &Device::Cpu).expect("t"))
            .expect("set");
    };
    set(h);
    let up = f();
    set(-h);
    let down = f();
    set(0.0);
    (up - down) / (2.0 * h as f64)
}

fn grad_at(grads: &candle_core::backprop::GradStore, var: &Var, idx: usize) -> f64 {
    let g: Vec<f32> = grads
        .get(var)
        .expect("gradient")
        .flatten_all()
        .expect("f")
        .to_vec1()
        .expect("v");
    g[idx] as f64
}

fn close(analytic: f64, numeric: f64, what: &str) {
    let tol = 2e-3 + 3e-2 * numeric.abs().max(analytic.abs());
    assert!(
        (analytic - numeric).abs() <= tol,
        "{what}: backprop {analytic} vs finite difference {numeric}"
    );
}

#[test]
fn actor_loss_gradient_matches_finite_differences() {
    for (algo, fwd) in [
        (Algo::Mupo, FwdKl::Grid),
        (Algo::Mupo, FwdKl::Langevin),
        (Algo::Sac, FwdKl::Grid),
        (Algo::Dsac, FwdKl::Grid),
    ] {
        let (agent, batch, _) = tiny_with(algo, fwd);
        let (k, n) = (agent.policy.k, batch.rew.len());
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let eps: Vec<f32> = (0..n * k * 2)
            .map(|_| rng.random_range(-1.5..1.5))
            .collect();
        let eps = Tensor::from_vec(eps, (n, k, 2), &Device::Cpu).expect("t");
        // iteration 0: the forward-KL term is at full weight for MUPO
        let loss = |r: &mut ChaCha8Rng| {
            agent
                .actor_loss(&batch, &eps, 0, r)
                .expect("loss")
                .loss
                .to_scalar::<f32>()
                .expect("s") as f64
        };
        let a = agent
            .actor_loss(&batch, &eps, 0, &mut ChaCha8Rng::seed_from_u64(1))
            .expect("loss");
        // MUPO's forward-KL term is active (and positive for an untrained
        // policy); the baselines have none
        assert_eq!(a.fwd_kl.is_some(), algo == Algo::Mupo);
        if let Some(f) = a.fwd_kl {
            assert!(f.is_finite() && f > 0.0, "{f}");
        }
        let grads = a.loss.backward().expect("backward");
        if fwd == FwdKl::Langevin {
            // Langevin chains start at the component means, so the target
            // moves with the policy's parameters while the loss treats it as
            // a constant (a stop-gradient target): finite differences of the
            // whole loss do not apply; the gradient must exist and be finite
            let g = grads
                .get(&agent.policy.sub.layers[0].weight)
                .expect("gradient");
            let v: Vec<f32> = g.flatten_all().expect("f").to_vec1().expect("v");
            assert!(v.iter().all(|x| x.is_finite()) && v.iter().any(|x| *x != 0.0));
            continue;
        }
        let mut vars = vec![("sub", agent.policy.sub.layers[0].weight.clone())];
        vars.push(("sub out", agent.policy.sub.layers[2].weight.clone()));
        if let Some(g) = &agent.policy.gate {
            vars.push(("gate", g.layers[1].weight.clone()));
        }
        for (name, var) in &vars {
            for idx in [0, 3, 7] {
                let num = fd(var, idx, 1e-2, &|| loss(&mut ChaCha8Rng::seed_from_u64(1)));
                close(
                    grad_at(&grads, var, idx),
                    num,
                    &format!("{} {fwd:?} actor loss, {name}[{idx}]", algo.name()),
                );
            }
        }
        // the critics are constants of the actor loss
        assert!(grads.get(&agent.critics.q[0].layers[0].weight).is_none());
    }
}

#[test]
fn critic_loss_gradient_matches_finite_differences() {
    for algo in [Algo::Dsac, Algo::Sac] {
        let (agent, batch, mut rng) = tiny(algo);
        let n = batch.rew.len();
        let t = agent.critic_targets(&batch, &mut rng).expect("targets");
        let mut ms = [None, None];
        let (loss, _) = agent.critic_loss(&batch, &t, &mut ms).expect("loss");
        let grads = loss.backward().expect("backward");
        let x = Tensor::cat(&[&batch.obs, &batch.act], 1).expect("cat");
        let outputs = |j: usize| -> (Vec<f64>, Vec<f64>) {
            let (q, s) = agent.critics.eval(j, false, &x, true).expect("eval");
            let q: Vec<f32> = q.to_vec1().expect("v");
            let s: Vec<f32> = match s {
                Some(s) => s.to_vec1().expect("v"),
                None => vec![0.0; q.len()],
            };
            (
                q.iter().map(|&v| v as f64).collect(),
                s.iter().map(|&v| v as f64).collect(),
            )
        };
        // the objective whose gradient DSAC-T's surrogate is, with the
        // detached quantities frozen at the current parameters
        let frozen: Vec<(Vec<f64>, Vec<f64>)> = (0..2).map(outputs).collect();
        let objective = |t: &Targets| -> f64 {
            let mut total = 0.0;
            for (j, (q0, s0)) in frozen.iter().enumerate() {
                let (q, s) = outputs(j);
                if algo == Algo::Sac {
                    let w = if agent.hyper.sac_half_mse { 0.5 } else { 1.0 };
                    total += w * (0..n).map(|i| (q[i] - t.y[i]).powi(2)).sum::<f64>() / n as f64;
                    continue;
                }
                let m = ms[j].expect("running std");
                let b = 0.1;
                let mut sum = 0.0;
                for i in 0..n {
                    let yb = q0[i] + (t.y_sample[i] - q0[i]).clamp(-3.0 * m, 3.0 * m);
                    sum += (t.y[i] - q[i]).powi(2) / (2.0 * (s0[i] * s0[i] + b))
                        - ((q0[i] - yb).powi(2) * s[i] - s[i].powi(3) / 3.0) / (s0[i].powi(3) + b);
                }
                total += (m * m + b) * sum / n as f64;
            }
            total
        };
        for j in 0..2 {
            let mut nets = vec![("mean", &agent.critics.q[j])];
            if let Some(l) = &agent.critics.log_std {
                nets.push(("log std", &l[j]));
            }
            for (what, net) in nets {
                for (li, idx) in [(0usize, 1usize), (1, 5), (2, 0)] {
                    let var = net.layers[li].weight.clone();
                    let num = fd(&var, idx, 1e-2, &|| objective(&t));
                    close(
                        grad_at(&grads, &var, idx),
                        num,
                        &format!("{} critic {j} {what} layer {li}[{idx}]", algo.name()),
                    );
                }
            }
        }
        // the paper preset's distributional critics are split in two networks
        assert_eq!(agent.critics.log_std.is_some(), algo != Algo::Sac);
    }
}

#[test]
fn mixture_density_integrates_to_one() {
    let g = [0.3f32, 0.7];
    let mean = [0.2f32, -0.3, -0.5, 0.4];
    let log_std = [-1.0f32, -0.7, -0.5, -1.2];
    // midpoint rule over the action square (-1, 1)^2
    let m = 600;
    let h = 2.0 / m as f64;
    let mut total = 0.0;
    for i in 0..m {
        for j in 0..m {
            let a = [-1.0 + (i as f64 + 0.5) * h, -1.0 + (j as f64 + 0.5) * h];
            let z = [a[0].atanh(), a[1].atanh()];
            total += mixture_log_density(&g, &mean, &log_std, &z).exp() * h * h;
        }
    }
    assert!((total - 1.0).abs() < 2e-3, "integral {total}");
    // one component with gate 1 is the squashed Gaussian
    let one = mixture_log_density(&[1.0], &[0.0, 0.0], &[0.0, 0.0], &[0.0, 0.0]);
    assert!((one - (-(2.0 * std::f64::consts::PI).ln())).abs() < 1e-12);
}

fn ring_trainer() -> Trainer {
    let p = topocert::spec::load(Path::new("specs/ring.toml"), &Default::default()).expect("spec");
    let hyper = Hyper {
        iterations: 40,
        envs: 4,
        batch: 16,
        buffer: 500,
        warmup: 48,
        hidden: 16,
        layers: 1,
        eval_every: 1000,
        eval_starts: 3,
        checkpoint_every: 1000,
        // syncs of the behaviour policy at 7, 14 (saved), 21, 28, 35
        sync_every: 7,
        ..Hyper::preset(Preset::Paper)
    };
    Trainer::new(&p, Algo::Mupo, hyper, 7, 1, "test", None).expect("trainer")
}

fn tensors(t: &Trainer) -> Vec<(String, Vec<f32>)> {
    Trainer::network_tensors(&t.agent)
        .into_iter()
        .map(|(k, v)| (k, v.flatten_all().expect("f").to_vec1().expect("v")))
        .collect()
}

#[test]
fn resume_continues_exactly_where_the_run_stopped() {
    let mut straight = ring_trainer();
    for _ in 0..40 {
        straight.iterate().expect("iterate");
    }
    let dir = tempfile::tempdir().expect("tmp");
    let mut first = ring_trainer();
    for _ in 0..20 {
        first.iterate().expect("iterate");
    }
    first.save(dir.path()).expect("save");
    let before = tensors(&first);
    drop(first);
    let p = topocert::spec::load(Path::new("specs/ring.toml"), &Default::default()).expect("spec");
    let mut resumed = Trainer::resume(dir.path(), &p).expect("resume");
    // the round trip restores every tensor bit for bit
    assert_eq!(tensors(&resumed), before);
    assert_eq!(resumed.iteration, 20);
    for _ in 0..20 {
        resumed.iterate().expect("iterate");
    }
    assert!(
        straight.agent.updates > 0,
        "the test must reach the updates"
    );
    assert_eq!(resumed.agent.updates, straight.agent.updates);
    assert_eq!(resumed.agent.log_alpha, straight.agent.log_alpha);
    assert_eq!(resumed.env_steps, straight.env_steps);
    assert_eq!(tensors(&resumed), tensors(&straight));
    let behaviour = |t: &Trainer| -> (Vec<(String, Vec<f32>)>, u64) {
        let (b, at) = t.behaviour.as_ref().expect("behaviour policy");
        let named = b
            .named("b")
            .into_iter()
            .map(|(k, v)| (k, v.flatten_all().expect("f").to_vec1().expect("v")))
            .collect();
        (named, *at)
    };
    assert_eq!(behaviour(&resumed), behaviour(&straight));
    assert_eq!(behaviour(&straight).1, 35);
    // a different spec is refused
    let other =
        topocert::spec::load(Path::new("specs/bypass.toml"), &Default::default()).expect("spec");
    let e = Trainer::resume(dir.path(), &other).err().expect("refused");
    assert!(e.to_string().contains("different spec"), "{e}");
}

#[test]
fn a_non_finite_loss_stops_training_with_a_clear_error() {
    let mut t = ring_trainer();
    // fill the buffer past warm-up, then poison one critic weight
    while t.agent.updates == 0 {
        t.iterate().expect("iterate");
    }
    let w = &t.agent.critics.q[0].layers[0].weight;
    let poisoned = Tensor::full(f32::NAN, w.shape(), &Device::Cpu).expect("t");
    w.set(&poisoned).expect("set");
    let e = t.iterate().expect_err("must stop");
    let msg = e.to_string();
    assert!(
        msg.contains("not finite") && msg.contains("critic loss"),
        "{msg}"
    );
}

#[test]
fn component_spread_starts_the_mixture_components_apart() {
    let build = |spread: f64| {
        let hyper = Hyper {
            component_spread: spread,
            ..tiny_hyper()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        Agent::new(Algo::Mupo, &hyper, OBS, 2, &mut rng, &Device::Cpu).expect("agent")
    };
    let (plain, spread) = (build(0.0), build(1.5));
    let obs = Tensor::from_vec(
        vec![0.3f32, -0.7, 0.1, 0.9, 0.0, -0.2],
        (2, OBS),
        &Device::Cpu,
    )
    .expect("t");
    let (g0, m0, s0) = plain.policy.numbers(&obs).expect("numbers");
    let (g1, m1, s1) = spread.policy.numbers(&obs).expect("numbers");
    // the gate and the spreads are untouched, only the means move
    assert_eq!(g0, g1);
    assert_eq!(s0, s1);
    for row in 0..2 {
        for (c, sign) in [(0usize, -1.0f32), (1, 1.0)] {
            let i = (row * 2 + c) * 2;
            // component 0 at angle pi, component 1 at 2 pi: -r and +r on
            // the first action, 0 on the second
            assert!((m1[i] - m0[i] - sign * 1.5).abs() < 1e-5, "{row} {c}");
            assert!((m1[i + 1] - m0[i + 1]).abs() < 1e-5, "{row} {c}");
        }
    }
}

/// The Bypass with short episodes (5 steps), so cars are drawn mid-run.
fn bypass_problem() -> topocert::spec::Problem {
    let mut p =
        topocert::spec::load(Path::new("specs/bypass.toml"), &Default::default()).expect("spec");
    p.train
        .as_mut()
        .expect("train")
        .ints
        .push(("episode_steps".into(), 5));
    p
}

fn bypass_trainer(p: &topocert::spec::Problem) -> Trainer {
    let hyper = Hyper {
        iterations: 30,
        envs: 3,
        batch: 8,
        buffer: 200,
        warmup: 24,
        hidden: 8,
        layers: 1,
        eval_every: 1000,
        eval_starts: 4,
        checkpoint_every: 1000,
        sync_every: 7,
        ..Hyper::preset(Preset::Paper)
    };
    Trainer::new(p, Algo::Mupo, hyper, 3, 1, "test", None).expect("trainer")
}

#[test]
fn bypass_car_draws_are_deterministic_and_survive_resume() {
    let p = bypass_problem();
    let mut straight = bypass_trainer(&p);
    let mut cars = Vec::new();
    for _ in 0..30 {
        straight.iterate().expect("iterate");
        cars.extend(straight_cars(&straight));
    }
    // drawn per episode in [10, 25] ahead of the start at x = 0
    assert!(straight.episodes >= 15);
    assert!(cars.iter().all(|c| (10.0..=25.0).contains(c)), "{cars:?}");
    let distinct = {
        let mut c = cars.clone();
        c.sort_by(f64::total_cmp);
        c.dedup();
        c.len()
    };
    assert!(distinct >= 10, "{distinct}");
    // evaluation draws from its own stream: the same summary twice, and
    // the training stream does not move
    let e1 = straight.evaluate().expect("eval");
    let e2 = straight.evaluate().expect("eval");
    assert_eq!(e1, e2);
    let dir = tempfile::tempdir().expect("tmp");
    let mut first = bypass_trainer(&p);
    for _ in 0..13 {
        first.iterate().expect("iterate");
    }
    first.evaluate().expect("eval");
    first.save(dir.path()).expect("save");
    let mut resumed = Trainer::resume(dir.path(), &p).expect("resume");
    for _ in 13..30 {
        resumed.iterate().expect("iterate");
    }
    assert_eq!(straight_cars(&resumed), straight_cars(&straight));
    assert_eq!(tensors(&resumed), tensors(&straight));
    assert_eq!(resumed.episodes, straight.episodes);
}

/// Where each running episode parks the car.
fn straight_cars(t: &Trainer) -> Vec<f64> {
    t.env_states()
        .iter()
        .map(|s| s.car_x.expect("a drawn car"))
        .collect()
}

#[test]
fn a_run_logs_evaluates_and_checkpoints_on_its_schedule() {
    use topocert::rl::run::{EVAL_HEADER, Progress, TRAIN_HEADER, run};
    let mut t = ring_trainer();
    t.config.hyper.iterations = 250;
    t.config.hyper.eval_every = 120;
    t.config.hyper.checkpoint_every = 200;
    let dir = tempfile::tempdir().expect("tmp");
    let (mut logs, mut evals) = (Vec::new(), Vec::new());
    // on a pool of its own: the other tests of this binary train on the
    // global pool at the same time, and flush there while they do
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("pool");
    let summary = pool
        .install(|| {
            run(&mut t, dir.path(), &mut |p| match p {
                Progress::Log {
                    iteration,
                    ms_per_update,
                    ..
                } => logs.push((iteration, ms_per_update)),
                Progress::Eval { iteration, .. } => evals.push(iteration),
            })
        })
        .expect("run");
    // training flushed subnormals; what runs after it (the verifier, the
    // checker) does not, here or on the pool's threads
    assert!(t.config.hyper.flush_denormals);
    assert!(!topocert::rl::fpu::flushing_denormals());
    assert!(
        pool.broadcast(|_| topocert::rl::fpu::flushing_denormals())
            .iter()
            .all(|&f| !f)
    );
    let its: Vec<u64> = logs.iter().map(|l| l.0).collect();
    assert_eq!(its, [100, 200, 250], "every 100 iterations and at the end");
    assert!(logs.iter().all(|l| l.1 > 0.0), "update times measured");
    assert_eq!(evals, [120, 240, 250]);
    assert_eq!(summary.iterations, 250);
    assert_eq!(summary.env_steps, 250 * 4);
    assert!(summary.median_ms_per_update > 0.0);
    // the logs on disk: a header, then the rows (eval.csv starts at 0)
    let rows = |name: &str| -> Vec<String> {
        std::fs::read_to_string(dir.path().join(name))
            .expect("csv")
            .lines()
            .map(String::from)
            .collect()
    };
    let train = rows("train.csv");
    assert_eq!(train[0], TRAIN_HEADER);
    let first: Vec<&str> = train[1..]
        .iter()
        .map(|l| &l[..l.find(',').unwrap_or(0)])
        .collect();
    assert_eq!(first, ["100", "200", "250"]);
    let eval = rows("eval.csv");
    assert_eq!(eval[0], EVAL_HEADER);
    let first: Vec<&str> = eval[1..]
        .iter()
        .map(|l| &l[..l.find(',').unwrap_or(0)])
        .collect();
    assert_eq!(first, ["0", "120", "240", "250"]);
    // the last checkpoint is the end
    let run_json =
        std::fs::read_to_string(dir.path().join("checkpoint/run.json")).expect("run.json");
    let v: serde_json::Value = serde_json::from_str(&run_json).expect("json");
    assert_eq!(v["progress"]["iteration"], 250, "{}", v["progress"]);
}

/// A trainer on the pillar spec whose goal strip covers the starts: every
/// evaluation of every policy is safe and at the goal.
fn converging_trainer(hyper: Hyper) -> (Trainer, topocert::spec::Problem) {
    let text = std::fs::read_to_string("tests/data/pass-pillar.toml").expect("spec");
    let at_starts = text.replace("center = [12.0, 0.0]", "center = [0.0, 0.0]");
    assert_ne!(text, at_starts);
    let p = topocert::spec::load_bytes(
        Path::new("tests/data/goal-at-starts.toml"),
        at_starts.as_bytes(),
        &Default::default(),
    )
    .expect("spec");
    let t = Trainer::new(&p, Algo::Mupo, hyper, 3, 1, "test", None).expect("trainer");
    (t, p)
}

fn small(iterations: u64, eval_every: u64) -> Hyper {
    Hyper {
        iterations,
        envs: 4,
        batch: 16,
        buffer: 500,
        warmup: 48,
        hidden: 16,
        layers: 1,
        eval_every,
        eval_starts: 3,
        checkpoint_every: 1000,
        ..Hyper::preset(Preset::Quick)
    }
}

#[test]
fn a_run_stops_once_its_evaluations_converge_and_resumes_stopped() {
    use topocert::rl::run::{read_evals, run};
    let hyper = Hyper {
        stop_after_ok_evals: 3,
        ..small(1000, 50)
    };
    let (mut t, p) = converging_trainer(hyper);
    let dir = tempfile::tempdir().expect("tmp");
    let summary = run(&mut t, dir.path(), &mut |_| {}).expect("run");
    // evaluations at 0, 50 and 100 are all safe and at the goal: the third
    // one stops the run, which checkpoints where it stopped
    assert!(summary.converged);
    assert_eq!(summary.iterations, 100);
    let its: Vec<u64> = read_evals(dir.path()).iter().map(|e| e.iteration).collect();
    assert_eq!(its, [0, 50, 100]);
    let mut again = Trainer::resume(dir.path(), &p).expect("resume");
    assert_eq!(again.iteration, 100);
    let resumed = run(&mut again, dir.path(), &mut |_| {}).expect("run");
    assert!(resumed.converged);
    assert_eq!(resumed.iterations, 100, "a converged run trains no further");
    assert_eq!(read_evals(dir.path()).len(), 3);
}

#[test]
fn a_run_keeps_its_best_policy_by_evaluation() {
    use topocert::rl::run::{better, read_evals, run};
    use topocert::rl::train::read_run;
    // the ring at 250 iterations: evaluations at 60, 120, ..., 240 and 250
    // that differ; best/ holds the best of them by `better`
    let mut t = ring_trainer();
    t.config.hyper.iterations = 250;
    t.config.hyper.eval_every = 60;
    t.config.hyper.keep_best = true;
    let dir = tempfile::tempdir().expect("tmp");
    let summary = run(&mut t, dir.path(), &mut |_| {}).expect("run");
    assert!(!summary.converged, "no stopping rule");
    let evals = read_evals(dir.path());
    assert_eq!(evals.len(), 6);
    let mut want = evals[1].clone();
    for e in &evals[2..] {
        if better(e, &want) {
            want = e.clone();
        }
    }
    let kept = read_run(&dir.path().join("best")).expect("best/run.json");
    let got = kept.progress.last_eval.expect("best eval");
    assert_eq!(got.iteration, want.iteration);
    assert_eq!(kept.progress.iteration, want.iteration);
    assert!(
        (got.mean_return - want.mean_return).abs() < 1e-4,
        "{got:?} {want:?}"
    );
    assert_eq!(summary.best.map(|b| b.iteration), Some(want.iteration));
    // the returns differ, so the choice is a real one
    assert!(evals[1..].iter().any(|e| e.mean_return != want.mean_return));
    // and the kept policy loads and acts
    let p = topocert::spec::load(Path::new("specs/ring.toml"), &Default::default()).expect("spec");
    let l = topocert::rl::train::load_policy(&dir.path().join("best"), &p).expect("load");
    assert_eq!(l.run.progress.iteration, want.iteration);
}

#[test]
fn convergence_estimates_the_budget_from_the_curve() {
    use topocert::rl::run::convergence;
    use topocert::rl::train::EvalSummary;
    let e = |iteration, goal_rate, safe_rate| EvalSummary {
        iteration,
        mean_return: 0.0,
        worst_h: 0.0,
        goal_rate,
        safe_rate,
    };
    // two ok evaluations of five: three more, 100 apart
    let ok = [e(800, 0.5, 1.0), e(900, 1.0, 1.0), e(1000, 1.0, 1.0)];
    let c = convergence(&ok, 5, 100);
    assert_eq!((c.streak, c.needed, c.converged), (2, 5, false));
    assert_eq!(c.estimate, Some(1300));
    assert!(convergence(&ok, 2, 100).converged);
    // never ok, the score rising 0.1 per 100 iterations over the last
    // half: from 0.6 at 1000 it reaches 1 at 1400, then 3 more evaluations
    let rising: Vec<EvalSummary> = (0..=10u64)
        .map(|i| e(100 * i, (0.1 * i as f64 - 0.4).max(0.0), 1.0))
        .collect();
    let c = convergence(&rising, 3, 100);
    assert_eq!(c.streak, 0);
    let est = c.estimate.expect("an estimate");
    assert!((1700..=1701).contains(&est), "{est}");
    // a flat curve gives no estimate
    let flat: Vec<EvalSummary> = (0..10).map(|i| e(100 * i, 0.3, 1.0)).collect();
    assert_eq!(convergence(&flat, 3, 100).estimate, None);
}

/// The Bypass spec (its `[train]` is the last section) with extra `[train]`
/// lines, loaded and validated as a spec file.
fn bypass_with(extra: &str) -> topocert::spec::Problem {
    let text = std::fs::read_to_string("specs/bypass.toml").expect("spec") + extra;
    topocert::spec::load_bytes(
        Path::new("bypass-margin.toml"),
        text.as_bytes(),
        &Default::default(),
    )
    .expect("spec")
}

#[test]
fn the_configured_constraint_margin_reaches_the_simulators_penalty() {
    use topocert::sim::{Mode, State};
    let p = bypass_with("constraint_margin = 0.3\n");
    let mut hyper = small(20, 1000);
    hyper.apply_train(p.train.as_ref().expect("train"));
    assert_eq!(hyper.constraint_margin, 0.3);
    let t = Trainer::new(&p, Algo::Mupo, hyper, 3, 1, "test", None).expect("trainer");
    assert_eq!(t.config.hyper.constraint_margin, 0.3);
    assert_eq!(t.sim.constraint_margin(), 0.3);
    // on the reference at x = 4.2, 3 m/s, heading 0, behind the car at
    // x = 10: h = 2 sqrt(2) - 3 = -0.172 before the step, inside the
    // margin 0.3 and outside the published 0.1; the reward without the
    // penalty is exactly 0.5 (no deviation from the reference, no action)
    let at = State {
        x: [4.2, 0.0, 0.0, 3.0, 0.0, 0.0],
        t: 0,
        anchor: 4.2,
        car_x: None,
    };
    let step = |t: &Trainer, mode| t.sim.step(&mut at.clone(), [0.0, 0.0], mode);
    assert_eq!(step(&t, Mode::Train).reward, 0.5 - 10.0);
    assert_eq!(step(&t, Mode::Eval).reward, 0.5);
    // the same step under the default margin is not penalized
    let plain = bypass_with("");
    let mut h = small(20, 1000);
    h.apply_train(plain.train.as_ref().expect("train"));
    assert_eq!(h.constraint_margin, 0.1);
    let d = Trainer::new(&plain, Algo::Mupo, h, 3, 1, "test", None).expect("trainer");
    assert_eq!(d.sim.constraint_margin(), 0.1);
    assert_eq!(step(&d, Mode::Train).reward, 0.5);
    // run.json records it, and a resumed run's simulator has it
    let dir = tempfile::tempdir().expect("tmp");
    t.save(dir.path()).expect("save");
    let run: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("checkpoint/run.json")).expect("run.json"),
    )
    .expect("json");
    assert_eq!(run["config"]["hyper"]["constraint_margin"], 0.3);
    let resumed = Trainer::resume(dir.path(), &p).expect("resume");
    assert_eq!(resumed.sim.constraint_margin(), 0.3);
    assert_eq!(step(&resumed, Mode::Train).reward, 0.5 - 10.0);
    // validated in the spec: a negative margin is refused, with its key
    let text =
        std::fs::read_to_string("specs/bypass.toml").expect("spec") + "constraint_margin = -0.1\n";
    let e = topocert::spec::load_bytes(Path::new("bad.toml"), text.as_bytes(), &Default::default())
        .expect_err("refused");
    let topocert::spec::SpecError::Invalid { problems, .. } = e else {
        panic!("{e:?}")
    };
    assert_eq!(problems.len(), 1);
    assert_eq!(
        (problems[0].key.as_str(), problems[0].message.as_str()),
        ("train.constraint_margin", "invalid value -0.1")
    );
}

#[test]
fn a_latched_gate_runs_the_agents_components_and_keeps_its_mode() {
    use topocert::rl::train::{GateRule, WithGate, mode_changes};
    // an untrained mixture without the published blend: its deterministic
    // action is the argmax component's mean, which hysteresis:0 also takes
    let p = topocert::spec::load(
        Path::new("tests/data/pass-pillar.toml"),
        &Default::default(),
    )
    .expect("spec");
    let hyper = Hyper {
        mode_blend: None,
        components: 3,
        ..small(20, 1000)
    };
    let t = Trainer::new(&p, Algo::Mupo, hyper, 3, 1, "test", None).expect("trainer");
    let starts: Vec<[f64; 2]> = (0..9).map(|i| [0.0, -2.0 + 0.5 * i as f64]).collect();
    use topocert::rl::rollouts;
    let blend = rollouts(&t.sim, &t.agent, &starts, true).expect("rollouts");
    let changes: Vec<usize> = blend
        .iter()
        .map(|r| mode_changes(r.trace.as_ref().expect("trace")).count())
        .collect();
    // the untrained gate changes mode along these trajectories (once each on
    // this machine; the count rests on gemm's rounding), so the latch below
    // has something to hold
    assert!(changes.iter().sum::<usize>() > 0, "{changes:?}");
    let zero = WithGate::new(&t.agent, GateRule::Hysteresis { eps: 0.0 });
    assert_eq!(
        rollouts(&t.sim, &zero, &starts, true).expect("rollouts"),
        blend
    );
    // the gate's weights are probabilities, each component's action in [-1, 1]
    let od = t.sim.obs_dim();
    let mut obs = vec![0f32; 2 * od];
    t.sim.observe(&t.sim.reset(starts[0]), &mut obs[..od]);
    t.sim.observe(&t.sim.reset(starts[8]), &mut obs[od..]);
    use topocert::rl::train::Controller;
    let c = t
        .agent
        .components(&obs, 2)
        .expect("components")
        .expect("a gate");
    assert_eq!((c.k, c.weights.len(), c.actions.len()), (3, 6, 6));
    for row in c.weights.chunks(3) {
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-6, "{row:?}");
    }
    assert!(c.actions.iter().flatten().all(|a| a.abs() <= 1.0));
    // a margin the weights can never exceed: one mode along each trajectory,
    // the argmax at t = 0
    let stuck = WithGate::new(&t.agent, GateRule::Hysteresis { eps: 0.999 });
    for (r, b) in rollouts(&t.sim, &stuck, &starts, true)
        .expect("rollouts")
        .iter()
        .zip(&blend)
    {
        let tr = r.trace.as_ref().expect("trace");
        assert_eq!(mode_changes(tr).count(), 0);
        assert_eq!(r.first_mode, b.first_mode);
        assert!(tr.iter().all(|s| s.mode == r.first_mode));
    }
}

#[test]
fn a_warm_start_continues_the_networks_with_its_start_mixture_and_resumes_exactly() {
    use topocert::rl::starts::StartMix;
    use topocert::rl::train::Continuation;
    let p = topocert::spec::load(Path::new("specs/ring.toml"), &Default::default()).expect("spec");
    let mut src = ring_trainer();
    for _ in 0..40 {
        src.iterate().expect("iterate");
    }
    let with_state = tempfile::tempdir().expect("tmp");
    src.save(with_state.path()).expect("save");
    // a committed run as the paper-size ones are: no state.safetensors
    let without = tempfile::tempdir().expect("tmp");
    src.save(without.path()).expect("save");
    std::fs::remove_file(without.path().join("checkpoint/state.safetensors")).expect("rm");
    let focus = topocert::sim::even_starts(src.sim.init(), 1)[0];
    let mix = StartMix {
        share: 0.5,
        radius: 0.3,
        focus: vec![focus],
    };
    let c = Continuation {
        iterations: 40,
        seed: 8,
        threads: 1,
        starts: Some(mix.clone()),
        warmup: 60,
    };
    // without state: the networks and temperature, fresh optimizers, an
    // empty buffer that the loaded policy refills for 60 transitions
    let mut w = Trainer::warm_start(&p, without.path(), &c).expect("warm start");
    assert_eq!(tensors(&w), tensors(&src));
    assert_eq!(w.agent.log_alpha, src.agent.log_alpha);
    assert_eq!((w.replay.len, w.agent.policy_opt.step), (0, 0));
    let ws = w.config.warm_start.clone().expect("recorded");
    assert!(!ws.state_restored);
    assert_eq!((ws.warmup, ws.from_iteration), (60, 40));
    assert_eq!(w.config.starts.as_ref(), Some(&mix));
    let h = &w.config.hyper;
    assert_eq!(
        (h.lr, h.fwd_kl, h.iterations),
        (src.config.hyper.lr_final, 0.0, 40)
    );
    assert!(h.warmup_policy && !h.keep_best && h.stop_after_ok_evals == 0);
    // 4 environments: 60 transitions after 15 iterations, then updates
    for i in 0..20 {
        let s = w.iterate().expect("iterate");
        assert_eq!(s.losses.is_some(), i >= 14, "iteration {i}");
    }
    // with state: the optimizer moments and the replay buffer come along
    let r = Trainer::warm_start(&p, with_state.path(), &c).expect("warm start");
    assert!(r.config.warm_start.as_ref().expect("ws").state_restored);
    assert_eq!(r.replay.len, src.replay.len);
    assert_eq!(r.agent.policy_opt.step, src.agent.policy_opt.step);
    // resume of a warm-started run is bit for bit, its mixture restored
    let mut straight = Trainer::warm_start(&p, without.path(), &c).expect("warm start");
    for _ in 0..40 {
        straight.iterate().expect("iterate");
    }
    let mut half = Trainer::warm_start(&p, without.path(), &c).expect("warm start");
    for _ in 0..20 {
        half.iterate().expect("iterate");
    }
    let d = tempfile::tempdir().expect("tmp");
    half.save(d.path()).expect("save");
    let run: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.path().join("checkpoint/run.json")).expect("run"),
    )
    .expect("json");
    assert_eq!(run["config"]["starts"]["share"], 0.5);
    assert_eq!(run["config"]["warm_start"]["state_restored"], false);
    let mut resumed = Trainer::resume(d.path(), &p).expect("resume");
    assert_eq!(resumed.config.starts.as_ref(), Some(&mix));
    assert_eq!(resumed.config.warm_start, Some(ws));
    for _ in 0..20 {
        resumed.iterate().expect("iterate");
    }
    assert!(straight.agent.updates > 0);
    assert_eq!(tensors(&resumed), tensors(&straight));
    assert_eq!(resumed.env_steps, straight.env_steps);
    // a mixture off X_init is refused with the reason
    let bad = Continuation {
        starts: Some(StartMix {
            focus: vec![[focus[0] + 5.0, focus[1]]],
            ..mix
        }),
        ..c
    };
    let e = Trainer::warm_start(&p, without.path(), &bad)
        .err()
        .expect("refused");
    assert!(e.to_string().contains("outside X_init"), "{e}");
}
