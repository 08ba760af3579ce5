//! Identification of restoring-force laws with memory from a record (x, v, r) sampled at a
//! uniform step: the stop-type Prandtl-Ishlinskii law by bounded linear least squares on a
//! threshold grid, and the parametric BLH element by separable least squares over x_y.
//! Both evaluate their stop operators on the record's continuous interpolant
//! ([`crate::stop::TurningPath`]). See docs/theory/memory.md.

use crate::bounded_lsq::{
    BoundedWorkspace, NormalEquations, minimize_scalar, solve_lower_bounded, solve_lower_bounded_in,
};
use crate::error::{BlhError, Result, check};
use crate::linalg::Cholesky;
use crate::params::BlhParams;
use crate::prandtl_ishlinskii::PrandtlIshlinskii;
use crate::stop::TurningPath;

/// Thresholds `rho_k = k extent / K`, k = 1..K: K equal cells of (0, extent]. One grid per
/// ensemble (`extent` = the largest |x| over its records) keeps the weights of different
/// samples comparable. The last stop saturates only at the largest excursion, so it is
/// nearly collinear with x; how close a threshold falls to a true yield point matters for
/// a bilinear truth (reference record, 16 stops: eps 0.0046 on this grid, 0.013 on the
/// cell midpoints).
///
/// # Errors
/// [`BlhError::InvalidInput`] for `n_stops` = 0 or above 1000, and
/// [`BlhError::InvalidParameter`] for an extent that is not positive and finite.
pub fn threshold_grid(n_stops: usize, extent: f64) -> Result<Vec<f64>> {
    if n_stops == 0 || n_stops > 1000 {
        return Err(BlhError::InvalidInput {
            name: "n_stops",
            reason: format!("{n_stops} stops: 1 <= K <= 1000"),
        });
    }
    if !(extent > 0.0 && extent.is_finite()) {
        return Err(BlhError::InvalidParameter {
            name: "extent",
            value: extent,
            allowed: "> 0 and finite (the largest excursion |x|) [m]",
        });
    }
    Ok((1..=n_stops)
        .map(|k| extent * k as f64 / n_stops as f64)
        .collect())
}

/// The checked record every law fit starts from.
struct Data<'a> {
    x: &'a [f64],
    v: &'a [f64],
    r: &'a [f64],
    path: TurningPath,
    /// sum (r - mean r)^2
    tss: f64,
}

impl<'a> Data<'a> {
    fn new(x: &'a [f64], v: &'a [f64], r: &'a [f64], dt: f64, n_parameters: usize) -> Result<Self> {
        if r.len() != x.len() {
            return Err(BlhError::InvalidInput {
                name: "r",
                reason: format!("r has {} points, x has {}", r.len(), x.len()),
            });
        }
        if !crate::error::all_finite(r) {
            return Err(BlhError::InvalidInput {
                name: "r",
                reason: "r must be finite".into(),
            });
        }
        if x.len() < 2 * n_parameters {
            return Err(BlhError::TooFewPoints {
                n_points: x.len(),
                n_coef: n_parameters,
            });
        }
        let path = TurningPath::new(x, v, dt)?;
        let mean = r.iter().sum::<f64>() / r.len() as f64;
        let tss: f64 = r.iter().map(|ri| (ri - mean) * (ri - mean)).sum();
        if !(tss > 0.0 && tss.is_finite()) {
            return Err(BlhError::ZeroRange {
                name: "r",
                value: r[0],
            });
        }
        if x.iter().all(|xi| *xi == x[0]) {
            return Err(BlhError::ZeroRange {
                name: "x",
                value: x[0],
            });
        }
        Ok(Self { x, v, r, path, tss })
    }

    fn extent(&self) -> f64 {
        self.path.values.iter().fold(0.0f64, |m, x| m.max(x.abs()))
    }

    /// Sum of squared residuals of the linear model `columns * beta` (column-major).
    fn ssr(&self, columns: &[f64], beta: &[f64]) -> f64 {
        let n = self.r.len();
        (0..n)
            .map(|i| {
                let fit: f64 = beta
                    .iter()
                    .enumerate()
                    .map(|(j, b)| b * columns[j * n + i])
                    .sum();
                (self.r[i] - fit) * (self.r[i] - fit)
            })
            .sum()
    }
}

/// sigma^2 (A_F^T A_F)^-1 of the free variables (others fixed at their bounds), embedded in
/// the full p x p matrix with zero rows and columns for the fixed ones.
fn free_covariance(eq: &NormalEquations, free: &[bool], sigma2: f64) -> Option<Vec<f64>> {
    let p = eq.p;
    let idx: Vec<usize> = (0..p).filter(|&j| free[j]).collect();
    let m = idx.len();
    if m == 0 {
        return Some(vec![0.0; p * p]);
    }
    let scale: Vec<f64> = idx.iter().map(|&j| eq.gram[j * p + j].sqrt()).collect();
    let sub: Vec<f64> = (0..m * m)
        .map(|k| eq.gram[idx[k / m] * p + idx[k % m]] / (scale[k / m] * scale[k % m]))
        .collect();
    let inv = Cholesky::new(&sub, m)?.inverse();
    let mut out = vec![0.0; p * p];
    for a in 0..m {
        for b in 0..m {
            out[idx[a] * p + idx[b]] = sigma2 * inv[a * m + b] / (scale[a] * scale[b]);
        }
    }
    Some(out)
}

