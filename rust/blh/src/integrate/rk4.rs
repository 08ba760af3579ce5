//! The scalar event-locating RK4: one oscillator, regime by regime, with cached linear
//! maps for the regimes that have one.

use super::grid::RecordArrays;
use super::record::{Event, Record, Summary, rms_of};
use super::tabulated::{TabulatedLoad, stop_point};
use super::{Crossing, NSTATE, State};
use crate::error::{BlhError, Result};
use crate::model::{EventKind, LinearGuard, LinearRegime, RestoringForce};

/// The RK4 step of length h of a linear regime as an affine map of
/// `u = (x, v, z, f(t), f(t + h/2), f(t + h))`: the rows giving the new x, v, z, then the
/// v and the z of stages 2..4 (stage 1 is the state itself), from which the energy
/// quadratures follow exactly as the general RK4 forms them. The state recurrence is
/// then a few independent dot products per step instead of four right-hand sides in a
/// dependency chain.
#[derive(Debug, Clone, Copy)]
pub(super) struct LinearStep {
    pub(super) rows: [[f64; 6]; 9],
    pub(super) c: f64,
    pub(super) ph: f64,
    /// the stages' z differ from the state's (z' != 0 and ph != 0): the z rows are needed
    pub(super) general: bool,
    /// the regime's guard as a linear form, if the law gives one
    pub(super) guard: Option<LinearGuard>,
}

impl LinearStep {
    pub(super) fn new(law: &LinearRegime, guard: Option<LinearGuard>, mass: f64, h: f64) -> Self {
        // y' = A y + b f with y = (x, v, z)
        let a = [
            [0.0, 1.0, 0.0],
            [-law.kx / mass, -law.c / mass, -law.kz / mass],
            [0.0, law.zv, 0.0],
        ];
        let b = [0.0, 1.0 / mass, 0.0];
        let rate = |y: &[f64; 3], f: f64| -> [f64; 3] {
            let mut out = [0.0; 3];
            for i in 0..3 {
                out[i] = a[i][0] * y[0] + a[i][1] * y[1] + a[i][2] * y[2] + b[i] * f;
            }
            out
        };
        let shift = |y: &[f64; 3], s: f64, k: &[f64; 3]| {
            [y[0] + s * k[0], y[1] + s * k[1], y[2] + s * k[2]]
        };
        let mut rows = [[0.0; 6]; 9];
        // the map is linear in u: its columns are the images of the unit vectors
        for j in 0..6 {
            let mut y = [0.0; 3];
            let mut f = [0.0; 3];
            if j < 3 {
                y[j] = 1.0
            } else {
                f[j - 3] = 1.0
            }
            let k1 = rate(&y, f[0]);
            let y2 = shift(&y, 0.5 * h, &k1);
            let k2 = rate(&y2, f[1]);
            let y3 = shift(&y, 0.5 * h, &k2);
            let k3 = rate(&y3, f[1]);
            let y4 = shift(&y, h, &k3);
            let k4 = rate(&y4, f[2]);
            for i in 0..3 {
                rows[i][j] = y[i] + h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
            }
            for (s, yi) in [y2, y3, y4].iter().enumerate() {
                rows[3 + s][j] = yi[1];
                rows[6 + s][j] = yi[2];
            }
        }
        // z' = 0: every stage has the state's z; ph = 0: the hysteretic power is not needed
        Self {
            rows,
            c: law.c,
            ph: law.ph,
            general: law.zv != 0.0 && law.ph != 0.0,
            guard,
        }
    }
}

/// An oscillator `m a + r = f` with a restoring-force law `M`.
#[derive(Debug)]
pub struct Oscillator<'m, M: RestoringForce> {
    /// m \[kg\]
    pub mass: f64,
    /// the restoring-force law
    pub model: &'m M,
}

// by hand: a derive would ask `M: Copy`, but only the reference is copied
impl<M: RestoringForce> Clone for Oscillator<'_, M> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<M: RestoringForce> Copy for Oscillator<'_, M> {}

/// Limits of one record's integration.
#[derive(Debug, Clone, Copy)]
pub(super) struct Limits {
    pub(super) max_steps: usize,
    pub(super) max_events: usize,
}

