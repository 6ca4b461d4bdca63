"""Figures of a study: convergence curves, ECDFs of runtimes, box plots.

Each plotting function draws into ``ax`` when given one, otherwise into a new
:class:`matplotlib.figure.Figure` (built without pyplot, so no global figure registry,
no GUI backend and nothing to close), and returns the Axes; ``ax.figure`` is its Figure.
Library code never calls ``plt.show()``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.ticker import EngFormatter

from planners.validation import InputError, shown

from ._drawing import (
    LOG_SPAN,
    color_of,
    ecdf_axes,
    ecdf_step,
    gap_values,
    log_values,
    new_axes,
    outside_legend,
    solver_colors,
)
from ._output_paths import inside, unique_slugs
from ._ranking import critical_difference_plot, ranking_table
from ._runtime import aggregated_ecdf, ecdf_coverage, runtime_ecdf
from ._stats import RUN_KEYS
from ._thinning import best_so_far, row_quantiles

__all__ = [
    "box_plot",
    "convergence_plot",
    "default_targets",
    "ecdf_plot",
    "save_figures",
    "summary_figures",
]

#: A lower clip for :func:`convergence_plot` (``floor=FLOOR``); by default it draws the
#: real gaps to ``f_opt``.
FLOOR = 1e-12

#: How a box plot labels its y axis, by metric (others: the metric's name).
METRIC_LABELS = {"error": "f - f* (error)", "fun": "f (final best value)"}


def _select(frame: pd.DataFrame, problem: str, where: str) -> pd.DataFrame:
    rows = frame[frame["problem"] == problem]
    if rows.empty:
        known = sorted(map(str, pd.unique(frame["problem"])))
        raise InputError(f"{where}: no data for problem {problem!r} (have {known})")
    return rows


def convergence_plot(
    history: pd.DataFrame,
    problem: str,
    ax: Axes | None = None,
    *,
    x: str = "nfev",
    f_opt: float | None = None,
    floor: float | None = None,
    band: bool = True,
    colors: Mapping[str, str] | None = None,
) -> Axes:
    """Median best-so-far against evaluations, with an interquartile band, per solver.

    The paper's Figure 1 (PSO against VPSO). One line per solver (``ax.lines``), the band
    as a filled area; the legend sits outside the axes, on the right. A solver whose
    history has a single point per run (a sampling planner such as OMPL's BIT* reports
    only its answer) has no curve: it is left out of the lines and the legend, and named
    in the title as having no evaluation history.

    Parameters
    ----------
    history : DataFrame
        Columns ``problem``, ``solver``, ``run``, ``iteration``, ``nfev``, ``best``.
    problem : str
        Which problem to draw.
    ax : Axes, optional
        Where to draw; a new Figure is made otherwise.
    x : {"nfev", "iteration"}
        Horizontal axis: evaluations (default, comparable across swarm sizes) or iterations.
    f_opt : float, optional
        Known optimum. When given, the curve is the gap ``best - f_opt`` on a log axis, to
        its real values; gaps of 0 (the optimum reached exactly) are drawn a decade below
        the smallest positive gap, and the y label says so.
    floor : float, optional
        With ``f_opt``: clip the gaps below at ``floor`` instead (the y label says so when
        a value was clipped).
    band : bool
        Draw the 25-75 % band across runs.
    colors : dict, optional
        Solver -> colour (:func:`~._drawing.solver_colors`); by default made from the
        solvers of ``history``, so one colour per solver across the figures of a call.

    Returns
    -------
    Axes

    Notes
    -----
    Without ``f_opt`` the raw best values are drawn; the y axis is logarithmic only if
    they are all positive, linear otherwise (a log axis cannot show them faithfully).
    """
    if x not in ("nfev", "iteration"):
        raise InputError(f"convergence_plot: x must be 'nfev' or 'iteration', got {x!r}")
    hist = _select(history, problem, "convergence_plot")
    colors = solver_colors(pd.unique(history["solver"])) if colors is None else colors
    ax = new_axes(ax)
    curves, flat = {}, []
    lo, hi = float(hist[x].min()), float(hist[x].max())  # the x axis
    for solver, rows in hist.groupby("solver", sort=False):
        wide = best_so_far(rows, x, lo, hi)
        if len(wide.index) < 2:
            flat.append(str(solver))
            continue
        curves[solver] = (wide.index, wide.to_numpy(float))
    values, log, ylabel = gap_values([v for _, v in curves.values()], f_opt, floor)
    for (solver, (xs, _)), vals in zip(curves.items(), values, strict=True):
        lo, med, hi = row_quantiles(vals, [0.25, 0.5, 0.75])
        ax.plot(xs, med, label=str(solver), color=color_of(colors, solver))
        if band:
            ax.fill_between(xs, lo, hi, color=color_of(colors, solver), alpha=0.25, lw=0)
    ax.set_yscale("log" if log else "linear")
    ax.set_xlabel("function evaluations" if x == "nfev" else "iteration")
    # 20000 as "20k": six-digit tick labels overlap, and an offset factor ("x10^4") at the
    # axis end collides with the label of a narrow panel
    ax.xaxis.set_major_formatter(EngFormatter(sep=""))
    ax.set_ylabel(ylabel)
    title = f"{problem}: median and IQR over runs"
    if flat:
        title += f"\nnot drawn, no evaluation history (one point per run): {', '.join(flat)}"
    ax.set_title(title, fontsize="medium" if flat else None)
    outside_legend(ax, "right")
    return ax


def ecdf_plot(
    history: pd.DataFrame,
    problem: str,
    targets: Sequence[float],
    ax: Axes | None = None,
    *,
    colors: Mapping[str, str] | None = None,
) -> Axes:
    """COCO-style ECDF of the evaluations needed to reach a set of targets, per solver.

    For each solver, the curve at ``n`` evaluations is the share of all (run, target)
    pairs whose target the run had reached (``best <= target``) within ``n`` evaluations.
    The curve ends at the largest budget; its final height is the overall success share.

    Parameters
    ----------
    history : DataFrame
        Columns ``problem``, ``solver``, ``run``, ``nfev``, ``best``.
    problem : str
        Which problem to draw.
    targets : sequence of float
        Absolute target values (e.g. ``f_opt + 10.0 ** np.arange(2, -9, -1)``); see
        :func:`default_targets`.
    ax : Axes, optional
        Where to draw; a new Figure is made otherwise.
    colors : dict, optional
        Solver -> colour, as in :func:`convergence_plot`.

    Returns
    -------
    Axes
        One step line per solver; x axis logarithmic; the legend outside the axes, on
        the right.
    """
    t = np.asarray(targets, dtype=float).ravel()
    if t.size == 0 or np.isnan(t).any():
        raise InputError(f"ecdf_plot: targets must be a non-empty list of numbers, got {targets}")
    hist = _select(history, problem, "ecdf_plot")
    ax = new_axes(ax)
    nfev = hist["nfev"].to_numpy(float)
    # First evaluations at which each (run, target) is reached: a binary search per run,
    # not a (rows x targets) table.
    first = runtime_ecdf(hist, {str(problem): t})
    start, budget = max(float(nfev.min()), 1.0), float(nfev.max())
    colors = solver_colors(pd.unique(history["solver"])) if colors is None else colors
    for solver in pd.unique(hist["solver"]):
        evals = first.loc[first["solver"] == solver, "evaluations"].to_numpy(float)
        ecdf_step(ax, evals, start, budget, str(solver), color_of(colors, solver))
    return ecdf_axes(ax, "share of (run, target) pairs reached", f"{problem}: {t.size} targets")


def box_plot(
    runs: pd.DataFrame,
    problem: str,
    metric: str = "fun",
    ax: Axes | None = None,
    *,
    log: bool | None = None,
    colors: Mapping[str, str] | None = None,
) -> Axes:
    """Box plot of a final metric per solver over the runs that finished (``status == "ok"``).

    Parameters
    ----------
    runs : DataFrame
        Columns ``problem``, ``solver``, ``metric`` and optionally ``status``.
    problem : str
        Which problem to draw.
    metric : str
        Column to draw (``error``, ``fun``, ``length``, ``optimality_gap``, ...); the y
        axis is labelled with what it shows (:data:`METRIC_LABELS`).
    ax : Axes, optional
        Where to draw; a new Figure is made otherwise.
    log : bool, optional
        Logarithmic y axis. By default (None) it is chosen from the values
        (:func:`~._drawing.log_values`): logarithmic when they are all >= 0 and the
        positive ones span more than :data:`~._drawing.LOG_SPAN` (max / min), or when
        zeros (an error of exactly 0) sit beside positive values; the zeros are then drawn
        a decade below the smallest positive value and the y label says so. Linear
        otherwise. True or False forces it.
    colors : dict, optional
        Solver -> colour of its box, as in :func:`convergence_plot`.

    Returns
    -------
    Axes
        One box per solver, ticks labelled with the solver names.
    """
    if metric not in runs.columns:
        raise InputError(f"box_plot: runs has no column {metric!r}")
    rows = _select(runs, problem, "box_plot")
    if "status" in rows.columns:
        rows = rows[rows["status"].astype(str) == "ok"]
    groups = rows.groupby("solver", sort=False)[metric]
    names = [str(s) for s in groups.groups]
    data = [s.astype(float).dropna().to_numpy() for _, s in groups]
    auto, zero = log_values(np.concatenate([np.zeros(0), *data]), LOG_SPAN)
    label = METRIC_LABELS.get(metric, metric)
    log = auto if log is None else log
    if log and zero is not None:
        data = [np.where(d <= 0, zero, d) for d in data]
        label += f" (0 drawn at {zero:.0e})"
    colors = solver_colors(pd.unique(runs["solver"])) if colors is None else colors
    ax = new_axes(ax)
    boxes = ax.boxplot(data, patch_artist=True, medianprops={"color": "k"})
    for box, name in zip(boxes["boxes"], names, strict=True):
        box.set(facecolor=color_of(colors, name) or "white", alpha=0.6)
    ax.set_xticks(range(1, len(names) + 1), names)
    if sum(map(len, names)) > 60:  # labels side by side would run into each other
        ax.tick_params(axis="x", labelrotation=30)
        for text in ax.get_xticklabels():
            text.set_horizontalalignment("right")
    ax.set_yscale("log" if log else "linear")
    ax.set_ylabel(label)
    ax.set_title(f"{problem}: {metric} over runs")
    return ax


def _f_opt(runs: pd.DataFrame, problem: str) -> float | None:
    """The known optimum of ``problem`` from ``runs["f_opt"]``, or None."""
    if "f_opt" not in runs.columns:
        return None
    known = runs.loc[runs["problem"] == problem, "f_opt"].dropna()
    return float(known.iloc[0]) if len(known) else None


#: Default ECDF targets: this many, log-spaced precisions (``best - f*``) from the median
#: best of the initial swarms down to ``FINEST``; the same in ``plot`` and the report.
N_TARGETS = 21
FINEST = 1e-8


def default_targets(
    runs: pd.DataFrame,
    history: pd.DataFrame,
    problem: str,
    precisions: Sequence[float] | None = None,
) -> np.ndarray:
    """Targets for :func:`ecdf_plot`.

    With a known ``f_opt``: ``f_opt + precisions``, by default :data:`N_TARGETS` values
    log-spaced from the median best of the initial swarms (the history's first point of
    each run) down to :data:`FINEST`, so that even on multimodal functions, where few runs
    get near ``f*``, the curves separate. Without ``f_opt``: ``precisions`` as absolute
    values if given, else ``N_TARGETS`` quantiles (0 to 1) of the final values of all runs
    on the problem, so every target is reached by some run.
    """
    f_opt = _f_opt(runs, problem)
    hist = _select(history, problem, "default_targets")
    if f_opt is not None:
        if precisions is None:
            first = hist.sort_values("nfev").groupby(RUN_KEYS, sort=False)["best"].first()
            first = _finite(first.to_numpy(float))
            top = float(np.median(first)) - f_opt if first.size else FINEST
            precisions = np.geomspace(top, FINEST, N_TARGETS) if top > FINEST else [FINEST]
        return f_opt + np.asarray(precisions, dtype=float)
    if precisions is not None:
        return np.asarray(precisions, dtype=float)
    final = _finite(hist.groupby(RUN_KEYS)["best"].min().to_numpy(float))
    if not final.size:  # no run found a finite value (a planner that found no path)
        raise InputError(f"default_targets: no finite best value on {problem!r} to set targets")
    return np.quantile(final, np.linspace(0, 1, N_TARGETS))


def _final_metric(runs: pd.DataFrame, problem: str) -> str:
    """``error`` (``f - f*``) where it is known for ``problem``, else ``fun``."""
    if "error" in runs.columns and runs.loc[runs["problem"] == problem, "error"].notna().any():
        return "error"
    return "fun"


def _finite(values: np.ndarray) -> np.ndarray:
    return values[np.isfinite(values)]


def save_figures(
    runs: pd.DataFrame,
    history: pd.DataFrame,
    out_dir: str | Path,
    *,
    dpi: int = 120,
    precisions: Sequence[float] | None = None,
    skipped: list[str] | None = None,
) -> list[Path]:
    """Write convergence, ECDF and box-plot PNGs for every problem of a study.

    Files are ``<out_dir>/<kind>_<problem>.png`` with ``kind`` in ``convergence``,
    ``ecdf`` and ``box`` (problem names made file-safe). The convergence plot uses
    ``f_opt`` from ``runs`` when it is known, the ECDF :func:`default_targets` (with
    ``precisions`` when given), the box plot the ``error`` where it is known, else
    ``fun``. Each solver has one colour in all of them (:func:`~._drawing.solver_colors`
    of the solvers of ``runs`` and ``history``). A figure that does not apply to a
    problem (an ECDF of a planner that found no finite value) is refused with
    :class:`InputError`; with a list ``skipped`` it is left out instead and said there,
    one entry per figure.

    Returns
    -------
    list of Path
        The files written, in problem order.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    slugs = unique_slugs(pd.unique(runs["problem"]))
    colors = solver_colors([*pd.unique(runs["solver"]), *pd.unique(history["solver"])])
    for problem in pd.unique(runs["problem"]):
        if not (history["problem"] == problem).any():
            continue  # a problem whose runs all failed before recording history
        figures = {
            "convergence": lambda p=problem: convergence_plot(
                history, p, f_opt=_f_opt(runs, p), colors=colors
            ),
            "ecdf": lambda p=problem: ecdf_plot(
                history, p, default_targets(runs, history, p, precisions), colors=colors
            ),
            "box": lambda p=problem: box_plot(runs, p, _final_metric(runs, p), colors=colors),
        }
        for kind, draw in figures.items():
            path = inside(out, out / f"{kind}_{slugs[str(problem)]}.png")
            try:
                draw().figure.savefig(path, dpi=dpi)
            except (InputError, ValueError) as exc:
                # ValueError: matplotlib cannot draw the values (no finite one on a log axis)
                if skipped is None:
                    raise
                path.unlink(missing_ok=True)  # a file begun before the error
                skipped.append(f"{kind} of {shown(str(problem))} ({' '.join(str(exc).split())})")
                continue
            paths.append(path)
    return paths


