"""Streaming ensembles: statistics of any number of samples without n x T arrays.

The sample range is cut into fixed blocks of ``block_size`` samples; each block is run by
the Rust core and reduced to a mergeable accumulator (per-time moments of x(t) and r(t),
quantile sketches of x(t), moments and sketches of per-sample scalars and of the
identified a_mn), and the blocks are merged in a fixed pairwise tree over block indices.
For a given ``block_size`` the result is bit-identical for any thread count, any worker
count (:mod:`blh_rs.distributed`), any grouping of blocks into tasks and any completion
order. Per-sample scalars can be streamed to a zarr store block by block.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .. import _core
from .._arrays import as_count, as_finite_float, checked
from .._result import STATUS_NAMES, SingleResult
from ..ensemble import EnsembleCase, _ensemble_inputs, paper_case
from ..exceptions import InvalidArgumentError
from ..loads import Load
from ..params import PARAMETER_NAMES
from ..simulation import IntegratorOptions

__all__ = ["AccumulatedEnsemble", "accumulate_ensemble"]


@dataclass(frozen=True)
class AccumulatedEnsemble(SingleResult):
    """Statistics of a streamed ensemble.

    ``x_*`` and ``r_*`` are per output time ``t`` (T,): mean, std (unbiased), min, max over
    the samples with a record. ``x_quantiles`` is (len(quantiles), T) from the sketches,
    each within ``alpha`` relative of the exact order statistic. ``scalar_names`` lists the
    per-sample scalars (x_rms, peak_x, hysteretic_energy, input_work, eps, a_mn), with
    ``scalar_mean`` etc. (n_scalars,) and ``scalar_quantiles`` (len(quantiles), n_scalars).
    ``accumulator`` is the merged state as bytes (merge more blocks into it, or keep it).
    """

    n_samples: int
    status_counts: tuple
    t: np.ndarray
    quantiles: tuple
    alpha: float
    block_size: int
    seed: int
    x_mean: np.ndarray
    x_std: np.ndarray
    x_min: np.ndarray
    x_max: np.ndarray
    r_mean: np.ndarray
    r_std: np.ndarray
    r_min: np.ndarray
    r_max: np.ndarray
    x_quantiles: np.ndarray
    scalar_names: tuple
    scalar_count: np.ndarray
    scalar_mean: np.ndarray
    scalar_std: np.ndarray
    scalar_min: np.ndarray
    scalar_max: np.ndarray
    scalar_quantiles: np.ndarray
    accumulator: bytes = field(repr=False)
    summaries_path: str | None = None
    #: 0: the run finished (per-sample failures are counted in ``status_counts``)
    status: int = 0
    message: str = "ok"

    def status_summary(self) -> dict[str, int]:
        """How many samples have each status, by name (from ``status_counts``)."""
        return {STATUS_NAMES.get(code, str(code)): int(k) for code, k in enumerate(self.status_counts) if k}

    @property
    def n_ok(self) -> int:
        return int(self.status_counts[0])

    def scalar(self, name: str) -> dict:
        """Mean, std, min, max and the quantiles of one scalar (e.g. ``"a10"``)."""
        if name not in self.scalar_names:
            raise InvalidArgumentError(f"invalid name = {name!r}: one of {', '.join(self.scalar_names)}")
        k = self.scalar_names.index(name)
        out = dict(
            count=int(self.scalar_count[k]),
            mean=self.scalar_mean[k],
            std=self.scalar_std[k],
            min=self.scalar_min[k],
            max=self.scalar_max[k],
        )
        out.update({f"q{q:g}": self.scalar_quantiles[i, k] for i, q in enumerate(self.quantiles)})
        return out

    def equal_bits(self, other: AccumulatedEnsemble) -> bool:
        """Whether two runs produced the same accumulator, bit for bit."""
        return self.accumulator == other.accumulator


class _SummaryWriter:
    """Per-sample parameters, statuses and scalars written to a zarr group block by block
    (memory bounded by one block)."""

    def __init__(self, path, n: int, block_size: int, scalar_names: list, start: int, seed: int):
        try:
            import zarr
        except ImportError:
            raise ImportError(
                "writing per-sample summaries needs zarr >= 3: pip install 'blh-rs[distributed]' (or pip install 'zarr>=3')"
            ) from None
        if int(zarr.__version__.split(".")[0]) < 3:
            raise ImportError(f"writing per-sample summaries needs zarr >= 3 (its array API), found {zarr.__version__}")
        self.start = start
        root = zarr.open_group(str(path), mode="w")
        chunk = max(1, min(block_size, n))
        self.params = root.create_array("params", shape=(n, 6), chunks=(chunk, 6), dtype="f8", fill_value=np.nan)
        self.status = root.create_array("status", shape=(n,), chunks=(chunk,), dtype="u1", fill_value=255)
        self.scalars = root.create_array(
            "scalars", shape=(n, len(scalar_names)), chunks=(chunk, len(scalar_names)), dtype="f8", fill_value=np.nan
        )
        root.attrs.update(
            dict(
                scalar_names=list(scalar_names),
                first_sample=start,
                seed=seed,
                parameters=list(PARAMETER_NAMES),
            )
        )

    def write(self, a: int, samples: dict) -> None:
        i, j = a - self.start, a - self.start + len(samples["status"])
        self.params[i:j] = samples["params"]
        self.status[i:j] = samples["status"]
        self.scalars[i:j] = samples["scalars"]


class _BlockRanges(Sequence):
    """The blocks (index, a, b) of samples [start, start + n), made on demand: memory does
    not grow with n."""

    def __init__(self, start: int, n: int, size: int):
        self.start, self.n, self.size = start, n, size

    def __len__(self) -> int:
        return -(-self.n // self.size)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        if not 0 <= k < len(self):
            raise IndexError(k)
        a = self.start + k * self.size
        return (k, a, min(a + self.size, self.start + self.n))


def _iter_blocks(args: dict, blocks, keep_samples: bool):
    """Runs blocks [(index, a, b), ...] one after another; yields (index, a, accumulator,
    samples). ``args`` are the core's keyword arguments shared by every block."""
    for k, a, b in blocks:
        acc, samples = _core.accumulate_block(**args, start=a, stop=b, keep_samples=keep_samples)
        yield k, a, acc, samples
        del acc, samples  # not held while the next block runs: a block is megabytes


