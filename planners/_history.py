"""Best-so-far histories exact to the evaluation: what ``ioh.logger.Analyzer`` records.

A run's history is one point per evaluation that improved the best value so far (strictly,
in evaluation order; the first evaluation always counts), plus the run's last evaluation:
``history[k]`` is the best value after ``history_nfev[k]`` evaluations. Inside a batch the
running minimum of the batch's values, in order, gives the improvements
(:func:`improvements`, one ``np.minimum.accumulate``), so a swarm of 20 evaluated at
evaluations 21..40 whose 7th particle improves the best has a point at evaluation 27.

:class:`BestSoFar` keeps that log for ``R`` runs told batches of values; a run's numbers
never depend on the other runs of its batch.

>>> log = BestSoFar()
>>> log.add(np.array([[5.0, 3.0, 4.0]]))
>>> log.add(np.array([[3.0, 1.0, 2.0]]))
>>> log.points(0, 6)
(array([5., 3., 1., 1.]), array([1, 2, 5, 6]))
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._result import OptimizeResult

__all__ = ["BestSoFar", "improvements"]

# Most doubles of batches buffered before they are logged.
_BUFFER_DOUBLES = 1 << 18


def improvements(
    f: np.ndarray, best: np.ndarray, first: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The evaluations of batches ``f (R, n)`` (in evaluation order along axis 1) that
    improve on ``best (R,)`` and on the batch's earlier values: ``(mask (R, n), new best)``.

    A run whose batch is its first (``first``, a mask ``(R,)``) counts its first value
    (as ioh's logger does, even when it is not finite). Non-finite values must already be
    mapped to ``+inf``.
    """
    run = np.minimum.accumulate(f, axis=1)
    np.minimum(run, best[:, None], out=run)
    mask = np.empty(f.shape, dtype=bool)
    np.less(run[:, 0], best, out=mask[:, 0])
    if first is not None:
        mask[:, 0] |= first
    np.less(run[:, 1:], run[:, :-1], out=mask[:, 1:])
    return mask, run[:, -1]


class BestSoFar:
    """The evaluation-exact best-so-far log of ``runs`` runs, told batch by batch.

    :meth:`add` takes the values of one batch per run (``(R, n)``, or ``(L, n)`` for the
    runs ``rows`` only, each told run having spent the same evaluations); :meth:`points`
    gives one run's history up to an evaluation count. Batches of all runs are buffered
    and logged a block at a time (one :func:`improvements` per block: a swarm's iteration
    costs one copy), which gives the same points as logging each batch.
    """

    def __init__(self, runs: int = 1) -> None:
        self._best = np.full(runs, np.inf)
        self._last = np.full(runs, np.nan)  # the value of each run's last evaluation
        self._spent = np.zeros(runs, dtype=np.int64)
        self._parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._joined: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._buffer: np.ndarray | None = None  # (size, R, n) batches not yet logged
        self._shape: tuple[int, ...] | None = None  # of a batch in the buffer
        self._k = self._size = 0
        self._one = -1

    @property
    def best(self) -> np.ndarray:
        """Each run's best value so far (+inf before its first evaluation)."""
        self._flush()
        return self._best

    @property
    def last(self) -> np.ndarray:
        """The value of each run's last evaluation (NaN before it)."""
        self._flush()
        return self._last

    def add(self, f: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Log the values ``f`` of one batch of each run (of runs ``rows``, default all)."""
        if rows is not None:
            self._flush()
            self._log(f, rows)
            return
        if f.shape != self._shape:  # (the first batch, or another size: a new buffer)
            self._new_buffer(f.shape)
        k = self._k
        self._buffer[k] = f
        self._k = k = k + 1
        if k == self._size:
            self._flush()

    def add_one(self, f: np.ndarray) -> None:
        """:meth:`add` of the values ``f (n,)`` of a log of one run (a view less a batch)."""
        if f.shape[0] != self._one:
            self._new_buffer((1, f.shape[0]))
        k = self._k
        self._buffer[k, 0] = f
        self._k = k = k + 1
        if k == self._size:
            self._flush()

    def _new_buffer(self, shape: tuple[int, ...]) -> None:
        """Log what is buffered, then buffer batches of ``shape`` (as many as fit)."""
        self._flush()
        self._size = max(1, min(1024, _BUFFER_DOUBLES // max(int(np.prod(shape)), 1)))
        self._buffer, self._shape = np.empty((self._size, *shape)), shape
        self._one = shape[1] if shape[0] == 1 else -1  # the n of a one-run buffer

    def _flush(self) -> None:
        k, buffer = self._k, self._buffer
        if k:
            self._k = 0
            R = buffer.shape[1]  # type: ignore[union-attr]
            self._log(buffer[:k].transpose(1, 0, 2).reshape(R, -1), None)  # type: ignore[index]

    def _log(self, f: np.ndarray, rows: np.ndarray | None) -> None:
        best = self._best if rows is None else self._best[rows]
        spent = self._spent if rows is None else self._spent[rows]
        mask, new = improvements(f, best, spent == 0)
        r, j = np.nonzero(mask)
        if r.size:
            runs = r if rows is None else rows[r]
            self._parts.append((runs, spent[r] + j + 1, f[r, j]))
            self._joined = None
        if rows is None:
            self._best, self._last = new, f[:, -1].copy()
            self._spent += f.shape[1]
        else:
            self._best[rows], self._last[rows] = new, f[:, -1]
            self._spent[rows] += f.shape[1]

    def result(
        self, run: int, nfev: int, *, last: float | None = None, **fields: Any
    ) -> OptimizeResult:
        """The one place an :class:`OptimizeResult` is built from a run: run ``run``'s
        history after ``nfev`` evaluations (:meth:`points`), ``last_fun`` its last value
        (``last``: where it stopped, when the log has gone on), and the other ``fields``."""
        history, axis = self.points(run, nfev)
        last_fun = float(self.last[run]) if last is None else last
        return OptimizeResult(
            nfev=nfev, history=history, history_nfev=axis, last_fun=last_fun, **fields
        )

    def points(self, run: int, nfev: int) -> tuple[np.ndarray, np.ndarray]:
        """``(history, history_nfev)`` of run ``run`` after ``nfev`` evaluations: its
        improvements up to ``nfev``, and a last point at ``nfev`` if none is there."""
        self._flush()
        if self._joined is None:
            parts = self._parts or [(np.empty(0, int), np.empty(0, int), np.empty(0))]
            self._joined = tuple(np.concatenate(p) for p in zip(*parts, strict=True))
            self._parts = [self._joined] if self._parts else []
        runs, evals, values = self._joined
        keep = (runs == run) & (evals <= nfev)
        y, e = values[keep], evals[keep].astype(np.int64)
        if e.size == 0 or e[-1] < nfev:
            y = np.append(y, y[-1] if y.size else np.inf)
            e = np.append(e, nfev)
        return y, e
