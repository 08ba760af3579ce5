"""Model classes with memory (docs/theory/memory.md): identification recovers known laws,
the laws integrate like an independent solver, batches are deterministic, and bad input is
refused with typed errors naming the argument."""

import blh_rs
import numpy as np
import pytest
from blh_rs import K0, InvalidArgumentError, LawFit, identify, identify_batch, simulate_identified
from scipy.integrate import solve_ivp

REFERENCE = blh_rs.BLHParams()
BW_NOMINAL = [K0, 0.1, 1250.0, 1250.0, 2.0, 0.01]  # the BLH-equivalent Bouc-Wen law


@pytest.fixture(scope="module")
def reference():
    return blh_rs.simulate()


def bouc_wen_record(substeps=8, duration=5.0, dt=0.01, load=None):
    law = LawFit.from_parameters("bouc_wen", BW_NOMINAL)
    load = blh_rs.SweptSine.paper() if load is None else load
    opts = blh_rs.IntegratorOptions(substeps=substeps)
    return simulate_identified(law, load, duration=duration, dt=dt, options=opts)


def test_parametric_blh_recovers_the_reference_element(reference):
    fit = identify(reference.x, reference.v, reference.r, model="blh", dt=0.01)
    assert fit.ok and not fit.censored
    assert fit.nmse <= 1e-6
    for name in ("yield_displacement", "k1", "k2"):
        want = getattr(REFERENCE, name)
        assert fit.parameter(name) == pytest.approx(want, rel=1e-3), name
    assert np.all(np.isfinite(fit.standard_errors)) and np.all(fit.standard_errors >= 0)


def test_prandtl_ishlinskii_16_stops_on_the_reference_record(reference):
    fit = identify(reference.x, reference.v, reference.r, model="pi", dt=0.01, n_stops=16)
    assert fit.model == "prandtl_ishlinskii" and fit.ok
    assert fit.eps <= 0.01
    weights = fit.parameters[1:-1]
    assert np.all(weights >= 0) and fit.parameter("a") > 0 and fit.parameter("c") > 0
    np.testing.assert_allclose(fit.thresholds, np.max(np.abs(reference.x)) * np.arange(1, 17) / 16)
    # more stops, a closer fit (the paper's surface leaves eps = 0.088)
    eps = [identify(reference.x, reference.v, reference.r, model="pi", dt=0.01, n_stops=k).eps for k in (8, 16, 32)]
    assert eps[2] < eps[1] < 0.088


def ultimate_z(parameters) -> float:
    """The Bouc-Wen z's bound (1 / (beta + gamma))^(1/n) of [k, alpha, beta, gamma, n, c]."""
    return (1.0 / (parameters[2] + parameters[3])) ** (1.0 / parameters[4])


def bouc_wen_recovery() -> dict:
    """The Bouc-Wen class identified on the BLH-equivalent Bouc-Wen truth under the paper's
    sweep: its nmse and the relative errors of k, alpha, n and the ultimate z."""
    rec = bouc_wen_record()
    fit = identify(rec.x[0], rec.v[0], rec.r[0], model="bouc_wen", dt=0.01)
    got, want = fit.parameters, np.array(BW_NOMINAL)
    errors = {name: abs(got[i] / want[i] - 1) for name, i in (("k", 0), ("alpha", 1), ("n", 4))}
    errors["ultimate_z"] = abs(ultimate_z(got) / ultimate_z(want) - 1)
    errors = {k: float(v) for k, v in errors.items()}
    return dict(
        ok=fit.ok, message=fit.message, nmse=fit.nmse, relative_errors=errors, max_relative_error=max(errors.values())
    )


def test_bouc_wen_truth_identified_by_the_bouc_wen_class():
    assert bouc_wen_record().ok.all()
    r = bouc_wen_recovery()
    assert r["ok"], r["message"]
    assert r["nmse"] <= 1e-6
    assert max(r["relative_errors"].values()) <= 1e-4, r


