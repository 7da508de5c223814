//! A spec compiled against a model: the scenario cases, the base impedance of each posture, and every
//! impedance device compiled for those postures, so that `Z(ω, x) = Z₀(ω) + Σ_d ΔZ_d(ω, x_d)` and its exact
//! derivatives `∂G/∂x_k = −Z⁻¹ (∂ΔZ/∂x_k) G` come through the device layer (`super::devices`).

use std::ops::Deref;

use num_complex::Complex64;
use rayon::prelude::*;

use super::budget::BudgetKind;
use super::devices::{Added, Compiled, Variable};
use super::limits::MAX_CASES;
use super::objective::{
    Aggregate, Output, Term, aggregate, amplitude_of, residual, residual_derivative, residual_scale_derivative,
};
use super::scenario::{Drive, PostureRef};
use super::spec::Spec;
use crate::dof::{CMat7, CMat7x50, Mat3x7, Mat7, Vec50};
use crate::error::{Error, Location, Result};
use crate::model::Model;
use crate::propagation::{impedance, omega};

/// One scenario case: a posture at a frequency, with its weight in the mean-square objective; in a robust
/// design, one subject's posture at a frequency.
#[derive(Debug, Clone, Copy)]
pub struct Case {
    /// Index into `model.postures`.
    pub posture: usize,
    /// Posture number.
    pub posture_id: usize,
    /// Frequency (Hz).
    pub frequency_hz: f64,
    /// Normalized weight (Σ = 1; per subject for CVaR, over all subjects for the expectation).
    pub weight: f64,
    /// Index into the problem's limbs.
    pub limb: usize,
    /// The subject (0 on the nominal model).
    pub subject: usize,
}

/// The limb a case is computed on: the nominal posture's matrices, or a population subject's.
#[derive(Debug, Clone)]
pub struct CaseLimb {
    /// I (kg·m²).
    pub inertia: Mat7,
    /// D (N·m·s/rad).
    pub damping: Mat7,
    /// K (N·m/rad).
    pub stiffness: Mat7,
    /// M (m).
    pub moment_arms: crate::dof::Mat7x50,
    /// Linear hand Jacobian (m/rad), if the objective is the hand.
    pub hand: Option<Mat3x7>,
}

/// A design variable of the problem: one variable of one device.
#[derive(Debug, Clone)]
pub struct ImpedanceVar {
    /// Index of the device in the spec.
    pub device: usize,
    /// The variable (bounds, cost, unit, budget).
    pub variable: Variable,
}

impl Deref for ImpedanceVar {
    type Target = Variable;
    fn deref(&self) -> &Variable {
        &self.variable
    }
}

/// An impedance device compiled for the scenario's postures, and where its variables sit in `x`.
pub struct CompiledDevice {
    /// Index of the device in the spec.
    pub device: usize,
    /// Index of its first variable in `x`.
    pub first: usize,
    /// Number of its variables.
    pub count: usize,
    /// Its added impedance and derivatives.
    pub compiled: Box<dyn Compiled>,
}

impl std::fmt::Debug for CompiledDevice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CompiledDevice")
            .field("device", &self.device)
            .field("first", &self.first)
            .field("count", &self.count)
            .finish()
    }
}

/// A compiled problem.
#[derive(Debug)]
pub struct Problem<'a> {
    /// The model.
    pub model: &'a Model,
    /// The spec.
    pub spec: &'a Spec,
    /// Scenario cases.
    pub cases: Vec<Case>,
    /// Impedance variables, in device order.
    pub vars: Vec<ImpedanceVar>,
    /// The impedance devices, compiled, in spec order.
    pub devices: Vec<CompiledDevice>,
    /// The limbs of the cases.
    pub limbs: Vec<CaseLimb>,
    /// Number of subjects (1 on the nominal model).
    pub subjects: usize,
    /// The aggregation (the spec's, or mean square for the nominal view of a robust spec).
    aggregate: Aggregate,
    /// √(output weights).
    sqrt_w: Vec<f64>,
    /// Force response C h(ω) per case (times the subject's own drive amplitudes when `drive` is the unit drive).
    force: Vec<crate::dof::CVec50>,
    /// The drive the residuals use: the scenario's, or its unit-amplitude copy when every subject carries its
    /// own amplitudes (drawn within an inferred drive's intervals) in its force responses.
    drive: Drive,
}

