"""Monte Carlo ensembles (docs/theory/sampling.md): :func:`run_ensemble`, the paper's cases, results.

Reproducibility: sample i of a run with seed s gets the same parameters whatever the
thread count, the chunking or the sub-range it is run in (each parameter has its own
random stream keyed by seed and name, positioned at i), and the same seed gives the
same x_y draws in case 1 and case 4. ``seed`` is the only source of randomness (a
numpy Generator cannot drive the Rust streams).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from . import _core
from ._arrays import as_count, as_finite_float, as_float_array, as_seed, check_fields, checked
from ._result import STATUS_CODES, STATUS_NAMES, ItemResults
from .distributions import Distribution, TruncatedNormal
from .exceptions import ArgumentTypeError, InvalidArgumentError
from .identification import SurfaceFitOptions
from .loads import BaseExcitation, Load, SweptSine, for_mass, resolve_duration
from .params import PARAMETER_ALIASES, PARAMETER_NAMES, BLHParams
from .simulation import IntegratorOptions

__all__ = [
    "PAPER_CASES",
    "STATUS_NAMES",
    "EnsembleCase",
    "EnsembleResult",
    "paper_case",
    "run_ensemble",
    "sample_parameters",
]


#: The random parameters of each of the paper's cases (Table 1).
PAPER_CASES: dict[int, tuple[str, ...]] = {k: tuple(v) for k, v in _core.PAPER_CASES}


@dataclass(frozen=True)
class EnsembleCase:
    """A base system with some parameters random.

    Parameters
    ----------
    random : mapping of parameter name -> Distribution
        Names from ``PARAMETER_NAMES`` ("x_y" is accepted for "yield_displacement").
    base : BLHParams
        The values of the parameters that are not random.
    name : str
        A label for reports.
    """

    random: Mapping[str, Distribution]
    base: BLHParams = field(default_factory=BLHParams)
    name: str = "custom"

    def __post_init__(self) -> None:
        check_fields(self)
        if not isinstance(self.random, Mapping):
            raise ArgumentTypeError(
                f"invalid random = {self.random!r:.60}: must be a mapping of parameter name to Distribution",
                parameter="random",
            )
        norm = {}
        given = {}
        for key, d in dict(self.random).items():
            k = PARAMETER_ALIASES.get(key, key)
            if k in norm:
                raise InvalidArgumentError(
                    f"invalid random: {given[k]!r} and {key!r} both name {k}; give it once", parameter="random"
                )
            given[k] = key
            if k not in PARAMETER_NAMES:
                raise InvalidArgumentError(
                    f"invalid random parameter {k!r}: must be one of {', '.join(PARAMETER_NAMES)}"
                )
            if not isinstance(d, Distribution):
                raise InvalidArgumentError(
                    f"invalid distribution for {k}: must be a blh_rs Distribution, got {type(d).__name__}"
                )
            norm[k] = d
        object.__setattr__(self, "random", norm)

    def _source(self, seed: int) -> _RandomSource:
        return _RandomSource(self.base, dict(self.random), seed)


@dataclass(frozen=True)
class _RandomSource:
    """What the core reads of a random ensemble: the fixed values, the laws, the seed."""

    base: BLHParams
    random: dict[str, Distribution]
    seed: int


@checked
def paper_case(
    case: int,
    *,
    method: str = "inverse_cdf",
    nominal: BLHParams | None = None,
    cv: float = _core.PAPER_CV,
    lower_fraction: float = _core.PAPER_LOWER_FRACTION,
) -> EnsembleCase:
    """The paper's Table 1 case 1..4: Gaussian parameters with mean = nominal and CV 0.5,
    truncated below at 1 % of the mean. 1: x_y; 2: k1; 3: k2; 4: all three."""
    nominal = BLHParams() if nominal is None else nominal
    which = PAPER_CASES
    if isinstance(case, bool) or case not in which:
        raise InvalidArgumentError(f"invalid case = {case!r}: must be one of 1, 2, 3, 4", parameter="case")
    cv = as_finite_float("cv", cv)
    lower_fraction = as_finite_float("lower_fraction", lower_fraction)
    if not (cv > 0 and math.isfinite(cv)):
        raise InvalidArgumentError(f"invalid cv = {cv}: must be finite and > 0", parameter="cv")
    if not 0 <= lower_fraction < 1:
        raise InvalidArgumentError(
            f"invalid lower_fraction = {lower_fraction}: must be in [0, 1) (a fraction of the mean)",
            parameter="lower_fraction",
        )
    random = {
        name: TruncatedNormal.paper(getattr(nominal, name), cv=cv, lower_fraction=lower_fraction, method=method)
        for name in which[case]
    }
    return EnsembleCase(random=random, base=nominal, name=f"case {case}")


def _source(parameters, seed: int) -> tuple[_RandomSource | np.ndarray, int | None, str]:
    """The core's parameter-source spec, the explicit count, and a label."""
    if isinstance(parameters, EnsembleCase):
        return parameters._source(seed), None, parameters.name
    if isinstance(parameters, BLHParams):
        parameters = [parameters]
    if isinstance(parameters, (list, tuple)) and parameters and all(isinstance(p, BLHParams) for p in parameters):
        arr = np.array([p.as_tuple() for p in parameters])
    else:
        arr = as_float_array("params", parameters, ndim=2)
    if arr.shape[1] != 6:
        raise InvalidArgumentError(
            f"invalid params: must have shape (n, 6) with columns {', '.join(PARAMETER_NAMES)}, got {arr.shape}"
        )
    return arr, arr.shape[0], "explicit"


