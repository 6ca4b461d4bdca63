"""PSO and VPSO: one vectorised update kernel (:mod:`._kernels`), two velocity rules.

Array layout: independent runs along axis 0, particles along axis -2, dimensions
along axis -1, so a batch of ``R`` runs of ``n`` particles in ``d`` dimensions is
``(R, n, d)``. One iteration of every run in the batch is a handful of numpy calls.

Random numbers: each run owns a :class:`numpy.random.Generator`. The initial swarm
takes ``n*d`` uniforms for the positions then ``n*d`` for the velocities, so PSO
and VPSO given the same seed start from the same swarm. Each iteration then takes
``m*n*d`` uniforms, ``m = 2`` for PSO (``r1``, ``r2``) and ``m = 3`` for VPSO (the
reset factor too), drawn for a block of iterations at a time. A generator fills
an array in order, so a run's numbers do not depend on the block size: that is why
a run of :meth:`PSO.solve_many` is bit-identical to :meth:`PSO.solve` with the same
seed, and why the block can shrink as the batch grows (to stay in cache).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from ._kernels import BOUNDARY_MODES, _reset_scaled, apply_bounds, clamp_velocity, velocity_update
from ._problem import Problem, check_problem, resolve_rng
from ._result import OptimizeResult
from .validation import InputError, choice, integer, real, real_pair

__all__ = ["PSO", "SwarmParameters", "VPSO", "MAX_PARTICLES", "MAX_ITERATIONS"]


# Uniforms drawn for the whole batch per block of iterations (4 MiB of doubles).
_BLOCK_DOUBLES = 1 << 19
#: Largest accepted swarm and iteration count (beyond them one run does not fit in memory
#: or time on a workstation; checked when the solver is built).
MAX_PARTICLES = 100_000
MAX_ITERATIONS = 10_000_000


_PARAMETERS = """\
    particles : int, default 20
        Swarm size ``n``.
    iterations : int, default 1000
        Maximum number of iterations (velocity and position updates).
    w : float or (float, float), default (0.9, 0.4)
        Inertia weight: a constant, or a linear schedule from ``w[0]`` at the first
        iteration to ``w[1]`` at the last of ``iterations``.
    c1, c2 : float, default 2.0
        Cognitive and social acceleration coefficients (the paper's c1 = c2 = 2).
    vmax : float, default 0.2
        Velocity limit as a fraction of each dimension's range ``upper - lower``.
    boundary : {"reflect", "absorb", "clip"}, default "reflect"
        How positions that leave the box are handled, see :func:`apply_bounds`.
        ``"clip"`` freezes coordinates on the bound (position, personal and global best
        tie there and the inertia keeps pointing out), so shifted optima near a bound
        are not reached; it is kept to reproduce studies that used it.
    max_nfev : int, optional
        Stop before an iteration would exceed this many evaluations (whole
        swarms only: at most ``max_nfev // particles - 1`` iterations).
    target : float, optional
        Stop a run as soon as its best value is ``<= target``; ``success`` then
        says whether the target was reached."""

_NOTES = """\
    The initial positions are uniform in the box and the initial velocities
    uniform in ``[-Vmax, Vmax]``. A non-finite objective value (NaN, +-inf)
    ranks worst: it never becomes a personal or global best. ``success`` is True only
    when ``target`` was reached (a stop by the iteration or evaluation budget is not a
    success, as in scipy). The model: ``docs/model.md``, sections 1 and 2."""


@dataclass(frozen=True)
class SwarmParameters:
    """The parameters every swarm solver shares, declared once (documented at :class:`PSO`)."""

    particles: int = 20
    iterations: int = 1000
    w: float | tuple[float, float] = (0.9, 0.4)
    c1: float = 2.0
    c2: float = 2.0
    vmax: float = 0.2
    boundary: str = "reflect"
    max_nfev: int | None = None
    target: float | None = None


@dataclass(frozen=True)
class PSO(SwarmParameters):
    __doc__ = f"""Standard particle swarm optimisation with the velocity clamped to ``+-Vmax``.

    Parameters
    ----------
{_PARAMETERS}

    Notes
    -----
{_NOTES}

    Examples
    --------
    >>> from planners import PSO
    >>> from scenarios import benchmark
    >>> res = PSO(iterations=200).solve(benchmark("sphere", 5), rng=1)
    >>> res.fun < 1e-6, res.nfev
    (True, 4020)
    """

    name: ClassVar[str] = "pso"
    # Uniform arrays per iteration that the velocity rule needs beyond r1, r2.
    _rule_uniforms: ClassVar[int] = 0

    def __post_init__(self) -> None:
        n = self.name
        integer(self.particles, n, "particles", minimum=1, maximum=MAX_PARTICLES)
        integer(self.iterations, n, "iterations", minimum=1, maximum=MAX_ITERATIONS)
        if isinstance(self.w, tuple | list):
            if len(self.w) != 2:
                raise InputError(f"{n}: w must be a number or a pair (start, end), got {self.w}")
            w = tuple(real(v, n, "w", minimum=0.0) for v in self.w)
            object.__setattr__(self, "w", w)
        else:
            real(self.w, n, "w", minimum=0.0)
        real(self.c1, n, "c1", minimum=0.0)
        real(self.c2, n, "c2", minimum=0.0)
        # a fraction of the range; more than the whole box is meaningless
        real(self.vmax, n, "vmax", minimum=0.0, strict=True, maximum=1.0)
        choice(self.boundary, BOUNDARY_MODES, n, "boundary")
        if self.max_nfev is not None:
            integer(self.max_nfev, n, "max_nfev", minimum=2 * self.particles)
        if self.target is not None:
            real(self.target, n, "target")

    # -- the velocity rule: the only difference between PSO and VPSO ---------------
    def prepare_uniforms(self, u: np.ndarray, vmax: np.ndarray) -> None:
        """Transform, in place, a block of the rule's own uniforms ``(..., n, d)`` once,
        before the iterations that use them (PSO has none)."""

    def limit_velocity(self, V: np.ndarray, vmax: np.ndarray, u: np.ndarray | None) -> np.ndarray:
        """Apply this solver's velocity limit in place (here: :func:`clamp_velocity`).

        ``u`` holds this iteration's uniforms after :meth:`prepare_uniforms`.
        """
        return clamp_velocity(V, vmax, out=V)

    # -- public API ---------------------------------------------------------------
    def params(self) -> dict[str, Any]:
        """The configuration as a plain dict (for stores and reports)."""
        return asdict(self)

    def solve(
        self, problem: Problem, *, rng: int | np.random.Generator | None = None
    ) -> OptimizeResult:
        """Minimise ``problem`` from a seeded random swarm.

        Parameters
        ----------
        problem : Problem
            Any object with ``name``, ``dim``, ``lower``, ``upper``, ``evaluate``.
        rng : int, numpy.random.Generator or None
            Seed or generator. The same seed gives a bit-identical result.
        """
        return self.solve_many(problem, [rng])[0]

    def solve_many(
        self, problem: Problem, seeds: Sequence[int | np.random.Generator | None]
    ) -> list[OptimizeResult]:
        """Run one independent run per seed in a single vectorised pass.

        Result ``r`` is bit-identical to ``solve(problem, rng=seeds[r])``: every
        run draws from its own generator, in the same order as a single run.
        The reported ``wall_time_s`` is the batch's time divided by the runs.
        """
        if len(seeds) == 0:
            return []
        lower, upper = check_problem(problem)
        t_start = time.perf_counter()
        gens, used = zip(*(resolve_rng(s) for s in seeds), strict=True)
        n_iter, weights = self._schedule()
        span = upper - lower
        vmax = self.vmax * span
        X, V = _initial_swarm(gens, self.particles, lower, span, vmax)
        initial = X.copy()
        state = _Swarm.start(X, V, _evaluate(problem, X), n_iter, self.target)
        self._iterate(problem, state, gens, weights, vmax, lower, upper)
        wall = (time.perf_counter() - t_start) / len(gens)
        return [
            self._result(problem, state, r, n_iter, wall, used[r], initial[r])
            for r in range(len(gens))
        ]

    def _schedule(self) -> tuple[int, np.ndarray]:
        """Iterations allowed by the budget, and the inertia weight of each."""
        n_iter = self.iterations
        if self.max_nfev is not None:
            n_iter = min(n_iter, self.max_nfev // self.particles - 1)
        if isinstance(self.w, tuple):
            return n_iter, np.linspace(self.w[0], self.w[1], n_iter)
        return n_iter, np.full(n_iter, float(self.w))

    def _iterate(self, problem, st: _Swarm, gens, weights, vmax, lower, upper) -> None:
        """The hot loop: velocity, limit, move, bounds, evaluate, bests; all runs at once."""
        X, V, P, Pf = st.X, st.V, st.P, st.Pf
        R, n, d = X.shape
        n_iter, target = len(weights), self.target
        c1, c2 = float(self.c1), float(self.c2)
        m = 2 + self._rule_uniforms
        block = max(1, min(n_iter, _BLOCK_DOUBLES // (R * m * n * d)))
        U = np.empty((R, block, m, n, d))
        scratch = np.empty_like(X)
        runs = np.arange(R)
        t = 0
        while t < n_iter and not st.done.all():
            k = t % block
            if k == 0:
                size = min(block, n_iter - t)
                for r, g in enumerate(gens):
                    g.random(out=U[r, :size])
                # Fold c1, c2 and the rule's scaling into the block: fewer calls per iteration.
                if c1 != 1.0:
                    U[:, :size, 0] *= c1
                if c2 != 1.0:
                    U[:, :size, 1] *= c2
                if m > 2:
                    self.prepare_uniforms(U[:, :size, 2], vmax)
            u = U[:, k]
            velocity_update(
                X, V, P, st.G[:, None, :], w=weights[t], c1=1.0, c2=1.0,  # c1, c2 folded in
                r1=u[:, 0], r2=u[:, 1], out=V, scratch=scratch,
            )  # fmt: skip
            V = self.limit_velocity(V, vmax, u[:, 2] if m > 2 else None)
            X += V
            X, V = apply_bounds(X, V, lower, upper, self.boundary)
            f = _evaluate(problem, X)
            improved = f < Pf  # False for NaN and +inf; -inf was mapped to +inf
            np.copyto(P, X, where=improved[..., None])
            np.copyto(Pf, f, where=improved)
            best = np.argmin(Pf, axis=1)
            st.G, st.gf = P[runs, best], Pf[runs, best]
            t += 1
            st.history[:, t] = st.gf
            if target is not None:
                st.freeze(~st.done & (st.gf <= target), t, reached=True)
        st.freeze(~st.done, t)

    def _result(self, problem, st: _Swarm, r: int, n_iter: int, wall, seed, initial):
        """The :class:`OptimizeResult` of run ``r`` (scipy's meaning of ``success``)."""
        fun, nit, target, n = float(st.f_stop[r]), int(st.nit[r]), self.target, self.particles
        if target is not None and st.reached[r]:
            success, message = True, f"target {target:g} reached"
        elif not math.isfinite(fun):
            success, message = False, "no finite objective value found"
        elif target is not None:
            success, message = False, f"target {target:g} not reached within the budget"
        elif self.max_nfev is not None and n_iter < self.iterations:
            success, message = False, "maximum number of evaluations reached"
        else:
            success, message = False, "maximum number of iterations reached"
        return OptimizeResult(
            x=st.x_stop[r].copy(),
            fun=fun,
            nfev=n * (nit + 1),
            nit=nit,
            history=st.history[r, : nit + 1].copy(),
            history_nfev=n * np.arange(1, nit + 2),
            wall_time_s=wall,
            solver=self.name,
            problem=str(problem.name),
            success=success,
            message=message,
            seed=seed,
            initial_swarm=initial,
            population=np.concatenate([st.P_stop[r], initial]),
            population_fun=np.concatenate([st.Pf_stop[r], st.f0[r]]),
        )


class _Swarm:
    """The mutable state of a batch of runs (positions, velocities, bests, stop records)."""

    def __init__(self, X, V, f, n_iter: int) -> None:
        R = X.shape[0]
        self.X, self.V, self.P, self.Pf = X, V, X.copy(), f.copy()
        self.f0 = f.copy()  # the initial swarm's values
        best = np.argmin(self.Pf, axis=1)
        self.G, self.gf = self.P[np.arange(R), best], self.Pf[np.arange(R), best]
        self.history = np.empty((R, n_iter + 1))
        self.history[:, 0] = self.gf
        # Per-run stop record (a run that reaches the target is frozen there).
        self.nit = np.full(R, n_iter)
        self.x_stop, self.f_stop = self.G.copy(), self.gf.copy()
        self.done = np.zeros(R, dtype=bool)
        self.reached = np.zeros(R, dtype=bool)
        self.P_stop, self.Pf_stop = np.empty_like(self.P), np.empty_like(self.Pf)

    @classmethod
    def start(cls, X, V, f, n_iter: int, target: float | None) -> _Swarm:
        st = cls(X, V, f, n_iter)
        if target is not None:
            st.freeze(st.gf <= target, 0, reached=True)
        return st

    def freeze(self, runs: np.ndarray, t: int, *, reached: bool = False) -> None:
        """Stop ``runs`` (a mask of runs not yet done) after iteration ``t`` with their
        current best; ``reached``: because they reached the target."""
        if runs.any():
            self.nit[runs] = t
            self.x_stop[runs], self.f_stop[runs] = self.G[runs], self.gf[runs]
            self.P_stop[runs], self.Pf_stop[runs] = self.P[runs], self.Pf[runs]
            if reached:
                self.reached |= runs
            self.done |= runs


def _initial_swarm(gens, n: int, lower, span, vmax) -> tuple[np.ndarray, np.ndarray]:
    """Uniform positions in the box, then uniform velocities in [-Vmax, Vmax], per run."""
    R, d = len(gens), lower.size
    X, V = np.empty((R, n, d)), np.empty((R, n, d))
    for r, g in enumerate(gens):
        X[r] = lower + g.random((n, d)) * span
        V[r] = (2.0 * g.random((n, d)) - 1.0) * vmax
    return X, V


@dataclass(frozen=True)
class VPSO(PSO):
    __doc__ = f"""The improved PSO ("VPSO") of *Path Planning and Tracking for Multi-Robot System
    Based on Improved PSO Algorithm*: a random velocity reset instead of the clamp.

    A velocity component beyond ``+-Vmax`` is not clamped to ``+-Vmax`` but reset to
    ``+-U(lo, hi) * Vmax`` with its sign (:func:`reset_velocity`); everything else is
    :class:`PSO`, and PSO and VPSO given the same seed start from the same swarm.

    Parameters
    ----------
{_PARAMETERS}
    reset_range : (float, float), default (0.25, 0.75)
        The range ``(lo, hi)`` of the reset factor: the reading ``(0.5 + R) / 2`` of the
        paper's formula; (0.5, 1.0) is the other reading, ``0.5 + R / 2``.

    Notes
    -----
{_NOTES}

    Examples
    --------
    >>> from planners import VPSO
    >>> from scenarios import benchmark
    >>> res = VPSO(iterations=200, reset_range=(0.5, 1.0)).solve(benchmark("sphere", 5), rng=1)
    >>> res.nfev, res.solver
    (4020, 'vpso')
    """

    reset_range: tuple[float, float] = (0.25, 0.75)

    name: ClassVar[str] = "vpso"
    _rule_uniforms: ClassVar[int] = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        lo, hi = real_pair(self.reset_range, self.name, "reset_range", minimum=0.0)
        if lo > hi:
            raise InputError(f"vpso: reset_range low must be <= high, got ({lo}, {hi})")
        object.__setattr__(self, "reset_range", (lo, hi))

    def prepare_uniforms(self, u: np.ndarray, vmax: np.ndarray) -> None:
        """Turn uniforms into reset magnitudes ``(lo + (hi - lo) u) Vmax``."""
        lo, hi = self.reset_range
        u *= hi - lo
        u += lo
        u *= vmax

    def limit_velocity(self, V: np.ndarray, vmax: np.ndarray, u: np.ndarray | None) -> np.ndarray:
        """Apply the VPSO reset (:func:`reset_velocity`) in place; ``u`` holds the
        magnitudes from :meth:`prepare_uniforms`."""
        return _reset_scaled(V, vmax, u, out=V)


def _evaluate(problem: Problem, X: np.ndarray) -> np.ndarray:
    """Evaluate a ``(R, n, d)`` batch in one call; non-finite values become +inf."""
    R, n, _ = X.shape
    f = np.asarray(problem.evaluate(X.reshape(R * n, -1)), dtype=float)
    if f.shape != (R * n,):
        raise ValueError(
            f"problem {problem.name!r}: evaluate returned shape {f.shape}, expected ({R * n},)"
        )
    f = f.reshape(R, n)
    # One cheap reduction detects NaN/inf (a finite overflow only takes the slow path).
    if not math.isfinite(f.sum()):
        f = np.where(np.isfinite(f), f, np.inf)
    return f