/// Which of a problem's impedance devices are on the limb when its tremor is computed.
///
/// Comparisons need three limbs: the bare limb ([`Worn::Nothing`], the patient as they are), the devices worn
/// at some magnitudes ([`Worn::All`]; at [`Problem::inactive`] this is "worn, switched off", which for a
/// device with fixed parts, a gyroscope's flywheel or an absorber's housing, is not the bare limb), and one
/// device alone ([`Worn::Only`], for screening).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Worn {
    /// No device: the bare limb.
    Nothing,
    /// Every impedance device, at the given magnitudes.
    All,
    /// Only `Problem::devices[k]`, at its magnitudes in `x`.
    Only(usize),
}

impl Worn {
    /// Whether compiled device `k` is on the limb.
    pub fn includes(self, k: usize) -> bool {
        match self {
            Worn::Nothing => false,
            Worn::All => true,
            Worn::Only(only) => only == k,
        }
    }
}

/// The exact value of the objective at a design, with the per-term amplitudes.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// Φ: the tremor part plus the devices' costs.
    pub objective: f64,
    /// The tremor part of Φ (no costs): a mean square (rad² or m²) for the mean-square, expected and CVaR
    /// aggregates, an amplitude (rad or m) for the worst case.
    pub tremor: f64,
    /// Tremor amplitude (rad or m) per case and output: `amplitudes[case][output]`.
    pub amplitudes: Vec<Vec<f64>>,
}

