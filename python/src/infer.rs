//! `infer(recordings, ...)`: the muscle drive that could cause recorded tremor, with intervals and the
//! groups the recordings cannot tell apart (the CLI's `tremorplan infer`, without its files).

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use tremorplan::error::Error;
use tremorplan::inference::band::BandCut;
use tremorplan::inference::observation::{Recorded, observations_in_band};
use tremorplan::inference::posture::{PostureChoice, operating_posture, posture_mismatches};
use tremorplan::inference::sensor_run::{SensorRequest, infer_sensor_recording};
use tremorplan::inference::warnings::{POSTURE_TOLERANCE_RAD, implausible_drive, posture_far};
use tremorplan::inference::{InferenceSettings, Observation, Prior, infer as run_infer};
use tremorplan::recording::spectrum::{Band, Resolution, TremorOutcome, analyze};
use tremorplan::recording::units::UnitCheck;

use crate::model::PyModel;
use crate::recording::{Read, angle_unit, from_dict, read};
use crate::{NoTremorError, select, to_py, usage};

/// One recording: a file, or one already in memory.
enum Input {
    Path(PathBuf),
    Read(Read),
}

/// The wearable-sensor options of `tremorplan.infer`, as given (`site` `None`: joint-angle recordings).
#[derive(Debug, Clone, FromPyObject)]
#[pyo3(from_item_all)]
pub struct SensorOptions {
    site: Option<String>,
    distance_m: Option<f64>,
    offset_m: Option<String>,
    mounting: String,
    windows: String,
    gyro_units: Option<String>,
    acc_units: Option<String>,
}

/// The library's CLI option names in a sensor fit's usage errors, and the Python parameters they are.
const SENSOR_PARAMETERS: [(&str, &str); 10] = [
    ("--sensor", "sensor"),
    ("--windows", "windows"),
    ("--posture", "postures"),
    ("--sensor-distance-m", "sensor_distance_m"),
    ("--sensor-offset-m", "sensor_offset_m"),
    ("--mounting", "mounting"),
    ("--gyro-units", "gyro_units"),
    ("--acc-units", "acc_units"),
    ("--resolution", "resolution_hz"),
    ("--model", "model"),
];

/// A sensor fit's error with the Python parameter named where the library names the CLI's option.
fn sensor_error(e: Error) -> PyErr {
    match e {
        Error::Usage { option, message } => match SENSOR_PARAMETERS.iter().find(|(cli, _)| *cli == option) {
            Some((_, parameter)) => usage(parameter, message),
            None => to_py(Error::usage(option, message)),
        },
        e => to_py(e),
    }
}

/// Fits one wearable-sensor recording as `tremorplan infer --sensor` does (the library's
/// [`infer_sensor_recording`]): (inference, warnings, sources, drive.csv, the sensor's report as JSON).
/// `band_auto`: the band is the default (`band` not given), which the fit may cut below the accelerometer's
/// second harmonic; `trust_units`: read the sensor's channels as declared.
#[allow(clippy::too_many_arguments)]
fn infer_sensor_file(
    py: Python<'_>,
    model: &PyModel,
    inputs: Vec<Input>,
    posture: Option<usize>,
    settings: &InferenceSettings,
    options: &SensorOptions,
    resolution_hz: f64,
    band_auto: bool,
    trust_units: bool,
) -> PyResult<Inferred> {
    let mut paths = Vec::with_capacity(inputs.len());
    for input in inputs {
        match input {
            Input::Path(p) => paths.push(p),
            Input::Read(_) => {
                return Err(usage(
                    "recordings",
                    "a wearable-sensor recording is read from its file (an IMU CSV, or a TSDF recording's metadata or folder), not a Recording",
                ));
            }
        }
    }
    let m = model.inner.clone();
    let site = options.site.as_deref().unwrap_or_default();
    let request = SensorRequest {
        site,
        distance_m: options.distance_m,
        offset_m: options.offset_m.as_deref(),
        mounting: &options.mounting,
        windows: &options.windows,
        gyro_units: options.gyro_units.as_deref(),
        acc_units: options.acc_units.as_deref(),
        trust_units,
        resolution_hz,
        band_auto,
    };
    let run = py
        .detach(|| infer_sensor_recording(&m, &paths, &request, posture, settings, &mut |_| {}))
        .map_err(sensor_error)?;
    let mut warnings = run.warnings;
    warnings.extend(implausible_drive(&run.inference));
    let json = serde_json::to_string(&run.inference).map_err(|e| to_py(Error::render("inference", e)))?;
    let report = serde_json::to_string(&run.report).map_err(|e| to_py(Error::render("sensor", e)))?;
    let csv = tremorplan::inference::drive_file::drive_csv(&run.inference);
    let sources = paths.iter().map(|p| p.display().to_string()).collect();
    let band_cut = band_cut_json(run.report.band_cut.as_ref()).map_err(to_py)?;
    Ok((json, warnings, sources, csv, Some(report), band_cut))
}

