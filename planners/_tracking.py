"""Tracking of a planned centre path by a swarm of point-mass robots (NOTES.md section 5).

Model, for ``M`` robots in the plane::

    x_i' = v_i
    m v_i' = u_ext_i + u_in_i - b v_i
    u_in_i  = - sum_{j != i} [g_a(|x_i - x_j|) - g_r(|x_i - x_j|)] (x_i - x_j)
    u_ext_i = - k_p (x_i - x_d(t)) - k_d (v_i - x_d'(t))

with ``g_a(y) = a`` and ``g_r(y) = b_r exp(-y^2 / c)`` by default (Gazi and Passino,
2003). The interaction forces cancel in the sum, so the swarm centre obeys the linear
ODE ``m x'' + (k_d + b) x' + k_p x = k_p x_d + k_d x_d'`` exactly.

The reference ``x_d(t)`` is any object with ``duration``, ``position(t)`` and
``velocity(t)`` (:class:`Reference`); :class:`PathReference` moves along a dense
polyline (e.g. a sampled spline) at constant speed by arc length.

Array layout: the public kernels (:func:`interaction_forces`, :func:`pd_control`,
:func:`accelerations`) take robots along axis -2 and the two coordinates along axis -1,
``X`` of shape ``(M, 2)``, and form pairwise differences of shape ``(M, M, 2)``. The
integrator runs the same arithmetic coordinate-major, state ``(4, M)`` with rows
``x, y, v_x, v_y`` and differences ``(2, M, M)``: numpy broadcasting over a trailing
axis of length 2 costs about twice as much per call, and a step is only a dozen calls.
The tests check both layouts against each other and against a loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .validation import InputError

__all__ = [
    "METHODS",
    "PathReference",
    "Reference",
    "TrackingMetrics",
    "TrackingParams",
    "TrackingResult",
    "accelerations",
    "equilibrium_spacing",
    "interaction_forces",
    "pd_control",
    "simulate",
    "spawn_disc",
    "tracking_metrics",
]

#: Integrators accepted by :func:`simulate`.
METHODS = ("rk4", "euler")

#: A distance-dependent interaction magnitude, applied element-wise to an array.
Magnitude = Callable[[np.ndarray], np.ndarray | float]


# --------------------------------------------------------------------------- reference


@runtime_checkable
class Reference(Protocol):
    """A reference trajectory ``x_d(t)`` for the swarm centre.

    Attributes
    ----------
    duration : float
        Time at which the reference reaches its goal; the goal is ``position(duration)``.

    Notes
    -----
    ``position(t)`` and ``velocity(t)`` take ``t`` as a float or an array of any
    shape and return an array of shape ``t.shape + (2,)``. :func:`simulate` calls them
    once, on all the times it needs, before integrating.
    """

    duration: float

    def position(self, t: np.ndarray | float) -> np.ndarray: ...

    def velocity(self, t: np.ndarray | float) -> np.ndarray: ...


@dataclass(frozen=True, eq=False)
class PathReference:
    """Constant-speed motion along a polyline, parametrised by arc length.

    Build it with :meth:`from_points`. At time ``t`` the reference is at arc length
    ``s = speed * t`` along the polyline, linearly interpolated between vertices.

    Before ``t = 0`` it waits at the start at rest; from ``t = duration`` on it holds
    the goal with zero velocity. Its velocity is ``speed`` times the unit tangent of
    the current segment for ``0 <= t < duration`` (piecewise constant, so it jumps at
    the vertices and at both ends; a dense sampling of a smooth path keeps the jumps
    small, but the end jumps are of size ``speed``).

    Attributes
    ----------
    points : ndarray, shape (K, 2)
        Vertices, with consecutive duplicates removed (read-only).
    arc : ndarray, shape (K,)
        Cumulative arc length at each vertex, ``arc[0] = 0`` (read-only).
    speed : float
        Speed along the path, > 0.
    """

    points: np.ndarray
    arc: np.ndarray
    speed: float
    _unit: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        seg = np.diff(self.points, axis=0)
        lengths = np.diff(self.arc)
        unit = seg / lengths[:, None] if len(lengths) else np.zeros((0, 2))
        unit.setflags(write=False)
        object.__setattr__(self, "_unit", unit)

    @classmethod
    def from_points(
        cls,
        points: np.ndarray,
        *,
        speed: float | None = None,
        total_time: float | None = None,
    ) -> PathReference:
        """Build the reference from a dense polyline.

        Parameters
        ----------
        points : array_like, shape (K, 2)
            Vertices from start to goal, ``K >= 1``. Consecutive duplicates are
            dropped; a single point (or all points equal) gives a reference that holds
            that point, with ``duration = 0``.
        speed : float, optional
            Speed along the path, > 0.
        total_time : float, optional
            Time to traverse the path, > 0; sets ``speed = length / total_time``.
            Give exactly one of ``speed`` and ``total_time``.

        Raises
        ------
        InputError
            If ``points`` is not a finite ``(K, 2)`` array, or the speed or time is
            missing, doubled, or not a positive finite number.
        """
        P = np.array(points, dtype=float)
        if P.ndim != 2 or P.shape[1] != 2 or P.shape[0] < 1:
            raise InputError(f"PathReference: points must have shape (K, 2), got {P.shape}")
        if not np.all(np.isfinite(P)):
            raise InputError("PathReference: points must be finite")
        if (speed is None) == (total_time is None):
            raise InputError("PathReference: give exactly one of speed and total_time")
        seg_len = np.hypot(*np.diff(P, axis=0).T)
        P = P[np.concatenate(([True], seg_len > 0))]
        arc = np.concatenate(([0.0], np.cumsum(seg_len[seg_len > 0])))
        length = float(arc[-1])
        if speed is not None:
            value, name = float(speed), "speed"
        else:
            value, name = float(total_time), "total_time"
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"PathReference: {name} must be positive and finite, got {value}")
        if name == "total_time":
            # A path of zero length holds its point; any positive speed will do.
            value = length / value if length > 0 else 1.0
        P.setflags(write=False)
        arc.setflags(write=False)
        return cls(points=P, arc=arc, speed=value)

    @property
    def length(self) -> float:
        """Arc length of the polyline."""
        return float(self.arc[-1])

    @property
    def duration(self) -> float:
        """Time to reach the goal, ``length / speed``."""
        return self.length / self.speed

    def _segment(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        s = np.clip(t * self.speed, 0.0, self.length)
        idx = np.searchsorted(self.arc, s, side="right") - 1
        idx = np.clip(idx, 0, max(len(self.arc) - 2, 0))
        return t, s, idx

    def position(self, t: np.ndarray | float) -> np.ndarray:
        """Reference position, shape ``t.shape + (2,)``."""
        t, s, idx = self._segment(t)
        if len(self.arc) == 1:
            return np.broadcast_to(self.points[0], t.shape + (2,)).copy()
        return self.points[idx] + (s - self.arc[idx])[..., None] * self._unit[idx]

    def velocity(self, t: np.ndarray | float) -> np.ndarray:
        """Reference velocity, shape ``t.shape + (2,)``; zero before 0 and from ``duration``."""
        t, _, idx = self._segment(t)
        if len(self.arc) == 1:
            return np.zeros(t.shape + (2,))
        moving = (t >= 0.0) & (t < self.duration)
        return (self.speed * moving)[..., None] * self._unit[idx]


# --------------------------------------------------------------------------- parameters


_CALLABLES = ("g_a", "g_r")


@dataclass(frozen=True)
class TrackingParams:
    """Robot model, controller gains, initial layout and evaluation thresholds.

    Attributes
    ----------
    mass : float
        Robot mass ``m`` > 0.
    b : float
        Viscous damping ``b >= 0`` (the paper uses 0).
    k_p, k_d : float
        PD tracking gains, >= 0. The default pair makes the centre dynamics
        critically damped, ``k_d = 2 sqrt(k_p m)``, natural frequency 3 rad/s: the
        centre follows a constant-velocity reference with no steady error and lags a
        turn of radius ``R`` at speed ``v`` by about ``m v^2 / (k_p R)``.
    a, b_r, c : float
        Default interaction magnitudes ``g_a(y) = a`` (attraction) and
        ``g_r(y) = b_r exp(-y^2 / c)`` (repulsion), ``a, b_r >= 0``, ``c > 0``. Two
        free robots settle at :func:`equilibrium_spacing`, ``sqrt(c ln(b_r / a))``:
        0.40 with the defaults. Each robot is also pulled to the reference by ``k_p``,
        which packs a tracking swarm tighter. With the defaults, on an S-shaped path
        at speed 1 from the default start, 6 robots keep a minimum pairwise distance
        of about 0.17 (0.26 once the start transient is over) and a swarm radius
        below 0.31; 10 robots about 0.13 (0.14) and 0.36. The swarm then fits inside
        a ``D_safe`` of 0.6-1.0 around the path.
    g_a, g_r : callable, optional
        Custom magnitudes replacing the defaults (then ``a, b_r, c`` are unused).
        Each takes an array of distances ``y >= 0`` and returns an array of the same
        shape (or a scalar). They are evaluated at ``y = 0`` too (the diagonal, and
        robots at the same point); the weight there multiplies ``x_i - x_j = 0``, and a
        non-finite weight at ``y = 0`` (e.g. ``g(y) = 1 / y``) is replaced by 0, so
        coincident robots exert no force on each other and everything stays finite.
    spawn_radius : float
        Robots placed by :func:`simulate` start spread over a disc of this radius
        around the reference start, at rest (:func:`spawn_disc`).
    settle_time : float
        Default ``t_end`` of :func:`simulate` is ``reference.duration + settle_time``.
    goal_tol : float
        The goal is reached when the swarm centre is within ``goal_tol`` of it.
    min_separation : float
        ``robots_separated`` means the minimum pairwise distance exceeded this.
    """

    mass: float = 1.0
    b: float = 0.0
    k_p: float = 9.0
    k_d: float = 6.0
    a: float = 1.0
    b_r: float = 50.0
    c: float = 0.04
    g_a: Magnitude | None = None
    g_r: Magnitude | None = None
    spawn_radius: float = 0.3
    settle_time: float = 5.0
    goal_tol: float = 0.1
    min_separation: float = 0.05

    def __post_init__(self) -> None:
        positive = ("mass", "c", "settle_time", "goal_tol")
        for f in fields(self):
            if f.name in _CALLABLES:
                value = getattr(self, f.name)
                if value is not None and not callable(value):
                    raise InputError(f"TrackingParams: {f.name} must be callable, got {value!r}")
                continue
            value = float(getattr(self, f.name))
            ok = value > 0 if f.name in positive else value >= 0
            if not (math.isfinite(value) and ok):
                sign = "> 0" if f.name in positive else ">= 0"
                raise InputError(f"TrackingParams: {f.name} must be finite and {sign}, got {value}")

    @property
    def default_interaction(self) -> bool:
        """Whether the default magnitudes ``g_a = a``, ``g_r = b_r exp(-y^2/c)`` are used."""
        return self.g_a is None and self.g_r is None

    def scalars(self) -> dict[str, float]:
        """The numeric parameters as a flat dict (for tables)."""
        return {
            f.name: float(getattr(self, f.name)) for f in fields(self) if f.name not in _CALLABLES
        }


def equilibrium_spacing(params: TrackingParams | None = None) -> float:
    """Distance at which two free robots settle, ``sqrt(c ln(b_r / a))``.

    It is where attraction and repulsion balance, ``a = b_r exp(-y^2 / c)``, for the
    default magnitudes and with no tracking force (``k_p = 0``).

    Raises
    ------
    InputError
        If custom magnitudes are set, or ``b_r <= a`` (no positive spacing).
    """
    p = TrackingParams() if params is None else params
    if not p.default_interaction:
        raise InputError("equilibrium_spacing: only defined for the default g_a and g_r")
    if not (p.a > 0 and p.b_r > p.a):
        raise InputError(f"equilibrium_spacing: needs b_r > a > 0, got a={p.a}, b_r={p.b_r}")
    return math.sqrt(p.c * math.log(p.b_r / p.a))


# --------------------------------------------------------------------------- kernels


def _weights(r2: np.ndarray, p: TrackingParams) -> np.ndarray:
    """``g_a(y) - g_r(y)`` at squared distances ``r2``; 0 where ``y = 0`` is not finite."""
    if p.default_interaction:
        return p.a - p.b_r * np.exp(r2 * (-1.0 / p.c))
    y = np.sqrt(r2)
    g_a = (lambda _: p.a) if p.g_a is None else p.g_a
    g_r = (lambda y: p.b_r * np.exp(-(y * y) / p.c)) if p.g_r is None else p.g_r
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        w = np.asarray(g_a(y), dtype=float) - np.asarray(g_r(y), dtype=float)
    w = np.broadcast_to(w, r2.shape)
    return np.where((r2 > 0) | np.isfinite(w), w, 0.0)


def interaction_forces(X: np.ndarray, params: TrackingParams | None = None) -> np.ndarray:
    """Attraction/repulsion forces ``u_in`` on every robot.

    ``u_in_i = - sum_j [g_a(|x_i - x_j|) - g_r(|x_i - x_j|)] (x_i - x_j)``; the
    ``j = i`` term is zero because ``x_i - x_i = 0``.

    Parameters
    ----------
    X : ndarray, shape (..., M, 2)
        Robot positions.
    params : TrackingParams, optional
        Interaction magnitudes (defaults if omitted).

    Returns
    -------
    ndarray, shape (..., M, 2)
        Forces; they sum to zero over the robots (up to rounding).
    """
    p = TrackingParams() if params is None else params
    X = np.asarray(X, dtype=float)
    d = X[..., :, None, :] - X[..., None, :, :]  # (..., M, M, 2), d[i, j] = x_i - x_j
    w = _weights(np.einsum("...k,...k->...", d, d), p)
    return -np.einsum("...ij,...ijk->...ik", w, d)


def pd_control(
    X: np.ndarray,
    V: np.ndarray,
    x_d: np.ndarray,
    v_d: np.ndarray,
    *,
    k_p: float,
    k_d: float,
) -> np.ndarray:
    """PD tracking force ``u_ext_i = -k_p (x_i - x_d) - k_d (v_i - v_d)``.

    ``X, V`` have shape ``(..., M, 2)``; ``x_d, v_d`` shape ``(..., 2)`` (one
    reference point shared by every robot).
    """
    x_d = np.asarray(x_d, dtype=float)[..., None, :]
    v_d = np.asarray(v_d, dtype=float)[..., None, :]
    return -k_p * (np.asarray(X) - x_d) - k_d * (np.asarray(V) - v_d)


def accelerations(
    X: np.ndarray,
    V: np.ndarray,
    x_d: np.ndarray,
    v_d: np.ndarray,
    params: TrackingParams | None = None,
) -> np.ndarray:
    """Robot accelerations ``v_i' = (u_ext_i + u_in_i - b v_i) / m``, shape ``(..., M, 2)``."""
    p = TrackingParams() if params is None else params
    u_ext = pd_control(X, V, x_d, v_d, k_p=p.k_p, k_d=p.k_d)
    return (u_ext + interaction_forces(X, p) - p.b * np.asarray(V)) / p.mass


