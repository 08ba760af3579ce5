//! Least squares with lower bounds, min ||A x - b|| subject to x >= lower, by the
//! Lawson-Hanson active-set method on the Gram matrix (the "fast NNLS" arrangement of
//! Bro and de Jong): the data are touched once to form A^T A and A^T b, and each
//! active-set step is a Cholesky solve of the free variables' block. Columns are
//! equilibrated to unit norm first, so the Gram matrix's condition is that of the
//! design's correlations, not of its units.

use crate::linalg::Cholesky;

/// The normal equations of a design `A` (n x p, column-major) and data `b`.
#[derive(Debug, Clone)]
pub struct NormalEquations {
    /// A^T A, row-major p x p
    pub gram: Vec<f64>,
    /// A^T b
    pub rhs: Vec<f64>,
    /// number of unknowns
    pub p: usize,
}

impl NormalEquations {
    /// Forms A^T A and A^T b from the columns of `a` (column-major, `p` columns of `b.len()`).
    pub fn from_columns(a: &[f64], p: usize, b: &[f64]) -> Self {
        let n = b.len();
        assert_eq!(a.len(), n * p, "design is not n x p");
        // Each sum runs row by row from the neutral element of `f64: Sum` (the order of
        // `iter().sum()`), four sums to a pass over the rows, all four with one column
        // (its load shared): independent chains, bound by throughput rather than by one
        // chain's add latency. A group short of four repeats its last partner.
        let col = |j: usize| &a[j * n..(j + 1) * n];
        let mut sums = Vec::with_capacity(p * (p + 3) / 2);
        let mut partners: Vec<&[f64]> = Vec::with_capacity(p + 1);
        for i in 0..p {
            let ai = col(i);
            partners.clear();
            partners.extend((i..p).map(col));
            partners.push(b);
            for group in partners.chunks(4) {
                let pick = |l: usize| &group[l.min(group.len() - 1)][..n];
                let [b0, b1, b2, b3] = [pick(0), pick(1), pick(2), pick(3)];
                let mut acc = [std::iter::empty::<f64>().sum::<f64>(); 4];
                for (row, &x) in ai.iter().enumerate() {
                    acc[0] += x * b0[row];
                    acc[1] += x * b1[row];
                    acc[2] += x * b2[row];
                    acc[3] += x * b3[row];
                }
                sums.extend_from_slice(&acc[..group.len()]);
            }
        }
        let mut gram = vec![0.0; p * p];
        let mut rhs = vec![0.0; p];
        let mut k = 0;
        for i in 0..p {
            for j in i..p {
                gram[i * p + j] = sums[k];
                gram[j * p + i] = sums[k];
                k += 1;
            }
            rhs[i] = sums[k];
            k += 1;
        }
        Self { gram, rhs, p }
    }
}

/// Outcome of [`solve_lower_bounded`].
#[derive(Debug, Clone, PartialEq)]
pub struct BoundedSolution {
    /// the solution
    pub x: Vec<f64>,
    /// variables strictly above their bound (the free set at the solution)
    pub free: Vec<bool>,
    /// the active-set loop converged within its iteration limit
    pub converged: bool,
}

/// Minimizes ||A x - b||^2 subject to `x >= lower` from the normal equations.
/// Columns with zero norm are held at their bound.
pub fn solve_lower_bounded(eq: &NormalEquations, lower: &[f64]) -> BoundedSolution {
    solve_lower_bounded_in(eq, lower, &mut BoundedWorkspace::default())
}

/// The storage [`solve_lower_bounded_in`] works in. A search that solves many small
/// problems keeps one and allocates only its results; the solutions do not depend on
/// what it held before.
#[derive(Debug, Clone, Default)]
pub struct BoundedWorkspace {
    inv_scale: Vec<f64>,
    g: Vec<f64>,
    c: Vec<f64>,
    y: Vec<f64>,
    w: Vec<f64>,
    free: Vec<bool>,
    idx: Vec<usize>,
    sub: Vec<f64>,
    c_free: Vec<f64>,
    s_free: Vec<f64>,
    factor: Cholesky,
}

