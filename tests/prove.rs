//! `prove`: the committed pillar-point policies (MUPO proven everywhere,
//! SAC failing where the verifier says a continuous policy must), the
//! policy certificate and each way it can lie, the bound against act's own
//! rollouts sampled inside pieces, the f32 network against act's, and a
//! constant action whose reach sets have a closed form.

mod common;
use common::{Tamper, assert_tampering_caught, root, topocert, topocert_in};
use std::path::Path;
use topocert::kernel::policy::affine::{Af, NS_POINT};
use topocert::kernel::policy::net::{GELU_F32_ABS, GELU_F32_REL, gelu64};
use topocert::kernel::policy::{Loop, Policy, PolicyNet};
use topocert::rl::rollouts;
use topocert::rl::train::{Controller, load_policy_on};

const SPEC: &str = "specs/pillar-point.toml";
const MUPO: &str = "proofs/experiments/pillar-point-default/mupo";
const SAC: &str = "proofs/experiments/pillar-point-default/sac";

fn problem() -> topocert::spec::Problem {
    topocert::spec::load(&root().join(SPEC), &Default::default()).expect("spec")
}

fn net_of(run: &str) -> PolicyNet {
    common::policy_net(run)
}

fn prove_json(run: &str, extra: &[&str]) -> (i32, serde_json::Value) {
    let mut args = vec!["prove", SPEC, "--policy", run, "--json", "-"];
    args.extend_from_slice(extra);
    let r = topocert(&args);
    // with `--json -` stdout is the document alone; the summary goes to stderr
    assert!(r.stderr.contains("proved on"), "{}", r.stderr);
    (
        r.code,
        serde_json::from_str(&r.stdout).expect("stdout is one JSON document"),
    )
}

#[test]
fn the_pillar_point_mupo_is_proven_from_every_start_and_check_accepts_it() {
    let dir = tempfile::tempdir().expect("tmp");
    let cert = dir.path().join("mupo.cert.json");
    let r = topocert(&[
        "prove",
        SPEC,
        "--policy",
        MUPO,
        "--cert",
        cert.to_str().expect("utf8"),
    ]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    assert!(
        r.stdout.contains("proved on 100.0000% of X_init"),
        "{}",
        r.stdout
    );
    let c = topocert_in(dir.path(), &["check", "mupo.cert.json", "--json", "-"]);
    assert_eq!(c.code, 0, "{}", c.stdout);
    let v: serde_json::Value = serde_json::from_str(&c.stdout).expect("json");
    assert_eq!(v["valid"], true);
    assert_eq!(v["verdict"], "proved");
    assert_eq!(v["verdict_verified"], true);
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cert).expect("cert")).expect("json");
    assert_eq!(doc["schema_version"], 4);
    assert_eq!(doc["policy"]["gate"], "argmax");
    assert_eq!(doc["claims"][0]["fraction"], 1.0);
    assert_eq!(doc["claims"][0]["steps"], 33);
    // the same pieces whatever the thread count
    let (c1, d1) = prove_json(MUPO, &["--threads", "1"]);
    let (c2, d2) = prove_json(MUPO, &["--threads", "2"]);
    assert_eq!((c1, c2), (0, 0));
    assert_eq!(d1["pieces"], d2["pieces"]);
}

