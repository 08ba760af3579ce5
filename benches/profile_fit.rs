//! Profiling driver for callgrind: one thread, 400 samples (env BLH_SAMPLES) of case 4 through the
//! ensemble path (`BLH_PROFILE=sim` skips the fits; `BLH_CONDITION=exact` computes the
//! exact condition numbers instead of the ensembles' estimate; `BLH_PROFILE=accumulate` and
//! `accumulate_no_bands` fold the samples into an accumulator, with and without the x(t)
//! sketches, as `blh_rs.accumulate_ensemble` does, on BLH_THREADS threads;
//! `BLH_PROFILE=records` prints every sample's summary, fit, event times and x(t), r(t) in
//! full, to compare builds whose results are not bit-identical with
//! `benches/compare_records.py`).
use blh::ensemble::{Ensemble, ParameterSource, paper_case, summarize_sample};
use blh::*;
fn main() {
    let profile = std::env::var("BLH_PROFILE").unwrap_or_default();
    let fit = (profile != "sim").then(|| FitOptions {
        covariance: false,
        condition_number: if std::env::var("BLH_CONDITION").as_deref() == Ok("exact") {
            ConditionNumber::Exact
        } else {
            ConditionNumber::Estimate
        },
        ..Default::default()
    });
    let load = SweptSine::paper(SweepPhase::Paper);
    let base = BlhParams::default();
    let source = ParameterSource::Random {
        base,
        random: paper_case(4, &base, TruncationMethod::InverseCdf).unwrap(),
        seed: 0,
    };
    let ens = Ensemble::new(
        source,
        &load,
        TimeGrid::new(5.0, 0.01).unwrap(),
        IntegratorOptions {
            arrays: RecordArrays::FitInputs,
            substeps: std::env::var("BLH_SUBSTEPS").map_or(2, |s| s.parse().unwrap()),
            ..Default::default()
        },
    )
    .unwrap();
    let n: usize = std::env::var("BLH_SAMPLES").map_or(400, |s| s.parse().unwrap());
    if profile.starts_with("accumulate") {
        let options = blh::accumulate::AccumulatorOptions {
            history_bands: profile == "accumulate",
            ..Default::default()
        };
        let threads = std::env::var("BLH_THREADS").map_or(1, |s| s.parse().unwrap());
        let (acc, _) = blh::accumulate::accumulate_block(
            &ens,
            0..n,
            fit.as_ref(),
            &options,
            threads,
            None,
            false,
        )
        .unwrap();
        // a digest of the accumulator's bytes, to compare builds bit for bit
        use std::hash::{DefaultHasher, Hasher};
        let mut digest = DefaultHasher::new();
        digest.write(&acc.to_bytes());
        println!("{:016x}", digest.finish());
        return;
    }
    if profile == "records" {
        // every sample's numbers in full, a line each, to compare builds that are not
        // bit-identical: summary, fit (coefficients, condition), event times, x(t), r(t)
        let out = ens
            .run(0..n, 1, None, |s| summarize_sample(s, fit.as_ref(), true))
            .unwrap();
        for s in &out {
            let mut line: Vec<f64> = Vec::new();
            if let Some(m) = &s.summary {
                line.extend([m.x_rms, m.v_rms, m.r_rms, m.peak_x, m.input_work]);
                line.extend([m.viscous_energy, m.hysteretic_energy, m.n_events as f64]);
            }
            if let Some(f) = &s.fit {
                line.extend(&f.surface.coefficients);
                line.extend([f.condition, f.nmse]);
            }
            if let Some(rec) = &s.record {
                line.extend(rec.events.iter().map(|e| e.t));
                line.extend(&rec.x);
                line.extend(&rec.r);
            }
            let text: Vec<String> = line.iter().map(f64::to_string).collect();
            println!("{}", text.join(" "));
        }
        return;
    }
    let out = ens
        .run(0..n, 1, None, |s| summarize_sample(s, fit.as_ref(), false))
        .unwrap();
    println!(
        "{}",
        out.iter()
            .filter_map(|s| s.summary.map(|m| m.x_rms))
            .sum::<f64>()
    );
}
