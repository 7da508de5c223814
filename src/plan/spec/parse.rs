//! The sections of a spec's TOML, translated into the domain types with located messages.

use std::collections::BTreeMap;
use std::path::Path;

use toml::Spanned;

use super::Spec;
use super::devices::parse_device;
use super::keys::{Ctx, RawTable};
use super::raw::{
    Band, PostureSel, RawBudget, RawFlags, RawObjective, RawPopulation, RawPostureRef, RawScenario, RawSolver, RawSpec,
};
use crate::dof::{MUSCLE_NAMES, Vec50};
use crate::error::{Error, Location, Result};
use crate::plan::budget::{Budget, BudgetKind};
use crate::plan::device::DeviceSpec;
use crate::plan::limits::{MAX_DESIGN_SUBJECTS, MAX_ITERATIONS, MAX_POSTURES, MAX_RANDOM_STARTS};
use crate::plan::objective::{Aggregate, Objective, Output};
use crate::plan::scenario::{Drive, DriveUncertainty, PostureRef, Scenario, parse_drive_csv};
use crate::plan::settings::{FlagOptions, SolverOptions, count_problem, flag_threshold_problem, fraction_problem};
use crate::table::toml_error;

/// Parses and checks spec text (see [`Spec::parse_with_files`]).
pub(super) fn spec(text: &str, path: &Path, read: &dyn Fn(&Path) -> Result<String>) -> Result<Spec> {
    // Editors on some systems start files with a UTF-8 byte-order mark.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let file = path.display().to_string();
    let raw: RawSpec = toml::from_str(text).map_err(|e| toml_error(&e, text, &file))?;
    let ctx = Ctx {
        text,
        file: file.clone(),
    };
    let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let sc = raw.scenario.as_ref();
    let postures_location = match sc.and_then(|s| s.get_ref().postures.as_ref()) {
        Some(p) => ctx.loc(p),
        None => sc.map(|s| ctx.loc(s)).unwrap_or_else(|| Location::file(&file)),
    };
    let scenario = parse_scenario(&ctx, sc.map(|s| s.get_ref()), &base_dir, read)?;
    let objective = parse_objective(&ctx, raw.objective.as_ref().map(|o| o.get_ref()))?;
    let population = parse_population(
        &ctx,
        raw.population.as_ref(),
        raw.objective.as_ref(),
        objective.aggregate,
    )?
    .map(|p| p.with_drive_intervals(scenario.drive.intervals()));
    let devices = parse_devices(&ctx, &raw.device)?;
    let budget = parse_budget(&ctx, raw.budget.as_ref().map(|b| b.get_ref()), &devices)?;
    let flags = parse_flags(&ctx, raw.flags.as_ref().map(|f| f.get_ref()))?;
    let solver = parse_solver(&ctx, raw.solver.as_ref().map(|s| s.get_ref()))?;
    Ok(Spec {
        path: path.to_path_buf(),
        text: text.to_string(),
        scenario,
        objective,
        devices,
        budget,
        flags,
        solver,
        postures_location,
        population,
    })
}

fn parse_postures(ctx: &Ctx, s: Option<&RawScenario>) -> Result<(Vec<PostureRef>, Vec<f64>)> {
    let postures: Vec<PostureRef> = match s.and_then(|s| s.postures.as_ref()) {
        None => Vec::new(),
        Some(p) => match p.get_ref() {
            PostureSel::Word(w) if w == "all" => Vec::new(),
            PostureSel::Word(w) => {
                return Err(ctx.invalid(
                    p,
                    format!("postures must be `all` or a list of posture numbers or names, found `{w}`"),
                ));
            }
            PostureSel::List(v) => {
                if v.is_empty() {
                    return Err(ctx.invalid(p, "postures must be a non-empty list of posture numbers or names"));
                }
                if v.len() > MAX_POSTURES {
                    return Err(ctx.invalid(p, format!("{} postures listed; at most {MAX_POSTURES}", v.len())));
                }
                let mut out: Vec<PostureRef> = Vec::new();
                for r in v {
                    let r = match r {
                        RawPostureRef::Number(n) if *n > 0 => PostureRef::Number(*n as usize),
                        RawPostureRef::Number(n) => {
                            return Err(ctx.invalid(p, format!("posture numbers are positive integers, found {n}")));
                        }
                        RawPostureRef::Name(name) => PostureRef::Name(name.clone()),
                    };
                    if out.contains(&r) {
                        return Err(ctx.invalid(p, format!("posture {r} is listed twice")));
                    }
                    out.push(r);
                }
                out
            }
        },
    };
    let weights = match s.and_then(|s| s.posture_weights.as_ref()) {
        None => Vec::new(),
        Some(w) => {
            if postures.is_empty() || w.get_ref().len() != postures.len() {
                return Err(ctx.invalid(
                    w,
                    "posture_weights needs an explicit `postures` list of the same length",
                ));
            }
            if w.get_ref().iter().any(|v| !(v.is_finite() && *v >= 0.0)) || w.get_ref().iter().sum::<f64>() <= 0.0 {
                return Err(ctx.invalid(w, "posture_weights must be non-negative with a positive sum"));
            }
            w.get_ref().clone()
        }
    };
    Ok((postures, weights))
}

