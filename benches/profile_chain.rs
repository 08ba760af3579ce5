//! Profiling driver for perf and callgrind: one thread, 200 (env BLH_SAMPLES) three-story
//! BLH chains under a 20 s record-like ground motion (band-limited noise sampled at 10 ms,
//! piecewise linear between its samples, as an accelerogram), simulated and identified.
//! `BLH_MODE_STEP` sets w_max h (default the crate's).
use blh::chain::{
    ChainEnsembleOptions, ChainLoad, ChainOptions, MAX_MODE_STEP, run_chain_ensemble,
};
use blh::*;
use blh_benches::{THREE_STORY_MASSES, record_like_motion, three_story_buildings};

fn main() {
    let n: usize = std::env::var("BLH_SAMPLES").map_or(200, |s| s.parse().unwrap());
    let mode_step = std::env::var("BLH_MODE_STEP").map_or(MAX_MODE_STEP, |s| s.parse().unwrap());
    let ag = record_like_motion();
    let stories = three_story_buildings(n);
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
        &THREE_STORY_MASSES,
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
