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
#[inline(always)] // so that the fit's AVX2 build vectorizes the reduction
pub fn symmetric_eigenvalues(a: &mut [f64], p: usize) -> Vec<f64> {
    assert_eq!(a.len(), p * p, "symmetric_eigenvalues: a is not p x p");
    let (mut d, mut e) = tridiagonalize(a, p);
    // the QL sweep converges at the top: put the smaller end there (LAPACK's choice
    // for graded matrices; the fit's Gram matrices take about a quarter fewer sweeps)
    if p >= 2 && d[p - 1].abs() < d[0].abs() {
        d.reverse();
        e[..p - 1].reverse();
    }
    tridiagonal_qr(&mut d, &mut e);
    d.sort_by(|x, y| y.total_cmp(x));
    d
}

/// Householder tridiagonalization; returns the diagonal and the subdiagonal (`e[k]`
/// couples k and k + 1; `e[p - 1] = 0`).
#[inline(always)]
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

/// Eigenvalues of the symmetric tridiagonal (d, e) into `d`: the root-free implicit QL
/// iteration of Pal, Walker and Kahan on the squared couplings (LAPACK's `dsterf`). With
/// no square root in the sweep, its dependency chain (the cost at this size) is about a
/// third shorter than a Givens sweep's.
fn tridiagonal_qr(d: &mut [f64], e: &mut [f64]) {
    let p = d.len();
    if p < 2 {
        return;
    }
    let eps2 = f64::EPSILON * f64::EPSILON;
    // e2[k] = e[k]^2 couples k and k + 1
    let mut e2: Vec<f64> = e[..p - 1].iter().map(|x| x * x).collect();
    let mut l = 0;
    let mut iterations = 0usize;
    while l < p {
        // the unreduced block [l, m]
        let mut m = l;
        while m + 1 < p && !(e2[m] <= eps2 * (d[m] * d[m + 1]).abs()) {
            m += 1;
        }
        if m + 1 < p {
            e2[m] = 0.0;
        }
        if m == l {
            l += 1;
            continue;
        }
        if m == l + 1 {
            (d[l], d[l + 1]) = eigenvalues_2x2(d[l], e2[l].sqrt(), d[l + 1]);
            e2[l] = 0.0;
            l += 2;
            continue;
        }
        iterations += 1;
        if iterations > 30 * p {
            // never seen; the matrix is tiny, so stop rather than loop
            break;
        }
        // shift from the leading 2 x 2 (Wilkinson), one sweep from the bottom up
        let rte = e2[l].sqrt();
        let sigma = (d[l + 1] - d[l]) / (2.0 * rte);
        // hypot(sigma, 1) without libm's hypot (slow); sigma^2 overflows only past 1e154
        let r = if sigma.abs() < 1e150 {
            (sigma * sigma + 1.0).sqrt()
        } else {
            sigma.abs()
        };
        let sigma = d[l] - rte / (sigma + r.copysign(sigma));
        let (mut c, mut s) = (1.0, 0.0);
        let mut gamma = d[m] - sigma;
        let mut q = gamma * gamma;
        for i in (l..m).rev() {
            let bb = e2[i];
            let r = q + bb;
            if i != m - 1 {
                e2[i + 1] = s * r;
            }
            let old_c = c;
            c = q / r;
            s = bb / r;
            let old_gamma = gamma;
            let alpha = d[i];
            gamma = c * (alpha - sigma) - s * old_gamma;
            d[i + 1] = old_gamma + (alpha - gamma);
            q = if c != 0.0 {
                gamma * gamma / c
            } else {
                old_c * bb
            };
        }
        e2[l] = s * q;
        d[l] = sigma + gamma;
    }
}

/// Eigenvalues of `[[a, b], [b, c]]`, larger first (LAPACK's `dlae2`: the smaller one
/// from the determinant, so it keeps its relative accuracy).
fn eigenvalues_2x2(a: f64, b: f64, c: f64) -> (f64, f64) {
    let (sm, df) = (a + c, a - c);
    // libm's, not the platform's: the same bits on every machine
    let rt = libm::hypot(df, 2.0 * b);
    let (acmx, acmn) = if a.abs() > c.abs() { (a, c) } else { (c, a) };
    if sm > 0.0 {
        let rt1 = 0.5 * (sm + rt);
        (rt1, (acmx / rt1) * acmn - (b / rt1) * b)
    } else if sm < 0.0 {
        let rt1 = 0.5 * (sm - rt);
        ((acmx / rt1) * acmn - (b / rt1) * b, rt1)
    } else {
        (0.5 * rt, -0.5 * rt)
    }
}

