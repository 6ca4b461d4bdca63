"""The IPOPT polish of a spline path: expressions against numpy, certification, and the
``+ipopt`` solvers built by composition (``planners.Polished``)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners import Polished, make_solver, solver_parameters
from planners.paths import IpoptSettings, path_nlp, polish_path
from planners.validation import InputError
from scenarios import (
    SplinePathProblem,
    benchmark,
    evaluate,
    generate_scenario,
    load_scenario,
    scenario_optimum,
    segment_coefficients,
)

# A short swarm keeps the tests fast; the refinement does the rest.
FAST = {"particles": 16, "iterations": 30}


@pytest.fixture(scope="module")
def paper():
    return SplinePathProblem(load_scenario("paper"))


@pytest.fixture(scope="module")
def disk():
    return SplinePathProblem(load_scenario("single-disk"))


@pytest.fixture(scope="module")
def disk_runs(disk):
    return make_solver("vpso+ipopt", **FAST).solve_many(disk, [0, 1, 2])


def _random_particles(problem, seed, n):
    rng = np.random.default_rng(seed)
    return problem.lower + rng.random((n, problem.dim)) * (problem.upper - problem.lower)


# --------------------------------------------------------------------------- expressions


def gauss_legendre_length(K, T, nodes):
    """Slow reference of the NLP's length: ``nodes``-point Gauss-Legendre quadrature of the
    speed on every segment (``path_length`` itself uses adaptive panels)."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    x, w = (x[:, None] + 1.0) / 2.0, w / 2.0
    total = 0.0
    for c in segment_coefficients(K, T):
        v = c[1] + (2.0 * c[2] + 3.0 * c[3] * x) * x
        total += w @ np.hypot(v[:, 0], v[:, 1])
    return float(total)


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_casadi_length_equals_numpy(seed):
    problem = SplinePathProblem(load_scenario("paper"))
    nlp = path_nlp(problem)
    for x in _random_particles(problem, seed, 4):
        K, T = problem.decode(x)
        want = gauss_legendre_length(K, T, nlp.settings.length_nodes)
        # sqrt(|r'|^2 + eps) biases each node by at most sqrt(eps) = 1e-6 L / S.
        assert float(nlp.length(x)) == pytest.approx(want, rel=1e-9, abs=1e-5)


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_casadi_constraints_equal_numpy(seed):
    problem = SplinePathProblem(load_scenario("paper"))
    scn, nlp = problem.scenario, path_nlp(problem)
    rng = np.random.default_rng(seed)
    x = _random_particles(problem, seed, 1)[0]
    K, T = problem.decode(x)
    S = problem.n_splines
    # The fixed samples: every segment's points at its sample parameters.
    pts = evaluate(K, T, nlp.sample_t)[nlp.sample_segment, np.arange(nlp.n_samples)]
    np.testing.assert_allclose(nlp.sample_points(x), pts, rtol=1e-12, atol=1e-12)
    d = np.sqrt(((pts[:, None, :] - scn.centers) ** 2).sum(axis=-1)) - (nlp.inflated + 1e-3)
    slack = nlp.slack(x, 1e-3)
    np.testing.assert_allclose(slack[:, : scn.n_obstacles], d, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(slack[:, -4], pts[:, 0] - scn.lower[0] - 1e-3, atol=1e-12)
    np.testing.assert_allclose(slack[:, -1], scn.upper[1] - 1e-3 - pts[:, 1], atol=1e-12)
    # Slots at random (segment, t): disks |r - c|^2 and half-planes -2 c . r, segment-major.
    shape = nlp.shape(8)
    q = np.zeros((S, shape.capacity, 4))
    q[..., 0] = rng.random((S, shape.capacity))
    q[..., 1] = rng.integers(0, 2, (S, shape.capacity))
    q[..., 2:] = rng.normal(size=(S, shape.capacity, 2)) * 5
    g = np.asarray(shape.evaluate(x, np.concatenate([nlp.head, q.ravel()]))[2]).ravel()
    seg = np.repeat(np.arange(S), shape.capacity)
    q = q.reshape(-1, 4)
    r = evaluate(K, T, q[:, 0])[seg, np.arange(len(seg))]
    c, w = q[:, 2:], q[:, 1]
    want = np.where(w == 1, ((r - c) ** 2).sum(axis=-1), -2 * (c * r).sum(axis=-1))
    np.testing.assert_allclose(g, want, rtol=1e-10, atol=1e-10)


def test_nlp_is_built_once_per_scenario_and_settings(paper):
    a = path_nlp(paper)
    assert path_nlp(SplinePathProblem(load_scenario("paper"), fitness="penalty")) is a
    assert path_nlp(paper, IpoptSettings(margin=2e-3, rounds=1)) is a
    b = path_nlp(paper, IpoptSettings(samples_per_segment=8))
    assert b is not a and b.n_samples == 8 * 5 - 1
    # The solvers depend on the shape only: one build serves both, and every scene.
    assert (
        b.shape(32)
        is a.shape(32)
        is path_nlp(SplinePathProblem(load_scenario("cluttered"))).shape(32)
    )
    assert a.shape(30) is a.shape(32)  # capacities come in steps
    assert path_nlp(paper, IpoptSettings(smoothness=0.5)).shape(32) is not a.shape(32)


#: Lengths the polish reached from the graph's 4 routes (``graph``, ``k=4``) with the
#: previous implementation (every sample against every obstacle, commit fdcd3be).
PREVIOUS = {
    "paper": [13.04011245884305, 13.084945382827907, 13.161869457509905, 13.253651469540035],
    "cluttered": [13.231324069037049, 13.770966954436194, 13.829389945100075, 13.887653645040455],
}
#: Starts where the constraints within reach lead IPOPT to the same optimum (the others:
#: another local optimum of the same program, within 1e-3 of the length, shorter or longer).
SAME = {"paper": [0, 2], "cluttered": [0, 2, 3]}


def _graph_starts(problem):
    return list(make_solver("graph", k=4).solve(problem, rng=0).population)


def _check_polish(problem, x0, settings, want, rel):
    pol = polish_path(problem, x0, settings)
    assert pol.success, pol.message
    m = problem.metrics(pol.x)
    assert m["clearance"] > problem.scenario.d_safe and m["map_clearance"] >= 0
    assert m["length"] == pytest.approx(want, rel=rel)
    # Every sample constraint of the full program holds, carried or not.
    assert path_nlp(problem, settings).slack(pol.x, settings.margin).min() >= -1e-9
    return pol


@pytest.mark.parametrize("name", ["paper", "cluttered"])
def test_constraints_within_reach_give_the_previous_results(name):
    problem = SplinePathProblem(load_scenario(name))
    for k, x0 in enumerate(_graph_starts(problem)):
        rel = 1e-6 if k in SAME[name] else 1e-3
        _check_polish(problem, x0, IpoptSettings(), PREVIOUS[name][k], rel)


@pytest.mark.parametrize("name", ["paper", pytest.param("cluttered", marks=pytest.mark.slow)])
def test_every_pair_reproduces_the_previous_implementation(name):
    problem = SplinePathProblem(load_scenario(name))
    for k, x0 in enumerate(_graph_starts(problem)):
        _check_polish(problem, x0, IpoptSettings(reach=1e9), PREVIOUS[name][k], 1e-6)


def test_a_solve_through_an_omitted_obstacle_restarts_where_it_began():
    # A feasible VPSO start on a generated scene whose first solve, carrying only the
    # obstacles within reach, ran through another one; continuing from inside it, IPOPT
    # reported Infeasible_Problem_Detected. Restarted from the solve's start, it certifies.
    rng = np.random.default_rng(2024)
    ks = rng.integers(3, 16, 8)
    scenes = [generate_scenario(int(k), rng, name=f"gen{i}") for i, k in enumerate(ks)]
    problem = SplinePathProblem(scenes[6])
    x0 = make_solver("vpso", iterations=100).solve(problem, rng=0).x
    assert problem.metrics(x0)["feasible"]
    pol = polish_path(problem, x0)
    assert pol.success, pol.message
    assert problem.metrics(pol.x)["clearance"] > problem.scenario.d_safe


def test_omitted_constraints_are_added_when_violated(paper):
    # reach 0: a solve carries only the obstacles a segment touches; the straight line cuts
    # one, and the path then meets others, which the exchange adds.
    pol = polish_path(paper, paper.straight_line(), IpoptSettings(reach=0.0))
    assert pol.success, pol.message
    assert paper.metrics(pol.x)["clearance"] > paper.scenario.d_safe
    assert path_nlp(paper).slack(pol.x, 1e-3).min() >= -1e-9


# --------------------------------------------------------------------------- the polish
def _vpso_ipopt(**params):
    return make_solver("vpso+ipopt", **{**FAST, **params})


def test_single_disk_reaches_the_closed_form_optimum(disk, disk_runs):
    scn = disk.scenario
    R = scn.radii[0] + scn.d_safe
    d = float(np.linalg.norm(scn.start - scn.centers[0]))
    closed = 2 * math.sqrt(d * d - R * R) + R * (math.pi - 2 * math.acos(R / d))
    assert scenario_optimum(scn).length == pytest.approx(closed, rel=1e-9)
    for run in disk_runs:
        e = run.extra
        assert e["polish_accepted"], e["polish_reason"]
        m = disk.for_path(run.x).metrics(run.x)
        assert m["clearance"] > scn.d_safe  # certified exactly
        assert m["feasible"]
        assert 0 <= m["length"] / closed - 1 <= 0.005
        assert run.fun == pytest.approx(m["length"], rel=1e-12)  # fitness factor 1
        assert run.fun <= e["base_fun"]


def test_paper_polish_is_certified(paper):
    runs = _vpso_ipopt().solve_many(paper, [3, 4])
    assert any(run.extra["polish_accepted"] for run in runs)
    for run in runs:
        if run.extra["polish_accepted"]:
            assert paper.for_path(run.x).metrics(run.x)["clearance"] > paper.scenario.d_safe
        assert run.fun <= run.extra["base_fun"]


def test_iteration_limit_keeps_the_base_result(disk, disk_runs):
    run = _vpso_ipopt(max_iter=1).solve(disk, rng=0)
    e = run.extra
    assert not e["polish_accepted"]
    assert "Maximum_Iterations_Exceeded" in e["polish_reason"]
    assert e["polish_ipopt_status"] == "Maximum_Iterations_Exceeded"
    swarm = make_solver("vpso", **FAST).solve(disk, rng=0)
    np.testing.assert_array_equal(run.x, swarm.x)
    assert run.fun == swarm.fun
    # The failed polish's evaluations are counted, and the history ends at nfev.
    assert run.nfev == swarm.nfev + e["polish_nfev"] and e["polish_nfev"] > 0
    assert run.history_nfev[-1] == run.nfev and run.history[-1] == swarm.fun


@pytest.mark.parametrize(
    "margin, reason",
    [(3.0, "ipopt failed"), (6.0, "the margin 6 leaves no room in the map")],
)
def test_impossible_margin_fails_the_polish(disk, margin, reason):
    x0 = make_solver("vpso", **FAST).solve(disk, rng=0).x
    pol = polish_path(disk, x0, IpoptSettings(margin=margin, max_iter=60))
    assert not pol.success and pol.message.startswith(reason)
    np.testing.assert_array_equal(pol.x, x0)


def test_never_worse_than_a_feasible_seed(disk, disk_runs):
    # Polishing the polished path with a larger margin gives a longer, safer path: rejected.
    x1 = disk_runs[0].x
    base = dataclasses.replace(disk_runs[0], extra={})
    run = Polished(make_solver("vpso", **FAST), IpoptSettings(margin=0.05))._polish(disk, base)
    assert disk.metrics(x1)["feasible"] and not run.extra["polish_accepted"]
    assert "not better than" in run.extra["polish_reason"]
    np.testing.assert_array_equal(run.x, x1)


@settings(max_examples=5, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["single-disk", "paper"]))
def test_property_kept_path_is_no_worse_and_certified(seed, name):
    problem = SplinePathProblem(load_scenario(name))
    run = make_solver("vpso+ipopt", particles=12, iterations=20).solve(problem, rng=seed)
    e, m = run.extra, problem.for_path(run.x).metrics(run.x)
    assert run.fun == m["fitness"] and run.fun <= e["base_fun"]
    if e["polish_accepted"]:
        assert m["clearance"] > problem.scenario.d_safe and m["map_clearance"] >= 0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["corridor", "cluttered"])
