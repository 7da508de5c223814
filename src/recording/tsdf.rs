//! TSDF, the Time Series Data Format (Kok et al.; the `tsdf` package on PyPI; used by the Verily Study Watch
//! exports of the Personalized Parkinson Project and by ParaDigMa): a JSON metadata file that names, per
//! binary file, its channels, units, data type, bits, endianness and scale factors, and flat binaries with the
//! channels of a row interleaved.
//!
//! ## What is read
//! - The metadata's objects nest through `sensors` arrays; a key set on an object holds for everything
//!   nested in it unless a nested object sets it again (so `rows`, `endianness`, `data_type` or `bits` may
//!   be given once at the top). Every object with a `file_name` describes one binary.
//! - Channels are recognized by name: `time`; the gyroscope `rotation_x..z`, `gyroscope_x..z` or
//!   `gyro_x..z`; the accelerometer `acceleration_x..z`, `accelerometer_x..z` or `acc_x..z`; `quality`
//!   (1 good, 0 bad). Other channels are listed in [`ImuInfo::ignored_channels`].
//! - Data types `float` (32, 64 bits), `int` and `uint` (8, 16, 32, 64 bits); `little` or `big` endian
//!   (`not applicable` only for 8 bits). A stored value is multiplied by its channel's scale factor
//!   (`scale_factors`: one per channel, or a single one for all), then converted to SI by its unit.
//! - Time units `relative_s`, `relative_ms` (time since an origin), `time_delta_ms`, `time_delta_s` (time
//!   since the previous sample, the first 0: summed in f64), `absolute_s`, `absolute_ms` (Unix time, made
//!   relative to the first sample).
//!
//! ## Checks, before any sample is read
//! Every binary exists and holds exactly `rows × channels × bits/8` bytes: a shorter file is *truncated*
//! (the message gives the byte offset where it ends, the row it ends in and what was expected), a longer one
//! disagrees with the metadata (wrong `rows`, `bits` or channel list). Units must be known for every channel
//! used (a gyroscope in an unknown unit is an error, never a guess). While reading: every float finite, every
//! quality 0 or 1; an error names the binary, the byte offset and the row.
//!
//! ```no_run
//! use tremorplan::recording::imu::ImuSource;
//! use tremorplan::recording::tsdf::TsdfReader;
//! let mut r = TsdfReader::open(std::path::Path::new("raw/imu_meta.json"))?;
//! while let Some(chunk) = r.next_chunk(1 << 16)? {
//!     println!("{} samples from row {}", chunk.len(), chunk.first_row);
//! }
//! # Ok::<(), tremorplan::Error>(())
//! ```

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use super::imu::{AccUnit, GyroUnit, ImuChunk, ImuInfo, ImuSource};
use super::imu_units::UnitCheckedSource;
use super::units::UnitCheck;
use crate::error::{Error, Location, Result};

/// The largest TSDF metadata file read (bytes): metadata is a few kilobytes.
pub const MAX_METADATA_BYTES: u64 = 1 << 20;

/// How a binary stores one value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataType {
    /// IEEE 754 float of 32 or 64 bits.
    Float(u8),
    /// Two's-complement signed integer of 8, 16, 32 or 64 bits.
    Int(u8),
    /// Unsigned integer of 8, 16, 32 or 64 bits.
    UInt(u8),
}

impl DataType {
    /// Bytes per value.
    pub fn bytes(self) -> usize {
        match self {
            DataType::Float(b) | DataType::Int(b) | DataType::UInt(b) => b as usize / 8,
        }
    }

    fn decode(self, b: &[u8], big: bool) -> f64 {
        macro_rules! num {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                (if big {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }) as f64
            }};
        }
        match self {
            DataType::Float(32) => num!(f32, 4),
            DataType::Float(_) => num!(f64, 8),
            DataType::Int(8) => b[0] as i8 as f64,
            DataType::Int(16) => num!(i16, 2),
            DataType::Int(32) => num!(i32, 4),
            DataType::Int(_) => num!(i64, 8),
            DataType::UInt(8) => b[0] as f64,
            DataType::UInt(16) => num!(u16, 2),
            DataType::UInt(32) => num!(u32, 4),
            DataType::UInt(_) => num!(u64, 8),
        }
    }

    fn describe(self) -> String {
        match self {
            DataType::Float(b) => format!("float{b}"),
            DataType::Int(b) => format!("int{b}"),
            DataType::UInt(b) => format!("uint{b}"),
        }
    }
}