/// Options of [`fit_prandtl_ishlinskii`].
#[derive(Debug, Clone, PartialEq)]
pub struct PiFitOptions {
    /// the stop thresholds rho_k \[m\], strictly increasing (see [`threshold_grid`])
    pub thresholds: Vec<f64>,
    /// lower bound of a as a fraction of the record's secant stiffness rms(r) / rms(x): a
    /// strictly positive spring keeps responses bounded under bounded loads
    pub min_stiffness_fraction: f64,
    /// lower bound of c as a fraction of rms(r) / rms(v)
    pub min_damping_fraction: f64,
    /// ridge weight on the stop weights w_k, relative to each stop column's own norm
    /// (0: the plain bounded fit); a and c are not penalized
    pub ridge: f64,
}

impl PiFitOptions {
    /// K thresholds on [`threshold_grid`] over `extent`, bounds at 1e-4 of the secant values.
    pub fn uniform(n_stops: usize, extent: f64) -> Result<Self> {
        Ok(Self {
            thresholds: threshold_grid(n_stops, extent)?,
            min_stiffness_fraction: 1e-4,
            min_damping_fraction: 1e-4,
            ridge: 0.0,
        })
    }
}

/// An identified Prandtl-Ishlinskii law and its diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct PiFit {
    /// the identified law
    pub model: PrandtlIshlinskii,
    /// mean((r - rhat)^2) / var(r)
    pub nmse: f64,
    /// sqrt(nmse)
    pub eps: f64,
    /// parameters in the order (a, w_1..w_K, c)
    pub parameters: Vec<f64>,
    /// sigma^2 (A^T A)^-1 over the parameters off their bounds (row-major; zero rows and
    /// columns for parameters held at a bound)
    pub covariance: Option<Vec<f64>>,
    /// parameter held at its lower bound
    pub at_bound: Vec<bool>,
    /// stop k never saturated on the record: its column is collinear with x and its weight
    /// is not identifiable from this record
    pub unsaturated: Vec<bool>,
    /// the active-set iteration converged
    pub converged: bool,
}

/// Fits `r = a x + sum_k w_k S_{rho_k}\[x\] + c v` with `w_k >= 0` and `a`, `c` at least their
/// small positive bounds, to a record from rest sampled at step `dt` \[s\].
///
/// # Errors
/// Invalid arrays, thresholds or bounds ([`BlhError::InvalidInput`],
/// [`BlhError::InvalidParameter`]), a record shorter than twice the parameter count
/// ([`BlhError::TooFewPoints`]), or a record that does not move ([`BlhError::ZeroRange`]).
pub fn fit_prandtl_ishlinskii(
    x: &[f64],
    v: &[f64],
    r: &[f64],
    dt: f64,
    options: &PiFitOptions,
) -> Result<PiFit> {
    let k = options.thresholds.len();
    let p = k + 2;
    let data = Data::new(x, v, r, dt, p)?;
    let n = x.len();
    let (columns, lower, unsaturated) = pi_design(&data, options)?;
    let mut eq = NormalEquations::from_columns(&columns, p, r);
    penalize_stop_weights(&mut eq, options.ridge)?;
    let sol = solve_lower_bounded(&eq, &lower);
    let ssr = data.ssr(&columns, &sol.x);
    let nmse = ssr / data.tss;
    let dof = n
        .saturating_sub(sol.free.iter().filter(|f| **f).count())
        .max(1);
    let covariance = free_covariance(&eq, &sol.free, ssr / dof as f64);
    let model = PrandtlIshlinskii::new(
        sol.x[0],
        options.thresholds.clone(),
        sol.x[1..=k].to_vec(),
        sol.x[k + 1],
    )?;
    Ok(PiFit {
        model,
        nmse,
        eps: nmse.sqrt(),
        at_bound: sol.free.iter().map(|f| !f).collect(),
        parameters: sol.x,
        covariance,
        unsaturated,
        converged: sol.converged,
    })
}

/// Adds the ridge to the stop weights' diagonal entries (1..=K of a, w_1..w_K, c), relative
/// to each stop column's own squared norm; a and c stay unpenalized.
fn penalize_stop_weights(eq: &mut NormalEquations, ridge: f64) -> Result<()> {
    check("ridge", ridge, |x| x >= 0.0, "finite and >= 0")?;
    let p = eq.p;
    for j in 1..p - 1 {
        eq.gram[j * p + j] *= 1.0 + ridge;
    }
    Ok(())
}

