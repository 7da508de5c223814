//! `tremorplan simulate`: a plainly synthetic patient recording, integrated in the time domain.

use std::path::PathBuf;

use clap::Args;

use super::args::{ModelArg, parse_postures};
use super::{Console, Outcome};
use crate::dof::{Dof, MUSCLE_NAMES, N_DOF, muscle_index};
use crate::error::{Error, Result};
use crate::inference::simulate::{SimulationSettings, SyntheticPatient, simulate};
use crate::recording::AngleUnit;
use crate::recording::write::{dof_csv, opensim_motion};

/// `simulate --muscles FCU=0.1,... --posture N -o FILE`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    model: ModelArg,
    /// The driven muscles and their peak drive amplitudes (MVC), `NAME=AMPLITUDE,...`.
    #[arg(long, value_name = "NAME=MVC,...")]
    muscles: String,
    /// The posture held (name or number); its moment arms come from the model's surface, as the mean posture
    /// of a recording gets them.
    #[arg(long, value_name = "NAME|N")]
    posture: String,
    /// Centre of the drive's spectrum (Hz).
    #[arg(long, default_value_t = 6.0)]
    peak_hz: f64,
    /// Standard deviation of the drive's spectrum (Hz).
    #[arg(long, default_value_t = 0.3)]
    width_hz: f64,
    /// Sensor signal-to-noise ratio of every channel (dB).
    #[arg(long, default_value_t = 20.0)]
    snr_db: f64,
    /// Seed of the drive and noise realizations.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Recorded span (s).
    #[arg(long, default_value_t = 60.0)]
    duration_s: f64,
    /// Sampling rate (Hz).
    #[arg(long, default_value_t = 100.0)]
    rate_hz: f64,
    /// Recorded DOF: `all` or names (`FPS,WFE,WRUD`); a .mot file needs all.
    #[arg(long, default_value = "all")]
    dofs: String,
    /// Record a wearable sensor on this segment instead of joint angles: forearm (a wristwatch) or hand (a glove
    /// or ring). The file is then an IMU CSV (`time_s,gyro_x_rad_s,…,acc_x_m_s2,…`), as `infer --sensor` and
    /// `tremor` read it.
    #[arg(long, value_name = "SITE")]
    sensor: Option<String>,
    /// The sensor's distance from the segment's proximal joint centre (m); default as `infer --sensor`.
    #[arg(long, value_name = "M", requires = "sensor")]
    sensor_distance_m: Option<f64>,
    /// The sensor's offset from the segment's long axis, x,y,z (m) in its link frame; default as `infer
    /// --sensor` (on the axis).
    #[arg(long, value_name = "X,Y,Z", requires = "sensor", allow_hyphen_values = true)]
    sensor_offset_m: Option<String>,
    /// The sensor's axes in the segment's link frame: three signed axes for its x, y, z.
    #[arg(
        long,
        value_name = "AXES",
        default_value = "+x,+y,+z",
        requires = "sensor",
        allow_hyphen_values = true
    )]
    mounting: String,
    /// A gyroscope only (no accelerometer columns).
    #[arg(long, requires = "sensor")]
    gyro_only: bool,
    /// The sensor's time stamps: `none` (uniform) or `watch` (steps distributed as the Verily watch file's:
    /// 10.00 or 10.04 ms mostly, at 100 Hz).
    #[arg(long, value_name = "none|watch", default_value = "none", requires = "sensor")]
    jitter: String,
    /// The file: `.mot` (OpenSim inverse-kinematics layout, degrees, MoBL-ARMS names) or `.csv`
    /// (`time_s,SFE,...` in degrees; with --sensor an IMU CSV).
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    output: PathBuf,
}

