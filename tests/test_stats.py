"""The ensemble statistics behind the figures, against scipy.stats."""

import numpy as np
import pytest
from blh_rs.exceptions import InvalidArgumentError
from blh_rs.uq import stats
from scipy import stats as scipy_stats


@pytest.mark.parametrize("n", [2, 3, 10, 2000, 2001])
def test_normal_probability_is_scipys_probplot(n):
    x = np.random.default_rng(n).lognormal(size=n)
    (osm, osr), (slope, intercept, r) = scipy_stats.probplot(x, dist="norm")
    ours, ordered, line = stats.normal_probability(x)
    # the quantiles are the Rust core's, scipy.special.ndtri's to rounding
    assert np.all(np.abs(ours - osm) <= 1e-15 * np.maximum(np.abs(osm), 1.0)) and np.array_equal(ordered, osr)
    np.testing.assert_allclose(line, (slope, intercept, r), rtol=1e-13)


def test_normal_probability_excludes_samples_not_ok_and_flags_constant_values():
    x = np.array([3.0, np.nan, 1.0, 2.0, 10.0])
    ok = np.array([True, True, True, True, False])
    osm, osr, (_, _, r) = stats.normal_probability(x, ok)
    assert osr.tolist() == [1.0, 2.0, 3.0] and osm.shape == (3,) and r == pytest.approx(1.0)
    # all values equal: the line is flat at the value, and r is undefined, as for scipy
    (_, _), (slope, intercept, r) = scipy_stats.probplot(np.full(4, 2.5))
    ours = stats.normal_probability(np.full(4, 2.5))[2]
    assert ours[:2] == (slope, intercept) == (0.0, 2.5) and np.isnan(ours[2]) and np.isnan(r)
    with pytest.raises(InvalidArgumentError, match="at least 2 usable samples, got 1"):
        stats.normal_probability(x, ok & (x > 2.5))


def test_gaussian_histogram_is_numpys_histogram_with_scipys_normal_pdf():
    x = np.random.default_rng(7).normal(3.0, 0.2, size=999)
    density, edges, pdf = stats.gaussian_histogram(x, bins=25)
    ref_density, ref_edges = np.histogram(x, bins=25, density=True)
    assert np.array_equal(density, ref_density) and np.array_equal(edges, ref_edges)
    centres = 0.5 * (edges[1:] + edges[:-1])
    assert np.array_equal(pdf, scipy_stats.norm.pdf(centres, loc=x.mean(), scale=x.std(ddof=1)))
    with pytest.raises(InvalidArgumentError, match="at least 2 usable samples, got 1"):
        stats.gaussian_histogram(x[:1])


@pytest.mark.parametrize("shape", [(1, 4), (2, 3), (7, 5), (2000, 501), (1999, 70)])
@pytest.mark.parametrize("q", [(5, 50, 95), (0, 100), (12.5, 33.3, 99.9), 50, [37.0]])
def test_percentile_bands_are_numpys_percentiles(shape, q):
    rng = np.random.default_rng(shape[0] * 7 + shape[1])
    for histories in (rng.standard_normal(shape), np.round(rng.standard_normal(shape), 1) + 0.25):
        ours, ref = stats.percentile_bands(histories, q), np.percentile(histories, q, axis=0)
        # numpy's linear method in numpy's operations: the same bits (the ties in the second
        # array included; it holds no signed zeros, whose sign either selection may pick)
        assert ours.shape == ref.shape and np.array_equal(ours.view(np.int64), ref.view(np.int64))
        assert np.array_equal(stats.percentile_bands(histories, q, n_threads=1), ours)
        # a column-major array, read through its strides
        assert np.array_equal(stats.percentile_bands(np.asfortranarray(histories), q), ours)


def test_percentile_bands_exclude_samples_not_ok_and_name_bad_arguments():
    h = np.arange(12.0).reshape(4, 3)
    h[1, 2] = np.nan
    ok = np.array([True, True, True, False])
    # rows 0 and 2 remain (row 1 is not finite, row 3 not ok)
    assert np.array_equal(stats.percentile_bands(h, (0, 50, 100), ok), [[0, 1, 2], [3, 4, 5], [6, 7, 8]])
    for q in (101, -1, (5, np.nan), [[5, 50]]):
        with pytest.raises(InvalidArgumentError, match="invalid q"):
            stats.percentile_bands(h, q)
    with pytest.raises(InvalidArgumentError, match="invalid histories"):
        stats.percentile_bands(h, 50, np.zeros(4, bool))
    with pytest.raises(InvalidArgumentError, match="n_threads"):
        stats.percentile_bands(h, 50, n_threads=-1)


def test_the_study_runs_its_blas_on_one_thread_and_restores_the_count():
    from blh_rs._blas import single_blas_thread
    from threadpoolctl import threadpool_info, threadpool_limits

    def blas_threads():
        return sorted({lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"})

    inside = single_blas_thread(blas_threads)
    with threadpool_limits(limits=2, user_api="blas"):
        assert blas_threads() == [2]
        assert inside() == [1]
        assert blas_threads() == [2]