/// The Prandtl-Ishlinskii design on a checked record: columns x, S_1..S_K, v
/// (column-major), the lower bounds and the stops that never saturate.
fn pi_design(data: &Data<'_>, options: &PiFitOptions) -> Result<(Vec<f64>, Vec<f64>, Vec<bool>)> {
    for (name, value) in [
        ("min_stiffness_fraction", options.min_stiffness_fraction),
        ("min_damping_fraction", options.min_damping_fraction),
    ] {
        if !(0.0..1.0).contains(&value) {
            return Err(BlhError::InvalidParameter {
                name,
                value,
                allowed: "in [0, 1) (a fraction of the record's secant value)",
            });
        }
    }
    // validates the thresholds (weights are checked again on the result)
    PrandtlIshlinskii::new(
        1.0,
        options.thresholds.clone(),
        vec![0.0; options.thresholds.len()],
        0.0,
    )?;
    let (x, v, r) = (data.x, data.v, data.r);
    let k = options.thresholds.len();
    let p = k + 2;
    let n = x.len();
    let mut columns = vec![0.0; n * p];
    columns[..n].copy_from_slice(x);
    let unsaturated = data
        .path
        .stop_columns(&options.thresholds, &mut columns[n..(k + 1) * n])
        .into_iter()
        .map(|saturated| !saturated)
        .collect();
    columns[(k + 1) * n..].copy_from_slice(v);
    let [rx, rv, rr] = crate::integrate::rms_of([x, v, r]);
    let mut lower = vec![0.0; p];
    lower[0] = if rx > 0.0 {
        options.min_stiffness_fraction * rr / rx
    } else {
        0.0
    };
    lower[k + 1] = if rv > 0.0 {
        options.min_damping_fraction * rr / rv
    } else {
        0.0
    };
    Ok((columns, lower, unsaturated))
}

/// The normalized error of a Prandtl-Ishlinskii law fitted on the first `n_train` samples
/// of the record and evaluated on the rest (the stops run over the whole record, so the
/// held-out part starts from the memory the training part left): the cross-validation
/// score of [`select_n_stops`].
///
/// # Errors
/// As [`fit_prandtl_ishlinskii`], and [`BlhError::InvalidInput`] when the training part has
/// fewer than twice the parameter count of samples or the held-out part fewer than 10.
pub fn holdout_nmse_prandtl_ishlinskii(
    x: &[f64],
    v: &[f64],
    r: &[f64],
    dt: f64,
    options: &PiFitOptions,
    n_train: usize,
) -> Result<f64> {
    let p = options.thresholds.len() + 2;
    let data = Data::new(x, v, r, dt, p)?;
    let n = x.len();
    let n_held = n - n_train.min(n);
    if n_train < 2 * p || n_held < 10 {
        return Err(BlhError::InvalidInput {
            name: "holdout_fraction",
            reason: format!("{n_train} training and {n_held} held-out samples for {p} parameters"),
        });
    }
    let (columns, lower, _) = pi_design(&data, options)?;
    let train: Vec<f64> = (0..p)
        .flat_map(|j| columns[j * n..j * n + n_train].iter().copied())
        .collect();
    let mut eq = NormalEquations::from_columns(&train, p, &r[..n_train]);
    penalize_stop_weights(&mut eq, options.ridge)?;
    let sol = solve_lower_bounded(&eq, &lower);
    let held = &r[n_train..];
    let mean = held.iter().sum::<f64>() / held.len() as f64;
    let (mut ssr, mut tss) = (0.0, 0.0);
    for (i, &ri) in held.iter().enumerate() {
        let row = n_train + i;
        let fit: f64 = sol
            .x
            .iter()
            .enumerate()
            .map(|(j, b)| b * columns[j * n + row])
            .sum();
        ssr += (ri - fit) * (ri - fit);
        tss += (ri - mean) * (ri - mean);
    }
    Ok(if tss > 0.0 { ssr / tss } else { f64::INFINITY })
}

/// The stop count chosen by hold-out cross-validation.
#[derive(Debug, Clone, PartialEq)]
pub struct StopSelection {
    /// the chosen K: the smallest candidate whose median held-out nmse is within 10 % of
    /// the best one (fewer stops for no real loss)
    pub n_stops: usize,
    /// the candidate stop counts
    pub candidates: Vec<usize>,
    /// median over the records of the held-out nmse, per candidate
    pub holdout_nmse: Vec<f64>,
}

/// The median over `records` of the held-out nmse of `options` (each record fitted on its
/// first `1 - holdout_fraction`).
fn median_holdout_nmse(
    records: &[(&[f64], &[f64], &[f64])],
    dt: f64,
    options: &PiFitOptions,
    holdout_fraction: f64,
) -> Result<f64> {
    let mut per = records
        .iter()
        .map(|(x, v, r)| {
            let n_train = ((1.0 - holdout_fraction) * x.len() as f64).round() as usize;
            holdout_nmse_prandtl_ishlinskii(x, v, r, dt, options, n_train)
        })
        .collect::<Result<Vec<f64>>>()?;
    per.sort_by(f64::total_cmp);
    Ok(per[per.len() / 2])
}

