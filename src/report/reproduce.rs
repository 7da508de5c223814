//! `tremorplan reproduce`: every analysis of the paper in one run, written as CSV, SVG heatmaps, JSON and
//! the claims table. The analyses compute ([`crate::analysis::stage_gains`], [`crate::analysis::claims`]);
//! this file only sequences them with the writing (so a bad output folder fails before the long
//! computations) and renders what they return.

use std::path::Path;

use super::{ColourScale, Heatmap, Provenance, json_bytes, matrix_csv};
use crate::analysis::claims::{Claim, ClaimInputs, evaluate};
use crate::analysis::robustness::{Analysis, RobustnessOptions};
use crate::analysis::stage_gains::stage_gains;
use crate::dof::{DOF_NAMES, MUSCLE_NAMES, N_MUSCLES};
use crate::error::Result;
use crate::model::Model;
use crate::output::OutputDir;
use crate::sensitivity::ImpedanceMatrix;

/// Number of progress steps [`reproduce`] reports (for a progress bar).
pub const REPRODUCE_STEPS: u64 = 12;

/// What [`reproduce`] wrote and concluded.
#[derive(Debug, Clone)]
pub struct Reproduction {
    /// The claims and their results.
    pub claims: Vec<Claim>,
    /// Files written (relative to the output directory), in order.
    pub files: Vec<String>,
}

struct Writer {
    out: OutputDir,
    /// The figures written, for plan.html: file, title, SVG.
    figures: Vec<(String, String, String)>,
}

impl Writer {
    fn write(&mut self, name: &str, text: &str) -> Result<()> {
        self.out.write(name, text.as_bytes())
    }

    /// Writes a heatmap's values as `stem.csv` and the map as `stem.svg`.
    fn matrix(&mut self, stem: &str, map: Heatmap) -> Result<()> {
        crate::finite::ensure_finite(&map.values, stem)?;
        let corner = if map.rows.len() == N_MUSCLES { "muscle" } else { "row" };
        self.write(
            &format!("{stem}.csv"),
            &matrix_csv(corner, &map.rows, &map.cols, &map.values),
        )?;
        let svg = map.to_svg()?;
        self.write(&format!("{stem}.svg"), &svg)?;
        self.figures.push((format!("{stem}.svg"), map.title.clone(), svg));
        Ok(())
    }
}

fn heatmap<'a>(
    title: String,
    rows: &[&'a str],
    cols: &[&'a str],
    values: Vec<Vec<Option<f64>>>,
    scale: ColourScale,
    unit: &str,
) -> Heatmap<'a> {
    Heatmap {
        title,
        rows: rows.to_vec(),
        cols: cols.to_vec(),
        values,
        scale,
        unit: unit.to_string(),
        note: Some("grey: the element is zero in every posture, so it has no sensitivity".into()),
    }
}

/// Runs every analysis on `model` and writes the results into the folder `out` (built beside it and renamed
/// into place at the end, so a failed run leaves no half-written folder); `progress` is called after each
/// step.
///
/// ```no_run
/// let model = tremorplan::Model::embedded_default().unwrap();
/// let opts = tremorplan::analysis::robustness::RobustnessOptions::default();
/// let r = tremorplan::report::reproduce(&model, &opts, std::path::Path::new("paper"), |step| eprintln!("{step}")).unwrap();
/// println!("{} claims, {} files", r.claims.len(), r.files.len());
/// ```
pub fn reproduce(
    model: &Model,
    opts: &RobustnessOptions,
    out: &Path,
    mut progress: impl FnMut(&str),
) -> Result<Reproduction> {
    crate::analysis::robustness::validate(model, Analysis::RandomTimeConstants, opts)?;
    let mut w = Writer {
        out: OutputDir::create(out, "reproduce")?,
        figures: Vec::new(),
    };
    figure3(&mut w, model)?;
    progress("figure 3");
    let inputs = ClaimInputs::compute(model, opts, &mut progress)?;
    figure4(&mut w, model, opts, &inputs)?;
    figure5(&mut w, model, &inputs)?;
    let claims = write_claims(&mut w, model, &inputs)?;
    progress("claims");
    let html = page(model, &claims, &w.figures);
    w.write("plan.html", &html)?;
    let files = w.out.commit()?;
    Ok(Reproduction { claims, files })
}

