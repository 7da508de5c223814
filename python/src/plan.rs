//! `tremorplan.Spec`, `design`, `evaluate` and `population`: intervention specs, their plans and plans on
//! sampled populations (the CLI's `design`, `evaluate` and `population`, without their console).
//!
//! A [`PySpec`] is the spec's text, the path that names it in messages (and anchors its relative paths), and
//! the files it names given in memory (a drive.csv). A [`PyPlan`] holds its spec, its model and the library's
//! [`PlanRun`]; plan.json, the report and the heatmaps are the CLI's own writers'. Objects pickle by what
//! rebuilds them: a spec by its text and files, a plan by its spec and model (unpickling runs the design or
//! evaluation again: deterministic, the same numbers), a population by its plan and settings.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::PyTuple;
use tremorplan::Model;
use tremorplan::cohort::{BodySize, MomentArmSpread, Source};
use tremorplan::error::Error;
use tremorplan::output::OutputDir;
use tremorplan::plan::run::{self, PlanRun, PopulationRun};
use tremorplan::plan::{Problem, Spec};
use tremorplan::progress::Silent;
use tremorplan::report::Provenance;
use tremorplan::report::plan::{PlanOutputs, plan_json, write_plan, write_population_page};
use tremorplan::report::population::{PopulationOutputs, population_json, write_population};

use crate::model::PyModel;
use crate::{to_py, usage};

/// A parsed spec and what it was parsed from.
pub struct SpecData {
    /// The checked spec.
    pub spec: Spec,
    /// The files given in memory: (path as the spec names it, text).
    pub files: Vec<(String, String)>,
    /// The drive file's text, when it came from `files`.
    pub drive_text: Option<String>,
}

/// The path a spec names relative to its folder, as the parser resolves it.
fn resolved(spec_path: &Path, name: &str) -> PathBuf {
    let p = Path::new(name);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        spec_path.parent().unwrap_or(Path::new("")).join(p)
    }
}

fn parse(text: &str, path: &Path, files: Vec<(String, String)>) -> tremorplan::Result<SpecData> {
    let lookup = |p: &Path| {
        files
            .iter()
            .find(|(name, _)| resolved(path, name) == p || Path::new(name) == p)
            .map(|(_, text)| text.clone())
    };
    let spec = Spec::parse_with_files(text, path, &|p: &Path| match lookup(p) {
        Some(t) => Ok(t),
        None => std::fs::read_to_string(p).map_err(|e| Error::io(p, e)),
    })?;
    let drive_text = spec.scenario.drive.file().and_then(lookup);
    Ok(SpecData {
        spec,
        files,
        drive_text,
    })
}

/// Refuses what a dict of JSON values cannot hold as TOML had it: a non-finite number, a date or time.
fn json_ready(value: &toml::Value) -> PyResult<()> {
    match value {
        toml::Value::Float(f) if !f.is_finite() => Err(usage(
            "spec",
            format!("holds the number {f}, which has no JSON (and so no dict) form"),
        )),
        toml::Value::Datetime(d) => Err(usage(
            "spec",
            format!("holds the date or time {d}, which has no JSON (and so no dict) form"),
        )),
        toml::Value::Array(items) => items.iter().try_for_each(json_ready),
        toml::Value::Table(t) => t.values().try_for_each(json_ready),
        _ => Ok(()),
    }
}

/// An intervention spec: the scenario, objective, devices, budgets, flag thresholds and solver settings of
/// `tremorplan design` (every key in interventions/README.md), checked as the CLI checks it: an error names
/// the line and column of the spec's text.
#[pyclass(module = "tremorplan", name = "_Spec", frozen)]
pub struct PySpec {
    /// The spec.
    pub data: Arc<SpecData>,
}

/// Rebuilds a pickled spec.
#[pyfunction]
#[pyo3(name = "_spec_from_state")]
pub fn spec_from_state(py: Python<'_>, text: String, path: PathBuf, files: Vec<(String, String)>) -> PyResult<PySpec> {
    PySpec::from_toml(py, text, path, files)
}

#[pymethods]
impl PySpec {
    /// Parses spec text (TOML). `path` names it in messages and anchors the relative paths it names;
    /// `files` gives files it names (a `drive_file`) in memory, as (name as the spec gives it, text) pairs.
    #[staticmethod]
    #[pyo3(name = "_from_toml")]
    fn from_toml(py: Python<'_>, text: String, path: PathBuf, files: Vec<(String, String)>) -> PyResult<PySpec> {
        let data = py.detach(|| parse(&text, &path, files)).map_err(to_py)?;
        Ok(PySpec { data: Arc::new(data) })
    }

