//! Ensembles: the reproducibility contract of docs/theory/sampling.md, statuses, and truncated sampling.

use blh::ensemble::*;
use blh::sampling::*;
use blh::*;

fn case_source(case: u32, seed: u64) -> ParameterSource {
    let base = BlhParams::default();
    ParameterSource::Random {
        base,
        random: paper_case(case, &base, TruncationMethod::InverseCdf).unwrap(),
        seed,
    }
}

fn run(src: ParameterSource, range: std::ops::Range<usize>, threads: usize) -> Vec<SampleSummary> {
    let load = SweptSine::paper(SweepPhase::Paper);
    let grid = TimeGrid::new(5.0, 0.01).unwrap();
    let ens = Ensemble::new(src, &load, grid, IntegratorOptions::default()).unwrap();
    let fit = FitOptions::default();
    ens.run(range, threads, None, |s| {
        summarize_sample(s, Some(&fit), false)
    })
    .unwrap()
}

fn bits(s: &[SampleSummary]) -> Vec<u64> {
    s.iter()
        .flat_map(|x| {
            let mut v: Vec<u64> = x.params.to_array().iter().map(|p| p.to_bits()).collect();
            if let Some(sm) = &x.summary {
                v.extend([sm.x_rms, sm.r_rms, sm.hysteretic_energy].map(f64::to_bits));
            }
            if let Some(f) = &x.fit {
                v.extend(f.surface.coefficients.iter().map(|c| c.to_bits()));
                v.push(f.eps.to_bits());
            }
            v
        })
        .collect()
}

#[test]
fn bit_identical_for_any_thread_count_and_chunking() {
    let one = run(case_source(4, 7), 0..120, 1);
    let two = run(case_source(4, 7), 0..120, 2);
    assert_eq!(bits(&one), bits(&two));
    let mut pieces = run(case_source(4, 7), 0..33, 2);
    pieces.extend(run(case_source(4, 7), 33..34, 1));
    pieces.extend(run(case_source(4, 7), 34..120, 2));
    assert_eq!(bits(&one), bits(&pieces));
    assert!(one.iter().all(|s| s.status.is_ok()));
}

#[test]
fn common_random_numbers_across_cases() {
    let c1 = case_source(1, 11);
    let c4 = case_source(4, 11);
    for i in [0usize, 5, 1999, 123_456] {
        let (a, b) = (c1.params(i).unwrap(), c4.params(i).unwrap());
        assert_eq!(
            a.yield_displacement.to_bits(),
            b.yield_displacement.to_bits()
        );
        assert_eq!(a.k1, BlhParams::default().k1);
        assert_ne!(b.k1, BlhParams::default().k1);
    }
    let other_seed = case_source(1, 12).params(5).unwrap();
    assert_ne!(
        other_seed.yield_displacement,
        c1.params(5).unwrap().yield_displacement
    );
}

#[test]
fn truncated_normal_moments_match_spec() {
    // CV 0.5, bound at 1 % of the mean: mean 1.029 mu, sd 0.470 mu, ~2.4 % rejected
    let d = Distribution::paper(1.0, 0.5, 0.01, TruncationMethod::InverseCdf).unwrap();
    let (m, s) = d.moments();
    assert!(
        (m - 1.029).abs() < 5e-4 && (s - 0.470).abs() < 5e-4,
        "{m} {s}"
    );
    let rejected = normal_cdf(-1.98);
    assert!((rejected - 0.024).abs() < 5e-4);
    for method in [TruncationMethod::InverseCdf, TruncationMethod::Rejection] {
        let d = Distribution::paper(1.0, 0.5, 0.01, method).unwrap();
        let n = 200_000;
        let xs: Vec<f64> = (0..n)
            .map(|i| d.sample(&mut stream(3, "k1", i)).unwrap())
            .collect();
        assert!(xs.iter().all(|&x| x >= 0.01));
        let mean = xs.iter().sum::<f64>() / n as f64;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        let se = s / (n as f64).sqrt();
        assert!(
            (mean - m).abs() < 4.0 * se,
            "{method:?}: mean {mean} vs {m}"
        );
        assert!((sd - s).abs() < 4.0 * se, "{method:?}: sd {sd} vs {s}");
    }
}

#[test]
fn normal_quantile_inverts_the_cdf() {
    for i in 1..2000 {
        let p = i as f64 / 2000.0;
        let x = normal_quantile(p);
        assert!(
            (normal_cdf(x) - p).abs() <= 4e-16 * p.max(1e-300).max(1.0 - p) + 1e-17,
            "p = {p}"
        );
    }
    for p in [1e-300, 1e-100, 1e-20, 1e-10] {
        let x = normal_quantile(p);
        assert!(((normal_cdf(x) - p) / p).abs() < 1e-13, "p = {p:e}");
    }
}

#[test]
fn rejection_with_hopeless_acceptance_is_an_error() {
    let d = Distribution::TruncatedNormal {
        mean: 0.0,
        std: 1.0,
        lower: 8.0,
        upper: f64::INFINITY,
        method: TruncationMethod::Rejection,
    };
    assert!(matches!(
        d.validate(),
        Err(BlhError::AcceptanceTooLow { .. })
    ));
    let d = Distribution::TruncatedNormal {
        mean: 0.0,
        std: 1.0,
        lower: 8.0,
        upper: f64::INFINITY,
        method: TruncationMethod::InverseCdf,
    };
    let x = d.sample(&mut stream(1, "x", 0)).unwrap();
    assert!((8.0..12.0).contains(&x));
}

#[test]
fn one_bad_sample_never_aborts_the_run() {
    let mut params = vec![BlhParams::default(); 5];
    params[2].k2 = -1.0;
    params[3].yield_displacement = 1e9; // never yields but still fits
    let out = run(ParameterSource::Explicit(params), 0..5, 2);
    assert!(out[0].status.is_ok() && out[1].status.is_ok() && out[4].status.is_ok());
    assert_eq!(out[2].status.code(), 1);
    assert!(out[2].status.message().contains("k2"));
    assert!(out[3].status.is_ok(), "{}", out[3].status.message());
}

#[test]
fn panic_inside_the_parallel_run_becomes_an_error() {
    let load = SweptSine::paper(SweepPhase::Paper);
    let ens = Ensemble::new(
        case_source(1, 1),
        &load,
        TimeGrid::new(1.0, 0.01).unwrap(),
        IntegratorOptions::default(),
    )
    .unwrap()
    .with_test_panic(Some(17));
    let res = ens.run(0..40, 2, None, |s| s.index);
    assert!(
        matches!(res, Err(BlhError::Internal(ref m)) if m.contains("sample 17")),
        "{res:?}"
    );
}

#[test]
fn cancellation_stops_the_run() {
    let load = SweptSine::paper(SweepPhase::Paper);
    let ens = Ensemble::new(
        case_source(1, 1),
        &load,
        TimeGrid::new(1.0, 0.01).unwrap(),
        IntegratorOptions::default(),
    )
    .unwrap();
    let flag = std::sync::atomic::AtomicBool::new(true);
    assert!(matches!(
        ens.run(0..10, 1, Some(&flag), |s| s.index),
        Err(BlhError::Cancelled)
    ));
}
