//! Wearable sensors: the linearized sensor map H against the nonlinear kinematics, and synthetic patients
//! recorded by a simulated wrist watch (gyroscope and accelerometer on the forearm) and by a hand sensor,
//! mounting unknown, 10–30 dB SNR, time stamps jittered like the real watch file's, then inferred in 2.5–10 Hz
//! or below the accelerometer's second harmonic (as `infer` advises): how often
//! the intervals cover the planted amplitudes (a muscle's own interval, or its group's where the sensor
//! cannot separate it), and what each sensor can identify.

use crate::common;

use nalgebra::Matrix3;
use tremorplan::Model;
use tremorplan::dof::Vec7;
use tremorplan::inference::sensor::{SensorModel, SensorSite, identifiability, parse_mounting};
use tremorplan::inference::sensor_fit::{Mounting, SensorSetup};
use tremorplan::inference::sensor_run::{infer_sensor_with_band_rule, search_band};
use tremorplan::inference::sensor_simulate::{Jitter, reading, simulate_imu};
use tremorplan::inference::sensor_spectrum::{WindowSelection, sensor_spectrum};
use tremorplan::inference::simulate::{SimulationSettings, SyntheticPatient};
use tremorplan::inference::{Inference, InferenceSettings};
use tremorplan::recording::imu::{ImuChunk, ImuInfo, ImuSource};
use tremorplan::recording::resample::ResampleSettings;
use tremorplan::recording::spectrum::Band;

/// The posture every patient holds (tabulated posture 4, as the DOF study's first).
const POSTURE: usize = 3;

/// A chunk as an [`ImuSource`].
pub struct Mem {
    info: ImuInfo,
    chunk: Option<ImuChunk>,
}

impl Mem {
    pub fn new(chunk: ImuChunk, source: &str) -> Mem {
        Mem {
            info: ImuInfo {
                source: source.into(),
                rows: Some(chunk.len() as u64),
                has_accelerometer: chunk.acc.is_some(),
                has_quality: false,
                gyro_unit: tremorplan::recording::imu::GyroUnit::RadPerS,
                acc_unit: chunk
                    .acc
                    .is_some()
                    .then_some(tremorplan::recording::imu::AccUnit::MPerS2),
                ignored_channels: Vec::new(),
                start_iso8601: None,
            },
            chunk: Some(chunk),
        }
    }
}

impl ImuSource for Mem {
    fn info(&self) -> &ImuInfo {
        &self.info
    }
    fn next_chunk(&mut self, _max_rows: usize) -> tremorplan::Result<Option<ImuChunk>> {
        Ok(self.chunk.take())
    }
}

/// H of the gyroscope and accelerometer against the nonlinear kinematics: a 0.2° sinusoidal rotation of each
/// DOF at 6 Hz about posture 4, read through the exact forward kinematics at the peak of the motion's
/// velocity (gyroscope) and acceleration (accelerometer); the reading's change must equal H's prediction
/// to within the second-order terms (relative 2 %).
#[test]
fn sensor_map_matches_nonlinear_kinematics() {
    let model = common::default_model();
    let chain = model.chain.as_ref().unwrap();
    let q0 = model.postures[POSTURE].angles_rad;
    let mounting = parse_mounting("-y,+x,+z").unwrap();
    let f = 6.0;
    let w = 2.0 * std::f64::consts::PI * f;
    let amp = 0.2f64.to_radians();
    for site in SensorSite::ALL {
        let sensor = SensorModel::new(site, site.default_distance_m(chain), mounting, true);
        let h = sensor.map(chain, &q0, f).unwrap();
        let zero = Vec7::zeros();
        let (_, still) = reading(chain, &sensor, &q0, &zero, &zero).unwrap();
        for k in 0..7 {
            let e = Vec7::from_fn(|i, _| if i == k { 1.0 } else { 0.0 });
            // q = q0 + amp sin(ωt): at t = 0, q' = amp ω (gyroscope = Im H · amp); at ωt = π/2, q'' = −amp ω²
            // and the tilt is amp (accelerometer = Re H · amp).
            let (gyro, _) = reading(chain, &sensor, &q0, &(e * (amp * w)), &zero).unwrap();
            let (_, acc) = reading(chain, &sensor, &(q0 + e * amp), &zero, &(e * (-amp * w * w))).unwrap();
            for i in 0..3 {
                let (pg, pa) = (h[(i, k)].im * amp, h[(3 + i, k)].re * amp);
                let (mg, ma) = (gyro[i], acc[i] - still[i]);
                let scale_g = (0..3).map(|r| h[(r, k)].norm()).fold(0.0, f64::max) * amp;
                let scale_a = (3..6).map(|r| h[(r, k)].norm()).fold(0.0, f64::max) * amp;
                println!(
                    "{} DOF {k} axis {i}: gyro H {pg:.5} nonlinear {mg:.5}; acc H {pa:.5} nonlinear {ma:.5}",
                    site.name()
                );
                assert!((pg - mg).abs() <= 0.02 * scale_g + 1e-12, "gyro {pg} vs {mg}");
                assert!((pa - ma).abs() <= 0.02 * scale_a + 1e-9, "acc {pa} vs {ma}");
            }
        }
    }
}

