"""Identified models driven under loads (docs/theory/prediction.md) and the new random loads."""

import pickle

import blh_rs
import numpy as np
import pytest
from blh_rs import NormalizationRanges, RestoringForceFit, simulate_identified


def _surface(coefficients, basis="power"):
    """A hand-made surface on the physical states (identity normalization)."""
    c = np.asarray(coefficients, dtype=float)
    p = c.size
    return RestoringForceFit(
        basis=basis,
        order=(c.shape[0] - 1, c.shape[1] - 1),
        coefficients=c,
        ranges=NormalizationRanges(0.0, 1.0, 0.0, 1.0),
        rank=p,
        condition=1.0,
        singular_values=np.ones(p),
        covariance=np.eye(p),
        residual_variance=0.0,
        nmse=0.0,
        eps=0.0,
        n_points=0,
        min_norm=False,
    )


def self_prediction_errors(n: int = 200) -> dict:
    """n identified case-1 models driven by their own identification load: each one's relative
    L2 error of x(t) against its sample, in units of its eps."""
    res = blh_rs.run_ensemble(blh_rs.paper_case(1), n=n, seed=1, sink="records")
    pred = simulate_identified(res, blh_rs.SweptSine.paper(), divergence_limit=np.inf)
    x = res.records["x"]
    ratio = np.linalg.norm(pred.x - x, axis=1) / np.linalg.norm(x, axis=1) / res.eps
    return dict(n=n, within_3_eps=float(np.mean(np.isfinite(ratio) & (ratio <= 3))), median=float(np.nanmedian(ratio)))


def test_identified_models_reproduce_their_samples_under_the_identification_load():
    e = self_prediction_errors()
    assert e["within_3_eps"] >= 0.9, e


def test_a_duffing_oscillator_is_identified_and_reproduced_to_1e_6():
    c = np.zeros((4, 2))
    c[1, 0], c[0, 1], c[3, 0] = blh_rs.K0, 0.2, 4000.0  # k x + c v + k3 x^3
    truth = simulate_identified(_surface(c), blh_rs.SweptSine.paper(), divergence_limit=np.inf)
    assert truth.ok.all()
    x, v, r = truth.x[0], truth.v[0], truth.r[0]
    fit = blh_rs.identify(x, v, r, order=(3, 1))
    assert fit.nmse < 1e-20
    for form in ("chebyshev", "physical"):
        again = simulate_identified(fit, blh_rs.SweptSine.paper(), form=form)
        assert np.max(np.abs(again.x[0] - x)) <= 1e-6 * np.max(np.abs(x)), form


def test_divergence_is_detected_and_timed():
    c = np.zeros((4, 2))
    c[1, 0], c[0, 1], c[3, 0] = blh_rs.K0, 0.1, -100.0 * blh_rs.K0  # softening beyond |x| = 0.1
    out = simulate_identified(_surface(c), blh_rs.Harmonic(3.0, 5.0), duration=20.0, divergence_limit=np.inf)
    assert out.status[0] == 2 and out.n_diverged == 1
    t = out.divergence_time[0]
    assert 0 < t < 20 and f"diverged at t = {t}" in out.messages[0]
    assert np.all(np.isnan(out.x[0]))  # never inf, never silently dropped
    limited = simulate_identified(_surface(c), blh_rs.Harmonic(3.0, 5.0), duration=20.0, divergence_limit=1.0)
    assert limited.divergence_time[0] <= t and "fitted half-range" in limited.messages[0]
    with pytest.raises(blh_rs.InvalidArgumentError, match="divergence_limit"):
        simulate_identified(_surface(c), blh_rs.Harmonic(3.0, 5.0), divergence_limit=0.5)


