//! Cohorts: populations of plausible patients sampled around a model (what `plan::robust` evaluates plans
//! on, and robust designs optimize over). Stated, sourced variation sources, each switchable, sampled
//! deterministically (subject i's draws depend only on the seed and i, so any thread count gives the
//! same population).
//!
//! | source | what varies | distribution | source of the numbers |
//! |---|---|---|---|
//! | `time-constants` | t1, t2 per muscle | normal, SD 10 % of the model's (30 ± 3 ms, 40 ± 4 ms) | the paper's random-time-constant analysis (section 2.2.1) |
//! | `body-size` | sex, stature, body mass → segments, inertia, moment arms × stature ratio | sex 1:1; stature normal (women 1.6205 ± 0.0678 m, men 1.7628 ± 0.0790 m); BMI log-normal (women median 21.5, men 24.5 kg/m²; 90 % within 18–30 and 19.5–30) | McDowell et al. 2008 (NHSR 10) statures; Flegal 2006 (Int J Obes 30:374) BMI of healthy adults; patient scaling of `model::patient` |
//! | `body-size` around a patient model ([`BodySize::Patient`], the default on a model made by `model new`) | people like this patient: the patient's sex and body mass; segment lengths and moment arms of an effective stature | effective stature normal about the patient's, SD 3.9 % (the spread of arm length among people of one height) | arm length / anterior superior iliac spine height 0.76, SD 0.03, in 290 children followed to adulthood (Brush Foundation study; Acta Orthop 2017, 88:185); the use as a limb-proportion spread is an **assumption** |
//! | `co-contraction` | K × f, D × √f | f log-uniform on [0.5, 8] | the paper's co-contraction method and range (section 2.2.2); the distribution over the range is an assumption |
//! | `moment-arms` ([`MomentArmSpread::Fitted`], the default on a model whose surface has error bars) | every moment arm M_ij + σ_ij z_ij, z_ij standard normal per entry (the same for a subject in every posture) | σ_ij the posture's standard uncertainty of the entry ([`crate::model::MomentArmUncertainty`]) | the surface fit's validation residuals per muscle, coordinate and piece, calibrated and measured on held-out OpenSim postures (`tools/classify_reference.py`, data/SOURCES.md) |
//! | `moment-arms` ([`MomentArmSpread::Assumed`], `--moment-arm-spread assumed`, or a model without error bars) | every moment arm of muscle j × e^{σz} | σ = 0.10 per muscle | **assumption** |
//! | `peak-forces` | C_j × e^{σz} | σ = 0.20 per muscle | **assumption** |
//! | `impedance` | D × e^{σz₁}, K × e^{σz₂} | σ = 0.30 each | **assumption** |
//! | `drive` | drive amplitude of muscle j × e^{σz} around the scenario's drive | σ = 0.50 per muscle | **assumption** |
//! | `drive` (inferred drive) | amplitude of muscle j within its interval from the recordings | split normal about the fitted amplitude, each side's SD the interval's side / 2.576 (a 99 % interval, `infer`'s default), clipped to the interval; muscles independent | the inference's profile-likelihood intervals; the independence is an **assumption** (it ignores that a group's members share the group's power, so it overstates the spread within groups) |
//!
//! Assumed spreads are marked as such in every report; `data/SOURCES.md` lists them.

use crate::dof::{Mat3x7, Mat7, Mat7x50, N_MUSCLES, Vec50};
use crate::error::{Error, Result};
use crate::kinematics::Chain;
use crate::model::patient::{MASS_RANGE_KG, Patient, STATURE_RANGE_M, Sex};
use crate::model::{Model, Posture};
use crate::rng::Rng;

/// Most subjects in one population.
pub const MAX_SUBJECTS: usize = 1_000_000;
/// Largest memory a population run may plan to use (bytes).
pub const MEMORY_LIMIT_BYTES: u64 = 4 << 30;

/// Stature (m) mean and SD of US adult women and men (McDowell et al. 2008: 63.8 in, SD 2.67 in; 69.4 in, SD
/// 3.11 in; data/SOURCES.md).
pub const STATURE_M: [(f64, f64); 2] = [(1.6205, 0.0678), (1.7628, 0.0790)];
/// BMI (kg/m²) median and log-SD, women and men: Flegal 2006's healthy adults (medians 21.5 and 24.5, 90 %
/// within 18–30 and 19.5–30, so σ = ln(30/18)/3.29 and ln(30/19.5)/3.29).
pub const BMI: [(f64, f64); 2] = [(21.5, 0.1553), (24.5, 0.1309)];
/// Co-contraction factor range (the paper's levels 0.5–8).
pub const CO_CONTRACTION_RANGE: (f64, f64) = (0.5, 8.0);
/// Log-SD of per-muscle moment-arm scale errors (assumption).
pub const MOMENT_ARM_LOG_SD: f64 = 0.10;
/// Log-SD of per-muscle peak-force scale errors (assumption).
pub const PEAK_FORCE_LOG_SD: f64 = 0.20;
/// Log-SD of the D and K scale errors (assumption).
pub const IMPEDANCE_LOG_SD: f64 = 0.30;
/// Log-SD of per-muscle drive amplitudes around the scenario's drive (assumption).
pub const DRIVE_LOG_SD: f64 = 0.50;
/// Relative SD of the random time constants (the paper's 3 ms of 30 ms).
pub const TIME_CONSTANT_REL_SD: f64 = 0.10;
/// Standard-normal quantile of the two-sided 99 % intervals an inferred drive's are read as (`infer`'s default
/// confidence): each side of an interval is this many SDs of the split normal subjects are drawn from.
pub const INFERRED_INTERVAL_Z: f64 = 2.575_829_303_549;

