//! `blh_rs._core`: thin pyo3 bindings of the `blh` crate. Inputs are converted while
//! attached (`convert`), heavy work runs detached from the interpreter in chunks so
//! Ctrl-C is seen (`run_detached`), and errors become `blh_rs.exceptions` (`errors`).

mod convert;
mod errors;
mod laws;

use blh::ensemble::{Ensemble, SampleStatus, check_memory, summarize_sample};
use blh::fit::{Form, Ranges, Surface, evaluate};
use blh::{BlhError, FitOptions, IntegratorOptions, RankPolicy, TimeGrid};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};
use std::panic::{AssertUnwindSafe, catch_unwind};

use errors::{PyBlhError, to_pyerr};

/// Runs `f` detached from the interpreter; errors and caught panics become exceptions.
pub(crate) fn run_detached<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> blh::Result<T> + Send,
) -> PyResult<T> {
    match py.detach(|| catch_unwind(AssertUnwindSafe(f))) {
        Ok(Ok(t)) => Ok(t),
        Ok(Err(e)) => Err(to_pyerr(py, &e)),
        Err(payload) => {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "panic".into());
            Err(to_pyerr(py, &BlhError::Internal(msg)))
        }
    }
}

pub(crate) fn integrator(
    substeps: usize,
    max_steps: Option<usize>,
    max_events: usize,
) -> IntegratorOptions {
    IntegratorOptions {
        substeps,
        max_steps,
        max_events,
        ..Default::default()
    }
}

type Tuple6 = (f64, f64, f64, f64, f64, f64);

/// Validates BLH parameters `(m, x_y, k1, k2, c1, c2)`; raises InvalidArgumentError.
#[pyfunction]
fn validate_params(p: Tuple6) -> Result<(), PyBlhError> {
    Ok(convert::params(p).validate()?)
}

/// Validates a load spec (raises on bad fields).
#[pyfunction]
fn validate_load(spec: &Bound<'_, PyTuple>) -> PyResult<()> {
    convert::load(spec).map(|_| ())
}

/// Exact (mean, std) of a distribution spec.
#[pyfunction]
fn distribution_moments(spec: &Bound<'_, PyTuple>) -> PyResult<(f64, f64)> {
    Ok(convert::distribution(spec)?.moments())
}

/// f(t) of a load spec at the times `t`.
#[pyfunction]
fn evaluate_load<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyTuple>,
    t: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let load = convert::load(spec)?;
    let t = convert::vec1(&t);
    let out = run_detached(py, || {
        Ok(t.iter().map(|&ti| load.force(ti)).collect::<Vec<f64>>())
    })?;
    Ok(out.into_pyarray(py))
}

fn record_dict<'py>(py: Python<'py>, rec: blh::Record) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let s = rec.summary;
    d.set_item("t", rec.t.into_pyarray(py))?;
    d.set_item("x", rec.x.into_pyarray(py))?;
    d.set_item("v", rec.v.into_pyarray(py))?;
    d.set_item("a", rec.a.into_pyarray(py))?;
    d.set_item("r", rec.r.into_pyarray(py))?;
    d.set_item("f", rec.f.into_pyarray(py))?;
    d.set_item("z", rec.z.into_pyarray(py))?;
    d.set_item("regime", rec.regime.into_pyarray(py))?;
    d.set_item("input_work", rec.input_work.into_pyarray(py))?;
    d.set_item("viscous_energy", rec.viscous_energy.into_pyarray(py))?;
    d.set_item("hysteretic_energy", rec.hysteretic_energy.into_pyarray(py))?;
    let ev = &rec.events;
    d.set_item(
        "event_t",
        ev.iter().map(|e| e.t).collect::<Vec<_>>().into_pyarray(py),
    )?;
    d.set_item(
        "event_x",
        ev.iter().map(|e| e.x).collect::<Vec<_>>().into_pyarray(py),
    )?;
    d.set_item(
        "event_v",
        ev.iter().map(|e| e.v).collect::<Vec<_>>().into_pyarray(py),
    )?;
    d.set_item(
        "event_z",
        ev.iter().map(|e| e.z).collect::<Vec<_>>().into_pyarray(py),
    )?;
    d.set_item(
        "event_kind",
        ev.iter()
            .map(|e| e.kind.code())
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    let sd = PyDict::new(py);
    sd.set_item("x_rms", s.x_rms)?;
    sd.set_item("v_rms", s.v_rms)?;
    sd.set_item("r_rms", s.r_rms)?;
    sd.set_item("peak_x", s.peak_x)?;
    sd.set_item("n_yield_events", s.n_yield_events)?;
    sd.set_item("n_events", s.n_events)?;
    sd.set_item("input_work", s.input_work)?;
    sd.set_item("viscous_energy", s.viscous_energy)?;
    sd.set_item("hysteretic_energy", s.hysteretic_energy)?;
    sd.set_item("kinetic_energy", s.kinetic_energy)?;
    sd.set_item("stored_energy", s.stored_energy)?;
    sd.set_item("n_steps", s.n_steps)?;
    d.set_item("summary", sd)?;
    Ok(d)
}

