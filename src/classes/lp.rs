//! The per-class convex programs, built once as exact data (rows with f64
//! coefficients that are exact rationals of the spec's numbers) and solved
//! with Clarabel. Clarabel's types stay inside this file.
//!
//! Variables: c_0..c_N, v_0..v_N (outer LP), plus a_0..a_{N-1} (inner QP).

pub use crate::kernel::rows::Rows;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// The CSC matrix and right-hand side of `rows`.
fn matrix(rows: &Rows) -> (CscMatrix<f64>, Vec<f64>) {
    let (mut ii, mut jj, mut vv, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (r, (row, rhs)) in rows.eq.iter().chain(rows.le.iter()).enumerate() {
        for &(j, v) in row {
            ii.push(r);
            jj.push(j);
            vv.push(v);
        }
        b.push(*rhs);
    }
    (
        CscMatrix::new_from_triplets(rows.m(), rows.n, ii, jj, vv),
        b,
    )
}

/// What a solve found.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// An optimal (or feasible) point.
    Solved(Vec<f64>),
    /// A Farkas ray y (one entry per row, eq rows first): y_le >= 0,
    /// A^T y ~ 0, b^T y < 0.
    Infeasible(Vec<f64>),
    /// Anything else (iteration limit, numerical trouble).
    Unknown(String),
}

/// Minimizes 1/2 x^T diag(p) x + q^T x subject to the rows.
pub fn solve(rows: &Rows, p_diag: &[f64], q: &[f64]) -> Outcome {
    match Program::new(rows, p_diag, q) {
        Ok(mut pr) => pr.solve(),
        Err(why) => Outcome::Unknown(why),
    }
}

/// [`solve`], and where it solved, the dual point z of the rows (eq rows
/// first; the inequality rows' entries clamped to z >= 0), as Clarabel
/// gives it: P x + q + A^T z = 0 at the optimum.
pub fn solve_with_dual(rows: &Rows, p_diag: &[f64], q: &[f64]) -> (Outcome, Option<Vec<f64>>) {
    match Program::new(rows, p_diag, q) {
        Ok(mut pr) => {
            let o = pr.solve();
            let z = matches!(o, Outcome::Solved(_)).then(|| {
                let mut z = pr.solver.solution.z.clone();
                for v in z.iter_mut().skip(pr.eq) {
                    *v = v.max(0.0);
                }
                z
            });
            (o, z)
        }
        Err(why) => (Outcome::Unknown(why), None),
    }
}

/// A lower bound on min 1/2 x^T diag(p) x + q^T x over the rows, from any
/// dual point `z` (eq rows first, z >= 0 on the inequality rows) and a box
/// `[lo_i, hi_i]` holding every x that meets the rows: the Lagrangian
/// -b^T z + min over the box of 1/2 x^T diag(p) x + (q + A^T z)^T x, which
/// weak duality puts below every feasible point's cost, whatever z is. Also
/// how it moves with the right-hand side of row `row`, a row x_var = b_row
/// whose variable's box is that one value: the bound at b_row + t is
/// value + slope t + curvature t^2 / 2 (returned as (value, slope,
/// curvature)), a bound for that right-hand side too, so one solve bounds
/// every right-hand side of that row. `None` when z does not match the
/// rows or a box is empty or unbounded where the bound needs it.
pub fn dual_bound(
    rows: &Rows,
    p_diag: &[f64],
    q: &[f64],
    z: &[f64],
    boxes: &[(f64, f64)],
    (row, var): (usize, usize),
) -> Option<(f64, f64, f64)> {
    if row >= rows.eq.len() || var >= rows.n {
        return None;
    }
    let (value, r) = lagrangian(rows, p_diag, q, z, boxes)?;
    // with x_var's box [b_row, b_row], the bound at b_row + t is the bound
    // at b_row plus (p_var b_row + r_var - z_row) t + p_var t^2 / 2
    let b_row = rows.eq[row].1;
    if boxes[var] != (b_row, b_row) {
        return None;
    }
    let pv = p_diag.get(var).copied().unwrap_or(0.0);
    let slope = pv * b_row + r[var] - z[row];
    slope.is_finite().then_some((value, slope, pv))
}

