//! The one check sequence every certificate goes through, whatever its
//! claim family: the axes, the tolerance, the schema version each claim
//! needs, the family's refusals before any claim is believed
//! (contradictions), every claim, then the verdict, its reason and its
//! `required_modes` against what the checked claims prove. A family (the
//! plane's [`super::Claim`], the three axes' [`super::space3::Claim3`])
//! supplies only its claim checks and what they prove.

use super::{CheckOutcome, Envelope, ReasonKind, Verdict, fail};

/// A claim of some family, as the sequence sees it.
pub trait Claimed {
    /// The claim's id, which a failure names.
    fn id(&self) -> &str;
    /// Its kind on the wire (for messages).
    fn kind(&self) -> &'static str;
    /// The schema version that introduced this kind of claim: a
    /// certificate of an older version cannot hold it.
    fn since_version(&self) -> u32 {
        1
    }
}

/// What the checked claims of a certificate prove.
#[derive(Debug, Clone, PartialEq)]
pub struct Proof {
    /// The strongest proved verdict and the reasons that prove it; `None`
    /// when nothing is proved (then only a report verdict may be stated).
    pub proved: Option<(Verdict, Vec<ReasonKind>)>,
    /// Why an expected proof did not come together (shown when a proved
    /// verdict is stated without it).
    pub notes: Vec<String>,
}

/// A claim family, implemented by the state its claims are checked in
/// (built by [`Family::prepare`] from the problem and the certificate).
pub trait Family<'a>: Sized {
    type Problem: 'a;
    type Claim: Claimed + 'a;
    /// The `axes` value its certificates carry.
    const AXES: Option<u32>;
    /// Whether its certificates name a policy.
    const POLICY: bool = false;
    /// The spec's tolerance, which the certificate's must reach.
    fn tolerance(p: &Self::Problem) -> f64;
    /// Refusals that come before any claim is believed (claims that
    /// contradict each other, a context a claim names but the spec lacks),
    /// and the state the claims are then checked in.
    fn prepare(p: &'a Self::Problem, cert: &'a Envelope<Self::Claim>)
    -> Result<Self, CheckOutcome>;
    /// Checks one claim; `Err` says why it fails.
    fn check_claim(&self, c: &Self::Claim) -> Result<(), String>;
    /// Ties the verdict (and what comes with it) to what the claims, all
    /// checked, prove; an obstruction family answers with
    /// [`obstruction_verdict`].
    fn verdict(&self, cert: &Envelope<Self::Claim>) -> CheckOutcome;
}

/// A family whose verdicts are the verifier's (obstructions and reports).
pub trait Obstructions<'a>: Family<'a> {
    /// What the claims, all checked, prove.
    fn proven(&self) -> Result<Proof, String>;
    /// `Ok` when the spec shows a point of X_init or X_goal outside X_cstr
    /// (what `invalid-spec` says); `Err` says that it does not.
    fn overlap_shown(&self) -> Result<(), String>;
    /// Whether this family may state report verdict `v` at all (the three
    /// axes have no class analysis, so no `continuous-suboptimal`).
    fn report_allowed(_v: Verdict) -> Result<(), String> {
        Ok(())
    }
}

/// Checks `cert` against `p` in the one sequence.
pub fn check_envelope<'a, F: Family<'a>>(
    p: &'a F::Problem,
    cert: &'a Envelope<F::Claim>,
) -> CheckOutcome {
    if cert.axes != F::AXES {
        let words = |a: Option<u32>| a.map_or("absent".to_string(), |a| a.to_string());
        return fail(
            "axes",
            format!(
                "this spec's certificates have axes {}, but axes is {}",
                words(F::AXES),
                words(cert.axes)
            ),
        );
    }
    if cert.policy.is_some() != F::POLICY {
        return fail(
            "policy",
            if F::POLICY {
                "a policy certificate names its policy, and this one does not"
            } else {
                "this certificate names a policy, but its claims are not a policy's"
            },
        );
    }
    if let Err(bad) = tolerance_ok(cert.tolerance, F::tolerance(p)) {
        return bad;
    }
    if let Some(c) = cert
        .claims
        .iter()
        .find(|c| c.since_version() > cert.schema_version)
    {
        return fail(
            c.id(),
            format!(
                "a {} claim needs schema_version {}",
                c.kind(),
                c.since_version()
            ),
        );
    }
    let cx = match F::prepare(p, cert) {
        Ok(cx) => cx,
        Err(bad) => return bad,
    };
    for (i, c) in cert.claims.iter().enumerate() {
        if let Err(why) = cx.check_claim(c) {
            return fail(c.id(), why).after(i);
        }
    }
    cx.verdict(cert).after(cert.claims.len())
}

