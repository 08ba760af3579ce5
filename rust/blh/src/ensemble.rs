//! Monte Carlo ensembles (docs/theory/sampling.md): one execution path runs the samples `[a, b)` of an
//! ensemble in parallel and hands each sample's outcome to a caller-supplied function
//! (a sink), so full records, summaries with fits, or accumulators all share it.
//!
//! Reproducibility: sample i's parameters come from streams keyed by (seed, parameter
//! name, i) (see [`crate::sampling`]); samples are independent and results are returned
//! in index order, so any thread count and any chunking of the index range give the
//! same bits.

use crate::error::{BlhError, Result};
use crate::fit::{FitOptions, SurfaceFit, fit_surface};
use crate::integrate::{
    IntegratorOptions, LANES, Oscillator, Record, Summary, TabulatedLoad, TimeGrid, simulate_group,
};
use crate::load::Load;
use crate::model::BilinearHysteretic;
use crate::names::Named;
use crate::parallel::{panic_message, with_threads};
use crate::params::{BlhParams, Parameter};
use crate::sampling::{Distribution, TruncationMethod, stream};
use rayon::prelude::*;
use std::ops::Range;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};

/// Largest total size of per-sample arrays an ensemble call may allocate.
pub const MEMORY_LIMIT_BYTES: u128 = 8 << 30;

/// Where each sample's parameters come from.
#[derive(Debug, Clone, PartialEq)]
pub enum ParameterSource {
    /// explicit parameters, sample i = element i
    Explicit(Vec<BlhParams>),
    /// `base` with the listed parameters drawn independently per sample
    Random {
        /// the parameters that are not random
        base: BlhParams,
        /// the random parameters and their laws
        random: Vec<(Parameter, Distribution)>,
        /// the seed of the keyed streams
        seed: u64,
    },
}

impl ParameterSource {
    /// Number of samples available (None: any number).
    pub fn len(&self) -> Option<usize> {
        match self {
            Self::Explicit(p) => Some(p.len()),
            Self::Random { .. } => None,
        }
    }

    /// Whether an explicit source has no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == Some(0)
    }

    /// Checks the base parameters and the laws.
    ///
    /// # Errors
    /// The first invalid parameter or distribution.
    pub fn validate(&self) -> Result<()> {
        if let Self::Random { random, .. } = self {
            for (i, (p, d)) in random.iter().enumerate() {
                d.validate()?;
                if random[..i].iter().any(|(q, _)| q == p) {
                    return Err(BlhError::InvalidInput {
                        name: "random",
                        reason: format!("parameter {} is listed twice", p.name()),
                    });
                }
            }
        }
        Ok(())
    }

    /// Parameters of sample `index` (not validated: a bad draw is that sample's status).
    pub fn params(&self, index: usize) -> Result<BlhParams> {
        match self {
            Self::Explicit(p) => p.get(index).copied().ok_or_else(|| BlhError::InvalidInput {
                name: "range",
                reason: format!(
                    "sample {index} is beyond the {} explicit parameter sets",
                    p.len()
                ),
            }),
            Self::Random { base, random, seed } => {
                let mut out = *base;
                for (p, d) in random {
                    let mut rng = stream(*seed, p.name(), index as u64);
                    out.set(*p, d.sample(&mut rng)?);
                }
                Ok(out)
            }
        }
    }
}

/// The random parameters of each of the paper's cases (Table 1).
pub const PAPER_CASES: [(u32, &[Parameter]); 4] = [
    (1, &[Parameter::YieldDisplacement]),
    (2, &[Parameter::K1]),
    (3, &[Parameter::K2]),
    (
        4,
        &[Parameter::YieldDisplacement, Parameter::K1, Parameter::K2],
    ),
];

/// The paper's coefficient of variation of every random parameter (Table 1).
pub const PAPER_CV: f64 = 0.5;

/// The paper's lower truncation, as a fraction of the mean.
pub const PAPER_LOWER_FRACTION: f64 = 0.01;

/// The random parameters of the paper's case 1..=4 ([`PAPER_CASES`]): Gaussian, mean =
/// nominal, CV [`PAPER_CV`], truncated below at [`PAPER_LOWER_FRACTION`] of the mean.
pub fn paper_case(
    case: u32,
    nominal: &BlhParams,
    method: TruncationMethod,
) -> Result<Vec<(Parameter, Distribution)>> {
    let which = PAPER_CASES
        .iter()
        .find(|(k, _)| *k == case)
        .map(|(_, w)| *w)
        .ok_or(BlhError::InvalidParameter {
            name: "case",
            value: f64::from(case),
            allowed: "one of 1, 2, 3, 4",
        })?;
    which
        .iter()
        .map(|&p| {
            Ok((
                p,
                Distribution::paper(nominal.get(p), PAPER_CV, PAPER_LOWER_FRACTION, method)?,
            ))
        })
        .collect()
}

