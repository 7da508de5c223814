//! `tremorplan infer`: from recorded tremor to the muscle drive, with intervals.

use std::path::{Path, PathBuf};

use clap::Args;

use super::args::{ModelArg, parse_postures};
use super::{Console, Outcome};
use crate::error::{Error, Result};
use crate::inference::band::BandCut;
use crate::inference::observation::{Recorded, observations_in_band};
use crate::inference::posture::{PostureChoice, operating_posture_at, posture_mismatches_at};
use crate::inference::warnings::{POSTURE_TOLERANCE_RAD, implausible_drive, posture_far};
use crate::inference::{InferenceSettings, Observation, Prior, drive_file, infer};
use crate::model::Model;
use crate::output::OutputDir;
use crate::progress::Progress;
use crate::recording::AngleUnit;
use crate::recording::read::{SUMMARY_HEADER, read_summary};
use crate::recording::spectrum::{Band, Resolution, TremorOutcome};
use crate::recording::stream::{DEFAULT_MAX_DURATION_S, StreamSettings, analyze_file};
use crate::recording::units::UnitCheck;
use crate::report::inference::{InferenceContext, write_inference};

/// `infer RECORDING... --out DIR`.
#[derive(Debug, Args)]
pub struct InferArgs {
    /// Recordings: OpenSim motion files (.mot, .sto), DOF CSVs (`time_s,SFE,...`) or per-DOF summaries
    /// (`dof,rms_deg,peak_hz`). Several are fitted jointly with one drive.
    #[arg(required = true, value_name = "RECORDING")]
    recordings: Vec<PathBuf>,
    #[command(flatten)]
    model: ModelArg,
    /// The posture each recording was made in: one posture (name or number) for all, or one per recording
    /// (comma-separated). Default: each recording's mean joint angles (all seven DOF needed).
    #[arg(long, value_name = "NAME|N")]
    posture: Option<String>,
    /// The band fitted (Hz), START:STOP; default 4:12. With the default band its lower edge moves 1 Hz below a
    /// tremor peaking within 1 Hz of 4 Hz or below it (to 2 Hz at most), and with --sensor and an accelerometer
    /// the band ends 1.5 Hz below twice the measured peak, where an accelerometer records the tremor's second
    /// harmonic (fit.md says so); a band given is fitted as it is, with a warning where the harmonic stands out
    /// or the peak lies at its edge.
    #[arg(long, value_name = "START:STOP")]
    band: Option<String>,
    /// Frequency resolution of the Welch spectra (Hz).
    #[arg(long, value_name = "HZ", default_value_t = 0.25)]
    resolution: f64,
    /// The angle unit of DOF CSVs (motion files say theirs in their header). Angles implausible in the unit
    /// declared are refused: within ±π with every column moving at most 0.349 RMS as degrees, a column moving
    /// more than 0.349 rad (20°) RMS as radians (README, "recordings").
    #[arg(long, value_enum, default_value = "deg")]
    units: Units,
    /// Read every recording's angles in the unit declared (--units, or a motion file's inDegrees) without the
    /// check that refuses angles implausible in it; for angles truly in degrees that stay within 3.14° of
    /// zero (a small tremor at a neutral joint recorded alone, or angles with their mean removed). With
    /// --sensor: read the gyroscope and accelerometer as declared, without the check that refuses numbers
    /// contradicting their units (`tremorplan tremor --help`).
    #[arg(long)]
    trust_units: bool,
    /// The longest recording read (hours; default 168, 7 days). Recordings are streamed (memory does not grow
    /// with their length); the limit is checked before reading, from an OpenSim header's nRows or the file's
    /// size, and again on the time stamps.
    #[arg(long, value_name = "H")]
    max_hours: Option<f64>,
    /// Prior of the point estimate: none, ridge or sparse (never of the intervals).
    #[arg(long, default_value = "none")]
    prior: String,
    /// Confidence of each muscle's interval, in (0, 1).
    #[arg(long, default_value_t = 0.99)]
    confidence: f64,
    /// The recording is a wearable sensor's (TSDF, or an IMU CSV `time_s,gyro_x,…[,acc_x,…]`) on this segment:
    /// forearm (a wristwatch) or hand (a glove or ring). Needs --posture (the posture the patient held).
    #[arg(long, value_name = "SITE")]
    sensor: Option<String>,
    /// Where the sensor sits: its distance from the segment's proximal joint centre (m). Default: a watch
    /// 0.02 m proximal to the wrist joint, a hand sensor at the middle of the hand.
    #[arg(long, value_name = "M", requires = "sensor")]
    sensor_distance_m: Option<f64>,
    /// The sensor's offset from the segment's long axis: x,y,z (m) in the segment's link frame (forearm: x
    /// anterior in the anatomical position, y toward the elbow, z lateral; a watch on the dorsal wrist about
    /// -0.02,0,0). Default: on the axis.
    #[arg(long, value_name = "X,Y,Z", requires = "sensor", allow_hyphen_values = true)]
    sensor_offset_m: Option<String>,
    /// The sensor's axes in the segment's link frame as three signed axes for its x, y, z (e.g. +x,+y,+z), or
    /// `unknown`: then gravity (the mean accelerometer) fixes two of its angles and the fit profiles the third.
    #[arg(
        long,
        value_name = "AXES|unknown",
        default_value = "unknown",
        requires = "sensor",
        allow_hyphen_values = true
    )]
    mounting: String,
    /// The samples of a sensor recording fitted: `all`, or `tremor` (only the windows labelled tremor by
    /// `tremorplan tremor`'s default definitions).
    #[arg(long, value_name = "all|tremor", default_value = "all", requires = "sensor")]
    windows: String,
    /// The gyroscope unit of a sensor CSV whose header does not state it: deg/s or rad/s.
    #[arg(long, value_name = "UNIT", requires = "sensor")]
    gyro_units: Option<String>,
    /// The accelerometer unit of a sensor CSV whose header does not state it: g or m/s2.
    #[arg(long, value_name = "UNIT", requires = "sensor")]
    acc_units: Option<String>,
    /// Write drive.csv, fit.json, fit.md, plan.html, spectra.csv and spectra.svg into the folder DIR (built beside it,
    /// renamed into place when complete).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

