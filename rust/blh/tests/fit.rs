//! The restoring-force fit: exact recovery, the three equivalent forms, rank policy,
//! and the paper's reference case.

use blh::fit::evaluate;
use blh::*;

/// Deterministic scattered points covering [-1, 1]^2 after normalization.
fn scattered(n: usize) -> (Vec<f64>, Vec<f64>) {
    let x = (0..n)
        .map(|i| 0.03 * (0.37 * i as f64).sin() + 0.004)
        .collect();
    let v = (0..n)
        .map(|i| 0.2 * (0.23 * i as f64 + 0.5).cos() - 0.01)
        .collect();
    (x, v)
}

fn max_abs(a: &[f64]) -> f64 {
    a.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

#[test]
fn recovers_an_exact_chebyshev_surface() {
    let (x, v) = scattered(400);
    for (ox, ov) in [(3, 3), (2, 4), (5, 1), (0, 2)] {
        let n = (ox + 1) * (ov + 1);
        let c: Vec<f64> = (0..n)
            .map(|k| ((k * 7 + 3) % 11) as f64 / 5.0 - 1.0)
            .collect();
        let ranges = Ranges::from_data(&x, &v).unwrap();
        let r: Vec<f64> = x
            .iter()
            .zip(&v)
            .map(|(&xi, &vi)| {
                let (u, w) = ranges.normalize(xi, vi);
                evaluate(Basis::Chebyshev, &c, ox, ov, u, w)
            })
            .collect();
        let opts = FitOptions {
            order_x: ox,
            order_v: ov,
            ..Default::default()
        };
        let fit = fit_surface(&x, &v, &r, &opts).unwrap();
        let err = fit
            .surface
            .coefficients
            .iter()
            .zip(&c)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err <= 1e-10 * max_abs(&c), "orders {ox}x{ov}: {err:e}");
        assert!(fit.nmse < 1e-20);
        assert_eq!(fit.rank, n);
    }
}

#[test]
fn three_forms_agree_on_the_data_range() {
    let rec = simulate(
        &BlhParams::default(),
        &SweptSine::paper(SweepPhase::Paper),
        5.0,
        0.01,
        &Default::default(),
    )
    .unwrap();
    for (ox, ov) in [(3, 3), (1, 2), (3, 0), (2, 3)] {
        for basis in [Basis::Chebyshev, Basis::Power] {
            let opts = FitOptions {
                order_x: ox,
                order_v: ov,
                basis,
                ..Default::default()
            };
            let fit = fit_surface(&rec.x, &rec.v, &rec.r, &opts).unwrap();
            let norm = fit.surface.normalized_power_series();
            let phys = fit.surface.power_series().unwrap();
            let cheb = fit.surface.chebyshev();
            let rmax = max_abs(&rec.r);
            for (&xi, &vi) in rec.x.iter().zip(&rec.v) {
                let (u, w) = fit.surface.ranges.normalize(xi, vi);
                let a = evaluate(Basis::Chebyshev, &cheb, ox, ov, u, w);
                let b = evaluate(Basis::Power, &norm, ox, ov, u, w);
                let c = evaluate(Basis::Power, &phys, ox, ov, xi, vi);
                let d = fit.surface.predict(xi, vi);
                for other in [b, c, d] {
                    assert!(
                        (a - other).abs() <= 1e-10 * rmax,
                        "{basis:?} {ox}x{ov}: {a} vs {other}"
                    );
                }
            }
        }
    }
}

#[test]
fn chebyshev_and_power_bases_give_the_same_surface() {
    let rec = simulate(
        &BlhParams::default(),
        &SweptSine::paper(SweepPhase::Chirp),
        5.0,
        0.01,
        &Default::default(),
    )
    .unwrap();
    let cheb = fit_surface(&rec.x, &rec.v, &rec.r, &FitOptions::default()).unwrap();
    let pow = fit_surface(
        &rec.x,
        &rec.v,
        &rec.r,
        &FitOptions {
            basis: Basis::Power,
            ..Default::default()
        },
    )
    .unwrap();
    let diff = cheb
        .surface
        .chebyshev()
        .iter()
        .zip(pow.surface.chebyshev())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff < 1e-10, "{diff:e}");
    assert!((cheb.nmse - pow.nmse).abs() < 1e-12);
}

