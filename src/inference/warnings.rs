//! What `infer` warns about after the readers have accepted the recordings: an inferred drive no muscle can
//! produce, a recording whose mean posture is far from the `--posture` given, and an accelerometer's power at
//! twice the tremor's peak that the linear model cannot explain. Warnings do not stop the
//! run (the numbers may be right and the file unusual); they go to standard error and into fit.md and
//! fit.json. Both catch a wrong angle unit that the readers' rule ([`crate::recording::units`]) lets through.

use super::band::PEAK_MARGIN_HZ;
use super::posture::PostureMismatch;
use super::{Inference, RecordingFit};

/// The largest peak amplitude (MVC) of a tremorogenic drive: 2/π ≈ 0.637. A drive is an activation between 0
/// (rest) and 1 MVC; the fundamental of any signal confined to [0, 1] has an amplitude of at most 2/π, reached
/// by a square wave switching between rest and maximal contraction (its Fourier series), and a sinusoidal
/// drive about a mean activation at most ½. A fitted amplitude beyond it is not a muscle's: most often the
/// recording's angles are larger than they are (degrees read as radians make every drive 57× too large) or
/// the sensor's calibration is off. No published range of tremor EMG in % of MVC was found to set a lower,
/// empirical ceiling (`data/SOURCES.md`).
pub const MAX_AMPLITUDE_MVC: f64 = 2.0 / std::f64::consts::PI;

/// How far (rad) a recording's mean angle may be from the `--posture` given before `infer` warns: 20°. Twice
/// the 95 % maximal error of a goniometric measurement of the elbow (about 10°: Chapleau et al. 2011, Clin
/// Orthop Relat Res 469:3134) and the inter-observer limits of agreement of the shoulder's (±19–20°: de Winter
/// et al. 2004, BMC Musculoskelet Disord 5:18): beyond it, the recording was not made in that posture (or
/// its angles are not in the declared unit, or are relative to their mean).
pub const POSTURE_TOLERANCE_RAD: f64 = 20.0 * std::f64::consts::PI / 180.0;

/// The warning about drive amplitudes beyond [`MAX_AMPLITUDE_MVC`], if any muscle's fitted amplitude is.
///
/// ```
/// use tremorplan::inference::warnings::implausible_drive;
/// # use tremorplan::inference::{infer, simulate, InferenceSettings, Observation};
/// # use tremorplan::recording::spectrum::{analyze, TremorOutcome};
/// # let model = tremorplan::Model::embedded_default()?;
/// # let posture = model.posture_at("P1", model.postures[0].angles_rad)?;
/// # let patient = simulate::SyntheticPatient::new(vec![(28, 0.1)], 6.0, 0.3, 25.0, 7);
/// # let recording = simulate::simulate(&model, &posture, &patient, &simulate::SimulationSettings::short(), 0)?;
/// # let settings = InferenceSettings::default();
/// # let TremorOutcome::Tremor(spectrum) = analyze(&recording, &settings.spectral)? else { panic!() };
/// # let observation = Observation::from_spectrum(&spectrum, posture)?;
/// let mut fit = infer(&model, &[observation], &settings)?;
/// assert_eq!(implausible_drive(&fit), None); // FCU at 0.1 MVC
/// fit.muscles[28].amplitude_mvc = 0.9;
/// assert!(implausible_drive(&fit).unwrap().contains("FCU 0.900 MVC"));
/// # Ok::<(), tremorplan::Error>(())
/// ```
pub fn implausible_drive(inference: &Inference) -> Option<String> {
    let mut over: Vec<usize> = (0..inference.muscles.len())
        .filter(|&j| inference.muscles[j].amplitude_mvc > MAX_AMPLITUDE_MVC)
        .collect();
    if over.is_empty() {
        return None;
    }
    over.sort_by(|&a, &b| {
        inference.muscles[b]
            .amplitude_mvc
            .total_cmp(&inference.muscles[a].amplitude_mvc)
    });
    let list: Vec<String> = over
        .iter()
        .map(|&j| {
            let m = &inference.muscles[j];
            format!(
                "{} {:.3} MVC (consistent with the data: {:.3}–{:.3})",
                m.muscle, m.amplitude_mvc, m.min_mvc, m.max_mvc
            )
        })
        .collect();
    Some(format!(
        "implausible drive: {} {} more than 2/π = {:.3} MVC, the largest amplitude a drive between rest and \
         maximal contraction can have; no muscle produces this. Check the recordings' angle unit (degrees read \
         as radians make every drive 57× too large: --units deg, or inDegrees=yes) and the sensor's calibration",
        list.join(", "),
        if over.len() == 1 { "is" } else { "are" },
        MAX_AMPLITUDE_MVC
    ))
}

