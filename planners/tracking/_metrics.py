"""Tracking and safety figures of a run, and the result type of :func:`simulate`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ..validation import InputError, real
from ._model import TrackingParams, block_rows
from ._safety import map_clearance, path_excursion

__all__ = ["TrackingMetrics", "TrackingResult", "obstacles", "tracking_metrics"]


@dataclass(frozen=True)
class TrackingMetrics:
    """How well a swarm tracked its reference, and whether it stayed safe.

    Robots are discs of radius ``robot_radius`` (0: points); distances are between
    centres, clearances and gaps between body surfaces.

    Attributes
    ----------
    centre_rms_error, centre_max_error : float
        RMS over the samples and maximum of the distance from the swarm centre to the
        reference.
    final_goal_error : float
        Distance from the centre to the goal at the last sample.
    goal_time : float
        First sample time at which the centre is within ``goal_tol`` of the goal
        (``inf`` if never). It may leave again afterwards (an overshoot).
    reached_goal : bool
        ``goal_time`` is finite.
    min_pair_distance : float
        Minimum distance between the centres of any two robots over the run (``inf``
        for one robot).
    max_swarm_radius : float
        Maximum distance of a robot's centre from the swarm centre over the run,
        start transient included.
    final_swarm_radius : float
        The same at the last sample: the steady radius of the formation when the run
        ends settled (the default ``t_end`` of :func:`simulate` leaves ``settle_time``
        after the reference stops). Compare :func:`formation_margin`.
    min_clearance : float
        Minimum over robots, obstacles and samples of the robot clearance: distance
        between centres minus obstacle radius minus ``robot_radius`` (``inf`` without
        obstacles); negative means a robot body overlapped an obstacle.
    collision_free : bool
        ``min_clearance > 0`` and not ``diverged``: every robot body stayed clear of every
        obstacle.
    robots_separated : bool
        ``min_pair_distance - 2 robot_radius > min_separation`` and not ``diverged``: the
        bodies of any two robots stayed more than ``min_separation`` apart. With point
        robots this is ``min_pair_distance > min_separation``.
    error_bound : float
        The declared bound on the errors (``inf``: none), see ``diverged``.
    diverged : bool
        ``centre_max_error`` or ``max_swarm_radius`` exceeded ``error_bound``: the flight
        left the region it was flown in, so no safety figure of it means anything (a
        diverged flight is never ``collision_free`` nor ``robots_separated``).
    min_map_clearance : float
        Minimum over robots and samples of the body's distance to the nearest map edge
        (``inf`` without a map); negative means a body left the map.
    max_excursion : float
        The largest body excursion from the centre path: the distance of a robot's centre
        from the path plus ``robot_radius``, over robots and samples (the formation's
        extent, the spawn layout and the lag in turns alike; ``nan`` without a path). A
        centre path with clearance ``c`` keeps every body at least ``c - max_excursion``
        from the obstacles (the triangle inequality).
    excursion_time : float
        The time of that largest excursion.
    centre_path_error : float
        The largest distance of the swarm centre from the centre path (its lag in turns).
    required_clearance : float
        The clearance every body had to keep from every obstacle (e.g. ``d_safe`` or a
        declared fraction of it; 0: none).
    safe : bool
        Every body kept ``required_clearance`` from every obstacle (``min_clearance >=
        required_clearance``) and stayed inside the map, the robots kept apart
        (``robots_separated``), and the flight did not diverge.
    """

    centre_rms_error: float
    centre_max_error: float
    final_goal_error: float
    goal_time: float
    reached_goal: bool
    min_pair_distance: float
    max_swarm_radius: float
    final_swarm_radius: float
    min_clearance: float
    collision_free: bool
    robots_separated: bool
    error_bound: float = math.inf
    diverged: bool = False
    min_map_clearance: float = math.inf
    max_excursion: float = math.nan
    excursion_time: float = math.nan
    centre_path_error: float = math.nan
    required_clearance: float = 0.0
    safe: bool = False


def tracking_metrics(
    positions: np.ndarray,
    reference_positions: np.ndarray,
    goal: np.ndarray,
    *,
    times: np.ndarray,
    centers: np.ndarray | None = None,
    radii: np.ndarray | float | None = None,
    goal_tol: float = 0.1,
    min_separation: float = 0.05,
    robot_radius: float = 0.0,
    error_bound: float = math.inf,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
    path: np.ndarray | None = None,
    required_clearance: float = 0.0,
) -> TrackingMetrics:
    """Compute :class:`TrackingMetrics` from a trajectory.

    Pairwise and robot-obstacle distances are formed for blocks of samples and robots
    within :data:`PAIR_BLOCK_BYTES`, so memory stays bounded for any run; minima and
    maxima do not depend on the blocks.

    Parameters
    ----------
    positions : ndarray, shape (N, M, 2)
        Robot positions at each sample.
    reference_positions : ndarray, shape (N, 2)
        Reference position at each sample.
    goal : array_like, shape (2,)
        Goal of the reference.
    times : ndarray, shape (N,)
        Sample times.
    centers, radii : array_like, shape (O, 2) and (O,) or scalar, optional
        Circular obstacles.
    goal_tol, min_separation, robot_radius : float
        Thresholds and body radius, see :class:`TrackingParams`.
    error_bound : float, default inf
        Centre error or swarm radius beyond which the flight counts as diverged.
    bounds : (array_like, array_like), optional
        The map's lower and upper corners, for ``min_map_clearance``.
    path : array_like, shape (K, 2), optional
        The centre path (a polyline), for ``max_excursion``.
    required_clearance : float, default 0
        The clearance a body must keep from the obstacles for the flight to be ``safe``.

    Raises
    ------
    InputError
        On inconsistent shapes, negative radii or a bad ``robot_radius``.
    """
    P, R, times = _trajectory(positions, reference_positions, times)
    body = real(robot_radius, "tracking_metrics", "robot_radius", minimum=0.0)
    bound = float(error_bound)
    if not bound > 0:
        raise InputError(f"tracking_metrics: error_bound must be > 0, got {error_bound!r}")
    C, r = obstacles(centers, radii)
    centre = P.mean(axis=1)
    err = np.hypot(*(centre - R).T)
    to_goal = np.hypot(*(centre - np.asarray(goal, dtype=float)).T)
    inside = to_goal <= goal_tol
    goal_time = float(times[np.argmax(inside)]) if inside.any() else math.inf
    err_max = float(err.max())
    rms = err_max * math.sqrt(np.mean((err / err_max) ** 2)) if err_max > 0 else 0.0
    min_pair = _min_pair_distance(P)
    min_clear = _min_clearance(P, C, r) - body
    radius = _max_radius(P, centre)
    diverged = not (err_max <= bound and radius <= bound)
    need = real(required_clearance, "tracking_metrics", "required_clearance")
    edge = math.inf if bounds is None else map_clearance(P, *bounds) - body
    excursion = (math.nan,) * 3 if path is None else path_excursion(P, path, times, body)
    separated = bool(min_pair - 2.0 * body > min_separation) and not diverged
    return TrackingMetrics(
        centre_rms_error=rms,
        centre_max_error=err_max,
        final_goal_error=float(to_goal[-1]),
        goal_time=goal_time,
        reached_goal=math.isfinite(goal_time),
        min_pair_distance=min_pair,
        max_swarm_radius=radius,
        final_swarm_radius=float(np.hypot(*(P[-1] - centre[-1]).T).max()),
        min_clearance=min_clear,
        collision_free=bool(min_clear > 0) and not diverged,
        robots_separated=separated,
        error_bound=bound,
        diverged=diverged,
        min_map_clearance=edge,
        max_excursion=excursion[0],
        excursion_time=excursion[1],
        centre_path_error=excursion[2],
        required_clearance=need,
        safe=bool(min_clear >= need and edge >= 0) and separated,
    )


def _trajectory(positions: Any, reference: Any, times: Any) -> tuple[np.ndarray, ...]:
    """Checked positions ``(N, M, 2)``, reference ``(N, 2)`` and times ``(N,)``."""
    P = np.asarray(positions, dtype=float)
    if P.ndim != 3 or P.shape[2] != 2 or P.shape[0] < 1 or P.shape[1] < 1:
        raise InputError(f"tracking_metrics: positions must have shape (N, M, 2), got {P.shape}")
    N = P.shape[0]
    R = np.asarray(reference, dtype=float)
    times = np.asarray(times, dtype=float)
    if R.shape != (N, 2) or times.shape != (N,):
        raise InputError(
            f"tracking_metrics: reference_positions must be ({N}, 2) and times ({N},), "
            f"got {R.shape} and {times.shape}"
        )
    return P, R, times


def _min_pair_distance(P: np.ndarray) -> float:
    """Minimum over samples and pairs ``i < j`` of ``|x_i - x_j|`` (``inf`` for one robot)."""
    N, M = P.shape[:2]
    rows = min(M, block_rows(M))
    samples = block_rows(M, rows)
    best = math.inf
    for lo in range(0, M - 1, rows):  # rows i in [lo, lo + rows), partners j > i
        first, second = np.triu_indices(min(rows, M - lo), 1, M - lo)
        first += lo
        second += lo
        for s in range(0, N, samples):
            B = P[s : s + samples]
            best = min(best, float(np.hypot(*(B[:, first] - B[:, second]).T).min()))
    return best


def _max_radius(P: np.ndarray, centre: np.ndarray) -> float:
    """Maximum over samples and robots of the distance to the swarm centre."""
    samples = block_rows(P.shape[1])
    best = 0.0
    for s in range(0, len(P), samples):
        rel = P[s : s + samples] - centre[s : s + samples, None]
        best = max(best, float(np.hypot(rel[..., 0], rel[..., 1]).max()))
    return best


def _min_clearance(P: np.ndarray, C: np.ndarray, r: np.ndarray) -> float:
    """Minimum over samples, robots and obstacles of distance minus obstacle radius."""
    if not len(r):
        return math.inf
    samples = block_rows(P.shape[1] * len(r))
    best = math.inf
    for s in range(0, len(P), samples):
        B = P[s : s + samples, :, None, :]  # (samples, M, 1, 2) against C (O, 2)
        gap = np.hypot(B[..., 0] - C[:, 0], B[..., 1] - C[:, 1])
        best = min(best, float((gap - r).min()))
    return best


def obstacles(centers: Any, radii: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validate circular obstacles: centres ``(O, 2)``, radii ``(O,)`` or a scalar."""
    if centers is None or radii is None:
        if centers is not None or radii is not None:
            raise InputError("obstacles: give both centers and radii, or neither")
        return np.zeros((0, 2)), np.zeros(0)
    C = np.asarray(centers, dtype=float)
    if C.ndim != 2 or C.shape[1] != 2:
        raise InputError(f"obstacles: centers must have shape (O, 2), got {C.shape}")
    r = np.asarray(radii, dtype=float)
    if r.ndim == 0:
        r = np.full(len(C), float(r))
    if r.shape != (len(C),):
        raise InputError(f"obstacles: radii must have shape ({len(C)},), got {r.shape}")
    if not (np.all(np.isfinite(C)) and np.all(np.isfinite(r)) and np.all(r >= 0)):
        raise InputError("obstacles: centers must be finite and radii finite and >= 0")
    return C, r


