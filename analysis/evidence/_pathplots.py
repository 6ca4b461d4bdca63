"""Figures of planned paths and tracked swarms (the paper's Figure 3), and an animation.

Every function draws on a given ``Axes`` (or a new ``Figure`` built without pyplot, so
no global state and no display) and returns the ``Axes``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.legend_handler import HandlerTuple
from matplotlib.patches import Circle
from matplotlib.ticker import NullFormatter

from planners import FinerPoints, InputError

from ._drawing import color_of, outside_legend

__all__ = ["scene_axes", "plan_plot", "plan_title", "tracking_plot", "animate_tracking"]
__all__ += ["map_figsize", "anytime_figure", "PlannedRun"]

#: Margin around the map bounds, as a share of the map's longer side.
MARGIN = 0.02

#: The colour of a path map's answer when no solver colour is given. The map itself (rings,
#: start, goal), the initial swarm and a polish's start are black or grey, so that no
#: solver colour is taken by them.
ANSWER, SWARM = "tab:orange", "0.45"


def _extent(scenario: Any) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corners of the drawn area: the map bounds plus :data:`MARGIN`."""
    lower = np.asarray(scenario.lower, dtype=float)
    upper = np.asarray(scenario.upper, dtype=float)
    pad = MARGIN * float(np.max(upper - lower))
    return lower - pad, upper + pad


def map_figsize(scenario: Any, longest: float = 6.0) -> tuple[float, float]:
    """Figure size (inches) proportional to the drawn map (bounds plus margin).

    The longer side is ``longest``; for elongated maps both sides are enlarged (up to a
    longer side of ``2 * longest``) to keep the shorter one at least ``longest / 2``, so
    that the title and legend still fit.
    """
    lower, upper = _extent(scenario)
    w, h = upper - lower
    scale = min(max(longest / max(w, h), 0.5 * longest / min(w, h)), 2 * longest / max(w, h))
    return float(w * scale), float(h * scale)


def _new_axes(ax: Axes | None, size: tuple[float, float] = (6.0, 6.0)) -> Axes:
    if ax is not None:
        return ax
    return Figure(figsize=size, layout="constrained").add_subplot()


def _map_legend(ax: Axes, **kwargs: Any) -> None:
    """The legend of a map: below it, outside the axes (no obstacle or path under it)."""
    outside_legend(ax, "below", fontsize="small", **kwargs)