def test_hard_scenarios_certified_where_the_route_is_feasible(name):
    problem = SplinePathProblem(load_scenario(name))
    swarm = make_solver("vpso", iterations=100)
    for base, run in zip(
        swarm.solve_many(problem, list(range(6))),
        make_solver("vpso+ipopt").solve_many(problem, list(range(6))),
        strict=True,
    ):
        if problem.metrics(base.x)["feasible"]:
            assert run.extra["polish_accepted"], run.extra["polish_reason"]
            assert problem.for_path(run.x).metrics(run.x)["clearance"] > problem.scenario.d_safe


def test_infeasible_seed_is_repaired(disk):
    # A path bent away from the centre but still through the inflated disk.
    K, T = disk.decode(disk.straight_line())
    K = K.copy()
    K[1:-1] += np.array([-1.0, 1.0]) * np.sin(np.linspace(0, np.pi, 6))[1:-1, None]
    x0 = disk.encode(K, T)
    pol = disk.polish(x0)
    assert not disk.metrics(x0)["feasible"]
    assert pol.success and disk.metrics(pol.x)["clearance"] > disk.scenario.d_safe
    assert pol.nfev > 0 and pol.nit > 0


def test_polish_rejects_bad_input(disk):
    with pytest.raises(InputError, match="x0 must have shape"):
        polish_path(disk, np.zeros(3))

    @dataclasses.dataclass(frozen=True)
    class Other:
        method = "other"

    with pytest.raises(InputError, match="no polish method 'other'"):
        disk.polish(disk.straight_line(), Other())


