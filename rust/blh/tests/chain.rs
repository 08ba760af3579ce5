#![allow(
    clippy::needless_range_loop,
    reason = "floor and story indices read clearer"
)]
//! Chains: one story is the single oscillator; a linear chain follows its modal closed
//! form; the energy balance closes; events of every story are located.

mod common;

use blh::chain::{Chain, ChainLoad, ChainOptions};
use blh::*;
use common::WithheldBlh;

fn blh(p: &BlhParams) -> BilinearHysteretic {
    BilinearHysteretic::from_params(p)
}

/// The BLH law without its linear regimes (and the guard's rate): the oscillator then
/// takes its general RK4 path in every regime, the chain's own path.
fn general(p: &BlhParams) -> WithheldBlh {
    WithheldBlh {
        law: blh(p),
        linear_regimes: false,
        guard_rate: false,
        linear_guards: false,
    }
}

fn one_story<M: RestoringForce>(law: &M, mass: f64, load: &dyn Load) -> blh::chain::ChainRecord {
    let chain = Chain {
        masses: vec![mass],
        stories: vec![law],
    };
    let forces: [Option<&dyn Load>; 1] = [Some(load)];
    chain
        .simulate(
            ChainLoad {
                base_acceleration: None,
                floor_forces: &forces,
            },
            TimeGrid::new(5.0, 0.01).unwrap(),
            &ChainOptions::default(),
        )
        .unwrap()
}

/// One story under a floor force is the oscillator's record bit for bit: the chain takes
/// the oscillator's steps, loads, stops and event location, in its order.
#[test]
fn one_story_is_the_single_oscillator_bit_for_bit() {
    let p = BlhParams::default();
    let load = SweptSine::paper(SweepPhase::Paper);
    let law = general(&p);
    let grid = TimeGrid::new(5.0, 0.01).unwrap();
    let table = TabulatedLoad::new(&load, grid, 2).unwrap();
    let sdof = Oscillator {
        mass: p.mass,
        model: &law,
    }
    .simulate(&table, &IntegratorOptions::default())
    .unwrap();
    let rec = one_story(&law, p.mass, &load);
    assert_eq!(rec.substeps, 2);
    let bits = |a: &[f64]| a.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&rec.x[0]), bits(&sdof.x));
    assert_eq!(bits(&rec.v[0]), bits(&sdof.v));
    assert_eq!(bits(&rec.story_force[0]), bits(&sdof.r));
    assert_eq!(bits(&rec.a_abs[0]), bits(&sdof.a));
    assert_eq!(
        bits(&rec.hysteretic_energy[0]),
        bits(&sdof.hysteretic_energy)
    );
    assert_eq!(bits(&rec.input_work), bits(&sdof.input_work));
    let times = |t: Vec<f64>| bits(&t);
    assert_eq!(
        times(rec.events.iter().map(|e| e.t).collect()),
        times(sdof.events.iter().map(|e| e.t).collect())
    );
}

/// Against the oscillator's default path (cached linear maps of the linear regimes,
/// which round differently) the records agree to rounding: measured 4.4e-15 of the peak.
#[test]
fn one_story_matches_the_oscillator_default_path_to_rounding() {
    let p = BlhParams::default();
    let load = SweptSine::paper(SweepPhase::Paper);
    let sdof = simulate(&p, &load, 5.0, 0.01, &IntegratorOptions::default()).unwrap();
    let story = blh(&p);
    let rec = one_story(&story, p.mass, &load);
    let peak = sdof.x.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let err = sdof
        .x
        .iter()
        .zip(&rec.x[0])
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    eprintln!(
        "one story vs SDOF default path: max |dx| = {:e} of the peak",
        err / peak
    );
    assert!(
        err <= 1e-13 * peak,
        "max |x_chain - x_sdof| = {err:e} of peak {peak:e}"
    );
    assert_eq!(rec.events.len(), sdof.events.len());
}

#[test]
fn a_base_excited_story_is_the_oscillator_under_minus_m_a_g() {
    let p = BlhParams {
        mass: 3.0,
        k1: 3.0 * K0,
        k2: 0.3 * K0,
        ..Default::default()
    };
    let ag = Harmonic::new(2.0, 5.0, 0.0).unwrap();
    let f = BaseExcitation::new(p.mass, std::sync::Arc::new(ag)).unwrap();
    let sdof = simulate(&p, &f, 4.0, 0.01, &IntegratorOptions::default()).unwrap();
    let story = blh(&p);
    let chain = Chain {
        masses: vec![p.mass],
        stories: vec![&story],
    };
    let rec = chain
        .simulate(
            ChainLoad {
                base_acceleration: Some(&ag),
                floor_forces: &[],
            },
            TimeGrid::new(4.0, 0.01).unwrap(),
            &ChainOptions::default(),
        )
        .unwrap();
    let peak = sdof.x.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let err = sdof
        .x
        .iter()
        .zip(&rec.x[0])
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(err <= 1e-9 * peak, "{err:e}");
    // the absolute acceleration is -r / m
    for (a, r) in rec.a_abs[0].iter().zip(&rec.story_force[0]).skip(1) {
        assert!((a + r / p.mass).abs() <= 1e-9 * r.abs().max(1.0));
    }
}

