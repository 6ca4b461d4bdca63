"""The integrators' hot path: the coordinate-major derivative and the RK4 and Euler steps.

The integrator runs the arithmetic of :mod:`._model` coordinate-major, state ``(4, M)``
with rows ``x, y, v_x, v_y`` and pairwise differences ``(2, rows, M)``: numpy
broadcasting over a trailing axis of length 2 costs about twice as much per call, and
a step is only a dozen calls. Pairs are formed for a block of rows at a time
(:func:`._model.block_rows`); a swarm that fits one block is computed in one piece.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ._model import TrackingParams, block_rows, weights

__all__ = ["Rhs", "block_size", "euler_steps", "make_layouts_rhs", "make_rhs", "rk4_steps"]

#: ``rhs(S, F)``: time derivative of the state ``S (4, M)`` under the forcing ``F (4, 1)``.
Rhs = Callable[[np.ndarray, np.ndarray], np.ndarray]


def block_size(robots: int) -> int | None:
    """Rows per block of the integrator's pairwise forces, ``None`` if all fit one block."""
    rows = block_rows(robots)
    return None if rows >= robots else rows


def _linear_part(p: TrackingParams) -> np.ndarray:
    """The matrix ``A`` of velocity, PD gains and damping: ``S' = A S + F + interaction``."""
    m = p.mass
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2, 0] = A[3, 1] = -p.k_p / m
    A[2, 2] = A[3, 3] = -(p.k_d + p.b) / m
    return A


def _pull_kernel(p: TrackingParams) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """``pull(Xi, X)``: ``sum_j w_ij (x_i - x_j) / m`` for the rows ``Xi (2, rows)``.

    The interaction acceleration of those rows is minus this; ``X (2, M)`` holds all
    positions.
    """
    if p.default_interaction:
        a_m, br_m, nc = p.a / p.mass, p.b_r / p.mass, -1.0 / p.c

        def pull(Xi: np.ndarray, X: np.ndarray) -> np.ndarray:
            d = Xi[:, :, None] - X[:, None, :]  # (2, rows, M), d[:, i, j] = x_i - x_j
            return np.einsum("ij,kij->ki", _default_weights(d, a_m, br_m, nc), d)

    else:

        def pull(Xi: np.ndarray, X: np.ndarray) -> np.ndarray:
            d = Xi[:, :, None] - X[:, None, :]
            w = weights(np.einsum("kij,kij->ij", d, d), p) / p.mass
            return np.einsum("ij,kij->ki", w, d)

    return pull


def make_layouts_rhs(p: TrackingParams, layouts: int) -> Rhs:
    """:func:`make_rhs` for ``layouts`` independent swarms of ``M`` robots side by side,
    state ``(4, layouts * M)`` (swarm ``l`` in columns ``l M`` to ``(l + 1) M``): each robot
    interacts with its own swarm only, so each swarm moves as it would alone (to rounding)
    and a step costs about as many numpy calls as one swarm's. Default interaction only."""
    if not p.default_interaction:
        raise ValueError("make_layouts_rhs: the default interaction only")
    A = _linear_part(p)
    a_m, br_m, nc = p.a / p.mass, p.b_r / p.mass, -1.0 / p.c

    def rhs(S: np.ndarray, F: np.ndarray) -> np.ndarray:
        X = S[:2].reshape(2, layouts, -1)
        d = X[:, :, :, None] - X[:, :, None, :]  # (2, L, M, M), d[:, l, i, j] = x_i - x_j
        w = _default_weights(d, a_m, br_m, nc)
        D = A @ S
        D += F
        D[2:] -= np.einsum("lij,klij->kli", w, d).reshape(2, -1)
        return D

    return rhs


def _default_weights(d: np.ndarray, a_m: float, br_m: float, nc: float) -> np.ndarray:
    """The default kernel's pair weights ``a/m - (b_r/m) exp(-|d|^2 / c)`` of the offsets
    ``d (2, ...)``, in place where it can (what every default-kernel path shares)."""
    dx, dy = d
    r2 = dx * dx
    r2 += dy * dy
    w = np.exp(r2 * nc)
    w *= -br_m
    w += a_m
    return w


def make_rhs(p: TrackingParams, chunk: int | None = None) -> Rhs:
    """Time derivative of the coordinate-major state ``S (4, M)``, rows ``x, y, v_x, v_y``.

    ``rhs(S, F)`` takes the reference forcing ``F = (0, 0, k_p x_d + k_d v_d) / m`` as a
    ``(4, 1)`` column; the linear part (velocity, PD gains, damping) is one matmul. The
    pairwise interaction is formed for ``chunk`` robots at a time (all at once if
    ``None``).
    """
    A = _linear_part(p)
    pull = _pull_kernel(p)

    if chunk is None and p.default_interaction:
        # The hot path of small swarms: the default kernel of _pull_kernel, inlined but for
        # its weights (a call and a view less per stage than the kernel).
        a_m, br_m, nc = p.a / p.mass, p.b_r / p.mass, -1.0 / p.c

        def rhs(S: np.ndarray, F: np.ndarray) -> np.ndarray:
            d = S[:2, :, None] - S[:2, None, :]  # (2, M, M), d[:, i, j] = x_i - x_j
            w = _default_weights(d, a_m, br_m, nc)
            D = A @ S
            D += F
            D[2:] -= np.einsum("ij,kij->ki", w, d)
            return D

    elif chunk is None:

        def rhs(S: np.ndarray, F: np.ndarray) -> np.ndarray:
            X = S[:2]
            D = A @ S
            D += F
            D[2:] -= pull(X, X)
            return D

    else:
        rows = int(chunk)

        def rhs(S: np.ndarray, F: np.ndarray) -> np.ndarray:
            X = S[:2]
            D = A @ S
            D += F
            for lo in range(0, X.shape[1], rows):  # blocks of robots
                D[2:, lo : lo + rows] -= pull(X[:, lo : lo + rows], X)
            return D

    return rhs


def rk4_steps(
    rhs: Rhs, S: np.ndarray, F: np.ndarray, dt: float, out: np.ndarray | None = None
) -> np.ndarray:
    """Classical RK4 steps from ``S``, ``(len(F) - 1) // 2`` of them.

    ``F[2k]`` and ``F[2k + 1]`` are the forcing at ``t_k`` and ``t_k + dt/2``. ``out``, if
    given, receives the state after each step (``out[k]`` after step ``k + 1``). Returns
    the final state.
    """
    half, sixth = 0.5 * dt, dt / 6.0
    for k in range((len(F) - 1) // 2):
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
        if out is not None:
            out[k] = S
    return S


def euler_steps(
    rhs: Rhs, S: np.ndarray, F: np.ndarray, dt: float, out: np.ndarray | None = None
) -> np.ndarray:
    """Semi-implicit Euler steps ``v <- v + dt a(x, v, t_k)``, then ``x <- x + dt v``.

    One step per forcing ``F[k]`` (at ``t_k``); ``out`` as in :func:`rk4_steps`.
    """
    S = S.copy()
    for k in range(len(F)):
        D = rhs(S, F[k])
        S[2:] += dt * D[2:]
        S[:2] += dt * S[2:]
        if out is not None:
            out[k] = S
    return S
