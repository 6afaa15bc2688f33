//! Class analysis at scale: the prefix search and its `prefix-infeasible`
//! claims. The shipped forest (20 trees, 2^28 classes of walls) is decided
//! class-disjoint by three prefix claims that `check` re-verifies; every way
//! such a claim can lie is caught; and on random small forests the search
//! agrees with the enumeration of every class (the oracle).

mod common;
use common::*;
use std::path::Path;
use topocert::analysis::{ClassOutcome, Verdict, verify};
use topocert::classes::{self, StartPiece, Status, prefix};
use topocert::spec::{LoadOptions, load_bytes};

fn forest_cert(dir: &Path) -> serde_json::Value {
    let cert = dir.join("forest.cert.json");
    let r = topocert(&[
        "verify",
        "specs/forest.toml",
        "--cert",
        cert.to_str().expect("utf8"),
        "--json",
        "-",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let report: serde_json::Value = serde_json::from_str(&r.stdout).expect("report");
    assert_eq!(report["verdict"], "continuous-infeasible");
    assert_eq!(report["reasons"][0]["kind"], "class-disjoint");
    assert_eq!(report["required_modes"], 2);
    serde_json::from_str(&std::fs::read_to_string(&cert).expect("cert")).expect("json")
}

#[test]
fn the_forest_is_class_disjoint_by_prefix_claims_that_check_accepts() {
    let dir = tempfile::tempdir().expect("tmp");
    let v = forest_cert(dir.path());
    assert_eq!(v["schema_version"], 4);
    let chains = v["claims"]
        .as_array()
        .expect("claims")
        .iter()
        .find(|c| c["kind"] == "walls")
        .expect("walls")["chains"]
        .as_array()
        .expect("chains")
        .len();
    let prefixes: Vec<&serde_json::Value> = v["claims"]
        .as_array()
        .expect("claims")
        .iter()
        .filter(|c| c["kind"] == "prefix-infeasible")
        .collect();
    // far fewer claims than classes: the certificate grows with the pruned
    // tree, not with 2^chains
    assert_eq!(chains, 28);
    assert_eq!(prefixes.len(), 3);
    assert!(
        prefixes
            .iter()
            .all(|c| c["sides"].as_array().expect("sides").len() <= 2)
    );
    // and the shipped one has the same prefixes at the same starts (the
    // rays' last digits may differ on another CPU)
    let shipped: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("proofs/certs/forest.cert.json")).expect("cert"),
    )
    .expect("json");
    let outline = |v: &serde_json::Value| -> Vec<(serde_json::Value, serde_json::Value)> {
        v["claims"]
            .as_array()
            .expect("claims")
            .iter()
            .filter(|c| c["kind"] == "prefix-infeasible")
            .map(|c| (c["sides"].clone(), c["start"].clone()))
            .collect()
    };
    assert_eq!(outline(&shipped), outline(&v));
    let r = topocert(&["check", "proofs/certs/forest.cert.json", "--json", "-"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let doc: serde_json::Value = serde_json::from_str(&r.stdout).expect("doc");
    assert_eq!(doc["verdict_verified"], true);
}

#[test]
fn check_rejects_every_tampered_prefix_claim() {
    let dir = tempfile::tempdir().expect("tmp");
    let v = forest_cert(dir.path());
    let at = |v: &serde_json::Value, kind: &str, n: usize| {
        v["claims"]
            .as_array()
            .expect("claims")
            .iter()
            .enumerate()
            .filter(|(_, c)| c["kind"] == kind)
            .nth(n)
            .map(|(i, _)| i)
            .expect("claim")
    };
    let p0 = at(&v, "prefix-infeasible", 0);
    let p2 = at(&v, "prefix-infeasible", 2);
    let w = at(&v, "walls", 0);
    let id0 = v["claims"][p0]["id"].as_str().expect("id").to_string();
    let id2 = v["claims"][p2]["id"].as_str().expect("id").to_string();
    let m = v["claims"][w]["chains"].as_array().expect("chains").len();
    // two chains whose first walls share a step: their order is the index
    let chains = v["claims"][w]["chains"].as_array().expect("chains").clone();
    let walls = v["claims"][w]["walls"].as_array().expect("walls").clone();
    let first_step = |j: usize| walls[chains[j][0].as_u64().expect("w") as usize][0].as_f64();
    let order: Vec<usize> = {
        let mut o: Vec<usize> = (0..m).collect();
        o.sort_by(|&a, &b| first_step(a).partial_cmp(&first_step(b)).expect("finite"));
        o
    };
    let c0 = order[0];
    // a tie of first steps among the first two places of the order: the
    // index decides, so swapping the two chains changes what a prefix of
    // length 2 speaks of (swapping chains of different steps changes
    // nothing: the order is by step)
    let k = (0..2)
        .find(|&k| first_step(order[k]) == first_step(order[k + 1]))
        .expect("a tie among the first chains of the forest");
    let (t0, t1) = (order[k], order[k + 1]);
    let long = at(&v, "prefix-infeasible", 0);
    assert!(v["claims"][long]["sides"].as_array().expect("sides").len() > k);
    let id_long = v["claims"][long]["id"].as_str().expect("id").to_string();
    let cases: Vec<Tamper> = vec![
        // a prefix left out: some classes are covered by no claim
        (
            "verdict",
            Box::new(move |v: &mut serde_json::Value| {
                v["claims"].as_array_mut().expect("claims").remove(p2);
            }),
        ),
        // a side flipped: that prefix's ray is not a ray of the flipped LP
        (
            &id0,
            Box::new(move |v: &mut serde_json::Value| {
                let s = v["claims"][p0]["sides"][0].as_bool().expect("side");
                v["claims"][p0]["sides"][0] = (!s).into();
            }),
        ),
        // the start moved along X_init
        (
            &id2,
            Box::new(move |v: &mut serde_json::Value| {
                let y = v["claims"][p2]["start"][1].as_f64().expect("y");
                v["claims"][p2]["start"][1] = (y * 0.5).into();
            }),
        ),
        // the start moved off X_init
        (
            &id2,
            Box::new(move |v: &mut serde_json::Value| {
                v["claims"][p2]["start"][0] = 0.5.into();
            }),
        ),
        // widened past the chains
        (
            &id0,
            Box::new(move |v: &mut serde_json::Value| {
                v["claims"][p0]["sides"] = serde_json::json!(vec![false; m + 1]);
            }),
        ),
        // the first two chains (in the kernel's order) swapped: the
        // prefixes now speak of other chains, and a ray fails
        (
            &id_long,
            Box::new(move |v: &mut serde_json::Value| {
                v["claims"][w]["chains"]
                    .as_array_mut()
                    .expect("chains")
                    .swap(t0, t1);
            }),
        ),
        // the wall the rays use left out of the first chain (a single wall
        // here): a chain without walls is refused (leaving out a wall no
        // start reaches changes no row, and a claim over fewer walls that
        // still checks is still true)
        (
            "walls",
            Box::new(move |v: &mut serde_json::Value| {
                v["claims"][w]["chains"][c0]
                    .as_array_mut()
                    .expect("chain")
                    .remove(0);
            }),
        ),
        // a prefix claim in a version-1 certificate
        (
            &id0,
            Box::new(|v: &mut serde_json::Value| v["schema_version"] = 1.into()),
        ),
    ];
    assert_tampering_caught(dir.path(), &v, &cases);
}

/// A road with `trees` (x, y, r) discs, a double integrator (progress x at
/// rate 1, |a| <= 1), starts on x = 0 with y0 in [-2, 2], the goal a strip
/// at x = 11.
fn forest_text(trees: &[(f64, f64, f64)]) -> String {
    let mut s = String::from(
        "version = 1\nname = \"small-forest\"\n[space]\naxes = [\"x\", \"y\"]\nbounds = [[0.0, 12.0], [-5.0, 5.0]]\ncell = 0.05\n",
    );
    for (i, (x, y, r)) in trees.iter().enumerate() {
        s += &format!(
            "[[obstacles]]\nname = \"tree-{}\"\nkind = \"disc\"\ncenter = [{x}, {y}]\nradius = {r}\n",
            i + 1
        );
    }
    s += "[init]\nkind = \"segment\"\nfrom = [0.0, -2.0]\nto = [0.0, 2.0]\n[goal]\nkind = \"rect\"\ncenter = [11.5, 0.0]\nsize = [0.4, 9.0]\n[dynamics]\nmodel = \"double-integrator\"\nprogress_axis = \"x\"\nprogress_rate = 1.0\ncontrol_axis = \"y\"\ninitial_velocity = 0.0\naccel_bounds = [-1.0, 1.0]\ndt = 0.1\nhorizon = 11.5\nreference = 0.0\n";
    s
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 16, ..Default::default() })]

    /// The oracle: the enumerating class analysis solves the outer LP of
    /// every class at every start. The search closes every prefix exactly
    /// when every class is refuted from one of the coarse starts (a leaf's
    /// LP is its class's), and its claims then prove what the enumeration
    /// decides.
    #[test]
    fn the_prefix_search_agrees_with_the_enumeration_of_every_class(
        trees in proptest::collection::vec((2.0..9.0f64, -2.5..2.5f64, 0.2..0.6f64), 1..=4),
    ) {
        let text = forest_text(&trees);
        let p = load_bytes(Path::new("f.toml"), text.as_bytes(), &LoadOptions::default())
            .expect("spec");
        let a = verify(&p);
        let Some(ClassOutcome::Done(cl)) = &a.classes else {
            // the graph refused, or no class analysis: nothing to compare
            return Ok(());
        };
        let d = p.dynamics.as_ref().expect("dynamics");
        let piece = StartPiece::across(0.0, -2.0, 2.0);
        let coarse = prefix::sample_starts(&[piece], 21);
        let s = prefix::search(
            &p, d, cl.classes.clone(), &[piece], 0.0, 21, 1_000_000, usize::MAX, |_| vec![],
        );
        let refuted = |i: usize| cl.samples.iter().any(|x| {
            coarse.contains(&(x.p0, x.c0)) && matches!(x.status[i], Status::Infeasible(_))
        });
        let every = (0..cl.sides.len()).all(refuted);
        proptest::prop_assert_eq!(s.ended == prefix::Ended::AllClosed, every,
            "{} classes, search {:?}", cl.sides.len(), s.ended);
        if every {
            proptest::prop_assert!(
                matches!(a.report.verdict, Verdict::ContinuousInfeasible | Verdict::Infeasible),
                "{:?}", a.report.reasons
            );
        }
        // a leaf the search left open is a class the enumeration did not
        // refute from any coarse start
        if let prefix::Ended::Open(sides) = &s.ended {
            let order = topocert::kernel::walls::chain_order(&cl.classes.walls, &cl.classes.chains);
            let class = prefix::by_chain(&order, sides).expect("a full class");
            let i = cl.sides.iter().position(|x| *x == class).expect("a class");
            proptest::prop_assert!(!refuted(i));
        }
        // branch and bound finds each coarse start's cheapest class among
        // those shown feasible, as the enumeration does (equal costs: the
        // same inner program per class; ties may name either class)
        let g = topocert::grid::rasterize(&p);
        let mut witness: Vec<Option<Vec<bool>>> = vec![None; coarse.len()];
        let mut cost: Vec<Option<f64>> = vec![None; coarse.len()];
        let mut prev: Option<Vec<bool>> = None;
        for x in cl.samples.iter().filter(|x| coarse.contains(&(x.p0, x.c0))) {
            let o = prefix::optimum(&p, d, &g, &cl.classes, x.p0, x.c0, 0.0, 1_000_000, None);
            proptest::prop_assert!(o.certain);
            // seeded with the previous start's cheapest class (as the
            // search seeds it), the same cost
            if let Some(prev) = &prev {
                let seeded = prefix::optimum(
                    &p, d, &g, &cl.classes, x.p0, x.c0, 0.0, 1_000_000, Some(prev),
                );
                proptest::prop_assert!(seeded.certain);
                let (a, b) = (o.best.as_ref().map(|b| b.1.cost), seeded.best.as_ref().map(|b| b.1.cost));
                proptest::prop_assert_eq!(a.is_some(), b.is_some(), "start {}", x.c0);
                if let (Some(a), Some(b)) = (a, b) {
                    proptest::prop_assert!(
                        (a - b).abs() <= 1e-6 * a.abs().max(1.0),
                        "start {}: unseeded {a}, seeded {b}", x.c0
                    );
                }
            }
            let at = coarse.iter().position(|c| *c == (x.p0, x.c0)).expect("a coarse start");
            witness[at] = o.best.as_ref().map(|b| b.0.clone());
            cost[at] = o.best.as_ref().map(|b| b.1.cost);
            prev = witness[at].clone().or(prev);
            let want = x.optimal().and_then(|i| match &x.status[i] {
                Status::Feasible(t) => Some(t.cost),
                _ => None,
            });
            let got = o.best.as_ref().map(|b| b.1.cost);
            match (want, got) {
                (Some(w), Some(g)) => proptest::prop_assert!(
                    (w - g).abs() <= 1e-6 * w.abs().max(1.0),
                    "start {}: enumeration {w}, branch and bound {g}", x.c0
                ),
                (w, g) => proptest::prop_assert_eq!(w.is_some(), g.is_some(), "start {}", x.c0),
            }
        }
        // with each start's cheapest class as its witness, the search ends
        // alike, with no more programs; where every prefix closes, it closes
        // the same prefixes (in another order: it goes first where most
        // witnesses go; a search left open stops at its first open class,
        // so what it closed before depends on the order)
        let all_closed = s.ended == prefix::Ended::AllClosed;
        let cut = |x: &prefix::PrefixSearch| {
            let mut v: Vec<Vec<bool>> = x.closed.iter().map(|c| c.sides.clone()).collect();
            v.sort();
            (all_closed, if all_closed { v } else { vec![] })
        };
        let same_end = |x: &prefix::PrefixSearch| {
            std::mem::discriminant(&x.ended) == std::mem::discriminant(&s.ended)
        };
        {
            let w = prefix::search(
                &p, d, cl.classes.clone(), &[piece], 0.0, 21, 1_000_000, 0, |_| witness.clone(),
            );
            proptest::prop_assert_eq!(cut(&w), cut(&s));
            proptest::prop_assert!(same_end(&w), "{:?} against {:?}", w.ended, s.ended);
            proptest::prop_assert!(w.solves <= s.solves, "{} > {}", w.solves, s.solves);
        }
        // the whole prefix path (first classes as witnesses, then the
        // optima with the memo's certified bounds across starts): the same
        // search, and where a class stays open, each start's cheapest cost
        let all = prefix::search_and_optimize(
            &p, d, &g, cl.classes.clone(), &[piece], 0.0, 21, 1_000_000, 1_000_000,
        );
        // the witnesses change the order of the walk (the prefixes closed
        // are the same set: a prefix is closed when some start refutes it,
        // whatever the order), and a search left open may end at another
        // class no start refutes
        proptest::prop_assert_eq!(cut(&all), cut(&s));
        proptest::prop_assert!(same_end(&all), "{:?} against {:?}", all.ended, s.ended);
        if let prefix::Ended::Open(sides) = &all.ended {
            let order = topocert::kernel::walls::chain_order(&cl.classes.walls, &cl.classes.chains);
            let class = prefix::by_chain(&order, sides).expect("a full class");
            let i = cl.sides.iter().position(|x| *x == class).expect("a class");
            proptest::prop_assert!(!refuted(i));
        }
        if matches!(all.ended, prefix::Ended::Open(_)) {
            proptest::prop_assert_eq!(all.optima.len(), coarse.len());
            for (o, want) in all.optima.iter().zip(&cost) {
                proptest::prop_assert!(o.certain);
                let got = o.best.as_ref().map(|b| b.1.cost);
                proptest::prop_assert_eq!(got.is_some(), want.is_some(), "start {}", o.c0);
                if let (Some(a), Some(b)) = (got, want) {
                    proptest::prop_assert!(
                        (a - b).abs() <= 1e-6 * b.abs().max(1.0),
                        "start {}: with the memo {a}, alone {b}", o.c0
                    );
                }
            }
        }
        let _ = classes::steps(d);
    }
}

