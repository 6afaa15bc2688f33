//! Certificates: the claims behind a verdict, with their witness data, in a
//! versioned JSON format; and `check`, which re-verifies every claim from the
//! spec with exact geometry, never rasterizing it.

pub mod policy;
pub mod rects;
pub mod sequence;
pub mod space3;
pub mod wire;

pub use sequence::modes_of;
pub use wire::*;

use crate::geometry::{Aabb, Pt, Shape, Winding, winding_number};
use crate::kernel::starts::StartSet;
use crate::kernel::walls::{self, Wall};
use crate::kernel::{exact, model, rows};
use crate::spec::{self, LoadOptions, Problem};
use rects::Compressed;
use std::path::{Path, PathBuf};

/// The outcome of checking a certificate.
#[derive(Debug, Clone, PartialEq)]
pub enum CheckOutcome {
    Valid {
        claims: usize,
    },
    /// The claim (by id) that failed and why; `verified` claims, in the
    /// certificate's order, were re-verified before it (0 when the failure
    /// came before any claim was checked: the spec, the tolerance, a
    /// contradiction; all of them when the verdict failed).
    Invalid {
        claim: String,
        why: String,
        verified: usize,
    },
}

impl CheckOutcome {
    /// The outcome with `verified` claims re-verified before a failure.
    fn after(self, n: usize) -> CheckOutcome {
        match self {
            CheckOutcome::Invalid { claim, why, .. } => CheckOutcome::Invalid {
                claim,
                why,
                verified: n,
            },
            v => v,
        }
    }
}

/// Why a certificate could not be checked at all.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    #[error("cannot read certificate {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not a topocert certificate: {why}")]
    Format { path: PathBuf, why: String },
    #[error("the spec named by the certificate could not be loaded: {0}")]
    Spec(#[from] Box<spec::SpecError>),
}

fn fail(claim: &str, why: impl Into<String>) -> CheckOutcome {
    CheckOutcome::Invalid {
        claim: claim.to_string(),
        why: why.into(),
        verified: 0,
    }
}

/// Reads a certificate file and checks it against the spec it names.
pub fn check_file(path: &Path) -> Result<CheckOutcome, CheckError> {
    check_bytes(path, &read_cert(path)?)
}

fn read_cert(path: &Path) -> Result<Vec<u8>, CheckError> {
    crate::files::read_bounded(path, crate::files::MAX_CERT_BYTES).map_err(|e| CheckError::Io {
        path: path.to_path_buf(),
        source: e,
    })
}

/// What `check --json` writes and Python's `check()` returns: the outcome
/// of each claim, and whether the verdict itself was verified. A valid
/// certificate of a report verdict (`no-obstruction`,
/// `continuous-suboptimal`, `inconclusive`) re-verifies its claims, but its
/// verdict is not a proof: `verdict_verified` is false.
#[derive(Debug, Clone, serde::Serialize, PartialEq)]
pub struct CheckReport {
    pub certificate: String,
    pub valid: bool,
    pub verdict: Option<String>,
    pub verdict_verified: bool,
    pub claims: Vec<ClaimCheck>,
    /// The first check that failed, when invalid.
    pub failure: Option<CheckFailure>,
}

#[derive(Debug, Clone, serde::Serialize, PartialEq)]
pub struct ClaimCheck {
    pub id: String,
    pub kind: String,
    pub outcome: ClaimOutcome,
}

#[derive(Debug, Clone, Copy, serde::Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ClaimOutcome {
    Verified,
    Failed,
    /// `check` stops at the first failure: claims after it (or all of
    /// them, after a failure that comes first) are not judged.
    NotChecked,
}

#[derive(Debug, Clone, serde::Serialize, PartialEq)]
pub struct CheckFailure {
    /// A claim id, or `spec`, `tolerance`, `axes`, `verdict`.
    pub claim: String,
    pub why: String,
}

/// The verdicts a valid certificate proves: the obstructions, and
/// `invalid-spec` (an overlap is shown). The others are reports.
pub fn verdict_is_proved(verdict: &str) -> bool {
    matches!(
        Verdict::parse(verdict),
        Some(Verdict::Infeasible | Verdict::ContinuousInfeasible | Verdict::InvalidSpec)
    ) || PolicyVerdict::parse(verdict).is_some()
}

