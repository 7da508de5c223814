//! Synthetic patients simulated in the time domain, then inferred: how often the intervals cover the planted
//! amplitudes, how often the largest inferred contributor is a planted muscle, and how wide the intervals
//! are, with all seven DOF recorded and with only FPS, WFE, WRUD (a hand-and-forearm IMU).

use crate::common;

use tremorplan::inference::simulate::{SimulationSettings, SyntheticPatient, simulate};
use tremorplan::inference::{InferenceSettings, Observation, infer};
use tremorplan::recording::spectrum::{Band, TremorOutcome, analyze};
use tremorplan::{Dof, Model};

/// The two postures every patient is recorded in (tabulated angles 4 and 5, away from the hanging arm where the elevation plane is undefined; moment arms from the surface, as
/// a recording's mean posture gets them).
const POSTURES: [usize; 2] = [3, 4];

/// The study's band: wide enough that a 4 Hz peak is not at its edge.
fn settings() -> InferenceSettings {
    InferenceSettings::default().with_band(Band::new(2.5, 10.0).unwrap())
}

#[derive(Debug, Default)]
struct Tally {
    planted: usize,
    covered: usize,
    patients: usize,
    top_planted: usize,
    top_muscle_planted: usize,
    top_unit_sizes: Vec<usize>,
    widths_planted: Vec<f64>,
    widths_all: Vec<f64>,
    unplanted_zero_covered: usize,
    unplanted: usize,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
}

fn run(model: &Model, seeds: std::ops::Range<u64>, dofs: &[Dof]) -> Tally {
    let s = settings();
    let sim = SimulationSettings::study().with_dofs(dofs);
    let mut t = Tally::default();
    for seed in seeds {
        let patient = SyntheticPatient::random(seed);
        let mut observations = Vec::new();
        for (k, &p) in POSTURES.iter().enumerate() {
            let posture = model
                .posture_at(&format!("P{}", p + 1), model.postures[p].angles_rad)
                .unwrap();
            let rec = simulate(model, &posture, &patient, &sim, k as u64).unwrap();
            let TremorOutcome::Tremor(spectrum) = analyze(&rec, &s.spectral).unwrap() else {
                panic!("seed {seed}: no tremor")
            };
            // Seven DOF: the posture is the recording's mean; fewer: the posture the patient was asked to hold.
            let fit_posture = if dofs.len() == 7 {
                tremorplan::inference::posture::operating_posture(
                    model,
                    &rec,
                    &tremorplan::inference::posture::PostureChoice::MeanAngles,
                )
                .unwrap()
            } else {
                posture
            };
            observations.push(Observation::from_spectrum(&spectrum, fit_posture).unwrap());
        }
        let fit = infer(model, &observations, &s).unwrap();
        let truth = patient.amplitudes();
        t.patients += 1;
        for (m, &true_mvc) in fit.muscles.iter().zip(&truth) {
            let width = m.max_mvc - m.min_mvc;
            t.widths_all.push(width);
            if true_mvc > 0.0 {
                t.planted += 1;
                let ok = m.min_mvc <= true_mvc && true_mvc <= m.max_mvc;
                t.covered += ok as usize;
                t.widths_planted.push(width);
                if !ok {
                    println!(
                        "seed {seed}: {} true {:.4} interval [{:.4}, {:.4}] fit {:.4} (reduced chi2 {:.2})",
                        m.muscle, true_mvc, m.min_mvc, m.max_mvc, m.amplitude_mvc, fit.reduced_chi2
                    );
                }
            } else {
                t.unplanted += 1;
                // 0 within the solver's tolerance (an interior point stops a hair above the bound).
                t.unplanted_zero_covered += (m.min_mvc < 1e-3) as usize;
            }
        }
        // The largest contributor as the recordings can name it: a muscle, or a group of muscles they cannot
        // tell apart (see Inference::largest_contributing_unit); the unit's size is reported with the rate.
        let unit = fit.largest_contributing_unit().unwrap_or_default();
        t.top_unit_sizes.push(unit.len());
        if unit.iter().any(|&j| truth[j] > 0.0) {
            t.top_planted += 1;
        } else {
            println!(
                "seed {seed}: largest contributor {:?} not planted (largest single muscle {:?}; planted {:?})",
                unit.iter().map(|&j| &fit.muscles[j].muscle).collect::<Vec<_>>(),
                fit.largest_contributor().map(|j| &fit.muscles[j].muscle),
                patient.active
            );
        }
        t.top_muscle_planted += fit.largest_contributor().is_some_and(|j| truth[j] > 0.0) as usize;
    }
    t
}

