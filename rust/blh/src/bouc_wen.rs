//! The Bouc-Wen law (Wen 1976), a smooth hysteresis:
//!
//! `r = alpha k x + (1 - alpha) k z + c v`,
//! `z' = v - beta |v| |z|^(n-1) z - gamma v |z|^n`   (A = 1),
//!
//! with `k > 0`, `0 <= alpha <= 1`, `beta >= |gamma|`, `beta + gamma > 0`, `n >= 1`, `c >= 0`.
//! A is fixed at 1: (A, beta, gamma, (1 - alpha) k) have a one-parameter scaling
//! redundancy. The ultimate value of z is `(1 / (beta + gamma))^(1/n)`. See
//! docs/theory/memory.md.
//!
//! |v| and |z| make the right-hand side non-smooth where v or z changes sign, so both are
//! located events: inside a regime (the signs of v and z) the law is smooth and RK4 keeps
//! its order.

use crate::error::{BlhError, Result};
use crate::model::{EventKind, ForceRates, RestoringForce, rate_of_max};
use crate::params::BlhParams;

/// Parameters of a Bouc-Wen law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoucWen {
    /// initial stiffness k [N/m]
    pub stiffness: f64,
    /// post-yield stiffness ratio alpha
    pub alpha: f64,
    /// beta [1/m^n]
    pub beta: f64,
    /// gamma [1/m^n]
    pub gamma: f64,
    /// the smoothness exponent n
    pub exponent: f64,
    /// viscous damping c [N s/m]
    pub damping: f64,
}

/// The signs of v and z in which the law is smooth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SignRegime {
    /// sign of the velocity (+1 / -1)
    pub velocity: i8,
    /// sign of z (+1 / -1)
    pub z: i8,
}

impl BoucWen {
    /// A validated law.
    ///
    /// # Errors
    /// [`BlhError::InvalidParameter`] naming the parameter outside its range.
    pub fn new(
        stiffness: f64,
        alpha: f64,
        beta: f64,
        gamma: f64,
        exponent: f64,
        damping: f64,
    ) -> Result<Self> {
        let bad = |name, value, allowed| {
            Err(BlhError::InvalidParameter {
                name,
                value,
                allowed,
            })
        };
        if !(stiffness > 0.0 && stiffness.is_finite()) {
            return bad("stiffness", stiffness, "> 0 and finite [N/m]");
        }
        if !(0.0..=1.0).contains(&alpha) {
            return bad("alpha", alpha, "in [0, 1] (post-yield stiffness ratio)");
        }
        if !(beta.is_finite() && gamma.is_finite() && beta + gamma > 0.0) {
            return bad("beta", beta, "finite, with beta + gamma > 0");
        }
        if !(beta >= gamma.abs()) {
            return bad("gamma", gamma, "|gamma| <= beta (a dissipative loop)");
        }
        if !((1.0..=20.0).contains(&exponent)) {
            return bad("exponent", exponent, "in [1, 20]");
        }
        if !(damping >= 0.0 && damping.is_finite()) {
            return bad("damping", damping, ">= 0 and finite [N s/m]");
        }
        Ok(Self {
            stiffness,
            alpha,
            beta,
            gamma,
            exponent,
            damping,
        })
    }

    /// The Bouc-Wen law equivalent to a BLH element: k = k1, alpha = k2 / k1,
    /// beta = gamma = 1 / (2 x_y^n) (so that z tends to x_y), c = c1.
    ///
    /// # Errors
    /// As [`BoucWen::new`], e.g. for k2 > k1 (alpha above 1).
    pub fn blh_equivalent(p: &BlhParams, exponent: f64) -> Result<Self> {
        let b = 0.5 / p.yield_displacement.powf(exponent);
        Self::new(p.k1, p.k2 / p.k1, b, b, exponent, p.c1)
    }

    /// The ultimate value of |z|, (1 / (beta + gamma))^(1/n) \[m\].
    pub fn ultimate_z(&self) -> f64 {
        (1.0 / (self.beta + self.gamma)).powf(1.0 / self.exponent)
    }

    /// |z|^n on the regime's smooth extension (z s_z may dip below 0 inside a step that
    /// the event location then shortens).
    #[inline]
    fn z_power(&self, z: f64, s_z: i8) -> f64 {
        let a = z * f64::from(s_z);
        let n = self.exponent;
        if n == n.trunc() && n <= 16.0 {
            a.powi(n as i32)
        } else {
            a.max(0.0).powf(n)
        }
    }

    /// (beta s_v s_z + gamma) |z|^n: the factor of v taken off z' = v (1 - ...).
    #[inline]
    fn loss(&self, z: f64, g: SignRegime) -> f64 {
        (self.beta * f64::from(g.velocity * g.z) + self.gamma) * self.z_power(z, g.z)
    }
}

impl RestoringForce for BoucWen {
    type Regime = SignRegime;
    type Memory = ();

    fn initial(&self) -> (SignRegime, f64) {
        (SignRegime { velocity: 1, z: 1 }, 0.0)
    }

    fn initial_memory(&self) {}

    #[inline]
    fn rates(&self, x: f64, v: f64, z: f64, g: SignRegime) -> ForceRates {
        let loss = self.loss(z, g);
        let kh = (1.0 - self.alpha) * self.stiffness;
        ForceRates {
            force: self.alpha * self.stiffness * x + kh * z + self.damping * v,
            internal_rate: v * (1.0 - loss),
            viscous_power: self.damping * v * v,
            // (1 - alpha) k z (v - z'): >= 0 for beta >= |gamma|
            hysteretic_power: kh * z * v * loss,
        }
    }

    #[inline]
    fn guard(&self, _x: f64, v: f64, z: f64, g: SignRegime) -> f64 {
        (-f64::from(g.velocity) * v).max(-f64::from(g.z) * z)
    }

    #[inline]
    fn guard_rate(
        &self,
        _x: f64,
        v: f64,
        z: f64,
        a: f64,
        z_rate: f64,
        g: SignRegime,
    ) -> Option<f64> {
        let (sv, sz) = (-f64::from(g.velocity), -f64::from(g.z));
        Some(rate_of_max((sv * v, sv * a), (sz * z, sz * z_rate)))
    }

    fn switch(
        &self,
        _x: f64,
        v: f64,
        z: &mut f64,
        g: SignRegime,
        _force: f64,
        _mass: f64,
        _memory: &mut (),
    ) -> (SignRegime, Option<EventKind>) {
        let reversal = -f64::from(g.velocity) * v >= 0.0;
        let z_crossing = -f64::from(g.z) * *z >= 0.0;
        let next = SignRegime {
            velocity: if reversal { -g.velocity } else { g.velocity },
            z: if z_crossing { -g.z } else { g.z },
        };
        // a velocity reversal is an unloading; z changing sign is a regime change only
        (next, reversal.then_some(EventKind::Unload))
    }

    fn stored_energy(&self, x: f64, z: f64, _memory: &()) -> f64 {
        0.5 * self.stiffness * (self.alpha * x * x + (1.0 - self.alpha) * z * z)
    }

    fn regime_code(&self, g: SignRegime) -> i8 {
        g.velocity
    }
}
