//! The `[[device]]` entries of a spec: one descriptor per kind (its name, its keys and its parser), in the
//! shape of ripgrep's `FLAGS` table, and each kind's parser from located keys to the domain types of
//! [`crate::plan::devices`] and [`crate::plan::reduction`]. Keys a kind does not list are refused, so a new kind
//! cannot inherit another's keys: it needs its own row here.

use std::collections::BTreeMap;

use nalgebra::Vector3;
use toml::Spanned;

use super::keys::{Ctx, Keys, OneOrMany, RawTable};
use crate::dof::{DOF_NAMES, Dof, MUSCLE_NAMES, N_MUSCLES};
use crate::error::{Error, Result};
use crate::kinematics::Segment;
use crate::plan::device::{DeviceConfig, DeviceSpec};
use crate::plan::devices::Variable;
use crate::plan::devices::absorber::{self, Absorber};
use crate::plan::devices::gyroscope::{self, Gyroscope};
use crate::plan::devices::joint::{self, JointImpedance, JointKind};
use crate::plan::devices::mass::{self, Mass};
use crate::plan::kind::DeviceKind;
use crate::plan::limits::{MAX_DAMPING, MAX_DOSE_U, MAX_MASS_KG, MAX_RADIUS_OF_GYRATION_M, MAX_STIFFNESS};
use crate::plan::reduction::DriveReduction;

/// How a kind is written in a spec: its name, the keys it accepts besides `kind` and `name`, and its parser
/// (which returns the configuration and the device's default name).
pub struct DeviceSyntax {
    /// The kind.
    pub kind: DeviceKind,
    /// The keys it accepts (besides `kind` and `name`), in the order messages list them.
    pub keys: &'static [&'static str],
    /// Reads an entry's keys into the kind's configuration and a default name.
    pub parse: fn(&Keys) -> Result<(DeviceConfig, String)>,
}

/// Every kind a spec can name, in the order messages list them: the one registry of `[[device]]` syntax.
pub const DEVICE_SYNTAX: &[DeviceSyntax] = &[
    DeviceSyntax {
        kind: DeviceKind::Damping,
        keys: JOINT_KEYS,
        parse: |k| parse_joint(k, JointKind::Damping).map(|(d, n)| (DeviceConfig::Damping(d), n)),
    },
    DeviceSyntax {
        kind: DeviceKind::Stiffness,
        keys: JOINT_KEYS,
        parse: |k| parse_joint(k, JointKind::Stiffness).map(|(d, n)| (DeviceConfig::Stiffness(d), n)),
    },
    DeviceSyntax {
        kind: DeviceKind::Mass,
        keys: MASS_KEYS,
        parse: |k| parse_mass(k).map(|(d, n)| (DeviceConfig::Mass(d), n)),
    },
    DeviceSyntax {
        kind: DeviceKind::Absorber,
        keys: ABSORBER_KEYS,
        parse: |k| parse_absorber(k).map(|(d, n)| (DeviceConfig::Absorber(d), n)),
    },
    DeviceSyntax {
        kind: DeviceKind::Gyroscope,
        keys: GYROSCOPE_KEYS,
        parse: |k| parse_gyroscope(k).map(|(d, n)| (DeviceConfig::Gyroscope(d), n)),
    },
    DeviceSyntax {
        kind: DeviceKind::Botulinum,
        keys: BOTULINUM_KEYS,
        parse: |k| parse_drive_reduction(k, true).map(|(d, n)| (DeviceConfig::Botulinum(d), n)),
    },
    DeviceSyntax {
        kind: DeviceKind::Stimulation,
        keys: STIMULATION_KEYS,
        parse: |k| parse_drive_reduction(k, false).map(|(d, n)| (DeviceConfig::Stimulation(d), n)),
    },
];

