"""Ensemble statistics (docs/theory/sampling.md), on numpy.

Every function takes the per-sample arrays and a boolean ``ok`` mask; samples that are
not ok are excluded and counted (the ``n_excluded`` fields), never dropped silently.
Standard errors are the usual large-sample ones: se(mean) = s / sqrt(n); se(std) from
the sample kurtosis, sqrt((m4 - s^4 (n - 3) / (n - 1)) / n) / (2 s); se(CV) by the delta
method including the covariance of mean and std.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _core
from .._arrays import as_count
from ..exceptions import InvalidArgumentError

__all__ = [
    "Moments",
    "gaussian_histogram",
    "moment_table",
    "moments",
    "normal_probability",
    "percentile_bands",
    "rms_contributions",
    "time_history_moments",
]


def _select(values, ok=None) -> tuple[np.ndarray, int]:
    values = np.asarray(values, dtype=float)
    mask = np.ones(values.shape[0], bool) if ok is None else np.asarray(ok, bool)
    if mask.shape[0] != values.shape[0]:
        raise InvalidArgumentError(f"invalid ok: length {mask.shape[0]} differs from the {values.shape[0]} samples")
    mask = mask & np.all(np.isfinite(values.reshape(values.shape[0], -1)), axis=1)
    n_excluded = int(values.shape[0] - mask.sum())
    # every sample usable (the common case): the values themselves, not a copy
    return (values if n_excluded == 0 else values[mask]), n_excluded


@dataclass(frozen=True)
class Moments:
    """Sample mean, standard deviation and CV with their Monte Carlo standard errors."""

    n: int
    n_excluded: int
    mean: float
    std: float
    cv: float
    se_mean: float
    se_std: float
    se_cv: float

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def moments(values, ok=None) -> Moments:
    """Moments of a per-sample scalar (shape (n,)), excluding samples not ok."""
    x, n_ex = _select(values, ok)
    n = x.shape[0]
    if n < 2:
        raise InvalidArgumentError(f"invalid values: need at least 2 usable samples, got {n} ({n_ex} excluded)")
    m = float(np.mean(x))
    s = float(np.std(x, ddof=1))
    d = x - m
    m3, m4 = float(np.mean(d**3)), float(np.mean(d**4))
    se_m = s / np.sqrt(n)
    var_s = max((m4 - s**4 * (n - 3) / (n - 1)) / n, 0.0) / (4 * s * s) if s > 0 else 0.0
    se_s = float(np.sqrt(var_s))
    cv = s / m if m != 0 else float("nan")
    if m != 0 and s > 0:
        cov_ms = m3 / (2 * s * n)
        var_cv = cv**2 * (var_s / s**2 + se_m**2 / m**2 - 2 * cov_ms / (m * s))
        se_cv = float(np.sqrt(max(var_cv, 0.0)))
    else:
        se_cv = float("nan")
    return Moments(n, n_ex, m, s, cv, float(se_m), se_s, se_cv)


def moment_table(columns: dict, ok=None) -> dict[str, Moments]:
    """Moments of several per-sample scalars: name -> Moments (the paper's Table 5 layout)."""
    return {name: moments(v, ok) for name, v in columns.items()}


@dataclass(frozen=True, eq=False)
class HistoryMoments:
    """Ensemble mean and standard deviation at each time, shape (T,)."""

    mean: np.ndarray
    std: np.ndarray
    n: int
    n_excluded: int


def time_history_moments(histories, ok=None) -> HistoryMoments:
    """E[x(t)] and sigma_x(t) of an (n, T) array of time histories."""
    h, n_ex = _select(histories, ok)
    if h.shape[0] < 2:
        raise InvalidArgumentError(f"invalid histories: need at least 2 usable samples, got {h.shape[0]}")
    return HistoryMoments(h.mean(axis=0), h.std(axis=0, ddof=1), h.shape[0], n_ex)


def percentile_bands(histories, q=(5, 50, 95), ok=None, *, n_threads: int = 0) -> np.ndarray:
    """Percentiles over samples at each time of an (n, T) array of time histories: shape
    (len(q), T), or (T,) for a scalar ``q`` [%].

    ``numpy.percentile(histories, q, axis=0)`` bit for bit (its default linear method;
    a zero may carry the other sign where a time holds both signed zeros),
    computed in the Rust core on ``n_threads`` threads (0: all cores), selecting only the
    order statistics each time needs.
    """
    h, _ = _select(histories, ok)
    if h.ndim != 2 or h.shape[0] == 0:
        raise InvalidArgumentError(f"invalid histories: need an (n, T) array with n >= 1 usable rows, got {h.shape}")
    percents = np.asarray(q, dtype=float)
    if percents.ndim > 1 or not np.all((percents >= 0.0) & (percents <= 100.0)):
        raise InvalidArgumentError(f"invalid q = {q!r}: must be a percent or a sequence of percents in [0, 100]")
    n_threads = as_count("n_threads", n_threads, maximum=4096)
    bands = _core.column_percentiles(h, [float(p) for p in percents.ravel()], n_threads=n_threads)
    return bands[0] if percents.ndim == 0 else bands


def gaussian_histogram(values, bins=30, ok=None, range=None):
    """Density histogram with the moment-matched Gaussian: (density, edges, pdf at centres)."""
    x, _ = _select(values, ok)
    _require_samples(x, 2)
    density, edges = np.histogram(x, bins=bins, range=range, density=True)
    centres = 0.5 * (edges[1:] + edges[:-1])
    scale = x.std(ddof=1)
    z = (centres - x.mean()) / scale
    pdf = np.exp(-(z**2) / 2.0) / np.sqrt(2.0 * np.pi) / scale
    return density, edges, pdf


def normal_probability(values, ok=None):
    """Normal probability plot data: (theoretical quantiles, ordered values, (slope,
    intercept, r)), the data of scipy.stats.probplot.

    The theoretical quantiles are the standard normal quantiles of Filliben's estimate of
    the medians of the uniform order statistics; the line is the least-squares fit of the
    ordered values on them, with r its correlation coefficient (NaN when all values are
    equal). The normal quantiles are the Rust core's (scipy.special.ndtri's to 1e-15 of
    max(|x|, 1)), so that a figure process does not import scipy (0.2 s).
    """
    x, _ = _select(values, ok)
    n = _require_samples(x, 2)
    medians = np.empty(n)
    medians[-1] = 0.5 ** (1.0 / n)
    medians[0] = 1.0 - medians[-1]
    medians[1:-1] = (np.arange(2, n) - 0.3175) / (n + 0.365)
    osm, osr = _core.truncated_normal_quantiles(medians, -np.inf, np.inf), np.sort(x)
    sxx, sxy, _, syy = np.cov(osm, osr, bias=True).flat
    slope = sxy / sxx
    r = float(np.clip(sxy / np.sqrt(sxx * syy), -1.0, 1.0)) if syy > 0 else float("nan")
    return osm, osr, (float(slope), float(osr.mean() - slope * osm.mean()), r)


def _require_samples(x: np.ndarray, minimum: int) -> int:
    if x.shape[0] < minimum:
        raise InvalidArgumentError(f"invalid values: need at least {minimum} usable samples, got {x.shape[0]}")
    return x.shape[0]


def rms_contributions(result) -> dict[str, np.ndarray]:
    """The paper's Fig. 12 terms per sample: a10 x_RMS, a01 v_RMS, a30 x_RMS^3, a03 v_RMS^3 [N]."""
    x_rms, v_rms = result["x_rms"], result["v_rms"]
    a = result.physical
    return {
        "a10 x_rms": a[:, 1, 0] * x_rms,
        "a01 v_rms": a[:, 0, 1] * v_rms,
        "a30 x_rms^3": a[:, 3, 0] * x_rms**3,
        "a03 v_rms^3": a[:, 0, 3] * v_rms**3,
    }
