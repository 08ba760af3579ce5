//! Exact percentiles over the samples of an ensemble at each time: the percentile bands
//! of x(t) and r(t).
//!
//! The method is the linear interpolation between order statistics of Hyndman and Fan's
//! definition 7 (numpy's default, `method="linear"`), in numpy's floating-point
//! operations, so the bands are `numpy.percentile(values, percents, axis=0)` bit for bit
//! (tested). Each column selects only the order statistics it needs.

use crate::error::{BlhError, Result};
use crate::parallel::with_threads;
use rayon::prelude::*;

/// Columns gathered from the rows at a time: each row gives a run of eight cache lines,
/// rather than one line (and one page) per value.
const COLUMN_BLOCK: usize = 64;

/// Where a percent falls among `n` sorted values: the lower and upper order statistics
/// and the weight of the upper one.
#[derive(Debug, Clone, Copy)]
struct Position {
    lower: usize,
    upper: usize,
    gamma: f64,
}

impl Position {
    fn new(percent: f64, n: usize) -> Self {
        let virtual_index = (n - 1) as f64 * (percent / 100.0);
        if virtual_index >= (n - 1) as f64 {
            // at or past the largest value: that value (the weight does not matter)
            return Self {
                lower: n - 1,
                upper: n - 1,
                gamma: 0.0,
            };
        }
        let lower = virtual_index.floor();
        Self {
            lower: lower as usize,
            upper: lower as usize + 1,
            gamma: virtual_index - lower,
        }
    }

    /// The interpolated value between the order statistics `a` (lower) and `b` (upper),
    /// from the nearer end, as numpy's `_lerp` does.
    fn interpolate(&self, a: f64, b: f64) -> f64 {
        let diff = b - a;
        if self.gamma >= 0.5 {
            b - diff * (1.0 - self.gamma)
        } else {
            a + diff * self.gamma
        }
    }
}

/// The percentiles over the rows of the row-major `(n_rows, n_cols)` array `values`, for
/// each column and each of `percents`: the `(percents.len(), n_cols)` result, row-major.
///
/// Bit-identical to `numpy.percentile(values, percents, axis=0)` for finite values (but
/// for the sign of a zero where a column holds both signed zeros, which either selection
/// may place), for any `n_threads` (0: all cores): each column is computed alone.
///
/// # Errors
/// `n_cols` of 0 or a length that is not a whole number of rows (at least one), a percent
/// outside [0, 100], or a value that is not finite (its row and column named).
pub fn column_percentiles(
    values: &[f64],
    n_cols: usize,
    percents: &[f64],
    n_threads: usize,
) -> Result<Vec<f64>> {
    if n_cols == 0 || values.is_empty() || !values.len().is_multiple_of(n_cols) {
        return Err(BlhError::InvalidInput {
            name: "values",
            reason: format!(
                "{} values are not a whole number of rows of {n_cols} columns (at least one row)",
                values.len()
            ),
        });
    }
    for &p in percents {
        if !(0.0..=100.0).contains(&p) {
            return Err(BlhError::InvalidParameter {
                name: "percents",
                value: p,
                allowed: "in [0, 100]",
            });
        }
    }
    let n_rows = values.len() / n_cols;
    let positions: Vec<Position> = percents.iter().map(|&p| Position::new(p, n_rows)).collect();
    let mut needed: Vec<usize> = positions.iter().flat_map(|p| [p.lower, p.upper]).collect();
    needed.sort_unstable();
    needed.dedup();

    let n_blocks = n_cols.div_ceil(COLUMN_BLOCK);
    // finiteness is checked as the columns are gathered, not in a pass of its own
    let blocks: Option<Vec<Vec<f64>>> = with_threads(n_threads, || {
        (0..n_blocks)
            .into_par_iter()
            .map(|b| {
                let cols = b * COLUMN_BLOCK..((b + 1) * COLUMN_BLOCK).min(n_cols);
                block_percentiles(values, n_cols, cols, &positions, &needed)
            })
            .collect()
    })?;
    let Some(blocks) = blocks else {
        let i = values.iter().position(|v| !v.is_finite()).unwrap_or(0);
        return Err(BlhError::InvalidInput {
            name: "values",
            reason: format!(
                "{:?} at row {}, column {} is not finite",
                values[i],
                i / n_cols,
                i % n_cols
            ),
        });
    };
    let mut out = vec![0.0; percents.len() * n_cols];
    for (b, block) in blocks.iter().enumerate() {
        let c0 = b * COLUMN_BLOCK;
        let width = COLUMN_BLOCK.min(n_cols - c0);
        for q in 0..percents.len() {
            out[q * n_cols + c0..][..width].copy_from_slice(&block[q * width..][..width]);
        }
    }
    Ok(out)
}

