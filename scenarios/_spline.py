"""Ferguson (cubic Hermite) spline paths: evaluation, length, curvature, exact clearance.

A path is a string of ``S`` Ferguson segments (NOTES.md section 3) given by knots ``K`` and
tangents ``T``, both of shape ``(..., S + 1, 2)``: segment ``i`` runs from ``K[i]`` to
``K[i + 1]`` with end tangents ``T[i]`` and ``T[i + 1]``, so consecutive segments join with
C1 continuity. Leading axes of ``K`` and ``T`` are batch axes (many paths at once); every
function here is vectorised over them and over segments and obstacles.

Power form
----------
Per segment ``r(t) = c0 + c1 t + c2 t^2 + c3 t^3`` on ``t in [0, 1]`` with ::

    c0 = P0    c1 = P0'    c2 = -3 P0 + 3 P1 - 2 P0' - P1'    c3 = 2 P0 - 2 P1 + P0' + P1'

(NOTES.md names the same coefficients a3, a2, a1, a0.)

Exact clearance
---------------
``clearance`` is the minimum over the whole path and over obstacles of
``|r(t) - o| - radius``. Per segment and obstacle the squared distance ``D(t) = |r(t) - o|^2``
is a degree-6 polynomial; its minimum on ``[0, 1]`` is at an end point or at a real root of
the quintic ``D'``. The minimum is certified by a vectorised branch-and-bound, no sampling:

1. Each segment is cut into ``subintervals`` equal pieces (8 by default); one matrix product
   gives, for all paths, the point in the middle of each piece and the piece's cubic Bezier
   control points. The distances from the middle points are exact values, so upper bounds.
   The disc around the middle point that holds the four control points holds the piece
   (convex hull), which gives a lower bound per piece and obstacle. Pieces whose lower bound
   is not below the best upper bound of their path (or of their path and obstacle, for
   per-obstacle minima) cannot hold the minimum and are dropped: this removes nearly all
   (piece, obstacle) pairs before any polynomial work. The end points of the surviving
   pieces are candidates (minima on a piece boundary, at the path ends).
2. For each surviving pair, the Bernstein coefficients of ``D`` on the piece (degree 6) come
   from products of the Bezier control points taken relative to the obstacle. Their forward
   differences are, up to a positive factor, the Bernstein coefficients of ``D'``, and
   Descartes' rule of signs on them sorts the piece: signs (zeros aside) running
   ``- ... - + ... +`` mean exactly one simple root of ``D'`` inside, a local minimum;
   monotone signs otherwise mean no interior minimum; anything else is unresolved. The rule
   is applied through a table of all 3^6 sign patterns, indexed by one matrix product.
3. Unresolved pieces (rare: several roots of ``D'`` close together) whose Bernstein lower
   bound (the smallest coefficient) may still beat the upper bound are halved by de Casteljau
   subdivision, all pending pieces at once; the midpoint distances join the candidates and
   step 2 is repeated on the halves, to at most ``_MAX_DEPTH`` halvings. A piece still
   unresolved at that width (2^-23 of a segment) lies within about its width of a cluster of
   two or more roots of ``D'``, where ``D`` varies by O(width^3) only, so its end points give
   the minimum to rounding.
4. Each isolated local minimum is polished by Newton on ``D'`` in the piece variable, started
   at the zero crossing of the Bernstein control polygon of ``D'`` (4 steps typically).
   Iteration stops when the error left, estimated from the last two steps under quadratic
   convergence, is below 1e-12 (checked from the fourth step on: three steps nearly never
   suffice, and more steps at a converged root change nothing); any piece that has not
   converged after ``_FAST_NEWTON_IT`` steps or left its piece is redone by safeguarded
   Newton (bisection whenever a step leaves the bracket), so the root is always found.
5. The distance at each candidate (piece end points and middles, subdivision midpoints,
   Newton minimisers) is computed from the point ``r(t) - o`` itself, not from ``D``, so a
   path through an obstacle centre gives ``-radius`` to rounding.

The Bernstein coefficients carry rounding of order ``eps * |r - o|^2``; the classification
in step 2 is therefore exact for a polynomial within that distance of ``D`` (Bernstein bases
are a partition of unity), which moves the minimum by the same order only.

Cost: the work is a fixed number of numpy calls (about 80, per-call overhead dominates) on
arrays no larger than ``(2, O, subintervals, S, n_paths)``, the batch axis last so that
elementwise work runs over long contiguous rows; one gather lays the knots out and one matrix
product gives every point the algorithm needs. Stages with nothing to do (no unresolved piece
left after pruning, every Newton row converged inside its piece) cost a test only. On the
paper's configuration (20 paths, 5 segments, 7 obstacles) a call costs about 1/4 of
``sampled_clearance`` with 50 samples per segment and about 1/20 of batched
``numpy.linalg.eigvals`` of the 700 companion matrices; ``tests/benchmarks/bench_clearance.py``
measures the ratios. ``length_and_clearance`` checks the inputs once and takes the
Gauss-Legendre velocities of the length from the same matrix product.

Curvature
---------
Signed curvature ``k = (x' y'' - y' x'') / |r'|^3``. Where the speed is exactly zero the cross
product vanishes as well and ``k`` is reported as 0 (never NaN); close to such a point it is
large and finite. ``max_curvature`` samples ``|k|`` densely on every segment and refines the
best sample of each segment by golden-section search in its two neighbouring sample
intervals; ``bending_energy`` integrates ``k^2 ds = cross^2 / |r'|^5 dt`` by Gauss-Legendre
quadrature.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from math import comb, perm

import numpy as np

from planners._errors import InputError

__all__ = ["segment_coefficients", "evaluate", "path_length", "curvature", "max_curvature"]
__all__ += ["bending_energy", "clearance", "clearance_where", "ClearanceResult"]
__all__ += ["sampled_clearance", "length_and_clearance", "LENGTH_NODES"]

#: Gauss-Legendre nodes per segment for ``path_length`` and ``bending_energy``. The speed
#: ``|r'(t)|`` is the square root of a quartic, analytic on ``[0, 1]`` unless the path nearly
#: stops, so the error falls geometrically with the node count at a rate set by how much the
#: speed varies on a segment. Measured against ``scipy.integrate.quad`` on random paths: with
#: 32 nodes the relative error is below 2e-12 when the speed stays within a factor 3 on every
#: segment and below 2e-10 within a factor 5; near-cusps (speed under a few percent of its
#: maximum) can leave 1e-6 and more.
LENGTH_NODES = 32

_SUBINTERVALS = 8  # pieces per segment in the clearance branch-and-bound
_MAX_DEPTH = 20  # halvings of an unresolved piece: width 2^-23 of a segment
_NEWTON_TOL = 1e-12  # Newton error left, in the piece variable u in [0, 1]
_FAST_NEWTON_IT = 8  # plain Newton steps before falling back to the safeguarded iteration
_NEWTON_MAX_IT = 60  # safeguarded steps; bisection of [0, 1] to 1e-12 takes 40

# Hermite basis to power form: C = _HERMITE @ [P0, P1, P0', P1'].
_HERMITE = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [-3.0, 3.0, -2.0, -1.0], [2.0, -2.0, 1.0, 1.0]]
)
# Bernstein coefficients of the product of two cubic Bezier curves (degree 6).
_PRODUCT_BERNSTEIN = np.array(
    [
        [comb(3, i) * comb(3, j) / comb(6, k) if i + j == k else 0.0 for k in range(7)]
        for i in range(4)
        for j in range(4)
    ]
)
# de Casteljau halves of a cubic Bezier curve: rows 0-3 the left half, rows 4-7 the right.
_HALVES = (
    np.array(
        [
            [8, 0, 0, 0],
            [4, 4, 0, 0],
            [2, 4, 2, 0],
            [1, 3, 3, 1],
            [1, 3, 3, 1],
            [0, 2, 4, 2],
            [0, 0, 4, 4],
            [0, 0, 0, 8],
        ],
        dtype=float,
    )
    / 8.0
)


@dataclass(frozen=True)
class ClearanceResult:
    """The exact clearance of a batch of paths and where it is attained.

    Attributes
    ----------
    value : ndarray, float
        Minimum of ``distance - radius``; shape ``batch`` (or ``batch + (O,)`` per obstacle).
        ``+inf`` when there are no obstacles.
    segment : ndarray, int
        Segment index of the minimiser, same shape as ``value`` (-1 without obstacles).
    t : ndarray, float
        Segment parameter of the minimiser in ``[0, 1]`` (NaN without obstacles).
    obstacle : ndarray, int
        Obstacle index of the minimiser (-1 without obstacles).
    """

    value: np.ndarray
    segment: np.ndarray
    t: np.ndarray
    obstacle: np.ndarray


# --------------------------------------------------------------------------- validation


def _finite(A: np.ndarray, B: np.ndarray) -> bool:
    """Whether all of ``A`` and ``B`` is finite; the sum of squares is one cheap test."""
    if math.isfinite(np.vdot(A, A) + np.vdot(B, B)):
        return True
    return bool(np.isfinite(A).all() and np.isfinite(B).all())  # NaN, inf or overflow


def _check_path(K: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    K = np.asarray(K, dtype=float)
    T = np.asarray(T, dtype=float)
    if K.ndim < 2 or K.shape[-1] != 2 or K.shape[-2] < 2:
        raise InputError(f"knots K must have shape (..., S + 1, 2) with S >= 1, got {K.shape}")
    if T.shape != K.shape:
        raise InputError(f"tangents T must have the shape of the knots {K.shape}, got {T.shape}")
    if not _finite(K, T):
        raise InputError("knots K and tangents T must be finite")
    return K, T


def _check_obstacles(centers: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    centers = (
        np.asarray(centers, dtype=float).reshape(-1, 2)
        if np.size(centers) == 0
        else (np.asarray(centers, dtype=float))
    )
    radii = np.asarray(radii, dtype=float)
    if centers.ndim != 2 or centers.shape[1] != 2:
        raise InputError(f"obstacle centers must have shape (O, 2), got {centers.shape}")
    if radii.shape != (centers.shape[0],):
        raise InputError(f"obstacle radii must have shape ({centers.shape[0]},), got {radii.shape}")
    if not _finite(centers, radii) or (radii.size and radii.min() < 0.0):
        raise InputError("obstacle centers must be finite and radii finite and >= 0")
    return centers, radii


# --------------------------------------------------------------------------- geometry


def _coefficients(K: np.ndarray, T: np.ndarray) -> np.ndarray:
    X = np.stack((K[..., :-1, :], K[..., 1:, :], T[..., :-1, :], T[..., 1:, :]), axis=-2)
    return _HERMITE @ X


def segment_coefficients(K: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Power-form coefficients of every segment.

    Parameters
    ----------
    K, T : array_like, shape (..., S + 1, 2)
        Knots (start and goal included) and the tangent at each knot.

    Returns
    -------
    C : ndarray, shape (..., S, 4, 2)
        ``C[..., i, k]`` is ``c_k`` of segment ``i``: ``r(t) = sum_k c_k t^k``.
    """
    return _coefficients(*_check_path(K, T))


