//! What one recording tells the fit: its measured cross-spectra over the band, at its operating posture.

use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::Serialize;

use crate::dof::Dof;
use crate::error::{Error, Location, Result};
use crate::model::Posture;
use crate::recording::spectrum::{Band, SpectralSettings, TremorOutcome, TremorSpectrum};
use crate::recording::{Quantity, TremorSummary};

/// The overlap correlation of the periodic Hann window at 50 % overlap (Welch 1967; Harris 1978, table 1):
/// the variance of a Welch estimate is that of `K / (1 + 2 ρ² (K − 1)/K)` independent segments.
pub const HANN_OVERLAP_CORRELATION: f64 = 0.1667;

/// The variance inflation of a smooth sum over the bins of a Hann-windowed Welch estimate: adjacent bins are
/// not independent. The DFT values of one Hann-windowed segment at bins k apart correlate by
/// `ρ_k = Σ w_n² e^{−2πikn/N} / Σ w_n²`: ρ₁ = −2/3, ρ₂ = 1/6, 0 beyond (w² = ¼(3/2 − 2 cos θ + ½ cos 2θ)), so the
/// power estimates correlate by |ρ_k|² = 4/9 and 1/36, and a quantity spread smoothly over many bins (a
/// muscle's contribution) is known `1 + 2(4/9 + 1/36) = 1.944` times less well than independent bins would
/// say. The intervals' threshold is multiplied by it; the χ² of the fit (row by row) is not.
pub const HANN_BIN_CORRELATION_FACTOR: f64 = 1.0 + 2.0 * (4.0 / 9.0 + 1.0 / 36.0);

/// The relative standard deviation taken for a summary's band power (a per-DOF RMS known to ±5 %, so its
/// power to ±10 %): such systems report no segment count from which to derive it.
pub const SUMMARY_RELATIVE_SD: f64 = 0.1;

/// How the variance of a measured entry is modelled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub enum EstimateNoise {
    /// A Welch estimate of `effective_segments` independent segments (complex Wishart, see the module docs).
    Welch {
        /// K_eff.
        effective_segments: f64,
    },
    /// A summary: each band power known to this relative standard deviation; no cross-spectra.
    Summary {
        /// The relative standard deviation of a power.
        relative_sd: f64,
    },
}

/// What a recording's channels measure, as a linear map from the seven joint rotations.
///
/// The fit predicts the channels' cross-spectra as `S_y(f) = H(f) S_q(f) H(f)ᴴ` with `S_q` the joint
/// rotations' (rad²/Hz) and `H(f)` a complex `c × 7` matrix per bin: a selection matrix for joint angles,
/// the linearized sensor model for an inertial sensor ([`crate::inference::sensor`]).
#[derive(Debug, Clone, PartialEq)]
pub enum ChannelMap {
    /// The channels are these DH joint angles (rad), in DOF order: `H` selects their rows.
    Dofs(Vec<Dof>),
    /// The channels of a sensor: names, units and `H(f_m)` per bin of the observation.
    Sensor(SensorChannels),
}

/// The channels of an inertial sensor and their map from joint rotations.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorChannels {
    /// Channel names (`gyro_x`, …, `acc_z`), the rows of every matrix.
    pub names: Vec<String>,
    /// Each channel's unit (`rad/s`, `m/s^2`).
    pub units: Vec<String>,
    /// `H(f_m)`, one `c × 7` complex matrix per bin (channel unit per rad).
    pub per_bin: Vec<DMatrix<Complex64>>,
}

impl ChannelMap {
    /// The number of channels.
    pub fn len(&self) -> usize {
        match self {
            ChannelMap::Dofs(d) => d.len(),
            ChannelMap::Sensor(s) => s.names.len(),
        }
    }

    /// True with no channel.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The channels' names (`WFE`, `gyro_x`).
    pub fn names(&self) -> Vec<String> {
        match self {
            ChannelMap::Dofs(d) => d.iter().map(|d| d.name().to_string()).collect(),
            ChannelMap::Sensor(s) => s.names.clone(),
        }
    }

    /// The channels' units (`rad`, `rad/s`, `m/s^2`).
    pub fn units(&self) -> Vec<String> {
        match self {
            ChannelMap::Dofs(d) => vec!["rad".to_string(); d.len()],
            ChannelMap::Sensor(s) => s.units.clone(),
        }
    }

