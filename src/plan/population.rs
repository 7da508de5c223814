//! A plan on a population: the same devices and drive reductions evaluated on every sampled subject
//! ([`crate::population`]), with the probability of benefit, quantiles of every output's change, the
//! probability that each output's tremor rises by more than the flag threshold, and the subjects where the
//! plan does most harm.
//!
//! For subject s, with its limb `Z_s(ω)` and force response `C_s h_s(ω)`, the plan's devices add the same
//! `ΔZ(ω, x)` as on the nominal model (device geometry and mass placement are not rescaled with the subject's
//! body: a brace is fitted to the patient, not to the population), and drive reductions scale the drive by
//! `s_j`. Each output's tremor power is the scenario's weighted mean over (posture, frequency) cases of
//! `|y|²` under the scenario's drive model, y the output's row of `P Z_s⁻¹ M_s diag(C_s h_s)`; the subject's
//! objective is the spec's (mean-square or worst-case) over the objective's outputs, devices' costs excluded.
//! Under random phases the power Σ_j w_j |y_j|² is evaluated as the quadratic form p Z_s⁻¹ Σ_τ Z_s⁻ᴴ pᵀ of
//! the subject's torque spectral matrix ([`crate::transfer::TorqueBasis`]): the same number, at half the
//! cost of the population run.
//! The change of an output is `after / before − 1`.

use num_complex::Complex64;
use rayon::prelude::*;
use serde::Serialize;

use super::device::Added;
use super::problem::Problem;
use super::spec::{Aggregate, Drive, Output};
use crate::dof::{Mat7x50, Vec50, DOF_NAMES, N_DOF, N_MUSCLES};
use crate::error::{Error, Result};
use crate::population::{Deviation, Population, Source};
use crate::propagation::omega;
use crate::transfer::{TorqueBasis, TransferKernel, MAX_PROJECTED};

/// One subject's tremor before and after the plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SubjectOutcome {
    /// Index in the population.
    pub index: usize,
    /// Objective (tremor part) with no intervention.
    pub before: f64,
    /// Objective (tremor part) with the plan.
    pub after: f64,
    /// Scenario-mean power of each objective output (rad² or m²), before and after.
    pub outputs: Vec<(f64, f64)>,
    /// Scenario-mean rotation power of each DOF (rad²), before and after.
    pub dofs: [(f64, f64); N_DOF],
}

impl SubjectOutcome {
    /// Relative change of the objective.
    pub fn change(&self) -> f64 {
        self.after / self.before - 1.0
    }
}

/// Per-muscle coefficients of a drive model with scale factors, precomputed so that the power of every
/// projected row is one pass over the muscles.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // two per plan, built once: boxing would only add an indirection
enum RowWeights {
    /// Uniform or inferred (random phases): (a_j s_j)²; power Σ_j (a_j s_j)² |y_j|².
    Power([f64; N_MUSCLES]),
    /// Measured: a_j s_j e^{iφ_j}; power |Σ_j y_j a_j s_j e^{iφ_j}|².
    Phasor([Complex64; N_MUSCLES]),
    /// Worst case (aligned phases): a_j s_j; power (Σ_j |y_j| a_j s_j)².
    Magnitude([f64; N_MUSCLES]),
}

impl RowWeights {
    fn new(drive: &Drive, scale: &Vec50) -> RowWeights {
        RowWeights::with_amplitude(drive, drive.amplitude(), scale)
    }

    /// The weights of `drive`'s model with amplitudes `a` (a subject's own) instead of its own.
    fn with_amplitude(drive: &Drive, a: &Vec50, scale: &Vec50) -> RowWeights {
        match drive {
            // Independent random phases (an inferred drive keeps that assumption).
            Drive::Uniform { .. } | Drive::Inferred { .. } => {
                RowWeights::Power(std::array::from_fn(|j| (a[j] * scale[j]).powi(2)))
            }
            Drive::Measured { phase_rad, .. } => RowWeights::Phasor(std::array::from_fn(|j| {
                Complex64::from_polar(a[j] * scale[j], phase_rad[j])
            })),
            Drive::WorstCase { .. } => RowWeights::Magnitude(std::array::from_fn(|j| a[j] * scale[j])),
        }
    }

