"""The shortest path of each route class, and splines fitted to such paths.

:func:`k_shortest_routes` searches the tangent visibility graph of ``_optimum`` lifted to route
classes (the homology-augmented graph): a state is a node together with the winding vector of
the partial path from the start, A* settles states in order of length (plus the exact
distance to go in the graph without classes), and every new
winding vector at the goal is the shortest graph path of one more class. :func:`fit_spline`
turns such a polyline into a particle of :class:`~scenarios.SplinePathProblem`, a seed for the
swarms or for the IPOPT polish. :func:`problem_routes` caches a problem's routes, and
:func:`optimal_routes` names the classes whose shortest path is an exact optimum.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.sparse.csgraph import dijkstra

from planners.validation import InputError, integer

from ._optimum import _check_inputs
from ._routes import _TWO_PI, _array, _swept, polyline_route, route_windings
from ._tangent_graph import tangent_graph

__all__ = [
    "Route",
    "k_shortest_routes",
    "fit_spline",
    "problem_routes",
    "optimal_routes",
    "MAX_STATES",
]

#: Settled (node, class) states after which :func:`k_shortest_routes` gives up.
MAX_STATES = 200_000


@dataclass(frozen=True, eq=False)
class Route:
    """The shortest path of one route class, found by :func:`k_shortest_routes`.

    Attributes
    ----------
    length : float
        Exact length (segments plus arcs).
    points : ndarray, shape (n, 2)
        Dense polyline: the waypoints and arc samples (every point lies on the path, so the
        chords of an arc cut into its disk by at most ``R * arc_step**2 / 8``).
    signature : str
        Its :func:`polyline_route` signature.
    windings : ndarray, shape (K,)
        The winding numbers behind the signature.
    """

    length: float
    points: np.ndarray
    signature: str
    windings: np.ndarray


def _edge_sweeps(graph: Any) -> np.ndarray:
    """Angle (E, O) swept around every centre by every edge, traversed from ``eu`` to ``ev``.

    A counter-clockwise arc from ``u`` to ``v`` on circle ``i`` lies to the right of its chord
    ``u -> v``; it sweeps the chord's angle plus ``2 pi`` around the centres in the region
    between them (inside disk ``i``, right of the chord), and exactly its sweep around ``C_i``.
    """
    P, C = graph.P, graph.C
    u = P[graph.eu][:, None, :] - C
    v = P[graph.ev][:, None, :] - C
    cross = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    dot = u[..., 0] * v[..., 0] + u[..., 1] * v[..., 1]
    sweep = np.arctan2(cross, dot)
    n_seg = graph.seg_u.size
    if graph.arc_c.size:
        ci = graph.arc_c
        inside = np.linalg.norm(C[None, :, :] - C[ci][:, None, :], axis=-1) < graph.R[ci][:, None]
        # cross(u - c, v - c) = cross(v - u, c - u): the same sign tells the side of the chord,
        # signbit so that atan2(-0, -1) = -pi gets its 2 pi as well.
        arcs = sweep[n_seg:]
        arcs += _TWO_PI * (inside & np.signbit(cross[n_seg:]))
        arcs[np.arange(ci.size), ci] = graph.arc_sw
    return sweep


def _trace(graph: Any, edges: list[int], signs: list[bool], arc_step: float) -> np.ndarray:
    """Dense polyline along edges (``signs``: traversed from ``eu`` to ``ev``)."""
    P, C, R = graph.P, graph.C, graph.R
    n_seg = graph.seg_u.size
    first = graph.eu[edges[0]] if signs[0] else graph.ev[edges[0]]
    pieces = [P[first][None]]
    for e, fwd in zip(edges, signs, strict=True):
        a, b = (graph.eu[e], graph.ev[e]) if fwd else (graph.ev[e], graph.eu[e])
        if e < n_seg:
            pieces.append(P[b][None])
            continue
        k = e - n_seg
        m = max(2, int(np.ceil(graph.arc_sw[k] / arc_step)) + 1)
        th = graph.arc_a0[k] + np.linspace(0.0, graph.arc_sw[k], m)
        if not fwd:
            th = th[::-1]
        ci = graph.arc_c[k]
        pts = C[ci] + R[ci] * np.stack([np.cos(th), np.sin(th)], axis=1)
        pts[0], pts[-1] = P[a], P[b]
        pieces.append(pts[1:])
    return np.vstack(pieces)


def _check_route_options(k: Any, arc_step: Any, max_states: Any) -> None:
    where = "k_shortest_routes"
    integer(k, where, "k", minimum=1)
    integer(max_states, where, "max_states", minimum=1)
    if not (isinstance(arc_step, int | float) and 0 < arc_step <= 1):
        raise InputError(f"{where}: arc_step must be in (0, 1], got {arc_step!r}")


def _route_scene(scenario: Any, use_bounds: bool) -> tuple[Any, ...] | None:
    """``s, g, C, R, ends, graph``: the ends, the inflated disks (of positive radius) and
    their tangent graph; None when an end is infeasible or the graph has no edge."""
    box = (scenario.lower, scenario.upper) if use_bounds else (None, None)
    s, g, C_all, r_all, d_safe, lower, upper = _check_inputs(
        scenario.start, scenario.goal, scenario.centers, scenario.radii, scenario.d_safe, *box
    )
    R_all = r_all + d_safe
    keep = R_all > 0.0
    C, R = C_all[keep], R_all[keep]
    scale = max(1.0, float(np.max(np.abs(np.vstack([s, g, C])))), float(np.max(R, initial=0)))
    tol = 1e-9 * scale
    ends = np.stack([s, g])
    if lower is not None and np.any((ends < lower - tol) | (ends > upper + tol)):
        return None
    if C.shape[0] and np.any(np.linalg.norm(ends[:, None] - C, axis=-1) < R - tol):
        return None
    graph = tangent_graph(ends, C, R, lower, upper, tol)
    if graph.eu.size == 0:
        return None
    return s, g, C, R, ends, graph


def _incidence(graph: Any) -> tuple[np.ndarray, ...]:
    """Incidence lists: edge e leaves eu forwards and ev backwards. ``bounds[n]`` to
    ``bounds[n + 1]`` index node ``n``'s edges, their direction and far node."""
    ends_e = np.concatenate([graph.eu, graph.ev])
    order = np.argsort(ends_e, kind="stable")
    bounds = np.searchsorted(ends_e[order], np.arange(len(graph.P) + 1))
    n_e = graph.eu.size
    inc_edge = order % n_e
    inc_fwd = order < n_e
    inc_to = np.where(inc_fwd, graph.ev[inc_edge], graph.eu[inc_edge])
    return bounds, inc_edge, inc_fwd, inc_to


