//! The impedance designer: sequential convex programming over added damping, stiffness and mass.
//!
//! Tremor is not convex in added impedance. At the current design x_t the complex outputs are linearized
//! exactly (∂q/∂x_k = −Z⁻¹ ΔZ_k q); the convex subproblem
//!
//! ```text
//! minimize   agg_s φ_s(ρ_s + J_s δ) + costᵀ(x_t + δ)
//! subject to l ≤ x_t + δ ≤ u,  |δ_k| ≤ Δ (u_k − l_k),  budgets
//! ```
//!
//! is a QP (mean of squares: the Gauss–Newton model) or an SOCP (worst case: epigraph t ≥ ‖ρ + Jδ‖), solved
//! with Clarabel. The step is accepted if the exact decrease is at least 10 % of the predicted one; the trust
//! radius Δ doubles after good steps that reach it and shrinks fourfold after poor ones. A start stops when the
//! predicted decrease falls below `tolerance × Φ`, or Δ below `min_trust`. Several starts (the bounds' centre
//! and corners, seeded random points, and any hand-given design) are run and the best kept.

use serde::Serialize;

use super::convex::{ConicProgram, Row, StatusTally, SubproblemStatus};
use super::objective::Term;
use super::problem::Problem;
use super::spec::Aggregate;
use crate::dof::Vec50;
use crate::error::{Error, Result};
use crate::rng::Rng;

/// Why a start of the designer stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopReason {
    /// The iteration limit was reached.
    IterationLimit(usize),
    /// Every variable is fixed (min = max).
    NoFreeVariables,
    /// Subproblems failed until the trust region collapsed.
    SubproblemsFailed,
    /// The predicted decrease fell below tolerance × Φ.
    Converged {
        /// The last predicted decrease.
        predicted_decrease: f64,
    },
    /// The trust radius fell below its minimum.
    TrustRadius(f64),
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::IterationLimit(n) => write!(f, "iteration limit ({n})"),
            StopReason::NoFreeVariables => f.write_str("no free variables (every device variable is fixed)"),
            StopReason::SubproblemsFailed => f.write_str("subproblems failed until the trust region collapsed"),
            StopReason::Converged { predicted_decrease } => {
                write!(
                    f,
                    "converged: predicted decrease {predicted_decrease:.3e} below tolerance × Φ"
                )
            }
            StopReason::TrustRadius(min) => write!(f, "trust radius below {min}"),
        }
    }
}

impl Serialize for StopReason {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_string())
    }
}

/// One SCP iteration, as logged.
#[derive(Debug, Clone, Serialize)]
pub struct IterationLog {
    /// Iteration number (from 1).
    pub iteration: usize,
    /// Φ before the step.
    pub objective: f64,
    /// Predicted decrease of the convex model.
    pub predicted_decrease: f64,
    /// Exact decrease (NaN if the subproblem failed).
    pub actual_decrease: f64,
    /// Trust radius used (fraction of each range).
    pub trust: f64,
    /// Whether the step was taken.
    pub accepted: bool,
    /// How the subproblem ended.
    pub subproblem_status: SubproblemStatus,
    /// Clarabel's iterations.
    pub subproblem_iterations: u32,
}

/// The result of one start.
#[derive(Debug, Clone, Serialize)]
pub struct StartResult {
    /// How the start was chosen (`centre`, `corner 3`, `random 2`, `hand-given`).
    pub label: String,
    /// Starting design.
    pub start: Vec<f64>,
    /// Final design.
    pub x: Vec<f64>,
    /// Φ at the start.
    pub start_objective: f64,
    /// Φ at the final design.
    pub objective: f64,
    /// Why it stopped.
    pub stop_reason: StopReason,
    /// Iterations.
    pub log: Vec<IterationLog>,
}

/// The designer's result over all starts.
#[derive(Debug, Clone, Serialize)]
pub struct DesignResult {
    /// Index of the best start.
    pub best: usize,
    /// Every start.
    pub starts: Vec<StartResult>,
    /// Exact objective evaluations (each solves every scenario case).
    pub model_evaluations: usize,
    /// Linearizations (each solves every case and its device derivatives).
    pub jacobian_evaluations: usize,
    /// Count of subproblem statuses (a status other than `Solved` is visible here and in the logs).
    pub subproblem_statuses: StatusTally,
}