/// Checks a certificate file into a [`CheckReport`].
pub fn check_report(path: &Path) -> Result<CheckReport, CheckError> {
    let bytes = read_cert(path)?;
    let outcome = check_bytes(path, &bytes)?;
    #[derive(serde::Deserialize)]
    struct Named {
        id: String,
        kind: String,
    }
    #[derive(serde::Deserialize)]
    struct Outline {
        verdict: Option<String>,
        claims: Vec<Named>,
    }
    // a certificate whose spec or envelope failed may not parse further:
    // then no claim is listed
    let o: Outline = serde_json::from_slice(&bytes).unwrap_or(Outline {
        verdict: None,
        claims: vec![],
    });
    let (valid, failure, verified) = match outcome {
        CheckOutcome::Valid { .. } => (true, None, o.claims.len()),
        CheckOutcome::Invalid {
            claim,
            why,
            verified,
        } => (false, Some(CheckFailure { claim, why }), verified),
    };
    // the failed claim: the one after the verified ones, or (a failure
    // before the claims, such as a contradiction) the first of its id
    let failed = failure.as_ref().and_then(|f| {
        let at = |i: usize| o.claims.get(i).is_some_and(|c| c.id == f.claim);
        if at(verified) {
            Some(verified)
        } else if verified == 0 {
            o.claims.iter().position(|c| c.id == f.claim)
        } else {
            None
        }
    });
    let claims = o
        .claims
        .into_iter()
        .enumerate()
        .map(|(i, c)| ClaimCheck {
            id: c.id,
            kind: c.kind,
            outcome: if i < verified {
                ClaimOutcome::Verified
            } else if Some(i) == failed {
                ClaimOutcome::Failed
            } else {
                ClaimOutcome::NotChecked
            },
        })
        .collect();
    Ok(CheckReport {
        certificate: path.display().to_string(),
        valid,
        verdict_verified: valid && o.verdict.as_deref().is_some_and(verdict_is_proved),
        verdict: o.verdict,
        claims,
        failure,
    })
}

/// Checks the bytes of a certificate read from `path` against the spec it
/// names (relative to `path`'s folder).
fn check_bytes(path: &Path, bytes: &[u8]) -> Result<CheckOutcome, CheckError> {
    /// What every certificate starts with: enough to find its spec.
    #[derive(serde::Deserialize)]
    struct Envelope {
        schema: String,
        schema_version: u32,
        spec: SpecRef,
        #[serde(default)]
        policy: Option<PolicyRef>,
    }
    let format = |e: serde_json::Error| CheckError::Format {
        path: path.to_path_buf(),
        why: e.to_string(),
    };
    let env: Envelope = serde_json::from_slice(bytes).map_err(format)?;
    if env.schema != SCHEMA || !SCHEMA_VERSIONS.contains(&env.schema_version) {
        return Err(CheckError::Format {
            path: path.to_path_buf(),
            why: format!(
                "schema {:?} version {} (this checker reads {SCHEMA:?} versions {SCHEMA_VERSIONS:?})",
                env.schema, env.schema_version
            ),
        });
    }
    let base = path.parent().unwrap_or(Path::new("."));
    let spec_path = base.join(&env.spec.path);
    let spec_bytes =
        crate::files::read_bounded(&spec_path, crate::files::MAX_SPEC_BYTES).map_err(|e| {
            CheckError::Io {
                path: spec_path.clone(),
                source: e,
            }
        })?;
    if spec::sha256_hex(&spec_bytes) != env.spec.sha256 {
        return Ok(fail(
            "spec",
            format!(
                "sha256 of {} does not match the certificate",
                spec_path.display()
            ),
        ));
    }
    let problem = spec::load_bytes_any(&spec_path, &spec_bytes, &LoadOptions::for_check())
        .map_err(|e| CheckError::Spec(Box::new(e)))?;
    let problem = match problem {
        spec::AnyProblem::Space(p3) => {
            let cert: space3::Certificate3 = serde_json::from_slice(bytes).map_err(format)?;
            if cert.spec.map_sha256.is_some() {
                return Ok(fail(
                    "spec",
                    "a three-axis spec has no map image, but the certificate names one",
                ));
            }
            return Ok(space3::check3(&p3, &cert));
        }
        spec::AnyProblem::Plane(p) => *p,
    };
    if let Some(pol) = &env.policy {
        let cert: policy::PolicyCertificate = serde_json::from_slice(bytes).map_err(format)?;
        if problem.source.map_sha256 != cert.spec.map_sha256 {
            return Ok(fail(
                "spec",
                "sha256 of the map image does not match the certificate",
            ));
        }
        let read = |f: &FileRef, cap: u64| -> Result<Result<Vec<u8>, CheckOutcome>, CheckError> {
            let fp = base.join(&f.path);
            let b = crate::files::read_bounded(&fp, cap).map_err(|e| CheckError::Io {
                path: fp.clone(),
                source: e,
            })?;
            if spec::sha256_hex(&b) != f.sha256 {
                return Ok(Err(fail(
                    "policy",
                    format!("sha256 of {} does not match the certificate", fp.display()),
                )));
            }
            Ok(Ok(b))
        };
        let net = match pol.form() {
            Err(e) => return Ok(fail("policy", e)),
            Ok(PolicyForm::Run { tensors, run }) => {
                let run = match read(run, crate::files::MAX_RUN_BYTES)? {
                    Ok(b) => b,
                    Err(bad) => return Ok(bad),
                };
                let tensors = match read(tensors, crate::files::MAX_CERT_BYTES)? {
                    Ok(b) => b,
                    Err(bad) => return Ok(bad),
                };
                match crate::kernel::policy::PolicyNet::from_run(&run, &tensors) {
                    Ok(n) => crate::kernel::policy::Policy::Run(n),
                    Err(e) => return Ok(fail("policy", e)),
                }
            }
            Ok(PolicyForm::Model(model)) => {
                if env.schema_version < 4 {
                    return Ok(fail(
                        "policy",
                        format!(
                            "an ONNX model in a policy certificate needs schema_version 4, not {}",
                            env.schema_version
                        ),
                    ));
                }
                let bytes = match read(model, crate::kernel::policy::onnx::MAX_BYTES)? {
                    Ok(b) => b,
                    Err(bad) => return Ok(bad),
                };
                match crate::kernel::policy::OnnxNet::from_bytes(&bytes) {
                    Ok(n) => crate::kernel::policy::Policy::Onnx(n),
                    Err(e) => return Ok(fail("policy", format!("{}: {e}", model.path))),
                }
            }
        };
        let pp = policy::PolicyProblem { problem, net };
        return Ok(policy::check_policy(&pp, &cert));
    }
    let cert: Certificate = serde_json::from_slice(bytes).map_err(format)?;
    if problem.source.map_sha256 != cert.spec.map_sha256 {
        return Ok(fail(
            "spec",
            "sha256 of the map image does not match the certificate",
        ));
    }
    Ok(check(&problem, &cert))
}

