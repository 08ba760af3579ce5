"""Polynomial chaos: orthogonality, exact recovery, analytic moments, chaospy, NISP vs MC."""

import math

import blh_rs
import numpy as np
import pytest
from blh_rs import pce
from blh_rs import stats as stats_
from scipy import integrate, stats

A = -1.98  # standardized truncation bound at 1 % of the mean with CV 0.5


@pytest.mark.parametrize(
    "family, lo", [(pce.OrthogonalFamily.truncated_normal(A), A), (pce.OrthogonalFamily.hermite(), -np.inf)]
)
def test_orthogonality_under_its_own_measure(family, lo):
    z = stats.norm.sf(lo)
    deg = 6
    norms = family.norms(deg)

    # independent quadrature: 1500-point Gauss-Legendre on [max(lo, -12), 12] (the
    # standard-normal tail beyond 12 weighs 2e-33), not the 400-point Stieltjes rule
    t, w = np.polynomial.legendre.leggauss(1500)
    a, b = max(lo, -12.0), 12.0
    x = 0.5 * (b - a) * t + 0.5 * (b + a)
    w = 0.5 * (b - a) * w * stats.norm.pdf(x) / z
    v = family.evaluate(x, deg)
    gram = (v.T * w) @ v

    def inner(i, j):
        return gram[i, j]

    for i in range(deg + 1):
        for j in range(i, deg + 1):
            g = inner(i, j)
            if i == j:
                assert g == pytest.approx(norms[i], rel=1e-10)
            else:
                assert abs(g) <= 1e-10 * math.sqrt(norms[i] * norms[j])


def test_hermite_is_only_nearly_orthogonal_under_truncation():
    he = pce.OrthogonalFamily.hermite()
    x, w = pce.OrthogonalFamily.truncated_normal(A).gauss(20)
    v = he.evaluate(x, 3)
    g = (v.T * w) @ v
    assert abs(g[0, 1]) > 1e-3  # E[He_1] = mean of the truncated germ != 0


@pytest.mark.parametrize("n", [400, 2000])
def test_shipped_legendre_rules_are_scipys_and_exact(n):
    """The Gauss-Legendre rules the package ships (the discretization of the truncated
    normal and the orthogonality check) against scipy's, and their exactness for every
    Legendre polynomial of degree < 2n: the integral over [-1, 1] of P_k is 2 delta_k0."""
    from blh_rs.uq.pce import _legendre_rule
    from scipy.special import eval_legendre, roots_legendre

    t, w = _legendre_rule(n)
    t_ref, w_ref = roots_legendre(n)
    eps = np.finfo(float).eps
    assert t.shape == w.shape == (n,) and np.all(np.diff(t) > 0)
    np.testing.assert_allclose(t, t_ref, rtol=0, atol=2 * eps)
    np.testing.assert_allclose(w, w_ref, rtol=8 * eps, atol=0)
    for k in (0, 1, 2, 3, 10, 99, n - 1, n, 2 * n - 2, 2 * n - 1):
        assert np.sum(w * eval_legendre(k, t)) == pytest.approx(2.0 if k == 0 else 0.0, abs=1e-12)


@pytest.mark.parametrize(
    "lo, hi",
    [
        (-1.98, np.inf),
        (-np.inf, np.inf),
        (-np.inf, 0.7),
        (0.5, 3.0),
        (-3.0, -0.5),
        (-2.0, 2.0),
        (8.0, np.inf),
        (-40.0, -38.0),
    ],
)
def test_truncated_normal_draws_are_scipys(lo, hi):
    """The germ's sampler without scipy: the draws of scipy.stats.truncnorm.rvs from the
    same generator to rounding, in the body and the far tails. (At the top of a support
    that starts below zero scipy's formula loses digits and ours does not: the Rust tests
    check both against 40-digit values.)"""
    ours = pce._truncated_normal_ppf(np.random.default_rng(5).uniform(size=4000), lo, hi)
    theirs = stats.truncnorm.rvs(lo, hi, size=4000, random_state=np.random.default_rng(5))
    assert np.all(np.abs(ours - theirs) <= 1e-14 * np.maximum(np.abs(theirs), 1.0))
    assert np.all((ours >= lo) & (ours <= hi))
    assert np.all(np.diff(ours[np.argsort(np.random.default_rng(5).uniform(size=4000))]) >= 0.0)


def test_germ_draws_are_scipys():
    g = pce.germ(blh_rs.paper_case(4))
    rng = np.random.default_rng(3)
    theirs = np.column_stack(
        [stats.truncnorm.rvs(lo, hi, size=500, random_state=rng) for lo, hi in zip(g.lower, g.upper)]
    )
    np.testing.assert_allclose(g.sample(500, seed=3), theirs, rtol=1e-14, atol=1e-14)


def test_gauss_rule_integrates_to_degree_2n_minus_1():
    fam = pce.OrthogonalFamily.truncated_normal(A)
    x, w = fam.gauss(6)
    z = stats.norm.sf(A)
    for k in range(12):
        exact = integrate.quad(lambda t: t**k * stats.norm.pdf(t) / z, A, np.inf, epsrel=1e-13)[0]
        assert np.sum(w * x**k) == pytest.approx(exact, rel=1e-10, abs=1e-12)
    assert np.all(x > A)


