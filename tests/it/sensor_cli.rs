//! `infer --sensor` and `simulate --sensor` from the command line: a synthetic watch recording through the
//! whole path, bad input as typed errors (exit 2), and the worked example on the real PPP watch file.

use std::path::Path;

use crate::common::{self, SHARED_ABSENT, stderr, tremorplan};

/// `simulate` of PT 0.1 MVC in posture 4 on a watch (the forearm): the start of every simulated recording here.
const WATCH_PT: [&str; 7] = [
    "simulate",
    "--muscles",
    "PT=0.1",
    "--posture",
    "4",
    "--sensor",
    "forearm",
];

/// `dir/watch.csv`: a synthetic watch recording of PT 0.1 MVC in posture 4 (30 dB, 40 s, mounting a quarter turn
/// about z), with `extra` options of `simulate`.
fn simulated_watch(dir: &Path, extra: &[&str]) -> std::path::PathBuf {
    let csv = dir.join("watch.csv");
    common::simulate_watch(&csv, "PT=0.1", extra);
    csv
}

/// `infer FILE --posture 4 [--sensor forearm] [--band BAND] --out OUT` (exit 0): its stderr, fit.json and fit.md.
fn infer_at_posture_4(
    file: &Path,
    sensor: bool,
    band: Option<&str>,
    out: &Path,
) -> (String, serde_json::Value, String) {
    let mut args = vec!["infer", file.to_str().unwrap(), "--posture", "4"];
    if sensor {
        args.extend_from_slice(&["--sensor", "forearm"]);
    }
    if let Some(b) = band {
        args.extend_from_slice(&["--band", b]);
    }
    args.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let o = tremorplan(&args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let fit: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("fit.json")).unwrap()).unwrap();
    let md = std::fs::read_to_string(out.join("fit.md")).unwrap();
    (stderr(&o), fit, md)
}

