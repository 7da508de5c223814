//! Posture sweeps: gains along a path through posture space, one DH angle varied from a starting posture.
//!
//! Every point of the path, the starting angle included, takes its moment arms from the model's moment-arm
//! surface and its inertia and hand Jacobian from the chain ([`crate::Model::posture_at`]), so the curve is
//! one consistent function of the angle; D and K are the starting posture's (a locked joint stays locked).

use serde::Serialize;

use crate::dof::{Dof, MUSCLE_NAMES, N_MUSCLES};
use crate::error::{Error, Result};
use crate::model::{Model, Posture};
use crate::propagation::{PostureResponse, Stage};

/// Most points in one sweep.
pub const MAX_POINTS: usize = 1000;

/// Gains along a sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The starting posture's label.
    pub from: String,
    /// The varied DOF.
    pub dof: Dof,
    /// Frequency (Hz).
    pub frequency_hz: f64,
    /// Stage (rotation or hand).
    pub stage: Stage,
    /// The varied angle at each point (degrees).
    pub angles_deg: Vec<f64>,
    /// `gains[point][muscle * n_outputs + output]` in the stage's unit.
    pub gains: Vec<Vec<f64>>,
}

/// One row of a sweep table.
#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    /// The varied DOF.
    pub dof: &'static str,
    /// Its angle (degrees).
    pub angle_deg: f64,
    /// Muscle.
    pub muscle: &'static str,
    /// Output (DOF or hand axis).
    pub output: &'static str,
    /// Gain (rad/MVC or m/MVC).
    pub gain: f64,
}

/// The angles START, START + STEP, … up to STOP (degrees, inclusive within a rounding tolerance).
///
/// ```
/// let a = tremorplan::analysis::sweep::angle_grid(0.0, 130.0, 5.0).unwrap();
/// assert_eq!((a.len(), a[26]), (27, 130.0));
/// assert!(tremorplan::analysis::sweep::angle_grid(10.0, 0.0, 5.0).is_err());
/// ```
pub fn angle_grid(start_deg: f64, stop_deg: f64, step_deg: f64) -> std::result::Result<Vec<f64>, String> {
    if !(start_deg.is_finite() && stop_deg.is_finite() && step_deg.is_finite()) {
        return Err("START, STOP and STEP must be finite numbers of degrees".into());
    }
    if step_deg <= 0.0 {
        return Err(format!("STEP must be positive, found {step_deg}"));
    }
    if stop_deg < start_deg {
        return Err(format!("STOP ({stop_deg}) must not be below START ({start_deg})"));
    }
    let n = ((stop_deg - start_deg) / step_deg + 1e-9).floor() + 1.0;
    if n > MAX_POINTS as f64 {
        return Err(format!(
            "{n} points: at most {MAX_POINTS} per sweep (use a larger STEP)"
        ));
    }
    Ok((0..n as usize).map(|k| start_deg + step_deg * k as f64).collect())
}

