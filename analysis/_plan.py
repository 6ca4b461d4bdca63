"""Plan a path on a scenario and track it with a swarm: the library side of
``swarmpath plan`` and ``swarmpath track``."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planners import InputError, OptimizeResult, make_solver

__all__ = ["PlanOutcome", "plan", "plan_record", "load_plan", "track", "TRACK_SPEED"]

#: Default reference speed along the centre path (map units per second).
TRACK_SPEED = 1.0


@dataclass(frozen=True)
class PlanOutcome:
    """A planned path: the problem, the solver's result and the exact path figures."""

    problem: Any
    result: OptimizeResult
    metrics: dict[str, Any]
    params: dict[str, Any]


def plan(
    scenario: str | Any,
    solver: str,
    *,
    seed: int | None,
    fitness: str = "paper",
    **params: Any,
) -> PlanOutcome:
    """Plan a path through ``scenario`` (library name, file path or :class:`Scenario`)."""
    from scenarios import Scenario, SplinePathProblem, load_scenario

    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    problem = SplinePathProblem(scn, fitness=fitness)
    solve = make_solver(solver, **params)
    result = solve.solve(problem, rng=seed)
    full = solve.params() if hasattr(solve, "params") else dict(params)
    return PlanOutcome(problem, result, problem.metrics(result.x), full)


def _finite_or_none(v: Any) -> Any:
    if isinstance(v, np.generic):
        v = v.item()
    return v if not isinstance(v, float) or math.isfinite(v) else None


def plan_record(out: PlanOutcome) -> dict[str, Any]:
    """The plan as JSON-ready data (the ``--json`` file of ``swarmpath plan``)."""
    res, m = out.result, out.metrics
    K, T = out.problem.decode(res.x)
    record: dict[str, Any] = {
        "scenario": out.problem.scenario.name,
        "scenario_source": out.problem.scenario.source,
        "fitness_kind": out.problem.fitness,
        "solver": res.solver,
        "seed": res.seed,
        "knots": K.tolist(),
        "tangents": T.tolist(),
        "x": np.asarray(res.x).tolist(),
        "length": m["length"],
        "clearance": m["clearance"],
        "d_safe": out.problem.scenario.d_safe,
        "feasible": m["feasible"],
        "fitness": m["fitness"],
        "nfev": res.nfev,
        "nit": res.nit,
        "wall_time_s": res.wall_time_s,
        "history": [_finite_or_none(float(v)) for v in res.history],
        "optimal_length": m["optimal_length"],
        "optimality_gap": m["optimality_gap"],
        "max_curvature": m["max_curvature"],
        "bending_energy": m["bending_energy"],
        "success": res.success,
        "message": res.message,
        "params": {k: list(v) if isinstance(v, tuple) else v for k, v in out.params.items()},
    }
    refine = {
        k[len("refine_") :] if k.startswith("refine_") else k: v for k, v in res.extra.items()
    }
    if refine:
        record["refine"] = {k: _finite_or_none(v) for k, v in refine.items()}
    return {k: _finite_or_none(v) for k, v in record.items()}


def load_plan(path: str | Path) -> tuple[Any, np.ndarray]:
    """Read a plan JSON written by ``swarmpath plan --json``: (problem, particle x)."""
    from scenarios import SplinePathProblem, load_scenario

    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise InputError(f"--path {path}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise InputError(
            f"--path {path}: not valid JSON ({exc.msg} at line {exc.lineno})"
        ) from None
    for key in ("scenario", "knots", "tangents"):
        if key not in data:
            raise InputError(f"--path {path}: {key}: missing required key")
    source = data.get("scenario_source", "")
    name = (
        source[len("library:") :] if source.startswith("library:") else source or data["scenario"]
    )
    scn = load_scenario(name)
    problem = SplinePathProblem(scn, fitness=data.get("fitness_kind", "paper"))
    try:
        K = np.asarray(data["knots"], dtype=float)
        T = np.asarray(data["tangents"], dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"--path {path}: knots/tangents: must be lists of [x, y]") from None
    want = (scn.n_splines + 1, 2)
    if K.shape != want or T.shape != want or not (np.isfinite(K).all() and np.isfinite(T).all()):
        raise InputError(f"--path {path}: knots/tangents: must be finite with shape {want}")
    return problem, problem.encode(K, T)


def track(
    problem: Any,
    x: np.ndarray,
    *,
    robots: int = 6,
    seed: int | None = None,
    speed: float = TRACK_SPEED,
    method: str = "rk4",
    dt: float = 0.02,
    params: Any = None,
) -> tuple[np.ndarray, Any]:
    """Simulate ``robots`` robots following the planned path ``x`` of ``problem``.

    The reference moves along the path at constant ``speed`` by arc length (a dense
    polyline of the spline, 400 points per segment). Returns (path points, result).
    """
    from planners import PathReference, simulate

    points = problem.sample(x, 400)
    ref = PathReference.from_points(points, speed=speed)
    scn = problem.scenario
    result = simulate(
        ref,
        robots=robots,
        rng=seed,
        dt=dt,
        method=method,
        params=params,
        centers=scn.centers,
        radii=scn.radii,
    )
    return points, result