/// The integration of one sample between nodes: everything but the state itself (which
/// the caller keeps in registers or in a lane).
pub(super) struct Sample<'m, M: RestoringForce> {
    pub(super) osc: Oscillator<'m, M>,
    pub(super) regime: M::Regime,
    pub(super) memory: M::Memory,
    /// the current regime's entry in `maps`, if the regime is linear
    pub(super) linear: Option<usize>,
    /// the linear maps of the linear regimes met so far (a switch back reuses its map)
    pub(super) maps: Vec<(M::Regime, LinearStep)>,
    /// first breakpoint not yet passed
    pub(super) next_bp: usize,
    pub(super) n_steps: usize,
    pub(super) n_yield: usize,
    /// the record fills every array (else x, v, r only)
    pub(super) all: bool,
    pub(super) rec: Record,
}

impl<'m, M: RestoringForce> Oscillator<'m, M> {
    /// The state's rate of change under the load `f`. The acceleration multiplies by
    /// 1 / m (as the chain's does): it depends on the mass alone, so it is computed off
    /// the chain of an RK4 step's stages, where a division in every stage was a long
    /// dependency of each event's root-finding trials.
    #[inline]
    pub(super) fn derivative(&self, y: &State, regime: M::Regime, f: f64) -> State {
        let fr = self.model.rates(y[0], y[1], y[2], regime);
        [
            y[1],
            (f - fr.force) * (1.0 / self.mass),
            fr.internal_rate,
            f * y[1],
            fr.viscous_power,
            fr.hysteretic_power,
        ]
    }

    /// One classical RK4 step of length h with the load at t, t + h/2, t + h.
    #[inline]
    pub(super) fn rk4(
        &self,
        y: &State,
        regime: M::Regime,
        h: f64,
        f0: f64,
        fm: f64,
        f1: f64,
    ) -> State {
        let k1 = self.derivative(y, regime, f0);
        let k2 = self.derivative(&axpy(y, 0.5 * h, &k1), regime, fm);
        let k3 = self.derivative(&axpy(y, 0.5 * h, &k2), regime, fm);
        let k4 = self.derivative(&axpy(y, h, &k3), regime, f1);
        let mut out = *y;
        let h6 = h / 6.0;
        for i in 0..NSTATE {
            out[i] += h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        out
    }

    #[inline]
    pub(super) fn guard(&self, y: &State, regime: M::Regime) -> f64 {
        self.model.guard(y[0], y[1], y[2], regime)
    }

    /// Root-finds the step length at which the guard crosses zero (a cubic Hermite first
    /// trial and a Newton step from it where the law gives the guard's rate, then
    /// safeguarded secants: see [`Crossing`]). Returns the step length, the state just
    /// past (or on) the crossing and the load there.
    #[allow(clippy::too_many_arguments, reason = "hot-path state in registers")]
    pub(super) fn locate_event(
        &self,
        load: &TabulatedLoad<'_>,
        y: &State,
        regime: M::Regime,
        t: f64,
        h: f64,
        f0: f64,
        trial: State,
        f_end: f64,
    ) -> (f64, State, f64) {
        let Some(mut crossing) =
            Crossing::new(self.guard(y, regime), self.guard(&trial, regime), t, h)
        else {
            return (0.0, *y, f0);
        };
        let guard_rate = |s: &State, f: f64| {
            let d = self.derivative(s, regime, f);
            self.model.guard_rate(s[0], s[1], s[2], d[1], d[2], regime)
        };
        if let (Some(start), Some(end)) = (guard_rate(y, f0), guard_rate(&trial, f_end)) {
            crossing = crossing.with_rates(start, end);
        }
        let (mut y_hi, mut f_hi) = (trial, f_end);
        while let Some(m) = crossing.next_trial() {
            let f_m = load.force(t + m);
            let y_m = self.rk4(y, regime, m, f0, load.force(t + 0.5 * m), f_m);
            if crossing.update(m, self.guard(&y_m, regime)) {
                (y_hi, f_hi) = (y_m, f_m);
            }
            if crossing.wants_rate()
                && let Some(rate) = guard_rate(&y_m, f_m)
            {
                crossing.with_rate_at_last(rate);
            }
        }
        (crossing.step(), y_hi, f_hi)
    }

    pub(super) fn summarize(
        &self,
        rec: &Record,
        y: &State,
        memory: &M::Memory,
        n_steps: usize,
        n_yield: usize,
    ) -> Summary {
        let peak_x = rec
            .x
            .iter()
            .chain(rec.events.iter().map(|e| &e.x))
            .fold(0.0f64, |m, x| m.max(x.abs()));
        let [x_rms, v_rms, r_rms] = rms_of([&rec.x, &rec.v, &rec.r]);
        Summary {
            x_rms,
            v_rms,
            r_rms,
            peak_x,
            n_yield_events: n_yield,
            n_events: rec.events.len(),
            input_work: y[3],
            viscous_energy: y[4],
            hysteretic_energy: y[5],
            kinetic_energy: 0.5 * self.mass * y[1] * y[1],
            stored_energy: self.model.stored_energy(y[0], y[2], memory),
            n_steps,
        }
    }
}

impl<'m, M: RestoringForce> Sample<'m, M> {
    /// A sample at rest with its record allocated (every array is written by index).
    pub(super) fn new(
        osc: Oscillator<'m, M>,
        n_out: usize,
        h: f64,
        arrays: RecordArrays,
    ) -> (Self, State) {
        let (regime, z0) = osc.model.initial();
        let all = arrays == RecordArrays::All;
        let other = if all { n_out } else { 0 };
        let rec = Record {
            t: vec![0.0; other],
            x: vec![0.0; n_out],
            v: vec![0.0; n_out],
            a: vec![0.0; other],
            r: vec![0.0; n_out],
            f: vec![0.0; other],
            z: vec![0.0; other],
            regime: vec![0; other],
            input_work: vec![0.0; other],
            viscous_energy: vec![0.0; other],
            hysteretic_energy: vec![0.0; other],
            events: Vec::new(),
            summary: Summary::default(),
        };
        let mut sample = Self {
            osc,
            regime,
            memory: osc.model.initial_memory(),
            linear: None,
            maps: Vec::new(),
            next_bp: 0,
            n_steps: 0,
            n_yield: 0,
            all,
            rec,
        };
        sample.enter(regime, h);
        (sample, [0.0, 0.0, z0, 0.0, 0.0, 0.0])
    }

