//! Streaming statistics of ensembles: one block of samples folded into an accumulator,
//! the fixed reduction tree over blocks, and the statistics of a merged accumulator.

use blh::ensemble::{Ensemble, ParameterSource};
use blh::{FitOptions, IntegratorOptions, Load, TimeGrid};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::sync::Arc;

use crate::boundary::{Wrap, invalid};
use crate::columns::flat_array;
use crate::detach::run_detached;
use crate::ensemble::{check_start_stop, per_sample_fit};
use crate::errors::PyBlhError;

/// Accumulates samples [start, stop) of an ensemble as one block (see
/// `blh::accumulate`): returns the accumulator as bytes and, if asked, the per-sample
/// parameters, statuses and scalars.
#[pyfunction]
#[pyo3(signature = (*, source, load, duration, dt, options, start, stop, fit, n_threads, alpha, min_value, history_bands, keep_samples))]
#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
pub fn accumulate_block<'py>(
    py: Python<'py>,
    source: Wrap<ParameterSource>,
    load: Wrap<Arc<dyn Load>>,
    duration: f64,
    dt: f64,
    options: Wrap<IntegratorOptions>,
    start: usize,
    stop: usize,
    fit: Option<Wrap<FitOptions>>,
    n_threads: usize,
    alpha: f64,
    min_value: f64,
    history_bands: bool,
    keep_samples: bool,
) -> PyResult<(Bound<'py, PyBytes>, Option<Bound<'py, PyDict>>)> {
    let fit_opts = per_sample_fit(fit);
    let grid = TimeGrid::new(duration, dt).map_err(PyBlhError)?;
    check_start_stop(start, stop)?;
    let statistics = blh::accumulate::AccumulatorOptions {
        alpha,
        min_value,
        history_bands,
    };
    // the accumulator reads x and r of each record
    let opts = IntegratorOptions {
        arrays: blh::RecordArrays::FitInputs,
        ..options.0
    };
    let ens = Ensemble::new(source.0, &*load.0, grid, opts).map_err(PyBlhError)?;
    let (acc, samples) = run_detached(py, || {
        blh::accumulate::accumulate_block(
            &ens,
            start..stop,
            fit_opts.as_ref(),
            &statistics,
            n_threads,
            None,
            keep_samples,
        )
    })?;
    let bytes = PyBytes::new(py, &acc.to_bytes());
    let samples = match samples {
        None => None,
        Some(b) => {
            let d = PyDict::new(py);
            let n = b.status.len();
            d.set_item(
                "params",
                flat_array(py, n, 6, b.params.iter().flatten().copied().collect()),
            )?;
            d.set_item("status", b.status.into_pyarray(py))?;
            d.set_item(
                "scalars",
                flat_array(py, n, acc.scalar_names.len(), b.scalars),
            )?;
            d.set_item("scalar_names", acc.scalar_names.clone())?;
            Some(d)
        }
    };
    Ok((bytes, samples))
}

fn accumulator(bytes: &[u8]) -> PyResult<blh::accumulate::EnsembleAccumulator> {
    Ok(blh::accumulate::EnsembleAccumulator::from_bytes(bytes).map_err(PyBlhError)?)
}

/// The fixed pairwise reduction tree over block indices (`blh::accumulate::TreeReducer`).
#[pyclass(module = "blh_rs._core")]
pub struct BlockReducer(Option<blh::accumulate::TreeReducer>);

#[pymethods]
impl BlockReducer {
    #[new]
    fn new() -> Self {
        Self(Some(blh::accumulate::TreeReducer::new()))
    }

    /// Offers block `index` (accumulator bytes); blocks may come in any order.
    fn push(&mut self, index: usize, block: &[u8]) -> PyResult<()> {
        let acc = accumulator(block)?;
        let r = self
            .0
            .as_mut()
            .ok_or_else(|| invalid("reducer", "already finished"))?;
        Ok(r.push(index, acc).map_err(PyBlhError)?)
    }

    /// Blocks waiting for an earlier one.
    fn n_pending(&self) -> usize {
        self.0.as_ref().map_or(0, |r| r.n_pending())
    }

    /// The merged accumulator as bytes (None if no block was offered).
    fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyBytes>>> {
        let r = self
            .0
            .take()
            .ok_or_else(|| invalid("reducer", "already finished"))?;
        Ok(r.finish()
            .map_err(PyBlhError)?
            .map(|acc| PyBytes::new(py, &acc.to_bytes())))
    }
}

