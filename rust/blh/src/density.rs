//! Gaussian kernel density estimates: the PDFs implied by polynomial-chaos expansions,
//! each from tens of thousands of resampled values on a grid of a few hundred points.
//!
//! A kernel value is `exp(-z^2 / 2)`. The exponential here is the crate's own
//! ([`exp_nonpositive`]): branch-free, so that the sum over the samples vectorizes, and the
//! same IEEE operations on every machine, so that the estimate's bits do not depend on
//! the C library or on the CPU (the AVX2 build does the same operations in the same order).

use crate::error::{BlhError, Result};
use crate::parallel::with_threads;
use rayon::prelude::*;

/// Partial sums kept per grid point: the samples are summed in this many interleaved
/// running sums, so that one step of all of them is one or two vector operations.
const SUM_LANES: usize = 8;

/// `exp(x)` for `x <= 0` (and NaN for NaN), within 2 ulp of the exact value (tested
/// against the C library's `exp`); 0 below -745.2, where the exact value rounds to zero.
///
/// Cody and Waite's reduction `x = n ln 2 + r`, `|r| <= ln(2) / 2`, the Taylor series of
/// `exp(r)` to degree 13 (truncation below 1e-17) by Estrin's scheme, and the scaling by
/// `2^n` in two steps so that results in the subnormal range round once.
#[inline(always)]
pub fn exp_nonpositive(x: f64) -> f64 {
    const LOG2_E: f64 = std::f64::consts::LOG2_E;
    // ln 2 split so that n * LN2_HI is exact for |n| < 2^11 (its low 32 bits are zero)
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    // adding and subtracting 1.5 * 2^52 rounds to the nearest integer
    const ROUND: f64 = 6_755_399_441_055_744.0;
    let below = x < -745.2;
    let x = if below { 0.0 } else { x };
    let shifted = x * LOG2_E + ROUND;
    let n = shifted - ROUND;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let p = taylor_estrin(r);
    // the low bits of `shifted` hold n; 2^(n + 64) is a normal number for n >= -1087
    let n_bits = shifted.to_bits().wrapping_add(1023 + 64) << 52;
    let value = p * f64::from_bits(n_bits) * (1.0 / 18_446_744_073_709_551_616.0);
    if below { 0.0 } else { value }
}

/// `sum_k r^k / k!` for k = 0..13 by Estrin's scheme: pairs `c_2k + c_2k+1 r`, then pairs of
/// pairs with r^2, r^4 and r^8, so that the longest chain of dependent operations is 8 deep
/// instead of Horner's 26 (the exponentials of a pass overlap better).
#[inline(always)]
fn taylor_estrin(r: f64) -> f64 {
    let c = &INVERSE_FACTORIALS;
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let q0 = c[0] + c[1] * r;
    let q1 = c[2] + c[3] * r;
    let q2 = c[4] + c[5] * r;
    let q3 = c[6] + c[7] * r;
    let q4 = c[8] + c[9] * r;
    let q5 = c[10] + c[11] * r;
    let q6 = c[12] + c[13] * r;
    let s0 = q0 + q1 * r2;
    let s1 = q2 + q3 * r2;
    let s2 = q4 + q5 * r2;
    let t0 = s0 + s1 * r4;
    let t1 = s2 + q6 * r4;
    t0 + t1 * r8
}

/// 1/k! for k = 0..13.
const INVERSE_FACTORIALS: [f64; 14] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5_040.0,
    1.0 / 40_320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
    1.0 / 6_227_020_800.0,
];

