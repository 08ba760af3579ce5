//! Test laws shared by the integration tests.

use blh::model::{LinearGuard, LinearRegime};
use blh::*;

/// The BLH law with some of its optional methods withheld, so that a test reaches the
/// integrator's paths for laws that lack them.
#[derive(Debug)]
pub struct WithheldBlh {
    pub law: BilinearHysteretic,
    /// give the linear regimes (else the general right-hand side in every regime)
    pub linear_regimes: bool,
    /// give the guard's rate (else secants alone locate the events)
    pub guard_rate: bool,
    /// give the linear guards (else each lane's guard is tested on its own)
    pub linear_guards: bool,
}

impl RestoringForce for WithheldBlh {
    type Regime = BlhRegime;
    type Memory = ();
    fn initial(&self) -> (BlhRegime, f64) {
        self.law.initial()
    }
    fn initial_memory(&self) {}
    fn rates(&self, x: f64, v: f64, z: f64, regime: BlhRegime) -> ForceRates {
        self.law.rates(x, v, z, regime)
    }
    fn guard(&self, x: f64, v: f64, z: f64, regime: BlhRegime) -> f64 {
        self.law.guard(x, v, z, regime)
    }
    fn guard_rate(&self, x: f64, v: f64, z: f64, a: f64, rate: f64, r: BlhRegime) -> Option<f64> {
        self.guard_rate
            .then(|| self.law.guard_rate(x, v, z, a, rate, r))
            .flatten()
    }
    fn switch(
        &self,
        x: f64,
        v: f64,
        z: &mut f64,
        regime: BlhRegime,
        force: f64,
        mass: f64,
        memory: &mut (),
    ) -> (BlhRegime, Option<EventKind>) {
        self.law.switch(x, v, z, regime, force, mass, memory)
    }
    fn stored_energy(&self, x: f64, z: f64, memory: &()) -> f64 {
        self.law.stored_energy(x, z, memory)
    }
    fn regime_code(&self, regime: BlhRegime) -> i8 {
        self.law.regime_code(regime)
    }
    fn linear_regime(&self, regime: BlhRegime) -> Option<LinearRegime> {
        self.linear_regimes
            .then(|| self.law.linear_regime(regime))
            .flatten()
    }
    fn linear_guard(&self, regime: BlhRegime) -> Option<LinearGuard> {
        self.linear_guards
            .then(|| self.law.linear_guard(regime))
            .flatten()
    }
}
