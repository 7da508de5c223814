//! `tremorplan population`: a plan evaluated on a sampled population of plausible patients.

use std::path::{Path, PathBuf};

use clap::Args;

use super::args::ModelArg;
use super::{Console, Outcome};
use crate::dof::Vec50;
use crate::error::{Error, Location, Result};
use crate::output::OutputDir;
use crate::plan::population::{summarize, PlanOnPopulation};
use crate::plan::{impedance_devices, PlannedDevice, Problem, Spec};
use crate::population::{Population, Source};
use crate::report::plan::sha256_hex;
use crate::report::population::{write_population, PopulationOutputs};
use crate::report::Provenance;

/// `population SPEC.toml|PLAN.json [--subjects N] [--seed S] [--sources LIST] [--out DIR]`.
#[derive(Debug, Args)]
pub struct PopulationArgs {
    /// A spec (designed first, or evaluated as given when every device has its `value` or `reductions`), or the
    /// plan.json a `design` or `evaluate` run wrote.
    plan: PathBuf,
    #[command(flatten)]
    model: ModelArg,
    /// Number of subjects.
    #[arg(long, default_value_t = 1000)]
    subjects: usize,
    /// Seed of the population.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Variation sources, comma-separated, or `all`: time-constants, body-size, co-contraction, moment-arms,
    /// peak-forces, impedance, drive.
    #[arg(long, default_value = "all")]
    sources: String,
    /// Write population.json, population.md and the SVGs into the folder DIR (built beside it, renamed into
    /// place when complete).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// A plan to evaluate: impedance magnitudes, drive scale factors, devices, and where it came from.
struct PlanInput {
    x: Vec<f64>,
    scale: Vec50,
    devices: Vec<PlannedDevice>,
    source: String,
}

fn is_fixed(problem: &Problem) -> bool {
    problem.vars.iter().all(|v| v.value.is_some())
        && problem
            .spec
            .devices
            .iter()
            .filter_map(|d| d.drive())
            .all(|dr| !dr.reductions.is_empty())
}

fn plan_spec(problem: &Problem, console: &mut Console) -> Result<PlanInput> {
    let path = problem.spec.path.display().to_string();
    if is_fixed(problem) {
        let x: Vec<f64> = problem.vars.iter().map(|v| v.value.unwrap_or(0.0)).collect();
        let scale = crate::plan::drive::hand_given_scale(problem.spec);
        let mut devices = impedance_devices(problem, &x);
        devices.extend(crate::plan::drive::planned_drive_devices(problem, &scale));
        return Ok(PlanInput {
            x,
            scale,
            devices,
            source: format!("{path}, evaluated as given"),
        });
    }
    let bar = console.progress();
    let plan = crate::plan::planner::plan_with(problem, &bar)?;
    for w in &plan.warnings {
        console.note(&format!("WARNING: {w}"));
    }
    Ok(PlanInput {
        x: plan.x,
        scale: plan.scale,
        devices: plan.devices,
        source: format!("{path}, designed on the nominal model"),
    })
}

/// The spec a plan.json names: as recorded, else relative to the plan's folder's parent (where `design` ran).
fn spec_of_plan(plan_path: &Path, json: &serde_json::Value) -> Result<(PathBuf, String)> {
    let bad = |m: &str| Error::Invalid {
        location: Location::file(plan_path.display().to_string()),
        message: format!("not a tremorplan plan.json: {m}"),
    };
    let spec = json
        .get("spec")
        .and_then(|s| s.as_array())
        .ok_or_else(|| bad("no `spec` entry"))?;
    let (Some(p), Some(sha)) = (
        spec.first().and_then(|v| v.as_str()),
        spec.get(1).and_then(|v| v.as_str()),
    ) else {
        return Err(bad("`spec` is not [path, sha256]"));
    };
    let recorded = PathBuf::from(p);
    let candidates = [
        recorded.clone(),
        plan_path
            .parent()
            .and_then(Path::parent)
            .map(|d| d.join(&recorded))
            .unwrap_or_default(),
    ];
    let found = candidates
        .into_iter()
        .find(|c| c.is_file())
        .ok_or_else(|| Error::Invalid {
            location: Location::file(plan_path.display().to_string()),
            message: format!("the plan's spec `{p}` is not found (as recorded, or beside the plan's folder)"),
        })?;
    Ok((found, sha.to_string()))
}

/// The magnitudes and reductions a plan.json records, matched to the spec's devices by name.
fn read_plan(problem: &Problem, plan_path: &Path, json: &serde_json::Value) -> Result<PlanInput> {
    let bad = |m: String| Error::Invalid {
        location: Location::file(plan_path.display().to_string()),
        message: m,
    };
    let devices = json
        .get("devices")
        .and_then(|d| d.as_array())
        .ok_or_else(|| bad("no `devices` list".into()))?;
    let find = |name: &str| {
        devices
            .iter()
            .find(|d| d.get("name").and_then(|n| n.as_str()) == Some(name))
    };
    let mut x = Vec::with_capacity(problem.vars.len());
    for v in &problem.vars {
        let name = &problem.spec.devices[v.device].name;
        let value = find(name)
            .and_then(|d| {
                d.get("variables")?
                    .as_array()?
                    .iter()
                    .find(|u| u.get("name").and_then(|n| n.as_str()) == Some(v.name))
            })
            .and_then(|u| u.get("value")?.as_f64())
            .ok_or_else(|| bad(format!("device `{name}` has no planned `{}`", v.name)))?;
        if !(v.min..=v.max).contains(&value) {
            return Err(bad(format!(
                "device `{name}`: {} = {value} is outside [{}, {}]",
                v.name, v.min, v.max
            )));
        }
        x.push(value);
    }
    let mut scale = Vec50::repeat(1.0);
    for d in problem.spec.devices.iter().filter(|d| d.drive().is_some()) {
        let rec = find(&d.name).ok_or_else(|| bad(format!("drive device `{}` is not in the plan", d.name)))?;
        for r in rec.get("reductions").and_then(|r| r.as_array()).into_iter().flatten() {
            let muscle = r.get("muscle").and_then(|m| m.as_str()).unwrap_or("");
            let j = crate::dof::muscle_index(muscle, Some(Location::file(plan_path.display().to_string())))?;
            let red = r.get("reduction").and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
            if !(0.0..=1.0).contains(&red) {
                return Err(bad(format!("{muscle}: reduction {red} is not a fraction in [0, 1]")));
            }
            scale[j] *= 1.0 - red;
        }
    }
    let mut planned = impedance_devices(problem, &x);
    planned.extend(crate::plan::drive::planned_drive_devices(problem, &scale));
    Ok(PlanInput {
        x,
        scale,
        devices: planned,
        source: format!("{} (on {})", plan_path.display(), problem.spec.path.display()),
    })
}

pub fn run(args: PopulationArgs, console: &mut Console) -> Result<Outcome> {
    let model = args.model.load()?;
    let population = Population {
        subjects: args.subjects,
        seed: args.seed,
        sources: Source::parse_list(&args.sources)?,
        drive_intervals: None,
    };
    let is_json = args.plan.extension().is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let (spec_path, plan_json) = if is_json {
        let text = std::fs::read_to_string(&args.plan).map_err(|e| Error::io(&args.plan, e))?;
        let json: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Invalid {
            location: Location::at(args.plan.display().to_string(), e.line(), e.column()),
            message: format!("not JSON: {e}"),
        })?;
        let (spec, sha) = spec_of_plan(&args.plan, &json)?;
        (spec, Some((json, sha)))
    } else {
        (args.plan.clone(), None)
    };
    let spec = Spec::load(&spec_path)?;
    // An inferred drive: the `drive` source draws within its intervals.
    let population = population.with_drive_intervals(spec.scenario.drive.intervals());
    if let Some((_, sha)) = &plan_json {
        if sha256_hex(spec.text.as_bytes()) != *sha {
            return Err(Error::Invalid {
                location: Location::file(spec_path.display().to_string()),
                message: format!(
                    "the spec changed since {} was written (SHA-256 differs): design it again",
                    args.plan.display()
                ),
            });
        }
    }
    let problem = Problem::new(&spec, &model)?;
    // A robust spec is designed over its [population]; every plan is evaluated on the nominal view.
    let nominal_problem = Problem::nominal(&spec, &model)?;
    population.validate(crate::plan::population::bytes_per_subject(&nominal_problem))?;
    let mut folder = args
        .out
        .as_deref()
        .map(|d| OutputDir::create(d, "population"))
        .transpose()?;
    let input = match &plan_json {
        Some((json, _)) => read_plan(&problem, &args.plan, json)?,
        None => plan_spec(&problem, console)?,
    };
    let nominal = crate::plan::compare(
        &nominal_problem,
        &vec![0.0; input.x.len()],
        &Problem::no_reduction(),
        &input.x,
        &input.scale,
    )?;
    let on = PlanOnPopulation::new(&nominal_problem, &input.x, &input.scale)?;
    let bar = console.progress();
    let started = std::time::Instant::now();
    let outcomes = on.evaluate(&population, &bar)?;
    let elapsed = started.elapsed();
    let summary = summarize(&nominal_problem, &population, &outcomes)?;
    let outputs = PopulationOutputs {
        provenance: Provenance::of(&model),
        plan_source: input.source.clone(),
        devices: &input.devices,
        nominal_change: nominal.objective_change_pct / 100.0,
        summary: &summary,
        outcomes: &outcomes,
    };
    console.note(&format!(
        "evaluated {} subjects × {} cases in {:.2} s",
        population.subjects,
        nominal_problem.cases.len(),
        elapsed.as_secs_f64()
    ));
    let mut text = summary_text(&outputs);
    if let Some(folder) = &mut folder {
        write_population(folder, &outputs)?;
    }
    if let Some(folder) = folder {
        text.push_str(&folder.commit_and_describe()?);
    }
    console.print(&text)?;
    Ok(Outcome::Ok)
}

fn summary_text(o: &PopulationOutputs) -> String {
    let s = o.summary;
    let q = |k: usize| format!("{:+.1} %", 100.0 * s.change[k].value);
    let mut text = format!(
        "plan: {}\nnominal model: objective {:+.1} %\npopulation of {} (seed {}): objective falls for {:.1} % ± {:.1}; change 5 % {}, median {}, 95 % {}\n",
        o.plan_source,
        100.0 * o.nominal_change,
        s.subjects,
        s.seed,
        100.0 * s.benefit.p,
        100.0 * s.benefit.se,
        q(0),
        q(1),
        q(2)
    );
    let dofs_too = s.outputs.len() != s.dofs.len();
    for r in s.outputs.iter().chain(s.dofs.iter().filter(|_| dofs_too)) {
        if r.rise.p > 0.0 {
            text.push_str(&format!(
                "  {} rises > {:.0} % for {:.1} % of subjects\n",
                r.label,
                100.0 * s.threshold,
                100.0 * r.rise.p
            ));
        }
    }
    text
}
