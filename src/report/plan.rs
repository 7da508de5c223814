//! Outputs of `tremorplan design` and `evaluate`: plan.json, report.md and SVG heatmaps (gains of the
//! objective's stage before, after and their change; tremor change per posture and DOF).
//!
//! `report.md` puts what a clinician must see first: warnings, the recommendation, then every output or DOF
//! whose tremor rises over the whole scenario, in bold; then the posture × DOF table of changes, and summaries
//! of the case and relationship tiers (all of them are in plan.json).

use std::fmt::Write as _;

use serde::Serialize;
use sha2::{Digest, Sha256};

use super::{json_bytes, ColourScale, Heatmap, Provenance};
use crate::dof::Vec50;
use crate::dof::{DOF_NAMES, MUSCLE_NAMES, N_MUSCLES};
use crate::error::{count, Result};
use crate::output::OutputDir;
use crate::plan::flags::{relationships_by_pair, Flag, FlagReport};
use crate::plan::spec::{Drive, Output};
use crate::plan::{PlannedDevice, Problem};
use crate::propagation::Stage;
use crate::sensitivity::STRUCTURAL_ZERO;

/// Everything `plan.json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct PlanRecord<'a, S: Serialize> {
    /// tremorplan and model provenance.
    pub provenance: Provenance,
    /// The spec file and its SHA-256.
    pub spec: (String, String),
    /// The measured-drive file and its SHA-256, if any.
    pub drive_file: Option<(String, String)>,
    /// `design` or `evaluate`.
    pub command: &'static str,
    /// Scenario summary.
    pub scenario: serde_json::Value,
    /// Devices and magnitudes.
    pub devices: &'a [PlannedDevice],
    /// Φ before.
    pub objective_before: f64,
    /// Φ after.
    pub objective_after: f64,
    /// Relative change of Φ (%).
    pub objective_change_pct: f64,
    /// Warnings (solver statuses, limits broken, devices sharing a DOF), also at the top of report.md.
    pub warnings: &'a [String],
    /// Comparison and flags, in tiers.
    pub comparison: &'a FlagReport,
    /// Solver record (starts, iterations, statuses, evaluations), if designed.
    pub solver: Option<S>,
    /// A robust design: the nominal and robust designs on a held-out population.
    pub robust: Option<&'a crate::plan::population::DesignComparison>,
}

/// What a plan's outputs are made of.
pub struct PlanOutputs<'a, S: Serialize> {
    /// `design` or `evaluate`.
    pub command: &'static str,
    /// The compiled problem.
    pub problem: &'a Problem<'a>,
    /// Planned devices.
    pub devices: &'a [PlannedDevice],
    /// Impedance magnitudes after.
    pub x_after: &'a [f64],
    /// Drive scale factors after.
    pub scale_after: &'a Vec50,
    /// The comparison with no intervention.
    pub comparison: &'a FlagReport,
    /// Solver record.
    pub solver: Option<S>,
    /// One paragraph on how the plan was found.
    pub solver_summary: Option<String>,
    /// Warnings to show first.
    pub warnings: &'a [String],
    /// A robust design: the nominal and robust designs on a held-out population.
    pub robust: Option<&'a crate::plan::population::DesignComparison>,
}

/// SHA-256 of bytes, hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// Weighted mean over the scenario's cases of the effective gains |Y_oj| s_j of the objective's stage (rotation:
/// 7 DOF; hand: 3 axes), as `gains[muscle][output]` (rad/MVC or m/MVC).
pub fn scenario_gains(problem: &Problem, x: &[f64], scale: &Vec50) -> Result<Vec<Vec<f64>>> {
    let n_out = problem.n_outputs();
    let mut m = vec![vec![0.0; n_out]; N_MUSCLES];
    for (c, case) in problem.cases.iter().enumerate() {
        let (_, g) = problem.response(c, x)?;
        for (o, row) in problem.output_rows(c, &g).iter().enumerate() {
            for j in 0..N_MUSCLES {
                m[j][o] += case.weight * row[j].norm() * scale[j];
            }
        }
    }
    Ok(m)
}

/// A plan's name for titles: the spec file's stem.
fn plan_name(problem: &Problem) -> String {
    problem
        .spec
        .path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "plan".into())
}

fn pct_text(p: Option<f64>) -> String {
    match p {
        Some(p) => format!("{p:+.1} %"),
        None => "new (was 0)".into(),
    }
}

