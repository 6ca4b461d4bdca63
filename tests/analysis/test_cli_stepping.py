"""``swarmpath solvers NAME`` says whether a solver takes a callback, can be stepped by
ask/tell, and which stopping rules it has (what the solver declares)."""

from __future__ import annotations

import pytest

from analysis.cli import main


def _stepping_line(capsys, name: str) -> str:
    assert main(["solvers", name]) == 0
    return capsys.readouterr().out.splitlines()[1]


@pytest.mark.parametrize("name", ["pso", "vpso", "planners:PSO"])
def test_the_swarms_can_be_stepped(capsys, name):
    line = _stepping_line(capsys, name)
    assert line == "callback: yes  ask/tell: yes  stopping rules: MaxIterations(n=1000)"


def test_random_search_is_stepped_by_the_driver(capsys):
    line = _stepping_line(capsys, "random-search")
    assert line == "callback: yes  ask/tell: yes  stopping rules: MaxIterations(n=1000)"


def test_cmaes_steps_with_cma_s_own_rules(capsys):
    line = _stepping_line(capsys, "cmaes")
    assert line == "callback: yes  ask/tell: yes  stopping rules: its own"


@pytest.mark.parametrize("name", ["de", "nelder-mead", "pso+ipopt"])
def test_the_others_take_a_callback(capsys, name):
    assert _stepping_line(capsys, name).startswith("callback: yes  ask/tell: no  ")


def test_a_solver_that_declares_nothing(capsys):
    line = _stepping_line(capsys, "examples.my_solver:MySolver")
    assert line == "callback: no  ask/tell: no  stopping rules: none declared"