@checked
def sample_parameters(case: EnsembleCase, n: int, *, seed: int = 0, start: int = 0) -> np.ndarray:
    """Parameters of samples [start, start + n) as an (n, 6) array (NaN rows for draws that fail validation)."""
    n = as_count("n", n, minimum=1)
    start = as_count("start", start, minimum=0)
    src, _, _ = _source(case, as_seed(seed))
    params, _, _ = _core.sample_parameters(src, start=start, stop=start + n)
    return params


@dataclass(frozen=True, eq=False)
class EnsembleResult(ItemResults):
    """Per-sample arrays of an ensemble run over samples [start, start + n).

    ``params`` (n, 6) in ``PARAMETER_NAMES`` order; ``status`` (n,) codes of
    ``STATUS_NAMES`` with ``messages``; ``summaries`` name -> (n,); the fit forms
    ``chebyshev``, ``normalized``, ``physical`` (n, I+1, J+1) and ``ranges`` (n, 4) as
    (x_mid, x_half, v_mid, v_half); ``nmse``, ``eps``, ``rank``, ``condition`` (n,; the
    design's condition number estimated from the Cholesky factor, as a rule between the
    exact value and sqrt(p) times it, or exact where the fit took QR;
    docs/theory/identification.md);
    with ``sink="records"`` the time histories (n, T). Values of samples whose status is not
    ok are NaN, never silently dropped: use ``ok``.
    """

    case: str
    seed: int
    start: int
    t: np.ndarray
    f: np.ndarray
    params: np.ndarray
    status: np.ndarray
    messages: list
    summaries: dict
    order: tuple[int, int] | None = None
    basis: str | None = None
    chebyshev: np.ndarray | None = None
    normalized: np.ndarray | None = None
    physical: np.ndarray | None = None
    ranges: np.ndarray | None = None
    nmse: np.ndarray | None = None
    eps: np.ndarray | None = None
    rank: np.ndarray | None = None
    condition: np.ndarray | None = None
    records: dict | None = None
    options: dict = field(default_factory=dict)
    #: the fits of a class with memory (``run_ensemble(model=...)``), or None
    law_fits: object | None = None

    @property
    def n(self) -> int:
        return self.params.shape[0]

    def param(self, name: str) -> np.ndarray:
        """Column of one parameter, shape (n,)."""
        name = PARAMETER_ALIASES.get(name, name)
        if name not in PARAMETER_NAMES:
            raise InvalidArgumentError(f"invalid parameter name {name!r}: must be one of {', '.join(PARAMETER_NAMES)}")
        return self.params[:, PARAMETER_NAMES.index(name)]

    def coefficient(self, i: int, j: int, *, form: str = "physical") -> np.ndarray:
        """Coefficient (i, j) of every sample in one form ("chebyshev", "normalized", "physical")."""
        arrays = {"chebyshev": self.chebyshev, "normalized": self.normalized, "physical": self.physical}
        if form not in arrays:
            raise InvalidArgumentError(f"invalid form {form!r}: must be 'chebyshev', 'normalized' or 'physical'")
        a = arrays[form]
        if a is None:
            raise InvalidArgumentError("this ensemble was run without a fit (fit=False)")
        ox, ov = a.shape[1] - 1, a.shape[2] - 1
        # no negative indices: a10 names a term, not a position from the end
        i = as_count("i", i, minimum=0, maximum=ox)
        j = as_count("j", j, minimum=0, maximum=ov)
        return a[:, i, j]

    @classmethod
    def concatenate(cls, parts: list[EnsembleResult]) -> EnsembleResult:
        """Join the results of consecutive sample ranges of one ensemble (in order)."""
        if not parts:
            raise InvalidArgumentError("invalid parts: need at least one EnsembleResult")
        first = parts[0]
        for a, b in itertools.pairwise(parts):
            if b.start != a.start + a.n or b.seed != a.seed or b.case != a.case:
                raise InvalidArgumentError(
                    f"invalid parts: range starting at {b.start} does not follow [{a.start}, {a.start + a.n}) of the same ensemble"
                )
        cat = lambda name: None if getattr(first, name) is None else np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
        arrays = {
            k: cat(k)
            for k in (
                "params",
                "status",
                "chebyshev",
                "normalized",
                "physical",
                "ranges",
                "nmse",
                "eps",
                "rank",
                "condition",
            )
        }
        records = None
        if first.records is not None:
            records = {k: np.concatenate([p.records[k] for p in parts]) for k in first.records}
        return cls(
            case=first.case,
            seed=first.seed,
            start=first.start,
            t=first.t,
            f=first.f,
            messages=[m for p in parts for m in p.messages],
            summaries={k: np.concatenate([p.summaries[k] for p in parts]) for k in first.summaries},
            order=first.order,
            basis=first.basis,
            records=records,
            options=first.options,
            **arrays,
        )

    def __getitem__(self, name: str) -> np.ndarray:
        """A summary (``res["x_rms"]``) or fit scalar by name."""
        if name in self.summaries:
            return self.summaries[name]
        if name in ("nmse", "eps", "rank", "condition") and getattr(self, name) is not None:
            return getattr(self, name)
        raise KeyError(name)