/// Simulates one BLH oscillator; returns a dict of arrays, events and summaries.
#[pyfunction]
#[pyo3(signature = (params, load, duration, dt, substeps, max_steps, max_events))]
#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
fn simulate<'py>(
    py: Python<'py>,
    params: Tuple6,
    load: &Bound<'py, PyTuple>,
    duration: f64,
    dt: f64,
    substeps: usize,
    max_steps: Option<usize>,
    max_events: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let p = convert::params(params);
    let load = convert::load(load)?;
    let opts = integrator(substeps, max_steps, max_events);
    let rec = run_detached(py, || blh::simulate(&p, &*load, duration, dt, &opts))?;
    record_dict(py, rec)
}

fn ranges_tuple(r: &Ranges) -> (f64, f64, f64, f64) {
    (r.x_mid, r.x_half, r.v_mid, r.v_half)
}

#[allow(clippy::type_complexity, reason = "the Python return tuple")]
fn fit_options(
    order: (usize, usize),
    basis: &str,
    bounds: Option<(f64, f64, f64, f64)>,
    rank_policy: &str,
    rcond: Option<f64>,
) -> PyResult<FitOptions> {
    let ranges = match bounds {
        None => None,
        Some((a, b, c, d)) => Some(Ranges::from_bounds(a, b, c, d).map_err(PyBlhError)?),
    };
    let rank_policy = match rank_policy {
        "error" => RankPolicy::Error,
        "min_norm" => RankPolicy::MinNorm,
        other => {
            return Err(PyBlhError(BlhError::InvalidInput {
                name: "rank_deficient",
                reason: format!("unknown policy {other:?}: use \"error\" or \"min_norm\""),
            })
            .into());
        }
    };
    let o = FitOptions {
        order_x: order.0,
        order_v: order.1,
        basis: convert::basis(basis)?,
        ranges,
        rank_policy,
        rcond,
        ..Default::default()
    };
    o.validate().map_err(PyBlhError)?;
    Ok(o)
}

/// Least-squares restoring-force fit; returns a dict with coefficients and diagnostics.
#[pyfunction]
#[pyo3(signature = (x, v, r, order, basis, bounds, rank_policy, rcond))]
#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
fn fit_surface<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    v: PyReadonlyArray1<'py, f64>,
    r: PyReadonlyArray1<'py, f64>,
    order: (usize, usize),
    basis: &str,
    bounds: Option<(f64, f64, f64, f64)>,
    rank_policy: &str,
    rcond: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = fit_options(order, basis, bounds, rank_policy, rcond)?;
    let (x, v, r) = (convert::vec1(&x), convert::vec1(&v), convert::vec1(&r));
    let fit = run_detached(py, || blh::fit_surface(&x, &v, &r, &opts))?;
    let d = PyDict::new(py);
    d.set_item(
        "coefficients",
        fit.surface.coefficients.clone().into_pyarray(py),
    )?;
    d.set_item("ranges", ranges_tuple(&fit.surface.ranges))?;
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

fn surface(
    coefficients: PyReadonlyArray1<'_, f64>,
    basis: &str,
    order: (usize, usize),
    ranges: (f64, f64, f64, f64),
) -> PyResult<Surface> {
    let r = Ranges {
        x_mid: ranges.0,
        x_half: ranges.1,
        v_mid: ranges.2,
        v_half: ranges.3,
    };
    Ok(Surface::new(
        convert::basis(basis)?,
        order.0,
        order.1,
        convert::vec1(&coefficients),
        r,
    )
    .map_err(PyBlhError)?)
}

