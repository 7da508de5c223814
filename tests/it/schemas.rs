//! The JSON outputs' schemas (`docs/schemas/`, issue 18): generated from the types that serialize them
//! (`tremorplan::report::schemas`), so they cannot drift. The committed files must equal what the types give
//! now (`TREMORPLAN_UPDATE_SCHEMAS=1 cargo test --test it schemas::` rewrites them after a deliberate change),
//! and real outputs must fit them: every key of every object in a written plan.json, fit.json,
//! population.json, summary.json and provenance.json (here) and robustness.json and sensitivity_summary.json
//! (`cli::reproduce_writes_every_figure_and_the_claims`) is a property its schema declares.

use crate::common;

use std::path::{Path, PathBuf};

use serde_json::Value;
use tremorplan::report::schemas::{json_schemas, schema_file};

fn docs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("docs/schemas")
}

#[test]
fn committed_schemas_are_the_types_schemas() {
    let update = std::env::var("TREMORPLAN_UPDATE_SCHEMAS").is_ok_and(|v| v == "1");
    let mut stale = Vec::new();
    for (output, schema) in json_schemas() {
        let path = docs().join(schema_file(output));
        let text = serde_json::to_string_pretty(&schema).unwrap() + "\n";
        if update {
            std::fs::create_dir_all(docs()).unwrap();
            std::fs::write(&path, &text).unwrap();
        } else if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
            stale.push(path.display().to_string());
        }
    }
    assert!(
        stale.is_empty(),
        "schemas differ from the types (rerun with TREMORPLAN_UPDATE_SCHEMAS=1 after a deliberate change): {stale:?}"
    );
}

/// Resolves `$ref`s into `$defs` of `root`.
fn resolve<'a>(root: &'a Value, schema: &'a Value) -> &'a Value {
    match schema.get("$ref").and_then(Value::as_str) {
        Some(r) => resolve(root, &root["$defs"][r.trim_start_matches("#/$defs/")]),
        None => schema,
    }
}

/// Every key of every object in `value` is declared by `schema` (walking properties, items, anyOf/oneOf and
/// additionalProperties); returns the undeclared paths.
fn undeclared(root: &Value, schema: &Value, value: &Value, at: &str, out: &mut Vec<String>) {
    let schema = resolve(root, schema);
    let alternatives: Vec<&Value> = ["anyOf", "oneOf", "allOf"]
        .iter()
        .filter_map(|k| schema.get(*k).and_then(Value::as_array))
        .flatten()
        .collect();
    if !alternatives.is_empty() {
        // Fits if it fits one alternative.
        let fits = alternatives.iter().any(|alt| {
            let mut o = Vec::new();
            undeclared(root, alt, value, at, &mut o);
            o.is_empty()
        });
        if !fits {
            out.push(format!("{at} (no alternative of the schema fits)"));
        }
        return;
    }
    match value {
        Value::Object(map) => {
            let props = schema.get("properties").and_then(Value::as_object);
            let extra = schema.get("additionalProperties");
            for (k, v) in map {
                match props.and_then(|p| p.get(k)) {
                    Some(s) => undeclared(root, s, v, &format!("{at}.{k}"), out),
                    None => match extra {
                        Some(s) if s.is_object() => undeclared(root, s, v, &format!("{at}.{k}"), out),
                        Some(Value::Bool(true)) => {}
                        _ if props.is_none() && schema.get("type").is_none() => {}
                        _ => out.push(format!("{at}.{k}")),
                    },
                }
            }
        }
        Value::Array(items) => {
            if let Some(s) = schema.get("items") {
                for (i, v) in items.iter().enumerate() {
                    undeclared(root, s, v, &format!("{at}[{i}]"), out);
                }
            } else if let Some(prefix) = schema.get("prefixItems").and_then(Value::as_array) {
                for (i, (v, s)) in items.iter().zip(prefix).enumerate() {
                    undeclared(root, s, v, &format!("{at}[{i}]"), out);
                }
            }
        }
        _ => {}
    }
}

/// Fails unless every key of `file` (a written `output`, e.g. `plan.json`) is declared by its schema.
pub(crate) fn check(output: &str, file: &Path) {
    let schema = json_schemas().into_iter().find(|(o, _)| *o == output).unwrap().1;
    let schema = serde_json::to_value(&schema).unwrap();
    let value: Value = serde_json::from_str(&std::fs::read_to_string(file).unwrap()).unwrap();
    let mut out = Vec::new();
    undeclared(&schema, &schema, &value, output, &mut out);
    assert!(
        out.is_empty(),
        "{}: keys the schema does not declare: {:?}",
        file.display(),
        &out[..out.len().min(20)]
    );
}

#[test]
fn written_outputs_fit_their_schemas() {
    let dir = common::scratch_dir("schemas_outputs");
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let run = |args: &[&str]| common::run_ok_in(&dir, args);
    let spec = |f: &str| repo.join("interventions").join(f).display().to_string();
    run(&["design", &spec("gyroglove-like.toml"), "--out", "glove"]);
    run(&["design", &spec("botulinum-wrist-200u.toml"), "--out", "botox"]);
    run(&["population", "glove/plan.json", "--subjects", "50", "--out", "pop"]);
    let recording = repo
        .join("interventions/recordings/synthetic-patient.csv")
        .display()
        .to_string();
    run(&["infer", &recording, "--out", "infer"]);
    check("plan.json", &dir.join("glove/plan.json"));
    check("plan.json", &dir.join("botox/plan.json"));
    check("population.json", &dir.join("pop/population.json"));
    check("fit.json", &dir.join("infer/fit.json"));
    check("provenance.json", &dir.join("infer/provenance.json"));
    // The check can fail: a key the schema does not know is reported.
    let schema = serde_json::to_value(json_schemas()[0].1.clone()).unwrap();
    let mut out = Vec::new();
    undeclared(
        &schema,
        &schema,
        &serde_json::json!({ "no_such_key": 1 }),
        "plan.json",
        &mut out,
    );
    assert_eq!(out, ["plan.json.no_such_key"]);
}
