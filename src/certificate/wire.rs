//! The certificate's wire format: the only serde of the certificate stage.
//! A certificate names its spec by path and sha256, states a verdict, and
//! lists the claims with their witness data; [`super::check`] re-verifies it.

use crate::geometry::{Aabb, Pt};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub use crate::verdict::{
    FileRef, Method, PolicyForm, PolicyRef, PolicyVerdict, ReasonKind, Set, SpecRef, Verdict,
};

pub const SCHEMA: &str = "topocert-certificate";
/// The version this tool writes: 2 added `prefix-infeasible` claims, 3 the
/// policy certificates of `prove`, 4 policy certificates of an ONNX model
/// (`policy.model`).
pub const SCHEMA_VERSION: u32 = 4;
/// The versions `check` reads (each claim kind needs the version that
/// introduced it).
pub const SCHEMA_VERSIONS: [u32; 4] = [1, 2, 3, 4];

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

/// The envelope every certificate shares, whatever its claims: the
/// schema and its version, the tool, the spec by path and sha256, the
/// verdict with its reason and `required_modes`, the tolerance, and the
/// claims of one family ([`Claim`] in the plane, [`super::space3::Claim3`]
/// in three axes). [`super::check`] runs one check sequence over it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Envelope<C> {
    pub schema: String,
    pub schema_version: u32,
    pub tool_version: String,
    /// 3 for a three-axis spec; absent in the plane (the plane's
    /// certificates never wrote it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axes: Option<u32>,
    pub spec: SpecRef,
    /// The policy a policy certificate (`prove`) speaks about; absent in
    /// the verifier's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<PolicyRef>,
    pub verdict: String,
    pub reason: Option<String>,
    pub required_modes: Option<u32>,
    /// The margin every "certainly" predicate keeps, in spec units.
    pub tolerance: f64,
    pub claims: Vec<C>,
}

impl<C> Envelope<C> {
    /// The envelope this tool writes: the current schema version, this
    /// tool's version, `verdict` with its first reason.
    pub fn new(
        spec: SpecRef,
        axes: Option<u32>,
        verdict: Verdict,
        reason: Option<ReasonKind>,
        required_modes: Option<u32>,
        tolerance: f64,
        claims: Vec<C>,
    ) -> Envelope<C> {
        Envelope {
            schema: SCHEMA.into(),
            schema_version: SCHEMA_VERSION,
            tool_version: env!("CARGO_PKG_VERSION").into(),
            axes,
            spec,
            policy: None,
            verdict: verdict.as_str().into(),
            reason: reason.map(|r| r.as_str().into()),
            required_modes,
            tolerance,
            claims,
        }
    }
}

/// A plane certificate.
pub type Certificate = Envelope<Claim>;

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
