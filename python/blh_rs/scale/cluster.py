"""Dask helpers with no dependency on the rest of the package: the import check, a
client for a scheduler address, and running tasks with results handed over as they
complete (Ctrl-C cancels what is outstanding)."""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["client_for", "require_dask", "run_tasks"]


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
