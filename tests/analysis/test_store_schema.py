"""A store is data for writers too: its schema must be exactly ours before anything is read
or written (no trigger, view, index or table of its own), every statement is bounded, a
history beyond the store's limits is refused, a full disk says so, and a complete store on
read-only media can still be read and studied."""

from __future__ import annotations

import _thread
import hashlib
import shutil
import signal
import sqlite3
import subprocess
import threading
import time
from contextlib import closing
from pathlib import Path

import numpy as np
import pytest

from analysis.cli import main
from analysis.harness import (
    Store,
    _store_connect,
    _store_values,
    load_study,
    read_claims,
    read_history,
    read_runs,
    run_study,
)
from analysis.harness._store_errors import reading
from analysis.harness._store_schema import open_read
from planners import InputError

STUDY = """
name = "schema"
seed = 3
runs = {runs}
[[problems]]
function = "sphere"
dim = 2
[[solvers]]
name = "vpso"
particles = 4
iterations = 5
"""


def _study_file(folder: Path, runs: int) -> Path:
    path = folder / f"s{runs}.toml"
    path.write_text(STUDY.format(runs=runs))
    return path


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    """A store of one cell, 2 runs (the studies below append runs 2 and 3)."""
    folder = tmp_path_factory.mktemp("schema")
    db = folder / "s.db"
    run_study(load_study(_study_file(folder, 2)), db, workers=1, progress=False)
    return db


def _copy(base: Path, tmp_path: Path, *sql: str) -> Path:
    db = tmp_path / "crafted.db"
    shutil.copy(base, db)
    with closing(sqlite3.connect(db)) as con, con:
        for statement in sql:
            con.execute(statement)
    return db


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _study(db: Path, tmp_path: Path, runs: int = 4) -> int:
    argv = ["study", str(_study_file(tmp_path, runs)), "--db", str(db), "--quiet"]
    return main([*argv, "--workers", "1"])


# ------------------------------------------------------------------ the issue's triggers
TRIGGERS = (
    "CREATE TRIGGER t AFTER INSERT ON runs BEGIN "
    "UPDATE runs SET fun = fun * 0.5 WHERE id = NEW.id; END",
    "CREATE TRIGGER h AFTER INSERT ON history BEGIN "
    "UPDATE history SET best = best * 0.5 WHERE run_id = NEW.run_id; END",
)


def test_the_issues_triggers_are_refused_by_study_and_table(base, tmp_path, capsys):
    # Issue 29, group 1: a study appended 8 runs through the store's own triggers.
    db = _copy(base, tmp_path, *TRIGGERS)
    before = _digest(db)
    assert _study(db, tmp_path) == 2
    line = _one_line(capsys)
    assert f"--db {db}: not a readable study store (a trigger 't' on table 'runs'" in line
    assert _digest(db) == before  # nothing appended, not even switched to WAL
    assert main(["table", "--db", str(db)]) == 2
    assert "a trigger 't' on table 'runs', which swarmpath never creates" in _one_line(capsys)


def test_the_untouched_store_takes_the_same_study(base, tmp_path, capsys):
    db = _copy(base, tmp_path)
    assert _study(db, tmp_path) == 0
    runs = read_runs(db)
    assert sorted(runs["run"]) == [0, 1, 2, 3]
    # The triggers would have halved fun: the stored value is the problem's at x.
    assert np.allclose(runs["fun"], [float(np.sum(x * x)) for x in runs["x"]], rtol=1e-12)
    capsys.readouterr()


def test_a_trigger_added_after_the_check_still_never_runs(base, tmp_path):
    # Defence in depth: the authorizer denies what a trigger would do, so an INSERT that
    # would fire one fails to compile and nothing of it runs.
    db = _copy(base, tmp_path)
    with Store(db) as store:
        with closing(sqlite3.connect(db)) as con, con:
            con.execute(TRIGGERS[0])
        record = {"problem": "sphere-2d", "solver": "vpso", "run": 9, "seed": 1}
        record |= {"status": "ok", "fun": 1.0, "nfev": 1}
        with pytest.raises(InputError, match="refused: a statement would have run SQL the st"):
            store.write([record])
    with closing(sqlite3.connect(db)) as con:
        assert con.execute("SELECT count(*) FROM runs WHERE run = 9").fetchone() == (0,)