fn report(label: &str, t: &mut Tally) -> (f64, f64) {
    let coverage = t.covered as f64 / t.planted as f64;
    let top = t.top_planted as f64 / t.patients as f64;
    println!(
        "{label}: {} patients, {} planted muscles: coverage {:.1} % ({}/{}), largest contributor planted {:.1} % ({}/{}), \
         (a single muscle in {}, a group of at most {} muscles otherwise; the largest single muscle planted in {}/{}), \
         median interval width {:.4} MVC (planted) / {:.4} MVC (all muscles); unplanted muscles whose interval reaches 0 (< 0.001 MVC): {:.1} %",
        t.patients,
        t.planted,
        100.0 * coverage,
        t.covered,
        t.planted,
        100.0 * top,
        t.top_planted,
        t.patients,
        t.top_unit_sizes.iter().filter(|&&n| n == 1).count(),
        t.top_unit_sizes.iter().max().copied().unwrap_or(0),
        t.top_muscle_planted,
        t.patients,
        median(&mut t.widths_planted),
        median(&mut t.widths_all),
        100.0 * t.unplanted_zero_covered as f64 / t.unplanted as f64
    );
    (coverage, top)
}

/// Patients per DOF set: `TREMORPLAN_STUDY_PATIENTS` if set (the README's study: 200), else 40 at full size
/// (`TREMORPLAN_FULL_TESTS=1`, as `.ci/run` runs it) and 4 by default so that `cargo test` stays quick (the
/// smoke patients are the full run's first ones: the seeds are 0, 1, 2, ...).
fn patients() -> u64 {
    match std::env::var("TREMORPLAN_STUDY_PATIENTS")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        Some(n) => n,
        None => common::sized("inference study: patients per DOF set", 40, 4),
    }
}

/// The lower bound a measured proportion must reach: what the full 200-patient study measured (`p`, from the
/// README) less three binomial standard deviations for `n` trials, so that the bound loosens with a smaller
/// run rather than failing by chance (and tightens with a larger one).
fn lower_bound(p: f64, n: usize) -> f64 {
    p - 3.0 * (p * (1.0 - p) / n as f64).sqrt().max(0.5 / n as f64)
}

/// All seven DOF recorded, the operating posture each recording's mean angles. Bounds ([`lower_bound`]): what
/// the study measures (see the README's numbers for the full 200 patients: coverage 98.3 %, largest
/// contributor 99.5 %) less three binomial standard deviations for this run's planted muscles and patients
/// (40 patients, about 120 planted muscles: 3.6 and 3.4 points).
#[test]
fn synthetic_patients_seven_dof() {
    let model = Model::embedded_default().unwrap();
    let all: Vec<Dof> = (0..7).map(Dof::from_index).collect();
    let mut t = run(&model, 0..patients(), &all);
    let (coverage, top) = report("7 DOF", &mut t);
    let (min_coverage, min_top) = (lower_bound(0.983, t.planted), lower_bound(0.995, t.patients));
    println!("7 DOF: bounds coverage >= {min_coverage:.3}, largest contributor planted >= {min_top:.3}");
    assert!(coverage >= min_coverage, "coverage {coverage} < {min_coverage}");
    assert!(top >= min_top, "largest contributor planted {top} < {min_top}");
}

/// Only FPS, WFE and WRUD recorded (a hand-and-forearm sensor), at the posture the patient was asked to hold.
/// Bounds as for seven DOF (the study: coverage 98.2 %, largest contributor 97.5 %).
#[test]
fn synthetic_patients_forearm_and_wrist_only() {
    let model = Model::embedded_default().unwrap();
    let mut t = run(&model, 0..patients(), &[Dof::Fps, Dof::Wfe, Dof::Wrud]);
    let (coverage, top) = report("FPS, WFE, WRUD", &mut t);
    let (min_coverage, min_top) = (lower_bound(0.982, t.planted), lower_bound(0.975, t.patients));
    println!("FPS, WFE, WRUD: bounds coverage >= {min_coverage:.3}, largest contributor planted >= {min_top:.3}");
    assert!(coverage >= min_coverage, "coverage {coverage} < {min_coverage}");
    assert!(top >= min_top, "largest contributor planted {top} < {min_top}");
}