/// The time convention of a TSDF `time` channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeUnit {
    /// Seconds (`scale` 1) or milliseconds (`scale` 0.001) since an origin.
    Relative(f64),
    /// Seconds or milliseconds since the previous sample (the first is 0).
    Delta(f64),
    /// Unix time in seconds or milliseconds: made relative to the first sample.
    Absolute(f64),
}

impl TimeUnit {
    /// The convention of a TSDF time unit string, if known.
    ///
    /// ```
    /// use tremorplan::recording::tsdf::TimeUnit;
    /// assert_eq!(TimeUnit::parse("time_delta_ms"), Some(TimeUnit::Delta(1e-3)));
    /// assert_eq!(TimeUnit::parse("relative_s"), Some(TimeUnit::Relative(1.0)));
    /// assert_eq!(TimeUnit::parse("fortnights"), None);
    /// ```
    pub fn parse(text: &str) -> Option<TimeUnit> {
        Some(match text {
            "relative_s" => TimeUnit::Relative(1.0),
            "relative_ms" => TimeUnit::Relative(1e-3),
            "time_delta_s" | "difference_s" => TimeUnit::Delta(1.0),
            "time_delta_ms" | "difference_ms" => TimeUnit::Delta(1e-3),
            "absolute_s" | "unix_s" => TimeUnit::Absolute(1.0),
            "absolute_ms" | "unix_ms" => TimeUnit::Absolute(1e-3),
            _ => return None,
        })
    }
}

/// The time units understood, for messages.
pub const TIME_UNITS: [&str; 6] = [
    "relative_s",
    "relative_ms",
    "time_delta_s",
    "time_delta_ms",
    "absolute_s",
    "absolute_ms",
];

/// What a channel of a binary is used for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    Time(TimeUnit),
    Gyro(usize, f64),
    Acc(usize, f64),
    Quality,
    Ignored,
}

/// One binary file of a TSDF recording, as its metadata describes it.
#[derive(Debug, Clone)]
struct Binary {
    path: PathBuf,
    data_type: DataType,
    big_endian: bool,
    channels: Vec<String>,
    scale: Vec<f64>,
    roles: Vec<Role>,
}

impl Binary {
    fn row_bytes(&self) -> usize {
        self.channels.len() * self.data_type.bytes()
    }
}

/// A TSDF recording opened for reading in chunks (see the module docs).
#[derive(Debug)]
pub struct TsdfReader {
    info: ImuInfo,
    binaries: Vec<Binary>,
    readers: Vec<BufReader<File>>,
    rows: u64,
    row: u64,
    /// The running time (in the file's unit × scale) of a delta or absolute clock.
    clock: f64,
    origin: Option<f64>,
    buffers: Vec<Vec<u8>>,
}

fn json_path(path: &[String]) -> String {
    if path.is_empty() {
        "the top level".into()
    } else {
        path.join("")
    }
}

/// Every object with a `file_name`, with the keys it inherits, and its JSON path.
fn leaves(
    obj: &Map<String, Value>,
    inherited: &Map<String, Value>,
    path: Vec<String>,
    out: &mut Vec<(Map<String, Value>, String)>,
) {
    let mut here = inherited.clone();
    for (k, v) in obj {
        if k != "sensors" {
            here.insert(k.clone(), v.clone());
        }
    }
    if obj.contains_key("file_name") {
        out.push((here.clone(), json_path(&path)));
    }
    if let Some(Value::Array(children)) = obj.get("sensors") {
        for (i, c) in children.iter().enumerate() {
            if let Value::Object(c) = c {
                let mut p = path.clone();
                p.push(format!(".sensors[{i}]"));
                leaves(c, &here, p, out);
            }
        }
    }
}

impl TsdfReader {
    /// Opens the recording described by the metadata file `meta` (binaries are found beside it), checking
    /// everything that can be checked before reading a sample (see the module docs).
    pub fn open(meta: &Path) -> Result<TsdfReader> {
        let file = meta.display().to_string();
        let size = std::fs::metadata(meta).map_err(|e| Error::io(meta, e))?.len();
        if size > MAX_METADATA_BYTES {
            return Err(Error::TooLarge {
                what: format!("TSDF metadata {file}"),
                size: format!("{size} bytes"),
                limit: format!("{MAX_METADATA_BYTES} bytes"),
                estimate: None,
            });
        }
        let text = std::fs::read_to_string(meta).map_err(|e| Error::io(meta, e))?;
        let dir = meta.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_metadata(&text, &file, &dir)
    }