def scene_axes(scenario: Any, ax: Axes | None = None, *, optimum: Any = None) -> Axes:
    """Draw the map: obstacles (filled), their ``d_safe`` rings (dashed), start and goal.

    ``optimum`` (a :class:`scenarios.ShortestPath`) adds the exact shortest path, dotted.

    The map is drawn to scale (equal aspect; limits the map bounds plus a margin of
    :data:`MARGIN`) on a new figure of the map's shape (:func:`map_figsize`), or on ``ax``
    (its figure is kept). The legend is placed below the axes, outside them; functions
    that draw more on the map call it again.
    """
    ax = _new_axes(ax, map_figsize(scenario))
    for (cx, cy), r in zip(scenario.centers, scenario.radii, strict=True):
        if r > 0:
            ax.add_patch(Circle((cx, cy), r, color="0.35", zorder=2))
        else:
            ax.plot(cx, cy, marker="o", color="0.2", ms=5, zorder=3)
        ring = Circle((cx, cy), r + scenario.d_safe, fill=False, ls="--", lw=0.8, ec="0.4")
        ax.add_patch(ring)
    if optimum is not None and optimum.points.size:
        ax.plot(
            *optimum.points.T, ":", color="k", lw=1.2, label=f"exact optimum {optimum.length:.3f}"
        )
    ax.plot(*scenario.start, marker="s", color="k", ms=8, ls="", label="start", zorder=4)
    ax.plot(*scenario.goal, marker="*", color="k", ms=12, ls="", label="goal", zorder=4)
    lower, upper = _extent(scenario)
    ax.set_xlim(lower[0], upper[0])
    ax.set_ylim(lower[1], upper[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    _map_legend(ax)
    return ax


@dataclass(frozen=True)
class PlannedRun:
    """A path run as :func:`plan_plot` draws it when read back from a store: the fields of
    a :class:`planners.OptimizeResult` it reads (``solution``: a sampling planner's
    polyline; ``extra``: what a polish recorded)."""

    x: Any
    solver: str
    nit: int = 0
    initial_swarm: Any = None
    solution: Any = None
    extra: Mapping[str, Any] | None = None


def plan_plot(
    problem: Any,
    result: Any,
    ax: Axes | None = None,
    *,
    initial: bool = True,
    colors: Mapping[str, str] | None = None,
) -> Axes:
    """A planned path: the scene, the initial swarm's paths (thin, grey), the answer (thick,
    in the solver's colour of ``colors``, :func:`~._drawing.solver_colors`, else orange).

    The answer is what the run's metrics measure (:func:`scenarios.result_polyline`): a
    sampling planner's polyline with its waypoints, or the spline ``x`` with its knots.
    When a polish replaced a polyline, that polyline is drawn thin, as the polish's start.
    The title says what the solver did (:func:`plan_title`).

    Parameters
    ----------
    problem : scenarios.SplinePathProblem
    result : planners.OptimizeResult or PlannedRun
        Its ``initial_swarm`` gives the thin paths when present (a stored run: a
        :class:`PlannedRun`).
    """
    from scenarios import polyline_metrics, result_polyline, scenario_optimum

    scn = problem.scenario
    ax = scene_axes(scn, ax, optimum=scenario_optimum(scn))
    if initial and result.initial_swarm is not None:
        paths = problem.sample(result.initial_swarm, 40)
        for k, pts in enumerate(paths):
            ax.plot(
                *pts.T,
                color=SWARM,
                lw=0.5,
                alpha=0.35,
                label="initial swarm" if k == 0 else None,
            )
    polyline = result_polyline(result)
    if polyline is None:
        x = np.asarray(result.x, dtype=float)
        path = problem.problem_of(x) if isinstance(problem, FinerPoints) else problem  # refined
        m = path.metrics(x)
        K, _ = path.decode(x)
        best, marks = path.sample(x), K[1:-1]
        start = result.solution  # the polyline a polish started from
        if start is not None:
            start = np.asarray(start, dtype=float).reshape(-1, 2)
            ax.plot(*start.T, "--", color=SWARM, lw=1.0, label="polish start (polyline)")
    else:
        m = polyline_metrics(scn, polyline)
        best, marks = polyline, polyline[1:-1]
    label = f"{result.solver}: length {m['length']:.3f}, clearance {m['clearance']:.3f}"
    label += "" if m["feasible"] else " (unsafe)"
    color = color_of(colors, result.solver) or ANSWER
    ax.plot(*best.T, color=color, lw=2.2, label=label, zorder=5)
    ax.plot(*marks.T, "o", color=color, ms=4 if polyline is None else 2.5, zorder=6)
    ax.set_title(f"{scn.name}, {plan_title(result)}", fontsize="medium")
    _map_legend(ax)
    return ax


def plan_title(result: Any) -> str:
    """What a path planner did, in a few words: ``"vpso: best path after 100 iterations"``,
    ``"vpso+ipopt: polished path (IPOPT from the best path after 100 iterations)"``,
    ``"graph+ipopt: polished path (IPOPT from 4 starts)"``, ``"ompl-bitstar: BIT* polyline,
    0.21 s"``; a rejected polish says so."""
    from planners.paths import PLANNER_LABELS

    e = result.extra or {}  # a stored run may carry no extra
    accepted = e.get("polish_accepted")
    base = result.solver.rpartition("+")[0] if accepted is not None else result.solver
    after = f" after {result.nit} iterations" if result.nit else ""
    if "ompl_time_s" in e:
        label = PLANNER_LABELS.get(base.removeprefix("ompl-"), base)
        searched = f"{label} polyline, {float(e['ompl_time_s']):.2g} s"
    else:
        searched = f"best path{after}"
    if accepted is True:
        starts = int(e.get("polish_starts") or 1)
        origin = f"the {searched}" if starts == 1 else f"{starts} starts{after}"
        return f"{result.solver}: polished path (IPOPT from {origin})"
    if accepted is False:
        return f"{result.solver}: {searched} (polish rejected)"
    return f"{result.solver}: {searched}"


def tracking_plot(scenario: Any, path: np.ndarray, track: Any, ax: Axes | None = None) -> Axes:
    """Robots following the centre path: each robot's trajectory, the swarm centre, the path.

    The robots are drawn in the colours of the axes' cycle, one per robot; their legend
    entry, ``robots (M)``, shows those colours side by side (up to 10, the cycle's length).

    Parameters
    ----------
    scenario : scenarios.Scenario
    path : ndarray, shape (K, 2)
        Dense points of the planned centre path.
    track : planners.TrackingResult
    """
    ax = scene_axes(scenario, ax)
    ax.plot(*np.asarray(path).T, color="k", lw=1.5, label="centre path", zorder=5)
    P = track.positions  # (N, M, 2)
    robots = [  # one line per robot: a plotting loop, not a hot loop
        ax.plot(P[:, i, 0], P[:, i, 1], lw=0.9, alpha=0.85)[0] for i in range(P.shape[1])
    ]
    ax.plot(*P[-1].T, "o", color="k", ms=3, zorder=6, label="robots at the end")
    handles, labels = ax.get_legend_handles_labels()
    colours = list(dict.fromkeys(str(line.get_color()) for line in robots))
    shown = [next(r for r in robots if str(r.get_color()) == c) for c in colours]
    handles.insert(len(handles) - 1, tuple(shown))
    labels.insert(len(labels) - 1, f"robots ({P.shape[1]})")
    met = track.metrics
    ax.set_title(
        f"{scenario.name}: {P.shape[1]} robots, min clearance {met.min_clearance:.2f}, "
        f"min spacing {met.min_pair_distance:.2f}",
        fontsize="medium",
    )
    _map_legend(ax, handles=handles, labels=labels, handler_map={tuple: HandlerTuple(None, 0)})
    return ax


def animate_tracking(
    scenario: Any,
    path: np.ndarray,
    track: Any,
    out: str | Path,
    *,
    fps: int = 15,
    max_frames: int = 120,
) -> Path:
    """Write a GIF of the robots moving along the path.

    Frames are rendered by matplotlib with blitting (the static scene is drawn once,
    then only the robots per frame) and written by Pillow: at most ``max_frames``
    frames, evenly spaced over the run, played at ``fps``. The frame has the map's shape
    (:func:`map_figsize`), the legend below the map.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    fig = Figure(figsize=map_figsize(scenario, 4.5), dpi=80, layout="constrained")
    canvas = FigureCanvasAgg(fig)
    ax = scene_axes(scenario, fig.add_subplot())
    ax.plot(*np.asarray(path).T, color="k", lw=1.0, label="centre path")
    dots = ax.plot([], [], "o", color="tab:red", ms=4, animated=True, label="robots")[0]
    centre = ax.plot([], [], "+", color="k", ms=10, animated=True, label="swarm centre")[0]
    _map_legend(ax)
    clock = ax.text(0.98, 0.02, "", transform=ax.transAxes, ha="right", animated=True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    frames = []
    for k in np.unique(np.linspace(0, track.times.size - 1, max_frames).astype(int)):
        canvas.restore_region(background)
        X = track.positions[k]
        dots.set_data(X[:, 0], X[:, 1])
        centre.set_data([track.centre[k, 0]], [track.centre[k, 1]])
        clock.set_text(f"t = {track.times[k]:.1f} s")
        for artist in (dots, centre, clock):
            ax.draw_artist(artist)
        rgba = np.asarray(canvas.buffer_rgba())
        frames.append(Image.fromarray(rgba[..., :3].copy()).quantize(colors=64))
    out = Path(out)
    try:
        frames[0].save(
            out, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0
        )
    except OSError as exc:
        raise InputError(f"cannot write {out}: {exc.strerror or exc}") from None
    return out


def anytime_figure(points: Any, colors: Mapping[str, str] | None = None) -> Figure:
    """Path planners' anytime curves: the median gap against the median CPU seconds and
    against the median evaluations, one row per scene, one line per planner (its budgets
    joined in order), interquartile bars; log axes.

    ``points`` is a DataFrame with ``scene, planner, budget, cpu_s, gap_pct, gap_q1,
    gap_q3, nfev`` (one row per planner and budget). A planner without evaluations
    (``nfev`` 0: its budget is time) is left out of the evaluations panel; zero gaps are
    drawn at the smallest positive gap shown (a log axis).
    """
    scenes = list(dict.fromkeys(points["scene"]))
    if not scenes:
        raise InputError("anytime_figure: no points to draw")
    fig = Figure(figsize=(10.0, 3.6 * len(scenes)))
    axes = fig.subplots(len(scenes), 2, squeeze=False)
    positive = points["gap_pct"][points["gap_pct"] > 0]
    floor = float(positive.min()) if len(positive) else 1e-3
    for row, scene in zip(axes, scenes, strict=True):
        sub = points[points["scene"] == scene]
        for planner, p in sub.groupby("planner", sort=True):
            p = p.sort_values(["budget", "cpu_s"])  # a planner's budgets joined in order
            gap = np.maximum(p["gap_pct"].to_numpy(float), floor)
            err = np.abs(np.vstack([gap - np.maximum(p["gap_q1"], floor), p["gap_q3"] - gap]))
            style = {"color": color_of(colors, planner), "marker": "o", "capsize": 2}
            row[0].errorbar(p["cpu_s"], gap, yerr=err, label=planner, **style)
            if (p["nfev"] > 0).all():
                row[1].errorbar(p["nfev"], gap, yerr=err, label=planner, **style)
        for ax, what in zip(
            row, ("CPU seconds per plan (process clock)", "evaluations"), strict=True
        ):
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())  # no crowded 2x10^2, 3x10^2 labels
            ax.set_xlabel(what)
            ax.set_ylabel("gap to L* (%), median")
            ax.set_title(scene, fontsize=9)
            ax.grid(True, which="both", alpha=0.2)
        row[0].legend(fontsize=7)
    fig.tight_layout()
    return fig