impl DesignResult {
    /// The best design.
    pub fn x(&self) -> &[f64] {
        &self.starts[self.best].x
    }

    /// Φ at the best design.
    pub fn objective(&self) -> f64 {
        self.starts[self.best].objective
    }
}

/// Moves a point into the budgets by shrinking the budgeted variables toward their lower bounds.
fn project(problem: &Problem, x: &mut [f64]) {
    for (idx, limit, _) in problem.budgets() {
        let sum: f64 = idx.iter().map(|&k| x[k]).sum();
        let lo: f64 = idx.iter().map(|&k| problem.vars[k].min).sum();
        if sum > limit && sum > lo {
            let theta = ((limit - lo) / (sum - lo)).clamp(0.0, 1.0);
            for &k in &idx {
                let l = problem.vars[k].min;
                x[k] = l + theta * (x[k] - l);
            }
        }
    }
}

fn starts(problem: &Problem) -> Vec<(String, Vec<f64>)> {
    let n = problem.n_impedance();
    let lo: Vec<f64> = problem.vars.iter().map(|v| v.min).collect();
    let hi: Vec<f64> = problem.vars.iter().map(|v| v.max).collect();
    let mut out: Vec<(String, Vec<f64>)> = vec![(
        "centre".into(),
        lo.iter().zip(&hi).map(|(a, b)| 0.5 * (a + b)).collect(),
    )];
    if n <= 3 {
        for mask in 0..(1usize << n) {
            out.push((
                format!("corner {mask}"),
                (0..n).map(|k| if mask >> k & 1 == 1 { hi[k] } else { lo[k] }).collect(),
            ));
        }
    } else {
        out.push(("lower corner".into(), lo.clone()));
        out.push(("upper corner".into(), hi.clone()));
    }
    let mut rng = Rng::new(problem.spec.solver.seed);
    for r in 0..problem.spec.solver.random_starts {
        out.push((
            format!("random {}", r + 1),
            (0..n).map(|k| lo[k] + rng.uniform() * (hi[k] - lo[k])).collect(),
        ));
    }
    let hand: Vec<Option<f64>> = problem.vars.iter().map(|v| v.value).collect();
    if n > 0 && hand.iter().all(Option::is_some) {
        out.push(("hand-given".into(), hand.into_iter().flatten().collect()));
    }
    for (_, x) in &mut out {
        project(problem, x);
    }
    // Identical starts (after projection) run once.
    let mut unique: Vec<(String, Vec<f64>)> = Vec::new();
    for s in out {
        if !unique.iter().any(|u| u.1 == s.1) {
            unique.push(s);
        }
    }
    unique
}

/// The convex model's value at a step (Jacobians in the step's variables).
pub fn model_value(terms: &[Term], aggregate: Aggregate, step: &[f64], cost: &[f64]) -> f64 {
    let items = terms.iter().map(|t| {
        let r2: f64 = (0..t.rho.len())
            .map(|i| {
                let v = t.rho[i] + t.jac.iter().zip(step).map(|(col, s)| col[i] * s).sum::<f64>();
                v * v
            })
            .sum();
        (t.group, t.weight, r2)
    });
    let groups = terms.iter().map(|t| t.group + 1).max().unwrap_or(1);
    let value = super::objective::aggregate(items, aggregate, groups);
    value.max(0.0) + cost.iter().zip(step).map(|(c, s)| c * s).sum::<f64>()
}

/// Rows r_e(v) = √λ_e (e_0 + Σ_a e_a v_a) with Σ_e r_e² = [1; v]ᵀ G [1; v], from the eigen-decomposition of a
/// positive semi-definite (n + 1)×(n + 1) Gram matrix G (`None` if it does not converge).
fn gram_rows(gram: nalgebra::DMatrix<f64>, n: usize) -> Option<Vec<(Row, f64)>> {
    let eig = nalgebra::SymmetricEigen::try_new(gram, f64::EPSILON, 10_000)?;
    Some(
        (0..=n)
            .filter(|&e| eig.eigenvalues[e] > 0.0)
            .map(|e| {
                let sq = eig.eigenvalues[e].sqrt();
                let v = eig.eigenvectors.column(e);
                ((0..n).map(|a| (a, sq * v[a + 1])).collect(), sq * v[0])
            })
            .collect(),
    )
}

