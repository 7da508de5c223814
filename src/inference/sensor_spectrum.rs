//! The measured cross-spectra of an inertial sensor's channels (gyroscope ± accelerometer), streamed: raw
//! samples resampled segment by segment ([`crate::recording::resample`]), Welch segments taken within the
//! uniform segments (never across a gap) and, with [`WindowSelection::Tremor`], only within the windows that
//! [`crate::tremor`] labels tremor. Also the mean specific force of the used samples (gravity, for the
//! mounting and the posture).
//!
//! Conventions as [`crate::recording::spectrum`]'s: periodic Hann segments of `n = ⌈f_s / Δf⌉` samples at
//! 50 % overlap, one-sided density `c_m / (f_s U K) Σ X_i conj(X_k)` (`S_ik = E[X_i conj(X_k)]`), channel
//! unit² per Hz; each segment's least-squares line is removed (the accelerometer's gravity and any slow
//! drift). The effective number of segments counts the correlation of overlapping neighbours:
//! `K_eff = K² / (K + 2 ρ² P)` with P the overlapping adjacent pairs (ρ the Hann overlap correlation), which
//! is `K / (1 + 2ρ²(K − 1)/K)` for one run.

use std::sync::Arc;

use nalgebra::{DMatrix, Vector3};
use num_complex::Complex64;
use realfft::{RealFftPlanner, RealToComplex};
use serde::Serialize;

use super::observation::HANN_OVERLAP_CORRELATION;
use crate::error::{Error, Location, Result};
use crate::recording::imu::ImuSource;
use crate::recording::resample::{
    RATE_DETECTION_SAMPLES, ResampleReport, ResampleSettings, Resampler, UniformSink, detect_rate,
};
use crate::recording::spectrum::Band;
use crate::tremor::{CHUNK_ROWS, WindowRow};

/// Which samples the spectra use.
#[derive(Debug, Clone, PartialEq)]
pub enum WindowSelection {
    /// Every segment, whole.
    All,
    /// Only these windows (segment index, start time s, length s): e.g. the tremor windows of
    /// [`crate::tremor::analyze`].
    Windows(Vec<(usize, f64, f64)>),
}

impl WindowSelection {
    /// The tremor windows of an analysis.
    pub fn tremor(rows: &[WindowRow], window_s: f64) -> WindowSelection {
        WindowSelection::Windows(
            rows.iter()
                .filter(|r| r.tremor)
                .map(|r| (r.segment, r.start_s, window_s))
                .collect(),
        )
    }
}

/// The measured cross-spectra of a sensor recording.
#[derive(Debug, Clone, Serialize)]
pub struct SensorSpectrum {
    /// The recording.
    pub source: String,
    /// Channels: 3 (gyroscope) or 6 (gyroscope, accelerometer).
    pub channels: usize,
    /// The grid's rate (Hz).
    pub rate_hz: f64,
    /// Bin spacing (Hz).
    pub resolution_hz: f64,
    /// The bins' frequencies in the band (Hz).
    pub frequencies_hz: Vec<f64>,
    /// Ŝ per bin in the band (`c × c`; (rad/s)²/Hz, (m/s²)²/Hz).
    #[serde(skip)]
    pub measured: Vec<DMatrix<Complex64>>,
    /// Welch segments averaged.
    pub segments: usize,
    /// Their effective number (module docs).
    pub effective_segments: f64,
    /// Seconds of samples used.
    pub used_s: f64,
    /// The mean specific force of the used samples (m/s², sensor axes), with an accelerometer.
    pub mean_acc_m_s2: Option<[f64; 3]>,
    /// What resampling did.
    pub resampling: ResampleReport,
}

impl SensorSpectrum {
    /// The peak: the band bin of largest PSD of the gyroscope channel with the most band power (Hz).
    pub fn peak_hz(&self) -> f64 {
        let power = |i: usize| self.measured.iter().map(|m| m[(i, i)].re).sum::<f64>();
        let i = (0..3).max_by(|a, b| power(*a).total_cmp(&power(*b))).unwrap_or(0);
        let m = (0..self.measured.len())
            .max_by(|a, b| self.measured[*a][(i, i)].re.total_cmp(&self.measured[*b][(i, i)].re))
            .unwrap_or(0);
        self.frequencies_hz.get(m).copied().unwrap_or(f64::NAN)
    }