/// Every lie a policy certificate can tell is refused, naming what fails.
#[test]
fn check_rejects_every_tampered_policy_certificate() {
    let dir = tempfile::tempdir().expect("tmp");
    let cert = dir.path().join("mupo.cert.json");
    let r = topocert(&[
        "prove",
        SPEC,
        "--policy",
        MUPO,
        "--cert",
        cert.to_str().expect("utf8"),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cert).expect("cert")).expect("json");
    let n = v["claims"][0]["pieces"].as_array().expect("pieces").len();
    assert!(n > 16, "{n} pieces");
    let id = "pieces-proven";
    let mut cases: Vec<Tamper> = common::policy_cert_tampers();
    cases.extend::<Vec<Tamper>>(vec![
        // a piece missing from the partition, the fraction kept
        (
            id,
            Box::new(|v| {
                v["claims"][0]["pieces"].as_array_mut().unwrap().remove(0);
                v["claims"][0]["goal_boxes"]
                    .as_array_mut()
                    .unwrap()
                    .remove(0);
            }),
        ),
        // a piece missing, the fraction adjusted: then the verdict lies
        (
            "verdict",
            Box::new(|v| {
                let p = v["claims"][0]["pieces"].as_array_mut().unwrap().remove(0);
                v["claims"][0]["goal_boxes"]
                    .as_array_mut()
                    .unwrap()
                    .remove(0);
                let d = p[0].as_u64().unwrap();
                let f = 1.0 - 0.5f64.powi(d as i32);
                v["claims"][0]["fraction"] = f.into();
            }),
        ),
        // a piece beyond the deepest depth, and one out of range
        (
            id,
            Box::new(|v| v["claims"][0]["pieces"][0] = serde_json::json!([31, 0])),
        ),
        (
            id,
            Box::new(|v| v["claims"][0]["pieces"][0] = serde_json::json!([4, 16])),
        ),
        // a wrong step count
        (id, Box::new(|v| v["claims"][0]["steps"] = 32.into())),
        // a fraction that is not the pieces'
        (id, Box::new(|v| v["claims"][0]["fraction"] = 0.5.into())),
        // another policy file (another run file and gate rule: the shared
        // cases)
        (
            "policy",
            Box::new(|v| v["policy"]["tensors"]["sha256"] = "00".into()),
        ),
        // a verdict the pieces do not give, or with a reason
        ("verdict", Box::new(|v| v["verdict"] = "partial".into())),
        (
            "verdict",
            Box::new(|v| v["verdict"] = "continuous-infeasible".into()),
        ),
        ("verdict", Box::new(|v| v["reason"] = "theorem-2".into())),
        // a policy claim in a certificate of an older schema
        (id, Box::new(|v| v["schema_version"] = 2.into())),
        // the policy's claims without its policy, or a second claim
        (
            "claims",
            Box::new(|v| {
                let c = v["claims"][0].clone();
                v["claims"].as_array_mut().unwrap().push(c);
            }),
        ),
        ("tolerance", Box::new(|v| v["tolerance"] = 0.0.into())),
    ]);
    assert_tampering_caught(dir.path(), &v, &cases);
    // without its policy the certificate is not a policy certificate at all
    let mut w = v.clone();
    w.as_object_mut().unwrap().remove("policy");
    std::fs::write(dir.path().join("np.cert.json"), w.to_string()).expect("write");
    let r = topocert_in(dir.path(), &["check", "np.cert.json"]);
    assert_ne!(r.code, 0, "{}", r.stdout);
}

#[test]
fn the_pillar_point_sac_fails_where_certified_and_is_never_proven_there() {
    let (code, doc) = prove_json(SAC, &["--max-depth", "20"]);
    assert_eq!(code, 1, "a failing start was found");
    let f = doc["fraction"].as_f64().expect("fraction");
    // class-disjoint: proving all of X_init would contradict the verifier
    assert!(f < 1.0 && f > 0.999, "{f}");
    let y = |s: f64| -2.0 + 4.0 * s;
    let pieces = doc["pieces"].as_array().expect("pieces");
    let unproven: Vec<(f64, f64)> = pieces
        .iter()
        .filter(|p| p["status"] != "proven")
        .map(|p| {
            (
                y(p["s"][0].as_f64().unwrap()),
                y(p["s"][1].as_f64().unwrap()),
            )
        })
        .collect();
    let lo = unproven.iter().map(|u| u.0).fold(f64::INFINITY, f64::min);
    let hi = unproven
        .iter()
        .map(|u| u.1)
        .fold(f64::NEG_INFINITY, f64::max);
    // the band SAC fails from (measured by act: [-0.13330, -0.13102])
    // with at most 1.5e-4 undecided on either side
    assert!(lo < -0.1333 && lo > -0.1335, "{lo}");
    assert!(hi > -0.1310 && hi < -0.1307, "{hi}");
    // every failing piece's start fails under act's own code
    let fails: Vec<&serde_json::Value> = pieces.iter().filter(|p| p["status"] == "fails").collect();
    assert!(fails.len() > 100, "{}", fails.len());
    for p in fails.iter().step_by(50) {
        let s = &p["start"];
        let start = format!("{},{}", s[0], s[1]);
        let r = topocert(&["act", SAC, "--spec", SPEC, "--start", &start]);
        assert_eq!(r.code, 1, "act fails from {start}: {}", r.stdout);
    }
}