def test_regression_recovers_an_exact_expansion():
    fams = (
        pce.OrthogonalFamily.truncated_normal(A),
        pce.OrthogonalFamily.hermite(),
        pce.OrthogonalFamily.truncated_normal(-1.0, 2.0),
    )
    basis = pce.ChaosBasis(fams, 3)
    rng = np.random.default_rng(0)
    c = rng.normal(size=basis.size)
    xi = np.column_stack([rng.uniform(A, 3, 400), rng.normal(size=400), rng.uniform(-1, 2, 400)])
    y = basis.evaluate(xi) @ c
    fit = pce.regress(xi, y, basis)
    np.testing.assert_allclose(fit.coefficients, c, atol=1e-10 * np.max(np.abs(c)))
    assert fit.loo_error < 1e-20


def test_analytic_moments_of_a_lognormal():
    # exp(xi), xi ~ N(0, 1): mean e^{1/2}, variance e^2 - e
    he = pce.OrthogonalFamily.hermite()
    basis = pce.ChaosBasis((he,), 14)
    x, w = he.gauss(21)
    psi = basis.evaluate(x)
    coef = (psi.T * w) @ np.exp(x) / basis.norms()
    p = pce.PolynomialChaos(basis, coef, "quadrature", 21)
    assert p.mean == pytest.approx(math.exp(0.5), rel=1e-12)
    assert p.variance == pytest.approx(math.e**2 - math.e, rel=1e-8)


def test_sobol_indices_of_an_additive_function():
    fam = pce.OrthogonalFamily.truncated_normal(A)
    basis = pce.ChaosBasis((fam, fam), 2)
    rng = np.random.default_rng(1)
    xi = stats.truncnorm.rvs(A, np.inf, size=(3000, 2), random_state=rng)
    f = pce.regress(xi, xi[:, 0] + 2 * xi[:, 1], basis)
    np.testing.assert_allclose(f.sobol_first(), [0.2, 0.8], atol=1e-10)
    np.testing.assert_allclose(f.sobol_total(), [0.2, 0.8], atol=1e-10)
    g = pce.regress(xi, xi[:, 0] * xi[:, 1], basis)
    assert np.all(g.sobol_total() > g.sobol_first())


def test_history_regression_equals_columnwise_scalar_regressions():
    case = blh_rs.paper_case(1)
    res = blh_rs.run_ensemble(case, n=300, sink="records")
    full = pce.from_ensemble(case, res, "x(t)", degree=4)
    for t in (50, 250, 500):
        g = pce.germ(case)
        one = pce.regress(g.from_params(res.params), res.records["x"][:, t], full.basis)
        np.testing.assert_allclose(full.coefficients[:, t], one.coefficients, rtol=1e-10, atol=1e-14)
    assert full.coefficients.shape == (5, 501)


def test_nisp_with_few_truncated_nodes_matches_monte_carlo():
    case = blh_rs.paper_case(1)
    mc = blh_rs.run_ensemble(case, n=2000, seed=0)
    for target in ("a10", "x_rms"):
        p, nodes = pce.nisp(case, target, degree=7, n_nodes=8)
        assert nodes.n == 8
        m = stats_.moments(pce.target_values(mc, target), mc.ok)
        assert abs(p.mean - m.mean) <= 3 * m.se_mean, (target, p.mean, m.mean, m.se_mean)
        assert abs(p.std - m.std) <= 3 * m.se_std, (target, p.std, m.std, m.se_std)


def test_gauss_hermite_nodes_outside_the_support_are_refused():
    with pytest.raises(blh_rs.InvalidArgumentError, match="outside its support"):
        pce.nisp(blh_rs.paper_case(2), "a10", degree=3, basis="hermite")


def test_projection_with_hermite_is_biased_under_truncation_but_not_with_the_exact_basis():
    case = blh_rs.paper_case(1)
    mc = blh_rs.run_ensemble(case, n=2000, seed=0)
    exact = pce.from_ensemble(case, mc, "a10", degree=3, method="projection", basis="truncated")
    herm = pce.from_ensemble(case, mc, "a10", degree=3, method="projection", basis="hermite")
    m = stats_.moments(mc.coefficient(1, 0), mc.ok)
    assert abs(exact.mean - m.mean) < 1e-10 * abs(m.mean)  # C_0 is the sample mean
    assert abs(herm.coefficients[0] - m.mean) < 1e-10 * abs(m.mean)  # so is Hermite's C_0
    # but the Hermite expansion's moments are taken under the measure that was sampled
    # (the truncated one), where its non-orthogonal terms do not vanish: the bias shows
    assert not herm.measure_matches and exact.measure_matches
    assert abs(herm.mean - m.mean) > 100 * abs(exact.mean - m.mean) + 1e-3 * abs(m.mean)
    with pytest.raises(blh_rs.InvalidArgumentError, match="orthogonal under the sampled measure"):
        herm.sobol_first()
    # the higher Hermite coefficients are contaminated by the non-orthogonality
    reg = pce.from_ensemble(case, mc, "a10", degree=3, method="regression", basis="truncated")
    assert abs(exact.coefficients[1] - reg.coefficients[1]) < abs(herm.coefficients[1] - reg.coefficients[1])


