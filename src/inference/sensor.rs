//! The observation model of a wearable inertial sensor: what a gyroscope and an accelerometer strapped to a
//! segment of the arm measure of the seven joint rotations, linearized about the posture.
//!
//! ## The model
//! A sensor sits on a segment ([`SensorSite`]: the forearm for a wristwatch, the hand for a glove or a ring)
//! at a point `distance_m` from the segment's proximal joint centre along its long axis, moved off that axis by
//! `offset_m` (in the segment's link frame; zero unless given: a watch on the dorsal wrist sits a couple of
//! centimetres behind the forearm's axis, `−x` in its frame, so that pronation–supination also moves it), with
//! its axes
//! `M` in the segment's link frame (the *mounting*: column i is the sensor's axis i). At the posture q₀ the
//! sensor's axes in the base frame are `R = R_seg(q₀) M`. For a small joint rotation with phasor `Q(ω)`
//! (rad), with `J_ω`, `J_v` the segment's angular and the point's linear Jacobians at q₀ (base frame):
//!
//! ```text
//! gyroscope      Y_g = jω Rᵀ J_ω Q                                   (rad/s)
//! accelerometer  Y_a = Rᵀ (−ω² J_v Q + (J_ω Q) × g)                  (m/s²)
//! ```
//!
//! The accelerometer measures the specific force `Rᵀ (a − g)`; to first order its oscillation is the point's
//! linear acceleration plus the change of gravity in the sensor's frame as the segment tilts
//! (`Rᵀ(q) ≈ (I − [δθ]×) R₀ᵀ`-type linearization, `δθ = J_ω Q`). Centripetal and Coriolis terms are second
//! order in the tremor and dropped. Both channels are linear in Q, so `H(ω)` (`c × 7`) maps the joint
//! rotations to the channels and the fit's model becomes `S_y = H G S_p Gᴴ Hᴴ` with no other change.
//!
//! **Gravity and the base frame.** The chain's base frame is the thorax frame of the OpenSim model (x
//! anterior, y up, z to the right; [`crate::pose`]), the trunk upright: `g = (0, −9.80665, 0)` m/s²
//! ([`crate::recording::imu::STANDARD_GRAVITY`]). The mean accelerometer reading of a still sensor is
//! then `Rᵀ (0, 9.80665, 0)`: the direction "up" in the sensor's axes ([`SensorModel::gravity_in_sensor`]).
//!
//! ## What one sensor can tell
//! [`identifiability`] states it from H itself: the rank of `[Re H; Im H]` at a frequency, the null space
//! (joint rotations the sensor cannot see at all) and each DOF's visibility (the norm of its unit
//! rotation's projection onto H's row space: 1 seen in full, 0 not at all). A watch on the forearm cannot see
//! wrist flexion or deviation (its columns of H are exactly 0: the forearm does not move with the wrist),
//! and a gyroscope alone sees three combinations of the five DOF that move the forearm.
//!
//! ```
//! use tremorplan::inference::sensor::{SensorModel, SensorSite, identifiability};
//! let model = tremorplan::Model::embedded_default()?;
//! let chain = model.chain.as_ref().unwrap();
//! let watch = SensorModel::new(SensorSite::Forearm, SensorSite::Forearm.default_distance_m(chain), nalgebra::Matrix3::identity(), true);
//! let h = watch.map(chain, &model.postures[3].angles_rad, 6.0)?;
//! assert_eq!((h.nrows(), h.ncols()), (6, 7));
//! let id = identifiability(&h);
//! assert_eq!(id.rank, 5);
//! assert!(id.invisible.contains(&"WFE".to_string()) && id.invisible.contains(&"WRUD".to_string()));
//! # Ok::<(), tremorplan::Error>(())
//! ```

use nalgebra::{DMatrix, Matrix3, Vector3};
use num_complex::Complex64;
use serde::Serialize;

use crate::dof::{DOF_NAMES, N_DOF, Vec7};
use crate::error::{Error, Result};
use crate::kinematics::{Chain, Segment};
use crate::recording::imu::STANDARD_GRAVITY;

/// "Up" in the chain's base frame (the thorax frame: y up; module docs).
pub const UP: [f64; 3] = [0.0, 1.0, 0.0];

