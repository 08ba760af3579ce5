//! The affine maps of x and v onto [-1, 1].

use crate::error::{BlhError, Result, check};

/// The affine maps x -> u, v -> w onto [-1, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranges {
    /// centre of the x range \[m\]
    pub x_mid: f64,
    /// half-width of the x range \[m\]
    pub x_half: f64,
    /// centre of the v range \[m/s\]
    pub v_mid: f64,
    /// half-width of the v range \[m/s\]
    pub v_half: f64,
}

impl Ranges {
    /// The record's own ranges (docs/theory/identification.md).
    pub fn from_data(x: &[f64], v: &[f64]) -> Result<Self> {
        let (x_lo, x_hi) = min_max(x);
        let (v_lo, v_hi) = min_max(v);
        Self::from_bounds(x_lo, x_hi, v_lo, v_hi)
    }

    /// Ranges from explicit bounds [x_min, x_max] x [v_min, v_max].
    pub fn from_bounds(x_min: f64, x_max: f64, v_min: f64, v_max: f64) -> Result<Self> {
        for (name, value) in [
            ("x_min", x_min),
            ("x_max", x_max),
            ("v_min", v_min),
            ("v_max", v_max),
        ] {
            check(name, value, |_| true, "finite")?;
        }
        for (axis, lo, hi) in [("x", x_min, x_max), ("v", v_min, v_max)] {
            if hi < lo {
                return Err(BlhError::InvalidInput {
                    name: "ranges",
                    reason: format!("{axis}_max = {hi} is below {axis}_min = {lo}"),
                });
            }
        }
        let r = Self {
            x_mid: 0.5 * (x_max + x_min),
            x_half: 0.5 * (x_max - x_min),
            v_mid: 0.5 * (v_max + v_min),
            v_half: 0.5 * (v_max - v_min),
        };
        // a subnormal half-range is zero for the fit: its reciprocal powers overflow
        if !(r.x_half >= f64::MIN_POSITIVE) {
            return Err(BlhError::ZeroRange {
                name: "x",
                value: x_min,
            });
        }
        if !(r.v_half >= f64::MIN_POSITIVE) {
            return Err(BlhError::ZeroRange {
                name: "v",
                value: v_min,
            });
        }
        Ok(r)
    }

    #[inline]
    /// (u, w) in \[-1, 1\] of a state inside the ranges.
    pub fn normalize(&self, x: f64, v: f64) -> (f64, f64) {
        (
            (x - self.x_mid) / self.x_half,
            (v - self.v_mid) / self.v_half,
        )
    }
}

/// (min, max) of the values, NaN ignored; four lanes so the loop vectorizes (min and max
/// are exact, so the result does not depend on the order).
pub(super) fn min_max(a: &[f64]) -> (f64, f64) {
    let mut lo = [f64::INFINITY; 4];
    let mut hi = [f64::NEG_INFINITY; 4];
    let chunks = a.chunks_exact(4);
    let tail = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            lo[k] = if c[k] < lo[k] { c[k] } else { lo[k] };
            hi[k] = if c[k] > hi[k] { c[k] } else { hi[k] };
        }
    }
    for &x in tail {
        lo[0] = if x < lo[0] { x } else { lo[0] };
        hi[0] = if x > hi[0] { x } else { hi[0] };
    }
    (
        lo.iter().fold(f64::INFINITY, |m, &x| m.min(x)),
        hi.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x)),
    )
}