/// [`solve_lower_bounded`] in the storage of `ws`.
pub fn solve_lower_bounded_in(
    eq: &NormalEquations,
    lower: &[f64],
    ws: &mut BoundedWorkspace,
) -> BoundedSolution {
    let p = eq.p;
    assert_eq!(lower.len(), p, "one bound per variable");
    let BoundedWorkspace {
        inv_scale,
        g,
        c,
        y,
        w,
        free,
        idx,
        sub,
        c_free,
        s_free,
        factor,
    } = ws;
    // D^-1, 0 for a column of zero norm (held at its bound)
    inv_scale.clear();
    inv_scale.extend((0..p).map(|j| {
        let d = eq.gram[j * p + j];
        if d > 0.0 && d.is_finite() {
            1.0 / d.sqrt()
        } else {
            0.0
        }
    }));
    let inv = &*inv_scale;
    // y = D (x - lower) >= 0: G_s = D^-1 G D^-1, c = D^-1 (A^T b - G lower)
    g.clear();
    g.extend((0..p * p).map(|k| eq.gram[k] * inv[k / p] * inv[k % p]));
    c.clear();
    c.extend((0..p).map(|i| {
        let g_lower = (0..p).map(|j| eq.gram[i * p + j] * lower[j]).sum::<f64>();
        (eq.rhs[i] - g_lower) * inv[i]
    }));
    let (g, c) = (&*g, &*c);
    y.clear();
    y.resize(p, 0.0);
    free.clear();
    free.resize(p, false);
    let tol = 1e-12 * c.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    let max_outer = 3 * p + 10;
    let mut converged = false;
    for _ in 0..max_outer {
        w.clear();
        w.extend((0..p).map(|i| c[i] - (0..p).map(|j| g[i * p + j] * y[j]).sum::<f64>()));
        let candidate = (0..p)
            .filter(|&j| !free[j] && inv[j] > 0.0 && w[j] > tol)
            .max_by(|&a, &b| w[a].total_cmp(&w[b]));
        let Some(j) = candidate else {
            converged = true;
            break;
        };
        free[j] = true;
        // inner loop: the unconstrained solution on the free set, stepped back to feasibility
        let mut inner_ok = false;
        for _ in 0..=p {
            idx.clear();
            idx.extend((0..p).filter(|&k| free[k]));
            let m = idx.len();
            sub.clear();
            sub.extend(
                idx.iter()
                    .flat_map(|&a| idx.iter().map(move |&b| g[a * p + b])),
            );
            if !factor.refactor(sub, m) {
                // the new column is dependent on the free ones: keep it at its bound
                free[j] = false;
                inner_ok = true;
                break;
            }
            c_free.clear();
            c_free.extend(idx.iter().map(|&k| c[k]));
            s_free.clear();
            s_free.resize(m, 0.0);
            factor.solve_into(c_free, s_free);
            if s_free.iter().all(|v| *v > 0.0) {
                y.iter_mut().for_each(|v| *v = 0.0);
                for (&k, &s) in idx.iter().zip(s_free.iter()) {
                    y[k] = s;
                }
                inner_ok = true;
                break;
            }
            // step back along s - y to the first bound reached; that variable leaves the free set
            let (mut alpha, mut leaving) = (f64::INFINITY, idx[0]);
            for (&k, &s) in idx.iter().zip(s_free.iter()) {
                if s <= 0.0 {
                    let a = y[k] / (y[k] - s);
                    if a < alpha {
                        (alpha, leaving) = (a, k);
                    }
                }
            }
            for (&k, &s) in idx.iter().zip(s_free.iter()) {
                y[k] += alpha * (s - y[k]);
                if k == leaving || y[k] <= 0.0 {
                    y[k] = 0.0;
                    free[k] = false;
                }
            }
        }
        if !inner_ok {
            break;
        }
    }
    let x = (0..p).map(|j| lower[j] + y[j] * inv[j]).collect();
    BoundedSolution {
        x,
        free: free.clone(),
        converged,
    }
}

