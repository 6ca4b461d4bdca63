"""The report's figures, drawn from stored runs, histories and flights only."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..evidence import (
    PlannedRun,
    aggregated_ecdf,
    convergence_plot,
    default_targets,
    plan_plot,
    solver_colors,
    tracking_plot,
)

__all__ = ["save", "convergence_figure", "ecdf_figure", "figure3"]


def save(fig: Figure, path: Path) -> str:
    """Write ``fig`` as PNG; returns the file name (for the Markdown)."""
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return path.name


def convergence_figure(
    history: pd.DataFrame, runs: pd.DataFrame, problems: list[str], solvers: list[str], out: Path
) -> str:
    """The paper's Figure 1: median best-so-far minus f* against evaluations, per problem;
    each solver in its colour of :func:`solver_colors` of ``solvers``, as in the ECDF."""
    cols = 4
    rows = math.ceil(len(problems) / cols)
    fig = Figure(figsize=(4.4 * cols, 3.4 * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    hist = history[history["solver"].isin(solvers)]
    f_opt, colors = runs.groupby("problem")["f_opt"].first(), solver_colors(solvers)
    for ax, problem in zip(axes.flat, problems, strict=False):
        convergence_plot(hist, problem, ax=ax, f_opt=float(f_opt[problem]), colors=colors)
        ax.set_title(problem, fontsize="medium")
    for ax in list(axes.flat)[len(problems) :]:
        ax.set_visible(False)
    return save(fig, out / "figure1_convergence.png")


def ecdf_figure(
    history: pd.DataFrame, runs: pd.DataFrame, groups: dict[str, list[str]], solvers: list[str],
    out: Path,
) -> str:  # fmt: skip
    """Runtime ECDFs aggregated over each group of problems (e.g. per dimension), with the
    default targets of every problem (21 precisions from the initial median to 1e-8); the
    solvers' colours are those of :func:`convergence_figure` with the same ``solvers``."""
    fig = Figure(figsize=(6.0 * len(groups), 4.2), layout="constrained")
    axes = fig.subplots(1, len(groups), squeeze=False)[0]
    hist, colors = history[history["solver"].isin(solvers)], solver_colors(solvers)
    for ax, (title, problems) in zip(axes, groups.items(), strict=True):
        targets = {p: default_targets(runs, hist, p) for p in problems}
        aggregated_ecdf(hist[hist["problem"].isin(problems)], targets, ax=ax, colors=colors)
        ax.set_title(title, fontsize="medium")
    return save(fig, out / "ecdf.png")


def _stored(runs: pd.DataFrame, problem: str, solver: str) -> PlannedRun:
    sel = runs[(runs["problem"] == problem) & (runs["solver"] == solver) & (runs["run"] == 0)]
    row = sel.iloc[0]
    return PlannedRun(x=row["x"], solver=solver, nit=int(row["nit"]), initial_swarm=row["initial"])


def figure3(
    problem: Any, runs: pd.DataFrame, flights: pd.DataFrame, out: Path, *, swarm: str,
    refined: str,
) -> str:  # fmt: skip
    """The paper's Figure 3 on ``problem``: the initial swarm and the ``swarm`` solver's best
    path, the path of the ``refined`` solver, and the robots flying along it (all read
    from the stores). Each path is drawn in its solver's colour among the study's solvers."""
    fig = Figure(figsize=(15, 5.6), layout="constrained")
    a1, a2, a3 = fig.subplots(1, 3)
    colors = solver_colors(pd.unique(runs["solver"]))
    plan_plot(problem, _stored(runs, problem.name, swarm), ax=a1, colors=colors)
    a1.set_title(f"initial swarm and best {swarm.upper()} path", fontsize="medium")
    plan_plot(problem, _stored(runs, problem.name, refined), ax=a2, initial=False, colors=colors)
    a2.set_title("refined by IPOPT (certified clearance)", fontsize="medium")
    flight = (
        flights[(flights["problem"] == problem.name) & flights["trajectory"].notna()]
        if len(flights)
        else flights
    )
    if len(flight):
        row = flight.iloc[0]
        traj = row["trajectory"]
        track = SimpleNamespace(
            positions=np.asarray(traj["positions"]),
            metrics=SimpleNamespace(
                min_clearance=row["min_clearance"], min_pair_distance=row["min_pair_distance"]
            ),
        )
        tracking_plot(problem.scenario, np.asarray(traj["path"]), track, ax=a3)
        a3.set_title(f"{row['robots']} robots tracking it (PD control)", fontsize="medium")
    else:
        a3.set_visible(False)
    return save(fig, out / "figure3_paths.png")
