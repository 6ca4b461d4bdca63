"""StudyConfig.with_overrides: an override replaces a setting, never switches on a stop."""

from __future__ import annotations

import pytest

from analysis.harness import load_study

pytest.importorskip("ompl")


def test_quick_iterations_reach_the_swarms_not_ompls_iteration_cap() -> None:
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
