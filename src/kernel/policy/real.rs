//! One model, two arithmetics. The vehicle's step, observation and
//! constraint ([`super::vehicle`]) are written once, generic over [`Real`]:
//! the simulator runs them in `f64`, and the bound runs the very same
//! expression trees in [`Af`], where every operation returns a form that
//! holds the `f64` result of that operation for every pair of `f64`
//! operands the forms hold. By induction over the expression, the form the
//! bound ends with holds what the simulator computes, operation by
//! operation, in the simulator's own order: the bound and `act` cannot
//! disagree on the model, and no rounding argument is made about a whole
//! formula.
//!
//! The `f64` rounding of an operation is at most `u |x| + 2^-1075` for an
//! exact result `x` (round to nearest, gradual underflow); libm's `sin`,
//! `cos` are taken within 8 ulp of exact (`LIBM_ULPS`), and `sqrt` is
//! correctly rounded (IEEE 754).

use super::affine::{self, Af, TINY64, U64, gamma, up};
use std::f64::consts::{PI, TAU};
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Relative error of libm's sin and cos, stated with a margin: 8 ulp, an
/// ulp being at most `2 u |x|`.
const LIBM_REL: f64 = 16.0 * U64;

/// The arithmetic the vehicle model is written in.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// A constant (exact in both arithmetics).
    fn c(x: f64) -> Self;
    /// libm's `sin_cos`.
    fn sin_cos(self) -> (Self, Self);
    fn sqrt(self) -> Self;
    /// `f64::min` (one of the two, unrounded).
    fn min(self, o: Self) -> Self;
    /// `self.max(0.0)`.
    fn max0(self) -> Self;
    /// The angle wrapped into `[-pi, pi)` (`wrap_f64`).
    fn wrap_pi(self) -> Self;
}

/// The simulator's wrap: `(a + pi) mod 2 pi - pi`, `a` itself when that is
/// not finite.
pub fn wrap_f64(a: f64) -> f64 {
    let r = (a + PI).rem_euclid(TAU) - PI;
    if r.is_finite() { r } else { a }
}

impl Real for f64 {
    #[inline]
    fn c(x: f64) -> f64 {
        x
    }
    #[inline]
    fn sin_cos(self) -> (f64, f64) {
        f64::sin_cos(self)
    }
    #[inline]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline]
    fn min(self, o: f64) -> f64 {
        f64::min(self, o)
    }
    #[inline]
    fn max0(self) -> f64 {
        self.max(0.0)
    }
    #[inline]
    fn wrap_pi(self) -> f64 {
        wrap_f64(self)
    }
}

/// A form holding `fl(v)` for every value `v` the form holds.
#[inline]
fn rounded<const N: usize>(x: Af<N>) -> Af<N> {
    x.widen(U64 * x.mag() + TINY64)
}

/// Any value, for an operation whose operands leave the bound's domain:
/// the enclosure stops being finite and the bound gives up.
fn unbounded<const N: usize>() -> Af<N> {
    Af {
        c: 0.0,
        g: [0.0; N],
        r: f64::INFINITY,
    }
}

/// The exact product of every pair of values the forms hold.
fn mul_exact<const N: usize>(a: &Af<N>, b: &Af<N>) -> Af<N> {
    let c = a.c * b.c;
    let mut g = [0.0; N];
    let mut terms = (a.c * b.c).abs();
    for (k, gk) in g.iter_mut().enumerate() {
        *gk = a.c * b.g[k] + b.c * a.g[k];
        terms += (a.c * b.g[k]).abs() + (b.c * a.g[k]).abs();
    }
    // (sum ga e + da)(sum gb e + db): at most rad(a) rad(b); the centres
    // times the other's remainder; each coefficient's own roundings (at
    // most 3) relative to the magnitudes that entered it
    let cross = up(a.rad() * b.rad());
    let lin = up(a.c.abs() * b.r + b.c.abs() * a.r);
    let err = up(gamma(3, U64) * up(terms));
    Af {
        c,
        g,
        r: up(up(cross + lin) + err),
    }
}

/// The exact `1 / x` for every `x` the form holds (none of them 0).
fn recip_exact<const N: usize>(b: &Af<N>) -> Af<N> {
    let (lo, hi) = b.range();
    if !(lo > 0.0 || hi < 0.0) || !b.is_finite() {
        return unbounded();
    }
    let (m, big) = (lo.abs().min(hi.abs()), lo.abs().max(hi.abs()));
    // (1/x)' = -1/x^2 lies in [-1/m^2, -1/big^2]
    let dlo = -(1.0 / (m * m)) * (1.0 + 8.0 * U64);
    let dhi = -(1.0 / (big * big)) * (1.0 - 8.0 * U64);
    let q = 1.0 / b.c;
    let e = 2.0 * U64 * q.abs() + TINY64;
    affine::mean_value(b, (q - e, q + e), (dlo, dhi))
}

/// Lowest and highest exact `cos` on `[lo, hi]`, outward.
fn cos_range(lo: f64, hi: f64) -> (f64, f64) {
    extremes(lo, hi, 0.0, f64::cos)
}

