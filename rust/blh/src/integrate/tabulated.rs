//! The load tabulated once on the internal nodes, its breakpoints, and where each step
//! stops.

use super::grid::TimeGrid;
use crate::error::{BlhError, Result, memory_limit};
use crate::load::Load;

/// The load on the regular internal nodes, tabulated once and shared by every sample of
/// an ensemble, plus the breakpoints inside the record.
#[derive(Debug)]
pub struct TabulatedLoad<'a> {
    pub(super) load: &'a dyn Load,
    pub(super) grid: TimeGrid,
    pub(super) substeps: usize,
    pub(crate) node: Vec<f64>,
    pub(crate) mid: Vec<f64>,
    pub(crate) breakpoints: Vec<f64>,
    /// interval k has no breakpoint inside, so its step from the node is a regular one
    pub(super) regular: Vec<bool>,
    /// breakpoints within this distance of a node are the node (records sampled on the grid)
    pub(crate) node_tol: f64,
}

impl<'a> TabulatedLoad<'a> {
    /// Most internal nodes the tabulated load may have (16 bytes a node).
    pub const MAX_NODES: usize = 50_000_000;

    /// Tabulates `load` on the internal nodes of `grid` at `substeps` steps per output
    /// interval.
    ///
    /// # Errors
    /// A load that does not cover the grid or is not finite, or a table over
    /// [`Self::MAX_NODES`].
    pub fn new(load: &'a dyn Load, grid: TimeGrid, substeps: usize) -> Result<Self> {
        load.check_covers(grid.end())?;
        let n_nodes = grid
            .n_intervals()
            .saturating_mul(substeps)
            .saturating_add(1);
        if n_nodes > Self::MAX_NODES {
            return Err(memory_limit(
                "substeps",
                "the tabulated load (duration / dt x substeps nodes)",
                n_nodes as f64 * 16.0,
                Self::MAX_NODES as f64 * 16.0,
                "use fewer substeps, a larger dt or a shorter duration",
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

    /// The output grid.
    pub fn grid(&self) -> TimeGrid {
        self.grid
    }
    /// RK4 steps per output interval.
    pub fn substeps(&self) -> usize {
        self.substeps
    }
    #[inline]
    pub(crate) fn force(&self, t: f64) -> f64 {
        self.load.force(t)
    }
}

/// Where a step from `t` towards the node `t_target` stops: at the first breakpoint
/// strictly between them (false: not a regular step), else at the node (true).
/// `next` indexes the first breakpoint not yet passed and is advanced past `t`.
#[inline]
pub(crate) fn stop_point(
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
pub(super) fn node_time(grid: &TimeGrid, substeps: usize, k: usize) -> f64 {
    substep_time(grid, substeps, k / substeps, k % substeps)
}

/// Time of substep j of output interval i.
#[inline]
pub(crate) fn substep_time(grid: &TimeGrid, substeps: usize, i: usize, j: usize) -> f64 {
    if j == 0 {
        grid.time(i)
    } else {
        grid.time(i) + j as f64 * (grid.dt() / substeps as f64)
    }
}
