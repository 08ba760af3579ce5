//! Mergeable statistics: Welford/Chan against two-pass formulas, the sketch's documented
//! accuracy, exact merging, and bit-identical results for any threads and block order.
use blh::accumulate::*;
use blh::ensemble::{Ensemble, ParameterSource, paper_case, summarize_sample};
use blh::*;

fn lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
}

#[test]
fn moments_match_two_pass_and_merge_like_one_pass() {
    let mut u = lcg(1);
    let xs: Vec<f64> = (0..10_000).map(|_| 1e3 + u()).collect();
    let (mut all, mut a, mut b) = (Moments::default(), Moments::default(), Moments::default());
    for (i, &x) in xs.iter().enumerate() {
        all.add(x);
        if i < 3_700 { a.add(x) } else { b.add(x) }
    }
    a.merge(&b);
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (xs.len() - 1) as f64;
    for m in [all, a] {
        assert_eq!(m.count, 10_000);
        assert!((m.mean - mean).abs() < 1e-12 * mean);
        assert!(
            (m.variance() - var).abs() < 1e-9 * var,
            "{} vs {var}",
            m.variance()
        );
        assert_eq!(m.min, xs.iter().cloned().fold(f64::INFINITY, f64::min));
        assert_eq!(m.max, xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
    }
}

/// Normal values (Box-Muller, mean 1, sd 2: both signs, and values near zero) and the
/// exact order statistics: every quantile within alpha |x_q| (or min_value).
#[test]
fn sketch_quantiles_are_within_their_relative_accuracy() {
    let mut u = lcg(7);
    let xs: Vec<f64> = (0..100_000)
        .map(|_| 1.0 + 2.0 * (-2.0 * u().ln()).sqrt() * (2.0 * std::f64::consts::PI * u()).cos())
        .collect();
    for alpha in [0.01, 0.005, 0.001] {
        let mut sk = QuantileSketch::new(alpha, 1e-9).unwrap();
        xs.iter().for_each(|&x| sk.add(x));
        let mut sorted = xs.clone();
        sorted.sort_by(f64::total_cmp);
        for q in [0.0, 0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99, 1.0] {
            let exact = sorted[(q * (xs.len() - 1) as f64).floor() as usize];
            let got = sk.quantile(q).unwrap();
            assert!(
                (got - exact).abs() <= alpha * exact.abs() * (1.0 + 1e-12) + 1e-9,
                "alpha {alpha} q {q}: {got} vs {exact}"
            );
        }
    }
    assert!(QuantileSketch::new(0.0, 1e-9).is_err() && QuantileSketch::new(0.01, 0.0).is_err());
}

#[test]
fn sketch_merge_is_exact_and_order_free() {
    let mut u = lcg(3);
    let xs: Vec<f64> = (0..5000).map(|_| (u() - 0.3) * 10.0).collect();
    let mut whole = QuantileSketch::new(0.01, 1e-12).unwrap();
    xs.iter().for_each(|&x| whole.add(x));
    let parts: Vec<QuantileSketch> = xs
        .chunks(777)
        .map(|c| {
            let mut s = QuantileSketch::new(0.01, 1e-12).unwrap();
            c.iter().for_each(|&x| s.add(x));
            s
        })
        .collect();
    let mut forward = QuantileSketch::new(0.01, 1e-12).unwrap();
    parts.iter().for_each(|p| forward.merge(p).unwrap());
    let mut backward = QuantileSketch::new(0.01, 1e-12).unwrap();
    parts.iter().rev().for_each(|p| backward.merge(p).unwrap());
    for q in [0.0, 0.1, 0.5, 0.9, 1.0] {
        let w = whole.quantile(q).unwrap();
        assert_eq!(w, forward.quantile(q).unwrap());
        assert_eq!(w, backward.quantile(q).unwrap());
    }
    assert!(
        forward
            .merge(&QuantileSketch::new(0.02, 1e-12).unwrap())
            .is_err()
    );
}

/// The batch insertion builds the very sketch (stores, offsets, counts) that one value
/// at a time builds, across chunk boundaries and with every kind of value.
#[test]
fn sketch_batch_insertion_equals_one_at_a_time() {
    let mut u = lcg(11);
    let mut xs: Vec<f64> = (0..1000)
        .map(|_| (u() - 0.4) * 10f64.powf(8.0 * u() - 6.0))
        .collect();
    xs.extend([
        f64::NAN,
        f64::INFINITY,
        -f64::INFINITY,
        0.0,
        -0.0,
        1e-13,
        -1e-13,
        1.0,
    ]);
    for len in [0, 1, 63, 64, 65, 200, xs.len()] {
        let mut one = QuantileSketch::new(0.01, 1e-12).unwrap();
        xs[..len].iter().for_each(|&x| one.add(x));
        let mut batch = QuantileSketch::new(0.01, 1e-12).unwrap();
        batch.add_all(xs[..len].iter().copied());
        assert_eq!(one, batch, "{len} values");
        assert_eq!(one.count() + one.non_finite, len as u64);
        let mut slice = QuantileSketch::new(0.01, 1e-12).unwrap();
        slice.add_slice(&xs[..len]);
        assert_eq!(one, slice, "{len} values as a slice");
        // into stores that exist already: they grow down and up from their bounds
        for sketch in [&mut one, &mut slice] {
            sketch.add(0.5);
            sketch.add(-0.5);
        }
        xs[..len].iter().for_each(|&x| one.add(x));
        slice.add_slice(&xs[..len]);
        assert_eq!(one, slice, "{len} values into filled stores");
    }
}

/// The histories' moments, folded a batch at a time in vector arithmetic, are Welford's
/// update of every (time, value) pair in sample order, bit for bit: an odd number of
/// times, non-finite values and signed zeros, and times that have seen different counts.
#[test]
fn history_moments_fold_as_one_value_at_a_time() {
    use blh::ensemble::{SampleStatus, SampleSummary};
    let mut u = lcg(5);
    let n_times = 37;
    let histories: Vec<(Vec<f64>, Vec<f64>)> = (0..70)
        .map(|k| {
            let mut x: Vec<f64> = (0..n_times)
                .map(|_| (u() - 0.5) * 10f64.powf(6.0 * u() - 4.0))
                .collect();
            let r: Vec<f64> = (0..n_times).map(|_| 1e3 + u()).collect();
            if k == 9 {
                (x[3], x[4], x[5], x[6]) = (f64::NAN, f64::INFINITY, -0.0, 0.0);
            }
            (x, r)
        })
        .collect();
    let summary = SampleSummary {
        index: 0,
        params: BlhParams::default(),
        summary: Some(Summary::default()),
        fit: None,
        status: SampleStatus::Ok,
        record: None,
    };
    let options = AccumulatorOptions {
        history_bands: false,
        ..Default::default()
    };
    for uneven in [false, true] {
        let mut acc = EnsembleAccumulator::new(n_times, None, &options).unwrap();
        if uneven {
            acc.x[2].add(0.25);
            acc.r[30].add(-1.0);
        }
        let (mut x, mut r) = (acc.x.clone(), acc.r.clone());
        for (xs, rs) in &histories {
            for i in 0..n_times {
                x[i].add(xs[i]);
                r[i].add(rs[i]);
            }
        }
        let batch: Vec<_> = histories
            .iter()
            .map(|(x, r)| (&summary, Some((&x[..], &r[..]))))
            .collect();
        acc.add_batch(&batch[..41]);
        acc.add_batch(&batch[41..]);
        // Debug prints the shortest round-trip form: the same text means the same bits,
        // and NaN is equal to itself
        assert_eq!(format!("{:?}", acc.x), format!("{x:?}"), "uneven: {uneven}");
        assert_eq!(format!("{:?}", acc.r), format!("{r:?}"), "uneven: {uneven}");
        assert_eq!(acc.n_samples, 70);
    }
}

/// The key is ceil(ln|x| / ln gamma): a lone value's quantile is its key's representative,
/// at exact powers of gamma (where the ceiling is an integer already) and beside them.
#[test]
fn sketch_keys_are_the_ceiling_of_log_gamma() {
    for alpha in [0.005f64, 0.01, 0.2] {
        let ln_gamma = ((1.0 + alpha) / (1.0 - alpha)).ln();
        let gamma = ln_gamma.exp();
        for k in [-2000i32, -300, -1, 0, 1, 2, 7, 400] {
            let center = (k as f64 * ln_gamma).exp();
            for x in [
                center,
                center * (1.0 + 1e-15),
                center * (1.0 - 1e-15),
                center * 1.001,
            ] {
                let key = (x.ln() / ln_gamma).ceil();
                let expected = 2.0 * (key * ln_gamma).exp() / (1.0 + gamma);
                for sign in [1.0, -1.0] {
                    let mut sk = QuantileSketch::new(alpha, 1e-300).unwrap();
                    sk.add(sign * x);
                    assert_eq!(
                        sk.quantile(0.5).unwrap(),
                        sign * expected,
                        "alpha {alpha}, x {x}"
                    );
                }
            }
        }
    }
}

fn ensemble(load: &SweptSine) -> Ensemble<'_> {
    let base = BlhParams::default();
    let source = ParameterSource::Random {
        base,
        random: paper_case(4, &base, TruncationMethod::InverseCdf).unwrap(),
        seed: 5,
    };
    Ensemble::new(
        source,
        load,
        TimeGrid::new(5.0, 0.01).unwrap(),
        IntegratorOptions::default(),
    )
    .unwrap()
}

