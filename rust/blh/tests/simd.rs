//! The AVX2 kernels (the integrator's lanes, the fit's normal equations, the accumulator's
//! moments) against the baseline build of the same code: the same bits, on a machine that
//! has both.

use blh::ensemble::{Ensemble, ParameterSource, paper_case};
use blh::*;

fn run(baseline: bool) -> Vec<(Vec<u64>, Vec<u64>)> {
    blh::simd::force_baseline(baseline);
    let base = BlhParams::default();
    let source = ParameterSource::Random {
        base,
        random: paper_case(4, &base, TruncationMethod::InverseCdf).unwrap(),
        seed: 7,
    };
    let load = SweptSine::paper(SweepPhase::Paper);
    let ens = Ensemble::new(
        source,
        &load,
        TimeGrid::new(5.0, 0.01).unwrap(),
        IntegratorOptions::default(),
    )
    .unwrap();
    let fit = FitOptions::default();
    let out = ens
        .run(0..37, 1, None, |s| {
            let rec = s.record.unwrap();
            let f = fit_surface(&rec.x, &rec.v, &rec.r, &fit).unwrap();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
            let mut fit_bits = bits(&f.surface.coefficients);
            fit_bits.extend(bits(&f.covariance));
            fit_bits.extend(bits(&f.singular_values));
            fit_bits.push(f.nmse.to_bits());
            let mut rec_bits = bits(&rec.x);
            rec_bits.extend(bits(&rec.r));
            rec_bits.extend(bits(&rec.hysteretic_energy));
            (rec_bits, fit_bits)
        })
        .unwrap();
    // the histories' moments, folded as the accumulator does
    let n = ens.grid().n_times();
    let acc_options = accumulate::AccumulatorOptions {
        history_bands: false,
        ..Default::default()
    };
    let mut acc = accumulate::EnsembleAccumulator::new(n, None, &acc_options).unwrap();
    let values = |bits: &[u64]| {
        bits.iter()
            .map(|b| f64::from_bits(*b))
            .collect::<Vec<f64>>()
    };
    let histories: Vec<(Vec<f64>, Vec<f64>)> = out
        .iter()
        .map(|(rec, _)| (values(&rec[..n]), values(&rec[n..2 * n])))
        .collect();
    let summary = blh::ensemble::SampleSummary {
        index: 0,
        params: base,
        summary: Some(Summary::default()),
        fit: None,
        status: blh::ensemble::SampleStatus::Ok,
        record: None,
    };
    let batch: Vec<_> = histories
        .iter()
        .map(|(x, r)| (&summary, Some((&x[..], &r[..]))))
        .collect();
    acc.add_batch(&batch);
    let bytes = acc.to_bytes().iter().map(|b| u64::from(*b)).collect();
    blh::simd::force_baseline(false);
    let mut out = out;
    out.push((bytes, Vec::new()));
    out
}

#[test]
fn avx2_kernels_give_the_baseline_bits() {
    if !blh::simd::has_avx2() {
        eprintln!("no AVX2 on this processor: both runs take the baseline kernels");
    }
    let (fast, baseline) = (run(false), run(true));
    assert_eq!(fast.len(), 38);
    assert!(fast == baseline, "the AVX2 and baseline kernels differ");
}
