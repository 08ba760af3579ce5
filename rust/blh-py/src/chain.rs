//! Chains: shear buildings of BLH stories simulated from rest, into per-floor and
//! per-story arrays (n, T).

use blh::accumulate::Moments;
use blh::chain::{
    Chain, ChainEnsembleOptions, ChainLoad, ChainOptions, ChainSample, StorySummary,
    ensemble_substeps, run_chain_ensemble as run_chain_ensemble_core,
};
use blh::ensemble::{check_memory, status as code};
use blh::{BilinearHysteretic, BlhParams, FitOptions, Load, TimeGrid};
use numpy::{IntoPyArray, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

use crate::accumulate::HistoryMoments;
use crate::boundary::{Wrap, invalid};
use crate::columns::flat_array;
use crate::detach::run_detached;
use crate::ensemble::per_sample_fit;
use crate::errors::PyBlhError;

/// A chain's loads as the bindings receive them, owned here and lent to the core.
struct Loads {
    ground: Option<Arc<dyn Load>>,
    floors: Vec<Option<Arc<dyn Load>>>,
}

impl Loads {
    fn new(
        base_acceleration: Option<Wrap<Arc<dyn Load>>>,
        floor_forces: Vec<Option<Wrap<Arc<dyn Load>>>>,
    ) -> Self {
        Self {
            ground: base_acceleration.map(|w| w.0),
            floors: floor_forces.into_iter().map(|f| f.map(|w| w.0)).collect(),
        }
    }

    /// The floor forces as references, for [`Self::lend`].
    fn floors(&self) -> Vec<Option<&dyn Load>> {
        self.floors.iter().map(|f| f.as_deref()).collect()
    }

    fn lend<'a>(&'a self, floors: &'a [Option<&'a dyn Load>]) -> ChainLoad<'a> {
        ChainLoad {
            base_acceleration: self.ground.as_deref(),
            floor_forces: floors,
        }
    }
}

fn chain_options(min_substeps: usize, max_mode_step: f64, max_events: usize) -> ChainOptions {
    ChainOptions {
        min_substeps,
        max_mode_step,
        max_events,
        max_steps: None,
    }
}

/// Simulates a chain of BLH stories (story i below floor i) from rest; returns t (T,),
/// x, v, a_abs, drift, story_force, viscous_energy, hysteretic_energy (n, T), input_work
/// (T,), the events (t, story, kind code), the substeps used and the energy residual.
#[pyfunction]
#[pyo3(signature = (*, masses, stories, base_acceleration, floor_forces, duration, dt, min_substeps, max_mode_step, max_events))]
#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
pub fn simulate_chain<'py>(
    py: Python<'py>,
    masses: Vec<f64>,
    stories: Vec<Wrap<BlhParams>>,
    base_acceleration: Option<Wrap<Arc<dyn Load>>>,
    floor_forces: Vec<Option<Wrap<Arc<dyn Load>>>>,
    duration: f64,
    dt: f64,
    min_substeps: usize,
    max_mode_step: f64,
    max_events: usize,
) -> PyResult<Bound<'py, PyDict>> {
    for s in &stories {
        s.0.validate().map_err(PyBlhError)?;
    }
    let laws: Vec<BilinearHysteretic> = stories
        .iter()
        .map(|s| BilinearHysteretic::from_params(&s.0))
        .collect();
    let grid = TimeGrid::new(duration, dt).map_err(PyBlhError)?;
    let loads = Loads::new(base_acceleration, floor_forces);
    let options = chain_options(min_substeps, max_mode_step, max_events);
    let rec = run_detached(py, || {
        let chain = Chain {
            masses: masses.clone(),
            stories: laws.iter().collect(),
        };
        let floors = loads.floors();
        chain.simulate(loads.lend(&floors), grid, &options)
    })?;
    let d = PyDict::new(py);
    let (n, m) = (rec.x.len(), rec.t.len());
    let stack = |rows: Vec<Vec<f64>>| flat_array(py, n, m, rows.into_iter().flatten().collect());
    d.set_item("t", rec.t.clone())?;
    d.set_item("x", stack(rec.x))?;
    d.set_item("v", stack(rec.v))?;
    d.set_item("a_abs", stack(rec.a_abs))?;
    d.set_item("drift", stack(rec.drift))?;
    d.set_item("story_force", stack(rec.story_force))?;
    d.set_item("viscous_energy", stack(rec.viscous_energy))?;
    d.set_item("hysteretic_energy", stack(rec.hysteretic_energy))?;
    d.set_item("input_work", rec.input_work)?;
    d.set_item(
        "events",
        rec.events
            .iter()
            .map(|e| (e.t, e.story, e.kind.code()))
            .collect::<Vec<_>>(),
    )?;
    d.set_item("substeps", rec.substeps)?;
    d.set_item("energy_residual", rec.energy_residual)?;
    Ok(d)
}

