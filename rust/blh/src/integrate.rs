//! Event-locating fixed-step RK4 for `m a + r(x, v, z) = f(t)` (SPEC §3).
//!
//! Inside one regime the right-hand side is smooth, so classical RK4 keeps its 4th order.
//! When a step ends outside the regime (the law's guard turned positive), the crossing is
//! located by root-finding on the step length: `h -> guard(RK4_h(y))` is the RK4
//! continuous extension, itself 4th-order accurate, so the state at the event is as
//! accurate as any step end. The integration restarts from the event in the new regime.
//! Output is on the uniform grid `t_i = i dt`; each output interval is split into
//! `substeps` internal steps, and steps also stop at the load's breakpoints.
//! Energies are integrated as extra quadrature states with the motion.

use crate::error::{BlhError, Result, positive};
use crate::load::Load;
use crate::model::{EventKind, LinearRegime, RestoringForce};

/// Uniform output grid `t_i = i dt`, `i = 0..=n_intervals`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeGrid {
    dt: f64,
    n_intervals: usize,
}

impl TimeGrid {
    /// Most output samples one record may have (its 11 arrays take 88 bytes a sample).
    pub const MAX_SAMPLES: usize = 10_000_000;

    /// A grid of step `dt` [s] over `[0, duration]` [s]; the last sample is at
    /// `floor(duration / dt) dt` (within rounding of `duration` when it divides evenly).
    pub fn new(duration: f64, dt: f64) -> Result<Self> {
        positive("duration", duration)?;
        positive("dt", dt)?;
        if dt > duration {
            return Err(BlhError::InvalidParameter {
                name: "dt",
                value: dt,
                allowed: "finite, > 0 and <= duration (the output step cannot exceed the record)",
            });
        }
        let ratio = duration / dt;
        let n = (ratio + 1e-9 * ratio.max(1.0)).floor();
        if n > Self::MAX_SAMPLES as f64 {
            return Err(memory_limit("the record (duration / dt samples x 11 arrays)", n * 88.0, Self::MAX_SAMPLES as f64 * 88.0));
        }
        Ok(Self {
            dt,
            n_intervals: n as usize,
        })
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Number of output intervals (the record has one more sample).
    pub fn n_intervals(&self) -> usize {
        self.n_intervals
    }
    pub fn n_samples(&self) -> usize {
        self.n_intervals + 1
    }
    /// Time of the last sample [s].
    pub fn end(&self) -> f64 {
        self.time(self.n_intervals)
    }
    #[inline]
    pub fn time(&self, i: usize) -> f64 {
        i as f64 * self.dt
    }
}

/// Internal step control and guards.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegratorOptions {
    /// RK4 steps per output interval (internal step h = dt / substeps).
    pub substeps: usize,
    /// Bound on internal steps per record (None: 10 x the regular steps + 100,000).
    pub max_steps: Option<usize>,
    /// Bound on regime switches per record (guards against chatter).
    pub max_events: usize,
}

impl Default for IntegratorOptions {
    /// `substeps = 2` (h = 5 ms at dt = 10 ms) keeps the reference case converged to 7e-9 relative
    /// (1e-7 with one substep; see `examples/convergence.rs`), with margin for stiffer samples.
    fn default() -> Self {
        Self {
            substeps: 2,
            max_steps: None,
            max_events: 100_000,
        }
    }
}

impl IntegratorOptions {
    pub fn validate(&self) -> Result<()> {
        if self.substeps == 0 || self.substeps > 1_000_000 {
            return Err(BlhError::InvalidParameter {
                name: "substeps",
                value: self.substeps as f64,
                allowed: "an integer in [1, 1000000]",
            });
        }
        if self.max_events == 0 {
            return Err(BlhError::InvalidParameter {
                name: "max_events",
                value: 0.0,
                allowed: "an integer >= 1",
            });
        }
        if self.max_steps == Some(0) {
            return Err(BlhError::InvalidParameter {
                name: "max_steps",
                value: 0.0,
                allowed: "an integer >= 1",
            });
        }
        Ok(())
    }
}

