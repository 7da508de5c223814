//! The inference from an inertial sensor's recording: its measured cross-spectra
//! ([`super::sensor_spectrum`]) fitted through the sensor's map H ([`super::sensor`]), with the mounting
//! given or profiled out.
//!
//! **An unknown mounting.** The sensor's mean specific force is gravity, "up" in its axes; at the posture the
//! patient held, that leaves one angle ψ of the mounting free (a turn about the vertical,
//! [`super::sensor::gravity_mounting`]). ψ is a nuisance parameter, profiled: χ²(ψ) of the fit on a grid of
//! [`COARSE_STEPS`] values and refined by golden-section search about the best (both with a quick fit: two
//! alternating rounds), then scanned in [`FINE_STEP_DEG`] steps on both sides with the full fit. Every ψ
//! whose χ² lies within the intervals' threshold Δ of the search's best is consistent with the recording; the
//! fit reported is at the minimum of the full χ² within one scan step of the scan's lowest point (the quick
//! search can stop a few degrees off a sharp minimum); each muscle's interval is the union of its intervals
//! there, at the search's best and at the two ends of the consistent range (each taken at its own χ²_min + Δ:
//! conservative), and so is each group's. Without an accelerometer, gravity cannot pin the mounting down: the
//! mounting must then be given.
//!
//! **A given mounting.** The measured gravity is compared with the one the posture and the mounting predict:
//! the angle between them says how far the forearm's (or the hand's) actual posture was from the one given
//! ([`MountingReport::gravity_angle_deg`]), and is a warning above [`GRAVITY_TOLERANCE_DEG`].
//!
//! **A second search.** The quick fit's χ² can be flat over ψ where the full fit's basin is a few degrees wide,
//! so that the search above stops in a wrong basin. Where its fit is poorer than [`DENSE_SEARCH_REDUCED_CHI2`],
//! ψ is searched again with full fits on a grid every [`DENSE_STEP_DEG`] (and the golden section on them);
//! the second search's profile is reported when its fit is no longer poor and the first's best lies beyond its
//! threshold ([`MountingReport::dense_search`]).

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use serde::Serialize;

pub use super::band::BandCut;
use super::fit::{fit_chi2, infer_with_sets};
use super::observation::{ChannelMap, EstimateNoise, Observation, SensorChannels};
use super::sensor::{Identifiability, SensorModel, SensorSite, gravity_mounting, identifiability};
use super::sensor_spectrum::SensorSpectrum;
use super::{Inference, InferenceSettings};
use crate::dof::N_MUSCLES;
use crate::error::{Error, Result};
use crate::kinematics::Chain;
use crate::model::{Model, Posture};

/// Coarse grid of the mounting angle ψ (16: every 22.5°).
pub const COARSE_STEPS: usize = 16;

/// Golden-section steps after the coarse grid.
pub const GOLDEN_STEPS: usize = 6;

/// The scan's step about the best ψ (degrees).
pub const FINE_STEP_DEG: f64 = 4.0;

/// The widest scan on each side of the best ψ (degrees); coarse points beyond it whose quick χ² is within the
/// threshold are consistent too, and their intervals join the union.
pub const FINE_SPAN_DEG: f64 = 45.0;

/// A profile whose fit is poorer than this reduced χ² is searched again with full fits
/// ([`DENSE_STEP_DEG`]): the quick fit's χ² can be flat over ψ where the full fit's basin is a few degrees
/// wide (a clean, small tremor: a synthetic watch of PT 0.01 MVC, 40 s at 30 dB, quick χ² 7.6–9.0 million
/// over the whole circle, full χ² 8,600 in its basin at 25° and 0.25–0.34 million elsewhere; the quick search
/// stopped at 6°, reduced χ² 370, and named TMIN). 2 is where the sensor study calls a fit poor.
pub const DENSE_SEARCH_REDUCED_CHI2: f64 = 2.0;

/// The step of the full fits' grid of a second search (degrees).
pub const DENSE_STEP_DEG: f64 = 5.0;

/// A given mounting's gravity more than this far (degrees) from the measured one is a warning: twice a
/// goniometer's error at the forearm, as [`crate::inference::warnings::POSTURE_TOLERANCE_RAD`].
pub const GRAVITY_TOLERANCE_DEG: f64 = 20.0;

