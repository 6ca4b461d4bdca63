"""A polish after a budgeted solver never spends past the budget (issue 22, item 7)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from planners import PSO, Polish, PolishBudget, Polished, check_result
from planners._contract import Counted
from scenarios import benchmark


@dataclass(frozen=True)
class _Settings:
    method: ClassVar[str] = "fake"
    max_iter: int = 50
    cost: int = 1  # evaluations per iteration


class _Polishable:
    """Sphere with a polish that spends ``cost * max_iter`` model evaluations."""

    def __init__(self):
        self._f = benchmark("sphere", 3)
        self.name, self.dim, self.lower, self.upper = "sphere-3d", 3, self._f.lower, self._f.upper
        self.asked: list[int] = []
        self.budgets: list[PolishBudget] = []

    def evaluate(self, X):
        return self._f.evaluate(X)

    def polish(self, x0, settings, budget=None):
        self.asked.append(settings.max_iter)
        self.budgets.append(budget)
        n = settings.max_iter * settings.cost
        return Polish(x=np.zeros(3), success=True, nfev=n, nit=settings.max_iter, message="ok")


def _solve(budget, settings):
    problem = _Polishable()
    counted = Counted(problem)
    base = PSO(particles=20, iterations=10, max_nfev=budget)  # 220 evaluations at most
    res = Polished(base, settings).solve(counted, rng=1)
    return check_result(res, counted.seen), problem


def test_no_budget_left_skips_the_polish():
    res, problem = _solve(200, _Settings())  # PSO spends all 200 (9 iterations)
    assert problem.asked == [] and res.nfev == 200 and not res.extra["polish_accepted"]
    assert "0 evaluations left of the budget of 200" in res.extra["polish_reason"]


@pytest.mark.parametrize("budget", [222, 230, 300])
def test_the_polish_gets_what_is_left(budget):
    res, problem = _solve(budget, _Settings())
    assert res.nfev <= budget and res.history_nfev[-1] == res.nfev
    assert problem.asked == [min(50, budget - 220 - 1)]  # the point's own evaluation too
    assert res.extra["polish_accepted"]


def test_a_polish_that_overspends_is_rejected():
    res, problem = _solve(230, _Settings(cost=2))  # 9 iterations cost 18 > 9 left
    assert problem.asked == [9] and not res.extra["polish_accepted"]
    assert "over the budget" in res.extra["polish_reason"]
    assert res.fun == res.extra["base_fun"]


def test_without_a_budget_nothing_changes():
    res, problem = _solve(None, _Settings())
    assert problem.asked == [50] and res.extra["polish_accepted"]


@pytest.mark.parametrize(("budget", "capped"), [(230, True), (300, False)])
def test_the_polish_is_told_whether_the_budget_capped_it(budget, capped):
    """The fact the retry reads: 9 left (of 230) lowers max_iter 50, 79 (of 300) does not."""
    res, problem = _solve(budget, _Settings())
    (given,) = problem.budgets
    assert given.evaluations == budget - 220 - 1 and given.of == budget
    assert given.capped is capped and problem.asked == [min(50, budget - 221)]
    assert res.nfev <= budget


def test_the_result_declares_the_evaluations_the_problem_did_not_see():
    """``polish_nfev`` is a field (the harness reads it, not ``extra`` by key): the
    polish's own 50 model evaluations; the problem saw the base's 220 and the point's 1."""
    problem = _Polishable()
    counted = Counted(problem)
    res = Polished(PSO(particles=20, iterations=10), _Settings()).solve(counted, rng=1)
    assert res.polish_nfev == res.extra["polish_nfev"] == 50
    assert res.nfev - res.polish_nfev == counted.seen == 221


class _Refinable(_Polishable):
    """A polish of ``cost * max_iter`` evaluations and a refinement that says it was asked."""

    def __init__(self):
        super().__init__()
        self.refined: list[int] = []

    def refine(self, x, settings):
        self.refined.append(settings.max_iter)
        return None


def test_no_refinement_with_fewer_than_two_evaluations_left():
    """230: the polish spends its 9, the point 1, nothing is left for a refinement (which
    was handed ``max_iter=-1`` before); without a budget it is asked with the full cap."""
    for budget, asked in ((230, []), (None, [50])):
        problem = _Refinable()
        counted = Counted(problem)
        base = PSO(particles=20, iterations=10, max_nfev=budget)
        res = check_result(Polished(base, _Settings()).solve(counted, rng=1), counted.seen)
        assert problem.refined == asked and res.extra["polish_accepted"]
        assert res.nfev == (230 if budget else 271)


def test_the_budget_record_caps_a_method_to_what_is_left():
    b = PolishBudget.after(300, 220)
    assert (b.evaluations, b.of, b.capped) == (80, 300, False)
    assert b.left(30, 1).evaluations == 49 and b.allows(80) and not b.allows(81)
    settings, room = b.left(30, 1).cap(_Settings())
    assert settings.max_iter == 49 and room.capped and room.evaluations == 49
    settings, room = b.cap(_Settings())
    assert settings == _Settings() and not room.capped  # 50 <= 80: the user's own cap
    free = PolishBudget.after(None, 220)
    assert (
        free.evaluations is None and free.allows(10**9) and free.cap(_Settings())[0].max_iter == 50
    )