#[test]
fn reference_case_lands_near_the_paper() {
    // The paper's Table 2 (Chebyshev C_ij), rows T_i(u), columns T_j(w)
    let paper = [
        -0.020, 0.399, 0.185, 0.080, 0.785, -0.159, -0.292, -0.060, 0.241, -0.168, 0.082, -0.067,
        -0.136, -0.095, 0.001, 0.011,
    ];
    let rec = simulate(
        &BlhParams::default(),
        &SweptSine::paper(SweepPhase::Paper),
        5.0,
        0.01,
        &Default::default(),
    )
    .unwrap();
    let fit = fit_surface(&rec.x, &rec.v, &rec.r, &FitOptions::default()).unwrap();
    for (k, (ours, theirs)) in fit.surface.coefficients.iter().zip(paper).enumerate() {
        assert!(
            (ours - theirs).abs() <= 0.03,
            "C[{}][{}]: {ours} vs {theirs}",
            k / 4,
            k % 4
        );
    }
    assert!((fit.eps - 0.084).abs() < 0.01, "eps {}", fit.eps);
    assert!(
        fit.condition > 10.0 && fit.condition < 100.0,
        "condition {}",
        fit.condition
    );
}

#[test]
fn steady_harmonic_record_is_rank_deficient() {
    // points on an ellipse: u^2 + w^2 = 1 makes columns dependent
    let n = 500;
    let x: Vec<f64> = (0..n).map(|i| 0.02 * (i as f64 * 0.0314).sin()).collect();
    let v: Vec<f64> = (0..n).map(|i| 0.02 * (i as f64 * 0.0314).cos()).collect();
    let r: Vec<f64> = x.iter().zip(&v).map(|(a, b)| 40.0 * a + 0.1 * b).collect();
    match fit_surface(&x, &v, &r, &FitOptions::default()) {
        Err(BlhError::RankDeficient { rank, n_coef }) => {
            assert_eq!(n_coef, 16);
            assert!(rank < 16);
            let msg = BlhError::RankDeficient { rank, n_coef }.to_string();
            assert!(msg.contains(&format!("rank {rank}")));
        }
        other => panic!("expected RankDeficient, got {other:?}"),
    }
    let opts = FitOptions {
        rank_policy: RankPolicy::MinNorm,
        ..Default::default()
    };
    let fit = fit_surface(&x, &v, &r, &opts).unwrap();
    assert!(fit.min_norm && fit.rank < 16);
    assert!(
        fit.nmse < 1e-12,
        "the linear surface is in the span: nmse {}",
        fit.nmse
    );
    assert!(fit.surface.coefficients.iter().all(|c| c.is_finite()));
}

#[test]
fn covariance_matches_the_normal_equations() {
    let (x, v) = scattered(300);
    let r: Vec<f64> = x
        .iter()
        .zip(&v)
        .enumerate()
        .map(|(i, (a, b))| 30.0 * a + b * b + 0.01 * ((i * 37 % 17) as f64 - 8.0))
        .collect();
    let opts = FitOptions {
        order_x: 2,
        order_v: 2,
        ..Default::default()
    };
    let fit = fit_surface(&x, &v, &r, &opts).unwrap();
    // independent: (A^T A) cov / sigma^2 = I
    let p = 9;
    let mut ata = vec![0.0; p * p];
    let mut bu = [0.0; 3];
    let mut bw = [0.0; 3];
    for (&xi, &vi) in x.iter().zip(&v) {
        let (u, w) = fit.surface.ranges.normalize(xi, vi);
        Basis::Chebyshev.values(u, &mut bu);
        Basis::Chebyshev.values(w, &mut bw);
        let row: Vec<f64> = (0..p).map(|k| bu[k / 3] * bw[k % 3]).collect();
        for a in 0..p {
            for b in 0..p {
                ata[a * p + b] += row[a] * row[b];
            }
        }
    }
    for a in 0..p {
        for b in 0..p {
            let prod: f64 = (0..p)
                .map(|k| ata[a * p + k] * fit.covariance[k * p + b])
                .sum::<f64>()
                / fit.residual_variance;
            let expected = if a == b { 1.0 } else { 0.0 };
            assert!((prod - expected).abs() < 1e-9, "({a},{b}): {prod}");
        }
    }
}

