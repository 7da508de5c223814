//! The intervals' problem: the fitted system extended by the tremor shape, profiled to first order.
//!
//! The model of a bin is `S_m = s_m Σ_j P_j g_j g_jᴴ`: bilinear in the powers P and the shape s. The fit
//! alternates between the two; an interval that held the shape at its fitted value would ask every other
//! drive to explain the data with the shape that suits the best fit, and be too narrow (the study shows it:
//! about 80 % coverage at a nominal 99 %). Linearized at the fit (P̂, ŝ), `S_m ≈ s_m Σ_j P_j g gᴴ + δ_m Σ_j P̂_j
//! g gᴴ`: one free column per bin (the fitted drive's response there), with `Σ_m δ_m = 0` per recording so that
//! the shape stays normalized (a shape scaled up with the powers scaled down is the same spectrum), and
//! `0 ≤ ŝ_m + δ_m ≤ 1/Δf` (a shape is a non-negative density of unit mass). The intervals are taken over
//! (P, noise, δ) jointly: the shape is profiled out, to first order.

use nalgebra::{DMatrix, DVector};

use super::design::{RowKey, System};
use super::observation::Observation;
use super::solver::bounded_least_squares;
use crate::dof::N_MUSCLES;
use crate::error::Result;

/// The extended, reduced least-squares problem `‖R x − y‖² + perp2` with its constraints.
pub(crate) struct Profiled {
    /// Upper-triangular factor of the whitened design (unit columns), bounded variables first.
    pub r: DMatrix<f64>,
    /// `Qᵀ b`.
    pub y: DVector<f64>,
    /// The misfit no x can remove.
    pub perp2: f64,
    /// Lower bounds of the variables (0 for powers and noise floors; `−ŝ_m` for a shape change, scaled).
    pub lo: Vec<f64>,
    /// Upper bounds (scaled).
    pub hi: Vec<f64>,
    /// `eq x = 0`: each recording's shape changes sum to 0.
    pub eq: DMatrix<f64>,
    /// The least-squares solution (scaled).
    pub x: Vec<f64>,
    /// The shape variables after the bounded ones: (observation, bin, column norm), so that a scaled value
    /// v is the change `v / norm` of that bin's shape (1/Hz).
    pub shape_vars: Vec<(usize, usize, f64)>,
}

impl Profiled {
    /// χ² at scaled x.
    pub fn chi2(&self, x: &[f64]) -> f64 {
        (&self.r * DVector::from_column_slice(x) - &self.y).norm_squared() + self.perp2
    }

    /// The shapes after the least-squares solution's changes (clamped at 0 and normalized again: the
    /// solution's shape is a density of unit mass up to the solver's tolerance).
    pub fn moved_shapes(&self, observations: &[Observation], shapes: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let nb = self.hi.len() - self.shape_vars.len();
        let mut out = shapes.to_vec();
        for (k, &(obs, bin, n)) in self.shape_vars.iter().enumerate() {
            out[obs][bin] = (shapes[obs][bin] + self.x[nb + k] / n).max(0.0);
        }
        out.into_iter()
            .zip(shapes)
            .zip(observations)
            .map(|((s, old), o)| super::design::normalized(s, o.resolution_hz).unwrap_or_else(|| old.clone()))
            .collect()
    }
}

/// The shape columns of the fitted drive: per recording with an estimated shape, per bin, the whitened rows'
/// response to a unit change of s_m (`Σ_j P̂_j unit_rj`), with the recording each belongs to.
fn shape_columns(
    observations: &[Observation],
    rows: &[RowKey],
    system: &System,
    p: &[f64],
) -> Vec<(usize, usize, DVector<f64>)> {
    let mut out = Vec::new();
    for (obs, o) in observations.iter().enumerate() {
        if o.channels() < 2 || !o.has_phases {
            continue;
        }
        for bin in 0..o.frequencies_hz.len() {
            let mut col = DVector::zeros(rows.len());
            for (r, row) in rows.iter().enumerate() {
                if row.obs == obs && row.bin == bin {
                    col[r] = (0..N_MUSCLES).map(|j| p[j] * system.unit[(r, j)]).sum();
                }
            }
            if col.norm() > 0.0 {
                out.push((obs, bin, col));
            }
        }
    }
    out
}

/// The profiled problem at the fit: `a_scaled` the fitted system's columns scaled to unit norm, `p` the fitted
/// powers (unscaled), `hi` the bounds of the scaled bounded variables.
pub(crate) fn profile(
    observations: &[Observation],
    rows: &[RowKey],
    system: &System,
    a_scaled: &DMatrix<f64>,
    p: &[f64],
    shapes: &[Vec<f64>],
    hi: &[f64],
) -> Result<Profiled> {
    let shape = shape_columns(observations, rows, system, p);
    let (nb, ns) = (a_scaled.ncols(), shape.len());
    let mut a = DMatrix::zeros(rows.len(), nb + ns);
    a.columns_mut(0, nb).copy_from(a_scaled);
    let recordings: Vec<usize> = {
        let mut v: Vec<usize> = shape.iter().map(|(o, ..)| *o).collect();
        v.dedup();
        v
    };
    let mut eq = DMatrix::zeros(recordings.len(), nb + ns);
    let mut lo = vec![0.0; nb + ns];
    let mut upper = hi.to_vec();
    let mut shape_vars = Vec::with_capacity(ns);
    for (k, (obs, bin, col)) in shape.iter().enumerate() {
        let n = col.norm();
        shape_vars.push((*obs, *bin, n));
        a.column_mut(nb + k).copy_from(&(col / n));
        let e = recordings.iter().position(|o| o == obs).expect("listed");
        eq[(e, nb + k)] = 1.0 / n;
        let s = shapes[*obs][*bin];
        // Capped as the powers' bounds are (a column of tiny norm gives bounds Clarabel cannot tell from none).
        let limit = hi.iter().fold(1.0f64, |a, h| a.max(*h));
        lo[nb + k] = (-s * n).max(-limit);
        upper.push(((1.0 / observations[*obs].resolution_hz - s).max(0.0) * n).min(limit));
    }
    let qr = a.qr();
    let r = qr.r();
    let mut y = system.b.clone();
    qr.q_tr_mul(&mut y);
    let y = y.rows(0, r.nrows()).into_owned();
    let perp2 = (system.b.norm_squared() - y.norm_squared()).max(0.0);
    let zeros = vec![0.0; nb + ns];
    let (x, _) = bounded_least_squares(&r, &y, &lo, &upper, &zeros, &zeros, &eq)?;
    Ok(Profiled {
        r,
        y,
        perp2,
        lo,
        hi: upper,
        eq,
        x,
        shape_vars,
    })
}