/// The Cholesky factor `L` (`a = L L^T`) of a symmetric positive definite matrix.
#[derive(Debug, Clone, Default)]
pub struct Cholesky {
    /// row-major p x p, in the lower triangle (the upper one is not used)
    l: Vec<f64>,
    /// 1 / L_ii (the substitutions multiply: a division is a long dependency)
    inv_diag: Vec<f64>,
    /// the column being eliminated (scratch)
    col: Vec<f64>,
    p: usize,
}

impl Cholesky {
    /// Factors `a` (row-major `p x p`; the lower triangle is read), or None if a pivot
    /// is not positive.
    #[inline(always)] // so that the fit's AVX2 build vectorizes the updates
    pub fn new(a: &[f64], p: usize) -> Option<Self> {
        let mut factor = Self::default();
        factor.refactor(a, p).then_some(factor)
    }

    /// [`Self::new`] in this factor's storage, which a loop of small factorizations
    /// reuses instead of allocating; false if a pivot is not positive (the factor is then
    /// not usable until the next successful call).
    #[inline(always)]
    pub(crate) fn refactor(&mut self, a: &[f64], p: usize) -> bool {
        assert_eq!(a.len(), p * p, "Cholesky: a is not p x p");
        // right-looking: after column k is final, the trailing lower triangle is updated
        // at once (independent entries, where the row-by-row order chains its dot products)
        // (the strict upper triangle is carried along unread)
        self.p = p;
        let (l, inv_diag, col) = (&mut self.l, &mut self.inv_diag, &mut self.col);
        l.clear();
        l.extend_from_slice(a);
        inv_diag.clear();
        inv_diag.resize(p, 0.0);
        col.clear();
        col.resize(p, 0.0);
        for k in 0..p {
            let pivot = l[k * p + k];
            if !(pivot > 0.0) {
                return false;
            }
            let lkk = pivot.sqrt();
            l[k * p + k] = lkk;
            inv_diag[k] = 1.0 / lkk;
            // column k below the diagonal, contiguous for the update
            for i in k + 1..p {
                l[i * p + k] *= inv_diag[k];
                col[i] = l[i * p + k];
            }
            for i in k + 1..p {
                let lik = col[i];
                for (lij, ljk) in l[i * p + k + 1..i * p + i + 1]
                    .iter_mut()
                    .zip(&col[k + 1..=i])
                {
                    *lij -= lik * ljk;
                }
            }
        }
        true
    }

