"""The one run loop: a solver writes a :class:`Run` (``ask``, ``tell``), the driver does the rest.

:class:`Driven` steps a batch of ``R`` runs of one solver: it resolves the seeds
(:func:`~planners.resolve_rng` is called here only), counts the evaluations, keeps the
evaluation-exact history (:class:`~planners._history.BestSoFar`) and, unless the run keeps
its own, the best point so far (the first evaluation strictly better than every earlier
one), calls the callback, checks the :class:`~planners.Termination` after each step (in the
order of :mod:`planners._termination`), freezes a run where it stopped and builds its
:class:`OptimizeResult` with the one :func:`~planners._termination.verdict`. :func:`drive`
is that object with ``problem.evaluate`` between ``ask`` and ``tell``: ``solve`` and
``solve_many`` are it, so a run stepped by hand with the same values is bit-identical.
"""

from __future__ import annotations

import abc
import math
import time
from collections.abc import Callable, Sequence
from typing import Any, ClassVar

import numpy as np

from ._history import BestSoFar
from ._problem import Problem, check_problem, resolve_rng
from ._result import OptimizeResult
from ._stepping import Callback, IntermediateResult, wants_stop
from ._termination import (
    BY_CALLBACK,
    Criterion,
    MaxEvaluations,
    MaxIterations,
    Stop,
    Termination,
    Time,
    any_of,
    verdict,
)

__all__ = ["Driven", "Run", "drive"]

Seeds = Sequence[int | np.random.Generator | None]


class Run(abc.ABC):
    """What a solver writes: the state of ``R`` runs (one, unless the solver vectorises).

    ``ask()`` returns the next points ``(R, n, d)`` (or ``(L, n, d)``: the ``L`` runs still
    going, in order, once the driver has said some stopped); ``tell(X, f)`` takes their
    values ``(L, n)``, non-finite ones already mapped to +inf. ``nit`` counts iterations.
    A solver's run subclasses this class; the other members have defaults:
    ``keeps_best`` declares that ``best_x (R, d)`` and ``best_f (R,)`` are the run's own
    (else the driver keeps them); ``stopped(runs)`` hears which runs stopped; ``halted()``
    is the method's own stop (its convergence), checked after the stall rule; ``fields(r)``
    gives run ``r``'s extra result fields (``population``, ...) where it stops; ``close()``
    releases what the run holds when :func:`drive` ends it (by its end or an error).
    ``driver`` is the :class:`Driven` stepping it (set by the driver): a run that keeps no
    best of its own reads the best so far there (``driver.best_x``).
    """

    driver: Driven
    nit: int
    keeps_best: ClassVar[bool] = False
    #: True when the step just told lies inside one of the method's iterations (a run that
    #: evaluates a point at a time: Nelder-Mead, scipy's polish of DE): the driver then
    #: checks only the run's own stop and the budgets, not the target, callback or stall.
    between: bool = False
    best_x: np.ndarray
    best_f: np.ndarray

    @abc.abstractmethod
    def ask(self) -> np.ndarray:
        """The points to evaluate next, ``(L, n, d)``."""

    @abc.abstractmethod
    def tell(self, X: np.ndarray, f: np.ndarray) -> None:
        """The values ``f (L, n)`` of the points ``X`` asked for."""

    def stopped(self, runs: np.ndarray) -> None:
        """Runs ``runs`` (a mask ``(R,)``) have stopped; by default they are still asked."""
        return None

    def halted(self) -> Stop | None:
        """The method's own stop of every run still going (None: going on)."""
        return None

    def fields(self, r: int) -> dict[str, Any]:
        """Extra :class:`OptimizeResult` fields of run ``r`` as it is now."""
        return {}

    def close(self) -> None:
        """Release what the run holds (nothing by default)."""
        return None


class _Frozen:
    """A run's result record where it stopped."""

    __slots__ = ("x", "fun", "nit", "nfev", "last", "stop", "fields")

    def __init__(self, x, fun, nit, nfev, last, stop, fields) -> None:  # noqa: ANN001
        self.x, self.fun, self.nit, self.nfev = x, fun, nit, nfev
        self.last, self.stop, self.fields = last, stop, fields


