//! Lanes: LANES samples advanced side by side through their regular steps, each lane
//! doing exactly the operations of a lone sample.

use super::grid::{IntegratorOptions, TimeGrid};
use super::record::Record;
use super::rk4::{Limits, LinearStep, Oscillator, Sample};
use super::tabulated::{TabulatedLoad, substep_time};
use super::{NSTATE, State};
use crate::error::{Result, positive};
use crate::model::{LinearGuard, RestoringForce};

/// The most samples [`simulate_group`] advances side by side: one AVX2 register of f64 (8
/// lanes run the reference ensemble no faster, and leave larger remainders to run alone).
/// The ensembles hand out samples in runs of this many, a multiple of every width used.
pub const LANES: usize = 4;

/// How many samples [`simulate_group`] advances side by side on this processor:
/// [`LANES`], or 2 where CPUID names an AMD Zen or Zen+ ([`crate::simd::has_split_avx2`]).
/// On a VM that presented that signature (family 17h model 01h), pairs simulated the
/// reference ensemble 3-6 % faster, though its host ran 256-bit FMA at full width
/// (`benches/peak_flops.rs`); on one that presents a Zen 2 (model 31h), four lanes take
/// about 6 % less time than pairs. Measure with `cargo bench -- "groups of"` before
/// changing it. The width changes the speed, never the records.
pub fn group_width() -> usize {
    if crate::simd::has_split_avx2() {
        2
    } else {
        LANES
    }
}

/// The states of L samples, component-major (`y[i][l]`: component i of lane l).
pub(super) type Lanes<const L: usize> = [[f64; L]; NSTATE];

/// The linear-regime maps of L samples, laid out so that one regular step of all of
/// them is elementwise arithmetic on `[f64; L]` (which the compiler vectorizes). Each
/// lane does exactly the operations of a lone sample, so the bits do not depend on L.
#[derive(Debug, Clone, Copy)]
pub(super) struct LaneMaps<const L: usize> {
    pub(super) rows: [[[f64; L]; 6]; 9],
    pub(super) c: [f64; L],
    pub(super) ph: [f64; L],
    pub(super) general: [bool; L],
    /// each lane's [`LinearGuard`] (zero where its regime has none)
    guard: [[f64; L]; 3],
}

impl<const L: usize> LaneMaps<L> {
    pub(super) fn new() -> Self {
        Self {
            rows: [[[0.0; L]; 6]; 9],
            c: [0.0; L],
            ph: [0.0; L],
            general: [false; L],
            guard: [[0.0; L]; 3],
        }
    }

    pub(super) fn set(&mut self, lane: usize, step: &LinearStep) {
        for (r, row) in self.rows.iter_mut().zip(&step.rows) {
            for (coef, value) in r.iter_mut().zip(row) {
                coef[lane] = *value;
            }
        }
        self.c[lane] = step.c;
        self.ph[lane] = step.ph;
        self.general[lane] = step.general;
        let guard = step.guard.unwrap_or_default();
        for (g, value) in self
            .guard
            .iter_mut()
            .zip([guard.abs_z, guard.v_coef, guard.constant])
        {
            g[lane] = value;
        }
    }

    /// Whether lane `l`'s trial step leaves its regime, by its linear guard (its regime has
    /// one).
    #[inline(always)]
    fn leaves(&self, l: usize, trials: &Lanes<L>) -> bool {
        let [abs_z, v_coef, constant] = &self.guard;
        let guard = LinearGuard {
            abs_z: abs_z[l],
            v_coef: v_coef[l],
            constant: constant[l],
        };
        guard.value(trials[1][l], trials[2][l]) > 0.0
    }

    /// An all-zero map for a lane that has stopped (its state is then zero too, so no
    /// lane computes with infinities or subnormals).
    pub(super) fn clear(&mut self, lane: usize) {
        self.set(
            lane,
            &LinearStep {
                rows: [[0.0; 6]; 9],
                c: 0.0,
                ph: 0.0,
                general: false,
                guard: None,
            },
        );
    }