/// The intervals of an inferred drive (MVC), for the `drive` source to draw subjects' amplitudes within
/// ([`Population::drive_intervals`]).
#[derive(Debug, Clone, PartialEq)]
pub struct DriveIntervals {
    /// Fitted amplitude per muscle.
    pub fitted: Vec50,
    /// Smallest amplitude consistent with the recordings.
    pub min: Vec50,
    /// Largest amplitude consistent with the recordings.
    pub max: Vec50,
}

impl DriveIntervals {
    /// Muscle j's amplitude at standard-normal draw `z`: the fitted amplitude plus z SDs of the side `z` falls
    /// on (the side's length / [`INFERRED_INTERVAL_Z`]), clipped to the interval.
    ///
    /// ```
    /// use tremorplan::dof::Vec50;
    /// use tremorplan::cohort::{DriveIntervals, INFERRED_INTERVAL_Z};
    /// let mut iv = DriveIntervals { fitted: Vec50::zeros(), min: Vec50::zeros(), max: Vec50::zeros() };
    /// iv.max[3] = 0.02; // fitted at 0, but up to 0.02 MVC is consistent with the recordings
    /// assert_eq!(iv.amplitude(3, -1.0), 0.0);
    /// assert!((iv.amplitude(3, 1.0) - 0.02 / INFERRED_INTERVAL_Z).abs() < 1e-15);
    /// assert_eq!(iv.amplitude(3, 9.0), 0.02);
    /// ```
    pub fn amplitude(&self, j: usize, z: f64) -> f64 {
        let (fit, lo, hi) = (self.fitted[j], self.min[j], self.max[j]);
        let side = if z < 0.0 { fit - lo } else { hi - fit };
        (fit + z * side / INFERRED_INTERVAL_Z).clamp(lo, hi)
    }

    /// E[a_j²] of muscle j's amplitude under the draw of [`DriveIntervals::amplitude`] (z standard normal),
    /// exactly: each half of the split normal integrated up to the clip at z = ±c, c = [`INFERRED_INTERVAL_Z`]
    /// (Φ(c) = 0.995), and the clipped tails at the interval's ends. A random-phase objective is linear in the
    /// a_j², so planning with a_j = √E[a_j²] minimizes the expected tremor power over the intervals.
    ///
    /// ```
    /// use tremorplan::dof::Vec50;
    /// use tremorplan::cohort::DriveIntervals;
    /// let mut iv = DriveIntervals { fitted: Vec50::zeros(), min: Vec50::zeros(), max: Vec50::zeros() };
    /// iv.fitted[0] = 0.05; iv.min[0] = 0.05; iv.max[0] = 0.05; // no uncertainty: the fit itself
    /// assert!((iv.mean_square(0) - 0.0025).abs() < 1e-15);
    /// iv.max[1] = 0.02; // fitted at 0, up to 0.02 MVC: E[a²] > 0
    /// assert!(iv.mean_square(1) > 0.0);
    /// ```
    pub fn mean_square(&self, j: usize) -> f64 {
        let (fit, lo, hi) = (self.fitted[j], self.min[j], self.max[j]);
        let c = INFERRED_INTERVAL_Z;
        let (tail, inner) = (0.005, 0.495); // 1 − Φ(c), Φ(c) − Φ(0)
        let phi = |z: f64| (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let second = inner - c * phi(c); // ∫_0^c z² φ(z) dz
        let first = phi(0.0) - phi(c); // ∫_0^c z φ(z) dz
        let (s_lo, s_hi) = ((fit - lo) / c, (hi - fit) / c);
        let below = lo * lo * tail + fit * fit * inner - 2.0 * fit * s_lo * first + s_lo * s_lo * second;
        let above = hi * hi * tail + fit * fit * inner + 2.0 * fit * s_hi * first + s_hi * s_hi * second;
        below + above
    }
}

/// Relative SD of limb lengths among people of one height, used for the body-size source around a patient:
/// the ratio of arm length to anterior superior iliac spine height, 0.76 with SD 0.03 (Brush Foundation study,
/// Acta Orthop 2017, 88:185; data/SOURCES.md), is 3.9 %.
pub const LIMB_LENGTH_REL_SD: f64 = 0.03 / 0.76;

/// Where the `body-size` source draws bodies from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum BodySize {
    /// On a patient model (one made by `model new`, [`Model::patient`]): people like this patient (the
    /// patient's sex and body mass; an effective stature normal about theirs with SD [`LIMB_LENGTH_REL_SD`]).
    /// On any other model: as [`BodySize::General`].
    #[default]
    Patient,
    /// The US adult population, both sexes ([`STATURE_M`], [`BMI`]).
    General,
}

