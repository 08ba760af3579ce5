//! Every invalid input gets a typed error naming the parameter and the allowed range.

use blh::*;

fn invalid_param(p: BlhParams) -> String {
    match p.validate() {
        Err(e @ BlhError::InvalidParameter { .. }) => e.to_string(),
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
}

#[test]
fn bad_parameters_are_named_with_their_range() {
    let d = BlhParams::default();
    for (p, name, range) in [
        (BlhParams { mass: 0.0, ..d }, "mass", "> 0"),
        (
            BlhParams {
                mass: f64::NAN,
                ..d
            },
            "mass",
            "finite",
        ),
        (BlhParams { k1: -1.0, ..d }, "k1", "> 0"),
        (
            BlhParams {
                yield_displacement: 0.0,
                ..d
            },
            "yield_displacement",
            "> 0",
        ),
        (
            BlhParams {
                yield_displacement: f64::INFINITY,
                ..d
            },
            "yield_displacement",
            "finite",
        ),
        (BlhParams { k2: -0.1, ..d }, "k2", ">= 0"),
        (BlhParams { c1: -1e-3, ..d }, "c1", ">= 0"),
        (
            BlhParams {
                c2: f64::NEG_INFINITY,
                ..d
            },
            "c2",
            ">= 0",
        ),
    ] {
        let msg = invalid_param(p);
        assert!(msg.contains(name) && msg.contains(range), "{msg}");
    }
    assert!(
        BlhParams {
            k2: 2.0 * d.k1,
            ..d
        }
        .validate()
        .is_ok(),
        "k2 > k1 is accepted"
    );
}

#[test]
fn bad_grids_and_loads() {
    let load = SweptSine::paper(SweepPhase::Paper);
    let p = BlhParams::default();
    let o = IntegratorOptions::default();
    let msg = |r: Result<Record>| r.unwrap_err().to_string();
    assert!(msg(simulate(&p, &load, 0.0, 0.01, &o)).contains("duration"));
    assert!(msg(simulate(&p, &load, -1.0, 0.01, &o)).contains("duration"));
    assert!(msg(simulate(&p, &load, 5.0, 0.0, &o)).contains("dt"));
    assert!(msg(simulate(&p, &load, 1.0, 2.0, &o)).contains("<= duration"));
    let o0 = IntegratorOptions { substeps: 0, ..o };
    assert!(msg(simulate(&p, &load, 1.0, 0.01, &o0)).contains("substeps"));
    let short = SampledForce::uniform(0.01, vec![0.0; 100]).unwrap(); // ends at 0.99 s
    assert!(matches!(
        simulate(&p, &short, 5.0, 0.01, &o),
        Err(BlhError::LoadCoverage { .. })
    ));
    assert!(
        SampledForce::new(vec![0.0, 1.0, 1.0], vec![0.0; 3])
            .unwrap_err()
            .to_string()
            .contains("strictly increasing")
    );
    assert!(
        SampledForce::new(vec![0.0, 1.0], vec![0.0; 3])
            .unwrap_err()
            .to_string()
            .contains("length")
    );
    assert!(
        SampledForce::new(vec![0.0, f64::NAN], vec![0.0; 2])
            .unwrap_err()
            .to_string()
            .contains("finite")
    );
    assert!(
        SweptSine::new(1.0, 1.0, 2.0, 0.0, SweepPhase::Chirp)
            .unwrap_err()
            .to_string()
            .contains("sweep_period")
    );
    assert!(TimeGrid::new(1e9, 1e-3).is_err());
}

#[test]
fn event_and_step_guards_fire() {
    let load = SweptSine::paper(SweepPhase::Paper);
    let p = BlhParams::default();
    let few_events = IntegratorOptions {
        max_events: 3,
        ..Default::default()
    };
    assert!(matches!(
        simulate(&p, &load, 5.0, 0.01, &few_events),
        Err(BlhError::EventLimit { limit: 3, .. })
    ));
    let few_steps = IntegratorOptions {
        max_steps: Some(100),
        ..Default::default()
    };
    assert!(matches!(
        simulate(&p, &load, 5.0, 0.01, &few_steps),
        Err(BlhError::StepLimit { limit: 100, .. })
    ));
}
