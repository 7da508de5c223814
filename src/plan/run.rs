//! `design` and `evaluate` as the library runs them for the command line and the Python package: a spec on a
//! model to the plan its reports are written from ([`PlanRun`]), with the checks and warnings of each command;
//! and a plan on a sampled population ([`on_population`]).
//!
//! A robust design (`aggregate = "expected"` or `"cvar"`) is designed over its `[population]`, and compared
//! with the nominal design on a held-out population; its flags and heatmaps are the nominal model's.

use super::flags::{Comparison, compare};
use super::planner::{SolverRecord, plan_with};
use super::problem::Problem;
use super::result::{PlannedDevice, impedance_devices, planned_drive_devices};
use super::robust::{DesignComparison, PlanOnPopulation, PopulationSummary, SubjectOutcome, summarize};
use super::spec::Spec;
use crate::cohort::{BodySize, MomentArmSpread, Population, Source};
use crate::dof::Vec50;
use crate::error::{Error, Result};
use crate::model::Model;
use crate::progress::Progress;

/// What `design` or `evaluate` made of a spec: the devices with their magnitudes, the comparisons, and what
/// the reports say about how the plan was found.
#[derive(Debug, Clone)]
pub struct PlanRun {
    /// `design` or `evaluate`.
    pub command: &'static str,
    /// Devices and their planned (or given) magnitudes and reductions.
    pub devices: Vec<PlannedDevice>,
    /// Impedance magnitudes, in the order of the problem's variables.
    pub x: Vec<f64>,
    /// Drive scale factors 1 − r_j.
    pub scale: Vec50,
    /// The comparison with the bare limb (and the devices switched off), with its tiered flags.
    pub comparison: Comparison,
    /// The solver record of a design.
    pub solver: Option<SolverRecord>,
    /// One paragraph on how a design was found.
    pub solver_summary: Option<String>,
    /// What the user must know first (solver statuses, limits broken, devices sharing a DOF, a robust
    /// design's recommendation).
    pub warnings: Vec<String>,
    /// A robust design: the nominal and robust designs on a held-out population.
    pub robust: Option<DesignComparison>,
}

/// Whether every device of a problem is given (`value` on every impedance variable, `reductions` on every
/// drive device): what `evaluate` needs, and what `population SPEC` evaluates as given rather than designs.
///
/// ```
/// use tremorplan::plan::{Problem, Spec, run::fully_given};
/// let model = tremorplan::Model::embedded_default().unwrap();
/// let spec = Spec::parse("[[device]]\nkind = \"damping\"\ndof = \"WFE\"\nmax = 0.2\n", "a.toml".as_ref()).unwrap();
/// assert!(!fully_given(&Problem::nominal(&spec, &model).unwrap()));
/// ```
pub fn fully_given(problem: &Problem) -> bool {
    problem.vars.iter().all(|v| v.value.is_some())
        && problem
            .spec
            .devices
            .iter()
            .filter_map(|d| d.drive())
            .all(|dr| !dr.reductions.is_empty())
}

/// `tremorplan design`: plans every device of `spec` on `model`. A robust spec is also compared with its
/// nominal design on a held-out population, and a warning comes first when that comparison recommends the
/// nominal design or neither.
///
/// ```
/// use tremorplan::plan::{Spec, run::design};
/// let model = tremorplan::Model::embedded_default().unwrap();
/// let spec = Spec::parse("[scenario]\npostures = [1]\nfrequencies = [6.0]\n[[device]]\nkind = \"damping\"\ndof = \"WFE\"\nmax = 0.2\n",
///     "doc.toml".as_ref()).unwrap();
/// let run = design(&spec, &model, &tremorplan::progress::Silent).unwrap();
/// assert_eq!(run.command, "design");
/// assert!(run.comparison.vs_bare_limb.tremor_after < run.comparison.vs_bare_limb.tremor_before);
/// ```
pub fn design(spec: &Spec, model: &Model, progress: &dyn Progress) -> Result<PlanRun> {
    let problem = Problem::new(spec, model)?;
    let plan = plan_with(&problem, progress)?;
    let nominal = Problem::nominal(spec, model)?;
    let robust = match &spec.population {
        Some(p) if problem.is_population() => Some(robust_comparison(&problem, &nominal, &plan, p, progress)?),
        _ => None,
    };
    let mut warnings = plan.warnings;
    if let Some(r) = &robust {
        let robust_label = &r.designs[r.designs.len() - 1].label;
        match r.recommendation.design {
            Some(k) if k == r.designs.len() - 1 => {}
            Some(k) => warnings.insert(
                0,
                format!(
                    "by the stated rule, on held-out patients the {} is recommended ({}), not the {robust_label} this plan holds; see report.md",
                    r.designs[k].label, r.designs[k].devices
                ),
            ),
            None => warnings.insert(
                0,
                format!(
                    "neither design lowers tremor for more than half of the held-out patients: no device is recommended ({})",
                    r.recommendation.reason
                ),
            ),
        }
    }
    Ok(PlanRun {
        command: "design",
        devices: plan.devices,
        x: plan.x,
        scale: plan.scale,
        comparison: plan.comparison,
        solver: Some(plan.solver),
        solver_summary: Some(plan.summary),
        warnings,
        robust,
    })
}

