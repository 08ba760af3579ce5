"""Intrusive Galerkin projection against an exact solution and against sampling."""

import itertools

import blh_rs
import numpy as np
from blh_rs import galerkin, pce


def _linear_exact(m, c, k, f0, w, t):
    d = (k - m * w * w) ** 2 + (c * w) ** 2
    a = f0 * (k - m * w * w) / d
    b = -f0 * c * w / d
    wn = np.sqrt(k / m)
    z = c / (2 * np.sqrt(k * m))
    wd = wn * np.sqrt(1 - z * z)
    c1 = -b
    c2 = (z * wn * c1 - a * w) / wd
    return a * np.sin(w * t) + b * np.cos(w * t) + np.exp(-z * wn * t) * (c1 * np.cos(wd * t) + c2 * np.sin(wd * t))


def random_stiffness_errors(degrees=(1, 2, 3, 4, 5, 6)) -> dict:
    """Galerkin against the exact moments of a linear oscillator with random stiffness (CV
    0.1, three natural periods, harmonic load): the largest errors of the mean and of sigma,
    relative to their peaks, by degree."""
    k0, cv, c, f0, w = blh_rs.K0, 0.1, 0.3, 1.0, 1.3 * 2 * np.pi
    he = pce.OrthogonalFamily.hermite()
    # a_10(xi) = k0 (1 + cv xi), a_01 = c: an exact degree-1 expansion of the coefficients
    coef_basis = pce.ChaosBasis((he,), 1)
    coef = np.zeros((2, 4))
    coef[0, 2], coef[1, 2], coef[0, 1] = k0, cv * k0, c  # columns m * 2 + n for orders (1, 1)
    model = pce.PolynomialChaos(coef_basis, coef, "exact", 0)
    load = blh_rs.Harmonic(f0, w)
    t = np.arange(0, 301) * 0.01
    xg, wg = he.gauss(21)
    exact = np.array([_linear_exact(1.0, c, k0 * (1 + cv * x), f0, w, t) for x in xg])
    mean = wg @ exact
    std = np.sqrt(wg @ (exact - mean) ** 2)
    out = {"degrees": list(degrees), "mean_error": [], "std_error": []}
    for degree in degrees:
        g = galerkin.galerkin(model, (1, 1), load, degree=degree, duration=3.0, dt=0.01)
        out["mean_error"].append(float(np.max(np.abs(g.mean - mean)) / np.max(np.abs(mean))))
        out["std_error"].append(float(np.max(np.abs(g.std - std)) / np.max(std)))
    return out


def test_linear_oscillator_with_random_stiffness_converges_to_the_exact_moments():
    e = random_stiffness_errors()
    assert max(e["mean_error"]) < 0.05, e
    errors = e["std_error"]
    assert all(b < a for a, b in itertools.pairwise(errors)), errors
    assert errors[-1] < 2e-4, errors


def test_galerkin_agrees_with_sampling_the_same_random_polynomial_model():
    case = blh_rs.paper_case(3)
    ens = blh_rs.run_ensemble(case, n=600, seed=3)
    g = pce.germ(case)
    basis = pce.ChaosBasis(g.families("truncated"), 2)
    xi = g.from_params(ens.params)[ens.ok]
    coef = pce.regress(xi, ens.physical[ens.ok].reshape(-1, 16), basis, loo=False)
    load = blh_rs.SweptSine.paper()
    res = galerkin.galerkin(coef, (3, 3), load, degree=3, duration=3.0)
    # the same random model, sampled: evaluate the coefficient PCE at germ draws, simulate
    draws = g.sample(400, seed=1)
    phys = coef(draws)
    surfaces = np.ascontiguousarray(phys)
    ident = np.tile([0.0, 1.0, 0.0, 1.0], (400, 1))
    d = blh_rs._core.simulate_surfaces(
        coefficients=surfaces,
        ranges=ident,
        basis="power",
        order=(3, 3),
        mass=1.0,
        load=load,
        duration=3.0,
        dt=0.01,
        options=blh_rs.IntegratorOptions(),
        form="chebyshev",
        divergence_limit=float("inf"),
        n_threads=0,
    )
    x = d["x"]
    assert np.all(np.isfinite(x))
    mc_mean, mc_std = x.mean(axis=0), x.std(axis=0, ddof=1)
    assert np.max(np.abs(res.mean - mc_mean)) <= 0.05 * np.max(np.abs(mc_mean))
    assert np.max(np.abs(res.std - mc_std)) <= 0.15 * np.max(mc_std) + 1e-6
