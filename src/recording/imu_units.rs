//! Is an inertial sensor's unit what the file (or the caller) says? The plausibility rule of the IMU readers.
//!
//! A gyroscope's or an accelerometer's unit is declared, never measured (column suffixes, `--gyro-units`,
//! `--acc-units`, a TSDF file's `units`), and a wrong declaration is silent in the numbers' format: deg/s
//! declared rad/s make every angular velocity 57.3 times too large, rad/s declared deg/s 57.3 times too
//! small, g declared m/s² every acceleration 9.81 times too small. Downstream it is not silent, only
//! misleading: `infer --sensor` then fits the recording at a reduced χ² of hundreds or thousands and names
//! muscles anyway (exit 0), and `tremor`'s thresholds in (deg/s)² label every window wrongly. So
//! [`UnitCheckedSource`] watches every raw sample as it streams past (no extra pass over the file) and, at
//! the end of the recording, refuses it when its numbers contradict the declared units by one of three
//! physical rules (each conclusive only with the evidence it states; otherwise it passes):
//!
//! - **Gravity's size** ([`Implausible::AccelerationScale`]): the mean of the accelerometer's norm |a| over
//!   every sample, which gravity dominates whatever the orientation (a worn sensor reads about 1 g on
//!   average: the PPP watch 0.956 g over 12 minutes of daily movement), is refused outside
//!   [1/[`ACC_SCALE_LIMIT`], [`ACC_SCALE_LIMIT`]] × 9.80665 m/s². The limit is √9.80665 ≈ 3.13, the geometric
//!   midpoint between the right unit and g read as m/s² (or m/s² read as g). A mean below a third of g also
//!   refuses an accelerometer with gravity removed ("linear acceleration"): the sensor model needs gravity.
//! - **The gyroscope against the accelerometer** ([`Implausible::GyroscopeScale`]), with an accelerometer:
//!   the direction of gravity in the sensor's axes turns as the sensor turns, u̇ = −ω × u. Over consecutive
//!   blocks of [`BLOCK_S`] (1 s) the change of the blocks' mean gravity direction is compared with the turn
//!   the gyroscope gives for it: the angular velocity integrated with a triangular weight over the two blocks
//!   (the same smoothing the blocks' means apply, so that the tremor's oscillation cancels in both), its
//!   component across gravity. With the declared units right the two agree within a factor of about 2
//!   (the PPP watch: the gyroscope's turn 1.11 times the accelerometer's); with deg/s and rad/s swapped they
//!   differ by 57.3. The ratio of their RMS over the blocks is refused beyond [`GYRO_RATIO_LIMIT`] (√57.3 ≈
//!   7.57) either way, when the larger of the two is at least [`MIN_TURN_DEG`] (5°) RMS: a sensor that hardly
//!   turned (a tremor recorded at one posture) gives no evidence and passes.
//! - **A wearable gyroscope's range** ([`Implausible::GyroscopeRange`]): an angular velocity above
//!   [`MAX_ANGULAR_VELOCITY_RAD_S`] (4000 deg/s, the largest full-scale range of the MEMS gyroscopes in
//!   wearables) cannot have been measured; with rad/s declared it is deg/s (the PPP watch's 791 deg/s
//!   maximum read as rad/s is 45,000 deg/s).
//!
//! What passes although wrong: rad/s declared deg/s, or deg/s declared rad/s below 4000 deg/s, in a
//! recording whose sensor turned less than 5° RMS per second (or that has no accelerometer). What is refused
//! although right: a sensor in free fall or spun more than a full turn per block on average, a gyroscope and
//! an accelerometer on different bodies. `UnitCheck::Trust` (`--trust-units`, Python `trust_units=True`)
//! reads every channel as declared. Measured on the PPP watch (`tests/it/imu_units.rs`): its true units pass,
//! and deg/s as rad/s, rad/s as deg/s, g as m/s² and m/s² as g are each refused. Sources: `data/SOURCES.md`
//! ("Sensor units").
//!
//! ```
//! use tremorplan::recording::imu::{ImuChunk, ImuInfo, AccUnit, GyroUnit};
//! use tremorplan::recording::imu_units::{Implausible, UnitEvidence};
//! let info = ImuInfo {
//!     source: "watch.csv".into(), rows: None, has_accelerometer: true, has_quality: false,
//!     gyro_unit: GyroUnit::RadPerS, acc_unit: Some(AccUnit::MPerS2), ignored_channels: vec![],
//!     start_iso8601: None,
//! };
//! // A sensor held still, its accelerometer in g but declared m/s².
//! let chunk = ImuChunk {
//!     time_s: (0..500).map(|n| n as f64 * 0.01).collect(),
//!     gyro: vec![[0.0; 3]; 500],
//!     acc: Some(vec![[0.0, 1.0, 0.0]; 500]),
//!     ..ImuChunk::default()
//! };
//! let mut evidence = UnitEvidence::new(&info);
//! evidence.observe(&chunk);
//! assert!(matches!(evidence.verdict(), Some(Implausible::AccelerationScale { .. })));
//! ```

