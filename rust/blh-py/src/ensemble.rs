//! Monte Carlo ensembles: parameters drawn per sample, and samples run in chunks into
//! the output columns.

use blh::ensemble::{Ensemble, ParameterSource, check_memory, status, summarize_sample};
use blh::{FitOptions, IntegratorOptions, Load, TimeGrid};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

use crate::boundary::{Name, Wrap, invalid, realization_load};
use crate::columns::{Columns, flat_array, make_row, record_array_count};
use crate::detach::run_detached;
use crate::errors::PyBlhError;

/// Parameters of samples [start, stop) of a parameter source: (params (n, 6), codes, messages).
#[pyfunction]
#[pyo3(signature = (source, *, start, stop))]
pub fn sample_parameters<'py>(
    py: Python<'py>,
    source: Wrap<ParameterSource>,
    start: usize,
    stop: usize,
) -> PyResult<(Bound<'py, PyAny>, Vec<u8>, Vec<String>)> {
    let src = source.0;
    src.validate().map_err(PyBlhError)?;
    check_start_stop(start, stop)?;
    check_memory(
        "the parameter array",
        stop - start,
        48,
        "draw fewer samples at a time",
    )
    .map_err(PyBlhError)?;
    let rows = run_detached(py, || {
        Ok((start..stop)
            .map(|i| src.params(i).and_then(|p| p.validate().map(|_| p)))
            .collect::<Vec<_>>())
    })?;
    let mut flat = Vec::with_capacity(rows.len() * 6);
    let mut codes = Vec::with_capacity(rows.len());
    let mut msgs = Vec::with_capacity(rows.len());
    for r in rows {
        match r {
            Ok(p) => {
                flat.extend(p.to_array());
                codes.push(status::OK);
                msgs.push("ok".to_string());
            }
            Err(e) => {
                flat.extend([f64::NAN; 6]);
                codes.push(status::PARAMETERS);
                msgs.push(format!("parameters: {e}"));
            }
        }
    }
    let n = codes.len();
    Ok((flat_array(py, n, 6, flat), codes, msgs))
}

/// The per-sample fit of an ensemble: its outputs keep no covariance and no singular
/// values, so none is computed and the condition number is estimated.
pub(crate) fn per_sample_fit(fit: Option<Wrap<FitOptions>>) -> Option<FitOptions> {
    fit.map(|f| FitOptions {
        covariance: false,
        condition_number: blh::ConditionNumber::Estimate,
        ..f.0
    })
}

pub(crate) fn check_start_stop(start: usize, stop: usize) -> PyResult<()> {
    if start > stop {
        return Err(invalid(
            "start",
            format!("start {start} is after stop {stop}"),
        ));
    }
    Ok(())
}

/// Runs samples [start, stop) of an ensemble; returns a dict of per-sample arrays.
#[pyfunction]
#[pyo3(signature = (*, source, load, duration, dt, options, start, stop, fit, keep_records, n_threads, chunk_size, progress=None, test_panic_at=None, load_per_sample=false, record_arrays=None))]
#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
pub fn run_ensemble<'py>(
    py: Python<'py>,
    source: Wrap<ParameterSource>,
    load: Bound<'py, PyAny>,
    duration: f64,
    dt: f64,
    options: Wrap<IntegratorOptions>,
    start: usize,
    stop: usize,
    fit: Option<Wrap<FitOptions>>,
    keep_records: bool,
    n_threads: usize,
    chunk_size: usize,
    progress: Option<Bound<'py, PyAny>>,
    test_panic_at: Option<usize>,
    load_per_sample: bool,
    record_arrays: Option<Name<blh::RecordArrays>>,
) -> PyResult<Bound<'py, PyDict>> {
    let per_sample = if load_per_sample {
        Some(realization_load(&load)?)
    } else {
        None
    };
    let load: Wrap<Arc<dyn Load>> = load.extract()?;
    let load = load.0;
    let fit_opts = per_sample_fit(fit);
    let grid = TimeGrid::new(duration, dt).map_err(PyBlhError)?;
    check_start_stop(start, stop)?;
    let n = stop - start;
    // per-sample arrays always kept: params, summaries, fit forms
    let p = fit_opts.map_or(0, |f| f.n_coef());
    check_memory(
        "the per-sample summaries",
        n,
        8 * (6 + 12 + 3 * p + 8),
        "run fewer samples at a time, or stream them with accumulate_ensemble",
    )
    .map_err(PyBlhError)?;
    // records that are not returned need only what the fit and the summaries read
    let arrays = if keep_records {
        record_arrays.map_or(blh::RecordArrays::All, |a| a.0)
    } else {
        blh::RecordArrays::FitInputs
    };
    if keep_records {
        check_memory(
            "the records (n x samples x their arrays)",
            n,
            8 * record_array_count(arrays) * grid.n_times(),
            "keep summaries only (sink=\"summaries\"), record_arrays=\"fit_inputs\", or run fewer samples at a time",
        )
        .map_err(PyBlhError)?;
    }
    let mut ens = Ensemble::new(
        source.0,
        &*load,
        grid,
        IntegratorOptions {
            arrays,
            ..options.0
        },
    )
    .map_err(PyBlhError)?
    .with_test_panic(test_panic_at);
    if let Some(random) = per_sample {
        ens = ens.with_load_per_sample(random).map_err(PyBlhError)?;
    }
    let chunk = chunk_size.max(1);
    let m = grid.n_times();
    // each chunk's rows go straight into the output columns, so the peak memory is the
    // columns plus one chunk (not n Rows with their fits and record headers)
    let mut cols = Columns::new(n, p, keep_records.then_some((m, arrays)));
    let mut a = start;
    while a < stop {
        let b = (a + chunk).min(stop);
        let part = run_detached(py, || {
            ens.run(a..b, n_threads, None, |s| {
                make_row(summarize_sample(s, fit_opts.as_ref(), keep_records))
            })
        })?;
        for row in part {
            cols.push(row);
        }
        py.check_signals()?;
        if let Some(cb) = &progress {
            cb.call1((b - start, n))?;
        }
        a = b;
    }

    let d = PyDict::new(py);
    cols.set_items(py, &d)?;
    let t: Vec<f64> = (0..grid.n_times()).map(|i| grid.time(i)).collect();
    let f: Vec<f64> = t.iter().map(|&ti| load.force(ti)).collect();
    d.set_item("f", f.into_pyarray(py))?;
    d.set_item("t", t.into_pyarray(py))?;
    Ok(d)
}