    /// Reads and parses a spec file (`files` as for `from_toml`).
    #[staticmethod]
    #[pyo3(name = "_load")]
    fn load(py: Python<'_>, path: PathBuf, files: Vec<(String, String)>) -> PyResult<PySpec> {
        let text = std::fs::read_to_string(&path).map_err(|e| to_py(Error::io(&path, e)))?;
        Self::from_toml(py, text, path, files)
    }

    /// A spec from JSON text of the TOML document (the Python layer's `Spec.from_dict`): written as TOML,
    /// then parsed, so messages name the lines of `Spec.text`.
    #[staticmethod]
    #[pyo3(name = "_from_json")]
    fn from_json(py: Python<'_>, json: &str, path: PathBuf, files: Vec<(String, String)>) -> PyResult<PySpec> {
        let value: toml::Value = serde_json::from_str(json).map_err(|e| {
            usage(
                "spec",
                format!("not a TOML document: {e} (tables, arrays, strings, numbers and booleans only; no None)"),
            )
        })?;
        if !value.is_table() {
            return Err(usage("spec", "a spec is a dict of its TOML sections"));
        }
        let text = toml::to_string(&value).map_err(|e| usage("spec", format!("not a TOML document: {e}")))?;
        Self::from_toml(py, text, path, files)
    }

    /// The spec's TOML document as JSON (the Python layer's `Spec.to_dict`, the inverse of `_from_json`):
    /// the keys and values of `Spec.text`, integers and floats as TOML types them.
    fn _to_json(&self) -> PyResult<String> {
        let value: toml::Value = toml::from_str(&self.data.spec.text)
            .map_err(|e| to_py(Error::render("the spec as a dict", e.to_string())))?;
        json_ready(&value)?;
        serde_json::to_string(&value).map_err(|e| to_py(Error::render("the spec as a dict", e)))
    }

    /// Whether every device is given (`value` on every impedance variable, `reductions` on every drive
    /// device): what `evaluate` needs, and what `population` evaluates as given rather than designs.
    fn fully_given(&self, py: Python<'_>, model: &PyModel) -> PyResult<bool> {
        let (s, m) = (self.data.clone(), model.inner.clone());
        py.detach(|| Problem::nominal(&s.spec, &m).map(|p| run::fully_given(&p)))
            .map_err(to_py)
    }

    /// The spec's text (TOML).
    #[getter]
    fn text(&self) -> &str {
        &self.data.spec.text
    }

    /// The path that names the spec.
    #[getter]
    fn path(&self) -> PathBuf {
        self.data.spec.path.clone()
    }

    /// The files given in memory, as (name, text) pairs.
    #[getter]
    fn files(&self) -> Vec<(String, String)> {
        self.data.files.clone()
    }

    /// Device names, in spec order.
    #[getter]
    fn device_names(&self) -> Vec<String> {
        self.data.spec.devices.iter().map(|d| d.name.clone()).collect()
    }

    /// The objective's aggregate (`mean-square`, `worst-case`, `expected`, `cvar`).
    #[getter]
    fn aggregate(&self) -> String {
        self.data.spec.objective.aggregate.describe()
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let rebuild = py.import("tremorplan._tremorplan")?.getattr("_spec_from_state")?;
        let args = (
            self.data.spec.text.clone(),
            self.data.spec.path.clone(),
            self.data.files.clone(),
        )
            .into_pyobject(py)?;
        PyTuple::new(py, [rebuild, args.into_any()])
    }

    fn __repr__(&self) -> String {
        format!(
            "Spec(path={:?}, devices={:?})",
            self.data.spec.path.display().to_string(),
            self.device_names()
        )
    }
}

/// A plan: a spec designed (`design`) or evaluated as given (`evaluate`) on a model.
#[pyclass(module = "tremorplan", name = "_Plan", frozen)]
pub struct PyPlan {
    spec: Arc<SpecData>,
    model: Arc<Model>,
    run: Arc<PlanRun>,
}

impl PyPlan {
    fn outputs<'a>(&'a self, problem: &'a Problem<'a>) -> PlanOutputs<'a, &'a tremorplan::plan::planner::SolverRecord> {
        let mut o = PlanOutputs::of(&self.run, problem);
        o.drive_text = self.spec.drive_text.as_deref();
        o
    }
}

