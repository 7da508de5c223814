//! Drive reduction: the convex plan against brute force over a fine grid of r, Clarabel's KKT residuals, subset
//! enumeration against exhaustive search for k = 1, 2, the L1 heuristic against enumeration, retained strength,
//! and the joint plan's monotone objective.

use crate::common;

use std::path::Path;

use tremorplan::dof::MUSCLE_NAMES;
use tremorplan::plan::drive_design::{DriveProblem, optimize};
use tremorplan::plan::{Problem, Spec, plan};

fn spec(text: &str) -> Spec {
    // Relative drive_file paths resolve from interventions/.
    Spec::parse(text, Path::new("interventions/test.toml")).unwrap()
}

const MEASURED: &str = "[scenario]\npostures = [1, 3, 5]\nfrequencies = [5.0, 6.0]\ndrive = \"measured\"\ndrive_file = \"drives/synthetic-emg.csv\"\n[objective]\nweights = { FPS = 1, WFE = 1, WRUD = 1 }\n";

fn idx(name: &str) -> usize {
    MUSCLE_NAMES.iter().position(|m| *m == name).unwrap()
}

/// Brute force over the (n+1)² grid of (r_a, r_b) ∈ [0, r_max]² with the exact model, honouring `feasible`.
/// At full size every point of the grid; at smoke size (`cargo test`) every fifth point in each direction,
/// then every point within two coarse steps of the best coarse one (about a twentieth of the evaluations; it
/// finds the dense grid's optimum when the coarse grid lands in its basin, as on these smooth objectives).
fn grid_2d(
    problem: &Problem,
    a: usize,
    b: usize,
    r_max: f64,
    n: usize,
    feasible: impl Fn(f64, f64) -> bool,
) -> (f64, f64, f64) {
    let eval = |i: usize, k: usize| {
        let (ra, rb) = (r_max * i as f64 / n as f64, r_max * k as f64 / n as f64);
        if !feasible(ra, rb) {
            return (ra, rb, f64::INFINITY);
        }
        let mut s = Problem::no_reduction();
        s[a] = 1.0 - ra;
        s[b] = 1.0 - rb;
        (ra, rb, problem.evaluate(&[], &s).unwrap().objective)
    };
    let search = |is: Vec<usize>, ks: Vec<usize>, best: &mut ((usize, usize), (f64, f64, f64))| {
        for &i in &is {
            for &k in &ks {
                let v = eval(i, k);
                if v.2 < best.1.2 {
                    *best = ((i, k), v);
                }
            }
        }
    };
    let mut best = ((0, 0), (0.0, 0.0, f64::INFINITY));
    if common::full_size() {
        search((0..=n).collect(), (0..=n).collect(), &mut best);
    } else {
        let coarse = 5;
        let every = || (0..=n).step_by(coarse).collect::<Vec<_>>();
        search(every(), every(), &mut best);
        let ((ci, ck), _) = best;
        let near = |c: usize| (c.saturating_sub(2 * coarse)..=(c + 2 * coarse).min(n)).collect();
        search(near(ci), near(ck), &mut best);
    }
    best.1
}

#[test]
fn stimulation_plan_matches_brute_force_with_measured_drive() {
    // Flexor and extensor in antiphase: the optimum is not simply "block both fully".
    let model = common::default_model();
    let s = spec(&format!(
        "{MEASURED}[[device]]\nkind = \"stimulation\"\nmuscles = [\"FCU\", \"ECRL\"]\nmax_reduction = 0.9\n"
    ));
    let problem = Problem::new(&s, &model).unwrap();
    let dp = DriveProblem::new(&problem, &[]).unwrap();
    let sol = optimize(&dp, false).unwrap().solution;
    let exact = problem.evaluate(&[], &dp.scale(&sol.r)).unwrap().objective;
    let (ga, gb, gphi) = grid_2d(&problem, idx("FCU"), idx("ECRL"), 0.9, 300, |_, _| true);
    let rel = (exact - gphi) / gphi;
    println!(
        "stimulation FCU, ECRL: convex r = ({:.4}, {:.4}) Φ = {exact:.6e} ({}); grid ({ga:.4}, {gb:.4}) Φ = {gphi:.6e}; relative difference {rel:.2e} (tolerance 1e-3); KKT primal {:.1e}, dual {:.1e}, gap {:.1e}",
        sol.r[0], sol.r[1], sol.status, sol.primal_residual, sol.dual_residual, sol.gap
    );
    assert!((-1e-3..=1e-3).contains(&rel), "convex {exact} vs grid {gphi}");
    assert!(
        (sol.objective - exact).abs() <= 1e-9 * exact,
        "the affine model must equal the exact model"
    );
    // Clarabel's default feasibility tolerance is 1e-8 (its residuals are on the scaled problem).
    assert_eq!(sol.status.name(), "Solved");
    assert!(
        sol.primal_residual <= 1e-8 && sol.dual_residual <= 1e-8,
        "KKT residuals above tolerance"
    );
}

