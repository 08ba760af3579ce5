//! Statistics of arrays already in hand: percentile bands, kernel density estimates and
//! truncated-normal quantiles.

use pyo3::prelude::*;

use crate::columns::flat_array;
use crate::detach::run_detached;

/// Percentiles over the samples (rows) of `histories` (n, T) at each time:
/// (len(percents), T), `numpy.percentile(histories, percents, axis=0)` bit for bit
/// (`blh::order_statistics`).
#[pyfunction]
#[pyo3(signature = (histories, percents, *, n_threads))]
pub fn column_percentiles<'py>(
    py: Python<'py>,
    histories: numpy::PyReadonlyArray2<'py, f64>,
    percents: Vec<f64>,
    n_threads: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let h = histories.as_array();
    let n_times = h.shape()[1];
    // copied in row order, so that the core reads a plain slice detached
    let values: Vec<f64> = h
        .as_slice()
        .map_or_else(|| h.iter().copied().collect(), <[f64]>::to_vec);
    let bands = run_detached(py, || {
        blh::order_statistics::column_percentiles(&values, n_times, &percents, n_threads)
    })?;
    Ok(flat_array(py, percents.len(), n_times, bands))
}

/// The Gaussian kernel density estimate of `samples` (n,) at `grid` (m,) with kernel
/// standard deviation `bandwidth` (`blh::density`): (m,).
#[pyfunction]
#[pyo3(signature = (samples, grid, *, bandwidth, n_threads))]
pub fn gaussian_kde<'py>(
    py: Python<'py>,
    samples: numpy::PyReadonlyArray1<'py, f64>,
    grid: numpy::PyReadonlyArray1<'py, f64>,
    bandwidth: f64,
    n_threads: usize,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let samples = samples.as_array().to_vec();
    let grid = grid.as_array().to_vec();
    let density = run_detached(py, || {
        blh::density::gaussian_kde(&samples, &grid, bandwidth, n_threads)
    })?;
    Ok(numpy::PyArray1::from_vec(py, density))
}

/// The quantiles at probabilities `q` (n,) of the standard normal truncated to `[a, b]`
/// (`blh::normal_tails`, accurate in far tails; `a = -inf, b = inf` for the plain normal):
/// (n,).
#[pyfunction]
#[pyo3(signature = (q, a, b))]
pub fn truncated_normal_quantiles<'py>(
    py: Python<'py>,
    q: numpy::PyReadonlyArray1<'py, f64>,
    a: f64,
    b: f64,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let q = q.as_array().to_vec();
    let x = run_detached(py, || {
        blh::normal_tails::truncated_normal_quantiles(&q, a, b)
    })?;
    Ok(numpy::PyArray1::from_vec(py, x))
}
