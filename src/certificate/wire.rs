//! The certificate's wire format: the only serde of the certificate stage.
//! A certificate names its spec by path and sha256, states a verdict, and
//! lists the claims with their witness data; [`super::check`] re-verifies it.

use crate::geometry::{Aabb, Pt};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The verdicts of DESIGN.md, typed; the wire format writes them kebab-case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    Infeasible,
    ContinuousInfeasible,
    ContinuousSuboptimal,
    NoObstruction,
    Inconclusive,
    InvalidSpec,
}

impl Verdict {
    pub const ALL: [Verdict; 6] = [
        Verdict::Infeasible,
        Verdict::ContinuousInfeasible,
        Verdict::ContinuousSuboptimal,
        Verdict::NoObstruction,
        Verdict::Inconclusive,
        Verdict::InvalidSpec,
    ];
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Infeasible => "infeasible",
            Verdict::ContinuousInfeasible => "continuous-infeasible",
            Verdict::ContinuousSuboptimal => "continuous-suboptimal",
            Verdict::NoObstruction => "no-obstruction",
            Verdict::Inconclusive => "inconclusive",
            Verdict::InvalidSpec => "invalid-spec",
        }
    }
    /// The verdict a string names, if any.
    pub fn parse(s: &str) -> Option<Verdict> {
        Verdict::ALL.into_iter().find(|v| v.as_str() == s)
    }
}

/// The two sets a claim can be about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Set {
    Init,
    Goal,
}

impl Set {
    pub const BOTH: [Set; 2] = [Set::Init, Set::Goal];
    /// `init` or `goal`, as in `X_init`.
    pub fn as_str(self) -> &'static str {
        match self {
            Set::Init => "init",
            Set::Goal => "goal",
        }
    }
}

impl std::fmt::Display for Set {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How a set is proved contractible.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// A point, segment or polyline: contractible in itself.
    OpenCurve,
    /// A loop that winds zero times around every part of X_viol.
    LoopWindsZero,
    /// Closed rectangles inside X_cstr whose union has no hole and covers the set.
    Rectangles,
}

impl Method {
    pub fn as_str(self) -> &'static str {
        match self {
            Method::OpenCurve => "open-curve",
            Method::LoopWindsZero => "loop-winds-zero",
            Method::Rectangles => "rectangles",
        }
    }
}

/// Why a verdict was given: the first reason names the certificate's `reason`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReasonKind {
    /// X_init or X_goal is not inside X_cstr (`invalid-spec`).
    Overlap,
    /// A start lies where X_goal cannot be reached (proof: `unreachable`).
    GoalUnreachable,
    /// X_init noncontractible, X_goal contractible (proof: Theorem 2).
    #[serde(rename = "theorem-2")]
    Theorem2,
    /// From one start every class is infeasible (proof: the class claims).
    NoClassFeasible,
    /// Every class is infeasible from some start (proof: the class claims).
    ClassDisjoint,
    /// Every start has a feasible class, but the optimal one changes.
    ClassSwitch,
    NoObstruction,
    GoalUndecided,
    InitUndecided,
    ReachabilityUndecided,
    ClassesNotAnalyzed,
    ClassesUndecided,
    ClassesMerged,
    UnionMembers,
    RegionSlices,
    SelfCheckFailed,
}

