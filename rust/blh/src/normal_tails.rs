//! The standard normal distribution in log space: `ln Phi(x)`, its inverse, and the
//! quantiles of a truncated standard normal, with their relative accuracy kept in far
//! tails (a normal truncated to [-40, -38] has a mass of 1e-316).
//!
//! The polynomial-chaos germs are resampled with these quantiles. The Monte Carlo
//! parameter draws use [`crate::sampling::truncated_standard_quantile`] instead, and keep
//! their bits.

use crate::error::{BlhError, Result};
use crate::sampling::{normal_cdf, normal_quantile, normal_sf};

/// ln(sqrt(2 pi)).
const LN_SQRT_2PI: f64 = 0.918_938_533_204_672_8;

/// Below this, `ln Phi(x)` comes from its asymptotic series (at x = -20 its 12 terms are
/// exact to 2e-20); above, from `erfc`, which keeps its relative accuracy there.
const SERIES_BELOW: f64 = -20.0;

/// `ln Phi(x)` for any x, within a few ulp: `ln(1 - Q(x))` above 0 (so that the digits of
/// the small upper tail Q are kept), `ln Phi(x)` from `erfc` down to -20, the asymptotic
/// series
/// `-x^2/2 - ln(-x) - ln sqrt(2 pi) + ln(1 - 1/x^2 + 3/x^4 - ...)` below.
pub fn log_normal_cdf(x: f64) -> f64 {
    if x > 0.0 {
        libm::log1p(-normal_sf(x))
    } else if x > SERIES_BELOW {
        libm::log(normal_cdf(x))
    } else if x == f64::NEG_INFINITY {
        f64::NEG_INFINITY
    } else {
        let r = 1.0 / (x * x);
        let (mut term, mut sum) = (1.0, 0.0);
        for k in 1..=12 {
            term *= -f64::from(2 * k - 1) * r;
            sum += term;
        }
        -0.5 * x * x - libm::log(-x) - LN_SQRT_2PI + libm::log1p(sum)
    }
}

/// The x with `ln Phi(x) = y`, for `y <= 0` (NaN above 0 or for NaN; -inf at -inf,
/// +inf at 0): a start from [`normal_quantile`] (or, where `exp(y)` underflows, from the
/// leading terms of the series), then Newton's steps on `ln Phi`, whose slope
/// `phi(x) / Phi(x)` is computed in log space too.
pub fn inverse_log_normal_cdf(y: f64) -> f64 {
    if y.is_nan() || y > 0.0 {
        return f64::NAN;
    }
    if y == 0.0 {
        return f64::INFINITY;
    }
    if y == f64::NEG_INFINITY {
        return f64::NEG_INFINITY;
    }
    let mut x = if y > -0.693 {
        // Phi(x) > 1/2: the upper tail 1 - Phi = -expm1(y) keeps its digits
        -normal_quantile(-libm::expm1(y))
    } else if y > -700.0 {
        normal_quantile(libm::exp(y))
    } else {
        // -x^2/2 - ln(-x) - ln sqrt(2 pi) = y, to leading order
        let t = -2.0 * y - 2.0 * LN_SQRT_2PI;
        -libm::sqrt(t - libm::log(t))
    };
    for _ in 0..NEWTON_STEPS {
        let log_cdf = log_normal_cdf(x);
        let residual = log_cdf - y;
        if residual == 0.0 {
            break;
        }
        // d ln Phi / dx = phi / Phi
        let slope = libm::exp(-0.5 * x * x - LN_SQRT_2PI - log_cdf);
        let step = residual / slope;
        x -= step;
        if step.abs() <= f64::EPSILON * x.abs() {
            break;
        }
    }
    x
}

/// Newton's steps of [`inverse_log_normal_cdf`] at most: the start is within 1e-9
/// relative (from `normal_quantile`) or 1e-3 (from the series), and each step doubles
/// the digits.
const NEWTON_STEPS: usize = 6;

/// `ln(e^p - e^q)` for `p >= q`.
fn log_sub_exp(p: f64, q: f64) -> f64 {
    if q == f64::NEG_INFINITY {
        p
    } else {
        p + libm::log1p(-libm::exp(q - p))
    }
}

