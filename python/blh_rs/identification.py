"""Masri-Caughey restoring-force identification (docs/theory/identification.md): :func:`identify`."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from . import _core
from ._arrays import as_count, as_finite_float, as_float_array, check_fields, checked
from ._result import ItemResults, SingleResult
from .exceptions import InvalidArgumentError

__all__ = [
    "MAX_ORDER",
    "MODEL_CLASSES",
    "RIDGE_CANDIDATES",
    "BatchFit",
    "LawBatchFit",
    "LawFit",
    "LawFitOptions",
    "NormalizationRanges",
    "RestoringForceFit",
    "SurfaceFitOptions",
    "identify",
    "identify_batch",
    "select_n_stops",
    "select_order",
    "select_ridge",
    "threshold_grid",
]

#: Highest polynomial order accepted per state.
MAX_ORDER: int = _core.MAX_ORDER

#: The identified model classes: the memoryless Chebyshev surface of the paper and the
#: classes with memory (docs/theory/memory.md).
MODEL_CLASSES: tuple[str, ...] = tuple(_core.MODEL_CLASSES)
_ALIASES = {"pi": "prandtl_ishlinskii"}


@dataclass(frozen=True)
class NormalizationRanges:
    """The maps u = (x - x_mid) / x_half and w = (v - v_mid) / v_half onto [-1, 1]."""

    x_mid: float
    x_half: float
    v_mid: float
    v_half: float

    def __post_init__(self) -> None:
        for name in ("x_mid", "x_half", "v_mid", "v_half"):
            value = as_finite_float(name, getattr(self, name))
            if not math.isfinite(value) or (name.endswith("half") and not value > 0):
                allowed = "finite and > 0" if name.endswith("half") else "finite"
                raise InvalidArgumentError(f"invalid {name} = {value}: must be {allowed}", parameter=name)
            object.__setattr__(self, name, value)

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


@dataclass(frozen=True)
class SurfaceFitOptions:
    """The options of a restoring-force surface fit, as the core reads them.

    Build it with :meth:`build` from the arguments of :func:`identify` (validated there).

    Attributes
    ----------
    order : tuple of int
        (order_x, order_v), each in [0, MAX_ORDER].
    basis : {"chebyshev", "power"}
    bounds : tuple of float or None
        Normalization bounds (x_min, x_max, v_min, v_max) [m, m/s]; None: the record's own.
    rank_deficient : {"error", "min_norm"}
    rcond : float or None
        Relative rank threshold; None: n_points x machine epsilon.
    """

    order: tuple[int, int] = (3, 3)
    basis: str = "chebyshev"
    bounds: tuple[float, float, float, float] | None = None
    rank_deficient: str = "error"
    rcond: float | None = None
    #: ridge weight on the unit diagonal of the equilibrated normal equations (0: plain)
    ridge: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self)

    @classmethod
    def build(cls, *, order=(3, 3), basis="chebyshev", ranges=None, rank_deficient="error", rcond=None, ridge=0.0):
        """The options from :func:`identify`'s arguments, each checked and named on error."""
        # basis and rank_deficient are str (checked by the constructor) and parsed by name in
        # the core, which refuses an unknown one with the names it knows
        return cls(
            order=_order_pair(order),
            basis=basis,
            bounds=_bounds(ranges),
            rank_deficient=rank_deficient,
            rcond=None if rcond is None else as_finite_float("rcond", rcond),
            ridge=as_finite_float("ridge", ridge),
        )


@dataclass(frozen=True, eq=False)
class RestoringForceFit(SingleResult):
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
    #: the hold-out choice of the orders (``order="cv"``): order, candidates, holdout_nmse
    selection: dict | None = None
    #: 0 (a failed fit raises); the message notes a minimum-norm solution
    status: int = 0
    message: str = "ok"

    def _form(self, form: str) -> np.ndarray:
        return _core.surface_form(self, form).reshape(self.coefficients.shape)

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
        return _core.evaluate_surface(self, x, v, form)


