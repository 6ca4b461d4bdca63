"""The route graph planner ``graph``: the ``k`` shortest routes of distinct route classes
of the tangent visibility graph (``scenarios``' geometry), fitted to the spline
parametrisation: a deterministic, strong start for the IPOPT polish (``graph+ipopt``
polishes each of them and keeps the shortest certified path).

It runs on the one driver (a :class:`planners.DrivenSolver`): a :class:`~planners.Run`
whose one ask is the fitted splines and which halts after their values are told, so the
driver counts the evaluations (one per route), keeps the evaluation-exact history and the
best, and builds the result with the one verdict, as for every other solver.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from planners import DrivenSolver, Problem, Run, Stop, Termination
from planners.validation import InputError, integer
from scenarios import PathProblem

__all__ = ["GraphRoutes", "path_scene"]


def path_scene(problem: Any, who: str) -> Any:
    """``problem``'s scenario; an :class:`~planners.validation.InputError` naming ``who``
    when ``problem`` is no :class:`scenarios.PathProblem`."""
    if not isinstance(problem, PathProblem):
        raise InputError(f"{who}: problem {problem.name!r} is not a path problem")
    return problem.scenario


class Planned(Run):
    """A planner's run: the one ask is the planned points ``X (n, d)``, the one tell ends
    it for ``stop``; ``population`` and ``population_fun`` are what was planned."""

    nit = 0

    def __init__(self, X: np.ndarray, stop: Stop) -> None:
        self._X, self._stop, self._f = X[None], stop, None

    def ask(self) -> np.ndarray:
        return self._X

    def tell(self, X: np.ndarray, f: np.ndarray) -> None:
        self._f = f[0]

    def halted(self) -> Stop | None:
        return None if self._f is None else self._stop

    def fields(self, r: int) -> dict[str, Any]:
        return {"population": self._X[0], "population_fun": self._f}


@dataclass(frozen=True)
class GraphRoutes(DrivenSolver):
    """The k shortest routes of the tangent visibility graph, fitted to splines.

    Parameters
    ----------
    k : int, default 4
        How many distinct route classes (shortest first).

    Notes
    -----
    ``solve`` evaluates the fitted splines of the ``k`` routes; the best is ``x``, all of
    them the ``population`` (deterministic: ``rng`` is recorded, not used). It takes no
    callback: the plan is one step.
    """

    k: int = 4
    name: ClassVar[str] = "graph"
    supports_callback: ClassVar[bool] = False
    supports_ask_tell: ClassVar[bool] = False

    def __post_init__(self) -> None:
        integer(self.k, self.name, "k", minimum=1, maximum=64)

    def termination(self) -> Termination:
        """None: the run halts after its one step."""
        return Termination()

    def begin(self, problem: Problem, gens: tuple[np.random.Generator, ...]) -> Planned:
        path_scene(problem, self.name)
        X = problem.route_starts(self.k)
        if len(X):
            return Planned(X, Stop("method", f"{len(X)} route(s) of the visibility graph", True))
        return Planned(problem.straight_line()[None, :], Stop("method", _NONE))


_NONE = "no feasible route: the straight line"
