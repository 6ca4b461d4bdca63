"""Differential evolution: scipy's ``differential_evolution``, a run of the one driver.

How it steps. scipy's DE runs its own loop and calls the objective itself; with
``vectorized=True`` (hence ``updating="deferred"``) it calls it once per generation with
the whole population, and once per point in its L-BFGS-B polish. The run is that loop as
a :class:`~planners._loop_run.LoopRun`: ``solve`` runs it inline (the objective steps the
driver: no thread, as fast as scipy called directly); a run stepped by hand (``ask_tell``,
``start``) runs it in a helper thread (one hand-over per generation). scipy's own code
thus keeps every strategy, init, the dithering and the polish, across scipy versions; its
private methods (``_mutate``, ``_scale_parameters``, ...) would not. The driver owns the
rng, the counts, the history, the callback, the termination (``Target``,
``MaxIterations``, ``MaxEvaluations``) and the result; scipy's convergence test (``tol``,
``atol``) is the run's :meth:`~_Evolution.halted`.

With ``polish=True`` scipy polishes after the last generation, inside the run: the
driver's budgets would end the run before the polish (``MaxIterations`` is met at the last
generation, ``MaxEvaluations`` judges the next step by the last one's size), so they are
scipy's and the run's there (the generations cut to fit ``max_nfev``, the polish stopped
when it would exceed it) and the driver is handed the target only; the polish's steps are
``between`` iterations (no callback, no target check inside the polish, as in scipy).
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ._baselines import _MAX_NFEV, _check_target, _optional
from ._loop_run import LoopRun, drive_inline
from ._problem import Problem, check_problem
from ._pso import MAX_ITERATIONS, MAX_PARTICLES
from ._result import OptimizeResult
from ._solver import DrivenSolver
from ._stepping import Callback, for_run
from ._termination import Stop, Termination, rules
from .validation import boolean, choice, fail, integer, real, real_pair

__all__ = ["DE_INITS", "DE_STRATEGIES", "DifferentialEvolution"]

Seeds = Sequence[int | np.random.Generator | None]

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


@functools.cache
def _de_rng_keyword() -> str:
    """``rng`` for scipy >= 1.15, else ``seed`` (which takes a Generator too)."""
    from scipy.optimize import differential_evolution

    return "rng" if "rng" in inspect.signature(differential_evolution).parameters else "seed"


class _PolishBudget(Exception):
    """Raised in the objective instead of evaluating beyond ``max_nfev`` (in the polish)."""


@dataclass(frozen=True)
class DifferentialEvolution(DrivenSolver):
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
        Stop after the generation that reaches a value ``<= target`` (a run stopped by
        its target or its callback is not polished).

    Notes
    -----
    The objective is called once per generation with the whole population
    (``vectorized=True``, so ``updating="deferred"``). The run's generator is scipy's
    ``rng``. ``success``: scipy's convergence test, or the target. How the run steps:
    :mod:`planners._de`.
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

    def population(self, dim: int) -> int:
        """Members of scipy's population in ``dim`` dimensions (evaluations per generation)."""
        size = max(5, self.popsize * dim)
        return 1 << (size - 1).bit_length() if self.init == "sobol" else size

    def solve_many(
        self, problem: Problem, seeds: Seeds, *, callback: Callback | None = None
    ) -> list[OptimizeResult]:
        """One run per seed, one after the other, scipy's loop in this thread (no hand-over):
        result ``r`` is ``solve(problem, rng=seeds[r])`` (``intermediate_result.run`` is
        ``r``). A run stepped by hand (``ask_tell``) runs the loop in a helper thread (one
        hand-over per generation) and gives the same result."""
        out = []
        for r, seed in enumerate(seeds):
            driven = self.driven(problem, [seed], callback=for_run(callback, r))
            drive_inline(driven, problem.evaluate)
            out.append(driven.results()[0])
        return out

    def termination(self) -> Termination:
        """The configuration's stopping rules (scipy's convergence test is the run's own)."""
        return rules(target=self.target, iterations=self.maxiter, max_nfev=self.max_nfev)

    def rules_for(self, problem: Problem) -> Termination:
        """With ``polish``, the target only: the budgets are scipy's and the run's then (see
        the module docstring)."""
        return rules(target=self.target) if self.polish else self.termination()

    def begin(self, problem: Problem, gens: tuple[np.random.Generator, ...]) -> _Evolution:
        lower, upper = check_problem(problem)
        members = self.population(lower.size)
        n_gen = self._generations(problem, members)
        loop = self._loop(lower, upper, gens[0], n_gen)
        return _Evolution(loop, members, n_gen < self.maxiter, self.polish)

    def _generations(self, problem: Problem, members: int) -> int:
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

    def _loop(
        self, lower: np.ndarray, upper: np.ndarray, rng: np.random.Generator, gens: int
    ) -> Callable[[Callable[[np.ndarray], np.ndarray]], Any]:
        """scipy's DE as ``loop(objective)``: its result, or None when the polish ran out of
        the evaluation budget."""
        from scipy.optimize import differential_evolution

        cap = self.max_nfev if self.polish else None
        options: dict[str, Any] = {
            "strategy": self.strategy,
            "maxiter": gens,
            "popsize": self.popsize,
            "tol": self.tol,
            "atol": self.atol,
            "mutation": self.mutation,
            "recombination": self.recombination,
            "polish": self.polish,
            "init": self.init,
            "updating": "deferred",
            "vectorized": True,
            _de_rng_keyword(): rng,
        }
        bounds = list(zip(lower, upper, strict=True))

        def loop(objective: Callable[[np.ndarray], np.ndarray]) -> Any:
            spent = 0

            def batch(x: np.ndarray) -> np.ndarray:  # scipy's layout: (dim, S)
                # (scipy < 1.15 hands its polish's points over one by one, as (dim,))
                X = x.T if x.ndim == 2 else x[None, :]
                nonlocal spent
                if cap is not None and spent + X.shape[0] > cap:
                    raise _PolishBudget  # only in the polish: the generations fit
                spent += X.shape[0]
                return objective(X)

            try:
                return differential_evolution(batch, bounds, **options)
            except _PolishBudget:
                return None

        return loop


class _Evolution(LoopRun):
    """One DE run: scipy's loop (see :mod:`planners._de`); ``nit`` counts the generations
    (the batches of a whole population, less the initial one)."""

    def __init__(self, loop: Any, members: int, cut: bool, polish: bool) -> None:
        self._members, self._cut, self._polish = members, cut, polish
        self._batches = 0
        super().__init__(loop)

    def told(self, f: np.ndarray) -> None:
        if f.size == self._members:
            self._batches += 1
            self.nit = max(self._batches - 1, 0)
        else:  # a point of scipy's polish
            self.between = True

    def halted(self) -> Stop | None:
        """scipy's end: its convergence test; with the polish, any end (the budgets are
        the run's then); without, its last generation is the driver's budget."""
        if not self.over:
            return None
        res = self.outcome
        if res is None:
            return Stop("evaluations", "maximum number of evaluations reached in the polish")
        if res.success:
            return Stop("converged", str(res.message), True)
        if not self._polish:
            return None
        if self._cut:
            return Stop("evaluations", "maximum number of evaluations reached")
        return Stop("iterations", "maximum number of iterations reached")