impl BodySize {
    /// The word for it (`--body-size`, the spec's `body_size`).
    ///
    /// ```
    /// use tremorplan::cohort::BodySize;
    /// assert_eq!(BodySize::parse(BodySize::General.name()).unwrap(), BodySize::General);
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            BodySize::Patient => "patient",
            BodySize::General => "general",
        }
    }

    /// Parses `patient` or `general`; the error lists both.
    ///
    /// ```
    /// use tremorplan::cohort::BodySize;
    /// assert_eq!(BodySize::parse("general").unwrap(), BodySize::General);
    /// assert!(BodySize::parse("tall").is_err());
    /// ```
    pub fn parse(name: &str) -> Result<BodySize> {
        match name.trim() {
            "patient" => Ok(BodySize::Patient),
            "general" => Ok(BodySize::General),
            other => Err(Error::unknown("body size", other, ["patient", "general"], None)),
        }
    }
}

/// How the `moment-arms` source draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum MomentArmSpread {
    /// Per entry from the surface's error bars (sourced: the fit's residuals), on a model whose moment-arm
    /// surface has them; on any other model, as [`MomentArmSpread::Assumed`].
    #[default]
    Fitted,
    /// Each muscle's moment arms × e^{σz}, σ = [`MOMENT_ARM_LOG_SD`] (an assumption).
    Assumed,
}

impl MomentArmSpread {
    /// The word for it (`--moment-arm-spread`, the spec's `moment_arm_spread`).
    ///
    /// ```
    /// use tremorplan::cohort::MomentArmSpread;
    /// assert_eq!(MomentArmSpread::Assumed.name(), "assumed");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            MomentArmSpread::Fitted => "fitted",
            MomentArmSpread::Assumed => "assumed",
        }
    }

    /// Parses `fitted` or `assumed`; the error lists both.
    ///
    /// ```
    /// use tremorplan::cohort::MomentArmSpread;
    /// assert_eq!(MomentArmSpread::parse("assumed").unwrap(), MomentArmSpread::Assumed);
    /// assert!(MomentArmSpread::parse("guessed").unwrap_err().to_string().contains("fitted"));
    /// ```
    pub fn parse(name: &str) -> Result<MomentArmSpread> {
        match name.trim() {
            "fitted" => Ok(MomentArmSpread::Fitted),
            "assumed" => Ok(MomentArmSpread::Assumed),
            other => Err(Error::unknown("moment-arm spread", other, ["fitted", "assumed"], None)),
        }
    }
}

/// Whether `model`'s surface has error bars (the `moment-arms` source then draws per entry by default).
fn has_error_bars(model: &Model) -> bool {
    model.surface.as_ref().is_some_and(|s| s.uncertainty_text().is_some())
}

/// A variation source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Source {
    /// Random time constants per muscle.
    TimeConstants,
    /// Sex, stature and body mass.
    BodySize,
    /// Co-contraction (K × f, D × √f).
    CoContraction,
    /// Per-muscle moment-arm scale.
    MomentArms,
    /// Per-muscle peak-force scale.
    PeakForces,
    /// D and K scale.
    Impedance,
    /// Per-muscle drive amplitude.
    Drive,
}

impl Source {
    /// Every source, in report order.
    pub const ALL: [Source; 7] = [
        Source::TimeConstants,
        Source::BodySize,
        Source::CoContraction,
        Source::MomentArms,
        Source::PeakForces,
        Source::Impedance,
        Source::Drive,
    ];