# --------------------------------------------------------------------------- solvers


def test_registered_by_name():
    s = make_solver("vpso+ipopt", **FAST, margin=2e-3)
    assert isinstance(s, Polished)
    assert s.name == "vpso+ipopt" and s.params()["margin"] == 2e-3
    assert make_solver("vpso+ipopt", **s.params()) == s
    assert "reset_range" not in make_solver("pso+ipopt").params()
    assert make_solver("vpso+ipopt").base.iterations == 100  # the paper's
    assert make_solver("vpso").iterations == 1000
    names = {p.name: p for p in solver_parameters("vpso+ipopt")}
    assert names["max_iter"].part == "ipopt" and names["reset_range"].part == "base"


@pytest.mark.parametrize(
    "params, match",
    [
        ({"particles": 0}, "vpso\\+ipopt.*particles: must be >= 1"),
        ({"boundary": "wrap"}, "boundary: must be one of"),
        ({"margin": -1.0}, "margin: must be >= 0"),
        ({"rounds": 1.5}, "rounds: must be an integer"),
        ({"samples_per_segment": 0}, "samples_per_segment: must be >= 1"),
        ({"smoothness": math.nan}, "smoothness: must be finite"),
        ({"reset_range": (0.9, 0.1)}, "low must be <= high"),
        ({"ipopt_options": 3}, "ipopt_options must be"),
        ({"bogus": 3}, "unknown parameter 'bogus'"),
    ],
)
def test_bad_parameters_raise_one_line(params, match):
    with pytest.raises(InputError, match=match) as info:
        make_solver("vpso+ipopt", **params)
    assert "\n" not in str(info.value)


