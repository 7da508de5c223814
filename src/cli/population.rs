//! `tremorplan population`: a plan evaluated on a sampled population of plausible patients.

use std::path::{Path, PathBuf};

use clap::Args;

use super::{Console, Outcome};
use crate::cohort::Source;
use crate::dof::Vec50;
use crate::error::{Error, Location, Result};
use crate::output::OutputDir;
use crate::plan::{PlannedDevice, Problem, Spec, impedance_devices};
use crate::report::Provenance;
use crate::report::plan::sha256_hex;
use crate::report::population::{PopulationOutputs, write_population};

/// `population SPEC.toml|PLAN.json [--subjects N] [--seed S] [--sources LIST] [--out DIR]`.
#[derive(Debug, Args)]
pub struct PopulationArgs {
    /// A spec (designed first, or evaluated as given when every device has its `value` or `reductions`), or the
    /// plan.json a `design` or `evaluate` run wrote.
    plan: PathBuf,
    /// Model: a model directory, or an embedded model name. A PLAN.json is evaluated on the model it was made
    /// on (recorded in it) when this is not given; a different model is refused unless --other-model is given.
    /// A spec is evaluated on `baker2025` by default.
    #[arg(long, value_name = "DIR|NAME")]
    model: Option<String>,
    /// Evaluate a PLAN.json on the --model given although it is not the model the plan was made on.
    #[arg(long)]
    other_model: bool,
    /// Body size around a patient model: `patient` (default: people like this patient, see data/SOURCES.md)
    /// or `general` (the US adult population, both sexes). Other models always use `general`.
    #[arg(long, value_name = "patient|general", default_value = "patient")]
    body_size: String,
    /// How the moment-arms source draws: `fitted` (default: every moment arm + its standard uncertainty × a
    /// standard-normal draw, from the surface's error bars, sourced from the fit's residuals; on a model
    /// without error bars, `assumed`) or `assumed` (each muscle's moment arms × log-normal, SD 10 %).
    #[arg(long, value_name = "fitted|assumed", default_value = "fitted")]
    moment_arm_spread: String,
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

fn plan_spec(problem: &Problem, console: &mut Console) -> Result<PlanInput> {
    let path = problem.spec.path.display().to_string();
    if crate::plan::run::fully_given(problem) {
        let x: Vec<f64> = problem.vars.iter().map(|v| v.value.unwrap_or(0.0)).collect();
        let scale = problem.spec.hand_given_scale();
        let mut devices = impedance_devices(problem, &x);
        devices.extend(crate::plan::result::planned_drive_devices(problem, &scale));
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

/// A plan.json's spec: parsed from the text it records (so the plan can be re-evaluated from any folder), with
/// the drive file it records; a spec or drive file still on disk that differs from what the plan was made
/// with is refused. A plan.json without the texts (written before they were recorded) falls back to the files,
/// as recorded or beside the plan's folder.
fn spec_of_plan(plan_path: &Path, json: &serde_json::Value, console: &mut Console) -> Result<Spec> {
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
    let text_field = |key: &str| json.get(key).and_then(|v| v.as_str());
    let changed = |what: &str, path: &Path| Error::Invalid {
        location: Location::file(path.display().to_string()),
        message: format!(
            "the {what} changed since {} was written (SHA-256 differs): the plan was made with the old one; design it again, or restore the file",
            plan_path.display()
        ),
    };
    let drive = json.get("drive_file").filter(|d| !d.is_null());
    if let Some(d) = drive {
        let path = d.get("path_absolute").and_then(|v| v.as_str()).map(PathBuf::from);
        let sha = d.get("sha256").and_then(|v| v.as_str());
        if let (Some(path), Some(sha)) = (&path, sha) {
            if let Ok(bytes) = std::fs::read(path) {
                if sha256_hex(&bytes) != sha {
                    return Err(changed("drive file", path));
                }
            }
        }
    }
    match (text_field("spec_text"), text_field("spec_path_absolute")) {
        (Some(text), Some(abs)) => {
            let abs = PathBuf::from(abs);
            if sha256_hex(text.as_bytes()) != sha {
                return Err(bad("its spec_text does not match its spec's SHA-256"));
            }
            if let Ok(on_disk) = std::fs::read_to_string(&abs) {
                let on_disk = on_disk.strip_prefix('\u{feff}').unwrap_or(&on_disk);
                if sha256_hex(on_disk.as_bytes()) != sha {
                    return Err(changed("spec", &abs));
                }
            } else {
                console.note(&format!(
                    "the plan's spec {} is not on disk: using the copy in {}",
                    abs.display(),
                    plan_path.display()
                ));
            }
            let drive_text = drive.and_then(|d| d.get("text")).and_then(|t| t.as_str());
            Spec::parse_with_files(text, &abs, &|path: &Path| match drive_text {
                Some(t) => Ok(t.to_string()),
                None => std::fs::read_to_string(path).map_err(|e| Error::io(path, e)),
            })
        }
        _ => {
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
            let spec = Spec::load(&found)?;
            if sha256_hex(spec.text.as_bytes()) != sha {
                return Err(changed("spec", &found));
            }
            Ok(spec)
        }
    }
}

/// The model a plan.json was made on, as it records it: (where to load it, its SHA-256, its name).
fn model_of_plan(plan_path: &Path, json: &serde_json::Value) -> Result<(Option<String>, String, String)> {
    let provenance = json.get("provenance");
    let field = |key: &str| provenance.and_then(|p| p.get(key)).and_then(|v| v.as_str());
    let (Some(sha), Some(name)) = (field("model_sha256"), field("model")) else {
        return Err(Error::Invalid {
            location: Location::file(plan_path.display().to_string()),
            message: "not a tremorplan plan.json: no provenance.model_sha256".into(),
        });
    };
    let location = json
        .get("model_location")
        .and_then(|v| v.as_str())
        .map(String::from)
        .or_else(|| field("model_source").map(String::from));
    Ok((location, sha.to_string(), name.to_string()))
}

/// Loads the model a population run evaluates on: a spec's `--model` (default `baker2025`); for a plan.json
/// the model it was made on, or `--model` if it is that model (same content hash), or any `--model` with
/// `--other-model`. Returns the model and how it was chosen, in words.
fn choose_model(args: &PopulationArgs, plan: Option<(&Path, &serde_json::Value)>) -> Result<(crate::Model, String)> {
    let Some((plan_path, json)) = plan else {
        let name = args
            .model
            .clone()
            .unwrap_or_else(|| crate::model::DEFAULT_MODEL.to_string());
        let model = crate::Model::load(&name)?;
        let words = format!("`{}` ({})", model.name, model.source.label());
        return Ok((model, words));
    };
    let (location, sha, name) = model_of_plan(plan_path, json)?;
    let recorded = format!(
        "`{name}` ({}, content sha256 {})",
        location.as_deref().unwrap_or("location not recorded"),
        &sha[..sha.len().min(12)]
    );
    match &args.model {
        Some(given) => {
            let model = crate::Model::load(given)?;
            if model.content_hash == sha {
                let words = format!(
                    "`{}` ({}), the model the plan was made on",
                    model.name,
                    model.source.label()
                );
                Ok((model, words))
            } else if args.other_model {
                let words = format!(
                    "`{}` ({}), NOT the model the plan was made on ({recorded}): evaluated there on request (--other-model)",
                    model.name,
                    model.source.label()
                );
                Ok((model, words))
            } else {
                Err(Error::usage(
                    "--model",
                    format!(
                        "{given} is not the model {} was made on ({recorded}); leave --model out to use the plan's own model, or add --other-model to evaluate the plan on {given} anyway",
                        plan_path.display()
                    ),
                ))
            }
        }
        None => {
            let missing = || Error::Invalid {
                location: Location::file(plan_path.display().to_string()),
                message: format!(
                    "the plan was made on model {recorded}, which is not found there any more: pass it with --model"
                ),
            };
            let location = location.ok_or_else(missing)?;
            let model = match location.strip_prefix("embedded:") {
                Some(embedded) => crate::Model::embedded(embedded)?,
                None if Path::new(&location).is_dir() => crate::Model::from_dir(&location)?,
                None => return Err(missing()),
            };
            if model.content_hash != sha {
                return Err(Error::Invalid {
                    location: Location::file(plan_path.display().to_string()),
                    message: format!(
                        "the plan was made on model {recorded}; {location} has changed since (its content sha256 is {}): pass the plan's model with --model",
                        &model.content_hash[..12]
                    ),
                });
            }
            let words = format!(
                "`{}` ({}), the model the plan was made on",
                model.name,
                model.source.label()
            );
            Ok((model, words))
        }
    }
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
    planned.extend(crate::plan::result::planned_drive_devices(problem, &scale));
    Ok(PlanInput {
        x,
        scale,
        devices: planned,
        source: format!("{} (on {})", plan_path.display(), problem.spec.path.display()),
    })
}

pub fn run(args: PopulationArgs, console: &mut Console) -> Result<Outcome> {
    let body_size = crate::cohort::BodySize::parse(&args.body_size)?;
    let sources = Source::parse_list(&args.sources)?;
    let is_json = args.plan.extension().is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let plan_json = if is_json {
        let text = std::fs::read_to_string(&args.plan).map_err(|e| Error::io(&args.plan, e))?;
        let json: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Invalid {
            location: Location::at(args.plan.display().to_string(), e.line(), e.column()),
            message: format!("not JSON: {e}"),
        })?;
        Some(json)
    } else {
        if args.other_model {
            return Err(Error::usage(
                "--other-model",
                "applies to a PLAN.json (a spec is designed on the --model given)",
            ));
        }
        None
    };
    let (model, model_words) = choose_model(&args, plan_json.as_ref().map(|j| (args.plan.as_path(), j)))?;
    let spec = match &plan_json {
        Some(json) => spec_of_plan(&args.plan, json, console)?,
        None => Spec::load(&args.plan)?,
    };
    // An inferred drive: the `drive` source draws within its intervals.
    let spread = crate::cohort::MomentArmSpread::parse(&args.moment_arm_spread)?;
    let population = crate::plan::run::population_for(&spec, args.subjects, args.seed, sources, body_size, spread);
    let problem = Problem::new(&spec, &model)?;
    // A robust spec is designed over its [population]; every plan is evaluated on the nominal view.
    let nominal_problem = Problem::nominal(&spec, &model)?;
    population.validate(crate::plan::robust::bytes_per_subject(&nominal_problem))?;
    let mut folder = args
        .out
        .as_deref()
        .map(|d| OutputDir::create(d, "population"))
        .transpose()?;
    let input = match &plan_json {
        Some(json) => read_plan(&problem, &args.plan, json)?,
        None => plan_spec(&problem, console)?,
    };
    let bar = console.progress();
    let started = std::time::Instant::now();
    let run = crate::plan::run::on_population(&nominal_problem, &input.x, &input.scale, &population, &bar)?;
    let elapsed = started.elapsed();
    let outputs = PopulationOutputs {
        provenance: Provenance::of(&model),
        plan_source: input.source.clone(),
        model_words,
        devices: &input.devices,
        nominal_change: run.nominal_change,
        summary: &run.summary,
        outcomes: &run.outcomes,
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
        // plan.html: the plan on the nominal model, then the population.
        crate::report::plan::write_population_page(folder, &nominal_problem, &input.x, &input.scale, &outputs)?;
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
        "plan: {}\nmodel: {}\nnominal model: tremor amplitude {:+.1} % against the bare limb\npopulation of {} (seed {}): tremor falls for {} of subjects; change of RMS amplitude 5 % {}, median {}, 95 % {}\n",
        o.plan_source,
        o.model_words,
        100.0 * o.nominal_change,
        s.subjects,
        s.seed,
        s.benefit.text(),
        q(0),
        q(1),
        q(2)
    );
    if let (Some(c), Some(b)) = (&s.carrying_change, &s.benefit_vs_worn_inactive) {
        text.push_str(&format!(
            "  carrying the devices switched off: median {:+.1} %; against them switched off the plan helps {}\n",
            100.0 * c[1].value,
            b.text()
        ));
    }
    let dofs_too = s.outputs.len() != s.dofs.len();
    for r in s.outputs.iter().chain(s.dofs.iter().filter(|_| dofs_too)) {
        if r.rise.p > 0.0 {
            text.push_str(&format!(
                "  {} rises (RMS amplitude > {:.0} %, the plans' flag rule) for {} of subjects\n",
                r.label,
                100.0 * s.threshold,
                r.rise.text()
            ));
        }
        if let Some(c) = r.carrying_rise.filter(|c| c.p > 0.0) {
            text.push_str(&format!(
                "  {} rises from carrying the devices switched off for {} of subjects\n",
                r.label,
                c.text()
            ));
        }
    }
    text
}