/// The per-sample status codes every result reports, and their names: the one table.
pub mod status {
    /// the sample ran and, where asked, was fitted
    pub const OK: u8 = 0;
    /// drawing or validating its parameters failed (or it has no model of the law asked)
    pub const PARAMETERS: u8 = 1;
    /// the simulation failed or diverged
    pub const SIMULATION: u8 = 2;
    /// the fit failed
    pub const FIT: u8 = 3;
    /// a nonlinear fit stopped before its convergence test held
    pub const NOT_CONVERGED: u8 = 4;
    /// `(code, name)` of every status.
    pub const NAMES: [(u8, &str); 5] = [
        (OK, "ok"),
        (PARAMETERS, "parameters"),
        (SIMULATION, "simulation"),
        (FIT, "fit"),
        (NOT_CONVERGED, "not_converged"),
    ];
}

/// What went wrong with one sample (the ensemble itself goes on).
#[derive(Debug, Clone, PartialEq)]
pub enum SampleStatus {
    /// the sample ran and, where asked, was fitted
    Ok,
    /// drawing or validating the parameters failed
    Parameters(BlhError),
    /// the simulation failed (divergence, step or event limit)
    Simulation(BlhError),
    /// the record was fine but the restoring-force fit failed
    Fit(BlhError),
}

impl SampleStatus {
    /// Whether the sample succeeded.
    pub fn is_ok(&self) -> bool {
        matches!(self, Self::Ok)
    }
    /// Stable integer code ([`status`]).
    pub fn code(&self) -> u8 {
        match self {
            Self::Ok => status::OK,
            Self::Parameters(_) => status::PARAMETERS,
            Self::Simulation(_) => status::SIMULATION,
            Self::Fit(_) => status::FIT,
        }
    }
    /// The error of a failed sample.
    pub fn error(&self) -> Option<&BlhError> {
        match self {
            Self::Ok => None,
            Self::Parameters(e) | Self::Simulation(e) | Self::Fit(e) => Some(e),
        }
    }
    /// Human-readable status ("ok" or the stage and the error).
    pub fn message(&self) -> String {
        match self {
            Self::Ok => "ok".into(),
            Self::Parameters(e) => format!("parameters: {e}"),
            Self::Simulation(e) => format!("simulation: {e}"),
            Self::Fit(e) => format!("fit: {e}"),
        }
    }
}

/// An ensemble of BLH oscillators under one load, ready to run any sub-range.
///
/// # Examples
/// The paper's case 1 (k1 and k2 random): 200 samples on every core, simulated and
/// fitted; the same samples, bit for bit, on any number of threads or in any sub-range.
/// ```
/// use blh::ensemble::{Ensemble, ParameterSource, paper_case, summarize_sample};
/// use blh::*;
/// let load = SweptSine::paper(SweepPhase::Paper);
/// let base = BlhParams::default();
/// let source = ParameterSource::Random {
///     base,
///     random: paper_case(1, &base, TruncationMethod::InverseCdf)?,
///     seed: 0,
/// };
/// let ens = Ensemble::new(source, &load, TimeGrid::new(5.0, 0.01)?, IntegratorOptions::default())?;
/// let fit = FitOptions::default();
/// let all = ens.run(0..200, 0, None, |s| summarize_sample(s, Some(&fit), false))?;
/// let part = ens.run(50..60, 1, None, |s| summarize_sample(s, Some(&fit), false))?;
/// assert!(all.iter().all(|s| s.status.is_ok()));
/// assert_eq!(all[55].summary, part[5].summary);
/// # Ok::<(), BlhError>(())
/// ```
#[derive(Debug)]
pub struct Ensemble<'a> {
    parameters: ParameterSource,
    table: TabulatedLoad<'a>,
    integrator: IntegratorOptions,
    panic_at: Option<usize>,
    /// one realization of a random load per sample (None: the shared load)
    per_sample: Option<crate::load::RealizationLoad>,
}

