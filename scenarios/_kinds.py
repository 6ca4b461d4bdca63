"""The problem kinds this package provides: benchmark functions and obstacle scenarios.

Each is a :class:`planners.ProblemKind` registered under its name (see ``__init__`` and
the entry points in ``pyproject.toml``), so study files, stores and tables handle them
without knowing what they are::

    [[problems]]                      [[problems]]
    function = "rastrigin"            scenario = "paper"      # or a TOML file
    dim = 30                          fitness = "paper"       # optional
    instance = 1                      # optional
                                      segments = 10           # optional: the splines

``segments`` replaces the scene's ``n_splines`` (1 to 50): the problem every solver of the
cell searches. To refine only the polished result, use the IPOPT setting ``segments``
(an integer or ``"adaptive"``, :mod:`planners.paths._ipopt_refine`) in the solver's entry.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from pathlib import Path
from typing import Any

from planners import Metric, OptimizeResult, ProblemKind
from planners.validation import InputError, check_keys, choice, integer, real, string

from ._functions import BENCHMARKS, MAX_DIM, benchmark
from ._path_problem import FITNESSES, SplinePathProblem
from ._polyline import polyline_metrics, result_polyline
from ._route_graph import optimal_routes
from ._routes import spline_route
from ._scenario import (
    MAX_SPLINES,
    list_scenarios,
    read_scenario_text,
    scenario_from_toml,
    with_margin,
)

__all__ = ["FunctionKind", "ScenarioKind", "FUNCTION", "SCENARIO"]

#: Largest accepted instance number of a benchmark function.
MAX_INSTANCE = 1_000_000

#: The benchmark functions' suite in exports, and its fixed function ids: never a BBOB id
#: (1..24), because IOHanalyzer and iohinspector group data by function id alone.
FUNCTION_SUITE = "swarmpath-functions"
FUNCTION_IDS = {"sphere": 101, "rosenbrock": 102, "rastrigin": 103, "griewank": 104}

#: The scenarios' suite in exports. A shipped scene with its shipped content and no margin
#: has the fixed id ``SCENE_IDS[name] + FITNESSES.index(fitness)``; any other scene the id
#: ``2000 + sha256(identity) % 58000`` (its name, content digest, fitness and margin), so
#: ids stay below 60000 (iohinspector keeps them as 16-bit integers) and above the others'.
SCENARIO_SUITE = "swarmpath-scenarios"
SCENE_IDS = {"paper": 1010, "single-disk": 1020, "corridor": 1030, "cluttered": 1040}


class FunctionKind(ProblemKind):
    """The paper's four benchmark functions (:func:`scenarios.benchmark`)."""

    name = "function"
    key = "function"
    keys = frozenset({"function", "dim", "instance"})
    metrics = (Metric("error", "float", True, "final value minus the known optimum f*"),)

    def parse(self, entry: dict[str, Any], where: str, base: Path) -> dict[str, Any]:
        check_keys(entry, self.keys, ("function", "dim"), where)
        return {
            "function": choice(entry["function"], BENCHMARKS, where, "function"),
            "dim": integer(entry["dim"], where, "dim", minimum=1, maximum=MAX_DIM),
            "instance": integer(
                entry.get("instance", 0), where, "instance", minimum=0, maximum=MAX_INSTANCE
            ),
        }

    def build(self, options: dict[str, Any]) -> Any:
        return benchmark(options["function"], options["dim"], options.get("instance", 0))

    def measure(self, problem: Any, result: Any) -> dict[str, Any]:
        return {"error": float(result.fun) - float(problem.f_opt)}

    def suite_entry(self, options: dict[str, Any]) -> dict[str, Any]:
        """Suite ``swarmpath-functions``, a fixed id per function (:data:`FUNCTION_IDS`)."""
        name = options["function"]
        return super().suite_entry(options) | {
            "suite": FUNCTION_SUITE,
            "function_id": FUNCTION_IDS[name],
            "function_name": name,
        }


