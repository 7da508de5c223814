//! A wearable-sensor recording's fit as the command line (`tremorplan infer --sensor SITE`) and the Python
//! package (`tremorplan.infer(..., sensor=SITE)`) run it: the options as given checked, the recording opened
//! (twice when only its tremor windows are fitted: once for the labels, once for the spectra; both streamed),
//! the sensor's cross-spectra, then [`infer_sensor`] with its mounting, and the warnings of the run.
//!
//! Messages name the command line's options (`--sensor`, `--posture`, `--sensor-distance-m`,
//! `--sensor-offset-m`, `--mounting`,
//! `--windows`, `--model`), as [`Error::Usage`]'s `option` where they are usage errors, so that another caller
//! can name its own parameters.

use std::path::{Path, PathBuf};

use super::Inference;
use super::InferenceSettings;
use super::sensor::{SensorSite, parse_mounting, parse_offset};
use super::sensor_fit::{BandCut, GRAVITY_TOLERANCE_DEG, Mounting, SensorReport, SensorSetup, infer_sensor};
use super::sensor_spectrum::{SensorSpectrum, WindowSelection, sensor_spectrum};
use crate::error::{Error, Location, Result};
use crate::model::{Model, Posture};
use crate::recording::imu::{CsvUnits, STANDARD_GRAVITY};
use crate::recording::spectrum::Band;
use crate::recording::tsdf::open_imu;
use crate::recording::units::UnitCheck;
use crate::tremor::{Definitions, TremorSettings, analyze};

/// The sensor options of a fit, as given (the command line's strings); [`infer_sensor_recording`] checks them
/// and shows one built.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorRequest<'a> {
    /// The site: `forearm` (aliases `watch`, `wrist`) or `hand` (`glove`, `ring`).
    pub site: &'a str,
    /// The sensor's distance from its segment's proximal joint centre (m); `None`: the site's default.
    pub distance_m: Option<f64>,
    /// The sensor's offset from its segment's long axis, `x,y,z` (m) in the segment's link frame
    /// ([`parse_offset`]); `None`: on the axis.
    pub offset_m: Option<&'a str>,
    /// The sensor's axes in the segment's link frame (`+x,+y,+z`, ...), or `unknown`.
    pub mounting: &'a str,
    /// The samples fitted: `all`, or `tremor` (the windows `tremorplan tremor` labels tremor).
    pub windows: &'a str,
    /// The gyroscope's unit of a CSV whose header does not state it (`deg/s`, `rad/s`).
    pub gyro_units: Option<&'a str>,
    /// The accelerometer's unit of a CSV whose header does not state it (`g`, `m/s2`).
    pub acc_units: Option<&'a str>,
    /// Read the sensor's channels as declared, without the check that refuses numbers contradicting their
    /// units ([`crate::recording::imu_units`]; `--trust-units`).
    pub trust_units: bool,
    /// The Welch resolution (Hz).
    pub resolution_hz: f64,
    /// `true` when the settings' band is the default rather than one the user chose: then, with an
    /// accelerometer, the band ends below twice the measured peak, where the tremor's second harmonic lies
    /// ([`infer_sensor_with_band_rule`]), and the report says so ([`SensorReport::band_cut`]). `false`: the band
    /// is fitted as given, with a warning where the harmonic stands out.
    pub band_auto: bool,
}

