//! Small dense kernels for the fit's p x p normal equations (p <= 121) and its basis
//! conversions.
//!
//! General-purpose libraries pay a fixed cost per call (workspace queries, dispatch,
//! blocking) that dominates at these sizes; these are the textbook algorithms, written
//! for row-major `p x p` slices, unblocked and allocation-light.

/// Eigenvalues of the symmetric matrix `a` (row-major `p x p`, overwritten), descending.
///
/// Householder reduction to tridiagonal form, then the implicit symmetric QR iteration
/// with Wilkinson shifts (Golub & Van Loan, Algorithms 8.3.1 and 8.3.3). Backward stable:
/// each eigenvalue is exact for a matrix within ~p eps ||a|| of `a`.
pub fn symmetric_eigenvalues(a: &mut [f64], p: usize) -> Vec<f64> {
    assert_eq!(a.len(), p * p, "symmetric_eigenvalues: a is not p x p");
    let (mut d, mut e) = tridiagonalize(a, p);
    tridiagonal_qr(&mut d, &mut e);
    d.sort_by(|x, y| y.total_cmp(x));
    d
}

/// Householder tridiagonalization; returns the diagonal and the subdiagonal (`e[k]`
/// couples k and k + 1; `e[p - 1] = 0`).
fn tridiagonalize(a: &mut [f64], p: usize) -> (Vec<f64>, Vec<f64>) {
    let mut d = vec![0.0; p];
    let mut e = vec![0.0; p];
    let mut v = vec![0.0; p];
    let mut w = vec![0.0; p];
    for k in 0..p.saturating_sub(2) {
        // reflector H = I - beta v v^T that zeroes a[k + 2.., k]
        let m = k + 1;
        let alpha_sq: f64 = (m..p).map(|i| a[i * p + k] * a[i * p + k]).sum();
        let norm = alpha_sq.sqrt();
        if norm == 0.0 {
            e[k] = 0.0;
            continue;
        }
        let x0 = a[m * p + k];
        let alpha = if x0 > 0.0 { -norm } else { norm };
        for i in m..p {
            v[i] = a[i * p + k];
        }
        v[m] -= alpha;
        let vtv = alpha_sq - x0 * x0 + v[m] * v[m];
        if vtv == 0.0 {
            e[k] = x0;
            continue;
        }
        let beta = 2.0 / vtv;
        // w = beta A v - (beta^2 v^T A v / 2) v on the trailing block
        let vt = &v[m..p];
        for i in m..p {
            w[i] = beta * dot(&a[i * p + m..(i + 1) * p], vt);
        }
        let half = 0.5 * beta * dot(vt, &w[m..p]);
        for i in m..p {
            w[i] -= half * v[i];
        }
        let wt = &w[m..p];
        for i in m..p {
            let (vi, wi) = (v[i], w[i]);
            for ((aij, vj), wj) in a[i * p + m..(i + 1) * p].iter_mut().zip(vt).zip(wt) {
                *aij -= vi * wj + wi * vj;
            }
        }
        e[k] = alpha;
    }
    for k in 0..p {
        d[k] = a[k * p + k];
    }
    if p >= 2 {
        e[p - 2] = a[(p - 1) * p + p - 2];
    }
    (d, e)
}

/// Implicit symmetric QR with Wilkinson shifts on the tridiagonal (d, e); the
/// eigenvalues are left in `d`.
fn tridiagonal_qr(d: &mut [f64], e: &mut [f64]) {
    let p = d.len();
    if p < 2 {
        return;
    }
    let mut hi = p - 1;
    let mut sweeps = 0usize;
    while hi > 0 {
        // deflate converged couplings at the bottom
        if e[hi - 1].abs() <= f64::EPSILON * (d[hi - 1].abs() + d[hi].abs()) {
            e[hi - 1] = 0.0;
            hi -= 1;
            continue;
        }
        // the unreduced block [lo, hi]
        let mut lo = hi - 1;
        while lo > 0 && e[lo - 1].abs() > f64::EPSILON * (d[lo - 1].abs() + d[lo].abs()) {
            lo -= 1;
        }
        sweeps += 1;
        if sweeps > 60 * p {
            // never seen; the matrix is tiny, so stop rather than loop
            break;
        }
        // Wilkinson shift from the trailing 2 x 2
        let delta = 0.5 * (d[hi - 1] - d[hi]);
        let b2 = e[hi - 1] * e[hi - 1];
        let sign = if delta >= 0.0 { 1.0 } else { -1.0 };
        let mu = d[hi] - b2 / (delta + sign * (delta * delta + b2).sqrt());
        // one implicit QR sweep over the block, the running diagonal entry carried in a
        // register (the sweep is a dependency chain: its latency is the cost)
        let (d, e) = (&mut d[lo..=hi], &mut e[lo..hi]);
        let m = e.len();
        let mut x = d[0] - mu;
        let mut z = e[0];
        let mut dk = d[0];
        for k in 0..m {
            // Givens rotation zeroing z against x (no hypot: it costs more than the rest of
            // the step, and the fit's Gram entries are far from overflow)
            let r = (x * x + z * z).sqrt();
            let (c, s) = if r == 0.0 {
                (1.0, 0.0)
            } else {
                let inv = 1.0 / r;
                (x * inv, -z * inv)
            };
            if k > 0 {
                e[k - 1] = r;
            }
            let (dk1, ek) = (d[k + 1], e[k]);
            let (cc, ss, cs) = (c * c, s * s, c * s);
            d[k] = cc * dk - 2.0 * cs * ek + ss * dk1;
            let ek_new = cs * (dk - dk1) + (cc - ss) * ek;
            dk = ss * dk + 2.0 * cs * ek + cc * dk1;
            e[k] = ek_new;
            if k + 1 < m {
                x = ek_new;
                z = -s * e[k + 1];
                e[k + 1] *= c;
            }
        }
        d[m] = dk;
    }
}