def stop_grid_placement(reference) -> dict:
    """Prandtl-Ishlinskii with 16 stops on the reference record: eps with the thresholds on
    the grid k X / K (X = max |x|) and on its cell midpoints (k - 1/2) X / K."""
    big_x = np.max(np.abs(reference.x))
    eps = {}
    for name, rho in (("grid", np.arange(1, 17) / 16), ("midpoints", (np.arange(1, 17) - 0.5) / 16)):
        fit = identify(reference.x, reference.v, reference.r, model="pi", dt=0.01, thresholds=big_x * rho)
        eps[name] = float(fit.eps)
    return eps


def test_the_pi_fit_of_a_bilinear_truth_depends_on_where_the_thresholds_fall(reference):
    eps = stop_grid_placement(reference)
    # the reference x_y = 0.02 lies near a grid threshold, far from the midpoints
    assert eps["grid"] < 0.5 * eps["midpoints"] < 0.088, eps


def test_bouc_wen_integration_against_solve_ivp():
    """The swept-sine Bouc-Wen response against DOP853 at rtol 1e-12, and the observed
    order of the event-locating RK4 (v = 0 and z = 0 are events)."""
    k, alpha, beta, gamma, n, c = BW_NOMINAL
    f0, wl, wu, ts = 0.02 * K0, 0.9 * 2 * np.pi, 1.1 * 2 * np.pi, 10.0

    def rhs(t, y):
        x, v, z = y
        force = f0 * np.sin((wl + (wu - wl) * t / ts) * t)
        r = alpha * k * x + (1 - alpha) * k * z + c * v
        dz = v - beta * abs(v) * abs(z) ** (n - 1) * z - gamma * v * abs(z) ** n
        return [v, force - r, dz]

    t = np.arange(501) * 0.01
    ref = solve_ivp(rhs, (0, 5.0), [0, 0, 0], method="DOP853", t_eval=t, rtol=1e-12, atol=1e-15, max_step=0.005)
    scale = np.max(np.abs(ref.y[0]))
    errors = {}
    for s in (4, 8, 16):
        x = bouc_wen_record(substeps=s).x[0]
        errors[s] = np.max(np.abs(x - ref.y[0])) / scale
    assert errors[16] <= 1e-8, errors
    order = np.log2(errors[4] / errors[8])
    assert order >= 3.9, (order, errors)


def test_batches_are_bit_identical_for_any_thread_count():
    ens = blh_rs.run_ensemble(blh_rs.paper_case(4), n=24, seed=3, sink="records")
    rec = ens.records
    for model in ("blh", "pi", "bouc_wen"):
        one = identify_batch(rec["x"], rec["v"], rec["r"], model=model, dt=0.01, n_threads=1)
        two = identify_batch(rec["x"], rec["v"], rec["r"], model=model, dt=0.01, n_threads=2)
        np.testing.assert_array_equal(one.parameters, two.parameters)
        np.testing.assert_array_equal(one.nmse, two.nmse)
        assert list(one.status) == list(two.status)
    # a batch row is the lone fit of that record, on the batch's shared grid
    pi = identify_batch(rec["x"], rec["v"], rec["r"], model="pi", dt=0.01, n_threads=2)
    lone = identify(rec["x"][5], rec["v"][5], rec["r"][5], model="pi", dt=0.01, thresholds=pi.thresholds)
    np.testing.assert_array_equal(pi.parameters[5], lone.parameters)
    np.testing.assert_allclose(pi.thresholds[-1], np.max(np.abs(rec["x"])))


def test_identified_models_with_memory_predict_under_an_earthquake():
    """Identified under the 5 s sweep, driven by a 20 s Kanai-Tajimi base acceleration,
    each model follows its own true (case 3) sample: the parametric BLH exactly, PI with 32
    stops and Bouc-Wen closely, where the Chebyshev surfaces drift or diverge."""
    ens = blh_rs.run_ensemble(blh_rs.paper_case(3), n=40, seed=1, sink="records")
    rec = ens.records
    quake = blh_rs.BaseExcitation(blh_rs.KanaiTajimi(pga=1.0, duration=20.0, seed=7))
    truth = np.array(
        [blh_rs.simulate(blh_rs.BLHParams.from_array(p), quake, duration=20.0, dt=0.01).x for p in ens.params]
    )

    def median_error(model, **kwargs):
        fits = identify_batch(rec["x"], rec["v"], rec["r"], model=model, dt=0.01, **kwargs)
        assert fits.ok.all()
        pred = simulate_identified(fits, quake, duration=20.0, dt=0.01)
        assert pred.ok.all()
        assert np.all(pred.peak_x >= np.max(np.abs(pred.x), axis=1) - 1e-15)
        return np.median(np.linalg.norm(pred.x - truth, axis=1) / np.linalg.norm(truth, axis=1))

    assert median_error("blh") <= 1e-4
    assert median_error("pi", n_stops=32) <= 0.1
    assert median_error("bouc_wen") <= 0.1


