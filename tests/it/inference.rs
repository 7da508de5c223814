//! The inference from recorded tremor to the muscle drive: the conjugation convention, antagonists with
//! opposite moment arms, the units of drive.csv (fed back, it reproduces the recording's band power), an
//! OpenSim motion file through `tremorplan infer`, the inferred drive in `rank` and specs, determinism, and
//! every bad input a clear error.

use crate::common;

use std::path::Path;

use tremorplan::Model;
use tremorplan::dof::{N_MUSCLES, muscle_index};
use tremorplan::inference::simulate::{SimulationSettings, SyntheticPatient, simulate};
use tremorplan::inference::{InferenceSettings, Observation, infer, read_inferred_drive};
use tremorplan::recording::spectrum::{TremorOutcome, analyze};
use tremorplan::recording::{AngleUnit, read};

fn run(args: &[&str]) -> (u8, String, String) {
    let (mut out, mut err) = (Vec::new(), Vec::new());
    let code = tremorplan::cli::main_with(args.iter().copied(), &mut out, &mut err, false);
    (code, String::from_utf8(out).unwrap(), String::from_utf8(err).unwrap())
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// A synthetic patient's observation at tabulated posture `p` (index), moment arms from the surface.
fn observation(model: &Model, patient: &SyntheticPatient, p: usize, index: u64) -> Observation {
    let posture = model.posture_at("test", model.postures[p].angles_rad).unwrap();
    let rec = simulate(model, &posture, patient, &SimulationSettings::study(), index).unwrap();
    let TremorOutcome::Tremor(spectrum) = analyze(&rec, &InferenceSettings::default().spectral).unwrap() else {
        panic!("no tremor")
    };
    Observation::from_spectrum(&spectrum, posture).unwrap()
}

/// The conjugation convention of the measured cross-spectrum must be the model's (`S_ik = E[X_i conj X_k]`
/// against `S = Σ p g gᴴ`): the same recording with every cross-spectrum conjugated fits far worse. Three
/// muscles that move several DOF with different phases; the right convention has a reduced χ² near 1, the
/// wrong one a reduced χ² above it by more than ten standard deviations of a reduced χ² of its ν degrees of
/// freedom (√(2/ν)), and its intervals miss more of the planted amplitudes. (With the fit's joint steps the
/// wrong convention's best fit is about twice the right one's reduced χ², no longer three times: the
/// alternating rounds alone had stopped short of its optimum.)
#[test]
fn the_wrong_conjugation_degrades_the_fit() {
    let model = common::default_model();
    let active = vec![
        (muscle_index("BIClong", None).unwrap(), 0.08),
        (muscle_index("ECRL", None).unwrap(), 0.06),
        (muscle_index("PT", None).unwrap(), 0.1),
    ];
    let patient = SyntheticPatient::new(active.clone(), 6.0, 0.3, 25.0, 11);
    let right = observation(&model, &patient, 3, 0);
    let wrong = right.clone().with_conjugated_spectra();
    let settings = InferenceSettings::default();
    let a = infer(&model, &[right], &settings).unwrap();
    let b = infer(&model, &[wrong], &settings).unwrap();
    let covered = |f: &tremorplan::inference::Inference| {
        active
            .iter()
            .filter(|(j, t)| f.muscles[*j].min_mvc <= *t && *t <= f.muscles[*j].max_mvc)
            .count()
    };
    println!(
        "reduced chi2: model convention {:.3} ({} of 3 planted covered), conjugated {:.3} ({} covered)",
        a.reduced_chi2,
        covered(&a),
        b.reduced_chi2,
        covered(&b)
    );
    assert!(a.reduced_chi2 < 1.5, "{}", a.reduced_chi2);
    let sd = (2.0 / b.degrees_of_freedom as f64).sqrt();
    assert!(
        b.reduced_chi2 > a.reduced_chi2 + 10.0 * sd,
        "{} vs {} (sd {sd})",
        b.reduced_chi2,
        a.reduced_chi2
    );
    assert!(covered(&b) < covered(&a));
}

/// A muscle and an antagonist whose moment-arm columns are opposite (here made exactly so: muscle B's column
/// set to −C_A/C_B times A's, so that their transfer columns are negatives) give identical spectra. The fit
/// must group them, say which pair, bound their combined drive around the truth and, since the pair drives
/// the tremor, say in fit.md that the recordings cannot tell which of the two it is.
#[test]
fn opposite_moment_arms_give_identical_spectra_and_fit_md_says_so() {
    let model = common::default_model();
    let (a, b) = (muscle_index("FCU", None).unwrap(), muscle_index("ECU", None).unwrap());
    let mut posture = model.posture_at("test", model.postures[3].angles_rad).unwrap();
    let ratio = model.muscles[a].peak_force_n / model.muscles[b].peak_force_n;
    let col = posture.moment_arms.column(a).into_owned();
    posture.moment_arms.set_column(b, &(-ratio * col));
    let patient = SyntheticPatient::new(vec![(a, 0.1)], 6.0, 0.3, 25.0, 5);
    let rec = simulate(&model, &posture, &patient, &SimulationSettings::study(), 0).unwrap();
    let settings = InferenceSettings::default();
    let TremorOutcome::Tremor(spectrum) = analyze(&rec, &settings.spectral).unwrap() else {
        panic!()
    };
    let fit = infer(
        &model,
        &[Observation::from_spectrum(&spectrum, posture).unwrap()],
        &settings,
    )
    .unwrap();
    let pair = fit
        .antagonists
        .iter()
        // Model order: ECU comes before FCU.
        .find(|p| p.a == "ECU" && p.b == "FCU")
        .expect("ECU/FCU pair reported");
    println!("pair {pair:?}");
    assert!(pair.correlation < -0.999 && pair.matters);
    let group = &fit.groups[fit.muscles[a].group.expect("FCU in a group")];
    assert!(group.muscles.contains(&"ECU".to_string()));
    println!(
        "group {:?}: {:.4}–{:.4} MVC",
        group.muscles, group.combined_min_mvc, group.combined_max_mvc
    );
    assert!(group.combined_min_mvc <= 0.1 && 0.1 <= group.combined_max_mvc);
    // Neither alone is required: each could carry all of it.
    assert_eq!(fit.muscles[a].min_mvc, 0.0);
    assert_eq!(fit.muscles[b].min_mvc, 0.0);
    assert!(fit.muscles[b].max_mvc >= 0.09, "{:?}", fit.muscles[b]);
    let context = tremorplan::report::inference::InferenceContext {
        command: "test",
        recordings: vec![("synthetic".into(), String::new())],
        settings: &settings,
        warnings: Vec::new(),
        sensor: None,
        band_cut: None,
    };
    let md = tremorplan::report::inference::fit_markdown(&model, &fit, &context);
    assert!(
        md.contains("**ECU and FCU have opposite moment arms as the measured DOF see them**"),
        "{md}"
    );
    assert!(md.contains("cannot be separated by these recordings; together"), "{md}");
    // In the real model no antagonist pair of this patient drives the tremor in all seven DOF.
    let real = observation(&model, &patient, 3, 0);
    let fit = infer(&model, &[real], &settings).unwrap();
    assert!(fit.antagonists.iter().all(|p| !p.matters), "{:?}", fit.antagonists);
}

/// Simulates a patient with `tremorplan simulate` into `file`.
fn simulate_cli(file: &Path, muscles: &str, extra: &[&str]) {
    let f = s(file);
    let mut args = vec![
        "tremorplan",
        "simulate",
        "--muscles",
        muscles,
        "--posture",
        "4",
        "--seed",
        "3",
        "-o",
        &f,
    ];
    args.extend_from_slice(extra);
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
}

/// drive.csv is in the units of the tool's drives (peak amplitudes, independent phases): fed back through the
/// planning formula E|q_i|²/2 = Σ_j |G_ij|² a_j² / 2 at the tremor's peak and the operating posture, it gives
/// the band power of each DOF that the recording measured (independently, by its own Welch spectrum), to
/// within 15 % for every DOF carrying at least a tenth of the largest power.
#[test]
fn drive_csv_fed_back_reproduces_the_recorded_band_power() {
    let dir = common::scratch_dir("infer_units");
    let rec = dir.join("patient.csv");
    simulate_cli(&rec, "FCR=0.08,ECRL=0.05,BIClong=0.06", &["--snr-db", "30"]);
    let out = dir.join("out");
    let (code, _, err) = run(&["tremorplan", "infer", &s(&rec), "--out", &s(&out)]);
    assert_eq!(code, 0, "{err}");
    let drive = read_inferred_drive(&out.join("drive.csv")).unwrap();
    assert_eq!(drive.recordings, vec![s(&rec)]);
    let model = common::default_model();
    let recording = read::read_recording(&rec, AngleUnit::Degree).unwrap();
    let posture = tremorplan::inference::posture::operating_posture(
        &model,
        &recording,
        &tremorplan::inference::posture::PostureChoice::MeanAngles,
    )
    .unwrap();
    let settings = InferenceSettings::default();
    let TremorOutcome::Tremor(spectrum) = analyze(&recording, &settings.spectral).unwrap() else {
        panic!()
    };
    let peak = Observation::from_spectrum(&spectrum, posture.clone()).unwrap().peak_hz;
    let response = tremorplan::PostureResponse::compute(&model, &posture, peak).unwrap();
    let largest = spectrum.channels.iter().map(|c| c.band_power_rad2).fold(0.0, f64::max);
    for (i, c) in spectrum.channels.iter().enumerate() {
        let predicted: f64 = (0..N_MUSCLES)
            .map(|j| response.rotation[(i, j)].norm_sqr() * drive.amplitude[j].powi(2) / 2.0)
            .sum();
        let ratio = predicted / c.band_power_rad2;
        println!(
            "{}: measured {:.4e} rad², fed back {:.4e} rad² (ratio {ratio:.3})",
            c.quantity, c.band_power_rad2, predicted
        );
        if c.band_power_rad2 >= 0.1 * largest {
            assert!((ratio - 1.0).abs() < 0.15, "{}: ratio {ratio}", c.quantity);
        }
    }
    // rank takes it (independent phases) and says it is inferred.
    let (code, out_text, err) = run(&[
        "tremorplan",
        "rank",
        "--drive",
        &s(&out.join("drive.csv")),
        "--posture",
        "4",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out_text.starts_with("rank,muscle"), "{out_text}");
}

/// An OpenSim motion file in OpenSim's exact layout (the header and column labels of an inverse-kinematics
/// result, inDegrees=yes, tab-separated, MoBL-ARMS coordinate names, thorax and shoulder1_r2 columns) goes
/// through `tremorplan infer`: the operating posture is its mean angles, and the planted muscle's interval
/// holds its amplitude.
#[test]
fn an_opensim_motion_file_through_infer() {
    let dir = common::scratch_dir("infer_mot");
    let mot = dir.join("patient.mot");
    simulate_cli(&mot, "ECRL=0.07", &[]);
    let text = std::fs::read_to_string(&mot).unwrap();
    let reference =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ik_mobl_arms.mot")).unwrap();
    let labels = |t: &str| t.lines().skip_while(|l| *l != "endheader").nth(1).unwrap().to_string();
    assert_eq!(
        labels(&text),
        labels(&reference),
        "column labels as OpenSim writes them"
    );
    for key in ["Coordinates", "version=1", "inDegrees=yes", "endheader"] {
        assert!(text.lines().any(|l| l == key), "{key}");
    }
    assert!(text.lines().any(|l| l.starts_with("nRows=6000")) && text.contains("SYNTHETIC patient recording"));
    let out = dir.join("out");
    let (code, _, err) = run(&["tremorplan", "infer", &s(&mot), "--out", &s(&out)]);
    assert_eq!(code, 0, "{err}");
    let drive = read_inferred_drive(&out.join("drive.csv")).unwrap();
    let j = muscle_index("ECRL", None).unwrap();
    println!(
        "ECRL: {:.4} [{:.4}, {:.4}] (true 0.07)",
        drive.amplitude[j], drive.amplitude_min[j], drive.amplitude_max[j]
    );
    assert!(drive.amplitude_min[j] <= 0.07 && 0.07 <= drive.amplitude_max[j]);
    let md = std::fs::read_to_string(out.join("fit.md")).unwrap();
    assert!(md.contains("Operating posture: mean of"), "{md}");
    // Where it reports coherence, it says that sample coherence is biased upward at low coherence.
    assert!(
        md.contains("Band coherence, measured against fitted") && md.contains("biased upward"),
        "{md}"
    );
    for f in ["fit.json", "spectra.csv", "spectra.svg"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let svg = std::fs::read_to_string(out.join("spectra.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("measured") && svg.contains("fitted"));
}

/// Same input, same bytes: every file of two runs is identical.
#[test]
fn infer_is_deterministic() {
    let dir = common::scratch_dir("infer_determinism");
    let rec = dir.join("patient.csv");
    simulate_cli(&rec, "FCU=0.05,PT=0.08", &[]);
    let again = dir.join("again.csv");
    simulate_cli(&again, "FCU=0.05,PT=0.08", &[]);
    assert_eq!(
        std::fs::read(&rec).unwrap(),
        std::fs::read(&again).unwrap(),
        "simulate is deterministic"
    );
    let (a, b) = (dir.join("a"), dir.join("b"));
    for out in [&a, &b] {
        let (code, _, err) = run(&["tremorplan", "infer", &s(&rec), "--out", &s(out)]);
        assert_eq!(code, 0, "{err}");
    }
    for f in ["drive.csv", "fit.json", "fit.md", "spectra.csv", "spectra.svg"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
}

/// A botulinum spec on an inferred drive plans, and report.md says the drive was inferred and from what.
#[test]
fn a_spec_with_an_inferred_drive_plans_and_says_so() {
    let dir = common::scratch_dir("infer_spec");
    let rec = dir.join("patient.csv");
    simulate_cli(&rec, "FCR=0.1,ECRB=0.05", &[]);
    let out = dir.join("inferred");
    let (code, _, err) = run(&["tremorplan", "infer", &s(&rec), "--out", &s(&out)]);
    assert_eq!(code, 0, "{err}");
    let spec = dir.join("botox.toml");
    std::fs::write(
        &spec,
        "[scenario]\npostures = [4]\nfrequencies = [6.0]\ndrive = \"inferred\"\ndrive_file = \"inferred/drive.csv\"\n\n\
         [objective]\nweights = { WFE = 1.0, WRUD = 1.0 }\n\n[[device]]\nname = \"toxin\"\nkind = \"botulinum\"\n\
         muscles = [\"FCR\", \"FCU\", \"ECRB\", \"ECRL\"]\nsession_cap_u = 150\n",
    )
    .unwrap();
    let plan = dir.join("plan");
    let (code, _, err) = run(&["tremorplan", "design", &s(&spec), "--out", &s(&plan)]);
    assert_eq!(code, 0, "{err}");
    let md = std::fs::read_to_string(plan.join("report.md")).unwrap();
    assert!(
        md.contains("Drive: inferred (inferred by `tremorplan infer` from the recorded tremor of"),
        "{md}"
    );
    assert!(md.contains(&s(&rec)), "{md}");
    // A spec naming the drive but no file, and a measured drive file given as inferred, are errors.
    std::fs::write(&spec, "[scenario]\ndrive = \"inferred\"\n").unwrap();
    let (code, _, err) = run(&["tremorplan", "design", &s(&spec)]);
    assert_eq!(code, 2);
    assert!(err.contains("drive = \"inferred\" needs drive_file"), "{err}");
    let emg = format!("{}/interventions/drives/synthetic-emg.csv", env!("CARGO_MANIFEST_DIR"));
    std::fs::write(
        &spec,
        format!("[scenario]\ndrive = \"inferred\"\ndrive_file = \"{emg}\"\n"),
    )
    .unwrap();
    let (code, _, err) = run(&["tremorplan", "design", &s(&spec)]);
    assert_eq!(code, 2);
    assert!(
        err.contains("muscle,amplitude_mvc,amplitude_min_mvc,amplitude_max_mvc"),
        "{err}"
    );
}

/// A CSV of DH angles in degrees: `time_s` then `columns`, sampled at `fs` for `secs`, each a 6 Hz sine of
/// 1° about 20°.
fn sine_csv(columns: &[&str], fs: f64, secs: f64) -> String {
    let mut t = format!("time_s,{}\n", columns.join(","));
    for n in 0..(fs * secs) as usize {
        let time = n as f64 / fs;
        t.push_str(&format!("{time}"));
        for (k, _) in columns.iter().enumerate() {
            t.push_str(&format!(
                ",{}",
                20.0 + (2.0 * std::f64::consts::PI * 6.0 * time + k as f64).sin()
            ));
        }
        t.push('\n');
    }
    t
}

/// Runs infer on `text` written to `name`; returns (exit code, standard error) and checks no folder appeared.
fn infer_text(name: &str, text: &str, extra: &[&str]) -> (u8, String) {
    let dir = common::scratch_dir(&format!("infer_bad_{}", name.replace('.', "_")));
    let file = dir.join(name);
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    let (f, o) = (s(&file), s(&out));
    let mut args = vec!["tremorplan", "infer", &f, "--out", &o];
    args.extend_from_slice(extra);
    let (code, _, err) = run(&args);
    println!("{name}: exit {code}: {}", err.trim());
    assert!(!out.exists(), "{name}: nothing is written");
    (code, err)
}

#[test]
fn bad_recordings_are_clear_errors() {
    let all = ["SFE", "SAA", "SIER", "EFE", "FPS", "WFE", "WRUD"];
    let good = sine_csv(&all, 100.0, 30.0);
    // Irregular time: one sample dropped.
    let mut lines: Vec<&str> = good.lines().collect();
    lines.remove(500);
    let (code, err) = infer_text("irregular.csv", &(lines.join("\n") + "\n"), &[]);
    assert_eq!(code, 2);
    assert!(
        err.contains("irregular.csv:501:") && err.contains("irregular sampling"),
        "{err}"
    );
    // Non-increasing time.
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines.swap(300, 301);
    let (code, err) = infer_text("backwards.csv", &(lines.join("\n") + "\n"), &[]);
    assert_eq!(code, 2);
    assert!(err.contains("backwards.csv:") && err.contains("increas"), "{err}");
    // A NaN sample.
    let nan = {
        let mut l: Vec<String> = good.lines().map(String::from).collect();
        let mut cells: Vec<String> = l[200].split(',').map(String::from).collect();
        cells[3] = "NaN".into();
        l[200] = cells.join(",");
        l.join("\n") + "\n"
    };
    let (code, err) = infer_text("nan.csv", &nan, &[]);
    assert_eq!(code, 2);
    assert!(err.contains("nan.csv:201:"), "{err}");
    // Too few tremor cycles: 2 s.
    let (code, err) = infer_text("short.csv", &sine_csv(&all, 100.0, 2.0), &[]);
    assert_eq!(code, 2);
    assert!(err.contains("short.csv") && err.contains("period"), "{err}");
    // Sampling too low for the band: 20 Hz has its Nyquist frequency at 10 Hz, below the band's 12 Hz.
    let (code, err) = infer_text("slow.csv", &sine_csv(&all, 20.0, 60.0), &[]);
    assert_eq!(code, 2);
    assert!(err.contains("slow.csv") && err.contains("Nyquist"), "{err}");
    // No DOF columns.
    let (code, err) = infer_text(
        "nodof.csv",
        &sine_csv(&[], 100.0, 30.0)
            .replace("time_s,\n", "time_s\n")
            .replace(",\n", "\n"),
        &[],
    );
    assert_eq!(code, 2);
    assert!(err.contains("nodof.csv"), "{err}");
    // Unknown DOF names: the valid ones are listed.
    let (code, err) = infer_text("unknown.csv", &sine_csv(&["SFE", "WRIST"], 100.0, 30.0), &[]);
    assert_eq!(code, 2);
    assert!(
        err.contains("WRIST") && err.contains("SFE, SAA, SIER, EFE, FPS, WFE, WRUD"),
        "{err}"
    );
    // A DOF subset has no mean posture: --posture is asked for.
    let (code, err) = infer_text("wrist.csv", &sine_csv(&["FPS", "WFE", "WRUD"], 100.0, 30.0), &[]);
    assert_eq!(code, 2);
    assert!(
        err.contains("--posture") && err.contains("SFE, SAA, SIER, EFE"),
        "{err}"
    );
    // With it, the same file is inferred.
    let dir = common::scratch_dir("infer_wrist_posture");
    let file = dir.join("wrist.csv");
    std::fs::write(&file, sine_csv(&["FPS", "WFE", "WRUD"], 100.0, 30.0)).unwrap();
    let (code, _, err) = run(&[
        "tremorplan",
        "infer",
        &s(&file),
        "--posture",
        "4",
        "--out",
        &s(&dir.join("out")),
    ]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn no_tremor_says_so_and_plans_nothing() {
    // Every angle constant: exit 1, the message says there is no tremor, nothing is written.
    let flat: String = std::iter::once("time_s,SFE,SAA,SIER,EFE,FPS,WFE,WRUD\n".to_string())
        .chain((0..3000).map(|n| format!("{},10,10,10,90,90,5,0\n", n as f64 / 100.0)))
        .collect();
    let (code, err) = infer_text("flat.csv", &flat, &[]);
    assert_eq!(code, 1);
    assert!(
        err.contains("no tremor") && err.contains("nothing to plan") && err.contains("nothing written"),
        "{err}"
    );
}

#[test]
fn bad_options_are_clear_errors() {
    let all = ["SFE", "SAA", "SIER", "EFE", "FPS", "WFE", "WRUD"];
    let good = sine_csv(&all, 100.0, 30.0);
    for (extra, needle) in [
        (&["--band", "8"][..], "--band"),
        (&["--band", "9:5"][..], "--band"),
        (&["--posture", "99"][..], "posture"),
        (&["--posture", "1,2"][..], "one posture for every recording"),
        (&["--prior", "lasso"][..], "none, ridge, sparse"),
        (&["--confidence", "1.5"][..], "confidence"),
    ] {
        let (code, err) = infer_text("opts.csv", &good, extra);
        assert_eq!(code, 2, "{extra:?}");
        assert!(err.contains(needle), "{extra:?}: {err}");
    }
    // A summary needs --posture.
    let (code, err) = infer_text("summary.csv", "dof,rms_deg,peak_hz\nWFE,1.5,6\nFPS,0.5,6\n", &[]);
    assert_eq!(code, 2);
    assert!(err.contains("--posture") && err.contains("summary"), "{err}");
}

/// A summary (powers only) infers with --posture, and a wrist-only recording with it; several recordings fit
/// jointly with one drive.
#[test]
fn summaries_and_joint_fits() {
    let dir = common::scratch_dir("infer_joint");
    let summary = dir.join("summary.csv");
    std::fs::write(&summary, "dof,rms_deg,peak_hz\nFPS,0.8,6\nWFE,1.5,6\nWRUD,0.6,6\n").unwrap();
    let (code, _, err) = run(&[
        "tremorplan",
        "infer",
        &s(&summary),
        "--posture",
        "4",
        "--out",
        &s(&dir.join("s")),
    ]);
    assert_eq!(code, 0, "{err}");
    let md = std::fs::read_to_string(dir.join("s/fit.md")).unwrap();
    assert!(md.contains("band powers only"), "{md}");
    let (a, b) = (dir.join("a.csv"), dir.join("b.csv"));
    simulate_cli(&a, "FCR=0.08", &[]);
    let (code, _, err) = run(&[
        "tremorplan",
        "simulate",
        "--muscles",
        "FCR=0.08",
        "--posture",
        "5",
        "--seed",
        "4",
        "-o",
        &s(&b),
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = run(&["tremorplan", "infer", &s(&a), &s(&b), "--out", &s(&dir.join("j"))]);
    assert_eq!(code, 0, "{err}");
    let drive = read_inferred_drive(&dir.join("j/drive.csv")).unwrap();
    assert_eq!(drive.recordings.len(), 2);
    let j = muscle_index("FCR", None).unwrap();
    assert!(drive.amplitude_min[j] <= 0.08 && 0.08 <= drive.amplitude_max[j]);
    assert!(
        std::fs::read_to_string(dir.join("j/fit.md"))
            .unwrap()
            .contains("## Recording 2")
    );
    assert!(dir.join("j/spectra-2.svg").is_file());
}

/// The worked example is what its documented commands give: `tremorplan simulate` writes the committed
/// recording byte for byte, `tremorplan infer` on it writes the committed drive file, and the spec on it plans
/// botulinum for the planted muscles.
#[test]
fn the_worked_example_is_reproducible() {
    let root = env!("CARGO_MANIFEST_DIR");
    let dir = common::scratch_dir("infer_worked_example");
    let rec = dir.join("synthetic-patient.csv");
    let (code, _, err) = run(&[
        "tremorplan",
        "simulate",
        "--muscles",
        "FCR=0.08,ECRL=0.05,PT=0.1",
        "--posture",
        "4",
        "--peak-hz",
        "5.8",
        "--snr-db",
        "20",
        "--seed",
        "7",
        "-o",
        &s(&rec),
    ]);
    assert_eq!(code, 0, "{err}");
    let committed = format!("{root}/interventions/recordings/synthetic-patient.csv");
    assert_eq!(
        std::fs::read(&rec).unwrap(),
        std::fs::read(&committed).unwrap(),
        "the committed recording"
    );
    // cargo runs tests from the repository root, as the README's commands are: drive.csv names the recording
    // the same way.
    let out = dir.join("infer-out");
    let (code, _, err) = run(&[
        "tremorplan",
        "infer",
        "interventions/recordings/synthetic-patient.csv",
        "--out",
        &s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read(out.join("drive.csv")).unwrap(),
        std::fs::read(format!("{root}/interventions/drives/inferred-synthetic-patient.csv")).unwrap(),
        "interventions/drives/inferred-synthetic-patient.csv is what infer writes"
    );
    let plan = dir.join("plan");
    let spec = format!("{root}/interventions/inferred-drive-botulinum.toml");
    let (code, _, err) = run(&["tremorplan", "design", &spec, "--out", &s(&plan)]);
    assert_eq!(code, 0, "{err}");
    let json = std::fs::read_to_string(plan.join("plan.json")).unwrap();
    for m in ["FCR", "ECRL", "PT"] {
        assert!(json.contains(&format!("\"muscle\": \"{m}\"")), "{m} planned: {json}");
    }
}

#[test]
fn chi2_quantiles_match_tables() {
    // χ²₁ quantiles: 3.841 (95 %), 6.635 (99 %), 10.83 (99.9 %).
    for (c, q) in [(0.95, 3.841), (0.99, 6.635), (0.999, 10.828)] {
        let s = InferenceSettings {
            confidence: c,
            ..Default::default()
        };
        assert!((s.chi2_quantile() - q).abs() < 2e-3, "{c}: {}", s.chi2_quantile());
    }
}
