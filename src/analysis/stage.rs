//! The class stage: where X_init is analyzed (the curve itself, slices of
//! a region, members of a union), the walls and classes built there, the
//! sweep of convex programs, and the decision of each part.

use super::decide::{decide_classes, decide_prefixes, not_analyzed};
use super::report::{ClassStats, GraphStats};
use super::{ClassOutcome, Decision, Options, Reason, ReasonKind, Verdict, ms};
use crate::certificate::Claim;
use crate::classes;
use crate::geometry::Shape;
use crate::grid::Grid;
use crate::kernel::starts::StartSet;
use crate::spec::{Dynamics, Problem};
use std::time::Instant;

/// The class analysis of X_init: by member of a union, by slice of a
/// region, or of the point or curve itself.
pub fn decide(p: &Problem, d: &Dynamics, g: &Grid, opts: &Options) -> (Decision, ClassOutcome) {
    set_classes(p, d, g, opts, &StartSet::new(&p.init, Some(d)))
}

/// The class analysis of `set`, X_init of `p` taken apart.
fn set_classes(
    p: &Problem,
    d: &Dynamics,
    g: &Grid,
    opts: &Options,
    set: &StartSet,
) -> (Decision, ClassOutcome) {
    match (set, &p.init) {
        (StartSet::Union(members), Shape::Union(shapes)) => {
            union_classes(p, d, g, opts, members, shapes)
        }
        (StartSet::Region(region), _) => {
            region_classes(p, d, g, opts, &region_slices(p, d, region, g.h))
        }
        _ => decided(p, d, g, opts, set),
    }
}

/// Runs the class stage on the starts of `set` (a point or curve of X_init,
/// or a slice of a region) and decides.
fn decided(
    p: &Problem,
    d: &Dynamics,
    g: &Grid,
    opts: &Options,
    set: &StartSet,
) -> (Decision, ClassOutcome) {
    let t = Instant::now();
    let outcome = class_stage(p, d, g, opts, set);
    let class_ms = ms(t);
    let dec = match &outcome {
        ClassOutcome::Skipped(why) => not_analyzed(why),
        ClassOutcome::Searched(s, why) => {
            let mut dec = decide_prefixes(p, d, s, why);
            dec.facts.stats = Some(ClassStats {
                starts: s.starts.len(),
                classes: s.closed.len(),
                solves: s.solves,
                solves_per_s: s.solves as f64 / (class_ms / 1e3).max(1e-9),
                graph: None,
            });
            dec
        }
        ClassOutcome::Done(a) => {
            let mut dec = decide_classes(p, d, a);
            dec.facts.stats = Some(stats_of(a, class_ms));
            dec
        }
    };
    (dec, outcome)
}

fn stats_of(a: &classes::Analysis, class_ms: f64) -> ClassStats {
    ClassStats {
        starts: a.samples.len(),
        classes: a.sides.len(),
        solves: a.solves,
        solves_per_s: a.solves as f64 / (class_ms / 1e3).max(1e-9),
        graph: a.graph.as_ref().map(|gr| GraphStats {
            columns: gr.columns,
            intervals: gr.intervals,
            edges: gr.edges,
            sources: gr.sources,
            sinks: gr.sinks,
            paths: u64::try_from(gr.classes.paths).unwrap_or(u64::MAX),
            homotopy_classes: gr.classes.classes.len(),
            ms: gr.ms,
        }),
    }
}

/// How strong an obstruction a verdict is: no policy at all, then no
/// continuous one, then no optimal continuous one.
fn strength(v: Verdict) -> u8 {
    match v {
        Verdict::Infeasible => 3,
        Verdict::ContinuousInfeasible => 2,
        Verdict::ContinuousSuboptimal => 1,
        _ => 0,
    }
}

/// What one connected part of X_init (a slice of a region, a member of a
/// union) decided.
struct Part {
    /// Where it is, in words, for the part list of an `inconclusive`.
    name: String,
    /// Put before the detail of each of its reasons, when it decides.
    context: String,
    decision: Decision,
    outcome: ClassOutcome,
}