/// How far a wristwatch sits proximal to the forearm's distal end, the wrist joint centre (m): the watch's
/// case lies on the dorsal wrist just proximal to the ulnar styloid (`data/SOURCES.md`).
pub const WATCH_FROM_WRIST_M: f64 = 0.02;

/// Where a sensor is worn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SensorSite {
    /// On the forearm: a wristwatch or wrist band (moves with the shoulder, EFE and FPS; not with the wrist).
    Forearm,
    /// On the hand: a glove or a ring (moves with every DOF).
    Hand,
}

impl SensorSite {
    /// Both sites.
    pub const ALL: [SensorSite; 2] = [SensorSite::Forearm, SensorSite::Hand];

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            SensorSite::Forearm => "forearm",
            SensorSite::Hand => "hand",
        }
    }

    /// Parses `forearm` or `hand` (also `watch`, `wrist` for the forearm and `glove`, `ring` for the hand);
    /// the error lists the valid names.
    ///
    /// ```
    /// use tremorplan::inference::sensor::SensorSite;
    /// assert_eq!(SensorSite::parse("watch").unwrap(), SensorSite::Forearm);
    /// let e = SensorSite::parse("ankle").unwrap_err().to_string();
    /// assert!(e.contains("forearm") && e.contains("hand"), "{e}");
    /// ```
    pub fn parse(name: &str) -> Result<SensorSite> {
        match name.trim().to_ascii_lowercase().as_str() {
            "forearm" | "watch" | "wrist" => Ok(SensorSite::Forearm),
            "hand" | "glove" | "ring" => Ok(SensorSite::Hand),
            _ => Err(Error::unknown(
                "sensor site",
                name,
                ["forearm", "hand", "watch", "wrist", "glove", "ring"],
                None,
            )),
        }
    }

    /// The segment it moves with.
    pub fn segment(self) -> Segment {
        match self {
            SensorSite::Forearm => Segment::Forearm,
            SensorSite::Hand => Segment::Hand,
        }
    }

    /// The default position along the segment (m from its proximal joint centre): a watch
    /// [`WATCH_FROM_WRIST_M`] proximal to the wrist; a hand sensor at the middle of the hand (the dorsum,
    /// where glove sensors sit).
    pub fn default_distance_m(self, chain: &Chain) -> f64 {
        let a = chain.anthropometry();
        match self {
            SensorSite::Forearm => (a.forearm.length_m - WATCH_FROM_WRIST_M).max(0.0),
            SensorSite::Hand => 0.5 * a.hand.length_m,
        }
    }
}

/// A sensor on a segment: where, how it is mounted, and whether it has an accelerometer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorModel {
    /// The site.
    pub site: SensorSite,
    /// Distance from the segment's proximal joint centre along its long axis (m).
    pub distance_m: f64,
    /// The sensor's axes in the segment's link frame (columns), a rotation.
    pub mounting: Matrix3<f64>,
    /// Whether the accelerometer is modelled (channels 4–6).
    pub accelerometer: bool,
    /// The sensor's offset from the segment's long axis, in the segment's link frame (m; zero: on the axis).
    pub offset_m: Vector3<f64>,
}

/// The names of a sensor's channels, in order.
pub const CHANNEL_NAMES: [&str; 6] = ["gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z"];

impl SensorModel {
    /// A sensor model from its parts.
    pub fn new(site: SensorSite, distance_m: f64, mounting: Matrix3<f64>, accelerometer: bool) -> SensorModel {
        SensorModel {
            site,
            distance_m,
            mounting,
            accelerometer,
            offset_m: Vector3::zeros(),
        }
    }

    /// The same sensor moved off the segment's long axis by `offset_m` (segment link frame, m).
    ///
    /// ```
    /// use tremorplan::inference::sensor::{SensorModel, SensorSite};
    /// let dorsal = nalgebra::Vector3::new(-0.02, 0.0, 0.0);
    /// let watch = SensorModel::new(SensorSite::Forearm, 0.25, nalgebra::Matrix3::identity(), true).with_offset(dorsal);
    /// assert_eq!(watch.offset_m, dorsal);
    /// ```
    pub fn with_offset(mut self, offset_m: Vector3<f64>) -> SensorModel {
        self.offset_m = offset_m;
        self
    }