# ------------------------------------------------------------------ endless views
ENDLESS = "WITH RECURSIVE n(i) AS (SELECT 0 UNION ALL SELECT i + 1 FROM n) SELECT {cols} FROM n"
COLUMNS = {
    "runs": "i AS id, 'p' AS problem, 's' AS solver, i AS run, '1' AS seed, 'ok' AS status",
    "cells": "'p' AS problem, 's' AS solver, 'h' AS hash, 'k' AS kind, '{}' AS config",
    "history": "i AS run_id, i AS point, i AS nfev, 1.0 AS best",
}


class Hang(Exception):
    """Raised by the deadline below: the command did not return."""


def _run_with_deadline(argv: list[str], seconds: float = 60.0) -> int:
    """``main(argv)``; a generous deadline (SIGALRM, in this main thread) only catches a
    hang, it measures nothing."""

    def hang(signum, frame):
        raise Hang(f"{argv[0]} still running after {seconds} s")

    old = signal.signal(signal.SIGALRM, hang)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        return main(argv)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@pytest.mark.parametrize("table", sorted(COLUMNS))
def test_an_endless_view_in_place_of_a_table_is_refused_at_once(base, tmp_path, capsys, table):
    # Issue 29, group 2: table and study hung on such a view (still running after 120 s).
    db = _copy(
        base,
        tmp_path,
        "DROP VIEW history_rows",
        "DROP VIEW metric_rows",
        f"DROP TABLE {table}",
        f"CREATE VIEW {table} AS " + ENDLESS.format(cols=COLUMNS[table]),
    )
    needle = f"not a readable study store (a view '{table}', which swarmpath never creates"
    for argv in (["table", "--db", str(db)], _study_argv(db, tmp_path)):
        cpu = time.process_time()
        assert _run_with_deadline(argv) == 2, argv
        assert time.process_time() - cpu < 10, "CPU time: the view was read"
        assert needle in _one_line(capsys)


def _study_argv(db: Path, tmp_path: Path) -> list[str]:
    return ["study", str(_study_file(tmp_path, 4)), "--db", str(db), "--quiet", "--workers", "1"]


# ------------------------------------------------------------------ every foreign entry
@pytest.mark.parametrize(
    ("sql", "needle"),
    [
        ("CREATE TRIGGER d BEFORE DELETE ON runs BEGIN SELECT 1; END", "a trigger 'd'"),
        ("CREATE TRIGGER m AFTER UPDATE ON meta BEGIN SELECT 1; END", "a trigger 'm'"),
        ("CREATE INDEX i ON runs (abs(fun))", "an index 'i' on table 'runs'"),
        ("CREATE INDEX j ON history (nfev)", "an index 'j' on table 'history'"),
        ("CREATE VIEW v AS SELECT * FROM runs", "a view 'v'"),
        ("CREATE TABLE extra (a)", "a table 'extra'"),
        ("CREATE VIRTUAL TABLE r USING rtree(id, a, b)", "a virtual table 'r'"),
        ("ALTER TABLE runs ADD COLUMN z DEFAULT 0", "table 'runs' is not the one"),
        ("DROP VIEW metric_rows", None),  # a view we create may be missing
    ],
)
def test_each_foreign_entry_is_refused_by_readers_and_the_writer(base, tmp_path, sql, needle):
    try:
        db = _copy(base, tmp_path, sql)
    except sqlite3.OperationalError as exc:  # an SQLite built without R*Tree
        pytest.skip(str(exc))
    if needle is None:
        assert len(read_runs(db)) == 2
        return
    before = _digest(db)
    for reader in (read_runs, read_history, read_claims, Store):
        with pytest.raises(InputError, match="not a readable study store") as err:
            reader(db)
        assert needle in str(err.value), str(err.value)
        assert "\n" not in str(err.value) and str(db) in str(err.value)
    assert _digest(db) == before


def test_a_view_with_other_sql_is_refused(base, tmp_path):
    db = _copy(
        base,
        tmp_path,
        "DROP VIEW history_rows",
        "CREATE VIEW history_rows AS SELECT 1 / 0",
    )
    with pytest.raises(InputError, match="view 'history_rows' is not the one swarmpath creates"):
        read_runs(db)