/// Figure 3: posture mean and SD of every stage's gains at 6 Hz ([`crate::analysis::stage_gains`]).
fn figure3(w: &mut Writer, model: &Model) -> Result<()> {
    let name = &model.name;
    let some = |m: Vec<Vec<f64>>| -> Vec<Vec<Option<f64>>> {
        m.into_iter().map(|r| r.into_iter().map(Some).collect()).collect()
    };
    for g in stage_gains(model, 6.0)? {
        let stage = g.stage;
        let unit = stage.unit();
        w.matrix(
            &format!("figure3_{}_mean", stage.name()),
            heatmap(
                format!(
                    "{name}: neural drive to {} gain, mean over postures, 6 Hz",
                    stage.name()
                ),
                &MUSCLE_NAMES,
                &g.outputs,
                some(g.mean),
                ColourScale::Sequential,
                unit,
            ),
        )?;
        w.matrix(
            &format!("figure3_{}_sd", stage.name()),
            heatmap(
                format!("{name}: neural drive to {} gain, SD over postures, 6 Hz", stage.name()),
                &MUSCLE_NAMES,
                &g.outputs,
                some(g.sd),
                ColourScale::Sequential,
                unit,
            ),
        )?;
    }
    Ok(())
}

/// `robustness.json`, written by `reproduce`: the robustness analyses of Figure 4 (paper section 3.4).
///
/// ```
/// let schemas = tremorplan::report::schemas::json_schemas();
/// let (_, schema) = schemas.iter().find(|(f, _)| *f == "robustness.json").unwrap();
/// assert!(serde_json::to_string(schema).unwrap().contains("co_contraction_k_only"));
/// ```
#[derive(serde::Serialize, schemars::JsonSchema)]
pub struct RobustnessFile<'a> {
    /// The model and the tool that produced the file.
    pub provenance: Provenance,
    /// Random samples per randomized analysis.
    pub samples: usize,
    /// Seed of the random samples.
    pub seed: u64,
    /// One result per analysis that ran (frequency, time constants, subject size, posture, ...).
    pub analyses: &'a [crate::analysis::robustness::RobustnessResult],
    /// Co-contraction with only the stiffness K raised (the paper's variant).
    pub co_contraction_k_only: &'a crate::analysis::robustness::RobustnessResult,
    /// Analyses that did not run: (analysis, why).
    pub not_run: Vec<(&'static str, &'a str)>,
}

/// `sensitivity_summary.json`, written by `reproduce`: the normalized sensitivities of Figure 5 (paper
/// section 3.5) at 6 Hz.
///
/// ```
/// let schemas = tremorplan::report::schemas::json_schemas();
/// assert!(schemas.iter().any(|(f, _)| *f == "sensitivity_summary.json"));
/// ```
#[derive(serde::Serialize, schemars::JsonSchema)]
pub struct SensitivityFile<'a> {
    /// The model and the tool that produced the file.
    pub provenance: Provenance,
    /// Frequency of the sensitivities (Hz).
    pub frequency_hz: f64,
    /// How an off-diagonal element is perturbed: `pair` (both symmetric entries together).
    pub convention: &'static str,
    /// Per element of I, D and K: mean sensitivity, fraction positive, ...
    pub summary: &'a crate::sensitivity::SensitivitySummary,
}

/// Figure 4 (per-muscle mean gains per condition) and robustness.json.
fn figure4(w: &mut Writer, model: &Model, opts: &RobustnessOptions, inputs: &ClaimInputs) -> Result<()> {
    let name = &model.name;
    // Figure 4: per-muscle mean gains per condition of each analysis (random samples not shown, as in the paper).
    for r in &inputs.robustness {
        if matches!(r.analysis, Analysis::RandomTimeConstants | Analysis::Posture) {
            continue;
        }
        let labels: Vec<&str> = r.conditions.iter().map(|c| c.label.as_str()).collect();
        let values: Vec<Vec<Option<f64>>> = (0..N_MUSCLES)
            .map(|j| r.conditions.iter().map(|c| Some(c.muscle_mean_gain[j])).collect())
            .collect();
        w.matrix(
            &format!("figure4_{}", r.analysis.name()),
            heatmap(
                format!("{name}: mean gain per muscle, {}", r.analysis.name()),
                &MUSCLE_NAMES,
                &labels,
                values,
                ColourScale::Sequential,
                "rad/MVC",
            ),
        )?;
    }
    let robustness_json = json_bytes(
        &RobustnessFile {
            provenance: Provenance::of(model),
            samples: opts.samples,
            seed: opts.seed,
            analyses: &inputs.robustness,
            co_contraction_k_only: &inputs.cocontraction_k_only,
            not_run: inputs.skipped.iter().map(|(a, why)| (a.name(), why.as_str())).collect(),
        },
        "robustness.json",
    )?;
    w.out.write("robustness.json", &robustness_json)?;

    Ok(())
}

