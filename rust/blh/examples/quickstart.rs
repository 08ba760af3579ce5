//! Using the core crate from Rust: one oscillator simulated and identified, a Monte Carlo
//! ensemble of the paper's case 1 on every core, and a three-story building.
//! Run: `cargo run --release -p blh --example quickstart`
use blh::chain::{Chain, ChainLoad, ChainOptions};
use blh::ensemble::{Ensemble, ParameterSource, paper_case, summarize_sample};
use blh::*;

fn main() -> Result<()> {
    // the paper's reference oscillator under its swept sine, 5 s at dt = 0.01 s
    let load = SweptSine::paper(SweepPhase::Paper);
    let rec = simulate(
        &BlhParams::default(),
        &load,
        5.0,
        0.01,
        &IntegratorOptions::default(),
    )?;
    println!(
        "reference case: x_rms {:.6} m, {} yield events",
        rec.summary.x_rms, rec.summary.n_yield_events
    );

    // the Masri-Caughey fit: a 3 x 3 Chebyshev surface r(x, v)
    let fit = fit_surface(&rec.x, &rec.v, &rec.r, &FitOptions::default())?;
    println!(
        "identified: eps {:.4}, condition {:.1}, C10 {:.4}",
        fit.eps,
        fit.condition,
        fit.surface.chebyshev()[4]
    );

    // 2000 samples of the paper's case 1 (k1 and k2 random), simulated and fitted in parallel
    let base = BlhParams::default();
    let source = ParameterSource::Random {
        base,
        random: paper_case(1, &base, TruncationMethod::InverseCdf)?,
        seed: 0,
    };
    let ens = Ensemble::new(
        source,
        &load,
        TimeGrid::new(5.0, 0.01)?,
        IntegratorOptions::default(),
    )?;
    let fits = FitOptions::default();
    let out = ens.run(0..2000, 0, None, |s| {
        summarize_sample(s, Some(&fits), false)
    })?;
    let x_rms: Vec<f64> = out
        .iter()
        .filter_map(|s| s.summary.map(|m| m.x_rms))
        .collect();
    let mean = x_rms.iter().sum::<f64>() / x_rms.len() as f64;
    println!(
        "case 1: {} samples ok, mean x_rms {mean:.10} m",
        x_rms.len()
    );

    // a three-story shear building of BLH stories under a harmonic ground motion
    let stories: Vec<BilinearHysteretic> = [2.0e8, 1.6e8, 1.0e8]
        .iter()
        .map(|&k| {
            BilinearHysteretic::from_params(&BlhParams {
                mass: 1.0,
                yield_displacement: 0.01,
                k1: k,
                k2: 0.1 * k,
                c1: 1e-3 * k,
                c2: 1e-3 * k,
            })
        })
        .collect();
    let chain = Chain {
        masses: vec![1.0e5, 1.0e5, 0.8e5],
        stories: stories.iter().collect(),
    };
    let ground = Harmonic::new(12.0, 2.0 * std::f64::consts::PI * 1.5, 0.0)?;
    let building = chain.simulate(
        ChainLoad {
            base_acceleration: Some(&ground),
            floor_forces: &[],
        },
        TimeGrid::new(6.0, 0.01)?,
        &ChainOptions::default(),
    )?;
    let peaks: Vec<String> = building
        .drift
        .iter()
        .map(|d| format!("{:.4}", d.iter().fold(0.0f64, |m, x| m.max(x.abs()))))
        .collect();
    println!(
        "building: peak drifts {} m, {} story switches, energy residual {:.1e} J",
        peaks.join(", "),
        building.events.len(),
        building.energy_residual
    );
    Ok(())
}