fn parse_muscles(spec: &str) -> Result<Vec<(usize, f64)>> {
    let mut out: Vec<(usize, f64)> = Vec::new();
    for piece in spec.split(',') {
        let (name, a) = piece.split_once('=').ok_or_else(|| {
            Error::usage(
                "--muscles",
                format!("expected NAME=MVC (e.g. FCU=0.1), found `{piece}`"),
            )
        })?;
        let j = muscle_index(name.trim(), None)?;
        let a = crate::table::parse_finite(a.trim())
            .filter(|a| *a > 0.0 && *a <= 1.0)
            .ok_or_else(|| Error::usage("--muscles", format!("{name}: an amplitude in (0, 1] MVC, found `{a}`")))?;
        if out.iter().any(|(k, _)| *k == j) {
            return Err(Error::usage(
                "--muscles",
                format!("{} is listed twice", MUSCLE_NAMES[j]),
            ));
        }
        out.push((j, a));
    }
    out.sort_by_key(|(j, _)| *j);
    Ok(out)
}

fn check(what: &str, v: f64, lo: f64, hi: f64) -> Result<()> {
    if !(v.is_finite() && v > lo && v <= hi) {
        return Err(Error::usage(what, format!("must lie in ({lo}, {hi}], found {v}")));
    }
    Ok(())
}

pub fn run(args: SimulateArgs, console: &mut Console) -> Result<Outcome> {
    let model = args.model.load()?;
    let active = parse_muscles(&args.muscles)?;
    let idx = match parse_postures(&model, &args.posture, console)?.as_slice() {
        [one] => *one,
        _ => return Err(Error::usage("--posture", "a recording is made in one posture")),
    };
    check("--peak-hz", args.peak_hz, 0.0, 20.0)?;
    check("--width-hz", args.width_hz, 0.0, 5.0)?;
    check("--snr-db", args.snr_db, -20.0, 80.0)?;
    check("--duration-s", args.duration_s, 1.0, 600.0)?;
    check("--rate-hz", args.rate_hz, 10.0, 2000.0)?;
    let dofs: Vec<Dof> = if args.dofs.trim().eq_ignore_ascii_case("all") {
        (0..N_DOF).map(Dof::from_index).collect()
    } else {
        args.dofs
            .split(',')
            .map(|d| Dof::parse(d.trim(), None))
            .collect::<Result<_>>()?
    };
    let tab = &model.postures[idx];
    let posture = model.posture_at(&tab.label(), tab.angles_rad)?;
    let patient = SyntheticPatient::new(active, args.peak_hz, args.width_hz, args.snr_db, args.seed);
    let settings = SimulationSettings {
        duration_s: args.duration_s,
        rate_hz: args.rate_hz,
        ..SimulationSettings::study().with_dofs(&dofs)
    };
    if let Some(site) = &args.sensor {
        return write_sensor(&args, site, &model, &posture, &patient, &settings, console);
    }
    let recording = simulate(&model, &posture, &patient, &settings, 0)?;
    let note = format!(
        "SYNTHETIC patient recording (not a measurement), written by tremorplan simulate: drive {}, posture {}, \
         peak {} Hz, width {} Hz, SNR {} dB, seed {}",
        patient
            .active
            .iter()
            .map(|(j, a)| format!("{} {a} MVC", MUSCLE_NAMES[*j]))
            .collect::<Vec<_>>()
            .join(", "),
        posture.label(),
        args.peak_hz,
        args.width_hz,
        args.snr_db,
        args.seed
    );
    let ext = args
        .output
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let text = match ext.as_str() {
        "mot" => opensim_motion(&recording, Some(&note))?,
        "csv" => dof_csv(&recording, AngleUnit::Degree)?,
        _ => {
            return Err(Error::usage(
                "--output",
                format!(
                    "expected a file ending in .mot or .csv, found `{}`",
                    args.output.display()
                ),
            ));
        }
    };
    let mut written = args.output.display().to_string();
    if ext == "csv" {
        // A CSV starts with its header: what the recording is goes beside it. Written first, so that a
        // recording on disk always has its sidecar (the .mot format carries the note in its own header).
        let name = args
            .output
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        let mut provenance =
            crate::provenance::Provenance::new(format!("tremorplan simulate -o {}", args.output.display()));
        provenance.notes.push(format!(
            "model: {} (content sha256 {})",
            model.source.label(),
            model.content_hash
        ));
        provenance.file(&name).about = vec![
            note.clone(),
            "time_s: time (s); every other column: a DH joint angle (deg), named by its DOF".into(),
        ];
        let sidecar = crate::provenance::sidecar_path(&args.output);
        crate::output::write_file(&sidecar, provenance.to_json().as_bytes())?;
        written = format!("{written} (and {})", sidecar.display());
    }
    crate::output::write_file(&args.output, text.as_bytes())?;
    console.note(&format!("wrote {written}: {note}"));
    Ok(Outcome::Ok)
}