def _load_for_samples(load: Load, src) -> Load:
    """The load with the samples' mass filled into a base excitation that has none (they
    must then share one mass), or a stated mass checked against a shared one."""
    if not isinstance(load, BaseExcitation):
        return load
    if isinstance(src, np.ndarray):
        masses = np.unique(src[:, 0])
    elif "mass" in src.random:
        masses = np.array([])  # drawn per sample
    else:
        masses = np.array([src.base.mass])
    if masses.size == 1:
        return for_mass(load, float(masses[0]))
    if load.mass is None:
        raise InvalidArgumentError(
            "invalid load: a BaseExcitation without a mass takes the oscillator's, but these samples have "
            "different masses; state the mass of the base excitation",
            parameter="mass",
        )
    return load


def _ensemble_inputs(
    parameters, load, *, n, seed, start, duration, dt, fit, order, basis, ranges, rank_deficient, rcond, options
) -> dict:
    """The validated inputs shared by :func:`run_ensemble` and
    :func:`blh_rs.accumulate_ensemble` (n=None: 2000 for a case, else every explicit set)."""
    seed = as_seed(seed)
    start = as_count("start", start, minimum=0)
    src, n_explicit, label = _source(parameters, seed)
    if n is None:
        n = 2000 if n_explicit is None else n_explicit - start
    n = as_count("n", n, minimum=1)
    if n_explicit is not None and start + n > n_explicit:
        raise InvalidArgumentError(
            f"invalid n = {n}: start + n = {start + n} exceeds the {n_explicit} explicit parameter sets"
        )
    load = SweptSine.paper() if load is None else load
    if not isinstance(load, Load):
        raise InvalidArgumentError(f"invalid load: must be a blh_rs load, got {type(load).__name__}")
    options = IntegratorOptions() if options is None else options
    load = _load_for_samples(load, src)
    duration = resolve_duration(load, duration)
    dt = as_finite_float("dt", dt)
    fit_spec, ox, ov = None, None, None
    if fit:
        fit_spec = SurfaceFitOptions.build(
            order=order, basis=basis, ranges=ranges, rank_deficient=rank_deficient, rcond=rcond
        )
        ox, ov = fit_spec.order
    return dict(
        seed=seed,
        start=start,
        n=n,
        source=src,
        label=label,
        load=load,
        options=options,
        duration=duration,
        dt=dt,
        fit_spec=fit_spec,
        order=(ox, ov),
    )


