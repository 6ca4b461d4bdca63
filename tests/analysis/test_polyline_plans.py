"""Polyline plans: what OMPL planned is what `plan` reports, writes, draws and `track` flies;
`ompl-*+ipopt` certifies a spline fitted to it; plan titles say what the solver did."""

from __future__ import annotations

import json

import numpy as np
import pytest

from analysis.cli import main
from analysis.evidence import plan_plot, plan_title
from analysis.harness import MAX_WAYPOINTS, load_plan, plan, plan_record, read_plan, track
from planners import InputError, OptimizeResult, make_solver
from scenarios import (
    SCENARIO,
    SplinePathProblem,
    load_scenario,
    polyline_clearance,
    polyline_metrics,
    result_polyline,
    scenario_optimum,
)

pytest.importorskip("ompl")

#: A reproducible BIT* run (an iteration budget; the time limit never trips).
BITSTAR = {"time_limit": 60.0, "iterations": 300}


@pytest.fixture(scope="module")
def bitstar_plan():
    return plan("paper", "ompl-bitstar", seed=3, **BITSTAR)


@pytest.fixture(scope="module")
def polyline_json(tmp_path_factory, bitstar_plan):
    path = tmp_path_factory.mktemp("plans") / "bitstar.json"
    path.write_text(json.dumps(plan_record(bitstar_plan), allow_nan=False))
    return path


def test_plan_measures_the_polyline_itself(bitstar_plan):
    out = bitstar_plan
    scn = out.problem.scenario
    assert out.path_type == "polyline"
    P = out.polyline
    assert np.array_equal(P, out.result.solution) and P.shape[0] >= 2
    m = out.metrics
    assert m["length"] == pytest.approx(np.linalg.norm(np.diff(P, axis=0), axis=1).sum(), 1e-12)
    assert m["clearance"] == polyline_clearance(P, scn.centers, scn.radii)
    assert m["feasible"] and m["clearance"] >= scn.d_safe - 1e-9  # OMPL's exact validator
    opt = scenario_optimum(scn).length
    assert m["optimality_gap"] == pytest.approx(m["length"] / opt - 1, rel=1e-12)
    # the store measures the same path: plan and study agree
    stored = SCENARIO.measure(out.problem, out.result)
    for key in ("length", "clearance", "feasible", "optimality_gap"):
        assert stored[key] == m[key]


def test_polyline_plan_json(bitstar_plan, polyline_json):
    data = json.loads(polyline_json.read_text())
    out = bitstar_plan
    assert data["path_type"] == "polyline" and data["solver"] == "ompl-bitstar"
    assert "knots" not in data and "tangents" not in data and "x" not in data
    assert np.array_equal(np.array(data["waypoints"]), out.polyline)
    scn = out.problem.scenario
    assert data["waypoints"][0] == scn.start.tolist()
    assert data["waypoints"][-1] == scn.goal.tolist()
    for key in ("length", "clearance", "feasible", "optimality_gap", "optimal_length"):
        assert data[key] == out.metrics[key]
    assert data["feasible"] is True and data["d_safe"] == scn.d_safe
    assert data["route"] == SCENARIO.measure(out.problem, out.result)["route"]
    assert data["extra"]["ompl_exact"] is True and data["extra"]["ompl_time_s"] > 0


def test_read_plan_gives_the_waypoints_and_track_flies_them(bitstar_plan, polyline_json):
    loaded = read_plan(polyline_json)
    assert loaded.path_type == "polyline" and loaded.x is None
    assert np.array_equal(loaded.waypoints, bitstar_plan.polyline)
    points, result = track(loaded.problem, waypoints=loaded.waypoints, robots=3, seed=1)
    assert np.array_equal(points, loaded.waypoints)  # the polyline itself, not a spline
    assert not result.metrics.diverged and result.metrics.reached_goal
    with pytest.raises(InputError, match="a polyline plan"):
        load_plan(polyline_json)  # the spline-only reader says so in one line
    with pytest.raises(InputError, match="exactly one"):
        track(loaded.problem, robots=2)