fn flag_where(f: &Flag) -> String {
    match (f.posture, f.frequency_hz) {
        (None, _) => "whole scenario".into(),
        (Some(p), None) => format!("posture {p}, over the band"),
        (Some(p), Some(hz)) => format!("posture {p}, {hz} Hz"),
    }
}

fn flag_what(f: &Flag) -> String {
    let kind = match f.stage {
        Stage::Hand => "hand",
        _ => "",
    };
    match f.muscle {
        Some(m) => format!("{m} → {}", f.output),
        None if kind.is_empty() => f.output.to_string(),
        None => format!("{kind} {}", f.output),
    }
}

fn unit_of(stage: Stage) -> &'static str {
    match stage {
        Stage::Hand => "m",
        _ => "rad",
    }
}

/// Writes plan.json, report.md and the heatmaps into `folder` (committed by the caller).
pub fn write_plan<S: Serialize>(folder: &mut OutputDir, outputs: PlanOutputs<S>) -> Result<()> {
    let problem = outputs.problem;
    let spec = problem.spec;
    let drive_file = match spec.scenario.drive.file() {
        Some(file) => {
            let bytes = std::fs::read(file).map_err(|e| crate::error::Error::io(file, e))?;
            Some((file.display().to_string(), sha256_hex(&bytes)))
        }
        None => None,
    };
    let comparison = outputs.comparison;
    let md = report_markdown(&outputs);
    let record = PlanRecord {
        provenance: Provenance::of(problem.model),
        spec: (spec.path.display().to_string(), sha256_hex(spec.text.as_bytes())),
        drive_file,
        command: outputs.command,
        scenario: scenario_json(problem),
        devices: outputs.devices,
        objective_before: comparison.objective_before,
        objective_after: comparison.objective_after,
        objective_change_pct: comparison.objective_change_pct,
        warnings: outputs.warnings,
        comparison,
        solver: outputs.solver,
        robust: outputs.robust,
    };
    folder.write("plan.json", &json_bytes(&record, "plan.json")?)?;
    write_heatmaps(folder, problem, outputs.x_after, outputs.scale_after, comparison)?;
    folder.write("report.md", md.as_bytes())
}

fn scenario_json(problem: &Problem) -> serde_json::Value {
    let spec = problem.spec;
    serde_json::json!({
        "postures": problem.posture_ids(),
        "frequencies_hz": spec.scenario.frequencies_hz,
        "drive": spec.scenario.drive.name(),
        "amplitude_mvc": match &spec.scenario.drive { Drive::Measured { .. } | Drive::Inferred { .. } => None, d => Some(d.amplitude()[0]) },
        "inferred_from": match &spec.scenario.drive { Drive::Inferred { recordings, .. } => Some(recordings), _ => None },
        "output": spec.objective.output,
        "weights": spec.objective.weights,
        "aggregate": spec.objective.aggregate,
        "cases": problem.cases.len(),
    })
}

