"""Driving identified models under loads they were not identified with (docs/theory/prediction.md):
:func:`simulate_identified` integrates ``m a + rhat(x, v) = f(t)`` for each identified
surface with the same event-free RK4 as the BLH element. A cubic surface can run away
outside the range it was fitted on: each model reports a status (ok, or diverged with the
time), and diverged histories are NaN, never inf and never dropped.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .. import _core
from .._arrays import as_count, as_finite_float, as_float_array, checked
from .._result import STATUS_CODES, ItemResults, SingleResult
from ..ensemble import EnsembleResult
from ..exceptions import InvalidArgumentError
from ..identification import BatchFit, LawBatchFit, LawFit, RestoringForceFit
from ..loads import Load, for_mass, resolve_duration
from ..simulation import IntegratorOptions

__all__ = [
    "PREDICTORS",
    "QUANTITIES",
    "Comparison",
    "IdentifiedResponse",
    "Prediction",
    "compare",
    "predict",
    "simulate_identified",
]


@dataclass(frozen=True, eq=False)
class IdentifiedResponse(ItemResults):
    """Responses of n identified models: histories (n, T) [m, m/s, m/s^2, N], NaN rows
    for diverged models; ``status`` 0 ok / 2 diverged or failed, ``messages``,
    ``divergence_time`` [s] (NaN when the model did not diverge); the quantities engineers
    read, per model (n,): ``peak_x`` [m] (events between samples included),
    ``residual_x`` [m] (x at the end of the record), ``hysteretic_energy`` [J] (for a
    surface model, all the work done on it). Two flags per model, never conflated:
    diverged (``status`` 2) and ``extrapolated`` (the response left the range of states
    the model was identified on; kept, with ``extrapolation_time`` [s], NaN if never)."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    r: np.ndarray
    status: np.ndarray
    messages: list
    divergence_time: np.ndarray
    peak_x: np.ndarray
    residual_x: np.ndarray
    hysteretic_energy: np.ndarray
    extrapolated: np.ndarray | None = None
    extrapolation_time: np.ndarray | None = None

    def with_extrapolation(self, ranges, *, margin: float = 0.05) -> IdentifiedResponse:
        """This response with the extrapolation flags against the identified ``ranges``
        (n, 4) as (x_min, x_max, v_min, v_max): the first time x or v leaves its range by
        more than ``margin`` of the range's half-width (a model that reproduces its own
        record overshoots the record's extremes by its small fit error)."""
        r = np.atleast_2d(np.asarray(ranges, dtype=float)).copy()
        for lo, hi in ((0, 1), (2, 3)):
            pad = margin * 0.5 * (r[:, hi] - r[:, lo])
            r[:, lo] -= pad
            r[:, hi] += pad
        with np.errstate(invalid="ignore"):
            out = (
                (self.x < r[:, [0]]) | (self.x > r[:, [1]]) | (self.v < r[:, [2]]) | (self.v > r[:, [3]])
            ) & np.isfinite(self.x)
        first = np.argmax(out, axis=1)
        hit = out[np.arange(out.shape[0]), first]
        time_ = np.where(hit, self.t[first], np.nan)
        return dataclasses.replace(self, extrapolated=hit, extrapolation_time=time_)

    @property
    def n_diverged(self) -> int:
        return int(np.sum(~self.ok))


@dataclass(frozen=True)
class _SurfaceSet:
    """Chebyshev surfaces that no fit produced (resampled from a PCE, or a mean model)."""

    order: tuple[int, int]
    chebyshev: np.ndarray
    ranges: np.ndarray

    @property
    def status(self) -> np.ndarray:
        return np.zeros(self.chebyshev.shape[0], dtype=np.uint8)


def _surfaces(models):
    if isinstance(models, _SurfaceSet):
        return "chebyshev", models.order, models.chebyshev, models.ranges, models.status
    if isinstance(models, RestoringForceFit):
        return (
            models.basis,
            models.order,
            models.coefficients.reshape(1, -1),
            np.array([models.ranges.as_tuple()]),
            np.array([0]),
        )
    if isinstance(models, (EnsembleResult, BatchFit)):
        if models.chebyshev is None:
            raise InvalidArgumentError("invalid models: the ensemble was run without a fit (fit=False)")
        n = models.chebyshev.shape[0]
        return "chebyshev", models.order, models.chebyshev.reshape(n, -1), models.ranges, models.status
    raise InvalidArgumentError(
        f"invalid models: must be a RestoringForceFit, BatchFit or EnsembleResult, got {type(models).__name__}"
    )


