"""Tests of analysis.evidence._plots: drawn data checked against hand-computed curves."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from analysis.evidence import (  # noqa: E402
    box_plot,
    convergence_plot,
    default_targets,
    ecdf_plot,
    save_figures,
)
from planners.validation import InputError  # noqa: E402

COLUMNS = ["problem", "solver", "run", "iteration", "nfev", "best"]


def hist_rows(problem, solver, run, nfev, best):
    return [
        (problem, solver, run, it + 1, n, b)
        for it, (n, b) in enumerate(zip(nfev, best, strict=True))
    ]


@pytest.fixture
def history():
    rows = hist_rows("f", "PSO", 0, [10, 20, 30], [4.0, 2.0, 1.0])
    rows += hist_rows("f", "PSO", 1, [15, 30], [2.0, 1.0])  # another grid: ffill needed
    rows += hist_rows("f", "VPSO", 0, [10, 20, 30], [1.0, 0.1, 0.0])  # hits f* = 0
    rows += hist_rows("f", "VPSO", 1, [10, 20, 30], [2.0, 0.2, 0.01])
    rows += hist_rows("g b/c", "PSO", 0, [10, 20], [-1.0, -2.0])  # negative values
    return pd.DataFrame(rows, columns=COLUMNS)


@pytest.fixture
def runs(history):
    final = history.groupby(["problem", "solver", "run"], sort=False)["best"].min()
    runs = final.rename("fun").reset_index()
    runs["status"] = "ok"
    runs["f_opt"] = np.where(runs["problem"] == "f", 0.0, np.nan)
    return runs


def test_convergence_plot_median_of_best_so_far(history):
    ax = convergence_plot(history, "f", f_opt=0.0, floor=1e-6)
    assert isinstance(ax, Axes) and isinstance(ax.figure, Figure)
    assert [ln.get_label() for ln in ax.lines] == ["PSO", "VPSO"]
    pso, vpso = ax.lines
    # PSO on the union grid 10, 15, 20, 30: run 0 is 4, 4, 2, 1; run 1 is -, 2, 2, 1.
    np.testing.assert_allclose(pso.get_xdata(), [10, 15, 20, 30])
    np.testing.assert_allclose(pso.get_ydata(), [4.0, 3.0, 2.0, 1.0])
    # VPSO: median of (1, 2), (0.1, 0.2), (floor, 0.01); the exact hit is clipped.
    np.testing.assert_allclose(vpso.get_ydata(), [1.5, 0.15, (1e-6 + 0.01) / 2])
    assert ax.get_yscale() == "log"
    assert len(ax.collections) == 2  # one IQR band per solver


def test_convergence_plot_by_iteration_into_given_axes(history):
    fig = Figure()
    ax = fig.subplots()
    out = convergence_plot(history, "f", ax, x="iteration", band=False)
    assert out is ax and len(ax.lines) == 2 and not ax.collections
    np.testing.assert_allclose(ax.lines[0].get_xdata(), [1, 2, 3])
    # Without f_opt the raw values include 0.0, so the axis falls back to linear.
    assert ax.get_yscale() == "linear"


def test_convergence_plot_negative_values_linear(history):
    ax = convergence_plot(history, "g b/c")
    assert ax.get_yscale() == "linear" and len(ax.lines) == 1
    with pytest.raises(InputError, match="no data for problem 'h'"):
        convergence_plot(history, "h")
    with pytest.raises(InputError, match="x must be"):
        convergence_plot(history, "f", x="time")


def test_ecdf_plot_shares(history):
    ax = ecdf_plot(history, "f", [1.5, 0.05])
    assert ax.get_xscale() == "log" and len(ax.lines) == 2
    pso, vpso = ax.lines
    # PSO: target 1.5 reached at 30 by both runs, 0.05 never: 2 of 4 pairs.
    np.testing.assert_allclose(pso.get_xdata(), [10, 30, 30, 30])
    np.testing.assert_allclose(pso.get_ydata(), [0, 0.25, 0.5, 0.5])
    # VPSO: 1.5 at 10 (run 0) and 20 (run 1); 0.05 at 30 (run 0) and 30 (run 1).
    np.testing.assert_allclose(vpso.get_xdata(), [10, 10, 20, 30, 30, 30])
    np.testing.assert_allclose(vpso.get_ydata(), [0, 0.25, 0.5, 0.75, 1.0, 1.0])
    for line in ax.lines:
        assert (np.diff(line.get_ydata()) >= 0).all()
    with pytest.raises(InputError, match="targets"):
        ecdf_plot(history, "f", [])


def test_ecdf_plot_nothing_reached(history):
    ax = ecdf_plot(history, "f", [-1.0])
    assert all((np.asarray(ln.get_ydata()) == 0).all() for ln in ax.lines)


def test_box_plot(runs):
    ax = box_plot(runs, "f")
    assert [t.get_text() for t in ax.get_xticklabels()] == ["PSO", "VPSO"]
    assert ax.get_ylabel() == "f (final best value)"
    # Final values: PSO 1, 1 and VPSO 0, 0.01; the VPSO median 0.005 is drawn.
    drawn = np.concatenate([np.asarray(ln.get_ydata(), float) for ln in ax.lines])
    assert np.isclose(drawn, 0.005).any()
    assert drawn.min() == 0.0 and drawn.max() == 1.0
    with pytest.raises(InputError, match="no column 'length'"):
        box_plot(runs, "f", "length")


def test_default_targets(runs, history):
    # Known f* = 0: 21 precisions from the median first best (4, 2, 1, 2 -> 2) down to 1e-8.
    t = default_targets(runs, history, "f")
    np.testing.assert_allclose(t, np.geomspace(2.0, 1e-8, 21))
    np.testing.assert_allclose(default_targets(runs, history, "f", [1.0, 0.1]), [1.0, 0.1])
    t = default_targets(runs, history, "g b/c")
    np.testing.assert_allclose(t, np.full(21, -2.0))  # one run: quantiles of its final value
    np.testing.assert_allclose(default_targets(runs, history, "g b/c", [0.5]), [0.5])


def test_save_figures(runs, history, tmp_path):
    paths = save_figures(runs, history, tmp_path / "figs")
    names = sorted(p.name for p in paths)
    assert names == sorted(
        f"{kind}_{slug}.png" for kind in ("convergence", "ecdf", "box") for slug in ("f", "g_b_c")
    )
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("budget", [2_000, 20_000, 1_500_000])
def test_convergence_plot_evaluation_ticks_need_no_factor(budget):
    """Large evaluation counts read as 20k, 1.5M: no offset factor at the axis end (it
    collided with the axis label of a narrow panel), tick labels apart and off the label."""
    nfev = np.linspace(budget / 100, budget, 100)
    rows = hist_rows("f", "PSO", 0, nfev, 1.0 / nfev)
    fig = matplotlib.pyplot.figure(figsize=(2.4, 2.0))
    ax = convergence_plot(pd.DataFrame(rows, columns=COLUMNS), "f", f_opt=0.0, ax=fig.add_subplot())
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    assert ax.xaxis.get_offset_text().get_text() == ""
    lo, hi = ax.get_xlim()
    shown = [t for t, v in zip(ax.get_xticklabels(), ax.get_xticks(), strict=True) if lo <= v <= hi]
    texts = [t.get_text() for t in shown]
    assert all(len(t) <= 5 for t in texts), texts
    boxes = [t.get_window_extent(renderer) for t in shown]
    assert not any(a.overlaps(b) for a, b in zip(boxes[:-1], boxes[1:], strict=True)), texts
    label = ax.xaxis.label.get_window_extent(renderer)
    assert not any(b.overlaps(label) for b in boxes)
    matplotlib.pyplot.close(fig)
