//! Readers of recordings: OpenSim motion files (`.mot`, `.sto`), DOF CSV files, and per-DOF summaries.
//!
//! Every error names the file, the line and the column where it applies and what was expected. What all
//! readers check: every cell of the data is a number; time stamps and kept channels are finite, and angles
//! within ±[`MAX_ANGLE_RAD`] (one turn: beyond it the unit is wrong); time stamps
//! increase uniformly (each step within [`TIME_STEP_TOLERANCE`] of the median step; the first row that breaks
//! it is named); there are at least [`MIN_SAMPLES`] rows; no column appears twice; at least one channel.
//!
//! Then, unless the caller trusts the declared unit ([`UnitCheck::Trust`], `--trust-units`), the angles must
//! be plausible in it (the rule of [`super::units`]): a file declared in degrees whose every angle is within
//! ±π and whose every channel moves at most 0.349 RMS about its mean is refused as radians (read as degrees,
//! every joint would stay within 3.14° of zero: the physiological floor), and a file declared in radians with
//! a channel moving more than 0.349 rad (20°) RMS is refused as degrees. The message names the file, the
//! line and column of the largest angle (or the channel's label), the rule, and the fix (`--units rad`, or
//! the header `inDegrees=no`; conversely `--units deg`, `inDegrees=yes`).

use std::path::Path;

use super::units::{Implausible, MAX_TREMOR_RMS_RAD, Spread, UnitCheck, check_spreads};
use super::{
    AngleUnit, COORDINATE_NAMES, Channel, Coordinate, DofSummary, MAX_ANGLE_RAD, MAX_FILE_BYTES, MIN_SAMPLES, Quantity,
    Recording, TIME_STEP_TOLERANCE, TremorSummary, Unit, dof_names, short,
};
use crate::dof::{DOF_NAMES, Dof};
use crate::error::{Error, Location, Result};
use crate::table::{Cell, Table};

/// The name of the time column of DOF CSV files.
pub const TIME_COLUMN: &str = "time_s";

/// The header of a summary CSV file.
pub const SUMMARY_HEADER: [&str; 3] = ["dof", "rms_deg", "peak_hz"];

/// Reads a recording, choosing the reader by the file's extension: `.mot` and `.sto` are OpenSim motion
/// files ([`parse_motion`]; the header says the unit), `.csv` a DOF CSV ([`parse_dof_csv`]) whose angles are
/// in `csv_unit`.
///
/// ```
/// let path = std::env::temp_dir().join("tremorplan-doc-read-recording.txt");
/// std::fs::write(&path, "time_s,WFE\n").unwrap();
/// let e = tremorplan::recording::read::read_recording(&path, tremorplan::recording::AngleUnit::Radian);
/// assert!(e.unwrap_err().to_string().contains("expected a file ending in .mot, .sto or .csv"));
/// ```
pub fn read_recording(path: &Path, csv_unit: AngleUnit) -> Result<Recording> {
    read_recording_with(path, csv_unit, UnitCheck::Plausibility)
}

/// [`read_recording`], with the plausibility check of the declared unit chosen ([`UnitCheck::Trust`] reads
/// the angles as declared: `--trust-units`).
///
/// ```
/// use tremorplan::recording::{read::read_recording_with, units::UnitCheck, AngleUnit};
/// // A wrist held at 0.3 rad, written in radians, read as degrees.
/// let path = std::env::temp_dir().join("tremorplan-doc-read-recording-with.csv");
/// let mut csv = String::from("time_s,WFE\n");
/// for n in 0..100 {
///     csv.push_str(&format!("{},{}\n", n as f64 / 100.0, 0.3 + 0.01 * (n as f64).sin()));
/// }
/// std::fs::write(&path, csv).unwrap();
/// let e = read_recording_with(&path, AngleUnit::Degree, UnitCheck::Plausibility).unwrap_err().to_string();
/// assert!(e.contains("look like radians") && e.contains("--units rad"), "{e}");
/// assert!(read_recording_with(&path, AngleUnit::Degree, UnitCheck::Trust).is_ok());
/// assert!(read_recording_with(&path, AngleUnit::Radian, UnitCheck::Plausibility).is_ok());
/// ```
pub fn read_recording_with(path: &Path, csv_unit: AngleUnit, check: UnitCheck) -> Result<Recording> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "mot" | "sto" => parse_motion_with(&read_text(path)?, &path.display().to_string(), check),
        "csv" => parse_dof_csv_with(&read_text(path)?, &path.display().to_string(), csv_unit, check),
        _ => Err(Error::Parse {
            location: Location::file(path.display().to_string()),
            expected: "a file ending in .mot, .sto or .csv (an OpenSim motion file or a DOF CSV)".into(),
            found: if ext.is_empty() {
                "no extension".into()
            } else {
                format!("`.{ext}`")
            },
        }),
    }
}

