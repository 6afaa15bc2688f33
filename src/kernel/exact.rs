//! Exact verification of an infeasibility ray (Neumaier and Shcherbina's
//! safe bound) in rational arithmetic: with y_le >= 0, residual r = A^T y and
//! variable bounds |x_i| <= M_i valid for every feasible point, the system is
//! infeasible when b^T y < -sum_i |r_i| M_i.

use super::rows::Rows;
use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{Signed, Zero};

/// The exact rational value of a finite f64.
pub fn rat(x: f64) -> Option<BigRational> {
    BigRational::from_float(x)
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
    let mut r: Vec<BigRational> = vec![BigRational::zero(); rows.n];
    let mut bty = BigRational::zero();
    for (k, ((row, rhs), yk)) in rows.eq.iter().chain(rows.le.iter()).zip(y).enumerate() {
        let yq = rat(*yk).ok_or("ray entry is not finite")?;
        if k >= ne && yq.is_negative() {
            return Err(format!("ray entry {k} of an inequality row is negative"));
        }
        if yq.is_zero() {
            continue;
        }
        for &(j, v) in row {
            let vq = rat(v).ok_or("coefficient is not finite")?;
            r[j] += &vq * &yq;
        }
        bty += rat(*rhs).ok_or("right-hand side is not finite")? * &yq;
    }
    let mut slack = BigRational::zero();
    for (ri, m) in r.iter().zip(bounds) {
        let mq = rat(*m).ok_or("variable bound is not finite")?;
        slack += ri.abs() * mq;
    }
    if bty + slack < BigRational::from_integer(BigInt::from(0)) {
        Ok(())
    } else {
        Err("b^T y is not below -||A^T y||_1 M: the ray does not prove infeasibility".into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
