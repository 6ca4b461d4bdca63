"""Figures cost what their picture holds, not what their data holds (issue 29, group 4):
the reduction of a curve to the points its pixel columns show is exact at that
resolution, and ``plot`` of a store with a history of 9,000 rows, 200,000 rows or one
point at 10^6 evaluations costs about what the small store costs (CPU time, measured
in the same test; never a wall time)."""

from __future__ import annotations

import shutil
import sqlite3
import time
import warnings
from contextlib import closing

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from matplotlib.figure import Figure

import analysis.evidence  # noqa: F401  (imported before measuring, not by the first plot)
from analysis.cli import main
from analysis.evidence._thinning import COLUMNS, best_so_far, column_points, row_quantiles
from analysis.harness import read_history, read_runs

STUDY = """
name = "small"
seed = 1
runs = 6
max_nfev = 2000

[[problems]]
function = "sphere"
dim = 5
instance = 1

[[solvers]]
name = "pso"
[[solvers]]
name = "vpso"
"""


def _columns_of(x: np.ndarray, lo: float, hi: float, columns: int) -> np.ndarray:
    """A slow reference: each point's pixel column on a linear axis."""
    return np.array([min(int((v - lo) / (hi - lo) * columns), columns - 1) for v in x])


def _by_column(x, y, columns):
    """Per column: (first y, last y, min y, max y) of the points in it."""
    col = _columns_of(x, x.min(), x.max(), columns)
    return {c: (y[col == c][0], y[col == c][-1], y[col == c].min(), y[col == c].max())
            for c in np.unique(col)}  # fmt: skip


def test_a_small_curve_is_kept_whole():
    x = np.linspace(0, 1, 4 * 8)
    np.testing.assert_array_equal(column_points(x, np.sin(x), columns=8), np.arange(x.size))


def test_a_constant_run_keeps_its_ends_per_column():
    x = np.arange(1000.0)
    np.testing.assert_array_equal(column_points(x, np.zeros(1000), columns=2), [0, 499, 500, 999])


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.integers(0, 50), min_size=1, max_size=400),
    st.integers(1, 20),
    st.integers(0, 2**32 - 1),
)
def test_each_column_keeps_its_first_last_lowest_and_highest_point(steps, columns, seed):
    x = np.cumsum(steps).astype(float)  # non-decreasing, with repeated values
    if x.size <= 4 * columns or x[-1] == x[0]:
        return
    y = np.random.default_rng(seed).normal(size=x.size)
    keep = column_points(x, y, columns=columns)
    assert (np.diff(keep) > 0).all()
    assert _by_column(x[keep], y[keep], columns) == _by_column(x, y, columns)


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 40), st.integers(0, 2**32 - 1))
def test_a_step_function_has_the_same_value_at_the_end_of_every_column(columns, seed):
    rng = np.random.default_rng(seed)
    x = np.sort(rng.integers(0, 10_000, 5000)).astype(float)
    y = np.minimum.accumulate(rng.exponential(size=x.size))  # a best-so-far
    keep = column_points(x, y, columns=columns)
    assert keep.size <= 4 * columns
    # The value a column ends with (it starts with the previous column's); within the
    # column both curves fall from one to the other.
    edges = np.linspace(x[0], x[-1], columns + 1)
    ends = np.append(np.nextafter(edges[1:-1], -np.inf), x[-1])
    full = y[np.searchsorted(x, ends, side="right") - 1]
    reduced = y[keep][np.searchsorted(x[keep], ends, side="right") - 1]
    np.testing.assert_array_equal(reduced, full)


def test_log_columns_split_decades_evenly():
    x = np.geomspace(1.0, 1e6, 6001)  # 1000 points per decade
    keep = column_points(x, columns=6, log=True)
    assert keep.size == 12  # first and last of each decade
    np.testing.assert_allclose(x[keep][::2], [1, 10, 100, 1e3, 1e4, 1e5], rtol=1e-2)