/// The CVaR model (Rockafellar–Uryasev): minimize t + Σ_s u_s / ((1 − α) N) + costs subject to u_s ≥ 0 and
/// Φ_s(v) ≤ t + u_s per subject, Φ_s(v) = Σ_terms c ‖ρ + J v‖² written through its (n + 1)-square Gram
/// matrix as the rotated cone ‖(2 r(v), z − 1)‖ ≤ z + 1 with z = t + u_s. Returns the program and t's index.
fn cvar_program(terms: &[Term], alpha: f64, n: usize, extra: usize, cost: &[f64], s: f64) -> (ConicProgram, usize) {
    let groups = terms.iter().map(|t| t.group + 1).max().unwrap_or(1);
    let t_idx = n + extra;
    let mut prog = ConicProgram::new(n + extra + 1 + groups);
    prog.add_linear(t_idx, 1.0);
    for a in 0..n {
        prog.add_linear(a, cost[a] / s);
    }
    let mut grams = vec![nalgebra::DMatrix::<f64>::zeros(n + 1, n + 1); groups];
    for tm in terms {
        let cols: Vec<&[f64]> = std::iter::once(tm.rho.as_slice())
            .chain(tm.jac.iter().take(n).map(|c| c.as_slice()))
            .collect();
        let g = &mut grams[tm.group];
        for a in 0..=n {
            for b in a..=n {
                let v = tm.weight * dot(cols[a], cols[b]) / s;
                g[(a, b)] += v;
                if a != b {
                    g[(b, a)] += v;
                }
            }
        }
    }
    for (group, gram) in grams.into_iter().enumerate() {
        // Should the eigen-decomposition fail, the subject's residual rows themselves (exact, only longer).
        let rows = gram_rows(gram, n).unwrap_or_else(|| {
            terms
                .iter()
                .filter(|t| t.group == group)
                .flat_map(|t| {
                    let c = (t.weight / s).sqrt();
                    (0..t.rho.len())
                        .map(move |i| ((0..n).map(|a| (a, c * t.jac[a][i])).collect(), c * t.rho[i]))
                        .collect::<Vec<_>>()
                })
                .collect()
        });
        let u = t_idx + 1 + group;
        prog.add_linear(u, 1.0 / ((1.0 - alpha) * groups as f64));
        prog.le(vec![(u, -1.0)], 0.0);
        let z: Row = vec![(t_idx, 1.0), (u, 1.0)];
        let mut cone: Vec<(Row, f64)> = rows
            .into_iter()
            .map(|(r, c)| (r.into_iter().map(|(a, v)| (a, 2.0 * v)).collect(), 2.0 * c))
            .collect();
        cone.push((z.clone(), -1.0));
        prog.soc(z, 1.0, cone);
    }
    (prog, t_idx)
}