fn check_selection(n_records: usize, n_candidates: usize, holdout_fraction: f64) -> Result<()> {
    if n_candidates == 0 || n_records == 0 {
        return Err(BlhError::InvalidInput {
            name: "candidates",
            reason: "at least one candidate and one record are needed".into(),
        });
    }
    if !(holdout_fraction > 0.0 && holdout_fraction < 0.9) {
        return Err(BlhError::InvalidParameter {
            name: "holdout_fraction",
            value: holdout_fraction,
            allowed: "in (0, 0.9)",
        });
    }
    Ok(())
}

/// Chooses K for a set of records `(x, v, r)` sharing one grid over `extent`: each
/// candidate is fitted on the first `1 - holdout_fraction` of every record and scored on
/// the rest.
///
/// # Errors
/// No candidates or records, a hold-out fraction outside (0, 0.9), or a record's own error.
pub fn select_n_stops(
    records: &[(&[f64], &[f64], &[f64])],
    dt: f64,
    extent: f64,
    candidates: &[usize],
    holdout_fraction: f64,
) -> Result<StopSelection> {
    check_selection(records.len(), candidates.len(), holdout_fraction)?;
    let scores = candidates
        .iter()
        .map(|&k| {
            let options = PiFitOptions::uniform(k, extent)?;
            median_holdout_nmse(records, dt, &options, holdout_fraction)
        })
        .collect::<Result<Vec<f64>>>()?;
    let best = scores.iter().copied().fold(f64::INFINITY, f64::min);
    let chosen = candidates
        .iter()
        .zip(&scores)
        .filter(|(_, s)| **s <= 1.1 * best)
        .map(|(k, _)| *k)
        .min()
        .expect("the best candidate qualifies");
    Ok(StopSelection {
        n_stops: chosen,
        candidates: candidates.to_vec(),
        holdout_nmse: scores,
    })
}

/// The stop-weight ridge chosen by forward hold-out cross-validation.
#[derive(Debug, Clone, PartialEq)]
pub struct RidgeSelection {
    /// the candidate with the smallest median held-out nmse (the first, on a tie)
    pub ridge: f64,
    /// the candidate ridge weights
    pub candidates: Vec<f64>,
    /// median over the records of the held-out nmse, per candidate
    pub holdout_nmse: Vec<f64>,
}

/// Chooses the stop-weight ridge of a Prandtl-Ishlinskii fit (`options.ridge` is replaced by
/// each candidate in turn) for a set of records: each candidate is fitted on the first
/// `1 - holdout_fraction` of every record and scored on the rest. The hold-out is forward
/// in time, as the stops carry memory: the held-out part starts from the state the
/// training part left, which a random split would break.
///
/// # Errors
/// No candidates or records, a negative or non-finite candidate, a hold-out fraction
/// outside (0, 0.9), or a record's own error.
pub fn select_stop_ridge(
    records: &[(&[f64], &[f64], &[f64])],
    dt: f64,
    options: &PiFitOptions,
    candidates: &[f64],
    holdout_fraction: f64,
) -> Result<RidgeSelection> {
    check_selection(records.len(), candidates.len(), holdout_fraction)?;
    let scores = candidates
        .iter()
        .map(|&ridge| {
            check(
                "candidates",
                ridge,
                |x| x >= 0.0,
                "finite ridge weights >= 0",
            )?;
            let options = PiFitOptions {
                ridge,
                ..options.clone()
            };
            median_holdout_nmse(records, dt, &options, holdout_fraction)
        })
        .collect::<Result<Vec<f64>>>()?;
    let best = (0..scores.len())
        .min_by(|&a, &b| scores[a].total_cmp(&scores[b]))
        .expect("at least one candidate");
    Ok(RidgeSelection {
        ridge: candidates[best],
        candidates: candidates.to_vec(),
        holdout_nmse: scores,
    })
}

/// Options of [`fit_bilinear`].
#[derive(Debug, Clone, PartialEq)]
pub struct BlhFitOptions {
    /// points of the coarse search over x_y in (0, max |x|]
    pub grid_points: usize,
    /// relative tolerance of the Brent refinement of x_y
    pub xtol: f64,
    /// the oscillator mass the record's r belongs to (kept in the identified parameters)
    pub mass: f64,
}

impl Default for BlhFitOptions {
    fn default() -> Self {
        Self {
            grid_points: 24,
            xtol: 1e-6,
            mass: 1.0,
        }
    }
}

/// An identified BLH element and its diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct BlhFit {
    /// the identified element (with the record's mass)
    pub params: BlhParams,
    /// mean((r - rhat)^2) / var(r)
    pub nmse: f64,
    /// sqrt(nmse)
    pub eps: f64,
    /// standard errors of (x_y, k1, k2, c1, c2), from the Gauss-Newton covariance at the
    /// optimum (x_y's column by central differences); NaN where it does not exist
    pub standard_errors: [f64; 5],
    /// the record never reached yield: `params.yield_displacement` is only a lower bound
    /// (max |x|), and k2, c2 are not identified
    pub censored: bool,
    /// objective evaluations of the search
    pub evaluations: usize,
}