/// Brent's minimization of a function of one variable on `[a, b]` (golden sections with
/// parabolic steps; robust on kinked objectives), to the absolute tolerance `tol`.
/// Returns `(x_min, f(x_min), evaluations)`.
pub fn minimize_scalar(
    mut f: impl FnMut(f64) -> f64,
    a: f64,
    b: f64,
    tol: f64,
    max_eval: usize,
) -> (f64, f64, usize) {
    const GOLDEN: f64 = 0.381_966_011_250_105_1;
    let (mut a, mut b) = (a.min(b), a.max(b));
    let mut x = a + GOLDEN * (b - a);
    let (mut w, mut v) = (x, x);
    let mut fx = f(x);
    let (mut fw, mut fv) = (fx, fx);
    let mut evals = 1;
    let (mut d, mut e) = (0.0f64, 0.0f64);
    while evals < max_eval {
        let m = 0.5 * (a + b);
        let tol1 = f64::EPSILON.sqrt() * x.abs() + tol / 3.0;
        let tol2 = 2.0 * tol1;
        if (x - m).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            let r = (x - w) * (fx - fv);
            let mut q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            } else {
                q = -q;
            }
            if p.abs() < (0.5 * q * e).abs() && p > q * (a - x) && p < q * (b - x) {
                e = d;
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = if x < m { tol1 } else { -tol1 };
                }
                golden = false;
            }
        }
        if golden {
            e = if x < m { b - x } else { a - x };
            d = GOLDEN * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else if d > 0.0 {
            x + tol1
        } else {
            x - tol1
        };
        let fu = f(u);
        evals += 1;
        if fu <= fx {
            if u < x {
                b = x;
            } else {
                a = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    (x, fx, evals)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A workspace that solved other problems, of other sizes, gives the bits of a fresh one.
    #[test]
    fn a_reused_workspace_gives_the_fresh_solution() {
        let mut uniform = crate::sampling::test_uniforms(11);
        let mut rnd = || uniform() - 0.5;
        let mut ws = BoundedWorkspace::default();
        for trial in 0..60 {
            let (n, p) = (25, 1 + trial % 7);
            let mut a: Vec<f64> = (0..n * p).map(|_| rnd()).collect();
            if trial % 5 == 0 {
                a[..n].iter_mut().for_each(|x| *x = 0.0); // a zero column, held at its bound
            }
            let b: Vec<f64> = (0..n).map(|_| rnd()).collect();
            let lower: Vec<f64> = (0..p).map(|_| 0.2 * rnd()).collect();
            let eq = NormalEquations::from_columns(&a, p, &b);
            let fresh = solve_lower_bounded(&eq, &lower);
            let reused = solve_lower_bounded_in(&eq, &lower, &mut ws);
            assert_eq!(fresh.free, reused.free, "trial {trial}");
            assert_eq!(fresh.converged, reused.converged);
            let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&fresh.x), bits(&reused.x), "trial {trial}");
        }
    }

    /// Every entry is the sum of its products in row order, as a dot product of two
    /// columns would be summed alone, bit for bit (signed zeros included).
    #[test]
    fn normal_equations_sum_each_entry_in_row_order() {
        let dot = |x: &[f64], y: &[f64]| -> f64 { x.iter().zip(y).map(|(a, b)| a * b).sum() };
        for (n, p) in [(0, 3), (1, 1), (7, 4), (501, 5), (64, 18)] {
            let mut a: Vec<f64> = (0..n * p)
                .map(|k| ((k as f64 * 0.754_877_666).fract() - 0.5) * 10f64.powi(k as i32 % 7 - 3))
                .collect();
            if n > 0 {
                a[..n].iter_mut().for_each(|x| *x = -0.0); // a column of negative zeros
            }
            let b: Vec<f64> = (0..n)
                .map(|k| (k as f64 * 0.569_840_291).fract() - 0.3)
                .collect();
            let eq = NormalEquations::from_columns(&a, p, &b);
            let col = |j: usize| &a[j * n..(j + 1) * n];
            for i in 0..p {
                assert_eq!(
                    eq.rhs[i].to_bits(),
                    dot(col(i), &b).to_bits(),
                    "n {n}, rhs {i}"
                );
                for j in 0..p {
                    let want = dot(col(i), col(j)).to_bits();
                    assert_eq!(eq.gram[i * p + j].to_bits(), want, "n {n}, gram ({i}, {j})");
                }
            }
        }
    }

    /// Against a brute-force enumeration of the free sets (the KKT solution is the best
    /// feasible unconstrained solution over all subsets).
    #[test]
    fn bounded_solution_matches_enumeration() {
        let mut uniform = crate::sampling::test_uniforms(7);
        let mut rnd = || uniform() - 0.5;
        for _trial in 0..50 {
            let (n, p) = (30, 5);
            let a: Vec<f64> = (0..n * p).map(|_| rnd()).collect();
            let b: Vec<f64> = (0..n).map(|_| rnd()).collect();
            let lower: Vec<f64> = (0..p).map(|_| 0.1 * rnd()).collect();
            let eq = NormalEquations::from_columns(&a, p, &b);
            let sol = solve_lower_bounded(&eq, &lower);
            assert!(sol.converged);
            let ssr = |x: &[f64]| -> f64 {
                (0..n)
                    .map(|i| {
                        let r: f64 = (0..p).map(|j| a[j * n + i] * x[j]).sum::<f64>() - b[i];
                        r * r
                    })
                    .sum()
            };
            let mut best = f64::INFINITY;
            for mask in 0u32..(1 << p) {
                let idx: Vec<usize> = (0..p).filter(|j| mask & (1 << j) != 0).collect();
                let mut x = lower.clone();
                if !idx.is_empty() {
                    let m = idx.len();
                    let sub: Vec<f64> = idx
                        .iter()
                        .flat_map(|&i| idx.iter().map(move |&j| (i, j)))
                        .map(|(i, j)| eq.gram[i * p + j])
                        .collect();
                    let rhs: Vec<f64> = idx
                        .iter()
                        .map(|&i| {
                            eq.rhs[i]
                                - (0..p)
                                    .filter(|j| !idx.contains(j))
                                    .map(|j| eq.gram[i * p + j] * lower[j])
                                    .sum::<f64>()
                        })
                        .collect();
                    let s = Cholesky::new(&sub, m).unwrap().solve(&rhs);
                    if s.iter().zip(&idx).any(|(v, &j)| *v < lower[j]) {
                        continue;
                    }
                    for (&j, v) in idx.iter().zip(&s) {
                        x[j] = *v;
                    }
                }
                best = best.min(ssr(&x));
            }
            assert!(sol.x.iter().zip(&lower).all(|(x, l)| *x >= *l));
            assert!(
                (ssr(&sol.x) - best).abs() <= 1e-10 * best.max(1e-300),
                "{} vs {best}",
                ssr(&sol.x)
            );
        }
    }

    #[test]
    fn brent_finds_the_minimum_of_a_kinked_function() {
        let (x, _, evals) = minimize_scalar(
            |x| (x - 0.3).abs() + 0.1 * (x - 0.3) * (x - 0.3),
            0.0,
            1.0,
            1e-10,
            200,
        );
        assert!((x - 0.3).abs() < 1e-8, "{x}");
        assert!(evals < 200);
        let (x, _, _) = minimize_scalar(|x| (x - 2.0).powi(2), 0.0, 5.0, 1e-12, 100);
        assert!((x - 2.0).abs() < 1e-7);
    }
}
