"""Where :class:`planners.Polished` polishes from, in which order: the base's best (and, on a
:class:`~planners.MultiStart` problem, the best of its population's distinct kinds), a
:class:`~planners.GlobalStarts` problem's own starts after them, ordered best bound first
on a :class:`~planners.StartBounds` problem.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ._polish_protocols import GlobalStarts, StartBounds
from ._polish_records import Start
from ._problem import MultiStart
from ._result import OptimizeResult

__all__ = ["labelled_starts", "ordered"]


def _starts(
    name: str, settings: Any, problem: Any, run: OptimizeResult
) -> tuple[list[np.ndarray], str]:
    """Where to polish from, and a note for the reason when it is not what was asked.

    The base's best point; on a :class:`MultiStart` problem asking for ``k > 1``
    starts, the best point of each of the ``k`` best distinct kinds among the base's
    best and its population (the base's best first).
    """
    best = np.asarray(run.x, dtype=float)
    if not isinstance(problem, MultiStart):
        return [best], ""
    k = int(problem.polish_starts(settings))
    if k <= 1:
        return [best], ""
    if run.population is None:
        why = f"{name} returned no population"
        return [best], f"{why}: polished its best only, not {k} starts"
    X = np.concatenate([best[None, :], np.asarray(run.population, dtype=float)])
    f = np.concatenate([[-np.inf], np.asarray(run.population_fun, dtype=float)])  # best leads
    return [X[i] for i in problem.select_starts(X, f, k)], ""


def labelled_starts(
    name: str, settings: Any, problem: Any, run: OptimizeResult
) -> tuple[list[Start], str, dict[str, Any]]:
    """The base's starts (``"swarm"``), then a :class:`GlobalStarts` problem's own (after
    a base with a population only: a planner's path is polished as it is), the note, and
    the problem's figures about the base."""
    starts, note = _starts(name, settings, problem, run)
    labelled = [Start("swarm", x) for x in starts]
    if not isinstance(problem, GlobalStarts):
        return labelled, note, {}
    more, info = problem.global_starts(settings, np.stack(starts))
    if run.population is None:
        more = []  # the base's own path only (module docstring)
    more = [Start(label, x, cover) for label, x, cover in more]
    return labelled + more, note, dict(info) | {"polish_offered": len(more)}


def ordered(settings: Any, problem: Any, starts: list[Start]) -> tuple[list[Start], np.ndarray]:
    """The starts best bound first, and their bounds (:class:`StartBounds`, else
    ``-inf`` and the order kept), ``cover`` following. Of equal bounds the problem's own
    start (a class's shortest path) goes before the base's: it converges sooner."""
    if not isinstance(problem, StartBounds) or len(starts) < 2:
        return starts, np.full(len(starts), -np.inf)
    X = np.stack([np.asarray(s.x, dtype=float) for s in starts])
    bounds = np.asarray(problem.start_bounds(settings, X), dtype=float)
    bounds = np.where(np.isnan(bounds), -np.inf, bounds)  # NaN: nothing known
    base = np.array([s.label == "swarm" for s in starts])
    if not np.isfinite(bounds).any():
        return starts, bounds
    order = np.lexsort((np.arange(len(starts)), base, bounds))
    where = np.empty_like(order)
    where[order] = np.arange(order.size)
    moved = [starts[i] for i in order]
    moved = [dataclasses.replace(s, cover=_moved(s.cover, where)) for s in moved]
    return moved, bounds[order]


def _moved(cover: int | None, where: np.ndarray) -> int | None:
    """A start's ``cover`` after the starts were reordered (``where[i]``: i's new place)."""
    return None if cover is None else int(where[cover])
