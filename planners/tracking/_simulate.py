"""Simulation runs: the start layout, input and size checks, and :func:`simulate`."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..validation import InputError
from ._integrate import block_size, euler_steps, make_layouts_rhs, make_rhs, rk4_steps
from ._metrics import TrackingMetrics, TrackingResult, obstacles, tracking_metrics
from ._model import TrackingParams
from ._reference import PathReference, Reference, sample_reference
from ._stability import check_step

__all__ = [
    "MAX_ROBOTS",
    "MAX_STEPS",
    "MAX_TRAJECTORY_BYTES",
    "METHODS",
    "fit_spawn",
    "simulate",
    "spawn_disc",
]

#: Integrators accepted by :func:`simulate`.
METHODS = ("rk4", "euler")

#: Limits on a run. Each step costs ``O(M^2)`` (pairwise forces, computed in blocks of
#: bounded memory), and every state is stored: positions and velocities, ``32 M`` bytes
#: a sample, at most :data:`MAX_TRAJECTORY_BYTES` in all (2000 robots: 33 553 steps).
MAX_STEPS = 1_000_000
MAX_ROBOTS = 2000
MAX_TRAJECTORY_BYTES = 2 * 2**30

#: Bytes of the buffer through which the states of a run pass into its trajectory.
_BUFFER_BYTES = 8 * 2**20


def _n_steps(t_end: float, dt: float) -> int:
    """Steps to the first multiple of ``dt`` not before ``t_end`` (rounding forgiven)."""
    q = t_end / dt
    return int(round(q)) if abs(q - round(q)) < 1e-9 * max(1.0, q) else math.ceil(q)


def spawn_disc(robots: int, radius: float, rng: np.random.Generator) -> np.ndarray:
    """Initial offsets of ``robots`` robots spread over a disc, shape ``(robots, 2)``.

    A sunflower (Vogel spiral) layout: robot ``k`` sits at radius
    ``radius * sqrt((k + 1/2) / M)`` and angle ``k * golden_angle + theta``, with
    ``theta ~ U(0, 2 pi)`` one random rotation, and then moves by a uniform random
    offset in a disc of radius ``0.25 * radius / sqrt(M)``. Unlike independent uniform
    draws, no two robots start close together (neighbours are about
    ``1.6 * radius / sqrt(M)`` apart, every pair at least about ``radius / sqrt(M)``).
    Draws the rotation, then ``M`` jitter angles, then ``M`` jitter radii from ``rng``.
    """
    k = np.arange(robots)
    golden = np.pi * (3.0 - math.sqrt(5.0))
    angle = k * golden + 2 * np.pi * rng.random()
    rho = radius * np.sqrt((k + 0.5) / robots)
    jitter_angle = 2 * np.pi * rng.random(robots)
    jitter = 0.25 * radius / math.sqrt(robots) * np.sqrt(rng.random(robots))
    return np.stack([rho * np.cos(angle), rho * np.sin(angle)], axis=1) + np.stack(
        [jitter * np.cos(jitter_angle), jitter * np.sin(jitter_angle)], axis=1
    )


def fit_spawn(
    start: np.ndarray, offsets: np.ndarray, lower: Any, upper: Any, body: float
) -> np.ndarray:
    """The spawn ``start + s * offsets`` with the largest ``s <= 1`` that keeps every body
    (radius ``body``) inside the map ``[lower, upper]``: the layout shrinks towards the
    start instead of leaving the map. Unchanged if the start itself has no room for a body."""
    room_lo = start - np.asarray(lower, dtype=float) - body  # (2,)
    room_hi = np.asarray(upper, dtype=float) - body - start
    if np.any(room_lo <= 0) or np.any(room_hi <= 0):
        return start + offsets
    with np.errstate(divide="ignore"):
        need = np.where(offsets < 0, room_lo / -offsets, room_hi / np.abs(offsets))
    return start + min(1.0, float(need.min()) * (1 - 1e-9)) * offsets  # a hair inside


def _initial_state(
    start: np.ndarray,
    robots: int | None,
    rng: Any,
    x0: Any,
    v0: Any,
    p: TrackingParams,
    bounds: Any,
) -> tuple[np.ndarray, np.ndarray, int | None]:
    """Initial positions and velocities ``(M, 2)``, and the integer seed if ``rng`` is one."""
    seed = int(rng) if isinstance(rng, int | np.integer) else None
    if x0 is None:
        M = 6 if robots is None else int(robots)
        if M < 1:
            raise InputError(f"simulate: robots must be >= 1, got {robots}")
        _check_robots(M)
        offsets = spawn_disc(M, p.spawn_radius, np.random.default_rng(rng))
        if bounds is None:
            X = start + offsets
        else:
            X = fit_spawn(start, offsets, *bounds, p.robot_radius)
    else:
        X = np.array(x0, dtype=float)
        if X.ndim != 2 or X.shape[1] != 2 or len(X) < 1:
            raise InputError(f"simulate: x0 must have shape (M, 2), got {X.shape}")
        M = len(X)
        if robots is not None and int(robots) != M:
            raise InputError(f"simulate: robots={robots} but x0 has {M} rows")
        _check_robots(M)
        seed = None
    V = np.zeros((M, 2)) if v0 is None else np.array(v0, dtype=float)
    if V.shape != (M, 2):
        raise InputError(f"simulate: v0 must have shape ({M}, 2), got {V.shape}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(V))):
        raise InputError("simulate: x0 and v0 must be finite")
    return X, V, seed


def _check_robots(M: int) -> None:
    if M > MAX_ROBOTS:
        raise InputError(f"simulate: at most {MAX_ROBOTS} robots (pairwise forces), got {M}")


def _check_size(n: int, M: int, t_end: float, dt: float) -> None:
    """The run has 1 to :data:`MAX_STEPS` steps and its trajectory fits in memory."""
    if n == 0:
        raise InputError(
            f"simulate: 0 steps (t_end {t_end:g} / dt {dt:g}): nothing would be flown; "
            "give a t_end > 0"
        )
    if n > MAX_STEPS:
        raise InputError(
            f"simulate: {n} steps (t_end {t_end:g} / dt {dt:g}) exceed {MAX_STEPS}; "
            "raise the speed or dt"
        )
    need = (n + 1) * M * 4 * 8  # positions and velocities, float64
    if need > MAX_TRAJECTORY_BYTES:
        raise InputError(
            f"simulate: the trajectory ({n + 1} samples x {M} robots, positions and "
            f"velocities) needs {need / 2**30:.3g} GiB, over the "
            f"{MAX_TRAJECTORY_BYTES / 2**30:g} GiB limit; use fewer robots, a shorter "
            "t_end or a larger dt"
        )


def _settings(
    reference: Reference, dt: Any, method: str, t_end: Any, p: TrackingParams
) -> tuple[float, float, float]:
    """Checked ``(dt, t_end, duration)``."""
    if method not in METHODS:
        raise InputError(f"simulate: method must be one of {METHODS}, got {method!r}")
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"simulate: dt must be positive and finite, got {dt}")
    duration = float(reference.duration)
    t_end = duration + p.settle_time if t_end is None else float(t_end)
    if not (math.isfinite(t_end) and t_end >= 0):
        raise InputError(f"simulate: t_end must be finite and >= 0, got {t_end}")
    if not t_end / dt <= MAX_STEPS + 1:  # before counting them (a subnormal dt: infinity)
        raise InputError(
            f"simulate: {t_end / dt:.3g} steps (t_end {t_end:g} / dt {dt:g}) exceed "
            f"{MAX_STEPS}; raise the speed or dt"
        )
    return dt, t_end, duration


def _forcing(
    reference: Reference, p: TrackingParams, method: str, dt: float, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """Reference positions at ``t_k`` and the forcing ``(0, 0, k_p x_d + k_d v_d) / m``.

    The reference is sampled once, at every time a stage needs: ``t_k``, and for RK4 the
    midpoints ``t_k + dt/2`` too (rows ``2k`` and ``2k+1`` of the half-step grid). The
    forcing has shape ``(stages, 4, 1)``.
    """
    stage_t = 0.5 * dt * np.arange(2 * n + 1) if method == "rk4" else dt * np.arange(n + 1)
    xd, vd = sample_reference(reference, stage_t)
    F = np.zeros((len(stage_t), 4, 1))
    F[:, 2:, 0] = (p.k_p * xd + p.k_d * vd) / p.mass
    return (xd[::2] if method == "rk4" else xd), F


def _integrate(
    p: TrackingParams,
    X0: np.ndarray,
    V0: np.ndarray,
    F: np.ndarray,
    dt: float,
    n: int,
    method: str,
    layouts: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities ``(n + 1, M, 2)`` of ``n`` steps from ``(X0, V0)``
    (``layouts`` independent swarms side by side: :func:`make_layouts_rhs`).

    The coordinate-major states pass through a buffer of :data:`_BUFFER_BYTES`, a window
    of steps at a time, into the robot-major trajectory.
    """
    M = len(X0)
    positions, velocities = np.empty((n + 1, M, 2)), np.empty((n + 1, M, 2))
    positions[0], velocities[0] = X0, V0
    rhs = make_rhs(p, block_size(M)) if layouts == 1 else make_layouts_rhs(p, layouts)
    window = max(1, min(n, _BUFFER_BYTES // (32 * M)))
    buffer = np.empty((window, 4, M))
    S = np.concatenate([X0.T, V0.T])
    for k0 in range(0, n, window):
        k1 = min(k0 + window, n)
        out = buffer[: k1 - k0]
        # A diverging run overflows; that is detected once per window.
        with np.errstate(over="ignore", under="ignore", invalid="ignore"):
            if method == "rk4":
                S = rk4_steps(rhs, S, F[2 * k0 : 2 * k1 + 1], dt, out)
            else:
                S = euler_steps(rhs, S, F[k0:k1], dt, out)
        if not np.isfinite(out).all():
            raise InputError(f"simulate: the state diverged (dt = {dt} too large for the gains?)")
        positions[k0 + 1 : k1 + 1] = out[:, :2].transpose(0, 2, 1)
        velocities[k0 + 1 : k1 + 1] = out[:, 2:].transpose(0, 2, 1)
    return positions, velocities


def _default_bound(ref: np.ndarray, X0: np.ndarray, C: np.ndarray, r: np.ndarray) -> float:
    """Twice the diagonal of the box holding the reference, the start and the obstacles
    (at least 1): errors a flight that stays where it is flown cannot reach."""
    points = np.concatenate([ref, X0, C - r[:, None], C + r[:, None]])
    diagonal = float(np.hypot(*(points.max(axis=0) - points.min(axis=0))))
    return 2.0 * max(diagonal, 1.0)


def _error_bound(bound: Any) -> float | None:
    if bound is None:
        return None
    value = float(bound)
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"simulate: error_bound must be positive and finite, got {bound!r}")
    return value


def _evaluate(
    positions: np.ndarray,
    ref: np.ndarray,
    goal: np.ndarray,
    times: np.ndarray,
    C: np.ndarray,
    r: np.ndarray,
    p: TrackingParams,
    bound: float,
    **safety: Any,
) -> TrackingMetrics:
    """The metrics of a trajectory, with the thresholds and body radius of ``p``."""
    return tracking_metrics(
        positions,
        ref,
        goal,
        times=times,
        centers=C,
        radii=r,
        goal_tol=p.goal_tol,
        min_separation=p.min_separation,
        robot_radius=p.robot_radius,
        error_bound=bound,
        **safety,
    )


def _bounds(bounds: Any) -> tuple[np.ndarray, np.ndarray] | None:
    if bounds is None:
        return None
    lo, hi = (np.asarray(b, dtype=float).reshape(-1) for b in bounds)
    if lo.shape != (2,) or hi.shape != (2,) or not np.all(hi > lo):  # NaN fails too
        raise InputError(f"simulate: bounds must be corners (lower, upper), got {bounds!r}")
    return lo, hi


def simulate(
    reference: Reference,
    *,
    robots: int | None = None,
    rng: int | np.random.Generator | None = None,
    x0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    dt: float = 0.02,
    method: str = "rk4",
    params: TrackingParams | None = None,
    t_end: float | None = None,
    centers: np.ndarray | None = None,
    radii: np.ndarray | float | None = None,
    error_bound: float | None = None,
    bounds: tuple[Any, Any] | None = None,
    required_clearance: float = 0.0,
) -> TrackingResult:
    """Simulate ``M`` robots tracking ``reference`` under PD control and interaction.

    Parameters
    ----------
    reference : Reference
        Centre trajectory, e.g. a :class:`PathReference`.
    robots : int, optional
        Number of robots (default 6, or the rows of ``x0``), at most :data:`MAX_ROBOTS`.
    rng : int or numpy.random.Generator, optional
        Seeds the initial positions when ``x0`` is not given: a jittered sunflower
        layout over a disc of radius ``params.spawn_radius`` around
        ``reference.position(0)`` (see :func:`spawn_disc`). Unused with ``x0``.
    x0, v0 : array_like, shape (M, 2), optional
        Initial positions and velocities (velocities default to zero: at rest).
    dt : float
        Time step (the paper's 0.02). It must lie within the stability region of
        ``method`` for the closed-loop controller (:func:`stable_dt`: about 0.35 for RK4
        and 0.18 for Euler with the default model and 6 robots).
    method : {"rk4", "euler"}
        Classical fourth-order Runge-Kutta, or semi-implicit (symplectic) Euler:
        ``v <- v + dt a(x, v, t)`` then ``x <- x + dt v`` with the new ``v``.
    params : TrackingParams, optional
        Model, gains and thresholds (defaults if omitted).
    t_end : float, optional
        Final time, default ``reference.duration + params.settle_time``. The run has
        ``ceil(t_end / dt)`` steps, so the last sample is the first multiple of ``dt``
        not before ``t_end``.
    centers, radii : array_like, optional
        Circular obstacles, shapes ``(O, 2)`` and ``(O,)`` (or a scalar radius), for
        the clearance metrics.
    error_bound : float, optional
        Centre error or swarm radius beyond which the flight is ``metrics.diverged`` (and
        not ``collision_free``). Default: twice the diagonal of the box holding the
        reference, the start and the obstacles, at least 2.
    bounds : (array_like, array_like), optional
        The map's lower and upper corners: the spawn layout is fitted inside it
        (:func:`fit_spawn`) and ``metrics.min_map_clearance`` measured.
    required_clearance : float, default 0
        The clearance every body must keep from the obstacles for ``metrics.safe``.

    The centre path of ``metrics.max_excursion`` is the polyline of a
    :class:`PathReference`, or else the reference's positions at the samples.

    Returns
    -------
    TrackingResult

    Raises
    ------
    InputError
        On a bad time step (one outside the integrator's stability region included),
        method, final time, initial state, obstacle set or reference output; a run of
        0 steps, or one too large (over :data:`MAX_STEPS`, :data:`MAX_ROBOTS` or
        :data:`MAX_TRAJECTORY_BYTES`), checked before any work; or a state that overflowed
        (a flight that only strays beyond ``error_bound`` is returned, ``diverged``).
    """
    p = TrackingParams() if params is None else params
    dt, t_end, duration = _settings(reference, dt, method, t_end, p)
    bound = _error_bound(error_bound)
    C, r = obstacles(centers, radii)
    start, _ = sample_reference(reference, np.zeros(1))
    box = _bounds(bounds)
    X0, V0, seed = _initial_state(start[0], robots, rng, x0, v0, p, box)
    check_step(dt, p, len(X0), method)
    n = _n_steps(t_end, dt)
    _check_size(n, len(X0), t_end, dt)
    ref, F = _forcing(reference, p, method, dt, n)
    positions, velocities = _integrate(p, X0, V0, F, dt, n, method)
    times = dt * np.arange(n + 1)
    goal = np.asarray(reference.position(duration), dtype=float).reshape(2)
    bound = _default_bound(ref, X0, C, r) if bound is None else bound
    path = reference.points if isinstance(reference, PathReference) else ref
    safety = {"bounds": box, "path": path, "required_clearance": required_clearance}
    metrics = _evaluate(positions, ref, goal, times, C, r, p, bound, **safety)
    return TrackingResult(
        times=times,
        positions=positions,
        velocities=velocities,
        centre=positions.mean(axis=1),
        reference=ref,
        metrics=metrics,
        method=method,
        dt=dt,
        params=p,
        seed=seed,
    )