@checked
def simulate_identified(
    models,
    load: Load,
    *,
    mass: float = 1.0,
    duration: float | None = None,
    dt: float = 0.01,
    form: str = "physical",
    divergence_limit: float = 3.0,
    options: IntegratorOptions | None = None,
    realizations: str = "shared",
    n_threads: int = 0,
) -> IdentifiedResponse:
    """Drive identified surfaces from rest under ``load``.

    Parameters
    ----------
    models : RestoringForceFit, BatchFit, EnsembleResult, LawFit or LawBatchFit
        The identified models: surfaces (an ensemble's per-sample fits) or laws with
        memory; models whose fit failed are reported with their original status and NaN
        histories.
    load : Load
    mass : float
        m [kg] of the identified model (the paper's unit mass by default).
    form : {"physical", "chebyshev", "normalized"}
        Evaluate the physical power series (default: fewest operations; its rounding
        amplification is checked when the model is built) or the Chebyshev form on the
        normalized states (best conditioned, about 15 % slower).
    divergence_limit : float
        A response counts as diverged once ``|x - x_mid|`` or ``|v - v_mid|`` exceeds this many
        fitted half-ranges (>= 1; ``inf``: only non-finite states).
    realizations : {"shared", "per_sample"}
        With a random load, "per_sample" drives model i with realization ``start + i``
        (``start`` of the ensemble the models came from), the one its BLH sample saw.
    """
    if not isinstance(load, Load):
        raise InvalidArgumentError(
            f"invalid load: must be a blh_rs load (SweptSine, Harmonic, KanaiTajimi, ...), got {type(load).__name__}"
        )
    options = IntegratorOptions() if options is None else options
    mass = as_finite_float("mass", mass)
    load = for_mass(load, mass)
    duration = resolve_duration(load, duration)
    n_threads = as_count("n_threads", n_threads, minimum=0, maximum=4096)
    if isinstance(models, (LawFit, LawBatchFit)):
        if realizations != "shared":
            raise InvalidArgumentError("invalid realizations: laws with memory are driven by one shared load")
        out = _simulate_laws(models, load, mass, duration, dt, options, n_threads)
        return out if models.identified_range is None else out.with_extrapolation(models.identified_range)
    basis, order, coef, ranges, prior = _surfaces(models)
    prior = np.asarray(prior)
    good = prior == 0
    limit = float(divergence_limit)
    if realizations not in ("shared", "per_sample"):
        raise InvalidArgumentError(f"invalid realizations = {realizations!r}: must be 'shared' or 'per_sample'")
    if realizations == "per_sample" and not good.all():
        raise InvalidArgumentError("invalid models: per-sample realizations need every model's fit to be ok")
    start = getattr(models, "start", 0)
    d = _core.simulate_surfaces(
        coefficients=np.ascontiguousarray(coef[good]),
        ranges=np.ascontiguousarray(ranges[good]),
        basis=basis,
        order=tuple(order),
        mass=mass,
        load=load,
        duration=as_finite_float("duration", duration),
        dt=as_finite_float("dt", dt),
        options=options,
        form=form,
        divergence_limit=limit,
        n_threads=n_threads,
        load_per_sample=realizations == "per_sample",
        first_realization=int(start),
    )
    mid, half = ranges[:, [0, 2]], ranges[:, [1, 3]]
    bounds = np.column_stack(
        [mid[:, 0] - half[:, 0], mid[:, 0] + half[:, 0], mid[:, 1] - half[:, 1], mid[:, 1] + half[:, 1]]
    )
    return _response(d, prior).with_extrapolation(bounds)


def _response(d: dict, prior: np.ndarray) -> IdentifiedResponse:
    """The response of all models, from the core's output for those whose prior status is
    0 (the others keep their status and get NaN)."""
    good = prior == 0
    n, m = prior.shape[0], d["t"].shape[0]
    if good.all():  # no copy of the (n, T) histories in the common case
        full = {k: d[k] for k in ("x", "v", "a", "r")}
    else:
        full = {k: np.full((n, m), np.nan) for k in ("x", "v", "a", "r")}
        for k in full:
            full[k][good] = d[k]
    status = prior.astype(np.uint8).copy()
    status[good] = d["status"]
    messages = ["fit failed before prediction"] * n
    for i, msg in zip(np.flatnonzero(good), d["messages"]):
        messages[i] = msg
    per_model = {}
    for k in ("divergence_time", "peak_x", "residual_x", "hysteretic_energy"):
        per_model[k] = np.full(n, np.nan)
        per_model[k][good] = d[k]
    return IdentifiedResponse(d["t"], full["x"], full["v"], full["a"], full["r"], status, messages, **per_model)