#: default ridge candidates of :func:`select_ridge`, per linear class
RIDGE_CANDIDATES = {
    "chebyshev": (0.0, 1e-6, 1e-4, 1e-3, 1e-2, 1e-1),
    "prandtl_ishlinskii": (0.0, 1e-4, 1e-3, 1e-2, 1e-1, 1.0),
}


@checked
def select_ridge(
    x,
    v,
    r,
    *,
    model: str = "chebyshev",
    order=(3, 3),
    candidates=None,
    folds: int = 5,
    dt: float | None = None,
    n_stops: int = 16,
    thresholds=None,
    holdout_fraction: float = 0.25,
):
    """The ridge weight of a linear-class fit chosen by cross-validation.

    Chebyshev class: ``folds`` contiguous blocks of the record (blocks, as a record's
    samples are correlated); each candidate is fitted without one block and scored by its
    nmse on that block (in the whole record's ranges, so no extrapolation is scored),
    averaged over the blocks.

    Prandtl-Ishlinskii class (``model="pi"``; the ridge is on the stop weights): the stops
    carry memory, so the hold-out is forward in time. Each candidate is fitted on the first
    ``1 - holdout_fraction`` of each record (x, v, r of shape (n,) or (n_records, n)) and
    scored on the rest, where the stops continue from the state the training part left;
    the score is the median over the records. The grid is ``thresholds`` or ``n_stops``
    cells over the largest ``|x|``, as in :func:`identify`.

    Parameters
    ----------
    x, v, r : array_like
        Displacement [m], velocity [m/s] and restoring force [N].
    model : {"chebyshev", "prandtl_ishlinskii", "pi"}
        The linear class.
    candidates : sequence of float, optional
        Ridge weights >= 0; default :data:`RIDGE_CANDIDATES` of the class.

    Returns
    -------
    dict
        ``ridge`` (the candidate of smallest score, the first on a tie), ``candidates``
        and ``cv_nmse`` (the score of each).
    """
    model = _model_class(model)
    if model not in RIDGE_CANDIDATES:
        raise InvalidArgumentError(
            f"invalid model = {model!r}: a ridge applies to the linear classes ({', '.join(RIDGE_CANDIDATES)})",
            parameter="model",
        )
    if candidates is None:
        candidates = RIDGE_CANDIDATES[model]
    cands = [as_finite_float("candidates", c) for c in candidates]
    if not cands or min(cands) < 0:
        raise InvalidArgumentError("invalid candidates: need ridge weights >= 0", parameter="candidates")
    if model == "prandtl_ishlinskii":
        x2 = np.atleast_2d(as_float_array("x", x, ndim=np.ndim(x)))
        v2 = np.atleast_2d(as_float_array("v", v, ndim=np.ndim(v)))
        r2 = np.atleast_2d(as_float_array("r", r, ndim=np.ndim(r)))
        opts, _ = _law_options(model, x2, dt=dt, n_stops=n_stops, thresholds=thresholds, mass=1.0, options={})
        sel = _core.select_stop_ridge(x2, v2, r2, opts, cands, as_finite_float("holdout_fraction", holdout_fraction))
        return {"ridge": sel["ridge"], "candidates": tuple(cands), "cv_nmse": tuple(sel["holdout_nmse"])}
    x, v, r = as_float_array("x", x), as_float_array("v", v), as_float_array("r", r)
    folds = as_count("folds", folds, minimum=2, maximum=max(2, x.size // 20))
    bounds = (x.min(), x.max(), v.min(), v.max())
    edges = np.linspace(0, x.size, folds + 1).astype(int)
    scores = []
    for lam in cands:
        total = 0.0
        for a, b in itertools.pairwise(edges):
            keep = np.r_[0:a, b : x.size]
            fit = identify(x[keep], v[keep], r[keep], order=order, ranges=bounds, ridge=lam)
            resid = r[a:b] - fit.predict(x[a:b], v[a:b], form="chebyshev")
            total += float(np.mean(resid**2) / np.var(r))
        scores.append(total / folds)
    return {"ridge": cands[int(np.argmin(scores))], "candidates": tuple(cands), "cv_nmse": tuple(scores)}


def _model_class(model) -> str:
    if not isinstance(model, str):
        raise InvalidArgumentError(f"invalid model = {model!r}: must be one of {', '.join(MODEL_CLASSES)}")
    name = _ALIASES.get(model, model)
    if name not in MODEL_CLASSES:
        raise InvalidArgumentError(
            f"invalid model = {model!r}: must be one of {', '.join(MODEL_CLASSES)} (or 'pi' for prandtl_ishlinskii)"
        )
    return name


@checked
def threshold_grid(n_stops: int, extent: float) -> np.ndarray:
    """Stop thresholds rho_k = k extent / K, k = 1..K [m]: K equal cells of (0, extent].

    One grid per ensemble (``extent`` = the largest ``|x|`` over its records) keeps the stop
    weights of different samples comparable."""
    return np.array(_core.threshold_grid(as_count("n_stops", n_stops, minimum=1, maximum=1000), float(extent)))


@dataclass(frozen=True)
class LawFitOptions:
    """Options of the fits of the classes with memory (read by name in the Rust core).

    ``dt`` [s] is the records' sampling step; ``thresholds`` [m] the Prandtl-Ishlinskii stop
    grid; ``min_stiffness_fraction`` / ``min_damping_fraction`` the lower bounds of its a and
    c as fractions of the record's rms(r)/rms(x) and rms(r)/rms(v); ``grid_points`` and
    ``xtol`` the BLH search over x_y (grid, then Brent to ``xtol`` max|x|); ``mass`` [kg] is
    kept with an identified BLH element; ``max_evaluations``, ``starts`` (ultimate z as
    fractions of max|x|) and ``z_substeps`` steer the Bouc-Wen search."""

    model: str
    dt: float
    thresholds: tuple[float, ...] = ()
    min_stiffness_fraction: float = 1e-4
    min_damping_fraction: float = 1e-4
    #: Prandtl-Ishlinskii: ridge weight on the stop weights, relative to each stop
    #: column's norm (0: the plain bounded fit)
    ridge: float = 0.0
    grid_points: int = 24
    xtol: float = 1e-6
    mass: float = 1.0
    max_evaluations: int = 800
    starts: tuple[float, ...] = (0.15, 0.4, 0.8)
    z_substeps: int = 4

    def __post_init__(self) -> None:
        check_fields(self)
        if self.model not in MODEL_CLASSES or self.model == "chebyshev":
            raise InvalidArgumentError(
                f"invalid model = {self.model!r}: must be one of {', '.join(MODEL_CLASSES[1:])}", parameter="model"
            )


@dataclass(frozen=True, eq=False)
class LawFit(SingleResult):
    """An identified law with memory (class ``model``) and its diagnostics.

    ``parameters`` (p,) in the order of ``parameter_names`` (blh: yield_displacement [m], k1, k2 [N/m],
    c1, c2 [N s/m]; prandtl_ishlinskii: a [N/m], w_1..w_K [N/m], c [N s/m] on
    ``thresholds`` [m]; bouc_wen: k [N/m], alpha, beta, gamma [1/m^n], n, c [N s/m]);
    ``standard_errors`` (NaN where the class gives none); ``nmse`` and ``eps``;
    ``censored`` (blh: the record never reached yield, x_y is a lower bound);
    ``unsaturated`` (prandtl_ishlinskii: stops the record never saturated, so their
    weights are not identifiable); ``status`` 0 ok / 4 a nonlinear search did not
    converge, with ``message``."""

    model: str
    parameter_names: tuple[str, ...]
    parameters: np.ndarray
    standard_errors: np.ndarray
    nmse: float
    eps: float
    censored: bool
    unsaturated: np.ndarray
    thresholds: np.ndarray
    mass: float
    status: int
    message: str
    #: the hold-out choice of K (``n_stops="cv"``): n_stops, candidates, holdout_nmse
    selection: dict | None = None
    #: the range of states the record covered (x_min, x_max, v_min, v_max): a driven model
    #: that leaves it is flagged as extrapolated
    identified_range: tuple | None = None

    @property
    def ok(self) -> bool:
        return self.status == 0

    @classmethod
    def from_parameters(cls, model: str, parameters, *, thresholds=(), mass: float = 1.0) -> LawFit:
        """A law of class ``model`` with the given parameter vector (no fit behind it), e.g.
        to drive a known Bouc-Wen or Prandtl-Ishlinskii law with :func:`simulate_identified`.
        The parameters are validated when the law is driven."""
        model = _model_class(model)
        if model == "chebyshev":
            raise InvalidArgumentError("invalid model = 'chebyshev': a surface is a RestoringForceFit")
        thresholds = np.asarray(thresholds, dtype=float) if len(thresholds) else np.zeros(0)
        names = tuple(_core.parameter_names(model, len(thresholds)))
        p = as_float_array("parameters", parameters)
        if p.shape[0] != len(names):
            raise InvalidArgumentError(
                f"invalid parameters: {p.shape[0]} values for the {len(names)} of {model} {names}"
            )
        return cls(
            model=model,
            parameter_names=names,
            parameters=p,
            standard_errors=np.full(p.shape[0], np.nan),
            nmse=float("nan"),
            eps=float("nan"),
            censored=False,
            unsaturated=np.zeros(len(thresholds), dtype=bool),
            thresholds=thresholds,
            mass=as_finite_float("mass", mass),
            status=0,
            message="given, not fitted",
        )

    def parameter(self, name: str) -> float:
        """The value of one parameter by name."""
        if name not in self.parameter_names:
            raise InvalidArgumentError(f"invalid name = {name!r}: must be one of {', '.join(self.parameter_names)}")
        return float(self.parameters[self.parameter_names.index(name)])


@dataclass(frozen=True, eq=False)
class LawBatchFit(ItemResults):
    """Fits of one class with memory to n records: ``parameters`` and ``standard_errors``
    (n, p) (NaN rows for failed fits), ``nmse``, ``eps``, ``censored`` (n,),
    ``unsaturated`` (n, K), the shared ``thresholds``, and a ``status`` per record (0 ok,
    3 fit failed, 4 a nonlinear search did not converge) with ``messages``."""

    model: str
    parameter_names: tuple[str, ...]
    parameters: np.ndarray
    standard_errors: np.ndarray
    nmse: np.ndarray
    eps: np.ndarray
    censored: np.ndarray
    unsaturated: np.ndarray
    thresholds: np.ndarray
    mass: float
    status: np.ndarray
    messages: list
    #: the hold-out choice of K (``n_stops="cv"``): n_stops, candidates, holdout_nmse
    selection: dict | None = None
    #: the range of states the record covered (x_min, x_max, v_min, v_max): a driven model
    #: that leaves it is flagged as extrapolated
    identified_range: tuple | None = None


#: Candidate orders of the hold-out selection of the Chebyshev surface (``order="cv"``).
ORDER_CANDIDATES: tuple[tuple[int, int], ...] = ((1, 1), (2, 2), (3, 3), (4, 4), (5, 5), (6, 6))


@checked
def select_order(x, v, r, *, candidates=ORDER_CANDIDATES, holdout_fraction: float = 0.25, basis: str = "chebyshev"):
    """Choose the orders (I, J) of the Chebyshev surface by hold-out cross-validation.

    Each candidate is fitted on the first ``1 - holdout_fraction`` of the record, normalized
    with the whole record's ranges, and scored by its nmse on the rest. The choice is the
    candidate of smallest I + J whose held-out nmse is within 10 % of the best.

    Returns
    -------
    dict
        ``order`` (the choice), ``candidates`` and ``holdout_nmse``.
    """
    x = as_float_array("x", x)
    v = as_float_array("v", v)
    r = as_float_array("r", r)
    h = as_finite_float("holdout_fraction", holdout_fraction)
    if not 0 < h < 0.9:
        raise InvalidArgumentError(f"invalid holdout_fraction = {h}: must be in (0, 0.9)")
    cands = [_order_pair(c) for c in candidates]
    if not cands:
        raise InvalidArgumentError("invalid candidates: at least one order")
    m = round((1 - h) * x.shape[0])
    bounds = (float(x.min()), float(x.max()), float(v.min()), float(v.max()))
    scores = []
    for c in cands:
        fit = identify(x[:m], v[:m], r[:m], order=c, basis=basis, ranges=bounds, rank_deficient="min_norm")
        rest = r[m:]
        err = rest - fit.predict(x[m:], v[m:])
        scores.append(float(np.mean(err**2) / np.var(rest)) if np.var(rest) > 0 else float("inf"))
    best = min(scores)
    chosen = min((c for c, s in zip(cands, scores) if s <= 1.1 * best), key=lambda c: (c[0] + c[1], c))
    return {"order": chosen, "candidates": cands, "holdout_nmse": scores}


#: Candidate stop counts of the hold-out selection (``n_stops="cv"``).
STOP_CANDIDATES: tuple[int, ...] = (8, 16, 32, 64)


@checked
def select_n_stops(x, v, r, *, dt: float, candidates=STOP_CANDIDATES, holdout_fraction: float = 0.25) -> dict:
    """Choose the Prandtl-Ishlinskii stop count K by hold-out cross-validation.

    Each candidate is fitted on the first ``1 - holdout_fraction`` of every record (rows
    of 2-D arrays; one threshold grid over the largest ``|x|``) and scored by its nmse on the
    rest, where the stops continue from the memory the training part left. The choice is
    the smallest K whose median held-out nmse is within 10 % of the best.

    Returns
    -------
    dict
        ``n_stops`` (the choice), ``candidates`` and ``holdout_nmse`` (median over records).
    """
    x2 = np.atleast_2d(as_float_array("x", x, ndim=np.ndim(x)))
    v2 = np.atleast_2d(as_float_array("v", v, ndim=np.ndim(v)))
    r2 = np.atleast_2d(as_float_array("r", r, ndim=np.ndim(r)))
    if isinstance(candidates, (int, np.integer)):
        candidates = (candidates,)
    cand = [as_count("candidates", k, minimum=1, maximum=1000) for k in candidates]
    extent = float(np.max(np.abs(x2))) if x2.size else 0.0
    return _core.select_n_stops(
        x2, v2, r2, as_finite_float("dt", dt), extent, cand, as_finite_float("holdout_fraction", holdout_fraction)
    )


def _law_options(model: str, x: np.ndarray, *, dt, n_stops, thresholds, mass, options: dict, v=None, r=None, ridge=0.0):
    if dt is None:
        raise InvalidArgumentError(
            f"invalid dt = None: the {model} class evaluates its memory between samples and needs the sampling step [s]"
        )
    dt = as_finite_float("dt", dt)
    selection = None
    if model == "prandtl_ishlinskii":
        if thresholds is None:
            # records of failed samples (NaN) get their own fit error, not a NaN grid
            finite = np.isfinite(x)
            extent = float(np.max(np.abs(x[finite]))) if finite.any() else 0.0
            if isinstance(n_stops, str):
                if n_stops != "cv":
                    raise InvalidArgumentError(f"invalid n_stops = {n_stops!r}: must be an integer >= 1 or 'cv'")
                usable = np.flatnonzero(np.all(np.isfinite(np.atleast_2d(x)), axis=1))
                if usable.size == 0:
                    raise InvalidArgumentError("invalid x: no finite record to choose n_stops on")
                pick = usable[np.linspace(0, usable.size - 1, min(usable.size, 20)).round().astype(int)]
                selection = select_n_stops(
                    np.atleast_2d(x)[pick], np.atleast_2d(v)[pick], np.atleast_2d(r)[pick], dt=dt
                )
                n_stops = selection["n_stops"]
            thresholds = threshold_grid(n_stops, extent)
        else:
            thresholds = as_float_array("thresholds", thresholds, min_length=1)
    else:
        thresholds = np.zeros(0)
    options = {} if options is None else options
    if not isinstance(options, dict):
        raise InvalidArgumentError(f"invalid options: must be a dict of fit options, got {type(options).__name__}")
    allowed = sorted(set(LawFitOptions.__dataclass_fields__) - {"model", "dt", "thresholds", "mass", "ridge"})
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise InvalidArgumentError(f"invalid options {unknown}: the options of the classes with memory are {allowed}")
    ridge = as_finite_float("ridge", ridge)
    if ridge != 0 and model != "prandtl_ishlinskii":
        raise InvalidArgumentError(
            f"invalid ridge = {ridge}: a ridge applies to the linear classes (chebyshev, prandtl_ishlinskii), "
            f"not to {model}",
            parameter="ridge",
        )
    if not (ridge >= 0 and math.isfinite(ridge)):
        raise InvalidArgumentError(f"invalid ridge = {ridge}: must be finite and >= 0", parameter="ridge")
    opts = LawFitOptions(
        model=model,
        dt=dt,
        thresholds=tuple(float(t) for t in thresholds),
        mass=as_finite_float("mass", mass),
        ridge=ridge,
        **options,
    )
    return opts, selection


@checked
def identify(
    x,
    v,
    r,
    *,
    model: str = "chebyshev",
    order=(3, 3),
    basis: str = "chebyshev",
    ranges: NormalizationRanges | tuple | None = None,
    rank_deficient: str = "error",
    rcond: float | None = None,
    ridge: float = 0.0,
    dt: float | None = None,
    n_stops: int = 16,
    thresholds=None,
    mass: float = 1.0,
    options: dict | None = None,
) -> RestoringForceFit | LawFit:
    """Identify a restoring-force model from a record.

    The default class is the paper's Chebyshev surface, fitted by linear least squares.
    The classes with memory (docs/theory/memory.md) are ``"blh"`` (the parametric BLH
    element, separable least squares over x_y), ``"prandtl_ishlinskii"`` (``"pi"``: K
    stops, bounded linear least squares) and ``"bouc_wen"`` (bounded nonlinear least
    squares); they need the sampling step ``dt`` and assume a record from rest.

    Parameters
    ----------
    x, v, r : array_like, shape (n,)
        Displacement [m], velocity [m/s] and restoring force [N].
    model : {"chebyshev", "blh", "prandtl_ishlinskii", "pi", "bouc_wen"}
        The model class.
    order : int, (int, int) or "cv"
        Polynomial orders (I, J) in x and v, each in [0, MAX_ORDER]; an int sets both;
        "cv" chooses them by hold-out cross-validation (:func:`select_order`).
    basis : {"chebyshev", "power"}
        Chebyshev polynomials of the first kind (the paper) or plain powers.
    ranges : NormalizationRanges or (x_min, x_max, v_min, v_max), optional
        Normalization to [-1, 1]; default: the record's own ranges.
    rank_deficient : {"error", "min_norm"}
        A rank-deficient design raises RankDeficientError (default) or returns the
        minimum-norm solution with ``min_norm=True`` and its rank.
    rcond : float, optional
        Relative rank threshold (default n * machine epsilon, numpy's polyfit default).
    ridge : float
        Ridge (Tikhonov) weight on the unit diagonal of the equilibrated normal equations,
        >= 0 (0: the plain fit). For noisy records; :func:`select_ridge` chooses it by
        hold-out cross-validation.
    dt : float
        Sampling step of the record [s] (classes with memory only).
    n_stops : int or "cv"
        Prandtl-Ishlinskii K, on :func:`threshold_grid` over the record's max ``|x|``; "cv"
        chooses it by hold-out cross-validation (:func:`select_n_stops`) and reports the
        choice in ``selection``.
    thresholds : array_like, optional
        Explicit Prandtl-Ishlinskii thresholds [m], strictly increasing (an ensemble's
        shared grid); overrides ``n_stops``.
    mass : float
        Mass [kg] the record's r belongs to (kept with an identified BLH element).
    options : dict, optional
        Further fields of :class:`LawFitOptions` (search controls and bounds).

    Returns
    -------
    RestoringForceFit or LawFit
        The surface (Chebyshev class) or the law with memory and its diagnostics.

    Examples
    --------
    >>> import blh_rs
    >>> rec = blh_rs.simulate()
    >>> fit = blh_rs.identify(rec.x, rec.v, rec.r, model="blh", dt=0.01)
    >>> round(fit.parameter("yield_displacement"), 5), fit.nmse < 1e-6, fit.censored
    (0.02, True, False)
    """
    model = _model_class(model)
    x = as_float_array("x", x)
    v = as_float_array("v", v)
    r = as_float_array("r", r)
    if model != "chebyshev":
        opts, selection = _law_options(
            model, x, dt=dt, n_stops=n_stops, thresholds=thresholds, mass=mass, options=options, v=v, r=r, ridge=ridge
        )
        d = _core.fit_law(x, v, r, opts)
        return LawFit(
            model=model,
            parameter_names=tuple(d["parameter_names"]),
            parameters=d["parameters"],
            standard_errors=d["standard_errors"],
            nmse=d["nmse"],
            eps=d["eps"],
            censored=d["censored"],
            unsaturated=np.array(d["unsaturated"], dtype=bool),
            thresholds=np.array(opts.thresholds),
            mass=opts.mass,
            status=d["status"],
            message=d["message"],
            selection=selection,
            identified_range=(float(x.min()), float(x.max()), float(v.min()), float(v.max())),
        )
    selection = None
    if isinstance(order, str):
        if order != "cv":
            raise InvalidArgumentError(f"invalid order = {order!r}: must be an int, a pair of ints or 'cv'")
        selection = select_order(x, v, r, basis=basis)
        order = selection["order"]
    spec = SurfaceFitOptions.build(
        order=order, basis=basis, ranges=ranges, rank_deficient=rank_deficient, rcond=rcond, ridge=ridge
    )
    ox, ov = spec.order
    d = _core.fit_surface(x, v, r, options=spec)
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
        selection=selection,
        message=f"minimum-norm solution of a rank-deficient design (rank {d['rank']} of {p})"
        if d["min_norm"]
        else "ok",
    )


@dataclass(frozen=True, eq=False)
class BatchFit(ItemResults):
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


@checked
def identify_batch(
    x,
    v,
    r,
    *,
    model: str = "chebyshev",
    order=(3, 3),
    basis: str = "chebyshev",
    ranges: NormalizationRanges | tuple | None = None,
    rank_deficient: str = "error",
    rcond: float | None = None,
    ridge: float = 0.0,
    dt: float | None = None,
    n_stops: int = 16,
    thresholds=None,
    mass: float = 1.0,
    options: dict | None = None,
    n_threads: int = 0,
) -> BatchFit | LawBatchFit:
    """Fit every row of the (n, T) arrays ``x``, ``v``, ``r`` in parallel (GIL released).

    Options as in :func:`identify`; one bad record gets a status, the others go on. The
    Prandtl-Ishlinskii class uses one threshold grid for the whole batch (over the largest
    ``|x|`` of all records, unless ``thresholds`` is given), so that weights are comparable.
    Results do not depend on ``n_threads``."""
    model = _model_class(model)
    x = as_float_array("x", x, ndim=2)
    v = as_float_array("v", v, ndim=2)
    r = as_float_array("r", r, ndim=2)
    n_threads = as_count("n_threads", n_threads, minimum=0, maximum=4096)
    if x.shape != v.shape or x.shape != r.shape:
        raise InvalidArgumentError(f"invalid v, r: shapes {v.shape}, {r.shape} must equal x's {x.shape}")
    if model != "chebyshev":
        opts, selection = _law_options(
            model, x, dt=dt, n_stops=n_stops, thresholds=thresholds, mass=mass, options=options, v=v, r=r, ridge=ridge
        )
        d = _core.fit_law_batch(x, v, r, opts, n_threads)
        return LawBatchFit(
            model=model,
            parameter_names=tuple(d["parameter_names"]),
            parameters=d["parameters"],
            standard_errors=d["standard_errors"],
            nmse=d["nmse"],
            eps=d["eps"],
            censored=d["censored"],
            unsaturated=d["unsaturated"],
            thresholds=np.array(opts.thresholds),
            mass=opts.mass,
            status=d["status"],
            messages=d["messages"],
            selection=selection,
            identified_range=np.column_stack([x.min(axis=1), x.max(axis=1), v.min(axis=1), v.max(axis=1)]),
        )
    spec = SurfaceFitOptions.build(
        order=order, basis=basis, ranges=ranges, rank_deficient=rank_deficient, rcond=rcond, ridge=ridge
    )
    ox, ov = spec.order
    d = _core.fit_batch(x, v, r, options=spec, n_threads=n_threads)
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