/// The percentiles of the columns `cols`: `(positions.len(), cols.len())`, row-major;
/// None if one of their values is not finite.
fn block_percentiles(
    values: &[f64],
    n_cols: usize,
    cols: std::ops::Range<usize>,
    positions: &[Position],
    needed: &[usize],
) -> Option<Vec<f64>> {
    let width = cols.len();
    let n_rows = values.len() / n_cols;
    let mut columns = vec![0i64; width * n_rows];
    let mut finite = true;
    for (i, row) in values.chunks_exact(n_cols).enumerate() {
        for (j, &v) in row[cols.clone()].iter().enumerate() {
            finite &= v.is_finite();
            columns[j * n_rows + i] = order_key(v);
        }
    }
    if !finite {
        return None;
    }
    let mut out = vec![0.0; positions.len() * width];
    let mut order = vec![0.0; needed.len()];
    for (j, column) in columns.chunks_exact_mut(n_rows).enumerate() {
        select_order_statistics(column, 0, needed, &mut order);
        let statistic = |k: usize| order[needed.partition_point(|&m| m < k)];
        for (q, p) in positions.iter().enumerate() {
            out[q * width + j] = p.interpolate(statistic(p.lower), statistic(p.upper));
        }
    }
    Some(out)
}

/// The order statistics `needed` (ascending ranks, counted from `offset`, the rank of
/// `column[0]`) into `out`: the middle one first, then the lower ones among the values
/// below it and the upper ones among those above, so that each select searches only the
/// part of the column its statistic can be in.
fn select_order_statistics(column: &mut [i64], offset: usize, needed: &[usize], out: &mut [f64]) {
    if needed.is_empty() {
        return;
    }
    let mid = needed.len() / 2;
    let k = needed[mid] - offset;
    let (below, kth, above) = column.select_nth_unstable(k);
    out[mid] = from_key(*kth);
    let (out_below, out_above) = out.split_at_mut(mid);
    select_order_statistics(below, offset, &needed[..mid], out_below);
    select_order_statistics(
        above,
        offset + k + 1,
        &needed[mid + 1..],
        &mut out_above[1..],
    );
}

/// An integer in the order of the finite `v`: the sign-magnitude bits made two's
/// complement (integer selection is about twice as fast as through `partial_cmp`).
/// -0.0 sorts just below +0.0, where numpy's selection may place either.
fn order_key(v: f64) -> i64 {
    let bits = v.to_bits() as i64;
    bits ^ ((bits >> 63) & i64::MAX)
}

/// The value of an [`order_key`] (the map is its own inverse).
fn from_key(key: i64) -> f64 {
    f64::from_bits((key ^ ((key >> 63) & i64::MAX)) as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The percent-th value by the definition: sort, then interpolate.
    fn by_sorting(column: &[f64], percent: f64) -> f64 {
        let mut s = column.to_vec();
        s.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let p = Position::new(percent, s.len());
        p.interpolate(s[p.lower], s[p.upper])
    }

    #[test]
    fn selected_order_statistics_are_those_of_the_sorted_columns() {
        let mut state = 12345u64;
        for &(n_rows, n_cols) in &[(1, 3), (2, 1), (3, 17), (200, 33), (2000, 5)] {
            let values: Vec<f64> = (0..n_rows * n_cols)
                .map(|_| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    // ties on purpose: values on a coarse grid
                    ((state >> 40) % 50) as f64 - 20.0
                })
                .collect();
            let percents = [0.0, 5.0, 12.5, 50.0, 95.0, 99.9, 100.0];
            for threads in [1, 2] {
                let out = column_percentiles(&values, n_cols, &percents, threads).unwrap();
                for c in 0..n_cols {
                    let column: Vec<f64> = (0..n_rows).map(|i| values[i * n_cols + c]).collect();
                    for (q, &p) in percents.iter().enumerate() {
                        assert_eq!(
                            out[q * n_cols + c].to_bits(),
                            by_sorting(&column, p).to_bits()
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_ends_are_the_extremes_and_the_median_of_two_is_their_mean() {
        let v = [3.0, -1.0, 7.0, 2.0];
        let out = column_percentiles(&v, 2, &[0.0, 50.0, 100.0], 1).unwrap();
        assert_eq!(out, vec![3.0, -1.0, 5.0, 0.5, 7.0, 2.0]);
    }

    #[test]
    fn bad_inputs_are_named() {
        let e = column_percentiles(&[1.0, 2.0, 3.0], 2, &[50.0], 1).unwrap_err();
        assert!(e.to_string().contains("not a whole number of rows"), "{e}");
        let e = column_percentiles(&[1.0, 2.0], 2, &[100.5], 1).unwrap_err();
        assert!(e.to_string().contains("percents = 100.5"), "{e}");
        let e = column_percentiles(&[1.0, f64::NAN, 3.0, 4.0], 2, &[50.0], 1).unwrap_err();
        assert!(e.to_string().contains("row 0, column 1"), "{e}");
        assert!(column_percentiles(&[], 2, &[50.0], 1).is_err());
        assert!(column_percentiles(&[1.0], 0, &[50.0], 1).is_err());
    }
}