import chaospy  # noqa: E402  (a test-only dependency: the independent reference)


def test_same_data_same_hermite_basis_as_chaospy():
    rng = np.random.default_rng(3)
    # one germ, degree 5: coefficients term by term
    xi = rng.normal(size=500)
    y = np.sin(xi) + 0.3 * xi**2
    ours = pce.regress(xi, y, pce.ChaosBasis((pce.OrthogonalFamily.hermite(),), 5))
    dist = chaospy.Normal(0, 1)
    expansion = chaospy.expansion.stieltjes(5, dist)
    theirs = chaospy.fit_regression(expansion, xi[None, :], y)
    grid = np.linspace(-3, 3, 41)
    np.testing.assert_allclose(ours(grid), theirs(grid), atol=1e-8)
    _, coef_theirs = chaospy.fit_regression(expansion, xi[None, :], y, retall=1)
    np.testing.assert_allclose(ours.coefficients, np.asarray(coef_theirs).ravel(), atol=1e-8)
    assert ours.mean == pytest.approx(float(chaospy.E(theirs, dist)), abs=1e-8)
    assert ours.variance == pytest.approx(float(chaospy.Var(theirs, dist)), abs=1e-8)
    # three germs, total degree 3: values and moments
    xi3 = rng.normal(size=(800, 3))
    y3 = xi3[:, 0] * xi3[:, 1] + np.cos(xi3[:, 2]) + xi3[:, 0] ** 3
    ours3 = pce.regress(xi3, y3, pce.ChaosBasis((pce.OrthogonalFamily.hermite(),) * 3, 3))
    dist3 = chaospy.J(chaospy.Normal(0, 1), chaospy.Normal(0, 1), chaospy.Normal(0, 1))
    theirs3 = chaospy.fit_regression(chaospy.expansion.stieltjes(3, dist3), xi3.T, y3)
    pts = rng.normal(size=(50, 3))
    np.testing.assert_allclose(ours3(pts), theirs3(*pts.T), atol=1e-8)
    assert ours3.mean == pytest.approx(float(chaospy.E(theirs3, dist3)), abs=1e-8)
    assert ours3.variance == pytest.approx(float(chaospy.Var(theirs3, dist3)), abs=1e-8)


def test_failed_samples_are_left_out_of_the_regression():
    fam = pce.OrthogonalFamily.truncated_normal(A)
    basis = pce.ChaosBasis((fam,), 3)
    rng = np.random.default_rng(4)
    xi = stats.truncnorm.rvs(A, np.inf, size=300, random_state=rng)
    y = np.column_stack([xi**2, np.sin(xi)])
    bad = y.copy()
    bad[[5, 77]] = np.nan
    a = pce.regress(xi, bad, basis)
    b = pce.regress(np.delete(xi, [5, 77]), np.delete(y, [5, 77], axis=0), basis)
    np.testing.assert_array_equal(a.coefficients, b.coefficients)
    assert a.n_evaluations == 298
    np.testing.assert_allclose(
        pce.project(xi, bad, basis).coefficients,
        pce.project(np.delete(xi, [5, 77]), np.delete(y, [5, 77], axis=0), basis).coefficients,
    )


def test_the_kernel_density_estimate_is_scipys_to_rounding():
    rng = np.random.default_rng(3)
    for samples in (rng.standard_normal(5000), rng.gamma(2.0, size=20_000) ** 2, np.array([0.0, 1.0, 3.0])):
        grid = np.linspace(samples.min() - 1, samples.max() + 1, 77)
        ours = pce.gaussian_kde(samples, grid)
        np.testing.assert_allclose(ours, stats.gaussian_kde(samples)(grid), rtol=1e-12, atol=1e-14 * ours.max())


def test_the_kernel_density_estimate_is_the_same_for_any_thread_count_and_refuses_no_spread():
    samples = np.random.default_rng(4).standard_normal(3001)
    grid = np.linspace(-4, 4, 33)
    one = pce.gaussian_kde(samples, grid, n_threads=1)
    assert np.array_equal(one, pce.gaussian_kde(samples, grid, n_threads=2))
    # the estimate integrates to one (the kernel's tails past the grid are below 1e-4)
    assert abs(np.trapezoid(pce.gaussian_kde(samples, np.linspace(-8, 8, 4001)), dx=16 / 4000) - 1.0) < 1e-6
    for bad, match in ((samples[:1], "at least 2 values"), (np.full(9, 2.0), "standard deviation")):
        with pytest.raises(blh_rs.InvalidArgumentError, match=match):
            pce.gaussian_kde(bad, grid)
    with pytest.raises(blh_rs.InvalidArgumentError, match="grid"):
        pce.gaussian_kde(samples, [0.0, np.inf])