def test_engineering_quantities_of_a_driven_law():
    rec = bouc_wen_record()
    np.testing.assert_allclose(rec.residual_x, rec.x[:, -1])
    assert rec.hysteretic_energy[0] > 0
    assert rec.peak_x[0] >= np.max(np.abs(rec.x[0]))


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"model": "spline", "dt": 0.01}, "model"),
        ({"model": 3, "dt": 0.01}, "model"),
        ({"model": "blh"}, "dt"),
        ({"model": "pi", "dt": 0.01, "n_stops": 0}, "n_stops"),
        ({"model": "pi", "dt": 0.01, "thresholds": [0.02, 0.01]}, "thresholds"),
        ({"model": "pi", "dt": 0.01, "thresholds": [-0.01, 0.01]}, "thresholds"),
        ({"model": "blh", "dt": -0.01}, "dt"),
        ({"model": "blh", "dt": 0.01, "options": {"grid": 4}}, "options"),
        ({"model": "blh", "dt": 0.01, "options": {"grid_points": 2}}, "grid_points"),
        ({"model": "bouc_wen", "dt": 0.01, "options": {"max_evaluations": 3}}, "max_evaluations"),
    ],
)
def test_bad_input_names_the_argument(reference, kwargs, name):
    with pytest.raises(InvalidArgumentError, match=name):
        identify(reference.x, reference.v, reference.r, **kwargs)


def test_a_record_too_short_for_the_class():
    with pytest.raises(blh_rs.IdentificationError, match="too few points"):
        identify(np.linspace(0, 1, 20), np.ones(20), np.linspace(0, 1, 20), model="pi", dt=0.01, n_stops=16)


def test_invalid_law_parameters_are_refused_when_driven():
    bad = LawFit.from_parameters("bouc_wen", [K0, 0.1, 1.0, 2.0, 2.0, 0.01])  # |gamma| > beta
    with pytest.raises(InvalidArgumentError, match="gamma"):
        simulate_identified(bad, blh_rs.SweptSine.paper())
    with pytest.raises(InvalidArgumentError, match="parameters"):
        LawFit.from_parameters("blh", [0.02, 1.0])
    with pytest.raises(InvalidArgumentError, match="weights"):
        simulate_identified(LawFit.from_parameters("pi", [1.0, -2.0, 0.1], thresholds=[0.01]), blh_rs.SweptSine.paper())


def test_a_search_that_does_not_converge_says_so(reference):
    fit = identify(reference.x, reference.v, reference.r, model="bouc_wen", dt=0.01, options={"max_evaluations": 10})
    assert fit.status == 4 and not fit.ok
    assert "did not meet its tolerance" in fit.message


def test_hold_out_selection_of_the_stop_count(reference):
    sel = blh_rs.select_n_stops(reference.x, reference.v, reference.r, dt=0.01, candidates=(4, 16, 64))
    assert sel["candidates"] == [4, 16, 64]
    assert sel["holdout_nmse"][2] < sel["holdout_nmse"][0]
    fit = identify(reference.x, reference.v, reference.r, model="pi", dt=0.01, n_stops="cv")
    assert fit.selection["n_stops"] == len(fit.thresholds) == len(fit.parameters) - 2
    with pytest.raises(InvalidArgumentError, match="n_stops"):
        identify(reference.x, reference.v, reference.r, model="pi", dt=0.01, n_stops="best")
    with pytest.raises(InvalidArgumentError, match="holdout_fraction"):
        blh_rs.select_n_stops(reference.x, reference.v, reference.r, dt=0.01, holdout_fraction=0.95)


