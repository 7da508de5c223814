//! Inertial-sensor recordings (smartwatches, research IMUs): gyroscope, optionally accelerometer and a
//! per-sample quality flag, with their own (usually non-uniform) time stamps, read in chunks so that a
//! recording of days never has to fit in memory.
//!
//! Every reader converts to SI on reading: angular velocity in rad/s, acceleration in m/s², time in s. The
//! unit of every channel must be known (stated by the file or by the caller): a gyroscope in deg/s read as
//! rad/s would be 57 times too large, so an unknown or unstated unit is an error, never a guess.
//!
//! Two readers implement [`ImuSource`]:
//! - [`super::tsdf::TsdfReader`]: TSDF (a JSON metadata file and flat binaries; Verily Study Watch, ParaDigMa);
//! - [`ImuCsvReader`]: a CSV `time_s,gyro_x,gyro_y,gyro_z[,acc_x,acc_y,acc_z][,quality]`, units from
//!   column suffixes (`gyro_x_deg_s`, `gyro_x_rad_s`, `acc_x_g`, `acc_x_m_s2`) or from the caller
//!   ([`CsvUnits`]).
//!
//! Raw samples are then split into segments and put on a uniform grid by [`super::resample`].
//!
//! ```
//! use tremorplan::recording::imu::{AccUnit, CsvUnits, GyroUnit, ImuCsvReader, ImuSource};
//! let csv = "time_s,gyro_x_deg_s,gyro_y_deg_s,gyro_z_deg_s\n0,180,0,0\n0.01,0,0,0\n";
//! let mut r = ImuCsvReader::new(csv.as_bytes(), "watch.csv", CsvUnits::default())?;
//! let chunk = r.next_chunk(1000)?.unwrap();
//! assert!((chunk.gyro[0][0] - std::f64::consts::PI).abs() < 1e-12); // 180 deg/s in rad/s
//! assert!(r.next_chunk(1000)?.is_none());
//! # let _ = (AccUnit::G, GyroUnit::RadPerS);
//! # Ok::<(), tremorplan::Error>(())
//! ```

use std::io::BufRead;

use serde::Serialize;

use crate::error::{Error, Location, Result};

/// Standard gravity (m/s²), the conversion of accelerometers that report in g (CGPM 1901, 9.80665 m/s²
/// exactly; `data/SOURCES.md`).
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// The unit of a gyroscope channel in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub enum GyroUnit {
    /// Degrees per second (× π/180 to rad/s).
    DegPerS,
    /// Radians per second.
    RadPerS,
}

impl GyroUnit {
    /// The factor to rad/s.
    pub fn to_rad_per_s(self) -> f64 {
        match self {
            GyroUnit::DegPerS => std::f64::consts::PI / 180.0,
            GyroUnit::RadPerS => 1.0,
        }
    }

    /// The unit of a TSDF or CSV unit string (`deg/s`, `rad/s`, also `degrees/s`, `dps`), if known.
    ///
    /// ```
    /// use tremorplan::recording::imu::GyroUnit;
    /// assert_eq!(GyroUnit::parse("deg/s"), Some(GyroUnit::DegPerS));
    /// assert_eq!(GyroUnit::parse("rpm"), None);
    /// ```
    pub fn parse(text: &str) -> Option<GyroUnit> {
        match text.trim().to_ascii_lowercase().as_str() {
            "deg/s" | "degrees/s" | "degree/s" | "dps" | "°/s" | "deg_s" => Some(GyroUnit::DegPerS),
            "rad/s" | "radians/s" | "rad_s" => Some(GyroUnit::RadPerS),
            _ => None,
        }
    }

    /// The symbol (`deg/s`, `rad/s`).
    pub fn symbol(self) -> &'static str {
        match self {
            GyroUnit::DegPerS => "deg/s",
            GyroUnit::RadPerS => "rad/s",
        }
    }
}

/// The unit of an accelerometer channel in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub enum AccUnit {
    /// Standard gravities (× [`STANDARD_GRAVITY`] to m/s²).
    G,
    /// Metres per second squared.
    MPerS2,
}

