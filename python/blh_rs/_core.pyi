"""Type stubs of the native module blh_rs._core (the pyo3 bindings of the `blh` crate).

These functions take plain tuples and float64 arrays; use the public blh_rs API instead.
"""

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from .identification import LawFitOptions

__version__: str
RNG_ALGORITHM: str
GIT_COMMIT: str
MAX_ORDER: int
K0: float
SUMMARY_NAMES: list[str]
MODEL_CLASSES: list[str]

_Params = tuple[float, float, float, float, float, float]
_F64 = npt.NDArray[np.float64]

def validate_params(p: _Params) -> None: ...
def validate_load(spec: tuple[Any, ...]) -> None: ...
def distribution_moments(spec: tuple[Any, ...]) -> tuple[float, float]: ...
def evaluate_load(spec: tuple[Any, ...], t: _F64) -> _F64: ...
def simulate(
    params: _Params,
    load: tuple[Any, ...],
    duration: float,
    dt: float,
    substeps: int,
    max_steps: int | None,
    max_events: int,
) -> dict[str, Any]: ...
def fit_surface(
    x: _F64,
    v: _F64,
    r: _F64,
    order: tuple[int, int],
    basis: str,
    bounds: tuple[float, float, float, float] | None,
    rank_policy: str,
    rcond: float | None,
) -> dict[str, Any]: ...
def fit_batch(
    x: npt.NDArray[np.float64],
    v: npt.NDArray[np.float64],
    r: npt.NDArray[np.float64],
    order: tuple[int, int],
    basis: str,
    bounds: tuple[float, float, float, float] | None,
    rank_policy: str,
    rcond: float | None,
    n_threads: int,
) -> dict[str, Any]: ...
def surface_form(
    coefficients: _F64, basis: str, order: tuple[int, int], ranges: tuple[float, float, float, float], form: str
) -> _F64: ...
def evaluate_surface(
    coefficients: _F64,
    basis: str,
    order: tuple[int, int],
    ranges: tuple[float, float, float, float],
    x: _F64,
    v: _F64,
    form: str,
) -> _F64: ...
def sample_parameters(source: tuple[Any, ...], start: int, stop: int) -> tuple[_F64, list[int], list[str]]: ...
def run_ensemble(
    source: tuple[Any, ...],
    load: tuple[Any, ...],
    duration: float,
    dt: float,
    substeps: int,
    max_steps: int | None,
    max_events: int,
    start: int,
    stop: int,
    fit: tuple[Any, ...] | None,
    keep_records: bool,
    n_threads: int,
    chunk_size: int,
    progress: Callable[[int, int], Any] | None = None,
    test_panic_at: int | None = None,
    load_per_sample: bool = False,
) -> dict[str, Any]: ...
def simulate_surfaces(
    coefficients: npt.NDArray[np.float64],
    ranges: npt.NDArray[np.float64],
    basis: str,
    order: tuple[int, int],
    mass: float,
    load: tuple[Any, ...],
    duration: float,
    dt: float,
    substeps: int,
    max_steps: int | None,
    max_events: int,
    form: str,
    divergence_limit: float,
    n_threads: int,
    load_per_sample: bool = False,
    first_realization: int = 0,
) -> dict[str, Any]: ...
def _after_fork_in_child() -> None: ...
def fit_law(x: _F64, v: _F64, r: _F64, options: LawFitOptions) -> dict[str, Any]: ...
def fit_law_batch(x: _F64, v: _F64, r: _F64, options: LawFitOptions, n_threads: int) -> dict[str, Any]: ...
def simulate_laws(
    model: str,
    parameters: _F64,
    thresholds: list[float],
    mass: float,
    load: tuple[Any, ...],
    duration: float,
    dt: float,
    substeps: int,
    max_steps: int | None,
    max_events: int,
    n_threads: int,
) -> dict[str, Any]: ...
def threshold_grid(n_stops: int, extent: float) -> list[float]: ...
def parameter_names(model: str, n_stops: int) -> list[str]: ...
def accumulate_block(
    source: tuple[Any, ...],
    load: tuple[Any, ...],
    duration: float,
    dt: float,
    substeps: int,
    max_steps: int | None,
    max_events: int,
    start: int,
    stop: int,
    fit: tuple[Any, ...] | None,
    n_threads: int,
    alpha: float,
    min_value: float,
    history_bands: bool,
    keep_samples: bool,
) -> tuple[bytes, dict[str, Any] | None]: ...
def accumulator_result(acc: bytes, quantiles: list[float]) -> dict[str, Any]: ...

class BlockReducer:
    def __init__(self) -> None: ...
    def push(self, index: int, block: bytes) -> None: ...
    def n_pending(self) -> int: ...
    def finish(self) -> bytes | None: ...
