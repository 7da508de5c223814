//! Spectral analysis of a recording: the Welch cross-spectral density matrix of its channels and, per channel,
//! the tremor's peak frequency, band power, RMS and coherence.
//!
//! ## Conventions
//! - **Detrending.** Before anything else each channel's least-squares line (mean and linear trend over the
//!   whole recording) is removed. A channel whose residual RMS is at most [`FLAT_RELATIVE`] of its largest
//!   |value| (rounding residue of a constant or a pure ramp) is *flat*: its residual is set to exactly zero,
//!   so its spectrum, band power and coherence are exactly 0 rather than rounding noise.
//! - **Segments.** Welch's method: segments of `n` samples, hop `⌊n/2⌋` (50 % overlap), as many as fit from
//!   the first sample (samples after the last whole segment are not used). `n` is given
//!   ([`Resolution::Samples`]) or chosen from a requested resolution Δf ([`Resolution::Hz`]) as
//!   `n = ⌈f_s / Δf⌉`, so that the bin spacing `f_s / n` is at most Δf. No zero padding: bins are at
//!   `f_m = m f_s / n`, `m = 0 ..= ⌊n/2⌋`.
//! - **Window.** The periodic Hann window `w_t = ½ − ½ cos(2π t / n)`, `t = 0 .. n−1` (the DFT-even form used
//!   for spectral estimation), with power normalization `U = Σ_t w_t²` (`= 3n/8`).
//! - **Scaling (one-sided density).** With `X_i(f_m) = Σ_t w_t x_i(t₀ + t) e^{−2πj m t / n}` the DFT of
//!   segment `s` of channel `i` (the FFT's sign convention),
//!   `S_ik(f_m) = c_m / (f_s U K) · Σ_s X_i,s(f_m) conj(X_k,s(f_m))`, K segments, `c_m = 2` except at
//!   `f = 0` and (even `n`) the Nyquist bin, where `c_m = 1`. The unit is the channel unit squared per Hz
//!   (rad²/Hz), and `Σ_m S_ii(f_m) Δf` is the channel's power (variance of the detrended, windowed signal):
//!   band powers are integrals of `S_ii` over the band.
//! - **Conjugation.** `S_ik = E[X_i conj(X_k)]` ([`CsdConvention::XiConjXk`]), the convention of the model's
//!   prediction `S = Σ_j p_j g_j g_jᴴ` (`S_ik = Σ_j p_j g_ij conj(g_kj)`) with the phasor convention
//!   `x(t) = Re(X e^{jωt})` of `Z(ω) = K − ω²I + jωD`. So for `x_i = A_i cos(2πft + φ_i)`,
//!   `arg S_ik(f) = φ_i − φ_k`: positive when channel i leads channel k. `S` is Hermitian.
//! - **Band integrals.** A band `[f_lo, f_hi]` holds the bins whose frequency lies in it, ends included; band
//!   power is `Σ_band S_ii Δf` (rectangle rule), RMS its square root.
//! - **Peak.** The band's largest `S_ii` bin, refined by a parabola through the logarithms of that bin and
//!   its two neighbours (exact for a Gaussian line shape; for a Hann window within a few hundredths of a bin,
//!   see `tests/it/recordings.rs`), clamped to the band.
//! - **Coherence.** `|S_ik|² / (S_ii S_kk)` per bin, in [0, 1]; defined as 0 where either channel has no
//!   power (a flat channel), never NaN.
//!
//! ## Checks, before any work
//! The band's upper edge is below the Nyquist frequency `f_s / 2`; the recording lasts at least
//! [`SpectralSettings::min_band_cycles`] periods of the band's lowest frequency; a segment has at least
//! [`MIN_SEGMENT_SAMPLES`] samples; the recording holds at least [`SpectralSettings::min_segments`]
//! segments; the band holds at least [`MIN_BAND_BINS`] bins. Each failure is an error naming the
//! recording, the sampling rate and what was found and needed.
//!
//! ## No tremor
//! A recording all of whose channels are flat, or none of whose channels has at least
//! [`SpectralSettings::no_tremor_floor`] of its (detrended) power in the band, is the outcome
//! [`TremorOutcome::NoTremor`], which prints as "no tremor in 4–12 Hz: nothing to plan (...)".
//!
//! ## Cost
//! [`Welch`] keeps its FFT plans and buffers: analysing a second recording of the same shape allocates only
//! the results. No allocation per segment.

use num_complex::Complex64;
use realfft::RealFftPlanner;
use serde::Serialize;

use super::welch::{Averaged, SegmentAverager};
use super::{Quantity, Recording, short};
use crate::error::{Error, Location, Result, count};
use crate::finite::ensure_finite;

/// A channel is flat when its detrended RMS is at most this fraction of its largest |value|: only rounding
/// residue remains of a constant or a pure ramp (a real tremor of 1e-10 of the posture angle is far below
/// any sensor's noise).
pub const FLAT_RELATIVE: f64 = 1e-10;

/// The fewest samples in a Welch segment: fewer give a spectrum of a handful of bins, whatever the rate.
pub const MIN_SEGMENT_SAMPLES: usize = 8;

/// The fewest frequency bins the band must hold: the peak's parabolic refinement needs three.
pub const MIN_BAND_BINS: usize = 3;