/// `--units`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Units {
    /// Degrees.
    Deg,
    /// Radians.
    Rad,
}

/// The validated request.
struct InferConfig {
    model: Model,
    /// Per recording: the posture index chosen, or None for the mean angles.
    postures: Vec<Option<usize>>,
    settings: InferenceSettings,
    unit: AngleUnit,
    unit_check: UnitCheck,
    max_duration_s: f64,
}

/// Parses `--band START:STOP`.
fn parse_band(spec: &str) -> Result<Band> {
    let bad = |why: &str| {
        Error::usage(
            "--band",
            format!("{why}: expected START:STOP in Hz (e.g. 4:12), found `{spec}`"),
        )
    };
    let (a, b) = spec.split_once(':').ok_or_else(|| bad("no `:`"))?;
    let num = |t: &str| crate::table::parse_finite(t.trim()).ok_or_else(|| bad("not a number"));
    Band::new(num(a)?, num(b)?).map_err(|e| Error::usage("--band", e.to_string()))
}

impl InferConfig {
    fn parse(a: &InferArgs, console: &mut Console) -> Result<InferConfig> {
        let model = a.model.load()?;
        let n = a.recordings.len();
        super::args::check_count("RECORDING", n, 1, 64, "the fit needs a recording")?;
        let postures = match &a.posture {
            None => vec![None; n],
            Some(p) => {
                let idx = parse_postures(&model, p, console)?;
                match idx.len() {
                    1 => vec![Some(idx[0]); n],
                    k if k == n => idx.into_iter().map(Some).collect(),
                    k => {
                        return Err(Error::usage(
                            "--posture",
                            format!("give one posture for every recording, or one for each of the {n}; found {k}"),
                        ));
                    }
                }
            }
        };
        let band = match &a.band {
            Some(spec) => parse_band(spec)?,
            None => Band::TREMOR,
        };
        let mut settings = InferenceSettings::default().with_band(band);
        settings.spectral = settings.spectral.with_resolution(Resolution::Hz(a.resolution));
        settings.prior = Prior::parse(&a.prior).map_err(|e| Error::usage("--prior", e.to_string()))?;
        settings.confidence = a.confidence;
        settings.validate()?;
        let unit = match a.units {
            Units::Deg => AngleUnit::Degree,
            Units::Rad => AngleUnit::Radian,
        };
        Ok(InferConfig {
            model,
            postures,
            settings,
            unit,
            unit_check: UnitCheck::from_trust_units(a.trust_units),
            max_duration_s: match a.max_hours {
                None => DEFAULT_MAX_DURATION_S,
                Some(h) if h.is_finite() && h > 0.0 => h * 3600.0,
                Some(h) => {
                    return Err(Error::usage(
                        "--max-hours",
                        format!("{h}; expected a positive number of hours"),
                    ));
                }
            },
        })
    }
}

