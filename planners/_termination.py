"""When a run stops, and what its result then says: termination criteria as plain data, one verdict.

A criterion is a small frozen dataclass (picklable, comparable: a study file can carry it):
:class:`MaxIterations`, :class:`MaxEvaluations`, :class:`Target`, :class:`Stall`,
:class:`Time`. ``a | b`` (or :func:`any_of`) composes them into a :class:`Termination`, met
when any of its criteria is. The driver (:mod:`planners._driver`) checks a run's criteria
after each step in one fixed order, ``Target``, the callback, ``Stall``, the method's own
convergence, ``Time``, ``MaxIterations``, ``MaxEvaluations``, so that a step meeting several
reports the first; :func:`verdict` is the one place that turns why a run stopped into
scipy's ``(success, message)``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from ._stepping import STOPPED_BY_CALLBACK
from .validation import integer, real

__all__ = ["MaxEvaluations", "MaxIterations", "Stall", "Stop", "Target", "Termination", "Time"]
__all__ += ["any_of", "rules", "verdict"]

#: Stop kinds that spend a budget (the iterations, the evaluations, the time).
BUDGETS = frozenset({"iterations", "evaluations", "time"})


@dataclass(frozen=True)
class Stop:
    """Why a run stopped: a ``kind`` (``"target"``, ``"callback"``, ``"stall"``,
    ``"converged"``, ``"method"``, ``"time"``, ``"iterations"``, ``"evaluations"``,
    ``"caller"``), the reason as a sentence, and whether the stop is a convergence test in
    scipy's sense (a success when no target is set)."""

    kind: str
    reason: str
    success: bool = False


class Progress(Protocol):
    """What a criterion reads of a batch of ``R`` runs after a step (see the driver)."""

    nit: int  # iterations done
    nfev: int  # evaluations spent by a live run
    batch: int  # evaluations of a run's next step
    t0: float  # time.perf_counter() at the start

    @property
    def best(self) -> np.ndarray: ...  # (R,) best value so far

    def best_ago(self, k: int) -> np.ndarray: ...  # (R,) best value k iterations ago


class _Criterion:
    """What every criterion shares: ``a | b`` gives a :class:`Termination` of both."""

    __slots__ = ()

    def __or__(self, other: Termination | Criterion | None) -> Termination:
        return any_of(self, other)

    def __ror__(self, other: Termination | Criterion | None) -> Termination:
        return any_of(other, self)


@dataclass(frozen=True)
class Target(_Criterion):
    """Stop a run as soon as its best value is ``<= value`` (a success)."""

    value: float

    def __post_init__(self) -> None:
        real(self.value, "target", "value")

    def met(self, p: Progress) -> np.ndarray | bool:
        return p.best <= self.value

    def stop(self) -> Stop:
        return Stop("target", f"target {self.value:g} reached", True)


@dataclass(frozen=True)
class Stall(_Criterion):
    """Stop a run after iteration ``t >= iterations`` when its best value has improved by no
    more than ``tol`` since iteration ``t - iterations`` (a convergence test: a success
    without a target)."""

    iterations: int
    tol: float = 0.0

    def __post_init__(self) -> None:
        integer(self.iterations, "stall", "iterations", minimum=1)
        real(self.tol, "stall", "tol", minimum=0.0)

    def met(self, p: Progress) -> np.ndarray | bool:
        if p.nit < self.iterations:
            return False
        return p.best >= p.best_ago(self.iterations) - self.tol

    def stop(self) -> Stop:
        return Stop(
            "stall",
            f"best value improved by <= {self.tol:g} over the last {self.iterations} iterations",
            True,
        )


@dataclass(frozen=True)
class Time(_Criterion):
    """Stop every run once ``seconds`` of wall-clock time have passed since the start (a
    budget: not reproducible, so a study should prefer evaluations)."""

    seconds: float

    def __post_init__(self) -> None:
        real(self.seconds, "time", "seconds", minimum=0.0, strict=True)

    def met(self, p: Progress) -> np.ndarray | bool:
        return time.perf_counter() - p.t0 >= self.seconds

    def stop(self) -> Stop:
        return Stop("time", f"time limit of {self.seconds:g} s reached")


@dataclass(frozen=True)
class _Cap(_Criterion):
    """A budget of ``n`` (iterations or evaluations), at least ``least``; its stop is a
    budget's (``kind``), the same for every ``n``."""

    n: int
    where: ClassVar[str]
    least: ClassVar[int]
    kind: ClassVar[str]

    def __post_init__(self) -> None:
        integer(self.n, self.where, "n", minimum=self.least)

    def stop(self) -> Stop:
        return Stop(self.kind, f"maximum number of {self.kind} reached")