/// The convex model of the objective over the first `n` variables of a program with `n + extra` variables
/// (plus, for the worst case, an epigraph variable t, returned): terms `ρ + J v` (J over the first n
/// variables), linear costs on the first n, everything divided by `scale` for conditioning.
pub fn objective_program(
    terms: &[Term],
    aggregate: Aggregate,
    n: usize,
    extra: usize,
    cost: &[f64],
    scale: f64,
) -> (ConicProgram, Option<usize>) {
    let s = if scale > 0.0 && scale.is_finite() { scale } else { 1.0 };
    match aggregate {
        Aggregate::Cvar { alpha } => {
            let (prog, t) = cvar_program(terms, alpha, n, extra, cost, s);
            (prog, Some(t))
        }
        Aggregate::MeanSquare | Aggregate::Expected => {
            let total = n + extra;
            let mut prog = ConicProgram::new(total);
            let mut p = vec![vec![0.0; total]; total];
            let mut q = vec![0.0; total];
            for t in terms {
                let c = t.weight / s;
                for a in 0..n {
                    q[a] += 2.0 * c * dot(&t.jac[a], &t.rho);
                    for b in a..n {
                        let v = 2.0 * c * dot(&t.jac[a], &t.jac[b]);
                        p[a][b] += v;
                        if a != b {
                            p[b][a] += v;
                        }
                    }
                }
            }
            for a in 0..n {
                q[a] += cost[a] / s;
            }
            prog.add_quadratic(&p, &q);
            (prog, None)
        }
        Aggregate::WorstCase => {
            let t_idx = n + extra;
            let mut prog = ConicProgram::new(n + extra + 1);
            prog.add_linear(t_idx, 1.0);
            for a in 0..n {
                prog.add_linear(a, cost[a] / s);
            }
            for tm in terms {
                // ‖ρ + Jv‖ ≤ t, reduced to n + 1 rows through the Gram matrix of [ρ J] when that is shorter.
                let m = n + 1;
                let cols: Vec<&[f64]> = std::iter::once(tm.rho.as_slice())
                    .chain(tm.jac.iter().take(n).map(|c| c.as_slice()))
                    .collect();
                let rows: Vec<(Row, f64)> = (tm.rho.len() > m)
                    .then(|| nalgebra::DMatrix::from_fn(m, m, |a, b| dot(cols[a], cols[b]) / (s * s)))
                    .and_then(|g| gram_rows(g, n))
                    .unwrap_or_else(|| {
                        (0..tm.rho.len())
                            .map(|i| ((0..n).map(|a| (a, tm.jac[a][i] / s)).collect(), tm.rho[i] / s))
                            .collect()
                    });
                prog.soc(vec![(t_idx, 1.0)], 0.0, rows);
            }
            (prog, Some(t_idx))
        }
    }
}