    /// `H` at bin `m`: `c × 7`, channel unit per rad of joint rotation.
    ///
    /// ```
    /// use tremorplan::inference::observation::ChannelMap;
    /// use tremorplan::Dof;
    /// let h = ChannelMap::Dofs(vec![Dof::Fps, Dof::Wfe]).at_bin(0);
    /// assert_eq!((h.nrows(), h.ncols()), (2, 7));
    /// assert_eq!(h[(1, 5)].re, 1.0);
    /// assert_eq!(h.iter().map(|v| v.re).sum::<f64>(), 2.0);
    /// ```
    pub fn at_bin(&self, m: usize) -> DMatrix<Complex64> {
        match self {
            ChannelMap::Dofs(d) => DMatrix::from_fn(d.len(), crate::dof::N_DOF, |i, k| {
                Complex64::new(if d[i].index() == k { 1.0 } else { 0.0 }, 0.0)
            }),
            ChannelMap::Sensor(s) => s.per_bin[m].clone(),
        }
    }
}

/// One recording as the fit sees it: what its channels measure, the bins of the band and the cross-spectral
/// matrix at each (channel unit²/Hz: rad²/Hz for joint angles), its operating posture and its noise model.
#[derive(Debug, Clone)]
pub struct Observation {
    /// The recording's file.
    pub source: String,
    /// The operating posture (mean joint angles, or a tabulated posture).
    pub posture: Posture,
    /// The measured channels (rows and columns of every matrix) and their map from joint rotations.
    pub map: ChannelMap,
    /// The bins' frequencies (Hz).
    pub frequencies_hz: Vec<f64>,
    /// The bin spacing Δf (Hz).
    pub resolution_hz: f64,
    /// Ŝ(f_m), one `c × c` Hermitian matrix per bin (rad²/Hz); a summary has one bin and no phases.
    pub measured: Vec<DMatrix<Complex64>>,
    /// The variance model of the measured entries.
    pub noise: EstimateNoise,
    /// The tremor's peak frequency (Hz): the peak of the channel with the most band power.
    pub peak_hz: f64,
    /// Whether off-diagonal entries (phases) are measured: false for a summary.
    pub has_phases: bool,
    /// Whether the fit adds a white sensor-noise floor per DOF (true for time series).
    pub noise_floor: bool,
}

/// A recording read for the fit: a summary's observation, or an angle recording's spectrum (analysed in the
/// settings' band) at its operating posture.
pub enum Recorded {
    /// A summary: its band powers are its own, no band moves them.
    Summary(Observation),
    /// An angle recording's spectrum and its operating posture.
    Spectrum(TremorSpectrum, Posture),
}

/// What [`observations_in_band`] gives: the observations in the recordings' order, the band fitted, how its
/// lower edge moved (the edge and the peak that moved it, Hz), and the warnings where a peak lies at the band's
/// edge.
pub struct InBand {
    /// One per recording, in order.
    pub observations: Vec<Observation>,
    /// The settings with the band fitted.
    pub settings: SpectralSettings,
    /// With the default band: its new lower edge and the peak that moved it ([`super::band::spectra_band_low`]).
    pub lowered: Option<(f64, f64)>,
    /// [`super::band::peak_at_band_edge`] of each angle recording.
    pub warnings: Vec<String>,
}

/// The observations of `recorded` in one band, as `infer` (the CLI and the Python package) fits them: with
/// `band_auto` (the settings' band is the default) its lower edge moves below a slow tremor's peak
/// ([`super::band::spectra_band_low`], one band for every recording), each angle recording's spectrum takes the
/// band's bins (nothing is read again: [`Observation::from_spectrum_in_band`]), with the warning where its peak
/// lies at the band's edge.
///
/// ```
/// # use tremorplan::recording::{Channel, Quantity, Recording, Unit, spectrum::*};
/// # use tremorplan::Dof;
/// use tremorplan::inference::observation::{Recorded, observations_in_band};
/// let t: Vec<f64> = (0..6000).map(|n| n as f64 / 100.0).collect();
/// let wfe = t.iter().map(|t| 0.02 * (2.0 * std::f64::consts::PI * 3.75 * t).sin()).collect();
/// let rec = Recording::new("w.csv", t, vec![Channel { quantity: Quantity::Dof(Dof::Wfe), unit: Unit::Radian, samples: wfe }])?;
/// let settings = SpectralSettings::default(); // 4-12 Hz
/// let TremorOutcome::Tremor(s) = analyze(&rec, &settings)? else { panic!() };
/// let posture = tremorplan::Model::embedded_default()?.postures[0].clone();
/// let auto = observations_in_band(vec![Recorded::Spectrum(s.clone(), posture.clone())], &settings, true)?;
/// assert_eq!((auto.settings.band.low_hz(), auto.warnings.len()), (2.5, 0));
/// let given = observations_in_band(vec![Recorded::Spectrum(s, posture)], &settings, false)?;
/// assert!(given.lowered.is_none() && given.warnings[0].contains("lower edge (4 Hz)"));
/// # Ok::<(), tremorplan::Error>(())
/// ```
pub fn observations_in_band(recorded: Vec<Recorded>, settings: &SpectralSettings, band_auto: bool) -> Result<InBand> {
    let spectra: Vec<&TremorSpectrum> = recorded
        .iter()
        .filter_map(|r| match r {
            Recorded::Spectrum(s, _) => Some(s),
            Recorded::Summary(_) => None,
        })
        .collect();
    let lowered = if band_auto {
        super::band::spectra_band_low(&spectra, settings)
    } else {
        None
    };
    let settings = match lowered {
        Some((low, _)) => settings.with_band(Band::new(low, settings.band.high_hz())?),
        None => *settings,
    };
    let mut observations = Vec::with_capacity(recorded.len());
    let mut warnings = Vec::new();
    for r in recorded {
        match r {
            Recorded::Summary(o) => observations.push(o),
            Recorded::Spectrum(s, posture) => {
                let (o, edge) = Observation::from_spectrum_in_band(&s, settings.band, &settings, posture)?;
                warnings.extend(edge);
                observations.push(o);
            }
        }
    }
    Ok(InBand {
        observations,
        settings,
        lowered,
        warnings,
    })
}