    /// The source's name on the command line and in specs.
    pub fn name(self) -> &'static str {
        match self {
            Source::TimeConstants => "time-constants",
            Source::BodySize => "body-size",
            Source::CoContraction => "co-contraction",
            Source::MomentArms => "moment-arms",
            Source::PeakForces => "peak-forces",
            Source::Impedance => "impedance",
            Source::Drive => "drive",
        }
    }

    /// Whether its spread is an assumption rather than a published value.
    pub fn assumed(self) -> bool {
        matches!(
            self,
            Source::MomentArms | Source::PeakForces | Source::Impedance | Source::Drive
        )
    }

    /// What varies, and how, in one line.
    pub fn describe(self) -> &'static str {
        match self {
            Source::TimeConstants => "t1, t2 per muscle ~ normal, SD 10 % (the paper's random time constants)",
            Source::BodySize => {
                "sex 1:1, stature normal (McDowell 2008), BMI log-normal (Flegal 2006); de Leva segments"
            }
            Source::CoContraction => "K × f, D × √f, f log-uniform on [0.5, 8] (the paper's method and range)",
            Source::MomentArms => "moment arms of each muscle × log-normal, SD 10 % (assumption)",
            Source::PeakForces => "peak force of each muscle × log-normal, SD 20 % (assumption)",
            Source::Impedance => "D and K each × log-normal, SD 30 % (assumption)",
            Source::Drive => "drive amplitude of each muscle × log-normal, SD 50 % (assumption)",
        }
    }

    /// Parses a source name; the error lists the valid ones.
    ///
    /// ```
    /// use tremorplan::cohort::Source;
    /// assert_eq!(Source::parse("body-size").unwrap(), Source::BodySize);
    /// assert!(Source::parse("weather").unwrap_err().to_string().contains("co-contraction"));
    /// ```
    pub fn parse(name: &str) -> Result<Source> {
        Source::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| Error::unknown("population source", name, Source::ALL.iter().map(|s| s.name()), None))
    }

    /// Parses a comma-separated list (`all` for every source, `none` for the nominal model only); duplicates
    /// are kept once.
    pub fn parse_list(list: &str) -> Result<Vec<Source>> {
        match list.trim() {
            "all" => return Ok(Source::ALL.to_vec()),
            "none" => return Ok(Vec::new()),
            _ => {}
        }
        let mut out = Vec::new();
        for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let s = Source::parse(name)?;
            if !out.contains(&s) {
                out.push(s);
            }
        }
        if out.is_empty() {
            return Err(Error::usage(
                "--sources",
                "name at least one source (or `all`, or `none` for the nominal model only)",
            ));
        }
        out.sort();
        Ok(out)
    }
}

/// A population: how many subjects, the seed, and which sources vary.
#[derive(Debug, Clone, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct Population {
    /// Number of subjects.
    pub subjects: usize,
    /// Seed.
    pub seed: u64,
    /// Active sources, sorted.
    pub sources: Vec<Source>,
    /// An inferred drive's intervals: with them the `drive` source draws each muscle's amplitude within its
    /// interval ([`DriveIntervals::amplitude`]) instead of scaling the scenario's amplitudes. Set from the
    /// scenario's drive by the planner ([`Population::with_drive_intervals`]).
    #[serde(skip)]
    pub drive_intervals: Option<DriveIntervals>,
    /// Where the `body-size` source draws bodies from.
    pub body_size: BodySize,
    /// How the `moment-arms` source draws.
    #[serde(default)]
    pub moment_arm_spread: MomentArmSpread,
}

impl Population {
    /// Checks the size: at least one subject, at most [`MAX_SUBJECTS`], and `bytes_per_subject` × subjects
    /// within [`MEMORY_LIMIT_BYTES`] (refused with the estimate before anything is allocated).
    pub fn validate(&self, bytes_per_subject: u64) -> Result<()> {
        if self.subjects == 0 {
            return Err(Error::usage(
                "--subjects",
                "a population needs at least 1 subject, found 0",
            ));
        }
        let bytes = bytes_per_subject.saturating_mul(self.subjects as u64);
        if self.subjects > MAX_SUBJECTS || bytes > MEMORY_LIMIT_BYTES {
            return Err(Error::TooLarge {
                what: "population".into(),
                size: format!("{} subjects", self.subjects),
                limit: format!("{MAX_SUBJECTS} subjects and {} GiB", MEMORY_LIMIT_BYTES >> 30),
                estimate: Some(format!("about {:.1} GiB", bytes as f64 / (1u64 << 30) as f64)),
            });
        }
        Ok(())
    }

    /// The population with an inferred drive's intervals (or none).
    pub fn with_drive_intervals(mut self, intervals: Option<DriveIntervals>) -> Population {
        self.drive_intervals = intervals;
        self
    }

