//! Masri-Caughey restoring-force identification (docs/theory/identification.md): a least-squares fit of
//! `r(x, v)` on products of polynomials of the normalized states
//! `u = (x - x_mid) / x_half`, `w = (v - v_mid) / v_half`,
//!
//! `rhat = sum_{i <= I, j <= J} C_ij B_i(u) B_j(w)`,
//!
//! with `B` Chebyshev polynomials of the first kind (default) or plain powers.
//! Coefficients follow numpy's `chebvander2d` layout: row-major `(I + 1) x (J + 1)`,
//! entry `[i * (J + 1) + j]` multiplies `B_i(u) B_j(w)`, so `C` can be checked with
//! `numpy.polynomial.chebyshev.chebval2d(u, w, C)`.
//!
//! Two solvers ([`Solver`]). The default (`Auto`) forms the Gram matrix from the
//! basis's product rule (`T_i T_k = (T_{i+k} + T_{|i-k|}) / 2`, `u^i u^k = u^{i+k}`), so
//! one pass over the data accumulates `(2I + 1)(2J + 1)` moments instead of the
//! `(I + 1)^2 (J + 1)^2` products of a design matrix, and solves the equilibrated normal
//! equations by Cholesky. It is used only when the design's condition number (from the
//! Gram eigenvalues) is at most [`NORMAL_EQUATIONS_MAX_CONDITION`], where squaring the
//! condition costs at most ~1e-10 relative; any other design goes to faer's
//! column-pivoted Householder QR on unit-norm columns (`Solver::Qr` always does), whose
//! rank is read from `|R_kk| / |R_00|`.

mod basis;
mod normal_equations;
mod qr;
mod ranges;
mod surface;

pub use basis::{Basis, evaluate};
use normal_equations::*;
use qr::*;
pub use ranges::Ranges;
use ranges::*;
pub use surface::{DENORMALIZATION_LIMIT, Form, Surface};

use crate::error::{BlhError, Result, all_finite, check};
use crate::names::Named;

/// Highest polynomial order accepted per state (the power forms lose accuracy fast
/// above it: converting T_n to powers multiplies coefficients by up to 2^(n-1)).
pub const MAX_ORDER: usize = 10;

/// Largest |r| the fit accepts: its square (the residual variance, the covariance) must
/// stay finite.
pub const MAX_FORCE_SCALE: f64 = 1e150;

/// Largest condition number of the design for which [`Solver::Auto`] keeps the normal
/// equations (their error grows with its square: 1e6 x machine epsilon here).
pub const NORMAL_EQUATIONS_MAX_CONDITION: f64 = 1e3;

/// How the least-squares problem is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Solver {
    /// moment-based normal equations when well conditioned, else pivoted QR (default)
    #[default]
    Auto,
    /// always column-pivoted Householder QR on the design matrix
    Qr,
}

/// How a fit finds the condition number of its design.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ConditionNumber {
    /// sigma_max / sigma_min from the singular values, which the fit reports (default)
    #[default]
    Exact,
    /// on the normal-equations path, sqrt(||G||_1 est||G^-1||_1) of the Gram matrix G =
    /// A^T A from its Cholesky factor in O(p^2) (LAPACK's `dpocon`), with no singular values
    /// reported: between the exact value and sqrt(p) times it when the 1-norm estimator is
    /// exact, as it almost always is (when it falls short, rarely by more than a factor 3,
    /// the estimate can be up to sqrt(3) below). Designs solved by QR get the exact value.
    Estimate,
}

/// The algorithm that produced a fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FitMethod {
    /// moment-based normal equations (well-conditioned designs under [`Solver::Auto`])
    NormalEquations,
    /// column-pivoted Householder QR
    PivotedQr,
    /// truncated SVD (rank-deficient design under [`RankPolicy::MinNorm`])
    MinNormSvd,
}

/// What to do when the design matrix is rank deficient.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RankPolicy {
    /// return [`BlhError::RankDeficient`] naming the rank (default)
    Error,
    /// return the minimum-norm least-squares solution (truncated SVD) and report the rank
    MinNorm,
}

impl Named for RankPolicy {
    const ARGUMENT: &'static str = "rank_deficient";
    const NAMES: &'static [(&'static str, Self)] =
        &[("error", Self::Error), ("min_norm", Self::MinNorm)];
}