    /// The same spectra over the bins of `band` only, which must lie within this spectrum's band: what
    /// [`sensor_spectrum`] computes for `band` from the same samples (the band selects bins; the segments, and
    /// everything else, do not depend on it), without reading the recording again.
    ///
    /// ```
    /// # use tremorplan::inference::sensor_spectrum::SensorSpectrum;
    /// # use tremorplan::recording::spectrum::Band;
    /// # fn check(s: &SensorSpectrum) {
    /// let cut = s.within(Band::new(4.0, 10.0).unwrap());
    /// assert!(cut.frequencies_hz.iter().all(|&f| (4.0..=10.0).contains(&f)));
    /// # }
    /// ```
    pub fn within(&self, band: Band) -> SensorSpectrum {
        let df = self.resolution_hz;
        // the bin rule of `sensor_spectrum`
        let lo = ((band.low_hz() / df) * (1.0 - 1e-12)).ceil() as usize;
        let hi = ((band.high_hz() / df) * (1.0 + 1e-12)).floor() as usize;
        let keep = |f: &f64| {
            let m = (f / df).round() as usize;
            lo <= m && m <= hi
        };
        let (frequencies_hz, measured) = self
            .frequencies_hz
            .iter()
            .zip(&self.measured)
            .filter(|(f, _)| keep(f))
            .map(|(f, m)| (*f, m.clone()))
            .unzip();
        SensorSpectrum {
            source: self.source.clone(),
            channels: self.channels,
            rate_hz: self.rate_hz,
            resolution_hz: self.resolution_hz,
            frequencies_hz,
            measured,
            segments: self.segments,
            effective_segments: self.effective_segments,
            used_s: self.used_s,
            mean_acc_m_s2: self.mean_acc_m_s2,
            resampling: self.resampling.clone(),
        }
    }

    /// The same spectra with the gyroscope's channels multiplied by `factor` (the cross-spectra between a
    /// gyroscope and an accelerometer channel once, a gyroscope's auto- and cross-spectra twice): what the
    /// recording would give were its gyroscope's numbers in another unit.
    ///
    /// ```
    /// # use tremorplan::inference::sensor_spectrum::SensorSpectrum;
    /// # fn check(s: &SensorSpectrum) {
    /// let deg = s.with_gyro_scaled(180.0 / std::f64::consts::PI);
    /// assert!((deg.measured[0][(0, 0)].re / s.measured[0][(0, 0)].re - 3282.8).abs() < 0.1);
    /// # }
    /// ```
    pub fn with_gyro_scaled(&self, factor: f64) -> SensorSpectrum {
        let scale = |i: usize| if i < 3 { factor } else { 1.0 };
        let mut scaled = self.clone();
        for m in &mut scaled.measured {
            for i in 0..m.nrows() {
                for j in 0..m.ncols() {
                    m[(i, j)] *= scale(i) * scale(j);
                }
            }
        }
        scaled
    }

    /// The mean specific force as a vector, if measured.
    pub fn mean_acc(&self) -> Option<Vector3<f64>> {
        self.mean_acc_m_s2.map(Vector3::from)
    }
}

struct Accumulator {
    n: usize,
    hop: usize,
    channels: usize,
    fft: Arc<dyn RealToComplex<f64>>,
    window: Vec<f64>,
    input: Vec<f64>,
    output: Vec<Complex64>,
    spectra: Vec<Complex64>,
    sums: Vec<Complex64>,
    segments: usize,
    overlapping_pairs: usize,
    selection: WindowSelection,
    // Current uniform segment.
    segment: usize,
    t0: f64,
    dt: f64,
    /// Grid index of buf's first sample.
    first_k: usize,
    buf: Vec<f64>,
    /// Starts (grid indices) of the Welch segments still to take in this uniform segment, ascending.
    starts: std::collections::VecDeque<usize>,
    last_start: Option<usize>,
    acc_sum: [f64; 3],
    acc_count: usize,
    used_samples: usize,
}

impl Accumulator {
    fn plan_starts(&mut self) {
        self.starts.clear();
        match &self.selection {
            WindowSelection::All => {}
            WindowSelection::Windows(w) => {
                for &(seg, start_s, len_s) in w {
                    if seg != self.segment {
                        continue;
                    }
                    let k0 = ((start_s - self.t0) / self.dt).round().max(0.0) as usize;
                    let len = (len_s / self.dt).floor() as usize;
                    let mut s = k0;
                    while s + self.n <= k0 + len {
                        self.starts.push_back(s);
                        s += self.hop;
                    }
                }
                let mut v: Vec<usize> = self.starts.drain(..).collect();
                v.sort_unstable();
                v.dedup();
                self.starts = v.into();
            }
        }
    }