#[test]
fn bad_fit_inputs_are_named() {
    let (x, v) = scattered(100);
    let r = x.clone();
    let err = |e: BlhError| e.to_string();
    let o = FitOptions::default();
    assert!(matches!(
        fit_surface(&x[..10], &v[..10], &r[..10], &o),
        Err(BlhError::TooFewPoints { n_points: 10, .. })
    ));
    assert!(err(fit_surface(&x, &v[..50], &r, &o).unwrap_err()).contains("v"));
    let mut xn = x.clone();
    xn[7] = f64::NAN;
    assert!(err(fit_surface(&xn, &v, &r, &o).unwrap_err()).contains("x[7]"));
    let zeros = vec![0.0; 100];
    assert!(matches!(
        fit_surface(&zeros, &v, &r, &o),
        Err(BlhError::ZeroRange { name: "x", .. })
    ));
    let high = FitOptions {
        order_x: 11,
        ..Default::default()
    };
    let msg = err(fit_surface(&x, &v, &r, &high).unwrap_err());
    assert!(msg.contains("order_x") && msg.contains("[0, 10]"), "{msg}");
}

#[test]
fn denormalization_of_off_centre_high_orders_is_refused() {
    // x far from zero relative to its range: (1 + |mid| / half)^I explodes
    let n = 400;
    let x: Vec<f64> = (0..n)
        .map(|i| 100.0 + 0.01 * (i as f64 * 0.1).sin())
        .collect();
    let v: Vec<f64> = (0..n).map(|i| (i as f64 * 0.13).cos()).collect();
    let r: Vec<f64> = x.iter().zip(&v).map(|(a, b)| a + b).collect();
    let opts = FitOptions {
        order_x: 4,
        order_v: 1,
        ..Default::default()
    };
    let fit = fit_surface(&x, &v, &r, &opts).unwrap();
    assert!(matches!(
        fit.surface.power_series(),
        Err(BlhError::Denormalization { .. })
    ));
}

#[test]
fn extreme_magnitudes_fit_or_fail_cleanly() {
    // found by the fit fuzzer: var(r) overflowed and nmse came back NaN
    let x = [3.2126e-319, 0.0];
    let v = [0.0, 8.3657562063015e-310];
    let r = [1.6822e-319, -5.486124068793689e+303];
    let opts = FitOptions {
        order_x: 0,
        order_v: 0,
        ..Default::default()
    };
    match fit_surface(&x, &v, &r, &opts) {
        Ok(f) => {
            assert!(f.nmse.is_finite() && f.surface.coefficients.iter().all(|c| c.is_finite()))
        }
        Err(e) => assert!(!matches!(e, BlhError::Internal(_)), "{e}"),
    }
    // huge values fit exactly like their scaled copy, with a finite covariance, up to the
    // force scale whose square stays a double; beyond it r is refused by name
    let (xs, vs) = scattered(200);
    let r1: Vec<f64> = xs.iter().zip(&vs).map(|(a, b)| a + b * b).collect();
    let f1 = fit_surface(&xs, &vs, &r1, &FitOptions::default()).unwrap();
    let scale = 1e140;
    let big: Vec<f64> = r1.iter().map(|ri| ri * scale).collect();
    let fb = fit_surface(&xs, &vs, &big, &FitOptions::default()).unwrap();
    for (a, b) in f1.surface.coefficients.iter().zip(&fb.surface.coefficients) {
        assert!((a * scale - b).abs() <= 1e-9 * scale * max_abs(&f1.surface.coefficients));
    }
    assert!((f1.nmse - fb.nmse).abs() < 1e-12);
    assert!(fb.covariance.iter().all(|c| c.is_finite()) && fb.residual_variance.is_finite());
    let huge: Vec<f64> = r1.iter().map(|ri| ri * 1e300).collect();
    match fit_surface(&xs, &vs, &huge, &FitOptions::default()) {
        Err(BlhError::InvalidInput { name: "r", reason }) => {
            assert!(reason.contains("rescale"), "{reason}")
        }
        other => panic!("r of 1e300 must be refused by name, got {other:?}"),
    }
    // a subnormal range of x is a zero range (its reciprocal powers overflow)
    let tiny: Vec<f64> = xs.iter().map(|a| a * 1e-310).collect();
    assert!(matches!(
        fit_surface(&tiny, &vs, &r1, &FitOptions::default()),
        Err(BlhError::ZeroRange { name: "x", .. })
    ));
}