#[test]
fn botulinum_plan_matches_brute_force_under_dose_caps() {
    let model = common::default_model();
    // 60 U for two wrist muscles with κ = 20 U; strength limits off so that feasibility is the dose alone.
    let s = spec(
        "[scenario]\npostures = [1, 4]\nfrequencies = [6.0]\n[objective]\nweights = { WFE = 1, WRUD = 1 }\n[[device]]\nkind = \"botulinum\"\nmuscles = [\"FCU\", \"ECRL\"]\nsession_cap_u = 60\nkappa_u = { FCU = 20, ECRL = 20 }\nmin_strength = 0\nmin_strength_extension = 0\n",
    );
    let problem = Problem::new(&s, &model).unwrap();
    let dp = DriveProblem::new(&problem, &[]).unwrap();
    let sol = optimize(&dp, false).unwrap().solution;
    let exact = problem.evaluate(&[], &dp.scale(&sol.r)).unwrap().objective;
    // Dose for r: −κ ln(1 − r/0.8); caps FCU 100 U, ECRL 100 U (defaults), session 60 U.
    let dose = |r: f64| -20.0 * (1.0 - r / 0.8).ln();
    let feasible =
        |a: f64, b: f64| a < 0.8 && b < 0.8 && dose(a) <= 100.0 && dose(b) <= 100.0 && dose(a) + dose(b) <= 60.0 + 1e-9;
    let (ga, gb, gphi) = grid_2d(&problem, idx("FCU"), idx("ECRL"), 0.8, 400, feasible);
    let rel = (exact - gphi) / gphi;
    println!(
        "botulinum FCU, ECRL (60 U): convex r = ({:.4}, {:.4}), doses ({:.2}, {:.2}) U, Φ = {exact:.6e}; grid ({ga:.4}, {gb:.4}) Φ = {gphi:.6e}; relative difference {rel:.2e}; KKT primal {:.1e}, dual {:.1e}",
        sol.r[0], sol.r[1], sol.dose_u[0], sol.dose_u[1], sol.primal_residual, sol.dual_residual
    );
    assert!(rel.abs() <= 1e-3);
    assert!(sol.dose_u.iter().sum::<f64>() <= 60.0 + 1e-4, "session cap violated");
    assert!(sol.primal_residual <= 1e-8 && sol.dual_residual <= 1e-8);
}

/// Exhaustive search: every subset of ≤ k of the candidates, each solved by brute force on a grid (pairs by
/// [`grid_2d`], so coarse-to-fine at smoke size).
fn exhaustive(problem: &Problem, candidates: &[usize], k: usize, r_max: f64) -> (Vec<usize>, f64) {
    let n = 60;
    let mut best = (Vec::new(), f64::INFINITY);
    for (i, &a) in candidates.iter().enumerate() {
        for step in 0..=n {
            let mut s = Problem::no_reduction();
            s[a] = 1.0 - r_max * step as f64 / n as f64;
            let v = problem.evaluate(&[], &s).unwrap().objective;
            if v < best.1 {
                best = (vec![a], v);
            }
        }
        if k >= 2 {
            for &b in &candidates[i + 1..] {
                let (_, _, v) = grid_2d(problem, a, b, r_max, n, |_, _| true);
                if v < best.1 {
                    best = (vec![a, b], v);
                }
            }
        }
    }
    best
}

