//! `prove` on a rectangle X_init (`specs/pillar-region.toml`): the dyadic
//! boxes tile the rectangle, each split halving the longer side; the start
//! forms hold their boxes; act's rollouts from a grid inside proven boxes
//! stay in their tubes and succeed; the certificate checks, and check
//! rejects its lies.

mod common;
use common::{Tamper, assert_tampering_caught, root, topocert};
use topocert::kernel::policy::affine::{Af, NS_POINT};
use topocert::kernel::policy::{Init, Loop, Policy, Starts};
use topocert::rl::rollouts;
use topocert::rl::train::load_policy_on;

const SPEC: &str = "specs/pillar-region.toml";
const SAC: &str = "proofs/experiments/pillar-region/sac";

fn problem() -> topocert::spec::Problem {
    topocert::spec::load(&root().join(SPEC), &Default::default()).expect("spec")
}

fn boxed(st: &Starts) -> ([f64; 2], [f64; 2], [f64; 2], [f64; 2]) {
    match *st {
        Starts::Box { lo, hi, s, t } => (lo, hi, s, t),
        Starts::Segment { .. } => panic!("a rectangle's piece is a box"),
    }
}

#[test]
fn the_boxes_of_a_depth_tile_the_rectangle_halving_the_longer_side() {
    let init = Init::of(&problem()).expect("a rectangle");
    let Init::Rect(lo, hi) = init else {
        panic!("pillar-region's X_init is a rectangle")
    };
    assert_eq!((lo, hi), ([-0.25, -2.0], [0.0, 2.0]));
    assert_eq!(init.measure(), 1.0);
    for depth in [0u32, 1, 4, 5, 9] {
        let n = 1u64 << depth;
        let mut area = 0.0;
        let mut sides = None;
        let boxes: Vec<_> = (0..n).map(|i| boxed(&init.starts(depth, i))).collect();
        for (_, _, s, t) in &boxes {
            let side = ((s[1] - s[0]) * 0.25, (t[1] - t[0]) * 4.0);
            assert!(sides.is_none_or(|x| x == side), "one size per depth");
            sides = Some(side);
            area += side.0 * side.1;
        }
        assert_eq!(area, 1.0, "depth {depth}");
        // disjoint: no two share an interior point (dyadic boxes of one size)
        for (i, a) in boxes.iter().enumerate() {
            for b in &boxes[i + 1..] {
                let apart =
                    a.2[1] <= b.2[0] || b.2[1] <= a.2[0] || a.3[1] <= b.3[0] || b.3[1] <= a.3[0];
                assert!(apart, "{a:?} and {b:?} overlap");
            }
        }
        // the longer side is halved first: 4 m -> 0.25 m in four splits,
        // then x and y in turn
        let (sx, sy) = sides.expect("a size");
        let expect = match depth {
            0 => (0.25, 4.0),
            1 => (0.25, 2.0),
            4 => (0.25, 0.25),
            5 => (0.125, 0.25),
            9 => (0.03125, 0.0625),
            _ => unreachable!(),
        };
        assert_eq!((sx, sy), expect, "depth {depth}");
    }
    // children halve their parent
    for (d, i) in [(3u32, 5u64), (7, 100)] {
        let p = boxed(&init.starts(d, i));
        let (a, b) = (
            boxed(&init.starts(d + 1, 2 * i)),
            boxed(&init.starts(d + 1, 2 * i + 1)),
        );
        let inside = |c: &([f64; 2], [f64; 2], [f64; 2], [f64; 2])| {
            p.2[0] <= c.2[0] && c.2[1] <= p.2[1] && p.3[0] <= c.3[0] && c.3[1] <= p.3[1]
        };
        assert!(inside(&a) && inside(&b));
    }
}

#[test]
fn a_box_pieces_start_forms_hold_its_box() {
    let init = Init::of(&problem()).expect("a rectangle");
    for (d, i) in [(0u32, 0u64), (6, 17), (11, 1234)] {
        let st = init.starts(d, i);
        let (lo, hi, s, t) = boxed(&st);
        let f: [Af<NS_POINT>; 2] = st.forms();
        for (k, iv) in [(0usize, s), (1, t)] {
            let (a, b) = (
                lo[k] + iv[0] * (hi[k] - lo[k]),
                lo[k] + iv[1] * (hi[k] - lo[k]),
            );
            let (l, h) = f[k].range();
            assert!(l <= a && b <= h, "axis {k}: [{a}, {b}] in [{l}, {h}]");
            assert!(
                h - l <= (b - a) * (1.0 + 1e-12) + 1e-12,
                "tight: {} vs {}",
                h - l,
                b - a
            );
        }
        // x on the start symbol, y on the second start symbol (the last)
        assert!(f[0].g[0] != 0.0 && f[0].g[1..].iter().all(|g| *g == 0.0));
        assert!(f[1].g[NS_POINT - 1] != 0.0 && f[1].g[..NS_POINT - 1].iter().all(|g| *g == 0.0));
        let m = st.middle();
        assert!(m[0] > lo[0] && m[0] < hi[0] && m[1] > lo[1] && m[1] < hi[1]);
    }
}

