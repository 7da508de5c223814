//! Outputs of `tremorplan population`: population.json, population.md and SVG plots (the distribution of the
//! objective's change; per output and per DOF the probability that tremor rises by more than the flag
//! threshold); and the section comparing a nominal and a robust design on held-out patients.

use serde::Serialize;

use super::svg::bar_chart;
use super::table::{Provenance, json_bytes};
use crate::error::Result;
use crate::output::OutputDir;
use crate::plan::PlannedDevice;
use crate::plan::robust::{DesignComparison, OutputSummary, PopulationSummary, Quantile, SubjectOutcome};

/// What a population run's outputs are made of.
pub struct PopulationOutputs<'a> {
    /// Provenance of the model.
    pub provenance: Provenance,
    /// What was evaluated: the spec (and how the plan was obtained) or the plan.json.
    pub plan_source: String,
    /// The plan's devices.
    pub devices: &'a [PlannedDevice],
    /// The model the plan is evaluated on, and how it was chosen.
    pub model_words: String,
    /// The nominal model's change of the objective's tremor amplitude against the bare limb (relative).
    pub nominal_change: f64,
    /// The summary.
    pub summary: &'a PopulationSummary,
    /// Every subject's outcome (histogram).
    pub outcomes: &'a [SubjectOutcome],
}

#[derive(Serialize, schemars::JsonSchema)]
pub(super) struct Record<'a> {
    provenance: &'a Provenance,
    plan_source: &'a str,
    model: &'a str,
    devices: &'a [PlannedDevice],
    /// Relative change of the objective's tremor amplitude on the nominal model, against the bare limb.
    nominal_change: f64,
    summary: &'a PopulationSummary,
}

fn pct(v: f64) -> String {
    format!("{:+.1} %", 100.0 * v)
}

fn quantile_cells(q: &[Quantile]) -> String {
    q.iter()
        .map(|q| format!("{} (± {:.1})", pct(q.value), 100.0 * q.se))
        .collect::<Vec<_>>()
        .join(" | ")
}

fn table(rows: &[OutputSummary], threshold: f64) -> String {
    let carrying = rows.iter().any(|r| r.carrying_rise.is_some());
    let mut s = format!(
        "| output | 5 % | median | 95 % | P(rise > {:.0} %) |{}\n|---|---|---|---|---|{}\n",
        100.0 * threshold,
        if carrying {
            " P(rise) carrying the devices switched off |"
        } else {
            ""
        },
        if carrying { "---|" } else { "" }
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} |{}\n",
            r.label,
            quantile_cells(&r.change),
            r.rise.text(),
            match &r.carrying_rise {
                Some(p) => format!(" {} |", p.text()),
                None => String::new(),
            }
        ));
    }
    s
}