/// A sensor off its segment's long axis by `o`: every joint that moves the segment adds `axis × (R o)` to the
/// point's velocity, so at 6 Hz the watch's FPS column of the accelerometer gains exactly −ω² (FPS axis × R o),
/// whose length is ω² |o| for an offset across the forearm (the FPS axis is the forearm's long axis); the
/// gyroscope and the wrist's columns (the forearm does not move with the wrist) do not change. The nonlinear
/// reading agrees with H for the offset sensor too (as in `sensor_map_matches_nonlinear_kinematics`).
#[test]
fn an_offset_sensor_sees_pronation_as_motion() {
    let model = common::default_model();
    let chain = model.chain.as_ref().unwrap();
    let q0 = model.postures[POSTURE].angles_rad;
    let f = 6.0;
    let w = 2.0 * std::f64::consts::PI * f;
    let on_axis = SensorModel::new(SensorSite::Forearm, 0.2, Matrix3::identity(), true);
    let offset = nalgebra::Vector3::new(-0.02, 0.0, 0.0);
    let off_axis = on_axis.with_offset(offset);
    let (h0, h1) = (
        on_axis.map(chain, &q0, f).unwrap(),
        off_axis.map(chain, &q0, f).unwrap(),
    );
    let fps = 4;
    let change: Vec<f64> = (3..6).map(|r| (h1[(r, fps)] - h0[(r, fps)]).norm()).collect();
    let length = change.iter().map(|c| c * c).sum::<f64>().sqrt();
    println!(
        "FPS column's accelerometer change {length:.4} m/s² per rad; ω² |o| = {:.4}",
        w * w * offset.norm()
    );
    assert!((length - w * w * offset.norm()).abs() < 1e-9 * w * w, "{length}");
    for k in 0..7 {
        for r in 0..3 {
            assert!((h1[(r, k)] - h0[(r, k)]).norm() < 1e-12, "gyroscope row {r} DOF {k}");
        }
    }
    for k in [5, 6] {
        for r in 0..6 {
            assert_eq!(h1[(r, k)].norm(), 0.0, "the wrist's DOF {k} moves a forearm sensor");
        }
    }
    // H against the nonlinear kinematics at the offset point (0.2° of FPS at 6 Hz, relative 2 %).
    let amp = 0.2f64.to_radians();
    let zero = Vec7::zeros();
    let e = Vec7::from_fn(|i, _| if i == fps { 1.0 } else { 0.0 });
    let (_, still) = reading(chain, &off_axis, &q0, &zero, &zero).unwrap();
    let (_, acc) = reading(chain, &off_axis, &(q0 + e * amp), &zero, &(e * (-amp * w * w))).unwrap();
    let scale = (3..6).map(|r| h1[(r, fps)].norm()).fold(0.0, f64::max) * amp;
    for i in 0..3 {
        let (predicted, measured) = (h1[(3 + i, fps)].re * amp, acc[i] - still[i]);
        println!("axis {i}: H {predicted:.5}, nonlinear {measured:.5}");
        assert!(
            (predicted - measured).abs() <= 0.02 * scale,
            "{predicted} vs {measured}"
        );
    }
}

