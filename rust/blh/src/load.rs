//! External loads f(t) \[N\] (docs/theory/model.md), behind one trait that new loads plug into.

use crate::error::{BlhError, Result, finite, non_negative, positive};
use crate::params::K0;
use std::f64::consts::PI;
use std::fmt::Debug;
use std::sync::Arc;

/// A deterministic force history f(t) \[N\].
///
/// The integrator evaluates `force` at arbitrary times inside `[0, duration]`, stops its
/// steps at every `breakpoints()` time (where f is not smooth, e.g. the knots of a
/// sampled record) so the integration order is kept, and refuses to run beyond `span()`.
///
/// # Examples
/// ```
/// use blh::*;
/// use std::sync::Arc;
/// let sweep = SweptSine::paper(SweepPhase::Paper); // the paper's swept sine [N]
/// let harmonic = Harmonic::new(0.5, 2.0 * std::f64::consts::PI, 0.0)?;
/// // a record, piecewise linear between its samples; its knots are breakpoints
/// let record = SampledForce::new(vec![0.0, 0.5, 1.0], vec![0.0, 1.0, 0.0])?;
/// assert_eq!(record.force(0.25), 0.5);
/// assert_eq!(record.breakpoints(), &[0.0, 0.5, 1.0]);
/// // a ground acceleration a_g [m/s^2] acting on a 2 kg oscillator: f = -m a_g
/// let ground = BaseExcitation::new(2.0, Arc::new(harmonic.clone()))?;
/// assert_eq!(ground.force(0.25), -2.0 * harmonic.force(0.25));
/// assert!(sweep.force(1.0).abs() <= 0.02 * K0);
/// # Ok::<(), BlhError>(())
/// ```
pub trait Load: Debug + Send + Sync {
    /// f(t) \[N\].
    fn force(&self, t: f64) -> f64;
    /// Times where f or its derivatives jump, sorted ascending (default: none).
    fn breakpoints(&self) -> &[f64] {
        &[]
    }
    /// Interval [start, end] of times where `force` is defined (default: all t).
    fn span(&self) -> (f64, f64) {
        (f64::NEG_INFINITY, f64::INFINITY)
    }
    /// Checks that the load covers the simulated interval [0, duration].
    fn check_covers(&self, duration: f64) -> Result<()> {
        let (start, end) = self.span();
        // A record ending within rounding of the duration still covers it.
        let slack = 1e-9 * duration.abs().max(1.0);
        if start > slack || end < duration - slack {
            return Err(BlhError::LoadCoverage {
                start,
                end,
                needed: duration,
            });
        }
        Ok(())
    }
}

/// Largest phase \[rad\] whose sine keeps precision (the spacing of doubles reaches 1 here).
pub const PHASE_LIMIT: f64 = 4_503_599_627_370_496.0;

/// Phase law of a swept sine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SweepPhase {
    /// Instantaneous frequency linear in t: phi = w_l t + (w_u - w_l) t^2 / (2 T_s).
    Chirp,
    /// "Frequency times time", phi = w(t) t with w(t) = w_l + (w_u - w_l) t / T_s. Its
    /// instantaneous frequency rises twice as fast; it reproduces the paper's tables.
    Paper,
}

impl crate::names::Named for SweepPhase {
    const ARGUMENT: &'static str = "phase";
    const NAMES: &'static [(&'static str, Self)] =
        &[("chirp", Self::Chirp), ("paper", Self::Paper)];
}

/// Swept sine f(t) = f0 sin(phi(t)), the paper's load (docs/theory/model.md). The phase law is
/// applied as written for every t, also past the sweep period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweptSine {
    /// amplitude f0 \[N\]
    pub amplitude: f64,
    /// starting circular frequency w_lower [rad/s]
    pub omega_start: f64,
    /// circular frequency reached after the sweep period, w_upper [rad/s]
    pub omega_end: f64,
    /// sweep period T_s \[s\]
    pub sweep_period: f64,
    /// the phase law
    pub phase: SweepPhase,
}

