"""The CasADi build of the polish's NLP by *shape*: splines, constraint slots per segment,
and the settings that enter the expressions (:mod:`planners.paths._ipopt_nlp` has the program,
its constraints within reach and the scene's data).

Every constraint is a slot: a point ``r_s(t)`` of segment ``s`` and
``g = w |r_s(t) - c|^2 - (1 - w) 2 c . r_s(t)``, with ``t, w, c`` parameters (a disk for
``w = 1``, a half-plane for ``w = 0``); start, goal, ``1/L`` and ``eps`` are parameters too.
So the IPOPT solvers of a shape serve every scene: built once per process (an LRU cache)
in 0.08-0.2 s. Measured and not done: CasADi's serialized solvers (4-20 MB of text at 8-64
slots per segment) loaded no faster than they build, so there is no disk cache; IPOPT's
``mu_strategy=adaptive``, ``limited-memory`` Hessians, ``spral``, smaller ``mu_init`` or
warm-start pushes took as long or longer; MUMPS without its own scaling is faster (below).
Slots that pick their segment by a parameter (no padding per segment) took 1.7x longer per
iteration (dense Hessians) and longer to build; CasADi's ``sqpmethod`` with qpOASES solved in
2-5 ms where IPOPT took 12-24 ms, but stopped at higher objective values or at its
iteration limit.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from scenarios import HERMITE

from ._ipopt_guard import BASE_OPTIONS

__all__ = ["CAPACITIES", "NLPShape", "build_seconds", "capacity_for", "nlp_shape"]

_SPEED_EPS = 1e-6  # sqrt(|r'|^2 + eps) with eps = (_SPEED_EPS * L / S)^2
#: Constraint slots per segment an NLP shape may have: a solve uses the smallest that holds
#: its constraints (beyond the last, the next power of two).
CAPACITIES = (8, 16, 24, 32, 40, 48, 56, 64, 80, 96, 120, 152, 192, 240, 304, 384, 480, 608, 768)
_HEAD = 6  # parameters: start (2), goal (2), 1/L, eps
_SLOT = 4  # parameters per slot: t, w, c (2)
_BUILD_SECONDS = [0.0]  # time spent building or loading shapes in this process


def capacity_for(n: int) -> int:
    """The smallest shape capacity that holds ``n`` slots in a segment."""
    for c in CAPACITIES:
        if n <= c:
            return c
    return 1 << (int(n) - 1).bit_length()


@dataclass(frozen=True, eq=False)
class NLPShape:
    """The IPOPT solvers of one NLP shape (splines, slots per segment, settings).

    Attributes
    ----------
    solver, warm_solver : casadi.Function
        ``nlpsol`` for a first solve and for warm-started re-solves (given the last
        multipliers: small barrier parameter and bound pushes).
    evaluate : casadi.Function
        ``(x, p) -> (f, length, g)``.
    capacity : int
        Slots per segment; constraint ``s * capacity + j`` is slot ``j`` of segment ``s``.
    build_time_s : float
        Seconds the build took.
    """

    solver: Any
    warm_solver: Any
    evaluate: Any
    capacity: int
    build_time_s: float


def coefficients(S: int) -> np.ndarray:
    """Rows ``[P0, P1, P0', P1']`` of every segment, then its power coefficients."""
    sel = np.zeros((4 * S, 2 * (S + 1)))
    i = np.arange(S)
    for row, col in enumerate((i, i + 1, S + 1 + i, S + 2 + i)):
        sel[4 * i + row, col] = 1.0
    return np.kron(np.eye(S), HERMITE) @ sel  # the power-form basis, shared with numpy


@functools.lru_cache(maxsize=64)
def nlp_shape(S: int, capacity: int, settings: Any) -> NLPShape:
    """The solvers of a shape, built once per process (an LRU cache of 64)."""
    t0 = time.perf_counter()
    functions = _build(S, capacity, settings)
    elapsed = time.perf_counter() - t0
    _BUILD_SECONDS[0] += elapsed
    return NLPShape(*functions, capacity=capacity, build_time_s=elapsed)


def build_seconds() -> float:
    """Seconds this process spent building or loading NLP shapes (to tell who paid)."""
    return _BUILD_SECONDS[0]


def _build(S: int, capacity: int, settings: Any) -> list[Any]:
    import casadi as ca

    x = ca.SX.sym("x", 4 * S)
    p = ca.SX.sym("p", _HEAD + _SLOT * S * capacity)
    knots = ca.reshape(x[: 2 * (S - 1)], 2, S - 1).T
    tangents = ca.reshape(x[2 * (S - 1) :], 2, S + 1).T
    Z = ca.vertcat(p[0:2].T, knots, p[2:4].T, tangents)
    C = ca.mtimes(ca.sparsify(ca.DM(coefficients(S))), Z)
    f, length = _objective(ca, C, S, p[4], p[5], settings)
    g = _slots(ca, C, p[_HEAD:], S, capacity)
    solver, warm = _solvers(ca, {"x": x, "p": p, "f": f, "g": g}, settings)
    return [solver, warm, ca.Function("evaluate", [x, p], [f, length, g])]


def _rows(ca: Any, S: int, seg: np.ndarray, t: np.ndarray, der: int) -> Any:
    """Sparse matrix mapping the power coefficients ``C`` (4S, 2) to the ``der``-th
    derivative at (segment, t) pairs."""
    B = np.zeros((len(seg), S, 4))
    for k in range(der, 4):
        B[np.arange(len(seg)), seg, k] = math.perm(k, der) * t ** (k - der)
    return ca.sparsify(ca.DM(B.reshape(len(seg), 4 * S)))


def _objective(ca: Any, C: Any, S: int, inv_L: Any, eps: Any, settings: Any):
    """Gauss-Legendre length plus the optional smoothness term; returns (f, length)."""
    gx, gw = np.polynomial.legendre.leggauss(settings.length_nodes)
    gx, gw = (gx + 1.0) / 2.0, np.tile(gw / 2.0, S)
    qseg, qt = np.repeat(np.arange(S), gx.size), np.tile(gx, S)
    V = ca.mtimes(_rows(ca, S, qseg, qt, 1), C)
    length = ca.dot(ca.DM(gw), ca.sqrt(ca.sum2(V * V) + eps))
    f = length
    if settings.smoothness > 0:
        # S * integral |r'|^2 dt / L >= length^2 / L, with equality at constant speed:
        # a convex quadratic that fixes the parametrisation.
        f = f + settings.smoothness * S * inv_L * ca.dot(ca.DM(gw), ca.sum2(V * V))
    return f, length


def _slots(ca: Any, C: Any, q: Any, S: int, capacity: int) -> Any:
    """The slot constraints, segment-major: ``w |r - c|^2 - (1 - w) 2 c . r`` at the point
    ``r = r_s(t)`` of each slot, ``(t, w, c)`` its parameters."""
    Q = ca.reshape(q, _SLOT, S * capacity).T
    rows = []
    for s in range(S):
        block = Q[s * capacity : (s + 1) * capacity, :]
        t, w, c = block[:, 0], block[:, 1], block[:, 2:4]
        T = ca.horzcat(ca.DM.ones(capacity, 1), t, t * t, t * t * t)
        r = ca.mtimes(T, C[4 * s : 4 * s + 4, :])
        e = r - c
        rows.append(w * ca.sum2(e * e) - (1 - w) * 2 * ca.sum2(c * r))
    return ca.vertcat(*rows)


def _solvers(ca: Any, nlp: dict[str, Any], settings: Any) -> tuple[Any, Any]:
    """The IPOPT instances for a first solve and for warm-started re-solves."""
    opts = BASE_OPTIONS | {
        "ipopt.max_iter": settings.max_iter,
        "ipopt.tol": settings.tol,
        "ipopt.constr_viol_tol": 1e-10,
        "ipopt.acceptable_iter": 0,  # no "solved to acceptable level": converge or fail
        # MUMPS's own scaling of the KKT system costs more than it saves on these small,
        # well-scaled systems: 12-22 % less time, the same iterates (bench_polish_speed.py).
        "ipopt.mumps_permuting_scaling": 0,
        "ipopt.mumps_scaling": 0,
    }
    opts |= {f"ipopt.{k}": v for k, v in settings.ipopt_options}
    solver = ca.nlpsol("refine", "ipopt", nlp, opts)
    # Re-solves start from the last primal-dual solution, near the optimum: a small barrier
    # parameter and small pushes off the bounds keep IPOPT there (1e-5 and 1e-8 took 16 %
    # fewer iterations than 1e-6 and 1e-9 on cluttered's fixed starts, to the same paths).
    push = 1e-8
    warm_opts = opts | {
        "ipopt.warm_start_init_point": "yes",
        "ipopt.mu_init": 1e-5,
        "ipopt.warm_start_bound_push": push,
        "ipopt.warm_start_bound_frac": push,
        "ipopt.warm_start_slack_bound_push": push,
        "ipopt.warm_start_slack_bound_frac": push,
        "ipopt.warm_start_mult_bound_push": push,
    }
    return solver, ca.nlpsol("refine_warm", "ipopt", nlp, warm_opts)