/// Starts sampled inside pieces and rolled out by act's own code (candle,
/// the simulator) stay inside the bound's tube at every step.
#[test]
fn act_rollouts_from_inside_a_piece_stay_in_its_tube() {
    let p = problem();
    let (a, b) = ([0.0, -2.0], [0.0, 2.0]);
    for run in [MUPO, SAC] {
        let net = net_of(run);
        let pol = Policy::Run(net.clone());
        let lp = Loop::new(&p, &pol).expect("loop");
        let l = load_policy_on(&root().join(run), &p, false).expect("policy");
        let mut checked = 0;
        for (depth, index) in [
            (6, 5),
            (6, 20),
            (6, 31),
            (6, 40),
            (8, 119),
            (8, 200),
            (10, 477),
            (12, 1911),
        ] {
            let [s0, s1] = topocert::prove::Piece::params(depth, index);
            let (_, tube) = lp.tube(a, b, s0, s1);
            let starts: Vec<[f64; 2]> = (0..=250)
                .map(|i| {
                    let s = s0 + (s1 - s0) * i as f64 / 250.0;
                    [0.0, -2.0 + 4.0 * s]
                })
                .collect();
            let rs = rollouts(&l.sim, &l.agent, &starts, true).expect("rollouts");
            for r in &rs {
                for (k, st) in r.trace.as_ref().expect("trace").iter().enumerate() {
                    if let Some(bx) = tube.get(k + 1) {
                        checked += 1;
                        assert!(
                            bx.contains(st.position),
                            "{run}: start {:?} step {} at {:?} outside {:?}",
                            r.start,
                            k + 1,
                            st.position,
                            bx
                        );
                    }
                }
            }
        }
        assert!(checked > 40_000, "{checked}");
    }
}

/// The bound of the network at one observation holds act's action there.
#[test]
fn the_network_bound_holds_the_action_act_computes() {
    let p = problem();
    for run in [MUPO, SAC] {
        let net = net_of(run);
        let l = load_policy_on(&root().join(run), &p, false).expect("policy");
        for i in 0..200 {
            let t = i as f32 / 200.0;
            let obs: Vec<f32> = vec![
                -0.8 + t,
                -0.6 + 1.1 * t,
                0.5,
                0.9 - 1.5 * t,
                0.7 - t,
                0.3 - 0.4 * t,
            ];
            let forms: Vec<Af<NS_POINT>> = obs.iter().map(|&x| Af::exact(x as f64)).collect();
            let means = net.means(&forms);
            let comps = match net.logits(&forms) {
                None => vec![0],
                Some(lg) => topocert::kernel::policy::net::candidates(&lg),
            };
            let (acts, modes) = l.agent.act(&obs, 1).expect("act");
            assert!(
                comps.contains(&modes[0]),
                "{run}: act picks {} of {comps:?}",
                modes[0]
            );
            let m = topocert::kernel::policy::net::tanh64(&means[modes[0] * net.d]);
            let (lo, hi) = m.range();
            assert!(
                lo <= acts[0][0] && acts[0][0] <= hi,
                "{run}: {} not in [{lo}, {hi}]",
                acts[0][0]
            );
            // a point's bound is as wide as the order-independent f32 error
            // bounds of three layers make it (MUPO about 1e-4, SAC 5e-4)
            assert!(
                hi - lo < 1e-3,
                "{run}: the bound of a point is tight: {}",
                hi - lo
            );
        }
    }
}

