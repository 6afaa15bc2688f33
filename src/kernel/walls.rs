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

/// The order in which a prefix claim names the chains: by the step of each
/// chain's first wall, ties by chain index. Computed, never stored, by the
/// producer and by `check` alike.
pub fn chain_order(walls: &[Wall], chains: &[Vec<usize>]) -> Vec<usize> {
    let first = |j: usize| {
        chains[j]
            .first()
            .and_then(|&w| walls.get(w))
            .map_or(usize::MAX, |w| w.step)
    };
    let mut order: Vec<usize> = (0..chains.len()).collect();
    order.sort_by_key(|&j| (first(j), j));
    order
}

/// The chains of a prefix of length `k` in [`chain_order`]: the first `k`.
pub fn prefix_chains(walls: &[Wall], chains: &[Vec<usize>], k: usize) -> Vec<Vec<usize>> {
    chain_order(walls, chains)
        .into_iter()
        .take(k)
        .map(|j| chains[j].clone())
        .collect()
}

/// Do the prefixes (sides of the chains in [`chain_order`], each at most
/// `m` long) cover all 2^m side vectors: does every vector extend one of
/// them? A tree walk, linear in the prefixes' total length: a node is
/// covered when a prefix ends there, or both its children are.
pub fn prefixes_cover(m: usize, prefixes: &[&[bool]]) -> bool {
    if prefixes.iter().any(|s| s.len() > m) {
        return false;
    }
    let mut stack: Vec<(usize, Vec<&[bool]>)> = vec![(0, prefixes.to_vec())];
    while let Some((depth, group)) = stack.pop() {
        if group.iter().any(|s| s.len() == depth) {
            continue;
        }
        if depth == m || group.is_empty() {
            return false;
        }
        let (up, down): (Vec<&[bool]>, Vec<&[bool]>) = group.into_iter().partition(|s| s[depth]);
        stack.push((depth + 1, up));
        stack.push((depth + 1, down));
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes_cover_exactly_the_vectors_that_extend_them() {
        let (t, f) = (true, false);
        // the empty prefix covers everything, even m = 0
        assert!(prefixes_cover(0, &[&[]]));
        assert!(prefixes_cover(3, &[&[]]));
        assert!(!prefixes_cover(0, &[]));
        // [t] and [f, *]: covered; [t] and [f, t] leave [f, f, *]
        assert!(prefixes_cover(3, &[&[t], &[f, t], &[f, f]]));
        assert!(!prefixes_cover(3, &[&[t], &[f, t]]));
        // full vectors: all 4 of m = 2, or 3 of them
        assert!(prefixes_cover(2, &[&[f, f], &[f, t], &[t, f], &[t, t]]));
        assert!(!prefixes_cover(2, &[&[f, f], &[t, f], &[t, t]]));
        // a prefix longer than m is no cover
        assert!(!prefixes_cover(1, &[&[t, t], &[f]]));
        // against brute force on every set of prefixes of length <= 2, m = 2
        let all: Vec<Vec<bool>> = vec![
            vec![],
            vec![f],
            vec![t],
            vec![f, f],
            vec![f, t],
            vec![t, f],
            vec![t, t],
        ];
        for mask in 0u32..1 << all.len() {
            let set: Vec<&[bool]> = (0..all.len())
                .filter(|i| mask >> i & 1 == 1)
                .map(|i| all[i].as_slice())
                .collect();
            let brute = (0..4u32).all(|v| {
                let vec = [v & 1 == 1, v & 2 == 2];
                set.iter().any(|s| vec.starts_with(s))
            });
            assert_eq!(prefixes_cover(2, &set), brute, "{set:?}");
        }
    }

    #[test]
    fn chains_are_ordered_by_first_step_then_index() {
        let w = |step| Wall {
            step,
            p: step as f64,
            lo: 0.0,
            hi: 1.0,
        };
        let walls = [w(5), w(2), w(2), w(9)];
        let chains = vec![vec![0], vec![2], vec![1, 3], vec![]];
        assert_eq!(chain_order(&walls, &chains), vec![1, 2, 0, 3]);
        assert_eq!(prefix_chains(&walls, &chains, 2), vec![vec![2], vec![1, 3]]);
    }
}