/// One regime switch located inside a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// time [s]
    pub t: f64,
    pub x: f64,
    pub v: f64,
    pub z: f64,
    pub kind: EventKind,
}

/// Scalar summaries of a record (on the output grid unless said otherwise).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    pub x_rms: f64,
    pub v_rms: f64,
    pub r_rms: f64,
    /// max |x| over the output samples and the event points (the turning points in
    /// yield are events, so the true peak is not missed between samples)
    pub peak_x: f64,
    pub n_yield_events: usize,
    pub n_events: usize,
    /// input work of the load, integral of f v dt [J], at the end of the record
    pub input_work: f64,
    /// viscous dissipation [J]
    pub viscous_energy: f64,
    /// hysteretic dissipation [J]
    pub hysteretic_energy: f64,
    /// kinetic energy at the end [J]
    pub kinetic_energy: f64,
    /// energy stored in the element at the end [J]
    pub stored_energy: f64,
    /// internal RK4 steps taken
    pub n_steps: usize,
}

impl Summary {
    /// Input work minus everything it went into; zero up to integration error.
    pub fn energy_residual(&self) -> f64 {
        self.input_work
            - self.kinetic_energy
            - self.stored_energy
            - self.viscous_energy
            - self.hysteretic_energy
    }
}

/// A simulated response on the output grid.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Record {
    pub t: Vec<f64>,
    /// displacement [m]
    pub x: Vec<f64>,
    /// velocity [m/s]
    pub v: Vec<f64>,
    /// acceleration [m/s^2]
    pub a: Vec<f64>,
    /// restoring force r = f - m a [N]
    pub r: Vec<f64>,
    /// load [N]
    pub f: Vec<f64>,
    /// internal variable (BLH: elastic deformation) [m]
    pub z: Vec<f64>,
    /// regime code at each sample (BLH: 0 elastic, +1 / -1 yielding)
    pub regime: Vec<i8>,
    /// cumulative input work [J]
    pub input_work: Vec<f64>,
    /// cumulative viscous dissipation [J]
    pub viscous_energy: Vec<f64>,
    /// cumulative hysteretic dissipation [J]
    pub hysteretic_energy: Vec<f64>,
    pub events: Vec<Event>,
    pub summary: Summary,
}

const NSTATE: usize = 6;
type State = [f64; NSTATE];

/// The load on the regular internal nodes, tabulated once and shared by every sample of
/// an ensemble, plus the breakpoints inside the record.
#[derive(Debug)]
pub struct TabulatedLoad<'a> {
    load: &'a dyn Load,
    grid: TimeGrid,
    substeps: usize,
    node: Vec<f64>,
    mid: Vec<f64>,
    breakpoints: Vec<f64>,
}

impl<'a> TabulatedLoad<'a> {
    /// Most internal nodes the tabulated load may have (16 bytes a node).
    pub const MAX_NODES: usize = 50_000_000;

    pub fn new(load: &'a dyn Load, grid: TimeGrid, substeps: usize) -> Result<Self> {
        load.check_covers(grid.end())?;
        let n_nodes = grid.n_intervals().saturating_mul(substeps).saturating_add(1);
        if n_nodes > Self::MAX_NODES {
            return Err(memory_limit("the tabulated load (duration / dt x substeps nodes)", n_nodes as f64 * 16.0, Self::MAX_NODES as f64 * 16.0));
        }
        let node_time = |k: usize| node_time(&grid, substeps, k);
        let node: Vec<f64> = (0..n_nodes).map(|k| load.force(node_time(k))).collect();
        let mid: Vec<f64> = (0..n_nodes - 1)
            .map(|k| {
                let (t0, t1) = (node_time(k), node_time(k + 1));
                load.force(t0 + 0.5 * (t1 - t0))
            })
            .collect();
        if let Some(i) = node.iter().chain(mid.iter()).position(|f| !f.is_finite()) {
            return Err(BlhError::InvalidInput {
                name: "load",
                reason: format!("the load is not finite at tabulation point {i}"),
            });
        }
        let end = grid.end();
        let breakpoints = load
            .breakpoints()
            .iter()
            .copied()
            .filter(|&b| b > 0.0 && b < end)
            .collect();
        Ok(Self {
            load,
            grid,
            substeps,
            node,
            mid,
            breakpoints,
        })
    }