/// `ln(e^p + e^q)`.
fn log_add_exp(p: f64, q: f64) -> f64 {
    let (hi, lo) = if p >= q { (p, q) } else { (q, p) };
    if lo == f64::NEG_INFINITY {
        hi
    } else {
        hi + libm::log1p(libm::exp(lo - hi))
    }
}

/// `ln(Phi(b) - Phi(a))`, from the tail on the far side of zero when [a, b] lies in
/// one half, and as `ln(1 - Phi(a) - Q(b))` when it holds zero.
pub fn log_truncated_mass(a: f64, b: f64) -> f64 {
    if b <= 0.0 {
        log_sub_exp(log_normal_cdf(b), log_normal_cdf(a))
    } else if a > 0.0 {
        log_sub_exp(log_normal_cdf(-a), log_normal_cdf(-b))
    } else {
        libm::log1p(-normal_cdf(a) - normal_sf(b))
    }
}

/// The quantile at probability `q` of the standard normal truncated to `[a, b]`, in log
/// space from the tail the quantile lies in, so that both far tails keep their accuracy:
/// `ln Phi(x) = ln(Phi(a) + q (Phi(b) - Phi(a)))` where that is below ln(1/2), else
/// `ln Q(x) = ln(Q(b) + (1 - q) (Phi(b) - Phi(a)))`. These are the formulas of
/// `scipy.stats.truncnorm.ppf`, which picks the tail by the sign of `a` alone and so loses
/// digits at the top of a support that starts below 0 (at `q = 1 - 1e-10` on
/// [-1.98, inf]: 5e-10 relative, against 1e-16 here). Kept inside [a, b]; `a` at `q = 0`
/// and `b` at `q = 1`, as scipy gives them.
///
/// # Errors
/// `a` or `b` NaN, `a >= b`, or a `q` outside [0, 1] (the first named).
pub fn truncated_normal_quantiles(q: &[f64], a: f64, b: f64) -> Result<Vec<f64>> {
    if !(a < b) {
        return Err(BlhError::InvalidInput {
            name: "bounds",
            reason: format!("the lower bound {a:?} must be below the upper bound {b:?}"),
        });
    }
    if let Some(i) = q.iter().position(|u| !(0.0..=1.0).contains(u)) {
        return Err(BlhError::InvalidInput {
            name: "q",
            reason: format!("{:?} at index {i} is not a probability in [0, 1]", q[i]),
        });
    }
    let log_mass = log_truncated_mass(a, b);
    let (log_cdf_a, log_sf_b) = (log_normal_cdf(a), log_normal_cdf(-b));
    let quantile = |u: f64| {
        if u == 0.0 {
            return a;
        }
        if u == 1.0 {
            return b;
        }
        // ln Phi(x) from below: only a support that starts below 0 has a lower half
        let lower = (a < 0.0).then(|| log_add_exp(log_cdf_a, libm::log(u) + log_mass));
        let x = match lower {
            Some(lower) if lower <= -std::f64::consts::LN_2 => inverse_log_normal_cdf(lower),
            _ => -inverse_log_normal_cdf(log_add_exp(log_sf_b, libm::log1p(-u) + log_mass)),
        };
        x.clamp(a, b)
    };
    Ok(q.iter().map(|&u| quantile(u)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn log_cdf_is_continuous_across_its_branches() {
        for x0 in [0.0, SERIES_BELOW] {
            // the slope phi / Phi is at most 20.05 there: two evaluations 2e-9 apart
            let (below, above) = (log_normal_cdf(x0 - 1e-9), log_normal_cdf(x0 + 1e-9));
            assert!(
                rel(below, above) < 1e-7 && below < above,
                "{x0}: {below} {above}"
            );
        }
        // a value known in closed form: Phi(0) = 1/2
        assert_eq!(log_normal_cdf(0.0), -std::f64::consts::LN_2);
        assert_eq!(log_normal_cdf(f64::INFINITY), 0.0);
        assert_eq!(log_normal_cdf(f64::NEG_INFINITY), f64::NEG_INFINITY);
    }

    /// Values from mpmath at 40 digits (`log(ncdf(x))`, `findroot` on `ncdf`).
    #[test]
    fn values_match_forty_digit_arithmetic() {
        for (x, want) in [
            (-40.0, -804.608_442_013_753_8),
            (-20.5, -214.066_728_963_263_8),
            (-5.0, -15.064_998_393_988_726),
            (0.5, -0.368_946_415_288_656_4),
            (7.0, -1.279_812_543_886_654e-12),
        ] {
            assert!(rel(log_normal_cdf(x), want) < 4e-16, "ln Phi({x})");
        }
        let inv = |p: f64| inverse_log_normal_cdf(libm::log(p));
        assert!(rel(inv(0.975), 1.959_963_984_540_054_2) < 4e-16);
        assert!(rel(inv(1e-300), -37.047_096_299_361_2) < 4e-16);
        let mid = truncated_normal_quantiles(&[0.5], -40.0, -38.0).unwrap()[0];
        assert!(rel(mid, -38.018_223_745_586_28) < 4e-16);
        // the top of a support that starts below zero, from the upper tail
        let top =
            truncated_normal_quantiles(&[1.0 - 2f64.powi(-34)], -1.98, f64::INFINITY).unwrap();
        assert!(rel(top[0], 6.447_595_441_319_654) < 4e-16, "{}", top[0]);
    }

    #[test]
    fn inverse_log_cdf_inverts_over_the_whole_range() {
        let mut worst: f64 = 0.0;
        for i in 0..4000 {
            let x = -1000.0 + 0.2627 * f64::from(i) + 1e-3; // -1000 .. 50, no zero
            let y = log_normal_cdf(x);
            if y == 0.0 {
                continue; // Phi rounds to 1: no inverse
            }
            let back = inverse_log_normal_cdf(y);
            worst = worst.max(rel(back, x));
        }
        assert!(worst < 1e-14, "worst relative error {worst:e}");
        assert_eq!(inverse_log_normal_cdf(-std::f64::consts::LN_2), 0.0);
        assert!(inverse_log_normal_cdf(0.1).is_nan() && inverse_log_normal_cdf(f64::NAN).is_nan());
    }

    #[test]
    fn truncated_quantiles_stay_in_the_bounds_and_invert_the_mass() {
        for (a, b) in [
            (-1.98, f64::INFINITY),
            (-40.0, -38.0),
            (38.0, 40.0),
            (-3.0, 2.0),
            (-1.0, 0.5),
        ] {
            let q: Vec<f64> = (0..=100).map(|i| f64::from(i) / 100.0).collect();
            let x = truncated_normal_quantiles(&q, a, b).unwrap();
            assert_eq!(x[0], a);
            assert!(
                x.windows(2).all(|w| w[0] <= w[1]),
                "not increasing on [{a}, {b}]"
            );
            assert!(x.iter().all(|v| (a..=b).contains(v)));
            assert_eq!(x[100], b);
            // the mass below x[i] is q[i] of the whole, in log space (to the accuracy of
            // this check: near a far-tail bound it subtracts logs of about -726)
            let total = log_truncated_mass(a, b);
            for (&u, &v) in q.iter().zip(&x).skip(1).take(99) {
                let below = log_truncated_mass(a, v) - total;
                assert!(
                    (below - libm::log(u)).abs() < 1e-9,
                    "[{a}, {b}] q {u}: {below}"
                );
            }
        }
    }

    #[test]
    fn bad_bounds_and_probabilities_are_named() {
        for (q, a, b, name) in [
            (0.5, 1.0, 1.0, "bounds"),
            (0.5, f64::NAN, 1.0, "bounds"),
            (1.5, -1.0, 1.0, "q"),
            (f64::NAN, -1.0, 1.0, "q"),
        ] {
            let err = truncated_normal_quantiles(&[q], a, b).unwrap_err();
            assert!(
                matches!(err, BlhError::InvalidInput { name: n, .. } if n == name),
                "{err}"
            );
        }
    }
}
