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

fn bench(c: &mut Criterion) {
    let load = SweptSine::paper(SweepPhase::Paper);
    let grid = TimeGrid::new(5.0, 0.01).unwrap();
    let opts = IntegratorOptions::default();
    // the study's ensembles keep summaries and fits, not records
    let lean = IntegratorOptions {
        arrays: RecordArrays::FitInputs,
        ..opts
    };
    // as the study's ensembles: no per-sample covariance
    let fit = FitOptions {
        covariance: false,
        ..Default::default()
    };
    let p = BlhParams::default();
    c.bench_function("simulate reference case (501 samples)", |b| {
        b.iter(|| simulate(black_box(&p), &load, 5.0, 0.01, &opts).unwrap())
    });
    let rec = simulate(&p, &load, 5.0, 0.01, &opts).unwrap();
    c.bench_function("fit 501 points, orders 3x3", |b| {
        b.iter(|| fit_surface(black_box(&rec.x), &rec.v, &rec.r, &fit).unwrap())
    });
    let with_covariance = FitOptions {
        covariance: true,
        ..fit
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
    g.bench_function("2000 simulations, 2 threads, in groups of LANES", |b| {
        b.iter(|| {
            blh::parallel::with_threads(2, || {
                use rayon::prelude::*;
                oscillators
                    .par_chunks(LANES)
                    .map(|c| {
                        simulate_group(c, &table, &lean)
                            .into_iter()
                            .map(|r| r.unwrap().summary.x_rms)
                            .sum::<f64>()
                    })
                    .sum::<f64>()
            })
            .unwrap()
        })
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
                    .map(|r| fit_surface(&r.x, &r.v, &r.r, &fit).unwrap().eps)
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

criterion_group!(benches, bench);
criterion_main!(benches);