    /// Where the sensor sits in its segment's link frame (m): the point `distance_m` along the long axis plus
    /// the offset. Errors if that point is off the segment.
    pub fn local_point(&self, chain: &Chain) -> Result<Vector3<f64>> {
        Ok(chain.segment_point(self.site.segment(), self.distance_m)? + self.offset_m)
    }

    /// Its number of channels (3 or 6).
    pub fn channels(&self) -> usize {
        if self.accelerometer { 6 } else { 3 }
    }

    /// The channels' names and units.
    pub fn channel_names_units(&self) -> (Vec<String>, Vec<String>) {
        let c = self.channels();
        (
            CHANNEL_NAMES[..c].iter().map(|s| s.to_string()).collect(),
            (0..c)
                .map(|i| if i < 3 { "rad/s" } else { "m/s^2" }.to_string())
                .collect(),
        )
    }

    /// The sensor's axes in the base frame at `q` (columns).
    pub fn axes(&self, chain: &Chain, q: &Vec7) -> Matrix3<f64> {
        chain.segment_rotation(q, self.site.segment()) * self.mounting
    }

    /// `H(f)` at posture `q0` (`c × 7`: gyroscope rad/s per rad, accelerometer m/s² per rad; module docs).
    /// Errors if the position is off the segment.
    pub fn map(&self, chain: &Chain, q0: &Vec7, f_hz: f64) -> Result<DMatrix<Complex64>> {
        let seg = self.site.segment();
        let local = self.local_point(chain)?;
        let (jv, jw) = chain.local_point_jacobian(q0, seg, &local);
        let rt = self.axes(chain, q0).transpose();
        let w = 2.0 * std::f64::consts::PI * f_hz;
        let g = Vector3::new(0.0, -STANDARD_GRAVITY, 0.0);
        let mut h = DMatrix::from_element(self.channels(), N_DOF, Complex64::new(0.0, 0.0));
        for k in 0..N_DOF {
            let gyro = rt * jw.column(k);
            for i in 0..3 {
                h[(i, k)] = Complex64::new(0.0, w * gyro[i]);
            }
            if self.accelerometer {
                let acc = rt * (-w * w * jv.column(k) + jw.column(k).cross(&g));
                for i in 0..3 {
                    h[(3 + i, k)] = Complex64::new(acc[i], 0.0);
                }
            }
        }
        Ok(h)
    }

    /// The mean accelerometer reading of the still sensor at `q0` (m/s², sensor axes): `Rᵀ (0, g, 0)`.
    pub fn gravity_in_sensor(&self, chain: &Chain, q0: &Vec7) -> Vector3<f64> {
        self.axes(chain, q0).transpose() * Vector3::new(0.0, STANDARD_GRAVITY, 0.0)
    }
}

/// Largest offset of a sensor from its segment's long axis (m): farther is off the limb.
pub const MAX_SENSOR_OFFSET_M: f64 = 0.1;

/// Parses a sensor's offset from its segment's long axis: three numbers `x,y,z` (m) in the segment's link frame
/// ([`Segment::axis_names`]; forearm x sagittal, anterior in the anatomical position, so a watch on the dorsal
/// wrist is `-0.02,0,0`), finite and at most [`MAX_SENSOR_OFFSET_M`] long.
///
/// ```
/// use tremorplan::inference::sensor::parse_offset;
/// assert_eq!(parse_offset("-0.02, 0, 0")?, nalgebra::Vector3::new(-0.02, 0.0, 0.0));
/// assert!(parse_offset("0.02,0").unwrap_err().to_string().contains("three numbers"));
/// assert!(parse_offset("0.5,0,0").unwrap_err().to_string().contains("off the limb"));
/// # Ok::<(), tremorplan::Error>(())
/// ```
pub fn parse_offset(spec: &str) -> Result<Vector3<f64>> {
    let bad = |why: String| {
        Error::usage(
            "--sensor-offset-m",
            format!(
                "{why}: expected three numbers x,y,z (m) in the segment's link frame, e.g. -0.02,0,0; found `{spec}`"
            ),
        )
    };
    let parts: Vec<&str> = spec.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(bad(format!(
            "{}, not three numbers",
            crate::error::count(parts.len(), "part")
        )));
    }
    let mut v = Vector3::zeros();
    for (i, part) in parts.iter().enumerate() {
        v[i] = match part.parse::<f64>() {
            Ok(x) if x.is_finite() => x,
            _ => return Err(bad(format!("`{part}` is not a finite number"))),
        };
    }
    if v.norm() > MAX_SENSOR_OFFSET_M {
        return Err(bad(format!(
            "{:.3} m from the segment's axis is off the limb (at most {MAX_SENSOR_OFFSET_M} m)",
            v.norm()
        )));
    }
    Ok(v)
}

