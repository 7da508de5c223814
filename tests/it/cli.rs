//! The command line: output formats, atomic files, determinism and exit codes (0 ok, 1 failed check, 2 usage
//! or input error).

use crate::common;

use std::process::{Command, Output};

fn tremorplan(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tremorplan"))
        .args(args)
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .output()
        .expect("binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

#[test]
fn gains_csv_has_the_documented_columns_and_one_row_per_pair() {
    let o = tremorplan(&["gains", "--posture", "1,2", "--freq", "4:8:2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "posture,posture_name,frequency_hz,stage,muscle,output,gain,phase_deg"
    );
    assert_eq!(lines.count(), 2 * 3 * 350);
}

#[test]
fn gains_summary_and_every_stage() {
    let o = tremorplan(&["gains", "--summary", "--stage", "force,torque,rotation,hand"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.starts_with("frequency_hz,stage,muscle,output,mean_gain,sd_gain\n"));
    assert_eq!(text.lines().count(), 1 + 50 + 350 + 350 + 150);
    assert!(text.contains("6.0,force,DELT1,DELT1,"));
    assert!(text.contains("6.0,hand,APL,z,"));
}

#[test]
fn gains_json_carries_provenance_and_rows() {
    let o = tremorplan(&["gains", "--posture", "3", "--format", "json"]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["provenance"]["model"], "baker2025");
    assert_eq!(v["rows"].as_array().unwrap().len(), 350);
    assert_eq!(v["units"]["rotation"], "rad/MVC");
}

#[test]
fn output_file_is_written_whole_and_runs_are_byte_identical() {
    let dir = common::scratch_dir("cli_output");
    let a = dir.join("a.csv");
    let b = dir.join("b.csv");
    for path in [&a, &b] {
        let o = tremorplan(&["gains", "--freq", "4:8:0.5", "-o", path.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(o.stdout.is_empty());
    }
    let (ta, tb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(ta, tb, "two identical runs gave different bytes");
    assert_eq!(String::from_utf8(ta).unwrap().lines().count(), 1 + 7 * 9 * 350);
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left behind");
}

#[test]
fn input_errors_exit_with_code_2_and_a_clear_message() {
    let cases: [(&[&str], &str); 6] = [
        (
            &["gains", "--posture", "9"],
            "unknown posture `9`; valid postures: 1, 2, 3, 4, 5, 6, 7",
        ),
        (&["gains", "--model", "nosuch"], "nosuch"),
        (&["gains", "--freq", "8:4:1"], "0 < start <= stop"),
        (&["gains", "--freq", "six"], "--freq: expected a frequency"),
        (
            &["gains", "--stage", "velocity"],
            "unknown stage `velocity`; valid stages: force, torque, rotation, hand",
        ),
        (&["gains", "--bogus"], "--bogus"),
    ];
    for (args, needle) in cases {
        let o = tremorplan(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: stderr was {}", stderr(&o));
    }
}

#[test]
fn model_check_and_export_round_trip() {
    let o = tremorplan(&["model", "check"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).starts_with("model baker2025 (embedded:baker2025)\n"));
    assert!(stdout(&o).contains("\nvalid: every file parses"), "{}", stdout(&o));
    assert!(stdout(&o).contains("posture 7: "));
    let dir = common::scratch_dir("cli_export");
    let out = dir.join("exported");
    let o = tremorplan(&["model", "export", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        out.join("postures/P7/damping.csv").is_file(),
        "posture 7 override written explicitly"
    );
    let a = tremorplan(&["gains", "--posture", "all"]);
    let b = tremorplan(&["gains", "--model", out.to_str().unwrap()]);
    assert_eq!(a.stdout, b.stdout, "exported model gives other gains");
}

#[test]
fn chain_rule_variant_is_selectable_by_name() {
    let o = tremorplan(&["model", "check", "--model", "baker2025-chain-rule"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let a = tremorplan(&["gains", "--posture", "5"]);
    let b = tremorplan(&["gains", "--posture", "5", "--model", "baker2025-chain-rule"]);
    assert_ne!(a.stdout, b.stdout, "the two embedded models must differ at posture 5");
}

#[test]
fn sensitivity_csv_and_summary_json() {
    let o = tremorplan(&["sensitivity", "--posture", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.starts_with("posture,posture_name,matrix,row,col,muscle,output,sensitivity\n"));
    assert!(
        text.contains("\n2,,D,WFE,WFE,FCU,WFE,-"),
        "damping at the wrist lowers FCU → WFE"
    );
    let o = tremorplan(&["sensitivity", "--summary", "--format", "json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for m in ["I", "D", "K"] {
        for key in ["fraction_positive", "mean_abs", "n", "min_element_fraction_positive"] {
            assert!(v[m][key].is_number(), "{m}.{key} missing");
        }
    }
    assert!(v["ratio_I_D"].as_f64().unwrap() > 1.0);
    assert_eq!(v["own_dof_damping_increases"], 0);
    assert_eq!(v["convention"], "pair");
    let o = tremorplan(&["sensitivity", "--freq", "4:8:1"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn robustness_tables_and_seeded_determinism() {
    let a = tremorplan(&[
        "robustness",
        "--analysis",
        "random-time-constants",
        "--samples",
        "5",
        "--seed",
        "9",
    ]);
    let b = tremorplan(&[
        "robustness",
        "--analysis",
        "random-time-constants",
        "--samples",
        "5",
        "--seed",
        "9",
    ]);
    let c = tremorplan(&[
        "robustness",
        "--analysis",
        "random-time-constants",
        "--samples",
        "5",
        "--seed",
        "10",
    ]);
    assert!(a.status.success(), "{}", stderr(&a));
    assert_eq!(a.stdout, b.stdout, "same seed, different output");
    assert_ne!(a.stdout, c.stdout, "the seed has no effect");
    assert!(
        stdout(&a)
            .starts_with("analysis,vectors,n,undefined,mean,sd,min,max,paper_mean,paper_sd,paper_min,paper_max\n")
    );
    let o = tremorplan(&["robustness", "--analysis", "frequency,posture", "--table", "patterns"]);
    assert!(o.status.success());
    assert_eq!(stdout(&o).lines().count(), 1 + (5 + 7) * 50);
    let o = tremorplan(&["robustness", "--analysis", "wind"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("co-contraction"), "{}", stderr(&o));
    let o = tremorplan(&[
        "robustness",
        "--model",
        "../../../shared/reference/baker2025-lab",
        "--analysis",
        "subject-size",
    ]);
    if o.status.code() == Some(2) {
        assert!(
            stderr(&o).contains("kinematic chain") || stderr(&o).contains("no such directory"),
            "{}",
            stderr(&o)
        );
    }
}

#[test]
fn reproduce_writes_every_figure_and_the_claims() {
    let dir = common::scratch_dir("cli_reproduce");
    let out = dir.join("paper");
    let o = tremorplan(&["reproduce", "--out", out.to_str().unwrap(), "--samples", "10"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "figure3_force_mean.csv",
        "figure3_torque_sd.svg",
        "figure3_rotation_mean.svg",
        "figure3_hand_mean.csv",
        "figure4_frequency.svg",
        "figure4_subject-size.csv",
        "figure5_I_mean.svg",
        "figure5_K_fraction_positive.csv",
        "robustness.json",
        "sensitivity_summary.json",
        "claims.csv",
        "claims.md",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // The JSON files fit their documented schemas (docs/schemas/).
    crate::schemas::check("robustness.json", &out.join("robustness.json"));
    crate::schemas::check("sensitivity_summary.json", &out.join("sensitivity_summary.json"));
    let claims = std::fs::read_to_string(out.join("claims.csv")).unwrap();
    assert!(claims.starts_with("claim,statement,paper_value,our_value,tolerance,pass\n"));
    assert!(claims.contains("principle4-top-pairs,"));
    let md = std::fs::read_to_string(out.join("claims.md")).unwrap();
    for line in md.lines().filter(|l| l.starts_with('|')) {
        let cells = line.replace("\\|", "").matches('|').count();
        assert_eq!(cells, 7, "claims.md row with a broken cell: {line}");
    }
    let fig3 = std::fs::read_to_string(out.join("figure3_rotation_mean.csv")).unwrap();
    assert!(fig3.starts_with("muscle,SFE,SAA,SIER,EFE,FPS,WFE,WRUD\nDELT1,"));
    assert!(
        fig3.lines().last().unwrap().starts_with("APL,"),
        "muscles proximal to distal down"
    );
    // --check exits 1 because some claims fail on the default model (documented in data/SOURCES.md).
    let o = tremorplan(&[
        "reproduce",
        "--out",
        out.to_str().unwrap(),
        "--samples",
        "10",
        "--check",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    let again = dir.join("again");
    tremorplan(&["reproduce", "--out", again.to_str().unwrap(), "--samples", "10"]);
    for f in ["claims.md", "robustness.json", "figure5_D_mean.svg"] {
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(again.join(f)).unwrap(),
            "{f} differs between runs"
        );
    }
}

fn spec_path(name: &str) -> String {
    format!("{}/interventions/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn design_writes_plan_report_and_heatmaps_deterministically() {
    let dir = common::scratch_dir("cli_design");
    for run in ["a", "b"] {
        let out = dir.join(run);
        let o = tremorplan(&[
            "design",
            &spec_path("orthosis-plus-botulinum"),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stdout(&o).contains("wrist damping orthosis: 0.2000"), "{}", stdout(&o));
        for f in [
            "plan.json",
            "report.md",
            "gains_before.svg",
            "gains_after.svg",
            "gains_change.svg",
        ] {
            assert!(out.join(f).is_file(), "{f} missing");
        }
    }
    let a = std::fs::read(dir.join("a/plan.json")).unwrap();
    assert_eq!(
        a,
        std::fs::read(dir.join("b/plan.json")).unwrap(),
        "plan.json differs between identical runs"
    );
    let v: serde_json::Value = serde_json::from_slice(&a).unwrap();
    assert_eq!(v["command"], "design");
    assert!(v["spec"][1].as_str().unwrap().len() == 64, "spec hash");
    assert!(v["tremor"]["planned"].as_f64().unwrap() < v["tremor"]["bare_limb"].as_f64().unwrap());
    assert!(v["solver"]["impedance"]["starts"].as_array().unwrap().len() >= 3);
    let report = std::fs::read_to_string(dir.join("a/report.md")).unwrap();
    for needle in [
        "## Recommendation",
        "## Where tremor rises",
        "## Limitations",
        "onabotulinumtoxinA",
    ] {
        assert!(report.contains(needle), "report.md lacks {needle}");
    }
}

#[test]
fn evaluate_needs_values_and_flags_rises() {
    let dir = common::scratch_dir("cli_evaluate");
    let text = std::fs::read_to_string(spec_path("weighted-wrist-cuff"))
        .unwrap()
        .replace("max = 1.5", "max = 1.5\nvalue = 1.0");
    let spec = dir.join("cuff.toml");
    std::fs::write(&spec, text).unwrap();
    let o = tremorplan(&[
        "evaluate",
        spec.to_str().unwrap(),
        "--out",
        dir.join("eval").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The headline is the RMS amplitude against the bare limb, in mm: the root of the bare limb's objective.
    let plan: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("eval/plan.json")).unwrap()).unwrap();
    let bare_mm = 1e3 * plan["tremor"]["objective_bare_limb"].as_f64().unwrap().sqrt();
    let headline = format!("tremor (RMS amplitude, objective outputs combined): {bare_mm:.1} mm -> ");
    assert!(stdout(&o).contains(&headline), "{headline} in {}", stdout(&o));
    assert!(
        stdout(&o).contains("RISES OVER THE WHOLE SCENARIO (against the bare limb):\n  hand "),
        "a 1 kg cuff raises hand tremor over the scenario: {}",
        stdout(&o)
    );
    let o = tremorplan(&["evaluate", &spec_path("weighted-wrist-cuff")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("needs `value`"), "{}", stderr(&o));
}

#[test]
fn screen_reports_first_order_and_exact_changes() {
    let o = tremorplan(&["screen", &spec_path("wrist-stiffness-brace")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).starts_with(
        "device,amount_label,amount,unit,posture,posture_name,stage,output,before,after,change_pct,first_order_pct,verdict,inactive,change_vs_inactive_pct,verdict_vs_inactive\n"
    ));
    assert!(
        stderr(&o).contains("wrist brace at small") && stderr(&o).contains("raises"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn rank_table_and_chart() {
    let dir = common::scratch_dir("cli_rank");
    let o = tremorplan(&["rank", "--out", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.starts_with("rank,muscle,gain_potential,max_gain,max_gain_output,contribution,reduction_if_blocked,reduction_per_unit_dose\n1,FCU,"));
    assert_eq!(text.lines().count(), 51);
    for f in ["rank.csv", "rank.json", "rank.svg"] {
        assert!(dir.join(f).is_file());
    }
    let drive = format!("{}/interventions/drives/synthetic-emg.csv", env!("CARGO_MANIFEST_DIR"));
    let o = tremorplan(&[
        "rank",
        "--drive",
        &drive,
        "--target",
        "WFE",
        "--posture",
        "1,3",
        "--freq",
        "5:6:0.5",
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["rows"].as_array().unwrap().len(), 50);
    let o = tremorplan(&["rank", "--target", "knee"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("all, hand, SFE"), "{}", stderr(&o));
}

#[test]
fn design_input_errors_exit_2_with_the_spec_line() {
    let dir = common::scratch_dir("cli_bad_spec");
    let spec = dir.join("bad.toml");
    std::fs::write(
        &spec,
        "[[device]]\nkind = \"damping\"\ndof = \"WFE\"\nmax = 0.3\nmin = 0.5\n",
    )
    .unwrap();
    let o = tremorplan(&[
        "design",
        spec.to_str().unwrap(),
        "--out",
        dir.join("o").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.toml:4:7: bounds reversed"), "{}", stderr(&o));
    assert!(!dir.join("o").exists(), "nothing written on error");
}

#[test]
fn every_subcommand_has_help() {
    // Also runs clap's debug assertions on every subcommand's arguments.
    for c in [
        "gains",
        "model",
        "sensitivity",
        "robustness",
        "reproduce",
        "design",
        "evaluate",
        "screen",
        "rank",
    ] {
        let o = tremorplan(&[c, "--help"]);
        assert_eq!(o.status.code(), Some(0), "{c} --help: {}", stderr(&o));
    }
    let o = tremorplan(&["model", "export", "--help"]);
    assert!(o.status.success());
}

#[test]
fn readme_main_command_runs() {
    // The README's first command (`cargo run --release -- ARGS`) must keep working: run ARGS here.
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let line = readme
        .lines()
        .find(|l| l.trim_start().starts_with("cargo run --release -- "))
        .expect("main command in README");
    let args: Vec<String> = line
        .trim()
        .trim_start_matches("cargo run --release -- ")
        .split_whitespace()
        .map(String::from)
        .collect();
    let dir = common::scratch_dir("readme_main");
    let args: Vec<String> = args
        .into_iter()
        .map(|a| {
            if a.starts_with("interventions/") {
                format!("{}/{a}", env!("CARGO_MANIFEST_DIR"))
            } else {
                a
            }
        })
        .map(|a| {
            if a == "out/plan/" {
                dir.join("out/plan").display().to_string()
            } else {
                a
            }
        })
        .collect();
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = tremorplan(&refs);
    assert!(o.status.success(), "README main command failed: {}", stderr(&o));
    assert!(dir.join("out/plan/plan.json").is_file() && dir.join("out/plan/report.md").is_file());
    assert!(readme.contains("\n    cargo test\n"), "README test command");
}
