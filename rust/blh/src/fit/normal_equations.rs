//! The Gram matrix from the basis's product rule and its equilibrated Cholesky solve
//! (the default path for well-conditioned designs).

use super::*;
use crate::error::{Result, all_finite};

/// A least-squares solution on the equilibrated design `A_s = A D^-1` (unit-norm columns,
/// `scale` = D) for r in units of max|r|.
pub(super) struct Solved {
    pub(super) solution: Vec<f64>,
    pub(super) rank: usize,
    /// (A_s^T A_s)^-1 (or its pseudo-inverse), row-major p x p, if asked for
    pub(super) inverse_gram: Option<Vec<f64>>,
    pub(super) scale: Vec<f64>,
    /// sum of squared residuals
    pub(super) ssr: f64,
    /// singular values of the unscaled design A, descending (empty when the condition
    /// was estimated)
    pub(super) singular_values: Vec<f64>,
    /// 2-norm condition number of A (of its retained part), or its estimate
    pub(super) condition: f64,
    pub(super) method: FitMethod,
}

/// The moment-based normal equations (see the module notes), or None when the design is
/// not well enough conditioned for them (the caller then uses QR).
pub(super) fn solve_normal_equations(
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
    with_scratch(n * (mx + mv + iv), |scratch| {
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
/// B_0..B_{2J}(w), then B_0..B_J(w) r (column-major).
#[inline(always)]
pub(super) fn normal_equations_in(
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
    let cols_w = rest;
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
    // moments M[a][b] = sum B_a(u) B_b(w) and the right-hand side sum B_i(u) B_j(w) r
    // (only B_0..B_I(u) meet the r columns): two products in the project's fixed-order
    // kernel (no FMA: the same bits everywhere; each sum's bits do not depend on which
    // others the kernel forms beside it)
    let table = crate::linalg::column_products(cols_u, mx, &cols_w[..n * mv], mv, n);
    let moments = |a: usize, b: usize| table[a * mv + b];
    let rhs = crate::linalg::column_products(&cols_u[..n * ix], ix, &cols_w[n * mv..], iv, n);
    // Gram matrix of the unscaled design from the product rule
    let mut gram = vec![0.0; p * p];
    // c1 = (i, j) and c2 = (k, l) >= c1 in row-major order (no division by iv in the loop)
    for (i, j) in (0..ix).flat_map(|i| (0..iv).map(move |j| (i, j))) {
        let c1 = i * iv + j;
        for (k, l) in (i..ix).flat_map(|k| (if k == i { j } else { 0 }..iv).map(move |l| (k, l))) {
            let c2 = k * iv + l;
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
    let inv_scale: Vec<f64> = scale.iter().map(|s| 1.0 / s).collect();
    let mut gram_scaled = gram.clone();
    for (row, s_row) in gram_scaled.chunks_exact_mut(p).zip(&inv_scale) {
        for (g, s_col) in row.iter_mut().zip(&inv_scale) {
            *g = *g * s_row * s_col;
        }
    }
    let ridge = options.ridge;
    let estimate = options.condition_number == ConditionNumber::Estimate && ridge == 0.0;
    let singular_values: Vec<f64> = if estimate {
        Vec::new()
    } else {
        let eig = crate::linalg::symmetric_eigenvalues(&mut gram.clone(), p);
        eig.iter().map(|l| l.max(0.0).sqrt()).collect()
    };
    let mut regularized = gram_scaled.clone();
    for k in 0..p {
        regularized[k * p + k] += ridge;
    }
    let Some(factor) = crate::linalg::Cholesky::new(&regularized, p) else {
        return Ok(None);
    };
    let condition = if estimate {
        // ||G||_1 of the unscaled Gram G = D G_s D, and ||G^-1||_1 through the factor of G_s
        let norm1 = (0..p)
            .map(|c| (0..p).map(|k| gram[k * p + c].abs()).sum::<f64>())
            .fold(0.0, f64::max);
        (norm1 * factor.inverse_norm1_estimate(Some(&inv_scale))).sqrt()
    } else {
        singular_values[0] / singular_values[p - 1]
    };
    // Van der Sluis: cond(A_s) <= sqrt(p) cond(A), so QR would also find full rank
    if ridge == 0.0
        && !(condition <= NORMAL_EQUATIONS_MAX_CONDITION
            && (p as f64).sqrt() * condition * rcond < 1.0)
    {
        return Ok(None);
    }
    let rhs_scaled: Vec<f64> = rhs.iter().zip(&inv_scale).map(|(b, s)| b * s).collect();
    let solution = factor.solve(&rhs_scaled);
    let inverse_gram = options.covariance.then(|| {
        let inv = factor.inverse();
        if ridge == 0.0 {
            return inv;
        }
        // the sandwich (G + rI)^-1 G (G + rI)^-1 of the regularized estimator
        let mul = |a: &[f64], b: &[f64]| -> Vec<f64> {
            (0..p * p)
                .map(|k| (0..p).map(|j| a[(k / p) * p + j] * b[j * p + k % p]).sum())
                .collect()
        };
        mul(&mul(&inv, &gram_scaled), &inv)
    });
    // residuals explicitly (r^T r - 2 y^T b + y^T G y would cancel for a good fit)
    let coef: Vec<f64> = (0..p).map(|c| solution[c] / scale[c]).collect();
    let ssr = residual_sum_of_squares(cols_u, &cols_w[..n * iv], &coef, (ix, iv), r, n);
    Ok(Some(Solved {
        solution,
        rank: p,
        inverse_gram,
        scale,
        ssr,
        singular_values,
        condition,
        method: FitMethod::NormalEquations,
    }))
}

/// `sum_k (r_k - rhat_k)^2` for the fitted values `rhat_k = sum_i B_i(u_k) T_ik`,
/// `T_ik = sum_j B_j(w_k) c_ij` (row-major `c`, `ix x iv`), each sum in index order from
/// zero: in one pass over the rows, four at a time, with T and rhat in registers.
#[inline(always)] // in the AVX2 build of its caller
fn residual_sum_of_squares(
    cols_u: &[f64],
    cols_w: &[f64],
    coef: &[f64],
    (ix, iv): (usize, usize),
    r: &[f64],
    n: usize,
) -> f64 {
    assert!(cols_u.len() >= n * ix && cols_w.len() >= n * iv && coef.len() >= ix * iv);
    assert!(r.len() >= n && ix <= MAX_ORDER + 1 && (1..=MAX_ORDER + 1).contains(&iv));
    let mut ssr = 0.0;
    let body = n - n % 4;
    #[cfg(target_arch = "x86_64")]
    let vectorized = crate::simd::has_avx2();
    #[cfg(not(target_arch = "x86_64"))]
    let vectorized = false;
    if vectorized {
        #[cfg(target_arch = "x86_64")]
        {
            // B_j(w) of a block in registers: one build per number of v columns (the last
            // arm is iv = 11, by the assert above)
            const _: () = assert!(MAX_ORDER == 10, "one arm per number of v columns");
            let blocks = match iv {
                1 => squared_residuals_avx2::<1>,
                2 => squared_residuals_avx2::<2>,
                3 => squared_residuals_avx2::<3>,
                4 => squared_residuals_avx2::<4>,
                5 => squared_residuals_avx2::<5>,
                6 => squared_residuals_avx2::<6>,
                7 => squared_residuals_avx2::<7>,
                8 => squared_residuals_avx2::<8>,
                9 => squared_residuals_avx2::<9>,
                10 => squared_residuals_avx2::<10>,
                _ => squared_residuals_avx2::<{ MAX_ORDER + 1 }>,
            };
            // SAFETY: the processor has AVX2, and the asserts above bound every read
            ssr = unsafe { blocks(cols_u, cols_w, coef, ix, r, n) };
        }
    } else {
        for row in (0..body).step_by(4) {
            ssr = squared_residuals::<4>(cols_u, cols_w, coef, (ix, iv), r, n, row, ssr);
        }
    }
    for row in body..n {
        ssr = squared_residuals::<1>(cols_u, cols_w, coef, (ix, iv), r, n, row, ssr);
    }
    ssr
}

/// [`residual_sum_of_squares`] of rows `row..row + W`, added in order to `ssr`.
#[inline(always)]
#[allow(clippy::too_many_arguments, reason = "one block of the pass above")]
fn squared_residuals<const W: usize>(
    cols_u: &[f64],
    cols_w: &[f64],
    coef: &[f64],
    (ix, iv): (usize, usize),
    r: &[f64],
    n: usize,
    row: usize,
    mut ssr: f64,
) -> f64 {
    let block = |cols: &[f64], c: usize| -> [f64; W] {
        cols[c * n + row..c * n + row + W]
            .try_into()
            .expect("W rows")
    };
    let mut bw = [[0.0; W]; MAX_ORDER + 1];
    for (j, b) in bw[..iv].iter_mut().enumerate() {
        *b = block(cols_w, j);
    }
    let mut rhat = [0.0; W];
    for (i, c) in coef.chunks_exact(iv).take(ix).enumerate() {
        let mut t = [0.0; W];
        for (b, w) in bw[..iv].iter().zip(c) {
            for l in 0..W {
                t[l] += b[l] * w;
            }
        }
        let u = block(cols_u, i);
        for l in 0..W {
            rhat[l] += u[l] * t[l];
        }
    }
    for (rl, fitted) in r[row..row + W].iter().zip(rhat) {
        let d = rl - fitted;
        ssr += d * d;
    }
    ssr
}

/// The four-row blocks of [`residual_sum_of_squares`] in AVX2 registers, one register
/// lane per row: the operations of [`squared_residuals`] in the same order.
///
/// # Safety
/// The processor has AVX2; `cols_u` holds `ix` and `cols_w` `IV` columns of `n` rows,
/// `r` at least `n` values, and `coef` `ix * IV`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn squared_residuals_avx2<const IV: usize>(
    cols_u: &[f64],
    cols_w: &[f64],
    coef: &[f64],
    ix: usize,
    r: &[f64],
    n: usize,
) -> f64 {
    use std::arch::x86_64::{
        _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_set1_pd, _mm256_setzero_pd,
        _mm256_storeu_pd, _mm256_sub_pd,
    };
    let (u, w, r) = (cols_u.as_ptr(), cols_w.as_ptr(), r.as_ptr());
    let mut ssr = 0.0;
    let mut bw = [_mm256_setzero_pd(); IV];
    for row in (0..n - n % 4).step_by(4) {
        for (j, b) in bw.iter_mut().enumerate() {
            // SAFETY: row + 4 <= n, within column j < IV
            *b = unsafe { _mm256_loadu_pd(w.add(j * n + row)) };
        }
        let mut rhat = _mm256_setzero_pd();
        for (i, c) in coef.chunks_exact(IV).take(ix).enumerate() {
            let mut t = _mm256_setzero_pd();
            for (b, cij) in bw.iter().zip(c) {
                t = _mm256_add_pd(t, _mm256_mul_pd(*b, _mm256_set1_pd(*cij)));
            }
            // SAFETY: as above, column i < ix
            let ui = unsafe { _mm256_loadu_pd(u.add(i * n + row)) };
            rhat = _mm256_add_pd(rhat, _mm256_mul_pd(ui, t));
        }
        // SAFETY: row + 4 <= n <= r.len()
        let d = _mm256_sub_pd(unsafe { _mm256_loadu_pd(r.add(row)) }, rhat);
        let mut squares = [0.0; 4];
        // SAFETY: `squares` holds four values
        unsafe { _mm256_storeu_pd(squares.as_mut_ptr(), _mm256_mul_pd(d, d)) };
        for q in squares {
            ssr += q;
        }
    }
    ssr
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Runs `f` on a per-thread scratch buffer of `len` values (contents unspecified), so
/// the tens of kilobytes a fit needs are not allocated and freed for every record.
pub(super) fn with_scratch<R>(len: usize, f: impl FnOnce(&mut [f64]) -> R) -> R {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The one-pass residual sum against the surface evaluated point by point, for row
    /// counts with and without a remainder of four.
    #[test]
    fn residual_sum_matches_the_surface_point_by_point() {
        for (n, ix, iv) in [(1usize, 1usize, 1usize), (7, 2, 3), (501, 4, 4), (64, 6, 2)] {
            let u: Vec<f64> = (0..n)
                .map(|k| ((k * 37) % 101) as f64 / 50.5 - 1.0)
                .collect();
            let w: Vec<f64> = (0..n)
                .map(|k| ((k * 53) % 97) as f64 / 48.5 - 1.0)
                .collect();
            let r: Vec<f64> = (0..n).map(|k| (k as f64 * 0.37).sin()).collect();
            let coef: Vec<f64> = (0..ix * iv).map(|c| (c as f64 * 1.7).cos()).collect();
            let columns = |t: &[f64], m: usize| -> Vec<f64> {
                let mut out = vec![0.0; n * m];
                out[..n].copy_from_slice(t);
                Basis::Chebyshev.columns(&mut out, n, m);
                out
            };
            let (cu, cw) = (columns(&u, ix), columns(&w, iv));
            let got = residual_sum_of_squares(&cu, &cw, &coef, (ix, iv), &r, n);
            let (order_x, order_v) = (ix - 1, iv - 1);
            let want: f64 = (0..n)
                .map(|k| {
                    let rhat =
                        basis::evaluate(Basis::Chebyshev, &coef, order_x, order_v, u[k], w[k]);
                    (r[k] - rhat).powi(2)
                })
                .sum();
            assert!((got - want).abs() <= 1e-13 * want, "n {n}: {got} vs {want}");
        }
    }

    /// The AVX2 build of the residual pass and the portable one give the same bits for
    /// every number of v columns (one AVX2 build each) and row counts with remainders.
    #[test]
    fn residual_sum_is_the_same_in_both_kernels() {
        for iv in 1..=MAX_ORDER + 1 {
            for (ix, n) in [(1usize, 5usize), (4, 64), (MAX_ORDER + 1, 501)] {
                let cu: Vec<f64> = (0..n * ix).map(|k| (k as f64 * 0.61).sin()).collect();
                let cw: Vec<f64> = (0..n * iv).map(|k| (k as f64 * 0.23).cos()).collect();
                let r: Vec<f64> = (0..n).map(|k| (k as f64 * 0.37).sin() * 3.0).collect();
                let coef: Vec<f64> = (0..ix * iv).map(|c| (c as f64 * 1.7).cos()).collect();
                let run = |baseline: bool| {
                    let _one_at_a_time = crate::simd::tests::TOGGLE.lock();
                    crate::simd::force_baseline(baseline);
                    let ssr = residual_sum_of_squares(&cu, &cw, &coef, (ix, iv), &r, n);
                    crate::simd::force_baseline(false);
                    ssr
                };
                assert_eq!(
                    run(false).to_bits(),
                    run(true).to_bits(),
                    "ix {ix} iv {iv} n {n}"
                );
            }
        }
    }
}
