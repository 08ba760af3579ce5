//! Criterion benchmarks of the blh core live in `core.rs` (`cargo bench` at the root); this
//! library holds the workloads they share with the profiling drivers.

use blh::*;

/// The stories of `n` three-story buildings near the Python preset `three_story_frame()`
/// (period 0.53 s, yield drift 0.02 m), each story's k1, k2 and x_y scaled by a factor
/// within +-10 % that differs between samples and stories.
pub fn three_story_buildings(n: usize) -> Vec<Vec<BilinearHysteretic>> {
    let k = [74.04e6, 59.23e6, 40.72e6];
    let c = [622.8e3, 498.2e3, 342.5e3];
    (0..n)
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
        .collect()
}

/// The floor masses of [`three_story_buildings`] \[kg\].
pub const THREE_STORY_MASSES: [f64; 3] = [1.0e5, 1.0e5, 0.8e5];

/// A 20 s record-like ground motion \[m/s^2\]: band-limited noise sampled at 10 ms and
/// piecewise linear between its samples, as an accelerogram.
pub fn record_like_motion() -> SampledForce {
    let noise = BandLimitedNoise::new(2.0, 0.5, 60.0, 200, 7, 0).unwrap();
    let times: Vec<f64> = (0..=2001).map(|k| k as f64 * 0.01).collect();
    let values = times.iter().map(|&t| noise.force(t)).collect();
    SampledForce::new(times, values).unwrap()
}