fn parse_frequencies(ctx: &Ctx, s: Option<&RawScenario>) -> Result<Vec<f64>> {
    Ok(
        match (s.and_then(|s| s.band.as_ref()), s.and_then(|s| s.frequencies.as_ref())) {
            (Some(b), Some(_)) => return Err(ctx.invalid(b, "give either `band` or `frequencies`, not both")),
            (Some(b), None) => {
                let Band { start, stop, step } = *b.get_ref();
                crate::propagation::frequency_grid(start, stop, step).map_err(|e| ctx.invalid(b, e))?
            }
            (None, Some(f)) => {
                let list = f.get_ref();
                let max_hz = crate::propagation::MAX_FREQUENCY_HZ;
                if list.is_empty() || list.iter().any(|v| !(v.is_finite() && *v > 0.0 && *v <= max_hz)) {
                    return Err(ctx.invalid(
                        f,
                        format!("frequencies must be a non-empty list of frequencies in (0, {max_hz}] Hz"),
                    ));
                }
                if list.len() > crate::propagation::MAX_FREQUENCIES {
                    return Err(ctx.invalid(
                        f,
                        format!(
                            "{} frequencies listed; at most {}",
                            list.len(),
                            crate::propagation::MAX_FREQUENCIES
                        ),
                    ));
                }
                if let Some(d) = list.iter().enumerate().find(|(k, x)| list[..*k].contains(x)) {
                    return Err(ctx.invalid(f, format!("frequency {} Hz is listed twice", d.1)));
                }
                list.clone()
            }
            (None, None) => crate::propagation::frequency_grid(4.0, 8.0, 1.0).expect("valid default band"),
        },
    )
}

