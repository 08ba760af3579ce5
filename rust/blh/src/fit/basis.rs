//! The one-dimensional polynomial families of the fit, their product rules, and
//! the evaluation of a tensor surface.

use super::*;
use crate::names::Named;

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

impl Basis {
    /// Column-major `n x m` values `B_k(u_row)`, k < m, in place: on entry the first
    /// `n` entries hold u.
    #[inline(always)]
    pub(super) fn columns(self, out: &mut [f64], n: usize, m: usize) {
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
    pub(super) fn product(self, i: usize, k: usize) -> [(usize, f64); 2] {
        match self {
            Self::Chebyshev => [(i + k, 0.5), (i.abs_diff(k), 0.5)],
            Self::Power => [(i + k, 1.0), (0, 0.0)],
        }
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