/// Lowest and highest exact `sin` on `[lo, hi]`, outward.
fn sin_range(lo: f64, hi: f64) -> (f64, f64) {
    extremes(lo, hi, 0.5, f64::sin)
}

/// The range of a sinusoid `f` whose extremes lie at `(k + shift) pi`
/// (`+1` at even `k`, `-1` at odd): the end values, within libm's error,
/// and every extreme within 1e-9 of the interval (more than the rounding of
/// `(k + shift) pi` for `|k| < 1e6`).
fn extremes(lo: f64, hi: f64, shift: f64, f: fn(f64) -> f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) || hi - lo >= 3.0 || lo.abs().max(hi.abs()) > 1e5 {
        return (-1.0, 1.0);
    }
    let slack = |y: f64| LIBM_REL * y.abs() + TINY64;
    let (fl, fh) = (f(lo), f(hi));
    let mut mn = (fl - slack(fl)).min(fh - slack(fh));
    let mut mx = (fl + slack(fl)).max(fh + slack(fh));
    let k0 = (lo / PI).floor() as i64 - 2;
    let k1 = (hi / PI).ceil() as i64 + 2;
    for k in k0..=k1 {
        let x = (k as f64 + shift) * PI;
        if x >= lo - 1e-9 && x <= hi + 1e-9 {
            if k.rem_euclid(2) == 0 {
                mx = 1.0;
            } else {
                mn = -1.0;
            }
        }
    }
    (mn.max(-1.0), mx.min(1.0))
}

impl<const N: usize> Add for Af<N> {
    type Output = Af<N>;
    fn add(self, o: Af<N>) -> Af<N> {
        rounded(affine::lin(&[(1.0, self), (1.0, o)], 0.0))
    }
}

impl<const N: usize> Sub for Af<N> {
    type Output = Af<N>;
    fn sub(self, o: Af<N>) -> Af<N> {
        rounded(affine::lin(&[(1.0, self), (-1.0, o)], 0.0))
    }
}

impl<const N: usize> Neg for Af<N> {
    type Output = Af<N>;
    /// Exact.
    fn neg(self) -> Af<N> {
        Af {
            c: -self.c,
            g: self.g.map(|x| -x),
            r: self.r,
        }
    }
}

impl<const N: usize> Mul for Af<N> {
    type Output = Af<N>;
    fn mul(self, o: Af<N>) -> Af<N> {
        rounded(mul_exact(&self, &o))
    }
}

impl<const N: usize> Div for Af<N> {
    type Output = Af<N>;
    fn div(self, o: Af<N>) -> Af<N> {
        rounded(mul_exact(&self, &recip_exact(&o)))
    }
}

impl<const N: usize> Real for Af<N> {
    fn c(x: f64) -> Af<N> {
        Af::exact(x)
    }

    fn sin_cos(self) -> (Af<N>, Af<N>) {
        let (lo, hi) = self.range();
        let (s, c) = self.c.sin_cos();
        let fc = |y: f64| {
            (
                y - (LIBM_REL * y.abs() + TINY64),
                y + (LIBM_REL * y.abs() + TINY64),
            )
        };
        let (cl, ch) = cos_range(lo, hi);
        let (sl, sh) = sin_range(lo, hi);
        if !(self.is_finite() && cl.is_finite() && sl.is_finite()) {
            return (unbounded(), unbounded());
        }
        // sin' = cos, cos' = -sin; then libm's error at the point itself
        let sin = affine::mean_value(&self, fc(s), (cl, ch));
        let cos = affine::mean_value(&self, fc(c), (-sh, -sl));
        let libm = |x: Af<N>| x.widen(LIBM_REL * x.mag() + TINY64);
        (libm(sin), libm(cos))
    }

    fn sqrt(self) -> Af<N> {
        let (lo, hi) = self.range();
        if lo.is_nan() || lo <= 0.0 || !self.is_finite() || self.c <= 0.0 {
            return unbounded();
        }
        // sqrt' = 1 / (2 sqrt x) on [lo, hi]
        let dlo = (0.5 / hi.sqrt()) * (1.0 - 8.0 * U64);
        let dhi = (0.5 / lo.sqrt()) * (1.0 + 8.0 * U64);
        let s = self.c.sqrt();
        let e = 2.0 * U64 * s + TINY64;
        rounded(affine::mean_value(&self, (s - e, s + e), (dlo, dhi)))
    }

    fn min(self, o: Af<N>) -> Af<N> {
        let (al, ah) = self.range();
        let (bl, bh) = o.range();
        if ah <= bl {
            self
        } else if bh <= al {
            o
        } else {
            Af::interval(al.min(bl), ah.min(bh))
        }
    }

    fn max0(self) -> Af<N> {
        let (lo, hi) = self.range();
        if lo >= 0.0 {
            self
        } else if hi <= 0.0 {
            Af::exact(0.0)
        } else {
            Af::interval(0.0, hi)
        }
    }

