//! Accuracy of the event-locating integrator: closed forms, convergence order, an
//! independent hysteresis replay, and the energy balance.

mod common;

use blh::*;
use common::WithheldBlh;

fn reference_load() -> SweptSine {
    SweptSine::paper(SweepPhase::Paper)
}

fn opts(substeps: usize) -> IntegratorOptions {
    IntegratorOptions {
        substeps,
        ..Default::default()
    }
}

/// Linear damped oscillator under f0 sin(w t) from rest, closed form.
fn linear_exact(m: f64, c: f64, k: f64, f0: f64, w: f64, t: f64) -> f64 {
    let d = (k - m * w * w).powi(2) + (c * w).powi(2);
    let a = f0 * (k - m * w * w) / d;
    let b = -f0 * c * w / d;
    let wn = (k / m).sqrt();
    let zeta = c / (2.0 * (k * m).sqrt());
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let c1 = -b;
    let c2 = (zeta * wn * c1 - a * w) / wd;
    a * (w * t).sin()
        + b * (w * t).cos()
        + (-zeta * wn * t).exp() * (c1 * (wd * t).cos() + c2 * (wd * t).sin())
}

fn linear_error(substeps: usize) -> f64 {
    let p = BlhParams {
        yield_displacement: 1e6,
        c1: 0.3,
        c2: 0.3,
        ..Default::default()
    };
    let load = Harmonic::new(0.7, 1.3 * std::f64::consts::TAU, 0.0).unwrap();
    let rec = simulate(&p, &load, 5.0, 0.01, &opts(substeps)).unwrap();
    assert_eq!(rec.summary.n_events, 0, "never yields");
    let peak = rec.x.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    rec.t
        .iter()
        .zip(&rec.x)
        .map(|(&t, &x)| {
            (x - linear_exact(p.mass, p.c1, p.k1, 0.7, 1.3 * std::f64::consts::TAU, t)).abs()
        })
        .fold(0.0f64, f64::max)
        / peak
}

#[test]
fn linear_limit_matches_closed_form_at_fourth_order() {
    let e4 = linear_error(4); // internal step dt / 4
    assert!(e4 <= 1e-8, "max error / max|x| = {e4:e}");
    let e8 = linear_error(8);
    let order = (e4 / e8).log2();
    assert!((3.7..4.3).contains(&order), "measured order {order}");
}

fn reference_x(substeps: usize) -> Vec<f64> {
    simulate(
        &BlhParams::default(),
        &reference_load(),
        5.0,
        0.01,
        &opts(substeps),
    )
    .unwrap()
    .x
}

fn max_rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let peak = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / peak
}

#[test]
fn reference_case_converges_at_fourth_order_with_events() {
    let exact = reference_x(256);
    let errors: Vec<f64> = [1, 2, 4, 8]
        .iter()
        .map(|&s| max_rel_diff(&reference_x(s), &exact))
        .collect();
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(
            order >= 3.5,
            "measured order {order} from errors {errors:?}"
        );
    }
    let default_error = max_rel_diff(&reference_x(IntegratorOptions::default().substeps), &exact);
    assert!(
        default_error <= 1e-6,
        "default step error {default_error:e}"
    );
}

/// Independent implementation of the bilinear kinematic-hardening law (the Steel01
/// update): trial force = previous + k1 dx, clamped to k2 x +- (k1 - k2) x_y.
fn steel01_replay(p: &BlhParams, xs: &[f64]) -> Vec<f64> {
    let bound = (p.k1 - p.k2) * p.yield_displacement;
    let mut out = Vec::with_capacity(xs.len());
    let (mut x_prev, mut f_prev) = (0.0, 0.0);
    for &x in xs {
        let trial = f_prev + p.k1 * (x - x_prev);
        let f = trial.clamp(p.k2 * x - bound, p.k2 * x + bound);
        out.push(f);
        (x_prev, f_prev) = (x, f);
    }
    out
}

