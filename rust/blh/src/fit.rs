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

use crate::error::{BlhError, Result, all_finite, check};
use crate::names::Named;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::matmul;
use faer::linalg::qr::col_pivoting;
use faer::{Accum, Mat, MatMut, MatRef, Par};

/// Highest polynomial order accepted per state (the power forms lose accuracy fast
/// above it: converting T_n to powers multiplies coefficients by up to 2^(n-1)).
pub const MAX_ORDER: usize = 10;

/// Largest rounding amplification the denormalized power series may carry.
pub const DENORMALIZATION_LIMIT: f64 = 1e10;

/// One-dimensional polynomial family of the fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Basis {
    /// Chebyshev polynomials of the first kind T_n (the paper's choice)
    Chebyshev,
    /// plain powers u^n
    Power,
}

impl Named for Basis {
    const ARGUMENT: &'static str = "basis";
    const NAMES: &'static [(&'static str, Self)] =
        &[("chebyshev", Self::Chebyshev), ("power", Self::Power)];
}

impl Basis {
    /// Values `B_0(u) .. B_order(u)` into `out`.
    #[inline]
    pub fn values(self, u: f64, out: &mut [f64]) {
        if out.is_empty() {
            return;
        }
        out[0] = 1.0;
        if out.len() > 1 {
            out[1] = u;
        }
        for n in 2..out.len() {
            out[n] = match self {
                Self::Chebyshev => 2.0 * u * out[n - 1] - out[n - 2],
                Self::Power => u * out[n - 1],
            };
        }
    }
}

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

impl Basis {
    /// Column-major `n x m` values `B_k(u_row)`, k < m, in place: on entry the first
    /// `n` entries hold u.
    #[inline(always)]
    fn columns(self, out: &mut [f64], n: usize, m: usize) {
        if m == 0 {
            return;
        }
        // one pass over the rows, four at a time with the recurrence in registers (a pass
        // per column would read two earlier columns back for every one it writes)
        let (u_col, rest) = out.split_at_mut(n);
        let step = |u: f64, prev: f64, prev2: f64| match self {
            Self::Chebyshev => 2.0 * u * prev - prev2,
            Self::Power => u * prev,
        };
        let next = |u: &[f64; 4], prev: &[f64; 4], prev2: &[f64; 4]| -> [f64; 4] {
            std::array::from_fn(|l| step(u[l], prev[l], prev2[l]))
        };
        let full = n - n % 4;
        for rows in (0..full).step_by(4) {
            let u: [f64; 4] = u_col[rows..rows + 4].try_into().expect("4 rows");
            let (mut prev2, mut prev) = ([1.0; 4], u);
            for k in 1..m {
                // a fixed-size store (a copy of run-time length would be a memmove call)
                let col: &mut [f64; 4] = (&mut rest[(k - 1) * n + rows..(k - 1) * n + rows + 4])
                    .try_into()
                    .expect("4 rows");
                *col = prev;
                (prev2, prev) = (prev, next(&u, &prev, &prev2));
            }
        }
        for row in full..n {
            let u = u_col[row];
            let (mut prev2, mut prev) = (1.0, u);
            for k in 1..m {
                rest[(k - 1) * n + row] = prev;
                (prev2, prev) = (prev, step(u, prev, prev2));
            }
        }
        u_col.fill(1.0);
    }

    /// Linearization of `B_i B_k` as up to two terms `(index, weight)`.
    #[inline]
    fn product(self, i: usize, k: usize) -> [(usize, f64); 2] {
        match self {
            Self::Chebyshev => [(i + k, 0.5), (i.abs_diff(k), 0.5)],
            Self::Power => [(i + k, 1.0), (0, 0.0)],
        }
    }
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

/// The affine maps x -> u, v -> w onto [-1, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranges {
    pub x_mid: f64,
    pub x_half: f64,
    pub v_mid: f64,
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
        let r = Self {
            x_mid: 0.5 * (x_max + x_min),
            x_half: 0.5 * (x_max - x_min),
            v_mid: 0.5 * (v_max + v_min),
            v_half: 0.5 * (v_max - v_min),
        };
        if !(r.x_half > 0.0) {
            return Err(BlhError::ZeroRange {
                name: "x",
                value: x_min,
            });
        }
        if !(r.v_half > 0.0) {
            return Err(BlhError::ZeroRange {
                name: "v",
                value: v_min,
            });
        }
        Ok(r)
    }

    #[inline]
    pub fn normalize(&self, x: f64, v: f64) -> (f64, f64) {
        (
            (x - self.x_mid) / self.x_half,
            (v - self.v_mid) / self.v_half,
        )
    }
}