/// The warning about a recording (`source`) whose mean angles are far from the posture (`label`) given
/// with `--posture` ([`super::posture::posture_mismatches`]), if any DOF is.
///
/// ```
/// use tremorplan::inference::posture::PostureMismatch;
/// use tremorplan::inference::warnings::posture_far;
/// use tremorplan::Dof;
/// let far = [PostureMismatch { dof: Dof::Efe, recorded_rad: 0.01, given_rad: std::f64::consts::FRAC_PI_3 }];
/// let w = posture_far("wrist.csv", "4", &far).unwrap();
/// assert!(w.contains("posture 4") && w.contains("EFE 0.6° against 60.0° (59.4° off)"), "{w}");
/// assert_eq!(posture_far("wrist.csv", "4", &[]), None);
/// ```
pub fn posture_far(source: &str, label: &str, far: &[PostureMismatch]) -> Option<String> {
    if far.is_empty() {
        return None;
    }
    let list: Vec<String> = far
        .iter()
        .map(|m| {
            format!(
                "{} {}° against {}° ({}° off)",
                m.dof.name(),
                deg1(m.recorded_rad),
                deg1(m.given_rad),
                deg1(m.difference_rad().abs())
            )
        })
        .collect();
    Some(format!(
        "{source}: the recording's mean posture is far from posture {label} given with --posture (recorded mean \
         against the posture's angle): {}; more than {:.0}°, beyond the error of a clinical measurement of a \
         posture. The fit uses posture {label}'s moment \
         arms and inertia: check --posture, and the file's angle unit (radians read as degrees put every joint \
         near 0°); if the file's angles are relative to their mean (mean removed), this does not apply",
        list.join("; "),
        POSTURE_TOLERANCE_RAD.to_degrees()
    ))
}

/// Half the width (Hz) of the bins about twice the tremor's peak that [`accelerometer_harmonic`] looks at.
pub const HARMONIC_HALF_WIDTH_HZ: f64 = 0.5;

/// How far above its median over the band (a factor on the mean measured PSD, summed over the accelerometer's
/// axes) the accelerometer's power about twice the peak must be for [`accelerometer_harmonic`] to warn: 3, well
/// above a white floor's bin-to-bin scatter (a Welch estimate of K segments scatters by about 1/√K: ±0.2 at
/// the 22 segments of the PPP file).
pub const HARMONIC_EXCESS: f64 = 3.0;

/// How far below twice the tremor's peak (Hz) the band [`accelerometer_harmonic`] advises ends.
pub const HARMONIC_MARGIN_HZ: f64 = 1.5;

/// The top of the band (Hz) that leaves a tremor's second harmonic out: [`HARMONIC_MARGIN_HZ`] below twice the
/// peak, rounded down to 0.5 Hz. What [`accelerometer_harmonic`] advises, and what the sensor study fits in.
///
/// ```
/// use tremorplan::inference::warnings::band_top_below_harmonic_hz;
/// assert_eq!(band_top_below_harmonic_hz(6.0), 10.5);
/// assert_eq!(band_top_below_harmonic_hz(5.75), 10.0);
/// ```
pub fn band_top_below_harmonic_hz(peak_hz: f64) -> f64 {
    ((2.0 * peak_hz - HARMONIC_MARGIN_HZ) * 2.0).floor() / 2.0
}