    /// The solution of `a x = b`.
    pub fn solve(&self, b: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; self.p];
        self.solve_into(b, &mut y);
        y
    }

    /// [`Self::solve`] into `y` (length p).
    pub(crate) fn solve_into(&self, b: &[f64], y: &mut [f64]) {
        assert_eq!(b.len(), self.p, "Cholesky::solve: b has the wrong length");
        assert_eq!(y.len(), self.p, "Cholesky::solve: y has the wrong length");
        self.solve_pair([b, b], [y, &mut []]);
    }

    /// `a y_k = b_k` for both k at once, each bit for bit [`Self::solve`]: the two
    /// substitutions are independent chains, so the pipeline overlaps them. An empty
    /// second output skips the second solve.
    #[inline(always)]
    fn solve_pair(&self, b: [&[f64]; 2], y: [&mut [f64]; 2]) {
        let (l, p) = (&self.l, self.p);
        let [y0, y1] = y;
        let two = !y1.is_empty();
        // L y = b, then L^T x = y
        for i in 0..p {
            let row = &l[i * p..i * p + i];
            y0[i] = (b[0][i] - dot(row, &y0[..i])) * self.inv_diag[i];
            if two {
                y1[i] = (b[1][i] - dot(row, &y1[..i])) * self.inv_diag[i];
            }
        }
        for i in (0..p).rev() {
            let s0: f64 = (i + 1..p).map(|k| l[k * p + i] * y0[k]).sum();
            y0[i] = (y0[i] - s0) * self.inv_diag[i];
            if two {
                let s1: f64 = (i + 1..p).map(|k| l[k * p + i] * y1[k]).sum();
                y1[i] = (y1[i] - s1) * self.inv_diag[i];
            }
        }
    }

    /// An estimate of `||a^-1||_1` in O(p^2) per iteration, the Hager-Higham estimator of
    /// LAPACK's `dlacn2` (as `dpocon` uses it) for a symmetric `a`, with `d^-1 a^-1 d^-1`
    /// in place of `a^-1` when `inv_scale` = `d^-1` is given (the unscaled matrix of an
    /// equilibrated factor). A lower bound of the norm, almost always equal to it; at
    /// most five solves and a final check (solved beside the first).
    pub fn inverse_norm1_estimate(&self, inv_scale: Option<&[f64]>) -> f64 {
        let p = self.p;
        // d^-1 x into b (x itself without a scale), and d^-1 y in place after the solve
        let scale_into = |x: &[f64], b: &mut [f64]| match inv_scale {
            None => b.copy_from_slice(x),
            Some(s) => {
                for ((bi, xi), si) in b.iter_mut().zip(x).zip(s) {
                    *bi = xi * si;
                }
            }
        };
        let unscale = |y: &mut [f64]| {
            if let Some(s) = inv_scale {
                for (yi, si) in y.iter_mut().zip(s) {
                    *yi *= si;
                }
            }
        };
        // y = d^-1 a^-1 d^-1 x, through the work vector b
        let apply = |x: &[f64], b: &mut [f64], y: &mut [f64]| {
            scale_into(x, b);
            self.solve_pair([b, b], [y, &mut []]);
            unscale(y);
        };
        let norm1 = |y: &[f64]| y.iter().map(|v| v.abs()).sum::<f64>();
        let sign = |v: f64| if v >= 0.0 { 1.0 } else { -1.0 };
        let mut x = vec![1.0 / p as f64; p];
        // x, Higham's alternating vector (which defeats the iteration's rare traps), and
        // their images, solved together
        let mut work = vec![0.0; 4 * p];
        let (b, rest) = work.split_at_mut(p);
        let (y, rest) = rest.split_at_mut(p);
        let (b_alt, y_alt) = rest.split_at_mut(p);
        if p == 1 {
            apply(&x, b, y);
            return norm1(y);
        }
        scale_into(&x, b);
        for (i, bi) in b_alt.iter_mut().enumerate() {
            let m = 1.0 + i as f64 / (p - 1) as f64;
            let alt = if i % 2 == 0 { m } else { -m };
            *bi = inv_scale.map_or(alt, |s| alt * s[i]);
        }
        self.solve_pair([b, b_alt], [y, y_alt]);
        unscale(y);
        unscale(y_alt);
        let alt_est = 2.0 * norm1(y_alt) / (3.0 * p as f64);
        let mut est = norm1(y);
        let mut xi: Vec<f64> = y.iter().map(|&v| sign(v)).collect();
        let z = y_alt;
        for _ in 0..5 {
            // a subgradient step; the symmetric matrix is its own transpose
            apply(&xi, b, z);
            let j = (0..p)
                .max_by(|&a, &b| z[a].abs().total_cmp(&z[b].abs()))
                .expect("p > 1");
            if z[j].abs() <= dot(z, &x) {
                break; // x is a local maximum of ||B x||_1 on the unit ball
            }
            x.fill(0.0);
            x[j] = 1.0;
            apply(&x, b, y);
            let new_est = norm1(y);
            let same_signs = y.iter().zip(&xi).all(|(&v, &s)| sign(v) == s);
            if same_signs || new_est <= est {
                est = est.max(new_est);
                break;
            }
            est = new_est;
            for (s, &v) in xi.iter_mut().zip(y.iter()) {
                *s = sign(v);
            }
        }
        est.max(alt_est)
    }

    /// `a^-1` (row-major p x p) as `L^-T L^-1`.
    pub fn inverse(&self) -> Vec<f64> {
        let p = self.p;
        // L^-1 column by column, stored transposed so that the sums below run over rows
        let mut linv_t = vec![0.0; p * p];
        for col in 0..p {
            for row in col..p {
                let mut acc = if row == col { 1.0 } else { 0.0 };
                for k in col..row {
                    acc -= self.l[row * p + k] * linv_t[col * p + k];
                }
                linv_t[col * p + row] = acc * self.inv_diag[row];
            }
        }
        // a^-1 = L^-T L^-1: entry (i, j) = sum_k>=max(i,j) L^-1[k][i] L^-1[k][j]
        let mut inv = vec![0.0; p * p];
        for i in 0..p {
            for j in i..p {
                let s = dot(
                    &linv_t[i * p + j..(i + 1) * p],
                    &linv_t[j * p + j..(j + 1) * p],
                );
                inv[i * p + j] = s;
                inv[j * p + i] = s;
            }
        }
        inv
    }
}