/// True if a CSV file's first non-comment line is the summary header (only the first lines are read).
fn is_summary(path: &Path) -> Result<bool> {
    use std::io::BufRead;
    if !path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
        return Ok(false);
    }
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut line = String::new();
    let mut input = std::io::BufReader::new(f);
    loop {
        line.clear();
        if input.read_line(&mut line).map_err(|e| Error::io(path, e))? == 0 {
            return Ok(false);
        }
        let l = line.trim_start_matches('\u{feff}').trim();
        if !l.is_empty() && !l.starts_with('#') {
            return Ok(l.split(',').map(str::trim).eq(SUMMARY_HEADER));
        }
    }
}

/// One recording read with its warnings, or the message that it shows no tremor.
type Observed = std::result::Result<(Recorded, Vec<String>), String>;

/// One recording's observation or spectrum (and the warning that its mean posture is far from the one given),
/// or the message that it shows no tremor.
fn observe(c: &InferConfig, path: &Path, posture: Option<usize>, progress: &dyn Progress) -> Result<Observed> {
    if is_summary(path)? {
        let summary = read_summary(path)?;
        let Some(i) = posture else {
            return Err(Error::usage(
                "--posture",
                format!(
                    "{}: a summary has no joint angles; give the posture it was recorded in",
                    path.display()
                ),
            ));
        };
        return match Observation::from_summary(&summary, c.model.postures[i].clone()) {
            Ok(o) => Ok(Ok((Recorded::Summary(o), Vec::new()))),
            Err(Error::Invalid { message, .. }) if message.contains("no tremor") => {
                Ok(Err(format!("{}: {message}", path.display())))
            }
            Err(e) => Err(e),
        };
    }
    // Streamed: memory bounded by the Welch segment and the channels, whatever the recording's length.
    let stream = StreamSettings {
        max_duration_s: c.max_duration_s,
        ..StreamSettings::new(c.unit, c.unit_check)
    };
    let analysis = analyze_file(path, &stream, &c.settings.spectral, progress)?;
    let spectrum = match analysis.outcome {
        TremorOutcome::Tremor(s) => s,
        TremorOutcome::NoTremor(none) => return Ok(Err(none.to_string())),
    };
    let choice = match posture {
        Some(i) => PostureChoice::Tabulated(i),
        None => PostureChoice::MeanAngles,
    };
    let source = path.display().to_string();
    let operating = operating_posture_at(&c.model, &source, &analysis.mean_rad, &choice)?;
    let warnings = match posture {
        Some(i) => {
            let given = &c.model.postures[i];
            let far = posture_mismatches_at(&analysis.mean_rad, given, POSTURE_TOLERANCE_RAD);
            posture_far(&source, &given.label(), &far).into_iter().collect()
        }
        None => Vec::new(),
    };
    Ok(Ok((Recorded::Spectrum(spectrum, operating), warnings)))
}

