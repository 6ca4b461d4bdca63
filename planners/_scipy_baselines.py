"""The scipy baselines: differential evolution and Nelder-Mead (the conventions they share
with the other baselines are in :mod:`planners._baselines`)."""

from __future__ import annotations

import functools
import inspect
import math
import time
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from ._baselines import (
    _MAX_NFEV,
    START_MODES,
    _BudgetExhausted,
    _check_target,
    _optional,
    _quiet,
    _result,
    _start,
    _Tracker,
    _verdict,
)
from ._problem import Problem, check_problem, resolve_rng
from ._pso import MAX_ITERATIONS, MAX_PARTICLES
from ._result import OptimizeResult
from ._stepping import STOPPED_BY_CALLBACK, Callback, IntermediateResult, wants_stop
from ._termination import Termination, rules
from .validation import boolean, choice, fail, integer, real, real_pair

__all__ = ["DifferentialEvolution", "NelderMead", "DE_STRATEGIES", "DE_INITS"]

#: scipy's differential evolution strategies (the built-in ones, by name).
DE_STRATEGIES = (
    "best1bin",
    "best1exp",
    "rand1bin",
    "rand1exp",
    "rand2bin",
    "rand2exp",
    "randtobest1bin",
    "randtobest1exp",
    "currenttobest1bin",
    "currenttobest1exp",
    "best2exp",
    "best2bin",
)
DE_INITS = ("latinhypercube", "sobol", "halton", "random")


# ----------------------------------------------------------------------------- DE
@functools.cache
def _de_rng_keyword() -> str:
    """``rng`` for scipy >= 1.15, else ``seed`` (which takes a Generator too)."""
    from scipy.optimize import differential_evolution

    return "rng" if "rng" in inspect.signature(differential_evolution).parameters else "seed"


