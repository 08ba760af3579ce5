"""The restoring-force fit against numpy, closed forms and the paper."""

import json
import pickle
from importlib import resources

import blh_rs
import numpy as np
import numpy.polynomial.chebyshev as C
import pytest
from blh_rs import identify


def test_equals_numpy_chebvander2d_lstsq():
    rng = np.random.default_rng(5)
    x = rng.uniform(-0.03, 0.05, 400)
    v = rng.uniform(-0.2, 0.1, 400)
    r = rng.normal(size=400)
    for order in [(3, 3), (2, 4), (5, 1)]:
        fit = identify(x, v, r, order=order)
        u, w = fit.ranges.normalize(x, v)
        V = C.chebvander2d(u, w, order)
        c, *_ = np.linalg.lstsq(V, r, rcond=None)
        np.testing.assert_allclose(fit.chebyshev.ravel(), c, rtol=1e-10, atol=1e-10 * np.max(np.abs(c)))
        np.testing.assert_allclose(fit.predict(x, v), C.chebval2d(u, w, fit.chebyshev), atol=1e-12)
        rhat = V @ c
        np.testing.assert_allclose(fit.nmse, np.mean((r - rhat) ** 2) / np.var(r), rtol=1e-10)
        cov = fit.residual_variance * np.linalg.inv(V.T @ V)
        np.testing.assert_allclose(fit.covariance, cov, rtol=1e-8, atol=1e-12 * np.max(np.abs(cov)))
        assert fit.condition == pytest.approx(np.linalg.cond(V), rel=1e-8)


def test_three_forms_agree(reference_record):
    rec = reference_record
    fit = identify(rec.x, rec.v, rec.r)
    a = fit.predict(rec.x, rec.v, form="chebyshev")
    b = fit.predict(rec.x, rec.v, form="normalized")
    c = fit.predict(rec.x, rec.v, form="physical")
    scale = np.max(np.abs(rec.r))
    assert np.max(np.abs(a - b)) <= 1e-10 * scale
    assert np.max(np.abs(a - c)) <= 1e-10 * scale
    # the physical series evaluated by numpy's own polyval2d
    np.testing.assert_allclose(
        np.polynomial.polynomial.polyval2d(rec.x, rec.v, fit.power_series()), a, atol=1e-10 * scale
    )


def test_exact_surface_recovered():
    rng = np.random.default_rng(1)
    x, v = rng.uniform(-1, 2, 300), rng.uniform(-3, 1, 300)
    fit0 = identify(x, v, x + v, order=(3, 3))
    c = rng.normal(size=(4, 4))
    u, w = fit0.ranges.normalize(x, v)
    r = C.chebval2d(u, w, c)
    fit = identify(x, v, r)
    np.testing.assert_allclose(fit.chebyshev, c, atol=1e-10 * np.max(np.abs(c)))


def test_reference_case_against_the_paper(reference_record):
    ref = json.loads(resources.files("blh_rs").joinpath("data/paper_reference_case.json").read_text())
    rec = reference_record
    fit = identify(rec.x, rec.v, rec.r)
    assert np.max(np.abs(fit.chebyshev - np.array(ref["chebyshev_C"]))) <= 0.03
    assert abs(fit.eps - ref["eps"]) < 0.01
    assert 10 < fit.condition < 100


def test_paper_tables_2_and_3_are_consistent_except_the_sign_slip():
    ref = json.loads(resources.files("blh_rs").joinpath("data/paper_reference_case.json").read_text())
    c = np.array(ref["chebyshev_C"])
    # our Chebyshev -> normalized-power conversion applied to the paper's own C_ij
    fit = blh_rs.RestoringForceFit(
        basis="chebyshev",
        order=(3, 3),
        coefficients=c,
        ranges=blh_rs.NormalizationRanges(0, 1, 0, 1),
        rank=16,
        condition=1.0,
        singular_values=np.ones(16),
        covariance=np.eye(16),
        residual_variance=0.0,
        nmse=0.0,
        eps=0.0,
        n_points=0,
        min_norm=False,
    )
    a_norm = fit.power_series(normalized=True)
    # independent: numpy's cheb2poly along each axis
    t = np.array([np.pad(C.cheb2poly(np.eye(4)[i]), (0, 3 - i)) for i in range(4)])
    np.testing.assert_allclose(a_norm, t.T @ c @ t, atol=1e-12)
    printed = np.array(ref["normalized_power_series"])
    diff = np.abs(np.round(a_norm, 2) - printed)
    assert diff[2, 3] > 1.0 and np.round(a_norm[2, 3], 2) == -printed[2, 3]
    diff[2, 3] = 0
    assert np.max(diff) <= 0.011


def test_steady_harmonic_record_is_rank_deficient():
    t = np.linspace(0, 20, 1000)
    x, v = 0.02 * np.sin(2 * np.pi * t), 0.02 * 2 * np.pi * np.cos(2 * np.pi * t)
    r = 40 * x + 0.1 * v
    with pytest.raises(blh_rs.RankDeficientError, match=r"rank \d+ < 16") as info:
        identify(x, v, r)
    assert info.value.rank < 16 and info.value.n_coef == 16
    fit = identify(x, v, r, rank_deficient="min_norm")
    assert fit.min_norm and fit.rank == info.value.rank
    assert fit.nmse < 1e-12


@pytest.mark.parametrize("convert", [list, lambda a: (a * 1e6).astype(np.int64), lambda a: np.repeat(a, 2)[::2]])
def test_float_convertible_inputs_are_accepted(reference_record, convert):
    rec = reference_record
    fit = identify(convert(rec.x), convert(rec.v), convert(rec.r))
    assert fit.rank == 16


