//! Walls and the side a trajectory passes them on.

use super::model::{crossing, pt, simulate};
use crate::geometry::Pt;
use crate::spec::Dynamics;

/// A wall {p} x [lo, hi] at step `step`: a segment certainly in X_viol at
/// the progress trajectories from the certificate's p0 reach at that step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    pub step: usize,
    pub p: f64,
    pub lo: f64,
    pub hi: f64,
}

impl Wall {
    /// The wall's ends, in the plane.
    pub fn ends(&self, d: &Dynamics) -> (Pt, Pt) {
        (pt(d, self.p, self.lo), pt(d, self.p, self.hi))
    }
    /// Its midpoint, where spines start and end.
    pub fn mid(&self, d: &Dynamics) -> Pt {
        pt(d, self.p, 0.5 * (self.lo + self.hi))
    }
}

/// Does the trajectory pass every wall of each chain on the claimed side
/// (at its crossing time, exactly from the zero-order-hold motion)? A wall
/// it does not reach within the horizon fails: its side is unknown.
pub fn sides_hold(
    d: &Dynamics,
    p0: f64,
    c0: f64,
    accel: &[f64],
    walls: &[Wall],
    chains: &[Vec<usize>],
    sides: &[bool],
) -> Result<(), String> {
    let (c, v) = simulate(d, c0, accel);
    for (chain, above) in chains.iter().zip(sides) {
        for &wi in chain {
            let w = walls.get(wi).ok_or("a chain names a missing wall")?;
            let Some((k, tau)) = crossing(d, p0, w) else {
                return Err(format!(
                    "the trajectory does not pass wall {wi} within the horizon"
                ));
            };
            let a = accel.get(k).copied().unwrap_or(0.0);
            let ck = if tau == 0.0 {
                c[k]
            } else {
                c[k] + v[k] * tau + 0.5 * a * tau * tau
            };
            if (*above && ck <= w.hi) || (!*above && ck >= w.lo) {
                return Err(format!(
                    "the trajectory is not on the claimed side of wall {wi}"
                ));
            }
        }
    }
    Ok(())
}
