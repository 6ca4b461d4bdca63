"""Scenarios: the map, start, goal, obstacles and safe distance of one planning problem.

A scenario is a small TOML file::

    name = "paper"
    description = "..."
    bounds = { x = [0.0, 10.0], y = [0.0, 10.0] }
    start = [0.5, 0.5]
    goal = [9.5, 9.5]
    d_safe = 0.6
    n_splines = 5            # optional, default 5
    [[obstacles]]
    center = [3.0, 3.2]
    radius = 0.0             # optional, default 0: a point obstacle, as in the paper

``name``, ``bounds``, ``start``, ``goal`` and ``d_safe`` are required; ``description`` (default
"") , ``n_splines`` and ``obstacles`` (default none) are optional. The library of shipped
scenarios lives in ``scenarios/library/*.toml``. Every problem with a file is reported as an
:class:`~planners._errors.InputError` with one line naming the file, the key and the value;
obstacles are counted from 0 (``obstacles[0]`` is the first).
"""

from __future__ import annotations

import dataclasses
import json
import os
import tomllib
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

from planners.validation import InputError, integer, printable, read_limited, real, shown
from planners.validation import check_keys as _check_keys
from planners.validation import fail as _fail

__all__ = [
    "Scenario",
    "load_scenario",
    "list_scenarios",
    "scenario_from_toml",
    "scenario_to_toml",
]

#: Sanity limits: the exact optimum is quadratic in the obstacles, and coordinates far
#: beyond any map overflow squared distances.
MAX_OBSTACLES = 500
MAX_SPLINES = 50
MAX_COORDINATE = 1e6
#: Longest scenario file read (bytes): MAX_OBSTACLES obstacles take about 30 kB.
MAX_SCENARIO_BYTES = 1 << 20
#: Slack of every feasibility test, spline or polyline: clearance ``>= d_safe - FEASIBILITY_TOL``.
FEASIBILITY_TOL = 1e-9

_TOP_KEYS = {"name", "description", "bounds", "start", "goal", "d_safe", "n_splines", "obstacles"}
_REQUIRED = ("name", "bounds", "start", "goal", "d_safe")
_OBSTACLE_KEYS = {"center", "radius"}
_BOUNDS_KEYS = ("x", "y")
_TOUCH_TOL = 1e-9
MIN_START_GOAL = 1e-3  # the least start-goal distance, a share of the map's diagonal