/// Each connected part of X_init is a subset of it, and a continuous policy
/// on X_init is one on the part, so an obstruction on a part holds for
/// X_init: the strongest one decides (no policy at all, then no continuous
/// one, then no optimal continuous one; the first part on ties), with its
/// reasons set in context. When no part has one the verdict is
/// `inconclusive` for `kind`, with the detail `why` gives from the parts'
/// names, and the last part's outcome (`none` says why there is none).
fn strongest_part(
    parts: Vec<Part>,
    kind: ReasonKind,
    why: impl FnOnce(&[String]) -> String,
    none: impl FnOnce() -> String,
) -> (Decision, ClassOutcome) {
    let mut best: Option<(u8, Part)> = None;
    let mut names = Vec::new();
    let mut last = None;
    for part in parts {
        let k = strength(part.decision.verdict);
        if k > 0 && best.as_ref().is_none_or(|b| k > b.0) {
            best = Some((k, part));
            continue;
        }
        names.push(part.name);
        last = Some(part.outcome);
    }
    if let Some((_, mut part)) = best {
        for reason in part.decision.reasons.iter_mut() {
            reason.detail = format!("{}: {}", part.context, reason.detail);
        }
        return (part.decision, part.outcome);
    }
    let reason = Reason::new(kind, why(&names));
    (
        Decision::new(Verdict::Inconclusive, None, reason, vec![]),
        last.unwrap_or_else(|| ClassOutcome::Skipped(none())),
    )
}

/// The class analysis of a union X_init, member by member
/// ([`strongest_part`]); the deciding member's walls claim names it, and
/// `check` then takes it as X_init. Without an obstruction on any member
/// the verdict is `inconclusive`: members that meet may together force what
/// none forces alone.
fn union_classes(
    p: &Problem,
    d: &Dynamics,
    g: &Grid,
    opts: &Options,
    members: &[StartSet],
    shapes: &[Shape],
) -> (Decision, ClassOutcome) {
    let parts = members
        .iter()
        .zip(shapes)
        .enumerate()
        .map(|(j, (set, shape))| {
            let member = Problem {
                init: shape.clone(),
                ..p.clone()
            };
            let (mut decision, outcome) = set_classes(&member, d, g, opts, set);
            for c in decision.claims.iter_mut() {
                if let Claim::Walls { member, .. } = c {
                    *member = Some(j);
                }
            }
            let name = format!("member {j} (a {})", shape.kind());
            let said = decision
                .reasons
                .first()
                .map_or(String::new(), |x| format!(": {}", x.kind));
            Part {
                context: format!("on {name} of the union X_init (connected, so what no continuous policy can do there it cannot do on X_init)"),
                name: format!("{name}{said}"),
                decision,
                outcome,
            }
        })
        .collect();
    strongest_part(
        parts,
        ReasonKind::UnionMembers,
        |names| {
            format!(
                "no obstruction on any member of the union X_init analyzed alone ({}); members that meet may together force one, which this version does not analyze",
                names.join("; ")
            )
        },
        || "the union X_init has no members".into(),
    )
}

