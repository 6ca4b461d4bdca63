"""What the velocity rule does during a run, measured: the mechanism behind PSO and VPSO.

:func:`mechanism_trace` steps PSO and VPSO runs through the solvers' own code path
(:class:`planners.SwarmRun`, the loop of ``solve_many``, so a traced run is bit-identical to
a solved one) and records, after every iteration's velocity update and for each run:

- ``over``: the share of the ``n * d`` velocity components whose raw value (before the
  limit) lies beyond ``+-Vmax``: the components PSO clamps, or VPSO resets;
- ``speed``: the mean ``|v|`` per component after the limit, in units of the range
  (``|v_id| / (upper_d - lower_d)``): the step the particles take;
- ``peak``: the largest ``|v_id| / Vmax_d`` after the limit (at most 1 under either rule:
  a component VPSO reset is at most the top of ``reset_range``, the others within Vmax).

The solver is wrapped by a read-only probe that counts in its ``limit_velocity`` hook and
then calls the solver's own rule, so nothing of the solvers is changed or reimplemented.
:func:`mechanism_summary` averages the trace over phases of the run (by default the first
10% of the iterations, 10-60% and the last 40%, and the whole run): the share beyond the
limit per solver, its range over problems, and the speed ratio to a control.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import pandas as pd

from planners import SwarmRun

__all__ = ["PHASES", "mechanism_trace", "mechanism_summary", "mechanism_text"]

#: The phases of a run the summary averages over: (name, start, end) as shares of its
#: iterations; iteration ``t`` of ``T`` is in a phase when ``start < t / T <= end``.
PHASES = (
    ("first 10%", 0.0, 0.1),
    ("10-60%", 0.1, 0.6),
    ("last 40%", 0.6, 1.0),
    ("whole run", 0.0, 1.0),
)


class _Probe:
    """A solver seen by :class:`SwarmRun` whose velocity limit also records, per run, the
    share of raw components beyond ``Vmax``, the mean speed and the peak after the limit.
    Every other attribute is the solver's own."""

    def __init__(self, solver: Any) -> None:
        self._solver = solver
        self.over: list[np.ndarray] = []
        self.speed: list[np.ndarray] = []
        self.peak: list[np.ndarray] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self._solver, name)

    def begin(self, problem: Any, gens: tuple[np.random.Generator, ...]) -> Any:
        """The solver's own runs, seeing this probe as their solver (its velocity limit)."""
        return type(self._solver).begin(self, problem, gens)

    def limit_velocity(self, V: np.ndarray, vmax: np.ndarray, u: np.ndarray | None) -> np.ndarray:
        axes = (-2, -1)
        self.over.append(np.mean(np.abs(V) > vmax, axis=axes))
        out = self._solver.limit_velocity(V, vmax, u)
        ratio = np.abs(out) / vmax  # |v| in units of Vmax; times vmax/range: of the range
        self.speed.append(np.mean(ratio, axis=axes) * float(self._solver.vmax))
        self.peak.append(np.max(ratio, axis=axes))
        return out


def _trace_one(solver: Any, problem: Any, seeds: Sequence[int]) -> dict[str, np.ndarray]:
    """The probe's records of ``len(seeds)`` runs of ``solver`` on ``problem``, one batch."""
    probe = _Probe(replace(solver, target=None, stall_iterations=None))  # full-length runs
    run = SwarmRun(probe, problem, list(seeds))
    R, n, d = run.X.shape
    while not run.finished:
        X = run.ask()
        run.tell(X, problem.evaluate(X.reshape(R * n, d)))
    T = len(probe.over)
    return {
        "run": np.tile(np.arange(R), T),
        "seed": np.tile(np.asarray(seeds), T),
        "iteration": np.repeat(np.arange(1, T + 1), R),
        "fraction": np.repeat(np.arange(1, T + 1) / T, R),
        "w": np.repeat(_weights(solver.w, T), R),
        "over": np.concatenate(probe.over),
        "speed": np.concatenate(probe.speed),
        "peak": np.concatenate(probe.peak),
    }


def _weights(w: Any, T: int) -> np.ndarray:
    """The inertia weight of each of ``T`` iterations (the solvers' linear schedule)."""
    if isinstance(w, tuple | list):
        return np.linspace(float(w[0]), float(w[1]), T)
    return np.full(T, float(w))


