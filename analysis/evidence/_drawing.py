"""Drawing primitives the figures share: a new Axes, a legend outside the data, one colour
per solver, values for a log axis, an ECDF step line and its axes. No figure of a study is
made here; :mod:`._plots`, :mod:`._ranking`, :mod:`._runtime` and :mod:`._pathplots` draw
with these."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib import rcParams
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.legend import Legend
from matplotlib.textpath import text_to_path
from matplotlib.transforms import ScaledTranslation

from planners.validation import InputError

from ._thinning import column_points

__all__ = ["new_axes", "outside_legend", "ecdf_step", "ecdf_axes", "solver_colors"]
__all__ += ["color_of", "log_values", "gap_values", "LOG_SPAN"]

#: A figure draws on a log axis when its positive values span more than this factor.
LOG_SPAN = 100.0

#: Solver colours: matplotlib's ``tab10``, then ``tab20``'s light shades for more solvers.
_PALETTE = (
    [f"tab:{c}" for c in "blue orange green red purple brown pink gray olive cyan".split()]
    + ["#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2"]
    + ["#c7c7c7", "#dbdb8d", "#9edae5"]
)


#: The toolkit's own solver labels keep one colour in every figure of every call (the
#: report's sections draw different sets of solvers); a label with a boundary-mode suffix
#: (``vpso-reflect``) takes its solver's colour.
KNOWN_COLORS = {
    "pso": "tab:blue",
    "vpso": "tab:orange",
    "pso-matched": "tab:green",
    "vpso+ipopt": "tab:red",
    "graph+ipopt": "tab:purple",
    "bitstar-0.1s": "tab:brown",
    "bitstar-1s": "tab:pink",
    "cmaes": "tab:gray",
    "de": "tab:olive",
    "random-search": "tab:cyan",
}
_MODES = ("-reflect", "-absorb", "-clip")


def _known(name: str) -> str | None:
    for mode in _MODES:
        if name.endswith(mode) and name[: -len(mode)] in KNOWN_COLORS:
            return KNOWN_COLORS[name[: -len(mode)]]
    return KNOWN_COLORS.get(name)


def solver_colors(solvers: Iterable[Any]) -> dict[str, str]:
    """One colour per solver label: the toolkit's own labels (:data:`KNOWN_COLORS`) keep
    theirs; the others, sorted, take the palette's colours those leave free, in order
    (repeating after 20).

    Every figure of one ``plot`` or report call takes the mapping made once from all the
    solvers that call shows, so a solver keeps its colour across the convergence plots,
    the ECDFs, the box plots and the path maps, whichever solvers one figure leaves out.

    >>> solver_colors(["vpso", "pso", "vpso", "mine"])
    {'mine': 'tab:green', 'pso': 'tab:blue', 'vpso': 'tab:orange'}
    """
    names = sorted({str(s) for s in solvers})
    out = {name: c for name in names if (c := _known(name)) is not None}
    free = [c for c in _PALETTE if c not in set(out.values())] or list(_PALETTE)
    others = [name for name in names if name not in out]
    out |= {name: free[k % len(free)] for k, name in enumerate(others)}
    return {name: out[name] for name in names}


def color_of(colors: Mapping[str, str] | None, solver: Any) -> str | None:
    """The colour of ``solver`` in ``colors`` (None: matplotlib's next colour)."""
    return None if colors is None else colors.get(str(solver))


def log_values(values: np.ndarray, span: float = LOG_SPAN) -> tuple[bool, float | None]:
    """Whether ``values`` belong on a log axis, and where its zeros are drawn.

    Log when the finite values are all >= 0 and the positive ones span more than ``span``
    (max / min; 0: any positive values). Zeros beside them (an optimum reached exactly)
    are then drawn a decade below the smallest positive value, the returned floor (None
    when there are no zeros or the axis is linear). Negative values: linear.

    >>> log_values(np.array([2.5e-29, 3.6e-3, 0.0]))
    (True, 1e-30)
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    positive = v[v > 0]
    if not positive.size or (v < 0).any() or not positive.max() > span * positive.min():
        return False, None
    if (v == 0).any():
        return True, float(10.0 ** (np.floor(np.log10(positive.min())) - 1))
    return True, None


def gap_values(
    values: list[np.ndarray], f_opt: float | None, floor: float | None
) -> tuple[list[np.ndarray], bool, str]:
    """What a convergence plot draws of best-so-far ``values`` (one array per solver):
    the values, whether on a log axis, and the y label saying how zeros were drawn.

    Without ``f_opt``: the raw values, on a log axis if all positive. With it: the gaps
    ``values - f_opt`` (those below 0, rounding at the optimum, taken as 0) to their real
    size on a log axis, zeros a decade below the smallest positive gap; with ``floor``,
    gaps clipped at it instead. The y label says where zeros or clipped gaps are drawn.
    """
    finite = np.concatenate([np.zeros(0), *(v[np.isfinite(v)] for v in values)])
    if f_opt is None:
        return values, bool(finite.size and finite.min() > 0), "best so far"
    gaps = [np.maximum(v - f_opt, 0.0) for v in values]
    finite = np.maximum(finite - f_opt, 0.0)
    if floor is not None:
        note = f" (below {floor:.0e} drawn at it)" if (finite < floor).any() else ""
        return [np.maximum(g, floor) for g in gaps], True, "best - f*" + note
    log, zero = log_values(finite, span=0.0)
    if zero is None:
        return gaps, log, "best - f*"
    return [np.where(g <= 0, zero, g) for g in gaps], True, f"best - f* (0 drawn at {zero:.0e})"


def new_axes(ax: Axes | None) -> Axes:
    """``ax``, or the Axes of a new 6 x 4 inch constrained-layout Figure (no pyplot)."""
    return Figure(figsize=(6.0, 4.0), layout="constrained").subplots() if ax is None else ax


def _points(size: Any) -> float:
    return FontProperties(size=size).get_size_in_points()


def _xaxis_depth(ax: Axes) -> float:
    """Points from the bottom of ``ax`` to below its x tick labels and x label (0 when
    the axis is not drawn), from the style in effect; log-axis labels (``10^k``) are
    allowed for by a taller line."""
    if not ax.axison or not ax.xaxis.get_visible():
        return 0.0
    depth = rcParams["xtick.major.size"] + rcParams["xtick.major.pad"]
    depth += 1.4 * _points(rcParams["xtick.labelsize"])
    if ax.get_xlabel():
        depth += ax.xaxis.labelpad + 1.2 * ax.xaxis.label.get_size()
    return depth + 2.0


def outside_legend(
    ax: Axes,
    where: str = "right",
    handles: Sequence[Any] | None = None,
    labels: Sequence[str] | None = None,
    **kwargs: Any,
) -> Legend | None:
    """Draw the legend of ``ax`` outside the axes, so that it never covers data.

    Parameters
    ----------
    ax : Axes
        Whose labelled artists (or ``handles``/``labels``) to list.
    where : {"right", "below"}
        ``"right"``: one column next to the top right corner. ``"below"``: centred under
        the x axis and its label, in as many columns as fit the width of the axes (for
        maps, whose canvas has the map's shape).
    handles, labels : sequence, optional
        Entries to show instead of those of ``ax.get_legend_handles_labels()``.
    **kwargs
        Passed on to :meth:`matplotlib.axes.Axes.legend` (e.g. ``fontsize``).

    Returns
    -------
    Legend or None
        None when nothing is labelled (no legend is drawn).

    Notes
    -----
    The figure's layout must make room for the legend: the figures made here use
    ``layout="constrained"``, which does; on other figures save with
    ``bbox_inches="tight"``.
    """
    if where not in ("right", "below"):
        raise InputError(f"outside_legend: where must be 'right' or 'below', got {where!r}")
    if handles is None or labels is None:
        handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    if where == "right":
        place = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0}
        return ax.legend(handles, labels, **(place | kwargs))
    shift = ScaledTranslation(0.0, -_xaxis_depth(ax) / 72.0, ax.figure.dpi_scale_trans)
    place = {
        "loc": "upper center",
        "bbox_to_anchor": (0.5, 0.0),
        "bbox_transform": ax.transAxes + shift,
        "borderaxespad": 0.0,
        "ncols": _columns(ax, [str(label) for label in labels], kwargs.get("fontsize")),
    }
    return ax.legend(handles, labels, **(place | kwargs))


def _columns(ax: Axes, labels: list[str], fontsize: Any) -> int:
    """The most legend columns (filled column by column, as matplotlib does) whose total
    width fits the width of the figure's grid cell of ``ax``."""
    size = FontProperties(size=fontsize if fontsize is not None else rcParams["legend.fontsize"])
    em = size.get_size_in_points() / 72.0
    widths = [
        max(text_to_path.get_text_width_height_descent(s, size, ismath=False)[0] for s in lines)
        / 72.0
        for lines in (label.split("\n") for label in labels)
    ]
    handle = (rcParams["legend.handlelength"] + rcParams["legend.handletextpad"]) * em
    fixed = 2 * rcParams["legend.borderpad"] * em
    figure_width = ax.figure.bbox.width / ax.figure.dpi
    spec = ax.get_subplotspec()
    if spec is None:
        room = ax.bbox.width / ax.figure.dpi
    else:
        room = figure_width * len(spec.colspan) / spec.get_gridspec().ncols - 0.3
    best = 1
    for ncols in range(2, len(labels) + 1):
        rows, large = divmod(len(labels), ncols)  # as Legend splits them
        ends = np.cumsum([rows + 1] * large + [rows] * (ncols - large))
        columns = np.split(np.asarray(widths), ends[:-1])
        total = fixed + sum(handle + c.max() for c in columns)
        total += (ncols - 1) * rcParams["legend.columnspacing"] * em
        if 1.05 * total + 0.1 <= room:  # drawn text runs a few per cent wider
            best = ncols
    return best


def ecdf_step(
    ax: Axes, evals: np.ndarray, start: float, budget: float, label: str, color: Any = None
) -> None:
    """Draw one ECDF: the share of ``evals`` (evaluations to reach a target; ``inf`` for
    never) at or below each evaluation count, as a step line from ``start`` to ``budget``,
    in ``color`` (None: the next colour of the axes); beyond what a log axis can show,
    only the points its pixel columns need (:func:`~._thinning.column_points`)."""
    evals = np.asarray(evals, dtype=float)
    reached = np.sort(evals[np.isfinite(evals)])
    share = np.arange(1, reached.size + 1) / max(evals.size, 1)
    xs = np.concatenate([[start], reached, [budget]])
    ys = np.concatenate([[0.0], share, share[-1:] if share.size else [0.0]])
    keep = column_points(xs, ys, lo=start, hi=budget, log=True)  # what the picture shows
    ax.step(xs[keep], ys[keep], where="post", label=label, color=color)


def ecdf_axes(ax: Axes, ylabel: str, title: str) -> Axes:
    """Finish an ECDF figure: log evaluations (they span decades), shares in [0, 1],
    labels, legend outside."""
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("function evaluations")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    outside_legend(ax, "right")
    return ax