/// A frequency band `[low_hz, high_hz]`, `0 < low_hz < high_hz`, both finite.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Band {
    low_hz: f64,
    high_hz: f64,
}

impl Band {
    /// The default tremor band, 4–12 Hz: essential, parkinsonian and dystonic tremor frequencies.
    pub const TREMOR: Band = Band {
        low_hz: 4.0,
        high_hz: 12.0,
    };

    /// A band; the error says what is acceptable.
    ///
    /// ```
    /// use tremorplan::recording::spectrum::Band;
    /// let b = Band::new(4.0, 8.0)?;
    /// assert_eq!(b.to_string(), "4–8 Hz");
    /// assert!(Band::new(8.0, 4.0).is_err());
    /// # Ok::<(), tremorplan::Error>(())
    /// ```
    pub fn new(low_hz: f64, high_hz: f64) -> Result<Band> {
        if !(low_hz.is_finite() && high_hz.is_finite() && low_hz > 0.0 && high_hz > low_hz) {
            return Err(Error::usage(
                "band",
                format!(
                    "{}–{} Hz is not a band; expected finite edges with 0 < low < high (e.g. 4–12 Hz)",
                    low_hz, high_hz
                ),
            ));
        }
        Ok(Band { low_hz, high_hz })
    }

    /// The lower edge (Hz).
    pub fn low_hz(self) -> f64 {
        self.low_hz
    }

    /// The upper edge (Hz).
    pub fn high_hz(self) -> f64 {
        self.high_hz
    }
}

impl std::fmt::Display for Band {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}–{} Hz", short(self.low_hz), short(self.high_hz))
    }
}

/// How fine the spectrum is: a bin spacing (Hz) from which the segment length is chosen, or a segment length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub enum Resolution {
    /// At most this bin spacing (Hz): segments of `⌈f_s / Δf⌉` samples.
    Hz(f64),
    /// Segments of exactly this many samples (bin spacing `f_s / n`).
    Samples(usize),
}

impl Resolution {
    /// The segment length for a sampling rate (Hz).
    ///
    /// ```
    /// use tremorplan::recording::spectrum::Resolution;
    /// assert_eq!(Resolution::Hz(0.25).segment_samples(100.0), 400);
    /// assert_eq!(Resolution::Hz(0.3).segment_samples(100.0), 334); // spacing 0.2994 Hz ≤ 0.3 Hz
    /// assert_eq!(Resolution::Samples(256).segment_samples(100.0), 256);
    /// ```
    pub fn segment_samples(self, sample_rate_hz: f64) -> usize {
        match self {
            // The small slack keeps 100 / 0.25 at 400 despite rounding in the quotient.
            Resolution::Hz(df) => {
                let n = (sample_rate_hz / df * (1.0 - 1e-12)).ceil();
                if n.is_finite() && n >= 1.0 {
                    n.min(usize::MAX as f64) as usize
                } else {
                    1
                }
            }
            Resolution::Samples(n) => n,
        }
    }
}

impl std::fmt::Display for Resolution {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Resolution::Hz(df) => write!(f, "{} Hz", short(*df)),
            Resolution::Samples(n) => write!(f, "{n}-sample segments"),
        }
    }
}

/// Settings of the spectral analysis, with documented defaults ([`SpectralSettings::default`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct SpectralSettings {
    /// The tremor band (default [`Band::TREMOR`], 4–12 Hz).
    pub band: Band,
    /// The resolution (default 0.25 Hz: a 6 Hz tremor's peak to ±0.125 Hz before refinement, with
    /// 4 s segments).
    pub resolution: Resolution,
    /// The fewest periods of the band's lowest frequency the recording must last (default 10: fewer cycles
    /// give no stable estimate of a tremor's amplitude).
    pub min_band_cycles: f64,
    /// The fewest Welch segments (default 2: one segment is a periodogram, with no averaging at all).
    pub min_segments: usize,
    /// The least fraction of a channel's detrended power that must lie in the band for the channel to show
    /// tremor (default 0.01, 1 %). Low on purpose: slow postural drift can carry most of a recording's power.
    pub no_tremor_floor: f64,
}

impl Default for SpectralSettings {
    fn default() -> Self {
        SpectralSettings {
            band: Band::TREMOR,
            resolution: Resolution::Hz(0.25),
            min_band_cycles: 10.0,
            min_segments: 2,
            no_tremor_floor: 0.01,
        }
    }
}

impl SpectralSettings {
    /// These settings with another band.
    pub fn with_band(self, band: Band) -> Self {
        SpectralSettings { band, ..self }
    }

    /// These settings with another resolution.
    pub fn with_resolution(self, resolution: Resolution) -> Self {
        SpectralSettings { resolution, ..self }
    }