/// The nominal design (the same spec on the nominal model) and the robust one, on a held-out population.
fn robust_comparison(
    problem: &Problem,
    nominal: &Problem,
    plan: &super::Plan,
    population: &Population,
    progress: &dyn Progress,
) -> Result<DesignComparison> {
    use super::robust::{compare_designs, held_out};
    let nominal_plan = plan_with(nominal, progress)?;
    let words = |devices: &[PlannedDevice]| {
        devices
            .iter()
            .map(|d| format!("{}: {}", d.name, d.describe()))
            .collect::<Vec<_>>()
            .join("; ")
    };
    let designs = vec![
        (
            "nominal design".to_string(),
            nominal_plan.x.clone(),
            nominal_plan.scale,
            words(&nominal_plan.devices),
        ),
        (
            format!("robust design ({})", problem.aggregate().short()),
            plan.x.clone(),
            plan.scale,
            words(&plan.devices),
        ),
    ];
    compare_designs(problem, nominal, &designs, &held_out(population))
}

/// `tremorplan evaluate`: the devices of `spec` as given (every impedance variable's `value`, every drive
/// device's `reductions`), compared with the bare limb; hand-given reductions that break a limit are warned
/// about.
///
/// ```
/// use tremorplan::plan::{Spec, run::evaluate};
/// let model = tremorplan::Model::embedded_default().unwrap();
/// let text = "[scenario]\npostures = [1]\nfrequencies = [6.0]\n[[device]]\nkind = \"damping\"\ndof = \"WFE\"\nmax = 0.2\n";
/// let spec = Spec::parse(text, "doc.toml".as_ref()).unwrap();
/// let e = evaluate(&spec, &model).unwrap_err().to_string();
/// assert!(e.contains("needs `value`"), "{e}");
/// let spec = Spec::parse(&text.replace("max = 0.2", "max = 0.2\nvalue = 0.1"), "doc.toml".as_ref()).unwrap();
/// assert_eq!(evaluate(&spec, &model).unwrap().x, [0.1]);
/// ```
pub fn evaluate(spec: &Spec, model: &Model) -> Result<PlanRun> {
    let problem = Problem::nominal(spec, model)?;
    let mut x = Vec::new();
    for v in &problem.vars {
        let d = &spec.devices[v.device];
        match v.value {
            Some(value) => x.push(value),
            None => {
                return Err(Error::Invalid {
                    location: d.location.clone(),
                    message: format!(
                        "`evaluate` needs `value` on every device variable; {} has none for its {} (give `value`, a fixed number, or `{{ min, max, value }}`)",
                        d.name, v.name
                    ),
                });
            }
        }
    }
    for d in &spec.devices {
        if let Some(dr) = d.drive() {
            if dr.reductions.is_empty() {
                return Err(Error::Invalid {
                    location: d.location.clone(),
                    message: format!(
                        "`evaluate` needs `reductions` on every drive-reduction device; {} has none",
                        d.name
                    ),
                });
            }
        }
    }
    let scale = spec.hand_given_scale();
    let comparison = compare(&problem, &x, &scale)?;
    let mut warnings = problem.shared_dofs();
    // Hand-given reductions are not checked by an optimizer: report the limits they break.
    if spec.devices.iter().any(|d| d.drive().is_some()) {
        let dp = super::drive_design::DriveProblem::new(&problem, &x)?;
        let r: Vec<f64> = dp.vars.iter().map(|v| 1.0 - scale[v.muscle]).collect();
        warnings.extend(dp.violations(&r).into_iter().map(|l| format!("limit exceeded: {l}")));
    }
    let mut devices = impedance_devices(&problem, &x);
    devices.extend(planned_drive_devices(&problem, &scale));
    Ok(PlanRun {
        command: "evaluate",
        devices,
        x,
        scale,
        comparison,
        solver: None,
        solver_summary: None,
        warnings,
        robust: None,
    })
}