    /// [`TsdfReader::open`] on metadata text already read; `file` names it in messages, `dir` is where the
    /// binaries are.
    pub fn from_metadata(text: &str, file: &str, dir: &Path) -> Result<TsdfReader> {
        let root: Value = serde_json::from_str(text).map_err(|e| Error::Parse {
            location: Location::at(file, e.line(), e.column()),
            expected: "TSDF metadata (JSON)".into(),
            found: e.to_string(),
        })?;
        let Value::Object(root) = root else {
            return Err(Error::Parse {
                location: Location::file(file),
                expected: "a JSON object (TSDF metadata)".into(),
                found: "another JSON value".into(),
            });
        };
        let mut found = Vec::new();
        leaves(&root, &Map::new(), Vec::new(), &mut found);
        if found.is_empty() {
            return Err(Error::Invalid {
                location: Location::file(file),
                message: "no binary described (no object with a `file_name`): not TSDF metadata".into(),
            });
        }
        let bad = |path: &str, key: &str, expected: &str, v: Option<&Value>| Error::Parse {
            location: Location::file(file),
            expected: format!("{expected} at {path}.{key}"),
            found: v.map(|v| v.to_string()).unwrap_or_else(|| "nothing".into()),
        };
        let mut rows: Option<u64> = None;
        let mut binaries = Vec::new();
        let (mut gyro_unit, mut acc_unit) = (None, None);
        let mut ignored = Vec::new();
        for (obj, path) in &found {
            let get = |k: &str| obj.get(k);
            let name = get("file_name")
                .and_then(Value::as_str)
                .ok_or_else(|| bad(path, "file_name", "a file name", get("file_name")))?;
            let r = get("rows")
                .and_then(Value::as_u64)
                .ok_or_else(|| bad(path, "rows", "a number of rows", get("rows")))?;
            match rows {
                Some(r0) if r0 != r => {
                    return Err(Error::Invalid {
                        location: Location::file(file),
                        message: format!(
                            "{path}: {name} has {r} rows, another binary {r0}; expected the same rows in every binary"
                        ),
                    });
                }
                _ => rows = Some(r),
            }
            let strings = |k: &str| -> Result<Vec<String>> {
                match get(k) {
                    Some(Value::Array(a)) if a.iter().all(Value::is_string) => {
                        Ok(a.iter().map(|v| v.as_str().unwrap_or_default().to_string()).collect())
                    }
                    v => Err(bad(path, k, "an array of strings", v)),
                }
            };
            let channels = strings("channels")?;
            let units = strings("units")?;
            if units.len() != channels.len() {
                return Err(Error::Invalid {
                    location: Location::file(file),
                    message: format!(
                        "{path}: {} channels but {} units; expected one unit per channel",
                        channels.len(),
                        units.len()
                    ),
                });
            }
            let bits = get("bits")
                .and_then(Value::as_u64)
                .ok_or_else(|| bad(path, "bits", "8, 16, 32 or 64", get("bits")))?;
            let kind = get("data_type")
                .and_then(Value::as_str)
                .ok_or_else(|| bad(path, "data_type", "`float`, `int` or `uint`", get("data_type")))?;
            let data_type = match (kind, bits) {
                ("float", 32 | 64) => DataType::Float(bits as u8),
                ("int", 8 | 16 | 32 | 64) => DataType::Int(bits as u8),
                ("uint", 8 | 16 | 32 | 64) => DataType::UInt(bits as u8),
                _ => {
                    return Err(bad(
                        path,
                        "data_type",
                        "float of 32 or 64 bits, int or uint of 8, 16, 32 or 64 bits",
                        Some(&Value::String(format!("{kind} of {bits} bits"))),
                    ));
                }
            };
            let endianness = get("endianness").and_then(Value::as_str).unwrap_or("");
            let big_endian = match endianness {
                "little" => false,
                "big" => true,
                "not applicable" if data_type.bytes() == 1 => false,
                _ => {
                    return Err(bad(
                        path,
                        "endianness",
                        "`little` or `big` (`not applicable` for 8 bits)",
                        get("endianness"),
                    ));
                }
            };
            let scale: Vec<f64> = match get("scale_factors") {
                None => vec![1.0; channels.len()],
                Some(Value::Array(a)) if a.iter().all(|v| v.as_f64().is_some_and(f64::is_finite)) => {
                    let s: Vec<f64> = a.iter().filter_map(Value::as_f64).collect();
                    if s.len() == channels.len() {
                        s
                    } else if s.len() == 1 {
                        vec![s[0]; channels.len()]
                    } else {
                        return Err(Error::Invalid {
                            location: Location::file(file),
                            message: format!(
                                "{path}: {} scale factors for {} channels; expected one per channel or one for all",
                                s.len(),
                                channels.len()
                            ),
                        });
                    }
                }
                v => return Err(bad(path, "scale_factors", "an array of finite numbers", v)),
            };
            let mut roles = Vec::new();
            for (k, (c, u)) in channels.iter().zip(&units).enumerate() {
                let axis = |prefixes: &[&str]| {
                    prefixes.iter().find_map(|p| {
                        c.strip_prefix(p).and_then(|a| match a {
                            "x" => Some(0),
                            "y" => Some(1),
                            "z" => Some(2),
                            _ => None,
                        })
                    })
                };
                let at = format!("{path}.units[{k}]");
                let role = if c == "time" {
                    Role::Time(TimeUnit::parse(u).ok_or_else(|| {
                        Error::unknown(
                            "time unit",
                            u,
                            TIME_UNITS,
                            Some(Location::file(format!("{file} ({at})"))),
                        )
                    })?)
                } else if let Some(a) = axis(&["rotation_", "gyroscope_", "gyro_"]) {
                    let unit = GyroUnit::parse(u).ok_or_else(|| {
                        Error::unknown(
                            "gyroscope unit",
                            u,
                            ["deg/s", "rad/s"],
                            Some(Location::file(format!("{file} ({at})"))),
                        )
                    })?;
                    if gyro_unit.is_some_and(|g| g != unit) {
                        return Err(Error::Invalid {
                            location: Location::file(file),
                            message: format!("{at}: gyroscope axes in different units"),
                        });
                    }
                    gyro_unit = Some(unit);
                    Role::Gyro(a, scale[k] * unit.to_rad_per_s())
                } else if let Some(a) = axis(&["acceleration_", "accelerometer_", "acc_"]) {
                    let unit = AccUnit::parse(u).ok_or_else(|| {
                        Error::unknown(
                            "accelerometer unit",
                            u,
                            ["g", "m/s/s", "m/s^2"],
                            Some(Location::file(format!("{file} ({at})"))),
                        )
                    })?;
                    if acc_unit.is_some_and(|g| g != unit) {
                        return Err(Error::Invalid {
                            location: Location::file(file),
                            message: format!("{at}: accelerometer axes in different units"),
                        });
                    }
                    acc_unit = Some(unit);
                    Role::Acc(a, scale[k] * unit.to_m_per_s2())
                } else if c == "quality" {
                    Role::Quality
                } else {
                    ignored.push(c.clone());
                    Role::Ignored
                };
                roles.push(role);
            }
            binaries.push(Binary {
                path: dir.join(name),
                data_type,
                big_endian,
                channels,
                scale,
                roles,
            });
        }
        let rows = rows.unwrap_or(0);
        // Every role once.
        let mut seen: Vec<String> = Vec::new();
        for b in &binaries {
            for (c, r) in b.channels.iter().zip(&b.roles) {
                let key = match r {
                    Role::Time(_) => "time".to_string(),
                    Role::Gyro(a, _) => format!("gyroscope axis {a}"),
                    Role::Acc(a, _) => format!("accelerometer axis {a}"),
                    Role::Quality => "quality".into(),
                    Role::Ignored => continue,
                };
                if seen.contains(&key) {
                    return Err(Error::Invalid {
                        location: Location::file(file),
                        message: format!("channel `{c}`: {key} given twice"),
                    });
                }
                seen.push(key);
            }
        }
        let has = |k: &str| seen.iter().any(|s| s == k);
        if !has("time") {
            return Err(Error::Invalid {
                location: Location::file(file),
                message: "no `time` channel; expected one".into(),
            });
        }
        for a in 0..3 {
            if !has(&format!("gyroscope axis {a}")) {
                return Err(Error::Invalid {
                    location: Location::file(file),
                    message: format!(
                        "no gyroscope channel for axis {} (rotation_{0}, gyroscope_{0} or gyro_{0}); expected all three",
                        ["x", "y", "z"][a]
                    ),
                });
            }
        }
        let n_acc = (0..3).filter(|a| has(&format!("accelerometer axis {a}"))).count();
        if n_acc != 0 && n_acc != 3 {
            return Err(Error::Invalid {
                location: Location::file(file),
                message: "expected all three accelerometer axes or none".into(),
            });
        }
        // Byte counts, before reading.
        for b in &binaries {
            let expected = rows * b.row_bytes() as u64;
            let actual = std::fs::metadata(&b.path).map_err(|e| Error::io(&b.path, e))?.len();
            if actual < expected {
                let row_bytes = b.row_bytes() as u64;
                return Err(Error::Invalid {
                    location: Location::file(b.path.display().to_string()),
                    message: format!(
                        "truncated: the file ends at byte offset {actual}, inside row {} of {rows} (0-based); the metadata \
                         {file} says {rows} rows × {} channels × {} bytes ({}) = {expected} bytes",
                        actual / row_bytes.max(1),
                        b.channels.len(),
                        b.data_type.bytes(),
                        b.data_type.describe()
                    ),
                });
            }
            if actual > expected {
                return Err(Error::Invalid {
                    location: Location::file(b.path.display().to_string()),
                    message: format!(
                        "{actual} bytes, {} more than the metadata {file} describes ({rows} rows × {} channels × {} bytes ({}) \
                         = {expected}): wrong rows, bits or channels in the metadata?",
                        actual - expected,
                        b.channels.len(),
                        b.data_type.bytes(),
                        b.data_type.describe()
                    ),
                });
            }
        }
        let mut readers = Vec::new();
        for b in &binaries {
            let f = File::open(&b.path).map_err(|e| Error::io(&b.path, e))?;
            readers.push(BufReader::with_capacity(1 << 16, f));
        }
        let info = ImuInfo {
            source: file.to_string(),
            rows: Some(rows),
            has_accelerometer: n_acc == 3,
            has_quality: has("quality"),
            gyro_unit: gyro_unit.unwrap_or(GyroUnit::RadPerS),
            acc_unit,
            ignored_channels: ignored,
            start_iso8601: root.get("start_iso8601").and_then(Value::as_str).map(str::to_string),
        };
        let n = binaries.len();
        Ok(TsdfReader {
            info,
            binaries,
            readers,
            rows,
            row: 0,
            clock: 0.0,
            origin: None,
            buffers: vec![Vec::new(); n],
        })
    }