/// Undamped linear chain (x_y never reached) under a harmonic force on the top floor,
/// from rest: q_j = G_j F (sin W t - (W / w_j) sin w_j t) / (w_j^2 - W^2) per mode.
#[test]
fn a_linear_chain_follows_its_modal_closed_form() {
    let masses = vec![2.0, 1.5, 1.0];
    let ks = [3.0e3, 2.0e3, 1.0e3];
    let params: Vec<BlhParams> = ks
        .iter()
        .map(|&k| BlhParams {
            k1: k,
            k2: k,
            yield_displacement: 1e3,
            c1: 0.0,
            c2: 0.0,
            mass: 1.0,
        })
        .collect();
    let laws: Vec<BilinearHysteretic> = params.iter().map(blh).collect();
    let chain = Chain {
        masses: masses.clone(),
        stories: laws.iter().collect(),
    };
    let (amp, w_load) = (10.0, 7.0);
    let top = Harmonic::new(amp, w_load, 0.0).unwrap();
    let forces: [Option<&dyn Load>; 3] = [None, None, Some(&top)];
    let rec = chain
        .simulate(
            ChainLoad {
                base_acceleration: None,
                floor_forces: &forces,
            },
            TimeGrid::new(3.0, 0.005).unwrap(),
            &ChainOptions::default(),
        )
        .unwrap();
    // modes of M^-1/2 K M^-1/2
    let n = 3;
    let mut k = nalgebra::DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        k[(i, i)] += ks[i];
        if i + 1 < n {
            k[(i, i)] += ks[i + 1];
            k[(i, i + 1)] -= ks[i + 1];
            k[(i + 1, i)] -= ks[i + 1];
        }
    }
    let s: Vec<f64> = masses.iter().map(|m| 1.0 / m.sqrt()).collect();
    let a = nalgebra::DMatrix::from_fn(n, n, |i, j| s[i] * k[(i, j)] * s[j]);
    let eig = nalgebra::SymmetricEigen::new(a);
    let peak = rec.x[2].iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let mut err = 0.0f64;
    for (idx, &t) in rec.t.iter().enumerate() {
        let mut x = [0.0; 3];
        for j in 0..n {
            let w = eig.eigenvalues[j].sqrt();
            let phi: Vec<f64> = (0..n).map(|i| eig.eigenvectors[(i, j)] * s[i]).collect();
            let gamma = phi[2] * amp; // phi^T F with F on the top floor
            let q = gamma * ((w_load * t).sin() - (w_load / w) * (w * t).sin())
                / (w * w - w_load * w_load);
            for i in 0..n {
                x[i] += phi[i] * q;
            }
        }
        for i in 0..n {
            err = err.max((x[i] - rec.x[i][idx]).abs());
        }
    }
    // RK4 at w_max h <= 0.05: a global error of order (w h)^4, 1e-6 of the response
    eprintln!(
        "linear chain vs modal closed form: max error {:e} of the peak",
        err / peak
    );
    assert!(err <= 1e-6 * peak, "max error {err:e} of peak {peak:e}");
    assert!(
        rec.energy_residual.abs()
            <= 1e-6 * rec.input_work.iter().fold(0.0f64, |m, e| m.max(e.abs()))
    );
}

#[test]
fn a_yielding_building_closes_its_energy_balance_and_locates_every_storys_events() {
    let masses = vec![1.0e5, 1.0e5, 0.8e5];
    let params = [
        BlhParams {
            mass: 1.0,
            k1: 2.0e8,
            k2: 2.0e7,
            yield_displacement: 0.01,
            c1: 2e5,
            c2: 2e5,
        },
        BlhParams {
            mass: 1.0,
            k1: 1.6e8,
            k2: 1.6e7,
            yield_displacement: 0.01,
            c1: 1.6e5,
            c2: 1.6e5,
        },
        BlhParams {
            mass: 1.0,
            k1: 1.0e8,
            k2: 1.0e7,
            yield_displacement: 0.01,
            c1: 1e5,
            c2: 1e5,
        },
    ];
    let laws: Vec<BilinearHysteretic> = params.iter().map(blh).collect();
    let chain = Chain {
        masses,
        stories: laws.iter().collect(),
    };
    let ag = Harmonic::new(12.0, 2.0 * std::f64::consts::PI * 1.5, 0.0).unwrap();
    let rec = chain
        .simulate(
            ChainLoad {
                base_acceleration: Some(&ag),
                floor_forces: &[],
            },
            TimeGrid::new(6.0, 0.01).unwrap(),
            &ChainOptions::default(),
        )
        .unwrap();
    // the highest mode sets the step: w_max h <= MAX_MODE_STEP, with no step to spare
    let w = chain.highest_frequency();
    let mode_step = |s: usize| w * 0.01 / s as f64;
    assert!(mode_step(rec.substeps) <= blh::chain::MAX_MODE_STEP + 1e-12);
    assert!(mode_step(rec.substeps - 1) > blh::chain::MAX_MODE_STEP);
    assert!(rec.substeps > 2);
    let flow = rec.input_work.iter().fold(0.0f64, |m, e| m.max(e.abs()))
        + rec
            .hysteretic_energy
            .iter()
            .map(|h| h.last().unwrap())
            .sum::<f64>();
    assert!(
        rec.energy_residual.abs() <= 1e-6 * flow,
        "{} of {flow}",
        rec.energy_residual
    );
    for i in 0..3 {
        assert!(
            rec.events.iter().any(|e| e.story == i),
            "story {i} never yielded"
        );
        // the story force stays within the bilinear envelope |r - k2 d - c dv| <= (k1 - k2) x_y
        let p = &params[i];
        for k in 0..rec.t.len() {
            let dv = rec.v[i][k] - if i == 0 { 0.0 } else { rec.v[i - 1][k] };
            let elastic_part = rec.story_force[i][k] - p.k2 * rec.drift[i][k];
            let bound = (p.k1 - p.k2) * p.yield_displacement;
            let viscous = p.c1.max(p.c2) * dv.abs();
            assert!(
                elastic_part.abs() <= bound * (1.0 + 1e-9) + viscous,
                "story {i} at t = {}",
                rec.t[k]
            );
        }
        assert!(
            rec.hysteretic_energy[i]
                .windows(2)
                .all(|w| w[1] >= w[0] - 1e-9 * w[0].abs())
        );
    }
}

