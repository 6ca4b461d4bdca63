"""The CMA-ES baseline, an adapter of the ``cma`` package (an optional dependency: the
``baselines`` extra). The conventions it shares with the other baselines are in
:mod:`planners._baselines`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ._baselines import _MAX_NFEV, START_MODES, _check_target, _optional, _quiet, _start
from ._driver import Run
from ._problem import Problem, check_problem
from ._pso import MAX_ITERATIONS, MAX_PARTICLES
from ._solver import DrivenSolver
from ._termination import Stop, Termination, rules
from .validation import InputError, choice, fail, real

__all__ = ["CMAES"]

# cma's termination criteria that mean convergence (the others: a budget or trouble).
_CMA_CONVERGED = ("ftarget", "tolfun", "tolfunhist", "tolfunrel", "tolx")
_CMA_MISSING = "cmaes needs the optional extra: pip install 'swarmpath[baselines]'"


# ----------------------------------------------------------------------------- CMA-ES
@dataclass(frozen=True)
class CMAES(DrivenSolver):
    """CMA-ES: the ``cma`` package's ask-and-tell loop, one batch per generation.

    Parameters
    ----------
    sigma0 : float, default 0.3
        Initial step size as a fraction of each dimension's range (cma's ``sigma0`` with
        ``CMA_stds`` set to the ranges).
    popsize : int, optional
        Offspring per generation (default cma's ``4 + floor(3 ln dim)``).
    iterations : int, optional
        Maximum number of generations (default cma's ``maxiter``).
    max_nfev : int, optional
        Evaluation budget: no generation starts that would exceed it.
    target : float, optional
        Stop as soon as the best value is ``<= target`` (cma's ``ftarget``).
    start : {"random", "center"}, default "random"
        The initial mean: a uniform point of the box (from the run's generator) or its
        centre.

    Notes
    -----
    The bounds are cma's own (``bounds`` with its default ``BoundTransform``). cma draws
    from numpy's global generator: each run seeds it with an integer drawn from the run's
    generator (cma's ``seed`` option) and restores the global state afterwards (so runs
    in concurrent threads would interfere). cma is silent and writes no files.
    Stepped by hand with :meth:`ask_tell` (``start`` is the field above, hashed into stores:
    it keeps its name, so CMA-ES, unlike the others, has no ``start`` method).
    ``success``: cma's convergence criteria (``tolfun``, ``tolfunhist``, ``tolfunrel``,
    ``tolx``) or the target; its budget criteria and its trouble criteria
    (``tolstagnation``, ``tolflatfitness``, ``conditioncov``, ...) give False.
    """

    sigma0: float = 0.3
    popsize: int | None = None
    iterations: int | None = None
    max_nfev: int | None = None
    target: float | None = None
    start: str = "random"

    name: ClassVar[str] = "cmaes"

    def __post_init__(self) -> None:
        n = self.name
        real(self.sigma0, n, "sigma0", minimum=0.0, strict=True, maximum=1.0)
        _optional(self.popsize, n, "popsize", minimum=2, maximum=MAX_PARTICLES)
        _optional(self.iterations, n, "iterations", minimum=1, maximum=MAX_ITERATIONS)
        _optional(self.max_nfev, n, "max_nfev", minimum=1, maximum=_MAX_NFEV)
        choice(self.start, START_MODES, n, "start")
        _check_target(self)

    def _options(self, lower: np.ndarray, upper: np.ndarray, seed: int) -> dict[str, Any]:
        """cma's options: the box, the ranges as scales, the seed, silence, the budgets."""
        opts: dict[str, Any] = {
            "bounds": [lower.tolist(), upper.tolist()],
            "CMA_stds": (upper - lower).tolist(),
            "seed": seed,
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
        }
        if self.popsize is not None:
            opts["popsize"] = self.popsize
        if self.iterations is not None:
            opts["maxiter"] = self.iterations
        if self.target is not None:
            opts["ftarget"] = self.target
        return opts

    def termination(self) -> Termination:
        """The configuration's stopping rules (cma's own are checked after each generation)."""
        return rules(target=self.target, iterations=self.iterations, max_nfev=self.max_nfev)

    def begin(self, problem: Problem, gens: tuple[np.random.Generator, ...]) -> _Generations:
        try:
            import cma
        except ImportError:
            raise InputError(_CMA_MISSING) from None
        return _Generations(self, cma, problem, gens[0])


class _Generations(Run):
    """One CMA-ES run through cma's own ``ask``/``tell``, one generation a step.

    cma samples from numpy's global generator, which it seeds: the caller's global state is
    kept when the run starts and put back when it stops (:meth:`stopped`, or
    :meth:`restore`, its ``close``, if the run ends by an error), as one uninterrupted cma
    loop would (so a run is driven to its end before another starts: ``solve_many`` does)."""

    def __init__(self, solver: CMAES, cma: Any, problem: Problem, gen: np.random.Generator):
        lower, upper = check_problem(problem)
        cma_seed = int(gen.integers(1, 2**32 - 1))  # cma takes 0 for "from the clock"
        x0 = _start(solver.start, lower, upper, gen)
        opts = solver._options(lower, upper, cma_seed)
        self._caller = np.random.get_state()  # noqa: NPY002
        # cma's own RuntimeWarnings (inf - inf in its termination tests) are silenced for
        # the run, from its start to its stop, as around the loop before.
        self._quiet = _quiet(r"cma\.")
        self._quiet.__enter__()
        try:
            self.es = cma.CMAEvolutionStrategy(x0, solver.sigma0, opts)
            lam = int(self.es.popsize)
            if solver.max_nfev is not None and solver.max_nfev < lam:
                fail(
                    solver.name,
                    "max_nfev",
                    f"must be >= the population of {lam} on {problem.name}",
                    solver.max_nfev,
                )
        except BaseException:
            self.restore()
            raise
        self.nit = 0

    def restore(self) -> None:
        """Put the caller's global numpy state and warning filters back (once)."""
        if self._caller is not None:
            np.random.set_state(self._caller)  # noqa: NPY002
            self._caller = None
            self._quiet.__exit__(None, None, None)

    def ask(self) -> np.ndarray:
        self._solutions = self.es.ask()
        return np.asarray(self._solutions)[None]

    def tell(self, X: np.ndarray, f: np.ndarray) -> None:
        self.es.tell(self._solutions, f[0])
        self.nit = int(self.es.countiter)

    def halted(self) -> Stop | None:
        stop = self.es.stop()
        return _why(dict(stop)) if stop else None

    def stopped(self, runs: np.ndarray) -> None:
        self.restore()

    close = restore


def _why(stop: dict[str, Any]) -> Stop:
    """Why cma ended a run, from its ``stop()`` dict ``stop``."""
    reasons = ", ".join(f"{k}={v!r}" for k, v in stop.items())
    if any(k in stop for k in _CMA_CONVERGED):
        return Stop("converged", f"converged ({reasons})", True)
    if "maxfevals" in stop:
        return Stop("evaluations", "maximum number of evaluations reached")
    if "maxiter" in stop:
        return Stop("iterations", "maximum number of iterations reached")
    return Stop("method", f"cma stopped: {reasons}")