    /// The scale factors of every binary's channels, in metadata order (for reports).
    pub fn scale_factors(&self) -> Vec<(String, f64)> {
        self.binaries
            .iter()
            .flat_map(|b| b.channels.iter().cloned().zip(b.scale.iter().copied()))
            .collect()
    }
}

impl ImuSource for TsdfReader {
    fn info(&self) -> &ImuInfo {
        &self.info
    }

    fn next_chunk(&mut self, max_rows: usize) -> Result<Option<ImuChunk>> {
        let n = (self.rows - self.row).min(max_rows.max(1) as u64) as usize;
        if n == 0 {
            return Ok(None);
        }
        let mut chunk = ImuChunk {
            first_row: self.row,
            time_s: vec![0.0; n],
            gyro: vec![[0.0; 3]; n],
            acc: self.info.has_accelerometer.then(|| vec![[0.0; 3]; n]),
            quality: self.info.has_quality.then(|| vec![true; n]),
        };
        for (bi, b) in self.binaries.iter().enumerate() {
            let rb = b.row_bytes();
            let buf = &mut self.buffers[bi];
            buf.resize(n * rb, 0);
            self.readers[bi].read_exact(buf).map_err(|e| Error::Invalid {
                location: Location::file(b.path.display().to_string()),
                message: format!(
                    "reading rows {}..{} (bytes from offset {}): {e}; the file changed since it was opened?",
                    self.row,
                    self.row + n as u64,
                    self.row * rb as u64
                ),
            })?;
            let w = b.data_type.bytes();
            for r in 0..n {
                for (c, role) in b.roles.iter().enumerate() {
                    let off = r * rb + c * w;
                    let raw = b.data_type.decode(&buf[off..off + w], b.big_endian);
                    let v = raw * b.scale[c];
                    let located = |what: &str| Error::Invalid {
                        location: Location::file(b.path.display().to_string()),
                        message: format!(
                            "byte offset {} (row {}, channel `{}`): {what}",
                            (self.row + r as u64) * rb as u64 + (c * w) as u64,
                            self.row + r as u64,
                            b.channels[c]
                        ),
                    };
                    if !v.is_finite() && *role != Role::Ignored {
                        return Err(located(&format!("{raw} is not a finite number; expected a sample")));
                    }
                    match *role {
                        Role::Time(TimeUnit::Relative(s)) => chunk.time_s[r] = v * s,
                        Role::Time(TimeUnit::Delta(s)) => {
                            self.clock += v;
                            chunk.time_s[r] = self.clock * s;
                        }
                        Role::Time(TimeUnit::Absolute(s)) => {
                            let o = *self.origin.get_or_insert(v);
                            chunk.time_s[r] = (v - o) * s;
                        }
                        Role::Gyro(a, f) => chunk.gyro[r][a] = raw * f,
                        Role::Acc(a, f) => {
                            if let Some(acc) = chunk.acc.as_mut() {
                                acc[r][a] = raw * f;
                            }
                        }
                        Role::Quality => {
                            if v != 0.0 && v != 1.0 {
                                return Err(located(&format!("quality {v}; expected 1 (good) or 0 (bad)")));
                            }
                            if let Some(q) = chunk.quality.as_mut() {
                                q[r] = v == 1.0;
                            }
                        }
                        Role::Ignored => {}
                    }
                }
            }
        }
        self.row += n as u64;
        Ok(Some(chunk))
    }
}