/// The warning that a sensor recording's accelerometer holds power about twice the tremor's peak frequency,
/// within the band: most likely the tremor's second harmonic. An accelerometer reads the centripetal
/// acceleration (ω² r, quadratic in the joint velocities) and the tilting of gravity in its axes, both second
/// order in the motion, so a tremor at f₀ puts power at 2f₀ that the fit's linear map (first order) cannot
/// explain: χ² rises and every interval widens, on a synthetic recording as on a real one. `None` when the band
/// does not reach 2f₀, the recording has no accelerometer, or the power there is within [`HARMONIC_EXCESS`] of
/// the band's median.
///
/// ```
/// use tremorplan::inference::warnings::accelerometer_harmonic;
/// # use tremorplan::inference::RecordingFit;
/// let f: Vec<f64> = (0..33).map(|k| 4.0 + 0.25 * k as f64).collect();
/// // a peak at 6 Hz on a white floor of 1, and 10 × the floor at 11.5-12 Hz on the accelerometer alone
/// let psd = |acc: bool| -> Vec<f64> {
///     f.iter().map(|&x| 1.0 + 50.0 * (-(x - 6.0f64).powi(2) / 0.1).exp() + if acc && x >= 11.5 { 9.0 } else { 0.0 }).collect()
/// };
/// # let names = ["gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z"];
/// # let fit = RecordingFit { source: "w.csv".into(), posture: "4".into(), posture_angles_deg: vec![], dofs: names.iter().map(|s| s.to_string()).collect(), units: vec![], has_phases: true, peak_hz: 6.0, frequencies_hz: f.clone(), shape_per_hz: vec![], measured_psd: names.iter().map(|n| psd(n.starts_with("acc"))).collect(), fitted_psd: vec![], noise_floor_rad2_per_hz: vec![], measured_band_power_rad2: vec![], drive_band_power_rad2: vec![], noise_band_power_rad2: vec![], coherence: vec![], chi2: 0.0, rows: 0 };
/// let w = accelerometer_harmonic("w.csv", &fit).unwrap();
/// assert!(w.contains("2 × 6.00 Hz = 12.0 Hz") && w.contains("--band 4:10.5"), "{w}");
/// let mut below = fit.clone();
/// below.frequencies_hz.truncate(25); // 4-10 Hz: the band does not reach 12 Hz
/// below.measured_psd.iter_mut().for_each(|p| p.truncate(25));
/// assert_eq!(accelerometer_harmonic("w.csv", &below), None);
/// ```
pub fn accelerometer_harmonic(source: &str, fit: &RecordingFit) -> Option<String> {
    let excess = accelerometer_harmonic_excess(fit)?;
    let f = &fit.frequencies_hz;
    let harmonic = 2.0 * fit.peak_hz;
    let advice = match band_below_harmonic(fit) {
        Some(high) => format!("; a band ending below it (e.g. --band {}:{high}) leaves it out", f[0]),
        None => String::new(),
    };
    Some(format!(
        "{source}: the accelerometer's power about twice the tremor's peak (2 × {:.2} Hz = {harmonic:.1} Hz, within \
         the band) is {excess:.1} × its median over the band: most likely the tremor's second harmonic (the \
         centripetal acceleration and the tilting of gravity are second order in the motion), which the linear \
         model cannot explain, so χ² rises and the intervals widen{advice}",
        fit.peak_hz
    ))
}