fn parse_drive(
    ctx: &Ctx,
    s: Option<&RawScenario>,
    base_dir: &Path,
    read: &dyn Fn(&Path) -> Result<String>,
) -> Result<Drive> {
    let amplitude = match s.and_then(|s| s.amplitude_mvc.as_ref()) {
        Some(a) => {
            let v = *a.get_ref();
            if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                return Err(ctx.invalid(a, format!("amplitude_mvc must be in (0, 1], found {v}")));
            }
            v
        }
        None => 0.1,
    };
    let drive_name = s.and_then(|s| s.drive.as_ref());
    let drive_file = s.and_then(|s| s.drive_file.as_ref());
    let drive = match drive_name.map(|d| d.get_ref().as_str()).unwrap_or("uniform") {
        "uniform" => Drive::Uniform {
            amplitude: Vec50::repeat(amplitude),
        },
        "worst-case" => Drive::WorstCase {
            amplitude: Vec50::repeat(amplitude),
        },
        "measured" => {
            let f = drive_file.ok_or_else(|| {
                ctx.invalid(
                    drive_name.expect("named"),
                    "drive = \"measured\" needs drive_file (a CSV muscle,amplitude_mvc,phase_deg)",
                )
            })?;
            let p = base_dir.join(f.get_ref());
            let (amplitude, phase_rad) = read(&p)
                .and_then(|text| parse_drive_csv(&text, &p))
                .map_err(|e| match e {
                    Error::Io { source, .. } => {
                        ctx.invalid(f, format!("cannot read drive file {}: {source}", p.display()))
                    }
                    other => other,
                })?;
            Drive::Measured {
                amplitude,
                phase_rad,
                file: p,
            }
        }
        "inferred" => {
            let f = drive_file.ok_or_else(|| {
                ctx.invalid(
                    drive_name.expect("named"),
                    "drive = \"inferred\" needs drive_file (the drive.csv of `tremorplan infer`)",
                )
            })?;
            let p = base_dir.join(f.get_ref());
            let d = read(&p)
                .and_then(|text| crate::inference::drive_file::parse_inferred_drive(&text, &p))
                .and_then(crate::inference::drive_file::with_sidecar)
                .map_err(|e| match e {
                    Error::Io { source, .. } => {
                        ctx.invalid(f, format!("cannot read drive file {}: {source}", p.display()))
                    }
                    other => other,
                })?;
            let uncertainty = match s.and_then(|s| s.drive_uncertainty.as_ref()) {
                None => DriveUncertainty::Expected,
                Some(u) => match u.get_ref().as_str() {
                    "expected" => DriveUncertainty::Expected,
                    "fitted" => DriveUncertainty::Fitted,
                    other => {
                        return Err(Error::unknown(
                            "drive uncertainty",
                            other,
                            ["expected", "fitted"],
                            Some(ctx.loc(u)),
                        ));
                    }
                },
            };
            Drive::inferred(d, uncertainty)
        }
        other => {
            return Err(Error::unknown(
                "drive model",
                other,
                ["uniform", "measured", "worst-case", "inferred"],
                drive_name.map(|d| ctx.loc(d)),
            ));
        }
    };
    if drive.file().is_none() {
        if let Some(f) = drive_file {
            return Err(ctx.invalid(
                f,
                "drive_file is only used with drive = \"measured\" or drive = \"inferred\"",
            ));
        }
    } else if let Some(a) = s.and_then(|s| s.amplitude_mvc.as_ref()) {
        return Err(ctx.invalid(
            a,
            format!(
                "amplitude_mvc is not used with drive = \"{}\" (amplitudes come from drive_file)",
                drive.name()
            ),
        ));
    }
    if let Some(u) = s.and_then(|s| s.drive_uncertainty.as_ref()) {
        if !matches!(drive, Drive::Inferred { .. }) {
            return Err(ctx.invalid(
                u,
                "drive_uncertainty is only used with drive = \"inferred\" (an inferred drive has intervals)",
            ));
        }
    }
    Ok(drive)
}

fn parse_scenario(
    ctx: &Ctx,
    s: Option<&RawScenario>,
    base_dir: &Path,
    read: &dyn Fn(&Path) -> Result<String>,
) -> Result<Scenario> {
    let (postures, posture_weights) = parse_postures(ctx, s)?;
    let frequencies_hz = parse_frequencies(ctx, s)?;
    let drive = parse_drive(ctx, s, base_dir, read)?;
    Ok(Scenario {
        postures,
        posture_weights,
        frequencies_hz,
        drive,
    })
}

fn parse_objective(ctx: &Ctx, o: Option<&RawObjective>) -> Result<Objective> {
    let output_s = o.and_then(|o| o.output.as_ref());
    let output = match output_s.map(|s| s.get_ref().as_str()).unwrap_or("rotation") {
        "rotation" => Output::Rotation,
        "hand" => Output::Hand,
        other => {
            return Err(Error::unknown(
                "objective output",
                other,
                ["rotation", "hand"],
                output_s.map(|s| ctx.loc(s)),
            ));
        }
    };
    let weights = match o.and_then(|o| o.weights.as_ref()) {
        None => vec![1.0; output.names().len()],
        Some(w) => {
            let mut v = vec![0.0; output.names().len()];
            for (name, value) in w.get_ref() {
                let i = output
                    .names()
                    .iter()
                    .position(|n| n.eq_ignore_ascii_case(name))
                    .ok_or_else(|| {
                        Error::unknown(
                            if output == Output::Hand { "hand axis" } else { "DOF" },
                            name,
                            output.names(),
                            Some(ctx.loc(w)),
                        )
                    })?;
                if !(value.is_finite() && *value >= 0.0) {
                    return Err(ctx.invalid(w, format!("weight of {name} must be non-negative, found {value}")));
                }
                v[i] = *value;
            }
            if v.iter().sum::<f64>() <= 0.0 {
                return Err(ctx.invalid(w, "at least one output needs a positive weight"));
            }
            v
        }
    };
    let agg_s = o.and_then(|o| o.aggregate.as_ref());
    let alpha = o.and_then(|o| o.alpha.as_ref());
    let aggregate = match agg_s.map(|s| s.get_ref().as_str()).unwrap_or("mean-square") {
        "mean-square" => Aggregate::MeanSquare,
        "worst-case" => Aggregate::WorstCase,
        "expected" => Aggregate::Expected,
        "cvar" => {
            let a = alpha.ok_or_else(|| {
                ctx.invalid(
                    agg_s.expect("named"),
                    "aggregate = \"cvar\" needs alpha, the level in (0, 1) (e.g. alpha = 0.9: the worst 10 % of subjects)",
                )
            })?;
            let v = *a.get_ref();
            if !(v > 0.0 && v < 1.0) {
                return Err(ctx.invalid(a, format!("alpha must lie strictly between 0 and 1, found {v}")));
            }
            Aggregate::Cvar { alpha: v }
        }
        other => {
            return Err(Error::unknown(
                "aggregate",
                other,
                ["mean-square", "worst-case", "expected", "cvar"],
                agg_s.map(|s| ctx.loc(s)),
            ));
        }
    };
    if let (Some(a), false) = (alpha, matches!(aggregate, Aggregate::Cvar { .. })) {
        return Err(ctx.invalid(a, "alpha is only used with aggregate = \"cvar\""));
    }
    Ok(Objective {
        output,
        weights,
        aggregate,
    })
}

