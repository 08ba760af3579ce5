//! The chain's event-locating RK4, step for step the single oscillator's general path:
//! the same node times, tabulated loads, breakpoint stops and event location,
//! on a state vector of all floors. Buffers are allocated once per record.
//!
//! State y = [x (n), v (n), z (n), input work, viscous (n), hysteretic (n)]; for n = 1
//! this is the oscillator's own layout, and every operation is the oscillator's, in its
//! order, so one story driven by a floor force gives its record bit for bit (its general
//! path: the oscillator's cached linear maps of linear regimes round differently).

use super::table::{ChainLoadTable, LoadPoint};
use super::{Chain, ChainEvent, ChainOptions, ChainRecord};
use crate::error::{BlhError, Result};
use crate::integrate::{Crossing, stop_point, substep_time};
use crate::model::RestoringForce;

/// The stage buffers of one RK4 step.
struct Stages {
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    stage: Vec<f64>,
    /// story forces, with r_n = 0 above the top floor
    r: Vec<f64>,
    /// 1 / m_i
    inv_masses: Vec<f64>,
}

impl Stages {
    fn new(masses: &[f64]) -> Self {
        let n = masses.len();
        let len = 5 * n + 1;
        Self {
            k1: vec![0.0; len],
            k2: vec![0.0; len],
            k3: vec![0.0; len],
            k4: vec![0.0; len],
            stage: vec![0.0; len],
            r: vec![0.0; n + 1],
            inv_masses: masses.iter().map(|m| 1.0 / m).collect(),
        }
    }
}

/// An RK4 stage's state y + a k into `out` (the oscillator's `axpy`, on slices).
#[inline(always)]
fn stage_state(out: &mut [f64], y: &[f64], a: f64, k: &[f64]) {
    for ((o, yi), ki) in out.iter_mut().zip(y).zip(k) {
        *o = yi + a * ki;
    }
}

/// Loads at the step's start, middle and end, and a spare for root-finding.
struct Points {
    now: LoadPoint,
    mid: LoadPoint,
    end: LoadPoint,
    probe_mid: LoadPoint,
    probe_end: LoadPoint,
    hi: LoadPoint,
}

