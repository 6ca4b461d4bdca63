"""Concrete problems: the benchmark functions and the obstacle scenarios.

- benchmark functions (:func:`benchmark`) and spline paths through obstacle scenarios
  (:class:`SplinePathProblem`, :func:`load_scenario`), with their geometry: Ferguson
  splines, exact clearance, the exact shortest path;
- the path problem's polish capabilities, which ``planners.Polished`` composes with any
  solver; the path problem hands them to its polish method (:class:`PathPolish`: the IPOPT
  polish of ``planners.paths``, a layer above this package);
- the problem kinds ``function``, ``scenario``, ``generated`` (shipped hard scenes) and
  ``bbob`` (COCO's BBOB suite through the optional ``ioh`` package) for
  study files, registered with ``planners`` on import.
"""

from planners import register_problem_kind

from ._bbob import BBOB, BBOB_FUNCTIONS, BBOBKind, BBOBProblem, bbob_problem
from ._clearance import ClearanceResult, clearance, clearance_where, sampled_clearance
from ._functions import BENCHMARKS, BenchmarkFunction, benchmark
from ._generate import GENERATED, generate_hard_scenario, generate_scenario
from ._kinds import FUNCTION, SCENARIO, FunctionKind, ScenarioKind
from ._optimum import ShortestPath, polyline_clearance, scenario_optimum, shortest_path
from ._path_problem import FEASIBILITY_TOL, FITNESSES, PathPolish, PathProblem, SplinePathProblem
from ._polyline import polyline_metrics, result_polyline
from ._route_graph import fit_spline, optimal_routes, problem_routes
from ._routes import polyline_route, spline_route
from ._scenario import (
    MAX_SPLINES,
    Scenario,
    list_scenarios,
    load_scenario,
    read_scenario_text,
    scenario_from_toml,
    scenario_to_toml,
    with_margin,
)
from ._spline import (
    HERMITE,
    bending_energy,
    curvature,
    evaluate,
    map_clearance,
    max_curvature,
    path_length,
    segment_coefficients,
)

__all__ = [
    "BBOB",
    "BBOBKind",
    "BBOBProblem",
    "BBOB_FUNCTIONS",
    "BENCHMARKS",
    "FEASIBILITY_TOL",
    "FITNESSES",
    "FUNCTION",
    "HERMITE",
    "MAX_SPLINES",
    "SCENARIO",
    "BenchmarkFunction",
    "ClearanceResult",
    "FunctionKind",
    "PathPolish",
    "PathProblem",
    "Scenario",
    "ScenarioKind",
    "ShortestPath",
    "SplinePathProblem",
    "bending_energy",
    "bbob_problem",
    "benchmark",
    "clearance",
    "clearance_where",
    "curvature",
    "evaluate",
    "fit_spline",
    "generate_scenario",
    "generate_hard_scenario",
    "GENERATED",
    "list_scenarios",
    "load_scenario",
    "map_clearance",
    "max_curvature",
    "path_length",
    "polyline_clearance",
    "polyline_metrics",
    "polyline_route",
    "optimal_routes",
    "problem_routes",
    "read_scenario_text",
    "result_polyline",
    "sampled_clearance",
    "scenario_from_toml",
    "scenario_optimum",
    "scenario_to_toml",
    "segment_coefficients",
    "shortest_path",
    "spline_route",
    "with_margin",
]

register_problem_kind(FUNCTION)
register_problem_kind(SCENARIO)
register_problem_kind(BBOB)
register_problem_kind(GENERATED)
# The path planners (graph, ompl-*, graph+ipopt) and the IPOPT polish of a path (the polish
# method ipopt) are in planners.paths, a layer above this package (docs/architecture.md);
# they are published as entry points (pyproject.toml).

#: Names this package exported before the path planners moved to ``planners.paths``: read
#: on access only, with a DeprecationWarning (this package never imports that layer itself).
MOVED = ("GraphRoutes", "OMPLPlanner", "OMPL_SOLVERS", "PLANNER_LABELS", "IpoptSettings")
MOVED += ("PathNLP", "path_nlp", "polish_path", "RefinedPolish", "refine_certified")
MOVED += ("refine_polish",)


def __getattr__(name: str) -> object:
    if name not in MOVED:
        raise AttributeError(f"module 'scenarios' has no attribute {name!r}")
    import importlib
    import warnings

    warnings.warn(
        f"scenarios.{name} moved to planners.paths.{name}", DeprecationWarning, stacklevel=2
    )
    return getattr(importlib.import_module("planners.paths"), name)