def _class_search(
    graph: Any, sweeps: np.ndarray, ref: np.ndarray, k: int, max_states: int
) -> tuple[list[tuple[float, int]], list[int], list[int], list[bool]]:
    """A* over (node, winding vector) states from the start (node 0): the ``(cost, state)``
    of the first ``k`` classes reaching the goal (node 1), and every state's parent, edge and
    direction.

    The heuristic is a node's exact distance to the goal in the graph itself (one Dijkstra of
    scipy's, without classes): a lower bound on every lifted path from there, and consistent,
    so states are settled in order of cost plus distance to go and goal states in order of
    cost, as Dijkstra would (the classes come out shortest first), while only the states that
    can lie on a short route are settled: for 4 classes 57 states popped on ``paper`` and 143
    on ``cluttered``, where Dijkstra popped 3,344 and 7,311 (0.09 and 0.18 CPU-s, now 0.02).
    """
    bounds, inc_edge, inc_fwd, inc_to = _incidence(graph)
    matrix, _ = graph.matrix()
    to_go = dijkstra(matrix, directed=False, indices=1)  # inf: cut off from the goal
    # States: node, accumulated sweep vector, parent state, edge and direction taken.
    s_node, s_theta, s_parent, s_edge, s_fwd = [0], [np.zeros(ref.shape[1])], [-1], [-1], [True]
    s_cost = [0.0]
    best: dict[tuple[int, bytes], float] = {}
    settled: set[tuple[int, bytes]] = set()
    heap = [(float(to_go[0]), 0)]
    found: list[tuple[float, int]] = []
    goal_keys: set[bytes] = set()
    while heap and len(found) < k and len(settled) < max_states:
        _, sid = heapq.heappop(heap)
        node, cost = s_node[sid], s_cost[sid]
        key = (node, np.rint((s_theta[sid] - ref[node]) / _TWO_PI).astype(np.int64).tobytes())
        if key in settled:
            continue
        settled.add(key)
        if node == 1:
            if key[1] not in goal_keys:
                goal_keys.add(key[1])
                found.append((cost, sid))
            continue  # a route through the goal is never the shortest of its class
        lo, hi = bounds[node], bounds[node + 1]
        if lo == hi:
            continue
        e, fwd, to = inc_edge[lo:hi], inc_fwd[lo:hi], inc_to[lo:hi]
        theta = s_theta[sid] + np.where(fwd[:, None], sweeps[e], -sweeps[e])
        keys = np.rint((theta - ref[to]) / _TWO_PI).astype(np.int64)
        new_cost = cost + graph.ew[e]
        priority = new_cost + to_go[to]
        for j in range(e.size):  # the neighbours of one node: a handful
            nk = (int(to[j]), keys[j].tobytes())
            if nk in settled or not priority[j] < math.inf or new_cost[j] >= best.get(nk, math.inf):
                continue
            best[nk] = float(new_cost[j])
            s_node.append(int(to[j]))
            s_theta.append(theta[j])
            s_cost.append(float(new_cost[j]))
            s_parent.append(sid)
            s_edge.append(int(e[j]))
            s_fwd.append(bool(fwd[j]))
            heapq.heappush(heap, (float(priority[j]), len(s_node) - 1))
    return found, s_parent, s_edge, s_fwd


