"""StudyConfig.with_overrides: an override replaces a setting, never switches on a stop."""

from __future__ import annotations

import pytest

from analysis.harness import load_study


def test_quick_iterations_reach_the_swarms_not_ompls_iteration_cap() -> None:
    pytest.importorskip("ompl")
    cfg = load_study("paper-paths").with_overrides(runs=1, iterations=30, time_limit=0.1)
    params = {s.label: dict(s.params) for s in cfg.solvers}
    assert params["pso"]["iterations"] == 30 and params["vpso"]["iterations"] == 30
    bits = [label for label in params if label.startswith("bitstar")]
    assert bits, sorted(params)
    for label in bits:
        assert "iterations" not in params[label]  # OMPL's optional cap stays off
        assert params[label]["time_limit"] == 0.1


def test_functions_take_quick_iterations_from_their_default() -> None:
    cfg = load_study("paper-functions").with_overrides(iterations=60)
    assert {dict(s.params)["iterations"] for s in cfg.solvers} == {60}


def test_the_reports_matched_control_replaces_vmatch_keeping_its_budget() -> None:
    from analysis.report._paper import with_matched

    cfg = with_matched(load_study("paper-budgets"), 0.15)
    params = {s.label: dict(s.params) for s in cfg.solvers}
    assert not [label for label in params if "vmatch" in label]
    for budget in (1000, 10000, 100000):
        p = params[f"pso-matched-b{budget}"]
        assert (p["vmax"], p["max_nfev"], p["boundary"]) == (0.15, budget, "reflect")
        assert p["iterations"] == params[f"pso-b{budget}"]["iterations"]
