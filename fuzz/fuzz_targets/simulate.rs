//! Arbitrary parameters (valid or not) and loads into the simulator, under the step and
//! event guards: Ok or a typed error, never a panic, never a non-finite Ok record; and the
//! same sample among three others in one group of lanes gives the same record or error.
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
    let options = IntegratorOptions { substeps: 1 + (sel as usize % 4), max_steps: Some(200_000), max_events: 20_000, ..Default::default() };
    let load: Result<Box<dyn Load>> = match sel % 3 {
        0 => Harmonic::new(take(data, 8), take(data, 9), take(data, 10)).map(|l| Box::new(l) as Box<dyn Load>),
        1 => SweptSine::new(take(data, 8), take(data, 9), take(data, 10), take(data, 11), SweepPhase::Chirp).map(|l| Box::new(l) as Box<dyn Load>),
        _ => {
            let vals: Vec<f64> = (8..40).map(|i| take(data, i)).collect();
            SampledForce::uniform(take(data, 40).abs(), vals).map(|l| Box::new(l) as Box<dyn Load>)
        }
    };
    let Ok(load) = load else { return };
    let result = simulate(&p, &*load, duration, dt, &options);
    if let Ok(rec) = &result {
        assert!(rec.x.iter().chain(&rec.v).chain(&rec.r).all(|c| c.is_finite()), "non-finite record returned as Ok");
    }
    // the sample in lane `slot` of a group, its neighbours with other yield levels
    let (Ok(()), Ok(grid)) = (p.validate(), TimeGrid::new(duration, dt)) else { return };
    let Ok(table) = TabulatedLoad::new(&*load, grid, options.substeps) else { return };
    let slot = (sel as usize / 3) % LANES;
    let params: Vec<BlhParams> = (0..LANES)
        .map(|l| if l == slot { p } else { BlhParams { yield_displacement: p.yield_displacement * (0.5 + l as f64), ..p } })
        .collect();
    let models: Vec<BilinearHysteretic> = params.iter().map(BilinearHysteretic::from_params).collect();
    let oscillators: Vec<Oscillator<'_, BilinearHysteretic>> = params.iter().zip(&models).map(|(q, model)| Oscillator { mass: q.mass, model }).collect();
    let grouped = simulate_group(&oscillators, &table, &options);
    let bits = |r: &Record| r.x.iter().chain(&r.v).chain(&r.r).map(|x| x.to_bits()).collect::<Vec<u64>>();
    match (&grouped[slot], &result) {
        (Ok(g), Ok(a)) => assert!(bits(g) == bits(a) && g.events == a.events, "lane differs from the lone simulation"),
        (Err(g), Err(a)) => assert_eq!(g, a),
        (g, a) => panic!("lane {g:?} vs lone {a:?}"),
    }
});