/// Reads an OpenSim motion file (see [`parse_motion`]).
pub fn read_motion(path: &Path) -> Result<Recording> {
    let text = read_text(path)?;
    parse_motion(&text, &path.display().to_string())
}

/// Reads a DOF CSV file (see [`parse_dof_csv`]).
pub fn read_dof_csv(path: &Path, unit: AngleUnit) -> Result<Recording> {
    let text = read_text(path)?;
    parse_dof_csv(&text, &path.display().to_string(), unit)
}

/// Reads a summary CSV file (see [`parse_summary`]).
pub fn read_summary(path: &Path) -> Result<TremorSummary> {
    let text = read_text(path)?;
    parse_summary(&text, &path.display().to_string())
}

/// A file's text, refused before reading if larger than [`MAX_FILE_BYTES`], and located if not UTF-8.
fn read_text(path: &Path) -> Result<String> {
    let size = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
    if size > MAX_FILE_BYTES {
        return Err(Error::TooLarge {
            what: format!("recording {}", path.display()),
            size: format!("{size} bytes"),
            limit: format!("{MAX_FILE_BYTES} bytes"),
            estimate: None,
        });
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        let valid = e.utf8_error().valid_up_to();
        // The prefix up to `valid` is UTF-8 by definition.
        let prefix = std::str::from_utf8(&e.as_bytes()[..valid]).unwrap_or("");
        let (line, column) = crate::table::line_column(prefix, prefix.len());
        Error::Parse {
            location: Location::at(path.display().to_string(), line, column),
            expected: "UTF-8 text".into(),
            found: format!("the byte 0x{:02x}", e.as_bytes()[valid]),
        }
    })
}

/// Why a cell is not a sample.
pub(super) enum BadSample {
    NotANumber,
    NotFinite,
}

pub(super) fn parse_sample(text: &str) -> std::result::Result<f64, BadSample> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(BadSample::NotFinite),
        Err(_) => Err(BadSample::NotANumber),
    }
}

pub(super) fn sample_error(bad: BadSample, location: Location, text: &str, column: &str) -> Error {
    Error::Parse {
        location,
        expected: match bad {
            BadSample::NotANumber => format!("a number in column `{column}`"),
            BadSample::NotFinite => format!(
                "a finite sample in column `{column}` (a gap marked NaN or inf must be filled or cut before analysis)"
            ),
        },
        found: format!("`{text}`"),
    }
}

/// Checks time stamps and returns the sampling rate (Hz). `locate(k)` is where row `k`'s time stamp is;
/// `end` is where a missing row would be.
pub(crate) fn check_time(time_s: &[f64], locate: impl Fn(usize) -> Location, end: &Location) -> Result<f64> {
    let n = time_s.len();
    if n < MIN_SAMPLES {
        return Err(Error::Invalid {
            location: end.clone(),
            message: format!("expected at least {MIN_SAMPLES} samples (rows of data), found {n}"),
        });
    }
    if let Some(k) = (0..n).find(|&k| !time_s[k].is_finite()) {
        return Err(Error::Invalid {
            location: locate(k),
            message: format!("time stamp {} is not finite; expected a time in s", time_s[k]),
        });
    }
    for k in 1..n {
        if time_s[k] <= time_s[k - 1] {
            return Err(Error::Invalid {
                location: locate(k),
                message: format!(
                    "time {} s is not after the previous row's {} s; time stamps must increase",
                    short(time_s[k]),
                    short(time_s[k - 1])
                ),
            });
        }
    }
    let mut steps: Vec<f64> = time_s.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    let median = if steps.len() % 2 == 1 {
        steps[steps.len() / 2]
    } else {
        0.5 * (steps[steps.len() / 2 - 1] + steps[steps.len() / 2])
    };
    for k in 1..n {
        let step = time_s[k] - time_s[k - 1];
        if (step - median).abs() > TIME_STEP_TOLERANCE * median {
            return Err(Error::Invalid {
                location: locate(k),
                message: format!(
                    "irregular sampling: the step from the previous row ({} s to {} s) is {} s, the median step is \
                     {} s; expected every step within {} % of the median (resample to a uniform rate first)",
                    short(time_s[k - 1]),
                    short(time_s[k]),
                    short(step),
                    short(median),
                    TIME_STEP_TOLERANCE * 100.0
                ),
            });
        }
    }
    let rate = (n - 1) as f64 / (time_s[n - 1] - time_s[0]);
    if !(rate.is_finite() && rate > 0.0) {
        return Err(Error::Invalid {
            location: locate(n - 1),
            message: format!("the time stamps give no finite sampling rate ({rate} Hz)"),
        });
    }
    Ok(rate)
}