    /// Checks the settings themselves (the recording is checked by [`Welch::analyze`]).
    ///
    /// ```
    /// use tremorplan::recording::spectrum::{Resolution, SpectralSettings};
    /// assert!(SpectralSettings::default().validate().is_ok());
    /// let bad = SpectralSettings::default().with_resolution(Resolution::Hz(-1.0));
    /// assert!(bad.validate().unwrap_err().to_string().contains("resolution"));
    /// ```
    pub fn validate(&self) -> Result<()> {
        // Re-check the band: its fields are private, but a deserialized or defaulted value goes through here.
        Band::new(self.band.low_hz, self.band.high_hz)?;
        match self.resolution {
            Resolution::Hz(df) if !(df.is_finite() && df > 0.0) => {
                return Err(Error::usage(
                    "resolution",
                    format!("{df} Hz; expected a positive frequency spacing such as 0.25 Hz"),
                ));
            }
            Resolution::Samples(n) if n < MIN_SEGMENT_SAMPLES => {
                return Err(Error::usage(
                    "resolution",
                    format!("{n}-sample segments; expected at least {MIN_SEGMENT_SAMPLES} samples"),
                ));
            }
            _ => {}
        }
        if !(self.min_band_cycles.is_finite() && self.min_band_cycles > 0.0) {
            return Err(Error::usage(
                "min_band_cycles",
                format!("{}; expected a positive number of periods", self.min_band_cycles),
            ));
        }
        if self.min_segments < 1 {
            return Err(Error::usage("min_segments", "0; expected at least 1 segment"));
        }
        if !(self.no_tremor_floor.is_finite() && (0.0..1.0).contains(&self.no_tremor_floor)) {
            return Err(Error::usage(
                "no_tremor_floor",
                format!("{}; expected a fraction in [0, 1)", self.no_tremor_floor),
            ));
        }
        Ok(())
    }
}

/// Which of the two conjugation conventions a cross-spectrum uses. There is one: the model's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub enum CsdConvention {
    /// `S_ik(f) = E[X_i(f) conj(X_k(f))]`: `arg S_ik = φ_i − φ_k`, matching the model's
    /// `S_ik = Σ_j p_j g_ij conj(g_kj)` (`S = Σ_j p_j g_j g_jᴴ`).
    XiConjXk,
}

/// The Welch cross-spectral density matrix of a recording's channels (see the module docs for every
/// convention): one Hermitian `c × c` matrix per frequency bin, in channel unit² per Hz.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct CrossSpectrum {
    source: String,
    channels: Vec<Quantity>,
    sample_rate_hz: f64,
    segment_samples: usize,
    segments: usize,
    window_power: f64,
    frequencies_hz: Vec<f64>,
    /// Bin-major: entry (m, i, k) at `(m c + i) c + k`.
    #[schemars(with = "Vec<(f64, f64)>")]
    values: Vec<Complex64>,
}

impl CrossSpectrum {
    /// The conjugation convention of every `CrossSpectrum`: `S_ik = E[X_i conj(X_k)]`.
    pub const CONVENTION: CsdConvention = CsdConvention::XiConjXk;

    /// The cross-spectrum of the recording `source`'s `channels` from a Welch average of their segments
    /// ([`super::welch::SegmentAverager::finish`]); every number is checked finite.
    ///
    /// # Errors
    /// If the channels are not the average's, or a number is not finite (the message names it).
    pub fn from_averaged(source: &str, channels: Vec<Quantity>, averaged: Averaged) -> Result<CrossSpectrum> {
        if channels.len() != averaged.channels {
            return Err(Error::Numerical(format!(
                "cross-spectrum of {source}: {} channels named for an average of {}",
                channels.len(),
                averaged.channels
            )));
        }
        let csd = CrossSpectrum {
            source: source.to_string(),
            channels,
            sample_rate_hz: averaged.sample_rate_hz,
            segment_samples: averaged.segment_samples,
            segments: averaged.segments,
            window_power: averaged.window_power,
            frequencies_hz: averaged.frequencies_hz,
            values: averaged.values,
        };
        // The guard walks every number through serde, which costs as much as the whole estimate for a
        // 60 s recording (a path string per element); a plain scan decides, and the guard names the culprit.
        if !csd.all_finite() {
            ensure_finite(&csd, &format!("cross-spectrum of {source}"))?;
        }
        Ok(csd)
    }

    /// Whether every number is finite (a plain scan).
    pub(crate) fn all_finite(&self) -> bool {
        self.values.iter().all(|v| v.re.is_finite() && v.im.is_finite())
            && self.frequencies_hz.iter().all(|f| f.is_finite())
            && self.window_power.is_finite()
            && self.sample_rate_hz.is_finite()
    }

    /// The recording it was computed from.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The channels, in the recording's order (matrix rows and columns).
    pub fn channels(&self) -> &[Quantity] {
        &self.channels
    }

    /// The index of a channel, if present.
    pub fn channel_index(&self, quantity: Quantity) -> Option<usize> {
        self.channels.iter().position(|q| *q == quantity)
    }

    /// The recording's sampling rate (Hz).
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    /// Samples per Welch segment (`n`).
    pub fn segment_samples(&self) -> usize {
        self.segment_samples
    }

    /// Number of segments averaged (`K`).
    pub fn segments(&self) -> usize {
        self.segments
    }

    /// The window's power normalization `U = Σ w_t²` (dimensionless).
    pub fn window_power(&self) -> f64 {
        self.window_power
    }

    /// The bin spacing Δf = f_s / n (Hz).
    pub fn resolution_hz(&self) -> f64 {
        self.sample_rate_hz / self.segment_samples as f64
    }