def test_sqlite_statistics_and_whitespace_are_not_foreign(base, tmp_path):
    # ANALYZE writes sqlite_stat1 (data for SQLite's planner, not SQL); a dump and reload
    # by the sqlite3 shell keeps our SQL as written.
    db = _copy(base, tmp_path, "ANALYZE")
    assert len(read_runs(db)) == 2
    with Store(db):
        pass
    reloaded = tmp_path / "reloaded.db"
    with closing(sqlite3.connect(base)) as con, closing(sqlite3.connect(reloaded)) as new:
        new.executescript("\n".join(con.iterdump()))
    assert read_runs(reloaded)[["run", "fun"]].equals(read_runs(base)[["run", "fun"]])


def test_a_store_of_an_older_writer_without_the_claims_tables_reads_and_grows(
    base, tmp_path, capsys
):
    db = _copy(base, tmp_path, "DROP TABLE claims", "DROP TABLE claim_amendments")
    assert read_claims(db) == {}
    assert main(["table", "--db", str(db), "--format", "csv"]) == 0
    assert capsys.readouterr().out.count("\nsphere-2d,vpso,2,") == 1
    assert _study(db, tmp_path) == 0  # the writer adds the tables it lacks
    assert sorted(read_runs(db)["run"]) == [0, 1, 2, 3]
    assert set(read_claims(db)) == {"schema"}
    capsys.readouterr()


def test_a_missing_table_is_named(base, tmp_path):
    db = _copy(base, tmp_path, "DROP TABLE tracking")
    with pytest.raises(InputError, match="not a readable study store .it has no table tracking"):
        read_runs(db)


# ------------------------------------------------------------------ bounded statements
_ENDLESS = "SELECT count(*) FROM " + ", ".join(f"history h{i}" for i in range(8))


def test_a_statement_over_the_bound_is_one_line(base, tmp_path, monkeypatch):
    monkeypatch.setattr(_store_connect, "MAX_STATEMENT_CPU_S", 0.2)
    db = _copy(base, tmp_path)
    cpu = time.process_time()
    with pytest.raises(InputError) as err:
        with reading(open_read, db) as con:
            con.execute(_ENDLESS).fetchone()  # some 10**11 rows: hours without the bound
    spent = time.process_time() - cpu
    assert f"--db {db}: refused: a statement on this store ran over 0.2 s of CPU" in str(err.value)
    assert 0.2 <= spent < 5, spent  # CPU time (of this process), not wall time


def test_the_bound_that_stopped_a_statement_is_marked_in_its_thread_only():
    # a thread that never ran a statement reads no mark (the class default), and taking
    # the mark clears it
    _store_connect._tripped.bound = 0.2
    seen: list = []
    other = threading.Thread(target=lambda: seen.append(_store_connect.take_tripped()))
    other.start()
    other.join()
    assert seen == [None]
    assert _store_connect.take_tripped() == 0.2 and _store_connect.take_tripped() is None


def test_ctrl_c_inside_a_long_statement_is_a_keyboard_interrupt(base, tmp_path):
    # sqlite3 swallows an exception raised in the progress handler; the reader raises
    # Ctrl-C again instead of calling it a damaged store.
    db = _copy(base, tmp_path)
    timer = threading.Timer(0.3, _thread.interrupt_main)
    with pytest.raises(KeyboardInterrupt):
        with reading(open_read, db) as con:
            timer.start()
            con.execute(_ENDLESS).fetchone()
    timer.cancel()


def test_the_bound_is_far_above_a_large_legitimate_store(tmp_path):
    # 200,000 history rows (a fifth of the million measured in the commit message): the
    # checks and the reads take a small part of the bound of CPU time per statement.
    db = _big_store(tmp_path, runs=2000, points=100)
    cpu = time.process_time()
    assert len(read_history(db)) == 200_000
    assert time.process_time() - cpu < _store_connect.MAX_STATEMENT_CPU_S / 4