impl ReasonKind {
    pub const ALL: [ReasonKind; 16] = [
        ReasonKind::Overlap,
        ReasonKind::GoalUnreachable,
        ReasonKind::Theorem2,
        ReasonKind::NoClassFeasible,
        ReasonKind::ClassDisjoint,
        ReasonKind::ClassSwitch,
        ReasonKind::NoObstruction,
        ReasonKind::GoalUndecided,
        ReasonKind::InitUndecided,
        ReasonKind::ReachabilityUndecided,
        ReasonKind::ClassesNotAnalyzed,
        ReasonKind::ClassesUndecided,
        ReasonKind::ClassesMerged,
        ReasonKind::UnionMembers,
        ReasonKind::RegionSlices,
        ReasonKind::SelfCheckFailed,
    ];
    /// The reasons that are proofs (a verdict that `check` derives from claims).
    pub const PROOFS: [ReasonKind; 4] = [
        ReasonKind::Theorem2,
        ReasonKind::GoalUnreachable,
        ReasonKind::ClassDisjoint,
        ReasonKind::NoClassFeasible,
    ];
    pub fn as_str(self) -> &'static str {
        match self {
            ReasonKind::Overlap => "overlap",
            ReasonKind::GoalUnreachable => "goal-unreachable",
            ReasonKind::Theorem2 => "theorem-2",
            ReasonKind::NoClassFeasible => "no-class-feasible",
            ReasonKind::ClassDisjoint => "class-disjoint",
            ReasonKind::ClassSwitch => "class-switch",
            ReasonKind::NoObstruction => "no-obstruction",
            ReasonKind::GoalUndecided => "goal-undecided",
            ReasonKind::InitUndecided => "init-undecided",
            ReasonKind::ReachabilityUndecided => "reachability-undecided",
            ReasonKind::ClassesNotAnalyzed => "classes-not-analyzed",
            ReasonKind::ClassesUndecided => "classes-undecided",
            ReasonKind::ClassesMerged => "classes-merged",
            ReasonKind::UnionMembers => "union-members",
            ReasonKind::RegionSlices => "region-slices",
            ReasonKind::SelfCheckFailed => "self-check-failed",
        }
    }
    /// The reason a string names, if any.
    pub fn parse(s: &str) -> Option<ReasonKind> {
        ReasonKind::ALL.into_iter().find(|r| r.as_str() == s)
    }
}

impl std::fmt::Display for ReasonKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

pub const SCHEMA: &str = "topocert-certificate";
/// The version this tool writes: 2 added `prefix-infeasible` claims.
pub const SCHEMA_VERSION: u32 = 2;
/// The versions `check` reads (a version-1 certificate holds no prefix claim).
pub const SCHEMA_VERSIONS: [u32; 2] = [1, 2];

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SpecRef {
    /// Path of the spec, relative to the certificate file's folder when possible.
    pub path: String,
    pub sha256: String,
    pub map_sha256: Option<String>,
}

/// A rectangle `[lo0, lo1, hi0, hi1]`.
pub type RectArr = [f64; 4];

pub fn rect_arr(b: &Aabb) -> RectArr {
    [b.lo[0], b.lo[1], b.hi[0], b.hi[1]]
}

pub fn arr_rect(r: &RectArr) -> Aabb {
    Aabb::new([r[0], r[1]], [r[2], r[3]])
}

/// One claim and the data that proves it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Claim {
    /// X_init / X_goal lies in X_cstr: meets no (inflated) obstacle or map obstacle.
    InsideCstr { id: String, set: Set },
    /// The set is noncontractible in X_cstr: `loop` lies in the set and winds
    /// `winding` != 0 times around `point`, which lies in X_viol (`obstacle`).
    Noncontractible {
        id: String,
        set: Set,
        #[serde(rename = "loop")]
        loop_pts: Vec<Pt>,
        point: Pt,
        winding: i64,
        obstacle: String,
    },
    /// The set is contractible in X_cstr. `method`: `open-curve`,
    /// `loop-winds-zero`, or `rectangles` (closed rectangles inside X_cstr
    /// whose union has no hole and covers the set).
    Contractible {
        id: String,
        set: Set,
        method: Method,
        #[serde(default)]
        rects: Vec<RectArr>,
    },
    /// No path in X_cstr joins `start` (a point of X_init) to X_goal: `start`
    /// lies in the union of `region`, X_goal stays away from it, and every
    /// boundary edge of `region` inside the box is covered by a `walls`
    /// rectangle lying in X_viol.
    Unreachable {
        id: String,
        start: Pt,
        region: Vec<RectArr>,
        walls: Vec<RectArr>,
    },
    /// Walls `[step, p, lo, hi]` (segments {p} x [lo, hi] in X_viol at the
    /// progress of step `step` from starts at progress `p0`) and chains of
    /// walls joined by spines in X_viol. Every feasible trajectory from such a
    /// start has one side per chain: its class.
    Walls {
        id: String,
        /// With a union X_init: the member the class claims are about (a
        /// connected part of X_init), which `check` then takes as X_init.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        member: Option<usize>,
        p0: f64,
        walls: Vec<[f64; 4]>,
        chains: Vec<Vec<usize>>,
    },
    /// From `start`, the exact zero-order-hold trajectory with accelerations
    /// `accel` passes as class `sides` and reaches X_goal safely (re-simulated,
    /// every step's box checked to lie in X_cstr).
    ClassFeasible {
        id: String,
        label: String,
        sides: Vec<bool>,
        start: Pt,
        accel: Vec<f64>,
        cost: f64,
    },
    /// From `start`, no trajectory of class `sides` exists: `ray` proves the
    /// outer LP (rebuilt from the spec and the walls) infeasible.
    ClassInfeasible {
        id: String,
        label: String,
        sides: Vec<bool>,
        start: Pt,
        ray: Vec<f64>,
    },
    /// From `start`, no trajectory passes the first `sides.len()` chains (in
    /// the order of their first wall's step, ties by index) on these sides:
    /// `ray` proves the outer LP over those chains' walls alone infeasible,
    /// so every class that extends the prefix is infeasible there
    /// (schema version 2).
    PrefixInfeasible {
        id: String,
        label: String,
        sides: Vec<bool>,
        start: Pt,
        ray: Vec<f64>,
    },
}

