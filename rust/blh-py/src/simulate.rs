//! One oscillator: validation of the model-layer objects, loads evaluated, one record.

use blh::{BlhParams, Distribution, IntegratorOptions, Load};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

use crate::boundary::{Wrap, invalid, vec1};
use crate::columns::record_dict;
use crate::detach::run_detached;
use crate::errors::PyBlhError;

/// Validates a `BLHParams`; raises InvalidArgumentError naming the field.
#[pyfunction]
pub fn validate_params(params: Wrap<BlhParams>) -> Result<(), PyBlhError> {
    Ok(params.0.validate()?)
}

/// Validates a load (reading it builds and checks it).
#[pyfunction]
pub fn validate_load(load: Wrap<Arc<dyn Load>>) {
    let _ = load;
}

/// Exact (mean, std) of a distribution.
#[pyfunction]
pub fn distribution_moments(distribution: Wrap<Distribution>) -> (f64, f64) {
    distribution.0.moments()
}

/// f(t) of a load at the times `t`.
#[pyfunction]
pub fn evaluate_load<'py>(
    py: Python<'py>,
    load: Wrap<Arc<dyn Load>>,
    t: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let t = vec1(&t);
    // a record is not extrapolated: outside its span the load is undefined
    let (start, end) = load.0.span();
    let slack = 1e-9 * start.abs().max(end.abs()).max(1.0);
    if let Some(&ti) = t
        .iter()
        .find(|&&ti| !(ti >= start - slack && ti <= end + slack))
    {
        return Err(invalid(
            "t",
            format!("t = {ti} is outside the load's record [{start}, {end}]"),
        ));
    }
    let out = run_detached(py, || {
        Ok(t.iter().map(|&ti| load.0.force(ti)).collect::<Vec<f64>>())
    })?;
    if let Some(i) = out.iter().position(|f| !f.is_finite()) {
        return Err(invalid(
            "load",
            format!("f(t) = {} is not finite at t = {}", out[i], t[i]),
        ));
    }
    Ok(out.into_pyarray(py))
}

/// Simulates one BLH oscillator; returns a dict of arrays, events and summaries.
#[pyfunction]
#[pyo3(signature = (*, params, load, duration, dt, options))]
pub fn simulate<'py>(
    py: Python<'py>,
    params: Wrap<BlhParams>,
    load: Wrap<Arc<dyn Load>>,
    duration: f64,
    dt: f64,
    options: Wrap<IntegratorOptions>,
) -> PyResult<Bound<'py, PyDict>> {
    let rec = run_detached(py, || {
        blh::simulate(&params.0, &*load.0, duration, dt, &options.0)
    })?;
    record_dict(py, rec)
}