    pub fn grid(&self) -> TimeGrid {
        self.grid
    }
    pub fn substeps(&self) -> usize {
        self.substeps
    }
    #[inline]
    fn force(&self, t: f64) -> f64 {
        self.load.force(t)
    }
}

fn memory_limit(what: &'static str, bytes: f64, limit: f64) -> BlhError {
    let gib = |b: f64| b / (1u64 << 30) as f64;
    BlhError::MemoryLimit { what, bytes: bytes as u128, gib: gib(bytes), limit_gib: gib(limit) }
}

#[inline]
fn node_time(grid: &TimeGrid, substeps: usize, k: usize) -> f64 {
    substep_time(grid, substeps, k / substeps, k % substeps)
}

/// Time of substep j of output interval i.
#[inline]
fn substep_time(grid: &TimeGrid, substeps: usize, i: usize, j: usize) -> f64 {
    if j == 0 {
        grid.time(i)
    } else {
        grid.time(i) + j as f64 * (grid.dt() / substeps as f64)
    }
}

/// The RK4 step of length h of a linear regime as an affine map of
/// `u = (x, v, z, f(t), f(t + h/2), f(t + h))`: the new state `N u`, and the stage inputs'
/// v and z rows (`S_i`), from which the energy quadratures follow exactly as the general
/// RK4 forms them. The state recurrence is then one 3 x 6 product per step instead of
/// four right-hand sides in a dependency chain.
#[derive(Debug, Clone, Copy)]
struct LinearStep {
    next: [[f64; 6]; 3],
    stage_v: [[f64; 6]; 4],
    stage_z: [[f64; 6]; 4],
    c: f64,
    ph: f64,
    h: f64,
    hysteresis: Hysteresis,
}

impl LinearStep {
    fn new(law: &LinearRegime, mass: f64, h: f64) -> Self {
        // y' = A y + b f with y = (x, v, z)
        let a = [[0.0, 1.0, 0.0], [-law.kx / mass, -law.c / mass, -law.kz / mass], [0.0, law.zv, 0.0]];
        let b = [0.0, 1.0 / mass, 0.0];
        let rate = |y: &[f64; 3], f: f64| -> [f64; 3] {
            let mut out = [0.0; 3];
            for i in 0..3 {
                out[i] = a[i][0] * y[0] + a[i][1] * y[1] + a[i][2] * y[2] + b[i] * f;
            }
            out
        };
        let shift = |y: &[f64; 3], s: f64, k: &[f64; 3]| [y[0] + s * k[0], y[1] + s * k[1], y[2] + s * k[2]];
        let hysteresis = if law.ph == 0.0 {
            Hysteresis::None
        } else if law.zv == 0.0 {
            Hysteresis::ConstantZ
        } else {
            Hysteresis::General
        };
        let mut step = Self { next: [[0.0; 6]; 3], stage_v: [[0.0; 6]; 4], stage_z: [[0.0; 6]; 4], c: law.c, ph: law.ph, h, hysteresis };
        // the map is linear in u: its columns are the images of the unit vectors
        for j in 0..6 {
            let mut y = [0.0; 3];
            let mut f = [0.0; 3];
            if j < 3 { y[j] = 1.0 } else { f[j - 3] = 1.0 }
            let k1 = rate(&y, f[0]);
            let y2 = shift(&y, 0.5 * h, &k1);
            let k2 = rate(&y2, f[1]);
            let y3 = shift(&y, 0.5 * h, &k2);
            let k3 = rate(&y3, f[1]);
            let y4 = shift(&y, h, &k3);
            let k4 = rate(&y4, f[2]);
            for i in 0..3 {
                step.next[i][j] = y[i] + h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
            }
            for (s, yi) in [y, y2, y3, y4].iter().enumerate() {
                step.stage_v[s][j] = yi[1];
                step.stage_z[s][j] = yi[2];
            }
        }
        step
    }

