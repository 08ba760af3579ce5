//! The core's bad-input table: each public constructor and entry point, fed a wrong value
//! of each class that applies (out of range, non-finite, contradictory, huge), returns a
//! typed error that names the argument; none panics.

use blh::ensemble::{Ensemble, ParameterSource, check_memory, paper_case};
use blh::fit::Ranges;
use blh::load::KanaiTajimi;
use blh::*;
use std::sync::Arc;

/// The argument an error names (None for errors that are not about one argument).
fn named(e: &BlhError) -> Option<&'static str> {
    match e {
        BlhError::InvalidParameter { name, .. }
        | BlhError::InvalidInput { name, .. }
        | BlhError::ZeroRange { name, .. }
        | BlhError::MemoryLimit { name, .. } => Some(name),
        BlhError::LoadCoverage { .. } => Some("load"),
        _ => None,
    }
}

fn kt() -> KanaiTajimi {
    KanaiTajimi {
        pga: 1.0,
        omega_g: 15.6,
        zeta_g: 0.6,
        t_rise: 2.0,
        t_strong: 8.0,
        decay: 0.5,
        duration: 20.0,
        dt: 0.005,
        seed: 0,
    }
}

fn record() -> Record {
    simulate(
        &BlhParams::default(),
        &SweptSine::paper(SweepPhase::Paper),
        2.0,
        0.01,
        &IntegratorOptions::default(),
    )
    .unwrap()
}

type Row = (&'static str, &'static str, Box<dyn Fn() -> Result<()>>);

fn ok<T>(r: Result<T>) -> Result<()> {
    r.map(|_| ())
}

