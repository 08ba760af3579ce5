//! Inputs from Python: the Python layer (`blh_rs._arrays`) has already turned arrays into
//! contiguous float64; here they are copied into Rust-owned data while attached, so the
//! detached work never touches memory another Python thread could write.

use blh::ensemble::ParameterSource;
use blh::{
    BaseExcitation, BlhParams, Distribution, Harmonic, Load, Parameter, SampledForce, SweepPhase,
    SweptSine, TruncationMethod, ZeroLoad,
};
use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use std::sync::Arc;

use crate::errors::PyBlhError;

fn invalid(name: &'static str, reason: impl Into<String>) -> PyErr {
    PyBlhError(blh::BlhError::InvalidInput {
        name,
        reason: reason.into(),
    })
    .into()
}

/// A float64 vector from a 1-D array.
pub fn vec1(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

/// `(m, x_y, k1, k2, c1, c2)` to parameters (not validated).
pub fn params(p: (f64, f64, f64, f64, f64, f64)) -> BlhParams {
    BlhParams {
        mass: p.0,
        yield_displacement: p.1,
        k1: p.2,
        k2: p.3,
        c1: p.4,
        c2: p.5,
    }
}

/// A load from its spec tuple (`blh_rs.loads.*._spec()`).
pub fn load(spec: &Bound<'_, PyTuple>) -> PyResult<Arc<dyn Load>> {
    let kind: String = spec.get_item(0)?.extract()?;
    let f = |i: usize| -> PyResult<f64> { spec.get_item(i)?.extract() };
    Ok(match kind.as_str() {
        "swept_sine" => {
            let phase: String = spec.get_item(5)?.extract()?;
            let phase = SweepPhase::from_name(&phase).ok_or_else(|| {
                invalid(
                    "phase",
                    format!("unknown sweep phase {phase:?}: use \"chirp\" or \"paper\""),
                )
            })?;
            Arc::new(SweptSine::new(f(1)?, f(2)?, f(3)?, f(4)?, phase).map_err(PyBlhError)?)
        }
        "harmonic" => Arc::new(Harmonic::new(f(1)?, f(2)?, f(3)?).map_err(PyBlhError)?),
        "sampled" => {
            let t: PyReadonlyArray1<'_, f64> = spec.get_item(1)?.extract()?;
            let v: PyReadonlyArray1<'_, f64> = spec.get_item(2)?.extract()?;
            Arc::new(SampledForce::new(vec1(&t), vec1(&v)).map_err(PyBlhError)?)
        }
        "base" => {
            let inner = spec.get_item(2)?;
            let ground = load(inner.cast::<PyTuple>()?)?;
            Arc::new(BaseExcitation::new(f(1)?, ground).map_err(PyBlhError)?)
        }
        "zero" => Arc::new(ZeroLoad),
        "band_limited_noise" => {
            let n: usize = spec.get_item(4)?.extract()?;
            let (seed, realization): (u64, u64) =
                (spec.get_item(5)?.extract()?, spec.get_item(6)?.extract()?);
            Arc::new(
                blh::BandLimitedNoise::new(f(1)?, f(2)?, f(3)?, n, seed, realization)
                    .map_err(PyBlhError)?,
            )
        }
        "kanai_tajimi" => {
            let realization: u64 = spec.get_item(10)?.extract()?;
            Arc::new(
                kanai_tajimi(spec)?
                    .record(realization)
                    .map_err(PyBlhError)?,
            )
        }
        other => return Err(invalid("load", format!("unknown load kind {other:?}"))),
    })
}

/// A distribution from `(kind, *args)`.
pub fn distribution(spec: &Bound<'_, PyTuple>) -> PyResult<Distribution> {
    let kind: String = spec.get_item(0)?.extract()?;
    let f = |i: usize| -> PyResult<f64> { spec.get_item(i)?.extract() };
    let d = match kind.as_str() {
        "truncated_normal" => {
            let method: String = spec.get_item(5)?.extract()?;
            let method = match method.as_str() {
                "inverse_cdf" => TruncationMethod::InverseCdf,
                "rejection" => TruncationMethod::Rejection,
                m => {
                    return Err(invalid(
                        "method",
                        format!("unknown method {m:?}: use \"inverse_cdf\" or \"rejection\""),
                    ));
                }
            };
            Distribution::TruncatedNormal {
                mean: f(1)?,
                std: f(2)?,
                lower: f(3)?,
                upper: f(4)?,
                method,
            }
        }
        "uniform" => Distribution::Uniform {
            low: f(1)?,
            high: f(2)?,
        },
        "lognormal" => Distribution::LogNormal {
            median: f(1)?,
            sigma_log: f(2)?,
        },
        other => {
            return Err(invalid(
                "distribution",
                format!("unknown distribution {other:?}"),
            ));
        }
    };
    d.validate().map_err(PyBlhError)?;
    Ok(d)
}

/// Parameter source: `("explicit", array (n, 6))` or
/// `("random", base tuple6, [(name, dist_spec), ...], seed)`.
pub fn parameter_source(spec: &Bound<'_, PyTuple>) -> PyResult<ParameterSource> {
    let kind: String = spec.get_item(0)?.extract()?;
    match kind.as_str() {
        "explicit" => {
            let a: PyReadonlyArray2<'_, f64> = spec.get_item(1)?.extract()?;
            if a.shape()[1] != 6 {
                return Err(invalid(
                    "params",
                    format!(
                        "must have 6 columns (m, x_y, k1, k2, c1, c2), got {}",
                        a.shape()[1]
                    ),
                ));
            }
            let a = a.as_array();
            Ok(ParameterSource::Explicit(
                a.rows()
                    .into_iter()
                    .map(|r| params((r[0], r[1], r[2], r[3], r[4], r[5])))
                    .collect(),
            ))
        }
        "random" => {
            let base = params(spec.get_item(1)?.extract()?);
            let mut random = Vec::new();
            for item in spec.get_item(2)?.try_iter()? {
                let item = item?;
                let pair = item.cast::<PyTuple>()?;
                let name: String = pair.get_item(0)?.extract()?;
                let p = Parameter::from_name(&name).ok_or_else(|| {
                    invalid("random", format!("unknown parameter {name:?}: use one of mass, yield_displacement, k1, k2, c1, c2"))
                })?;
                random.push((p, distribution(pair.get_item(1)?.cast::<PyTuple>()?)?));
            }
            let seed: u64 = spec.get_item(3)?.extract()?;
            Ok(ParameterSource::Random { base, random, seed })
        }
        other => Err(invalid(
            "parameters",
            format!("unknown parameter source {other:?}"),
        )),
    }
}

/// Basis name to basis.
pub fn basis(name: &str) -> PyResult<blh::Basis> {
    blh::Basis::from_name(name).ok_or_else(|| {
        invalid(
            "basis",
            format!("unknown basis {name:?}: use \"chebyshev\" or \"power\""),
        )
    })
}

/// A random load spec (band-limited noise, Kanai-Tajimi, or base excitation by one) as a
/// load whose realization is chosen per sample.
pub fn realization_load(spec: &Bound<'_, PyTuple>) -> PyResult<blh::RealizationLoad> {
    let kind: String = spec.get_item(0)?.extract()?;
    let f = |i: usize| -> PyResult<f64> { spec.get_item(i)?.extract() };
    match kind.as_str() {
        "band_limited_noise" => Ok(blh::RealizationLoad::BandLimitedNoise {
            std: f(1)?,
            omega_low: f(2)?,
            omega_high: f(3)?,
            n_components: spec.get_item(4)?.extract()?,
            seed: spec.get_item(5)?.extract()?,
        }),
        "kanai_tajimi" => Ok(blh::RealizationLoad::KanaiTajimi {
            motion: kanai_tajimi(spec)?,
            mass: None,
        }),
        "base" => match realization_load(spec.get_item(2)?.cast::<PyTuple>()?)? {
            blh::RealizationLoad::KanaiTajimi { motion, mass: None } => {
                Ok(blh::RealizationLoad::KanaiTajimi {
                    motion,
                    mass: Some(f(1)?),
                })
            }
            _ => Err(invalid(
                "load",
                "per-sample realizations of a base excitation need a KanaiTajimi ground motion",
            )),
        },
        other => Err(invalid(
            "realizations",
            format!(
                "\"per_sample\" needs a random load (BandLimitedNoise or KanaiTajimi), got {other:?}"
            ),
        )),
    }
}

/// The Kanai-Tajimi parameters of a `("kanai_tajimi", pga, omega_g, zeta_g, t_rise,
/// t_strong, decay, duration, dt, seed, realization)` spec.
fn kanai_tajimi(spec: &Bound<'_, PyTuple>) -> PyResult<blh::load::KanaiTajimi> {
    let f = |i: usize| -> PyResult<f64> { spec.get_item(i)?.extract() };
    Ok(blh::load::KanaiTajimi {
        pga: f(1)?,
        omega_g: f(2)?,
        zeta_g: f(3)?,
        t_rise: f(4)?,
        t_strong: f(5)?,
        decay: f(6)?,
        duration: f(7)?,
        dt: f(8)?,
        seed: spec.get_item(9)?.extract()?,
    })
}