/// The mounting: given (sensor axes in the segment's link frame) or unknown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mounting {
    /// Known.
    Known(Matrix3<f64>),
    /// Unknown: profiled (module docs).
    Unknown,
}

/// Where the sensor is and how it is mounted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorSetup {
    /// The site.
    pub site: SensorSite,
    /// Distance from the segment's proximal joint centre (m).
    pub distance_m: f64,
    /// Offset from the segment's long axis, in its link frame (m; [`SensorModel::offset_m`]).
    pub offset_m: Vector3<f64>,
    /// The mounting.
    pub mounting: Mounting,
}

/// One point of the mounting's profile.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct ProfilePoint {
    /// ψ (degrees, in [0, 360)).
    pub psi_deg: f64,
    /// χ² of the fit at ψ.
    pub chi2: f64,
    /// Whether χ² is the quick fit's (the coarse grid: at least the converged χ²) rather than the full fit's.
    pub quick: bool,
}

/// What the fit made of the mounting.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct MountingReport {
    /// Whether it was given.
    pub given: bool,
    /// The mounting of the reported fit (sensor axes in the segment's link frame, columns), row by row.
    pub mounting: [[f64; 3]; 3],
    /// The best ψ (degrees), when profiled.
    pub psi_deg: Option<f64>,
    /// Every ψ evaluated whose χ² is within the threshold of the best (degrees), when profiled.
    pub consistent_psi_deg: Vec<f64>,
    /// χ²(ψ) at every ψ evaluated, in increasing ψ.
    pub profile: Vec<ProfilePoint>,
    /// Whether the fit is the second search's: ψ searched again on a grid of full fits every
    /// [`DENSE_STEP_DEG`], because the first search's fit was poorer than [`DENSE_SEARCH_REDUCED_CHI2`], the
    /// second's is not, and the first's best lay outside the second's consistent range (a different basin).
    pub dense_search: bool,
    /// The measured mean specific force (m/s², sensor axes), with an accelerometer.
    pub gravity_measured_m_s2: Option<[f64; 3]>,
    /// Its magnitude (m/s²): 9.81 for a sensor that was still on average.
    pub gravity_norm_m_s2: Option<f64>,
    /// The angle (degrees) between the measured gravity and the one the posture and mounting predict (0 when
    /// the mounting was fitted to it).
    pub gravity_angle_deg: Option<f64>,
}

/// The sensor's part of an inference: where it was, what it measured, what it can and cannot identify.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct SensorReport {
    /// The site.
    pub site: SensorSite,
    /// Distance from the segment's proximal joint centre (m).
    pub distance_m: f64,
    /// Offset from the segment's long axis, in its link frame (m; zero: on the axis).
    pub offset_m: [f64; 3],
    /// The channels fitted.
    pub channels: Vec<String>,
    /// Which samples were used (`all`, or the tremor windows).
    pub windows: String,
    /// Welch segments averaged, and their effective number.
    pub segments: usize,
    /// Effective segments.
    pub effective_segments: f64,
    /// Seconds of samples used.
    pub used_s: f64,
    /// The grid rate (Hz).
    pub rate_hz: f64,
    /// The mounting.
    pub mounting: MountingReport,
    /// What H sees of the joint rotations, at the peak frequency.
    pub identifiability: Identifiability,
    /// The same in sentences.
    pub statements: Vec<String>,
    /// Set when the default band was changed: its lower edge moved below a peak near it, or its top cut below the
    /// accelerometer's second harmonic
    /// ([`crate::inference::sensor_run::infer_sensor_with_band_rule`]); `None` when the band fitted is the one
    /// asked for.
    pub band_cut: Option<BandCut>,
}

impl SensorReport {
    /// Where the sensor sat, in words: "at 0.245 m from its proximal joint centre, on the segment's long axis",
    /// or "..., 0.020 m off the segment's long axis (-0.020, 0.000, 0.000 m in its link frame)".
    pub fn placement(&self) -> String {
        let o = Vector3::from(self.offset_m);
        let along = format!("at {:.3} m from its proximal joint centre", self.distance_m);
        if o.norm() == 0.0 {
            format!("{along}, on the segment's long axis")
        } else {
            format!(
                "{along}, {:.3} m off the segment's long axis ({:.3}, {:.3}, {:.3} m in its link frame)",
                o.norm(),
                o.x,
                o.y,
                o.z
            )
        }
    }
}