def _history(rng, runs: int, points: int) -> pd.DataFrame:
    rows = []
    for run in range(runs):
        nfev = np.unique(rng.integers(1, 100_000, points))
        best = np.minimum.accumulate(rng.exponential(size=nfev.size) * 1e3)
        rows.append(pd.DataFrame({"run": run, "nfev": nfev, "best": best}))
    return pd.concat(rows, ignore_index=True)


def _reference(hist: pd.DataFrame) -> pd.DataFrame:
    """The former kernel, unreduced: every run on the union of the runs' points."""
    wide = hist.pivot_table(index="nfev", columns="run", values="best", aggfunc="min")
    return wide.sort_index().ffill()


def test_best_so_far_is_the_unreduced_pivot_for_small_histories():
    hist = _history(np.random.default_rng(1), runs=5, points=200)
    lo, hi = hist["nfev"].min(), hist["nfev"].max()
    got = best_so_far(hist, "nfev", lo, hi)
    ref = _reference(hist)
    np.testing.assert_array_equal(got.index.to_numpy(float), ref.index.to_numpy(float))
    np.testing.assert_array_equal(got.to_numpy(float), ref.to_numpy(float))


def test_best_so_far_median_has_the_same_span_in_every_column():
    hist = _history(np.random.default_rng(2), runs=9, points=8000)
    lo, hi = float(hist["nfev"].min()), float(hist["nfev"].max())
    got, ref = best_so_far(hist, "nfev", lo, hi), _reference(hist)
    assert len(got) <= 2 * COLUMNS + 2 * 9 < len(ref)  # two a column, two a run
    med = {k: np.nanmedian(w.to_numpy(float), axis=1) for k, w in (("got", got), ("ref", ref))}
    x = {"got": got.index.to_numpy(float), "ref": ref.index.to_numpy(float)}
    spans = {}
    for k in med:
        col = _columns_of(x[k], lo, hi, COLUMNS)
        spans[k] = {c: (med[k][col == c].min(), med[k][col == c].max()) for c in np.unique(col)}
    assert spans["got"] == spans["ref"]


def _cpu_plot(db, out) -> float:
    start = time.process_time()
    assert main(["plot", "--db", str(db), "--out", str(out)]) == 0
    return time.process_time() - start


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    """The small store (12 runs), and copies with 9,000 and 200,000 history rows added to
    one run, and with one history row at 10^6 evaluations."""
    where = tmp_path_factory.mktemp("plot-cost")
    (where / "small.toml").write_text(STUDY)
    small = where / "small.db"
    argv = ["study", str(where / "small.toml"), "--db", str(small), "--workers", "1"]
    assert main([*argv, "--quiet"]) == 0
    out = {"small": small}
    for name, rows, step in (("9000", 9000, 1), ("200000", 200_000, 1), ("1e6", 1, 998_000)):
        db = out[name] = where / f"{name}.db"
        shutil.copy(small, db)
        with closing(sqlite3.connect(db)) as con, con:
            p, f, b = con.execute(
                "SELECT max(point), max(nfev), min(best) FROM history WHERE run_id = 1"
            ).fetchone()
            con.executemany(
                "INSERT INTO history (run_id, point, nfev, best) VALUES (1, ?, ?, ?)",
                [(p + 1 + k, f + step * (k + 1), b * (1 - 0.5 * (k + 1) / rows))
                 for k in range(rows)],
            )  # fmt: skip
            # the run agrees with its history (the store refuses one beyond its nfev)
            con.execute(
                "UPDATE runs SET nfev = (SELECT max(nfev) FROM history WHERE run_id = 1), "
                "fun = (SELECT min(best) FROM history WHERE run_id = 1) WHERE id = 1"
            )
    return out