/// `simulate --sensor SITE`: an IMU CSV and its provenance sidecar.
fn write_sensor(
    args: &SimulateArgs,
    site: &str,
    model: &crate::Model,
    posture: &crate::model::Posture,
    patient: &SyntheticPatient,
    settings: &SimulationSettings,
    console: &mut Console,
) -> Result<Outcome> {
    use crate::inference::sensor::{SensorModel, parse_mounting};
    use crate::inference::sensor_run::SensorPlacement;
    use crate::inference::sensor_simulate::{Jitter, imu_csv, simulate_imu};
    let SensorPlacement {
        site,
        distance_m,
        offset_m,
    } = SensorPlacement::from_options(model, site, args.sensor_distance_m, args.sensor_offset_m.as_deref())?;
    let mounting = parse_mounting(&args.mounting)?;
    let jitter = match args.jitter.trim() {
        "none" => Jitter::None,
        "watch" => Jitter::LikeVerilyWatch,
        other => {
            return Err(Error::usage(
                "--jitter",
                format!("unknown time-stamp jitter `{other}`; valid: none, watch"),
            ));
        }
    };
    if !args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
        return Err(Error::usage(
            "--output",
            format!(
                "a sensor recording is an IMU CSV: expected a file ending in .csv, found `{}`",
                args.output.display()
            ),
        ));
    }
    let sensor = SensorModel::new(site, distance_m, mounting, !args.gyro_only).with_offset(offset_m);
    let chunk = simulate_imu(model, posture, patient, &sensor, settings, jitter, 0)?;
    let note = format!(
        "SYNTHETIC sensor recording (not a measurement), written by tremorplan simulate: a {} sensor on the {} at \
         {distance_m:.3} m from its proximal joint centre, offset ({}, {}, {}) m from its axis, mounting {}, time stamps {}; drive {}, posture {}, peak {} Hz, \
         width {} Hz, SNR {} dB, seed {}",
        if args.gyro_only {
            "gyroscope"
        } else {
            "gyroscope + accelerometer"
        },
        site.name(),
        offset_m.x,
        offset_m.y,
        offset_m.z,
        args.mounting,
        args.jitter,
        patient
            .active
            .iter()
            .map(|(j, a)| format!("{} {a} MVC", MUSCLE_NAMES[*j]))
            .collect::<Vec<_>>()
            .join(", "),
        posture.label(),
        patient.peak_hz,
        patient.width_hz,
        patient.snr_db,
        patient.seed
    );
    let name = args
        .output
        .file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    let mut provenance = crate::provenance::Provenance::new(format!(
        "tremorplan simulate --sensor {} -o {}",
        site.name(),
        args.output.display()
    ));
    provenance.notes.push(format!(
        "model: {} (content sha256 {})",
        model.source.label(),
        model.content_hash
    ));
    provenance.file(&name).about = vec![
        note.clone(),
        "time_s: time (s); gyro_*_rad_s: angular velocity about the sensor's axes (rad/s); acc_*_m_s2: specific \
         force along them, gravity included (m/s²)"
            .into(),
    ];
    let sidecar = crate::provenance::sidecar_path(&args.output);
    crate::output::write_file(&sidecar, provenance.to_json().as_bytes())?;
    crate::output::write_file(&args.output, imu_csv(&chunk).as_bytes())?;
    console.note(&format!(
        "wrote {} (and {}): {note}",
        args.output.display(),
        sidecar.display()
    ));
    Ok(Outcome::Ok)
}
