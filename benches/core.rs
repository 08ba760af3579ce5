//! `cargo bench` at the repository root: the reference workload of the paper study.
use blh::ensemble::{Ensemble, ParameterSource, paper_case, summarize_sample};
use blh::*;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn source(case: u32) -> ParameterSource {
    let base = BlhParams::default();
    ParameterSource::Random {
        base,
        random: paper_case(case, &base, TruncationMethod::InverseCdf).unwrap(),
        seed: 0,
    }
}

/// The reference workload's load and grid, with the integrator options of the study's
/// ensembles (records of x, v and r only: they keep summaries and fits, not records).
fn reference() -> (SweptSine, TimeGrid, IntegratorOptions) {
    let lean = IntegratorOptions {
        arrays: RecordArrays::FitInputs,
        ..Default::default()
    };
    let grid = TimeGrid::new(5.0, 0.01).unwrap();
    (SweptSine::paper(SweepPhase::Paper), grid, lean)
}

/// The fit of the study's ensembles: no per-sample covariance, the condition estimated.
fn ensemble_fit() -> FitOptions {
    FitOptions {
        covariance: false,
        condition_number: ConditionNumber::Estimate,
        ..Default::default()
    }
}

fn bench(c: &mut Criterion) {
    let (load, grid, lean) = reference();
    let opts = IntegratorOptions::default();
    let fit = ensemble_fit();
    // as identify_batch: one exact fit per record, without the covariance
    let exact_fit = FitOptions {
        condition_number: ConditionNumber::Exact,
        ..fit
    };
    let p = BlhParams::default();
    c.bench_function("simulate reference case (501 samples)", |b| {
        b.iter(|| simulate(black_box(&p), &load, 5.0, 0.01, &opts).unwrap())
    });
    let rec = simulate(&p, &load, 5.0, 0.01, &opts).unwrap();
    c.bench_function("fit 501 points, orders 3x3", |b| {
        b.iter(|| fit_surface(black_box(&rec.x), &rec.v, &rec.r, &fit).unwrap())
    });
    c.bench_function("fit 501 points, orders 3x3, exact condition", |b| {
        b.iter(|| fit_surface(black_box(&rec.x), &rec.v, &rec.r, &exact_fit).unwrap())
    });
    let with_covariance = FitOptions {
        covariance: true,
        ..exact_fit
    };
    c.bench_function("fit 501 points, orders 3x3, with covariance", |b| {
        b.iter(|| fit_surface(black_box(&rec.x), &rec.v, &rec.r, &with_covariance).unwrap())
    });

    let mut g = c.benchmark_group("ensemble");
    g.sample_size(10);
    for threads in [1, 2] {
        let ens = Ensemble::new(source(4), &load, grid, lean).unwrap();
        g.bench_function(format!("2000 simulations, {threads} thread(s)"), |b| {
            b.iter(|| {
                ens.run(0..2000, threads, None, |s| {
                    s.record.map(|r| r.summary.x_rms).ok()
                })
                .unwrap()
            })
        });
        g.bench_function(format!("2000 simulate + fit, {threads} thread(s)"), |b| {
            b.iter(|| {
                ens.run(0..2000, threads, None, |s| {
                    summarize_sample(s, Some(&fit), false)
                })
                .unwrap()
            })
        });
    }
    // the lanes' gain: the same 2000 samples one at a time and in groups of LANES
    let params: Vec<BlhParams> = (0..2000).map(|i| source(4).params(i).unwrap()).collect();
    let models: Vec<BilinearHysteretic> =
        params.iter().map(BilinearHysteretic::from_params).collect();
    let oscillators: Vec<Oscillator<'_, BilinearHysteretic>> = params
        .iter()
        .zip(&models)
        .map(|(p, model)| Oscillator {
            mass: p.mass,
            model,
        })
        .collect();
    let table = TabulatedLoad::new(&load, grid, lean.substeps).unwrap();
    g.bench_function("2000 simulations, 2 threads, one sample at a time", |b| {
        b.iter(|| {
            blh::parallel::with_threads(2, || {
                use rayon::prelude::*;
                oscillators
                    .par_iter()
                    .map(|o| o.simulate(&table, &lean).unwrap().summary.x_rms)
                    .sum::<f64>()
            })
            .unwrap()
        })
    });
    // runs of LANES on 2 threads, each simulated by `simulate`
    fn grouped<S>(
        oscillators: &[Oscillator<'_, BilinearHysteretic>],
        table: &TabulatedLoad<'_>,
        options: &IntegratorOptions,
        simulate: S,
    ) -> f64
    where
        S: Fn(
                &[Oscillator<'_, BilinearHysteretic>],
                &TabulatedLoad<'_>,
                &IntegratorOptions,
            ) -> Vec<blh::error::Result<Record>>
            + Sync,
    {
        blh::parallel::with_threads(2, || {
            use rayon::prelude::*;
            oscillators
                .par_chunks(LANES)
                .map(|c| {
                    simulate(c, table, options)
                        .into_iter()
                        .map(|r| r.unwrap().summary.x_rms)
                        .sum::<f64>()
                })
                .sum::<f64>()
        })
        .unwrap()
    }
    // this processor's width (group_width()), then every width on any processor
    g.bench_function("2000 simulations, 2 threads, in groups of LANES", |b| {
        b.iter(|| grouped(&oscillators, &table, &lean, simulate_group))
    });
    g.bench_function("2000 simulations, 2 threads, in groups of 2", |b| {
        b.iter(|| grouped(&oscillators, &table, &lean, simulate_group_of::<_, 2>))
    });
    g.bench_function("2000 simulations, 2 threads, in groups of 4", |b| {
        b.iter(|| grouped(&oscillators, &table, &lean, simulate_group_of::<_, 4>))
    });
    let records: Vec<Record> = Ensemble::new(source(4), &load, grid, lean)
        .unwrap()
        .run(0..2000, 0, None, |s| s.record.unwrap())
        .unwrap();
    g.bench_function("batch fit of 2000 records", |b| {
        b.iter(|| {
            blh::parallel::with_threads(0, || {
                use rayon::prelude::*;
                records
                    .par_iter()
                    .map(|r| fit_surface(&r.x, &r.v, &r.r, &exact_fit).unwrap().eps)
                    .collect::<Vec<_>>()
            })
            .unwrap()
        })
    });
    for substeps in [2, 1] {
        let opts = IntegratorOptions { substeps, ..lean };
        let name =
            format!("study core: 4 cases x 2000 simulate + fit + summaries, {substeps} substep(s)");
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut mean = 0.0;
                for case in 1..=4 {
                    let ens = Ensemble::new(source(case), &load, grid, opts).unwrap();
                    let out = ens
                        .run(0..2000, 0, None, |s| summarize_sample(s, Some(&fit), false))
                        .unwrap();
                    mean += out
                        .iter()
                        .filter_map(|s| s.summary.map(|m| m.x_rms))
                        .sum::<f64>()
                        / 2000.0;
                }
                mean
            })
        });
    }
    g.finish();
}

