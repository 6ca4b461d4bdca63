"""The IPOPT polish of a spline path: a smooth NLP with CasADi, and certified clearance.

This is the ``polish`` capability that :class:`scenarios.SplinePathProblem` offers (the
method ``"ipopt"``, settings :class:`~planners.paths.IpoptSettings`, which the problem hands
its polish to), and which :class:`planners.Polished` composes with any solver:
``pso+ipopt``, ``vpso+ipopt``, ``de+ipopt``, ``NAME+ipopt``.

A global search (PSO, VPSO, ...) finds a route, the homotopy class around the obstacles;
it rarely finds the shortest path of that class to better than a few percent. The polish
takes the search's best particle as the starting point of a smooth nonlinear program over
the same spline parameters and solves it with IPOPT (exact derivatives from CasADi).

The nonlinear program
---------------------
Variables: the particle itself (interior knots and tangents, :class:`scenarios.SplinePathProblem`),
within the problem's box (knots in the map, tangents within their bounds).

Objective::

    sum over segments of  sum_q w_q sqrt(|r'(t_q)|^2 + eps)          (Gauss-Legendre length)
    + smoothness * S * sum over segments of  integral |r'(t)|^2 dt / L

with ``eps = (1e-6 L / S)^2`` (a square root of zero has no derivative; the bias is below
1e-6 of the length) and ``L`` the start-goal distance. The second term is a convex quadratic
in the parameters, ``>= length^2 / L`` with equality at constant speed over the whole path.

Why ``smoothness`` defaults to 1, not to something small: the length alone is degenerate in
this parametrisation. A knot slides freely along a straight stretch and a tangent can shrink
to zero at a bend (a corner costs no length), so the minimisers form valleys and IPOPT hit its
iteration limit on most VPSO seeds of the ``paper`` scenario with weights 0 to 1e-2. The
speed term fixes the parametrisation (even knots, chord-sized tangents); at weight 1 IPOPT
converged from every seed tried, in 15-40 iterations, and the paths were longer than those of
weight 0.01 by about 3e-4 of their length (``single-disk``: 0.04 % above the exact optimum).

Constraints, with ``R_o = radius_o + d_safe`` and ``m`` the margin::

    |r_i(t_j) - c_o|^2 >= (R_o + m)^2       segment i, sample t_j, obstacle o
    |r(t_k) - c_k|^2   >= (R_k + m)^2       the certification points k (see below)
    lower + m <= r_i(t_j) <= upper - m      the path in the map at the samples (keep_inside)

The samples are ``t = 1/M, ..., M/M`` on every segment (so every interior knot), the goal
left out: start and goal are fixed.

Constraints only where they can bind
------------------------------------
IPOPT's time per iteration grows with the number of constraints (about 5 us each here:
the 1330 rows of ``cluttered`` cost 6 ms an iteration), and most pairs are far from binding.
So a solve carries every sample of segment ``s`` against obstacle ``o`` only when the inflated
disk (plus the margin) is within ``reach * L / S`` of the segment at the point the solve
starts from (the exact clearance of the segment, :func:`scenarios.clearance`), and against a
map edge near one of its samples. After each solve every omitted pair is checked; violated
ones, and the pairs within reach there, are added and IPOPT solves again
(:mod:`planners.paths._ipopt_polish`). A point accepted satisfies *every* constraint above, the
omitted ones inactive: a KKT point of the full program, and the exact clearance check that
certifies it is unchanged. From a far start the path IPOPT takes can differ, and so can the
local optimum (``tests/planners/paths/test_ipopt_nlp.py`` pins the fixed starts where it does
not). ``reach=1e9`` carries every pair.

The NLP's shape
---------------
Every constraint is a *slot*: a point ``r_s(t)`` of segment ``s`` (``t`` a parameter) and
``g = w |r_s(t) - c|^2 - (1 - w) 2 c . r_s(t)``, with ``w, c`` parameters too: ``w = 1`` a
disk (centre ``c``), ``w = 0`` a half-plane (a map edge, ``c`` half its inward normal); an
unused slot has the bounds ``(-inf, inf)``. Start, goal, ``1/L`` and ``eps`` are parameters
as well, so the symbolic program depends only on the number of splines, the slots per
segment (from ``_nlp_shape.CAPACITIES``, the smallest that holds the constraints) and the
settings that enter the expressions: its IPOPT solvers (:mod:`planners.paths._nlp_shape`) are
built once per such *shape* and process (0.08-0.2 s each) and serve every scene and every
certification round. The graph is CasADi ``SX`` (scalar expressions): nothing to ``expand``.

Certification and acceptance: :mod:`planners.paths._ipopt_polish`.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners import polisher

from ._nlp_shape import (
    _SLOT,
    _SPEED_EPS,
    CAPACITIES,
    NLPShape,
    capacity_for,
    coefficients,
    nlp_shape,
)

__all__ = ["PathNLP", "path_nlp", "default_settings"]


# ----------------------------------------------------------------------------- the NLP


@dataclass(frozen=True, eq=False)
class PathNLP:
    """The nonlinear program of one scene and settings (see the module docstring): its
    data, the sample points, and its IPOPT solvers by capacity (:meth:`shape`).

    Attributes
    ----------
    settings : planners.paths.IpoptSettings
        The settings (``margin``, ``rounds`` and ``routes`` set to 0, 0, 1: they only enter
        the bounds and the loops).
    n_splines, n_samples, n_obstacles : int
    head : ndarray, shape (6,)
        The parameters ``start, goal, 1/L, eps``.
    centers, inflated, lower, upper : ndarray
        Obstacle centres ``(O, 2)``, ``radius + d_safe`` ``(O,)``, the map ``(2,)`` each.
    sample_segment, sample_t : ndarray, shape (n_samples,)
        Where the fixed samples are.
    coefficients : ndarray, shape (4S, 2(S + 1))
        Knots and tangents (start, knots, goal, tangents) to power coefficients.
    """

    settings: Any
    n_splines: int
    n_samples: int
    n_obstacles: int
    head: np.ndarray
    centers: np.ndarray
    inflated: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    sample_segment: np.ndarray
    sample_t: np.ndarray
    coefficients: np.ndarray

    def shape(self, capacity: int) -> NLPShape:
        """The solvers with ``capacity`` slots per segment (built, or loaded, once)."""
        return nlp_shape(self.n_splines, capacity_for(capacity), _shape_settings(self.settings))

    def power(self, x: np.ndarray) -> np.ndarray:
        """The power coefficients ``(S, 4, 2)`` of the path ``x``."""
        S = self.n_splines
        x = np.asarray(x, dtype=float).ravel()
        knots = x[: 2 * (S - 1)].reshape(S - 1, 2)
        Z = np.vstack([self.head[0:2], knots, self.head[2:4], x[2 * (S - 1) :].reshape(S + 1, 2)])
        return (self.coefficients @ Z).reshape(S, 4, 2)

    def sample_points(self, x: np.ndarray) -> np.ndarray:
        """The fixed sample points ``(n_samples, 2)`` of the path ``x``."""
        C = self.power(x)[self.sample_segment]
        return np.einsum("nk,nkd->nd", self.sample_t[:, None] ** np.arange(4.0), C)

    def slack(self, x: np.ndarray, margin: float) -> np.ndarray:
        """``(n_samples, O + 4)``: how far each sample is inside the allowed region of each
        constraint (``sqrt(d^2) - (R + m)`` per obstacle, then the edges ``x >= lo + m``,
        ``x <= hi - m``, ``y >= lo + m``, ``y <= hi - m``); negative when violated."""
        P = self.sample_points(x)
        d = np.sqrt(((P[:, None, :] - self.centers) ** 2).sum(axis=-1)) - (self.inflated + margin)
        lo, hi = self.lower + margin, self.upper - margin
        edges = np.stack([P[:, 0] - lo[0], hi[0] - P[:, 0], P[:, 1] - lo[1], hi[1] - P[:, 1]], 1)
        if not self.settings.keep_inside:
            edges = np.full_like(edges, np.inf)
        return np.concatenate([d, edges], axis=1)

    def length(self, x: np.ndarray) -> float:
        """The quadrature length (with ``eps``) of the path ``x``, from the CasADi graph."""
        shape = self.shape(CAPACITIES[0])
        p = np.concatenate([self.head, np.zeros(_SLOT * self.n_splines * shape.capacity)])
        return float(shape.evaluate(x, p)[1])


def default_settings() -> Any:
    """The ``ipopt`` method's default settings, ``IpoptSettings()``: the class is found by
    the method's name (it is defined in :mod:`planners.paths._ipopt_settings`, which builds
    on this module and on the polish, and so cannot be imported here)."""
    return polisher("ipopt")()


def _fingerprint(problem: Any) -> tuple:
    """A hashable key of everything the NLP depends on (the scenario's geometry)."""
    scn = problem.scenario
    arrays = (scn.start, scn.goal, scn.lower, scn.upper, scn.centers, scn.radii)
    return (
        tuple(tuple(np.asarray(a, dtype=float).ravel().tolist()) for a in arrays),
        float(scn.d_safe),
        int(scn.n_splines),
    )


def path_nlp(problem: Any, settings: Any = None) -> PathNLP:
    """The (cached) :class:`PathNLP` of a :class:`scenarios.SplinePathProblem`.

    Made on first use for a scenario geometry and settings, then reused (an LRU cache of
    32). The fields ``IpoptSettings.NLP_FREE`` (``margin``, ``rounds``, ``routes``,
    ``graph_routes``, ``segments``, ``prune``, ``retry_finer``) only enter the bounds and the
    loops, so they share one (``PathNLP.settings`` holds them as ``NLP_FREE`` gives them).
    The solvers of a shape are built when a solve first needs it (0.08-0.2 s each; a polish
    usually needs one or two), and the build is reported apart (``polish_build_s``).
    """
    settings = settings or default_settings()
    settings = dataclasses.replace(settings, **type(settings).NLP_FREE)
    return _scene(_fingerprint(problem), settings)


@functools.lru_cache(maxsize=32)
def _scene(key: tuple, settings: Any) -> PathNLP:
    (start, goal, lower, upper, centers, radii), d_safe, S = key
    start, goal = np.array(start), np.array(goal)
    centers, radii = np.array(centers).reshape(-1, 2), np.array(radii)
    L = float(np.linalg.norm(goal - start))
    M = settings.samples_per_segment
    sseg, st = np.repeat(np.arange(S), M), np.tile(np.arange(1, M + 1) / M, S)
    head = np.concatenate([start, goal, [1.0 / L, (_SPEED_EPS * L / S) ** 2]])
    return PathNLP(
        settings=settings, n_splines=int(S), n_samples=int(sseg.size - 1),
        n_obstacles=int(radii.size), head=head, centers=centers, inflated=radii + d_safe,
        lower=np.array(lower), upper=np.array(upper),
        sample_segment=sseg[:-1], sample_t=st[:-1],  # the goal is fixed
        coefficients=coefficients(S),
    )  # fmt: skip


def _shape_settings(settings: Any) -> Any:
    """The settings with only the fields that enter the solvers left as given."""
    return dataclasses.replace(
        settings, margin=0.0, rounds=0, routes=1, graph_routes=0, capacity=1, samples_per_segment=1,
        keep_inside=True, reach=0.0, prune=True, retry_finer=1,
    )  # fmt: skip
