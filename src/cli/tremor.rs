//! `tremorplan tremor RECORDING --out DIR`: tremor over time from a wearable sensor's gyroscope.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use super::{Console, Outcome};
use crate::error::{Error, Result};
use crate::output::OutputDir;
use crate::progress::Progress;
use crate::recording::resample::{QualityPolicy, ResampleMethod};
use crate::report::tremor::write_tremor;
use crate::tremor::{Definitions, TremorSettings, analyze};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum DefinitionsArg {
    /// SI units, 2 s Welch segments, tremor band 3–12 Hz, spectral tremor label (README, "tremor").
    Tremorplan,
    /// ParaDigMa 1.1.2's features exactly (deg/s, 3 s segments, 3–7 Hz); its classifier replaced.
    Paradigma,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum QualityArg {
    /// Drop samples marked bad; a bad run ends a segment.
    Split,
    /// Keep them (ParaDigMa's behaviour); windows count them.
    Ignore,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum MethodArg {
    /// Not-a-knot cubic spline (scipy interp1d kind="cubic").
    Cubic,
    /// Linear interpolation.
    Linear,
}

/// `tremor RECORDING --out DIR`.
#[derive(Debug, Args)]
pub struct TremorArgs {
    /// A TSDF recording (its metadata `*meta.json`, or the folder holding it) or an IMU CSV
    /// (`time_s,gyro_x,gyro_y,gyro_z[,acc_x,acc_y,acc_z][,quality]`).
    #[arg(value_name = "RECORDING")]
    recording: PathBuf,
    /// The feature definitions.
    #[arg(long, value_enum, default_value = "tremorplan")]
    definitions: DefinitionsArg,
    /// Window length (s); default the definitions' (4 s).
    #[arg(long, value_name = "S")]
    window_s: Option<f64>,
    /// Window step (s); default the definitions' (4 s).
    #[arg(long, value_name = "S")]
    step_s: Option<f64>,
    /// The grid's sampling rate (Hz); default 1 / median step, rounded to whole Hz.
    #[arg(long, value_name = "HZ")]
    rate_hz: Option<f64>,
    /// Largest |step − 1/rate| kept inside a segment, as a fraction of a step (default: tremorplan 0.5,
    /// paradigma 3); a longer step splits the recording.
    #[arg(long, value_name = "FRACTION")]
    jitter_tolerance: Option<f64>,
    /// Samples the quality channel marks bad (default: tremorplan split, paradigma ignore).
    #[arg(long, value_enum)]
    quality: Option<QualityArg>,
    /// Resampling method (default cubic).
    #[arg(long, value_enum)]
    resample: Option<MethodArg>,
    /// The gyroscope unit of a CSV whose header does not state it: deg/s or rad/s.
    #[arg(long, value_name = "UNIT")]
    gyro_units: Option<String>,
    /// The accelerometer unit of a CSV whose header does not state it: g or m/s2.
    #[arg(long, value_name = "UNIT")]
    acc_units: Option<String>,
    /// Read the gyroscope and accelerometer in the units declared without the check that refuses numbers
    /// contradicting them (a mean |acceleration| far from gravity's, a gyroscope turning the sensor 57 times
    /// more or less than the accelerometer's gravity shows, an angular velocity beyond 4000 deg/s).
    #[arg(long)]
    trust_units: bool,
    /// Write windows.csv, summary.json, summary.md, tremor.svg and provenance.json into the folder DIR.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

/// Runs `tremor`.
pub fn run(args: TremorArgs, console: &mut Console) -> Result<Outcome> {
    let mut d = match args.definitions {
        DefinitionsArg::Tremorplan => Definitions::tremorplan(),
        DefinitionsArg::Paradigma => Definitions::paradigma(),
    };
    if let Some(w) = args.window_s {
        d.window_s = w;
    }
    if let Some(s) = args.step_s {
        d.step_s = s;
    }
    if let Some(j) = args.jitter_tolerance {
        d.jitter_tolerance = j;
    }
    if let Some(m) = args.resample {
        d.resample = match m {
            MethodArg::Cubic => ResampleMethod::Cubic,
            MethodArg::Linear => ResampleMethod::Linear,
        };
    }
    for (name, v) in [("--window-s", d.window_s), ("--step-s", d.step_s)] {
        if !(v.is_finite() && v > 0.0 && v <= 3600.0) {
            return Err(Error::usage(name, format!("a duration in (0, 3600] s, found {v}")));
        }
    }
    let mut settings = TremorSettings::new(d);
    settings.resample.rate_hz = args.rate_hz;
    if let Some(q) = args.quality {
        settings.resample.quality = match q {
            QualityArg::Split => QualityPolicy::Split,
            QualityArg::Ignore => QualityPolicy::Ignore,
        };
    }
    let units = crate::recording::imu::CsvUnits::parse(args.gyro_units.as_deref(), args.acc_units.as_deref())?;
    // Refuse an output folder that cannot be replaced before reading days of data.
    let mut out = OutputDir::create(&args.out, "tremor")?;
    let check = crate::recording::units::UnitCheck::from_trust_units(args.trust_units);
    let mut source = crate::recording::tsdf::open_imu(&args.recording, units, check)?;
    let bar = console.progress();
    bar.begin(
        &format!("reading {}", args.recording.display()),
        source.info().rows.unwrap_or(0),
    );
    let mut last = 0;
    let result = analyze(source.as_mut(), &settings, &mut |rows| {
        bar.advance(rows - last);
        last = rows;
    });
    bar.finish();
    let result = result?;
    let recording = args.recording.display().to_string();
    let command = format!(
        "tremorplan tremor {recording} --definitions {}",
        match args.definitions {
            DefinitionsArg::Tremorplan => "tremorplan",
            DefinitionsArg::Paradigma => "paradigma",
        }
    );
    write_tremor(&mut out, &result, &recording, &command)?;
    let a = &result.aggregates;
    let described = out.commit_and_describe()?;
    console.line(&format!(
        "{recording}: {} windows, {} at rest, {} tremor ({} % of rest windows){}",
        a.windows,
        a.rest_windows,
        a.tremor_windows,
        a.tremor_time_pct
            .map(|p| format!("{p:.1}"))
            .unwrap_or_else(|| "—".into()),
        a.dominant_hz
            .map(|f| format!("; dominant {f:.2} Hz"))
            .unwrap_or_default()
    ))?;
    console.print(&described)?;
    Ok(Outcome::Ok)
}