#[test]
fn the_f32_gelu_is_within_its_stated_bound() {
    let mut worst = 0.0f64;
    let n = 2_000_000;
    for i in 0..=n {
        let xf = (-12.0 + 24.0 * i as f64 / n as f64) as f32;
        let e = (topocert::rl::nn::gelu_f32_scalar(xf) as f64 - gelu64(xf as f64)).abs();
        if xf != 0.0 {
            worst = worst.max(e / (xf as f64).abs());
        }
    }
    for p in [-120i32, -100, -60, -30, -10] {
        let xf = 2f32.powi(p);
        let e = (topocert::rl::nn::gelu_f32_scalar(xf) as f64 - gelu64(xf as f64)).abs();
        assert!(e <= GELU_F32_REL * xf as f64 + GELU_F32_ABS, "x {xf}: {e}");
    }
    assert!(worst < 0.5 * GELU_F32_REL, "worst relative error {worst:e}");
}

/// A policy whose mean is a constant (the last layer's weights zero): the
/// reach set after t is X_init shifted by the closed-form motion under a
/// constant acceleration, braking at the velocity bound once reached.
#[test]
fn a_constant_action_has_the_closed_form_reach_sets() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = common::wide_pillar_point(dir.path());
    let ck = root().join(SAC).join("checkpoint");
    let rj = std::fs::read(ck.join("run.json")).expect("run.json");
    let st = std::fs::read(ck.join("policy.safetensors")).expect("tensors");
    for (tanh_m, brakes) in [(0.3f64, false), (0.99, true)] {
        let m = tanh_m.atanh() as f32;
        let edited = constant_mean(&st, m);
        let net = PolicyNet::from_run(&rj, &edited).expect("net");
        let pol = Policy::Run(net.clone());
        let lp = Loop::new(&p, &pol).expect("loop");
        let (s0, s1) = (0.25, 0.375); // y0 in [-1, -0.5]
        let (_, tube) = lp.tube([0.0, -2.0], [0.0, 2.0], s0, s1);
        assert_eq!(tube.len(), 34, "the tube reaches the horizon");
        let acc = 1.69 * (m as f64).tanh();
        let t_star = 3.0 / acc;
        let shift = |t: f64| common::climb(acc, t);
        assert_eq!(brakes, t_star < 3.3);
        for (k, bx) in tube.iter().enumerate() {
            let t = k as f64 * 0.1;
            let (lo, hi) = (-1.0 + shift(t), -0.5 + shift(t));
            assert!(
                bx.lo[1] <= lo && hi <= bx.hi[1],
                "step {k}: [{lo}, {hi}] not in {bx:?}"
            );
            // tight: the true width 0.5 grows by the float bounds only
            // (the f32 mean's gamma_65 |m| is about 2e-6 of acceleration,
            // which moves each end by 1e-6 t^2), and after the velocity
            // bound by the braking step's hull
            let w = bx.hi[1] - bx.lo[1];
            let floats = 4e-6 * t * t + 1e-7;
            let allowed = if t <= t_star {
                0.5 + floats
            } else {
                0.5 + 0.1 * 3.0 + floats
            };
            assert!(w <= allowed, "step {k}: width {w} (true 0.5)");
            let x = 3.0 * t;
            assert!(bx.lo[0] <= x && x <= bx.hi[0] && bx.hi[0] - bx.lo[0] < 1e-9);
        }
    }
}