impl AccUnit {
    /// The factor to m/s².
    pub fn to_m_per_s2(self) -> f64 {
        match self {
            AccUnit::G => STANDARD_GRAVITY,
            AccUnit::MPerS2 => 1.0,
        }
    }

    /// The unit of a TSDF or CSV unit string (`g`, `m/s/s`, `m/s^2`, `m/s2`, `m/s²`), if known.
    ///
    /// ```
    /// use tremorplan::recording::imu::AccUnit;
    /// assert_eq!(AccUnit::parse("m/s/s"), Some(AccUnit::MPerS2));
    /// assert_eq!(AccUnit::parse("g"), Some(AccUnit::G));
    /// assert_eq!(AccUnit::parse("mg"), None);
    /// ```
    pub fn parse(text: &str) -> Option<AccUnit> {
        match text.trim().to_ascii_lowercase().as_str() {
            "g" => Some(AccUnit::G),
            "m/s/s" | "m/s^2" | "m/s2" | "m/s²" | "m_s2" => Some(AccUnit::MPerS2),
            _ => None,
        }
    }

    /// The symbol (`g`, `m/s²`).
    pub fn symbol(self) -> &'static str {
        match self {
            AccUnit::G => "g",
            AccUnit::MPerS2 => "m/s²",
        }
    }
}

/// What a reader knows about its recording before reading samples.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct ImuInfo {
    /// The file (the metadata file of a TSDF recording) as the user named it.
    pub source: String,
    /// The number of rows, when the file says it (TSDF); `None` for a CSV.
    pub rows: Option<u64>,
    /// Whether the recording has an accelerometer.
    pub has_accelerometer: bool,
    /// Whether the recording has a quality channel.
    pub has_quality: bool,
    /// The gyroscope's unit in the file.
    pub gyro_unit: GyroUnit,
    /// The accelerometer's unit in the file, if there is one.
    pub acc_unit: Option<AccUnit>,
    /// Columns or channels of the file that were not used, in file order.
    pub ignored_channels: Vec<String>,
    /// The recording's start (ISO 8601), when the file says it.
    pub start_iso8601: Option<String>,
}

/// A run of consecutive raw samples, in SI units. Time stamps are as recorded (not uniform).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImuChunk {
    /// The 0-based row of the file of the first sample.
    pub first_row: u64,
    /// Time stamps (s) from the recording's start or the file's origin.
    pub time_s: Vec<f64>,
    /// Angular velocity (rad/s) about the sensor's x, y, z axes.
    pub gyro: Vec<[f64; 3]>,
    /// Acceleration (m/s²) along the sensor's axes (gravity included), if recorded.
    pub acc: Option<Vec<[f64; 3]>>,
    /// Per sample: true when the device marked the sample good, if it has a quality channel.
    pub quality: Option<Vec<bool>>,
}

impl ImuChunk {
    /// The number of samples.
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// True when the chunk holds no sample.
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }
}

/// A recording read in chunks, in time order.
pub trait ImuSource {
    /// What the recording holds.
    fn info(&self) -> &ImuInfo;

    /// The next at most `max_rows` samples, or `None` at the end. Every value is finite and converted to SI.
    fn next_chunk(&mut self, max_rows: usize) -> Result<Option<ImuChunk>>;
}

/// The units of a CSV whose header does not state them (`--gyro-units`, `--acc-units`). A unit stated both
/// here and by the header must agree.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CsvUnits {
    /// The gyroscope's unit, if the caller states it.
    pub gyro: Option<GyroUnit>,
    /// The accelerometer's unit, if the caller states it.
    pub acc: Option<AccUnit>,
}

impl CsvUnits {
    /// The units given by name (`--gyro-units`, `--acc-units`; either may be left out); an unknown unit is an
    /// error listing the valid ones.
    ///
    /// ```
    /// use tremorplan::recording::imu::{CsvUnits, GyroUnit};
    /// let u = CsvUnits::parse(Some("deg/s"), None).unwrap();
    /// assert_eq!((u.gyro, u.acc), (Some(GyroUnit::DegPerS), None));
    /// let e = CsvUnits::parse(None, Some("mg")).unwrap_err().to_string();
    /// assert!(e.contains("`mg`") && e.contains("m/s2"), "{e}");
    /// ```
    pub fn parse(gyro: Option<&str>, acc: Option<&str>) -> Result<CsvUnits> {
        Ok(CsvUnits {
            gyro: gyro
                .map(|u| {
                    GyroUnit::parse(u).ok_or_else(|| Error::unknown("gyroscope unit", u, ["deg/s", "rad/s"], None))
                })
                .transpose()?,
            acc: acc
                .map(|u| AccUnit::parse(u).ok_or_else(|| Error::unknown("accelerometer unit", u, ["g", "m/s2"], None)))
                .transpose()?,
        })
    }
}