    /// What a source varies in this population on `model`, in one line ([`Source::describe`], except the
    /// `drive` source of an inferred drive, which draws within the drive's intervals, and the `body-size`
    /// source around a patient model).
    pub fn describe(&self, s: Source, model: &Model) -> String {
        if s == Source::MomentArms && self.fitted_moment_arms(model) {
            return "every moment arm + its standard uncertainty × z, z standard normal per entry (the same in every \
                    posture): the surface's error bars at the posture, from the fit's residuals against OpenSim \
                    (tools/classify_reference.py; data/SOURCES.md); `--moment-arm-spread assumed` for the assumed \
                    per-muscle log-normal SD 10 %"
                .to_string();
        }
        if s == Source::BodySize {
            if let Some(p) = self.around(model) {
                return format!(
                    "people like this patient ({}): sex {} and body mass {} kept; segment lengths and moment arms of an \
                     effective stature normal about {} m with SD {:.1} % (the spread of arm length among people of one \
                     height, Acta Orthop 2017; assumption); `--body-size general` for the US adult population",
                    model.name,
                    p.sex.map_or("not given (1:1)", |s| s.name()),
                    p.mass_kg.map_or("not given".to_string(), |m| format!("{m} kg")),
                    p.stature_m,
                    100.0 * LIMB_LENGTH_REL_SD
                );
            }
        }
        match (s, &self.drive_intervals) {
            (Source::Drive, Some(_)) => {
                "amplitude of each muscle within its inferred interval: split normal about the fitted amplitude, \
                 SD = the interval's side / 2.576 (99 % intervals), clipped to the interval; muscles independent \
                 (assumption)"
                    .to_string()
            }
            _ => s.describe().to_string(),
        }
    }

    /// Whether the `moment-arms` source draws from the surface's error bars on `model` (else the assumed
    /// per-muscle spread).
    pub fn fitted_moment_arms(&self, model: &Model) -> bool {
        self.moment_arm_spread == MomentArmSpread::Fitted && has_error_bars(model)
    }

    /// Whether source `s`'s spread is an assumption in this population on `model` ([`Source::assumed`], except
    /// the `moment-arms` source drawn from the surface's error bars).
    pub fn assumed(&self, s: Source, model: &Model) -> bool {
        if s == Source::MomentArms {
            return !self.fitted_moment_arms(model);
        }
        s.assumed()
    }

    /// The patient the `body-size` source draws around on `model`, if any.
    pub fn around<'m>(&self, model: &'m Model) -> Option<&'m Patient> {
        match self.body_size {
            BodySize::Patient => model.patient.as_ref(),
            BodySize::General => None,
        }
    }

    /// Whether a source varies.
    pub fn has(&self, s: Source) -> bool {
        self.sources.contains(&s)
    }

    /// Subject `index`'s draws (independent of every other subject's).
    ///
    /// ```
    /// use tremorplan::cohort::{Population, Source};
    /// let pop = Population { subjects: 10, seed: 1, sources: Source::ALL.to_vec(), drive_intervals: None, body_size: Default::default(), moment_arm_spread: Default::default() };
    /// let model = tremorplan::Model::embedded_default().unwrap();
    /// assert_eq!(pop.subject(&model, 3).unwrap(), pop.subject(&model, 3).unwrap());
    /// assert_ne!(pop.subject(&model, 3).unwrap().t1_s, pop.subject(&model, 4).unwrap().t1_s);
    /// ```
    pub fn subject(&self, model: &Model, index: usize) -> Result<Subject> {
        self.draw(model, index, true)
    }

    /// Subject `index`'s draws without their descriptions (the same numbers as [`Population::subject`]).
    pub fn subject_undescribed(&self, model: &Model, index: usize) -> Result<Subject> {
        self.draw(model, index, false)
    }

    fn draw(&self, model: &Model, index: usize, describe: bool) -> Result<Subject> {
        // One stream per (seed, subject, source): switching a source on or off leaves the others' draws alone.
        let stream = |s: Source| {
            Rng::new(self.seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ ((s as u64 + 1) << 56))
        };
        let mut subject = Subject::nominal(model, index);
        subject.describe = describe;
        for &s in &self.sources {
            let mut rng = stream(s);
            match (s, &self.drive_intervals, self.around(model)) {
                (Source::Drive, Some(intervals), _) => subject.draw_within(intervals, &mut rng),
                (Source::BodySize, _, Some(patient)) => subject.draw_like(patient, &mut rng),
                (Source::MomentArms, _, _) if self.fitted_moment_arms(model) => {
                    // Parsed (once) here, so that a broken error-bar file is an error, not a silent fallback.
                    if let Some(s) = &model.surface {
                        s.uncertainty()?;
                    }
                    subject.draw_entries(&mut rng)
                }
                _ => subject.draw(s, model, &mut rng)?,
            }
        }
        Ok(subject)
    }
}

/// How unusual a subject is in one source: the largest |z| of its draws, and what it was.
#[derive(Debug, Clone, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct Deviation {
    /// The source.
    pub source: Source,
    /// Largest |z| (standard-normal units; for co-contraction, the uniform draw mapped to z).
    pub z: f64,
    /// The median of the largest |z| of as many independent draws as the source makes (0.67 for one, 2.46 for
    /// 50): how large `z` usually is, so that sources with many draws are not always the most unusual.
    pub typical_z: f64,
    /// In words, e.g. `FCU moment arms × 1.23`.
    pub detail: String,
}

impl Deviation {
    /// `z − typical_z`: how much more unusual than usual (subjects' deviations are sorted by it).
    pub fn excess(&self) -> f64 {
        self.z - self.typical_z
    }
}

