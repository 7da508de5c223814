//! The 7-DOF Denavit–Hartenberg chain of the upper limb: forward kinematics, Jacobians of any point on any
//! segment, and the joint-space inertia matrix.
//!
//! Standard DH: each link transform is `A_i = Rz(θ_i + offset_i) · Tz(d_i) · Tx(a_i) · Rx(α_i)`; the base frame
//! is rotated by `diag(−1, −1, 1)` from the chain's frame 0. Joint `i` rotates about the z axis of frame
//! `i − 1`. With segment masses `m`, centre-of-mass Jacobians `Jv`, `Jω` and inertia `I_c` about the centre of
//! mass (principal axes along the link frame, rotation `R` to the base),
//!
//! ```text
//! I(θ) = Σ_segments  m Jvᵀ Jv + Jωᵀ R I_c Rᵀ Jω            (kg·m²)
//! ```
//!
//! Lengths are in m, masses in kg, angles in rad.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::dof::{Mat3x7, Mat6x7, Mat7, N_DOF, Vec7};
use crate::error::{Error, Result};

/// Mass properties and dimensions of one segment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SegmentParams {
    /// Length from the proximal to the distal joint centre (m).
    pub length_m: f64,
    /// Distance of the centre of mass from the proximal joint centre (m).
    pub com_from_proximal_m: f64,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Principal moments of inertia about the centre of mass along the segment's link-frame axes x, y, z
    /// (kg·m²). Upper arm and forearm: (sagittal, longitudinal, transverse); hand: (longitudinal, transverse,
    /// sagittal).
    pub inertia_kg_m2: [f64; 3],
}

/// Segment parameters of the arm: the content of a model's `kinematics.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Anthropometry {
    /// Stature of the subject (m), for the record and for scaling.
    pub stature_m: f64,
    /// Upper arm: shoulder to elbow joint centre.
    pub upper_arm: SegmentParams,
    /// Forearm: elbow to wrist joint centre.
    pub forearm: SegmentParams,
    /// Hand: wrist joint centre to the hand point (end of the wrist link).
    pub hand: SegmentParams,
}

impl Anthropometry {
    /// The parameters of one segment.
    pub fn segment(&self, segment: Segment) -> &SegmentParams {
        match segment {
            Segment::UpperArm => &self.upper_arm,
            Segment::Forearm => &self.forearm,
            Segment::Hand => &self.hand,
        }
    }

    /// Checks that every value is finite, positive and plausible for a human arm (stature up to 3 m, segments
    /// up to 1.5 m and 50 kg, principal inertias up to 10 kg·m²) and every centre of mass lies on its segment.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !(self.stature_m.is_finite() && self.stature_m > 0.0 && self.stature_m <= 3.0) {
            return Err(format!("stature_m must lie in (0, 3] m, found {}", self.stature_m));
        }
        for s in Segment::ALL {
            let p = self.segment(s);
            let name = s.name();
            if !(p.length_m.is_finite() && p.length_m > 0.0 && p.length_m <= 1.5) {
                return Err(format!("{name}.length_m must lie in (0, 1.5] m, found {}", p.length_m));
            }
            if !(p.mass_kg.is_finite() && p.mass_kg > 0.0 && p.mass_kg <= 50.0) {
                return Err(format!("{name}.mass_kg must lie in (0, 50] kg, found {}", p.mass_kg));
            }
            if !(p.com_from_proximal_m.is_finite()
                && p.com_from_proximal_m >= 0.0
                && p.com_from_proximal_m <= p.length_m)
            {
                return Err(format!(
                    "{name}.com_from_proximal_m must lie in [0, length_m = {}], found {}",
                    p.length_m, p.com_from_proximal_m
                ));
            }
            if p.inertia_kg_m2
                .iter()
                .any(|v| !(v.is_finite() && *v > 0.0 && *v <= 10.0))
            {
                return Err(format!("{name}.inertia_kg_m2 must be three numbers in (0, 10] kg·m²"));
            }
        }
        Ok(())
    }
}

/// A rigid segment of the chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Segment {
    /// Upper arm (moves with SFE, SAA, SIER).
    UpperArm,
    /// Forearm (moves with the shoulder, EFE, FPS).
    Forearm,
    /// Hand (moves with every DOF).
    Hand,
}

impl Segment {
    /// All segments, proximal to distal.
    pub const ALL: [Segment; 3] = [Segment::UpperArm, Segment::Forearm, Segment::Hand];

