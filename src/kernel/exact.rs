//! Exact verification of an infeasibility ray (Neumaier and Shcherbina's
//! safe bound) in exact dyadic arithmetic: with y_le >= 0, residual r = A^T y and
//! variable bounds |x_i| <= M_i valid for every feasible point, the system is
//! infeasible when b^T y < -sum_i |r_i| M_i.

use super::rows::Rows;
use num_bigint::BigInt;
use num_traits::{Signed, Zero};

/// An exact dyadic rational `m 2^e`. Every finite f64 is one, and sums and
/// products of dyadics are dyadic, so the check never needs the gcd that a
/// general rational normalizes by after every operation (it was a quarter of
/// `verify`'s time on Bypass).
/// (Not normalized, so no equality: 2 2^0 and 1 2^1 are one value.)
#[derive(Debug, Clone)]
pub struct Dyadic {
    m: BigInt,
    e: i64,
}

impl Dyadic {
    pub fn zero() -> Dyadic {
        Dyadic {
            m: BigInt::zero(),
            e: 0,
        }
    }

    /// The exact value of a finite f64 (None for inf and NaN).
    pub fn of(x: f64) -> Option<Dyadic> {
        if !x.is_finite() {
            return None;
        }
        let bits = x.to_bits();
        let biased = ((bits >> 52) & 0x7ff) as i64;
        let frac = bits & ((1u64 << 52) - 1);
        // subnormals have no implicit bit and the smallest exponent
        let (mant, e) = if biased == 0 {
            (frac, -1074)
        } else {
            (frac | (1u64 << 52), biased - 1075)
        };
        let m = BigInt::from(mant);
        Some(Dyadic {
            m: if bits >> 63 == 1 { -m } else { m },
            e,
        })
    }

    pub fn mul(&self, o: &Dyadic) -> Dyadic {
        Dyadic {
            m: &self.m * &o.m,
            e: self.e + o.e,
        }
    }

    /// `self += o`, on the smaller of the two exponents.
    pub fn add(&mut self, o: &Dyadic) {
        if o.m.is_zero() {
            return;
        }
        if self.m.is_zero() {
            *self = o.clone();
            return;
        }
        if self.e <= o.e {
            self.m += &o.m << ((o.e - self.e) as usize);
        } else {
            self.m = (&self.m << ((self.e - o.e) as usize)) + &o.m;
            self.e = o.e;
        }
    }

    pub fn abs(&self) -> Dyadic {
        Dyadic {
            m: self.m.abs(),
            e: self.e,
        }
    }

    pub fn is_negative(&self) -> bool {
        self.m.is_negative()
    }

    pub fn is_zero(&self) -> bool {
        self.m.is_zero()
    }
}