def mechanism_trace(
    solvers: Mapping[str, Any], problems: Sequence[Any], seeds: Sequence[int]
) -> pd.DataFrame:
    """Per solver, problem, run and iteration: the share beyond ``Vmax``, the speed, the peak.

    Parameters
    ----------
    solvers : mapping of str to PSO or VPSO
        Label -> solver (a :class:`planners.PSO` or subclass); its ``target`` and stall
        rule are dropped, so every run lasts its whole schedule.
    problems : sequence of Problem
        The problems (``name``, ``lower``, ``upper``, ``evaluate`` of a batch).
    seeds : sequence of int
        One run per seed, the same seeds for every solver (hence the same initial swarm
        for PSO and VPSO); the same seeds give the same frame.

    Returns
    -------
    DataFrame
        Columns ``solver, problem, run, seed, iteration, fraction, w, over, speed, peak``
        (see the module docstring); ``fraction`` is ``iteration / T``.
    """
    frames = [
        pd.DataFrame(_trace_one(s, p, seeds)).assign(solver=label, problem=str(p.name))
        for label, s in solvers.items()
        for p in problems
    ]
    cols = ["solver", "problem", "run", "seed", "iteration", "fraction", "w", "over", "speed"]
    return pd.concat(frames, ignore_index=True)[[*cols, "peak"]]


def mechanism_summary(
    trace: pd.DataFrame, control: str, phases: Sequence[tuple[str, float, float]] = PHASES
) -> pd.DataFrame:
    """The trace averaged over phases of the run, per solver.

    Returns one row per phase and solver: ``over`` and ``speed`` averaged over problems,
    runs and the phase's iterations (each problem weighs the same), ``over_lo, over_hi``
    (the smallest and largest problem mean), ``peak`` (the largest) and ``speed_ratio``,
    the solver's mean speed over the ``control``'s in the same phase.
    """
    rows = []
    for name, start, end in phases:
        sel = trace[(trace["fraction"] > start) & (trace["fraction"] <= end)]
        per = sel.groupby(["solver", "problem"], sort=False)[["over", "speed"]].mean()
        peak = sel.groupby("solver", sort=False)["peak"].max()
        means = per.groupby(level="solver", sort=False).mean()
        spread = per["over"].groupby(level="solver", sort=False).agg(["min", "max"])
        for solver, m in means.iterrows():
            rows.append(
                {
                    "phase": name,
                    "start": start,
                    "end": end,
                    "solver": solver,
                    "over": m["over"],
                    "over_lo": spread.loc[solver, "min"],
                    "over_hi": spread.loc[solver, "max"],
                    "speed": m["speed"],
                    "speed_ratio": m["speed"] / means.loc[control, "speed"],
                    "peak": peak[solver],
                }
            )
    return pd.DataFrame(rows)


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def mechanism_text(summary: pd.DataFrame, control: str, treatment: str, matched: str | None) -> str:
    """The measured figures of :func:`mechanism_summary` in prose (every number from it).

    ``control`` and ``treatment`` name the plain PSO and VPSO rows, ``matched`` a second PSO
    (the calibrated step-size control) or None.
    """
    s = summary.set_index(["phase", "solver"])
    C, T = control.upper(), treatment.upper()
    first, *middle, whole = [name for name, *_ in PHASES]

    def share(phase: str, solver: str, spread: bool = False) -> str:
        r = s.loc[(phase, solver)]
        rng = (
            f" ({100 * r['over_lo']:.1f}-{_pct(r['over_hi'])} over the problems)" if spread else ""
        )
        return f"{_pct(r['over'])}{rng}"

    phases = "; ".join(
        f"{share(p, treatment, True)} against {share(p, control)} in {_phase_words(p)}"
        for p in (first, *middle)
    )
    ratios = ", ".join(
        f"{s.loc[(p, treatment), 'speed_ratio']:.2f} in {_phase_words(p)}" for p in (first, *middle)
    )
    text = (
        f"Share of the velocity components beyond Vmax before the limit per iteration, {T}'s "
        f"(reset) against {C}'s (clamped): {phases}; over the whole run "
        f"{share(whole, treatment)} against {share(whole, control)}. {T}'s mean |v| is "
        f"{s.loc[(whole, treatment), 'speed_ratio']:.2f} times {C}'s over the whole run "
        f"({ratios})."
    )
    if matched is not None and (whole, matched) in s.index:
        text += (
            f" `{matched}` clamps {share(whole, matched)} of the components per iteration and "
            f"its mean |v| is {s.loc[(whole, matched), 'speed_ratio']:.2f} times {C}'s."
        )
    return text


def _phase_words(phase: str) -> str:
    return {"first 10%": "the first 10% of the iterations", "10-60%": "10-60%",
            "last 40%": "the last 40%"}.get(phase, phase)  # fmt: skip
