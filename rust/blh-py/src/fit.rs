//! The restoring-force surface fit: one record, a batch of records, and the fitted
//! surface's forms and values.

use blh::fit::{Form, Surface, evaluate};
use blh::{BlhError, FitOptions};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::boundary::{Name, Wrap, check_record_shapes, vec1};
use crate::columns::{FitColumns, fit_row, set_statuses};
use crate::detach::run_detached;
use crate::errors::PyBlhError;

/// Least-squares restoring-force fit; returns a dict with coefficients and diagnostics.
#[pyfunction]
#[pyo3(signature = (x, v, r, *, options))]
pub fn fit_surface<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    v: PyReadonlyArray1<'py, f64>,
    r: PyReadonlyArray1<'py, f64>,
    options: Wrap<FitOptions>,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = options.0;
    let (x, v, r) = (vec1(&x), vec1(&v), vec1(&r));
    let fit = run_detached(py, || blh::fit_surface(&x, &v, &r, &opts))?;
    let d = PyDict::new(py);
    let rg = &fit.surface.ranges;
    d.set_item(
        "coefficients",
        fit.surface.coefficients.clone().into_pyarray(py),
    )?;
    d.set_item("ranges", (rg.x_mid, rg.x_half, rg.v_mid, rg.v_half))?;
    d.set_item("rank", fit.rank)?;
    d.set_item("condition", fit.condition)?;
    d.set_item(
        "singular_values",
        fit.singular_values.clone().into_pyarray(py),
    )?;
    d.set_item("covariance", fit.covariance.clone().into_pyarray(py))?;
    d.set_item("residual_variance", fit.residual_variance)?;
    d.set_item("nmse", fit.nmse)?;
    d.set_item("eps", fit.eps)?;
    d.set_item("n_points", fit.n_points)?;
    d.set_item("min_norm", fit.min_norm)?;
    d.set_item(
        "method",
        match fit.method {
            blh::FitMethod::NormalEquations => "normal_equations",
            blh::FitMethod::PivotedQr => "pivoted_qr",
            blh::FitMethod::MinNormSvd => "min_norm_svd",
        },
    )?;
    Ok(d)
}

/// Fits every row of (n, T) arrays x, v, r in parallel; returns stacked forms and statuses.
#[pyfunction]
#[pyo3(signature = (x, v, r, *, options, n_threads))]
pub fn fit_batch<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    v: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    options: Wrap<FitOptions>,
    n_threads: usize,
) -> PyResult<Bound<'py, PyDict>> {
    // the batch's columns keep no covariance
    let opts = FitOptions {
        covariance: false,
        ..options.0
    };
    check_record_shapes(&x, &v, &r)?;
    let rows = |a: &PyReadonlyArray2<'py, f64>| -> Vec<Vec<f64>> {
        a.as_array()
            .rows()
            .into_iter()
            .map(|r| r.to_vec())
            .collect()
    };
    let (xs, vs, rs) = (rows(&x), rows(&v), rows(&r));
    let fits = run_detached(py, || {
        let recs: Vec<(&[f64], &[f64], &[f64])> = (0..xs.len())
            .map(|i| (xs[i].as_slice(), vs[i].as_slice(), rs[i].as_slice()))
            .collect();
        let out = blh::fit::fit_batch(&recs, &opts, n_threads)?;
        Ok(out
            .into_iter()
            .map(|f| f.and_then(|f| fit_row(&f)))
            .collect::<Vec<_>>())
    })?;
    let d = PyDict::new(py);
    let mut columns = FitColumns::new(fits.len(), opts.n_coef());
    for f in &fits {
        columns.push(f.as_ref().ok());
    }
    columns.set_items(py, &d)?;
    set_statuses(py, &d, &fits, blh::ensemble::status::FIT, "fit")?;
    Ok(d)
}

/// The coefficients of a fitted surface in one of its forms ("chebyshev": the Chebyshev
/// coefficients, converted if the fit used the power basis).
#[pyfunction]
pub fn surface_form<'py>(
    py: Python<'py>,
    fit: Wrap<Surface>,
    form: Name<Form>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let s = fit.0;
    let out = match form.0 {
        Form::Fitted => s.chebyshev(),
        Form::NormalizedPower => s.normalized_power_series(),
        Form::PhysicalPower => s.power_series().map_err(PyBlhError)?,
    };
    Ok(out.into_pyarray(py))
}

/// rhat(x, v) of a fitted surface from one of its forms.
#[pyfunction]
pub fn evaluate_surface<'py>(
    py: Python<'py>,
    fit: Wrap<Surface>,
    x: PyReadonlyArray1<'py, f64>,
    v: PyReadonlyArray1<'py, f64>,
    form: Name<Form>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (s, form) = (fit.0, form.0);
    let (x, v) = (vec1(&x), vec1(&v));
    if x.len() != v.len() {
        return Err(PyBlhError(BlhError::InvalidInput {
            name: "v",
            reason: format!(
                "length {} differs from the length {} of x",
                v.len(),
                x.len()
            ),
        })
        .into());
    }
    let out = run_detached(py, || {
        let (coef, basis) = match form {
            Form::Fitted => (s.coefficients.clone(), s.basis),
            Form::NormalizedPower => (s.normalized_power_series(), blh::Basis::Power),
            Form::PhysicalPower => (s.power_series()?, blh::Basis::Power),
        };
        Ok(x.iter()
            .zip(&v)
            .map(|(&xi, &vi)| {
                let (u, w) = if form == Form::PhysicalPower {
                    (xi, vi)
                } else {
                    s.ranges.normalize(xi, vi)
                };
                evaluate(basis, &coef, s.order_x, s.order_v, u, w)
            })
            .collect::<Vec<f64>>())
    })?;
    Ok(out.into_pyarray(py))
}
