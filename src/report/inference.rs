//! The files of `tremorplan infer`: fit.md (measured against fitted power and coherence per DOF, the residual,
//! the inferred drive with its intervals, what the recordings cannot tell apart), fit.json, spectra.csv and an
//! SVG of measured and fitted spectra per recording. drive.csv is written by
//! [`crate::inference::drive_file::drive_csv`].

use std::fmt::Write;

use serde::Serialize;

use super::svg::{Series, line_chart};
use super::table::{Format, Provenance, json_bytes, render_rows};
use crate::error::Result;
use crate::inference::band::BandCut;
use crate::inference::sensor_fit::SensorReport;
use crate::inference::{Inference, InferenceSettings, RecordingFit};
use crate::model::Model;
use crate::output::OutputDir;

/// A muscle whose fitted amplitude is below this (MVC) is not listed among the drive's muscles in fit.md
/// unless the recordings require it (its interval's lower end is at least this); "required" in fit.md means
/// that lower end.
pub const LISTED_AMPLITUDE_MVC: f64 = 0.005;

/// Everything fit.md and fit.json say besides the inference itself.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct InferenceContext<'a> {
    /// The command line.
    pub command: &'a str,
    /// Each recording's file and the SHA-256 of its bytes.
    pub recordings: Vec<(String, String)>,
    /// The settings of the fit.
    pub settings: &'a InferenceSettings,
    /// Warnings of the run (an implausible drive, a recording far from the posture given:
    /// [`crate::inference::warnings`]), in fit.md's "Warnings" and fit.json's `warnings`.
    pub warnings: Vec<String>,
    /// For a wearable-sensor recording: where the sensor was, its mounting, what it can and cannot identify
    /// (fit.md's "What the sensor could and could not tell", fit.json's `sensor`).
    pub sensor: Option<&'a SensorReport>,
    /// Set when the default band was changed for the tremor measured (its lower edge below a peak near it; for
    /// a sensor also its top below the accelerometer's second harmonic): fit.md and plan.html say so, fit.json's
    /// `band_cut`.
    pub band_cut: Option<&'a BandCut>,
}

#[derive(Serialize, schemars::JsonSchema)]
pub(super) struct FitRecord<'a> {
    provenance: Provenance,
    command: &'a str,
    recordings: &'a [(String, String)],
    settings: &'a InferenceSettings,
    noise_model: &'static str,
    warnings: &'a [String],
    band_cut: Option<&'a BandCut>,
    sensor: Option<&'a SensorReport>,
    inference: &'a Inference,
}

/// One row of spectra.csv.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SpectrumRow<'a> {
    /// The recording (1-based, in the order given).
    pub recording: usize,
    /// The DOF.
    pub dof: &'a str,
    /// The bin's frequency (Hz).
    pub frequency_hz: f64,
    /// The measured PSD (rad²/Hz).
    pub measured_rad2_per_hz: f64,
    /// The fitted PSD, noise floor included (rad²/Hz).
    pub fitted_rad2_per_hz: f64,
    /// The fitted white sensor-noise floor (rad²/Hz).
    pub noise_floor_rad2_per_hz: f64,
    /// The unit of the three PSD columns: `rad^2/Hz` for a DOF; a sensor's channels are in `(rad/s)^2/Hz`
    /// (gyroscope) or `(m/s^2)^2/Hz` (accelerometer).
    pub psd_unit: String,
}

/// What fit.md and plan.html add when the mounting's second search is reported
/// ([`crate::inference::sensor_fit::MountingReport::dense_search`]).
pub fn second_search_sentence() -> String {
    use crate::inference::sensor_fit::{DENSE_SEARCH_REDUCED_CHI2, DENSE_STEP_DEG};
    format!(
        " The quick search's fit was poor (reduced χ² above {DENSE_SEARCH_REDUCED_CHI2}), so ψ was searched a second \
         time with full fits every {DENSE_STEP_DEG}°; that search found another basin, which explains the recording, \
         and it is the one reported."
    )
}