/// Checks every claim of `cert` against `problem`, and that the verdict
/// follows from the claims.
pub fn check(p: &Problem, cert: &Certificate) -> CheckOutcome {
    sequence::check_envelope::<Plane>(p, cert)
}

/// The plane's claims in the one check sequence: the spec, and the walls
/// claim and member of a union X_init that the class claims speak about.
struct Plane<'a> {
    p: &'a Problem,
    /// X_init replaced by the member the walls claim names, if any.
    on_member: Option<Problem>,
    walls: Option<WallsData>,
    cert: &'a Certificate,
}

impl Plane<'_> {
    /// The problem the class claims speak about.
    fn pc(&self) -> &Problem {
        self.on_member.as_ref().unwrap_or(self.p)
    }
}

impl sequence::Claimed for Claim {
    fn id(&self) -> &str {
        Claim::id(self)
    }
    fn kind(&self) -> &'static str {
        match self {
            Claim::InsideCstr { .. } => "inside-cstr",
            Claim::Noncontractible { .. } => "noncontractible",
            Claim::Contractible { .. } => "contractible",
            Claim::Unreachable { .. } => "unreachable",
            Claim::Walls { .. } => "walls",
            Claim::ClassFeasible { .. } => "class-feasible",
            Claim::ClassInfeasible { .. } => "class-infeasible",
            Claim::PrefixInfeasible { .. } => "prefix-infeasible",
        }
    }
    fn since_version(&self) -> u32 {
        match self {
            Claim::PrefixInfeasible { .. } => 2,
            _ => 1,
        }
    }
}

impl<'a> sequence::Family<'a> for Plane<'a> {
    type Problem = Problem;
    type Claim = Claim;
    const AXES: Option<u32> = None;

    fn tolerance(p: &Problem) -> f64 {
        p.tolerance()
    }

    fn prepare(p: &'a Problem, cert: &'a Certificate) -> Result<Plane<'a>, CheckOutcome> {
        contradictions(cert)?;
        let walls = cert.claims.iter().find_map(|c| match c {
            Claim::Walls {
                p0, walls, chains, ..
            } => Some((*p0, walls.clone(), chains.clone())),
            _ => None,
        });
        // the class claims speak about one member of a union X_init, if named
        let member = cert.claims.iter().find_map(|c| match c {
            Claim::Walls {
                member: Some(j), ..
            } => Some(*j),
            _ => None,
        });
        let on_member = match (member, &p.init) {
            (None, _) => None,
            (Some(j), Shape::Union(parts)) if j < parts.len() => Some(Problem {
                init: parts[j].clone(),
                ..p.clone()
            }),
            (Some(j), _) => {
                return Err(fail(
                    "walls",
                    format!("member {j} named, but X_init has no such member of a union"),
                ));
            }
        };
        Ok(Plane {
            p,
            on_member,
            walls,
            cert,
        })
    }

    fn check_claim(&self, c: &Claim) -> Result<(), String> {
        match c {
            Claim::ClassInfeasible { .. }
            | Claim::ClassFeasible { .. }
            | Claim::PrefixInfeasible { .. } => match &self.walls {
                Some(w) => check_class_claim(self.pc(), c, w),
                None => Err("no walls claim to build the class's program from".into()),
            },
            Claim::Walls { .. } => check_claim(self.pc(), c),
            _ => check_claim(self.p, c),
        }
    }

    fn verdict(&self, cert: &Envelope<Claim>) -> CheckOutcome {
        sequence::obstruction_verdict(self, cert)
    }
}