def _power_basis(t: np.ndarray, der: int) -> np.ndarray:
    """Rows ``d^der/dt^der [1, t, t^2, t^3]`` at each ``t``: shape ``(len(t), 4)``."""
    B = np.zeros((t.size, 4))
    for k in range(der, 4):
        B[:, k] = perm(k, der) * t ** (k - der)
    return B


def evaluate(K: np.ndarray, T: np.ndarray, t: np.ndarray, der: int = 0) -> np.ndarray:
    """Points or derivatives of every segment at the parameters ``t``.

    Parameters
    ----------
    K, T : array_like, shape (..., S + 1, 2)
        Knots and tangents.
    t : array_like, shape (L,)
        Segment parameters in ``[0, 1]`` (used for every segment).
    der : {0, 1, 2, 3}
        Derivative order with respect to ``t``.

    Returns
    -------
    ndarray, shape (..., S, L, 2)
    """
    if der not in (0, 1, 2, 3):
        raise InputError(f"der must be 0, 1, 2 or 3, got {der!r}")
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1:
        raise InputError(f"t must be one-dimensional, got shape {t.shape}")
    return _power_basis(t, der) @ _coefficients(*_check_path(K, T))


@functools.lru_cache(maxsize=8)
def _gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes and weights on [0, 1], and the rows mapping ``[P0, P1, P0', P1']`` to ``r'(x)``."""
    x, w = np.polynomial.legendre.leggauss(n)
    x = (x + 1.0) / 2.0
    d1 = np.stack((np.zeros_like(x), np.ones_like(x), 2.0 * x, 3.0 * x * x), axis=1)
    return x, w / 2.0, d1 @ _HERMITE