/// The rows of spectra.csv: every recording, DOF and bin of the band.
pub fn spectrum_rows(inference: &Inference) -> Vec<SpectrumRow<'_>> {
    let mut rows = Vec::new();
    for (r, fit) in inference.recordings.iter().enumerate() {
        for (i, dof) in fit.dofs.iter().enumerate() {
            for (m, f) in fit.frequencies_hz.iter().enumerate() {
                rows.push(SpectrumRow {
                    recording: r + 1,
                    dof,
                    frequency_hz: *f,
                    measured_rad2_per_hz: fit.measured_psd[i][m],
                    fitted_rad2_per_hz: fit.fitted_psd[i][m],
                    noise_floor_rad2_per_hz: fit.noise_floor_rad2_per_hz[i],
                    psd_unit: match fit.units.get(i).map(String::as_str) {
                        Some("rad") | None => "rad^2/Hz".to_string(),
                        Some(u) => format!("({u})^2/Hz"),
                    },
                });
            }
        }
    }
    rows
}

/// The SVG of one recording: measured and fitted PSD (deg²/Hz) of its (at most four) DOF with the most power.
pub fn spectra_svg(fit: &RecordingFit) -> Result<String> {
    let mut order: Vec<usize> = (0..fit.dofs.len()).collect();
    order.sort_by(|&a, &b| fit.measured_band_power_rad2[b].total_cmp(&fit.measured_band_power_rad2[a]));
    // Joint angles in deg²/Hz; a sensor's channels of the unit of its strongest channel, in (deg/s)²/Hz for a
    // gyroscope and (m/s²)²/Hz for an accelerometer.
    let unit = fit.units.get(order[0]).cloned().unwrap_or_else(|| "rad".into());
    order.retain(|&i| fit.units.get(i).is_none_or(|u| *u == unit));
    let (deg2, y_label) = match unit.as_str() {
        "rad" => ((180.0 / std::f64::consts::PI).powi(2), "PSD (deg²/Hz)"),
        "rad/s" => ((180.0 / std::f64::consts::PI).powi(2), "PSD ((deg/s)²/Hz)"),
        _ => (1.0, "PSD ((m/s²)²/Hz)"),
    };
    let mut series = Vec::new();
    for &i in order.iter().take(4) {
        for (what, psd) in [("measured", &fit.measured_psd[i]), ("fitted", &fit.fitted_psd[i])] {
            series.push(Series {
                label: format!("{} {what}", fit.dofs[i]),
                points: fit
                    .frequencies_hz
                    .iter()
                    .zip(psd)
                    .map(|(f, p)| (*f, p * deg2))
                    .collect(),
            });
        }
    }
    line_chart(
        &format!("{}: measured and fitted spectra", short_name(&fit.source)),
        "frequency (Hz)",
        y_label,
        &series,
    )
}

fn short_name(path: &str) -> &str {
    path.rsplit(['/', '\\']).next().unwrap_or(path)
}

/// Writes fit.json, fit.md, spectra.csv and one SVG per recording (`spectra.svg`, then `spectra-2.svg`, ...)
/// into `folder` (committed by the caller).
pub fn write_inference(
    folder: &mut OutputDir,
    model: &Model,
    inference: &Inference,
    context: &InferenceContext,
) -> Result<()> {
    let record = FitRecord {
        provenance: Provenance::of(model),
        command: context.command,
        recordings: &context.recordings,
        settings: context.settings,
        noise_model: NOISE_MODEL,
        warnings: &context.warnings,
        band_cut: context.band_cut,
        sensor: context.sensor,
        inference,
    };
    folder.write("fit.json", &json_bytes(&record, "fit.json")?)?;
    folder.write("fit.md", fit_markdown(model, inference, context).as_bytes())?;
    let prov = Provenance::of(model);
    folder.write(
        "spectra.csv",
        &render_rows(&spectrum_rows(inference), Format::Csv, &prov, &())?,
    )?;
    for (k, fit) in inference.recordings.iter().enumerate() {
        let name = if k == 0 {
            "spectra.svg".to_string()
        } else {
            format!("spectra-{}.svg", k + 1)
        };
        folder.write(&name, spectra_svg(fit)?.as_bytes())?;
    }
    Ok(())
}