/// Options of [`fit_surface`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// order I in x (0..=MAX_ORDER)
    pub order_x: usize,
    /// order J in v (0..=MAX_ORDER)
    pub order_v: usize,
    /// Chebyshev polynomials (the paper) or plain powers
    pub basis: Basis,
    /// normalization ranges; None: the record's own
    pub ranges: Option<Ranges>,
    /// what a rank-deficient design gives: an error or the minimum-norm solution
    pub rank_policy: RankPolicy,
    /// relative threshold on |R_kk| / |R_00| (and on singular values for the min-norm
    /// solution); None: n_points x machine epsilon, numpy's polyfit default
    pub rcond: Option<f64>,
    /// normal equations (with a QR fallback) or QR
    pub solver: Solver,
    /// compute [`SurfaceFit::covariance`] (a p x p inverse; ensembles that keep only the
    /// coefficients turn it off, and the coefficients do not depend on it)
    pub covariance: bool,
    /// ridge (Tikhonov) weight added to the unit diagonal of the equilibrated normal
    /// equations, >= 0 (0: the plain least-squares fit); a ridge fit is always solved by
    /// the normal equations, and its covariance is the sandwich
    /// sigma^2 (G + ridge I)^-1 G (G + ridge I)^-1
    pub ridge: f64,
    /// the condition number exactly (with the singular values) or estimated; ensembles
    /// that keep only the condition estimate it
    pub condition_number: ConditionNumber,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            order_x: 3,
            order_v: 3,
            basis: Basis::Chebyshev,
            ranges: None,
            rank_policy: RankPolicy::Error,
            rcond: None,
            solver: Solver::Auto,
            covariance: true,
            ridge: 0.0,
            condition_number: ConditionNumber::Exact,
        }
    }
}

impl FitOptions {
    /// Number of coefficients, (I + 1)(J + 1).
    pub fn n_coef(&self) -> usize {
        (self.order_x + 1) * (self.order_v + 1)
    }

    /// Checks orders, ranges, rcond and ridge.
    ///
    /// # Errors
    /// [`BlhError::InvalidParameter`] naming the first bad option.
    pub fn validate(&self) -> Result<()> {
        for (name, o) in [("order_x", self.order_x), ("order_v", self.order_v)] {
            if o > MAX_ORDER {
                return Err(BlhError::InvalidParameter {
                    name,
                    value: o as f64,
                    allowed: "an integer in [0, 10]",
                });
            }
        }
        check("ridge", self.ridge, |r| r >= 0.0, "finite and >= 0")?;
        if self.ridge > 0.0 && self.solver == Solver::Qr {
            return Err(BlhError::InvalidInput {
                name: "ridge",
                reason: "a ridge fit is solved by the normal equations; use Solver::Auto".into(),
            });
        }
        if let Some(rc) = self.rcond {
            check(
                "rcond",
                rc,
                |r| (0.0..1.0).contains(&r),
                "finite and in [0, 1)",
            )?;
        }
        Ok(())
    }
}

/// A fitted restoring-force surface and its diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceFit {
    /// the fitted surface
    pub surface: Surface,
    /// numerical rank of the design matrix
    pub rank: usize,
    /// 2-norm condition number of the design matrix (of its retained part for a
    /// min-norm solution)
    pub condition: f64,
    /// singular values of the design matrix, descending; empty when the condition was
    /// estimated ([`ConditionNumber::Estimate`])
    pub singular_values: Vec<f64>,
    /// coefficient covariance sigma^2 (A^T A)^-1 (pseudo-inverse for min-norm),
    /// row-major n_coef x n_coef, with sigma^2 the residual variance below; empty
    /// when [`FitOptions::covariance`] is false
    pub covariance: Vec<f64>,
    /// residual variance sum((r - rhat)^2) / (n - n_coef)
    pub residual_variance: f64,
    /// mean((r - rhat)^2) / var(r)
    pub nmse: f64,
    /// sqrt(nmse), the paper's "normalized error"
    pub eps: f64,
    /// points of the record
    pub n_points: usize,
    /// true when the min-norm solution of a rank-deficient design was returned
    pub min_norm: bool,
    /// how it was solved
    pub method: FitMethod,
}