/// Where a sensor sits, from the options as given: its site, its distance from the segment's proximal joint
/// centre (m; the site's default if none is given) and its offset from the segment's long axis (m, segment link
/// frame). `infer --sensor` and `simulate --sensor` share it, so that both check the same things and name the same
/// options (`--sensor`, `--model`, `--sensor-distance-m`, `--sensor-offset-m`).
///
/// ```
/// use tremorplan::inference::sensor_run::SensorPlacement;
/// let model = tremorplan::Model::embedded_default().unwrap();
/// let watch = SensorPlacement::from_options(&model, "watch", None, Some("0,0.02,0")).unwrap();
/// assert_eq!(watch.site.name(), "forearm");
/// assert!(watch.distance_m > 0.1 && watch.offset_m.y == 0.02);
/// let far = SensorPlacement::from_options(&model, "watch", Some(0.9), None).unwrap_err().to_string();
/// assert!(far.starts_with("--sensor-distance-m: "), "{far}");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorPlacement {
    /// The segment the sensor is on.
    pub site: SensorSite,
    /// Distance from the segment's proximal joint centre along its long axis (m).
    pub distance_m: f64,
    /// Offset from the long axis in the segment's link frame (m).
    pub offset_m: nalgebra::Vector3<f64>,
}

impl SensorPlacement {
    /// Checks the options: a known site, a model with a kinematic chain, a point on the segment, an offset of
    /// three finite numbers no larger than [`super::sensor::MAX_SENSOR_OFFSET_M`].
    pub fn from_options(model: &Model, site: &str, distance_m: Option<f64>, offset_m: Option<&str>) -> Result<Self> {
        let site = SensorSite::parse(site).map_err(|e| Error::usage("--sensor", e.to_string()))?;
        let chain = model.chain.as_ref().ok_or_else(|| {
            Error::usage(
                "--model",
                "the model has no kinematic chain (kinematics.toml): a sensor needs one",
            )
        })?;
        let distance_m = distance_m.unwrap_or_else(|| site.default_distance_m(chain));
        // Checked here so that the message names the option.
        chain.segment_point(site.segment(), distance_m).map_err(|e| match e {
            Error::Usage { message, .. } => Error::usage("--sensor-distance-m", message),
            other => other,
        })?;
        let offset_m = match offset_m {
            Some(text) => parse_offset(text)?,
            None => nalgebra::Vector3::zeros(),
        };
        Ok(SensorPlacement {
            site,
            distance_m,
            offset_m,
        })
    }
}

/// A sensor recording's fit: the inference, the sensor's report (fit.json's `sensor`), the band fitted and the
/// warnings of the run (the caller adds [`super::warnings::implausible_drive`]).
#[derive(Debug, Clone)]
pub struct SensorRun {
    /// The inferred drive.
    pub inference: Inference,
    /// Where the sensor was, its mounting, what it can and cannot identify.
    pub report: SensorReport,
    /// The settings fitted: those given, with the band cut when [`SensorRequest::band_auto`] cut it.
    pub settings: InferenceSettings,
    /// A mean acceleration that is not gravity's, a gravity far from the one the posture predicts, the
    /// accelerometer's second harmonic within a band given.
    pub warnings: Vec<String>,
}

