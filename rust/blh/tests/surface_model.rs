//! Identified polynomial models driven through the integrator.

use blh::fit::{Ranges, Surface};
use blh::*;

/// A Duffing oscillator r = k x + c v + k3 x^3 as a power-series surface on the physical
/// states (ranges (0, 1, 0, 1) make u = x and w = v); coefficient [m * 2 + n] of x^m v^n.
fn duffing(k: f64, c: f64, k3: f64, ranges: Ranges) -> Surface {
    let mut a = vec![0.0; 8];
    a[2] = k;
    a[1] = c;
    a[6] = k3;
    Surface::new(Basis::Power, 3, 1, a, ranges).unwrap()
}

#[test]
fn a_system_inside_the_model_class_is_identified_and_reproduced() {
    let truth = SurfaceModel::new(
        duffing(
            K0,
            0.2,
            4000.0,
            Ranges {
                x_mid: 0.0,
                x_half: 1.0,
                v_mid: 0.0,
                v_half: 1.0,
            },
        ),
        Form::Fitted,
        f64::INFINITY,
    )
    .unwrap();
    let load = SweptSine::paper(SweepPhase::Paper);
    let grid = TimeGrid::new(5.0, 0.01).unwrap();
    let opts = IntegratorOptions::default();
    let table = TabulatedLoad::new(&load, grid, opts.substeps).unwrap();
    let rec = Oscillator {
        mass: 1.0,
        model: &truth,
    }
    .simulate(&table, &opts)
    .unwrap();
    let fit = fit_surface(
        &rec.x,
        &rec.v,
        &rec.r,
        &FitOptions {
            order_x: 3,
            order_v: 1,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(fit.nmse < 1e-20, "nmse {}", fit.nmse);
    for form in [Form::Fitted, Form::PhysicalPower] {
        let model = SurfaceModel::new(fit.surface.clone(), form, 3.0).unwrap();
        let again = Oscillator {
            mass: 1.0,
            model: &model,
        }
        .simulate(&table, &opts)
        .unwrap();
        let peak = rec.x.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let err = rec
            .x
            .iter()
            .zip(&again.x)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
            / peak;
        assert!(err <= 1e-6, "{form:?}: {err:e}");
    }
}

#[test]
fn a_softening_cubic_runs_away_and_the_time_is_reported() {
    // r = 0.1 v + k x - 100 k x^3 loses its stiffness beyond |x| = 0.1 and then runs away
    let id = Ranges {
        x_mid: 0.0,
        x_half: 1.0,
        v_mid: 0.0,
        v_half: 1.0,
    };
    let coeffs = vec![0.0, 0.1, K0, 0.0, 0.0, 0.0, -100.0 * K0, 0.0];
    let surface = Surface::new(Basis::Power, 3, 1, coeffs, id).unwrap();
    let load = Harmonic::new(3.0, 5.0, 0.0).unwrap();
    let grid = TimeGrid::new(20.0, 0.01).unwrap();
    let opts = IntegratorOptions::default();
    let table = TabulatedLoad::new(&load, grid, opts.substeps).unwrap();
    let run = |limit: f64| {
        let model = SurfaceModel::new(surface.clone(), Form::Fitted, limit).unwrap();
        Oscillator {
            mass: 1.0,
            model: &model,
        }
        .simulate(&table, &opts)
    };
    // no range limit: the state overflows and that is reported, with its time
    let t_overflow = match run(f64::INFINITY) {
        Err(BlhError::Diverged { t, reason }) => {
            assert!(reason.contains("not finite"), "{reason}");
            t
        }
        other => panic!("expected divergence, got {:?}", other.map(|r| r.summary)),
    };
    assert!(t_overflow > 0.0 && t_overflow < 20.0);
    // with a limit of one fitted half-range (|x| > 1 m here) it is caught earlier, by range
    match run(1.0) {
        Err(BlhError::Diverged { t, reason }) => {
            assert!(reason.contains("fitted half-range"), "{reason}");
            assert!(t <= t_overflow, "{t} > {t_overflow}");
        }
        other => panic!("expected divergence, got {:?}", other.map(|r| r.summary)),
    }
    assert!(SurfaceModel::new(surface, Form::Fitted, 0.5).is_err());
}

#[test]
fn surfaces_run_as_a_parallel_ensemble_in_order() {
    let load = SweptSine::paper(SweepPhase::Paper);
    let grid = TimeGrid::new(5.0, 0.01).unwrap();
    let opts = IntegratorOptions::default();
    let id = Ranges {
        x_mid: 0.0,
        x_half: 1.0,
        v_mid: 0.0,
        v_half: 1.0,
    };
    let models: Vec<SurfaceModel> = (0..16)
        .map(|i| {
            SurfaceModel::new(
                duffing(K0 * (1.0 + 0.05 * i as f64), 0.1, 100.0 * i as f64, id),
                Form::Fitted,
                f64::INFINITY,
            )
            .unwrap()
        })
        .collect();
    let one = simulate_models(&models, 1.0, ModelLoad::Shared(&load), grid, &opts, 1).unwrap();
    let two = simulate_models(&models, 1.0, ModelLoad::Shared(&load), grid, &opts, 2).unwrap();
    for (a, b) in one.iter().zip(&two) {
        assert_eq!(a.as_ref().unwrap().x, b.as_ref().unwrap().x);
    }
    let table = TabulatedLoad::new(&load, grid, opts.substeps).unwrap();
    let direct = Oscillator {
        mass: 1.0,
        model: &models[5],
    }
    .simulate(&table, &opts)
    .unwrap();
    assert_eq!(direct.x, one[5].as_ref().unwrap().x);
    // in place: the same histories, row by row
    let m = grid.n_times();
    let mut bufs: Vec<Vec<f64>> = (0..4).map(|_| vec![f64::NAN; models.len() * m]).collect();
    let [x, v, a, r] = &mut bufs[..] else {
        unreachable!()
    };
    let status = simulate_models_into(
        &models,
        1.0,
        ModelLoad::Shared(&load),
        grid,
        &opts,
        2,
        x,
        v,
        a,
        r,
    )
    .unwrap();
    assert!(status.iter().all(|s| s.is_ok()));
    for (i, rec) in one.iter().enumerate() {
        assert_eq!(
            &bufs[0][i * m..(i + 1) * m],
            rec.as_ref().unwrap().x.as_slice()
        );
        assert_eq!(
            &bufs[3][i * m..(i + 1) * m],
            rec.as_ref().unwrap().r.as_slice()
        );
    }
    // per realization: model i sees realization first + i
    let noise = RealizationLoad::BandLimitedNoise {
        std: 0.3,
        omega_low: 3.0,
        omega_high: 12.0,
        n_components: 100,
        seed: 5,
    };
    let per = simulate_models(
        &models[..3],
        1.0,
        ModelLoad::PerRealization {
            load: &noise,
            first: 7,
        },
        grid,
        &opts,
        2,
    )
    .unwrap();
    let l8 = BandLimitedNoise::new(0.3, 3.0, 12.0, 100, 5, 8).unwrap();
    let alone = Oscillator {
        mass: 1.0,
        model: &models[1],
    }
    .simulate(
        &TabulatedLoad::new(&l8, grid, opts.substeps).unwrap(),
        &opts,
    )
    .unwrap();
    assert_eq!(per[1].as_ref().unwrap().x, alone.x);
}