/// The moment-based normal equations (default) against pivoted QR on the design: same
/// coefficients, covariance, residual and singular values, for both bases and several
/// orders on simulated records; ill-conditioned designs fall back to QR exactly.
#[test]
fn normal_equations_agree_with_qr() {
    let load = SweptSine::paper(SweepPhase::Paper);
    let soft = BlhParams {
        k1: 0.3 * K0,
        yield_displacement: 0.005,
        ..Default::default()
    };
    for p in [BlhParams::default(), soft] {
        let rec = simulate(&p, &load, 5.0, 0.01, &Default::default()).unwrap();
        for (ox, ov) in [(3, 3), (1, 2), (4, 4), (0, 3), (2, 0)] {
            for basis in [Basis::Chebyshev, Basis::Power] {
                let auto = FitOptions {
                    order_x: ox,
                    order_v: ov,
                    basis,
                    ..Default::default()
                };
                let qr = FitOptions {
                    solver: Solver::Qr,
                    ..auto
                };
                let (a, b) = (
                    fit_surface(&rec.x, &rec.v, &rec.r, &auto).unwrap(),
                    fit_surface(&rec.x, &rec.v, &rec.r, &qr).unwrap(),
                );
                let rel = |x: f64, y: f64, scale: f64| (x - y).abs() / scale;
                let cmax = max_abs(&b.surface.coefficients);
                for (x, y) in a.surface.coefficients.iter().zip(&b.surface.coefficients) {
                    assert!(rel(*x, *y, cmax) < 1e-10, "{basis:?} {ox}x{ov}: {x} vs {y}");
                }
                let vmax = max_abs(&b.covariance);
                for (x, y) in a.covariance.iter().zip(&b.covariance) {
                    assert!(
                        rel(*x, *y, vmax) < 1e-8,
                        "{basis:?} {ox}x{ov} covariance: {x} vs {y}"
                    );
                }
                assert!(
                    rel(a.nmse, b.nmse, b.nmse) < 1e-9,
                    "{} vs {}",
                    a.nmse,
                    b.nmse
                );
                for (x, y) in a.singular_values.iter().zip(&b.singular_values) {
                    assert!(rel(*x, *y, *y) < 1e-9, "singular values {x} vs {y}");
                }
                assert!(rel(a.condition, b.condition, b.condition) < 1e-9);
                assert_eq!(b.method, FitMethod::PivotedQr);
                let expected = if b.condition <= blh::fit::NORMAL_EQUATIONS_MAX_CONDITION {
                    FitMethod::NormalEquations
                } else {
                    FitMethod::PivotedQr
                };
                assert_eq!(
                    a.method, expected,
                    "{basis:?} {ox}x{ov}: condition {}",
                    b.condition
                );
                if (ox, ov, basis) == (3, 3, Basis::Chebyshev) {
                    assert_eq!(
                        a.method,
                        FitMethod::NormalEquations,
                        "the paper's fit takes the fast path"
                    );
                }
            }
        }
    }
    // power basis at orders 8 x 8: far beyond the normal-equations bound, so QR is used
    let rec = simulate(&BlhParams::default(), &load, 5.0, 0.01, &Default::default()).unwrap();
    let auto = FitOptions {
        order_x: 8,
        order_v: 8,
        basis: Basis::Power,
        rank_policy: RankPolicy::MinNorm,
        ..Default::default()
    };
    let a = fit_surface(&rec.x, &rec.v, &rec.r, &auto).unwrap();
    let b = fit_surface(
        &rec.x,
        &rec.v,
        &rec.r,
        &FitOptions {
            solver: Solver::Qr,
            ..auto
        },
    )
    .unwrap();
    assert!(a.condition > blh::fit::NORMAL_EQUATIONS_MAX_CONDITION);
    assert_eq!(a, b);
    assert_eq!(a.method, FitMethod::PivotedQr);
}

