#![warn(missing_docs)]
//! # blh — bilinear hysteretic oscillators, their uncertainty, and their identification
//!
//! The core of `blh-rs` (no Python in it): the damped bilinear hysteretic element and
//! other restoring-force laws behind [`RestoringForce`], loads behind [`Load`], an
//! event-locating RK4 integrator ([`Oscillator::simulate`]), reproducible Monte Carlo
//! ensembles ([`ensemble`]) and the Masri-Caughey restoring-force fit
//! ([`fit::fit_surface`]).

pub mod accumulate;
pub mod bouc_wen;
pub mod bounded_lsq;
pub mod chain;
pub mod density;
pub mod drive;
pub mod ensemble;
pub mod error;
pub mod fit;
pub mod integrate;
pub mod law_fit;
pub mod linalg;
pub mod load;
mod log_keys;
pub mod model;
pub mod model_class;
pub mod names;
pub mod normal_tails;
pub mod order_statistics;
pub mod parallel;
pub mod params;
pub mod prandtl_ishlinskii;
pub mod sampling;
pub mod simd;
pub mod stop;
pub mod surface_model;

pub use bouc_wen::BoucWen;
pub use chain::{Chain, ChainLoad, ChainOptions, ChainRecord};
pub use drive::{ModelLoad, simulate_models, simulate_models_into};
pub use error::{BlhError, Result};
pub use fit::{
    Basis, ConditionNumber, FitMethod, FitOptions, Form, Ranges, RankPolicy, Solver, SurfaceFit,
    fit_surface,
};
pub use integrate::{
    Event, IntegratorOptions, LANES, Oscillator, Record, RecordArrays, Summary, TabulatedLoad,
    TimeGrid, group_width, simulate_group, simulate_group_of,
};
pub use load::{
    BandLimitedNoise, BaseExcitation, Harmonic, Load, RealizationLoad, SampledForce, SweepPhase,
    SweptSine, ZeroLoad,
};
pub use model::{BilinearHysteretic, BlhRegime, EventKind, ForceRates, RestoringForce};
pub use names::Named;
pub use params::{BlhParams, K0, Parameter};
pub use prandtl_ishlinskii::PrandtlIshlinskii;
pub use sampling::{Distribution, TruncationMethod};
pub use surface_model::SurfaceModel;

/// Simulates one BLH oscillator from rest under `load` on the grid `[0, duration]`,
/// output step `dt` (the convenient entry point; ensembles tabulate the load once).
///
/// # Errors
/// Invalid parameters, grid or options, a load that does not cover the grid, or a
/// failed integration (step or event limit, a non-finite state).
///
/// # Examples
/// The paper's reference oscillator under its swept sine:
/// ```
/// use blh::*;
/// let load = SweptSine::paper(SweepPhase::Paper);
/// let rec = simulate(&BlhParams::default(), &load, 5.0, 0.01, &IntegratorOptions::default())?;
/// assert_eq!(rec.x.len(), 501);
/// assert_eq!(rec.summary.n_yield_events, 10);
/// # Ok::<(), BlhError>(())
/// ```
pub fn simulate(
    params: &BlhParams,
    load: &dyn Load,
    duration: f64,
    dt: f64,
    options: &IntegratorOptions,
) -> Result<Record> {
    params.validate()?;
    options.validate()?;
    let grid = TimeGrid::new(duration, dt)?;
    let table = TabulatedLoad::new(load, grid, options.substeps)?;
    let model = BilinearHysteretic::from_params(params);
    Oscillator {
        mass: params.mass,
        model: &model,
    }
    .simulate(&table, options)
}
