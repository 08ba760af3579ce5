"""Uncertainty quantification on top of the model layer: statistics of ensembles
(:mod:`.stats`), polynomial chaos (:mod:`.pce`), the stochastic Galerkin system
(:mod:`.galerkin`), prediction of bounds under a new load (:mod:`.prediction`), and
specimen campaigns with unknown germs (:mod:`.campaign`)."""

from . import campaign, galerkin, pce, prediction, stats

__all__ = ["campaign", "galerkin", "pce", "prediction", "stats"]
