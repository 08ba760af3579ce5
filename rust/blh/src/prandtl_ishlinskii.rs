//! The stop-type Prandtl-Ishlinskii law (a parallel Iwan model):
//!
//! `r = a x + sum_k w_k S_{rho_k}\[x\] + c v`,
//!
//! K stop operators ([`crate::stop`]) of thresholds `0 < rho_1 < ... < rho_K` and weights
//! `w_k >= 0` beside a linear spring `a` and a dashpot `c`. Every stop dissipates, so with
//! `a, w_k, c >= 0` the law is passive. The one-stop law with `a = k2`, `w = k1 - k2`,
//! `c = c1 = c2` is the BLH element. See docs/theory/memory.md.
//!
//! For the integrator the hysteretic force `z = sum_k w_k S_k` is the internal variable.
//! Between events every stop is either moving with x (`S_k' = v`) or saturated, so the law
//! is linear: `z' = w_free v`, where `w_free` is the weight of the moving stops. Events are
//! the saturation of a moving stop (x reaches the next threshold point) and, while some stops
//! are saturated, the velocity reversal that releases them; both are located inside the step.

use crate::error::{BlhError, Result};
use crate::model::{EventKind, ForceRates, RestoringForce, rate_of_max};

/// Parameters of a Prandtl-Ishlinskii law.
#[derive(Debug, Clone, PartialEq)]
pub struct PrandtlIshlinskii {
    /// the linear spring a [N/m]
    pub linear_stiffness: f64,
    /// the stop thresholds rho_k \[m\], strictly increasing
    pub thresholds: Vec<f64>,
    /// the stop weights w_k [N/m]
    pub weights: Vec<f64>,
    /// the viscous damping c [N s/m]
    pub damping: f64,
}

/// The state of the stops between events: each stop's value at the last event (the anchor)
/// and whether it is saturated in the current branch.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StopMemory {
    x_anchor: f64,
    anchor: Vec<f64>,
    saturated: Vec<bool>,
    /// direction in which the saturated stops are held (0: none saturated)
    sign: i8,
}

/// The current branch of a Prandtl-Ishlinskii law: what the integrator needs between events.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopBranch {
    /// direction of the saturated stops (+1 / -1), 0 when none is saturated
    sign: i8,
    /// weight of the moving stops: z' = w_free v
    w_free: f64,
    /// sum of w_k S_k over the saturated stops (their force; it dissipates p_sat v)
    p_sat: f64,
    /// x at which the next moving stop saturates, moving up / down
    x_up: f64,
    x_down: f64,
}

impl PrandtlIshlinskii {
    /// A validated law.
    ///
    /// # Errors
    /// [`BlhError::InvalidParameter`] / [`BlhError::InvalidInput`] naming the argument when
    /// there is no stop, the thresholds are not positive, finite and strictly increasing, the
    /// weights and thresholds differ in number, or a weight, `a` or `c` is negative or not
    /// finite.
    pub fn new(
        linear_stiffness: f64,
        thresholds: Vec<f64>,
        weights: Vec<f64>,
        damping: f64,
    ) -> Result<Self> {
        if thresholds.is_empty() {
            return Err(BlhError::InvalidInput {
                name: "thresholds",
                reason: "at least one stop (K >= 1) is needed".into(),
            });
        }
        if weights.len() != thresholds.len() {
            return Err(BlhError::InvalidInput {
                name: "weights",
                reason: format!(
                    "{} weights for {} thresholds",
                    weights.len(),
                    thresholds.len()
                ),
            });
        }
        if !thresholds.iter().all(|r| *r > 0.0 && r.is_finite())
            || thresholds.windows(2).any(|p| !(p[1] > p[0]))
        {
            return Err(BlhError::InvalidInput {
                name: "thresholds",
                reason: "thresholds must be positive, finite and strictly increasing [m]".into(),
            });
        }
        if let Some(w) = weights.iter().find(|w| !(**w >= 0.0 && w.is_finite())) {
            return Err(BlhError::InvalidParameter {
                name: "weights",
                value: *w,
                allowed: ">= 0 and finite (a stop's stiffness) [N/m]",
            });
        }
        for (name, value) in [("linear_stiffness", linear_stiffness), ("damping", damping)] {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(BlhError::InvalidParameter {
                    name,
                    value,
                    allowed: ">= 0 and finite",
                });
            }
        }
        Ok(Self {
            linear_stiffness,
            thresholds,
            weights,
            damping,
        })
    }

    /// Number of stops K.
    pub fn n_stops(&self) -> usize {
        self.thresholds.len()
    }

    /// The stop values at `x` in the branch that `memory` describes.
    fn stops_at(&self, x: f64, memory: &StopMemory) -> impl Iterator<Item = f64> + '_ {
        let dx = x - memory.x_anchor;
        let sign = f64::from(memory.sign);
        self.thresholds
            .iter()
            .zip(&memory.anchor)
            .zip(&memory.saturated)
            .map(move |((&rho, &s0), &sat)| {
                if sat {
                    sign * rho
                } else {
                    (s0 + dx).clamp(-rho, rho)
                }
            })
            .collect::<Vec<_>>()
            .into_iter()
    }

    /// The branch that starts from `memory`.
    fn branch(&self, memory: &StopMemory) -> StopBranch {
        let (mut w_free, mut p_sat) = (0.0, 0.0);
        let (mut up, mut down) = (f64::INFINITY, f64::INFINITY);
        let sign = f64::from(memory.sign);
        for (((&rho, &w), &s0), &sat) in self
            .thresholds
            .iter()
            .zip(&self.weights)
            .zip(&memory.anchor)
            .zip(&memory.saturated)
        {
            if sat {
                p_sat += w * sign * rho;
            } else {
                w_free += w;
                up = up.min(rho - s0);
                down = down.min(s0 + rho);
            }
        }
        StopBranch {
            sign: memory.sign,
            w_free,
            p_sat,
            x_up: memory.x_anchor + up,
            x_down: memory.x_anchor - down,
        }
    }
}