/// Columns x, z, v (elastic), v (yielding) of the BLH law at yield displacement `xy`.
fn blh_columns(data: &Data<'_>, xy: f64, columns: &mut [f64]) {
    let n = data.x.len();
    columns[..n].copy_from_slice(data.x);
    let (head, tail) = columns.split_at_mut(2 * n);
    data.path.stop(xy, 0.0, &mut head[n..]);
    let z = &head[n..];
    let (ve, vy) = tail.split_at_mut(n);
    for i in 0..n {
        let yielding = z[i].abs() >= xy && data.v[i] * z[i] >= 0.0;
        (ve[i], vy[i]) = if yielding {
            (0.0, data.v[i])
        } else {
            (data.v[i], 0.0)
        };
    }
}

/// The separable objective at x_y for the search: the normal equations of the columns
/// x, z, v (elastic), v (yielding) accumulated in one pass over the record (no columns
/// stored), the bounded solve, and the residual from r^T r - 2 b^T beta + beta^T G beta.
/// That form cancels for a close fit (about 1e-16 r^T r of noise), which the search
/// tolerates; the chosen point is evaluated again with explicit residuals.
fn blh_objective(data: &Data<'_>, xy: f64, z: &mut [f64], ws: &mut BoundedWorkspace) -> f64 {
    data.path.stop(xy, 0.0, z);
    // Gram entries over (x, z, ve, vy); ve * vy = 0
    let (mut xx, mut xz, mut xe, mut xv, mut zz, mut ze, mut zv, mut ee, mut vv) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut xr, mut zr, mut er, mut vr, mut rr) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (((&xi, &zi), &vi), &ri) in data.x.iter().zip(z.iter()).zip(data.v).zip(data.r) {
        xx += xi * xi;
        xz += xi * zi;
        zz += zi * zi;
        xr += xi * ri;
        zr += zi * ri;
        rr += ri * ri;
        if zi.abs() >= xy && vi * zi >= 0.0 {
            xv += xi * vi;
            zv += zi * vi;
            vv += vi * vi;
            vr += vi * ri;
        } else {
            xe += xi * vi;
            ze += zi * vi;
            ee += vi * vi;
            er += vi * ri;
        }
    }
    let eq = NormalEquations {
        gram: vec![
            xx, xz, xe, xv, xz, zz, ze, zv, xe, ze, ee, 0.0, xv, zv, 0.0, vv,
        ],
        rhs: vec![xr, zr, er, vr],
        p: 4,
    };
    let beta = solve_lower_bounded_in(&eq, &[0.0; 4], ws).x;
    let quad: f64 = (0..4)
        .map(|i| beta[i] * (0..4).map(|j| eq.gram[i * 4 + j] * beta[j]).sum::<f64>())
        .sum();
    let ssr = rr - 2.0 * (0..4).map(|i| beta[i] * eq.rhs[i]).sum::<f64>() + quad;
    if ssr.is_finite() {
        ssr.max(0.0)
    } else {
        f64::INFINITY
    }
}

/// `(k2, k1 - k2, c1, c2) >= 0` at fixed x_y, and the sum of squared residuals.
fn blh_inner(
    data: &Data<'_>,
    xy: f64,
    columns: &mut [f64],
) -> (Vec<f64>, f64, Vec<bool>, NormalEquations) {
    blh_columns(data, xy, columns);
    let eq = NormalEquations::from_columns(columns, 4, data.r);
    let sol = solve_lower_bounded(&eq, &[0.0; 4]);
    let ssr = data.ssr(columns, &sol.x);
    (sol.x, ssr, sol.free, eq)
}

