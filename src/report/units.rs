//! Numbers as a clinician reads them: joint rotation in degrees and hand displacement in millimetres (the tool
//! computes and stores both in SI, rad and m), with three significant digits.

use crate::propagation::Stage;

/// The unit amplitudes of `stage` are shown in: `°` for joint rotation, `mm` for hand displacement.
pub fn display_unit(stage: Stage) -> &'static str {
    match stage {
        Stage::Hand => "mm",
        _ => "°",
    }
}

/// An SI amplitude (rad, or m for the hand) in the display unit, with three significant digits.
///
/// ```
/// use tremorplan::report::units::amplitude_text;
/// use tremorplan::Stage;
/// assert_eq!(amplitude_text(0.0246, Stage::Rotation), "1.41°");
/// assert_eq!(amplitude_text(0.011691, Stage::Hand), "11.7 mm");
/// ```
pub fn amplitude_text(value: f64, stage: Stage) -> String {
    match stage {
        Stage::Hand => format!("{} mm", significant(1e3 * value, 3)),
        _ => format!("{}°", significant(value.to_degrees(), 3)),
    }
}

pub use crate::output::significant;

/// A relative change in percent with its sign, one decimal (`+1.4 %`), or `new (was 0)` when undefined.
pub fn pct_text(p: Option<f64>) -> String {
    match p {
        Some(p) => format!("{p:+.1} %"),
        None => "new (was 0)".into(),
    }
}
