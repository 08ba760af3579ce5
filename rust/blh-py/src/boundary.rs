//! The typed boundary: the package's Python objects are read here by attribute name
//! (a load by its `kind` and fields, parameters by their names, options by theirs), each
//! named enum is parsed once through [`blh::Named`], and arrays are copied into
//! Rust-owned data while attached, so detached work never reads memory another Python
//! thread could write. A wrong type is a `TypeError` naming what was expected.

use blh::ensemble::ParameterSource;
use blh::fit::{Ranges, Surface};
use blh::{
    BaseExcitation, BlhParams, Distribution, FitOptions, Harmonic, IntegratorOptions, Load, Named,
    Parameter, SampledForce, SweptSine, ZeroLoad,
};
use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::conversion::FromPyObjectOwned;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

use crate::errors::PyBlhError;

/// A core value read from a Python object (the orphan rule forbids `FromPyObject` for
/// the core's types directly).
pub struct Wrap<T>(pub T);

pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> PyErr {
    PyBlhError(blh::BlhError::InvalidInput {
        name,
        reason: reason.into(),
    })
    .into()
}

/// The (n, T) record arrays `v` and `r` have the shape of `x`, or an error naming the
/// first that does not.
pub(crate) fn check_record_shapes(
    x: &PyReadonlyArray2<'_, f64>,
    v: &PyReadonlyArray2<'_, f64>,
    r: &PyReadonlyArray2<'_, f64>,
) -> PyResult<()> {
    for (name, a) in [("v", v), ("r", r)] {
        if a.shape() != x.shape() {
            return Err(invalid(
                name,
                format!(
                    "shape {:?} differs from the shape {:?} of x",
                    a.shape(),
                    x.shape()
                ),
            ));
        }
    }
    Ok(())
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map_or_else(|_| "?".into(), |n| n.to_string())
}

/// Attribute `name` of `obj` as `T`; a missing attribute is a `TypeError` saying that
/// `obj` is not the `expected` object.
fn attr<'py, T: FromPyObjectOwned<'py>>(
    obj: &Bound<'py, PyAny>,
    expected: &str,
    name: &str,
) -> PyResult<T> {
    let value = obj.getattr(name).map_err(|_| {
        PyTypeError::new_err(format!(
            "expected {expected}, got {} (it has no attribute {name:?})",
            type_name(obj)
        ))
    })?;
    value.extract::<T>().map_err(Into::into)
}

/// A named enum of the core, read from its name (`"chebyshev"`, `"min_norm"`, ...).
pub struct Name<T>(pub T);

impl<'py, T: Named> FromPyObject<'_, 'py> for Name<T> {
    type Error = PyErr;

    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let name: String = obj.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "expected a str naming the {} ({}), got {}",
                T::ARGUMENT,
                T::canonical_names().join(", "),
                type_name(&obj)
            ))
        })?;
        Ok(Self(T::from_name(&name).map_err(PyBlhError)?))
    }
}

/// A float64 vector from a 1-D array.
pub fn vec1(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

/// `BLHParams` by its field names (not validated: the core validates where it uses them).
impl<'py> FromPyObject<'_, 'py> for Wrap<BlhParams> {
    type Error = PyErr;

    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let what = "BLHParams";
        let f = |name: &str| attr::<f64>(&obj, what, name);
        Ok(Self(BlhParams {
            mass: f("mass")?,
            yield_displacement: f("yield_displacement")?,
            k1: f("k1")?,
            k2: f("k2")?,
            c1: f("c1")?,
            c2: f("c2")?,
        }))
    }
}