/// The accelerometer's mean power within [`HARMONIC_HALF_WIDTH_HZ`] of twice the tremor's peak over its median
/// in the band (summed over its axes), where that exceeds [`HARMONIC_EXCESS`]: the measure behind
/// [`accelerometer_harmonic`]. `None` when the band does not reach twice the peak, the recording has no
/// accelerometer, or the power there is within [`HARMONIC_EXCESS`] of the median.
pub fn accelerometer_harmonic_excess(fit: &RecordingFit) -> Option<f64> {
    let acc: Vec<&Vec<f64>> = fit
        .dofs
        .iter()
        .zip(&fit.measured_psd)
        .filter(|(name, _)| name.starts_with("acc_"))
        .map(|(_, psd)| psd)
        .collect();
    if acc.is_empty() {
        return None;
    }
    let total: Vec<f64> = (0..fit.frequencies_hz.len())
        .map(|k| acc.iter().map(|p| p[k]).sum())
        .collect();
    harmonic_excess(&fit.frequencies_hz, &total, fit.peak_hz).filter(|&excess| excess > HARMONIC_EXCESS)
}

/// The mean of `psd` (one value per bin of `frequencies_hz`) within [`HARMONIC_HALF_WIDTH_HZ`] of twice
/// `peak_hz`, over its median across the bins: how far the second harmonic stands out of the band. `None` when
/// no bin lies that near twice the peak (or the peak is not a frequency).
///
/// ```
/// use tremorplan::inference::warnings::harmonic_excess;
/// let f: Vec<f64> = (0..33).map(|k| 4.0 + 0.25 * k as f64).collect();
/// let psd: Vec<f64> = f.iter().map(|&x| if (x - 12.0).abs() <= 0.5 { 10.0 } else { 1.0 }).collect();
/// assert_eq!(harmonic_excess(&f, &psd, 6.0), Some(10.0));
/// assert_eq!(harmonic_excess(&f, &psd, 7.0), None); // 14 Hz is outside the bins
/// ```
pub fn harmonic_excess(frequencies_hz: &[f64], psd: &[f64], peak_hz: f64) -> Option<f64> {
    if frequencies_hz.is_empty() || psd.len() != frequencies_hz.len() || peak_hz.is_nan() || peak_hz <= 0.0 {
        return None;
    }
    let harmonic = 2.0 * peak_hz;
    let near: Vec<f64> = frequencies_hz
        .iter()
        .zip(psd)
        .filter(|(f, _)| (*f - harmonic).abs() <= HARMONIC_HALF_WIDTH_HZ + 1e-9)
        .map(|(_, p)| *p)
        .collect();
    if near.is_empty() {
        return None;
    }
    let mut sorted = psd.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let excess = near.iter().sum::<f64>() / near.len() as f64 / median;
    excess.is_finite().then_some(excess)
}

/// The top (Hz) of a band that leaves the second harmonic of `fit`'s peak out ([`band_top_below_harmonic`]
/// with the top of the band fitted).
pub fn band_below_harmonic(fit: &RecordingFit) -> Option<f64> {
    band_top_below_harmonic(fit.peak_hz, *fit.frequencies_hz.last()?)
}

/// The top (Hz) of a band that leaves the second harmonic of a peak at `peak_hz` out
/// ([`band_top_below_harmonic_hz`]), when that is below `band_top_hz` and still holds the peak with
/// [`PEAK_MARGIN_HZ`] to spare; `None` otherwise (the band already ends below it, or a cut band would hardly hold the peak).
///
/// ```
/// use tremorplan::inference::warnings::band_top_below_harmonic;
/// assert_eq!(band_top_below_harmonic(5.75, 12.0), Some(10.0));
/// assert_eq!(band_top_below_harmonic(6.75, 12.0), None); // 12 Hz already ends 1.5 Hz below 13.5
/// assert_eq!(band_top_below_harmonic(2.0, 12.0), None); // 2.5 Hz would leave the peak no room
/// ```
pub fn band_top_below_harmonic(peak_hz: f64, band_top_hz: f64) -> Option<f64> {
    let high = band_top_below_harmonic_hz(peak_hz);
    (high >= peak_hz + PEAK_MARGIN_HZ && high < band_top_hz).then_some(high)
}

/// An angle (rad) in degrees to 0.1°, without a sign on zero (`-0.0`).
fn deg1(rad: f64) -> String {
    let d = (rad.to_degrees() * 10.0).round() / 10.0;
    format!("{:.1}", d + 0.0)
}
