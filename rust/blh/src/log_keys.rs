//! The log-bin keys `ceil(ln m / ln_gamma)` of many magnitudes at once, bit for bit those
//! of `f64::ln`: a logarithm accurate to 2e-13 in plain vector arithmetic decides every key
//! whose quotient is not within that accuracy of an integer, and `f64::ln` the few others.

/// Bound on |[`approximate_ln`] (m) - `m.ln()`| for normal m > 0, with room: the reduction
/// to [sqrt(1/2), sqrt(2)) and the series add ~1e-15, the rounding of ln 2 times |e| <= 1074
/// 3e-14, `e ln 2` and the sum round to within 6e-14 each (|ln m| < 745), and `f64::ln` is
/// within an ulp (1.2e-13): under 3e-13 in all.
const LN_MARGIN: f64 = 1e-11;

/// 1.5 * 2^52: adding it to |y| < 2^51 rounds y to an integer held in the low mantissa bits.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

/// Mantissa bits of sqrt(2) (in [1, 2)): above them the reduced argument is halved.
const SQRT_2_MANTISSA: u64 = 0x6_a09e_667f_3bcd;

/// ln m for positive normal m, within [`LN_MARGIN`] of `m.ln()`: m = 2^e x, x in
/// [sqrt(1/2), sqrt(2)), ln x = 2 atanh(s) with s = (x - 1) / (x + 1), |s| <= 0.172, by its
/// series to s^17 (truncation below 4e-16). Branch-free, so that a loop of it vectorizes.
#[inline(always)]
fn approximate_ln(m: f64) -> f64 {
    const MANTISSA: u64 = (1 << 52) - 1;
    let bits = m.to_bits();
    let high = (bits & MANTISSA) > SQRT_2_MANTISSA;
    // x = 1.mantissa, halved above sqrt 2; e as a double by the same rounding trick
    let exponent_bits: u64 = if high { 0x3fe } else { 0x3ff };
    let x = f64::from_bits((bits & MANTISSA) | (exponent_bits << 52));
    let e = f64::from_bits((bits >> 52) | 0x4330_0000_0000_0000)
        - (4_503_599_627_370_496.0 + 1023.0)
        + if high { 1.0 } else { 0.0 };
    let s = (x - 1.0) / (x + 1.0);
    let z = s * s;
    let series = 1.0
        + z * (1.0 / 3.0
            + z * (1.0 / 5.0
                + z * (1.0 / 7.0
                    + z * (1.0 / 9.0
                        + z * (1.0 / 11.0
                            + z * (1.0 / 13.0 + z * (1.0 / 15.0 + z * (1.0 / 17.0))))))));
    e * std::f64::consts::LN_2 + 2.0 * s * series
}

/// `ceil(m.ln() / ln_gamma)`, by hand (without SSE4.1 `f64::ceil` is a libm call): it agrees
/// with `y.ceil() as i64` for every y, since past 2^53 doubles are integers already, and both
/// saturate past the range of i64.
#[inline]
pub(crate) fn exact_key(magnitude: f64, ln_gamma: f64) -> i64 {
    let y = magnitude.ln() / ln_gamma;
    let t = y as i64;
    if (t as f64) < y {
        t.saturating_add(1)
    } else {
        t
    }
}

/// [`exact_key`] of each `|values[i]|` into `keys[i]` where `decided[i]`; elsewhere (the
/// quotient within the logarithm's accuracy of an integer, a subnormal, zero or non-finite
/// value, |quotient| >= 1e15) `decided[i]` is false and the caller computes it exactly.
#[inline(always)]
#[allow(
    clippy::manual_range_contains,
    reason = "a non-short-circuit & keeps the loop branch-free"
)]
fn approximate_keys(values: &[f64], ln_gamma: f64, keys: &mut [i64], decided: &mut [bool]) {
    const MIN_POSITIVE: f64 = f64::MIN_POSITIVE;
    let margin = LN_MARGIN / ln_gamma.abs();
    for ((&x, key), ok) in values.iter().zip(keys.iter_mut()).zip(decided.iter_mut()) {
        let m = x.abs();
        let y = approximate_ln(m) / ln_gamma;
        let shifted = y + ROUNDER;
        let nearest = shifted - ROUNDER;
        // the quotient rounds within 4 ulps of |y| more than ln m / ln_gamma does
        let clear = (y - nearest).abs() > margin + y.abs() * 1e-15;
        *ok = clear & (m >= MIN_POSITIVE) & (m <= f64::MAX) & (y.abs() < 1.0e15);
        let rounded = shifted.to_bits() as i64 - ROUNDER.to_bits() as i64;
        *key = rounded + i64::from(y > nearest);
    }
}

