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


def test_the_noise_study_separates_noise_from_parameter_spread():
    from blh_rs.uq import noise

    st = noise.noise_study(blh_rs.paper_case(1), snr_db=(float("inf"), 40.0, 20.0), n=300, nested=(60, 6))
    c10 = {r["snr_db"]: r for r in st.table("C10")}
    # noise-free: the measurement path reproduces the clean fit exactly
    assert c10[float("inf")]["bias"] == 0 and c10[float("inf")]["scatter"] == 0
    # the noise-induced scatter grows as the SNR falls, and the two designs agree on it
    assert 0 < c10[40.0]["scatter"] < c10[20.0]["scatter"]
    for s in (40.0, 20.0):
        assert c10[s]["noise_std"] == pytest.approx(c10[s]["scatter"], rel=0.3)
        # the parameter-induced spread does not depend on the noise
        assert c10[s]["parameter_std"] == pytest.approx(c10[float("inf")]["spread"], rel=0.25)
    eps = {r["snr_db"]: r for r in st.table("eps")}
    assert eps[40.0]["bias"] < eps[20.0]["bias"]  # noise raises the normalized error
    assert [r["snr_db"] for r in st.ridge] == [40.0, 20.0]
    with pytest.raises(blh_rs.InvalidArgumentError, match="models"):
        noise.noise_study(blh_rs.paper_case(1), models=("spring",))


def test_select_ridge_chooses_a_ridge_under_strong_noise_by_its_block_cv_score():
    from blh_rs.uq import noise

    ens = blh_rs.run_ensemble(blh_rs.paper_case(1), n=4, seed=0, sink="records")
    x, v, r = noise._measure(ens.records, ens.f, 0.01, 20.0, 1, 11)
    for i in range(4):
        sel = blh_rs.select_ridge(x[i], v[i], r[i])
        assert sel["ridge"] > 0 and min(sel["cv_nmse"]) == sel["cv_nmse"][sel["candidates"].index(sel["ridge"])]


def test_identify_command_writes_fits_statistics_and_report(tmp_path, capsys):
    import json

    from blh_rs import cli

    ens = blh_rs.run_ensemble(blh_rs.paper_case(1), n=5, seed=3, sink="records")
    files = []
    for i in range(5):
        m = blh_rs.Measurement.from_channels(
            t=ens.t,
            acceleration=(ens.records["a"][i], "m/s^2"),
            force=(ens.f, "N"),
            displacement=(ens.records["x"][i], "m"),
            mass=1.0,
        )
        path = tmp_path / f"specimen{i}.csv"
        blh_rs.measurement.write_csv(blh_rs.add_noise(m, snr_db=40, seed=i), path)
        files.append(str(path))
    out = tmp_path / "out"
    argv = ["identify", *files, "--mass", "1", "--method", "displacement", "--out", str(out), "--quiet"]
    assert cli.main(argv) == 0, capsys.readouterr().err
    stats = json.loads((out / "statistics.json").read_text())
    assert stats["specimens"] == 5 and stats["conditioning"]["method"] == "displacement"
    est, lo, hi = stats["coefficients"]["C10"]["mean"]
    assert lo <= est <= hi
    fit = blh_rs.load_model(out / "fits" / "specimen0.json")
    assert fit.eps == pytest.approx(stats["eps"][0])
    assert "BCa" in (out / "report.md").read_text()
    # a bad file is one line and exit 2, and nothing is written
    bad = tmp_path / "bad.csv"
    bad.write_text("t [s],acceleration [g]\n0,x\n")
    assert cli.main(["identify", str(bad), "--out", str(tmp_path / "o2"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "bad.csv, line 2" in err and len(err.splitlines()) == 1 and not (tmp_path / "o2").exists()
