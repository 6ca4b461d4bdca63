"""A sampling-based comparator: OMPL's asymptotically optimal planners on a scenario.

The scenario becomes a 2-D ``RealVectorStateSpace`` with the map's bounds. A state is valid
when it lies in the map and keeps ``radius + d_safe`` from every obstacle centre; a motion (a
straight segment) is checked *exactly* by a custom motion validator (the distance from each
centre to the segment), not by sampling it at a resolution, so every path OMPL returns is
feasible up to ``1e-9`` (the touching tolerance of :class:`~scenarios.Scenario`). The
objective is the path length; a plan's polyline is measured by
:func:`scenarios.polyline_metrics`.

Bindings
--------
The PyPI package ``ompl`` (2.x, nanobind) has the modules ``ompl.base``, ``ompl.geometric``
and ``ompl.util``. A Python subclass of ``ompl.base.MotionValidator`` overriding
``checkMotion(s1, s2)`` is honoured by the planners; the validity checker is a Python
callable. Both run in Python, so a planner sees some 1e4 to 1e5 checks per second.

Seeding and determinism
-----------------------
``ompl.util.RNG.setSeed(seed)`` seeds the generator that hands out the seeds of every RNG
OMPL creates afterwards; :func:`ompl_plan` calls it (with ``seed + 1``: OMPL ignores 0) before
building anything, every time. Calling it again in one process works although OMPL logs
"Random number generation already started" (silenced here): the runs below repeat exactly,
in one process and across processes. With a *time* budget no planner is deterministic: how
far it gets depends on the machine's speed. With ``iterations`` (the planner stops after
polling its termination condition that many times, once per iteration for BIT*, RRT* and
Informed RRT*) the same seed gives the same path. PRM* grows its roadmap in a second thread,
so it is never deterministic, and ``iterations`` is refused for it.

Clocks
------
OMPL's own time limit (``clock="wall"``, the default) is wall time: on a loaded machine a
planner given 0.1 s gets less of the processor, and its paths are worse (the committed
report's BIT* at 0.1 s: median gap 0.97 % idle, 2.9 % under load). ``clock="cpu"`` stops the
planner when this process's CPU time (:func:`time.process_time`) has grown by
``time_limit``: a termination condition polled once per planner iteration, so the budget
is the processor time the planner had, whatever else runs (not for PRM*, which plans in
two threads: with this condition a 0.2 s plan had not ended after 11 minutes). Either way
:class:`OMPLPath` records both the wall and the CPU seconds of the solve.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from scenarios import FEASIBILITY_TOL

from ..validation import InputError, boolean, choice, integer, real

__all__ = ["CLOCKS", "OMPLPath", "PLANNERS", "PLANNER_LABELS", "ompl_plan"]

#: Planner names and the OMPL classes (in ``ompl.geometric``) behind them.
PLANNERS = {
    "bitstar": "BITstar",
    "rrtstar": "RRTstar",
    "informedrrtstar": "InformedRRTstar",
    "prmstar": "PRMstar",
}
#: How the planners are written in titles and legends.
PLANNER_LABELS = {
    "bitstar": "BIT*",
    "rrtstar": "RRT*",
    "informedrrtstar": "Informed RRT*",
    "prmstar": "PRM*",
}
#: Upper limit of a planner's time budget, seconds.
MAX_TIME = 3600.0
#: The clocks a time budget can be measured on (module docstring).
CLOCKS = ("wall", "cpu")


@dataclass(frozen=True, eq=False)
class OMPLPath:
    """What :func:`ompl_plan` found.

    Attributes
    ----------
    points : ndarray, shape (n, 2)
        The solution polyline, start to goal (``(0, 2)`` if none).
    solved : bool
        Whether the planner returned a path (exact or approximate).
    exact : bool
        Whether the path reaches the goal (OMPL's exact solution).
    time_s : float
        Wall-clock time of the solve (and of the simplification, if asked for).
    cpu_time_s : float
        This process's CPU time over the same span (:func:`time.process_time`).
    planner : str
        The planner's name (a key of :data:`PLANNERS`).
    seed : int
        The seed of the run.
    status : str
        OMPL's planner status, e.g. ``"Exact solution"``.
    """

    points: np.ndarray
    solved: bool
    exact: bool
    time_s: float
    planner: str
    seed: int
    status: str
    cpu_time_s: float = math.nan


def _import_ompl() -> tuple[Any, Any, Any]:
    try:
        from ompl import base, geometric, util
    except ImportError:  # pragma: no cover - depends on the environment
        raise ModuleNotFoundError(
            "ompl_plan needs the optional dependency ompl: pip install 'swarmpath[ompl]'"
        ) from None
    return base, geometric, util


_VALIDATOR_CLASS: Any = None


def _segment_validator(base: Any) -> Any:
    """The exact segment-disk motion validator class (made once per process)."""
    global _VALIDATOR_CLASS
    if _VALIDATOR_CLASS is not None:
        return _VALIDATOR_CLASS

    class SegmentDiskValidator(base.MotionValidator):
        """Straight motion ``s1 -> s2`` is valid when ``s2`` is in the map and the segment
        keeps ``R_i - tol`` from every centre (``s1`` is valid by OMPL's contract; the map
        is convex)."""

        def __init__(self, si: Any, C: np.ndarray, R: np.ndarray, lower, upper, tol) -> None:
            super().__init__(si)
            self.cx, self.cy = C[:, 0].copy(), C[:, 1].copy()
            self.r2 = np.maximum(R - tol, 0.0) ** 2
            self.lo = (float(lower[0]), float(lower[1]))
            self.hi = (float(upper[0]), float(upper[1]))

        def checkMotion(self, s1: Any, s2: Any) -> bool:  # noqa: N802 (OMPL's name)
            ax, ay, bx, by = s1[0], s1[1], s2[0], s2[1]
            if not (self.lo[0] <= bx <= self.hi[0] and self.lo[1] <= by <= self.hi[1]):
                return False
            if self.r2.size == 0:
                return True
            dx, dy = bx - ax, by - ay
            ux, uy = self.cx - ax, self.cy - ay
            den = dx * dx + dy * dy
            t = np.clip((ux * dx + uy * dy) / den, 0.0, 1.0) if den > 0.0 else 0.0
            ex, ey = ux - t * dx, uy - t * dy
            return bool(np.all(ex * ex + ey * ey >= self.r2))

    _VALIDATOR_CLASS = SegmentDiskValidator
    return SegmentDiskValidator


def _state_checker(C: np.ndarray, R: np.ndarray, lower, upper, tol: float):
    cx, cy = C[:, 0].copy(), C[:, 1].copy()
    r2 = np.maximum(R - tol, 0.0) ** 2
    lo0, lo1 = float(lower[0]), float(lower[1])
    hi0, hi1 = float(upper[0]), float(upper[1])

    def is_valid(state: Any) -> bool:
        x, y = state[0], state[1]
        if not (lo0 <= x <= hi0 and lo1 <= y <= hi1):
            return False
        return bool(np.all((cx - x) ** 2 + (cy - y) ** 2 >= r2))

    return is_valid


def _options(
    planner: str, time_limit: float, seed: int, simplify: bool, iterations: int | None
) -> tuple[float, int, bool, int | None]:
    """The checked ``time_limit, seed, simplify, iterations`` of :func:`ompl_plan`."""
    where = "ompl_plan"
    choice(planner, PLANNERS, where, "planner")
    limit = real(time_limit, where, "time_limit", minimum=0.0, strict=True, maximum=MAX_TIME)
    seed = integer(seed, where, "seed", minimum=0, maximum=2**32 - 2)
    simplify = boolean(simplify, where, "simplify")
    if iterations is not None:
        iterations = integer(iterations, where, "iterations", minimum=1)
        if planner == "prmstar":
            raise InputError(f"{where}: iterations: not for prmstar (it plans in two threads)")
    return limit, seed, simplify, iterations


def _scene_arrays(scenario: Any) -> tuple[np.ndarray, ...]:
    """``C, R, lower, upper, start, goal`` of a scenario: the obstacles inflated by
    ``d_safe`` (those of positive radius), the bounds and the ends."""
    C, R = scenario.blocking_obstacles()
    lower, upper = np.asarray(scenario.lower, float), np.asarray(scenario.upper, float)
    start, goal = np.asarray(scenario.start, float), np.asarray(scenario.goal, float)
    return C, R, lower, upper, start, goal


def _space_information(
    base: Any, C: np.ndarray, R: np.ndarray, lower, upper, tol: float
) -> tuple[Any, Any, Any]:
    """The set-up ``SpaceInformation`` of the map, its state checker and motion validator."""
    space = base.RealVectorStateSpace(2)
    bounds = base.RealVectorBounds(2)
    for k in range(2):
        bounds.setLow(k, float(lower[k]))
        bounds.setHigh(k, float(upper[k]))
    space.setBounds(bounds)
    si = base.SpaceInformation(space)
    is_valid = _state_checker(C, R, lower, upper, tol)
    si.setStateValidityChecker(is_valid)
    validator = _segment_validator(base)(si, C, R, lower, upper, tol)
    si.setMotionValidator(validator)
    si.setup()
    return si, is_valid, validator


def _end_states(si: Any, is_valid: Any, scenario: Any, points: tuple[np.ndarray, ...]) -> list:
    """OMPL states of the start and the goal, refused when invalid."""
    ends = []
    for p in points:
        st = si.allocState()
        st[0], st[1] = float(p[0]), float(p[1])
        if not is_valid(st):
            raise InputError(f"ompl_plan: {scenario.name}: start or goal {p.tolist()} is invalid")
        ends.append(st)
    return ends


def _solve(
    ss: Any, base: Any, limit: float, iterations: int | None, simplify: bool, clock: str
) -> tuple[Any, bool, float, float]:
    """Run the planner (and the simplifier): its status, whether solved, and the wall and
    CPU seconds."""
    t0, c0 = time.perf_counter(), time.process_time()
    if iterations is None and clock == "wall":
        status = ss.solve(limit)
    else:
        now, start = (time.perf_counter, t0) if clock == "wall" else (time.process_time, c0)
        deadline, polls, cap = start + limit, [0], math.inf if iterations is None else iterations

        def stop() -> bool:
            polls[0] += 1
            return polls[0] > cap or now() >= deadline

        status = ss.solve(base.PlannerTerminationCondition(stop))
    solved = bool(status)
    if solved and simplify:
        ss.simplifySolution()
    return status, solved, time.perf_counter() - t0, time.process_time() - c0


def ompl_plan(
    scenario: Any,
    planner: str = "bitstar",
    time_limit: float = 1.0,
    seed: int = 0,
    simplify: bool = False,
    *,
    iterations: int | None = None,
    clock: str = "wall",
) -> OMPLPath:
    """Plan a shortest path through a scenario with one of OMPL's optimal planners.

    Parameters
    ----------
    scenario : Scenario
    planner : {"bitstar", "rrtstar", "informedrrtstar", "prmstar"}
        BIT*, RRT*, Informed RRT* or PRM* (OMPL's default settings).
    time_limit : float
        Time budget of the solve, seconds (``0 < time_limit <= 3600``).
    seed : int
        Seed of OMPL's random numbers, ``>= 0`` (see the module docstring).
    simplify : bool
        Run OMPL's path simplifier on the solution (shortcuts; its time is included in
        ``time_s``).
    iterations : int, optional
        Also stop after this many polls of the termination condition (planner iterations):
        with a ``time_limit`` long enough never to trip, the run is deterministic. Not for
        ``"prmstar"``.
    clock : {"wall", "cpu"}, default "wall"
        What ``time_limit`` measures: OMPL's wall time, or this process's CPU time (see
        the module docstring).

    Returns
    -------
    OMPLPath

    Raises
    ------
    InputError
        A bad parameter, or a start or goal that violates the clearance (OMPL would refuse
        it as invalid).
    """
    limit, seed, simplify, iterations = _options(planner, time_limit, seed, simplify, iterations)
    clock = choice(clock, CLOCKS, "ompl_plan", "clock")
    if clock == "cpu" and planner == "prmstar":  # it never ended (module docstring)
        raise InputError("ompl_plan: clock: 'cpu' is not for prmstar (it plans in two threads)")
    base, geometric, util = _import_ompl()
    C, R, lower, upper, start, goal = _scene_arrays(scenario)
    tol = FEASIBILITY_TOL

    previous = util.getLogLevel()
    try:
        util.setLogLevel(util.LOG_NONE)  # silence "generation already started"
        util.RNG.setSeed(seed + 1)
        util.setLogLevel(util.LOG_WARN)
        si, is_valid, validator = _space_information(base, C, R, lower, upper, tol)
        ends = _end_states(si, is_valid, scenario, (start, goal))
        ss = geometric.SimpleSetup(si)
        ss.setStartAndGoalStates(ends[0], ends[1])
        ss.setOptimizationObjective(base.PathLengthOptimizationObjective(si))
        ss.setPlanner(getattr(geometric, PLANNERS[planner])(si))
        status, solved, elapsed, cpu = _solve(ss, base, limit, iterations, simplify, clock)
        exact = bool(solved and ss.haveExactSolutionPath())
        if solved:
            states = ss.getSolutionPath().getStates()
            points = np.array([[s[0], s[1]] for s in states], dtype=float).reshape(-1, 2)
        else:
            points = np.empty((0, 2))
        message = status.asString()
        del ss, validator, si  # the planner before the validator it calls
    finally:
        util.setLogLevel(previous)
    points.setflags(write=False)
    return OMPLPath(points, solved, exact, elapsed, planner, seed, message, cpu)
