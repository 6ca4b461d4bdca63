"""A loop that owns its objective, stepped as a :class:`~planners._driver.Run`.

Some libraries run their own loop and call the objective themselves (scipy's
``differential_evolution``): they cannot be asked for points. :class:`LoopRun` turns such
a loop, written as ``loop(objective) -> outcome`` (``objective(X)`` takes ``(n, d)`` rows
and returns their ``(n,)`` values), into a run of the one driver, in one of two ways:

- **inline** (:func:`drive_inline`, what ``solve`` uses): the loop runs in the calling
  thread and its objective steps the driver, telling each batch when the loop asks for the
  next (or returns), so the run's own stop (:meth:`LoopRun.halted`) is known when the
  driver checks it. No thread, no hand-over: as fast as the library called directly.
- **threaded** (a run stepped by ``ask``/``tell`` by hand: its first ``ask`` starts the
  thread, or ``LoopRun(loop, threaded=True)`` at once): the loop runs in a daemon helper
  thread and each objective call is handed over (one round trip, ~20 us of CPU, per call:
  cheap for a generation of a population, too dear for a method that evaluates one point
  at a time). The thread never outlives the run: :meth:`close`
  (called when the driver stops the run, by ``solve`` on an exception or Ctrl-C, and when
  the run is garbage collected) hands the loop a sentinel that raises inside its
  objective, and joins the thread.

Both ways hand the loop the same values (non-finite ones as +inf), so a run gives the same
result either way. A subclass reads :attr:`LoopRun.outcome` (the loop's return value) to
say why it ended.
"""

from __future__ import annotations

import math
import queue
import threading
import weakref
from collections.abc import Callable
from typing import Any

import numpy as np

from ._driver import Driven, Run

__all__ = ["LoopRun", "drive_inline"]

Loop = Callable[[Callable[[np.ndarray], np.ndarray]], Any]


class _Cancelled(BaseException):
    """Raised inside the loop's objective to unwind it (a BaseException: no library's
    ``except Exception`` swallows it)."""


class _Over(BaseException):
    """Raised inside the loop's objective when the driver has stopped the run (inline; a
    BaseException too)."""


_CANCEL = object()  # handed to the loop's objective instead of values: stop


class LoopRun(Run):
    """One run of ``loop`` (see the module docstring); ``threaded`` starts its thread now
    (else the first ``ask`` does, unless :func:`drive_inline` drives it).

    ``ask`` gives the rows the loop handed to its objective, ``tell`` hands their values
    back. :attr:`over` says the loop has returned, with :attr:`outcome` its return value.
    """

    def __init__(self, loop: Loop, *, threaded: bool = False) -> None:
        self.nit = 0
        self.over, self.outcome = False, None
        self._loop, self._X = loop, None
        self._thread: threading.Thread | None = None
        self._inline = False  # driven by drive_inline: never a thread
        if threaded:
            self._start_thread()

    # -- the threaded way ------------------------------------------------------------
    def _start_thread(self) -> None:
        to_loop: queue.SimpleQueue = queue.SimpleQueue()
        to_run: queue.SimpleQueue = queue.SimpleQueue()
        self._to_loop, self._to_run = to_loop, to_run
        # The thread holds the queues and the loop, not the run: a run dropped by its
        # caller is collected, and its finaliser stops the thread.
        self._thread = t = threading.Thread(
            target=_serve, args=(self._loop, to_loop, to_run), daemon=True, name="swarmpath-loop"
        )
        t.start()
        self._finaliser = weakref.finalize(self, _stop_thread, t, to_loop)
        self._receive()

    def _receive(self) -> None:
        kind, value = self._to_run.get()
        if kind == "ask":
            self._X = value
        else:
            self._X = None
            self._thread.join()  # type: ignore[union-attr]
            if kind == "error":
                raise value
            self.over, self.outcome = True, value

    def close(self) -> None:
        """Stop the loop's thread (if any) and wait for it; idempotent."""
        if self._thread is not None:
            self._finaliser()

    # -- Run -------------------------------------------------------------------------
    def ask(self) -> np.ndarray:
        if self._X is None and self._thread is None and not self.over and not self._inline:
            self._start_thread()  # stepped by hand: the loop goes to a helper thread
        if self._X is None:
            raise RuntimeError("the loop asks for no more points")
        return self._X[None]

    def tell(self, X: np.ndarray, f: np.ndarray) -> None:
        self.told(f[0])
        if self._thread is not None:
            self._to_loop.put(f[0])
            self._receive()

    def told(self, f: np.ndarray) -> None:
        """The values of the last rows asked for (before the loop goes on): a subclass
        counts its iterations here."""

    def stopped(self, runs: np.ndarray) -> None:
        self.close()


def _serve(loop: Loop, to_loop: queue.SimpleQueue, to_run: queue.SimpleQueue) -> None:
    """The helper thread: run ``loop``, handing each objective call over."""

    def objective(X: np.ndarray) -> np.ndarray:
        to_run.put(("ask", X))
        f = to_loop.get()
        if f is _CANCEL:
            raise _Cancelled
        return f

    try:
        to_run.put(("over", loop(objective)))
    except _Cancelled:
        pass
    except BaseException as error:  # the loop's own error: raised in the caller's thread
        to_run.put(("error", error))


def _stop_thread(thread: threading.Thread, to_loop: queue.SimpleQueue) -> None:
    if thread.is_alive():
        to_loop.put(_CANCEL)
        thread.join()


def _finite(f: np.ndarray) -> np.ndarray:
    """``f`` as the driver tells it: floats, NaN and +-inf as +inf."""
    f = np.asarray(f, dtype=float)
    return f if math.isfinite(f.sum()) else np.where(np.isfinite(f), f, np.inf)


def drive_inline(driven: Driven, evaluate: Callable[[np.ndarray], np.ndarray]) -> None:
    """Run ``driven`` (whose run is an unthreaded :class:`LoopRun`) to its end, its loop in
    this thread: each objective call first tells the previous batch (the loop goes on),
    then evaluates the new one; the last batch is told once the loop has returned."""
    run: LoopRun = driven.run  # type: ignore[assignment]
    run._inline = True
    told: list[Any] = []  # the batch evaluated, not yet told: (X, f)

    def objective(X: np.ndarray) -> np.ndarray:
        if told:
            driven.tell(*told.pop())
            if driven.finished:
                raise _Over
        run._X = X
        Y = driven.ask()
        f = _finite(evaluate(Y.reshape(-1, Y.shape[-1])))
        if f.shape != (Y.shape[-2],):
            raise ValueError(f"evaluate returned shape {f.shape}, expected ({Y.shape[-2]},)")
        told.append((Y, f))
        return f

    try:
        run.outcome = run._loop(objective)
    except _Over:
        return
    run.over, run._X = True, None
    if told:
        driven.tell(*told.pop())
