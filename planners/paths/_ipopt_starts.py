"""Where the polish of a spline path starts, which starts it may skip, and where it goes
when a start fails: the capabilities :class:`~scenarios.SplinePathProblem` offers
:class:`planners.Polished` (``GlobalStarts``, ``StartBounds``) and its retry on more splines.

- :func:`graph_starts`: splines fitted to the visibility graph's shortest routes of distinct
  classes, so a swarm's route is never the only one polished (``IpoptSettings.graph_routes``).
- :func:`start_bounds`: no certified path of a route class is shorter than the class's exact
  shortest path (the graph's), so the polish tries the shortest class first and skips starts
  that cannot win (``IpoptSettings.prune``).
- :func:`retry_due`: whether a failed polish is tried again on more splines, decided here
  only, on facts: the retry is asked for, fits the splines, and the polish was not stopped
  by its budget (:class:`planners.PolishBudget`), which caps the retry; :func:`retry_finer`:
  the retry.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from planners import Polish, PolishBudget
from scenarios import MAX_SPLINES, fit_spline, optimal_routes, problem_routes, spline_route

from ._ipopt_polish import polish_path

__all__ = ["graph_starts", "retry_due", "retry_finer", "start_bounds"]


def graph_starts(
    problem: Any, settings: Any, chosen: np.ndarray
) -> tuple[list[tuple[str, np.ndarray, int | None]], dict[str, Any]]:
    """Starts of the polish beyond the base's ``chosen`` ones (``(m, dim)``, its best
    first), and figures about the base (:class:`planners.GlobalStarts`).

    The starts are splines fitted to the visibility graph's ``settings.graph_routes``
    shortest routes of distinct classes, labelled ``"graph route i"`` (``i``: the rank, 1 the
    shortest), each with the index of the start in ``chosen`` of the same class (None: a
    class no start covers); of two starts of one class the second is polished only when the
    first's polish failed. The figures: ``swarm_route_optimal``, whether the base's best is
    in an optimal route class (:func:`scenarios.optimal_routes`).
    """
    covered = spline_route(problem, np.asarray(chosen, dtype=float))
    info = {"swarm_route_optimal": bool(covered[0] in optimal_routes(problem))}
    g = int(settings.graph_routes)
    if g <= 0:
        return [], info
    routes = problem_routes(problem, max(g, 4))[:g]  # 4: the routes optimal_routes looks at
    starts = [
        (f"graph route {i}", fit_spline(problem, r.points), _index(covered, r.signature))
        for i, r in enumerate(routes, start=1)
    ]
    return starts, info


def start_bounds(problem: Any, settings: Any, X: np.ndarray, k: int) -> np.ndarray:
    """Lower bounds ``(m,)`` on the length a certified polish from each start in ``X`` can
    reach (:class:`planners.StartBounds`): the exact shortest length of the start's route
    class, from the graph's ``k`` shortest classes (cached per problem); a class not among
    them gets the longest of theirs (the search lists classes shortest first, so every other
    class is at least as long), or ``inf`` when the graph lists fewer than ``k``: it then
    lists every class with a feasible path, and the start (which crosses a disk as no
    feasible path does) is not polished (on ``corridor`` such swarm starts cost 0.3-2.7
    CPU-s a plan, failing or retried, for no shorter path).

    The bound holds for a polish that stays in its start's class. IPOPT's iterates are not
    confined to it, so this is a heuristic, measured: on the 24 scenes of
    ``tests/benchmarks/bench_scenes.py`` (4 graph routes and 2 VPSO results each) 131 of 136
    certified polishes (retries on 10 splines included) ended in their start's class, and 4
    ended shorter than its bound: splines fitted to routes that loop round a disk (0.2
    inside it) or a swarm's loop, moved into a shorter class (two into the optimum's), whose
    own start is polished before them. ``-inf`` for every start when ``settings.prune`` is
    off, when the polish may leave the map (``keep_inside`` off: the graph's routes keep to
    it) or when no route exists.
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    routes = problem_routes(problem, k)
    if not routes or not settings.prune or not settings.keep_inside:
        return np.full(X.shape[0], -np.inf)
    # A class not listed: at least as long as the last listed, or, when the graph lists
    # fewer classes than asked (then every feasible one), no feasible path at all.
    other = routes[-1].length if len(routes) == k else np.inf
    length = {r.signature: r.length for r in routes}
    return np.array([length.get(c, other) for c in spline_route(problem, X)])


