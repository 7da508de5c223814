//! Outputs of `tremorplan design` and `evaluate`: plan.json, report.md and SVG heatmaps (gains of the
//! objective's stage before, after and their change; tremor change per posture and DOF).
//!
//! `report.md` puts what a clinician must see first: warnings, the recommendation with the predicted tremor
//! against the bare limb (RMS amplitude in degrees or millimetres; power second, labelled), then every output
//! or DOF whose tremor rises over the whole scenario, in bold; what carrying devices with fixed parts does on
//! its own; then the posture × DOF table of changes, and summaries of the case and relationship tiers (all of
//! them are in plan.json).

use std::fmt::Write as _;

use serde::Serialize;

use super::plan_html::Figure;
use super::units::{amplitude_text, pct_text};
use super::{ColourScale, Heatmap, Provenance, json_bytes};
use crate::dof::Vec50;
use crate::dof::{DOF_NAMES, MUSCLE_NAMES, N_MUSCLES};
use crate::error::{Result, count};
use crate::output::OutputDir;
use crate::plan::flags::{Comparison, Flag, FlagReport, Headline, relationships_by_pair};
use crate::plan::objective::Output;
use crate::plan::problem::Worn;
use crate::plan::scenario::Drive;
use crate::plan::{PlannedDevice, Problem};
use crate::propagation::Stage;
use crate::sensitivity::STRUCTURAL_ZERO;

/// Everything `plan.json` holds.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct PlanRecord<'a, S: Serialize> {
    /// tremorplan and model provenance.
    pub provenance: Provenance,
    /// Where the model is loaded from again: `embedded:NAME`, or its directory's absolute path
    /// (`population PLAN.json` evaluates on it, checked against `provenance.model_sha256`).
    pub model_location: String,
    /// The spec file and its SHA-256.
    pub spec: (String, String),
    /// The spec file's absolute path.
    pub spec_path_absolute: String,
    /// The spec's text: the plan can be re-evaluated from any folder.
    pub spec_text: &'a str,
    /// The measured or inferred drive file, if any: path, SHA-256 and text.
    pub drive_file: Option<DriveFileRecord>,
    /// `design` or `evaluate`.
    pub command: &'static str,
    /// Scenario summary.
    pub scenario: serde_json::Value,
    /// Devices and magnitudes.
    pub devices: &'a [PlannedDevice],
    /// The objective's tremor on the bare limb, with the devices switched off (when they have fixed parts) and
    /// with the plan, and the changes: the headline.
    pub tremor: Headline,
    /// Warnings (solver statuses, limits broken, devices sharing a DOF), also at the top of report.md.
    pub warnings: &'a [String],
    /// Comparisons and flags, in tiers: the plan against the bare limb, and (devices with fixed parts) against
    /// the devices worn switched off, and those against the bare limb.
    pub comparison: &'a Comparison,
    /// Solver record (starts, iterations, statuses, evaluations), if designed.
    pub solver: Option<S>,
    /// A robust design: the nominal and robust designs on a held-out population.
    pub robust: Option<&'a crate::plan::robust::DesignComparison>,
}

/// A drive file as a plan records it.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct DriveFileRecord {
    /// Its path, as the spec resolves it.
    pub path: String,
    /// Its absolute path.
    pub path_absolute: String,
    /// SHA-256 of its bytes.
    pub sha256: String,
    /// Its text (a drive file is 51 short lines).
    pub text: String,
}

/// Where a model is loaded from again: `embedded:NAME`, or the absolute path of its directory.
pub fn model_location(model: &crate::Model) -> String {
    match &model.source {
        crate::model::ModelSource::Embedded(name) => format!("embedded:{name}"),
        crate::model::ModelSource::Directory(dir) => absolute(dir),
    }
}