/// The Gaussian kernel density estimate of `samples` at each point of `grid`, with the
/// kernel's standard deviation `bandwidth`:
/// `sum_j exp(-((g - s_j) / h)^2 / 2) / (n h sqrt(2 pi))`.
///
/// The grid points run in parallel on `n_threads` threads (0: all cores); each point's sum
/// has a fixed order, so the result does not depend on the thread count.
///
/// # Errors
/// No samples, a bandwidth that is not positive and finite, or a sample or grid point that
/// is not finite (the first named).
pub fn gaussian_kde(
    samples: &[f64],
    grid: &[f64],
    bandwidth: f64,
    n_threads: usize,
) -> Result<Vec<f64>> {
    if samples.is_empty() {
        return Err(BlhError::InvalidInput {
            name: "samples",
            reason: "no samples".into(),
        });
    }
    if !(bandwidth > 0.0 && bandwidth.is_finite()) {
        return Err(BlhError::InvalidParameter {
            name: "bandwidth",
            value: bandwidth,
            allowed: "positive and finite",
        });
    }
    for (name, values) in [("samples", samples), ("grid", grid)] {
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(BlhError::InvalidInput {
                name,
                reason: format!("{:?} at index {i} is not finite", values[i]),
            });
        }
    }
    let scale = 1.0 / (samples.len() as f64 * bandwidth * (2.0 * std::f64::consts::PI).sqrt());
    let mut density = vec![0.0; grid.len()];
    with_threads(n_threads, || {
        density
            .par_chunks_mut(GRID_POINTS)
            .zip(grid.par_chunks(GRID_POINTS))
            .for_each(|(out, points)| {
                let mut g = [0.0; GRID_POINTS];
                g[..points.len()].copy_from_slice(points);
                let sums = kernel_sums(samples, &g, bandwidth);
                for (d, s) in out.iter_mut().zip(sums) {
                    *d = s * scale;
                }
            })
    })?;
    Ok(density)
}

/// Grid points summed in one pass over the samples: their exponentials are independent,
/// so they overlap in the pipeline.
const GRID_POINTS: usize = 4;

/// `sum_j exp(-((g - s_j) / h)^2 / 2)` for each of the points `g`, each in [`SUM_LANES`]
/// interleaved sums added pairwise (the same order for every point whatever its
/// neighbours).
fn kernel_sums(samples: &[f64], g: &[f64; GRID_POINTS], h: f64) -> [f64; GRID_POINTS] {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn kernel_sums_avx2(samples: &[f64], g: &[f64; GRID_POINTS], h: f64) -> [f64; GRID_POINTS] {
            kernel_sums_lanes(samples, g, h)
        }
        if crate::simd::has_avx2() {
            // SAFETY: the processor supports AVX2 (checked just above).
            return unsafe { kernel_sums_avx2(samples, g, h) };
        }
    }
    kernel_sums_lanes(samples, g, h)
}

