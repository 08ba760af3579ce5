"""The paper study end to end (docs/theory/sampling.md): :func:`paper` runs it and returns a
:class:`PaperStudy` with every table as records, the figures on demand, and
:meth:`PaperStudy.save` that writes the same report as ``blh-rs paper``.

The study file (``study.npz``) holds every per-sample array with its status plus the
time-history statistics and a JSON provenance record; :func:`load_study` reads it back.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from .. import _core
from .._arrays import as_count, as_finite_float, as_seed, checked
from .._blas import single_blas_thread
from ..ensemble import EnsembleResult, paper_case, run_ensemble
from ..exceptions import InvalidArgumentError, StudyFileError
from ..identification import RestoringForceFit, _order_pair, identify
from ..loads import SweptSine
from ..params import PARAMETER_NAMES, BLHParams
from ..simulation import IntegratorOptions, Record, simulate
from ..uq import stats
from .constants import (
    CASE_PARAMETERS,
    PCE_DEGREES,
    PCE_TARGETS,
    SENSITIVITY_DT,
    SENSITIVITY_DURATION,
    TABLE5_QUANTITIES,
)

__all__ = ["PaperStudy", "StudyData", "load_study", "paper"]


def paper_reference() -> dict:
    """The paper's Tables 2-4 and eps for the reference case (docs/theory/identification.md)."""
    return json.loads(resources.files("blh_rs").joinpath("data/paper_reference_case.json").read_text())


def _quantity(ens_arrays: dict, name: str) -> np.ndarray:
    if name in ("x_rms", "r_rms", "v_rms", "eps", "nmse"):
        return ens_arrays[name]
    i, j = int(name[1]), int(name[2])
    return ens_arrays["physical"][:, i, j]


def _git_commit() -> str:
    return getattr(_core, "GIT_COMMIT", "unknown")


@dataclass
class CaseResult:
    """One Monte Carlo case: per-sample arrays and time-history statistics."""

    case: int
    ensemble: EnsembleResult
    #: name ("x", "r") -> dict of (T,) arrays: mean, std, p05, p50, p95
    histories: dict