/// Fits the BLH element `r = k2 x + (k1 - k2) S_{x_y}\[x\] + c(regime) v` by separable least
/// squares: for each x_y the force is linear in (k2, k1 - k2, c1, c2), solved with
/// `k2 >= 0`, `k1 >= k2`, `c1, c2 >= 0`; x_y is searched on a grid over (0, max |x|]
/// (zoomed towards 0 while its first point is the best) and refined by Brent's method
/// (the objective has kinks where a sample changes regime).
///
/// # Errors
/// As [`fit_prandtl_ishlinskii`], and [`BlhError::InvalidParameter`] for `grid_points` < 4,
/// a tolerance outside (0, 0.1) or a non-positive mass.
pub fn fit_bilinear(
    x: &[f64],
    v: &[f64],
    r: &[f64],
    dt: f64,
    options: &BlhFitOptions,
) -> Result<BlhFit> {
    if !(4..=100_000).contains(&options.grid_points) {
        return Err(BlhError::InvalidParameter {
            name: "grid_points",
            value: options.grid_points as f64,
            allowed: "4 to 100000",
        });
    }
    if !(options.xtol > 0.0 && options.xtol < 0.1) {
        return Err(BlhError::InvalidParameter {
            name: "xtol",
            value: options.xtol,
            allowed: "in (0, 0.1) (relative to max |x|)",
        });
    }
    if !(options.mass > 0.0 && options.mass.is_finite()) {
        return Err(BlhError::InvalidParameter {
            name: "mass",
            value: options.mass,
            allowed: "> 0 and finite [kg]",
        });
    }
    let data = Data::new(x, v, r, dt, 5)?;
    let n = x.len();
    let extent = data.extent();
    let mut columns = vec![0.0; 4 * n];
    let mut z = vec![0.0; n];
    let mut ws = BoundedWorkspace::default();
    let m = options.grid_points;
    // The grid spans (0, top]. A best first point leaves (0, top / m) unsearched, so the
    // grid zooms into (0, 2 top / m] until the best point has a grid neighbour below it, or
    // the spacing is below the tolerance: a yield displacement under a grid step of a
    // strongly yielding record is then found, not clipped to the first cell.
    let mut top = extent;
    let mut evaluations = 0;
    let (best, grid) = loop {
        let grid: Vec<f64> = (1..=m).map(|i| top * i as f64 / m as f64).collect();
        let values: Vec<f64> = grid
            .iter()
            .map(|&xy| blh_objective(&data, xy, &mut z, &mut ws))
            .collect();
        evaluations += m;
        let best = (0..m)
            .min_by(|&a, &b| values[a].total_cmp(&values[b]))
            .expect("grid is not empty");
        if best > 0 || grid[0] <= options.xtol * extent {
            break (best, grid);
        }
        top = grid[1];
    };
    let mut xy = extent;
    let mut censored = top == extent && best == m - 1;
    if !censored {
        let lo = if best == 0 {
            0.25 * grid[0]
        } else {
            grid[best - 1]
        };
        // a zoomed grid's last point ties the coarser grid's best: the bracket ends there
        let hi = grid[(best + 1).min(m - 1)];
        let (found, _, evals) = minimize_scalar(
            |xy| blh_objective(&data, xy, &mut z, &mut ws),
            lo,
            hi,
            options.xtol * extent,
            200,
        );
        evaluations += evals;
        // x_y = max |x| is the elastic model (the stop never saturates). When it fits as well
        // as the best yield point, within ten times the residual variance (plus rounding),
        // the record does not show yield: x_y is censored at max |x|. Both with explicit
        // residuals.
        let j_best = blh_inner(&data, found, &mut columns).1;
        let j_elastic = blh_inner(&data, extent, &mut columns).1;
        censored = j_elastic - j_best <= 10.0 * j_elastic / (n - 4) as f64 + 1e-18 * data.tss;
        if !censored {
            xy = found;
        }
    }
    let (beta, ssr, free, _) = blh_inner(&data, xy, &mut columns);
    let nmse = ssr / data.tss;
    let (k2, dk, c1, c2) = (beta[0], beta[1], beta[2], beta[3]);
    let params = BlhParams {
        mass: options.mass,
        yield_displacement: xy,
        k1: k2 + dk,
        k2,
        c1,
        c2,
    };
    let standard_errors = if censored {
        [f64::NAN; 5]
    } else {
        blh_standard_errors(&data, xy, &beta, &free, ssr)
    };
    Ok(BlhFit {
        params,
        nmse,
        eps: nmse.sqrt(),
        standard_errors,
        censored,
        evaluations,
    })
}

/// Gauss-Newton standard errors of (x_y, k1, k2, c1, c2) at the optimum.
fn blh_standard_errors(
    data: &Data<'_>,
    xy: f64,
    beta: &[f64],
    free: &[bool],
    ssr: f64,
) -> [f64; 5] {
    let n = data.x.len();
    let mut columns = vec![0.0; 4 * n];
    let model = |xy: f64, columns: &mut [f64]| -> Vec<f64> {
        blh_columns(data, xy, columns);
        (0..n)
            .map(|i| (0..4).map(|j| beta[j] * columns[j * n + i]).sum())
            .collect()
    };
    let h = 1e-6 * xy;
    let up = model(xy + h, &mut columns);
    let down = model(xy - h, &mut columns);
    blh_columns(data, xy, &mut columns);
    // Jacobian columns: d rhat / d x_y, then the free linear parameters
    let mut jac: Vec<f64> = up
        .iter()
        .zip(&down)
        .map(|(a, b)| (a - b) / (2.0 * h))
        .collect();
    let idx: Vec<usize> = (0..4).filter(|&j| free[j]).collect();
    for &j in &idx {
        jac.extend_from_slice(&columns[j * n..(j + 1) * n]);
    }
    let q = 1 + idx.len();
    let eq = NormalEquations::from_columns(&jac, q, data.r);
    let sigma2 = ssr / (n.saturating_sub(q).max(1)) as f64;
    let Some(cov) = free_covariance(&eq, &vec![true; q], sigma2) else {
        return [f64::NAN; 5];
    };
    // full covariance over (x_y, k2, dk, c1, c2), zero for parameters at a bound
    let mut full = [[0.0; 5]; 5];
    let pos = |j: usize| {
        if j == 0 {
            Some(0)
        } else {
            idx.iter().position(|&i| i == j - 1).map(|p| p + 1)
        }
    };
    for (a, row) in full.iter_mut().enumerate() {
        for (b, entry) in row.iter_mut().enumerate() {
            if let (Some(pa), Some(pb)) = (pos(a), pos(b)) {
                *entry = cov[pa * q + pb];
            }
        }
    }
    let var_k1 = full[1][1] + full[2][2] + 2.0 * full[1][2];
    [full[0][0], var_k1, full[1][1], full[3][3], full[4][4]].map(|v| v.max(0.0).sqrt())
}

