//! Chain-like (shear-building) structures: n floors on a base, story i joining floor i - 1
//! (the base for i = 0) to floor i with any restoring-force law of the crate
//! (docs/theory/chain.md). Floor motions x_i are relative to the base; story i deforms by
//! the drift d_i = x_i - x_{i-1} and carries the story force r_i(d_i, d_i', z_i), so
//!
//! `m_i (x_i'' + a_g) = -r_i + r_{i+1} + f_i(t)`   (r_n = 0 above the top floor).
//!
//! The same classical RK4 as the single oscillator, with steps ending at the load's
//! knots; a story whose guard turns positive in a step is located by root-finding on the
//! step length (the earliest of all stories), switched, and the step resumed from there.
//! The internal step follows from the highest mode of the elastic chain, so stiff upper
//! stories stay resolved.

use crate::error::{BlhError, Result, positive};
use crate::integrate::TimeGrid;
use crate::load::Load;
use crate::model::{EventKind, RestoringForce};
use nalgebra::{DMatrix, DVector};

/// Largest w_max h the default step allows (the reference SDOF case runs at 0.031).
pub const MAX_MODE_STEP: f64 = 0.05;

/// A chain of floors with their masses and the stories below them.
#[derive(Debug)]
pub struct Chain<'m, M: RestoringForce> {
    /// floor masses m_0 (lowest) .. m_{n-1} [kg]
    pub masses: Vec<f64>,
    /// story i between floor i - 1 (the base for i = 0) and floor i
    pub stories: Vec<&'m M>,
}

/// What drives a chain: a base acceleration a_g(t) [m/s^2], forces on the floors [N], or
/// both.
#[derive(Debug, Clone, Copy)]
pub struct ChainLoad<'a> {
    pub base_acceleration: Option<&'a dyn Load>,
    /// one per floor (None: no force on that floor); empty for none at all
    pub floor_forces: &'a [Option<&'a dyn Load>],
}

/// Options of a chain simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainOptions {
    /// RK4 steps per output interval, at least; raised so that w_max h <= MAX_MODE_STEP
    pub min_substeps: usize,
    /// bound on regime switches over all stories
    pub max_events: usize,
}

impl Default for ChainOptions {
    fn default() -> Self {
        Self {
            min_substeps: 2,
            max_events: 1_000_000,
        }
    }
}

/// One located regime switch of one story.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainEvent {
    pub t: f64,
    pub story: usize,
    pub kind: EventKind,
}

/// A simulated chain on the output grid: floor-major arrays `[floor][time]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainRecord {
    pub t: Vec<f64>,
    /// floor displacements relative to the base [m]
    pub x: Vec<Vec<f64>>,
    pub v: Vec<Vec<f64>>,
    /// floor absolute accelerations x_i'' + a_g [m/s^2]
    pub a_abs: Vec<Vec<f64>>,
    /// story drifts d_i = x_i - x_{i-1} [m] and story forces r_i [N]
    pub drift: Vec<Vec<f64>>,
    pub story_force: Vec<Vec<f64>>,
    /// cumulative input work, and per story the viscous and hysteretic dissipation [J]
    pub input_work: Vec<f64>,
    pub viscous_energy: Vec<Vec<f64>>,
    pub hysteretic_energy: Vec<Vec<f64>>,
    pub events: Vec<ChainEvent>,
    /// internal RK4 steps per output interval that were used
    pub substeps: usize,
    /// input work - (kinetic + stored + dissipated) at the end [J]
    pub energy_residual: f64,
}

struct Stage<'a, 'm, M: RestoringForce> {
    chain: &'a Chain<'m, M>,
    load: ChainLoad<'a>,
}

impl<M: RestoringForce> Stage<'_, '_, M> {
    fn n(&self) -> usize {
        self.chain.masses.len()
    }