/// Any thread count and any order of offering the blocks give the same bits; the
/// statistics agree with the plain per-sample arrays.
#[test]
fn accumulation_is_bit_identical_for_threads_and_block_order() {
    let load = SweptSine::paper(SweepPhase::Paper);
    let ens = ensemble(&load);
    let fit = FitOptions::default();
    let opts = AccumulatorOptions::default();
    let n = 230;
    let reference = accumulate(&ens, 0..n, 40, Some(&fit), &opts, 1, None).unwrap();
    assert_eq!(
        reference,
        accumulate(&ens, 0..n, 40, Some(&fit), &opts, 2, None).unwrap()
    );
    // blocks offered out of order (as workers finish) reduce through the same tree
    let blocks: Vec<EnsembleAccumulator> = (0..n)
        .step_by(40)
        .map(|a| {
            accumulate_block(&ens, a..(a + 40).min(n), Some(&fit), &opts, 2, None, false)
                .unwrap()
                .0
        })
        .collect();
    let mut reducer = TreeReducer::new();
    for k in [3, 0, 5, 1, 4, 2] {
        reducer.push(k, blocks[k].clone()).unwrap();
    }
    let shuffled = reducer.finish().unwrap().unwrap();
    assert_eq!(reference, shuffled);
    // the reducer merges the sketches as blocks arrive, the moments in the tree: the same
    // bits as merging whole accumulators in the tree ((0 1) (2 3)) (4 5)
    let merged = |mut a: EnsembleAccumulator, b: &EnsembleAccumulator| {
        a.merge(b).unwrap();
        a
    };
    let tree = merged(
        merged(
            merged(blocks[0].clone(), &blocks[1]),
            &merged(blocks[2].clone(), &blocks[3]),
        ),
        &merged(blocks[4].clone(), &blocks[5]),
    );
    assert_eq!(tree, shuffled);
    let round_trip = EnsembleAccumulator::from_bytes(&reference.to_bytes()).unwrap();
    assert_eq!(reference, round_trip);
    assert!(EnsembleAccumulator::from_bytes(&reference.to_bytes()[..100]).is_err());

    // against the per-sample values
    let samples = ens
        .run(0..n, 0, None, |s| summarize_sample(s, Some(&fit), true))
        .unwrap();
    let x_rms: Vec<f64> = samples.iter().map(|s| s.summary.unwrap().x_rms).collect();
    let mean = x_rms.iter().sum::<f64>() / n as f64;
    assert_eq!(reference.n_samples, n as u64);
    assert_eq!(reference.status_counts[0], n as u64);
    assert!((reference.scalars[0].mean - mean).abs() < 1e-14 * mean);
    let t = 300;
    let xt: Vec<f64> = samples
        .iter()
        .map(|s| s.record.as_ref().unwrap().x[t])
        .collect();
    let m = xt.iter().sum::<f64>() / n as f64;
    let var = xt.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1) as f64;
    assert!((reference.x[t].mean - m).abs() < 1e-13 * var.sqrt());
    assert!((reference.x[t].variance() - var).abs() < 1e-10 * var);
    let a10: Vec<f64> = samples
        .iter()
        .map(|s| s.fit.as_ref().unwrap().surface.power_series().unwrap()[4])
        .collect();
    let k = reference
        .scalar_names
        .iter()
        .position(|s| s == "a10")
        .unwrap();
    assert!(
        (reference.scalars[k].mean - a10.iter().sum::<f64>() / n as f64).abs()
            < 1e-12 * a10[0].abs()
    );
}

/// Blocks larger than a sub-block: the sub-blocks run in parallel and merge in their
/// fixed tree, so 1 and 2 threads still give the same bits.
#[test]
fn sub_blocks_merge_the_same_for_any_thread_count() {
    let load = SweptSine::paper(SweepPhase::Paper);
    let ens = ensemble(&load);
    let opts = AccumulatorOptions::default();
    let n = 2 * SUB_BLOCK + 77;
    let one = accumulate(&ens, 0..n, n, None, &opts, 1, None).unwrap();
    let two = accumulate(&ens, 0..n, n, None, &opts, 2, None).unwrap();
    assert_eq!(one, two);
    assert_eq!(one.n_samples, n as u64);
    let samples = ens
        .run(0..n, 0, None, |s| summarize_sample(s, None, false))
        .unwrap();
    let mean = samples
        .iter()
        .map(|s| s.summary.unwrap().x_rms)
        .sum::<f64>()
        / n as f64;
    assert!((one.scalars[0].mean - mean).abs() < 1e-14 * mean);
}