def _check_nodes(nodes: int) -> int:
    if isinstance(nodes, bool) or not isinstance(nodes, int | np.integer) or nodes < 1:
        raise InputError(f"nodes must be a positive integer, got {nodes!r}")
    return int(nodes)


def path_length(K: np.ndarray, T: np.ndarray, nodes: int = LENGTH_NODES) -> np.ndarray:
    """Length of every path: Gauss-Legendre quadrature of ``|r'(t)|`` on each segment.

    Parameters
    ----------
    K, T : array_like, shape (..., S + 1, 2)
        Knots and tangents.
    nodes : int
        Gauss-Legendre nodes per segment (see ``LENGTH_NODES`` for the accuracy).

    Returns
    -------
    ndarray, shape (...)
    """
    nodes = _check_nodes(nodes)
    K, T = _check_path(K, T)
    V = _gauss_legendre(nodes)[2] @ _layout(K, T)
    return _length_flat(V, nodes, K.shape[-2] - 1).reshape(K.shape[:-2])


def _length_flat(V: np.ndarray, nodes: int, S: int) -> np.ndarray:
    """Lengths (B,) from the velocities ``V`` (2, nodes, S * B) at the Gauss-Legendre nodes."""
    speed = np.sqrt(np.einsum("cij,cij->ij", V, V))
    return _length_weights(nodes, S) @ speed.reshape(nodes * S, -1)


@functools.lru_cache(maxsize=16)
def _length_weights(nodes: int, S: int) -> np.ndarray:
    """Gauss-Legendre weight of node ``k`` at row ``k S + s``: weights and sum over segments."""
    return np.repeat(_gauss_legendre(nodes)[1], S)


