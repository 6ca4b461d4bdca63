"""The global polish of ``vpso+ipopt``: IPOPT from the swarm's best route classes *and* from
the visibility graph's shortest routes (``IpoptSettings.graph_routes``), so a swarm stuck in a
suboptimal class still ends in the optimal one; ``graph_routes=0`` is the plain polish."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from planners import (
    GlobalStarts,
    OptimizeResult,
    Polish,
    PolishBudget,
    Polished,
    make_solver,
    solver_parameters,
)
from planners.paths import IpoptSettings
from scenarios import SplinePathProblem, load_scenario
from scenarios._route_graph import optimal_routes, problem_routes

#: Seeds where VPSO (100 iterations) ends outside the optimal route class (measured).
STUCK = {"paper": 1, "cluttered": 2}


@pytest.fixture(scope="module", params=sorted(STUCK))
def case(request):
    name = request.param
    problem = SplinePathProblem(load_scenario(name))
    seed = STUCK[name]
    # retry_finer=1: the swarm's own starts as they are (a retry on 10 splines would start
    # from the graph's shortest path of the class, test_a_polish_that_fails_is_retried...).
    plain = make_solver("vpso+ipopt", graph_routes=0, retry_finer=1).solve(problem, rng=seed)
    full = make_solver("vpso+ipopt", retry_finer=1).solve(problem, rng=seed)
    return problem, seed, plain, full


def test_the_registered_default_polishes_the_graphs_shortest_route():
    params = {p.name: p.default for p in solver_parameters("vpso+ipopt")}
    assert params["graph_routes"] == 4 and params["iterations"] == 100
    assert {p.name: p.default for p in solver_parameters("pso+ipopt")}["graph_routes"] == 4
    assert IpoptSettings().graph_routes == 0  # the method's own default: the plain polish
    assert make_solver("graph+ipopt").settings.graph_routes == 0
    assert make_solver("ompl-bitstar+ipopt").settings.graph_routes == 0


def test_the_swarm_alone_ends_in_a_suboptimal_class(case):
    problem, _, plain, _ = case
    assert problem.route(plain.x) not in optimal_routes(problem)
    assert plain.extra["polish_start"] == "swarm"
    assert plain.extra["swarm_route_optimal"] is False


def test_graph_starts_reach_the_optimal_class_certified(case):
    problem, _, plain, full = case
    m = problem.metrics(full.x)
    assert m["feasible"] and full.extra["polish_accepted"]
    assert problem.route(full.x) in optimal_routes(problem)
    assert m["optimality_gap"] < 0.005 < problem.metrics(plain.x)["optimality_gap"]
    assert full.extra["polish_start"] == "graph route 1"
    assert full.extra["swarm_route_optimal"] is False  # the swarm's own route was not


def test_evaluations_are_counted_as_for_the_plain_polish(case):
    """nfev = the base's + IPOPT's objective evaluations + one per polished point."""
    problem, seed, plain, full = case
    base = make_solver("vpso", iterations=100).solve(problem, rng=seed)
    for run in (plain, full):
        e = run.extra
        spent = base.nfev + e["polish_nfev"]
        assert spent < run.nfev <= spent + e["polish_starts"]
        assert run.history_nfev[-1] == run.nfev
    # The graph's 4 routes joined; all but the one polished were pruned or covered.
    assert full.extra["polish_starts"] == 1 and full.extra["polish_pruned"] >= 3


def test_setting_zero_is_the_plain_polish_bit_for_bit():
    """Figures of the polish before the graph starts existed (same machine, seed 0)."""
    problem = SplinePathProblem(load_scenario("paper"))
    run = make_solver("vpso+ipopt", graph_routes=0).solve(problem, rng=0)
    assert run.fun == 13.253651470166375 and run.nfev == 2315
    assert run.extra["polish_starts"] == 2 and run.extra["polish_nit"] == 201


def test_a_class_the_swarm_covers_is_polished_again_only_when_its_polish_failed():
    """``cluttered`` seed 0: the swarm is in the optimal class but IPOPT cannot certify its
    start; the graph's route of that class is then polished and wins."""
    problem = SplinePathProblem(load_scenario("cluttered"))
    plain = make_solver("vpso+ipopt", graph_routes=0, retry_finer=1).solve(problem, rng=0)
    full = make_solver("vpso+ipopt", retry_finer=1).solve(problem, rng=0)
    assert not problem.metrics(plain.x)["feasible"] and plain.extra["polish_start"] is None
    assert full.extra["swarm_route_optimal"] is True
    assert problem.metrics(full.x)["feasible"] and full.extra["polish_start"] == "graph route 1"


def test_global_starts_label_and_cover():
    problem = SplinePathProblem(load_scenario("paper"))
    assert isinstance(problem, GlobalStarts)
    best = problem.route_starts(1)
    starts, info = problem.global_starts(IpoptSettings(graph_routes=2), best)
    assert [s[0] for s in starts] == ["graph route 1", "graph route 2"]
    assert starts[0][2] == 0 and starts[1][2] is None  # route 1 is best's own class
    assert info == {"swarm_route_optimal": True}
    assert problem.global_starts(IpoptSettings(), best) == ([], info)


