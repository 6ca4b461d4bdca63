"""The record of one ``swarmpath track`` flight: its metrics as JSON, and every robot's
trajectory in an ``.npz`` file beside it, so the safety figures can be recomputed
without this code.

The trajectory file (:data:`TRAJECTORY_FORMAT`) is a NumPy ``.npz`` archive of plain
arrays (no pickled objects: ``numpy.load(path)`` reads it with ``allow_pickle=False``):

============== ============ ===============================================================
name           shape        meaning
============== ============ ===============================================================
format         ()           the string ``"swarmpath-trajectories/1"``
times          (N,)         sample times, seconds (``0, dt, 2 dt, ...``)
positions      (N, M, 2)    every robot's centre at every sample
reference      (N, 2)       the reference ``x_d(t)`` of the swarm centre at every sample
speed          ()           the reference's speed along the path (arc length per second)
path           (K, 2)       the centre path flown: dense points of a spline plan, or the
                            waypoints of a polyline plan
robot_radius   ()           the robots' body radius (0: points)
min_separation ()           the gap between bodies below which robots count as too close
centers        (O, 2)       obstacle centres
radii          (O,)         obstacle radii
lower, upper   (2,)         the map's corners
d_safe         ()           the scenario's own safety distance (without a planning margin)
goal           (2,)         the goal of the reference
============== ============ ===============================================================

From them: a robot's clearance at a sample is ``|p - c| - r - robot_radius`` for each
obstacle; the JSON's ``min_clearance`` is its minimum over samples, robots and obstacles
(``keeps_d_safe``: at least ``d_safe``; ``safe`` adds the map edges, ``min_map_clearance``:
``min(p - lower, upper - p) - robot_radius``, and the robots' separation);
``max_excursion`` the largest distance of a robot from ``path`` plus ``robot_radius``;
``min_pair_distance`` the minimum distance
between two robots' centres; ``max_swarm_radius`` (``final_swarm_radius``) the largest
distance of a robot from the swarm centre ``positions.mean(axis=1)`` over the run (at
the last sample).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from planners import InputError
from planners.validation import json_scalar

__all__ = ["TRAJECTORY_FORMAT", "track_record", "trajectory_path", "write_trajectories"]

#: The ``format`` entry of a trajectory file.
TRAJECTORY_FORMAT = "swarmpath-trajectories/1"
#: Most centre-path points the track JSON itself holds (the trajectory file holds all).
JSON_PATH_POINTS = 500


def trajectory_path(json_path: str | Path) -> Path:
    """Where the trajectories of the track JSON ``json_path`` go: beside it, its name with
    ``.trajectories.npz`` for the ``.json`` (``t.json`` -> ``t.trajectories.npz``)."""
    p = Path(json_path)
    stem = p.name[: -len(".json")] if p.name.lower().endswith(".json") else p.name
    return p.with_name(stem + ".trajectories.npz")


def track_record(
    problem: Any,
    points: np.ndarray,
    result: Any,
    *,
    speed: float,
    path_type: str,
    trajectories: str | None,
) -> dict[str, Any]:
    """The flight as JSON-ready data: run settings, metrics and model parameters (the
    :meth:`~planners.tracking.TrackingResult.to_row`), the scenario, the reference
    ``speed``, ``d_safe`` and ``keeps_d_safe``, the plan's ``path_type``, up to
    :data:`JSON_PATH_POINTS` points of the centre path, and ``trajectories``: the name of
    the trajectory file (in the JSON's folder), or None."""
    scn = problem.scenario
    row = {k: json_scalar(v) for k, v in result.to_row().items()}
    row["scenario"] = scn.name
    row["path_type"] = path_type
    row["speed"] = float(speed)
    row["d_safe"] = float(scn.base_d_safe)  # the scene's own; the plan's margin apart
    row["planned_margin"] = float(scn.d_safe) - float(scn.base_d_safe)
    m = result.metrics
    row["keeps_d_safe"] = bool(m.min_clearance >= scn.base_d_safe and not m.diverged)
    P = np.asarray(points, dtype=float)
    keep = np.unique(np.r_[np.arange(0, len(P), max(1, len(P) // JSON_PATH_POINTS)), len(P) - 1])
    row["path"] = P[keep].tolist()  # the goal always kept
    row["trajectories"] = trajectories
    if trajectories is not None:
        row["trajectory_format"] = TRAJECTORY_FORMAT
    return row


def write_trajectories(
    path: str | Path, problem: Any, points: np.ndarray, result: Any, *, speed: float
) -> Path:
    """Write the flight's trajectories to ``path`` (an ``.npz``, see the module docstring);
    a failure is one :class:`InputError` line."""
    scn = problem.scenario
    arrays = {
        "format": np.array(TRAJECTORY_FORMAT),
        "times": np.asarray(result.times, dtype=float),
        "positions": np.asarray(result.positions, dtype=float),
        "reference": np.asarray(result.reference, dtype=float),
        "speed": np.array(float(speed)),
        "path": np.asarray(points, dtype=float),
        "robot_radius": np.array(float(result.params.robot_radius)),
        "min_separation": np.array(float(result.params.min_separation)),
        "centers": np.asarray(scn.centers, dtype=float).reshape(-1, 2),
        "radii": np.asarray(scn.radii, dtype=float).reshape(-1),
        "lower": np.asarray(scn.lower, dtype=float),
        "upper": np.asarray(scn.upper, dtype=float),
        "d_safe": np.array(float(scn.base_d_safe)),
        "goal": np.asarray(scn.goal, dtype=float),
    }
    out = Path(path)
    try:  # uncompressed: floats barely compress, and a large flight is written in one pass
        with out.open("wb") as f:
            np.savez(f, **arrays)
    except OSError as exc:
        raise InputError(f"cannot write {out}: {exc.strerror or exc}") from None
    return out
