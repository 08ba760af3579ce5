"""Driving identified models under loads they were not identified with (SPEC §8):
:func:`simulate_identified` integrates ``m a + rhat(x, v) = f(t)`` for each identified
surface with the same event-free RK4 as the BLH element. A cubic surface can run away
outside the range it was fitted on: each model reports a status (ok, or diverged with the
time), and diverged histories are NaN, never inf and never dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core
from ._arrays import as_count, as_finite_float
from .ensemble import EnsembleResult
from .exceptions import InvalidArgumentError
from .identification import BatchFit, RestoringForceFit
from .loads import Load
from .simulation import IntegratorOptions

__all__ = ["simulate_identified", "IdentifiedResponse"]


@dataclass(frozen=True, eq=False)
class IdentifiedResponse:
    """Responses of n identified models: histories (n, T) [m, m/s, m/s^2, N], NaN rows
    for diverged models; ``status`` 0 ok / 2 diverged or failed, ``messages``,
    ``divergence_time`` [s] (NaN when the model did not diverge)."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    r: np.ndarray
    status: np.ndarray
    messages: list
    divergence_time: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        return self.status == 0

    @property
    def n_diverged(self) -> int:
        return int(np.sum(~self.ok))


def _surfaces(models):
    if isinstance(models, RestoringForceFit):
        return models.basis, models.order, models.coefficients.reshape(1, -1), np.array([models.ranges.as_tuple()]), np.array([0])
    if isinstance(models, (EnsembleResult, BatchFit)):
        if models.chebyshev is None:
            raise InvalidArgumentError("invalid models: the ensemble was run without a fit (fit=False)")
        n = models.chebyshev.shape[0]
        return "chebyshev", models.order, models.chebyshev.reshape(n, -1), models.ranges, models.status
    raise InvalidArgumentError(f"invalid models: must be a RestoringForceFit, BatchFit or EnsembleResult, got {type(models).__name__}")


def simulate_identified(
    models,
    load: Load,
    *,
    mass: float = 1.0,
    duration: float = 5.0,
    dt: float = 0.01,
    form: str = "chebyshev",
    divergence_limit: float = 3.0,
    options: IntegratorOptions | None = None,
    n_threads: int = 0,
) -> IdentifiedResponse:
    """Drive identified surfaces from rest under ``load``.

    Parameters
    ----------
    models : RestoringForceFit, BatchFit or EnsembleResult
        The identified surfaces (an ensemble's per-sample fits; samples whose fit failed
        are reported with their original status and NaN histories).
    load : Load
    mass : float
        m [kg] of the identified model (the paper's unit mass by default).
    form : {"chebyshev", "physical"}
        Evaluate the Chebyshev form on the normalized states (default) or the physical
        power series.
    divergence_limit : float
        A response counts as diverged once |x - x_mid| or |v - v_mid| exceeds this many
        fitted half-ranges (>= 1; ``inf``: only non-finite states).
    """
    basis, order, coef, ranges, prior = _surfaces(models)
    prior = np.asarray(prior)
    good = prior == 0
    options = IntegratorOptions() if options is None else options
    mass = as_finite_float("mass", mass)
    limit = float(divergence_limit)
    n_threads = as_count("n_threads", n_threads, minimum=0, maximum=4096)
    d = _core.simulate_surfaces(
        np.ascontiguousarray(coef[good]), np.ascontiguousarray(ranges[good]), basis, tuple(order), mass, load._spec(),
        as_finite_float("duration", duration), as_finite_float("dt", dt), *options._args(), form, limit, n_threads,
    )
    n, m = prior.shape[0], d["t"].shape[0]
    full = {k: np.full((n, m), np.nan) for k in ("x", "v", "a", "r")}
    for k in full:
        full[k][good] = d[k]
    status = prior.astype(np.uint8).copy()
    status[good] = d["status"]
    messages = ["fit failed before prediction"] * n
    for i, msg in zip(np.flatnonzero(good), d["messages"]):
        messages[i] = msg
    div = np.full(n, np.nan)
    div[good] = d["divergence_time"]
    return IdentifiedResponse(d["t"], full["x"], full["v"], full["a"], full["r"], status, messages, div)