    /// The bins' frequencies (Hz), `m f_s / n` for `m = 0 ..= ⌊n/2⌋`.
    pub fn frequencies_hz(&self) -> &[f64] {
        &self.frequencies_hz
    }

    /// `S_ik` at bin `m` (unit²/Hz), `S_ik = E[X_i conj(X_k)]`.
    ///
    /// # Panics
    /// If `m`, `i` or `k` is out of range.
    pub fn get(&self, m: usize, i: usize, k: usize) -> Complex64 {
        let c = self.channels.len();
        assert!(i < c && k < c, "channel index out of range");
        self.values[(m * c + i) * c + k]
    }

    /// The `c × c` matrix S(f_m) (unit²/Hz), rows and columns in [`CrossSpectrum::channels`] order.
    ///
    /// ```
    /// # use tremorplan::recording::{Channel, Quantity, Recording, Unit, spectrum};
    /// # use tremorplan::Dof;
    /// # let t: Vec<f64> = (0..2000).map(|n| n as f64 / 100.0).collect();
    /// # let ch = |d, phase: f64| Channel { quantity: Quantity::Dof(d), unit: Unit::Radian,
    /// #     samples: t.iter().map(|t| (2.0 * std::f64::consts::PI * 6.0 * t + phase).cos()).collect() };
    /// # let rec = Recording::new("doc", t.clone(), vec![ch(Dof::Wfe, 0.5), ch(Dof::Fps, 0.0)])?;
    /// let csd = spectrum::cross_spectrum(&rec, &spectrum::SpectralSettings::default())?;
    /// let m = csd.bin_of(6.0);
    /// let s = csd.matrix(m);
    /// assert!((s[(0, 1)].arg() - 0.5).abs() < 1e-6); // WFE leads FPS by 0.5 rad
    /// assert_eq!(s[(1, 0)], s[(0, 1)].conj());
    /// # Ok::<(), tremorplan::Error>(())
    /// ```
    pub fn matrix(&self, m: usize) -> nalgebra::DMatrix<Complex64> {
        let c = self.channels.len();
        nalgebra::DMatrix::from_fn(c, c, |i, k| self.values[(m * c + i) * c + k])
    }

    /// The bin nearest to `f_hz` (clamped to the bins).
    pub fn bin_of(&self, f_hz: f64) -> usize {
        let m = (f_hz / self.resolution_hz()).round();
        if m.is_nan() || m < 0.0 {
            0
        } else {
            (m as usize).min(self.frequencies_hz.len() - 1)
        }
    }

    /// The bins whose frequency lies in `band`, ends included.
    pub fn bins_in(&self, band: Band) -> std::ops::Range<usize> {
        let df = self.resolution_hz();
        // A relative slack so that a band edge at a bin's frequency includes that bin despite rounding.
        let first = ((band.low_hz / df) * (1.0 - 1e-12)).ceil().max(0.0) as usize;
        let last = ((band.high_hz / df) * (1.0 + 1e-12)).floor().max(0.0) as usize;
        let n = self.frequencies_hz.len();
        first.min(n)..(last + 1).min(n).max(first.min(n))
    }

    /// The power spectral density `S_ii` of channel `i` (unit²/Hz), one value per bin.
    pub fn psd(&self, i: usize) -> Vec<f64> {
        (0..self.frequencies_hz.len()).map(|m| self.get(m, i, i).re).collect()
    }

    /// The power of channel `i` in `band` (unit²): `Σ_band S_ii Δf`.
    pub fn band_power(&self, i: usize, band: Band) -> f64 {
        self.bins_in(band).map(|m| self.get(m, i, i).re).sum::<f64>() * self.resolution_hz()
    }

    /// The power of channel `i` over all bins (unit²): the variance of the detrended, windowed channel.
    pub fn total_power(&self, i: usize) -> f64 {
        (0..self.frequencies_hz.len())
            .map(|m| self.get(m, i, i).re)
            .sum::<f64>()
            * self.resolution_hz()
    }

    /// The coherence `|S_ik|² / (S_ii S_kk)` of channels `i` and `k` per bin, in [0, 1]; 0 where either
    /// channel has no power.
    pub fn coherence(&self, i: usize, k: usize) -> Vec<f64> {
        (0..self.frequencies_hz.len())
            .map(|m| coherence_of(self.get(m, i, k), self.get(m, i, i).re, self.get(m, k, k).re))
            .collect()
    }

    /// The coherence of channels `i` and `k` over `band`: `|Σ S_ik|² / (Σ S_ii · Σ S_kk)` over the band's
    /// bins, in [0, 1] (1 when the two move together with one phase across the band); 0 when either has no
    /// power in the band.
    pub fn band_coherence(&self, i: usize, k: usize, band: Band) -> f64 {
        let (mut sik, mut sii, mut skk) = (Complex64::new(0.0, 0.0), 0.0, 0.0);
        for m in self.bins_in(band) {
            sik += self.get(m, i, k);
            sii += self.get(m, i, i).re;
            skk += self.get(m, k, k).re;
        }
        coherence_of(sik, sii, skk)
    }
}