#[test]
fn hysteresis_matches_independent_steel01_replay() {
    for p in [
        BlhParams::default(),
        BlhParams {
            k2: 0.0,
            c1: 0.2,
            c2: 0.2,
            ..Default::default()
        },
        BlhParams {
            yield_displacement: 0.005,
            k2: 0.5 * K0,
            ..Default::default()
        },
    ] {
        let rec = simulate(
            &p,
            &reference_load(),
            5.0,
            0.01,
            &IntegratorOptions::default(),
        )
        .unwrap();
        assert!(rec.summary.n_yield_events > 0);
        // output samples and event points, in time order
        let mut points: Vec<(f64, f64, Option<usize>)> = rec
            .t
            .iter()
            .zip(&rec.x)
            .enumerate()
            .map(|(i, (&t, &x))| (t, x, Some(i)))
            .collect();
        points.extend(rec.events.iter().map(|e| (e.t, e.x, None)));
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        let xs: Vec<f64> = points.iter().map(|p| p.1).collect();
        let replay = steel01_replay(&p, &xs);
        let scale = p.k1 * p.yield_displacement;
        for (pt, f) in points.iter().zip(&replay) {
            if let Some(i) = pt.2 {
                let hysteretic = rec.r[i] - p.c1 * rec.v[i];
                assert!(
                    (hysteretic - f).abs() <= 1e-12 * scale,
                    "t = {}: {} vs {}",
                    pt.0,
                    hysteretic,
                    f
                );
            }
        }
    }
}

fn energy_residual(substeps: usize) -> (f64, f64) {
    let rec = simulate(
        &BlhParams::default(),
        &reference_load(),
        5.0,
        0.01,
        &opts(substeps),
    )
    .unwrap();
    (rec.summary.energy_residual().abs(), rec.summary.input_work)
}

#[test]
fn energy_balance_closes_at_fourth_order() {
    let (r4, w) = energy_residual(IntegratorOptions::default().substeps);
    assert!(r4 <= 1e-7 * w, "residual {r4:e} of input work {w:e}");
    // coarse steps so the residual is far above rounding
    let (r1, _) = energy_residual(1);
    let (r2, _) = energy_residual(2);
    let order = (r1 / r2).log2();
    assert!(
        order >= 3.5,
        "energy residual order {order} ({r1:e} -> {r2:e})"
    );
}

#[test]
fn hysteretic_dissipation_never_decreases_and_force_stays_bounded() {
    for p in [
        BlhParams::default(),
        BlhParams {
            k2: 0.0,
            ..Default::default()
        },
        BlhParams {
            c1: 0.0,
            c2: 0.3,
            yield_displacement: 0.01,
            ..Default::default()
        },
    ] {
        let rec = simulate(
            &p,
            &reference_load(),
            5.0,
            0.01,
            &IntegratorOptions::default(),
        )
        .unwrap();
        let e = &rec.hysteretic_energy;
        let tol = 1e-13 * e.last().unwrap().abs().max(1e-300);
        assert!(e.windows(2).all(|w| w[1] >= w[0] - tol));
        let bound = (p.k1 - p.k2) * p.yield_displacement * (1.0 + 1e-12);
        for i in 0..rec.t.len() {
            let c = if rec.regime[i] == 0 { p.c1 } else { p.c2 };
            let dev = rec.r[i] - p.k2 * rec.x[i] - c * rec.v[i];
            assert!(
                dev.abs() <= bound,
                "|r - k2 x - c v| = {} > {}",
                dev.abs(),
                bound
            );
        }
    }
}

#[test]
fn zero_load_stays_exactly_at_rest() {
    let rec = simulate(
        &BlhParams::default(),
        &ZeroLoad,
        3.0,
        0.01,
        &IntegratorOptions::default(),
    )
    .unwrap();
    assert!(rec.x.iter().chain(&rec.v).chain(&rec.r).all(|&c| c == 0.0));
    assert_eq!(rec.summary.n_events, 0);
}

#[test]
fn tiny_yield_displacement_and_k2_above_k1_run() {
    let p = BlhParams {
        yield_displacement: 1e-9,
        ..Default::default()
    };
    let rec = simulate(
        &p,
        &reference_load(),
        5.0,
        0.01,
        &IntegratorOptions::default(),
    )
    .unwrap();
    assert!(rec.summary.n_yield_events >= 1);
    assert!(rec.summary.energy_residual().abs() <= 1e-7 * rec.summary.input_work);
    let p = BlhParams {
        k2: 1.5 * K0,
        ..Default::default()
    };
    let rec = simulate(
        &p,
        &reference_load(),
        5.0,
        0.01,
        &IntegratorOptions::default(),
    )
    .unwrap();
    // k2 > k1 is active (negative hysteretic dissipation), but the balance still closes
    assert!(rec.summary.hysteretic_energy < 0.0);
    let scale = rec
        .summary
        .input_work
        .abs()
        .max(rec.summary.hysteretic_energy.abs());
    assert!(rec.summary.energy_residual().abs() <= 1e-7 * scale);
}

