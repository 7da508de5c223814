//! Robust design over a `[population]`: the expected and CVaR objectives (Rockafellar–Uryasev epigraph in
//! each convex subproblem) checked against a grid of the same sample objective, the CVaR formula against its
//! definition, the nominal view, and bad specs.

use crate::common;

use std::path::Path;

use tremorplan::plan::objective::cvar;
use tremorplan::plan::{Problem, Spec, plan};

fn spec(text: &str) -> Spec {
    Spec::parse(text, Path::new("robust.toml")).unwrap()
}

fn one_cuff(aggregate: &str) -> String {
    format!(
        r#"
[scenario]
postures = [1, 3, 5]
band = {{ start = 4.0, stop = 8.0, step = 1.0 }}
drive = "uniform"
amplitude_mvc = 0.1

[objective]
output = "rotation"
weights = {{ WFE = 1.0 }}
{aggregate}

[population]
subjects = 30
seed = 5

[[device]]
name = "hand absorber"
kind = "absorber"
segment = "hand"
distance_m = 0.06
axis = "sagittal"
mass_kg = 0.05
tuning_hz = {{ min = 3.0, max = 10.0 }}
damping_ratio = 0.1
"#
    )
}

/// The absorber's variables (mass, tuning, damping ratio) at tuning `hz`.
fn at(hz: f64) -> [f64; 3] {
    [0.05, hz, 0.1]
}

/// The smallest objective on a grid of `n` tunings over [lo, hi] Hz, refined by golden-section search around it.
fn grid_minimum(problem: &Problem, lo: f64, hi: f64, n: usize) -> (f64, f64) {
    let f = |x: f64| problem.evaluate(&at(x), &Problem::no_reduction()).unwrap().objective;
    let step = (hi - lo) / (n - 1) as f64;
    let (mut best_x, mut best) = (lo, f(lo));
    for k in 1..n {
        let x = lo + step * k as f64;
        let v = f(x);
        if v < best {
            (best_x, best) = (x, v);
        }
    }
    let (mut a, mut b) = ((best_x - step).max(lo), (best_x + step).min(hi));
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..40 {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if f(c) < f(d) {
            b = d;
        } else {
            a = c;
        }
    }
    let x = 0.5 * (a + b);
    if f(x) < best { (x, f(x)) } else { (best_x, best) }
}

#[test]
fn robust_designs_reach_the_grid_minimum_of_their_sample_objective_within_a_tenth_of_a_percent() {
    let model = common::default_model();
    for aggregate in ["aggregate = \"expected\"", "aggregate = \"cvar\"\nalpha = 0.8"] {
        let spec = spec(&one_cuff(aggregate));
        let problem = Problem::new(&spec, &model).unwrap();
        assert_eq!(problem.subjects, 30);
        assert_eq!(problem.cases.len(), 30 * 3 * 5);
        let planned = plan(&problem).unwrap();
        let designed = problem.evaluate(&planned.x, &planned.scale).unwrap().objective;
        let (x_grid, grid) = grid_minimum(&problem, 3.0, 10.0, 141);
        println!(
            "{}: designed tuning {:.4} Hz, objective {designed:.6e}; grid {x_grid:.4} Hz, {grid:.6e}; ratio {:.6}",
            aggregate.replace('\n', ", "),
            planned.x[1],
            designed / grid
        );
        assert!(designed <= grid * 1.001, "designed {designed} vs grid {grid}");
        // An interior optimum (neither bound), so the check is of the convex subproblems, not of a bound.
        assert!(x_grid > 3.05 && x_grid < 9.95, "grid optimum at a bound: {x_grid}");
    }
}