    fn take(&mut self, start: usize) -> Result<()> {
        let c = self.channels;
        let off = start - self.first_k;
        let bins = self.n / 2 + 1;
        for ch in 0..c {
            // Least-squares line removed, then the window.
            let xs: Vec<f64> = (0..self.n).map(|t| self.buf[(off + t) * c + ch]).collect();
            let nf = self.n as f64;
            let tm = 0.5 * (nf - 1.0);
            let mean = xs.iter().sum::<f64>() / nf;
            let (mut sxy, mut sxx) = (0.0, 0.0);
            for (t, x) in xs.iter().enumerate() {
                let d = t as f64 - tm;
                sxy += d * (x - mean);
                sxx += d * d;
            }
            let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
            for (t, x) in xs.iter().enumerate() {
                self.input[t] = (x - mean - slope * (t as f64 - tm)) * self.window[t];
            }
            self.fft
                .process(&mut self.input, &mut self.output)
                .map_err(|e| Error::Numerical(format!("FFT of a Welch segment: {e}")))?;
            self.spectra[ch * bins..(ch + 1) * bins].copy_from_slice(&self.output);
            if ch >= 3 {
                self.acc_sum[ch - 3] += mean * nf;
            }
        }
        if c == 6 {
            self.acc_count += self.n;
        }
        for m in 0..bins {
            for i in 0..c {
                let xi = self.spectra[i * bins + m];
                for k in 0..c {
                    self.sums[(m * c + i) * c + k] += xi * self.spectra[k * bins + m].conj();
                }
            }
        }
        if self.last_start.is_some_and(|s| start < s + self.n) {
            self.overlapping_pairs += 1;
        }
        self.last_start = Some(start);
        self.segments += 1;
        self.used_samples += self.n;
        Ok(())
    }

    fn drain(&mut self) -> Result<()> {
        let c = self.channels;
        let have = self.buf.len() / c;
        loop {
            let next = match &self.selection {
                WindowSelection::All => Some(self.last_start.map_or(self.first_k, |s| s + self.hop).max(self.first_k)),
                WindowSelection::Windows(_) => self.starts.front().copied(),
            };
            let Some(s) = next else { break };
            if s < self.first_k {
                self.starts.pop_front();
                continue;
            }
            if s + self.n > self.first_k + have {
                break;
            }
            self.take(s)?;
            if matches!(self.selection, WindowSelection::Windows(_)) {
                self.starts.pop_front();
            }
        }
        // Keep what a later segment start may still need.
        let keep_from = match &self.selection {
            WindowSelection::All => self.last_start.map_or(self.first_k, |s| s + self.hop),
            WindowSelection::Windows(_) => self.starts.front().copied().unwrap_or(self.first_k + have),
        };
        let drop = keep_from.saturating_sub(self.first_k).min(have);
        self.buf.drain(..drop * c);
        self.first_k += drop;
        Ok(())
    }
}

impl UniformSink for Accumulator {
    fn start(&mut self, segment: usize, t0: f64, channels: usize) -> Result<()> {
        self.segment = segment;
        self.t0 = t0;
        self.channels = channels;
        self.first_k = 0;
        self.buf.clear();
        self.last_start = None;
        self.plan_starts();
        Ok(())
    }

    fn samples(&mut self, values: &[f64], _bad: &[bool]) -> Result<()> {
        self.buf.extend_from_slice(values);
        self.drain()
    }

    fn end(&mut self) -> Result<()> {
        self.buf.clear();
        self.last_start = None;
        Ok(())
    }
}

