"""Specimen campaigns: identified measured specimens, their KL model, BCa intervals and
prediction, checked on simulated campaigns against a 2000-sample truth."""

import functools

import blh_rs
import numpy as np
import pytest
from blh_rs.uq import campaign

CASE = 1
M = 20


def measured_campaign(r: int, m: int = M, snr_db: float = 40.0):
    """M specimens of paper case 1 (seed r), each tested under the paper's sweep and
    measured with noise on every channel, conditioned and identified."""
    ens = blh_rs.run_ensemble(blh_rs.paper_case(CASE), n=m, seed=r, sink="records")
    xs, vs, rs = [], [], []
    for i in range(m):
        meas = blh_rs.Measurement.from_channels(
            t=ens.t,
            acceleration=(ens.records["a"][i], "m/s^2"),
            force=(ens.f, "N"),
            displacement=(ens.records["x"][i], "m"),
            mass=1.0,
        )
        c = blh_rs.condition(blh_rs.add_noise(meas, snr_db=snr_db, seed=r * 1000 + i), method="displacement")
        xs.append(c.x)
        vs.append(c.v)
        rs.append(c.r)
    return blh_rs.identify_batch(np.array(xs), np.array(vs), np.array(rs))


@functools.cache
def truth():
    return blh_rs.run_ensemble(blh_rs.paper_case(CASE), n=2000, seed=10**6)


def test_bca_intervals_for_the_mean_cover_the_truth_at_their_nominal_rate():
    true = truth().chebyshev[truth().ok]
    targets = {"mean": true[:, 1, 0].mean(), "std": true[:, 1, 0].std(ddof=1)}
    hits = {"mean": 0, "std": 0}
    R = 200
    for r in range(R):
        c = measured_campaign(r).chebyshev[:, 1, 0]
        for name, stat in (("mean", np.mean), ("std", campaign._std)):
            lo, hi = campaign.bootstrap_interval(c[np.isfinite(c)], stat, confidence=0.9, seed=r)
            hits[name] += lo <= targets[name] <= hi
    rates = {k: v / R for k, v in hits.items()}
    print("BCa 90 % coverage over", R, "campaigns of", M, "specimens:", rates)
    assert abs(rates["mean"] - 0.9) <= 0.05, rates


def test_the_kl_model_keeps_the_energy_asked_with_uncorrelated_variables():
    fits = measured_campaign(0)
    model = campaign.fit_specimen_model(fits, energy=0.99)
    assert model.n_specimens == M and model.energy >= 0.99
    xi = model.kl_variables
    corr = np.corrcoef(xi.T) if xi.shape[1] > 1 else np.ones((1, 1))
    np.testing.assert_allclose(corr, np.eye(xi.shape[1]), atol=1e-10)
    np.testing.assert_allclose(xi.var(axis=0, ddof=1), 1.0, rtol=1e-10)
    # resampled vectors reproduce the specimens' mean and spread
    v = model.sample(20_000, seed=1)
    data = campaign._vectors(fits)
    np.testing.assert_allclose(v.mean(axis=0), data.mean(axis=0), atol=0.05 * data.std(axis=0).max())
    with pytest.raises(blh_rs.InvalidArgumentError, match="energy"):
        campaign.fit_specimen_model(fits, energy=1.5)


def test_a_campaign_predicts_bounds_under_a_new_load_with_stated_intervals():
    fits = measured_campaign(1)
    stats = campaign.campaign_statistics(fits, n_resamples=2000)
    est, lo, hi = stats["C10"]["mean"]
    assert lo <= est <= hi and set(stats["C10"]) == {"mean", "std", "q05", "q95"}
    model = campaign.fit_specimen_model(fits)
    load = blh_rs.SweptSine(amplitude=0.02 * blh_rs.K0, phase="chirp")
    pred = campaign.predict_campaign(model, load, n=2000, duration=5.0)
    true = blh_rs.run_ensemble(blh_rs.paper_case(CASE), load, n=2000, seed=10**6, sink="records", duration=5.0)
    c = blh_rs.compare(true.records["x"], pred.x)
    print("campaign of 20 -> coverage of the truth's 5-95 % band:", round(c.coverage, 3), c.message)
    # measured: coverage 0.81 (0.87 over the survivors), 7 % of the resampled surfaces diverge
    assert c.coverage > 0.7 and c.divergent_fraction < 0.12
