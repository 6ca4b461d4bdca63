"""The swarms' hybrid initialisation (``init_routes``): a share of the initial particles on
the problem's route classes, the rest the plain uniform swarm."""

from __future__ import annotations

import numpy as np
import pytest

from planners import PSO, VPSO, InputError, RouteParticles, make_solver
from scenarios import SplinePathProblem, benchmark, load_scenario
from scenarios._path_problem import ROUTE_CLASSES, ROUTE_JITTER


@pytest.fixture(scope="module")
def cluttered() -> SplinePathProblem:
    return SplinePathProblem(load_scenario("cluttered"))


def _near_route(problem, X: np.ndarray) -> np.ndarray:
    """For each row of ``X``: the index of the route spline it lies within the jitter of
    (every component), -1 if none."""
    base = problem.route_starts_cached()
    tol = ROUTE_JITTER * (problem.upper - problem.lower) + 1e-12
    close = np.all(np.abs(X[:, None, :] - base[None]) <= tol, axis=-1)  # (n, m)
    return np.where(close.any(axis=1), np.argmax(close, axis=1), -1)


@pytest.mark.parametrize(("share", "placed"), [(0.25, 5), (0.5, 10), (0.06, 1), (0.02, 0)])
def test_places_the_stated_number_on_the_routes(cluttered, share, placed):
    X = VPSO(iterations=1, init_routes=share).start(cluttered, rng=3).ask()
    which = _near_route(cluttered, X)
    m = cluttered.route_starts_cached().shape[0]
    assert m == ROUTE_CLASSES
    # exactly the first ``placed`` rows, particle i on route i mod m; the others are uniform
    np.testing.assert_array_equal(which[:placed], np.arange(placed) % m)
    assert np.all(which[placed:] == -1)


def test_the_rest_is_the_plain_swarm_and_reproducible(cluttered):
    plain = PSO(iterations=1).start(cluttered, rng=7).ask()
    hybrid = PSO(iterations=1, init_routes=0.25).start(cluttered, rng=7).ask()
    np.testing.assert_array_equal(hybrid[5:], plain[5:])
    assert not np.allclose(hybrid[:5], plain[:5])
    a = VPSO(iterations=20, init_routes=0.25).solve(cluttered, rng=11)
    b = VPSO(iterations=20, init_routes=0.25).solve_many(cluttered, [5, 11])[1]
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.initial_swarm, b.initial_swarm)


def test_route_particles_start_near_the_optimum(cluttered):
    # the first route is the exact optimum's class: its fitted spline is within 2% of L*
    X = VPSO(iterations=1, init_routes=0.25).start(cluttered, rng=0).ask()
    length = cluttered.geometry(X[:1])[0][0]
    assert length == pytest.approx(cluttered.optimal_length, rel=0.02)


def test_problems_without_routes_refuse_the_option():
    sphere = benchmark("sphere", 4)
    assert not isinstance(sphere, RouteParticles)
    with pytest.raises(InputError, match="names no route classes") as err:
        VPSO(iterations=5, init_routes=0.25).solve(sphere, rng=0)
    assert "\n" not in str(err.value)
    assert VPSO(iterations=5, init_routes=0.0).solve(sphere, rng=0).nit == 5


def test_option_is_validated_registered_and_absent_from_default_params():
    with pytest.raises(InputError, match="init_routes"):
        VPSO(init_routes=1.5)
    assert "init_routes" not in VPSO().params()  # stores written before it keep their hashes
    assert VPSO(init_routes=0.25).params()["init_routes"] == 0.25
    assert make_solver("vpso+ipopt", init_routes=0.25).base.init_routes == 0.25


@pytest.mark.slow
@pytest.mark.parametrize("fitness", ["paper", "feasible-first"])
def test_hybrid_vpso_is_feasible_on_cluttered(fitness):
    # issue 21's target: >= 19 of 20 runs at 100 iterations (plain VPSO: 15 and 13 of 20)
    p = SplinePathProblem(load_scenario("cluttered"), fitness=fitness)
    runs = VPSO(iterations=100, init_routes=0.25).solve_many(p, list(range(20)))
    assert sum(bool(p.metrics(r.x)["feasible"]) for r in runs) >= 19
