"""The kernels of one swarm iteration, pure functions on whole arrays.

The velocity update, the two velocity limits (PSO's clamp, VPSO's random reset) and the
boundary handling, on arrays of any leading shape (``(n, d)`` particles, ``(R, n, d)``
for a batch of runs). Tests call them with injected random numbers; the solvers' hot loop
(:mod:`._pso`) calls them in place.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "BOUNDARY_MODES",
    "velocity_update",
    "clamp_velocity",
    "reset_velocity",
    "apply_bounds",
]

#: How positions that leave the box are handled (see :func:`apply_bounds`).
BOUNDARY_MODES = ("clip", "absorb", "reflect")


def velocity_update(
    X: np.ndarray,
    V: np.ndarray,
    P: np.ndarray,
    G: np.ndarray,
    *,
    w: float,
    c1: float,
    c2: float,
    r1: np.ndarray,
    r2: np.ndarray,
    out: np.ndarray | None = None,
    scratch: np.ndarray | None = None,
) -> np.ndarray:
    """The standard PSO velocity update (``docs/model.md``, section 1), before any limit.

    ``V' = w V + c1 r1 (P - X) + c2 r2 (G - X)``, element-wise.

    Parameters
    ----------
    X, V, P : ndarray, shape (..., n, d)
        Positions, velocities and personal bests.
    G : ndarray, shape (..., 1, d) or broadcastable
        The swarm's best position.
    w, c1, c2 : float
        Inertia weight and acceleration coefficients.
    r1, r2 : ndarray, shape (..., n, d)
        Uniform random numbers on [0, 1), fresh per particle and dimension.
    out, scratch : ndarray, shape (..., n, d), optional
        Write the result into ``out`` (which may be ``V``) using ``scratch`` as
        work space, without allocating: the solver's hot loop does this.
    """
    if out is None:
        return w * V + c1 * r1 * (P - X) + c2 * r2 * (G - X)
    s = np.empty_like(X) if scratch is None else scratch
    np.multiply(V, w, out=out)
    for coef, r, attractor in ((c1, r1, P), (c2, r2, G)):
        np.subtract(attractor, X, out=s)
        s *= r
        if coef != 1.0:  # the solver folds c1, c2 into its random blocks
            s *= coef
        out += s
    return out


def clamp_velocity(V: np.ndarray, vmax: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Standard PSO limit: components beyond ``+-vmax`` become exactly ``+-vmax``."""
    # maximum/minimum: np.clip with array bounds is several times slower.
    out = np.maximum(V, -vmax, out=out)
    return np.minimum(out, vmax, out=out)


def reset_velocity(
    V: np.ndarray,
    vmax: np.ndarray,
    u: np.ndarray,
    low: float = 0.25,
    high: float = 0.75,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """VPSO limit (``docs/model.md``, section 2): a random reset that keeps the sign.

    A component with ``|V| > vmax`` becomes ``sign(V) * (low + (high - low) u) * vmax``;
    every other component is unchanged. The default range [0.25, 0.75] is the
    reading ``(0.5 + R) / 2`` of the paper; ``low=0.5, high=1.0`` is the reading
    ``0.5 + R / 2``.

    Parameters
    ----------
    V : ndarray, shape (..., n, d)
        Velocities after :func:`velocity_update`.
    vmax : ndarray, shape (d,)
        Velocity limit per dimension.
    u : ndarray, shape (..., n, d)
        Uniform random numbers on [0, 1), fresh per component (only those of the
        reset components are used).
    low, high : float
        The range of the reset factor.
    out : ndarray, optional
        Where to write the result (may be ``V``).
    """
    return _reset_scaled(V, vmax, (low + (high - low) * u) * vmax, out)


def _reset_scaled(
    V: np.ndarray, vmax: np.ndarray, magnitude: np.ndarray, out: np.ndarray | None
) -> np.ndarray:
    """:func:`reset_velocity` given the reset magnitudes ``(low + (high - low) u) vmax``,
    which the solver computes once per block of iterations. Overwrites ``magnitude``."""
    over = np.abs(V) > vmax
    np.copysign(magnitude, V, out=magnitude)
    if out is None:
        return np.where(over, magnitude, V)
    if out is not V:
        np.copyto(out, V)
    np.copyto(out, magnitude, where=over)
    return out


def apply_bounds(
    X: np.ndarray, V: np.ndarray, lower: np.ndarray, upper: np.ndarray, mode: str
) -> tuple[np.ndarray, np.ndarray]:
    """Bring positions that left the box back into it (in place: ``X`` and ``V`` are
    overwritten and returned).

    Modes
    -----
    ``"reflect"`` (the solvers' default)
        The position is mirrored at the bound it crossed and that velocity
        component reversed (then clipped, for steps longer than the box).
    ``"absorb"``
        The position is clipped to the bound and the velocity component that crossed
        is set to zero.
    ``"clip"``
        The position is clipped to the nearest bound (in place); the velocity is
        kept. Cheapest, but a coordinate clipped to a bound where the personal and
        global bests also sit stays there: the only force left is the inertia, which
        points out again and is clipped again (measured: PSO on shifted 30-D Sphere ends
        near 2e3 with ``clip`` against 2e-3 with ``absorb`` or ``reflect``).
    """
    if mode != "clip":
        below, above = X < lower, X > upper
        out = below | above
        if out.any():  # most iterations have few or none: skip the masked work then
            if mode == "absorb":
                V[out] = 0.0
            else:  # mirror at the bound crossed, reverse that velocity component
                np.subtract(2 * lower, X, out=X, where=below)
                np.subtract(2 * upper, X, out=X, where=above)
                np.negative(V, out=V, where=out)
    np.maximum(X, lower, out=X)  # clip (reflect: steps longer than the box)
    return np.minimum(X, upper, out=X), V