/// What each sensor can see, from H: the watch (forearm, gyroscope + accelerometer) has rank 5 and cannot see
/// WFE or WRUD; a gyroscope alone on the forearm rank 3; the hand sensor rank 6 of 7, every DOF partly
/// visible, one combination of rotations invisible.
#[test]
fn what_each_sensor_can_identify() {
    let model = common::default_model();
    let chain = model.chain.as_ref().unwrap();
    let q0 = model.postures[POSTURE].angles_rad;
    let m = Matrix3::identity();
    let watch = identifiability(
        &SensorModel::new(SensorSite::Forearm, 0.25, m, true)
            .map(chain, &q0, 6.0)
            .unwrap(),
    );
    println!("watch: {watch:?}");
    assert_eq!(watch.rank, 5);
    assert_eq!(watch.invisible, vec!["WFE".to_string(), "WRUD".to_string()]);
    let gyro = identifiability(
        &SensorModel::new(SensorSite::Forearm, 0.25, m, false)
            .map(chain, &q0, 6.0)
            .unwrap(),
    );
    println!("watch gyroscope only: {gyro:?}");
    assert_eq!(gyro.rank, 3);
    let hand = identifiability(
        &SensorModel::new(SensorSite::Hand, 0.04, m, true)
            .map(chain, &q0, 6.0)
            .unwrap(),
    );
    println!("hand: {hand:?}");
    assert_eq!(hand.rank, 6);
    assert!(hand.invisible.is_empty());
    assert_eq!(hand.null_space.len(), 1);
}

fn settings() -> InferenceSettings {
    if infer_rule() {
        InferenceSettings::default()
    } else {
        InferenceSettings::default().with_band(Band::new(2.5, 10.0).unwrap())
    }
}

/// `TREMORPLAN_SENSOR_STUDY_BAND_RULE=infer`: `infer --sensor`'s default band (4–12 Hz, its spectra from 2 Hz,
/// its lower edge below a peak within 1 Hz of it; measured 98.5 % coverage for the watch and 98.0 % for the hand
/// sensor on 200 patients, against 96.0 % and 96.6 % with the lower edge fixed at 4 Hz) instead of the study's
/// own 2.5–10 Hz; in both the top ends below twice the measured peak less 1.5 Hz
/// (`infer_sensor_with_band_rule`).
fn infer_rule() -> bool {
    std::env::var("TREMORPLAN_SENSOR_STUDY_BAND_RULE").is_ok_and(|v| v == "infer")
}

#[derive(Debug, Default)]
struct Tally {
    patients: usize,
    planted: usize,
    covered_own: usize,
    covered: usize,
    psi_errors_deg: Vec<f64>,
    consistent_psi: Vec<usize>,
    group_sizes: Vec<usize>,
    bounded_planted: usize,
    band_cut: usize,
    band_top_cut: usize,
    band_lowered: usize,
}

/// Whether planted muscle `j` is covered: by its own interval, or by its group's for the group's combined
/// planted amplitude.
fn covered(fit: &Inference, truth: &[f64], j: usize) -> (bool, bool) {
    let m = &fit.muscles[j];
    let own = m.min_mvc <= truth[j] && truth[j] <= m.max_mvc;
    let group = m.group.is_some_and(|g| {
        let g = &fit.groups[g];
        let combined = g.indices.iter().map(|&k| truth[k] * truth[k]).sum::<f64>().sqrt();
        g.combined_min_mvc <= combined && combined <= g.combined_max_mvc
    });
    (own, own || group)
}

