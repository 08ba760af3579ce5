//! The root-finder of a regime switch inside a step, on the step length: a first trial
//! from the cubic Hermite interpolant of the guard when its rates at both ends are known,
//! and the Newton step from it when the rate at that trial is known too, then secants
//! through the latest two trials, kept inside the bracket and away from its ends, with a
//! bisection safeguard. One implementation serves the oscillator and the chain; the caller
//! evaluates the trial steps and keeps the state of the accepted ones, so each keeps its
//! state its own way (registers, buffers).

/// Trials before the search gives up (bisection alone narrows any step to its rounding in
/// far fewer).
const MAX_TRIALS: u32 = 200;

/// The bracket of a guard's zero crossing on the step lengths [0, h].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Crossing {
    lo: f64,
    hi: f64,
    /// the latest trial (step length, guard) and the one before it (the bracket's ends
    /// before the first trial)
    last: (f64, f64),
    prev: (f64, f64),
    /// the next trial when it is not a secant's: the cubic Hermite estimate, then the
    /// Newton step from it
    first: Option<f64>,
    /// the first trial is the Hermite estimate
    hermite: bool,
    tol: f64,
    trials_left: u32,
    exact: bool,
}

impl Crossing {
    /// The bracket [0, h] of a step from time `t` whose guard is `g_start` at its start
    /// and `g_end` > 0 at its end; None when the guard is already positive at the start,
    /// so the switch is at step length 0.
    #[inline(always)]
    pub(crate) fn new(g_start: f64, g_end: f64, t: f64, h: f64) -> Option<Self> {
        let g_lo = g_start.min(0.0);
        if g_lo == 0.0 && g_start > 0.0 {
            return None;
        }
        Some(Self {
            lo: 0.0,
            hi: h,
            last: (h, g_end),
            prev: (0.0, g_lo),
            first: None,
            hermite: false,
            tol: 4.0 * f64::EPSILON * (t.abs() + h),
            trials_left: MAX_TRIALS,
            exact: false,
        })
    }

    /// Takes the guard's rates of change (per unit time) at the step's start and end: the
    /// first trial is then the zero of the cubic that matches the guard and its rate at
    /// both ends, off from the crossing by O(h^4) instead of the secant's O(h^2). Rates
    /// that do not give a zero inside the step are ignored.
    #[inline(always)]
    pub(crate) fn with_rates(mut self, rate_start: f64, rate_end: f64) -> Self {
        let ((h, g1), (_, g0)) = (self.last, self.prev);
        let (d0, d1) = (rate_start * h, rate_end * h);
        // the cubic in u = step / h: g0 + d0 u + c2 u^2 + c3 u^3, with g(1) = g1, g'(1) = d1
        let c2 = 3.0 * (g1 - g0) - 2.0 * d0 - d1;
        let c3 = 2.0 * (g0 - g1) + d0 + d1;
        let cubic = |u: f64| g0 + u * (d0 + u * (c2 + u * c3));
        let slope = |u: f64| d0 + u * (2.0 * c2 + u * 3.0 * c3);
        // Newton on the cubic from the secant's zero: no load or state is evaluated here.
        // Two iterations leave u within ~1 ulp of the cubic's zero (the first brings the
        // secant's O(h^2) down to ~1e-8), far inside the Hermite error that the Newton
        // trial after it squares
        let mut u = g0 / (g0 - g1);
        for _ in 0..2 {
            u -= cubic(u) / slope(u);
        }
        if u > 0.0 && u < 1.0 {
            self.first = Some(u * h);
            self.hermite = true;
        }
        self
    }

    /// True right after the Hermite trial (the first), when its guard's rate gives the
    /// next trial (see [`Self::with_rate_at_last`]).
    #[inline(always)]
    pub(crate) fn wants_rate(&self) -> bool {
        self.hermite && self.trials_left == MAX_TRIALS - 1 && !self.exact
    }