use serde::Serialize;

use super::imu::{AccUnit, GyroUnit, ImuChunk, ImuInfo, ImuSource, STANDARD_GRAVITY};
use super::units::UnitCheck;
use crate::error::{Error, Location, Result};

/// The accelerometer's mean norm may be at most this factor from standard gravity either way: √9.80665, the
/// geometric midpoint between the right unit and g confused with m/s².
pub const ACC_SCALE_LIMIT: f64 = 3.131_557_121_039_195;

/// The gyroscope's turn across gravity may be at most this factor from the accelerometer's either way: √(180/π),
/// the geometric midpoint between the right unit and deg/s confused with rad/s.
pub const GYRO_RATIO_LIMIT: f64 = 7.569_397_566_060_481;

/// The comparison of gyroscope and accelerometer is evidence only when the larger of the two turns is at
/// least this RMS per block (degrees).
pub const MIN_TURN_DEG: f64 = 5.0;

/// The length of the blocks whose mean gravity directions are compared (s).
pub const BLOCK_S: f64 = 1.0;

/// A step between time stamps longer than this (s) is a gap: no block pair spans it.
pub const GAP_S: f64 = 0.25;

/// Blocks with fewer samples are not compared.
const MIN_BLOCK_SAMPLES: usize = 5;

/// The largest angular velocity a wearable's gyroscope measures (rad/s): 4000 deg/s, the largest selectable
/// full-scale range of MEMS gyroscopes (e.g. STMicroelectronics ISM330DHCX, application note AN5398).
pub const MAX_ANGULAR_VELOCITY_RAD_S: f64 = 4000.0 * std::f64::consts::PI / 180.0;

/// Why a recording's numbers contradict its declared units.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub enum Implausible {
    /// The accelerometer's mean norm is far from gravity's.
    AccelerationScale {
        /// The declared unit.
        declared: AccUnit,
        /// The mean of |a| over every sample, in the declared unit.
        mean_norm: f64,
        /// Samples with an acceleration.
        samples: u64,
    },
    /// The gyroscope turns the sensor far more or far less than the accelerometer's gravity does.
    GyroscopeScale {
        /// The declared unit.
        declared: GyroUnit,
        /// RMS over the block pairs of the change of the mean gravity direction (degrees).
        accelerometer_turn_deg: f64,
        /// RMS over the block pairs of the gyroscope's turn across gravity (degrees).
        gyroscope_turn_deg: f64,
        /// The block pairs compared.
        pairs: u64,
    },
    /// The sensor's model fits the recording far better with the gyroscope's numbers in the other unit
    /// (`infer --sensor`: [`crate::inference::sensor_run`]).
    GyroscopeFit {
        /// The declared unit.
        declared: GyroUnit,
        /// The fit's reduced χ² with the declared unit.
        declared_reduced_chi2: f64,
        /// The fit's reduced χ² with the other unit.
        other_reduced_chi2: f64,
    },
    /// An angular velocity beyond any wearable gyroscope's range.
    GyroscopeRange {
        /// The declared unit.
        declared: GyroUnit,
        /// The largest |ω| component, in the declared unit.
        value: f64,
        /// Its row (0-based).
        row: u64,
    },
}