/// The class analysis of a region X_init, slice by slice
/// ([`strongest_part`]; a region whose far end cannot reach the goal in
/// time is `infeasible` even when its near end is only class-disjoint).
/// Without an obstruction on a slice the verdict is `inconclusive`: a slice
/// without one says nothing about the rest of the region.
fn region_classes(
    p: &Problem,
    d: &Dynamics,
    g: &Grid,
    opts: &Options,
    slices: &[Slice],
) -> (Decision, ClassOutcome) {
    let axis = |i: usize| p.axes[i].as_str();
    let (pa, ca) = (d.progress_axis, 1 - d.progress_axis);
    let kind = p.init.kind();
    let parts = slices
        .iter()
        .map(|&(p0, lo, hi)| {
            let slice = StartSet::Across {
                p0,
                lo,
                hi,
                points: vec![classes::pt(d, p0, lo), classes::pt(d, p0, hi)],
            };
            let (decision, outcome) = decided(p, d, g, opts, &slice);
            let slice = format!(
                "{}0 = {p0:.3}, {} in [{lo:.3}, {hi:.3}]",
                axis(pa),
                axis(ca)
            );
            Part {
                context: format!(
                    "on the slice {slice} of the X_init {kind} (a connected part of X_init, so what no continuous policy can do there it cannot do on X_init)"
                ),
                name: slice,
                decision,
                outcome,
            }
        })
        .collect();
    strongest_part(
        parts,
        ReasonKind::RegionSlices,
        |names| {
            if names.is_empty() {
                format!(
                    "no slice across the control axis fits inside the X_init {kind} with margin"
                )
            } else {
                format!(
                    "no obstruction on the slices of the X_init {kind} analyzed ({}); a region is decided here only by an obstruction on one of its slices",
                    names.join("; ")
                )
            }
        },
        || format!("no slice across the control axis fits inside the X_init {kind}"),
    )
}

/// Runs the class analysis on starts across the control axis (a point, a
/// segment or polyline of X_init, a slice of a region) or on a slanted
/// segment or polyline.
fn class_stage(
    p: &Problem,
    d: &Dynamics,
    g: &Grid,
    opts: &Options,
    set: &StartSet,
) -> ClassOutcome {
    let pa = d.progress_axis;
    let pts = match set {
        StartSet::Across { points, .. } | StartSet::Slanted(points) => points.clone(),
        _ => {
            return ClassOutcome::Skipped(format!(
                "the class analysis in this version needs X_init to be a point, segment or polyline, or a rect, polygon, disc or annulus, not a {}",
                p.init.kind()
            ));
        }
    };
    let n = classes::steps(d);
    for q in &pts {
        let pn = classes::progress_at(d, q[pa], n);
        if pn > p.bounds.hi[pa] || pn < p.bounds.lo[pa] {
            return ClassOutcome::Skipped(format!(
                "progress at the horizon ({pn}) is outside space.bounds"
            ));
        }
    }
    let (cl, pieces, slack) = if let StartSet::Across { p0, lo, hi, .. } = *set {
        (
            classes::build(p, d, g, p0),
            vec![classes::StartPiece::across(p0, lo, hi)],
            0.0,
        )
    } else {
        match slanted_pieces(p, d, &pts) {
            Ok((pieces, ahead, behind)) => (
                classes::build_until(p, d, g, ahead, Some(behind)),
                pieces,
                classes::slant_slack(p),
            ),
            Err(why) => return ClassOutcome::Skipped(why),
        }
    };
    let (cl, graph) = match limit_classes(p, d, g, opts, &pts, cl.clone()) {
        Ok(x) => x,
        // too many classes to enumerate: search the chains' prefixes for
        // class-disjointness (sound with every chain the walls give)
        Err(why) => {
            let m = cl.chains.len().max(4);
            let s = classes::prefix::search_and_optimize(
                p,
                d,
                g,
                cl,
                &pieces,
                slack,
                opts.coarse_starts,
                PREFIX_PROGRAMS_PER_CHAIN2 * m * m,
                PREFIX_PROGRAMS_PER_CHAIN2 * m * m,
            );
            return ClassOutcome::Searched(Box::new(s), why);
        }
    };
    let mut a = classes::sweep_pieces(
        p,
        d,
        g,
        cl,
        &pieces,
        slack,
        opts.coarse_starts,
        g.h * opts.bisect_cells,
    );
    a.graph = graph;
    ClassOutcome::Done(Box::new(a))
}

/// The prefix search's budget: this many outer LPs per chain squared (the
/// issue's target for random forests is at most 50 n^2 programs).
const PREFIX_PROGRAMS_PER_CHAIN2: usize = 50;