#[test]
fn load_held_at_yield_force_does_not_chatter() {
    // ramp to exactly the first-yield force and hold: v = 0, a = 0 at the yield surface
    let p = BlhParams {
        c1: 5.0,
        c2: 5.0,
        ..Default::default()
    };
    let fy = p.yield_force();
    let load = SampledForce::new(vec![0.0, 20.0, 40.0], vec![0.0, fy, fy]).unwrap();
    let rec = simulate(&p, &load, 40.0, 0.01, &IntegratorOptions::default()).unwrap();
    assert!(rec.summary.n_events <= 4, "{} events", rec.summary.n_events);
    // settles in static equilibrium r = f_y (the dynamic ramp overshoots into yield a little)
    let (r_end, v_end) = (*rec.r.last().unwrap(), *rec.v.last().unwrap());
    assert!(
        (r_end - fy).abs() <= 1e-6 * fy,
        "r_end = {r_end}, f_y = {fy}"
    );
    assert!(v_end.abs() <= 1e-6);
}

#[test]
fn sampled_force_knots_keep_fourth_order() {
    // the same harmonic as a coarse record: steps stop at knots, so refining the internal
    // step converges to the exact response of the piecewise-linear load at 4th order
    let times: Vec<f64> = (0..=370).map(|i| i as f64 * 0.0137).collect();
    let vals: Vec<f64> = times.iter().map(|t| 0.5 * (7.0 * t).sin()).collect();
    let load = SampledForce::new(times, vals).unwrap();
    let p = BlhParams::default();
    let x = |s| simulate(&p, &load, 5.0, 0.01, &opts(s)).unwrap().x;
    let exact = x(128);
    let (e2, e4) = (max_rel_diff(&x(2), &exact), max_rel_diff(&x(4), &exact));
    assert!((e2 / e4).log2() >= 3.5, "order {}", (e2 / e4).log2());
}

#[test]
fn base_excitation_is_minus_mass_times_ground_acceleration() {
    let ag = std::sync::Arc::new(Harmonic::new(2.0, 5.0, 0.1).unwrap());
    let base = BaseExcitation::new(3.0, ag.clone()).unwrap();
    for t in [0.0, 0.37, 1.9] {
        assert_eq!(base.force(t), -3.0 * ag.force(t));
    }
}

#[test]
fn sweep_phase_conventions() {
    let chirp = SweptSine::paper(SweepPhase::Chirp);
    let paper = SweptSine::paper(SweepPhase::Paper);
    let (wl, wu, ts) = (chirp.omega_start, chirp.omega_end, chirp.sweep_period);
    let t = 3.3;
    assert!((chirp.phase_angle(t) - (wl * t + (wu - wl) * t * t / (2.0 * ts))).abs() < 1e-12);
    assert!((paper.phase_angle(t) - (wl + (wu - wl) * t / ts) * t).abs() < 1e-12);
}

#[test]
fn band_limited_noise_has_its_variance_and_is_reproducible() {
    let a = BandLimitedNoise::new(2.0, 3.0, 12.0, 400, 7, 0).unwrap();
    let b = BandLimitedNoise::new(2.0, 3.0, 12.0, 400, 7, 0).unwrap();
    let c = BandLimitedNoise::new(2.0, 3.0, 12.0, 400, 7, 1).unwrap();
    let ts: Vec<f64> = (0..200_000).map(|i| i as f64 * 0.013).collect();
    let fa: Vec<f64> = ts.iter().map(|&t| a.force(t)).collect();
    assert!(ts.iter().all(|&t| a.force(t) == b.force(t)));
    assert!(ts.iter().take(100).any(|&t| a.force(t) != c.force(t)));
    let mean = fa.iter().sum::<f64>() / fa.len() as f64;
    let var = fa.iter().map(|f| (f - mean).powi(2)).sum::<f64>() / fa.len() as f64;
    assert!((var - 4.0).abs() < 0.1, "variance {var}");
    assert!(mean.abs() < 0.05);
}

