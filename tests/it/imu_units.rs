//! A wearable sensor's declared units against its numbers (`tremorplan::recording::imu_units`, and the fit's
//! check in `inference::sensor_run::gyroscope_unit_by_fit`): the real PPP watch passes in its own units and is
//! refused with each unit confused; synthetic sensors show each rule and its limit; from the command line
//! (`tremor`, `infer --sensor`) a confused unit exits 2 with the fix, and `--trust-units` reads it as declared.
//! The tests that read the PPP recording need `../shared` and are ignored when it is absent.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use tremorplan::recording::imu::{AccUnit, GyroUnit, ImuChunk, ImuInfo, ImuSource, STANDARD_GRAVITY};
use tremorplan::recording::imu_units::{GYRO_RATIO_LIMIT, Implausible, UnitEvidence};
use tremorplan::recording::tsdf::TsdfReader;

use crate::common::{scratch_dir, simulate_watch, stderr, tremorplan};
use crate::tremor::ppp;

/// Every chunk of a TSDF recording, and its info.
fn read_all(meta: &Path) -> (ImuInfo, Vec<ImuChunk>) {
    let mut r = TsdfReader::open(meta).unwrap();
    let info = r.info().clone();
    let mut chunks = Vec::new();
    while let Some(c) = r.next_chunk(10_000).unwrap() {
        chunks.push(c);
    }
    (info, chunks)
}

/// The verdict on `chunks` read with the gyroscope declared `gyro` and its SI values times `gyro_factor`,
/// the accelerometer declared `acc` and times `acc_factor`: what a reader gives when a unit is confused.
fn verdict(
    info: &ImuInfo,
    chunks: &[ImuChunk],
    gyro: GyroUnit,
    gyro_factor: f64,
    acc: AccUnit,
    acc_factor: f64,
) -> (Option<Implausible>, (f64, f64, u64)) {
    let declared = ImuInfo {
        gyro_unit: gyro,
        acc_unit: Some(acc),
        ..info.clone()
    };
    let mut evidence = UnitEvidence::new(&declared);
    for c in chunks {
        let mut c = c.clone();
        c.gyro.iter_mut().flatten().for_each(|v| *v *= gyro_factor);
        if let Some(a) = c.acc.as_mut() {
            a.iter_mut().flatten().for_each(|v| *v *= acc_factor);
        }
        evidence.observe(&c);
    }
    let turns = evidence.turns();
    (evidence.verdict(), turns)
}