/// (min, max) of the values, NaN ignored; four lanes so the loop vectorizes (min and max
/// are exact, so the result does not depend on the order).
fn min_max(a: &[f64]) -> (f64, f64) {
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

/// Options of [`fit_surface`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// order I in x (0..=MAX_ORDER)
    pub order_x: usize,
    /// order J in v (0..=MAX_ORDER)
    pub order_v: usize,
    pub basis: Basis,
    /// normalization ranges; None: the record's own
    pub ranges: Option<Ranges>,
    pub rank_policy: RankPolicy,
    /// relative threshold on |R_kk| / |R_00| (and on singular values for the min-norm
    /// solution); None: n_points x machine epsilon, numpy's polyfit default
    pub rcond: Option<f64>,
    pub solver: Solver,
    /// compute [`SurfaceFit::covariance`] (a p x p inverse; ensembles that keep only the
    /// coefficients turn it off, and the coefficients do not depend on it)
    pub covariance: bool,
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
        }
    }
}

impl FitOptions {
    pub fn n_coef(&self) -> usize {
        (self.order_x + 1) * (self.order_v + 1)
    }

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
    pub basis: Basis,
    pub order_x: usize,
    pub order_v: usize,
    /// coefficients in `basis`, row-major (order_x + 1) x (order_v + 1)
    pub coefficients: Vec<f64>,
    pub ranges: Ranges,
}

/// A fitted restoring-force surface and its diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceFit {
    pub surface: Surface,
    /// numerical rank of the design matrix
    pub rank: usize,
    /// 2-norm condition number of the design matrix (of its retained part for a
    /// min-norm solution)
    pub condition: f64,
    /// singular values of the design matrix, descending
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
    pub n_points: usize,
    /// true when the min-norm solution of a rank-deficient design was returned
    pub min_norm: bool,
    pub method: FitMethod,
}