def _simulate_laws(models, load, mass, duration, dt, options, n_threads) -> IdentifiedResponse:
    if isinstance(models, LawFit):
        params, prior = models.parameters.reshape(1, -1), np.array([0 if models.ok else models.status])
    else:
        params, prior = models.parameters, np.asarray(models.status)
    good = prior == 0
    if models.model == "blh":
        mass = models.mass
    d = _core.simulate_laws(
        model=models.model,
        parameters=np.ascontiguousarray(params[good]),
        thresholds=[float(t) for t in models.thresholds],
        mass=mass,
        load=load,
        duration=as_finite_float("duration", duration),
        dt=as_finite_float("dt", dt),
        options=options,
        n_threads=n_threads,
    )
    return _response(d, prior)


# ---------------------------------------------------------------------------------------
# Predictors compared with the truth (docs/theory/prediction.md)

PREDICTORS = ("identified", "pce", "mean", "response_pce")
PREDICTOR_LABELS = {
    "identified": "each sample's identified model",
    "pce": "PCE of the identified C_ij and ranges, resampled",
    "mean": "the mean identified model",
    "response_pce": "PCE of x(t) from true simulations at NISP nodes",
    "blh": "each sample's identified BLH element",
    "prandtl_ishlinskii": "each sample's identified Prandtl-Ishlinskii law",
    "bouc_wen": "each sample's identified Bouc-Wen law",
    "blh_pce": "PCE of the identified BLH parameters, resampled",
    "prandtl_ishlinskii_pce": "PCE of the identified Prandtl-Ishlinskii parameters, resampled",
    "bouc_wen_pce": "PCE of the identified Bouc-Wen parameters, resampled",
}

#: Per-sample quantities engineers read, compared between truth and each predictor:
#: peak ``|x|`` [m], residual displacement x(T) [m], ductility peak ``|x|`` / x_y of the true sample,
#: hysteretic energy [J].
QUANTITIES = ("peak_x", "residual_x", "ductility", "hysteretic_energy")


@dataclass(frozen=True, eq=False)
class Comparison(SingleResult):
    """Metrics of one predicted ensemble against the true one.

    ``coverage``: at each time the fraction of true samples inside the predicted 5-95 %
    band, averaged over time (0.90 is perfect calibration), counting every diverged model
    as a prediction that covers nothing: the band of the models that did not diverge,
    times (1 - ``divergent_fraction``); ``coverage_t`` per time, likewise.
    ``coverage_survivors``: the same over the survivors alone (shown beside, never as the
    headline). ``mean_error`` and ``std_error``: relative L2 errors of E[x(t)] and
    sigma_x(t) over the models that did not diverge (with ``divergent_fraction`` beside
    them); ``ks_xrms``: the Kolmogorov-Smirnov distance between the x_RMS distributions;
    ``true_simulations``: how many true (BLH) simulations the predictor needed."""

    mean_error: float
    std_error: float
    coverage: float
    coverage_t: np.ndarray
    ks_xrms: float
    divergent_fraction: float
    true_simulations: int
    n_predicted: int
    coverage_survivors: float
    #: per quantity of ``QUANTITIES``: relative errors of its mean and standard deviation
    #: over the ensemble, {"peak_x": (mean_error, std_error), ...} (survivors)
    quantities: dict = field(default_factory=dict)
    #: 0; the message says how many predicted models diverged
    status: int = 0
    message: str = "ok"


