//! The class analysis's decision: from what the convex programs found per
//! start and class to a verdict, its reasons, the claims that prove it and
//! the class rows of the report. Pure: no solving happens here.

use super::report::{ClassRow, Gap};
use super::{Decision, Reason, ReasonKind, Verdict};
use crate::certificate::Claim;
use crate::classes::{self, Analysis, Sample, Status};
use crate::geometry::Pt;
use crate::spec::{Dynamics, Problem};

/// The verdict the class analysis `a` proves, with its reasons, claims and
/// report rows (the stats are the caller's: it timed the solves).
///
/// In order: a start from which every class is certified infeasible
/// (`infeasible`); every class certified infeasible from some start
/// (`continuous-infeasible`: a continuous policy cannot change class along
/// a connected X_init); some pair undecided with no class feasible from
/// every start (`inconclusive`); else a class feasible everywhere, and the
/// verdict says whether the optimal class changes ([`everywhere`]).
pub fn decide_classes(p: &Problem, d: &Dynamics, a: &Analysis) -> Decision {
    let cx = Ctx::new(p, d, a);
    let mut dec = if let Some(s) = a.samples.iter().find(|s| all_infeasible(s)) {
        cx.no_class_feasible(s)
    } else if let Some(w) = cx.witnesses() {
        cx.class_disjoint(&w)
    } else {
        cx.everywhere()
    };
    dec.facts.rows = cx.rows();
    dec.facts.critical_states = a.critical.iter().map(|&(p0, c)| cx.point(p0, c)).collect();
    dec
}

fn all_infeasible(s: &Sample) -> bool {
    s.status.iter().all(|x| matches!(x, Status::Infeasible(_)))
}

/// The analysis and the names of its classes.
struct Ctx<'a> {
    p: &'a Problem,
    d: &'a Dynamics,
    a: &'a Analysis,
    labels: Vec<String>,
}