    /// Tremor power of each of the `n` rows of `y` (muscle-major, `y[j * n + o]`).
    fn powers(&self, y: &[Complex64], n: usize) -> [f64; MAX_PROJECTED] {
        let mut out = [0.0; MAX_PROJECTED];
        match self {
            RowWeights::Power(w) => {
                for (j, row) in y.chunks_exact(n).enumerate() {
                    for (o, v) in row.iter().enumerate() {
                        out[o] += w[j] * v.norm_sqr();
                    }
                }
            }
            RowWeights::Phasor(c) => {
                let mut acc = [Complex64::new(0.0, 0.0); MAX_PROJECTED];
                for (j, row) in y.chunks_exact(n).enumerate() {
                    for (o, v) in row.iter().enumerate() {
                        acc[o] += v * c[j];
                    }
                }
                for o in 0..n {
                    out[o] = acc[o].norm_sqr();
                }
            }
            RowWeights::Magnitude(m) => {
                for (j, row) in y.chunks_exact(n).enumerate() {
                    for (o, v) in row.iter().enumerate() {
                        out[o] += m[j] * v.norm();
                    }
                }
                for v in out.iter_mut() {
                    *v *= *v;
                }
            }
        }
        out
    }
}

/// A plan ready for evaluation on subjects: the problem, the design, and each case's device ΔZ.
pub struct PlanOnPopulation<'a> {
    problem: &'a Problem<'a>,
    /// The drive's row weights with no reduction and with the plan's.
    weights: [RowWeights; 2],
    /// The plan's drive scale factors.
    scale: Vec50,
    /// ΔZ(ω, x) of the devices per case (None without impedance devices).
    added: Vec<Option<crate::dof::CMat7>>,
    /// Distinct postures of the scenario, with their cases.
    postures: Vec<(usize, Vec<usize>)>,
}

/// Bytes a population run keeps per subject (its outcome), for the memory check.
pub fn bytes_per_subject(problem: &Problem) -> u64 {
    (std::mem::size_of::<SubjectOutcome>() + 16 * problem.n_outputs() + 64) as u64
}