def test_cli_plan_prints_the_polyline_and_track_flies_it(tmp_path, capsys):
    js, png = tmp_path / "p.json", tmp_path / "p.png"
    argv = ["plan", "paper", "--solver", "ompl-bitstar", "--set", "iterations=300"]
    assert main([*argv, "--set", "time_limit=60", "--json", str(js), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    data = json.loads(js.read_text())
    assert "polyline of" in text and "(feasible)" in text
    assert f"clearance {data['clearance']:.4f}" in text and data["feasible"]
    assert png.stat().st_size > 10_000
    out = tmp_path / "t.json"
    assert main(["track", "--path", str(js), "--robots", "3", "--json", str(out)]) == 0
    assert "3 robots on paper" in capsys.readouterr().out
    flown = json.loads(out.read_text())
    assert flown["path_type"] == "polyline"
    with np.load(tmp_path / flown["trajectories"], allow_pickle=False) as z:
        assert np.array_equal(z["path"], np.array(data["waypoints"]))


def test_track_plans_a_polyline_when_asked_for_an_ompl_solver(tmp_path, capsys):
    argv = ["track", "single-disk", "--solver", "ompl-bitstar", "--set", "iterations=200"]
    out = tmp_path / "t.json"
    assert main([*argv, "--set", "time_limit=60", "--robots", "2", "--json", str(out)]) == 0
    assert "polyline of" in capsys.readouterr().out
    assert json.loads(out.read_text())["path_type"] == "polyline"


SEALED = """
name = "sealed"
bounds = { x = [0.0, 10.0], y = [0.0, 10.0] }
start = [1.0, 1.0]
goal = [9.0, 9.0]
d_safe = 0.5
[[obstacles]]
center = [0.0, 10.0]
radius = 7.5
[[obstacles]]
center = [10.0, 0.0]
radius = 7.5
"""


def test_a_planner_that_finds_no_path_plans_none(tmp_path, capsys):
    scn, js = tmp_path / "sealed.toml", tmp_path / "p.json"
    scn.write_text(SEALED)
    argv = ["plan", str(scn), "--solver", "ompl-bitstar", "--set", "time_limit=0.05"]
    assert main([*argv, "--json", str(js), "--plot", str(tmp_path / "p.png")]) == 0
    assert "found no path" in capsys.readouterr().out
    data = json.loads(js.read_text())
    assert data["waypoints"] == [] and data["feasible"] is False and data["length"] is None
    assert data["optimal_route"] is False and data["success"] is False
    assert main(["track", "--path", str(js)]) == 2
    assert "holds no path" in capsys.readouterr().err


def test_spline_plans_still_load(tmp_path, capsys):
    js = tmp_path / "s.json"
    assert main(["plan", "paper", "--solver", "pso", "--iterations", "3", "--json", str(js)]) == 0
    data = json.loads(js.read_text())
    assert data["path_type"] == "spline" and "route" in data
    problem, x = load_plan(js)
    assert np.allclose(x, data["x"])
    old = tmp_path / "old.json"  # a plan written before path_type existed
    old.write_text(json.dumps({k: v for k, v in data.items() if k != "path_type"}))
    assert read_plan(old).path_type == "spline"
    assert np.array_equal(load_plan(old)[1], x)
    capsys.readouterr()


def _waypoints_mutation(value):
    return lambda d: {**d, "waypoints": value}


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: {k: v for k, v in d.items() if k != "waypoints"}, "waypoints: missing"),
        (lambda d: {**d, "path_type": "bezier"}, "path_type"),
        (_waypoints_mutation("x"), "waypoints"),
        (_waypoints_mutation([]), "holds no path"),
        (_waypoints_mutation([[0.5, 0.5]]), "2 to"),
        (_waypoints_mutation([[0.5, 0.5, 1.0], [9.5, 9.5, 1.0]]), "waypoints"),
        (_waypoints_mutation([[0.5, 0.5], [float("nan"), 1.0], [9.5, 9.5]]), "finite"),
        (_waypoints_mutation([[1.0, 0.5], [9.5, 9.5]]), "waypoints[0]"),
        (_waypoints_mutation([[0.5, 0.5], [9.0, 9.0]]), "waypoints[-1]"),
        (_waypoints_mutation([[0.5, 0.5], [11.0, 5.0], [9.5, 9.5]]), "waypoints[1]: outside"),
        (_waypoints_mutation([[0.5, 0.5]] * (MAX_WAYPOINTS + 1)), f"at most {MAX_WAYPOINTS}"),
        (lambda d: {**d, "scenario_digest": "0" * 16}, "has changed"),
    ],
)
def test_malformed_polyline_plans_are_one_line(polyline_json, tmp_path, capsys, mutate, needle):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(mutate(json.loads(polyline_json.read_text()))))
    assert main(["track", "--path", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err


def test_ompl_plus_ipopt_polishes_a_spline_fitted_to_the_polyline():
    from scenarios._route_graph import fit_spline

    problem = SplinePathProblem(load_scenario("paper"))
    base = make_solver("ompl-bitstar", **BITSTAR).solve(problem, rng=4)
    assert np.array_equal(base.x, fit_spline(problem, base.solution))  # the polish's start
    res = make_solver("ompl-bitstar+ipopt", **BITSTAR).solve(problem, rng=4)
    assert np.array_equal(res.solution, base.solution)  # same seed, same polyline
    assert res.extra["polish_accepted"] is True and res.success
    assert result_polyline(res) is None and result_polyline(base) is not None
    m = problem.metrics(res.x)
    assert m["feasible"] and m["clearance"] >= problem.scenario.d_safe  # certified
    assert m["length"] < polyline_metrics(problem.scenario, base.solution)["length"]
    assert SCENARIO.measure(problem, res)["length"] == m["length"]  # the store: the spline
    ax = plan_plot(problem, res)
    assert "polished path" in ax.get_title() and "BIT* polyline" in ax.get_title()


def test_plan_plot_draws_the_polyline(bitstar_plan):
    ax = plan_plot(bitstar_plan.problem, bitstar_plan.result)
    drawn = [line for line in ax.get_lines() if line.get_label().startswith("ompl-bitstar:")]
    assert len(drawn) == 1 and np.array_equal(drawn[0].get_xydata(), bitstar_plan.polyline)
    assert "BIT* polyline" in ax.get_title() and "iterations" not in ax.get_title()


def test_plan_plot_takes_a_stored_run():
    # the report draws runs read back from a store: x, initial swarm, nit and solver only
    from analysis.evidence import PlannedRun

    problem = SplinePathProblem(load_scenario("single-disk"))
    run = PlannedRun(x=problem.straight_line(), solver="vpso", nit=7)
    ax = plan_plot(problem, run)
    assert ax.get_title() == "single-disk, vpso: best path after 7 iterations"


def _result(solver: str, nit: int, **extra) -> OptimizeResult:
    return OptimizeResult(
        x=np.zeros(2), fun=1.0, nfev=1, nit=nit, history=np.array([1.0]), wall_time_s=0.1,
        solver=solver, problem="p", success=True, message="", extra=extra,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("result", "title"),
    [
        (_result("vpso", 100), "vpso: best path after 100 iterations"),
        (
            _result("vpso+ipopt", 100, polish_accepted=True),
            "vpso+ipopt: polished path (IPOPT from the best path after 100 iterations)",
        ),
        (
            _result("vpso+ipopt", 100, polish_accepted=False),
            "vpso+ipopt: best path after 100 iterations (polish rejected)",
        ),
        (_result("ompl-bitstar", 0, ompl_time_s=0.2012), "ompl-bitstar: BIT* polyline, 0.2 s"),
        (_result("ompl-rrtstar", 0, ompl_time_s=1.04), "ompl-rrtstar: RRT* polyline, 1 s"),
        (_result("graph", 0), "graph: best path"),
        (
            _result("graph+ipopt", 0, polish_accepted=True, polish_starts=4),
            "graph+ipopt: polished path (IPOPT from 4 starts)",
        ),
        (
            _result("vpso+ipopt", 100, polish_accepted=True, polish_starts=2),
            "vpso+ipopt: polished path (IPOPT from 2 starts after 100 iterations)",
        ),
        (
            _result("ompl-bitstar+ipopt", 0, polish_accepted=True, ompl_time_s=0.21),
            "ompl-bitstar+ipopt: polished path (IPOPT from the BIT* polyline, 0.21 s)",
        ),
    ],
)
def test_plan_titles_say_what_the_solver_did(result, title):
    assert plan_title(result) == title
