"""The largest time step each integrator takes stably under the closed-loop PD controller.

Every mode below is a damped oscillator of one coordinate, ``m e'' = -k e - c e'`` with
``c = k_d + b``, whose closed-loop matrix ``[[0, 1], [-k / m, -c / m]]`` has the
eigenvalues ``lambda = (-c +- sqrt(c^2 - 4 k m)) / (2 m)``:

- the **centre** of the swarm, ``k = k_p``: exactly linear whatever the interaction
  (the interaction forces cancel in the sum);
- the **formation** about the centre, ``k = k_p + a M`` for ``M >= 2`` robots: the
  constant attraction ``g_a = a`` of the default interaction adds ``a M`` to every mode
  of the formation (the Laplacian of the complete graph), also exactly linear;
- the **stiffest pair**: two robots at the spacing where the repulsion
  ``b_r exp(-y^2 / c)`` is stiffest (its radial stiffness ``b_r e^{-s} (2 s - 1)``,
  ``s = y^2 / c``, peaks at ``s = 3/2`` with ``2 b_r e^{-3/2}``); their relative
  coordinate feels twice a pair force, ``k = k_p + a M + 4 b_r e^{-3/2}``. This is a
  linearisation, not a bound over every layout; beyond it the integration error spoils
  the safety figures (measured: six robots with RK4 keep a minimum spacing of 0.17 up to
  the limit, 0.02-0.1 above it) before the state blows up.

A step ``h`` is stable for a mode when every eigenvalue's ``h lambda`` lies in the
integrator's stability region:

- ``"rk4"``: ``|R(h lambda)| <= 1`` with ``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24``; the
  limit along each eigenvalue's ray is found by a scan and bisection (``h |lambda| <=
  2.785`` on the real axis, ``2 sqrt 2`` on the imaginary one);
- ``"euler"`` (the semi-implicit Euler of :func:`._integrate.euler_steps`: ``v`` first,
  then ``x`` with the new ``v``): its step matrix ``[[1 - h^2 w^2, h (1 - h g)],
  [-h w^2, 1 - h g]]`` (``w^2 = k / m``, ``g = c / m``) has determinant ``1 - h g`` and
  trace ``2 - h g - h^2 w^2``; both eigenvalues lie in the unit disc (Jury) if and only if
  ``h^2 w^2 + 2 g h <= 4``, that is ``h <= 4 / (g + sqrt(g^2 + 4 w^2))`` (``2 / w``
  undamped, ``2 / g`` without stiffness).

With custom magnitudes (``g_a``, ``g_r`` callables) only the centre mode is known.
"""

from __future__ import annotations

import cmath
import functools
import math

from ..validation import InputError
from ._model import TrackingParams

__all__ = ["check_step", "stable_dt", "step_modes"]

#: ``|z|`` beyond which RK4 is unstable in every direction (its region lies within 2.96).
_RK4_REACH = 3.2


def step_modes(p: TrackingParams, robots: int) -> dict[str, float]:
    """The stiffness ``k`` of each mode of the module docstring, by name."""
    modes = {"centre": p.k_p}
    if robots >= 2 and p.default_interaction:
        formation = p.k_p + p.a * robots
        modes["formation"] = formation
        modes["stiffest pair"] = formation + 4.0 * p.b_r * math.exp(-1.5)
    return modes


def _eigenvalues(k: float, c: float, m: float) -> tuple[complex, complex]:
    root = cmath.sqrt(complex(c * c - 4.0 * k * m))
    return (-c + root) / (2.0 * m), (-c - root) / (2.0 * m)


def _rk4_gain(z: complex) -> float:
    return abs(1 + z * (1 + z * (0.5 + z * (1 / 6 + z / 24))))


@functools.lru_cache(maxsize=256)  # a pure scan, asked again before every flight
def _rk4_limit(lam: complex) -> float:
    """Largest ``h`` with ``|R(h' lam)| <= 1`` for every ``h'`` in ``(0, h]``."""
    size = abs(lam)
    if size == 0.0:
        return math.inf
    unit = lam / size
    steps = 4096
    prev = 0.0
    for i in range(1, steps + 1):
        r = _RK4_REACH * i / steps
        if _rk4_gain(r * unit) > 1.0 + 1e-12:
            lo, hi = prev, r
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if _rk4_gain(mid * unit) <= 1.0 + 1e-12 else (lo, mid)
            return lo / size
        prev = r
    return _RK4_REACH / size  # not reached: the region is bounded


def _euler_limit(k: float, c: float, m: float) -> float:
    g, w2 = c / m, k / m
    denominator = g + math.sqrt(g * g + 4.0 * w2)
    return math.inf if denominator == 0.0 else 4.0 / denominator


def stable_dt(
    params: TrackingParams | None = None, robots: int = 6, method: str = "rk4"
) -> tuple[float, str]:
    """The largest stable time step of ``method`` for ``robots`` robots, and its mode.

    Parameters
    ----------
    params : TrackingParams, optional
        Model and gains (defaults if omitted).
    robots : int
        Number of robots ``M``.
    method : {"rk4", "euler"}
        The integrator of :func:`simulate`.

    Returns
    -------
    (float, str)
        The limit (``inf`` without stiffness or damping) and the name of the mode that
        sets it (see the module docstring).

    >>> round(stable_dt(TrackingParams(), robots=1, method="rk4")[0], 4)  # 2.7853 / 3
    0.9284
    >>> round(stable_dt(TrackingParams(), robots=1, method="euler")[0], 4)  # 4 / (6 + 6 sqrt 2)
    0.2761
    """
    p = TrackingParams() if params is None else params
    c, m = p.k_d + p.b, p.mass
    best, which = math.inf, "centre"
    for name, k in step_modes(p, robots).items():
        if method == "euler":
            limit = _euler_limit(k, c, m)
        else:
            limit = min(_rk4_limit(lam) for lam in _eigenvalues(k, c, m))
        if limit < best:
            best, which = limit, name
    return best, which


def check_step(
    dt: float, params: TrackingParams, robots: int, method: str, where: str = "simulate"
) -> None:
    """Refuse a step outside the stability region of ``method`` (one line)."""
    limit, mode = stable_dt(params, robots, method)
    if not dt <= limit:
        raise InputError(
            f"{where}: dt {dt:g} is beyond the stability limit {limit:.4g} of {method} for "
            f"this controller ({mode} mode of {robots} robots: k_p {params.k_p:g}, k_d "
            f"{params.k_d:g}, mass {params.mass:g}); the flight would diverge: use "
            f"dt <= {limit:.4g}"
        )
