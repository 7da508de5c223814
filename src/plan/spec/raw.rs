//! The raw TOML of a spec: serde structs with spans, unknown keys refused. Nothing here is checked beyond
//! TOML's types; the `parse` module turns them into the domain types.

use std::collections::BTreeMap;

use serde::Deserialize;
use toml::Spanned;

use super::keys::{OneOrMany, RawTable};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSpec {
    pub(crate) scenario: Option<Spanned<RawScenario>>,
    pub(crate) objective: Option<Spanned<RawObjective>>,
    #[serde(default)]
    pub(crate) device: Vec<Spanned<RawTable>>,
    pub(crate) budget: Option<Spanned<RawBudget>>,
    pub(crate) flags: Option<Spanned<RawFlags>>,
    pub(crate) solver: Option<Spanned<RawSolver>>,
    pub(crate) population: Option<Spanned<RawPopulation>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPopulation {
    pub(crate) subjects: Option<Spanned<i64>>,
    pub(crate) seed: Option<Spanned<i64>>,
    pub(crate) sources: Option<Spanned<OneOrMany>>,
    pub(crate) body_size: Option<Spanned<String>>,
    pub(crate) moment_arm_spread: Option<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub(crate) enum PostureSel {
    Word(String),
    List(Vec<RawPostureRef>),
}

#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub(crate) enum RawPostureRef {
    Number(i64),
    Name(String),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Band {
    pub(crate) start: f64,
    pub(crate) stop: f64,
    pub(crate) step: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawScenario {
    pub(crate) postures: Option<Spanned<PostureSel>>,
    pub(crate) posture_weights: Option<Spanned<Vec<f64>>>,
    pub(crate) band: Option<Spanned<Band>>,
    pub(crate) frequencies: Option<Spanned<Vec<f64>>>,
    pub(crate) drive: Option<Spanned<String>>,
    pub(crate) amplitude_mvc: Option<Spanned<f64>>,
    pub(crate) drive_file: Option<Spanned<String>>,
    pub(crate) drive_uncertainty: Option<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawObjective {
    pub(crate) output: Option<Spanned<String>>,
    pub(crate) weights: Option<Spanned<BTreeMap<String, f64>>>,
    pub(crate) aggregate: Option<Spanned<String>>,
    pub(crate) alpha: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawBudget {
    pub(crate) total_mass_kg: Option<Spanned<f64>>,
    pub(crate) total_damping: Option<Spanned<f64>>,
    pub(crate) total_stiffness: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFlags {
    pub(crate) relative_threshold: Option<Spanned<f64>>,
    pub(crate) gain_floor: Option<Spanned<f64>>,
    pub(crate) tremor_floor: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSolver {
    pub(crate) random_starts: Option<Spanned<i64>>,
    pub(crate) seed: Option<Spanned<i64>>,
    pub(crate) max_iterations: Option<Spanned<i64>>,
    pub(crate) tolerance: Option<Spanned<f64>>,
    pub(crate) initial_trust: Option<Spanned<f64>>,
    pub(crate) min_trust: Option<Spanned<f64>>,
}
