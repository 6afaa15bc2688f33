//! Certificates of three-axis specs: the same envelope as the plane's
//! (schema, spec by path and sha256, verdict, reason, required_modes,
//! tolerance), with the claims of THEOREMS.md §7. [`check3`] re-verifies
//! each claim with the kernel's exact predicates (`kernel::space3`), never
//! a grid, and ties the verdict to what the claims prove.

use super::sequence::{self, Claimed, Proof};
use super::{CheckOutcome, Envelope, ReasonKind, Set, Verdict, fail};
use crate::kernel::space3::{self as k3, P3};
use crate::spec::{Extent, Problem3};
use serde::{Deserialize, Serialize};

/// One claim about a three-axis spec and the data that proves it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Claim3 {
    /// X_init / X_goal (its shape times its extent of the third axis) lies
    /// certainly in X_cstr: re-checked by a box cover.
    InsideCstr { id: String, set: Set },
    /// X_init is noncontractible in X_cstr: `loop` (vertices `[x, y,
    /// heading]`, closed) lies in X_init and X_cstr and has heading degree
    /// `degree` != 0 around the circle.
    HeadingLoop {
        id: String,
        #[serde(rename = "loop")]
        loop_pts: Vec<P3>,
        degree: i64,
    },
    /// X_init is noncontractible in X_cstr: `loop` in the slice
    /// `t = at_time` lies in X_init and X_cstr and winds `winding` != 0
    /// times around `point`; `sigma` (vertices `[x, y, t]`) rises strictly
    /// in time through (point, at_time), lies in X_viol and starts and ends
    /// outside the open box, so it links the loop.
    LinkingLoop {
        id: String,
        #[serde(rename = "loop")]
        loop_pts: Vec<[f64; 2]>,
        at_time: f64,
        point: [f64; 2],
        winding: i64,
        sigma: Vec<P3>,
    },
    /// The set is convex in (x, y, third) (a convex shape times a slice, a
    /// heading interval or the whole time axis) and so contractible; with
    /// its `inside-cstr` claim, contractible in X_cstr.
    Convex { id: String, set: Set },
    /// X_init (a time slice) is contractible in X_cstr: its tube up to
    /// `lift_time` and a convex cover of it at `lift_time` lie in X_cstr.
    Lifted {
        id: String,
        set: Set,
        lift_time: f64,
    },
}

impl Claim3 {
    pub fn id(&self) -> &str {
        match self {
            Claim3::InsideCstr { id, .. }
            | Claim3::HeadingLoop { id, .. }
            | Claim3::LinkingLoop { id, .. }
            | Claim3::Convex { id, .. }
            | Claim3::Lifted { id, .. } => id,
        }
    }
}

impl Claimed for Claim3 {
    fn id(&self) -> &str {
        Claim3::id(self)
    }
    fn kind(&self) -> &'static str {
        match self {
            Claim3::InsideCstr { .. } => "inside-cstr",
            Claim3::HeadingLoop { .. } => "heading-loop",
            Claim3::LinkingLoop { .. } => "linking-loop",
            Claim3::Convex { .. } => "convex",
            Claim3::Lifted { .. } => "lifted",
        }
    }
}

/// A three-axis certificate: the one envelope with [`Claim3`] claims and
/// `axes = 3`.
pub type Certificate3 = Envelope<Claim3>;

/// Checks one claim from the spec. `Err` says why it fails.
pub fn check_claim3(p: &Problem3, c: &Claim3) -> Result<(), String> {
    match c {
        Claim3::InsideCstr { set, .. } => {
            let s = p.set(*set);
            k3::set_inside(p, &s.shape, s.extent).map_err(|e| format!("X_{set}: {e}"))
        }
        Claim3::HeadingLoop {
            loop_pts, degree, ..
        } => {
            let d = k3::check_heading_loop(p, loop_pts)?;
            if d != *degree {
                return Err(format!("the loop has heading degree {d}, not {degree}"));
            }
            Ok(())
        }
        Claim3::LinkingLoop {
            loop_pts,
            at_time,
            point,
            winding,
            sigma,
            ..
        } => k3::check_linking(p, loop_pts, *at_time, *point, *winding, sigma),
        Claim3::Convex { set, .. } => {
            let s = p.set(*set);
            if k3::set_is_convex(p, &s.shape, s.extent) {
                Ok(())
            } else {
                Err(format!(
                    "X_{set} (a {} times {}) is not convex in the chart",
                    s.shape.kind(),
                    extent_words(s.extent)
                ))
            }
        }
        Claim3::Lifted { set, lift_time, .. } => {
            if *set != Set::Init {
                return Err("only X_init is lifted".into());
            }
            k3::check_lift(p, *lift_time)
        }
    }
}

fn extent_words(e: Extent) -> String {
    match e {
        Extent::Whole => "the whole third axis".into(),
        Extent::At(t) => format!("the slice {t}"),
        Extent::Interval([a, b]) => format!("[{a}, {b}]"),
    }
}