/// Outcome of one sample handed to a sink.
#[derive(Debug)]
pub struct SampleRun {
    /// the sample's index
    pub index: usize,
    /// its parameters
    pub params: BlhParams,
    /// the record, or why there is none
    pub record: std::result::Result<Record, SampleStatus>,
}

impl<'a> Ensemble<'a> {
    /// An ensemble of `source`'s samples under `load` on `grid`.
    ///
    /// # Errors
    /// Invalid parameters, options or load, or a load that does not cover the grid.
    pub fn new(
        parameters: ParameterSource,
        load: &'a dyn Load,
        grid: TimeGrid,
        integrator: IntegratorOptions,
    ) -> Result<Self> {
        parameters.validate()?;
        integrator.validate()?;
        let table = TabulatedLoad::new(load, grid, integrator.substeps)?;
        Ok(Self {
            parameters,
            table,
            integrator,
            panic_at: None,
            per_sample: None,
        })
    }

    /// Drive sample i with realization i of `load` instead of the shared load (which then
    /// only fixes the grid). Each sample tabulates its own realization.
    pub fn with_load_per_sample(mut self, load: crate::load::RealizationLoad) -> Result<Self> {
        load.realize(0)?.check_covers(self.table.grid().end())?;
        self.per_sample = Some(load);
        Ok(self)
    }

    /// Test-only: make sample `index` panic inside the parallel run.
    #[doc(hidden)]
    pub fn with_test_panic(mut self, index: Option<usize>) -> Self {
        self.panic_at = index;
        self
    }

    /// The output grid.
    pub fn grid(&self) -> TimeGrid {
        self.table.grid()
    }
    /// Where the samples' parameters come from.
    pub fn parameters(&self) -> &ParameterSource {
        &self.parameters
    }

    /// Checks a sample range against the parameter source.
    pub fn check_range(&self, range: &Range<usize>) -> Result<()> {
        if range.start > range.end {
            return Err(BlhError::InvalidInput {
                name: "range",
                reason: format!("start {} is after end {}", range.start, range.end),
            });
        }
        if let Some(n) = self.parameters.len()
            && range.end > n
        {
            return Err(BlhError::InvalidInput {
                name: "range",
                reason: format!(
                    "end {} exceeds the {} explicit parameter sets",
                    range.end, n
                ),
            });
        }
        Ok(())
    }

    /// Runs one sample.
    pub fn run_sample(&self, index: usize) -> SampleRun {
        self.run_samples(index..index + 1)
            .pop()
            .expect("one sample")
    }

    /// Runs the samples `range` in index order on the calling thread, [`LANES`] at a
    /// time through [`simulate_group`] (bit-identical to one at a time).
    pub fn run_samples(&self, range: Range<usize>) -> Vec<SampleRun> {
        let drawn: Vec<(usize, std::result::Result<BlhParams, SampleStatus>)> = range
            .map(|index| {
                let params = self
                    .parameters
                    .params(index)
                    .and_then(|p| p.validate().map(|()| p));
                (index, params.map_err(SampleStatus::Parameters))
            })
            .collect();
        let valid = || {
            drawn
                .iter()
                .filter_map(|(i, p)| p.as_ref().ok().map(|p| (*i, p)))
        };
        let models: Vec<BilinearHysteretic> = valid()
            .map(|(_, p)| BilinearHysteretic::from_params(p))
            .collect();
        let oscillators: Vec<Oscillator<'_, BilinearHysteretic>> = valid()
            .zip(&models)
            .map(|((_, p), model)| Oscillator {
                mass: p.mass,
                model,
            })
            .collect();
        let records: Vec<Result<Record>> = match &self.per_sample {
            None => simulate_group(&oscillators, &self.table, &self.integrator),
            Some(random) => valid()
                .zip(&oscillators)
                .map(|((index, _), osc)| {
                    let load = random.realize(index as u64)?;
                    let table = TabulatedLoad::new(
                        load.as_ref(),
                        self.table.grid(),
                        self.integrator.substeps,
                    )?;
                    osc.simulate(&table, &self.integrator)
                })
                .collect(),
        };
        let mut records = records.into_iter();
        drawn
            .into_iter()
            .map(|(index, params)| match params {
                // a failed draw reports the defaults, an invalid one the drawn values
                Err(status) => SampleRun {
                    index,
                    params: self.parameters.params(index).unwrap_or_default(),
                    record: Err(status),
                },
                Ok(params) => {
                    let record = records
                        .next()
                        .expect("one record per valid sample")
                        .map_err(SampleStatus::Simulation);
                    SampleRun {
                        index,
                        params,
                        record,
                    }
                }
            })
            .collect()
    }

