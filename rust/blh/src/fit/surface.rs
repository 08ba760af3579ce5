//! A fitted surface and its three equivalent forms (fitted basis, normalized and
//! physical power series).

use super::*;
use crate::error::{BlhError, Result};
use crate::names::Named;

/// Largest rounding amplification the denormalized power series may carry.
pub const DENORMALIZATION_LIMIT: f64 = 1e10;

/// Which of the three equivalent forms of the fitted surface to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Form {
    /// C_ij on B_i(u) B_j(w) (the fitted basis; Chebyshev by default)
    Fitted,
    /// a'_kl on u^k w^l
    NormalizedPower,
    /// a_mn on x^m v^n in physical units
    PhysicalPower,
}

impl Named for Form {
    const ARGUMENT: &'static str = "form";
    const NAMES: &'static [(&'static str, Self)] = &[
        ("chebyshev", Self::Fitted),
        ("normalized", Self::NormalizedPower),
        ("physical", Self::PhysicalPower),
        ("fitted", Self::Fitted),
    ];
}

/// A restoring-force surface `rhat(x, v)`: coefficients on a tensor basis of the
/// normalized states. It converts between the three equivalent forms and evaluates.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    /// the basis of the coefficients
    pub basis: Basis,
    /// order I in x
    pub order_x: usize,
    /// order J in v
    pub order_v: usize,
    /// coefficients in `basis`, row-major (order_x + 1) x (order_v + 1)
    pub coefficients: Vec<f64>,
    /// the normalization of the states
    pub ranges: Ranges,
}

/// Coefficients of u^k in the 1-D polynomials B_0..B_order, as a lower-triangular
/// (order + 1)^2 row-major matrix `t[i][k]`.
pub(super) fn to_power_matrix(basis: Basis, order: usize) -> Vec<f64> {
    let m = order + 1;
    let mut t = vec![0.0; m * m];
    for i in 0..m {
        match basis {
            Basis::Power => t[i * m + i] = 1.0,
            Basis::Chebyshev => match i {
                0 => t[0] = 1.0,
                1 => t[m + 1] = 1.0,
                _ => {
                    for k in 0..=i {
                        let from_prev = if k > 0 {
                            2.0 * t[(i - 1) * m + k - 1]
                        } else {
                            0.0
                        };
                        t[i * m + k] = from_prev - t[(i - 2) * m + k];
                    }
                }
            },
        }
    }
    t
}

/// `out[k][l] = sum_ij c[i][j] tx[i][k] tv[j][l]` for row-major square-per-axis matrices.
pub(super) fn transform_2d(c: &[f64], tx: &[f64], tv: &[f64], ix: usize, iv: usize) -> Vec<f64> {
    assert!(
        c.len() == ix * iv && tx.len() == ix * ix && tv.len() == iv * iv,
        "transform_2d: coefficient and transform shapes disagree"
    );
    let mut out = vec![0.0; ix * iv];
    // rows as slices: the same operations in the same order, without an index check each
    for (c_row, tx_row) in c.chunks_exact(iv).zip(tx.chunks_exact(ix)) {
        for (&cij, tv_row) in c_row.iter().zip(tv.chunks_exact(iv)) {
            if cij == 0.0 {
                continue;
            }
            for (out_row, &t) in out.chunks_exact_mut(iv).zip(tx_row) {
                let a = cij * t;
                if a == 0.0 {
                    continue;
                }
                for (o, &b) in out_row.iter_mut().zip(tv_row) {
                    *o += a * b;
                }
            }
        }
    }
    out
}

pub(super) fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// Matrix of the substitution u = alpha x + beta: `m[k][q]` is the coefficient of x^q in u^k.
pub(super) fn affine_power_matrix(alpha: f64, beta: f64, order: usize) -> Vec<f64> {
    let m = order + 1;
    let mut out = vec![0.0; m * m];
    for k in 0..m {
        for q in 0..=k {
            out[k * m + q] = binomial(k, q) * alpha.powi(q as i32) * beta.powi((k - q) as i32);
        }
    }
    out
}