/// population.md.
pub fn markdown(o: &PopulationOutputs) -> String {
    let s = o.summary;
    let mut md = format!(
        "# The plan on a population\n\nPlan: {}.\n\nModel: {}.\n\n",
        o.plan_source, o.model_words
    );
    for d in o.devices {
        md.push_str(&format!("- {} ({}): {}\n", d.name, d.kind, d.describe()));
    }
    md.push_str(&format!(
        "\nOn the nominal model the plan changes the objective's tremor amplitude by {} against the bare limb.\n\n## Population\n\n{} subjects, seed {}. \
         Each source below varies independently; spreads marked *assumed* are not measured values (data/SOURCES.md).\n\n\
         | source | distribution | |\n|---|---|---|\n",
        pct(o.nominal_change),
        s.subjects,
        s.seed
    ));
    for (src, what, assumed) in &s.sources {
        md.push_str(&format!(
            "| {} | {what} | {} |\n",
            src.name(),
            if *assumed { "*assumed*" } else { "sourced" }
        ));
    }
    md.push_str(&format!(
        "\n## Result\n\nEvery change is of RMS tremor amplitude against the subject's bare limb; a rise is the plans' \
         flag rule (more than {:.0} % and more than {} rad or m).\n\n\
         **The plan lowers the objective's tremor for {} of subjects** (95 % Wilson interval). \
         Mean change {}; quantiles of the change (± distribution-free standard error, in percentage points):\n\n\
         | 5 % | median | 95 % |\n|---|---|---|\n| {} |\n\n",
        100.0 * s.threshold,
        s.floor,
        s.benefit.text(),
        pct(s.mean_change),
        quantile_cells(&s.change)
    ));
    if let (Some(q), Some(b)) = (&s.carrying_change, &s.benefit_vs_worn_inactive) {
        md.push_str(&format!(
            "The devices have fixed parts. Carrying them switched off changes the objective's tremor by (5 % | median | 95 %) \
             {}; against them worn switched off, the plan lowers it for {} of subjects.\n\n",
            quantile_cells(q),
            b.text()
        ));
    }
    // A rotation objective's outputs are the DOF themselves: one table.
    if s.outputs.len() != s.dofs.len() {
        md.push_str("### Objective outputs (change of RMS amplitude over the scenario)\n\n");
        md.push_str(&table(&s.outputs, s.threshold));
        md.push('\n');
    }
    md.push_str("### Joint rotation per DOF (change of RMS amplitude over the scenario)\n\n");
    md.push_str(&table(&s.dofs, s.threshold));
    md.push_str("\n## Where the plan does most harm\n\n");
    if s.harmed.is_empty() {
        md.push_str("No subject's objective rises.\n");
    }
    for h in &s.harmed {
        let why: Vec<String> = h
            .deviations
            .iter()
            .take(3)
            .map(|d| format!("{} (|z| {:.1}, typically {:.1})", d.detail, d.z, d.typical_z))
            .collect();
        md.push_str(&format!(
            "- subject {}: objective {}, {} {}; most unusual draws (by |z| beyond its source's typical largest): {}\n",
            h.index,
            pct(h.change),
            h.worst_output.0,
            pct(h.worst_output.1),
            if why.is_empty() {
                "nothing (no source varies)".to_string()
            } else {
                why.join("; ")
            }
        ));
    }
    md.push_str(
        "\nDevices add the same impedance on every subject (a brace is fitted to the patient; its geometry is \
         not rescaled with body size). RMS amplitudes are the root of the scenario's weighted mean power over \
         postures and frequencies under the scenario's drive model; device costs are excluded. Subjects are reproducible: the same seed and \
         sources give the same subject index for index, on any number of threads.\n",
    );
    md
}

fn histogram(outcomes: &[SubjectOutcome]) -> Result<String> {
    let changes: Vec<f64> = outcomes.iter().map(|s| 100.0 * s.change()).collect();
    let lo = changes.iter().copied().fold(f64::INFINITY, f64::min).floor();
    let hi = changes.iter().copied().fold(f64::NEG_INFINITY, f64::max).ceil();
    let bins = 20usize;
    let width = ((hi - lo) / bins as f64).max(1e-9);
    let mut counts = vec![0.0; bins];
    for c in &changes {
        counts[(((c - lo) / width) as usize).min(bins - 1)] += 1.0;
    }
    let labels: Vec<String> = (0..bins)
        .map(|b| format!("{:.1}…{:.1}", lo + width * b as f64, lo + width * (b + 1) as f64))
        .collect();
    let refs: Vec<&str> = labels.iter().map(String::as_str).collect();
    bar_chart(
        "Change of the objective's tremor amplitude over the population (%): subjects per bin",
        &refs,
        &counts,
        "subjects",
    )
}

fn rise_chart(title: &str, rows: &[OutputSummary]) -> Result<String> {
    let labels: Vec<&str> = rows.iter().map(|r| r.label.as_str()).collect();
    let values: Vec<f64> = rows.iter().map(|r| 100.0 * r.rise.p).collect();
    bar_chart(title, &labels, &values, "% of subjects")
}

/// population.json's bytes (what [`write_population`] writes).
///
/// ```
/// use tremorplan::cohort::{BodySize, Source};
/// use tremorplan::plan::{Problem, Spec, run};
/// use tremorplan::report::{Provenance, population::{PopulationOutputs, population_json}};
/// let model = tremorplan::Model::embedded_default().unwrap();
/// let spec = Spec::parse("[scenario]\npostures = [1]\nfrequencies = [6.0]\n[[device]]\nkind = \"damping\"\ndof = \"WFE\"\nmax = 0.2\nvalue = 0.1\n",
///     "doc.toml".as_ref()).unwrap();
/// let plan = run::evaluate(&spec, &model).unwrap();
/// let problem = Problem::nominal(&spec, &model).unwrap();
/// let population = run::population_for(&spec, 10, 1, Source::ALL.to_vec(), BodySize::Patient, Default::default());
/// let r = run::on_population(&problem, &plan.x, &plan.scale, &population, &tremorplan::progress::Silent).unwrap();
/// let o = PopulationOutputs {
///     provenance: Provenance::of(&model),
///     plan_source: "doc.toml, evaluated as given".into(),
///     model_words: "`baker2025`".into(),
///     devices: &plan.devices,
///     nominal_change: r.nominal_change,
///     summary: &r.summary,
///     outcomes: &r.outcomes,
/// };
/// let json: serde_json::Value = serde_json::from_slice(&population_json(&o).unwrap()).unwrap();
/// assert_eq!(json["summary"]["subjects"], 10);
/// ```
pub fn population_json(o: &PopulationOutputs) -> Result<Vec<u8>> {
    let record = Record {
        provenance: &o.provenance,
        plan_source: &o.plan_source,
        model: &o.model_words,
        devices: o.devices,
        nominal_change: o.nominal_change,
        summary: o.summary,
    };
    json_bytes(&record, "population.json")
}

