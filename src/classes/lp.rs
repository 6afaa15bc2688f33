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