def _big_store(tmp_path: Path, runs: int, points: int) -> Path:
    db = tmp_path / "big.db"
    run_study(load_study(_study_file(tmp_path, 1)), db, workers=1, progress=False)
    with closing(sqlite3.connect(db)) as con, con:
        con.execute("DELETE FROM history")
        con.execute(
            "INSERT INTO runs (problem, solver, run, seed, status, fun, nfev) "
            f"WITH RECURSIVE n(i) AS (SELECT 1 UNION ALL SELECT i + 1 FROM n WHERE i + 1 < {runs}) "
            f"SELECT problem, solver, i, seed, status, fun, {points * 10} FROM n, runs"
        )
        con.execute(f"UPDATE runs SET nfev = {points * 10}")
        con.execute(
            "INSERT INTO history WITH RECURSIVE p(j) AS (SELECT 0 UNION ALL SELECT j + 1 "
            f"FROM p WHERE j + 1 < {points}) SELECT id, j, (j + 1) * 10, 1.0 / (j + 1) "
            "FROM runs, p"
        )
    return db


# ------------------------------------------------------------------ history limits
def _record(run: int, nfev: list[int], total: int | None = None) -> dict:
    return {
        "problem": "sphere-2d",
        "solver": "vpso",
        "run": run,
        "seed": 7,
        "status": "ok",
        "fun": 0.5,
        "nfev": nfev[-1] if total is None and nfev else total,
        "history_nfev": np.asarray(nfev),
        "history_best": np.linspace(1.0, 0.5, len(nfev)),
    }


@pytest.mark.parametrize(
    ("nfev", "total", "needle"),
    [
        (list(range(_store_values.MAX_HISTORY_ROWS + 1)), None, "1,000,001 history rows"),
        ([0, 5, 3], None, "non-decreasing from 0"),
        ([-1, 5], None, "non-decreasing from 0"),
        ([4, 8], 6, "reaches nfev = 8, beyond the run's nfev = 6"),
    ],
)
def test_a_history_beyond_the_limits_is_refused_on_write(base, tmp_path, nfev, total, needle):
    db = _copy(base, tmp_path)
    with Store(db) as store:
        good = _record(5, [1, 2, 3])
        with pytest.raises(InputError, match=needle) as err:
            store.write([good, _record(6, nfev, total)])
        assert "run 6 of ('sphere-2d', 'vpso')" in str(err.value)
        assert store.write([good]) == 1  # the store still takes good runs
    assert sorted(read_runs(db)["run"]) == [0, 1, 5]  # nothing of the refused batch


@pytest.mark.parametrize(
    ("sql", "needle"),
    [
        (None, "rows, more than the store's limit of 2"),
        ("UPDATE history SET point = point + 100 WHERE run_id = 1", "points must be 0 to"),
        (
            "UPDATE history SET nfev = (SELECT nfev FROM runs WHERE id = 1) - nfev "
            "WHERE run_id = 1",
            "nfev must be non-decreasing",
        ),
        ("UPDATE history SET nfev = nfev + 1 WHERE run_id = 1", "beyond the run's nfev"),
        ("UPDATE history SET run_id = 99 WHERE run_id = 1", "run_id=99 (no such run)"),
    ],
)
def test_a_history_beyond_the_limits_is_refused_on_read(base, tmp_path, monkeypatch, sql, needle):
    if sql is None:
        monkeypatch.setattr(_store_values, "MAX_HISTORY_ROWS", 2)
    db = _copy(base, tmp_path, *([sql] if sql else []))
    with pytest.raises(InputError, match="table history, run_id=") as err:
        read_history(db)
    line = str(err.value)
    assert str(db) in line and needle in line, line
    if "no such run" not in needle:
        assert "run_id=1 (run 0 of ('sphere-2d', 'vpso'))" in line, line


# ------------------------------------------------------------------ full and read-only disks
@pytest.fixture
def tmpfs(tmp_path):
    """A mount point for a small tmpfs (needs root; skipped otherwise), unmounted after."""
    point = tmp_path / "mnt"
    point.mkdir()

    def mount(size: int) -> Path:
        argv = ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(point)]
        if subprocess.run(argv, capture_output=True).returncode != 0:
            pytest.skip("cannot mount a tmpfs here (not root)")
        mounted.append(point)
        return point

    mounted: list[Path] = []
    yield mount
    for p in mounted:
        subprocess.run(["umount", "-l", str(p)], capture_output=True)