/// fit.json's `band_cut`, as JSON.
fn band_cut_json(cut: Option<&BandCut>) -> tremorplan::Result<Option<String>> {
    cut.map(|c| serde_json::to_string(c).map_err(|e| Error::render("band_cut", e)))
        .transpose()
}

/// What `_infer` returns: fit.json's `inference` as JSON, the warnings, the recordings' sources, drive.csv's
/// text, for a sensor recording fit.json's `sensor` as JSON, and fit.json's `band_cut` as JSON.
type Inferred = (String, Vec<String>, Vec<String>, String, Option<String>, Option<String>);

/// Infers the drive; see `tremorplan.infer`. Returns the inference as JSON (the `inference` object of the
/// CLI's fit.json), the run's warnings, the recordings' sources, drive.csv's text and (a wearable-sensor
/// recording) the `sensor` object of fit.json.
#[pyfunction]
#[pyo3(name = "_infer", signature = (model, recordings, postures, band, resolution_hz, units, trust_units, prior, confidence, sensor))]
#[allow(clippy::too_many_arguments)]
pub fn infer(
    py: Python<'_>,
    model: &PyModel,
    recordings: Vec<Bound<'_, PyAny>>,
    postures: Option<&Bound<'_, PyAny>>,
    band: Option<(f64, f64)>,
    resolution_hz: f64,
    units: &str,
    trust_units: bool,
    prior: &str,
    confidence: f64,
    sensor: SensorOptions,
) -> PyResult<Inferred> {
    let m = model.inner.clone();
    let n = recordings.len();
    if n == 0 {
        return Err(usage(
            "recordings",
            "must be at least 1 (the fit needs a recording), found 0",
        ));
    }
    if n > 64 {
        return Err(to_py(Error::TooLarge {
            what: "recordings".into(),
            size: n.to_string(),
            limit: "64".into(),
            estimate: None,
        }));
    }
    let mut inputs = Vec::with_capacity(n);
    for r in &recordings {
        inputs.push(match r.cast::<PyDict>() {
            Ok(d) => Input::Read(from_dict(d)?),
            Err(_) => Input::Path(r.extract::<PathBuf>()?),
        });
    }
    let chosen: Vec<Option<usize>> = match postures {
        None => vec![None; n],
        Some(p) => {
            let idx = select::postures(&m, Some(p))?;
            match idx.len() {
                1 => vec![Some(idx[0]); n],
                k if k == n => idx.into_iter().map(Some).collect(),
                k => {
                    return Err(usage(
                        "postures",
                        format!("give one posture for every recording, or one for each of the {n}; found {k}"),
                    ));
                }
            }
        }
    };
    let mut settings = InferenceSettings::default().with_band(match band {
        Some((low, high)) => Band::new(low, high).map_err(|e| usage("band", e.to_string()))?,
        None => Band::TREMOR,
    });
    settings.spectral = settings.spectral.with_resolution(Resolution::Hz(resolution_hz));
    settings.prior = Prior::parse(prior).map_err(|e| usage("prior", e.to_string()))?;
    settings.confidence = confidence;
    settings.validate().map_err(to_py)?;
    if sensor.site.is_some() {
        return infer_sensor_file(
            py,
            model,
            inputs,
            chosen[0],
            &settings,
            &sensor,
            resolution_hz,
            band.is_none(),
            trust_units,
        );
    }
    for (given, parameter) in [
        (sensor.distance_m.is_some(), "sensor_distance_m"),
        (sensor.offset_m.is_some(), "sensor_offset_m"),
        (!sensor.mounting.trim().eq_ignore_ascii_case("unknown"), "mounting"),
        (sensor.windows != "all", "windows"),
        (sensor.gyro_units.is_some(), "gyro_units"),
        (sensor.acc_units.is_some(), "acc_units"),
    ] {
        if given {
            return Err(usage(
                parameter,
                "applies to a wearable-sensor recording: give sensor (forearm or hand) too",
            ));
        }
    }
    let unit = angle_unit(units)?;
    let check = UnitCheck::from_trust_units(trust_units);
    let outcome = py.detach(move || -> tremorplan::Result<Result<_, String>> {
        let mut recorded = Vec::new();
        let mut warnings = Vec::new();
        let mut sources = Vec::new();
        for (input, posture) in inputs.into_iter().zip(&chosen) {
            let read = match input {
                Input::Path(p) => read(&p, unit, check)?,
                Input::Read(r) => r,
            };
            match read {
                Read::Summary(summary) => {
                    sources.push(summary.source.clone());
                    let Some(i) = posture else {
                        return Err(Error::usage(
                            "postures",
                            format!(
                                "{}: a summary has no joint angles; give the posture it was recorded in",
                                summary.source
                            ),
                        ));
                    };
                    match Observation::from_summary(&summary, m.postures[*i].clone()) {
                        Ok(o) => recorded.push(Recorded::Summary(o)),
                        Err(Error::Invalid { message, .. }) if message.contains("no tremor") => {
                            return Ok(Err(format!("{}: {message}", summary.source)));
                        }
                        Err(e) => return Err(e),
                    }
                }
                Read::Series(recording) => {
                    let recording = recording.to_dh()?;
                    sources.push(recording.source().to_string());
                    let spectrum = match analyze(&recording, &settings.spectral)? {
                        TremorOutcome::Tremor(s) => s,
                        TremorOutcome::NoTremor(none) => return Ok(Err(none.to_string())),
                    };
                    let choice = match posture {
                        Some(i) => PostureChoice::Tabulated(*i),
                        None => PostureChoice::MeanAngles,
                    };
                    let operating = operating_posture(&m, &recording, &choice)?;
                    if let Some(i) = posture {
                        let given = &m.postures[*i];
                        let far = posture_mismatches(&recording, given, POSTURE_TOLERANCE_RAD);
                        warnings.extend(posture_far(recording.source(), &given.label(), &far));
                    }
                    recorded.push(Recorded::Spectrum(spectrum, operating));
                }
            }
        }
        // With the default band, its lower edge moves below a slow tremor's peak, as the CLI's does.
        let first_band = settings.spectral.band;
        let in_band = observations_in_band(recorded, &settings.spectral, band.is_none())?;
        let mut settings = settings;
        settings.spectral = in_band.settings;
        warnings.extend(in_band.warnings);
        let (observations, lowered) = (in_band.observations, in_band.lowered);
        let inference = run_infer(&m, &observations, &settings)?;
        warnings.extend(implausible_drive(&inference));
        let json = serde_json::to_string(&inference).map_err(|e| Error::render("inference", e))?;
        let csv = tremorplan::inference::drive_file::drive_csv(&inference);
        let cut = lowered.map(|(low, peak)| BandCut::lower_edge(first_band, low, peak, inference.reduced_chi2));
        Ok(Ok((json, warnings, sources, csv, None, band_cut_json(cut.as_ref())?)))
    });
    match outcome.map_err(to_py)? {
        Ok(done) => Ok(done),
        Err(no_tremor) => Err(NoTremorError::new_err(format!("{no_tremor}; no drive inferred"))),
    }
}
