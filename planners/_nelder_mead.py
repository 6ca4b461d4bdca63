"""Nelder-Mead: scipy's bounded simplex search, step for step, a run of the one driver.

How it steps. scipy's ``minimize(method="Nelder-Mead")`` owns its loop and calls the
objective one point at a time; handing each point over from a helper thread would cost a
thread round trip (~20 us of CPU) per evaluation, more than the evaluation of a cheap
problem. So :func:`nelder_mead` is scipy's algorithm (``_minimize_neldermead`` of
``scipy.optimize._optimize`` as of scipy 1.13: the initial simplex and its reflection into
the box, the clipping of every point, the adaptive coefficients, the order of the
operations, the two sorts, the ``iterations`` count, the convergence test, the stop at
``maxfev`` inside an iteration) as a generator, ``f = yield x``; a test compares it with
scipy bit for bit on hundreds of random problems and starts. scipy 1.11 and 1.12 only
clipped an initial simplex that crosses the upper bound (1.13 reflects it inside): for
such a start the run here is scipy 1.13's, whichever scipy is installed.

The driver owns the rng (the random start), the counts, the history, the callback and
``MaxIterations``/``MaxEvaluations``/``Target``; a step is one evaluation, and the steps
inside an iteration are ``between`` iterations, so the target and the callback are
checked after each iteration, as scipy calls its callback. The run's :meth:`~_Simplex.halted`
is scipy's own end: its convergence test (``xatol``, ``fatol``), which scipy runs only while
the budgets allow, and its budget stops in scipy's order (evaluations first).
"""

from __future__ import annotations

from collections.abc import Generator, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ._baselines import _MAX_NFEV, START_MODES, _check_target, _optional, _start
from ._driver import Run
from ._problem import Problem, check_problem
from ._pso import MAX_ITERATIONS
from ._solver import DrivenSolver
from ._termination import MaxEvaluations, MaxIterations, Stop, Target, Termination, any_of
from .validation import boolean, choice, real

__all__ = ["NelderMead", "nelder_mead"]

Seeds = Sequence[int | np.random.Generator | None]

# Why scipy's loop ended, by its status.
_ENDS = {
    0: Stop("converged", "Optimization terminated successfully.", True),
    1: Stop("evaluations", "maximum number of evaluations reached"),
    2: Stop("iterations", "maximum number of iterations reached"),
}