fn run(model: &Model, seeds: std::ops::Range<u64>, site: SensorSite) -> Tally {
    let chain = model.chain.as_ref().unwrap();
    let s = settings();
    let posture = model
        .posture_at(&format!("P{}", POSTURE + 1), model.postures[POSTURE].angles_rad)
        .unwrap();
    let sim = SimulationSettings::study();
    let distance = site.default_distance_m(chain);
    let mut t = Tally::default();
    for seed in seeds {
        let patient = SyntheticPatient::random(seed);
        // A mounting drawn per patient: any rotation (axis uniform on the sphere, angle uniform).
        let mut rng = tremorplan::rng::Rng::new(seed ^ 0xA11CE);
        let axis = nalgebra::Vector3::new(rng.normal(0.0, 1.0), rng.normal(0.0, 1.0), rng.normal(0.0, 1.0)).normalize();
        let truth_mounting =
            tremorplan::inference::sensor::rotation_about(&axis, 2.0 * std::f64::consts::PI * rng.uniform());
        let sensor = SensorModel::new(site, distance, truth_mounting, true);
        let chunk = simulate_imu(model, &posture, &patient, &sensor, &sim, Jitter::LikeVerilyWatch, 0).unwrap();
        let mut source = Mem::new(chunk, &format!("synthetic {} patient {seed}", site.name()));
        // infer's rule computes the default band's spectra from 2 Hz, where its lower edge may move
        let spectra_band = if infer_rule() {
            search_band(s.spectral.band).unwrap()
        } else {
            s.spectral.band
        };
        let spectrum = sensor_spectrum(
            &mut source,
            &ResampleSettings::default(),
            spectra_band,
            0.25,
            WindowSelection::All,
        )
        .unwrap();
        let setup = SensorSetup {
            site,
            distance_m: distance,
            offset_m: nalgebra::Vector3::zeros(),
            mounting: Mounting::Unknown,
        };
        // Both bands end below twice the measured peak, where the accelerometer records the tremor's second
        // harmonic (infer's rule: inference::sensor_run::infer_sensor_with_band_rule).
        let run = infer_sensor_with_band_rule(
            model,
            spectrum,
            &setup,
            &posture,
            &s,
            "all",
            true,
            "synthetic",
            &mut |_| {},
        )
        .unwrap();
        t.band_cut += usize::from(run.report.band_cut.is_some());
        t.band_top_cut += usize::from(run.report.band_cut.as_ref().is_some_and(|c| c.top_cut()));
        t.band_lowered += usize::from(run.report.band_cut.as_ref().is_some_and(|c| c.lowered()));
        let (fit, report) = (run.inference, run.report);
        let truth = patient.amplitudes();
        t.patients += 1;
        let fitted = nalgebra::Matrix3::from_fn(|i, j| report.mounting.mounting[i][j]);
        let err = (fitted.transpose() * truth_mounting).trace();
        t.psi_errors_deg
            .push(((err - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees());
        t.consistent_psi.push(report.mounting.consistent_psi_deg.len());
        for g in &fit.groups {
            t.group_sizes.push(g.indices.len());
        }
        for j in 0..truth.len() {
            if truth[j] > 0.0 {
                t.planted += 1;
                let (own, any) = covered(&fit, &truth, j);
                t.covered_own += own as usize;
                t.covered += any as usize;
                t.bounded_planted += fit.muscles[j].bounded as usize;
                if !any {
                    let m = &fit.muscles[j];
                    println!(
                        "{} seed {seed}: {} true {:.4} interval [{:.4}, {:.4}] fit {:.4} group {:?} (reduced chi2 {:.2}, mounting error {:.1} deg)",
                        site.name(),
                        m.muscle,
                        truth[j],
                        m.min_mvc,
                        m.max_mvc,
                        m.amplitude_mvc,
                        m.group.map(|g| &fit.groups[g].muscles),
                        fit.reduced_chi2,
                        t.psi_errors_deg.last().unwrap()
                    );
                }
            }
        }
        if t.patients % 10 == 0 {
            println!(
                "{} after {} patients: coverage {}/{} ({} by own interval)",
                site.name(),
                t.patients,
                t.covered,
                t.planted,
                t.covered_own
            );
        }
    }
    t
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
}

fn report(label: &str, t: &mut Tally) -> f64 {
    let coverage = t.covered as f64 / t.planted as f64;
    let mut sizes: Vec<f64> = t.group_sizes.iter().map(|&n| n as f64).collect();
    let mut consistent: Vec<f64> = t.consistent_psi.iter().map(|&n| n as f64).collect();
    println!(
        "{label}: {} patients, {} planted muscles: coverage {:.1} % ({}/{}) by own or group interval, {:.1} % ({}) by own \
         interval; planted muscles bounded below the cap {}/{}; groups per patient {:.1} (median size {}); mounting error \
         median {:.1} deg, above 10 deg in {} patients; median consistent mounting angles {}; band changed for \
         {} patients (its top below the harmonic for {}, its lower edge below the peak for {})",
        t.patients,
        t.planted,
        100.0 * coverage,
        t.covered,
        t.planted,
        100.0 * t.covered_own as f64 / t.planted as f64,
        t.covered_own,
        t.bounded_planted,
        t.planted,
        t.group_sizes.len() as f64 / t.patients as f64,
        median(&mut sizes),
        median(&mut t.psi_errors_deg),
        t.psi_errors_deg.iter().filter(|&&e| e > 10.0).count(),
        median(&mut consistent),
        t.band_cut,
        t.band_top_cut,
        t.band_lowered
    );
    coverage
}

/// The study: 200 patients per sensor, each planted muscle covered with probability ≥ 95 %.
const STUDY_PATIENTS: u64 = 200;

/// Patients per sensor: `TREMORPLAN_SENSOR_STUDY_PATIENTS` when set (200 is the study: about 20
/// CPU-minutes for both sensors), else 20 at full size (`TREMORPLAN_FULL_TESTS=1`: what `.ci/run` affords within
/// its 20 minutes) and 1 by default so that `cargo test` stays quick (the smaller runs are the study's first
/// patients).
fn patients() -> u64 {
    match std::env::var("TREMORPLAN_SENSOR_STUDY_PATIENTS")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        Some(n) => {
            println!("sensor study: {n} patients per sensor (TREMORPLAN_SENSOR_STUDY_PATIENTS)");
            n
        }
        None => common::sized("sensor study: patients per sensor", 20, 1),
    }
}

/// The coverage bound: 95 % (the issue's) for the study of 200 patients or more (measured 98.3 % for the watch and
/// 97.8 % for the hand sensor); for fewer, 95 % less three binomial standard deviations of the `n` planted
/// muscles (a run of the study's first patients cannot measure 95 % to better than that; at 20 patients, about
/// 60 planted muscles, the bound is about 86.6 %).
fn bound(n: usize) -> f64 {
    if patients() >= STUDY_PATIENTS {
        0.95
    } else {
        0.95 - 3.0 * (0.95 * 0.05 / n as f64).sqrt()
    }
}

#[test]
fn synthetic_patients_wrist_watch() {
    let model = common::default_model();
    let mut t = run(&model, 0..patients(), SensorSite::Forearm);
    let coverage = report("watch (forearm)", &mut t);
    let b = bound(t.planted);
    println!("watch: bound coverage >= {b:.3}");
    assert!(coverage >= b, "coverage {coverage} < {b}");
}

#[test]
fn synthetic_patients_hand_sensor() {
    let model = common::default_model();
    let mut t = run(&model, 0..patients(), SensorSite::Hand);
    let coverage = report("hand sensor", &mut t);
    let b = bound(t.planted);
    println!("hand: bound coverage >= {b:.3}");
    assert!(coverage >= b, "coverage {coverage} < {b}");
}
