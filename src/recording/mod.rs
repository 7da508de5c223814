//! Patients' tremor recordings and their spectral analysis.
//!
//! A [`Recording`] is a uniformly sampled set of joint-angle channels (rad) read from one file:
//!
//! - an OpenSim motion file (`.mot`, `.sto`), whose columns named after the seven independent MoBL-ARMS
//!   coordinates ([`Coordinate`]) are kept and every other column is listed in
//!   [`Recording::ignored_columns`] ([`read::parse_motion`]);
//! - a CSV file `time_s,SFE,...` with any subset of the seven DH joint angles ([`read::parse_dof_csv`]).
//!
//! [`Recording::to_dh`] converts OpenSim coordinates to the model's DH joint angles θ1..θ7, exactly per sample
//! ([`dh`]). Systems that report only amplitudes give a per-DOF [`TremorSummary`] ([`read::parse_summary`]) instead:
//! no time series, so no spectrum.
//!
//! [`spectrum::analyze`] turns a recording into the Welch cross-spectral density matrix of its channels, the
//! tremor peak, band power, RMS and coherence per channel, or the typed outcome "no tremor in the band"
//! ([`spectrum::TremorOutcome`]). Conventions (scaling, conjugation, window, resolution, detrending) are in
//! [`spectrum`]'s docs.
//!
//! Inertial-sensor recordings (gyroscope ± accelerometer, non-uniform time stamps, TSDF or CSV) are read in
//! chunks by [`imu`] and [`tsdf`], and put on a uniform grid segment by segment by [`resample`].
//! Joint-angle recordings of any length are analysed as they are read by [`stream`] (what `infer` does), with
//! the Welch averaging of [`welch`] that the in-memory [`spectrum::Welch`] uses too.
//!
//! Every input error names the file, the line and the column where it applies and what was expected; nothing
//! this module returns holds a NaN or an infinity. The readers also refuse angles implausible in their
//! declared unit (radians declared as degrees, or degrees as radians): the rule, its thresholds and their
//! sources are in [`units`]; the IMU readers' sources refuse a gyroscope or an accelerometer whose numbers
//! contradict their declared units ([`imu_units`]).
//!
//! ```
//! use tremorplan::recording::{read, spectrum, AngleUnit};
//! // 20 s of a 6 Hz, 2° wrist tremor sampled at 100 Hz.
//! let mut csv = String::from("time_s,WFE\n");
//! for n in 0..2000 {
//!     let t = n as f64 / 100.0;
//!     csv.push_str(&format!("{t},{}\n", 2.0 * (2.0 * std::f64::consts::PI * 6.0 * t).sin()));
//! }
//! let recording = read::parse_dof_csv(&csv, "wrist.csv", AngleUnit::Degree)?;
//! let settings = spectrum::SpectralSettings::default();
//! match spectrum::analyze(&recording, &settings)? {
//!     spectrum::TremorOutcome::Tremor(t) => {
//!         let wfe = &t.channels[0];
//!         assert!((wfe.peak.unwrap().hz - 6.0).abs() < 0.01);
//!         assert!((wfe.rms_rad.to_degrees() - 2.0 / 2f64.sqrt()).abs() < 0.01);
//!     }
//!     spectrum::TremorOutcome::NoTremor(none) => panic!("{none}"),
//! }
//! # Ok::<(), tremorplan::Error>(())
//! ```

pub mod dh;
pub mod imu;
pub mod imu_units;
pub mod read;
pub mod resample;
pub mod spectrum;
pub mod stream;
pub mod tsdf;
pub mod units;
pub mod welch;
pub mod write;

use serde::Serialize;

use crate::dof::{DOF_NAMES, Dof};
use crate::error::{Error, Location, Result};

/// The fewest samples a recording may hold. Fewer cannot even hold one Welch segment of a useful length
/// (the spectral checks ask for much more: ten tremor periods and two segments); this bound catches a
/// truncated file at reading, where the message can point at the file's end.
pub const MIN_SAMPLES: usize = 16;

/// The tolerance of uniform sampling: every time step must be within this fraction of the median step.
/// Spectra assume a constant sampling rate; a dropped sample or a clock jump larger than 1 % of a step is
/// refused (resample the recording first) rather than silently smearing the spectrum.
pub const TIME_STEP_TOLERANCE: f64 = 0.01;

