"""Uncertainty quantification on top of the model layer: statistics of ensembles
(:mod:`.stats`), polynomial chaos (:mod:`.pce`), the stochastic Galerkin system
(:mod:`.galerkin`), and prediction of bounds under a new load (:mod:`.prediction`)."""

from . import galerkin, pce, prediction, stats

__all__ = ["galerkin", "pce", "prediction", "stats"]