pub fn run(args: InferArgs, console: &mut Console) -> Result<Outcome> {
    let mut c = InferConfig::parse(&args, console)?;
    // Refused before any work if the folder holds something else.
    let mut folder = OutputDir::create(&args.out, "infer")?;
    let mut warnings = Vec::new();
    let mut sensor_report = None;
    let mut sensor_inference = None;
    if let Some(site) = &args.sensor {
        let request = crate::inference::sensor_run::SensorRequest {
            site,
            distance_m: args.sensor_distance_m,
            offset_m: args.sensor_offset_m.as_deref(),
            mounting: &args.mounting,
            windows: &args.windows,
            gyro_units: args.gyro_units.as_deref(),
            acc_units: args.acc_units.as_deref(),
            trust_units: args.trust_units,
            resolution_hz: args.resolution,
            band_auto: args.band.is_none(),
        };
        let run = crate::inference::sensor_run::infer_sensor_recording(
            &c.model,
            &args.recordings,
            &request,
            c.postures[0],
            &c.settings,
            &mut |n| console.note(n),
        )?;
        let (inference, report) = (run.inference, run.report);
        // the band fitted (cut below the accelerometer's second harmonic when the default was)
        c.settings = run.settings;
        warnings.extend(run.warnings);
        sensor_inference = Some(inference);
        sensor_report = Some(report);
    }
    let mut recorded = Vec::new();
    for (path, posture) in args
        .recordings
        .iter()
        .zip(&c.postures)
        .filter(|_| args.sensor.is_none())
    {
        let bar = console.progress();
        match observe(&c, path, *posture, &bar)? {
            Ok((r, w)) => {
                recorded.push(r);
                warnings.extend(w);
            }
            Err(no_tremor) => {
                console.note(&format!("{no_tremor}; no drive inferred, nothing written"));
                return Ok(Outcome::CheckFailed);
            }
        }
    }
    // With the default band, its lower edge moves below a slow tremor's peak (one band for every recording).
    let first_band = c.settings.spectral.band;
    let in_band = observations_in_band(recorded, &c.settings.spectral, args.band.is_none())?;
    c.settings.spectral = in_band.settings;
    warnings.extend(in_band.warnings);
    let (observations, lowered) = (in_band.observations, in_band.lowered);
    let inference = match sensor_inference {
        Some(i) => i,
        None => infer(&c.model, &observations, &c.settings)?,
    };
    let joint_cut = lowered.map(|(low, peak_hz)| BandCut::lower_edge(first_band, low, peak_hz, inference.reduced_chi2));
    if let Some(cut) = &joint_cut {
        console.note(&cut.describe());
    }
    warnings.extend(implausible_drive(&inference));
    for w in &warnings {
        console.note(&format!("WARNING: {w}"));
    }
    let names: Vec<String> = args.recordings.iter().map(|p| p.display().to_string()).collect();
    let mut recordings = Vec::new();
    for p in &args.recordings {
        // A TSDF recording is named by its metadata (or its folder); its digest is the metadata's.
        let file = if p.is_dir() {
            crate::recording::tsdf::metadata_path(p)?
        } else {
            p.clone()
        };
        recordings.push((p.display().to_string(), crate::provenance::sha256_file(&file)?));
    }
    let mut command = format!("tremorplan infer {}", names.join(" "));
    if let Some(site) = &args.sensor {
        command.push_str(&format!(
            " --sensor {site} --mounting {} --windows {}",
            args.mounting, args.windows
        ));
    }
    let context = InferenceContext {
        command: &command,
        recordings,
        settings: &c.settings,
        warnings,
        sensor: sensor_report.as_ref(),
        band_cut: sensor_report
            .as_ref()
            .and_then(|r| r.band_cut.as_ref())
            .or(joint_cut.as_ref()),
    };
    folder.write("drive.csv", drive_file::drive_csv(&inference).as_bytes())?;
    let mut provenance = crate::provenance::Provenance::new(&command);
    provenance.notes.push(format!(
        "model: {} (content sha256 {})",
        c.model.source.label(),
        c.model.content_hash
    ));
    *provenance.file("drive.csv") = drive_file::drive_provenance(&names);
    provenance.file("fit.json").about.push(
        "the whole inference: settings, every recording's fit, every muscle's interval, identifiability groups".into(),
    );
    provenance.file("fit.md").about.push("the inference for reading".into());
    provenance
        .file("spectra.csv")
        .about
        .push("per recording, DOF and frequency bin: the measured and the fitted power spectral density".into());
    write_inference(&mut folder, &c.model, &inference, &context)?;
    crate::report::inference_html::write_inference_html(&mut folder, &c.model, &inference, &context)?;
    provenance
        .file("plan.html")
        .about
        .push("the inference as one self-contained page for a clinician (opens in any browser)".into());
    folder.write(crate::provenance::SIDECAR, provenance.to_json().as_bytes())?;
    let dir = folder.target().display().to_string();
    folder.commit()?;
    let top = inference
        .largest_contributing_unit()
        .map(|set| {
            let names: Vec<&str> = set.iter().map(|&j| inference.muscles[j].muscle.as_str()).collect();
            match names.as_slice() {
                [one] => format!("; largest contributor {one}"),
                many => format!("; largest contributor {} (not separable)", many.join("/")),
            }
        })
        .unwrap_or_default();
    console.note(&format!(
        "wrote drive.csv, fit.json, fit.md, plan.html, spectra.csv, spectra.svg to {dir} (reduced χ² {:.2}{top})",
        inference.reduced_chi2
    ));
    Ok(Outcome::Ok)
}
