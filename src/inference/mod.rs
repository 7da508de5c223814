//! From a patient's recorded tremor to the muscle drive that could cause it, with intervals.
//!
//! ## The model of the recording
//! With independent, random-phase drives to the 50 muscles, the model predicts the cross-spectral density
//! matrix of the measured DOF (a subset Ω of the seven) of one recording as
//!
//! ```text
//! S(f) = Σ_j p_j(f) g_j(f) g_j(f)ᴴ + diag(n),      S_ik = Σ_j p_j g_ij conj(g_kj) + δ_ik n_i
//! ```
//!
//! with `g_j(f)` column j of the transfer matrix G(ω) = Z⁻¹ M diag(C h(ω)) (rad/MVC) of the recording's
//! operating posture, restricted to Ω, and `p_j(f) ≥ 0` the drive's power spectral density (MVC²/Hz). The
//! conjugation convention is the one of [`crate::recording::spectrum::CrossSpectrum`]
//! (`S_ik = E[X_i conj(X_k)]`); the other one would turn every cross-spectrum's phase around
//! ([`Observation::with_conjugated_spectra`] exists to show that the fit then gets worse).
//!
//! **Parametrization.** One tremor oscillator drives every muscle: `p_j(f) = P_j s_r(f)`, with `P_j` the
//! drive's power in the band (MVC², shared by every recording: one drive) and `s_r(f) ≥ 0` the tremor's
//! spectral shape in recording r, normalized to `Σ_m s_r(f_m) Δf = 1` over the band's bins. The shape is
//! estimated from the data: first as `tr Ŝ(f) / Σ_ij |g_ij(f)|²` (the measured peak, with the model's gain
//! divided out), then by alternating a per-bin least-squares update of `s_r` with the fit of P
//! ([`InferenceSettings::iterations`] rounds), then by joint Gauss–Newton steps in (P, n, s) until the fit is
//! the optimum of its own linearization (alternation alone converges slowly on this bilinear model: after 4
//! rounds the joint optimum was often more than the intervals' threshold lower in χ²).
//!
//! **Sensor noise.** `n_i ≥ 0` is a white noise floor (rad²/Hz) per DOF and recording on the diagonal only:
//! independent sensors add no cross-spectrum. Without it the fit would explain the sensor's noise with
//! muscle drive.
//!
//! **Noise model of the estimate.** A Welch estimate of K segments (Hann, 50 % overlap: an effective
//! `K_eff = K / (1 + 2 ρ² (K − 1)/K)`, ρ = 0.1667 the overlap correlation of the Hann window) is, per bin,
//! complex Wishart to first order: `Cov(Ŝ_ik, Ŝ_lm) = S_il conj(S_km) / K_eff`. The entries of one bin are
//! strongly correlated (one muscle moves all of them with one realization of its drive), so the misfit of a
//! bin is the Gaussian approximation of the Whittle likelihood, `K_eff ‖L⁻¹ (Ŝ − S) L⁻ᴴ‖²_F` with
//! `S_ref = L Lᴴ`: weighting entries as independent would count one realization c² times and give
//! intervals far too narrow. Bins are taken as independent. The first round uses the measured `Ŝ` as
//! `S_ref`, later rounds the fitted `S` (so that a bin that came out high by chance is not down-weighted
//! for it). A summary's band powers are independent, each with its stated relative uncertainty.
//!
//! **The fit.** Least squares over the whitened diagonal and the real and imaginary parts of the whitened
//! off-diagonal terms of every bin of every recording: `χ²(P, n) = Σ_bins K_eff ‖L⁻¹(Ŝ − S)L⁻ᴴ‖²_F`, a convex QP
//! in `(P, n) ≥ 0` with `P_j ≤ ½` (an amplitude of at most 1 MVC), solved with Clarabel. Optional priors
//! choose among near-equivalent fits ([`Prior`]); they never enter the intervals.
//!
//! **Intervals.** For every muscle, the smallest and the largest `P_j` with `χ² ≤ χ²_min + Δ`, two SOCPs,
//! where `Δ = χ²₁(confidence) · max(1, χ²_min / ν) · 1.944`: the profile-likelihood threshold of one parameter
//! (6.63 at the default 99 %), inflated by the reduced χ² when the fit is worse than the noise model says
//! (ν = data − fitted parameters, the shape's bins included), and by the correlation of neighbouring Welch
//! bins, which the row-by-row χ² treats as independent ([`observation::HANN_BIN_CORRELATION_FACTOR`]). The
//! tremor shape is profiled out to first order: the programs range over the powers, the noise floors and a
//! change of the shape in every bin (the fit's linearization in the shape, which keeps it a non-negative
//! density of unit mass), so that a muscle's interval is not conditional on the shape that suits the best
//! fit. A summary CSV gives only powers: its rows are the diagonal at the peak with a stated relative
//! uncertainty ([`SUMMARY_RELATIVE_SD`]), and no phases.
//!
//! **What the recording cannot tell.** Muscles whose whitened design columns are nearly collinear
//! (cosine ≥ [`InferenceSettings::group_cosine`]) form identifiability groups, reported with the interval of
//! their combined amplitude. Each muscle enters through `g gᴴ`, which cannot see the sign of `g`: a muscle
//! and one whose column is the negative of it in the measured DOF (opposite moment arms) give identical
//! spectra, and are reported as antagonist pairs (EMG can tell them apart; kinematics cannot).
//!
//! ## Units of the result
//! Amplitudes are the tool's drive amplitudes ([`crate::plan::scenario::Drive`]): the peak amplitude `a_j` (MVC)
//! of a sinusoidal drive `a_j cos(ωt + φ_j)`, so `a_j = √(2 P_j)` (a sinusoid of peak a has variance a²/2).
//! Fed back with independent phases at the tremor peak frequency, `E|q_i|² / 2 = Σ_j |G_ij|² a_j² / 2` is the
//! band power of DOF i (rad²) that the drive explains.
//!
//! ```
//! use tremorplan::inference::{simulate, infer, InferenceSettings, Observation};
//! use tremorplan::recording::spectrum::{analyze, TremorOutcome};
//! let model = tremorplan::Model::embedded_default()?;
//! let posture = model.posture_at("P1", model.postures[0].angles_rad)?;
//! // FCU at 0.1 MVC, a 6 Hz tremor, 30 s of all seven DOF at 100 Hz, 25 dB SNR.
//! let patient = simulate::SyntheticPatient::new(vec![(28, 0.1)], 6.0, 0.3, 25.0, 7);
//! let recording = simulate::simulate(&model, &posture, &patient, &simulate::SimulationSettings::short(), 0)?;
//! let settings = InferenceSettings::default();
//! let TremorOutcome::Tremor(spectrum) = analyze(&recording, &settings.spectral)? else { panic!() };
//! let observation = Observation::from_spectrum(&spectrum, posture)?;
//! let fit = infer(&model, &[observation], &settings)?;
//! let fcu = &fit.muscles[28];
//! assert!(fcu.min_mvc <= 0.1 && 0.1 <= fcu.max_mvc, "{fcu:?}");
//! # Ok::<(), tremorplan::Error>(())
//! ```

