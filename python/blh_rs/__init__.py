"""blh_rs: uncertainty quantification of hysteretic structures, with a Rust core.

Simulate bilinear hysteretic (BLH) oscillators with an event-locating RK4 integrator,
run reproducible Monte Carlo ensembles, identify nonparametric Chebyshev restoring-force
surfaces (Masri-Caughey), and study the statistics of the identified models
(Masri, Ghanem et al., AIAA J. 44(10), 2006).

Quick start
-----------
>>> import blh_rs
>>> rec = blh_rs.simulate(blh_rs.BLHParams(), blh_rs.SweptSine.paper())
>>> fit = blh_rs.identify(rec.x, rec.v, rec.r)
>>> round(fit.eps, 3)
0.088
"""

from __future__ import annotations

from . import _core
from ._arrays import checked
from ._result import STATUS_NAMES
from .chain import (
    Chain,
    ChainEnsemble,
    ChainRecord,
    element_fits,
    identify_chain,
    run_chain_ensemble,
    simulate_chain,
    story_forces,
    three_story_frame,
)
from .distributions import Distribution, LogNormal, TruncatedNormal, Uniform
from .ensemble import (
    PAPER_CASES,
    EnsembleCase,
    EnsembleResult,
    paper_case,
    run_ensemble,
    sample_parameters,
)
from .exceptions import (
    ArgumentTypeError,
    BlhError,
    CancelledError,
    DivergenceError,
    IdentificationError,
    InternalError,
    InvalidArgumentError,
    LoadCoverageError,
    MeasurementFileError,
    ModelFileError,
    RankDeficientError,
    SamplingError,
    SimulationError,
    StudyFileError,
)
from .identification import (
    MAX_ORDER,
    MODEL_CLASSES,
    RIDGE_CANDIDATES,
    BatchFit,
    LawBatchFit,
    LawFit,
    LawFitOptions,
    NormalizationRanges,
    RestoringForceFit,
    SurfaceFitOptions,
    identify,
    identify_batch,
    select_n_stops,
    select_order,
    select_ridge,
    threshold_grid,
)
from .loads import BandLimitedNoise, BaseExcitation, Harmonic, KanaiTajimi, Load, SampledForce, SweptSine, ZeroLoad
from .measurement import (
    Accelerogram,
    ConditionedBatch,
    ConditionedRecord,
    MassEstimate,
    Measurement,
    add_noise,
    condition,
    condition_batch,
    estimate_mass,
    northridge,
    read_at2,
    read_csv,
    read_npz,
)
from .model_file import load_model, save_model
from .params import K0, PARAMETER_ALIASES, PARAMETER_NAMES, BLHParams
from .scale.accumulate import AccumulatedEnsemble, accumulate_ensemble
from .simulation import Events, IntegratorOptions, Record, Summary, element_force, simulate
from .uq.prediction import Comparison, IdentifiedResponse, Prediction, compare, predict, simulate_identified

__version__: str = _core.__version__
#: The random-number algorithm behind every draw (for provenance).
RNG_ALGORITHM: str = _core.RNG_ALGORITHM


def _register_fork_handler() -> None:
    # Rayon's worker threads do not survive fork(): the child forgets the cached pools
    # and builds new ones on first use instead of waiting on threads that do not exist.
    import os

    if hasattr(os, "register_at_fork"):
        os.register_at_fork(after_in_child=_core._after_fork_in_child)


_register_fork_handler()


@checked
def load_study(path):
    """Read a study file written by ``blh-rs paper`` (see :mod:`blh_rs.paper.study`)."""
    from .paper.study import load_study as _load

    return _load(path)


@checked
def write_report(study, path, *, figures: bool = True, progress=None) -> list[str]:
    """Write the report of a paper study into the directory ``path`` (see
    :func:`blh_rs.paper.report.write_report`)."""
    from .paper.report import write_report as _write

    return _write(study, path, figures=figures, progress=progress)


# The application modules by their short names (``from blh_rs import pce``), imported on
# first use so that ``import blh_rs`` stays light (the paper modules load matplotlib).
_MODULES = {
    "stats": "uq.stats",
    "pce": "uq.pce",
    "galerkin": "uq.galerkin",
    "prediction": "uq.prediction",
    "study": "paper.study",
    "plots": "paper.figures",
    "report": "paper.report",
    "accumulate": "scale.accumulate",
    "distributed": "scale.distributed",
}


def __getattr__(name: str):
    if name in _MODULES:
        import importlib

        return importlib.import_module(f".{_MODULES[name]}", __name__)
    raise AttributeError(f"module 'blh_rs' has no attribute {name!r}")


__all__ = [
    "K0",
    "MAX_ORDER",
    "MODEL_CLASSES",
    "PAPER_CASES",
    "PARAMETER_ALIASES",
    "PARAMETER_NAMES",
    "RIDGE_CANDIDATES",
    "RNG_ALGORITHM",
    "STATUS_NAMES",
    "Accelerogram",
    "AccumulatedEnsemble",
    "ArgumentTypeError",
    "BLHParams",
    "BandLimitedNoise",
    "BaseExcitation",
    "BatchFit",
    "BlhError",
    "CancelledError",
    "Chain",
    "ChainEnsemble",
    "ChainRecord",
    "Comparison",
    "ConditionedBatch",
    "ConditionedRecord",
    "Distribution",
    "DivergenceError",
    "EnsembleCase",
    "EnsembleResult",
    "Events",
    "Harmonic",
    "IdentificationError",
    "IdentifiedResponse",
    "IntegratorOptions",
    "InternalError",
    "InvalidArgumentError",
    "KanaiTajimi",
    "LawBatchFit",
    "LawFit",
    "LawFitOptions",
    "Load",
    "LoadCoverageError",
    "LogNormal",
    "MassEstimate",
    "Measurement",
    "MeasurementFileError",
    "ModelFileError",
    "NormalizationRanges",
    "Prediction",
    "RankDeficientError",
    "Record",
    "RestoringForceFit",
    "SampledForce",
    "SamplingError",
    "SimulationError",
    "StudyFileError",
    "Summary",
    "SurfaceFitOptions",
    "SweptSine",
    "TruncatedNormal",
    "Uniform",
    "ZeroLoad",
    "__version__",
    "accumulate_ensemble",
    "add_noise",
    "compare",
    "condition",
    "condition_batch",
    "element_fits",
    "element_force",
    "estimate_mass",
    "identify",
    "identify_batch",
    "identify_chain",
    "load_model",
    "load_study",
    "northridge",
    "paper_case",
    "predict",
    "read_at2",
    "read_csv",
    "read_npz",
    "run_chain_ensemble",
    "run_ensemble",
    "sample_parameters",
    "save_model",
    "select_n_stops",
    "select_order",
    "select_ridge",
    "simulate",
    "simulate_chain",
    "simulate_identified",
    "story_forces",
    "three_story_frame",
    "threshold_grid",
    "write_report",
]