impl Surface {
    /// Checks coefficients against the orders and the cap.
    pub fn new(
        basis: Basis,
        order_x: usize,
        order_v: usize,
        coefficients: Vec<f64>,
        ranges: Ranges,
    ) -> Result<Self> {
        FitOptions {
            order_x,
            order_v,
            ..Default::default()
        }
        .validate()?;
        let n = (order_x + 1) * (order_v + 1);
        if coefficients.len() != n {
            return Err(BlhError::InvalidInput {
                name: "coefficients",
                reason: format!(
                    "{} values for orders {order_x} x {order_v} (need {n})",
                    coefficients.len()
                ),
            });
        }
        if let Some(i) = coefficients.iter().position(|c| !c.is_finite()) {
            return Err(BlhError::InvalidInput {
                name: "coefficients",
                reason: format!("coefficient {i} is not finite"),
            });
        }
        Ranges::from_bounds(
            ranges.x_mid - ranges.x_half,
            ranges.x_mid + ranges.x_half,
            ranges.v_mid - ranges.v_half,
            ranges.v_mid + ranges.v_half,
        )?;
        Ok(Self {
            basis,
            order_x,
            order_v,
            coefficients,
            ranges,
        })
    }

    /// Number of coefficients, (I + 1)(J + 1).
    pub fn n_coef(&self) -> usize {
        (self.order_x + 1) * (self.order_v + 1)
    }

    /// Chebyshev coefficients C_ij (converted if the fit used another basis).
    pub fn chebyshev(&self) -> Vec<f64> {
        match self.basis {
            Basis::Chebyshev => self.coefficients.clone(),
            Basis::Power => {
                let (ix, iv) = (self.order_x + 1, self.order_v + 1);
                let sx = crate::linalg::lower_triangular_inverse(
                    &to_power_matrix(Basis::Chebyshev, self.order_x),
                    ix,
                );
                let sv = crate::linalg::lower_triangular_inverse(
                    &to_power_matrix(Basis::Chebyshev, self.order_v),
                    iv,
                );
                transform_2d(&self.coefficients, &sx, &sv, ix, iv)
            }
        }
    }

    /// Normalized power series a'_kl on u^k w^l.
    pub fn normalized_power_series(&self) -> Vec<f64> {
        let (ix, iv) = (self.order_x + 1, self.order_v + 1);
        let tx = to_power_matrix(self.basis, self.order_x);
        let tv = to_power_matrix(self.basis, self.order_v);
        transform_2d(&self.coefficients, &tx, &tv, ix, iv)
    }

    /// Rounding amplification of the physical form, (1 + |x_mid|/x_half)^I (1 + |v_mid|/v_half)^J.
    pub fn denormalization_amplification(&self) -> f64 {
        let r = &self.ranges;
        (1.0 + (r.x_mid / r.x_half).abs()).powi(self.order_x as i32)
            * (1.0 + (r.v_mid / r.v_half).abs()).powi(self.order_v as i32)
    }

    /// Physical power series a_mn on x^m v^n (SI units), refused with
    /// [`BlhError::Denormalization`] when rounding would be amplified beyond
    /// [`DENORMALIZATION_LIMIT`].
    pub fn power_series(&self) -> Result<Vec<f64>> {
        let amplification = self.denormalization_amplification();
        if !(amplification <= DENORMALIZATION_LIMIT) {
            return Err(BlhError::Denormalization {
                order_x: self.order_x,
                order_v: self.order_v,
                amplification,
                limit: DENORMALIZATION_LIMIT,
            });
        }
        let (ix, iv) = (self.order_x + 1, self.order_v + 1);
        let r = &self.ranges;
        let mx = affine_power_matrix(1.0 / r.x_half, -r.x_mid / r.x_half, self.order_x);
        let mv = affine_power_matrix(1.0 / r.v_half, -r.v_mid / r.v_half, self.order_v);
        let out = transform_2d(&self.normalized_power_series(), &mx, &mv, ix, iv);
        // powers of the reciprocal half-ranges of extreme ranges leave the doubles
        if !out.iter().all(|c| c.is_finite()) {
            return Err(BlhError::Denormalization {
                order_x: self.order_x,
                order_v: self.order_v,
                amplification: f64::INFINITY,
                limit: DENORMALIZATION_LIMIT,
            });
        }
        Ok(out)
    }

    /// rhat(x, v) from the fitted coefficients (any point; the fit is trusted on the ranges).
    pub fn predict(&self, x: f64, v: f64) -> f64 {
        let (u, w) = self.ranges.normalize(x, v);
        evaluate(
            self.basis,
            &self.coefficients,
            self.order_x,
            self.order_v,
            u,
            w,
        )
    }
}