    /// Switches to `regime` and its linear map (built once per regime met).
    pub(super) fn enter(&mut self, regime: M::Regime, h: f64) {
        self.regime = regime;
        self.linear = match self.maps.iter().position(|(r, _)| *r == regime) {
            Some(index) => Some(index),
            None => {
                // only maps are cached: a law without them (a new branch at every event)
                // would otherwise grow the list with each event
                let model = self.osc.model;
                model.linear_regime(regime).map(|law| {
                    let guard = model.linear_guard(regime);
                    let map = LinearStep::new(&law, guard, self.osc.mass, h);
                    self.maps.push((regime, map));
                    self.maps.len() - 1
                })
            }
        };
    }

    /// The current regime's linear map, if it has one.
    #[inline(always)]
    pub(super) fn linear_map(&self) -> Option<&LinearStep> {
        self.linear.map(|index| &self.maps[index].1)
    }

    #[inline(always)]
    pub(super) fn count_step(&mut self, t: f64, limits: &Limits) -> Result<()> {
        self.n_steps += 1;
        if self.n_steps > limits.max_steps {
            return Err(step_limit(limits.max_steps, t));
        }
        Ok(())
    }

    /// Checked every step so a runaway is caught (and timed) where it happens.
    #[inline(always)]
    pub(super) fn check_state(&self, y: &State, t: f64) -> Result<()> {
        self.check_state_summed(y, y[0] + y[1] + y[2] + y[3] + y[4] + y[5], t)
    }

    /// [`Self::check_state`] with the sum of the components already formed (the lanes
    /// form it for all samples at once).
    #[inline(always)]
    pub(super) fn check_state_summed(&self, y: &State, sum: f64, t: f64) -> Result<()> {
        // the sum is finite whenever every component is; the full test only on doubt
        if !sum.is_finite() && !crate::error::all_finite(y) {
            return Err(not_finite(t));
        }
        if let Some(reason) = self.osc.model.divergence(y[0], y[1]) {
            return Err(BlhError::Diverged { t, reason });
        }
        Ok(())
    }

