//! OpenSim MoBL-ARMS coordinates to tremorplan's DH joint angles θ1..θ7, sample by sample.
//!
//! The relations are those of `tools/generate_moment_arms.py` (which reproduces the reference moment arms):
//! the humerus orientation in the thorax is the DH `Rz(θ1) Rx(θ2) Ry(θ3)` and the coupled OpenSim Y-X-Y
//! sequence `Ry(e) Rx(−s) Ry(r − e)` (e = `elv_angle`, s = `shoulder_elv`, r = `shoulder_rot`); then
//! θ4 = `elbow_flexion`, θ5 = `pro_sup` + π/2, θ6 = `flexion`, θ7 = `deviation`. The conversion is exact per
//! sample (no linearization about a posture), so the spectra of the converted channels are those of the
//! DH angles the model's transfer matrices predict.

use super::{Channel, Coordinate, Quantity, Recording, Unit};
use crate::dof::Dof;
use crate::error::{Error, Location, Result};

/// Below this |cos θ2| the DH shoulder is in gimbal lock (θ2 = ±90°): θ1 and θ3 are undefined.
pub const GIMBAL_LOCK_COS: f64 = 1e-6;

type Mat3 = [[f64; 3]; 3];

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn rx(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}

fn ry(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

/// The DH shoulder angles (θ1, θ2, θ3) (rad) of the OpenSim shoulder coordinates (rad), with θ2 in
/// [−π/2, π/2] and θ1, θ3 in (−π, π]; `None` in gimbal lock (|cos θ2| < [`GIMBAL_LOCK_COS`]).
///
/// ```
/// use tremorplan::recording::dh::shoulder_to_dh;
/// // Arm hanging (shoulder_elv = 0): the elevation plane drops out, θ3 is the axial rotation.
/// let [t1, t2, t3] = shoulder_to_dh(0.7, 0.0, 0.2).unwrap();
/// assert!(t1.abs() < 1e-15 && t2.abs() < 1e-15 && (t3 - 0.2).abs() < 1e-15);
/// ```
pub fn shoulder_to_dh(elv_angle: f64, shoulder_elv: f64, shoulder_rot: f64) -> Option<[f64; 3]> {
    let r = mul(&mul(&ry(elv_angle), &rx(-shoulder_elv)), &ry(shoulder_rot - elv_angle));
    // Rz(a) Rx(b) Ry(c) has R21 = sin b, (R01, R11) = cos b (−sin a, cos a), (R20, R22) = cos b (−sin c, cos c).
    let cos_b = r[0][1].hypot(r[1][1]);
    if cos_b < GIMBAL_LOCK_COS {
        return None;
    }
    let b = r[2][1].atan2(cos_b);
    let a = (-r[0][1]).atan2(r[1][1]);
    let c = (-r[2][0]).atan2(r[2][2]);
    // `+ 0.0` turns −0 into +0, so that a hanging arm reads 0, not −0.
    Some([a + 0.0, b + 0.0, c + 0.0])
}

/// Adds multiples of 2π so that consecutive samples differ by less than π (atan2 wraps at ±π).
fn unwrap(x: &mut [f64]) {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut shift = 0.0;
    for k in 1..x.len() {
        let raw = x[k] + shift;
        let jump = raw - x[k - 1];
        shift -= two_pi * (jump / two_pi).round();
        x[k] += shift;
    }
}

impl Recording {
    /// The recording in DH joint angles (channels [`Quantity::Dof`], in DOF order), converting OpenSim
    /// coordinates exactly, sample by sample (see the module docs); DOF channels are kept. The shoulder needs
    /// all three of `elv_angle`, `shoulder_elv`, `shoulder_rot` (each DH shoulder angle mixes them), and must
    /// stay out of gimbal lock (θ2 = ±90°). θ1 and θ3 are unwrapped in time, so they may leave (−π, π].
    ///
    /// ```
    /// use tremorplan::recording::{read::parse_motion, Quantity};
    /// use tremorplan::Dof;
    /// let mut mot = String::from("version=1\ninDegrees=yes\nendheader\ntime\tpro_sup\tflexion\n");
    /// for n in 0..16 {
    ///     mot.push_str(&format!("{}\t-90\t{}\n", n as f64 * 0.01, n));
    /// }
    /// let dh = parse_motion(&mot, "m.mot")?.to_dh()?;
    /// let fps = dh.channel(Quantity::Dof(Dof::Fps)).unwrap();
    /// assert!(fps.samples[0].abs() < 1e-15); // θ5 = pro_sup + 90°
    /// assert_eq!(dh.channels()[1].quantity, Quantity::Dof(Dof::Wfe));
    /// # Ok::<(), tremorplan::Error>(())
    /// ```
    pub fn to_dh(&self) -> Result<Recording> {
        let here = || Location::file(self.source.clone());
        let coordinate = |c: Coordinate| self.channel(Quantity::Coordinate(c));
        let mut out: Vec<Channel> = Vec::new();
        let shoulder = [Coordinate::ElvAngle, Coordinate::ShoulderElv, Coordinate::ShoulderRot];
        let present: Vec<&str> = shoulder
            .iter()
            .filter(|c| coordinate(**c).is_some())
            .map(|c| c.name())
            .collect();
        if present.len() == 3 {
            let (e, s, r) = (
                &coordinate(Coordinate::ElvAngle).expect("present").samples,
                &coordinate(Coordinate::ShoulderElv).expect("present").samples,
                &coordinate(Coordinate::ShoulderRot).expect("present").samples,
            );
            let mut theta = [
                Vec::with_capacity(self.len()),
                Vec::with_capacity(self.len()),
                Vec::with_capacity(self.len()),
            ];
            for k in 0..self.len() {
                let angles = shoulder_to_dh(e[k], s[k], r[k])
                    .ok_or_else(|| gimbal_lock(here(), self.time_s[k], k, [e[k], s[k], r[k]]))?;
                for (t, a) in theta.iter_mut().zip(angles) {
                    t.push(a);
                }
            }
            for (dof, mut samples) in [Dof::Sfe, Dof::Saa, Dof::Sier].into_iter().zip(theta) {
                unwrap(&mut samples);
                out.push(Channel {
                    quantity: Quantity::Dof(dof),
                    unit: Unit::Radian,
                    samples,
                });
            }
        } else if !present.is_empty() {
            return Err(partial_shoulder(here(), &present));
        }
        for c in [
            Coordinate::ElbowFlexion,
            Coordinate::ProSup,
            Coordinate::Flexion,
            Coordinate::Deviation,
        ] {
            if let Some(ch) = coordinate(c) {
                let offset = if c == Coordinate::ProSup {
                    std::f64::consts::FRAC_PI_2
                } else {
                    0.0
                };
                out.push(Channel {
                    quantity: Quantity::Dof(c.dof().expect("distal coordinates are DOF")),
                    unit: Unit::Radian,
                    samples: ch.samples.iter().map(|v| v + offset).collect(),
                });
            }
        }
        for ch in &self.channels {
            if let Quantity::Dof(d) = ch.quantity {
                if out.iter().any(|o| o.quantity == ch.quantity) {
                    return Err(Error::Invalid {
                        location: here(),
                        message: format!("{d} is given both as a DOF channel and by an OpenSim coordinate"),
                    });
                }
                out.push(ch.clone());
            }
        }
        out.sort_by_key(|c| c.quantity);
        Ok(Recording {
            source: self.source.clone(),
            time_s: self.time_s.clone(),
            channels: out,
            ignored: self.ignored.clone(),
            sample_rate_hz: self.sample_rate_hz,
        })
    }
}

/// Raw channels (file order) to DH angles (DOF order), sample by sample, as [`Recording::to_dh`].
#[derive(Debug, Clone)]
pub(crate) struct DhConverter {
    /// Output DOF, in DOF order.
    pub(crate) dofs: Vec<Dof>,
    /// Per output: where it comes from.
    sources: Vec<DhSource>,
    /// Raw indices of elv_angle, shoulder_elv, shoulder_rot, if the shoulder is converted.
    shoulder: Option<[usize; 3]>,
    /// Unwrapping state of the three shoulder outputs: (previous unwrapped value, shift).
    unwrap: [(f64, f64); 3],
    started: bool,
}

#[derive(Debug, Clone, Copy)]
enum DhSource {
    /// Raw channel plus an offset (rad).
    Raw(usize, f64),
    /// Shoulder angle θ1..θ3 (index 0..2).
    Shoulder(usize),
}

impl DhConverter {
    pub(crate) fn new(raw: &[Quantity], file: &str) -> Result<DhConverter> {
        let here = || Location::file(file);
        let find = |c: Coordinate| raw.iter().position(|q| *q == Quantity::Coordinate(c));
        let mut outs: Vec<(Dof, DhSource)> = Vec::new();
        let sh = [Coordinate::ElvAngle, Coordinate::ShoulderElv, Coordinate::ShoulderRot];
        let present: Vec<&str> = sh.iter().filter(|c| find(**c).is_some()).map(|c| c.name()).collect();
        let mut shoulder = None;
        if present.len() == 3 {
            shoulder = Some([
                find(sh[0]).unwrap_or(0),
                find(sh[1]).unwrap_or(0),
                find(sh[2]).unwrap_or(0),
            ]);
            for (k, d) in [Dof::Sfe, Dof::Saa, Dof::Sier].into_iter().enumerate() {
                outs.push((d, DhSource::Shoulder(k)));
            }
        } else if !present.is_empty() {
            return Err(partial_shoulder(here(), &present));
        }
        for c in [
            Coordinate::ElbowFlexion,
            Coordinate::ProSup,
            Coordinate::Flexion,
            Coordinate::Deviation,
        ] {
            if let (Some(i), Some(d)) = (find(c), c.dof()) {
                let offset = if c == Coordinate::ProSup {
                    std::f64::consts::FRAC_PI_2
                } else {
                    0.0
                };
                outs.push((d, DhSource::Raw(i, offset)));
            }
        }
        for (i, q) in raw.iter().enumerate() {
            if let Quantity::Dof(d) = q {
                if outs.iter().any(|(o, _)| o == d) {
                    return Err(Error::Invalid {
                        location: here(),
                        message: format!("{d} is given both as a DOF channel and by an OpenSim coordinate"),
                    });
                }
                outs.push((*d, DhSource::Raw(i, 0.0)));
            }
        }
        outs.sort_by_key(|(d, _)| *d);
        Ok(DhConverter {
            dofs: outs.iter().map(|(d, _)| *d).collect(),
            sources: outs.iter().map(|(_, s)| *s).collect(),
            shoulder,
            unwrap: [(0.0, 0.0); 3],
            started: false,
        })
    }

    /// Converts sample `k` (0-based, at `t` s) of the raw channels into `out` (one per output DOF).
    pub(crate) fn convert(&mut self, raw: &[f64], k: usize, t: f64, out: &mut [f64], file: &str) -> Result<()> {
        let mut theta = [0.0; 3];
        if let Some([e, s, r]) = self.shoulder {
            let (e, s, r) = (raw[e], raw[s], raw[r]);
            let angles = shoulder_to_dh(e, s, r).ok_or_else(|| gimbal_lock(Location::file(file), t, k, [e, s, r]))?;
            let two_pi = 2.0 * std::f64::consts::PI;
            for (i, a) in angles.into_iter().enumerate() {
                let (prev, shift) = &mut self.unwrap[i];
                theta[i] = if self.started {
                    let jump = a + *shift - *prev;
                    *shift -= two_pi * (jump / two_pi).round();
                    a + *shift
                } else {
                    a
                };
                *prev = theta[i];
            }
            self.started = true;
        }
        for (o, src) in out.iter_mut().zip(&self.sources) {
            *o = match *src {
                DhSource::Raw(i, offset) => raw[i] + offset,
                DhSource::Shoulder(i) => theta[i],
            };
        }
        Ok(())
    }
}

/// The error for a recording with some but not all of the three OpenSim shoulder coordinates: each DH shoulder
/// angle mixes all three, so none can be converted alone.
fn partial_shoulder(location: Location, present: &[&str]) -> Error {
    Error::Invalid {
        location,
        message: format!(
            "the DH shoulder angles need all three of elv_angle, shoulder_elv, shoulder_rot (each mixes them); \
             the recording has only {}",
            present.join(", ")
        ),
    }
}

/// The error for sample `k` (0-based, at `t_s` s) whose shoulder coordinates `[elv_angle, shoulder_elv,
/// shoulder_rot]` (rad) put the DH chain in gimbal lock.
fn gimbal_lock(location: Location, t_s: f64, k: usize, shoulder_rad: [f64; 3]) -> Error {
    let [e, s, r] = shoulder_rad.map(f64::to_degrees);
    Error::Invalid {
        location,
        message: format!(
            "at t = {} s (sample {}) the shoulder is in gimbal lock of the DH chain (θ2 = ±90°: elv_angle {e:.4}°, \
             shoulder_elv {s:.4}°, shoulder_rot {r:.4}°), where θ1 and θ3 are undefined; expected a posture away \
             from it",
            super::short(t_s),
            k + 1,
        ),
    }
}