@dataclass(frozen=True, eq=False)
class Scenario:
    """One planning problem: map bounds, start, goal, obstacles and safe distance.

    Attributes
    ----------
    name, description : str
    lower, upper : ndarray, shape (2,)
        Map bounds ``(x_lo, y_lo)`` and ``(x_hi, y_hi)``.
    start, goal : ndarray, shape (2,)
    d_safe : float
        Safe distance the path keeps from every obstacle's surface.
    n_splines : int
        Number of Ferguson spline segments of the planned path.
    centers : ndarray, shape (O, 2)
    radii : ndarray, shape (O,)
        Obstacle radii; 0 is a point obstacle (the paper's case).
    source : str
        The file it came from, ``"library:NAME"``, or ``"generated"``.
    base_d_safe : float, optional
        The safe distance the robots must keep; ``d_safe`` unless the scenario is planned
        with an extra margin (:func:`with_margin`).

    Notes
    -----
    Construction validates everything (finite values, ``lower < upper``, ``d_safe >= 0``,
    radii ``>= 0``, ``n_splines >= 1``, start and goal inside the bounds, distinct, and at least
    ``radius + d_safe`` (less 1e-9) from every obstacle centre) and raises ``InputError``.
    Arrays are read-only. Two scenarios are equal when everything but ``source`` is equal.
    """

    name: str
    description: str
    lower: np.ndarray
    upper: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    d_safe: float
    n_splines: int
    centers: np.ndarray
    radii: np.ndarray
    source: str = "<memory>"
    base_d_safe: float | None = None

    def __post_init__(self) -> None:
        where = self.source
        for key in ("name", "description"):
            if not isinstance(getattr(self, key), str):
                _fail(where, key, "must be a string", getattr(self, key))
        if not self.name:
            _fail(where, "name", "must not be empty", self.name)
        printable(self.name, where, "name")
        n_splines = integer(self.n_splines, where, "n_splines", minimum=1, maximum=MAX_SPLINES)
        d_safe = real(self.d_safe, where, "d_safe", minimum=0.0)
        lower = _array(self.lower, (2,), where, "bounds", finite=False)
        upper = _array(self.upper, (2,), where, "bounds", finite=False)
        for k, axis in enumerate(_BOUNDS_KEYS):
            pair = [float(lower[k]), float(upper[k])]
            if not np.all(np.isfinite(pair)):
                _fail(where, f"bounds.{axis}", "must be finite", pair)
            if not pair[0] < pair[1]:
                _fail(where, f"bounds.{axis}", "lower must be below upper", pair)
        start = _array(self.start, (2,), where, "start")
        goal = _array(self.goal, (2,), where, "goal")
        centers, radii = _obstacles(self.centers, self.radii, where)
        for key, p in (("start", start), ("goal", goal)):
            if np.any((p < lower) | (p > upper)):
                _fail(where, key, f"is outside the bounds {lower.tolist()}..{upper.tolist()}", p)
            # Touching is allowed, with a tolerance for decimal input such as 6.5 - 4.9.
            clearance = np.linalg.norm(centers - p, axis=1) - radii - d_safe
            if np.any(clearance < -_TOUCH_TOL):
                i = int(np.argmin(clearance))
                why = f"is within d_safe + radius = {radii[i] + d_safe:g} of obstacles[{i}]"
                _fail(where, key, f"{why} at {centers[i].tolist()}", p)
        apart = float(np.linalg.norm(goal - start))  # nearer, every gap to the optimum is huge
        if apart < (least := MIN_START_GOAL * float(np.linalg.norm(upper - lower))):
            why = f"is {apart:.3g} from the start; it must be at least {least:.3g} away "
            why += f"({MIN_START_GOAL:g} of the map's diagonal)"
            _fail(where, "goal", "must differ from start" if apart == 0 else why, goal)
        if len(radii) > MAX_OBSTACLES:
            _fail(where, "obstacles", f"at most {MAX_OBSTACLES} obstacles", len(radii))
        for key, arr in (
            ("bounds", np.r_[lower, upper]),
            ("obstacles", centers),
            ("d_safe", d_safe),
        ):
            if np.any(np.abs(arr) > MAX_COORDINATE):
                _fail(where, key, f"coordinates must lie within +-{MAX_COORDINATE:g}", arr)
        for arr in (lower, upper, start, goal, centers, radii):
            arr.setflags(write=False)
        values = {
            "lower": lower,
            "upper": upper,
            "start": start,
            "goal": goal,
            "centers": centers,
            "radii": radii,
            "d_safe": d_safe,
            "n_splines": int(n_splines),
            "base_d_safe": d_safe if self.base_d_safe is None else float(self.base_d_safe),
        }
        for key, value in values.items():
            object.__setattr__(self, key, value)

    @property
    def n_obstacles(self) -> int:
        """Number of obstacles."""
        return int(self.radii.size)

    @property
    def inflated_radii(self) -> np.ndarray:
        """``radii + d_safe``: the radius the path's centre line must keep from each centre."""
        return self.radii + self.d_safe

    def blocking_obstacles(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres and inflated radii of the obstacles that block anything (inflated radius > 0)."""
        keep = self.inflated_radii > 0.0
        return self.centers[keep], self.inflated_radii[keep]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scenario):
            return NotImplemented
        return (
            self.name == other.name
            and self.description == other.description
            and self.d_safe == other.d_safe
            and self.n_splines == other.n_splines
            and all(
                np.array_equal(getattr(self, k), getattr(other, k))
                for k in ("lower", "upper", "start", "goal", "centers", "radii")
            )
        )

    __hash__ = None  # type: ignore[assignment]  # holds arrays: not hashable


# ----------------------------------------------------------------------------- validation


def _array(
    value: Any, shape: tuple[int, ...], where: str, key: str, finite: bool = True
) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.shape != shape:
        _fail(where, key, f"must have shape {shape}", value)
    if finite and not np.all(np.isfinite(arr)):
        _fail(where, key, "must be finite", arr)
    return arr


def _obstacles(centers: Any, radii: Any, where: str) -> tuple[np.ndarray, np.ndarray]:
    """Obstacle centres ``(O, 2)`` and radii ``(O,)``: finite, radii ``>= 0``, as many."""
    centers = np.array(centers, dtype=float).reshape(-1, 2)
    radii = np.array(radii, dtype=float).reshape(-1)
    if radii.shape != (centers.shape[0],):
        _fail(where, "obstacles", "centers and radii differ in number", radii.shape)
    bad = ~np.all(np.isfinite(centers), axis=1)
    if np.any(bad):
        i = int(np.argmax(bad))
        _fail(where, f"obstacles[{i}].center", "must be finite", centers[i].tolist())
    for i in np.flatnonzero(~np.isfinite(radii) | (radii < 0))[:1]:
        _fail(where, f"obstacles[{i}].radius", "must be finite and >= 0", float(radii[i]))
    return centers, radii


def _pair(value: Any, where: str, key: str) -> list[float]:
    """Two numbers (NaN and inf are reported by :class:`Scenario` with the key's name)."""
    if not isinstance(value, list) or len(value) != 2:
        _fail(where, key, "must be a list of 2 numbers", value)
    return [_number(v, where, f"{key}[{k}]") for k, v in enumerate(value)]


def _number(value: Any, where: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        _fail(where, key, "must be a number", value)
    try:
        return float(value)
    except OverflowError:
        _fail(where, key, "must be finite", value)


def _from_dict(data: dict[str, Any], where: str) -> Scenario:
    _check_keys(data, _TOP_KEYS, _REQUIRED, where, "")
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            _fail(where, key, "must be a string", data[key])
    bounds = data["bounds"]
    _check_keys(bounds, set(_BOUNDS_KEYS), _BOUNDS_KEYS, where, "bounds.")
    bx, by = (_pair(bounds[k], where, f"bounds.{k}") for k in _BOUNDS_KEYS)
    n_splines = integer(data.get("n_splines", 5), where, "n_splines")
    obstacles = data.get("obstacles", [])
    if not isinstance(obstacles, list):
        _fail(where, "obstacles", "must be an array of tables ([[obstacles]])", obstacles)
    centers, radii = [], []
    for i, ob in enumerate(obstacles):
        _check_keys(ob, _OBSTACLE_KEYS, ("center",), where, f"obstacles[{i}].")
        centers.append(_pair(ob["center"], where, f"obstacles[{i}].center"))
        radii.append(_number(ob.get("radius", 0.0), where, f"obstacles[{i}].radius"))
    return Scenario(
        name=data["name"],
        description=data.get("description", ""),
        lower=np.array([bx[0], by[0]]),
        upper=np.array([bx[1], by[1]]),
        start=np.array(_pair(data["start"], where, "start")),
        goal=np.array(_pair(data["goal"], where, "goal")),
        d_safe=_number(data["d_safe"], where, "d_safe"),
        n_splines=n_splines,
        centers=np.array(centers, dtype=float).reshape(-1, 2),
        radii=np.array(radii, dtype=float),
        source=where,
    )


# ----------------------------------------------------------------------------- files


def scenario_from_toml(text: str, source: str = "<string>") -> Scenario:
    """Parse and validate a scenario from TOML text.

    Parameters
    ----------
    text : str
        The TOML document.
    source : str, optional
        Where it came from, used in error messages and stored as ``Scenario.source``.

    Raises
    ------
    InputError
        If the text is not TOML or not a valid scenario.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source}: not valid TOML: {exc}") from None
    except (ValueError, RecursionError) as exc:  # over 4300 digits; nested too deeply
        raise InputError(f"{source}: not a scenario ({shown(str(exc), 100)})") from None
    return _from_dict(data, source)


def _library() -> Any:
    return resources.files("scenarios").joinpath("library")


def list_scenarios() -> list[str]:
    """Names of the scenarios shipped in the library, sorted."""
    return sorted(
        p.name.removesuffix(".toml") for p in _library().iterdir() if p.name.endswith(".toml")
    )


def read_scenario_text(source: str) -> str:
    """The TOML text of a scenario source: ``library:NAME`` or a file path.

    Raises
    ------
    InputError
        An unknown library name, or a file that cannot be read or is not UTF-8 text
        (a UTF-8 byte-order mark is accepted).
    """
    if source.startswith("library:"):
        name = source.removeprefix("library:")
        if name not in list_scenarios():
            raise InputError(
                f"unknown scenario {name!r}; the library has {', '.join(list_scenarios())}"
            )
        return _library().joinpath(f"{name}.toml").read_text(encoding="utf-8")
    data = read_limited(source, MAX_SCENARIO_BYTES, "scenario file")  # no pipe, no device
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(f"{source}: cannot read scenario file: not UTF-8 text") from None


def load_scenario(name_or_path: str | os.PathLike[str]) -> Scenario:
    """Load a scenario from the library by name, or from a ``.toml`` file.

    Parameters
    ----------
    name_or_path : str or path-like
        A library name (see :func:`list_scenarios`) or a path. Anything that ends in ``.toml``,
        contains a path separator or is a ``PathLike`` is taken as a path.

    Raises
    ------
    InputError
        Unknown name, unreadable file, or an invalid scenario.
    """
    text_name = os.fspath(name_or_path)
    is_path = (
        isinstance(name_or_path, os.PathLike)
        or text_name.endswith(".toml")
        or "/" in text_name
        or os.sep in text_name
    )
    if is_path:
        return scenario_from_toml(read_scenario_text(text_name), source=text_name)
    names = list_scenarios()
    if text_name not in names:
        raise InputError(
            f"unknown scenario {text_name!r}; the library has {', '.join(names)} "
            "(or give a path to a .toml file)"
        )
    source = f"library:{text_name}"
    return scenario_from_toml(read_scenario_text(source), source=source)


def _toml_str(s: str) -> str:
    # A JSON string is a valid TOML basic string once DEL (allowed raw in JSON) is escaped.
    return json.dumps(s, ensure_ascii=False).replace("\x7f", "\\u007f")


def _toml_float(x: float) -> str:
    return repr(float(x))  # shortest repr round-trips exactly


def _toml_pair(p: np.ndarray) -> str:
    return f"[{_toml_float(p[0])}, {_toml_float(p[1])}]"


def scenario_to_toml(scn: Scenario) -> str:
    """Write a scenario as TOML text; :func:`scenario_from_toml` reads it back equal."""
    bx = _toml_pair([scn.lower[0], scn.upper[0]])
    by = _toml_pair([scn.lower[1], scn.upper[1]])
    lines = [
        f"name = {_toml_str(scn.name)}",
        f"description = {_toml_str(scn.description)}",
        f"bounds = {{ x = {bx}, y = {by} }}",
        f"start = {_toml_pair(scn.start)}",
        f"goal = {_toml_pair(scn.goal)}",
        f"d_safe = {_toml_float(scn.d_safe)}",
        f"n_splines = {scn.n_splines}",
    ]
    for c, r in zip(scn.centers, scn.radii, strict=True):
        lines += ["", "[[obstacles]]", f"center = {_toml_pair(c)}", f"radius = {_toml_float(r)}"]
    return "\n".join(lines) + "\n"


def with_margin(scenario: Scenario, margin: float) -> Scenario:
    """The scenario planned with ``d_safe + margin`` (named ``NAME+mMARGIN``): the room a
    robot formation needs around its centre path. ``base_d_safe`` keeps the original."""
    margin = real(margin, scenario.name, "margin", minimum=0.0)
    return dataclasses.replace(
        scenario,
        name=f"{scenario.name}+m{margin:g}",
        description=f"{scenario.description} (planned with d_safe + {margin:g})".strip(),
        d_safe=scenario.d_safe + margin,
        base_d_safe=scenario.base_d_safe,
    )
