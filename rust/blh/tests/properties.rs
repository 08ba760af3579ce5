//! Property tests over random valid parameters and loads (k2 <= k1).

use blh::*;
use proptest::prelude::*;

fn params() -> impl Strategy<Value = BlhParams> {
    (
        0.1f64..10.0,
        1e-3f64..0.1,
        1.0f64..200.0,
        0.0f64..1.0,
        0.0f64..2.0,
        0.0f64..2.0,
    )
        .prop_map(|(m, xy, k1, k2f, c1, c2)| BlhParams {
            mass: m,
            yield_displacement: xy,
            k1,
            k2: k2f * k1,
            c1,
            c2,
        })
}

/// A load and the highest circular frequency it reaches within the 3 s record.
fn loads() -> impl Strategy<Value = (Box<dyn Load>, f64)> {
    prop_oneof![
        (0.0f64..20.0, 0.2f64..30.0, -3.0f64..3.0).prop_map(|(a, w, ph)| (
            Box::new(Harmonic::new(a, w, ph).unwrap()) as Box<dyn Load>,
            w
        )),
        (
            0.0f64..20.0,
            0.2f64..10.0,
            0.2f64..20.0,
            1.0f64..20.0,
            any::<bool>()
        )
            .prop_map(|(a, w0, w1, ts, chirp)| {
                let phase = if chirp {
                    SweepPhase::Chirp
                } else {
                    SweepPhase::Paper
                };
                // instantaneous frequency: w0 + (w1 - w0) t / Ts (chirp) or twice that rate (paper)
                let rate = if chirp { 1.0 } else { 2.0 } * (w1 - w0) / ts;
                let w_max = w0.max(w0 + rate * 3.0).abs();
                (
                    Box::new(SweptSine::new(a, w0, w1, ts, phase).unwrap()) as Box<dyn Load>,
                    w_max,
                )
            }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn hysteretic_force_bounded_and_dissipation_monotone(p in params(), (load, w_load) in loads()) {
        let rec = simulate(&p, load.as_ref(), 3.0, 0.01, &IntegratorOptions::default()).unwrap();
        let bound = (p.k1 - p.k2) * p.yield_displacement;
        for i in 0..rec.t.len() {
            let c = if rec.regime[i] == 0 { p.c1 } else { p.c2 };
            let dev = rec.r[i] - p.k2 * rec.x[i] - c * rec.v[i];
            prop_assert!(dev.abs() <= bound * (1.0 + 1e-10) + 1e-12 * rec.r[i].abs());
        }
        let e = &rec.hysteretic_energy;
        let tol = 1e-12 * e.last().unwrap().abs() + 1e-300;
        prop_assert!(e.windows(2).all(|w| w[1] >= w[0] - tol));
        // RK4's energy error scales as (w h)^4 times the energy that flowed through
        let s = rec.summary;
        let h = 0.01 / IntegratorOptions::default().substeps as f64;
        let w = w_load.max((p.k1 / p.mass).sqrt());
        let flow = rec.input_work.iter().fold(0.0f64, |m, e| m.max(e.abs())) + s.viscous_energy + s.hysteretic_energy;
        let tol = (1e-9 + (w * h).powi(4)) * flow.max(1e-300);
        prop_assert!(s.energy_residual().abs() <= tol, "residual {} > {tol:e}", s.energy_residual());
    }

    #[test]
    fn fit_is_invariant_to_sample_order_and_scales_with_r(
        seed in 0u64..10_000, n in 40usize..300, s in prop_oneof![-1e3f64..-1e-3, 1e-3f64..1e3], ox in 0usize..5, ov in 0usize..5,
    ) {
        // deterministic pseudo-random cloud and surface from the seed
        let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let mut next = || { state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); ((state >> 11) as f64) / (1u64 << 53) as f64 - 0.5 };
        let x: Vec<f64> = (0..n).map(|_| 0.05 * next()).collect();
        let v: Vec<f64> = (0..n).map(|_| 0.3 * next()).collect();
        let r: Vec<f64> = x.iter().zip(&v).map(|(a, b)| 40.0 * a + 3.0 * b + 900.0 * a * a * a + next()).collect();
        let opts = FitOptions { order_x: ox, order_v: ov, ..Default::default() };
        let Ok(fit) = fit_surface(&x, &v, &r, &opts) else { return Ok(()) };
        prop_assume!(fit.condition < 1e8);
        // the coefficients are in r's units (normalized basis); rounding is relative to the
        // data's scale, not to a coefficient that cancels to near zero
        let cmax = fit.surface.coefficients.iter().fold(0.0f64, |m, c| m.max(c.abs()));
        let r_rms = (r.iter().map(|a| a * a).sum::<f64>() / n as f64).sqrt();
        let tol = 1e3 * fit.condition * f64::EPSILON * (cmax + r_rms);
        // reversed and interleaved order
        let perm: Vec<usize> = (0..n).map(|i| (i * 7919) % n).collect();
        let distinct = { let mut p = perm.clone(); p.sort(); p.dedup(); p.len() == n };
        let perm = if distinct { perm } else { (0..n).rev().collect() };
        let (xp, vp, rp): (Vec<f64>, Vec<f64>, Vec<f64>) = (perm.iter().map(|&i| x[i]).collect(), perm.iter().map(|&i| v[i]).collect(), perm.iter().map(|&i| r[i]).collect());
        let fp = fit_surface(&xp, &vp, &rp, &opts).unwrap();
        for (a, b) in fit.surface.coefficients.iter().zip(&fp.surface.coefficients) {
            prop_assert!((a - b).abs() <= tol, "order changed {a} -> {b} (tol {tol:e})");
        }
        let rs: Vec<f64> = r.iter().map(|ri| s * ri).collect();
        let fs = fit_surface(&x, &v, &rs, &opts).unwrap();
        for (a, b) in fit.surface.coefficients.iter().zip(&fs.surface.coefficients) {
            prop_assert!((s * a - b).abs() <= tol * s.abs(), "scaling: {} vs {b}", s * a);
        }
        prop_assert!((fit.nmse - fs.nmse).abs() <= 1e-10);
    }
}
