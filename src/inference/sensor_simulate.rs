//! Synthetic inertial-sensor recordings: a synthetic patient's joint motion ([`super::simulate`], the
//! time-domain state-space model) seen by a gyroscope ± accelerometer on the forearm or the hand, through
//! the **nonlinear** kinematics of the chain at every sample (not the linearized map the fit uses), with
//! sensor noise, a mounting orientation and optionally non-uniform time stamps.
//!
//! At each sample time t the joint angles are `q₀ + q(t)`; the sensor's axes `R(t) = R_seg(q₀ + q(t)) M`;
//! the gyroscope reads `R(t)ᵀ J_ω(q) q'` and the accelerometer `R(t)ᵀ (a − g)` with
//! `a = J_v(q) q'' + (d/dt J_v) q'` (the last term by a central difference of `J_v` along q', step 1e-6 s)
//! and `g = (0, −9.80665, 0)` m/s². Values at a time between two fine steps of the simulation are linear
//! interpolations of the joint motion (fine step 1 ms by default: an error of `(ωh)²/8 ≈ 3·10⁻⁴` of the
//! signal at 8 Hz, far below the noise).
//!
//! **Noise.** White Gaussian noise per channel, the same variance on the three axes of a sensor:
//! `mean_i var(y_i) / 10^(snr_db/10)` over its axes (the tremor's variance, gravity's mean removed), so that
//! the patient's SNR is each sensor's.
//!
//! **Time stamps.** [`Jitter::LikeVerilyWatch`] draws each step as the real watch file's are distributed
//! (`../shared/recordings/ppp-verily-watch/raw`: 55 % 10.00 ms, 41 % 10.04 ms, 4 % uniform in 9.96–10.09 ms,
//! for a 100 Hz nominal rate; `data/SOURCES.md`), scaled by `100 Hz / rate`; values are taken at those
//! times, as a real sensor samples.

use nalgebra::{Matrix3, Vector3};

use super::sensor::SensorModel;
use super::simulate::{SimulationSettings, SyntheticPatient, joint_motion};
use crate::dof::{N_DOF, Vec7};
use crate::error::{Error, Result};
use crate::kinematics::Chain;
use crate::model::{Model, Posture};
use crate::recording::imu::{ImuChunk, STANDARD_GRAVITY};

/// The time stamps of a synthetic sensor recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Jitter {
    /// Uniform steps of `1 / rate`.
    None,
    /// Steps distributed as the Verily Study Watch file's (module docs).
    LikeVerilyWatch,
}

fn lerp(a: &[f64; N_DOF], b: &[f64; N_DOF], w: f64) -> Vec7 {
    Vec7::from_fn(|i, _| a[i] + w * (b[i] - a[i]))
}

/// The reading of `sensor` at joint angles `q` with velocities `qd` and accelerations `qdd`: (gyroscope
/// rad/s, specific force m/s²) in the sensor's axes, through the nonlinear kinematics.
pub fn reading(chain: &Chain, sensor: &SensorModel, q: &Vec7, qd: &Vec7, qdd: &Vec7) -> Result<([f64; 3], [f64; 3])> {
    let seg = sensor.site.segment();
    let local = sensor.local_point(chain)?;
    let (jv, jw) = chain.local_point_jacobian(q, seg, &local);
    let r: Matrix3<f64> = chain.segment_rotation(q, seg) * sensor.mounting;
    let w = jw * qd;
    let eps = 1e-6;
    let (jv_plus, _) = chain.local_point_jacobian(&(q + qd * eps), seg, &local);
    let (jv_minus, _) = chain.local_point_jacobian(&(q - qd * eps), seg, &local);
    let jdot_qd = (jv_plus - jv_minus) * qd / (2.0 * eps);
    let a = jv * qdd + jdot_qd;
    let g = Vector3::new(0.0, -STANDARD_GRAVITY, 0.0);
    let gyro = r.transpose() * w;
    let acc = r.transpose() * (a - g);
    Ok(([gyro.x, gyro.y, gyro.z], [acc.x, acc.y, acc.z]))
}