impl<'a> sequence::Obstructions<'a> for Plane<'a> {
    fn proven(&self) -> Result<sequence::Proof, String> {
        proven(self.pc(), self.cert, self.walls.as_ref())
    }

    /// `invalid-spec` says X_init or X_goal is not inside X_cstr.
    fn overlap_shown(&self) -> Result<(), String> {
        if Set::BOTH
            .iter()
            .all(|&set| check_inside(self.p, set).is_ok())
        {
            return Err("invalid-spec, but X_init and X_goal both lie inside X_cstr".into());
        }
        Ok(())
    }
}

/// Claims that cannot both hold: a winding loop (noncontractible) and a
/// contractibility proof (open curve, winding zero, rectangles) of the same
/// set. Each is checked on its own as well; this refuses the pair before
/// either is believed, so that one checker defect cannot prove both.
fn contradictions(cert: &Certificate) -> Result<(), CheckOutcome> {
    for (i, a) in cert.claims.iter().enumerate() {
        let Claim::Noncontractible { set, .. } = a else {
            continue;
        };
        if let Some(j) = cert
            .claims
            .iter()
            .position(|b| matches!(b, Claim::Contractible { set: s, .. } if s == set))
        {
            // name the later of the two, the one that contradicts
            let (a, b) = (&cert.claims[i.min(j)], &cert.claims[i.max(j)]);
            return Err(fail(
                b.id(),
                format!(
                    "contradiction: claims {:?} and {:?} say X_{set} is both noncontractible and contractible",
                    a.id(),
                    b.id()
                ),
            ));
        }
    }
    Ok(())
}

/// What the claims prove. `Err` when the class claims are malformed for
/// any verdict (more chains than a certificate may have).
fn proven(
    pc: &Problem,
    cert: &Certificate,
    wd: Option<&WallsData>,
) -> Result<sequence::Proof, String> {
    let mut notes = Vec::new();
    let has = |f: &dyn Fn(&Claim) -> bool| cert.claims.iter().any(f);
    let inside = |s: Set| has(&|c| matches!(c, Claim::InsideCstr { set, .. } if *set == s));
    let both_inside = inside(Set::Init) && inside(Set::Goal);
    let mut infeasible = Vec::new();
    let mut continuous = Vec::new();
    if both_inside && has(&|c| matches!(c, Claim::Unreachable { .. })) {
        infeasible.push(ReasonKind::GoalUnreachable);
    }
    if both_inside
        && has(&|c| matches!(c, Claim::Noncontractible { set: Set::Init, .. }))
        && has(&|c| matches!(c, Claim::Contractible { set: Set::Goal, .. }))
    {
        continuous.push(ReasonKind::Theorem2);
    }
    if let Some((p0, wl, chains)) = wd {
        let m = chains.len();
        // the walls claim was checked, so its walls convert
        let ws = to_walls(pc, *p0, wl)?;
        let order = walls::chain_order(&ws, chains);
        // every class and prefix claim as a prefix in the kernel's chain
        // order (a class claim is the prefix of all m chains)
        let facts: Vec<(Vec<bool>, &Pt)> = cert
            .claims
            .iter()
            .filter_map(|c| match c {
                Claim::ClassInfeasible { sides, start, .. } if sides.len() == m => {
                    Some((order.iter().map(|&j| sides[j]).collect(), start))
                }
                Claim::PrefixInfeasible { sides, start, .. } if sides.len() <= m => {
                    Some((sides.clone(), start))
                }
                _ => None,
            })
            .collect();
        // per start: +0.0 makes -0.0 and 0.0 the same start, as == does
        let mut by_start: std::collections::BTreeMap<[u64; 2], Vec<&[bool]>> = Default::default();
        for (sides, st) in &facts {
            let key = [(st[0] + 0.0).to_bits(), (st[1] + 0.0).to_bits()];
            by_start.entry(key).or_default().push(sides);
        }
        if by_start.values().any(|v| walls::prefixes_cover(m, v)) {
            infeasible.push(ReasonKind::NoClassFeasible);
        }
        let all: Vec<&[bool]> = facts.iter().map(|f| f.0.as_slice()).collect();
        if walls::prefixes_cover(m, &all) {
            let starts: Vec<&Pt> = facts.iter().map(|f| f.1).collect();
            match starts_joined(pc, &starts) {
                Ok(()) => continuous.push(ReasonKind::ClassDisjoint),
                Err(why) => notes.push(why),
            }
        }
    }
    let proved = if !infeasible.is_empty() {
        Some((Verdict::Infeasible, infeasible))
    } else if !continuous.is_empty() {
        Some((Verdict::ContinuousInfeasible, continuous))
    } else {
        None
    };
    Ok(sequence::Proof { proved, notes })
}

