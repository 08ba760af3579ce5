//! Event-locating fixed-step RK4 for `m a + r(x, v, z) = f(t)` (docs/theory/integration.md).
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
            return Err(memory_limit(
                "the record (duration / dt samples x 11 arrays)",
                n * 88.0,
                Self::MAX_SAMPLES as f64 * 88.0,
            ));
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
    /// Number of output times t_i = i dt, i = 0..=n_intervals.
    pub fn n_times(&self) -> usize {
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

/// Internal step control and guards, and which arrays a record fills.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegratorOptions {
    /// RK4 steps per output interval (internal step h = dt / substeps).
    pub substeps: usize,
    /// Bound on internal steps per record (None: 10 x the regular steps + 100,000).
    pub max_steps: Option<usize>,
    /// Bound on regime switches per record (guards against chatter).
    pub max_events: usize,
    /// The arrays of each [`Record`] (the summary and the events are always complete).
    pub arrays: RecordArrays,
}

/// Which arrays a [`Record`] fills.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RecordArrays {
    /// every array (default)
    #[default]
    All,
    /// x, v and r only, what the restoring-force fit reads (the others stay empty): for
    /// ensembles that keep summaries and fits, not records
    FitInputs,
}

impl Default for IntegratorOptions {
    /// `substeps = 2` (h = 5 ms at dt = 10 ms) keeps the reference case converged to 7e-9 relative
    /// (1e-7 with one substep; see `examples/convergence.rs`), with margin for stiffer samples.
    fn default() -> Self {
        Self {
            substeps: 2,
            max_steps: None,
            max_events: 100_000,
            arrays: RecordArrays::All,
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

/// A simulated response on the output grid (under [`RecordArrays::FitInputs`] only x, v
/// and r are filled; the other arrays are empty).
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
    /// interval k has no breakpoint inside, so its step from the node is a regular one
    regular: Vec<bool>,
    /// breakpoints within this distance of a node are the node (records sampled on the grid)
    node_tol: f64,
}

impl<'a> TabulatedLoad<'a> {
    /// Most internal nodes the tabulated load may have (16 bytes a node).
    pub const MAX_NODES: usize = 50_000_000;

    pub fn new(load: &'a dyn Load, grid: TimeGrid, substeps: usize) -> Result<Self> {
        load.check_covers(grid.end())?;
        let n_nodes = grid
            .n_intervals()
            .saturating_mul(substeps)
            .saturating_add(1);
        if n_nodes > Self::MAX_NODES {
            return Err(memory_limit(
                "the tabulated load (duration / dt x substeps nodes)",
                n_nodes as f64 * 16.0,
                Self::MAX_NODES as f64 * 16.0,
            ));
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
            .collect::<Vec<f64>>();
        // the integrator's own stop rule (see `stop_point`) applied from each node
        let node_tol = 1e-9 * (grid.dt() / substeps as f64);
        let mut next_bp = 0usize;
        let regular = (0..n_nodes - 1)
            .map(|k| {
                stop_point(
                    &breakpoints,
                    &mut next_bp,
                    node_time(k),
                    node_time(k + 1),
                    node_tol,
                )
                .1
            })
            .collect();
        Ok(Self {
            load,
            grid,
            substeps,
            node,
            mid,
            breakpoints,
            regular,
            node_tol,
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
    BlhError::MemoryLimit {
        what,
        bytes: bytes as u128,
        gib: gib(bytes),
        limit_gib: gib(limit),
    }
}

/// Where a step from `t` towards the node `t_target` stops: at the first breakpoint
/// strictly between them (false: not a regular step), else at the node (true).
/// `next` indexes the first breakpoint not yet passed and is advanced past `t`.
#[inline]
fn stop_point(
    breakpoints: &[f64],
    next: &mut usize,
    t: f64,
    t_target: f64,
    tol: f64,
) -> (f64, bool) {
    while breakpoints.get(*next).is_some_and(|&b| b <= t + tol) {
        *next += 1;
    }
    match breakpoints.get(*next) {
        Some(&b) if b < t_target - tol => (b, false),
        _ => (t_target, true),
    }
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
/// `u = (x, v, z, f(t), f(t + h/2), f(t + h))`: the rows giving the new x, v, z, then the
/// v and the z of stages 2..4 (stage 1 is the state itself), from which the energy
/// quadratures follow exactly as the general RK4 forms them. The state recurrence is
/// then a few independent dot products per step instead of four right-hand sides in a
/// dependency chain.
#[derive(Debug, Clone, Copy)]
struct LinearStep {
    rows: [[f64; 6]; 9],
    c: f64,
    ph: f64,
    /// the stages' z differ from the state's (z' != 0 and ph != 0): the z rows are needed
    general: bool,
}

impl LinearStep {
    fn new(law: &LinearRegime, mass: f64, h: f64) -> Self {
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
        }
    }
}

/// Samples advanced side by side by [`simulate_group`]: one AVX2 register of f64 (8
/// lanes run the reference ensemble no faster, and leave larger remainders to run alone).
pub const LANES: usize = 4;

/// The states of L samples, component-major (`y[i][l]`: component i of lane l).
type Lanes<const L: usize> = [[f64; L]; NSTATE];

/// The linear-regime maps of L samples, laid out so that one regular step of all of
/// them is elementwise arithmetic on `[f64; L]` (which the compiler vectorizes). Each
/// lane does exactly the operations of a lone sample, so the bits do not depend on L.
#[derive(Debug, Clone, Copy)]
struct LaneMaps<const L: usize> {
    rows: [[[f64; L]; 6]; 9],
    c: [f64; L],
    ph: [f64; L],
    general: [bool; L],
}

impl<const L: usize> LaneMaps<L> {
    fn new() -> Self {
        Self {
            rows: [[[0.0; L]; 6]; 9],
            c: [0.0; L],
            ph: [0.0; L],
            general: [false; L],
        }
    }

    fn set(&mut self, lane: usize, step: &LinearStep) {
        for (r, row) in self.rows.iter_mut().zip(&step.rows) {
            for (coef, value) in r.iter_mut().zip(row) {
                coef[lane] = *value;
            }
        }
        self.c[lane] = step.c;
        self.ph[lane] = step.ph;
        self.general[lane] = step.general;
    }

    /// An all-zero map for a lane that has stopped (its state is then zero too, so no
    /// lane computes with infinities or subnormals).
    fn clear(&mut self, lane: usize) {
        self.set(
            lane,
            &LinearStep {
                rows: [[0.0; 6]; 9],
                c: 0.0,
                ph: 0.0,
                general: false,
            },
        );
    }

    /// One regular step of every lane with the shared load values at t, t + h/2, t + h.
    /// (Plain index loops, not `array::from_fn`: its closures were left as calls at 8 lanes.)
    #[inline(always)]
    #[allow(clippy::needless_range_loop, reason = "straight-line lane code")]
    fn apply(&self, y: &Lanes<L>, f0: f64, fm: f64, f1: f64, h6: f64) -> Lanes<L> {
        let dot = |r: usize| -> [f64; L] {
            let row = &self.rows[r];
            // the state part and the load part in two independent chains
            let mut out = [0.0; L];
            for l in 0..L {
                out[l] = (row[0][l] * y[0][l] + row[1][l] * y[1][l] + row[2][l] * y[2][l])
                    + (row[3][l] * f0 + row[4][l] * fm + row[5][l] * f1);
            }
            out
        };
        let (x, v, z) = (dot(0), dot(1), dot(2));
        let (v2, v3, v4) = (dot(3), dot(4), dot(5));
        // the stages' z only where some lane's law needs them (never for the BLH element)
        let constant_z = |l: usize| y[2][l] * (y[1][l] + 2.0 * (v2[l] + v3[l]) + v4[l]);
        let hyst: [f64; L] = if self.general.iter().any(|g| *g) {
            let (z2, z3, z4) = (dot(6), dot(7), dot(8));
            let mut out = [0.0; L];
            for l in 0..L {
                out[l] = if self.general[l] {
                    y[2][l] * y[1][l] + 2.0 * (z2[l] * v2[l] + z3[l] * v3[l]) + z4[l] * v4[l]
                } else {
                    constant_z(l)
                };
            }
            out
        } else {
            let mut out = [0.0; L];
            for l in 0..L {
                out[l] = constant_z(l);
            }
            out
        };
        let mut out = [[0.0; L]; NSTATE];
        for l in 0..L {
            let v1 = y[1][l];
            let work = f0 * v1 + 2.0 * fm * (v2[l] + v3[l]) + f1 * v4[l];
            let visc = v1 * v1 + 2.0 * (v2[l] * v2[l] + v3[l] * v3[l]) + v4[l] * v4[l];
            out[0][l] = x[l];
            out[1][l] = v[l];
            out[2][l] = z[l];
            out[3][l] = y[3][l] + h6 * work;
            out[4][l] = y[4][l] + h6 * (self.c[l] * visc);
            out[5][l] = y[5][l] + h6 * (self.ph[l] * hyst[l]);
        }
        out
    }
}

#[inline(always)]
fn lane<const L: usize>(y: &Lanes<L>, l: usize) -> State {
    [y[0][l], y[1][l], y[2][l], y[3][l], y[4][l], y[5][l]]
}

#[inline(always)]
fn set_lane<const L: usize>(y: &mut Lanes<L>, l: usize, s: &State) {
    for i in 0..NSTATE {
        y[i][l] = s[i];
    }
}

/// An oscillator `m a + r = f` with a restoring-force law `M`.
#[derive(Debug)]
pub struct Oscillator<'m, M: RestoringForce> {
    pub mass: f64,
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
struct Limits {
    max_steps: usize,
    max_events: usize,
}

/// The integration of one sample between nodes: everything but the state itself (which
/// the caller keeps in registers or in a lane).
struct Sample<'m, M: RestoringForce> {
    osc: Oscillator<'m, M>,
    regime: M::Regime,
    memory: M::Memory,
    linear: Option<LinearStep>,
    /// the linear maps of the regimes met so far (a switch back reuses its map)
    maps: Vec<(M::Regime, Option<LinearStep>)>,
    /// first breakpoint not yet passed
    next_bp: usize,
    n_steps: usize,
    n_yield: usize,
    /// the record fills every array (else x, v, r only)
    all: bool,
    rec: Record,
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
    pub fn simulate(
        &self,
        load: &TabulatedLoad<'_>,
        options: &IntegratorOptions,
    ) -> Result<Record> {
        let [record] = simulate_lanes(&[*self], load, options);
        record
    }

    /// Root-finds the step length at which the guard crosses zero (Illinois variant of
    /// regula falsi with a bisection safeguard). Returns the step length, the state just
    /// past (or on) the crossing and the load there.
    #[allow(clippy::too_many_arguments, reason = "hot-path state in registers")]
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

    fn summarize(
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
            stored_energy: self.model.stored_energy(y[0], y[2], memory),
            n_steps,
        }
    }
}

impl<'m, M: RestoringForce> Sample<'m, M> {
    /// A sample at rest with its record allocated (every array is written by index).
    fn new(osc: Oscillator<'m, M>, n_out: usize, h: f64, arrays: RecordArrays) -> (Self, State) {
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
    fn enter(&mut self, regime: M::Regime, h: f64) {
        self.regime = regime;
        self.linear = match self.maps.iter().find(|(r, _)| *r == regime) {
            Some((_, map)) => *map,
            None => {
                let map = self
                    .osc
                    .model
                    .linear_regime(regime)
                    .map(|law| LinearStep::new(&law, self.osc.mass, h));
                // only maps are cached: a law without them (a new branch at every event)
                // would otherwise grow the list with each event
                if map.is_some() {
                    self.maps.push((regime, map));
                }
                map
            }
        };
    }

    #[inline(always)]
    fn count_step(&mut self, t: f64, limits: &Limits) -> Result<()> {
        self.n_steps += 1;
        if self.n_steps > limits.max_steps {
            return Err(step_limit(limits.max_steps, t));
        }
        Ok(())
    }

    /// Checked every step so a runaway is caught (and timed) where it happens.
    #[inline(always)]
    fn check_state(&self, y: &State, t: f64) -> Result<()> {
        self.check_state_summed(y, y[0] + y[1] + y[2] + y[3] + y[4] + y[5], t)
    }

    /// [`Self::check_state`] with the sum of the components already formed (the lanes
    /// form it for all samples at once).
    #[inline(always)]
    fn check_state_summed(&self, y: &State, sum: f64, t: f64) -> Result<()> {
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
    fn finish_interval(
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

    #[inline]
    fn write_sample(&mut self, i: usize, t: f64, y: &State, f: f64) {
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

    fn finish(mut self, y: &State) -> Record {
        self.rec.summary =
            self.osc
                .summarize(&self.rec, y, &self.memory, self.n_steps, self.n_yield);
        self.rec
    }
}

#[cold]
fn step_limit(limit: usize, t: f64) -> BlhError {
    BlhError::StepLimit { limit, t }
}

#[cold]
fn not_finite(t: f64) -> BlhError {
    BlhError::Diverged {
        t,
        reason: "the state is not finite".into(),
    }
}

/// Simulates each oscillator from rest over the tabulated load's grid; the same records,
/// bit for bit, as [`Oscillator::simulate`] on each, but [`LANES`] samples at a time
/// share their regular steps (the BLH reference ensemble simulates about 1.2x faster
/// than one sample at a time: `cargo bench -- LANES`).
pub fn simulate_group<M: RestoringForce>(
    oscillators: &[Oscillator<'_, M>],
    load: &TabulatedLoad<'_>,
    options: &IntegratorOptions,
) -> Vec<Result<Record>> {
    let mut out = Vec::with_capacity(oscillators.len());
    let mut groups = oscillators.chunks_exact(LANES);
    for group in &mut groups {
        let group: &[Oscillator<'_, M>; LANES] = group.try_into().expect("chunks_exact");
        out.extend(simulate_lanes_dispatch(group, load, options));
    }
    for osc in groups.remainder() {
        out.push(osc.simulate(load, options));
    }
    out
}

/// [`simulate_lanes`] compiled for AVX2 where the processor has it. FMA stays off, so
/// both builds round identically.
fn simulate_lanes_dispatch<M: RestoringForce, const L: usize>(
    oscillators: &[Oscillator<'_, M>; L],
    load: &TabulatedLoad<'_>,
    options: &IntegratorOptions,
) -> [Result<Record>; L] {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn simulate_lanes_avx2<M: RestoringForce, const L: usize>(
            oscillators: &[Oscillator<'_, M>; L],
            load: &TabulatedLoad<'_>,
            options: &IntegratorOptions,
        ) -> [Result<Record>; L] {
            simulate_lanes(oscillators, load, options)
        }
        if crate::simd::has_avx2() {
            // SAFETY: the processor supports AVX2 (checked just above).
            return unsafe { simulate_lanes_avx2(oscillators, load, options) };
        }
    }
    simulate_lanes(oscillators, load, options)
}

/// [`Sample::finish_interval`] for lane `l`, then the lane's map for the regime it ended in.
#[allow(clippy::too_many_arguments, reason = "hot-path state in registers")]
#[inline(never)]
fn finish_lane<M: RestoringForce, const L: usize>(
    sample: &mut Sample<'_, M>,
    maps: &mut LaneMaps<L>,
    l: usize,
    load: &TabulatedLoad<'_>,
    y: State,
    t: f64,
    k: usize,
    t_target: f64,
    first: Option<State>,
    h_regular: f64,
    limits: &Limits,
) -> Result<State> {
    let y = sample.finish_interval(load, y, t, k, t_target, first, h_regular, limits);
    if let Some(map) = &sample.linear {
        maps.set(l, map);
    }
    y
}

/// The integrator proper: L samples node by node. A sample in a linear regime takes its
/// regular step in the shared vectorized map; any other step (a regime switch inside the
/// step, a breakpoint, a nonlinear law) is finished for that sample alone.
#[inline(always)]
fn simulate_lanes<M: RestoringForce, const L: usize>(
    oscillators: &[Oscillator<'_, M>; L],
    load: &TabulatedLoad<'_>,
    options: &IntegratorOptions,
) -> [Result<Record>; L] {
    if let Err(e) = options.validate() {
        return std::array::from_fn(|_| Err(e.clone()));
    }
    let grid = load.grid;
    let s = load.substeps;
    debug_assert_eq!(s, options.substeps);
    let n_regular = grid.n_intervals() * s;
    let limits = Limits {
        max_steps: options.max_steps.unwrap_or(10 * n_regular + 100_000),
        max_events: options.max_events,
    };
    let h_regular = grid.dt() / s as f64;
    let h6 = h_regular / 6.0;

    let mut results: [Option<Result<Record>>; L] = std::array::from_fn(|_| None);
    let mut samples: [Option<Sample<'_, M>>; L] = std::array::from_fn(|_| None);
    let mut maps = LaneMaps::<L>::new();
    let mut ys: Lanes<L> = [[0.0; L]; NSTATE];
    for (l, osc) in oscillators.iter().enumerate() {
        if let Err(e) = positive("mass", osc.mass) {
            results[l] = Some(Err(e));
            continue;
        }
        let (mut sample, y0) = Sample::new(*osc, grid.n_times(), h_regular, options.arrays);
        sample.write_sample(0, 0.0, &y0, load.node[0]);
        if let Some(map) = &sample.linear {
            maps.set(l, map);
        }
        set_lane(&mut ys, l, &y0);
        samples[l] = Some(sample);
    }

    // node k + 1 is substep j of output interval i (kept incrementally: no division a step)
    let (mut i_out, mut j_sub) = (0usize, 0usize);
    let mut t = 0.0;
    for k in 0..n_regular {
        j_sub += 1;
        if j_sub == s {
            (i_out, j_sub) = (i_out + 1, 0);
        }
        let t_target = substep_time(&grid, s, i_out, j_sub);
        let regular = load.regular[k];
        let f_end = load.node[k + 1];
        let trials = if regular {
            maps.apply(&ys, load.node[k], load.mid[k], f_end, h6)
        } else {
            ys
        };
        // each lane's finiteness test as one vector sum (finite iff every component is)
        let mut sums = [0.0; L];
        for l in 0..L {
            sums[l] = trials[0][l]
                + trials[1][l]
                + trials[2][l]
                + trials[3][l]
                + trials[4][l]
                + trials[5][l];
        }
        let mut next = trials;
        for (l, slot) in samples.iter_mut().enumerate() {
            let Some(sample) = slot else { continue };
            // the common case inline; the rest (an event, a breakpoint, a nonlinear law) cold
            // Ok(None): the vectorized trial stands (it is already in `next`)
            let step = if regular && sample.linear.is_some() {
                let trial = lane(&trials, l);
                match sample.count_step(t, &limits) {
                    Err(e) => Err(e),
                    Ok(()) if sample.osc.guard(&trial, sample.regime) > 0.0 => finish_lane(
                        sample,
                        &mut maps,
                        l,
                        load,
                        lane(&ys, l),
                        t,
                        k,
                        t_target,
                        Some(trial),
                        h_regular,
                        &limits,
                    )
                    .map(Some),
                    Ok(()) => sample
                        .check_state_summed(&trial, sums[l], t_target)
                        .map(|()| None),
                }
            } else {
                finish_lane(
                    sample,
                    &mut maps,
                    l,
                    load,
                    lane(&ys, l),
                    t,
                    k,
                    t_target,
                    None,
                    h_regular,
                    &limits,
                )
                .map(Some)
            };
            match step {
                Ok(y) => {
                    if let Some(y) = y {
                        set_lane(&mut next, l, &y);
                    }
                    if j_sub == 0 {
                        let y = lane(&next, l);
                        sample.write_sample(i_out, grid.time(i_out), &y, f_end);
                    }
                }
                Err(e) => {
                    results[l] = Some(Err(e));
                    *slot = None;
                    set_lane(&mut next, l, &[0.0; NSTATE]);
                    maps.clear(l);
                }
            }
        }
        ys = next;
        t = t_target;
    }
    for (l, slot) in samples.into_iter().enumerate() {
        if let Some(sample) = slot {
            results[l] = Some(Ok(sample.finish(&lane(&ys, l))));
        }
    }
    results.map(|r| r.expect("every lane ends with a record or an error"))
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