@checked
def compare(
    truth, predicted, *, true_simulations: int = 0, n_diverged: int = 0, band_tolerance: float = 1e-3
) -> Comparison:
    """Compare predicted histories (m, T) with true ones (n, T). NaN rows of the prediction
    (diverged models) and ``n_diverged`` models not in ``predicted`` are counted as
    diverged: outside every band in ``coverage``, excluded from the other statistics.

    ``band_tolerance``: a true value within this fraction of the truth's largest standard
    deviation max_t sigma_true(t) of the band counts as inside. Where every sample responds
    alike (before the first yield, all samples of a case that randomizes k2 coincide) the
    band has zero width, and a prediction exact to rounding would otherwise count as a miss;
    0 gives the strict count."""
    from scipy.stats import ks_2samp

    truth = as_float_array("truth", truth, ndim=2)
    pred = as_float_array("predicted", predicted, ndim=2)
    if pred.shape[1] != truth.shape[1]:
        raise InvalidArgumentError(
            f"invalid predicted: shape {pred.shape} must be (m, {truth.shape[1]}) like the truth {truth.shape}"
        )
    finite = np.all(np.isfinite(pred), axis=1)
    n_bad = int((~finite).sum()) + n_diverged
    pred = pred[finite]
    truth = truth[np.all(np.isfinite(truth), axis=1)]
    if pred.shape[0] == 0:
        nan = float("nan")
        return Comparison(
            nan,
            nan,
            0.0,
            np.zeros(truth.shape[1]),
            1.0,
            1.0,
            true_simulations,
            0,
            0.0,
            status=STATUS_CODES["simulation"],
            message=f"every one of the {n_bad} predicted models diverged or failed",
        )

    def rel(a, b):
        nb = np.linalg.norm(b)
        return float(np.linalg.norm(a - b) / nb) if nb > 0 else float(np.linalg.norm(a - b))

    m_t, s_t = truth.mean(axis=0), truth.std(axis=0, ddof=1)
    m_p = pred.mean(axis=0)
    s_p = pred.std(axis=0, ddof=1) if pred.shape[0] > 1 else np.zeros_like(m_p)
    tol = as_finite_float("band_tolerance", band_tolerance)
    if not tol >= 0:
        raise InvalidArgumentError(f"invalid band_tolerance = {tol}: must be >= 0")
    tol *= float(np.max(s_t)) if s_t.size and np.all(np.isfinite(s_t)) else 0.0
    lo, hi = np.percentile(pred, [5, 95], axis=0)
    cov_t = np.mean((truth >= lo - tol) & (truth <= hi + tol), axis=0)
    xr_t = np.sqrt(np.mean(truth**2, axis=1))
    xr_p = np.sqrt(np.mean(pred**2, axis=1))
    ks = float(ks_2samp(xr_p, xr_t).statistic)
    total = pred.shape[0] + n_bad
    alive = pred.shape[0] / total
    return Comparison(
        rel(m_p, m_t),
        rel(s_p, s_t),
        float(cov_t.mean()) * alive,
        cov_t * alive,
        ks,
        n_bad / total,
        true_simulations,
        pred.shape[0],
        float(cov_t.mean()),
        message=f"{n_bad} of {total} predicted models diverged or failed" if n_bad else "ok",
    )


@dataclass(frozen=True, eq=False)
class Prediction(SingleResult):
    """The true ensemble under the new load and each predictor's ensemble and metrics."""

    t: np.ndarray
    truth: np.ndarray
    predicted: dict
    comparisons: dict
    divergence_times: dict
    options: dict
    #: intrusive Galerkin of the identified model's PCE (one-germ cases), or None
    galerkin: dict | None = None
    #: hysteresis loops (x, r) under the new load of the first sample: "truth" and each
    #: per-sample predictor
    loops: dict = field(default_factory=dict)
    #: 0 (a failed prediction raises)
    status: int = 0
    message: str = "ok"


def _pce_surfaces(case, ens, n: int, seed: int, degree: int):
    """Resample identified surfaces from PCEs (regression, truncated basis) of every
    Chebyshev coefficient and of the four normalization ranges."""
    from . import pce as _pce

    g = _pce.germ(case)
    basis = _pce.ChaosBasis(g.families("truncated"), degree)
    ok = ens.ok
    xi = g.from_params(ens.params)[ok]
    targets = np.column_stack([ens.chebyshev.reshape(ens.n, -1)[ok], ens.ranges[ok]])
    model = _pce.regress(xi, targets, basis, germ_=g, loo=False)
    draws = model.sample(n, seed=seed)
    p = ens.chebyshev[0].size
    cheb, ranges = draws[:, :p], draws[:, p:]
    ranges[:, 1] = np.abs(ranges[:, 1])
    ranges[:, 3] = np.abs(ranges[:, 3])
    return cheb, ranges


