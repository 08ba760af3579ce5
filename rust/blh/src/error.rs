//! One error type for the whole crate, with structured fields so that callers (and the
//! Python bindings) can tell a bad argument from a numerical failure without parsing text.

use thiserror::Error;

/// Everything that can go wrong in `blh`. Each variant names what failed and, for bad
/// arguments, the allowed range, so the message alone tells a user what to change.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum BlhError {
    /// A scalar argument outside its allowed range (or not finite).
    #[error("invalid {name} = {value:?}: must be {allowed}")]
    InvalidParameter {
        /// the argument
        name: &'static str,
        /// the value given
        value: f64,
        /// the allowed range, in words
        allowed: &'static str,
    },
    /// An array or structured argument that cannot be used as given.
    #[error("invalid {name}: {reason}")]
    InvalidInput {
        /// the argument
        name: &'static str,
        /// what is wrong with it
        reason: String,
    },
    /// A sampled load asked for a time outside its record.
    #[error(
        "load does not cover the simulated span: the record spans [{start:?}, {end:?}] s but the simulation needs [0, {needed:?}] s"
    )]
    LoadCoverage {
        /// first time of the record \[s\]
        start: f64,
        /// last time of the record \[s\]
        end: f64,
        /// the end of the simulated span \[s\]
        needed: f64,
    },
    /// The restoring-force design matrix has lower rank than the number of coefficients.
    #[error(
        "rank-deficient design: rank {rank} < {n_coef} coefficients (the record does not excite every basis function; accept a minimum-norm solution with rank_deficient=\"min_norm\", in Rust RankPolicy::MinNorm)"
    )]
    RankDeficient {
        /// numerical rank of the design
        rank: usize,
        /// number of coefficients
        n_coef: usize,
    },
    /// Fewer distinct points than coefficients.
    #[error("too few points for the fit: {n_points} (distinct) points for {n_coef} coefficients (need at least {})", n_coef + 1)]
    TooFewPoints {
        /// distinct points of the record
        n_points: usize,
        /// number of coefficients
        n_coef: usize,
    },
    /// A state whose range over the record is zero cannot be normalized.
    #[error(
        "zero range of {name} over the record (from {value:?}): the record does not move in {name} by a normal double, so it cannot be normalized to [-1, 1]"
    )]
    ZeroRange {
        /// the state ("x" or "v")
        name: &'static str,
        /// its constant value
        value: f64,
    },
    /// Denormalizing a high-order fit would amplify rounding beyond use.
    #[error(
        "denormalization of orders {order_x} x {order_v} amplifies rounding by {amplification:.3e} (limit {limit:.1e}); use the Chebyshev or normalized form"
    )]
    Denormalization {
        /// order in x
        order_x: usize,
        /// order in v
        order_v: usize,
        /// the rounding amplification of the transform
        amplification: f64,
        /// the largest accepted amplification
        limit: f64,
    },
    /// The integrator hit its step budget (a guard against runaway work).
    #[error(
        "step limit of {limit} internal steps reached at t = {t} s (raise IntegratorOptions.max_steps, or use fewer substeps)"
    )]
    StepLimit {
        /// the step budget
        limit: usize,
        /// where it ran out \[s\]
        t: f64,
    },
    /// The integrator hit its event budget (a guard against event chatter).
    #[error(
        "event limit of {limit} regime switches reached at t = {t} s (raise IntegratorOptions.max_events)"
    )]
    EventLimit {
        /// the event budget
        limit: usize,
        /// where it ran out \[s\]
        t: f64,
    },
    /// The response left the allowed region or became non-finite.
    #[error("response diverged at t = {t} s: {reason}")]
    Diverged {
        /// when \[s\]
        t: f64,
        /// what left the allowed region
        reason: String,
    },
    /// Rejection sampling would need too many draws.
    #[error(
        "rejection sampling of {name}: acceptance probability {acceptance:.3e} is below {minimum:.1e}; use the inverse-CDF method"
    )]
    AcceptanceTooLow {
        /// the parameter sampled
        name: &'static str,
        /// the probability of a draw inside the truncation
        acceptance: f64,
        /// the smallest accepted probability
        minimum: f64,
    },
    /// A request whose memory would be absurd, refused before allocating; `name` is the
    /// argument that sizes it, `hint` what to change.
    #[error(
        "invalid {name}: {what} would need {amount}, more than the limit of {limit_gib:.1} GiB; {hint}"
    )]
    MemoryLimit {
        /// the argument that sizes the request
        name: &'static str,
        /// what would be allocated
        what: &'static str,
        /// bytes, rounded down to u128::MAX
        bytes: u128,
        /// the size in words ("12.5 GiB")
        amount: String,
        /// the limit \[GiB\]
        limit_gib: f64,
        /// what the caller can change
        hint: &'static str,
    },
    /// The caller asked to stop.
    #[error("cancelled")]
    Cancelled,
    /// A bug: a panic caught at the crate boundary.
    #[error("internal error (please report): {0}")]
    Internal(String),
}