fn write_heatmaps(
    folder: &mut OutputDir,
    problem: &Problem,
    x_after: &[f64],
    scale_after: &Vec50,
    comparison: &FlagReport,
) -> Result<()> {
    let name = plan_name(problem);
    let band = problem.spec.scenario.describe_band();
    let (stage, unit, cols): (&str, &str, Vec<&str>) = match problem.spec.objective.output {
        Output::Rotation => ("rotation", "rad/MVC", DOF_NAMES.to_vec()),
        Output::Hand => ("hand", "m/MVC", problem.spec.objective.output.names().to_vec()),
    };
    let none = vec![0.0; problem.n_impedance()];
    let before = scenario_gains(problem, &none, &Problem::no_reduction())?;
    let after = scenario_gains(problem, x_after, scale_after)?;
    let largest = before.iter().flatten().fold(0.0f64, |a, &b| a.max(b));
    // Gains that are structurally zero before have no relative change: left blank (grey).
    let structural = |v: f64| v <= STRUCTURAL_ZERO * largest;
    let grid = |f: &dyn Fn(usize, usize) -> Option<f64>| -> Vec<Vec<Option<f64>>> {
        (0..N_MUSCLES)
            .map(|j| (0..cols.len()).map(|o| f(j, o)).collect())
            .collect()
    };
    let zero_note = "grey: structurally zero gain (below 1e-10 of the largest; no muscle path to that output)";
    let maps = [
        (
            "gains_before.svg",
            format!("{name}: {stage} gains before, scenario mean ({band})"),
            grid(&|j, o| (!structural(before[j][o])).then_some(before[j][o])),
            ColourScale::Sequential,
            unit.to_string(),
        ),
        (
            "gains_after.svg",
            format!("{name}: {stage} gains after, scenario mean ({band})"),
            grid(&|j, o| (!structural(before[j][o])).then_some(after[j][o])),
            ColourScale::Sequential,
            unit.to_string(),
        ),
        (
            "gains_change.svg",
            format!("{name}: change of {stage} gains, % (red: rises; {band})"),
            grid(&|j, o| (!structural(before[j][o])).then(|| 100.0 * (after[j][o] / before[j][o] - 1.0))),
            ColourScale::Diverging,
            "change (%)".to_string(),
        ),
    ];
    for (file, title, values, scale, unit) in maps {
        let map = Heatmap {
            title,
            rows: MUSCLE_NAMES.to_vec(),
            cols: cols.clone(),
            values,
            scale,
            unit,
            note: Some(zero_note.to_string()),
        };
        folder.write(file, map.to_svg()?.as_bytes())?;
    }
    // Tremor change per posture and output over the band.
    let labels: Vec<String> = comparison
        .posture_table
        .iter()
        .map(|r| format!("posture {}", r.posture))
        .collect();
    let mut cols: Vec<String> = DOF_NAMES.iter().map(|d| d.to_string()).collect();
    if let Some(first) = comparison.posture_table.first() {
        cols.extend(first.hand.iter().map(|c| format!("hand {}", c.label)));
    }
    let values: Vec<Vec<Option<f64>>> = comparison
        .posture_table
        .iter()
        .map(|r| r.dofs.iter().chain(&r.hand).map(|c| c.change_pct).collect())
        .collect();
    let map = Heatmap {
        title: format!("{name}: tremor change per posture over {band}, % (red: rises)"),
        rows: labels.iter().map(String::as_str).collect(),
        cols: cols.iter().map(String::as_str).collect(),
        values,
        scale: ColourScale::Diverging,
        unit: "change (%)".into(),
        note: Some("grey: no tremor before (change undefined)".into()),
    };
    folder.write("tremor_change.svg", map.to_svg()?.as_bytes())
}

fn report_markdown<S: Serialize>(o: &PlanOutputs<S>) -> String {
    let problem = o.problem;
    let spec = problem.spec;
    let model = problem.model;
    let c = o.comparison;
    let mut md = String::new();
    writeln!(md, "# Tremor-suppression plan: {}\n", spec.path.display()).unwrap();
    writeln!(
        md,
        "Model `{}` ({}); tremorplan {}; `{}`. Drive: {} ({}); objective: {} of {} over {} ({}).\n",
        model.name,
        model.source.label(),
        env!("CARGO_PKG_VERSION"),
        o.command,
        spec.scenario.drive.name(),
        match &spec.scenario.drive {
            Drive::Measured { file, .. } => format!("from {}", file.display()),
            Drive::Inferred { file, recordings, .. } => inferred_drive_words(file, recordings),
            d => format!("{} MVC per muscle", d.amplitude()[0]),
        },
        spec.objective.aggregate.describe(),
        match spec.objective.output {
            Output::Rotation => "joint rotation",
            Output::Hand => "hand displacement",
        },
        count(problem.cases.len(), "posture–frequency case"),
        spec.scenario.describe_band()
    )
    .unwrap();
    if !o.warnings.is_empty() {
        writeln!(md, "## Warnings\n").unwrap();
        for w in o.warnings {
            writeln!(md, "- **{w}**").unwrap();
        }
        md.push('\n');
    }
    recommendation(&mut md, o);
    rises(&mut md, problem, c);
    summaries(&mut md, problem, c);
    writeln!(
        md,
        "Heatmaps: `gains_before.svg`, `gains_after.svg`, `gains_change.svg` ({} gains, muscles proximal to distal down, outputs across) and `tremor_change.svg` (change per posture and DOF over the band).\n",
        match spec.objective.output {
            Output::Rotation => "rotation",
            Output::Hand => "hand",
        }
    )
    .unwrap();
    if let Some(r) = o.robust {
        md.push_str(&r.markdown(&spec.objective.aggregate.describe(), spec.flags.relative_threshold));
    }
    md.push_str(LIMITATIONS);
    md
}

