//! Properties with known answers (proptest): counts against petgraph,
//! translation invariance, annuli are noncontractible, refinement never flips
//! a certified answer, every certificate re-checks, and the parser never
//! panics on random input.

use petgraph::graph::UnGraph;
use proptest::prelude::*;
use std::path::Path;
use topocert::analysis::{Verdict, verify};
use topocert::certificate::{CheckOutcome, check};
use topocert::grid::{Cstr, rasterize};
use topocert::spec::{LoadOptions, Problem, load_bytes};
use topocert::topology::{betti, free_labels};

fn load(text: &str) -> Option<Problem> {
    load_bytes(
        Path::new("prop.toml"),
        text.as_bytes(),
        &LoadOptions::default(),
    )
    .ok()
}

fn header(cell: f64, lo: [f64; 2], hi: [f64; 2]) -> String {
    format!(
        "version = 1\nname = \"prop\"\n[space]\naxes = [\"x\", \"y\"]\nbounds = [[{}, {}], [{}, {}]]\ncell = {cell}\n",
        lo[0], hi[0], lo[1], hi[1]
    )
}

#[derive(Debug, Clone)]
enum Ob {
    Disc([f64; 2], f64),
    Rect([f64; 2], [f64; 2], f64),
    Capsule([f64; 2], [f64; 2], f64),
    Annulus([f64; 2], f64, f64),
    Segment([f64; 2], [f64; 2]),
}

fn ob_toml(o: &Ob, d: [f64; 2]) -> String {
    let p = |q: [f64; 2]| format!("[{}, {}]", q[0] + d[0], q[1] + d[1]);
    match o {
        Ob::Disc(c, r) => format!(
            "[[obstacles]]\nkind = \"disc\"\ncenter = {}\nradius = {r}\n",
            p(*c)
        ),
        Ob::Rect(c, s, a) => format!(
            "[[obstacles]]\nkind = \"rect\"\ncenter = {}\nsize = [{}, {}]\nangle = {a}\n",
            p(*c),
            s[0],
            s[1]
        ),
        Ob::Capsule(a, b, r) => format!(
            "[[obstacles]]\nkind = \"capsule\"\nfrom = {}\nto = {}\nradius = {r}\n",
            p(*a),
            p(*b)
        ),
        Ob::Annulus(c, i, o) => format!(
            "[[obstacles]]\nkind = \"annulus\"\ncenter = {}\ninner = {i}\nouter = {o}\n",
            p(*c)
        ),
        Ob::Segment(a, b) => format!(
            "[[obstacles]]\nkind = \"segment\"\nfrom = {}\nto = {}\n",
            p(*a),
            p(*b)
        ),
    }
}

fn pt() -> impl Strategy<Value = [f64; 2]> {
    (1.0..9.0f64, 1.0..9.0f64).prop_map(|(x, y)| [x, y])
}

fn obstacle() -> impl Strategy<Value = Ob> {
    prop_oneof![
        (pt(), 0.2..1.5f64).prop_map(|(c, r)| Ob::Disc(c, r)),
        (pt(), (0.2..2.0f64, 0.2..2.0f64), -1.0..1.0f64).prop_map(|(c, s, a)| Ob::Rect(
            c,
            [s.0, s.1],
            a
        )),
        (pt(), pt(), 0.1..0.6f64).prop_map(|(a, b, r)| Ob::Capsule(a, b, r)),
        (pt(), 0.3..1.0f64, 0.1..0.8f64).prop_map(|(c, i, w)| Ob::Annulus(c, i, i + w)),
        (pt(), pt()).prop_map(|(a, b)| Ob::Segment(a, b)),
    ]
}

fn set_shape() -> impl Strategy<Value = String> {
    prop_oneof![
        (pt(), 0.3..1.0f64, 0.3..1.5f64).prop_map(|(c, i, w)| format!(
            "kind = \"annulus\"\ncenter = [{}, {}]\ninner = {i}\nouter = {}\n",
            c[0],
            c[1],
            i + w
        )),
        (pt(), 0.3..2.0f64).prop_map(|(c, s)| format!(
            "kind = \"rect\"\ncenter = [{}, {}]\nsize = [{s}, {s}]\n",
            c[0], c[1]
        )),
        (pt(), 0.2..1.0f64).prop_map(|(c, r)| format!(
            "kind = \"disc\"\ncenter = [{}, {}]\nradius = {r}\n",
            c[0], c[1]
        )),
        pt().prop_map(|c| format!("kind = \"point\"\nat = [{}, {}]\n", c[0], c[1])),
        (pt(), 0.5..3.0f64).prop_map(|(c, s)| format!(
            "kind = \"loop\"\npoints = [[{}, {}], [{}, {}], [{}, {}], [{}, {}]]\n",
            c[0] - s / 2.0,
            c[1] - s / 2.0,
            c[0] + s / 2.0,
            c[1] - s / 2.0,
            c[0] + s / 2.0,
            c[1] + s / 2.0,
            c[0] - s / 2.0,
            c[1] + s / 2.0
        )),
    ]
}

