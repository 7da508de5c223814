//! The impedance designer: optimum against dense grid searches of the exact objective (one and two variables,
//! mean-square and worst case), the worked specs, multi-start on a non-convex case, determinism.

use crate::common;

use std::path::Path;

use tremorplan::plan::impedance::refine;
use tremorplan::plan::screen::screen;
use tremorplan::plan::{Problem, Spec, design_impedance, plan};

fn spec(text: &str) -> Spec {
    Spec::parse(text, Path::new("test-spec.toml")).unwrap()
}

const SCENARIO: &str = "[scenario]\npostures = [1, 4, 6]\nband = { start = 4.0, stop = 8.0, step = 1.0 }\n";

/// Dense grid over [lo, hi] (n points), then a finer grid around the best point; returns (x, Φ, evaluations).
fn grid_1d(problem: &Problem, lo: f64, hi: f64) -> (f64, f64, usize) {
    let eval = |x: f64| problem.evaluate(&[x], &Problem::no_reduction()).unwrap().objective;
    let n = 2001;
    let mut best = (lo, eval(lo));
    for k in 1..n {
        let x = lo + (hi - lo) * k as f64 / (n - 1) as f64;
        let v = eval(x);
        if v < best.1 {
            best = (x, v);
        }
    }
    let h = (hi - lo) / (n - 1) as f64;
    for k in 0..=200 {
        let x = (best.0 - h + 2.0 * h * k as f64 / 200.0).clamp(lo, hi);
        let v = eval(x);
        if v < best.1 {
            best = (x, v);
        }
    }
    (best.0, best.1, n + 201)
}

fn check_1d(label: &str, text: &str) {
    let model = common::default_model();
    let s = spec(text);
    let problem = Problem::new(&s, &model).unwrap();
    let design = design_impedance(&problem, &Problem::no_reduction()).unwrap();
    let (gx, gphi, gevals) = grid_1d(&problem, problem.vars[0].min, problem.vars[0].max);
    let rel = (design.objective() - gphi) / gphi;
    println!(
        "{label}: designer x = {:.5} Φ = {:.6e} ({} evaluations + {} linearizations); grid x = {gx:.5} Φ = {gphi:.6e} ({gevals} evaluations); relative difference {rel:.2e} (tolerance 1e-3)",
        design.x()[0],
        design.objective(),
        design.model_evaluations,
        design.jacobian_evaluations
    );
    assert!(
        rel.abs() <= 1e-3,
        "{label}: designer {} vs grid {gphi}",
        design.objective()
    );
    assert!(
        design
            .subproblem_statuses
            .0
            .keys()
            .all(|s| ["Solved", "AlmostSolved"].contains(&s.name().as_str())),
        "{:?}",
        design.subproblem_statuses
    );
}

#[test]
fn one_variable_wrist_damper_for_hand_tremor_matches_grid() {
    // Interior optimum: damping WFE lowers hand tremor, then slowly raises it.
    check_1d(
        "WFE damper, hand, mean-square",
        &format!(
            "{SCENARIO}[objective]\noutput = \"hand\"\n[[device]]\nkind = \"damping\"\ndof = \"WFE\"\nmax = 2.0\n"
        ),
    );
}

#[test]
fn one_variable_hand_weight_for_wrist_tremor_matches_grid() {
    // Interior optimum near 1 kg over postures 1–6.
    check_1d(
        "hand weight, WFE, mean-square",
        "[scenario]\npostures = [1, 2, 3, 4, 5, 6]\nband = { start = 4.0, stop = 8.0, step = 1.0 }\n[objective]\nweights = { WFE = 1 }\n[[device]]\nkind = \"mass\"\nsegment = \"hand\"\ndistance_m = 0.04\nmax = 3.0\n",
    );
}

#[test]
fn one_variable_worst_case_matches_grid() {
    check_1d(
        "WFE damper, hand, worst case",
        &format!(
            "{SCENARIO}[objective]\noutput = \"hand\"\naggregate = \"worst-case\"\n[[device]]\nkind = \"damping\"\ndof = \"WFE\"\nmax = 2.0\n"
        ),
    );
}