fn recommendation<S: Serialize>(md: &mut String, o: &PlanOutputs<S>) {
    let c = o.comparison;
    writeln!(md, "## Recommendation\n").unwrap();
    writeln!(md, "| device | kind | planned | bounds |\n|---|---|---|---|").unwrap();
    for d in o.devices {
        writeln!(md, "| {} | {} | {} | {} |", d.name, d.kind, d.describe(), d.bounds()).unwrap();
    }
    writeln!(
        md,
        "\nPredicted objective: {:.4e} → {:.4e} ({:+.1} %).\n",
        c.objective_before, c.objective_after, c.objective_change_pct
    )
    .unwrap();
    if let Some(s) = &o.solver_summary {
        writeln!(md, "{s}\n").unwrap();
    }
}

fn rises(md: &mut String, problem: &Problem, c: &FlagReport) {
    let t = &c.thresholds;
    writeln!(
        md,
        "## Where tremor rises\n\nA rise is flagged when the after value exceeds the before value by more than {:.1} % and by more than {} rad (joint rotation), {} m (hand) or {} per MVC (gains).\n",
        100.0 * t.relative_threshold,
        t.tremor_floor,
        t.tremor_floor,
        t.gain_floor
    )
    .unwrap();
    if c.scenario.is_empty() {
        writeln!(md, "Over the whole scenario, no DOF and no objective output rises.\n").unwrap();
    } else {
        writeln!(
            md,
            "**Over the whole scenario (weighted RMS over every posture and frequency):**\n"
        )
        .unwrap();
        for f in &c.scenario {
            writeln!(
                md,
                "- **{} tremor rises {}: {:.4e} → {:.4e} {}{}**",
                flag_what(f),
                pct_text(f.change_pct),
                f.before,
                f.after,
                unit_of(f.stage),
                if f.in_objective {
                    ""
                } else {
                    " (not weighted in the objective)"
                }
            )
            .unwrap();
        }
        md.push('\n');
    }
    posture_table(md, problem, c);
    case_tier(md, c);
    relationship_tier(md, c);
}

/// The posture × output table of changes over the band, flagged cells in bold, and the whole-scenario row.
fn posture_table(md: &mut String, problem: &Problem, c: &FlagReport) {
    // Posture × output table, flagged cells in bold.
    let hand_cols: Vec<String> = c
        .posture_table
        .first()
        .map(|r| r.hand.iter().map(|h| format!("hand {}", h.label)).collect())
        .unwrap_or_default();
    writeln!(
        md,
        "Change over the band per posture (%; **bold**: flagged; `tremor_change.svg`):\n"
    )
    .unwrap();
    let header: Vec<String> = DOF_NAMES.iter().map(|d| d.to_string()).chain(hand_cols).collect();
    writeln!(md, "| posture | {} |", header.join(" | ")).unwrap();
    writeln!(md, "|---|{}", "---|".repeat(header.len())).unwrap();
    for row in &c.posture_table {
        let cells: Vec<String> = row
            .dofs
            .iter()
            .map(|ch| (Stage::Rotation, ch))
            .chain(row.hand.iter().map(|ch| (Stage::Hand, ch)))
            .map(|(stage, ch)| {
                let flagged = c
                    .postures
                    .iter()
                    .any(|f| f.posture == Some(row.posture) && f.stage == stage && f.output == ch.label);
                let text = match ch.change_pct {
                    Some(p) => format!("{p:+.1}"),
                    None => "—".into(),
                };
                if flagged {
                    format!("**{text}**")
                } else {
                    text
                }
            })
            .collect();
        writeln!(md, "| {} | {} |", row.posture, cells.join(" | ")).unwrap();
    }
    let scenario_row: Vec<String> = c
        .per_dof
        .iter()
        .map(|ch| (Stage::Rotation, ch))
        .chain(
            (problem.spec.objective.output == Output::Hand)
                .then_some(&c.per_output)
                .into_iter()
                .flatten()
                .map(|ch| (Stage::Hand, ch)),
        )
        .map(|(stage, ch)| {
            let flagged = c.scenario.iter().any(|f| f.stage == stage && f.output == ch.label);
            let text = ch.change_pct.map_or("—".into(), |p| format!("{p:+.1}"));
            if flagged {
                format!("**{text}**")
            } else {
                text
            }
        })
        .collect();
    writeln!(md, "| whole scenario | {} |\n", scenario_row.join(" | ")).unwrap();
}

