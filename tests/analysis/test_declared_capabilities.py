"""Capabilities the analysis reads are declared (a protocol, a kind's options, a record),
never probed: what each one gives for the problems and runs that have it and those that
do not."""

from __future__ import annotations

import argparse
import importlib.util
import json

import numpy as np
import pytest

from analysis.cli import main
from analysis.cli._options import _help_note, set_default_text
from analysis.evidence import PlannedRun, plan_title
from planners import FinerPoints, KnownOptimum, OptimizeResult, known_optimum
from scenarios import SplinePathProblem, benchmark, load_scenario

HAS_IOH = importlib.util.find_spec("ioh") is not None


class Plain:
    """A user's problem of the bare Problem protocol: no f_opt."""

    name, dim = "plain", 2
    lower, upper = np.zeros(2), np.ones(2)

    def evaluate(self, X):
        return np.sum(X**2, axis=-1)


def test_known_optimum_reads_what_a_problem_declares():
    sphere = benchmark("sphere", 3, 2)
    path = SplinePathProblem(load_scenario("single-disk"))
    assert isinstance(sphere, KnownOptimum) and known_optimum(sphere) == 0.0
    assert type(known_optimum(sphere)) is float
    assert isinstance(path, KnownOptimum) and known_optimum(path) is None  # declared unknown
    assert not isinstance(Plain(), KnownOptimum) and known_optimum(Plain()) is None


@pytest.mark.skipif(not HAS_IOH, reason="needs ioh")
def test_known_optimum_of_a_bbob_instance():
    from scenarios import bbob_problem

    p = bbob_problem(3, 2, 4)
    assert known_optimum(p) == p.f_opt != 0.0


def test_a_path_problem_names_the_finer_problem_of_a_refined_x():
    path = SplinePathProblem(load_scenario("single-disk"))
    assert isinstance(path, FinerPoints) and not isinstance(Plain(), FinerPoints)
    finer = path.problem_of(np.zeros(4 * 2 * path.n_splines))
    assert finer.n_splines == 2 * path.n_splines and path.problem_of(path.straight_line()) is path


@pytest.mark.parametrize(
    ("argv", "instance"),
    [(["sphere"], 0), (["sphere", "--instance", "3"], 3)]
    + ([(["bbob:f1"], 1), (["bbob:f1", "--instance", "2"], 2)] if HAS_IOH else []),
)
def test_optimize_json_gives_the_kinds_instance(tmp_path, capsys, argv, instance):
    out = tmp_path / "r.json"
    name, *rest = argv
    args = ["optimize", "--solver", "pso", "--seed", "1", "--function", name, "--dim", "2"]
    args += [*rest, "--iterations", "3"]
    assert main([*args, "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["instance"] == instance
    printed = capsys.readouterr().out
    gap = "(f - f* = " in printed
    assert gap == name.startswith("bbob")  # f* printed where it is known and not 0


def test_a_default_text_is_asked_only_for_help():
    asked = []
    parser = argparse.ArgumentParser()
    action = parser.add_argument("--speed", default=None)
    plain = parser.add_argument("--other", default=3)
    set_default_text(action, lambda: asked.append(1) or "1.5 (the model's)")
    assert asked == []
    assert _help_note(action) == "default: 1.5 (the model's)" and asked == [1]
    assert _help_note(plain) == "default: 3"


def test_a_stored_run_titles_like_a_result():
    run = PlannedRun(x=np.zeros(4), solver="vpso", nit=7)
    result = OptimizeResult(np.zeros(4), 1.0, 10, 7, [1.0], 0.0, "vpso", "p", True, "done")
    assert plan_title(run) == plan_title(result) == "vpso: best path after 7 iterations"
    polished = PlannedRun(np.zeros(4), "vpso+ipopt", 7, extra={"polish_accepted": False})
    assert plan_title(polished).startswith("vpso+ipopt: ")
    assert plan_title(polished) != plan_title(run)
