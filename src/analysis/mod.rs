//! The verifier: from a [`Problem`] to a verdict, the report and the
//! certificate. The pipeline runs the stages (membership, grid, topology,
//! classes); pure decisions ([`sets::decide_topology`],
//! [`decide::decide_classes`]) turn their findings into a typed
//! [`Decision`]; the report and the certificate are assembled once at the
//! end. Every certified claim is re-checked with [`certificate::check_claim`]
//! before it is used, and the whole certificate with [`certificate::check`],
//! so a claim the independent checker would reject never reaches a verdict.

mod decide;
mod report;
mod sets;
pub mod space3;
mod stage;

pub use decide::decide_classes;
pub use report::{
    ClassRow, ClassStats, Gap, GraphStats, Reason, ReasonKind, Report, SetReport, SpecErrorKind,
    SpecErrorReason, SpecErrorReport, TopologyReport, Verdict, WitnessReport,
};
pub use sets::{TopologyDecision, contractibility, decide_topology};
pub use stage::{Slice, init_slices};

use crate::certificate::{self, Certificate, Claim, Envelope, Set, SpecRef};
use crate::classes;
use crate::geometry::Pt;
use crate::grid::{self, Grid};
use crate::spec::Problem;
use crate::topology::{self, Contractibility};
use std::collections::BTreeMap;
use std::time::Instant;

/// Everything the verifier found.
pub struct Analysis {
    pub report: Report,
    pub certificate: Certificate,
    pub grid: Option<Grid>,
    pub init: Option<Contractibility>,
    pub goal: Option<Contractibility>,
    /// The class analysis, when [dynamics] was analyzed.
    pub classes: Option<ClassOutcome>,
    /// With `invalid-spec`: the sets not inside X_cstr, and why.
    pub outside: Vec<(Set, String)>,
}

/// The class stage's result.
#[derive(Debug, Clone)]
pub enum ClassOutcome {
    Done(Box<classes::Analysis>),
    /// Too many classes to enumerate: the prefix search ran instead, for
    /// class-disjointness; the string says why the classes were not
    /// enumerated.
    Searched(Box<classes::prefix::PrefixSearch>, String),
    Skipped(String),
}

/// A typed decision: the verdict, what it implies for the policy's modes,
/// the reasons (the first is the certificate's `reason`), the claims that
/// prove it, and what the class analysis found for the report.
#[derive(Debug, Clone)]
pub struct Decision {
    pub verdict: Verdict,
    pub required_modes: Option<u32>,
    pub reasons: Vec<Reason>,
    pub claims: Vec<Claim>,
    pub facts: ClassFacts,
}

impl Decision {
    pub fn new(
        verdict: Verdict,
        required_modes: Option<u32>,
        reason: Reason,
        claims: Vec<Claim>,
    ) -> Decision {
        Decision {
            verdict,
            required_modes,
            reasons: vec![reason],
            claims,
            facts: ClassFacts::default(),
        }
    }
}

/// What the class analysis found, for the report.
#[derive(Debug, Clone, Default)]
pub struct ClassFacts {
    pub rows: Vec<ClassRow>,
    pub critical_states: Vec<Pt>,
    pub gap: Option<Gap>,
    pub stats: Option<ClassStats>,
}

/// Milliseconds since `t`, for the timings of both pipelines.
pub(crate) fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Runs the whole verification.
pub fn verify(p: &Problem) -> Analysis {
    verify_with(p, &Options::default())
}

/// Knobs of the analysis (CLI flags).
#[derive(Debug, Clone)]
pub struct Options {
    /// Beyond this many classes the verdict is `inconclusive`.
    pub max_classes: usize,
    /// Starts in the coarse sweep along X_init.
    pub coarse_starts: usize,
    /// Bisection tolerance along the control axis, as a fraction of the cell.
    pub bisect_cells: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_classes: 64,
            coarse_starts: 21,
            bisect_cells: 0.1,
        }
    }
}

/// The stage times, in milliseconds, by stage name.
struct Timings {
    all: Instant,
    ms: BTreeMap<String, f64>,
}

impl Timings {
    /// Runs `f`, recording its time under `name`.
    fn time<T>(&mut self, name: &str, f: impl FnOnce() -> T) -> T {
        let t = Instant::now();
        let out = f();
        self.ms.insert(name.into(), ms(t));
        out
    }
}