/// [`dual_bound`]'s value alone, for rows with no such row.
pub fn dual_value(
    rows: &Rows,
    p_diag: &[f64],
    q: &[f64],
    z: &[f64],
    boxes: &[(f64, f64)],
) -> Option<f64> {
    lagrangian(rows, p_diag, q, z, boxes).map(|(v, _)| v)
}

/// The Lagrangian bound of [`dual_bound`], and q + A^T z.
fn lagrangian(
    rows: &Rows,
    p_diag: &[f64],
    q: &[f64],
    z: &[f64],
    boxes: &[(f64, f64)],
) -> Option<(f64, Vec<f64>)> {
    let n = rows.n;
    if z.len() != rows.m() || boxes.len() != n {
        return None;
    }
    let mut r: Vec<f64> = (0..n).map(|i| q.get(i).copied().unwrap_or(0.0)).collect();
    // |every term| summed: the rounding of the sums is far below 1e-12 of it
    let (mut value, mut size) = (0.0, 0.0);
    for ((coefs, rhs), &zi) in rows.eq.iter().chain(rows.le.iter()).zip(z) {
        if !zi.is_finite() {
            return None;
        }
        for &(j, v) in coefs {
            *r.get_mut(j)? += v * zi;
            size += (v * zi).abs();
        }
        value -= rhs * zi;
        size += (rhs * zi).abs();
    }
    for (i, &(lo, hi)) in boxes.iter().enumerate() {
        let pi = p_diag.get(i).copied().unwrap_or(0.0);
        if lo.is_nan() || hi.is_nan() || lo > hi || pi < 0.0 {
            return None;
        }
        let f = |x: f64| 0.5 * pi * x * x + r[i] * x;
        let m = if pi > 0.0 {
            let x = (-r[i] / pi).clamp(lo, hi);
            f(x)
        } else if r[i] > 0.0 {
            f(lo)
        } else if r[i] < 0.0 {
            f(hi)
        } else {
            0.0
        };
        if !m.is_finite() {
            return None;
        }
        value += m;
        size += m.abs() + (r[i] * lo).abs().max((r[i] * hi).abs());
    }
    let value = value - 1e-12 * size;
    value.is_finite().then_some((value, r))
}

/// The right-hand side of `rows` in the solver's order (eq rows first).
pub fn rhs(rows: &Rows) -> Vec<f64> {
    rows.eq.iter().chain(rows.le.iter()).map(|r| r.1).collect()
}

/// One program set up for the solver, kept so that programs differing only
/// in their right-hand side (one class's inner program from starts at one
/// progress) share its set-up: the matrices, their ordering and symbolic
/// factorization, and their equilibration, which depends on P and A only.
pub struct Program {
    solver: DefaultSolver<f64>,
    eq: usize,
}

impl Program {
    pub fn new(rows: &Rows, p_diag: &[f64], q: &[f64]) -> Result<Program, String> {
        let n = rows.n;
        let (a, b) = matrix(rows);
        let pi: Vec<usize> = (0..n)
            .filter(|&i| p_diag.get(i).is_some_and(|v| *v != 0.0))
            .collect();
        let p = CscMatrix::new_from_triplets(
            n,
            n,
            pi.clone(),
            pi.clone(),
            pi.iter().map(|&i| p_diag[i]).collect(),
        );
        let mut qv = q.to_vec();
        qv.resize(n, 0.0);
        let cones = [
            SupportedConeT::ZeroConeT(rows.eq.len()),
            SupportedConeT::NonnegativeConeT(rows.le.len()),
        ];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(200)
            .tol_gap_abs(1e-7)
            .tol_gap_rel(1e-7)
            .tol_feas(1e-7)
            // no iterative refinement of the KKT solves: it was half of each
            // program's time (symv and triangular solves), and what it buys
            // is never trusted here: rays are verified exactly, trajectories
            // are re-simulated and checked, and cost ties are ties (COST_TIE)
            .iterative_refinement_enable(false)
            .build()
            .map_err(|e| format!("solver settings: {e:?}"))?;
        let solver = DefaultSolver::new(&p, &qv, &a, &b, &cones, settings)
            .map_err(|e| format!("solver setup: {e:?}"))?;
        Ok(Program {
            solver,
            eq: rows.eq.len(),
        })
    }