    fn forces(&self, t: f64) -> (f64, Vec<f64>) {
        let ag = self.load.base_acceleration.map_or(0.0, |l| l.force(t));
        let f = (0..self.n())
            .map(|i| {
                self.load
                    .floor_forces
                    .get(i)
                    .copied()
                    .flatten()
                    .map_or(0.0, |l| l.force(t))
            })
            .collect();
        (ag, f)
    }

    /// State y = [x (n), v (n), z (n), input work, viscous (n), hysteretic (n)].
    fn derivative(
        &self,
        y: &DVector<f64>,
        regimes: &[M::Regime],
        ag: f64,
        f: &[f64],
    ) -> DVector<f64> {
        let n = self.n();
        let mut dy = DVector::zeros(y.len());
        let mut r = vec![0.0; n + 1];
        for i in 0..n {
            let below = |k: usize| if i == 0 { 0.0 } else { y[k + i - 1] };
            let (d, dv) = (y[i] - below(0), y[n + i] - below(n));
            let fr = self.chain.stories[i].rates(d, dv, y[2 * n + i], regimes[i]);
            r[i] = fr.force;
            dy[2 * n + i] = fr.internal_rate;
            dy[3 * n + 1 + i] = fr.viscous_power;
            dy[4 * n + 1 + i] = fr.hysteretic_power;
        }
        let mut power = 0.0;
        for i in 0..n {
            let m = self.chain.masses[i];
            dy[i] = y[n + i];
            dy[n + i] = (-r[i] + r[i + 1] + f[i]) / m - ag;
            power += (f[i] - m * ag) * y[n + i];
        }
        dy[3 * n] = power;
        dy
    }

    #[allow(
        clippy::too_many_arguments,
        reason = "the loads at the three RK4 times"
    )]
    fn rk4(
        &self,
        y: &DVector<f64>,
        regimes: &[M::Regime],
        h: f64,
        l0: &(f64, Vec<f64>),
        lm: &(f64, Vec<f64>),
        l1: &(f64, Vec<f64>),
    ) -> DVector<f64> {
        let k1 = self.derivative(y, regimes, l0.0, &l0.1);
        let k2 = self.derivative(&(y + &k1 * (0.5 * h)), regimes, lm.0, &lm.1);
        let k3 = self.derivative(&(y + &k2 * (0.5 * h)), regimes, lm.0, &lm.1);
        let k4 = self.derivative(&(y + &k3 * h), regimes, l1.0, &l1.1);
        y + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
    }

    fn drift(&self, y: &DVector<f64>, i: usize) -> (f64, f64) {
        let n = self.n();
        if i == 0 {
            (y[0], y[n])
        } else {
            (y[i] - y[i - 1], y[n + i] - y[n + i - 1])
        }
    }

    fn guard(&self, y: &DVector<f64>, regimes: &[M::Regime], i: usize) -> f64 {
        let (d, dv) = self.drift(y, i);
        self.chain.stories[i].guard(d, dv, y[2 * self.n() + i], regimes[i])
    }
}