class ScenarioKind(ProblemKind):
    """Obstacle scenarios planned as Ferguson-spline paths (:class:`SplinePathProblem`).

    The options carry the scenario file's content (``toml``), so a worker builds exactly
    the scenario that was read when the study started, and an edited file cannot slip
    into a running study; ``identity`` is the scenario's name and a digest of that content.
    """

    name = "scenario"
    key = "scenario"
    keys = frozenset({"scenario", "fitness", "margin", "segments"})
    metrics = (
        Metric("length", "float", True, "exact path length"),
        Metric("clearance", "float", False, "exact clearance from the obstacles"),
        Metric("feasible", "bool", False, "clearance >= d_safe and inside the map"),
        Metric("optimality_gap", "float", True, "length / exact optimum - 1"),
        Metric("search_failure", "bool", True, "the run ended without a feasible path"),
        Metric("route", "str", None, "route (homotopy) class signature of the path"),
        Metric("optimal_route", "bool", False, "the path is in the exact optimum's class"),
        Metric("routes_visited", "int", None, "distinct classes among the run's population"),
    )

    def parse(self, entry: dict[str, Any], where: str, base: Path) -> dict[str, Any]:
        check_keys(entry, self.keys, ("scenario",), where)
        name = string(entry["scenario"], where, "scenario")
        fitness = choice(entry.get("fitness", "paper"), FITNESSES, where, "fitness")
        if name in list_scenarios():
            source = f"library:{name}"
        else:
            path = (base / name).resolve()
            if not path.is_file():
                raise InputError(
                    f"{where}: scenario: no library scenario or file named {name!r} "
                    f"(library: {', '.join(list_scenarios())})"
                )
            source = str(path)
        text = read_scenario_text(source)
        digest = hashlib.sha256(text.encode()).hexdigest()[:16]
        margin = real(entry.get("margin", 0.0), where, "margin", minimum=0.0, maximum=1e3)
        options = {"scenario": name, "source": source, "toml": text, "digest": digest}
        options |= {"fitness": fitness, "margin": margin}
        if "segments" in entry:
            options["segments"] = _segments(entry["segments"], where)
        return options

    def build(self, options: dict[str, Any]) -> Any:
        scenario = scenario_from_toml(options["toml"], options["source"])
        margin = float(options.get("margin", 0.0))
        if margin:
            scenario = with_margin(scenario, margin)
        segments = options.get("segments")
        if segments is not None:  # a cell of its own: named NAME+sN beside the plain scene
            scenario = dataclasses.replace(scenario, name=f"{scenario.name}+s{segments}")
        fitness = options.get("fitness", "paper")
        return SplinePathProblem(scenario, fitness=fitness, segments=segments)

    def identity(self, options: dict[str, Any]) -> dict[str, Any]:
        # The content, not where the file lives, identifies the problem.
        name = Path(options["scenario"]).name
        ident = {"scenario": name, "digest": options["digest"], "fitness": options["fitness"]}
        if options.get("margin"):
            ident["margin"] = options["margin"]
        if options.get("segments") is not None:
            ident["segments"] = options["segments"]
        return ident

    def suite_entry(self, options: dict[str, Any]) -> dict[str, Any]:
        """Suite ``swarmpath-scenarios``, the id from the scene's identity (see
        :data:`SCENARIO_SUITE`); the name is the scene's, with a fitness other than
        ``paper`` and a margin appended."""
        ident = self.identity(options) if "toml" in options else dict(options)
        fitness = str(ident.get("fitness", "paper"))
        margin = float(ident.get("margin", 0.0) or 0.0)
        name = str(ident["scenario"])
        plain = not margin and ident.get("segments") is None
        fid = SCENE_IDS.get(name) if plain and _shipped(name, ident.get("digest")) else None
        if fid is not None and fitness in FITNESSES:
            fid += FITNESSES.index(fitness)
        else:
            text = json.dumps(ident, sort_keys=True, default=str)
            fid = 2000 + int(hashlib.sha256(text.encode()).hexdigest(), 16) % 58000
        label = name + ("" if fitness == "paper" else f"-{fitness}")
        return super().suite_entry(options) | {
            "suite": SCENARIO_SUITE,
            "function_id": fid,
            "function_name": label
            + (f"-margin{margin:g}" if margin else "")
            + (f"-s{ident['segments']}" if ident.get("segments") is not None else ""),
            "instance": 0,
        }

    def kept(self, problem: Any, result: OptimizeResult) -> dict[str, Any]:
        """A sampling planner's polyline answer (``result.solution``, unless a polish
        replaced it): ``{"polyline": [[x, y], ...]}``, empty when it found no path; the
        tracking stage flies it, and the stored metrics are its own."""
        polyline = result_polyline(result)
        return {} if polyline is None else {"polyline": polyline.tolist()}

    def measure(self, problem: Any, result: OptimizeResult) -> dict[str, Any]:
        """Exact figures of the run's path: the spline ``x`` (on ``problem.for_path(x)``: a
        refined polish's ``x`` has more splines), or the polyline ``result.solution`` of a
        sampling planner (measured the same way) unless a polish replaced it
        (:func:`~scenarios.result_polyline`)."""
        scn = problem.scenario
        polyline = result_polyline(result)
        if polyline is not None:
            m = polyline_metrics(scn, polyline)
            route = m["signature"]
        else:  # the problem of x: a refined polish's x has more splines (_path_refine)
            path = problem.for_path(result.x)
            m = path.metrics(result.x)
            route = path.route(result.x)
        out = {k: m.get(k) for k in ("length", "clearance", "feasible", "optimality_gap")}
        out["search_failure"] = not bool(m.get("feasible"))
        out["route"] = route
        found = polyline is None or len(polyline) >= 2  # a planner that found no path
        out["optimal_route"] = found and route in optimal_routes(problem)
        pop = result.population
        out["routes_visited"] = len(set(spline_route(problem, pop))) if pop is not None else None
        return out


def _segments(value: Any, where: str) -> int:
    """A study's ``segments``: the splines of the problem, an integer from 1 to 50."""
    if isinstance(value, str):
        raise InputError(
            f"{where}: segments: must be an integer from 1 to {MAX_SPLINES} (the problem's "
            f"splines; 'adaptive' is the IPOPT solver setting segments), got {value!r}"
        )
    return integer(value, where, "segments", minimum=1, maximum=MAX_SPLINES)


@functools.cache
def _shipped_digest(name: str) -> str | None:
    """The digest of the shipped scene ``name`` (None if there is none)."""
    if name not in list_scenarios():
        return None
    return hashlib.sha256(read_scenario_text(f"library:{name}").encode()).hexdigest()[:16]


def _shipped(name: str, digest: Any) -> bool:
    """Whether ``(name, digest)`` is a shipped scene with its shipped content."""
    return digest is not None and digest == _shipped_digest(name)


FUNCTION = FunctionKind()
SCENARIO = ScenarioKind()
