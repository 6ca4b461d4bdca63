"""The steady formation of a swarm and the margin a centre path needs for it."""

from __future__ import annotations

import math

import numpy as np

from ..validation import InputError, integer, real
from ._integrate import block_size, make_rhs, rk4_steps
from ._model import TrackingParams
from ._simulate import MAX_ROBOTS, spawn_disc
from ._stability import check_step

__all__ = ["formation_margin"]

#: Relative change of the window's largest radius below which the formation is steady.
_RTOL = 1e-3


def formation_margin(
    params: TrackingParams | None = None,
    robots: int = 6,
    *,
    rng: int | np.random.Generator | None = 0,
    dt: float = 0.02,
    min_time: float = 20.0,
    max_time: float = 200.0,
) -> float:
    """Margin a centre path needs so that the robots' bodies keep its clearance.

    The steady swarm radius plus ``robot_radius``: once the formation has formed, every
    robot body lies within this distance of the swarm centre. A centre path with
    clearance ``d_safe + formation_margin(params, M)`` from the obstacles keeps every
    robot body ``d_safe`` clear of them, up to the centre's tracking error
    (``centre_max_error``) and the start transient (``max_swarm_radius`` can exceed the
    steady radius while the formation forms). It is optimistic for a flight: it leaves out
    the centre's lag in turns and its overshoot where the reference stops at the goal. The
    margin measured from flights is ``TrackingMetrics.max_excursion``, the largest body
    excursion from the centre path: six robots of radius 0.05 at speed 1 reach 0.44,
    against 0.32 from this function.

    The steady radius comes from a simulation at rest: ``robots`` robots start from the
    layout :func:`simulate` uses (:func:`spawn_disc` with ``params.spawn_radius`` and
    ``rng``) around a reference that holds still, and RK4 steps of ``dt`` run in windows
    of about one time unit. After at least ``min_time``, the run stops at the first
    window whose largest swarm radius differs from the previous window's by less than
    0.1%, and returns that largest radius (an oscillating formation gives its largest
    extent). The equilibria of a large swarm are soft: after the transient, the radius
    may still creep by a fraction of a percent over hundreds of time units.

    The formation relative to the centre obeys
    ``m e_i'' = -k_p e_i - (k_d + b) e_i' + u_in_i`` whatever the reference does, so a
    tracking run of :func:`simulate` started with the same ``rng`` goes through the same
    formations: its ``final_swarm_radius`` at ``t_end`` is this radius at the same time.
    Other seeds may settle into slightly different formations. The cost is that of a
    run of ``min_time``, ``O(M^2)`` per step.

    Parameters
    ----------
    params : TrackingParams, optional
        Model, gains and body radius (defaults if omitted).
    robots : int
        Number of robots, 1 to :data:`MAX_ROBOTS`.
    rng : int or numpy.random.Generator, optional
        Seed of the start layout.
    dt : float
        Time step, > 0 and within RK4's stability limit (:func:`stable_dt`).
    min_time, max_time : float
        Shortest and longest simulated time, ``0 < min_time <= max_time``.

    Returns
    -------
    float

    Raises
    ------
    InputError
        On bad arguments, a run that diverged, or one whose radius did not settle
        within ``max_time`` (too little damping ``k_d + b``).
    """
    where = "formation_margin"
    p = TrackingParams() if params is None else params
    M = integer(robots, where, "robots", minimum=1, maximum=MAX_ROBOTS)
    dt = real(dt, where, "dt", minimum=0.0, strict=True)
    min_time = real(min_time, where, "min_time", minimum=0.0, strict=True)
    max_time = real(max_time, where, "max_time", minimum=min_time)
    if M == 1:
        return p.robot_radius  # a lone robot is the centre
    check_step(dt, p, M, "rk4", where=where)
    return _steady_radius(p, M, rng, dt, min_time, max_time) + p.robot_radius


def _steady_radius(
    p: TrackingParams,
    M: int,
    rng: int | np.random.Generator | None,
    dt: float,
    t0: float,
    t1: float,
) -> float:
    """The largest swarm radius of the first steady window after ``t0`` (see above)."""
    where = "formation_margin"
    X = spawn_disc(M, p.spawn_radius, np.random.default_rng(rng))
    S = np.concatenate([X.T, np.zeros((2, M))])
    rhs = make_rhs(p, block_size(M))
    window = max(1, round(1.0 / dt))  # steps per window: about one time unit
    F = np.broadcast_to(np.zeros((1, 4, 1)), (2 * window + 1, 4, 1))  # holds the origin
    out = np.empty((window, 4, M))
    first = math.ceil(t0 / (window * dt) - 1e-9)
    previous = math.nan
    for w in range(1, max(first, math.ceil(t1 / (window * dt) - 1e-9)) + 1):
        with np.errstate(over="ignore", under="ignore", invalid="ignore"):
            S = rk4_steps(rhs, S, F, dt, out)
        if not np.isfinite(out).all():
            raise InputError(f"{where}: the state diverged (dt = {dt} too large for the gains?)")
        rel = out[:, :2] - out[:, :2].mean(axis=2, keepdims=True)  # (window, 2, M)
        radius = float(np.hypot(rel[:, 0], rel[:, 1]).max())
        if w >= first and abs(radius - previous) <= _RTOL * radius:
            return radius
        previous = radius
    raise InputError(
        f"{where}: the swarm radius did not settle within max_time = {t1:g}; "
        "add damping (k_d, b) or raise max_time"
    )
