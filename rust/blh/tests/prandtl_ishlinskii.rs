//! The Prandtl-Ishlinskii law under the event-locating integrator: the one-stop law is the
//! BLH element, energy balances with non-negative dissipation, and RK4 keeps its order
//! through stop saturations and reversals.

use blh::prandtl_ishlinskii::PrandtlIshlinskii;
use blh::*;
use proptest::prelude::*;

fn run(
    model: &PrandtlIshlinskii,
    mass: f64,
    load: &dyn Load,
    duration: f64,
    dt: f64,
    substeps: usize,
) -> Record {
    let grid = TimeGrid::new(duration, dt).unwrap();
    let table = TabulatedLoad::new(load, grid, substeps).unwrap();
    let options = IntegratorOptions {
        substeps,
        ..Default::default()
    };
    Oscillator { mass, model }
        .simulate(&table, &options)
        .unwrap()
}

#[test]
fn one_stop_law_is_the_blh_element() {
    let p = BlhParams::default();
    let pi =
        PrandtlIshlinskii::new(p.k2, vec![p.yield_displacement], vec![p.k1 - p.k2], p.c1).unwrap();
    let load = SweptSine::paper(SweepPhase::Paper);
    let truth = simulate(&p, &load, 5.0, 0.01, &IntegratorOptions::default()).unwrap();
    let rec = run(&pi, p.mass, &load, 5.0, 0.01, 2);
    let scale = truth.x.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let err = rec
        .x
        .iter()
        .zip(&truth.x)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(err <= 1e-11 * scale, "max |x_PI - x_BLH| = {err:e}");
    let r_err = rec
        .r
        .iter()
        .zip(&truth.r)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        r_err <= 1e-9 * p.k1 * scale,
        "max |r_PI - r_BLH| = {r_err:e}"
    );
    // the same turning points: a yield is a saturation, an unloading a release
    assert_eq!(rec.summary.n_yield_events, truth.summary.n_yield_events);
}

/// Observed order of the state at the end of a record whose stops saturate and release.
#[test]
fn rk4_keeps_its_order_through_stop_events() {
    let pi = PrandtlIshlinskii::new(
        4.0,
        vec![0.005, 0.012, 0.02, 0.03],
        vec![10.0, 8.0, 6.0, 4.0],
        0.05,
    )
    .unwrap();
    let load = Harmonic::new(1.5, 5.0, 0.3).unwrap();
    let end = |substeps| {
        let rec = run(&pi, 1.0, &load, 4.0, 0.05, substeps);
        (*rec.x.last().unwrap(), *rec.v.last().unwrap())
    };
    let reference = end(512);
    let err = |s| {
        let (x, v) = end(s);
        ((x - reference.0).powi(2) + (v - reference.1).powi(2) / 25.0).sqrt()
    };
    let (e1, e2) = (err(4), err(8));
    let order = (e1 / e2).log2();
    assert!(
        order >= 3.7,
        "observed order {order:.2} (errors {e1:e}, {e2:e})"
    );
    let rec = run(&pi, 1.0, &load, 4.0, 0.05, 8);
    assert!(
        rec.events.len() > 8,
        "the record must cross stop events: {}",
        rec.events.len()
    );
}

fn laws() -> impl Strategy<Value = PrandtlIshlinskii> {
    (
        1usize..8,
        0.0f64..20.0,
        0.0f64..1.0,
        prop::collection::vec((1e-3f64..0.05, 0.0f64..30.0), 8),
    )
        .prop_map(|(k, a, c, pairs)| {
            let mut rho: Vec<f64> = pairs[..k].iter().map(|p| p.0).collect();
            rho.sort_by(f64::total_cmp);
            rho.dedup_by(|a, b| (*a - *b).abs() < 1e-4);
            let w: Vec<f64> = pairs[..rho.len()].iter().map(|p| p.1).collect();
            PrandtlIshlinskii::new(a, rho, w, c).unwrap()
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Work in = kinetic + stored + viscous + hysteretic, and the hysteretic dissipation
    /// never decreases, under random passive laws and random harmonic and noise loads.
    #[test]
    fn energy_balances_with_nonnegative_dissipation(
        law in laws(),
        amp in 0.05f64..3.0,
        w in 0.5f64..15.0,
        seed in 0u64..1000,
        noise in any::<bool>(),
    ) {
        let load: Box<dyn Load> = if noise {
            Box::new(BandLimitedNoise::new(amp, 0.5, 15.0, 64, seed, 0).unwrap())
        } else {
            Box::new(Harmonic::new(amp, w, 0.0).unwrap())
        };
        let rec = run(&law, 1.0, load.as_ref(), 4.0, 0.01, 4);
        let s = &rec.summary;
        let scale = s.input_work.abs().max(s.viscous_energy + s.hysteretic_energy).max(1e-12);
        prop_assert!(s.energy_residual().abs() <= 1e-6 * scale, "residual {} of {}", s.energy_residual(), scale);
        let tol = 1e-9 * scale;
        prop_assert!(rec.hysteretic_energy.windows(2).all(|p| p[1] >= p[0] - tol));
        prop_assert!(rec.hysteretic_energy.last().copied().unwrap_or(0.0) >= -tol);
    }
}