#[test]
fn kanai_tajimi_record_has_the_requested_peak_and_envelope() {
    let quake = blh::load::KanaiTajimi {
        pga: 3.0,
        omega_g: 15.0,
        zeta_g: 0.6,
        t_rise: 2.0,
        t_strong: 8.0,
        decay: 0.5,
        duration: 20.0,
        dt: 0.005,
        seed: 1,
    };
    let r = quake.record(0).unwrap();
    let peak = r.values().iter().fold(0.0f64, |m, a| m.max(a.abs()));
    assert!((peak - 3.0).abs() < 1e-12);
    assert_eq!(r.values()[0], 0.0);
    let again = quake.record(0).unwrap();
    assert_eq!(r, again);
    // the decaying tail is smaller than the strong phase
    let rms = |a: &[f64]| (a.iter().map(|x| x * x).sum::<f64>() / a.len() as f64).sqrt();
    let v = r.values();
    assert!(rms(&v[3600..4000]) < 0.3 * rms(&v[800..1600]));
    let base = BaseExcitation::new(1.0, std::sync::Arc::new(r)).unwrap();
    let rec = simulate(
        &BlhParams::default(),
        &base,
        20.0,
        0.01,
        &IntegratorOptions::default(),
    )
    .unwrap();
    assert!(
        rec.summary.energy_residual().abs()
            <= 1e-6
                * rec
                    .summary
                    .input_work
                    .abs()
                    .max(rec.summary.hysteretic_energy)
    );
}