/// fit.md's section on a wearable sensor: placement, mounting, samples used, what it can and cannot tell.
fn sensor_section(md: &mut String, s: &SensorReport) {
    writeln!(md, "## What the sensor could and could not tell\n").unwrap();
    writeln!(
        md,
        "A sensor on the {} {}; channels {}; {} samples ({:.1} s, {} Welch segments, {:.1} effective) at {} Hz.\n",
        s.site.name(),
        s.placement(),
        s.channels.join(", "),
        s.windows,
        s.used_s,
        s.segments,
        s.effective_segments,
        s.rate_hz
    )
    .unwrap();
    let m = &s.mounting;
    if let (Some(g), Some(n)) = (m.gravity_measured_m_s2, m.gravity_norm_m_s2) {
        writeln!(
            md,
            "Mean specific force (gravity) in the sensor's axes: ({:.3}, {:.3}, {:.3}) m/s², |g| = {n:.3} m/s².",
            g[0], g[1], g[2]
        )
        .unwrap();
    }
    match (m.given, m.psi_deg) {
        (true, _) => writeln!(
            md,
            "Mounting given; the measured gravity is {} from the one the posture and mounting predict.\n",
            m.gravity_angle_deg
                .map(|a| format!("{a:.1}°"))
                .unwrap_or_else(|| "not measured (no accelerometer)".into())
        )
        .unwrap(),
        (false, Some(psi)) => writeln!(
            md,
            "Mounting unknown: gravity fixes two of its three angles; the third (ψ, a turn about the vertical) was \
             profiled: best ψ = {psi:.1}°, consistent with the recording (χ² within the threshold): {} of the {} \
             angles evaluated ({}). Intervals are the union over them.{}\n",
            m.consistent_psi_deg.len(),
            m.profile.len(),
            m.consistent_psi_deg
                .iter()
                .map(|d| format!("{d:.0}°"))
                .collect::<Vec<_>>()
                .join(", "),
            if m.dense_search {
                second_search_sentence()
            } else {
                String::new()
            }
        )
        .unwrap(),
        (false, None) => {}
    }
    for line in &s.statements {
        writeln!(md, "- {line}").unwrap();
    }
    let vis: Vec<String> = s
        .identifiability
        .visibility
        .iter()
        .zip(crate::dof::DOF_NAMES)
        .map(|(v, d)| format!("{d} {:.0} %", 100.0 * v))
        .collect();
    writeln!(
        md,
        "- visibility of each DOF (share of its rotation in H's row space): {}\n",
        vis.join(", ")
    )
    .unwrap();
}

/// The noise model in one sentence (fit.md and fit.json).
pub const NOISE_MODEL: &str = "each bin's Welch estimate is complex Wishart to first order (Cov(S_ik, S_lm) = \
     S_il conj(S_km) / K_eff, Hann windows at 50 % overlap), so the misfit of a bin is K_eff ||L^-1 (S_measured - \
     S_model) L^-H||_F^2 with S_ref = L L^H; bins independent; a white sensor-noise floor per DOF on the \
     diagonal; a summary's band powers each known to +-10 %";

