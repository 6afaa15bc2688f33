//! The JSON report (DESIGN.md contract) and the human summary.

use crate::geometry::Pt;
use crate::spec::Problem;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

pub use crate::certificate::Verdict;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reason {
    pub kind: String,
    pub detail: String,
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
    /// How contractibility was proved (`open-curve`, `loop-winds-zero`, `rectangles`).
    #[serde(default)]
    pub proof: Option<String>,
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
    pub classes: Vec<serde_json::Value>,
    pub critical_states: Vec<Pt>,
    pub required_modes: Option<u32>,
    pub certificate: Option<String>,
    /// With `continuous-suboptimal`: the cost a continuous policy gives up.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gap: Option<serde_json::Value>,
    /// With [dynamics]: starts swept, classes, convex programs solved, solves per second.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class_stats: Option<serde_json::Value>,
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
        let mut s = String::new();
        let fmt_pt = |q: &Pt| {
            format!(
                "({}, {}) = ({:.3}, {:.3})",
                p.axes[0], p.axes[1], q[0], q[1]
            )
        };
        s.push_str(&format!("{}: {}\n", self.spec, self.verdict.as_str()));
        for r in &self.reasons {
            s.push_str(&format!("  {} - {}\n", r.kind, r.detail));
        }
        if self.verdict != Verdict::InvalidSpec {
            let t = &self.topology;
            s.push_str(&format!(
                "grid: {} x {} cells of {} ({} free, {} mixed, {} blocked); free space: {} component{}, {} hole{}\n",
                t.cells[0],
                t.cells[1],
                t.cell,
                t.free_cells,
                t.mixed_cells,
                t.blocked_cells,
                t.components,
                if t.components == 1 { "" } else { "s" },
                t.holes,
                if t.holes == 1 { "" } else { "s" }
            ));
            for (name, set) in [("X_init", &self.init), ("X_goal", &self.goal)] {
                let what = match set.contractible {
                    Some(true) => format!(
                        "contractible (proof: {})",
                        set.proof.as_deref().unwrap_or("?")
                    ),
                    Some(false) => match &set.witness {
                        Some(w) => format!(
                            "NOT contractible: a loop of {} vertices inside it winds {} time{} around {} in obstacle `{}`",
                            w.loop_pts.len(),
                            w.winding,
                            if w.winding.abs() == 1 { "" } else { "s" },
                            fmt_pt(&w.point),
                            w.obstacle
                        ),
                        None => "NOT contractible".into(),
                    },
                    None => format!("undecided: {}", set.undecided.as_deref().unwrap_or("")),
                };
                s.push_str(&format!("{name}: {what}\n"));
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
        for c in &self.classes {
            s.push_str(&format!(
                "class {}: `{}`: feasible from {}, impossible from {}, undecided at {}, optimal at {} of the sampled starts\n",
                c["id"],
                c["label"].as_str().unwrap_or(""),
                c["feasible"],
                c["infeasible"],
                c["undecided"],
                c["optimal"]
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
                st["starts"],
                st["solves"],
                st["solves_per_s"].as_f64().unwrap_or(0.0)
            ));
            if let Some(gr) = st.get("graph") {
                s.push_str(&format!(
                    "interval graph: {} columns, {} intervals, {} source-to-sink paths, {} homotopy classes\n",
                    gr["columns"], gr["intervals"], gr["paths"], gr["homotopy_classes"]
                ));
            }
        }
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
        s.push_str(&format!(
            "time: {:.1} ms ({})\n",
            self.timings_ms.get("total").copied().unwrap_or(0.0),
            parts.join(", ")
        ));
        s
    }
}
