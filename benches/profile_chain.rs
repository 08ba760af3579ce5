//! Profiling driver for perf and callgrind: one thread, 200 (env BLH_SAMPLES) three-story
//! BLH chains under a 20 s record-like ground motion (band-limited noise sampled at 10 ms,
//! piecewise linear between its samples, as an accelerogram), simulated and identified.
//! `BLH_MODE_STEP` sets w_max h (default the crate's).
use blh::chain::{
    ChainEnsembleOptions, ChainLoad, ChainOptions, MAX_MODE_STEP, run_chain_ensemble,
};
use blh::*;

fn main() {
    let n: usize = std::env::var("BLH_SAMPLES").map_or(200, |s| s.parse().unwrap());
    let mode_step = std::env::var("BLH_MODE_STEP").map_or(MAX_MODE_STEP, |s| s.parse().unwrap());
    let noise = BandLimitedNoise::new(2.0, 0.5, 60.0, 200, 7, 0).unwrap();
    let times: Vec<f64> = (0..=2001).map(|k| k as f64 * 0.01).collect();
    let ag = SampledForce::new(
        times.clone(),
        times.iter().map(|&t| noise.force(t)).collect(),
    )
    .unwrap();
    // the Python preset `three_story_frame()`: period 0.53 s, yield drift 0.02 m
    let k = [74.04e6, 59.23e6, 40.72e6];
    let c = [622.8e3, 498.2e3, 342.5e3];
    let stories: Vec<Vec<BilinearHysteretic>> = (0..n)
        .map(|s| {
            (0..3)
                .map(|i| {
                    let f = 1.0 + 0.1 * ((s * 3 + i) as f64 * 0.618).sin();
                    BilinearHysteretic::from_params(&BlhParams {
                        mass: 1.0,
                        yield_displacement: 0.02 * f,
                        k1: k[i] * f,
                        k2: 0.05 * k[i] * f,
                        c1: c[i],
                        c2: c[i],
                    })
                })
                .collect()
        })
        .collect();
    let options = ChainEnsembleOptions {
        chain: ChainOptions {
            max_mode_step: mode_step,
            ..Default::default()
        },
        fit: Some(FitOptions {
            covariance: false,
            ..Default::default()
        }),
        keep_records: false,
    };
    let t0 = std::time::Instant::now();
    let (substeps, out) = run_chain_ensemble(
        &[1.0e5, 1.0e5, 0.8e5],
        &stories,
        ChainLoad {
            base_acceleration: Some(&ag),
            floor_forces: &[],
        },
        TimeGrid::new(20.0, 0.01).unwrap(),
        &options,
        1,
        None,
    )
    .unwrap();
    let secs = t0.elapsed().as_secs_f64();
    let steps = (n * 2000 * substeps) as f64;
    let eps: f64 = out
        .iter()
        .flat_map(|s| s.fits.iter())
        .map(|f| f.as_ref().unwrap().eps)
        .sum();
    let events: usize = out
        .iter()
        .flat_map(|s| s.stories.iter())
        .map(|s| s.n_events)
        .sum();
    println!(
        "{n} samples, {substeps} substeps: {secs:.3} s, {:.0} ns a regular step, {:.1} events a sample; sum eps {eps:.6}",
        secs / steps * 1e9,
        events as f64 / n as f64
    );
}
