//! `prove` on the vehicle-3dof: the committed quick Bypass MUPO proven on
//! pieces of X_init, act's own rollouts from inside them staying in the
//! bound's tubes, a vehicle policy certificate and each way it can lie,
//! the goal test on the Encounter's segment goal, and the paper-size
//! Encounter SAC proven on a piece of 1/1024 of X_init.

mod common;
use common::{Tamper, assert_tampering_caught, root, topocert};
use topocert::kernel::policy::{Loop, Policy, PolicyNet};
use topocert::rl::rollouts;
use topocert::rl::train::load_policy_on;

const BYPASS: &str = "specs/bypass.toml";
const QUICK_MUPO: &str = "proofs/experiments/bypass-quick/mupo";

fn problem(spec: &str) -> topocert::spec::Problem {
    topocert::spec::load(&root().join(spec), &Default::default()).expect("spec")
}

fn net_of(run: &str) -> PolicyNet {
    common::policy_net(run)
}

/// Pieces of the quick Bypass MUPO's X_init that its certificate lists:
/// every start sampled inside is simulated by act's code (candle, the
/// simulator), and each step's position lies in the bound's box of that
/// step; the rollouts are safe and reach the goal, as proven.
#[test]
fn act_rollouts_from_proven_vehicle_pieces_stay_in_their_tubes() {
    let p = problem(BYPASS);
    let net = net_of(QUICK_MUPO);
    let pol = Policy::Run(net.clone());
    let lp = Loop::new(&p, &pol).expect("loop");
    assert_eq!(lp.steps(), 300);
    let l = load_policy_on(&root().join(QUICK_MUPO), &p, false).expect("policy");
    let (a, b) = ([0.0, -3.0], [0.0, 3.0]);
    let mut checked = 0;
    for (depth, index) in [(7, 8), (7, 12), (7, 100)] {
        let [s0, s1] = topocert::prove::Piece::params(depth, index);
        let (r, tube) = lp.tube(a, b, s0, s1);
        let proven = r.expect("the piece is proven");
        assert_eq!(tube.len(), 301);
        let starts: Vec<[f64; 2]> = (0..=40)
            .map(|i| [0.0, -3.0 + 6.0 * (s0 + (s1 - s0) * i as f64 / 40.0)])
            .collect();
        let rs = rollouts(&l.sim, &l.agent, &starts, true).expect("rollouts");
        for r in &rs {
            assert!(r.safe && r.reached_goal, "{:?}", r.start);
            for (k, st) in r.trace.as_ref().expect("trace").iter().enumerate() {
                checked += 1;
                assert!(
                    tube[k + 1].contains(st.position),
                    "start {:?} step {} at {:?} outside {:?}",
                    r.start,
                    k + 1,
                    st.position,
                    tube[k + 1]
                );
            }
        }
        // the positions where the goal was met lie in the goal's x strip
        assert!(proven.goal_box.lo[0] >= 29.7 && proven.goal_box.hi[0] <= 30.3);
    }
    assert_eq!(checked, 3 * 41 * 300);
}

/// A part of X_init proven for the quick Bypass MUPO: check accepts the
/// certificate and rejects every tampered copy.
#[test]
fn a_vehicle_policy_certificate_is_checked_and_each_lie_caught() {
    let dir = tempfile::tempdir().expect("tmp");
    let cert = dir.path().join("bypass.cert.json");
    let r = topocert(&[
        "prove",
        BYPASS,
        "--policy",
        QUICK_MUPO,
        "--pieces",
        "1/16",
        "--cert",
        cert.to_str().expect("utf8"),
    ]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    let r = topocert(&["check", cert.to_str().expect("utf8")]);
    assert_eq!(r.code, 0, "{}", r.stdout);
    assert!(r.stdout.contains("valid"), "{}", r.stdout);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cert).expect("cert")).expect("json");
    assert_eq!(v["verdict"], "partial");
    assert_eq!(v["claims"][0]["steps"], 300);
    let id = "pieces-proven";
    // the shared lies (a shrunken goal box, one missing X_goal, overlapping
    // pieces, another run file, another gate rule), then the vehicle's own
    let mut cases: Vec<Tamper> = common::policy_cert_tampers();
    cases.extend::<Vec<Tamper>>(vec![
        // the simulator's 300 steps claimed as the verifier's 100
        (id, Box::new(|v| v["claims"][0]["steps"] = 100.into())),
        // a piece claimed that is not proven (next to the mode switch, at
        // a depth where it is undecided), the fraction kept consistent
        (
            id,
            Box::new(|v| {
                v["claims"][0]["pieces"][0] = serde_json::json!([4, 7]);
                v["claims"][0]["fraction"] = (7.0 / 128.0 + 1.0 / 16.0).into();
            }),
        ),
        ("verdict", Box::new(|v| v["verdict"] = "proved".into())),
    ]);
    assert_tampering_caught(dir.path(), &v, &cases);
}

