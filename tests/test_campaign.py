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


def bca_coverage(n_campaigns: int = 200) -> dict:
    """How often the 90 % BCa intervals of M specimens' mean and standard deviation of C_10
    cover the 2000-sample truth, over n_campaigns simulated campaigns."""
    true = truth().chebyshev[truth().ok]
    targets = {"mean": true[:, 1, 0].mean(), "std": true[:, 1, 0].std(ddof=1)}
    hits = {"mean": 0, "std": 0}
    for r in range(n_campaigns):
        c = measured_campaign(r).chebyshev[:, 1, 0]
        for name, stat in (("mean", np.mean), ("std", campaign._std)):
            lo, hi = campaign.bootstrap_interval(c[np.isfinite(c)], stat, confidence=0.9, seed=r)
            hits[name] += lo <= targets[name] <= hi
    return {"campaigns": n_campaigns, "specimens": M, **{k: v / n_campaigns for k, v in hits.items()}}


def test_bca_intervals_for_the_mean_cover_the_truth_at_their_nominal_rate():
    rates = bca_coverage()
    print("BCa 90 % coverage:", rates)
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


def campaign_prediction() -> dict:
    """One campaign of 20 specimens predicting 2000 responses under the linear-chirp sweep,
    against the 2000 true BLH oscillators (and the statistics with their intervals)."""
    fits = measured_campaign(1)
    stats = campaign.campaign_statistics(fits, n_resamples=2000)
    model = campaign.fit_specimen_model(fits)
    load = blh_rs.SweptSine(amplitude=0.02 * blh_rs.K0, phase="chirp")
    pred = campaign.predict_campaign(model, load, n=2000, duration=5.0)
    true = blh_rs.run_ensemble(blh_rs.paper_case(CASE), load, n=2000, seed=10**6, sink="records", duration=5.0)
    c = blh_rs.compare(true.records["x"], pred.x)
    return dict(
        coverage=c.coverage,
        coverage_survivors=c.coverage_survivors,
        divergent_fraction=c.divergent_fraction,
        message=c.message,
        statistics=stats,
    )


def test_a_campaign_predicts_bounds_under_a_new_load_with_stated_intervals():
    p = campaign_prediction()
    est, lo, hi = p["statistics"]["C10"]["mean"]
    assert lo <= est <= hi and set(p["statistics"]["C10"]) == {"mean", "std", "q05", "q95"}
    print("campaign of 20 -> coverage of the truth's 5-95 % band:", round(p["coverage"], 3), p["message"])
    assert p["coverage"] > 0.7 and p["divergent_fraction"] < 0.12, p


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
    assert [(r["snr_db"], r["model"]) for r in st.ridge] == [(40.0, "chebyshev"), (20.0, "chebyshev")]
    with pytest.raises(blh_rs.InvalidArgumentError, match="models"):
        noise.noise_study(blh_rs.paper_case(1), models=("spring",))


def test_select_ridge_chooses_a_ridge_under_strong_noise_by_its_block_cv_score():
    from blh_rs.uq import noise

    ens = blh_rs.run_ensemble(blh_rs.paper_case(1), n=4, seed=0, sink="records")
    x, v, r = noise._measure(ens.records, ens.f, 0.01, 20.0, 1, 11)
    for i in range(4):
        sel = blh_rs.select_ridge(x[i], v[i], r[i])
        assert sel["ridge"] > 0 and min(sel["cv_nmse"]) == sel["cv_nmse"][sel["candidates"].index(sel["ridge"])]


def test_the_stop_weight_ridge_is_chosen_by_a_forward_hold_out():
    """On a noise-free record of a true Prandtl-Ishlinskii law the plain fit is exact, so the
    forward hold-out chooses no ridge; each score is the held-out nmse of a fit on the first
    75 % with that ridge, recomputed here from the law the fit returns."""
    truth = blh_rs.LawFit.from_parameters(
        "pi", [4.0, *(3.0 + 2.0 * k for k in range(8)), 0.02], thresholds=blh_rs.threshold_grid(8, 0.05)
    )
    rec = blh_rs.simulate_identified(truth, blh_rs.SweptSine(), duration=5.0, dt=0.01)
    x, v, r = rec.x[0], rec.v[0], rec.r[0]
    sel = blh_rs.select_ridge(x, v, r, model="pi", dt=0.01, thresholds=truth.thresholds)
    assert sel["ridge"] == 0.0 and sel["cv_nmse"][0] < 1e-10
    assert sel["cv_nmse"][-1] > 10 * sel["cv_nmse"][1]  # the ridge enters the held-out fit
    # stops by their own recursion (from rest), independent of the core: one clip of the
    # increment per monotone piece of the cubic Hermite interpolant of (x, v)
    stops = np.zeros((truth.thresholds.size, x.size))
    s, prev = np.zeros(truth.thresholds.size), x[0]
    for i in range(1, x.size):
        x0, v0, x1, v1 = x[i - 1], v[i - 1] * 0.01, x[i], v[i] * 0.01  # v in units of x per step
        # dx/ds of the Hermite cubic on s in [0, 1]
        turns = [q.real for q in np.roots([6 * x0 + 3 * v0 - 6 * x1 + 3 * v1, -6 * x0 - 4 * v0 + 6 * x1 - 2 * v1, v0])]
        for q in sorted(q for q in turns if 0 < q < 1):
            xq = (
                (2 * q**3 - 3 * q**2 + 1) * x0
                + (q**3 - 2 * q**2 + q) * v0
                + (-2 * q**3 + 3 * q**2) * x1
                + (q**3 - q**2) * v1
            )
            s, prev = np.clip(s + xq - prev, -truth.thresholds, truth.thresholds), xq
        s, prev = np.clip(s + x1 - prev, -truth.thresholds, truth.thresholds), x1
        stops[:, i] = s
    n_train = round(0.75 * x.size)
    for lam, score in zip(sel["candidates"], sel["cv_nmse"], strict=True):
        fit = blh_rs.identify(
            x[:n_train], v[:n_train], r[:n_train], model="pi", dt=0.01, thresholds=truth.thresholds, ridge=lam
        )
        a, w, c = fit.parameters[0], fit.parameters[1:-1], fit.parameters[-1]
        # the held-out part continues the memory the training part left
        rhat = (a * x + w @ stops + c * v)[n_train:]
        held = r[n_train:]
        assert score == pytest.approx(np.mean((held - rhat) ** 2) / np.var(held), rel=1e-6, abs=1e-14)


def test_the_noise_study_compares_ridge_and_plain_fits_of_both_linear_classes():
    from blh_rs.uq import noise

    st = noise.noise_study(
        blh_rs.paper_case(1), snr_db=(30.0,), n=60, nested=(6, 2), models=("chebyshev", "prandtl_ishlinskii")
    )
    rows = {r["model"]: r for r in st.ridge}
    assert set(rows) == {"chebyshev", "prandtl_ishlinskii"}
    for r in rows.values():
        assert r["ridge"] in blh_rs.RIDGE_CANDIDATES[r["model"]] and r["plain_rms_error"] > 0
        if r["ridge"] == 0:
            assert r["ridge_rms_error"] == r["plain_rms_error"]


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
