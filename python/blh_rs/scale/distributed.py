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

from .accumulate import AccumulatedEnsemble, accumulate_ensemble
from .cluster import client_for, require_dask, run_tasks

__all__ = ["AccumulatedEnsemble", "accumulate_ensemble", "client_for", "require_dask", "run_tasks"]
