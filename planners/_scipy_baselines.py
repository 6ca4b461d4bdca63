"""The scipy baselines by their old address: differential evolution (:mod:`planners._de`)
and Nelder-Mead (:mod:`planners._nelder_mead`), both runs of the one driver."""

from __future__ import annotations

from ._de import DE_INITS, DE_STRATEGIES, DifferentialEvolution
from ._nelder_mead import NelderMead

__all__ = ["DE_INITS", "DE_STRATEGIES", "DifferentialEvolution", "NelderMead"]