    fn wrap_pi(self) -> Af<N> {
        let (lo, hi) = self.range();
        let m = 1e-6;
        if lo > -PI + m && hi < PI - m {
            // a + pi lies in [0, 2 pi), where rem_euclid is the identity
            // (fmod is exact), so the simulator computes fl(fl(a + pi) - pi)
            (self + Af::exact(PI)) - Af::exact(PI)
        } else if self.is_finite() {
            // rem_euclid lies in [0, 2 pi] (the end by rounding)
            Af::interval(-PI - m, TAU - PI + m)
        } else {
            unbounded()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::policy::affine::NS_VEHICLE as NS;
    type Af = super::Af<NS>;

    /// Points of a form: the start symbol swept, the others at corners,
    /// the remainder at its ends.
    fn points(a: &Af) -> Vec<(f64, [f64; NS])> {
        let mut v = Vec::new();
        for i in 0..=40 {
            let e0 = -1.0 + i as f64 / 20.0;
            for corner in 0..4u32 {
                let mut e = [0.0; NS];
                e[0] = e0;
                for (k, ek) in e.iter_mut().enumerate().skip(1) {
                    *ek = if (corner >> (k % 2)) & 1 == 1 {
                        1.0
                    } else {
                        -1.0
                    };
                }
                for d in [-1.0, 0.0, 1.0] {
                    let x = a.c + (0..NS).map(|k| a.g[k] * e[k]).sum::<f64>() + d * a.r;
                    v.push((x, e));
                }
            }
        }
        v
    }

    /// Does `out` hold `y` at the symbols `e`?
    fn holds(out: &Af, e: &[f64; NS], y: f64) -> bool {
        let at = out.c + (0..NS).map(|k| out.g[k] * e[k]).sum::<f64>();
        (y - at).abs() <= out.r * (1.0 + 1e-12) + 1e-300
    }

    fn form(c: f64, g0: f64, g1: f64, r: f64) -> Af {
        let mut a = Af::on_start(c, g0, r);
        a.g[1] = g1;
        a
    }

    #[test]
    fn every_operation_holds_the_f64_result_at_every_point() {
        let a = form(2.7, 0.3, -0.1, 0.02);
        let b = form(-1.3, 0.05, 0.2, 0.01);
        let pa = points(&a);
        let pb = points(&b);
        let sum = a + b;
        let dif = a - b;
        let prod = a * b;
        let quot = a / b;
        let neg = -a;
        for ((x, e), (y, _)) in pa.iter().zip(&pb) {
            // the same symbols e for both: their correlated values
            assert!(holds(&sum, e, x + y), "{x} + {y}");
            assert!(holds(&dif, e, x - y), "{x} - {y}");
            assert!(holds(&prod, e, x * y), "{x} * {y}");
            assert!(holds(&quot, e, x / y), "{x} / {y}");
            assert!(holds(&neg, e, -x));
        }
    }

    #[test]
    fn sin_cos_sqrt_and_wrap_hold_libm_at_every_point() {
        for c in [
            0.0,
            0.4,
            -1.5,
            std::f64::consts::FRAC_PI_2 - 1e-7,
            3.0,
            -3.1,
        ] {
            let a = form(c, 0.01, 0.005, 0.001);
            let (s, co) = a.sin_cos();
            let w = a.wrap_pi();
            for (x, e) in points(&a) {
                let (sx, cx) = x.sin_cos();
                assert!(holds(&s, &e, sx), "sin {x}");
                assert!(holds(&co, &e, cx), "cos {x}");
                assert!(holds(&w, &e, wrap_f64(x)), "wrap {x}");
            }
            // the remainders stay near the input's own (1e-3) plus the curvature's share
            assert!(s.r < 1.2e-3 && co.r < 1.2e-3, "{s:?} {co:?}");
        }
        let a = form(8.0, 0.5, 0.3, 0.01);
        let r = a.sqrt();
        for (x, e) in points(&a) {
            assert!(holds(&r, &e, x.sqrt()));
        }
        assert!(!form(0.1, 0.2, 0.0, 0.0).sqrt().is_finite());
        assert!(!(Af::exact(1.0) / form(0.0, 0.1, 0.0, 0.0)).is_finite());
    }

    #[test]
    fn min_max_and_ranges_of_the_sinusoids() {
        let a = Af::interval(1.0, 2.0);
        let b = Af::interval(3.0, 4.0);
        assert_eq!(Real::min(a, b), a);
        assert_eq!(Real::min(b, a), a);
        let m = Real::min(Af::interval(1.0, 3.5), b);
        let (lo, hi) = m.range();
        assert!(lo <= 1.0 && (3.5..3.6).contains(&hi));
        assert_eq!(Af::interval(-2.0, -1.0).max0(), Af::exact(0.0));
        let (lo, hi) = Af::interval(-1.0, 2.0).max0().range();
        assert!(lo <= 0.0 && hi >= 2.0);
        // cos on [-0.1, 0.1] reaches its maximum 1 inside
        let (l, h) = cos_range(-0.1, 0.1);
        assert!(h == 1.0 && l <= 0.1f64.cos() && l > 0.99);
        let (l, h) = sin_range(3.0, 3.3);
        assert!(l <= 3.3f64.sin() && h >= 3.0f64.sin() && h < 0.2);
        assert_eq!(sin_range(0.0, 7.0), (-1.0, 1.0));
    }
}