/// The population `tremorplan population` samples for a spec: `subjects` from `seed`, the variation
/// `sources`, body size around a patient model or the general population, how the moment-arms source draws
/// (`--moment-arm-spread`), and (an inferred drive) the drive drawn within the spec's intervals.
///
/// ```
/// use tremorplan::cohort::{BodySize, MomentArmSpread, Source};
/// let spec = tremorplan::plan::Spec::parse("", "a.toml".as_ref()).unwrap();
/// let p = tremorplan::plan::run::population_for(&spec, 100, 7, Source::ALL.to_vec(), BodySize::Patient, MomentArmSpread::Assumed);
/// assert_eq!((p.subjects, p.seed, p.moment_arm_spread), (100, 7, MomentArmSpread::Assumed));
/// ```
pub fn population_for(
    spec: &Spec,
    subjects: usize,
    seed: u64,
    sources: Vec<Source>,
    body_size: BodySize,
    moment_arm_spread: MomentArmSpread,
) -> Population {
    Population {
        subjects,
        seed,
        sources,
        drive_intervals: None,
        body_size,
        moment_arm_spread,
    }
    .with_drive_intervals(spec.scenario.drive.intervals())
}

/// A plan on a population: every subject's outcome, their summary, and the nominal model's change of the
/// objective's tremor amplitude (relative) against the bare limb.
#[derive(Debug, Clone)]
pub struct PopulationRun {
    /// Every subject's outcome, in subject order.
    pub outcomes: Vec<SubjectOutcome>,
    /// Quantiles, probabilities of benefit and of rises.
    pub summary: PopulationSummary,
    /// The nominal model's relative change of the objective's tremor amplitude against the bare limb.
    pub nominal_change: f64,
}

/// Evaluates the plan `(x, scale)` on `population`, on the nominal view of the spec (`Problem::nominal`), as
/// `tremorplan population` does. The population is validated against its memory bound first.
///
/// ```
/// use tremorplan::cohort::{BodySize, Source};
/// use tremorplan::plan::{Spec, run};
/// let model = tremorplan::Model::embedded_default().unwrap();
/// let spec = Spec::parse("[scenario]\npostures = [1]\nfrequencies = [6.0]\n[[device]]\nkind = \"damping\"\ndof = \"WFE\"\nmax = 0.2\nvalue = 0.1\n",
///     "doc.toml".as_ref()).unwrap();
/// let plan = run::evaluate(&spec, &model).unwrap();
/// let population = run::population_for(&spec, 20, 1, Source::ALL.to_vec(), BodySize::Patient, Default::default());
/// let problem = tremorplan::plan::Problem::nominal(&spec, &model).unwrap();
/// let r = run::on_population(&problem, &plan.x, &plan.scale, &population, &tremorplan::progress::Silent).unwrap();
/// assert_eq!(r.outcomes.len(), 20);
/// ```
pub fn on_population(
    nominal: &Problem,
    x: &[f64],
    scale: &Vec50,
    population: &Population,
    progress: &dyn Progress,
) -> Result<PopulationRun> {
    population.validate(super::robust::bytes_per_subject(nominal))?;
    let comparison = compare(nominal, x, scale)?;
    let on = PlanOnPopulation::new(nominal, x, scale)?;
    let outcomes = on.evaluate(population, progress)?;
    let summary = summarize(nominal, population, &outcomes)?;
    Ok(PopulationRun {
        outcomes,
        summary,
        nominal_change: comparison.vs_bare_limb.tremor_change_pct / 100.0,
    })
}
