"""Specimen campaigns (docs/theory/campaign.md): M records of nominally identical
specimens, each identified, then a data-driven stochastic model of the identified vector
(the Chebyshev coefficients and the four normalization ranges) when the germs are
unknown.

The model is a Karhunen-Loeve (principal component) decomposition of the standardized
vectors, truncated to the modes that carry ``energy`` of the variance, with an independent
1-D density (a Gaussian kernel estimate) for each KL variable. The KL variables are
uncorrelated by construction; treating them as independent is an assumption (exact for
Gaussian vectors), which the documentation states. Statistics of a campaign come with
bias-corrected and accelerated (BCa) bootstrap intervals, since M is small (10-50).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._arrays import as_count, as_finite_float, as_float_array, checked
from ..exceptions import InvalidArgumentError
from ..identification import BatchFit
from ..loads import Load
from .prediction import IdentifiedResponse, _SurfaceSet, simulate_identified

__all__ = ["SpecimenModel", "bootstrap_interval", "campaign_statistics", "fit_specimen_model", "predict_campaign"]


@dataclass(frozen=True, eq=False)
class SpecimenModel:
    """The stochastic model of a campaign's identified vectors: a truncated KL expansion
    v = mean + scale * (modes @ (sqrt(variances) * xi)), xi_k independent with the
    empirical (kernel) densities of the specimens' KL variables."""

    order: tuple
    mean: np.ndarray
    scale: np.ndarray
    modes: np.ndarray
    variances: np.ndarray
    #: the specimens' standardized KL variables (M, K)
    kl_variables: np.ndarray
    #: fraction of the (standardized) variance the kept modes carry
    energy: float
    n_specimens: int

    def sample(self, n: int, *, seed: int = 0) -> np.ndarray:
        """n vectors (n, p) drawn from the model (reproducible for a seed)."""
        from scipy.stats import gaussian_kde

        n = as_count("n", n, minimum=1, maximum=10**8)
        rng = np.random.default_rng(seed)
        xi = np.column_stack(
            [gaussian_kde(self.kl_variables[:, k]).resample(n, seed=rng)[0] for k in range(self.variances.size)]
        )
        return self.mean + self.scale * ((xi * np.sqrt(self.variances)) @ self.modes.T)

    def surfaces(self, n: int, *, seed: int = 0) -> _SurfaceSet:
        """n Chebyshev surfaces resampled from the model (ranges with positive halves)."""
        v = self.sample(n, seed=seed)
        p = (self.order[0] + 1) * (self.order[1] + 1)
        ranges = v[:, p:].copy()
        ranges[:, [1, 3]] = np.abs(ranges[:, [1, 3]])
        return _SurfaceSet(self.order, np.ascontiguousarray(v[:, :p]), np.ascontiguousarray(ranges))


def _vectors(fits: BatchFit) -> np.ndarray:
    if not isinstance(fits, BatchFit):
        raise InvalidArgumentError(
            f"invalid fits: must be the BatchFit of the specimens (identify_batch), got {type(fits).__name__}",
            parameter="fits",
        )
    ok = fits.ok
    n = fits.chebyshev.shape[0]
    return np.column_stack([fits.chebyshev.reshape(n, -1), fits.ranges])[ok]


@checked
def fit_specimen_model(fits: BatchFit, *, energy: float = 0.99) -> SpecimenModel:
    """The KL model of the specimens whose fit is ok (at least 3), keeping the fewest modes
    that carry ``energy`` (in (0, 1]) of the standardized variance."""
    energy = as_finite_float("energy", energy)
    if not 0 < energy <= 1:
        raise InvalidArgumentError(f"invalid energy = {energy}: must be in (0, 1]", parameter="energy")
    v = _vectors(fits)
    m = v.shape[0]
    if m < 3:
        raise InvalidArgumentError(
            f"invalid fits: {m} specimens were identified; the model needs at least 3", parameter="fits"
        )
    mean = v.mean(axis=0)
    scale = v.std(axis=0, ddof=1)
    scale[scale == 0] = 1.0  # a coefficient the specimens share exactly (e.g. a fixed range)
    z = (v - mean) / scale
    # SVD of the centred data: modes are the right singular vectors
    _, s, vt = np.linalg.svd(z, full_matrices=False)
    var = s**2 / (m - 1)
    frac = np.cumsum(var) / var.sum()
    k = int(np.searchsorted(frac, energy - 1e-12) + 1)
    modes = vt[:k].T
    xi = (z @ modes) / np.sqrt(var[:k])
    return SpecimenModel(tuple(fits.order), mean, scale, modes, var[:k], xi, float(frac[k - 1]), m)


def bootstrap_interval(values, statistic=np.mean, *, confidence: float = 0.9, n_resamples: int = 2000, seed: int = 0):
    """The BCa bootstrap interval (lo, hi) of ``statistic`` of the 1-D ``values``
    (scipy.stats.bootstrap, ``n_resamples`` >= 2000 by default)."""
    from scipy.stats import bootstrap

    values = as_float_array("values", values)
    confidence = as_finite_float("confidence", confidence)
    if not 0 < confidence < 1:
        raise InvalidArgumentError(f"invalid confidence = {confidence}: must be in (0, 1)", parameter="confidence")
    n_resamples = as_count("n_resamples", n_resamples, minimum=100, maximum=10**6)
    res = bootstrap(
        (values,),
        statistic,
        n_resamples=n_resamples,
        confidence_level=confidence,
        method="BCa",
        vectorized=True,
        axis=-1,
        rng=np.random.default_rng(seed),
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def _quantile(q):
    def stat(x, axis=-1):
        return np.quantile(x, q, axis=axis)

    return stat


def _std(x, axis=-1):
    return np.std(x, axis=axis, ddof=1)


@checked
def campaign_statistics(
    fits: BatchFit, *, confidence: float = 0.9, n_resamples: int = 2000, seed: int = 0
) -> dict[str, dict[str, tuple[float, float, float]]]:
    """For every Chebyshev coefficient "C_ij" of the specimens (whose fit is ok): the mean,
    the std and the 5 % and 95 % quantiles, each as (estimate, BCa low, BCa high)."""
    v = _vectors(fits)
    ox, oy = fits.order
    out = {}
    for c in range((ox + 1) * (oy + 1)):
        name = f"C{c // (oy + 1)}{c % (oy + 1)}"
        col = v[:, c]
        row = {}
        for label, stat in (("mean", np.mean), ("std", _std), ("q05", _quantile(0.05)), ("q95", _quantile(0.95))):
            lo, hi = bootstrap_interval(col, stat, confidence=confidence, n_resamples=n_resamples, seed=seed + c)
            row[label] = (float(stat(col)), lo, hi)
        out[name] = row
    return out


@checked
def predict_campaign(
    model: SpecimenModel,
    load: Load,
    *,
    n: int = 2000,
    seed: int = 0,
    mass: float = 1.0,
    duration: float | None = None,
    dt: float = 0.01,
    n_threads: int = 0,
) -> IdentifiedResponse:
    """Drive n surfaces resampled from the campaign's model under ``load``."""
    return simulate_identified(
        model.surfaces(n, seed=seed), load, mass=mass, duration=duration, dt=dt, form="chebyshev", n_threads=n_threads
    )
