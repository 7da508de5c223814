//! Screening: each impedance device alone, at a small addition (its magnitudes at 1 % of their upper bounds)
//! and at its bound: where it lowers and where it raises tremor, to first order (from the exact derivative at
//! no device) and exactly. A device's settings (an absorber's tuning and damping ratio) stay at their given
//! values, or the middle of their bounds. Every joint DOF is screened, and the objective's own outputs when
//! they are not joint rotations (the hand axes of a hand objective).

use serde::Serialize;

use super::objective::{amplitude_of, residual, residual_derivative};
use super::problem::Problem;
use super::spec::Output;
use crate::dof::{DOF_NAMES, N_DOF};
use crate::error::Result;
use crate::propagation::Stage;

/// Fraction of the upper bound used as the small addition.
pub const SMALL_FRACTION: f64 = 0.01;

/// What a device does to one output, exactly, against the spec's flag thresholds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// Tremor rises beyond the thresholds.
    Raises,
    /// Tremor falls beyond the thresholds.
    Lowers,
    /// Within the thresholds.
    Unchanged,
}

/// One screened (device, amount, posture, output).
#[derive(Debug, Clone, Serialize)]
pub struct ScreenRow {
    /// Device name.
    pub device: String,
    /// `small` or `bound`.
    pub amount_label: &'static str,
    /// Magnitude added (the device's first magnitude variable: damping, stiffness, mass, absorber mass, spin).
    pub amount: f64,
    /// Its unit.
    pub unit: &'static str,
    /// Posture number.
    pub posture: usize,
    /// `rotation` (a DOF, rad) or `hand` (an axis, m).
    pub stage: Stage,
    /// DOF or hand axis.
    pub output: &'static str,
    /// Tremor before (RMS over the scenario's frequencies, rad or m).
    pub before: f64,
    /// Exact tremor with the device.
    pub after: f64,
    /// Exact relative change (%); absent when there is no tremor before.
    pub change_pct: Option<f64>,
    /// First-order predicted relative change (%), from the derivative at no device.
    pub first_order_pct: Option<f64>,
    /// Raises, lowers or unchanged (exact, against the spec's flag thresholds).
    pub verdict: Verdict,
}

