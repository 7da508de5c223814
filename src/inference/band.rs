//! The band `infer` fits, as the tremor measured calls for it: the default band's lower edge below a slow
//! tremor's peak ([`band_low_below_peak`], [`spectra_band_low`]), the warning where a band given cuts through the
//! peak ([`peak_at_band_edge`]), and the record of what changed ([`BandCut`]). Below every fit: the observations
//! and the sensor's fit use it. (The top's rule, below the accelerometer's second harmonic, is
//! [`super::warnings::band_top_below_harmonic`].)

use serde::Serialize;

use crate::recording::spectrum::{Band, SpectralSettings, TremorOutcome, TremorSpectrum};

/// The lowest frequency (Hz) the default band's lower edge moves down to ([`band_low_below_peak`]): 2 Hz,
/// below the slowest tremors of the upper limb (Holmes tremor 2.5–5 Hz, Parkinsonian tremor 3–8 Hz) and above
/// where voluntary movement and postural drift hold most of a recording's power (`data/SOURCES.md`).
pub const BAND_FLOOR_HZ: f64 = 2.0;

/// How far (Hz) the default band reaches past the tremor's peak on either side: 1 Hz, two to five times the
/// spectral half-width of a tremor peak (0.2–0.5 Hz), so that the band holds nearly all of the tremor's power.
/// The band's top ([`super::warnings::band_top_below_harmonic`]) needs it above the peak, its lower edge
/// ([`band_low_below_peak`]) below.
pub const PEAK_MARGIN_HZ: f64 = 1.0;

/// The lower edge (Hz) of the default band `default` when the tremor's peak lies within [`PEAK_MARGIN_HZ`] of
/// it: [`PEAK_MARGIN_HZ`] below the peak, rounded down to 0.5 Hz and not below [`BAND_FLOOR_HZ`]; `None` when
/// the peak has the margin already. `peak_in(band)` is the measured peak (Hz) within a band. The peak is looked
/// for once more from [`BAND_FLOOR_HZ`] + [`PEAK_MARGIN_HZ`] up (a tremor peaking below the default's lower edge
/// shows in it only as power rising towards its edge). Without it the band would hold only the tremor's upper
/// flank, the fit would explain that flank, and every drive amplitude would count only the power within the
/// band: a Parkinsonian tremor at 3.6 Hz fitted from 4 Hz comes out at about 40 % of its amplitude, with
/// intervals that exclude the truth and a good χ².
///
/// ```
/// use tremorplan::inference::band::band_low_below_peak;
/// use tremorplan::recording::spectrum::Band;
/// let default = Band::new(4.0, 12.0).unwrap();
/// // a spectrum peaking at 3.6 Hz: within the default band its largest bin is the lower edge
/// let peak_in = |b: Band| Some(if b.low_hz() <= 3.6 { 3.6 } else { b.low_hz() });
/// assert_eq!(band_low_below_peak(default, peak_in), Some(2.5));
/// assert_eq!(band_low_below_peak(default, |_| Some(4.75)), Some(3.5)); // the PPP watch's peak
/// assert_eq!(band_low_below_peak(default, |_| Some(6.0)), None);
/// assert_eq!(band_low_below_peak(default, |b| Some(b.low_hz())), Some(2.0)); // power rising to the floor
/// ```
pub fn band_low_below_peak(default: Band, peak_in: impl Fn(Band) -> Option<f64>) -> Option<f64> {
    let first = peak_in(default)?;
    if first - default.low_hz() >= PEAK_MARGIN_HZ - 1e-9 {
        return None;
    }
    let search = Band::new(BAND_FLOOR_HZ + PEAK_MARGIN_HZ, default.high_hz()).ok()?;
    let peak = peak_in(search)?;
    let low = (((peak - PEAK_MARGIN_HZ) * 2.0).floor() / 2.0).max(BAND_FLOOR_HZ);
    (low < default.low_hz()).then_some(low)
}