def _bouc_wen_truth(src, load, start, n, duration, dt, options, fit_spec, n_threads, exponent) -> dict:
    """The core's ensemble output for BLH-equivalent Bouc-Wen truths: the same draws, the
    laws driven in parallel, each record fitted like a BLH one."""
    from .identification import identify_batch

    params, _, _ = _core.sample_parameters(src, start=start, stop=start + n)
    bw, messages = _core.bouc_wen_equivalent(np.ascontiguousarray(params), as_finite_float("exponent", exponent))
    good = np.all(np.isfinite(bw), axis=1)
    status = np.where(good, STATUS_CODES["ok"], STATUS_CODES["parameters"]).astype(np.uint8)
    masses = np.unique(params[good, 0])
    if masses.size > 1:
        raise InvalidArgumentError("invalid parameters: a Bouc-Wen truth ensemble needs one mass for every sample")
    sim = _core.simulate_laws(
        model="bouc_wen",
        parameters=np.ascontiguousarray(bw[good]),
        thresholds=[],
        mass=float(masses[0]) if masses.size else 1.0,
        load=load,
        duration=duration,
        dt=dt,
        options=options,
        n_threads=n_threads,
    )
    m = sim["t"].shape[0]
    hist = {k: np.full((n, m), np.nan) for k in ("x", "v", "a", "r")}
    for k in hist:
        hist[k][good] = sim[k]
    sub_status = sim["status"]
    status[good] = np.where(sub_status == STATUS_CODES["ok"], STATUS_CODES["ok"], STATUS_CODES["simulation"])
    for i, msg in zip(np.flatnonzero(good), sim["messages"]):
        messages[i] = msg
    ok = status == 0
    rms = lambda a: np.sqrt(np.mean(a**2, axis=1))  # noqa: E731
    summaries = {k: np.full(n, np.nan) for k in _core.SUMMARY_NAMES}
    summaries["x_rms"], summaries["v_rms"], summaries["r_rms"] = rms(hist["x"]), rms(hist["v"]), rms(hist["r"])
    for k in ("peak_x", "hysteretic_energy", "input_work"):
        summaries[k][good] = sim[k]
    d = dict(t=sim["t"], f=np.full(m, np.nan), params=params, status=status, messages=messages, **hist)
    d["z"] = np.full((n, m), np.nan)
    d["regime"] = np.zeros((n, m), dtype=np.int8)
    d.update(summaries)
    if fit_spec is not None:
        fits = identify_batch(
            np.nan_to_num(hist["x"]),
            np.nan_to_num(hist["v"]),
            np.nan_to_num(hist["r"]),
            order=fit_spec.order,
            basis=fit_spec.basis,
            ranges=fit_spec.bounds,
            rank_deficient=fit_spec.rank_deficient,
            rcond=fit_spec.rcond,
            n_threads=n_threads,
        )
        bad_fit = ok & ~fits.ok
        d["status"] = np.where(bad_fit, STATUS_CODES["fit"], d["status"]).astype(np.uint8)
        for i in np.flatnonzero(bad_fit):
            d["messages"][i] = fits.messages[i]
        keep = d["status"] == 0
        for k in ("chebyshev", "normalized", "physical", "ranges", "nmse", "eps", "rank", "condition"):
            v = np.asarray(getattr(fits, k), dtype=float)
            v[~keep] = np.nan
            d[k] = v.reshape(n, -1) if k in ("chebyshev", "normalized", "physical") else v
    return d