/// The statistics of an accumulator: counts, per-time moments of x and r, x quantile
/// bands at `quantiles`, and moments and quantiles of the scalars.
#[pyfunction]
pub fn accumulator_result<'py>(
    py: Python<'py>,
    acc: &[u8],
    quantiles: Vec<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let a = accumulator(acc)?;
    let d = PyDict::new(py);
    d.set_item("n_samples", a.n_samples)?;
    d.set_item("status_counts", a.status_counts.to_vec())?;
    let col = |ms: &[blh::accumulate::Moments],
               f: fn(&blh::accumulate::Moments) -> f64|
     -> Vec<f64> { ms.iter().map(f).collect() };
    for (name, ms) in [("x", &a.x), ("r", &a.r), ("scalar", &a.scalars)] {
        d.set_item(
            format!("{name}_count"),
            ms.iter()
                .map(|m| m.count)
                .collect::<Vec<u64>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            format!("{name}_mean"),
            col(ms, |m| if m.count > 0 { m.mean } else { f64::NAN }).into_pyarray(py),
        )?;
        d.set_item(
            format!("{name}_std"),
            col(ms, |m| m.variance().sqrt()).into_pyarray(py),
        )?;
        d.set_item(format!("{name}_min"), col(ms, |m| m.min).into_pyarray(py))?;
        d.set_item(format!("{name}_max"), col(ms, |m| m.max).into_pyarray(py))?;
    }
    let bands = |sketches: &[blh::accumulate::QuantileSketch]| -> PyResult<Vec<f64>> {
        let mut out = Vec::with_capacity(quantiles.len() * sketches.len());
        for &q in &quantiles {
            for s in sketches {
                out.push(s.quantile(q).map_err(PyBlhError)?);
            }
        }
        Ok(out)
    };
    d.set_item(
        "x_quantiles",
        flat_array(py, quantiles.len(), a.x_bands.len(), bands(&a.x_bands)?),
    )?;
    d.set_item(
        "scalar_quantiles",
        flat_array(
            py,
            quantiles.len(),
            a.scalars.len(),
            bands(&a.scalar_sketches)?,
        ),
    )?;
    d.set_item("scalar_names", a.scalar_names.clone())?;
    d.set_item(
        "alpha",
        a.scalar_sketches.first().map_or(f64::NAN, |s| s.alpha()),
    )?;
    Ok(d)
}

/// Per-time moments of time histories folded block by block (`blh::accumulate::Moments`:
/// Welford within a block, Chan's update across blocks), so a study's mean and standard
/// deviation histories come from the same accumulator as the streaming statistics.
#[pyclass(module = "blh_rs._core")]
pub struct HistoryMoments(pub(crate) Vec<blh::accumulate::Moments>);

#[pymethods]
impl HistoryMoments {
    #[new]
    fn new(n_times: usize) -> Self {
        Self(vec![blh::accumulate::Moments::default(); n_times])
    }

    /// Folds the rows of `histories` (n, T) whose `ok` is true, in row order.
    fn add(
        &mut self,
        histories: numpy::PyReadonlyArray2<'_, f64>,
        ok: numpy::PyReadonlyArray1<'_, bool>,
    ) -> PyResult<()> {
        let (h, ok) = (histories.as_array(), ok.as_array());
        if h.shape()[1] != self.0.len() || ok.len() != h.shape()[0] {
            return Err(invalid(
                "histories",
                format!(
                    "shape {:?} must be ({}, {}) with one ok flag a row",
                    h.shape(),
                    ok.len(),
                    self.0.len()
                ),
            ));
        }
        let mut block = vec![blh::accumulate::Moments::default(); self.0.len()];
        for (row, _) in h.rows().into_iter().zip(ok.iter()).filter(|(_, k)| **k) {
            for (m, &x) in block.iter_mut().zip(row.iter()) {
                m.add(x);
            }
        }
        for (m, b) in self.0.iter_mut().zip(&block) {
            m.merge(b);
        }
        Ok(())
    }

    /// Values folded so far (at the first time; every time has the same count).
    fn count(&self) -> u64 {
        self.0.first().map_or(0, |m| m.count)
    }

    /// The mean history (T,).
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        self.0
            .iter()
            .map(|m| m.mean)
            .collect::<Vec<f64>>()
            .into_pyarray(py)
    }

    /// The standard deviation history (T,), unbiased (NaN below two values).
    fn std<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        self.0
            .iter()
            .map(|m| m.variance().sqrt())
            .collect::<Vec<f64>>()
            .into_pyarray(py)
    }
}