/// The parallel ensemble: the same bits for any thread count, a part run at the whole's
/// substeps gives the whole's samples, and each story's fit is `fit_surface` on the
/// story's drift, drift velocity and the story force from the floor accelerations.
#[test]
fn chain_ensembles_are_reproducible_and_identify_each_story() {
    use blh::chain::{ChainEnsembleOptions, ensemble_substeps, run_chain_ensemble, story_forces};
    let masses = [1.0e5, 1.0e5, 0.8e5];
    let stories: Vec<Vec<BilinearHysteretic>> = (0..12)
        .map(|s| {
            [2.0e8, 1.6e8, 1.0e8]
                .iter()
                .map(|&k| {
                    let f = 1.0 + 0.2 * ((s as f64) * 0.7).sin();
                    blh(&BlhParams {
                        mass: 1.0,
                        k1: k * f,
                        k2: 0.1 * k * f,
                        yield_displacement: 0.01,
                        c1: 1e-3 * k,
                        c2: 1e-3 * k,
                    })
                })
                .collect()
        })
        .collect();
    let ag = Harmonic::new(12.0, 2.0 * std::f64::consts::PI * 1.5, 0.0).unwrap();
    let load = ChainLoad {
        base_acceleration: Some(&ag),
        floor_forces: &[],
    };
    let grid = TimeGrid::new(3.0, 0.01).unwrap();
    let options = ChainEnsembleOptions {
        fit: Some(FitOptions::default()),
        keep_records: true,
        ..Default::default()
    };
    let run = |part: &[Vec<BilinearHysteretic>], options: &ChainEnsembleOptions, threads| {
        run_chain_ensemble(&masses, part, load, grid, options, threads, None).unwrap()
    };
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let (s1, one) = run(&stories, &options, 1);
    let (s2, two) = run(&stories, &options, 2);
    assert_eq!(s1, s2);
    assert_eq!(
        s1,
        ensemble_substeps(&masses, &stories, 0.01, &options.chain).unwrap()
    );
    for (a, b) in one.iter().zip(&two) {
        let (ra, rb) = (a.record.as_ref().unwrap(), b.record.as_ref().unwrap());
        for i in 0..3 {
            assert_eq!(bits(&ra.drift[i]), bits(&rb.drift[i]));
        }
    }
    // a part at the whole's substeps is the whole's samples
    let at_whole = ChainEnsembleOptions {
        chain: ChainOptions {
            min_substeps: s1,
            ..Default::default()
        },
        ..options.clone()
    };
    let (_, part) = run(&stories[5..8], &at_whole, 2);
    for (a, b) in part.iter().zip(&one[5..8]) {
        let (ra, rb) = (a.record.as_ref().unwrap(), b.record.as_ref().unwrap());
        assert_eq!(bits(&ra.a_abs[2]), bits(&rb.a_abs[2]));
    }
    for sample in &one {
        let rec = sample.record.as_ref().unwrap();
        let r = story_forces(&masses, &rec.a_abs, &[]);
        for i in 0..3 {
            // the measured story force is the law's, to rounding
            let peak = rec.story_force[i]
                .iter()
                .fold(0.0f64, |m, f| m.max(f.abs()));
            for (a, b) in r[i].iter().zip(&rec.story_force[i]) {
                assert!((a - b).abs() <= 1e-9 * peak);
            }
            let dv = rec.drift_velocity(i);
            let direct = fit_surface(&rec.drift[i], &dv, &r[i], &FitOptions::default()).unwrap();
            let fit = sample.fits[i].as_ref().unwrap();
            assert_eq!(
                bits(&fit.surface.chebyshev()),
                bits(&direct.surface.chebyshev())
            );
            assert!(sample.stories[i].peak_drift > 0.01, "every story yields");
        }
    }
}