fn rows() -> Vec<Row> {
    let nan = f64::NAN;
    vec![
        (
            "params: mass <= 0",
            "mass",
            Box::new(|| {
                BlhParams {
                    mass: 0.0,
                    ..Default::default()
                }
                .validate()
            }),
        ),
        (
            "params: x_y NaN",
            "yield_displacement",
            Box::new(move || {
                BlhParams {
                    yield_displacement: nan,
                    ..Default::default()
                }
                .validate()
            }),
        ),
        (
            "params: k2 < 0",
            "k2",
            Box::new(|| {
                BlhParams {
                    k2: -1.0,
                    ..Default::default()
                }
                .validate()
            }),
        ),
        (
            "sweep: period 0",
            "sweep_period",
            Box::new(|| ok(SweptSine::new(1.0, 1.0, 2.0, 0.0, SweepPhase::Chirp))),
        ),
        (
            "sweep: amplitude inf",
            "amplitude",
            Box::new(|| {
                ok(SweptSine::new(
                    f64::INFINITY,
                    1.0,
                    2.0,
                    1.0,
                    SweepPhase::Chirp,
                ))
            }),
        ),
        (
            "sweep: phase past precision",
            "sweep_period",
            Box::new(|| {
                SweptSine::new(1.0, 1.0, 2.0, 1e-300, SweepPhase::Chirp)?.check_covers(5.0)
            }),
        ),
        (
            "harmonic: omega < 0",
            "omega",
            Box::new(|| ok(Harmonic::new(1.0, -1.0, 0.0))),
        ),
        (
            "sampled: lengths",
            "values",
            Box::new(|| ok(SampledForce::new(vec![0.0, 1.0], vec![0.0]))),
        ),
        (
            "sampled: not increasing",
            "times",
            Box::new(|| ok(SampledForce::new(vec![0.0, 2.0, 1.0], vec![0.0; 3]))),
        ),
        (
            "sampled: NaN",
            "values",
            Box::new(move || ok(SampledForce::new(vec![0.0, 1.0], vec![0.0, nan]))),
        ),
        (
            "sampled: short record",
            "load",
            Box::new(|| SampledForce::new(vec![0.0, 1.0], vec![0.0, 1.0])?.check_covers(5.0)),
        ),
        (
            "base: mass < 0",
            "mass",
            Box::new(|| ok(BaseExcitation::new(-1.0, Arc::new(ZeroLoad)))),
        ),
        (
            "noise: band crossed",
            "omega_high",
            Box::new(|| ok(BandLimitedNoise::new(1.0, 2.0, 1.0, 10, 0, 0))),
        ),
        (
            "noise: no components",
            "n_components",
            Box::new(|| ok(BandLimitedNoise::new(1.0, 1.0, 2.0, 0, 0, 0))),
        ),
        (
            "noise: huge std",
            "std",
            Box::new(|| ok(BandLimitedNoise::new(1e308, 1.0, 2.0, 200, 0, 0))),
        ),
        (
            "kanai-tajimi: coarse dt",
            "omega_g",
            Box::new(|| {
                ok(KanaiTajimi {
                    omega_g: 1000.0,
                    ..kt()
                }
                .record(0))
            }),
        ),
        (
            "kanai-tajimi: duration < dt",
            "duration",
            Box::new(|| {
                ok(KanaiTajimi {
                    duration: 0.001,
                    ..kt()
                }
                .record(0))
            }),
        ),
        (
            "kanai-tajimi: t_strong < t_rise",
            "t_strong",
            Box::new(|| {
                ok(KanaiTajimi {
                    t_strong: 1.0,
                    ..kt()
                }
                .record(0))
            }),
        ),
        (
            "distribution: std 0",
            "std",
            Box::new(|| {
                Distribution::TruncatedNormal {
                    mean: 1.0,
                    std: 0.0,
                    lower: 0.0,
                    upper: 2.0,
                    method: TruncationMethod::InverseCdf,
                }
                .validate()
            }),
        ),
        (
            "distribution: bounds crossed",
            "lower",
            Box::new(|| {
                Distribution::TruncatedNormal {
                    mean: 1.0,
                    std: 1.0,
                    lower: 2.0,
                    upper: 1.0,
                    method: TruncationMethod::InverseCdf,
                }
                .validate()
            }),
        ),
        (
            "distribution: uniform crossed",
            "high",
            Box::new(|| {
                Distribution::Uniform {
                    low: 2.0,
                    high: 1.0,
                }
                .validate()
            }),
        ),
        (
            "distribution: lognormal overflow",
            "sigma_log",
            Box::new(|| {
                Distribution::LogNormal {
                    median: 1.0,
                    sigma_log: 40.0,
                }
                .validate()
            }),
        ),
        ("grid: dt 0", "dt", Box::new(|| ok(TimeGrid::new(1.0, 0.0)))),
        (
            "grid: dt > duration",
            "dt",
            Box::new(|| ok(TimeGrid::new(1.0, 2.0))),
        ),
        (
            "grid: huge",
            "dt",
            Box::new(|| ok(TimeGrid::new(1e300, 1e-300))),
        ),
        (
            "integrator: substeps 0",
            "substeps",
            Box::new(|| {
                IntegratorOptions {
                    substeps: 0,
                    ..Default::default()
                }
                .validate()
            }),
        ),
        (
            "tabulated: huge",
            "substeps",
            Box::new(|| {
                let load = ZeroLoad;
                ok(TabulatedLoad::new(
                    &load,
                    TimeGrid::new(1000.0, 1e-4)?,
                    100_000,
                ))
            }),
        ),
        (
            "fit: order above cap",
            "order_v",
            Box::new(|| {
                FitOptions {
                    order_v: 11,
                    ..Default::default()
                }
                .validate()
            }),
        ),
        (
            "fit: rcond >= 1",
            "rcond",
            Box::new(|| {
                FitOptions {
                    rcond: Some(2.0),
                    ..Default::default()
                }
                .validate()
            }),
        ),
        (
            "fit: lengths",
            "v",
            Box::new(|| {
                let r = record();
                ok(fit_surface(&r.x, &r.v[1..], &r.r, &FitOptions::default()))
            }),
        ),
        (
            "fit: NaN",
            "x",
            Box::new(move || {
                let r = record();
                let mut x = r.x.clone();
                x[3] = nan;
                ok(fit_surface(&x, &r.v, &r.r, &FitOptions::default()))
            }),
        ),
        (
            "fit: huge r",
            "r",
            Box::new(|| {
                let r = record();
                let big: Vec<f64> = r.r.iter().map(|a| a * 1e300).collect();
                ok(fit_surface(&r.x, &r.v, &big, &FitOptions::default()))
            }),
        ),
        (
            "fit: subnormal x",
            "x",
            Box::new(|| {
                let r = record();
                let tiny: Vec<f64> = r.x.iter().map(|a| a * 1e-310).collect();
                ok(fit_surface(&tiny, &r.v, &r.r, &FitOptions::default()))
            }),
        ),
        (
            "ranges: crossed",
            "ranges",
            Box::new(|| ok(Ranges::from_bounds(1.0, 0.0, -1.0, 1.0))),
        ),
        (
            "ranges: NaN",
            "v_min",
            Box::new(move || ok(Ranges::from_bounds(0.0, 1.0, nan, 1.0))),
        ),
        (
            "names: unknown basis",
            "basis",
            Box::new(|| ok(Basis::from_name("legendre"))),
        ),
        (
            "names: unknown model",
            "model",
            Box::new(|| ok(model_class::ModelClass::from_name("spring"))),
        ),
        (
            "paper case: 5",
            "case",
            Box::new(|| {
                ok(paper_case(
                    5,
                    &BlhParams::default(),
                    TruncationMethod::InverseCdf,
                ))
            }),
        ),
        (
            "ensemble: explicit invalid",
            "mass",
            Box::new(|| {
                let src = ParameterSource::Explicit(vec![BlhParams {
                    mass: -1.0,
                    ..Default::default()
                }]);
                let load = ZeroLoad;
                let ens = Ensemble::new(
                    src,
                    &load,
                    TimeGrid::new(1.0, 0.01)?,
                    IntegratorOptions::default(),
                )?;
                ens.run(0..1, 1, None, |s| {
                    s.record
                        .err()
                        .and_then(|st| st.error().cloned())
                        .map_or(Ok(()), Err)
                })?
                .into_iter()
                .collect()
            }),
        ),
        (
            "memory: absurd n",
            "n",
            Box::new(|| check_memory("the records", usize::MAX, 1 << 20, "run fewer")),
        ),
        (
            "law fit: chebyshev is not a law",
            "model",
            Box::new(|| {
                let r = record();
                let opts = model_class::LawFitOptions {
                    class: model_class::ModelClass::Chebyshev,
                    dt: 0.01,
                    prandtl_ishlinskii: law_fit::PiFitOptions {
                        thresholds: vec![0.01],
                        min_stiffness_fraction: 1e-4,
                        min_damping_fraction: 1e-4,
                        ridge: 0.0,
                    },
                    bilinear: Default::default(),
                    bouc_wen: Default::default(),
                };
                ok(model_class::fit_law(&r.x, &r.v, &r.r, &opts))
            }),
        ),
        (
            "stop grid: none",
            "n_stops",
            Box::new(|| ok(law_fit::threshold_grid(0, 0.1))),
        ),
    ]
}

#[test]
fn every_bad_input_is_a_typed_error_naming_its_argument() {
    let rows = rows();
    assert!(rows.len() >= 40);
    let mut failures = Vec::new();
    for (label, name, call) in rows {
        let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(call));
        let err = match out {
            Err(_) => {
                failures.push(format!("{label}: panicked"));
                continue;
            }
            Ok(Ok(())) => {
                failures.push(format!("{label}: accepted"));
                continue;
            }
            Ok(Err(e)) => e,
        };
        let msg = err.to_string();
        if named(&err) != Some(name) || !(msg.contains(name) || name == "load") {
            failures.push(format!("{label}: expected {name}, got {err:?}"));
        }
        if !(err.is_argument_error() || matches!(err, BlhError::ZeroRange { .. })) {
            failures.push(format!("{label}: not an argument error: {err:?}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