/// The cross-spectra of `source`'s channels over `band` at resolution `resolution_hz`, using the samples of
/// `selection` (module docs). Errors name the file: no Welch segment in the selection, a band above the
/// Nyquist frequency, a recording without gyroscope samples.
pub fn sensor_spectrum(
    source: &mut dyn ImuSource,
    resample: &ResampleSettings,
    band: Band,
    resolution_hz: f64,
    selection: WindowSelection,
) -> Result<SensorSpectrum> {
    let info = source.info().clone();
    let here = || Location::file(info.source.clone());
    let first = source
        .next_chunk(RATE_DETECTION_SAMPLES)?
        .ok_or_else(|| Error::Invalid {
            location: here(),
            message: "no samples; expected a recording".into(),
        })?;
    let (rate, median) = detect_rate(&first.time_s, resample.rate_hz, &info.source)?;
    if band.high_hz() >= 0.5 * rate {
        return Err(Error::Invalid {
            location: here(),
            message: format!(
                "sampled at {rate} Hz, the recording resolves frequencies below {} Hz only; the band {band} needs a \
                 sampling rate above {} Hz",
                0.5 * rate,
                2.0 * band.high_hz()
            ),
        });
    }
    if !(resolution_hz.is_finite() && resolution_hz > 0.0) {
        return Err(Error::usage(
            "--resolution",
            format!("a positive resolution in Hz, found {resolution_hz}"),
        ));
    }
    let n = (rate / resolution_hz).ceil() as usize;
    let channels = if info.has_accelerometer { 6 } else { 3 };
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(n);
    let window: Vec<f64> = (0..n)
        .map(|t| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * t as f64 / n as f64).cos())
        .collect();
    let bins = n / 2 + 1;
    let mut acc = Accumulator {
        n,
        hop: n / 2,
        channels,
        input: fft.make_input_vec(),
        output: fft.make_output_vec(),
        fft,
        window,
        spectra: vec![Complex64::new(0.0, 0.0); bins * 6],
        sums: vec![Complex64::new(0.0, 0.0); bins * channels * channels],
        segments: 0,
        overlapping_pairs: 0,
        selection,
        segment: 0,
        t0: 0.0,
        dt: 1.0 / rate,
        first_k: 0,
        buf: Vec::new(),
        starts: Default::default(),
        last_start: None,
        acc_sum: [0.0; 3],
        acc_count: 0,
        used_samples: 0,
    };
    let mut resampler = Resampler::new(*resample, &info.source, rate, info.has_accelerometer)?;
    resampler.set_median_step(median);
    resampler.push(&first, &mut acc)?;
    drop(first);
    while let Some(chunk) = source.next_chunk(CHUNK_ROWS)? {
        resampler.push(&chunk, &mut acc)?;
    }
    let resampling = resampler.finish(&mut acc)?;
    if acc.segments == 0 {
        return Err(Error::Invalid {
            location: here(),
            message: format!(
                "no Welch segment of {n} samples ({} s) in the samples selected ({} uniform segments); expected a \
                 longer recording, more tremor windows or a coarser --resolution",
                n as f64 / rate,
                resampling.segment_count
            ),
        });
    }
    let u: f64 = acc.window.iter().map(|w| w * w).sum();
    let k = acc.segments as f64;
    let df = rate / n as f64;
    let lo = ((band.low_hz() / df) * (1.0 - 1e-12)).ceil() as usize;
    let hi = (((band.high_hz() / df) * (1.0 + 1e-12)).floor() as usize).min(bins - 1);
    let c = channels;
    let measured: Vec<DMatrix<Complex64>> = (lo..=hi)
        .map(|m| {
            let scale = if m == 0 || (n % 2 == 0 && m == n / 2) { 1.0 } else { 2.0 } / (rate * u * k);
            DMatrix::from_fn(c, c, |i, j| acc.sums[(m * c + i) * c + j] * scale)
        })
        .collect();
    let rho2 = HANN_OVERLAP_CORRELATION * HANN_OVERLAP_CORRELATION;
    let effective_segments = k * k / (k + 2.0 * rho2 * acc.overlapping_pairs as f64);
    let mean_acc_m_s2 = (c == 6 && acc.acc_count > 0).then(|| acc.acc_sum.map(|s| s / acc.acc_count as f64));
    let spectrum = SensorSpectrum {
        source: info.source.clone(),
        channels: c,
        rate_hz: rate,
        resolution_hz: df,
        frequencies_hz: (lo..=hi).map(|m| m as f64 * df).collect(),
        measured,
        segments: acc.segments,
        effective_segments,
        used_s: acc.used_samples as f64 / rate,
        mean_acc_m_s2,
        resampling,
    };
    crate::finite::ensure_finite(&spectrum, "the sensor's spectra")?;
    Ok(spectrum)
}