#[test]
fn two_variable_problem_matches_grid() {
    let model = common::default_model();
    let s = spec(&format!(
        "{SCENARIO}[objective]\noutput = \"hand\"\n[[device]]\nkind = \"damping\"\ndof = \"WFE\"\nmax = 2.0\n[[device]]\nkind = \"mass\"\nsegment = \"hand\"\ndistance_m = 0.04\nmax = 2.0\n"
    ));
    let problem = Problem::new(&s, &model).unwrap();
    let design = design_impedance(&problem, &Problem::no_reduction()).unwrap();
    let eval = |x: f64, y: f64| problem.evaluate(&[x, y], &Problem::no_reduction()).unwrap().objective;
    // Every point of a 201² grid at full size, 101² at smoke size (`cargo test`), then a 41² grid within one
    // coarse step of the best point.
    let n = common::sized("design: two-variable grid per side", 201, 101);
    let mut best = (0.0, 0.0, f64::INFINITY);
    for a in 0..n {
        for b in 0..n {
            let (x, y) = (2.0 * a as f64 / (n - 1) as f64, 2.0 * b as f64 / (n - 1) as f64);
            let v = eval(x, y);
            if v < best.2 {
                best = (x, y, v);
            }
        }
    }
    let h = 2.0 / (n - 1) as f64;
    let m = 41;
    let (cx, cy) = (best.0, best.1);
    for a in 0..m {
        for b in 0..m {
            let x = (cx - h + 2.0 * h * a as f64 / (m - 1) as f64).clamp(0.0, 2.0);
            let y = (cy - h + 2.0 * h * b as f64 / (m - 1) as f64).clamp(0.0, 2.0);
            let v = eval(x, y);
            if v < best.2 {
                best = (x, y, v);
            }
        }
    }
    let rel = (design.objective() - best.2) / best.2;
    println!(
        "WFE damper + hand weight: designer ({:.4}, {:.4}) Φ = {:.6e} with {} evaluations + {} linearizations; grid ({:.4}, {:.4}) Φ = {:.6e} with {} evaluations; relative difference {rel:.2e} (tolerance 1e-3)",
        design.x()[0],
        design.x()[1],
        design.objective(),
        design.model_evaluations,
        design.jacobian_evaluations,
        best.0,
        best.1,
        best.2,
        n * n + m * m
    );
    assert!(rel.abs() <= 1e-3);
}

#[test]
fn multiple_starts_escape_the_local_minimum_of_a_stiffness_brace() {
    // A light wrist brace raises hand tremor; x = 0 is a local minimum. One start from 0 stays there; the
    // designer's starts find the stiff brace, which lowers hand tremor.
    let model = common::default_model();
    let s = Spec::load(Path::new("interventions/wrist-stiffness-brace.toml")).unwrap();
    let problem = Problem::new(&s, &model).unwrap();
    let scale = Problem::no_reduction();
    let at_zero = problem.evaluate(&[0.0], &scale).unwrap().objective;
    let small = problem.evaluate(&[0.5], &scale).unwrap().objective;
    assert!(
        small > at_zero,
        "a 0.5 N·m/rad brace should raise hand tremor: {small} vs {at_zero}"
    );
    let (single, _, _, _) = refine(&problem, &[0.0], &scale).unwrap();
    let design = design_impedance(&problem, &scale).unwrap();
    println!(
        "stiffness brace: from 0 alone Φ = {:.4e} at x = {:.3}; multi-start Φ = {:.4e} at x = {:.3} (start {})",
        single.objective,
        single.x[0],
        design.objective(),
        design.x()[0],
        design.starts[design.best].label
    );
    assert!(single.x[0] < 0.05, "the single start should stay at the local minimum");
    assert!(design.objective() < 0.9 * at_zero);
}