/// A path made absolute (canonical when it exists), as text.
pub fn absolute(path: &std::path::Path) -> String {
    std::fs::canonicalize(path)
        .or_else(|_| std::path::absolute(path))
        .unwrap_or_else(|_| path.to_path_buf())
        .display()
        .to_string()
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
    /// The comparison with the bare limb (and the devices switched off).
    pub comparison: &'a Comparison,
    /// Solver record.
    pub solver: Option<S>,
    /// One paragraph on how the plan was found.
    pub solver_summary: Option<String>,
    /// Warnings to show first.
    pub warnings: &'a [String],
    /// A robust design: the nominal and robust designs on a held-out population.
    pub robust: Option<&'a crate::plan::robust::DesignComparison>,
    /// The drive file's text when the spec was parsed with it in memory
    /// ([`crate::plan::Spec::parse_with_files`]); `None`: read from its path.
    pub drive_text: Option<&'a str>,
}

impl<'a> PlanOutputs<'a, &'a crate::plan::planner::SolverRecord> {
    /// The outputs of a [`PlanRun`](crate::plan::run::PlanRun) on `problem` (the spec's nominal problem).
    ///
    /// ```
    /// use tremorplan::plan::{Problem, Spec, run::evaluate};
    /// use tremorplan::report::plan::{PlanOutputs, plan_json};
    /// let model = tremorplan::Model::embedded_default().unwrap();
    /// let spec = Spec::parse("[scenario]\npostures = [1]\nfrequencies = [6.0]\n[[device]]\nkind = \"damping\"\ndof = \"WFE\"\nmax = 0.2\nvalue = 0.1\n",
    ///     "doc.toml".as_ref()).unwrap();
    /// let run = evaluate(&spec, &model).unwrap();
    /// let problem = Problem::nominal(&spec, &model).unwrap();
    /// let json = plan_json(&PlanOutputs::of(&run, &problem)).unwrap();
    /// assert!(String::from_utf8(json).unwrap().contains("\"command\": \"evaluate\""));
    /// ```
    pub fn of(run: &'a crate::plan::run::PlanRun, problem: &'a Problem<'a>) -> Self {
        PlanOutputs {
            command: run.command,
            problem,
            devices: &run.devices,
            x_after: &run.x,
            scale_after: &run.scale,
            comparison: &run.comparison,
            solver: run.solver.as_ref(),
            solver_summary: run.solver_summary.clone(),
            warnings: &run.warnings,
            robust: run.robust.as_ref(),
            drive_text: None,
        }
    }
}

pub use crate::provenance::sha256_hex;