#[test]
fn act_rollouts_from_a_grid_inside_proven_boxes_stay_in_their_tubes() {
    let p = problem();
    let init = Init::of(&p).expect("a rectangle");
    let pol = Policy::Run(common::policy_net(SAC));
    let lp = Loop::new(&p, &pol).expect("loop");
    let l = load_policy_on(&root().join(SAC), &p, false).expect("policy");
    let mut checked = 0;
    let mut pieces = 0;
    for i in (0..4096u64).step_by(131) {
        let st = init.starts(12, i);
        let (r, tube) = lp.tube_starts(&st);
        if r.is_err() {
            continue;
        }
        pieces += 1;
        let (lo, hi, s, t) = boxed(&st);
        let mut starts = Vec::new();
        for a in 0..=20 {
            for b in 0..=20 {
                let u = s[0] + (s[1] - s[0]) * a as f64 / 20.0;
                let v = t[0] + (t[1] - t[0]) * b as f64 / 20.0;
                starts.push([lo[0] + u * (hi[0] - lo[0]), lo[1] + v * (hi[1] - lo[1])]);
            }
        }
        let rs = rollouts(&l.sim, &l.agent, &starts, true).expect("rollouts");
        for r in &rs {
            assert!(
                r.safe && r.reached_goal,
                "{:?}: proven, yet it fails",
                r.start
            );
            for (k, x) in r.trace.as_ref().expect("trace").iter().enumerate() {
                if let Some(bx) = tube.get(k + 1) {
                    checked += 1;
                    assert!(
                        bx.contains(x.position),
                        "{:?} step {}: {:?} outside {bx:?}",
                        r.start,
                        k + 1,
                        x.position
                    );
                }
            }
        }
    }
    assert!(
        pieces >= 8 && checked > 100_000,
        "{pieces} pieces, {checked} positions"
    );
}

#[test]
fn the_region_certificate_checks_and_its_lies_are_caught() {
    let dir = tempfile::tempdir().expect("tmp");
    let cert = dir.path().join("region.cert.json");
    let r = topocert(&[
        "prove",
        SPEC,
        "--policy",
        SAC,
        "--max-depth",
        "10",
        "--cert",
        cert.to_str().expect("utf8"),
        "--json",
        "-",
    ]);
    assert!(r.code == 1 || r.code == 3, "{}{}", r.stdout, r.stderr);
    let doc: serde_json::Value =
        serde_json::from_str(&r.stdout).expect("stdout is one JSON document");
    assert_eq!(doc["measure"], "area");
    let f = doc["fraction"].as_f64().expect("fraction");
    // (96.5% at this depth, 99.59% at depth 16)
    assert!(f > 0.9 && f < 1.0, "{f}");
    assert!(
        (doc["proven_length"].as_f64().expect("area") - f).abs() < 1e-12,
        "X_init's area is 1"
    );
    assert!(
        doc["pieces"][0]["t"].is_array(),
        "a box piece has its y interval"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cert).expect("cert")).expect("json");
    let c = common::topocert_in(dir.path(), &["check", "region.cert.json"]);
    assert_eq!(c.code, 0, "{}", c.stdout);
    let mut cases: Vec<Tamper> = common::policy_cert_tampers();
    // a piece that is not proven claimed (its sibling's index shifted)
    let pieces = v["claims"][0]["pieces"].as_array().expect("pieces").clone();
    let proven: std::collections::HashSet<(u64, u64)> = pieces
        .iter()
        .map(|p| (p[0].as_u64().unwrap(), p[1].as_u64().unwrap()))
        .collect();
    let missing = doc["pieces"]
        .as_array()
        .expect("pieces")
        .iter()
        .find(|p| p["status"] != "proven")
        .map(|p| (p["depth"].as_u64().unwrap(), p["index"].as_u64().unwrap()))
        .expect("an unproven piece");
    assert!(!proven.contains(&missing));
    cases.push((
        "pieces-proven",
        Box::new(move |v| {
            v["claims"][0]["pieces"][0] = serde_json::json!([missing.0, missing.1]);
        }),
    ));
    assert_tampering_caught(dir.path(), &v, &cases);
}

