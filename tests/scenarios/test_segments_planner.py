"""The IPOPT setting ``segments`` in the planners: ``vpso+ipopt`` refined on more splines
goes below the 5-spline floor, certified, and every consumer measures the finer path."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from analysis.cli import main
from analysis.harness import load_study, read_plan, read_runs, run_study
from planners import make_solver
from planners.paths import IpoptSettings
from planners.validation import InputError
from scenarios import SCENARIO, SplinePathProblem, load_scenario


def _single_disk_optimum() -> float:
    """The closed form of ``single-disk``: two tangents and the arc between them."""
    d, R = math.hypot(4.0, 4.0), 1.5 + 0.6
    return 2.0 * math.sqrt(d * d - R * R) + R * (math.pi - 2.0 * math.acos(R / d))


@pytest.fixture(scope="module", params=["paper", "single-disk"])
def refined(request):
    problem = SplinePathProblem(load_scenario(request.param))
    result = make_solver("vpso+ipopt", segments="adaptive").solve(problem, rng=3)
    return problem, result


def test_adaptive_segments_go_below_the_floor_certified(refined):
    problem, result = refined
    n = result.extra["polish_segments"]
    assert result.extra["polish_accepted"] and n > problem.n_splines
    assert len(result.x) == 4 * n  # x is a point of the finer problem
    fine = SplinePathProblem(problem.scenario, segments=n)
    m = fine.metrics(result.x)
    assert m["clearance"] > problem.scenario.d_safe and m["map_clearance"] >= 0.0  # exact
    assert m["feasible"] and 0.0 < m["optimality_gap"] <= 5e-4
    assert result.fun == pytest.approx(m["length"], rel=1e-12)  # certified: fitness = length
    if problem.scenario.name == "single-disk":
        assert fine.optimal_length == pytest.approx(_single_disk_optimum(), rel=1e-12)
        assert m["length"] / _single_disk_optimum() - 1.0 <= 5e-4
    # The measured figures (study, plan) are those of the finer path, not a 5-spline reading.
    stored = SCENARIO.measure(problem, result)
    for key in ("length", "clearance", "optimality_gap"):
        assert stored[key] == pytest.approx(m[key], rel=0, abs=1e-12)
    assert stored["feasible"] and stored["route"] == fine.route(result.x)


def test_the_default_keeps_the_problems_own_splines():
    problem = SplinePathProblem(load_scenario("single-disk"))
    result = make_solver("vpso+ipopt").solve(problem, rng=3)
    assert len(result.x) == problem.dim and "polish_segments" not in result.extra
    assert IpoptSettings().segments == 5


def test_a_studys_stored_metrics_recompute_on_the_finer_problem(tmp_path):
    study = tmp_path / "seg.toml"
    study.write_text(
        'name = "seg"\nseed = 1\nruns = 1\n'
        '[[problems]]\nscenario = "single-disk"\n'
        '[[problems]]\nscenario = "single-disk"\nsegments = 10\n'
        '[[solvers]]\nname = "vpso+ipopt"\niterations = 30\nsegments = "adaptive"\n'
    )
    db = tmp_path / "seg.db"
    assert run_study(load_study(study), db, workers=1, progress=False).failed == 0
    runs = read_runs(db)
    assert sorted(runs["problem"]) == ["single-disk", "single-disk+s10"]
    for row in runs.itertuples():
        x = np.asarray(row.x, dtype=float)
        assert len(x) == 4 * 20  # 5 -> 20 and 10 -> 20 splines
        fine = SplinePathProblem(load_scenario("single-disk"), segments=len(x) // 4)
        m = fine.metrics(x)
        for key in ("length", "clearance", "optimality_gap"):
            assert getattr(row, key) == pytest.approx(m[key], rel=0, abs=1e-12)
        assert bool(row.feasible) and row.optimality_gap <= 5e-4


def test_plan_with_adaptive_segments_writes_a_plan_that_recomputes(tmp_path, capsys):
    out = tmp_path / "plan.json"
    argv = ["plan", "single-disk", "--solver", "vpso+ipopt", "--seed", "2"]
    argv += ["--set", "segments=adaptive", "--set", "iterations=30", "--json", str(out)]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    assert data["segments"] == 20 and len(data["x"]) == 80 and len(data["knots"]) == 21
    loaded = read_plan(out)
    assert loaded.problem.n_splines == 20
    m = loaded.problem.metrics(loaded.x)
    assert data["length"] == pytest.approx(m["length"], rel=0, abs=1e-12)
    assert data["clearance"] == pytest.approx(m["clearance"], rel=0, abs=1e-12)
    assert data["feasible"] and data["optimality_gap"] <= 5e-4
    assert main(["track", "--path", str(out), "--robots", "2"]) == 0  # flies the finer path


@pytest.mark.parametrize("bad", ["many", 0, 51, 2.5, True, ""])
def test_bad_segments_settings_are_one_line(bad):
    with pytest.raises(InputError) as err:
        IpoptSettings(segments=bad)
    assert "\n" not in str(err.value) and "segments" in str(err.value)


def test_a_count_that_is_no_multiple_is_one_line():
    problem = SplinePathProblem(load_scenario("single-disk"))
    x = problem.straight_line()
    with pytest.raises(InputError) as err:
        problem.refine(x, IpoptSettings(segments=7))
    assert "\n" not in str(err.value) and "multiple" in str(err.value)
    assert problem.refine(x, IpoptSettings(segments=3)) is None  # not above 5: off


@pytest.mark.parametrize("bad", ['"adaptive"', "0", "51", "2.5", "true"])
def test_bad_study_segments_are_one_line(tmp_path, bad):
    study = tmp_path / "bad.toml"
    study.write_text(
        f'name = "bad"\nruns = 1\n[[problems]]\nscenario = "paper"\nsegments = {bad}\n'
        '[[solvers]]\nname = "vpso"\n'
    )
    with pytest.raises(InputError) as err:
        load_study(study)
    assert "\n" not in str(err.value) and "segments" in str(err.value)


def test_a_plan_with_bad_segments_is_one_line(tmp_path):
    problem = SplinePathProblem(load_scenario("single-disk"))
    out = tmp_path / "plan.json"
    assert main(["plan", "single-disk", "--solver", "graph", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    for bad in (0, 7.5, "x", 60):
        data["segments"] = bad
        out.write_text(json.dumps(data))
        with pytest.raises(InputError) as err:
            read_plan(out)
        assert "\n" not in str(err.value) and "segments" in str(err.value)
    data["segments"] = problem.n_splines  # the scene's own: read as before
    out.write_text(json.dumps(data))
    assert read_plan(out).problem.n_splines == problem.n_splines