def test_a_full_disk_is_called_a_full_disk(base, tmp_path, tmpfs, capsys):
    folder = tmpfs(base.stat().st_size + 48 * 1024)
    db = folder / "s.db"
    shutil.copy(base, db)
    assert _study(db, tmp_path, runs=3000) == 2
    line = _one_line(capsys)
    assert f"--db {db}: the disk is full (no room left in {folder})" in line, line
    assert "not a readable" not in line


def _full(db: Path) -> sqlite3.OperationalError:
    """The error SQLite reports when a store cannot grow (``max_page_count`` reached: the
    same SQLITE_FULL as a full disk, without a tmpfs)."""
    with closing(sqlite3.connect(db)) as con:
        con.execute("CREATE TABLE t (x)")
        con.execute(f"PRAGMA max_page_count = {con.execute('PRAGMA page_count').fetchone()[0]}")
        with pytest.raises(sqlite3.OperationalError) as err:
            con.execute("INSERT INTO t VALUES (?)", (b"x" * 100_000,))
    return err.value


def test_the_disk_full_message_without_a_tmpfs(tmp_path):
    from analysis.harness import damaged

    err = damaged(tmp_path / "s.db", _full(tmp_path / "full.db"))
    assert f"the disk is full (no room left in {tmp_path.resolve()})" in str(err)


def test_the_sqlite_code_decides_not_the_text(tmp_path):
    import pandas as pd

    from analysis.harness import damaged
    from analysis.harness._store_errors import sqlite_code

    assert sqlite_code(_full(tmp_path / "full.db")) == sqlite3.SQLITE_FULL == 13
    # pandas wraps sqlite3's error; the code is read from the one it wraps
    with closing(sqlite3.connect(":memory:")) as con:
        con.set_progress_handler(lambda: 1, 1)
        with pytest.raises(pd.errors.DatabaseError) as wrapped:
            pd.read_sql_query("SELECT 1", con)
    assert sqlite_code(wrapped.value) == sqlite3.SQLITE_INTERRUPT == 9
    # a writer holds the file: BUSY (an extended code would be masked to it)
    db = tmp_path / "busy.db"
    with closing(sqlite3.connect(db, isolation_level=None)) as holder:
        holder.execute("BEGIN EXCLUSIVE")
        with closing(sqlite3.connect(db, timeout=0)) as other:
            with pytest.raises(sqlite3.OperationalError) as busy:
                other.execute("SELECT 1 FROM sqlite_master").fetchone()
    assert sqlite_code(busy.value) == sqlite3.SQLITE_BUSY == 5
    # sqlite3's own errors carry no code, nor one made by hand: its words decide nothing
    con = sqlite3.connect(":memory:")
    con.close()
    with pytest.raises(sqlite3.ProgrammingError) as closed:
        con.execute("SELECT 1")
    assert sqlite_code(closed.value) is None and sqlite_code(ValueError("locked")) is None
    made = sqlite3.OperationalError("database or disk is full")
    assert sqlite_code(made) is None
    line = str(damaged(tmp_path / "s.db", made))
    assert line.endswith("s.db: not a readable study store (database or disk is full)"), line


def test_a_complete_store_on_read_only_media_is_read_and_studied(base, tmp_path, tmpfs, capsys):
    folder = tmpfs(4 * 1024 * 1024)
    db = folder / "s.db"
    shutil.copy(base, db)
    if subprocess.run(["mount", "-o", "remount,ro", str(folder)]).returncode != 0:
        pytest.skip("cannot remount read-only")
    assert main(["table", "--db", str(db), "--format", "csv"]) == 0
    assert capsys.readouterr().out.count("\nsphere-2d,vpso,2,") == 1
    assert _study(db, tmp_path, runs=2) == 0
    assert "0 runs done, 2 already stored" in capsys.readouterr().out
    assert _study(db, tmp_path, runs=3) == 2
    line = _one_line(capsys)
    assert f"--db {db}: the store is read-only, and 1 runs of this study are left" in line
    assert sorted(p.name for p in folder.iterdir()) == ["s.db"]  # no journal, no WAL