fn plan_of(py: Python<'_>, spec: &PySpec, model: &PyModel, command: &str) -> PyResult<PyPlan> {
    let (s, m) = (spec.data.clone(), model.inner.clone());
    let run = py
        .detach(|| match command {
            "design" => run::design(&s.spec, &m, &Silent),
            _ => run::evaluate(&s.spec, &m),
        })
        .map_err(to_py)?;
    Ok(PyPlan {
        spec: s,
        model: m,
        run: Arc::new(run),
    })
}

/// `design(spec, model)`: plans every device (the CLI's `design`).
#[pyfunction]
#[pyo3(name = "_design")]
pub fn design(py: Python<'_>, spec: &PySpec, model: &PyModel) -> PyResult<PyPlan> {
    plan_of(py, spec, model, "design")
}

/// `evaluate(spec, model)`: the devices as given (the CLI's `evaluate`).
#[pyfunction]
#[pyo3(name = "_evaluate")]
pub fn evaluate(py: Python<'_>, spec: &PySpec, model: &PyModel) -> PyResult<PyPlan> {
    plan_of(py, spec, model, "evaluate")
}

/// Rebuilds a pickled plan: runs its command again.
#[pyfunction]
#[pyo3(name = "_plan_from_state")]
pub fn plan_from_state(py: Python<'_>, spec: &PySpec, model: &PyModel, command: &str) -> PyResult<PyPlan> {
    plan_of(py, spec, model, command)
}

#[pymethods]
impl PyPlan {
    /// `design` or `evaluate`.
    #[getter]
    fn command(&self) -> &'static str {
        self.run.command
    }

    /// The spec.
    #[getter]
    fn spec(&self) -> PySpec {
        PySpec {
            data: self.spec.clone(),
        }
    }

    /// The model.
    #[getter]
    fn model(&self) -> PyModel {
        PyModel {
            inner: self.model.clone(),
        }
    }

    /// Warnings, as the CLI prints them (without `WARNING: `).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.run.warnings.clone()
    }

    /// Impedance magnitudes in the problem's variable order.
    #[getter]
    fn x(&self) -> Vec<f64> {
        self.run.x.clone()
    }

    /// Drive scale factors 1 − r_j, (50,).
    #[getter]
    fn drive_scale(&self) -> Vec<f64> {
        self.run.scale.iter().copied().collect()
    }

    /// One paragraph on how a design was found (`None` for an evaluation).
    #[getter]
    fn solver_summary(&self) -> Option<String> {
        self.run.solver_summary.clone()
    }

    /// plan.json as the CLI writes it.
    fn to_json(&self, py: Python<'_>) -> PyResult<String> {
        py.detach(|| {
            let problem = Problem::nominal(&self.spec.spec, &self.model)?;
            let bytes = plan_json(&self.outputs(&problem))?;
            Ok(String::from_utf8_lossy(&bytes).into_owned())
        })
        .map_err(to_py)
    }

    /// relationships.csv's rows (every relationship flag) as JSON.
    fn _relationships_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.run.comparison.relationship_rows())
            .map_err(|e| to_py(Error::render("relationships", e)))
    }

    /// Writes plan.json, relationships.csv, the heatmaps and report.md into the folder `out`, as `tremorplan
    /// design --out` (built beside it and renamed into place; an earlier output of the same command is
    /// replaced). Returns the files written.
    fn write(&self, py: Python<'_>, out: PathBuf) -> PyResult<Vec<String>> {
        py.detach(|| {
            let problem = Problem::nominal(&self.spec.spec, &self.model)?;
            let mut folder = OutputDir::create(&out, self.run.command)?;
            write_plan(&mut folder, self.outputs(&problem))?;
            folder.commit()
        })
        .map_err(to_py)
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let rebuild = py.import("tremorplan._tremorplan")?.getattr("_plan_from_state")?;
        let args = (self.spec(), self.model(), self.run.command).into_pyobject(py)?;
        PyTuple::new(py, [rebuild, args.into_any()])
    }
}

/// A plan on a sampled population.
#[pyclass(module = "tremorplan", name = "_Population", frozen)]
pub struct PyPopulation {
    plan: Py<PyPlan>,
    settings: (usize, u64, String, String, String),
    plan_source: String,
    model_words: String,
    run: Arc<PopulationRun>,
}