    /// The name used in files (`upper_arm`, `forearm`, `hand`).
    pub fn name(self) -> &'static str {
        match self {
            Segment::UpperArm => "upper_arm",
            Segment::Forearm => "forearm",
            Segment::Hand => "hand",
        }
    }

    /// The name of each link-frame axis (x, y, z): upper arm and forearm (sagittal, longitudinal,
    /// transverse); hand (longitudinal, transverse, sagittal).
    pub fn axis_names(self) -> [&'static str; 3] {
        match self {
            Segment::UpperArm | Segment::Forearm => ["sagittal", "longitudinal", "transverse"],
            Segment::Hand => ["longitudinal", "transverse", "sagittal"],
        }
    }

    /// Parses a segment name; the error lists the valid ones.
    ///
    /// ```
    /// use tremorplan::kinematics::Segment;
    /// assert_eq!(Segment::parse("forearm").unwrap(), Segment::Forearm);
    /// assert!(Segment::parse("shin").is_err());
    /// ```
    pub fn parse(name: &str) -> Result<Segment> {
        Segment::ALL
            .into_iter()
            .find(|s| s.name() == name.trim())
            .ok_or_else(|| Error::unknown("segment", name, Segment::ALL.map(Segment::name), None))
    }

    /// The DH frame the segment is attached to (1-based joint index after which it moves).
    fn frame(self) -> usize {
        match self {
            Segment::UpperArm => 3,
            Segment::Forearm => 5,
            Segment::Hand => 7,
        }
    }
}

/// One standard DH link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhLink {
    /// Offset along the previous z (m).
    pub d_m: f64,
    /// Length along the new x (m).
    pub a_m: f64,
    /// Twist about the new x (rad).
    pub alpha_rad: f64,
    /// Joint-angle offset (rad).
    pub offset_rad: f64,
}

/// A rigid transform (rotation, then translation) from a frame to the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Rotation of the frame's axes in base coordinates.
    pub rotation: Matrix3<f64>,
    /// Origin in base coordinates (m).
    pub origin: Vector3<f64>,
}

/// The 7-DOF upper-limb chain with its segments.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    links: [DhLink; N_DOF],
    base: Matrix3<f64>,
    anthropometry: Anthropometry,
}