def k_shortest_routes(
    scenario: Any,
    k: int,
    *,
    use_bounds: bool = True,
    arc_step: float = 0.02,
    max_states: int = MAX_STATES,
) -> list[Route]:
    """The ``k`` shortest feasible paths of pairwise distinct route classes.

    Parameters
    ----------
    scenario : Scenario
        Anything with ``start, goal, centers, radii, d_safe, lower, upper``.
    k : int
        Number of classes, ``>= 1``.
    use_bounds : bool, optional
        Keep the paths inside the scenario's bounds (default).
    arc_step : float, optional
        Angular step (radians) of the arc samples in ``Route.points``.
    max_states : int, optional
        Give up after settling this many (node, class) states.

    Returns
    -------
    list of Route
        Shortest first; the first is :func:`~scenarios.scenario_optimum`'s path. Fewer than
        ``k`` when the scene has fewer classes within reach of ``max_states``; empty when no
        feasible path exists.

    Notes
    -----
    Each route is the shortest path of its class in the tangent visibility graph, which
    contains the shortest (taut) path of every class, so it is the exact shortest feasible
    path of that class. Classes are told apart by the winding vector around every inflated
    disk's centre; for feasible paths that is the same as telling their signatures apart.
    """
    _check_route_options(k, arc_step, max_states)
    scene = _route_scene(scenario, use_bounds)
    if scene is None:
        return []
    s, g, C, R, ends, graph = scene
    sweeps = _edge_sweeps(graph)  # (E, O)
    # The reference angle of every node: swept by the straight segment from the start.
    ref, _ = _swept(np.broadcast_to(s, graph.P.shape), graph.P, C, 0.0)  # (N, O)
    found, s_parent, s_edge, s_fwd = _class_search(graph, sweeps, ref, k, max_states)

    routes = []
    for cost, sid in found:
        edges, signs = [], []
        while s_parent[sid] >= 0:
            edges.append(s_edge[sid])
            signs.append(s_fwd[sid])
            sid = s_parent[sid]
        pts = _trace(graph, edges[::-1], signs[::-1], arc_step) if edges else ends[:1].copy()
        windings = route_windings(pts[None], C, R, s, g)[0]
        routes.append(Route(cost, pts, polyline_route(scenario, pts)[0], windings))
    return routes


# ----------------------------------------------------------------------------- spline fit


