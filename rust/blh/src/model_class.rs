//! The identified model classes in one place: their names, their parameter vectors, the
//! construction of a model from a vector, and the fit of a class to a record (alone or
//! for a batch of records in parallel). The Chebyshev surface has its own richer result
//! ([`crate::fit`]); the classes with memory share [`LawFit`]. See docs/theory/memory.md.

use crate::bouc_wen::BoucWen;
use crate::error::{BlhError, Result};
use crate::law_fit::{
    BlhFitOptions, BoucWenFitOptions, PiFitOptions, fit_bilinear, fit_bouc_wen,
    fit_prandtl_ishlinskii,
};
use crate::model::BilinearHysteretic;
use crate::params::BlhParams;
use crate::prandtl_ishlinskii::PrandtlIshlinskii;

/// A class of identified restoring-force models.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelClass {
    /// the memoryless Chebyshev surface rhat(x, v) of the paper
    Chebyshev,
    /// the parametric BLH element (yield_displacement, k1, k2, c1, c2)
    Bilinear,
    /// the stop-type Prandtl-Ishlinskii law (a, w_1..w_K, c) on a threshold grid
    PrandtlIshlinskii,
    /// the Bouc-Wen law (k, alpha, beta, gamma, n, c)
    BoucWen,
}

impl crate::names::Named for ModelClass {
    const ARGUMENT: &'static str = "model";
    const NAMES: &'static [(&'static str, Self)] = &[
        ("chebyshev", Self::Chebyshev),
        ("blh", Self::Bilinear),
        ("prandtl_ishlinskii", Self::PrandtlIshlinskii),
        ("bouc_wen", Self::BoucWen),
        ("pi", Self::PrandtlIshlinskii),
    ];
}

impl ModelClass {
    /// Every class, in the order the reports list them.
    pub const ALL: [ModelClass; 4] = [
        Self::Chebyshev,
        Self::Bilinear,
        Self::PrandtlIshlinskii,
        Self::BoucWen,
    ];

    /// Names (and units) of the parameter vector of a class with memory; `n_stops` is the
    /// Prandtl-Ishlinskii K.
    pub fn parameter_names(self, n_stops: usize) -> Vec<String> {
        match self {
            Self::Chebyshev => Vec::new(),
            // the BLH parameters' own names, without the mass (not identified from r)
            Self::Bilinear => crate::params::PARAMETER_NAMES[1..]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            Self::PrandtlIshlinskii => std::iter::once("a".to_string())
                .chain((1..=n_stops).map(|k| format!("w_{k}")))
                .chain(std::iter::once("c".to_string()))
                .collect(),
            Self::BoucWen => ["k", "alpha", "beta", "gamma", "n", "c"]
                .map(String::from)
                .to_vec(),
        }
    }
}

/// Options of the fits of the classes with memory.
#[derive(Debug, Clone, PartialEq)]
pub struct LawFitOptions {
    /// which class to fit
    pub class: ModelClass,
    /// sampling step of the records \[s\]
    pub dt: f64,
    /// Prandtl-Ishlinskii: thresholds, bounds (thresholds ignored by other classes)
    pub prandtl_ishlinskii: PiFitOptions,
    /// options of the BLH class
    pub bilinear: BlhFitOptions,
    /// options of the Bouc-Wen class
    pub bouc_wen: BoucWenFitOptions,
}

/// The fit of a class with memory to one record.
#[derive(Debug, Clone, PartialEq)]
pub struct LawFit {
    /// the class fitted
    pub class: ModelClass,
    /// the class's parameter vector ([`ModelClass::parameter_names`])
    pub parameters: Vec<f64>,
    /// standard errors of the parameters (NaN where the class gives none)
    pub standard_errors: Vec<f64>,
    /// mean((r - rhat)^2) / var(r)
    pub nmse: f64,
    /// sqrt(nmse)
    pub eps: f64,
    /// BLH: x_y is only a lower bound (the record never reached yield)
    pub censored: bool,
    /// Prandtl-Ishlinskii: stops the record never saturated (not identifiable)
    pub unsaturated: Vec<bool>,
    /// the nonlinear search converged (always true for the linear classes)
    pub converged: bool,
    /// why not, when it did not
    pub message: String,
}