#[inline(always)]
fn kernel_sums_lanes(samples: &[f64], g: &[f64; GRID_POINTS], h: f64) -> [f64; GRID_POINTS] {
    let inverse_h = 1.0 / h;
    let kernel = |g: f64, s: f64| {
        let z = (g - s) * inverse_h;
        exp_nonpositive(-0.5 * (z * z))
    };
    let mut sums = [[0.0; SUM_LANES]; GRID_POINTS];
    let chunks = samples.chunks_exact(SUM_LANES);
    let tail = chunks.remainder();
    for chunk in chunks {
        for (sums, &g) in sums.iter_mut().zip(g) {
            for (sum, &s) in sums.iter_mut().zip(chunk) {
                *sum += kernel(g, s);
            }
        }
    }
    let mut out = [0.0; GRID_POINTS];
    for ((o, sums), &g) in out.iter_mut().zip(&mut sums).zip(g) {
        for (sum, &s) in sums.iter_mut().zip(tail) {
            *sum += kernel(g, s);
        }
        let mut width = SUM_LANES;
        while width > 1 {
            width /= 2;
            for l in 0..width {
                sums[l] += sums[l + width];
            }
        }
        *o = sums[0];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn the_exponential_is_within_two_ulp_of_the_c_library() {
        let mut worst = 0;
        for i in 0..=2_000_000u32 {
            let x = -745.0 * f64::from(i) / 2_000_000.0;
            worst = worst.max(ulps(exp_nonpositive(x), x.exp()));
        }
        // the normal range near 0, where the kernel's values lie
        for i in 0..=100_000u32 {
            let x = -f64::from(i) * 1e-6;
            worst = worst.max(ulps(exp_nonpositive(x), x.exp()));
        }
        assert!(worst <= 2, "worst {worst} ulp");
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert_eq!(exp_nonpositive(-746.0), 0.0);
        assert_eq!(exp_nonpositive(f64::NEG_INFINITY), 0.0);
        assert!(exp_nonpositive(f64::NAN).is_nan());
        // a subnormal result: exp(-740) = 4.2e-322
        assert!(ulps(exp_nonpositive(-740.0), (-740.0f64).exp()) <= 1);
    }

    /// Grid points summed side by side give each point's lone estimate, bit for bit,
    /// whatever its neighbours and the thread count.
    #[test]
    fn each_point_is_its_lone_estimate() {
        let samples: Vec<f64> = (0..1003)
            .map(|i| (f64::from(i) * 0.37).sin() * 3.0)
            .collect();
        let grid: Vec<f64> = (0..41).map(|i| -4.0 + 0.2 * f64::from(i)).collect();
        for threads in [1, 2, 3] {
            let together = gaussian_kde(&samples, &grid, 0.3, threads).unwrap();
            for (&g, d) in grid.iter().zip(&together) {
                let alone = gaussian_kde(&samples, &[g], 0.3, 1).unwrap();
                assert_eq!(d.to_bits(), alone[0].to_bits(), "at {g}");
            }
        }
    }

    #[test]
    fn the_estimate_is_the_defining_sum() {
        let samples: Vec<f64> = (0..1003)
            .map(|i| ((i * 37 % 101) as f64 - 50.0) / 7.0)
            .collect();
        let grid: Vec<f64> = (0..41).map(|i| -9.0 + 0.45 * f64::from(i)).collect();
        let h = 0.8;
        for threads in [1, 2] {
            let ours = gaussian_kde(&samples, &grid, h, threads).unwrap();
            for (&g, &d) in grid.iter().zip(&ours) {
                let exact: f64 = samples
                    .iter()
                    .map(|s| (-0.5 * ((g - s) / h).powi(2)).exp())
                    .sum::<f64>()
                    / (samples.len() as f64 * h * (2.0 * std::f64::consts::PI).sqrt());
                assert!((d - exact).abs() <= 1e-14 * exact, "{d} {exact}");
            }
        }
    }

    #[test]
    fn the_avx2_build_gives_the_same_bits() {
        let samples: Vec<f64> = (0..997)
            .map(|i| (f64::from(i) * 0.731).sin() * 3.0)
            .collect();
        let _one_at_a_time = crate::simd::tests::TOGGLE.lock();
        let mut runs = Vec::new();
        for baseline in [false, true] {
            crate::simd::force_baseline(baseline);
            runs.push(gaussian_kde(&samples, &[-1.0, 0.0, 0.3, 2.5], 0.4, 1).unwrap());
            crate::simd::force_baseline(false);
        }
        assert_eq!(runs[0], runs[1]);
    }

    #[test]
    fn bad_inputs_are_named() {
        assert!(
            gaussian_kde(&[], &[0.0], 1.0, 1)
                .unwrap_err()
                .to_string()
                .contains("samples")
        );
        let e = gaussian_kde(&[1.0], &[0.0], 0.0, 1).unwrap_err();
        assert!(e.to_string().contains("bandwidth = 0.0"), "{e}");
        let e = gaussian_kde(&[1.0], &[0.0, f64::NAN], 1.0, 1).unwrap_err();
        assert!(
            e.to_string().contains("grid") && e.to_string().contains("index 1"),
            "{e}"
        );
    }
}