fn spec(obs: &[Ob], init: &str, goal: &str, cell: f64) -> String {
    let mut s = header(cell, [0.0, 0.0], [10.0, 10.0]);
    for o in obs {
        s.push_str(&ob_toml(o, [0.0, 0.0]));
    }
    s.push_str(&format!("[init]\n{init}[goal]\n{goal}"));
    s
}

/// b0, b1 from the cell graph with petgraph, independently of the run labeling.
fn petgraph_betti(p: &Problem) -> (usize, usize) {
    let g = rasterize(p);
    let idx = |i: usize, j: usize| j * g.nx + i;
    let mut free = UnGraph::<(), ()>::new_undirected();
    let mut blocked = UnGraph::<(), ()>::new_undirected();
    let fnodes: Vec<_> = (0..g.nx * g.ny).map(|_| free.add_node(())).collect();
    let bnodes: Vec<_> = (0..g.nx * g.ny).map(|_| blocked.add_node(())).collect();
    let outside = blocked.add_node(());
    let (mut nfree, mut nblocked) = (0, 0);
    for j in 0..g.ny {
        for i in 0..g.nx {
            let b = g.cstr(i, j) == Cstr::Blocked;
            if b {
                nblocked += 1;
                if i == 0 || j == 0 || i + 1 == g.nx || j + 1 == g.ny {
                    blocked.add_edge(bnodes[idx(i, j)], outside, ());
                }
            } else {
                nfree += 1;
            }
            for (di, dj) in [(1i64, 0i64), (0, 1), (1, 1), (-1, 1)] {
                let (ni, nj) = (i as i64 + di, j as i64 + dj);
                if ni < 0 || nj < 0 || ni as usize >= g.nx || nj as usize >= g.ny {
                    continue;
                }
                let (ni, nj) = (ni as usize, nj as usize);
                let nb = g.cstr(ni, nj) == Cstr::Blocked;
                if !b && !nb {
                    free.add_edge(fnodes[idx(i, j)], fnodes[idx(ni, nj)], ());
                }
                if b && nb && (di == 0 || dj == 0) {
                    blocked.add_edge(bnodes[idx(i, j)], bnodes[idx(ni, nj)], ());
                }
            }
        }
    }
    // isolated nodes of the other kind count as components: subtract them
    let c_free = petgraph::algo::connected_components(&free) - nblocked;
    let c_blocked = petgraph::algo::connected_components(&blocked) - nfree;
    (c_free, c_blocked - 1)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn components_and_holes_match_the_cell_graph(obs in prop::collection::vec(obstacle(), 0..6)) {
        let text = spec(&obs, "kind = \"point\"\nat = [0.05, 0.05]\n", "kind = \"point\"\nat = [9.95, 9.95]\n", 0.25);
        let Some(p) = load(&text) else { return Ok(()) };
        let g = rasterize(&p);
        let b = betti(&g, &free_labels(&g));
        prop_assert_eq!((b.components, b.holes), petgraph_betti(&p));
    }

    #[test]
    fn an_annulus_around_an_obstacle_is_noncontractible(
        c in (4.0..6.0f64, 4.0..6.0f64), r in 0.2..0.8f64, gap in 0.1..0.5f64, w in 0.6..1.5f64, kind in 0..3u8,
    ) {
        let ob = match kind {
            0 => Ob::Disc([c.0, c.1], r),
            1 => Ob::Rect([c.0, c.1], [r, r], 0.3),
            _ => Ob::Segment([c.0 - r / 2.0, c.1], [c.0 + r / 2.0, c.1]),
        };
        let inner = r + gap;
        let init = format!("kind = \"annulus\"\ncenter = [{}, {}]\ninner = {inner}\nouter = {}\n", c.0, c.1, inner + w);
        let text = spec(&[ob], &init, "kind = \"rect\"\ncenter = [9.5, 9.5]\nsize = [0.4, 0.4]\n", 0.1);
        let p = load(&text).expect("valid spec");
        let a = verify(&p);
        prop_assert_eq!(a.report.init.contractible, Some(false));
        prop_assert_eq!(a.report.verdict, Verdict::ContinuousInfeasible);
        prop_assert_eq!(check(&p, &a.certificate), CheckOutcome::Valid { claims: a.certificate.claims.len() });
    }

    #[test]
    fn translating_by_whole_cells_keeps_the_verdict(
        obs in prop::collection::vec(obstacle(), 1..4), init in set_shape(), goal in set_shape(), k in -20i32..20, m in -20i32..20,
    ) {
        let h = 0.2;
        let d = [k as f64 * h, m as f64 * h];
        let Some(p0) = load(&spec(&obs, &init, &goal, h)) else { return Ok(()) };
        let mut t = header(h, [d[0], d[1]], [10.0 + d[0], 10.0 + d[1]]);
        for o in &obs {
            t.push_str(&ob_toml(o, d));
        }
        let shift = |s: &str| -> String {
            // shift every [a, b] pair in a set's TOML
            let mut out = String::new();
            let mut rest = s;
            while let Some(i) = rest.find('[') {
                out.push_str(&rest[..i]);
                let j = rest[i..].find(']').map(|j| i + j).unwrap_or(rest.len() - 1);
                let inner = &rest[i + 1..j];
                if inner.contains('[') {
                    out.push('[');
                    rest = &rest[i + 1..];
                    continue;
                }
                let nums: Vec<f64> = inner.split(',').filter_map(|x| x.trim().parse().ok()).collect();
                assert_eq!(nums.len(), 2, "a point: {inner}");
                out.push_str(&format!("[{}, {}]", nums[0] + d[0], nums[1] + d[1]));
                rest = &rest[j + 1..];
            }
            out.push_str(rest);
            out
        };
        let shift_set = |s: &str| -> String {
            s.lines()
                .map(|l| if l.starts_with("size") { format!("{l}\n") } else { format!("{}\n", shift(l)) })
                .collect()
        };
        t.push_str(&format!("[init]\n{}[goal]\n{}", shift_set(&init), shift_set(&goal)));
        let p1 = match load_bytes(Path::new("prop.toml"), t.as_bytes(), &LoadOptions::default()) {
            Ok(p) => p,
            Err(e) => panic!("translated spec loads: {:?}\n{t}", e.problems().iter().map(|p| p.to_string()).collect::<Vec<_>>()),
        };
        let (a0, a1) = (verify(&p0), verify(&p1));
        prop_assert_eq!(a0.report.verdict, a1.report.verdict);
        prop_assert_eq!(a0.report.init.contractible, a1.report.init.contractible);
        prop_assert_eq!(a0.report.goal.contractible, a1.report.goal.contractible);
    }

    #[test]
    fn refining_the_cell_never_flips_a_certified_answer(
        obs in prop::collection::vec(obstacle(), 1..4), init in set_shape(), goal in set_shape(),
    ) {
        let Some(coarse) = load(&spec(&obs, &init, &goal, 0.4)) else { return Ok(()) };
        let fine = load(&spec(&obs, &init, &goal, 0.2)).expect("same spec, finer cell");
        let (a, b) = (verify(&coarse), verify(&fine));
        for (x, y) in [(a.report.init.contractible, b.report.init.contractible), (a.report.goal.contractible, b.report.goal.contractible)] {
            if let (Some(x), Some(y)) = (x, y) {
                prop_assert_eq!(x, y);
            }
        }
        let certified = |v: Verdict| matches!(v, Verdict::ContinuousInfeasible | Verdict::Infeasible | Verdict::NoObstruction);
        if certified(a.report.verdict) && certified(b.report.verdict) {
            prop_assert_eq!(a.report.verdict, b.report.verdict);
        }
    }

    #[test]
    fn every_emitted_certificate_checks(
        obs in prop::collection::vec(obstacle(), 0..5), init in set_shape(), goal in set_shape(),
    ) {
        let Some(p) = load(&spec(&obs, &init, &goal, 0.2)) else { return Ok(()) };
        let a = verify(&p);
        if a.report.verdict != Verdict::InvalidSpec {
            prop_assert_eq!(check(&p, &a.certificate), CheckOutcome::Valid { claims: a.certificate.claims.len() });
        }
    }

    #[test]
    fn random_bytes_never_panic_the_parser(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let _ = load_bytes(Path::new("fuzz.toml"), &bytes, &LoadOptions::default());
    }

    #[test]
    fn random_toml_never_panics(
        lines in prop::collection::vec((
            prop::sample::select(vec!["version", "name", "kind", "at", "from", "to", "points", "center", "size", "radius",
                "inner", "outer", "parts", "holes", "bounds", "cell", "axes", "angle", "image", "env", "model", "dt"]),
            prop::sample::select(vec!["1", "-1", "0.0", "nan", "inf", "\"x\"", "[1.0, 2.0]", "[[0.0, 1.0], [0.0, 1.0]]",
                "[[0.0,0.0],[1.0,0.0],[0.0,1.0]]", "\"disc\"", "\"union\"", "[]", "{ kind = \"point\", at = [1.0, 1.0] }", "true"]),
            prop::sample::select(vec!["", "[space]", "[init]", "[goal]", "[[obstacles]]", "[map]", "[dynamics]", "[train]", "[footprint]"]),
        ), 0..30),
    ) {
        let mut s = String::new();
        for (k, v, table) in lines {
            if !table.is_empty() {
                s.push_str(table);
                s.push('\n');
            }
            s.push_str(&format!("{k} = {v}\n"));
        }
        if let Some(p) = load(&s) {
            let _ = verify(&p);
        }
    }
}
