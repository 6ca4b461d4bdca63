"""LoopRun on its own: a loop that calls its objective itself, stepped by the driver inline
or from a helper thread, gives the same run either way, and its thread never outlives it."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from planners._driver import Driven, drive
from planners._loop_run import LoopRun, drive_inline
from planners._termination import MaxIterations, Stop
from scenarios import benchmark


def walk(objective):
    """A library's loop: 8 steps of 3 points, each step's points around the best so far
    (so the values told decide the points asked)."""
    centre, best = np.zeros(2), np.inf
    for k in range(8):
        X = centre + np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]]) / (k + 1)
        f = objective(X)
        if f.min() < best:
            best, centre = float(f.min()), X[int(f.argmin())]
    return ("walked", best)


def failing(objective):
    objective(np.zeros((2, 2)))
    raise ZeroDivisionError("the library's own error")


class Walk(LoopRun):
    def told(self, f):
        self.nit += 1

    def halted(self):
        return (
            Stop("converged", f"the loop returned {self.outcome[0]}", True) if self.over else None
        )


def _driven(loop, threaded, iterations=100):
    problem = benchmark("sphere", 2, 1)

    def start(problem, gens):
        return Walk(loop, threaded=threaded)

    return Driven("walk", problem, start, [0], MaxIterations(iterations)), problem


def _run(threaded, iterations=100, loop=walk):
    driven, problem = _driven(loop, threaded, iterations)
    if threaded:
        return drive(driven, problem)[0], driven.run
    drive_inline(driven, problem.evaluate)
    return driven.results()[0], driven.run


@pytest.mark.parametrize("iterations", [100, 3])
def test_inline_and_threaded_give_the_same_run(iterations):
    before = threading.active_count()
    inline, a = _run(False, iterations)
    threaded, b = _run(True, iterations)
    for key in ("x", "fun", "nfev", "nit", "history", "history_nfev", "message", "success"):
        np.testing.assert_array_equal(getattr(inline, key), getattr(threaded, key))
    assert threading.active_count() == before
    if iterations == 100:  # the loop ended by itself: its outcome is the run's own stop
        assert inline.nit == 8 and inline.nfev == 24 and inline.success
        assert inline.message == "the loop returned walked" and a.outcome == b.outcome
        assert a.outcome[1] == inline.fun
    else:  # the driver stopped it after 3 steps: the loop was unwound, its outcome unknown
        assert inline.nit == 3 and inline.nfev == 9
        assert inline.message == "maximum number of iterations reached"
        assert not a.over and not b.over


@pytest.mark.parametrize("threaded", [False, True])
def test_the_loops_error_reaches_the_caller(threaded):
    before = threading.active_count()
    with pytest.raises(ZeroDivisionError, match="the library's own error"):
        _run(threaded, loop=failing)
    assert threading.active_count() == before


def test_close_stops_a_waiting_thread():
    before = threading.active_count()
    driven, problem = _driven(walk, True)
    X = driven.ask()
    driven.tell(X, problem.evaluate(X))
    assert threading.active_count() == before + 1
    driven.run.close()
    driven.run.close()  # idempotent
    assert threading.active_count() == before


def test_a_loop_stepped_by_hand_starts_its_thread_at_the_first_ask():
    before = threading.active_count()
    inline, _ = _run(False, 100)
    driven, problem = _driven(walk, False)
    assert threading.active_count() == before  # nothing started yet
    by_hand = drive(driven, problem)[0]  # ask/tell: the loop moved to a helper thread
    assert threading.active_count() == before
    for key in ("x", "fun", "nfev", "nit", "history", "history_nfev", "message"):
        np.testing.assert_array_equal(getattr(inline, key), getattr(by_hand, key))
