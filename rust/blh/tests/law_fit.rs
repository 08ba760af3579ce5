//! Identification of laws with memory from noise-free simulated records: parameters are
//! recovered, and the fits refuse bad input with typed errors.

use blh::law_fit::{
    BlhFitOptions, PiFitOptions, fit_bilinear, fit_prandtl_ishlinskii, threshold_grid,
};
use blh::prandtl_ishlinskii::PrandtlIshlinskii;
use blh::*;

fn reference_record() -> Record {
    reference_record_of(&BlhParams::default())
}

/// The element's record under the paper's sweep (5 s, dt 0.01 s, default substeps).
fn reference_record_of(params: &BlhParams) -> Record {
    simulate(
        params,
        &SweptSine::paper(SweepPhase::Paper),
        5.0,
        0.01,
        &IntegratorOptions::default(),
    )
    .unwrap()
}

/// The record of a unit-mass law under the paper's sweep (5 s, dt 0.01 s, 8 substeps).
fn sweep_record<M: RestoringForce>(model: &M) -> Record {
    let load = SweptSine::paper(SweepPhase::Paper);
    let grid = TimeGrid::new(5.0, 0.01).unwrap();
    let table = TabulatedLoad::new(&load, grid, 8).unwrap();
    let options = IntegratorOptions {
        substeps: 8,
        ..Default::default()
    };
    Oscillator { mass: 1.0, model }
        .simulate(&table, &options)
        .unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn parametric_blh_recovers_the_reference_element() {
    let rec = reference_record();
    let p = BlhParams::default();
    let fit = fit_bilinear(&rec.x, &rec.v, &rec.r, 0.01, &BlhFitOptions::default()).unwrap();
    assert!(!fit.censored);
    assert!(fit.nmse <= 1e-6, "nmse {:e}", fit.nmse);
    for (name, got, want) in [
        ("x_y", fit.params.yield_displacement, p.yield_displacement),
        ("k1", fit.params.k1, p.k1),
        ("k2", fit.params.k2, p.k2),
    ] {
        assert!(
            rel(got, want) <= 1e-3,
            "{name}: {got} vs {want} ({:e})",
            rel(got, want)
        );
    }
    assert!(
        fit.standard_errors
            .iter()
            .all(|s| s.is_finite() && *s >= 0.0),
        "{:?}",
        fit.standard_errors
    );
}

#[test]
fn a_yield_displacement_below_one_grid_step_is_found() {
    // strongly yielding: x_y a few thousandths of the excursion, below the first of the
    // 24 grid points and below a quarter of it, where a single grid's search would start
    for xy in [6.4e-4, 3.2e-4, 1e-4] {
        let p = BlhParams {
            yield_displacement: xy,
            ..BlhParams::default()
        };
        let rec = reference_record_of(&p);
        let extent = rec.x.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(xy < 0.25 * extent / 24.0, "x_y {xy}, max |x| {extent}");
        let fit = fit_bilinear(&rec.x, &rec.v, &rec.r, 0.01, &BlhFitOptions::default()).unwrap();
        assert!(!fit.censored);
        let got = fit.params.yield_displacement;
        assert!(
            rel(got, xy) <= 1e-3,
            "x_y {got} vs {xy} ({:e})",
            rel(got, xy)
        );
        assert!(fit.nmse <= 1e-6, "nmse {:e}", fit.nmse);
    }
}

#[test]
fn a_record_below_yield_gives_a_censored_yield_displacement() {
    let load = Harmonic::new(0.005 * K0, 0.3 * 2.0 * std::f64::consts::PI, 0.0).unwrap();
    let rec = simulate(
        &BlhParams::default(),
        &load,
        5.0,
        0.01,
        &IntegratorOptions::default(),
    )
    .unwrap();
    let peak = rec.x.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(peak < 0.02);
    let fit = fit_bilinear(&rec.x, &rec.v, &rec.r, 0.01, &BlhFitOptions::default()).unwrap();
    assert!(fit.censored, "{fit:?} peak {peak}");
    assert!(fit.params.yield_displacement >= 0.99 * peak && fit.params.yield_displacement <= 0.02);
    assert!(
        rel(fit.params.k1, K0) < 1e-3,
        "elastic stiffness {}",
        fit.params.k1
    );
}

#[test]
fn prandtl_ishlinskii_recovers_a_simulated_law() {
    let extent = 0.05;
    let rho = threshold_grid(8, extent).unwrap();
    let w: Vec<f64> = (0..8).map(|k| 3.0 + 2.0 * k as f64).collect();
    let truth = PrandtlIshlinskii::new(4.0, rho.clone(), w.clone(), 0.02).unwrap();
    let rec = sweep_record(&truth);
    let options = PiFitOptions {
        thresholds: rho,
        min_stiffness_fraction: 1e-4,
        min_damping_fraction: 1e-4,
        ridge: 0.0,
    };
    let fit = fit_prandtl_ishlinskii(&rec.x, &rec.v, &rec.r, 0.01, &options).unwrap();
    assert!(fit.converged);
    assert!(fit.nmse < 1e-10, "nmse {:e}", fit.nmse);
    let peak = rec.x.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for (k, (&want, &got)) in w.iter().zip(&fit.model.weights).enumerate() {
        assert_eq!(fit.unsaturated[k], options.thresholds[k] > peak, "stop {k}");
        if !fit.unsaturated[k] {
            assert!(rel(got, want) < 1e-4, "w_{k}: {got} vs {want}");
        }
    }
    assert!(fit.model.weights.iter().all(|w| *w >= 0.0));
    assert!(
        rel(fit.model.damping, 0.02) < 1e-4,
        "c {}",
        fit.model.damping
    );
}

#[test]
fn sixteen_stops_fit_the_reference_record() {
    let rec = reference_record();
    let extent = rec.x.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let fit = fit_prandtl_ishlinskii(
        &rec.x,
        &rec.v,
        &rec.r,
        0.01,
        &PiFitOptions::uniform(16, extent).unwrap(),
    )
    .unwrap();
    assert!(fit.eps <= 0.01, "eps {}", fit.eps);
    assert!(fit.model.linear_stiffness > 0.0 && fit.model.damping > 0.0);
}

#[test]
fn bad_input_gets_typed_errors() {
    let rec = reference_record();
    let (x, v, r) = (&rec.x, &rec.v, &rec.r);
    let named = |e: BlhError| match e {
        BlhError::InvalidInput { name, .. } | BlhError::InvalidParameter { name, .. } => name,
        other => panic!("unexpected {other:?}"),
    };
    assert_eq!(named(threshold_grid(0, 1.0).unwrap_err()), "n_stops");
    assert_eq!(
        named(PrandtlIshlinskii::new(1.0, vec![], vec![], 0.0).unwrap_err()),
        "thresholds"
    );
    assert_eq!(
        named(PrandtlIshlinskii::new(1.0, vec![0.2, 0.1], vec![1.0, 1.0], 0.0).unwrap_err()),
        "thresholds"
    );
    assert_eq!(
        named(PrandtlIshlinskii::new(1.0, vec![0.1], vec![-1.0], 0.0).unwrap_err()),
        "weights"
    );
    let bad = PiFitOptions {
        thresholds: vec![0.01, 0.01],
        min_stiffness_fraction: 1e-4,
        min_damping_fraction: 1e-4,
        ridge: 0.0,
    };
    assert_eq!(
        named(fit_prandtl_ishlinskii(x, v, r, 0.01, &bad).unwrap_err()),
        "thresholds"
    );
    assert_eq!(
        named(fit_bilinear(x, v, r, -0.01, &BlhFitOptions::default()).unwrap_err()),
        "dt"
    );
    assert_eq!(
        named(fit_bilinear(x, &v[..10], r, 0.01, &BlhFitOptions::default()).unwrap_err()),
        "v"
    );
    let short = fit_prandtl_ishlinskii(
        &x[..20],
        &v[..20],
        &r[..20],
        0.01,
        &PiFitOptions::uniform(16, 0.05).unwrap(),
    );
    assert!(
        matches!(
            short,
            Err(BlhError::TooFewPoints {
                n_points: 20,
                n_coef: 18
            })
        ),
        "{short:?}"
    );
}

#[test]
fn bouc_wen_class_identifies_bouc_wen_truth() {
    use blh::bouc_wen::BoucWen;
    use blh::law_fit::{BoucWenFitOptions, fit_bouc_wen};
    let truth = BoucWen::blh_equivalent(&BlhParams::default(), 2.0).unwrap();
    let rec = sweep_record(&truth);
    let fit = fit_bouc_wen(&rec.x, &rec.v, &rec.r, 0.01, &BoucWenFitOptions::default()).unwrap();
    assert!(fit.converged, "{}", fit.message);
    assert!(fit.nmse <= 1e-6, "nmse {:e}", fit.nmse);
    for (name, got, want) in [
        ("k", fit.model.stiffness, truth.stiffness),
        ("alpha", fit.model.alpha, truth.alpha),
        ("n", fit.model.exponent, truth.exponent),
        ("ultimate z", fit.model.ultimate_z(), truth.ultimate_z()),
    ] {
        assert!(rel(got, want) <= 1e-4, "{name}: {got} vs {want}");
    }
    // a search cut short says so
    let short = BoucWenFitOptions {
        max_evaluations: 10,
        ..Default::default()
    };
    let fit = fit_bouc_wen(&rec.x, &rec.v, &rec.r, 0.01, &short).unwrap();
    assert!(!fit.converged && fit.message.contains("did not meet its tolerance"));
}

#[test]
fn hold_out_selection_of_the_stop_count() {
    use blh::law_fit::select_n_stops;
    let rec = reference_record();
    let extent = rec.x.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let records = [(&rec.x[..], &rec.v[..], &rec.r[..])];
    let sel = select_n_stops(&records, 0.01, extent, &[4, 16, 64], 0.25).unwrap();
    assert_eq!(sel.candidates, vec![4, 16, 64]);
    // more stops describe the bilinear loop better, on data the fit did not see
    assert!(
        sel.holdout_nmse[2] < sel.holdout_nmse[0],
        "{:?}",
        sel.holdout_nmse
    );
    let best = sel
        .holdout_nmse
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let k = sel
        .candidates
        .iter()
        .position(|k| *k == sel.n_stops)
        .unwrap();
    assert!(sel.holdout_nmse[k] <= 1.1 * best);
    assert!(select_n_stops(&records, 0.01, extent, &[16], 0.95).is_err());
    assert!(select_n_stops(&records, 0.01, extent, &[], 0.25).is_err());
}

/// The Prandtl-Ishlinskii ridge: no weight is the plain fit; a growing weight shrinks the
/// stop weights' total and never the fit below the plain one's accuracy.
#[test]
fn the_stop_weight_ridge_shrinks_the_weights() {
    let extent = 0.05;
    let rho = threshold_grid(8, extent).unwrap();
    let w: Vec<f64> = (0..8).map(|k| 3.0 + 2.0 * k as f64).collect();
    let truth = PrandtlIshlinskii::new(4.0, rho.clone(), w, 0.02).unwrap();
    let rec = sweep_record(&truth);
    let fit = |ridge: f64| {
        let options = PiFitOptions {
            thresholds: rho.clone(),
            min_stiffness_fraction: 1e-4,
            min_damping_fraction: 1e-4,
            ridge,
        };
        fit_prandtl_ishlinskii(&rec.x, &rec.v, &rec.r, 0.01, &options).unwrap()
    };
    let plain = fit(0.0);
    let total = |f: &blh::law_fit::PiFit| f.model.weights.iter().sum::<f64>();
    let totals: Vec<f64> = [1e-3, 1e-1, 10.0].iter().map(|&r| total(&fit(r))).collect();
    assert!(totals[0] <= total(&plain) * (1.0 + 1e-9));
    assert!(totals.windows(2).all(|t| t[1] <= t[0]), "{totals:?}");
    assert!(fit(10.0).nmse > plain.nmse);
    let bad = PiFitOptions {
        thresholds: rho.clone(),
        min_stiffness_fraction: 1e-4,
        min_damping_fraction: 1e-4,
        ridge: -1.0,
    };
    assert!(fit_prandtl_ishlinskii(&rec.x, &rec.v, &rec.r, 0.01, &bad).is_err());
}

/// The forward hold-out choice of the stop-weight ridge: on a noise-free record of a true
/// Prandtl-Ishlinskii law the plain fit is exact, so any ridge only biases it and the
/// choice is 0; each score is the hold-out nmse of a fit with that ridge.
#[test]
fn forward_hold_out_selection_of_the_stop_weight_ridge() {
    use blh::law_fit::{holdout_nmse_prandtl_ishlinskii, select_stop_ridge};
    let rho = threshold_grid(8, 0.05).unwrap();
    let w: Vec<f64> = (0..8).map(|k| 3.0 + 2.0 * k as f64).collect();
    let truth = PrandtlIshlinskii::new(4.0, rho.clone(), w, 0.02).unwrap();
    let rec = sweep_record(&truth);
    let records = [(&rec.x[..], &rec.v[..], &rec.r[..])];
    let options = PiFitOptions {
        thresholds: rho,
        min_stiffness_fraction: 1e-4,
        min_damping_fraction: 1e-4,
        ridge: 0.0,
    };
    let candidates = [0.0, 1e-3, 1e-1, 10.0];
    let sel = select_stop_ridge(&records, 0.01, &options, &candidates, 0.25).unwrap();
    assert_eq!(sel.ridge, 0.0);
    assert!(sel.holdout_nmse[0] < 1e-10, "{:?}", sel.holdout_nmse);
    let n_train = (0.75 * rec.x.len() as f64).round() as usize;
    for (&ridge, &score) in candidates.iter().zip(&sel.holdout_nmse) {
        let with = PiFitOptions {
            ridge,
            ..options.clone()
        };
        let direct =
            holdout_nmse_prandtl_ishlinskii(&rec.x, &rec.v, &rec.r, 0.01, &with, n_train).unwrap();
        assert_eq!(score.to_bits(), direct.to_bits());
    }
    // the ridge enters the hold-out fit: a heavy one scores worse than a light one
    assert!(
        sel.holdout_nmse[3] > 10.0 * sel.holdout_nmse[1],
        "{:?}",
        sel.holdout_nmse
    );
    for bad in [[-1.0].as_slice(), [f64::NAN].as_slice(), [].as_slice()] {
        assert!(select_stop_ridge(&records, 0.01, &options, bad, 0.25).is_err());
    }
}
