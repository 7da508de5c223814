//! `read_recording(path, ...)`: every recording format `tremorplan infer` reads.

use std::path::{Path, PathBuf};

use pyo3::prelude::*;
use pyo3::types::PyDict;
use tremorplan::Dof;
use tremorplan::error::{Error, Location};
use tremorplan::recording::read::{SUMMARY_HEADER, read_recording_with, read_summary};
use tremorplan::recording::units::UnitCheck;
use tremorplan::recording::{AngleUnit, Channel, Coordinate, DofSummary, Quantity, Recording, TremorSummary, Unit};

use crate::{array, to_py, usage};

/// `units`: `deg` or `rad` (the CLI's `--units`).
pub fn angle_unit(units: &str) -> PyResult<AngleUnit> {
    match units {
        "deg" => Ok(AngleUnit::Degree),
        "rad" => Ok(AngleUnit::Radian),
        other => Err(to_py(Error::unknown("unit", other, ["deg", "rad"], None))),
    }
}

/// True if a CSV file's first non-comment line is the summary header (as `tremorplan infer` decides).
pub fn is_summary(path: &Path) -> tremorplan::Result<bool> {
    if !path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
        return Ok(false);
    }
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let header = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'));
    Ok(header.is_some_and(|h| h.split(',').map(str::trim).eq(SUMMARY_HEADER)))
}

/// A recording read from a file, or a summary.
pub enum Read {
    /// A time series.
    Series(Recording),
    /// A per-DOF summary.
    Summary(TremorSummary),
}

/// Reads any recording file the CLI's `infer` reads.
pub fn read(path: &Path, unit: AngleUnit, check: UnitCheck) -> tremorplan::Result<Read> {
    if is_summary(path)? {
        return read_summary(path).map(Read::Summary);
    }
    read_recording_with(path, unit, check).map(Read::Series)
}

/// A recording as the dict the Python layer wraps: `kind` `recording`, `source`, `time_s` (n,),
/// `channels` (names), `samples` (n, channels; rad), `sample_rate_hz`, `ignored_columns`.
pub fn series_dict<'py>(py: Python<'py>, r: &Recording) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let (n, c) = (r.len(), r.channels().len());
    let mut samples = Vec::with_capacity(n * c);
    for i in 0..n {
        samples.extend(r.channels().iter().map(|ch| ch.samples[i]));
    }
    d.set_item("kind", "recording")?;
    d.set_item("source", r.source())?;
    d.set_item("time_s", array(py, r.time_s().to_vec(), &[n])?)?;
    d.set_item(
        "channels",
        r.channels().iter().map(|ch| ch.quantity.name()).collect::<Vec<_>>(),
    )?;
    d.set_item("samples", array(py, samples, &[n, c])?)?;
    d.set_item("sample_rate_hz", r.sample_rate_hz())?;
    d.set_item("ignored_columns", r.ignored_columns().to_vec())?;
    Ok(d)
}

/// A summary as the dict the Python layer wraps: `kind` `summary`, `source`, `dofs`, `rms_rad`, `peak_hz`.
pub fn summary_dict<'py>(py: Python<'py>, s: &TremorSummary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = s.dofs.len();
    d.set_item("kind", "summary")?;
    d.set_item("source", &s.source)?;
    d.set_item("dofs", s.dofs.iter().map(|x| x.dof.name()).collect::<Vec<_>>())?;
    d.set_item("rms_rad", array(py, s.dofs.iter().map(|x| x.rms_rad).collect(), &[n])?)?;
    d.set_item("peak_hz", array(py, s.dofs.iter().map(|x| x.peak_hz).collect(), &[n])?)?;
    Ok(d)
}

