"""Masri-Caughey restoring-force identification (docs/theory/identification.md): :func:`identify`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core
from ._arrays import as_finite_float, as_float_array
from .exceptions import InvalidArgumentError

__all__ = ["MAX_ORDER", "BatchFit", "NormalizationRanges", "RestoringForceFit", "identify", "identify_batch"]

#: Highest polynomial order accepted per state.
MAX_ORDER: int = _core.MAX_ORDER


@dataclass(frozen=True)
class NormalizationRanges:
    """The maps u = (x - x_mid) / x_half and w = (v - v_mid) / v_half onto [-1, 1]."""

    x_mid: float
    x_half: float
    v_mid: float
    v_half: float

    @classmethod
    def from_bounds(cls, x_min: float, x_max: float, v_min: float, v_max: float) -> NormalizationRanges:
        return cls(0.5 * (x_max + x_min), 0.5 * (x_max - x_min), 0.5 * (v_max + v_min), 0.5 * (v_max - v_min))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, v_min, v_max)."""
        return (self.x_mid - self.x_half, self.x_mid + self.x_half, self.v_mid - self.v_half, self.v_mid + self.v_half)

    def normalize(self, x, v) -> tuple[np.ndarray, np.ndarray]:
        return (np.asarray(x) - self.x_mid) / self.x_half, (np.asarray(v) - self.v_mid) / self.v_half

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.x_mid, self.x_half, self.v_mid, self.v_half)


def _bounds(ranges) -> tuple[float, float, float, float] | None:
    """Normalization bounds (x_min, x_max, v_min, v_max) from the ``ranges`` argument."""
    if ranges is None:
        return None
    if isinstance(ranges, NormalizationRanges):
        return ranges.bounds
    try:
        return tuple(as_finite_float(n, b) for n, b in zip(("x_min", "x_max", "v_min", "v_max"), ranges, strict=True))
    except (TypeError, ValueError):
        raise InvalidArgumentError(
            f"invalid ranges = {ranges!r}: must be NormalizationRanges or (x_min, x_max, v_min, v_max)"
        ) from None


def _order_pair(order) -> tuple[int, int]:
    if isinstance(order, (int, np.integer)) and not isinstance(order, bool):
        order = (int(order), int(order))
    try:
        ox, ov = order
    except (TypeError, ValueError):
        raise InvalidArgumentError(
            f"invalid order = {order!r}: must be an int or a pair (order_x, order_v) of ints in [0, {MAX_ORDER}]"
        ) from None
    for name, o in (("order_x", ox), ("order_v", ov)):
        if isinstance(o, bool) or not isinstance(o, (int, np.integer)) or not 0 <= o <= MAX_ORDER:
            raise InvalidArgumentError(f"invalid {name} = {o!r}: must be an integer in [0, {MAX_ORDER}]")
    return int(ox), int(ov)


@dataclass(frozen=True, eq=False)
class RestoringForceFit:
    """A fitted surface ``rhat(x, v) = sum_ij C_ij B_i(u) B_j(w)`` and its diagnostics.

    ``coefficients`` has shape (order_x + 1, order_v + 1) in numpy's ``chebvander2d``
    layout: ``coefficients[i, j]`` multiplies ``B_i(u) B_j(w)``, so for the Chebyshev
    basis ``numpy.polynomial.chebyshev.chebval2d(u, w, fit.chebyshev)`` evaluates it.
    """

    basis: str
    order: tuple[int, int]
    coefficients: np.ndarray
    ranges: NormalizationRanges
    #: numerical rank of the design matrix
    rank: int
    #: 2-norm condition number of the design matrix
    condition: float
    singular_values: np.ndarray
    #: sigma^2 (A^T A)^-1 on the flattened coefficients, shape (p, p)
    covariance: np.ndarray
    #: sum((r - rhat)^2) / (n - p)
    residual_variance: float
    #: mean((r - rhat)^2) / var(r)
    nmse: float
    #: sqrt(nmse): the paper's "normalized error"
    eps: float
    n_points: int
    #: True if the minimum-norm solution of a rank-deficient design was returned
    min_norm: bool
    #: the algorithm that ran: "normal_equations" (well-conditioned designs, cond <= 1e3),
    #: "pivoted_qr" or "min_norm_svd"
    method: str = "normal_equations"

    def _flat(self) -> np.ndarray:
        return np.ascontiguousarray(self.coefficients.ravel())

    def _form(self, form: str) -> np.ndarray:
        out = _core.surface_form(self._flat(), self.basis, self.order, self.ranges.as_tuple(), form)
        return out.reshape(self.coefficients.shape)

    @property
    def chebyshev(self) -> np.ndarray:
        """Chebyshev coefficients C_ij, shape (order_x + 1, order_v + 1)."""
        return self._form("chebyshev")

    def power_series(self, *, normalized: bool = False) -> np.ndarray:
        """Power-series coefficients: normalized a'_kl on u^k w^l, or (default) the
        physical a_mn on x^m v^n in SI units. Raises IdentificationError when
        denormalizing would amplify rounding beyond use (very high orders off centre)."""
        return self._form("normalized" if normalized else "physical")

    @property
    def coefficient_std(self) -> np.ndarray:
        """Standard errors of the coefficients, shape like ``coefficients``."""
        return np.sqrt(np.diag(self.covariance)).reshape(self.coefficients.shape)

    def predict(self, x, v, *, form: str = "chebyshev") -> np.ndarray:
        """rhat(x, v) [N] from one of the three forms ("chebyshev" = the fitted basis,
        "normalized", "physical"); all agree to rounding."""
        x = as_float_array("x", x)
        v = as_float_array("v", v)
        return _core.evaluate_surface(self._flat(), self.basis, self.order, self.ranges.as_tuple(), x, v, form)


