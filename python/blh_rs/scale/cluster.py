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


def run_tasks(client, fn: Callable, calls, on_result: Callable, *, retries: int = 3, max_in_flight: int = 256) -> None:
    """Submits ``fn(*args)`` for each ``args`` of the iterable ``calls`` (read lazily, at
    most ``max_in_flight`` tasks outstanding, so memory does not grow with their number)
    and hands each result to ``on_result(i, result)`` as tasks complete; cancels
    everything outstanding on any error or KeyboardInterrupt."""
    dd = require_dask()
    pending = iter(enumerate(calls))
    outstanding: dict = {}
    done = dd.as_completed()

    def submit_next() -> None:
        for i, args in pending:
            fut = client.submit(fn, *args, pure=False, retries=retries)
            outstanding[fut.key] = (i, fut)
            done.add(fut)
            return

    try:
        for _ in range(max_in_flight):
            submit_next()
        for fut in done:
            i, _ = outstanding.pop(fut.key)
            on_result(i, fut.result())
            fut.release()
            submit_next()
    except BaseException:
        client.cancel([f for _, f in outstanding.values()])
        raise