/// What the checked claims of a three-axis certificate prove.
fn proven3(cert: &Certificate3) -> Proof {
    let has = |f: &dyn Fn(&Claim3) -> bool| cert.claims.iter().any(f);
    let inside = |s: Set| has(&|c| matches!(c, Claim3::InsideCstr { set, .. } if *set == s));
    let init_noncontractible =
        has(&|c| matches!(c, Claim3::HeadingLoop { .. } | Claim3::LinkingLoop { .. }));
    let goal_contractible = has(&|c| matches!(c, Claim3::Convex { set: Set::Goal, .. }));
    let proved =
        (inside(Set::Init) && inside(Set::Goal) && init_noncontractible && goal_contractible)
            .then(|| (Verdict::ContinuousInfeasible, vec![ReasonKind::Theorem2]));
    Proof {
        proved,
        notes: vec![],
    }
}

/// Claims that cannot both hold: a noncontractibility witness of X_init
/// (heading or linking loop) next to a contractibility one (convex, lift).
/// Each claim is checked on its own as well; this refuses the pair before
/// either is believed, so that one checker defect cannot prove both.
/// The same for `invalid-spec` beside an `inside-cstr` claim of a set
/// that is shown to overlap X_viol.
fn contradictions3(p: &Problem3, cert: &Certificate3) -> Result<(), CheckOutcome> {
    let first = |f: &dyn Fn(&Claim3) -> bool| cert.claims.iter().position(f);
    let noncontractible =
        first(&|c| matches!(c, Claim3::HeadingLoop { .. } | Claim3::LinkingLoop { .. }));
    let contractible = first(&|c| {
        matches!(
            c,
            Claim3::Convex { set: Set::Init, .. } | Claim3::Lifted { set: Set::Init, .. }
        )
    });
    if let (Some(a), Some(b)) = (noncontractible, contractible) {
        let (a, b) = (&cert.claims[a.min(b)], &cert.claims[a.max(b)]);
        return Err(fail(
            b.id(),
            format!(
                "contradiction: claims {:?} and {:?} say X_init is both noncontractible and contractible",
                a.id(),
                b.id()
            ),
        ));
    }
    if cert.verdict == Verdict::InvalidSpec.as_str() {
        for c in &cert.claims {
            if let Claim3::InsideCstr { set, .. } = c {
                let s = p.set(*set);
                if k3::overlap_witness(p, &s.shape, s.extent).is_some() {
                    return Err(fail(
                        c.id(),
                        format!(
                            "contradiction: a point of X_{set} is shown in X_viol or outside the box (invalid-spec), and this claim says X_{set} lies inside X_cstr"
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Checks every claim of `cert` against `p`, and that the verdict, reason
/// and `required_modes` are exactly what the claims prove.
pub fn check3(p: &Problem3, cert: &Certificate3) -> CheckOutcome {
    sequence::check_envelope::<Space3>(p, cert)
}

/// The three axes' claims in the one check sequence.
struct Space3<'a> {
    p: &'a Problem3,
    cert: &'a Certificate3,
}

impl<'a> sequence::Family<'a> for Space3<'a> {
    type Problem = Problem3;
    type Claim = Claim3;
    const AXES: Option<u32> = Some(3);

    fn tolerance(p: &Problem3) -> f64 {
        p.tolerance()
    }

    fn prepare(p: &'a Problem3, cert: &'a Certificate3) -> Result<Space3<'a>, CheckOutcome> {
        contradictions3(p, cert)?;
        Ok(Space3 { p, cert })
    }

    fn check_claim(&self, c: &Claim3) -> Result<(), String> {
        check_claim3(self.p, c)
    }

    fn verdict(&self, cert: &Envelope<Claim3>) -> CheckOutcome {
        sequence::obstruction_verdict(self, cert)
    }
}

impl<'a> sequence::Obstructions<'a> for Space3<'a> {
    fn proven(&self) -> Result<Proof, String> {
        Ok(proven3(self.cert))
    }

    /// An overlap must be shown, not merely left undecided by a cover.
    fn overlap_shown(&self) -> Result<(), String> {
        let shown = Set::BOTH.into_iter().any(|s| {
            let set = self.p.set(s);
            k3::overlap_witness(self.p, &set.shape, set.extent).is_some()
        });
        if shown {
            Ok(())
        } else {
            Err("invalid-spec, but no point of X_init or X_goal is shown in X_viol or outside space.bounds".into())
        }
    }

    /// The plane's class stage has no three-axis counterpart.
    fn report_allowed(v: Verdict) -> Result<(), String> {
        if v == Verdict::ContinuousSuboptimal {
            return Err(
                "continuous-suboptimal needs the class analysis, which three-axis specs do not have"
                    .into(),
            );
        }
        Ok(())
    }
}