def test_same_seed_same_result(disk, disk_runs):
    again = _vpso_ipopt().solve(disk, rng=0)
    first = disk_runs[0]
    np.testing.assert_array_equal(again.x, first.x)
    assert again.fun == first.fun and again.nfev == first.nfev
    timing = {"base_time_s", "polish_time_s", "polish_build_s"}
    assert {k: v for k, v in again.extra.items() if k not in timing} == {
        k: v for k, v in first.extra.items() if k not in timing
    }


def test_solve_many_equals_solve(disk, disk_runs):
    solver = _vpso_ipopt()
    for seed, batched in zip([0, 1, 2], disk_runs, strict=True):
        single = solver.solve(disk, rng=seed)
        np.testing.assert_array_equal(single.x, batched.x)
        np.testing.assert_array_equal(single.history, batched.history)
        np.testing.assert_array_equal(single.history_nfev, batched.history_nfev)
        assert single.fun == batched.fun and single.nfev == batched.nfev
        assert single.extra["polish_nit"] == batched.extra["polish_nit"]


def test_result_records_both_stages(disk, disk_runs):
    run = disk_runs[1]
    row = run.to_row()
    keys = {"base_fun", "base_time_s", "polish_ipopt_status", "polish_nit", "polish_nfev"}
    keys |= {"polish_time_s", "polish_rounds", "polish_accepted", "polish_reason"}
    assert keys <= set(row)
    assert row["solver"] == "vpso+ipopt" and isinstance(row["polish_accepted"], bool)
    swarm_evals = FAST["particles"] * (FAST["iterations"] + 1)
    # + one evaluation of each polished point (one per start that IPOPT certified)
    extra = row["nfev"] - swarm_evals - row["polish_nfev"]
    assert 1 <= extra <= row["polish_starts"]
    assert run.history_nfev[0] == 1 and run.history.shape == run.history_nfev.shape
    assert run.history_nfev[-2] == swarm_evals and run.history_nfev[-1] == row["nfev"]
    assert row["wall_time_s"] >= row["polish_time_s"]