/// The whitespace-separated tokens of a line, with their byte offsets.
pub(super) fn tokens(line: &str) -> impl Iterator<Item = (usize, &str)> {
    line.split(['\t', ' '])
        .scan(0usize, |offset, piece| {
            let start = *offset;
            *offset += piece.len() + 1;
            Some((start, piece))
        })
        .filter(|(_, piece)| !piece.is_empty())
}

/// 1-based character column of byte offset `byte` in `line`.
pub(super) fn char_column(line: &str, byte: usize) -> usize {
    line[..byte.min(line.len())].chars().count() + 1
}

/// Parses an OpenSim motion or storage file (`.mot`, `.sto`).
///
/// Format: a header of free text lines and `key=value` lines up to a line `endheader`; the keys read are
/// `inDegrees` (`yes` or `no`; required, since it decides the unit), `nRows` and `nColumns` (checked against
/// the data when given; `nColumns` counts the time column); others (`version`, `OpenSimVersion`, `DataType`,
/// ...) are ignored. Then a row of column labels starting with `time` and numeric rows, separated by tabs or
/// spaces. Columns named after the seven MoBL-ARMS coordinates ([`Coordinate::from_label`]: `flexion` or an
/// OpenSim 4 state path `/jointset/.../flexion/value`) become channels in radians; every other column is
/// listed in [`Recording::ignored_columns`] and needs only to hold numbers (it may hold NaN, as OpenSim
/// writes for missing markers).
///
/// ```
/// use tremorplan::recording::{read::parse_motion, Coordinate, Quantity};
/// let mut mot = String::from("Coordinates\nversion=1\nnRows=16\nnColumns=3\ninDegrees=yes\nendheader\n");
/// mot.push_str("time\tflexion\tthorax_tilt\n");
/// for n in 0..16 {
///     mot.push_str(&format!("{:.2}\t{}\t0\n", n as f64 * 0.01, n as f64));
/// }
/// let r = parse_motion(&mot, "trial.mot")?;
/// assert_eq!(r.ignored_columns(), ["thorax_tilt"]);
/// let flexion = r.channel(Quantity::Coordinate(Coordinate::Flexion)).unwrap();
/// assert!((flexion.samples[15] - 15f64.to_radians()).abs() < 1e-15);
/// # Ok::<(), tremorplan::Error>(())
/// ```
pub fn parse_motion(text: &str, file: &str) -> Result<Recording> {
    parse_motion_with(text, file, UnitCheck::Plausibility)
}

/// [`parse_motion`], with the plausibility check of the header's unit chosen.
pub fn parse_motion_with(text: &str, file: &str, check: UnitCheck) -> Result<Recording> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let lines: Vec<&str> = text.lines().map(|l| l.strip_suffix('\r').unwrap_or(l)).collect();
    let at = |line: usize, byte: usize| Location::at(file, line + 1, char_column(lines[line], byte));

    let header = motion_header(&lines, file)?;
    let cols = motion_labels(&lines, file, &header)?;
    let (time_s, samples, time_at) = motion_rows(&lines, file, &header, &cols)?;
    let end = Location::at(file, lines.len() + 1, 1);
    let sample_rate_hz = check_time(&time_s, |r| at(time_at[r].0, time_at[r].1), &end)?;
    if check == UnitCheck::Plausibility {
        let (unit, to_rad) = if header.in_degrees {
            (AngleUnit::Degree, std::f64::consts::PI / 180.0)
        } else {
            (AngleUnit::Radian, 1.0)
        };
        let spreads: Vec<Spread> = samples.iter().map(|s| Spread::of(s).scaled(1.0 / to_rad)).collect();
        if let Some(why) = check_spreads(&spreads, unit) {
            let name = |k: usize| cols.labels[cols.kept[k].0].1;
            let (location, text) = match why {
                Implausible::RadiansAsDegrees { channel, sample, .. } => {
                    let line = time_at[sample].0;
                    let (byte, cell) = tokens(lines[line]).nth(cols.kept[channel].0).unwrap_or((0, ""));
                    (at(line, byte), cell)
                }
                Implausible::DegreesAsRadians { channel, .. } => {
                    (at(cols.label_row, cols.labels[cols.kept[channel].0].0), "")
                }
            };
            return Err(implausible_unit(location, why, name, text, Declared::Motion));
        }
    }
    let channels = cols
        .kept
        .iter()
        .zip(samples)
        .map(|(&(_, c), samples)| Channel {
            quantity: Quantity::Coordinate(c),
            unit: Unit::Radian,
            samples,
        })
        .collect();
    Ok(Recording {
        source: file.to_string(),
        time_s,
        channels,
        ignored: cols.ignored,
        sample_rate_hz,
    })
}