/// A recording or summary rebuilt from its dict (one the user made, or `read_recording`'s), checked as a
/// file is (`Recording::new`; a summary's RMS ≥ 0 and peak > 0).
pub fn from_dict(d: &Bound<'_, PyDict>) -> PyResult<Read> {
    let get = |k: &str| -> PyResult<Bound<'_, PyAny>> {
        d.get_item(k)?
            .ok_or_else(|| usage("recording", format!("a recording dict needs the key `{k}`")))
    };
    let kind: String = get("kind")?.extract()?;
    let source: String = get("source")?.extract()?;
    let here = || Location::file(source.clone());
    match kind.as_str() {
        "recording" => {
            let time_s: Vec<f64> = get("time_s")?.extract()?;
            let names: Vec<String> = get("channels")?.extract()?;
            let rows: Vec<Vec<f64>> = get("samples")?.extract()?;
            let mut channels = Vec::with_capacity(names.len());
            for (k, name) in names.iter().enumerate() {
                let quantity = match Dof::parse(name, None) {
                    Ok(dof) => Quantity::Dof(dof),
                    Err(_) => match Coordinate::from_label(name) {
                        Some(c) => Quantity::Coordinate(c),
                        None => {
                            return Err(to_py(Error::Invalid {
                                location: here(),
                                message: format!(
                                    "channel `{name}` is neither a DOF ({}) nor a MoBL-ARMS coordinate ({})",
                                    tremorplan::dof::DOF_NAMES.join(", "),
                                    tremorplan::recording::COORDINATE_NAMES.join(", ")
                                ),
                            }));
                        }
                    },
                };
                let samples = rows
                    .iter()
                    .map(|r| {
                        r.get(k).copied().ok_or_else(|| {
                            usage(
                                "recording",
                                format!("every row of `samples` needs {} values", names.len()),
                            )
                        })
                    })
                    .collect::<PyResult<Vec<f64>>>()?;
                channels.push(Channel {
                    quantity,
                    unit: Unit::Radian,
                    samples,
                });
            }
            Recording::new(source.clone(), time_s, channels)
                .map(Read::Series)
                .map_err(to_py)
        }
        "summary" => {
            let dofs: Vec<String> = get("dofs")?.extract()?;
            let rms: Vec<f64> = get("rms_rad")?.extract()?;
            let peak: Vec<f64> = get("peak_hz")?.extract()?;
            if rms.len() != dofs.len() || peak.len() != dofs.len() {
                return Err(usage(
                    "recording",
                    "a summary needs one rms_rad and one peak_hz per DOF",
                ));
            }
            let mut rows: Vec<DofSummary> = Vec::new();
            for ((name, rms_rad), peak_hz) in dofs.iter().zip(rms).zip(peak) {
                let dof = Dof::parse(name, Some(here())).map_err(to_py)?;
                if rows.iter().any(|r| r.dof == dof) {
                    return Err(to_py(Error::Invalid {
                        location: here(),
                        message: format!("DOF `{name}` given twice"),
                    }));
                }
                if !(rms_rad.is_finite() && rms_rad >= 0.0 && peak_hz.is_finite() && peak_hz > 0.0) {
                    return Err(to_py(Error::Invalid {
                        location: here(),
                        message: format!(
                            "DOF `{name}`: expected a finite RMS ≥ 0 and a peak frequency > 0, found {rms_rad} rad and {peak_hz} Hz"
                        ),
                    }));
                }
                rows.push(DofSummary { dof, rms_rad, peak_hz });
            }
            if rows.is_empty() {
                return Err(to_py(Error::Invalid {
                    location: here(),
                    message: "a summary needs at least one DOF".into(),
                }));
            }
            Ok(Read::Summary(TremorSummary { source, dofs: rows }))
        }
        other => Err(usage(
            "recording",
            format!("expected kind `recording` or `summary`, found `{other}`"),
        )),
    }
}

/// Reads a recording file; see `tremorplan.read_recording`.
#[pyfunction]
#[pyo3(name = "_read_recording", signature = (path, units, trust_units, dh))]
pub fn read_recording<'py>(
    py: Python<'py>,
    path: PathBuf,
    units: &str,
    trust_units: bool,
    dh: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let unit = angle_unit(units)?;
    let check = UnitCheck::from_trust_units(trust_units);
    let read = py
        .detach(|| -> tremorplan::Result<Read> {
            match read(&path, unit, check)? {
                Read::Series(r) if dh => Ok(Read::Series(r.to_dh()?)),
                other => Ok(other),
            }
        })
        .map_err(to_py)?;
    match read {
        Read::Series(r) => series_dict(py, &r),
        Read::Summary(s) => summary_dict(py, &s),
    }
}
