//! The two convex programs of the inference, stated directly in Clarabel's form `min ½xᵀPx + qᵀx` s.t.
//! `Ax + s = b`, `s ∈ K`, on the reduced least-squares problem `‖R x − y‖²` (R upper triangular n × n from the
//! QR factorization of the whitened design): a bounded QP for the fit, and an SOCP for each interval end.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};

/// A dense matrix as CSC, dropping exact zeros; `upper` keeps only the upper triangle (Clarabel's P).
fn csc(m: &DMatrix<f64>, upper: bool) -> CscMatrix<f64> {
    let (rows, cols) = m.shape();
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..cols {
        let last = if upper { (j + 1).min(rows) } else { rows };
        for i in 0..last {
            let v = m[(i, j)];
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

/// The bound rows `0 ≤ x ≤ hi` as (A, b): `−x + s = 0` and `x + s = hi`, s ≥ 0.
fn bound_rows(n: usize, hi: &[f64]) -> (DMatrix<f64>, Vec<f64>) {
    let mut a = DMatrix::zeros(2 * n, n);
    let mut b = vec![0.0; 2 * n];
    for i in 0..n {
        a[(i, i)] = -1.0;
        a[(n + i, i)] = 1.0;
        b[n + i] = hi[i];
    }
    (a, b)
}

fn run(
    p: &DMatrix<f64>,
    q: &[f64],
    a: &DMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
) -> Result<(Vec<f64>, SolverStatus)> {
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        .build()
        .map_err(|e| Error::Solver(format!("Clarabel settings: {e:?}")))?;
    let mut solver = DefaultSolver::new(&csc(p, true), q, &csc(a, false), b, cones, settings)
        .map_err(|e| Error::Solver(format!("Clarabel rejected the inference problem: {e}")))?;
    solver.solve();
    let status = solver.solution.status;
    if !matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
        return Err(Error::Solver(format!(
            "the inference's convex program ended with Clarabel status {status:?}"
        )));
    }
    Ok((solver.solution.x.clone(), status))
}

/// `min ½‖R x − y‖² + Σ_i (½ ridge_i x_i² + l1_i x_i)` subject to `0 ≤ x ≤ hi`.
pub(crate) fn bounded_least_squares(
    r: &DMatrix<f64>,
    y: &DVector<f64>,
    hi: &[f64],
    ridge: &[f64],
    l1: &[f64],
) -> Result<(Vec<f64>, SolverStatus)> {
    let n = r.ncols();
    let mut p = r.transpose() * r;
    for i in 0..n {
        p[(i, i)] += ridge[i];
    }
    let q: Vec<f64> = (r.transpose() * y).iter().zip(l1).map(|(v, l)| l - v).collect();
    let (a, b) = bound_rows(n, hi);
    let (x, status) = run(&p, &q, &a, &b, &[SupportedConeT::NonnegativeConeT(2 * n)])?;
    // Interior-point solutions sit a hair inside the bounds; clamp so that exact zeros read as zeros.
    Ok((x.iter().zip(hi).map(|(v, h)| v.clamp(0.0, *h)).collect(), status))
}

/// The smallest (or, with `maximize`, the largest) `c·x` subject to `‖R x − y‖ ≤ radius` and `0 ≤ x ≤ hi`.
pub(crate) fn extreme_in_ball(
    r: &DMatrix<f64>,
    y: &DVector<f64>,
    radius: f64,
    c: &[f64],
    maximize: bool,
    hi: &[f64],
) -> Result<f64> {
    let n = r.ncols();
    let sign = if maximize { -1.0 } else { 1.0 };
    let q: Vec<f64> = c.iter().map(|v| sign * v).collect();
    let (bounds, mut b) = bound_rows(n, hi);
    // SOC rows: s_0 = radius, s_k = y_k − (R x)_k, so that ‖y − R x‖ ≤ radius.
    let m = r.nrows();
    let mut a = DMatrix::zeros(2 * n + 1 + m, n);
    a.rows_mut(0, 2 * n).copy_from(&bounds);
    a.rows_mut(2 * n + 1, m).copy_from(r);
    b.push(radius);
    b.extend(y.iter());
    let cones = [
        SupportedConeT::NonnegativeConeT(2 * n),
        SupportedConeT::SecondOrderConeT(m + 1),
    ];
    let (x, _) = run(&DMatrix::zeros(n, n), &q, &a, &b, &cones)?;
    Ok(x.iter().zip(hi).zip(c).map(|((v, h), w)| v.clamp(0.0, *h) * w).sum())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn least_squares_and_ball_extremes() {
        // min ½‖x − (1, −1)‖² on 0 ≤ x ≤ 2: x = (1, 0).
        let r = DMatrix::identity(2, 2);
        let y = DVector::from_vec(vec![1.0, -1.0]);
        let (x, _) = bounded_least_squares(&r, &y, &[2.0, 2.0], &[0.0; 2], &[0.0; 2]).unwrap();
        assert!((x[0] - 1.0).abs() < 1e-6 && x[1].abs() < 1e-6, "{x:?}");
        // Within ‖x − (1, −1)‖ ≤ 1.5: x_0 spans [1 − √(1.5² − 1), 1 + √(1.5² − 1)] at x_1 = 0.
        let half = (1.5f64 * 1.5 - 1.0).sqrt();
        let lo = extreme_in_ball(&r, &y, 1.5, &[1.0, 0.0], false, &[2.0, 2.0]).unwrap();
        let hi = extreme_in_ball(&r, &y, 1.5, &[1.0, 0.0], true, &[2.0, 2.0]).unwrap();
        assert!(
            (lo - (1.0 - half)).abs() < 1e-5 && (hi - (1.0 + half)).abs() < 1e-5,
            "{lo} {hi}"
        );
    }
}
