//! The JSON report (DESIGN.md contract) and the human summary.

use crate::geometry::Pt;
use crate::spec::{Problem, SpecError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

pub use crate::verdict::{Method, ReasonKind, Verdict};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reason {
    pub kind: ReasonKind,
    pub detail: String,
}

impl Reason {
    pub fn new(kind: ReasonKind, detail: impl Into<String>) -> Reason {
        Reason {
            kind,
            detail: detail.into(),
        }
    }
}

/// One analyzed class of trajectories: how many sampled starts it is
/// feasible, infeasible, undecided and optimal from. (Fields in the JSON's
/// key order.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassRow {
    /// Starts it was not solved from: its certified cost bound there lies
    /// above a feasible class's cost, so it is not their optimum.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub dominated: usize,
    pub feasible: usize,
    /// The interval graph's homotopy classes it stands for, where the graph
    /// was built.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub homotopy_classes: Option<Vec<String>>,
    pub id: usize,
    pub infeasible: usize,
    pub label: String,
    pub optimal: usize,
    /// The side of each chain of walls.
    pub sides: Vec<bool>,
    pub undecided: usize,
}

/// With `continuous-suboptimal`: what the best single class gives up
/// against the per-start optimum (upper-bound costs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gap {
    pub class: usize,
    pub mean: f64,
    pub worst: f64,
}

/// The size of the class analysis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassStats {
    pub classes: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub graph: Option<GraphStats>,
    pub solves: usize,
    pub solves_per_s: f64,
    pub starts: usize,
}

/// The interval graph whose source-to-sink paths give the homotopy classes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraphStats {
    pub columns: usize,
    pub edges: usize,
    pub homotopy_classes: usize,
    pub intervals: usize,
    pub ms: f64,
    /// Source-to-sink paths (saturating).
    pub paths: u64,
    pub sinks: usize,
    pub sources: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TopologyReport {
    pub cells: [usize; 2],
    pub cell: f64,
    pub components: usize,
    pub holes: usize,
    pub free_cells: usize,
    pub mixed_cells: usize,
    pub blocked_cells: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WitnessReport {
    #[serde(rename = "loop")]
    pub loop_pts: Vec<Pt>,
    pub point: Pt,
    pub winding: i64,
    pub obstacle: String,
    /// Vertices of the cell-centre staircase before simplification.
    #[serde(default)]
    pub raw_vertices: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct SetReport {
    pub contractible: Option<bool>,
    pub witness: Option<WitnessReport>,
    /// How contractibility was proved.
    #[serde(default)]
    pub proof: Option<Method>,
    /// What is undecided, when `contractible` is null.
    #[serde(default)]
    pub undecided: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub version: u32,
    pub tool_version: String,
    pub spec: String,
    pub verdict: Verdict,
    pub reasons: Vec<Reason>,
    pub topology: TopologyReport,
    pub init: SetReport,
    pub goal: SetReport,
    pub classes: Vec<ClassRow>,
    pub critical_states: Vec<Pt>,
    pub required_modes: Option<u32>,
    pub certificate: Option<String>,
    /// With `continuous-suboptimal`: the cost a continuous policy gives up.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gap: Option<Gap>,
    /// With [dynamics]: starts swept, classes, convex programs solved, solves per second.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class_stats: Option<ClassStats>,
    pub tolerance: f64,
    pub timings_ms: BTreeMap<String, f64>,
}

impl Report {
    pub fn new(p: &Problem, tol: f64) -> Report {
        Report {
            version: 1,
            tool_version: env!("CARGO_PKG_VERSION").into(),
            spec: p.name.clone(),
            verdict: Verdict::Inconclusive,
            reasons: vec![],
            topology: TopologyReport::default(),
            init: SetReport::default(),
            goal: SetReport::default(),
            classes: vec![],
            critical_states: vec![],
            required_modes: None,
            certificate: None,
            gap: None,
            class_stats: None,
            tolerance: tol,
            timings_ms: BTreeMap::new(),
        }
    }

    /// A summary for people, in the spec's units.
    pub fn human(&self, p: &Problem) -> String {
        let mut s = format!("{}: {}\n", self.spec, self.verdict.as_str());
        for r in &self.reasons {
            s.push_str(&format!("  {} - {}\n", r.kind, r.detail));
        }
        if self.verdict != Verdict::InvalidSpec {
            s.push_str(&self.topology.human());
            for (name, set) in [("X_init", &self.init), ("X_goal", &self.goal)] {
                s.push_str(&format!("{name}: {}\n", set.human(p)));
            }
        }
        match self.required_modes {
            Some(1) => {
                s.push_str("policy modes needed: 1 (a continuous policy is not ruled out)\n")
            }
            Some(k) => s.push_str(&format!("policy modes needed: at least {k}\n")),
            None if self.verdict == Verdict::Infeasible => {
                s.push_str("policy modes needed: none suffices\n")
            }
            None => {}
        }
        if let Some(c) = &self.certificate {
            s.push_str(&format!("certificate: {c}\n"));
        }
        s.push_str(&self.classes_human());
        s.push_str(&self.timings_human());
        s
    }

    fn classes_human(&self) -> String {
        let mut s = String::new();
        for c in &self.classes {
            let bounded = if c.dominated > 0 {
                format!(
                    ", not optimal (cost bound above the optimum) at {}",
                    c.dominated
                )
            } else {
                String::new()
            };
            s.push_str(&format!(
                "class {}: `{}`: feasible from {}, impossible from {}, undecided at {}{bounded}, optimal at {} of the sampled starts\n",
                c.id, c.label, c.feasible, c.infeasible, c.undecided, c.optimal
            ));
        }
        if !self.critical_states.is_empty() {
            let cs: Vec<String> = self
                .critical_states
                .iter()
                .map(|q| format!("({:.3}, {:.3})", q[0], q[1]))
                .collect();
            s.push_str(&format!(
                "critical states (the outcome changes between samples here): {}\n",
                cs.join(", ")
            ));
        }
        if let Some(st) = &self.class_stats {
            s.push_str(&format!(
                "class analysis: {} starts, {} convex programs, {:.0} solves/s\n",
                st.starts, st.solves, st.solves_per_s
            ));
            if let Some(gr) = &st.graph {
                s.push_str(&format!(
                    "interval graph: {} columns, {} intervals, {} source-to-sink paths, {} homotopy classes\n",
                    gr.columns, gr.intervals, gr.paths, gr.homotopy_classes
                ));
            }
        }
        s
    }

    fn timings_human(&self) -> String {
        let order = [
            "membership",
            "rasterize",
            "topology",
            "reachability",
            "contractibility",
            "classes",
        ];
        let parts: Vec<String> = order
            .iter()
            .filter_map(|k| self.timings_ms.get(*k).map(|v| format!("{k} {v:.1}")))
            .collect();
        format!(
            "time: {:.1} ms ({})\n",
            self.timings_ms.get("total").copied().unwrap_or(0.0),
            parts.join(", ")
        )
    }
}

impl TopologyReport {
    fn human(&self) -> String {
        let plural = |n: usize| if n == 1 { "" } else { "s" };
        format!(
            "grid: {} x {} cells of {} ({} free, {} mixed, {} blocked); free space: {} component{}, {} hole{}\n",
            self.cells[0],
            self.cells[1],
            self.cell,
            self.free_cells,
            self.mixed_cells,
            self.blocked_cells,
            self.components,
            plural(self.components),
            self.holes,
            plural(self.holes)
        )
    }
}

impl SetReport {
    fn human(&self, p: &Problem) -> String {
        match self.contractible {
            Some(true) => format!(
                "contractible (proof: {})",
                self.proof.map_or("?", |m| m.as_str())
            ),
            Some(false) => match &self.witness {
                Some(w) => format!(
                    "NOT contractible: a loop of {} vertices inside it winds {} time{} around ({}, {}) = ({:.3}, {:.3}) in obstacle `{}`",
                    w.loop_pts.len(),
                    w.winding,
                    if w.winding.abs() == 1 { "" } else { "s" },
                    p.axes[0],
                    p.axes[1],
                    w.point[0],
                    w.point[1],
                    w.obstacle
                ),
                None => "NOT contractible".into(),
            },
            None => format!("undecided: {}", self.undecided.as_deref().unwrap_or("")),
        }
    }
}

/// The one reason kind of a spec that does not load. It is not a
/// [`ReasonKind`]: no certificate is written for a spec that does not
/// load, so no certificate may name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SpecErrorKind {
    SpecError,
}

/// One problem of a spec that does not load: the CLI's line, and where it
/// is when the problem is located.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpecErrorReason {
    pub detail: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub key: Option<String>,
    pub kind: SpecErrorKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub line: Option<usize>,
}

