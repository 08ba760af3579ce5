//! Output columns: per-sample results gathered row by row into the arrays of the
//! returned dicts (the record of one run, the summaries and fit forms of an ensemble or
//! a batch fit, and the status and message of every item).

use blh::ensemble::SampleStatus;
use blh::{Record, RecordArrays};
use numpy::IntoPyArray;
use numpy::ndarray::Array2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The arrays, events and summaries of one record.
pub(crate) fn record_dict<'py>(py: Python<'py>, rec: blh::Record) -> PyResult<Bound<'py, PyDict>> {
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

/// Everything one sample contributes to the ensemble arrays.
pub(crate) struct Row {
    params: [f64; 6],
    status: SampleStatus,
    summary: [f64; 12],
    fit: Option<FitRow>,
    record: Option<blh::Record>,
}

pub(crate) struct FitRow {
    chebyshev: Vec<f64>,
    normalized: Vec<f64>,
    physical: Vec<f64>,
    ranges: [f64; 4],
    scalars: [f64; 4], // nmse, eps, rank, condition
}

pub(crate) const SUMMARY_NAMES: [&str; 12] = [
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

pub(crate) fn make_row(s: blh::ensemble::SampleSummary) -> Row {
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
pub(crate) fn fit_row(f: &blh::SurfaceFit) -> blh::Result<FitRow> {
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
pub(crate) struct FitColumns {
    chebyshev: Vec<f64>,
    normalized: Vec<f64>,
    physical: Vec<f64>,
    ranges: Vec<f64>,
    /// nmse, eps, rank, condition
    scalars: [Vec<f64>; 4],
    p: usize,
}

impl FitColumns {
    pub(crate) fn new(n: usize, p: usize) -> Self {
        Self {
            chebyshev: Vec::with_capacity(n * p),
            normalized: Vec::with_capacity(n * p),
            physical: Vec::with_capacity(n * p),
            ranges: Vec::with_capacity(n * 4),
            scalars: std::array::from_fn(|_| Vec::with_capacity(n)),
            p,
        }
    }

    pub(crate) fn push(&mut self, fit: Option<&FitRow>) {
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

    pub(crate) fn set_items(self, py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<()> {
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
pub(crate) struct Columns {
    params: Vec<f64>,
    status: Vec<u8>,
    messages: Vec<String>,
    summaries: Vec<Vec<f64>>,
    /// when fitted
    fits: Option<FitColumns>,
    /// the arrays of [`record_columns`] (n x m each) when records are kept
    records: Vec<Vec<f64>>,
    /// with every array only
    regime: Vec<i8>,
    m: usize,
    arrays: RecordArrays,
}

/// A record array: its name and where a [`Record`] keeps it.
type RecordColumn = (&'static str, fn(&Record) -> &Vec<f64>);

/// The float arrays of the records kept under each choice, in the order they are
/// returned (the `regime` array, i8, comes with `All` besides them).
fn record_columns(arrays: RecordArrays) -> &'static [RecordColumn] {
    match arrays {
        RecordArrays::All => &[
            ("x", |r| &r.x),
            ("v", |r| &r.v),
            ("a", |r| &r.a),
            ("r", |r| &r.r),
            ("z", |r| &r.z),
        ],
        RecordArrays::FitInputs => &[("x", |r| &r.x), ("v", |r| &r.v), ("r", |r| &r.r)],
    }
}

/// How many float arrays a record keeps under `arrays` (for memory checks).
pub(crate) fn record_array_count(arrays: RecordArrays) -> usize {
    record_columns(arrays).len()
}

impl Columns {
    /// Columns for n samples of p coefficients, with records of `m` samples of the
    /// given arrays when `records` is `Some((m, arrays))`.
    pub(crate) fn new(n: usize, p: usize, records: Option<(usize, RecordArrays)>) -> Self {
        let (m, arrays) = records.unwrap_or((0, RecordArrays::FitInputs));
        let with_regime = m > 0 && arrays == RecordArrays::All;
        let n_columns = if m > 0 {
            record_columns(arrays).len()
        } else {
            0
        };
        Self {
            params: Vec::with_capacity(6 * n),
            status: Vec::with_capacity(n),
            messages: Vec::with_capacity(n),
            summaries: (0..SUMMARY_NAMES.len())
                .map(|_| Vec::with_capacity(n))
                .collect(),
            fits: (p > 0).then(|| FitColumns::new(n, p)),
            records: (0..n_columns).map(|_| Vec::with_capacity(n * m)).collect(),
            regime: Vec::with_capacity(if with_regime { n * m } else { 0 }),
            m,
            arrays,
        }
    }

    pub(crate) fn push(&mut self, row: Row) {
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
                    for (column, (_, values)) in
                        self.records.iter_mut().zip(record_columns(self.arrays))
                    {
                        column.extend(values(rec));
                    }
                    if self.arrays == RecordArrays::All {
                        self.regime.extend(&rec.regime);
                    }
                }
                None => {
                    for column in &mut self.records {
                        column.extend(std::iter::repeat_n(f64::NAN, self.m));
                    }
                    if self.arrays == RecordArrays::All {
                        self.regime.extend(std::iter::repeat_n(0i8, self.m));
                    }
                }
            }
        }
    }

    /// Moves the columns into `d`: params, status, messages, the summaries, the fit
    /// forms (when fitted) and the records (when kept).
    pub(crate) fn set_items(self, py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<()> {
        let n = self.status.len();
        let m = self.m;
        let keep_records = m > 0;
        let Columns {
            params,
            status,
            messages,
            summaries,
            fits,
            records,
            regime,
            arrays,
            ..
        } = self;
        d.set_item("params", flat_array(py, n, 6, params))?;
        d.set_item("status", status.into_pyarray(py))?;
        d.set_item("messages", messages)?;
        for (name, column) in SUMMARY_NAMES.iter().zip(summaries) {
            d.set_item(*name, column.into_pyarray(py))?;
        }
        if let Some(fits) = fits {
            fits.set_items(py, d)?;
        }
        if keep_records {
            for ((name, _), column) in record_columns(arrays).iter().zip(records) {
                d.set_item(*name, flat_array(py, n, m, column))?;
            }
            if arrays == RecordArrays::All {
                d.set_item(
                    "regime",
                    Array2::from_shape_vec((n, m), regime)
                        .expect("shape")
                        .into_pyarray(py),
                )?;
            }
        }
        Ok(())
    }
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
