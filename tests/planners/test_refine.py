"""CasADi/IPOPT refinement: expressions against numpy, certification, acceptance, solvers."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.validation import InputError
from planners._refine import PSOIpopt, RefineSettings, VPSOIpopt, path_nlp, refine_path
from planners._registry import SOLVERS, make_solver
from scenarios._functions import benchmark
from scenarios._optimum import scenario_optimum
from scenarios._path_problem import FEASIBILITY_TOL, SplinePathProblem
from scenarios._scenario import load_scenario
from scenarios._spline import evaluate, path_length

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
    return VPSOIpopt(**FAST).solve_many(disk, [0, 1, 2])


def _random_particles(problem, seed, n):
    rng = np.random.default_rng(seed)
    return problem.lower + rng.random((n, problem.dim)) * (problem.upper - problem.lower)


# --------------------------------------------------------------------------- expressions


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_casadi_length_equals_numpy(seed):
    problem = SplinePathProblem(load_scenario("paper"))
    nlp = path_nlp(problem)
    for x in _random_particles(problem, seed, 4):
        K, T = problem.decode(x)
        want = float(path_length(K, T, nodes=nlp.settings.length_nodes))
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
    np.testing.assert_allclose(np.asarray(nlp.points(x)), pts, rtol=1e-12, atol=1e-12)
    d2 = ((pts[:, None, :] - scn.centers) ** 2).sum(axis=-1)
    np.testing.assert_allclose(np.asarray(nlp.sq_distances(x)), d2, rtol=1e-12, atol=1e-12)
    # Certification points at random (segment, t, obstacle), through the parameter vector.
    k = 5
    seg, t = rng.integers(0, S, k), rng.random(k)
    obs = rng.integers(0, scn.n_obstacles, k)
    g = np.asarray(nlp.constraints(x, nlp.parameters(seg, t, obs, scn.centers))).ravel()
    n = d2.size
    np.testing.assert_allclose(g[:n], d2.ravel(), rtol=1e-12, atol=1e-12)
    extra = evaluate(K, T, t)[seg, np.arange(k)]
    want = ((extra - scn.centers[obs]) ** 2).sum(axis=-1)
    np.testing.assert_allclose(g[n : n + k], want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(g[n + nlp.settings.capacity :], pts.ravel(), rtol=1e-12, atol=1e-12)


def test_nlp_is_built_once_per_scenario_and_settings(paper):
    a = path_nlp(paper)
    assert path_nlp(SplinePathProblem(load_scenario("paper"), fitness="penalty")) is a
    assert path_nlp(paper, RefineSettings(margin=2e-3, rounds=1)) is a
    assert path_nlp(paper, RefineSettings(samples_per_segment=8)) is not a


# --------------------------------------------------------------------------- refinement


def test_single_disk_reaches_the_closed_form_optimum(disk, disk_runs):
    scn = disk.scenario
    R = scn.radii[0] + scn.d_safe
    d = float(np.linalg.norm(scn.start - scn.centers[0]))
    closed = 2 * math.sqrt(d * d - R * R) + R * (math.pi - 2 * math.acos(R / d))
    assert scenario_optimum(scn).length == pytest.approx(closed, rel=1e-9)
    for run in disk_runs:
        e = run.extra
        assert e["refine_accepted"], e["refine_reason"]
        m = disk.metrics(run.x)
        assert m["clearance"] > scn.d_safe  # certified exactly
        assert m["feasible"] and e["feasible"]
        assert 0 <= m["length"] / closed - 1 <= 0.005
        assert run.fun == pytest.approx(m["length"], rel=1e-12)  # fitness factor 1
        assert e["length"] <= e["seed_length"]


def test_paper_refinement_is_certified(paper):
    runs = VPSOIpopt(**FAST).solve_many(paper, [3, 4])
    assert any(run.extra["refine_accepted"] for run in runs)
    assert any(run.extra["seed_feasible"] for run in runs)
    for run in runs:
        e = run.extra
        if e["refine_accepted"]:
            assert paper.metrics(run.x)["clearance"] >= paper.scenario.d_safe - FEASIBILITY_TOL
            assert e["clearance"] > paper.scenario.d_safe
        if e["seed_feasible"]:
            assert e["feasible"] and e["length"] <= e["seed_length"]


def test_iteration_limit_returns_the_seed(disk, disk_runs):
    seed = disk_runs[0]
    run = VPSOIpopt(**FAST, max_iter=1).solve(disk, rng=0)
    e = run.extra
    assert not e["refine_accepted"]
    assert "Maximum_Iterations_Exceeded" in e["refine_reason"]
    assert e["ipopt_status"] == "Maximum_Iterations_Exceeded"
    assert e["length"] == e["seed_length"]
    swarm = VPSOIpopt(**FAST).swarm().solve(disk, rng=0)
    np.testing.assert_array_equal(run.x, swarm.x)
    assert run.fun == swarm.fun and run.nfev == seed.nfev


@pytest.mark.parametrize(
    "margin, reason",
    [(3.0, "ipopt failed"), (6.0, "ipopt raised RuntimeError")],  # 6: empty map bounds
)
def test_impossible_margin_returns_the_seed(disk, margin, reason):
    x0 = VPSOIpopt(**FAST).swarm().solve(disk, rng=0).x
    ref = refine_path(disk, x0, RefineSettings(margin=margin, max_iter=60))
    assert not ref.accepted and ref.reason.startswith(reason)
    np.testing.assert_array_equal(ref.x, x0)
    assert ref.final == ref.seed


def test_never_longer_than_a_feasible_seed(disk, disk_runs):
    # Refining the refined path with a larger margin gives a longer, safer path: rejected.
    x1 = disk_runs[0].x
    ref = refine_path(disk, x1, RefineSettings(margin=0.05))
    assert ref.seed["feasible"] and not ref.accepted
    assert "longer than the seed" in ref.reason
    np.testing.assert_array_equal(ref.x, x1)


@settings(max_examples=5, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["single-disk", "paper"]))
def test_property_kept_path_is_feasible_and_no_longer(seed, name):
    problem = SplinePathProblem(load_scenario(name))
    run = VPSOIpopt(particles=12, iterations=20).solve(problem, rng=seed)
    e, m = run.extra, problem.metrics(run.x)
    assert m["length"] == e["length"] and run.fun == m["fitness"]
    if e["seed_feasible"]:
        assert m["feasible"] and m["length"] <= e["seed_length"]
    if e["refine_accepted"]:
        assert m["clearance"] > problem.scenario.d_safe and m["map_clearance"] >= 0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["corridor", "cluttered"])
def test_hard_scenarios_certified_where_the_route_is_feasible(name):
    problem = SplinePathProblem(load_scenario(name))
    for run in VPSOIpopt().solve_many(problem, list(range(6))):
        e = run.extra
        if e["seed_feasible"]:
            assert e["refine_accepted"], e["refine_reason"]
            assert problem.metrics(run.x)["clearance"] > problem.scenario.d_safe
            assert (
                e["optimality_gap"]
                < e["seed_length"] / e["length"] * (1 + e["optimality_gap"]) - 1 + 1e-12
            )


def test_infeasible_seed_is_repaired(disk):
    # A path bent away from the centre but still through the inflated disk.
    K, T = disk.decode(disk.straight_line())
    K = K.copy()
    K[1:-1] += np.array([-1.0, 1.0]) * np.sin(np.linspace(0, np.pi, 6))[1:-1, None]
    x0 = disk.encode(K, T)
    ref = refine_path(disk, x0)
    assert not ref.seed["feasible"]
    assert ref.accepted and ref.final["clearance"] > disk.scenario.d_safe


def test_refine_rejects_bad_input(disk):
    with pytest.raises(InputError, match="x0 must have shape"):
        refine_path(disk, np.zeros(3))
    with pytest.raises(InputError, match="not a path"):
        refine_path(benchmark("sphere", 4), np.zeros(4))


# --------------------------------------------------------------------------- solvers


def test_registered_by_name():
    assert SOLVERS["vpso+ipopt"] is VPSOIpopt and SOLVERS["pso+ipopt"] is PSOIpopt
    s = make_solver("vpso+ipopt", **FAST, margin=2e-3)
    assert s.name == "vpso+ipopt" and s.params()["margin"] == 2e-3
    assert make_solver("vpso+ipopt", **s.params()) == s
    assert "reset_range" not in make_solver("pso+ipopt").params()
    assert VPSOIpopt().iterations == 100


@pytest.mark.parametrize(
    "params, match",
    [
        ({"particles": 0}, "vpso\\+ipopt: particles must be >= 1"),
        ({"boundary": "wrap"}, "boundary must be one of"),
        ({"margin": -1.0}, "margin must be >= 0"),
        ({"rounds": 1.5}, "rounds must be an integer"),
        ({"samples_per_segment": 0}, "samples_per_segment must be >= 1"),
        ({"smoothness": math.nan}, "smoothness must be finite"),
        ({"reset_range": (0.9, 0.1)}, "low must be <= high"),
        ({"ipopt_options": 3}, "ipopt_options must be"),
    ],
)
def test_bad_parameters_raise_one_line(params, match):
    with pytest.raises(InputError, match=match) as info:
        VPSOIpopt(**params)
    assert "\n" not in str(info.value)


def test_same_seed_same_result(disk, disk_runs):
    again = VPSOIpopt(**FAST).solve(disk, rng=0)
    first = disk_runs[0]
    np.testing.assert_array_equal(again.x, first.x)
    assert again.fun == first.fun
    timing = {"swarm_time_s", "refine_time_s", "refine_build_s"}
    assert {k: v for k, v in again.extra.items() if k not in timing} == {
        k: v for k, v in first.extra.items() if k not in timing
    }


def test_solve_many_equals_solve(disk, disk_runs):
    solver = VPSOIpopt(**FAST)
    for seed, batched in zip([0, 1, 2], disk_runs, strict=True):
        single = solver.solve(disk, rng=seed)
        np.testing.assert_array_equal(single.x, batched.x)
        np.testing.assert_array_equal(single.history, batched.history)
        assert single.fun == batched.fun and single.nfev == batched.nfev
        assert single.extra["ipopt_iterations"] == batched.extra["ipopt_iterations"]


def test_result_records_both_stages(disk, disk_runs):
    run = disk_runs[1]
    row = run.to_row()
    keys = {"seed_length", "seed_clearance", "seed_fitness", "length", "clearance", "feasible"}
    keys |= {"optimality_gap", "ipopt_status", "ipopt_iterations", "swarm_time_s"}
    keys |= {"refine_time_s", "refine_rounds", "refine_accepted", "refine_reason"}
    assert keys <= set(row)
    assert row["solver"] == "vpso+ipopt" and isinstance(row["refine_accepted"], bool)
    assert row["nfev"] == FAST["particles"] * (FAST["iterations"] + 1)
    assert run.history.shape == (FAST["iterations"] + 1,)
    assert row["wall_time_s"] >= row["refine_time_s"]


def test_pso_variant_and_non_path_problem():
    problem = benchmark("sphere", 3)
    run = PSOIpopt(**FAST).solve(problem, rng=5)
    swarm = PSOIpopt(**FAST).swarm().solve(problem, rng=5)
    np.testing.assert_array_equal(run.x, swarm.x)
    assert run.fun == swarm.fun and run.solver == "pso+ipopt"
    assert not run.extra["refine_accepted"] and "skipped" in run.extra["refine_reason"]


def test_frozen_and_stateless():
    s = VPSOIpopt(**FAST)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.margin = 1.0  # type: ignore[misc]
