//! Prediction: identified models (surfaces and laws with memory) driven from rest under a
//! load, in parallel, into histories and per-model statuses.

use blh::fit::{Form, Ranges, Surface};
use blh::model_class::{self, ModelClass};
use blh::{BlhError, IntegratorOptions, Load, ModelLoad, SurfaceModel, TimeGrid};
use numpy::{IntoPyArray, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

use crate::boundary::{Name, Wrap, invalid, realization_load};
use crate::columns::{flat_array, set_statuses};
use crate::detach::run_detached;
use crate::errors::PyBlhError;
use crate::laws::rows;

/// Drives identified surfaces `m a + rhat(x, v) = f(t)` from rest, in parallel: one row
/// of `coefficients` (n, p) in `basis` and of `ranges` (n, 4) per model. Returns the
/// histories (n, T) (NaN rows for failed or diverged models), a status per model (0 ok,
/// 2 diverged or failed) with its message and the divergence time (NaN if none).
#[pyfunction]
#[pyo3(signature = (*, coefficients, ranges, basis, order, mass, load, duration, dt, options, form, divergence_limit, n_threads, load_per_sample=false, first_realization=0))]
#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
pub fn simulate_surfaces<'py>(
    py: Python<'py>,
    coefficients: PyReadonlyArray2<'py, f64>,
    ranges: PyReadonlyArray2<'py, f64>,
    basis: Name<blh::Basis>,
    order: (usize, usize),
    mass: f64,
    load: Bound<'py, PyAny>,
    duration: f64,
    dt: f64,
    options: Wrap<IntegratorOptions>,
    form: Name<Form>,
    divergence_limit: f64,
    n_threads: usize,
    load_per_sample: bool,
    first_realization: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let per_sample = if load_per_sample {
        Some(realization_load(&load)?)
    } else {
        None
    };
    let (basis, form) = (basis.0, form.0);
    let (c, rg) = (coefficients.as_array(), ranges.as_array());
    if rg.shape()[0] != c.shape()[0] || rg.shape()[1] != 4 {
        return Err(invalid(
            "ranges",
            format!("shape {:?} must be ({}, 4)", rg.shape(), c.shape()[0]),
        ));
    }
    let mut models = Vec::with_capacity(c.shape()[0]);
    for (row, r) in c.rows().into_iter().zip(rg.rows()) {
        let surface = Surface::new(
            basis,
            order.0,
            order.1,
            row.to_vec(),
            Ranges {
                x_mid: r[0],
                x_half: r[1],
                v_mid: r[2],
                v_half: r[3],
            },
        )
        .map_err(PyBlhError)?;
        models.push(SurfaceModel::new(surface, form, divergence_limit).map_err(PyBlhError)?);
    }
    let load: Wrap<Arc<dyn Load>> = load.extract()?;
    let grid = TimeGrid::new(duration, dt).map_err(PyBlhError)?;
    let load = match &per_sample {
        None => ModelLoad::Shared(&*load.0),
        Some(random) => ModelLoad::PerRealization {
            load: random,
            first: first_realization,
        },
    };
    drive(py, &models, mass, load, grid, &options.0, n_threads)
}

/// Drives identified laws of one class from rest under a load, in parallel: one row of
/// `parameters` (n, p) per model. Returns the histories (n, T) (NaN rows for failed
/// models), a status per model (0 ok, 2 diverged or failed) with its message, and per
/// model peak |x|, the residual displacement x(T) and the hysteretic energy.
#[pyfunction]
#[pyo3(signature = (*, model, parameters, thresholds, mass, load, duration, dt, options, n_threads))]
#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
pub fn simulate_laws<'py>(
    py: Python<'py>,
    model: Name<ModelClass>,
    parameters: PyReadonlyArray2<'py, f64>,
    thresholds: Vec<f64>,
    mass: f64,
    load: Wrap<Arc<dyn Load>>,
    duration: f64,
    dt: f64,
    options: Wrap<IntegratorOptions>,
    n_threads: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let class = model.0;
    let rows = rows(&parameters, "parameters")?;
    let grid = TimeGrid::new(duration, dt).map_err(PyBlhError)?;
    let opts = options.0;
    let load = ModelLoad::Shared(&*load.0);
    fn built<M>(models: blh::Result<Vec<M>>) -> PyResult<Vec<M>> {
        models.map_err(|e| PyBlhError(e).into())
    }
    match class {
        ModelClass::Bilinear => {
            let models = built(
                rows.iter()
                    .map(|p| model_class::bilinear_from(p, mass))
                    .collect(),
            )?;
            drive(py, &models, mass, load, grid, &opts, n_threads)
        }
        ModelClass::PrandtlIshlinskii => {
            let models = built(
                rows.iter()
                    .map(|p| model_class::prandtl_ishlinskii_from(p, &thresholds))
                    .collect(),
            )?;
            drive(py, &models, mass, load, grid, &opts, n_threads)
        }
        ModelClass::BoucWen => {
            let models = built(rows.iter().map(|p| model_class::bouc_wen_from(p)).collect())?;
            drive(py, &models, mass, load, grid, &opts, n_threads)
        }
        ModelClass::Chebyshev => Err(invalid(
            "model",
            "Chebyshev surfaces are driven by simulate_surfaces",
        )),
    }
}