impl SweptSine {
    /// A sweep from `omega_lower` to `omega_upper` over `sweep_time`.
    ///
    /// # Errors
    /// [`BlhError::InvalidParameter`] for a non-finite amplitude or non-positive frequencies or time.
    pub fn new(
        amplitude: f64,
        omega_start: f64,
        omega_end: f64,
        sweep_period: f64,
        phase: SweepPhase,
    ) -> Result<Self> {
        finite("amplitude", amplitude)?;
        non_negative("omega_start", omega_start)?;
        non_negative("omega_end", omega_end)?;
        positive("sweep_period", sweep_period)?;
        Ok(Self {
            amplitude,
            omega_start,
            omega_end,
            sweep_period,
            phase,
        })
    }

    /// The paper's sweep: f0 = 0.02 k0, 0.9 w_n to 1.1 w_n over T_s = 10 s, w_n = 2 pi,
    /// with the given phase law (the paper preset uses [`SweepPhase::Paper`]).
    pub fn paper(phase: SweepPhase) -> Self {
        let wn = 2.0 * PI;
        Self {
            amplitude: 0.02 * K0,
            omega_start: 0.9 * wn,
            omega_end: 1.1 * wn,
            sweep_period: 10.0,
            phase,
        }
    }

    /// phi(t) \[rad\].
    #[inline]
    pub fn phase_angle(&self, t: f64) -> f64 {
        let rate = (self.omega_end - self.omega_start) / self.sweep_period;
        match self.phase {
            SweepPhase::Chirp => self.omega_start * t + 0.5 * rate * t * t,
            SweepPhase::Paper => (self.omega_start + rate * t) * t,
        }
    }
}

impl Load for SweptSine {
    /// The sweep covers every t, but its phase must stay a number with precision left
    /// (|phi| <= 2^52 rad) up to the end.
    fn check_covers(&self, duration: f64) -> Result<()> {
        let phi = self.phase_angle(duration);
        if !(phi.abs() <= PHASE_LIMIT) {
            return Err(BlhError::InvalidInput {
                name: "sweep_period",
                reason: format!(
                    "the phase reaches {phi:e} rad by t = {duration}: sin has no precision left past {PHASE_LIMIT:e}; use a longer sweep_period or lower frequencies"
                ),
            });
        }
        Ok(())
    }

    #[inline]
    fn force(&self, t: f64) -> f64 {
        self.amplitude * self.phase_angle(t).sin()
    }
}

/// Harmonic load f(t) = f0 sin(w t + phase).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Harmonic {
    /// amplitude f0 \[N\]
    pub amplitude: f64,
    /// circular frequency w [rad/s]
    pub omega: f64,
    /// phase \[rad\]
    pub phase: f64,
}

impl Harmonic {
    /// amplitude sin(omega t + phase).
    ///
    /// # Errors
    /// [`BlhError::InvalidParameter`] for non-finite values.
    pub fn new(amplitude: f64, omega: f64, phase: f64) -> Result<Self> {
        finite("amplitude", amplitude)?;
        non_negative("omega", omega)?;
        finite("phase", phase)?;
        Ok(Self {
            amplitude,
            omega,
            phase,
        })
    }
}

impl Load for Harmonic {
    #[inline]
    fn force(&self, t: f64) -> f64 {
        self.amplitude * (self.omega * t + self.phase).sin()
    }
}

/// A sampled force record, linearly interpolated between its knots. The integrator stops
/// at every knot, so the piecewise-linear load does not cost integration order.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledForce {
    times: Vec<f64>,
    values: Vec<f64>,
}

impl SampledForce {
    /// `times` \[s\] strictly increasing and finite, `values` \[N\] finite, same length >= 2.
    pub fn new(times: Vec<f64>, values: Vec<f64>) -> Result<Self> {
        if times.len() != values.len() {
            return Err(BlhError::InvalidInput {
                name: "values",
                reason: format!(
                    "length {} differs from the length {} of times",
                    values.len(),
                    times.len()
                ),
            });
        }
        if times.len() < 2 {
            return Err(BlhError::InvalidInput {
                name: "times",
                reason: format!("needs at least 2 samples, got {}", times.len()),
            });
        }
        if let Some(i) = times.iter().position(|t| !t.is_finite()) {
            return Err(BlhError::InvalidInput {
                name: "times",
                reason: format!("must be finite, but times[{i}] = {}", times[i]),
            });
        }
        if let Some(i) = values.iter().position(|f| !f.is_finite()) {
            return Err(BlhError::InvalidInput {
                name: "values",
                reason: format!("must be finite, but values[{i}] = {}", values[i]),
            });
        }
        if let Some(i) = times.windows(2).position(|w| w[1] <= w[0]) {
            return Err(BlhError::InvalidInput {
                name: "times",
                reason: format!(
                    "must be strictly increasing, but times[{}] = {} >= times[{}] = {}",
                    i,
                    times[i],
                    i + 1,
                    times[i + 1]
                ),
            });
        }
        Ok(Self { times, values })
    }