@dataclass
class PaperStudy:
    """Everything the paper study computes. Tables are lists of dict rows."""

    options: dict
    reference: Record
    reference_fit: RestoringForceFit
    cases: dict
    sensitivity: list
    timings: dict
    provenance: dict = field(default_factory=dict)
    #: polynomial-chaos results (None when run with pce=False)
    pce: dict | None = None
    #: identification by the classes with memory (None unless model_classes=True):
    #: {"reference": {class: eps}, case: {class: {"eps": (m,), "censored": (m,)}}}
    model_classes: dict | None = None
    #: the noise study of case 1 (None unless noise_study=True): its rows and ridge rows
    noise: dict | None = None

    # ---- tables -------------------------------------------------------------------
    def table1(self) -> list[dict]:
        """Table 1: nominal and realized moments of every sampled parameter."""
        return table1_from_arrays(self.arrays(), self.options)

    def tables_2_4(self) -> dict:
        """Tables 2-4: the reference-case coefficients, ours beside the paper's."""
        fit = self.reference_fit
        ref = paper_reference()
        return {
            "chebyshev": {"ours": fit.chebyshev, "paper": np.array(ref["chebyshev_C"])},
            "normalized": {
                "ours": fit.power_series(normalized=True),
                "paper": np.array(ref["normalized_power_series"]),
            },
            "physical": {"ours": fit.power_series(), "paper": np.array(ref["denormalized_power_series"])},
            "eps": {"ours": fit.eps, "paper": ref["eps"]},
            "nmse": fit.nmse,
            "condition": fit.condition,
        }

    def table5(self) -> list[dict]:
        """Table 5 analog: sigma, mu, CV (with standard errors) per case and quantity."""
        return table5_from_arrays(self.arrays())

    # ---- arrays and files -----------------------------------------------------------
    def arrays(self) -> dict:
        """Every array of the study under flat names (what ``study.npz`` holds)."""
        out = {}
        rec, fit = self.reference, self.reference_fit
        for k in ("t", "x", "v", "a", "r", "f", "z", "regime", "input_work", "viscous_energy", "hysteretic_energy"):
            out[f"reference/{k}"] = getattr(rec, k)
        out["reference/event_t"] = rec.events.t
        out["reference/event_x"] = rec.events.x
        out["reference/chebyshev"] = fit.chebyshev
        out["reference/normalized"] = fit.power_series(normalized=True)
        out["reference/physical"] = fit.power_series()
        out["reference/ranges"] = np.array(fit.ranges.as_tuple())
        out["reference/eps"] = np.array(fit.eps)
        out["reference/nmse"] = np.array(fit.nmse)
        out["reference/condition"] = np.array(fit.condition)
        for k, c in self.cases.items():
            e = c.ensemble
            p = f"case{k}/"
            out[p + "params"] = e.params
            out[p + "status"] = e.status
            out[p + "messages"] = np.array(e.messages, dtype=str)
            for name, v in e.summaries.items():
                out[p + name] = v
            for name in ("chebyshev", "normalized", "physical", "ranges", "nmse", "eps", "rank", "condition"):
                out[p + name] = getattr(e, name)
            for q, h in c.histories.items():
                for s, arr in h.items():
                    out[p + f"history/{q}/{s}"] = arr
        if self.pce:
            for (k, q), d in self.pce["pdf"].items():
                out[f"pce/case{k}/{q}/grid"] = d["grid"]
                out[f"pce/case{k}/{q}/pdf"] = d["pdf"]
            for (k, q), v in self.pce["loo"].items():
                out[f"pce/case{k}/{q}/loo_error"] = v
            out["pce/degrees"] = np.array(PCE_DEGREES)
            for q, d in self.pce["sobol"].items():
                out[f"pce/case4/{q}/sobol_first"] = d["first"]
                out[f"pce/case4/{q}/sobol_total"] = d["total"]
        if self.model_classes:
            for key, per in self.model_classes.items():
                if key == "reference":
                    for cls, eps in per.items():
                        out[f"classes/reference/{cls}/eps"] = np.array(eps)
                    continue
                for cls, d in per.items():
                    out[f"classes/case{key}/{cls}/eps"] = d["eps"]
                    out[f"classes/case{key}/{cls}/censored"] = d["censored"]
        if self.sensitivity:
            out["sensitivity/dt"] = np.array([r["dt"] for r in self.sensitivity])
            out["sensitivity/duration"] = np.array([r["duration"] for r in self.sensitivity])
            out["sensitivity/eps"] = np.array([r["eps"] for r in self.sensitivity])
            out["sensitivity/chebyshev"] = np.array([r["chebyshev"] for r in self.sensitivity])
        return out

    def save_study_file(self, path) -> None:
        """Write ``study.npz``: all arrays plus the provenance as JSON.

        The arrays are stored, not deflated: nearly all of the bytes are float64 draws
        and coefficients, which deflate by only a sixth, and deflating them took a tenth
        of ``blh-rs paper --no-figures``."""
        arrays = self.arrays()
        arrays["provenance"] = np.array(json.dumps(self.provenance, default=str))
        np.savez(path, **arrays)


def table1_from_arrays(arrays: dict, options: dict) -> list[dict]:
    rows = []
    cases = sorted(int(k[4:].split("/")[0]) for k in arrays if k.startswith("case") and k.endswith("/params"))
    nominal = BLHParams()
    cv, lower = options.get("cv", 0.5), options.get("lower_fraction", 0.01)
    for k in cases:
        params, ok = arrays[f"case{k}/params"], arrays[f"case{k}/status"] == 0
        for name in CASE_PARAMETERS[k]:
            col = params[:, PARAMETER_NAMES.index(name)]
            from ..distributions import TruncatedNormal

            mean_t, std_t = TruncatedNormal.paper(getattr(nominal, name), cv=cv, lower_fraction=lower).moments()
            m = stats.moments(col)  # every drawn value, whatever the sample's later status
            rows.append(
                dict(
                    case=k,
                    parameter=name,
                    nominal_mean=getattr(nominal, name),
                    nominal_std=cv * getattr(nominal, name),
                    nominal_cv=cv,
                    truncated_mean=mean_t,
                    truncated_std=std_t,
                    realized_mean=m.mean,
                    se_mean=m.se_mean,
                    realized_std=m.std,
                    se_std=m.se_std,
                    realized_cv=m.cv,
                    se_cv=m.se_cv,
                    n=m.n,
                    n_failed=int((~ok).sum()),
                )
            )
    return rows