pub mod band;
mod design;
pub mod drive_file;
mod fit;
pub mod identify;
pub mod observation;
pub mod posture;
mod profile;
pub mod sensor;
pub mod sensor_fit;
pub mod sensor_run;
pub mod sensor_simulate;
pub mod sensor_spectrum;
pub mod simulate;
pub mod solver;
pub mod warnings;

use serde::Serialize;

pub use drive_file::{InferredDrive, read_inferred_drive};
pub use fit::{
    CoherencePair, Inference, JOINT_STEPS, JOINT_TOLERANCE, MATTERS_MVC, MuscleEstimate, RecordingFit,
    ZERO_AMPLITUDE_MVC, fit_amplitudes, fit_gap, infer,
};
pub use identify::{AntagonistPair, Group};
pub use observation::{ChannelMap, Observation, SUMMARY_RELATIVE_SD};

use crate::error::{Error, Result};
use crate::recording::spectrum::{Band, SpectralSettings};

/// A prior that picks one among fits of nearly equal misfit. Stated in whitened units: a unit of a scaled
/// variable changes the prediction by one noise standard deviation (its design column has unit norm).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Prior {
    /// Plain non-negative least squares.
    None,
    /// `+ ½ Σ x̃_j²`: spreads power among muscles the recording cannot tell apart.
    Ridge,
    /// `+ Σ x̃_j` (L1 on non-negative powers): as few muscles as the data allow.
    Sparse,
}