/// fit.json of `infer CSV --sensor forearm --posture 4 --band 4:10 --out OUT` with `extra` options.
fn inferred_watch(csv: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "infer",
        csv.to_str().unwrap(),
        "--sensor",
        "forearm",
        "--posture",
        "4",
        "--band",
        "4:10",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = tremorplan(&args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    serde_json::from_str(&std::fs::read_to_string(out.join("fit.json")).unwrap()).unwrap()
}

/// A synthetic watch recording (PT 0.1 MVC, posture 4, 30 dB, jittered time stamps, mounting a quarter turn
/// about z), fitted with the mounting unknown: PT's interval (or its group's) holds 0.1 MVC, and fit.json
/// says the watch cannot see WFE and WRUD.
#[test]
fn simulated_watch_through_infer() {
    let dir = common::scratch_dir("sensor-cli-watch");
    let csv = simulated_watch(&dir, &["--jitter", "watch"]);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(
        text.starts_with("time_s,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,acc_x_m_s2"),
        "{}",
        &text[..80]
    );
    let out = dir.join("infer");
    let fit = inferred_watch(&csv, &out, &[]);
    let invisible = &fit["sensor"]["identifiability"]["invisible"];
    assert_eq!(invisible, &serde_json::json!(["WFE", "WRUD"]));
    let muscles = fit["inference"]["muscles"].as_array().unwrap();
    let pt = muscles.iter().find(|m| m["muscle"] == "PT").unwrap();
    let own = pt["min_mvc"].as_f64().unwrap() <= 0.1 && 0.1 <= pt["max_mvc"].as_f64().unwrap();
    let group = pt["group"].as_u64().is_some_and(|g| {
        let g = &fit["inference"]["groups"][g as usize];
        g["combined_min_mvc"].as_f64().unwrap() <= 0.1 && 0.1 <= g["combined_max_mvc"].as_f64().unwrap()
    });
    println!("PT: {pt}");
    assert!(own || group, "PT {pt}");
    // The fit reported is the lowest χ² of the profile's full fits (the quick search's own best had fitted this
    // recording at reduced χ² 51 with PT at 0.037 MVC; the scan's lowest point, 4° from it, at 2.5), and its point
    // estimate is near the truth.
    let m = &fit["sensor"]["mounting"];
    let best = m["psi_deg"].as_f64().unwrap();
    let full: Vec<(f64, f64)> = m["profile"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["quick"] == false)
        .map(|p| (p["psi_deg"].as_f64().unwrap(), p["chi2"].as_f64().unwrap()))
        .collect();
    let lowest = full
        .iter()
        .copied()
        .fold((f64::NAN, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
    println!(
        "reported ψ {best:.2}°, reduced χ² {:.2}; lowest full χ² {:.1} at {:.2}°",
        fit["inference"]["reduced_chi2"], lowest.1, lowest.0
    );
    assert!(
        (best - lowest.0).abs() < 1e-9,
        "reported ψ {best} is not the lowest χ² {lowest:?}"
    );
    // The model is exact for a synthetic recording: at the minimum it fits to the noise.
    let reduced = fit["inference"]["reduced_chi2"].as_f64().unwrap();
    assert!(reduced < 2.0, "reduced χ² {reduced}");
    let estimate = pt["amplitude_mvc"].as_f64().unwrap();
    assert!(
        (0.05..=0.15).contains(&estimate),
        "PT's estimate {estimate} far from the planted 0.1"
    );
    let md = std::fs::read_to_string(out.join("fit.md")).unwrap();
    assert!(md.contains("## What the sensor could and could not tell"), "{md}");
    assert!(md.contains("it cannot see WFE, WRUD at all"), "{md}");
    // plan.html: the sensor's own section, its channels in their units (not as joint angles in degrees), and
    // no claim that the joints were "not recorded" (a sensor records no joint directly).
    let html = std::fs::read_to_string(out.join("plan.html")).unwrap();
    assert!(
        html.contains("What the sensor could and could not tell"),
        "no sensor section"
    );
    assert!(
        html.contains("it cannot see WFE, WRUD at all"),
        "the sensor's statements"
    );
    assert!(
        html.contains("°/s</td>") && html.contains(" m/s²</td>"),
        "channel units in the fit table"
    );
    assert!(
        !html.contains("Not recorded:"),
        "a sensor's channels called unrecorded joints"
    );
    assert!(
        !html.contains("per joint (deg²/Hz)"),
        "sensor spectra labelled as joint angles"
    );
    let row = |dof: &str| {
        let at = html
            .find(&format!("({dof})</th><td class=\"num\">"))
            .unwrap_or_else(|| panic!("{dof} row"));
        html[at..]
            .split("<td class=\"num\">")
            .nth(1)
            .unwrap()
            .split(" %")
            .next()
            .unwrap()
            .to_string()
    };
    assert_eq!(row("WFE"), "0", "the watch cannot see wrist flexion");
    assert_eq!(row("EFE"), "100", "the watch sees elbow flexion");
}

/// A watch 2 cm behind the forearm's axis (the dorsal wrist, `-0.02,0,0`): pronation–supination then moves it
/// tangentially. Simulated with the offset (PT 0.1 MVC, posture 4, 30 dB), the fit with the same offset and the
/// mounting given fits to the noise and covers PT; the fit that puts the watch on the axis fits far worse
/// (measured reduced χ² 0.76 against 170). fit.md says where the watch sat.
#[test]
fn a_watch_off_the_forearm_axis() {
    let dir = common::scratch_dir("sensor-cli-offset");
    let csv = simulated_watch(&dir, &["--sensor-offset-m=-0.02,0,0"]);
    let fit_with = |extra: &[&str], name: &str| {
        let out = dir.join(name);
        let fit = inferred_watch(&csv, &out, extra);
        (fit, std::fs::read_to_string(out.join("fit.md")).unwrap())
    };
    // The mounting given, so that only the offset differs between the fits.
    let (with, md) = fit_with(&["--mounting", "-y,+x,+z", "--sensor-offset-m=-0.02,0,0"], "with");
    let (without, _) = fit_with(&["--mounting", "-y,+x,+z"], "without");
    let reduced = |f: &serde_json::Value| f["inference"]["reduced_chi2"].as_f64().unwrap();
    let pt = |f: &serde_json::Value| {
        let m = f["inference"]["muscles"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["muscle"] == "PT")
            .unwrap()
            .clone();
        (
            m["min_mvc"].as_f64().unwrap(),
            m["amplitude_mvc"].as_f64().unwrap(),
            m["max_mvc"].as_f64().unwrap(),
        )
    };
    println!("with the offset: reduced χ² {:.2}, PT {:?}", reduced(&with), pt(&with));
    println!(
        "on the axis: reduced χ² {:.2}, PT {:?}",
        reduced(&without),
        pt(&without)
    );
    assert_eq!(with["sensor"]["offset_m"], serde_json::json!([-0.02, 0.0, 0.0]));
    assert!(reduced(&with) < 2.0, "reduced χ² {}", reduced(&with));
    let (lo, _, hi) = pt(&with);
    assert!(lo <= 0.1 && 0.1 <= hi, "PT {:?}", pt(&with));
    assert!(
        reduced(&without) > 2.0 * reduced(&with),
        "the axis fits as well as the offset"
    );
    assert!(
        md.contains("0.020 m off the segment's long axis (-0.020, 0.000, 0.000 m in its link frame)"),
        "{md}"
    );
}

/// Bad input: each a typed error with exit 2 and a message naming what was expected.
#[test]
fn bad_sensor_input_is_a_typed_error() {
    let dir = common::scratch_dir("sensor-cli-bad");
    let gyro_only = dir.join("gyro.csv");
    let mut csv = String::from("time_s,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s\n");
    for k in 0..3000 {
        let t = k as f64 / 100.0;
        csv.push_str(&format!(
            "{t},{},0,0\n",
            0.3 * (2.0 * std::f64::consts::PI * 5.0 * t).sin()
        ));
    }
    std::fs::write(&gyro_only, csv).unwrap();
    let no_gyro = dir.join("acc.csv");
    std::fs::write(&no_gyro, "time_s,acc_x_g,acc_y_g,acc_z_g\n0,0,1,0\n0.01,0,1,0\n").unwrap();
    let g = gyro_only.to_str().unwrap();
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let never = dir.join("never.csv");
    let never = never.to_str().unwrap();
    // `simulate` of PT in posture 4 on a watch, with `extra`, to a file that must never be written.
    let simulate = |extra: &[&'static str]| {
        let mut args = WATCH_PT.to_vec();
        args.extend_from_slice(extra);
        args.extend_from_slice(&["-o", never]);
        args
    };
    let cases: Vec<(Vec<&str>, &[&str])> = vec![
        (
            vec!["infer", g, "--sensor", "ankle", "--posture", "4", "--out", out],
            &["ankle", "forearm", "hand"],
        ),
        (
            vec!["infer", g, "--sensor", "forearm", "--out", out],
            &["--posture", "no joint angles"],
        ),
        // a sensor's file read as joint angles: the error says which reader it needs
        (
            vec!["infer", g, "--posture", "4", "--out", out],
            &["gyro.csv:1:8: unknown column `gyro_x_rad_s`", "--sensor forearm|hand"],
        ),
        (
            vec!["infer", g, "--sensor", "forearm", "--posture", "4", "--out", out],
            &["no accelerometer", "--mounting"],
        ),
        (
            vec![
                "infer",
                g,
                "--sensor",
                "forearm",
                "--posture",
                "4",
                "--mounting",
                "+x,+x,+z",
                "--out",
                out,
            ],
            &["given twice"],
        ),
        (
            vec![
                "infer",
                g,
                "--sensor",
                "forearm",
                "--posture",
                "4",
                "--mounting",
                "+x,+y,+z",
                "--windows",
                "some",
                "--out",
                out,
            ],
            &["--windows: unknown sample selection `some`; valid: all, tremor"],
        ),
        (
            vec![
                "infer",
                g,
                "--sensor",
                "forearm",
                "--posture",
                "4",
                "--sensor-distance-m",
                "0.9",
                "--out",
                out,
            ],
            &["--sensor-distance-m", "off the segment"],
        ),
        (
            vec![
                "infer",
                g,
                "--sensor",
                "forearm",
                "--posture",
                "4",
                "--sensor-offset-m",
                "0.02,0",
                "--out",
                out,
            ],
            &["--sensor-offset-m", "three numbers x,y,z"],
        ),
        (
            simulate(&["--sensor-offset-m=0.3,0,0"]),
            &["--sensor-offset-m", "off the limb"],
        ),
        (
            vec![
                "infer",
                no_gyro.to_str().unwrap(),
                "--sensor",
                "forearm",
                "--posture",
                "4",
                "--out",
                out,
            ],
            &["gyro"],
        ),
        (
            simulate(&["--jitter", "often"]),
            &["--jitter: unknown time-stamp jitter `often`; valid: none, watch"],
        ),
    ];
    for (args, needles) in cases {
        let o = tremorplan(&args);
        let e = stderr(&o);
        println!("{args:?}: {e}");
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(!Path::new(never).exists(), "{args:?}: wrote {never}");
        for n in needles {
            assert!(e.contains(n), "{args:?}: `{n}` not in: {e}");
        }
    }
}

/// The worked example on the real watch file: tremor windows → the drive with its groups; fit.json states what
/// the watch cannot see and that its mounting was profiled about gravity.
#[test]
#[cfg_attr(
    shared_absent,
    ignore = "needs ../shared (the authors' reference set), which is absent"
)]
fn ppp_watch_worked_example() {
    let raw = crate::tremor::ppp("raw");
    let dir = common::scratch_dir("sensor-cli-ppp");
    let out = dir.join("infer");
    let o = tremorplan(&[
        "infer",
        raw.parent().unwrap().to_str().unwrap(),
        "--sensor",
        "forearm",
        "--windows",
        "tremor",
        "--posture",
        "1",
        "--band",
        "3:10",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}: {SHARED_ABSENT}?", stderr(&o));
    let e = stderr(&o);
    println!("{e}");
    assert!(e.contains("22 of 125 windows labelled tremor"), "{e}");
    let fit: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("fit.json")).unwrap()).unwrap();
    let s = &fit["sensor"];
    assert_eq!(s["identifiability"]["invisible"], serde_json::json!(["WFE", "WRUD"]));
    assert_eq!(s["mounting"]["given"], serde_json::json!(false));
    assert_eq!(s["segments"], serde_json::json!(22));
    println!("mounting: {}", s["mounting"]["consistent_psi_deg"]);
    assert!(!fit["inference"]["groups"].as_array().unwrap().is_empty());
}