fn coherence_of(sik: Complex64, sii: f64, skk: f64) -> f64 {
    let denominator = sii * skk;
    if denominator > 0.0 && denominator.is_finite() {
        (sik.norm_sqr() / denominator).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// A channel's tremor peak within the band.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Peak {
    /// The peak frequency (Hz), refined between bins, within the band.
    pub hz: f64,
    /// `S_ii` at the peak's bin (unit²/Hz).
    pub density: f64,
    /// True when the largest bin is the band's first or last: the spectrum may peak outside the band.
    pub at_band_edge: bool,
}

/// One channel's tremor in the band.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct ChannelTremor {
    /// The channel.
    pub quantity: Quantity,
    /// True when the channel is flat (constant or a pure ramp): no peak, powers 0.
    pub flat: bool,
    /// The band's peak, `None` for a flat channel.
    pub peak: Option<Peak>,
    /// Power in the band (rad²): `Σ_band S_ii Δf`.
    pub band_power_rad2: f64,
    /// RMS in the band (rad): `√band_power_rad2`.
    pub rms_rad: f64,
    /// Power over all bins (rad²), after detrending.
    pub total_power_rad2: f64,
    /// `band_power_rad2 / total_power_rad2` (0 for a flat channel).
    pub band_fraction: f64,
    /// Whether the channel shows tremor: not flat and `band_fraction ≥ no_tremor_floor`.
    pub tremor: bool,
}

/// The spectral analysis of a recording with tremor.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct TremorSpectrum {
    /// The band analysed.
    pub band: Band,
    /// The cross-spectral density matrix.
    pub csd: CrossSpectrum,
    /// Per channel, in the recording's order.
    pub channels: Vec<ChannelTremor>,
}

impl TremorSpectrum {
    /// The result for a channel, if present.
    pub fn channel(&self, quantity: Quantity) -> Option<&ChannelTremor> {
        self.channels.iter().find(|c| c.quantity == quantity)
    }

    /// The band coherence of two channels (see [`CrossSpectrum::band_coherence`]).
    pub fn band_coherence(&self, i: usize, k: usize) -> f64 {
        self.csd.band_coherence(i, k, self.band)
    }

    /// The tremor's peak (Hz): the peak of the channel with the most band power; `None` if every channel is
    /// flat.
    pub fn peak_hz(&self) -> Option<f64> {
        self.channels
            .iter()
            .filter(|c| c.peak.is_some())
            .max_by(|a, b| a.band_power_rad2.total_cmp(&b.band_power_rad2))
            .and_then(|c| c.peak.map(|p| p.hz))
    }

    /// The same analysis over another band: the cross-spectrum holds every bin and a band only selects them,
    /// so this is what [`analyze`] gives from the same samples with `settings` and `band`, without reading
    /// them again (the no-tremor verdict included: `band` must hold enough of the power).
    ///
    /// ```
    /// use tremorplan::recording::{Channel, Quantity, Recording, Unit, spectrum::*};
    /// use tremorplan::Dof;
    /// let t: Vec<f64> = (0..6000).map(|n| n as f64 / 100.0).collect();
    /// let x = t.iter().map(|t| 0.01 * (2.0 * std::f64::consts::PI * 3.75 * t).sin()).collect();
    /// let rec = Recording::new("pd.csv", t, vec![Channel { quantity: Quantity::Dof(Dof::Wfe), unit: Unit::Radian, samples: x }])?;
    /// let settings = SpectralSettings::default(); // 4-12 Hz
    /// let TremorOutcome::Tremor(s) = analyze(&rec, &settings)? else { panic!() };
    /// assert_eq!(s.peak_hz(), Some(4.0)); // the band's edge: the tremor lies below it
    /// let TremorOutcome::Tremor(wide) = s.within(Band::new(2.0, 12.0)?, &settings)? else { panic!() };
    /// assert!((wide.peak_hz().unwrap() - 3.75).abs() < 0.05);
    /// # Ok::<(), tremorplan::Error>(())
    /// ```
    pub fn within(&self, band: Band, settings: &SpectralSettings) -> Result<TremorOutcome> {
        let flat: Vec<bool> = self.channels.iter().map(|c| c.flat).collect();
        outcome(self.csd.clone(), &flat, &settings.with_band(band))
    }
}

/// Why a recording shows no tremor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub enum NoTremorReason {
    /// Every channel is flat (constant or a pure ramp).
    AllChannelsFlat,
    /// No channel has `floor` of its power in the band; `largest` is the largest fraction, in `channel`.
    BelowFloor {
        /// The largest band fraction of any channel.
        largest: f64,
        /// The channel that has it.
        channel: Quantity,
        /// The floor ([`SpectralSettings::no_tremor_floor`]).
        floor: f64,
    },
}

/// The outcome "no tremor in the band": nothing to plan. Prints as the message for the user.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct NoTremor {
    /// The recording.
    pub source: String,
    /// The band.
    pub band: Band,
    /// Why.
    pub reason: NoTremorReason,
    /// Per channel, in the recording's order (all finite).
    pub channels: Vec<ChannelTremor>,
}