/// Runs an ensemble of chains of BLH stories: `stories` (n, n_stories, 6) are the story
/// parameter rows (mass, x_y, k1, k2, c1, c2; the row's mass is not used). Returns
/// substeps, status (n,), messages, per-story peak_drift, residual_drift,
/// hysteretic_energy and n_events (n, n_stories), the fitted coefficients (n, n_stories,
/// p) and eps (n, n_stories) when `fit` is given, drift_moments (one HistoryMoments per
/// story, over the samples that ran) and, with `keep_records`, drift, drift_velocity,
/// story_force and a_abs (n, n_stories, T).
#[pyfunction]
#[pyo3(signature = (*, masses, stories, base_acceleration, floor_forces, duration, dt, min_substeps, max_mode_step, max_events, fit, keep_records, n_threads, chunk_size, progress=None))]
#[allow(clippy::too_many_arguments, reason = "one per Python keyword")]
pub fn run_chain_ensemble<'py>(
    py: Python<'py>,
    masses: Vec<f64>,
    stories: PyReadonlyArray3<'py, f64>,
    base_acceleration: Option<Wrap<Arc<dyn Load>>>,
    floor_forces: Vec<Option<Wrap<Arc<dyn Load>>>>,
    duration: f64,
    dt: f64,
    min_substeps: usize,
    max_mode_step: f64,
    max_events: usize,
    fit: Option<Wrap<FitOptions>>,
    keep_records: bool,
    n_threads: usize,
    chunk_size: usize,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let shape = stories.shape().to_vec();
    let (n, ns) = (shape[0], shape[1]);
    if shape[2] != 6 || ns != masses.len() {
        return Err(invalid(
            "stories",
            format!(
                "shape {shape:?}: need (n, {}, 6), one parameter row per story and sample",
                masses.len()
            ),
        ));
    }
    let grid = TimeGrid::new(duration, dt).map_err(PyBlhError)?;
    let m = grid.n_times();
    let per_sample = if keep_records { 4 * ns * m * 8 } else { 0 } + ns * 64;
    check_memory(
        "the chain ensemble's per-sample arrays",
        n,
        per_sample,
        "run fewer samples per call, keep_records=False, or a coarser dt",
    )
    .map_err(PyBlhError)?;
    let rows = stories.as_array();
    let mut laws: Vec<Vec<BilinearHysteretic>> = Vec::with_capacity(n);
    for k in 0..n {
        let mut sample = Vec::with_capacity(ns);
        for i in 0..ns {
            let r = rows.slice(numpy::ndarray::s![k, i, ..]);
            let p = BlhParams::from_array([r[0], r[1], r[2], r[3], r[4], r[5]]);
            p.validate().map_err(PyBlhError)?;
            sample.push(BilinearHysteretic::from_params(&p));
        }
        laws.push(sample);
    }
    let loads = Loads::new(base_acceleration, floor_forces);
    let chain = chain_options(min_substeps, max_mode_step, max_events);
    // one substep count for the whole ensemble, so chunks run as the whole would
    let substeps_all = ensemble_substeps(&masses, &laws, dt, &chain).map_err(PyBlhError)?;
    let options = ChainEnsembleOptions {
        chain: ChainOptions {
            min_substeps: substeps_all,
            ..chain
        },
        fit: per_sample_fit(fit),
        // records stay for one chunk: the drift moments read them
        keep_records: true,
    };
    let p = options.fit.as_ref().map_or(0, FitOptions::n_coef);
    let mut substeps = 0;
    let mut status_codes = Vec::with_capacity(n);
    let mut messages = Vec::with_capacity(n);
    let mut per_story = [(); 4].map(|()| Vec::with_capacity(n * ns));
    let mut coefficients = Vec::with_capacity(n * ns * p);
    let mut eps = Vec::with_capacity(n * ns);
    let mut moments = vec![vec![Moments::default(); m]; ns];
    let mut records =
        [(); 4].map(|()| Vec::with_capacity(if keep_records { n * ns * m } else { 0 }));
    let chunk = chunk_size.max(1);
    let mut a = 0;
    while a < n || (n == 0 && a == 0) {
        let b = (a + chunk).min(n);
        let (s, part) = run_detached(py, || {
            let floors = loads.floors();
            run_chain_ensemble_core(
                &masses,
                &laws[a..b],
                loads.lend(&floors),
                grid,
                &options,
                n_threads,
                None,
            )
        })?;
        substeps = s;
        for sample in part {
            let (code, message) = sample_status(&sample);
            status_codes.push(code);
            messages.push(message);
            for i in 0..ns {
                let st = sample.stories.get(i);
                let value = |f: fn(&StorySummary) -> f64| st.map_or(f64::NAN, f);
                per_story[0].push(value(|s| s.peak_drift));
                per_story[1].push(value(|s| s.residual_drift));
                per_story[2].push(value(|s| s.hysteretic_energy));
                per_story[3].push(value(|s| s.n_events as f64));
                if p > 0 {
                    match sample.fits.get(i) {
                        Some(Ok(f)) => {
                            coefficients.extend(f.surface.chebyshev());
                            eps.push(f.eps);
                        }
                        _ => {
                            coefficients.extend(std::iter::repeat_n(f64::NAN, p));
                            eps.push(f64::NAN);
                        }
                    }
                }
            }
            if let Some(rec) = sample.record.as_ref().filter(|_| keep_records) {
                for i in 0..ns {
                    let dv = rec.drift_velocity(i);
                    records[0].extend_from_slice(&rec.drift[i]);
                    records[1].extend(dv);
                    records[2].extend_from_slice(&rec.story_force[i]);
                    records[3].extend_from_slice(&rec.a_abs[i]);
                }
            } else if keep_records {
                for arr in &mut records {
                    arr.extend(std::iter::repeat_n(f64::NAN, ns * m));
                }
            }
            // one Welford pass in sample order: the same bits for any chunking
            if let Some(rec) = &sample.record {
                for (mo, d) in moments.iter_mut().zip(&rec.drift) {
                    for (acc, x) in mo.iter_mut().zip(d) {
                        acc.add(*x);
                    }
                }
            }
        }
        py.check_signals()?;
        if let Some(cb) = &progress {
            cb.call1((b, n))?;
        }
        if b >= n {
            break;
        }
        a = b;
    }
    let d = PyDict::new(py);
    d.set_item("substeps", substeps)?;
    d.set_item("status", status_codes.into_pyarray(py))?;
    d.set_item("messages", messages)?;
    for (name, values) in [
        "peak_drift",
        "residual_drift",
        "hysteretic_energy",
        "n_events",
    ]
    .into_iter()
    .zip(per_story)
    {
        d.set_item(name, flat_array(py, n, ns, values))?;
    }
    if p > 0 {
        d.set_item(
            "coefficients",
            numpy::PyArray1::from_vec(py, coefficients).reshape([n, ns, p])?,
        )?;
        d.set_item("eps", flat_array(py, n, ns, eps))?;
    }
    if keep_records {
        for (name, values) in ["drift", "drift_velocity", "story_force", "a_abs"]
            .into_iter()
            .zip(records)
        {
            d.set_item(
                name,
                numpy::PyArray1::from_vec(py, values).reshape([n, ns, m])?,
            )?;
        }
    }
    d.set_item(
        "drift_moments",
        moments.into_iter().map(HistoryMoments).collect::<Vec<_>>(),
    )?;
    Ok(d)
}

fn sample_status(sample: &ChainSample) -> (u8, String) {
    if let Some(e) = &sample.error {
        return (code::SIMULATION, format!("simulation: {e}"));
    }
    for (i, f) in sample.fits.iter().enumerate() {
        if let Err(e) = f {
            return (code::FIT, format!("fit of story {i}: {e}"));
        }
    }
    (code::OK, "ok".into())
}