/// The OpenSim header up to `endheader`: the angle unit, the declared row and column counts, and the index of
/// the `endheader` line.
pub(super) fn motion_header(lines: &[&str], file: &str) -> Result<MotionHeader> {
    let at = |line: usize, byte: usize| Location::at(file, line + 1, char_column(lines[line], byte));
    let mut in_degrees: Option<bool> = None;
    let mut n_rows: Option<(usize, Location)> = None;
    let mut n_columns: Option<(usize, Location)> = None;
    let end_header = lines.iter().position(|l| l.trim() == "endheader");
    let Some(end_header) = end_header else {
        let hint = lines
            .iter()
            .position(|l| l.split_whitespace().next() == Some("time"))
            .map(|k| {
                format!(
                    " (the column labels `time ...` are at line {} with no `endheader` before them)",
                    k + 1
                )
            })
            .unwrap_or_default();
        return Err(Error::Parse {
            location: Location::at(file, lines.len() + 1, 1),
            expected: "a line `endheader` closing the OpenSim header".into(),
            found: format!("the end of the file after {} lines{hint}", lines.len()),
        });
    };
    for (k, line) in lines[..end_header].iter().enumerate() {
        let Some((key, value)) = line.split_once('=') else {
            continue; // free text (the file's name, units notes)
        };
        let value_byte = key.len() + 1 + (value.len() - value.trim_start().len());
        let value = value.trim();
        match key.trim() {
            "inDegrees" => {
                in_degrees = Some(match value.to_ascii_lowercase().as_str() {
                    "yes" => true,
                    "no" => false,
                    _ => {
                        return Err(Error::Parse {
                            location: at(k, value_byte),
                            expected: "`yes` or `no` after `inDegrees=`".into(),
                            found: format!("`{value}`"),
                        });
                    }
                })
            }
            key @ ("nRows" | "nColumns") => {
                let n = value.parse::<usize>().map_err(|_| Error::Parse {
                    location: at(k, value_byte),
                    expected: format!("a count (a non-negative integer) after `{key}=`"),
                    found: format!("`{value}`"),
                })?;
                let slot = if key == "nRows" { &mut n_rows } else { &mut n_columns };
                *slot = Some((n, at(k, value_byte)));
            }
            _ => {}
        }
    }
    let Some(in_degrees) = in_degrees else {
        return Err(Error::Parse {
            location: Location::at(file, end_header + 1, 1),
            expected: "a header line `inDegrees=yes` or `inDegrees=no` before `endheader` (the unit of the angles)"
                .into(),
            found: "no `inDegrees` line".into(),
        });
    };

    Ok(MotionHeader {
        in_degrees,
        n_rows,
        n_columns,
        end_header,
    })
}

/// What a motion file's header says.
pub(super) struct MotionHeader {
    pub(super) in_degrees: bool,
    pub(super) n_rows: Option<(usize, Location)>,
    pub(super) n_columns: Option<(usize, Location)>,
    pub(super) end_header: usize,
}