@dataclass(frozen=True)
class MaxIterations(_Cap):
    """Stop after ``n`` iterations."""

    where, least, kind = "max_iterations", 0, "iterations"

    def met(self, p: Progress) -> np.ndarray | bool:
        return p.nit >= self.n


@dataclass(frozen=True)
class MaxEvaluations(_Cap):
    """Stop before a step would spend more than ``n`` evaluations (whole steps only)."""

    where, least, kind = "max_evaluations", 1, "evaluations"

    def met(self, p: Progress) -> np.ndarray | bool:
        return p.nfev + p.batch > self.n


Criterion = Target | Stall | Time | MaxIterations | MaxEvaluations
# The order in which the driver checks a step's criteria (the callback sits after Target,
# the method's own convergence after Stall).
_ORDER = (Target, Stall, Time, MaxIterations, MaxEvaluations)


@dataclass(frozen=True)
class Termination:
    """Any of ``criteria`` stops a run; ``a | b`` adds criteria. Plain data, like them."""

    criteria: tuple[Criterion, ...] = ()

    def __or__(self, other: Termination | Criterion | None) -> Termination:
        return any_of(self, other)

    def __ror__(self, other: Termination | Criterion | None) -> Termination:
        return any_of(other, self)

    def first(self, kind: type) -> tuple[Criterion, ...]:
        """The criteria of type ``kind``, in the order given."""
        return tuple(c for c in self.criteria if type(c) is kind)

    @property
    def target(self) -> float | None:
        """The lowest target value, or None: what the verdict judges success by."""
        values = [c.value for c in self.first(Target)]
        return min(values) if values else None

    @property
    def max_evaluations(self) -> int | None:
        """The lowest evaluation budget (:class:`MaxEvaluations`), or None: what a polish
        after the run may spend is what the run left of it (:class:`planners.Budget`)."""
        return min((c.n for c in self.first(MaxEvaluations)), default=None)

    @property
    def longest_stall(self) -> int:
        """The most iterations a :class:`Stall` looks back (0 without one)."""
        return max((c.iterations for c in self.first(Stall)), default=0)

    def ordered(self) -> tuple[tuple[Criterion, ...], ...]:
        """The criteria in three groups, checked before the callback (targets), after it
        (stalls), and after the method's own convergence (the budgets)."""
        groups = ((Target,), (Stall,), (Time, MaxIterations, MaxEvaluations))
        ranked = sorted(self.criteria, key=lambda c: _ORDER.index(type(c)))
        return tuple(tuple(c for c in ranked if type(c) in g) for g in groups)

    def __str__(self) -> str:
        return " | ".join(map(repr, self.criteria)) or "none"


def rules(
    *,
    target: float | None = None,
    iterations: int | None = None,
    max_nfev: int | None = None,
    stall: tuple[int | None, float] = (None, 0.0),
) -> Termination:
    """The stopping rules of a configuration's usual fields, each None when not set:
    ``target``, ``stall`` (``(iterations, tol)`` of a :class:`Stall`), ``iterations``,
    ``max_nfev``."""
    return any_of(
        None if target is None else Target(target),
        None if stall[0] is None else Stall(stall[0], stall[1]),
        None if iterations is None else MaxIterations(iterations),
        None if max_nfev is None else MaxEvaluations(max_nfev),
    )


def any_of(*parts: Termination | Criterion | None) -> Termination:
    """One :class:`Termination` of the criteria ``parts`` (None are skipped)."""
    out: list[Criterion] = []
    for p in parts:
        if isinstance(p, Termination):
            out.extend(p.criteria)
        elif p is not None:
            if not isinstance(p, _Criterion):
                raise TypeError(f"not a termination criterion: {p!r}")
            out.append(p)
    return Termination(tuple(out))


def verdict(fun: float, target: float | None, stop: Stop) -> tuple[bool, str]:
    """``(success, message)`` of a run that stopped for ``stop`` with best value ``fun``.

    A reached target is a success; then a run that found no finite value fails; a stop by
    the callback or the caller is no success; with a target set, any other stop failed to
    reach it; without one, the stop's own ``success`` (a convergence test) decides.
    """
    if stop.kind == "target" or (target is not None and fun <= target):
        return True, f"target {target:g} reached"
    if not math.isfinite(fun):
        return False, "no finite objective value found"
    if stop.kind in ("callback", "caller"):
        return False, stop.reason
    if target is not None:
        if stop.kind in BUDGETS:
            return False, f"target {target:g} not reached within the budget"
        return False, f"target {target:g} not reached: {stop.reason}"
    return stop.success, stop.reason


#: The stop of a run its callback ended.
BY_CALLBACK = Stop("callback", STOPPED_BY_CALLBACK)