def table5_from_arrays(arrays: dict) -> list[dict]:
    rows = []
    cases = sorted(int(k[4:].split("/")[0]) for k in arrays if k.startswith("case") and k.endswith("/params"))
    for k in cases:
        ok = arrays[f"case{k}/status"] == 0
        ens = {
            "x_rms": arrays[f"case{k}/x_rms"],
            "r_rms": arrays[f"case{k}/r_rms"],
            "v_rms": arrays[f"case{k}/v_rms"],
            "eps": arrays[f"case{k}/eps"],
            "nmse": arrays[f"case{k}/nmse"],
            "physical": arrays[f"case{k}/physical"],
        }
        for q in TABLE5_QUANTITIES:
            m = stats.moments(_quantity(ens, q), ok)
            rows.append(
                dict(
                    case=k,
                    quantity=q,
                    sigma=m.std,
                    se_sigma=m.se_std,
                    mu=m.mean,
                    se_mu=m.se_mean,
                    cv=m.cv,
                    se_cv=m.se_cv,
                    n=m.n,
                    n_excluded=m.n_excluded,
                )
            )
    return rows


class _HistoryAccumulator:
    """Ensemble mean and standard deviation of time histories, folded block by block in
    index order by the core's moment accumulator, plus the raw histories of the first
    ``percentile_samples`` samples for the percentile bands."""

    def __init__(self, percentile_samples: int):
        self.moments: dict = {}
        self.kept = {"x": [], "r": []}
        self.kept_ok = []
        self.limit = percentile_samples
        self.n_kept = 0

    def add(self, records: dict, ok: np.ndarray) -> None:
        ok = ok & np.all(np.isfinite(records["x"]), axis=1) & np.all(np.isfinite(records["r"]), axis=1)
        for q in ("x", "r"):
            h = np.ascontiguousarray(records[q])
            if q not in self.moments:
                self.moments[q] = _core.HistoryMoments(h.shape[1])
            self.moments[q].add(h, np.ascontiguousarray(ok))
        take = max(0, min(self.limit - self.n_kept, len(ok)))
        if take:
            for q in ("x", "r"):
                self.kept[q].append(records[q][:take])
            self.kept_ok.append(ok[:take])
            self.n_kept += take

    def result(self) -> dict:
        count = self.moments["x"].count() if self.moments else 0
        if count < 2:
            raise InvalidArgumentError("invalid ensemble: fewer than 2 samples are ok, no statistics can be formed")
        out = {}
        ok = np.concatenate(self.kept_ok)
        for q in ("x", "r"):
            kept = np.concatenate(self.kept[q])
            p05, p50, p95 = stats.percentile_bands(kept, (5, 50, 95), ok)
            out[q] = {"mean": self.moments[q].mean(), "std": self.moments[q].std(), "p05": p05, "p50": p50, "p95": p95}
        return out


def _paper_block(
    k: int, a: int, b: int, spec: dict, *, n_threads: int = 1, chunk_size: int = 256, progress=None
) -> EnsembleResult:
    """Samples [a, b) of case k with their fits and the x, r records (a Dask task, or
    one local step of the study)."""
    ens = run_ensemble(
        paper_case(k, method=spec["method"]),
        spec["load"],
        n=b - a,
        start=a,
        seed=spec["seed"],
        duration=spec["duration"],
        dt=spec["dt"],
        sink="records",
        record_arrays="fit_inputs",
        order=spec["order"],
        n_threads=n_threads,
        chunk_size=chunk_size,
        progress=progress,
    )
    # v only when the classes with memory need it (the blocks may cross a network)
    keep = ("x", "v", "r") if spec.get("velocity") else ("x", "r")
    return EnsembleResult(**{**ens.__dict__, "records": {q: ens.records[q] for q in keep}})


def _blocks_on_client(client, blocks: list, spec: dict, n: int, progress) -> list:
    """Every block on the cluster, returned in block order; progress as blocks finish;
    Ctrl-C (or any error) cancels what is outstanding."""
    from ..scale.cluster import run_tasks

    results = [None] * len(blocks)
    done = {}

    def on_result(i: int, ens: EnsembleResult) -> None:
        results[i] = ens
        k, a, b = blocks[i]
        done[k] = done.get(k, 0) + (b - a)
        if progress is not None:
            progress(f"case {k}", done[k], n)

    run_tasks(client, _paper_block, [(k, a, b, spec) for k, a, b in blocks], on_result)
    return results


