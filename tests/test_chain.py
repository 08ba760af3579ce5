"""Chains from Python: a linear chain against scipy's solve_ivp, one story against the
single oscillator, and a yielding building under a real record."""

import blh_rs
import numpy as np
import pytest
from scipy.integrate import solve_ivp


def test_a_linear_chain_agrees_with_solve_ivp():
    masses = (2.0, 1.0)
    ks, cs = (400.0, 250.0), (0.8, 0.5)
    stories = tuple(blh_rs.BLHParams(k1=k, k2=k, yield_displacement=1e3, c1=c, c2=c) for k, c in zip(ks, cs))
    ag = blh_rs.Harmonic(1.5, 9.0)
    rec = blh_rs.simulate_chain(blh_rs.Chain(masses, stories), ag, duration=4.0, dt=0.005, min_substeps=8)

    def rhs(t, y):
        x, v = y[:2], y[2:]
        d = np.array([x[0], x[1] - x[0]])
        dv = np.array([v[0], v[1] - v[0]])
        r = np.array(ks) * d + np.array(cs) * dv
        a = (np.array([-r[0] + r[1], -r[1]])) / np.array(masses) - 1.5 * np.sin(9.0 * t)
        return np.concatenate([v, a])

    ref = solve_ivp(rhs, (0, 4.0), np.zeros(4), method="DOP853", rtol=1e-10, atol=1e-13, t_eval=rec.t)
    err = np.max(np.abs(ref.y[:2] - rec.x)) / np.max(np.abs(ref.y[:2]))
    assert err < 1e-7, err
    assert abs(rec.energy_residual) < 1e-8 * np.max(np.abs(rec.input_work))


def test_one_story_chain_is_the_single_oscillator_from_python():
    p = blh_rs.BLHParams()
    ag = blh_rs.Harmonic(3.0, 6.0)
    sdof = blh_rs.simulate(p, blh_rs.BaseExcitation(ag), duration=5.0)
    rec = blh_rs.simulate_chain(blh_rs.Chain((p.mass,), (p,)), ag, duration=5.0)
    np.testing.assert_allclose(rec.x[0], sdof.x, rtol=0, atol=1e-11 * np.abs(sdof.x).max())
    assert len(rec.events) == sdof.events.t.size and rec.ok


def test_a_yielding_building_under_a_real_record():
    acc = blh_rs.read_at2(__import__("pathlib").Path(__file__).parent / "data" / "RSN953_NORTHR_MUL009.AT2")
    k = (2.0e8, 1.6e8, 1.0e8)
    stories = tuple(
        blh_rs.BLHParams(k1=ki, k2=0.1 * ki, yield_displacement=0.01, c1=1e-3 * ki, c2=1e-3 * ki) for ki in k
    )
    rec = blh_rs.simulate_chain(blh_rs.Chain((1e5, 1e5, 0.8e5), stories), acc.scaled(pga=8.0))
    assert rec.t[-1] == pytest.approx(acc.duration, abs=0.01)
    flow = np.max(np.abs(rec.input_work)) + rec.hysteretic_energy[:, -1].sum()
    assert abs(rec.energy_residual) <= 1e-6 * flow
    assert {e[1] for e in rec.events} == {0, 1, 2}
    # story forces from the floor accelerations: r_i = -sum_{j >= i} m_j a_abs_j
    m = np.array([1e5, 1e5, 0.8e5])[:, None]
    r_from_a = -np.cumsum((m * rec.a_abs)[::-1], axis=0)[::-1]
    np.testing.assert_allclose(r_from_a, rec.story_force, atol=1e-8 * np.abs(rec.story_force).max())