#[test]
#[cfg_attr(
    shared_absent,
    ignore = "needs ../shared (the authors' reference set), which is absent"
)]
fn the_ppp_watch_passes_in_its_units_and_is_refused_with_each_unit_confused() {
    const DEG: f64 = PI / 180.0;
    for which in ["raw", "prepared"] {
        let (info, chunks) = read_all(&ppp(which));
        assert_eq!((info.gyro_unit, info.has_accelerometer), (GyroUnit::DegPerS, true));
        let (right, (acc_turn, gyro_turn, pairs)) = verdict(&info, &chunks, GyroUnit::DegPerS, 1.0, AccUnit::G, 1.0);
        let ratio = gyro_turn / acc_turn;
        println!(
            "PPP {which}: {pairs} block pairs, gravity turned {acc_turn:.2}° RMS, the gyroscope {gyro_turn:.2}° RMS \
             (ratio {ratio:.3}; refused beyond {GYRO_RATIO_LIMIT:.2} either way)"
        );
        assert_eq!(right, None, "the PPP watch in its own units");
        assert!(
            pairs > 300 && acc_turn > 5.0,
            "the recording turns enough to be evidence"
        );
        assert!(
            (0.5..2.0).contains(&ratio),
            "gyroscope and accelerometer agree within 2: {ratio}"
        );

        // deg/s declared rad/s: beyond any gyroscope's range (its 791 deg/s read as 45,000)
        let (v, _) = verdict(&info, &chunks, GyroUnit::RadPerS, 1.0 / DEG, AccUnit::G, 1.0);
        assert!(
            matches!(
                v,
                Some(Implausible::GyroscopeRange {
                    declared: GyroUnit::RadPerS,
                    ..
                })
            ),
            "{v:?}"
        );
        // rad/s declared deg/s: the gyroscope turns the sensor 57 times less than gravity shows
        let (v, (a, g, _)) = verdict(&info, &chunks, GyroUnit::DegPerS, DEG, AccUnit::G, 1.0);
        println!("  rad/s declared deg/s: gravity {a:.2}°, gyroscope {g:.3}°: {v:?}");
        assert!(
            matches!(
                v,
                Some(Implausible::GyroscopeScale {
                    declared: GyroUnit::DegPerS,
                    ..
                })
            ),
            "{v:?}"
        );
        assert!(v.unwrap().message().contains("the numbers are rad/s"));
        // g declared m/s², and m/s² declared g
        for (declared, factor) in [
            (AccUnit::MPerS2, 1.0 / STANDARD_GRAVITY),
            (AccUnit::G, STANDARD_GRAVITY),
        ] {
            let (v, _) = verdict(&info, &chunks, GyroUnit::DegPerS, 1.0, declared, factor);
            let Some(Implausible::AccelerationScale { mean_norm, .. }) = &v else {
                panic!("{declared:?}: {v:?}")
            };
            println!("  acceleration declared {declared:?}: mean |a| {mean_norm:.3}");
            let expected = if declared == AccUnit::G {
                "are in m/s²"
            } else {
                "are in g"
            };
            assert!(v.as_ref().unwrap().message().contains(expected), "{v:?}");
        }
    }
}

/// `seconds` of a sensor at 100 Hz turning about its x axis at `turn_rad_s` (gravity starting along y) with a
/// 6 Hz tremor of `tremor_rad_s` about x: angular velocity (rad/s) and specific force (m/s²), exactly.
fn turning_sensor(seconds: f64, turn_rad_s: f64, tremor_rad_s: f64) -> ImuChunk {
    let n = (seconds * 100.0) as usize;
    let w = 2.0 * PI * 6.0;
    let mut chunk = ImuChunk {
        acc: Some(Vec::with_capacity(n)),
        ..ImuChunk::default()
    };
    for k in 0..n {
        let t = k as f64 / 100.0;
        let angle = turn_rad_s * t + tremor_rad_s / w * (w * t).sin();
        let rate = turn_rad_s + tremor_rad_s * (w * t).cos();
        chunk.time_s.push(t);
        chunk.gyro.push([rate, 0.0, 0.0]);
        // gravity fixed in the world seen from axes turned by `angle` about x
        let g = STANDARD_GRAVITY;
        chunk
            .acc
            .as_mut()
            .unwrap()
            .push([0.0, g * angle.cos(), -g * angle.sin()]);
    }
    chunk
}

fn info(gyro: GyroUnit) -> ImuInfo {
    ImuInfo {
        source: "synthetic.csv".into(),
        rows: None,
        has_accelerometer: true,
        has_quality: false,
        gyro_unit: gyro,
        acc_unit: Some(AccUnit::MPerS2),
        ignored_channels: vec![],
        start_iso8601: None,
    }
}

