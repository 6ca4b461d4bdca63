"""Study stages after the runs: the tracking stage flies robots along stored paths.

The stage reads the stored paths of the solvers it names (``[tracking] solver = LABEL``
and ``solvers = [...]``), simulates the robot swarm along the first ``runs`` paths of
each from ``spawn_seeds`` spawn layouts, and stores one row per (path, spawn seed) in the
store's ``tracking`` table, so reports only read. Spawn seed 0 is the run's own seed;
seed ``k >= 1`` is derived from it. The row of spawn 0 of the first run of ``solver``
also keeps the trajectories (subsampled) for figures.

A run that kept a polyline (a sampling planner such as OMPL's BIT*, whose answer is the
polyline, ``extra["polyline"]``; the spline ``x`` is only fitted to it) is flown along the
polyline itself, as ``swarmpath track --path`` flies a polyline plan; any other along its
spline ``x``. Every path is flown, feasible or not: a flight along a plan that breaks d_safe (or the
map) fails whatever its bodies did (``passed`` is false), and a run with no path to fly
(a failed run) is stored as a failed flight (``flown`` false), never left out.

A row's judgement (see :func:`flight_row`): ``safe`` (every body kept
``safety_fraction * d_safe`` from every obstacle, stayed inside the map, robots apart, the
scenario's own d_safe, not the planning margin), ``passed`` (safe, the plan feasible, the
centre's RMS error below d_safe / 4), and ``max_excursion``, the largest body excursion
from the centre path, from which a planning margin is derived and checked by the report.
Rows stored by an earlier version of the stage (without ``passed``) are flown again.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from ._plan import track_layouts
from ._reading import read_runs, read_tracking
from ._studyfile import StudyConfig

__all__ = ["run_tracking_stage", "spawn_seed", "flight_row", "stored_path", "TRAJECTORY_SAMPLES"]

#: Time samples kept of the figure trajectories.
TRAJECTORY_SAMPLES = 400


def spawn_seed(run_seed: int, spawn: int) -> int:
    """The seed of spawn layout ``spawn`` of a path whose run had seed ``run_seed``."""
    if spawn == 0:
        return int(run_seed)
    seq = np.random.SeedSequence([int(run_seed) & (2**63 - 1), spawn])
    return int(seq.generate_state(1, np.uint64)[0] >> np.uint64(1))


def _trajectory(points: np.ndarray, result: Any) -> dict[str, Any]:
    step = max(1, math.ceil(len(result.times) / TRAJECTORY_SAMPLES))
    keep = np.r_[np.arange(0, len(result.times), step), len(result.times) - 1]
    keep = np.unique(keep)
    return {
        "path": points[:: max(1, len(points) // 1000)].tolist(),
        "times": result.times[keep].tolist(),
        "positions": result.positions[keep].tolist(),
    }


def _plan_row(problem: Any, run: Any) -> dict[str, Any]:
    """The figures of the plan a flight follows (the same whether it is flown or not)."""
    scn = problem.scenario
    feasible = run.get("feasible")
    feasible = feasible is not None and not pd.isna(feasible) and bool(feasible)
    extra = run.get("extra")
    polyline = isinstance(extra, dict) and "polyline" in extra
    return {
        "path_type": "polyline" if polyline else "spline",  # what the flight follows
        "path_feasible": bool(feasible and run.get("status") == "ok"),
        "path_clearance": float(run.get("clearance", np.nan)),
        "d_safe": float(scn.base_d_safe),
        "planned_margin": float(scn.d_safe) - float(scn.base_d_safe),
    }


def flight_row(problem: Any, run: Any, result: Any, fraction: float = 1.0) -> dict[str, Any]:
    """The stored figures of one flight: the simulation's row (its metrics, ``safe`` at
    ``fraction * d_safe`` among them), the plan's figures, and ``passed``: the flight was
    safe, along a feasible plan, with a centre RMS error below d_safe / 4. ``result``
    None: the run left nothing to fly (``flown`` false, a failed flight)."""
    plan = _plan_row(problem, run)
    if result is None:
        return plan | {"flown": False, "why": _why(run), "safe": False, "passed": False}
    m = result.metrics
    tracked = bool(m.centre_rms_error < plan["d_safe"] / 4)
    return (
        result.to_row()
        | plan
        | {
            "flown": True,
            "safety_fraction": float(fraction),
            "tracked": tracked,
            "passed": bool(m.safe and plan["path_feasible"] and tracked),
        }
    )


def _flown_keys(store: Any) -> set[tuple[str, str, int, int]]:
    """Keys of the stored rows this version of the stage wrote (rows with ``passed``)."""
    done = store.tracked()
    if not done:
        return done
    rows = read_tracking(store.path)
    if "passed" not in rows:
        return set()
    ok = rows[rows["passed"].notna()]
    run, spawn = ok["run"].astype(int), ok["spawn"].astype(int)
    return set(zip(ok["problem"], ok["solver"], run, spawn, strict=True))


def _params(stage: Any) -> Any:
    from planners.tracking import TrackingParams

    settings = {"robot_radius": stage.robot_radius} if stage.robot_radius else {}
    if stage.spawn_radius is not None:
        settings["spawn_radius"] = stage.spawn_radius
    return TrackingParams(**settings) if settings else None


def _unkept(extra: Any) -> bool:
    """An OMPL answer stored without its polyline (a store of an earlier version): its
    ``x`` is only a spline fitted to the answer, not the answer."""
    return (
        isinstance(extra, dict)
        and "ompl_exact" in extra
        and "polyline" not in extra
        and extra.get("polish_accepted") is not True
    )


def _why(run: Any) -> str:
    """Why a run left nothing to fly, as the row's ``why``."""
    status = str(run.get("status", "no path"))
    if status != "ok":
        return status
    if _unkept(run.get("extra")):
        return "its polyline was not stored (an earlier version): run the study again"
    return "no path found"