/// Inverse of the symmetric positive definite `a` (row-major `p x p`) by Cholesky,
/// or None if a pivot is not positive.
pub fn spd_inverse(a: &[f64], p: usize) -> Option<Vec<f64>> {
    Cholesky::new(a, p).map(|c| c.inverse())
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

/// Interleaved partial sums of the products of the fit's column kernels: row k goes to
/// lane k % LANES, and the lanes are combined in one fixed tree.
const LANES: usize = 4;

#[inline(always)]
fn combine(acc: [f64; LANES], tail: f64) -> f64 {
    ((acc[0] + acc[2]) + (acc[1] + acc[3])) + tail
}

/// `sum_k f(a_k)` in the order of [`column_products`]: value k into lane k % LANES, the
/// values past the last whole group of lanes added in order, then the fixed tree. The
/// lanes' sums are independent chains, so a long sum does not wait on one addition
/// after another.
#[inline(always)]
pub(crate) fn interleaved_sum(a: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let mut acc = [0.0; LANES];
    let groups = a.chunks_exact(LANES);
    let tail = groups.remainder().iter().fold(0.0, |s, &x| s + f(x));
    for group in groups {
        for (sum, &x) in acc.iter_mut().zip(group) {
            *sum += f(x);
        }
    }
    combine(acc, tail)
}

/// All products `out[i * nb + j] = sum_k a_i[k] b_j[k]` of the columns of `a` (n x na) and
/// `b` (n x nb), both column-major: the Gram-like product `A^T B` of the fit.
///
/// Every sum runs in one fixed order (interleaved lanes, then a fixed tree) with separate
/// multiplies and adds, never a fused multiply-add: the same bits in the baseline and the
/// AVX2 builds, and so on every x86-64 processor, where a BLAS kernel picked by CPU
/// features would round differently.
#[inline(always)]
pub fn column_products(a: &[f64], na: usize, b: &[f64], nb: usize, n: usize) -> Vec<f64> {
    assert!(
        a.len() >= n * na && b.len() >= n * nb,
        "columns of length n"
    );
    let mut out = vec![0.0; na * nb];
    #[cfg(target_arch = "x86_64")]
    if crate::simd::has_avx2() {
        tile::<Avx2>(a, na, b, nb, n, &mut out);
        return out;
    }
    tile::<Portable>(a, na, b, nb, n, &mut out);
    out
}

/// The P x Q outputs of [`column_products`] at rows i.., columns j.. (`nb` columns in
/// all), each lane summing its rows in order, then [`combine`]d.
trait ProductsBlock {
    fn block<const P: usize, const Q: usize>(
        a: &[f64],
        b: &[f64],
        n: usize,
        at: (usize, usize),
        nb: usize,
        out: &mut [f64],
    );
}

/// [`column_products`] in blocks of 2 x 4 outputs: eight independent sums hide the add
/// latency, and each load serves several products (the sums' order, and so their bits,
/// do not depend on the blocking).
fn tile<K: ProductsBlock>(a: &[f64], na: usize, b: &[f64], nb: usize, n: usize, out: &mut [f64]) {
    let mut i = 0;
    while i < na {
        let rows = if na - i >= 2 { 2 } else { 1 };
        let mut j = 0;
        while j < nb {
            let cols = (nb - j).min(4);
            let at = (i, j);
            match (rows, cols) {
                (2, 4) => K::block::<2, 4>(a, b, n, at, nb, out),
                (2, 3) => K::block::<2, 3>(a, b, n, at, nb, out),
                (2, 2) => K::block::<2, 2>(a, b, n, at, nb, out),
                (2, _) => K::block::<2, 1>(a, b, n, at, nb, out),
                (_, 4) => K::block::<1, 4>(a, b, n, at, nb, out),
                (_, 3) => K::block::<1, 3>(a, b, n, at, nb, out),
                (_, 2) => K::block::<1, 2>(a, b, n, at, nb, out),
                _ => K::block::<1, 1>(a, b, n, at, nb, out),
            }
            j += cols;
        }
        i += rows;
    }
}

/// The block in plain arrays, which the compiler vectorizes as it sees fit.
struct Portable;

impl ProductsBlock for Portable {
    #[inline(always)]
    fn block<const P: usize, const Q: usize>(
        a: &[f64],
        b: &[f64],
        n: usize,
        (i, j): (usize, usize),
        nb: usize,
        out: &mut [f64],
    ) {
        let (ac, bc) = block_columns::<P, Q>(a, b, n, (i, j));
        let body = n - n % LANES;
        let mut acc = [[[0.0; LANES]; Q]; P];
        for k in (0..body).step_by(LANES) {
            let x: [[f64; LANES]; P] =
                std::array::from_fn(|p| ac[p][k..k + LANES].try_into().expect("lanes"));
            let y: [[f64; LANES]; Q] =
                std::array::from_fn(|q| bc[q][k..k + LANES].try_into().expect("lanes"));
            for p in 0..P {
                for q in 0..Q {
                    for l in 0..LANES {
                        acc[p][q][l] += x[p][l] * y[q][l];
                    }
                }
            }
        }
        finish_block(&ac, &bc, &acc, body, (i, j), nb, out);
    }
}

/// The columns a_i.., b_j.. of a block (each of length n).
#[inline(always)]
fn block_columns<'a, const P: usize, const Q: usize>(
    a: &'a [f64],
    b: &'a [f64],
    n: usize,
    (i, j): (usize, usize),
) -> ([&'a [f64]; P], [&'a [f64]; Q]) {
    let mut ac: [&[f64]; P] = [&[]; P];
    for (p, col) in ac.iter_mut().enumerate() {
        *col = &a[(i + p) * n..(i + p + 1) * n];
    }
    let mut bc: [&[f64]; Q] = [&[]; Q];
    for (q, col) in bc.iter_mut().enumerate() {
        *col = &b[(j + q) * n..(j + q + 1) * n];
    }
    (ac, bc)
}