#[test]
fn subset_enumeration_equals_exhaustive_search_for_k_1_and_2() {
    let model = common::default_model();
    let names = ["FCR", "FCU", "PL", "ECRL", "ECRB", "ECU", "PT", "BIClong"];
    let list = names.map(|n| format!("\"{n}\"")).join(", ");
    for k in [1, 2] {
        let s = spec(&format!(
            "{MEASURED}[[device]]\nkind = \"stimulation\"\nmuscles = [{list}]\nmax_reduction = 0.6\nmax_muscles = {k}\n"
        ));
        let problem = Problem::new(&s, &model).unwrap();
        let dp = DriveProblem::new(&problem, &[]).unwrap();
        let p = optimize(&dp, false).unwrap();
        let exact = problem.evaluate(&[], &dp.scale(&p.solution.r)).unwrap().objective;
        let candidates: Vec<usize> = names.iter().map(|n| idx(n)).collect();
        let (subset, best) = exhaustive(&problem, &candidates, k, 0.6);
        let chosen: Vec<&str> = subset.iter().map(|&j| MUSCLE_NAMES[j]).collect();
        println!(
            "k = {k}: enumeration ({} programs) chose {:?} Φ = {exact:.6e}; exhaustive grid search chose {chosen:?} Φ = {best:.6e}",
            p.programs_solved, p.muscles
        );
        assert_eq!(
            p.muscles.iter().map(String::as_str).collect::<Vec<_>>(),
            chosen,
            "k = {k}: different subsets"
        );
        assert!((exact - best).abs() <= 1e-3 * best, "k = {k}: {exact} vs {best}");
    }
}

#[test]
fn heuristic_is_compared_with_enumeration() {
    let model = common::default_model();
    for k in [2, 3] {
        let s = spec(&format!(
            "{MEASURED}[[device]]\nkind = \"stimulation\"\nmuscles = \"all\"\nmax_reduction = 0.5\nmax_muscles = {k}\n"
        ));
        let problem = Problem::new(&s, &model).unwrap();
        let dp = DriveProblem::new(&problem, &[]).unwrap();
        let exact = optimize(&dp, false).unwrap();
        let heuristic = optimize(&dp, true).unwrap();
        let gap = heuristic.solution.objective / exact.solution.objective - 1.0;
        println!(
            "k = {k}: enumeration {:?} Φ = {:.6e} ({} programs); L1-reweighted {:?} Φ = {:.6e} ({} programs); heuristic gap {:+.2} %",
            exact.muscles,
            exact.solution.objective,
            exact.programs_solved,
            heuristic.muscles,
            heuristic.solution.objective,
            heuristic.programs_solved,
            100.0 * gap
        );
        assert_eq!(exact.method.to_string(), "enumeration");
        assert_eq!(heuristic.method.to_string(), "l1-reweighted");
        assert!(
            exact.solution.objective <= heuristic.solution.objective * (1.0 + 1e-9),
            "enumeration must be optimal"
        );
    }
}

#[test]
fn retained_strength_limits_hold() {
    let model = common::default_model();
    let s = Spec::load(Path::new("interventions/botulinum-wrist-200u.toml")).unwrap();
    let problem = Problem::new(&s, &model).unwrap();
    let dp = DriveProblem::new(&problem, &[]).unwrap();
    let sol = optimize(&dp, false).unwrap().solution;
    let scale = dp.scale(&sol.r);
    let peak = model.peak_forces();
    let mut tightest = f64::INFINITY;
    for id in 1..=6 {
        let m = &model.posture(id).unwrap().moment_arms;
        for i in 0..7 {
            for sign in [1.0, -1.0] {
                let intact: f64 = (0..50)
                    .filter(|&j| sign * m[(i, j)] > 0.0)
                    .map(|j| m[(i, j)].abs() * peak[j])
                    .sum();
                if intact == 0.0 {
                    continue;
                }
                let kept: f64 = (0..50)
                    .filter(|&j| sign * m[(i, j)] > 0.0)
                    .map(|j| m[(i, j)].abs() * peak[j] * scale[j])
                    .sum();
                let limit = if sign > 0.0 { 0.5 } else { 0.7 };
                assert!(
                    kept / intact >= limit - 1e-6,
                    "posture {id} DOF {i} sign {sign}: retained {}",
                    kept / intact
                );
                tightest = tightest.min(kept / intact - limit);
            }
        }
    }
    let total: f64 = sol.dose_u.iter().sum();
    println!("botulinum 200 U: total dose {total:.2} U; tightest strength margin {tightest:.4}");
    assert!(total <= 200.0 + 1e-4);
}