/// Opens a wearable-sensor recording: an IMU CSV (a `.csv` file, read with `units` where its header does not
/// state them) or a TSDF recording (its metadata file, or its folder: [`metadata_path`]). With
/// [`UnitCheck::Plausibility`] the recording is refused at its end when its numbers contradict the declared
/// units ([`super::imu_units`]).
///
/// ```
/// use tremorplan::recording::imu::CsvUnits;
/// let dir = std::env::temp_dir().join(format!("tremorplan-open-imu-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let csv = dir.join("watch.csv");
/// std::fs::write(&csv, "time_s,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s\n0,0,0,0\n0.01,0,0,0\n").unwrap();
/// let check = tremorplan::recording::units::UnitCheck::Plausibility;
/// let source = tremorplan::recording::tsdf::open_imu(&csv, CsvUnits::default(), check).unwrap();
/// assert!(!source.info().has_accelerometer);
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn open_imu(path: &Path, units: super::imu::CsvUnits, check: UnitCheck) -> Result<Box<dyn ImuSource>> {
    let is_csv = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    let inner: Box<dyn ImuSource> = if is_csv {
        Box::new(super::imu::open_csv(path, units)?)
    } else {
        Box::new(TsdfReader::open(&metadata_path(path)?)?)
    };
    Ok(Box::new(UnitCheckedSource::new(inner, check)))
}

/// The metadata file of a TSDF recording given as a file or a folder: a folder must hold exactly one
/// `*meta.json` (ParaDigMa's `imu_meta.json`, the tsdf package's `*_meta.json`).
pub fn metadata_path(path: &Path) -> Result<PathBuf> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    let mut metas: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| Error::io(path, e))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().ends_with("meta.json"))
        })
        .collect();
    metas.sort();
    match metas.len() {
        1 => Ok(metas.remove(0)),
        0 => Err(Error::Invalid {
            location: Location::file(path.display().to_string()),
            message: "no TSDF metadata (*meta.json) in this folder".into(),
        }),
        _ => Err(Error::Invalid {
            location: Location::file(path.display().to_string()),
            message: format!(
                "{} TSDF metadata files ({}); name one",
                metas.len(),
                metas
                    .iter()
                    .map(|p| p.file_name().unwrap_or_default().to_string_lossy().into_owned())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }),
    }
}