fn parse_population(
    ctx: &Ctx,
    raw: Option<&Spanned<RawPopulation>>,
    objective: Option<&Spanned<RawObjective>>,
    aggregate: Aggregate,
) -> Result<Option<crate::cohort::Population>> {
    use crate::cohort::{Population, Source};
    let Some(raw) = raw else {
        if aggregate.over_population() {
            let at = objective.expect("an aggregate was given");
            return Err(ctx.invalid(
                at,
                "aggregate = \"expected\" or \"cvar\" needs a [population] section (subjects, seed, sources)",
            ));
        }
        return Ok(None);
    };
    if !aggregate.over_population() {
        return Err(ctx.invalid(
            raw,
            "[population] is used by aggregate = \"expected\" or \"cvar\" in [objective]; to evaluate a plan on a population, run `tremorplan population`",
        ));
    }
    let p = raw.get_ref();
    let subjects = match &p.subjects {
        None => 200,
        Some(n) if *n.get_ref() >= 1 && *n.get_ref() as u64 <= MAX_DESIGN_SUBJECTS as u64 => *n.get_ref() as usize,
        Some(n) => {
            return Err(ctx.invalid(
                n,
                format!(
                    "subjects must be 1–{MAX_DESIGN_SUBJECTS} for a design, found {}",
                    n.get_ref()
                ),
            ));
        }
    };
    let seed = match &p.seed {
        None => 1,
        Some(s) if *s.get_ref() >= 0 => *s.get_ref() as u64,
        Some(s) => return Err(ctx.invalid(s, format!("seed must be a non-negative integer, found {}", s.get_ref()))),
    };
    let sources = match &p.sources {
        None => Source::ALL.to_vec(),
        Some(s) => Source::parse_list(&s.get_ref().items().join(",")).map_err(|e| located(ctx, s, e))?,
    };
    // Named like the CLI's --body-size and --moment-arm-spread, with the same words and the same defaults.
    let body_size = match &p.body_size {
        None => Default::default(),
        Some(b) => crate::cohort::BodySize::parse(b.get_ref()).map_err(|e| located(ctx, b, e))?,
    };
    let moment_arm_spread = match &p.moment_arm_spread {
        None => Default::default(),
        Some(m) => crate::cohort::MomentArmSpread::parse(m.get_ref()).map_err(|e| located(ctx, m, e))?,
    };
    Ok(Some(Population {
        subjects,
        seed,
        sources,
        drive_intervals: None,
        body_size,
        moment_arm_spread,
    }))
}

/// An unknown name placed where the spec gives it; any other error of a value, at that value.
fn located<T>(ctx: &Ctx, at: &Spanned<T>, e: Error) -> Error {
    match e {
        e @ Error::UnknownName { .. } => e.located(ctx.loc(at)),
        other => ctx.invalid(at, other.to_string()),
    }
}

fn parse_devices(ctx: &Ctx, raw: &[Spanned<RawTable>]) -> Result<Vec<DeviceSpec>> {
    let devices = raw.iter().map(|d| parse_device(ctx, d)).collect::<Result<Vec<_>>>()?;
    // A muscle may be the candidate of one drive-reduction device only (so that tremor stays affine in r).
    let mut owner: BTreeMap<usize, &str> = BTreeMap::new();
    for d in &devices {
        if let Some(dr) = d.drive() {
            for &j in &dr.muscles {
                if let Some(other) = owner.insert(j, &d.name) {
                    return Err(Error::Invalid {
                        location: d.location.clone(),
                        message: format!(
                            "muscle {} is a candidate of two drive-reduction devices ({other} and {}); list it in one",
                            MUSCLE_NAMES[j], d.name
                        ),
                    });
                }
            }
        }
    }
    Ok(devices)
}