    /// Solves the program with its right-hand side replaced by `b` (the
    /// rows' order, as [`rhs`] gives it).
    pub fn solve_with(&mut self, b: Vec<f64>) -> Outcome {
        match self.solver.update_b(&b) {
            Ok(()) => self.solve(),
            Err(e) => Outcome::Unknown(format!("solver update: {e:?}")),
        }
    }

    pub fn solve(&mut self) -> Outcome {
        self.solver.solve();
        let sol = &self.solver.solution;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => Outcome::Solved(sol.x.clone()),
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                let mut y = sol.z.clone();
                for v in y.iter_mut().skip(self.eq) {
                    *v = v.max(0.0);
                }
                Outcome::Infeasible(y)
            }
            other => Outcome::Unknown(format!("{other:?}")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_lp_and_infeasible_lp() {
        // x0 + x1 = 1, x0 <= 0.2, minimize x1^2 -> x1 = 0.8 (x0 = 0.2)
        let mut r = Rows::new(2);
        r.eq(vec![(0, 1.0), (1, 1.0)], 1.0);
        r.le(vec![(0, 1.0)], 0.2);
        match solve(&r, &[0.0, 2.0], &[0.0, 0.0]) {
            Outcome::Solved(x) => assert!((x[1] - 0.8).abs() < 1e-6, "{x:?}"),
            o => panic!("{o:?}"),
        }
        // x0 >= 1 and x0 <= 0: infeasible, with a ray
        let mut r = Rows::new(1);
        r.le(vec![(0, -1.0)], -1.0);
        r.le(vec![(0, 1.0)], 0.0);
        match solve(&r, &[0.0], &[0.0]) {
            Outcome::Infeasible(y) => {
                assert!(y[0] > 0.0 && y[1] > 0.0);
                assert!((y[1] - y[0]).abs() < 1e-6 * y[0].abs().max(1.0));
            }
            o => panic!("{o:?}"),
        }
    }

    /// The dual bound against the closed form of a small QP: minimize
    /// x1^2 subject to x0 = c, x0 + x1 >= 1, x1 <= 5, whose optimum is
    /// V(c) = max(1 - c, 0)^2 (for c >= -4). From the solver's dual point
    /// at c = 0.3 the bound is V(0.3) to the solver's tolerance and never
    /// above it, and as a function of c it stays below V everywhere; any
    /// other dual point (z >= 0 on the inequality rows) gives a bound below
    /// V too (weak duality), and malformed input gives none.
    #[test]
    fn the_dual_bound_is_below_the_optimum_for_every_right_hand_side() {
        let v = |c: f64| (1.0 - c).max(0.0).powi(2);
        let rows = |c: f64| {
            let mut r = Rows::new(2);
            r.eq(vec![(0, 1.0)], c);
            r.le(vec![(0, -1.0), (1, -1.0)], -1.0);
            r.le(vec![(1, 1.0)], 5.0);
            r
        };
        let (pd, q) = ([0.0, 2.0], [0.0, 0.0]);
        let boxes = |c: f64| [(c, c), (-10.0, 5.0)];
        let (o, z) = solve_with_dual(&rows(0.3), &pd, &q);
        assert!(matches!(o, Outcome::Solved(_)), "{o:?}");
        let z = z.expect("a dual point");
        let (b, slope, curv) =
            dual_bound(&rows(0.3), &pd, &q, &z, &boxes(0.3), (0, 0)).expect("a bound");
        assert!(b <= v(0.3) + 1e-12, "{b} > {}", v(0.3));
        assert_eq!(dual_value(&rows(0.3), &pd, &q, &z, &boxes(0.3)), Some(b));
        assert!(b >= v(0.3) - 1e-6, "{b} far below {}", v(0.3));
        // dV/dc = -2 (1 - c) = -1.4 at 0.3
        assert!((slope + 1.4).abs() < 1e-5, "slope {slope}");
        assert_eq!(curv, 0.0);
        for i in 0..=40 {
            let c = -3.0 + 0.15 * i as f64;
            let t = c - 0.3;
            let moved = b + slope * t + 0.5 * curv * t * t;
            assert!(moved <= v(c) + 1e-12, "c = {c}: {moved} > {}", v(c));
            // the same bound computed at c itself
            let (at_c, ..) = dual_bound(&rows(c), &pd, &q, &z, &boxes(c), (0, 0)).expect("bound");
            assert!(
                (at_c - moved).abs() < 1e-9,
                "c = {c}: {at_c} against {moved}"
            );
        }
        for zz in [
            [0.0, 0.0, 0.0],
            [3.0, 1.0, 0.0],
            [-2.0, 0.5, 2.0],
            [1.0, 7.0, 0.1],
        ] {
            let (w, ..) = dual_bound(&rows(0.3), &pd, &q, &zz, &boxes(0.3), (0, 0)).expect("bound");
            assert!(w <= v(0.3) + 1e-12, "z = {zz:?}: {w} > {}", v(0.3));
        }
        // a cost on the fixed variable: the bound is quadratic in c
        let pq = [2.0, 2.0];
        let (o, z2) = solve_with_dual(&rows(0.3), &pq, &q);
        assert!(matches!(o, Outcome::Solved(_)), "{o:?}");
        let z2 = z2.expect("a dual point");
        let (b2, s2, c2) =
            dual_bound(&rows(0.3), &pq, &q, &z2, &boxes(0.3), (0, 0)).expect("a bound");
        assert_eq!(c2, 2.0);
        let v2 = |c: f64| c * c + v(c);
        assert!(
            b2 <= v2(0.3) + 1e-12 && b2 >= v2(0.3) - 1e-6,
            "{b2} against {}",
            v2(0.3)
        );
        for i in 0..=40 {
            let c = -3.0 + 0.15 * i as f64;
            let t = c - 0.3;
            let moved = b2 + s2 * t + 0.5 * c2 * t * t;
            assert!(moved <= v2(c) + 1e-12, "c = {c}: {moved} > {}", v2(c));
        }
        // malformed: z of the wrong length, the row's variable not fixed, an
        // empty box, a row that is not an equality
        assert!(dual_bound(&rows(0.3), &pd, &q, &z[..2], &boxes(0.3), (0, 0)).is_none());
        let loose = [(0.0, 1.0), (-10.0, 5.0)];
        assert!(dual_bound(&rows(0.3), &pd, &q, &z, &loose, (0, 0)).is_none());
        let empty = [(0.3, 0.3), (5.0, -10.0)];
        assert!(dual_bound(&rows(0.3), &pd, &q, &z, &empty, (0, 0)).is_none());
        assert!(dual_bound(&rows(0.3), &pd, &q, &z, &boxes(0.3), (1, 0)).is_none());
    }

    /// A program solved again with another right-hand side gives bit for
    /// bit what a program set up with that right-hand side gives, feasible
    /// and infeasible, and back.
    #[test]
    fn a_set_up_program_solves_a_new_right_hand_side_as_a_fresh_one() {
        // x0 + x1 = c, x0 <= 0.2, x1 <= 0.9, minimize x1^2 + 0.1 x0^2
        let rows = |c: f64| {
            let mut r = Rows::new(2);
            r.eq(vec![(0, 1.0), (1, 1.0)], c);
            r.le(vec![(0, 1.0)], 0.2);
            r.le(vec![(1, 1.0)], 0.9);
            r
        };
        let (pd, q) = ([0.2, 2.0], [0.0, 0.0]);
        let mut kept = Program::new(&rows(1.0), &pd, &q).expect("set up");
        for c in [0.5, 3.0, 1.0, -2.0] {
            let fresh = solve(&rows(c), &pd, &q);
            let again = kept.solve_with(rhs(&rows(c)));
            assert_eq!(again, fresh, "c = {c}");
            // c = 3 exceeds 0.2 + 0.9: infeasible
            assert_eq!(
                matches!(fresh, Outcome::Infeasible(_)),
                c == 3.0,
                "{fresh:?}"
            );
        }
    }
}
