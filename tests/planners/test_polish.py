"""``Polished``: scipy's strictly-better acceptance, and multi-start as a declared capability
of the problem (a base without a population is polished once, and the result says why)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from planners import MultiStart, OptimizeResult, Polish, Polishable, Polished


@dataclass(frozen=True)
class Settings:
    method = "toy"
    starts: int = 1


class Toy:
    """``f = |x|^2`` on ``[-1, 1]^2``; the polish moves a point to ``target(x0)``."""

    name, dim = "toy", 2
    lower, upper = np.full(2, -1.0), np.full(2, 1.0)

    def __init__(self, target=lambda x0: x0 * 0.5):
        self.target, self.polished_from = target, []

    def evaluate(self, X):
        return np.sum(np.asarray(X, dtype=float) ** 2, axis=-1)

    def polish(self, x0, settings):  # two arguments: an unbounded base passes no budget
        self.polished_from.append(np.array(x0))
        return Polish(x=self.target(np.asarray(x0)), success=True, nfev=3, nit=1, message="ok")


class ToyMulti(Toy):
    """Kinds: the sign of ``x[0]``."""

    def polish_starts(self, settings):
        return settings.starts

    def select_starts(self, X, f, k):
        picked, seen = [], set()
        for i in np.argsort(f, kind="stable"):
            if (kind := bool(X[i, 0] >= 0)) not in seen:
                seen.add(kind)
                picked.append(int(i))
        return picked[:k]


@dataclass(frozen=True)
class Fixed:
    """A base solver returning one fixed point (and, optionally, a population)."""

    x: tuple = (0.6, 0.0)
    population: tuple | None = None
    name = "fixed"

    def solve(self, problem, *, rng=None):
        x = np.array(self.x)
        fun = float(problem.evaluate(x[None])[0])
        pop = None if self.population is None else np.array(self.population, dtype=float)
        return OptimizeResult(
            x=x, fun=fun, nfev=1, nit=0, history=[fun], wall_time_s=0.0, solver=self.name,
            problem=problem.name, success=True, message="done", population=pop,
            population_fun=None if pop is None else problem.evaluate(pop),
        )  # fmt: skip


def test_capabilities_are_declared():
    assert isinstance(Toy(), Polishable) and not isinstance(Toy(), MultiStart)
    assert isinstance(ToyMulti(), MultiStart)


def test_strictly_better_is_kept():
    run = Polished(Fixed(), Settings()).solve(Toy(), rng=0)
    assert run.extra["polish_accepted"] and run.fun == pytest.approx(0.09)
    np.testing.assert_array_equal(run.x, [0.3, 0.0])
    assert run.nfev == 1 + 3 + 1  # base, the polish's own, one evaluation of the point


@pytest.mark.parametrize(
    "target",
    [lambda x0: x0.copy(), lambda x0: x0[::-1].copy()],  # the same point; a tie
    ids=["unchanged", "tie"],
)
def test_a_polish_that_is_no_better_is_rejected(target):
    # scipy's rule: strictly lower ``fun``; a tie keeps the base's point.
    run = Polished(Fixed(), Settings()).solve(Toy(target=target), rng=0)
    assert not run.extra["polish_accepted"] and run.fun == 0.36
    np.testing.assert_array_equal(run.x, [0.6, 0.0])
    assert "not better than" in run.extra["polish_reason"]


def test_out_of_bounds_is_rejected():
    run = Polished(Fixed(), Settings()).solve(Toy(target=lambda x0: x0 * 0 + 2.0), rng=0)
    assert not run.extra["polish_accepted"] and "outside the bounds" in run.extra["polish_reason"]


def test_starts_from_the_population():
    base = Fixed(population=((0.7, 0.0), (-0.8, 0.0)))
    problem = ToyMulti()
    run = Polished(base, Settings(starts=2)).solve(problem, rng=0)
    assert run.extra["polish_starts"] == 2
    np.testing.assert_array_equal(problem.polished_from, [[0.6, 0.0], [-0.8, 0.0]])
    assert "population" not in run.extra["polish_reason"]


def test_a_base_without_population_is_polished_once_and_says_why():
    problem = ToyMulti()
    run = Polished(Fixed(), Settings(starts=3)).solve(problem, rng=0)
    assert run.extra["polish_starts"] == 1 and len(problem.polished_from) == 1
    assert run.extra["polish_accepted"] and run.fun == pytest.approx(0.09)
    reason = run.extra["polish_reason"]
    assert "fixed returned no population: polished its best only, not 3 starts" in reason
    assert reason in run.message


def test_one_start_asked_polishes_the_best_only():
    problem = ToyMulti()
    run = Polished(Fixed(population=((-0.8, 0.0),)), Settings(starts=1)).solve(problem, rng=0)
    assert run.extra["polish_starts"] == 1 and len(problem.polished_from) == 1


class ToyBounded(ToyMulti):
    """Bounds per kind (the sign of ``x[0]``): ``bounds[kind]``; the polish halves ``x``."""

    def __init__(self, bounds):
        super().__init__()
        self.bounds = bounds

    def start_bounds(self, settings, X):
        return np.array([self.bounds[bool(x[0] >= 0)] for x in X], dtype=float)


POP = ((0.8, 0.0), (-0.9, 0.0))  # two kinds; the base's best (0.6, 0) is of the first


def test_starts_go_best_bound_first_and_those_that_cannot_win_are_skipped():
    # The negative kind bounded lowest goes first (0.2025 once polished); the positive
    # kind's bound 0.5 is not below it: skipped, counted as pruned.
    problem = ToyBounded({True: 0.5, False: 0.0})
    run = Polished(Fixed(population=POP), Settings(starts=2)).solve(problem, rng=0)
    assert [float(x[0]) for x in problem.polished_from] == [-0.9]
    assert run.extra["polish_starts"] == 1 and run.extra["polish_pruned"] == 1
    assert run.fun == pytest.approx(0.2025)
    # Bounds that do not separate them: both polished, in the base's order.
    low = ToyBounded({True: 0.0, False: 0.0})
    run = Polished(Fixed(population=POP), Settings(starts=2)).solve(low, rng=0)
    assert [float(x[0]) for x in low.polished_from] == [0.6, -0.9]
    assert run.extra["polish_pruned"] == 0 and run.fun == pytest.approx(0.09)


@pytest.mark.parametrize("bound", [1.0, np.nan], ids=["above-the-base", "nan"])
def test_every_start_pruned_or_nan_bounds(bound):
    """Bounds not below the base's value prune every start: the base is kept, with the
    reason, no crash; NaN means unknown (as ``-inf``): nothing is pruned."""
    problem = ToyBounded({True: bound, False: bound})
    run = Polished(Fixed(population=POP), Settings(starts=2)).solve(problem, rng=0)
    if np.isnan(bound):
        assert run.extra["polish_pruned"] == 0 and len(problem.polished_from) == 2
        return
    assert problem.polished_from == [] and run.extra["polish_pruned"] == 2
    assert not run.extra["polish_accepted"] and run.fun == pytest.approx(0.36)
    assert "no start's bound is below the base's value" in run.extra["polish_reason"]