/// `st` (a SAC run's tensors) with the sub-policy's last layer replaced by
/// the constant mean `m` (zero weights, bias `[m, 0, -1, -1]`).
fn constant_mean(st: &[u8], m: f32) -> Vec<u8> {
    edit_tensors(st, |name, v| match name {
        "policy.sub.layers.2.weight" => v.fill(0.0),
        "policy.sub.layers.2.bias" => v.copy_from_slice(&[m, 0.0, -1.0, -1.0]),
        _ => {}
    })
}

/// The safetensors file `st` with every tensor passed through `edit`.
fn edit_tensors(st: &[u8], edit: impl Fn(&str, &mut Vec<f32>)) -> Vec<u8> {
    let t = safetensors::SafeTensors::deserialize(st).expect("tensors");
    let mut owned: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    for (name, view) in t.tensors() {
        let mut v: Vec<f32> = view
            .data()
            .chunks_exact(4)
            .map(|x| f32::from_le_bytes([x[0], x[1], x[2], x[3]]))
            .collect();
        edit(&name, &mut v);
        let bytes = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        owned.push((name, view.shape().to_vec(), bytes));
    }
    let views: Vec<(String, safetensors::tensor::TensorView)> = owned
        .iter()
        .map(|(n, s, d)| {
            (
                n.clone(),
                safetensors::tensor::TensorView::new(safetensors::Dtype::F32, s.clone(), d)
                    .expect("view"),
            )
        })
        .collect();
    safetensors::serialize(views, None).expect("serialize")
}

#[test]
fn confirm_on_the_committed_pillar_point_runs_is_confirmed_by_proof() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("c");
    let r = topocert(&[
        "confirm",
        SPEC,
        "--mupo",
        MUPO,
        "--baseline",
        SAC,
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    assert!(r.stdout.contains("CONFIRMED (proved)"), "{}", r.stdout);
    assert!(
        r.stdout
            .contains("proof of MUPO: proved on 100.0000% of X_init, undecided 0.0000%"),
        "{}",
        r.stdout
    );
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("report"))
            .expect("json");
    assert_eq!(rep["proved"], true);
    assert_eq!(rep["proof"]["proven"], 1.0);
    assert!(
        std::fs::read_to_string(out.join("report.md"))
            .expect("md")
            .contains("**confirmed (proved)**")
    );
    // without the proof it rests on the sweep, and says so
    let r = topocert(&[
        "confirm",
        SPEC,
        "--mupo",
        MUPO,
        "--baseline",
        SAC,
        "--out",
        out.to_str().expect("utf8"),
        "--no-prove",
    ]);
    assert_eq!(r.code, 0);
    assert!(
        r.stdout.contains("CONFIRMED (sampled)") && r.stdout.contains("not proved (--no-prove)"),
        "{}",
        r.stdout
    );
}