/// The classes with memory: identification of 2000 case-4 records (2 threads) and driving
/// 2000 identified Prandtl-Ishlinskii laws for 20 s under a quake, events located.
fn memory_classes(c: &mut Criterion) {
    use blh::law_fit::threshold_grid;
    use blh::model_class::{LawFitOptions, ModelClass, fit_law_batch};
    let (load, grid, lean) = reference();
    let records: Vec<Record> = Ensemble::new(source(4), &load, grid, lean)
        .unwrap()
        .run(0..2000, 0, None, |s| s.record.unwrap())
        .unwrap();
    let column = |f: fn(&Record) -> &[f64]| -> Vec<&[f64]> { records.iter().map(f).collect() };
    let (x, v, r) = (column(|r| &r.x), column(|r| &r.v), column(|r| &r.r));
    let extent = records
        .iter()
        .flat_map(|r| &r.x)
        .fold(0.0f64, |m, x| m.max(x.abs()));
    let options = |class, n_stops| LawFitOptions {
        class,
        dt: 0.01,
        prandtl_ishlinskii: blh::law_fit::PiFitOptions::uniform(n_stops, extent).unwrap(),
        bilinear: Default::default(),
        bouc_wen: Default::default(),
    };
    let mut g = c.benchmark_group("memory classes");
    g.sample_size(10);
    for (name, class, k) in [
        (
            "identify 2000 case-4 records, PI K = 16, 2 threads",
            ModelClass::PrandtlIshlinskii,
            16,
        ),
        (
            "identify 2000 case-4 records, parametric BLH, 2 threads",
            ModelClass::Bilinear,
            16,
        ),
    ] {
        let opts = options(class, k);
        g.bench_function(name, |b| {
            b.iter(|| fit_law_batch(&x, &v, &r, &opts, 2).unwrap())
        });
    }
    let opts = options(ModelClass::PrandtlIshlinskii, 16);
    let models: Vec<PrandtlIshlinskii> = fit_law_batch(&x, &v, &r, &opts, 2)
        .unwrap()
        .into_iter()
        .map(|f| {
            blh::model_class::prandtl_ishlinskii_from(
                &f.unwrap().parameters,
                &threshold_grid(16, extent).unwrap(),
            )
            .unwrap()
        })
        .collect();
    // the Python KanaiTajimi defaults, pga 1 m/s^2
    let quake = blh::load::KanaiTajimi {
        pga: 1.0,
        omega_g: 15.6,
        zeta_g: 0.6,
        t_rise: 2.0,
        t_strong: 8.0,
        decay: 0.5,
        duration: 20.01,
        dt: 0.005,
        seed: 0,
    }
    .record(0)
    .unwrap();
    let quake_grid = TimeGrid::new(20.0, 0.01).unwrap();
    let base = BaseExcitation::new(1.0, std::sync::Arc::new(quake)).unwrap();
    g.bench_function(
        "drive 2000 PI laws (K = 16) for 20 s under a quake, 2 threads",
        |b| {
            b.iter(|| {
                simulate_models(&models, 1.0, ModelLoad::Shared(&base), quake_grid, &lean, 2)
                    .unwrap()
                    .iter()
                    .filter(|r| r.is_ok())
                    .count()
            })
        },
    );
    g.finish();
}