/// Coefficients of a surface in the requested form: "chebyshev", "normalized" or "physical".
#[pyfunction]
fn surface_form<'py>(
    py: Python<'py>,
    coefficients: PyReadonlyArray1<'py, f64>,
    basis: &str,
    order: (usize, usize),
    ranges: (f64, f64, f64, f64),
    form: &str,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let s = surface(coefficients, basis, order, ranges)?;
    let out = match form {
        "chebyshev" => s.chebyshev(),
        "normalized" => s.normalized_power_series(),
        "physical" => s.power_series().map_err(PyBlhError)?,
        other => {
            return Err(PyBlhError(BlhError::InvalidInput {
                name: "form",
                reason: format!(
                    "unknown form {other:?}: use \"chebyshev\", \"normalized\" or \"physical\""
                ),
            })
            .into());
        }
    };
    Ok(out.into_pyarray(py))
}

/// rhat(x, v) of a surface from one of its forms.
#[pyfunction]
#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
fn evaluate_surface<'py>(
    py: Python<'py>,
    coefficients: PyReadonlyArray1<'py, f64>,
    basis: &str,
    order: (usize, usize),
    ranges: (f64, f64, f64, f64),
    x: PyReadonlyArray1<'py, f64>,
    v: PyReadonlyArray1<'py, f64>,
    form: &str,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let s = surface(coefficients, basis, order, ranges)?;
    let form = Form::from_name(form).map_err(PyBlhError)?;
    let (x, v) = (convert::vec1(&x), convert::vec1(&v));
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

/// Parameters of samples [start, stop) of a parameter source: (params (n, 6), codes, messages).
#[pyfunction]
fn sample_parameters<'py>(
    py: Python<'py>,
    source: &Bound<'py, PyTuple>,
    start: usize,
    stop: usize,
) -> PyResult<(Bound<'py, PyAny>, Vec<u8>, Vec<String>)> {
    let src = convert::parameter_source(source)?;
    src.validate().map_err(PyBlhError)?;
    check_memory("the parameter array", stop.saturating_sub(start), 48).map_err(PyBlhError)?;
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
                codes.push(0);
                msgs.push("ok".to_string());
            }
            Err(e) => {
                flat.extend([f64::NAN; 6]);
                codes.push(1);
                msgs.push(format!("parameters: {e}"));
            }
        }
    }
    let n = codes.len();
    let arr = Array2::from_shape_vec((n, 6), flat)
        .expect("shape")
        .into_pyarray(py)
        .into_any();
    Ok((arr, codes, msgs))
}

/// Everything one sample contributes to the ensemble arrays.
struct Row {
    params: [f64; 6],
    status: SampleStatus,
    summary: [f64; 12],
    fit: Option<FitRow>,
    record: Option<blh::Record>,
}

struct FitRow {
    chebyshev: Vec<f64>,
    normalized: Vec<f64>,
    physical: Vec<f64>,
    ranges: [f64; 4],
    scalars: [f64; 4], // nmse, eps, rank, condition
}

const SUMMARY_NAMES: [&str; 12] = [
    "x_rms",
    "v_rms",
    "r_rms",
    "peak_x",
    "n_yield_events",
    "n_events",
    "input_work",
    "viscous_energy",
    "hysteretic_energy",
    "kinetic_energy",
    "stored_energy",
    "n_steps",
];

fn make_row(s: blh::ensemble::SampleSummary) -> Row {
    let summary = s.summary.map_or([f64::NAN; 12], |m| {
        [
            m.x_rms,
            m.v_rms,
            m.r_rms,
            m.peak_x,
            m.n_yield_events as f64,
            m.n_events as f64,
            m.input_work,
            m.viscous_energy,
            m.hysteretic_energy,
            m.kinetic_energy,
            m.stored_energy,
            m.n_steps as f64,
        ]
    });
    let mut status = s.status;
    let fit = s.fit.and_then(|f| match fit_row(&f) {
        Ok(row) => Some(row),
        Err(e) => {
            status = SampleStatus::Fit(e);
            None
        }
    });
    Row {
        params: s.params.to_array(),
        status,
        summary,
        fit,
        record: s.record,
    }
}

