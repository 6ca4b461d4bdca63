"""What a solver may declare beyond ``name`` and ``solve`` (:class:`planners.Solver`), and
:class:`DrivenSolver`, the base every solver on the one run driver derives from.

What a solver declares is read through protocols checked with ``isinstance``, never probed
attribute by attribute:

- :class:`BatchSolver`: ``solve_many(problem, seeds)``, a batched equivalent of one
  ``solve`` per seed (same seed, same result); callers use it when it is declared.
- :class:`Configurable`: ``params()``, the solver's configuration as a flat dict (what a
  store records).
- :class:`Declares`: ``supports_callback`` and ``supports_ask_tell``; :class:`Terminates`:
  ``termination()``, its stopping rules as plain data (:class:`~planners.Termination`).
  :func:`capabilities` reads both (``swarmpath solvers NAME`` prints them); a solver that
  declares nothing supports none of it.

A solver on the driver writes two methods, ``begin(problem, gens) -> Run`` (the state of
its runs, :class:`~planners._driver.Run`) and ``termination()``; :class:`DrivenSolver`
gives it ``solve``, ``solve_many``, ``ask_tell`` (``start``), ``start_many`` and ``params``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ._driver import Driven, Run, drive
from ._problem import Problem
from ._result import OptimizeResult
from ._stepping import Callback, for_run
from ._termination import Termination
from .validation import InputError

__all__ = ["BatchSolver", "Capabilities", "Configurable", "Declares", "DrivenSolver"]
__all__ += ["Terminates", "capabilities", "params_of", "solve_batch"]

Seeds = Sequence[int | np.random.Generator | None]


@runtime_checkable
class BatchSolver(Protocol):
    """A solver that solves several seeds at once."""

    def solve_many(
        self, problem: Problem, seeds: Sequence[int | np.random.Generator | None]
    ) -> list[OptimizeResult]: ...


@runtime_checkable
class Configurable(Protocol):
    """A solver that reports its configuration."""

    def params(self) -> dict[str, Any]: ...


@runtime_checkable
class Declares(Protocol):
    """A solver that declares whether ``solve`` takes a ``callback`` and whether it can be
    stepped by ask/tell (``ask_tell(problem, rng=...)``)."""

    supports_callback: bool
    supports_ask_tell: bool


@runtime_checkable
class Terminates(Protocol):
    """A solver that declares its stopping rules as plain data."""

    def termination(self) -> Termination: ...


@dataclass(frozen=True)
class Capabilities:
    """What a solver declares it supports (see the module docstring).

    Attributes
    ----------
    callback : bool
        ``solve(..., callback=f)`` is supported.
    ask_tell : bool
        ``solver.ask_tell(problem, rng=...)`` gives a run to step with ``ask``/``tell``.
    termination : Termination, optional
        Its configuration's stopping rules (None: it declares none).
    """

    callback: bool = False
    ask_tell: bool = False
    termination: Termination | None = None


def capabilities(solver: Any) -> Capabilities:
    """The capabilities the solver instance ``solver`` declares; none if it declares none.

    Examples
    --------
    >>> from planners import PSO, capabilities
    >>> caps = capabilities(PSO(iterations=50))
    >>> caps.ask_tell, str(caps.termination)
    (True, 'MaxIterations(n=50)')
    """
    term = solver.termination() if isinstance(solver, Terminates) else None
    if not isinstance(solver, Declares):
        return Capabilities(termination=term)
    return Capabilities(bool(solver.supports_callback), bool(solver.supports_ask_tell), term)


class OneOfMany:
    """``solve`` as the first result of ``solve_many`` for one seed (a run of a batch is
    bit-identical to the run alone)."""

    __slots__ = ()

    def solve(
        self,
        problem: Problem,
        *,
        rng: int | np.random.Generator | None = None,
        callback: Callback | None = None,
    ) -> OptimizeResult:
        """Minimise ``problem`` (same seed, same result).

        ``callback(intermediate_result)`` is called after each step of the run with an
        :class:`~planners.IntermediateResult` (``x``, ``fun``, ``nit``, ``nfev``); returning
        True (or raising StopIteration) stops the run there, with ``success=False`` and the
        message ``"stopped by callback"``.
        """
        return self.solve_many(problem, [rng], callback=callback)[0]  # type: ignore[attr-defined]


class DrivenSolver(OneOfMany):
    """The base of a solver on the driver: it writes ``begin`` and ``termination``.

    A subclass is a frozen dataclass (its fields are its configuration, hashed into stores:
    this base adds no field and no state) with

    - ``begin(problem, gens) -> Run``: the state of one run per Generator of ``gens`` (a
      tuple of one unless the class sets ``vectorised``: then the runs of ``solve_many``
      are stepped as one array), from the bounds-checked ``problem``;
    - ``termination() -> Termination``: its stopping rules, from its fields.

    The driver (:class:`~planners._driver.Driven`) does the rest: the seeds (``resolve_rng``),
    the count, the history, the callback, the verdict and the result.

    ``ask_tell(problem, rng=...)`` is the run to step by hand; ``start`` is the same method
    for every solver whose configuration has no field named ``start``: CMA-ES's has one (its
    initial mean, hashed into stores, so it cannot be renamed), which is why the method
    every solver has is ``ask_tell``.

    Examples
    --------
    >>> from planners import PSO
    >>> from scenarios import benchmark
    >>> f = benchmark("sphere", 5)
    >>> run = PSO(iterations=200).ask_tell(f, rng=1)
    >>> while not run.finished:
    ...     X = run.ask()
    ...     run.tell(X, f.evaluate(X))
    >>> run.result().fun == PSO(iterations=200).solve(f, rng=1).fun
    True
    """

    __slots__ = ()
    name: ClassVar[str]
    supports_callback: ClassVar[bool] = True
    supports_ask_tell: ClassVar[bool] = True
    #: ``begin`` takes every seed's Generator at once (the runs stepped as one array).
    vectorised: ClassVar[bool] = False

    def begin(self, problem: Problem, gens: tuple[np.random.Generator, ...]) -> Run:
        """The state of one run per Generator of ``gens`` (what a subclass writes)."""
        raise NotImplementedError(f"{type(self).__name__} writes no begin()")

    def termination(self) -> Termination:
        """The configuration's stopping rules (what a subclass writes)."""
        raise NotImplementedError(f"{type(self).__name__} writes no termination()")

    def rules_for(self, problem: Problem) -> Termination:
        """The stopping rules handed to the driver on ``problem``: :meth:`termination`,
        unless a solver's rules depend on the problem (Nelder-Mead's defaults scale with
        the dimension)."""
        return self.termination()

    def params(self) -> dict[str, Any]:
        """The configuration as a plain dict (for stores and reports)."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]

    def driven(
        self,
        problem: Problem,
        seeds: Seeds,
        *,
        single: bool = False,
        callback: Callback | None = None,
    ) -> Driven:
        """The driver of the runs of ``seeds`` (``single``: one run, unbatched shapes)."""
        term = self.rules_for(problem)
        return Driven(self.name, problem, self.begin, seeds, term, single=single, callback=callback)

    def ask_tell(self, problem: Problem, *, rng: int | np.random.Generator | None = None) -> Driven:
        """One run to step by hand: ``X = run.ask()`` (``(n, dim)``), ``run.tell(X, f)``,
        ``run.finished``, ``run.result()`` (what :meth:`solve` returns, bit for bit, when
        ``f`` holds the problem's values). ``problem.evaluate`` is not called."""
        return self.driven(problem, [rng], single=True)

    start = ask_tell

    def start_many(self, problem: Problem, seeds: Seeds) -> Driven:
        """A batch of runs to step by hand (a ``vectorised`` solver): ``ask`` gives
        ``(R, n, d)``, ``tell`` takes ``(R, n)`` values and ``results()`` is what
        :meth:`solve_many` returns."""
        if len(seeds) == 0 or not self.vectorised:
            why = "at least one seed" if self.vectorised else "a vectorised solver"
            raise InputError(f"{self.name}: start_many needs {why}")
        return self.driven(problem, seeds)

    def solve_many(
        self, problem: Problem, seeds: Seeds, *, callback: Callback | None = None
    ) -> list[OptimizeResult]:
        """One run per seed; result ``r`` is bit-identical to ``solve(problem,
        rng=seeds[r])``. A ``vectorised`` solver steps them as one array (``wall_time_s``:
        the batch's time divided by the runs; the ``callback`` is called for each run still
        going, in order). ``intermediate_result.run`` is the run's index in ``seeds``;
        returning True stops that run only."""
        if self.vectorised:
            return drive(self.driven(problem, seeds, callback=callback), problem) if seeds else []
        return [
            drive(self.driven(problem, [s], callback=for_run(callback, r)), problem)[0]
            for r, s in enumerate(seeds)
        ]


def solve_batch(
    solver: Any,
    problem: Problem,
    seeds: Sequence[int | np.random.Generator | None],
    *,
    callback: Callback | None = None,
) -> list[OptimizeResult]:
    """One result per seed: ``solve_many`` for a :class:`BatchSolver`, else ``solve`` per
    seed; ``callback`` (given only when not None) sees each run's index."""
    more = {} if callback is None else {"callback": callback}
    if isinstance(solver, BatchSolver):
        return solver.solve_many(problem, seeds, **more)
    if callback is None:
        return [solver.solve(problem, rng=s) for s in seeds]
    return [
        solver.solve(problem, rng=s, callback=for_run(callback, r)) for r, s in enumerate(seeds)
    ]


def params_of(solver: Any, default: dict[str, Any] | None = None) -> dict[str, Any]:
    """``solver.params()`` for a :class:`Configurable` solver, else ``default`` (or ``{}``)."""
    if isinstance(solver, Configurable):
        return solver.params()
    return dict(default or {})
