//! Ensembles of chains with uncertain stories: every sample simulated on one shared load
//! table, its stories identified from the floor accelerations, in parallel and in index
//! order (the results do not depend on the thread count).

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use super::{Chain, ChainLoad, ChainLoadTable, ChainOptions, ChainRecord};
use crate::error::{BlhError, Result};
use crate::fit::{FitOptions, SurfaceFit, fit_surface};
use crate::integrate::TimeGrid;
use crate::model::RestoringForce;
use crate::parallel::with_threads;

/// Options of [`run_chain_ensemble`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChainEnsembleOptions {
    /// the integration options of every sample
    pub chain: ChainOptions,
    /// identify each story's surface r_i(d_i, d_i') from the floor accelerations (None:
    /// simulate only)
    pub fit: Option<FitOptions>,
    /// keep each sample's record (else its story summaries and fits only)
    pub keep_records: bool,
}

/// What one story of one sample did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StorySummary {
    /// max |d_i| over the record \[m\]
    pub peak_drift: f64,
    /// d_i at the end of the record \[m\]
    pub residual_drift: f64,
    /// hysteretic energy dissipated \[J\]
    pub hysteretic_energy: f64,
    /// located regime switches
    pub n_events: usize,
}

/// One sample of a chain ensemble.
#[derive(Debug, Clone)]
pub struct ChainSample {
    /// the sample's index in the ensemble
    pub index: usize,
    /// the simulation's error, if it failed (then nothing else is set)
    pub error: Option<BlhError>,
    /// the record, when [`ChainEnsembleOptions::keep_records`] is set
    pub record: Option<ChainRecord>,
    /// one per story
    pub stories: Vec<StorySummary>,
    /// one per story when [`ChainEnsembleOptions::fit`] is set
    pub fits: Vec<Result<SurfaceFit>>,
}

/// Story forces from the floors' absolute accelerations, as a test measures them:
/// r_i = sum_{j >= i} (f_j - m_j a_abs_j), floor-major `[story][time]`; `floor_forces`
/// are the forces applied to the floors on the same times (empty: none).
///
/// # Panics
/// If the arrays disagree in shape with `masses`.
pub fn story_forces(
    masses: &[f64],
    a_abs: &[Vec<f64>],
    floor_forces: &[Vec<f64>],
) -> Vec<Vec<f64>> {
    let n = masses.len();
    assert_eq!(a_abs.len(), n, "one acceleration history per floor");
    assert!(
        floor_forces.is_empty() || floor_forces.len() == n,
        "one force history per floor"
    );
    let m_times = a_abs.first().map_or(0, Vec::len);
    let mut out = vec![vec![0.0; m_times]; n];
    let mut above = vec![0.0; m_times];
    for j in (0..n).rev() {
        for (k, acc) in above.iter_mut().enumerate() {
            let f = floor_forces.get(j).map_or(0.0, |f| f[k]);
            *acc += f - masses[j] * a_abs[j][k];
        }
        out[j].copy_from_slice(&above);
    }
    out
}

fn chain<'m, M: RestoringForce>(masses: &[f64], laws: &'m [M]) -> Chain<'m, M> {
    Chain {
        masses: masses.to_vec(),
        stories: laws.iter().collect(),
    }
}

/// The substep count of an ensemble: the largest [`Chain::substeps`] over its samples
/// (`stories` is `[sample][story]`). A caller that runs an ensemble in parts passes it
/// as `min_substeps` to every part, so the parts run as the whole would.
///
/// # Errors
/// Invalid options, masses or story counts.
pub fn ensemble_substeps<M: RestoringForce>(
    masses: &[f64],
    stories: &[Vec<M>],
    dt: f64,
    options: &ChainOptions,
) -> Result<usize> {
    options.validate()?;
    let mut substeps = options.min_substeps;
    for laws in stories {
        let c = chain(masses, laws);
        c.validate()?;
        substeps = substeps.max(c.substeps(dt, options));
    }
    Ok(substeps)
}

/// Simulates one chain per entry of `stories` (`[sample][story]`, all with the floor
/// `masses`) under `load` on `grid`, and identifies its stories when asked. Every sample
/// runs at one substep count, the largest [`Chain::substeps`] over the samples, on one
/// shared load table; it is returned with the samples. `n_threads` = 0 uses every core;
/// `cancel`, when set by another thread, stops the run with [`BlhError::Cancelled`].
///
/// # Errors
/// Invalid masses, a story count other than the floor count, an invalid load or
/// thread count, or cancellation. A sample whose simulation fails keeps its error in
/// [`ChainSample::error`] and the others go on.
pub fn run_chain_ensemble<M: RestoringForce + Sync>(
    masses: &[f64],
    stories: &[Vec<M>],
    load: ChainLoad<'_>,
    grid: TimeGrid,
    options: &ChainEnsembleOptions,
    n_threads: usize,
    cancel: Option<&AtomicBool>,
) -> Result<(usize, Vec<ChainSample>)> {
    let substeps = ensemble_substeps(masses, stories, grid.dt(), &options.chain)?;
    if let Some(fit) = &options.fit {
        fit.validate()?;
    }
    let table = ChainLoadTable::new(load, masses.len(), grid, substeps)?;
    // the floor forces on the output times, for the story forces of the identification
    let forces_on_grid: Vec<Vec<f64>> = table
        .floors
        .iter()
        .map(|l| {
            (0..grid.n_times())
                .map(|k| l.as_ref().map_or(0.0, |l| l.node[k * substeps]))
                .collect()
        })
        .collect();
    let cancelled = AtomicBool::new(false);
    let one = |index: usize| -> ChainSample {
        if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            cancelled.store(true, Ordering::Relaxed);
        }
        let mut sample = ChainSample {
            index,
            error: None,
            record: None,
            stories: Vec::new(),
            fits: Vec::new(),
        };
        if cancelled.load(Ordering::Relaxed) {
            sample.error = Some(BlhError::Cancelled);
            return sample;
        }
        let rec = match chain(masses, &stories[index]).simulate_tabulated(&table, &options.chain) {
            Ok(rec) => rec,
            Err(e) => {
                sample.error = Some(e);
                return sample;
            }
        };
        let n = masses.len();
        sample.stories = (0..n)
            .map(|i| StorySummary {
                peak_drift: rec.drift[i].iter().fold(0.0f64, |m, d| m.max(d.abs())),
                residual_drift: rec.drift[i].last().copied().unwrap_or(0.0),
                hysteretic_energy: rec.hysteretic_energy[i].last().copied().unwrap_or(0.0),
                n_events: rec.events.iter().filter(|e| e.story == i).count(),
            })
            .collect();
        if let Some(fit) = &options.fit {
            let r = story_forces(masses, &rec.a_abs, &forces_on_grid);
            sample.fits = (0..n)
                .map(|i| {
                    let dv = rec.drift_velocity(i);
                    fit_surface(&rec.drift[i], &dv, &r[i], fit)
                })
                .collect();
        }
        if options.keep_records {
            sample.record = Some(rec);
        }
        sample
    };
    let samples: Vec<ChainSample> = with_threads(n_threads, || {
        (0..stories.len()).into_par_iter().map(one).collect()
    })?;
    if cancelled.load(Ordering::Relaxed) {
        return Err(BlhError::Cancelled);
    }
    Ok((substeps, samples))
}
