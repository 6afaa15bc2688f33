//! Policy certificates (`prove`): the envelope names the spec and the
//! policy (its tensors and run file, or its ONNX model, by sha256, and the
//! gate rule), and one
//! claim lists the pieces of X_init proven. `check` reads the policy files
//! itself ([`crate::kernel::policy::net`], no candle), re-runs the closed-loop bound
//! ([`crate::kernel::policy::bound`]) on every piece, and ties the verdict to the
//! pieces' cover: `proved` when they cover X_init, else `partial`.

use super::sequence::{self, Claimed};
use super::{CheckOutcome, Envelope, PolicyVerdict, RectArr, arr_rect, fail};
use crate::kernel::policy::{Loop, MAX_DEPTH};
use crate::spec::Problem;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Most pieces one certificate may list (the checker re-bounds each).
pub const MAX_PIECES: usize = 1 << 22;

/// One claim about a policy and the data that proves it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PolicyClaim {
    /// From every start of each piece `[depth, index]` (the starts `a + s
    /// (b - a)` of the segment X_init with `s` in `[index / 2^depth,
    /// (index + 1) / 2^depth]`), the closed loop of the named policy and
    /// the simulator, `steps` steps long, succeeds (THEOREMS.md §8): the
    /// point mass is safe in continuous time and ends in X_goal, and
    /// `goal_boxes[i]` holds piece i's last positions and lies in X_goal;
    /// the vehicle meets the two-disc constraint at every step state,
    /// stays within the road's limits and meets X_goal at some step, and
    /// `goal_boxes[i]` holds the positions where it met X_goal and meets
    /// it. `fraction` is the pieces' share of X_init.
    PiecesProven {
        id: String,
        steps: u32,
        pieces: Vec<[u64; 2]>,
        goal_boxes: Vec<RectArr>,
        fraction: f64,
    },
}

impl Claimed for PolicyClaim {
    fn id(&self) -> &str {
        match self {
            PolicyClaim::PiecesProven { id, .. } => id,
        }
    }
    fn kind(&self) -> &'static str {
        "pieces-proven"
    }
    fn since_version(&self) -> u32 {
        3
    }
}

/// A policy certificate.
pub type PolicyCertificate = Envelope<PolicyClaim>;

/// What a policy certificate is checked against: the spec and the policy
/// as `check` read it from the named files.
pub struct PolicyProblem {
    pub problem: Problem,
    pub net: crate::kernel::policy::Policy,
}

/// Pieces as integer ranges at the deepest depth: `[lo, hi)` of `2^30`.
fn span(piece: [u64; 2]) -> Result<(u64, u64), String> {
    let [d, i] = piece;
    if d > MAX_DEPTH as u64 {
        return Err(format!("piece {piece:?}: depth {d} is beyond {MAX_DEPTH}"));
    }
    if i >= 1u64 << d {
        return Err(format!("piece {piece:?}: index {i} is not below 2^{d}"));
    }
    let sh = MAX_DEPTH as u64 - d;
    Ok((i << sh, (i + 1) << sh))
}

/// The parameter interval of a piece.
pub fn params(piece: [u64; 2]) -> [f64; 2] {
    crate::kernel::policy::params(piece[0] as u32, piece[1])
}

struct Policy<'a> {
    lp: Loop<'a>,
    init: crate::kernel::policy::Init,
    cert: &'a PolicyCertificate,
}