/// The observation of a sensor's spectra through `sensor` at `posture`.
pub fn sensor_observation(
    spectrum: &SensorSpectrum,
    sensor: &SensorModel,
    chain: &Chain,
    posture: Posture,
) -> Result<Observation> {
    if sensor.channels() != spectrum.channels {
        return Err(Error::Invalid {
            location: crate::error::Location::file(&spectrum.source),
            message: format!(
                "the sensor model has {} channels, the recording {}",
                sensor.channels(),
                spectrum.channels
            ),
        });
    }
    let per_bin = spectrum
        .frequencies_hz
        .iter()
        .map(|&f| sensor.map(chain, &posture.angles_rad, f))
        .collect::<Result<Vec<_>>>()?;
    let (names, units) = sensor.channel_names_units();
    Ok(Observation {
        source: spectrum.source.clone(),
        posture,
        map: ChannelMap::Sensor(SensorChannels { names, units, per_bin }),
        frequencies_hz: spectrum.frequencies_hz.clone(),
        resolution_hz: spectrum.resolution_hz,
        measured: spectrum.measured.clone(),
        noise: EstimateNoise::Welch {
            effective_segments: spectrum.effective_segments,
        },
        peak_hz: spectrum.peak_hz(),
        has_phases: true,
        noise_floor: true,
    })
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}

/// Infers the drive from a sensor's spectra (module docs), `posture` the posture the patient held.
pub fn infer_sensor(
    model: &Model,
    spectrum: &SensorSpectrum,
    setup: &SensorSetup,
    posture: &Posture,
    settings: &InferenceSettings,
    windows: &str,
) -> Result<(Inference, SensorReport)> {
    let chain = model.chain.as_ref().ok_or_else(|| {
        Error::usage(
            "--model",
            "the model has no kinematic chain (kinematics.toml): a sensor needs one",
        )
    })?;
    let accelerometer = spectrum.channels == 6;
    let q0 = posture.angles_rad;
    let sensor_at =
        |m: Matrix3<f64>| SensorModel::new(setup.site, setup.distance_m, m, accelerometer).with_offset(setup.offset_m);
    let observe = |m: Matrix3<f64>| sensor_observation(spectrum, &sensor_at(m), chain, posture.clone());
    let gravity = spectrum.mean_acc();
    let (inference, mounting) = match setup.mounting {
        Mounting::Known(m) => {
            let inference = infer_with_sets(model, &[observe(m)?], settings, &[])?.0;
            let angle = gravity.map(|g| {
                let predicted = sensor_at(m).gravity_in_sensor(chain, &q0);
                predicted.angle(&g).to_degrees()
            });
            let report = MountingReport {
                given: true,
                mounting: rows(&m),
                psi_deg: None,
                consistent_psi_deg: Vec::new(),
                profile: Vec::new(),
                dense_search: false,
                gravity_measured_m_s2: gravity.map(|g| [g.x, g.y, g.z]),
                gravity_norm_m_s2: gravity.map(|g| g.norm()),
                gravity_angle_deg: angle,
            };
            (inference, report)
        }
        Mounting::Unknown => {
            let Some(g) = gravity else {
                return Err(Error::usage(
                    "--mounting",
                    format!(
                        "{}: the mounting is unknown and the recording has no accelerometer, so gravity cannot \
                         constrain it; give the sensor's axes in the segment's frame (e.g. --mounting +x,+y,+z)",
                        spectrum.source
                    ),
                ));
            };
            let first = profile_mounting(model, chain, setup, posture, settings, &g, &observe, false)?;
            if first.0.reduced_chi2 > DENSE_SEARCH_REDUCED_CHI2 {
                // It replaces the first only where it explains the recording (its fit no longer poor) and the
                // first's best is not consistent with its own (χ² beyond its threshold: a different basin, not
                // the same one found again a little lower). Where both fits are poor the model does not hold,
                // and a lower χ² in another basin is no better evidence of the mounting (the sensor study: such
                // replacements lost more planted muscles than they found). A second search that fails leaves
                // the first standing.
                match profile_mounting(model, chain, setup, posture, settings, &g, &observe, true) {
                    Ok(dense)
                        if dense.0.reduced_chi2 <= DENSE_SEARCH_REDUCED_CHI2
                            && dense.0.chi2_min + dense.0.threshold < first.0.chi2_min =>
                    {
                        dense
                    }
                    Ok(_) | Err(Error::Solver(_)) => first,
                    Err(e) => return Err(e),
                }
            } else {
                first
            }
        }
    };
    let m = Matrix3::from_fn(|i, j| mounting.mounting[i][j]);
    let peak = inference.recordings.first().map(|r| r.peak_hz).unwrap_or(6.0);
    let identifiability = identifiability(&sensor_at(m).map(chain, &q0, peak)?);
    let statements = statements(setup.site, accelerometer, &identifiability, &inference);
    let (names, _) = sensor_at(m).channel_names_units();
    let report = SensorReport {
        site: setup.site,
        distance_m: setup.distance_m,
        offset_m: setup.offset_m.into(),
        channels: names,
        windows: windows.to_string(),
        segments: spectrum.segments,
        effective_segments: spectrum.effective_segments,
        used_s: spectrum.used_s,
        rate_hz: spectrum.rate_hz,
        mounting,
        identifiability,
        statements,
        band_cut: None,
    };
    Ok((inference, report))
}