def sensitivity_table(load, order) -> list[dict]:
    """The nominal oscillator identified at each output step of ``SENSITIVITY_DT`` and record
    length of ``SENSITIVITY_DURATION`` (the paper gives neither): dt, duration, n_points, eps
    and the Chebyshev coefficients of each."""
    rows = []
    for d in SENSITIVITY_DURATION:
        for step in SENSITIVITY_DT:
            r = simulate(BLHParams(), load, duration=d, dt=step)
            f = identify(r.x, r.v, r.r, order=order)
            rows.append(dict(dt=step, duration=d, n_points=len(r.t), eps=f.eps, chebyshev=f.chebyshev))
    return rows


@single_blas_thread
def _pce_section(
    cases: dict, *, load, duration: float, dt: float, order, n_threads: int, degree: int = 4, nisp_nodes: int = 8
) -> dict:
    """The PCE results of the report (docs/theory/pce.md): implied PDFs, error vs degree, NISP vs
    Monte Carlo, Sobol indices of case 4, Hermite vs the truncated basis for Eq. 5."""
    from ..uq import pce

    out = {"degree": degree, "nisp_nodes": nisp_nodes, "pdf": {}, "loo": {}, "nisp": [], "sobol": {}, "projection": []}
    for k, c in cases.items():
        case = paper_case(k)
        ens = c.ensemble
        # the germ draws of p.sample(20_000, seed=k), once for every target
        xi = pce.germ(case).sample(20_000, seed=k)
        for q in PCE_TARGETS:
            p = pce.from_ensemble(case, ens, q, degree=degree)
            v = pce.target_values(ens, q)[ens.ok]
            lo, hi = np.percentile(v, [0.5, 99.5])
            grid = np.linspace(lo, hi, 200)
            pdf = pce.gaussian_kde(p(xi), grid, n_threads=n_threads)
            out["pdf"][(k, q)] = {"grid": grid, "pdf": pdf, "mean": float(p.mean), "std": float(p.std)}
        for q in ("a10", "x_rms"):
            out["loo"][(k, q)] = np.array([_loo_error(case, ens, q, d) for d in PCE_DEGREES])
        if k in (1, 2, 3):
            for q in ("a10", "x_rms"):
                p, nodes = pce.nisp(
                    case,
                    q,
                    degree=nisp_nodes - 1,
                    n_nodes=nisp_nodes,
                    load=load,
                    duration=duration,
                    dt=dt,
                    order=order,
                    n_threads=n_threads,
                )
                m = stats.moments(pce.target_values(ens, q), ens.ok)
                out["nisp"].append(
                    dict(
                        case=k,
                        target=q,
                        nisp_mean=float(p.mean),
                        nisp_std=float(p.std),
                        mc_mean=m.mean,
                        mc_se_mean=m.se_mean,
                        mc_std=m.std,
                        mc_se_std=m.se_std,
                        nisp_simulations=nodes.n,
                        mc_simulations=m.n,
                    )
                )
        if k == 4:
            for q in ("a10", "a01", "a30", "x_rms"):
                p = pce.from_ensemble(case, ens, q, degree=degree)
                out["sobol"][q] = {"first": p.sobol_first(), "total": p.sobol_total(), "names": pce.germ(case).names}
        if k == 1:
            reg = pce.from_ensemble(case, ens, "a10", degree=3, method="regression")
            for basis in ("truncated", "hermite"):
                pr = pce.from_ensemble(case, ens, "a10", degree=3, method="projection", basis=basis)
                out["projection"].append(
                    dict(
                        basis=basis,
                        **{f"c{i}": float(pr.coefficients[i]) for i in range(4)},
                        regression_c1=float(reg.coefficients[1]),
                        regression_c2=float(reg.coefficients[2]),
                    )
                )
    return out


def _loo_error(case, ens, target: str, degree: int) -> float:
    """The LOO error of a regression PCE of ``target``, NaN where the samples do not
    resolve the degree (the table then shows where the expansion stops being trusted)."""
    from ..uq import pce

    try:
        return float(pce.from_ensemble(case, ens, target, degree=degree).loo_error)
    except InvalidArgumentError as exc:
        if getattr(exc, "parameter", None) == "degree":
            return float("nan")
        raise


