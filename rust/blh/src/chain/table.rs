//! A chain's loads tabulated once on the internal nodes of one grid and substep count,
//! with the union of their breakpoints: shared by every sample of an ensemble.

use super::ChainLoad;
use crate::error::{BlhError, Result};
use crate::integrate::{TabulatedLoad, TimeGrid};

/// The base acceleration and the floor forces at one time.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct LoadPoint {
    /// a_g [m/s^2] (0 without a base acceleration)
    pub(super) ag: f64,
    /// whether a base acceleration drives the chain (a_g = 0 then adds nothing)
    pub(super) has_ag: bool,
    /// one force per floor \[N\], empty when no floor is loaded
    pub(super) f: Vec<f64>,
}

impl LoadPoint {
    #[inline]
    pub(super) fn floor(&self, i: usize) -> f64 {
        self.f.get(i).copied().unwrap_or(0.0)
    }
}

/// The loads of a chain on the internal nodes of `grid` at `substeps` steps per output
/// interval (see [`TabulatedLoad`]) and the union of their breakpoints.
#[derive(Debug)]
pub struct ChainLoadTable<'a> {
    pub(super) base: Option<TabulatedLoad<'a>>,
    /// one per floor (None: unloaded), or empty when no floor is loaded
    pub(super) floors: Vec<Option<TabulatedLoad<'a>>>,
    pub(super) breakpoints: Vec<f64>,
    pub(super) node_tol: f64,
    pub(super) grid: TimeGrid,
    pub(super) substeps: usize,
}

impl<'a> ChainLoadTable<'a> {
    /// Tabulates `load` for a chain of `n_floors` floors.
    ///
    /// # Errors
    /// A floor-force count other than 0 or `n_floors`, no load at all, a load that does
    /// not cover the grid or is not finite, or a table over the memory limit.
    pub fn new(
        load: ChainLoad<'a>,
        n_floors: usize,
        grid: TimeGrid,
        substeps: usize,
    ) -> Result<Self> {
        if !load.floor_forces.is_empty() && load.floor_forces.len() != n_floors {
            return Err(BlhError::InvalidInput {
                name: "floor_forces",
                reason: format!(
                    "{} floor forces for {n_floors} floors (one per floor, or none)",
                    load.floor_forces.len()
                ),
            });
        }
        if load.base_acceleration.is_none() && load.floor_forces.iter().all(Option::is_none) {
            return Err(BlhError::InvalidInput {
                name: "base_acceleration",
                reason: "a chain needs a base acceleration, floor forces, or both".into(),
            });
        }
        let substeps = substeps.max(1);
        let tab = |l| TabulatedLoad::new(l, grid, substeps);
        let base = load.base_acceleration.map(tab).transpose()?;
        let floors = if load.floor_forces.iter().all(Option::is_none) {
            Vec::new()
        } else {
            load.floor_forces
                .iter()
                .map(|f| f.map(tab).transpose())
                .collect::<Result<Vec<_>>>()?
        };
        let mut breakpoints: Vec<f64> = base
            .iter()
            .chain(floors.iter().flatten())
            .flat_map(|t| t.breakpoints.iter().copied())
            .collect();
        breakpoints.sort_by(f64::total_cmp);
        breakpoints.dedup();
        // the single oscillator's stop rule, so one story steps exactly as it does
        let node_tol = 1e-9 * (grid.dt() / substeps as f64);
        Ok(Self {
            base,
            floors,
            breakpoints,
            node_tol,
            grid,
            substeps,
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

    /// A point of this table's shape (the floor forces sized, all zero).
    pub(super) fn point(&self) -> LoadPoint {
        LoadPoint {
            ag: 0.0,
            has_ag: self.base.is_some(),
            f: vec![0.0; self.floors.len()],
        }
    }

    fn fill(&self, out: &mut LoadPoint, value: impl Fn(&TabulatedLoad<'_>) -> f64) {
        out.ag = self.base.as_ref().map_or(0.0, &value);
        for (slot, l) in out.f.iter_mut().zip(&self.floors) {
            *slot = l.as_ref().map_or(0.0, &value);
        }
    }

    /// The loads at internal node `q`.
    #[inline]
    pub(super) fn at_node(&self, q: usize, out: &mut LoadPoint) {
        self.fill(out, |l| l.node[q]);
    }

    /// The loads halfway through node interval `q`.
    #[inline]
    pub(super) fn at_mid(&self, q: usize, out: &mut LoadPoint) {
        self.fill(out, |l| l.mid[q]);
    }

    /// The loads at any time `t` \[s\].
    #[inline]
    pub(super) fn at(&self, t: f64, out: &mut LoadPoint) {
        self.fill(out, |l| l.force(t));
    }
}
