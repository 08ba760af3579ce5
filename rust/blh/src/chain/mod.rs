//! Chain-like (shear-building) structures: n floors on a base, story i joining floor i - 1
//! (the base for i = 0) to floor i with any restoring-force law of the crate
//! (docs/theory/chain.md). Floor motions x_i are relative to the base; story i deforms by
//! the drift d_i = x_i - x_{i-1} and carries the story force r_i(d_i, d_i', z_i), so
//!
//! `m_i (x_i'' + a_g) = -r_i + r_{i+1} + f_i(t)`   (r_n = 0 above the top floor).
//!
//! The same classical RK4 as the single oscillator, with steps ending at the load's
//! knots; a story whose guard turns positive in a step is located by root-finding on the
//! step length (the earliest of all stories), switched, and the step resumed from there.
//! The internal step follows from the highest mode of the elastic chain, so stiff upper
//! stories stay resolved.

mod ensemble;
mod stepper;
mod table;

pub use ensemble::{
    ChainEnsembleOptions, ChainSample, StorySummary, ensemble_substeps, run_chain_ensemble,
    story_forces,
};
pub use table::ChainLoadTable;

use crate::error::{BlhError, Result, positive};
use crate::integrate::TimeGrid;
use crate::load::Load;
use crate::model::{EventKind, RestoringForce};
use nalgebra::{DMatrix, DVector};

/// Largest w_max h of the default step (the reference SDOF case runs at 0.031).
pub const MAX_MODE_STEP: f64 = 0.1;

/// A chain of floors with their masses and the stories below them.
#[derive(Debug)]
pub struct Chain<'m, M: RestoringForce> {
    /// floor masses m_0 (lowest) .. m_{n-1} \[kg\]
    pub masses: Vec<f64>,
    /// story i between floor i - 1 (the base for i = 0) and floor i
    pub stories: Vec<&'m M>,
}

/// What drives a chain: a base acceleration a_g(t) [m/s^2], forces on the floors \[N\], or
/// both.
#[derive(Debug, Clone, Copy)]
pub struct ChainLoad<'a> {
    /// a_g(t) \[m/s^2\] (None: a fixed base)
    pub base_acceleration: Option<&'a dyn Load>,
    /// one per floor (None: no force on that floor); empty for none at all
    pub floor_forces: &'a [Option<&'a dyn Load>],
}

/// Options of a chain simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainOptions {
    /// RK4 steps per output interval, at least; raised so that w_max h <= max_mode_step
    pub min_substeps: usize,
    /// largest w_max h of an internal step, w_max the chain's highest elastic circular
    /// frequency (default [`MAX_MODE_STEP`]); > 0
    pub max_mode_step: f64,
    /// bound on regime switches over all stories
    pub max_events: usize,
    /// bound on internal steps (None: 10 x (the regular steps + the loads' knots) +
    /// 100,000), so a chattering or runaway sample stops with a clear error
    pub max_steps: Option<usize>,
}

impl ChainOptions {
    /// Checks the options.
    ///
    /// # Errors
    /// [`BlhError::InvalidParameter`] naming `max_mode_step` or `min_substeps`.
    pub fn validate(&self) -> Result<()> {
        if !(self.max_mode_step > 0.0 && self.max_mode_step <= 2.0) {
            return Err(BlhError::InvalidParameter {
                name: "max_mode_step",
                value: self.max_mode_step,
                allowed: "in (0, 2] (w_max h; RK4 is stable to 2.8)",
            });
        }
        if self.min_substeps == 0 {
            return Err(BlhError::InvalidParameter {
                name: "min_substeps",
                value: 0.0,
                allowed: "an integer >= 1",
            });
        }
        Ok(())
    }
}

impl Default for ChainOptions {
    fn default() -> Self {
        Self {
            min_substeps: 2,
            max_mode_step: MAX_MODE_STEP,
            max_events: 1_000_000,
            max_steps: None,
        }
    }
}

/// One located regime switch of one story.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainEvent {
    /// when \[s\]
    pub t: f64,
    /// which story switched
    pub story: usize,
    /// how it switched
    pub kind: EventKind,
}

