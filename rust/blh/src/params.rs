//! Physical parameters of the damped bilinear hysteretic (BLH) oscillator (docs/theory/model.md).

use crate::error::{Result, non_negative, positive};
use std::f64::consts::PI;

/// Nominal stiffness scale of the paper, k0 = (2 pi)^2 N/m (natural period 1 s at m = 1 kg).
pub const K0: f64 = 4.0 * PI * PI;

/// Parameters of one BLH oscillator `m a + r(x, v, z) = f(t)`.
///
/// Units are SI-consistent: m \[kg\], x_y \[m\], k1, k2 [N/m], c1, c2 [N s/m].
/// `Default` is the paper's nominal system (m = 1, x_y = 0.02, k1 = k0, k2 = 0.1 k0,
/// c1 = c2 = 0.01).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlhParams {
    /// mass m > 0
    pub mass: f64,
    /// yield displacement x_y > 0 (first yield from rest at force k1 x_y)
    pub yield_displacement: f64,
    /// stiffness in the elastic range k1 > 0
    pub k1: f64,
    /// stiffness in the yielded range k2 >= 0 (k2 = 0: elastic-perfectly plastic; k2 > k1 accepted)
    pub k2: f64,
    /// viscous damping while elastic c1 >= 0
    pub c1: f64,
    /// viscous damping while yielding c2 >= 0
    pub c2: f64,
}

impl Default for BlhParams {
    fn default() -> Self {
        Self {
            mass: 1.0,
            yield_displacement: 0.02,
            k1: K0,
            k2: 0.1 * K0,
            c1: 0.01,
            c2: 0.01,
        }
    }
}

/// Names of the parameters, in the order of [`BlhParams::to_array`].
pub const PARAMETER_NAMES: [&str; 6] = ["mass", "yield_displacement", "k1", "k2", "c1", "c2"];

/// One of the physical parameters, for choosing what an ensemble randomizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Parameter {
    /// m \[kg\]
    Mass,
    /// x_y \[m\]
    YieldDisplacement,
    /// k1 \[N/m\]
    K1,
    /// k2 \[N/m\]
    K2,
    /// c1 \[N s/m\]
    C1,
    /// c2 \[N s/m\]
    C2,
}

impl Parameter {
    /// Every parameter, in the order of [`BlhParams::to_array`].
    pub const ALL: [Parameter; 6] = [
        Parameter::Mass,
        Parameter::YieldDisplacement,
        Parameter::K1,
        Parameter::K2,
        Parameter::C1,
        Parameter::C2,
    ];

    /// Position in [`Self::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// The names key the parameters' random streams; `x_y` is an alias.
impl crate::names::Named for Parameter {
    const ARGUMENT: &'static str = "parameter";
    const NAMES: &'static [(&'static str, Self)] = &[
        ("mass", Self::Mass),
        ("yield_displacement", Self::YieldDisplacement),
        ("k1", Self::K1),
        ("k2", Self::K2),
        ("c1", Self::C1),
        ("c2", Self::C2),
        ("x_y", Self::YieldDisplacement),
        ("xy", Self::YieldDisplacement),
        ("m", Self::Mass),
    ];
}

impl BlhParams {
    /// Validates every field (docs/theory/model.md): m, x_y, k1 > 0; k2, c1, c2 >= 0; all finite.
    pub fn validate(&self) -> Result<()> {
        positive("mass", self.mass)?;
        positive("yield_displacement", self.yield_displacement)?;
        positive("k1", self.k1)?;
        non_negative("k2", self.k2)?;
        non_negative("c1", self.c1)?;
        non_negative("c2", self.c2)?;
        Ok(())
    }

    /// `[m, x_y, k1, k2, c1, c2]`.
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.mass,
            self.yield_displacement,
            self.k1,
            self.k2,
            self.c1,
            self.c2,
        ]
    }

    /// From (m, x_y, k1, k2, c1, c2).
    pub fn from_array(a: [f64; 6]) -> Self {
        Self {
            mass: a[0],
            yield_displacement: a[1],
            k1: a[2],
            k2: a[3],
            c1: a[4],
            c2: a[5],
        }
    }

    /// The value of one parameter.
    pub fn get(&self, p: Parameter) -> f64 {
        self.to_array()[p.index()]
    }

    /// Sets one parameter (not validated: see [`Self::validate`]).
    pub fn set(&mut self, p: Parameter, value: f64) {
        let mut a = self.to_array();
        a[p.index()] = value;
        *self = Self::from_array(a);
    }

    /// The first yield force k1 x_y \[N\].
    pub fn yield_force(&self) -> f64 {
        self.k1 * self.yield_displacement
    }
}