/// The column labels after the header: their row, every label with its byte offset, the coordinate columns
/// kept (column index, coordinate) and the other labels (ignored).
pub(super) fn motion_labels<'a>(lines: &[&'a str], file: &str, header: &MotionHeader) -> Result<MotionLabels<'a>> {
    let at = |line: usize, byte: usize| Location::at(file, line + 1, char_column(lines[line], byte));
    let end_header = header.end_header;
    let Some(label_row) = (end_header + 1..lines.len()).find(|&k| !lines[k].trim().is_empty()) else {
        return Err(Error::Parse {
            location: Location::at(file, lines.len() + 1, 1),
            expected: "a row of column labels starting with `time` after `endheader`".into(),
            found: "the end of the file".into(),
        });
    };
    let labels: Vec<(usize, &str)> = tokens(lines[label_row]).collect();
    let (time_byte, first) = labels[0];
    if first != "time" {
        return Err(Error::Parse {
            location: at(label_row, time_byte),
            expected: "the column labels, starting with `time`".into(),
            found: format!("`{first}`"),
        });
    }
    let mut kept: Vec<(usize, Coordinate)> = Vec::new();
    let mut ignored: Vec<String> = Vec::new();
    for (j, &(byte, label)) in labels.iter().enumerate() {
        if let Some(i) = labels[..j].iter().position(|(_, l)| *l == label) {
            return Err(duplicate(at(label_row, byte), label, i + 1, j + 1));
        }
        if j == 0 {
            continue;
        }
        match Coordinate::from_label(label) {
            Some(c) => {
                if let Some(&(i, _)) = kept.iter().find(|(_, d)| *d == c) {
                    return Err(Error::Invalid {
                        location: at(label_row, byte),
                        message: format!(
                            "column `{label}` is coordinate `{c}` again (first as `{}`, column {}); expected each \
                             coordinate once",
                            labels[i].1,
                            i + 1
                        ),
                    });
                }
                kept.push((j, c));
            }
            None => ignored.push(label.to_string()),
        }
    }
    if kept.is_empty() {
        let found: Vec<&str> = labels.iter().map(|(_, l)| *l).collect();
        return Err(Error::Invalid {
            location: Location::at(file, label_row + 1, 1),
            message: format!(
                "no MoBL-ARMS coordinate columns; found: {}; expected at least one of: {}",
                found.join(", "),
                COORDINATE_NAMES.join(", ")
            ),
        });
    }
    if let Some((n, location)) = &header.n_columns {
        if *n != labels.len() {
            return Err(Error::Invalid {
                location: location.clone(),
                message: format!(
                    "nColumns={n}, but the labels at line {} name {} columns (time included)",
                    label_row + 1,
                    labels.len()
                ),
            });
        }
    }

    Ok(MotionLabels {
        label_row,
        labels,
        kept,
        ignored,
    })
}

/// A motion file's column labels.
pub(super) struct MotionLabels<'a> {
    pub(super) label_row: usize,
    pub(super) labels: Vec<(usize, &'a str)>,
    pub(super) kept: Vec<(usize, Coordinate)>,
    pub(super) ignored: Vec<String>,
}

/// Times (s), each kept coordinate's samples (rad), and each time's (line, byte).
type MotionRows = (Vec<f64>, Vec<Vec<f64>>, Vec<(usize, usize)>);

/// The data rows after the labels: times (with their line and byte) and the kept coordinates' samples (rad).
fn motion_rows(lines: &[&str], file: &str, header: &MotionHeader, cols: &MotionLabels) -> Result<MotionRows> {
    let at = |line: usize, byte: usize| Location::at(file, line + 1, char_column(lines[line], byte));
    let (in_degrees, label_row, labels, kept) = (header.in_degrees, cols.label_row, &cols.labels, &cols.kept);
    let to_rad = if in_degrees { std::f64::consts::PI / 180.0 } else { 1.0 };
    let rest = (label_row + 1..lines.len()).filter(|&k| !lines[k].trim().is_empty());
    let mut time_s: Vec<f64> = Vec::new();
    let mut samples: Vec<Vec<f64>> = vec![Vec::new(); kept.len()];
    let mut time_at: Vec<(usize, usize)> = Vec::new();
    let mut row: Vec<(usize, &str)> = Vec::with_capacity(labels.len());
    for k in rest {
        row.clear();
        row.extend(tokens(lines[k]));
        if row.len() != labels.len() {
            let (location, found) = if row.len() > labels.len() {
                let (byte, extra) = row[labels.len()];
                (at(k, byte), format!("{} cells (extra `{extra}`)", row.len()))
            } else {
                (at(k, lines[k].trim_end().len()), format!("{} cells", row.len()))
            };
            return Err(Error::Parse {
                location,
                expected: format!("{} cells, one per column label at line {}", labels.len(), label_row + 1),
                found,
            });
        }
        // Every cell must be a number; only time and kept channels must be finite.
        let mut next_kept = 0;
        for (j, &(byte, cell)) in row.iter().enumerate() {
            let is_kept = next_kept < kept.len() && kept[next_kept].0 == j;
            let value = match cell.parse::<f64>() {
                Ok(v) if v.is_finite() || !(is_kept || j == 0) => v,
                Ok(_) => return Err(sample_error(BadSample::NotFinite, at(k, byte), cell, labels[j].1)),
                Err(_) => return Err(sample_error(BadSample::NotANumber, at(k, byte), cell, labels[j].1)),
            };
            if j == 0 {
                time_s.push(value);
                time_at.push((k, byte));
            } else if is_kept {
                let hint = if in_degrees {
                    "inDegrees=yes"
                } else {
                    "inDegrees=no: if the file is in degrees, its header must say inDegrees=yes"
                };
                samples[next_kept].push(angle(value, to_rad, at(k, byte), cell, labels[j].1, hint)?);
                next_kept += 1;
            }
        }
    }
    if let Some((n, location)) = &header.n_rows {
        if *n != time_s.len() {
            return Err(Error::Invalid {
                location: location.clone(),
                message: format!("nRows={n}, but the file has {} data rows", time_s.len()),
            });
        }
    }
    Ok((time_s, samples, time_at))
}

