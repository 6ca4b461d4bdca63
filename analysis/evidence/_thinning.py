"""Curves reduced to what their picture shows, so a figure costs what the picture holds,
not what the data holds (a history of 9,000 points, or one reaching 10^6 evaluations).

A line drawn across ``columns`` pixel columns shows, in each column, where it enters and
leaves it and the span of its values there. :func:`column_points` keeps exactly those
points: the first and the last of every column and, given values, the lowest and the
highest (M4 downsampling). Of a monotone step function, such as a best-so-far history or
an ECDF, it keeps the first and last point of each column, at which the reduced and the
full curve have the same value; in between both stay within the same span. A curve of at
most ``4 * columns`` points is kept whole, so small figures are drawn exactly as before.
:func:`best_so_far` evaluates the runs of a convergence figure at those points only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

__all__ = ["COLUMNS", "column_points", "best_so_far", "row_quantiles"]

#: Pixel columns a reduced curve keeps points for: four times as many as the widest figure
#: here has (6 inches at 300 dpi is 1800), so that antialiased lines render as before.
COLUMNS = 8192


def _columns(x: np.ndarray, lo: float, hi: float, columns: int, log: bool) -> np.ndarray:
    """The column (0 to ``columns - 1``) of each of ``x`` on an axis from ``lo`` to ``hi``,
    linear or logarithmic; values outside fall in the first or last column."""
    if log:
        tiny = np.finfo(float).tiny
        x, lo, hi = np.log10(np.maximum(x, tiny)), np.log10(max(lo, tiny)), np.log10(max(hi, tiny))
    if not hi > lo:
        return np.zeros(x.shape, dtype=np.int64)
    scaled = np.nan_to_num((x - lo) / (hi - lo) * columns, nan=0.0, posinf=columns, neginf=0.0)
    return np.clip(scaled, 0, columns - 1).astype(np.int64)


def column_points(
    x: np.ndarray,
    y: np.ndarray | None = None,
    *,
    lo: float | None = None,
    hi: float | None = None,
    columns: int = COLUMNS,
    log: bool = False,
) -> np.ndarray:
    """Indices of the points of a curve that its picture needs, in their order.

    Parameters
    ----------
    x : array of shape (n,)
        Horizontal positions, in drawing order.
    y : array of shape (n,), optional
        Values; the lowest and highest point of each column are kept too (NaN counts as
        highest). Without them only the first and last point of each column are kept
        (the points at which to evaluate a monotone curve).
    lo, hi : float, optional
        The axis range; by default that of ``x``.
    columns : int
        Pixel columns across the range.
    log : bool
        Whether the x axis is logarithmic.

    Returns
    -------
    ndarray of int
        Sorted indices into ``x``: all of them when ``n <= 4 * columns``.

    >>> column_points(np.arange(10.0), columns=2)
    array([0, 1, 2, 3, 4, 5, 6, 7, 8, 9])
    >>> column_points(np.arange(10.0), np.zeros(10), columns=1)
    array([0, 9])
    """
    x = np.asarray(x, dtype=float).ravel()
    n = x.size
    if n <= 4 * columns:
        return np.arange(n)
    lo = float(np.nanmin(x)) if lo is None else float(lo)
    hi = float(np.nanmax(x)) if hi is None else float(hi)
    col = _columns(x, lo, hi, columns, log)
    index = np.arange(n)
    order = np.lexsort((index, col))  # by column, then drawing order
    ends = _group_ends(col[order])
    keep = [order[ends[:-1]], order[ends[1:] - 1]]  # first and last of each column
    if y is not None:
        values = np.asarray(y, dtype=float).ravel()
        order = np.lexsort((index, values, col))  # by column, then value
        keep += [order[ends[:-1]], order[ends[1:] - 1]]  # lowest and highest
    return np.unique(np.concatenate(keep))


def _group_ends(sorted_keys: np.ndarray) -> np.ndarray:
    """Where each run of equal keys starts, and the total length at the end."""
    change = np.flatnonzero(sorted_keys[1:] != sorted_keys[:-1]) + 1
    return np.concatenate([[0], change, [sorted_keys.size]])


def best_so_far(hist: pd.DataFrame, x: str, lo: float, hi: float) -> pd.DataFrame:
    """Best-so-far of every run at the points its picture needs (rows: x, columns: run).

    A run's value at ``x`` is its lowest recorded best at the last of its ``x`` values at
    or before ``x``; it is NaN before the run's first record and keeps its final best
    after its last one (the run stopped). The points are the union of the runs' ``x``
    values; beyond what an axis from ``lo`` to ``hi`` can show, only the first and last of
    each pixel column (:func:`column_points`), and where a run begins and the point
    before: between those, the median and quartiles of the runs' best-so-far never rise,
    so they stay within the column's span, and the cost is bounded by the picture and
    the number of runs, not by the length of the histories.
    """
    rows = hist.dropna(subset=["best"]).groupby(["run", x], sort=True)["best"].min()
    at = np.unique(rows.index.get_level_values(x).to_numpy(float))
    # Where a run begins, the median of the runs begun may rise: keep that point and the
    # one before it, so that between kept points the set of runs is fixed.
    begins = np.searchsorted(at, rows.groupby(level="run").head(1).index.get_level_values(x))
    keep = np.r_[column_points(at, lo=lo, hi=hi), begins, np.maximum(begins - 1, 0)]
    at = at[np.unique(keep)]
    wide = {}
    for run, best in rows.groupby(level="run", sort=True):
        xs = best.index.get_level_values(x).to_numpy(float)
        i = np.searchsorted(xs, at, side="right") - 1
        wide[run] = np.where(i >= 0, best.to_numpy(float)[np.maximum(i, 0)], np.nan)
    return pd.DataFrame(wide, index=pd.Index(at, name=x))


def row_quantiles(values: np.ndarray, qs: Sequence[float]) -> np.ndarray:
    """``np.nanquantile(values, qs, axis=1)`` (linear interpolation, NaNs left out), for a
    2-D array, without numpy's Python loop over the rows (``apply_along_axis``, which
    made the quantiles of a long convergence curve cost more than drawing it).

    Returns an array ``(len(qs), rows)``; a row of NaNs only gives NaN.
    """
    a = np.sort(np.asarray(values, dtype=float), axis=1)  # NaNs last
    n = np.sum(~np.isnan(a), axis=1)
    rows = np.arange(a.shape[0])
    out = np.full((len(qs), a.shape[0]), np.nan)
    has = n > 0
    for i, q in enumerate(qs):
        at = q * (np.maximum(n, 1) - 1)  # numpy's "linear" virtual index
        below = np.floor(at).astype(int)
        above = np.minimum(below + 1, np.maximum(n, 1) - 1)
        t = at - below
        lo, hi = a[rows, below], a[rows, above]
        diff = hi - lo
        # numpy's _lerp: from the nearer end, so that t = 1 gives hi exactly
        value = np.where(t >= 0.5, hi - diff * (1 - t), lo + diff * t)
        out[i, has] = value[has]
    return out