fn parse_budget(ctx: &Ctx, b: Option<&RawBudget>, devices: &[DeviceSpec]) -> Result<Budget> {
    let mut budget = Budget::default();
    let Some(b) = b else {
        return Ok(budget);
    };
    for (slot, value, kind) in [
        (&mut budget.total_mass_kg, &b.total_mass_kg, BudgetKind::Mass),
        (&mut budget.total_damping, &b.total_damping, BudgetKind::Damping),
        (&mut budget.total_stiffness, &b.total_stiffness, BudgetKind::Stiffness),
    ] {
        let Some(v) = value else { continue };
        let what = kind.key();
        let x = *v.get_ref();
        if !(x.is_finite() && x >= 0.0) {
            return Err(ctx.invalid(v, format!("{what} must be non-negative, found {x}")));
        }
        // The least the devices can use: their variables' lower bounds, plus fixed masses.
        let mut min_sum: f64 = devices
            .iter()
            .flat_map(|d| d.variables())
            .filter(|var| var.budget == Some(kind))
            .map(|var| var.min)
            .sum();
        if kind == BudgetKind::Mass {
            min_sum += devices.iter().map(|d| d.fixed_mass_kg()).sum::<f64>();
        }
        if min_sum > x {
            let label = kind.label();
            return Err(ctx.invalid(
                v,
                format!(
                    "infeasible budget: {what} = {x} but the {label} devices' lower bounds already sum to {min_sum}"
                ),
            ));
        }
        *slot = Some(x);
    }
    Ok(budget)
}

fn parse_flags(ctx: &Ctx, f: Option<&RawFlags>) -> Result<FlagOptions> {
    let mut flags = FlagOptions::default();
    let Some(f) = f else {
        return Ok(flags);
    };
    for (slot, v, what) in [
        (
            &mut flags.relative_threshold,
            &f.relative_threshold,
            "relative_threshold",
        ),
        (&mut flags.gain_floor, &f.gain_floor, "gain_floor"),
        (&mut flags.tremor_floor, &f.tremor_floor, "tremor_floor"),
    ] {
        if let Some(v) = v {
            let x = *v.get_ref();
            if let Some(message) = flag_threshold_problem(what, x) {
                return Err(ctx.invalid(v, message));
            }
            *slot = x;
        }
    }
    Ok(flags)
}

fn parse_solver(ctx: &Ctx, s: Option<&RawSolver>) -> Result<SolverOptions> {
    let mut solver = SolverOptions::default();
    let Some(s) = s else {
        return Ok(solver);
    };
    let int = |v: &Option<Spanned<i64>>, what: &str, min: i64, max: usize, slot: &mut usize| -> Result<()> {
        if let Some(v) = v {
            let x = *v.get_ref();
            if let Some(message) = count_problem(what, x, min, max) {
                return Err(ctx.invalid(v, message));
            }
            *slot = x as usize;
        }
        Ok(())
    };
    int(
        &s.random_starts,
        "random_starts",
        0,
        MAX_RANDOM_STARTS,
        &mut solver.random_starts,
    )?;
    int(
        &s.max_iterations,
        "max_iterations",
        1,
        MAX_ITERATIONS,
        &mut solver.trust_region.max_iterations,
    )?;
    if let Some(v) = &s.seed {
        if *v.get_ref() < 0 {
            return Err(ctx.invalid(v, format!("seed must be a non-negative integer, found {}", v.get_ref())));
        }
        solver.seed = *v.get_ref() as u64;
    }
    for (slot, v, what) in [
        (&mut solver.trust_region.tolerance, &s.tolerance, "tolerance"),
        (
            &mut solver.trust_region.initial_trust,
            &s.initial_trust,
            "initial_trust",
        ),
        (&mut solver.trust_region.min_trust, &s.min_trust, "min_trust"),
    ] {
        if let Some(v) = v {
            let x = *v.get_ref();
            if let Some(message) = fraction_problem(what, x) {
                return Err(ctx.invalid(v, message));
            }
            *slot = x;
        }
    }
    Ok(solver)
}
