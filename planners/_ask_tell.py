"""A solver that writes only its step: :class:`AskTellSolver`.

A subclass is a frozen dataclass (its parameters, hashed into stores like every solver's)
with ``ask(problem, rng, best) -> X``: the next points ``(n, dim)`` of one run, from the
run's Generator ``rng`` and the best point so far ``best`` (None before the first step).
The driver (:mod:`planners._driver`) does the rest: the loop, the seed, the evaluation count
and history, the callback, the stopping rules of :meth:`AskTellSolver.termination`
(``iterations``, ``max_nfev``, ``target``), the verdict and the result; ``solve``,
``solve_many``, ``start`` (ask/tell by hand) and the studies come with it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from ._driver import Driven, Run, drive
from ._problem import Problem
from ._result import OptimizeResult
from ._stepping import Callback, for_run
from ._termination import MaxEvaluations, MaxIterations, Target, Termination, any_of
from .validation import integer, real

__all__ = ["AskTellSolver"]


@dataclass(frozen=True)
class AskTellSolver:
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
    supports_callback: ClassVar[bool] = True
    supports_ask_tell: ClassVar[bool] = True
    stopping_rules: ClassVar[tuple[str, ...]] = ("iterations", "max_nfev", "target")

    def __post_init__(self) -> None:
        integer(self.iterations, self.name, "iterations", minimum=1)
        if self.max_nfev is not None:
            integer(self.max_nfev, self.name, "max_nfev", minimum=1)
        if self.target is not None:
            real(self.target, self.name, "target")

    def ask(self, problem: Problem, rng: np.random.Generator, best: np.ndarray | None) -> Any:
        """The next points ``(n, dim)`` of a run (what a subclass writes)."""
        raise NotImplementedError(f"{type(self).__name__} writes no ask()")

    def params(self) -> dict[str, Any]:
        """The configuration as a plain dict (for stores and reports)."""
        return asdict(self)

    def termination(self) -> Termination:
        """The configuration's stopping rules: ``target``, ``iterations``, ``max_nfev``."""
        return any_of(
            None if self.target is None else Target(self.target),
            MaxIterations(self.iterations),
            None if self.max_nfev is None else MaxEvaluations(self.max_nfev),
        )

    def start(
        self, problem: Problem, *, rng: int | np.random.Generator | None = None, **how: Any
    ) -> Driven:
        """One run to step by hand: ``X = run.ask()``, ``run.tell(X, f)``, ``run.result()``."""

        def begin(problem: Problem, gens: tuple[np.random.Generator, ...]) -> _Steps:
            return _Steps(self, problem, gens[0])

        driven = Driven(self.name, problem, begin, [rng], self.termination(), single=True, **how)
        driven.run.driven = driven
        return driven

    def solve(
        self,
        problem: Problem,
        *,
        rng: int | np.random.Generator | None = None,
        callback: Callback | None = None,
    ) -> OptimizeResult:
        """Minimise ``problem`` (same seed, same result); ``callback`` after each step."""
        return drive(self.start(problem, rng=rng, callback=callback), problem)[0]

    def solve_many(
        self,
        problem: Problem,
        seeds: Sequence[int | np.random.Generator | None],
        *,
        callback: Callback | None = None,
    ) -> list[OptimizeResult]:
        """One run per seed (run ``r`` is ``solve(problem, rng=seeds[r])``)."""
        return [
            self.solve(problem, rng=s, callback=for_run(callback, r)) for r, s in enumerate(seeds)
        ]


class _Steps(Run):
    """One run of an :class:`AskTellSolver`: its ``ask``, the driver's best so far."""

    def __init__(self, solver: AskTellSolver, problem: Problem, rng: np.random.Generator):
        self._solver, self._problem, self._rng = solver, problem, rng
        self.driven: Driven | None = None
        self.nit = 0

    def ask(self) -> np.ndarray:
        best = None if self.nit == 0 else self.driven.best_x[0]
        X = np.asarray(self._solver.ask(self._problem, self._rng, best), dtype=float)
        return X.reshape(1, -1, np.asarray(self._problem.lower).size)

    def tell(self, X: np.ndarray, f: np.ndarray) -> None:
        self.nit += 1