@checked
def run_ensemble(
    parameters: EnsembleCase | BLHParams | list | np.ndarray,
    load: Load | None = None,
    *,
    n: int | None = None,
    seed: int = 0,
    start: int = 0,
    duration: float | None = None,
    dt: float = 0.01,
    sink: str = "summaries",
    record_arrays: str = "all",
    fit: bool = True,
    order=(3, 3),
    basis: str = "chebyshev",
    ranges: tuple | None = None,
    rank_deficient: str = "error",
    rcond: float | None = None,
    options: IntegratorOptions | None = None,
    n_threads: int = 0,
    chunk_size: int = 256,
    progress: Callable[[int, int], None] | None = None,
    realizations: str = "shared",
    truth: str = "blh",
    exponent: float = 2.0,
    model: str = "chebyshev",
    n_stops: int | str = "cv",
    _test_panic_at: int | None = None,
) -> EnsembleResult:
    """Simulate (and identify) an ensemble of BLH oscillators in parallel.

    Parameters
    ----------
    parameters : EnsembleCase, BLHParams, list of BLHParams, or array (n, 6)
        A random case (e.g. ``paper_case(1)``) or explicit parameter sets.
    load : Load, optional
        One load for every sample (default ``SweptSine.paper()``), tabulated once.
    n : int
        Number of samples (default: 2000 for a case, all rows for explicit parameters).
    seed : int
        In [0, 2**64); keys every random stream.
    start : int
        First sample index: the run covers [start, start + n), so a range can be split
        across calls (or machines) and concatenated bit for bit.
    duration, dt : float
        Record length and output step [s].
    sink : {"summaries", "records"}
        Per-sample summaries (and fits) only, or also the full time histories.
    record_arrays : {"all", "fit_inputs"}
        With ``sink="records"``: every history (x [m], v [m/s], a [m/s^2], r [N], z [m]
        and the regime), or x, v and r only, what the fit reads; the simulation then
        writes no other array, and takes less memory and time.
    fit : bool
        Identify each sample's restoring-force surface (``order``, ``basis``, ``ranges``,
        ``rank_deficient``, ``rcond`` as in :func:`identify`).
    options : IntegratorOptions, optional
    n_threads : int
        Worker threads (0: all cores). Results do not depend on it.
    chunk_size : int
        Samples per detached chunk; between chunks Ctrl-C is checked and ``progress``
        is called as ``progress(done, total)``.
    realizations : {"shared", "per_sample"}
        A random load (BandLimitedNoise, KanaiTajimi, or a BaseExcitation of one) drives
        every sample with the realization it was constructed with ("shared", the default,
        like the paper's deterministic sweep), or sample i with realization i.
    truth : {"blh", "bouc_wen"}
        The law of the true oscillators. "bouc_wen" draws the same (BLH) parameters and
        simulates, for each sample, the BLH-equivalent Bouc-Wen law of smoothness
        ``exponent`` (k = k1, alpha = k2 / k1, beta = gamma = 1 / (2 x_y^n), c = c1;
        docs/theory/memory.md); a sample with k2 > k1 has no equivalent and gets status
        "parameters". Summaries, fits and records are those of the Bouc-Wen response.
    model : {"chebyshev", "blh", "prandtl_ishlinskii", "pi", "bouc_wen"}
        A class with memory to identify as well (docs/theory/memory.md): every record is
        fitted with :func:`identify_batch` (Prandtl-Ishlinskii with ``n_stops`` stops on one
        grid for the ensemble) and the result is ``law_fits``. The records are simulated
        for it even when ``sink="summaries"`` (and then dropped).
    """
    from .identification import _model_class

    model = _model_class(model)
    if truth not in ("blh", "bouc_wen"):
        raise InvalidArgumentError(f"invalid truth = {truth!r}: must be 'blh' or 'bouc_wen'")
    c = _ensemble_inputs(
        parameters,
        load,
        n=n,
        seed=seed,
        start=start,
        duration=duration,
        dt=dt,
        fit=fit,
        order=order,
        basis=basis,
        ranges=ranges,
        rank_deficient=rank_deficient,
        rcond=rcond,
        options=options,
    )
    seed, start, n, src, label, load, options, duration, dt, fit_spec = (
        c["seed"],
        c["start"],
        c["n"],
        c["source"],
        c["label"],
        c["load"],
        c["options"],
        c["duration"],
        c["dt"],
        c["fit_spec"],
    )
    ox, ov = c["order"]
    if sink not in ("summaries", "records"):
        raise InvalidArgumentError(f"invalid sink = {sink!r}: must be 'summaries' or 'records'")
    n_threads = as_count("n_threads", n_threads, minimum=0, maximum=4096)
    chunk_size = as_count("chunk_size", chunk_size, minimum=1)
    if realizations not in ("shared", "per_sample"):
        raise InvalidArgumentError(f"invalid realizations = {realizations!r}: must be 'shared' or 'per_sample'")
    keep_records = sink == "records" or model != "chebyshev"
    if truth == "bouc_wen":
        if realizations != "shared":
            raise InvalidArgumentError("invalid realizations: a Bouc-Wen truth ensemble is driven by one shared load")
        d = _bouc_wen_truth(src, load, start, n, duration, dt, options, fit_spec, n_threads, exponent)
    else:
        d = _core.run_ensemble(
            source=src,
            load=load,
            duration=duration,
            dt=dt,
            options=options,
            start=start,
            stop=start + n,
            fit=fit_spec,
            keep_records=keep_records,
            n_threads=n_threads,
            chunk_size=chunk_size,
            progress=progress,
            test_panic_at=_test_panic_at,
            load_per_sample=realizations == "per_sample",
            record_arrays=record_arrays,
        )
    shape = (n, ox + 1, ov + 1) if fit else None
    fit_fields = {}
    if fit:
        fit_fields = dict(
            order=(ox, ov),
            basis=basis,
            chebyshev=d["chebyshev"].reshape(shape),
            normalized=d["normalized"].reshape(shape),
            physical=d["physical"].reshape(shape),
            ranges=d["ranges"],
            nmse=d["nmse"],
            eps=d["eps"],
            rank=d["rank"],
            condition=d["condition"],
        )
    records = None
    if sink == "records":
        kept = ("x", "v", "a", "r", "z", "regime") if record_arrays == "all" else ("x", "v", "r")
        records = {k: d[k] for k in kept if k in d}
    law_fits = None
    if model != "chebyshev":
        from .identification import identify_batch

        ok = np.asarray(d["status"]) == 0
        x, v, r = (np.nan_to_num(d[k]) for k in ("x", "v", "r"))
        law_fits = identify_batch(x, v, r, model=model, dt=dt, n_stops=n_stops, n_threads=n_threads)
        # a sample that failed before identification keeps its own status
        law_fits = dataclasses.replace(
            law_fits,
            status=np.where(ok, law_fits.status, d["status"]).astype(np.uint8),
            parameters=np.where(ok[:, None], law_fits.parameters, np.nan),
        )
    return EnsembleResult(
        case=label,
        seed=seed,
        start=start,
        t=d["t"],
        f=d["f"],
        params=d["params"],
        status=d["status"],
        messages=d["messages"],
        summaries={k: d[k] for k in _core.SUMMARY_NAMES},
        records=records,
        options=dict(duration=duration, dt=dt, substeps=options.substeps, load=load),
        law_fits=law_fits,
        **fit_fields,
    )
