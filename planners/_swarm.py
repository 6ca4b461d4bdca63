"""A swarm run stepped by ask and tell: the one code path of :class:`PSO` and :class:`VPSO`.

:class:`SwarmState` is the swarm's :class:`~planners._driver.Run`, the state of a batch of
``R`` runs (``(R, n, d)`` positions, velocities and personal bests; the random blocks):
``ask()`` moves the swarm one iteration (velocity update, the solver's velocity limit, move,
bounds) and returns the positions to evaluate; ``tell(X, f)`` updates the bests. The first
``ask()`` returns the initial swarm. Everything else (the evaluation-exact history, the
callback, the stopping rules of ``PSO.termination()``, the results) is the driver's:
:class:`SwarmRun` is :class:`~planners._driver.Driven` over that state, and
``PSO.solve_many`` is :func:`~planners._driver.drive` of it, so a run stepped by hand with
the same values is bit-identical to ``solve``.

The random numbers are drawn as described in :mod:`planners._pso`: a run's numbers do
not depend on the batch or on when its values are told.

Hybrid initialisation (``init_routes``): after the uniform swarm is drawn, its first
``m = round(init_routes * n)`` particles of each run are replaced by
``problem.route_particles(m, rng)`` (:class:`RouteParticles`, drawn from the run's own
generator), so the other ``n - m`` particles are those of the plain swarm with the same
seed. A problem without the capability refuses the option (one line).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ._driver import Driven, Run
from ._kernels import apply_bounds, velocity_update
from ._problem import Problem, check_problem
from ._stepping import Callback
from .validation import InputError

__all__ = ["SwarmRun", "SwarmState", "RouteParticles"]


@runtime_checkable
class RouteParticles(Protocol):
    """A problem that can name its route classes as particles (a path problem): the
    capability behind the swarms' ``init_routes``.

    ``route_particles(n, rng)`` returns ``(n, dim)`` points inside the bounds on the
    problem's best route classes, its randomness drawn from ``rng`` only.
    """

    def route_particles(self, n: int, rng: np.random.Generator) -> np.ndarray: ...


# Uniforms drawn for the whole batch per block of iterations (4 MiB of doubles).
_BLOCK_DOUBLES = 1 << 19


class SwarmRun(Driven):
    """PSO or VPSO runs stepped by the caller: ``X = run.ask()``, ``run.tell(X, f)``.

    Built by :meth:`PSO.start` (one run: ``ask`` returns ``(n, d)``, ``tell`` takes ``f``
    of shape ``(n,)``) or :meth:`PSO.start_many` (a batch: ``(R, n, d)`` and ``(R, n)``).
    A run of a batch that has stopped (its target reached, stalled) is still moved and
    asked for, to keep the batch one array; its result is frozen where it stopped.

    Attributes
    ----------
    nit : int
        Iterations done (0 once the initial swarm's values are told, -1 before).
    finished : bool
        Every run has stopped (its budget, ``target``, ``stall_iterations`` or the
        callback); ``ask`` then raises.
    X : ndarray, shape (R, n, d)
        The positions of the swarm (read them; ``ask`` gives the read-only view).

    Notes
    -----
    ``ask`` returns a read-only view of the swarm; asking again before telling returns
    the same positions. ``tell`` takes values in the order of the rows asked for (non-finite
    ones rank worst); ``X`` may be the array asked for or a copy of it. :meth:`result`
    (:meth:`results` for a batch) may be called at any time: a run not yet stopped is
    reported as it is, with ``success=False``.
    """

    def __init__(
        self,
        solver: Any,
        problem: Problem,
        seeds: Sequence[int | np.random.Generator | None],
        *,
        single: bool = False,
        callback: Callback | None = None,
    ) -> None:
        term = solver.termination()
        super().__init__(
            solver.name, problem, solver.begin, seeds, term, single=single, callback=callback
        )

    @property
    def X(self) -> np.ndarray:
        return self.run.X


class SwarmState(Run):
    """The state of ``R`` swarm runs, one per generator of ``gens`` (see the module doc)."""

    keeps_best: ClassVar[bool] = True

    def __init__(self, solver: Any, problem: Problem, gens: Sequence[np.random.Generator]) -> None:
        lower, upper = check_problem(problem)
        self._solver, self._gens = solver, gens
        self._n_iter, self._weights = solver._schedule()
        span = upper - lower
        self._lower, self._upper, self._vmax = lower, upper, solver.vmax * span
        self.X, self.V = _initial_swarm(gens, solver.particles, lower, span, self._vmax)
        if solver.init_routes:
            _place_on_routes(self.X, gens, problem, solver.init_routes, solver.name)
        self.initial = self.X.copy()
        R, n, d = self.X.shape
        self._m = m = 2 + solver._rule_uniforms
        self._block = max(1, min(self._n_iter, _BLOCK_DOUBLES // (R * m * n * d)))
        self._U = np.empty((R, self._block, m, n, d))
        self._scratch = np.empty_like(self.X)
        self._rows = np.arange(R)
        self.nit = -1
        # What ask() returns: a read-only view of X, made once (X is updated in place).
        self._view = self.X.view()
        self._view.flags.writeable = False

    def ask(self) -> np.ndarray:
        """The positions to evaluate next, ``(R, n, d)``: the swarm moved one iteration
        (the initial swarm first)."""
        if self.nit >= 0:
            self._move()
        return self._view

    def tell(self, X: np.ndarray, f: np.ndarray) -> None:
        """The values ``f (R, n)`` (non-finite mapped to +inf) of the positions ``X``."""
        if X is not self._view:
            np.copyto(self.X, X)
        if self.nit < 0:
            self._begin(f)
        else:
            self._update(f)

    def fields(self, r: int) -> dict[str, Any]:
        """Run ``r``'s personal bests, then its initial swarm, as the result's population."""
        return {
            "population": np.concatenate([self.P[r], self.initial[r]]),
            "population_fun": np.concatenate([self.Pf[r], self.f0[r]]),
        }

    # -- one iteration -----------------------------------------------------------------
    def _move(self) -> None:
        """Velocity, limit, move, bounds for iteration ``nit + 1``; all runs at once."""
        s, t, X, V = self._solver, self.nit, self.X, self.V
        k = t % self._block
        if k == 0:
            self._draw(t)
        u = self._U[:, k]
        velocity_update(
            X,
            V,
            self.P,
            self.G[:, None, :],
            w=self._weights[t],
            c1=1.0,
            c2=1.0,
            r1=u[:, 0],
            r2=u[:, 1],
            out=V,
            scratch=self._scratch,
        )  # fmt: skip  (c1, c2 are folded into the block)
        s.limit_velocity(V, self._vmax, u[:, 2] if self._m > 2 else None)
        X += V
        apply_bounds(X, V, self._lower, self._upper, s.boundary)

    def _draw(self, t: int) -> None:
        """The uniforms of the block of iterations starting at ``t``, each run's in order."""
        s, U = self._solver, self._U
        size = min(self._block, self._n_iter - t)
        for r, g in enumerate(self._gens):
            g.random(out=U[r, :size])
        # Fold c1, c2 and the rule's scaling into the block: fewer calls per iteration.
        c1, c2 = float(s.c1), float(s.c2)
        if c1 != 1.0:
            U[:, :size, 0] *= c1
        if c2 != 1.0:
            U[:, :size, 1] *= c2
        if self._m > 2:
            s.prepare_uniforms(U[:, :size, 2], self._vmax)

    def _begin(self, f: np.ndarray) -> None:
        """The initial swarm's values: the first bests."""
        self.P, self.Pf, self.f0 = self.X.copy(), f.copy(), f.copy()
        best = np.argmin(self.Pf, axis=1)
        self.G, self.gf = self.P[self._rows, best], self.Pf[self._rows, best]
        self.best_x, self.best_f = self.G, self.gf
        self.nit = 0

    def _update(self, f: np.ndarray) -> None:
        """Personal and global bests after iteration ``nit + 1``."""
        X, P, Pf = self.X, self.P, self.Pf
        improved = f < Pf  # False for NaN and +inf; -inf was mapped to +inf
        np.copyto(P, X, where=improved[..., None])
        np.copyto(Pf, f, where=improved)
        best = np.argmin(Pf, axis=1)
        self.G, self.gf = P[self._rows, best], Pf[self._rows, best]
        self.best_x, self.best_f = self.G, self.gf
        self.nit += 1


def _initial_swarm(gens, n: int, lower, span, vmax) -> tuple[np.ndarray, np.ndarray]:
    """Uniform positions in the box, then uniform velocities in [-Vmax, Vmax], per run."""
    R, d = len(gens), lower.size
    X, V = np.empty((R, n, d)), np.empty((R, n, d))
    for r, g in enumerate(gens):
        X[r] = lower + g.random((n, d)) * span
        V[r] = (2.0 * g.random((n, d)) - 1.0) * vmax
    return X, V


def _place_on_routes(X: np.ndarray, gens, problem: Any, share: float, name: str) -> None:
    """Replace, in place, the first ``round(share * n)`` particles of each run ``X[r]`` by
    the problem's route particles, drawn from the run's generator."""
    if not isinstance(problem, RouteParticles):
        raise InputError(
            f"{name}: init_routes = {share:g}, but problem {problem.name!r} names no route "
            "classes (no route_particles); use init_routes = 0"
        )
    m = round(share * X.shape[1])
    if m == 0:
        return
    for r, g in enumerate(gens):  # one call per run: each run draws from its own generator
        X[r, :m] = np.clip(problem.route_particles(m, g), problem.lower, problem.upper)