@dataclass(frozen=True)
class NelderMead(DrivenSolver):
    """Nelder-Mead simplex search: scipy's ``minimize(method="Nelder-Mead")`` with bounds.

    Parameters
    ----------
    start : {"center", "random"}, default "center"
        The initial point: the box centre, or a uniform point of the box drawn from the
        run's generator.
    maxiter, max_nfev : int, optional
        Iteration and evaluation budgets (scipy's ``maxiter`` and ``maxfev``; with neither
        set, both are ``200 * dim``). scipy never evaluates beyond ``maxfev``.
    xatol, fatol : float, default 1e-4
        scipy's convergence test (simplex size and value spread).
    adaptive : bool, default False
        Dimension-dependent coefficients (Gao and Han), better in high dimension.
    initial_step : float, optional
        Edge of the initial simplex as a fraction of each range (a step along each axis,
        towards the side with more room). Default scipy's: 5% of each non-zero coordinate
        of the start, 0.00025 for a zero one.
    target : float, optional
        Stop after the iteration that reaches a value ``<= target``.

    Notes
    -----
    Nelder-Mead evaluates one point at a time (a step of the driver; how it steps:
    :mod:`planners._nelder_mead`). ``success``: scipy's convergence test, or the target.
    scipy keeps the simplex in the box by clipping, so a simplex pushed onto a bound can
    collapse there (bounded Nelder-Mead's known weakness; more likely from a random start
    near a face).
    """

    start: str = "center"
    maxiter: int | None = None
    max_nfev: int | None = None
    xatol: float = 1e-4
    fatol: float = 1e-4
    adaptive: bool = False
    initial_step: float | None = None
    target: float | None = None

    # ``start`` is a field (the initial point), as for CMA-ES: a run stepped by hand is
    # ``ask_tell(problem, rng=...)``.
    name: ClassVar[str] = "nelder-mead"

    def __post_init__(self) -> None:
        n = self.name
        choice(self.start, START_MODES, n, "start")
        _optional(self.maxiter, n, "maxiter", minimum=1, maximum=MAX_ITERATIONS)
        _optional(self.max_nfev, n, "max_nfev", minimum=1, maximum=_MAX_NFEV)
        real(self.xatol, n, "xatol", minimum=0.0)
        real(self.fatol, n, "fatol", minimum=0.0)
        boolean(self.adaptive, n, "adaptive")
        if self.initial_step is not None:
            real(self.initial_step, n, "initial_step", minimum=0.0, strict=True, maximum=1.0)
        _check_target(self)

    def budgets(self, dim: int) -> tuple[float, float]:
        """scipy's ``(maxiter, maxfev)`` in ``dim`` dimensions (``inf``: unbounded)."""
        maxiter, maxfev = self.maxiter, self.max_nfev
        if maxiter is None and maxfev is None:
            return 200 * dim, 200 * dim
        return (np.inf if maxiter is None else maxiter), (np.inf if maxfev is None else maxfev)

    def termination(self, dim: int | None = None) -> Termination:
        """The stopping rules: ``target``, ``maxiter``, ``max_nfev`` (with ``dim``, scipy's
        defaults for the ones unset); scipy's convergence test is the run's own."""
        maxiter, maxfev = (self.maxiter, self.max_nfev) if dim is None else self.budgets(dim)
        return any_of(
            None if self.target is None else Target(self.target),
            None if maxiter in (None, np.inf) else MaxIterations(int(maxiter)),
            None if maxfev in (None, np.inf) else MaxEvaluations(int(maxfev)),
        )

    def rules_for(self, problem: Problem) -> Termination:
        """:meth:`termination` with scipy's defaults in the problem's dimension."""
        return self.termination(check_problem(problem)[0].size)

    def begin(self, problem: Problem, gens: tuple[np.random.Generator, ...]) -> _Simplex:
        lower, upper = check_problem(problem)
        x0 = _start(self.start, lower, upper, gens[0])
        simplex = None if self.initial_step is None else self._simplex(x0, lower, upper)
        return _Simplex(self, x0, lower, upper, simplex)

    def _simplex(self, x0: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        step = self.initial_step * (upper - lower)
        step = np.where(upper - x0 >= x0 - lower, step, -step)
        sim = np.tile(x0, (x0.size + 1, 1))
        sim[1:] += np.diag(step)
        return np.clip(sim, lower, upper)


class _Simplex(Run):
    """One Nelder-Mead run: :func:`nelder_mead` stepped one evaluation at a time. ``tell``
    runs the generator on to its next point, so an iteration's end (``between`` False)
    and scipy's own end (:meth:`halted`) are known when the driver checks the step."""

    def __init__(
        self,
        solver: NelderMead,
        x0: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        simplex: np.ndarray | None,
    ) -> None:
        maxiter, maxfev = solver.budgets(x0.size)
        self.nit, self.between, self._status = 0, True, None
        self._steps = nelder_mead(
            self,
            x0,
            lower,
            upper,
            simplex=simplex,
            adaptive=solver.adaptive,
            xatol=solver.xatol,
            fatol=solver.fatol,
            maxiter=maxiter,
            maxfev=maxfev,
        )
        self._go(None)

    def _go(self, f: Any) -> None:
        """Send ``f`` to the generator; keep its next point, note iteration ends and its end."""
        self.between = True
        try:
            x = self._steps.send(f)
            while x is None:  # an iteration's end (where scipy calls its callback)
                self.between = False
                x = next(self._steps)
        except StopIteration as end:
            # No iteration's end on the way (the initial simplex only): still between.
            self._status, self._X = end.value, None
            return
        self._X = x[None, None]

    def ask(self) -> np.ndarray:
        if self._X is None:
            raise RuntimeError("nelder-mead: the simplex search has ended")
        return self._X

    def tell(self, X: np.ndarray, f: np.ndarray) -> None:
        self._go(f[0, 0])

    def halted(self) -> Stop | None:
        return None if self._status is None else _ENDS[self._status]


# ----------------------------------------------------------------------------- the algorithm
class _MaxFev(Exception):
    """scipy's ``_MaxFuncCallError``: the next evaluation would exceed ``maxfev``."""


Steps = Generator[np.ndarray | None, Any, int]


def nelder_mead(
    progress: Any,
    x0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    simplex: np.ndarray | None = None,
    adaptive: bool = False,
    xatol: float = 1e-4,
    fatol: float = 1e-4,
    maxiter: float,
    maxfev: float,
) -> Steps:
    """scipy's bounded Nelder-Mead as a generator, operation for operation.

    ``f = yield x`` for each point to evaluate (a copy, clipped to the box); ``yield None``
    at the end of each iteration (where scipy calls its callback); ``progress.nit`` is
    scipy's ``iterations`` (1 once the initial simplex is evaluated). Returns scipy's
    status: 0 converged, 1 ``maxfev`` reached, 2 ``maxiter`` reached. ``simplex`` is an
    initial simplex ``(N + 1, N)``, else scipy's own around ``x0``.
    """
    N = x0.size
    if adaptive:
        dim = float(N)
        coefficients = (1, 1 + 2 / dim, 0.75 - 1 / (2 * dim), 1 - 1 / dim)
    else:
        coefficients = (1, 2, 0.5, 0.5)
    sim = _initial_simplex(np.clip(x0, lower, upper), lower, upper, simplex)
    fsim = np.full((N + 1,), np.inf, dtype=float)
    calls = [0]
    try:
        for k in range(N + 1):
            _spend(calls, maxfev)
            fsim[k] = yield sim[k].copy()
    except _MaxFev:
        pass
    # (numpy's functions called as methods: the same code, without their wrappers)
    ind = fsim.argsort()
    sim, fsim = sim.take(ind, 0), fsim.take(ind, 0)
    ind = fsim.argsort()
    fsim, sim = fsim.take(ind, 0), sim.take(ind, 0)
    iterations = progress.nit = 1
    while calls[0] < maxfev and iterations < maxiter:
        # (scipy's test; with fsim[0] = +inf, and so every value +inf, scipy's inf - inf
        # is NaN, never <= fatol: no convergence, without the RuntimeWarning)
        if (
            np.abs(sim[1:] - sim[0]).max() <= xatol
            and fsim[0] < np.inf
            and np.abs(fsim[0] - fsim[1:]).max() <= fatol
        ):
            break
        try:
            yield from _iteration(sim, fsim, lower, upper, coefficients, calls, maxfev)
            iterations += 1
            progress.nit = iterations
        except _MaxFev:
            pass
        ind = fsim.argsort()
        sim, fsim = sim.take(ind, 0), fsim.take(ind, 0)
        yield None
    if calls[0] >= maxfev:
        return 1
    return 2 if iterations >= maxiter else 0


def _initial_simplex(
    x0: np.ndarray, lower: np.ndarray, upper: np.ndarray, simplex: np.ndarray | None
) -> np.ndarray:
    """scipy's initial simplex (5% along each non-zero coordinate, 0.00025 for a zero one)
    or ``simplex``, reflected into the box where above it, then clipped."""
    if simplex is None:
        N = len(x0)
        sim = np.empty((N + 1, N), dtype=x0.dtype)
        sim[0] = x0
        for k in range(N):
            y = np.array(x0, copy=True)
            if y[k] != 0:
                y[k] = (1 + 0.05) * y[k]
            else:
                y[k] = 0.00025
            sim[k + 1] = y
    else:
        sim = np.asarray(np.atleast_2d(simplex).copy(), dtype=np.float64)
    sim = np.where(sim > upper, 2 * upper - sim, sim)
    return np.clip(sim, lower, upper)


def _spend(calls: list[int], maxfev: float) -> None:
    """Count the next evaluation, unless it would exceed ``maxfev`` (scipy's wrapper)."""
    if calls[0] >= maxfev:
        raise _MaxFev
    calls[0] += 1


def _iteration(
    sim: np.ndarray,
    fsim: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    coefficients: tuple[float, float, float, float],
    calls: list[int],
    maxfev: float,
) -> Steps:
    """One iteration of scipy's loop on the sorted simplex ``sim``, values ``fsim`` (in place)."""
    rho, chi, psi, sigma = coefficients
    N = sim.shape[1]
    xbar = np.add.reduce(sim[:-1], 0) / N
    xr = ((1 + rho) * xbar - rho * sim[-1]).clip(lower, upper)
    _spend(calls, maxfev)
    fxr = yield xr  # (a new array: the points yielded are never changed after)
    if fxr < fsim[0]:
        xe = ((1 + rho * chi) * xbar - rho * chi * sim[-1]).clip(lower, upper)
        _spend(calls, maxfev)
        fxe = yield xe
        if fxe < fxr:
            sim[-1], fsim[-1] = xe, fxe
        else:
            sim[-1], fsim[-1] = xr, fxr
        return
    if fxr < fsim[-2]:
        sim[-1], fsim[-1] = xr, fxr
        return
    if fxr < fsim[-1]:  # contraction
        xc = ((1 + psi * rho) * xbar - psi * rho * sim[-1]).clip(lower, upper)
        _spend(calls, maxfev)
        fxc = yield xc
        if fxc <= fxr:
            sim[-1], fsim[-1] = xc, fxc
            return
    else:  # inside contraction
        xcc = ((1 - psi) * xbar + psi * sim[-1]).clip(lower, upper)
        _spend(calls, maxfev)
        fxcc = yield xcc
        if fxcc < fsim[-1]:
            sim[-1], fsim[-1] = xcc, fxcc
            return
    for j in range(1, N + 1):  # shrink towards the best vertex
        sim[j] = (sim[0] + sigma * (sim[j] - sim[0])).clip(lower, upper)
        _spend(calls, maxfev)
        fsim[j] = yield sim[j].copy()