impl Implausible {
    /// The message: what was found, what it means, the fix.
    pub fn message(&self) -> String {
        let trust = "--trust-units (Python: trust_units=True) reads the channels as declared";
        match self {
            Implausible::AccelerationScale {
                declared,
                mean_norm,
                samples,
            } => {
                let g_in_unit = STANDARD_GRAVITY / declared.to_m_per_s2();
                let ratio = mean_norm / g_in_unit;
                let (meaning, fix) = match declared {
                    AccUnit::MPerS2 if ratio < 1.0 => (
                        format!(
                            "a worn sensor reads gravity, about 9.81 m/s² on average whatever its orientation; {} m/s² \
                             is about 1 g: the numbers are in g",
                            short(*mean_norm)
                        ),
                        "declare them g (a CSV's column suffix acc_x_g or --acc-units g; a TSDF file's `units`); if gravity was removed from \
                         them (linear acceleration), the sensor model needs the accelerometer's raw output",
                    ),
                    AccUnit::G if ratio > 1.0 => (
                        format!(
                            "a worn sensor reads gravity, about 1 g on average whatever its orientation; {} g is \
                             about 9.81: the numbers are in m/s²",
                            short(*mean_norm)
                        ),
                        "declare them m/s² (a CSV's column suffix acc_x_m_s2 or --acc-units m/s2; a TSDF file's `units`)",
                    ),
                    _ => (
                        format!(
                            "a worn sensor reads gravity, about {} {} on average whatever its orientation",
                            short(g_in_unit),
                            declared.symbol()
                        ),
                        "check the accelerometer's unit; if gravity was removed from the numbers (linear \
                         acceleration), the sensor model needs the accelerometer's raw output",
                    ),
                };
                format!(
                    "the accelerometer's mean |a| over {samples} samples is {} {} as declared: {meaning}; {fix}; \
                     {trust}",
                    short(*mean_norm),
                    declared.symbol()
                )
            }
            Implausible::GyroscopeScale {
                declared,
                accelerometer_turn_deg,
                gyroscope_turn_deg,
                pairs,
            } => {
                let ratio = gyroscope_turn_deg / accelerometer_turn_deg;
                let found = format!(
                    "over {pairs} pairs of consecutive {}-s blocks, the direction of gravity in the sensor's axes \
                     turned by {}° RMS, while the gyroscope, read as {}, turns the sensor across gravity by {}° RMS \
                     ({} times as much; the same sensor's two channels agree within a factor of about 2)",
                    short(BLOCK_S),
                    short(*accelerometer_turn_deg),
                    declared.symbol(),
                    short(*gyroscope_turn_deg),
                    short(ratio)
                );
                let fix = match (declared, ratio > 1.0) {
                    (GyroUnit::RadPerS, true) => {
                        "the numbers are deg/s: declare them so (a CSV's column suffix gyro_x_deg_s or --gyro-units deg/s; \
                         a TSDF file's `units`)"
                    }
                    (GyroUnit::DegPerS, false) => {
                        "the numbers are rad/s: declare them so (a CSV's column suffix gyro_x_rad_s or --gyro-units rad/s; \
                         a TSDF file's `units`)"
                    }
                    _ => "check the gyroscope's unit, and that the gyroscope and the accelerometer are one sensor",
                };
                format!("{found}: {fix}; {trust}")
            }
            Implausible::GyroscopeFit {
                declared,
                declared_reduced_chi2,
                other_reduced_chi2,
            } => {
                let other = match declared {
                    GyroUnit::RadPerS => GyroUnit::DegPerS,
                    GyroUnit::DegPerS => GyroUnit::RadPerS,
                };
                let suffix = match other {
                    GyroUnit::DegPerS => "gyro_x_deg_s",
                    GyroUnit::RadPerS => "gyro_x_rad_s",
                };
                format!(
                    "the sensor's model fits the recording at a reduced χ² of {} with the gyroscope read as {} and of {} \
                     with its numbers read as {}: they are {}: declare them so (a CSV's column suffix {suffix} \
                     or --gyro-units {}; a TSDF file's `units`); {trust}",
                    short(*declared_reduced_chi2),
                    declared.symbol(),
                    short(*other_reduced_chi2),
                    other.symbol(),
                    other.symbol(),
                    other.symbol()
                )
            }
            Implausible::GyroscopeRange { declared, value, row } => {
                let fix = match declared {
                    GyroUnit::RadPerS => {
                        "the numbers are deg/s: declare them so (a CSV's column suffix gyro_x_deg_s or --gyro-units \
                         deg/s; a TSDF file's `units`)"
                    }
                    GyroUnit::DegPerS => "check the gyroscope's unit",
                };
                format!(
                    "row {row} (0-based): an angular velocity of {} {} ({} deg/s), beyond any wearable gyroscope's \
                     range (at most 4000 deg/s): {fix}; {trust}",
                    short(*value),
                    declared.symbol(),
                    short((value * declared.to_rad_per_s()).to_degrees())
                )
            }
        }
    }
}