def test_a_base_without_population_polishes_its_own_path_only():
    """An OMPL-like base (no population): the graph's routes are not polished, whatever
    the setting (the polish measures the base's path)."""
    problem = SplinePathProblem(load_scenario("paper"))
    x = problem.route_starts(2)[1]  # a path of the second class

    class Base:
        name = "fixed"

        def solve(self, problem, *, rng=None):
            f = float(problem.evaluate(x[None, :])[0])
            return OptimizeResult(
                x=x, fun=f, nfev=1, nit=1, success=True, message="fixed", solver="fixed",
                seed=None, history=np.array([f]), history_nfev=np.array([1]),
                wall_time_s=0.0, problem=problem.name,
            )  # fmt: skip

    run = Polished(Base(), IpoptSettings(graph_routes=2)).solve(problem, rng=0)
    assert run.extra["polish_starts"] == 1 and run.extra["polish_start"] == "swarm"
    assert problem.route(run.x) == problem.route(x)


@pytest.mark.parametrize("name", ["paper", "cluttered"])
def test_every_certified_polish_is_at_least_its_start_bound(name):
    """The bound of a start is its class's exact shortest length (the graph's): no
    certified polish from it is shorter, and it stays in that class."""
    problem = SplinePathProblem(load_scenario(name))
    settings = IpoptSettings()
    X = problem.route_starts(4)
    bounds = problem.start_bounds(settings, X)
    lengths = [r.length for r in problem_routes(problem, 4)]
    np.testing.assert_allclose(bounds, lengths, rtol=0, atol=0)
    assert np.all(np.diff(bounds) > 0)
    for x0, bound in zip(X, bounds, strict=True):
        pol = problem.polish(x0, settings)
        assert pol.success
        m = problem.metrics(pol.x)
        assert bound < m["length"] < bound * 1.005
        assert problem.route(pol.x) == problem.route(x0)
    off = problem.start_bounds(IpoptSettings(prune=False), X)
    assert np.all(off == -np.inf)


@pytest.mark.parametrize("name", ["paper", "cluttered"])
def test_pruning_skips_only_starts_that_cannot_win(name):
    """graph+ipopt: the shortest class first; the others' bounds are above its certified
    length, so they are skipped, and the result is the one of polishing every start."""
    problem = SplinePathProblem(load_scenario(name))
    pruned = make_solver("graph+ipopt").solve(problem, rng=0)
    every = make_solver("graph+ipopt", prune=False).solve(problem, rng=0)
    assert pruned.extra["polish_starts"] == 1 and pruned.extra["polish_pruned"] == 3
    assert every.extra["polish_starts"] == 4 and every.extra["polish_pruned"] == 0
    np.testing.assert_array_equal(pruned.x, every.x)  # same start, same solves: bit for bit
    assert pruned.fun == every.fun and pruned.nfev < every.nfev


def test_of_one_class_the_graphs_start_goes_first():
    """vpso+ipopt, a seed whose swarm ends in the optimal class: the graph's route of that
    class is polished first (nearer the class's shortest path) and the swarm's start of
    the same class is then not polished again."""
    problem = SplinePathProblem(load_scenario("cluttered"))
    run = make_solver("vpso+ipopt").solve(problem, rng=1)
    assert run.extra["swarm_route_optimal"] is True
    assert run.extra["polish_start"] == "graph route 1" and run.extra["polish_starts"] == 1
    assert run.extra["polish_pruned"] == 4  # the swarm's other class and 3 graph routes


def _hard(name: str) -> SplinePathProblem:
    from scenarios._generate import GENERATED

    return GENERATED.build(GENERATED.parse({"generated": name}, "test", None))


def test_a_polish_that_fails_is_retried_on_more_splines():
    """``hard-17``: the optimum's class passes a gap no 5-spline path clears at d_safe
    (IPOPT ends 0.002 inside a disk); on 10 splines from the class's shortest path the
    polish certifies, 0.17% above L*, where without the retry the best is the second
    class, 1.15% above."""
    problem = _hard("hard-17")
    start = problem.route_starts(1)[0]
    once = problem.polish(start, IpoptSettings(retry_finer=1))
    assert not once.success and once.problem is None
    pol = problem.polish(start, IpoptSettings())
    assert pol.success and pol.problem.n_splines == 10 and pol.extra["segments"] == 10
    assert pol.nfev > once.nfev and "on 10 splines from its class's shortest path" in pol.message
    m = pol.problem.metrics(pol.x)
    assert m["feasible"] and 0.0 < m["optimality_gap"] < 0.003
    run = make_solver("graph+ipopt").solve(problem, rng=0)
    assert run.x.shape == (40,) and run.extra["polish_segments"] == 10
    np.testing.assert_allclose(run.fun, m["length"], rtol=1e-12)
    plain = make_solver("graph+ipopt", retry_finer=1).solve(problem, rng=0)
    assert plain.x.shape == (20,) and problem.metrics(plain.x)["optimality_gap"] > 0.01


