"""Figures cost what the picture costs, not what the data holds (group 4): long histories
and huge evaluation counts are drawn in CPU time within a small factor of a small store's.

The bound compares CPU times (process clock) measured in the same test process, so a busy
machine does not fail it; only a cost that grows with the data does.
"""

from __future__ import annotations

import sqlite3
import time
from contextlib import closing

import numpy as np
import pytest

#: Allowed CPU time of a crafted store's plot: this factor times the small store's, plus
#: a second for the larger tables read.
FACTOR, SLACK_S = 3.0, 1.0


def _history(con: sqlite3.Connection, run_id: int, nfev: np.ndarray, best: np.ndarray) -> None:
    """Replace run ``run_id``'s history, and make the run agree with it (nfev, fun)."""
    con.execute("DELETE FROM history WHERE run_id = ?", (run_id,))
    con.executemany(
        "INSERT INTO history VALUES (?, ?, ?, ?)",
        [(run_id, i, int(a), float(b)) for i, (a, b) in enumerate(zip(nfev, best, strict=True))],
    )
    con.execute(
        "UPDATE runs SET nfev = ?, fun = ? WHERE id = ?", (int(nfev[-1]), float(best[-1]), run_id)
    )


def _long(n: int, step: int = 1, seed: int = 0):
    """``n`` improvements, ``step`` evaluations apart, of a decreasing best."""
    rng = np.random.default_rng(seed)
    nfev = np.arange(1, n + 1) * step
    best = 100.0 * np.exp(-np.cumsum(rng.uniform(0.0, 2e-3, n)))
    return nfev, best


def _many_rows(con):
    _history(con, 1, *_long(9_000, step=3))


def _million_nfev(con):
    _history(con, 1, np.array([1, 1_000_000]), np.array([50.0, 1.0]))


def _every_run_long(con):
    for rid in (1, 2):
        _history(con, rid, *_long(3_000, step=7, seed=rid))


def _huge_steps(con):
    nfev, best = _long(2_000, step=499)
    _history(con, 2, nfev, best)


CRAFTS = {
    "9000-rows": _many_rows,
    "one-row-at-1e6": _million_nfev,
    "every-run-3000-rows": _every_run_long,
    "2000-rows-to-1e6": _huge_steps,
}


def _plot_cpu(cli, db, out) -> tuple[int, float]:
    t0 = time.process_time()
    status = cli(["plot", "--db", str(db), "--out", str(out)])
    return status, time.process_time() - t0


@pytest.fixture(scope="module")
def small_cpu(base_store, tmp_path_factory) -> float:
    """CPU seconds of the small store's plot (after one plot that warms the caches)."""
    from analysis.cli import main

    out = tmp_path_factory.mktemp("small")
    main(["plot", "--db", str(base_store), "--out", str(out / "warm")])
    t0 = time.process_time()
    assert main(["plot", "--db", str(base_store), "--out", str(out / "figs")]) == 0
    return time.process_time() - t0


@pytest.mark.parametrize("craft", CRAFTS, ids=str)
def test_figure_cost(craft, base_store, small_cpu, tmp_path, cli, bounded, capsys):
    """The crafted store is drawn (same figures as the small one) at a bounded cost."""
    db = tmp_path / "long.db"
    db.write_bytes(base_store.read_bytes())
    with closing(sqlite3.connect(db)) as con, con:
        CRAFTS[craft](con)
    status, cpu = bounded(lambda: _plot_cpu(cli, db, tmp_path / "figs"))
    err = capsys.readouterr().err
    assert status == 0, err
    assert sorted(p.name for p in (tmp_path / "figs").iterdir())
    assert cpu <= FACTOR * small_cpu + SLACK_S, f"{cpu:.2f} CPU-s against {small_cpu:.2f}"