/// Fits `r(x, v)` (all of length n) with [`FitOptions`].
///
/// # Errors
/// Arrays of different lengths or not finite, invalid options, a state that does not
/// move (zero range), too few points, or a rank-deficient design under
/// [`RankPolicy::Error`].
///
/// # Examples
/// The Masri-Caughey surface of the reference record (the paper's Table 2):
/// ```
/// use blh::*;
/// let load = SweptSine::paper(SweepPhase::Paper);
/// let rec = simulate(&BlhParams::default(), &load, 5.0, 0.01, &IntegratorOptions::default())?;
/// let fit = fit_surface(&rec.x, &rec.v, &rec.r, &FitOptions::default())?;
/// assert!((fit.eps - 0.0882).abs() < 1e-4);
/// // row-major (I + 1) x (J + 1): C10 is element 4 of a 3 x 3 fit
/// assert!((fit.surface.chebyshev()[4] - 0.7792).abs() < 1e-4);
/// # Ok::<(), BlhError>(())
/// ```
pub fn fit_surface(x: &[f64], v: &[f64], r: &[f64], options: &FitOptions) -> Result<SurfaceFit> {
    options.validate()?;
    let n = x.len();
    for (name, a) in [("v", v), ("r", r)] {
        if a.len() != n {
            return Err(BlhError::InvalidInput {
                name,
                reason: format!("length {} differs from the length {} of x", a.len(), n),
            });
        }
    }
    for (name, a) in [("x", x), ("v", v), ("r", r)] {
        if !all_finite(a) {
            let i = a.iter().position(|c| !c.is_finite()).unwrap_or(0);
            return Err(BlhError::InvalidInput {
                name,
                reason: format!("must be finite, but {name}[{i}] = {}", a[i]),
            });
        }
    }
    let p = options.n_coef();
    if n <= p {
        return Err(BlhError::TooFewPoints {
            n_points: n,
            n_coef: p,
        });
    }
    let ranges = match options.ranges {
        Some(r) => r,
        None => Ranges::from_data(x, v)?,
    };
    // r is fitted in units of max|r| so that sums of squares neither overflow nor underflow
    let (r_lo, r_hi) = min_max(r);
    let r_scale = r_hi.max(-r_lo);
    // the residual variance and the covariance are in r's units squared
    if r_scale > MAX_FORCE_SCALE {
        return Err(BlhError::InvalidInput {
            name: "r",
            reason: format!(
                "values up to {r_scale:e} would overflow the residual variance (r squared); rescale r below {MAX_FORCE_SCALE:e}"
            ),
        });
    }
    if !(r_scale >= f64::MIN_POSITIVE) {
        return Err(BlhError::ZeroRange {
            name: "r",
            value: r[0],
        });
    }
    let r_owned: Vec<f64> = r.iter().map(|ri| ri / r_scale).collect();
    let r = r_owned.as_slice();
    let r_mean = crate::linalg::interleaved_sum(r, |ri| ri) / n as f64;
    let r_var = crate::linalg::interleaved_sum(r, |ri| (ri - r_mean) * (ri - r_mean)) / n as f64;
    if !(r_var > 0.0) {
        return Err(BlhError::ZeroRange {
            name: "r",
            value: r[0] * r_scale,
        });
    }

    let rcond = options.rcond.unwrap_or(n as f64 * f64::EPSILON);
    let solved = match options.solver {
        Solver::Auto => solve_normal_equations(x, v, r, &ranges, options, rcond)?,
        Solver::Qr => None,
    };
    let solved = match solved {
        Some(s) => s,
        None => solve_design_qr(x, v, r, &ranges, options, rcond)?,
    };
    let Solved {
        solution: y,
        rank,
        inverse_gram,
        scale,
        ssr,
        singular_values,
        condition,
        method,
    } = solved;
    let min_norm = method == FitMethod::MinNormSvd;

    let coefficients: Vec<f64> = y
        .iter()
        .zip(&scale)
        .map(|(yi, s)| yi / s * r_scale)
        .collect();
    let residual_variance_unit = ssr / (n - p) as f64;
    let nmse = (ssr / n as f64) / r_var;
    let mut covariance = Vec::new();
    if options.covariance {
        let inverse_gram = inverse_gram.ok_or_else(|| {
            BlhError::Internal("the solver returned no inverse Gram matrix".into())
        })?;
        covariance = vec![0.0; p * p];
        for i in 0..p {
            for j in 0..p {
                // (r_scale^2 sigma_unit^2) (A^T A)^-1, ordered to avoid overflow
                covariance[i * p + j] = (residual_variance_unit * inverse_gram[i * p + j]
                    / (scale[i] * scale[j]))
                    * r_scale
                    * r_scale;
            }
        }
    }
    let residual_variance = residual_variance_unit * r_scale * r_scale;
    if !(nmse.is_finite() && coefficients.iter().all(|c| c.is_finite())) {
        return Err(BlhError::InvalidInput {
            name: "r",
            reason: "the fit is not representable in double precision (values too extreme for this record)".into(),
        });
    }
    Ok(SurfaceFit {
        surface: Surface {
            basis: options.basis,
            order_x: options.order_x,
            order_v: options.order_v,
            coefficients,
            ranges,
        },
        rank,
        condition,
        singular_values,
        covariance,
        residual_variance,
        nmse,
        eps: nmse.sqrt(),
        n_points: n,
        min_norm,
        method,
    })
}

/// The normalized states of sample `row`, or an error naming the state that overflowed.
#[inline]
pub(super) fn normalized(ranges: &Ranges, x: f64, v: f64, row: usize) -> Result<(f64, f64)> {
    let (u, w) = ranges.normalize(x, v);
    if !(u.is_finite() && w.is_finite()) {
        return Err(BlhError::InvalidInput {
            name: if u.is_finite() { "v" } else { "x" },
            reason: format!(
                "the range is too small (or the values too large) to normalize in double precision at sample {row}"
            ),
        });
    }
    Ok((u, w))
}

/// Fits many records in parallel on `n_threads` threads (0: all cores); each fit runs
/// sequentially, results come back in input order with one status per record.
pub fn fit_batch(
    records: &[(&[f64], &[f64], &[f64])],
    options: &FitOptions,
    n_threads: usize,
) -> Result<Vec<Result<SurfaceFit>>> {
    use rayon::prelude::*;
    options.validate()?;
    crate::parallel::with_threads(n_threads, || {
        records
            .par_iter()
            .map(|(x, v, r)| fit_surface(x, v, r, options))
            .collect()
    })
}

pub(super) fn count_distinct(x: &[f64], v: &[f64]) -> usize {
    let mut pts: Vec<(u64, u64)> = x
        .iter()
        .zip(v)
        .map(|(a, b)| (a.to_bits(), b.to_bits()))
        .collect();
    pts.sort_unstable();
    pts.dedup();
    pts.len()
}