/// The variation sources: `all`, a comma-separated list, or a list of names.
fn sources(list: &[String]) -> PyResult<Vec<Source>> {
    Source::parse_list(&list.join(",")).map_err(to_py)
}

/// `population(plan, subjects, seed, sources, body_size, moment_arm_spread)`: the plan on a sampled population
/// (the CLI's `population SPEC`; `moment_arm_spread` its `--moment-arm-spread`, `fitted` or `assumed`).
#[pyfunction]
#[pyo3(name = "_population")]
pub fn population(
    py: Python<'_>,
    plan: Py<PyPlan>,
    subjects: usize,
    seed: u64,
    sources_list: Vec<String>,
    body_size: &str,
    moment_arm_spread: &str,
) -> PyResult<PyPopulation> {
    let body = BodySize::parse(body_size).map_err(to_py)?;
    let spread = MomentArmSpread::parse(moment_arm_spread).map_err(|e| usage("moment_arm_spread", e.to_string()))?;
    let chosen = sources(&sources_list)?;
    let p = plan.get();
    let (spec, model, plan_run) = (p.spec.clone(), p.model.clone(), p.run.clone());
    let result = py
        .detach(|| {
            let population = run::population_for(&spec.spec, subjects, seed, chosen, body, spread);
            let nominal = Problem::nominal(&spec.spec, &model)?;
            run::on_population(&nominal, &plan_run.x, &plan_run.scale, &population, &Silent)
        })
        .map_err(to_py)?;
    let how = if plan_run.command == "design" {
        "designed on the nominal model"
    } else {
        "evaluated as given"
    };
    Ok(PyPopulation {
        plan_source: format!("{}, {how}", spec.spec.path.display()),
        model_words: format!("`{}` ({})", model.name, model.source.label()),
        plan,
        settings: (
            subjects,
            seed,
            sources_list.join(","),
            body_size.to_string(),
            moment_arm_spread.to_string(),
        ),
        run: Arc::new(result),
    })
}

impl PyPopulation {
    fn outputs(&self) -> PopulationOutputs<'_> {
        let plan = self.plan.get();
        PopulationOutputs {
            provenance: Provenance::of(&plan.model),
            plan_source: self.plan_source.clone(),
            model_words: self.model_words.clone(),
            devices: &plan.run.devices,
            nominal_change: self.run.nominal_change,
            summary: &self.run.summary,
            outcomes: &self.run.outcomes,
        }
    }
}

#[pymethods]
impl PyPopulation {
    /// The plan evaluated.
    #[getter]
    fn plan(&self, py: Python<'_>) -> Py<PyPlan> {
        self.plan.clone_ref(py)
    }

    /// (subjects, seed, sources, body_size, moment_arm_spread) as given.
    #[getter]
    fn settings(&self) -> (usize, u64, String, String, String) {
        self.settings.clone()
    }

    /// population.json as the CLI writes it.
    fn to_json(&self, py: Python<'_>) -> PyResult<String> {
        py.detach(|| population_json(&self.outputs()))
            .map(|b| String::from_utf8_lossy(&b).into_owned())
            .map_err(to_py)
    }

    /// Every subject's outcome as JSON (index, before, after, change, outputs, dofs, worn_inactive).
    fn _outcomes_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.run.outcomes).map_err(|e| to_py(Error::render("outcomes", e)))
    }

    /// Writes population.json, population.md, plan.html and the SVGs into the folder `out`, as `tremorplan population
    /// --out`. Returns the files written.
    fn write(&self, py: Python<'_>, out: PathBuf) -> PyResult<Vec<String>> {
        py.detach(|| {
            let mut folder = OutputDir::create(&out, "population")?;
            let outputs = self.outputs();
            write_population(&mut folder, &outputs)?;
            let plan = self.plan.get();
            let nominal = Problem::nominal(&plan.spec.spec, &plan.model)?;
            write_population_page(&mut folder, &nominal, &plan.run.x, &plan.run.scale, &outputs)?;
            folder.commit()
        })
        .map_err(to_py)
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let rebuild = py.import("tremorplan._tremorplan")?.getattr("_population")?;
        let (n, seed, sources, body, spread) = &self.settings;
        let list: Vec<String> = sources.split(',').map(String::from).collect();
        let args = (self.plan.clone_ref(py), *n, *seed, list, body.clone(), spread.clone()).into_pyobject(py)?;
        PyTuple::new(py, [rebuild, args.into_any()])
    }
}