def _cross_speed(C: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``x' y'' - y' x''`` and ``|r'|^2`` at per-segment parameters ``t`` of shape (..., S, L)."""
    c1, c2, c3 = C[..., 1, None, :], C[..., 2, None, :], C[..., 3, None, :]
    tt = t[..., None]
    d1 = c1 + (2.0 * c2 + 3.0 * c3 * tt) * tt
    d2 = 2.0 * c2 + 6.0 * c3 * tt
    cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
    return cross, np.einsum("...i,...i->...", d1, d1)


def _kappa(C: np.ndarray, t: np.ndarray) -> np.ndarray:
    cross, s2 = _cross_speed(C, t)
    # Zero speed forces a zero cross product; the floor turns 0/0 into 0, never NaN.
    return cross / np.maximum(s2 * np.sqrt(s2), np.finfo(float).tiny)


def curvature(K: np.ndarray, T: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Signed curvature of every segment at the parameters ``t``.

    Parameters
    ----------
    K, T : array_like, shape (..., S + 1, 2)
        Knots and tangents.
    t : array_like, shape (L,)
        Segment parameters (used for every segment).

    Returns
    -------
    ndarray, shape (..., S, L)
        ``(x' y'' - y' x'') / |r'|^3``; 0 where the speed is exactly zero.
    """
    C = _coefficients(*_check_path(K, T))
    t = np.atleast_1d(np.asarray(t, dtype=float))
    return _kappa(C, np.broadcast_to(t, C.shape[:-2] + t.shape))


def _kappa_slope(C: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``q = 2 (r' x r3) |r'|^2 - 6 (r' x r'') (r' . r'')``, so that ``(k^2)' = cross q / |r'|^8``.

    ``r3`` is the third derivative; ``C`` has shape (m, 4, 2) and ``t`` shape (m,).
    """
    c1, c2, c3 = C[:, 1], C[:, 2], C[:, 3]
    tt = t[:, None]
    d1 = c1 + (2.0 * c2 + 3.0 * c3 * tt) * tt
    d2 = 2.0 * c2 + 6.0 * c3 * tt
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    cross3 = 6.0 * (d1[:, 0] * c3[:, 1] - d1[:, 1] * c3[:, 0])
    s2, s1 = np.einsum("ij,ij->i", d1, d1), np.einsum("ij,ij->i", d1, d2)
    return 2.0 * cross3 * s2 - 6.0 * cross * s1


def max_curvature(K: np.ndarray, T: np.ndarray, samples_per_segment: int = 64) -> np.ndarray:
    """Maximum ``|curvature|`` along every path.

    Inside a segment, ``|k|`` has its local maxima where ``k != 0`` and
    ``q = 2 (r' x r3) |r'|^2 - 6 (r' x r'') (r' . r'')`` (a quintic in ``t``, ``r3`` the third
    derivative) changes sign. ``q`` is sampled at ``samples_per_segment`` evenly spaced
    parameters, every sign change is bisected to machine precision (all brackets at once),
    and the maximum is taken over those roots and the samples (segment ends included). Two
    roots of ``q`` closer than the sample spacing can be missed; a cusp (zero speed) gives a
    large finite value.

    Returns
    -------
    ndarray, shape (...)
    """
    n = _check_nodes(samples_per_segment)
    if n < 2:
        raise InputError(f"samples_per_segment must be >= 2, got {n}")
    K, T = _check_path(K, T)
    C = _coefficients(K, T)
    S = C.shape[-3]
    flat = C.reshape(-1, 4, 2)  # one row per segment of every path
    grid = np.linspace(0.0, 1.0, n)
    k = np.abs(_kappa(C, np.broadcast_to(grid, C.shape[:-2] + grid.shape)))
    out = k.max(axis=-1).reshape(-1, S).max(axis=-1)  # (paths,)
    rows = np.repeat(np.arange(len(flat)), n)
    q = _kappa_slope(flat[rows], np.tile(grid, len(flat))).reshape(-1, n)
    row, j = np.nonzero(q[:, :-1] * q[:, 1:] < 0.0)
    if len(row):
        c, lo, hi = flat[row], grid[j], grid[j + 1]
        neg = q[row, j] < 0.0  # the sign of q at lo
        for _ in range(60):  # 2^-60 of a sample interval
            mid = 0.5 * (lo + hi)
            below = (_kappa_slope(c, mid) < 0.0) == neg  # same sign as at lo
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        kr = np.abs(_kappa(c, (0.5 * (lo + hi))[:, None])[:, 0])
        np.maximum.at(out, row // S, kr)
    return out.reshape(K.shape[:-2])


def bending_energy(K: np.ndarray, T: np.ndarray, nodes: int = LENGTH_NODES) -> np.ndarray:
    """Bending energy ``integral k^2 ds`` of every path by Gauss-Legendre quadrature.

    Computed as ``sum over segments of integral cross^2 / |r'|^5 dt`` with ``nodes`` nodes per
    segment. Paths that nearly stop (a speed close to zero) make the integrand sharply
    peaked and the quadrature under-resolved, but the result stays finite.

    Returns
    -------
    ndarray, shape (...)
    """
    x, w, _ = _gauss_legendre(_check_nodes(nodes))
    C = _coefficients(*_check_path(K, T))
    cross, s2 = _cross_speed(C, np.broadcast_to(x, C.shape[:-2] + x.shape))
    integrand = cross * cross / np.maximum(s2 * s2 * np.sqrt(s2), np.finfo(float).tiny)
    return (integrand @ w).sum(axis=-1)


# --------------------------------------------------------------------------- clearance


def sampled_clearance(
    K: np.ndarray,
    T: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    samples_per_segment: int = 50,
) -> np.ndarray:
    """Approximate clearance from ``samples_per_segment`` evenly spaced points per segment.

    An upper bound of the exact ``clearance``; the cheap baseline of the benchmark.

    Returns
    -------
    ndarray, shape (...)
        ``+inf`` without obstacles.
    """
    n = _check_nodes(samples_per_segment)
    K, T = _check_path(K, T)
    centers, radii = _check_obstacles(centers, radii)
    if radii.size == 0:
        return np.full(K.shape[:-2], np.inf)
    t = np.linspace(0.0, 1.0, n)
    X = (_power_basis(t, 0) @ _coefficients(K, T)).reshape(K.shape[:-2] + (-1, 1, 2))
    diff = X - centers
    dist = np.sqrt(np.einsum("...i,...i->...", diff, diff)) - radii
    return dist.min(axis=(-2, -1))


def _bernstein_to_power(m: int) -> np.ndarray:
    """``B`` with ``a = b @ B``: Bernstein coefficients ``b`` to power coefficients on [0, 1]."""
    B = np.zeros((m + 1, m + 1))
    for i in range(m + 1):
        for j in range(i, m + 1):
            B[i, j] = comb(m, i) * comb(m - i, j - i) * (-1.0) ** (j - i)
    return B


_B2P_CUBIC = _bernstein_to_power(3).T  # power = _B2P_CUBIC @ control points
_D1 = _bernstein_to_power(6)[:, 1:] * np.arange(1.0, 7.0)  # Bernstein of D -> power of D'
_D2 = _D1[:, 1:] * np.arange(1.0, 6.0)  # Bernstein of D -> power of D''
_DG = np.concatenate((_D1, _D2, np.zeros((7, 1))), axis=1)  # both at once, D'' padded
_POW6 = np.arange(6.0)
_POW4 = np.arange(4.0)
_HALVES_T = _HALVES.T


@functools.lru_cache(maxsize=16)
def _tables(n: int, nodes: int = 0) -> np.ndarray:
    """Matrix ``M`` (nodes + 9n, 4): ``M @ X`` maps ``X = [P0, P1, P0', P1']`` to, in order,

    the velocity at each of ``nodes`` Gauss-Legendre nodes (no rows by default), the point at
    the middle of each piece (n rows), each control point of each piece minus that point (4n,
    row ``i n + k``), and the control points themselves (4n, row ``4k + i``). Piece ``k`` is
    ``t in [k/n, (k + 1)/n]``.
    """
    to_bernstein = np.array(
        [[comb(i, j) / comb(3, j) if j <= i else 0.0 for j in range(4)] for i in range(4)]
    )
    h = 1.0 / n
    pieces = []
    for k in range(n):
        a = k * h
        # shift[j, m]: coefficient of u^j in (a + h u)^m, so piece power coefficients in u
        shift = np.array(
            [
                [comb(m, j) * a ** (m - j) * h**j if j <= m else 0.0 for m in range(4)]
                for j in range(4)
            ]
        )
        pieces.append(to_bernstein @ shift)
    pieces = np.stack(pieces)  # (n, 4 control points, 4 power coefficients)
    mids = ((np.arange(n) + 0.5) / n)[:, None] ** _POW4
    offsets = (pieces - mids[:, None]).transpose(1, 0, 2).reshape(4 * n, 4)
    rows = np.concatenate((mids, offsets, pieces.reshape(4 * n, 4))) @ _HERMITE
    return np.concatenate((_gauss_legendre(nodes)[2], rows)) if nodes else rows


@functools.lru_cache(maxsize=16)
def _segment_index(S: int) -> np.ndarray:
    """Rows ``[P0, P1, P0', P1']`` (4, S) of every segment in ``concatenate((K, T))``."""
    s = np.arange(S)
    return np.stack((s, s + 1, S + 1 + s, S + 2 + s))


def _layout(K: np.ndarray, T: np.ndarray) -> np.ndarray:
    """``X`` (2, 4, S * B): ``[P0, P1, P0', P1']`` per coordinate, segment and path.

    The batch is flattened and put last so that every later elementwise operation runs over
    long contiguous rows (numpy is slow on short innermost axes); one gather builds it.
    """
    S = K.shape[-2] - 1
    Y = np.concatenate((K.reshape(-1, S + 1, 2), T.reshape(-1, S + 1, 2)), axis=1)
    return Y.ravel()[_layout_index(S, len(Y))]


@functools.lru_cache(maxsize=16)
def _layout_index(S: int, B: int) -> np.ndarray:
    """Flat indices into ``concatenate((K, T))`` (B, 2S + 2, 2) giving the ``_layout`` rows."""
    b, c = np.arange(B), np.arange(2)[:, None, None, None]
    rows = _segment_index(S)[None, :, :, None]
    return ((b * (2 * S + 2) + rows) * 2 + c).reshape(2, 4, S * B)


def _bernstein_sq(P: np.ndarray) -> np.ndarray:
    """Bernstein coefficients (m, 7) of ``|B(u)|^2`` for Bezier control points ``P`` (m, 2, 4)."""
    # a contiguous copy of the transpose makes the batched product several times faster
    return (P.transpose(0, 2, 1).copy() @ P).reshape(len(P), 16) @ _PRODUCT_BERNSTEIN


def _sign_tables() -> tuple[np.ndarray, np.ndarray]:
    """Descartes classes and control-polygon crossings of all 3^6 sign patterns of ``D'``.

    A pattern ``sg`` (signs -1, 0, 1 of the 6 forward differences) has code
    ``sg @ _SIGN_WEIGHTS`` in [-364, 364], stored at ``code % 729``. Class 1 (``single``):
    the signs, zeros aside, run ``- ... - + ... +``, exactly one simple root of ``D'``, a
    minimum, in the open piece. Class 2 (``unresolved``): signs not monotone, possibly several
    roots. Class 0: no interior minimum. A zero between equal signs makes a piece unresolved,
    which is safe. The second table holds, for class 1, the last negative difference.
    """
    sg = np.array(list(itertools.product((-1.0, 0.0, 1.0), repeat=6)))
    at = (sg @ _SIGN_WEIGHTS).astype(np.intp) % 729
    jumps = sg[:, 1:] - sg[:, :-1]
    nondecreasing = jumps.min(axis=1) >= 0.0
    single = nondecreasing & (sg[:, 0] < 0.0) & (sg[:, -1] > 0.0)
    unresolved = ~nondecreasing & (jumps.max(axis=1) > 0.0)
    cls, last = np.zeros(729, dtype=np.intp), np.zeros(729, dtype=np.intp)
    cls[at] = np.where(single, 1, np.where(unresolved, 2, 0))
    last[at] = np.maximum(np.count_nonzero(sg < 0.0, axis=1) - 1, 0)
    return cls, last


_SIGN_WEIGHTS = 3.0 ** np.arange(6)
_SIGN_CLASS, _SIGN_LAST = _sign_tables()


def _classify(d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Descartes' rule of signs on the Bernstein coefficients ``d`` (m, 7) of ``D`` on a piece.

    The forward differences ``dd`` of ``d`` are the Bernstein coefficients of ``D'`` up to a
    positive factor. Returns the class of every piece (see ``_sign_tables``: 1 single
    minimum, 2 unresolved, 0 no interior minimum), ``dd`` and the sign-pattern codes. A NaN
    difference (overflow) gives code -365, the class of all-positive signs: no minimum.
    """
    dd = d[:, 1:] - d[:, :-1]
    code = np.fmax(np.sign(dd) @ _SIGN_WEIGHTS, -365.0).astype(np.intp)
    return np.take(_SIGN_CLASS, code, mode="wrap"), dd, code


def _polygon_root(dd: np.ndarray, code: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Zero crossing in (0, 1) of the control polygon of ``D'`` for the ``single`` rows ``s``."""
    j = np.take(_SIGN_LAST, code[s], mode="wrap")  # the negative differences come first
    a, b = dd[s, j], dd[s, j + 1]
    return (j + a / (a - b)) / 5.0


def _safeguarded_newton(G1: np.ndarray, G2: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Newton on ``D'`` with bisection fallback, bracket [0, 1] (``D'`` goes from - to +)."""
    lo, hi = np.zeros_like(u), np.ones_like(u)
    for _ in range(_NEWTON_MAX_IT):
        up = u[:, None] ** _POW6
        g = np.einsum("ij,ij->i", G1, up)
        gp = np.einsum("ij,ij->i", G2, up[:, :5])
        lo = np.where(g < 0.0, u, lo)
        hi = np.where(g > 0.0, u, hi)
        un = u - g / gp
        un = np.where((un >= lo) & (un <= hi), un, 0.5 * (lo + hi))
        un = np.where(g == 0.0, u, un)
        step = np.abs(un - u).max()
        u = un
        if step <= _NEWTON_TOL:
            break
    return u


def _minimiser(d: np.ndarray, u0: np.ndarray) -> np.ndarray:
    """The root ``u`` in (0, 1) of ``D'`` on pieces classified ``single``, from ``u0``.

    Plain Newton from the control-polygon root ``u0`` until the error left, estimated from
    the last two steps under quadratic convergence, is below the tolerance (at most
    ``_FAST_NEWTON_IT`` steps, at least 4: more steps at a converged root change nothing);
    rows that did not converge, or left the piece, are redone by safeguarded Newton.
    """
    G = (d @ _DG).reshape(len(d), 2, 6)  # power coefficients of D' and D'' in u
    u = u0
    converged, left, prev2 = False, np.inf, np.inf  # prev2 is set before its first use
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for it in range(_FAST_NEWTON_IT):
            g = np.einsum("mjk,mk->mj", G, u[:, None] ** _POW6)
            step = g[:, 0] / g[:, 1]
            u = u - step
            if it < 2:  # from the polygon root, 3 to 4 steps are nearly always needed
                continue
            size = np.abs(step)
            if it > 2:
                # error left after this step: at most the step itself once converged, and
                # about step^2 * (step / previous step^2) while converging quadratically
                left = np.fmin(size, size**3 / prev2)
                if left.max() <= _NEWTON_TOL:
                    converged = True
                    break
            prev2 = size * size
    if not (converged and u.min() > 0.0 and u.max() < 1.0):
        bad = ~((left <= _NEWTON_TOL) & (u > 0.0) & (u < 1.0))
        if bad.any():
            u[bad] = _safeguarded_newton(G[bad, 0], G[bad, 1, :5], u0[bad])
    return u


def _bezier_norm(P: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``|B(u)|`` for Bezier control points ``P`` (m, 2, 4) at ``u`` (m,)."""
    p = np.einsum("mck,mk->mc", P, (u[:, None] ** _POW4) @ _B2P_CUBIC)  # Bernstein basis
    return np.hypot(p[:, 0], p[:, 1])


class _Best:
    """Running minimum per key, with where it is attained when ``where`` is set."""

    def __init__(self, value, seg, t, obst, where: bool):
        self.value, self.seg, self.t, self.obst, self.where = value, seg, t, obst, where

    def offer(self, key, value, seg, t, obst) -> None:
        if not len(key):
            return
        if not self.where:
            np.minimum.at(self.value, key, value)
            return
        order = np.lexsort((value, key))
        ks = key[order]
        pick = order[np.r_[True, ks[1:] != ks[:-1]]]  # the smallest value of each key
        pick = pick[value[pick] < self.value[key[pick]]]
        k = key[pick]
        self.value[k], self.seg[k], self.t[k], self.obst[k] = (
            value[pick],
            seg[pick],
            t[pick],
            obst[pick],
        )


def _clearance_flat(
    Z: np.ndarray, centers: np.ndarray, radii: np.ndarray, per_obstacle: bool, n: int, where: bool
) -> _Best:
    """Exact clearance (see the module docstring) of the paths with rows ``Z`` (2, 9n, S, B).

    ``Z`` holds the rows of ``_tables(n)`` (without velocity rows) for both coordinates. The
    results are flat over keys: a key is a path, or a (path, obstacle) pair ``b * n_obs + o``
    when ``per_obstacle``.
    """
    _, _, S, nb = Z.shape
    n_obs = radii.size

    # 1. Exact distances from the middle point of every piece: upper bounds. Squared
    # distances are minimised directly where that is monotone in the clearance (one obstacle
    # at a time, or equal radii), which saves a square root over the largest array.
    diff = Z[:, None, :n] - centers.T[:, :, None, None, None]
    diff *= diff
    sq = diff[0] + diff[1]  # (n_obs, n, S, nb)
    squared = per_obstacle or radii.min() == radii.max()
    work = sq if squared else np.sqrt(sq) - radii[:, None, None, None]
    if where:
        axis = 1 if per_obstacle else 0
        flat = work.reshape(n_obs, n * S, nb) if per_obstacle else work.reshape(-1, nb)
        g = flat.argmin(axis=axis)  # (n_obs, nb) or (nb,)
        low = np.take_along_axis(flat, np.expand_dims(g, axis), axis=axis).squeeze(axis)
    elif per_obstacle:
        low = work.reshape(n_obs, n * S, nb).min(axis=1)
    else:  # over obstacles first: long contiguous rows
        low = np.minimum.reduce(work.reshape(n_obs, -1)).reshape(n * S, nb).min(axis=0)
    if squared:
        low = np.sqrt(low) - (radii[:, None] if per_obstacle else radii[0])
    if where:
        if per_obstacle:
            k, seg = np.divmod(g.T.ravel(), S)
            obst = np.tile(np.arange(n_obs), nb)
        else:
            obst, g = np.divmod(g, n * S)
            k, seg = np.divmod(g, S)
        best = _Best(low.T.ravel(), seg, (k + 0.5) / n, obst, True)
    else:
        best = _Best(low.T.ravel(), None, None, None, False)

    # Disc lower bounds: a piece lies within `reach` of its middle point (the disc holds its
    # control points), so it may hold the minimum only if that point is nearer than
    # `reach + upper bound`. Without per-obstacle minima and with equal radii the bound is
    # the same for every obstacle.
    off = Z[:, n : 5 * n] * Z[:, n : 5 * n]
    reach = np.sqrt(np.maximum.reduce((off[0] + off[1]).reshape(4, -1))).reshape(n, S, nb)
    if squared and not per_obstacle:
        lim = reach + (low + radii[0])
    else:
        lim = reach + (low + radii[:, None])[:, None, None, :]  # (n_obs, n, S, nb)
    io, ik, isg, ib = np.unravel_index(np.flatnonzero(sq < lim * lim), sq.shape)
    if not len(io):
        return best

    # The end points of the surviving pieces are candidates too (minima on piece boundaries,
    # path ends); pieces that cannot hold the minimum cannot hold their end points either.
    key0 = ib * n_obs + io if per_obstacle else ib
    r = radii[io]
    P = Z[:, 5 * n :].reshape(2, n, 4, S, nb)[:, ik, :, isg, ib]  # (m, 2, 4)
    P -= centers[io][:, :, None]
    ends = P[:, :, ::3]
    ends = np.einsum("mcj,mcj->mj", ends, ends)
    if where:
        ends = np.sqrt(ends)
        right = ends[:, 1] < ends[:, 0]
        best.offer(key0, np.minimum(ends[:, 0], ends[:, 1]) - r, isg, (ik + right) / n, io)
    else:  # the square root is monotone: the same value
        np.minimum.at(best.value, key0, np.sqrt(np.minimum(ends[:, 0], ends[:, 1])) - r)

    # 2. Bernstein coefficients of D on the surviving pieces, Descartes classification.
    d = _bernstein_sq(P)
    cls, dd, code = _classify(d)
    s = np.flatnonzero(cls == 1)
    src, Ps, ds, u0 = s, P[s], d[s], _polygon_root(dd, code, s)
    pending = _pending(best, d, cls == 2, key0, r) if cls.max() > 1 else s[:0]
    if where or len(pending):
        lo, width = ik[s] / n, np.full(len(s), 1.0 / n)
    if len(pending):
        found = [(src, lo, width, Ps, ds, u0)]
        found += _subdivide(best, pending, P, d, key0, r, ik / n, 1.0 / n, isg, io)
        src, lo, width, Ps, ds, u0 = (np.concatenate(a) for a in zip(*found, strict=True))

    # 4. Newton on every isolated minimum; 5. the exact distance at the minimiser.
    if len(src):
        u = _minimiser(ds, u0)
        value = _bezier_norm(Ps, u) - r[src]
        if where:
            best.offer(key0[src], value, isg[src], lo + width * u, io[src])
        else:
            np.minimum.at(best.value, key0[src], value)
    return best


def _pending(best: _Best, d, unresolved, key, r) -> np.ndarray:
    """Unresolved pieces whose Bernstein lower bound may still beat the upper bound."""
    return np.flatnonzero(unresolved & (d.min(axis=1) < (best.value[key] + r) ** 2))


def _subdivide(best: _Best, u, P, d, key, r, lo, width: float, isg, io) -> list:
    """Step 3: halve the pending pieces ``u`` until they resolve, are pruned, or ``_MAX_DEPTH``.

    Returns the pieces found to hold one interior minimum, as ``(src, lo, width, P, d, u0)``
    with ``src`` indexing the arrays of the caller and ``u0`` the Newton start; offers the
    midpoints to ``best``.
    """
    src = np.arange(len(P))
    found = []
    for _ in range(_MAX_DEPTH):
        halves = P[u] @ _HALVES_T  # (m, 2, 8): left and right control points
        width /= 2.0
        mid = halves[:, :, 3]
        mid = np.sqrt(np.einsum("ij,ij->i", mid, mid)) - r[u]
        best.offer(key[u], mid, isg[src[u]], lo[u] + width, io[src[u]])
        P = halves.reshape(-1, 2, 2, 4).transpose(0, 2, 1, 3).reshape(-1, 2, 4)
        src, key, r = np.repeat(src[u], 2), np.repeat(key[u], 2), np.repeat(r[u], 2)
        lo = (lo[u][:, None] + np.array([0.0, width])).ravel()
        d = _bernstein_sq(P)
        cls, dd, code = _classify(d)
        s = np.flatnonzero(cls == 1)
        found.append(
            (src[s], lo[s], np.full(len(s), width), P[s], d[s], _polygon_root(dd, code, s))
        )
        if cls.max() < 2:
            break
        u = _pending(best, d, cls == 2, key, r)
        if not len(u):
            break
    return found


def _clearance(K, T, centers, radii, per_obstacle: bool, subintervals: int, where: bool):
    K, T = _check_path(K, T)
    centers, radii = _check_obstacles(centers, radii)
    n = _check_nodes(subintervals)
    batch = K.shape[:-2]
    shape = batch + (radii.size,) if per_obstacle else batch
    if radii.size == 0:
        return ClearanceResult(
            np.full(shape, np.inf), np.full(shape, -1), np.full(shape, np.nan), np.full(shape, -1)
        )
    best = _clearance_flat(_rows(_tables(n), K, T), centers, radii, per_obstacle, n, where)
    if not where:
        return best.value.reshape(shape)
    return ClearanceResult(
        best.value.reshape(shape),
        best.seg.reshape(shape),
        best.t.reshape(shape),
        best.obst.reshape(shape),
    )


def _rows(M: np.ndarray, K: np.ndarray, T: np.ndarray) -> np.ndarray:
    """``M @ X`` for the segments of all paths: shape (2, len(M), S, B)."""
    S = K.shape[-2] - 1
    Z = M @ _layout(K, T)
    return Z.reshape(2, len(M), S, Z.shape[2] // S)


def clearance(
    K: np.ndarray,
    T: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    *,
    per_obstacle: bool = False,
    subintervals: int = _SUBINTERVALS,
) -> np.ndarray:
    """Exact clearance: minimum over the path of distance to an obstacle centre minus its radius.

    See the module docstring for the certified algorithm (no sampling).

    Parameters
    ----------
    K, T : array_like, shape (..., S + 1, 2)
        Knots and tangents.
    centers : array_like, shape (O, 2)
        Obstacle centres.
    radii : array_like, shape (O,)
        Obstacle radii (0 for point obstacles).
    per_obstacle : bool
        Return the minimum for each obstacle separately instead of over all obstacles.
    subintervals : int
        Pieces per segment in the first pruning stage (a speed knob; every value is exact).

    Returns
    -------
    ndarray, shape (...) or (..., O)
        Negative inside an obstacle; ``+inf`` when ``O == 0``.
    """
    result = _clearance(K, T, centers, radii, per_obstacle, subintervals, False)
    return result.value if isinstance(result, ClearanceResult) else result


def clearance_where(
    K: np.ndarray,
    T: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    *,
    per_obstacle: bool = False,
    subintervals: int = _SUBINTERVALS,
) -> ClearanceResult:
    """Exact clearance and where it is attained (segment, parameter, obstacle).

    Same parameters as ``clearance``. With ``per_obstacle=True`` every field has shape
    ``(..., O)``: for each obstacle its closest point on the path, which is what a refiner
    needs to add constraint points where the clearance is violated. Ties are broken
    arbitrarily.
    """
    return _clearance(K, T, centers, radii, per_obstacle, subintervals, True)


def length_and_clearance(
    K: np.ndarray,
    T: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    *,
    nodes: int = LENGTH_NODES,
    subintervals: int = _SUBINTERVALS,
) -> tuple[np.ndarray, np.ndarray]:
    """``(path_length(K, T), clearance(K, T, centers, radii))`` in one call.

    The fitness of the paper needs both for every particle at every iteration; the inputs
    are checked once and one matrix product gives the Gauss-Legendre velocities and the
    pieces of the clearance, which saves a noticeable part of the per-call overhead.
    """
    nodes, n = _check_nodes(nodes), _check_nodes(subintervals)
    K, T = _check_path(K, T)
    centers, radii = _check_obstacles(centers, radii)
    batch, S = K.shape[:-2], K.shape[-2] - 1
    if radii.size == 0:
        return path_length(K, T, nodes), np.full(batch, np.inf)
    Z = _rows(_tables(n, nodes), K, T)
    V = Z[:, :nodes].reshape(2, nodes, -1)
    length = _length_flat(V, nodes, S).reshape(batch)
    return length, _clearance_flat(Z[:, nodes:], centers, radii, False, n, False).value.reshape(
        batch
    )