impl std::fmt::Display for NoTremor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: no tremor in {}: nothing to plan (", self.source, self.band)?;
        match self.reason {
            NoTremorReason::AllChannelsFlat => write!(f, "every channel is constant")?,
            NoTremorReason::BelowFloor {
                largest,
                channel,
                floor,
            } => write!(
                f,
                "at most {:.2} % of a channel's power is in the band ({channel}); the floor is {} %",
                largest * 100.0,
                short(floor * 100.0)
            )?,
        }
        write!(f, ")")
    }
}

/// The result of [`analyze`]: tremor with its spectra, or none.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
#[allow(clippy::large_enum_variant)] // returned once per recording
pub enum TremorOutcome {
    /// At least one channel shows tremor in the band.
    Tremor(TremorSpectrum),
    /// No channel does.
    NoTremor(NoTremor),
}

/// The Welch estimator, keeping FFT plans and buffers between recordings.
pub struct Welch {
    planner: RealFftPlanner<f64>,
    averager: Option<SegmentAverager>,
    detrended: Vec<f64>,
}

impl std::fmt::Debug for Welch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Welch")
            .field(
                "segment_samples",
                &self.averager.as_ref().map_or(0, |a| a.segment_samples()),
            )
            .finish_non_exhaustive()
    }
}

impl Default for Welch {
    fn default() -> Self {
        Welch::new()
    }
}

/// The shape of an analysis, derived and checked before any work.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shape {
    /// Samples per segment.
    pub(crate) n: usize,
    /// Samples between segment starts.
    pub(crate) hop: usize,
    /// Segments that fit.
    pub(crate) segments: usize,
}

impl Welch {
    /// An estimator with no plans yet.
    pub fn new() -> Welch {
        Welch {
            planner: RealFftPlanner::new(),
            averager: None,
            detrended: Vec::new(),
        }
    }

    /// Checks that `recording` can be analysed in `settings.band`: the Nyquist, cycle and band-bin checks,
    /// then the segment checks of [`Welch::cross_spectrum`].
    fn check_band(recording: &Recording, settings: &SpectralSettings) -> Result<Shape> {
        check_band(
            recording.source(),
            recording.sample_rate_hz(),
            recording.len(),
            settings,
        )
    }

    fn check_segments(recording: &Recording, settings: &SpectralSettings) -> Result<Shape> {
        check_segments(
            recording.source(),
            recording.sample_rate_hz(),
            recording.len(),
            settings,
        )
    }
    /// The cross-spectral density matrix of `recording`'s channels at `settings.resolution` (the band is
    /// not used). Checks the segment length and count first.
    pub fn cross_spectrum(&mut self, recording: &Recording, settings: &SpectralSettings) -> Result<CrossSpectrum> {
        let shape = Self::check_segments(recording, settings)?;
        let (csd, _) = self.compute(recording, &shape)?;
        Ok(csd)
    }

    /// The full analysis (see the module docs): every check first, then the cross-spectrum, per-channel
    /// results and the tremor verdict.
    ///
    /// ```
    /// use tremorplan::recording::{Channel, Quantity, Recording, Unit, spectrum::*};
    /// use tremorplan::Dof;
    /// let t: Vec<f64> = (0..3000).map(|n| n as f64 / 100.0).collect();
    /// let still = Channel { quantity: Quantity::Dof(Dof::Efe), unit: Unit::Radian, samples: vec![1.2; 3000] };
    /// let rec = Recording::new("still.csv", t, vec![still])?;
    /// let mut welch = Welch::new();
    /// let settings = SpectralSettings::default().with_band(Band::new(4.0, 8.0)?);
    /// match welch.analyze(&rec, &settings)? {
    ///     TremorOutcome::NoTremor(none) => assert_eq!(
    ///         none.to_string(),
    ///         "still.csv: no tremor in 4–8 Hz: nothing to plan (every channel is constant)"
    ///     ),
    ///     TremorOutcome::Tremor(_) => unreachable!(),
    /// }
    /// # Ok::<(), tremorplan::Error>(())
    /// ```
    pub fn analyze(&mut self, recording: &Recording, settings: &SpectralSettings) -> Result<TremorOutcome> {
        let shape = Self::check_band(recording, settings)?;
        let (csd, flat) = self.compute(recording, &shape)?;
        outcome(csd, &flat, settings)
    }

    /// Detrends, windows, transforms and averages. Returns the cross-spectrum and which channels are flat.
    fn compute(&mut self, recording: &Recording, shape: &Shape) -> Result<(CrossSpectrum, Vec<bool>)> {
        let Shape { n, hop, segments } = *shape;
        let len = recording.len();
        let c = recording.channels().len();
        // Plans and buffers: made once per segment length and channel count, reused across recordings.
        let averager = match self.averager.take() {
            Some(mut a) if a.segment_samples() == n && a.channels() == c => {
                a.reset();
                a
            }
            _ => SegmentAverager::with_planner(&mut self.planner, n, c),
        };
        let averager = self.averager.insert(averager);
        let flat = detrend(recording, &mut self.detrended);
        for s in 0..segments {
            averager.add(&self.detrended, len, s * hop)?;
        }
        let quantities = recording.channels().iter().map(|ch| ch.quantity).collect();
        let csd = CrossSpectrum::from_averaged(
            recording.source(),
            quantities,
            averager.finish(recording.sample_rate_hz())?,
        )?;
        Ok((csd, flat))
    }
}

