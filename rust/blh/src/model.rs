//! Restoring-force laws r(x, v, z) with a discrete regime: the extension point that the
//! integrator is generic over. The BLH element lives here; identified polynomial models
//! and other hysteretic laws implement the same trait.

use crate::params::BlhParams;
use std::fmt::Debug;

/// What a restoring-force law returns at one state: the force and the rates of its
/// internal variable and of the dissipated energies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceRates {
    /// restoring force r \[N\]
    pub force: f64,
    /// dz/dt of the internal variable [m/s]
    pub internal_rate: f64,
    /// viscous dissipation rate c v^2 \[W\]
    pub viscous_power: f64,
    /// hysteretic dissipation rate \[W\]
    pub hysteretic_power: f64,
}

/// Kind of a regime switch, kept with each event of a record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    /// elastic -> yielding in the positive (+1) or negative (-1) direction
    Yield(i8),
    /// yielding -> elastic (the velocity changed sign)
    Unload,
}

impl EventKind {
    /// +1 / -1 for yield, 0 for unloading (the code stored in records).
    pub fn code(self) -> i8 {
        match self {
            Self::Yield(s) => s,
            Self::Unload => 0,
        }
    }
}

/// A restoring-force law with a discrete regime, smooth inside each regime.
///
/// The integrator advances `(x, v, z)` with the law's rates inside one regime and
/// watches [`guard`](Self::guard): when it turns positive the regime has been left, the
/// integrator locates the crossing inside the step and calls [`switch`](Self::switch).
pub trait RestoringForce: Debug + Send + Sync {
    /// The discrete regime (BLH: elastic or yielding in a direction).
    type Regime: Copy + PartialEq + Debug + Send + Sync;
    /// What the law remembers beyond `(z, regime)` between events, changed only by
    /// [`switch`](Self::switch) (the stops of a Prandtl-Ishlinskii law; `()` for BLH).
    type Memory: Clone + Debug + Send + Sync;

    /// Regime and internal variable at rest (x = v = 0).
    fn initial(&self) -> (Self::Regime, f64);
    /// The memory at rest.
    fn initial_memory(&self) -> Self::Memory;
    /// Force and rates at `(x, v, z)` in `regime`.
    fn rates(&self, x: f64, v: f64, z: f64, regime: Self::Regime) -> ForceRates;
    /// Event function: <= 0 while the state belongs to `regime`, > 0 once it has left.
    fn guard(&self, x: f64, v: f64, z: f64, regime: Self::Regime) -> f64;
    /// The guard's rate of change along the motion, at `(x, v, z)` with acceleration `a`
    /// and internal rate `z_rate` (of the branch that is the guard there, for a guard
    /// that is a maximum). The integrator's first trial for a switch comes from it
    /// (default None: secants alone, as for a law whose guard has no simple rate).
    #[allow(
        clippy::too_many_arguments,
        reason = "the state and its rates, unbundled"
    )]
    fn guard_rate(
        &self,
        _x: f64,
        _v: f64,
        _z: f64,
        _a: f64,
        _z_rate: f64,
        _regime: Self::Regime,
    ) -> Option<f64> {
        None
    }
    /// The regime after the guard crossed zero at `(x, v, *z)`; may project `z` onto the
    /// regime boundary. `force` is the load at that instant and `mass` the oscillator mass.
    /// Returns the new regime and the event kind (None when the regime does not change).
    #[allow(
        clippy::too_many_arguments,
        reason = "the state at the event, unbundled"
    )]
    fn switch(
        &self,
        x: f64,
        v: f64,
        z: &mut f64,
        regime: Self::Regime,
        force: f64,
        mass: f64,
        memory: &mut Self::Memory,
    ) -> (Self::Regime, Option<EventKind>);
    /// Potential energy stored in the element \[J\].
    fn stored_energy(&self, x: f64, z: f64, memory: &Self::Memory) -> f64;
    /// Integer code of a regime for records (BLH: 0 elastic, +1 / -1 yielding).
    fn regime_code(&self, regime: Self::Regime) -> i8;
    /// A reason to stop if the state is outside where the law is valid (default: never).
    fn divergence(&self, _x: f64, _v: f64) -> Option<String> {
        None
    }
    /// For laws linear in (x, v, z) inside `regime`: the coefficients of
    /// `r = kx x + kz z + c v`, `z' = zv v`, viscous power `c v^2` and hysteretic power
    /// `ph z v`. The integrator then precomputes the RK4 map of a regular step
    /// (default None: the general right-hand side every stage).
    fn linear_regime(&self, _regime: Self::Regime) -> Option<LinearRegime> {
        None
    }
    /// For a linear regime whose guard is affine in |z| and v: its coefficients (see
    /// [`LinearGuard`]). The integrator then tests the regular steps of several samples at
    /// once (default None: [`Self::guard`] sample by sample).
    fn linear_guard(&self, _regime: Self::Regime) -> Option<LinearGuard> {
        None
    }
}

