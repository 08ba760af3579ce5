//! The design-matrix solvers: column-pivoted Householder QR, and the minimum-norm
//! solution of a rank-deficient design.

use super::*;
use crate::error::{BlhError, Result};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::qr::col_pivoting;
use faer::{Mat, Par};

/// Column-pivoted QR on the equilibrated design matrix (any conditioning; rank policy).
pub(super) fn solve_design_qr(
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
        condition: singular_values[0] / singular_values[rank - 1],
        singular_values,
        method,
    })
}

pub(super) struct QrSolved {
    pub(super) solution: Vec<f64>,
    pub(super) rank: usize,
    /// (A_s^T A_s)^-1 (or its pseudo-inverse), row-major p x p
    pub(super) inverse_gram: Vec<f64>,
    /// R P^T of the pivoted QR (p x p, row-major), whose singular values are A_s's
    pub(super) r_unpivoted: Vec<f64>,
}

/// Column-pivoted QR least squares. Returns None only if R_00 is zero (empty design).
pub(super) fn solve_pivoted_qr(a: &Mat<f64>, r: &[f64], rcond: f64) -> Result<Option<QrSolved>> {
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
pub(super) fn solve_min_norm(a: &Mat<f64>, r: &[f64], rcond: f64) -> Result<QrSolved> {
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

pub(super) fn unscaled_singular_values(a_scaled: &Mat<f64>, scale: &[f64]) -> Result<Vec<f64>> {
    let a = Mat::<f64>::from_fn(a_scaled.nrows(), a_scaled.ncols(), |i, j| {
        a_scaled[(i, j)] * scale[j]
    });
    a.singular_values()
        .map_err(|e| BlhError::Internal(format!("SVD failed: {e:?}")))
}
