"""Plan a path on a scenario and track it with a swarm: the library side of
``swarmpath plan`` and ``swarmpath track``."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planners import (
    FinerPoints,
    InputError,
    OptimizeResult,
    make_solver,
    params_of,
    solve_checked,
)
from planners.validation import json_scalar

from ._planfile import scenario_digest

__all__ = ["PlanOutcome", "plan", "plan_record", "track", "track_layouts", "TRACK_SPEED"]
__all__ += ["check_track", "flight_failure", "map_diagonal"]
__all__ += ["TRACK_ROBOTS", "TRACK_METHOD", "TRACK_DT", "TRACK_MARGIN", "track_margin"]

#: Default reference speed along the centre path (map units per second).
TRACK_SPEED = 1.0
#: Defaults of :func:`track`: robots, integrator and time step.
TRACK_ROBOTS, TRACK_METHOD, TRACK_DT = 6, "rk4", 0.02
#: Default planning margin of ``swarmpath track`` (added to d_safe): the formation margin
#: measured from flights, the largest body excursion from the centre path of six robots of
#: radius 0.05 at speed 1 (0.442 over the paper-tracking study's flights), rounded up.
TRACK_MARGIN = 0.45


def track_margin(scenario: Any, margin: float = TRACK_MARGIN, *, tol: float = 0.005) -> float:
    """The margin to plan ``scenario`` with for a flight: ``margin`` if a feasible path keeps
    d_safe + margin, else the largest margin that leaves one (bisection on the exact
    optimum, ``tol`` below the limit), 0 if not even d_safe leaves one. A scene too narrow
    for the formation is still flown along a feasible path, closer than the margin asks."""
    from scenarios import scenario_optimum, with_margin

    def feasible(m: float) -> bool:
        return bool(np.isfinite(scenario_optimum(with_margin(scenario, m)).length))

    if margin <= 0 or feasible(margin):
        return float(max(margin, 0.0))
    if not feasible(0.0):
        return 0.0
    lo, hi = 0.0, float(margin)
    while hi - lo > tol / 2:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if feasible(mid) else (lo, mid)
    return max(0.0, math.floor(1000 * (lo - tol / 2)) / 1000)  # a round name: cluttered+m0.361


@dataclass(frozen=True)
class PlanOutcome:
    """A planned path: the problem, the solver's result and the exact path figures.

    ``polyline`` is the answer ``(n, 2)`` when it is a polyline (a sampling planner's
    ``result.solution`` that no polish replaced, :func:`scenarios.result_polyline`), and
    ``metrics`` are then its own (:func:`scenarios.polyline_metrics`); otherwise None and
    the metrics are those of the spline ``result.x``.
    """

    problem: Any
    result: OptimizeResult
    metrics: dict[str, Any]
    params: dict[str, Any]
    polyline: np.ndarray | None = None

    @property
    def path_type(self) -> str:
        """``"spline"`` or ``"polyline"`` (:data:`PATH_TYPES`)."""
        return "spline" if self.polyline is None else "polyline"


def plan(
    scenario: str | Any,
    solver: str,
    *,
    seed: int | None,
    fitness: str = "paper",
    **params: Any,
) -> PlanOutcome:
    """Plan a path through ``scenario`` (library name, file path or :class:`Scenario`)."""
    from scenarios import (
        Scenario,
        SplinePathProblem,
        load_scenario,
        polyline_metrics,
        result_polyline,
    )

    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    problem = SplinePathProblem(scn, fitness=fitness)
    solve = make_solver(solver, **params)
    result = solve_checked(solve, problem, rng=seed, where=f"solver {solver!r}")
    full = params_of(solve, params)
    polyline = result_polyline(result)
    if polyline is None:  # a refined polish's x has more splines (planners.paths._ipopt_refine)
        return PlanOutcome(problem, result, problem.for_path(result.x).metrics(result.x), full)
    polyline = polyline.copy()
    polyline.setflags(write=False)
    return PlanOutcome(problem, result, polyline_metrics(scn, polyline), full, polyline)


def plan_record(out: PlanOutcome) -> dict[str, Any]:
    """The plan as JSON-ready data (the ``--json`` file of ``swarmpath plan``).

    Both kinds of plan hold the scenario (name, source, digest), ``path_type``, the
    solver, seed and settings, and the exact figures of the path: ``length``,
    ``clearance`` (to the nearest obstacle surface), ``d_safe``, ``feasible``,
    ``optimal_length``, ``optimality_gap``, and its ``route`` class, measured as the
    study store measures a run. A spline plan adds ``segments`` (its splines: more than
    the scene's after a refined polish), ``knots``, ``tangents``, ``x``, its
    ``fitness``, curvature and bending energy (and ``polish``); a polyline plan adds
    ``waypoints``, ``map_clearance`` and ``extra`` (the planner's own figures).
    """
    from scenarios import SCENARIO

    res, m, problem = out.result, out.metrics, out.problem
    stored = SCENARIO.measure(problem, res)
    record: dict[str, Any] = {
        "scenario": problem.scenario.name,
        "scenario_source": _absolute_source(problem.scenario.source),
        "scenario_digest": scenario_digest(problem.scenario),
        "fitness_kind": problem.fitness,
        "path_type": out.path_type,
        "solver": res.solver,
        "seed": res.seed,
        **(_spline_fields(out) if out.polyline is None else _polyline_fields(out)),
        "length": m["length"],
        "clearance": m["clearance"],
        "d_safe": problem.scenario.d_safe,
        "feasible": m["feasible"],
        "nfev": res.nfev,
        "nit": res.nit,
        "wall_time_s": res.wall_time_s,
        "history": [json_scalar(float(v)) for v in res.history],
        "history_nfev": [int(n) for n in res.history_nfev],  # the exact history's axis
        "optimal_length": m["optimal_length"],
        "optimality_gap": m["optimality_gap"],
        "route": stored["route"],
        "optimal_route": stored["optimal_route"],
        "routes_visited": stored["routes_visited"],
        "success": res.success,
        "message": res.message,
        "params": {k: list(v) if isinstance(v, tuple) else v for k, v in out.params.items()},
    }
    polish = {k.removeprefix("polish_"): v for k, v in res.extra.items() if k.startswith("polish_")}
    if polish:
        polish["base_fun"] = res.extra.get("base_fun")
        record["polish"] = {k: json_scalar(v) for k, v in polish.items()}
    return {k: json_scalar(v) for k, v in record.items()}


def _spline_fields(out: PlanOutcome) -> dict[str, Any]:
    """What only a spline plan holds: the path's knots, tangents, particle and fitness."""
    m = out.metrics
    path = out.problem.for_path(out.result.x)
    K, T = path.decode(out.result.x)
    return {
        "segments": path.n_splines,
        "knots": K.tolist(),
        "tangents": T.tolist(),
        "x": np.asarray(out.result.x).tolist(),
        "fitness": m["fitness"],
        "max_curvature": m["max_curvature"],
        "bending_energy": m["bending_energy"],
    }


def _polyline_fields(out: PlanOutcome) -> dict[str, Any]:
    """What only a polyline plan holds: its waypoints and the planner's own figures."""
    assert out.polyline is not None
    extra = {k: json_scalar(v) for k, v in out.result.extra.items() if _scalar(v)}
    return {
        "waypoints": out.polyline.tolist(),
        "map_clearance": out.metrics["map_clearance"],
        "extra": extra,
    }


def _scalar(v: Any) -> bool:
    return isinstance(v, bool | int | float | str | np.generic) or v is None


def _absolute_source(source: str) -> str:
    """A scenario's source as a library name or an absolute file path (so a plan JSON can
    be tracked from any directory)."""
    if source.startswith("library:") or source in ("generated", "<memory>", "<string>"):
        return source
    return str(Path(source).resolve())


def track(
    problem: Any,
    x: np.ndarray | None = None,
    *,
    waypoints: np.ndarray | None = None,
    robots: int = TRACK_ROBOTS,
    seed: int | None = None,
    speed: float = TRACK_SPEED,
    method: str = TRACK_METHOD,
    dt: float = TRACK_DT,
    params: Any = None,
    safety_fraction: float = 1.0,
) -> tuple[np.ndarray, Any]:
    """Simulate ``robots`` robots following a planned path of ``problem``: the spline
    ``x``, or the polyline ``waypoints`` ``(n, 2)`` (give exactly one).

    The spawn layout is fitted inside the map, and the flight is ``metrics.safe`` when
    every body keeps ``safety_fraction`` times the scenario's own d_safe (``base_d_safe``,
    not a planning margin) from every obstacle, stays inside the map and the robots keep
    apart.

    The reference moves along the path at constant ``speed`` by arc length: along a dense
    polyline of the spline (400 points per segment), or along the polyline itself (exact:
    its velocity turns at each waypoint). A flight whose centre error or swarm radius
    exceeds the map's diagonal (the swarm left the map) is reported as diverged
    (``result.metrics.diverged``, see :func:`flight_failure`). Returns (the centre path's
    points, result).
    """
    from planners.tracking import simulate

    points, ref, kw = _flight(problem, x, waypoints, speed, safety_fraction)
    result = simulate(ref, robots=robots, rng=seed, dt=dt, method=method, params=params, **kw)
    return points, result


def track_layouts(
    problem: Any,
    x: np.ndarray | None = None,
    *,
    seeds: Any,
    waypoints: np.ndarray | None = None,
    robots: int = TRACK_ROBOTS,
    speed: float = TRACK_SPEED,
    method: str = TRACK_METHOD,
    dt: float = TRACK_DT,
    params: Any = None,
    safety_fraction: float = 1.0,
) -> tuple[np.ndarray, tuple[Any, ...]]:
    """:func:`track` from the spawn layout of each of ``seeds``, flown together
    (:func:`planners.tracking.simulate_layouts`: each result as :func:`track` gives it, to
    rounding). Returns (the centre path's points, the results in the order of ``seeds``)."""
    from planners.tracking import simulate_layouts

    points, ref, kw = _flight(problem, x, waypoints, speed, safety_fraction)
    results = simulate_layouts(
        ref, list(seeds), robots=robots, dt=dt, method=method, params=params, **kw
    )
    return points, results


def _flight(
    problem: Any, x: Any, waypoints: Any, speed: float, safety_fraction: float
) -> tuple[np.ndarray, Any, dict[str, Any]]:
    """The centre path's points, its reference and the scene's keywords of a flight."""
    from planners.tracking import PathReference

    if (x is None) == (waypoints is None):
        raise InputError("track: give exactly one of x (a spline) and waypoints (a polyline)")
    if waypoints is None:  # on the problem of x (a refined polish's has more splines)
        path = problem.problem_of(x) if isinstance(problem, FinerPoints) else problem
        points = path.sample(np.asarray(x, dtype=float), 400)
    else:
        points = np.asarray(waypoints, dtype=float)
    ref = PathReference.from_points(points, speed=speed)
    scn = problem.scenario
    kw = {
        "centers": scn.centers,
        "radii": scn.radii,
        "error_bound": map_diagonal(scn),
        "bounds": (scn.lower, scn.upper),
        "required_clearance": float(safety_fraction) * float(scn.base_d_safe),
    }
    return points, ref, kw


def map_diagonal(scenario: Any) -> float:
    """The diagonal of a scenario's map: the error bound of a flight over it."""
    return float(np.hypot(*(np.asarray(scenario.upper) - np.asarray(scenario.lower))))


def check_track(
    *,
    robots: int = TRACK_ROBOTS,
    method: str = TRACK_METHOD,
    dt: float = TRACK_DT,
    params: Any = None,
    **_: Any,
) -> None:
    """Refuse, before any work, a time step :func:`track` cannot integrate stably (one
    line, :func:`planners.tracking.check_step`). Other keywords of :func:`track` are
    ignored."""
    from planners.tracking import TrackingParams, check_step

    p = TrackingParams() if params is None else params
    check_step(float(dt), p, int(robots), method, where="track")


def flight_failure(result: Any) -> str | None:
    """Why a flight is no result (it diverged), as one line, or None."""
    m = result.metrics
    if not m.diverged:
        return None
    return (
        f"track: the flight diverged: centre error max {m.centre_max_error:.4g}, swarm "
        f"radius max {m.max_swarm_radius:.4g}, beyond the bound {m.error_bound:.4g} (the "
        f"map's diagonal) with {result.method} at dt {result.dt:g}; use a smaller --dt or "
        "other gains"
    )