def _law_coordinates(model: str, p: np.ndarray):
    """Unconstrained coordinates of a class's parameter vectors, and the way back, so that
    a resampled vector always satisfies the class's constraints. Non-negative parameters
    go to log(p + delta) (delta: 1e-3 of the parameter's median positive value, so that a
    weight at its bound 0 stays finite); Bouc-Wen also maps alpha in [0, 1] by a logit and
    (beta, gamma) with ``|gamma|`` <= beta to (log(beta + gamma), atanh(gamma / beta))."""
    import warnings

    positive = np.where(p > 0, p, np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a column with no positive value
        delta = 1e-3 * np.nan_to_num(np.nanmedian(positive, axis=0), nan=1.0)
    delta = np.where(delta > 0, delta, 1e-300)

    def fwd_log(q):
        return np.log(np.maximum(q, 0.0) + delta[: q.shape[1]])

    def back_log(t):
        return np.maximum(np.exp(t) - delta[: t.shape[1]], 0.0)

    if model != "bouc_wen":
        return fwd_log(p), back_log
    eps = 1e-9

    def fwd(q):
        k, alpha, beta, gamma, n, c = q.T
        a = np.clip(alpha, eps, 1 - eps)
        return np.column_stack(
            [
                np.log(k),
                np.log(a / (1 - a)),
                np.log(beta + gamma),
                np.arctanh(np.clip(gamma / beta, -1 + eps, 1 - eps)),
                np.log(np.maximum(n - 1, eps)),
                np.log(c + delta[5]),
            ]
        )

    def back(t):
        total, ratio = np.exp(t[:, 2]), np.tanh(t[:, 3])
        beta = total / (1 + ratio)
        return np.column_stack(
            [
                np.exp(t[:, 0]),
                1 / (1 + np.exp(-t[:, 1])),
                beta,
                total - beta,
                1 + np.exp(t[:, 4]),
                np.maximum(np.exp(t[:, 5]) - delta[5], 0.0),
            ]
        )

    return fwd(p), back


def _law_nodes(case, degree: int, n_nodes: int):
    """The case's parameters at the tensor Gauss nodes of its germ, their weights."""
    from . import pce as _pce

    g = _pce.germ(case)
    b = _pce.ChaosBasis(g.families("truncated"), degree)
    grid, weights = _pce.gauss_grid(g, b, n_nodes)
    return g.to_params(grid, case.base), weights, b


def _envelope(ranges) -> np.ndarray:
    """(x_min, x_max, v_min, v_max) covering every row of ``ranges``."""
    r = np.atleast_2d(np.asarray(ranges, dtype=float))
    return np.array([np.nanmin(r[:, 0]), np.nanmax(r[:, 1]), np.nanmin(r[:, 2]), np.nanmax(r[:, 3])])


LAW_PCE_METHODS = ("regression", "projection", "nisp")


def _pce_laws(case, params, fits, n: int, seed: int, degree: int, method: str = "regression", weights=None):
    """Resample a class's parameter vectors from a PCE (truncated basis) over the case's
    germ, in coordinates that keep the class's constraints (:func:`_law_coordinates`),
    with coefficients by regression or projection on the ensemble's samples, or by
    spectral projection (``method="nisp"``: ``params`` and ``fits`` are then the Gauss
    nodes' and ``weights`` their quadrature weights). Each sample's estimation standard
    error, where the class gives one, is carried in as Gaussian scatter of its median
    relative size on the coordinates. Returns the resampled parameters (n, p)."""
    from . import pce as _pce

    g = _pce.germ(case)
    basis = _pce.ChaosBasis(g.families("truncated"), degree)
    ok = fits.ok
    p = fits.parameters[ok]
    theta, back = _law_coordinates(fits.model, p)
    xi = g.from_params(params)[ok]
    if method == "regression":
        model = _pce.regress(xi, theta, basis, germ_=g, loo=False)
    elif method == "projection":
        # projected about the sample mean: a coordinate that does not vary (a parameter the
        # case keeps fixed) then gets no spurious higher modes from the sample means of
        # psi_alpha, which are O(1 / sqrt(n)) and not 0
        center = theta.mean(axis=0)
        model = _pce.project(xi, theta - center, basis, germ_=g)
        return _resample(model, center, n, seed, fits, ok, back)
    else:
        if not ok.all():
            raise InvalidArgumentError(f"invalid case: the {fits.model} fit failed at {int((~ok).sum())} Gauss nodes")
        model = _pce.spectral_projection(basis, g, xi, weights, theta)
    return _resample(model, 0.0, n, seed, fits, ok, back)


def _resample(model, center, n: int, seed: int, fits, ok, back) -> np.ndarray:
    """n draws of an expansion of a class's coordinates (plus ``center``), with each
    sample's estimation scatter, back in parameters."""
    draws = model.sample(n, seed=seed) + center
    p = fits.parameters[ok]
    se = fits.standard_errors[ok]
    scatter = np.zeros(p.shape[1])
    if not np.all(np.isnan(se)):
        import warnings

        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            scatter = np.nan_to_num(np.nanmedian(se / np.maximum(np.abs(p), 1e-300), axis=0))
    rng = np.random.default_rng(seed + 1)
    return back(draws + rng.normal(size=draws.shape) * scatter)


def _quantity_errors(true_q: dict, pred_q: dict) -> dict:
    """Relative errors of the mean and the standard deviation of each quantity."""
    out = {}
    for k in QUANTITIES:
        a, b = np.asarray(pred_q[k], float), np.asarray(true_q[k], float)
        a, b = a[np.isfinite(a)], b[np.isfinite(b)]
        if a.size < 2 or b.size < 2:
            out[k] = (float("nan"), float("nan"))
            continue
        scale_m = max(abs(b.mean()), b.std(ddof=1), 1e-300)
        out[k] = (
            float(abs(a.mean() - b.mean()) / scale_m),
            float(abs(a.std(ddof=1) - b.std(ddof=1)) / max(b.std(ddof=1), 1e-300)),
        )
    return out


@checked
def predict(
    case,
    load: Load,
    *,
    n: int = 2000,
    seed: int = 0,
    predictors=PREDICTORS,
    models=(),
    n_stops: int | str = "cv",
    truth: str = "blh",
    law_pce: str = "regression",
    duration: float = 20.0,
    dt: float = 0.01,
    identification_load: Load | None = None,
    identification_duration: float = 5.0,
    order=(3, 3),
    degree: int = 3,
    n_resample: int | None = None,
    nisp_nodes: int = 6,
    divergence_limit: float = 3.0,
    mass: float = 1.0,
    galerkin: bool = True,
    galerkin_degree: int = 2,
    n_threads: int = 0,
) -> Prediction:
    """Identify every sample under the identification load (default: the paper's sweep),
    then predict the response under ``load`` with each predictor and compare with the
    true BLH ensemble under ``load``.

    Predictors: "identified" (each sample's model), "pce" (a PCE of C_ij and the ranges
    over the germ, resampled at ``n_resample``), "mean" (the mean model alone), and
    "response_pce" (a PCE of x(t) from ``nisp_nodes`` true simulations under ``load``; no
    identification at all). For one-germ cases, ``galerkin`` adds the intrusive route
    (Eq. 7) on the same identified model (coefficients and response of degree
    ``galerkin_degree``) and compares it with the non-intrusive one. The coupled modes
    represent every value of the germ, so a random cubic model that runs away anywhere on
    the germ's Gauss nodes makes the Galerkin system diverge; that is reported as its status.

    ``models`` adds the classes with memory as predictors ("blh", "prandtl_ishlinskii" or
    "pi", "bouc_wen"; docs/theory/memory.md): each sample's law of that class, identified
    from the same record (Prandtl-Ishlinskii with ``n_stops`` stops on one shared grid;
    "cv" chooses K by hold-out cross-validation on up to 20 of the records, and the choice
    is kept in ``options["stop_selection"]``), is driven under ``load``. Every predictor
    is also compared on the per-sample quantities of ``QUANTITIES``.

    With "pce" among the predictors, each class with memory also gets "<class>_pce": a
    PCE of its parameter vector resampled in constraint-keeping coordinates, with
    coefficients by ``law_pce`` = "regression" or "projection" on the identified samples,
    or "nisp" (spectral projection: the truth simulated and the class identified at
    ``nisp_nodes`` Gauss nodes per germ only).

    ``truth="bouc_wen"`` makes the true oscillators the BLH-equivalent Bouc-Wen laws of the
    same draws (see :func:`run_ensemble`), both for identification and under ``load``; the
    "response_pce" predictor and the Galerkin route, which simulate BLH elements, are then
    left out.
    """
    from ..ensemble import run_ensemble
    from ..identification import _model_class, identify_batch
    from ..loads import SweptSine
    from . import pce as _pce

    if isinstance(predictors, str):
        predictors = (predictors,)
    bad = [p for p in predictors if p not in PREDICTORS]
    if bad:
        raise InvalidArgumentError(f"invalid predictors: {bad[0]!r} is not one of {', '.join(PREDICTORS)}")
    if isinstance(models, str):
        models = (models,)
    models = tuple(_model_class(m) for m in models)
    if "chebyshev" in models:
        raise InvalidArgumentError(
            "invalid models: 'chebyshev' is the 'identified' predictor; list classes with memory"
        )
    if law_pce not in LAW_PCE_METHODS:
        raise InvalidArgumentError(f"invalid law_pce = {law_pce!r}: must be one of {', '.join(LAW_PCE_METHODS)}")
    if not isinstance(load, Load):
        raise InvalidArgumentError(f"invalid load: must be a blh_rs load, got {type(load).__name__}")
    law = truth  # the name is the public keyword; below, truth is the true x(t)
    if law not in ("blh", "bouc_wen"):
        raise InvalidArgumentError(f"invalid truth = {law!r}: must be 'blh' or 'bouc_wen'")
    if law == "bouc_wen":
        predictors = tuple(p for p in predictors if p != "response_pce")
        galerkin = False
    id_load = SweptSine.paper() if identification_load is None else identification_load
    ident = dict(n=n, seed=seed, duration=identification_duration, dt=dt, n_threads=n_threads, truth=law)
    ident_nodes = dict(duration=identification_duration, dt=dt, n_threads=n_threads, truth=law)
    ens = run_ensemble(case, id_load, order=order, **ident)
    true = run_ensemble(
        case, load, n=n, seed=seed, duration=duration, dt=dt, fit=False, sink="records", n_threads=n_threads, truth=law
    )
    truth = true.records["x"][true.ok]
    # samples whose parameters have no model of the truth's law (status 1: a Bouc-Wen truth
    # with k2 > k1) exist in no ensemble: they are left out of every comparison, not counted
    # as diverged predictions
    exists = ens.status != 1
    true_q = {
        "peak_x": true.summaries["peak_x"][true.ok],
        "residual_x": truth[:, -1],
        "ductility": true.summaries["peak_x"][true.ok] / true.params[true.ok, 1],
        "hysteretic_energy": true.summaries["hysteretic_energy"][true.ok],
    }
    x_y = ens.params[:, 1]
    first = int(np.flatnonzero(true.ok)[0]) if true.ok.any() else 0
    loops = {"truth": (true.records["x"][first], true.records["r"][first])}

    def quantities_of(out):
        return {
            "peak_x": out.peak_x,
            "residual_x": out.residual_x,
            "ductility": out.peak_x / x_y,
            "hysteretic_energy": out.hysteretic_energy,
        }

    kw = dict(mass=mass, duration=duration, dt=dt, divergence_limit=divergence_limit, n_threads=n_threads)
    predicted, comparisons, div_times = {}, {}, {}
    records, stop_selection, fit_summary = None, None, {}
    if models:
        id_ens = run_ensemble(case, id_load, fit=False, sink="records", **ident)
        records, id_status = id_ens.records, id_ens.status
    for name in models:
        fits = identify_batch(
            records["x"],
            records["v"],
            records["r"],
            model=name,
            dt=dt,
            n_stops=n_stops,
            mass=mass,
            n_threads=n_threads,
        )
        # a sample that failed before identification keeps its own status
        fits = dataclasses.replace(fits, status=np.where(id_status == 0, fits.status, id_status).astype(np.uint8))
        if getattr(fits, "selection", None) is not None:
            stop_selection = fits.selection
        fit_summary[name] = dict(
            eps_median=float(np.nanmedian(fits.eps)) if fits.ok.any() else float("nan"),
            eps_p95=float(np.nanpercentile(fits.eps, 95)) if fits.ok.any() else float("nan"),
            censored_fraction=float(np.mean(fits.censored)),
            failed=int(np.sum(~fits.ok)),
        )
        out = simulate_identified(fits, load, mass=mass, duration=duration, dt=dt, n_threads=n_threads)
        if "pce" in predictors and fits.ok.sum() > 2 * len(case.random) + 2:
            n_draws = n if n_resample is None else n_resample
            if law_pce == "nisp":
                node_params, node_weights, _ = _law_nodes(case, degree, nisp_nodes)
                node_ens = run_ensemble(
                    node_params, id_load, fit=False, model=name, n_stops=len(fits.thresholds) or 16, **ident_nodes
                )
                base = node_ens.law_fits
                resampled = _pce_laws(case, node_params, base, n_draws, seed, degree, "nisp", node_weights)
            else:
                base = fits
                resampled = _pce_laws(case, ens.params, fits, n_draws, seed, degree, law_pce)
            pce_fits = dataclasses.replace(
                base,
                parameters=resampled,
                standard_errors=np.full_like(resampled, np.nan),
                status=np.zeros(resampled.shape[0], dtype=np.uint8),
                nmse=np.full(resampled.shape[0], np.nan),
                eps=np.full(resampled.shape[0], np.nan),
                censored=np.zeros(resampled.shape[0], dtype=bool),
                messages=["resampled"] * resampled.shape[0],
                # a resampled model was identified on no record: the envelope of the ranges
                identified_range=np.tile(_envelope(base.identified_range), (resampled.shape[0], 1)),
            )
            pout = simulate_identified(pce_fits, load, mass=mass, duration=duration, dt=dt, n_threads=n_threads)
            predicted[f"{name}_pce"] = pout.x
            div_times[f"{name}_pce"] = pout.divergence_time
            comparisons[f"{name}_pce"] = compare(truth, pout.x, true_simulations=n)
        predicted[name] = out.x
        div_times[name] = out.divergence_time
        loops[name] = (out.x[first], out.r[first])
        c = compare(truth, out.x[exists], true_simulations=n)
        comparisons[name] = dataclasses.replace(c, quantities=_quantity_errors(true_q, quantities_of(out)))

    def _drive_surfaces(cheb, ranges) -> IdentifiedResponse:
        # the fitted Chebyshev coefficients, in their own form (PCE and mean models have
        # no physical form computed)
        return simulate_identified(_SurfaceSet(tuple(ens.order), cheb, ranges), load, form="chebyshev", **kw)

    for name in predictors:
        q = None
        if name == "identified":
            out = simulate_identified(ens, load, **kw)
            x, sims, div = out.x, n, out.divergence_time
            q = quantities_of(out)
            loops[name] = (out.x[first], out.r[first])
        elif name == "pce":
            cheb, ranges = _pce_surfaces(case, ens, n if n_resample is None else n_resample, seed, degree)
            d = _drive_surfaces(cheb, ranges)
            x, sims, div = d.x, n, d.divergence_time
        elif name == "mean":
            ok = ens.ok
            cheb = np.nanmean(ens.chebyshev[ok], axis=0).reshape(1, -1)
            ranges = np.nanmean(ens.ranges[ok], axis=0).reshape(1, -1)
            d = _drive_surfaces(cheb, ranges)
            x, sims, div = d.x, n, d.divergence_time
        else:
            p, nodes = _pce.nisp(
                case,
                "x(t)",
                degree=nisp_nodes - 1,
                n_nodes=nisp_nodes,
                load=load,
                duration=duration,
                dt=dt,
                order=order,
                n_threads=n_threads,
            )
            x = p.sample(n, seed=seed)
            sims, div = nodes.n, np.full(n, np.nan)
        predicted[name] = x
        div_times[name] = div
        c = compare(truth, x[exists] if name == "identified" else x, true_simulations=sims)
        if q is not None:
            c = dataclasses.replace(c, quantities=_quantity_errors(true_q, q))
        comparisons[name] = c
    gal = None
    if galerkin and len(case.random) == 1:
        gal = _galerkin_predictor(
            case, ens, load, truth, predicted.get("pce"), degree=galerkin_degree, mass=mass, duration=duration, dt=dt
        )
    opts = dict(
        n=n,
        seed=seed,
        duration=duration,
        dt=dt,
        degree=degree,
        nisp_nodes=nisp_nodes,
        divergence_limit=divergence_limit,
        load=repr(load),
        identification_load=repr(id_load),
        case=getattr(case, "name", "custom"),
        models=models,
        truth=law,
        n_stops=n_stops if stop_selection is None else stop_selection["n_stops"],
        stop_selection=stop_selection,
        fits=fit_summary,
    )
    return Prediction(true.t, truth, predicted, comparisons, div_times, opts, gal, loops)


def _galerkin_predictor(case, ens, load, truth, pce_samples, *, degree, mass, duration, dt) -> dict:
    """Eq. 7's intrusive route on the identified model: a PCE of the physical a_mn in the
    one germ, projected and integrated for the response modes; compared with the truth and
    with the non-intrusive (resampled PCE) predictor."""
    from . import galerkin as _gal
    from . import pce as _pce

    g = _pce.germ(case)
    basis = _pce.ChaosBasis(g.families("truncated"), degree)
    ok = ens.ok
    coef = _pce.regress(g.from_params(ens.params)[ok], ens.physical[ok].reshape(int(ok.sum()), -1), basis, loo=False)
    out = {"status": "ok"}
    try:
        res = _gal.galerkin(coef, ens.order, load, degree=degree, mass=mass, duration=duration, dt=dt)
    except InvalidArgumentError as exc:
        return {"status": f"diverged: {exc}"}
    if res.modes.shape[1] != truth.shape[1] or not np.all(np.isfinite(res.modes)):
        return {"status": "diverged: the Galerkin modes did not reach the end of the record"}

    def rel(a, b):
        return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))

    out.update(
        mean=res.mean,
        std=res.std,
        mean_error=rel(res.mean, truth.mean(axis=0)),
        std_error=rel(res.std, truth.std(axis=0, ddof=1)),
    )
    if pce_samples is not None:
        good = pce_samples[np.all(np.isfinite(pce_samples), axis=1)]
        if good.shape[0] > 1:
            out.update(vs_pce_mean=rel(res.mean, good.mean(axis=0)), vs_pce_std=rel(res.std, good.std(axis=0, ddof=1)))
    return out
