"""Type stubs of the native module blh_rs._core (the pyo3 bindings of the `blh` crate).

The core reads the package's own objects by attribute name (a load by its ``kind`` and
fields, options by theirs). Use the public blh_rs API instead of these functions.
"""

from collections.abc import Callable
from typing import Any, TypedDict, final

import numpy as np
import numpy.typing as npt

from .distributions import Distribution
from .ensemble import _RandomSource
from .identification import LawFitOptions, RestoringForceFit, SurfaceFitOptions
from .loads import Load
from .params import BLHParams
from .simulation import IntegratorOptions

__all__ = [
    "BASES",
    "FORMS",
    "GIT_COMMIT",
    "K0",
    "MAX_MODE_STEP",
    "MAX_ORDER",
    "MEMORY_LIMIT_BYTES",
    "MODEL_CLASSES",
    "PAPER_CASES",
    "PAPER_CV",
    "PAPER_LOWER_FRACTION",
    "PARAMETER_ALIASES",
    "PARAMETER_NAMES",
    "RANK_POLICIES",
    "RNG_ALGORITHM",
    "STATUS_NAMES",
    "SUMMARY_NAMES",
    "SWEEP_PHASES",
    "TRUNCATION_METHODS",
    "BlockReducer",
    "HistoryMoments",
    "__version__",
    "_after_fork_in_child",
    "accumulate_block",
    "accumulator_result",
    "bouc_wen_equivalent",
    "column_percentiles",
    "distribution_moments",
    "element_force",
    "evaluate_load",
    "evaluate_surface",
    "fit_batch",
    "fit_law",
    "fit_law_batch",
    "fit_surface",
    "gaussian_kde",
    "parameter_names",
    "run_chain_ensemble",
    "run_ensemble",
    "sample_parameters",
    "select_n_stops",
    "select_stop_ridge",
    "simulate",
    "simulate_chain",
    "simulate_laws",
    "simulate_surfaces",
    "surface_form",
    "threshold_grid",
    "truncated_normal_quantiles",
    "validate_load",
    "validate_params",
]

__version__: str
RNG_ALGORITHM: str
GIT_COMMIT: str
MAX_ORDER: int
MAX_MODE_STEP: float
K0: float
MEMORY_LIMIT_BYTES: int
SUMMARY_NAMES: list[str]
STATUS_NAMES: list[tuple[int, str]]
PARAMETER_NAMES: list[str]
PARAMETER_ALIASES: list[tuple[str, str]]
PAPER_CASES: list[tuple[int, list[str]]]
PAPER_CV: float
PAPER_LOWER_FRACTION: float
MODEL_CLASSES: list[str]
BASES: list[str]
FORMS: list[str]
RANK_POLICIES: list[str]
SWEEP_PHASES: list[str]
TRUNCATION_METHODS: list[str]

_F64 = npt.NDArray[np.float64]
_U8 = npt.NDArray[np.uint8]
_Source = _RandomSource | _F64

class _Summary(TypedDict):
    x_rms: float
    v_rms: float
    r_rms: float
    peak_x: float
    n_yield_events: int
    n_events: int
    input_work: float
    viscous_energy: float
    hysteretic_energy: float
    kinetic_energy: float
    stored_energy: float
    n_steps: int

class _Record(TypedDict):
    t: _F64
    x: _F64
    v: _F64
    a: _F64
    r: _F64
    f: _F64
    z: _F64
    regime: npt.NDArray[np.int8]
    input_work: _F64
    viscous_energy: _F64
    hysteretic_energy: _F64
    event_t: _F64
    event_x: _F64
    event_v: _F64
    event_z: _F64
    event_kind: _U8
    summary: _Summary

class _SurfaceFit(TypedDict):
    coefficients: _F64
    ranges: tuple[float, float, float, float]
    rank: int
    condition: float
    singular_values: _F64
    covariance: _F64
    residual_variance: float
    nmse: float
    eps: float
    n_points: int
    min_norm: bool
    method: str

class _Statuses(TypedDict):
    status: _U8
    messages: list[str]

class _FitColumns(_Statuses):
    chebyshev: _F64
    normalized: _F64
    physical: _F64
    ranges: _F64
    nmse: _F64
    eps: _F64
    rank: _F64
    condition: _F64

class _Ensemble(_Statuses, total=False):
    """Always: params, status, messages, the summaries, t, f; fit columns when fitted;
    x, v, a, r, z, regime when records are kept."""

    params: _F64
    t: _F64
    f: _F64
    x_rms: _F64
    v_rms: _F64
    r_rms: _F64
    peak_x: _F64
    n_yield_events: _F64
    n_events: _F64
    input_work: _F64
    viscous_energy: _F64
    hysteretic_energy: _F64
    kinetic_energy: _F64
    stored_energy: _F64
    n_steps: _F64
    chebyshev: _F64
    normalized: _F64
    physical: _F64
    ranges: _F64
    nmse: _F64
    eps: _F64
    rank: _F64
    condition: _F64
    x: _F64
    v: _F64
    a: _F64
    r: _F64
    z: _F64
    regime: npt.NDArray[np.int8]

class _Driven(_Statuses):
    t: _F64
    x: _F64
    v: _F64
    a: _F64
    r: _F64
    peak_x: _F64
    residual_x: _F64
    hysteretic_energy: _F64
    input_work: _F64
    divergence_time: _F64

class _LawFit(TypedDict):
    status: int
    message: str
    parameters: _F64
    standard_errors: _F64
    nmse: float
    eps: float
    censored: bool
    unsaturated: list[bool]
    parameter_names: list[str]

class _LawBatchFit(_Statuses):
    parameters: _F64
    standard_errors: _F64
    nmse: _F64
    eps: _F64
    censored: npt.NDArray[np.bool_]
    unsaturated: npt.NDArray[np.bool_]
    parameter_names: list[str]