impl<M: RestoringForce> Chain<'_, M> {
    /// Validates the chain: as many stories as floors, positive finite masses.
    pub fn validate(&self) -> Result<()> {
        if self.masses.is_empty() || self.masses.len() != self.stories.len() {
            return Err(BlhError::InvalidInput {
                name: "stories",
                reason: format!(
                    "{} stories for {} floors: a chain has one story below each floor",
                    self.stories.len(),
                    self.masses.len()
                ),
            });
        }
        for &m in &self.masses {
            positive("mass", m)?;
        }
        Ok(())
    }

    /// The highest circular frequency [rad/s] of the chain with every story at its
    /// initial stiffness (the symmetric eigenproblem of M^-1/2 K M^-1/2).
    pub fn highest_frequency(&self) -> f64 {
        let n = self.masses.len();
        let k: Vec<f64> = self
            .stories
            .iter()
            .map(|s| {
                let (regime, z) = s.initial();
                // the secant of the story force over a small drift from rest
                let h = 1e-9;
                (s.rates(
                    h,
                    0.0,
                    z + h * s.rates(0.0, 1.0, z, regime).internal_rate,
                    regime,
                )
                .force
                    - s.rates(0.0, 0.0, z, regime).force)
                    / h
            })
            .collect();
        let mut km = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            km[(i, i)] += k[i];
            if i + 1 < n {
                km[(i, i)] += k[i + 1];
                km[(i, i + 1)] -= k[i + 1];
                km[(i + 1, i)] -= k[i + 1];
            }
        }
        let s = DVector::from_iterator(n, self.masses.iter().map(|m| 1.0 / m.sqrt()));
        let a = DMatrix::from_fn(n, n, |i, j| s[i] * km[(i, j)] * s[j]);
        let eig = nalgebra::SymmetricEigen::new(a).eigenvalues;
        eig.iter().fold(0.0f64, |m, l| m.max(*l)).max(0.0).sqrt()
    }

    /// Simulates the chain from rest on `grid` under `load`.
    ///
    /// # Errors
    /// An invalid chain or load, the event limit, or a non-finite state.
    pub fn simulate(
        &self,
        load: ChainLoad<'_>,
        grid: TimeGrid,
        options: &ChainOptions,
    ) -> Result<ChainRecord> {
        self.validate()?;
        if !load.floor_forces.is_empty() && load.floor_forces.len() != self.masses.len() {
            return Err(BlhError::InvalidInput {
                name: "floor_forces",
                reason: format!(
                    "{} floor forces for {} floors",
                    load.floor_forces.len(),
                    self.masses.len()
                ),
            });
        }
        for l in load
            .base_acceleration
            .iter()
            .chain(load.floor_forces.iter().flatten())
        {
            l.check_covers(grid.end())?;
        }
        let n = self.masses.len();
        let w_max = self.highest_frequency();
        let substeps = options
            .min_substeps
            .max((w_max * grid.dt() / MAX_MODE_STEP).ceil() as usize)
            .max(1);
        let h_reg = grid.dt() / substeps as f64;
        let mut knots: Vec<f64> = load
            .base_acceleration
            .iter()
            .chain(load.floor_forces.iter().flatten())
            .flat_map(|l| l.breakpoints().iter().copied())
            .filter(|&b| b > 0.0 && b < grid.end())
            .collect();
        knots.sort_by(f64::total_cmp);
        knots.dedup();
        let st = Stage { chain: self, load };
        let mut regimes: Vec<M::Regime> = Vec::with_capacity(n);
        let mut memory: Vec<M::Memory> = Vec::with_capacity(n);
        let mut y = DVector::zeros(5 * n + 1);
        for (i, s) in self.stories.iter().enumerate() {
            let (r, z) = s.initial();
            regimes.push(r);
            y[2 * n + i] = z;
            memory.push(s.initial_memory());
        }
        let m_times = grid.n_times();
        let mut rec = ChainRecord {
            t: (0..m_times).map(|k| grid.time(k)).collect(),
            x: vec![Vec::with_capacity(m_times); n],
            v: vec![Vec::with_capacity(m_times); n],
            a_abs: vec![Vec::with_capacity(m_times); n],
            drift: vec![Vec::with_capacity(m_times); n],
            story_force: vec![Vec::with_capacity(m_times); n],
            input_work: Vec::with_capacity(m_times),
            viscous_energy: vec![Vec::with_capacity(m_times); n],
            hysteretic_energy: vec![Vec::with_capacity(m_times); n],
            events: Vec::new(),
            substeps,
            energy_residual: 0.0,
        };
        let write = |rec: &mut ChainRecord, y: &DVector<f64>, regimes: &[M::Regime], t: f64| {
            let l = st.forces(t);
            let dy = st.derivative(y, regimes, l.0, &l.1);
            for i in 0..n {
                let (d, dv) = st.drift(y, i);
                rec.x[i].push(y[i]);
                rec.v[i].push(y[n + i]);
                rec.a_abs[i].push(dy[n + i] + l.0);
                rec.drift[i].push(d);
                rec.story_force[i]
                    .push(self.stories[i].rates(d, dv, y[2 * n + i], regimes[i]).force);
                rec.viscous_energy[i].push(y[3 * n + 1 + i]);
                rec.hysteretic_energy[i].push(y[4 * n + 1 + i]);
            }
            rec.input_work.push(y[3 * n]);
        };
        write(&mut rec, &y, &regimes, 0.0);
        let mut t = 0.0;
        let mut next_knot = 0;
        for k in 1..m_times {
            let t_out = grid.time(k);
            while t < t_out - 1e-12 * t_out.max(1.0) {
                while next_knot < knots.len() && knots[next_knot] <= t + 1e-12 {
                    next_knot += 1;
                }
                let mut t_end = (t + h_reg).min(t_out);
                if next_knot < knots.len() && knots[next_knot] < t_end {
                    t_end = knots[next_knot];
                }
                let h = t_end - t;
                let (l0, lm, l1) = (st.forces(t), st.forces(t + 0.5 * h), st.forces(t_end));
                let trial = st.rk4(&y, &regimes, h, &l0, &lm, &l1);
                let crossed: Vec<usize> = (0..n)
                    .filter(|&i| st.guard(&trial, &regimes, i) > 0.0)
                    .collect();
                if crossed.is_empty() {
                    y = trial;
                    t = t_end;
                } else {
                    // the earliest crossing of the stories that crossed
                    let mut best = (h, usize::MAX);
                    for &i in &crossed {
                        let (mut lo, mut hi) = (0.0, h);
                        let tol = 4.0 * f64::EPSILON * (t.abs() + h);
                        for _ in 0..200 {
                            if hi - lo <= tol {
                                break;
                            }
                            let m = 0.5 * (lo + hi);
                            let ym = st.rk4(
                                &y,
                                &regimes,
                                m,
                                &l0,
                                &st.forces(t + 0.5 * m),
                                &st.forces(t + m),
                            );
                            if st.guard(&ym, &regimes, i) > 0.0 {
                                hi = m;
                            } else {
                                lo = m;
                            }
                        }
                        if hi < best.0 {
                            best = (hi, i);
                        }
                    }
                    let m = best.0;
                    y = st.rk4(
                        &y,
                        &regimes,
                        m,
                        &l0,
                        &st.forces(t + 0.5 * m),
                        &st.forces(t + m),
                    );
                    t += m;
                    let lt = st.forces(t);
                    let dy = st.derivative(&y, &regimes, lt.0, &lt.1);
                    for i in 0..n {
                        if st.guard(&y, &regimes, i) >= 0.0 {
                            let (d, dv) = st.drift(&y, i);
                            let mut z = y[2 * n + i];
                            // the law sees its drift as a unit-mass oscillator: the
                            // "load" is what gives the drift its acceleration
                            let dd = dy[n + i] - if i == 0 { 0.0 } else { dy[n + i - 1] };
                            let r = self.stories[i].rates(d, dv, z, regimes[i]).force;
                            let (new, kind) = self.stories[i].switch(
                                d,
                                dv,
                                &mut z,
                                regimes[i],
                                r + dd,
                                1.0,
                                &mut memory[i],
                            );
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
                    }
                }
                if !y.iter().all(|v| v.is_finite()) {
                    return Err(BlhError::Diverged {
                        t,
                        reason: "the chain's state is not finite".into(),
                    });
                }
            }
            t = t_out;
            write(&mut rec, &y, &regimes, t);
        }
        let kinetic: f64 = (0..n)
            .map(|i| 0.5 * self.masses[i] * y[n + i] * y[n + i])
            .sum();
        let stored: f64 = (0..n)
            .map(|i| {
                let (d, _) = st.drift(&y, i);
                self.stories[i].stored_energy(d, y[2 * n + i], &memory[i])
            })
            .sum();
        let dissipated: f64 = (0..n).map(|i| y[3 * n + 1 + i] + y[4 * n + 1 + i]).sum();
        rec.energy_residual = y[3 * n] - kinetic - stored - dissipated;
        Ok(rec)
    }
}