class Driven:
    """A batch of runs of ``solver`` on ``problem`` stepped by ``ask``/``tell``.

    ``start(problem, gens)`` builds the solver's :class:`Run` from the bounds-checked problem
    and one Generator per seed. With ``single``, ``ask`` gives ``(n, d)`` and ``tell`` takes
    ``(n,)``. ``finished`` says every run stopped; ``result()`` (``results()``) may be
    called at any time (a run still going is reported as stopped by the caller).
    """

    def __init__(
        self,
        name: str,
        problem: Problem,
        start: Callable[[Problem, tuple[np.random.Generator, ...]], Run],
        seeds: Seeds,
        termination: Termination | Criterion,
        *,
        single: bool = False,
        callback: Callback | None = None,
    ) -> None:
        check_problem(problem)
        self._t0 = time.perf_counter()
        gens, self._seeds = zip(*(resolve_rng(s) for s in seeds), strict=True)
        self.name, self._problem_name, self._callback = name, str(problem.name), callback
        self.run = start(problem, gens)
        self.run.driver = self
        self._R = R = len(gens)
        termination = any_of(termination)
        self._targets, self._stalls, _ = termination.ordered()  # the budgets: below
        self._target = termination.target
        self._timed = termination.first(Time)
        # The iteration and evaluation caps as numbers (inf: none), checked inline.
        self._max_nit = min((c.n for c in termination.first(MaxIterations)), default=math.inf)
        cap = termination.max_evaluations
        self._max_nfev = math.inf if cap is None else cap
        self._cap_stop = MaxIterations(0).stop(), MaxEvaluations(1).stop()
        K = termination.longest_stall
        self._trail = np.full((K + 1, R), np.inf) if K else None  # inf: no best yet
        self.log, self.nfev, self.batch, self.t0 = BestSoFar(R), 0, 0, self._t0
        self.done, self._all_done = np.zeros(R, dtype=bool), False
        self._frozen: list[_Frozen | None] = [None] * R
        self._own = type(self.run).keeps_best
        self._halts = type(self.run).halted is not Run.halted  # the run has its own stop
        self._single, self._pending, self._rows = single, None, np.arange(R)
        self._raw: np.ndarray | None = None
        self._initial: np.ndarray | None = None
        if not self._own:
            self._best_f, self._best_x = np.full(R, np.inf), None
        # One run whose best the driver keeps, stopped by its iteration and evaluation caps
        # only (no target, stall, own stop, time or callback): drive() runs _run_lean.
        judged = self._targets or self._stalls or self._timed or self._halts
        self.lean = R == 1 and not self._own and not judged and callback is None

    # -- what the criteria read (planners._termination.Progress) ----------------------
    @property
    def nit(self) -> int:
        return self.run.nit

    @property
    def best(self) -> np.ndarray:
        return self.run.best_f if self._own else self._best_f

    @property
    def best_x(self) -> np.ndarray:
        """``(R, d)``: each run's best point so far (after the first step)."""
        return self.run.best_x if self._own else self._best_x

    def best_ago(self, k: int) -> np.ndarray:
        return self._trail[(self.run.nit - k) % self._trail.shape[0]]

    @property
    def finished(self) -> bool:
        return self._all_done

    # -- ask and tell ----------------------------------------------------------------
    def ask(self) -> np.ndarray:
        """The points to evaluate next: ``(n, d)`` for one run, ``(L, n, d)`` for a batch."""
        if self._pending is None:
            if self._all_done:
                raise RuntimeError(f"{self.name}: the run is over; call result()")
            self._raw = X = self.run.ask()
            self._pending = X[0] if self._single else X
        return self._pending

    def _run_lean(self, evaluate: Callable[[np.ndarray], Any]) -> None:
        """:func:`drive` of a ``lean`` run: the steps of :meth:`_told_one` and
        :meth:`_check` with the driver's state in locals (the per-step cost of a cheap
        problem is the driver's). Values of another shape go through :meth:`_told`."""
        run, log, isfinite = self.run, self.log, math.isfinite
        max_nit, max_nfev, nfev = self._max_nit, self._max_nfev, self.nfev
        first = self._initial is None
        best = math.inf if first else float(self._best_f[0])
        try:
            while not self._all_done:
                self._raw = X = run.ask()
                f = np.asarray(evaluate(X[0]), dtype=float)
                n = X.shape[1]
                if f.shape != (n,):
                    self.nfev = nfev
                    self._told(X, f)
                    first, nfev, best = False, self.nfev, float(self._best_f[0])
                    continue
                j = int(f.argmin())  # a NaN or -inf is the argmin if there is one
                v = f[j]
                if not isfinite(v):
                    f = np.where(np.isfinite(f), f, np.inf)
                    j = int(f.argmin())
                    v = f[j]
                run.tell(X, f[None])
                log.add_one(f)
                nfev += n
                if first:
                    self._initial = np.array(X, dtype=float)
                    self._best_x = np.empty((1, X.shape[-1]))
                if first or v < best:
                    best = self._best_f[0] = v
                    self._best_x[0] = X[0, j]
                    first = False
                if run.nit >= max_nit or nfev + n > max_nfev:
                    self.batch, self.nfev = n, nfev
                    self._stop(True, self._cap_stop[run.nit < max_nit])
        finally:  # what was spent, also when the problem raises
            self.nfev = nfev

    def _ask_rows(self) -> np.ndarray:
        """:meth:`ask` as rows ``(L * n, d)``, for :func:`drive` (which tells ``_raw``)."""
        self._raw = X = self.run.ask()
        return X[0] if X.shape[0] == 1 else X.reshape(-1, X.shape[-1])

    def tell(self, X: np.ndarray, f: np.ndarray) -> None:
        """The values ``f`` (``(n,)``, or ``(L, n)`` for a batch) of the points ``X``
        returned by :meth:`ask` (``X`` may be that array or a copy of it)."""
        asked = self._pending
        if asked is None:
            raise RuntimeError(f"{self.name}: tell() without ask()")
        if X is asked:
            X = self._raw  # the run's own array: it need not copy it back
        else:
            X = np.asarray(X, dtype=float)
            if X.shape != asked.shape:
                raise ValueError(f"tell: X has shape {X.shape}, asked for {asked.shape}")
            X = X.reshape(self._raw.shape)
        self._told(X, f)

    def _told(self, X: np.ndarray, f: np.ndarray) -> None:
        """:meth:`tell` of the run's own array ``X`` (what :func:`drive` calls)."""
        L, n = X.shape[:2]
        f = np.asarray(f, dtype=float)
        if L == 1 and not self._own and f.shape == (n,):
            self._told_one(X, f)
            return
        if f.shape != (L, n):
            if f.shape != (L * n,):
                raise ValueError(
                    f"problem {self._problem_name!r}: values of shape {f.shape}, "
                    f"expected {(L * n,)}"
                )
            f = f.reshape(L, n)
        if L == 1 and not self._own:
            self._told_one(X, f[0])
            return
        i = fi = None
        if not self._own:  # each run's argmin: a NaN or -inf is there if anywhere
            k = self._rows if L == self._R else np.arange(L)
            i = np.argmin(f, axis=1)
            fi = f[k, i]
            if not math.isfinite(fi.sum()):
                f = np.where(np.isfinite(f), f, np.inf)
                i = np.argmin(f, axis=1)
                fi = f[k, i]
        # One cheap reduction detects NaN/inf (a finite overflow only takes the slow path).
        elif not math.isfinite(f.sum()):
            f = np.where(np.isfinite(f), f, np.inf)
        self._pending = None
        rows = None if L == self._R else np.flatnonzero(~self.done)
        self.run.tell(X, f)
        self._count(X, f, rows, i, fi)
        self._check()

    def _told_one(self, X: np.ndarray, f: np.ndarray) -> None:
        """The values ``f (n,)`` of one live run whose best the driver keeps: the same
        bookkeeping as a batch's, in scalars (the fewest numpy calls a step can make)."""
        j = int(f.argmin())  # a NaN or -inf is the argmin if there is one
        v = f[j]
        if not math.isfinite(v):
            f = np.where(np.isfinite(f), f, np.inf)
            j = int(f.argmin())
            v = f[j]
        f = f.reshape(1, -1)
        self._pending = None
        rows = None if self._R == 1 else np.flatnonzero(~self.done)
        self.run.tell(X, f)
        self.log.add(f, rows)
        self.batch = n = f.shape[1]
        self.nfev += n
        r = 0 if rows is None else int(rows[0])
        if self._initial is None:
            self._initial = np.array(X, dtype=float)
            self._best_x = np.empty((self._R, X.shape[-1]))
            self._best_f[r], self._best_x[r] = v, X[0, j]
        elif v < self._best_f[r]:
            self._best_f[r], self._best_x[r] = v, X[0, j]
        self._check()

    def _count(self, X: np.ndarray, f: np.ndarray, rows: Any, i: Any, fi: Any) -> None:
        """Evaluations, history, the first batch and the driver's best so far of a batch
        (``i``: each run's argmin, ``fi`` its value; None when the run keeps its best)."""
        self.log.add(f, rows)
        self.batch = f.shape[1]
        self.nfev += f.shape[1]
        first = self._initial is None
        if first:
            self._initial = np.array(X, dtype=float)
            if not self._own:
                self._best_x = np.empty((self._R, X.shape[-1]))
        if self._own:
            return
        live = self._rows if rows is None else rows
        if first:
            self._best_f[live], self._best_x[live] = fi, X[np.arange(fi.size), i]
            return
        better = fi < self._best_f[live]
        if better.any():
            (k,) = np.nonzero(better)
            self._best_f[live[k]] = fi[k]
            self._best_x[live[k]] = X[k, i[k]]

    def _check(self) -> None:
        """The stopping rules after a step, in their order (see planners._termination):
        the budgets last, the iterations and evaluations as numbers (whole batches: every
        live run has spent the same)."""
        nit = self.run.nit
        if self._targets or self._stalls or self._halts or self._callback is not None:
            self._check_runs(nit)
        for c in self._timed:
            self._stop(c.met(self), c)
        if nit >= self._max_nit:
            self._stop(True, self._cap_stop[0])
        elif self.nfev + self.batch > self._max_nfev:
            self._stop(True, self._cap_stop[1])

    def _check_runs(self, nit: int) -> None:
        """The rules that judge each run: its target, the callback, its stall, its method."""
        if self._trail is not None:
            self._trail[nit % self._trail.shape[0]] = self.best
        # The callback also sees a run that reaches its target at this step.
        live = ~self.done if self._callback is not None and nit >= 1 else None
        if not self.run.between:
            for c in self._targets:
                self._stop(c.met(self), c)
            if live is not None:
                self._call_back(live)
            for c in self._stalls:
                self._stop(c.met(self), c)
        if self._halts and not self._all_done:
            own = self.run.halted()
            if own is not None:
                self._stop(True, own)

    def _call_back(self, live: np.ndarray) -> None:
        """The callback for each run that was going; stop those it asks to."""
        nit, nfev, best = self.run.nit, self.nfev, self.best
        x = self.run.best_x if self._own else self._best_x
        stop = np.zeros(self._R, dtype=bool)
        for r in np.flatnonzero(live):
            res = IntermediateResult(x[r].copy(), float(best[r]), nit, nfev, run=int(r))
            stop[r] = wants_stop(self._callback, res)
        self._stop(stop, BY_CALLBACK)

    def _stop(self, met: np.ndarray | bool, why: Stop | Criterion) -> None:
        """Freeze the runs not yet done where ``met`` (a mask ``(R,)`` or a bool), for the
        reason ``why`` (a criterion's ``stop()``)."""
        if met is False or self._all_done:
            return
        runs = ~self.done & met
        if not runs.any():
            return
        if not isinstance(why, Stop):
            why = why.stop()
        for r in np.flatnonzero(runs):
            self._frozen[r] = self._record(int(r), why)
        self.done |= runs
        self._all_done = bool(self.done.all())
        self.run.stopped(runs)

    def _record(self, r: int, why: Stop) -> _Frozen:
        """Run ``r``'s result record as it is now."""
        x = self.run.best_x if self._own else self._best_x
        f = self.best
        last = float(self.log.last[r])
        fields = self.run.fields(r)
        return _Frozen(x[r].copy(), float(f[r]), self.run.nit, self.nfev, last, why, fields)

    # -- results ---------------------------------------------------------------------
    def result(self) -> OptimizeResult:
        """The :class:`OptimizeResult` of a single run (see :meth:`results`)."""
        if self._R != 1:
            raise RuntimeError(f"{self.name}: a batch of runs; call results()")
        return self.results()[0]

    def results(self) -> list[OptimizeResult]:
        """One :class:`OptimizeResult` per run; ``wall_time_s`` is the time since the start
        divided by the runs (for a run stepped by hand, the caller's evaluations included)."""
        if self._initial is None:
            raise RuntimeError(f"{self.name}: no values told yet")
        wall = (time.perf_counter() - self._t0) / self._R
        return [self._result(r, wall) for r in range(self._R)]

    def _result(self, r: int, wall: float) -> OptimizeResult:
        """Run ``r``'s :class:`OptimizeResult` (built by the log, ``BestSoFar.result``)."""
        rec = self._frozen[r]
        if rec is None:
            why = Stop("caller", f"stopped by the caller after {self.run.nit} iterations")
            rec = self._record(r, why)
        success, message = verdict(rec.fun, self._target, rec.stop)
        return self.log.result(
            r,
            rec.nfev,
            last=rec.last,
            x=rec.x,
            fun=rec.fun,
            nit=rec.nit,
            wall_time_s=wall,
            solver=self.name,
            problem=self._problem_name,
            success=success,
            message=message,
            seed=self._seeds[r],
            initial_swarm=self._initial[r].copy(),
            **rec.fields,
        )


def drive(driven: Driven, problem: Problem) -> list[OptimizeResult]:
    """Run ``driven`` to its end with ``problem.evaluate`` between ask and tell."""
    evaluate, ask, told = problem.evaluate, driven._ask_rows, driven._told
    try:
        if driven.lean:
            driven._run_lean(evaluate)
        while not driven._all_done:
            X = ask()
            told(driven._raw, evaluate(X))
    finally:
        driven.run.close()
    return driven.results()
