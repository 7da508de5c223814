//! Typed errors. Every error that comes from user input names the file and, where it applies, the line and
//! column, and says what was expected.

use std::fmt;
use std::path::PathBuf;

/// Where in an input a problem was found: a file and, for text tables, a 1-based line and column.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file as the user would name it (a path, or `embedded:<model>/<file>` for built-in models).
    pub file: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// 1-based character column, when known.
    pub column: Option<usize>,
}

impl Location {
    /// A location covering a whole file.
    pub fn file(file: impl Into<String>) -> Self {
        Location {
            file: file.into(),
            line: None,
            column: None,
        }
    }

    /// A location at a line and column of a file.
    pub fn at(file: impl Into<String>, line: usize, column: usize) -> Self {
        Location {
            file: file.into(),
            line: Some(line),
            column: Some(column),
        }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
            if let Some(column) = self.column {
                write!(f, ":{column}")?;
            }
        }
        Ok(())
    }
}

/// Errors from loading, validating or using a model, and from reading any user input.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// A directory given on the command line or in a file does not exist.
    #[error("{path}: no such directory")]
    NoSuchDirectory {
        /// The path as given.
        path: PathBuf,
    },
    /// A required file is missing from a model directory.
    #[error("{location}: missing file ({why})")]
    MissingFile {
        /// The file that should exist.
        location: Location,
        /// Why it is required.
        why: String,
    },
    /// Text that does not parse: what was expected and what was found.
    #[error("{location}: expected {expected}, found {found}")]
    Parse {
        /// Where.
        location: Location,
        /// What the parser expected.
        expected: String,
        /// What it found (quoted where it is text).
        found: String,
    },
    /// Well-formed input whose values are not acceptable (asymmetric matrix, implausible moment arm, ...).
    #[error("{location}: {message}")]
    Invalid {
        /// Where.
        location: Location,
        /// What is wrong and what is acceptable.
        message: String,
    },
    /// A name that is not one of the valid names (muscle, DOF, segment, model, ...).
    #[error("{location}unknown {kind} `{name}`; valid {plural}: {valid}", location = .location.as_ref().map(|l| format!("{l}: ")).unwrap_or_default(), plural = plural(kind))]
    UnknownName {
        /// Where the name was given, if in a file.
        location: Option<Location>,
        /// What kind of name (muscle, DOF, ...).
        kind: &'static str,
        /// The name given.
        name: String,
        /// The valid names, comma-separated.
        valid: String,
    },
    /// A command-line option or a named setting whose value is not acceptable.
    #[error("{option}: {message}")]
    Usage {
        /// The option (`--posture`, `--samples`, ...).
        option: String,
        /// What is wrong and what is acceptable.
        message: String,
    },
    /// A request larger than the stated limit, refused before any work or allocation.
    #[error("{what}: {size} is more than the limit of {limit}{estimate}", estimate = .estimate.as_ref().map(|e| format!(" ({e})")).unwrap_or_default())]
    TooLarge {
        /// What was requested, with where it came from.
        what: String,
        /// The requested size.
        size: String,
        /// The limit.
        limit: String,
        /// An estimate of the cost, if known (time, memory).
        estimate: Option<String>,
    },
    /// A request the model cannot serve (e.g. the hand stage of a model without a hand Jacobian).
    #[error("model {model}: {message}")]
    ModelLacks {
        /// The model's name.
        model: String,
        /// What is missing and what needs it.
        message: String,
    },
    /// A computation that has no finite answer (a singular impedance at a resonance).
    #[error("{0}")]
    Numerical(String),
    /// A non-finite number found in a result before it was written: a defect or an input that escaped
    /// validation; nothing is written.
    #[error("{what}: non-finite value {value} at `{path}`; nothing was written")]
    NonFinite {
        /// The result being written.
        what: String,
        /// Where in it (field path).
        path: String,
        /// The value.
        value: f64,
    },
    /// An output could not be rendered (serialization or drawing).
    #[error("rendering {what}: {message}")]
    Render {
        /// The output.
        what: String,
        /// The renderer's message.
        message: String,
    },
    /// An optimization problem that the solver reports as infeasible or failed.
    #[error("{0}")]
    Solver(String),
    /// Standard output was closed by its reader (a broken pipe): the run stops quietly with exit code 0.
    #[error("broken pipe")]
    BrokenPipe,
}

/// The plural of a kind of name, for messages (`axis` → `axes`, `analysis` → `analyses`, `DOF` → `DOF`).
///
/// ```
/// assert_eq!(tremorplan::error::plural("hand axis"), "hand axes");
/// assert_eq!(tremorplan::error::plural("analysis"), "analyses");
/// assert_eq!(tremorplan::error::plural("muscle"), "muscles");
/// assert_eq!(tremorplan::error::plural("DOF"), "DOF");
/// ```
pub fn plural(kind: &str) -> String {
    if kind.ends_with("DOF") {
        kind.to_string()
    } else if let Some(stem) = kind.strip_suffix("is") {
        format!("{stem}es")
    } else if kind.ends_with('s') || kind.ends_with('x') {
        format!("{kind}es")
    } else {
        format!("{kind}s")
    }
}

/// `n` and a noun, with the noun plural unless `n` is 1: `count(1, "posture")` is `1 posture`.
///
/// ```
/// assert_eq!(tremorplan::error::count(1, "posture"), "1 posture");
/// assert_eq!(tremorplan::error::count(7, "posture"), "7 postures");
/// ```
pub fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {}", plural(noun))
    }
}

/// Result alias for tremorplan.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// An [`Error::UnknownName`] listing the valid names.
    pub fn unknown<S: AsRef<str>>(
        kind: &'static str,
        name: &str,
        valid: impl IntoIterator<Item = S>,
        location: Option<Location>,
    ) -> Self {
        let valid: Vec<String> = valid.into_iter().map(|s| s.as_ref().to_string()).collect();
        Error::UnknownName {
            location,
            kind,
            name: name.to_string(),
            valid: valid.join(", "),
        }
    }

    /// The same error, an [`Error::UnknownName`] placed at `location` (where the name was read); any other
    /// error unchanged.
    ///
    /// ```
    /// use tremorplan::error::{Error, Location};
    /// let e = Error::unknown("segment", "shin", ["hand"], None).located(Location::at("spec.toml", 3, 11));
    /// assert!(e.to_string().starts_with("spec.toml:3:11: unknown segment `shin`"), "{e}");
    /// ```
    pub fn located(self, location: Location) -> Self {
        match self {
            Error::UnknownName { kind, name, valid, .. } => Error::UnknownName {
                location: Some(location),
                kind,
                name,
                valid,
            },
            other => other,
        }
    }

    /// A [`Error::Usage`] for a command-line option.
    pub fn usage(option: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Usage {
            option: option.into(),
            message: message.into(),
        }
    }

    /// A [`Error::Render`] for an output.
    pub fn render(what: impl Into<String>, message: impl std::fmt::Display) -> Self {
        Error::Render {
            what: what.into(),
            message: message.to_string(),
        }
    }

    /// True for errors caused by the user's input or environment (exit code 2: a bad file, option or value, a
    /// full disk), false for failed computations, solver failures and defects (exit code 1).
    pub fn is_input_error(&self) -> bool {
        !matches!(
            self,
            Error::Solver(_) | Error::Numerical(_) | Error::NonFinite { .. } | Error::Render { .. }
        )
    }
}
