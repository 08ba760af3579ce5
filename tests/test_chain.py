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
    acc = blh_rs.northridge()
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


def test_each_story_is_identified_from_floor_accelerations():
    frame = blh_rs.three_story_frame()
    ag = blh_rs.KanaiTajimi(pga=8.0, duration=10.0, seed=3)
    rec = blh_rs.simulate_chain(frame, ag)
    assert {e[1] for e in rec.events} == {0, 1, 2}, "every story must yield for the test to mean something"
    fits = blh_rs.identify_chain(rec, frame.masses, model="blh")
    for story, fit in zip(frame.stories, fits):
        assert fit.ok and not fit.censored
        assert fit.parameter("k1") == pytest.approx(story.k1, rel=1e-3)
        assert fit.parameter("yield_displacement") == pytest.approx(story.yield_displacement, rel=1e-3)
    cheb = blh_rs.identify_chain(rec, frame.masses)
    assert all(f.ok for f in cheb) and len(cheb) == 3


def test_the_three_story_preset_has_its_documented_period():
    frame = blh_rs.three_story_frame()
    k = np.array([s.k1 for s in frame.stories])
    kmat = np.diag(k + np.r_[k[1:], 0.0]) - np.diag(k[1:], 1) - np.diag(k[1:], -1)
    w = np.sqrt(np.linalg.eigvals(np.linalg.solve(np.diag(frame.masses), kmat)).real.min())
    # ASCE 7-16 Eq. 12.8-7: 0.028 (h = 12 m in ft)^0.8
    assert 2 * np.pi / w == pytest.approx(0.028 * (12 / 0.3048) ** 0.8, rel=2e-3)
    assert all(s.yield_displacement == pytest.approx(0.02) for s in frame.stories)


def test_a_chain_ensemble_draws_correlated_stories_reproducibly():
    frame = blh_rs.three_story_frame()
    law = blh_rs.TruncatedNormal(1.0, 0.1, lower=0.5, upper=1.5)
    rho = np.array([[1.0, 0.8, 0.5], [0.8, 1.0, 0.8], [0.5, 0.8, 1.0]])
    ag = blh_rs.Harmonic(2.0, 2 * np.pi)
    kw = dict(random={"k1": law}, n=400, seed=5, correlation=rho, duration=1.0, dt=0.02)
    a = blh_rs.run_chain_ensemble(frame, ag, n_threads=1, **kw)
    b = blh_rs.run_chain_ensemble(frame, ag, n_threads=2, **kw)
    np.testing.assert_array_equal(a.drift, b.drift)
    assert a.ok.all()
    factors = a.params[:, :, 2] / np.array([s.k1 for s in frame.stories])
    # the copula's correlation, within sampling error (n = 400)
    np.testing.assert_allclose(np.corrcoef(factors.T), rho, atol=0.08)
    # a sub-range draws the same samples
    c = blh_rs.run_chain_ensemble(frame, ag, n_threads=2, **{**kw, "n": 10}, start=100)
    np.testing.assert_array_equal(c.params, a.params[100:110])


def test_the_mdof_command_writes_envelopes_identification_and_prediction(tmp_path, capsys):
    from blh_rs import cli

    out = tmp_path / "out"
    assert cli.main(["mdof", "--n", "8", "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
    text = (out / "report.md").read_text()
    for section in ("Story drift envelopes", "Identified stories", "Prediction under"):
        assert section in text
    assert (out / "figures" / "loops.png").exists()
    z = np.load(out / "mdof.npz")
    assert z["drift"].shape[:2] == (8, 3) and z["peaks_predicted"].shape[1] == 3
    # the rebuilt buildings predict the true peak drifts' mean within 10 %
    np.testing.assert_allclose(z["peaks_predicted"].mean(axis=0), z["peaks_true"].mean(axis=0), rtol=0.1)
    assert cli.main(["mdof", "--correlation", "1.5", "--out", str(tmp_path / "o2"), "--quiet"]) == 2