/// The report of a spec that does not load (`invalid-spec` before any
/// analysis): the contract's fields with no topology, sets or classes, and
/// a `spec-error` reason per problem. Fields in the order this report has
/// always been written (alphabetical).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpecErrorReport {
    pub certificate: Option<String>,
    pub classes: Vec<ClassRow>,
    pub critical_states: Vec<Pt>,
    pub goal: Option<SetReport>,
    pub init: Option<SetReport>,
    pub reasons: Vec<SpecErrorReason>,
    pub required_modes: Option<u32>,
    pub spec: String,
    pub timings_ms: BTreeMap<String, f64>,
    pub topology: Option<TopologyReport>,
    pub verdict: Verdict,
    pub version: u32,
}

impl SpecErrorReport {
    /// The report of the spec at `spec` (as given) that failed with `e`.
    pub fn of(spec: &std::path::Path, e: &SpecError) -> SpecErrorReport {
        let reasons = if e.problems().is_empty() {
            vec![SpecErrorReason {
                detail: e.to_string(),
                key: None,
                kind: SpecErrorKind::SpecError,
                line: None,
            }]
        } else {
            e.problems()
                .iter()
                .map(|p| SpecErrorReason {
                    detail: p.to_string(),
                    key: Some(p.key.clone()),
                    kind: SpecErrorKind::SpecError,
                    line: Some(p.line),
                })
                .collect()
        };
        SpecErrorReport {
            certificate: None,
            classes: vec![],
            critical_states: vec![],
            goal: None,
            init: None,
            reasons,
            required_modes: None,
            spec: spec.display().to_string(),
            timings_ms: BTreeMap::new(),
            topology: None,
            verdict: Verdict::InvalidSpec,
            version: 1,
        }
    }
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}
