"""Histories exact to the evaluation: every solver's history is the one a slow loop over
the values it asked for gives (what ``ioh.logger.Analyzer`` records), batches included."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from planners import (
    CMAES,
    PSO,
    VPSO,
    DifferentialEvolution,
    NelderMead,
    OptimizeResult,
    RandomSearch,
    Recorded,
    check_result,
    recorded_history,
)
from scenarios import benchmark


class _Logged:
    """The slow reference: a problem that keeps every value it returns, in order."""

    def __init__(self, problem):
        self.problem, self.values = problem, []
        self.name, self.dim = problem.name, problem.dim
        self.lower, self.upper = problem.lower, problem.upper

    def evaluate(self, X):
        f = self.problem.evaluate(X)
        self.values += [float(v) for v in f]
        return f


def _reference(values):
    """One point per strict improvement (the first evaluation included) and the last."""
    best, history, axis = math.inf, [], []
    for i, v in enumerate(values, start=1):
        v = v if math.isfinite(v) else math.inf
        if i == 1 or v < best:
            best = v
            history.append(v)
            axis.append(i)
    if axis[-1] != len(values):
        history.append(best)
        axis.append(len(values))
    return np.array(history), np.array(axis)


def _steps(history, axis):
    """The same step function with only its improvements, its first and its last point."""
    keep = np.ones(history.size, dtype=bool)
    keep[1:] = history[1:] < history[:-1]
    keep[-1] = True
    return history[keep], axis[keep]


SOLVERS = [
    PSO(particles=9, iterations=40),
    PSO(particles=4, iterations=150),  # past the log's buffer of 64 batches
    VPSO(particles=9, iterations=40, target=5.0),
    RandomSearch(particles=7, iterations=30),
    DifferentialEvolution(popsize=4, maxiter=12),
    DifferentialEvolution(popsize=4, maxiter=5, polish=True),  # batches of other sizes
    CMAES(iterations=25),
    NelderMead(maxiter=60),
]


@pytest.mark.parametrize("solver", SOLVERS, ids=lambda s: s.name)
@pytest.mark.parametrize("function", ["sphere", "rastrigin"])
def test_history_is_the_evaluation_exact_reference(solver, function):
    problem = _Logged(benchmark(function, 5, 1))
    res = solver.solve(problem, rng=3)
    assert res.nfev == len(problem.values)
    history, axis = _reference(problem.values)
    got = _steps(res.history, res.history_nfev)
    np.testing.assert_array_equal(got[1], axis)
    np.testing.assert_array_equal(got[0], history)
    assert res.history_nfev[0] == 1 and res.history[-1] == res.fun
    assert res.last_fun == problem.values[-1]


def test_improvements_inside_one_swarm_batch():
    """A swarm of 20 evaluated at 21..40: the 7th and the 10th particle improve."""
    f = benchmark("sphere", 3)
    run = PSO(particles=20, iterations=5).start(f, rng=0)
    run.tell(run.ask(), np.arange(100.0, 120.0))
    values = np.full(20, 200.0)
    values[[6, 9, 15]] = [50.0, 40.0, 45.0]
    run.tell(run.ask(), values)
    res = run.result()
    np.testing.assert_array_equal(res.history_nfev, [1, 27, 30, 40])
    np.testing.assert_array_equal(res.history, [100.0, 50.0, 40.0, 40.0])
    assert res.last_fun == 200.0 and res.nfev == 40


@pytest.mark.parametrize("cls", [PSO, VPSO, RandomSearch])
def test_batches_keep_each_runs_history(cls):
    f = benchmark("rastrigin", 4, 2)
    solver = cls(particles=6, iterations=30, target=12.0)
    seeds = [1, 2, 3, 4]
    for seed, res in zip(seeds, solver.solve_many(f, seeds), strict=True):
        one = solver.solve(f, rng=seed)
        np.testing.assert_array_equal(res.history, one.history)
        np.testing.assert_array_equal(res.history_nfev, one.history_nfev)
        assert res.last_fun == one.last_fun
        problem = _Logged(f)
        again = solver.solve(problem, rng=seed)
        np.testing.assert_array_equal(_reference(problem.values)[1], again.history_nfev)


class _Batches:
    """A user's solver that reports its best after each batch (or no history at all)."""

    name = "batches"

    def __init__(self, history=True):
        self.history = history

    def solve(self, problem, *, rng=None):
        gen = np.random.default_rng(rng)
        best, history, axis = math.inf, [], []
        for k in range(1, 6):
            X = problem.lower + gen.random((8, problem.dim)) * (problem.upper - problem.lower)
            best = min(best, float(np.min(problem.evaluate(X))))
            history.append(best)
            axis.append(8 * k)
        if not self.history:
            history, axis = [], None
        return OptimizeResult(
            x=X[0], fun=best, nfev=40, nit=5, history=np.array(history), history_nfev=axis,
            wall_time_s=0.0, solver=self.name, problem=problem.name, success=False, message="",
        )  # fmt: skip


@pytest.mark.parametrize("history", [True, False])
def test_recorded_history_replaces_a_coarse_or_missing_one(history):
    problem = _Logged(benchmark("rastrigin", 3, 1))
    recorded = Recorded(problem)
    res = recorded_history(_Batches(history).solve(recorded, rng=2), recorded)
    check_result(res, recorded.seen)
    want_h, want_e = _reference(problem.values)
    np.testing.assert_array_equal(res.history_nfev, want_e)
    np.testing.assert_array_equal(res.history, want_h)
    assert res.last_fun == problem.values[-1] and recorded.last == problem.values[-1]


def test_recorded_history_keeps_an_exact_one_and_a_polished_one():
    recorded = Recorded(benchmark("sphere", 4, 1))
    res = PSO(particles=5, iterations=6).solve(recorded, rng=1)
    assert recorded_history(res, recorded) is res  # exact already: kept as it is
    more = dataclasses.replace(res, nfev=res.nfev + 3, history_nfev=res.history_nfev + 0)
    assert recorded_history(more, recorded) is more  # evaluations the recorder did not see


def test_a_one_run_log_by_rows_equals_the_log_by_batches():
    """BestSoFar.add_one (the driver's one-run loop) logs what add does, mixed with it, across
    buffer flushes and a change of batch size."""
    from planners._history import BestSoFar

    rng = np.random.default_rng(5)
    batches = [rng.random(7) for _ in range(1500)] + [rng.random(3) for _ in range(40)]
    batches[3][2] = np.inf
    one, many = BestSoFar(), BestSoFar()
    for k, f in enumerate(batches):
        many.add(f[None])
        if k % 3:
            one.add_one(f)
        else:
            one.add(f[None])
    nfev = sum(f.size for f in batches)
    got, want = one.points(0, nfev), many.points(0, nfev)
    assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
    flat = np.concatenate(batches)
    assert want[0][-1] == flat.min() and want[1][-2] == np.argmin(flat) + 1
    assert one.last[0] == many.last[0] == batches[-1][-1]