/// `value · to_rad`, refused beyond ±[`MAX_ANGLE_RAD`]; `hint` says how the unit was chosen.
pub(super) fn angle(value: f64, to_rad: f64, location: Location, text: &str, column: &str, hint: &str) -> Result<f64> {
    let rad = value * to_rad;
    if rad.abs() > MAX_ANGLE_RAD {
        return Err(Error::Invalid {
            location,
            message: format!(
                "`{text}` in column `{column}` is {} rad ({hint}), beyond one turn; expected a joint angle within \
                 ±{} rad (±360°)",
                short(rad),
                short(MAX_ANGLE_RAD)
            ),
        });
    }
    Ok(rad)
}

fn duplicate(location: Location, label: &str, first: usize, again: usize) -> Error {
    Error::Invalid {
        location,
        message: format!("column `{label}` appears twice (columns {first} and {again}); expected each column once"),
    }
}

/// Parses a DOF CSV file: a header `time_s` and DH joint-angle columns named `SFE`, `SAA`, `SIER`, `EFE`,
/// `FPS`, `WFE`, `WRUD` (any subset, any order, names case-insensitive), then one row per sample; angles in
/// `unit`, converted to radians. Comment lines (`#`) and blank lines are skipped, as in every tremorplan CSV.
///
/// ```
/// use tremorplan::recording::{read::parse_dof_csv, AngleUnit, Quantity};
/// use tremorplan::Dof;
/// let mut csv = String::from("# wrist only\nWRUD,time_s,WFE\n");
/// for n in 0..16 {
///     csv.push_str(&format!("{},{},90\n", n, n as f64 * 0.02));
/// }
/// let r = parse_dof_csv(&csv, "trial.csv", AngleUnit::Degree)?;
/// assert!((r.sample_rate_hz() - 50.0).abs() < 1e-9);
/// let wfe = r.channel(Quantity::Dof(Dof::Wfe)).unwrap();
/// assert!((wfe.samples[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
/// # Ok::<(), tremorplan::Error>(())
/// ```
pub fn parse_dof_csv(text: &str, file: &str, unit: AngleUnit) -> Result<Recording> {
    parse_dof_csv_with(text, file, unit, UnitCheck::Plausibility)
}

/// [`parse_dof_csv`], with the plausibility check of `unit` chosen.
pub fn parse_dof_csv_with(text: &str, file: &str, unit: AngleUnit, check: UnitCheck) -> Result<Recording> {
    let table = Table::parse(text, file);
    let Some(header) = table.rows.first() else {
        return Err(Error::Parse {
            location: Location::at(file, 1, 1),
            expected: format!(
                "a header row `{TIME_COLUMN},{}` (any subset of the DOF, any order)",
                DOF_NAMES.join(",")
            ),
            found: "an empty file".into(),
        });
    };
    let (time_col, dofs) = dof_header(&table.file, header)?;
    let to_rad = unit.to_radians();
    let n = table.rows.len() - 1;
    let mut time_s = Vec::with_capacity(n);
    let mut samples: Vec<Vec<f64>> = vec![Vec::with_capacity(n); dofs.len()];
    for row in &table.rows[1..] {
        table.expect_len(row, header.len())?;
        let sample = |cell: &Cell, column: &str| {
            parse_sample(&cell.text).map_err(|bad| sample_error(bad, table.loc(cell), &cell.text, column))
        };
        time_s.push(sample(&row[time_col], TIME_COLUMN)?);
        for (s, &(j, dof)) in samples.iter_mut().zip(&dofs) {
            let hint = match unit {
                AngleUnit::Radian => "read as radians: if the file is in degrees, read it as degrees",
                AngleUnit::Degree => "read as degrees",
            };
            let cell = &row[j];
            s.push(angle(
                sample(cell, dof.name())?,
                to_rad,
                table.loc(cell),
                &cell.text,
                dof.name(),
                hint,
            )?);
        }
    }
    let sample_rate_hz = check_time(&time_s, |r| table.loc(&table.rows[r + 1][time_col]), &table.end())?;
    if check == UnitCheck::Plausibility {
        let spreads: Vec<Spread> = samples.iter().map(|s| Spread::of(s).scaled(1.0 / to_rad)).collect();
        if let Some(why) = check_spreads(&spreads, unit) {
            let cell = match why {
                Implausible::RadiansAsDegrees { channel, sample, .. } => &table.rows[sample + 1][dofs[channel].0],
                Implausible::DegreesAsRadians { channel, .. } => &header[dofs[channel].0],
            };
            let text = match why {
                Implausible::RadiansAsDegrees { .. } => cell.text.as_str(),
                Implausible::DegreesAsRadians { .. } => "",
            };
            let name = |k: usize| dofs[k].1.name();
            return Err(implausible_unit(table.loc(cell), why, name, text, Declared::Csv));
        }
    }
    let channels = dofs
        .iter()
        .zip(samples)
        .map(|(&(_, dof), samples)| Channel {
            quantity: Quantity::Dof(dof),
            unit: Unit::Radian,
            samples,
        })
        .collect();
    Ok(Recording {
        source: file.to_string(),
        time_s,
        channels,
        ignored: Vec::new(),
        sample_rate_hz,
    })
}