/// The screened outputs of a problem: the 7 DOF, then the hand axes of a hand objective.
fn outputs(problem: &Problem) -> Vec<(Stage, usize, &'static str)> {
    let mut out: Vec<(Stage, usize, &'static str)> = (0..N_DOF).map(|i| (Stage::Rotation, i, DOF_NAMES[i])).collect();
    if problem.spec.objective.output == Output::Hand {
        out.extend(
            Output::Hand
                .names()
                .iter()
                .enumerate()
                .map(|(o, n)| (Stage::Hand, o, *n)),
        );
    }
    out
}

/// Screens every impedance device of the problem.
///
/// ```
/// use tremorplan::plan::{screen::screen, Problem, Spec};
/// let model = tremorplan::Model::embedded_default().unwrap();
/// let spec = Spec::parse("[scenario]\npostures = [1]\nfrequencies = [6.0]\n[[device]]\nkind = \"stiffness\"\ndof = \"WFE\"\nmax = 2.0\n",
///     std::path::Path::new("doc.toml")).unwrap();
/// let rows = screen(&Problem::new(&spec, &model).unwrap()).unwrap();
/// assert_eq!(rows.len(), 2 * 7); // small and bound, seven DOF, one posture
/// ```
pub fn screen(problem: &Problem) -> Result<Vec<ScreenRow>> {
    // No device: magnitudes at zero, settings at their nominal values.
    let zero: Vec<f64> = problem
        .vars
        .iter()
        .map(|v| if v.magnitude { 0.0 } else { v.nominal() })
        .collect();
    let outs = outputs(problem);
    let base = baseline(problem, &zero, &outs)?;
    let postures = problem.posture_ids();
    let mut rows = Vec::new();
    for dev in &problem.devices {
        rows.extend(screen_device(problem, dev, &zero, &outs, &base, &postures)?);
    }
    Ok(rows)
}

/// The output rows of a case's transfer matrix, in the order of `outputs`.
fn rows_of(problem: &Problem, c: usize, g: &crate::dof::CMat7x50) -> Vec<Vec<num_complex::Complex64>> {
    let mut rows: Vec<Vec<num_complex::Complex64>> = (0..N_DOF).map(|i| g.row(i).iter().copied().collect()).collect();
    if problem.spec.objective.output == Output::Hand {
        rows.extend(problem.output_rows(c, g));
    }
    rows
}

/// Per case, with no device: each output's amplitude, and its derivative with respect to each variable.
type Baseline = Vec<(Vec<f64>, Vec<Vec<f64>>)>;

fn baseline(problem: &Problem, zero: &[f64], outs: &[(Stage, usize, &'static str)]) -> Result<Baseline> {
    let drive = problem.drive();
    let scale = Problem::no_reduction();
    let n = problem.n_impedance();
    let mut base = Vec::new();
    for c in 0..problem.cases.len() {
        let (comp, g) = problem.response(c, zero)?;
        let rows = rows_of(problem, c, &g);
        let d_rows: Vec<Vec<Vec<num_complex::Complex64>>> = problem
            .transfer_derivatives(c, zero, &comp, &g)
            .iter()
            .map(|dg| rows_of(problem, c, dg))
            .collect();
        let mut amps = vec![0.0; outs.len()];
        let mut derivs = vec![vec![0.0; outs.len()]; n];
        for (o, y) in rows.iter().enumerate() {
            let rho = residual(drive, 1.0, y, &scale);
            let a = amplitude_of(&rho, 1.0);
            amps[o] = a;
            for (k, dr) in d_rows.iter().enumerate() {
                let drho = residual_derivative(drive, 1.0, y, &dr[o], &scale);
                // d‖ρ‖ = ρᵀ dρ / ‖ρ‖.
                derivs[k][o] = if a > 0.0 {
                    rho.iter().zip(&drho).map(|(r, d)| r * d).sum::<f64>() / a
                } else {
                    0.0
                };
            }
        }
        base.push((amps, derivs));
    }
    Ok(base)
}

/// One device alone, small and at its bound, in every posture and output.
fn screen_device(
    problem: &Problem,
    dev: &super::problem::CompiledDevice,
    zero: &[f64],
    outs: &[(Stage, usize, &'static str)],
    base: &Baseline,
    postures: &[usize],
) -> Result<Vec<ScreenRow>> {
    let drive = problem.drive();
    let scale = Problem::no_reduction();
    let opts = problem.spec.flags;
    let mut rows = Vec::new();
    {
        let device = &problem.spec.devices[dev.device];
        let vars: Vec<usize> = (dev.first..dev.first + dev.count)
            .filter(|&k| problem.vars[k].magnitude)
            .collect();
        let Some(&lead) = vars.first() else {
            return Ok(rows);
        };
        for (label, fraction) in [("small", SMALL_FRACTION), ("bound", 1.0)] {
            let mut x = zero.to_vec();
            for &k in &vars {
                x[k] = fraction * problem.vars[k].max;
            }
            let amount = x[lead];
            let mut after = Vec::with_capacity(problem.cases.len());
            for c in 0..problem.cases.len() {
                let (_, g) = problem.response(c, &x)?;
                let a: Vec<f64> = rows_of(problem, c, &g)
                    .iter()
                    .map(|y| amplitude_of(&residual(drive, 1.0, y, &scale), 1.0))
                    .collect();
                after.push(a);
            }
            for &p in postures {
                for (o, &(stage, _, name)) in outs.iter().enumerate() {
                    // Weighted RMS over the posture's frequencies, before, after and to first order.
                    let (mut b2, mut a2, mut f2, mut wsum) = (0.0, 0.0, 0.0, 0.0);
                    for (c, case) in problem.cases.iter().enumerate() {
                        if case.posture_id != p {
                            continue;
                        }
                        let (amps, derivs) = &base[c];
                        b2 += case.weight * amps[o].powi(2);
                        a2 += case.weight * after[c][o].powi(2);
                        let first_order: f64 = vars.iter().map(|&k| derivs[k][o] * x[k]).sum();
                        f2 += case.weight * (amps[o] + first_order).max(0.0).powi(2);
                        wsum += case.weight;
                    }
                    let (b, a, f) = ((b2 / wsum).sqrt(), (a2 / wsum).sqrt(), (f2 / wsum).sqrt());
                    let pct = |x: f64| (b > 0.0).then(|| 100.0 * (x - b) / b);
                    let verdict = if a > b * (1.0 + opts.relative_threshold) && a - b > opts.tremor_floor {
                        Verdict::Raises
                    } else if a < b * (1.0 - opts.relative_threshold) && b - a > opts.tremor_floor {
                        Verdict::Lowers
                    } else {
                        Verdict::Unchanged
                    };
                    rows.push(ScreenRow {
                        device: device.name.clone(),
                        amount_label: label,
                        amount,
                        unit: problem.vars[lead].unit,
                        posture: p,
                        stage,
                        output: name,
                        before: b,
                        after: a,
                        change_pct: pct(a),
                        first_order_pct: pct(f),
                        verdict,
                    });
                }
            }
        }
    }
    Ok(rows)
}
