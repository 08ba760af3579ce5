//! The model classes with memory: fits of one record or a batch, the stop grid and its
//! cross-validated size, and the BLH-equivalent Bouc-Wen law. Options arrive as one Python object read by attribute
//! name (`blh_rs.identification.LawFitOptions`), so the protocol is named, not positional.

use blh::ensemble::status as code;
use blh::law_fit::{BlhFitOptions, BoucWenFitOptions, PiFitOptions};
use blh::model_class::{self, LawFit, LawFitOptions, ModelClass};
use blh::{BlhError, BlhParams};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::boundary::{Name, check_record_shapes, vec1};
use crate::columns::flat_array;
use crate::detach::run_detached;
use crate::errors::PyBlhError;

/// The options object of the Python layer, read by attribute.
#[derive(FromPyObject)]
pub struct PyLawFitOptions {
    #[pyo3(attribute("model"))]
    model: Name<ModelClass>,
    #[pyo3(attribute("dt"))]
    dt: f64,
    #[pyo3(attribute("thresholds"))]
    thresholds: Vec<f64>,
    #[pyo3(attribute("min_stiffness_fraction"))]
    min_stiffness_fraction: f64,
    #[pyo3(attribute("min_damping_fraction"))]
    min_damping_fraction: f64,
    #[pyo3(attribute("ridge"))]
    ridge: f64,
    #[pyo3(attribute("grid_points"))]
    grid_points: usize,
    #[pyo3(attribute("xtol"))]
    xtol: f64,
    #[pyo3(attribute("mass"))]
    mass: f64,
    #[pyo3(attribute("max_evaluations"))]
    max_evaluations: usize,
    #[pyo3(attribute("starts"))]
    starts: Vec<f64>,
    #[pyo3(attribute("z_substeps"))]
    z_substeps: usize,
}

impl PyLawFitOptions {
    fn core(&self) -> PyResult<LawFitOptions> {
        Ok(LawFitOptions {
            class: self.model.0,
            dt: self.dt,
            prandtl_ishlinskii: PiFitOptions {
                thresholds: self.thresholds.clone(),
                min_stiffness_fraction: self.min_stiffness_fraction,
                min_damping_fraction: self.min_damping_fraction,
                ridge: self.ridge,
            },
            bilinear: BlhFitOptions {
                grid_points: self.grid_points,
                xtol: self.xtol,
                mass: self.mass,
            },
            bouc_wen: BoucWenFitOptions {
                max_evaluations: self.max_evaluations,
                starts: self.starts.clone(),
                substeps: self.z_substeps,
            },
        })
    }
}

/// Status of a law fit: ok, the fit failed, or a nonlinear search did not converge.
fn status(fit: &blh::Result<LawFit>) -> u8 {
    match fit {
        Ok(f) if f.converged => code::OK,
        Ok(_) => code::NOT_CONVERGED,
        Err(_) => code::FIT,
    }
}

fn message(fit: &blh::Result<LawFit>) -> String {
    match fit {
        Ok(f) if f.converged && f.message.is_empty() => "ok".into(),
        Ok(f) => f.message.clone(),
        Err(e) => format!("fit: {e}"),
    }
}

/// Fits a class with memory to one record; returns a dict of the parameters and
/// diagnostics (an error for an invalid record or options).
#[pyfunction]
pub fn fit_law<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    v: PyReadonlyArray1<'py, f64>,
    r: PyReadonlyArray1<'py, f64>,
    options: PyLawFitOptions,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = options.core()?;
    let (x, v, r) = (vec1(&x), vec1(&v), vec1(&r));
    let fit = run_detached(py, || model_class::fit_law(&x, &v, &r, &opts))?;
    let d = PyDict::new(py);
    d.set_item(
        "status",
        if fit.converged {
            code::OK
        } else {
            code::NOT_CONVERGED
        },
    )?;
    d.set_item(
        "message",
        if fit.message.is_empty() {
            "ok"
        } else {
            &fit.message
        },
    )?;
    d.set_item("parameters", fit.parameters.into_pyarray(py))?;
    d.set_item("standard_errors", fit.standard_errors.into_pyarray(py))?;
    d.set_item("nmse", fit.nmse)?;
    d.set_item("eps", fit.eps)?;
    d.set_item("censored", fit.censored)?;
    d.set_item("unsaturated", fit.unsaturated)?;
    d.set_item(
        "parameter_names",
        opts.class
            .parameter_names(opts.prandtl_ishlinskii.thresholds.len()),
    )?;
    Ok(d)
}