#[test]
fn cvar_of_a_sample_is_its_rockafellar_uryasev_minimum() {
    // CVaR_α = min_t t + Σ (v − t)₊ / ((1 − α) N): checked on a fine grid of t for random samples.
    let mut rng = tremorplan::rng::Rng::new(3);
    for (n, alpha) in [(10, 0.9), (37, 0.75), (200, 0.95), (5, 0.5)] {
        let values: Vec<f64> = (0..n).map(|_| rng.uniform() * 10.0).collect();
        let by_formula = cvar(&mut values.clone(), alpha);
        let ru = |t: f64| t + values.iter().map(|v| (v - t).max(0.0)).sum::<f64>() / ((1.0 - alpha) * n as f64);
        // The minimum over t is attained at a sample value (a kink of the piecewise-linear function).
        let by_definition = values.iter().map(|&t| ru(t)).fold(f64::INFINITY, f64::min);
        println!("N {n}, α {alpha}: formula {by_formula:.12}, minimum over t {by_definition:.12}");
        assert!((by_formula - by_definition).abs() < 1e-12 * by_definition);
    }
}

#[test]
fn a_robust_specs_nominal_view_is_the_mean_square_spec_on_the_nominal_model() {
    let model = common::default_model();
    let robust = spec(&one_cuff("aggregate = \"cvar\"\nalpha = 0.8"));
    let plain = spec(&one_cuff("aggregate = \"mean-square\"").replace("[population]\nsubjects = 30\nseed = 5\n", ""));
    let (a, b) = (
        Problem::nominal(&robust, &model).unwrap(),
        Problem::new(&plain, &model).unwrap(),
    );
    assert!(!a.is_population());
    for x in [3.0, 6.0, 10.0] {
        let (va, vb) = (
            a.evaluate(&at(x), &Problem::no_reduction()).unwrap().objective,
            b.evaluate(&at(x), &Problem::no_reduction()).unwrap().objective,
        );
        assert_eq!(va, vb);
    }
}

fn spec_error(text: &str) -> String {
    let e = Spec::parse(text, Path::new("robust.toml")).unwrap_err().to_string();
    println!("{e}");
    e
}

#[test]
fn bad_robust_specs_are_errors_with_their_line() {
    let base = one_cuff("aggregate = \"cvar\"\nalpha = 0.8");
    for bad in ["1.0", "0.0", "-0.5", "1.5"] {
        let e = spec_error(&base.replace("alpha = 0.8", &format!("alpha = {bad}")));
        assert!(
            e.contains("strictly between 0 and 1") && e.contains("robust.toml:12:9"),
            "{e}"
        );
    }
    let e = spec_error(&base.replace("alpha = 0.8", ""));
    assert!(e.contains("needs alpha"), "{e}");
    let e = spec_error(&base.replace("aggregate = \"cvar\"", "aggregate = \"mean-square\""));
    assert!(e.contains("alpha is only used"), "{e}");
    let e = spec_error(&base.replace("alpha = 0.8", "").replace("aggregate = \"cvar\"", ""));
    assert!(e.contains("[population] is used by aggregate"), "{e}");
    let e = spec_error(&base.replace("[population]\nsubjects = 30\nseed = 5\n", ""));
    assert!(e.contains("needs a [population] section"), "{e}");
    let e = spec_error(&base.replace("seed = 5", "seed = 5\nsources = [\"drive\", \"weather\"]"));
    assert!(e.contains("weather") && e.contains("co-contraction"), "{e}");
    let e = spec_error(&base.replace("subjects = 30", "subjects = 0"));
    assert!(e.contains("subjects must be 1–2000"), "{e}");
    let e = spec_error(&base.replace("subjects = 30", "subjects = 99999999999"));
    assert!(e.contains("subjects must be 1–2000"), "{e}");
}