impl<'a> PlanOnPopulation<'a> {
    /// The plan at impedance magnitudes `x` and drive scale factors `scale` (1 − r_j), on a problem's nominal
    /// view ([`Problem::nominal`]; a problem compiled over a population is an error).
    pub fn new(problem: &'a Problem<'a>, x: &[f64], scale: &Vec50) -> Result<PlanOnPopulation<'a>> {
        if problem.is_population() {
            return Err(Error::Numerical(
                "a plan is evaluated on a population through the spec's nominal problem (Problem::nominal)".into(),
            ));
        }
        let added = problem
            .cases
            .iter()
            .map(|c| {
                if problem.devices.is_empty() {
                    return None;
                }
                let w = omega(c.frequency_hz);
                let mut sum = Added::default();
                for dev in &problem.devices {
                    sum.add_scaled(
                        &dev.compiled.added(c.posture, w, &x[dev.first..dev.first + dev.count]),
                        1.0,
                    );
                }
                Some(sum.at(w))
            })
            .collect();
        let mut postures: Vec<(usize, Vec<usize>)> = Vec::new();
        for (k, c) in problem.cases.iter().enumerate() {
            match postures.iter_mut().find(|(p, _)| *p == c.posture) {
                Some((_, cases)) => cases.push(k),
                None => postures.push((c.posture, vec![k])),
            }
        }
        let drive = &problem.spec.scenario.drive;
        Ok(PlanOnPopulation {
            problem,
            weights: [
                RowWeights::new(drive, &Vec50::repeat(1.0)),
                RowWeights::new(drive, scale),
            ],
            scale: *scale,
            added,
            postures,
        })
    }

    /// The outcome of subject `index` of `population`.
    pub fn subject(&self, population: &Population, index: usize) -> Result<SubjectOutcome> {
        let model = self.problem.model;
        let spec = self.problem.spec;
        let subject = population.subject_undescribed(model, index)?;
        let chain = subject.chain(model)?;
        let hand = spec.objective.output == Output::Hand;
        let n_out = self.problem.n_outputs();
        let mut outcome = SubjectOutcome {
            index,
            before: 0.0,
            after: 0.0,
            outputs: vec![(0.0, 0.0); n_out],
            dofs: [(0.0, 0.0); N_DOF],
        };
        let mut worst = (0.0f64, 0.0f64);
        // Rows for drives with phases (a random-phase drive needs none: its powers are quadratic forms).
        let mut buf = Vec::new();
        // A subject with its own drive amplitudes (drawn within an inferred drive's intervals) has its own weights.
        let own_weights = subject.drive_amplitude.as_ref().map(|a| {
            let drive = &self.problem.spec.scenario.drive;
            [
                RowWeights::with_amplitude(drive, a, &Vec50::repeat(1.0)),
                RowWeights::with_amplitude(drive, a, &self.scale),
            ]
        });
        let weights = own_weights.as_ref().unwrap_or(&self.weights);
        let mut basis = matches!(weights[0], RowWeights::Power(_)).then(|| TorqueBasis::new(&Mat7x50::zeros()));
        for (p, cases) in &self.postures {
            let posture = &model.postures[*p];
            let limb = subject.limb(model, posture, chain.as_ref());
            // Unlabelled (a label per posture and subject is an allocation each): a singular Z is reported below.
            let kernel = TransferKernel::from_parts(
                String::new(),
                &limb.inertia,
                &limb.damping,
                &limb.stiffness,
                &limb.moment_arms,
            );
            if let Some(basis) = basis.as_mut() {
                basis.set(&limb.moment_arms);
            }
            let mut rows = [[0.0; N_DOF]; N_DOF + 3];
            for (i, row) in rows.iter_mut().enumerate().take(N_DOF) {
                row[i] = 1.0;
            }
            if hand {
                let jac = limb.hand.ok_or_else(|| Error::ModelLacks {
                    model: model.name.clone(),
                    message: format!("has no hand Jacobian in posture {}", posture.label()),
                })?;
                for (r, row) in rows[N_DOF..].iter_mut().enumerate() {
                    *row = std::array::from_fn(|k| jac[(r, k)]);
                }
            }
            let n = if hand { N_DOF + 3 } else { N_DOF };
            let projection = &rows[..n];
            for &c in cases {
                let case = &self.problem.cases[c];
                let singular = |_| {
                    Error::Numerical(format!(
                        "subject {index}, posture {} at {} Hz: the impedance matrix Z(ω) is singular (an undamped mode resonates there)",
                        posture.label(),
                        case.frequency_hz
                    ))
                };
                let w = omega(case.frequency_hz);
                let force = subject.force(model, w);
                // Random phases: one torque spectral matrix per drive (shared when the plan reduces none).
                let covariances = match (weights, &basis) {
                    ([RowWeights::Power(a), RowWeights::Power(b)], Some(basis)) => {
                        let before = basis.covariance(&force, a);
                        let after = if a == b { before } else { basis.covariance(&force, b) };
                        Some([before, after])
                    }
                    _ => None,
                };
                // Before and after: with a device, one inversion and a low-rank update where ΔZ allows.
                let mut both = [[0.0; MAX_PROJECTED]; 2];
                match (&covariances, self.added[c].as_ref()) {
                    (Some(sigma), Some(extra)) => {
                        let [b, a] = &mut both;
                        kernel
                            .projected_powers_pair_into(w, [&sigma[0], &sigma[1]], extra, projection, [b, a])
                            .map_err(singular)?;
                    }
                    (Some(sigma), None) => {
                        for (k, powers) in both.iter_mut().enumerate() {
                            kernel
                                .projected_powers_into(w, &sigma[k], None, projection, powers)
                                .map_err(singular)?;
                        }
                    }
                    (None, _) => {
                        for (k, powers) in both.iter_mut().enumerate() {
                            let extra = if k == 1 { self.added[c].as_ref() } else { None };
                            buf.resize(n * N_MUSCLES, Complex64::new(0.0, 0.0));
                            kernel
                                .projected_into(w, &force, extra, projection, &mut buf)
                                .map_err(singular)?;
                            *powers = weights[k].powers(&buf[..n * N_MUSCLES], n);
                        }
                    }
                }
                for after in [false, true] {
                    let powers = both[usize::from(after)];
                    let power = |o: usize| powers[o];
                    let pick = |pair: &mut (f64, f64), v: f64| {
                        if after {
                            pair.1 += v
                        } else {
                            pair.0 += v
                        }
                    };
                    for (i, pair) in outcome.dofs.iter_mut().enumerate() {
                        pick(pair, case.weight * power(i));
                    }
                    let first = if hand { N_DOF } else { 0 };
                    for o in 0..n_out {
                        let v = power(first + o);
                        let weighted = spec.objective.weights[o] * v;
                        pick(&mut outcome.outputs[o], case.weight * v);
                        match spec.objective.aggregate {
                            Aggregate::WorstCase => {
                                let slot = if after { &mut worst.1 } else { &mut worst.0 };
                                *slot = slot.max(weighted.sqrt());
                            }
                            _ => {
                                let slot = if after { &mut outcome.after } else { &mut outcome.before };
                                *slot += case.weight * weighted;
                            }
                        }
                    }
                }
            }
        }
        if spec.objective.aggregate == Aggregate::WorstCase {
            (outcome.before, outcome.after) = worst;
        }
        if !(outcome.before.is_finite() && outcome.after.is_finite()) || outcome.before <= 0.0 {
            return Err(Error::Numerical(format!(
                "subject {index}: the predicted tremor is not finite and positive (before {}, after {})",
                outcome.before, outcome.after
            )));
        }
        Ok(outcome)
    }

    /// Every subject's outcome, in index order (the same on any number of threads).
    pub fn evaluate(
        &self,
        population: &Population,
        progress: &dyn crate::progress::Progress,
    ) -> Result<Vec<SubjectOutcome>> {
        population.validate(bytes_per_subject(self.problem))?;
        progress.begin(
            &format!("evaluating the plan on {} subjects", population.subjects),
            population.subjects as u64,
        );
        let out = (0..population.subjects)
            .into_par_iter()
            .map(|i| {
                let r = self.subject(population, i);
                progress.advance(1);
                r
            })
            .collect::<Result<Vec<_>>>();
        progress.finish();
        out
    }
}