impl Claim {
    pub fn id(&self) -> &str {
        match self {
            Claim::InsideCstr { id, .. }
            | Claim::Noncontractible { id, .. }
            | Claim::Contractible { id, .. }
            | Claim::Unreachable { id, .. }
            | Claim::Walls { id, .. }
            | Claim::ClassInfeasible { id, .. }
            | Claim::PrefixInfeasible { id, .. }
            | Claim::ClassFeasible { id, .. } => id,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Certificate {
    pub schema: String,
    pub schema_version: u32,
    pub tool_version: String,
    pub spec: SpecRef,
    pub verdict: String,
    pub reason: Option<String>,
    pub required_modes: Option<u32>,
    /// The margin every "certainly" predicate keeps, in spec units.
    pub tolerance: f64,
    pub claims: Vec<Claim>,
}

/// The spec's path as a certificate written to `cert` names it: relative to
/// the certificate's folder (the CLI and the Python bindings).
pub fn spec_path_for(spec: &Path, cert: &Path) -> String {
    let dir = cert
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    relative_path(spec, dir)
}

/// Path of `target` relative to folder `base` (for the certificate's spec path).
pub fn relative_path(target: &Path, base: &Path) -> String {
    let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let (t, b) = (abs(target), abs(base));
    let tc: Vec<_> = t.components().collect();
    let bc: Vec<_> = b.components().collect();
    let common = tc.iter().zip(&bc).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..bc.len() {
        out.push("..");
    }
    for c in &tc[common..] {
        out.push(c);
    }
    out.to_string_lossy().replace('\\', "/")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names the code matches on are the names the wire format writes.
    #[test]
    fn names_are_the_wire_names() {
        let wire = |v: serde_json::Value| v.as_str().map(String::from);
        for r in ReasonKind::ALL {
            let w = wire(serde_json::to_value(r).expect("ser"));
            assert_eq!(w.as_deref(), Some(r.as_str()));
            assert_eq!(ReasonKind::parse(r.as_str()), Some(r));
        }
        for v in Verdict::ALL {
            assert_eq!(
                wire(serde_json::to_value(v).expect("ser")).as_deref(),
                Some(v.as_str())
            );
        }
        for s in Set::BOTH {
            assert_eq!(
                wire(serde_json::to_value(s).expect("ser")).as_deref(),
                Some(s.as_str())
            );
        }
        for m in [Method::OpenCurve, Method::LoopWindsZero, Method::Rectangles] {
            assert_eq!(
                wire(serde_json::to_value(m).expect("ser")).as_deref(),
                Some(m.as_str())
            );
        }
        assert!(
            ReasonKind::PROOFS
                .iter()
                .all(|r| ReasonKind::ALL.contains(r))
        );
        assert_eq!(ReasonKind::parse("banana"), None);
    }
}