impl BlhError {
    /// True for errors caused by the caller's arguments (mapped to `ValueError` in Python).
    pub fn is_argument_error(&self) -> bool {
        matches!(
            self,
            Self::InvalidParameter { .. }
                | Self::InvalidInput { .. }
                | Self::LoadCoverage { .. }
                | Self::MemoryLimit { .. }
        )
    }

    /// Short machine-readable name of the variant (used for per-sample statuses).
    pub fn kind(&self) -> &'static str {
        match self {
            Self::InvalidParameter { .. } => "invalid_parameter",
            Self::InvalidInput { .. } => "invalid_input",
            Self::LoadCoverage { .. } => "load_coverage",
            Self::RankDeficient { .. } => "rank_deficient",
            Self::TooFewPoints { .. } => "too_few_points",
            Self::ZeroRange { .. } => "zero_range",
            Self::Denormalization { .. } => "denormalization",
            Self::StepLimit { .. } => "step_limit",
            Self::EventLimit { .. } => "event_limit",
            Self::Diverged { .. } => "diverged",
            Self::AcceptanceTooLow { .. } => "acceptance_too_low",
            Self::MemoryLimit { .. } => "memory_limit",
            Self::Cancelled => "cancelled",
            Self::Internal(_) => "internal",
        }
    }
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, BlhError>;

/// Checks that `value` is finite and satisfies `ok`; otherwise names the parameter and range.
pub(crate) fn check(
    name: &'static str,
    value: f64,
    ok: impl FnOnce(f64) -> bool,
    allowed: &'static str,
) -> Result<f64> {
    if value.is_finite() && ok(value) {
        Ok(value)
    } else {
        Err(BlhError::InvalidParameter {
            name,
            value,
            allowed,
        })
    }
}

pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64> {
    check(name, value, |v| v > 0.0, "finite and > 0")
}

pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64> {
    check(name, value, |v| v >= 0.0, "finite and >= 0")
}

pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64> {
    check(name, value, |_| true, "finite")
}

/// Whether every value is finite (x * 0 is NaN exactly for infinities and NaN).
pub(crate) fn all_finite(a: &[f64]) -> bool {
    let mut acc = [0.0f64; 4];
    let chunks = a.chunks_exact(4);
    let tail = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            acc[k] += c[k] * 0.0;
        }
    }
    for &x in tail {
        acc[0] += x * 0.0;
    }
    (acc[0] + acc[1] + acc[2] + acc[3]) == 0.0
}

/// The refusal of a request of `bytes` [B] over `limit` [B] sized by the argument `name`,
/// made before allocating.
pub(crate) fn memory_limit(
    name: &'static str,
    what: &'static str,
    bytes: f64,
    limit: f64,
    hint: &'static str,
) -> BlhError {
    let gib = |b: f64| b / (1u64 << 30) as f64;
    let amount = if !gib(bytes).is_finite() {
        "more memory than a double can count".to_string()
    } else if gib(bytes) < 1e12 {
        format!("{:.1} GiB", gib(bytes))
    } else {
        format!("{:.1e} GiB", gib(bytes))
    };
    BlhError::MemoryLimit {
        name,
        what,
        bytes: bytes as u128,
        amount,
        limit_gib: gib(limit),
        hint,
    }
}