def stored_path(run: Any) -> dict[str, np.ndarray] | None:
    """What a stored run's flight follows: ``{"waypoints": (n, 2)}`` when the run kept a
    polyline (a sampling planner's answer, ``extra["polyline"]``, checked on reading),
    else ``{"x": spline}``; None if the run has no path (failed, no polyline found, or an
    OMPL answer stored without its polyline: the spline fitted to it is not flown)."""
    extra = run.get("extra")
    if run.get("status") != "ok" or _unkept(extra):
        return None
    if isinstance(extra, dict) and "polyline" in extra:
        line = np.asarray(extra["polyline"], dtype=float).reshape(-1, 2)
        return {"waypoints": line} if len(line) >= 2 else None
    if not isinstance(run.get("x"), list | np.ndarray):
        return None
    return {"x": np.asarray(run["x"], dtype=float)}


def _fly(problem: Any, run: Any, seeds: list[int], stage: Any, params: Any) -> tuple:
    """The flights along a stored run's path (its polyline or its spline) from the spawn
    layouts of ``seeds``, flown together (``(None, [None, ...])`` if it has none)."""
    path = stored_path(run)
    if path is None:
        return None, [None] * len(seeds)
    return track_layouts(
        problem,
        **path,
        seeds=seeds,
        robots=stage.robots,
        speed=stage.speed,
        params=params,
        safety_fraction=stage.safety_fraction,
    )


def _path_rows(problem: Any, key: tuple, run: Any, stage: Any, params: Any, todo: list) -> list:
    """The rows of the flights along one stored path from the spawn layouts ``todo``; the
    row of layout 0 of the first run of ``stage.solver`` keeps the trajectories."""
    seeds = [spawn_seed(int(run["seed"]), k) for k in todo]
    points, results = _fly(problem, run, seeds, stage, params)
    rows = []
    for k, result in zip(todo, results, strict=True):
        row = flight_row(problem, run, result, stage.safety_fraction)
        if result is not None and k == 0 and key[1] == stage.solver and key[2] == 0:
            row["trajectory"] = _trajectory(points, result)
        rows.append((*key, k, row))
    return rows


def run_tracking_stage(config: StudyConfig, store: Any) -> int:
    """Fly the stored paths of the stage's solvers not yet flown; returns the number of
    rows written."""
    from scenarios import PathProblem

    stage = config.tracking
    params = _params(stage)
    done = _flown_keys(store)
    runs = read_runs(store.path)
    written = 0
    for spec in config.problems:
        problem = spec.build()
        if not isinstance(problem, PathProblem):
            continue  # not a path problem: nothing to fly
        rows = []
        for solver in stage.solvers:
            sel = runs[(runs["problem"] == spec.name) & (runs["solver"] == solver)]
            for _, run in sel.sort_values("run").head(stage.runs).iterrows():
                key = (spec.name, solver, int(run["run"]))
                todo = [k for k in range(stage.spawn_seeds) if (*key, k) not in done]
                if todo:
                    rows += _path_rows(problem, key, run, stage, params, todo)
        store.write_tracking(rows)
        written += len(rows)
    return written