def _run_blocks(args: dict, blocks: list, keep_samples: bool) -> list:
    """A Dask task: its blocks, on the worker's one thread."""
    return list(_iter_blocks(args, blocks, keep_samples))


@checked
def accumulate_ensemble(
    parameters: EnsembleCase | None = None,
    load: Load | None = None,
    *,
    n: int,
    seed: int = 0,
    start: int = 0,
    duration: float | None = None,
    dt: float = 0.01,
    fit: bool = True,
    order=(3, 3),
    basis: str = "chebyshev",
    ranges: tuple | None = None,
    rank_deficient: str = "error",
    rcond: float | None = None,
    options: IntegratorOptions | None = None,
    block_size: int = 1000,
    quantiles=(0.05, 0.5, 0.95),
    alpha: float = 0.005,
    min_value: float = 1e-12,
    history_bands: bool = True,
    n_threads: int = 0,
    summaries_path=None,
    progress: Callable[[int, int], None] | None = None,
    client=None,
    blocks_per_task: int = 1,
) -> AccumulatedEnsemble:
    """Run samples [start, start + n) of an ensemble into mergeable statistics.

    Parameters are those of :func:`run_ensemble`, plus:

    block_size : int
        Samples per block; part of the result's identity (with the seed), never of its
        accuracy. Memory does not grow with it: each thread holds the x(t) histories of one
        512-sample sub-block (8 bytes per output time and sample) and one set of the x(t)
        sketches; with ``summaries_path``, a block's per-sample values (about 0.2 kB a
        sample) wait for the writer.
    quantiles : sequence of float
        Quantile levels in [0, 1] reported for x(t) and the scalars.
    alpha, min_value : float
        Relative accuracy of the quantile sketches, and the magnitude below which a value
        counts as zero.
    history_bands : bool
        Keep the per-time sketches of x(t) (the quantile bands).
    summaries_path : path, optional
        Write per-sample parameters, statuses and scalars to this zarr group (replaced if
        it exists), block by block.
    client : dask.distributed.Client, optional
        Run the blocks on a Dask cluster (one thread per task, ``blocks_per_task`` blocks
        per task); see :mod:`blh_rs.distributed`. Results are identical to the local run.
    progress : callable, optional
        ``progress(samples_done, n)`` as blocks finish.
    """
    parameters = paper_case(4) if parameters is None else parameters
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
    seed, start, n, src, load, options, duration, dt, fit_spec = (
        c["seed"],
        c["start"],
        c["n"],
        c["source"],
        c["load"],
        c["options"],
        c["duration"],
        c["dt"],
        c["fit_spec"],
    )
    block_size = as_count("block_size", block_size, minimum=1)
    blocks_per_task = as_count("blocks_per_task", blocks_per_task, minimum=1)
    n_threads = as_count("n_threads", n_threads, minimum=0, maximum=4096)
    alpha, min_value = as_finite_float("alpha", alpha), as_finite_float("min_value", min_value)
    quantiles = tuple(as_finite_float("quantiles", q) for q in np.atleast_1d(quantiles))
    if not all(0.0 <= q <= 1.0 for q in quantiles):
        raise InvalidArgumentError(f"invalid quantiles = {quantiles}: each must be in [0, 1]")
    if client is not None and not callable(getattr(client, "submit", None)):
        raise InvalidArgumentError(f"invalid client: must be a dask.distributed.Client, got {type(client).__name__}")
    args = dict(
        source=src,
        load=load,
        duration=duration,
        dt=dt,
        options=options,
        fit=fit_spec,
        n_threads=1 if client is not None else n_threads,
        alpha=alpha,
        min_value=min_value,
        history_bands=bool(history_bands),
    )
    # validates everything (and learns the scalar names) on an empty range
    probe, _ = _core.accumulate_block(**args, start=start, stop=start, keep_samples=False)
    names = tuple(_core.accumulator_result(probe, list(quantiles))["scalar_names"])
    blocks = _BlockRanges(start, n, block_size)
    writer = None if summaries_path is None else _SummaryWriter(summaries_path, n, block_size, list(names), start, seed)
    keep = writer is not None
    reducer = _core.BlockReducer()
    done = 0

    def on_block(k: int, a: int, acc: bytes, samples) -> None:
        nonlocal done
        reducer.push(k, acc)
        if writer is not None:
            writer.write(a, samples)
        done += blocks[k][2] - blocks[k][1]
        if progress is not None:
            progress(done, n)

    if client is None:
        for block in _iter_blocks(args, blocks, keep):
            on_block(*block)
            del block
    else:
        from .cluster import run_tasks

        tasks = (blocks[i : i + blocks_per_task] for i in range(0, len(blocks), blocks_per_task))

        def on_task(_i: int, task_blocks: list) -> None:
            for block in task_blocks:
                on_block(*block)

        run_tasks(client, _run_blocks, ((args, task, keep) for task in tasks), on_task)
    merged = reducer.finish()
    d = _core.accumulator_result(merged, list(quantiles))
    t = np.arange(len(d["x_mean"])) * dt
    return AccumulatedEnsemble(
        n_samples=int(d["n_samples"]),
        status_counts=tuple(d["status_counts"]),
        t=t,
        quantiles=quantiles,
        alpha=float(d["alpha"]),
        block_size=block_size,
        seed=seed,
        x_mean=d["x_mean"],
        x_std=d["x_std"],
        x_min=d["x_min"],
        x_max=d["x_max"],
        r_mean=d["r_mean"],
        r_std=d["r_std"],
        r_min=d["r_min"],
        r_max=d["r_max"],
        x_quantiles=d["x_quantiles"],
        scalar_names=tuple(d["scalar_names"]),
        scalar_count=d["scalar_count"],
        scalar_mean=d["scalar_mean"],
        scalar_std=d["scalar_std"],
        scalar_min=d["scalar_min"],
        scalar_max=d["scalar_max"],
        scalar_quantiles=d["scalar_quantiles"],
        accumulator=bytes(merged),
        summaries_path=None if summaries_path is None else str(summaries_path),
    )