/// Options of [`fit_bouc_wen`].
#[derive(Debug, Clone, PartialEq)]
pub struct BoucWenFitOptions {
    /// objective evaluations allowed per start of the simplex search
    pub max_evaluations: usize,
    /// starting values of the ultimate z as fractions of max |x| (one search each)
    pub starts: Vec<f64>,
    /// RK4 steps in x per monotone piece of the record when z is reconstructed
    pub substeps: usize,
}

impl Default for BoucWenFitOptions {
    fn default() -> Self {
        Self {
            max_evaluations: 800,
            starts: vec![0.15, 0.4, 0.8],
            substeps: 4,
        }
    }
}

/// An identified Bouc-Wen law and its diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct BoucWenFit {
    /// the identified law
    pub model: crate::bouc_wen::BoucWen,
    /// mean((r - rhat)^2) / var(r)
    pub nmse: f64,
    /// sqrt(nmse)
    pub eps: f64,
    /// the simplex search met its tolerance within `max_evaluations`
    pub converged: bool,
    /// why not, when it did not converge
    pub message: String,
    /// evaluations of the objective
    pub evaluations: usize,
}

/// z of a Bouc-Wen law along the record: the law is rate-independent, so
/// `dz/dx = 1 - (beta sgn(dx) sgn(z) + gamma) |z|^n` is integrated in x over each monotone
/// piece of the record's interpolant (RK4, `substeps` steps a piece).
fn bouc_wen_z(path: &TurningPath, beta: f64, gamma: f64, n: f64, substeps: usize, out: &mut [f64]) {
    let power = |z: f64| {
        let a = z.abs();
        if n == n.trunc() && n <= 16.0 {
            a.powi(n as i32)
        } else {
            a.powf(n)
        }
    };
    let rate = |z: f64, s: f64| 1.0 - (beta * s * z.signum() + gamma) * power(z);
    let mut z = 0.0f64;
    let mut prev = path.values[0];
    let mut next_sample = 0;
    for (j, &xj) in path.values.iter().enumerate() {
        let dx = xj - prev;
        if dx != 0.0 {
            let s = dx.signum();
            let h = dx / substeps as f64;
            for _ in 0..substeps {
                let k1 = rate(z, s);
                let k2 = rate(z + 0.5 * h * k1, s);
                let k3 = rate(z + 0.5 * h * k2, s);
                let k4 = rate(z + h * k3, s);
                z += h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4);
            }
        }
        prev = xj;
        if path.sample_index[next_sample] == j {
            out[next_sample] = z;
            next_sample += 1;
        }
    }
}

