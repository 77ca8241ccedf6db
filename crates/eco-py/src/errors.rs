//! One exception hierarchy for every eco-core error: `ecotraj.EcoError(ValueError)` and its
//! subclasses. Each exception carries the structured fields of its Rust error as attributes.

use eco_core::EcoError as CoreError;
use pyo3::exceptions::{PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;

pyo3::create_exception!(ecotraj, EcoError, PyValueError, "Base class of every ecotraj error (a ValueError).");
pyo3::create_exception!(
    ecotraj,
    InvalidParameterError,
    EcoError,
    "A numeric parameter is out of its valid range; `.parameter` names it."
);
pyo3::create_exception!(
    ecotraj,
    DataError,
    EcoError,
    "A data file (cycle, road) cannot be read or has bad content; `.path` and `.line` locate it."
);
pyo3::create_exception!(
    ecotraj,
    UnknownNameError,
    EcoError,
    "A name (cycle, vehicle, road, planner, preset) is not known; `.kind`, `.name` and `.known` say which."
);
pyo3::create_exception!(ecotraj, SolverError, EcoError, "The optimisation back end refused the problem data.");
pyo3::create_exception!(
    ecotraj,
    PlannerError,
    EcoError,
    "A Python planner broke the planner protocol (bad keys, lengths, values or status)."
);
pyo3::create_exception!(ecotraj, InternalError, EcoError, "A bug inside ecotraj (please report it).");

/// Builds an exception of class `T` with `message` and the given attributes.
fn with_attrs<T: pyo3::PyTypeInfo>(py: Python<'_>, message: String, attrs: &[(&str, Py<PyAny>)]) -> PyErr {
    let err = PyErr::new::<T, _>(message);
    let value = err.value(py);
    for (k, v) in attrs {
        // Setting an attribute on a fresh exception instance cannot fail in practice; if it
        // did, the exception is still raised with its message.
        let _ = value.setattr(*k, v.clone_ref(py));
    }
    err
}

/// Maps an eco-core error to its Python exception.
pub fn to_py(e: CoreError) -> PyErr {
    Python::attach(|py| {
        let message = e.to_string();
        let obj = |x: &dyn ToPy| x.to_py(py);
        match &e {
            CoreError::InvalidParameter { name, .. } => {
                with_attrs::<InvalidParameterError>(py, message, &[("parameter", obj(name))])
            }
            CoreError::InvalidData { path, line, .. } => {
                with_attrs::<DataError>(py, message, &[("path", obj(&path.display().to_string())), ("line", obj(line))])
            }
            CoreError::Io { path, .. } => with_attrs::<DataError>(
                py,
                message,
                &[("path", obj(&path.display().to_string())), ("line", obj(&None::<usize>))],
            ),
            CoreError::UnknownName { kind, name, known } => with_attrs::<UnknownNameError>(
                py,
                message,
                &[("kind", obj(&kind.to_string())), ("name", obj(name)), ("known", obj(known))],
            ),
            CoreError::Interrupted { .. } => PyKeyboardInterrupt::new_err(message),
            CoreError::Solver(_) => PyErr::new::<SolverError, _>(message),
            _ => PyErr::new::<EcoError, _>(message),
        }
    })
}

/// An invalid parameter raised from the binding layer itself.
pub fn invalid(name: &str, reason: impl Into<String>) -> PyErr {
    to_py(CoreError::InvalidParameter { name: name.into(), reason: reason.into() })
}

/// A planner-protocol violation.
pub fn planner_error(message: impl Into<String>) -> PyErr {
    PyErr::new::<PlannerError, _>(message.into())
}

/// Small helper to turn the attribute values above into Python objects.
trait ToPy {
    fn to_py(&self, py: Python<'_>) -> Py<PyAny>;
}

impl ToPy for String {
    fn to_py(&self, py: Python<'_>) -> Py<PyAny> {
        pyo3::types::PyString::new(py, self).into_any().unbind()
    }
}

impl ToPy for Option<usize> {
    fn to_py(&self, py: Python<'_>) -> Py<PyAny> {
        match self {
            Some(l) => l.into_pyobject(py).map(|x| x.into_any().unbind()).unwrap_or_else(|_| py.None()),
            None => py.None(),
        }
    }
}