/// Fits one sensor recording (`recordings` must be exactly one: a TSDF recording, its metadata or folder, or an
/// IMU CSV) held in the posture `posture` (an index into `model.postures`; required: a sensor records no joint
/// angles). `note` is told what was done as it is done, for a console (how many windows were labelled tremor,
/// a band cut); not warnings.
///
/// With [`SensorRequest::band_auto`] and an accelerometer, the band ends below twice the measured peak
/// ([`infer_sensor_with_band_rule`]); [`SensorRun::settings`] then has that band and [`SensorReport::band_cut`]
/// says what was cut and why. Without it, the band is fitted as given, with a warning where the accelerometer's
/// second harmonic stands out within it.
///
/// ```no_run
/// use tremorplan::inference::sensor_run::{SensorRequest, infer_sensor_recording};
/// let model = tremorplan::Model::embedded_default()?;
/// let request = SensorRequest {
///     site: "watch",
///     distance_m: None,
///     offset_m: None,
///     mounting: "unknown",
///     windows: "all",
///     gyro_units: None,
///     acc_units: None,
///     trust_units: false,
///     resolution_hz: 0.25,
///     band_auto: true,
/// };
/// let settings = tremorplan::inference::InferenceSettings::default();
/// let run = infer_sensor_recording(&model, &["watch.csv".into()], &request, Some(3), &settings, &mut |n| eprintln!("{n}"))?;
/// println!("{:?}", run.report.identifiability.invisible);
/// # Ok::<(), tremorplan::Error>(())
/// ```
///
/// Bad options are errors that name the option, before the recording is read:
///
/// ```
/// use tremorplan::inference::sensor_run::{SensorRequest, infer_sensor_recording};
/// let model = tremorplan::Model::embedded_default().unwrap();
/// let settings = tremorplan::inference::InferenceSettings::default();
/// let mut request = SensorRequest {
///     site: "ankle",
///     distance_m: None,
///     offset_m: None,
///     mounting: "unknown",
///     windows: "all",
///     gyro_units: None,
///     acc_units: None,
///     trust_units: false,
///     resolution_hz: 0.25,
///     band_auto: true,
/// };
/// let run = |r: &SensorRequest, posture| infer_sensor_recording(&model, &["w.csv".into()], r, posture, &settings, &mut |_| {});
/// let e = run(&request, Some(3)).unwrap_err().to_string();
/// assert!(e.starts_with("--sensor: unknown sensor site `ankle`"), "{e}");
/// request.site = "watch";
/// assert!(run(&request, None).unwrap_err().to_string().starts_with("--posture: "));
/// assert!(run(&request, Some(999)).unwrap_err().to_string().contains("out of range"));
/// request.distance_m = Some(0.9);
/// assert!(run(&request, Some(3)).unwrap_err().to_string().starts_with("--sensor-distance-m: "));
/// request.distance_m = None;
/// request.offset_m = Some("0.02,0");
/// assert!(run(&request, Some(3)).unwrap_err().to_string().starts_with("--sensor-offset-m: "));
/// ```
pub fn infer_sensor_recording(
    model: &Model,
    recordings: &[PathBuf],
    request: &SensorRequest,
    posture: Option<usize>,
    settings: &InferenceSettings,
    note: &mut dyn FnMut(&str),
) -> Result<SensorRun> {
    let [path] = recordings else {
        return Err(Error::usage(
            "--sensor",
            format!("one sensor recording at a time; found {}", recordings.len()),
        ));
    };
    let path: &Path = path;
    let units = CsvUnits::parse(request.gyro_units, request.acc_units)?;
    let check = UnitCheck::from_trust_units(request.trust_units);
    let placement = SensorPlacement::from_options(model, request.site, request.distance_m, request.offset_m)?;
    let Some(p) = posture else {
        return Err(Error::usage(
            "--posture",
            format!(
                "{}: a sensor recording has no joint angles; give the posture the patient held (name or number)",
                path.display()
            ),
        ));
    };
    let Some(held) = model.postures.get(p) else {
        return Err(Error::usage(
            "--posture",
            format!(
                "posture index {p} is out of range: the model has {} postures",
                model.postures.len()
            ),
        ));
    };
    let mounting = if request.mounting.trim().eq_ignore_ascii_case("unknown") {
        Mounting::Unknown
    } else {
        Mounting::Known(parse_mounting(request.mounting)?)
    };
    let tremor_settings = TremorSettings::new(Definitions::tremorplan());
    let selection = match request.windows {
        "all" => WindowSelection::All,
        "tremor" => {
            let mut source = open_imu(path, units, check)?;
            let result = analyze(source.as_mut(), &tremor_settings, &mut |_| {})?;
            let tremor = result.windows.iter().filter(|w| w.tremor).count();
            note(&format!(
                "{}: {tremor} of {} windows labelled tremor (tremorplan definitions); fitting those",
                path.display(),
                result.windows.len()
            ));
            if tremor == 0 {
                return Err(Error::Invalid {
                    location: Location::file(path.display().to_string()),
                    message: format!(
                        "no window of the {} is labelled tremor: nothing to fit (`tremorplan tremor` shows why; \
                         --windows all fits every sample)",
                        result.windows.len()
                    ),
                });
            }
            WindowSelection::tremor(&result.windows, tremor_settings.definitions.window_s)
        }
        other => {
            return Err(Error::usage(
                "--windows",
                format!("unknown sample selection `{other}`; valid: all, tremor"),
            ));
        }
    };
    let posture = held.clone();
    let setup = SensorSetup {
        site: placement.site,
        distance_m: placement.distance_m,
        offset_m: placement.offset_m,
        mounting,
    };
    let mut source = open_imu(path, units, check)?;
    let declared_gyro = source.info().gyro_unit;
    // With the default band, the spectra reach down to where its lower edge may move (the band rule below).
    let spectra_band = if request.band_auto {
        search_band(settings.spectral.band)?
    } else {
        settings.spectral.band
    };
    let spectrum = sensor_spectrum(
        source.as_mut(),
        &tremor_settings.resample,
        spectra_band,
        request.resolution_hz,
        selection,
    )?;
    let source = path.display().to_string();
    let checked = (check == UnitCheck::Plausibility).then(|| spectrum.clone());
    let fit = |s: SensorSpectrum, note: &mut dyn FnMut(&str)| {
        infer_sensor_with_band_rule(
            model,
            s,
            &setup,
            &posture,
            settings,
            request.windows,
            request.band_auto,
            &source,
            note,
        )
    };
    let fitted = fit(spectrum, note)?;
    if let Some(spectrum) = checked {
        let fit = |s: SensorSpectrum| fit(s, &mut |_| {}).map(|run| run.inference.reduced_chi2);
        if let Some(implausible) = gyroscope_unit_by_fit(&spectrum, declared_gyro, fitted.inference.reduced_chi2, fit)?
        {
            return Err(Error::Invalid {
                location: Location::file(source),
                message: implausible.message(),
            });
        }
    }
    let (inference, report, mut warnings) = (fitted.inference, fitted.report, fitted.warnings);
    if let Some(n) = report.mounting.gravity_norm_m_s2 {
        if (n - STANDARD_GRAVITY).abs() > 0.1 * STANDARD_GRAVITY {
            warnings.push(format!(
                "{}: the mean acceleration is {n:.2} m/s², not gravity's 9.81: the sensor was not still on average, \
                 or its orientation changed between the samples used (the mean of turning vectors is shorter), so \
                 the direction of gravity (and the mounting fitted to it) is uncertain",
                path.display()
            ));
        }
    }
    if let Some(a) = report.mounting.gravity_angle_deg {
        if a > GRAVITY_TOLERANCE_DEG {
            warnings.push(format!(
                "{}: the measured gravity is {a:.0}° from the one posture {} and the mounting given predict: the \
                 segment was not held as that posture says, or the mounting is not the one given",
                path.display(),
                posture.label()
            ));
        }
    }
    Ok(SensorRun {
        inference,
        report,
        settings: fitted.settings,
        warnings,
    })
}

