"""The route graph planner ``graph``: the ``k`` shortest routes of distinct route classes
of the tangent visibility graph (``scenarios``' geometry), fitted to the spline
parametrisation: a deterministic, strong start for the IPOPT polish (``graph+ipopt``
polishes each of them and keeps the shortest certified path).

It runs on the one driver (:class:`planners.Driven`): a :class:`~planners.Run` whose one
ask is the fitted splines and which halts after their values are told, so the driver
counts the evaluations (one per route), keeps the evaluation-exact history and the best,
and builds the result with the one verdict, as for every other solver.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from planners import Driven, Problem, Run, Stop, Termination, drive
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
class GraphRoutes:
    """The k shortest routes of the tangent visibility graph, fitted to splines.

    Parameters
    ----------
    k : int, default 4
        How many distinct route classes (shortest first).
    """

    k: int = 4
    name: ClassVar[str] = "graph"

    def __post_init__(self) -> None:
        integer(self.k, self.name, "k", minimum=1, maximum=64)

    def params(self) -> dict[str, Any]:
        return asdict(self)

    def solve(self, problem: Any, *, rng: int | np.random.Generator | None = None):
        """Evaluate the fitted splines of the ``k`` routes; the best is ``x``, all of them
        the ``population`` (deterministic: ``rng`` is recorded, not used)."""
        path_scene(problem, self.name)
        driven = Driven(self.name, problem, self._start, [rng], Termination(), single=True)
        return drive(driven, problem)[0]

    def _start(self, problem: Problem, gens: tuple[np.random.Generator, ...]) -> Planned:
        X = problem.route_starts(self.k)
        if len(X):
            return Planned(X, Stop("method", f"{len(X)} route(s) of the visibility graph", True))
        return Planned(problem.straight_line()[None, :], Stop("method", _NONE))


_NONE = "no feasible route: the straight line"