impl<M: RestoringForce> Chain<'_, M> {
    #[inline]
    fn drift_of(y: &[f64], n: usize, i: usize) -> (f64, f64) {
        if i == 0 {
            (y[0], y[n])
        } else {
            (y[i] - y[i - 1], y[n + i] - y[n + i - 1])
        }
    }

    /// dy/dt into `out`, the story forces into `r` (slices split once, so the loops
    /// run without bounds checks).
    #[inline]
    fn derivative(
        &self,
        y: &[f64],
        regimes: &[M::Regime],
        l: &LoadPoint,
        inv_masses: &[f64],
        r: &mut [f64],
        out: &mut [f64],
    ) {
        self.derivative_sized(self.masses.len(), y, regimes, l, inv_masses, r, out);
    }

    /// [`Self::derivative`] for `n` floors: inlined where n is a constant, so the loops
    /// unroll.
    #[inline(always)]
    #[allow(
        clippy::too_many_arguments,
        reason = "the derivative's buffers and its size"
    )]
    fn derivative_sized(
        &self,
        n: usize,
        y: &[f64],
        regimes: &[M::Regime],
        l: &LoadPoint,
        inv_masses: &[f64],
        r: &mut [f64],
        out: &mut [f64],
    ) {
        let (x, rest) = y.split_at(n);
        let (v, rest) = rest.split_at(n);
        let z = &rest[..n];
        let regimes = &regimes[..n];
        let stories = &self.stories[..n];
        let (ox, rest) = out.split_at_mut(n);
        let (ov, rest) = rest.split_at_mut(n);
        let (oz, rest) = rest.split_at_mut(n);
        let (ow, rest) = rest.split_at_mut(1);
        let (o_visc, o_hyst) = rest.split_at_mut(n);
        let r = &mut r[..n + 1];
        let (mut below_x, mut below_v) = (0.0, 0.0);
        for i in 0..n {
            // d = x_i - x_{i-1}; the base is at 0, and x - 0.0 is x itself
            let fr = stories[i].rates(x[i] - below_x, v[i] - below_v, z[i], regimes[i]);
            (below_x, below_v) = (x[i], v[i]);
            r[i] = fr.force;
            oz[i] = fr.internal_rate;
            o_visc[i] = fr.viscous_power;
            o_hyst[i] = fr.hysteretic_power;
        }
        let mut power = 0.0;
        let masses = &self.masses[..n];
        let inv_m = &inv_masses[..n];
        for i in 0..n {
            let m = masses[i];
            let f = l.floor(i);
            // (f - r_i + r_{i+1}) / m, in the oscillator's order when r_{i+1} = 0
            let mut net = f - r[i];
            if i + 1 < n {
                net += r[i + 1];
            }
            ox[i] = v[i];
            // one story divides as the oscillator does (its bits); more multiply by the
            // inverse masses, as the division's latency dominates the step
            let acc = if n == 1 { net / m } else { net * inv_m[i] };
            if l.has_ag {
                ov[i] = acc - l.ag;
                power += (f - m * l.ag) * v[i];
            } else {
                ov[i] = acc;
                power += f * v[i];
            }
        }
        ow[0] = power;
    }

    /// One classical RK4 step of length h with the loads at t, t + h/2, t + h, into `out`.
    #[allow(
        clippy::too_many_arguments,
        reason = "the three load points and buffers"
    )]
    fn rk4(
        &self,
        y: &[f64],
        regimes: &[M::Regime],
        h: f64,
        l0: &LoadPoint,
        lm: &LoadPoint,
        l1: &LoadPoint,
        s: &mut Stages,
        out: &mut [f64],
    ) {
        // the common sizes compiled apart: constant n unrolls the floors' loops
        match self.masses.len() {
            1 => self.rk4_sized(1, y, regimes, h, l0, lm, l1, s, out),
            2 => self.rk4_sized(2, y, regimes, h, l0, lm, l1, s, out),
            3 => self.rk4_sized(3, y, regimes, h, l0, lm, l1, s, out),
            4 => self.rk4_sized(4, y, regimes, h, l0, lm, l1, s, out),
            n => self.rk4_sized(n, y, regimes, h, l0, lm, l1, s, out),
        }
    }

    #[inline(always)]
    #[allow(
        clippy::too_many_arguments,
        reason = "the three load points and buffers"
    )]
    fn rk4_sized(
        &self,
        n: usize,
        y: &[f64],
        regimes: &[M::Regime],
        h: f64,
        l0: &LoadPoint,
        lm: &LoadPoint,
        l1: &LoadPoint,
        s: &mut Stages,
        out: &mut [f64],
    ) {
        let Stages {
            k1,
            k2,
            k3,
            k4,
            stage,
            r,
            inv_masses,
        } = s;
        let len = 5 * n + 1;
        let (y, out) = (&y[..len], &mut out[..len]);
        let (k1, k2, k3, k4, stage) = (
            &mut k1[..len],
            &mut k2[..len],
            &mut k3[..len],
            &mut k4[..len],
            &mut stage[..len],
        );
        self.derivative_sized(n, y, regimes, l0, inv_masses, r, k1);
        stage_state(stage, y, 0.5 * h, k1);
        self.derivative_sized(n, stage, regimes, lm, inv_masses, r, k2);
        stage_state(stage, y, 0.5 * h, k2);
        self.derivative_sized(n, stage, regimes, lm, inv_masses, r, k3);
        stage_state(stage, y, h, k3);
        self.derivative_sized(n, stage, regimes, l1, inv_masses, r, k4);
        let h6 = h / 6.0;
        for i in 0..len {
            out[i] = y[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
    }

    #[inline(always)]
    fn story_guard(&self, y: &[f64], regimes: &[M::Regime], i: usize) -> f64 {
        let n = self.masses.len();
        let (d, dv) = Self::drift_of(y, n, i);
        self.stories[i].guard(d, dv, y[2 * n + i], regimes[i])
    }

    /// The largest guard over `stories`: its first zero in a step is the earliest switch
    /// among them.
    #[inline]
    fn joint_guard(&self, y: &[f64], regimes: &[M::Regime], stories: &[usize]) -> f64 {
        stories
            .iter()
            .map(|&i| self.story_guard(y, regimes, i))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The rate of change of [`Self::joint_guard`] along the motion (the rate of its
    /// largest story's guard), with `dy` the state's derivative; None where that law gives
    /// no rate.
    fn joint_guard_rate(
        &self,
        y: &[f64],
        dy: &[f64],
        regimes: &[M::Regime],
        stories: &[usize],
    ) -> Option<f64> {
        let n = self.masses.len();
        let (_, i) = stories
            .iter()
            .map(|&i| (self.story_guard(y, regimes, i), i))
            .fold((f64::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a });
        let (d, dv) = Self::drift_of(y, n, i);
        let (_, da) = Self::drift_of(dy, n, i);
        self.stories[i].guard_rate(d, dv, y[2 * n + i], da, dy[2 * n + i], regimes[i])
    }

    /// Simulates the chain from rest over `table`'s grid at its substeps (an ensemble
    /// shares one table; [`Chain::simulate`] builds it at [`Chain::substeps`]).
    ///
    /// # Errors
    /// An invalid chain, a table for another floor count, the event or step limit, or a
    /// non-finite state.
    pub fn simulate_tabulated(
        &self,
        table: &ChainLoadTable<'_>,
        options: &ChainOptions,
    ) -> Result<ChainRecord> {
        self.validate()?;
        let n = self.masses.len();
        if !table.floors.is_empty() && table.floors.len() != n {
            return Err(BlhError::InvalidInput {
                name: "floor_forces",
                reason: format!("{} floor forces for {n} floors", table.floors.len()),
            });
        }
        let grid = table.grid;
        let s = table.substeps;
        let n_regular = grid.n_intervals() * s;
        let max_steps = options
            .max_steps
            .unwrap_or(10 * (n_regular + table.breakpoints.len()) + 100_000);
        let len = 5 * n + 1;
        let mut y = vec![0.0; len];
        let mut regimes: Vec<M::Regime> = Vec::with_capacity(n);
        let mut memory: Vec<M::Memory> = Vec::with_capacity(n);
        for (i, story) in self.stories.iter().enumerate() {
            let (r, z) = story.initial();
            regimes.push(r);
            y[2 * n + i] = z;
            memory.push(story.initial_memory());
        }
        let m_times = grid.n_times();
        let rows = || vec![Vec::with_capacity(m_times); n];
        let mut rec = ChainRecord {
            t: (0..m_times).map(|k| grid.time(k)).collect(),
            x: rows(),
            v: rows(),
            a_abs: rows(),
            drift: rows(),
            story_force: rows(),
            input_work: Vec::with_capacity(m_times),
            viscous_energy: rows(),
            hysteretic_energy: rows(),
            events: Vec::new(),
            substeps: s,
            energy_residual: 0.0,
        };
        let mut st = Stages::new(&self.masses);
        let mut p = Points {
            now: table.point(),
            mid: table.point(),
            end: table.point(),
            probe_mid: table.point(),
            probe_end: table.point(),
            hi: table.point(),
        };
        let mut trial = vec![0.0; len];
        let mut y_m = vec![0.0; len];
        let mut y_hi = vec![0.0; len];
        let mut dy = vec![0.0; len];
        let mut crossed: Vec<usize> = Vec::with_capacity(n);
        let mut n_steps = 0usize;
        let mut next_bp = 0usize;

        table.at_node(0, &mut p.now);
        self.write(&mut rec, &y, &regimes, &p.now, &mut st, &mut dy);
        let (mut i_out, mut j_sub) = (0usize, 0usize);
        let mut t = 0.0;
        for k in 0..n_regular {
            j_sub += 1;
            if j_sub == s {
                (i_out, j_sub) = (i_out + 1, 0);
            }
            let t_target = substep_time(&grid, s, i_out, j_sub);
            // p.now holds node k's loads: the previous interval ended on it
            let mut on_node = true;
            loop {
                let (t_stop, no_breakpoint) = stop_point(
                    &table.breakpoints,
                    &mut next_bp,
                    t,
                    t_target,
                    table.node_tol,
                );
                let regular = on_node && no_breakpoint;
                let h = t_stop - t;
                if t_stop == t_target {
                    table.at_node(k + 1, &mut p.end);
                } else {
                    table.at(t_stop, &mut p.end);
                }
                if regular {
                    table.at_mid(k, &mut p.mid);
                } else {
                    table.at(t + 0.5 * h, &mut p.mid);
                }
                n_steps += 1;
                if n_steps > max_steps {
                    return Err(BlhError::StepLimit {
                        limit: max_steps,
                        t,
                    });
                }
                self.rk4(&y, &regimes, h, &p.now, &p.mid, &p.end, &mut st, &mut trial);
                crossed.clear();
                for i in 0..n {
                    if self.story_guard(&trial, &regimes, i) > 0.0 {
                        crossed.push(i);
                    }
                }
                if !crossed.is_empty() {
                    let h_ev = self.locate_event(
                        table, &y, &regimes, &crossed, t, h, &trial, &mut p, &mut st, &mut y_m,
                        &mut y_hi,
                    );
                    std::mem::swap(&mut y, &mut y_hi);
                    t += h_ev;
                    std::mem::swap(&mut p.now, &mut p.hi);
                    on_node = false;
                    self.switch_stories(
                        &mut y,
                        &mut regimes,
                        &mut memory,
                        &p.now,
                        t,
                        &mut st,
                        &mut dy,
                        &mut rec,
                        options,
                    )?;
                    continue;
                }
                std::mem::swap(&mut y, &mut trial);
                t = t_stop;
                std::mem::swap(&mut p.now, &mut p.end);
                if !y.iter().sum::<f64>().is_finite() && !crate::error::all_finite(&y) {
                    return Err(BlhError::Diverged {
                        t,
                        reason: "the chain's state is not finite".into(),
                    });
                }
                if t_stop == t_target {
                    break;
                }
                on_node = false;
            }
            if j_sub == 0 {
                self.write(&mut rec, &y, &regimes, &p.now, &mut st, &mut dy);
            }
        }
        let kinetic: f64 = (0..n)
            .map(|i| 0.5 * self.masses[i] * y[n + i] * y[n + i])
            .sum();
        let stored: f64 = (0..n)
            .map(|i| {
                let (d, _) = Self::drift_of(&y, n, i);
                self.stories[i].stored_energy(d, y[2 * n + i], &memory[i])
            })
            .sum();
        let dissipated: f64 = (0..n).map(|i| y[3 * n + 1 + i] + y[4 * n + 1 + i]).sum();
        rec.energy_residual = y[3 * n] - kinetic - stored - dissipated;
        Ok(rec)
    }

    /// Root-finds the step length at which the first of the `crossed` stories switches
    /// (the oscillator's root-finder, on the largest of their guards):
    /// the state just past (or on) the switch goes to `y_hi`, the loads there to `p.hi`.
    #[allow(clippy::too_many_arguments, reason = "hot-path buffers")]
    #[inline(never)]
    fn locate_event(
        &self,
        table: &ChainLoadTable<'_>,
        y: &[f64],
        regimes: &[M::Regime],
        crossed: &[usize],
        t: f64,
        h: f64,
        trial: &[f64],
        p: &mut Points,
        st: &mut Stages,
        y_m: &mut Vec<f64>,
        y_hi: &mut Vec<f64>,
    ) -> f64 {
        let Some(mut crossing) = Crossing::new(
            self.joint_guard(y, regimes, crossed),
            self.joint_guard(trial, regimes, crossed),
            t,
            h,
        ) else {
            y_hi.copy_from_slice(y);
            p.hi.clone_from(&p.now);
            return 0.0;
        };
        let guard_rate = |state: &[f64], l: &LoadPoint, st: &mut Stages| {
            self.derivative(state, regimes, l, &st.inv_masses, &mut st.r, &mut st.k1);
            self.joint_guard_rate(state, &st.k1, regimes, crossed)
        };
        if let (Some(start), Some(end)) = (guard_rate(y, &p.now, st), guard_rate(trial, &p.end, st))
        {
            crossing = crossing.with_rates(start, end);
        }
        y_hi.copy_from_slice(trial);
        p.hi.clone_from(&p.end);
        while let Some(m) = crossing.next_trial() {
            table.at(t + m, &mut p.probe_end);
            table.at(t + 0.5 * m, &mut p.probe_mid);
            self.rk4(y, regimes, m, &p.now, &p.probe_mid, &p.probe_end, st, y_m);
            let upper = crossing.update(m, self.joint_guard(y_m, regimes, crossed));
            if upper {
                std::mem::swap(y_hi, y_m);
                std::mem::swap(&mut p.hi, &mut p.probe_end);
            }
            if crossing.wants_rate() {
                let (state, load) = if upper {
                    (&y_hi[..], &p.hi)
                } else {
                    (&y_m[..], &p.probe_end)
                };
                if let Some(rate) = guard_rate(state, load, st) {
                    crossing.with_rate_at_last(rate);
                }
            }
        }
        crossing.step()
    }

    /// Switches every story whose guard is no longer negative at the located event.
    #[allow(clippy::too_many_arguments, reason = "the integrator's state")]
    fn switch_stories(
        &self,
        y: &mut [f64],
        regimes: &mut [M::Regime],
        memory: &mut [M::Memory],
        l: &LoadPoint,
        t: f64,
        st: &mut Stages,
        dy: &mut [f64],
        rec: &mut ChainRecord,
        options: &ChainOptions,
    ) -> Result<()> {
        let n = self.masses.len();
        self.derivative(y, regimes, l, &st.inv_masses, &mut st.r, dy);
        for i in 0..n {
            if self.story_guard(y, regimes, i) < 0.0 {
                continue;
            }
            let (d, dv) = Self::drift_of(y, n, i);
            let mut z = y[2 * n + i];
            // The law decides a tangential touch (dv = 0) by its acceleration
            // (force - r) / mass. The lowest story's is its floor's: the forces on that
            // floor other than its own story, over its mass (the oscillator's f and m for
            // n = 1). Higher stories see the difference of two floors' accelerations.
            let (force, mass) = if i == 0 {
                let above = if n > 1 { st.r[1] } else { 0.0 };
                let ground = if l.has_ag { self.masses[0] * l.ag } else { 0.0 };
                (l.floor(0) + above - ground, self.masses[0])
            } else {
                (st.r[i] + (dy[n + i] - dy[n + i - 1]), 1.0)
            };
            let (new, kind) =
                self.stories[i].switch(d, dv, &mut z, regimes[i], force, mass, &mut memory[i]);
            y[2 * n + i] = z;
            regimes[i] = new;
            if let Some(kind) = kind {
                rec.events.push(ChainEvent { t, story: i, kind });
                if rec.events.len() > options.max_events {
                    return Err(BlhError::EventLimit {
                        limit: options.max_events,
                        t,
                    });
                }
            }
        }
        Ok(())
    }

    /// Appends the output sample of state `y` with the loads `l` at its time.
    fn write(
        &self,
        rec: &mut ChainRecord,
        y: &[f64],
        regimes: &[M::Regime],
        l: &LoadPoint,
        st: &mut Stages,
        dy: &mut [f64],
    ) {
        let n = self.masses.len();
        self.derivative(y, regimes, l, &st.inv_masses, &mut st.r, dy);
        for i in 0..n {
            let (d, _) = Self::drift_of(y, n, i);
            rec.x[i].push(y[i]);
            rec.v[i].push(y[n + i]);
            rec.a_abs[i].push(if l.has_ag {
                dy[n + i] + l.ag
            } else {
                dy[n + i]
            });
            rec.drift[i].push(d);
            rec.story_force[i].push(st.r[i]);
            rec.viscous_energy[i].push(y[3 * n + 1 + i]);
            rec.hysteretic_energy[i].push(y[4 * n + 1 + i]);
        }
        rec.input_work.push(y[3 * n]);
    }
}