pub(crate) fn rows<'a>(
    a: &'a PyReadonlyArray2<'_, f64>,
    name: &'static str,
) -> PyResult<Vec<&'a [f64]>> {
    let slice = a.as_slice().map_err(|_| {
        PyBlhError(BlhError::InvalidInput {
            name,
            reason: "must be C-contiguous".into(),
        })
    })?;
    let m = a.shape()[1].max(1);
    Ok(slice.chunks(m).collect())
}

/// (x, v, r) records borrowed from the rows of (n, T) arrays.
type Records<'a> = Vec<(&'a [f64], &'a [f64], &'a [f64])>;

/// The rows of (n, T) arrays x, v, r, which must have one shape.
fn record_rows<'a>(
    x: &'a PyReadonlyArray2<'_, f64>,
    v: &'a PyReadonlyArray2<'_, f64>,
    r: &'a PyReadonlyArray2<'_, f64>,
) -> PyResult<[Vec<&'a [f64]>; 3]> {
    check_record_shapes(x, v, r)?;
    Ok([rows(x, "x")?, rows(v, "v")?, rows(r, "r")?])
}

/// The rows of (n, T) arrays x, v, r (of one shape) as (x, v, r) records.
fn records<'a>(
    x: &'a PyReadonlyArray2<'_, f64>,
    v: &'a PyReadonlyArray2<'_, f64>,
    r: &'a PyReadonlyArray2<'_, f64>,
) -> PyResult<Records<'a>> {
    let [xs, vs, rs] = record_rows(x, v, r)?;
    Ok(xs
        .into_iter()
        .zip(vs)
        .zip(rs)
        .map(|((a, b), c)| (a, b, c))
        .collect())
}

/// Fits a class with memory to every row of (n, T) arrays in parallel (GIL released);
/// returns stacked parameters (NaN rows for failed fits), diagnostics and a status per row.
#[pyfunction]
pub fn fit_law_batch<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    v: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    options: PyLawFitOptions,
    n_threads: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = options.core()?;
    let n_stops = opts.prandtl_ishlinskii.thresholds.len();
    let p = opts.class.parameter_names(n_stops).len();
    let [xs, vs, rs] = record_rows(&x, &v, &r)?;
    let fits = run_detached(py, || {
        model_class::fit_law_batch(&xs, &vs, &rs, &opts, n_threads)
    })?;
    let n = fits.len();
    let (mut params, mut se) = (Vec::with_capacity(n * p), Vec::with_capacity(n * p));
    let (mut nmse, mut eps, mut censored) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    let mut unsaturated = Vec::with_capacity(n * n_stops);
    for f in &fits {
        match f {
            Ok(f) => {
                params.extend(&f.parameters);
                se.extend(&f.standard_errors);
                nmse.push(f.nmse);
                eps.push(f.eps);
                censored.push(f.censored);
                if opts.class == ModelClass::PrandtlIshlinskii {
                    unsaturated.extend(&f.unsaturated);
                }
            }
            Err(_) => {
                params.extend(std::iter::repeat_n(f64::NAN, p));
                se.extend(std::iter::repeat_n(f64::NAN, p));
                nmse.push(f64::NAN);
                eps.push(f64::NAN);
                censored.push(false);
                if opts.class == ModelClass::PrandtlIshlinskii {
                    unsaturated.extend(std::iter::repeat_n(false, n_stops));
                }
            }
        }
    }
    let d = PyDict::new(py);
    d.set_item("parameters", flat_array(py, n, p, params))?;
    d.set_item("standard_errors", flat_array(py, n, p, se))?;
    d.set_item("nmse", nmse.into_pyarray(py))?;
    d.set_item("eps", eps.into_pyarray(py))?;
    d.set_item("censored", censored.into_pyarray(py))?;
    d.set_item(
        "unsaturated",
        numpy::ndarray::Array2::from_shape_vec(
            (
                n,
                if opts.class == ModelClass::PrandtlIshlinskii {
                    n_stops
                } else {
                    0
                },
            ),
            unsaturated,
        )
        .expect("shape")
        .into_pyarray(py),
    )?;
    d.set_item(
        "status",
        fits.iter()
            .map(status)
            .collect::<Vec<u8>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "messages",
        fits.iter().map(message).collect::<Vec<String>>(),
    )?;
    d.set_item("parameter_names", opts.class.parameter_names(n_stops))?;
    Ok(d)
}