/// The posture and case tiers: counts, and the largest case rises.
fn case_tier(md: &mut String, c: &FlagReport) {
    writeln!(
        md,
        "Posture tier: {} flagged. Case tier (posture × frequency): {} flagged{}.",
        count(c.postures.len(), "posture–output rise"),
        count(c.cases.len(), "case–output rise"),
        if c.cases.is_empty() {
            String::new()
        } else {
            "; the largest below, all in plan.json".into()
        }
    )
    .unwrap();
    if !c.cases.is_empty() {
        let mut sorted: Vec<&Flag> = c.cases.iter().collect();
        sorted.sort_by(|a, b| {
            b.change_pct
                .unwrap_or(f64::INFINITY)
                .total_cmp(&a.change_pct.unwrap_or(f64::INFINITY))
        });
        writeln!(
            md,
            "\n| where | what | before | after | change |\n|---|---|---|---|---|"
        )
        .unwrap();
        for f in sorted.iter().take(15) {
            writeln!(
                md,
                "| {} | {} | {:.4e} {u} | {:.4e} {u} | {} |",
                flag_where(f),
                flag_what(f),
                f.before,
                f.after,
                pct_text(f.change_pct),
                u = unit_of(f.stage)
            )
            .unwrap();
        }
    }
}

/// The relationship tier, summarized by muscle and DOF.
fn relationship_tier(md: &mut String, c: &FlagReport) {
    let pairs = relationships_by_pair(c);
    writeln!(
        md,
        "\nRelationship tier: {} of {} muscle–DOF–posture–frequency gains rise, in {}{}\n",
        c.relationships.len(),
        c.relationships_checked,
        count(pairs.len(), "muscle–DOF pair"),
        if pairs.is_empty() {
            ".".to_string()
        } else {
            " (the largest below; every one in plan.json):".to_string()
        }
    )
    .unwrap();
    if !pairs.is_empty() {
        writeln!(md, "| muscle → DOF | cases risen | largest rise |\n|---|---|---|").unwrap();
        for (m, d, n, p) in pairs.iter().take(15) {
            writeln!(md, "| {m} → {d} | {n} | {} |", pct_text(*p)).unwrap();
        }
        md.push('\n');
    }
}

fn summaries(md: &mut String, problem: &Problem, c: &FlagReport) {
    let unit = match problem.spec.objective.output {
        Output::Rotation => "rad",
        Output::Hand => "m",
    };
    writeln!(
        md,
        "## Predicted change per objective output (weighted RMS over the scenario, {unit})\n"
    )
    .unwrap();
    writeln!(md, "| output | before | after | change |\n|---|---|---|---|").unwrap();
    for ch in &c.per_output {
        writeln!(
            md,
            "| {} | {:.4e} | {:.4e} | {} |",
            ch.label,
            ch.before,
            ch.after,
            pct_text(ch.change_pct)
        )
        .unwrap();
    }
    writeln!(
        md,
        "\n## Predicted change per posture (weighted RMS of the objective's outputs over the band, {unit})\n"
    )
    .unwrap();
    writeln!(md, "| posture | before | after | change |\n|---|---|---|---|").unwrap();
    for ch in &c.per_posture {
        writeln!(
            md,
            "| {} | {:.4e} | {:.4e} | {} |",
            ch.label,
            ch.before,
            ch.after,
            pct_text(ch.change_pct)
        )
        .unwrap();
    }
    md.push('\n');
}

const LIMITATIONS: &str = "## Limitations (Baker et al. 2025, section 4.2, and this tool)
- The model is linear and time-invariant: suited to postural tremor (small oscillations about a posture), not to
  large or voluntary movements. The whole model has not been validated against patients' tremor.
- Afferent feedback (reflexes) is not modelled; the authors found its effect at tremor frequencies limited.
- Finger DOF are not modelled (fingers are treated as immobile, as when holding a cup or pinching a key).
- Muscle force does not depend on muscle length or velocity; maximal force is the same in every posture.
- The paper's principles concern joint rotation, not hand tremor; hand displacement here is the linear map of
  joint rotation through the hand Jacobian.
- Devices are ideal: pure added damping, stiffness or point mass, rigidly coupled to the limb, with no play,
  soft-tissue compliance or change in the patient's muscle activity in response to the device.
- A planning estimate, not a prescription: confirm any device or dose clinically.
";

/// How report.md names an inferred drive: the file, the recordings, and that phases are taken as independent.
fn inferred_drive_words(file: &std::path::Path, recordings: &[String]) -> String {
    let from = if recordings.is_empty() {
        "recordings the file does not name".to_string()
    } else {
        recordings
            .iter()
            .map(|r| format!("`{r}`"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!(
        "inferred by `tremorplan infer` from the recorded tremor of {from} (drive file {}), with independent random phases",
        file.display()
    )
}