def _make_rhs(p: TrackingParams) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Time derivative of the coordinate-major state ``S (4, M)``, rows ``x, y, v_x, v_y``.

    ``rhs(S, F)`` takes the reference forcing ``F = (0, 0, k_p x_d + k_d v_d) / m`` as a
    ``(4, 1)`` column; the linear part (velocity, PD gains, damping) is one matmul.
    """
    m = p.mass
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2, 0] = A[3, 1] = -p.k_p / m
    A[2, 2] = A[3, 3] = -(p.k_d + p.b) / m
    if p.default_interaction:
        a_m, br_m, nc = p.a / m, p.b_r / m, -1.0 / p.c

        def rhs(S: np.ndarray, F: np.ndarray) -> np.ndarray:
            d = S[:2, :, None] - S[:2, None, :]  # (2, M, M), d[:, i, j] = x_i - x_j
            dx, dy = d
            r2 = dx * dx
            r2 += dy * dy
            w = np.exp(r2 * nc)
            w *= -br_m
            w += a_m
            D = A @ S
            D += F
            D[2:] -= np.einsum("ij,kij->ki", w, d)
            return D

    else:

        def rhs(S: np.ndarray, F: np.ndarray) -> np.ndarray:
            d = S[:2, :, None] - S[:2, None, :]
            w = _weights(np.einsum("kij,kij->ij", d, d), p) / m
            D = A @ S
            D += F
            D[2:] -= np.einsum("ij,kij->ki", w, d)
            return D

    return rhs


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class TrackingMetrics:
    """How well a swarm tracked its reference, and whether it stayed safe.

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
        Minimum distance between any two robots over the run (``inf`` for one robot).
    max_swarm_radius : float
        Maximum distance of a robot from the centre over the run.
    min_clearance : float
        Minimum over robots, obstacles and samples of distance minus obstacle radius
        (``inf`` without obstacles); negative means a robot was inside an obstacle.
    collision_free : bool
        ``min_clearance > 0``.
    robots_separated : bool
        ``min_pair_distance > min_separation``.
    """

    centre_rms_error: float
    centre_max_error: float
    final_goal_error: float
    goal_time: float
    reached_goal: bool
    min_pair_distance: float
    max_swarm_radius: float
    min_clearance: float
    collision_free: bool
    robots_separated: bool


# Samples per block in tracking_metrics: bounds the (block, pairs, 2) temporaries.
_METRIC_BLOCK = 4096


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
) -> TrackingMetrics:
    """Compute :class:`TrackingMetrics` from a trajectory.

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
    goal_tol, min_separation : float
        Thresholds, see :class:`TrackingParams`.

    Raises
    ------
    InputError
        On inconsistent shapes or negative radii.
    """
    P = np.asarray(positions, dtype=float)
    if P.ndim != 3 or P.shape[2] != 2 or P.shape[0] < 1 or P.shape[1] < 1:
        raise InputError(f"tracking_metrics: positions must have shape (N, M, 2), got {P.shape}")
    N, M = P.shape[:2]
    R = np.asarray(reference_positions, dtype=float)
    times = np.asarray(times, dtype=float)
    if R.shape != (N, 2) or times.shape != (N,):
        raise InputError(
            f"tracking_metrics: reference_positions must be ({N}, 2) and times ({N},), "
            f"got {R.shape} and {times.shape}"
        )
    C, r = _obstacles(centers, radii)
    centre = P.mean(axis=1)
    err = np.hypot(*(centre - R).T)
    to_goal = np.hypot(*(centre - np.asarray(goal, dtype=float)).T)
    inside = to_goal <= goal_tol
    goal_time = float(times[np.argmax(inside)]) if inside.any() else math.inf
    err_max = float(err.max())
    rms = err_max * math.sqrt(np.mean((err / err_max) ** 2)) if err_max > 0 else 0.0
    first, second = np.triu_indices(M, 1)
    min_pair = min_clear = math.inf
    max_radius = 0.0
    for lo in range(0, N, _METRIC_BLOCK):  # blocks of samples, to bound memory
        B = P[lo : lo + _METRIC_BLOCK]
        if M > 1:
            min_pair = min(min_pair, float(np.hypot(*(B[:, first] - B[:, second]).T).min()))
        rel = B - centre[lo : lo + _METRIC_BLOCK, None]
        max_radius = max(max_radius, float(np.hypot(*rel.T).max()))
        if len(r):
            gap = B[:, :, None, :] - C  # (block, M, O, 2)
            min_clear = min(min_clear, float((np.hypot(*gap.T).T - r).min()))
    return TrackingMetrics(
        centre_rms_error=rms,
        centre_max_error=err_max,
        final_goal_error=float(to_goal[-1]),
        goal_time=goal_time,
        reached_goal=math.isfinite(goal_time),
        min_pair_distance=min_pair,
        max_swarm_radius=max_radius,
        min_clearance=min_clear,
        collision_free=min_clear > 0,
        robots_separated=min_pair > min_separation,
    )


def _obstacles(centers: Any, radii: Any) -> tuple[np.ndarray, np.ndarray]:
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


# --------------------------------------------------------------------------- simulation

#: Limits that keep a run in memory: states are stored at every step, forces are pairwise.
MAX_STEPS = 1_000_000
MAX_ROBOTS = 2000


def _n_steps(t_end: float, dt: float) -> int:
    """Steps to the first multiple of ``dt`` not before ``t_end`` (rounding forgiven)."""
    q = t_end / dt
    return int(round(q)) if abs(q - round(q)) < 1e-9 * max(1.0, q) else math.ceil(q)


def _sample_reference(reference: Reference, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    xd = np.asarray(reference.position(t), dtype=float)
    vd = np.asarray(reference.velocity(t), dtype=float)
    for name, arr in (("position", xd), ("velocity", vd)):
        if arr.shape != t.shape + (2,):
            raise InputError(
                f"simulate: reference.{name}(t) must have shape {t.shape + (2,)}, got {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise InputError(f"simulate: reference.{name}(t) is not finite")
    return xd, vd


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


def _initial_state(
    start: np.ndarray, robots: int | None, rng: Any, x0: Any, v0: Any, spawn_radius: float
) -> tuple[np.ndarray, np.ndarray, int | None]:
    seed = int(rng) if isinstance(rng, int | np.integer) else None
    if x0 is None:
        M = 6 if robots is None else int(robots)
        if M < 1:
            raise InputError(f"simulate: robots must be >= 1, got {robots}")
        X = start + spawn_disc(M, spawn_radius, np.random.default_rng(rng))
    else:
        X = np.array(x0, dtype=float)
        if X.ndim != 2 or X.shape[1] != 2 or len(X) < 1:
            raise InputError(f"simulate: x0 must have shape (M, 2), got {X.shape}")
        M = len(X)
        if robots is not None and int(robots) != M:
            raise InputError(f"simulate: robots={robots} but x0 has {M} rows")
        seed = None
    V = np.zeros((M, 2)) if v0 is None else np.array(v0, dtype=float)
    if V.shape != (M, 2):
        raise InputError(f"simulate: v0 must have shape ({M}, 2), got {V.shape}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(V))):
        raise InputError("simulate: x0 and v0 must be finite")
    return X, V, seed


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
) -> TrackingResult:
    """Simulate ``M`` robots tracking ``reference`` under PD control and interaction.

    Parameters
    ----------
    reference : Reference
        Centre trajectory, e.g. a :class:`PathReference`.
    robots : int, optional
        Number of robots (default 6, or the rows of ``x0``).
    rng : int or numpy.random.Generator, optional
        Seeds the initial positions when ``x0`` is not given: a jittered sunflower
        layout over a disc of radius ``params.spawn_radius`` around
        ``reference.position(0)`` (see :func:`spawn_disc`). Unused with ``x0``.
    x0, v0 : array_like, shape (M, 2), optional
        Initial positions and velocities (velocities default to zero: at rest).
    dt : float
        Time step (the paper's 0.02).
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

    Returns
    -------
    TrackingResult

    Raises
    ------
    InputError
        On a bad time step, method, final time, initial state, obstacle set, a
        reference returning arrays of the wrong shape, or a run that diverged (a time
        step too large for the gains).
    """
    p = TrackingParams() if params is None else params
    if method not in METHODS:
        raise InputError(f"simulate: method must be one of {METHODS}, got {method!r}")
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"simulate: dt must be positive and finite, got {dt}")
    duration = float(reference.duration)
    t_end = duration + p.settle_time if t_end is None else float(t_end)
    if not (math.isfinite(t_end) and t_end >= 0):
        raise InputError(f"simulate: t_end must be finite and >= 0, got {t_end}")
    C, r = _obstacles(centers, radii)
    start, _ = _sample_reference(reference, np.zeros(1))
    X0, V0, seed = _initial_state(start[0], robots, rng, x0, v0, p.spawn_radius)
    M = len(X0)

    n = _n_steps(t_end, dt)
    if n > MAX_STEPS:
        raise InputError(
            f"simulate: {n} steps (t_end {t_end:g} / dt {dt:g}) exceed {MAX_STEPS}; "
            "raise the speed or dt"
        )
    if M > MAX_ROBOTS:
        raise InputError(f"simulate: at most {MAX_ROBOTS} robots (pairwise forces), got {M}")
    times = dt * np.arange(n + 1)
    # The reference is sampled once, at every time a stage needs: t_k, and for RK4 the
    # midpoints t_k + dt/2 too (rows 2k and 2k+1 of the half-step grid).
    stage_t = 0.5 * dt * np.arange(2 * n + 1) if method == "rk4" else times
    xd, vd = _sample_reference(reference, stage_t)
    F = np.zeros((len(stage_t), 4, 1))
    F[:, 2:, 0] = (p.k_p * xd + p.k_d * vd) / p.mass

    rhs = _make_rhs(p)
    states = np.empty((n + 1, 4, M))
    S = np.concatenate([X0.T, V0.T])
    states[0] = S
    # A diverging run overflows; that is detected once, after the loop.
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        if method == "rk4":
            half, sixth = 0.5 * dt, dt / 6.0
            for k in range(n):
                F0, F1, F2 = F[2 * k], F[2 * k + 1], F[2 * k + 2]
                k1 = rhs(S, F0)
                k2 = rhs(S + half * k1, F1)
                k3 = rhs(S + half * k2, F1)
                k4 = rhs(S + dt * k3, F2)
                k2 += k3
                k2 *= 2.0
                k2 += k1
                k2 += k4
                k2 *= sixth
                S = S + k2
                states[k + 1] = S
        else:
            S = S.copy()
            for k in range(n):
                D = rhs(S, F[k])
                S[2:] += dt * D[2:]
                S[:2] += dt * S[2:]
                states[k + 1] = S
    if not np.all(np.isfinite(states)):
        raise InputError(f"simulate: the state diverged (dt = {dt} too large for the gains?)")

    positions = np.ascontiguousarray(states[:, :2].transpose(0, 2, 1))
    velocities = np.ascontiguousarray(states[:, 2:].transpose(0, 2, 1))
    ref = xd[::2] if method == "rk4" else xd
    goal = np.asarray(reference.position(duration), dtype=float).reshape(2)
    metrics = tracking_metrics(
        positions,
        ref,
        goal,
        times=times,
        centers=C,
        radii=r,
        goal_tol=p.goal_tol,
        min_separation=p.min_separation,
    )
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
