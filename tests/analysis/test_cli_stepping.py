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


def test_de_is_stepped_by_the_driver(capsys):
    line = _stepping_line(capsys, "de")
    assert line == "callback: yes  ask/tell: yes  stopping rules: MaxIterations(n=1000)"


@pytest.mark.parametrize("name", ["cmaes", "nelder-mead"])
def test_cmaes_and_nelder_mead_step_with_their_own_rules(capsys, name):
    # CMA-ES: cma's own stops; Nelder-Mead: scipy's 200 * dim, known once the problem is
    line = _stepping_line(capsys, name)
    assert line == "callback: yes  ask/tell: yes  stopping rules: its own"


def test_a_polished_solver_takes_a_callback_but_does_not_step(capsys):
    line = _stepping_line(capsys, "pso+ipopt")
    assert line == "callback: yes  ask/tell: no  stopping rules: MaxIterations(n=100)"


def test_a_solver_that_declares_nothing(capsys):
    line = _stepping_line(capsys, "examples.my_solver:MySolver")
    assert line == "callback: no  ask/tell: no  stopping rules: none declared"