/// Solves the convex subproblem in normalized step variables; returns the step and the solution's status.
///
/// `terms` hold Jacobians with respect to normalized variables; `lo`, `hi` bound each step; `linear` are
/// rows `a·step ≤ b`; `cost` the linear objective (normalized). `scale` divides the objective for conditioning.
pub fn solve_subproblem(
    terms: &[Term],
    aggregate: Aggregate,
    lo: &[f64],
    hi: &[f64],
    linear: &[(Row, f64)],
    cost: &[f64],
    scale: f64,
) -> Result<(Vec<f64>, SubproblemStatus, u32)> {
    let n = lo.len();
    let (mut prog, _) = objective_program(terms, aggregate, n, 0, cost, scale);
    for k in 0..n {
        prog.bounds(k, lo[k], hi[k]);
    }
    for (row, b) in linear {
        prog.le(row.clone(), *b);
    }
    let sol = prog.solve()?;
    let mut x = sol.x.clone();
    x.truncate(n);
    Ok((x, sol.status, sol.iterations))
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

struct Counter {
    evaluations: usize,
    jacobians: usize,
    statuses: StatusTally,
}

/// Refines a design from `x` with the drive scale factors fixed (one SCP start); returns the start's record and
/// the number of exact evaluations and linearizations it used.
pub fn refine(problem: &Problem, x: &[f64], scale: &Vec50) -> Result<(StartResult, usize, usize, StatusTally)> {
    let mut counter = Counter {
        evaluations: 0,
        jacobians: 0,
        statuses: StatusTally::default(),
    };
    let r = run_start(problem, "refine".into(), x.to_vec(), scale, &mut counter)?;
    Ok((r, counter.evaluations, counter.jacobians, counter.statuses))
}

/// The trust radius after a step: doubled (capped at the whole range) after a good accepted step that reached
/// it, shrunk after a poor or rejected one.
fn next_trust(opts: &super::spec::SolverOptions, trust: f64, accepted: bool, ratio: f64, at_boundary: bool) -> f64 {
    if !accepted || ratio < opts.shrink_ratio {
        trust * opts.shrink_factor
    } else if ratio > opts.expand_ratio && at_boundary {
        (opts.expand_factor * trust).min(1.0)
    } else {
        trust
    }
}

/// A trust-region step proposed by the convex model at the current design.
struct Proposal {
    /// The step in normalized variables (one per free variable, fractions of its range).
    step: Vec<f64>,
    /// How the subproblem ended.
    status: SubproblemStatus,
    /// Its interior-point iterations.
    iterations: u32,
    /// The convex model's predicted decrease (NaN if the subproblem failed).
    predicted: f64,
}

/// Linearizes at `x` and solves the convex subproblem within the trust radius and the budgets, over the
/// free variables normalized by their ranges (δ_k = range_k · s_k).
fn propose(
    problem: &Problem,
    x: &[f64],
    scale: &Vec50,
    (free, range): (&[usize], &[f64]),
    trust: f64,
    budgets: &[(Vec<usize>, f64, super::device::BudgetKind)],
    counter: &mut Counter,
) -> Result<Proposal> {
    let mut terms = problem.linearize(x, scale, &[])?;
    counter.jacobians += 1;
    for t in &mut terms {
        t.jac = free
            .iter()
            .map(|&k| t.jac[k].iter().map(|v| v * range[k]).collect())
            .collect();
    }
    let lo: Vec<f64> = free
        .iter()
        .map(|&k| ((problem.vars[k].min - x[k]) / range[k]).max(-trust))
        .collect();
    let hi: Vec<f64> = free
        .iter()
        .map(|&k| ((problem.vars[k].max - x[k]) / range[k]).min(trust))
        .collect();
    let cost: Vec<f64> = free.iter().map(|&k| problem.vars[k].cost * range[k]).collect();
    let mut linear = Vec::new();
    for (idx, limit, _) in budgets {
        let used: f64 = idx.iter().map(|&k| x[k]).sum();
        let row: Row = free
            .iter()
            .enumerate()
            .filter(|(_, k)| idx.contains(k))
            .map(|(a, &k)| (a, range[k]))
            .collect();
        linear.push((row, limit - used));
    }
    let m0 = model_value(&terms, problem.aggregate(), &vec![0.0; free.len()], &cost);
    let (step, status, iterations) = solve_subproblem(&terms, problem.aggregate(), &lo, &hi, &linear, &cost, m0.abs())?;
    counter.statuses.add(status);
    let step: Vec<f64> = step
        .iter()
        .zip(lo.iter().zip(&hi))
        .map(|(s, (l, h))| s.clamp(*l, *h))
        .collect();
    let predicted = if status.usable() {
        m0 - model_value(&terms, problem.aggregate(), &step, &cost)
    } else {
        f64::NAN
    };
    Ok(Proposal {
        step,
        status,
        iterations,
        predicted,
    })
}

/// Interior-point steps stop ~1e-10 short of active bounds: values that close to a bound are set on it.
/// Returns whether any moved.
fn snap_to_bounds(problem: &Problem, x: &mut [f64]) -> bool {
    let opts = problem.spec.solver;
    let mut snapped = false;
    for (k, v) in problem.vars.iter().enumerate() {
        let tol = opts.snap_fraction * (v.max - v.min);
        let at = if x[k] - v.min < tol {
            v.min
        } else if v.max - x[k] < tol {
            v.max
        } else {
            x[k]
        };
        if at != x[k] {
            x[k] = at;
            snapped = true;
        }
    }
    snapped
}

fn run_start(
    problem: &Problem,
    label: String,
    start: Vec<f64>,
    scale: &Vec50,
    counter: &mut Counter,
) -> Result<StartResult> {
    let opts = problem.spec.solver;
    let n = problem.n_impedance();
    let range: Vec<f64> = problem.vars.iter().map(|v| v.max - v.min).collect();
    let free: Vec<usize> = (0..n).filter(|&k| range[k] > 0.0).collect();
    let budgets = problem.budgets();
    let mut x = start.clone();
    let mut phi = problem.evaluate(&x, scale)?.objective;
    counter.evaluations += 1;
    let start_objective = phi;
    let mut trust = opts.initial_trust;
    let mut log = Vec::new();
    let (mut stop_reason, iterations) = if free.is_empty() {
        (StopReason::NoFreeVariables, 0)
    } else {
        (StopReason::IterationLimit(opts.max_iterations), opts.max_iterations)
    };
    for iteration in 1..=iterations {
        let Proposal {
            step,
            status,
            iterations: sub_iters,
            predicted,
        } = propose(problem, &x, scale, (&free, &range), trust, &budgets, counter)?;
        let entry = IterationLog {
            iteration,
            objective: phi,
            predicted_decrease: predicted,
            actual_decrease: f64::NAN,
            trust,
            accepted: false,
            subproblem_status: status,
            subproblem_iterations: sub_iters,
        };
        if !status.usable() {
            log.push(entry);
            trust *= opts.shrink_factor;
            if trust < opts.min_trust {
                stop_reason = StopReason::SubproblemsFailed;
                break;
            }
            continue;
        }
        if predicted <= opts.tolerance * phi.abs().max(f64::MIN_POSITIVE) {
            log.push(IterationLog {
                actual_decrease: 0.0,
                ..entry
            });
            stop_reason = StopReason::Converged {
                predicted_decrease: predicted,
            };
            break;
        }
        let mut trial = x.clone();
        for (a, &k) in free.iter().enumerate() {
            trial[k] = (x[k] + range[k] * step[a]).clamp(problem.vars[k].min, problem.vars[k].max);
        }
        let phi_trial = problem.evaluate(&trial, scale)?.objective;
        counter.evaluations += 1;
        let actual = phi - phi_trial;
        let ratio = actual / predicted;
        let accepted = ratio >= opts.accept_ratio;
        log.push(IterationLog {
            actual_decrease: actual,
            accepted,
            ..entry
        });
        let at_boundary = step.iter().any(|s| s.abs() >= opts.boundary_fraction * trust);
        trust = next_trust(&opts, trust, accepted, ratio, at_boundary);
        if accepted {
            x = trial;
            phi = phi_trial;
        }
        if trust < opts.min_trust {
            stop_reason = StopReason::TrustRadius(opts.min_trust);
            break;
        }
    }
    let objective = if snap_to_bounds(problem, &mut x) {
        counter.evaluations += 1;
        problem.evaluate(&x, scale)?.objective
    } else {
        phi
    };
    Ok(StartResult {
        label,
        start,
        x,
        start_objective,
        objective,
        stop_reason,
        log,
    })
}

/// Designs the impedance devices of a problem (drive scale factors fixed at `scale`).
///
/// ```no_run
/// let model = tremorplan::Model::embedded_default().unwrap();
/// let spec = tremorplan::plan::Spec::load(std::path::Path::new("interventions/wrist-damping-orthosis.toml")).unwrap();
/// let problem = tremorplan::plan::Problem::new(&spec, &model).unwrap();
/// let result = tremorplan::plan::design_impedance(&problem, &tremorplan::plan::Problem::no_reduction()).unwrap();
/// println!("best objective {}", result.objective());
/// ```
pub fn design_impedance(problem: &Problem, scale: &Vec50) -> Result<DesignResult> {
    design_impedance_with(problem, scale, &crate::progress::Silent)
}

/// [`design_impedance`], reporting each finished start to `progress`.
pub fn design_impedance_with(
    problem: &Problem,
    scale: &Vec50,
    progress: &dyn crate::progress::Progress,
) -> Result<DesignResult> {
    if problem.vars.is_empty() {
        return Err(Error::Invalid {
            location: crate::error::Location::file(problem.spec.path.display().to_string()),
            message: "the spec has no damping, stiffness or mass devices to design".into(),
        });
    }
    let mut counter = Counter {
        evaluations: 0,
        jacobians: 0,
        statuses: StatusTally::default(),
    };
    let mut results = Vec::new();
    let starts = starts(problem);
    progress.begin(
        &format!(
            "designing: {} starts × up to {} iterations over {} cases",
            starts.len(),
            problem.spec.solver.max_iterations,
            problem.cases.len()
        ),
        starts.len() as u64,
    );
    for (label, start) in starts {
        results.push(run_start(problem, label, start, scale, &mut counter)?);
        progress.advance(1);
    }
    progress.finish();
    // Best: lowest objective; the first of equals (deterministic).
    let best = (0..results.len())
        .min_by(|&a, &b| results[a].objective.total_cmp(&results[b].objective).then(a.cmp(&b)))
        .expect("at least one start");
    Ok(DesignResult {
        best,
        starts: results,
        model_evaluations: counter.evaluations,
        jacobian_evaluations: counter.jacobians,
        subproblem_statuses: counter.statuses,
    })
}
