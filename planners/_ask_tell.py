"""A solver that writes only its step: :class:`AskTellSolver`.

A subclass is a frozen dataclass (its parameters, hashed into stores like every solver's)
with ``ask(problem, rng, best) -> X``: the next points ``(n, dim)`` of one run, from the
run's Generator ``rng`` and the best point so far ``best`` (None before the first step).
The driver (:mod:`planners._driver`) does the rest: the loop, the seed, the evaluation count
and history, the callback, the stopping rules of :meth:`AskTellSolver.termination`
(``iterations``, ``max_nfev``, ``target``), the verdict and the result; ``solve``,
``solve_many``, ``ask_tell``/``start`` (ask/tell by hand) and the studies come with it
(from :class:`~planners._solver.DrivenSolver`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ._driver import Run
from ._problem import Problem
from ._solver import DrivenSolver
from ._termination import Termination, rules
from .validation import integer, real

__all__ = ["AskTellSolver"]


@dataclass(frozen=True)
class AskTellSolver(DrivenSolver):
    """Base of a solver that writes ``ask(problem, rng, best)`` only (see the module doc).

    Parameters
    ----------
    iterations : int, default 100
        Steps of a run.
    max_nfev : int, optional
        Evaluation budget (whole steps only).
    target : float, optional
        Stop a run as soon as its best value is ``<= target`` (a success).
    """

    iterations: int = 100
    max_nfev: int | None = None
    target: float | None = None

    name: ClassVar[str] = "ask-tell"

    def __post_init__(self) -> None:
        integer(self.iterations, self.name, "iterations", minimum=1)
        if self.max_nfev is not None:
            integer(self.max_nfev, self.name, "max_nfev", minimum=1)
        if self.target is not None:
            real(self.target, self.name, "target")

    def ask(self, problem: Problem, rng: np.random.Generator, best: np.ndarray | None) -> Any:
        """The next points ``(n, dim)`` of a run (what a subclass writes)."""
        raise NotImplementedError(f"{type(self).__name__} writes no ask()")

    def termination(self) -> Termination:
        """The configuration's stopping rules: ``target``, ``iterations``, ``max_nfev``."""
        return rules(target=self.target, iterations=self.iterations, max_nfev=self.max_nfev)

    def begin(self, problem: Problem, gens: tuple[np.random.Generator, ...]) -> _Steps:
        return _Steps(self, problem, gens[0])


class _Steps(Run):
    """One run of an :class:`AskTellSolver`: its ``ask``, the driver's best so far."""

    def __init__(self, solver: AskTellSolver, problem: Problem, rng: np.random.Generator):
        self._ask, self._problem, self._rng = solver.ask, problem, rng
        self._d = np.asarray(problem.lower).size
        self._best: np.ndarray | None = None  # the driver's best point, once there is one
        self.nit = 0

    def ask(self) -> np.ndarray:
        if self._best is None and self.nit:  # the driver keeps it in place from now on
            self._best = self.driver.best_x[0]
        X = np.asarray(self._ask(self._problem, self._rng, self._best), dtype=float)
        return X[None] if X.ndim == 2 and X.shape[1] == self._d else X.reshape(1, -1, self._d)

    def tell(self, X: np.ndarray, f: np.ndarray) -> None:
        self.nit += 1