impl Observation {
    /// [`Observation::from_spectrum`] over `band` (an angle recording analysed in another band, e.g. the
    /// default band whose lower edge moved below the tremor's peak: [`super::band::spectra_band_low`]; the
    /// spectrum holds every bin, so nothing is read again), with the warning where the tremor's peak lies at the
    /// band's edge ([`super::band::peak_at_band_edge`]). Should `band` show no tremor, the spectrum's own band
    /// stands.
    ///
    /// ```
    /// # use tremorplan::recording::{Channel, Quantity, Recording, Unit, spectrum::*};
    /// # use tremorplan::Dof;
    /// # use tremorplan::inference::Observation;
    /// let t: Vec<f64> = (0..6000).map(|n| n as f64 / 100.0).collect();
    /// let wfe = t.iter().map(|t| 0.02 * (2.0 * std::f64::consts::PI * 3.75 * t).sin()).collect();
    /// let rec = Recording::new("w.csv", t, vec![Channel { quantity: Quantity::Dof(Dof::Wfe), unit: Unit::Radian, samples: wfe }])?;
    /// let settings = SpectralSettings::default(); // 4-12 Hz
    /// let TremorOutcome::Tremor(s) = analyze(&rec, &settings)? else { panic!() };
    /// let posture = tremorplan::Model::embedded_default()?.postures[0].clone();
    /// let (o, warning) = Observation::from_spectrum_in_band(&s, s.band, &settings, posture.clone())?;
    /// assert!(warning.unwrap().contains("lower edge (4 Hz)"));
    /// let (o, warning) = Observation::from_spectrum_in_band(&s, Band::new(2.0, 12.0)?, &settings, posture)?;
    /// assert_eq!((o.frequencies_hz[0], warning), (2.0, None));
    /// assert!((o.peak_hz - 3.75).abs() < 0.05);
    /// # Ok::<(), tremorplan::Error>(())
    /// ```
    pub fn from_spectrum_in_band(
        spectrum: &TremorSpectrum,
        band: Band,
        settings: &SpectralSettings,
        posture: Posture,
    ) -> Result<(Observation, Option<String>)> {
        let narrowed;
        let spectrum = if band == spectrum.band {
            spectrum
        } else {
            match spectrum.within(band, settings)? {
                TremorOutcome::Tremor(t) => {
                    narrowed = t;
                    &narrowed
                }
                TremorOutcome::NoTremor(_) => spectrum,
            }
        };
        let warning = super::band::peak_at_band_edge(
            spectrum.csd.source(),
            spectrum.band,
            spectrum.peak_hz().unwrap_or(f64::NAN),
            spectrum.csd.resolution_hz(),
        );
        Ok((Observation::from_spectrum(spectrum, posture)?, warning))
    }

