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
    # each story's surface error is its law's alone under the same drift history
    np.testing.assert_allclose(z["eps"], z["eps_element_alone"], rtol=1e-3)
    assert cli.main(["mdof", "--correlation", "1.5", "--out", str(tmp_path / "o2"), "--quiet"]) == 2
    # a synthetic quake as the first motion, the shipped record as the second
    quake = tmp_path / "quake"
    args = ["mdof", "--load", "quake", "--duration", "6", "--n", "6", "--no-figures", "--out", str(quake), "--quiet"]
    assert cli.main(args) == 0
    text = (quake / "report.md").read_text()
    assert "under a Kanai-Tajimi motion (seed 0" in text and "## Prediction under the record NORTHRIDGE" in text
    both = ["mdof", "--load", "quake", "--record", "x.AT2", "--out", str(tmp_path / "o3"), "--quiet"]
    assert cli.main(both) == 2
    assert "not allowed with" in capsys.readouterr().err


def _scipy_chain(masses, stories, ag, t_out, rtol=1e-11):
    """An independent event-driven integration of a BLH shear chain (scipy DOP853): each
    story elastic (z' = d') until |z| = x_y, then yielding (z = +-x_y) until its drift
    velocity turns; every switch ends the solve_ivp run, which restarts from the event.
    Returns the output times, the drifts (n, T) and the switches (t, story)."""
    m = np.asarray(masses)
    n = m.size
    xy, k1, k2, c1, c2 = (
        np.array([getattr(s, a) for s in stories]) for a in ("yield_displacement", "k1", "k2", "c1", "c2")
    )
    regime = np.zeros(n, dtype=int)  # 0 elastic, +1/-1 yielding

    def drifts(y):
        x, v = y[:n], y[n : 2 * n]
        return np.diff(np.r_[0.0, x]), np.diff(np.r_[0.0, v])

    def rhs(t, y):
        d, dv = drifts(y)
        z = y[2 * n :]
        c = np.where(regime == 0, c1, c2)
        r = k2 * d + (k1 - k2) * z + c * dv
        above = np.r_[r[1:], 0.0]
        a = (-r + above) / m - ag.amplitude * np.sin(ag.omega * t + ag.phase)
        return np.r_[y[n : 2 * n], a, np.where(regime == 0, dv, 0.0)]

    def event(i):
        def g(t, y):
            _, dv = drifts(y)
            z = y[2 * n + i]
            if regime[i] == 0:
                return abs(z) - xy[i]
            return -regime[i] * dv[i]

        # direction +1: a story that just switched starts its new guard at 0, falling
        g.terminal = True
        g.direction = 1
        return g

    events = [event(i) for i in range(n)]
    y, t0, out, switches = np.zeros(3 * n), 0.0, [], []
    while t0 < t_out[-1]:
        keep = t_out[(t_out >= t0) & (t_out <= t_out[-1])]
        sol = solve_ivp(
            rhs, (t0, t_out[-1]), y, method="DOP853", rtol=rtol, atol=1e-14, events=events, dense_output=True
        )
        t_end = sol.t[-1]
        seg = keep[keep <= t_end] if sol.status == 1 else keep
        if out and seg.size and out[-1][0].size and seg[0] == out[-1][0][-1]:
            seg = seg[1:]
        if seg.size:
            out.append((seg, sol.sol(seg)))
        if sol.status != 1:
            break
        i = next(j for j, te in enumerate(sol.t_events) if te.size)
        y, t0 = sol.y_events[i][0].copy(), sol.t_events[i][0]
        if regime[i] == 0:
            s = 1 if y[2 * n + i] > 0 else -1
            regime[i], y[2 * n + i] = s, s * xy[i]
        else:
            regime[i] = 0
        switches.append((t0, i))
    t = np.concatenate([s for s, _ in out])
    x = np.concatenate([yy for _, yy in out], axis=1)[:n]
    d = np.diff(np.vstack([np.zeros(t.size), x]), axis=0)
    return t, d, switches