/// Parses a mounting: three signed segment axes for the sensor's x, y and z (`+x,+y,+z` is the identity,
/// `-y,+x,+z` a quarter turn about z); it must be a rotation (right-handed). The segment's link-frame axes
/// are named in [`Segment::axis_names`] (forearm: x sagittal, y longitudinal, z transverse).
///
/// ```
/// use tremorplan::inference::sensor::parse_mounting;
/// let m = parse_mounting("-y,+x,+z")?;
/// assert_eq!(m.column(0), nalgebra::Vector3::new(0.0, -1.0, 0.0));
/// assert!(parse_mounting("+x,+x,+z").is_err());
/// assert!(parse_mounting("+x,+y,-z").unwrap_err().to_string().contains("left-handed"));
/// # Ok::<(), tremorplan::Error>(())
/// ```
pub fn parse_mounting(spec: &str) -> Result<Matrix3<f64>> {
    let bad = |why: String| {
        Error::usage(
            "--mounting",
            format!(
                "{why}: expected the segment axes of the sensor's x, y, z as three signed axes (e.g. +x,+y,+z or \
                 -y,+x,+z), or `unknown`; found `{spec}`"
            ),
        )
    };
    let parts: Vec<&str> = spec.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(bad(crate::error::count(parts.len(), "part")));
    }
    let mut m = Matrix3::<f64>::zeros();
    for (c, p) in parts.iter().enumerate() {
        let (sign, axis) = match p.as_bytes() {
            [b'+', a] => (1.0, *a),
            [b'-', a] => (-1.0, *a),
            [a] => (1.0, *a),
            _ => return Err(bad(format!("`{p}` is not a signed axis"))),
        };
        let row = match axis.to_ascii_lowercase() {
            b'x' => 0,
            b'y' => 1,
            b'z' => 2,
            _ => return Err(bad(format!("`{p}` names no axis of x, y, z"))),
        };
        m[(row, c)] = sign;
    }
    let det = m.determinant();
    if det.abs() < 0.5 {
        return Err(bad("an axis is given twice".into()));
    }
    if det < 0.0 {
        return Err(bad("the axes are left-handed (a mirror, not a rotation)".into()));
    }
    Ok(m)
}

/// The rotation about `axis` (unit) by `angle` (rad), Rodrigues' formula.
pub fn rotation_about(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let k = Matrix3::new(0.0, -axis.z, axis.y, axis.z, 0.0, -axis.x, -axis.y, axis.x, 0.0);
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}

/// A rotation `R₀` taking the unit vector `from` to `to` (`R₀ from = to`), the smallest one.
fn rotation_between(from: &Vector3<f64>, to: &Vector3<f64>) -> Matrix3<f64> {
    let axis = from.cross(to);
    let s = axis.norm();
    let c = from.dot(to);
    if s < 1e-12 {
        if c > 0.0 {
            return Matrix3::identity();
        }
        // Opposite: a half turn about any axis perpendicular to `from`.
        let p = if from.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let a = from.cross(&p).normalize();
        return rotation_about(&a, std::f64::consts::PI);
    }
    rotation_about(&(axis / s), s.atan2(c))
}

