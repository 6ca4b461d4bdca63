"""Tests of the OMPL comparator (skipped without the optional ``ompl`` package)."""

from __future__ import annotations

import numpy as np
import pytest

from planners import make_solver
from planners.paths import PLANNERS, OMPLPath, ompl_plan
from planners.validation import InputError
from scenarios import load_scenario, polyline_metrics, scenario_optimum
from scenarios._routes import polyline_route

pytest.importorskip("ompl")


@pytest.mark.parametrize("name", ["single-disk", "paper"])
def test_bitstar_finds_a_near_optimal_feasible_path(name):
    scn = load_scenario(name)
    # A CPU budget (here and below): a wall-clock one gives a loaded machine worse paths.
    res = ompl_plan(scn, "bitstar", time_limit=0.5, seed=0, clock="cpu")
    assert isinstance(res, OMPLPath)
    assert res.solved and res.exact and res.planner == "bitstar"
    assert 0.5 <= res.cpu_time_s <= 1.0 and res.time_s >= res.cpu_time_s / 1.05 - 0.01
    m = polyline_metrics(scn, res.points)
    assert m["feasible"] and m["reaches"]
    assert m["clearance"] >= scn.d_safe - 1e-9
    assert 0.0 <= m["optimality_gap"] < 0.10
    assert m["signature"] == polyline_route(scn, res.points)[0]


@pytest.mark.parametrize("planner", sorted(PLANNERS))
def test_every_planner_runs(planner):
    scn = load_scenario("single-disk")
    clock = "wall" if planner == "prmstar" else "cpu"  # PRM* takes no CPU clock
    res = ompl_plan(scn, planner, time_limit=0.2, seed=1, clock=clock)
    assert res.solved
    m = polyline_metrics(scn, res.points)
    assert m["feasible"] and m["optimality_gap"] < 0.25


def test_simplify_shortens_or_keeps():
    scn = load_scenario("paper")
    raw = ompl_plan(scn, "bitstar", time_limit=0.3, seed=2, clock="cpu")
    simple = ompl_plan(scn, "bitstar", time_limit=0.3, seed=2, simplify=True, clock="cpu")
    m = polyline_metrics(scn, simple.points)
    assert m["feasible"]
    assert len(simple.points) <= len(raw.points) + 2


@pytest.mark.parametrize("planner", ["bitstar", "rrtstar", "informedrrtstar"])
def test_same_seed_same_path_with_an_iteration_budget(planner):
    scn = load_scenario("paper")
    runs = [ompl_plan(scn, planner, time_limit=60.0, seed=s, iterations=300) for s in (5, 5, 6, 5)]
    assert all(r.solved for r in runs)
    assert np.array_equal(runs[0].points, runs[1].points)
    assert np.array_equal(runs[0].points, runs[3].points)  # a run in between changes nothing
    assert not np.array_equal(runs[0].points, runs[2].points)


def test_time_budget_runs_are_feasible_whatever_the_seed():
    # With a time budget OMPL is not deterministic (how far it gets depends on the speed):
    # only feasibility is checked.
    scn = load_scenario("paper")
    for seed in (0, 0, 1):
        m = polyline_metrics(scn, ompl_plan(scn, time_limit=0.2, seed=seed, clock="cpu").points)
        assert m["feasible"]


def test_polyline_metrics_of_the_optimum_and_of_bad_paths():
    scn = load_scenario("single-disk")
    opt = scenario_optimum(scn)
    m = polyline_metrics(scn, opt.points)
    assert m["reaches"]
    assert m["optimality_gap"] == pytest.approx(0.0, abs=1e-4)  # chords of the arcs
    straight = np.stack([scn.start, scn.goal])
    m = polyline_metrics(scn, straight)
    assert not m["feasible"] and m["clearance"] < 0 and m["optimality_gap"] < 0
    m = polyline_metrics(scn, opt.points[:-5])
    assert not m["reaches"] and not m["feasible"]
    m = polyline_metrics(scn, np.empty((0, 2)))
    assert not m["feasible"] and np.isnan(m["length"]) and m["signature"] == ""


def test_bad_input_is_one_line():
    scn = load_scenario("paper")
    for kwargs in (
        {"planner": "astar"},
        {"time_limit": 0.0},
        {"time_limit": float("nan")},
        {"seed": -1},
        {"seed": 1.5},
        {"simplify": 1},
        {"iterations": 0},
        {"planner": "prmstar", "iterations": 10},
        {"planner": "prmstar", "clock": "cpu"},  # it hung: a 0.2 s plan ran 11 minutes
        {"clock": "gpu"},
    ):
        with pytest.raises(InputError) as err:
            ompl_plan(scn, **kwargs)
        assert "\n" not in str(err.value)
    with pytest.raises(InputError):
        polyline_metrics(scn, [[0.0, 1.0, 2.0]])
    with pytest.raises(InputError, match="^ompl-prmstar: clock: 'cpu' is not for PRM"):
        make_solver("ompl-prmstar", clock="cpu")  # refused when built: a study file, --set


@pytest.mark.parametrize("clock", ["wall", "cpu"])
def test_the_budget_is_measured_on_the_clock_asked_for(clock):
    """BIT* stops when the clock it is given has run ``time_limit`` (to within a planner
    iteration: 0.3 CPU-s); both clocks are recorded, and CPU time never exceeds wall time by
    more than the process's other threads could add (BIT* plans in one). A wall-clock stop
    is bounded loosely (5 s, a hang): on a loaded machine a planner iteration takes longer
    on the wall."""
    scn = load_scenario("paper")
    res = ompl_plan(scn, "bitstar", time_limit=0.2, seed=3, clock=clock)
    spent = res.time_s if clock == "wall" else res.cpu_time_s
    assert 0.2 <= spent <= (5.0 if clock == "wall" else 0.5)
    assert 0.0 < res.cpu_time_s <= res.time_s * 1.05 + 0.01
