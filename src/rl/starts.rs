//! Where training episodes start: the spec's X_init, uniformly, or a stated
//! mixture that sends a share of the episodes to the neighbourhoods of given
//! starts (the failing starts and mode switches a repair round trains on).

use crate::geometry::{Pt, Shape, dist};
use crate::sim::{chain, point_along, sample_shape};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// At most this many neighbourhoods in one mixture.
pub const MAX_FOCUS: usize = 1024;

/// A start distribution that mixes X_init with neighbourhoods of `focus`:
/// with probability `share` an episode starts near one of the focus
/// points (each equally likely), otherwise where training puts it
/// ([`sample_shape`]: by arc length on a curve, by area on a region, a
/// part chosen uniformly on a union of curves).
///
/// "Near" is within the part of X_init nearest the focus point (X_init
/// itself unless it is a union): on a curve, uniform by arc length on the
/// stretch within arc distance `radius` of the focus point's nearest
/// point; on a region, uniform on the disc of radius `radius` about it,
/// intersected with the region.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartMix {
    pub share: f64,
    pub radius: f64,
    pub focus: Vec<Pt>,
}

impl StartMix {
    /// Checks the mixture against X_init: a share in [0, 1], a finite
    /// positive radius, 1 to [`MAX_FOCUS`] finite focus points, each on
    /// X_init (within `1e-6` of its extent).
    pub fn check(&self, init: &Shape) -> Result<(), String> {
        if !(0.0..=1.0).contains(&self.share) {
            return Err(format!(
                "the share of starts near the focus must lie in [0, 1], got {}",
                self.share
            ));
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(format!(
                "the neighbourhood radius must be finite and positive, got {}",
                self.radius
            ));
        }
        if self.focus.is_empty() || self.focus.len() > MAX_FOCUS {
            return Err(format!(
                "a start mixture needs 1 to {MAX_FOCUS} focus starts, got {}",
                self.focus.len()
            ));
        }
        let bb = init.bbox();
        let scale = (bb.hi[0] - bb.lo[0]).max(bb.hi[1] - bb.lo[1]).max(1.0);
        for f in &self.focus {
            if !(f[0].is_finite() && f[1].is_finite()) {
                return Err(format!("focus start {f:?} is not finite"));
            }
            let d = init.signed_dist_point(*f);
            if d > 1e-6 * scale {
                return Err(format!(
                    "focus start ({}, {}) lies {d:.3e} outside X_init",
                    f[0], f[1]
                ));
            }
        }
        Ok(())
    }

    /// One start, and whether it was drawn near a focus point.
    pub fn draw<R: Rng>(&self, init: &Shape, rng: &mut R) -> (Pt, bool) {
        if rng.random::<f64>() >= self.share {
            return (sample_shape(init, rng), false);
        }
        let f = self.focus[rng.random_range(0..self.focus.len())];
        (near(init, f, self.radius, rng), true)
    }
}

/// A start drawn from the neighbourhood of `f` ([`StartMix`]'s "near").
fn near<R: Rng>(init: &Shape, f: Pt, r: f64, rng: &mut R) -> Pt {
    if let Shape::Union(parts) = init
        && let Some(part) = parts
            .iter()
            .min_by(|a, b| a.signed_dist_point(f).total_cmp(&b.signed_dist_point(f)))
    {
        return near(part, f, r, rng);
    }
    if let Some((pts, closed)) = chain(init) {
        let total: f64 = pts.windows(2).map(|w| dist(w[0], w[1])).sum();
        if total <= 0.0 {
            return pts[0];
        }
        let (u, _) = arc_of(&pts, f);
        let v = if closed {
            (u + r * (2.0 * rng.random::<f64>() - 1.0)).rem_euclid(total)
        } else {
            let (lo, hi) = ((u - r).max(0.0), (u + r).min(total));
            lo + rng.random::<f64>() * (hi - lo)
        };
        return point_along(&pts, v / total);
    }
    // a region: rejection from the disc about f (f lies in it, so draws
    // land inside unless the region is thin about f; then f itself)
    for _ in 0..10_000 {
        let (rho, phi) = (
            r * rng.random::<f64>().sqrt(),
            std::f64::consts::TAU * rng.random::<f64>(),
        );
        let q = [f[0] + rho * phi.cos(), f[1] + rho * phi.sin()];
        if init.signed_dist_point(q) <= 0.0 {
            return q;
        }
    }
    f
}