/// For a region X_init (sliced), the starts of the class claims must be
/// joined inside it: they lie on one slice, each checked inside, and the
/// segment through all of them must be too. Other shapes: the starts lie on
/// the curve (each class claim checks that), a connected part of X_init.
fn starts_joined(p: &Problem, claims: &[&Pt]) -> Result<(), String> {
    let Some(d) = &p.dynamics else {
        return Err("class claims need [dynamics]".into());
    };
    let set = StartSet::new(&p.init, Some(d));
    let Some(region) = set.region() else {
        return Ok(());
    };
    let ca = 1 - d.progress_axis;
    let by_c = |a: &&&Pt, b: &&&Pt| a[ca].total_cmp(&b[ca]);
    if let (Some(lo), Some(hi)) = (claims.iter().min_by(by_c), claims.iter().max_by(by_c))
        && !region.contains_segment(**lo, **hi, p.tolerance())
    {
        return Err(format!(
            "the segment from {lo:?} to {hi:?} joining the starts leaves X_init"
        ));
    }
    Ok(())
}

fn set_shape(p: &Problem, set: Set) -> &Shape {
    match set {
        Set::Init => &p.init,
        Set::Goal => &p.goal,
    }
}

fn cyclic_equal(a: &[Pt], b: &[Pt]) -> bool {
    if a.len() != b.len() || a.is_empty() {
        return false;
    }
    let n = a.len();
    let rev: Vec<Pt> = b.iter().rev().copied().collect();
    (0..n)
        .any(|s| (0..n).all(|k| a[k] == b[(k + s) % n]) || (0..n).all(|k| a[k] == rev[(k + s) % n]))
}

fn finite_pts(pts: &[Pt]) -> bool {
    pts.iter().flatten().all(|v| v.is_finite())
}

/// Checks one claim with exact geometry. `Err` says why it fails.
pub fn check_claim(p: &Problem, c: &Claim) -> Result<(), String> {
    match c {
        Claim::InsideCstr { set, .. } => check_inside(p, *set),
        Claim::Noncontractible {
            set,
            loop_pts,
            point,
            winding,
            ..
        } => check_noncontractible(p, *set, loop_pts, *point, *winding),
        Claim::Contractible {
            set, method, rects, ..
        } => check_contractible(p, *set, *method, rects),
        Claim::Unreachable {
            start,
            region,
            walls,
            ..
        } => check_unreachable(p, *start, region, walls),
        Claim::Walls {
            p0, walls, chains, ..
        } => check_walls(p, *p0, walls, chains),
        Claim::ClassInfeasible { .. }
        | Claim::ClassFeasible { .. }
        | Claim::PrefixInfeasible { .. } => Err("a class claim is checked with its walls".into()),
    }
}

/// The set lies inside the box and meets no obstacle.
fn check_inside(p: &Problem, set: Set) -> Result<(), String> {
    let s = set_shape(p, set);
    if !p.bounds.contains_box(&s.bbox()) {
        return Err(format!("X_{set} is not inside space.bounds"));
    }
    let over = p.overlaps(s);
    if !over.is_empty() {
        return Err(format!("X_{set} meets {}", over.join(", ")));
    }
    Ok(())
}

/// The loop lies in the set (or is the set's loop) and winds `winding` != 0
/// times around `point`, which lies in X_viol.
fn check_noncontractible(
    p: &Problem,
    set: Set,
    loop_pts: &[Pt],
    point: Pt,
    winding: i64,
) -> Result<(), String> {
    let s = set_shape(p, set);
    if loop_pts.len() < 3 || !finite_pts(loop_pts) || !finite_pts(&[point]) {
        return Err("the loop needs at least 3 finite vertices".into());
    }
    match s {
        Shape::Loop(pts) => {
            if !cyclic_equal(loop_pts, pts) {
                return Err(format!("the loop is not the X_{set} loop of the spec"));
            }
        }
        _ => {
            for k in 0..loop_pts.len() {
                let (a, b) = (loop_pts[k], loop_pts[(k + 1) % loop_pts.len()]);
                if !s.contains_segment(a, b, p.tolerance()) {
                    return Err(format!("loop edge {k} from {a:?} to {b:?} leaves X_{set}"));
                }
            }
        }
    }
    if p.violation_at(point).is_none() {
        return Err(format!("point {point:?} is not certainly in X_viol"));
    }
    match winding_number(loop_pts, point) {
        Winding::OnCurve => Err("the point lies on the loop".into()),
        Winding::Number(w) if w != winding => Err(format!("winding number is {w}, not {winding}")),
        Winding::Number(0) => Err("winding number is 0".into()),
        Winding::Number(_) => Ok(()),
    }
}