/// The syntax of a kind.
///
/// ```
/// use tremorplan::plan::kind::DeviceKind;
/// use tremorplan::plan::spec::devices::syntax;
/// assert!(syntax(DeviceKind::Gyroscope).keys.contains(&"spin_rpm"));
/// assert!(!syntax(DeviceKind::Stimulation).keys.contains(&"session_cap_u"));
/// ```
pub fn syntax(kind: DeviceKind) -> &'static DeviceSyntax {
    DEVICE_SYNTAX
        .iter()
        .find(|s| s.kind == kind)
        .unwrap_or_else(|| unreachable!("every kind has a row in DEVICE_SYNTAX (checked by tests/it/devices.rs)"))
}

fn kind_names() -> Vec<&'static str> {
    DEVICE_SYNTAX.iter().map(|s| s.kind.name()).collect()
}

pub(crate) fn parse_device(ctx: &Ctx, d: &Spanned<RawTable>) -> Result<DeviceSpec> {
    let location = ctx.loc(d);
    let table = d.get_ref();
    let field = |key: &str| table.iter().find(|(k, _)| k.get_ref() == key).map(|(_, v)| v);
    let kind_v = field("kind").ok_or_else(|| Error::Invalid {
        location: location.clone(),
        message: format!("a device needs `kind` (one of {})", kind_names().join(", ")),
    })?;
    let kind_text = kind_v.get_ref().as_str().ok_or_else(|| Error::Parse {
        location: ctx.loc(kind_v),
        expected: "`kind` to be a device kind name".into(),
        found: format!("`{}`", kind_v.get_ref()),
    })?;
    let syntax = DEVICE_SYNTAX
        .iter()
        .find(|s| s.kind.name() == kind_text)
        .ok_or_else(|| Error::unknown("device kind", kind_text, kind_names(), Some(ctx.loc(kind_v))))?;
    let keys = Keys::new(ctx, table, syntax.kind.name(), syntax.keys, location.clone())?;
    let (config, default_name) = (syntax.parse)(&keys)?;
    let name = match field("name") {
        Some(n) => n
            .get_ref()
            .as_str()
            .ok_or_else(|| Error::Parse {
                location: ctx.loc(n),
                expected: "`name` to be text".into(),
                found: format!("`{}`", n.get_ref()),
            })?
            .to_string(),
        None => default_name,
    };
    Ok(DeviceSpec { name, location, config })
}

/// The keys of a damping or stiffness device (besides `kind` and `name`).
const JOINT_KEYS: &[&str] = &["dof", "shape", "min", "max", "cost", "value"];

/// The keys of a mass device (besides `kind` and `name`).
const MASS_KEYS: &[&str] = &[
    "segment",
    "distance_m",
    "radius_of_gyration_m",
    "min",
    "max",
    "cost",
    "value",
];

/// The keys of an absorber (besides `kind` and `name`).
const ABSORBER_KEYS: &[&str] = &[
    "segment",
    "distance_m",
    "axis",
    "mass_kg",
    "tuning_hz",
    "damping_ratio",
    "housing_mass_kg",
];

/// The keys of a gyroscope (besides `kind` and `name`).
const GYROSCOPE_KEYS: &[&str] = &[
    "segment",
    "distance_m",
    "spin_axis",
    "mass_kg",
    "radius_m",
    "spin_inertia_kg_m2",
    "transverse_inertia_kg_m2",
    "housing_mass_kg",
    "spin_rpm",
];

/// The keys of a botulinum device (besides `kind` and `name`).
const BOTULINUM_KEYS: &[&str] = &[
    "muscles",
    "max_reduction",
    "max_muscles",
    "session_cap_u",
    "muscle_cap_u",
    "kappa_u",
    "min_strength",
    "min_strength_extension",
    "reductions",
    "min_reductions",
    "min_dose_u",
    "dose_step_u",
];

/// The keys of a stimulation device (besides `kind` and `name`).
const STIMULATION_KEYS: &[&str] = &[
    "muscles",
    "max_reduction",
    "max_muscles",
    "reductions",
    "min_reductions",
];