    /// Whether some lane needs its stages' z rows (`general`): the `GENERAL` of [`Self::apply`].
    fn any_general(&self) -> bool {
        self.general.iter().any(|g| *g)
    }

    /// One regular step of every lane with the shared load values at t, t + h/2, t + h;
    /// `GENERAL` is [`Self::any_general`], fixed for a run of steps so that the common
    /// case compiles without the stages' z rows. (Plain index loops, not `array::from_fn`:
    /// its closures were left as calls at 8 lanes.)
    #[inline(always)]
    #[allow(clippy::needless_range_loop, reason = "straight-line lane code")]
    pub(super) fn apply<const GENERAL: bool>(
        &self,
        y: &Lanes<L>,
        f0: f64,
        fm: f64,
        f1: f64,
        h6: f64,
    ) -> Lanes<L> {
        debug_assert_eq!(GENERAL, self.any_general());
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
        let hyst: [f64; L] = if GENERAL {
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
pub(super) fn lane<const L: usize>(y: &Lanes<L>, l: usize) -> State {
    [y[0][l], y[1][l], y[2][l], y[3][l], y[4][l], y[5][l]]
}

#[inline(always)]
pub(super) fn set_lane<const L: usize>(y: &mut Lanes<L>, l: usize, s: &State) {
    for i in 0..NSTATE {
        y[i][l] = s[i];
    }
}

impl<M: RestoringForce> Oscillator<'_, M> {
    /// Simulates from rest over the tabulated load's grid.
    pub fn simulate(
        &self,
        load: &TabulatedLoad<'_>,
        options: &IntegratorOptions,
    ) -> Result<Record> {
        let [record] = simulate_lanes(&[*self], load, options);
        record
    }
}

/// Simulates each oscillator from rest over the tabulated load's grid; the same records,
/// bit for bit, as [`Oscillator::simulate`] on each, but [`group_width`] samples at a
/// time share their regular steps (the BLH reference ensemble simulates about 1.2x faster
/// than one sample at a time: `cargo bench -- LANES`).
pub fn simulate_group<M: RestoringForce>(
    oscillators: &[Oscillator<'_, M>],
    load: &TabulatedLoad<'_>,
    options: &IntegratorOptions,
) -> Vec<Result<Record>> {
    match group_width() {
        2 => simulate_group_of::<M, 2>(oscillators, load, options),
        _ => simulate_group_of::<M, LANES>(oscillators, load, options),
    }
}

/// [`simulate_group`] with `L` samples side by side on any processor (every `L` gives
/// the same records).
pub fn simulate_group_of<M: RestoringForce, const L: usize>(
    oscillators: &[Oscillator<'_, M>],
    load: &TabulatedLoad<'_>,
    options: &IntegratorOptions,
) -> Vec<Result<Record>> {
    let mut out = Vec::with_capacity(oscillators.len());
    let mut groups = oscillators.chunks_exact(L);
    for group in &mut groups {
        let group: &[Oscillator<'_, M>; L] = group.try_into().expect("chunks_exact");
        out.extend(simulate_lanes_dispatch(group, load, options));
    }
    for osc in groups.remainder() {
        out.push(osc.simulate(load, options));
    }
    out
}

/// [`simulate_lanes`] compiled for AVX2 where the processor has it. FMA stays off, so
/// both builds round identically.
pub(super) fn simulate_lanes_dispatch<M: RestoringForce, const L: usize>(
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
pub(super) fn finish_lane<M: RestoringForce, const L: usize>(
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
    let before = sample.linear;
    let y = sample.finish_interval(load, y, t, k, t_target, first, h_regular, limits);
    // the lane keeps the map of its last linear regime, so only a new one is copied in
    if sample.linear != before
        && let Some(map) = sample.linear_map()
    {
        maps.set(l, map);
    }
    y
}

/// Whether every lane's trial step is finite (by its component sum), stays in its regime
/// (by the lanes' linear guards) and keeps the law valid: with the run's invariants of
/// [`quiet_run`], the tests of the per-lane loop of [`simulate_lanes`], all passing.
#[inline(always)]
#[allow(clippy::needless_range_loop, reason = "straight-line lane code")]
fn quiet_trials<M: RestoringForce, const L: usize>(
    samples: &[Option<Sample<'_, M>>; L],
    maps: &LaneMaps<L>,
    trials: &Lanes<L>,
    sums: &[f64; L],
) -> bool {
    // every lane's tests, combined without a branch per lane
    let mut quiet = [true; L];
    for l in 0..L {
        quiet[l] = sums[l].is_finite() & !maps.leaves(l, trials);
    }
    quiet.iter().fold(true, |all, q| all & q)
        && samples.iter().enumerate().all(|(l, slot)| {
            slot.as_ref()
                .is_none_or(|s| s.osc.model.divergence(trials[0][l], trials[1][l]).is_none())
        })
}

/// Where the lanes are: node `k` at time `t`, substep `j_sub` of output interval `i_out`.
#[derive(Debug, Clone, Copy)]
struct Node {
    k: usize,
    i_out: usize,
    j_sub: usize,
    t: f64,
}

impl Node {
    /// Node k + 1 (its interval and substep kept incrementally: no division a step).
    #[inline(always)]
    fn next(&self, grid: &TimeGrid, substeps: usize) -> Self {
        let (i_out, j_sub) = if self.j_sub + 1 == substeps {
            (self.i_out + 1, 0)
        } else {
            (self.i_out, self.j_sub + 1)
        };
        Self {
            k: self.k + 1,
            i_out,
            j_sub,
            t: substep_time(grid, substeps, i_out, j_sub),
        }
    }
}

/// Each lane's finiteness test as one sum (finite iff every component is).
#[inline(always)]
fn lane_sums<const L: usize>(y: &Lanes<L>) -> [f64; L] {
    let mut sums = [0.0; L];
    for l in 0..L {
        sums[l] = y[0][l] + y[1][l] + y[2][l] + y[3][l] + y[4][l] + y[5][l];
    }
    sums
}

/// The common steps: from `node`, every lane alive, in a linear regime with a linear guard,
/// regular and within its step limit (tested once for the run: regimes change only off
/// it), and its trial steps quiet
/// ([`quiet_trials`]). The lanes then need no more than their step count and, on output
/// nodes, their record. The state stays in registers through the run (kept in memory
/// across the other paths, it was stored and reloaded every step). Returns the state at
/// the first step that is not quiet (or at the end), with that step's trials and their
/// sums when the step is regular.
#[inline(always)]
#[allow(clippy::type_complexity, reason = "the state and the pending trials")]
fn quiet_run<M: RestoringForce, const L: usize>(
    samples: &mut [Option<Sample<'_, M>>; L],
    maps: &LaneMaps<L>,
    load: &TabulatedLoad<'_>,
    limits: &Limits,
    h6: f64,
    node: &mut Node,
    y: Lanes<L>,
) -> (Lanes<L>, Option<(Lanes<L>, [f64; L])>) {
    // the steps every lane may still take (none if one has stopped, or its regime has no
    // linear map and guard: its steps are then all taken by the per-lane loop)
    let mut budget = usize::MAX;
    for slot in samples.iter() {
        budget = match slot {
            Some(sample) if sample.linear_map().is_some_and(|m| m.guard.is_some()) => {
                budget.min(limits.max_steps.saturating_sub(sample.n_steps))
            }
            _ => 0,
        };
    }
    if budget == 0 && samples.iter().flatten().all(|s| s.linear.is_none()) {
        // no lane has a regular step to share: the per-lane loop takes this one
        return (y, None);
    }
    let (y, taken, pending) = if maps.any_general() {
        quiet_steps::<M, L, true>(samples, maps, load, h6, node, y, budget)
    } else {
        quiet_steps::<M, L, false>(samples, maps, load, h6, node, y, budget)
    };
    for sample in samples.iter_mut().flatten() {
        sample.n_steps += taken;
    }
    (y, pending)
}

/// The steps of [`quiet_run`], at most `budget`, with [`LaneMaps::apply`]'s `GENERAL`
/// fixed for the run: the state after them, their number, and the pending step's trials.
#[inline(always)]
#[allow(clippy::type_complexity, reason = "the state and the pending trials")]
fn quiet_steps<M: RestoringForce, const L: usize, const GENERAL: bool>(
    samples: &mut [Option<Sample<'_, M>>; L],
    maps: &LaneMaps<L>,
    load: &TabulatedLoad<'_>,
    h6: f64,
    node: &mut Node,
    mut y: Lanes<L>,
    budget: usize,
) -> (Lanes<L>, usize, Option<(Lanes<L>, [f64; L])>) {
    let (grid, s) = (load.grid, load.substeps);
    let (mut taken, mut pending) = (0, None);
    // one flag per step of the grid: past its end there is no step to take
    while load.regular.get(node.k) == Some(&true) {
        let k = node.k;
        let f_end = load.node[k + 1];
        let trials = maps.apply::<GENERAL>(&y, load.node[k], load.mid[k], f_end, h6);
        let sums = lane_sums(&trials);
        if !(taken < budget && quiet_trials(samples, maps, &trials, &sums)) {
            pending = Some((trials, sums));
            break;
        }
        taken += 1;
        let next = node.next(&grid, s);
        if next.j_sub == 0 {
            let time = grid.time(next.i_out);
            for (l, slot) in samples.iter_mut().enumerate() {
                if let Some(sample) = slot {
                    sample.write_sample(next.i_out, time, &lane(&trials, l), f_end);
                }
            }
        }
        y = trials;
        *node = next;
    }
    (y, taken, pending)
}

/// The integrator proper: L samples node by node. A sample in a linear regime takes its
/// regular step in the shared vectorized map; any other step (a regime switch inside the
/// step, a breakpoint, a nonlinear law) is finished for that sample alone.
#[inline(always)]
pub(super) fn simulate_lanes<M: RestoringForce, const L: usize>(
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
    // every knot of a record inside the span is a step end of its own
    let n_knots = load.breakpoints.len();
    let limits = Limits {
        max_steps: options
            .max_steps
            .unwrap_or(10 * (n_regular + n_knots) + 100_000),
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
        if let Some(map) = sample.linear_map() {
            maps.set(l, map);
        }
        set_lane(&mut ys, l, &y0);
        samples[l] = Some(sample);
    }

    let mut node = Node {
        k: 0,
        i_out: 0,
        j_sub: 0,
        t: 0.0,
    };
    while node.k < n_regular {
        let (y, pending) = quiet_run(&mut samples, &maps, load, &limits, h6, &mut node, ys);
        ys = y;
        if node.k == n_regular {
            break;
        }
        // Step k is not quiet: the loop below repeats the tests of `quiet_run` lane by
        // lane and acts on them.
        let k = node.k;
        let next_node = node.next(&grid, s);
        let (t, t_target, i_out, j_sub) = (node.t, next_node.t, next_node.i_out, next_node.j_sub);
        let regular = load.regular[k];
        let f_end = load.node[k + 1];
        // without pending trials (a step that is not regular, or no lane linear) no lane
        // takes the inline path below, the only reader of the sums
        let (trials, sums) = pending.unwrap_or((ys, [0.0; L]));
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
        node = next_node;
    }
    for (l, slot) in samples.into_iter().enumerate() {
        if let Some(sample) = slot {
            results[l] = Some(Ok(sample.finish(&lane(&ys, l))));
        }
    }
    results.map(|r| r.expect("every lane ends with a record or an error"))
}