fn check_contractible(
    p: &Problem,
    set: Set,
    method: Method,
    rects: &[RectArr],
) -> Result<(), String> {
    let s = set_shape(p, set);
    match method {
        Method::OpenCurve => match s {
            Shape::Point(_) | Shape::Segment(..) | Shape::Polyline(_) => Ok(()),
            _ => Err(format!("X_{set} is a {}, not an open curve", s.kind())),
        },
        Method::LoopWindsZero => {
            let Shape::Loop(pts) = s else {
                return Err(format!("X_{set} is a {}, not a loop", s.kind()));
            };
            loop_winds_zero(p, pts)
        }
        Method::Rectangles => check_rectangles(p, set, s, rects),
    }
}

/// Closed rectangles inside X_cstr whose union has no hole and covers the set.
fn check_rectangles(p: &Problem, set: Set, s: &Shape, rects: &[RectArr]) -> Result<(), String> {
    if rects.is_empty() {
        return Err("no rectangles".into());
    }
    let boxes: Vec<Aabb> = rects.iter().map(arr_rect).collect();
    for (k, b) in boxes.iter().enumerate() {
        if !(b.is_finite() && b.lo[0] < b.hi[0] && b.lo[1] < b.hi[1]) {
            return Err(format!("rectangle {k} is empty or not finite"));
        }
        if !p.box_is_free(b) {
            return Err(format!(
                "rectangle {k} {:?} is not inside X_cstr",
                rect_arr(b)
            ));
        }
    }
    let comp = Compressed::new(&boxes, &[s.bbox().inflate(2.0 * p.tolerance())]);
    if comp.union_has_hole() {
        return Err("the union of the rectangles has a hole".into());
    }
    if !comp.covers_shape(s, p.tolerance()) {
        return Err(format!("the rectangles do not cover X_{set}"));
    }
    Ok(())
}

fn to_walls(p: &Problem, p0: f64, walls: &[[f64; 4]]) -> Result<Vec<Wall>, String> {
    let d = p.dynamics.as_ref().ok_or("the spec has no [dynamics]")?;
    let n = model::steps(d);
    walls
        .iter()
        .enumerate()
        .map(|(i, w)| {
            let step = w[0];
            if !(step >= 1.0 && step <= n as f64 && step.fract() == 0.0) {
                return Err(format!("wall {i} has a bad step {step}"));
            }
            let step = step as usize;
            if w[1] != model::progress_at(d, p0, step) {
                return Err(format!("wall {i} is not at the progress of step {step}"));
            }
            if !(w[2].is_finite() && w[3].is_finite() && w[2] <= w[3]) {
                return Err(format!("wall {i} has a bad extent"));
            }
            Ok(Wall {
                step,
                p: w[1],
                lo: w[2],
                hi: w[3],
            })
        })
        .collect()
}

