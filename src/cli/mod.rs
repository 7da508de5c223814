//! The command line: raw arguments are parsed into validated configurations, the library does the work, and
//! results are printed or written. One file per subcommand.

pub mod args;
mod console;
mod design;
mod gains;
mod infer;
mod model;
mod population;
mod rank;
mod reproduce;
mod robustness;
mod sensitivity;
mod simulate;
mod sweep;
mod tremor;
mod validate;

use std::ffi::OsString;
use std::io::Write;

use clap::{Parser, Subcommand};

pub use console::{Bar, Console, Destination};

use crate::error::{Error, Result};

/// What a successful run concluded, for the exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything ran and every check passed (exit 0).
    Ok,
    /// Everything ran but a check failed (exit 1).
    CheckFailed,
}

/// tremorplan: plan tremor-suppression interventions on the tremor-propagation model of Baker et al. 2025.
#[derive(Debug, Parser)]
#[command(name = "tremorplan", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Gains and phases of every stage (force, torque, rotation, hand) per posture and frequency.
    Gains(gains::GainsArgs),
    /// Check or export a model.
    #[command(subcommand)]
    Model(model::ModelCommand),
    /// Normalized sensitivities of gains to every element of I, D and K.
    Sensitivity(sensitivity::SensitivityArgs),
    /// The paper's robustness analyses and their correlation statistics.
    Robustness(robustness::RobustnessArgs),
    /// Every analysis of the paper, with figures and the claims table.
    Reproduce(reproduce::ReproduceArgs),
    /// Design an intervention (braces, orthoses, weights, botulinum toxin, stimulation) from a spec.
    Design(design::DesignArgs),
    /// Evaluate a plan given by hand (every device's `value` or `reductions`) and flag tremor increases.
    Evaluate(design::EvaluateArgs),
    /// Screen each device alone, small and at its bound: where it lowers and raises tremor.
    Screen(design::ScreenArgs),
    /// Rank muscles for botulinum toxin or stimulation.
    Rank(rank::RankArgs),
    /// A plan on a sampled population: probability of benefit, quantiles of every output's change, harm.
    Population(population::PopulationArgs),
    /// Gains along a path through posture space: one DH angle of a posture varied.
    Sweep(sweep::SweepArgs),
    /// Infer the muscle drive (with intervals) from recorded tremor: drive.csv for `rank --drive` and specs.
    Infer(infer::InferArgs),
    /// Tremor over time from a wearable sensor (TSDF or IMU CSV): windows.csv, summary.json/.md, tremor.svg.
    Tremor(tremor::TremorArgs),
    /// The planner against published intervention outcomes (data/validation/outcomes.csv): validation.csv/.md/.svg.
    Validate(validate::ValidateArgs),
    /// Write a plainly synthetic patient recording, simulated in the time domain (.mot or .csv).
    Simulate(simulate::SimulateArgs),
}

/// Runs a parsed command line.
pub fn run(cli: Cli, console: &mut Console) -> Result<Outcome> {
    match cli.command {
        Command::Gains(a) => gains::run(a, console),
        Command::Model(c) => model::run(c, console),
        Command::Sensitivity(a) => sensitivity::run(a, console),
        Command::Robustness(a) => robustness::run(a, console),
        Command::Reproduce(a) => reproduce::run(a, console),
        Command::Design(a) => design::design(a, console),
        Command::Evaluate(a) => design::evaluate(a, console),
        Command::Screen(a) => design::screen_cmd(a, console),
        Command::Rank(a) => rank::run(a, console),
        Command::Sweep(a) => sweep::run(a, console),
        Command::Infer(a) => infer::run(a, console),
        Command::Simulate(a) => simulate::run(a, console),
        Command::Tremor(a) => tremor::run(a, console),
        Command::Population(a) => population::run(a, console),
        Command::Validate(a) => validate::run(a, console),
    }
}

/// The whole program on given arguments and writers; returns the exit code (0 ok, 1 failed check or
/// computation, 2 usage or input error; a broken standard output is a quiet 0). The binary calls it with the
/// process's arguments and streams; tests call it in-process.
///
/// ```
/// let (mut out, mut err) = (Vec::new(), Vec::new());
/// let code = tremorplan::cli::main_with(["tremorplan", "gains", "--posture", "1"], &mut out, &mut err, false);
/// assert_eq!(code, 0);
/// assert!(String::from_utf8(out).unwrap().starts_with("posture,posture_name,frequency_hz"));
/// ```
pub fn main_with<I, T>(args: I, out: &mut dyn Write, err: &mut dyn Write, progress: bool) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            // Help and version go to standard output with exit 0; usage errors to standard error with 2.
            let text = e.render().to_string();
            let (stream, code): (&mut dyn Write, u8) = if e.use_stderr() { (err, 2) } else { (out, 0) };
            let _ = stream.write_all(text.as_bytes()).and_then(|_| stream.flush());
            return code;
        }
    };
    let mut console = Console::new(out, err, progress);
    match run(cli, &mut console) {
        Ok(Outcome::Ok) => 0,
        Ok(Outcome::CheckFailed) => 1,
        Err(Error::BrokenPipe) => 0,
        Err(e) => {
            console.note(&format!("error: {e}"));
            if e.is_input_error() { 2 } else { 1 }
        }
    }
}