    /// The observation of an analysed recording in DH joint angles (channels [`Quantity::Dof`]) at `posture`:
    /// every bin of the analysis band.
    ///
    /// ```
    /// # use tremorplan::recording::{Channel, Quantity, Recording, Unit, spectrum};
    /// # use tremorplan::Dof;
    /// let t: Vec<f64> = (0..3000).map(|n| n as f64 / 100.0).collect();
    /// let wfe = t.iter().map(|t| 0.3 + 0.02 * (2.0 * std::f64::consts::PI * 6.0 * t).sin()).collect();
    /// let rec = Recording::new("w.csv", t, vec![Channel { quantity: Quantity::Dof(Dof::Wfe), unit: Unit::Radian, samples: wfe }])?;
    /// let spectrum::TremorOutcome::Tremor(s) = spectrum::analyze(&rec, &Default::default())? else { panic!() };
    /// let model = tremorplan::Model::embedded_default()?;
    /// let o = tremorplan::inference::Observation::from_spectrum(&s, model.postures[0].clone())?;
    /// assert_eq!(o.map, tremorplan::inference::observation::ChannelMap::Dofs(vec![Dof::Wfe]));
    /// assert!((o.peak_hz - 6.0).abs() < 0.05);
    /// # Ok::<(), tremorplan::Error>(())
    /// ```
    pub fn from_spectrum(spectrum: &TremorSpectrum, posture: Posture) -> Result<Observation> {
        let csd = &spectrum.csd;
        let mut dofs = Vec::new();
        for q in csd.channels() {
            match q {
                Quantity::Dof(d) => dofs.push(*d),
                Quantity::Coordinate(c) => {
                    return Err(Error::Invalid {
                        location: Location::file(csd.source()),
                        message: format!(
                            "channel `{c}` is an OpenSim coordinate; convert the recording to DH angles first \
                             (Recording::to_dh)"
                        ),
                    });
                }
            }
        }
        let bins = csd.bins_in(spectrum.band);
        let k = csd.segments() as f64;
        let rho2 = HANN_OVERLAP_CORRELATION * HANN_OVERLAP_CORRELATION;
        let effective_segments = k / (1.0 + 2.0 * rho2 * (k - 1.0) / k);
        let peak_hz = spectrum
            .peak_hz()
            .unwrap_or(0.5 * (spectrum.band.low_hz() + spectrum.band.high_hz()));
        Ok(Observation {
            source: csd.source().to_string(),
            posture,
            map: ChannelMap::Dofs(dofs),
            frequencies_hz: bins.clone().map(|m| csd.frequencies_hz()[m]).collect(),
            resolution_hz: csd.resolution_hz(),
            measured: bins.map(|m| csd.matrix(m)).collect(),
            noise: EstimateNoise::Welch { effective_segments },
            peak_hz,
            has_phases: true,
            noise_floor: true,
        })
    }

    /// The observation of a per-DOF summary (`dof,rms_deg,peak_hz`): band powers only, no phases, at the
    /// power-weighted mean of the peaks; each power known to ±[`SUMMARY_RELATIVE_SD`].
    ///
    /// ```
    /// use tremorplan::recording::read::parse_summary;
    /// let s = parse_summary("dof,rms_deg,peak_hz\nWFE,1.5,6\nFPS,0.5,6.2\n", "s.csv")?;
    /// let model = tremorplan::Model::embedded_default()?;
    /// let o = tremorplan::inference::Observation::from_summary(&s, model.postures[0].clone())?;
    /// assert!(!o.has_phases);
    /// assert_eq!(o.frequencies_hz.len(), 1);
    /// # Ok::<(), tremorplan::Error>(())
    /// ```
    pub fn from_summary(summary: &TremorSummary, posture: Posture) -> Result<Observation> {
        let mut rows: Vec<_> = summary.dofs.clone();
        rows.sort_by_key(|d| d.dof);
        let total: f64 = rows.iter().map(|d| d.rms_rad * d.rms_rad).sum();
        if total <= 0.0 {
            return Err(Error::Invalid {
                location: Location::file(&summary.source),
                message: "every RMS is 0: no tremor: nothing to plan".into(),
            });
        }
        let peak_hz = rows.iter().map(|d| d.rms_rad * d.rms_rad * d.peak_hz).sum::<f64>() / total;
        let c = rows.len();
        // One bin of width 1 Hz whose "density" is the band power: the shape is then 1 at the peak.
        let measured = DMatrix::from_fn(c, c, |i, k| {
            Complex64::new(if i == k { rows[i].rms_rad * rows[i].rms_rad } else { 0.0 }, 0.0)
        });
        Ok(Observation {
            source: summary.source.clone(),
            posture,
            map: ChannelMap::Dofs(rows.iter().map(|d| d.dof).collect()),
            frequencies_hz: vec![peak_hz],
            resolution_hz: 1.0,
            measured: vec![measured],
            noise: EstimateNoise::Summary {
                relative_sd: SUMMARY_RELATIVE_SD,
            },
            peak_hz,
            has_phases: false,
            noise_floor: false,
        })
    }

    /// The same observation with every cross-spectrum conjugated (`S_ik` ↦ `conj S_ik`): the other
    /// conjugation convention, which does not match the model's. Only for showing that it fits worse.
    pub fn with_conjugated_spectra(mut self) -> Observation {
        for m in &mut self.measured {
            *m = m.map(|v| v.conj());
        }
        self
    }

    /// Number of measured channels.
    pub fn channels(&self) -> usize {
        self.map.len()
    }

    /// The measured band power of each channel (channel unit²; rad² for a DOF): `Σ_m Ŝ_ii(f_m) Δf`.
    pub fn band_power(&self) -> Vec<f64> {
        (0..self.channels())
            .map(|i| self.measured.iter().map(|s| s[(i, i)].re).sum::<f64>() * self.resolution_hz)
            .collect()
    }
}
