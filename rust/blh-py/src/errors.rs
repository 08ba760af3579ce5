//! The one place where Rust errors become Python exceptions. The exception classes live
//! in `blh_rs.exceptions` (so they can subclass both `BlhError` and `ValueError`);
//! each raised instance carries `kind` and the variant's structured fields.

use blh::BlhError;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Newtype for the orphan rule: `Result<T, PyBlhError>` converts to `PyResult<T>`.
pub struct PyBlhError(pub BlhError);

impl From<BlhError> for PyBlhError {
    fn from(e: BlhError) -> Self {
        Self(e)
    }
}

/// The exception class of an error: the caller's argument errors
/// ([`BlhError::is_argument_error`]) are `InvalidArgumentError` or its subclass
/// `LoadCoverageError`, both `ValueError`s.
fn class_name(e: &BlhError) -> &'static str {
    if e.is_argument_error() {
        return match e {
            BlhError::LoadCoverage { .. } => "LoadCoverageError",
            _ => "InvalidArgumentError",
        };
    }
    match e {
        BlhError::InvalidParameter { .. }
        | BlhError::InvalidInput { .. }
        | BlhError::LoadCoverage { .. }
        | BlhError::MemoryLimit { .. } => unreachable!("argument errors are classed above"),
        BlhError::RankDeficient { .. } => "RankDeficientError",
        BlhError::TooFewPoints { .. }
        | BlhError::ZeroRange { .. }
        | BlhError::Denormalization { .. } => "IdentificationError",
        BlhError::StepLimit { .. } | BlhError::EventLimit { .. } => "SimulationError",
        BlhError::Diverged { .. } => "DivergenceError",
        BlhError::AcceptanceTooLow { .. } => "SamplingError",
        BlhError::Cancelled => "CancelledError",
        BlhError::Internal(_) => "InternalError",
    }
}

fn fields<'py>(py: Python<'py>, e: &BlhError) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match e {
        BlhError::InvalidParameter {
            name,
            value,
            allowed,
        } => {
            d.set_item("parameter", *name)?;
            d.set_item("value", *value)?;
            d.set_item("allowed", *allowed)?;
        }
        BlhError::InvalidInput { name, reason } => {
            d.set_item("parameter", *name)?;
            d.set_item("reason", reason)?;
        }
        BlhError::LoadCoverage { start, end, needed } => {
            d.set_item("parameter", "load")?;
            d.set_item("start", *start)?;
            d.set_item("end", *end)?;
            d.set_item("needed", *needed)?;
        }
        BlhError::RankDeficient { rank, n_coef } => {
            d.set_item("rank", *rank)?;
            d.set_item("n_coef", *n_coef)?;
        }
        BlhError::TooFewPoints { n_points, n_coef } => {
            d.set_item("n_points", *n_points)?;
            d.set_item("n_coef", *n_coef)?;
        }
        BlhError::ZeroRange { name, .. } => d.set_item("parameter", *name)?,
        BlhError::StepLimit { limit, t } | BlhError::EventLimit { limit, t } => {
            d.set_item("limit", *limit)?;
            d.set_item("t", *t)?;
        }
        BlhError::Diverged { t, reason } => {
            d.set_item("t", *t)?;
            d.set_item("reason", reason)?;
        }
        BlhError::MemoryLimit { name, bytes, .. } => {
            d.set_item("parameter", *name)?;
            d.set_item("bytes", *bytes)?;
        }
        _ => {}
    }
    Ok(d)
}

/// Builds the Python exception for `e` (falls back to RuntimeError if the Python
/// package cannot be imported, which only happens when `_core` is used on its own).
pub fn to_pyerr(py: Python<'_>, e: &BlhError) -> PyErr {
    let build = || -> PyResult<PyErr> {
        let module = py.import("blh_rs.exceptions")?;
        let cls = module.getattr(class_name(e))?;
        let exc = cls.call1((e.to_string(),))?;
        exc.setattr("kind", e.kind())?;
        for (k, v) in fields(py, e)?.iter() {
            exc.setattr(k.extract::<String>()?.as_str(), v)?;
        }
        Ok(PyErr::from_value(exc))
    };
    build().unwrap_or_else(|_| PyRuntimeError::new_err(e.to_string()))
}

impl From<PyBlhError> for PyErr {
    fn from(e: PyBlhError) -> Self {
        Python::attach(|py| to_pyerr(py, &e.0))
    }
}