fn check_walls(
    p: &Problem,
    p0: f64,
    walls: &[[f64; 4]],
    chains: &[Vec<usize>],
) -> Result<(), String> {
    let d = p.dynamics.as_ref().ok_or("the spec has no [dynamics]")?;
    let ws = to_walls(p, p0, walls)?;
    for (i, w) in ws.iter().enumerate() {
        let (lo, hi) = w.ends(d);
        if p.segment_violation(lo, hi).is_none() {
            return Err(format!("wall {i} is not inside X_viol"));
        }
        // on a slanted X_init every start must pass every wall within the
        // horizon (progress is linear along each piece: the vertices decide)
        if let Some(pts) = slanted_init(p)
            && !pts
                .iter()
                .all(|q| model::reached_within(d, q[d.progress_axis], w.p))
        {
            return Err(format!(
                "wall {i} is not passed within the horizon from every start of X_init"
            ));
        }
    }
    let mut used = vec![false; ws.len()];
    for (ci, chain) in chains.iter().enumerate() {
        if chain.is_empty() {
            return Err(format!("chain {ci} is empty"));
        }
        for (k, &wi) in chain.iter().enumerate() {
            let w = ws
                .get(wi)
                .ok_or(format!("chain {ci} names a missing wall"))?;
            if used[wi] {
                return Err(format!("wall {wi} is in two chains"));
            }
            used[wi] = true;
            if k > 0 {
                let a = &ws[chain[k - 1]];
                if a.step + 1 != w.step {
                    return Err(format!(
                        "chain {ci}: walls {} and {wi} are not at consecutive steps",
                        chain[k - 1]
                    ));
                }
                if p.segment_violation(a.mid(d), w.mid(d)).is_none() {
                    return Err(format!(
                        "chain {ci}: the spine from wall {} to wall {wi} is not inside X_viol",
                        chain[k - 1]
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Is `start` a point of X_init with progress exactly `p0`, on a piece of
/// X_init parallel to the control axis (so all such starts lie on one
/// connected piece)? On a slanted segment or polyline X_init: is it within
/// half the slant slack of one of its pieces? Returns the start slack its
/// outer LP must carry (0 but on a slanted X_init).
pub fn start_on_init(p: &Problem, p0: f64, start: Pt) -> Result<f64, String> {
    let d = p.dynamics.as_ref().ok_or("the spec has no [dynamics]")?;
    let (pa, ca) = (d.progress_axis, 1 - d.progress_axis);
    match StartSet::new(&p.init, Some(d)) {
        StartSet::Slanted(pts) => {
            let e = model::slant_slack(p);
            let near = pts
                .windows(2)
                .any(|w| crate::geometry::dist_point_segment(start, w[0], w[1]) <= 0.5 * e);
            if !finite_pts(&[start]) || !near {
                return Err(format!(
                    "start {start:?} is not within {:e} of the slanted X_init",
                    0.5 * e
                ));
            }
            Ok(e)
        }
        StartSet::Region(region) => {
            // a region: the start lies on the slice at p0, inside with margin
            if start[pa] != p0 || !finite_pts(&[start]) {
                return Err("the start must lie at progress p0 exactly".into());
            }
            if !region.contains_point(start, 0.0, p.tolerance()) {
                return Err(format!("start {start:?} is not inside X_init"));
            }
            Ok(0.0)
        }
        StartSet::Across { p0: at, lo, hi, .. } => {
            if at != p0 || start[pa] != p0 {
                return Err("X_init and the start must lie at progress p0 exactly".into());
            }
            if !(start[ca] >= lo && start[ca] <= hi) {
                return Err(format!("start {start:?} is not on X_init"));
            }
            Ok(0.0)
        }
        _ => Err(format!(
            "class claims need a point, segment, polyline, rect, polygon, disc or annulus X_init, not a {}",
            p.init.kind()
        )),
    }
}

/// The points of X_init when it is a segment or polyline whose points lie
/// at different progress (with `[dynamics]`): a slanted X_init.
pub fn slanted_init(p: &Problem) -> Option<Vec<Pt>> {
    StartSet::new(&p.init, p.dynamics.as_ref())
        .slanted()
        .map(<[Pt]>::to_vec)
}

type WallsData = (f64, Vec<[f64; 4]>, Vec<Vec<usize>>);

fn check_class_claim(p: &Problem, c: &Claim, walls: &WallsData) -> Result<(), String> {
    if let Claim::ClassFeasible {
        sides,
        start,
        accel,
        cost,
        ..
    } = c
    {
        let d = p.dynamics.as_ref().ok_or("the spec has no [dynamics]")?;
        let (p0, wl, chains) = walls;
        if sides.len() != chains.len() {
            return Err(format!("{} sides for {} chains", sides.len(), chains.len()));
        }
        start_on_init(p, *p0, *start)?;
        let (s0, c0) = model::pc(d, *start);
        model::check_trajectory(p, d, s0, c0, accel)?;
        // the trajectory passes every wall of each chain on the claimed side
        let ws = to_walls(p, *p0, wl)?;
        walls::sides_hold(d, s0, c0, accel, &ws, chains, sides)?;
        let (c, v) = model::simulate(d, c0, accel);
        let j = model::cost_of(d, &c, &v, accel);
        if (j - cost).abs() > 1e-6 * j.abs().max(1.0) {
            return Err(format!("the trajectory costs {j}, not {cost}"));
        }
        return Ok(());
    }
    let (sides, start, ray, prefix) = match c {
        Claim::ClassInfeasible {
            sides, start, ray, ..
        } => (sides, start, ray, false),
        Claim::PrefixInfeasible {
            sides, start, ray, ..
        } => (sides, start, ray, true),
        _ => return Err("not a class claim".into()),
    };
    let d = p.dynamics.as_ref().ok_or("the spec has no [dynamics]")?;
    let (p0, wl, chains) = walls;
    if (!prefix && sides.len() != chains.len()) || sides.len() > chains.len() {
        return Err(format!("{} sides for {} chains", sides.len(), chains.len()));
    }
    let slack = start_on_init(p, *p0, *start)?;
    let ws = to_walls(p, *p0, wl)?;
    if chains.iter().flatten().any(|&i| i >= ws.len()) {
        return Err("a chain names a missing wall".into());
    }
    let (s0, c0) = model::pc(d, *start);
    // a prefix speaks of the first chains in the kernel's order, rebuilt
    // here from the walls (never taken from the certificate)
    let own;
    let chains = if prefix {
        own = walls::prefix_chains(&ws, chains, sides.len());
        &own
    } else {
        chains
    };
    let (rows, bounds) = rows::outer_rows(p, d, s0, &ws, chains, sides, c0, slack);
    exact::verify_ray(&rows, ray, &bounds)
}

/// A simple loop inside X_cstr is contractible iff it winds zero times
/// around one point of every connected piece of the complement of X_cstr.
pub fn loop_winds_zero(p: &Problem, pts: &[Pt]) -> Result<(), String> {
    for ob in &p.obstacles {
        for q in ob.shape.defining_points() {
            match winding_number(pts, q) {
                Winding::Number(0) => {}
                _ => return Err(format!("the loop winds around obstacle {}", ob.name)),
            }
        }
    }
    if let Some(m) = &p.map {
        let mut bb = Aabb::empty();
        pts.iter().for_each(|q| bb.add(*q));
        for (c, r) in m.closed_pixels(&bb).into_iter().flatten() {
            if m.is_obstacle(c, r)
                && winding_number(pts, m.pixel_center(c, r)) != Winding::Number(0)
            {
                return Err(format!("the loop winds around map pixel ({c}, {r})"));
            }
        }
    }
    Ok(())
}

fn check_unreachable(
    p: &Problem,
    start: Pt,
    region: &[RectArr],
    walls: &[RectArr],
) -> Result<(), String> {
    let tol = p.tolerance();
    if region.is_empty() {
        return Err("empty region".into());
    }
    if !p.init.contains_point(start, 0.0, tol) && !p.init.defining_points().contains(&start) {
        return Err(format!("start {start:?} is not a point of X_init"));
    }
    let rs: Vec<Aabb> = region.iter().map(arr_rect).collect();
    let ws: Vec<Aabb> = walls.iter().map(arr_rect).collect();
    for (k, b) in rs.iter().chain(ws.iter()).enumerate() {
        if !(b.is_finite() && b.lo[0] < b.hi[0] && b.lo[1] < b.hi[1]) {
            return Err(format!("rectangle {k} is empty or not finite"));
        }
    }
    if !rs.iter().any(|b| b.contains(start)) {
        return Err("start is not in the region".into());
    }
    for (k, w) in ws.iter().enumerate() {
        if p.box_violation(w).is_none() {
            return Err(format!("wall {k} {:?} is not inside X_viol", rect_arr(w)));
        }
    }
    for (k, b) in rs.iter().enumerate() {
        if p.goal.dist_box(b) <= tol {
            return Err(format!("X_goal meets region rectangle {k}"));
        }
    }
    // every edge between a region cell and a non-region cell that meets the
    // open box must lie in a wall
    let comp = Compressed::new(&rs, &[ws.clone(), vec![p.bounds]].concat());
    let (w, h) = (comp.w(), comp.h());
    let open_box_meets = |c: &Aabb| {
        c.lo[0] < p.bounds.hi[0]
            && p.bounds.lo[0] < c.hi[0]
            && c.lo[1] < p.bounds.hi[1]
            && p.bounds.lo[1] < c.hi[1]
    };
    let in_wall = |a: Pt, b: Pt| ws.iter().any(|r| r.contains(a) && r.contains(b));
    for j in 0..h {
        for i in 0..w {
            if !comp.is_covered(i, j) {
                continue;
            }
            let c = comp.cell(i, j);
            let nbrs: [(i64, i64, Pt, Pt); 4] = [
                (i as i64 - 1, j as i64, c.lo, [c.lo[0], c.hi[1]]),
                (i as i64 + 1, j as i64, [c.hi[0], c.lo[1]], c.hi),
                (i as i64, j as i64 - 1, c.lo, [c.hi[0], c.lo[1]]),
                (i as i64, j as i64 + 1, [c.lo[0], c.hi[1]], c.hi),
            ];
            for (ni, nj, a, b) in nbrs {
                if ni < 0 || nj < 0 || ni as usize >= w || nj as usize >= h {
                    return Err("region reaches the frame".into());
                }
                let (ni, nj) = (ni as usize, nj as usize);
                if comp.is_covered(ni, nj) || !open_box_meets(&comp.cell(ni, nj)) {
                    continue;
                }
                if !in_wall(a, b) {
                    return Err(format!(
                        "boundary edge {a:?}-{b:?} of the region is not in a wall"
                    ));
                }
            }
        }
    }
    Ok(())
}