/// Simulates a sensor recording of `patient` in `posture` (module docs): `settings.duration_s` at
/// `settings.rate_hz` (`settings.dofs` is not used), realization `index`. With `sensor.accelerometer` false
/// the chunk has no accelerometer.
///
/// ```
/// use tremorplan::inference::sensor::{SensorModel, SensorSite};
/// use tremorplan::inference::sensor_simulate::{simulate_imu, Jitter};
/// use tremorplan::inference::simulate::{SimulationSettings, SyntheticPatient};
/// let model = tremorplan::Model::embedded_default()?;
/// let chain = model.chain.as_ref().unwrap();
/// let watch = SensorModel::new(SensorSite::Forearm, 0.25, nalgebra::Matrix3::identity(), true);
/// let p = SyntheticPatient::new(vec![(20, 0.1)], 5.0, 0.3, 30.0, 1);
/// let s = SimulationSettings { duration_s: 5.0, ..SimulationSettings::study() };
/// let chunk = simulate_imu(&model, &model.postures[3], &p, &watch, &s, Jitter::LikeVerilyWatch, 0)?;
/// assert!((chunk.len() as f64 - 500.0).abs() < 5.0);
/// let acc = chunk.acc.as_ref().unwrap();
/// let g = acc.iter().map(|a| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()).sum::<f64>() / acc.len() as f64;
/// assert!((g - 9.80665).abs() < 0.5, "{g}");
/// # Ok::<(), tremorplan::Error>(())
/// ```
pub fn simulate_imu(
    model: &Model,
    posture: &Posture,
    patient: &SyntheticPatient,
    sensor: &SensorModel,
    settings: &SimulationSettings,
    jitter: Jitter,
    index: u64,
) -> Result<ImuChunk> {
    let chain = model.chain.as_ref().ok_or_else(|| {
        Error::usage(
            "--model",
            "the model has no kinematic chain (kinematics.toml): a sensor needs one",
        )
    })?;
    let (motion, mut rng) = joint_motion(model, posture, patient, settings, index)?;
    let nominal = 1.0 / settings.rate_hz;
    let span = (motion.q.len() - 2) as f64 * motion.dt;
    let mut time_s = Vec::new();
    let mut t = 0.0;
    while t < span {
        time_s.push(t);
        let step = match jitter {
            Jitter::None => nominal,
            Jitter::LikeVerilyWatch => {
                let u = rng.uniform();
                let ms = if u < 0.55 {
                    10.0
                } else if u < 0.96 {
                    10.04
                } else {
                    9.96 + 0.13 * rng.uniform()
                };
                ms * 1e-3 * (100.0 * nominal)
            }
        };
        t += step;
    }
    let q0 = posture.angles_rad;
    let mut gyro = Vec::with_capacity(time_s.len());
    let mut acc = Vec::with_capacity(time_s.len());
    for &t in &time_s {
        let x = t / motion.dt;
        let k = (x.floor() as usize).min(motion.q.len() - 2);
        let w = x - k as f64;
        let q = q0 + lerp(&motion.q[k], &motion.q[k + 1], w);
        let qd = lerp(&motion.qd[k], &motion.qd[k + 1], w);
        let qdd = lerp(&motion.qdd[k], &motion.qdd[k + 1], w);
        let (g, a) = reading(chain, sensor, &q, &qd, &qdd)?;
        gyro.push(g);
        acc.push(a);
    }
    let factor = 10f64.powf(-patient.snr_db / 10.0);
    let sd = |v: &[[f64; 3]]| {
        let n = v.len() as f64;
        let var: f64 = (0..3)
            .map(|i| {
                let m = v.iter().map(|r| r[i]).sum::<f64>() / n;
                v.iter().map(|r| (r[i] - m).powi(2)).sum::<f64>() / n
            })
            .sum::<f64>()
            / 3.0;
        (var * factor).sqrt()
    };
    let (sg, sa) = (sd(&gyro), sd(&acc));
    for r in gyro.iter_mut() {
        for v in r.iter_mut() {
            *v += rng.normal(0.0, sg);
        }
    }
    for r in acc.iter_mut() {
        for v in r.iter_mut() {
            *v += rng.normal(0.0, sa);
        }
    }
    Ok(ImuChunk {
        first_row: 0,
        time_s,
        gyro,
        acc: sensor.accelerometer.then_some(acc),
        quality: None,
    })
}

/// An IMU CSV of a chunk (`time_s,gyro_x_rad_s,…[,acc_x_m_s2,…]`, units in the column names, header first),
/// the format [`crate::recording::imu::ImuCsvReader`] reads.
///
/// ```
/// use tremorplan::recording::imu::{CsvUnits, ImuCsvReader, ImuChunk, ImuSource};
/// let chunk = ImuChunk { time_s: vec![0.0, 0.01], gyro: vec![[0.1, 0.2, 0.3], [0.0, 0.0, 0.0]], ..Default::default() };
/// let csv = tremorplan::inference::sensor_simulate::imu_csv(&chunk);
/// let mut r = ImuCsvReader::new(csv.as_bytes(), "x.csv", CsvUnits::default())?;
/// assert_eq!(r.next_chunk(10)?.unwrap().gyro[0], [0.1, 0.2, 0.3]);
/// # Ok::<(), tremorplan::Error>(())
/// ```
pub fn imu_csv(chunk: &ImuChunk) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    out.push_str("time_s,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s");
    if chunk.acc.is_some() {
        out.push_str(",acc_x_m_s2,acc_y_m_s2,acc_z_m_s2");
    }
    out.push('\n');
    for i in 0..chunk.len() {
        let _ = write!(out, "{}", crate::output::fmt_num(chunk.time_s[i]));
        for v in chunk.gyro[i] {
            let _ = write!(out, ",{}", crate::output::fmt_num(v));
        }
        if let Some(a) = &chunk.acc {
            for v in a[i] {
                let _ = write!(out, ",{}", crate::output::fmt_num(v));
            }
        }
        out.push('\n');
    }
    out
}
