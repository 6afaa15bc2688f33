//! The vocabulary every stage shares, on the ground floor: verdicts,
//! reasons, the two sets and the contractibility methods, and how a
//! certificate names its spec. It imports nothing of the crate, so spec,
//! topology, certificate and analysis can all use it without a cycle.

use serde::{Deserialize, Serialize};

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

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SpecRef {
    /// Path of the spec, relative to the certificate file's folder when possible.
    pub path: String,
    pub sha256: String,
    pub map_sha256: Option<String>,
}

/// The verdict of a policy certificate (`prove`): X_init wholly proven, or
/// the proven part only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyVerdict {
    Proved,
    Partial,
}

impl PolicyVerdict {
    pub const ALL: [PolicyVerdict; 2] = [PolicyVerdict::Proved, PolicyVerdict::Partial];
    pub fn as_str(self) -> &'static str {
        match self {
            PolicyVerdict::Proved => "proved",
            PolicyVerdict::Partial => "partial",
        }
    }
    pub fn parse(s: &str) -> Option<PolicyVerdict> {
        PolicyVerdict::ALL.into_iter().find(|v| v.as_str() == s)
    }
}

/// A file a certificate names by path (relative to its folder) and sha256.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileRef {
    pub path: String,
    pub sha256: String,
}

/// The policy a policy certificate speaks about: a run of `train` (its
/// tensors and the run file that gives its architecture) or an ONNX model
/// (schema version 4), and the gate rule the proof assumed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyRef {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tensors: Option<FileRef>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<FileRef>,
    /// An ONNX model (instead of `tensors` and `run`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<FileRef>,
    /// `single` (one component), `argmax`, `argmax-blend:LO:HI`, or
    /// `onnx-action` (the model's first output).
    pub gate: String,
}

impl PolicyRef {
    /// The files it names, by form: `Ok(Some(model))` for an ONNX model,
    /// `Ok(None)` for a run (both `tensors` and `run`), `Err` for any other
    /// mix.
    pub fn form(&self) -> Result<PolicyForm<'_>, String> {
        match (&self.tensors, &self.run, &self.model) {
            (Some(t), Some(r), None) => Ok(PolicyForm::Run { tensors: t, run: r }),
            (None, None, Some(m)) => Ok(PolicyForm::Model(m)),
            _ => Err(
                "a policy names either its tensors and run file (a run) or a model (ONNX), not another mix"
                    .into(),
            ),
        }
    }
}

/// The files of a [`PolicyRef`].
pub enum PolicyForm<'a> {
    Run {
        tensors: &'a FileRef,
        run: &'a FileRef,
    },
    Model(&'a FileRef),
}
