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
    # the same operations in the same order: the same bits
    assert np.array_equal(ours, osm) and np.array_equal(ordered, osr)
    assert line == (slope, intercept, r)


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
