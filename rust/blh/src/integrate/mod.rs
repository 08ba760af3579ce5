//! Event-locating fixed-step RK4 for `m a + r(x, v, z) = f(t)` (docs/theory/integration.md).
//!
//! Inside one regime the right-hand side is smooth, so classical RK4 keeps its 4th order.
//! When a step ends outside the regime (the law's guard turned positive), the crossing is
//! located by root-finding on the step length: `h -> guard(RK4_h(y))` is the RK4
//! continuous extension, itself 4th-order accurate, so the state at the event is as
//! accurate as any step end. The integration restarts from the event in the new regime.
//! Output is on the uniform grid `t_i = i dt`; each output interval is split into
//! `substeps` internal steps, and steps also stop at the load's breakpoints.
//! Energies are integrated as extra quadrature states with the motion.

mod crossing;
mod grid;
mod lanes;
mod record;
mod rk4;
mod tabulated;

pub(crate) use crossing::Crossing;
pub use grid::{IntegratorOptions, RecordArrays, TimeGrid};
pub use lanes::{LANES, group_width, simulate_group, simulate_group_of};
pub use record::{Event, Record, Summary, rms, rms_of};
pub use rk4::Oscillator;
pub use tabulated::TabulatedLoad;
pub(crate) use tabulated::{stop_point, substep_time};

/// x, v, z and the three energy quadratures (input work, viscous, hysteretic).
pub(super) const NSTATE: usize = 6;
pub(super) type State = [f64; NSTATE];
