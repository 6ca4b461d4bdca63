"""The result every solver returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .validation import InputError, json_scalar

__all__ = ["OptimizeResult"]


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
    history : ndarray, shape (k,)
        Best value so far at ``k`` points of the run: exact to the evaluation, one point
        at each evaluation that improved the best (the first evaluation included) and one
        at the last, as ``ioh.logger.Analyzer`` records a run (see :mod:`planners._history`;
        a user's solver may give coarser points, e.g. after each batch).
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
        The integer seed the run used: the one it was given, or the entropy drawn for
        ``rng=None`` (so every run can be replayed); None for a Generator.
    initial_swarm : ndarray, shape (n_particles, dim), optional
        Positions of the initial swarm (for plots of the starting paths).
    extra : dict
        Solver-specific scalars (flattened into ``to_row``).
    history_nfev : ndarray of int, shape (k,)
        Evaluations spent when each ``history`` value was reached: increasing, ending at
        ``nfev``. Convergence figures, ECDFs and ERTs use it as their x-axis. It may be left
        out only when the history has one point (it is then ``[nfev]``).
    population : ndarray, shape (m, dim), optional
        Other good points the run found (a swarm's final personal bests), with their values
        ``population_fun``; a polish can start from several of them.
    last_fun : float, optional
        The value of the run's last evaluation (ioh's logger writes it as a run's last
        row when it is no improvement); None when the solver does not say.
    solution : ndarray, optional
        The answer in another representation than ``x`` when the solver works in one (a
        sampling planner's polyline ``(n, 2)``: ``x`` is then a spline fitted to it, and
        the problem's metrics are those of ``solution``).
    polish_nfev : int, default 0
        Of ``nfev``, the evaluations a polish spent on its own (its model's, a finer
        problem's: :class:`planners.Polished`): the problem itself saw ``nfev - polish_nfev``.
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
    history_nfev: np.ndarray | None = field(default=None, repr=False)
    population: np.ndarray | None = field(default=None, repr=False)
    population_fun: np.ndarray | None = field(default=None, repr=False)
    solution: np.ndarray | None = field(default=None, repr=False)
    last_fun: float | None = field(default=None, repr=False)
    polish_nfev: int = field(default=0, repr=False)

    def __post_init__(self) -> None:
        history = np.asarray(self.history, dtype=float).reshape(-1)
        object.__setattr__(self, "history", history)
        axis = self.history_nfev
        if axis is None:
            if history.size != 1:
                return  # the harness refuses it (see planners.check_result)
            axis = [self.nfev]
        axis = np.asarray(axis, dtype=np.int64).reshape(-1)
        if axis.shape != history.shape:
            raise InputError(
                f"{self.solver}: history_nfev has {axis.size} points but history has {history.size}"
            )
        object.__setattr__(self, "history_nfev", axis)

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
        out["history"] = [json_scalar(float(v)) for v in self.history]
        if self.history_nfev is not None:
            out["history_nfev"] = self.history_nfev.tolist()
        return out
