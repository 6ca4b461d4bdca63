"""SplinePathProblem: layout, fitness, exact feasibility, map clearance, solvers unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners import PSO, VPSO, InputError, Problem
from scenarios import SplinePathProblem, list_scenarios, load_scenario, map_clearance
from scenarios._spline import evaluate


@pytest.fixture(scope="module")
def paper():
    return SplinePathProblem(load_scenario("paper"))


def test_layout_round_trip(paper):
    assert isinstance(paper, Problem)
    assert paper.dim == 4 * paper.n_splines == paper.lower.size == paper.upper.size
    rng = np.random.default_rng(0)
    X = rng.uniform(paper.lower, paper.upper, size=(7, paper.dim))
    K, T = paper.decode(X)
    assert K.shape == (7, 6, 2) and T.shape == (7, 6, 2)
    np.testing.assert_array_equal(K[:, 0], np.broadcast_to(paper.scenario.start, (7, 2)))
    np.testing.assert_array_equal(K[:, -1], np.broadcast_to(paper.scenario.goal, (7, 2)))
    np.testing.assert_array_equal(paper.encode(K, T), X)
    np.testing.assert_array_equal(paper.decode(X[3])[0], K[3])


def test_tangent_bounds_documented_multiple(paper):
    scn = paper.scenario
    span = 2.0 * np.linalg.norm(scn.goal - scn.start) / scn.n_splines
    np.testing.assert_allclose(paper.upper[2 * (scn.n_splines - 1) :], span)
    np.testing.assert_allclose(paper.lower[: 2 * (scn.n_splines - 1)], np.tile(scn.lower, 4))


def test_straight_line_figures(paper):
    x = paper.straight_line()
    m = paper.metrics(x)
    scn = paper.scenario
    assert m["length"] == pytest.approx(np.linalg.norm(scn.goal - scn.start), rel=1e-12)
    assert m["max_curvature"] == pytest.approx(0.0, abs=1e-9)
    assert not m["feasible"]  # the paper scenario's straight line is unsafe by design
    assert m["optimality_gap"] < 0  # an unsafe path may be shorter than the optimum


def test_paper_fitness_formula(paper):
    x = paper.straight_line()
    length, clear, _ = paper.geometry(x[None])
    d = paper.scenario.d_safe
    want = length[0] * math.exp((d + 1) / (max(clear[0], 0) + 1))
    assert paper.evaluate(x[None])[0] == pytest.approx(want, rel=1e-12)


def test_penalty_fitness_orders_unsafe_after_safe():
    p = SplinePathProblem(load_scenario("single-disk"), fitness="penalty")
    assert p.name == "single-disk-penalty"
    x = p.straight_line()
    L = float(np.linalg.norm(p.scenario.goal - p.scenario.start))
    assert p.evaluate(x[None])[0] > 2 * L  # unsafe: length + L (1 + 10 v / d_safe)


def test_unknown_fitness():
    with pytest.raises(InputError, match="unknown fitness"):
        SplinePathProblem(load_scenario("paper"), fitness="fast")


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_map_clearance_matches_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    K = rng.uniform(0, 10, size=(3, 4, 2))
    T = rng.normal(scale=6, size=(3, 4, 2))
    lower, upper = np.array([0.0, 0.0]), np.array([10.0, 10.0])
    exact = map_clearance(K, T, lower, upper)
    P = evaluate(K, T, np.linspace(0, 1, 4001))  # (3, S, m, 2)
    dense = np.minimum(P - lower, upper - P).min(axis=(-1, -2, -3))
    assert np.all(exact <= dense + 1e-12)
    np.testing.assert_allclose(exact, dense, atol=1e-5)


@pytest.mark.parametrize("name", ["paper", "single-disk"])
def test_swarm_solvers_find_feasible_paths(name):
    p = SplinePathProblem(load_scenario(name))
    for cls in (PSO, VPSO):
        res = cls(iterations=100).solve(p, rng=0)
        m = p.metrics(res.x)
        assert m["feasible"], (cls.name, m)
        # The exact optimum is a lower bound of every feasible path.
        assert m["length"] >= p.optimal_length - 1e-9
        assert res.nfev == 20 * 101


def test_every_library_scenario_builds():
    for name in list_scenarios():
        p = SplinePathProblem(load_scenario(name))
        assert math.isfinite(p.optimal_length)
        assert p.evaluate(p.straight_line()[None]).shape == (1,)


def test_sample_shapes(paper):
    x = paper.straight_line()
    assert paper.sample(x, 10).shape == (5 * 10 + 1, 2)
    pts = paper.sample(np.stack([x, x]), 10)
    assert pts.shape == (2, 51, 2)
    np.testing.assert_allclose(pts[0, 0], paper.scenario.start)
    np.testing.assert_allclose(pts[0, -1], paper.scenario.goal)


def test_outside_depth_shortcut_equals_exact():
    from scenarios._path_problem import _outside_depth

    rng = np.random.default_rng(3)
    K = rng.uniform(0, 10, size=(400, 4, 2))
    T = rng.normal(scale=4, size=(400, 4, 2))
    lo, hi = np.zeros(2), np.full(2, 10.0)
    exact = np.maximum(-map_clearance(K, T, lo, hi), 0.0)
    assert (exact > 0).any() and (exact == 0).any()
    np.testing.assert_array_equal(_outside_depth(K, T, lo, hi), exact)
    # any batch shape, a single path included
    np.testing.assert_array_equal(
        _outside_depth(K.reshape(20, 20, 4, 2), T.reshape(20, 20, 4, 2), lo, hi),
        exact.reshape(20, 20),
    )
    assert _outside_depth(K[0], T[0], lo, hi) == exact[0]


def test_optimum_never_above_planned_paths_on_random_scenes():
    from planners import make_solver
    from scenarios import generate_scenario

    refine = make_solver("vpso+ipopt", iterations=40)
    checked = 0
    for seed in range(6):
        p = SplinePathProblem(generate_scenario(8, seed))
        for res in [VPSO(iterations=40).solve(p, rng=seed), refine.solve(p, rng=seed)]:
            m = p.for_path(res.x).metrics(res.x)
            if m["feasible"]:
                checked += 1
                assert m["length"] >= p.optimal_length * (1 - 1e-9), (seed, m)
    assert checked >= 6


class _Echo:
    """A polish method of a path that only says what it was handed (a PathPolish)."""

    method = "echo"

    def polish_path(self, problem, x0, budget):
        return ("polish", problem, x0, budget)

    def refine_path(self, problem, x):
        return ("refine", problem, x)

    def path_starts(self, problem, chosen):
        return ("starts", problem, chosen)

    def path_bounds(self, problem, X):
        return ("bounds", problem, X)


def test_the_path_problem_hands_its_polish_to_the_method(paper):
    # scenarios holds no polish: each capability is the method's (planners.paths above).
    from scenarios import PathPolish

    echo, x, X, budget = _Echo(), paper.straight_line(), paper.straight_line()[None], object()
    assert isinstance(echo, PathPolish)
    calls = [
        (paper.polish(x, echo, budget), ("polish", paper, x, budget)),
        (paper.polish(x, echo), ("polish", paper, x, None)),
        (paper.refine(x, echo), ("refine", paper, x)),
        (paper.global_starts(echo, X), ("starts", paper, X)),
        (paper.start_bounds(echo, X), ("bounds", paper, X)),
    ]
    for got, want in calls:  # the very objects, handed on
        assert len(got) == len(want) and all(g is w for g, w in zip(got, want, strict=True))


def test_without_settings_the_polish_is_the_ipopt_methods_defaults(paper):
    from planners import polisher
    from planners.paths import IpoptSettings

    assert polisher("ipopt") is IpoptSettings
    x0 = paper.straight_line()
    default, given = paper.polish(x0), paper.polish(x0, IpoptSettings())
    assert default.success and np.array_equal(default.x, given.x)
    assert (default.nfev, default.message) == (given.nfev, given.message)


def test_a_settings_object_of_another_method_is_one_line(paper):
    class Halfway:  # a method's settings without the polish of a path
        method = "echo"

        def polish_path(self, problem, x0, budget):
            return None

    with pytest.raises(InputError, match=r"paper: no polish method 'echo' \(only 'ipopt'\)"):
        paper.polish(paper.straight_line(), Halfway())
    with pytest.raises(InputError, match="no polish method 'int'"):
        paper.refine(paper.straight_line(), 3)