/// The median of the largest |z| of `n` independent standard-normal draws: Φ⁻¹((1 + 0.5^{1/n}) / 2).
///
/// ```
/// let one = tremorplan::cohort::typical_largest_z(1);
/// assert!((one - 0.6745).abs() < 1e-4);
/// ```
pub fn typical_largest_z(n: usize) -> f64 {
    crate::stats::normal_quantile((1.0 + 0.5f64.powf(1.0 / n.max(1) as f64)) / 2.0)
}

/// One sampled subject.
#[derive(Debug, Clone, PartialEq)]
pub struct Subject {
    /// Index in the population.
    pub index: usize,
    /// Body size, if the body-size source varies.
    pub patient: Option<Patient>,
    /// Time constants (s).
    pub t1_s: Vec50,
    /// Time constants (s).
    pub t2_s: Vec50,
    /// Factor on K (and its square root on D).
    pub co_contraction: f64,
    /// Factor on D.
    pub damping_factor: f64,
    /// Factor on K.
    pub stiffness_factor: f64,
    /// Factor on each muscle's moment arms.
    pub moment_arm_factor: Vec50,
    /// Standard-normal draws per moment-arm entry (rows DOF, columns muscles), if the `moment-arms` source
    /// draws from the surface's error bars: the subject's moment arm is M_ij + σ_ij z_ij in every posture.
    pub moment_arm_z: Option<Box<Mat7x50>>,
    /// Factor on each muscle's peak force.
    pub peak_force_factor: Vec50,
    /// Factor on each muscle's drive amplitude.
    pub drive_factor: Vec50,
    /// Drive amplitude of each muscle (MVC) drawn within an inferred drive's intervals, replacing the
    /// scenario's (then `drive_factor` is 1).
    pub drive_amplitude: Option<Vec50>,
    /// How unusual the draws are, per active source (empty when drawn for evaluation only).
    pub deviations: Vec<Deviation>,
    /// Whether the draws are described in `deviations` (formatting them costs more than evaluating a case).
    describe: bool,
}

/// A subject's limb in one posture.
#[derive(Debug, Clone)]
pub struct Limb {
    /// I (kg·m²).
    pub inertia: Mat7,
    /// D (N·m·s/rad).
    pub damping: Mat7,
    /// K (N·m/rad).
    pub stiffness: Mat7,
    /// M (m).
    pub moment_arms: Mat7x50,
    /// Linear hand Jacobian (m/rad), if the model has one.
    pub hand: Option<Mat3x7>,
}

fn largest_muscle(z: &[f64; N_MUSCLES]) -> (usize, f64) {
    z.iter()
        .enumerate()
        .map(|(j, v)| (j, *v))
        .fold((0, 0.0), |a, b| if b.1.abs() > a.1.abs() { b } else { a })
}

impl Subject {
    /// The nominal subject (nothing varied).
    pub fn nominal(model: &Model, index: usize) -> Subject {
        Subject {
            index,
            patient: None,
            t1_s: model.t1_s,
            t2_s: model.t2_s,
            co_contraction: 1.0,
            damping_factor: 1.0,
            stiffness_factor: 1.0,
            moment_arm_factor: Vec50::repeat(1.0),
            moment_arm_z: None,
            peak_force_factor: Vec50::repeat(1.0),
            drive_factor: Vec50::repeat(1.0),
            drive_amplitude: None,
            deviations: Vec::new(),
            describe: true,
        }
    }

    fn per_muscle(&mut self, source: Source, sd: f64, rng: &mut Rng, what: &str) -> Vec50 {
        let mut z = [0.0; N_MUSCLES];
        for v in z.iter_mut() {
            *v = rng.normal(0.0, 1.0);
        }
        let (j, zj) = largest_muscle(&z);
        let factors = Vec50::from_iterator(z.iter().map(|v| (sd * v).exp()));
        if self.describe {
            self.deviations.push(Deviation {
                source,
                z: zj.abs(),
                typical_z: typical_largest_z(N_MUSCLES),
                detail: format!("{} {what} × {:.2}", crate::dof::MUSCLE_NAMES[j], factors[j]),
            });
        }
        factors
    }

    /// The `moment-arms` source from the surface's error bars: one standard-normal draw per entry.
    fn draw_entries(&mut self, rng: &mut Rng) {
        let z = Mat7x50::from_fn(|_, _| rng.normal(0.0, 1.0));
        if self.describe {
            let (mut at, mut worst) = ((0, 0), 0.0f64);
            for j in 0..N_MUSCLES {
                for i in 0..crate::dof::N_DOF {
                    if z[(i, j)].abs() > worst.abs() {
                        (at, worst) = ((i, j), z[(i, j)]);
                    }
                }
            }
            self.deviations.push(Deviation {
                source: Source::MomentArms,
                z: worst.abs(),
                typical_z: typical_largest_z(crate::dof::N_DOF * N_MUSCLES),
                detail: format!(
                    "{} moment arm about {} {:+.2} σ (its standard uncertainty)",
                    crate::dof::MUSCLE_NAMES[at.1],
                    crate::dof::DOF_NAMES[at.0],
                    worst
                ),
            });
        }
        self.moment_arm_z = Some(Box::new(z));
    }