/// The block's outputs: each output's lane sums over rows `..body`, the rows `body..`
/// added in order, [`combine`]d.
#[inline(always)]
fn finish_block<const P: usize, const Q: usize>(
    ac: &[&[f64]; P],
    bc: &[&[f64]; Q],
    lanes: &[[[f64; LANES]; Q]; P],
    body: usize,
    (i, j): (usize, usize),
    nb: usize,
    out: &mut [f64],
) {
    for p in 0..P {
        for q in 0..Q {
            let n = ac[p].len();
            let tail = (body..n).fold(0.0, |s, k| s + ac[p][k] * bc[q][k]);
            out[(i + p) * nb + j + q] = combine(lanes[p][q], tail);
        }
    }
}

/// The block in AVX2 registers, one lane of a register per lane of [`Portable`]: the
/// same multiplies and adds in the same order. (Left to itself, the compiler vectorized
/// the 2 x 3 block across outputs, with a shuffle for every product.)
#[cfg(target_arch = "x86_64")]
struct Avx2;

#[cfg(target_arch = "x86_64")]
impl ProductsBlock for Avx2 {
    #[inline(always)]
    fn block<const P: usize, const Q: usize>(
        a: &[f64],
        b: &[f64],
        n: usize,
        at: (usize, usize),
        nb: usize,
        out: &mut [f64],
    ) {
        // the processor's feature, not `has_avx2`, which `force_baseline` also turns off
        debug_assert!(std::arch::is_x86_feature_detected!("avx2"));
        // SAFETY: `column_products` takes this kernel only where the processor has AVX2.
        unsafe { products_block_avx2::<P, Q>(a, b, n, at, nb, out) }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn products_block_avx2<const P: usize, const Q: usize>(
    a: &[f64],
    b: &[f64],
    n: usize,
    (i, j): (usize, usize),
    nb: usize,
    out: &mut [f64],
) {
    use std::arch::x86_64::{
        _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_setzero_pd, _mm256_storeu_pd,
    };
    let (ac, bc) = block_columns::<P, Q>(a, b, n, (i, j));
    let body = n - n % LANES;
    let mut acc = [[_mm256_setzero_pd(); Q]; P];
    let (mut x, mut y) = ([_mm256_setzero_pd(); P], [_mm256_setzero_pd(); Q]);
    let mut k = 0;
    while k < body {
        for p in 0..P {
            // SAFETY: k + LANES <= body <= n, the length of every column
            x[p] = unsafe { _mm256_loadu_pd(ac[p].as_ptr().add(k)) };
        }
        for q in 0..Q {
            // SAFETY: as above
            y[q] = unsafe { _mm256_loadu_pd(bc[q].as_ptr().add(k)) };
        }
        for p in 0..P {
            for q in 0..Q {
                acc[p][q] = _mm256_add_pd(acc[p][q], _mm256_mul_pd(x[p], y[q]));
            }
        }
        k += LANES;
    }
    let mut lanes = [[[0.0; LANES]; Q]; P];
    for (row, acc_row) in lanes.iter_mut().zip(&acc) {
        for (sums, register) in row.iter_mut().zip(acc_row) {
            // SAFETY: `sums` holds LANES values
            unsafe { _mm256_storeu_pd(sums.as_mut_ptr(), *register) };
        }
    }
    finish_block(&ac, &bc, &lanes, body, (i, j), nb, out);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The interleaved sum is the column products' sum against a column of ones, bit for
    /// bit, and within the error bound of a recursive sum of its length (n eps sum |a|) of
    /// the compensated sum, for lengths with and without a remainder of lanes.
    #[test]
    fn interleaved_sum_is_the_column_products_order() {
        for n in [0usize, 1, 3, 4, 7, 501, 1000] {
            let a: Vec<f64> = (0..n)
                .map(|k| (k as f64 * 0.71).sin() * 1e3 + 0.1)
                .collect();
            let ones = vec![1.0; n];
            let sum = interleaved_sum(&a, |x| x);
            if n > 0 {
                assert_eq!(
                    sum.to_bits(),
                    column_products(&a, 1, &ones, 1, n)[0].to_bits()
                );
            }
            // Neumaier's compensated sum as the reference
            let (mut s, mut c) = (0.0f64, 0.0f64);
            for &x in &a {
                let t = s + x;
                c += if s.abs() >= x.abs() {
                    (s - t) + x
                } else {
                    (x - t) + s
                };
                s = t;
            }
            let bound = n as f64 * f64::EPSILON * a.iter().map(|x| x.abs()).sum::<f64>();
            assert!((sum - (s + c)).abs() <= bound, "n {n}: {sum} vs {}", s + c);
            // the terms as f gives them: both sums within n eps sum x^2 of the exact one
            let squares = interleaved_sum(&a, |x| x * x);
            let sequential: f64 = a.iter().map(|x| x * x).sum();
            let bound = 2.0 * n as f64 * f64::EPSILON * sequential;
            assert!(
                (squares - sequential).abs() <= bound,
                "n {n}: {squares} vs {sequential}"
            );
        }
    }

    /// The 1-norm estimate never exceeds the exact ||a^-1||_1 (it is the norm of a^-1 x
    /// for a vector of unit 1-norm), reaches it on most of these matrices, scaled or not,
    /// and is never below a third of it (Higham's experience with the estimator; rounding
    /// sends it to 0.58 of the norm on the scaled Lehmer matrix of order 5).
    #[test]
    fn inverse_norm_estimate_is_a_tight_lower_bound() {
        let (mut cases, mut exact_hits) = (0, 0);
        for p in [1usize, 2, 5, 16, 25] {
            for kind in 0..3 {
                // SPD: the Lehmer matrix min / max, a diagonally dominant one, and B^T B
                let b = |r: usize, c: usize| {
                    (r as f64 * 1.3 + c as f64 * 0.7).sin() + if r == c { 1.5 } else { 0.0 }
                };
                let a: Vec<f64> = (0..p * p)
                    .map(|k| {
                        let (i, j) = (k / p, k % p);
                        match kind {
                            0 => (i.min(j) + 1) as f64 / (i.max(j) + 1) as f64,
                            1 if i == j => (p + i) as f64,
                            1 => ((7 * (i + j)) % 5) as f64 / 3.0 - 2.0 / 3.0,
                            _ => (0..p).map(|r| b(r, i) * b(r, j)).sum(),
                        }
                    })
                    .collect();
                let Some(chol) = Cholesky::new(&a, p) else {
                    panic!("p {p} kind {kind}: not positive definite");
                };
                let scale: Vec<f64> = (0..p).map(|i| 1.0 + i as f64).collect();
                for s in [None, Some(scale.as_slice())] {
                    let inv = chol.inverse();
                    let exact = (0..p)
                        .map(|c| {
                            (0..p)
                                .map(|r| {
                                    let w = s.map_or(1.0, |s| s[r] * s[c]);
                                    (inv[r * p + c] * w).abs()
                                })
                                .sum::<f64>()
                        })
                        .fold(0.0, f64::max);
                    let est = chol.inverse_norm1_estimate(s);
                    assert!(
                        est <= exact * (1.0 + 1e-12),
                        "p {p} kind {kind}: {est} > {exact}"
                    );
                    assert!(est >= exact / 3.0, "p {p} kind {kind}: {est} < {exact} / 3");
                    cases += 1;
                    exact_hits += usize::from(est >= exact * (1.0 - 1e-9));
                }
            }
        }
        assert!(
            exact_hits * 10 >= cases * 8,
            "{exact_hits} of {cases} exact"
        );
    }

    /// Two right-hand sides solved together give each one's lone solution, bit for bit,
    /// and solve the system (residual at rounding).
    #[test]
    fn paired_solves_are_the_lone_solves() {
        let p = 16;
        let a: Vec<f64> = (0..p * p)
            .map(|k| {
                let (i, j) = (k / p, k % p);
                (i.min(j) + 1) as f64 / (i.max(j) + 1) as f64
            })
            .collect();
        let chol = Cholesky::new(&a, p).unwrap();
        let b0: Vec<f64> = (0..p).map(|i| (i as f64 * 0.9).cos()).collect();
        let b1: Vec<f64> = (0..p).map(|i| 1.0 / (1.0 + i as f64)).collect();
        let (mut y0, mut y1) = (vec![0.0; p], vec![0.0; p]);
        chol.solve_pair([&b0, &b1], [&mut y0, &mut y1]);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&y0), bits(&chol.solve(&b0)));
        assert_eq!(bits(&y1), bits(&chol.solve(&b1)));
        for (y, b) in [(&y0, &b0), (&y1, &b1)] {
            for i in 0..p {
                let r = dot(&a[i * p..(i + 1) * p], y) - b[i];
                assert!(r.abs() <= 1e-12, "row {i}: residual {r}");
            }
        }
    }

