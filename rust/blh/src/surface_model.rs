//! An identified restoring-force surface driven as a model, `m a + rhat(x, v) = f(t)`
//! (docs/theory/prediction.md): the integrator is the same as for the BLH element. A cubic softening surface
//! can run away outside the range it was fitted on; the model reports divergence once the
//! state leaves a configurable multiple of the fitted ranges, and the integrator stops
//! with [`BlhError::Diverged`](crate::BlhError::Diverged) at that time.

use crate::error::Result;
use crate::fit::{Basis, Form, Surface, evaluate};
use crate::model::{EventKind, ForceRates, RestoringForce};

/// `r = rhat(x, v)` with no internal state and no regimes.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceModel {
    surface: Surface,
    /// the form evaluated: the fitted basis or the normalized power series on the
    /// normalized states (best conditioned), or the physical power series (fewest operations)
    form: Form,
    /// coefficients of the chosen form
    coefficients: Vec<f64>,
    basis: Basis,
    /// divergence once |x - x_mid| > limit x_half or |v - v_mid| > limit v_half
    divergence_limit: f64,
    /// 1 / x_half and 1 / v_half: the hot path multiplies instead of dividing
    inv_half: (f64, f64),
}

impl SurfaceModel {
    /// `divergence_limit` >= 1 is the multiple of the fitted half-ranges beyond which the
    /// response counts as diverged (infinite: only non-finite states count).
    pub fn new(surface: Surface, form: Form, divergence_limit: f64) -> Result<Self> {
        if !(divergence_limit >= 1.0) {
            return Err(crate::BlhError::InvalidParameter {
                name: "divergence_limit",
                value: divergence_limit,
                allowed: ">= 1 (a multiple of the fitted half-range), or inf",
            });
        }
        let (coefficients, basis) = match form {
            Form::Fitted => (surface.coefficients.clone(), surface.basis),
            Form::NormalizedPower => (surface.normalized_power_series(), Basis::Power),
            Form::PhysicalPower => (surface.power_series()?, Basis::Power),
        };
        let inv_half = (1.0 / surface.ranges.x_half, 1.0 / surface.ranges.v_half);
        Ok(Self {
            surface,
            form,
            coefficients,
            basis,
            divergence_limit,
            inv_half,
        })
    }

    /// The surface this law evaluates.
    pub fn surface(&self) -> &Surface {
        &self.surface
    }

    #[inline]
    fn force(&self, x: f64, v: f64) -> f64 {
        let r = &self.surface.ranges;
        match self.form {
            Form::Fitted | Form::NormalizedPower => {
                let (u, w) = (
                    (x - r.x_mid) * self.inv_half.0,
                    (v - r.v_mid) * self.inv_half.1,
                );
                evaluate(
                    self.basis,
                    &self.coefficients,
                    self.surface.order_x,
                    self.surface.order_v,
                    u,
                    w,
                )
            }
            // nested Horner: the hot path of predictions, no basis arrays
            Form::PhysicalPower => {
                let iv = self.surface.order_v + 1;
                self.coefficients
                    .chunks_exact(iv)
                    .rev()
                    .fold(0.0, |acc, row| {
                        acc * x + row.iter().rev().fold(0.0, |inner, &c| inner * v + c)
                    })
            }
        }
    }
}

impl RestoringForce for SurfaceModel {
    type Regime = ();
    type Memory = ();

    fn initial(&self) -> ((), f64) {
        ((), 0.0)
    }

    fn initial_memory(&self) {}

    /// The work r v dt done on the element is reported as "hysteretic" energy: a surface
    /// model does not separate storage from dissipation.
    #[inline]
    fn rates(&self, x: f64, v: f64, _z: f64, _regime: ()) -> ForceRates {
        let r = self.force(x, v);
        ForceRates {
            force: r,
            internal_rate: 0.0,
            viscous_power: 0.0,
            hysteretic_power: r * v,
        }
    }

    fn guard(&self, _x: f64, _v: f64, _z: f64, _regime: ()) -> f64 {
        -1.0
    }

    fn switch(
        &self,
        _x: f64,
        _v: f64,
        _z: &mut f64,
        regime: (),
        _f: f64,
        _m: f64,
        _memory: &mut (),
    ) -> ((), Option<EventKind>) {
        (regime, None)
    }

    fn stored_energy(&self, _x: f64, _z: f64, _memory: &()) -> f64 {
        0.0
    }

    fn regime_code(&self, _regime: ()) -> i8 {
        0
    }

    fn divergence(&self, x: f64, v: f64) -> Option<String> {
        let r = &self.surface.ranges;
        let (u, w) = (
            (x - r.x_mid) * self.inv_half.0,
            (v - r.v_mid) * self.inv_half.1,
        );
        if u.abs() > self.divergence_limit {
            Some(format!(
                "|x - x_mid| = {:.3e} exceeds {} x the fitted half-range {:.3e}",
                (x - r.x_mid).abs(),
                self.divergence_limit,
                r.x_half
            ))
        } else if w.abs() > self.divergence_limit {
            Some(format!(
                "|v - v_mid| = {:.3e} exceeds {} x the fitted half-range {:.3e}",
                (v - r.v_mid).abs(),
                self.divergence_limit,
                r.v_half
            ))
        } else {
            None
        }
    }
}
