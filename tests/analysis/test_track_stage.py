"""The tracking stage's judgement at d_safe: a flight along an infeasible plan fails, a run
with no path is a failed flight, the claim counts every flight, and the section states
runs and spawn layouts consistently beside the predicted and flown clearances."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from analysis.cli import main
from analysis.harness import flight_row, load_study, track
from analysis.report import (
    ClaimSpec,
    ReportInputs,
    StudyData,
    StudyRun,
    TrackingSection,
    tracking_claim,
)
from scenarios import SplinePathProblem, list_scenarios, load_scenario


@pytest.fixture(scope="module")
def wide_flight():
    """Six robots along a polyline far round the single disk (clearance 2.5 > d_safe + 0.45)."""
    from planners.tracking import TrackingParams

    problem = SplinePathProblem(load_scenario("single-disk"))
    waypoints = np.array([[1.0, 1.0], [1.0, 9.0], [9.0, 9.0]])
    params = TrackingParams(robot_radius=0.05, spawn_radius=0.35)
    _, result = track(problem, waypoints=waypoints, seed=0, params=params)
    return problem, result


def test_a_flight_along_an_infeasible_plan_fails(wide_flight):
    problem, result = wide_flight
    assert result.metrics.safe  # the bodies kept d_safe: the flight itself was fine
    run = {"status": "ok", "feasible": True, "clearance": 2.5}
    assert flight_row(problem, run, result)["passed"] is True
    row = flight_row(problem, run | {"feasible": False}, result)
    assert row["passed"] is False and row["safe"] is True and row["path_feasible"] is False
    row = flight_row(problem, run | {"feasible": pd.NA}, result)  # unknown: not feasible
    assert row["passed"] is False


def test_a_run_without_a_path_is_a_failed_flight(wide_flight):
    problem, _ = wide_flight
    row = flight_row(problem, {"status": "failed: IPOPT crashed", "feasible": None}, None)
    assert row["flown"] is False and row["passed"] is False and "IPOPT" in row["why"]


def _rows(problem: str, margin: float, passed: list[bool], clearance: float = 0.5) -> list:
    return [
        {"problem": problem, "solver": "vpso" if k % 2 else "vpso+ipopt", "run": k // 2,
         "spawn": k % 2, "flown": True, "passed": ok, "safe": ok, "path_feasible": True,
         "min_clearance": clearance + 0.01 * k, "required_clearance": 0.4, "d_safe": 0.4,
         "planned_margin": margin, "path_clearance": 0.4 + margin, "max_excursion": 0.44,
         "min_map_clearance": 0.1, "centre_path_error": 0.12, "centre_rms_error": 0.04,
         "robots": 6, "robot_radius": 0.05, "k_p": 9.0, "k_d": 6.0, "dt": 0.02,
         "interaction": "gazi-passino", "method": "rk4", "t_end": 18.0, "settle_time": 5.0,
         "excursion_time": 12.0 + k}  # the reference stops at 13: from k = 1 on, later
        for k, ok in enumerate(passed)
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("passed", "verdict"),
    [([True] * 4, "supported"), ([True, True, False, True], "not supported"),
     ([False] * 4, "contradicted")],
)  # fmt: skip
def test_the_tracking_claim_counts_every_flight(passed, verdict):
    spec = ClaimSpec(id="t", text="tracks", measure="tracking", family=(("problems", ("a",)),))
    flights = pd.DataFrame(_rows("a", 0.0, passed) + _rows("b", 0.0, [False]))
    claim = tracking_claim(spec, flights)
    assert claim.verdict == verdict
    assert claim.effect.startswith(f"{sum(passed)} of 4 flights pass (1 scenarios, 2 planners")
    assert "vpso+ipopt" in claim.effect and "against 0.4" in claim.effect


def test_the_section_states_runs_layouts_and_the_margin_it_predicts(tmp_path):
    cfg = load_study("paper-tracking")
    flights = pd.DataFrame(_rows("a", 0.0, [False] * 4, 0.1) + _rows("a+m0.45", 0.45, [True] * 4))
    cells = pd.DataFrame(
        [{"problem": p, "solver": s, "config": {"problem": {"kind": "scenario", "scenario": "a"}}}
         for p in ("a", "a+m0.45") for s in ("vpso", "vpso+ipopt")]
    )  # fmt: skip
    run = StudyRun(cfg, tmp_path / "t.db", data=StudyData(cells=cells, flights=flights))
    r = TrackingSection().render(ReportInputs(tmp_path, (run,)))
    text = " ".join(r.markdown.split())
    assert "The paths of 2 runs per problem of each planner" in text
    assert "each from 2 spawn layouts: 4 flights per problem and planner, 8 in all" in text
    assert "runs per cell" not in text
    assert "the largest body excursion, 0.440" in text
    planned = "The study planned with d_safe + 0.45 (declared before the runs; it covers"
    assert text.count(planned) == 1
    assert "the excursion of 4 of them stayed within the measured 0.440, of 4 within 0.45" in text
    assert "The largest excursion of 6 of 8 flights came after the reference stopped" in text
    margin = pd.read_csv(tmp_path / "tracking_margin.csv")
    assert list(margin["predicted_min_clearance"]) == pytest.approx([0.4 - 0.44, 0.85 - 0.44])
    assert list(margin["flown_min_clearance"]) == pytest.approx([0.1, 0.5])
    assert list(margin["covered"]) == [1.0, 1.0] and list(margin["kept_d_safe"]) == [False, True]
    table = pd.read_csv(tmp_path / "tracking.csv")
    assert list(table["passed"]) == [0.0, 0.0, 1.0, 1.0] and set(table["flights"]) == {2}


@pytest.mark.parametrize("scene", list_scenarios())
def test_track_defaults_do_not_collide_on_any_shipped_scene(scene, tmp_path, capsys):
    out = tmp_path / "t.json"
    assert main(["track", scene, "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["diverged"] is False and data["robots_separated"] is True
    assert data["min_clearance"] > 0 and data["collision_free"] is True
    assert data["min_map_clearance"] >= 0  # every body inside the map, spawn included
    narrow = scene == "corridor"  # 0.3 of free width: the formation cannot keep d_safe
    assert data["safe"] is (not narrow) and data["keeps_d_safe"] is (not narrow)
    # the formation margin, or the largest one a feasible path leaves (corridor, cluttered)
    margin = {"corridor": 0.146, "cluttered": 0.361}.get(scene, 0.45)
    assert data["planned_margin"] == pytest.approx(margin, abs=1e-12)
