"""The integrator against independent solutions (closed form, scipy) and invariants."""

import blh_rs
import numpy as np
import pytest
from blh_rs import BLHParams, Harmonic, IntegratorOptions, SampledForce, SweptSine
from scipy.integrate import solve_ivp


def test_linear_limit_matches_tight_scipy_solution():
    p = BLHParams(yield_displacement=1e6, c1=0.3, c2=0.3)
    load = Harmonic(0.7, 1.3 * 2 * np.pi)
    rec = blh_rs.simulate(p, load, duration=5.0, dt=0.01, options=IntegratorOptions(substeps=4))
    assert len(rec.events) == 0

    def rhs(t, y):
        return [y[1], (0.7 * np.sin(1.3 * 2 * np.pi * t) - p.k1 * y[0] - p.c1 * y[1]) / p.mass]

    sol = solve_ivp(rhs, (0, 5), [0, 0], method="DOP853", t_eval=rec.t, rtol=1e-13, atol=1e-15)
    err = np.max(np.abs(rec.x - sol.y[0])) / np.max(np.abs(sol.y[0]))
    assert err <= 1e-8, err


def blh_reference_scipy(p: BLHParams, load, t_eval):
    """Independent BLH solution: scipy DOP853 per regime with terminal events."""
    dk = p.k1 - p.k2
    t0, y = 0.0, np.array([0.0, 0.0, 0.0])  # x, v, z
    regime = 0
    xs = np.empty_like(t_eval)
    filled = 0
    while t0 < t_eval[-1] and filled < len(t_eval):

        def rhs(t, s, regime=regime):
            x, v, z = s
            c = p.c1 if regime == 0 else p.c2
            r = p.k2 * x + dk * z + c * v
            return [v, (float(load.force(t)) - r) / p.mass, v if regime == 0 else 0.0]

        if regime == 0:
            ev = lambda t, s: abs(s[2]) - p.yield_displacement  # noqa: E731
        else:
            ev = lambda t, s, sg=regime: sg * s[1]  # noqa: E731
        ev.terminal, ev.direction = True, (1 if regime == 0 else -1)
        rest = t_eval[filled:]
        sol = solve_ivp(
            rhs, (t0, t_eval[-1]), y, method="DOP853", t_eval=rest[rest >= t0], events=ev, rtol=1e-12, atol=1e-14
        )
        k = sol.y.shape[1]
        xs[filled : filled + k] = sol.y[0]
        filled += k
        if sol.status != 1:
            break
        t0, y = sol.t_events[0][0], sol.y_events[0][0].copy()
        if regime == 0:
            regime = 1 if y[2] > 0 else -1
            y[2] = regime * p.yield_displacement
        else:
            regime = 0
    return xs


@pytest.mark.parametrize("phase", ["paper", "chirp"])
def test_reference_case_agrees_with_independent_scipy_integrator(phase):
    p = BLHParams()
    load = SweptSine.paper(phase)
    rec = blh_rs.simulate(p, load)
    x_ref = blh_reference_scipy(p, load, rec.t)
    err = np.max(np.abs(rec.x - x_ref)) / np.max(np.abs(x_ref))
    assert err <= 1e-6, err


def test_hysteresis_matches_steel01_replay(reference_record):
    rec, p = reference_record, reference_record.params
    t = np.concatenate([rec.t, rec.events.t])
    x = np.concatenate([rec.x, rec.events.x])
    is_sample = np.concatenate([np.ones(len(rec.t), bool), np.zeros(len(rec.events), bool)])
    order = np.argsort(t, kind="stable")
    bound = (p.k1 - p.k2) * p.yield_displacement
    f_prev = x_prev = 0.0
    replay = []
    for xi in x[order]:
        f_prev = float(np.clip(f_prev + p.k1 * (xi - x_prev), p.k2 * xi - bound, p.k2 * xi + bound))
        x_prev = xi
        replay.append(f_prev)
    replay = np.array(replay)[is_sample[order]]
    hysteretic = rec.r - p.c1 * rec.v
    assert np.max(np.abs(hysteretic - replay)) <= 1e-12 * p.yield_force


def test_energy_balance_and_monotone_dissipation(reference_record):
    s = reference_record.summary
    assert abs(s.energy_residual) <= 1e-7 * s.input_work
    e = reference_record.hysteretic_energy
    assert np.all(np.diff(e) >= -1e-13 * e[-1])
    assert s.n_yield_events > 0 and s.hysteretic_energy > 0


def test_record_fields_are_consistent(reference_record):
    rec, p = reference_record, reference_record.params
    assert rec.t.shape == (501,) and rec.t[-1] == pytest.approx(5.0)
    np.testing.assert_allclose(rec.r, rec.f - p.mass * rec.a, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rec.f, rec.load.force(rec.t), rtol=0, atol=1e-12)
    assert np.all(np.abs(rec.z) <= p.yield_displacement * (1 + 1e-12))
    assert set(np.unique(rec.regime)) <= {-1, 0, 1}
    np.testing.assert_allclose(rec.summary.x_rms, np.sqrt(np.mean(rec.x**2)), rtol=1e-14)
    assert rec.summary.peak_x >= np.max(np.abs(rec.x))
    assert np.all(np.isin(rec.events.kind, [-1, 0, 1]))


def test_zero_load_stays_at_rest():
    rec = blh_rs.simulate(load=blh_rs.ZeroLoad())
    assert np.all(rec.x == 0) and np.all(rec.v == 0) and len(rec.events) == 0


def test_sampled_force_equals_its_analytic_load_at_the_knots():
    t = np.linspace(0, 5, 2001)
    load = SweptSine.paper()
    sampled = SampledForce(t, load.force(t))
    a = blh_rs.simulate(load=sampled)
    b = blh_rs.simulate(load=load)
    # linear interpolation of a 2.5 ms record: close, not equal
    assert np.max(np.abs(a.x - b.x)) / np.max(np.abs(b.x)) < 1e-3


def test_base_excitation_equals_negative_mass_times_ground_acceleration():
    ag = Harmonic(3.0, 5.0)
    p = BLHParams(mass=2.0, k1=2 * blh_rs.K0, k2=0.2 * blh_rs.K0)
    a = blh_rs.simulate(p, blh_rs.BaseExcitation(ag, mass=2.0))
    b = blh_rs.simulate(p, Harmonic(-6.0, 5.0))
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-15)


def test_elastic_perfectly_plastic_and_zero_damping_run():
    for p in (BLHParams(k2=0.0), BLHParams(c1=0.0, c2=0.0)):
        rec = blh_rs.simulate(p)
        assert abs(rec.summary.energy_residual) <= 1e-7 * rec.summary.input_work


def test_very_large_amplitude_stays_accurate():
    rec = blh_rs.simulate(load=SweptSine(amplitude=1e6, phase="paper"))
    assert np.all(np.isfinite(rec.x))
    assert abs(rec.summary.energy_residual) <= 1e-6 * rec.summary.input_work