impl<'a> Problem<'a> {
    /// Compiles `spec` against `model`: posture numbers, segments and distances are checked here. A spec with
    /// `aggregate = "expected"` or `"cvar"` compiles over its `[population]`: every subject's postures and
    /// frequencies are cases.
    pub fn new(spec: &'a Spec, model: &'a Model) -> Result<Problem<'a>> {
        Problem::build(spec, model, spec.objective.aggregate.over_population())
    }

    /// The spec on the nominal model only, aggregated as a mean square (the view a robust design's flags,
    /// heatmaps and population evaluation use).
    pub fn nominal(spec: &'a Spec, model: &'a Model) -> Result<Problem<'a>> {
        Problem::build(spec, model, false)
    }

    /// The drive the residuals use (see [`Problem::evaluate`]): the scenario's, or its unit-amplitude copy when
    /// every subject of a population problem carries its own amplitudes in its force responses.
    pub fn drive(&self) -> &Drive {
        &self.drive
    }

    /// Whether the cases are a population's.
    pub fn is_population(&self) -> bool {
        self.subjects > 1 || self.aggregate.over_population()
    }

    fn build(spec: &'a Spec, model: &'a Model, robust: bool) -> Result<Problem<'a>> {
        let sc = &spec.scenario;
        let posture_idx = scenario_postures(spec, model)?;
        let ids: Vec<usize> = posture_idx.iter().map(|&p| model.postures[p].id).collect();
        let pw: Vec<f64> = if sc.posture_weights.is_empty() {
            vec![1.0; ids.len()]
        } else {
            sc.posture_weights.clone()
        };
        let n_cases = ids.len() * sc.frequencies_hz.len();
        if n_cases > MAX_CASES {
            return Err(Error::TooLarge {
                what: format!("{}: posture–frequency cases", spec.path.display()),
                size: format!(
                    "{} postures × {} frequencies = {n_cases}",
                    ids.len(),
                    sc.frequencies_hz.len()
                ),
                limit: MAX_CASES.to_string(),
                estimate: None,
            });
        }
        let hand_output = spec.objective.output == Output::Hand;
        if hand_output {
            if let Some(&p) = posture_idx
                .iter()
                .find(|&&p| model.postures[p].hand_linear_jacobian().is_none())
            {
                return Err(Error::Invalid {
                    location: Location::file(spec.path.display().to_string()),
                    message: format!(
                        "the hand objective needs a hand Jacobian; posture {} of model {} has none",
                        model.postures[p].label(),
                        model.name
                    ),
                });
            }
        }
        let population = match (robust, &spec.population) {
            (true, Some(p)) => Some(p),
            (true, None) => {
                return Err(Error::Invalid {
                    location: Location::file(spec.path.display().to_string()),
                    message: "a population objective needs a [population] section".into(),
                });
            }
            (false, _) => None,
        };
        let subjects = population.map_or(1, |p| p.subjects);
        if let Some(p) = population {
            check_design_size(spec, p, n_cases)?;
        }
        // The expectation is a mean square over every subject's cases; CVaR keeps each subject's weights Σ = 1.
        let per_subject = if spec.objective.aggregate == Aggregate::Expected && robust {
            subjects as f64
        } else {
            1.0
        };
        let (cases, limbs, force, own_drives) = subject_cases(spec, model, &posture_idx, &pw, population, per_subject)?;
        let (vars, devices) = compile_devices(spec, model, &posture_idx)?;
        let problem = Problem {
            model,
            spec,
            cases,
            vars,
            devices,
            limbs,
            subjects,
            aggregate: if robust || !spec.objective.aggregate.over_population() {
                spec.objective.aggregate
            } else {
                Aggregate::MeanSquare
            },
            sqrt_w: spec.objective.weights.iter().map(|w| w.sqrt()).collect(),
            force,
            drive: if own_drives {
                spec.scenario.drive.unit()
            } else {
                spec.scenario.drive.clone()
            },
        };
        problem.check_tremor()?;
        Ok(problem)
    }

    /// The objective with no intervention must be positive and finite: with no tremor there is nothing to
    /// plan, rank or compare (and every relative change would be 0/0).
    fn check_tremor(&self) -> Result<()> {
        let phi = self.evaluate_bare()?.objective;
        if !phi.is_finite() {
            return Err(Error::Numerical(format!(
                "{}: the predicted tremor with no intervention is not finite ({phi}) on model {}",
                self.spec.path.display(),
                self.model.name
            )));
        }
        if phi <= 0.0 {
            let location = match self.spec.scenario.drive.file() {
                Some(file) => Location::file(file.display().to_string()),
                None => Location::file(self.spec.path.display().to_string()),
            };
            return Err(Error::Invalid {
                location,
                message: "the drive produces no tremor in the objective's outputs: nothing to plan".into(),
            });
        }
        Ok(())
    }

    /// The scenario's posture numbers, in order.
    pub fn posture_ids(&self) -> Vec<usize> {
        let mut ids = Vec::new();
        for c in &self.cases {
            if !ids.contains(&c.posture_id) {
                ids.push(c.posture_id);
            }
        }
        ids
    }

    /// Impedance devices of one kind that act on the same DOF, in words: allowed (their effects add) but named
    /// in the report.
    pub fn shared_dofs(&self) -> Vec<String> {
        let mut out = Vec::new();
        for kind in ["damping", "stiffness"] {
            for (i, dof) in crate::dof::DOF_NAMES.iter().enumerate() {
                let names: Vec<&str> = self
                    .spec
                    .devices
                    .iter()
                    .filter(|d| d.kind_name() == kind && d.impedance().is_some_and(|x| x.dofs().contains(&i)))
                    .map(|d| d.name.as_str())
                    .collect();
                if names.len() > 1 {
                    out.push(format!(
                        "{dof} has {} devices of kind {kind} ({}); their effects add",
                        names.len(),
                        names.join(", ")
                    ));
                }
            }
        }
        out
    }

    /// Number of impedance variables.
    pub fn n_impedance(&self) -> usize {
        self.vars.len()
    }

    /// Number of outputs (7 or 3).
    pub fn n_outputs(&self) -> usize {
        self.sqrt_w.len()
    }

    /// The limb's I, D, K in a case with the devices at `x`, and the devices' frequency-dependent complex
    /// part ΔZ at ω (rad/s), if any.
    pub fn matrices(&self, case: usize, omega: f64, x: &[f64]) -> (Mat7, Mat7, Mat7, Option<CMat7>) {
        self.matrices_worn(case, omega, x, Worn::All)
    }

    /// [`Problem::matrices`] with only the devices `worn` on the limb.
    pub fn matrices_worn(&self, case: usize, omega: f64, x: &[f64], worn: Worn) -> (Mat7, Mat7, Mat7, Option<CMat7>) {
        let c = &self.cases[case];
        let limb = &self.limbs[c.limb];
        let posture = c.posture;
        let (mut i, mut d, mut k) = (limb.inertia, limb.damping, limb.stiffness);
        let mut extra: Option<CMat7> = None;
        for (n, dev) in self.devices.iter().enumerate() {
            if !worn.includes(n) {
                continue;
            }
            let a = dev.compiled.added(posture, omega, &x[dev.first..dev.first + dev.count]);
            i += a.inertia;
            d += a.damping;
            k += a.stiffness;
            if let Some(c) = a.complex {
                extra = Some(extra.map_or(c, |e| e + c));
            }
        }
        (i, d, k, extra)
    }

    /// Z(ω, x) of a case.
    pub fn impedance_at(&self, case: usize, x: &[f64]) -> CMat7 {
        let c = &self.cases[case];
        let w = omega(c.frequency_hz);
        let (i, d, k, extra) = self.matrices(case, w, x);
        let mut z = impedance(&i, &d, &k, w);
        if let Some(e) = extra {
            z += e;
        }
        z
    }

    /// Z⁻¹ and the rotation transfer matrix of a case at design `x`.
    ///
    /// Through the transfer kernel (tested against the exact LU solve to 1e-15 relative in `tests/it/transfer.rs`).
    pub fn response(&self, case: usize, x: &[f64]) -> Result<(CMat7, CMat7x50)> {
        self.response_worn(case, x, Worn::All)
    }

    /// [`Problem::response`] with only the devices `worn` on the limb ([`Worn::Nothing`]: the bare limb).
    pub fn response_worn(&self, case: usize, x: &[f64], worn: Worn) -> Result<(CMat7, CMat7x50)> {
        let c = &self.cases[case];
        let w = omega(c.frequency_hz);
        let (i, d, k, extra) = self.matrices_worn(case, w, x, worn);
        let label = match self.subjects {
            1 => self.model.postures[c.posture].label(),
            _ => format!("{} (subject {})", self.model.postures[c.posture].label(), c.subject),
        };
        let kernel = crate::transfer::TransferKernel::from_parts(label, &i, &d, &k, &self.limbs[c.limb].moment_arms);
        kernel.compliance_and_rotation(w, &self.force[case], extra.as_ref())
    }

    /// The output rows (7 DOF, or 3 hand axes) of a rotation transfer matrix.
    pub fn output_rows(&self, case: usize, g: &CMat7x50) -> Vec<Vec<Complex64>> {
        match &self.limbs[self.cases[case].limb].hand {
            None => (0..7).map(|i| g.row(i).iter().copied().collect()).collect(),
            Some(jv) => {
                let h = jv.map(|v| Complex64::new(v, 0.0)) * g;
                (0..3).map(|i| h.row(i).iter().copied().collect()).collect()
            }
        }
    }

    /// √(output weights), one per output (7 DOF or 3 hand axes).
    pub fn output_sqrt_weights(&self) -> &[f64] {
        &self.sqrt_w
    }

    /// The force response of a case (C h(ω), times the subject's own drive amplitudes when [`Problem::drive`]
    /// is the unit drive).
    pub fn force(&self, case: usize) -> &crate::dof::CVec50 {
        &self.force[case]
    }

    /// The devices' costs at `x` (those `worn`).
    pub fn cost(&self, x: &[f64], worn: Worn) -> f64 {
        self.vars
            .iter()
            .zip(x)
            .filter(|(v, _)| {
                let k = self.devices.iter().position(|d| d.device == v.device);
                k.is_some_and(|k| worn.includes(k))
            })
            .map(|(v, xv)| v.cost * xv)
            .sum()
    }

    /// Φ at impedance magnitudes `x` and drive scale factors `scale` (1 − r_j), plus device costs.
    pub fn evaluate(&self, x: &[f64], scale: &Vec50) -> Result<Evaluation> {
        self.evaluate_worn(x, scale, Worn::All)
    }

    /// Φ of the bare limb: no device, no drive reduction (the baseline every comparison starts from).
    pub fn evaluate_bare(&self) -> Result<Evaluation> {
        self.evaluate_worn(&self.inactive(), &Problem::no_reduction(), Worn::Nothing)
    }

    /// [`Problem::evaluate`] with only the devices `worn` on the limb (costs of the others excluded).
    pub fn evaluate_worn(&self, x: &[f64], scale: &Vec50, worn: Worn) -> Result<Evaluation> {
        let drive = &self.drive;
        let per_case: Vec<Result<Vec<(f64, f64)>>> = (0..self.cases.len())
            .into_par_iter()
            .map(|c| {
                let (_, g) = self.response_worn(c, x, worn)?;
                // ρ is linear in √w: compute it once with w = 1.
                Ok(self
                    .output_rows(c, &g)
                    .iter()
                    .enumerate()
                    .map(|(o, y)| {
                        let amplitude = amplitude_of(&residual(drive, 1.0, y, scale), 1.0);
                        (self.sqrt_w[o].powi(2) * amplitude * amplitude, amplitude)
                    })
                    .collect())
            })
            .collect();
        let mut amplitudes = Vec::with_capacity(self.cases.len());
        let mut items = Vec::new();
        for (c, r) in per_case.into_iter().enumerate() {
            let r = r?;
            let case = &self.cases[c];
            items.extend(r.iter().map(|(r2, _)| (case.subject, case.weight, *r2)));
            amplitudes.push(r.iter().map(|(_, a)| *a).collect());
        }
        let tremor = aggregate(items, self.aggregate, self.subjects);
        Ok(Evaluation {
            objective: tremor + self.cost(x, worn),
            tremor,
            amplitudes,
        })
    }

    /// Residual terms at (x, scale) with Jacobians with respect to the impedance variables and, for each muscle
    /// in `drive_muscles`, to its reduction r_j (∂/∂r_j = −∂/∂s_j). Variables are ordered impedance first.
    pub fn linearize(&self, x: &[f64], scale: &Vec50, drive_muscles: &[usize]) -> Result<Vec<Term>> {
        let drive = &self.drive;
        let blocks: Vec<Result<Vec<Term>>> = (0..self.cases.len())
            .into_par_iter()
            .map(|c| {
                let case = &self.cases[c];
                let (comp, g) = self.response(c, x)?;
                let rows = self.output_rows(c, &g);
                let d_rows: Vec<Vec<Vec<Complex64>>> = self
                    .transfer_derivatives(c, x, &comp, &g)
                    .iter()
                    .map(|dg| self.output_rows(c, dg))
                    .collect();
                let mut terms = Vec::with_capacity(rows.len());
                for (o, y) in rows.iter().enumerate() {
                    let sw = self.sqrt_w[o];
                    if sw == 0.0 {
                        continue;
                    }
                    let rho = residual(drive, sw, y, scale);
                    let mut jac: Vec<Vec<f64>> = d_rows
                        .iter()
                        .map(|dr| residual_derivative(drive, sw, y, &dr[o], scale))
                        .collect();
                    for &j in drive_muscles {
                        jac.push(residual_scale_derivative(drive, sw, y, j).iter().map(|v| -v).collect());
                    }
                    terms.push(Term {
                        group: case.subject,
                        weight: case.weight,
                        rho,
                        jac,
                    });
                }
                Ok(terms)
            })
            .collect();
        let mut out = Vec::new();
        for b in blocks {
            out.extend(b?);
        }
        Ok(out)
    }

    /// ∂G/∂x_k = −Z⁻¹ (∂ΔZ/∂x_k) G for every impedance variable, in a case, given Z⁻¹ and G at design `x`.
    pub fn transfer_derivatives(&self, case: usize, x: &[f64], compliance: &CMat7, g: &CMat7x50) -> Vec<CMat7x50> {
        let c = &self.cases[case];
        let w = omega(c.frequency_hz);
        let mut out = Vec::with_capacity(self.vars.len());
        for dev in &self.devices {
            let derivatives: Vec<Added> = dev
                .compiled
                .derivatives(c.posture, w, &x[dev.first..dev.first + dev.count]);
            out.extend(
                derivatives
                    .iter()
                    .map(|a| crate::sensitivity::transfer_derivative(compliance, &a.at(w), g)),
            );
        }
        out
    }

    /// The variable indices of each budget kind and the limit left for them (the budget minus fixed masses).
    pub fn budgets(&self) -> Vec<(Vec<usize>, f64, BudgetKind)> {
        let mut out = Vec::new();
        for kind in BudgetKind::ALL {
            let Some(limit) = self.spec.budget.limit(kind) else {
                continue;
            };
            let idx: Vec<usize> = (0..self.vars.len())
                .filter(|&k| self.vars[k].budget == Some(kind))
                .collect();
            let fixed: f64 = if kind == BudgetKind::Mass {
                self.spec.devices.iter().map(|d| d.fixed_mass_kg()).sum()
            } else {
                0.0
            };
            if !idx.is_empty() {
                out.push((idx, limit - fixed, kind));
            }
        }
        out
    }

    /// The devices worn but switched off: every magnitude (damping, mass, spin) at 0, every setting (an
    /// absorber's tuning and damping ratio) at its given value or the middle of its bounds. What remains is
    /// the devices' fixed parts ([`Problem::has_fixed_parts`]).
    pub fn inactive(&self) -> Vec<f64> {
        self.vars
            .iter()
            .map(|v| if v.magnitude { 0.0 } else { v.nominal() })
            .collect()
    }

    /// Whether compiled device `k` changes the limb when worn switched off (a gyroscope's flywheel and
    /// housing, an absorber's housing): its ΔZ at [`Problem::inactive`] is not zero in some case.
    pub fn device_has_fixed_parts(&self, k: usize) -> bool {
        let dev = &self.devices[k];
        let x = self.inactive();
        let xs = &x[dev.first..dev.first + dev.count];
        self.cases.iter().any(|c| {
            let w = omega(c.frequency_hz);
            let a = dev.compiled.added(c.posture, w, xs);
            a.at(w).iter().any(|v| v.norm() > 0.0)
        })
    }

    /// Whether any impedance device has fixed parts: then "worn, switched off" differs from the bare limb,
    /// and every comparison shows both.
    pub fn has_fixed_parts(&self) -> bool {
        (0..self.devices.len()).any(|k| self.device_has_fixed_parts(k))
    }

    /// The aggregation of the objective.
    pub fn aggregate(&self) -> Aggregate {
        self.aggregate
    }

    /// Scale factors with no drive reduction.
    pub fn no_reduction() -> Vec50 {
        Vec50::repeat(1.0)
    }
}

