//! Is a file's angle unit what the file (or the caller) says? The plausibility rule of the readers.
//!
//! A recording's unit is declared, never measured: a DOF CSV's by the caller (`--units deg|rad`, degrees by
//! default), an OpenSim file's by its header (`inDegrees=yes|no`). A wrong declaration is silent in the
//! numbers' format but loud in their size, because joint angles and tremors have physiological ranges. The
//! readers ([`super::read`]) refuse a file whose numbers contradict the declared unit, by this rule, applied
//! to the kept channels in the file's own numbers (before conversion to radians):
//!
//! - **Declared degrees, refused as radians** ([`Implausible::RadiansAsDegrees`]) when *both*
//!   1. every angle of the file lies within ±π (3.1416) — read as radians, each is a possible joint angle
//!      ([`MAX_JOINT_ANGLE_RAD`]: no joint of the arm is more than half a turn from its zero); read as
//!      degrees, every recorded joint stays within 3.14° of its zero for the whole recording, **the
//!      physiological floor**: a joint held away from its zero (every posture of Baker et al. 2025, Table 2,
//!      has a joint at 45° or more) puts the file beyond it; and
//!   2. no channel's RMS about its mean exceeds [`MAX_TREMOR_RMS_RAD`] (0.349, i.e. 20° read as radians) —
//!      read as radians, the file is a possible tremor recording. (A wrist-only file of a 2° tremor about
//!      0° is degrees by this clause: as radians it would be a 115° tremor.)
//!
//!   Radians read as degrees fit a posture near 0° at every joint and infer every drive about 57× too small.
//! - **Declared radians, refused as degrees** ([`Implausible::DegreesAsRadians`]) when some channel's RMS
//!   about its mean exceeds [`MAX_TREMOR_RMS_RAD`] (20°): a joint moving that much is no tremor about a
//!   posture, while the same numbers in degrees are an ordinary one. (Beyond ±[`super::MAX_ANGLE_RAD`], one
//!   turn, radians are refused sample by sample before this rule.) Degrees read as radians infer every
//!   drive about 57× too large.
//!
//! What passes although wrong: radians declared as degrees with a channel moving more than 20° RMS (no
//! postural tremor recording in either unit; 1 % of the tool's synthetic patients), and degrees declared as
//! radians whose every joint stays within 6.28° of zero with at most 0.35° RMS of motion (a small tremor of
//! relative angles); for the latter, `infer` warns only where the 57-fold drive exceeds 2/π MVC
//! ([`crate::inference::warnings`]), which a tremor of at most 20° RMS as radians often does not reach.
//! What is refused although right: a file truly in degrees whose every joint stays within 3.14° of zero with
//! at most 0.35° RMS of motion (a small tremor at a neutral wrist, recorded alone, or angles with the mean
//! removed), and a file truly in radians of a joint moving more than 20° RMS (a movement, not a posture
//! hold). [`UnitCheck::Trust`] (`--trust-units`) reads either as declared.
//!
//! Sources: the ±π bound from the normal ranges of motion of the American Academy of Orthopaedic Surgeons
//! (shoulder flexion and abduction 180°, the largest; elbow flexion 150°, pronation and supination 80°, wrist
//! flexion 80° and extension 70°: Norkin & White, *Measurement of Joint Motion: A Guide to Goniometry*,
//! F.A. Davis, Table A.1); the 20° RMS ceiling from Baker et al. 2025 (doi:10.5334/tohm.949, note 1): even
//! subjects with severe essential tremor had mean joint tremor amplitudes of only 0.5–2.5° (min to max over a
//! 30 s trial), so 20° RMS (a 57° peak-to-peak sinusoid) is more than 20 times the largest; it is set that
//! high so that the tool's synthetic patients, which are larger than measured tremors, stay below it (198 of
//! 200 recordings, 100 `SyntheticPatient::random` patients, seeds 0–99, in postures 4 and 5, as the inference
//! study simulates them: largest channel RMS median 2.1°, 99th percentile 14.9°, largest 33°). See
//! `data/SOURCES.md`.
//!
//! ```
//! use tremorplan::recording::units::{check, Implausible};
//! use tremorplan::recording::AngleUnit;
//! // A wrist held at 0.3 rad with a 0.02 rad tremor, declared degrees: refused.
//! let wfe: Vec<f64> = (0..500).map(|n| 0.3 + 0.02 * (n as f64 * 0.37).sin()).collect();
//! assert!(matches!(check(&[&wfe], AngleUnit::Degree), Some(Implausible::RadiansAsDegrees { .. })));
//! // The same numbers declared radians: fine.
//! assert_eq!(check(&[&wfe], AngleUnit::Radian), None);
//! // A 2° tremor about 0° in degrees: fine as degrees (as radians it would be a 115° tremor) ...
//! let deg: Vec<f64> = (0..500).map(|n| 2.0 * (n as f64 * 0.37).sin()).collect();
//! assert_eq!(check(&[&deg], AngleUnit::Degree), None);
//! // ... and refused as radians.
//! assert!(matches!(check(&[&deg], AngleUnit::Radian), Some(Implausible::DegreesAsRadians { .. })));
//! ```

use serde::Serialize;

use super::AngleUnit;

/// The largest |joint angle| that radians can plausibly hold: π, half a turn. No joint of the arm is farther
/// from its zero (the largest normal ranges are shoulder flexion and abduction, 180°; AAOS values in Norkin &
/// White, Table A.1). In degrees this is the floor of the rule: a file declared in degrees whose every angle
/// is within ±π keeps every joint within 3.14° of zero.
pub const MAX_JOINT_ANGLE_RAD: f64 = std::f64::consts::PI;