/// Fits `r(x, v)` (all of length n) with [`FitOptions`].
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
    if !(r_scale > 0.0) {
        return Err(BlhError::ZeroRange {
            name: "r",
            value: r[0],
        });
    }
    let r_owned: Vec<f64> = r.iter().map(|ri| ri / r_scale).collect();
    let r = r_owned.as_slice();
    let r_mean = r.iter().sum::<f64>() / n as f64;
    let r_var = r.iter().map(|ri| (ri - r_mean).powi(2)).sum::<f64>() / n as f64;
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
    let condition = singular_values[0] / singular_values[rank - 1];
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
fn normalized(ranges: &Ranges, x: f64, v: f64, row: usize) -> Result<(f64, f64)> {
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

/// A least-squares solution on the equilibrated design `A_s = A D^-1` (unit-norm columns,
/// `scale` = D) for r in units of max|r|.
struct Solved {
    solution: Vec<f64>,
    rank: usize,
    /// (A_s^T A_s)^-1 (or its pseudo-inverse), row-major p x p, if asked for
    inverse_gram: Option<Vec<f64>>,
    scale: Vec<f64>,
    /// sum of squared residuals
    ssr: f64,
    /// singular values of the unscaled design A, descending
    singular_values: Vec<f64>,
    method: FitMethod,
}

/// The moment-based normal equations (see the module notes), or None when the design is
/// not well enough conditioned for them (the caller then uses QR).
fn solve_normal_equations(
    x: &[f64],
    v: &[f64],
    r: &[f64],
    ranges: &Ranges,
    options: &FitOptions,
    rcond: f64,
) -> Result<Option<Solved>> {
    let (ix, iv) = (options.order_x + 1, options.order_v + 1);
    let (mx, mv) = (2 * ix - 1, 2 * iv - 1);
    let n = x.len();
    with_scratch(n * (mx + mv + iv + 1 + ix), |scratch| {
        #[cfg(target_arch = "x86_64")]
        {
            // the basis columns and the small loops vectorize twice as wide; no FMA, so
            // both builds round alike
            #[target_feature(enable = "avx2")]
            fn normal_equations_avx2(
                scratch: &mut [f64],
                x: &[f64],
                v: &[f64],
                r: &[f64],
                ranges: &Ranges,
                options: &FitOptions,
                rcond: f64,
            ) -> Result<Option<Solved>> {
                normal_equations_in(scratch, x, v, r, ranges, options, rcond)
            }
            if crate::simd::has_avx2() {
                // SAFETY: the processor supports AVX2 (checked just above).
                return unsafe { normal_equations_avx2(scratch, x, v, r, ranges, options, rcond) };
            }
        }
        normal_equations_in(scratch, x, v, r, ranges, options, rcond)
    })
}

/// [`solve_normal_equations`] on a scratch buffer: the columns B_0..B_{2I}(u) and
/// B_0..B_{2J}(w), then B_0..B_J(w) r (column-major), then the fitted values and one
/// n x (I + 1) product.
#[inline(always)]
fn normal_equations_in(
    scratch: &mut [f64],
    x: &[f64],
    v: &[f64],
    r: &[f64],
    ranges: &Ranges,
    options: &FitOptions,
    rcond: f64,
) -> Result<Option<Solved>> {
    let (ix, iv) = (options.order_x + 1, options.order_v + 1);
    let (mx, mv) = (2 * ix - 1, 2 * iv - 1);
    let p = ix * iv;
    let basis = options.basis;
    let n = x.len();
    let (cols_u, rest) = scratch.split_at_mut(n * mx);
    let (cols_w, rhat) = rest.split_at_mut(n * (mv + iv));
    for ((cu, cw), (&xi, &vi)) in cols_u[..n]
        .iter_mut()
        .zip(&mut cols_w[..n])
        .zip(x.iter().zip(v))
    {
        (*cu, *cw) = ranges.normalize(xi, vi);
    }
    if !(all_finite(&cols_u[..n]) && all_finite(&cols_w[..n])) {
        for row in 0..n {
            normalized(ranges, x[row], v[row], row)?;
        }
    }
    basis.columns(cols_u, n, mx);
    basis.columns(&mut cols_w[..n * mv], n, mv);
    {
        let (bw, bwr) = cols_w.split_at_mut(n * mv);
        for j in 0..iv {
            for ((o, b), ri) in bwr[j * n..(j + 1) * n]
                .iter_mut()
                .zip(&bw[j * n..(j + 1) * n])
                .zip(r)
            {
                *o = b * ri;
            }
        }
    }
    let bu = MatRef::from_column_major_slice(cols_u, n, mx);
    let bw = MatRef::from_column_major_slice(cols_w, n, mv + iv);
    // moments M[a][b] = sum B_a(u) B_b(w) and the right-hand side sum B_i(u) B_j(w) r: one product
    let mut prod = Mat::<f64>::zeros(mx, mv + iv);
    matmul(
        prod.as_mut(),
        Accum::Replace,
        bu.transpose(),
        bw,
        1.0,
        Par::Seq,
    );
    // the moments as a plain row-major table (no index checks in the assembly below)
    let width = mv + iv;
    let table: Vec<f64> = (0..mx * width)
        .map(|k| prod[(k / width, k % width)])
        .collect();
    let moments = |a: usize, b: usize| table[a * width + b];
    let rhs: Vec<f64> = (0..p).map(|c| moments(c / iv, mv + c % iv)).collect();
    // Gram matrix of the unscaled design from the product rule
    let mut gram = vec![0.0; p * p];
    for c1 in 0..p {
        let (i, j) = (c1 / iv, c1 % iv);
        for c2 in c1..p {
            let (k, l) = (c2 / iv, c2 % iv);
            let [(a0, wa0), (a1, wa1)] = basis.product(i, k);
            let [(b0, wb0), (b1, wb1)] = basis.product(j, l);
            let g = wa0 * (wb0 * moments(a0, b0) + wb1 * moments(a0, b1))
                + wa1 * (wb0 * moments(a1, b0) + wb1 * moments(a1, b1));
            gram[c1 * p + c2] = g;
            gram[c2 * p + c1] = g;
        }
    }
    let scale: Vec<f64> = (0..p).map(|c| gram[c * p + c].sqrt()).collect();
    if !scale.iter().all(|s| *s > 0.0 && s.is_finite()) {
        return Ok(None);
    }
    let eig = crate::linalg::symmetric_eigenvalues(&mut gram.clone(), p);
    let singular_values: Vec<f64> = eig.iter().map(|l| l.max(0.0).sqrt()).collect();
    let condition = singular_values[0] / singular_values[p - 1];
    // Van der Sluis: cond(A_s) <= sqrt(p) cond(A), so QR would also find full rank
    if !(condition <= NORMAL_EQUATIONS_MAX_CONDITION && (p as f64).sqrt() * condition * rcond < 1.0)
    {
        return Ok(None);
    }
    let inv_scale: Vec<f64> = scale.iter().map(|s| 1.0 / s).collect();
    let gram_scaled: Vec<f64> = (0..p * p)
        .map(|k| gram[k] * inv_scale[k / p] * inv_scale[k % p])
        .collect();
    let Some(factor) = crate::linalg::Cholesky::new(&gram_scaled, p) else {
        return Ok(None);
    };
    let rhs_scaled: Vec<f64> = rhs.iter().zip(&inv_scale).map(|(b, s)| b * s).collect();
    let solution = factor.solve(&rhs_scaled);
    let inverse_gram = options.covariance.then(|| factor.inverse());
    // residuals explicitly (r^T r - 2 y^T b + y^T G y would cancel for a good fit):
    // rhat = sum_i B_i(u) T_i with T = B_w C^T, one small product
    let c_t = Mat::<f64>::from_fn(iv, ix, |j, i| solution[i * iv + j] / scale[i * iv + j]);
    let (rhat, t_cols) = rhat.split_at_mut(n);
    let mut t = MatMut::from_column_major_slice_mut(t_cols, n, ix);
    matmul(
        t.as_mut(),
        Accum::Replace,
        MatRef::from_column_major_slice(&cols_w[..n * iv], n, iv),
        c_t.as_ref(),
        1.0,
        Par::Seq,
    );
    rhat.fill(0.0);
    for i in 0..ix {
        for ((o, a), b) in rhat.iter_mut().zip(&cols_u[i * n..(i + 1) * n]).zip(
            t.as_ref()
                .col(i)
                .try_as_col_major()
                .expect("contiguous")
                .as_slice(),
        ) {
            *o += a * b;
        }
    }
    let ssr = rhat.iter().zip(r).map(|(a, b)| (b - a) * (b - a)).sum();
    Ok(Some(Solved {
        solution,
        rank: p,
        inverse_gram,
        scale,
        ssr,
        singular_values,
        method: FitMethod::NormalEquations,
    }))
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Runs `f` on a per-thread scratch buffer of `len` values (contents unspecified), so
/// the tens of kilobytes a fit needs are not allocated and freed for every record.
fn with_scratch<R>(len: usize, f: impl FnOnce(&mut [f64]) -> R) -> R {
    const KEEP_AT_MOST: usize = 1 << 20;
    if len > KEEP_AT_MOST {
        return f(&mut vec![0.0; len]);
    }
    SCRATCH.with(|cell| match cell.try_borrow_mut() {
        Ok(mut buf) => {
            if buf.len() < len {
                buf.resize(len, 0.0);
            }
            f(&mut buf[..len])
        }
        Err(_) => f(&mut vec![0.0; len]),
    })
}

/// Column-pivoted QR on the equilibrated design matrix (any conditioning; rank policy).
fn solve_design_qr(
    x: &[f64],
    v: &[f64],
    r: &[f64],
    ranges: &Ranges,
    options: &FitOptions,
    rcond: f64,
) -> Result<Solved> {
    let n = x.len();
    let p = options.n_coef();
    let (ix, iv) = (options.order_x + 1, options.order_v + 1);
    // design matrix with unit-norm columns (numpy's polyfit habit)
    let mut a = Mat::<f64>::zeros(n, p);
    let mut bu = vec![0.0; ix];
    let mut bw = vec![0.0; iv];
    for row in 0..n {
        let (u, w) = normalized(ranges, x[row], v[row], row)?;
        options.basis.values(u, &mut bu);
        options.basis.values(w, &mut bw);
        for i in 0..ix {
            for j in 0..iv {
                a[(row, i * iv + j)] = bu[i] * bw[j];
            }
        }
    }
    let mut scale = vec![0.0; p];
    for (c, s) in scale.iter_mut().enumerate() {
        let norm = (0..n).map(|row| a[(row, c)].powi(2)).sum::<f64>().sqrt();
        *s = if norm > 0.0 { norm } else { 1.0 };
        for row in 0..n {
            a[(row, c)] /= *s;
        }
    }

    let solved = solve_pivoted_qr(&a, r, rcond)?;
    let (y, rank, inverse_gram, r_unpivoted, min_norm) = match solved {
        Some(s) if s.rank == p => (s.solution, p, s.inverse_gram, s.r_unpivoted, false),
        other => {
            let rank = other.map_or(0, |s| s.rank);
            if options.rank_policy == RankPolicy::Error {
                let distinct = count_distinct(x, v);
                if distinct <= p {
                    return Err(BlhError::TooFewPoints {
                        n_points: distinct,
                        n_coef: p,
                    });
                }
                return Err(BlhError::RankDeficient { rank, n_coef: p });
            }
            let s = solve_min_norm(&a, r, rcond)?;
            (s.solution, s.rank, s.inverse_gram, Vec::new(), true)
        }
    };
    // residuals from the scaled design (the matrix that was solved)
    let mut ssr = 0.0;
    for row in 0..n {
        let rhat: f64 = (0..p).map(|c| a[(row, c)] * y[c]).sum();
        ssr += (r[row] - rhat).powi(2);
    }
    // singular values of the unscaled design A = A_s D = Q (R P^T D): those of the small
    // p x p matrix R P^T D (full rank); the rare min-norm path uses A itself
    let singular_values = if r_unpivoted.is_empty() {
        unscaled_singular_values(&a, &scale)?
    } else {
        Mat::<f64>::from_fn(p, p, |i, j| r_unpivoted[i * p + j] * scale[j])
            .singular_values()
            .map_err(|e| BlhError::Internal(format!("SVD failed: {e:?}")))?
    };
    let method = if min_norm {
        FitMethod::MinNormSvd
    } else {
        FitMethod::PivotedQr
    };
    Ok(Solved {
        solution: y,
        rank,
        inverse_gram: options.covariance.then_some(inverse_gram),
        scale,
        ssr,
        singular_values,
        method,
    })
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

struct QrSolved {
    solution: Vec<f64>,
    rank: usize,
    /// (A_s^T A_s)^-1 (or its pseudo-inverse), row-major p x p
    inverse_gram: Vec<f64>,
    /// R P^T of the pivoted QR (p x p, row-major), whose singular values are A_s's
    r_unpivoted: Vec<f64>,
}

/// Column-pivoted QR least squares. Returns None only if R_00 is zero (empty design).
fn solve_pivoted_qr(a: &Mat<f64>, r: &[f64], rcond: f64) -> Result<Option<QrSolved>> {
    let (n, p) = (a.nrows(), a.ncols());
    let mut qr = a.clone();
    let block = faer::linalg::qr::no_pivoting::factor::recommended_block_size::<f64>(n, p);
    let mut q_coeff = Mat::<f64>::zeros(block, p.min(n));
    let mut perm = vec![0usize; p];
    let mut perm_inv = vec![0usize; p];
    let mut buf = MemBuffer::new(
        col_pivoting::factor::qr_in_place_scratch::<usize, f64>(
            n,
            p,
            block,
            Par::Seq,
            Default::default(),
        )
        .or(col_pivoting::solve::solve_lstsq_in_place_scratch::<
            usize,
            f64,
        >(n, p, block, 1, Par::Seq)),
    );
    let (_, col_perm) = col_pivoting::factor::qr_in_place(
        qr.as_mut(),
        q_coeff.as_mut(),
        &mut perm,
        &mut perm_inv,
        Par::Seq,
        MemStack::new(&mut buf),
        Default::default(),
    );
    let r00 = qr[(0, 0)].abs();
    if !(r00 > 0.0) {
        return Ok(None);
    }
    let rank = (0..p)
        .take_while(|&k| qr[(k, k)].abs() > rcond * r00)
        .count();
    if rank < p {
        return Ok(Some(QrSolved {
            solution: Vec::new(),
            rank,
            inverse_gram: Vec::new(),
            r_unpivoted: Vec::new(),
        }));
    }
    let mut rhs = Mat::<f64>::from_fn(n, 1, |i, _| r[i]);
    col_pivoting::solve::solve_lstsq_in_place(
        qr.as_ref(),
        q_coeff.as_ref(),
        qr.as_ref(),
        col_perm,
        rhs.as_mut(),
        Par::Seq,
        MemStack::new(&mut buf),
    );
    let solution: Vec<f64> = (0..p).map(|i| rhs[(i, 0)]).collect();
    // G = R^-1 (upper triangular, back substitution on the identity)
    let mut g = vec![0.0; p * p];
    for col in 0..p {
        for row in (0..=col).rev() {
            let mut s = if row == col { 1.0 } else { 0.0 };
            for k in row + 1..=col {
                s -= qr[(row, k)] * g[k * p + col];
            }
            g[row * p + col] = s / qr[(row, row)];
        }
    }
    // A_s P = Q R  =>  (A_s^T A_s)^-1 = P G G^T P^T; perm[k] is the original column at k
    let mut inverse_gram = vec![0.0; p * p];
    for ka in 0..p {
        for kb in 0..p {
            let s: f64 = (ka.max(kb)..p).map(|k| g[ka * p + k] * g[kb * p + k]).sum();
            inverse_gram[perm[ka] * p + perm[kb]] = s;
        }
    }
    let mut r_unpivoted = vec![0.0; p * p];
    for row in 0..p {
        for k in row..p {
            r_unpivoted[row * p + perm[k]] = qr[(row, k)];
        }
    }
    Ok(Some(QrSolved {
        solution,
        rank,
        inverse_gram,
        r_unpivoted,
    }))
}

/// Minimum-norm solution by truncated SVD.
fn solve_min_norm(a: &Mat<f64>, r: &[f64], rcond: f64) -> Result<QrSolved> {
    let p = a.ncols();
    let svd = a
        .thin_svd()
        .map_err(|e| BlhError::Internal(format!("SVD failed: {e:?}")))?;
    let s: Vec<f64> = svd.S().column_vector().iter().copied().collect();
    let (u, vmat) = (svd.U(), svd.V());
    let tol = rcond * s[0];
    let rank = s.iter().filter(|&&si| si > tol).count();
    let mut solution = vec![0.0; p];
    for k in 0..rank {
        let ur: f64 = (0..a.nrows()).map(|i| u[(i, k)] * r[i]).sum();
        for (j, sol) in solution.iter_mut().enumerate() {
            *sol += vmat[(j, k)] * ur / s[k];
        }
    }
    let mut inverse_gram = vec![0.0; p * p];
    for i in 0..p {
        for j in 0..p {
            inverse_gram[i * p + j] = (0..rank)
                .map(|k| vmat[(i, k)] * vmat[(j, k)] / (s[k] * s[k]))
                .sum();
        }
    }
    Ok(QrSolved {
        solution,
        rank,
        inverse_gram,
        r_unpivoted: Vec::new(),
    })
}

fn unscaled_singular_values(a_scaled: &Mat<f64>, scale: &[f64]) -> Result<Vec<f64>> {
    let a = Mat::<f64>::from_fn(a_scaled.nrows(), a_scaled.ncols(), |i, j| {
        a_scaled[(i, j)] * scale[j]
    });
    a.singular_values()
        .map_err(|e| BlhError::Internal(format!("SVD failed: {e:?}")))
}

fn count_distinct(x: &[f64], v: &[f64]) -> usize {
    let mut pts: Vec<(u64, u64)> = x
        .iter()
        .zip(v)
        .map(|(a, b)| (a.to_bits(), b.to_bits()))
        .collect();
    pts.sort_unstable();
    pts.dedup();
    pts.len()
}

/// Coefficients of u^k in the 1-D polynomials B_0..B_order, as a lower-triangular
/// (order + 1)^2 row-major matrix `t[i][k]`.
fn to_power_matrix(basis: Basis, order: usize) -> Vec<f64> {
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
fn transform_2d(c: &[f64], tx: &[f64], tv: &[f64], ix: usize, iv: usize) -> Vec<f64> {
    let mut out = vec![0.0; ix * iv];
    for i in 0..ix {
        for j in 0..iv {
            let cij = c[i * iv + j];
            if cij == 0.0 {
                continue;
            }
            for k in 0..ix {
                let a = cij * tx[i * ix + k];
                if a == 0.0 {
                    continue;
                }
                for l in 0..iv {
                    out[k * iv + l] += a * tv[j * iv + l];
                }
            }
        }
    }
    out
}

fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// Matrix of the substitution u = alpha x + beta: `m[k][q]` is the coefficient of x^q in u^k.
fn affine_power_matrix(alpha: f64, beta: f64, order: usize) -> Vec<f64> {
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
        Ok(transform_2d(
            &self.normalized_power_series(),
            &mx,
            &mv,
            ix,
            iv,
        ))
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

/// `sum_ij c[i][j] B_i(u) B_j(w)` for row-major coefficients.
pub fn evaluate(basis: Basis, c: &[f64], order_x: usize, order_v: usize, u: f64, w: f64) -> f64 {
    let (ix, iv) = (order_x + 1, order_v + 1);
    let mut bu = [0.0; MAX_ORDER + 1];
    let mut bw = [0.0; MAX_ORDER + 1];
    basis.values(u, &mut bu[..ix]);
    basis.values(w, &mut bw[..iv]);
    let mut s = 0.0;
    for i in 0..ix {
        let mut row = 0.0;
        for j in 0..iv {
            row += c[i * iv + j] * bw[j];
        }
        s += row * bu[i];
    }
    s
}