#[test]
fn a_turning_sensor_shows_its_gyroscope_unit_and_one_that_hardly_turns_passes_either_way() {
    let check = |chunk: &ImuChunk, declared: GyroUnit, factor: f64| {
        let mut c = chunk.clone();
        c.gyro.iter_mut().flatten().for_each(|v| *v *= factor);
        let mut e = UnitEvidence::new(&info(declared));
        e.observe(&c);
        let turns = e.turns();
        (e.verdict(), turns)
    };
    // 20°/s for 60 s with a 0.5 rad/s tremor (read in the wrong unit at most 49 rad/s: under the range rule's
    // ceiling): the right unit passes, and the gyroscope's turn matches gravity's
    let turning = turning_sensor(60.0, 20f64.to_radians(), 0.5);
    let (v, (a, g, pairs)) = check(&turning, GyroUnit::RadPerS, 1.0);
    println!("turning 20°/s: {pairs} pairs, gravity {a:.3}°, gyroscope {g:.3}° RMS");
    assert_eq!(v, None);
    assert!(
        (g / a - 1.0).abs() < 0.02,
        "an exact turn is measured alike by both: {a} vs {g}"
    );
    // deg/s declared rad/s (20 deg/s read as 20 rad/s, below the range rule's 4000 deg/s): refused by the turn
    let (v, _) = check(&turning, GyroUnit::RadPerS, 180.0 / PI);
    assert!(matches!(v, Some(Implausible::GyroscopeScale { .. })), "{v:?}");
    assert!(v.unwrap().message().contains("the numbers are deg/s"));
    // rad/s declared deg/s
    let (v, _) = check(&turning, GyroUnit::DegPerS, PI / 180.0);
    assert!(matches!(v, Some(Implausible::GyroscopeScale { .. })), "{v:?}");
    // The limit: a tremor at one posture turns the sensor by nothing on average, so a confused unit passes
    // this rule (`infer` checks it by the fit: the command-line test below).
    let still = turning_sensor(60.0, 0.0, 0.5);
    let (v, (a, g, _)) = check(&still, GyroUnit::RadPerS, 180.0 / PI);
    println!("tremor only, deg/s declared rad/s: gravity {a:.4}°, gyroscope {g:.3}° RMS: {v:?}");
    assert!(a.max(g) < 5.0, "no evidence: {a} {g}");
    assert_eq!(v, None);
}

/// A copy of a simulated sensor CSV with the gyroscope's numbers times `factor` and `rad_s` renamed `deg_s`
/// when `relabel`, and the accelerometer's numbers times `acc_factor`.
fn confused(csv: &Path, out: &Path, factor: f64, relabel: bool, acc_factor: f64) -> PathBuf {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let header = if relabel {
        header
            .replace("gyro_x_rad_s", "gyro_x_deg_s")
            .replace("gyro_y_rad_s", "gyro_y_deg_s")
            .replace("gyro_z_rad_s", "gyro_z_deg_s")
    } else {
        header.to_string()
    };
    let mut body = header + "\n";
    for line in lines {
        let cells: Vec<String> = line
            .split(',')
            .enumerate()
            .map(|(i, c)| {
                let v: f64 = c.parse().unwrap();
                match i {
                    1..=3 => format!("{}", v * factor),
                    4..=6 => format!("{}", v * acc_factor),
                    _ => c.to_string(),
                }
            })
            .collect();
        body.push_str(&cells.join(","));
        body.push('\n');
    }
    std::fs::write(out, body).unwrap();
    out.to_path_buf()
}

/// `dir/watch-DRIVE.csv`: a synthetic watch with jittered time stamps.
fn jittered_watch(dir: &Path, drive: &str) -> PathBuf {
    let csv = dir.join(format!("watch-{drive}.csv"));
    simulate_watch(&csv, drive, &["--jitter", "watch"]);
    csv
}

/// The reduced χ² values in a refusal by the fit ("... of A with the gyroscope read as X and of B ...").
fn refit_chi2(message: &str) -> (f64, f64) {
    let number = |after: &str| -> f64 {
        let rest = &message[message.find(after).unwrap() + after.len()..];
        rest.split_whitespace().next().unwrap().parse().unwrap()
    };
    (number("reduced χ² of "), number(" and of "))
}