class _ModelClasses:
    """Identifies the records of each case's blocks with the classes with memory as the
    blocks arrive; a case's Prandtl-Ishlinskii grid is fixed by its first block."""

    CLASSES = ("blh", "prandtl_ishlinskii", "bouc_wen")

    def __init__(self, dt, n_stops, n_bouc_wen, n_threads):
        self.dt, self.n_stops, self.n_bouc_wen, self.n_threads = dt, n_stops, n_bouc_wen, n_threads
        self.parts, self.grids, self.seconds = {}, {}, 0.0

    def add(self, case, start, ens) -> None:
        from ..identification import identify_batch, threshold_grid

        t0 = time.perf_counter()
        rec, ok = ens.records, ens.ok
        x, v, r = rec["x"][ok], rec["v"][ok], rec["r"][ok]
        if case not in self.grids:
            self.grids[case] = threshold_grid(self.n_stops, float(np.max(np.abs(x))) if x.size else 1.0)
        per = self.parts.setdefault(case, {c: ([], []) for c in self.CLASSES})
        for cls in self.CLASSES:
            rows = slice(None)
            if cls == "bouc_wen":
                rows = slice(0, max(0, self.n_bouc_wen - start))
            if x[rows].shape[0] == 0:
                continue
            fits = identify_batch(
                x[rows], v[rows], r[rows], model=cls, dt=self.dt, thresholds=self.grids[case], n_threads=self.n_threads
            )
            per[cls][0].append(np.where(fits.ok, fits.eps, np.nan))
            per[cls][1].append(fits.censored)
        self.seconds += time.perf_counter() - t0

    def result(self, reference) -> dict:
        from ..identification import identify

        out = {"reference": {}}
        for cls in self.CLASSES:
            kw = {"n_stops": self.n_stops} if cls == "prandtl_ishlinskii" else {}
            out["reference"][cls] = identify(reference.x, reference.v, reference.r, model=cls, dt=self.dt, **kw).eps
        for case, per in self.parts.items():
            out[case] = {
                cls: {
                    "eps": np.concatenate(e) if e else np.zeros(0),
                    "censored": np.concatenate(c) if c else np.zeros(0),
                }
                for cls, (e, c) in per.items()
            }
        return out