/// Weighted mean over the scenario's cases of the effective gains |Y_oj| s_j of the objective's stage (rotation:
/// 7 DOF; hand: 3 axes) with the devices `worn` at `x`, as `gains[muscle][output]` (rad/MVC or m/MVC).
pub fn scenario_gains(problem: &Problem, x: &[f64], scale: &Vec50, worn: Worn) -> Result<Vec<Vec<f64>>> {
    let n_out = problem.n_outputs();
    let mut m = vec![vec![0.0; n_out]; N_MUSCLES];
    for (c, case) in problem.cases.iter().enumerate() {
        let (_, g) = problem.response_worn(c, x, worn)?;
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

/// A posture's name with its number, when it has a name (`writing (2)`), else its number.
pub fn posture_label(problem: &Problem, id: usize) -> String {
    problem
        .model
        .postures
        .iter()
        .find(|p| p.id == id)
        .map(|p| p.described())
        .unwrap_or_else(|| id.to_string())
}

fn flag_where(problem: &Problem, f: &Flag) -> String {
    match (f.posture, f.frequency_hz) {
        (None, _) => "whole scenario".into(),
        (Some(p), None) => format!("posture {}, over the band", posture_label(problem, p)),
        (Some(p), Some(hz)) => format!("posture {}, {hz} Hz", posture_label(problem, p)),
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

/// The stage of the objective's outputs.
pub fn objective_stage(problem: &Problem) -> Stage {
    match problem.spec.objective.output {
        Output::Hand => Stage::Hand,
        Output::Rotation => Stage::Rotation,
    }
}

/// Writes plan.json, report.md and the heatmaps into `folder` (committed by the caller).
pub fn write_plan<S: Serialize>(folder: &mut OutputDir, outputs: PlanOutputs<S>) -> Result<()> {
    let problem = outputs.problem;
    let comparison = outputs.comparison;
    let md = report_markdown(&outputs);
    folder.write("plan.json", &plan_json(&outputs)?)?;
    // Every relationship flag, which plan.json only summarizes; a header alone when none rose.
    let rows = comparison.relationship_rows();
    let csv = if rows.is_empty() {
        format!("{}\n", crate::plan::flags::RELATIONSHIP_COLUMNS.join(",")).into_bytes()
    } else {
        super::table::render_rows(&rows, super::table::Format::Csv, &Provenance::of(problem.model), &())?
    };
    folder.write(crate::plan::flags::RELATIONSHIPS_FILE, &csv)?;
    let solver_record = match &outputs.solver {
        Some(solver) => {
            Some(serde_json::to_string_pretty(solver).map_err(|e| crate::error::Error::render("JSON", e.to_string()))?)
        }
        None => None,
    };
    let figures = heatmaps(problem, outputs.x_after, outputs.scale_after, comparison)?;
    for f in &figures {
        folder.write(&f.file, f.svg.as_bytes())?;
    }
    folder.write("report.md", md.as_bytes())?;
    let html = super::plan_html::plan_html(&super::plan_html::PlanPage {
        command: outputs.command,
        problem,
        devices: outputs.devices,
        x: outputs.x_after,
        scale: outputs.scale_after,
        comparison,
        warnings: outputs.warnings,
        solver_summary: outputs.solver_summary.as_deref(),
        solver_record,
        figures: &figures,
        population: None,
    })?;
    folder.write("plan.html", html.as_bytes())
}

/// Writes the `plan.html` of a plan on a population (what `population --out` writes): the plan on the nominal
/// model, then the population. `nominal` is the nominal view of the plan's problem ([`Problem::nominal`]);
/// `x` and `scale` are the plan's.
///
/// ```
/// use tremorplan::plan::{Problem, Spec, run};
/// let model = tremorplan::Model::embedded_default().unwrap();
/// let spec = Spec::parse("[scenario]\npostures = [2]\nfrequencies = [6.0]\n[objective]\noutput = \"hand\"\n[[device]]\nname = \"cuff\"\nkind = \"mass\"\nsegment = \"forearm\"\ndistance_m = 0.24\nvalue = 0.5\nmax = 1.5\n",
///     std::path::Path::new("cuff.toml")).unwrap();
/// let plan = run::evaluate(&spec, &model).unwrap();
/// let nominal = Problem::nominal(&spec, &model).unwrap();
/// let population = run::population_for(&spec, 20, 1, tremorplan::cohort::Source::parse_list("all").unwrap(),
///     tremorplan::cohort::BodySize::General, Default::default());
/// let on = run::on_population(&nominal, &plan.x, &plan.scale, &population, &tremorplan::progress::Silent).unwrap();
/// let outputs = tremorplan::report::population::PopulationOutputs { provenance: tremorplan::report::Provenance::of(&model),
///     plan_source: "cuff.toml".into(), devices: &plan.devices, model_words: "default".into(),
///     nominal_change: on.nominal_change, summary: &on.summary, outcomes: &on.outcomes };
/// let dir = std::env::temp_dir().join(format!("tp-population-page-{}", std::process::id()));
/// let mut folder = tremorplan::output::OutputDir::create(&dir, "population").unwrap();
/// tremorplan::report::plan::write_population_page(&mut folder, &nominal, &plan.x, &plan.scale, &outputs).unwrap();
/// folder.commit().unwrap();
/// assert!(std::fs::read_to_string(dir.join("plan.html")).unwrap().contains("20"));
/// # std::fs::remove_dir_all(&dir).ok();
/// ```
pub fn write_population_page(
    folder: &mut crate::output::OutputDir,
    nominal: &Problem,
    x: &[f64],
    scale: &Vec50,
    outputs: &crate::report::population::PopulationOutputs,
) -> Result<()> {
    let comparison = crate::plan::compare(nominal, x, scale)?;
    let figures = heatmaps(nominal, x, scale, &comparison)?;
    super::plan_html::write_plan_html(
        folder,
        &super::plan_html::PlanPage {
            command: "population",
            problem: nominal,
            devices: outputs.devices,
            x,
            scale,
            comparison: &comparison,
            warnings: &[],
            solver_summary: None,
            solver_record: None,
            figures: &figures,
            population: Some(super::plan_html::PopulationView {
                summary: outputs.summary,
                outcomes: outputs.outcomes,
                model_words: &outputs.model_words,
            }),
        },
    )
}

/// plan.json's bytes (what [`write_plan`] writes).
pub fn plan_json<S: Serialize>(outputs: &PlanOutputs<S>) -> Result<Vec<u8>> {
    let problem = outputs.problem;
    let spec = problem.spec;
    let drive_file = match spec.scenario.drive.file() {
        Some(file) => {
            let bytes = match outputs.drive_text {
                Some(text) => text.as_bytes().to_vec(),
                None => std::fs::read(file).map_err(|e| crate::error::Error::io(file, e))?,
            };
            Some(DriveFileRecord {
                path: file.display().to_string(),
                path_absolute: absolute(file),
                sha256: sha256_hex(&bytes),
                text: String::from_utf8_lossy(&bytes).into_owned(),
            })
        }
        None => None,
    };
    let comparison = outputs.comparison;
    let record = PlanRecord {
        provenance: Provenance::of(problem.model),
        model_location: model_location(problem.model),
        spec: (spec.path.display().to_string(), sha256_hex(spec.text.as_bytes())),
        spec_path_absolute: absolute(&spec.path),
        spec_text: &spec.text,
        drive_file,
        command: outputs.command,
        scenario: scenario_json(problem),
        devices: outputs.devices,
        tremor: comparison.headline(spec.objective.output, problem.aggregate()),
        warnings: outputs.warnings,
        comparison,
        solver: outputs.solver.as_ref(),
        robust: outputs.robust,
    };
    json_bytes(&record, "plan.json")
}

fn scenario_json(problem: &Problem) -> serde_json::Value {
    let spec = problem.spec;
    serde_json::json!({
        "postures": problem.posture_ids(),
        "posture_names": problem.posture_ids().iter().map(|&id| crate::plan::flags::posture_name(problem, Some(id))).collect::<Vec<_>>(),
        "frequencies_hz": spec.scenario.frequencies_hz,
        "drive": spec.scenario.drive.name(),
        "amplitude_mvc": match &spec.scenario.drive { Drive::Measured { .. } | Drive::Inferred { .. } => None, d => Some(d.amplitude()[0]) },
        "inferred_from": match &spec.scenario.drive { Drive::Inferred { recordings, .. } => Some(recordings), _ => None },
        "drive_uncertainty": match &spec.scenario.drive { Drive::Inferred { uncertainty, .. } => Some(uncertainty.name()), _ => None },
        "output": spec.objective.output,
        "weights": spec.objective.weights,
        "aggregate": spec.objective.aggregate,
        "cases": problem.cases.len(),
    })
}

/// The heatmaps of a plan (gains before, after and their change; tremor change per posture and DOF; what
/// carrying devices with fixed parts does), as the SVG files beside plan.json and the figures of plan.html.
pub fn heatmaps(
    problem: &Problem,
    x_after: &[f64],
    scale_after: &Vec50,
    comparison: &Comparison,
) -> Result<Vec<Figure>> {
    let mut figures = Vec::new();
    let name = plan_name(problem);
    let band = problem.spec.scenario.describe_band();
    let (stage, unit, cols): (&str, &str, Vec<&str>) = match problem.spec.objective.output {
        Output::Rotation => ("rotation", "rad/MVC", DOF_NAMES.to_vec()),
        Output::Hand => ("hand", "m/MVC", problem.spec.objective.output.names().to_vec()),
    };
    let before = scenario_gains(problem, &problem.inactive(), &Problem::no_reduction(), Worn::Nothing)?;
    let after = scenario_gains(problem, x_after, scale_after, Worn::All)?;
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
            format!("{name}: {stage} gains of the bare limb, scenario mean ({band})"),
            grid(&|j, o| (!structural(before[j][o])).then_some(before[j][o])),
            ColourScale::Sequential,
            unit.to_string(),
        ),
        (
            "gains_after.svg",
            format!("{name}: {stage} gains with the plan, scenario mean ({band})"),
            grid(&|j, o| (!structural(before[j][o])).then_some(after[j][o])),
            ColourScale::Sequential,
            unit.to_string(),
        ),
        (
            "gains_change.svg",
            format!("{name}: change of {stage} gains against the bare limb, % (red: rises; {band})"),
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
        figures.push(Figure {
            file: file.to_string(),
            svg: map.to_svg()?,
            title: map.title,
        });
    }
    // Tremor change per posture and output over the band, against the bare limb; and what carrying devices with
    // fixed parts does on its own.
    let maps = [
        Some((
            "tremor_change.svg",
            "tremor change per posture against the bare limb",
            &comparison.vs_bare_limb,
        )),
        comparison.worn_inactive_vs_bare_limb.as_ref().map(|r| {
            (
                "carrying_change.svg",
                "tremor change from carrying the devices switched off",
                r,
            )
        }),
    ];
    for (file, what, report) in maps.into_iter().flatten() {
        figures.push(Figure {
            file: file.to_string(),
            svg: tremor_heatmap(problem, &name, &band, what, report)?,
            title: format!("{name}: {what} over {band}, % of RMS amplitude (blue: falls, red: rises)"),
        });
    }
    Ok(figures)
}

/// The posture × output heatmap of one comparison's changes over the band.
fn tremor_heatmap(problem: &Problem, name: &str, band: &str, what: &str, report: &FlagReport) -> Result<String> {
    let labels: Vec<String> = report
        .posture_table
        .iter()
        .map(|r| format!("posture {}", posture_label(problem, r.posture)))
        .collect();
    let mut cols: Vec<String> = DOF_NAMES.iter().map(|d| d.to_string()).collect();
    if let Some(first) = report.posture_table.first() {
        cols.extend(first.hand.iter().map(|c| format!("hand {}", c.label)));
    }
    let values: Vec<Vec<Option<f64>>> = report
        .posture_table
        .iter()
        .map(|r| r.dofs.iter().chain(&r.hand).map(|c| c.change_pct).collect())
        .collect();
    let map = Heatmap {
        title: format!("{name}: {what} over {band}, % of RMS amplitude (red: rises)"),
        rows: labels.iter().map(String::as_str).collect(),
        cols: cols.iter().map(String::as_str).collect(),
        values,
        scale: ColourScale::Diverging,
        unit: "change (%)".into(),
        note: Some("grey: no tremor before (change undefined)".into()),
    };
    map.to_svg()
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
            Drive::Inferred {
                file,
                recordings,
                uncertainty,
                ..
            } => format!("{}; {}", inferred_drive_words(file, recordings), uncertainty.describe()),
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
    if let Some(r) = o.robust {
        md.push_str(&super::population::design_comparison_markdown(
            r,
            &spec.objective.aggregate.describe(),
            spec.flags.relative_threshold,
        ));
    }
    recommendation(&mut md, o);
    rises(&mut md, problem, c);
    summaries(&mut md, problem, c);
    writeln!(
        md,
        "Heatmaps: `gains_before.svg` (the bare limb), `gains_after.svg` (the plan), `gains_change.svg` ({} gains, muscles proximal to distal down, outputs across) and `tremor_change.svg` (change per posture and DOF over the band, against the bare limb){}.\n",
        match spec.objective.output {
            Output::Rotation => "rotation",
            Output::Hand => "hand",
        },
        if c.worn_inactive_vs_bare_limb.is_some() {
            "; `carrying_change.svg` (the devices worn switched off, against the bare limb)"
        } else {
            ""
        }
    )
    .unwrap();
    md.push_str(LIMITATIONS);
    md
}

/// The headline in words: the objective's tremor amplitude against the bare limb, power second, and, for
/// devices with fixed parts, what carrying them and switching them on do. Shared by report.md and the CLI.
pub fn headline_lines(h: &Headline, stage: Stage) -> Vec<String> {
    let mut lines = vec![format!(
        "Predicted tremor, {}: {} on the bare limb → {} with the plan, **{:+.1} %** against the bare limb (tremor power, the mean square of the amplitude: {:+.1} %).",
        h.measure,
        amplitude_text(h.bare_limb, stage),
        amplitude_text(h.planned, stage),
        h.change_vs_bare_limb_pct,
        h.power_change_vs_bare_limb_pct
    )];
    if let (Some(off), Some(carry), Some(on)) = (h.worn_inactive, h.carrying_change_pct, h.change_vs_worn_inactive_pct)
    {
        lines.push(format!(
            "The devices have fixed parts: worn switched off, {} ({:+.1} % against the bare limb: carrying them); switching them on changes it by {:+.1} %.",
            amplitude_text(off, stage),
            carry,
            on
        ));
    }
    lines
}

fn recommendation<S: Serialize>(md: &mut String, o: &PlanOutputs<S>) {
    let c = o.comparison;
    let problem = o.problem;
    writeln!(md, "## Recommendation\n").unwrap();
    writeln!(md, "| device | kind | planned | bounds |\n|---|---|---|---|").unwrap();
    for d in o.devices {
        writeln!(md, "| {} | {} | {} | {} |", d.name, d.kind, d.describe(), d.bounds()).unwrap();
    }
    md.push('\n');
    let h = c.headline(problem.spec.objective.output, problem.aggregate());
    for line in headline_lines(&h, objective_stage(problem)) {
        writeln!(md, "{line}\n").unwrap();
    }
    writeln!(
        md,
        "Objective as optimized (costs included): {:.4e} on the bare limb → {:.4e} with the plan.\n",
        h.objective_bare_limb, h.objective_planned
    )
    .unwrap();
    if let Some(s) = &o.solver_summary {
        writeln!(md, "{s}\n").unwrap();
    }
}

/// One scenario-tier flag as a bullet: `- **SAA tremor rises +10.4 %: 1.41° → 1.56° RMS**`.
fn scenario_bullet(f: &Flag) -> String {
    format!(
        "- **{} tremor rises {}: {} → {} RMS{}**",
        flag_what(f),
        pct_text(f.change_pct),
        amplitude_text(f.before, f.stage),
        amplitude_text(f.after, f.stage),
        if f.in_objective {
            ""
        } else {
            " (not weighted in the objective)"
        }
    )
}

fn rises(md: &mut String, problem: &Problem, c: &Comparison) {
    let bare = &c.vs_bare_limb;
    let t = &bare.thresholds;
    writeln!(
        md,
        "## Where tremor rises\n\nAgainst the bare limb. A rise is flagged when the RMS amplitude after exceeds the one before by more than {:.1} % and by more than {} rad (joint rotation), {} m (hand) or {} per MVC (gains).\n",
        100.0 * t.relative_threshold,
        t.tremor_floor,
        t.tremor_floor,
        t.gain_floor
    )
    .unwrap();
    if bare.scenario.is_empty() {
        writeln!(md, "Over the whole scenario, no DOF and no objective output rises.\n").unwrap();
    } else {
        writeln!(
            md,
            "**Over the whole scenario (weighted RMS over every posture and frequency):**\n"
        )
        .unwrap();
        for f in &bare.scenario {
            writeln!(md, "{}", scenario_bullet(f)).unwrap();
        }
        md.push('\n');
    }
    posture_table(md, problem, bare);
    case_tier(md, problem, bare);
    relationship_tier(md, bare);
    for (title, report) in [
        (
            "What carrying the devices does (worn, switched off, against the bare limb)",
            &c.worn_inactive_vs_bare_limb,
        ),
        (
            "What switching the devices on does (the plan against the devices worn, switched off)",
            &c.vs_worn_inactive,
        ),
    ] {
        let Some(r) = report else { continue };
        writeln!(md, "### {title}\n").unwrap();
        writeln!(
            md,
            "Tremor ({} outputs combined): {} → {} ({:+.1} %).\n",
            match problem.spec.objective.output {
                Output::Hand => "hand",
                Output::Rotation => "objective",
            },
            amplitude_text(r.tremor_before, objective_stage(problem)),
            amplitude_text(r.tremor_after, objective_stage(problem)),
            r.tremor_change_pct
        )
        .unwrap();
        if r.scenario.is_empty() {
            writeln!(md, "Over the whole scenario, no DOF and no objective output rises.\n").unwrap();
        } else {
            for f in &r.scenario {
                writeln!(md, "{}", scenario_bullet(f)).unwrap();
            }
            md.push('\n');
        }
        posture_table(md, problem, r);
        writeln!(
            md,
            "Posture tier: {}; case tier: {}; relationship tier: {} of {} gains.\n",
            count(r.postures.len(), "rise"),
            count(r.cases.len(), "rise"),
            r.relationships.len(),
            r.relationships_checked
        )
        .unwrap();
    }
}

/// The posture × output table of changes over the band, flagged cells in bold, and the whole-scenario row.
fn posture_table(md: &mut String, problem: &Problem, c: &FlagReport) {
    let hand_cols: Vec<String> = c
        .posture_table
        .first()
        .map(|r| r.hand.iter().map(|h| format!("hand {}", h.label)).collect())
        .unwrap_or_default();
    writeln!(
        md,
        "Change of RMS amplitude over the band per posture, against {} (%; **bold**: flagged):\n",
        c.baseline.words()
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
                if flagged { format!("**{text}**") } else { text }
            })
            .collect();
        writeln!(
            md,
            "| {} | {} |",
            posture_label(problem, row.posture),
            cells.join(" | ")
        )
        .unwrap();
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
            if flagged { format!("**{text}**") } else { text }
        })
        .collect();
    writeln!(md, "| whole scenario | {} |\n", scenario_row.join(" | ")).unwrap();
}