impl Chain {
    /// The chain of `../shared/anthropometry/README.md` (Baker et al.'s DH parameterization) for the given
    /// segments.
    ///
    /// ```
    /// use tremorplan::kinematics::{Chain, Segment};
    /// let model = tremorplan::Model::embedded_default().unwrap();
    /// let chain = model.chain.as_ref().unwrap();
    /// // Arm hanging, elbow at 90°: the hand is forward of the shoulder by the forearm and hand lengths.
    /// let q = model.postures[0].angles_rad;
    /// let hand = chain.point_position(&q, Segment::Hand, chain.anthropometry().hand.length_m).unwrap();
    /// assert!(hand.norm() > 0.3);
    /// ```
    pub fn upper_limb(anthropometry: Anthropometry) -> Chain {
        use std::f64::consts::FRAC_PI_2 as H;
        let l_ua = anthropometry.upper_arm.length_m;
        let l_fa = anthropometry.forearm.length_m;
        let l_h = anthropometry.hand.length_m;
        let link = |d_m, a_m, alpha_rad, offset_rad| DhLink {
            d_m,
            a_m,
            alpha_rad,
            offset_rad,
        };
        Chain {
            links: [
                link(0.0, 0.0, H, -H),
                link(0.0, 0.0, H, H),
                link(-l_ua, 0.0, H, H),
                link(0.0, 0.0, -H, 0.0),
                link(-l_fa, 0.0, H, 0.0),
                link(0.0, 0.0, -H, -H),
                link(0.0, l_h, 0.0, 0.0),
            ],
            base: Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0)),
            anthropometry,
        }
    }

    /// The segment parameters.
    pub fn anthropometry(&self) -> &Anthropometry {
        &self.anthropometry
    }

    /// Frames 0..=7 in base coordinates (frame 0 is the chain's base after the base rotation).
    pub fn frames(&self, q: &Vec7) -> [Frame; N_DOF + 1] {
        let mut frames = [Frame {
            rotation: self.base,
            origin: Vector3::zeros(),
        }; N_DOF + 1];
        for (i, link) in self.links.iter().enumerate() {
            let theta = q[i] + link.offset_rad;
            let (st, ct) = theta.sin_cos();
            let (sa, ca) = link.alpha_rad.sin_cos();
            // Rotation Rz(θ)·Rx(α) and translation Rz(θ)·(a, 0, d) of the standard DH link.
            let rot = Matrix3::new(ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0.0, sa, ca);
            let trans = Vector3::new(link.a_m * ct, link.a_m * st, link.d_m);
            let prev = frames[i];
            frames[i + 1] = Frame {
                rotation: prev.rotation * rot,
                origin: prev.origin + prev.rotation * trans,
            };
        }
        frames
    }

    /// The local coordinates (in the segment's link frame) of the point at `distance_m` from the segment's
    /// proximal joint centre along its long axis. Errors if the point is not on the segment.
    pub fn segment_point(&self, segment: Segment, distance_m: f64) -> Result<Vector3<f64>> {
        let p = self.anthropometry.segment(segment);
        if !(distance_m.is_finite() && (0.0..=p.length_m).contains(&distance_m)) {
            return Err(Error::usage(
                "distance_m",
                format!(
                    "a point at {distance_m} m along the {} is off the segment (length {:.3} m: 0 to {:.3} m from \
                     its proximal joint centre)",
                    segment.name(),
                    p.length_m,
                    p.length_m
                ),
            ));
        }
        Ok(match segment {
            Segment::UpperArm | Segment::Forearm => Vector3::new(0.0, p.length_m - distance_m, 0.0),
            Segment::Hand => Vector3::new(-(p.length_m - distance_m), 0.0, 0.0),
        })
    }

    /// Base-frame position (m) of the point at `distance_m` along a segment.
    pub fn point_position(&self, q: &Vec7, segment: Segment, distance_m: f64) -> Result<Vector3<f64>> {
        let local = self.segment_point(segment, distance_m)?;
        let f = self.frames(q)[segment.frame()];
        Ok(f.origin + f.rotation * local)
    }

    /// Linear (3×7, m/rad) and angular (3×7, rad/rad) Jacobians of a point given in a segment's local
    /// coordinates, in the base frame.
    pub fn local_point_jacobian(&self, q: &Vec7, segment: Segment, local: &Vector3<f64>) -> (Mat3x7, Mat3x7) {
        let frames = self.frames(q);
        let k = segment.frame();
        let f = frames[k];
        let p = f.origin + f.rotation * local;
        let mut jv = Mat3x7::zeros();
        let mut jw = Mat3x7::zeros();
        // Joint j + 1 turns about the z axis of frame j.
        for (j, frame) in frames.iter().take(k).enumerate() {
            let axis = frame.rotation.column(2).into_owned();
            jv.set_column(j, &axis.cross(&(p - frame.origin)));
            jw.set_column(j, &axis);
        }
        (jv, jw)
    }

    /// Rotation of a segment's link frame in base coordinates.
    pub fn segment_rotation(&self, q: &Vec7, segment: Segment) -> Matrix3<f64> {
        self.frames(q)[segment.frame()].rotation
    }

    /// Linear Jacobian (3×7, m/rad) of the point at `distance_m` along a segment.
    pub fn point_jacobian(&self, q: &Vec7, segment: Segment, distance_m: f64) -> Result<Mat3x7> {
        let local = self.segment_point(segment, distance_m)?;
        Ok(self.local_point_jacobian(q, segment, &local).0)
    }

    /// The 6×7 Jacobian (rows vx, vy, vz, wx, wy, wz) of the hand point, the origin of the last frame.
    pub fn hand_jacobian(&self, q: &Vec7) -> Mat6x7 {
        let (jv, jw) = self.local_point_jacobian(q, Segment::Hand, &Vector3::zeros());
        let mut j = Mat6x7::zeros();
        j.fixed_view_mut::<3, 7>(0, 0).copy_from(&jv);
        j.fixed_view_mut::<3, 7>(3, 0).copy_from(&jw);
        j
    }

    /// Joint-space inertia contributed by a body of `mass_kg` whose centre of mass is at `local` in a
    /// segment's frame, with principal inertia `own_inertia_kg_m2` along that frame's axes (zero for a point).
    pub fn body_inertia(
        &self,
        q: &Vec7,
        segment: Segment,
        local: &Vector3<f64>,
        mass_kg: f64,
        own_inertia_kg_m2: [f64; 3],
    ) -> Mat7 {
        let (jv, jw) = self.local_point_jacobian(q, segment, local);
        let rot = self.frames(q)[segment.frame()].rotation;
        let ic = Matrix3::from_diagonal(&Vector3::from(own_inertia_kg_m2));
        let world = rot * ic * rot.transpose();
        jv.transpose() * jv * mass_kg + jw.transpose() * world * jw
    }

    /// Joint-space inertia of the limb (kg·m²), exactly symmetric.
    ///
    /// ```
    /// let model = tremorplan::Model::embedded_default().unwrap();
    /// let chain = model.chain.as_ref().unwrap();
    /// let i = chain.inertia(&model.postures[0].angles_rad);
    /// assert_eq!(i, model.postures[0].inertia); // the default model's inertia is this chain's
    /// ```
    pub fn inertia(&self, q: &Vec7) -> Mat7 {
        let mut m = Mat7::zeros();
        for s in Segment::ALL {
            let p = self.anthropometry.segment(s);
            let com = self
                .segment_point(s, p.com_from_proximal_m)
                .expect("validated: centre of mass lies on the segment");
            m += self.body_inertia(q, s, &com, p.mass_kg, p.inertia_kg_m2);
        }
        (m + m.transpose()) * 0.5
    }
}