/// The lower edge (Hz) of the default band `settings.band` for recordings of joint angles analysed in it
/// (`spectra`): the lowest [`band_low_below_peak`] of any of them (one band for all), with that recording's peak
/// (Hz) in the lowered band; `None` when every peak has [`PEAK_MARGIN_HZ`] above the edge.
///
/// ```
/// use tremorplan::inference::band::spectra_band_low;
/// use tremorplan::recording::{Channel, Quantity, Recording, Unit, spectrum::*};
/// use tremorplan::Dof;
/// let t: Vec<f64> = (0..6000).map(|n| n as f64 / 100.0).collect();
/// let tremor = |hz: f64| -> Recording {
///     let x = t.iter().map(|t| 0.02 * (2.0 * std::f64::consts::PI * hz * t).sin()).collect();
///     Recording::new("w.csv", t.clone(), vec![Channel { quantity: Quantity::Dof(Dof::Wfe), unit: Unit::Radian, samples: x }]).unwrap()
/// };
/// let settings = SpectralSettings::default(); // 4-12 Hz
/// let TremorOutcome::Tremor(slow) = analyze(&tremor(3.75), &settings)? else { panic!() };
/// let TremorOutcome::Tremor(fast) = analyze(&tremor(6.0), &settings)? else { panic!() };
/// assert_eq!(spectra_band_low(&[&fast], &settings), None);
/// let (low, peak) = spectra_band_low(&[&fast, &slow], &settings).unwrap();
/// assert_eq!(low, 2.5);
/// assert!((peak - 3.75).abs() < 0.05);
/// # Ok::<(), tremorplan::Error>(())
/// ```
pub fn spectra_band_low(spectra: &[&TremorSpectrum], settings: &SpectralSettings) -> Option<(f64, f64)> {
    let default = settings.band;
    let peak_in = |s: &TremorSpectrum, b: Band| match s.within(b, settings) {
        Ok(TremorOutcome::Tremor(t)) => t.peak_hz(),
        _ => None,
    };
    let low = spectra
        .iter()
        .filter_map(|s| band_low_below_peak(default, |b| peak_in(s, b)).map(|low| (low, *s)))
        .min_by(|a, b| a.0.total_cmp(&b.0))?;
    let peak = peak_in(low.1, Band::new(low.0, default.high_hz()).ok()?)?;
    Some((low.0, peak))
}

/// The warning that the tremor's peak (`peak_hz`, measured within `band`, the band fitted) lies at one of the
/// band's edges (within half a bin of `resolution_hz`): the tremor's power extends beyond the band, the fit
/// explains only its flank, and the drive amplitudes count only the power within the band, so they are too
/// small. `None` when the peak lies inside.
///
/// ```
/// use tremorplan::inference::band::peak_at_band_edge;
/// use tremorplan::recording::spectrum::Band;
/// let band = Band::new(4.0, 12.0).unwrap();
/// let w = peak_at_band_edge("w.csv", band, 4.0, 0.25).unwrap();
/// assert!(w.contains("lower edge (4 Hz)") && w.contains("--band 2:12"), "{w}");
/// assert!(peak_at_band_edge("w.csv", band, 12.0, 0.25).unwrap().contains("upper edge (12 Hz)"));
/// assert_eq!(peak_at_band_edge("w.csv", band, 6.0, 0.25), None);
/// ```
pub fn peak_at_band_edge(source: &str, band: Band, peak_hz: f64, resolution_hz: f64) -> Option<String> {
    let half_bin = 0.5 * resolution_hz + 1e-9;
    let (edge, side, advice) = if peak_hz <= band.low_hz() + half_bin {
        let low = BAND_FLOOR_HZ.min(band.low_hz());
        (band.low_hz(), "lower", format!("--band {low}:{}", band.high_hz()))
    } else if peak_hz >= band.high_hz() - half_bin {
        (
            band.high_hz(),
            "upper",
            format!("--band {}:{}", band.low_hz(), band.high_hz() + 4.0),
        )
    } else {
        return None;
    };
    Some(format!(
        "{source}: the tremor's spectrum is largest at the band's {side} edge ({edge} Hz): its peak most likely \
         lies beyond the band fitted, the fit explains only its flank, and every drive amplitude counts only the \
         power within the band (too small). A band that holds the peak with {PEAK_MARGIN_HZ} Hz to spare \
         (e.g. {advice}) fits all of it"
    ))
}

