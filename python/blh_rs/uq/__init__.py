"""Uncertainty quantification on top of the model layer: statistics of ensembles
(:mod:`.stats`), polynomial chaos (:mod:`.pce`), the stochastic Galerkin system
(:mod:`.galerkin`), prediction of bounds under a new load (:mod:`.prediction`), and
specimen campaigns with unknown germs (:mod:`.campaign`) and the noise study
(:mod:`.noise`)."""

from . import campaign, galerkin, noise, pce, prediction, stats

__all__ = ["campaign", "galerkin", "noise", "pce", "prediction", "stats"]