/// A simulated chain on the output grid: floor-major arrays `[floor][time]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainRecord {
    /// output times \[s\]
    pub t: Vec<f64>,
    /// floor displacements relative to the base \[m\]
    pub x: Vec<Vec<f64>>,
    /// floor velocities relative to the base \[m/s\]
    pub v: Vec<Vec<f64>>,
    /// floor absolute accelerations x_i'' + a_g [m/s^2]
    pub a_abs: Vec<Vec<f64>>,
    /// story drifts d_i = x_i - x_{i-1} \[m\] and story forces r_i \[N\]
    pub drift: Vec<Vec<f64>>,
    /// story forces r_i \[N\]
    pub story_force: Vec<Vec<f64>>,
    /// cumulative input work, and per story the viscous and hysteretic dissipation \[J\]
    pub input_work: Vec<f64>,
    /// cumulative viscous dissipation per story \[J\]
    pub viscous_energy: Vec<Vec<f64>>,
    /// cumulative hysteretic dissipation per story \[J\]
    pub hysteretic_energy: Vec<Vec<f64>>,
    /// every located regime switch, in time order
    pub events: Vec<ChainEvent>,
    /// internal RK4 steps per output interval that were used
    pub substeps: usize,
    /// input work - (kinetic + stored + dissipated) at the end \[J\]
    pub energy_residual: f64,
}

impl ChainRecord {
    /// Story i's drift velocity d_i' = v_i - v_{i-1} \[m/s\] on the output times (the
    /// base does not move relative to itself, so story 0's is v_0).
    ///
    /// # Panics
    /// If `i` is not a story of the record.
    pub fn drift_velocity(&self, i: usize) -> Vec<f64> {
        if i == 0 {
            return self.v[0].clone();
        }
        self.v[i]
            .iter()
            .zip(&self.v[i - 1])
            .map(|(a, b)| a - b)
            .collect()
    }
}

impl<M: RestoringForce> Chain<'_, M> {
    /// Validates the chain: as many stories as floors, positive finite masses.
    ///
    /// # Errors
    /// [`BlhError::InvalidInput`] naming `stories`, or [`BlhError::InvalidParameter`]
    /// naming `mass`.
    pub fn validate(&self) -> Result<()> {
        if self.masses.is_empty() || self.masses.len() != self.stories.len() {
            return Err(BlhError::InvalidInput {
                name: "stories",
                reason: format!(
                    "{} stories for {} floors: a chain has one story below each floor",
                    self.stories.len(),
                    self.masses.len()
                ),
            });
        }
        for &m in &self.masses {
            positive("mass", m)?;
        }
        Ok(())
    }

    /// The highest circular frequency [rad/s] of the chain with every story at its
    /// initial stiffness (the symmetric eigenproblem of M^-1/2 K M^-1/2).
    pub fn highest_frequency(&self) -> f64 {
        let n = self.masses.len();
        let k: Vec<f64> = self
            .stories
            .iter()
            .map(|s| {
                let (regime, z) = s.initial();
                // the secant of the story force over a small drift from rest
                let h = 1e-9;
                (s.rates(
                    h,
                    0.0,
                    z + h * s.rates(0.0, 1.0, z, regime).internal_rate,
                    regime,
                )
                .force
                    - s.rates(0.0, 0.0, z, regime).force)
                    / h
            })
            .collect();
        let mut km = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            km[(i, i)] += k[i];
            if i + 1 < n {
                km[(i, i)] += k[i + 1];
                km[(i, i + 1)] -= k[i + 1];
                km[(i + 1, i)] -= k[i + 1];
            }
        }
        let s = DVector::from_iterator(n, self.masses.iter().map(|m| 1.0 / m.sqrt()));
        let a = DMatrix::from_fn(n, n, |i, j| s[i] * km[(i, j)] * s[j]);
        let eig = nalgebra::SymmetricEigen::new(a).eigenvalues;
        eig.iter().fold(0.0f64, |m, l| m.max(*l)).max(0.0).sqrt()
    }

    /// The RK4 steps per output interval of step `dt`: at least `options.min_substeps`,
    /// and enough that w_max h <= `options.max_mode_step` for the highest elastic mode.
    pub fn substeps(&self, dt: f64, options: &ChainOptions) -> usize {
        options
            .min_substeps
            .max((self.highest_frequency() * dt / options.max_mode_step).ceil() as usize)
            .max(1)
    }

    /// Simulates the chain from rest on `grid` under `load`, at [`Chain::substeps`].
    ///
    /// # Errors
    /// An invalid chain or load, the event or step limit, or a non-finite state.
    pub fn simulate(
        &self,
        load: ChainLoad<'_>,
        grid: TimeGrid,
        options: &ChainOptions,
    ) -> Result<ChainRecord> {
        self.validate()?;
        options.validate()?;
        let table = ChainLoadTable::new(
            load,
            self.masses.len(),
            grid,
            self.substeps(grid.dt(), options),
        )?;
        self.simulate_tabulated(&table, options)
    }
}