    /// A record sampled at a uniform step `dt` \[s\] starting at t = 0.
    pub fn uniform(dt: f64, values: Vec<f64>) -> Result<Self> {
        positive("dt", dt)?;
        let times = (0..values.len()).map(|i| i as f64 * dt).collect();
        Self::new(times, values)
    }

    /// The record's times \[s\].
    pub fn times(&self) -> &[f64] {
        &self.times
    }
    /// The record's values.
    pub fn values(&self) -> &[f64] {
        &self.values
    }
}

impl Load for SampledForce {
    fn force(&self, t: f64) -> f64 {
        let n = self.times.len();
        // index of the segment [t_k, t_{k+1}] holding t (clamped to the end segments)
        let k = match self.times.partition_point(|&tk| tk <= t) {
            0 => 0,
            p if p >= n => n - 2,
            p => p - 1,
        };
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let (f0, f1) = (self.values[k], self.values[k + 1]);
        let s = (t - t0) / (t1 - t0);
        f0 + s * (f1 - f0)
    }
    fn breakpoints(&self) -> &[f64] {
        &self.times
    }
    fn span(&self) -> (f64, f64) {
        (self.times[0], self.times[self.times.len() - 1])
    }
}

/// Base excitation: the equivalent force f(t) = -m a_g(t) of a ground acceleration
/// a_g(t) [m/s^2] acting on a mass m \[kg\] (relative coordinates).
#[derive(Debug, Clone)]
pub struct BaseExcitation {
    /// m \[kg\], so that f = -m a_g
    pub mass: f64,
    /// a_g(t) \[m/s^2\]
    pub ground_acceleration: Arc<dyn Load>,
}

impl BaseExcitation {
    /// f = -mass a_g(t).
    ///
    /// # Errors
    /// [`BlhError::InvalidParameter`] for a mass that is not positive and finite.
    pub fn new(mass: f64, ground_acceleration: Arc<dyn Load>) -> Result<Self> {
        positive("mass", mass)?;
        Ok(Self {
            mass,
            ground_acceleration,
        })
    }
}

impl Load for BaseExcitation {
    #[inline]
    fn force(&self, t: f64) -> f64 {
        -self.mass * self.ground_acceleration.force(t)
    }
    fn breakpoints(&self) -> &[f64] {
        self.ground_acceleration.breakpoints()
    }
    fn span(&self) -> (f64, f64) {
        self.ground_acceleration.span()
    }
}

/// No load at all (free vibration from rest stays at rest).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ZeroLoad;

impl Load for ZeroLoad {
    fn force(&self, _t: f64) -> f64 {
        0.0
    }
}

/// Band-limited Gaussian noise by spectral representation (Shinozuka):
/// `f(t) = std sqrt(2 / N) sum_k cos(w_k t + phi_k)`, `w_k` uniformly spaced over
/// `[omega_low, omega_high]` (midpoints of N equal bands), `phi_k` uniform on [0, 2 pi)
/// from the stream (seed, "band_limited_noise", realization). Its variance is std^2, its
/// spectrum flat over the band, and it is Gaussian as N grows; it is smooth, so the
/// integrator keeps its order.
#[derive(Debug, Clone, PartialEq)]
pub struct BandLimitedNoise {
    /// standard deviation \[N\]
    pub std: f64,
    /// lower band edge \[rad/s\]
    pub omega_low: f64,
    /// upper band edge \[rad/s\]
    pub omega_high: f64,
    omegas: Vec<f64>,
    phases: Vec<f64>,
    scale: f64,
}