/// Ridge: no weight is the plain fit, a growing weight shrinks the equilibrated
/// coefficients monotonically toward zero, and the QR solver refuses it.
#[test]
fn ridge_shrinks_the_fit_monotonically() {
    let rec = simulate(
        &BlhParams::default(),
        &SweptSine::paper(SweepPhase::Paper),
        5.0,
        0.01,
        &Default::default(),
    )
    .unwrap();
    let fit = |ridge: f64| {
        fit_surface(
            &rec.x,
            &rec.v,
            &rec.r,
            &FitOptions {
                ridge,
                ..Default::default()
            },
        )
        .unwrap()
    };
    let plain = fit(0.0);
    let tiny = fit(1e-14);
    for (a, b) in plain
        .surface
        .coefficients
        .iter()
        .zip(&tiny.surface.coefficients)
    {
        assert!((a - b).abs() <= 1e-9 * max_abs(&plain.surface.coefficients));
    }
    let norms: Vec<f64> = [1e-6, 1e-3, 1e-1, 1e1, 1e3]
        .iter()
        .map(|&r| max_abs(&fit(r).surface.coefficients))
        .collect();
    assert!(
        norms.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-12)),
        "{norms:?}"
    );
    assert!(norms[4] < 1e-2 * max_abs(&plain.surface.coefficients));
    assert!(fit(1e-3).covariance.iter().all(|c| c.is_finite()));
    let qr = FitOptions {
        ridge: 1e-3,
        solver: blh::Solver::Qr,
        ..Default::default()
    };
    assert!(matches!(
        qr.validate(),
        Err(BlhError::InvalidInput { name: "ridge", .. })
    ));
}

/// The estimated condition number (the ensembles' default) bounds the exact one from
/// above within sqrt(p); a fit that stays on the normal equations has the same
/// coefficients bit for bit, and one whose estimate crosses the bound moves to QR, whose
/// condition is exact.
#[test]
fn estimated_condition_brackets_the_exact_one() {
    let load = SweptSine::paper(SweepPhase::Paper);
    let base = BlhParams::default();
    let mut moved_to_qr = 0;
    let mut fits = 0;
    for (k, (xy, k1)) in [
        (0.02, 1.0),
        (0.005, 0.3),
        (0.05, 2.0),
        (0.002, 1.0),
        (0.01, 0.15),
    ]
    .into_iter()
    .enumerate()
    {
        let p = BlhParams {
            yield_displacement: xy,
            k1: k1 * K0,
            ..base
        };
        let rec = simulate(&p, &load, 5.0, 0.01, &Default::default()).unwrap();
        for (ox, ov) in [(3, 3), (1, 2), (4, 4), (0, 3), (2, 0), (5, 5)] {
            for basis in [Basis::Chebyshev, Basis::Power] {
                let exact = FitOptions {
                    order_x: ox,
                    order_v: ov,
                    basis,
                    ..Default::default()
                };
                let est = FitOptions {
                    condition_number: ConditionNumber::Estimate,
                    ..exact
                };
                let (a, b) = (
                    fit_surface(&rec.x, &rec.v, &rec.r, &exact).unwrap(),
                    fit_surface(&rec.x, &rec.v, &rec.r, &est).unwrap(),
                );
                fits += 1;
                let n_coef = ((ox + 1) * (ov + 1)) as f64;
                let what = format!("record {k}, {basis:?} {ox}x{ov}");
                if b.method == FitMethod::NormalEquations {
                    assert!(b.singular_values.is_empty(), "{what}");
                    assert!(
                        b.condition >= a.condition * (1.0 - 1e-9)
                            && b.condition <= n_coef.sqrt() * a.condition * (1.0 + 1e-9),
                        "{what}: estimate {} against exact {}",
                        b.condition,
                        a.condition
                    );
                    assert_eq!(a.method, FitMethod::NormalEquations, "{what}");
                    assert_eq!(a.surface, b.surface, "{what}");
                    assert_eq!((a.nmse, a.rank), (b.nmse, b.rank), "{what}");
                } else {
                    // QR computes the exact value (from R, where the exact path may have
                    // used the Gram eigenvalues: the same to rounding)
                    assert!(
                        (b.condition - a.condition).abs() <= 1e-9 * a.condition,
                        "{what}: {} against {}",
                        b.condition,
                        a.condition
                    );
                    assert_eq!(b.singular_values.len(), (ox + 1) * (ov + 1), "{what}");
                    if a.method == FitMethod::NormalEquations {
                        moved_to_qr += 1;
                        assert!(a.condition <= blh::fit::NORMAL_EQUATIONS_MAX_CONDITION);
                        assert!(
                            n_coef.sqrt() * a.condition > blh::fit::NORMAL_EQUATIONS_MAX_CONDITION,
                            "{what}: only a design within sqrt(p) of the bound may move"
                        );
                    }
                }
            }
        }
    }
    assert_eq!(fits, 60);
    eprintln!("{moved_to_qr} of {fits} designs moved from the normal equations to QR");
}