impl<'a> Ctx<'a> {
    fn new(p: &'a Problem, d: &'a Dynamics, a: &'a Analysis) -> Ctx<'a> {
        let labels = a
            .sides
            .iter()
            .map(|s| classes::class_label(p, d, &a.classes, s))
            .collect();
        Ctx { p, d, a, labels }
    }

    fn m(&self) -> usize {
        self.a.sides.len()
    }

    fn point(&self, p0: f64, c: f64) -> Pt {
        classes::pt(self.d, p0, c)
    }

    fn solves(&self) -> String {
        format!("{} starts x {} classes", self.a.samples.len(), self.m())
    }

    /// A start in words: its control value, and its progress when the
    /// starts differ in it.
    fn start(&self, (p0, c): (f64, f64)) -> String {
        let ctrl = format!("{}0 = {c:.3}", self.p.axes[1 - self.d.progress_axis]);
        if self.a.slanted {
            format!("{ctrl} ({}0 = {p0:.3})", self.p.axes[self.d.progress_axis])
        } else {
            ctrl
        }
    }

    /// Per class: the starts it is feasible, infeasible, undecided and
    /// optimal from, and the interval graph's homotopy classes it stands for.
    fn rows(&self) -> Vec<ClassRow> {
        let a = self.a;
        let homotopy: Vec<Option<Vec<String>>> = match &a.graph {
            Some(gr) => gr
                .classes
                .matches(&a.classes, &a.sides)
                .iter()
                .map(|ks| {
                    Some(
                        ks.iter()
                            .map(|&k| gr.classes.label(self.p, self.d, &gr.classes.classes[k]))
                            .collect(),
                    )
                })
                .collect(),
            None => vec![None; self.m()],
        };
        (0..self.m())
            .zip(homotopy)
            .map(|(i, homotopy_classes)| {
                let count = |f: &dyn Fn(&Status) -> bool| {
                    a.samples.iter().filter(|s| f(&s.status[i])).count()
                };
                ClassRow {
                    id: i,
                    label: self.labels[i].clone(),
                    sides: a.sides[i].clone(),
                    feasible: count(&|x| matches!(x, Status::Feasible(_))),
                    infeasible: count(&|x| matches!(x, Status::Infeasible(_))),
                    undecided: count(&|x| matches!(x, Status::Undecided)),
                    dominated: count(&|x| matches!(x, Status::Dominated(_))),
                    optimal: a.samples.iter().filter(|s| s.optimal() == Some(i)).count(),
                    homotopy_classes,
                }
            })
            .collect()
    }

    fn walls_claim(&self) -> Claim {
        walls_claim(&self.a.classes)
    }

    /// The Farkas ray that class `i` is infeasible from start `s`, if it is.
    fn infeasible_claim(&self, i: usize, s: &Sample) -> Option<Claim> {
        match &s.status[i] {
            Status::Infeasible(y) => Some(Claim::ClassInfeasible {
                id: format!("class-{i}-infeasible"),
                label: self.labels[i].clone(),
                sides: self.a.sides[i].clone(),
                start: self.point(s.p0, s.c0),
                ray: y.clone(),
            }),
            _ => None,
        }
    }

    /// For every class, one trajectory that shows it feasible: its cheapest.
    fn feasible_claims(&self) -> Vec<Claim> {
        (0..self.m())
            .filter_map(|i| {
                let (s, t) = self
                    .a
                    .samples
                    .iter()
                    .filter_map(|s| match &s.status[i] {
                        Status::Feasible(t) => Some((s, t)),
                        _ => None,
                    })
                    .min_by(|x, y| x.1.cost.total_cmp(&y.1.cost))?;
                Some(Claim::ClassFeasible {
                    id: format!("class-{i}-feasible"),
                    label: self.labels[i].clone(),
                    sides: self.a.sides[i].clone(),
                    start: self.point(s.p0, s.c0),
                    accel: t.accel.clone(),
                    cost: t.cost,
                })
            })
            .collect()
    }

    /// `s` is a start from which every class is certified infeasible.
    fn no_class_feasible(&self, s: &Sample) -> Decision {
        let mut claims = vec![self.walls_claim()];
        claims.extend((0..self.m()).filter_map(|i| self.infeasible_claim(i, s)));
        claims.extend(self.feasible_claims());
        let detail = format!(
            "from the start {} no trajectory of any class reaches the goal safely ({} analyzed)",
            self.start((s.p0, s.c0)),
            self.solves()
        );
        Decision::new(
            Verdict::Infeasible,
            None,
            Reason::new(ReasonKind::NoClassFeasible, detail),
            claims,
        )
    }

    /// For every class, a start it is certified infeasible from, if all have one.
    fn witnesses(&self) -> Option<Vec<&'a Sample>> {
        if self.m() == 0 {
            return None;
        }
        (0..self.m())
            .map(|i| {
                self.a
                    .samples
                    .iter()
                    .find(|s| matches!(s.status[i], Status::Infeasible(_)))
            })
            .collect()
    }