/// Fits the class of `options` to one record.
///
/// # Errors
/// The class's own errors (bad arrays, too few points, a record that does not move), and
/// [`BlhError::InvalidInput`] for the Chebyshev class, whose fit is [`crate::fit_surface`].
pub fn fit_law(x: &[f64], v: &[f64], r: &[f64], options: &LawFitOptions) -> Result<LawFit> {
    let dt = options.dt;
    match options.class {
        ModelClass::Chebyshev => Err(BlhError::InvalidInput {
            name: "model",
            reason: "the Chebyshev surface is fitted by fit_surface".into(),
        }),
        ModelClass::Bilinear => {
            let f = fit_bilinear(x, v, r, dt, &options.bilinear)?;
            let p = &f.params;
            Ok(LawFit {
                class: ModelClass::Bilinear,
                parameters: vec![p.yield_displacement, p.k1, p.k2, p.c1, p.c2],
                standard_errors: f.standard_errors.to_vec(),
                nmse: f.nmse,
                eps: f.eps,
                censored: f.censored,
                unsaturated: Vec::new(),
                converged: true,
                message: if f.censored {
                    "x_y censored: the record never reached yield, x_y >= max |x|".into()
                } else {
                    String::new()
                },
            })
        }
        ModelClass::PrandtlIshlinskii => {
            let f = fit_prandtl_ishlinskii(x, v, r, dt, &options.prandtl_ishlinskii)?;
            let p = f.parameters.len();
            let standard_errors = match &f.covariance {
                Some(c) => (0..p)
                    .map(|i| {
                        if f.at_bound[i] {
                            0.0
                        } else {
                            c[i * p + i].max(0.0).sqrt()
                        }
                    })
                    .collect(),
                None => vec![f64::NAN; p],
            };
            Ok(LawFit {
                class: ModelClass::PrandtlIshlinskii,
                parameters: f.parameters,
                standard_errors,
                nmse: f.nmse,
                eps: f.eps,
                censored: false,
                unsaturated: f.unsaturated,
                converged: f.converged,
                message: if f.converged {
                    String::new()
                } else {
                    "the active-set iteration did not converge".into()
                },
            })
        }
        ModelClass::BoucWen => {
            let f = fit_bouc_wen(x, v, r, dt, &options.bouc_wen)?;
            let m = &f.model;
            Ok(LawFit {
                class: ModelClass::BoucWen,
                parameters: vec![m.stiffness, m.alpha, m.beta, m.gamma, m.exponent, m.damping],
                standard_errors: vec![f64::NAN; 6],
                nmse: f.nmse,
                eps: f.eps,
                censored: false,
                unsaturated: Vec::new(),
                converged: f.converged,
                message: f.message,
            })
        }
    }
}

/// Fits every record `(x[i], v[i], r[i])` in parallel on `n_threads` threads (0: all
/// cores); each fit runs sequentially, so the results do not depend on the thread count.
///
/// # Errors
/// Only for a bad `n_threads`; each record's own error is its entry.
pub fn fit_law_batch(
    x: &[&[f64]],
    v: &[&[f64]],
    r: &[&[f64]],
    options: &LawFitOptions,
    n_threads: usize,
) -> Result<Vec<Result<LawFit>>> {
    use rayon::prelude::*;
    if v.len() != x.len() || r.len() != x.len() {
        return Err(BlhError::InvalidInput {
            name: "v",
            reason: format!("{} x, {} v and {} r records", x.len(), v.len(), r.len()),
        });
    }
    crate::parallel::with_threads(n_threads, || {
        (0..x.len())
            .into_par_iter()
            .map(|i| fit_law(x[i], v[i], r[i], options))
            .collect()
    })
}

/// A BLH element from (x_y, k1, k2, c1, c2) with mass `mass`.
///
/// # Errors
/// The parameters' own validation ([`BlhParams::validate`]).
pub fn bilinear_from(parameters: &[f64], mass: f64) -> Result<BilinearHysteretic> {
    check_len("parameters", parameters, 5)?;
    let p = BlhParams {
        mass,
        yield_displacement: parameters[0],
        k1: parameters[1],
        k2: parameters[2],
        c1: parameters[3],
        c2: parameters[4],
    };
    p.validate()?;
    Ok(BilinearHysteretic::from_params(&p))
}

/// A Prandtl-Ishlinskii law from (a, w_1..w_K, c) on `thresholds`.
///
/// # Errors
/// [`PrandtlIshlinskii::new`]'s errors, or a vector of the wrong length.
pub fn prandtl_ishlinskii_from(
    parameters: &[f64],
    thresholds: &[f64],
) -> Result<PrandtlIshlinskii> {
    check_len("parameters", parameters, thresholds.len() + 2)?;
    let k = thresholds.len();
    PrandtlIshlinskii::new(
        parameters[0],
        thresholds.to_vec(),
        parameters[1..=k].to_vec(),
        parameters[k + 1],
    )
}

/// A Bouc-Wen law from (k, alpha, beta, gamma, n, c).
///
/// # Errors
/// [`BoucWen::new`]'s errors, or a vector of the wrong length.
pub fn bouc_wen_from(parameters: &[f64]) -> Result<BoucWen> {
    check_len("parameters", parameters, 6)?;
    let p = parameters;
    BoucWen::new(p[0], p[1], p[2], p[3], p[4], p[5])
}

fn check_len(name: &'static str, values: &[f64], expected: usize) -> Result<()> {
    if values.len() != expected {
        return Err(BlhError::InvalidInput {
            name,
            reason: format!(
                "{} values where the class has {expected} parameters",
                values.len()
            ),
        });
    }
    Ok(())
}
