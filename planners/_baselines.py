"""Baselines for the swarms: random search, differential evolution, CMA-ES, Nelder-Mead.

Each is a frozen dataclass configured when built (bad values raise
:class:`~planners.validation.InputError` at once) and run by ``solve(problem, rng=...)``.
The library ones are thin adapters (scipy's ``differential_evolution``, scipy's bounded
Nelder-Mead step for step, the ``cma`` package); what they share with the swarms:

- **evaluations** are counted by the adapter, one per row handed to ``problem.evaluate``
  (the libraries' own counters may differ: scipy's vectorised DE counts one per call);
- **x, fun** are the best point the run evaluated and its value;
- **history** is the best value so far exact to the evaluation (one point per evaluation
  that improved it, in the order of the rows of each batch, and one at the last
  evaluation; :mod:`planners._history`), with ``history_nfev`` the evaluations spent at
  each point, and ``last_fun`` the value of the last evaluation;
- a **non-finite** objective value (NaN, +-inf) ranks as +inf;
- a **callback** (``solve(problem, rng=..., callback=f)``, scipy's shape) is called after
  each batch or generation with an :class:`~planners.IntermediateResult`; True stops the
  run, with ``success=False`` and ``message`` "stopped by callback";
- **success** follows scipy: True only when the run reached its ``target`` or the method's
  own convergence criterion stopped it; a budget (iterations, ``max_nfev``) gives False.
  With a ``target`` set, success says whether it was reached.

Randomness comes only from the run's generator (:func:`planners.resolve_rng`), so the
same seed gives a bit-identical result.

This module holds random search (a :class:`~planners._driver.Run` on the one driver, like
CMA-ES in :mod:`planners._cmaes`, DE in :mod:`planners._de` and Nelder-Mead in
:mod:`planners._nelder_mead`) and the small checks and start points they share.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ._driver import Run
from ._problem import Problem, check_problem
from ._pso import MAX_ITERATIONS, MAX_PARTICLES
from ._solver import DrivenSolver
from ._swarm import _BLOCK_DOUBLES
from ._termination import Termination, rules
from .validation import integer, real

__all__ = ["RandomSearch"]

#: Where a local method starts: the box centre or a uniform point of the box.
START_MODES = ("center", "random")
#: Largest accepted evaluation budget.
_MAX_NFEV = 10**12


# ----------------------------------------------------------------------------- shared
@contextlib.contextmanager
def _quiet(module: str) -> Iterator[None]:
    """Silence the library's own RuntimeWarnings (its arithmetic on +inf values), not the
    problem's: the filter matches warnings raised in ``module`` only."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=RuntimeWarning, module=module)
        yield


def _optional(value: Any, where: str, key: str, **limits: Any) -> int | None:
    return None if value is None else integer(value, where, key, **limits)


def _check_target(solver: Any) -> None:
    if solver.target is not None:
        real(solver.target, solver.name, "target")


def _start(
    start: str, lower: np.ndarray, upper: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """The box centre, or a uniform point of the box drawn from ``rng``."""
    span = upper - lower
    if start == "center":
        return lower + 0.5 * span
    return lower + rng.random(lower.size) * span


# ----------------------------------------------------------------------------- random search
@dataclass(frozen=True)
class RandomSearch(DrivenSolver):
    """Uniform random search: batches of uniform points in the box, the best one kept.

    Parameters
    ----------
    particles : int, default 20
        Points per iteration (one ``evaluate`` call each).
    iterations : int, default 1000
        Number of batches.
    max_nfev : int, optional
        Evaluation budget (whole batches only: at most ``max_nfev // particles``).
    target : float, optional
        Stop a run as soon as its best value is ``<= target``.

    Notes
    -----
    Random search has no convergence criterion: ``success`` is True only when a
    ``target`` is reached. Each run draws ``particles * dim`` uniforms per batch from its
    own generator, in order, so a run of :meth:`solve_many` (all runs' batches in one
    ``evaluate`` call per iteration) equals :meth:`solve`.
    """

    particles: int = 20
    iterations: int = 1000
    max_nfev: int | None = None
    target: float | None = None

    name: ClassVar[str] = "random-search"
    vectorised: ClassVar[bool] = True

    def __post_init__(self) -> None:
        n = self.name
        integer(self.particles, n, "particles", minimum=1, maximum=MAX_PARTICLES)
        integer(self.iterations, n, "iterations", minimum=1, maximum=MAX_ITERATIONS)
        _optional(self.max_nfev, n, "max_nfev", minimum=self.particles, maximum=_MAX_NFEV)
        _check_target(self)

    def termination(self) -> Termination:
        """The configuration's stopping rules: ``target``, ``iterations``, ``max_nfev``."""
        return rules(target=self.target, iterations=self.iterations, max_nfev=self.max_nfev)

    def begin(self, problem: Problem, gens: tuple[np.random.Generator, ...]) -> _Uniform:
        n_iter = self.iterations
        if self.max_nfev is not None:
            n_iter = min(n_iter, self.max_nfev // self.particles)
        return _Uniform(self.particles, problem, gens, n_iter)


class _Uniform(Run):
    """Random-search runs: each run's batches of uniform points in the box, drawn a block
    of iterations at a time (each run's uniforms in order, so a run's numbers depend neither
    on the block nor on the batch); only the runs still going are drawn and asked."""

    def __init__(self, n: int, problem: Problem, gens: Sequence[np.random.Generator], n_iter: int):
        lower, upper = check_problem(problem)
        R, d = len(gens), lower.size
        self._gens, self._lower, self._span, self._n_iter = gens, lower, upper - lower, n_iter
        self._block = max(1, min(n_iter, _BLOCK_DOUBLES // (R * n * d)))
        self._U = np.empty((R, self._block, n, d))
        self._going = np.ones(R, dtype=bool)
        self._live, self._every = np.arange(R), True
        self.nit = 0

    def ask(self) -> np.ndarray:
        t, U = self.nit, self._U
        k = t % self._block
        if k == 0:
            size = min(self._block, self._n_iter - t)
            for r in self._live:
                self._gens[r].random(out=U[r, :size])
            U[:, :size] *= self._span
            U[:, :size] += self._lower
        return U[:, k] if self._every else U[self._live, k]

    def tell(self, X: np.ndarray, f: np.ndarray) -> None:
        self.nit += 1

    def stopped(self, runs: np.ndarray) -> None:
        self._going &= ~runs
        self._live = np.flatnonzero(self._going)
        self._every = False  # (a run stopped: the others are asked)
