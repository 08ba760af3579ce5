//! Random parameters with the reproducibility contract of docs/theory/sampling.md: every draw comes from
//! a ChaCha8 stream keyed by (seed, parameter name) and positioned by the sample index,
//! so sample i gets the same value whatever the thread count, chunking or machine, and a
//! parameter gets the same draws in every case that randomizes it.
//!
//! Uniforms are formed from the raw 64-bit output here (not through `rand`'s
//! distributions) and normals by inverse CDF, so the values depend only on ChaCha8 and
//! on `libm`'s `erfc`.

use crate::error::{BlhError, Result, check, finite, non_negative};
use rand::rngs::ChaCha8Rng;
use rand::{Rng, SeedableRng};

/// Name of the random-number algorithm, for provenance.
pub const RNG_ALGORITHM: &str = "ChaCha8 (rand 0.10 / chacha20), key = SplitMix64(seed xor FNV-1a(parameter name)), stream = sample index; uniforms (k + 0.5) 2^-53 from the top 53 bits; normals by inverse CDF";

/// Random stream of one parameter for one sample.
pub fn stream(seed: u64, name: &str, sample: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    let mut state = seed ^ fnv1a(name);
    for chunk in key.chunks_exact_mut(8) {
        chunk.copy_from_slice(&splitmix64(&mut state).to_le_bytes());
    }
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(sample);
    rng
}

/// A uniform in the open interval (0, 1).
#[inline]
pub fn open_uniform(rng: &mut ChaCha8Rng) -> f64 {
    ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
}

/// Uniforms in (0, 1) from the crate's own streams, for tests that need arbitrary data.
#[cfg(test)]
pub(crate) fn test_uniforms(seed: u64) -> impl FnMut() -> f64 {
    let mut rng = stream(seed, "tests", 0);
    move || open_uniform(&mut rng)
}