/// Removes each channel's whole-recording least-squares line (on the sample index: the sampling is
/// uniform) into `detrended`; a channel whose residual is below [`FLAT_RELATIVE`] of its largest value is
/// flat (zeroed, and reported `true`).
fn detrend(recording: &Recording, detrended: &mut Vec<f64>) -> Vec<bool> {
    let len = recording.len();
    let c = recording.channels().len();
    detrended.clear();
    detrended.resize(c * len, 0.0);
    let mut flat = vec![false; c];
    let centre = (len - 1) as f64 / 2.0;
    let sxx: f64 = (0..len).map(|t| (t as f64 - centre).powi(2)).sum();
    for (ch, channel) in recording.channels().iter().enumerate() {
        let x = &channel.samples;
        let mean = x.iter().sum::<f64>() / len as f64;
        let sxy: f64 = x
            .iter()
            .enumerate()
            .map(|(t, v)| (t as f64 - centre) * (v - mean))
            .sum();
        let slope = sxy / sxx;
        let out = &mut detrended[ch * len..(ch + 1) * len];
        let mut ss = 0.0;
        for (t, (o, v)) in out.iter_mut().zip(x).enumerate() {
            *o = v - mean - slope * (t as f64 - centre);
            ss += *o * *o;
        }
        let largest = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if (ss / len as f64).sqrt() <= FLAT_RELATIVE * largest {
            flat[ch] = true;
            out.fill(0.0);
        }
    }

    flat
}

/// The per-channel results and the tremor verdict of a cross-spectrum (`flat[i]`: channel i is flat).
pub(crate) fn outcome(csd: CrossSpectrum, flat: &[bool], settings: &SpectralSettings) -> Result<TremorOutcome> {
    let band = settings.band;
    let bins = csd.bins_in(band);
    let channels: Vec<ChannelTremor> = (0..csd.channels.len())
        .map(|i| {
            let quantity = csd.channels[i];
            if flat[i] {
                return ChannelTremor {
                    quantity,
                    flat: true,
                    peak: None,
                    band_power_rad2: 0.0,
                    rms_rad: 0.0,
                    total_power_rad2: 0.0,
                    band_fraction: 0.0,
                    tremor: false,
                };
            }
            let band_power = csd.band_power(i, band);
            let total = csd.total_power(i);
            let band_fraction = if total > 0.0 {
                (band_power / total).clamp(0.0, 1.0)
            } else {
                0.0
            };
            ChannelTremor {
                quantity,
                flat: false,
                peak: peak(&csd, i, bins.clone(), band),
                band_power_rad2: band_power,
                rms_rad: band_power.sqrt(),
                total_power_rad2: total,
                band_fraction,
                tremor: band_power > 0.0 && band_fraction >= settings.no_tremor_floor,
            }
        })
        .collect();
    ensure_finite(&channels, &format!("tremor spectrum of {}", csd.source()))?;
    if channels.iter().any(|c| c.tremor) {
        return Ok(TremorOutcome::Tremor(TremorSpectrum { band, csd, channels }));
    }
    let reason = match channels
        .iter()
        .filter(|c| !c.flat)
        .max_by(|a, b| a.band_fraction.total_cmp(&b.band_fraction))
    {
        None => NoTremorReason::AllChannelsFlat,
        Some(c) => NoTremorReason::BelowFloor {
            largest: c.band_fraction,
            channel: c.quantity,
            floor: settings.no_tremor_floor,
        },
    };
    Ok(TremorOutcome::NoTremor(NoTremor {
        source: csd.source().to_string(),
        band,
        reason,
        channels,
    }))
}

/// The checks of [`Welch::analyze`] for a recording `source` of `len` samples at `fs` Hz: the Nyquist, cycle
/// and band-bin checks, then those of [`check_segments`].
pub(crate) fn check_band(source: &str, fs: f64, len: usize, settings: &SpectralSettings) -> Result<Shape> {
    settings.validate()?;

    let band = settings.band;
    let here = Location::file(source);
    let nyquist = fs / 2.0;
    if band.high_hz >= nyquist {
        return Err(Error::Invalid {
            location: here,
            message: format!(
                "sampled at {} Hz, the recording resolves frequencies below {} Hz (the Nyquist frequency) \
                     only; the band {band} needs an upper edge below {} Hz, or a sampling rate above {} Hz",
                short(fs),
                short(nyquist),
                short(nyquist),
                short(2.0 * band.high_hz)
            ),
        });
    }
    let needed_s = settings.min_band_cycles / band.low_hz;
    if (len as f64 / fs) < needed_s {
        return Err(Error::Invalid {
            location: here,
            message: format!(
                "the recording lasts {} s ({} at {} Hz); {} periods of the band's lowest frequency \
                     ({} Hz, band {band}) need at least {} s",
                short(len as f64 / fs),
                count(len, "sample"),
                short(fs),
                short(settings.min_band_cycles),
                short(band.low_hz),
                short(needed_s)
            ),
        });
    }
    let shape = check_segments(source, fs, len, settings)?;
    let df = fs / shape.n as f64;
    let bins = ((band.high_hz / df) * (1.0 + 1e-12)).floor() - ((band.low_hz / df) * (1.0 - 1e-12)).ceil() + 1.0;
    if bins < MIN_BAND_BINS as f64 {
        return Err(Error::Invalid {
            location: Location::file(source),
            message: format!(
                "at a bin spacing of {} Hz ({}, {} Hz sampling) the band {band} holds {}; expected at least \
                     {MIN_BAND_BINS} (a finer resolution)",
                short(df),
                settings.resolution,
                short(fs),
                count(bins.max(0.0) as usize, "frequency bin")
            ),
        });
    }
    Ok(shape)
}