    /// Where each class is the only one feasible, in words.
    fn only_passes(&self) -> Vec<String> {
        let (a, m, pa) = (self.a, self.m(), self.d.progress_axis);
        (0..m)
            .filter_map(|i| {
                let only: Vec<&Sample> = a
                    .samples
                    .iter()
                    .filter(|s| {
                        s.feasible() == vec![i]
                            && (0..m)
                                .all(|j| j == i || matches!(s.status[j], Status::Infeasible(_)))
                    })
                    .collect();
                if only.is_empty() {
                    return None;
                }
                let range = |axis: usize, f: &dyn Fn(&Sample) -> f64| {
                    let (lo, hi) = only
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |r, s| {
                            (r.0.min(f(s)), r.1.max(f(s)))
                        });
                    format!("{} in [{lo:.3}, {hi:.3}]", self.p.axes[axis])
                };
                let mut at = vec![range(1 - pa, &|s| s.c0)];
                if a.slanted {
                    at.insert(0, range(pa, &|s| s.p0));
                }
                Some(format!(
                    "starts with {} can only pass as `{}`",
                    at.join(" and "),
                    self.labels[i]
                ))
            })
            .collect()
    }

    /// Every class is certified infeasible from some start (`w[i]`). The
    /// claims prove that 2 modes are needed; the sampled starts may need
    /// more classes to cover, which the detail says.
    fn class_disjoint(&self, w: &[&Sample]) -> Decision {
        let only = self.only_passes();
        let crit = self
            .a
            .critical
            .iter()
            .map(|(_, c)| format!("{c:.3}"))
            .collect::<Vec<_>>()
            .join(", ");
        let cover = match classes::min_cover(self.a) {
            Some(k) if k > 2 => format!("; the sampled starts need {k} classes to cover"),
            _ => String::new(),
        };
        let detail = format!(
            "no single class of trajectories is feasible from every start: {}; a continuous policy cannot change class along X_init, so it violates a constraint from some start in between (critical {} near {crit}; {} analyzed{cover})",
            if only.is_empty() {
                "every class fails from some start".to_string()
            } else {
                only.join("; ")
            },
            self.p.axes[1 - self.d.progress_axis],
            self.solves()
        );
        let mut claims = vec![self.walls_claim()];
        claims.extend(
            w.iter()
                .enumerate()
                .filter_map(|(i, s)| self.infeasible_claim(i, s)),
        );
        claims.extend(self.feasible_claims());
        Decision::new(
            Verdict::ContinuousInfeasible,
            Some(2),
            Reason::new(ReasonKind::ClassDisjoint, detail),
            claims,
        )
    }

    /// No class is certified infeasible from every start it must be: a
    /// class feasible from every start, or undecided pairs. With one, the
    /// optimal class may change along X_init (`continuous-suboptimal`), the
    /// walls may merge classes the interval graph tells apart
    /// (`inconclusive`), or nothing stands in a continuous policy's way.
    fn everywhere(&self) -> Decision {
        let a = self.a;
        let everywhere: Vec<usize> = (0..self.m())
            .filter(|&i| {
                a.samples
                    .iter()
                    .all(|s| matches!(s.status[i], Status::Feasible(_)))
            })
            .collect();
        if everywhere.is_empty() {
            let detail = format!(
                "some (start, class) pairs are undecided at cell {}; try a finer --cell",
                self.p.cell
            );
            return Decision::new(
                Verdict::Inconclusive,
                None,
                Reason::new(ReasonKind::ClassesUndecided, detail),
                vec![],
            );
        }
        let mut claims = vec![self.walls_claim()];
        claims.extend(self.feasible_claims());
        let opt: Vec<Option<usize>> = a.samples.iter().map(|s| s.optimal()).collect();
        let unseen = a
            .graph
            .as_ref()
            .map(|gr| gr.classes.unseen(&a.classes))
            .filter(|u| !u.is_empty());
        let mut dec = if opt.windows(2).any(|w| w[0] != w[1]) {
            self.class_switch(&everywhere)
        } else if let Some(unseen) = unseen {
            self.classes_merged(&unseen)
        } else {
            let best = opt.first().copied().flatten().unwrap_or(everywhere[0]);
            self.no_obstruction(best)
        };
        dec.claims = claims;
        dec
    }

    /// The optimal class changes along X_init, and the classes in
    /// `everywhere` are feasible from every start: the best of them is what
    /// a continuous policy can do, and the gap is what it gives up.
    fn class_switch(&self, everywhere: &[usize]) -> Decision {
        let a = self.a;
        let cost = |s: &Sample, i: usize| match &s.status[i] {
            Status::Feasible(t) => t.cost,
            _ => f64::INFINITY,
        };
        let best = |s: &Sample| {
            s.feasible()
                .iter()
                .map(|&i| cost(s, i))
                .fold(f64::INFINITY, f64::min)
        };
        let gaps: Vec<Gap> = everywhere
            .iter()
            .map(|&i| {
                let g: Vec<f64> = a.samples.iter().map(|s| cost(s, i) - best(s)).collect();
                Gap {
                    class: i,
                    mean: g.iter().sum::<f64>() / g.len() as f64,
                    worst: g.iter().cloned().fold(0.0, f64::max),
                }
            })
            .collect();
        // gaps closer than the costs' tie tolerance are a tie, which the
        // first class wins (as in `Sample::optimal`)
        let scale = a
            .samples
            .iter()
            .map(best)
            .filter(|c| c.is_finite())
            .fold(1.0, f64::max);
        let least = gaps.iter().map(|g| g.mean).fold(f64::INFINITY, f64::min);
        let gap = gaps
            .into_iter()
            .find(|g| g.mean <= least + classes::COST_TIE * scale)
            .unwrap_or(Gap {
                class: 0,
                mean: 0.0,
                worst: 0.0,
            });
        let near: Vec<String> = a.critical.iter().map(|&q| self.start(q)).collect();
        let detail = format!(
            "every start can pass as `{}`, but the optimal class changes along X_init (near {}): no continuous policy is optimal (Theorem 1); the best single class costs {:.4} more on average and {:.4} more at worst than the per-start optimum (upper-bound costs from the inner programs)",
            self.labels[gap.class],
            near.join(", "),
            gap.mean,
            gap.worst
        );
        let mut dec = Decision::new(
            Verdict::ContinuousSuboptimal,
            Some(1),
            Reason::new(ReasonKind::ClassSwitch, detail),
            vec![],
        );
        dec.facts.gap = Some(gap);
        dec
    }

    /// The walls cannot tell the sides of an obstacle between two time
    /// steps apart, so one analyzed class may hide an obstruction.
    fn classes_merged(&self, unseen: &[String]) -> Decision {
        let detail = format!(
            "the interval graph has {} homotopy classes, but no wall at a time step meets {} (it lies between two steps of dt = {}), so the convex programs analyze its sides as one class; try a smaller dt",
            self.a
                .graph
                .as_ref()
                .map_or(0, |gr| gr.classes.classes.len()),
            unseen.join(", "),
            self.d.dt
        );
        Decision::new(
            Verdict::Inconclusive,
            None,
            Reason::new(ReasonKind::ClassesMerged, detail),
            vec![],
        )
    }

    /// Class `best` is feasible from every start and optimal throughout.
    fn no_obstruction(&self, best: usize) -> Decision {
        let undecided = self
            .a
            .samples
            .iter()
            .flat_map(|s| &s.status)
            .filter(|x| matches!(x, Status::Undecided))
            .count();
        let dominated = self
            .a
            .samples
            .iter()
            .flat_map(|s| &s.status)
            .filter(|x| matches!(x, Status::Dominated(_)))
            .count();
        let bounded = if dominated > 0 {
            format!(
                "; {dominated} pairs left unsolved, their certified cost bounds above the start's optimum"
            )
        } else {
            String::new()
        };
        let detail = format!(
            "class `{}` is feasible from every sampled start and optimal among the classes shown feasible there ({}; {undecided} pairs undecided{bounded}): a continuous policy is not ruled out",
            self.labels[best],
            self.solves()
        );
        Decision::new(
            Verdict::NoObstruction,
            Some(1),
            Reason::new(ReasonKind::NoObstruction, detail),
            vec![],
        )
    }
}