/// The three forms and the diagnostics of one fit (the physical form may be refused).
fn fit_row(f: &blh::SurfaceFit) -> blh::Result<FitRow> {
    Ok(FitRow {
        physical: f.surface.power_series()?,
        chebyshev: f.surface.chebyshev(),
        normalized: f.surface.normalized_power_series(),
        ranges: [
            f.surface.ranges.x_mid,
            f.surface.ranges.x_half,
            f.surface.ranges.v_mid,
            f.surface.ranges.v_half,
        ],
        scalars: [f.nmse, f.eps, f.rank as f64, f.condition],
    })
}

/// The fit columns shared by ensembles and batch fits, filled row by row (None: no fit).
struct FitColumns {
    chebyshev: Vec<f64>,
    normalized: Vec<f64>,
    physical: Vec<f64>,
    ranges: Vec<f64>,
    /// nmse, eps, rank, condition
    scalars: [Vec<f64>; 4],
    p: usize,
}

impl FitColumns {
    fn new(n: usize, p: usize) -> Self {
        Self {
            chebyshev: Vec::with_capacity(n * p),
            normalized: Vec::with_capacity(n * p),
            physical: Vec::with_capacity(n * p),
            ranges: Vec::with_capacity(n * 4),
            scalars: std::array::from_fn(|_| Vec::with_capacity(n)),
            p,
        }
    }

    fn push(&mut self, fit: Option<&FitRow>) {
        let nan = [f64::NAN; 4];
        match fit {
            Some(f) => {
                self.chebyshev.extend(&f.chebyshev);
                self.normalized.extend(&f.normalized);
                self.physical.extend(&f.physical);
                self.ranges.extend(f.ranges);
            }
            None => {
                for column in [
                    &mut self.chebyshev,
                    &mut self.normalized,
                    &mut self.physical,
                ] {
                    column.extend(std::iter::repeat_n(f64::NAN, self.p));
                }
                self.ranges.extend(nan);
            }
        }
        for (column, value) in self.scalars.iter_mut().zip(fit.map_or(nan, |f| f.scalars)) {
            column.push(value);
        }
    }

    fn set_items(self, py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<()> {
        let n = self.ranges.len() / 4;
        d.set_item("chebyshev", flat_array(py, n, self.p, self.chebyshev))?;
        d.set_item("normalized", flat_array(py, n, self.p, self.normalized))?;
        d.set_item("physical", flat_array(py, n, self.p, self.physical))?;
        d.set_item("ranges", flat_array(py, n, 4, self.ranges))?;
        for (name, column) in ["nmse", "eps", "rank", "condition"]
            .iter()
            .zip(self.scalars)
        {
            d.set_item(*name, column.into_pyarray(py))?;
        }
        Ok(())
    }
}

/// The per-sample output columns of an ensemble, filled row by row.
struct Columns {
    params: Vec<f64>,
    status: Vec<u8>,
    messages: Vec<String>,
    summaries: Vec<Vec<f64>>,
    /// when fitted
    fits: Option<FitColumns>,
    /// x, v, a, r, z (n x m each) when records are kept
    records: Vec<Vec<f64>>,
    regime: Vec<i8>,
    m: usize,
}

impl Columns {
    fn new(n: usize, p: usize, record_len: Option<usize>) -> Self {
        let m = record_len.unwrap_or(0);
        Self {
            params: Vec::with_capacity(6 * n),
            status: Vec::with_capacity(n),
            messages: Vec::with_capacity(n),
            summaries: (0..SUMMARY_NAMES.len())
                .map(|_| Vec::with_capacity(n))
                .collect(),
            fits: (p > 0).then(|| FitColumns::new(n, p)),
            records: (0..if m > 0 { 5 } else { 0 })
                .map(|_| Vec::with_capacity(n * m))
                .collect(),
            regime: Vec::with_capacity(n * m),
            m,
        }
    }