impl Prior {
    /// Parses `none`, `ridge`, `sparse`.
    ///
    /// ```
    /// use tremorplan::inference::Prior;
    /// assert_eq!(Prior::parse("sparse").unwrap(), Prior::Sparse);
    /// assert!(Prior::parse("lasso").unwrap_err().to_string().contains("none, ridge, sparse"));
    /// ```
    pub fn parse(name: &str) -> Result<Prior> {
        match name {
            "none" => Ok(Prior::None),
            "ridge" => Ok(Prior::Ridge),
            "sparse" => Ok(Prior::Sparse),
            other => Err(Error::unknown("prior", other, ["none", "ridge", "sparse"], None)),
        }
    }

    /// The name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Prior::None => "none",
            Prior::Ridge => "ridge",
            Prior::Sparse => "sparse",
        }
    }
}

/// Settings of the inference, with documented defaults ([`InferenceSettings::default`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct InferenceSettings {
    /// The spectral analysis (band, resolution, checks); default [`SpectralSettings::default`] (4–12 Hz,
    /// 0.25 Hz). The fit uses every bin of the band.
    pub spectral: SpectralSettings,
    /// The prior (default [`Prior::None`]).
    pub prior: Prior,
    /// The confidence of each muscle's interval (default 0.99: Δχ² = 6.63 before inflation).
    pub confidence: f64,
    /// The largest drive amplitude considered (MVC, default 1): the bound of every interval.
    pub max_amplitude_mvc: f64,
    /// Muscles whose whitened design columns have at least this cosine are one identifiability group
    /// (default 0.98).
    pub group_cosine: f64,
    /// Alternating rounds of shape and weight updates before the joint Gauss–Newton steps (default 4: a
    /// start; the joint steps then converge in a few more).
    pub iterations: usize,
}

impl Default for InferenceSettings {
    fn default() -> Self {
        InferenceSettings {
            spectral: SpectralSettings::default(),
            prior: Prior::None,
            confidence: 0.99,
            max_amplitude_mvc: 1.0,
            group_cosine: 0.98,
            iterations: 4,
        }
    }
}

impl InferenceSettings {
    /// These settings with another band.
    ///
    /// ```
    /// use tremorplan::inference::InferenceSettings;
    /// use tremorplan::recording::spectrum::Band;
    /// let s = InferenceSettings::default().with_band(Band::new(3.0, 10.0).unwrap());
    /// assert_eq!(s.spectral.band.low_hz(), 3.0);
    /// ```
    pub fn with_band(self, band: Band) -> Self {
        InferenceSettings {
            spectral: self.spectral.with_band(band),
            ..self
        }
    }

    /// Checks every setting; the error names it and what is acceptable.
    ///
    /// ```
    /// let mut s = tremorplan::inference::InferenceSettings::default();
    /// s.confidence = 1.0;
    /// assert!(s.validate().is_err());
    /// ```
    pub fn validate(&self) -> Result<()> {
        self.spectral.validate()?;
        let bad = |what: &str, msg: String| Err(Error::usage(what, msg));
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return bad("confidence", format!("must be in (0, 1), found {}", self.confidence));
        }
        if !(self.max_amplitude_mvc > 0.0 && self.max_amplitude_mvc <= 1.0) {
            return bad(
                "max_amplitude_mvc",
                format!("must be in (0, 1] MVC, found {}", self.max_amplitude_mvc),
            );
        }
        if !(self.group_cosine > 0.0 && self.group_cosine <= 1.0) {
            return bad(
                "group_cosine",
                format!("must be in (0, 1], found {}", self.group_cosine),
            );
        }
        if !(1..=50).contains(&self.iterations) {
            return bad("iterations", format!("must be 1 to 50, found {}", self.iterations));
        }
        Ok(())
    }

    /// The profile-likelihood threshold of one parameter before inflation: the `confidence` quantile of χ²
    /// with one degree of freedom, `(Φ⁻¹((1 + confidence)/2))²`.
    ///
    /// ```
    /// let s = tremorplan::inference::InferenceSettings::default();
    /// assert!((s.chi2_quantile() - 6.635).abs() < 0.01);
    /// ```
    pub fn chi2_quantile(&self) -> f64 {
        let z = crate::stats::normal_quantile(0.5 * (1.0 + self.confidence));
        z * z
    }
}