/// The segment checks of [`Welch::cross_spectrum`] for a recording `source` of `len` samples at `fs` Hz.
pub(crate) fn check_segments(source: &str, fs: f64, len: usize, settings: &SpectralSettings) -> Result<Shape> {
    settings.validate()?;
    let n = settings.resolution.segment_samples(fs);
    let here = || Location::file(source);
    if n < MIN_SEGMENT_SAMPLES {
        return Err(Error::Invalid {
            location: here(),
            message: format!(
                "a resolution of {} at {} Hz sampling gives segments of {}; expected at least \
                     {MIN_SEGMENT_SAMPLES} (a finer resolution)",
                settings.resolution,
                short(fs),
                count(n, "sample")
            ),
        });
    }
    let hop = n / 2;
    let needed = (settings.min_segments - 1).saturating_mul(hop).saturating_add(n);
    if len < needed {
        return Err(Error::Invalid {
            location: here(),
            message: format!(
                "at a resolution of {} a Welch segment is {} ({} s at {} Hz); {} with 50 % overlap need {} \
                     ({} s), the recording has {} ({} s); expected a longer recording or a coarser resolution",
                settings.resolution,
                count(n, "sample"),
                short(n as f64 / fs),
                short(fs),
                count(settings.min_segments, "segment"),
                count(needed, "sample"),
                short(needed as f64 / fs),
                count(len, "sample"),
                short(len as f64 / fs),
            ),
        });
    }
    Ok(Shape {
        n,
        hop,
        segments: (len - n) / hop + 1,
    })
}

/// The band's largest bin of `S_ii`, refined by a parabola through the logarithms of it and its neighbours.
fn peak(csd: &CrossSpectrum, i: usize, bins: std::ops::Range<usize>, band: Band) -> Option<Peak> {
    let (first, last) = (bins.start, bins.end.checked_sub(1)?);
    // The first largest bin: ties resolve to the lower frequency, deterministically.
    let mut m = first;
    for b in bins {
        if csd.get(b, i, i).re > csd.get(m, i, i).re {
            m = b;
        }
    }
    let density = csd.get(m, i, i).re;
    if density <= 0.0 {
        return None;
    }
    let mut offset = 0.0;
    if m >= 1 && m + 1 < csd.frequencies_hz.len() {
        let (a, b) = (csd.get(m - 1, i, i).re, csd.get(m + 1, i, i).re);
        if a > 0.0 && b > 0.0 {
            let (la, lb, lc) = (a.ln(), density.ln(), b.ln());
            let curvature = la - 2.0 * lb + lc;
            if curvature < 0.0 {
                offset = (0.5 * (la - lc) / curvature).clamp(-0.5, 0.5);
            }
        }
    }
    let hz = ((m as f64 + offset) * csd.resolution_hz()).clamp(band.low_hz, band.high_hz);
    Some(Peak {
        hz,
        density,
        at_band_edge: m == first || m == last,
    })
}

/// The cross-spectrum of a recording with a fresh [`Welch`] (see [`Welch::cross_spectrum`]).
pub fn cross_spectrum(recording: &Recording, settings: &SpectralSettings) -> Result<CrossSpectrum> {
    Welch::new().cross_spectrum(recording, settings)
}

/// The analysis of a recording with a fresh [`Welch`] (see [`Welch::analyze`]); to analyse many recordings,
/// keep one `Welch` and call [`Welch::analyze`].
///
/// ```
/// use tremorplan::recording::{Channel, Quantity, Recording, Unit, spectrum::*};
/// use tremorplan::Dof;
/// let t: Vec<f64> = (0..1000).map(|n| n as f64 / 100.0).collect();
/// let x = t.iter().map(|t| (2.0 * std::f64::consts::PI * 6.0 * t).sin()).collect();
/// let rec = Recording::new("10s.csv", t, vec![Channel { quantity: Quantity::Dof(Dof::Wfe), unit: Unit::Radian, samples: x }])?;
/// // 10 s is enough for 10 periods of 4 Hz, but not for two 4 s segments at 0.1 Hz.
/// let fine = SpectralSettings::default().with_resolution(Resolution::Hz(0.1));
/// let e = analyze(&rec, &fine).unwrap_err().to_string();
/// assert!(e.contains("2 segments with 50 % overlap need 1500 samples"), "{e}");
/// assert!(matches!(analyze(&rec, &SpectralSettings::default())?, TremorOutcome::Tremor(_)));
/// # Ok::<(), tremorplan::Error>(())
/// ```
pub fn analyze(recording: &Recording, settings: &SpectralSettings) -> Result<TremorOutcome> {
    Welch::new().analyze(recording, settings)
}