/// The rate of `max(a, b)` for two branches given as (value, rate): the rate of the larger
/// (of the first on a tie), as the laws whose guard is such a maximum report it.
#[inline]
pub(crate) fn rate_of_max(a: (f64, f64), b: (f64, f64)) -> f64 {
    if a.0 >= b.0 { a.1 } else { b.1 }
}

/// A guard `(abs_z |z| + v_coef v) + constant`, evaluated in that order, whose value is
/// positive exactly where [`RestoringForce::guard`] is, at every finite state of its regime
/// (see [`RestoringForce::linear_guard`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinearGuard {
    /// coefficient of |z| (the guard's units per metre)
    pub abs_z: f64,
    /// coefficient of v (the guard's units per m/s)
    pub v_coef: f64,
    /// constant term (the guard's units: m for the BLH elastic guard, m/s while yielding)
    pub constant: f64,
}

impl LinearGuard {
    /// The guard's value at velocity `v` and internal variable `z`.
    #[inline(always)]
    pub fn value(&self, v: f64, z: f64) -> f64 {
        (self.abs_z * z.abs() + self.v_coef * v) + self.constant
    }
}

/// A regime in which the law is linear (see [`RestoringForce::linear_regime`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearRegime {
    /// stiffness on x \[N/m\]
    pub kx: f64,
    /// stiffness on z \[N/m\]
    pub kz: f64,
    /// damping \[N s/m\]
    pub c: f64,
    /// dz/dt = zv v
    pub zv: f64,
    /// hysteretic power = ph z v
    pub ph: f64,
}

/// Regime of the BLH element.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlhRegime {
    /// elastic: z follows x
    Elastic,
    /// yielding with z = sign * x_y, sign = +1 or -1
    Yielding(i8),
}

/// The damped bilinear hysteretic element (kinematic hardening; docs/theory/model.md):
///
/// `r = k2 x + (k1 - k2) z + c v`, `z' = v` while elastic, `z' = 0` while yielding,
/// `c = c1` elastic, `c = c2` yielding; yielding when `|z| = x_y` and `v z >= 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BilinearHysteretic {
    /// x_y \[m\]
    pub yield_displacement: f64,
    /// elastic stiffness \[N/m\]
    pub k1: f64,
    /// post-yield stiffness \[N/m\]
    pub k2: f64,
    /// elastic damping \[N s/m\]
    pub c1: f64,
    /// yielding damping \[N s/m\]
    pub c2: f64,
}

impl BilinearHysteretic {
    /// The element of a parameter set (its mass belongs to the oscillator).
    pub fn from_params(p: &BlhParams) -> Self {
        Self {
            yield_displacement: p.yield_displacement,
            k1: p.k1,
            k2: p.k2,
            c1: p.c1,
            c2: p.c2,
        }
    }

    #[inline]
    fn elastic_force(&self, x: f64, v: f64, z: f64) -> f64 {
        self.k2 * x + (self.k1 - self.k2) * z + self.c1 * v
    }

    /// The force of the element driven along a displacement history from rest, sampled
    /// at step `dt` \[s\] with its velocity: z is the stop operator of the history's
    /// Hermite interpolant ([`crate::stop::TurningPath`]), and a sample is yielding (c2)
    /// where |z| = x_y and the motion is outward. A displacement-controlled test of the
    /// element; no oscillator is integrated.
    ///
    /// # Errors
    /// Arrays of different lengths, empty or not finite, or `dt` not positive.
    pub fn force_along(&self, x: &[f64], v: &[f64], dt: f64) -> crate::Result<Vec<f64>> {
        let path = crate::stop::TurningPath::new(x, v, dt)?;
        let mut z = vec![0.0; x.len()];
        path.stop(self.yield_displacement, 0.0, &mut z);
        Ok(x.iter()
            .zip(v)
            .zip(&z)
            .map(|((&x, &v), &z)| {
                let yielding = z.abs() >= self.yield_displacement && v * z > 0.0;
                let c = if yielding { self.c2 } else { self.c1 };
                self.k2 * x + (self.k1 - self.k2) * z + c * v
            })
            .collect())
    }
}

impl RestoringForce for BilinearHysteretic {
    type Regime = BlhRegime;
    type Memory = ();

    fn initial(&self) -> (BlhRegime, f64) {
        (BlhRegime::Elastic, 0.0)
    }

    fn initial_memory(&self) {}

    #[inline]
    fn rates(&self, x: f64, v: f64, z: f64, regime: BlhRegime) -> ForceRates {
        let dk = self.k1 - self.k2;
        match regime {
            BlhRegime::Elastic => ForceRates {
                force: self.k2 * x + dk * z + self.c1 * v,
                internal_rate: v,
                viscous_power: self.c1 * v * v,
                hysteretic_power: 0.0,
            },
            BlhRegime::Yielding(_) => ForceRates {
                force: self.k2 * x + dk * z + self.c2 * v,
                internal_rate: 0.0,
                viscous_power: self.c2 * v * v,
                hysteretic_power: dk * z * v,
            },
        }
    }