def retry_due(pol: Polish, settings: Any, n_splines: int, budget: PolishBudget | None) -> Any:
    """The settings of the retry on more splines of the failed polish ``pol`` of a path of
    ``n_splines``, or None when it is not due: it is due when ``settings.retry_finer`` asks
    for ``k > 1`` times the splines, ``k n_splines`` are at most ``MAX_SPLINES``, and the
    polish was not stopped by its budget, on the facts: the budget lowered its iteration cap
    (``budget.capped``) and IPOPT ended at it, or fewer than 2 evaluations are left after it.
    The retry is capped to what is left; a user's own ``max_iter``, however low, keeps it."""
    k = settings.retry_finer
    if pol.success or k <= 1 or k * n_splines > MAX_SPLINES:
        return None
    if budget is None:
        return settings
    at_cap = budget.capped and pol.extra.get("ipopt_status") == "Maximum_Iterations_Exceeded"
    left = budget.left(int(pol.nfev))
    if at_cap or not left.allows(2):
        return None
    return left.cap(settings)[0]


def retry_finer(
    problem: Any, failed: Polish, x0: np.ndarray, settings: Any, k: int, classes: int
) -> Polish:
    """The failed polish from ``x0`` tried again on ``k`` times the splines
    (``IpoptSettings.retry_finer``): from the graph's shortest path of ``x0``'s class (one of
    its ``classes`` shortest), fitted, or ``x0``'s own curve split when the graph does not
    list that class (not tried when the graph lists fewer than ``classes``: it then lists
    every feasible class, and ``x0``'s has no feasible path), with as many samples per
    segment (a refinement halves them; on
    ``hard-17``, whose gap the retry is for, 6 per segment failed where 12 certify). A success
    is a point of the finer problem (``Polish.problem``, and ``extra["segments"]``); the
    evaluations and iterations of both attempts are counted. Whether it is tried at all:
    :func:`retry_due`."""
    fine = problem.for_path(np.zeros(4 * k * problem.n_splines))
    listed = problem_routes(problem, classes)
    route = {r.signature: r for r in listed}.get(problem.route(x0))
    if route is None and len(listed) < classes:  # the graph lists every feasible class
        why = f"; not retried: its class has no feasible path (the graph has {len(listed)})"
        return replace(failed, message=failed.message + why)
    if route is not None:
        start, origin = fit_spline(fine, route.points), "its class's shortest path"
    else:
        start, origin = np.clip(problem.split(x0, k)[1], fine.lower, fine.upper), "its curve"
    again = polish_path(fine, start, settings)  # settings: capped by retry_due
    nfev, nit = failed.nfev + again.nfev, failed.nit + again.nit
    message = f"{failed.message}; on {fine.n_splines} splines from {origin}: {again.message}"
    extra = again.extra | {
        "build_s": failed.extra["build_s"] + again.extra["build_s"],
        "rounds": failed.extra["rounds"] + again.extra["rounds"],
    }
    if not again.success:
        return replace(failed, nfev=nfev, nit=nit, message=message, extra=extra)
    extra["segments"] = fine.n_splines
    return Polish(again.x, True, nfev, nit, message, extra, problem=fine)


def _index(items: list[str], item: str) -> int | None:
    """The first index of ``item`` in ``items``, None when absent."""
    return items.index(item) if item in items else None
