"""What every solver's result must satisfy, checked by the study runner.

:class:`Counted` wraps a problem and counts the rows it evaluates (the one source of truth
for ``nfev``); :class:`Recorded` also keeps the evaluation-exact best-so-far history of
what it evaluated (any solver or wrapped library can evaluate through it, and build its
result from it); :func:`check_result` refuses a result that misreports its evaluations or
its evaluation axis, and, given the problem, :func:`check_fun` one whose ``fun`` is not the
value of its ``x`` (one evaluation, not counted in ``nfev``) or lies below the problem's known
optimum, with one line naming the solver and the problem; :func:`recorded_history` gives a
result the recorder's history when it has none or one that disagrees with what the problem
saw. ``docs/security.md`` ("Results are checked") states the tolerance and why.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ._history import BestSoFar
from ._problem import name_of
from ._result import OptimizeResult
from .validation import InputError

__all__ = ["Counted", "Recorded", "check_result", "recorded_history", "solve_checked"]
__all__ += ["FUN_RTOL", "FinerPoints", "KnownOptimum", "check_fun", "fun_tolerance"]
__all__ += ["known_optimum"]

#: Relative tolerance of :func:`check_fun` on a reported ``fun`` (see :func:`fun_tolerance`).
FUN_RTOL = 1e-9


class Counted:
    """A problem that counts the rows it evaluates (``seen``); everything else is the
    wrapped problem's (``polish``, ``decode``, ``metrics``, ... are forwarded)."""

    def __init__(self, problem: Any) -> None:
        self._problem = problem
        self.seen = 0

    def evaluate(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        self.seen += X.shape[0] if X.ndim == 2 else 1
        return self._problem.evaluate(X)

    @property
    def problem(self) -> Any:
        """The wrapped problem."""
        return self._problem

    def __getattr__(self, name: str) -> Any:
        # Only called for names not found on the wrapper itself.
        return getattr(self._problem, name)


class Recorded(Counted):
    """A problem that counts what it evaluates and records the best so far exact to the
    evaluation (as ``ioh.logger.Analyzer`` would); everything else is the wrapped problem's.

    ``evaluate(X)`` takes ``(n, dim)`` rows (evaluated in order); calling the recorder with
    one point ``x (dim,)`` returns its value as a float (the shape scipy, nevergrad and
    pymoo's scalar objectives take). Non-finite values rank worst. One recorder records one
    run: a batch of runs (``solve_many``) keeps its histories itself.

    Attributes
    ----------
    seen : int
        Rows evaluated.
    best, x : float, ndarray
        The best value evaluated and its point (None before the first evaluation).
    last : float
        The value of the last evaluation.

    Examples
    --------
    >>> from scenarios import benchmark
    >>> rec = Recorded(benchmark("sphere", 2))
    >>> _ = rec.evaluate(np.array([[1.0, 1.0], [0.5, 0.0], [2.0, 2.0]]))
    >>> rec([0.0, 0.0]), rec.history()
    (0.0, (array([2.  , 0.25, 0.  ]), array([1, 2, 4])))
    >>> rec.result(solver="mine", message="done").nfev
    4
    """

    def __init__(self, problem: Any) -> None:
        super().__init__(problem)
        self._log = BestSoFar()
        self.x: np.ndarray | None = None
        self._t0 = time.perf_counter()

    def evaluate(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        rows = X if X.ndim == 2 else X.reshape(1, -1)
        f = np.asarray(super().evaluate(rows), dtype=float).reshape(-1)
        g = np.where(np.isfinite(f), f, np.inf)
        if g.size:
            i = int(np.argmin(g))
            if self.x is None or g[i] < self.best:
                self.x = rows[i].copy()
            self._log.add(g[None, :])
        return f

    def __call__(self, x: Any) -> float:
        return float(self.evaluate(np.asarray(x, dtype=float).reshape(1, -1))[0])

    @property
    def best(self) -> float:
        return float(self._log.best[0])

    @property
    def last(self) -> float:
        return float(self._log.last[0])

    def history(self) -> tuple[np.ndarray, np.ndarray]:
        """``(history, history_nfev)``: a point per improving evaluation and the last."""
        return self._log.points(0, self.seen)

    def result(
        self,
        *,
        solver: str,
        nit: int = 0,
        success: bool = False,
        message: str = "",
        seed: int | None = None,
        **more: Any,
    ) -> OptimizeResult:
        """An :class:`OptimizeResult` of what was evaluated: the best point and value, the
        evaluations, the history and the time since the recorder was made; ``more`` are
        other fields of the result (``extra``, ...)."""
        if self.x is None:
            raise InputError(f"{solver}: the run evaluated no point")
        return self._log.result(
            0,
            self.seen,
            x=self.x.copy(),
            fun=self.best,
            nit=int(nit),
            wall_time_s=time.perf_counter() - self._t0,
            solver=solver,
            problem=str(self._problem.name),
            success=bool(success),
            message=message,
            seed=seed,
            **more,
        )


def recorded_history(result: OptimizeResult, recorded: Recorded) -> OptimizeResult:
    """``result`` with the history of ``recorded`` (the problem it was solved on) when the
    result gives none or one that disagrees with it (a history after each batch, say).

    Only when every evaluation of the result went through the recorder
    (``result.nfev == recorded.seen``; a polish's own model evaluations do not): otherwise
    the result is returned as it is. ``last_fun`` is filled in when the result has none.
    """
    if not isinstance(result, OptimizeResult) or recorded.seen == 0:
        return result
    if result.nfev != recorded.seen:
        return result
    history, axis = recorded.history()
    last = recorded.last if result.last_fun is None else result.last_fun
    mine = result.history_nfev
    if mine is not None and _steps(result.history, mine) == _steps(history, axis):
        return result if result.last_fun is not None else dataclasses.replace(result, last_fun=last)
    return dataclasses.replace(result, history=history, history_nfev=axis, last_fun=last)


def _steps(history: np.ndarray, axis: np.ndarray) -> tuple[list[float], list[int]]:
    """A best-so-far step function as its first, improving and last points."""
    if history.size == 0:
        return [], []
    best = np.minimum.accumulate(np.where(np.isnan(history), np.inf, history))
    keep = np.ones(best.size, dtype=bool)
    keep[1:] = best[1:] < best[:-1]
    keep[-1] = True
    return best[keep].tolist(), np.asarray(axis)[keep].tolist()


def check_result(
    result: Any, seen: int | None = None, *, where: str = "", problem: Any = None
) -> OptimizeResult:
    """Check a solver's result; return it or raise :class:`InputError` (one line).

    Checks: it is an :class:`OptimizeResult`; ``nfev`` equals ``seen`` (the evaluations
    the problem saw) plus the polish's own ``polish_nfev`` (a field); ``history_nfev`` is
    given, non-decreasing and ends at ``nfev``; ``fun`` is a number, not NaN. Given the
    ``problem`` solved, also :func:`check_fun` (the result returned is then its: with
    ``extra["fun_check"]``).
    """
    who = where or "solver"
    if not isinstance(result, OptimizeResult):
        raise InputError(f"{who}: returned {type(result).__name__}, not an OptimizeResult")
    own = result.polish_nfev
    if (
        isinstance(own, bool)
        or not isinstance(own, int | np.integer)
        or not 0 <= own <= result.nfev
    ):
        raise InputError(f"{who}: polish_nfev must be an integer in [0, nfev], got {own!r}")
    _check_extra(result.extra, who)
    if seen is not None and result.nfev != seen + own:
        extra = f" + {own} of its polish" if own else ""
        raise InputError(
            f"{who}: reports nfev = {result.nfev} but the problem evaluated {seen} points{extra}"
        )
    axis = result.history_nfev
    if axis is None:
        raise InputError(
            f"{who}: the result has {result.history.size} history points but no history_nfev "
            "(the evaluations at each point)"
        )
    if axis.size and (np.any(np.diff(axis) < 0) or axis[-1] != result.nfev or axis[0] < 0):
        raise InputError(
            f"{who}: history_nfev must be non-decreasing and end at nfev = {result.nfev}, "
            f"got {axis[:3].tolist()}...{axis[-1:].tolist()}"
        )
    fun = _real(result.fun, who)
    if math.isnan(fun):  # inf is a value (nothing feasible found); NaN is none
        raise InputError(f"{who}: fun is NaN (the solver found no value)")
    return result if problem is None else check_fun(result, problem, where=who)


def _real(fun: Any, who: str) -> float:
    """``fun`` as a float: a real number (not a bool, not complex) that a float can hold."""
    if isinstance(fun, bool | complex | np.complexfloating) or not isinstance(
        fun, int | float | np.number
    ):
        raise InputError(f"{who}: fun must be a real number, got {type(fun).__name__}")
    try:
        return float(fun)
    except OverflowError:
        raise InputError(f"{who}: fun is a number too large for a float") from None


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"a {type(value).__name__}")


def _check_extra(extra: Any, who: str) -> None:
    """A result's ``extra`` must be JSON data (what a store and ``--json`` keep of it)."""
    try:
        json.dumps(extra, default=_plain)
    except (TypeError, ValueError, RecursionError, OverflowError) as exc:
        raise InputError(f"{who}: extra is not JSON data ({exc})") from None


@runtime_checkable
class FinerPoints(Protocol):
    """A problem whose results' points may belong to a finer problem of its own (a path
    polished on more splines, :class:`planners.Refinable`): ``problem_of(x)`` is the problem
    the point ``x`` belongs to (the problem itself when ``x`` has its ``dim``); it raises
    :class:`InputError` for an ``x`` that is a point of none."""

    def problem_of(self, x: np.ndarray) -> Any: ...


def fun_tolerance(value: float) -> float:
    """How far a reported ``fun`` may lie from ``value``: ``FUN_RTOL * max(1, |value|)``
    (relative, with an absolute floor of ``FUN_RTOL`` near 0); 0 for a non-finite value."""
    return FUN_RTOL * max(1.0, abs(value)) if math.isfinite(value) else 0.0


@runtime_checkable
class KnownOptimum(Protocol):
    """A problem that knows its optimal value (``f_opt``, optional in the Problem protocol:
    a benchmark function's; None: unknown)."""

    f_opt: float | None


def known_optimum(problem: Any) -> float | None:
    """The optimal value ``problem`` declares (:class:`KnownOptimum`), or None: the one place
    that reads this optional attribute of a user's problem."""
    f_opt = problem.f_opt if isinstance(problem, KnownOptimum) else None
    return None if f_opt is None else float(f_opt)


def check_fun(result: OptimizeResult, problem: Any, *, where: str = "") -> OptimizeResult:
    """Check that a result's ``fun`` is the value of its ``x``; return the result with
    ``extra["fun_check"]`` (that value) or raise :class:`InputError` (one line).

    ``x`` must be one point of finite numbers, of the problem's ``dim`` or of the finer
    problem :class:`FinerPoints` names, inside that problem's bounds; it is evaluated once
    through that problem (an evaluation of the check, not of the run: ``nfev`` is not
    changed). A non-finite value counts as ``inf``, as :class:`Recorded` ranks it. ``fun``
    must lie within :func:`fun_tolerance` of it, and not below the problem's known optimum
    ``f_opt`` (where the problem knows one) by more than the same tolerance.

    A result whose answer is another representation (``solution``: a sampling planner's
    polyline, which no accepted polish replaced) has for ``fun`` the value of that answer,
    not of ``x`` (a spline fitted to it): only the ``f_opt`` check applies, and
    ``extra["fun_check_skipped"]`` says why.
    """
    who = where or "solver"
    x = _point(result, who)  # a copy: what is checked is what is kept
    owner = _owner(problem, x, who)
    fun = _real(result.fun, who)
    if result.solution is None or result.extra.get("polish_accepted") is True:
        _inside(owner, x, who)
        value = _value(owner, x, who)
        if not (fun == value or abs(fun - value) <= fun_tolerance(value)):
            raise InputError(
                f"{who}: reports fun = {fun:.17g} but its x evaluates to {value:.17g} "
                f"(tolerance {fun_tolerance(value):.3g})"
            )
        note: dict[str, Any] = {"fun_check": value}
    else:
        skipped = "the answer is the result's solution, not x: fun is the solution's value"
        note = {"fun_check": None, "fun_check_skipped": skipped}
    f_opt = known_optimum(problem)
    if f_opt is not None:
        floor = float(f_opt) - fun_tolerance(float(f_opt))
        lowest = np.nanmin(result.history, initial=np.inf) if result.history.size else np.inf
        for what, v in (("fun", fun), ("its history's best", float(lowest))):
            if v < floor:
                raise InputError(
                    f"{who}: reports {what} = {v:.17g}, below the problem's known optimum "
                    f"f_opt = {float(f_opt):.17g}"
                )
    return dataclasses.replace(result, x=x, fun=fun, extra=result.extra | note)


def _value(problem: Any, x: np.ndarray, who: str) -> float:
    """The value of ``x`` on ``problem`` (one evaluation); a non-finite one counts as inf."""
    try:
        value = float(np.asarray(problem.evaluate(x[None, :]), dtype=float).reshape(-1)[0])
    except InputError as exc:
        raise InputError(f"{who}: evaluating its x: {exc}") from None
    except Exception as exc:  # a user's problem kind is code too; not KeyboardInterrupt
        raise InputError(f"{who}: evaluating its x failed: {type(exc).__name__}: {exc}") from None
    return value if math.isfinite(value) else math.inf


def _point(result: OptimizeResult, who: str) -> np.ndarray:
    """The result's ``x`` as one point of finite floats."""
    try:
        x = np.array(result.x, dtype=float)  # a copy, read once
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{who}: x is not an array of numbers") from None
    if x.ndim != 1 or x.size == 0:
        raise InputError(f"{who}: x must be one point (shape (dim,)), got shape {x.shape}")
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise InputError(f"{who}: x[{bad[0]}] = {x[bad[0]]} is not a finite number")
    return x


def _owner(problem: Any, x: np.ndarray, who: str) -> Any:
    """The problem ``x`` is a point of: ``problem``, or the finer one it names."""
    if x.shape == (int(problem.dim),):
        return problem
    if not isinstance(problem, FinerPoints):
        raise InputError(
            f"{who}: x has {x.size} numbers but the points of {problem.name!r} have {problem.dim}"
        )
    try:
        return problem.problem_of(x)
    except InputError as exc:
        raise InputError(f"{who}: {exc}") from None


def _inside(problem: Any, x: np.ndarray, who: str) -> None:
    """Refuse an ``x`` outside the box of the problem it is a point of."""
    lower, upper = np.asarray(problem.lower, dtype=float), np.asarray(problem.upper, dtype=float)
    out = np.flatnonzero((x < lower) | (x > upper))
    if out.size:
        i = int(out[0])
        raise InputError(
            f"{who}: x[{i}] = {x[i]:.17g} lies outside the bounds "
            f"[{lower[i]:.17g}, {upper[i]:.17g}] of {problem.name!r}"
        )


def solve_checked(solver: Any, problem: Any, *, rng: Any = None, where: str = "") -> OptimizeResult:
    """``solver.solve(problem, rng=rng)``, with any error inside the solver and any
    malformed result (see :func:`check_result`) turned into one :class:`InputError` line
    naming ``where`` (a user's solver is code the toolkit does not control). The problem
    is evaluated through a :class:`Recorded`, whose history the result gets when it has
    none or one that disagrees with it (:func:`recorded_history`); its ``fun`` is checked
    against its ``x`` (:func:`check_fun`)."""
    who = where or f"solver {name_of(solver)!r}"
    recorded = Recorded(problem)
    try:
        result = solver.solve(recorded, rng=rng)
    except InputError:
        raise
    except Exception as exc:  # not KeyboardInterrupt: Ctrl-C still stops the command
        raise InputError(f"{who} failed: {type(exc).__name__}: {exc}") from None
    result = recorded_history(result, recorded)
    return check_result(result, recorded.seen, where=who, problem=problem)