impl BandLimitedNoise {
    /// The spectral-representation noise with `n_components` bands, realization
    /// `realization` of the streams keyed by `seed`.
    ///
    /// # Errors
    /// [`BlhError::InvalidParameter`] for negative or non-finite std or frequencies, or an
    /// empty band.
    pub fn new(
        std: f64,
        omega_low: f64,
        omega_high: f64,
        n_components: usize,
        seed: u64,
        realization: u64,
    ) -> Result<Self> {
        non_negative("std", std)?;
        non_negative("omega_low", omega_low)?;
        positive("omega_high", omega_high)?;
        // |f| <= std sqrt(2 N): the sum must stay a double
        if !(std * (2.0 * n_components as f64).sqrt() < f64::MAX / 2.0) {
            return Err(BlhError::InvalidParameter {
                name: "std",
                value: std,
                allowed: "small enough that std sqrt(2 n_components) stays finite",
            });
        }
        if !(omega_high > omega_low) {
            return Err(BlhError::InvalidParameter {
                name: "omega_high",
                value: omega_high,
                allowed: "finite and > omega_low",
            });
        }
        if n_components == 0 || n_components > 100_000 {
            return Err(BlhError::InvalidParameter {
                name: "n_components",
                value: n_components as f64,
                allowed: "an integer in [1, 100000]",
            });
        }
        let mut rng = crate::sampling::stream(seed, "band_limited_noise", realization);
        let dw = (omega_high - omega_low) / n_components as f64;
        let omegas = (0..n_components)
            .map(|k| omega_low + (k as f64 + 0.5) * dw)
            .collect();
        let phases = (0..n_components)
            .map(|_| 2.0 * PI * crate::sampling::open_uniform(&mut rng))
            .collect();
        Ok(Self {
            std,
            omega_low,
            omega_high,
            omegas,
            phases,
            scale: std * (2.0 / n_components as f64).sqrt(),
        })
    }
}

impl Load for BandLimitedNoise {
    fn force(&self, t: f64) -> f64 {
        self.scale
            * self
                .omegas
                .iter()
                .zip(&self.phases)
                .map(|(w, p)| (w * t + p).cos())
                .sum::<f64>()
    }
}

/// Earthquake-like ground acceleration: white noise through a Kanai-Tajimi filter
/// (`x'' + 2 zeta_g omega_g x' + omega_g^2 x = -n(t)`, a_g = -(2 zeta_g omega_g x' +
/// omega_g^2 x)) under the envelope `e(t) = (t / t_rise)^2` for t < t_rise, 1 until
/// t_strong, then `exp(-decay (t - t_strong))`, scaled so that max |a_g| = pga. The noise is
/// piecewise constant over steps of `dt` from the stream (seed, "kanai_tajimi", realization);
/// the filter is integrated with RK4 on that grid and the record is a [`SampledForce`] of
/// a_g [m/s^2] (wrap it in [`BaseExcitation`] to load a structure).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KanaiTajimi {
    /// peak ground acceleration [m/s^2]
    pub pga: f64,
    /// filter frequency [rad/s]
    pub omega_g: f64,
    /// filter damping ratio
    pub zeta_g: f64,
    /// end of the quadratic rise \[s\]
    pub t_rise: f64,
    /// end of the strong phase \[s\]
    pub t_strong: f64,
    /// decay rate of the tail [1/s]
    pub decay: f64,
    /// record length \[s\]
    pub duration: f64,
    /// noise and record step \[s\]
    pub dt: f64,
    /// seed of the phases
    pub seed: u64,
}