#[test]
fn infer_refuses_a_confused_gyroscope_unit_by_the_fit_and_trust_units_reads_it_as_declared() {
    let dir = scratch_dir("imu-units-infer");
    let out = dir.join("out");
    let infer = |file: &Path, extra: &[&str]| {
        let mut args = vec!["infer", file.to_str().unwrap(), "--sensor", "forearm", "--posture", "4"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--out", out.to_str().unwrap()]);
        tremorplan(&args)
    };
    // deg/s declared rad/s, a small tremor (PT 0.01 MVC: at most 54 deg/s, under the range rule's ceiling)
    let small = jittered_watch(&dir, "PT=0.01");
    let deg_as_rad = confused(&small, &dir.join("deg-as-rad.csv"), 180.0 / PI, false, 1.0);
    let o = infer(&deg_as_rad, &[]);
    let e = stderr(&o);
    println!("{e}");
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("they are deg/s") && e.contains("--gyro-units deg/s"), "{e}");
    let (declared, other) = refit_chi2(&e);
    assert!(
        declared > 20.0 && other < 0.1 * declared && other < 2.0,
        "{declared} {other}"
    );
    assert!(!out.exists(), "nothing written");
    // rad/s declared deg/s (PT 0.1 MVC, relabelled)
    let large = jittered_watch(&dir, "PT=0.1");
    let rad_as_deg = confused(&large, &dir.join("rad-as-deg.csv"), 1.0, true, 1.0);
    let o = infer(&rad_as_deg, &[]);
    let e = stderr(&o);
    println!("{e}");
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("they are rad/s"), "{e}");
    let (declared, other) = refit_chi2(&e);
    assert!(declared > 20.0 && other < 2.0, "{declared} {other}");
    // --trust-units: read as declared, what the tool did before the check (exit 0, a fit that fails badly)
    let o = infer(&rad_as_deg, &["--trust-units"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let fit: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("fit.json")).unwrap()).unwrap();
    let chi2 = fit["inference"]["reduced_chi2"].as_f64().unwrap();
    println!("--trust-units: reduced χ² {chi2}");
    assert!(chi2 > 20.0, "{chi2}");
    // g declared m/s²: refused by gravity's size, in `infer` and in `tremor`
    let g_as_ms2 = confused(&large, &dir.join("g-as-ms2.csv"), 1.0, false, 1.0 / 9.80665);
    let o = infer(&g_as_ms2, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("mean |a|") && e.contains("are in g"), "{e}");
    let tremor_out = dir.join("tremor");
    let o = tremorplan(&[
        "tremor",
        g_as_ms2.to_str().unwrap(),
        "--out",
        tremor_out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("are in g"));
    // the right units pass both
    let o = tremorplan(&["tremor", large.to_str().unwrap(), "--out", tremor_out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

#[test]
#[cfg_attr(
    shared_absent,
    ignore = "needs ../shared (the authors' reference set), which is absent"
)]
fn tremor_refuses_the_ppp_watch_with_its_units_confused_in_the_metadata() {
    let source = ppp("raw");
    let dir = scratch_dir("imu-units-ppp");
    let meta = std::fs::read_to_string(&source).unwrap();
    for file in ["imu_time.bin", "imu_values.bin", "imu_quality.bin"] {
        std::os::unix::fs::symlink(source.parent().unwrap().join(file), dir.join(file)).unwrap();
    }
    let out = dir.join("out");
    let run = |meta_text: &str, extra: &[&str]| {
        std::fs::write(dir.join("imu_meta.json"), meta_text).unwrap();
        let mut args = vec!["tremor", dir.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        tremorplan(&args)
    };
    assert!(meta.contains("\"deg/s\"") && meta.contains("\"m/s/s\""));
    for (wrong, expected) in [
        (meta.replace("\"deg/s\"", "\"rad/s\""), "the numbers are deg/s"),
        (meta.replace("\"m/s/s\"", "\"g\""), "are in m/s²"),
    ] {
        let o = run(&wrong, &[]);
        let e = stderr(&o);
        println!("{e}");
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert!(e.contains(expected) && e.contains("a TSDF file's `units`"), "{e}");
        assert_eq!(run(&wrong, &["--trust-units"]).status.code(), Some(0));
    }
    assert_eq!(run(&meta, &[]).status.code(), Some(0));
}