/// The class stage could not run: `why`.
pub fn not_analyzed(why: &str) -> Decision {
    Decision::new(
        Verdict::Inconclusive,
        None,
        Reason::new(
            ReasonKind::ClassesNotAnalyzed,
            format!("no topological obstruction; {why}"),
        ),
        vec![],
    )
}

/// The verdict of a prefix search ([`classes::prefix`]), where the classes
/// were too many to enumerate (`why`). Every prefix closed: each class is
/// infeasible from some start (`continuous-infeasible`, `class-disjoint`),
/// or from one start all of them (`infeasible`, `no-class-feasible`), with
/// one `prefix-infeasible` claim per closed prefix. Otherwise
/// `inconclusive`: a class no sampled start refutes, or the budget, with
/// the cost comparison (Theorem 1) not done over that many classes.
pub fn decide_prefixes(
    p: &Problem,
    d: &Dynamics,
    s: &classes::prefix::PrefixSearch,
    why: &str,
) -> Decision {
    use crate::kernel::walls::{chain_order, prefixes_cover};
    use classes::prefix::Ended;
    let cl = &s.classes;
    let order = chain_order(&cl.walls, &cl.chains);
    let m = cl.chains.len();
    let words = |sides: &[bool]| {
        if sides.is_empty() {
            return "any class".to_string();
        }
        sides
            .iter()
            .zip(&order)
            .map(|(&up, &j)| {
                format!(
                    "`{}`: {}",
                    cl.chain_obstacle[j],
                    classes::side_word(p, d, up)
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let analyzed = format!(
        "{} sampled starts, {} chains ({} classes), {} outer LPs, {} prefixes closed",
        s.starts.len(),
        m,
        if m < 64 {
            (1u64 << m).to_string()
        } else {
            format!("2^{m}")
        },
        s.solves,
        s.closed.len()
    );
    let ctrl = &p.axes[1 - d.progress_axis];
    match &s.ended {
        Ended::AllClosed => {
            let mut claims = vec![walls_claim(cl)];
            claims.extend(
                s.closed
                    .iter()
                    .enumerate()
                    .map(|(i, c)| Claim::PrefixInfeasible {
                        id: format!("prefix-{i}-infeasible"),
                        label: words(&c.sides),
                        sides: c.sides.clone(),
                        start: classes::pt(d, c.p0, c.c0),
                        ray: c.ray.clone(),
                    }),
            );
            // one start that refutes every class: no policy at all
            let one = s.starts.iter().find(|&&(p0, c0)| {
                let mine: Vec<&[bool]> = s
                    .closed
                    .iter()
                    .filter(|c| c.p0 == p0 && c.c0 == c0)
                    .map(|c| c.sides.as_slice())
                    .collect();
                prefixes_cover(m, &mine)
            });
            if let Some(&(_, c0)) = one {
                return Decision::new(
                    Verdict::Infeasible,
                    None,
                    Reason::new(
                        ReasonKind::NoClassFeasible,
                        format!(
                            "from the start {ctrl}0 = {c0:.3} no trajectory of any class reaches the goal safely ({analyzed}, searched by prefixes: {why})"
                        ),
                    ),
                    claims,
                );
            }
            let cs: Vec<String> = s.closed.iter().map(|c| format!("{:.3}", c.c0)).collect();
            let mut cs = cs;
            cs.dedup();
            Decision::new(
                Verdict::ContinuousInfeasible,
                Some(2),
                Reason::new(
                    ReasonKind::ClassDisjoint,
                    format!(
                        "no single class of trajectories is feasible from every start: each of the {} prefixes of sides is infeasible from one of the starts {ctrl}0 = {}, and together they cover every class; a continuous policy cannot change class along X_init, so it violates a constraint from some start in between ({analyzed}; the classes were searched by prefixes: {why})",
                        s.closed.len(),
                        cs.join(", ")
                    ),
                ),
                claims,
            )
        }
        Ended::Open(sides) if s.optima.is_empty() => Decision::new(
            Verdict::Inconclusive,
            None,
            Reason::new(
                ReasonKind::ClassesNotAnalyzed,
                format!(
                    "no topological obstruction; {why}; searched by prefixes instead: the class {} is refuted from none of the sampled starts, so class-disjointness is not shown, and the cheapest classes were not searched ({analyzed})",
                    words(sides)
                ),
            ),
            vec![],
        ),
        Ended::Open(sides) => optima_decision(p, d, s, &words(sides), &analyzed, why),
        Ended::Budget => Decision::new(
            Verdict::Inconclusive,
            None,
            Reason::new(
                ReasonKind::ClassesNotAnalyzed,
                format!(
                    "no topological obstruction; {why}; the prefix search ran out of its budget of outer LPs before it closed every prefix ({analyzed})"
                ),
            ),
            vec![],
        ),
    }
}

/// Where no prefix search closed every class: the cheapest class from each
/// sampled start decides, as the enumeration's `everywhere` does. Every
/// optimum must be certain (no cheaper class left undecided) and every
/// obstacle the trajectories pass must carry a chain of walls (one between
/// two time steps would hide its sides), else `inconclusive`. One optimal
/// class throughout: `no-obstruction`; the optimum changes between sampled
/// starts: `continuous-suboptimal` (Theorem 1, from the inner programs'
/// costs, as in the enumeration). The claims: the walls and one feasible
/// trajectory of each optimal class.
fn optima_decision(
    p: &Problem,
    d: &Dynamics,
    s: &classes::prefix::PrefixSearch,
    open: &str,
    analyzed: &str,
    why: &str,
) -> Decision {
    use crate::kernel::walls::chain_order;
    let cl = &s.classes;
    let ctrl = &p.axes[1 - d.progress_axis];
    let undecided = |detail: String| {
        Decision::new(
            Verdict::Inconclusive,
            None,
            Reason::new(ReasonKind::ClassesUndecided, detail),
            vec![],
        )
    };
    if let Some(o) = s.optima.iter().find(|o| !o.certain || o.best.is_none()) {
        return undecided(format!(
            "no topological obstruction; {why}; searched by prefixes: the class {open} is refuted from no sampled start, and from the start {ctrl}0 = {:.3} no class is shown feasible or the search ran out of its budget ({analyzed}); try a finer --cell",
            o.c0
        ));
    }
    // an obstacle within reach with no wall: its sides are not told apart
    let pa = d.progress_axis;
    let n = classes::steps(d);
    let (plo, phi) = s
        .starts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(p0, _)| {
            (a.min(p0), b.max(classes::progress_at(d, p0, n)))
        });
    let walled: std::collections::BTreeSet<&str> =
        cl.wall_obstacle.iter().map(String::as_str).collect();
    let reach = p.footprint_radius;
    let unseen: Vec<&str> = p
        .obstacles
        .iter()
        .filter(|o| {
            let bb = o.shape.bbox().inflate(reach);
            bb.hi[pa] >= plo
                && bb.lo[pa] <= phi
                && bb.intersects(&p.bounds)
                && !walled.contains(o.name.as_str())
        })
        .map(|o| o.name.as_str())
        .collect();
    if !unseen.is_empty() {
        return Decision::new(
            Verdict::Inconclusive,
            None,
            Reason::new(
                ReasonKind::ClassesMerged,
                format!(
                    "no wall at a time step meets {} (it lies between two steps of dt = {}), so its sides are not told apart; try a smaller dt",
                    unseen.join(", "),
                    d.dt
                ),
            ),
            vec![],
        );
    }
    let order = chain_order(&cl.walls, &cl.chains);
    let original = |sides: &[bool]| {
        let mut v = vec![false; sides.len()];
        for (k, &j) in order.iter().enumerate() {
            v[j] = sides[k];
        }
        v
    };
    let label = |sides: &[bool]| classes::class_label(p, d, cl, &original(sides));
    let best: Vec<(&Vec<bool>, &classes::Trajectory, f64, f64)> = s
        .optima
        .iter()
        .filter_map(|o| o.best.as_ref().map(|(c, t)| (c, t, o.p0, o.c0)))
        .collect();
    // one feasible trajectory per optimal class: its cheapest start
    let mut claims = vec![walls_claim(cl)];
    let mut seen: Vec<&Vec<bool>> = Vec::new();
    for (i, &(c, _, _, _)) in best.iter().enumerate() {
        if seen.contains(&c) {
            continue;
        }
        seen.push(c);
        let (_, t, p0, c0) = best
            .iter()
            .skip(i)
            .filter(|b| b.0 == c)
            .min_by(|x, y| x.1.cost.total_cmp(&y.1.cost))
            .copied()
            .unwrap_or(best[i]);
        claims.push(Claim::ClassFeasible {
            id: format!("class-{}-feasible", seen.len() - 1),
            label: label(c),
            sides: original(c),
            start: classes::pt(d, p0, c0),
            accel: t.accel.clone(),
            cost: t.cost,
        });
    }
    let undecided: usize = s.optima.iter().map(|o| o.undecided).sum();
    let changes: Vec<String> = best
        .windows(2)
        .filter(|w| w[0].0 != w[1].0)
        .map(|w| format!("{ctrl}0 = {:.3}", 0.5 * (w[0].3 + w[1].3)))
        .collect();
    let mut dec = if changes.is_empty() {
        Decision::new(
            Verdict::NoObstruction,
            Some(1),
            Reason::new(
                ReasonKind::NoObstruction,
                format!(
                    "class `{}` is the cheapest from every sampled start among the classes shown feasible there (branch and bound over the prefixes, since {why}; {analyzed}; {undecided} pairs undecided): a continuous policy is not ruled out",
                    label(best[0].0)
                ),
            ),
            vec![],
        )
    } else {
        Decision::new(
            Verdict::ContinuousSuboptimal,
            Some(1),
            Reason::new(
                ReasonKind::ClassSwitch,
                format!(
                    "the cheapest class changes along X_init (near {}): no continuous policy is optimal (Theorem 1; branch and bound over the prefixes, since {why}, with upper-bound costs from the inner programs; {analyzed})",
                    changes.join(", ")
                ),
            ),
            vec![],
        )
    };
    dec.claims = claims;
    dec.facts.critical_states = best
        .windows(2)
        .filter(|w| w[0].0 != w[1].0)
        .map(|w| classes::pt(d, 0.5 * (w[0].2 + w[1].2), 0.5 * (w[0].3 + w[1].3)))
        .collect();
    dec
}

/// The `walls` claim of a class structure: its walls and chains.
fn walls_claim(cl: &classes::Classes) -> Claim {
    Claim::Walls {
        id: "walls".into(),
        member: None,
        p0: cl.p0,
        walls: cl
            .walls
            .iter()
            .map(|w| [w.step as f64, w.p, w.lo, w.hi])
            .collect(),
        chains: cl.chains.clone(),
    }
}