/// The Encounter's goal is a segment at t = 15 s: the bound's end
/// positions lie on it exactly (the time is the simulator's own f64
/// product), so a piece of the paper-size SAC, 150 steps of a 3x256
/// network, is proven, and act's rollouts from inside it reach the goal.
#[test]
fn a_piece_of_the_paper_encounter_sac_is_proven_on_its_segment_goal() {
    let spec = "specs/encounter.toml";
    let run = "proofs/experiments/encounter-paper/sac";
    let p = problem(spec);
    let net = net_of(run);
    let pol = Policy::Run(net.clone());
    let lp = Loop::new(&p, &pol).expect("loop");
    assert_eq!(lp.steps(), 150);
    let (a, b) = ([0.0, -8.0], [0.0, 8.0]);
    let [s0, s1] = topocert::prove::Piece::params(10, 512);
    let proven = lp.bound(a, b, s0, s1).expect("proven");
    assert_eq!(proven.goal_box.lo[0], 15.0);
    assert_eq!(proven.goal_box.hi[0], 15.0);
    assert!(proven.goal_box.lo[1] >= 20.0 && proven.goal_box.hi[1] <= 80.0);
    // a piece 16 times wider is not proven: the network's bound widens
    let [w0, w1] = topocert::prove::Piece::params(6, 32);
    assert!(lp.bound(a, b, w0, w1).is_err());
    let l = load_policy_on(&root().join(run), &p, false).expect("policy");
    let starts: Vec<[f64; 2]> = (0..=8)
        .map(|i| [0.0, -8.0 + 16.0 * (s0 + (s1 - s0) * i as f64 / 8.0)])
        .collect();
    for r in rollouts(&l.sim, &l.agent, &starts, false).expect("rollouts") {
        assert!(r.safe && r.reached_goal, "{:?}", r.start);
    }
}

/// The blended gate's bound (`net::blend`) holds `act`'s own
/// `mode_action` for every mean and gate probability in the ranges:
/// where the two squashed means are far apart (the action is the argmax
/// component's), near the blend's band, and inside it.
#[test]
fn the_blend_bound_holds_act_s_mode_action() {
    use topocert::kernel::policy::affine::{Af, NS_VEHICLE};
    use topocert::kernel::policy::net::{blend, tanh64};
    type A = Af<NS_VEHICLE>;
    let (lo, hi) = (0.2, 0.3);
    for (m1, m2, w) in [
        ([0.9, 0.1], [-0.9, 0.2], 0.02),
        ([0.3, 0.1], [-0.2, 0.05], 0.01),
        ([0.2, 0.1], [0.05, 0.0], 0.02),
        ([0.1, -0.1], [0.12, -0.08], 0.005),
    ] {
        let form = |c: f64| A::on_start(c, w, 1e-7);
        let a1 = [tanh64(&form(m1[0])), tanh64(&form(m1[1]))];
        let a2 = [tanh64(&form(m2[0])), tanh64(&form(m2[1]))];
        let p = (0.55, 0.8);
        let out = blend(a1, a2, p, lo, hi);
        for i in 0..=50 {
            let e = -1.0 + i as f64 / 25.0;
            for q in 0..=10 {
                let p1 = (p.0 + (p.1 - p.0) * q as f64 / 10.0) as f32;
                let mean: Vec<f32> = [m1[0], m1[1], m2[0], m2[1]]
                    .iter()
                    .map(|&c| (c + w * e) as f32)
                    .collect();
                let (a, c1) =
                    topocert::rl::agent::mode_action(&[p1, 1.0 - p1], &mean, Some([lo, hi]));
                assert_eq!(c1, 0);
                for j in 0..2 {
                    let at = out[j].c + out[j].g[0] * e;
                    assert!(
                        (a[j] - at).abs() <= out[j].r,
                        "m1 {m1:?} m2 {m2:?} e {e} p1 {p1}: {} vs {at} +- {}",
                        a[j],
                        out[j].r
                    );
                }
            }
        }
    }
}
