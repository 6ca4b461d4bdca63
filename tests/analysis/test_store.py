"""The study store as a unit: growing by cells, locking, reading back types, many stores."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.harness import Store, load_study, read_cells, read_history, read_runs, run_study
from planners import InputError, make_solver
from scenarios import benchmark

BASE = """
name = "grow"
seed = 5
runs = {runs}
[[problems]]
function = "sphere"
dim = 3
{more_problems}
[[solvers]]
name = "pso"
particles = 6
iterations = 15
{more_solvers}
"""
VPSO = '[[solvers]]\nname = "vpso"\nparticles = 6\niterations = 15\n'
RASTRIGIN = '[[problems]]\nfunction = "rastrigin"\ndim = 2\n'


def _write(tmp_path: Path, name: str, runs=3, problems="", solvers="") -> Path:
    path = tmp_path / name
    path.write_text(BASE.format(runs=runs, more_problems=problems, more_solvers=solvers))
    return path


def _study(tmp_path, name, **kw):
    return load_study(_write(tmp_path, name, **kw))


def test_store_grows_by_cells_and_runs(tmp_path):
    db = tmp_path / "g.db"
    first = run_study(_study(tmp_path, "a.toml"), db, workers=1, progress=False)
    assert (first.ran, first.new_cells) == (3, 1)
    # A new solver, a new problem, more runs: only what is new is computed.
    bigger = _study(tmp_path, "b.toml", runs=4, problems=RASTRIGIN, solvers=VPSO)
    out = run_study(bigger, db, workers=1, progress=False)
    assert out.new_cells == 3 and out.skipped == 3 and out.ran == 4 * 4 - 3
    runs = read_runs(db)
    assert len(runs) == 16 and not runs.duplicated(["problem", "solver", "run"]).any()
    # The same runs computed in one go are identical (seeds depend on the run key only).
    whole = tmp_path / "w.db"
    run_study(bigger, whole, workers=1, progress=False)
    cols = ["problem", "solver", "run", "seed", "fun", "nfev"]
    key = ["problem", "solver", "run"]
    a = runs[cols].sort_values(key).reset_index(drop=True)
    b = read_runs(whole)[cols].sort_values(key).reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)


def test_changed_cell_is_refused_naming_it(tmp_path):
    db = tmp_path / "g.db"
    run_study(_study(tmp_path, "a.toml"), db, workers=1, progress=False)
    changed = _write(tmp_path, "c.toml").read_text().replace("iterations = 15", "iterations = 16")
    (tmp_path / "c.toml").write_text(changed)
    with pytest.raises(InputError, match=r"cell \(problem 'sphere-3d', solver 'pso'\)"):
        run_study(load_study(tmp_path / "c.toml"), db, workers=1, progress=False)


def test_second_writer_is_refused_and_no_wal_files_remain(tmp_path):
    db = tmp_path / "l.db"
    with Store(db):
        with pytest.raises(InputError, match="another swarmpath study is writing"):
            Store(db)
        assert Path(f"{db}-wal").exists()
    assert not Path(f"{db}-wal").exists() and not Path(f"{db}-shm").exists()
    with Store(db):  # free again
        pass


def test_read_back_types(tmp_path):
    db = tmp_path / "t.db"
    run_study(_study(tmp_path, "a.toml"), db, workers=1, progress=False)
    runs = read_runs(db)
    assert runs["success"].dtype == bool
    assert isinstance(runs["x"][0], np.ndarray) and runs["x"][0].shape == (3,)
    assert isinstance(runs["extra"][0], dict)
    assert runs["initial"][0].shape == (6, 3) and runs["initial"][1] is None  # run 0 only
    assert runs["error"].dtype == float
    np.testing.assert_allclose(runs["error"], runs["fun"] - runs["f_opt"])
    hist = read_history(db)
    h0 = hist[(hist["run"] == 0)]
    # Stored at the improvements only (plus first and last): the same step function.
    direct = make_solver("pso", particles=6, iterations=15).solve(
        benchmark("sphere", 3), rng=int(runs["seed"][0])
    )
    nfev, best = direct.history_nfev, direct.history
    keep = np.r_[True, best[1:-1] < best[:-2], True]
    assert list(h0["nfev"]) == list(nfev[keep]) and list(h0["best"]) == list(best[keep])
    cells = read_cells(db)
    assert cells["config"][0]["solver"]["params"]["particles"] == 6
    # Plain SQL reads the same history without swarmpath.
    with sqlite3.connect(db) as con:
        rows = con.execute(
            "SELECT nfev FROM history_rows WHERE problem = 'sphere-3d' AND run = 0 ORDER BY point"
        ).fetchall()
    assert [r[0] for r in rows] == list(h0["nfev"])


def test_scenario_metrics_are_typed(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(
        'name = "p"\nseed = 1\nruns = 2\n[[problems]]\nscenario = "single-disk"\n'
        '[[solvers]]\nname = "vpso"\nparticles = 8\niterations = 10\n'
    )
    db = tmp_path / "p.db"
    run_study(load_study(path), db, workers=1, progress=False)
    runs = read_runs(db)
    assert str(runs["feasible"].dtype) == "boolean"
    assert runs["length"].dtype == float and (runs["length"] > 0).all()


def test_many_stores_merge_and_conflicts_are_refused(tmp_path):
    a, b = tmp_path / "a.db", tmp_path / "b.db"
    run_study(_study(tmp_path, "a.toml"), a, workers=1, progress=False)
    run_study(_study(tmp_path, "b.toml", solvers=VPSO), b, workers=1, progress=False)
    both = read_runs([a, b])
    assert len(both) == 3 + 3  # pso runs held by both stores are kept once
    assert set(both["solver"]) == {"pso", "vpso"}
    # A conflicting duplicate: the same key, another value.
    with sqlite3.connect(b) as con:
        con.execute("UPDATE runs SET fun = fun + 1 WHERE solver = 'pso' AND run = 0")
    with pytest.raises(InputError, match="run 0 of \\('sphere-3d', 'pso'\\) differs"):
        read_runs([a, b])


def test_stale_rows_are_found_and_recomputed(tmp_path):
    db = tmp_path / "s.db"
    cfg = _study(tmp_path, "a.toml")
    run_study(cfg, db, workers=1, progress=False)
    with sqlite3.connect(db) as con:
        con.execute("UPDATE runs SET code = 'old-code' WHERE run = 1")
    plain = run_study(cfg, db, workers=1, progress=False)
    assert plain.ran == 0 and plain.stale == 0  # not asked to look
    out = run_study(cfg, db, workers=1, progress=False, recompute_stale=True)
    assert out.stale == 1 and out.ran == 1
    assert "old-code" not in set(read_runs(db)["code"])


def test_foreign_and_old_files_are_refused_untouched(tmp_path):
    other = tmp_path / "o.db"
    with sqlite3.connect(other) as con:
        con.execute("CREATE TABLE people (name TEXT)")
    with pytest.raises(InputError, match="not a swarmpath study store"):
        Store(other)
    with sqlite3.connect(other) as con:
        assert {r[0] for r in con.execute("SELECT name FROM sqlite_master")} == {"people"}
    with pytest.raises(InputError, match="not a swarmpath study store"):
        read_runs(other)


def test_a_closed_store_closes_again_and_a_refused_one_holds_nothing(tmp_path):
    db = tmp_path / "c.db"
    store = Store(db)
    store.close()
    store.close()  # nothing left to release: a no-op, not an error
    (tmp_path / "d").mkdir()
    with pytest.raises(InputError, match="is a directory"):
        Store(tmp_path / "d")  # refused before the lock: no file opened, none to close
    with Store(db), pytest.raises(InputError, match="another swarmpath study is writing"):
        Store(db)  # refused at the lock: its connection was never made, the lock is held
    with Store(db):  # and released by the first store on leaving
        pass