fn parse_joint(keys: &Keys, kind: JointKind) -> Result<(JointImpedance, String)> {
    let dof_s = keys.require::<OneOrMany>("dof", "a DOF name or a list of them", "one DOF or a list")?;
    let mut dofs = Vec::new();
    for name in dof_s.get_ref().items() {
        let d = Dof::parse(&name, Some(keys.loc(&dof_s)))?;
        if dofs.contains(&d.index()) {
            return Err(keys.invalid(&dof_s, format!("DOF {name} is listed twice")));
        }
        dofs.push(d.index());
    }
    if dofs.is_empty() {
        return Err(keys.invalid(&dof_s, "at least one DOF is needed"));
    }
    let shape = match keys.get::<Vec<Vec<f64>>>("shape", "a square matrix of numbers")? {
        Some(s) => check_shape(keys, &s, dofs.len())?,
        None => (0..dofs.len())
            .map(|i| (0..dofs.len()).map(|j| f64::from(u8::from(i == j))).collect())
            .collect(),
    };
    let limit = match kind {
        JointKind::Damping => MAX_DAMPING,
        JointKind::Stiffness => MAX_STIFFNESS,
    };
    let magnitude = magnitude_variable(keys, joint::magnitude_template(kind, 0.0, 0.0), limit)?;
    let names: Vec<&str> = dofs.iter().map(|&i| DOF_NAMES[i]).collect();
    let name = format!("{} on {}", kind.name(), names.join("+"));
    Ok((
        JointImpedance {
            kind,
            dofs,
            shape,
            magnitude,
        },
        name,
    ))
}

/// Reads `min`, `max`, `cost` and `value` of a single-magnitude device (damping, stiffness, mass): finite,
/// non-negative, `max` at most the kind's plausible `limit`.
fn magnitude_variable(keys: &Keys, template: Variable, limit: f64) -> Result<Variable> {
    let kind = keys.kind();
    let max_s = keys.get::<f64>("max", "a number")?.ok_or_else(|| Error::Invalid {
        location: keys.location.clone(),
        message: format!("a {kind} device needs `max` (its upper bound)"),
    })?;
    let max = *max_s.get_ref();
    let min = keys.get::<f64>("min", "a number")?.map(|m| *m.get_ref()).unwrap_or(0.0);
    if !(min.is_finite() && max.is_finite()) || min < 0.0 || max < 0.0 {
        return Err(keys.invalid(
            &max_s,
            format!("bounds must be finite and non-negative, found min = {min}, max = {max}"),
        ));
    }
    if max > limit {
        return Err(keys.invalid(
            &max_s,
            format!(
                "max = {} {} is beyond a plausible {kind} device (at most {limit} {}; see interventions/README.md)",
                crate::output::fmt_num(max),
                template.unit,
                template.unit
            ),
        ));
    }
    if min > max {
        return Err(keys.invalid(&max_s, format!("bounds reversed: min = {min} > max = {max}")));
    }
    let value = match keys.get::<f64>("value", "a number")? {
        Some(v) => {
            let x = *v.get_ref();
            if !(x.is_finite() && x >= min && x <= max) {
                return Err(keys.invalid(
                    &v,
                    format!("value must lie within the bounds [{min}, {max}], found {x}"),
                ));
            }
            Some(x)
        }
        None => None,
    };
    let cost = match keys.get::<f64>("cost", "a number")? {
        Some(c) => {
            let x = *c.get_ref();
            if !(x.is_finite() && (0.0..=1e6).contains(&x)) {
                return Err(keys.invalid(
                    &c,
                    format!("cost must lie in [0, 1e6] (objective units per unit of the device), found {x}"),
                ));
            }
            x
        }
        None => 0.0,
    };
    Ok(Variable {
        min,
        max,
        cost,
        value,
        ..template
    })
}