#[test]
fn the_population_takes_the_clis_body_size_and_moment_arm_spread() {
    use tremorplan::cohort::{BodySize, MomentArmSpread};
    let base = one_cuff("aggregate = \"expected\"");
    let p = spec(&base).population.unwrap();
    assert_eq!(
        (p.body_size, p.moment_arm_spread),
        (BodySize::Patient, MomentArmSpread::Fitted)
    );
    let chosen = base.replace(
        "seed = 5",
        "seed = 5\nbody_size = \"general\"\nmoment_arm_spread = \"assumed\"",
    );
    let p = spec(&chosen).population.unwrap();
    assert_eq!(
        (p.body_size, p.moment_arm_spread),
        (BodySize::General, MomentArmSpread::Assumed)
    );
    // the held-out population a robust design is checked on keeps both
    let h = tremorplan::plan::robust::held_out(&p);
    assert_eq!(
        (h.body_size, h.moment_arm_spread),
        (BodySize::General, MomentArmSpread::Assumed)
    );
    let e = spec_error(&base.replace("seed = 5", "seed = 5\nmoment_arm_spread = \"guessed\""));
    assert!(
        e.contains("robust.toml:16:21") && e.contains("guessed") && e.contains("fitted, assumed"),
        "{e}"
    );
    let e = spec_error(&base.replace("seed = 5", "seed = 5\nbody_size = \"tall\""));
    assert!(
        e.contains("robust.toml:16:13") && e.contains("tall") && e.contains("patient, general"),
        "{e}"
    );
}

#[test]
fn a_robust_design_too_large_for_memory_is_refused_with_the_estimate() {
    let model = common::default_model();
    let text = r#"
[scenario]
band = { start = 4.0, stop = 8.0, step = 0.1 }

[objective]
aggregate = "expected"

[population]
subjects = 2000

[[device]]
name = "toxin"
kind = "botulinum"
muscles = "all"
"#;
    let spec = spec(text);
    let e = Problem::new(&spec, &model).unwrap_err();
    let msg = e.to_string();
    println!("{msg}");
    assert!(e.is_input_error(), "{msg}");
    assert!(
        msg.contains("2000 subjects") && msg.contains("about") && msg.contains("GiB"),
        "{msg}"
    );
}

#[test]
fn a_robust_botulinum_plan_is_no_worse_on_its_own_objective_than_the_nominal_plan() {
    let model = common::default_model();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("interventions/botulinum-wrist-200u.toml");
    let text = std::fs::read_to_string(&path).unwrap().replace(
        "weights = { WFE = 1.0, WRUD = 1.0 }",
        "weights = { WFE = 1.0, WRUD = 1.0 }\naggregate = \"cvar\"\nalpha = 0.9\n\n[population]\nsubjects = 40\nseed = 11",
    );
    let spec = Spec::parse(&text, &path).unwrap();
    let robust = Problem::new(&spec, &model).unwrap();
    let nominal = Problem::nominal(&spec, &model).unwrap();
    let (r, n) = (plan(&robust).unwrap(), plan(&nominal).unwrap());
    let on_robust = |scale| robust.evaluate(&[], scale).unwrap().objective;
    let (rr, rn) = (on_robust(&r.scale), on_robust(&n.scale));
    let before = on_robust(&Problem::no_reduction());
    println!("CVaR(0.9) over 40 subjects: no toxin {before:.5e}, robust plan {rr:.5e}, nominal plan {rn:.5e}");
    println!(
        "robust: {}\nnominal: {}",
        r.devices[0].describe(),
        n.devices[0].describe()
    );
    assert!(rr < before);
    assert!(rr <= rn * (1.0 + 1e-6), "robust {rr} vs nominal {rn}");
}

/// A worked robust spec with its population cut to `subjects` (and another aggregate if given).
fn worked_robust(name: &str, subjects: usize, aggregate: Option<&str>) -> Spec {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("interventions").join(name);
    let mut text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("subjects = 200", &format!("subjects = {subjects}"));
    if let Some(a) = aggregate {
        text = text.replace("aggregate = \"cvar\"\nalpha = 0.9", a);
    }
    Spec::parse(&text, &path).unwrap()
}

