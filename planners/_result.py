"""The result every solver returns."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["OptimizeResult", "json_scalar"]


@dataclass(frozen=True)
class OptimizeResult:
    """Outcome of one solver run, with scipy's names where they fit.

    Attributes
    ----------
    x : ndarray, shape (dim,)
        Best position found.
    fun : float
        Objective value at ``x``.
    nfev : int
        Number of objective evaluations (one per particle per swarm evaluation,
        the initial swarm included).
    nit : int
        Number of iterations (velocity and position updates) performed.
    history : ndarray, shape (nit + 1,)
        Best value so far: ``history[0]`` after the initial swarm, ``history[t]``
        after iteration ``t``.
    wall_time_s : float
        Wall-clock time of the run. For a batch run (``solve_many``) it is the
        batch's time divided by the number of runs.
    solver, problem : str
        Names of the solver and the problem.
    success : bool
        Whether the run met its stopping rule with a finite best value. With a
        ``target`` set, whether the target was reached.
    message : str
        Why the run stopped.
    seed : int or None
        The integer seed the run was given, if it was given one.
    initial_swarm : ndarray, shape (n_particles, dim), optional
        Positions of the initial swarm (for plots of the starting paths).
    extra : dict
        Solver-specific scalars (flattened into ``to_row``).
    """

    x: np.ndarray
    fun: float
    nfev: int
    nit: int
    history: np.ndarray
    wall_time_s: float
    solver: str
    problem: str
    success: bool
    message: str
    seed: int | None = None
    initial_swarm: np.ndarray | None = field(default=None, repr=False)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_row(self) -> dict[str, Any]:
        """A flat dict of the scalar fields, one row of a pandas table."""
        row: dict[str, Any] = {
            "problem": self.problem,
            "solver": self.solver,
            "seed": self.seed,
            "fun": float(self.fun),
            "nfev": int(self.nfev),
            "nit": int(self.nit),
            "wall_time_s": float(self.wall_time_s),
            "success": bool(self.success),
            "message": self.message,
        }
        row.update(self.extra)
        return row

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict: the row plus ``x`` and ``history`` as lists."""
        out = self.to_row()
        out["x"] = np.asarray(self.x, dtype=float).tolist()
        out["history"] = [json_scalar(float(v)) for v in np.asarray(self.history, dtype=float)]
        return out


def json_scalar(v: Any) -> Any:
    """A value JSON can hold: numpy scalars become Python ones, and a non-finite float
    becomes None (JSON has no inf or NaN)."""
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v