/// The columns of a DOF CSV header: the time column and each DOF's (column index, DOF), in file order.
pub(super) fn dof_header(file: &str, header: &[Cell]) -> Result<(usize, Vec<(usize, Dof)>)> {
    let mut time_col: Option<usize> = None;
    let mut dofs: Vec<(usize, Dof)> = Vec::new();
    let valid: Vec<&str> = std::iter::once(TIME_COLUMN).chain(DOF_NAMES).collect();
    for (j, cell) in header.iter().enumerate() {
        if let Some(i) = header[..j].iter().position(|c| c.text.eq_ignore_ascii_case(&cell.text)) {
            return Err(duplicate(
                Location::at(file, cell.line, cell.column),
                &cell.text,
                i + 1,
                j + 1,
            ));
        }
        if cell.text == TIME_COLUMN {
            time_col = Some(j);
        } else {
            let dof = Dof::ALL
                .iter()
                .copied()
                .find(|d| d.name().eq_ignore_ascii_case(&cell.text))
                .ok_or_else(|| {
                    let here = Location::at(file, cell.line, cell.column);
                    let lower = cell.text.to_ascii_lowercase();
                    if lower.starts_with("gyro") || lower.starts_with("acc") {
                        // A wearable sensor's file given as joint angles: say which reader it needs.
                        return Error::Invalid {
                            location: here,
                            message: format!(
                                "unknown column `{}`; valid columns: {}; a gyroscope or accelerometer column is a \
                                 wearable sensor's recording: fit it with --sensor forearm|hand (Python: \
                                 sensor=\"forearm\")",
                                cell.text,
                                valid.join(", ")
                            ),
                        };
                    }
                    Error::unknown("column", &cell.text, &valid, Some(here))
                })?;
            dofs.push((j, dof));
        }
    }
    let Some(time_col) = time_col else {
        let found: Vec<&str> = header.iter().map(|c| c.text.as_str()).collect();
        return Err(Error::Parse {
            location: Location::at(file, header[0].line, header[0].column),
            expected: format!("a column `{TIME_COLUMN}` (time stamps in s)"),
            found: format!("the columns {}", found.join(", ")),
        });
    };
    if dofs.is_empty() {
        return Err(Error::Invalid {
            location: Location::at(file, header[0].line, header[0].column),
            message: format!(
                "no DOF columns; found: {}; expected at least one of: {}",
                header[time_col].text,
                dof_names()
            ),
        });
    }
    Ok((time_col, dofs))
}

/// How a file's angle unit was declared, for the messages of the plausibility rule.
#[derive(Clone, Copy)]
pub(super) enum Declared {
    /// By the caller of a DOF CSV reader (`--units`).
    Csv,
    /// By an OpenSim file's header (`inDegrees=yes|no`).
    Motion,
}