    #[inline]
    fn guard(&self, _x: f64, v: f64, z: f64, regime: BlhRegime) -> f64 {
        match regime {
            BlhRegime::Elastic => z.abs() - self.yield_displacement,
            BlhRegime::Yielding(s) => -f64::from(s) * v,
        }
    }

    #[inline]
    fn guard_rate(
        &self,
        _x: f64,
        _v: f64,
        z: f64,
        a: f64,
        z_rate: f64,
        regime: BlhRegime,
    ) -> Option<f64> {
        Some(match regime {
            BlhRegime::Elastic => z.signum() * z_rate,
            BlhRegime::Yielding(s) => -f64::from(s) * a,
        })
    }

    fn switch(
        &self,
        x: f64,
        v: f64,
        z: &mut f64,
        regime: BlhRegime,
        force: f64,
        mass: f64,
        _memory: &mut (),
    ) -> (BlhRegime, Option<EventKind>) {
        match regime {
            BlhRegime::Elastic => {
                let s: i8 = if *z > 0.0 { 1 } else { -1 };
                *z = f64::from(s) * self.yield_displacement;
                let sf = f64::from(s);
                // Moving outward: yield. A tangential touch (v = 0) yields only if the
                // elastic acceleration pushes outward, so no event chatter at v = a = 0.
                let outward = if v * sf != 0.0 {
                    v * sf > 0.0
                } else {
                    sf * (force - self.elastic_force(x, v, *z)) / mass > 0.0
                };
                if outward {
                    (BlhRegime::Yielding(s), Some(EventKind::Yield(s)))
                } else {
                    (BlhRegime::Elastic, None)
                }
            }
            // The velocity changed sign while yielding: unloading, z stays at s x_y.
            BlhRegime::Yielding(_) => (BlhRegime::Elastic, Some(EventKind::Unload)),
        }
    }

    fn stored_energy(&self, x: f64, z: f64, _memory: &()) -> f64 {
        0.5 * self.k2 * x * x + 0.5 * (self.k1 - self.k2) * z * z
    }

    fn regime_code(&self, regime: BlhRegime) -> i8 {
        match regime {
            BlhRegime::Elastic => 0,
            BlhRegime::Yielding(s) => s,
        }
    }

    fn linear_regime(&self, regime: BlhRegime) -> Option<LinearRegime> {
        let dk = self.k1 - self.k2;
        Some(match regime {
            BlhRegime::Elastic => LinearRegime {
                kx: self.k2,
                kz: dk,
                c: self.c1,
                zv: 1.0,
                ph: 0.0,
            },
            BlhRegime::Yielding(_) => LinearRegime {
                kx: self.k2,
                kz: dk,
                c: self.c2,
                zv: 0.0,
                ph: dk,
            },
        })
    }

    /// [`Self::guard`] as a linear form: `1 |z| + 0 v - zy` is `|z| - zy` exactly (|z| + 0
    /// is |z|), and `0 |z| - s v + 0` is `-s v` up to the sign of a zero.
    fn linear_guard(&self, regime: BlhRegime) -> Option<LinearGuard> {
        Some(match regime {
            BlhRegime::Elastic => LinearGuard {
                abs_z: 1.0,
                v_coef: 0.0,
                constant: -self.yield_displacement,
            },
            BlhRegime::Yielding(s) => LinearGuard {
                abs_z: 0.0,
                v_coef: -f64::from(s),
                constant: 0.0,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The BLH law's linear guards have its guards' values, up to the sign of a zero, so
    /// they are positive at the same states: around and on the yield surface, at zeros of
    /// either sign, subnormals and the largest magnitudes.
    #[test]
    fn linear_guards_have_the_values_of_the_guards() {
        let law = BilinearHysteretic::from_params(&crate::BlhParams::default());
        let zy = law.yield_displacement;
        let mut values = vec![0.0, 5e-324, 1e-300, 0.3, 1.0, 7.5, 1e300, f64::MAX];
        values.extend([zy, zy.next_up(), zy.next_down(), 0.5 * zy, 2.0 * zy]);
        let values: Vec<f64> = values.iter().flat_map(|&a| [a, -a]).collect();
        for regime in [
            BlhRegime::Elastic,
            BlhRegime::Yielding(1),
            BlhRegime::Yielding(-1),
        ] {
            let form = law.linear_guard(regime).expect("every BLH regime");
            for &v in &values {
                for &z in &values {
                    let (g, linear) = (law.guard(0.0, v, z, regime), form.value(v, z));
                    assert!(
                        g == linear && (g > 0.0) == (linear > 0.0),
                        "{regime:?} at v {v:e}, z {z:e}: guard {g:e}, linear {linear:e}"
                    );
                }
            }
        }
    }
}