    /// Takes the guard's rate of change at the latest trial, when [`Self::wants_rate`]:
    /// the next trial is the Newton step from it, if that is inside the bracket. The
    /// Hermite trial is off from the crossing by O(h^4), and the Newton step squares
    /// that, where the secant through the step's far end shrank it by about h |g''| / g'
    /// (in the reference case the Newton step lands within the tolerance, where the far-end
    /// secant needed a secant more to get there). Later trials lie close on both sides of
    /// the crossing, and the secant through them is as good.
    #[inline(always)]
    pub(crate) fn with_rate_at_last(&mut self, rate: f64) {
        if !self.wants_rate() {
            return;
        }
        let (m, g) = self.last;
        let newton = m - g / rate;
        if newton > self.lo && newton < self.hi {
            self.first = Some(newton);
        }
    }

    /// The next trial step length, or None once the bracket is as narrow as the step's
    /// rounding (or the guard was hit exactly, or [`MAX_TRIALS`] were made).
    #[inline(always)]
    pub(crate) fn next_trial(&mut self) -> Option<f64> {
        if self.exact || self.trials_left == 0 || self.hi - self.lo <= self.tol {
            return None;
        }
        self.trials_left -= 1;
        let m = match self.first.take() {
            Some(m) => m,
            None => {
                let ((b, gb), (a, ga)) = (self.last, self.prev);
                let secant = b - gb * (b - a) / (gb - ga);
                // bisect when the secant leaves the bracket (or is NaN), or when it moves
                // more than half the previous step, as the iterates then do not converge
                // (the first trial, through the step's ends, has no previous step)
                let first_trial = self.trials_left == MAX_TRIALS - 1;
                let converging = (secant - b).abs() <= 0.5 * (b - a).abs() || first_trial;
                if secant > self.lo && secant < self.hi && converging {
                    secant
                } else {
                    0.5 * (self.lo + self.hi)
                }
            }
        };
        // a quarter of the tolerance from either end, so that a trial on the crossing's
        // far side closes the bracket
        let margin = 0.25 * self.tol;
        Some(m.max(self.lo + margin).min(self.hi - margin))
    }

    /// Takes the guard `g` at the trial `m`; true when `m` becomes the upper end, whose
    /// state the caller keeps (the state just past, or on, the switch).
    #[inline(always)]
    pub(crate) fn update(&mut self, m: f64, g: f64) -> bool {
        (self.prev, self.last) = (self.last, (m, g));
        if g >= 0.0 {
            self.hi = m;
            self.exact = g == 0.0;
            true
        } else {
            self.lo = m;
            false
        }
    }