/// The error of the plausibility rule ([`super::units`]): what the numbers show, the rule, and the fix.
/// `name(k)` is channel k's column label; `text` the cell of the largest angle (radians-as-degrees).
pub(super) fn implausible_unit<'a>(
    location: Location,
    why: Implausible,
    name: impl Fn(usize) -> &'a str,
    text: &str,
    declared: Declared,
) -> Error {
    let ceiling_deg = MAX_TREMOR_RMS_RAD.to_degrees();
    let message = match why {
        Implausible::RadiansAsDegrees {
            channel,
            largest,
            rms_channel,
            rms,
            ..
        } => {
            let (as_declared, fix) = match declared {
                Declared::Csv => (
                    "read as degrees: --units deg, the default",
                    "read the file as radians (--units rad)",
                ),
                Declared::Motion => (
                    "the header says inDegrees=yes",
                    "if the file is in radians, its header must say inDegrees=no",
                ),
            };
            let shown = if text.is_empty() {
                sig3(largest)
            } else {
                format!("`{text}`")
            };
            format!(
                "these angles look like radians, not degrees ({as_declared}): every angle is within ±π (the \
                 largest is {shown}, here in column `{}`) and no column moves more than {} RMS about its mean (the \
                 most is {}, column `{}`), the rule that refuses degrees. As degrees, every joint would stay within \
                 3.14° of zero for the whole recording; as radians, the file is a plausible tremor recording \
                 (joints within 180°, at most {}° RMS, below the {}° a tremor about a posture may have). Fix: \
                 {fix}; if the angles really are degrees, pass --trust-units",
                name(channel),
                sig3(MAX_TREMOR_RMS_RAD),
                sig3(rms),
                name(rms_channel),
                sig3(rms.to_degrees()),
                short(ceiling_deg),
            )
        }
        Implausible::DegreesAsRadians { channel, rms } => {
            let (as_declared, fix) = match declared {
                Declared::Csv => (
                    "read as radians: --units rad",
                    "read the file as degrees (--units deg, the default)",
                ),
                Declared::Motion => (
                    "the header says inDegrees=no",
                    "if the file is in degrees, its header must say inDegrees=yes",
                ),
            };
            format!(
                "these angles look like degrees, not radians ({as_declared}): column `{}` moves {} RMS about its \
                 mean ({}° as radians), more than the {} rad ({}°) a tremor about a posture may have, the rule that \
                 refuses radians; as degrees it is an ordinary tremor of {}° RMS. Fix: {fix}; if the angles really \
                 are radians (a movement, not a posture held), pass --trust-units",
                name(channel),
                sig3(rms),
                sig3(rms.to_degrees()),
                sig3(MAX_TREMOR_RMS_RAD),
                short(ceiling_deg),
                sig3(rms),
            )
        }
    };
    Error::Invalid { location, message }
}

/// `v` to 3 significant digits, for messages.
fn sig3(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

/// Parses a per-DOF summary CSV: header `dof,rms_deg,peak_hz`, then one row per DOF (any subset, any order,
/// each at most once): the tremor's RMS amplitude in degrees (≥ 0, stored in radians) and its peak frequency
/// in Hz (> 0).
///
/// ```
/// use tremorplan::recording::read::parse_summary;
/// use tremorplan::Dof;
/// let s = parse_summary("dof,rms_deg,peak_hz\nWFE,1.5,5.8\nFPS,0.7,5.9\n", "summary.csv")?;
/// assert_eq!(s.dofs.len(), 2);
/// assert!((s.get(Dof::Wfe).unwrap().rms_rad - 1.5f64.to_radians()).abs() < 1e-15);
/// # Ok::<(), tremorplan::Error>(())
/// ```
pub fn parse_summary(text: &str, file: &str) -> Result<TremorSummary> {
    let table = Table::parse(text, file);
    table.expect_header(&SUMMARY_HEADER)?;
    if table.rows.len() < 2 {
        return Err(Error::Parse {
            location: table.end(),
            expected: "at least one row `DOF,rms_deg,peak_hz`".into(),
            found: "the end of the file".into(),
        });
    }
    let mut dofs: Vec<DofSummary> = Vec::new();
    let mut lines: Vec<usize> = Vec::new();
    for row in &table.rows[1..] {
        table.expect_len(row, SUMMARY_HEADER.len())?;
        let dof = Dof::parse(&row[0].text, Some(table.loc(&row[0])))?;
        if let Some(i) = dofs.iter().position(|d| d.dof == dof) {
            return Err(Error::Invalid {
                location: table.loc(&row[0]),
                message: format!(
                    "DOF {dof} appears twice (lines {} and {}); expected each DOF once",
                    lines[i], row[0].line
                ),
            });
        }
        lines.push(row[0].line);
        let rms_deg = table.number(&row[1])?;
        if rms_deg < 0.0 {
            return Err(Error::Invalid {
                location: table.loc(&row[1]),
                message: format!(
                    "rms_deg {} is negative; expected an RMS amplitude ≥ 0 (degrees)",
                    row[1].text
                ),
            });
        }
        let peak_hz = table.number(&row[2])?;
        if peak_hz <= 0.0 {
            return Err(Error::Invalid {
                location: table.loc(&row[2]),
                message: format!("peak_hz {} is not positive; expected a frequency > 0 Hz", row[2].text),
            });
        }
        dofs.push(DofSummary {
            dof,
            rms_rad: rms_deg.to_radians(),
            peak_hz,
        });
    }
    let summary = TremorSummary {
        source: file.to_string(),
        dofs,
    };
    crate::finite::ensure_finite(&summary, file)?;
    Ok(summary)
}