#[test]
fn the_region_proof_picture_is_written() {
    let dir = tempfile::tempdir().expect("tmp");
    for ext in ["png", "svg"] {
        let out = dir.path().join(format!("region.{ext}"));
        let r = topocert(&[
            "prove",
            SPEC,
            "--policy",
            SAC,
            "--max-depth",
            "8",
            "--render",
            out.to_str().expect("utf8"),
        ]);
        assert!(r.code == 1 || r.code == 3, "{}", r.stderr);
        let bytes = std::fs::read(&out).expect("the picture");
        assert!(bytes.len() > 10_000, "{ext}: {} bytes", bytes.len());
        if ext == "svg" {
            let text = String::from_utf8(bytes).expect("svg text");
            assert!(text.contains("X_init&apos;s boxes") || text.contains("X_init's boxes"));
        }
    }
}

/// The proof's measures by status add up to X_init's area (a box of depth
/// d is 2^-d of it; confirm's undecided share is read from these).
#[test]
fn the_measures_by_status_add_up_to_the_area() {
    use topocert::prove::{self, Options, RunPolicy, Status};
    let p = problem();
    let pol = RunPolicy::read(&root().join(SAC)).expect("policy");
    let opts = Options {
        max_depth: 9,
        ..Options::default()
    };
    let proof = prove::prove_run(&p, &pol, &opts, &|_, _| {}).expect("prove");
    assert_eq!(proof.measure, "area");
    let parts: Vec<f64> = [Status::Proven, Status::Fails, Status::Undecided]
        .iter()
        .map(|&s| proof.length_of(s))
        .collect();
    assert!(parts.iter().all(|x| (0.0..=1.0).contains(x)), "{parts:?}");
    assert!((parts.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{parts:?}");
    assert_eq!(parts[0], proof.proven_length);
    assert!(parts[1] + parts[2] > 0.0, "something is left at depth 9");
}

/// A polyline X_init (pillar-point's segment bent at its middle): pieces
/// by arc length cover it, a piece on one segment is that segment's part
/// and one over the vertex a box around it; act's rollouts from points of
/// proven pieces stay in their tubes; the certificate checks.
#[test]
fn a_polyline_x_init_is_partitioned_by_arc_length_and_proven() {
    let dir = tempfile::tempdir().expect("tmp");
    let spec = std::fs::read_to_string(root().join("specs/pillar-point.toml"))
        .expect("spec")
        .replace(
            "kind = \"segment\"\nfrom = [0.0, -2.0]\nto = [0.0, 2.0]",
            "kind = \"polyline\"\npoints = [[0.0, -2.0], [-0.2, 0.0], [0.0, 2.0]]",
        );
    assert!(spec.contains("polyline"));
    let sp = dir.path().join("bent.toml");
    std::fs::write(&sp, &spec).expect("write");
    let p = topocert::spec::load(&sp, &Default::default()).expect("spec");
    let init = Init::of(&p).expect("a polyline");
    let half = (0.04f64 + 4.0).sqrt();
    assert!((init.measure() - 2.0 * half).abs() < 1e-12);
    // depth 1: one piece per segment, exactly its two ends
    for (i, (a, b)) in [([0.0, -2.0], [-0.2, 0.0]), ([-0.2, 0.0], [0.0, 2.0])]
        .into_iter()
        .enumerate()
    {
        match init.starts(1, i as u64) {
            Starts::Segment { a: x, b: y, s } => {
                assert_eq!((x, y), (a, b));
                assert!(s[0] <= 0.0 && s[1] >= 1.0 - 1e-15, "{s:?}");
            }
            other => panic!("piece {i} lies on one segment: {other:?}"),
        }
    }
    // depth 0 spans the vertex: a box holding the whole polyline
    let (lo, hi, _, _) = boxed(&init.starts(0, 0));
    assert!(lo[0] <= -0.2 && hi[0] >= 0.0 && lo[1] <= -2.0 && hi[1] >= 2.0);
    // every point of the polyline lies in a piece's start forms at depth 7
    let forms: Vec<[Af<NS_POINT>; 2]> = (0..128).map(|i| init.starts(7, i).forms()).collect();
    for k in 0..=2000 {
        let u = k as f64 / 2000.0 * 2.0 * half;
        let pt = if u <= half {
            let t = u / half;
            [-0.2 * t, -2.0 + 2.0 * t]
        } else {
            let t = (u - half) / half;
            [-0.2 + 0.2 * t, 2.0 * t]
        };
        let inside = forms.iter().any(|f| {
            let (x0, x1) = f[0].range();
            let (y0, y1) = f[1].range();
            x0 <= pt[0] && pt[0] <= x1 && y0 <= pt[1] && pt[1] <= y1
        });
        assert!(inside, "{pt:?} is in no piece");
    }
    // the SAC proven on most of it, rollouts inside proven pieces' tubes
    let pol = Policy::Run(common::policy_net(
        "proofs/experiments/pillar-point-default/sac",
    ));
    let lp = Loop::new(&p, &pol).expect("loop");
    let l = load_policy_on(
        &root().join("proofs/experiments/pillar-point-default/sac"),
        &p,
        true,
    )
    .expect("policy");
    let mut checked = 0;
    for i in (0..256u64).step_by(23) {
        let st = init.starts(8, i);
        let (r, tube) = lp.tube_starts(&st);
        let Starts::Segment { a, b, s } = st else {
            continue;
        };
        if r.is_err() {
            continue;
        }
        let starts: Vec<[f64; 2]> = (0..=40)
            .map(|k| {
                let t = s[0].max(0.0) + (s[1].min(1.0) - s[0].max(0.0)) * k as f64 / 40.0;
                [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
            })
            .collect();
        let rs = rollouts(&l.sim, &l.agent, &starts, true).expect("rollouts");
        for r in &rs {
            assert!(r.safe && r.reached_goal, "{:?}", r.start);
            for (k, x) in r.trace.as_ref().expect("trace").iter().enumerate() {
                if let Some(bx) = tube.get(k + 1) {
                    checked += 1;
                    assert!(bx.contains(x.position), "{:?} step {}", r.start, k + 1);
                }
            }
        }
    }
    assert!(checked > 10_000, "{checked}");
    // (the run was trained on the straight segment, so the proof is made
    // here with act's rollouts on this spec, then written and checked)
    let run = topocert::prove::RunPolicy::read(
        &root().join("proofs/experiments/pillar-point-default/sac"),
    )
    .expect("run");
    let fails = |starts: &[[f64; 2]]| -> Result<Vec<bool>, String> {
        let r = rollouts(&l.sim, &l.agent, starts, false).map_err(|e| e.to_string())?;
        Ok(r.iter().map(|x| !(x.safe && x.reached_goal)).collect())
    };
    let opts = topocert::prove::Options {
        max_depth: 14,
        ..Default::default()
    };
    let proof = topocert::prove::prove(&p, &run.net, &opts, &fails, &|_, _| {}).expect("prove");
    assert_eq!(proof.measure, "length");
    assert!(
        proof.fraction > 0.9 && proof.fraction < 1.0,
        "{}",
        proof.fraction
    );
    let cert = dir.path().join("bent.cert.json");
    topocert::prove::write_certificate(&p, &sp, &proof, &run, &cert).expect("written");
    let c = common::topocert_in(dir.path(), &["check", "bent.cert.json"]);
    assert_eq!(c.code, 0, "{}", c.stdout);
}

/// X_init shapes prove does not partition are refused with the reason: a
/// disc, and a rectangle turned by an angle.
#[test]
fn other_x_init_shapes_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().expect("tmp");
    let base = std::fs::read_to_string(root().join(SPEC)).expect("spec");
    let old = "kind = \"rect\"\ncenter = [-0.125, 0.0]\nsize = [0.25, 4.0]";
    assert!(base.contains(old));
    for (name, init, kind) in [
        (
            "disc",
            "kind = \"disc\"\ncenter = [-0.125, 0.0]\nradius = 0.1",
            "disc",
        ),
        (
            "turned",
            "kind = \"rect\"\ncenter = [-0.125, 0.0]\nsize = [0.25, 4.0]\nangle = 0.1",
            "rect",
        ),
    ] {
        let sp = dir.path().join(format!("{name}.toml"));
        std::fs::write(&sp, base.replace(old, init)).expect("write");
        let p = topocert::spec::load(&sp, &Default::default()).expect("spec");
        let err = Init::of(&p).expect_err("refused");
        assert!(
            err.contains("a segment, a polyline or an axis-aligned rectangle")
                && err.contains(kind),
            "{err}"
        );
    }
}