/// Checks a device's `shape`: a k×k symmetric positive semi-definite matrix of moderate entries.
fn check_shape(keys: &Keys, s: &Spanned<Vec<Vec<f64>>>, k: usize) -> Result<Vec<Vec<f64>>> {
    let m = s.get_ref();
    if m.len() != k || m.iter().any(|r| r.len() != k) {
        return Err(keys.invalid(
            s,
            format!("shape must be a {k}×{k} matrix (one row and column per listed DOF)"),
        ));
    }
    for i in 0..k {
        for j in 0..k {
            if !m[i][j].is_finite() || (m[i][j] - m[j][i]).abs() > 1e-12 * (1.0 + m[i][j].abs()) {
                return Err(keys.invalid(s, "shape must be symmetric with finite entries"));
            }
        }
    }
    let dm = nalgebra::DMatrix::from_fn(k, k, |i, j| m[i][j]);
    if dm.amax() > 1e6 {
        return Err(keys.invalid(
            s,
            "shape entries must be at most 1e6 in magnitude (the device's `max` scales them)",
        ));
    }
    let min_eig = nalgebra::SymmetricEigen::try_new(dm.clone(), f64::EPSILON, 10_000)
        .map(|e| e.eigenvalues.min())
        .ok_or_else(|| keys.invalid(s, "the eigenvalues of shape did not converge"))?;
    if min_eig < -1e-12 * dm.amax().max(1.0) {
        return Err(keys.invalid(
            s,
            format!("shape must be positive semidefinite (smallest eigenvalue {min_eig:.3e})"),
        ));
    }
    Ok(m.clone())
}

fn parse_mass(keys: &Keys) -> Result<(Mass, String)> {
    let mass = magnitude_variable(keys, mass::template(0.0, 0.0), MAX_MASS_KG)?;
    let (segment, distance_m) = segment_point(keys)?;
    let radius_of_gyration_m = match keys.get::<[f64; 3]>("radius_of_gyration_m", "three numbers (m)")? {
        Some(g) => {
            if g.get_ref()
                .iter()
                .any(|v| !(v.is_finite() && (0.0..=MAX_RADIUS_OF_GYRATION_M).contains(v)))
            {
                return Err(keys.invalid(
                    &g,
                    format!("radius_of_gyration_m must be three numbers in [0, {MAX_RADIUS_OF_GYRATION_M}] m"),
                ));
            }
            *g.get_ref()
        }
        None => [0.0; 3],
    };
    let name = format!("mass on {} at {distance_m} m", segment.name());
    Ok((
        Mass {
            segment,
            distance_m,
            radius_of_gyration_m,
            mass,
        },
        name,
    ))
}

/// Reads `segment` (required unless `default` is given) and `distance_m` (non-negative; whether it lies on
/// the segment is checked against the model's chain when the device is compiled).
fn segment_point(keys: &Keys) -> Result<(Segment, f64)> {
    let seg_s = keys.require::<String>("segment", "a segment name", "upper_arm, forearm or hand")?;
    let segment = Segment::parse(seg_s.get_ref()).map_err(|e| e.located(keys.loc(&seg_s)))?;
    let dist_s = keys.require::<f64>("distance_m", "a number (m)", "from the segment's proximal joint, m")?;
    let distance_m = *dist_s.get_ref();
    if !(distance_m.is_finite() && distance_m >= 0.0) {
        return Err(keys.invalid(&dist_s, format!("distance_m must be non-negative, found {distance_m}")));
    }
    Ok((segment, distance_m))
}

/// Reads a direction fixed in a segment's link frame: a unit vector `[x, y, z]` (|a| = 1 within 1e-6) or an
/// axis name (`x`, `y`, `z`, or the segment's `longitudinal`, `sagittal`, `transverse`). Returns the unit
/// vector and how to name it.
fn direction(keys: &Keys, key: &str, segment: Segment) -> Result<(Vector3<f64>, String)> {
    let raw = keys.require::<toml::Value>(
        key,
        "a unit vector or an axis name",
        "a unit vector [x, y, z] in the segment's frame, or x, y, z, longitudinal, sagittal, transverse",
    )?;
    let names = segment.axis_names();
    match raw.get_ref() {
        toml::Value::String(name) => {
            let k = ["x", "y", "z"]
                .iter()
                .position(|a| a == name)
                .or_else(|| names.iter().position(|a| a == name))
                .ok_or_else(|| {
                    Error::unknown(
                        "axis",
                        name,
                        ["x", "y", "z"].iter().chain(names.iter()),
                        Some(keys.loc(&raw)),
                    )
                })?;
            let mut v = Vector3::zeros();
            v[k] = 1.0;
            Ok((v, format!("{} ({})", ["x", "y", "z"][k], names[k])))
        }
        _ => {
            let v: [f64; 3] = raw.get_ref().clone().try_into().map_err(|_| Error::Parse {
                location: keys.loc(&raw),
                expected: format!("`{key}` as a unit vector [x, y, z] or an axis name"),
                found: format!("`{}`", raw.get_ref()),
            })?;
            let a = Vector3::from(v);
            let norm = a.norm();
            if !(norm.is_finite() && (norm - 1.0).abs() <= 1e-6) {
                return Err(keys.invalid(
                    &raw,
                    format!("{key} must be a unit vector (|a| = 1 within 1e-6), found |a| = {norm}"),
                ));
            }
            Ok((a, format!("[{}, {}, {}]", v[0], v[1], v[2])))
        }
    }
}