#[test]
fn the_render_shows_the_pruned_search() {
    // the forest: each cut prefix at the start that refuted it, named by
    // the obstacle where it was cut; the slalom beyond --max-classes 4: the
    // cheapest class from each start
    let dir = tempfile::tempdir().expect("tmp");
    let forest = dir.path().join("forest.svg");
    let r = topocert(&[
        "verify",
        "specs/forest.toml",
        "--render",
        forest.to_str().expect("utf8"),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let svg = std::fs::read_to_string(&forest).expect("svg");
    assert!(
        svg.contains("pruned search: 3 prefixes cut (of 28 chains)"),
        "caption"
    );
    assert_eq!(svg.matches("cut at tree-").count(), 3);
    let slalom = dir.path().join("slalom.svg");
    let r = topocert(&[
        "verify",
        "specs/slalom.toml",
        "--max-classes",
        "4",
        "--render",
        slalom.to_str().expect("utf8"),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let svg = std::fs::read_to_string(&slalom).expect("svg");
    assert!(svg.contains("cheapest class from each start (branch and bound)"));
    assert!(svg.contains("optimal class 1"));
    assert!(
        !svg.contains("optimal class 2"),
        "one class is cheapest throughout"
    );
}

/// The sweep with spans against the sweep that solves every sample's own
/// programs: the same samples, the same outcome per class (bit-equal
/// trajectories and costs), the same critical starts, every ray verified
/// exactly with its own start's outer LP, and fewer programs.
fn assert_spans_agree(p: &topocert::spec::Problem) -> (usize, usize) {
    let d = p.dynamics.as_ref().expect("dynamics");
    let g = topocert::grid::rasterize(p);
    let bb = p.init.bbox();
    let piece = StartPiece::across(bb.lo[0], bb.lo[1], bb.hi[1]);
    let cl = classes::build(p, d, &g, bb.lo[0]);
    let tol = g.h * 0.1;
    let fast = classes::sweep_with(
        p,
        d,
        &g,
        cl.clone(),
        piece,
        0.0,
        21,
        tol,
        classes::Shortcuts::Spans,
    );
    let plain = classes::sweep_with(p, d, &g, cl, piece, 0.0, 21, tol, classes::Shortcuts::Plain);
    assert_eq!(fast.samples.len(), plain.samples.len(), "{}", p.name);
    assert_eq!(fast.critical, plain.critical, "{}", p.name);
    for (x, y) in fast.samples.iter().zip(&plain.samples) {
        assert_eq!((x.p0, x.c0), (y.p0, y.c0));
        for (i, (sx, sy)) in x.status.iter().zip(&y.status).enumerate() {
            match (sx, sy) {
                (Status::Feasible(a), Status::Feasible(b)) => assert_eq!(a, b),
                (Status::Infeasible(ray), Status::Infeasible(_)) => {
                    let (rows, bounds) = classes::outer_rows(
                        p,
                        d,
                        x.p0,
                        &fast.classes.walls,
                        &fast.classes.chains,
                        &fast.sides[i],
                        x.c0,
                        0.0,
                    );
                    classes::exact::verify_ray(&rows, ray, &bounds).expect("exact ray");
                }
                (Status::Undecided, Status::Undecided) => {}
                (a, b) => panic!(
                    "{}: start {} class {i}: spans {a:?}, plain {b:?}",
                    p.name, x.c0
                ),
            }
        }
    }
    assert!(
        fast.solves < plain.solves,
        "{}: {} >= {}",
        p.name,
        fast.solves,
        plain.solves
    );
    (fast.solves, plain.solves)
}

#[test]
fn spans_change_no_outcome_of_the_shipped_sweeps() {
    let mut counts = Vec::new();
    for name in ["bypass", "encounter", "pillar-point"] {
        let p = topocert::spec::load(
            &root().join(format!("specs/{name}.toml")),
            &LoadOptions::default(),
        )
        .expect("spec");
        counts.push(assert_spans_agree(&p));
    }
    // bypass: 80 programs with spans against 184 without
    assert_eq!(counts[0], (80, 184));
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 12, ..Default::default() })]

    #[test]
    fn spans_change_no_outcome_on_random_forests(
        trees in proptest::collection::vec((2.0..9.0f64, -2.5..2.5f64, 0.2..0.6f64), 1..=3),
    ) {
        let text = forest_text(&trees);
        let p = load_bytes(Path::new("f.toml"), text.as_bytes(), &LoadOptions::default())
            .expect("spec");
        assert_spans_agree(&p);
    }
}

/// The sweep with cost bounds against the sweep with spans only, which
/// solves every inner program. At every start of both, the same optimal
/// class. Each dominated pair's bound lies below what its inner program
/// found there (a feasible class's cost) and above the start's optimum,
/// and every other pair has the same outcome (bit-equal trajectories).
/// Where the optimum changes, the two sweeps are the same. Returns the
/// programs of both and the dominated pairs.
fn assert_bounds_agree(p: &topocert::spec::Problem) -> (usize, usize, usize) {
    let d = p.dynamics.as_ref().expect("dynamics");
    let g = topocert::grid::rasterize(p);
    let bb = p.init.bbox();
    let piece = StartPiece::across(bb.lo[0], bb.lo[1], bb.hi[1]);
    let cl = classes::build(p, d, &g, bb.lo[0]);
    let tol = g.h * 0.1;
    let fast = classes::sweep(p, d, &g, cl.clone(), piece, 0.0, 21, tol);
    let full = classes::sweep_with(p, d, &g, cl, piece, 0.0, 21, tol, classes::Shortcuts::Spans);
    let kind = |s: &Status| std::mem::discriminant(s);
    let changes = full
        .samples
        .windows(2)
        .any(|w| w[0].optimal() != w[1].optimal());
    let mut dominated = 0;
    let mut shared = 0;
    for x in &fast.samples {
        let Some(y) = full.samples.iter().find(|y| (y.p0, y.c0) == (x.p0, x.c0)) else {
            assert!(!changes, "{}: a sample only the bounds have", p.name);
            continue;
        };
        shared += 1;
        assert_eq!(x.optimal(), y.optimal(), "{}: start {}", p.name, x.c0);
        let least = y.optimal().map(|i| match &y.status[i] {
            Status::Feasible(t) => t.cost,
            _ => unreachable!("the optimum is feasible"),
        });
        for (i, (sx, sy)) in x.status.iter().zip(&y.status).enumerate() {
            match (sx, sy) {
                (Status::Dominated(lb), _) => {
                    dominated += 1;
                    let least = least.expect("a dominated pair beside a feasible class");
                    assert!(*lb > least, "{}: start {} class {i}", p.name, x.c0);
                    if let Status::Feasible(t) = sy {
                        assert!(
                            *lb <= t.cost + 1e-9 * t.cost.abs().max(1.0),
                            "{}: start {} class {i}: bound {lb} above the cost {}",
                            p.name,
                            x.c0,
                            t.cost
                        );
                    }
                }
                (Status::Feasible(a), Status::Feasible(b)) => assert_eq!(a, b),
                (a, b) => assert_eq!(kind(a), kind(b), "{}: start {} class {i}", p.name, x.c0),
            }
        }
    }
    assert!(shared > 0, "{}", p.name);
    if changes {
        assert_eq!(fast.samples, full.samples, "{}", p.name);
        assert_eq!(fast.critical, full.critical, "{}", p.name);
        assert_eq!(dominated, 0, "{}", p.name);
    }
    (fast.solves, full.solves, dominated)
}

#[test]
fn cost_bounds_change_no_optimum_of_the_shipped_sweeps() {
    let mut counts = Vec::new();
    for name in ["slalom", "bypass", "bypass-far", "pillar-point"] {
        let p = topocert::spec::load(
            &root().join(format!("specs/{name}.toml")),
            &LoadOptions::default(),
        )
        .expect("spec");
        counts.push(assert_bounds_agree(&p));
    }
    // the slalom, one class cheapest throughout: 54 programs against 308
    assert_eq!(counts[0], (54, 308, 183));
    // bypass: two classes, so no bounds: the same 80 programs
    assert_eq!(counts[1], (80, 80, 0));
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 12, ..Default::default() })]

    #[test]
    fn cost_bounds_change_no_optimum_on_random_forests(
        trees in proptest::collection::vec((2.0..9.0f64, -2.5..2.5f64, 0.2..0.6f64), 1..=3),
    ) {
        let text = forest_text(&trees);
        let p = load_bytes(Path::new("f.toml"), text.as_bytes(), &LoadOptions::default())
            .expect("spec");
        assert_bounds_agree(&p);
    }
}