def summary_figures(
    results: Any,
    out_dir: str | Path,
    *,
    precisions: Sequence[float] | None = None,
    save: Any = None,
    dpi: int = 120,
    skipped: list[str] | None = None,
) -> list[Path]:
    """Figures across the problems of a study: the runtime ECDF aggregated over problems
    and targets (``ecdf_all_problems.png``) and the critical-difference diagram of the
    ranking (``critical_difference.png``, on ``error`` where the problems declare it, else
    ``fun``); each only when there are at least two problems (and two solvers).

    The ECDF covers the problems on which every solver has a history and finite targets;
    a problem it leaves out, or a figure it cannot draw, is named in the list ``skipped``
    if one is given (else the figure is refused with :class:`InputError`)."""

    runs, history, out = results.runs, results.history, Path(out_dir)
    colors = solver_colors([*pd.unique(runs["solver"]), *pd.unique(history["solver"])])
    problems = [p for p in pd.unique(runs["problem"]) if (history["problem"] == p).any()]
    paths: list[Path] = []
    if len(problems) < 2:
        return paths
    axes = {}
    if skipped is None:
        targets = {p: default_targets(runs, history, p, precisions) for p in problems}
        axes["ecdf_all_problems"] = aggregated_ecdf(history, targets, colors=colors)
    else:
        targets, left_out = {}, []
        for p in problems:
            try:
                targets[p] = default_targets(runs, history, p, precisions)
            except InputError as exc:
                left_out.append(f"{shown(str(p))} ({exc})")
        hist, targets, lacking = ecdf_coverage(history, targets)
        left_out += lacking
        if len(targets) >= 2:
            axes["ecdf_all_problems"] = aggregated_ecdf(hist, targets, colors=colors)
        if left_out:
            what = "without" if len(targets) >= 2 else "not drawn: fewer than 2 problems for"
            skipped.append(f"ecdf_all_problems {what} {'; '.join(left_out)}")
    metric = "error" if "error" in runs.columns and runs["error"].notna().any() else "fun"
    if runs["solver"].nunique() >= 2:
        try:
            ranking = ranking_table(runs.assign(**{metric: runs[metric].astype(float)}), metric)
            axes["critical_difference"] = critical_difference_plot(ranking)
        except InputError:
            pass  # fewer than two solvers with data on common problems
    for name, ax in axes.items():
        path = out / f"{name}.png"
        if save is not None:
            save(ax, path, dpi=dpi)
        else:
            ax.figure.savefig(path, dpi=dpi)
        paths.append(path)
    return paths