impl RestoringForce for PrandtlIshlinskii {
    type Regime = StopBranch;
    type Memory = StopMemory;

    fn initial(&self) -> (StopBranch, f64) {
        (self.branch(&self.initial_memory()), 0.0)
    }

    fn initial_memory(&self) -> StopMemory {
        StopMemory {
            x_anchor: 0.0,
            anchor: vec![0.0; self.n_stops()],
            saturated: vec![false; self.n_stops()],
            sign: 0,
        }
    }

    #[inline]
    fn rates(&self, x: f64, v: f64, z: f64, b: StopBranch) -> ForceRates {
        ForceRates {
            force: self.linear_stiffness * x + z + self.damping * v,
            internal_rate: b.w_free * v,
            viscous_power: self.damping * v * v,
            hysteretic_power: b.p_sat * v,
        }
    }

    #[inline]
    fn guard(&self, x: f64, v: f64, _z: f64, b: StopBranch) -> f64 {
        match b.sign {
            0 => (x - b.x_up).max(b.x_down - x),
            1 => (x - b.x_up).max(-v),
            _ => (b.x_down - x).max(v),
        }
    }

    #[inline]
    fn guard_rate(
        &self,
        x: f64,
        v: f64,
        _z: f64,
        a: f64,
        _z_rate: f64,
        b: StopBranch,
    ) -> Option<f64> {
        // the branches of `guard`, each with its rate
        let (up, down) = ((x - b.x_up, v), (b.x_down - x, -v));
        Some(match b.sign {
            0 => rate_of_max(up, down),
            1 => rate_of_max(up, (-v, -a)),
            _ => rate_of_max(down, (v, a)),
        })
    }

    fn switch(
        &self,
        x: f64,
        v: f64,
        z: &mut f64,
        b: StopBranch,
        _force: f64,
        _mass: f64,
        memory: &mut StopMemory,
    ) -> (StopBranch, Option<EventKind>) {
        let mut values: Vec<f64> = self.stops_at(x, memory).collect();
        // which part of the guard fired: a saturation point reached, else (with stops held)
        // the velocity reversal; v may be exactly 0 at a located reversal
        let saturation = match b.sign {
            0 => true,
            1 => x >= b.x_up,
            _ => x <= b.x_down,
        };
        if !saturation && -f64::from(b.sign) * v < 0.0 {
            return (b, None); // the guard did not fire (a tangential touch)
        }
        let kind = if !saturation {
            memory.saturated.iter_mut().for_each(|s| *s = false);
            memory.sign = 0;
            EventKind::Unload
        } else {
            let d: i8 = if b.sign != 0 {
                b.sign
            } else if x - b.x_up >= b.x_down - x {
                1
            } else {
                -1
            };
            // a stop saturates where the branch put its saturation point (the same floating
            // expression as in `branch`, so the guard's crossing always saturates a stop)
            let x_a = memory.x_anchor;
            for (((sat, s), &rho), &s0) in memory
                .saturated
                .iter_mut()
                .zip(&mut values)
                .zip(&self.thresholds)
                .zip(&memory.anchor)
            {
                let reached = if d > 0 {
                    x >= x_a + (rho - s0)
                } else {
                    x <= x_a - (s0 + rho)
                };
                if !*sat && (reached || f64::from(d) * *s >= rho) {
                    *sat = true;
                    *s = f64::from(d) * rho;
                }
            }
            memory.sign = d;
            EventKind::Yield(d)
        };
        memory.x_anchor = x;
        memory.anchor = values;
        *z = self
            .weights
            .iter()
            .zip(&memory.anchor)
            .map(|(w, s)| w * s)
            .sum();
        (self.branch(memory), Some(kind))
    }

    fn stored_energy(&self, x: f64, _z: f64, memory: &StopMemory) -> f64 {
        let stops: f64 = self
            .weights
            .iter()
            .zip(self.stops_at(x, memory))
            .map(|(w, s)| 0.5 * w * s * s)
            .sum();
        0.5 * self.linear_stiffness * x * x + stops
    }

    fn regime_code(&self, b: StopBranch) -> i8 {
        b.sign
    }
}