/// The name of the time column of an IMU CSV.
pub const CSV_TIME_COLUMN: &str = "time_s";

/// Reads an IMU CSV line by line (see the module docs). Lines starting with `#` and blank lines are skipped.
pub struct ImuCsvReader<R: BufRead> {
    input: R,
    info: ImuInfo,
    /// Column index of time, gyro x..z, acc x..z (if any), quality (if any).
    time_col: usize,
    gyro_cols: [usize; 3],
    acc_cols: Option<[usize; 3]>,
    quality_col: Option<usize>,
    n_columns: usize,
    line_no: usize,
    row: u64,
    line: String,
    gyro_factor: f64,
    acc_factor: f64,
}

impl<R: BufRead> std::fmt::Debug for ImuCsvReader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ImuCsvReader")
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

/// A column's base name and the unit its suffix states (`gyro_x_deg_s` → (`gyro_x`, Some("deg_s"))).
fn split_unit(name: &str) -> (&str, Option<&str>) {
    for base in ["gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z"] {
        if name == base {
            return (base, None);
        }
        if let Some(rest) = name.strip_prefix(base).and_then(|r| r.strip_prefix('_')) {
            return (base, Some(rest));
        }
    }
    (name, None)
}

impl<R: BufRead> ImuCsvReader<R> {
    /// Reads the header of `input`; `file` names it in messages.
    pub fn new(mut input: R, file: &str, units: CsvUnits) -> Result<ImuCsvReader<R>> {
        let mut line = String::new();
        let mut line_no = 0;
        loop {
            line.clear();
            let n = input.read_line(&mut line).map_err(|e| Error::io(file, e))?;
            if n == 0 {
                return Err(Error::Parse {
                    location: Location::at(file, line_no.max(1), 1),
                    expected: "a header `time_s,gyro_x,gyro_y,gyro_z[,acc_x,acc_y,acc_z][,quality]`".into(),
                    found: "the end of the file".into(),
                });
            }
            line_no += 1;
            let t = line.trim_start_matches('\u{feff}').trim();
            if !t.is_empty() && !t.starts_with('#') {
                break;
            }
        }
        let header: Vec<String> = line
            .trim_start_matches('\u{feff}')
            .trim_end_matches(['\n', '\r'])
            .split(',')
            .map(|c| c.trim().to_string())
            .collect();
        let column_of = |k: usize| -> usize { header[..k].iter().map(|c| c.chars().count() + 1).sum::<usize>() + 1 };
        let mut time_col = None;
        let mut gyro_cols = [None; 3];
        let mut acc_cols = [None; 3];
        let mut quality_col = None;
        let mut gyro_unit: Option<(GyroUnit, usize)> = None;
        let mut acc_unit: Option<(AccUnit, usize)> = None;
        let mut ignored = Vec::new();
        for (k, name) in header.iter().enumerate() {
            let here = Location::at(file, line_no, column_of(k));
            let (base, suffix) = split_unit(name);
            let slot: Option<&mut Option<usize>> = match base {
                "time_s" => Some(&mut time_col),
                "gyro_x" => Some(&mut gyro_cols[0]),
                "gyro_y" => Some(&mut gyro_cols[1]),
                "gyro_z" => Some(&mut gyro_cols[2]),
                "acc_x" => Some(&mut acc_cols[0]),
                "acc_y" => Some(&mut acc_cols[1]),
                "acc_z" => Some(&mut acc_cols[2]),
                "quality" => Some(&mut quality_col),
                _ => None,
            };
            let Some(slot) = slot else {
                ignored.push(name.clone());
                continue;
            };
            if slot.is_some() {
                return Err(Error::Invalid {
                    location: here,
                    message: format!("column `{base}` given twice"),
                });
            }
            *slot = Some(k);
            if let Some(suffix) = suffix {
                if base.starts_with("gyro") {
                    let u = GyroUnit::parse(suffix).ok_or_else(|| {
                        Error::unknown("gyroscope unit", suffix, ["deg_s", "rad_s"], Some(here.clone()))
                    })?;
                    match gyro_unit {
                        Some((other, at)) if other != u => {
                            return Err(Error::Invalid {
                                location: here,
                                message: format!(
                                    "gyroscope columns disagree on their unit: {} here, {} in column {}",
                                    u.symbol(),
                                    other.symbol(),
                                    at
                                ),
                            });
                        }
                        _ => gyro_unit = Some((u, column_of(k))),
                    }
                } else {
                    let u = AccUnit::parse(suffix).ok_or_else(|| {
                        Error::unknown("accelerometer unit", suffix, ["g", "m_s2"], Some(here.clone()))
                    })?;
                    match acc_unit {
                        Some((other, at)) if other != u => {
                            return Err(Error::Invalid {
                                location: here,
                                message: format!(
                                    "accelerometer columns disagree on their unit: {} here, {} in column {}",
                                    u.symbol(),
                                    other.symbol(),
                                    at
                                ),
                            });
                        }
                        _ => acc_unit = Some((u, column_of(k))),
                    }
                }
            }
        }
        let header_loc = Location::at(file, line_no, 1);
        let missing = |what: &str| Error::Parse {
            location: header_loc.clone(),
            expected: format!(
                "a column `{what}` (header `time_s,gyro_x,gyro_y,gyro_z[,acc_x,acc_y,acc_z][,quality]`, \
                 units as suffixes such as gyro_x_deg_s or by --gyro-units)"
            ),
            found: format!("`{}`", header.join(",")),
        };
        let time_col = time_col.ok_or_else(|| missing("time_s"))?;
        let mut g = [0; 3];
        for (a, axis) in ["gyro_x", "gyro_y", "gyro_z"].iter().enumerate() {
            g[a] = gyro_cols[a].ok_or_else(|| missing(axis))?;
        }
        let acc = match acc_cols {
            [None, None, None] => None,
            [Some(x), Some(y), Some(z)] => Some([x, y, z]),
            _ => {
                let absent = ["acc_x", "acc_y", "acc_z"]
                    .iter()
                    .zip(acc_cols)
                    .find(|(_, c)| c.is_none())
                    .map(|(n, _)| *n)
                    .unwrap_or("acc_x");
                return Err(missing(absent));
            }
        };
        let gyro_unit = match (gyro_unit, units.gyro) {
            (Some((h, at)), Some(f)) if h != f => {
                return Err(Error::usage(
                    "--gyro-units",
                    format!(
                        "{}: says {}, but {file}:{line_no}:{at} says {}",
                        f.symbol(),
                        f.symbol(),
                        h.symbol()
                    ),
                ));
            }
            (Some((h, _)), _) => h,
            (None, Some(f)) => f,
            (None, None) => {
                return Err(Error::Invalid {
                    location: header_loc,
                    message: "the gyroscope's unit is not stated: name the columns gyro_x_deg_s (or _rad_s), \
                              or give --gyro-units deg/s|rad/s (a unit is never guessed: deg/s read as rad/s is \
                              57 times too large)"
                        .into(),
                });
            }
        };
        let acc_unit = match (acc, acc_unit, units.acc) {
            (None, _, _) => None,
            (Some(_), Some((h, at)), Some(f)) if h != f => {
                return Err(Error::usage(
                    "--acc-units",
                    format!("says {}, but {file}:{line_no}:{at} says {}", f.symbol(), h.symbol()),
                ));
            }
            (Some(_), Some((h, _)), _) => Some(h),
            (Some(_), None, Some(f)) => Some(f),
            (Some(_), None, None) => {
                return Err(Error::Invalid {
                    location: header_loc,
                    message: "the accelerometer's unit is not stated: name the columns acc_x_g (or _m_s2), or \
                              give --acc-units g|m/s2"
                        .into(),
                });
            }
        };
        Ok(ImuCsvReader {
            input,
            info: ImuInfo {
                source: file.to_string(),
                rows: None,
                has_accelerometer: acc.is_some(),
                has_quality: quality_col.is_some(),
                gyro_unit,
                acc_unit,
                ignored_channels: ignored,
                start_iso8601: None,
            },
            time_col,
            gyro_cols: g,
            acc_cols: acc,
            quality_col,
            n_columns: header.len(),
            line_no,
            row: 0,
            line,
            gyro_factor: gyro_unit.to_rad_per_s(),
            acc_factor: acc_unit.map(AccUnit::to_m_per_s2).unwrap_or(1.0),
        })
    }
}