/// Inverse of the symmetric positive definite `a` (row-major `p x p`) by Cholesky,
/// or None if a pivot is not positive.
pub fn spd_inverse(a: &[f64], p: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; p * p];
    for i in 0..p {
        for j in 0..=i {
            let s = a[i * p + j] - dot(&l[i * p..i * p + j], &l[j * p..j * p + j]);
            if i == j {
                if !(s > 0.0) {
                    return None;
                }
                l[i * p + i] = s.sqrt();
            } else {
                l[i * p + j] = s / l[j * p + j];
            }
        }
    }
    // L^-1, transposed so that the columns used below are contiguous rows
    let linv = lower_triangular_inverse(&l, p);
    let linv_t: Vec<f64> = (0..p * p).map(|k| linv[(k % p) * p + k / p]).collect();
    // a^-1 = L^-T L^-1: entry (i, j) = sum_k>=max(i,j) L^-1[k][i] L^-1[k][j]
    let mut inv = vec![0.0; p * p];
    for i in 0..p {
        for j in i..p {
            let s = dot(&linv_t[i * p + j..(i + 1) * p], &linv_t[j * p + j..(j + 1) * p]);
            inv[i * p + j] = s;
            inv[j * p + i] = s;
        }
    }
    Some(inv)
}

/// Inverse of the lower-triangular `t` (row-major `m x m`) by forward substitution.
pub fn lower_triangular_inverse(t: &[f64], m: usize) -> Vec<f64> {
    let mut s = vec![0.0; m * m];
    for col in 0..m {
        for row in col..m {
            let mut acc = if row == col { 1.0 } else { 0.0 };
            for k in col..row {
                acc -= t[row * m + k] * s[k * m + col];
            }
            s[row * m + col] = acc / t[row * m + row];
        }
    }
    s
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_symmetric(p: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        let mut next = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut a = vec![0.0; p * p];
        for i in 0..p {
            for j in 0..=i {
                let x = next();
                a[i * p + j] = x;
                a[j * p + i] = x;
            }
        }
        a
    }

    /// Against faer's eigensolver (an independent implementation), including a graded
    /// Gram matrix like the fit's and repeated eigenvalues.
    #[test]
    fn eigenvalues_match_faer() {
        let mut cases: Vec<(usize, Vec<f64>)> = (1..=20).map(|p| (p, random_symmetric(p, p as u64))).collect();
        // Gram matrix of a graded design: eigenvalues over ~8 decades
        let p = 9;
        let mut g = vec![0.0; p * p];
        for row in 0..200 {
            let t = row as f64 / 199.0;
            let phi: Vec<f64> = (0..p).map(|k| t.powi(k as i32) * (1.0 + k as f64)).collect();
            for i in 0..p {
                for j in 0..p {
                    g[i * p + j] += phi[i] * phi[j];
                }
            }
        }
        cases.push((p, g));
        let mut ident = vec![0.0; 16];
        for i in 0..4 {
            ident[i * 5] = 2.0;
        }
        cases.push((4, ident));
        for (p, a) in cases {
            let reference = {
                let m = faer::Mat::<f64>::from_fn(p, p, |i, j| a[i * p + j]);
                let mut ev = m.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
                ev.sort_by(|x, y| y.total_cmp(x));
                ev
            };
            let norm = reference.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let ours = symmetric_eigenvalues(&mut a.clone(), p);
            for (x, y) in ours.iter().zip(&reference) {
                assert!((x - y).abs() <= 50.0 * f64::EPSILON * norm * p as f64, "p = {p}: {x} vs {y}");
            }
        }
    }

    #[test]
    fn spd_inverse_is_an_inverse() {
        for p in 1..=16 {
            let r = random_symmetric(p, 100 + p as u64);
            // a = r r^T + I is positive definite
            let mut a = vec![0.0; p * p];
            for i in 0..p {
                for j in 0..p {
                    a[i * p + j] = (0..p).map(|k| r[i * p + k] * r[j * p + k]).sum::<f64>() + if i == j { 1.0 } else { 0.0 };
                }
            }
            let inv = spd_inverse(&a, p).unwrap();
            for i in 0..p {
                for j in 0..p {
                    let s: f64 = (0..p).map(|k| a[i * p + k] * inv[k * p + j]).sum();
                    assert!((s - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12, "p = {p}");
                }
            }
        }
        assert!(spd_inverse(&[1.0, 2.0, 2.0, 1.0], 2).is_none(), "indefinite");
    }
}
