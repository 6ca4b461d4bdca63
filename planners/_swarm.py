"""A swarm run stepped by ask and tell: the one code path of :class:`PSO` and :class:`VPSO`.

:class:`SwarmRun` holds the state of a batch of ``R`` runs (``(R, n, d)`` positions,
velocities and personal bests; the random blocks; per-run stop records). ``ask()`` moves
the swarm one iteration (velocity update, the solver's velocity limit, move, bounds) and
returns the positions to evaluate; ``tell(X, f)`` takes their values, updates the bests and
the evaluation-exact history (:class:`~planners._history.BestSoFar`: an improvement by the
7th particle of the swarm evaluated at evaluations 21..40 is a point at 27) and applies
the stopping rules (``target``, ``stall_iterations``, the callback).
The first ``ask()`` returns the initial swarm. ``PSO.solve_many`` is this loop with
``problem.evaluate`` between the two calls, so a run stepped by hand with the same values
is bit-identical to ``solve``.

The random numbers are drawn as described in :mod:`planners._pso`: a run's numbers do
not depend on the batch or on when its values are told.

Hybrid initialisation (``init_routes``): after the uniform swarm is drawn, its first
``m = round(init_routes * n)`` particles of each run are replaced by
``problem.route_particles(m, rng)`` (:class:`RouteParticles`, drawn from the run's own
generator), so the other ``n - m`` particles are those of the plain swarm with the same
seed. A problem without the capability refuses the option (one line).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ._history import BestSoFar
from ._kernels import apply_bounds, velocity_update
from ._problem import Problem, check_problem, resolve_rng
from ._result import OptimizeResult
from ._stepping import STOPPED_BY_CALLBACK, Callback, IntermediateResult, wants_stop
from .validation import InputError

__all__ = ["SwarmRun", "RouteParticles"]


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
# Why a run stopped (its ``why`` code): the budget, the target, a stall, the callback.
_BUDGET, _TARGET, _STALL, _CALLBACK = 0, 1, 2, 3


class SwarmRun:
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
        lower, upper = check_problem(problem)
        self._t0 = time.perf_counter()
        gens, used = zip(*(resolve_rng(s) for s in seeds), strict=True)
        self._solver, self._problem_name, self._seeds = solver, str(problem.name), used
        self._gens, self._callback = gens, callback
        self._n_iter, self._weights = solver._schedule()
        span = upper - lower
        self._lower, self._upper, self._vmax = lower, upper, solver.vmax * span
        self.X, self.V = _initial_swarm(gens, solver.particles, lower, span, self._vmax)
        share = getattr(solver, "init_routes", 0.0)  # a user's PSO subclass may predate it
        if share:
            _place_on_routes(self.X, gens, problem, share, solver.name)
        self.initial = self.X.copy()
        R, n, d = self.X.shape
        self._m = m = 2 + solver._rule_uniforms
        self._block = max(1, min(self._n_iter, _BLOCK_DOUBLES // (R * m * n * d)))
        self._U = np.empty((R, self._block, m, n, d))
        self._scratch = np.empty_like(self.X)
        self._rows = np.arange(R)
        self.history = np.empty((R, self._n_iter + 1))  # best after each iteration
        self._log = BestSoFar(R)  # best so far at each improving evaluation
        self.stop_nit, self.why = np.full(R, self._n_iter), np.zeros(R, dtype=np.int8)
        self.done, self._all_done = np.zeros(R, dtype=bool), False
        self.nit = -1
        # What ask() returns: a read-only view of X, made once (X is updated in place).
        self._view = self.X[0] if single else self.X.view()
        self._view.flags.writeable = False
        self._pending: np.ndarray | None = None
        self._flat, self._rect = (R * n,), (R, n)
        self._limit, self._boundary = solver.limit_velocity, solver.boundary

    @property
    def finished(self) -> bool:
        return self._all_done or self.nit >= self._n_iter

    # -- ask and tell ----------------------------------------------------------------
    def ask(self) -> np.ndarray:
        """The positions to evaluate next: ``(n, d)`` for one run, ``(R, n, d)`` for a batch."""
        if self._pending is None:
            if self.finished:
                raise RuntimeError(f"{self._solver.name}: the run is over; call result()")
            if self.nit >= 0:
                self._move()
            self._pending = self._view
        return self._pending

    def tell(self, X: np.ndarray, f: np.ndarray) -> None:
        """The values ``f`` (``(n,)``, or ``(R, n)`` for a batch) of the positions ``X``
        returned by :meth:`ask`."""
        asked = self._pending
        if asked is None:
            raise RuntimeError(f"{self._solver.name}: tell() without ask()")
        if X is not asked:
            X = np.asarray(X, dtype=float)
            if X.shape != asked.shape:
                raise ValueError(f"tell: X has shape {X.shape}, asked for {asked.shape}")
            np.copyto(self.X, X.reshape(self.X.shape))
        f = np.asarray(f, dtype=float)
        if f.shape != self._rect:
            if f.shape != self._flat:
                raise ValueError(
                    f"problem {self._problem_name!r}: values of shape {f.shape}, "
                    f"expected {self._flat}"
                )
            f = f.reshape(self._rect)
        # One cheap reduction detects NaN/inf (a finite overflow only takes the slow path).
        if not math.isfinite(f.sum()):
            f = np.where(np.isfinite(f), f, np.inf)
        self._pending = None
        self._log.add(f)
        if self.nit < 0:
            self._begin(f)
        else:
            self._update(f)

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
        """The initial swarm's values: the first bests and history point."""
        self.P, self.Pf, self.f0 = self.X.copy(), f.copy(), f.copy()
        best = np.argmin(self.Pf, axis=1)
        self.G, self.gf = self.P[self._rows, best], self.Pf[self._rows, best]
        self.history[:, 0] = self.gf
        self.x_stop, self.f_stop = self.G.copy(), self.gf.copy()
        self.P_stop, self.Pf_stop = np.empty_like(self.P), np.empty_like(self.Pf)
        self.last_stop = np.empty_like(self.gf)
        self.nit = 0
        target = self._solver.target
        if target is not None:
            self._freeze(self.gf <= target, 0, _TARGET)

    def _update(self, f: np.ndarray) -> None:
        """Personal and global bests, history, stopping rules after iteration ``nit + 1``."""
        X, P, Pf, s = self.X, self.P, self.Pf, self._solver
        improved = f < Pf  # False for NaN and +inf; -inf was mapped to +inf
        np.copyto(P, X, where=improved[..., None])
        np.copyto(Pf, f, where=improved)
        best = np.argmin(Pf, axis=1)
        self.G, self.gf = P[self._rows, best], Pf[self._rows, best]
        self.nit = t = self.nit + 1
        self.history[:, t] = self.gf
        live = None if self._callback is None else ~self.done
        if s.target is not None:
            self._freeze(~self.done & (self.gf <= s.target), t, _TARGET)
        if live is not None:
            self._call_back(live, t)
        N = s.stall_iterations
        if N is not None and t >= N:
            h = self.history  # no improvement by more than stall_tol over N iterations
            self._freeze(~self.done & (h[:, t] >= h[:, t - N] - s.stall_tol), t, _STALL)
        if t >= self._n_iter:
            self._freeze(~self.done, t, _BUDGET)

    def _call_back(self, live: np.ndarray, t: int) -> None:
        """The callback for each run that was going at iteration ``t``; stop those it asks."""
        nfev = self._solver.particles * (t + 1)
        stop = np.zeros_like(live)
        for r in np.flatnonzero(live):
            res = IntermediateResult(self.G[r].copy(), float(self.gf[r]), t, nfev, run=int(r))
            stop[r] = wants_stop(self._callback, res)
        self._freeze(stop & ~self.done, t, _CALLBACK)

    def _freeze(self, runs: np.ndarray, t: int, why: int) -> None:
        """Stop ``runs`` (a mask of runs not yet done) after iteration ``t`` with their
        current best, for reason ``why``."""
        if runs.any():
            self.stop_nit[runs], self.why[runs] = t, why
            self.x_stop[runs], self.f_stop[runs] = self.G[runs], self.gf[runs]
            self.P_stop[runs], self.Pf_stop[runs] = self.P[runs], self.Pf[runs]
            self.last_stop[runs] = self._log.last[runs]
            self.done |= runs
            self._all_done = bool(self.done.all())

    # -- results ---------------------------------------------------------------------
    def result(self) -> OptimizeResult:
        """The :class:`OptimizeResult` of a single run (see :meth:`results`)."""
        if len(self._seeds) != 1:
            raise RuntimeError(f"{self._solver.name}: a batch of runs; call results()")
        return self.results()[0]

    def results(self) -> list[OptimizeResult]:
        """One :class:`OptimizeResult` per run; ``wall_time_s`` is the time since the start
        divided by the runs (for a run stepped by hand, the caller's evaluations included)."""
        if self.nit < 0:
            raise RuntimeError(f"{self._solver.name}: no values told yet")
        wall = (time.perf_counter() - self._t0) / len(self._seeds)
        return [self._result(r, wall) for r in range(len(self._seeds))]

    def _result(self, r: int, wall: float) -> OptimizeResult:
        """The result of run ``r``: its stop record, or its current state if still going."""
        s, n = self._solver, self._solver.particles
        if self.done[r]:
            nit, x, fun = int(self.stop_nit[r]), self.x_stop[r], float(self.f_stop[r])
            P, Pf, why = self.P_stop[r], self.Pf_stop[r], int(self.why[r])
            last = float(self.last_stop[r])
        else:
            last = float(self._log.last[r])
            nit, x, fun, P, Pf, why = (
                self.nit,
                self.G[r],
                float(self.gf[r]),
                self.P[r],
                self.Pf[r],
                -1,
            )
        success, message = self._verdict(fun, why)
        history, axis = self._log.points(r, n * (nit + 1))
        return OptimizeResult(
            x=x.copy(),
            fun=fun,
            nfev=n * (nit + 1),
            nit=nit,
            history=history,
            history_nfev=axis,
            last_fun=last,
            wall_time_s=wall,
            solver=s.name,
            problem=self._problem_name,
            success=success,
            message=message,
            seed=self._seeds[r],
            initial_swarm=self.initial[r].copy(),
            population=np.concatenate([P, self.initial[r]]),
            population_fun=np.concatenate([Pf, self.f0[r]]),
        )

    def _verdict(self, fun: float, why: int) -> tuple[bool, str]:
        """``(success, message)`` in scipy's sense: the target, or the stall rule (a
        convergence test the user chose), is a success; a budget or the callback is not."""
        s = self._solver
        target = s.target
        if why == _TARGET:
            return True, f"target {target:g} reached"
        if not math.isfinite(fun):
            return False, "no finite objective value found"
        if why == _CALLBACK:
            return False, STOPPED_BY_CALLBACK
        if why == -1:
            return False, f"stopped by the caller after {self.nit} iterations"
        if why == _STALL:
            reason = (
                f"best value improved by <= {s.stall_tol:g} "
                f"over the last {s.stall_iterations} iterations"
            )
            if target is None:
                return True, reason
            return False, f"target {target:g} not reached: {reason}"
        if target is not None:
            return False, f"target {target:g} not reached within the budget"
        if s.max_nfev is not None and self._n_iter < s.iterations:
            return False, "maximum number of evaluations reached"
        return False, "maximum number of iterations reached"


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