def test_random_loads_are_reproducible_and_documented_by_their_parameters():
    kt = blh_rs.KanaiTajimi(pga=3.0, seed=4)
    t = np.arange(0, 20, 0.005)
    ag = kt.force(t)
    assert np.max(np.abs(ag)) == pytest.approx(3.0, rel=1e-12)
    np.testing.assert_array_equal(ag, blh_rs.KanaiTajimi(pga=3.0, seed=4).force(t))
    assert not np.array_equal(ag, blh_rs.KanaiTajimi(pga=3.0, seed=4, realization=1).force(t))
    noise = blh_rs.BandLimitedNoise(std=2.0, omega_low=3.0, omega_high=12.0, n_components=400, seed=1)
    f = noise.force(np.arange(0, 2000, 0.013))
    assert np.var(f) == pytest.approx(4.0, rel=0.03)
    for load in (kt, noise):
        assert pickle.loads(pickle.dumps(load)) == load
    rec = blh_rs.simulate(load=blh_rs.BaseExcitation(kt, mass=1.0), duration=20.0)
    assert rec.summary.n_yield_events > 0
    with pytest.raises(blh_rs.InvalidArgumentError, match="omega_high"):
        blh_rs.BandLimitedNoise(std=1.0, omega_low=5.0, omega_high=2.0)


def test_coverage_and_ks_on_synthetic_data_with_known_answers():
    from scipy import stats

    rng = np.random.default_rng(0)
    t = np.linspace(0, 1, 50)
    truth = rng.normal(size=(20000, 50)) + np.sin(t)
    same = rng.normal(size=(20000, 50)) + np.sin(t)
    c = blh_rs.compare(truth, same)
    assert abs(c.coverage - 0.90) < 0.01 and c.ks_xrms < 0.02
    assert c.mean_error < 0.05 and c.std_error < 0.02
    assert blh_rs.compare(truth, truth).ks_xrms == 0.0
    # shifted by one standard deviation: coverage = Phi(1.645 - 1) - Phi(-1.645 - 1)
    shifted = same + 1.0
    expected = stats.norm.cdf(1.6449 - 1) - stats.norm.cdf(-1.6449 - 1)
    assert abs(blh_rs.compare(truth, shifted).coverage - expected) < 0.01
    # diverged (NaN) rows are counted: outside every band, excluded from the moments
    with_nan = same.copy()
    with_nan[:5000] = np.nan
    cn = blh_rs.compare(truth, with_nan)
    assert cn.divergent_fraction == 0.25 and cn.n_predicted == 15000
    assert abs(cn.coverage_survivors - 0.9) < 0.015
    assert cn.coverage == pytest.approx(0.75 * cn.coverage_survivors, rel=1e-12)
    assert cn.mean_error < 0.05
    # the same with the diverged models passed as a count
    assert blh_rs.compare(truth, same[5000:], n_diverged=5000).coverage == pytest.approx(cn.coverage, rel=1e-12)
    # KS distance of two known normals: sup |Phi(x) - Phi(x - d)| = 2 Phi(d / 2) - 1 for x_RMS?
    # (x_RMS of a constant history is |c|): two point clouds of constants
    a = np.full((4000, 3), 1.0) * rng.uniform(0, 1, (4000, 1))
    b = np.full((4000, 3), 1.0) * rng.uniform(0.5, 1.5, (4000, 1))
    assert abs(blh_rs.compare(a, b).ks_xrms - 0.5) < 0.03


def test_predict_runs_every_predictor_and_reports_metrics():
    noise = blh_rs.BandLimitedNoise(std=0.5, omega_low=4.0, omega_high=9.0, seed=2)
    pr = blh_rs.predict(blh_rs.paper_case(3), noise, n=120, duration=8.0, nisp_nodes=4)
    assert set(pr.comparisons) == set(blh_rs.prediction.PREDICTORS)
    for name, c in pr.comparisons.items():
        assert 0.0 <= c.coverage <= 1.0 and 0.0 <= c.ks_xrms <= 1.0, name
        assert np.isfinite(c.mean_error), name
    assert pr.comparisons["response_pce"].true_simulations == 4
    assert pr.comparisons["identified"].true_simulations == 120
    assert pr.comparisons["mean"].coverage < pr.comparisons["identified"].coverage