    #[test]
    fn column_kernels_agree_with_plain_sums() {
        for &(n, na, nb) in &[(501, 7, 11), (3, 2, 5), (8, 1, 4), (0, 2, 3), (17, 3, 1)] {
            let a: Vec<f64> = (0..n * na)
                .map(|k| ((k * 7919) % 97) as f64 / 13.0 - 3.0)
                .collect();
            let b: Vec<f64> = (0..n * nb)
                .map(|k| ((k * 104729) % 89) as f64 / 7.0 - 6.0)
                .collect();
            let got = column_products(&a, na, &b, nb, n);
            for i in 0..na {
                for j in 0..nb {
                    let want: f64 = (0..n).map(|k| a[i * n + k] * b[j * n + k]).sum();
                    let scale: f64 = (0..n).map(|k| (a[i * n + k] * b[j * n + k]).abs()).sum();
                    assert!(
                        (got[i * nb + j] - want).abs() <= 1e-15 * scale.max(1.0),
                        "{n} {i} {j}"
                    );
                }
            }
        }
    }

    /// The AVX2 products kernel and the portable one give the same bits for every block
    /// shape the tiling uses and row counts with remainders.
    #[test]
    fn column_products_are_the_same_in_both_kernels() {
        for (na, nb) in [(1usize, 1usize), (2, 3), (3, 5), (7, 7), (4, 4), (11, 21)] {
            for n in [3usize, 4, 65, 501] {
                let a: Vec<f64> = (0..n * na).map(|k| (k as f64 * 0.77).sin()).collect();
                let b: Vec<f64> = (0..n * nb).map(|k| (k as f64 * 0.31).cos()).collect();
                let run = |baseline: bool| {
                    let _one_at_a_time = crate::simd::tests::TOGGLE.lock();
                    crate::simd::force_baseline(baseline);
                    let out = column_products(&a, na, &b, nb, n);
                    crate::simd::force_baseline(false);
                    out.iter().map(|x| x.to_bits()).collect::<Vec<u64>>()
                };
                assert_eq!(run(false), run(true), "na {na} nb {nb} n {n}");
            }
        }
    }