def test_a_yielding_three_story_chain_matches_an_independent_event_driven_scipy_integration():
    frame = blh_rs.three_story_frame()
    ag = blh_rs.Harmonic(6.0, 2 * np.pi / 0.6)
    t_out = np.round(np.arange(501) * 0.01, 12)
    t, d_ref, switches = _scipy_chain(frame.masses, frame.stories, ag, t_out)
    rec = blh_rs.simulate_chain(frame, ag, duration=5.0)
    assert t.size == rec.t.size and {i for _, i in switches} == {0, 1, 2}
    err = np.abs(rec.drift - d_ref).max() / np.abs(d_ref).max()
    print(f"3-story BLH chain vs scipy DOP853 (rtol 1e-11): {err:.1e} of the peak drift, {rec.substeps} substeps")
    # measured 6.0e-8 at the default 5 substeps (w_max h <= 0.1)
    assert err <= 1e-6
    # every switch of every story, in order, at the same time
    assert [e[1] for e in rec.events] == [i for _, i in switches]
    np.testing.assert_allclose([e[0] for e in rec.events], [s for s, _ in switches], rtol=0, atol=1e-6)


def test_chain_ensembles_are_the_same_bits_for_any_chunking_and_thread_count():
    frame = blh_rs.three_story_frame()
    law = blh_rs.TruncatedNormal(1.0, 0.15, lower=0.4, upper=1.6)
    ag = blh_rs.Harmonic(6.0, 2 * np.pi / 0.6)
    kw = dict(random={"k1": law, "yield_displacement": law}, n=24, seed=3, duration=3.0, identify=True)
    a = blh_rs.run_chain_ensemble(frame, ag, n_threads=1, chunk_size=256, **kw)
    b = blh_rs.run_chain_ensemble(frame, ag, n_threads=2, chunk_size=5, **kw)
    for name in ("drift", "a_abs", "coefficients", "eps", "peak_drift", "drift_mean", "drift_std"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.substeps == b.substeps and a.ok.all()
    # the summaries sink keeps the same statistics and fits without the histories
    c = blh_rs.run_chain_ensemble(frame, ag, n_threads=2, sink="summaries", **kw)
    assert c.drift is None
    np.testing.assert_array_equal(c.coefficients, a.coefficients)
    np.testing.assert_allclose(c.drift_mean, a.drift.mean(axis=0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(c.drift_std, a.drift.std(axis=0, ddof=1), rtol=1e-9, atol=1e-15)
    np.testing.assert_array_equal(c.peak_drift, np.abs(a.drift).max(axis=2))
    # the fused identification is identify() on each story's arrays
    for k in (0, 11):
        for i in range(3):
            fit = blh_rs.identify(a.drift[k, i], a.drift_velocity[k, i], a.story_force[k, i])
            np.testing.assert_allclose(a.coefficients[k, i], fit.chebyshev, rtol=1e-9, atol=1e-6)


def test_each_storys_eps_is_its_laws_eps_alone_under_the_same_drift_history():
    frame = blh_rs.three_story_frame()
    rec = blh_rs.simulate_chain(frame, blh_rs.KanaiTajimi(pga=8.0, duration=10.0, seed=3))
    stories = blh_rs.identify_chain(rec, frame.masses)
    elements = blh_rs.element_fits(rec, frame)
    dv = np.diff(np.vstack([np.zeros((1, rec.t.size)), rec.v]), axis=0)
    for i, (s, e) in enumerate(zip(stories, elements, strict=True)):
        # the element tested alone, displacement-controlled, carries the story's force
        r = blh_rs.element_force(frame.stories[i], rec.drift[i], dv[i], dt=0.01)
        assert np.abs(r - rec.story_force[i]).max() <= 2e-4 * np.abs(rec.story_force[i]).max()
        print(f"story {i + 1}: eps in the chain {s.eps:.4f}, the element alone {e.eps:.4f}")
        assert s.eps == pytest.approx(e.eps, rel=1e-3) and s.eps > 0.1