    /// Runs samples `range` on `n_threads` threads (0: all cores) and maps each through
    /// `sink`; results come back in index order. `cancel`, when set by another thread,
    /// stops the run with [`BlhError::Cancelled`]. A panic in any sample (a bug) is
    /// caught and returned as [`BlhError::Internal`].
    pub fn run<T, F>(
        &self,
        range: Range<usize>,
        n_threads: usize,
        cancel: Option<&AtomicBool>,
        sink: F,
    ) -> Result<Vec<T>>
    where
        T: Send,
        F: Fn(SampleRun) -> T + Sync,
    {
        self.check_range(&range)?;
        let cancelled = AtomicBool::new(false);
        let work = |group: Range<usize>| -> Option<std::thread::Result<Vec<T>>> {
            if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                cancelled.store(true, Ordering::Relaxed);
                return None;
            }
            Some(catch_unwind(AssertUnwindSafe(|| {
                if let Some(i) = self.panic_at.filter(|i| group.contains(i)) {
                    panic!("test hook: deliberate panic in sample {i}");
                }
                self.run_samples(group).into_iter().map(&sink).collect()
            })))
        };
        let groups: Vec<Range<usize>> = lane_groups(range.clone()).collect();
        let results: Vec<Option<std::thread::Result<Vec<T>>>> =
            with_threads(n_threads, || groups.into_par_iter().map(work).collect())?;
        if cancelled.load(Ordering::Relaxed) {
            return Err(BlhError::Cancelled);
        }
        let mut out = Vec::with_capacity(range.len());
        for r in results {
            match r {
                Some(Ok(t)) => out.extend(t),
                Some(Err(payload)) => return Err(BlhError::Internal(panic_message(&*payload))),
                None => return Err(BlhError::Cancelled),
            }
        }
        Ok(out)
    }
}

/// `range` cut into runs of [`LANES`] consecutive samples (the last may be shorter): the
/// unit of the vectorized integrator.
pub fn lane_groups(range: Range<usize>) -> impl Iterator<Item = Range<usize>> {
    let end = range.end;
    range
        .step_by(LANES)
        .map(move |lo| lo..(lo + LANES).min(end))
}

/// Per-sample result of [`summarize_sample`]: parameters, summaries, fit and status.
#[derive(Debug, Clone)]
pub struct SampleSummary {
    /// the sample's index
    pub index: usize,
    /// its parameters
    pub params: BlhParams,
    /// the record's summary (None when the simulation failed)
    pub summary: Option<Summary>,
    /// the surface fit, when asked and successful
    pub fit: Option<SurfaceFit>,
    /// what happened to the sample
    pub status: SampleStatus,
    /// the full record, when asked for
    pub record: Option<Record>,
}

/// The standard sink: summaries, the restoring-force fit (if `fit` is given) and,
/// optionally, the record itself.
pub fn summarize_sample(
    run: SampleRun,
    fit: Option<&FitOptions>,
    keep_record: bool,
) -> SampleSummary {
    let SampleRun {
        index,
        params,
        record,
    } = run;
    match record {
        Err(status) => SampleSummary {
            index,
            params,
            summary: None,
            fit: None,
            status,
            record: None,
        },
        Ok(rec) => {
            let (fit, status) = match fit {
                None => (None, SampleStatus::Ok),
                Some(opts) => match fit_surface(&rec.x, &rec.v, &rec.r, opts) {
                    Ok(f) => (Some(f), SampleStatus::Ok),
                    Err(e) => (None, SampleStatus::Fit(e)),
                },
            };
            SampleSummary {
                index,
                params,
                summary: Some(rec.summary),
                fit,
                status,
                record: keep_record.then_some(rec),
            }
        }
    }
}

/// Refuses a request whose per-sample arrays would exceed [`MEMORY_LIMIT_BYTES`]; `hint`
/// says what the caller can change (the number of samples `n` sizes it).
pub fn check_memory(
    what: &'static str,
    n_samples: usize,
    bytes_per_sample: usize,
    hint: &'static str,
) -> Result<()> {
    let bytes = n_samples as u128 * bytes_per_sample as u128;
    if bytes > MEMORY_LIMIT_BYTES {
        return Err(crate::error::memory_limit(
            "n",
            what,
            bytes as f64,
            MEMORY_LIMIT_BYTES as f64,
            hint,
        ));
    }
    Ok(())
}
