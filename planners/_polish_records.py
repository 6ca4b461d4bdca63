"""The typed records of :class:`planners.Polished`: a start, what the polish may spend, what it
spent, the accepted best, and scipy's acceptance rule; and :class:`Polish`, what a problem's
polish returns.

- :class:`Start`: where a polish starts (``label``: ``"swarm"`` for the base's, else the
  problem's own, :class:`planners.GlobalStarts`), and ``cover``, the index of a start of the
  same kind.
- :class:`Budget` (``PolishBudget``, its earlier name): the evaluations the polish may spend,
  what the base's run left of the :class:`~planners.MaxEvaluations` of its termination (the
  one the driver stopped it by), the one place where the budget is subtracted and where a
  method's settings are capped to it; handed to the problem's polish, its refinement and
  its retry.
- :class:`Spent`: what the polish spent, and whether its budget stopped it (a fact the retry
  reads, not a guess from ``max_iter``).
- :class:`Best`: the accepted point, its value, the polish that found it, its start, and the
  refinement of it (:class:`planners.Refinable`) when one was kept.
- :func:`rejection`: scipy's rule (``differential_evolution(polish=True)``) in a few lines.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._termination import Termination

__all__ = ["Best", "Budget", "Polish", "PolishBudget", "Spent", "Start", "rejection"]


@dataclass(frozen=True)
class Polish:
    """What a problem's ``polish`` returns.

    Attributes
    ----------
    x : ndarray, shape (dim,)
        The polished point (meaningful when ``success``).
    success : bool
        Whether the polish converged *and* the problem vouches for the point (a path
        problem: the clearance is certified).
    nfev : int
        Evaluations the polish spent on its own model of the objective.
    nit : int
        Iterations of the local method.
    message : str
        Why it succeeded or failed (one line).
    extra : dict
        Problem-specific scalars (flattened into the result's ``extra`` with the prefix
        ``polish_``).
    problem : object, optional
        The problem ``x`` is a point of when it is not the one polished (a finer one: a
        refinement, :class:`Refinable`, or a polish that moved there to succeed; its value
        and bounds count); None: the problem polished.
    """

    x: np.ndarray
    success: bool
    nfev: int
    nit: int
    message: str
    extra: dict[str, Any] = field(default_factory=dict)
    problem: Any = None


@dataclass(frozen=True)
class Start:
    """One start of the polish: its ``label`` (``"swarm"``: one of the base's points), the
    point ``x`` and ``cover``, the index of an earlier start of the same kind (None: none)."""

    label: str
    x: np.ndarray
    cover: int | None = None


@dataclass(frozen=True)
class Budget:
    """What a polish may spend: ``evaluations`` left of the base's budget ``of`` (None: the
    base declared no budget, the polish is unbounded), and whether its settings were lowered
    to fit (``capped``: the budget, not the user's settings, set the polish's own cap).

    :meth:`after_run` reads the budget from the base's declared termination (its
    :class:`~planners.MaxEvaluations`, what the driver stopped the run by), so nothing
    guesses it from a parameter's name.

    The polish of one start is handed ``left(spent, reserve)`` of it (``reserve``: the
    evaluation of the polished point it must leave), its settings through :meth:`cap`.
    """

    evaluations: int | None = None
    of: int | None = None
    capped: bool = False

    @classmethod
    def after(cls, budget: int | None, nfev: int) -> Budget:
        """What a base with the evaluation budget ``budget`` leaves after ``nfev``."""
        return cls(None if budget is None else int(budget) - int(nfev), budget)

    @classmethod
    def after_run(cls, termination: Termination | None, nfev: int) -> Budget:
        """What a run stopped by ``termination`` (None: it declares none, unbounded) leaves
        after ``nfev`` evaluations."""
        return cls.after(None if termination is None else termination.max_evaluations, nfev)

    @property
    def bounded(self) -> bool:
        return self.evaluations is not None

    def left(self, spent: int, reserve: int = 0) -> Budget:
        """The budget after ``spent`` evaluations, ``reserve`` more kept back."""
        if self.evaluations is None:
            return self
        return dataclasses.replace(self, evaluations=self.evaluations - spent - reserve)

    def allows(self, n: int) -> bool:
        """Whether ``n`` evaluations fit in it."""
        return self.evaluations is None or n <= self.evaluations

    def cap(self, settings: Any) -> tuple[Any, Budget]:
        """``settings`` with the method's own cap no higher than the evaluations left: its
        evaluation cap when it declares one (a field ``max_nfev``), else its iteration cap
        (``max_iter``; an iteration costs at least one evaluation, so this bounds it loosely
        and :class:`planners.Polished` rejects a polish that spent more); and the budget
        with ``capped`` set when the cap was lowered."""
        room = self.evaluations
        if room is None or not dataclasses.is_dataclass(settings):
            return settings, self
        names = {f.name for f in dataclasses.fields(settings)}
        for key in ("max_nfev", "max_iter"):
            if key in names:
                value = getattr(settings, key)
                if value is None or value > room:
                    lowered = dataclasses.replace(settings, **{key: room})
                    return lowered, dataclasses.replace(self, capped=True)
                return settings, self
        return settings, self


#: The earlier name of :class:`Budget` (the path polish and its tests use it).
PolishBudget = Budget


@dataclass(frozen=True)
class Spent:
    """What the polish spent: ``nfev`` its own evaluations (the method's model, a finer
    problem's values, the refinement), ``nit`` its iterations, ``evaluated`` the evaluations
    of the problem itself (one per polished point), ``last`` the last value evaluated,
    ``starts`` polished, ``pruned`` skipped by their bounds, and ``stopped`` whether its
    budget stopped it (a start left unpolished, a polish over it, or a cap it lowered)."""

    nfev: int = 0
    nit: int = 0
    evaluated: int = 0
    last: float | None = None
    starts: int = 0
    pruned: int = 0
    stopped: bool = False

    def plus(self, nfev: int, nit: int, evaluated: int = 0) -> Spent:
        return dataclasses.replace(
            self, nfev=self.nfev + nfev, nit=self.nit + nit, evaluated=self.evaluated + evaluated
        )

    @property
    def total(self) -> int:
        """Every evaluation the polish spent, its own and the problem's."""
        return self.nfev + self.evaluated


@dataclass(frozen=True)
class Best:
    """The accepted polish: point ``x`` and value ``fun``, the ``polish`` that found it, the
    index ``start`` of its start, and the kept ``refined`` polish of it (None: none)."""

    x: np.ndarray
    fun: float
    polish: Any
    start: int
    refined: Any = None


def rejection(x: np.ndarray, fun: float, base: float, box: tuple) -> str | None:
    """Why a successful polish's point is not kept (None: it is), scipy's rule: the point
    lies in the bounds ``box`` and its value ``fun`` is strictly below ``base`` (a failed
    polish is not even evaluated)."""
    if not np.all((x >= box[0]) & (x <= box[1])):
        return "polished point outside the bounds"
    if not fun < base:
        return f"polished value {fun:.6g} not better than {base:.6g}"
    return None