fn fnv1a(s: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Standard normal CDF Phi(x).
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

/// Standard normal upper tail Q(x) = 1 - Phi(x), accurate for large x.
pub fn normal_sf(x: f64) -> f64 {
    0.5 * libm::erfc(x / std::f64::consts::SQRT_2)
}

/// Standard normal density.
pub fn normal_pdf(x: f64) -> f64 {
    (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// Inverse of the standard normal CDF for p in (0, 1): Acklam's rational approximation
/// refined by two Halley steps on `erfc` (close to full double precision).
pub fn normal_quantile(p: f64) -> f64 {
    if p <= 0.0 {
        return f64::NEG_INFINITY;
    }
    if p >= 1.0 {
        return f64::INFINITY;
    }
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let p_low = 0.02425;
    let mut x = if p < p_low {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - p_low {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        -(((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    for _ in 0..2 {
        // Halley step on Phi(x) - p, using the tail that is accurate at x
        let e = if x < 0.0 {
            normal_cdf(x) - p
        } else {
            (1.0 - p) - normal_sf(x)
        };
        let u = e * (2.0 * std::f64::consts::PI).sqrt() * (0.5 * x * x).exp();
        x -= u / (1.0 + 0.5 * x * u);
    }
    x
}

/// How a truncated normal is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TruncationMethod {
    /// inverse CDF of the truncated normal: one uniform per draw, exact, never hangs
    InverseCdf,
    /// the paper's method: redraw until inside the bounds (guarded acceptance rate)
    Rejection,
}

impl crate::names::Named for TruncationMethod {
    const ARGUMENT: &'static str = "method";
    const NAMES: &'static [(&'static str, Self)] = &[
        ("inverse_cdf", Self::InverseCdf),
        ("rejection", Self::Rejection),
    ];
}

/// Smallest acceptance probability rejection sampling accepts.
pub const MIN_ACCEPTANCE: f64 = 1e-6;

/// Distribution of one random parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    /// Gaussian N(mean, std^2) restricted to [lower, upper] (either may be infinite).
    TruncatedNormal {
        /// mean of the untruncated normal
        mean: f64,
        /// its standard deviation
        std: f64,
        /// lower truncation (may be -inf)
        lower: f64,
        /// upper truncation (may be +inf)
        upper: f64,
        /// how draws are made
        method: TruncationMethod,
    },
    /// Uniform on [low, high].
    Uniform {
        /// lower end
        low: f64,
        /// upper end
        high: f64,
    },
    /// Lognormal with the given median and log-standard deviation.
    LogNormal {
        /// median (exp of the log-mean)
        median: f64,
        /// standard deviation of the log
        sigma_log: f64,
    },
}

impl Distribution {
    /// The paper's law: Gaussian with the given mean and coefficient of variation,
    /// truncated below at `lower_fraction` x mean (paper: CV 0.5, 1 %).
    pub fn paper(
        mean: f64,
        cv: f64,
        lower_fraction: f64,
        method: TruncationMethod,
    ) -> Result<Self> {
        let d = Self::TruncatedNormal {
            mean,
            std: cv * mean.abs(),
            lower: lower_fraction * mean,
            upper: f64::INFINITY,
            method,
        };
        d.validate()?;
        Ok(d)
    }

    /// Checks the law's parameters.
    ///
    /// # Errors
    /// [`BlhError::InvalidParameter`] naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        match *self {
            Self::TruncatedNormal {
                mean,
                std,
                lower,
                upper,
                method,
            } => {
                finite("mean", mean)?;
                check("std", std, |s| s > 0.0, "finite and > 0")?;
                if lower.is_nan() || upper.is_nan() || !(lower < upper) {
                    return Err(BlhError::InvalidParameter {
                        name: "lower",
                        value: lower,
                        allowed: "a number (or -inf) strictly below upper",
                    });
                }
                let (a, b) = ((lower - mean) / std, (upper - mean) / std);
                let mass = truncated_mass(a, b);
                if !(mass > 0.0) {
                    return Err(BlhError::InvalidParameter {
                        name: "lower",
                        value: lower,
                        allowed: "a bound leaving positive probability between lower and upper",
                    });
                }
                if method == TruncationMethod::Rejection && mass < MIN_ACCEPTANCE {
                    return Err(BlhError::AcceptanceTooLow {
                        name: "truncated normal",
                        acceptance: mass,
                        minimum: MIN_ACCEPTANCE,
                    });
                }
            }
            Self::Uniform { low, high } => {
                finite("low", low)?;
                finite("high", high)?;
                if !(low < high) {
                    return Err(BlhError::InvalidParameter {
                        name: "high",
                        value: high,
                        allowed: "finite and > low",
                    });
                }
            }
            Self::LogNormal { median, sigma_log } => {
                check("median", median, |m| m > 0.0, "finite and > 0")?;
                non_negative("sigma_log", sigma_log)?;
                // the moments exist as doubles: exp(sigma^2) and median exp(sigma^2 / 2)
                let s2 = sigma_log * sigma_log;
                let std = median * (0.5 * s2).exp() * (s2.exp() - 1.0).sqrt();
                if !std.is_finite() {
                    return Err(BlhError::InvalidParameter {
                        name: "sigma_log",
                        value: sigma_log,
                        allowed: "small enough that the mean and std are finite (median exp(sigma_log^2) < 1.8e308)",
                    });
                }
            }
        }
        Ok(())
    }

    /// One draw from `rng` (consumes one uniform, or several for rejection).
    pub fn sample(&self, rng: &mut ChaCha8Rng) -> Result<f64> {
        Ok(match *self {
            Self::TruncatedNormal {
                mean,
                std,
                lower,
                upper,
                method,
            } => {
                let (a, b) = ((lower - mean) / std, (upper - mean) / std);
                match method {
                    TruncationMethod::InverseCdf => {
                        mean + std * truncated_standard_quantile(a, b, open_uniform(rng))
                    }
                    TruncationMethod::Rejection => {
                        let acceptance = truncated_mass(a, b);
                        // P(more than this many rejections) < exp(-60): never hit in practice
                        let max_draws = (60.0 / acceptance).ceil() as u64 + 10;
                        let mut accepted = None;
                        for _ in 0..max_draws {
                            let xi = normal_quantile(open_uniform(rng));
                            if xi >= a && xi <= b {
                                accepted = Some(mean + std * xi);
                                break;
                            }
                        }
                        accepted.ok_or(BlhError::AcceptanceTooLow {
                            name: "truncated normal",
                            acceptance,
                            minimum: MIN_ACCEPTANCE,
                        })?
                    }
                }
            }
            Self::Uniform { low, high } => low + (high - low) * open_uniform(rng),
            Self::LogNormal { median, sigma_log } => {
                median * (sigma_log * normal_quantile(open_uniform(rng))).exp()
            }
        })
    }

    /// Exact mean and standard deviation of the distribution.
    pub fn moments(&self) -> (f64, f64) {
        match *self {
            Self::TruncatedNormal {
                mean,
                std,
                lower,
                upper,
                ..
            } => {
                let (m, s) = truncated_standard_moments((lower - mean) / std, (upper - mean) / std);
                (mean + std * m, std * s)
            }
            Self::Uniform { low, high } => (0.5 * (low + high), (high - low) / 12f64.sqrt()),
            Self::LogNormal { median, sigma_log } => {
                let s2 = sigma_log * sigma_log;
                let m = median * (0.5 * s2).exp();
                (m, m * (s2.exp() - 1.0).sqrt())
            }
        }
    }
}

/// Probability mass of the standard normal in [a, b].
pub fn truncated_mass(a: f64, b: f64) -> f64 {
    if a > 0.0 {
        normal_sf(a) - normal_sf(b)
    } else {
        normal_cdf(b) - normal_cdf(a)
    }
}

/// Quantile of the standard normal truncated to [a, b] at probability u in (0, 1),
/// computed from the tail where it is accurate.
pub fn truncated_standard_quantile(a: f64, b: f64, u: f64) -> f64 {
    let x = if a > 0.0 {
        // right tail: work with upper-tail probabilities
        let (qa, qb) = (normal_sf(a), normal_sf(b));
        -normal_quantile(qa - u * (qa - qb))
    } else {
        let (pa, pb) = (normal_cdf(a), normal_cdf(b));
        let p = pa + u * (pb - pa);
        if p > 0.5 {
            // upper half: the complement is the accurate quantity
            let (qa, qb) = (normal_sf(a), normal_sf(b));
            -normal_quantile(qb + (1.0 - u) * (qa - qb))
        } else {
            normal_quantile(p)
        }
    };
    x.clamp(a, b)
}

/// Mean and standard deviation of the standard normal truncated to [a, b].
pub fn truncated_standard_moments(a: f64, b: f64) -> (f64, f64) {
    let z = truncated_mass(a, b);
    let (pa, pb) = (normal_pdf(a), normal_pdf(b));
    let apa = if a.is_finite() { a * pa } else { 0.0 };
    let bpb = if b.is_finite() { b * pb } else { 0.0 };
    let mean = (pa - pb) / z;
    let var = 1.0 + (apa - bpb) / z - mean * mean;
    (mean, var.max(0.0).sqrt())
}