/// X_init and X_goal inside X_cstr (exact geometry): the claims for those
/// inside, and why the others are not.
fn membership(p: &Problem) -> (Vec<Claim>, Vec<(Set, String)>) {
    let mut inside = Vec::new();
    let mut outside = Vec::new();
    for set in Set::BOTH {
        let claim = Claim::InsideCstr {
            id: format!("{set}-inside-cstr"),
            set,
        };
        match certificate::check_claim(p, &claim) {
            Ok(()) => inside.push(claim),
            Err(why) => outside.push((set, format!("X_{set} is not inside X_cstr: {why}"))),
        }
    }
    (inside, outside)
}

/// Runs the whole verification with options.
pub fn verify_with(p: &Problem, opts: &Options) -> Analysis {
    let mut tm = Timings {
        all: Instant::now(),
        ms: BTreeMap::new(),
    };
    let (inside, outside) = tm.time("membership", || membership(p));
    if !outside.is_empty() {
        let dec = Decision {
            verdict: Verdict::InvalidSpec,
            required_modes: None,
            reasons: outside
                .iter()
                .map(|(_, why)| Reason::new(ReasonKind::Overlap, why.clone()))
                .collect(),
            claims: vec![],
            facts: ClassFacts::default(),
        };
        let (report, certificate) = finish(p, Report::new(p, p.tolerance()), dec, tm);
        return Analysis {
            report,
            certificate,
            grid: None,
            init: None,
            goal: None,
            classes: None,
            outside,
        };
    }
    let g = tm.time("rasterize", || grid::rasterize(p));
    let (free, betti) = tm.time("topology", || {
        let free = topology::free_labels(&g);
        let betti = topology::betti(&g, &free);
        (free, betti)
    });
    let unreachable = tm.time("reachability", || sets::unreachable_claim(p, &g, &free));
    let (ic, gc) = tm.time("contractibility", || {
        (
            self_checked(p, &g, Set::Init),
            self_checked(p, &g, Set::Goal),
        )
    });
    let mut report = Report::new(p, p.tolerance());
    let counts = g.cstr_counts();
    report.topology = TopologyReport {
        cells: [g.nx, g.ny],
        cell: g.h,
        components: betti.components,
        holes: betti.holes,
        free_cells: counts[0],
        mixed_cells: counts[1],
        blocked_cells: counts[2],
    };
    report.init = sets::set_report(&ic);
    report.goal = sets::set_report(&gc);
    let (mut dec, class_data) = match decide_topology(p, &g, unreachable, &ic, &gc) {
        TopologyDecision::Decided(dec) => (*dec, None),
        TopologyDecision::Classes(d) => {
            let (mut dec, outcome) = tm.time("classes", || stage::decide(p, d, &g, opts));
            dec.claims.extend(sets::set_claims(&ic, &gc));
            (dec, Some(outcome))
        }
    };
    dec.claims.splice(0..0, inside);
    let (report, certificate) = finish(p, report, dec, tm);
    Analysis {
        report,
        certificate,
        grid: Some(g),
        init: Some(ic),
        goal: Some(gc),
        classes: class_data,
        outside,
    }
}

/// The contractibility of a set, its claim re-checked with exact geometry:
/// a grid proof the checker rejects is undecided.
fn self_checked(p: &Problem, g: &Grid, set: Set) -> Contractibility {
    let c = contractibility(p, g, set);
    match sets::claim_of(&c, set).map(|claim| certificate::check_claim(p, &claim)) {
        Some(Err(why)) => Contractibility::Undecided(format!(
            "the grid suggested a proof that exact geometry rejects ({why})"
        )),
        _ => c,
    }
}