    /// The `drive` source for an inferred drive: every muscle's amplitude within its interval.
    fn draw_within(&mut self, intervals: &DriveIntervals, rng: &mut Rng) {
        let mut z = [0.0; N_MUSCLES];
        for v in z.iter_mut() {
            *v = rng.normal(0.0, 1.0);
        }
        let amplitude = Vec50::from_fn(|j, _| intervals.amplitude(j, z[j]));
        if self.describe {
            let (j, zj) = largest_muscle(&z);
            self.deviations.push(Deviation {
                source: Source::Drive,
                z: zj.abs(),
                typical_z: typical_largest_z(N_MUSCLES),
                detail: format!(
                    "{} drive {:.3} MVC (fitted {:.3}, interval {:.3}–{:.3})",
                    crate::dof::MUSCLE_NAMES[j],
                    amplitude[j],
                    intervals.fitted[j],
                    intervals.min[j],
                    intervals.max[j]
                ),
            });
        }
        self.drive_amplitude = Some(amplitude);
    }

    fn draw(&mut self, source: Source, model: &Model, rng: &mut Rng) -> Result<()> {
        match source {
            Source::TimeConstants => {
                let mut worst = (0usize, 0.0f64);
                for j in 0..N_MUSCLES {
                    let (z1, z2) = (rng.normal(0.0, 1.0), rng.normal(0.0, 1.0));
                    self.t1_s[j] = (model.t1_s[j] * (1.0 + TIME_CONSTANT_REL_SD * z1)).max(1e-3);
                    self.t2_s[j] = (model.t2_s[j] * (1.0 + TIME_CONSTANT_REL_SD * z2)).max(1e-3);
                    for z in [z1, z2] {
                        if z.abs() > worst.1.abs() {
                            worst = (j, z);
                        }
                    }
                }
                if self.describe {
                    self.deviations.push(Deviation {
                        source,
                        z: worst.1.abs(),
                        typical_z: typical_largest_z(2 * N_MUSCLES),
                        detail: format!(
                            "{} t1 {:.1} ms, t2 {:.1} ms",
                            crate::dof::MUSCLE_NAMES[worst.0],
                            1e3 * self.t1_s[worst.0],
                            1e3 * self.t2_s[worst.0]
                        ),
                    });
                }
            }
            Source::BodySize => self.draw_body(rng)?,
            Source::CoContraction => {
                let u = rng.uniform();
                let (lo, hi) = CO_CONTRACTION_RANGE;
                self.co_contraction = (lo.ln() + u * (hi.ln() - lo.ln())).exp();
                if self.describe {
                    self.deviations.push(Deviation {
                        source,
                        z: crate::stats::normal_quantile(u.clamp(1e-12, 1.0 - 1e-12)).abs(),
                        typical_z: typical_largest_z(1),
                        detail: format!(
                            "co-contraction: K × {:.2}, D × {:.2}",
                            self.co_contraction,
                            self.co_contraction.sqrt()
                        ),
                    });
                }
            }
            Source::MomentArms => {
                self.moment_arm_factor = self.per_muscle(source, MOMENT_ARM_LOG_SD, rng, "moment arms")
            }
            Source::PeakForces => {
                self.peak_force_factor = self.per_muscle(source, PEAK_FORCE_LOG_SD, rng, "peak force")
            }
            Source::Drive => self.drive_factor = self.per_muscle(source, DRIVE_LOG_SD, rng, "drive"),
            Source::Impedance => {
                let (z1, z2) = (rng.normal(0.0, 1.0), rng.normal(0.0, 1.0));
                self.damping_factor = (IMPEDANCE_LOG_SD * z1).exp();
                self.stiffness_factor = (IMPEDANCE_LOG_SD * z2).exp();
                if self.describe {
                    self.deviations.push(Deviation {
                        source,
                        z: z1.abs().max(z2.abs()),
                        typical_z: typical_largest_z(2),
                        detail: format!("D × {:.2}, K × {:.2}", self.damping_factor, self.stiffness_factor),
                    });
                }
            }
        }
        Ok(())
    }

