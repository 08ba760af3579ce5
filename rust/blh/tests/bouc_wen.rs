//! The Bouc-Wen law under the event-locating integrator: its order, its energy balance and
//! its ultimate force.

use blh::bouc_wen::BoucWen;
use blh::*;
use proptest::prelude::*;

fn run(model: &BoucWen, load: &dyn Load, duration: f64, dt: f64, substeps: usize) -> Record {
    let grid = TimeGrid::new(duration, dt).unwrap();
    let table = TabulatedLoad::new(load, grid, substeps).unwrap();
    let options = IntegratorOptions {
        substeps,
        ..Default::default()
    };
    Oscillator { mass: 1.0, model }
        .simulate(&table, &options)
        .unwrap()
}

fn nominal() -> BoucWen {
    BoucWen::blh_equivalent(&BlhParams::default(), 2.0).unwrap()
}

#[test]
fn rk4_keeps_fourth_order_through_reversals_and_z_crossings() {
    let bw = nominal();
    let load = SweptSine::paper(SweepPhase::Paper);
    let end = |substeps| {
        let rec = run(&bw, &load, 5.0, 0.05, substeps);
        (*rec.x.last().unwrap(), *rec.v.last().unwrap())
    };
    let reference = end(1024);
    let err = |s| {
        let (x, v) = end(s);
        ((x - reference.0).powi(2) + ((v - reference.1) / (2.0 * std::f64::consts::PI)).powi(2))
            .sqrt()
    };
    let (e1, e2) = (err(8), err(16));
    let order = (e1 / e2).log2();
    assert!(
        order >= 3.9,
        "observed order {order:.2} (errors {e1:e}, {e2:e})"
    );
}

#[test]
fn blh_equivalent_saturates_at_the_yield_displacement() {
    let bw = nominal();
    assert!((bw.ultimate_z() - 0.02).abs() < 1e-15);
    let rec = run(&bw, &SweptSine::paper(SweepPhase::Paper), 5.0, 0.01, 2);
    let z_max = rec.z.iter().fold(0.0f64, |m, z| m.max(z.abs()));
    assert!(z_max < 0.02 && z_max > 0.015, "max |z| {z_max}");
}

#[test]
fn constraints_are_typed_errors() {
    let name = |r: Result<BoucWen>| match r.unwrap_err() {
        BlhError::InvalidParameter { name, .. } => name,
        e => panic!("{e:?}"),
    };
    assert_eq!(
        name(BoucWen::new(0.0, 0.1, 1.0, 1.0, 2.0, 0.0)),
        "stiffness"
    );
    assert_eq!(name(BoucWen::new(1.0, 1.5, 1.0, 1.0, 2.0, 0.0)), "alpha");
    assert_eq!(name(BoucWen::new(1.0, 0.1, 1.0, 2.0, 2.0, 0.0)), "gamma");
    assert_eq!(name(BoucWen::new(1.0, 0.1, -1.0, 0.5, 2.0, 0.0)), "beta");
    assert_eq!(name(BoucWen::new(1.0, 0.1, 1.0, 1.0, 0.5, 0.0)), "exponent");
    assert_eq!(name(BoucWen::new(1.0, 0.1, 1.0, 1.0, 2.0, -1.0)), "damping");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn energy_balances_with_nonnegative_dissipation(
        k in 5.0f64..80.0,
        alpha in 0.0f64..0.5,
        zu in 0.01f64..0.05,
        ratio in -0.9f64..0.9,
        n in prop_oneof![Just(1.0), Just(2.0), 1.0f64..4.0],
        c in 0.0f64..0.5,
        amp in 0.1f64..3.0,
        seed in 0u64..1000,
    ) {
        // beta + gamma = zu^-n, |gamma| <= beta. gamma near -beta makes the z equation stiff
        // (relaxation rate (beta - gamma) |v| |z|^(n-1)), beyond what an explicit step of
        // h = 2.5 ms resolves; the ranges keep it resolved
        let total = zu.powf(-n);
        let beta = total / (1.0 + ratio);
        let gamma = total - beta;
        prop_assume!(beta >= gamma.abs());
        let bw = BoucWen::new(k, alpha, beta, gamma, n, c).unwrap();
        let load = BandLimitedNoise::new(amp, 0.5, 15.0, 64, seed, 0).unwrap();
        let rec = run(&bw, &load, 4.0, 0.01, 4);
        let s = &rec.summary;
        let scale = s.input_work.abs().max(s.viscous_energy + s.hysteretic_energy).max(1e-12);
        prop_assert!(s.energy_residual().abs() <= 1e-6 * scale, "residual {} of {}", s.energy_residual(), scale);
        let tol = 1e-9 * scale;
        prop_assert!(rec.hysteretic_energy.windows(2).all(|p| p[1] >= p[0] - tol));
    }
}
