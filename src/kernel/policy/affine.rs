//! Affine forms in a few noise symbols with an interval remainder: a value
//! `c + sum g_k e_k + [-r, r]` for every `e` in [-1, 1]^NS. `e_0` is the
//! start's position in its piece of X_init; the others are renewed every
//! step for the state's remainders ([`Af::symbolize`]), so that within a
//! step the network sees which inputs err together (without them, each
//! layer would widen the remainders by its absolute row sums). Every operation returns a form that contains the
//! exact result for every `e` and every value of the remainders, and also
//! covers the rounding of its own f64 arithmetic: each computed
//! coefficient's error (at most `gamma_n` times the sum of the magnitudes
//! that entered it) goes into the remainder, which is itself rounded up.
//! This code must run with flush-to-zero off (the prover and `check` turn
//! it off around it): under DAZ, the smallest terms below would read as 0.

/// Unit roundoff of f64.
pub const U64: f64 = f64::EPSILON / 2.0;
/// Unit roundoff of f32.
pub const U32: f64 = (f32::EPSILON / 2.0) as f64;
/// An absolute term for f64 underflow (gradual; flush-to-zero is off).
pub const TINY64: f64 = 1e-300;

/// `gamma_n = n u / (1 - n u)` for `n` roundings with unit roundoff `u`,
/// rounded up.
pub fn gamma(n: usize, u: f64) -> f64 {
    let nu = n as f64 * u;
    up(nu / (1.0 - nu))
}

/// A nonnegative quantity computed with a few roundings, rounded up: the
/// relative slack covers up to 8 roundings of a sum of nonnegative terms.
#[inline]
pub fn up(x: f64) -> f64 {
    x * (1.0 + 16.0 * U64) + TINY64
}

/// The largest f64 at or below `x` minus a margin: a lower bound of the
/// real value `x` was computed to be (one rounding).
#[inline]
pub fn down(x: f64) -> f64 {
    x - (x.abs() * 4.0 * U64 + TINY64)
}

/// Noise symbols: the start's, and one per state number renewed each step
/// (the vehicle's six; the point mass uses four and leaves two at 0, which
/// adds nothing to any sum).
pub const NS: usize = 7;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Af {
    pub c: f64,
    pub g: [f64; NS],
    pub r: f64,
}

impl Af {
    /// A constant known exactly.
    pub fn exact(c: f64) -> Af {
        Af {
            c,
            g: [0.0; NS],
            r: 0.0,
        }
    }

    /// `c + g e_0 + [-r, r]`.
    pub fn on_start(c: f64, g: f64, r: f64) -> Af {
        let mut gs = [0.0; NS];
        gs[0] = g;
        Af { c, g: gs, r }
    }

    /// Any value in `[lo, hi]`.
    pub fn interval(lo: f64, hi: f64) -> Af {
        let c = 0.5 * lo + 0.5 * hi;
        Af {
            c,
            g: [0.0; NS],
            r: up((hi - c).max(c - lo)),
        }
    }

    /// `sum |g_k|`.
    pub fn gsum(&self) -> f64 {
        self.g.iter().map(|x| x.abs()).sum()
    }

    /// The radius about `c`: `sum |g| + r`, rounded up.
    pub fn rad(&self) -> f64 {
        up(self.gsum() + self.r)
    }

    /// Folds the renewable symbols (all but `e_0`) into the remainder.
    pub fn fold(&mut self) {
        let extra: f64 = self.g[1..].iter().map(|x| x.abs()).sum();
        self.r = up(self.r + extra);
        self.g[1..].fill(0.0);
    }

    /// The remainder as its own symbol `slot` (1..NS), which must be free:
    /// the deviation in `[-r, r]` is `r e_slot` for some `e_slot`.
    pub fn symbolize(&mut self, slot: usize) {
        debug_assert!((1..NS).contains(&slot) && self.g[slot] == 0.0);
        self.g[slot] = self.r;
        self.r = 0.0;
    }

    /// A lower and an upper bound of the form's values.
    pub fn range(&self) -> (f64, f64) {
        let rad = self.rad();
        (down(self.c - rad), -down(-(self.c + rad)))
    }

    /// An upper bound of `|value|`.
    pub fn mag(&self) -> f64 {
        up(self.c.abs() + self.rad())
    }

    pub fn is_finite(&self) -> bool {
        self.c.is_finite() && self.g.iter().all(|x| x.is_finite()) && self.r.is_finite()
    }

    /// The form with `extra` more remainder.
    pub fn widen(self, extra: f64) -> Af {
        Af {
            r: up(self.r + extra),
            ..self
        }
    }

    /// The value at `e_0 = e` and the other symbols 0, without the
    /// remainder.
    pub fn at(&self, e: f64) -> f64 {
        self.c + self.g[0] * e
    }
}

