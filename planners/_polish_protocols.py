"""The capabilities a problem offers :class:`planners.Polished`, as protocols: a polish
(:class:`Polishable`), starts of its own (:class:`GlobalStarts`), lower bounds on what a
start can reach (:class:`StartBounds`) and a finer representation of a point
(:class:`Refinable`). The problem declares them by its methods; :mod:`planners._polish`
composes them without knowing what the problem is.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from ._polish_records import Polish, PolishBudget

__all__ = ["GlobalStarts", "Polishable", "Refinable", "StartBounds"]


@runtime_checkable
class Polishable(Protocol):
    """A problem that offers a local polish (the capability :class:`Polished` uses).

    A polish that tries again after a failure (a path: on more splines) reads ``budget``:
    no second attempt when the budget stopped the first, and the second within what is left.
    :class:`Polished` passes ``budget`` only when the base has one (``max_nfev``), so a
    ``polish(x0, settings)`` of two arguments still serves an unbounded base."""

    def polish(self, x0: np.ndarray, settings: Any, budget: PolishBudget | None = None) -> Polish:
        """``budget``: what the polish may spend (:class:`PolishBudget`; None: unbounded),
        ``settings`` already capped to it."""
        ...


@runtime_checkable
class GlobalStarts(Protocol):
    """A problem that can name starts of its own for its polish, beyond the base's (for a
    path: the visibility graph's shortest routes of other classes), the capability
    :class:`Polished` composes for a base that returned a population.

    ``global_starts(settings, chosen)`` gets the base's starts ``(m, dim)`` (its best first)
    and returns labelled starts ``[(label, x, cover), ...]`` (none when the settings ask for
    none), ``cover`` the index in ``chosen`` of a start of the same kind or None, and a dict
    of scalars about the base's best (kept in the result's ``extra``). Of two starts of one
    kind the second polished (the base's first, or the problem's when bounds put it first,
    :class:`StartBounds`) is polished only when the first failed: a kind is not polished
    twice, and a start that IPOPT cannot certify does not lose its kind.
    """

    def global_starts(
        self, settings: Any, chosen: np.ndarray
    ) -> tuple[list[tuple[str, np.ndarray, int | None]], dict[str, Any]]: ...


@runtime_checkable
class StartBounds(Protocol):
    """A problem that bounds from below the value a polish from each start can reach (for a
    path: the exact shortest length of the start's route class), the capability
    :class:`Polished` uses to polish its starts best bound first and to skip those that
    cannot win.

    ``start_bounds(settings, X)`` returns ``(m,)`` lower bounds, for the starts ``X`` ``(m,
    dim)``, on the value of any point the polish accepts from each; ``-inf``: unknown.
    """

    def start_bounds(self, settings: Any, X: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class Refinable(Protocol):
    """A problem that can refine a polished point in a finer representation of its own (a
    path: more splines), the capability :class:`Polished` applies to its best accepted point.

    ``refine(x, settings)`` returns None when the settings ask for no refinement, else a
    :class:`Polish` whose ``problem`` is the finer problem its ``x`` belongs to (None: ``x``
    is the problem's own, the refinement kept nothing) and whose ``nfev`` counts its own
    evaluations. The result's ``x`` is then a point of that finer problem: the problem says
    in ``extra`` how a consumer finds it (a path problem: ``for_path(x)``).
    """

    def refine(self, x: np.ndarray, settings: Any) -> Polish | None: ...