def test_a_retried_path_is_refined_from_its_own_splines():
    """After a retry on 10 splines the ``segments`` setting reads the retried path: 15 (a
    multiple of 5, not of 10) leaves it as it is, ``adaptive`` refines it."""
    problem = _hard("hard-17")
    kept = make_solver("graph+ipopt", k=1, segments=15).solve(problem, rng=0)
    assert kept.x.shape == (40,) and kept.extra["polish_segments"] == 10
    finer = make_solver("graph+ipopt", k=1, segments="adaptive").solve(problem, rng=0)
    path = problem.for_path(finer.x)
    assert path.n_splines >= 10 and path.metrics(finer.x)["feasible"]
    assert finer.extra["polish_segments"] == path.n_splines


def test_a_budget_that_capped_the_polish_stops_the_retry_a_lower_max_iter_does_not():
    """The retry reads the fact (``PolishBudget.capped``), not ``max_iter``: a user's own
    ``max_iter=150`` (below the default 200) is retried on 10 splines and certifies, as the
    default does; the same cap set by a budget is not retried (it would spend it twice)."""
    problem = _hard("hard-17")
    start = problem.route_starts(1)[0]
    own = problem.polish(start, IpoptSettings(max_iter=150))
    assert own.success and own.problem.n_splines == 10 and own.extra["segments"] == 10
    assert "on 10 splines from its class's shortest path" in own.message
    budget = PolishBudget(evaluations=150, of=2170, capped=True)
    capped = problem.polish(start, IpoptSettings(max_iter=150), budget)
    assert not capped.success and "splines" not in capped.message
    assert capped.nfev < own.nfev and capped.problem is None
    free = problem.polish(start, IpoptSettings(max_iter=150), PolishBudget(10_000, 12_000))
    assert free.success and free.nfev == own.nfev  # a budget that did not cap: retried
    run = make_solver("graph+ipopt", max_iter=150).solve(problem, rng=0)  # the planner too
    assert run.extra["polish_segments"] == 10 and run.x.shape == (40,)


def test_a_retried_path_is_counted_as_the_harness_counts():
    """The value of a path retried on more splines is an evaluation of the finer problem,
    counted as the polish's own (``polish_nfev``): the problem seen counts the rest."""
    from planners import Counted

    counted = Counted(_hard("hard-17"))
    run = make_solver("graph+ipopt", k=2).solve_many(counted, [0])[0]
    assert run.extra["polish_segments"] == 10
    assert run.nfev - run.polish_nfev == counted.seen  # the field the harness reads
    assert run.polish_nfev == run.extra["polish_nfev"]  # and the key stores keep


def test_a_start_in_a_class_without_a_feasible_path_is_not_polished():
    """``corridor``: the graph lists 1 class of the 4 asked, so it lists every class with a
    feasible path; a swarm start of another class crosses a wall as no feasible path does,
    its bound is inf and it is skipped (it cost 0.3-2.7 CPU-s a plan, failed or retried)."""
    problem = SplinePathProblem(load_scenario("corridor"))
    assert len(problem_routes(problem, 4)) == 1
    run = make_solver("vpso+ipopt").solve(problem, rng=1)
    assert run.extra["polish_starts"] == 1 and run.extra["polish_pruned"] >= 1
    assert run.x.shape == (20,) and run.extra["polish_start"] == "graph route 1"
    X = np.asarray(run.population)
    bounds = problem.start_bounds(IpoptSettings(), X)
    listed = problem_routes(problem, 4)[0]
    mine = np.array([problem.route(x) == listed.signature for x in X])
    assert (~mine).any()
    np.testing.assert_array_equal(bounds, np.where(mine, listed.length, np.inf))


def test_the_retry_is_decided_on_the_polish_and_its_budget():
    """``retry_due``, the one rule: a failed polish is retried unless its budget stopped it
    (the budget lowered IPOPT's cap and IPOPT ended there, or < 2 evaluations are left);
    the retry is capped to what is left."""
    from planners.paths._ipopt_starts import retry_due

    def failed(status, nfev=50):
        return Polish(np.zeros(20), False, nfev, 10, "x", {"ipopt_status": status})

    own = IpoptSettings(max_iter=30)
    assert retry_due(failed("Maximum_Iterations_Exceeded"), own, 5, None) is own
    assert retry_due(replace(failed("x"), success=True), own, 5, None) is None
    assert retry_due(failed("x"), IpoptSettings(retry_finer=1), 5, None) is None
    assert retry_due(failed("x"), own, 30, None) is None  # 60 splines > MAX_SPLINES
    capped = PolishBudget(150, 2170, capped=True)
    settings = IpoptSettings(max_iter=150)
    assert retry_due(failed("Maximum_Iterations_Exceeded"), settings, 5, capped) is None
    again = retry_due(failed("Infeasible_Problem_Detected"), settings, 5, capped)
    assert again.max_iter == 100 and again.retry_finer == 2  # 150 - 50 left
    assert retry_due(failed("Infeasible_Problem_Detected", 149), settings, 5, capped) is None
    roomy = PolishBudget(1000, 3020)  # it did not lower the cap: the user's 30 stays
    assert retry_due(failed("Maximum_Iterations_Exceeded"), own, 5, roomy) is own