type Cases = (Vec<Case>, Vec<CaseLimb>, Vec<crate::dof::CVec50>, bool);

/// Every subject's (or the nominal model's) cases, limbs and force responses, and whether the subjects carry
/// their own drive amplitudes in them; case weights are the normalized posture weights divided by
/// `per_subject`.
fn subject_cases(
    spec: &Spec,
    model: &Model,
    posture_idx: &[usize],
    posture_weights: &[f64],
    population: Option<&crate::cohort::Population>,
    per_subject: f64,
) -> Result<Cases> {
    let freqs = &spec.scenario.frequencies_hz;
    let total: f64 = posture_weights.iter().sum::<f64>() * freqs.len() as f64;
    let hand_output = spec.objective.output == Output::Hand;
    let (mut cases, mut limbs, mut force) = (Vec::new(), Vec::new(), Vec::new());
    let mut own_drives = false;
    for s in 0..population.map_or(1, |p| p.subjects) {
        let subject = match population {
            Some(p) => p.subject_undescribed(model, s)?,
            None => crate::cohort::Subject::nominal(model, 0),
        };
        own_drives = subject.drive_amplitude.is_some();
        let chain = subject.chain(model)?;
        for (k, &p) in posture_idx.iter().enumerate() {
            let l = subject.limb(model, &model.postures[p], chain.as_ref());
            limbs.push(CaseLimb {
                inertia: l.inertia,
                damping: l.damping,
                stiffness: l.stiffness,
                moment_arms: l.moment_arms,
                hand: if hand_output { l.hand } else { None },
            });
            for &f in freqs {
                cases.push(Case {
                    posture: p,
                    posture_id: model.postures[p].id,
                    frequency_hz: f,
                    weight: posture_weights[k] / total / per_subject,
                    limb: limbs.len() - 1,
                    subject: s,
                });
                let f_s = subject.force(model, omega(f));
                // A subject's own amplitudes (within an inferred drive's intervals) ride on its force response;
                // the residuals then use the unit drive (the flag is the same for every subject).
                force.push(match &subject.drive_amplitude {
                    Some(a) => f_s.component_mul(&a.map(|v| Complex64::new(v, 0.0))),
                    None => f_s,
                });
            }
        }
    }
    Ok((cases, limbs, force, own_drives))
}