/// Figure 5 (mean sensitivity and fraction positive per element) and sensitivity_summary.json.
fn figure5(w: &mut Writer, model: &Model, inputs: &ClaimInputs) -> Result<()> {
    let name = &model.name;
    // Figure 5: mean sensitivity and fraction positive per element.
    for m in ImpedanceMatrix::ALL {
        let cell = |f: &dyn Fn(&crate::sensitivity::ElementStat) -> f64| -> Vec<Vec<Option<f64>>> {
            (0..7)
                .map(|r| {
                    (0..7)
                        .map(|c| {
                            // Pair statistics are stored on the upper triangle; show them on both.
                            let (a, b) = if r <= c { (r, c) } else { (c, r) };
                            inputs
                                .sensitivity
                                .elements
                                .iter()
                                .find(|e| e.matrix == m && e.row == DOF_NAMES[a] && e.col == DOF_NAMES[b])
                                .map(f)
                        })
                        .collect()
                })
                .collect()
        };
        let sym = m.symbol();
        w.matrix(
            &format!("figure5_{sym}_mean"),
            heatmap(
                format!("{name}: mean normalized sensitivity to {sym}, 6 Hz"),
                &DOF_NAMES,
                &DOF_NAMES,
                cell(&|e| e.mean_sensitivity),
                ColourScale::Diverging,
                "S",
            ),
        )?;
        w.matrix(
            &format!("figure5_{sym}_fraction_positive"),
            heatmap(
                format!("{name}: fraction of gains raised by {sym}, 6 Hz"),
                &DOF_NAMES,
                &DOF_NAMES,
                cell(&|e| e.fraction_positive),
                ColourScale::Fraction,
                "fraction",
            ),
        )?;
    }
    let sens_json = json_bytes(
        &SensitivityFile {
            provenance: Provenance::of(model),
            frequency_hz: 6.0,
            convention: "pair",
            summary: &inputs.sensitivity,
        },
        "sensitivity_summary.json",
    )?;
    w.out.write("sensitivity_summary.json", &sens_json)?;

    Ok(())
}

/// claims.csv and claims.md.
fn write_claims(w: &mut Writer, model: &Model, inputs: &ClaimInputs) -> Result<Vec<Claim>> {
    let claims = evaluate(inputs);
    w.write("claims.csv", &super::claims::csv(&claims)?)?;
    w.write("claims.md", &super::claims::markdown(model, &claims))?;
    Ok(claims)
}

/// plan.html: the claims (the answer: does the model reproduce the paper), then every figure inline.
fn page(model: &Model, claims: &[Claim], figures: &[(String, String, String)]) -> String {
    use super::html::{Page, escape, figure};
    use std::fmt::Write as _;
    let shown: Vec<&Claim> = claims.iter().filter(|c| !c.diagnostic).collect();
    let passed = shown.iter().filter(|c| c.pass == Some(true)).count();
    let failed = shown.iter().filter(|c| c.pass == Some(false)).count();
    let mut page = Page::new(
        &format!("The paper's analyses on the model {}", model.name),
        &format!(
            "Every analysis of Baker et al. 2025 recomputed by tremorplan {} ({}): the paper's claims against this \
             model, then the figures (the same as the SVG and CSV files beside this page).",
            env!("CARGO_PKG_VERSION"),
            model.source.label()
        ),
    );
    let mut s = format!(
        "<p class=\"headline\">{passed} of {} claims pass, {failed} fail{}</p>\n<div class=\"scroll\"><table><thead><tr>\
         <th scope=\"col\">claim</th><th scope=\"col\">statement</th><th scope=\"col\">paper</th><th scope=\"col\">this model</th>\
         <th scope=\"col\">tolerance</th><th scope=\"col\">result</th></tr></thead><tbody>\n",
        shown.len(),
        match shown.len() - passed - failed {
            0 => String::new(),
            k => format!(", {k} not evaluated on this model"),
        }
    );
    for c in &shown {
        let (class, word) = match c.pass {
            Some(true) => ("num fall", "✓ pass"),
            Some(false) => ("num rise", "✗ fail"),
            None => ("num", "not evaluated"),
        };
        writeln!(
            s,
            "<tr><th scope=\"row\">{}</th><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"{class}\">{word}</td></tr>",
            escape(c.claim),
            escape(&c.statement),
            escape(&c.paper_value),
            escape(&c.our_value),
            escape(&c.tolerance)
        )
        .unwrap();
    }
    s.push_str("</tbody></table></div>\n");
    page.section("claims", "The paper's claims", &s);
    let mut f = String::from(
        "<p class=\"note\">Heatmaps: muscles down (proximal to distal), outputs across; the colour bar gives the \
         numbers; grey cells are zero in every posture.</p>\n",
    );
    for (file, title, svg) in figures {
        f.push_str(&figure(svg, title, &format!("{title} ({file})")));
    }
    page.section("figures", "Figures", &f);
    page.finish()
}
