//! `plan.html` of `tremorplan infer`: the muscle drive inferred from a recording, for a clinician. In order:
//! which muscles drive the tremor (with the interval each is known to); warnings; what the recording could
//! not separate (groups of muscles, antagonist pairs, joints not recorded); how well the model reproduces
//! each recording; then the details (spectra, the fit's statistics, provenance).

// HTML is written line by line: `write!` with `\n` keeps each line's markup in one literal.
#![allow(clippy::write_with_newline)]

use std::fmt::Write as _;

use super::html::{Interval, Page, escape, figure, interval_chart, plain_muscle, plain_output};
use super::inference::{InferenceContext, LISTED_AMPLITUDE_MVC, spectra_svg};
use super::units::significant;
use crate::dof::{MUSCLE_NAMES, N_MUSCLES};
use crate::error::Result;
use crate::inference::Inference;
use crate::model::Model;
use crate::output::OutputDir;
use crate::plan::scenario::Drive;
use crate::plan::{PlannedDevice, Problem};

fn and_list(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

/// Writes `plan.html` of an inference into `folder` (committed by the caller).
pub fn write_inference_html(
    folder: &mut OutputDir,
    model: &Model,
    inference: &Inference,
    context: &InferenceContext,
) -> Result<()> {
    folder.write("plan.html", inference_html(model, inference, context)?.as_bytes())
}

/// The page.
pub fn inference_html(model: &Model, inference: &Inference, context: &InferenceContext) -> Result<String> {
    let names: Vec<String> = context.recordings.iter().map(|(r, _)| r.clone()).collect();
    let mut page = Page::new(
        "Muscle drive inferred from recorded tremor",
        &format!(
            "From {} by tremorplan {} on the model {}. Which muscles' tremorogenic drive explains the recorded \
             tremor, and how well the recording pins each down; plan on it with drive = \"inferred\".",
            and_list(&names),
            env!("CARGO_PKG_VERSION"),
            model.name
        ),
    );
    page.section("drive", "The inferred drive", &drive(inference));
    let mut warn = String::new();
    if let Some(cut) = context.band_cut {
        write!(
            warn,
            "<p><strong>The default band was changed:</strong> {}.</p>\n",
            escape(&cut.describe())
        )
        .unwrap();
    }
    if context.warnings.is_empty() {
        warn.push_str("<p class=\"ok\">No warning.</p>\n");
    } else {
        warn.push_str("<ul class=\"warnings\">\n");
        for w in &context.warnings {
            write!(warn, "<li class=\"warn\">{}</li>\n", escape(w)).unwrap();
        }
        warn.push_str("</ul>\n");
    }
    page.section("warnings", "Warnings", &warn);
    page.section(
        "separate",
        "What the recording could not separate",
        &cannot_separate(inference),
    );
    if let Some(sensor) = context.sensor {
        page.section(
            "sensor",
            "What the sensor could and could not tell",
            &sensor_section(sensor),
        );
    }
    page.section(
        "fit",
        "How well the model reproduces the recording",
        &fit_tables(inference),
    );
    page.section("details", "Details", &details(model, inference, context)?);
    Ok(page.finish())
}

fn drive(inference: &Inference) -> String {
    let mut s = String::new();
    if let Some(unit) = inference.largest_contributing_unit() {
        let names: Vec<String> = unit
            .iter()
            .map(|&j| plain_muscle(&inference.muscles[j].muscle))
            .collect();
        let share: f64 = unit.iter().map(|&j| inference.muscles[j].power_share).sum();
        write!(
            s,
            "<p class=\"headline\">Largest contributor: {} ({:.0} % of the fitted tremor power)</p>\n",
            escape(&and_list(&names)),
            100.0 * share
        )
        .unwrap();
        if unit.len() > 1 {
            s.push_str(
                "<p>The recording cannot tell these muscles apart: it names them together, not one of them.</p>\n",
            );
        }
    } else {
        s.push_str("<p class=\"headline\">No muscle has any fitted drive.</p>\n");
    }
    let listed = super::inference::listed_muscles(inference);
    write!(
        s,
        "<p>Amplitudes are peak drive amplitudes as a fraction of maximal voluntary contraction (MVC). Each \
         interval holds every amplitude consistent with the recording ({:.0} % profile likelihood). Muscles with \
         a fitted amplitude of {LISTED_AMPLITUDE_MVC} MVC or more are listed.</p>\n",
        100.0 * inference.confidence
    )
    .unwrap();
    if listed.is_empty() {
        return s;
    }
    let rows: Vec<Interval> = listed
        .iter()
        .map(|&j| {
            let m = &inference.muscles[j];
            Interval {
                label: plain_muscle(&m.muscle),
                value: m.amplitude_mvc,
                low: m.min_mvc,
                high: m.max_mvc,
            }
        })
        .collect();
    let alt = format!(
        "Inferred drive amplitudes (MVC) with intervals: {}",
        rows.iter()
            .map(|r| format!(
                "{} {} ({} to {})",
                r.label,
                significant(r.value, 3),
                significant(r.low, 3),
                significant(r.high, 3)
            ))
            .collect::<Vec<_>>()
            .join("; ")
    );
    s.push_str(&figure(
        &interval_chart("Drive amplitude (MVC): fit and interval", &rows, "MVC"),
        &alt,
        "",
    ));
    s.push_str(
        "<div class=\"scroll\"><table><thead><tr><th scope=\"col\">muscle</th><th scope=\"col\">fitted (MVC)</th>\
         <th scope=\"col\">consistent with the recording (MVC)</th><th scope=\"col\">share of the fitted power</th></tr></thead><tbody>\n",
    );
    for &j in &listed {
        let m = &inference.muscles[j];
        write!(
            s,
            "<tr data-muscle=\"{}\"><td>{}</td><td class=\"num\" data-mvc=\"{}\">{}</td><td class=\"num\">{} – {}{}</td><td class=\"num\">{:.1} %</td></tr>\n",
            escape(&m.muscle),
            escape(&plain_muscle(&m.muscle)),
            m.amplitude_mvc,
            significant(m.amplitude_mvc, 3),
            significant(m.min_mvc, 3),
            significant(m.max_mvc, 3),
            if m.bounded { "" } else { " (not bounded)" },
            100.0 * m.power_share
        )
        .unwrap();
    }
    s.push_str("</tbody></table></div>\n");
    s
}

/// Whether a recording's channels are a wearable sensor's (not joint angles).
fn is_sensor(fit: &crate::inference::RecordingFit) -> bool {
    fit.units.iter().any(|u| u != "rad")
}

/// How a channel's RMS is shown: the factor from its SI unit and the unit shown (joint angles and angular
/// velocities in degrees, accelerations in m/s²).
fn display_unit(si: Option<&str>) -> (f64, &'static str) {
    match si {
        None | Some("rad") => (180.0 / std::f64::consts::PI, "°"),
        Some("rad/s") => (180.0 / std::f64::consts::PI, "°/s"),
        Some(_) => (1.0, " m/s²"),
    }
}

/// The wearable sensor: where it was, how its mounting was found, and what it can and cannot identify
/// (fit.md's section of the same name).
fn sensor_section(s: &crate::inference::sensor_fit::SensorReport) -> String {
    let mut out = String::new();
    write!(
        out,
        "<p>A sensor on the {} {}; channels {}; {} ({:.1} s of samples, {} Welch segments) at {} Hz.</p>\n",
        escape(s.site.name()),
        escape(&s.placement()),
        escape(&s.channels.join(", ")),
        escape(&s.windows),
        s.used_s,
        s.segments,
        s.rate_hz
    )
    .unwrap();
    let m = &s.mounting;
    match (m.given, m.psi_deg) {
        (true, _) => write!(
            out,
            "<p>Mounting given; the measured gravity is {} from the one the posture and mounting predict.</p>\n",
            m.gravity_angle_deg
                .map(|a| format!("{a:.1}°"))
                .unwrap_or_else(|| "not measured (no accelerometer)".into())
        )
        .unwrap(),
        (false, Some(psi)) => write!(
            out,
            "<p>Mounting unknown: gravity fixes two of its three angles; the third (a turn about the vertical) \
             was profiled: best {psi:.1}°, and {} of the {} angles tried are consistent with the recording. The \
             intervals cover all of them.{}</p>\n",
            m.consistent_psi_deg.len(),
            m.profile.len(),
            if m.dense_search {
                super::inference::second_search_sentence()
            } else {
                String::new()
            }
        )
        .unwrap(),
        (false, None) => {}
    }
    out.push_str("<ul>\n");
    for line in &s.statements {
        write!(out, "<li>{}</li>\n", escape(line)).unwrap();
    }
    out.push_str("</ul>\n<table><thead><tr><th scope=\"col\">joint</th><th scope=\"col\">seen by the sensor</th></tr></thead><tbody>\n");
    for (v, d) in s.identifiability.visibility.iter().zip(crate::dof::DOF_NAMES) {
        write!(
            out,
            "<tr><th scope=\"row\">{} ({d})</th><td class=\"num\">{:.0} %</td></tr>\n",
            escape(&plain_output(d)),
            100.0 * v
        )
        .unwrap();
    }
    out.push_str(
        "</tbody></table>\n<p class=\"note\">Seen: the share of each joint's rotation the sensor's signals respond \
         to (0 %: the sensor cannot see that joint move, so muscles acting only there are not measured).</p>\n",
    );
    out
}

fn cannot_separate(inference: &Inference) -> String {
    let mut items = Vec::new();
    for g in &inference.groups {
        if g.combined_max_mvc < LISTED_AMPLITUDE_MVC {
            continue;
        }
        let names: Vec<String> = g.muscles.iter().map(|m| plain_muscle(m)).collect();
        items.push(format!(
            "<li class=\"warn\">{} cannot be told apart by this recording: together {}–{} MVC (fitted {}). How \
             the drive is shared between them is the fit's choice, not the data's; a dose planned on one of them \
             rests on that choice.</li>",
            escape(&and_list(&names)),
            significant(g.combined_min_mvc, 3),
            significant(g.combined_max_mvc, 3),
            significant(g.combined_mvc, 3)
        ));
    }
    for p in inference.antagonists.iter().filter(|p| p.matters) {
        items.push(format!(
            "<li class=\"warn\">{} and {} pull in opposite directions at the recorded joints and give identical \
             spectra: the recording says that the pair drives the tremor, not which of the two. EMG of both would \
             tell; do not plan on one of them without it.</li>",
            escape(&plain_muscle(&p.a)),
            escape(&plain_muscle(&p.b))
        ));
    }
    let mut measured: Vec<&str> = Vec::new();
    // A sensor's channels are not joints: what it cannot see is in its own section (from its map H).
    for r in inference.recordings.iter().filter(|r| !is_sensor(r)) {
        for d in &r.dofs {
            if !measured.contains(&d.as_str()) {
                measured.push(d);
            }
        }
    }
    let missing: Vec<String> = crate::dof::DOF_NAMES
        .iter()
        .filter(|d| !measured.contains(d))
        .map(|d| plain_output(d))
        .collect();
    if !missing.is_empty() && !inference.recordings.iter().any(is_sensor) {
        items.push(format!(
            "<li>Not recorded: {}. Muscles that move mainly these joints are not seen.</li>",
            escape(&and_list(&missing))
        ));
    }
    let unbounded: Vec<String> = inference
        .muscles
        .iter()
        .filter(|m| !m.bounded)
        .map(|m| m.muscle.clone())
        .collect();
    if !unbounded.is_empty() {
        items.push(format!(
            "<li>{} barely move the recorded joints: any amplitude up to the cap is consistent with the data.</li>",
            escape(&and_list(&unbounded))
        ));
    }
    items.push(
        "<li>The phases between muscles: the drives are taken as independent (random phases). Plans on this drive \
         keep that assumption.</li>"
            .into(),
    );
    let mut s = String::from("<ul class=\"warnings\">\n");
    for i in items {
        s.push_str(&i);
        s.push('\n');
    }
    s.push_str("</ul>\n");
    s
}

fn fit_tables(inference: &Inference) -> String {
    let mut s = String::new();
    for (k, fit) in inference.recordings.iter().enumerate() {
        write!(
            s,
            "<h3>Recording {}: <code>{}</code></h3>\n<p>Operating posture {}; tremor peak {:.2} Hz; {}.</p>\n\
             <div class=\"scroll\"><table><thead><tr><th scope=\"col\">{}</th><th scope=\"col\">recorded RMS</th>\
             <th scope=\"col\">model RMS</th><th scope=\"col\">explained by the drive</th><th scope=\"col\">sensor-noise floor</th></tr></thead><tbody>\n",
            k + 1,
            escape(&fit.source),
            escape(&fit.posture),
            fit.peak_hz,
            if fit.has_phases {
                "cross-spectra fitted"
            } else {
                "band powers only (a summary: no phases)"
            },
            if is_sensor(fit) { "sensor channel" } else { "joint" }
        )
        .unwrap();
        for (i, dof) in fit.dofs.iter().enumerate() {
            let (scale, unit) = display_unit(fit.units.get(i).map(String::as_str));
            let measured = fit.measured_band_power_rad2[i];
            let fitted = fit.drive_band_power_rad2[i] + fit.noise_band_power_rad2[i];
            let pct = |v: f64| {
                if fitted > 0.0 {
                    format!("{:.0} %", 100.0 * v / fitted)
                } else {
                    "—".into()
                }
            };
            write!(
                s,
                "<tr><th scope=\"row\">{} ({})</th><td class=\"num\">{}{unit}</td><td class=\"num\">{}{unit}</td><td class=\"num\">{}</td><td class=\"num\">{}</td></tr>\n",
                escape(&plain_output(dof)),
                escape(dof),
                significant(measured.max(0.0).sqrt() * scale, 3),
                significant(fitted.max(0.0).sqrt() * scale, 3),
                pct(fit.drive_band_power_rad2[i]),
                pct(fit.noise_band_power_rad2[i])
            )
            .unwrap();
        }
        s.push_str("</tbody></table></div>\n");
    }
    write!(
        s,
        "<p>χ² {:.1} over {} data rows, {} degrees of freedom: reduced χ² {:.2} (about 1 when the model and the \
         noise model fit){}.</p>\n",
        inference.chi2_min,
        inference.data_rows,
        inference.degrees_of_freedom,
        inference.reduced_chi2,
        if inference.reduced_chi2 > 2.0 {
            "; the fit is worse than the noise allows, so treat the intervals with care"
        } else {
            ""
        }
    )
    .unwrap();
    s
}

fn details(model: &Model, inference: &Inference, context: &InferenceContext) -> Result<String> {
    let mut s = String::from("<h3>Spectra</h3>\n");
    for fit in &inference.recordings {
        let title = if is_sensor(fit) {
            format!(
                "Power spectral density of {}: measured and fitted, for the channels of the sensor with the most \
                 power (unit on the vertical axis)",
                fit.source
            )
        } else {
            format!(
                "Power spectral density of {}: measured and fitted, per joint (deg²/Hz)",
                fit.source
            )
        };
        s.push_str(&figure(&spectra_svg(fit)?, &title, &title));
    }
    write!(
        s,
        "<h3>Provenance</h3>\n<ul>\n<li>tremorplan {}: <code>{}</code></li>\n<li>model {} ({}), SHA-256 <code>{}</code></li>\n",
        env!("CARGO_PKG_VERSION"),
        escape(context.command),
        escape(&model.name),
        escape(&model.source.label()),
        escape(&model.content_hash)
    )
    .unwrap();
    for (r, sha) in &context.recordings {
        write!(
            s,
            "<li>recording <code>{}</code>, SHA-256 <code>{sha}</code></li>\n",
            escape(r)
        )
        .unwrap();
    }
    s.push_str(
        "</ul>\n<p class=\"note\">The whole inference (every muscle's interval, the settings) is in fit.json; \
         the drive for planning in drive.csv.</p>\n",
    );
    Ok(s)
}

/// plan.html's section on a plan's inferred drive: the muscles that drive the tremor with their intervals, and the
/// groups the recording could not tell apart (the drive file's `group` column).
pub fn plan_drive_section(problem: &Problem, devices: &[PlannedDevice]) -> String {
    let Drive::Inferred {
        fitted,
        amplitude_min,
        amplitude_max,
        file,
        recordings,
        ..
    } = &problem.spec.scenario.drive
    else {
        return String::new();
    };
    let listed = LISTED_AMPLITUDE_MVC;
    let mut s = format!(
        "<p>The plan's drive was inferred by <code>tremorplan infer</code> from the recorded tremor of {} (drive file \
         <code>{}</code>), with independent random phases. Amplitudes are peak drive amplitudes, as a fraction of \
         maximal voluntary contraction (MVC); the interval holds every amplitude consistent with the recording.</p>\n",
        if recordings.is_empty() {
            "a recording the file does not name".to_string()
        } else {
            recordings
                .iter()
                .map(|r| format!("<code>{}</code>", escape(r)))
                .collect::<Vec<_>>()
                .join(", ")
        },
        escape(&file.display().to_string())
    );
    let mut rows: Vec<usize> = (0..N_MUSCLES)
        .filter(|&j| fitted[j] >= listed || amplitude_min[j] >= listed)
        .collect();
    rows.sort_by(|&a, &b| fitted[b].total_cmp(&fitted[a]));
    if rows.is_empty() {
        write!(s, "<p>No muscle has a fitted amplitude of {listed} MVC or more.</p>\n").unwrap();
    } else {
        s.push_str(
            "<div class=\"scroll\"><table><thead><tr><th scope=\"col\">muscle</th><th scope=\"col\">fitted (MVC)</th>\
             <th scope=\"col\">consistent with the recording (MVC)</th></tr></thead><tbody>\n",
        );
        for j in rows {
            write!(
                s,
                "<tr><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{} – {}</td></tr>\n",
                escape(&plain_muscle(MUSCLE_NAMES[j])),
                significant(fitted[j], 3),
                significant(amplitude_min[j], 3),
                significant(amplitude_max[j], 3)
            )
            .unwrap();
        }
        s.push_str("</tbody></table></div>\n");
    }
    // Groups from the drive file: muscles sharing a group number the recording cannot tell apart.
    let groups = std::fs::read_to_string(file)
        .map(|t| drive_file_groups(&t))
        .unwrap_or_default();
    // A group matters when the fit gives it drive or the plan doses one of its muscles; the others are listed.
    let dosed: Vec<&str> = devices
        .iter()
        .flat_map(|d| d.reductions.iter().map(|r| r.muscle.as_str()))
        .collect();
    let (mattering, quiet): (Vec<&Vec<usize>>, Vec<&Vec<usize>>) =
        groups.iter().filter(|g| g.len() > 1).partition(|g| {
            g.iter().map(|&j| fitted[j]).sum::<f64>() >= listed || g.iter().any(|&j| dosed.contains(&MUSCLE_NAMES[j]))
        });
    s.push_str("<h3>What the recording could not separate</h3>\n");
    if mattering.is_empty() {
        s.push_str(
            "<p class=\"ok\">Every muscle the fit gives a drive, and every muscle the plan doses, is told apart from the others.</p>\n",
        );
    } else {
        s.push_str("<ul class=\"warnings\">\n");
        for g in mattering {
            let names: Vec<String> = g.iter().map(|&j| plain_muscle(MUSCLE_NAMES[j])).collect();
            write!(
                s,
                "<li class=\"warn\">{} cannot be told apart by the recording: how their drive is shared between them \
                 is the fit's choice, not the data's (fitted {}). A dose planned on one of them rests on that choice.</li>\n",
                escape(&and_list(&names)),
                g.iter()
                    .map(|&j| format!("{} {}", MUSCLE_NAMES[j], significant(fitted[j], 3)))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
            .unwrap();
        }
        s.push_str("</ul>\n");
    }
    if !quiet.is_empty() {
        write!(
            s,
            "<p class=\"note\">Also not told apart, with no fitted drive and no dose: {}.</p>\n",
            quiet
                .iter()
                .map(|g| g.iter().map(|&j| MUSCLE_NAMES[j]).collect::<Vec<_>>().join("/"))
                .collect::<Vec<_>>()
                .join("; ")
        )
        .unwrap();
    }
    s
}

/// The groups of an inferred drive file's `group` column: muscle indices per group number, in file order.
fn drive_file_groups(text: &str) -> Vec<Vec<usize>> {
    let mut lines = text.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let Some(header) = lines.next() else { return Vec::new() };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let (Some(m), Some(g)) = (
        cols.iter().position(|c| *c == "muscle"),
        cols.iter().position(|c| *c == "group"),
    ) else {
        return Vec::new();
    };
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    for line in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let (Some(muscle), Some(group)) = (cells.get(m), cells.get(g)) else {
            continue;
        };
        let Some(j) = MUSCLE_NAMES.iter().position(|n| n == muscle) else {
            continue;
        };
        if group.is_empty() {
            continue;
        }
        match groups.iter_mut().find(|(k, _)| k == group) {
            Some((_, members)) => members.push(j),
            None => groups.push((group.to_string(), vec![j])),
        }
    }
    groups.into_iter().map(|(_, m)| m).collect()
}