/// The largest RMS motion of one joint about its mean (rad) in a tremor recording of a posture: 20°. More
/// than 20 times the largest mean tremor range (0.5–2.5°, min to max over 30 s) of subjects with severe
/// essential tremor (Baker et al. 2025, note 1), and above 99 % of the tool's synthetic patients.
pub const MAX_TREMOR_RMS_RAD: f64 = 20.0 * std::f64::consts::PI / 180.0;

/// Whether a reader checks that a file's angles are plausible in their declared unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, schemars::JsonSchema)]
pub enum UnitCheck {
    /// Refuse angles implausible in the declared unit (the rule of this module). The default.
    #[default]
    Plausibility,
    /// Take the declared unit as given (`--trust-units`); angles beyond one turn are still refused.
    Trust,
}

impl UnitCheck {
    /// The check for a caller's `--trust-units` flag (Python `trust_units`): [`UnitCheck::Trust`] when set.
    ///
    /// ```
    /// use tremorplan::recording::units::UnitCheck;
    /// assert_eq!(UnitCheck::from_trust_units(true), UnitCheck::Trust);
    /// assert_eq!(UnitCheck::from_trust_units(false), UnitCheck::Plausibility);
    /// ```
    pub fn from_trust_units(trust_units: bool) -> UnitCheck {
        if trust_units {
            UnitCheck::Trust
        } else {
            UnitCheck::Plausibility
        }
    }
}

/// How one channel's samples spread, in the file's own numbers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Spread {
    /// The sample of largest magnitude (signed).
    pub largest: f64,
    /// Its index (0-based).
    pub largest_index: usize,
    /// The root mean square about the mean (population standard deviation).
    pub rms: f64,
}

impl Spread {
    /// The spread of `samples` (at least one).
    ///
    /// ```
    /// let s = tremorplan::recording::units::Spread::of(&[1.0, -3.0, 2.0]);
    /// assert_eq!((s.largest, s.largest_index), (-3.0, 1));
    /// assert!((s.rms - (14.0f64 / 3.0).sqrt()).abs() < 1e-12);
    /// ```
    pub fn of(samples: &[f64]) -> Spread {
        let n = samples.len().max(1) as f64;
        let mean = samples.iter().sum::<f64>() / n;
        let rms = (samples.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt();
        let (largest_index, largest) =
            samples.iter().copied().enumerate().fold(
                (0, 0.0f64),
                |(k, m), (i, v)| if v.abs() > m.abs() { (i, v) } else { (k, m) },
            );
        Spread {
            largest,
            largest_index,
            rms,
        }
    }

    /// This spread with every sample multiplied by `factor` > 0 (from radians back to a file's numbers).
    ///
    /// ```
    /// let s = tremorplan::recording::units::Spread::of(&[0.0, 2.0]).scaled(0.5);
    /// assert_eq!((s.largest, s.rms), (1.0, 0.5));
    /// ```
    pub fn scaled(self, factor: f64) -> Spread {
        Spread {
            largest: self.largest * factor,
            rms: self.rms * factor,
            ..self
        }
    }
}

/// Why a file's numbers contradict its declared unit (channels and samples 0-based, values in the file's
/// numbers).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub enum Implausible {
    /// Declared degrees, but every number is within ±[`MAX_JOINT_ANGLE_RAD`] and no channel's RMS exceeds
    /// [`MAX_TREMOR_RMS_RAD`]: radians.
    RadiansAsDegrees {
        /// The channel holding the largest |number|.
        channel: usize,
        /// Its sample.
        sample: usize,
        /// That number.
        largest: f64,
        /// The channel of largest RMS.
        rms_channel: usize,
        /// Its RMS about its mean.
        rms: f64,
    },
    /// Declared radians, but this channel's RMS about its mean exceeds [`MAX_TREMOR_RMS_RAD`]: degrees.
    DegreesAsRadians {
        /// The channel.
        channel: usize,
        /// Its RMS about its mean (rad as declared).
        rms: f64,
    },
}

/// The rule of this module on `channels` (each the samples of one kept channel, in the file's own numbers,
/// at least one sample each) declared in `declared`; `None` if they are plausible in it.
pub fn check(channels: &[&[f64]], declared: AngleUnit) -> Option<Implausible> {
    let spreads: Vec<Spread> = channels.iter().map(|c| Spread::of(c)).collect();
    check_spreads(&spreads, declared)
}

/// [`check`] on the channels' spreads (in the file's own numbers).
pub fn check_spreads(spreads: &[Spread], declared: AngleUnit) -> Option<Implausible> {
    let (rms_channel, rms) = spreads
        .iter()
        .enumerate()
        .map(|(k, s)| (k, s.rms))
        .fold((0, 0.0f64), |best, x| if x.1 > best.1 { x } else { best });
    match declared {
        AngleUnit::Degree => {
            let (channel, s) =
                spreads
                    .iter()
                    .enumerate()
                    .fold(None::<(usize, &Spread)>, |best, (k, s)| match best {
                        Some((_, b)) if b.largest.abs() >= s.largest.abs() => best,
                        _ => Some((k, s)),
                    })?;
            (s.largest.abs() <= MAX_JOINT_ANGLE_RAD && rms <= MAX_TREMOR_RMS_RAD).then_some(
                Implausible::RadiansAsDegrees {
                    channel,
                    sample: s.largest_index,
                    largest: s.largest,
                    rms_channel,
                    rms,
                },
            )
        }
        AngleUnit::Radian => (rms > MAX_TREMOR_RMS_RAD).then_some(Implausible::DegreesAsRadians {
            channel: rms_channel,
            rms,
        }),
    }
}