/// The posture and case tiers: counts, and the largest case rises.
fn case_tier(md: &mut String, problem: &Problem, c: &FlagReport) {
    writeln!(
        md,
        "Posture tier: {} flagged. Case tier (posture × frequency): {} flagged{}.",
        count(c.postures.len(), "posture–output rise"),
        count(c.cases.len(), "case–output rise"),
        if c.cases.is_empty() {
            String::new()
        } else {
            "; the largest below, all in plan.json (`comparison`, `cases`)".into()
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
            "\n| where | what | before (RMS) | after (RMS) | change |\n|---|---|---|---|---|"
        )
        .unwrap();
        for f in sorted.iter().take(15) {
            writeln!(
                md,
                "| {} | {} | {} | {} | {} |",
                flag_where(problem, f),
                flag_what(f),
                amplitude_text(f.before, f.stage),
                amplitude_text(f.after, f.stage),
                pct_text(f.change_pct),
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
            " (the largest below; every one in relationships.csv):".to_string()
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

/// Per objective output and per posture: the RMS amplitude on the bare limb, with the devices switched off
/// (when they have fixed parts) and with the plan, and the changes.
fn summaries(md: &mut String, problem: &Problem, c: &Comparison) {
    let stage = objective_stage(problem);
    let bare = &c.vs_bare_limb;
    let off = c.vs_worn_inactive.as_ref();
    let header = if off.is_some() {
        "| {what} | bare limb | worn, switched off | plan | change against the bare limb | against switched off |\n|---|---|---|---|---|---|"
    } else {
        "| {what} | bare limb | plan | change |\n|---|---|---|---|"
    };
    for (title, what, rows, off_rows) in [
        (
            "Predicted change per objective output (RMS amplitude over the scenario)",
            "output",
            &bare.per_output,
            off.map(|r| &r.per_output),
        ),
        (
            "Predicted change per posture (RMS amplitude of the objective's outputs combined, over the band)",
            "posture",
            &bare.per_posture,
            off.map(|r| &r.per_posture),
        ),
    ] {
        writeln!(md, "## {title}\n").unwrap();
        writeln!(md, "{}", header.replace("{what}", what)).unwrap();
        for (k, ch) in rows.iter().enumerate() {
            let label = if what == "posture" {
                ch.label
                    .parse::<usize>()
                    .map(|id| posture_label(problem, id))
                    .unwrap_or_else(|_| ch.label.clone())
            } else {
                ch.label.clone()
            };
            match off_rows.and_then(|r| r.get(k)) {
                Some(o) => writeln!(
                    md,
                    "| {label} | {} | {} | {} | {} | {} |",
                    amplitude_text(ch.before, stage),
                    amplitude_text(o.before, stage),
                    amplitude_text(ch.after, stage),
                    pct_text(ch.change_pct),
                    pct_text(o.change_pct)
                ),
                None => writeln!(
                    md,
                    "| {label} | {} | {} | {} |",
                    amplitude_text(ch.before, stage),
                    amplitude_text(ch.after, stage),
                    pct_text(ch.change_pct)
                ),
            }
            .unwrap();
        }
        md.push('\n');
    }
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