def _at(cum: np.ndarray, P: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points at arc lengths ``s`` along the polyline ``P`` with cumulative lengths ``cum``."""
    return np.stack([np.interp(s, cum, P[:, 0]), np.interp(s, cum, P[:, 1])], axis=-1)


def fit_spline(problem: Any, polyline: np.ndarray, *, window: float = 0.05) -> np.ndarray:
    """A spline particle that follows a polyline: a seed for the swarms or for IPOPT.

    The ``S + 1`` knots are placed at equal arc length along the polyline (the first and
    last are the problem's start and goal). The tangent at a knot points along the polyline
    there (the chord between the points ``window * L / S`` of arc length before and after it)
    and its magnitude is the mean, over the knot's one or two segments, of the segment's
    chord length divided by ``cos^2(phi / 4)``, ``phi`` the segment's turning angle between
    its end directions. For a straight segment that is the chord (uniform speed); for a
    circular arc it is the Hermite tangent that reproduces the arc to within ``1e-3`` of its
    radius for ``phi <= pi / 2``.

    Parameters
    ----------
    problem : SplinePathProblem
    polyline : array_like, shape (n, 2)
        The path, from the problem's start to its goal, ``n >= 2``.
    window : float, optional
        Half-width of the direction estimate, as a fraction of a segment's arc length.

    Returns
    -------
    ndarray, shape (problem.dim,)
        The particle, clipped into the problem's bounds.
    """
    where = "fit_spline"
    P = _array(polyline, where, "polyline", ndim=2)
    if P.shape[-1] != 2 or P.shape[0] < 2:
        raise InputError(f"{where}: polyline must have shape (n >= 2, 2), got {P.shape}")
    if not (isinstance(window, int | float) and 0 < window <= 0.5):
        raise InputError(f"{where}: window must be in (0, 0.5], got {window!r}")
    scn, S = problem.scenario, problem.n_splines
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    P = P[np.r_[True, seg > 0]]  # drop repeated points
    if P.shape[0] < 2:
        raise InputError(f"{where}: polyline has zero length")
    cum = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]
    L = float(cum[-1])
    s = np.linspace(0.0, L, S + 1)
    K = _at(cum, P, s)
    K[0], K[-1] = scn.start, scn.goal
    h = window * L / S
    d = _at(cum, P, np.minimum(s + h, L)) - _at(cum, P, np.maximum(s - h, 0.0))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    chord = np.linalg.norm(np.diff(K, axis=0), axis=1)
    cos_phi = np.clip(np.sum(d[:-1] * d[1:], axis=1), -1.0, 1.0)
    phi = np.arccos(cos_phi)
    mag = chord / np.cos(phi / 4.0) ** 2  # (S,)
    knot_mag = np.r_[mag[0], 0.5 * (mag[:-1] + mag[1:]), mag[-1]]
    x = problem.encode(K, d * knot_mag[:, None])
    return np.clip(x, problem.lower, problem.upper)


def problem_routes(problem: Any, k: int) -> list[Route]:
    """:func:`k_shortest_routes` of ``problem.scenario``, cached per problem object and ``k``
    (the last few problems): a study polishes many runs of one problem."""
    cached = _ROUTES.get(id(problem))
    if cached is None or cached[0] is not problem:
        if len(_ROUTES) >= _CACHED_PROBLEMS:
            del _ROUTES[next(iter(_ROUTES))]  # the oldest
        cached = _ROUTES[id(problem)] = (problem, {})
    if k not in cached[1]:
        cached[1][k] = k_shortest_routes(problem.scenario, k)
    return cached[1][k]


def optimal_routes(problem: Any) -> frozenset[str]:
    """The route classes whose shortest path is an exact optimum (cached per problem
    object): the optimum's class, and any other class as short to 1e-9 of its length. A
    scene symmetric about the start-goal line (``single-disk``) has two, and which one a
    shortest-path search returns is a matter of the last bits of a sum."""
    routes = problem_routes(problem, _TIED_CLASSES)
    best = routes[0].length if routes else float("inf")
    return frozenset(r.signature for r in routes if r.length <= best * (1.0 + 1e-9))


#: How many route classes are looked at for a tie with the optimum's.
_TIED_CLASSES = 4
_CACHED_PROBLEMS = 64
_ROUTES: dict[int, tuple[Any, dict[int, list[Route]]]] = {}