/// `A`, `A and B`, `A, B and C`.
fn and_list(names: &[String]) -> String {
    match names {
        [] => String::new(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

fn mvc_range(lo: f64, hi: f64) -> String {
    format!("{}–{} MVC", mvc(lo), mvc(hi))
}

fn mvc(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v < 0.001 {
        format!("{v:.1e}")
    } else {
        format!("{v:.3}")
    }
}

/// fit.md.
pub fn fit_markdown(model: &Model, inference: &Inference, context: &InferenceContext) -> String {
    let mut md = String::new();
    let s = context.settings;
    let names: Vec<String> = context.recordings.iter().map(|(r, _)| format!("`{r}`")).collect();
    writeln!(md, "# Muscle drive inferred from recorded tremor\n").unwrap();
    writeln!(
        md,
        "Recordings: {}. Model `{}` ({}); tremorplan {}; `{}`.\n",
        names.join(", "),
        model.name,
        model.source.label(),
        env!("CARGO_PKG_VERSION"),
        context.command
    )
    .unwrap();
    writeln!(
        md,
        "The model: with independent random-phase drives, the cross-spectral matrix of the measured DOF is \
         S(f) = Σ_j p_j(f) g_j(f) g_j(f)ᴴ + diag(noise), linear in the drive powers p_j ≥ 0 (one drive shared by \
         every recording, one tremor shape per recording). Fitted over {} ({} bins of {} Hz in all) by \
         non-negative least squares (Clarabel){}; noise model: {NOISE_MODEL}. Each muscle's interval holds \
         every amplitude with χ² ≤ χ²_min + {:.2} ({} % profile likelihood{}).\n",
        s.spectral.band,
        inference
            .recordings
            .iter()
            .map(|r| r.frequencies_hz.len())
            .sum::<usize>(),
        inference
            .recordings
            .first()
            .map(|r| r.frequencies_hz.get(1).map(|f| f - r.frequencies_hz[0]).unwrap_or(0.0))
            .unwrap_or(0.0),
        match s.prior {
            crate::inference::Prior::None => String::new(),
            p => format!(", point estimate with the {} prior (intervals without it)", p.name()),
        },
        inference.threshold,
        100.0 * inference.confidence,
        if inference.reduced_chi2 > 1.0 {
            format!(", inflated by the reduced χ² {:.2}", inference.reduced_chi2)
        } else {
            String::new()
        }
    )
    .unwrap();
    if let Some(cut) = context.band_cut {
        writeln!(md, "**The default band was changed:** {}.\n", cut.describe()).unwrap();
    }
    if !context.warnings.is_empty() {
        writeln!(md, "## Warnings\n").unwrap();
        for w in &context.warnings {
            writeln!(md, "- **{w}**").unwrap();
        }
        writeln!(md).unwrap();
    }
    if let Some(sensor) = context.sensor {
        sensor_section(&mut md, sensor);
    }
    drive_section(&mut md, inference);
    identifiability_section(&mut md, inference);
    for (k, fit) in inference.recordings.iter().enumerate() {
        recording_section(&mut md, k, fit);
    }
    residual_section(&mut md, inference);
    cannot_tell_section(&mut md, inference);
    md
}

/// The muscles fit.md and plan.html list: a fitted amplitude or an interval's lower end of at least
/// [`LISTED_AMPLITUDE_MVC`], the largest share of the fitted power first.
pub(super) fn listed_muscles(inference: &Inference) -> Vec<usize> {
    let mut listed: Vec<usize> = (0..inference.muscles.len())
        .filter(|&j| {
            let m = &inference.muscles[j];
            m.amplitude_mvc >= LISTED_AMPLITUDE_MVC || m.min_mvc >= LISTED_AMPLITUDE_MVC
        })
        .collect();
    listed.sort_by(|&a, &b| {
        inference.muscles[b]
            .power_share
            .total_cmp(&inference.muscles[a].power_share)
    });
    listed
}

fn drive_section(md: &mut String, inference: &Inference) {
    writeln!(md, "## The inferred drive\n").unwrap();
    let listed = listed_muscles(inference);
    if listed.is_empty() {
        writeln!(
            md,
            "No muscle has a fitted amplitude of {LISTED_AMPLITUDE_MVC} MVC or more.\n"
        )
        .unwrap();
    } else {
        writeln!(
            md,
            "Amplitudes are peak drive amplitudes (MVC), as the tool's drives: a_j = √2 × RMS drive.\n\n\
             | muscle | fitted (MVC) | consistent with the data | share of fitted power | required (≥ {LISTED_AMPLITUDE_MVC} MVC) |\n|---|---|---|---|---|"
        )
        .unwrap();
        for &j in &listed {
            let m = &inference.muscles[j];
            writeln!(
                md,
                "| {} | {} | {}{} | {:.1} % | {} |",
                m.muscle,
                mvc(m.amplitude_mvc),
                mvc_range(m.min_mvc, m.max_mvc),
                if m.bounded { "" } else { " (not bounded)" },
                100.0 * m.power_share,
                if m.min_mvc >= LISTED_AMPLITUDE_MVC { "yes" } else { "no" }
            )
            .unwrap();
        }
        writeln!(md).unwrap();
    }
    let others: Vec<f64> = (0..inference.muscles.len())
        .filter(|j| !listed.contains(j))
        .map(|j| inference.muscles[j].max_mvc)
        .collect();
    if !others.is_empty() {
        let mut sorted = others.clone();
        sorted.sort_by(f64::total_cmp);
        writeln!(
            md,
            "The other {} muscles: fitted at (nearly) 0; the data allow up to {} MVC (median over them), at most {} MVC.\n",
            others.len(),
            mvc(sorted[sorted.len() / 2]),
            mvc(sorted[sorted.len() - 1])
        )
        .unwrap();
    }
}

fn identifiability_section(md: &mut String, inference: &Inference) {
    writeln!(md, "## Muscles these recordings cannot tell apart\n").unwrap();
    let mut any = false;
    for g in &inference.groups {
        // A group matters when the data allow it a drive worth reporting.
        if g.combined_max_mvc < LISTED_AMPLITUDE_MVC {
            continue;
        }
        any = true;
        writeln!(
            md,
            "- {} cannot be separated by these recordings; together {} (fitted {}).",
            and_list(&g.muscles),
            mvc_range(g.combined_min_mvc, g.combined_max_mvc),
            mvc(g.combined_mvc)
        )
        .unwrap();
    }
    if !any {
        writeln!(
            md,
            "Every muscle that may drive this tremor is told apart from the others."
        )
        .unwrap();
    }
    writeln!(md).unwrap();
    let (matter, rest): (Vec<_>, Vec<_>) = inference.antagonists.iter().partition(|p| p.matters);
    for p in &matter {
        writeln!(
            md,
            "**{} and {} have opposite moment arms as the measured DOF see them** (their transfer columns correlate \
             {:.3}): each enters the spectra through g gᴴ, which does not see the sign, so the two give identical \
             spectra. These recordings say that the pair drives the tremor, not which of the two; EMG of both would \
             tell. Do not plan on one of them without it.\n",
            p.a, p.b, p.correlation
        )
        .unwrap();
    }
    if !rest.is_empty() {
        let pairs: Vec<String> = rest.iter().map(|p| format!("{}/{}", p.a, p.b)).collect();
        writeln!(
            md,
            "Antagonist pairs that give identical spectra but do not drive this tremor: {}.\n",
            pairs.join(", ")
        )
        .unwrap();
    }
}

fn recording_section(md: &mut String, k: usize, fit: &RecordingFit) {
    writeln!(md, "## Recording {}: `{}`\n", k + 1, fit.source).unwrap();
    let angles: Vec<String> = fit.posture_angles_deg.iter().map(|a| format!("{a:.1}")).collect();
    writeln!(
        md,
        "Operating posture: {} (DH angles {}°); tremor peak {:.2} Hz; {}.\n",
        fit.posture,
        angles.join(", "),
        fit.peak_hz,
        if fit.has_phases {
            "cross-spectra fitted"
        } else {
            "band powers only (a summary: no phases)"
        }
    )
    .unwrap();
    let sensor = fit.units.iter().any(|u| u != "rad");
    writeln!(
        md,
        "| {} | measured RMS ({}) | fitted RMS ({}) | explained by the drive | sensor-noise floor |\n|---|---|---|---|---|",
        if sensor { "channel" } else { "DOF" },
        if sensor { "deg/s, m/s²" } else { "°" },
        if sensor { "deg/s, m/s²" } else { "°" },
    )
    .unwrap();
    // Joint angles and gyroscopes in degrees (per second); accelerometers in m/s².
    let shown = |i: usize, v: f64| {
        let rms = v.max(0.0).sqrt();
        if fit.units.get(i).is_some_and(|u| u == "m/s^2") {
            rms
        } else {
            rms.to_degrees()
        }
    };
    for (i, dof) in fit.dofs.iter().enumerate() {
        let measured = fit.measured_band_power_rad2[i];
        let fitted = fit.drive_band_power_rad2[i] + fit.noise_band_power_rad2[i];
        let pct = |v: f64| {
            if fitted > 0.0 {
                format!("{:.0} %", 100.0 * v / fitted)
            } else {
                "—".into()
            }
        };
        writeln!(
            md,
            "| {dof} | {:.4} | {:.4} | {} | {} |",
            shown(i, measured),
            shown(i, fitted),
            pct(fit.drive_band_power_rad2[i]),
            pct(fit.noise_band_power_rad2[i])
        )
        .unwrap();
    }
    writeln!(md).unwrap();
    if !fit.coherence.is_empty() {
        writeln!(
            md,
            "Band coherence, measured against fitted:\n\n| pair | measured | fitted |\n|---|---|---|"
        )
        .unwrap();
        for c in &fit.coherence {
            writeln!(md, "| {}–{} | {:.3} | {:.3} |", c.a, c.b, c.measured, c.fitted).unwrap();
        }
        writeln!(
            md,
            "\nMeasured coherence is a sample coherence over a finite number of Welch segments: it is biased \
             upward where the true coherence is low (for K independent segments its expectation at zero true \
             coherence is 1/K; Carter, Knapp & Nuttall 1973), so a small measured value is an upper estimate."
        )
        .unwrap();
        writeln!(md).unwrap();
    }
}

fn residual_section(md: &mut String, inference: &Inference) {
    writeln!(md, "## Residual\n").unwrap();
    writeln!(
        md,
        "χ²_min = {:.1} over {} data rows, {} degrees of freedom: reduced χ² {:.2} (1 when the model and the noise \
         model fit).",
        inference.chi2_min, inference.data_rows, inference.degrees_of_freedom, inference.reduced_chi2
    )
    .unwrap();
    for (k, r) in inference.recordings.iter().enumerate() {
        writeln!(md, "Recording {}: χ² {:.1} over {} rows.", k + 1, r.chi2, r.rows).unwrap();
    }
    if inference.reduced_chi2 > 2.0 {
        writeln!(
            md,
            "\nThe fit is worse than the noise allows (reduced χ² {:.2} > 2): the model does not explain these \
             spectra well (a posture other than the recorded one, a drive that is not independent across muscles, \
             a non-tremor movement in the band, or, for an accelerometer, the tremor's second harmonic in the band: \
             see the warnings). The intervals are widened by it, but treat them with care.",
            inference.reduced_chi2
        )
        .unwrap();
    }
    writeln!(md).unwrap();
}

fn cannot_tell_section(md: &mut String, inference: &Inference) {
    writeln!(md, "## What these recordings cannot tell\n").unwrap();
    let all = crate::dof::DOF_NAMES;
    let mut measured: Vec<&str> = Vec::new();
    for r in &inference.recordings {
        for d in &r.dofs {
            if !measured.contains(&d.as_str()) {
                measured.push(d);
            }
        }
    }
    let missing: Vec<&str> = all.iter().copied().filter(|d| !measured.contains(d)).collect();
    if !missing.is_empty() {
        writeln!(
            md,
            "- Tremor in {} is not recorded: muscles that move mainly those DOF are not seen.",
            missing.join(", ")
        )
        .unwrap();
    }
    let unbounded: Vec<String> = inference
        .muscles
        .iter()
        .filter(|m| !m.bounded)
        .map(|m| m.muscle.clone())
        .collect();
    if !unbounded.is_empty() {
        writeln!(
            md,
            "- {} barely move the measured DOF: any amplitude up to the cap is consistent with the data.",
            and_list(&unbounded)
        )
        .unwrap();
    }
    writeln!(
        md,
        "- The phases between muscles: the model takes the drives as independent (random phases). Plan with \
         `drive = \"inferred\"`, which keeps that assumption.\n- A muscle's interval is conditional on the \
         operating posture's moment arms and impedance (the tremor's spectral shape is profiled out, to first \
         order)."
    )
    .unwrap();
    if inference.recordings.iter().any(|r| !r.has_phases) {
        writeln!(md, "- A summary gives powers only: no coherence, so muscles that move the same DOF in different ratios are harder to tell apart.").unwrap();
    }
}