    fn random_symmetric(p: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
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

    /// `r r^T + shift I` for a random symmetric r: positive definite for shift > 0.
    fn random_spd(p: usize, seed: u64, shift: f64) -> Vec<f64> {
        let r = random_symmetric(p, seed);
        let mut a = vec![0.0; p * p];
        for i in 0..p {
            for j in 0..p {
                a[i * p + j] = (0..p).map(|k| r[i * p + k] * r[j * p + k]).sum::<f64>()
                    + if i == j { shift } else { 0.0 };
            }
        }
        a
    }

    /// Against faer's eigensolver (an independent implementation), including a graded
    /// Gram matrix like the fit's and repeated eigenvalues.
    #[test]
    fn eigenvalues_match_faer() {
        let mut cases: Vec<(usize, Vec<f64>)> = (1..=20)
            .map(|p| (p, random_symmetric(p, p as u64)))
            .collect();
        // Gram matrix of a graded design: eigenvalues over ~8 decades
        let p = 9;
        let mut g = vec![0.0; p * p];
        for row in 0..200 {
            let t = row as f64 / 199.0;
            let phi: Vec<f64> = (0..p)
                .map(|k| t.powi(k as i32) * (1.0 + k as f64))
                .collect();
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
                assert!(
                    (x - y).abs() <= 50.0 * f64::EPSILON * norm * p as f64,
                    "p = {p}: {x} vs {y}"
                );
            }
        }
    }

    #[test]
    fn spd_inverse_is_an_inverse() {
        for p in 1..=16 {
            let a = random_spd(p, 100 + p as u64, 1.0);
            let inv = spd_inverse(&a, p).unwrap();
            for i in 0..p {
                for j in 0..p {
                    let s: f64 = (0..p).map(|k| a[i * p + k] * inv[k * p + j]).sum();
                    assert!(
                        (s - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12,
                        "p = {p}"
                    );
                }
            }
        }
        assert!(
            spd_inverse(&[1.0, 2.0, 2.0, 1.0], 2).is_none(),
            "indefinite"
        );
    }

    #[test]
    fn cholesky_solves() {
        for p in 1..=16 {
            let a = random_spd(p, 200 + p as u64, 0.5);
            let b: Vec<f64> = (0..p).map(|i| (i as f64 * 0.7).sin()).collect();
            let x = Cholesky::new(&a, p).unwrap().solve(&b);
            for i in 0..p {
                let ax: f64 = (0..p).map(|k| a[i * p + k] * x[k]).sum();
                assert!(
                    (ax - b[i]).abs() < 1e-11,
                    "p = {p}: row {i} {ax} vs {}",
                    b[i]
                );
            }
        }
    }
}