/// `b + sum k_i a_i` for exact coefficients `k_i` and constant `b`.
pub fn lin(terms: &[(f64, Af)], b: f64) -> Af {
    let mut c = b;
    let mut g = [0.0; NS];
    let mut r = 0.0;
    let mut mag = b.abs();
    for &(k, a) in terms {
        c += k * a.c;
        for (gi, ai) in g.iter_mut().zip(&a.g) {
            *gi += k * ai;
        }
        r += k.abs() * a.r;
        mag += k.abs() * (a.c.abs() + a.gsum());
    }
    // 2n + 1 roundings per coefficient (a product and a sum per term); the
    // sums of nonnegative terms r and mag are within gamma of exact too
    let gm = gamma(2 * terms.len() + 1, U64);
    let err = gm * mag * (1.0 + gm);
    Af {
        c,
        g,
        r: up(up(r * (1.0 + gm)) + err),
    }
}

/// `f(a)` by the mean value theorem: `fc` encloses `f(a.c)` and `[dlo, dhi]`
/// encloses `f'` on the whole range of `a`. Then `f(x) - f(c)` is `f'(xi)
/// (x - c)`, which is `lambda (x - c)` for the midpoint slope plus at most
/// `(dhi - dlo) / 2 |x - c|`.
pub fn mean_value(a: &Af, fc: (f64, f64), d: (f64, f64)) -> Af {
    let (fl, fh) = fc;
    let (dlo, dhi) = d;
    let c = 0.5 * fl + 0.5 * fh;
    let lambda = 0.5 * dlo + 0.5 * dhi;
    let g = a.g.map(|x| lambda * x);
    let gs: f64 = g.iter().map(|x| x.abs()).sum();
    // |lambda - f'| <= half + the rounding of lambda
    let half = up(up(0.5 * (dhi - dlo)) + lambda.abs() * 4.0 * U64);
    let fc_rad = up((fh - c).max(c - fl));
    let r = up(lambda.abs() * a.r + half * a.rad() + fc_rad + gs * 2.0 * U64 + c.abs() * 2.0 * U64);
    Af { c, g, r }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples `e` and the remainder's corners and checks the form holds
    /// the exact (here: f64 of a smooth function, well inside the slack)
    /// value.
    fn holds(a: &Af, f: impl Fn(f64) -> f64, out: &Af) {
        for i in 0..=200 {
            let e = -1.0 + i as f64 / 100.0;
            for d in [-a.r, 0.0, a.r] {
                let x = a.c + a.g[0] * e + d;
                let y = f(x);
                let (lo, hi) = out.range();
                // the output's own e is the same e: check the correlated value
                let dev = (y - out.at(e)).abs();
                assert!(
                    dev <= out.r,
                    "x {x}: f {y} vs {} +- {} ({dev})",
                    out.at(e),
                    out.r
                );
                assert!(lo <= y && y <= hi);
            }
        }
    }

    #[test]
    fn lin_and_mean_value_contain_the_exact_values() {
        let a = Af::on_start(0.3, 0.2, 0.01);
        let b = Af::on_start(-1.0, 0.05, 0.0);
        let s = lin(&[(2.0, a), (-0.5, b)], 0.25);
        // 2a - b/2 + 1/4 at e: 0.6 + 0.4e + 0.5 - 0.025e + 0.25, remainder 0.02
        assert!((s.c - 1.35).abs() < 1e-15 && (s.g[0] - 0.375).abs() < 1e-15);
        assert!(s.r >= 0.02 && s.r < 0.02 + 1e-14);
        // tanh: f' = 1 - tanh^2 is at most 1 at 0 and least at the far end
        let (lo, hi) = a.range();
        let d = (1.0 - lo.tanh().powi(2).max(hi.tanh().powi(2)), 1.0);
        let t = a.c.tanh();
        let out = mean_value(&a, (t - 1e-15, t + 1e-15), (d.0 - 1e-15, d.1));
        holds(&a, f64::tanh, &out);
        // the remainder shrinks quadratically with the width
        let narrow = Af::on_start(0.3, 0.002, 0.0);
        let (lo, hi) = narrow.range();
        let d = (
            1.0 - lo.tanh().powi(2).max(hi.tanh().powi(2)),
            1.0 - lo.tanh().powi(2).min(hi.tanh().powi(2)),
        );
        let out2 = mean_value(&narrow, (t - 1e-15, t + 1e-15), (d.0 - 1e-15, d.1 + 1e-15));
        holds(&narrow, f64::tanh, &out2);
        assert!(out2.r < 1e-5, "{}", out2.r);
        assert!(out.r > 50.0 * out2.r);
    }

    #[test]
    fn gamma_and_ranges_are_outward() {
        assert!(gamma(10, U64) > 10.0 * U64);
        let a = Af::interval(1.0, 3.0);
        let (lo, hi) = a.range();
        assert!(lo < 1.0 && lo > 1.0 - 1e-12 && hi > 3.0 && hi < 3.0 + 1e-12);
        assert!(a.mag() >= 3.0);
        assert!(Af::exact(2.0).range().0 < 2.0);
    }
}