/// A fit whose reduced χ² exceeds this is tried again with the gyroscope's numbers in the other unit
/// ([`gyroscope_unit_by_fit`]): far above any fit of a recording in its right units seen (the PPP watch, the
/// worst real case, 7.2; the synthetic watch with the accelerometer's harmonic in the band, 11.5).
pub const UNIT_REFIT_REDUCED_CHI2: f64 = 20.0;

/// The other unit is taken as the recording's when its fit's reduced χ² is at most this fraction of the
/// declared unit's.
pub const UNIT_REFIT_GAIN: f64 = 0.1;

/// With a fit as poor as [`UNIT_REFIT_REDUCED_CHI2`] (`declared_reduced_chi2`), the fit (`fit`, the same
/// settings) of `spectrum` with the gyroscope's numbers read in the other unit of deg/s and rad/s: when its
/// reduced χ² is at most [`UNIT_REFIT_GAIN`] of the declared one's, the declared unit is refused. The
/// readers' own check ([`crate::recording::imu_units`]) needs the sensor to turn; this one, the sensor's
/// model, finds the unit of a tremor recorded at one posture too (rad/s declared deg/s: the synthetic watch
/// of PT 0.1 MVC, `tests/it/imu_units.rs`, fits at a reduced χ² of 133 as declared and 0.83 in rad/s).
///
/// ```
/// use tremorplan::inference::sensor_run::gyroscope_unit_by_fit;
/// use tremorplan::recording::imu::GyroUnit;
/// # fn check(spectrum: &tremorplan::inference::sensor_spectrum::SensorSpectrum) -> tremorplan::Result<()> {
/// // a good fit is not tried again
/// let never = |_| -> tremorplan::Result<f64> { unreachable!() };
/// assert_eq!(gyroscope_unit_by_fit(spectrum, GyroUnit::DegPerS, 1.2, never)?, None);
/// # Ok(()) }
/// ```
pub fn gyroscope_unit_by_fit(
    spectrum: &SensorSpectrum,
    declared: crate::recording::imu::GyroUnit,
    declared_reduced_chi2: f64,
    fit: impl Fn(SensorSpectrum) -> Result<f64>,
) -> Result<Option<crate::recording::imu_units::Implausible>> {
    use crate::recording::imu::GyroUnit;
    // (a NaN χ² is no evidence either)
    if declared_reduced_chi2.is_nan() || declared_reduced_chi2 <= UNIT_REFIT_REDUCED_CHI2 {
        return Ok(None);
    }
    // SI values as read; the other unit's numbers give them times this
    let factor = match declared {
        GyroUnit::RadPerS => std::f64::consts::PI / 180.0,
        GyroUnit::DegPerS => 180.0 / std::f64::consts::PI,
    };
    // A fit that fails in the other unit is no evidence against the declared one.
    let Ok(other) = fit(spectrum.with_gyro_scaled(factor)) else {
        return Ok(None);
    };
    Ok((other <= UNIT_REFIT_GAIN * declared_reduced_chi2).then_some(
        crate::recording::imu_units::Implausible::GyroscopeFit {
            declared,
            declared_reduced_chi2,
            other_reduced_chi2: other,
        },
    ))
}