/// Shear buildings: 2000 uncertain three-story buildings under a 20 s record-like ground
/// motion, simulated and every story identified (the chain ensemble), on 2 threads.
fn chains(c: &mut Criterion) {
    use blh::chain::{ChainEnsembleOptions, ChainLoad, run_chain_ensemble};
    use blh_benches::{THREE_STORY_MASSES, record_like_motion, three_story_buildings};
    let ag = record_like_motion();
    let stories = three_story_buildings(2000);
    let options = ChainEnsembleOptions {
        fit: Some(FitOptions {
            covariance: false,
            ..Default::default()
        }),
        ..Default::default()
    };
    let grid = TimeGrid::new(20.0, 0.01).unwrap();
    let mut g = c.benchmark_group("chains");
    g.sample_size(10);
    g.bench_function(
        "2000 three-story buildings x 20 s, simulate + identify, 2 threads",
        |b| {
            b.iter(|| {
                let load = ChainLoad {
                    base_acceleration: Some(&ag),
                    floor_forces: &[],
                };
                run_chain_ensemble(&THREE_STORY_MASSES, &stories, load, grid, &options, 2, None)
                    .unwrap()
                    .1
                    .len()
            })
        },
    );
    g.finish();
}

/// The accumulator's own work, apart from the simulations and fits that feed it: one
/// sub-block of histories folded into the per-time moments, with and without the x(t)
/// quantile sketches (as `accumulate_ensemble` does per 512 samples).
fn accumulator(c: &mut Criterion) {
    use blh::accumulate::{AccumulatorOptions, EnsembleAccumulator, SUB_BLOCK};
    let (load, grid, lean) = reference();
    let fit = ensemble_fit();
    let samples = Ensemble::new(source(4), &load, grid, lean)
        .unwrap()
        .run(0..SUB_BLOCK, 0, None, |s| {
            summarize_sample(s, Some(&fit), true)
        })
        .unwrap();
    let batch: Vec<_> = samples
        .iter()
        .map(|s| (s, s.record.as_ref().map(|r| (&r.x[..], &r.r[..]))))
        .collect();
    let mut g = c.benchmark_group("accumulator");
    for history_bands in [true, false] {
        let options = AccumulatorOptions {
            history_bands,
            ..Default::default()
        };
        let mut acc = EnsembleAccumulator::new(grid.n_times(), Some(&fit), &options).unwrap();
        let name = format!(
            "fold {SUB_BLOCK} histories x {} times, {}",
            grid.n_times(),
            if history_bands {
                "with x(t) sketches"
            } else {
                "moments only"
            }
        );
        g.bench_function(name, |b| b.iter(|| acc.add_batch(black_box(&batch)).len()));
    }
    g.finish();
}

criterion_group!(benches, bench, memory_classes, chains, accumulator);
criterion_main!(benches);