/// The largest recording file read whole into memory (bytes) by [`read`], checked before the file is read:
/// 512 MiB is hours of 1 kHz multi-channel data. `infer` does not read files whole: it streams them
/// ([`stream`]) under a duration limit instead ([`stream::DEFAULT_MAX_DURATION_S`]).
pub const MAX_FILE_BYTES: u64 = 512 * 1024 * 1024;

/// The largest |joint angle| accepted (rad): one full turn. No joint of the arm reaches it, so a larger
/// value is a unit mistake (degrees read as radians: a 30° wrist flexion becomes 30 rad) or a corrupt file,
/// and is refused where it is read rather than analysed as a 1700° tremor.
pub const MAX_ANGLE_RAD: f64 = 2.0 * std::f64::consts::PI;

/// The unit of a channel's samples. Readers convert to SI, so angles are always radians.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, schemars::JsonSchema)]
#[non_exhaustive]
pub enum Unit {
    /// Radian (joint angles).
    Radian,
}

impl Unit {
    /// The unit's symbol (`rad`).
    pub fn symbol(self) -> &'static str {
        match self {
            Unit::Radian => "rad",
        }
    }
}

impl std::fmt::Display for Unit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.symbol())
    }
}

/// The unit of angles in a file whose header does not say it (the caller says it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, schemars::JsonSchema)]
pub enum AngleUnit {
    /// Radians: values are kept as they are.
    Radian,
    /// Degrees: values are multiplied by π/180.
    Degree,
}

impl AngleUnit {
    /// The factor that converts a value in this unit to radians.
    pub fn to_radians(self) -> f64 {
        match self {
            AngleUnit::Radian => 1.0,
            AngleUnit::Degree => std::f64::consts::PI / 180.0,
        }
    }
}

/// The seven independent coordinates of the MoBL-ARMS model (OpenSim names), in tremorplan's DOF order.
///
/// The elbow, forearm and wrist coordinates are the DH angles θ4..θ7 (`pro_sup` = θ5 − π/2, an offset that
/// does not change an oscillation). The shoulder's three (`elv_angle` e, `shoulder_elv` s, `shoulder_rot` r)
/// are a Y-X-Y sequence Ry(e) Rx(−s) Ry(r − e) of the humerus in the thorax, which equals the DH
/// Rz(θ1) Rx(θ2) Ry(θ3) (`tools/generate_moment_arms.py`): each of SFE, SAA, SIER mixes all three in a
/// posture-dependent way, so [`Coordinate::dof`] is `None` for them ([`Recording::to_dh`] converts all three
/// together).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, schemars::JsonSchema)]
pub enum Coordinate {
    /// `elv_angle`: plane of elevation of the humerus.
    ElvAngle,
    /// `shoulder_elv`: elevation of the humerus.
    ShoulderElv,
    /// `shoulder_rot`: axial rotation of the humerus.
    ShoulderRot,
    /// `elbow_flexion`: elbow flexion (+), = θ4.
    ElbowFlexion,
    /// `pro_sup`: pronation (+), = θ5 − π/2.
    ProSup,
    /// `flexion`: wrist flexion (+), = θ6.
    Flexion,
    /// `deviation`: ulnar deviation (+), = θ7.
    Deviation,
}

/// The OpenSim names of the seven [`Coordinate`]s, in order (the surface's coordinates).
pub use crate::surface::COORDINATE_NAMES;

impl Coordinate {
    /// All seven, in order.
    pub const ALL: [Coordinate; 7] = [
        Coordinate::ElvAngle,
        Coordinate::ShoulderElv,
        Coordinate::ShoulderRot,
        Coordinate::ElbowFlexion,
        Coordinate::ProSup,
        Coordinate::Flexion,
        Coordinate::Deviation,
    ];