/// The band a default band's spectra are computed over: from [`super::band::BAND_FLOOR_HZ`] (or the band's
/// own lower edge, if lower) to its top, so that the band rule can move its lower edge
/// ([`infer_sensor_with_band_rule`]).
///
/// ```
/// use tremorplan::inference::sensor_run::search_band;
/// use tremorplan::recording::spectrum::Band;
/// assert_eq!(search_band(Band::new(4.0, 12.0)?)?, Band::new(2.0, 12.0)?);
/// # Ok::<(), tremorplan::Error>(())
/// ```
pub fn search_band(band: Band) -> Result<Band> {
    Band::new(super::band::BAND_FLOOR_HZ.min(band.low_hz()), band.high_hz())
}

/// [`infer_sensor`] with [`infer_sensor_recording`]'s band rule, for a caller that makes the spectra itself
/// (`first`: the sensor's spectra over the settings' band or wider; the sensor study's synthetic recordings).
/// With `band_auto` the settings' band is the default's, and it changes where the tremor needs it:
/// - its lower edge moves below a peak within [`super::band::PEAK_MARGIN_HZ`] of it
///   ([`super::band::band_low_below_peak`]), as far as `first` reaches (to
///   [`super::band::BAND_FLOOR_HZ`] when it starts there, as [`infer_sensor_recording`]'s does): without it
///   the fit explains only the tremor's upper flank and every amplitude counts only the power within the band;
/// - with an accelerometer, its top ends below twice the measured peak
///   ([`super::warnings::band_top_below_harmonic`]), where an accelerometer always records the tremor's second
///   harmonic (the centripetal acceleration and gravity's tilt are second order in the motion).
///
/// [`SensorReport::band_cut`] says what changed and `note` is told. Without `band_auto`, or should the changed
/// band not fit, the settings' band is fitted, with the warnings where the harmonic stands out
/// ([`super::warnings::accelerometer_harmonic`]) or the peak lies at the band's edge
/// ([`super::band::peak_at_band_edge`]). `source` names the recording in the note and the warnings. The
/// [`SensorRun`]'s warnings are the band's only.
#[allow(clippy::too_many_arguments)]
pub fn infer_sensor_with_band_rule(
    model: &Model,
    first: SensorSpectrum,
    setup: &SensorSetup,
    posture: &Posture,
    settings: &InferenceSettings,
    windows: &str,
    band_auto: bool,
    source: &str,
    note: &mut dyn FnMut(&str),
) -> Result<SensorRun> {
    let whole = settings.spectral.band;
    let accelerometer = first.channels == 6;
    let lowest = first.frequencies_hz.first().copied().unwrap_or(whole.low_hz());
    let low = if band_auto {
        super::band::band_low_below_peak(whole, |b| {
            let b = Band::new(b.low_hz().max(lowest), b.high_hz()).ok()?;
            let peak = first.within(b).peak_hz();
            peak.is_finite().then_some(peak)
        })
        .map(|low| low.max(lowest))
        .filter(|&low| low < whole.low_hz())
    } else {
        None
    };
    let lowered = Band::new(low.unwrap_or(whole.low_hz()), whole.high_hz())?;
    let peak_hz = first.within(lowered).peak_hz();
    let cut_top =
        super::warnings::band_top_below_harmonic(peak_hz, whole.high_hz()).filter(|_| band_auto && accelerometer);
    let in_whole = first.within(whole);
    let mut warnings = Vec::new();
    if low.is_some() || cut_top.is_some() {
        let band = Band::new(lowered.low_hz(), cut_top.unwrap_or(whole.high_hz()))?;
        let cut_settings = settings.with_band(band);
        // the changed band's bins of the same spectra: the recording is not read again
        match infer_sensor(model, &first.within(band), setup, posture, &cut_settings, windows) {
            Ok((inference, mut report)) => {
                let acc: Vec<f64> = in_whole
                    .measured
                    .iter()
                    .map(|m| (3..in_whole.channels).map(|c| m[(c, c)].re).sum())
                    .collect();
                let cut = BandCut {
                    first_hz: [whole.low_hz(), whole.high_hz()],
                    fitted_hz: [band.low_hz(), band.high_hz()],
                    peak_hz,
                    harmonic_excess: super::warnings::harmonic_excess(&in_whole.frequencies_hz, &acc, peak_hz),
                    fitted_reduced_chi2: inference.reduced_chi2,
                };
                note(&format!("{source}: {}", cut.describe()));
                warnings.extend(super::band::peak_at_band_edge(
                    source,
                    band,
                    peak_hz,
                    first.resolution_hz,
                ));
                report.band_cut = Some(cut);
                return Ok(SensorRun {
                    inference,
                    report,
                    settings: cut_settings,
                    warnings,
                });
            }
            // Should the changed band not fit, the settings' band's fit stands, with the warnings.
            Err(e) => warnings.push(format!(
                "{source}: fitting in {band}, the band the tremor's peak calls for, failed ({e}): the band {whole}'s \
                 fit is reported"
            )),
        }
    }
    let whole_peak = in_whole.peak_hz();
    let (inference, report) = infer_sensor(model, &in_whole, setup, posture, settings, windows)?;
    if let Some(fit) = inference.recordings.first() {
        warnings.extend(super::warnings::accelerometer_harmonic(source, fit));
    }
    warnings.extend(super::band::peak_at_band_edge(
        source,
        whole,
        whole_peak,
        first.resolution_hz,
    ));
    Ok(SensorRun {
        inference,
        report,
        settings: *settings,
        warnings,
    })
}