def test_predict_compares_the_classes_side_by_side():
    quake = blh_rs.BaseExcitation(blh_rs.KanaiTajimi(pga=1.0, duration=10.0, seed=2))
    pr = blh_rs.predict(
        blh_rs.paper_case(3), quake, n=60, duration=10.0, predictors=("identified",), models=("blh", "pi"), n_stops=32
    )
    assert set(pr.comparisons) == {"identified", "blh", "prandtl_ishlinskii"}
    exact = pr.comparisons["blh"]
    assert exact.mean_error < 1e-4 and exact.divergent_fraction == 0.0
    for c in pr.comparisons.values():
        assert set(c.quantities) == set(blh_rs.prediction.QUANTITIES)
    assert exact.quantities["peak_x"][0] < 1e-4 and exact.quantities["residual_x"][0] < 1e-3
    assert set(pr.loops) == {"truth", "identified", "blh", "prandtl_ishlinskii"}
    with pytest.raises(InvalidArgumentError, match="models"):
        blh_rs.predict(blh_rs.paper_case(3), quake, n=10, models=("chebyshev",))


@pytest.mark.parametrize("model", ["chebyshev", "blh", "pi", "bouc_wen"])
def test_model_file_round_trips_bit_for_bit(reference, tmp_path, model):
    import json

    kwargs = {} if model == "chebyshev" else {"dt": 0.01}
    fit = identify(reference.x, reference.v, reference.r, model=model, **kwargs)
    path = blh_rs.save_model(fit, tmp_path / "m.json", provenance={"specimen": "reference"})
    back = blh_rs.load_model(path)
    doc = json.loads(open(path).read())
    assert doc["format"] == "blh-rs-model" and doc["version"] == 1
    assert doc["provenance"]["specimen"] == "reference" and doc["provenance"]["blh_rs"] == blh_rs.__version__
    quake = blh_rs.BaseExcitation(blh_rs.KanaiTajimi(pga=1.0, duration=5.0, seed=1))
    if model == "chebyshev":
        np.testing.assert_array_equal(back.coefficients, fit.coefficients)
        assert back.ranges == fit.ranges
    else:
        np.testing.assert_array_equal(back.parameters, fit.parameters)
        np.testing.assert_array_equal(back.thresholds, fit.thresholds)
        assert doc["units"][fit.parameter_names[-1]] == "N s/m"
    a = simulate_identified(fit, quake, duration=5.0)
    b = simulate_identified(back, quake, duration=5.0)
    np.testing.assert_array_equal(a.x, b.x)