class _StopSelection(TypedDict):
    n_stops: int
    candidates: list[int]
    holdout_nmse: list[float]

class _RidgeSelection(TypedDict):
    ridge: float
    candidates: list[float]
    holdout_nmse: list[float]

class _BlockSamples(TypedDict):
    params: _F64
    status: _U8
    scalars: _F64
    scalar_names: list[str]

def validate_params(params: BLHParams) -> None: ...
def validate_load(load: Load) -> None: ...
def distribution_moments(distribution: Distribution) -> tuple[float, float]: ...
def evaluate_load(load: Load, t: _F64) -> _F64: ...
def simulate(*, params: BLHParams, load: Load, duration: float, dt: float, options: IntegratorOptions) -> _Record: ...
def fit_surface(x: _F64, v: _F64, r: _F64, *, options: SurfaceFitOptions) -> _SurfaceFit: ...
def fit_batch(x: _F64, v: _F64, r: _F64, *, options: SurfaceFitOptions, n_threads: int) -> _FitColumns: ...
def surface_form(fit: RestoringForceFit, form: str) -> _F64: ...
def evaluate_surface(fit: RestoringForceFit, x: _F64, v: _F64, form: str) -> _F64: ...
def sample_parameters(source: _Source, *, start: int, stop: int) -> tuple[_F64, list[int], list[str]]: ...
def run_ensemble(
    *,
    source: _Source,
    load: Load,
    duration: float,
    dt: float,
    options: IntegratorOptions,
    start: int,
    stop: int,
    fit: SurfaceFitOptions | None,
    keep_records: bool,
    n_threads: int,
    chunk_size: int,
    progress: Callable[[int, int], Any] | None = None,
    test_panic_at: int | None = None,
    load_per_sample: bool = False,
    record_arrays: str | None = None,
) -> _Ensemble: ...
def accumulate_block(
    *,
    source: _Source,
    load: Load,
    duration: float,
    dt: float,
    options: IntegratorOptions,
    start: int,
    stop: int,
    fit: SurfaceFitOptions | None,
    n_threads: int,
    alpha: float,
    min_value: float,
    history_bands: bool,
    keep_samples: bool,
) -> tuple[bytes, _BlockSamples | None]: ...
def accumulator_result(acc: bytes, quantiles: list[float]) -> dict[str, Any]: ...

@final
class BlockReducer:
    def __new__(cls) -> BlockReducer: ...
    def push(self, index: int, block: bytes) -> None: ...
    def n_pending(self) -> int: ...
    def finish(self) -> bytes | None: ...

def column_percentiles(histories: _F64, percents: list[float], *, n_threads: int) -> _F64: ...
def gaussian_kde(samples: _F64, grid: _F64, *, bandwidth: float, n_threads: int) -> _F64: ...
def truncated_normal_quantiles(q: _F64, a: float, b: float) -> _F64: ...

@final
class HistoryMoments:
    def __new__(cls, n_times: int) -> HistoryMoments: ...
    def add(self, histories: _F64, ok: npt.NDArray[np.bool_]) -> None: ...
    def count(self) -> int: ...
    def mean(self) -> _F64: ...
    def std(self) -> _F64: ...

def simulate_surfaces(
    *,
    coefficients: _F64,
    ranges: _F64,
    basis: str,
    order: tuple[int, int],
    mass: float,
    load: Load,
    duration: float,
    dt: float,
    options: IntegratorOptions,
    form: str,
    divergence_limit: float,
    n_threads: int,
    load_per_sample: bool = False,
    first_realization: int = 0,
) -> _Driven: ...
def simulate_chain(
    *,
    masses: list[float],
    stories: list[BLHParams],
    base_acceleration: Load | None,
    floor_forces: list[Load | None],
    duration: float,
    dt: float,
    min_substeps: int,
    max_mode_step: float,
    max_events: int,
) -> dict[str, Any]: ...
def run_chain_ensemble(
    *,
    masses: list[float],
    stories: _F64,
    base_acceleration: Load | None,
    floor_forces: list[Load | None],
    duration: float,
    dt: float,
    min_substeps: int,
    max_mode_step: float,
    max_events: int,
    fit: SurfaceFitOptions | None,
    keep_records: bool,
    n_threads: int,
    chunk_size: int,
    progress: Callable[[int, int], object] | None = None,
) -> dict[str, Any]: ...
def simulate_laws(
    *,
    model: str,
    parameters: _F64,
    thresholds: list[float],
    mass: float,
    load: Load,
    duration: float,
    dt: float,
    options: IntegratorOptions,
    n_threads: int,
) -> _Driven: ...
def fit_law(x: _F64, v: _F64, r: _F64, options: LawFitOptions) -> _LawFit: ...
def fit_law_batch(x: _F64, v: _F64, r: _F64, options: LawFitOptions, n_threads: int) -> _LawBatchFit: ...
def threshold_grid(n_stops: int, extent: float) -> list[float]: ...
def parameter_names(model: str, n_stops: int) -> list[str]: ...
def select_n_stops(
    x: _F64, v: _F64, r: _F64, dt: float, extent: float, candidates: list[int], holdout_fraction: float
) -> _StopSelection: ...
def select_stop_ridge(
    x: _F64, v: _F64, r: _F64, options: LawFitOptions, candidates: list[float], holdout_fraction: float
) -> _RidgeSelection: ...
def element_force(params: BLHParams, x: _F64, v: _F64, dt: float) -> _F64: ...
def bouc_wen_equivalent(params: _F64, exponent: float) -> tuple[_F64, list[str]]: ...
def _after_fork_in_child() -> None: ...