def test_pso_variant_and_non_path_problem():
    problem = benchmark("sphere", 3)
    run = make_solver("pso+ipopt", **FAST).solve(problem, rng=5)
    swarm = make_solver("pso", **FAST).solve(problem, rng=5)
    np.testing.assert_array_equal(run.x, swarm.x)
    assert run.fun == swarm.fun and run.nfev == swarm.nfev and run.solver == "pso+ipopt"
    assert not run.extra["polish_accepted"] and "offers no polish" in run.extra["polish_reason"]


def test_frozen_settings():
    s = _vpso_ipopt()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.settings.margin = 1.0  # type: ignore[misc]


def test_a_base_without_population_is_polished_once(disk):
    # de returns no population: its best is polished (not the graph's routes: that would
    # measure graph+ipopt), and the result says why there was one start, not two.
    run = make_solver("de+ipopt", maxiter=2, popsize=2, routes=2).solve(disk, rng=0)
    e = run.extra
    assert e["polish_starts"] == 1 and "de returned no population" in e["polish_reason"]
    one = make_solver("de+ipopt", maxiter=2, popsize=2, routes=1).solve(disk, rng=0)
    assert one.extra["polish_starts"] == 1 and "population" not in one.extra["polish_reason"]
    np.testing.assert_array_equal(one.x, run.x)


def test_route_starts_are_the_graph_solvers_candidates(disk):
    X = disk.route_starts(2)
    assert len({disk.route(x) for x in X}) == 2
    graph = make_solver("graph", k=2).solve(disk, rng=0)
    np.testing.assert_array_equal(graph.population, X)
