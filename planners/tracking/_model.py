"""Robot model and force kernels: parameters, interaction, PD control, accelerations.

The kernels take robots along axis -2 and the two coordinates along axis -1 (``X`` of
shape ``(M, 2)``). Pairwise differences are formed for a block of rows ``i`` at a time,
``(rows, M, 2)``, so that their temporaries stay within :data:`PAIR_BLOCK_BYTES`; a swarm
small enough for one block is computed exactly as in one piece.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from ..validation import InputError, integer

__all__ = [
    "PAIR_BLOCK_BYTES",
    "TrackingParams",
    "accelerations",
    "block_rows",
    "equilibrium_spacing",
    "interaction_forces",
    "pd_control",
]

#: A distance-dependent interaction magnitude, applied element-wise to an array.
Magnitude = Callable[[np.ndarray], np.ndarray | float]

#: Bytes the pairwise temporaries of one block of robots may take. A block is sized for
#: :data:`_FLOATS_PER_PAIR` float64 values per pair; with the default, up to 1182 robots
#: fit one block (2000 robots take three), and the measured peak of a step with 2000
#: robots is about 75 MB.
PAIR_BLOCK_BYTES = 128 * 2**20

#: Float64 temporaries per pair in a block (differences, squared distances, weights and
#: the intermediates of custom magnitudes), counted generously.
_FLOATS_PER_PAIR = 12

_CALLABLES = ("g_a", "g_r")


def block_rows(columns: int, per_row: int = 1) -> int:
    """Rows per block so that ``rows * per_row * columns`` pairs fit :data:`PAIR_BLOCK_BYTES`.

    ``columns`` is the number of partners of each row (usually ``M``), ``per_row`` any
    further factor (a batch of configurations, samples of a trajectory). At least 1.
    """
    pairs = PAIR_BLOCK_BYTES // (8 * _FLOATS_PER_PAIR)
    return max(1, pairs // max(1, columns * per_row))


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
        a ``D_safe`` of 0.6-1.0 around the path (see :func:`formation_margin`).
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
        ``robots_separated`` means the minimum gap between two robot bodies,
        ``min_pair_distance - 2 robot_radius``, exceeded this (for point robots, the
        minimum distance between centres).
    robot_radius : float
        Radius of each robot's disc-shaped body, >= 0. The dynamics are those of the
        centres whatever the radius; it enters the safety metrics (clearance to the
        obstacles and gaps between robots are measured from the body surfaces) and
        :func:`formation_margin`. The default 0 gives point robots.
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
    robot_radius: float = 0.0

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


def weights(r2: np.ndarray, p: TrackingParams) -> np.ndarray:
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


def _forces_block(Xi: np.ndarray, X: np.ndarray, p: TrackingParams) -> np.ndarray:
    """Interaction forces on the robots ``Xi (..., rows, 2)`` from all of ``X (..., M, 2)``."""
    d = Xi[..., :, None, :] - X[..., None, :, :]  # (..., rows, M, 2), d[i, j] = x_i - x_j
    w = weights(np.einsum("...k,...k->...", d, d), p)
    return -np.einsum("...ij,...ijk->...ik", w, d)


def interaction_forces(
    X: np.ndarray, params: TrackingParams | None = None, *, chunk: int | None = None
) -> np.ndarray:
    """Attraction/repulsion forces ``u_in`` on every robot.

    ``u_in_i = - sum_j [g_a(|x_i - x_j|) - g_r(|x_i - x_j|)] (x_i - x_j)``; the
    ``j = i`` term is zero because ``x_i - x_i = 0``.

    Parameters
    ----------
    X : ndarray, shape (..., M, 2)
        Robot positions.
    params : TrackingParams, optional
        Interaction magnitudes (defaults if omitted).
    chunk : int, optional
        Robots ``i`` per block of pairwise differences, >= 1. By default as many as
        :data:`PAIR_BLOCK_BYTES` allows for the batch (:func:`block_rows`), so memory
        stays bounded for any ``M``; with ``chunk >= M`` the sum is computed in one
        piece. Blocks change only the grouping of rows, so results agree to rounding.

    Returns
    -------
    ndarray, shape (..., M, 2)
        Forces; they sum to zero over the robots (up to rounding).
    """
    p = TrackingParams() if params is None else params
    X = np.asarray(X, dtype=float)
    M = X.shape[-2]
    if chunk is None:
        rows = block_rows(M, math.prod(X.shape[:-2]))
    else:
        rows = integer(chunk, "interaction_forces", "chunk", minimum=1)
    if rows >= M:
        return _forces_block(X, X, p)
    out = np.empty(X.shape)
    for lo in range(0, M, rows):  # blocks of robots, to bound the pairwise temporaries
        out[..., lo : lo + rows, :] = _forces_block(X[..., lo : lo + rows, :], X, p)
    return out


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
