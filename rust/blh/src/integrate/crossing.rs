//! The root-finder of a regime switch inside a step: the Illinois variant of regula falsi
//! on the step length, with a bisection safeguard. One implementation serves the
//! oscillator and the chain; the caller evaluates the trial steps and keeps the state of
//! the accepted ones, so each keeps its state its own way (registers, buffers).

/// The bracket of a guard's zero crossing on the step lengths [0, h].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Crossing {
    lo: f64,
    g_lo: f64,
    hi: f64,
    g_hi: f64,
    tol: f64,
    /// which end moved last (+1 hi, -1 lo): twice in a row halves the other's guard
    side: i8,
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
            g_lo,
            hi: h,
            g_hi: g_end,
            tol: 4.0 * f64::EPSILON * (t.abs() + h),
            side: 0,
            trials_left: 200,
            exact: false,
        })
    }

    /// The next trial step length, or None once the bracket is as narrow as the step's
    /// rounding (or the guard was hit exactly, or 200 trials were made).
    #[inline(always)]
    pub(crate) fn next_trial(&mut self) -> Option<f64> {
        if self.exact || self.trials_left == 0 || self.hi - self.lo <= self.tol {
            return None;
        }
        self.trials_left -= 1;
        let mut m = self.hi - self.g_hi * (self.hi - self.lo) / (self.g_hi - self.g_lo);
        if !(m > self.lo && m < self.hi) {
            m = 0.5 * (self.lo + self.hi);
        }
        Some(m)
    }

    /// Takes the guard `g` at the trial `m`; true when `m` becomes the upper end, whose
    /// state the caller keeps (the state just past, or on, the switch).
    #[inline(always)]
    pub(crate) fn update(&mut self, m: f64, g: f64) -> bool {
        if g >= 0.0 {
            (self.hi, self.g_hi) = (m, g);
            if self.side == 1 {
                self.g_lo *= 0.5;
            }
            self.side = 1;
            self.exact = g == 0.0;
            true
        } else {
            (self.lo, self.g_lo) = (m, g);
            if self.side == -1 {
                self.g_hi *= 0.5;
            }
            self.side = -1;
            false
        }
    }

    /// The step length of the switch: the upper end of the bracket.
    #[inline(always)]
    pub(crate) fn step(&self) -> f64 {
        self.hi
    }
}
