"""Ensembles at scale: streaming statistics in fixed blocks (:mod:`.accumulate`) and
the same blocks on a Dask cluster (:mod:`.distributed`, helpers in :mod:`.cluster`)."""

from . import accumulate, cluster, distributed

__all__ = ["accumulate", "cluster", "distributed"]