/// Writes population.json, population.md and the SVGs into `folder` (committed by the caller).
pub fn write_population(folder: &mut OutputDir, o: &PopulationOutputs) -> Result<()> {
    folder.write("population.json", &population_json(o)?)?;
    folder.write("population.md", markdown(o).as_bytes())?;
    folder.write("objective_change.svg", histogram(o.outcomes)?.as_bytes())?;
    let thr = 100.0 * o.summary.threshold;
    folder.write(
        "rise_outputs.svg",
        rise_chart(
            &format!("P(objective output's tremor rises > {thr:.0} %)"),
            &o.summary.outputs,
        )?
        .as_bytes(),
    )?;
    folder.write(
        "rise_dofs.svg",
        rise_chart(&format!("P(DOF rotation tremor rises > {thr:.0} %)"), &o.summary.dofs)?.as_bytes(),
    )
}

/// The options of the sources a population uses, in the spec's words (`; body size general, moment-arm spread
/// assumed`), or nothing when it uses neither source.
fn population_options(p: &crate::cohort::Population) -> String {
    use crate::cohort::Source;
    let mut words = Vec::new();
    if p.sources.contains(&Source::BodySize) {
        words.push(format!("body size {}", p.body_size.name()));
    }
    if p.sources.contains(&Source::MomentArms) {
        words.push(format!("moment-arm spread {}", p.moment_arm_spread.name()));
    }
    if words.is_empty() {
        String::new()
    } else {
        format!("; {}", words.join(", "))
    }
}

/// A markdown section for report.md and the terminal: a nominal and a robust design compared on held-out
/// patients, the recommendation first.
pub fn design_comparison_markdown(c: &DesignComparison, aggregate: &str, threshold: f64) -> String {
    let p = &c.population;
    let r = &c.recommendation;
    let chosen = match r.design {
        Some(k) => format!(
            "**Recommended: the {}** ({}).",
            c.designs[k].label, c.designs[k].devices
        ),
        None => "**Recommended: no device.**".to_string(),
    };
    let mut md = format!(
        "## Nominal and robust design on held-out patients\n\n{chosen} By the stated rule ({}): {}.{}\n\n\
         {} subjects (seed {}, sources {}{}), none of them among the design's. *Design objective*: the {aggregate}, \
         over the design population (costs included); *held out*: the same aggregate of the held-out subjects' \
         objectives ({:.4e} on the bare limb). P(benefit), median and 95 %: the change of each held-out \
         subject's tremor amplitude against the bare limb (95 % Wilson intervals).\n\n\
         | design | devices | nominal model | design objective | held out | P(benefit) | median | 95 % | likeliest rise > {:.0} % |\n\
         |---|---|---|---|---|---|---|---|---|\n",
        r.rule,
        r.reason,
        if r.disagree {
            " **The designs disagree: the one with the better held-out aggregate helps fewer held-out patients.**"
        } else {
            ""
        },
        p.subjects,
        p.seed,
        p.sources.iter().map(|s| s.name()).collect::<Vec<_>>().join(", "),
        population_options(p),
        c.held_out_without,
        100.0 * threshold
    );
    for d in &c.designs {
        md.push_str(&format!(
            "| {} | {} | {:+.1} % | {:.4e} | {:.4e} | {} | {:+.1} % | {:+.1} % ± {:.1} | {} {} |\n",
            d.label,
            d.devices,
            100.0 * d.nominal_change,
            d.design_objective,
            d.held_out_objective,
            d.benefit.text(),
            100.0 * d.change[1].value,
            100.0 * d.change[2].value,
            100.0 * d.change[2].se,
            d.likeliest_rise.0,
            d.likeliest_rise.1.text()
        ));
    }
    md.push('\n');
    md
}