/// A load object of `blh_rs.loads`, by its `kind` and fields.
impl<'py> FromPyObject<'_, 'py> for Wrap<Arc<dyn Load>> {
    type Error = PyErr;

    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let what = "a blh_rs load (SweptSine, Harmonic, SampledForce, BaseExcitation, ...)";
        let kind: String = attr(&obj, what, "kind")?;
        let f = |name: &str| attr::<f64>(&obj, what, name);
        let load: Arc<dyn Load> = match kind.as_str() {
            "swept_sine" => {
                let phase: Name<blh::SweepPhase> = attr(&obj, what, "phase")?;
                Arc::new(
                    SweptSine::new(
                        f("amplitude")?,
                        f("omega_start")?,
                        f("omega_end")?,
                        f("sweep_period")?,
                        phase.0,
                    )
                    .map_err(PyBlhError)?,
                )
            }
            "harmonic" => Arc::new(
                Harmonic::new(f("amplitude")?, f("omega")?, f("phase")?).map_err(PyBlhError)?,
            ),
            "sampled" => {
                let t: PyReadonlyArray1<'_, f64> = attr(&obj, what, "times")?;
                let v: PyReadonlyArray1<'_, f64> = attr(&obj, what, "values")?;
                Arc::new(SampledForce::new(vec1(&t), vec1(&v)).map_err(PyBlhError)?)
            }
            "base" => {
                let ground: Wrap<Arc<dyn Load>> = attr(&obj, what, "ground_acceleration")?;
                Arc::new(BaseExcitation::new(f("mass")?, ground.0).map_err(PyBlhError)?)
            }
            "zero" => Arc::new(ZeroLoad),
            "band_limited_noise" => Arc::new(
                blh::BandLimitedNoise::new(
                    f("std")?,
                    f("omega_low")?,
                    f("omega_high")?,
                    attr(&obj, what, "n_components")?,
                    attr(&obj, what, "seed")?,
                    attr(&obj, what, "realization")?,
                )
                .map_err(PyBlhError)?,
            ),
            "kanai_tajimi" => {
                let realization: u64 = attr(&obj, what, "realization")?;
                Arc::new(
                    kanai_tajimi(&obj)?
                        .record(realization)
                        .map_err(PyBlhError)?,
                )
            }
            other => return Err(invalid("load", format!("unknown load kind {other:?}"))),
        };
        Ok(Self(load))
    }
}

/// The Kanai-Tajimi parameters of a `KanaiTajimi` object.
fn kanai_tajimi(obj: &Bound<'_, PyAny>) -> PyResult<blh::load::KanaiTajimi> {
    let what = "KanaiTajimi";
    let f = |name: &str| attr::<f64>(obj, what, name);
    Ok(blh::load::KanaiTajimi {
        pga: f("pga")?,
        omega_g: f("omega_g")?,
        zeta_g: f("zeta_g")?,
        t_rise: f("t_rise")?,
        t_strong: f("t_strong")?,
        decay: f("decay")?,
        duration: f("duration")?,
        dt: f("dt")?,
        seed: attr(obj, what, "seed")?,
    })
}

/// A random load (band-limited noise, Kanai-Tajimi, or a base excitation by one) whose
/// realization is chosen per sample.
pub fn realization_load(obj: &Bound<'_, PyAny>) -> PyResult<blh::RealizationLoad> {
    let what = "a random blh_rs load (BandLimitedNoise or KanaiTajimi)";
    let kind: String = attr(obj, what, "kind")?;
    match kind.as_str() {
        "band_limited_noise" => Ok(blh::RealizationLoad::BandLimitedNoise {
            std: attr(obj, what, "std")?,
            omega_low: attr(obj, what, "omega_low")?,
            omega_high: attr(obj, what, "omega_high")?,
            n_components: attr(obj, what, "n_components")?,
            seed: attr(obj, what, "seed")?,
        }),
        "kanai_tajimi" => Ok(blh::RealizationLoad::KanaiTajimi {
            motion: kanai_tajimi(obj)?,
            mass: None,
        }),
        "base" => match realization_load(&obj.getattr("ground_acceleration")?)? {
            blh::RealizationLoad::KanaiTajimi { motion, mass: None } => {
                Ok(blh::RealizationLoad::KanaiTajimi {
                    motion,
                    mass: Some(attr(obj, what, "mass")?),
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

/// A distribution object of `blh_rs.distributions`, by its `kind` and fields (validated).
impl<'py> FromPyObject<'_, 'py> for Wrap<Distribution> {
    type Error = PyErr;

    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let what = "a blh_rs distribution (TruncatedNormal, Uniform or LogNormal)";
        let kind: String = attr(&obj, what, "kind")?;
        let f = |name: &str| attr::<f64>(&obj, what, name);
        let d = match kind.as_str() {
            "truncated_normal" => Distribution::TruncatedNormal {
                mean: f("mean")?,
                std: f("std")?,
                lower: f("lower")?,
                upper: f("upper")?,
                method: attr::<Name<blh::TruncationMethod>>(&obj, what, "method")?.0,
            },
            "uniform" => Distribution::Uniform {
                low: f("low")?,
                high: f("high")?,
            },
            "lognormal" => Distribution::LogNormal {
                median: f("median")?,
                sigma_log: f("sigma_log")?,
            },
            other => {
                return Err(invalid(
                    "distribution",
                    format!("unknown distribution {other:?}"),
                ));
            }
        };
        d.validate().map_err(PyBlhError)?;
        Ok(Self(d))
    }
}

/// Explicit parameter rows (an (n, 6) array), or a random source: an object with `base`
/// (BLHParams), `random` (a dict of parameter name to distribution) and `seed`.
impl<'py> FromPyObject<'_, 'py> for Wrap<ParameterSource> {
    type Error = PyErr;

    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        if let Ok(a) = obj.extract::<PyReadonlyArray2<'py, f64>>() {
            if a.shape()[1] != 6 {
                return Err(invalid(
                    "params",
                    format!(
                        "must have 6 columns (m, x_y, k1, k2, c1, c2), got {}",
                        a.shape()[1]
                    ),
                ));
            }
            let rows = a
                .as_array()
                .rows()
                .into_iter()
                .map(|r| BlhParams::from_array([r[0], r[1], r[2], r[3], r[4], r[5]]))
                .collect();
            return Ok(Self(ParameterSource::Explicit(rows)));
        }
        let what = "an (n, 6) float64 array or a random parameter source";
        let base: Wrap<BlhParams> = attr(&obj, what, "base")?;
        let laws: Bound<'py, PyDict> = attr(&obj, what, "random")?;
        let mut random = Vec::with_capacity(laws.len());
        for (name, law) in laws.iter() {
            let p: Name<Parameter> = name.extract()?;
            let d: Wrap<Distribution> = law.extract()?;
            random.push((p.0, d.0));
        }
        Ok(Self(ParameterSource::Random {
            base: base.0,
            random,
            seed: attr(&obj, what, "seed")?,
        }))
    }
}

/// `IntegratorOptions` by field name (validated by the core where used).
impl<'py> FromPyObject<'_, 'py> for Wrap<IntegratorOptions> {
    type Error = PyErr;

    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let what = "IntegratorOptions";
        Ok(Self(IntegratorOptions {
            substeps: attr(&obj, what, "substeps")?,
            max_steps: attr(&obj, what, "max_steps")?,
            max_events: attr(&obj, what, "max_events")?,
            ..Default::default()
        }))
    }
}