def test_plot_cost_is_bounded_by_the_picture(stores, tmp_path, capsys):
    warm = Figure(layout="constrained")  # fonts and imports, once, before measuring
    warm.subplots().plot([1, 2], [1, 2], label="x")
    warm.legend()
    warm.savefig(tmp_path / "warm.png")
    small = _cpu_plot(stores["small"], tmp_path / "small")
    for name in ("9000", "200000", "1e6"):
        start = time.process_time()  # reading (and checking) the rows costs what they are
        read_runs(stores[name]), read_history(stores[name])
        read = time.process_time() - start
        cost = _cpu_plot(stores[name], tmp_path / name)
        # before: 7 x at 200,000 rows
        assert cost < 3.0 * small + 0.5 + read, (name, cost, small, read)
    capsys.readouterr()


def test_figures_draw_at_most_what_their_columns_show():
    from analysis.evidence import convergence_plot
    from analysis.evidence._drawing import ecdf_step, new_axes

    rng = np.random.default_rng(3)
    hist = _history(rng, runs=3, points=60_000).assign(problem="p", solver="s", iteration=0)
    start = time.process_time()
    ax = convergence_plot(hist, "p")
    (line,) = ax.lines
    assert line.get_xdata().size <= 2 * COLUMNS + 2 * 3 < hist["nfev"].nunique()
    final = np.median(hist.groupby("run")["best"].min())
    assert np.min(line.get_ydata()) == pytest.approx(final)  # the final median is drawn
    evals = np.where(rng.random(100_000) < 0.75, 10 ** rng.uniform(0, 6, 100_000), np.inf)
    ax = new_axes(None)
    ecdf_step(ax, evals, 1.0, 1e6, "s")
    (step,) = ax.lines
    assert step.get_xdata().size <= 4 * COLUMNS
    assert step.get_ydata()[-1] == pytest.approx(np.isfinite(evals).mean())
    assert time.process_time() - start < 20.0  # only catches a blow-up


def test_ecdf_plot_is_the_former_rows_by_targets_table():
    from analysis.evidence import ecdf_plot
    from analysis.evidence._drawing import ecdf_step, new_axes

    rng = np.random.default_rng(4)
    hist = pd.concat(
        [_history(rng, runs=4, points=300).assign(solver=s) for s in ("b", "a")]
    ).assign(problem="p", iteration=0)
    hist.loc[hist.sample(50, random_state=1).index, "best"] = np.nan
    targets = np.geomspace(hist["best"].max(), hist["best"].min(), 40)
    ax = ecdf_plot(hist, "p", targets)
    nfev, best = hist["nfev"].to_numpy(float), hist["best"].to_numpy(float)
    hit = np.where(best[:, None] <= targets[None, :], nfev[:, None], np.inf)  # the former
    first = pd.DataFrame(hit).groupby([hist["solver"].to_numpy(), hist["run"].to_numpy()]).min()
    ref = new_axes(None)
    for solver in ("b", "a"):
        evals = first.loc[solver].to_numpy().ravel()
        ecdf_step(ref, evals, max(nfev.min(), 1.0), nfev.max(), solver)
    assert [ln.get_label() for ln in ax.lines] == ["b", "a"]
    for got, want in zip(ax.lines, ref.lines, strict=True):
        np.testing.assert_array_equal(got.get_xdata(), want.get_xdata())
        np.testing.assert_array_equal(got.get_ydata(), want.get_ydata())


@settings(max_examples=200)
@given(
    data=hnp.arrays(
        float,
        hnp.array_shapes(min_dims=2, max_dims=2, max_side=12),
        elements=st.one_of(st.floats(-1e6, 1e6), st.just(np.nan)),
    ),
    qs=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=4),
)
def test_row_quantiles_are_numpys_nanquantile(data, qs):
    """The vectorised quantiles of the convergence band equal numpy's (bit for bit with the
    numpy this was written against; to 1e-12 here, as another numpy may round otherwise)."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows
        expected = np.nanquantile(data, qs, axis=1)
    np.testing.assert_allclose(row_quantiles(data, qs), expected, rtol=1e-12, atol=1e-12)