def identify(
    x,
    v,
    r,
    *,
    order=(3, 3),
    basis: str = "chebyshev",
    ranges: NormalizationRanges | tuple | None = None,
    rank_deficient: str = "error",
    rcond: float | None = None,
) -> RestoringForceFit:
    """Fit a restoring-force surface to a record by linear least squares.

    Parameters
    ----------
    x, v, r : array_like, shape (n,)
        Displacement [m], velocity [m/s] and restoring force [N].
    order : int or (int, int)
        Polynomial orders (I, J) in x and v, each in [0, MAX_ORDER]; an int sets both.
    basis : {"chebyshev", "power"}
        Chebyshev polynomials of the first kind (the paper) or plain powers.
    ranges : NormalizationRanges or (x_min, x_max, v_min, v_max), optional
        Normalization to [-1, 1]; default: the record's own ranges.
    rank_deficient : {"error", "min_norm"}
        A rank-deficient design raises RankDeficientError (default) or returns the
        minimum-norm solution with ``min_norm=True`` and its rank.
    rcond : float, optional
        Relative rank threshold (default n * machine epsilon, numpy's polyfit default).

    Returns
    -------
    RestoringForceFit
    """
    ox, ov = _order_pair(order)
    x = as_float_array("x", x)
    v = as_float_array("v", v)
    r = as_float_array("r", r)
    bounds = _bounds(ranges)
    if rcond is not None:
        rcond = as_finite_float("rcond", rcond)
    d = _core.fit_surface(x, v, r, (ox, ov), basis, bounds, rank_deficient, rcond)
    p = (ox + 1) * (ov + 1)
    return RestoringForceFit(
        basis=basis,
        order=(ox, ov),
        coefficients=d["coefficients"].reshape(ox + 1, ov + 1),
        ranges=NormalizationRanges(*d["ranges"]),
        rank=d["rank"],
        condition=d["condition"],
        singular_values=d["singular_values"],
        covariance=d["covariance"].reshape(p, p),
        residual_variance=d["residual_variance"],
        nmse=d["nmse"],
        eps=d["eps"],
        n_points=d["n_points"],
        min_norm=d["min_norm"],
        method=d["method"],
    )


@dataclass(frozen=True, eq=False)
class BatchFit:
    """Restoring-force fits of n records: the three forms (n, I+1, J+1), the ranges (n, 4)
    as (x_mid, x_half, v_mid, v_half), ``nmse``, ``eps``, ``rank``, ``condition`` (n,), and
    a ``status`` (0 ok, 3 fit failed) with ``messages``. Failed rows are NaN."""

    basis: str
    order: tuple[int, int]
    chebyshev: np.ndarray
    normalized: np.ndarray
    physical: np.ndarray
    ranges: np.ndarray
    nmse: np.ndarray
    eps: np.ndarray
    rank: np.ndarray
    condition: np.ndarray
    status: np.ndarray
    messages: list

    @property
    def ok(self) -> np.ndarray:
        return self.status == 0


def identify_batch(
    x,
    v,
    r,
    *,
    order=(3, 3),
    basis: str = "chebyshev",
    ranges: NormalizationRanges | tuple | None = None,
    rank_deficient: str = "error",
    rcond: float | None = None,
    n_threads: int = 0,
) -> BatchFit:
    """Fit every row of the (n, T) arrays ``x``, ``v``, ``r`` in parallel (GIL released).
    Options as in :func:`identify`; one bad record gets a status, the others go on."""
    from ._arrays import as_count

    ox, ov = _order_pair(order)
    x = as_float_array("x", x, ndim=2)
    v = as_float_array("v", v, ndim=2)
    r = as_float_array("r", r, ndim=2)
    n_threads = as_count("n_threads", n_threads, minimum=0, maximum=4096)
    bounds = _bounds(ranges)
    d = _core.fit_batch(x, v, r, (ox, ov), basis, bounds, rank_deficient, rcond, n_threads)
    shape = (x.shape[0], ox + 1, ov + 1)
    return BatchFit(
        basis=basis,
        order=(ox, ov),
        chebyshev=d["chebyshev"].reshape(shape),
        normalized=d["normalized"].reshape(shape),
        physical=d["physical"].reshape(shape),
        ranges=d["ranges"],
        nmse=d["nmse"],
        eps=d["eps"],
        rank=d["rank"],
        condition=d["condition"],
        status=d["status"],
        messages=d["messages"],
    )