/// The options of a surface fit (`blh_rs.identification.SurfaceFitOptions`), validated.
impl<'py> FromPyObject<'_, 'py> for Wrap<FitOptions> {
    type Error = PyErr;

    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let what = "SurfaceFitOptions";
        let (order_x, order_v): (usize, usize) = attr(&obj, what, "order")?;
        let bounds: Option<(f64, f64, f64, f64)> = attr(&obj, what, "bounds")?;
        let ranges = bounds
            .map(|(a, b, c, d)| Ranges::from_bounds(a, b, c, d))
            .transpose()
            .map_err(PyBlhError)?;
        let o = FitOptions {
            order_x,
            order_v,
            basis: attr::<Name<blh::Basis>>(&obj, what, "basis")?.0,
            ranges,
            rank_policy: attr::<Name<blh::RankPolicy>>(&obj, what, "rank_deficient")?.0,
            rcond: attr(&obj, what, "rcond")?,
            ridge: attr(&obj, what, "ridge")?,
            ..Default::default()
        };
        o.validate().map_err(PyBlhError)?;
        Ok(Self(o))
    }
}

/// `NormalizationRanges` by field name.
impl<'py> FromPyObject<'_, 'py> for Wrap<Ranges> {
    type Error = PyErr;

    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let what = "NormalizationRanges";
        let f = |name: &str| attr::<f64>(&obj, what, name);
        Ok(Self(Ranges {
            x_mid: f("x_mid")?,
            x_half: f("x_half")?,
            v_mid: f("v_mid")?,
            v_half: f("v_half")?,
        }))
    }
}

/// A fitted surface (`blh_rs.RestoringForceFit`): basis, order, coefficients, ranges.
impl<'py> FromPyObject<'_, 'py> for Wrap<Surface> {
    type Error = PyErr;

    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let what = "RestoringForceFit";
        let basis: Name<blh::Basis> = attr(&obj, what, "basis")?;
        let (order_x, order_v): (usize, usize) = attr(&obj, what, "order")?;
        let c: PyReadonlyArray2<'py, f64> = attr(&obj, what, "coefficients")?;
        let ranges: Wrap<Ranges> = attr(&obj, what, "ranges")?;
        let coefficients = c.as_array().iter().copied().collect();
        Ok(Self(
            Surface::new(basis.0, order_x, order_v, coefficients, ranges.0).map_err(PyBlhError)?,
        ))
    }
}
