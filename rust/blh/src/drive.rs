//! Driving many models under one load: `m a + r(x, v, ...) = f(t)` from rest for each
//! model of a slice (identified surfaces, laws with memory, true elements), in parallel,
//! with one status per model. Used for predictions under loads a model was not identified
//! with (docs/theory/prediction.md).

use crate::error::Result;
use crate::integrate::{IntegratorOptions, Oscillator, Record, Summary, TabulatedLoad, TimeGrid};
use crate::load::Load;
use crate::model::RestoringForce;
use crate::parallel::with_threads;

/// The load of [`simulate_models`]: one shared load, or realization `first + i`
/// of a random load for model i.
#[derive(Debug, Clone, Copy)]
pub enum ModelLoad<'a> {
    /// one load drives every model
    Shared(&'a dyn Load),
    /// model i is driven by realization `first + i`
    PerRealization {
        /// the random load
        load: &'a crate::load::RealizationLoad,
        /// the realization of model 0
        first: u64,
    },
}

/// Drives each model from rest under `load`, in parallel on `n_threads` threads (0: all
/// cores); one full record (or the error, e.g. divergence with its time) per model, in order.
pub fn simulate_models<M: RestoringForce>(
    models: &[M],
    mass: f64,
    load: ModelLoad<'_>,
    grid: TimeGrid,
    options: &IntegratorOptions,
    n_threads: usize,
) -> Result<Vec<Result<Record>>> {
    use rayon::prelude::*;
    let shared = prepare(mass, load, grid, options)?;
    with_threads(n_threads, || {
        models
            .par_iter()
            .enumerate()
            .map(|(i, m)| simulate_one(m, i, mass, load, shared.as_ref(), grid, options))
            .collect()
    })
}

/// Validates the inputs and tabulates a shared load once (None for per-realization loads).
fn prepare<'a>(
    mass: f64,
    load: ModelLoad<'a>,
    grid: TimeGrid,
    options: &IntegratorOptions,
) -> Result<Option<TabulatedLoad<'a>>> {
    crate::error::positive("mass", mass)?;
    options.validate()?;
    match load {
        ModelLoad::Shared(l) => Ok(Some(TabulatedLoad::new(l, grid, options.substeps)?)),
        ModelLoad::PerRealization { load, first } => {
            load.realize(first)?.check_covers(grid.end())?;
            Ok(None)
        }
    }
}

fn simulate_one<M: RestoringForce>(
    model: &M,
    i: usize,
    mass: f64,
    load: ModelLoad<'_>,
    shared: Option<&TabulatedLoad<'_>>,
    grid: TimeGrid,
    options: &IntegratorOptions,
) -> Result<Record> {
    let osc = Oscillator { mass, model };
    match (shared, load) {
        (Some(table), _) => osc.simulate(table, options),
        (None, ModelLoad::PerRealization { load, first }) => {
            let l = load.realize(first + i as u64)?;
            osc.simulate(
                &TabulatedLoad::new(l.as_ref(), grid, options.substeps)?,
                options,
            )
        }
        (None, ModelLoad::Shared(_)) => unreachable!("a shared load is always tabulated"),
    }
}

/// Like [`simulate_models`], but writes x, v, a, r of model i into row i of the
/// row-major (n, n_samples) buffers (rows of failed models are left as they are) and
/// drops each record at once, so memory stays at the outputs plus one record per thread.
/// Returns each model's summary (peak |x| with the events, energies) or its error.
#[allow(clippy::too_many_arguments, reason = "the explicit form")]
pub fn simulate_models_into<M: RestoringForce>(
    models: &[M],
    mass: f64,
    load: ModelLoad<'_>,
    grid: TimeGrid,
    options: &IntegratorOptions,
    n_threads: usize,
    x: &mut [f64],
    v: &mut [f64],
    a: &mut [f64],
    r: &mut [f64],
) -> Result<Vec<Result<Summary>>> {
    use rayon::prelude::*;
    let shared = prepare(mass, load, grid, options)?;
    let m = grid.n_times();
    for (name, buf) in [("x", &*x), ("v", &*v), ("a", &*a), ("r", &*r)] {
        if buf.len() != models.len() * m {
            return Err(crate::BlhError::InvalidInput {
                name,
                reason: format!(
                    "buffer of {} values for {} models x {m} samples",
                    buf.len(),
                    models.len()
                ),
            });
        }
    }
    with_threads(n_threads, || {
        x.par_chunks_mut(m)
            .zip(v.par_chunks_mut(m))
            .zip(a.par_chunks_mut(m))
            .zip(r.par_chunks_mut(m))
            .zip(models.par_iter().enumerate())
            .map(|((((xs, vs), as_), rs), (i, model))| {
                let rec = simulate_one(model, i, mass, load, shared.as_ref(), grid, options)?;
                xs.copy_from_slice(&rec.x);
                vs.copy_from_slice(&rec.v);
                as_.copy_from_slice(&rec.a);
                rs.copy_from_slice(&rec.r);
                Ok(rec.summary)
            })
            .collect()
    })
}