/// Golden-section search of `f` (a function of ψ in degrees, wrapped to [0, 360)) over [a, b] in `steps`
/// steps: the better of the last two points, (ψ, f(ψ)).
fn golden_section(f: &dyn Fn(f64) -> Result<f64>, mut a: f64, mut b: f64, steps: usize) -> Result<(f64, f64)> {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
    let (mut fc, mut fd) = (f(wrap_deg(c))?, f(wrap_deg(d))?);
    for _ in 0..steps {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(wrap_deg(c))?;
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(wrap_deg(d))?;
        }
    }
    Ok(if fc < fd { (wrap_deg(c), fc) } else { (wrap_deg(d), fd) })
}

fn wrap_deg(d: f64) -> f64 {
    d.rem_euclid(360.0)
}

/// The profile of ψ (module docs); `dense`: the coarse grid and the golden section with full fits, the grid
/// every [`DENSE_STEP_DEG`] (the second search).
#[allow(clippy::too_many_arguments)]
fn profile_mounting(
    model: &Model,
    chain: &Chain,
    setup: &SensorSetup,
    posture: &Posture,
    settings: &InferenceSettings,
    g: &nalgebra::Vector3<f64>,
    observe: &(dyn Fn(Matrix3<f64>) -> Result<Observation> + Sync),
    dense: bool,
) -> Result<(Inference, MountingReport)> {
    let q0 = posture.angles_rad;
    let mounting_at = |deg: f64| gravity_mounting(chain, &q0, setup.site, g, deg.to_radians());
    // A mounting far from the truth can make the fit's program ill-posed for the solver: such a ψ fits
    // nothing, so it counts as χ² = ∞ (it is never the best, never consistent).
    let solved = |r: Result<f64>| match r {
        Err(Error::Solver(_)) => Ok(f64::INFINITY),
        other => other,
    };
    let chi2_at = |deg: f64| -> Result<f64> { solved(fit_chi2(model, &[observe(mounting_at(deg))?], settings, false)) };
    let quick_at = |deg: f64| -> Result<f64> { solved(fit_chi2(model, &[observe(mounting_at(deg))?], settings, true)) };
    let steps = if dense {
        (360.0 / DENSE_STEP_DEG).round() as usize
    } else {
        COARSE_STEPS
    };
    let grid_at = |deg: f64| if dense { chi2_at(deg) } else { quick_at(deg) };
    let coarse: Vec<(f64, f64)> = (0..steps)
        .into_par_iter()
        .map(|k| {
            let psi_deg = k as f64 * 360.0 / steps as f64;
            grid_at(psi_deg).map(|chi2| (psi_deg, chi2))
        })
        .collect::<Result<Vec<(f64, f64)>>>()?;
    let best = coarse
        .iter()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .copied()
        .expect("a grid");
    // Golden-section search of the grid's χ² in [best − step, best + step].
    let step = 360.0 / steps as f64;
    let (psi_star, _) = golden_section(&grid_at, best.0 - step, best.0 + step, GOLDEN_STEPS)?;
    let star = ProfilePoint {
        psi_deg: psi_star,
        chi2: chi2_at(psi_star)?,
        quick: false,
    };
    let mut points = vec![star];
    let (best_inference, _) = infer_with_sets(model, &[observe(mounting_at(star.psi_deg))?], settings, &[])?;
    let limit = best_inference.chi2_min.min(star.chi2) + best_inference.threshold;
    // Scan both sides until χ² leaves the threshold.
    for side in [-1.0, 1.0] {
        let mut k = 1.0;
        while k * FINE_STEP_DEG <= FINE_SPAN_DEG {
            let psi_deg = wrap_deg(star.psi_deg + side * k * FINE_STEP_DEG);
            let chi2 = chi2_at(psi_deg)?;
            points.push(ProfilePoint {
                psi_deg,
                chi2,
                quick: false,
            });
            if chi2 > limit {
                break;
            }
            k += 1.0;
        }
    }
    // Coarse points far from the best: their quick χ² is at least the converged one, so one within the
    // threshold is consistent for certain (one just above it might be too: a limit of the search).
    let scanned = |p: f64| {
        let d = wrap_deg(p - star.psi_deg);
        d.min(360.0 - d) <= FINE_SPAN_DEG + 1e-9
    };
    let far: Vec<f64> = coarse
        .iter()
        .filter(|(p, c)| *c <= limit && !scanned(*p))
        .map(|(p, _)| *p)
        .collect();
    points.extend(
        coarse
            .iter()
            .filter(|(p, _)| !scanned(*p))
            .map(|&(psi_deg, chi2)| ProfilePoint {
                psi_deg,
                chi2,
                quick: !dense,
            }),
    );
    points.sort_by(|a, b| a.psi_deg.total_cmp(&b.psi_deg));
    points.dedup_by(|a, b| (a.psi_deg - b.psi_deg).abs() < 1e-9);
    let consistent: Vec<f64> = points
        .iter()
        .filter(|p| p.chi2 <= limit && (p.psi_deg - star.psi_deg).abs() > 1e-9)
        .map(|p| p.psi_deg)
        .collect();
    // The intervals at the scan's two ends (the extremes of the consistent range on either side) and at the
    // best: a muscle's interval moves smoothly with ψ, so its union over the range is reached at or near them.
    let signed = |p: f64| {
        let d = wrap_deg(p - star.psi_deg);
        if d > 180.0 { d - 360.0 } else { d }
    };
    let mut ends: Vec<f64> = Vec::new();
    for pick in [
        consistent
            .iter()
            .copied()
            .min_by(|x, y| signed(*x).total_cmp(&signed(*y))),
        consistent
            .iter()
            .copied()
            .max_by(|x, y| signed(*x).total_cmp(&signed(*y))),
    ]
    .into_iter()
    .chain(far.iter().copied().map(Some))
    .flatten()
    {
        if !ends.contains(&pick) {
            ends.push(pick);
        }
    }
    // The quick search can stop a few degrees off a sharp minimum (a clean recording pins ψ to a degree or two):
    // the lowest χ² of the full scan is then the fit reported, and the intervals at the search's best join the
    // union with the ends' (so that the intervals stay at least as wide as the search's own: moving the best
    // alone lowered the synthetic study's coverage, README "Wearable sensors").
    let mut lowest = *points
        .iter()
        .filter(|p| !p.quick)
        .min_by(|a, b| a.chi2.total_cmp(&b.chi2))
        .expect("the best is a point");
    // The minimum lies within a scan step of the lowest point: a golden section of the full χ² there.
    let (psi, chi2) = golden_section(
        &chi2_at,
        lowest.psi_deg - FINE_STEP_DEG,
        lowest.psi_deg + FINE_STEP_DEG,
        GOLDEN_STEPS,
    )?;
    if chi2 < lowest.chi2 {
        lowest = ProfilePoint {
            psi_deg: psi,
            chi2,
            quick: false,
        };
        points.push(lowest);
        points.sort_by(|a, b| a.psi_deg.total_cmp(&b.psi_deg));
    }
    let (reported, best_inference) = if lowest.chi2 < star.chi2 {
        match infer_with_sets(model, &[observe(mounting_at(lowest.psi_deg))?], settings, &[]) {
            Ok((at_lowest, _)) => {
                if !ends.contains(&star.psi_deg) {
                    ends.push(star.psi_deg);
                }
                (lowest, at_lowest)
            }
            Err(Error::Solver(_)) => (star, best_inference),
            Err(e) => return Err(e),
        }
    } else {
        (star, best_inference)
    };
    ends.retain(|&p| p != reported.psi_deg);
    let sets: Vec<Vec<usize>> = best_inference.groups.iter().map(|g| g.indices.clone()).collect();
    // An end whose interval programs the solver cannot finish is left out of the union (the scan's next
    // point inward is used instead).
    let others: Vec<(Inference, Vec<(f64, f64)>)> = ends
        .par_iter()
        .map(|&psi| {
            let mut at = psi;
            loop {
                match infer_with_sets(model, &[observe(mounting_at(at))?], settings, &sets) {
                    Err(Error::Solver(_)) if (signed(at)).abs() > FINE_STEP_DEG => {
                        at = wrap_deg(at - signed(at).signum() * FINE_STEP_DEG);
                    }
                    Err(Error::Solver(_)) => return Ok(None),
                    other => return other.map(Some),
                }
            }
        })
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .flatten()
        .collect();
    let mut inference = best_inference;
    for (other, group_intervals) in &others {
        for j in 0..N_MUSCLES {
            let (m, o) = (&mut inference.muscles[j], &other.muscles[j]);
            m.min_mvc = m.min_mvc.min(o.min_mvc);
            m.max_mvc = m.max_mvc.max(o.max_mvc);
            m.bounded &= o.bounded;
        }
        for (group, (lo, hi)) in inference.groups.iter_mut().zip(group_intervals) {
            group.combined_min_mvc = group.combined_min_mvc.min(*lo);
            group.combined_max_mvc = group.combined_max_mvc.max(*hi);
        }
    }
    let mut all_consistent = consistent.clone();
    for p in [star.psi_deg, reported.psi_deg] {
        if !all_consistent.contains(&p) {
            all_consistent.push(p);
        }
    }
    all_consistent.sort_by(f64::total_cmp);
    let m = mounting_at(reported.psi_deg);
    let report = MountingReport {
        given: false,
        mounting: rows(&m),
        psi_deg: Some(reported.psi_deg),
        consistent_psi_deg: all_consistent,
        profile: points,
        dense_search: dense,
        gravity_measured_m_s2: Some([g.x, g.y, g.z]),
        gravity_norm_m_s2: Some(g.norm()),
        gravity_angle_deg: Some(0.0),
    };
    Ok((inference, report))
}