/// Thresholds rho_k = k extent / K of a Prandtl-Ishlinskii grid (the one definition).
#[pyfunction]
pub fn threshold_grid(n_stops: usize, extent: f64) -> Result<Vec<f64>, PyBlhError> {
    Ok(blh::law_fit::threshold_grid(n_stops, extent)?)
}

/// Names of the parameter vector of a class (`n_stops` for Prandtl-Ishlinskii).
#[pyfunction]
pub fn parameter_names(model: Name<ModelClass>, n_stops: usize) -> Vec<String> {
    model.0.parameter_names(n_stops)
}

/// Hold-out cross-validation of the Prandtl-Ishlinskii stop count over the rows of (n, T)
/// records sharing one grid over `extent`; returns the chosen K, the candidates and the
/// median held-out nmse of each.
#[pyfunction]
#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
pub fn select_n_stops<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    v: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    dt: f64,
    extent: f64,
    candidates: Vec<usize>,
    holdout_fraction: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let records = records(&x, &v, &r)?;
    let sel = run_detached(py, || {
        blh::law_fit::select_n_stops(&records, dt, extent, &candidates, holdout_fraction)
    })?;
    let d = PyDict::new(py);
    d.set_item("n_stops", sel.n_stops)?;
    d.set_item("candidates", sel.candidates)?;
    d.set_item("holdout_nmse", sel.holdout_nmse)?;
    Ok(d)
}

/// Forward hold-out cross-validation of the Prandtl-Ishlinskii stop-weight ridge over the
/// rows of (n, T) records, with the grid and bounds of `options`; returns the chosen
/// ridge, the candidates and the median held-out nmse of each.
#[pyfunction]
pub fn select_stop_ridge<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    v: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    options: PyLawFitOptions,
    candidates: Vec<f64>,
    holdout_fraction: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let records = records(&x, &v, &r)?;
    let core = options.core()?;
    let sel = run_detached(py, || {
        blh::law_fit::select_stop_ridge(
            &records,
            core.dt,
            &core.prandtl_ishlinskii,
            &candidates,
            holdout_fraction,
        )
    })?;
    let d = PyDict::new(py);
    d.set_item("ridge", sel.ridge)?;
    d.set_item("candidates", sel.candidates)?;
    d.set_item("holdout_nmse", sel.holdout_nmse)?;
    Ok(d)
}

/// The BLH-equivalent Bouc-Wen laws of BLH parameter rows (m, x_y, k1, k2, c1, c2):
/// (k, alpha, beta, gamma, n, c) rows, NaN with a message where the equivalent law does
/// not exist (k2 > k1 gives alpha > 1).
#[pyfunction]
pub fn bouc_wen_equivalent<'py>(
    py: Python<'py>,
    params: PyReadonlyArray2<'py, f64>,
    exponent: f64,
) -> PyResult<(Bound<'py, PyAny>, Vec<String>)> {
    let rows = rows(&params, "params")?;
    let mut out = Vec::with_capacity(rows.len() * 6);
    let mut messages = Vec::with_capacity(rows.len());
    for p in &rows {
        if p.len() != 6 {
            return Err(PyBlhError(BlhError::InvalidInput {
                name: "params",
                reason: format!(
                    "rows of {} values where (m, x_y, k1, k2, c1, c2) has 6",
                    p.len()
                ),
            })
            .into());
        }
        match blh::BoucWen::blh_equivalent(
            &BlhParams::from_array([p[0], p[1], p[2], p[3], p[4], p[5]]),
            exponent,
        ) {
            Ok(b) => {
                out.extend([b.stiffness, b.alpha, b.beta, b.gamma, b.exponent, b.damping]);
                messages.push("ok".into());
            }
            Err(e) => {
                out.extend([f64::NAN; 6]);
                messages.push(format!("parameters: no Bouc-Wen equivalent: {e}"));
            }
        }
    }
    Ok((flat_array(py, rows.len(), 6, out), messages))
}

/// The force of a BLH element driven along a displacement history (x, v) sampled at step
/// `dt` from rest: a displacement-controlled test, no oscillator integrated.
#[pyfunction]
pub fn element_force<'py>(
    py: Python<'py>,
    params: crate::boundary::Wrap<BlhParams>,
    x: PyReadonlyArray1<'py, f64>,
    v: PyReadonlyArray1<'py, f64>,
    dt: f64,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    params.0.validate().map_err(PyBlhError)?;
    let law = blh::BilinearHysteretic::from_params(&params.0);
    let (x, v) = (vec1(&x), vec1(&v));
    let r = run_detached(py, || law.force_along(&x, &v, dt))?;
    Ok(r.into_pyarray(py))
}