/// A probability estimated from subjects, with its binomial standard error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Probability {
    /// Fraction of subjects.
    pub p: f64,
    /// √(p (1 − p) / N).
    pub se: f64,
}

impl Probability {
    /// The fraction of `flags` that are true.
    pub fn of(flags: impl Iterator<Item = bool>) -> Probability {
        let (mut k, mut n) = (0usize, 0usize);
        for f in flags {
            k += usize::from(f);
            n += 1;
        }
        let p = if n == 0 { 0.0 } else { k as f64 / n as f64 };
        Probability {
            p,
            se: if n == 0 { 0.0 } else { (p * (1.0 - p) / n as f64).sqrt() },
        }
    }
}

/// A quantile of a sample with a distribution-free standard error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quantile {
    /// Level q.
    pub level: f64,
    /// The sample quantile (type 7).
    pub value: f64,
    /// Standard error: half the width of the order-statistic 95 % interval (ranks N q ± 1.96 √(N q (1 − q)))
    /// divided by 1.96.
    pub se: f64,
}

/// Quantiles 5, 50 and 95 % of `values` (non-finite values are an error upstream).
pub fn quantiles(values: &mut [f64]) -> Vec<Quantile> {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    [0.05, 0.5, 0.95]
        .iter()
        .map(|&q| {
            let value = crate::stats::quantile_sorted(values, q).unwrap_or(f64::NAN);
            let half = 1.96 * (n as f64 * q * (1.0 - q)).sqrt();
            let centre = n as f64 * q;
            let lo = ((centre - half).floor().max(0.0) as usize).min(n.saturating_sub(1));
            let hi = ((centre + half).ceil() as usize).min(n.saturating_sub(1));
            Quantile {
                level: q,
                value,
                se: if n > 1 {
                    (values[hi] - values[lo]) / (2.0 * 1.96)
                } else {
                    f64::NAN
                },
            }
        })
        .collect()
}

/// One output's (or DOF's) change over the population.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutputSummary {
    /// Output label (`SFE`, hand `x`, ...).
    pub label: String,
    /// Quantiles of the relative change.
    pub change: Vec<Quantile>,
    /// Probability that its tremor power rises by more than the flag threshold.
    pub rise: Probability,
}

/// A subject where the plan does harm, and what made it different.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HarmedSubject {
    /// Index in the population (reproducible with the same seed).
    pub index: usize,
    /// Relative change of the objective.
    pub change: f64,
    /// The output (or DOF) that rises most, and by how much.
    pub worst_output: (String, f64),
    /// Its draws, most unusual first.
    pub deviations: Vec<Deviation>,
}

/// What the population says about a plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PopulationSummary {
    /// Number of subjects.
    pub subjects: usize,
    /// Seed.
    pub seed: u64,
    /// Variation sources, with their distributions and whether the spread is an assumption.
    pub sources: Vec<(Source, &'static str, bool)>,
    /// The flag threshold (relative rise).
    pub threshold: f64,
    /// Probability that the objective falls.
    pub benefit: Probability,
    /// Mean relative change of the objective.
    pub mean_change: f64,
    /// Quantiles of the objective's relative change.
    pub change: Vec<Quantile>,
    /// Per objective output.
    pub outputs: Vec<OutputSummary>,
    /// Per DOF (rotation).
    pub dofs: Vec<OutputSummary>,
    /// The subjects with the largest objective change (at most 5), if it rises.
    pub harmed: Vec<HarmedSubject>,
}

