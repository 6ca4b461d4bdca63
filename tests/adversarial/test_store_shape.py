"""A store's shape is ours: views, virtual tables and indexes a store brings along are
refused before they can run, and no query on a store hangs (group 2)."""

from __future__ import annotations

import pytest

#: An endless row source: read whole, it never ends.
ENDLESS = "WITH RECURSIVE n(i) AS (SELECT 0 UNION ALL SELECT i + 1 FROM n)"

REPLACED = ["runs", "cells", "history", "metrics", "meta", "tracking", "claims"]


def _endless_view(table: str) -> str:
    """``table`` renamed away and an endless view of its rows in its place."""
    return (
        f"ALTER TABLE {table} RENAME TO {table}_kept; "
        f"CREATE VIEW {table} AS {ENDLESS} SELECT t.* FROM {table}_kept t, n;"
    )


def _plain_view(table: str) -> str:
    """``table`` replaced by a view of the same rows (harmless rows, foreign SQL)."""
    return (
        f"ALTER TABLE {table} RENAME TO {table}_kept; "
        f"CREATE VIEW {table} AS SELECT * FROM {table}_kept;"
    )


SHAPES = {
    **{f"endless-view-{t}": _endless_view(t) for t in REPLACED},
    **{f"plain-view-{t}": _plain_view(t) for t in REPLACED},
    "endless-history_rows": (
        "DROP VIEW history_rows; CREATE VIEW history_rows AS "
        f"{ENDLESS} SELECT r.problem, r.solver, r.run, n.i AS point, n.i AS nfev, "
        "0.0 AS best FROM runs r, n;"
    ),
    "endless-metric_rows": (
        "DROP VIEW metric_rows; CREATE VIEW metric_rows AS "
        f"{ENDLESS} SELECT r.problem, r.solver, r.run, 'm' AS name, n.i AS value FROM runs r, n;"
    ),
    "extra-endless-view": f"CREATE VIEW extra AS {ENDLESS} SELECT i FROM n;",
    "fts5-table": "CREATE VIRTUAL TABLE notes USING fts5(body);",
    "rtree-table": "CREATE VIRTUAL TABLE boxes USING rtree(id, x0, x1);",
    "expression-index": "CREATE INDEX planted ON runs (abs(fun) * 2);",
    "partial-index": "CREATE INDEX planted ON history (nfev) WHERE best < 0;",
    "stat1-with-a-default": (
        "ANALYZE; PRAGMA writable_schema=ON; UPDATE sqlite_master SET sql = "
        "'CREATE TABLE sqlite_stat1(tbl,idx,stat DEFAULT (zeroblob(1000000000)))' "
        "WHERE name = 'sqlite_stat1'; PRAGMA writable_schema=OFF;"
    ),
    "runs-without-rowid-twin": (
        "ALTER TABLE runs RENAME TO runs_kept; CREATE TABLE runs AS SELECT * FROM runs_kept;"
    ),
}


#: Values beyond the store's limits, that readers refuse (a writer appends its own cells).
VALUES = {
    "solver-name-of-100000-characters": (
        "UPDATE runs SET solver = hex(zeroblob(50000)); "
        "UPDATE cells SET solver = hex(zeroblob(50000));"
    ),
}


@pytest.mark.parametrize("shape", {**SHAPES, **VALUES}, ids=str)
@pytest.mark.parametrize("command", ["table", "export", "plot"])
def test_shape_reader(shape, command, crafted, tmp_path, cli, bounded, refused):
    """Readers refuse a store of a foreign shape with one line, never hang."""
    db = crafted({**SHAPES, **VALUES}[shape])
    argv = [command, "--db", str(db)]
    if command == "export":
        argv += ["--format", "csv", "--out", str(tmp_path / "out.csv")]
    if command == "plot":
        argv += ["--out", str(tmp_path / "figs")]
    line = refused(bounded(lambda: cli(argv)))
    assert str(db) in line


@pytest.mark.parametrize("shape", SHAPES, ids=str)
def test_shape_study(shape, crafted, append_study, cli, bounded, refused, digest):
    """``study`` refuses to append to such a store, leaving it unchanged."""
    db = crafted(SHAPES[shape])
    before = digest(db)
    argv = ["study", str(append_study), "--db", str(db), "--workers", "1", "--quiet"]
    line = refused(bounded(lambda: cli(argv)))
    assert str(db) in line and digest(db) == before


@pytest.mark.parametrize("command", ["table", "export"])
def test_locked_store(command, base_store, tmp_path, cli, bounded, refused, monkeypatch):
    """A store another process holds locked (``BEGIN EXCLUSIVE``) is refused with one line
    saying so, after a bounded wait, and never read past its lock."""
    import shutil
    import sqlite3

    from analysis.harness import _store_schema

    monkeypatch.setattr(_store_schema, "READ_LOCK_WAIT_S", 0.5)
    db = tmp_path / "locked.db"
    shutil.copy(base_store, db)
    holder = sqlite3.connect(db, isolation_level=None)
    try:
        holder.execute("BEGIN EXCLUSIVE")
        argv = [command, "--db", str(db)]
        if command == "export":
            argv += ["--format", "csv", "--out", str(tmp_path / "out.csv")]
        assert "locked" in refused(bounded(lambda: cli(argv), timeout=60))
    finally:
        holder.close()
