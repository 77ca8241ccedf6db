//! Typed errors for bad input. A solve that merely does not converge is not an error:
//! it returns a plan with a status (see `planner::PlanStatus`).

use std::path::PathBuf;

/// Everything that can be wrong with what a caller hands to ecotraj.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EcoError {
    /// A numeric parameter is out of its valid range.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParameter {
        /// The parameter's name, dotted where it is a field (`cycle.speed`, `settings.dt`).
        name: String,
        /// What is wrong with its value, and the valid range.
        reason: String,
    },

    /// A data file (cycle, road, engine map) has bad content.
    #[error("{}{}: {reason}", path.display(), line.map(|l| format!(", line {l}")).unwrap_or_default())]
    InvalidData {
        /// The file, or the name given as its origin when the data came as text.
        path: PathBuf,
        /// The 1-based line of the offending row, if the fault is in one row.
        line: Option<usize>,
        /// What is wrong with the content.
        reason: String,
    },

    /// A file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file that could not be read.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },

    /// A name (cycle, vehicle, road, planner, preset) is not known.
    #[error("unknown {kind} `{name}` (known: {known})")]
    UnknownName {
        /// What kind of name it is: `cycle`, `vehicle`, `road`, `planner`, `preset`, ...
        kind: &'static str,
        /// The name as given.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },

    /// The run was stopped by its observer (a user's interrupt) after `step` of `steps`.
    #[error("interrupted after step {step} of {steps}")]
    Interrupted {
        /// The number of steps executed before the stop.
        step: usize,
        /// The run's total number of steps.
        steps: usize,
    },

    /// The optimisation back end refused the problem data (never a mere non-convergence).
    #[error("solver setup failed: {0}")]
    Solver(String),
}

impl EcoError {
    pub(crate) fn param(name: impl Into<String>, reason: impl Into<String>) -> Self {
        EcoError::InvalidParameter { name: name.into(), reason: reason.into() }
    }
    pub(crate) fn data(path: impl Into<PathBuf>, line: Option<usize>, reason: impl Into<String>) -> Self {
        EcoError::InvalidData { path: path.into(), line, reason: reason.into() }
    }
}

/// The result of every fallible eco-core call: the value, or an [`EcoError`].
pub type Result<T, E = EcoError> = std::result::Result<T, E>;

/// The text of the file at `path`, or an [`EcoError::Io`] naming it: how every input file is read.
pub(crate) fn read_text(path: &std::path::Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| EcoError::Io { path: path.to_path_buf(), source })
}

/// The file at `path` read with [`read_text`] and parsed by `parse` (its text, and the path
/// that its errors name).
pub(crate) fn parse_file<T>(
    path: &std::path::Path,
    parse: impl FnOnce(&str, &std::path::Path) -> Result<T>,
) -> Result<T> {
    parse(&read_text(path)?, path)
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(EcoError::param(name, format!("must be a finite number > 0, got {value}")))
    }
}

/// Checks that `value` is finite and not negative.
pub(crate) fn non_negative(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(EcoError::param(name, format!("must be a finite number >= 0, got {value}")))
    }
}

/// Checks that `value` is finite.
pub(crate) fn finite(name: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(EcoError::param(name, format!("must be finite, got {value}")))
    }
}

/// A setting written `name` or `name:X` with a number X (a forecast, a terminal cost): the name
/// and X. Errors: [`EcoError::InvalidParameter`] naming `setting` for an X that is no number.
pub(crate) fn name_and_number<'a>(setting: &str, text: &'a str) -> Result<(&'a str, Option<f64>)> {
    let Some((name, arg)) = text.split_once(':') else { return Ok((text, None)) };
    let x = arg
        .trim()
        .parse::<f64>()
        .map_err(|_| EcoError::param(setting, format!("{name}:X needs a number, got `{arg}`")))?;
    Ok((name, Some(x)))
}

/// The message a panic carried (a `&str` or a `String` payload), for the bindings, which turn
/// a panic into an internal error rather than let it unwind across the boundary.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without message".into())
}
