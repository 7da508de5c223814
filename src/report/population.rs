//! Outputs of `tremorplan population`: population.json, population.md and SVG plots (the distribution of the
//! objective's change; per output and per DOF the probability that tremor rises by more than the flag
//! threshold).

use serde::Serialize;

use super::svg::bar_chart;
use super::table::{json_bytes, Provenance};
use crate::error::Result;
use crate::output::OutputDir;
use crate::plan::population::{OutputSummary, PopulationSummary, Quantile, SubjectOutcome};
use crate::plan::PlannedDevice;

/// What a population run's outputs are made of.
pub struct PopulationOutputs<'a> {
    /// Provenance of the model.
    pub provenance: Provenance,
    /// What was evaluated: the spec (and how the plan was obtained) or the plan.json.
    pub plan_source: String,
    /// The plan's devices.
    pub devices: &'a [PlannedDevice],
    /// The nominal model's objective change (relative).
    pub nominal_change: f64,
    /// The summary.
    pub summary: &'a PopulationSummary,
    /// Every subject's outcome (histogram).
    pub outcomes: &'a [SubjectOutcome],
}

#[derive(Serialize)]
struct Record<'a> {
    provenance: &'a Provenance,
    plan_source: &'a str,
    devices: &'a [PlannedDevice],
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
    let mut s = format!(
        "| output | 5 % | median | 95 % | P(rise > {:.0} %) |\n|---|---|---|---|---|\n",
        100.0 * threshold
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {:.1} % ± {:.1} |\n",
            r.label,
            quantile_cells(&r.change),
            100.0 * r.rise.p,
            100.0 * r.rise.se
        ));
    }
    s
}

/// population.md.
pub fn markdown(o: &PopulationOutputs) -> String {
    let s = o.summary;
    let mut md = format!("# The plan on a population\n\nPlan: {}.\n\n", o.plan_source);
    for d in o.devices {
        md.push_str(&format!("- {} ({}): {}\n", d.name, d.kind, d.describe()));
    }
    md.push_str(&format!(
        "\nOn the nominal model the plan changes the objective by {}.\n\n## Population\n\n{} subjects, seed {}. \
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
        "\n## Result\n\n**The plan lowers the objective for {:.1} % ± {:.1} of subjects** (binomial standard error). \
         Mean change {}; quantiles of the change (± distribution-free standard error, in percentage points):\n\n\
         | 5 % | median | 95 % |\n|---|---|---|\n| {} |\n\n",
        100.0 * s.benefit.p,
        100.0 * s.benefit.se,
        pct(s.mean_change),
        quantile_cells(&s.change)
    ));
    // A rotation objective's outputs are the DOF themselves: one table.
    if s.outputs.len() != s.dofs.len() {
        md.push_str("### Objective outputs (scenario-mean tremor power)\n\n");
        md.push_str(&table(&s.outputs, s.threshold));
        md.push('\n');
    }
    md.push_str("### Joint rotation per DOF (scenario-mean tremor power)\n\n");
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
         not rescaled with body size). Power is the scenario's weighted mean over postures and frequencies under \
         the scenario's drive model; device costs are excluded. Subjects are reproducible: the same seed and \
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
        "Objective change over the population (%): subjects per bin",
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

/// Writes population.json, population.md and the SVGs into `folder` (committed by the caller).
pub fn write_population(folder: &mut OutputDir, o: &PopulationOutputs) -> Result<()> {
    let record = Record {
        provenance: &o.provenance,
        plan_source: &o.plan_source,
        devices: o.devices,
        nominal_change: o.nominal_change,
        summary: o.summary,
    };
    folder.write("population.json", &json_bytes(&record, "population.json")?)?;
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