/// The arc length along `pts` of the point nearest `q`, and its distance.
pub fn arc_of(pts: &[Pt], q: Pt) -> (f64, f64) {
    let (mut best, mut at, mut acc) = (f64::INFINITY, 0.0, 0.0);
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let l = dist(a, b);
        let t = if l > 0.0 {
            (((q[0] - a[0]) * (b[0] - a[0]) + (q[1] - a[1]) * (b[1] - a[1])) / (l * l))
                .clamp(0.0, 1.0)
        } else {
            0.0
        };
        let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
        let d = dist(p, q);
        if d < best {
            (best, at) = (d, acc + t * l);
        }
        acc += l;
    }
    (at, best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_mixture_sends_its_share_near_the_focus_and_the_rest_over_x_init() {
        // X_init: x = 0, y in [-2, 2]; one focus inside, one at the end
        let init = Shape::Segment([0.0, -2.0], [0.0, 2.0]);
        let mix = StartMix {
            share: 0.25,
            radius: 0.1,
            focus: vec![[0.0, 0.5], [0.0, 2.0]],
        };
        mix.check(&init).expect("a valid mixture");
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 40_000;
        let (mut near_n, mut per_focus, mut rest_low) = (0usize, [0usize; 2], 0usize);
        let mut offsets = Vec::new();
        for _ in 0..n {
            let (q, near) = mix.draw(&init, &mut rng);
            assert_eq!(q[0], 0.0);
            assert!((-2.0..=2.0).contains(&q[1]), "{q:?} is on X_init");
            if near {
                near_n += 1;
                let j = usize::from((q[1] - 0.5).abs() > 0.1 + 1e-12);
                if j == 0 {
                    offsets.push(q[1] - 0.5);
                } else {
                    // the end's neighbourhood is clamped to the segment
                    assert!((1.9..=2.0).contains(&q[1]), "{q:?}");
                }
                per_focus[j] += 1;
            } else if q[1] < 0.0 {
                rest_low += 1;
            }
        }
        // binomial: 4 sigma of n * 0.25 is 4 * sqrt(n * 0.25 * 0.75) = 346
        let sigma4 = 4.0 * (n as f64 * 0.25 * 0.75).sqrt();
        assert!((near_n as f64 - 0.25 * n as f64).abs() < sigma4, "{near_n}");
        // the focus points are equally likely
        let half = near_n as f64 / 2.0;
        assert!((per_focus[0] as f64 - half).abs() < 4.0 * (half / 2.0).sqrt());
        // uniform on [-r, r] about the inner focus: mean 0, variance r^2 / 3
        let m = offsets.iter().sum::<f64>() / offsets.len() as f64;
        let v = offsets.iter().map(|o| (o - m).powi(2)).sum::<f64>() / offsets.len() as f64;
        assert!(m.abs() < 0.005, "{m}");
        assert!((v - 0.01 / 3.0).abs() < 3e-4, "{v}");
        // the rest is uniform on X_init: half of it below y = 0
        let rest = (n - near_n) as f64;
        assert!((rest_low as f64 - rest / 2.0).abs() < 4.0 * (rest / 4.0).sqrt());
    }

    #[test]
    fn a_region_draws_within_the_disc_and_inside_x_init() {
        let init = Shape::rect([0.5, 0.5], [1.0, 1.0], 0.0);
        let mix = StartMix {
            share: 1.0,
            radius: 0.2,
            focus: vec![[0.0, 0.0]],
        };
        mix.check(&init).expect("valid");
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..2_000 {
            let (q, near) = mix.draw(&init, &mut rng);
            assert!(near);
            assert!(q[0] >= 0.0 && q[1] >= 0.0 && q[0].hypot(q[1]) <= 0.2 + 1e-12);
        }
    }

    #[test]
    fn a_union_draws_near_the_focus_on_the_part_it_lies_on() {
        // a segment and a box: a focus on the segment is spread along it
        let init = Shape::Union(vec![
            Shape::Segment([0.0, -2.0], [0.0, 2.0]),
            Shape::rect([5.0, 0.0], [1.0, 1.0], 0.0),
        ]);
        let mix = StartMix {
            share: 1.0,
            radius: 0.1,
            focus: vec![[0.0, 1.0]],
        };
        mix.check(&init).expect("valid");
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let ys: Vec<f64> = (0..500)
            .map(|_| mix.draw(&init, &mut rng).0)
            .map(|q| {
                assert_eq!(q[0], 0.0, "{q:?} is on the segment");
                q[1]
            })
            .collect();
        assert!(ys.iter().all(|y| (y - 1.0).abs() <= 0.1 + 1e-12));
        let distinct: std::collections::BTreeSet<u64> = ys.iter().map(|y| y.to_bits()).collect();
        assert!(
            distinct.len() > 400,
            "spread, not the focus itself: {}",
            distinct.len()
        );
    }

    #[test]
    fn a_mixture_that_does_not_fit_x_init_is_refused_with_the_reason() {
        let init = Shape::Segment([0.0, -2.0], [0.0, 2.0]);
        let ok = StartMix {
            share: 0.5,
            radius: 0.1,
            focus: vec![[0.0, 0.0]],
        };
        let cases = [
            (
                StartMix {
                    share: 1.5,
                    ..ok.clone()
                },
                "share",
            ),
            (
                StartMix {
                    share: f64::NAN,
                    ..ok.clone()
                },
                "share",
            ),
            (
                StartMix {
                    radius: 0.0,
                    ..ok.clone()
                },
                "radius",
            ),
            (
                StartMix {
                    radius: f64::INFINITY,
                    ..ok.clone()
                },
                "radius",
            ),
            (
                StartMix {
                    focus: vec![],
                    ..ok.clone()
                },
                "focus starts",
            ),
            (
                StartMix {
                    focus: vec![[0.5, 0.0]],
                    ..ok.clone()
                },
                "outside X_init",
            ),
            (
                StartMix {
                    focus: vec![[f64::NAN, 0.0]],
                    ..ok.clone()
                },
                "not finite",
            ),
            (
                StartMix {
                    focus: vec![[0.0, 0.0]; MAX_FOCUS + 1],
                    ..ok.clone()
                },
                "focus starts",
            ),
        ];
        for (m, why) in cases {
            let e = m.check(&init).expect_err("refused");
            assert!(e.contains(why), "{e}");
        }
    }
}
