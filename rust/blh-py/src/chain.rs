//! Chains: shear buildings of BLH stories simulated from rest, into per-floor and
//! per-story arrays (n, T).

use blh::chain::{Chain, ChainLoad, ChainOptions};
use blh::{BilinearHysteretic, BlhParams, Load, TimeGrid};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

use crate::boundary::Wrap;
use crate::columns::flat_array;
use crate::detach::run_detached;
use crate::errors::PyBlhError;

/// Simulates a chain of BLH stories (story i below floor i) from rest; returns t (T,),
/// x, v, a_abs, drift, story_force, viscous_energy, hysteretic_energy (n, T), input_work
/// (T,), the events (t, story, kind code), the substeps used and the energy residual.
#[pyfunction]
#[pyo3(signature = (*, masses, stories, base_acceleration, floor_forces, duration, dt, min_substeps, max_events))]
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
    let ground = base_acceleration.map(|w| w.0);
    let forces: Vec<Option<Arc<dyn Load>>> =
        floor_forces.into_iter().map(|f| f.map(|w| w.0)).collect();
    let rec = run_detached(py, || {
        let chain = Chain {
            masses: masses.clone(),
            stories: laws.iter().collect(),
        };
        let refs: Vec<Option<&dyn Load>> = forces.iter().map(|f| f.as_deref()).collect();
        chain.simulate(
            ChainLoad {
                base_acceleration: ground.as_deref(),
                floor_forces: &refs,
            },
            grid,
            &ChainOptions {
                min_substeps,
                max_events,
            },
        )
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