/// The default band changed for the tremor measured (its lower edge below a peak near it, its top below the
/// accelerometer's second harmonic): the band asked for, the band fitted, and why. The joint-angle path of
/// `infer` uses it too (its lower edge only).
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct BandCut {
    /// The band asked for (Hz): low, high.
    pub first_hz: [f64; 2],
    /// The band fitted (Hz): low, high.
    pub fitted_hz: [f64; 2],
    /// The measured peak frequency (Hz) in the band fitted: the largest bin of the channel with the most band
    /// power (a sensor's gyroscope channels).
    pub peak_hz: f64,
    /// The accelerometer's power within 0.5 Hz of twice the peak over its median in the band asked for
    /// ([`super::warnings::harmonic_excess`]); `None` when twice the peak lies outside it or there
    /// is no accelerometer.
    pub harmonic_excess: Option<f64>,
    /// The reduced χ² of the fit (the inference's).
    pub fitted_reduced_chi2: f64,
}

impl BandCut {
    /// The default band `first` whose lower edge moved to `low_hz` for a peak at `peak_hz` (recordings of
    /// joint angles: [`spectra_band_low`]), fitted with `reduced_chi2`.
    ///
    /// ```
    /// use tremorplan::inference::band::BandCut;
    /// use tremorplan::recording::spectrum::Band;
    /// let cut = BandCut::lower_edge(Band::TREMOR, 2.5, 3.6, 0.9);
    /// assert!(cut.lowered() && !cut.top_cut());
    /// assert!(cut.describe().contains("the band starts at 2.5 Hz; fitted over 2.5–12 Hz"), "{}", cut.describe());
    /// ```
    pub fn lower_edge(first: Band, low_hz: f64, peak_hz: f64, reduced_chi2: f64) -> BandCut {
        BandCut {
            first_hz: [first.low_hz(), first.high_hz()],
            fitted_hz: [low_hz, first.high_hz()],
            peak_hz,
            harmonic_excess: None,
            fitted_reduced_chi2: reduced_chi2,
        }
    }

    /// True when the band's lower edge moved below the one asked for (the peak lay near it).
    pub fn lowered(&self) -> bool {
        self.fitted_hz[0] < self.first_hz[0]
    }

    /// True when the band's top moved below the one asked for (the accelerometer's second harmonic).
    pub fn top_cut(&self) -> bool {
        self.fitted_hz[1] < self.first_hz[1]
    }

    /// One sentence for a reader: what changed and why, and how to fit the band asked for as it is.
    pub fn describe(&self) -> String {
        let mut why = Vec::new();
        if self.lowered() {
            why.push(format!(
                "the tremor's peak ({:.2} Hz) lies within {} Hz of the band's lower edge or below it, so part of \
                 its power lies below {} Hz: the band starts at {} Hz",
                self.peak_hz, PEAK_MARGIN_HZ, self.first_hz[0], self.fitted_hz[0]
            ));
        }
        if self.top_cut() {
            let excess = match self.harmonic_excess {
                Some(x) => format!(
                    "; here its power is {x:.1} × the median over {}–{} Hz",
                    self.first_hz[0], self.first_hz[1]
                ),
                None => String::new(),
            };
            why.push(format!(
                "an accelerometer records a tremor's second harmonic at twice its peak (2 × {:.2} Hz = {:.1} \
                 Hz{excess}), which the linear model cannot explain: the band ends below it",
                self.peak_hz,
                2.0 * self.peak_hz
            ));
        }
        format!(
            "{}; fitted over {}–{} Hz (reduced χ² {:.2}); --band {}:{} fits the band {}–{} Hz as it is",
            why.join("; and "),
            self.fitted_hz[0],
            self.fitted_hz[1],
            self.fitted_reduced_chi2,
            self.first_hz[0],
            self.first_hz[1],
            self.first_hz[0],
            self.first_hz[1]
        )
    }
}
