"""Concrete problems: the benchmark functions and the obstacle scenarios."""

from ._functions import BENCHMARKS, BenchmarkFunction, benchmark
from ._optimum import ShortestPath, polyline_clearance, scenario_optimum, shortest_path
from ._path_problem import FEASIBILITY_TOL, FITNESSES, SplinePathProblem, map_clearance
from ._scenario import (
    Scenario,
    generate_scenario,
    list_scenarios,
    load_scenario,
    scenario_from_toml,
    scenario_to_toml,
)

__all__ = [
    "FEASIBILITY_TOL",
    "FITNESSES",
    "SplinePathProblem",
    "map_clearance",
    "BENCHMARKS",
    "BenchmarkFunction",
    "Scenario",
    "ShortestPath",
    "benchmark",
    "generate_scenario",
    "list_scenarios",
    "load_scenario",
    "polyline_clearance",
    "scenario_from_toml",
    "scenario_optimum",
    "scenario_to_toml",
    "shortest_path",
]