impl<R: BufRead> ImuSource for ImuCsvReader<R> {
    fn info(&self) -> &ImuInfo {
        &self.info
    }

    fn next_chunk(&mut self, max_rows: usize) -> Result<Option<ImuChunk>> {
        let file = self.info.source.clone();
        let mut chunk = ImuChunk {
            first_row: self.row,
            acc: self.acc_cols.map(|_| Vec::new()),
            quality: self.quality_col.map(|_| Vec::new()),
            ..ImuChunk::default()
        };
        let mut cells: Vec<(usize, usize, usize)> = Vec::with_capacity(self.n_columns);
        while chunk.len() < max_rows.max(1) {
            self.line.clear();
            let n = self.input.read_line(&mut self.line).map_err(|e| Error::io(&file, e))?;
            if n == 0 {
                break;
            }
            self.line_no += 1;
            let text = self.line.trim_end_matches(['\n', '\r']);
            if text.trim().is_empty() || text.trim_start().starts_with('#') {
                continue;
            }
            cells.clear();
            let mut column = 1;
            let mut start = 0;
            for c in text.split(',') {
                cells.push((column, start, start + c.len()));
                column += c.chars().count() + 1;
                start += c.len() + 1;
            }
            if cells.len() != self.n_columns {
                return Err(Error::Parse {
                    location: Location::at(&file, self.line_no, 1),
                    expected: format!("{} cells, as in the header", self.n_columns),
                    found: format!("{}", cells.len()),
                });
            }
            let line_no = self.line_no;
            let number = |k: usize, what: &str| -> Result<f64> {
                let (col, a, b) = cells[k];
                let raw = &text[a..b];
                let t = raw.trim();
                match t.parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(v),
                    _ => Err(Error::Parse {
                        location: Location::at(&file, line_no, col + (raw.len() - raw.trim_start().len())),
                        expected: format!("a finite number ({what})"),
                        found: format!("`{t}`"),
                    }),
                }
            };
            chunk.time_s.push(number(self.time_col, "time in s")?);
            let mut g = [0.0; 3];
            for a in 0..3 {
                g[a] = number(self.gyro_cols[a], "angular velocity")? * self.gyro_factor;
            }
            chunk.gyro.push(g);
            if let (Some(cols), Some(acc)) = (self.acc_cols, chunk.acc.as_mut()) {
                let mut v = [0.0; 3];
                for a in 0..3 {
                    v[a] = number(cols[a], "acceleration")? * self.acc_factor;
                }
                acc.push(v);
            }
            if let (Some(k), Some(q)) = (self.quality_col, chunk.quality.as_mut()) {
                let v = number(k, "quality: 1 good, 0 bad")?;
                if v != 0.0 && v != 1.0 {
                    let (col, a, b) = cells[k];
                    return Err(Error::Parse {
                        location: Location::at(&file, line_no, col),
                        expected: "a quality of 1 (good) or 0 (bad)".into(),
                        found: format!("`{}`", text[a..b].trim()),
                    });
                }
                q.push(v == 1.0);
            }
            self.row += 1;
        }
        Ok(if chunk.is_empty() { None } else { Some(chunk) })
    }
}

/// Opens an IMU CSV file for reading (see [`ImuCsvReader`]).
pub fn open_csv(path: &std::path::Path, units: CsvUnits) -> Result<ImuCsvReader<std::io::BufReader<std::fs::File>>> {
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    ImuCsvReader::new(
        std::io::BufReader::with_capacity(1 << 16, f),
        &path.display().to_string(),
        units,
    )
}