fn parse_absorber(keys: &Keys) -> Result<(Absorber, String)> {
    let (segment, distance_m) = segment_point(keys)?;
    let (axis, axis_label) = direction(keys, "axis", segment)?;
    let mass = keys.variable("mass_kg", absorber::mass_template(0.0, 0.0), (0.0, MAX_MASS_KG), None)?;
    let tuning = keys.variable(
        "tuning_hz",
        absorber::tuning_template(0.0, 0.0),
        absorber::TUNING_RANGE_HZ,
        None,
    )?;
    let damping_ratio = keys.variable(
        "damping_ratio",
        absorber::ratio_template(0.0, 0.0),
        absorber::DAMPING_RATIO_RANGE,
        None,
    )?;
    let housing_mass_kg = match keys.get::<f64>("housing_mass_kg", "a number (kg)")? {
        Some(h) if h.get_ref().is_finite() && (0.0..=MAX_MASS_KG).contains(h.get_ref()) => *h.get_ref(),
        Some(h) => {
            return Err(keys.invalid(
                &h,
                format!(
                    "housing_mass_kg must lie in [0, {MAX_MASS_KG}] kg, found {}",
                    h.get_ref()
                ),
            ));
        }
        None => 0.0,
    };
    let name = format!("absorber on {} at {distance_m} m", segment.name());
    Ok((
        Absorber {
            segment,
            distance_m,
            axis,
            axis_label,
            mass,
            tuning,
            damping_ratio,
            housing_mass_kg,
        },
        name,
    ))
}

