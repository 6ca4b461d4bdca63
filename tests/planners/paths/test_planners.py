"""The path planners of ``planners.paths``: each against a reference computed by hand, the
old names that still resolve, and the store identities the move left unchanged."""

from __future__ import annotations

import dataclasses
import json
import warnings

import numpy as np
import pytest

import planners.paths
import scenarios
from analysis.harness import load_study
from planners import make_solver
from planners.paths import BITstar, GraphRoutes, OMPLPlanner, ompl_plan
from planners.validation import InputError
from scenarios import SplinePathProblem, fit_spline, load_scenario, polyline_metrics


def _best_so_far(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The evaluation-exact history of values ``f`` told in order: each strict
    improvement, and the last evaluation."""
    run = np.minimum.accumulate(f)
    at = [0] + [j for j in range(1, len(f)) if f[j] < run[j - 1]]
    if at[-1] != len(f) - 1:
        at.append(len(f) - 1)
    return run[at], np.array(at) + 1


@pytest.mark.parametrize("scene", ["paper", "cluttered", "corridor", "single-disk"])
@pytest.mark.parametrize("k", [1, 3, 4])
def test_graph_is_its_routes_evaluated_once(scene, k):
    problem = SplinePathProblem(load_scenario(scene))
    res = GraphRoutes(k=k).solve(problem, rng=5)
    X = problem.route_starts(k)  # the reference: the routes, fitted, evaluated by hand
    f = problem.evaluate(X)
    i = int(np.argmin(f))
    assert np.array_equal(res.x, X[i]) and res.fun == f[i]
    assert res.nfev == len(X) and res.nit == 0 and res.seed == 5
    assert res.success and res.message == f"{len(X)} route(s) of the visibility graph"
    assert np.array_equal(res.population, X) and np.array_equal(res.population_fun, f)
    history, axis = _best_so_far(f)
    assert np.array_equal(res.history, history) and np.array_equal(res.history_nfev, axis)
    assert res.last_fun == f[-1] and np.array_equal(res.initial_swarm, X)


@dataclasses.dataclass(frozen=True, eq=False)
class _Separated(SplinePathProblem):
    """A path problem whose graph has no route (as when start and goal are separated)."""

    def route_starts(self, k: int) -> np.ndarray:
        return np.zeros((0, self.dim))


def test_graph_without_a_route_answers_the_straight_line():
    problem = _Separated(load_scenario("paper"))
    res = GraphRoutes().solve(problem, rng=0)
    line = problem.straight_line()
    assert np.array_equal(res.x, line) and res.fun == problem.evaluate(line[None])[0]
    assert res.nfev == 1 and not res.success
    assert res.message == "no feasible route: the straight line"


def test_graph_refuses_a_problem_without_a_scene():
    with pytest.raises(InputError, match="graph: problem 'sphere-2d' is not a path problem"):
        GraphRoutes().solve(scenarios.benchmark("sphere", 2), rng=0)


@pytest.mark.parametrize("planner", ["bitstar", "rrtstar", "informedrrtstar"])
@pytest.mark.parametrize("seed", [0, 3])
def test_an_ompl_solver_is_one_plan_with_the_runs_seed(planner, seed):
    pytest.importorskip("ompl")
    problem = SplinePathProblem(load_scenario("paper"))
    solver = OMPLPlanner(planner, time_limit=60.0, iterations=300, clock="cpu")
    res = solver.solve(problem, rng=seed)
    # The reference: the plan made by hand with the seed the run's generator draws first.
    ompl_seed = int(np.random.default_rng(seed).integers(0, 2**31 - 1))
    path = ompl_plan(problem.scenario, planner, 60.0, ompl_seed, iterations=300, clock="cpu")
    length = polyline_metrics(problem.scenario, path.points)["length"]
    assert np.array_equal(res.solution, path.points) and res.fun == length
    assert np.array_equal(res.x, fit_spline(problem, path.points))
    assert res.nfev == 0 and res.success and res.message == path.status
    assert res.seed == seed and res.solver == f"ompl-{planner}"


def test_old_names_still_resolve():
    # A study file may name a solver by the module path it had before planners.paths.
    assert make_solver("scenarios._path_solvers:BITstar") == BITstar()
    assert make_solver("scenarios._path_solvers:GraphRoutes", k=2) == GraphRoutes(k=2)
    assert make_solver("scenarios:GraphRoutes") == GraphRoutes()
    assert type(make_solver("ompl-prmstar")) is planners.paths.PRMstar
    assert make_solver("graph+ipopt").base == GraphRoutes(k=4)
    for name in scenarios.MOVED:
        with pytest.warns(DeprecationWarning, match=f"scenarios.{name} moved to planners.paths"):
            assert getattr(scenarios, name) is getattr(planners.paths, name)
    with warnings.catch_warnings(), pytest.raises(AttributeError, match="no attribute 'Nope'"):
        warnings.simplefilter("error")
        scenarios.Nope  # noqa: B018


STUDY = """name = "moved-paths"
seed = 7
runs = 2
[[problems]]
scenario = "paper"
[[solvers]]
name = "graph"
[[solvers]]
name = "graph+ipopt"
[[solvers]]
name = "ompl-bitstar"
time_limit = 0.1
[[solvers]]
name = "ompl-rrtstar"
iterations = 50
clock = "cpu"
"""
#: The cells' hashes as the code before the move (commit 292f9a6) computed them.
BEFORE = {
    "graph": "de3039b596bb6aef",
    "graph+ipopt": "c0449d4b1a38d47d",
    "ompl-bitstar": "4c0e4c13109bd316",
    "ompl-rrtstar": "cc73db9cb1a436af",
}


def test_a_store_records_the_same_cells_as_before_the_move(tmp_path):
    path = tmp_path / "moved-paths.toml"
    path.write_text(STUDY)
    cells = load_study(path).cells()
    assert {c.solver: c.hash for c in cells} == BEFORE
    # What is hashed names a solver by its registered name and fields, no module.
    text = json.dumps([c.config["solver"] for c in cells])
    assert "scenarios" not in text and "planners" not in text
    assert cells[0].config["solver"] == {"name": "graph", "params": {"k": 4}}