@dataclass(frozen=True, eq=False)
class TrackingResult:
    """One tracking simulation.

    Attributes
    ----------
    times : ndarray, shape (N,)
        Sample times ``0, dt, 2 dt, ...``.
    positions, velocities : ndarray, shape (N, M, 2)
        Robot states at each sample.
    centre : ndarray, shape (N, 2)
        Swarm centre (mean position).
    reference : ndarray, shape (N, 2)
        Reference position ``x_d`` at each sample.
    metrics : TrackingMetrics
        Tracking and safety figures.
    method : str
        Integrator, ``"rk4"`` or ``"euler"``.
    dt : float
        Time step.
    params : TrackingParams
        Model and thresholds used.
    seed : int or None
        The integer seed, if ``rng`` was one.
    """

    times: np.ndarray = field(repr=False)
    positions: np.ndarray = field(repr=False)
    velocities: np.ndarray = field(repr=False)
    centre: np.ndarray = field(repr=False)
    reference: np.ndarray = field(repr=False)
    metrics: TrackingMetrics
    method: str
    dt: float
    params: TrackingParams
    seed: int | None = None

    @property
    def robots(self) -> int:
        """Number of robots ``M``."""
        return self.positions.shape[1]

    def to_row(self) -> dict[str, Any]:
        """Flat dict of scalars: run settings, metrics and numeric parameters."""
        row: dict[str, Any] = {
            "robots": self.robots,
            "method": self.method,
            "dt": self.dt,
            "steps": len(self.times) - 1,
            "t_end": float(self.times[-1]),
            "seed": self.seed,
            "interaction": "gazi-passino" if self.params.default_interaction else "custom",
        }
        row.update({f.name: getattr(self.metrics, f.name) for f in fields(self.metrics)})
        row.update(self.params.scalars())
        return row