fn parse_gyroscope(keys: &Keys) -> Result<(Gyroscope, String)> {
    let segment = match keys.get::<String>("segment", "a segment name")? {
        Some(s) => Segment::parse(s.get_ref()).map_err(|e| e.located(keys.loc(&s)))?,
        None => Segment::Hand,
    };
    let dist = keys.require::<f64>(
        "distance_m",
        "a number (m)",
        "of its centre from the segment's proximal joint",
    )?;
    let distance_m = *dist.get_ref();
    if !(distance_m.is_finite() && distance_m >= 0.0) {
        return Err(keys.invalid(&dist, format!("distance_m must be non-negative, found {distance_m}")));
    }
    let (spin_axis, axis_label) = direction(keys, "spin_axis", segment)?;
    let positive = |key: &str, max: f64, unit: &str| -> Result<Option<f64>> {
        match keys.get::<f64>(key, "a number")? {
            Some(v) if v.get_ref().is_finite() && *v.get_ref() > 0.0 && *v.get_ref() <= max => Ok(Some(*v.get_ref())),
            Some(v) => Err(keys.invalid(
                &v,
                format!("{key} must lie in (0, {max}] {unit}, found {}", v.get_ref()),
            )),
            None => Ok(None),
        }
    };
    let mass_kg = positive("mass_kg", MAX_MASS_KG, "kg")?.ok_or_else(|| Error::Invalid {
        location: keys.location.clone(),
        message: "a gyroscope device needs `mass_kg` (the flywheel's mass)".into(),
    })?;
    let spin_inertia_kg_m2 = match (
        positive("spin_inertia_kg_m2", 1.0, "kg·m²")?,
        positive("radius_m", 0.5, "m")?,
    ) {
        (Some(j), None) => j,
        // A uniform disk.
        (None, Some(r)) => 0.5 * mass_kg * r * r,
        _ => return Err(Error::Invalid {
            location: keys.location.clone(),
            message:
                "a gyroscope device needs exactly one of `spin_inertia_kg_m2` and `radius_m` (a uniform disk: ½ m r²)"
                    .into(),
        }),
    };
    let transverse_inertia_kg_m2 =
        positive("transverse_inertia_kg_m2", 1.0, "kg·m²")?.unwrap_or(0.5 * spin_inertia_kg_m2);
    let housing_mass_kg = match keys.get::<f64>("housing_mass_kg", "a number (kg)")? {
        Some(h) if h.get_ref().is_finite() && (0.0..=MAX_MASS_KG).contains(h.get_ref()) => *h.get_ref(),
        Some(h) => {
            return Err(keys.invalid(
                &h,
                format!(
                    "housing_mass_kg must lie in [0, {MAX_MASS_KG}] kg, found {}",
                    h.get_ref()
                ),
            ));
        }
        None => 0.0,
    };
    let spin = keys.variable(
        "spin_rpm",
        gyroscope::spin_template(0.0, 0.0),
        (0.0, gyroscope::MAX_SPIN_RPM),
        None,
    )?;
    let name = format!("gyroscope on {} at {distance_m} m", segment.name());
    Ok((
        Gyroscope {
            segment,
            distance_m,
            spin_axis,
            axis_label,
            mass_kg,
            spin_inertia_kg_m2,
            transverse_inertia_kg_m2,
            housing_mass_kg,
            spin,
        },
        name,
    ))
}