    fn draw_body(&mut self, rng: &mut Rng) -> Result<()> {
        let sex = if rng.uniform() < 0.5 { Sex::Female } else { Sex::Male };
        let k = usize::from(sex == Sex::Male);
        // Truncated to the plausible ranges by redrawing (they lie beyond ±6 SD, so this almost never loops).
        let (mut zs, mut stature) = (0.0, 0.0);
        for _ in 0..1000 {
            zs = rng.normal(0.0, 1.0);
            stature = STATURE_M[k].0 + STATURE_M[k].1 * zs;
            if (STATURE_RANGE_M.0..=STATURE_RANGE_M.1).contains(&stature) {
                break;
            }
        }
        let (mut zb, mut mass) = (0.0, 0.0);
        for _ in 0..1000 {
            zb = rng.normal(0.0, 1.0);
            mass = BMI[k].0 * (BMI[k].1 * zb).exp() * stature * stature;
            if (MASS_RANGE_KG.0..=MASS_RANGE_KG.1).contains(&mass) {
                break;
            }
        }
        self.patient = Some(Patient {
            stature_m: stature,
            mass_kg: Some(mass),
            sex: Some(sex),
        });
        if self.describe {
            self.deviations.push(Deviation {
                source: Source::BodySize,
                z: zs.abs().max(zb.abs()),
                typical_z: typical_largest_z(2),
                detail: format!("{} {:.2} m, {:.0} kg", sex.name(), stature, mass),
            });
        }
        Ok(())
    }

    /// The `body-size` source around a patient: their sex and body mass, an effective stature about theirs.
    fn draw_like(&mut self, patient: &Patient, rng: &mut Rng) {
        let sex = patient
            .sex
            .unwrap_or(if rng.uniform() < 0.5 { Sex::Female } else { Sex::Male });
        // Truncated to the plausible range by redrawing (it lies beyond ±10 SD of any valid patient's).
        let (mut z, mut stature) = (0.0, patient.stature_m);
        for _ in 0..1000 {
            z = rng.normal(0.0, 1.0);
            stature = patient.stature_m * (1.0 + LIMB_LENGTH_REL_SD * z);
            if (STATURE_RANGE_M.0..=STATURE_RANGE_M.1).contains(&stature) {
                break;
            }
        }
        self.patient = Some(Patient {
            stature_m: stature,
            mass_kg: patient.mass_kg,
            sex: Some(sex),
        });
        if self.describe {
            self.deviations.push(Deviation {
                source: Source::BodySize,
                z: z.abs(),
                typical_z: typical_largest_z(1),
                detail: format!(
                    "limb lengths of a {:.3} m {} (patient {:.2} m)",
                    stature,
                    sex.name(),
                    patient.stature_m
                ),
            });
        }
    }

    /// The subject's kinematic chain (body size applied), or `None` to use the model's.
    pub fn chain(&self, model: &Model) -> Result<Option<Chain>> {
        match (&self.patient, &model.chain) {
            (Some(p), Some(base)) => Ok(Some(Chain::upper_limb(p.anthropometry(base.anthropometry())?))),
            (Some(_), None) => Err(Error::ModelLacks {
                model: model.name.clone(),
                message: "has no kinematic chain: the body-size source recomputes inertia from one".into(),
            }),
            (None, _) => Ok(None),
        }
    }

    /// The subject's limb in `posture` of `model`; `chain` is [`Subject::chain`]'s.
    pub fn limb(&self, model: &Model, posture: &Posture, chain: Option<&Chain>) -> Limb {
        let (inertia, hand, size) = match (chain, &model.chain) {
            (Some(c), Some(base)) => (
                c.inertia(&posture.angles_rad),
                Some(
                    c.hand_jacobian(&posture.angles_rad)
                        .fixed_view::<3, 7>(0, 0)
                        .into_owned(),
                ),
                c.anthropometry().stature_m / base.anthropometry().stature_m,
            ),
            _ => (posture.inertia, posture.hand_linear_jacobian(), 1.0),
        };
        let mut moment_arms = posture.moment_arms;
        if let Some(z) = &self.moment_arm_z {
            if let Some(sigma) = model
                .surface
                .as_ref()
                .and_then(|s| s.population_sigma(&posture.angles_rad))
            {
                moment_arms += z.component_mul(&sigma);
            }
        }
        moment_arms *= size;
        for (j, mut col) in moment_arms.column_iter_mut().enumerate() {
            col *= self.moment_arm_factor[j];
        }
        Limb {
            inertia,
            damping: posture.damping * (self.damping_factor * self.co_contraction.sqrt()),
            stiffness: posture.stiffness * (self.stiffness_factor * self.co_contraction),
            moment_arms,
            hand,
        }
    }

    /// The subject's force response C_j h_j(ω) (N/MVC) times its drive factor at ω (rad/s).
    pub fn force(&self, model: &Model, omega: f64) -> crate::dof::CVec50 {
        let peak = model
            .peak_forces()
            .component_mul(&self.peak_force_factor)
            .component_mul(&self.drive_factor);
        crate::propagation::force_response(&peak, &self.t1_s, &self.t2_s, omega)
    }
}