    #[inline(always)]
    fn apply(&self, y: &State, f0: f64, fm: f64, f1: f64) -> State {
        let u = [y[0], y[1], y[2], f0, fm, f1];
        let dot = |row: &[f64; 6]| {
            // the state part and the load part in two independent chains
            (row[0] * u[0] + row[1] * u[1] + row[2] * u[2]) + (row[3] * u[3] + row[4] * u[4] + row[5] * u[5])
        };
        // stage inputs' velocities (the first stage is the state itself)
        let (v1, v2, v3, v4) = (y[1], dot(&self.stage_v[1]), dot(&self.stage_v[2]), dot(&self.stage_v[3]));
        let work = f0 * v1 + 2.0 * fm * (v2 + v3) + f1 * v4;
        let visc = v1 * v1 + 2.0 * (v2 * v2 + v3 * v3) + v4 * v4;
        let hyst = match self.hysteresis {
            Hysteresis::None => 0.0,
            // z' = 0: every stage has the state's z
            Hysteresis::ConstantZ => y[2] * (v1 + 2.0 * (v2 + v3) + v4),
            Hysteresis::General => {
                let (z2, z3, z4) = (dot(&self.stage_z[1]), dot(&self.stage_z[2]), dot(&self.stage_z[3]));
                y[2] * v1 + 2.0 * (z2 * v2 + z3 * v3) + z4 * v4
            }
        };
        let h6 = self.h / 6.0;
        [
            dot(&self.next[0]),
            dot(&self.next[1]),
            dot(&self.next[2]),
            y[3] + h6 * work,
            y[4] + h6 * (self.c * visc),
            y[5] + h6 * (self.ph * hyst),
        ]
    }
}

/// How a linear regime's hysteretic power ph z v is integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Hysteresis {
    /// ph = 0
    None,
    /// z' = 0 inside the regime
    ConstantZ,
    General,
}

/// An oscillator `m a + r = f` with a restoring-force law `M`.
#[derive(Debug, Clone, Copy)]
pub struct Oscillator<'m, M: RestoringForce> {
    pub mass: f64,
    pub model: &'m M,
}

impl<'m, M: RestoringForce> Oscillator<'m, M> {
    #[inline]
    fn derivative(&self, y: &State, regime: M::Regime, f: f64) -> State {
        let fr = self.model.rates(y[0], y[1], y[2], regime);
        [
            y[1],
            (f - fr.force) / self.mass,
            fr.internal_rate,
            f * y[1],
            fr.viscous_power,
            fr.hysteretic_power,
        ]
    }