/// Checks the ray; `Err` says why it does not prove infeasibility.
pub fn verify_ray(rows: &Rows, y: &[f64], bounds: &[f64]) -> Result<(), String> {
    if y.len() != rows.m() {
        return Err(format!(
            "ray has {} entries, the program has {} rows",
            y.len(),
            rows.m()
        ));
    }
    if bounds.len() != rows.n {
        return Err("variable bounds do not match the program".into());
    }
    let ne = rows.eq.len();
    let mut r: Vec<Dyadic> = vec![Dyadic::zero(); rows.n];
    let mut bty = Dyadic::zero();
    for (k, ((row, rhs), yk)) in rows.eq.iter().chain(rows.le.iter()).zip(y).enumerate() {
        let yq = Dyadic::of(*yk).ok_or("ray entry is not finite")?;
        if k >= ne && yq.is_negative() {
            return Err(format!("ray entry {k} of an inequality row is negative"));
        }
        if yq.is_zero() {
            continue;
        }
        for &(j, v) in row {
            let vq = Dyadic::of(v).ok_or("coefficient is not finite")?;
            let rj = r
                .get_mut(j)
                .ok_or_else(|| format!("row {k} names variable {j} of {}", rows.n))?;
            rj.add(&vq.mul(&yq));
        }
        bty.add(
            &Dyadic::of(*rhs)
                .ok_or("right-hand side is not finite")?
                .mul(&yq),
        );
    }
    let mut total = bty;
    for (ri, m) in r.iter().zip(bounds) {
        let mq = Dyadic::of(*m).ok_or("variable bound is not finite")?;
        if mq.is_negative() {
            return Err("a variable bound is negative".into());
        }
        total.add(&ri.abs().mul(&mq));
    }
    if total.is_negative() {
        Ok(())
    } else {
        Err("b^T y is not below -||A^T y||_1 M: the ray does not prove infeasibility".into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_rational::BigRational;
    use rand::{Rng, SeedableRng};

    fn as_rational(d: &Dyadic) -> BigRational {
        let two = BigRational::from_integer(BigInt::from(2));
        let scale = if d.e >= 0 {
            num_traits::pow(two, d.e as usize)
        } else {
            num_traits::pow(two, (-d.e) as usize).recip()
        };
        BigRational::from_integer(d.m.clone()) * scale
    }

    /// An f64 over the whole range: normal, subnormal, zero, either sign.
    fn any_f64<R: Rng>(rng: &mut R) -> f64 {
        match rng.random_range(0..6) {
            0 => 0.0,
            1 => f64::from_bits(rng.random_range(1..(1u64 << 52))),
            2 => -f64::from_bits(rng.random_range(1..(1u64 << 52))),
            3 => rng.random_range(-1.0..1.0),
            _ => {
                let x = f64::from_bits(
                    rng.random::<u64>() & !(0x7ffu64 << 52)
                        | ((rng.random_range(1..2047u64)) << 52),
                );
                if x.is_finite() { x } else { 1.0 }
            }
        }
    }

    #[test]
    fn dyadic_sums_of_products_equal_the_rational_ones() {
        // the independent model: num-rational's BigRational
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for case in 0..400 {
            let n = rng.random_range(1..12);
            let (mut d, mut q) = (Dyadic::zero(), BigRational::zero());
            for _ in 0..n {
                let (a, b) = (any_f64(&mut rng), any_f64(&mut rng));
                let p = Dyadic::of(a)
                    .expect("finite")
                    .mul(&Dyadic::of(b).expect("finite"));
                let p = if rng.random() { p.abs() } else { p };
                q += as_rational(&p);
                d.add(&p);
                // each value alone is exact
                assert_eq!(
                    as_rational(&Dyadic::of(a).expect("f")),
                    BigRational::from_float(a).expect("f")
                );
            }
            assert_eq!(as_rational(&d), q, "case {case}");
            assert_eq!(d.is_negative(), q.is_negative(), "case {case}");
        }
        assert!(Dyadic::of(f64::NAN).is_none() && Dyadic::of(f64::INFINITY).is_none());
        assert_eq!(Dyadic::of(-0.0).map(|d| d.is_zero()), Some(true));
    }

    #[test]
    fn a_tiny_residual_against_a_huge_bound_is_weighed_exactly() {
        // b^T y = -1 and a residual of 2^-1074 (the least subnormal) times a
        // bound of 2^1023: the product is 2^-51, far below 1, so the ray
        // proves infeasibility; with a bound of 2^1023 and a residual of 2^-1022
        // the product is 2 and it does not
        let tiny = f64::from_bits(1);
        let mut r = Rows::new(1);
        r.le(vec![(0, tiny)], -1.0);
        assert!(verify_ray(&r, &[1.0], &[2f64.powi(1023)]).is_ok());
        let mut r = Rows::new(1);
        r.le(vec![(0, f64::MIN_POSITIVE)], -1.0);
        assert!(verify_ray(&r, &[1.0], &[2f64.powi(1023)]).is_err());
        // a negative bound would turn the slack into credit
        let mut r = Rows::new(1);
        r.le(vec![(0, 1.0)], -1.0);
        assert!(
            verify_ray(&r, &[1.0], &[-1.0])
                .unwrap_err()
                .contains("negative")
        );
        // a variable outside the program is an error, not a panic
        let mut r = Rows::new(1);
        r.le(vec![(3, 1.0)], -1.0);
        assert!(
            verify_ray(&r, &[1.0], &[1.0])
                .unwrap_err()
                .contains("variable 3")
        );
    }

    #[test]
    fn safe_bound_accepts_a_ray_and_rejects_a_tampered_one() {
        // x >= 1, x <= 0 with |x| <= 10
        let mut r = Rows::new(1);
        r.le(vec![(0, -1.0)], -1.0);
        r.le(vec![(0, 1.0)], 0.0);
        assert!(verify_ray(&r, &[1.0, 1.0], &[10.0]).is_ok());
        // residual 1e-3 * 10 = 0.01 < 1: still a proof
        assert!(verify_ray(&r, &[1.0, 0.999], &[10.0]).is_ok());
        // residual 0.5 * 10 = 5 > 1: not a proof
        assert!(verify_ray(&r, &[1.0, 0.5], &[10.0]).is_err());
        assert!(verify_ray(&r, &[1.0, -1.0], &[10.0]).is_err());
        assert!(verify_ray(&r, &[0.0, 0.0], &[10.0]).is_err());
    }
}