/// Four significant digits, without trailing zeros.
fn short(v: f64) -> String {
    let text = crate::output::significant(v, 4);
    if text.contains('.') && !text.contains('e') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// One block's sums.
#[derive(Debug, Clone, Copy, Default)]
struct Block {
    index: i64,
    samples: usize,
    acc_sum: [f64; 3],
    /// ∫ω dt weighted by the time since the block's start over its length (rises 0 → 1).
    rising: [f64; 3],
    /// ∫ω dt weighted by the time to the block's end over its length (falls 1 → 0).
    falling: [f64; 3],
    broken: bool,
}

/// The evidence for the rule, gathered sample by sample (module docs).
#[derive(Debug, Clone)]
pub struct UnitEvidence {
    gyro_unit: GyroUnit,
    acc_unit: Option<AccUnit>,
    acc_norm_sum: f64,
    acc_samples: u64,
    largest: Option<(f64, u64)>,
    t0: Option<f64>,
    last_t: Option<f64>,
    block: Option<Block>,
    previous: Option<Block>,
    acc_turn_sq: f64,
    gyro_turn_sq: f64,
    pairs: u64,
}

impl UnitEvidence {
    /// No evidence yet, for a recording with `info`'s declared units.
    pub fn new(info: &ImuInfo) -> UnitEvidence {
        UnitEvidence {
            gyro_unit: info.gyro_unit,
            acc_unit: info.acc_unit,
            acc_norm_sum: 0.0,
            acc_samples: 0,
            largest: None,
            t0: None,
            last_t: None,
            block: None,
            previous: None,
            acc_turn_sq: 0.0,
            gyro_turn_sq: 0.0,
            pairs: 0,
        }
    }

    /// Adds a chunk's samples (SI units, time in order).
    pub fn observe(&mut self, chunk: &ImuChunk) {
        for i in 0..chunk.len() {
            let t = chunk.time_s[i];
            let w = chunk.gyro[i];
            for v in w {
                if v.abs() > self.largest.map_or(0.0, |(l, _)| l.abs()) {
                    self.largest = Some((v, chunk.first_row + i as u64));
                }
            }
            let Some(acc) = chunk.acc.as_ref().map(|a| a[i]) else {
                continue;
            };
            self.acc_norm_sum += norm(acc);
            self.acc_samples += 1;
            let t0 = *self.t0.get_or_insert(t);
            let index = ((t - t0) / BLOCK_S).floor() as i64;
            if self.block.is_some_and(|b| b.index != index) {
                self.close_block();
            }
            let dt = self.last_t.map(|p| t - p);
            self.last_t = Some(t);
            let block = self.block.get_or_insert(Block {
                index,
                ..Block::default()
            });
            block.samples += 1;
            for k in 0..3 {
                block.acc_sum[k] += acc[k];
            }
            match dt {
                Some(dt) if dt > 0.0 && dt <= GAP_S => {
                    let start = t0 + index as f64 * BLOCK_S;
                    let up = ((t - start) / BLOCK_S).clamp(0.0, 1.0);
                    for k in 0..3 {
                        block.rising[k] += w[k] * dt * up;
                        block.falling[k] += w[k] * dt * (1.0 - up);
                    }
                }
                Some(_) => block.broken = true,
                None => {}
            }
        }
    }

    fn close_block(&mut self) {
        let Some(block) = self.block.take() else { return };
        if let Some(prev) = self.previous {
            let usable = |b: &Block| b.samples >= MIN_BLOCK_SAMPLES && norm(b.acc_sum) > 0.0;
            if prev.index + 1 == block.index && usable(&prev) && usable(&block) && !prev.broken && !block.broken {
                let u0 = unit(prev.acc_sum);
                let u1 = unit(block.acc_sum);
                let mean = unit([u0[0] + u1[0], u0[1] + u1[1], u0[2] + u1[2]]);
                // The gyroscope's turn between the blocks' centres, with the blocks' own smoothing.
                let phi = [
                    prev.rising[0] + block.falling[0],
                    prev.rising[1] + block.falling[1],
                    prev.rising[2] + block.falling[2],
                ];
                let across = norm(cross(phi, mean));
                let dot = (u0[0] * u1[0] + u0[1] * u1[1] + u0[2] * u1[2]).clamp(-1.0, 1.0);
                let turned = dot.acos();
                self.acc_turn_sq += turned * turned;
                self.gyro_turn_sq += across * across;
                self.pairs += 1;
            }
        }
        self.previous = Some(block);
    }

    /// The rule's verdict on the evidence so far: `None` when nothing contradicts the declared units.
    pub fn verdict(&mut self) -> Option<Implausible> {
        self.close_block();
        if let Some((value, row)) = self.largest {
            if value.abs() > MAX_ANGULAR_VELOCITY_RAD_S {
                return Some(Implausible::GyroscopeRange {
                    declared: self.gyro_unit,
                    value: value / self.gyro_unit.to_rad_per_s(),
                    row,
                });
            }
        }
        if let (Some(declared), true) = (self.acc_unit, self.acc_samples > 0) {
            let mean = self.acc_norm_sum / self.acc_samples as f64;
            let ratio = mean / STANDARD_GRAVITY;
            if !(1.0 / ACC_SCALE_LIMIT..=ACC_SCALE_LIMIT).contains(&ratio) {
                return Some(Implausible::AccelerationScale {
                    declared,
                    mean_norm: mean / declared.to_m_per_s2(),
                    samples: self.acc_samples,
                });
            }
        }
        if self.pairs > 0 {
            let acc = (self.acc_turn_sq / self.pairs as f64).sqrt().to_degrees();
            let gyro = (self.gyro_turn_sq / self.pairs as f64).sqrt().to_degrees();
            let ratio = gyro / acc.max(f64::MIN_POSITIVE);
            let conclusive = acc.max(gyro) >= MIN_TURN_DEG;
            if conclusive && !(1.0 / GYRO_RATIO_LIMIT..=GYRO_RATIO_LIMIT).contains(&ratio) {
                return Some(Implausible::GyroscopeScale {
                    declared: self.gyro_unit,
                    accelerometer_turn_deg: acc,
                    gyroscope_turn_deg: gyro,
                    pairs: self.pairs,
                });
            }
        }
        None
    }

    /// The turns compared so far: (the accelerometer's, the gyroscope's) RMS in degrees and the pairs.
    pub fn turns(&self) -> (f64, f64, u64) {
        if self.pairs == 0 {
            return (0.0, 0.0, 0);
        }
        let n = self.pairs as f64;
        (
            (self.acc_turn_sq / n).sqrt().to_degrees(),
            (self.gyro_turn_sq / n).sqrt().to_degrees(),
            self.pairs,
        )
    }
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = norm(v);
    [v[0] / n, v[1] / n, v[2] / n]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// An [`ImuSource`] that checks its inner source's units as the samples pass (module docs): at the end of the
/// recording it returns the refusal instead of `None` when the numbers contradict the declared units.
pub struct UnitCheckedSource {
    inner: Box<dyn ImuSource>,
    evidence: Option<UnitEvidence>,
}

impl UnitCheckedSource {
    /// Wraps `inner`; with [`UnitCheck::Trust`] every sample passes unchecked.
    pub fn new(inner: Box<dyn ImuSource>, check: UnitCheck) -> UnitCheckedSource {
        let evidence = (check == UnitCheck::Plausibility).then(|| UnitEvidence::new(inner.info()));
        UnitCheckedSource { inner, evidence }
    }
}

impl ImuSource for UnitCheckedSource {
    fn info(&self) -> &ImuInfo {
        self.inner.info()
    }

    fn next_chunk(&mut self, max_rows: usize) -> Result<Option<ImuChunk>> {
        let chunk = self.inner.next_chunk(max_rows)?;
        let Some(evidence) = self.evidence.as_mut() else {
            return Ok(chunk);
        };
        match chunk {
            Some(c) => {
                evidence.observe(&c);
                Ok(Some(c))
            }
            None => match evidence.verdict() {
                Some(implausible) => Err(Error::Invalid {
                    location: Location::file(self.inner.info().source.clone()),
                    message: implausible.message(),
                }),
                None => Ok(None),
            },
        }
    }
}
