"""PSO and VPSO: one vectorised update kernel (:mod:`._kernels`), two velocity rules.

Array layout: independent runs along axis 0, particles along axis -2, dimensions
along axis -1, so a batch of ``R`` runs of ``n`` particles in ``d`` dimensions is
``(R, n, d)``. One iteration of every run in the batch is a handful of numpy calls.

Random numbers: each run owns a :class:`numpy.random.Generator`. The initial swarm
takes ``n*d`` uniforms for the positions then ``n*d`` for the velocities, so PSO
and VPSO given the same seed start from the same swarm (with ``init_routes``, the route
particles' jitter is drawn after both, see :mod:`._swarm`). Each iteration then takes
``m*n*d`` uniforms, ``m = 2`` for PSO (``r1``, ``r2``) and ``m = 3`` for VPSO (the
reset factor too), drawn for a block of iterations at a time. A generator fills
an array in order, so a run's numbers do not depend on the block size: that is why
a run of :meth:`PSO.solve_many` is bit-identical to :meth:`PSO.solve` with the same
seed, and why the block can shrink as the batch grows (to stay in cache).

Stepping: :meth:`PSO.start` gives a :class:`~planners.SwarmRun` to drive by ``ask`` and
``tell`` (:mod:`._swarm`), and ``solve_many`` is that same loop with ``problem.evaluate``
in the middle (:class:`~planners._solver.DrivenSolver`), so there is one code path;
``solve`` takes a scipy-style ``callback``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from ._kernels import BOUNDARY_MODES, _reset_scaled, clamp_velocity
from ._problem import Problem
from ._solver import DrivenSolver
from ._swarm import SwarmRun, SwarmState
from ._termination import Termination, rules
from .validation import InputError, choice, integer, real, real_pair

__all__ = ["PSO", "SwarmParameters", "VPSO", "MAX_PARTICLES", "MAX_ITERATIONS"]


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
        says whether the target was reached.
    stall_iterations : int, optional
        The user stopping rule, pure data (it can live in a study file): stop a run
        after iteration ``t >= stall_iterations`` when its best value has improved by no
        more than ``stall_tol`` since iteration ``t - stall_iterations``. A convergence
        test in scipy's sense: ``success`` is True (without a ``target``).
    stall_tol : float, default 0.0
        The improvement that counts as progress for ``stall_iterations`` (absolute).
    init_routes : float, default 0.0
        Share of the initial particles placed on the problem's route classes (a path
        problem: splines fitted to its visibility graph's shortest routes of distinct
        classes, jittered), the rest uniform; a problem that names no routes refuses it."""

_NOTES = """\
    The initial positions are uniform in the box (but the first
    ``round(init_routes * particles)``, on the problem's routes) and the initial velocities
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
    stall_iterations: int | None = None
    stall_tol: float = 0.0
    init_routes: float = 0.0


@dataclass(frozen=True)
class PSO(SwarmParameters, DrivenSolver):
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
    vectorised: ClassVar[bool] = True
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
        if self.stall_iterations is not None:
            integer(self.stall_iterations, n, "stall_iterations", minimum=1)
        real(self.stall_tol, n, "stall_tol", minimum=0.0)
        real(self.init_routes, n, "init_routes", minimum=0.0, maximum=1.0)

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
        """The configuration as a plain dict (for stores and reports).

        The stall rule and ``init_routes`` appear only when set, so the stores written
        before they existed keep their configuration hashes.
        """
        params = asdict(self)
        if self.stall_iterations is None and self.stall_tol == 0.0:
            del params["stall_iterations"], params["stall_tol"]
        if self.init_routes == 0.0:
            del params["init_routes"]
        return params

    def termination(self) -> Termination:
        """The stopping rules: ``target``, the stall rule, ``iterations`` and ``max_nfev``
        (whole swarms: ``max_nfev // particles - 1`` iterations)."""
        stall = (self.stall_iterations, self.stall_tol)
        return rules(
            target=self.target, iterations=self.iterations, max_nfev=self.max_nfev, stall=stall
        )

    def begin(self, problem: Problem, gens: tuple[np.random.Generator, ...]) -> SwarmState:
        return SwarmState(self, problem, gens)

    def driven(self, problem: Problem, seeds: Sequence[Any], **how: Any) -> SwarmRun:
        """The swarm's driver (:class:`~planners.SwarmRun`: the driver, and ``X``)."""
        return SwarmRun(self, problem, seeds, **how)

    def _schedule(self) -> tuple[int, np.ndarray]:
        """Iterations allowed by the budget, and the inertia weight of each."""
        n_iter = self.iterations
        if self.max_nfev is not None:
            n_iter = min(n_iter, self.max_nfev // self.particles - 1)
        if isinstance(self.w, tuple):
            return n_iter, np.linspace(self.w[0], self.w[1], n_iter)
        return n_iter, np.full(n_iter, float(self.w))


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