def test_results_are_picklable(reference_record):
    fit = identify(reference_record.x, reference_record.v, reference_record.r)
    for obj in (
        fit,
        blh_rs.BLHParams(k2=0.0),
        blh_rs.SweptSine.paper(),
        blh_rs.Harmonic(1.0, 2.0),
        blh_rs.SampledForce([0, 1, 2], [0, 1, 0]),
        blh_rs.paper_case(4),
        fit.ranges,
    ):
        back = pickle.loads(pickle.dumps(obj))
        if obj is fit:
            np.testing.assert_array_equal(back.chebyshev, fit.chebyshev)
        else:
            assert back == obj


def test_batch_fit_equals_single_fits_and_reports_bad_rows():
    res = blh_rs.run_ensemble(blh_rs.paper_case(4), n=40, seed=2, sink="records")
    x, v, r = res.records["x"], res.records["v"], res.records["r"]
    x = x.copy()
    x[7] = 0.0  # zero range: this row fails, the others go on
    batch = blh_rs.identify_batch(x, v, r, n_threads=2)
    assert list(np.flatnonzero(~batch.ok)) == [7] and "zero range of x" in batch.messages[7]
    assert np.all(np.isnan(batch.chebyshev[7]))
    for i in (0, 13, 39):
        single = identify(x[i], v[i], r[i])
        np.testing.assert_array_equal(batch.chebyshev[i], single.chebyshev)
        np.testing.assert_array_equal(batch.physical[i], single.power_series())
        assert batch.eps[i] == single.eps
    np.testing.assert_array_equal(batch.chebyshev[np.r_[0:7, 8:40]], res.chebyshev[np.r_[0:7, 8:40]])
    with pytest.raises(blh_rs.InvalidArgumentError, match="shape"):
        blh_rs.identify_batch(x, v[:, :-1], r)


def test_solver_is_reported_and_both_agree_with_numpy(reference_record):
    """The well-conditioned paper fit takes the normal equations; an ill-conditioned power
    basis falls back to the pivoted QR; both equal numpy's lstsq."""
    rec = reference_record
    for order, basis, method in (((3, 3), "chebyshev", "normal_equations"), ((7, 7), "power", "pivoted_qr")):
        fit = identify(rec.x, rec.v, rec.r, order=order, basis=basis)
        assert fit.method == method, (order, basis, fit.condition)
        u = (rec.x - fit.ranges.x_mid) / fit.ranges.x_half
        w = (rec.v - fit.ranges.v_mid) / fit.ranges.v_half
        a = np.polynomial.polynomial.polyvander2d(u, w, order) if basis == "power" else C.chebvander2d(u, w, order)
        ref = np.linalg.lstsq(a, rec.r, rcond=None)[0]
        np.testing.assert_allclose(a @ fit.coefficients.ravel(), a @ ref, rtol=0, atol=1e-9 * np.abs(rec.r).max())


@pytest.mark.parametrize("case", [1, 2, 3, 4])
def test_an_ensemble_estimates_the_condition_that_one_fit_computes_exactly(case):
    """Ensembles estimate each sample's condition number from the Cholesky factor: on every
    sample it lies between the exact value of identify() and sqrt(p) times it, and the
    coefficients are the same bits (both took the normal equations)."""
    res = blh_rs.run_ensemble(blh_rs.paper_case(case), n=300, seed=case, sink="records")
    p = res.chebyshev.shape[1] * res.chebyshev.shape[2]
    ratios = []
    for i in np.flatnonzero(res.ok):
        one = identify(res.records["x"][i], res.records["v"][i], res.records["r"][i])
        assert one.method == "normal_equations" and one.singular_values.size == p
        np.testing.assert_array_equal(res.chebyshev[i], one.chebyshev)
        ratios.append(res.condition[i] / one.condition)
        assert one.condition == pytest.approx(one.singular_values[0] / one.singular_values[-1], rel=1e-12)
    ratios = np.array(ratios)
    assert ratios.size > 250
    assert np.all(ratios >= 1 - 1e-9) and np.all(ratios <= np.sqrt(p) * (1 + 1e-9)), (ratios.min(), ratios.max())


def test_the_core_refuses_records_of_different_shapes_for_every_class():
    """The native batch fits check the shapes themselves (the Python functions do too):
    rows of different lengths are refused, never truncated to the shortest."""
    from blh_rs import _core
    from blh_rs.identification import LawFitOptions

    res = blh_rs.run_ensemble(blh_rs.paper_case(1), n=3, seed=0, sink="records", fit=False)
    x, v, r = (np.ascontiguousarray(res.records[q]) for q in ("x", "v", "r"))
    options = LawFitOptions(model="prandtl_ishlinskii", dt=0.01, thresholds=(0.01, 0.02))
    for bad, name in (((x, v[:, :-1].copy(), r), "v"), ((x, v, r[:2].copy()), "r")):
        with pytest.raises(blh_rs.InvalidArgumentError, match=f"invalid {name}.*differs from the shape"):
            _core.fit_law_batch(*bad, options, 1)
    # and the hold-out selections, which read the same records
    for bad, name in (((x, v[:, :-1].copy(), r), "v"), ((x, v, r[:2].copy()), "r")):
        with pytest.raises(blh_rs.InvalidArgumentError, match=f"invalid {name}.*differs from the shape"):
            _core.select_n_stops(*bad, 0.01, float(np.abs(x).max()), [4, 8], 0.25)