/// Plain sentences of what the sensor can and cannot tell.
fn statements(site: SensorSite, accelerometer: bool, id: &Identifiability, inference: &Inference) -> Vec<String> {
    let mut out = Vec::new();
    let what = match (site, accelerometer) {
        (SensorSite::Forearm, true) => "a gyroscope and accelerometer on the forearm",
        (SensorSite::Forearm, false) => "a gyroscope on the forearm",
        (SensorSite::Hand, true) => "a gyroscope and accelerometer on the hand",
        (SensorSite::Hand, false) => "a gyroscope on the hand",
    };
    out.push(format!(
        "{what} sees {} independent combinations of the 7 joint rotations (rank of H at the peak)",
        id.rank
    ));
    if !id.invisible.is_empty() {
        out.push(format!(
            "it cannot see {} at all: the segment does not move with {}",
            id.invisible.join(", "),
            if id.invisible.len() == 1 { "it" } else { "them" }
        ));
    }
    let partial: Vec<String> = id
        .visibility
        .iter()
        .enumerate()
        .filter(|(_, v)| **v >= 1e-6 && **v < 0.99)
        .map(|(k, v)| format!("{} ({:.0} %)", crate::dof::DOF_NAMES[k], 100.0 * v))
        .collect();
    if !partial.is_empty() {
        out.push(format!(
            "it sees only part of {} (the share of each DOF's rotation in H's row space): they mix in the channels",
            partial.join(", ")
        ));
    }
    for n in &id.null_space {
        if n.len() > 1 {
            let terms: Vec<String> = n.iter().map(|(d, c)| format!("{c:+.2} {d}")).collect();
            out.push(format!("the rotation {} moves no channel", terms.join(" ")));
        }
    }
    if !inference.groups.is_empty() {
        out.push(format!(
            "{} groups of muscles cannot be told apart (their combined drive is reported): {}",
            inference.groups.len(),
            inference
                .groups
                .iter()
                .map(|g| g.muscles.join("/"))
                .collect::<Vec<_>>()
                .join("; ")
        ));
    }
    let unbounded = inference.muscles.iter().filter(|m| !m.bounded).count();
    if unbounded > 0 {
        out.push(format!(
            "{unbounded} muscles are not bounded below the cap: the sensor barely sees them (wrist muscles from a \
             forearm sensor)"
        ));
    }
    out
}