fn output_summary(label: String, pairs: Vec<(f64, f64)>, threshold: f64) -> OutputSummary {
    // An output with no tremor before (a DOF no muscle reaches) has no relative change.
    let mut changes: Vec<f64> = pairs.iter().filter(|p| p.0 > 0.0).map(|p| p.1 / p.0 - 1.0).collect();
    let rise = Probability::of(changes.iter().map(|&c| c > threshold));
    OutputSummary {
        label,
        change: quantiles(&mut changes),
        rise,
    }
}

/// Summarizes outcomes of `population` (from [`PlanOnPopulation::evaluate`]).
pub fn summarize(problem: &Problem, population: &Population, outcomes: &[SubjectOutcome]) -> Result<PopulationSummary> {
    let threshold = problem.spec.flags.relative_threshold;
    let labels = output_labels(problem);
    let outputs = (0..problem.n_outputs())
        .map(|o| {
            output_summary(
                labels[o].clone(),
                outcomes.iter().map(|s| s.outputs[o]).collect(),
                threshold,
            )
        })
        .collect();
    let dofs = (0..N_DOF)
        .map(|i| {
            output_summary(
                DOF_NAMES[i].to_string(),
                outcomes.iter().map(|s| s.dofs[i]).collect(),
                threshold,
            )
        })
        .collect();
    let mut changes: Vec<f64> = outcomes.iter().map(SubjectOutcome::change).collect();
    let mean_change = changes.iter().sum::<f64>() / changes.len().max(1) as f64;
    let benefit = Probability::of(changes.iter().map(|&c| c < 0.0));
    let mut order: Vec<usize> = (0..outcomes.len()).collect();
    order.sort_by(|&a, &b| outcomes[b].change().total_cmp(&outcomes[a].change()).then(a.cmp(&b)));
    let mut harmed = Vec::new();
    for &k in order.iter().take(5).filter(|&&k| outcomes[k].change() > 0.0) {
        let s = &outcomes[k];
        let mut deviations = population.subject(problem.model, s.index)?.deviations;
        deviations.sort_by(|a, b| b.excess().total_cmp(&a.excess()));
        let worst_output = s
            .outputs
            .iter()
            .enumerate()
            .map(|(o, p)| (labels[o].clone(), p.1 / p.0 - 1.0))
            .chain(
                s.dofs
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (DOF_NAMES[i].to_string(), p.1 / p.0 - 1.0)),
            )
            .filter(|(_, c)| c.is_finite())
            .fold((String::new(), f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
        harmed.push(HarmedSubject {
            index: s.index,
            change: s.change(),
            worst_output,
            deviations,
        });
    }
    Ok(PopulationSummary {
        subjects: population.subjects,
        seed: population.seed,
        sources: population
            .sources
            .iter()
            .map(|&s| (s, population.describe(s), s.assumed()))
            .collect(),
        threshold,
        benefit,
        mean_change,
        change: quantiles(&mut changes),
        outputs,
        dofs,
        harmed,
    })
}

/// Labels of the objective's outputs: the DOF names, or hand `x`, `y`, `z`.
pub fn output_labels(problem: &Problem) -> Vec<String> {
    match problem.spec.objective.output {
        Output::Hand => ["hand x", "hand y", "hand z"].map(String::from).to_vec(),
        _ => DOF_NAMES.iter().map(|s| s.to_string()).collect(),
    }
}

/// One design evaluated on a held-out population.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignOnPopulation {
    /// `nominal design` or `robust design (...)`.
    pub label: String,
    /// The devices in words.
    pub devices: String,
    /// Relative change of the objective on the nominal model.
    pub nominal_change: f64,
    /// The spec's population objective (expected or CVaR, costs included) over its design population.
    pub design_objective: f64,
    /// The same aggregate of the subjects' objectives (costs excluded) on the held-out population.
    pub held_out_objective: f64,
    /// Probability of benefit on the held-out population.
    pub benefit: Probability,
    /// Mean relative change there.
    pub mean_change: f64,
    /// Quantiles of the relative change there.
    pub change: Vec<Quantile>,
    /// The output or DOF most likely to rise by more than the flag threshold, with its probability.
    pub likeliest_rise: (String, Probability),
}