/// Drives `models` (any law) from rest under `load`, detached and in parallel, into the
/// output dict of [`driven_dict`]: the one path of `simulate_laws` and `simulate_surfaces`.
pub(crate) fn drive<'py, M: blh::RestoringForce>(
    py: Python<'py>,
    models: &[M],
    mass: f64,
    load: ModelLoad<'_>,
    grid: TimeGrid,
    opts: &blh::IntegratorOptions,
    n_threads: usize,
) -> PyResult<Bound<'py, PyDict>> {
    blh::ensemble::check_memory(
        "the model records (n x samples x 4 arrays)",
        models.len(),
        8 * 4 * grid.n_times(),
        "drive fewer models at a time",
    )
    .map_err(PyBlhError)?;
    let (n, m) = (models.len(), grid.n_times());
    let mut bufs: Vec<Vec<f64>> = (0..4).map(|_| vec![f64::NAN; n * m]).collect();
    let out = run_detached(py, || {
        let [x, v, a, r] = &mut bufs[..] else {
            unreachable!("four buffers")
        };
        blh::simulate_models_into(models, mass, load, grid, opts, n_threads, x, v, a, r)
    })?;
    driven_dict(py, bufs, &out, grid)
}

/// The outputs of driving n models: histories x, v, a, r (n, T) and t (T,), a status per
/// model (0 ok, 2 diverged or failed) with its message and divergence time, and per model
/// peak |x| (events included), the residual displacement x(T), the hysteretic energy and
/// the input work.
pub(crate) fn driven_dict<'py>(
    py: Python<'py>,
    bufs: Vec<Vec<f64>>,
    out: &[blh::Result<blh::Summary>],
    grid: TimeGrid,
) -> PyResult<Bound<'py, PyDict>> {
    let (n, m) = (out.len(), grid.n_times());
    let d = PyDict::new(py);
    let last: Vec<f64> = (0..n).map(|i| bufs[0][(i + 1) * m - 1]).collect();
    for (name, buf) in ["x", "v", "a", "r"].iter().zip(bufs) {
        d.set_item(*name, flat_array(py, n, m, buf))?;
    }
    let summary = |f: fn(&blh::Summary) -> f64| -> Vec<f64> {
        out.iter().map(|s| s.as_ref().map_or(f64::NAN, f)).collect()
    };
    d.set_item("peak_x", summary(|s| s.peak_x).into_pyarray(py))?;
    d.set_item(
        "hysteretic_energy",
        summary(|s| s.hysteretic_energy).into_pyarray(py),
    )?;
    d.set_item("input_work", summary(|s| s.input_work).into_pyarray(py))?;
    d.set_item(
        "residual_x",
        out.iter()
            .zip(last)
            .map(|(s, x)| if s.is_ok() { x } else { f64::NAN })
            .collect::<Vec<f64>>()
            .into_pyarray(py),
    )?;
    set_statuses(py, &d, out, blh::ensemble::status::SIMULATION, "simulation")?;
    d.set_item(
        "divergence_time",
        out.iter()
            .map(|r| match r {
                Err(BlhError::Diverged { t, .. }) => *t,
                _ => f64::NAN,
            })
            .collect::<Vec<f64>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "t",
        (0..m)
            .map(|i| grid.time(i))
            .collect::<Vec<f64>>()
            .into_pyarray(py),
    )?;
    Ok(d)
}
