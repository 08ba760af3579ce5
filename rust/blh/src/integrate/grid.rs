//! The output grid and the integrator's options.

use crate::error::{BlhError, Result, memory_limit, positive};

/// Uniform output grid `t_i = i dt`, `i = 0..=n_intervals`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeGrid {
    dt: f64,
    n_intervals: usize,
}

impl TimeGrid {
    /// Most output samples one record may have (its 11 arrays take 88 bytes a sample).
    pub const MAX_SAMPLES: usize = 10_000_000;

    /// A grid of step `dt` \[s\] over `[0, duration]` \[s\]; the last sample is at
    /// `floor(duration / dt) dt` (within rounding of `duration` when it divides evenly).
    pub fn new(duration: f64, dt: f64) -> Result<Self> {
        positive("duration", duration)?;
        positive("dt", dt)?;
        if dt > duration {
            return Err(BlhError::InvalidParameter {
                name: "dt",
                value: dt,
                allowed: "finite, > 0 and <= duration (the output step cannot exceed the record)",
            });
        }
        let ratio = duration / dt;
        let n = (ratio + 1e-9 * ratio.max(1.0)).floor();
        if !(n <= Self::MAX_SAMPLES as f64) {
            return Err(memory_limit(
                "dt",
                "the record (duration / dt samples x 11 arrays)",
                n * 88.0,
                Self::MAX_SAMPLES as f64 * 88.0,
                "use a larger dt or a shorter duration",
            ));
        }
        Ok(Self {
            dt,
            n_intervals: n as usize,
        })
    }

    /// The output step \[s\].
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Number of output intervals (the record has one more sample).
    pub fn n_intervals(&self) -> usize {
        self.n_intervals
    }
    /// Number of output times t_i = i dt, i = 0..=n_intervals.
    pub fn n_times(&self) -> usize {
        self.n_intervals + 1
    }
    /// Time of the last sample \[s\].
    pub fn end(&self) -> f64 {
        self.time(self.n_intervals)
    }
    #[inline]
    /// Time of output sample `i` \[s\], i dt (exact at the end of the grid).
    pub fn time(&self, i: usize) -> f64 {
        i as f64 * self.dt
    }
}

/// Internal step control and guards, and which arrays a record fills.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegratorOptions {
    /// RK4 steps per output interval (internal step h = dt / substeps).
    pub substeps: usize,
    /// Bound on internal steps per record (None: 10 x (the regular steps + the load's
    /// knots inside the record) + 100,000).
    pub max_steps: Option<usize>,
    /// Bound on regime switches per record (guards against chatter).
    pub max_events: usize,
    /// The arrays of each [`Record`](super::Record) (the summary and the events are always complete).
    pub arrays: RecordArrays,
}

/// Which arrays a [`Record`](super::Record) fills.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RecordArrays {
    /// every array (default)
    #[default]
    All,
    /// x, v and r only, what the restoring-force fit reads (the others stay empty): for
    /// ensembles that keep summaries and fits, not records
    FitInputs,
}

impl crate::names::Named for RecordArrays {
    const ARGUMENT: &'static str = "record_arrays";
    const NAMES: &'static [(&'static str, Self)] =
        &[("all", Self::All), ("fit_inputs", Self::FitInputs)];
}

impl Default for IntegratorOptions {
    /// `substeps = 2` (h = 5 ms at dt = 10 ms) keeps the reference case converged to 7e-9 relative
    /// (1e-7 with one substep; see `examples/convergence.rs`), with margin for stiffer samples.
    fn default() -> Self {
        Self {
            substeps: 2,
            max_steps: None,
            max_events: 100_000,
            arrays: RecordArrays::All,
        }
    }
}

impl IntegratorOptions {
    /// Checks the options.
    ///
    /// # Errors
    /// [`BlhError::InvalidParameter`] naming `substeps`, `max_steps` or `max_events`.
    pub fn validate(&self) -> Result<()> {
        if self.substeps == 0 || self.substeps > 1_000_000 {
            return Err(BlhError::InvalidParameter {
                name: "substeps",
                value: self.substeps as f64,
                allowed: "an integer in [1, 1000000]",
            });
        }
        if self.max_events == 0 {
            return Err(BlhError::InvalidParameter {
                name: "max_events",
                value: 0.0,
                allowed: "an integer >= 1",
            });
        }
        if self.max_steps == Some(0) {
            return Err(BlhError::InvalidParameter {
                name: "max_steps",
                value: 0.0,
                allowed: "an integer >= 1",
            });
        }
        Ok(())
    }
}
