"""Stepping a solver: what a callback receives, how it stops a run, what a solver declares.

scipy's shape: ``solve(problem, *, rng=None, callback=None)`` calls
``callback(intermediate_result)`` after every iteration of a run with an
:class:`IntermediateResult` (the best point so far, its value, the iterations and the
evaluations); a callback that returns True (or raises :class:`StopIteration`, as scipy's
``minimize`` allows) stops the run, whose result then has ``success=False`` and
``message`` :data:`STOPPED_BY_CALLBACK`. The callback is an argument of the call, not
part of the configuration: a solver stays data (study files and stores never carry a
callable), and a pure-data stopping rule (``stall_iterations`` of the swarms) is a
parameter instead.

What a solver declares it supports (a callback, ask/tell, its stopping rules) is read by
:func:`planners.capabilities` (:mod:`planners._solver`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Callback", "IntermediateResult", "STOPPED_BY_CALLBACK", "for_run", "wants_stop"]

#: The ``message`` of a run stopped by its callback.
STOPPED_BY_CALLBACK = "stopped by callback"


@dataclass(frozen=True)
class IntermediateResult:
    """What a callback receives after each iteration: scipy's ``intermediate_result``.

    Attributes
    ----------
    x : ndarray, shape (dim,)
        Best point of the run so far (a copy: the callback may keep it).
    fun : float
        Its objective value.
    nit : int
        Iterations done (for the swarms: velocity and position updates; for the
        baselines: their generations, batches or simplex steps).
    nfev : int
        Evaluations spent so far.
    run : int
        Index of the run in ``solve_many``'s seeds (0 for ``solve``).
    """

    x: np.ndarray
    fun: float
    nit: int
    nfev: int
    run: int = 0


#: ``callback(intermediate_result) -> bool | None``; True stops the run.
Callback = Callable[[IntermediateResult], Any]


def wants_stop(callback: Callback, result: IntermediateResult) -> bool:
    """Call ``callback``; True if it asks to stop (returns True or raises StopIteration)."""
    try:
        return bool(callback(result))
    except StopIteration:
        return True


def for_run(callback: Callback | None, run: int) -> Callback | None:
    """``callback`` seeing run index ``run`` (for a solver that loops ``solve`` over seeds)."""
    if callback is None or run == 0:
        return callback

    def shifted(result: IntermediateResult) -> Any:
        return callback(IntermediateResult(result.x, result.fun, result.nit, result.nfev, run=run))

    return shifted