    /// The OpenSim name (`elbow_flexion`, ...).
    pub fn name(self) -> &'static str {
        COORDINATE_NAMES[self as usize]
    }

    /// The coordinate of an OpenSim column label: the bare name (`flexion`) or an OpenSim 4 state path
    /// ending in the coordinate's value (`/jointset/elbow/elbow_flexion/value`). Exact, case-sensitive: OpenSim
    /// names are.
    ///
    /// ```
    /// use tremorplan::recording::Coordinate;
    /// assert_eq!(Coordinate::from_label("pro_sup"), Some(Coordinate::ProSup));
    /// assert_eq!(Coordinate::from_label("/jointset/elbow/elbow_flexion/value"), Some(Coordinate::ElbowFlexion));
    /// assert_eq!(Coordinate::from_label("/jointset/elbow/elbow_flexion/speed"), None);
    /// assert_eq!(Coordinate::from_label("thorax_tilt"), None);
    /// ```
    pub fn from_label(label: &str) -> Option<Coordinate> {
        let name = match label.strip_suffix("/value") {
            Some(path) if label.starts_with('/') => path.rsplit('/').next().unwrap_or(""),
            _ => label,
        };
        Coordinate::ALL.iter().copied().find(|c| c.name() == name)
    }

    /// The DH joint angle this coordinate moves one to one (up to a constant offset), or `None` for the three
    /// shoulder coordinates, which mix θ1..θ3 (see the type's docs).
    ///
    /// ```
    /// use tremorplan::{recording::Coordinate, Dof};
    /// assert_eq!(Coordinate::Flexion.dof(), Some(Dof::Wfe));
    /// assert_eq!(Coordinate::ElvAngle.dof(), None);
    /// ```
    pub fn dof(self) -> Option<Dof> {
        match self {
            Coordinate::ElvAngle | Coordinate::ShoulderElv | Coordinate::ShoulderRot => None,
            Coordinate::ElbowFlexion => Some(Dof::Efe),
            Coordinate::ProSup => Some(Dof::Fps),
            Coordinate::Flexion => Some(Dof::Wfe),
            Coordinate::Deviation => Some(Dof::Wrud),
        }
    }
}

impl std::fmt::Display for Coordinate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What a channel measures: a DH joint angle (CSV files) or a MoBL-ARMS coordinate (OpenSim files).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, schemars::JsonSchema)]
pub enum Quantity {
    /// A DH joint angle θ1..θ7 (rad).
    Dof(Dof),
    /// An OpenSim MoBL-ARMS coordinate (rad).
    Coordinate(Coordinate),
}

impl Quantity {
    /// The name as in the file (`WFE`, `flexion`).
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Dof(d) => d.name(),
            Quantity::Coordinate(c) => c.name(),
        }
    }
}

impl std::fmt::Display for Quantity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One channel of a recording: what it measures, its unit and its samples (one per time stamp).
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Channel {
    /// What the channel measures.
    pub quantity: Quantity,
    /// The unit of `samples`.
    pub unit: Unit,
    /// The samples, in `unit`.
    pub samples: Vec<f64>,
}

/// A uniformly sampled recording: time stamps (s) and named channels, all finite, with the file it came
/// from. Built only by the readers or [`Recording::new`], which check it.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Recording {
    source: String,
    time_s: Vec<f64>,
    channels: Vec<Channel>,
    ignored: Vec<String>,
    sample_rate_hz: f64,
}