/// [`approximate_keys`] compiled for AVX2 where the processor has it (no FMA: both builds
/// round alike, and the keys are exact either way).
pub(crate) fn keys_of(values: &[f64], ln_gamma: f64, keys: &mut [i64], decided: &mut [bool]) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn keys_avx2(values: &[f64], ln_gamma: f64, keys: &mut [i64], decided: &mut [bool]) {
            approximate_keys(values, ln_gamma, keys, decided)
        }
        if crate::simd::has_avx2() {
            // SAFETY: the processor supports AVX2 (checked just above).
            return unsafe { keys_avx2(values, ln_gamma, keys, decided) };
        }
    }
    approximate_keys(values, ln_gamma, keys, decided)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_approximate_logarithm_is_within_its_margin_everywhere() {
        let mut u = crate::sampling::test_uniforms(3);
        let mut worst = 0.0f64;
        for _ in 0..200_000 {
            // log-uniform over the normal doubles
            let m = 2f64.powf(-1021.0 + 2044.0 * u()) * (1.0 + u());
            worst = worst.max((approximate_ln(m) - m.ln()).abs());
        }
        for m in [
            f64::MIN_POSITIVE,
            f64::MAX,
            1.0,
            2f64.sqrt(),
            0.5f64.sqrt(),
            1.0 - 1e-16,
        ] {
            worst = worst.max((approximate_ln(m) - m.ln()).abs());
        }
        assert!(worst < LN_MARGIN / 20.0, "{worst:e}");
    }

    /// Every key as `f64::ln` gives it, for three accuracies: at random, and just past the
    /// margin on either side of the bin edges gamma^k, where the approximate quotient is
    /// closest to an integer and still decides; the edges themselves and the doubles next to
    /// them take the exact path.
    #[test]
    fn keys_are_those_of_the_exact_logarithm() {
        let mut u = crate::sampling::test_uniforms(7);
        for alpha in [0.005f64, 0.01, 1e-4] {
            let ln_gamma = ((1.0 + alpha) / (1.0 - alpha)).ln();
            let mut values: Vec<f64> = (0..100_000)
                .map(|_| (u() - 0.5) * 10f64.powf(40.0 * u() - 20.0))
                .collect();
            let (mut near_edges, mut past_margin) = (Vec::new(), Vec::new());
            for k in (-4000i32..4000).step_by(7) {
                let edge = (k as f64 * ln_gamma).exp();
                let mut m = edge;
                for _ in 0..8 {
                    m = m.next_down();
                }
                for _ in 0..16 {
                    near_edges.extend([m, -m]);
                    m = m.next_up();
                }
                for j in [1.5, 2.0, 4.0, -1.5, -2.0, -4.0] {
                    // |y - k| = j margin: decided, and the closest a decided quotient comes
                    past_margin.push(edge * (j * LN_MARGIN * (1.0 + 1e-3 * k.abs() as f64)).exp());
                }
            }
            let n_random = values.len();
            let n_near = near_edges.len();
            values.extend(&near_edges);
            values.extend(&past_margin);
            let mut keys = vec![0; values.len()];
            let mut decided = vec![false; values.len()];
            keys_of(&values, ln_gamma, &mut keys, &mut decided);
            for ((&x, &k), &d) in values.iter().zip(&keys).zip(&decided) {
                if d {
                    assert_eq!(k, exact_key(x.abs(), ln_gamma), "{x:e} at alpha {alpha}");
                }
            }
            let undecided = |r: std::ops::Range<usize>| decided[r].iter().filter(|d| !**d).count();
            assert!(undecided(0..n_random) <= 2, "alpha {alpha}");
            assert_eq!(
                undecided(n_random..n_random + n_near),
                n_near,
                "alpha {alpha}"
            );
            assert_eq!(
                undecided(n_random + n_near..values.len()),
                0,
                "alpha {alpha}"
            );
        }
    }

    #[test]
    fn special_values_are_left_to_the_caller() {
        let values = [
            0.0,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            -f64::INFINITY,
            1e-310,
            3.0,
        ];
        let mut keys = [0; 7];
        let mut decided = [true; 7];
        keys_of(&values, 0.01, &mut keys, &mut decided);
        assert_eq!(decided, [false, false, false, false, false, false, true]);
        assert_eq!(keys[6], exact_key(3.0, 0.01));
    }
}