#[test]
fn worked_specs_run_and_flag_rises() {
    let model = common::default_model();
    for name in [
        "wrist-damping-orthosis",
        "elbow-wrist-damping-brace",
        "wrist-stiffness-brace",
        "weighted-wrist-cuff",
        "weighted-forearm-cuff",
    ] {
        let s = Spec::load(Path::new(&format!("interventions/{name}.toml"))).unwrap();
        let problem = Problem::new(&s, &model).unwrap();
        let p = plan(&problem).unwrap();
        let c = &p.comparison.vs_bare_limb;
        println!(
            "{name}: objective {:.4e} -> {:.4e} ({:+.1} %); flags: {} scenario, {} posture, {} case, {} relationship; x = {:?}",
            c.objective_before,
            c.objective_after,
            100.0 * (c.objective_after / c.objective_before - 1.0),
            c.scenario.len(),
            c.postures.len(),
            c.cases.len(),
            c.relationships.len(),
            p.x
        );
        assert!(
            c.objective_after <= c.objective_before * (1.0 + 1e-12),
            "{name}: the plan must not be worse than nothing"
        );
        // Every flag is a real exact rise above the thresholds.
        for f in c.relationships.iter().chain(c.tremor_flags()) {
            assert!(f.after > f.before * (1.0 + s.flags.relative_threshold), "{name}: {f:?}");
        }
    }
}

#[test]
fn screen_finds_where_a_wrist_cuff_raises_tremor() {
    let model = common::default_model();
    let s = Spec::load(Path::new("interventions/weighted-wrist-cuff.toml")).unwrap();
    let problem = Problem::new(&s, &model).unwrap();
    let rows = screen(&problem).unwrap();
    let raised: Vec<_> = rows
        .iter()
        .filter(|r| r.amount_label == "bound" && r.verdict == tremorplan::plan::screen::Verdict::Raises)
        .collect();
    println!(
        "1.5 kg wrist cuff raises tremor in {} of {} posture–DOF pairs, e.g. {:?}",
        raised.len(),
        rows.len() / 2,
        raised.first()
    );
    assert!(!raised.is_empty());
    // The design keeps no cuff: every positive weight raises hand tremor on average.
    let p = plan(&problem).unwrap();
    assert!(p.x[0] < 1e-3, "designer chose {} kg", p.x[0]);
    // Exact changes where first-order and exact disagree in sign exist for the bound (non-linearity).
    for r in &rows {
        assert!(r.after.is_finite() && r.first_order_pct.is_some_and(f64::is_finite));
    }
}

#[test]
fn evaluate_flags_a_hand_given_cuff() {
    let model = common::default_model();
    let text = std::fs::read_to_string("interventions/weighted-wrist-cuff.toml")
        .unwrap()
        .replace("max = 1.5", "max = 1.5\nvalue = 1.0");
    let s = Spec::parse(&text, Path::new("interventions/weighted-wrist-cuff.toml")).unwrap();
    let problem = Problem::new(&s, &model).unwrap();
    let report = tremorplan::plan::compare(&problem, &[1.0], &Problem::no_reduction())
        .unwrap()
        .vs_bare_limb;
    println!(
        "1 kg cuff: objective {:.4e} -> {:.4e}; {} scenario, {} posture, {} case flags",
        report.objective_before,
        report.objective_after,
        report.scenario.len(),
        report.postures.len(),
        report.cases.len()
    );
    assert!(report.objective_after > report.objective_before);
    // The hand objective rises over the whole scenario: flagged in the scenario tier, on the hand.
    assert!(
        report
            .scenario
            .iter()
            .any(|f| f.stage == tremorplan::Stage::Hand && f.in_objective && f.posture.is_none())
    );
    assert!(!report.cases.is_empty() && !report.postures.is_empty());
}

#[test]
fn budgets_are_respected() {
    let model = common::default_model();
    let s = Spec::load(Path::new("interventions/weighted-forearm-cuff.toml")).unwrap();
    let problem = Problem::new(&s, &model).unwrap();
    let p = plan(&problem).unwrap();
    let total: f64 = p.x.iter().sum();
    println!("forearm cuffs: {:?} kg, total {total:.6} kg (budget 1 kg)", p.x);
    assert!(total <= 1.0 + 1e-6);
}