    fn push(&mut self, row: Row) {
        self.params.extend(row.params);
        self.status.push(row.status.code());
        self.messages.push(row.status.message());
        for (column, value) in self.summaries.iter_mut().zip(row.summary) {
            column.push(value);
        }
        if let Some(fits) = self.fits.as_mut() {
            fits.push(row.fit.as_ref());
        }
        if self.m > 0 {
            match &row.record {
                Some(rec) => {
                    for (column, values) in self
                        .records
                        .iter_mut()
                        .zip([&rec.x, &rec.v, &rec.a, &rec.r, &rec.z])
                    {
                        column.extend(values);
                    }
                    self.regime.extend(&rec.regime);
                }
                None => {
                    for column in &mut self.records {
                        column.extend(std::iter::repeat_n(f64::NAN, self.m));
                    }
                    self.regime.extend(std::iter::repeat_n(0i8, self.m));
                }
            }
        }
    }
}

/// Fits every row of (n, T) arrays x, v, r in parallel; returns stacked forms and statuses.
#[pyfunction]
#[pyo3(signature = (x, v, r, order, basis, bounds, rank_policy, rcond, n_threads))]
#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
fn fit_batch<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    v: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    order: (usize, usize),
    basis: &str,
    bounds: Option<(f64, f64, f64, f64)>,
    rank_policy: &str,
    rcond: Option<f64>,
    n_threads: usize,
) -> PyResult<Bound<'py, PyDict>> {
    // the batch's columns keep no covariance
    let opts = FitOptions {
        covariance: false,
        ..fit_options(order, basis, bounds, rank_policy, rcond)?
    };
    let shape = x.shape().to_vec();
    for (name, a) in [("v", &v), ("r", &r)] {
        if a.shape() != shape.as_slice() {
            return Err(PyBlhError(BlhError::InvalidInput {
                name,
                reason: format!(
                    "shape {:?} differs from the shape {:?} of x",
                    a.shape(),
                    shape
                ),
            })
            .into());
        }
    }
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
    set_statuses(py, &d, &fits, 3, "fit")?;
    Ok(d)
}

/// The fit of an ensemble as Python passes it: (order, basis, bounds, rank policy, rcond).
type FitSpec = Option<(
    (usize, usize),
    String,
    Option<(f64, f64, f64, f64)>,
    String,
    Option<f64>,
)>;

/// The per-sample fit of an ensemble: its columns keep no covariance, so none is computed.
fn fit_spec_options(fit: &FitSpec) -> PyResult<Option<FitOptions>> {
    fit.as_ref()
        .map(|(order, basis, bounds, policy, rcond)| {
            Ok(FitOptions {
                covariance: false,
                ..fit_options(*order, basis, *bounds, policy, *rcond)?
            })
        })
        .transpose()
}

/// What both ensemble entry points convert first: the parameter source, the load, the
/// per-sample fit, the grid and the integrator options, with the sample range checked.
struct EnsembleInputs {
    source: blh::ensemble::ParameterSource,
    load: std::sync::Arc<dyn blh::Load>,
    fit: Option<FitOptions>,
    grid: TimeGrid,
    integrator: IntegratorOptions,
}

#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
fn ensemble_inputs(
    source: &Bound<'_, PyTuple>,
    load: &Bound<'_, PyTuple>,
    duration: f64,
    dt: f64,
    substeps: usize,
    max_steps: Option<usize>,
    max_events: usize,
    start: usize,
    stop: usize,
    fit: &FitSpec,
) -> PyResult<EnsembleInputs> {
    let source = convert::parameter_source(source)?;
    let load = convert::load(load)?;
    let fit = fit_spec_options(fit)?;
    let grid = TimeGrid::new(duration, dt).map_err(PyBlhError)?;
    check_start_stop(start, stop)?;
    Ok(EnsembleInputs {
        source,
        load,
        fit,
        grid,
        integrator: integrator(substeps, max_steps, max_events),
    })
}

fn check_start_stop(start: usize, stop: usize) -> PyResult<()> {
    if start > stop {
        return Err(PyBlhError(BlhError::InvalidInput {
            name: "start",
            reason: format!("start {start} is after stop {stop}"),
        })
        .into());
    }
    Ok(())
}