impl KanaiTajimi {
    /// Realization `realization` of the ground acceleration, as a sampled record.
    pub fn record(&self, realization: u64) -> Result<SampledForce> {
        let Self {
            pga,
            omega_g,
            zeta_g,
            t_rise,
            t_strong,
            decay,
            duration,
            dt,
            seed,
        } = *self;
        non_negative("pga", pga)?;
        positive("omega_g", omega_g)?;
        positive("zeta_g", zeta_g)?;
        positive("t_rise", t_rise)?;
        if !(t_strong >= t_rise) || !t_strong.is_finite() {
            return Err(BlhError::InvalidParameter {
                name: "t_strong",
                value: t_strong,
                allowed: "finite and >= t_rise",
            });
        }
        non_negative("decay", decay)?;
        positive("duration", duration)?;
        positive("dt", dt)?;
        if !(duration >= dt) {
            return Err(BlhError::InvalidParameter {
                name: "duration",
                value: duration,
                allowed: "finite and >= dt (at least one step of the record)",
            });
        }
        // the filter is integrated by RK4 at dt: accurate to about 1 % in amplitude up to
        // omega_g dt = 1, unstable past 2.8
        if !(omega_g * dt <= 1.0) {
            return Err(BlhError::InvalidParameter {
                name: "omega_g",
                value: omega_g,
                allowed: "such that omega_g * dt <= 1 (the filter is integrated at dt: use a smaller dt)",
            });
        }
        let n = (duration / dt).ceil() as usize;
        if n > 10_000_000 {
            return Err(BlhError::InvalidParameter {
                name: "dt",
                value: dt,
                allowed: "such that duration / dt <= 1e7",
            });
        }
        let mut rng = crate::sampling::stream(seed, "kanai_tajimi", realization);
        let (w2, c) = (omega_g * omega_g, 2.0 * zeta_g * omega_g);
        let (mut x, mut v) = (0.0f64, 0.0f64);
        let mut ag = Vec::with_capacity(n + 1);
        ag.push(0.0);
        let rhs = |x: f64, v: f64, noise: f64| (v, -noise - c * v - w2 * x);
        for _ in 0..n {
            // unit-intensity white noise held over the step: N(0, 1 / dt)
            let noise = crate::sampling::normal_quantile(crate::sampling::open_uniform(&mut rng))
                / dt.sqrt();
            let (k1x, k1v) = rhs(x, v, noise);
            let (k2x, k2v) = rhs(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v, noise);
            let (k3x, k3v) = rhs(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v, noise);
            let (k4x, k4v) = rhs(x + dt * k3x, v + dt * k3v, noise);
            x += dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
            v += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
            ag.push(-(c * v + w2 * x));
        }
        let envelope = |t: f64| {
            if t < t_rise {
                (t / t_rise).powi(2)
            } else if t <= t_strong {
                1.0
            } else {
                (-decay * (t - t_strong)).exp()
            }
        };
        for (i, a) in ag.iter_mut().enumerate() {
            *a *= envelope(i as f64 * dt);
        }
        let peak = ag.iter().fold(0.0f64, |m, a| m.max(a.abs()));
        if peak > 0.0 {
            ag.iter_mut().for_each(|a| *a *= pga / peak);
        }
        SampledForce::uniform(dt, ag)
    }
}

/// A seeded random load whose realization is chosen per sample (one realization per
/// sample of an ensemble instead of one for all): realization i drives sample i.
#[derive(Debug, Clone, PartialEq)]
pub enum RealizationLoad {
    /// band-limited noise (see [`BandLimitedNoise`]), realization per sample
    BandLimitedNoise {
        /// standard deviation \[N\]
        std: f64,
        /// lower band edge \[rad/s\]
        omega_low: f64,
        /// upper band edge \[rad/s\]
        omega_high: f64,
        /// number of bands
        n_components: usize,
        /// seed of the phases
        seed: u64,
    },
    /// a Kanai-Tajimi ground acceleration, applied as f = -mass a_g when `mass` is given
    KanaiTajimi {
        /// the motion (its realization is replaced per sample)
        motion: KanaiTajimi,
        /// m \[kg\] of f = -m a_g (None: the acceleration itself is the load)
        mass: Option<f64>,
    },
}

impl RealizationLoad {
    /// Realization `r` as a load.
    pub fn realize(&self, r: u64) -> Result<Box<dyn Load>> {
        Ok(match *self {
            Self::BandLimitedNoise {
                std,
                omega_low,
                omega_high,
                n_components,
                seed,
            } => Box::new(BandLimitedNoise::new(
                std,
                omega_low,
                omega_high,
                n_components,
                seed,
                r,
            )?),
            Self::KanaiTajimi { motion, mass } => {
                let ag = motion.record(r)?;
                match mass {
                    Some(m) => Box::new(BaseExcitation::new(m, Arc::new(ag))?),
                    None => Box::new(ag),
                }
            }
        })
    }
}