def test_predict_cli_writes_a_report(tmp_path, capsys):
    from blh_rs import cli

    out = tmp_path / "pred"
    assert (
        cli.main(
            [
                "predict",
                "--case",
                "3",
                "--load",
                "noise",
                "--n",
                "60",
                "--duration",
                "6",
                "--nisp-nodes",
                "4",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    for f in ("report.html", "report.md", "metrics.csv", "prediction.npz", "figures/bands.png", "figures/coverage.png"):
        assert (out / f).is_file(), f
    md = (out / "report.md").read_text()
    assert "coverage" in md and "Galerkin" in md
    with np.load(out / "prediction.npz") as z:
        assert z["truth"].shape[1] == 601 and set(f"predicted/{p}" for p in blh_rs.prediction.PREDICTORS) <= set(
            z.files
        )
    assert cli.main(["predict", "--case", "7", "--out", str(tmp_path / "x")]) == 2
    assert cli.main(["predict", "--load", "tsunami", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert all(line.startswith("blh-rs: error:") for line in err[-2:])


def test_one_realization_per_sample_on_request():
    quake = blh_rs.BaseExcitation(blh_rs.KanaiTajimi(pga=1.0, duration=6.0, seed=3), mass=1.0)
    shared = blh_rs.run_ensemble([blh_rs.BLHParams()] * 4, quake, duration=6.0, sink="records", fit=False)
    per = blh_rs.run_ensemble(
        [blh_rs.BLHParams()] * 4, quake, duration=6.0, sink="records", fit=False, realizations="per_sample"
    )
    x_shared, x_per = shared.records["x"], per.records["x"]
    assert all(np.array_equal(x_shared[0], x_shared[i]) for i in range(4))  # one realization for all
    assert not np.array_equal(x_per[1], x_per[2])  # realization i for sample i
    one = blh_rs.simulate(
        load=blh_rs.BaseExcitation(blh_rs.KanaiTajimi(pga=1.0, duration=6.0, seed=3, realization=2), mass=1.0),
        duration=6.0,
    )
    np.testing.assert_array_equal(x_per[2], one.x)
    # identified models see the realization their sample saw, also for a sub-range
    res = blh_rs.run_ensemble(blh_rs.paper_case(1), n=6, start=10, realizations="per_sample", load=quake, duration=6.0)
    assert res.ok.all()
    ident = blh_rs.run_ensemble(blh_rs.paper_case(1), n=6, start=10)
    pred = simulate_identified(ident, quake, duration=6.0, realizations="per_sample", divergence_limit=np.inf)
    fit12 = blh_rs.identify(
        *[blh_rs.simulate(blh_rs.BLHParams.from_array(ident.params[2])).__getattribute__(k) for k in "xvr"]
    )
    alone = simulate_identified(
        fit12,
        blh_rs.BaseExcitation(blh_rs.KanaiTajimi(pga=1.0, duration=6.0, seed=3, realization=12), mass=1.0),
        duration=6.0,
        divergence_limit=np.inf,
    )
    np.testing.assert_allclose(pred.x[2], alone.x[0], rtol=0, atol=1e-12)
    with pytest.raises(blh_rs.InvalidArgumentError, match="random load"):
        blh_rs.run_ensemble([blh_rs.BLHParams()], blh_rs.SweptSine.paper(), realizations="per_sample")


def test_coverage_of_a_zero_width_band_uses_the_stated_tolerance():
    """Before the first yield every sample of case 3 responds alike: the true band has zero
    width there, and a prediction exact to rounding is inside within band_tolerance."""
    rng = np.random.default_rng(1)
    spread = np.concatenate([np.zeros(50), np.ones(50)])  # no spread, then unit spread
    truth = 0.01 + rng.normal(size=(4000, 100)) * spread
    pred = truth[rng.permutation(4000)] * (1 + 1e-9)  # exact up to a tiny systematic offset
    strict = blh_rs.compare(truth, pred, band_tolerance=0.0)
    assert np.all(strict.coverage_t[:50] == 0.0)  # a miss by 1e-11
    c = blh_rs.compare(truth, pred)
    assert np.all(c.coverage_t[:50] == 1.0)
    assert abs(np.mean(c.coverage_t[50:]) - 0.90) < 0.01
    with pytest.raises(blh_rs.InvalidArgumentError, match="band_tolerance"):
        blh_rs.compare(truth, pred, band_tolerance=-1.0)
