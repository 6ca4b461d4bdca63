"""A path given as a polyline, measured exactly: the answer of a sampling planner.

:func:`polyline_metrics` gives a polyline the figures :meth:`SplinePathProblem.metrics`
gives a spline path (length, exact clearance, feasibility, optimality gap, route class);
:func:`result_polyline` says whether a result's answer is such a polyline (an OMPL
planner's, ``planners.paths``) or its spline ``x``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planners import OptimizeResult
from planners.validation import InputError

from ._optimum import polyline_clearance, scenario_optimum
from ._routes import polyline_route
from ._scenario import FEASIBILITY_TOL

__all__ = ["polyline_metrics", "result_polyline"]


def result_polyline(result: OptimizeResult | Any) -> np.ndarray | None:
    """The polyline ``(n, 2)`` that is a result's answer, or None when the answer is the
    spline ``x``.

    A sampling planner answers with ``result.solution`` (its ``x`` is only a spline fitted
    to it); a polish that was accepted (``extra["polish_accepted"]``) replaces the answer
    by its certified spline ``x``, although the composite keeps the base's ``solution``.
    ``result`` is an :class:`~planners.OptimizeResult` or a record with its two fields
    (``solution``, ``extra``: None or a mapping), as a stored run read back is.
    """
    solution, extra = result.solution, result.extra or {}
    if solution is None or extra.get("polish_accepted") is True:
        return None
    return np.asarray(solution, dtype=float).reshape(-1, 2)


def polyline_metrics(scenario: Any, points: np.ndarray) -> dict[str, Any]:
    """Exact figures of a polyline path in a scenario.

    Parameters
    ----------
    scenario : Scenario
    points : array_like, shape (n, 2)
        The path, start to goal.

    Returns
    -------
    dict
        ``length`` (sum of the segments), ``clearance`` (exact distance to the nearest
        obstacle surface, :func:`~scenarios.polyline_clearance`), ``map_clearance`` (smallest
        distance of a vertex to the map's edges: the map is convex, so the vertices decide),
        ``reaches`` (starts at the start and ends at the goal, within ``1e-9`` of the scale),
        ``feasible`` (reaches, ``clearance >= d_safe - 1e-9`` and ``map_clearance >= -1e-12``, as
        for :class:`~scenarios.SplinePathProblem`),
        ``optimal_length`` and ``optimality_gap`` (``length / optimum - 1``, against
        :func:`~scenarios.scenario_optimum`), ``signature`` (its route class,
        :func:`~scenarios.polyline_route`) and ``n_points``. An empty polyline gives
        NaN figures, ``feasible`` False and an empty signature.
    """
    P = np.asarray(points, dtype=float)
    if P.size == 0:
        P = P.reshape(0, 2)
    if P.ndim != 2 or P.shape[1] != 2 or not np.all(np.isfinite(P)):
        raise InputError(f"polyline_metrics: points must be finite, shape (n, 2), got {P.shape}")
    opt = float(scenario_optimum(scenario).length)
    if P.shape[0] == 0:
        nan = math.nan
        return {
            "length": nan,
            "clearance": nan,
            "map_clearance": nan,
            "reaches": False,
            "feasible": False,
            "optimal_length": opt,
            "optimality_gap": nan,
            "signature": "",
            "n_points": 0,
        }
    length = float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())
    clear = float(polyline_clearance(P, scenario.centers, scenario.radii))
    inside = float(np.min(np.minimum(P - scenario.lower, scenario.upper - P)))
    scale = max(1.0, float(np.max(np.abs(np.r_[scenario.lower, scenario.upper]))))
    reaches = bool(
        np.all(np.abs(P[0] - scenario.start) <= 1e-9 * scale)
        and np.all(np.abs(P[-1] - scenario.goal) <= 1e-9 * scale)
    )
    feasible = bool(reaches and clear >= scenario.d_safe - FEASIBILITY_TOL and inside >= -1e-12)
    return {
        "length": length,
        "clearance": clear,
        "map_clearance": inside,
        "reaches": reaches,
        "feasible": feasible,
        "optimal_length": opt,
        "optimality_gap": length / opt - 1.0 if math.isfinite(opt) else math.nan,
        "signature": polyline_route(scenario, P)[0],
        "n_points": int(P.shape[0]),
    }