def test_unreadable_model_files_raise_one_error_naming_the_file(reference, tmp_path):
    fit = identify(reference.x, reference.v, reference.r, model="blh", dt=0.01)
    good = blh_rs.save_model(fit, tmp_path / "good.json")
    text = open(good).read()
    cases = {
        "missing.json": None,
        "empty.json": "",
        "truncated.json": text[: len(text) // 2],
        "bytes.json": b"\x00\xff\x13garbage",
        "foreign.json": '{"hello": 1}',
        "newer.json": text.replace('"version": 1', '"version": 99'),
        "no_mass.json": text.replace('"mass"', '"massless"'),
        "bad_value.json": text.replace('"k1": ', '"k1": "stiff", "x": '),
    }
    for name, content in cases.items():
        path = tmp_path / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        elif content is not None:
            path.write_text(content)
        with pytest.raises(blh_rs.ModelFileError) as info:
            blh_rs.load_model(path)
        assert str(path) in str(info.value) and info.value.path == str(path), name


def test_bouc_wen_truth_ensembles_run_through_the_pipeline():
    """The same draws as the BLH case, each simulated as its BLH-equivalent Bouc-Wen law:
    fitted, summarized and identified by every class; k2 > k1 has no equivalent."""
    ens = blh_rs.run_ensemble(blh_rs.paper_case(2), n=30, seed=0, truth="bouc_wen", sink="records")
    blh_ens = blh_rs.run_ensemble(blh_rs.paper_case(2), n=30, seed=0, fit=False)
    np.testing.assert_array_equal(ens.params, blh_ens.params)
    no_equivalent = ens.params[:, 3] > ens.params[:, 2]
    assert np.all(ens.status[no_equivalent] == 1) and np.all(ens.status[~no_equivalent] == 0)
    ok = ens.ok
    # sample 0 is the Bouc-Wen law of its draw, bit for bit
    i = int(np.flatnonzero(ok)[0])
    _, xy, k1, k2, c1, _ = ens.params[i]
    law = LawFit.from_parameters("bouc_wen", [k1, k2 / k1, 0.5 / xy**2, 0.5 / xy**2, 2.0, c1])
    np.testing.assert_array_equal(simulate_identified(law, blh_rs.SweptSine.paper()).x[0], ens.records["x"][i])
    assert np.all(ens.eps[ok] > 0) and np.all(np.isnan(ens.eps[~ok]))
    np.testing.assert_allclose(ens.summaries["x_rms"][ok], np.sqrt(np.mean(ens.records["x"][ok] ** 2, axis=1)))
    fits = identify_batch(ens.records["x"][ok], ens.records["v"][ok], ens.records["r"][ok], model="bouc_wen", dt=0.01)
    assert np.median(fits.nmse) < 1e-6
    with pytest.raises(InvalidArgumentError, match="truth"):
        blh_rs.run_ensemble(blh_rs.paper_case(2), n=4, truth="steel01")


def test_law_coordinates_keep_the_constraints():
    from blh_rs.uq.prediction import _law_coordinates

    rng = np.random.default_rng(0)
    bw = np.column_stack(
        [
            rng.uniform(10, 50, 40),
            rng.uniform(0, 1, 40),
            rng.uniform(500, 2000, 40),
            rng.uniform(-400, 400, 40),
            rng.uniform(1, 4, 40),
            rng.uniform(0, 0.1, 40),
        ]
    )
    theta, back = _law_coordinates("bouc_wen", bw)
    np.testing.assert_allclose(back(theta), bw, rtol=1e-6, atol=1e-9)
    wild = back(theta + rng.normal(scale=5.0, size=theta.shape))  # far outside the data
    k, alpha, beta, gamma, n, c = wild.T
    assert np.all(k > 0) and np.all((alpha >= 0) & (alpha <= 1)) and np.all(beta >= np.abs(gamma))
    assert np.all(n >= 1) and np.all(c >= 0)
    w = np.abs(rng.normal(size=(40, 18)))
    w[:, 3] = 0.0  # a stop weight at its bound
    theta, back = _law_coordinates("prandtl_ishlinskii", w)
    assert np.all(np.isfinite(theta))
    np.testing.assert_allclose(back(theta), w, atol=1e-12)
    assert np.all(back(theta - 50.0) >= 0)


@pytest.mark.parametrize("method", ["regression", "projection", "nisp"])
def test_resampled_pce_of_a_class_parameter_vector_predicts_bounds(method):
    quake = blh_rs.BaseExcitation(blh_rs.KanaiTajimi(pga=1.0, duration=10.0, seed=2))
    pr = blh_rs.predict(
        blh_rs.paper_case(3),
        quake,
        n=80,
        duration=10.0,
        predictors=("pce",),
        models=("blh",),
        galerkin=False,
        law_pce=method,
    )
    c = pr.comparisons["blh_pce"]
    assert c.divergent_fraction == 0.0
    # a smooth function of one germ: its PCE resamples the ensemble closely, up to the
    # Monte Carlo noise of 80 samples on each side (regression: sigma error 0.28 at n = 80,
    # 0.14 at 300); projection is the noisiest of the three routes
    assert c.mean_error < 0.05 and c.std_error < 0.5
    assert 0.75 <= c.coverage <= 0.99
    with pytest.raises(InvalidArgumentError, match="law_pce"):
        blh_rs.predict(blh_rs.paper_case(3), quake, n=10, models=("blh",), law_pce="galerkin")


def test_diverged_and_extrapolated_are_two_flags(reference):
    """A law driven beyond the amplitude it was identified on is kept and flagged as
    extrapolated, with the time; it has not diverged."""
    fit = identify(reference.x, reference.v, reference.r, model="pi", dt=0.01, n_stops=16)
    small = simulate_identified(fit, blh_rs.SweptSine.paper(), duration=5.0)
    assert small.ok.all() and not small.extrapolated.any() and np.isnan(small.extrapolation_time).all()
    strong = blh_rs.BaseExcitation(blh_rs.KanaiTajimi(pga=6.0, duration=10.0, seed=3))
    big = simulate_identified(fit, strong, duration=10.0)
    assert big.ok.all() and big.extrapolated.all()
    x_lo, x_hi, v_lo, v_hi = fit.identified_range
    px, pv = 0.05 * 0.5 * (x_hi - x_lo), 0.05 * 0.5 * (v_hi - v_lo)  # the default margin
    i = int(np.rint(big.extrapolation_time[0] / 0.01))
    x, v = big.x[0], big.v[0]
    outside = (x < x_lo - px) | (x > x_hi + px) | (v < v_lo - pv) | (v > v_hi + pv)
    assert outside[i] and not outside[:i].any()
    # surfaces get the same flag against their fitted ranges
    cheb = identify(reference.x, reference.v, reference.r)
    stronger_sweep = blh_rs.SweptSine(amplitude=1.2 * 0.02 * K0, phase="paper")
    out = simulate_identified(cheb, stronger_sweep, duration=5.0, divergence_limit=np.inf)
    assert out.ok.all() and out.extrapolated.all() and out.extrapolation_time[0] > 0


def test_run_ensemble_identifies_a_class_with_memory():
    ens = blh_rs.run_ensemble(blh_rs.paper_case(4), n=24, seed=5, model="blh")
    assert ens.records is None and ens.law_fits.model == "blh"
    fits = ens.law_fits
    good = fits.ok & ~fits.censored
    assert good.sum() >= 20
    # each sample's own element, recovered from its record (the bounded solve keeps k1 >= k2)
    truth = ens.params[good][:, 1:]
    keep = truth[:, 1] >= truth[:, 2]
    np.testing.assert_allclose(fits.parameters[good][keep][:, :3], truth[keep][:, :3], rtol=2e-3)
    pi = blh_rs.run_ensemble(blh_rs.paper_case(3), n=8, seed=5, model="pi", n_stops=16, sink="records")
    assert pi.law_fits.parameters.shape == (8, 18) and pi.records is not None


def test_hold_out_selection_of_the_chebyshev_order(reference):
    sel = blh_rs.select_order(reference.x, reference.v, reference.r)
    scores = dict(zip(sel["candidates"], sel["holdout_nmse"]))
    assert scores[(3, 3)] < scores[(1, 1)]
    best = min(scores.values())
    assert scores[sel["order"]] <= 1.1 * best
    fit = identify(reference.x, reference.v, reference.r, order="cv")
    assert fit.order == sel["order"] and fit.selection == sel
    with pytest.raises(InvalidArgumentError, match="order"):
        identify(reference.x, reference.v, reference.r, order="best")


def test_samples_without_a_bouc_wen_equivalent_are_left_out_not_diverged():
    quake = blh_rs.BaseExcitation(blh_rs.KanaiTajimi(pga=1.0, duration=5.0, seed=2))
    pr = blh_rs.predict(
        blh_rs.paper_case(2),
        quake,
        n=60,
        duration=5.0,
        predictors=("identified",),
        models=("bouc_wen",),
        truth="bouc_wen",
        galerkin=False,
    )
    ens = blh_rs.run_ensemble(blh_rs.paper_case(2), n=60, truth="bouc_wen", fit=False)
    assert np.any(ens.status == 1)  # k2 > k1 somewhere in case 2 (random k1)
    c = pr.comparisons["bouc_wen"]
    assert c.divergent_fraction == 0.0 and c.n_predicted == int(np.sum(ens.status == 0))
    assert c.mean_error < 1e-3