/// The interval graph's homotopy classes, and the walls' classes cut to
/// what the graph shows matters, within `--max-classes`.
fn limit_classes(
    p: &Problem,
    d: &Dynamics,
    g: &Grid,
    opts: &Options,
    pts: &[[f64; 2]],
    cl: classes::Classes,
) -> Result<(classes::Classes, Option<Box<classes::dag::Summary>>), String> {
    // the homotopy classes: source-to-sink paths of the interval graph
    let t = Instant::now();
    let graph = match classes::dag::IntervalDag::build(d, g, g.blocked_labels(), pts) {
        None => None,
        Some(dag) => match dag.classes(p, d, g, opts.max_classes) {
            Ok(c) => Some(Box::new(dag.summary(c, ms(t)))),
            Err(t) => {
                return Err(format!(
                    "the interval graph has {t}, beyond --max-classes {}",
                    t.max
                ));
            }
        },
    };
    // where the graph shows each hole passed on one side, a hole's walls
    // that do not form one chain need not multiply the classes
    let mut cl = match &graph {
        Some(gr) if gr.classes.one_side_per_hole() => cl.one_chain_per_hole(),
        _ => cl,
    };
    let count_of =
        |cl: &classes::Classes| 1u64.checked_shl(cl.chains.len() as u32).unwrap_or(u64::MAX);
    // too many classes of walls: drop the walls of holes every graph class
    // passes on the same side (they tell no classes apart; fewer walls are
    // sound), e.g. obstacles no start can reach the other side of
    if count_of(&cl) > opts.max_classes as u64
        && let Some(gr) = &graph
    {
        cl = cl.without_holes(&gr.classes.fixed_holes());
    }
    let count = count_of(&cl);
    if count > opts.max_classes as u64 {
        return Err(format!(
            "{count} classes of walls exceed --max-classes {}",
            opts.max_classes
        ));
    }
    Ok((cl, graph))
}

/// A segment of X_init across the control axis: (progress p0, lo, hi).
pub type Slice = (f64, f64, f64);

/// The chords of a region along the line `progress = p0`, as (lo, hi)
/// along the control axis.
fn chords(region: &Shape, d: &Dynamics, p0: f64) -> Vec<(f64, f64)> {
    let (pa, ca) = (d.progress_axis, 1 - d.progress_axis);
    match region {
        Shape::Rect { region, .. } | Shape::Polygon(region) => {
            let mut xs: Vec<f64> = region
                .edges()
                .filter(|(u, v)| (u[pa] <= p0) != (v[pa] <= p0))
                .map(|(u, v)| u[ca] + (p0 - u[pa]) / (v[pa] - u[pa]) * (v[ca] - u[ca]))
                .collect();
            xs.sort_by(f64::total_cmp);
            xs.chunks_exact(2).map(|c| (c[0], c[1])).collect()
        }
        Shape::Disc { center, radius } => {
            let off = p0 - center[pa];
            let h2 = radius * radius - off * off;
            if h2 > 0.0 {
                vec![(center[ca] - h2.sqrt(), center[ca] + h2.sqrt())]
            } else {
                vec![]
            }
        }
        Shape::Annulus {
            center,
            inner,
            outer,
        } => {
            // one chord past the hole, two beside it
            let off = p0 - center[pa];
            let (o2, i2) = (outer * outer - off * off, inner * inner - off * off);
            let c = center[ca];
            if o2 <= 0.0 {
                vec![]
            } else if i2 <= 0.0 {
                vec![(c - o2.sqrt(), c + o2.sqrt())]
            } else {
                vec![
                    (c - o2.sqrt(), c - i2.sqrt()),
                    (c + i2.sqrt(), c + o2.sqrt()),
                ]
            }
        }
        _ => vec![],
    }
}

/// For a region X_init (rect, polygon, disc, annulus) with `[dynamics]`:
/// the slices the class analysis looks at ([`region_slices`]). `None` when
/// X_init is not a region.
pub fn init_slices(p: &Problem, d: &Dynamics, cell: f64) -> Option<Vec<Slice>> {
    let set = StartSet::new(&p.init, Some(d));
    Some(region_slices(p, d, set.region()?, cell))
}

