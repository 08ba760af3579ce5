"""Ensembles on a Dask cluster (``pip install 'blh-rs[distributed]'``).

:func:`accumulate_ensemble` with ``client=`` sends fixed sample blocks to the workers;
each task runs the Rust kernel on one thread and returns the blocks' accumulators, which
the client merges in the fixed tree of :mod:`blh_rs.accumulate` as they arrive, so the
result is bit-identical to the local run for the same ``block_size``, whatever the
number of workers, the completion order, or the tasks recomputed after a worker died
(Dask reschedules them; ``retries`` covers tasks that raised). Progress is reported as
blocks finish; Ctrl-C cancels the outstanding futures.

Any ``dask.distributed.Client`` works: ``Client(LocalCluster(n_workers=2,
threads_per_worker=1))`` on a laptop, or ``Client("tcp://scheduler:8786")``.
"""

from __future__ import annotations

from collections.abc import Callable

from .accumulate import AccumulatedEnsemble, accumulate_ensemble

__all__ = ["AccumulatedEnsemble", "accumulate_ensemble", "client_for", "require_dask"]


def require_dask():
    """The dask.distributed module, or an ImportError saying what to install."""
    try:
        import dask.distributed as dd
    except ImportError:
        raise ImportError(
            "the Dask backend needs dask.distributed: pip install 'blh-rs[distributed]' (or pip install 'dask[distributed]')"
        ) from None
    return dd


def client_for(address: str):
    """A client of the scheduler at ``address`` (e.g. ``tcp://10.0.0.1:8786``)."""
    dd = require_dask()
    return dd.Client(address)


def run_tasks(client, fn: Callable, calls: list, on_result: Callable, *, retries: int = 3) -> None:
    """Submits ``fn(*calls[i])`` for every i and hands each result to ``on_result(i,
    result)`` as tasks complete; cancels everything on any error or KeyboardInterrupt."""
    dd = require_dask()
    futures = [client.submit(fn, *args, pure=False, retries=retries) for args in calls]
    index = {fut.key: i for i, fut in enumerate(futures)}
    try:
        for fut in dd.as_completed(futures):
            on_result(index[fut.key], fut.result())
            fut.release()
    except BaseException:
        client.cancel(futures)
        raise
