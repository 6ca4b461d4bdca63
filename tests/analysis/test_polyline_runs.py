"""A sampling planner's study runs keep their polyline in the store, as data, and the
tracking stage flies it: the polyline round-trips exactly, its stored metrics are its own,
a straight polyline beside one disk is flown to the goal at the closed-form clearance, and
a store whose polyline holds junk is refused with one line."""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pandas as pd
import pytest

from analysis.harness import load_study, read_runs, read_tracking, run_study
from planners import InputError
from scenarios import SplinePathProblem, load_scenario, polyline_metrics

pytest.importorskip("ompl")

#: One disk of radius 1 centred 2 above the straight start-goal line y = 5: the line keeps
#: 2 - 1 = 1 from it (> d_safe), so OMPL's simplifier leaves the straight segment.
SCENE = """name = "beside-disk"
bounds = { x = [0.0, 10.0], y = [0.0, 10.0] }
start = [1.0, 5.0]
goal = [9.0, 5.0]
d_safe = 0.5
n_splines = 3

[[obstacles]]
center = [5.0, 7.0]
radius = 1.0
"""

STUDY = """name = "bitfly"
seed = 7
runs = 1

[[problems]]
scenario = "beside-disk.toml"
[[problems]]
scenario = "single-disk"

[[solvers]]
name = "ompl-bitstar"
label = "bitstar"
time_limit = 5.0
iterations = 200           # deterministic: the cap, not the clock, stops it
simplify = true

[tracking]
solver = "bitstar"
spawn_seeds = 2
robots = 1
robot_radius = 0.05
"""


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    d = tmp_path_factory.mktemp("bitfly")
    (d / "beside-disk.toml").write_text(SCENE)
    (d / "study.toml").write_text(STUDY)
    db = d / "s.db"
    run_study(load_study(d / "study.toml"), db, workers=1)
    return d, db


def test_an_ompl_run_keeps_its_polyline_exactly_and_its_metrics_are_its_own(store):
    _, db = store
    runs = read_runs(db).set_index("problem")
    run = runs.loc["single-disk"]
    line = np.array(run["extra"]["polyline"])
    assert line.shape[0] >= 3 and line.shape[1] == 2  # round the disk: at least one turn
    # the same seed and iteration cap plan the same polyline: stored to the last bit
    from planners.paths import BITstar

    problem = SplinePathProblem(load_scenario("single-disk"))
    again = BITstar(time_limit=5.0, iterations=200, simplify=True).solve(problem, rng=run["seed"])
    assert np.array_equal(line, again.solution)
    m = polyline_metrics(problem.scenario, line)
    assert run["length"] == m["length"] and run["clearance"] == m["clearance"]
    assert bool(run["feasible"]) and run["fun"] == m["length"]


def test_the_stage_flies_a_straight_polyline_to_the_goal_at_its_clearance(store):
    _, db = store
    run = read_runs(db).set_index("problem").loc["beside-disk"]
    assert run["extra"]["polyline"] == [[1.0, 5.0], [9.0, 5.0]]  # the straight segment
    closed = 2.0 - 1.0  # the line y = 5 from the disk's surface (centre (5, 7), radius 1)
    assert run["clearance"] == pytest.approx(closed, abs=1e-12)
    flights = read_tracking(db)
    flights = flights[flights["problem"] == "beside-disk"]
    assert len(flights) == 2 and flights["flown"].all() and flights["passed"].all()
    for _, f in flights.iterrows():
        assert f["path_clearance"] == pytest.approx(closed, abs=1e-12)
        assert f["reached_goal"] and f["final_goal_error"] < 0.1  # the controller's goal_tol
        # one body of radius 0.05 on the line: its clearance is the line's less its radius,
        # to the tracking error of the centre (the spawn offset has decayed by x = 5)
        assert f["min_clearance"] == pytest.approx(closed - 0.05, abs=1e-3)  # 0.950003
        assert f["centre_path_error"] < 0.35  # the spawn offset (spawn radius 0.3) at t = 0


def test_the_stage_flies_the_polyline_not_the_spline_fitted_to_it(store):
    _, db = store
    run = read_runs(db).set_index("problem").loc["single-disk"]
    flights = read_tracking(db)
    first = flights[(flights["problem"] == "single-disk") & (flights["spawn"] == 0)].iloc[0]
    assert first["trajectory"]["path"] == run["extra"]["polyline"]  # its reference, exactly


@pytest.mark.parametrize(
    "junk",
    ['"import os"', "[[1.0, 5.0], [9.0]]", '[[1.0, "os.system"]]', "[[1.0, 1e999]]", "{}"],
)
def test_a_store_whose_polyline_is_junk_is_refused_with_one_line(store, tmp_path, junk):
    _, db = store
    bad = tmp_path / "bad.db"
    with sqlite3.connect(db) as src, sqlite3.connect(bad) as dst:
        src.backup(dst)
    with sqlite3.connect(bad) as con:
        row = con.execute("SELECT id, extra FROM runs WHERE problem = 'beside-disk'").fetchone()
        extra = json.loads(row[1])
        text = json.dumps(extra).replace(json.dumps(extra["polyline"]), junk)
        con.execute("UPDATE runs SET extra = ? WHERE id = ?", (text, row[0]))
    with pytest.raises(InputError) as err:
        read_runs(bad)
    msg = str(err.value)
    assert "\n" not in msg and "extra" in msg and "polyline" in msg


def test_the_section_shows_the_polyline_planner_like_the_others(store, tmp_path):
    from analysis.harness import read_cells
    from analysis.report import ReportInputs, StudyData, StudyRun, TrackingSection

    d, db = store
    data = StudyData(cells=read_cells(db), flights=read_tracking(db))
    run = StudyRun(load_study(d / "study.toml"), db, data=data)
    text = " ".join(
        TrackingSection(study="bitfly").render(ReportInputs(tmp_path, (run,))).markdown.split()
    )
    assert "(`bitstar`: the planner's polyline itself, its reference turning at each" in text
    table = pd.read_csv(tmp_path / "tracking.csv")
    assert list(table["solver"]) == ["bitstar", "bitstar"]
    assert list(table["path"]) == ["polyline", "polyline"] and list(table["flights"]) == [2, 2]
    # beside the disk the body keeps 0.95 > d_safe; round single-disk BIT*'s polyline keeps
    # d_safe exactly, so a body of radius 0.05 on it cannot: judged at d_safe, it fails
    assert list(table["passed"]) == [1.0, 0.0] and list(table["safe"]) == [1.0, 0.0]


def test_an_ompl_answer_stored_without_its_polyline_is_not_flown_as_its_spline():
    from analysis.harness._stages import flight_row, stored_path

    problem = SplinePathProblem(load_scenario("single-disk"))
    run = {"status": "ok", "x": problem.straight_line(), "feasible": True, "clearance": 0.6}
    assert set(stored_path(run)) == {"x"}  # a spline planner's run: its spline
    line = [[1.0, 1.0], [1.0, 9.0], [9.0, 9.0]]
    kept = run | {"extra": {"ompl_exact": True, "polyline": line}}
    assert stored_path(kept)["waypoints"].tolist() == line
    assert stored_path(run | {"extra": {"ompl_exact": False, "polyline": []}}) is None
    old = run | {"extra": {"ompl_exact": True}}  # stored before polylines were kept
    assert stored_path(old) is None
    row = flight_row(problem, old, None)
    assert row["flown"] is False and row["passed"] is False and "not stored" in row["why"]
    polished = run | {"extra": {"ompl_exact": True, "polish_accepted": True}}
    assert set(stored_path(polished)) == {"x"}  # the certified spline replaced the polyline
