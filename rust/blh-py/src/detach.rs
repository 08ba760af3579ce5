//! Heavy work runs detached from the interpreter, so other Python threads go on and
//! Ctrl-C is seen between chunks; errors and caught panics become exceptions here.

use pyo3::prelude::*;
use std::panic::{AssertUnwindSafe, catch_unwind};

use crate::errors::to_pyerr;

/// Runs `f` detached from the interpreter; errors and caught panics become exceptions.
pub(crate) fn run_detached<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> blh::Result<T> + Send,
) -> PyResult<T> {
    match py.detach(|| catch_unwind(AssertUnwindSafe(f))) {
        Ok(Ok(t)) => Ok(t),
        Ok(Err(e)) => Err(to_pyerr(py, &e)),
        Err(payload) => Err(to_pyerr(
            py,
            &blh::BlhError::Internal(blh::parallel::panic_message(&*payload)),
        )),
    }
}
