//! Arbitrary parameters (valid or not) and loads into the simulator, under the step and
//! event guards: Ok or a typed error, never a panic, never a non-finite Ok record.
#![no_main]
use blh::*;
use libfuzzer_sys::fuzz_target;

fn take(data: &[u8], i: usize) -> f64 {
    let mut b = [0u8; 8];
    for (k, byte) in b.iter_mut().enumerate() {
        *byte = *data.get(i * 8 + k).unwrap_or(&0);
    }
    f64::from_le_bytes(b)
}

fuzz_target!(|data: &[u8]| {
    if data.is_empty() {
        return;
    }
    let sel = data[0];
    let data = &data[1..];
    let p = BlhParams {
        mass: take(data, 0),
        yield_displacement: take(data, 1),
        k1: take(data, 2),
        k2: take(data, 3),
        c1: take(data, 4),
        c2: take(data, 5),
    };
    let duration = take(data, 6).abs().min(20.0);
    let dt = take(data, 7);
    let options = IntegratorOptions { substeps: 1 + (sel as usize % 4), max_steps: Some(200_000), max_events: 20_000 };
    let result = match sel % 3 {
        0 => Harmonic::new(take(data, 8), take(data, 9), take(data, 10)).and_then(|l| simulate(&p, &l, duration, dt, &options)),
        1 => SweptSine::new(take(data, 8), take(data, 9), take(data, 10), take(data, 11), SweepPhase::Chirp)
            .and_then(|l| simulate(&p, &l, duration, dt, &options)),
        _ => {
            let vals: Vec<f64> = (8..40).map(|i| take(data, i)).collect();
            SampledForce::uniform(take(data, 40).abs(), vals).and_then(|l| simulate(&p, &l, duration, dt, &options))
        }
    };
    if let Ok(rec) = result {
        assert!(rec.x.iter().chain(&rec.v).chain(&rec.r).all(|c| c.is_finite()), "non-finite record returned as Ok");
    }
});
