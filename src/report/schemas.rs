//! JSON Schemas (draft 2020-12) of the JSON files the tool writes, generated from the types that serialize
//! them, their doc comments the fields' descriptions: what `docs/schemas/` holds (`tests/it/schemas.rs`
//! regenerates them and fails when a type changed without its schema).

use crate::plan::planner::SolverRecord;

/// Every JSON output's schema, by file: (`plan.json`, schema), ...
///
/// ```
/// let schemas = tremorplan::report::schemas::json_schemas();
/// let (file, plan) = &schemas[0];
/// assert_eq!(*file, "plan.json");
/// let text = serde_json::to_string(plan).unwrap();
/// assert!(text.contains("tremor_change_pct") && text.contains("relationships"));
/// ```
pub fn json_schemas() -> Vec<(&'static str, schemars::Schema)> {
    vec![
        (
            "plan.json",
            schemars::schema_for!(super::plan::PlanRecord<'static, &'static SolverRecord>),
        ),
        ("fit.json", schemars::schema_for!(super::inference::FitRecord<'static>)),
        (
            "population.json",
            schemars::schema_for!(super::population::Record<'static>),
        ),
        ("summary.json", schemars::schema_for!(super::tremor::Summary<'static>)),
        ("provenance.json", schemars::schema_for!(crate::provenance::Provenance)),
        (
            "robustness.json",
            schemars::schema_for!(super::reproduce::RobustnessFile<'static>),
        ),
        (
            "sensitivity_summary.json",
            schemars::schema_for!(super::reproduce::SensitivityFile<'static>),
        ),
    ]
}

/// The file name of a schema in `docs/schemas/`: `plan.json` → `plan.schema.json`.
///
/// ```
/// assert_eq!(tremorplan::report::schemas::schema_file("fit.json"), "fit.schema.json");
/// ```
pub fn schema_file(output: &str) -> String {
    format!("{}.schema.json", output.trim_end_matches(".json"))
}