/// The mountings consistent with a measured mean specific force (m/s², sensor axes) at posture `q0`: the
/// sensor's "up" must be the base frame's. One angle ψ is left free (a turn about the vertical): the
/// mounting at ψ is `R_seg(q0)ᵀ Rot_y(ψ) R₀` with `R₀` the smallest rotation taking the measured up to the
/// base's.
///
/// ```
/// use tremorplan::inference::sensor::{gravity_mounting, SensorModel, SensorSite};
/// let model = tremorplan::Model::embedded_default()?;
/// let chain = model.chain.as_ref().unwrap();
/// let q = model.postures[3].angles_rad;
/// let truth = tremorplan::inference::sensor::parse_mounting("-y,+x,+z")?;
/// let watch = SensorModel::new(SensorSite::Forearm, 0.2, truth, true);
/// let up = watch.gravity_in_sensor(chain, &q);
/// // Some ψ gives back the true mounting.
/// let best = (0..360).map(|d| (gravity_mounting(chain, &q, SensorSite::Forearm, &up, (d as f64).to_radians()) - truth).norm())
///     .fold(f64::INFINITY, f64::min);
/// assert!(best < 0.01, "{best}");
/// # Ok::<(), tremorplan::Error>(())
/// ```
pub fn gravity_mounting(chain: &Chain, q0: &Vec7, site: SensorSite, mean_acc: &Vector3<f64>, psi: f64) -> Matrix3<f64> {
    let up_s = mean_acc.normalize();
    let up = Vector3::from(UP);
    let r0 = rotation_between(&up_s, &up);
    let r = rotation_about(&up, psi) * r0;
    chain.segment_rotation(q0, site.segment()).transpose() * r
}

/// What one sensor can and cannot see of the seven joint rotations, from its map H at one frequency.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Identifiability {
    /// The rank of `[Re H; Im H]` (rows scaled to unit norm; singular values below 1e-6 of the largest are 0).
    pub rank: usize,
    /// Per DOF (in order): the norm of its unit rotation's projection onto H's row space, in [0, 1].
    pub visibility: Vec<f64>,
    /// DOF the sensor cannot see at all (visibility below 1e-6).
    pub invisible: Vec<String>,
    /// A basis of the null space: joint-rotation combinations that move no channel, each as (DOF, coefficient)
    /// with coefficients below 0.05 left out.
    pub null_space: Vec<Vec<(String, f64)>>,
}

/// The identifiability of a map `H` (`c × 7`; module docs).
pub fn identifiability(h: &DMatrix<Complex64>) -> Identifiability {
    let c = h.nrows();
    let mut a = DMatrix::zeros(2 * c, N_DOF);
    for i in 0..c {
        for k in 0..N_DOF {
            a[(2 * i, k)] = h[(i, k)].re;
            a[(2 * i + 1, k)] = h[(i, k)].im;
        }
    }
    for r in 0..a.nrows() {
        let n = a.row(r).norm();
        if n > 0.0 {
            a.row_mut(r).scale_mut(1.0 / n);
        }
    }
    // The row space is the span of the right singular vectors of the non-zero singular values.
    let ata = a.transpose() * &a;
    let eig = nalgebra::SymmetricEigen::new(ata);
    let top = eig.eigenvalues.iter().fold(0.0f64, |m, v| m.max(*v));
    let tol = top * 1e-12; // eigenvalues are squared singular values: (1e-6)²
    let mut visibility = [0.0; N_DOF];
    let mut null_space = Vec::new();
    let mut rank = 0;
    for (e, v) in eig.eigenvalues.iter().zip(eig.eigenvectors.column_iter()) {
        if *e > tol {
            rank += 1;
            for (vis, x) in visibility.iter_mut().zip(v.iter()) {
                *vis += x * x;
            }
        } else {
            let sign = if v.iter().fold(0.0f64, |m, x| if x.abs() > m.abs() { *x } else { m }) < 0.0 {
                -1.0
            } else {
                1.0
            };
            null_space.push(
                (0..N_DOF)
                    .filter(|&k| v[k].abs() >= 0.05)
                    .map(|k| (DOF_NAMES[k].to_string(), sign * v[k]))
                    .collect(),
            );
        }
    }
    let visibility: Vec<f64> = visibility.iter().map(|v| v.sqrt().min(1.0)).collect();
    Identifiability {
        rank,
        invisible: (0..N_DOF)
            .filter(|&k| visibility[k] < 1e-6)
            .map(|k| DOF_NAMES[k].to_string())
            .collect(),
        visibility,
        null_space,
    }
}