impl<'a> sequence::Family<'a> for Policy<'a> {
    type Problem = PolicyProblem;
    type Claim = PolicyClaim;
    const AXES: Option<u32> = None;
    const POLICY: bool = true;

    fn tolerance(p: &PolicyProblem) -> f64 {
        p.problem.tolerance()
    }

    fn prepare(
        pp: &'a PolicyProblem,
        cert: &'a PolicyCertificate,
    ) -> Result<Policy<'a>, CheckOutcome> {
        let gate = cert.policy.as_ref().map(|p| p.gate.clone());
        if gate.as_deref() != Some(pp.net.rule().as_str()) {
            return Err(fail(
                "policy",
                format!(
                    "the certificate's gate rule is {gate:?}, but the policy's files give {:?}",
                    pp.net.rule()
                ),
            ));
        }
        let lp = Loop::new(&pp.problem, &pp.net).map_err(|e| fail("policy", e))?;
        let init = crate::kernel::policy::Init::of(&pp.problem).map_err(|e| fail("policy", e))?;
        if cert.claims.len() != 1 {
            return Err(fail(
                "claims",
                format!(
                    "a policy certificate has one pieces-proven claim, not {}",
                    cert.claims.len()
                ),
            ));
        }
        Ok(Policy { lp, init, cert })
    }

    fn check_claim(&self, c: &PolicyClaim) -> Result<(), String> {
        let PolicyClaim::PiecesProven {
            steps,
            pieces,
            goal_boxes,
            fraction,
            ..
        } = c;
        if *steps != self.lp.steps() {
            return Err(format!(
                "{steps} steps, but the spec's horizon is {} steps of its simulator",
                self.lp.steps()
            ));
        }
        if pieces.len() != goal_boxes.len() || pieces.len() > MAX_PIECES {
            return Err(format!(
                "{} pieces and {} goal boxes (one each, at most {MAX_PIECES})",
                pieces.len(),
                goal_boxes.len()
            ));
        }
        let covered = cover(pieces)?;
        let f = covered as f64 / (1u64 << MAX_DEPTH) as f64;
        if *fraction != f {
            return Err(format!("the pieces cover {f} of X_init, not {fraction}"));
        }
        for (i, b) in goal_boxes.iter().enumerate() {
            if !b.iter().all(|x| x.is_finite()) || b[0] > b[2] || b[1] > b[3] {
                return Err(format!("goal box {i} is not a box: {b:?}"));
            }
            if !self.lp.goal_box_admissible(&arr_rect(b)) {
                return Err(format!(
                    "goal box {i} {b:?} does not lie in X_goal (point mass) or meet it (vehicle)"
                ));
            }
        }
        let bad = pieces
            .par_iter()
            .zip(goal_boxes)
            .enumerate()
            .find_map_first(|(i, (pc, gb))| {
                match self.lp.bound_starts(&self.init.starts(pc[0] as u32, pc[1])) {
                    Err(g) => Some(format!("piece {i} {pc:?} is not proven: {}", g.words())),
                    Ok(pr) if !arr_rect(gb).contains_box(&pr.goal_box) => Some(format!(
                        "piece {i} {pc:?}: its last positions {:?} leave its goal box {gb:?}",
                        super::rect_arr(&pr.goal_box)
                    )),
                    Ok(_) => None,
                }
            });
        bad.map_or(Ok(()), Err)
    }

    fn verdict(&self, cert: &PolicyCertificate) -> CheckOutcome {
        let n = cert.claims.len();
        let Some(v) = PolicyVerdict::parse(&cert.verdict) else {
            return fail(
                "verdict",
                format!(
                    "a policy certificate's verdict is proved or partial, not {:?}",
                    cert.verdict
                ),
            );
        };
        if cert.reason.is_some() || cert.required_modes.is_some() {
            return fail(
                "verdict",
                "a policy certificate has no reason and no required_modes",
            );
        }
        let PolicyClaim::PiecesProven { pieces, .. } = &self.cert.claims[0];
        // the claim was checked, so its pieces are disjoint and in range
        let whole = cover(pieces).is_ok_and(|c| c == 1u64 << MAX_DEPTH);
        match (v, whole) {
            (PolicyVerdict::Proved, false) => {
                fail("verdict", "proved, but the pieces do not cover X_init")
            }
            (PolicyVerdict::Partial, true) => {
                fail("verdict", "partial, but the pieces cover X_init")
            }
            _ => CheckOutcome::Valid { claims: n },
        }
    }
}

/// The pieces' total at the deepest depth; `Err` when two overlap.
pub fn cover(pieces: &[[u64; 2]]) -> Result<u64, String> {
    let mut spans = pieces
        .iter()
        .map(|&p| span(p).map(|s| (s, p)))
        .collect::<Result<Vec<_>, _>>()?;
    spans.sort_by_key(|s| s.0);
    let mut total = 0;
    for w in spans.windows(2) {
        if w[1].0.0 < w[0].0.1 {
            return Err(format!("pieces {:?} and {:?} overlap", w[0].1, w[1].1));
        }
    }
    for s in &spans {
        total += s.0.1 - s.0.0;
    }
    Ok(total)
}

/// Checks a policy certificate against the spec and the policy read.
pub fn check_policy(pp: &PolicyProblem, cert: &PolicyCertificate) -> CheckOutcome {
    let _fpu = crate::fpu::Flush::here(false);
    sequence::check_envelope::<Policy>(pp, cert)
}