/// Gains of every muscle–output pair of `stage` at `frequency_hz` along the path that varies `dof` of
/// `from` over `angles_deg`. An angle outside the surface's range is an error naming the point's posture
/// label, the OpenSim coordinate and the range.
///
/// ```
/// use tremorplan::{Dof, Stage};
/// let model = tremorplan::Model::embedded_default().unwrap();
/// let s = tremorplan::analysis::sweep::sweep(&model, &model.postures[2], Dof::Efe, &[60.0, 90.0], 6.0, Stage::Rotation).unwrap();
/// assert_eq!(s.gains.len(), 2);
/// assert!(s.gains[1][28 * 7 + 5] > 0.5); // FCU → WFE at 90° elbow flexion (rad/MVC)
/// ```
pub fn sweep(
    model: &Model,
    from: &Posture,
    dof: Dof,
    angles_deg: &[f64],
    frequency_hz: f64,
    stage: Stage,
) -> Result<Sweep> {
    if !matches!(stage, Stage::Rotation | Stage::Hand) {
        return Err(Error::usage(
            "--stage",
            format!("a sweep shows rotation or hand gains, found {}", stage.name()),
        ));
    }
    let n_out = stage.output_names().len();
    let mut gains = Vec::with_capacity(angles_deg.len());
    for &a in angles_deg {
        let posture = point(model, from, dof, a)?;
        let r = PostureResponse::compute(model, &posture, frequency_hz)?;
        let mut g = vec![0.0; N_MUSCLES * n_out];
        for j in 0..N_MUSCLES {
            for o in 0..n_out {
                g[j * n_out + o] = r.value(stage, j, o).map_or(0.0, |v| v.norm());
            }
        }
        gains.push(g);
    }
    let s = Sweep {
        from: from.label(),
        dof,
        frequency_hz,
        stage,
        angles_deg: angles_deg.to_vec(),
        gains,
    };
    crate::finite::ensure_finite(&s.gains, "sweep gains")?;
    Ok(s)
}

/// The posture at one point of the path.
fn point(model: &Model, from: &Posture, dof: Dof, angle_deg: f64) -> Result<Posture> {
    let mut angles = from.angles_rad;
    angles[dof.index()] = angle_deg.to_radians();
    let label = format!("{} with {} = {angle_deg}°", from.label(), dof.name());
    let mut p = model.posture_at(&label, angles)?;
    p.damping = from.damping;
    p.stiffness = from.stiffness;
    Ok(p)
}

impl Sweep {
    /// Output names of the stage.
    pub fn outputs(&self) -> Vec<&'static str> {
        self.stage.output_names()
    }

    /// The `n` muscle–output pairs with the largest gain anywhere on the path, largest first, as
    /// (muscle, output) indices.
    pub fn top_pairs(&self, n: usize) -> Vec<(usize, usize)> {
        let n_out = self.outputs().len();
        let mut peak: Vec<(usize, f64)> = (0..N_MUSCLES * n_out)
            .map(|k| (k, self.gains.iter().map(|g| g[k]).fold(0.0, f64::max)))
            .collect();
        peak.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        peak.into_iter().take(n).map(|(k, _)| (k / n_out, k % n_out)).collect()
    }

    /// The table: one row per point and pair.
    pub fn rows(&self) -> Vec<SweepRow> {
        let outputs = self.outputs();
        let mut rows = Vec::with_capacity(self.gains.len() * self.gains.first().map_or(0, Vec::len));
        for (a, g) in self.angles_deg.iter().zip(&self.gains) {
            for (j, muscle) in MUSCLE_NAMES.iter().enumerate() {
                for (o, output) in outputs.iter().enumerate() {
                    rows.push(SweepRow {
                        dof: self.dof.name(),
                        angle_deg: *a,
                        muscle,
                        output,
                        gain: g[j * outputs.len() + o],
                    });
                }
            }
        }
        rows
    }

    /// The largest relative change of a pair's gain between neighbouring points, over the `n` top pairs:
    /// (change, pair, angle of the step's start). Relative to the pair's largest gain on the path, so that a
    /// gain passing through zero does not count as a jump.
    pub fn largest_step(&self, n: usize) -> Option<(f64, (usize, usize), f64)> {
        let n_out = self.outputs().len();
        let mut worst: Option<(f64, (usize, usize), f64)> = None;
        for (j, o) in self.top_pairs(n) {
            let k = j * n_out + o;
            let peak = self.gains.iter().map(|g| g[k]).fold(0.0, f64::max);
            for (w, pair) in self.gains.windows(2).enumerate() {
                let change = (pair[1][k] - pair[0][k]).abs() / peak;
                if worst.is_none_or(|(c, _, _)| change > c) {
                    worst = Some((change, (j, o), self.angles_deg[w]));
                }
            }
        }
        worst
    }
}