/// The scenario's postures as indices into `model.postures` (all when none are listed).
fn scenario_postures(spec: &Spec, model: &Model) -> Result<Vec<usize>> {
    if spec.scenario.postures.is_empty() {
        return Ok((0..model.postures.len()).collect());
    }
    spec.scenario
        .postures
        .iter()
        .map(|r| resolve_posture(model, r))
        .collect::<Result<_>>()
        .map_err(|e| e.located(spec.postures_location.clone()))
}

/// A robust design keeps every subject's residual terms in memory: refuse it, with the estimate, before
/// anything is allocated when they would not fit.
fn check_design_size(spec: &Spec, population: &crate::cohort::Population, n_cases: usize) -> Result<()> {
    let drive_vars: usize = spec
        .devices
        .iter()
        .filter_map(|d| d.drive())
        .map(|d| d.muscles.len())
        .sum();
    let impedance_vars: usize = spec.devices.iter().map(|d| d.variables().len()).sum();
    let outputs = spec.objective.weights.len() as u64;
    let per_term = 8 * 2 * crate::dof::N_MUSCLES as u64 * (1 + (impedance_vars + drive_vars) as u64);
    let bytes = (population.subjects as u64)
        .saturating_mul(n_cases as u64)
        .saturating_mul(outputs)
        .saturating_mul(per_term);
    if bytes > crate::cohort::MEMORY_LIMIT_BYTES {
        return Err(Error::TooLarge {
            what: format!("{}: robust design", spec.path.display()),
            size: format!(
                "{} subjects × {n_cases} cases × {outputs} outputs with {} variables",
                population.subjects,
                impedance_vars + drive_vars
            ),
            limit: format!("{} GiB of residual terms", crate::cohort::MEMORY_LIMIT_BYTES >> 30),
            estimate: Some(format!("about {:.1} GiB", bytes as f64 / (1u64 << 30) as f64)),
        });
    }
    Ok(())
}