/// The report and the certificate of a decision. The whole certificate
/// goes through the independent checker once more: a verdict whose proof it
/// would reject is not reported.
fn finish(
    p: &Problem,
    mut report: Report,
    dec: Decision,
    mut tm: Timings,
) -> (Report, Certificate) {
    report.verdict = dec.verdict;
    report.required_modes = dec.required_modes;
    report.reasons = dec.reasons;
    report.classes = dec.facts.rows;
    report.critical_states = dec.facts.critical_states;
    report.gap = dec.facts.gap;
    report.class_stats = dec.facts.stats;
    tm.ms.insert("total".into(), ms(tm.all));
    report.timings_ms = tm.ms;
    let certificate = make_cert(p, &report, dec.claims);
    let outcome = certificate::check(p, &certificate);
    let certificate = checked_or_withdrawn(
        certificate,
        outcome,
        &mut report.verdict,
        &mut report.required_modes,
        &mut report.reasons,
    );
    (report, certificate)
}

/// The self-check both pipelines end with: when the independent checker
/// rejects the certificate, the verdict becomes `inconclusive` with a
/// `self-check-failed` reason first, and the certificate keeps its
/// envelope (with that verdict) and no claim.
pub(crate) fn checked_or_withdrawn<C>(
    mut cert: Envelope<C>,
    outcome: certificate::CheckOutcome,
    verdict: &mut Verdict,
    modes: &mut Option<u32>,
    reasons: &mut Vec<Reason>,
) -> Envelope<C> {
    if let certificate::CheckOutcome::Invalid { claim, why, .. } = outcome {
        *verdict = Verdict::Inconclusive;
        *modes = None;
        reasons.insert(
            0,
            Reason::new(
                ReasonKind::SelfCheckFailed,
                format!("claim `{claim}` did not re-check ({why})"),
            ),
        );
        cert.verdict = verdict.as_str().into();
        cert.reason = Some(ReasonKind::SelfCheckFailed.as_str().into());
        cert.required_modes = None;
        cert.claims = vec![];
    }
    cert
}

fn make_cert(p: &Problem, r: &Report, claims: Vec<Claim>) -> Certificate {
    Envelope::new(
        SpecRef {
            path: p.source.path.to_string_lossy().into_owned(),
            sha256: p.source.sha256.clone(),
            map_sha256: p.source.map_sha256.clone(),
        },
        None,
        r.verdict,
        r.reasons.first().map(|x| x.kind),
        r.required_modes,
        p.tolerance(),
        claims,
    )
}

#[cfg(test)]
mod self_check_tests {
    use super::*;

    /// A certificate the checker rejects is withdrawn: the verdict becomes
    /// inconclusive with self-check-failed first, and no claim is left; one
    /// it accepts is kept as it is.
    #[test]
    fn a_rejected_certificate_is_withdrawn_and_an_accepted_one_kept() {
        let spec = SpecRef {
            path: "x.toml".into(),
            sha256: "0".into(),
            map_sha256: None,
        };
        let claims = vec![Claim::InsideCstr {
            id: "init-inside-cstr".into(),
            set: Set::Init,
        }];
        let reason = Reason::new(ReasonKind::Theorem2, "a loop".to_string());
        let cert = Envelope::new(
            spec,
            None,
            Verdict::ContinuousInfeasible,
            Some(ReasonKind::Theorem2),
            Some(2),
            1e-9,
            claims,
        );
        let (mut v, mut m, mut r) = (Verdict::ContinuousInfeasible, Some(2), vec![reason]);
        let kept = checked_or_withdrawn(
            cert.clone(),
            certificate::CheckOutcome::Valid { claims: 1 },
            &mut v,
            &mut m,
            &mut r,
        );
        assert_eq!(kept, cert);
        assert_eq!((v, m, r.len()), (Verdict::ContinuousInfeasible, Some(2), 1));
        let bad = certificate::CheckOutcome::Invalid {
            claim: "init-inside-cstr".into(),
            why: "X_init meets pillar".into(),
            verified: 0,
        };
        let w = checked_or_withdrawn(cert, bad, &mut v, &mut m, &mut r);
        assert_eq!((v, m), (Verdict::Inconclusive, None));
        assert_eq!(r[0].kind, ReasonKind::SelfCheckFailed);
        assert!(
            r[0].detail
                .contains("`init-inside-cstr` did not re-check (X_init meets pillar)")
        );
        assert_eq!(r.len(), 2);
        assert_eq!(w.verdict, "inconclusive");
        assert_eq!(w.reason.as_deref(), Some("self-check-failed"));
        assert_eq!(w.required_modes, None);
        assert!(w.claims.is_empty());
    }
}