#[test]
fn the_spectral_robust_designer_reaches_the_terms_designers_optimum_on_both_worked_robust_specs() {
    use tremorplan::plan::impedance::{design_impedance_baseline, design_impedance_with};
    use tremorplan::progress::Silent;
    let model = common::default_model();
    let subjects = common::sized("robust designs, spectral vs terms", 200, 12);
    for (name, aggregate) in [
        ("weighted-forearm-cuff-robust.toml", None),
        ("wrist-stiffness-brace-robust.toml", None),
        ("wrist-stiffness-brace-robust.toml", Some("aggregate = \"expected\"")),
    ] {
        let spec = worked_robust(name, subjects, aggregate);
        let problem = Problem::new(&spec, &model).unwrap();
        let scale = Problem::no_reduction();
        let t0 = std::time::Instant::now();
        let base = design_impedance_baseline(&problem, &scale, &Silent).unwrap();
        let t1 = std::time::Instant::now();
        let fast = design_impedance_with(&problem, &scale, &Silent).unwrap();
        let t2 = std::time::Instant::now();
        let (a, b) = (base.objective(), fast.objective());
        // The spectral design's objective, evaluated the terms' way.
        let exact = problem.evaluate(fast.x(), &scale).unwrap().objective;
        println!(
            "{name} ({}, {subjects} subjects): terms {a:.12e} at {:?} ({:.2} s), spectral {b:.12e} at {:?} ({:.2} s), \
             relative difference {:.2e}; spectral design evaluated by terms {exact:.12e}",
            problem.aggregate().short(),
            base.x(),
            (t1 - t0).as_secs_f64(),
            fast.x(),
            (t2 - t1).as_secs_f64(),
            (a - b).abs() / a.abs()
        );
        assert!((a - b).abs() <= 1e-6 * a.abs(), "terms {a} vs spectral {b}");
        assert!(
            (exact - b).abs() <= 1e-10 * b.abs(),
            "spectral objective {b} vs exact {exact}"
        );
        assert_eq!(base.starts.len(), fast.starts.len());
    }
}

#[test]
fn the_spectral_objective_and_model_equal_the_terms_ones_at_any_design() {
    use tremorplan::plan::program::model_value;
    use tremorplan::plan::spectral::SpectralCases;
    use tremorplan::progress::Silent;
    let model = common::default_model();
    for (name, aggregate) in [
        ("weighted-forearm-cuff-robust.toml", None),
        ("wrist-stiffness-brace-robust.toml", Some("aggregate = \"expected\"")),
    ] {
        let spec = worked_robust(name, 12, aggregate);
        let problem = Problem::new(&spec, &model).unwrap();
        let scale = Problem::no_reduction();
        let sp = SpectralCases::new(&problem, &scale, &Silent).expect("random phases over a population");
        let n = problem.n_impedance();
        let free: Vec<usize> = (0..n).collect();
        let range: Vec<f64> = problem.vars.iter().map(|v| v.max - v.min).collect();
        let mut rng = tremorplan::rng::Rng::new(7);
        for _ in 0..4 {
            let x: Vec<f64> = problem
                .vars
                .iter()
                .map(|v| v.min + rng.uniform() * (v.max - v.min))
                .collect();
            let (exact, spectral) = (
                problem.evaluate(&x, &scale).unwrap().objective,
                sp.objective(&x).unwrap(),
            );
            assert!((exact - spectral).abs() <= 1e-12 * exact.abs(), "{exact} vs {spectral}");
            // The convex model along a step, both ways.
            let gram = sp.model(&x, &free, &range).unwrap();
            let mut terms = problem.linearize(&x, &scale, &[]).unwrap();
            for t in &mut terms {
                t.jac = (0..n)
                    .map(|k| t.jac[k].iter().map(|v| v * range[k]).collect())
                    .collect();
            }
            let step: Vec<f64> = (0..n).map(|_| 0.2 * (rng.uniform() - 0.5)).collect();
            let cost: Vec<f64> = problem.vars.iter().zip(&range).map(|(v, r)| v.cost * r).collect();
            let (by_terms, by_gram) = (
                model_value(&terms, problem.aggregate(), &step, &cost),
                gram.value(problem.aggregate(), &step, &cost),
            );
            println!("{name}: Φ {exact:.15e} / {spectral:.15e}; model {by_terms:.15e} / {by_gram:.15e}");
            assert!(
                (by_terms - by_gram).abs() <= 1e-11 * by_terms.abs(),
                "{by_terms} vs {by_gram}"
            );
        }
    }
}