/// `status` (0 ok, else `failed`) and `messages` ("ok", else the stage and the error) of
/// per-item results: the one place the bindings turn results into statuses.
pub(crate) fn set_statuses<T>(
    py: Python<'_>,
    d: &Bound<'_, PyDict>,
    results: &[blh::Result<T>],
    failed: u8,
    stage: &str,
) -> PyResult<()> {
    let status: Vec<u8> = results
        .iter()
        .map(|r| if r.is_ok() { 0 } else { failed })
        .collect();
    d.set_item("status", status.into_pyarray(py))?;
    let messages: Vec<String> = results
        .iter()
        .map(|r| match r {
            Ok(_) => "ok".to_string(),
            Err(e) => format!("{stage}: {e}"),
        })
        .collect();
    d.set_item("messages", messages)
}

pub(crate) fn flat_array<'py>(
    py: Python<'py>,
    n: usize,
    m: usize,
    flat: Vec<f64>,
) -> Bound<'py, PyAny> {
    Array2::from_shape_vec((n, m), flat)
        .expect("shape")
        .into_pyarray(py)
        .into_any()
}

/// Runs samples [start, stop) of an ensemble; returns a dict of per-sample arrays.
#[pyfunction]
#[pyo3(signature = (source, load, duration, dt, substeps, max_steps, max_events, start, stop, fit, keep_records, n_threads, chunk_size, progress=None, test_panic_at=None, load_per_sample=false))]
#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
fn run_ensemble<'py>(
    py: Python<'py>,
    source: &Bound<'py, PyTuple>,
    load: &Bound<'py, PyTuple>,
    duration: f64,
    dt: f64,
    substeps: usize,
    max_steps: Option<usize>,
    max_events: usize,
    start: usize,
    stop: usize,
    fit: FitSpec,
    keep_records: bool,
    n_threads: usize,
    chunk_size: usize,
    progress: Option<Bound<'py, PyAny>>,
    test_panic_at: Option<usize>,
    load_per_sample: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let inputs = ensemble_inputs(
        source, load, duration, dt, substeps, max_steps, max_events, start, stop, &fit,
    )?;
    let per_sample = if load_per_sample {
        Some(convert::realization_load(load)?)
    } else {
        None
    };
    let EnsembleInputs {
        source: src,
        load,
        fit: fit_opts,
        grid,
        integrator: opts,
    } = inputs;
    let n = stop - start;
    // per-sample arrays always kept: params, summaries, fit forms
    let p = fit_opts.map_or(0, |f| f.n_coef());
    check_memory("the per-sample summaries", n, 8 * (6 + 12 + 3 * p + 8)).map_err(PyBlhError)?;
    if keep_records {
        check_memory(
            "the records (n x samples x 6 arrays)",
            n,
            8 * 6 * grid.n_times(),
        )
        .map_err(PyBlhError)?;
    }
    // records that are not returned need only what the fit and the summaries read
    let arrays = if keep_records {
        blh::RecordArrays::All
    } else {
        blh::RecordArrays::FitInputs
    };
    let mut ens = Ensemble::new(src, &*load, grid, IntegratorOptions { arrays, ..opts })
        .map_err(PyBlhError)?
        .with_test_panic(test_panic_at);
    if let Some(random) = per_sample {
        ens = ens.with_load_per_sample(random).map_err(PyBlhError)?;
    }
    let chunk = chunk_size.max(1);
    let m = grid.n_times();
    // each chunk's rows go straight into the output columns, so the peak memory is the
    // columns plus one chunk (not n Rows with their fits and record headers)
    let mut cols = Columns::new(n, p, keep_records.then_some(m));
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
    let Columns {
        params,
        status,
        messages,
        summaries,
        fits,
        records,
        regime,
        ..
    } = cols;
    d.set_item("params", flat_array(py, n, 6, params))?;
    d.set_item("status", status.into_pyarray(py))?;
    d.set_item("messages", messages)?;
    for (name, column) in SUMMARY_NAMES.iter().zip(summaries) {
        d.set_item(*name, column.into_pyarray(py))?;
    }
    if let Some(fits) = fits {
        fits.set_items(py, &d)?;
    }
    let t: Vec<f64> = (0..grid.n_times()).map(|i| grid.time(i)).collect();
    if keep_records {
        for (name, column) in ["x", "v", "a", "r", "z"].iter().zip(records) {
            d.set_item(*name, flat_array(py, n, m, column))?;
        }
        d.set_item(
            "regime",
            Array2::from_shape_vec((n, m), regime)
                .expect("shape")
                .into_pyarray(py),
        )?;
    }
    let f: Vec<f64> = t.iter().map(|&ti| load.force(ti)).collect();
    d.set_item("f", f.into_pyarray(py))?;
    d.set_item("t", t.into_pyarray(py))?;
    Ok(d)
}