#[test]
fn joint_plan_objective_never_rises() {
    let model = common::default_model();
    let s = Spec::load(Path::new("interventions/orthosis-plus-botulinum.toml")).unwrap();
    let problem = Problem::new(&s, &model).unwrap();
    let p = plan(&problem).unwrap();
    let seq = &p.solver.objective_sequence;
    println!("orthosis + botulinum: Φ sequence {seq:?}");
    assert!(seq.len() >= 3);
    for w in seq.windows(2) {
        assert!(w[1] <= w[0] * (1.0 + 1e-12), "objective rose: {seq:?}");
    }
    // The joint plan is at least as good as either part alone.
    let imp = p.solver.impedance.as_ref().unwrap().objective();
    assert!(p.comparison.vs_bare_limb.objective_after <= imp);
}

#[test]
fn worked_drive_specs_run() {
    let model = common::default_model();
    for name in [
        "botulinum-wrist-200u",
        "stimulation-two-channels",
        "orthosis-plus-botulinum",
        "measured-drive-botulinum",
    ] {
        let s = Spec::load(Path::new(&format!("interventions/{name}.toml"))).unwrap();
        let problem = Problem::new(&s, &model).unwrap();
        let p = plan(&problem).unwrap();
        let d = p.solver.drive.as_ref().unwrap();
        println!(
            "{name}: Φ {:.4e} -> {:.4e} ({:+.1} %), {} by {} ({} programs, {:?}); case flags {}",
            p.comparison.vs_bare_limb.objective_before,
            p.comparison.vs_bare_limb.objective_after,
            100.0 * (p.comparison.vs_bare_limb.objective_after / p.comparison.vs_bare_limb.objective_before - 1.0),
            d.muscles.join("+"),
            d.method,
            d.programs_solved,
            d.statuses,
            p.comparison.vs_bare_limb.cases.len()
        );
        assert!(p.comparison.vs_bare_limb.objective_after < p.comparison.vs_bare_limb.objective_before);
        assert!(
            d.statuses
                .0
                .keys()
                .all(|s| ["Solved", "AlmostSolved", "PrimalInfeasible", "ExactBoxQP"].contains(&s.name().as_str())),
            "{:?}",
            d.statuses
        );
    }
}

#[test]
fn hand_given_reductions_report_the_limits_they_break() {
    let model = common::default_model();
    let s = spec(
        "[scenario]\npostures = [1, 2]\n[[device]]\nname = \"toxin\"\nkind = \"botulinum\"\nmuscles = [\"FCR\", \"FCU\", \"PL\"]\nreductions = { FCR = 0.79, FCU = 0.79, PL = 0.79 }\nsession_cap_u = 100\nmin_strength = 0.9\n",
    );
    let problem = Problem::new(&s, &model).unwrap();
    let dp = DriveProblem::new(&problem, &[]).unwrap();
    let r = vec![0.79; 3];
    let v = dp.violations(&r);
    println!("{v:#?}");
    assert!(
        v.iter()
            .any(|l| l.starts_with("FCR: needs") && l.contains("above its cap 100 U"))
    );
    assert!(
        v.iter()
            .any(|l| l.starts_with("toxin:") && l.contains("session cap 100 U"))
    );
    assert!(
        v.iter()
            .any(|l| l.starts_with("strength posture") && l.contains("WFE flexion-type")),
        "wrist flexion strength"
    );
    // The optimizer's own plan breaks nothing.
    let sol = optimize(&dp, false).unwrap().solution;
    assert!(dp.violations(&sol.r).is_empty(), "{:?}", dp.violations(&sol.r));
}