/// The slices of a region of X_init the class analysis looks at, nearest
/// the obstacles first (the end of the region the progress runs toward),
/// then the middle, then the far end; at each, the longest piece of the
/// line `progress = p0` inside the region, pulled in from the region's
/// boundary so that it lies inside with margin (the certificate checker
/// tests exactly that). An empty list when no slice fits.
fn region_slices(p: &Problem, d: &Dynamics, region: &Shape, cell: f64) -> Vec<Slice> {
    let pa = d.progress_axis;
    let b = region.bbox();
    let (lo, hi) = (b.lo[pa], b.hi[pa]);
    let inset = cell.min(0.25 * (hi - lo));
    let (near, far) = if d.progress_rate >= 0.0 {
        (hi - inset, lo + inset)
    } else {
        (lo + inset, hi - inset)
    };
    let tol = p.tolerance();
    let margin = 4.0 * tol;
    let mut out: Vec<Slice> = Vec::new();
    for p0 in [near, 0.5 * (lo + hi), far] {
        if out.iter().any(|s| s.0 == p0) {
            continue;
        }
        // the longest chord, pulled in until it lies inside with margin (a
        // chord near a curved or slanted boundary needs more than the margin
        // along itself: double the pull up to a quarter of its length)
        let inside = |a: f64, b: f64| {
            region.contains_segment(classes::pt(d, p0, a), classes::pt(d, p0, b), tol)
        };
        let best = chords(region, d, p0)
            .into_iter()
            .filter(|(a, b)| b - a > 2.0 * margin)
            .max_by(|x, y| (x.1 - x.0).total_cmp(&(y.1 - y.0)))
            .and_then(|(a, b)| {
                let mut m = margin;
                while m <= 0.25 * (b - a) {
                    if inside(a + m, b - m) {
                        return Some((a + m, b - m));
                    }
                    m *= 2.0;
                }
                None
            });
        if let Some((a, b)) = best {
            out.push((p0, a, b));
        }
    }
    out
}

/// A segment or polyline X_init whose points lie at different progress:
/// its straight pieces in order (each with its end furthest along the
/// progress direction first), and the progress of the vertex furthest along
/// and of the one furthest behind. The walls are cut at the steps of the
/// first and kept where the second also passes them within the horizon, so
/// every start passes every wall (progress is linear along each piece), and
/// one set of classes serves all pieces.
fn slanted_pieces(
    p: &Problem,
    d: &Dynamics,
    pts: &[[f64; 2]],
) -> Result<(Vec<classes::StartPiece>, f64, f64), String> {
    let (pa, ca) = (d.progress_axis, 1 - d.progress_axis);
    let ahead = |q: &[f64; 2]| q[pa] * d.progress_rate.signum();
    let mut pieces = Vec::new();
    for w in pts.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        if a == b {
            return Err("X_init has two equal consecutive points".into());
        }
        let (first, other) = if ahead(a) >= ahead(b) { (a, b) } else { (b, a) };
        pieces.push(classes::StartPiece {
            a: (first[pa], first[ca]),
            b: (other[pa], other[ca]),
        });
    }
    let by = |x: &&[f64; 2], y: &&[f64; 2]| ahead(x).total_cmp(&ahead(y));
    let (Some(front), Some(back)) = (pts.iter().max_by(by), pts.iter().min_by(by)) else {
        return Err("X_init has no points".into());
    };
    let horizon = d.horizon;
    if (front[pa] - back[pa]).abs() >= (d.progress_rate * horizon).abs() {
        return Err(format!(
            "the slanted X_init spans more progress than the horizon covers ({} along {})",
            (front[pa] - back[pa]).abs(),
            p.axes[pa]
        ));
    }
    Ok((pieces, front[pa], back[pa]))
}