    /// The step length of the switch: the upper end of the bracket.
    #[inline(always)]
    pub(crate) fn step(&self) -> f64 {
        self.hi
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The trials a guard takes to be located on [0, h] from t, and the located step.
    fn locate(
        g: impl Fn(f64) -> f64,
        rates: Option<&dyn Fn(f64) -> f64>,
        t: f64,
        h: f64,
    ) -> (u32, f64) {
        let mut c = Crossing::new(g(0.0), g(h), t, h).expect("negative at the start");
        if let Some(rate) = rates {
            c = c.with_rates(rate(0.0), rate(h));
        }
        let mut n = 0;
        while let Some(m) = c.next_trial() {
            assert!(m > 0.0 && m < h, "trial {m} outside (0, {h})");
            n += 1;
            c.update(m, g(m));
            if let (true, Some(rate)) = (c.wants_rate(), rates) {
                c.with_rate_at_last(rate(m));
            }
        }
        (n, c.step())
    }

    /// [`locate`] with the rates at the step's ends only (no Newton step): the Hermite
    /// trial, then secants.
    fn locate_without_newton(
        g: impl Fn(f64) -> f64,
        rate: &dyn Fn(f64) -> f64,
        t: f64,
        h: f64,
    ) -> (u32, f64) {
        let mut c = Crossing::new(g(0.0), g(h), t, h)
            .expect("negative at the start")
            .with_rates(rate(0.0), rate(h));
        let mut n = 0;
        while let Some(m) = c.next_trial() {
            n += 1;
            c.update(m, g(m));
        }
        (n, c.step())
    }

    /// The located step is past (or on) the zero and within the tolerance of it.
    fn assert_located(g: &dyn Fn(f64) -> f64, step: f64, t: f64, h: f64) {
        let tol = 4.0 * f64::EPSILON * (t.abs() + h);
        assert!(g(step) >= 0.0, "guard {} < 0 at the located step", g(step));
        assert!(
            g(step - tol) < 0.0 || step <= tol,
            "the crossing is more than tol before {step}"
        );
    }

    #[test]
    fn smooth_guards_are_located_to_the_rounding_in_few_trials() {
        let (t, h) = (3.7, 0.005);
        for root in [1e-9, 0.1 * h, 0.5 * h, 0.93 * h, h * (1.0 - 1e-9)] {
            // a yield-like guard: z(s) - zy with z oscillating at 2 rad/s around the crossing
            let g = move |s: f64| 0.02 * ((2.0 * (t + s)).sin() - (2.0 * (t + root)).sin());
            let rate = move |s: f64| 0.04 * (2.0 * (t + s)).cos();
            let (plain, step_plain) = locate(g, None, t, h);
            let (hermite, step_hermite) = locate_without_newton(g, &rate, t, h);
            let (newton, step_newton) = locate(g, Some(&rate), t, h);
            assert_located(&g, step_plain, t, h);
            assert_located(&g, step_hermite, t, h);
            assert_located(&g, step_newton, t, h);
            assert!(
                plain <= 5 && hermite <= 4 && newton <= 3 && newton <= hermite,
                "root {root}: {plain}, {hermite} and {newton} trials"
            );
        }
    }

    /// The Newton step from the Hermite trial lands about on the crossing, so the trials
    /// after it mostly just close the bracket: over many crossings of a guard that turns
    /// by 0.1 rad in a step, over a fifth fewer trials than the secants after the Hermite
    /// trial (594 against 832 for 199 crossings), and never more than four.
    #[test]
    fn the_newton_step_from_the_hermite_trial_saves_a_trial() {
        let (t, h) = (3.7, 0.005);
        let (mut with_newton, mut without) = (0, 0);
        for k in 1..200 {
            let root = h * k as f64 / 200.0;
            let g = move |s: f64| 0.01 * ((20.0 * (t + s)).sin() - (20.0 * (t + root)).sin());
            let rate = move |s: f64| 0.2 * (20.0 * (t + s)).cos();
            let (n, step) = locate(g, Some(&rate), t, h);
            assert_located(&g, step, t, h);
            assert!(n <= 4, "root {root}: {n} trials");
            with_newton += n;
            without += locate_without_newton(g, &rate, t, h).0;
        }
        assert!(
            with_newton * 10 <= without * 8,
            "{with_newton} trials with the Newton step, {without} without"
        );
    }

    #[test]
    fn wrong_rates_cost_trials_never_the_crossing() {
        let (t, h) = (0.0, 0.01);
        let g = |s: f64| s * s * s - 1e-7;
        for (r0, r1) in [
            (-1e3, 1e3),
            (1e9, -1e9),
            (0.0, 0.0),
            (f64::NAN, 1.0),
            (f64::INFINITY, 0.0),
        ] {
            let (n, step) = locate(g, Some(&|s| if s == 0.0 { r0 } else { r1 }), t, h);
            assert_located(&g, step, t, h);
            assert!(n <= 15, "rates ({r0}, {r1}): {n} trials");
        }
    }

    #[test]
    fn kinked_and_flat_guards_fall_back_to_bisection() {
        let (t, h) = (10.0, 0.01);
        // a step function: every secant is flat (NaN) and the bracket only halves
        let step_guard = |s: f64| if s >= 0.004 { 1.0 } else { -1.0 };
        let (n, step) = locate(step_guard, None, t, h);
        assert_located(&step_guard, step, t, h);
        assert!(n <= 60, "{n} trials");
        // the max of two lines, as a Bouc-Wen or Prandtl-Ishlinskii guard
        let kink = |s: f64| (s - 0.007).max(-1e-3 - 10.0 * s);
        let (n, step) = locate(kink, None, t, h);
        assert_located(&kink, step, t, h);
        assert!(n <= 10, "{n} trials");
    }

    #[test]
    fn an_exact_zero_ends_the_search() {
        let (n, step) = locate(|s| s - 0.25, None, 0.0, 1.0);
        assert_eq!((n, step), (1, 0.25));
        assert!(
            Crossing::new(0.5, 1.0, 0.0, 1.0).is_none(),
            "positive at the start"
        );
    }
}