/// `--render` draws the pieces and the tubes, in both formats.
#[test]
fn the_proof_picture_is_written() {
    let dir = tempfile::tempdir().expect("tmp");
    for ext in ["svg", "png"] {
        let out = dir.path().join(format!("sac.{ext}"));
        let r = topocert(&[
            "prove",
            SPEC,
            "--policy",
            SAC,
            "--max-depth",
            "12",
            "--render",
            out.to_str().expect("utf8"),
        ]);
        assert_eq!(r.code, 1, "{}", r.stderr);
        let bytes = std::fs::read(&out).expect("picture");
        assert!(bytes.len() > 5000, "{} bytes", bytes.len());
        if ext == "svg" {
            let s = String::from_utf8_lossy(&bytes);
            assert!(
                s.contains("zoom on what is not proven") && s.contains("(not proven)"),
                "svg text"
            );
        } else {
            assert_eq!(&bytes[1..4], b"PNG");
        }
    }
    // an unknown extension is bad input, and nothing is left behind
    let bad = dir.path().join("sac.gif");
    let r = topocert(&[
        "prove",
        SPEC,
        "--policy",
        SAC,
        "--max-depth",
        "8",
        "--render",
        bad.to_str().expect("utf8"),
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(!bad.exists());
}

/// A time limit stops the splitting (within a level too) and says so; the
/// pieces still cover X_init exactly.
#[test]
fn a_time_limit_stops_early_and_says_so() {
    let (code, doc) = prove_json(SAC, &["--time-limit", "0.000001"]);
    assert!(code == 3 || code == 1, "{code}");
    assert_eq!(doc["stopped_early"], true);
    let pieces = doc["pieces"].as_array().expect("pieces");
    let mut at = 0.0;
    for p in pieces {
        assert_eq!(p["s"][0].as_f64().expect("s0"), at, "the pieces meet");
        at = p["s"][1].as_f64().expect("s1");
    }
    assert_eq!(at, 1.0);
    assert!(
        pieces
            .iter()
            .any(|p| p["why"].as_str().is_some_and(|w| w.contains("time limit")))
    );
    let r = topocert(&["prove", SPEC, "--policy", SAC, "--time-limit", "0.000001"]);
    assert!(
        r.stdout
            .contains("the time limit stopped the splitting early"),
        "{}",
        r.stdout
    );
    let r = topocert(&["prove", SPEC, "--policy", SAC, "--time-limit", "-1"]);
    assert_eq!(r.code, 2);
}

#[test]
fn prove_refuses_what_it_does_not_bound() {
    // a policy trained on another spec, and a bad depth
    let r = topocert(&["prove", "specs/ring.toml", "--policy", MUPO]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("error:"), "{}", r.stderr);
    let r = topocert(&["prove", SPEC, "--policy", MUPO, "--max-depth", "40"]);
    assert_eq!(r.code, 2);
    let r = topocert(&["prove", SPEC, "--policy", "no/such/run"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("no checkpoint"), "{}", r.stderr);
    let _ = Path::new(".");
}

/// A policy that fails only from a band of starts narrower than a
/// 1,001-start sweep's spacing, away from any class boundary or mode
/// switch: a straight path everywhere, but a GELU "hat" on y kicks starts
/// within 0.4 mm of y = 0.5 upward into a wall. Every one of the 1,001
/// swept starts is safe; prove never proves the band and reports a start
/// in it that act's own rollout fails from.
#[test]
fn a_failure_band_narrower_than_the_sweep_is_found_and_never_proven() {
    let dir = tempfile::tempdir().expect("tmp");
    let spec = std::fs::read_to_string(root().join(SPEC))
        .expect("spec")
        .replace(
            "[[obstacles]]\nname = \"pillar\"\nkind = \"disc\"\ncenter = [5.0, 0.0]\nradius = 1.0",
            "[[obstacles]]\nname = \"wall\"\nkind = \"rect\"\ncenter = [6.0, 0.85]\nsize = [6.0, 0.2]",
        )
        .replace("from = [0.0, -2.0]\nto = [0.0, 2.0]", "from = [0.0, -1.0]\nto = [0.0, 0.6]");
    assert!(spec.contains("wall") && spec.contains("to = [0.0, 0.6]"));
    let sp = dir.path().join("band.toml");
    std::fs::write(&sp, &spec).expect("spec");
    let p = topocert::spec::load(&sp, &Default::default()).expect("spec loads");
    // the run: the committed SAC's files, with a hand-made sub-policy
    let run = dir.path().join("band-run");
    let ck = run.join("checkpoint");
    std::fs::create_dir_all(&ck).expect("dir");
    let src = root().join(SAC).join("checkpoint");
    let tensors = hat_policy(&std::fs::read(src.join("policy.safetensors")).expect("tensors"));
    let mut rj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(src.join("run.json")).expect("run"))
            .expect("json");
    rj["checksums"]["policy"] = topocert::spec::sha256_hex(&tensors).into();
    rj["config"]["spec_sha256"] = p.source.sha256.clone().into();
    std::fs::write(ck.join("policy.safetensors"), &tensors).expect("write");
    std::fs::write(ck.join("run.json"), rj.to_string()).expect("write");
    let l = load_policy_on(&run, &p, false).expect("the run loads");
    let y_of = |s: f64| -1.0 + 1.6 * s;
    // the sweep's 1,001 starts are all safe and at the goal
    let sweep: Vec<[f64; 2]> = (0..=1000).map(|i| [0.0, y_of(i as f64 / 1000.0)]).collect();
    let rs = rollouts(&l.sim, &l.agent, &sweep, false).expect("sweep");
    assert!(
        rs.iter().all(|r| r.safe && r.reached_goal),
        "the sweep misses the band"
    );
    // while starts within the band fail
    let band: Vec<[f64; 2]> = (0..=400)
        .map(|i| [0.0, 0.4995 + 0.001 * i as f64 / 400.0])
        .collect();
    let rb = rollouts(&l.sim, &l.agent, &band, false).expect("band");
    let failing: Vec<f64> = rb
        .iter()
        .filter(|r| !(r.safe && r.reached_goal))
        .map(|r| r.start[1])
        .collect();
    assert!(
        failing.len() > 50,
        "{} failing starts in the band",
        failing.len()
    );
    let (flo, fhi) = (failing[0], *failing.last().expect("one"));
    assert!(
        fhi - flo < 1.6e-3 && flo > 0.4992 && fhi < 0.5008,
        "band [{flo}, {fhi}]"
    );
    // prove
    let pol = topocert::prove::RunPolicy::read(&run).expect("policy");
    let opts = topocert::prove::Options {
        max_depth: 16,
        ..Default::default()
    };
    let proof = topocert::prove::prove_run(&p, &pol, &opts, &|_, _| {}).expect("prove");
    use topocert::prove::Status;
    let fails: Vec<_> = proof
        .pieces
        .iter()
        .filter(|x| x.status == Status::Fails)
        .collect();
    assert!(!fails.is_empty(), "prove reports the band as failing");
    for f in &fails {
        let s = f.start.expect("a failing start");
        assert!((s[1] - 0.5).abs() < 1e-3, "{s:?}");
        let r = rollouts(&l.sim, &l.agent, &[s], false).expect("act");
        assert!(!(r[0].safe && r[0].reached_goal), "act fails from {s:?}");
    }
    // no failing start lies in a proven piece
    for y in &failing {
        let s = (y + 1.0) / 1.6;
        let hit = proof
            .pieces
            .iter()
            .find(|x| x.s[0] <= s && s <= x.s[1] && x.status == Status::Proven);
        assert!(
            hit.is_none(),
            "a proven piece {hit:?} holds the failing start y0 = {y}"
        );
    }
    // and most of X_init is proven
    assert!(proof.fraction > 0.95, "{}", proof.fraction);
}

/// The SAC run's tensors with the sub-policy replaced: layer 0 holds three
/// steep GELUs of the y observation `o = y / 5` about `c = 0.1` (y = 0.5),
/// layer 1 their second difference (a hat, 10 at its peak, 0 beyond
/// |o - c| = A / K) thresholded at half its height, the mean is that.
fn hat_policy(st: &[u8]) -> Vec<u8> {
    let (k, a, b, c) = (62_500f32, 10f32, 2f32, 0.1f32);
    edit_tensors(st, |name, v| {
        if !name.starts_with("policy.sub.") {
            return;
        }
        v.fill(0.0);
        match name {
            "policy.sub.layers.0.weight" => {
                for n in 0..3 {
                    v[n * 6 + 1] = k;
                }
            }
            "policy.sub.layers.0.bias" => {
                v[0] = -k * c + a;
                v[1] = -k * c;
                v[2] = -k * c - a;
            }
            "policy.sub.layers.1.weight" => {
                v[0] = b;
                v[1] = -2.0 * b;
                v[2] = b;
            }
            "policy.sub.layers.1.bias" => v[0] = -b * a / 2.0,
            "policy.sub.layers.2.weight" => v[0] = 1.0,
            "policy.sub.layers.2.bias" => {
                v[2] = -1.0;
                v[3] = -1.0;
            }
            _ => {}
        }
    })
}

/// Parts proven apart (`--pieces K/N`) join into one certificate that
/// check accepts: all parts give `proved`, a gap gives `partial`, and an
/// overlap (a part given twice, or inside another) is counted once.
#[test]
fn parts_of_x_init_merge_into_one_certificate() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let part = |k: &str, name: &str| {
        let c = d.join(name);
        let r = topocert(&[
            "prove",
            SPEC,
            "--policy",
            MUPO,
            "--pieces",
            k,
            "--cert",
            c.to_str().expect("utf8"),
        ]);
        // exit 0: all of the part is proven
        assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&c).expect("cert")).expect("json");
        assert_eq!(v["verdict"], "partial");
        assert_eq!(
            topocert_in(d, &["check", name]).code,
            0,
            "a part's certificate checks"
        );
        v["claims"][0]["fraction"].as_f64().expect("fraction")
    };
    let (f0, f1) = (part("0/2", "p0.json"), part("1/2", "p1.json"));
    assert_eq!((f0, f1), (0.5, 0.5));
    part("1/4", "q1.json");
    let merge = |args: &[&str]| {
        let mut v = vec!["merge-proofs"];
        v.extend_from_slice(args);
        topocert_in(d, &v)
    };
    let verdict = |name: &str| {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join(name)).expect("cert"))
                .expect("json");
        (
            v["verdict"].as_str().expect("v").to_string(),
            v["claims"][0]["fraction"].as_f64().expect("f"),
        )
    };
    // both halves: all of X_init
    assert_eq!(merge(&["p0.json", "p1.json", "-o", "all.json"]).code, 0);
    assert_eq!(verdict("all.json"), ("proved".into(), 1.0));
    assert_eq!(topocert_in(d, &["check", "all.json"]).code, 0);
    // an overlap: a half twice, and a quarter inside it, counted once
    assert_eq!(
        merge(&[
            "p0.json",
            "p1.json",
            "p1.json",
            "q1.json",
            "-o",
            "over.json"
        ])
        .code,
        0
    );
    assert_eq!(verdict("over.json"), ("proved".into(), 1.0));
    assert_eq!(topocert_in(d, &["check", "over.json"]).code, 0);
    // a gap: one half and a quarter of the other
    assert_eq!(merge(&["p1.json", "q1.json", "-o", "gap.json"]).code, 0);
    assert_eq!(verdict("gap.json"), ("partial".into(), 0.75));
    assert_eq!(topocert_in(d, &["check", "gap.json"]).code, 0);
    // into another folder: the paths are re-based
    std::fs::create_dir_all(d.join("sub")).expect("dir");
    assert_eq!(merge(&["p0.json", "p1.json", "-o", "sub/all.json"]).code, 0);
    assert_eq!(topocert_in(d, &["check", "sub/all.json"]).code, 0);
    // another policy's certificate does not join
    let s = d.join("sac.json");
    let r = topocert(&[
        "prove",
        SPEC,
        "--policy",
        SAC,
        "--pieces",
        "0/2",
        "--cert",
        s.to_str().expect("utf8"),
    ]);
    assert_ne!(r.code, 2, "{}", r.stderr);
    let r = merge(&["p0.json", "sac.json", "-o", "bad.json"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("another spec, policy"), "{}", r.stderr);
    assert!(!d.join("bad.json").exists());
    // a bad part is a usage error
    for k in ["3/3", "4/4", "x/2", "1"] {
        let r = topocert(&["prove", SPEC, "--policy", MUPO, "--pieces", k]);
        assert_eq!(r.code, 2, "{k}: {}", r.stderr);
    }
}
