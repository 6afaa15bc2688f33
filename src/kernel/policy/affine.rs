//! Affine forms in a few noise symbols with an interval remainder: a value
//! `c + sum g_k e_k + [-r, r]` for every `e` in [-1, 1]^N. `e_0` is the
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

/// Noise symbols of the point mass's forms: the start's, one per state
/// number renewed every step, and a second start symbol (a rectangle
/// X_init's shorter side; zero on a segment).
pub const NS_POINT: usize = 6;
/// Noise symbols of the vehicle's forms: the start's, the state's six, and
/// two for each step's actions over a window of steps (`bound_vehicle`).
pub const NS_VEHICLE: usize = 39;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Af<const N: usize> {
    pub c: f64,
    pub g: [f64; N],
    pub r: f64,
}

impl<const N: usize> Af<N> {
    /// A constant known exactly.
    pub fn exact(c: f64) -> Af<N> {
        Af {
            c,
            g: [0.0; N],
            r: 0.0,
        }
    }

    /// `c + g e_0 + [-r, r]`.
    pub fn on_start(c: f64, g: f64, r: f64) -> Af<N> {
        let mut gs = [0.0; N];
        gs[0] = g;
        Af { c, g: gs, r }
    }

    /// Any value in `[lo, hi]`.
    pub fn interval(lo: f64, hi: f64) -> Af<N> {
        let c = 0.5 * lo + 0.5 * hi;
        Af {
            c,
            g: [0.0; N],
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

    /// Folds the renewable symbols (all but `e_0` and the last, the
    /// second start symbol) into the remainder.
    pub fn fold(&mut self) {
        let renew = 1..N - 1;
        let extra: f64 = self.g[renew.clone()].iter().map(|x| x.abs()).sum();
        self.r = up(self.r + extra);
        self.g[renew].fill(0.0);
    }

    /// The remainder as its own symbol `slot` (1..N), which must be free:
    /// the deviation in `[-r, r]` is `r e_slot` for some `e_slot`.
    pub fn symbolize(&mut self, slot: usize) {
        debug_assert!((1..N).contains(&slot) && self.g[slot] == 0.0);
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
    pub fn widen(self, extra: f64) -> Af<N> {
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
pub fn lin<const N: usize>(terms: &[(f64, Af<N>)], b: f64) -> Af<N> {
    let mut c = b;
    let mut g = [0.0; N];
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
pub fn mean_value<const N: usize>(a: &Af<N>, fc: (f64, f64), d: (f64, f64)) -> Af<N> {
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

/// Re-expresses part of a state in fresh symbols along an orthonormal
/// basis (Lohner's QR method against the wrapping effect): the
/// coefficients of the symbols `cols` and the remainders of `xs` (one form
/// per state number), which must include the output slots `1..=n` (`n =
/// xs.len()`). The other symbols are kept as they are; `cols` beyond the
/// output slots come back 0.
///
/// With `z` that part of the state's deviation, `z = G e + diag(r) d` (`G`
/// is `n x cols.len()`), and `Q` (Householder QR of `G`'s `n` longest
/// columns, longest first) and `A = Q^T` any f64 matrices, `z = Q (A z) +
/// (I - Q A) z` exactly; `A z` lies in the box of half-widths `w = |A G| 1
/// + |A| r`, so `z` is `Q diag(w) e'` for some `e'` in `[-1, 1]^n`, plus
/// `(I - Q A) z`, which goes into the new remainders with the roundings of
/// `A G`, `I - Q A` and `Q diag(w)`. The centres and every other symbol
/// are kept, so the forms hold the same states for the same values of
/// those. Nothing else may refer to the symbols `cols` afterwards.
#[allow(clippy::needless_range_loop)] // matrix indices read as the algebra
pub fn reorient<const N: usize>(xs: &mut [Af<N>], cols: &[usize]) {
    let n = xs.len();
    let m = cols.len();
    assert!(
        (1..=n).all(|s| cols.contains(&s)) && cols.iter().all(|&c| (1..N).contains(&c)),
        "the output slots 1..=n are among the renewable columns"
    );
    let g: Vec<Vec<f64>> = xs
        .iter()
        .map(|x| cols.iter().map(|&c| x.g[c]).collect())
        .collect();
    let r: Vec<f64> = xs.iter().map(|x| x.r).collect();
    // the n longest columns first, then Householder QR of those
    let norm = |j: usize| (0..n).map(|i| g[i][j] * g[i][j]).sum::<f64>();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| norm(b).total_cmp(&norm(a)));
    let mut mm = vec![vec![0.0f64; n]; n];
    for (i, row) in mm.iter_mut().enumerate() {
        for (jj, &j) in order.iter().take(n).enumerate() {
            row[jj] = g[i][j];
        }
    }
    let q = householder_q(&mut mm);
    // A = Q^T; P = A G with its rounding bound
    let gm = gamma(n.max(m) + 1, U64);
    let mut w = vec![0.0f64; n];
    for (j, wj) in w.iter_mut().enumerate() {
        let mut sum = 0.0;
        for k in 0..m {
            let (mut p, mut pm) = (0.0, 0.0);
            for i in 0..n {
                p += q[i][j] * g[i][k];
                pm += (q[i][j] * g[i][k]).abs();
            }
            sum += p.abs() + gm * pm;
        }
        for i in 0..n {
            sum += q[i][j].abs() * r[i];
        }
        *wj = up(up(sum) * (1.0 + gm));
    }
    // the radius of each deviation, and I - Q A with its rounding bound
    let s: Vec<f64> = (0..n)
        .map(|k| up(g[k].iter().map(|x| x.abs()).sum::<f64>() + r[k]))
        .collect();
    for (i, x) in xs.iter_mut().enumerate() {
        let mut res = 0.0;
        for (k, sk) in s.iter().enumerate() {
            let delta = if i == k { 1.0 } else { 0.0 };
            let (mut e, mut em) = (delta, delta);
            for j in 0..n {
                e -= q[i][j] * q[k][j];
                em += (q[i][j] * q[k][j]).abs();
            }
            res += (e.abs() + gm * em) * sk;
        }
        let mut round = 0.0;
        for &c in cols {
            x.g[c] = 0.0;
        }
        for j in 0..n {
            let b = q[i][j] * w[j];
            x.g[1 + j] = b;
            round += b.abs();
        }
        x.r = up(up(res * (1.0 + gm)) + 2.0 * U64 * round + TINY64);
    }
}

/// The orthogonal factor of Householder QR of `m` (overwritten), in f64:
/// any matrix would keep [`reorient`] sound, an orthonormal one keeps it
/// tight.
#[allow(clippy::needless_range_loop)]
fn householder_q(m: &mut [Vec<f64>]) -> Vec<Vec<f64>> {
    let n = m.len();
    let mut q = vec![vec![0.0f64; n]; n];
    for (i, row) in q.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for k in 0..n {
        let alpha2: f64 = (k..n).map(|i| m[i][k] * m[i][k]).sum();
        let alpha = alpha2.sqrt();
        if alpha.is_nan() || alpha <= 0.0 || !alpha.is_finite() {
            continue;
        }
        let sign = if m[k][k] >= 0.0 { 1.0 } else { -1.0 };
        let mut v = vec![0.0f64; n];
        for i in k..n {
            v[i] = m[i][k];
        }
        v[k] += sign * alpha;
        let vv: f64 = (k..n).map(|i| v[i] * v[i]).sum();
        if vv.is_nan() || vv <= 0.0 {
            continue;
        }
        // m <- (I - 2 v v^T / vv) m; q <- q (I - 2 v v^T / vv)
        for j in 0..n {
            let d: f64 = (k..n).map(|i| v[i] * m[i][j]).sum::<f64>() * 2.0 / vv;
            for i in k..n {
                m[i][j] -= d * v[i];
            }
        }
        for row in q.iter_mut() {
            let d: f64 = (k..n).map(|i| row[i] * v[i]).sum::<f64>() * 2.0 / vv;
            for i in k..n {
                row[i] -= d * v[i];
            }
        }
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;
    type Af = super::Af<NS_VEHICLE>;
    const NS: usize = NS_VEHICLE;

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

    #[test]
    fn reorient_keeps_every_state_of_a_sheared_set() {
        // a thin sheared parallelogram in the first two numbers, plus
        // remainders: every corner stays inside after reorienting, and the
        // set's box does not grow by more than the remainders
        let mut xs = [Af::exact(0.0); 6];
        xs[0].g[1] = 1.0;
        xs[0].g[2] = 0.01;
        xs[1].g[1] = 0.999;
        xs[1].g[2] = -0.01;
        xs[0].r = 1e-4;
        xs[2] = Af::on_start(3.0, 0.5, 1e-3);
        let before = xs;
        let cols: Vec<usize> = (1..NS).collect();
        reorient(&mut xs, &cols);
        for (x, b) in xs.iter().zip(&before) {
            assert!(x.c == b.c && x.g[0] == b.g[0] && x.r < 1e-12, "{x:?}");
        }
        // the new set holds each old point: solve for e' by least squares
        // through the box test of the coordinates A z
        for &(a, b, d) in &[
            (1.0, 1.0, 1.0),
            (1.0, -1.0, -1.0),
            (-1.0, 1.0, 1.0),
            (0.3, -0.7, 0.0),
        ] {
            let z0 = before[0].g[1] * a + before[0].g[2] * b + before[0].r * d;
            let z1 = before[1].g[1] * a + before[1].g[2] * b;
            let z2 = before[2].r * d;
            // coordinates along the new generators: columns are orthogonal
            let mut ok = true;
            for j in 1..NS {
                let col: Vec<f64> = xs.iter().map(|x| x.g[j]).collect();
                let n2: f64 = col.iter().map(|c| c * c).sum();
                if n2 == 0.0 {
                    continue;
                }
                let y = (col[0] * z0 + col[1] * z1 + col[2] * z2) / n2;
                ok &= y.abs() <= 1.0 + 1e-9;
            }
            assert!(ok, "corner {a} {b} {d}");
        }
        let rad = |x: &Af| x.g[1..].iter().map(|v| v.abs()).sum::<f64>() + x.r;
        assert!(
            rad(&xs[0]) < 1.05 * rad(&before[0]) + 0.03,
            "{} vs {}",
            rad(&xs[0]),
            rad(&before[0])
        );
        assert!(rad(&xs[2]) >= before[2].r);
    }
}