/// Ties the verdict, reason and `required_modes` to exactly what the claims
/// prove: the strongest proved verdict, one of its reasons, and the modes it
/// implies ([`modes_of`]); `invalid-spec` only with an overlap shown; an
/// unproved verdict only when nothing is proved.
pub fn obstruction_verdict<'a, F: Obstructions<'a>>(
    cx: &F,
    cert: &Envelope<F::Claim>,
) -> CheckOutcome {
    let (verdict, reason) = match parse_verdict(&cert.verdict, cert.reason.as_deref()) {
        Ok(v) => v,
        Err(bad) => return bad,
    };
    let proof = match cx.proven() {
        Ok(x) => x,
        Err(why) => return fail("verdict", why),
    };
    let n = cert.claims.len();
    let Some((want, reasons)) = proof.proved else {
        if verdict == Verdict::InvalidSpec {
            if let Err(why) = cx.overlap_shown() {
                return fail("verdict", why);
            }
            if cert.required_modes.is_some() || reason != Some(ReasonKind::Overlap) {
                return fail(
                    "verdict",
                    "invalid-spec has reason \"overlap\" and no required_modes",
                );
            }
            return CheckOutcome::Valid { claims: n };
        }
        if let Err(why) = F::report_allowed(verdict).and(unproved(verdict, reason, &proof.notes)) {
            return fail("verdict", why);
        }
        return modes_ok(verdict, cert.required_modes, n);
    };
    let names = || {
        reasons
            .iter()
            .map(|r| r.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    if verdict != want {
        return fail(
            "verdict",
            format!(
                "the claims prove {} ({}), not {:?}",
                want.as_str(),
                names(),
                cert.verdict
            ),
        );
    }
    if !reason.is_some_and(|r| reasons.contains(&r)) {
        let shown = reason.map_or("none", ReasonKind::as_str);
        return fail(
            "verdict",
            format!(
                "the claims prove {} by {}, not by reason {shown:?}",
                want.as_str(),
                names()
            ),
        );
    }
    modes_ok(want, cert.required_modes, n)
}

/// The certificate's tolerance is at least the spec's.
fn tolerance_ok(cert: f64, spec: f64) -> Result<(), CheckOutcome> {
    if cert.is_finite() && cert >= spec * (1.0 - 1e-12) {
        return Ok(());
    }
    Err(fail(
        "tolerance",
        format!("tolerance {cert} is below this spec's {spec}"),
    ))
}

/// The verdict and reason a certificate names, known to this checker.
fn parse_verdict(
    verdict: &str,
    reason: Option<&str>,
) -> Result<(Verdict, Option<ReasonKind>), CheckOutcome> {
    let Some(v) = Verdict::parse(verdict) else {
        return Err(fail("verdict", format!("unknown verdict {verdict:?}")));
    };
    match reason.map(|r| (r, ReasonKind::parse(r))) {
        None => Ok((v, None)),
        Some((_, Some(r))) => Ok((v, Some(r))),
        Some((r, None)) => Err(fail("verdict", format!("unknown reason {r:?}"))),
    }
}

/// The `required_modes` a verdict implies. Proved verdicts: 2 for
/// continuous-infeasible (a 1-mode policy is continuous; the claims say
/// nothing about 3), none for infeasible (no policy works). Unproved
/// verdicts (reports, not proof claims): 1 for no-obstruction and
/// continuous-suboptimal (a continuous policy is not ruled out), none for
/// inconclusive and invalid-spec.
pub fn modes_of(v: Verdict) -> Option<u32> {
    match v {
        Verdict::ContinuousInfeasible => Some(2),
        Verdict::NoObstruction | Verdict::ContinuousSuboptimal => Some(1),
        Verdict::Infeasible | Verdict::Inconclusive | Verdict::InvalidSpec => None,
    }
}

/// The certificate's `required_modes` is what verdict `want` implies.
fn modes_ok(want: Verdict, modes: Option<u32>, claims: usize) -> CheckOutcome {
    if modes != modes_of(want) {
        return fail(
            "verdict",
            format!(
                "{} implies required_modes {:?}, not {modes:?}",
                want.as_str(),
                modes_of(want),
            ),
        );
    }
    CheckOutcome::Valid { claims }
}

/// A verdict stated when the claims prove nothing: a report (not a proof
/// verdict), with a reason that is not a proof's.
fn unproved(verdict: Verdict, reason: Option<ReasonKind>, notes: &[String]) -> Result<(), String> {
    let shown = reason.map_or("none", ReasonKind::as_str);
    match (verdict, reason) {
        (Verdict::Infeasible | Verdict::ContinuousInfeasible, _) => Err(format!(
            "the claims do not prove {} (reason {shown:?}){}",
            verdict.as_str(),
            notes.iter().map(|n| format!(": {n}")).collect::<String>()
        )),
        (_, None) => Err(format!("verdict {} without a reason", verdict.as_str())),
        (_, Some(r)) if ReasonKind::PROOFS.contains(&r) => Err(format!(
            "verdict {} with reason {shown:?}, which the claims do not prove",
            verdict.as_str()
        )),
        _ => Ok(()),
    }
}