    /// One classical RK4 step of length h with the load at t, t + h/2, t + h.
    #[inline]
    fn rk4(&self, y: &State, regime: M::Regime, h: f64, f0: f64, fm: f64, f1: f64) -> State {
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
    fn guard(&self, y: &State, regime: M::Regime) -> f64 {
        self.model.guard(y[0], y[1], y[2], regime)
    }

    /// Simulates from rest over the tabulated load's grid.
    pub fn simulate(&self, load: &TabulatedLoad<'_>, options: &IntegratorOptions) -> Result<Record> {
        options.validate()?;
        positive("mass", self.mass)?;
        let grid = load.grid;
        let s = load.substeps;
        debug_assert_eq!(s, options.substeps);
        let n_regular = grid.n_intervals() * s;
        let max_steps = options.max_steps.unwrap_or(10 * n_regular + 100_000);
        let n_out = grid.n_samples();

        // every output array is written by index (no per-sample push and capacity check)
        let mut rec = Record {
            t: vec![0.0; n_out],
            x: vec![0.0; n_out],
            v: vec![0.0; n_out],
            a: vec![0.0; n_out],
            r: vec![0.0; n_out],
            f: vec![0.0; n_out],
            z: vec![0.0; n_out],
            regime: vec![0; n_out],
            input_work: vec![0.0; n_out],
            viscous_energy: vec![0.0; n_out],
            hysteretic_energy: vec![0.0; n_out],
            events: Vec::new(),
            summary: Summary::default(),
        };

        let h_regular = grid.dt() / s as f64;
        let linear_step = |regime: M::Regime| self.model.linear_regime(regime).map(|law| LinearStep::new(&law, self.mass, h_regular));
        let (mut regime, z0) = self.model.initial();
        let mut linear = linear_step(regime);
        // y's address never escapes (callees get copies), so it stays in registers: a
        // state in memory would be stored and reloaded every step
        let mut y: State = [0.0, 0.0, z0, 0.0, 0.0, 0.0];
        let mut t = 0.0;
        let mut f_now = load.node[0];
        let mut on_node = true;
        let mut bp = load.breakpoints.iter().copied().peekable();
        let node_tol = 1e-9 * h_regular;
        let mut n_steps = 0usize;
        let mut n_yield = 0usize;
        let y_start = y;
        self.write_sample(&mut rec, 0, 0.0, &y_start, regime, f_now);

        // node k + 1 is substep j of output interval i (kept incrementally: no division a step)
        let (mut i_out, mut j_sub) = (0usize, 0usize);
        for k in 0..n_regular {
            j_sub += 1;
            if j_sub == s {
                (i_out, j_sub) = (i_out + 1, 0);
            }
            let t_target = substep_time(&grid, s, i_out, j_sub);
            loop {
                while bp.peek().is_some_and(|&b| b <= t + node_tol) {
                    bp.next();
                }
                // a knot within rounding of the node is the node (records sampled on the grid)
                let (t_stop, regular) = match bp.peek() {
                    Some(&b) if b < t_target - node_tol => (b, false),
                    _ => (t_target, on_node),
                };
                let h = t_stop - t;
                let f_end = if t_stop == t_target { load.node[k + 1] } else { load.force(t_stop) };
                let f_mid = if regular { load.mid[k] } else { load.force(t + 0.5 * h) };
                let trial = match (&linear, regular) {
                    (Some(map), true) => map.apply(&y, f_now, f_mid, f_end),
                    _ => self.rk4(&y, regime, h, f_now, f_mid, f_end),
                };
                n_steps += 1;
                if n_steps > max_steps {
                    return Err(BlhError::StepLimit { limit: max_steps, t });
                }
                if self.guard(&trial, regime) > 0.0 {
                    let y_start = y;
                    let (h_ev, y_ev, f_ev) = self.locate_event(load, &y_start, regime, t, h, f_now, trial, f_end);
                    y = y_ev;
                    t += h_ev;
                    f_now = f_ev;
                    on_node = false;
                    let (new_regime, kind) =
                        self.model.switch(y[0], y[1], &mut y[2], regime, f_now, self.mass);
                    if new_regime != regime {
                        linear = linear_step(new_regime);
                    }
                    regime = new_regime;
                    if let Some(kind) = kind {
                        if matches!(kind, EventKind::Yield(_)) {
                            n_yield += 1;
                        }
                        rec.events.push(Event { t, x: y[0], v: y[1], z: y[2], kind });
                        if rec.events.len() > options.max_events {
                            return Err(BlhError::EventLimit { limit: options.max_events, t });
                        }
                    }
                    continue;
                }
                y = trial;
                t = t_stop;
                f_now = f_end;
                // checked every step so a runaway is caught (and timed) where it happens
                // (the sum is finite whenever every component is; the full test only on doubt)
                if !(y[0] + y[1] + y[2] + y[3] + y[4] + y[5]).is_finite() && !crate::error::all_finite(&{ y }) {
                    return Err(BlhError::Diverged { t, reason: "the state is not finite".into() });
                }
                if let Some(reason) = self.model.divergence(y[0], y[1]) {
                    return Err(BlhError::Diverged { t, reason });
                }
                if t_stop == t_target {
                    on_node = true;
                    break;
                }
                on_node = false;
            }
            if j_sub == 0 {
                let sample = y;
                self.write_sample(&mut rec, i_out, grid.time(i_out), &sample, regime, f_now);
            }
        }
        let y_end = y;
        rec.summary = self.summarize(&rec, &y_end, n_steps, n_yield);
        Ok(rec)
    }

    /// Root-finds the step length at which the guard crosses zero (Illinois variant of
    /// regula falsi with a bisection safeguard). Returns the step length, the state just
    /// past (or on) the crossing and the load there.
    #[allow(clippy::too_many_arguments)]
    fn locate_event(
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
        let (mut lo, mut g_lo) = (0.0, self.guard(y, regime).min(0.0));
        let (mut hi, mut g_hi, mut y_hi, mut f_hi) = (h, self.guard(&trial, regime), trial, f_end);
        if g_lo == 0.0 && self.guard(y, regime) > 0.0 {
            return (0.0, *y, f0);
        }
        let tol = 4.0 * f64::EPSILON * (t.abs() + h);
        let mut side = 0i8;
        for _ in 0..200 {
            if hi - lo <= tol {
                break;
            }
            let mut m = hi - g_hi * (hi - lo) / (g_hi - g_lo);
            if !(m > lo && m < hi) {
                m = 0.5 * (lo + hi);
            }
            let f_m = load.force(t + m);
            let y_m = self.rk4(y, regime, m, f0, load.force(t + 0.5 * m), f_m);
            let g_m = self.guard(&y_m, regime);
            if g_m >= 0.0 {
                (hi, g_hi, y_hi, f_hi) = (m, g_m, y_m, f_m);
                if side == 1 {
                    g_lo *= 0.5;
                }
                side = 1;
                if g_m == 0.0 {
                    break;
                }
            } else {
                (lo, g_lo) = (m, g_m);
                if side == -1 {
                    g_hi *= 0.5;
                }
                side = -1;
            }
        }
        (hi, y_hi, f_hi)
    }

    #[inline]
    fn write_sample(&self, rec: &mut Record, i: usize, t: f64, y: &State, regime: M::Regime, f: f64) {
        let r = self.model.rates(y[0], y[1], y[2], regime).force;
        rec.t[i] = t;
        rec.x[i] = y[0];
        rec.v[i] = y[1];
        rec.a[i] = (f - r) / self.mass;
        rec.r[i] = r;
        rec.f[i] = f;
        rec.z[i] = y[2];
        rec.regime[i] = self.model.regime_code(regime);
        rec.input_work[i] = y[3];
        rec.viscous_energy[i] = y[4];
        rec.hysteretic_energy[i] = y[5];
    }

    fn summarize(&self, rec: &Record, y: &State, n_steps: usize, n_yield: usize) -> Summary {
        let peak_x = rec
            .x
            .iter()
            .chain(rec.events.iter().map(|e| &e.x))
            .fold(0.0f64, |m, x| m.max(x.abs()));
        Summary {
            x_rms: rms(&rec.x),
            v_rms: rms(&rec.v),
            r_rms: rms(&rec.r),
            peak_x,
            n_yield_events: n_yield,
            n_events: rec.events.len(),
            input_work: y[3],
            viscous_energy: y[4],
            hysteretic_energy: y[5],
            kinetic_energy: 0.5 * self.mass * y[1] * y[1],
            stored_energy: self.model.stored_energy(y[0], y[2]),
            n_steps,
        }
    }
}

#[inline]
fn axpy(y: &State, a: f64, k: &State) -> State {
    let mut out = *y;
    for i in 0..NSTATE {
        out[i] += a * k[i];
    }
    out
}

/// Root mean square of a sequence (0 for an empty one).
pub fn rms(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
}