/// A nominal and a robust design compared on the same held-out population.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignComparison {
    /// The held-out population (the design population's sources, another seed, at least 1,000 subjects).
    pub population: Population,
    /// The held-out aggregate with no device.
    pub held_out_without: f64,
    /// The designs, nominal first.
    pub designs: Vec<DesignOnPopulation>,
}

/// The held-out population a robust design is checked on: the same sources, the next seed, and at least
/// 1,000 subjects (none of them the design's own).
pub fn held_out(design: &Population) -> Population {
    Population {
        subjects: design.subjects.max(1000),
        seed: design.seed.wrapping_add(1),
        sources: design.sources.clone(),
        drive_intervals: design.drive_intervals.clone(),
    }
}

/// A design to compare: label, impedance magnitudes, drive scale factors, devices in words.
pub type LabelledDesign = (String, Vec<f64>, Vec50, String);

/// Evaluates `designs` on `population` through the nominal view `nominal`, and on the design population
/// through `robust` (the spec compiled over its `[population]`).
pub fn compare_designs(
    robust: &Problem,
    nominal: &Problem,
    designs: &[LabelledDesign],
    population: &Population,
) -> Result<DesignComparison> {
    let aggregate_of = |mut values: Vec<f64>| match robust.aggregate() {
        super::spec::Aggregate::Cvar { alpha } => super::objective::cvar(&mut values, alpha),
        _ => values.iter().sum::<f64>() / values.len().max(1) as f64,
    };
    let none = vec![0.0; robust.n_impedance()];
    let before = nominal.evaluate(&none, &Problem::no_reduction())?.objective;
    let mut out = Vec::new();
    let mut held_out_without = f64::NAN;
    for (label, x, scale, devices) in designs {
        let on = PlanOnPopulation::new(nominal, x, scale)?;
        let outcomes = on.evaluate(population, &crate::progress::Silent)?;
        // Every design's "before" is the same subject without devices.
        if out.is_empty() {
            held_out_without = aggregate_of(outcomes.iter().map(|o| o.before).collect());
        }
        let s = summarize(nominal, population, &outcomes)?;
        let after = nominal.evaluate(x, scale)?.objective;
        let likeliest_rise = s.outputs.iter().chain(&s.dofs).map(|o| (o.label.clone(), o.rise)).fold(
            (String::new(), Probability { p: -1.0, se: 0.0 }),
            |a, b| if b.1.p > a.1.p { b } else { a },
        );
        out.push(DesignOnPopulation {
            label: label.clone(),
            devices: devices.clone(),
            nominal_change: after / before - 1.0,
            design_objective: robust.evaluate(x, scale)?.objective,
            held_out_objective: aggregate_of(outcomes.iter().map(|o| o.after).collect()),
            benefit: s.benefit,
            mean_change: s.mean_change,
            change: s.change,
            likeliest_rise,
        });
    }
    Ok(DesignComparison {
        population: population.clone(),
        held_out_without,
        designs: out,
    })
}

impl DesignComparison {
    /// A markdown section for report.md.
    pub fn markdown(&self, aggregate: &str, threshold: f64) -> String {
        let p = &self.population;
        let mut md = format!(
            "\n## Nominal and robust design on a held-out population\n\n{} subjects (seed {}, sources {}), none of \
             them among the design's. *Design objective*: the {aggregate}, over the design population (costs \
             included); *held out*: the same aggregate of the held-out subjects' objectives ({:.4e} with no device). \
             P(benefit), median and 95 %: the change of each held-out subject's objective.\n\n\
             | design | devices | nominal model | design objective | held out | P(benefit) | median | 95 % | likeliest rise > {:.0} % |\n\
             |---|---|---|---|---|---|---|---|---|\n",
            p.subjects,
            p.seed,
            p.sources.iter().map(|s| s.name()).collect::<Vec<_>>().join(", "),
            self.held_out_without,
            100.0 * threshold
        );
        for d in &self.designs {
            md.push_str(&format!(
                "| {} | {} | {:+.1} % | {:.4e} | {:.4e} | {:.1} % ± {:.1} | {:+.1} % | {:+.1} % ± {:.1} | {} {:.1} % |\n",
                d.label,
                d.devices,
                100.0 * d.nominal_change,
                d.design_objective,
                d.held_out_objective,
                100.0 * d.benefit.p,
                100.0 * d.benefit.se,
                100.0 * d.change[1].value,
                100.0 * d.change[2].value,
                100.0 * d.change[2].se,
                d.likeliest_rise.0,
                100.0 * d.likeliest_rise.1.p
            ));
        }
        md.push('\n');
        md
    }
}