fn parse_drive_reduction(keys: &Keys, botulinum: bool) -> Result<(DriveReduction, String)> {
    let kind = keys.kind();
    let muscles_s = keys
        .get::<OneOrMany>("muscles", "muscle names or \"all\"")?
        .ok_or_else(|| Error::Invalid {
            location: keys.location.clone(),
            message: format!("a {kind} device needs `muscles` (names, or \"all\")"),
        })?;
    let muscles = muscle_list(keys, &muscles_s)?;
    let frac = |key: &str, default: f64| -> Result<f64> {
        match keys.get::<f64>(key, "a number")? {
            Some(s) => {
                let x = *s.get_ref();
                if !(x.is_finite() && (0.0..=1.0).contains(&x)) {
                    return Err(keys.invalid(&s, format!("{key} must be a fraction in [0, 1], found {x}")));
                }
                Ok(x)
            }
            None => Ok(default),
        }
    };
    let max_reduction = frac("max_reduction", if botulinum { 0.8 } else { 0.5 })?;
    let max_muscles = match keys.get::<i64>("max_muscles", "an integer")? {
        Some(k) if *k.get_ref() >= 1 => Some(*k.get_ref() as usize),
        Some(k) => return Err(keys.invalid(&k, "max_muscles must be at least 1")),
        None => None,
    };
    let session_cap_u = match keys.get::<f64>("session_cap_u", "a number (U)")? {
        Some(c) if c.get_ref().is_finite() && (0.0..=MAX_DOSE_U).contains(c.get_ref()) => Some(*c.get_ref()),
        Some(c) => {
            return Err(keys.invalid(
                &c,
                format!("session_cap_u must lie in [0, {MAX_DOSE_U}] U, found {}", c.get_ref()),
            ));
        }
        None => None,
    };
    let muscle_cap_u = muscle_map(keys, "muscle_cap_u")?;
    let kappa_u = muscle_map(keys, "kappa_u")?;
    let min_strength = frac("min_strength", 0.5)?;
    let min_strength_extension = frac("min_strength_extension", 0.7)?;
    let per_muscle = |key: &str| -> Result<BTreeMap<usize, f64>> {
        let mut out = BTreeMap::new();
        if let Some(m) = keys.get::<BTreeMap<String, f64>>(key, "a table of muscle = fraction")? {
            for (name, v) in m.get_ref() {
                let j = crate::dof::muscle_index(name, Some(keys.loc(&m)))?;
                if !muscles.contains(&j) {
                    return Err(keys.invalid(&m, format!("{name} is not among this device's candidate muscles")));
                }
                if !(v.is_finite() && (0.0..=max_reduction).contains(v)) {
                    return Err(keys.invalid(
                        &m,
                        format!("reduction of {name} must lie in [0, max_reduction = {max_reduction}], found {v}"),
                    ));
                }
                if out.insert(j, *v).is_some() {
                    return Err(keys.invalid(&m, format!("{key} names {} twice", MUSCLE_NAMES[j])));
                }
            }
        }
        Ok(out)
    };
    let reductions = per_muscle("reductions")?;
    let min_reductions = per_muscle("min_reductions")?;
    if let (Some(k), Some(ks)) = (max_muscles, keys.get::<i64>("max_muscles", "an integer")?) {
        if min_reductions.len() > k {
            return Err(keys.invalid(
                &ks,
                format!(
                    "max_muscles = {k} but {} muscles have min_reductions",
                    min_reductions.len()
                ),
            ));
        }
    }
    let dose_key = |key: &str, positive: bool| -> Result<Option<f64>> {
        match keys.get::<f64>(key, "a number (U)")? {
            Some(v) => {
                let x = *v.get_ref();
                let ok = x.is_finite() && x <= MAX_DOSE_U && if positive { x > 0.0 } else { x >= 0.0 };
                if !ok {
                    let range = if positive { "(0" } else { "[0" };
                    return Err(keys.invalid(&v, format!("{key} must lie in {range}, {MAX_DOSE_U}] U, found {x}")));
                }
                Ok(Some(x))
            }
            None => Ok(None),
        }
    };
    let min_dose_u = dose_key("min_dose_u", false)?;
    let dose_step_u = dose_key("dose_step_u", true)?;
    let name = format!("{kind} ({} candidate muscles)", muscles.len());
    Ok((
        DriveReduction {
            botulinum,
            muscles,
            max_reduction,
            max_muscles,
            session_cap_u,
            muscle_cap_u,
            kappa_u,
            min_strength,
            min_strength_extension,
            reductions,
            min_reductions,
            min_dose_u,
            dose_step_u,
        },
        name,
    ))
}

/// Parses muscle names, or `all`; a muscle listed twice is an error.
fn muscle_list(keys: &Keys, s: &Spanned<OneOrMany>) -> Result<Vec<usize>> {
    let items = s.get_ref().items();
    if items.len() == 1 && items[0] == "all" {
        return Ok((0..N_MUSCLES).collect());
    }
    let mut out = Vec::new();
    for name in items {
        let j = crate::dof::muscle_index(&name, Some(keys.loc(s)))?;
        if out.contains(&j) {
            return Err(keys.invalid(s, format!("muscle {} is listed twice", MUSCLE_NAMES[j])));
        }
        out.push(j);
    }
    if out.is_empty() {
        return Err(keys.invalid(s, "at least one muscle is needed"));
    }
    Ok(out)
}

fn muscle_map(keys: &Keys, key: &str) -> Result<BTreeMap<usize, f64>> {
    let mut out = BTreeMap::new();
    let Some(s) = keys.get::<BTreeMap<String, f64>>(key, "a table of muscle = number")? else {
        return Ok(out);
    };
    for (name, v) in s.get_ref() {
        let j = crate::dof::muscle_index(name, Some(keys.loc(&s)))?;
        if !(v.is_finite() && *v > 0.0 && *v <= MAX_DOSE_U) {
            return Err(keys.invalid(
                &s,
                format!("{key} for {name} must be positive and at most {MAX_DOSE_U} U, found {v}"),
            ));
        }
        if out.insert(j, *v).is_some() {
            return Err(keys.invalid(&s, format!("{key} names {} twice", MUSCLE_NAMES[j])));
        }
    }
    Ok(out)
}