/// Compiles the spec's impedance devices for the scenario's postures: their variables in device order, and
/// each device with where its variables sit.
fn compile_devices(
    spec: &Spec,
    model: &Model,
    posture_idx: &[usize],
) -> Result<(Vec<ImpedanceVar>, Vec<CompiledDevice>)> {
    let mut vars = Vec::new();
    let mut devices = Vec::new();
    for (d, device) in spec.devices.iter().enumerate() {
        let Some(impedance) = device.impedance() else {
            continue;
        };
        let variables = impedance.variables();
        if variables.is_empty() {
            continue;
        }
        let compiled = impedance
            .compile(model, posture_idx)
            .map_err(|message| Error::Invalid {
                location: device.location.clone(),
                message,
            })?;
        devices.push(CompiledDevice {
            device: d,
            first: vars.len(),
            count: variables.len(),
            compiled,
        });
        vars.extend(
            variables
                .into_iter()
                .map(|variable| ImpedanceVar { device: d, variable }),
        );
    }
    Ok((vars, devices))
}

/// The index (into `model.postures`) of a posture given by number or name; the error lists the valid ones.
pub fn resolve_posture(model: &Model, r: &PostureRef) -> Result<usize> {
    match r {
        PostureRef::Number(n) => model.posture_indices(&[*n]).map(|v| v[0]),
        PostureRef::Name(name) => model
            .postures
            .iter()
            .position(|p| p.name.as_deref() == Some(name.as_str()))
            .ok_or_else(|| Error::unknown("posture", name, model.postures.iter().map(|p| p.label()), None)),
    }
}
