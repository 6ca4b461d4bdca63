"""Safety kernels of a flight: body clearance to the map edges, excursion from the path.

Both take the trajectory as positions ``(N, M, 2)`` (samples, robots, coordinates) and
work on blocks of samples, so memory stays bounded for any run; minima and maxima do not
depend on the blocks.

The excursion is the distance of a robot's centre from the centre path (the polyline the
reference moves along), plus the body radius: the room a body takes beside the path,
whether from the formation's extent, the spawn layout or the centre's lag in a turn. The
path is subdivided so that no segment is longer than :data:`EXCURSION_STEP`; the nearest
vertex is found with a KD-tree and the distance taken exactly to the two segments beside
it. That is exact wherever the nearest segment touches the nearest vertex (a straight
path, any point beside a smooth path) and otherwise too large by at most
``sqrt(d^2 + h^2 / 4) - d`` (``h`` the step: under 3e-5 at ``d = 0.4``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ._model import block_rows

__all__ = ["EXCURSION_STEP", "map_clearance", "path_distance", "path_excursion"]

#: Longest segment of the subdivided centre path, map units.
EXCURSION_STEP = 0.005


def map_clearance(P: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """Minimum over samples and robots of the centre's distance to the nearest map edge
    (negative: outside the map). Subtract the body radius for the body's clearance."""
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    inside = np.minimum(P - lo, hi - P)  # (N, M, 2): distance to the nearer edge per axis
    return float(inside.min())


def _subdivide(path: np.ndarray, step: float) -> np.ndarray:
    """The polyline with every segment cut into pieces of at most ``step``."""
    seg = np.diff(path, axis=0)
    pieces = np.maximum(1, np.ceil(np.hypot(*seg.T) / step)).astype(int)
    first = np.repeat(np.cumsum(pieces) - pieces, pieces)  # index of each piece's segment start
    t = (np.arange(pieces.sum()) - first) / np.repeat(pieces, pieces)  # within segments
    start = np.repeat(path[:-1], pieces, axis=0)
    return np.concatenate([start + t[:, None] * np.repeat(seg, pieces, axis=0), path[-1:]])


def _segment_distance(Q: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Distance from the points ``Q (n, 2)`` to the segments ``A[i] B[i]``."""
    AB = B - A
    length2 = np.einsum("ij,ij->i", AB, AB)
    t = np.einsum("ij,ij->i", Q - A, AB) / np.where(length2 > 0, length2, 1.0)
    nearest = A + np.clip(t, 0.0, 1.0)[:, None] * AB
    return np.hypot(*(Q - nearest).T)


class _Path:
    """A polyline subdivided once, with the KD-tree of its vertices."""

    def __init__(self, path: np.ndarray, step: float) -> None:
        V = np.asarray(path, dtype=float).reshape(-1, 2)
        self.V = V if len(V) == 1 else _subdivide(V, step)
        self.tree = cKDTree(self.V)

    def distance(self, points: np.ndarray) -> np.ndarray:
        Q = np.asarray(points, dtype=float)
        return _distance(Q.reshape(-1, 2), self.V, self.tree).reshape(Q.shape[:-1])


def path_distance(points: np.ndarray, path: np.ndarray, step: float = EXCURSION_STEP) -> np.ndarray:
    """Distance of each of ``points (..., 2)`` from the polyline ``path (K, 2)`` (module
    docstring: exact beside the nearest vertex, within ``sqrt(d^2 + step^2/4) - d``)."""
    return _Path(path, step).distance(points)


def _distance(flat: np.ndarray, V: np.ndarray, tree: cKDTree) -> np.ndarray:
    if len(V) == 1:
        return np.hypot(*(flat - V[0]).T)
    _, k = tree.query(flat)
    before, after = np.maximum(k - 1, 0), np.minimum(k + 1, len(V) - 1)
    return np.minimum(
        _segment_distance(flat, V[before], V[k]), _segment_distance(flat, V[k], V[after])
    )


def path_excursion(
    P: np.ndarray, path: np.ndarray, times: np.ndarray, body: float
) -> tuple[float, float, float]:
    """The largest body excursion from ``path`` over samples and robots (centre distance
    plus ``body``), the time it happened, and the largest distance of the swarm centre
    from the path (its lag and corner cutting)."""
    samples = block_rows(P.shape[1])
    best, when, centre = -math.inf, math.nan, 0.0
    line = _Path(path, EXCURSION_STEP)
    for s in range(0, len(P), samples):
        B = P[s : s + samples]
        d = line.distance(B)  # (samples, M)
        i = int(np.argmax(d.max(axis=1)))
        if d[i].max() > best:
            best, when = float(d[i].max()), float(times[s + i])
        centre = max(centre, float(line.distance(B.mean(axis=1)).max()))
    return best + body, when, centre