/// Samples advanced side by side in lanes give each sample's lone record bit for bit,
/// whatever their neighbours do: events at different times, a breakpointed load, lanes
/// that fail (step limit, bad mass) mid-group, and group sizes (2, 3, 4 and this
/// processor's) that leave remainders.
#[test]
fn lanes_reproduce_lone_simulations_bit_for_bit() {
    let base = BlhParams::default();
    // two full groups and a remainder
    let params: Vec<BlhParams> = (0..2 * LANES + 3)
        .map(|i| BlhParams {
            yield_displacement: base.yield_displacement * (0.3 + 0.2 * i as f64),
            k2: base.k2 * (0.5 + 0.1 * i as f64),
            c1: 0.01 + 0.05 * i as f64,
            mass: if i == 6 { -1.0 } else { 1.0 },
            ..base
        })
        .collect();
    let models: Vec<BilinearHysteretic> =
        params.iter().map(BilinearHysteretic::from_params).collect();
    let oscillators: Vec<Oscillator<'_, BilinearHysteretic>> = params
        .iter()
        .zip(&models)
        .map(|(p, model)| Oscillator {
            mass: p.mass,
            model,
        })
        .collect();
    let grid = TimeGrid::new(5.0, 0.01).unwrap();
    let sampled = {
        let times: Vec<f64> = (0..=137).map(|k| k as f64 * 5.0 / 137.0).collect();
        let values = times
            .iter()
            .map(|t| 4.0 * (5.0 * t).sin() + 2.0 * (13.0 * t).cos())
            .collect();
        SampledForce::new(times, values).unwrap()
    };
    let swept = reference_load();
    let loads: [&dyn Load; 2] = [&swept, &sampled];
    let mut mid_run = 0;
    for load in loads {
        for options in [
            IntegratorOptions::default(),
            IntegratorOptions {
                substeps: 1,
                max_events: 18,
                ..Default::default()
            },
        ] {
            let table = TabulatedLoad::new(load, grid, options.substeps).unwrap();
            // this processor's width, and every width explicitly
            let groupings = [
                simulate_group(&oscillators, &table, &options),
                simulate_group_of::<_, 2>(&oscillators, &table, &options),
                simulate_group_of::<_, 3>(&oscillators, &table, &options),
                simulate_group_of::<_, 4>(&oscillators, &table, &options),
            ];
            for grouped in &groupings {
                assert_eq!(grouped.len(), oscillators.len());
                let mut n_events = 0;
                for (osc, g) in oscillators.iter().zip(grouped) {
                    let alone = osc.simulate(&table, &options);
                    match (g, &alone) {
                        (Ok(g), Ok(a)) => {
                            n_events += a.events.len();
                            // PartialEq on f64 would let -0.0 == 0.0 pass: compare the bits
                            let bits = |r: &Record| {
                                [
                                    &r.x,
                                    &r.v,
                                    &r.r,
                                    &r.a,
                                    &r.z,
                                    &r.input_work,
                                    &r.viscous_energy,
                                    &r.hysteretic_energy,
                                ]
                                .map(|c| c.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
                            };
                            assert_eq!(bits(g), bits(a));
                            assert_eq!(
                                (&g.events, &g.regime, g.summary),
                                (&a.events, &a.regime, a.summary)
                            );
                        }
                        (Err(g), Err(a)) => assert_eq!(g, a),
                        _ => panic!("grouped {g:?} vs alone {alone:?}"),
                    }
                }
                assert!(
                    n_events > 50,
                    "the samples must switch regimes ({n_events} events, {:?})",
                    grouped
                        .iter()
                        .map(|r| r
                            .as_ref()
                            .map(|r| r.events.len())
                            .map_err(|e| e.to_string()))
                        .collect::<Vec<_>>()
                );
                let failed = |e: fn(&BlhError) -> bool| {
                    grouped.iter().filter(|r| r.as_ref().is_err_and(e)).count()
                };
                assert_eq!(
                    failed(|e| matches!(e, BlhError::InvalidParameter { name: "mass", .. })),
                    1
                );
                mid_run += failed(|e| matches!(e, BlhError::EventLimit { .. }));
            }
        }
    }
    assert!(mid_run >= 2, "lanes must fail mid-run ({mid_run})");
}

/// The lanes' quiet runs, which test regime exits by the linear guards of all lanes at
/// once, give the records of the law's own guard tested lane by lane, bit for bit.
#[test]
fn linear_guards_give_the_records_of_the_laws_guard() {
    let base = BlhParams::default();
    let params: Vec<BlhParams> = (0..2 * LANES + 1)
        .map(|i| BlhParams {
            yield_displacement: base.yield_displacement * (0.3 + 0.2 * i as f64),
            c1: 0.01 + 0.05 * i as f64,
            ..base
        })
        .collect();
    let fast: Vec<BilinearHysteretic> =
        params.iter().map(BilinearHysteretic::from_params).collect();
    // without its linear guards, every regular step is tested lane by lane
    let slow: Vec<WithheldBlh> = params
        .iter()
        .map(|p| WithheldBlh {
            law: BilinearHysteretic::from_params(p),
            linear_regimes: true,
            guard_rate: true,
            linear_guards: false,
        })
        .collect();
    let grid = TimeGrid::new(5.0, 0.01).unwrap();
    let options = IntegratorOptions::default();
    let load = reference_load();
    let table = TabulatedLoad::new(&load, grid, options.substeps).unwrap();
    let fast: Vec<_> = fast
        .iter()
        .map(|model| Oscillator { mass: 1.0, model })
        .collect();
    // this processor's width, and four lanes
    let fast = [
        simulate_group(&fast, &table, &options),
        simulate_group_of::<_, 4>(&fast, &table, &options),
    ];
    let slow = simulate_group(
        &slow
            .iter()
            .map(|model| Oscillator { mass: 1.0, model })
            .collect::<Vec<_>>(),
        &table,
        &options,
    );
    let mut n_events = 0;
    for (f, s) in fast.iter().flatten().zip(slow.iter().cycle()) {
        let (f, s) = (f.as_ref().unwrap(), s.as_ref().unwrap());
        let bits = |r: &Record| {
            [&r.x, &r.v, &r.r, &r.z, &r.input_work, &r.hysteretic_energy]
                .map(|c| c.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
        };
        assert_eq!(bits(f), bits(s));
        assert_eq!((&f.events, f.summary), (&s.events, s.summary));
        n_events += f.events.len();
    }
    assert!(
        n_events > 200,
        "the samples must switch regimes ({n_events} events)"
    );
}

/// A record that fills only the fit's inputs has the full record's x, v, r, events and
/// summary, bit for bit, and empty other arrays.
#[test]
fn fit_inputs_record_is_the_full_one_without_the_other_arrays() {
    let p = BlhParams::default();
    let full = simulate(
        &p,
        &reference_load(),
        5.0,
        0.01,
        &IntegratorOptions::default(),
    )
    .unwrap();
    let lean = simulate(
        &p,
        &reference_load(),
        5.0,
        0.01,
        &IntegratorOptions {
            arrays: RecordArrays::FitInputs,
            ..Default::default()
        },
    )
    .unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
    for (a, b) in [(&full.x, &lean.x), (&full.v, &lean.v), (&full.r, &lean.r)] {
        assert_eq!(bits(a), bits(b));
    }
    assert_eq!((&full.events, full.summary), (&lean.events, lean.summary));
    assert!(full.events.len() > 10);
    assert!(
        lean.t.is_empty()
            && lean.a.is_empty()
            && lean.z.is_empty()
            && lean.regime.is_empty()
            && lean.hysteretic_energy.is_empty()
    );
}