@checked
@single_blas_thread
def paper(
    *,
    n: int = 2000,
    seed: int = 0,
    cases=(1, 2, 3, 4),
    duration: float = 5.0,
    dt: float = 0.01,
    order=(3, 3),
    sweep_phase: str = "paper",
    n_threads: int = 0,
    sensitivity: bool = True,
    method: str = "inverse_cdf",
    percentile_samples: int = 20_000,
    block_size: int = 2000,
    pce: bool = True,
    model_classes: bool = False,
    class_stops: int = 32,
    class_samples_bouc_wen: int = 50,
    noise_study: bool = False,
    progress: Callable[[str, int, int], None] | None = None,
    client=None,
    monte_carlo_done: Callable[[PaperStudy], None] | None = None,
) -> PaperStudy:
    """Run the paper study: the reference case and the Monte Carlo cases of docs/theory/sampling.md.

    Parameters
    ----------
    n : int
        Samples per case (paper: 2000).
    seed : int
        Seed of every random stream (common random numbers across cases).
    cases : iterable of int
        Subset of 1..4.
    duration, dt : float
        Record length and output step [s] (paper: 5 s; dt = 0.01 s, 501 samples).
    order : int or (int, int)
        Chebyshev orders of the fit (paper: 3 x 3).
    sweep_phase : {"paper", "chirp"}
        Phase law of the swept sine (the "paper" law reproduces the published tables).
    n_threads : int
        Threads (0: all cores); results do not depend on it.
    sensitivity : bool
        Also fit the reference case for several output steps and record lengths.
    method : {"inverse_cdf", "rejection"}
        How truncated normals are drawn.
    percentile_samples : int
        The percentile bands of x(t), r(t) use the first this many samples of each case
        (mean and sigma use all of them), so memory stays bounded for any n.
    block_size : int
        Samples simulated with full records at a time.
    pce : bool
        Add the polynomial-chaos section (implied PDFs, error vs degree, NISP against
        Monte Carlo, Sobol indices of case 4, Hermite vs the truncated basis).
    model_classes : bool
        Add the section on the classes with memory (docs/theory/memory.md): every record
        of every case identified as a parametric BLH element and as a Prandtl-Ishlinskii
        law of ``class_stops`` stops (one grid per case, over the largest ``|x|`` of its first
        block of records), and the first ``class_samples_bouc_wen`` of each case as a
        Bouc-Wen law (its nonlinear search costs about 0.3 s a record); timed as its own
        stage, "model classes".
    progress : callable(stage, done, total), optional
    client : dask.distributed.Client, optional
        Run the Monte Carlo blocks on a Dask cluster (one thread per task); the study is
        bit-identical to the local one.
    monte_carlo_done : callable(PaperStudy), optional
        Called once the reference case, the Monte Carlo cases and the sensitivity table are
        done, with the study so far (no model classes, polynomial chaos or noise study yet,
        no provenance): ``blh-rs paper`` starts drawing the cases' figures then, while the
        rest runs.
    """
    # the study keeps every sample's parameters, summaries and fit forms (about 600 B)
    # for each case: refuse what cannot fit before running anything
    n = as_count("n", n, minimum=2, maximum=_core.MEMORY_LIMIT_BYTES // (600 * 4))
    class_stops = as_count("class_stops", class_stops, minimum=1, maximum=1000)
    class_samples_bouc_wen = as_count("class_samples_bouc_wen", class_samples_bouc_wen, minimum=0)
    percentile_samples = as_count("percentile_samples", percentile_samples, minimum=2)
    block_size = as_count("block_size", block_size, minimum=1)
    seed = as_seed(seed)
    cases = tuple(cases)
    for k in cases:
        if isinstance(k, bool) or k not in CASE_PARAMETERS:
            raise InvalidArgumentError(f"invalid cases: {k!r} is not one of 1, 2, 3, 4")
    if len(set(cases)) != len(cases) or not cases:
        raise InvalidArgumentError(
            f"invalid cases = {cases!r}: must be a non-empty set of distinct cases from 1, 2, 3, 4"
        )
    order = _order_pair(order)
    duration = as_finite_float("duration", duration)
    dt = as_finite_float("dt", dt)
    load = SweptSine.paper(sweep_phase)
    options = dict(
        n=n,
        seed=seed,
        cases=list(cases),
        duration=duration,
        dt=dt,
        order=list(order),
        sweep_phase=sweep_phase,
        n_threads=n_threads,
        method=method,
        cv=0.5,
        lower_fraction=0.01,
        percentile_samples=percentile_samples,
        block_size=block_size,
        substeps=IntegratorOptions().substeps,
        load=repr(load),
    )
    timings = {}
    t0 = time.perf_counter()
    ref = simulate(BLHParams(), load, duration=duration, dt=dt)
    ref_fit = identify(ref.x, ref.v, ref.r, order=order)
    timings["reference case"] = time.perf_counter() - t0

    results = {}
    blocks = [(k, a, min(a + block_size, n)) for k in cases for a in range(0, n, block_size)]
    spec = dict(method=method, load=load, seed=seed, duration=duration, dt=dt, order=order, velocity=model_classes)
    if client is None:

        def run_block(k, a, b):
            cb = None if progress is None else (lambda done, total, k=k, a=a: progress(f"case {k}", a + done, n))
            return _paper_block(k, a, b, spec, n_threads=n_threads, chunk_size=min(max(64, n // 20), 512), progress=cb)

        block_results = (run_block(*blk) for blk in blocks)
    else:
        block_results = _blocks_on_client(client, blocks, spec, n, progress)
    # merged in (case, index) order whatever ran them, so the study is the same bits
    acc, parts, t0 = None, [], time.perf_counter()
    classes = _ModelClasses(dt, class_stops, class_samples_bouc_wen, n_threads) if model_classes else None
    block_results = iter(block_results)
    for k, a, b in blocks:
        if a == 0:
            acc, parts, t0 = _HistoryAccumulator(percentile_samples), [], time.perf_counter()
        # drawn here, after t0: a local block runs as it is drawn, and is part of its case's stage
        ens = next(block_results)
        acc.add(ens.records, ens.ok)
        if classes is not None:
            before = classes.seconds
            classes.add(k, a, ens)
            t0 += classes.seconds - before  # the classes are a stage of their own
        parts.append(EnsembleResult(**{**ens.__dict__, "records": None}))
        if b == n:
            results[k] = CaseResult(k, EnsembleResult.concatenate(parts), acc.result())
            timings[f"case {k}"] = time.perf_counter() - t0

    sens = []
    if sensitivity:
        t0 = time.perf_counter()
        sens = sensitivity_table(load, order)
        timings["sensitivity"] = time.perf_counter() - t0
    if monte_carlo_done is not None:
        monte_carlo_done(PaperStudy(dict(options), ref, ref_fit, dict(results), sens, dict(timings)))

    class_results = None
    if classes is not None:
        t0 = time.perf_counter()
        class_results = classes.result(ref)
        timings["model classes"] = classes.seconds + time.perf_counter() - t0

    pce_results = None
    if pce:
        t0 = time.perf_counter()
        pce_results = _pce_section(results, load=load, duration=duration, dt=dt, order=order, n_threads=n_threads)
        timings["polynomial chaos"] = time.perf_counter() - t0

    provenance = dict(
        package="blh-rs",
        version=_core.__version__,
        git_commit=_git_commit(),
        rng=_core.RNG_ALGORITHM,
        platform=platform.platform(),
        python=platform.python_version(),
        numpy=np.__version__,
        date=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        options=options,
        nominal=dict(zip(PARAMETER_NAMES, BLHParams().as_tuple())),
    )
    if classes is not None:
        options.update(class_stops=class_stops, class_samples_bouc_wen=class_samples_bouc_wen)
    noise_results = None
    if noise_study:
        from ..uq.noise import noise_study as _noise_study

        t0 = time.perf_counter()
        if progress is not None:
            progress("noise study", 0, 1)
        st = _noise_study(
            paper_case(1, method=method),
            n=n,
            nested=(max(2, min(200, n // 10)), 10),
            models=("chebyshev", "prandtl_ishlinskii"),
            seed=seed,
            n_threads=n_threads,
        )
        noise_results = dict(rows=st.rows, ridge=st.ridge, options=st.options)
        timings["noise study"] = time.perf_counter() - t0
        if progress is not None:
            progress("noise study", 1, 1)
    return PaperStudy(
        options, ref, ref_fit, results, sens, timings, provenance, pce_results, class_results, noise_results
    )


class StudyData(dict):
    """Arrays of a study file by flat name, with ``provenance`` as a dict."""

    provenance: dict

    @property
    def cases(self) -> list[int]:
        return sorted(int(k[4:].split("/")[0]) for k in self if k.startswith("case") and k.endswith("/params"))

    def table1(self) -> list[dict]:
        return table1_from_arrays(self, self.provenance.get("options", {}))

    def table5(self) -> list[dict]:
        return table5_from_arrays(self)


@checked
def load_study(path) -> StudyData:
    """Read ``study.npz`` (or the report directory holding it)."""
    path = os.fspath(path)
    if os.path.isdir(path):
        path = os.path.join(path, "study.npz")

    def bad(what: str) -> StudyFileError:
        return StudyFileError(f"cannot read the study file {path!r}: {what}", path=path)

    if not os.path.isfile(path):
        raise bad("no such file")
    # never unpickles: object arrays stay refused
    try:
        z = np.load(path, allow_pickle=False)
    except Exception as exc:
        raise bad(f"not a study archive ({type(exc).__name__}: {exc})") from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise bad("a single .npy array, not a study archive (.npz)")
    try:
        with z:
            if "provenance" not in z.files:
                raise bad("no provenance record (it was not written by blh-rs paper)")
            try:
                data = StudyData({k: z[k] for k in z.files if k != "provenance"})
                data.provenance = json.loads(str(z["provenance"]))
            except StudyFileError:
                raise
            except ValueError as exc:
                raise bad(f"an entry holds objects or bad JSON ({exc})") from None
            except Exception as exc:  # truncated members: BadZipFile, EOFError, zlib errors
                raise bad(f"truncated or corrupt ({type(exc).__name__}: {exc})") from None
    except StudyFileError:
        raise
    except Exception as exc:
        raise bad(f"truncated or corrupt ({type(exc).__name__}: {exc})") from None
    if not isinstance(data.provenance, dict):
        raise bad("the provenance record is not a JSON object")
    return data