/// Accumulates samples [start, stop) of an ensemble as one block (see
/// `blh::accumulate`): returns the accumulator as bytes and, if asked, the per-sample
/// parameters, statuses and scalars.
#[pyfunction]
#[pyo3(signature = (source, load, duration, dt, substeps, max_steps, max_events, start, stop, fit, n_threads, alpha, min_value, history_bands, keep_samples))]
#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
fn accumulate_block<'py>(
    py: Python<'py>,
    source: &Bound<'py, PyTuple>,
    load: &Bound<'py, PyTuple>,
    duration: f64,
    dt: f64,
    substeps: usize,
    max_steps: Option<usize>,
    max_events: usize,
    start: usize,
    stop: usize,
    fit: FitSpec,
    n_threads: usize,
    alpha: f64,
    min_value: f64,
    history_bands: bool,
    keep_samples: bool,
) -> PyResult<(Bound<'py, PyBytes>, Option<Bound<'py, PyDict>>)> {
    let EnsembleInputs {
        source: src,
        load,
        fit: fit_opts,
        grid,
        integrator: opts,
    } = ensemble_inputs(
        source, load, duration, dt, substeps, max_steps, max_events, start, stop, &fit,
    )?;
    let options = blh::accumulate::AccumulatorOptions {
        alpha,
        min_value,
        history_bands,
    };
    // the accumulator reads x and r of each record
    let opts = IntegratorOptions {
        arrays: blh::RecordArrays::FitInputs,
        ..opts
    };
    let ens = Ensemble::new(src, &*load, grid, opts).map_err(PyBlhError)?;
    let (acc, samples) = run_detached(py, || {
        blh::accumulate::accumulate_block(
            &ens,
            start..stop,
            fit_opts.as_ref(),
            &options,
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
struct BlockReducer(Option<blh::accumulate::TreeReducer>);

#[pymethods]
impl BlockReducer {
    #[new]
    fn new() -> Self {
        Self(Some(blh::accumulate::TreeReducer::new()))
    }

    /// Offers block `index` (accumulator bytes); blocks may come in any order.
    fn push(&mut self, index: usize, block: &[u8]) -> PyResult<()> {
        let acc = accumulator(block)?;
        let r = self.0.as_mut().ok_or_else(|| {
            PyBlhError(BlhError::InvalidInput {
                name: "reducer",
                reason: "already finished".into(),
            })
        })?;
        Ok(r.push(index, acc).map_err(PyBlhError)?)
    }

    /// Blocks waiting for an earlier one.
    fn n_pending(&self) -> usize {
        self.0.as_ref().map_or(0, |r| r.n_pending())
    }

    /// The merged accumulator as bytes (None if no block was offered).
    fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyBytes>>> {
        let r = self.0.take().ok_or_else(|| {
            PyBlhError(BlhError::InvalidInput {
                name: "reducer",
                reason: "already finished".into(),
            })
        })?;
        Ok(r.finish()
            .map_err(PyBlhError)?
            .map(|acc| PyBytes::new(py, &acc.to_bytes())))
    }
}

/// The statistics of an accumulator: counts, per-time moments of x and r, x quantile
/// bands at `quantiles`, and moments and quantiles of the scalars.
#[pyfunction]
fn accumulator_result<'py>(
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

/// Drives identified surfaces `m a + rhat(x, v) = f(t)` from rest, in parallel: one row
/// of `coefficients` (n, p) in `basis` and of `ranges` (n, 4) per model. Returns the
/// histories (n, T) (NaN rows for failed or diverged models), a status per model (0 ok,
/// 2 diverged or failed) with its message and the divergence time (NaN if none).
#[pyfunction]
#[pyo3(signature = (coefficients, ranges, basis, order, mass, load, duration, dt, substeps, max_steps, max_events, form, divergence_limit, n_threads, load_per_sample=false, first_realization=0))]
#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
fn simulate_surfaces<'py>(
    py: Python<'py>,
    coefficients: numpy::PyReadonlyArray2<'py, f64>,
    ranges: numpy::PyReadonlyArray2<'py, f64>,
    basis: &str,
    order: (usize, usize),
    mass: f64,
    load: &Bound<'py, PyTuple>,
    duration: f64,
    dt: f64,
    substeps: usize,
    max_steps: Option<usize>,
    max_events: usize,
    form: &str,
    divergence_limit: f64,
    n_threads: usize,
    load_per_sample: bool,
    first_realization: u64,
) -> PyResult<Bound<'py, PyDict>> {
    use blh::SurfaceModel;
    let per_sample = if load_per_sample {
        Some(convert::realization_load(load)?)
    } else {
        None
    };
    let basis = convert::basis(basis)?;
    let form = Form::from_name(form).map_err(PyBlhError)?;
    let (c, rg) = (coefficients.as_array(), ranges.as_array());
    if rg.shape()[0] != c.shape()[0] || rg.shape()[1] != 4 {
        return Err(PyBlhError(BlhError::InvalidInput {
            name: "ranges",
            reason: format!("shape {:?} must be ({}, 4)", rg.shape(), c.shape()[0]),
        })
        .into());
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
    let load = convert::load(load)?;
    let grid = TimeGrid::new(duration, dt).map_err(PyBlhError)?;
    let opts = integrator(substeps, max_steps, max_events);
    let load = match &per_sample {
        None => blh::ModelLoad::Shared(&*load),
        Some(random) => blh::ModelLoad::PerRealization {
            load: random,
            first: first_realization,
        },
    };
    laws::drive(py, &models, mass, load, grid, &opts, n_threads)
}

/// Forget the cached thread pools in a forked child (their threads were not copied).
#[pyfunction]
fn _after_fork_in_child() {
    blh::parallel::after_fork_in_child();
}

/// Native core of blh_rs (see the `blh` Rust crate).
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("RNG_ALGORITHM", blh::sampling::RNG_ALGORITHM)?;
    m.add("GIT_COMMIT", env!("BLH_GIT_COMMIT"))?;
    m.add("MAX_ORDER", blh::fit::MAX_ORDER)?;
    m.add("K0", blh::K0)?;
    m.add("SUMMARY_NAMES", SUMMARY_NAMES.to_vec())?;
    m.add_function(wrap_pyfunction!(validate_params, m)?)?;
    m.add_function(wrap_pyfunction!(validate_load, m)?)?;
    m.add_function(wrap_pyfunction!(distribution_moments, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_load, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(fit_surface, m)?)?;
    m.add_function(wrap_pyfunction!(fit_batch, m)?)?;
    m.add_function(wrap_pyfunction!(surface_form, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_surface, m)?)?;
    m.add_function(wrap_pyfunction!(sample_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(run_ensemble, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_surfaces, m)?)?;
    m.add_function(wrap_pyfunction!(laws::fit_law, m)?)?;
    m.add_function(wrap_pyfunction!(laws::fit_law_batch, m)?)?;
    m.add_function(wrap_pyfunction!(laws::simulate_laws, m)?)?;
    m.add_function(wrap_pyfunction!(laws::threshold_grid, m)?)?;
    m.add_function(wrap_pyfunction!(laws::parameter_names, m)?)?;
    m.add_function(wrap_pyfunction!(laws::select_n_stops, m)?)?;
    m.add_function(wrap_pyfunction!(laws::bouc_wen_equivalent, m)?)?;
    m.add(
        "MODEL_CLASSES",
        blh::model_class::ModelClass::ALL.map(|c| c.name()).to_vec(),
    )?;
    m.add_function(wrap_pyfunction!(_after_fork_in_child, m)?)?;
    m.add_function(wrap_pyfunction!(accumulate_block, m)?)?;
    m.add_function(wrap_pyfunction!(accumulator_result, m)?)?;
    m.add_class::<BlockReducer>()?;
    Ok(())
}