impl Recording {
    /// A recording from samples already in memory (synthetic data, another reader), checked as a file is:
    /// at least [`MIN_SAMPLES`] finite, uniformly increasing time stamps (within [`TIME_STEP_TOLERANCE`]),
    /// at least one channel, no quantity twice, every channel as long as the time stamps and finite. `source`
    /// names the data in messages.
    ///
    /// ```
    /// use tremorplan::recording::{Channel, Quantity, Recording, Unit};
    /// use tremorplan::Dof;
    /// let time_s: Vec<f64> = (0..100).map(|n| n as f64 * 0.01).collect();
    /// let wfe = Channel { quantity: Quantity::Dof(Dof::Wfe), unit: Unit::Radian, samples: vec![0.0; 100] };
    /// let r = Recording::new("synthetic", time_s, vec![wfe])?;
    /// assert!((r.sample_rate_hz() - 100.0).abs() < 1e-9);
    /// # Ok::<(), tremorplan::Error>(())
    /// ```
    pub fn new(source: impl Into<String>, time_s: Vec<f64>, channels: Vec<Channel>) -> Result<Recording> {
        let source = source.into();
        let here = || Location::file(source.clone());
        if channels.is_empty() {
            return Err(Error::Invalid {
                location: here(),
                message: "a recording needs at least one channel".into(),
            });
        }
        for (k, c) in channels.iter().enumerate() {
            if let Some(first) = channels[..k].iter().position(|d| d.quantity == c.quantity) {
                return Err(Error::Invalid {
                    location: here(),
                    message: format!(
                        "channel `{}` given twice (channels {} and {})",
                        c.quantity,
                        first + 1,
                        k + 1
                    ),
                });
            }
            if c.samples.len() != time_s.len() {
                return Err(Error::Invalid {
                    location: here(),
                    message: format!(
                        "channel `{}` has {} samples; expected one per time stamp ({})",
                        c.quantity,
                        c.samples.len(),
                        time_s.len()
                    ),
                });
            }
            if let Some(n) = c.samples.iter().position(|v| !v.is_finite()) {
                return Err(Error::Invalid {
                    location: here(),
                    message: format!(
                        "channel `{}` sample {} is {}; expected a finite number",
                        c.quantity,
                        n + 1,
                        c.samples[n]
                    ),
                });
            }
            if let Some(n) = c.samples.iter().position(|v| v.abs() > MAX_ANGLE_RAD) {
                return Err(Error::Invalid {
                    location: here(),
                    message: format!(
                        "channel `{}` sample {} is {} rad, beyond one turn; expected a joint angle within ±{} rad \
                         (are the samples in degrees?)",
                        c.quantity,
                        n + 1,
                        short(c.samples[n]),
                        short(MAX_ANGLE_RAD)
                    ),
                });
            }
        }
        let sample_rate_hz = read::check_time(&time_s, |_| here(), &here())?;
        Ok(Recording {
            source,
            time_s,
            channels,
            ignored: Vec::new(),
            sample_rate_hz,
        })
    }

    /// The file (or name) the recording came from.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The time stamps (s), uniformly increasing.
    pub fn time_s(&self) -> &[f64] {
        &self.time_s
    }

    /// The channels, in the file's column order.
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// The channel measuring `quantity`, if the recording has it.
    pub fn channel(&self, quantity: Quantity) -> Option<&Channel> {
        self.channels.iter().find(|c| c.quantity == quantity)
    }

    /// Columns of the file that are not channels (OpenSim coordinates other than the seven, speeds, ...), in
    /// file order, so that the caller can say "ignored: ...".
    pub fn ignored_columns(&self) -> &[String] {
        &self.ignored
    }

    /// Number of samples per channel.
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// Always false: a recording holds at least [`MIN_SAMPLES`] samples.
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }

    /// The sampling rate (Hz): (n − 1) / (t_last − t_first).
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    /// The duration n / f_s (s): the span the samples cover, one sampling interval per sample.
    pub fn duration_s(&self) -> f64 {
        self.time_s.len() as f64 / self.sample_rate_hz
    }
}

/// A per-DOF tremor summary from a system that reports only amplitudes (`dof,rms_deg,peak_hz`).
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct TremorSummary {
    /// The file it came from.
    pub source: String,
    /// One entry per DOF given, in file order; no DOF twice.
    pub dofs: Vec<DofSummary>,
}

/// One row of a [`TremorSummary`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct DofSummary {
    /// The DOF.
    pub dof: Dof,
    /// The tremor's RMS amplitude (rad; the file gives degrees), ≥ 0.
    pub rms_rad: f64,
    /// The tremor's peak frequency (Hz), > 0.
    pub peak_hz: f64,
}

impl TremorSummary {
    /// The entry for `dof`, if the file gives it.
    pub fn get(&self, dof: Dof) -> Option<&DofSummary> {
        self.dofs.iter().find(|d| d.dof == dof)
    }
}

/// `v` for messages: rounded to 9 significant digits (so that a median step of 0.010000000000000002 s reads
/// 0.01 s), shortest form.
pub(crate) fn short(v: f64) -> String {
    let rounded = format!("{v:.8e}").parse::<f64>().unwrap_or(v);
    crate::output::fmt_num(rounded)
}

/// The valid DOF names, for messages.
fn dof_names() -> String {
    DOF_NAMES.join(", ")
}