/// Nelder-Mead on `f` from `x0` with initial steps `step`; returns (x, f(x), evaluations,
/// converged).
fn nelder_mead(
    mut f: impl FnMut(&[f64]) -> f64,
    x0: &[f64],
    step: f64,
    max_eval: usize,
    ftol: f64,
) -> (Vec<f64>, f64, usize, bool) {
    let d = x0.len();
    let mut simplex: Vec<Vec<f64>> = (0..=d)
        .map(|i| {
            let mut p = x0.to_vec();
            if i > 0 {
                p[i - 1] += step;
            }
            p
        })
        .collect();
    let mut values: Vec<f64> = simplex.iter().map(|p| f(p)).collect();
    let mut evals = d + 1;
    loop {
        let mut order: Vec<usize> = (0..=d).collect();
        order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
        simplex = order.iter().map(|&i| simplex[i].clone()).collect();
        values = order.iter().map(|&i| values[i]).collect();
        let spread = values[d] - values[0];
        let size = simplex
            .iter()
            .skip(1)
            .map(|p| {
                p.iter()
                    .zip(&simplex[0])
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        if spread <= ftol * values[0].abs().max(f64::MIN_POSITIVE) && size <= 1e-7 {
            return (simplex[0].clone(), values[0], evals, true);
        }
        if size <= 1e-12 || spread <= 1e-300 {
            return (simplex[0].clone(), values[0], evals, true);
        }
        if evals >= max_eval {
            return (simplex[0].clone(), values[0], evals, false);
        }
        let centroid: Vec<f64> = (0..d)
            .map(|k| simplex[..d].iter().map(|p| p[k]).sum::<f64>() / d as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            (0..d)
                .map(|k| centroid[k] + t * (simplex[d][k] - centroid[k]))
                .collect()
        };
        let reflected = along(-1.0);
        let fr = f(&reflected);
        evals += 1;
        if fr < values[0] {
            let expanded = along(-2.0);
            let fe = f(&expanded);
            evals += 1;
            (simplex[d], values[d]) = if fe < fr {
                (expanded, fe)
            } else {
                (reflected, fr)
            };
        } else if fr < values[d - 1] {
            (simplex[d], values[d]) = (reflected, fr);
        } else {
            let (contracted, fc) = if fr < values[d] {
                let c = along(-0.5);
                let fc = f(&c);
                (c, fc)
            } else {
                let c = along(0.5);
                let fc = f(&c);
                (c, fc)
            };
            evals += 1;
            if fc < values[d].min(fr) {
                (simplex[d], values[d]) = (contracted, fc);
            } else {
                for i in 1..=d {
                    let shrunk: Vec<f64> = (0..d)
                        .map(|k| simplex[0][k] + 0.5 * (simplex[i][k] - simplex[0][k]))
                        .collect();
                    values[i] = f(&shrunk);
                    simplex[i] = shrunk;
                    evals += 1;
                }
            }
        }
    }
}

/// Fits the Bouc-Wen law (A = 1) by separable least squares: for given (beta, gamma, n)
/// the force is linear in (alpha k, (1 - alpha) k, c), solved with all three >= 0; the
/// nonlinear parameters are searched by Nelder-Mead in a parameterization that keeps the
/// constraints (ultimate z = e^t1, gamma / beta = tanh t2, n = 1 + e^t3), from several
/// starts. A search that does not meet its tolerance is reported (`converged = false`, with
/// the reason), never silently returned as converged.
///
/// # Errors
/// As [`fit_prandtl_ishlinskii`], and [`BlhError::InvalidParameter`] for empty `starts`,
/// `substeps` = 0 or `max_evaluations` < 10.
pub fn fit_bouc_wen(
    x: &[f64],
    v: &[f64],
    r: &[f64],
    dt: f64,
    options: &BoucWenFitOptions,
) -> Result<BoucWenFit> {
    if options.starts.is_empty() || !options.starts.iter().all(|s| *s > 0.0 && s.is_finite()) {
        return Err(BlhError::InvalidInput {
            name: "starts",
            reason: "at least one positive start (a fraction of max |x|)".into(),
        });
    }
    if options.substeps == 0 || options.substeps > 1000 {
        return Err(BlhError::InvalidParameter {
            name: "substeps",
            value: options.substeps as f64,
            allowed: "1 to 1000",
        });
    }
    if options.max_evaluations < 10 {
        return Err(BlhError::InvalidParameter {
            name: "max_evaluations",
            value: options.max_evaluations as f64,
            allowed: ">= 10",
        });
    }
    let data = Data::new(x, v, r, dt, 6)?;
    let n = x.len();
    let extent = data.extent();
    let mut columns = vec![0.0; 3 * n];
    columns[..n].copy_from_slice(x);
    columns[2 * n..].copy_from_slice(v);
    let unpack = |t: &[f64]| -> (f64, f64, f64) {
        let exponent = 1.0 + t[2].clamp(-30.0, 3.0).exp().min(19.0);
        let zu = extent * t[0].clamp(-30.0, 30.0).exp();
        let ratio = t[1].tanh().clamp(-0.999_999, 0.999_999);
        let total = zu.powf(-exponent);
        let beta = total / (1.0 + ratio);
        (beta, total - beta, exponent)
    };
    let inner = |t: &[f64], columns: &mut [f64], ws: &mut BoundedWorkspace| -> (Vec<f64>, f64) {
        let (beta, gamma, exponent) = unpack(t);
        bouc_wen_z(
            &data.path,
            beta,
            gamma,
            exponent,
            options.substeps,
            &mut columns[n..2 * n],
        );
        let eq = NormalEquations::from_columns(columns, 3, data.r);
        let sol = solve_lower_bounded_in(&eq, &[0.0; 3], ws);
        let ssr = data.ssr(columns, &sol.x);
        (sol.x, if ssr.is_finite() { ssr } else { f64::INFINITY })
    };
    let mut ws = BoundedWorkspace::default();
    let mut best: Option<(Vec<f64>, f64, bool)> = None;
    let mut evaluations = 0;
    for &start in &options.starts {
        let x0 = [start.ln(), 0.0, 0.0];
        let (t, ft, evals, converged) = nelder_mead(
            |t| inner(t, &mut columns, &mut ws).1,
            &x0,
            0.5,
            options.max_evaluations,
            1e-10,
        );
        evaluations += evals;
        if best.as_ref().is_none_or(|b| ft < b.1) {
            best = Some((t, ft, converged));
        }
    }
    let (t, _, converged) = best.expect("at least one start");
    let (beta, gamma, exponent) = unpack(&t);
    let (lin, ssr) = inner(&t, &mut columns, &mut ws);
    let (ka, kh, c) = (lin[0], lin[1], lin[2]);
    let stiffness = ka + kh;
    if !(stiffness > 0.0) {
        return Err(BlhError::InvalidInput {
            name: "r",
            reason: "the record has no stiffness the Bouc-Wen class can fit (alpha k = (1 - alpha) k = 0)".into(),
        });
    }
    let model = crate::bouc_wen::BoucWen::new(stiffness, ka / stiffness, beta, gamma, exponent, c)?;
    let nmse = ssr / data.tss;
    Ok(BoucWenFit {
        model,
        nmse,
        eps: nmse.sqrt(),
        converged,
        message: if converged {
            String::new()
        } else {
            format!(
                "the simplex search did not meet its tolerance in {} evaluations per start",
                options.max_evaluations
            )
        },
        evaluations,
    })
}