    /// Integrates from node k (time `t`, state `y`) to node k + 1 at `t_target`, locating
    /// every regime switch and stopping at breakpoints. `first` is the regular step from
    /// the node when the caller has already taken (and counted) it.
    #[allow(clippy::too_many_arguments, reason = "hot-path state in registers")]
    pub(super) fn finish_interval(
        &mut self,
        load: &TabulatedLoad<'_>,
        mut y: State,
        mut t: f64,
        k: usize,
        t_target: f64,
        mut first: Option<State>,
        h_regular: f64,
        limits: &Limits,
    ) -> Result<State> {
        let osc = self.osc;
        let mut f_now = load.node[k];
        let mut on_node = true;
        loop {
            let (t_stop, no_breakpoint) = stop_point(
                &load.breakpoints,
                &mut self.next_bp,
                t,
                t_target,
                load.node_tol,
            );
            let regular = on_node && no_breakpoint;
            let h = t_stop - t;
            let f_end = if t_stop == t_target {
                load.node[k + 1]
            } else {
                load.force(t_stop)
            };
            let trial = match first.take() {
                Some(trial) => trial,
                None => {
                    debug_assert!(
                        !(regular && self.linear.is_some()),
                        "a regular linear step is taken by the lanes"
                    );
                    let f_mid = if regular {
                        load.mid[k]
                    } else {
                        load.force(t + 0.5 * h)
                    };
                    self.count_step(t, limits)?;
                    osc.rk4(&y, self.regime, h, f_now, f_mid, f_end)
                }
            };
            if osc.guard(&trial, self.regime) > 0.0 {
                let (h_ev, y_ev, f_ev) =
                    osc.locate_event(load, &y, self.regime, t, h, f_now, trial, f_end);
                y = y_ev;
                t += h_ev;
                f_now = f_ev;
                on_node = false;
                let (new_regime, kind) = osc.model.switch(
                    y[0],
                    y[1],
                    &mut y[2],
                    self.regime,
                    f_now,
                    osc.mass,
                    &mut self.memory,
                );
                if new_regime != self.regime {
                    self.enter(new_regime, h_regular);
                }
                if let Some(kind) = kind {
                    if matches!(kind, EventKind::Yield(_)) {
                        self.n_yield += 1;
                    }
                    self.rec.events.push(Event {
                        t,
                        x: y[0],
                        v: y[1],
                        z: y[2],
                        kind,
                    });
                    if self.rec.events.len() > limits.max_events {
                        return Err(BlhError::EventLimit {
                            limit: limits.max_events,
                            t,
                        });
                    }
                }
                continue;
            }
            y = trial;
            t = t_stop;
            f_now = f_end;
            self.check_state(&y, t)?;
            if t_stop == t_target {
                return Ok(y);
            }
            on_node = false;
        }
    }

    /// Writes output node `i` (inlined: it runs for every lane on every output node).
    #[inline(always)]
    pub(super) fn write_sample(&mut self, i: usize, t: f64, y: &State, f: f64) {
        let (osc, rec) = (self.osc, &mut self.rec);
        let r = osc.model.rates(y[0], y[1], y[2], self.regime).force;
        rec.x[i] = y[0];
        rec.v[i] = y[1];
        rec.r[i] = r;
        if !self.all {
            return;
        }
        rec.t[i] = t;
        rec.a[i] = (f - r) / osc.mass;
        rec.f[i] = f;
        rec.z[i] = y[2];
        rec.regime[i] = osc.model.regime_code(self.regime);
        rec.input_work[i] = y[3];
        rec.viscous_energy[i] = y[4];
        rec.hysteretic_energy[i] = y[5];
    }

    pub(super) fn finish(mut self, y: &State) -> Record {
        self.rec.summary =
            self.osc
                .summarize(&self.rec, y, &self.memory, self.n_steps, self.n_yield);
        self.rec
    }
}

#[cold]
pub(super) fn step_limit(limit: usize, t: f64) -> BlhError {
    BlhError::StepLimit { limit, t }
}

#[cold]
pub(super) fn not_finite(t: f64) -> BlhError {
    BlhError::Diverged {
        t,
        reason: "the state is not finite".into(),
    }
}

#[inline]
pub(super) fn axpy(y: &State, a: f64, k: &State) -> State {
    let mut out = *y;
    for i in 0..NSTATE {
        out[i] += a * k[i];
    }
    out
}
