"""Plan files: reading back what ``swarmpath plan --json`` wrote (either kind of path),
checked against the scenario it names; every refusal is one :class:`InputError` line."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planners import InputError
from planners.validation import read_limited, shown

__all__ = ["LoadedPlan", "read_plan", "load_plan", "scenario_digest"]
__all__ += ["PATH_TYPES", "MAX_WAYPOINTS", "MAX_PLAN_BYTES"]


#: The kinds of path a plan holds (its ``path_type``): a string of Ferguson splines
#: (``knots``, ``tangents``), or a polyline (``waypoints``: a sampling planner's answer).
PATH_TYPES = ("spline", "polyline")
#: Most waypoints a polyline plan may hold.
MAX_WAYPOINTS = 100_000
#: Largest plan file read (bytes); a plan is a few kilobytes.
MAX_PLAN_BYTES = 1 << 24


def scenario_digest(scenario: Any) -> str:
    """A short SHA-256 of a scenario's content (its canonical TOML), stored in a plan so
    that a plan for a since-edited scenario is refused."""
    import hashlib

    from scenarios import scenario_to_toml

    return hashlib.sha256(scenario_to_toml(scenario).encode()).hexdigest()[:16]


def _read_plan(path: Path, where: str) -> dict[str, Any]:
    """The JSON object of a plan file, or one line saying why not."""
    raw = read_limited(path, MAX_PLAN_BYTES, "plan file", where=where)
    try:
        data = json.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError:
        raise InputError(f"{where}: not a text file") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except RecursionError:
        raise InputError(f"{where}: not a plan (JSON nested too deeply)") from None
    except ValueError as exc:  # an integer of more digits than Python converts
        raise InputError(f"{where}: not a plan ({shown(str(exc), 120)})") from None
    if not isinstance(data, dict):
        raise InputError(f"{where}: must hold a JSON object (a plan), got {type(data).__name__}")
    return data


def _plan_scenario(data: dict[str, Any], path: Path, where: str) -> Any:
    """The scenario a plan names, checked against its name and content digest."""
    from scenarios import load_scenario

    source = data.get("scenario_source", data.get("scenario"))
    if not isinstance(source, str) or not source:
        raise InputError(
            f"{where}: scenario_source: must be a scenario name or file, got {shown(source)}"
        )
    if source.startswith("library:"):
        name = source[len("library:") :]
    elif source.endswith(".toml"):
        name = str(path.parent / source)  # absolute stays absolute
    else:
        name = source
    try:
        scn = load_scenario(name)
    except InputError as exc:  # said with the plan that names it
        raise InputError(f"{where}: scenario_source: {exc}") from None
    except (OSError, ValueError) as exc:  # a name the file system refuses (a NUL byte)
        raise InputError(f"{where}: scenario_source: cannot load {shown(source)} ({exc})") from None
    named = data.get("scenario", scn.name)
    if named != scn.name:
        raise InputError(
            f"{where}: scenario: {shown(named)} disagrees with scenario_source {shown(source)}, "
            f"which holds scenario {scn.name!r}"
        )
    digest = data.get("scenario_digest")
    if digest is not None and digest != scenario_digest(scn):
        raise InputError(
            f"{where}: scenario {scn.name!r} ({shown(source)}) has changed since the plan was "
            "made; plan it again"
        )
    return scn


@dataclass(frozen=True, eq=False)
class LoadedPlan:
    """A plan read back (:func:`read_plan`): its problem and its path, either the spline
    particle ``x`` or the polyline ``waypoints`` ``(n, 2)`` (the other one is None)."""

    problem: Any
    x: np.ndarray | None = None
    waypoints: np.ndarray | None = None

    @property
    def path_type(self) -> str:
        """``"spline"`` or ``"polyline"`` (:data:`PATH_TYPES`)."""
        return "spline" if self.waypoints is None else "polyline"


def read_plan(path: str | Path) -> LoadedPlan:
    """Read a plan JSON written by ``swarmpath plan --json``, of either ``path_type``.

    The scenario is the one the plan names (library name or file, relative paths taken
    from the JSON file's folder); it must hold the plan's ``scenario`` and, when the plan
    records one, have the same content digest (:func:`scenario_digest`). A plan without
    ``path_type`` is a spline plan (the files written before polylines). A spline plan's
    start and goal must be the scenario's, its knots inside the map and its tangents
    within the problem's bounds; a polyline plan's first and last waypoints must be the
    scenario's start and goal, every waypoint inside the map, at most
    :data:`MAX_WAYPOINTS`. A spline plan's ``segments`` (default the scene's splines) is
    the splines of its path; ``problem`` is then that path's problem (the scene with as
    many splines). Every refusal is one :class:`InputError` line.
    """
    from scenarios import SplinePathProblem

    path = Path(path)
    where = f"--path {path}"
    data = _read_plan(path, where)
    kind = data.get("path_type", "spline")
    if kind not in PATH_TYPES:
        raise InputError(
            f"{where}: path_type: must be one of {list(PATH_TYPES)}, got {shown(kind)}"
        )
    need = ("knots", "tangents") if kind == "spline" else ("waypoints",)
    for key in need:
        if key not in data:
            raise InputError(f"{where}: {key}: missing required key")
    scn = _plan_scenario(data, path, where)
    fitness = data.get("fitness_kind", "paper")
    if not isinstance(fitness, str):
        raise InputError(f"{where}: fitness_kind: must be a string, got {shown(fitness)}")
    problem = SplinePathProblem(scn, fitness=fitness)
    if kind == "polyline":
        return LoadedPlan(problem, waypoints=_waypoints(data["waypoints"], scn, where))
    for key in ("knots", "tangents"):
        if not _points(data[key]):  # numbers, not text numpy would coerce ("1.5")
            raise InputError(f"{where}: {key}: must be a list of [x, y] numbers")
    try:
        K = np.asarray(data["knots"], dtype=float)
        T = np.asarray(data["tangents"], dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{where}: knots/tangents: must be lists of [x, y]") from None
    problem = _spline_problem(problem, data.get("segments", scn.n_splines), where)
    want = (problem.n_splines + 1, 2)
    if K.shape != want or T.shape != want or not (np.isfinite(K).all() and np.isfinite(T).all()):
        raise InputError(f"{where}: knots/tangents: must be finite with shape {want}")
    _check_ends(K, scn, where, "knots")
    x = problem.encode(K, T)
    _check_inside(x, problem, where)
    return LoadedPlan(problem, x=x)


def _spline_problem(problem: Any, segments: Any, where: str) -> Any:
    """The problem of a spline plan's path: the scene with the plan's ``segments`` splines
    (more than the scene's after a refined polish, ``planners.paths._ipopt_refine``)."""
    if isinstance(segments, bool) or not isinstance(segments, int) or segments < 1:
        raise InputError(f"{where}: segments: must be a positive integer, got {shown(segments)}")
    try:
        return problem.for_path(np.zeros(4 * min(segments, 1000)))
    except InputError as err:
        raise InputError(f"{where}: segments: {err}") from None


def load_plan(path: str | Path) -> tuple[Any, np.ndarray]:
    """Read a spline plan: (problem, particle x); see :func:`read_plan`, which reads
    polyline plans too (a polyline plan is refused here, in one line)."""
    loaded = read_plan(path)
    if loaded.x is None:
        raise InputError(
            f"--path {path}: a polyline plan has waypoints, not a spline x (read it with read_plan)"
        )
    return loaded.problem, loaded.x


def _check_ends(P: np.ndarray, scn: Any, where: str, key: str) -> None:
    """The first and last point of a path are the scenario's start and goal."""
    for name, k, end in ((f"{key}[0]", 0, scn.start), (f"{key}[-1]", -1, scn.goal)):
        if not np.allclose(P[k], end, rtol=0, atol=1e-9):
            raise InputError(
                f"{where}: {name}: must be the scenario's {'start' if k == 0 else 'goal'} "
                f"{end.tolist()}, got {P[k].tolist()}"
            )


def _waypoints(value: Any, scn: Any, where: str) -> np.ndarray:
    """A polyline plan's waypoints, checked: finite ``(n, 2)``, ``2 <= n <=``
    :data:`MAX_WAYPOINTS`, from the start to the goal, inside the map."""
    if isinstance(value, list) and len(value) > MAX_WAYPOINTS:
        raise InputError(f"{where}: waypoints: at most {MAX_WAYPOINTS}, got {len(value)}")
    try:
        P = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{where}: waypoints: must be a list of [x, y]") from None
    if P.size == 0:
        raise InputError(f"{where}: waypoints: empty: the plan holds no path (none was found)")
    if P.ndim != 2 or P.shape[1] != 2 or not 2 <= P.shape[0] <= MAX_WAYPOINTS:
        raise InputError(
            f"{where}: waypoints: must be 2 to {MAX_WAYPOINTS} points [x, y], got shape {P.shape}"
        )
    if not np.isfinite(P).all():
        raise InputError(f"{where}: waypoints: must be finite")
    _check_ends(P, scn, where, "waypoints")
    lower, upper = np.asarray(scn.lower, float), np.asarray(scn.upper, float)
    slack = 1e-9 * np.maximum(1.0, np.abs(upper - lower))
    bad = np.flatnonzero(np.any((P < lower - slack) | (P > upper + slack), axis=1))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"{where}: waypoints[{i}]: outside the map {lower.tolist()} to {upper.tolist()}, "
            f"got {P[i].tolist()}"
        )
    P.setflags(write=False)
    return P


def _check_inside(x: np.ndarray, problem: Any, where: str) -> None:
    """Knots in the map and tangents within their bounds (a little rounding allowed)."""
    slack = 1e-9 * np.maximum(1.0, np.abs(problem.upper - problem.lower))
    out = np.flatnonzero((x < problem.lower - slack) | (x > problem.upper + slack))
    if out.size:
        i = int(out[0])
        n_inner = 2 * (problem.n_splines - 1)
        what = f"knots[{i // 2 + 1}]" if i < n_inner else f"tangents[{(i - n_inner) // 2}]"
        bound = "the map" if i < n_inner else "the tangent bounds"
        raise InputError(
            f"{where}: {what}: outside {bound} "
            f"[{problem.lower[i]:g}, {problem.upper[i]:g}], got {x[i]:g}"
        )


def _points(value: Any) -> bool:
    """A JSON list of lists of numbers (booleans and strings are not numbers)."""
    return isinstance(value, list) and all(
        isinstance(p, list)
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in p)
        for p in value
    )