@dataclass(frozen=True)
class DifferentialEvolution:
    """Differential evolution: scipy's ``differential_evolution``, vectorised.

    Parameters
    ----------
    popsize : int, default 15
        Population size as a multiple of the dimension (scipy's meaning: the population
        has ``max(5, popsize * dim)`` members, rounded up to a power of 2 for
        ``init="sobol"``).
    maxiter : int, default 1000
        Maximum number of generations.
    max_nfev : int, optional
        Evaluation budget, at least one population. The generations are cut to
        ``max_nfev // population - 1`` (the initial population counts), so that
        ``population * (generations + 1) <= max_nfev``; the polish gets what is left
        (it is stopped, keeping its best point, when the budget runs out).
    strategy : str, default "best1bin"
        One of scipy's strategies (:data:`DE_STRATEGIES`).
    mutation : float or (float, float), default (0.5, 1.0)
        Differential weight in [0, 2); a pair dithers it per generation.
    recombination : float, default 0.7
        Crossover probability in [0, 1].
    tol, atol : float, default 0.01 and 0.0
        scipy's convergence test ``std(energies) <= atol + tol * |mean(energies)|``.
    init : {"latinhypercube", "sobol", "halton", "random"}, default "latinhypercube"
        The initial population.
    polish : bool, default False
        Polish the best member with L-BFGS-B (scipy's own polish; its evaluations count).
    target : float, optional
        Stop after the generation that reaches a value ``<= target``.

    Notes
    -----
    The objective is called once per generation with the whole population
    (``vectorized=True``, so ``updating="deferred"``). The run's generator is scipy's
    ``rng``. ``success``: scipy's convergence test, or the target.
    """

    popsize: int = 15
    maxiter: int = 1000
    max_nfev: int | None = None
    strategy: str = "best1bin"
    mutation: float | tuple[float, float] = (0.5, 1.0)
    recombination: float = 0.7
    tol: float = 0.01
    atol: float = 0.0
    init: str = "latinhypercube"
    polish: bool = False
    target: float | None = None

    name: ClassVar[str] = "de"
    supports_callback: ClassVar[bool] = True
    supports_ask_tell: ClassVar[bool] = False
    stopping_rules: ClassVar[tuple[str, ...]] = ("maxiter", "max_nfev", "target", "tol", "atol")

    def __post_init__(self) -> None:
        n = self.name
        integer(self.popsize, n, "popsize", minimum=1, maximum=MAX_PARTICLES)
        integer(self.maxiter, n, "maxiter", minimum=1, maximum=MAX_ITERATIONS)
        _optional(self.max_nfev, n, "max_nfev", minimum=1, maximum=_MAX_NFEV)
        choice(self.strategy, DE_STRATEGIES, n, "strategy")
        if isinstance(self.mutation, tuple | list | np.ndarray):
            pair = real_pair(self.mutation, n, "mutation", minimum=0.0)
            if max(pair) >= 2.0:
                fail(n, "mutation", "must lie in [0, 2)", self.mutation)
            if pair[0] > pair[1]:
                fail(n, "mutation", "must be a pair (low, high) with low <= high", self.mutation)
            object.__setattr__(self, "mutation", pair)
        elif real(self.mutation, n, "mutation", minimum=0.0) >= 2.0:
            fail(n, "mutation", "must lie in [0, 2)", self.mutation)
        real(self.recombination, n, "recombination", minimum=0.0, maximum=1.0)
        real(self.tol, n, "tol", minimum=0.0)
        real(self.atol, n, "atol", minimum=0.0)
        choice(self.init, DE_INITS, n, "init")
        boolean(self.polish, n, "polish")
        _check_target(self)

    def params(self) -> dict[str, Any]:
        """The configuration as a plain dict (for stores and reports)."""
        return asdict(self)

    def termination(self) -> Termination:
        """The declared stopping rules (what a polish after the run may spend reads them)."""
        return rules(target=self.target, iterations=self.maxiter, max_nfev=self.max_nfev)

    def population(self, dim: int) -> int:
        """Members of scipy's population in ``dim`` dimensions (evaluations per generation)."""
        size = max(5, self.popsize * dim)
        return 1 << (size - 1).bit_length() if self.init == "sobol" else size

    def solve(
        self,
        problem: Problem,
        *,
        rng: int | np.random.Generator | None = None,
        callback: Callback | None = None,
    ) -> OptimizeResult:
        """Minimise ``problem`` with scipy's differential evolution (same seed, same result).

        ``callback(intermediate_result)`` is passed to scipy's own callback, called after
        each generation; returning True stops the run (scipy's own ``polish``, when set,
        still runs, as in scipy).
        """
        from scipy.optimize import differential_evolution

        lower, upper = check_problem(problem)
        gen, seed = resolve_rng(rng)
        t0 = time.perf_counter()
        members = self.population(lower.size)
        maxiter = self._maxiter(problem, members)
        track = _Tracker(problem, cap=self.max_nfev)
        target = self.target

        def objective(x: np.ndarray) -> np.ndarray:  # scipy's layout: (dim, S)
            return track(x.T)

        stops = _Stops(track, target, callback)
        kwargs: dict[str, Any] = {_de_rng_keyword(): gen}
        if target is not None or callback is not None:
            kwargs["callback"] = stops.generation
        try:
            res = differential_evolution(
                objective,
                list(zip(lower, upper, strict=True)),
                strategy=self.strategy,
                maxiter=maxiter,
                popsize=self.popsize,
                tol=self.tol,
                atol=self.atol,
                mutation=self.mutation,
                recombination=self.recombination,
                polish=self.polish,
                init=self.init,
                updating="deferred",
                vectorized=True,
                **kwargs,
            )
        except _BudgetExhausted:  # only in the polish: the generations fit by construction
            res = None
        # Generations: the calls that evaluated a whole population, less the initial one.
        sizes = np.asarray(track.sizes)
        nit = max(int(np.count_nonzero(sizes == members)) - 1, 0)
        verdict = _verdict(track.best, target, *self._why(res, stops, nit, maxiter))
        return _result(
            self, problem, track, nit=nit, t0=t0, verdict=verdict, seed=seed, initial=track.first
        )

    def _maxiter(self, problem: Problem, members: int) -> int:
        """The generations allowed by ``maxiter`` and the evaluation budget."""
        if self.max_nfev is None:
            return self.maxiter
        if self.max_nfev < members:
            fail(
                self.name,
                "max_nfev",
                f"must be >= the population of {members} on {problem.name}",
                self.max_nfev,
            )
        return min(self.maxiter, self.max_nfev // members - 1)

    def _why(self, res: Any, stops: _Stops, nit: int, maxiter: int) -> tuple[bool, str]:
        """``(converged, reason)`` of a run that ended with scipy's result ``res`` (None: the
        budget ran out in scipy's polish)."""
        if res is None:
            return False, "maximum number of evaluations reached in the polish"
        if stops.stopped:
            return False, STOPPED_BY_CALLBACK
        if res.success:
            return True, str(res.message)
        if nit >= maxiter:
            if maxiter < self.maxiter:
                return False, "maximum number of evaluations reached"
            return False, "maximum number of iterations reached"
        return False, str(res.message)


# ----------------------------------------------------------------------------- Nelder-Mead
@dataclass(frozen=True)
class NelderMead:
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
    Nelder-Mead evaluates one point at a time: the history holds the best value after
    every evaluation (``history_nfev = 1, 2, ..., nfev``). ``success``: scipy's
    convergence test, or the target. scipy keeps the simplex in the box by clipping, so a
    simplex pushed onto a bound can collapse there (bounded Nelder-Mead's known weakness;
    more likely from a random start near a face).
    """

    start: str = "center"
    maxiter: int | None = None
    max_nfev: int | None = None
    xatol: float = 1e-4
    fatol: float = 1e-4
    adaptive: bool = False
    initial_step: float | None = None
    target: float | None = None

    name: ClassVar[str] = "nelder-mead"
    supports_callback: ClassVar[bool] = True
    supports_ask_tell: ClassVar[bool] = False
    stopping_rules: ClassVar[tuple[str, ...]] = ("maxiter", "max_nfev", "target", "xatol", "fatol")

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

    def params(self) -> dict[str, Any]:
        """The configuration as a plain dict (for stores and reports)."""
        return asdict(self)

    def termination(self) -> Termination:
        """The declared stopping rules (what a polish after the run may spend reads them)."""
        return rules(target=self.target, iterations=self.maxiter, max_nfev=self.max_nfev)

    def _simplex(self, x0: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        step = self.initial_step * (upper - lower)
        step = np.where(upper - x0 >= x0 - lower, step, -step)
        sim = np.tile(x0, (x0.size + 1, 1))
        sim[1:] += np.diag(step)
        return np.clip(sim, lower, upper)

    def solve(
        self,
        problem: Problem,
        *,
        rng: int | np.random.Generator | None = None,
        callback: Callback | None = None,
    ) -> OptimizeResult:
        """Minimise ``problem`` from the start point (same seed, same result).

        ``callback(intermediate_result)`` is passed to scipy's own callback, called after
        each simplex iteration; returning True stops the run.
        """
        from scipy.optimize import Bounds, minimize

        lower, upper = check_problem(problem)
        gen, seed = resolve_rng(rng)
        t0 = time.perf_counter()
        x0 = _start(self.start, lower, upper, gen)
        track, target = _OnePoint(problem, x0), self.target
        stops = _Stops(track, target, callback, first_nit=2)
        with _quiet(r"scipy\.optimize"):  # inf - inf in scipy's convergence test
            res = minimize(
                track,
                x0,
                method="Nelder-Mead",
                bounds=Bounds(lower, upper),
                callback=stops.iteration if target is not None or callback is not None else None,
                options=self._options(x0, lower, upper),
            )
        if stops.stopped:
            reason = STOPPED_BY_CALLBACK
        elif res.status == 1:
            reason = "maximum number of evaluations reached"
        elif res.status == 2:
            reason = "maximum number of iterations reached"
        else:
            reason = str(res.message)
        success, message = _verdict(track.best, target, res.status == 0, reason)
        return OptimizeResult(
            x=np.asarray(track.x, dtype=float),
            fun=track.best,
            nfev=track.nfev,
            nit=int(res.nit),
            history=np.minimum.accumulate(track.values),
            history_nfev=np.arange(1, track.nfev + 1),
            last_fun=track.values[-1],
            wall_time_s=time.perf_counter() - t0,
            solver=self.name,
            problem=str(problem.name),
            success=success,
            message=message,
            seed=seed,
        )

    def _options(self, x0: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> dict[str, Any]:
        """scipy's Nelder-Mead options."""
        options: dict[str, Any] = {
            "maxiter": self.maxiter,
            "maxfev": self.max_nfev,
            "xatol": self.xatol,
            "fatol": self.fatol,
            "adaptive": self.adaptive,
        }
        if self.initial_step is not None:
            options["initial_simplex"] = self._simplex(x0, lower, upper)
        return options


class _OnePoint:
    """Nelder-Mead's objective: one point per call, every value kept (the history) and the
    best evaluation (``x``, ``best``)."""

    def __init__(self, problem: Problem, x0: np.ndarray) -> None:
        self.problem, self.x, self.best = problem, x0, math.inf
        self.values: list[float] = []

    @property
    def nfev(self) -> int:
        return len(self.values)

    def __call__(self, x: np.ndarray) -> float:
        f = self.problem.evaluate(x[None, :])
        if np.shape(f) != (1,):
            raise ValueError(
                f"problem {self.problem.name!r}: evaluate returned shape {np.shape(f)}, "
                "expected (1,)"
            )
        v = float(f[0])
        if not math.isfinite(v):
            v = math.inf
        if v < self.best or not self.values:
            self.best, self.x = v, x.copy()
        self.values.append(v)
        return v


class _Stops:
    """The callback handed to scipy: the user's ``callback`` (an
    :class:`~planners.IntermediateResult` of the tracked best: ``track.x``, ``track.best``,
    ``track.nfev``), then the ``target``. ``stopped`` records a stop the user's callback
    asked for. ``nit`` counts as the method's result does (``first_nit=2`` for scipy's
    Nelder-Mead, which counts its initial simplex as iteration 1)."""

    def __init__(self, track: Any, target: float | None, callback, *, first_nit: int = 1) -> None:
        self.track, self.target, self.callback = track, target, callback
        self.nit, self.stopped = first_nit - 1, False

    def _user(self) -> bool:
        self.nit += 1
        if self.callback is None:
            return False
        t = self.track
        res = IntermediateResult(np.array(t.x, dtype=float), float(t.best), self.nit, t.nfev)
        self.stopped = wants_stop(self.callback, res)
        return self.stopped

    def generation(self, intermediate_result: Any) -> bool:
        """DE's callback: True stops scipy's loop."""
        if self._user():
            return True
        return self.target is not None and self.track.best <= self.target

    def iteration(self, intermediate_result: Any) -> None:
        """``minimize``'s callback: StopIteration stops it."""
        if self._user() or (self.target is not None and self.track.best <= self.target):
            raise StopIteration