/// A tremor at f₀ puts power at 2f₀ into an accelerometer (centripetal acceleration and gravity's tilt are
/// second order in the motion; the simulator's kinematics are nonlinear): fitted in the default band
/// (4–12 Hz), which holds 2f₀ for a 6 Hz tremor, `infer` warns and advises a band, and in that band the same
/// recording fits far better.
#[test]
fn an_accelerometers_second_harmonic_in_a_band_given_is_a_warning_and_the_default_band_is_cut_below_it() {
    let dir = common::scratch_dir("sensor-cli-harmonic");
    let csv = simulated_watch(&dir, &[]);
    let run = |band: Option<&str>, out: &str| infer_at_posture_4(&csv, true, band, &dir.join(out));
    let harmonic_warning = |fit: &serde_json::Value| {
        fit["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .find_map(|w| w.as_str().filter(|w| w.contains("second harmonic")).map(str::to_string))
    };
    // The whole default band asked for explicitly: fitted as given, with the warning and its advice.
    let (e, whole, _) = run(Some("4:12"), "whole-band");
    let warning = harmonic_warning(&whole).unwrap_or_else(|| panic!("no harmonic warning: {e}"));
    assert!(e.contains("WARNING") && e.contains("second harmonic"), "{e}");
    assert!(whole["sensor"]["band_cut"].is_null(), "a band given is not cut");
    let advised = warning
        .split("--band ")
        .nth(1)
        .and_then(|rest| rest.split(')').next())
        .unwrap_or_else(|| panic!("no band advised: {warning}"))
        .to_string();
    let whole_chi2 = whole["inference"]["reduced_chi2"].as_f64().unwrap();
    // The default band: cut below the harmonic and fitted again, said on stderr, in fit.json and in fit.md.
    let (e, auto, md) = run(None, "default-band");
    assert!(
        harmonic_warning(&auto).is_none(),
        "the cut band leaves the harmonic out: {e}"
    );
    assert!(
        e.contains("the band ends below it; fitted over 4–") && !e.contains("WARNING: "),
        "{e}"
    );
    let cut = &auto["sensor"]["band_cut"];
    assert_eq!(cut["first_hz"], serde_json::json!([4.0, 12.0]), "{cut}");
    let (low, high) = advised.split_once(':').unwrap();
    let advised_hz = [low.parse::<f64>().unwrap(), high.parse::<f64>().unwrap()];
    assert_eq!(
        cut["fitted_hz"],
        serde_json::json!(advised_hz),
        "the band the warning advises: {cut}"
    );
    assert!(
        cut["harmonic_excess"].as_f64().is_some_and(|x| x > 3.0),
        "the harmonic stands out: {cut}"
    );
    assert!(
        md.contains("**The default band was changed:**") && md.contains("--band 4:12 fits the band 4–12 Hz as it is"),
        "{md}"
    );
    assert!(
        md.contains(&format!("Fitted over {}–{} Hz", low, high)),
        "fit.md names the band fitted"
    );
    // ... and the same fit as the advised band given explicitly, which neither warns nor cuts.
    let (e, advised_fit, _) = run(Some(&advised), "advised-band");
    assert!(
        harmonic_warning(&advised_fit).is_none() && !e.contains("second harmonic"),
        "{e}"
    );
    assert!(advised_fit["sensor"]["band_cut"].is_null());
    assert_eq!(
        auto["inference"], advised_fit["inference"],
        "the default band's fit is the advised band's"
    );
    let auto_chi2 = auto["inference"]["reduced_chi2"].as_f64().unwrap();
    println!("reduced chi2: --band 4:12 {whole_chi2:.2}, default (cut to {advised}) {auto_chi2:.2}");
    assert!(
        auto_chi2 < 2.0 && auto_chi2 < whole_chi2 / 2.0,
        "{whole_chi2} -> {auto_chi2}"
    );
}

/// A slow (Parkinsonian-like) tremor at 3.6 Hz, below the default band's 4 Hz, recorded as joint angles and by a
/// watch: fitted from 4 Hz the band holds only the tremor's upper flank and every amplitude counts only the
/// power within it, so the planted FCR 0.1 and ECRL 0.05 MVC fall outside their intervals at a good χ². With the
/// default band its lower edge moves below the peak and the intervals hold them; a band given that starts at
/// the peak is fitted as given, with the warning.
#[test]
fn a_tremor_below_the_default_band_moves_its_lower_edge_and_a_band_given_there_warns() {
    let dir = common::scratch_dir("sensor-cli-slow");
    let planted = [("FCR", 0.1), ("ECRL", 0.05)];
    let amplitudes = |fit: &serde_json::Value| -> Vec<(f64, f64, f64)> {
        planted
            .iter()
            .map(|(name, _)| {
                let m = fit["inference"]["muscles"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .find(|m| m["muscle"] == *name)
                    .unwrap();
                (
                    m["amplitude_mvc"].as_f64().unwrap(),
                    m["min_mvc"].as_f64().unwrap(),
                    m["max_mvc"].as_f64().unwrap(),
                )
            })
            .collect()
    };
    for sensor in [false, true] {
        let file = dir.join(if sensor { "watch.csv" } else { "angles.csv" });
        let mut args = vec![
            "simulate",
            "--muscles",
            "FCR=0.1,ECRL=0.05",
            "--posture",
            "4",
            "--peak-hz",
            "3.6",
            "-o",
            file.to_str().unwrap(),
        ];
        if sensor {
            args.extend_from_slice(&["--sensor", "forearm"]);
        }
        let o = tremorplan(&args);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let run = |band: Option<&str>, out: &str| infer_at_posture_4(&file, sensor, band, &dir.join(out));
        let what = if sensor { "watch" } else { "joint angles" };
        // The default band: its lower edge below the peak, said on stderr, in fit.md and fit.json.
        let (e, auto, md) = run(None, &format!("{what}-default"));
        let cut = &auto["band_cut"];
        assert_eq!(cut["first_hz"], serde_json::json!([4.0, 12.0]), "{what}: {cut}");
        let low = cut["fitted_hz"][0].as_f64().unwrap();
        assert!((2.0..=2.5).contains(&low), "{what}: {cut}");
        assert!(e.contains("so part of its power lies below 4 Hz"), "{e}");
        assert!(md.contains("**The default band was changed:**"), "{md}");
        assert!(
            md.contains(&format!("Fitted over {low}–")),
            "fit.md names the band fitted"
        );
        if sensor {
            assert_eq!(
                auto["sensor"]["band_cut"], *cut,
                "the sensor's record and the run's agree"
            );
        }
        // ... and the planted amplitudes lie within their intervals.
        for ((name, truth), (fitted, lo, hi)) in planted.iter().zip(amplitudes(&auto)) {
            println!("{what}, default band from {low} Hz: {name} {fitted:.3} ({lo:.3}-{hi:.3}) MVC, planted {truth}");
            assert!(lo <= *truth && *truth <= hi, "{what}: {name} {lo}-{hi} misses {truth}");
        }
        // A band given from 4 Hz: fitted as given, with the warning; its intervals miss the planted drive.
        let (e, given, _) = run(Some("4:12"), &format!("{what}-given"));
        assert!(given["band_cut"].is_null());
        assert!(
            e.contains("WARNING") && e.contains("largest at the band's lower edge (4 Hz)"),
            "{e}"
        );
        let warned = given["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().is_some_and(|w| w.contains("--band 2:12")));
        assert!(warned, "{}", given["warnings"]);
        for ((name, truth), (fitted, lo, hi)) in planted.iter().zip(amplitudes(&given)) {
            println!("{what}, --band 4:12: {name} {fitted:.3} ({lo:.3}-{hi:.3}) MVC, planted {truth}");
            assert!(
                hi < *truth,
                "{what}: from 4 Hz {name}'s interval {lo}-{hi} reaches {truth}"
            );
        }
    }
}

/// A clean, small tremor (PT 0.01 MVC, 40 s at 30 dB, regular time stamps) whose mounting's basin is a few
/// degrees wide: the quick search stopped in a wrong one (ψ 6°, reduced χ² 370, TMIN the largest contributor,
/// exit 0); the second search with full fits finds it (`sensor_fit::DENSE_SEARCH_REDUCED_CHI2`).
#[test]
fn a_mounting_basin_narrower_than_the_quick_search_sees_is_found_by_the_second_search() {
    let dir = common::scratch_dir("sensor-cli-narrow-basin");
    let csv = dir.join("watch.csv");
    common::simulate_watch(&csv, "PT=0.01", &[]);
    let (_, fit, _) = infer_at_posture_4(&csv, true, None, &dir.join("out"));
    let mounting = &fit["sensor"]["mounting"];
    let chi2 = fit["inference"]["reduced_chi2"].as_f64().unwrap();
    let pt = fit["inference"]["muscles"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["muscle"] == "PT")
        .unwrap();
    let (lo, hi) = (pt["min_mvc"].as_f64().unwrap(), pt["max_mvc"].as_f64().unwrap());
    println!(
        "second search {}: psi {:.1}°, reduced χ² {chi2:.2}, PT {:.4} ({lo:.4}–{hi:.4}) MVC against 0.01 planted",
        mounting["dense_search"],
        mounting["psi_deg"].as_f64().unwrap(),
        pt["amplitude_mvc"].as_f64().unwrap()
    );
    assert_eq!(mounting["dense_search"], true);
    assert!(chi2 < 2.0, "{chi2}");
    assert!(lo <= 0.01 && 0.01 <= hi, "PT {lo}–{hi}");
    // the mounting simulated, -y,+x,+z (the sensor's axes in the forearm's link frame, as columns)
    let truth = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
    for (i, row) in truth.iter().enumerate() {
        for (j, t) in row.iter().enumerate() {
            let m = mounting["mounting"][i][j].as_f64().unwrap();
            assert!((m - t).abs() < 0.02, "mounting[{i}][{j}] {m} against {t}");
        }
    }
}
