"""The store's schema, and the check that a file holds exactly it before anything else is
read or written: every entry of ``sqlite_master`` (tables, indexes, views, triggers) must
be one :data:`SCHEMA_SQL` creates, with the same SQL (docs/security.md, "A store is data").
"""

from __future__ import annotations

import functools
import sqlite3
from contextlib import closing
from pathlib import Path
from typing import Any

from planners.validation import InputError, shown

from ._claims_record import CLAIMS_SQL
from ._store_connect import BoundedConnection, connect
from ._store_errors import damaged, sqlite_code

__all__ = ["SCHEMA", "SCHEMA_SQL", "check_store", "connect_read", "open_read"]

SCHEMA = "swarmpath-store-2"

SCHEMA_SQL = (
    """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS cells (
    problem TEXT NOT NULL, solver TEXT NOT NULL, hash TEXT NOT NULL, kind TEXT NOT NULL,
    config TEXT NOT NULL, metrics TEXT NOT NULL, PRIMARY KEY (problem, solver)
);
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY,
    problem TEXT NOT NULL, solver TEXT NOT NULL, run INTEGER NOT NULL, seed TEXT NOT NULL,
    status TEXT NOT NULL, fun REAL, f_opt REAL, nfev INTEGER, nit INTEGER, budget INTEGER,
    wall_time_s REAL, success INTEGER, message TEXT, x TEXT, extra TEXT, initial TEXT,
    code TEXT, UNIQUE (problem, solver, run)
);
CREATE TABLE IF NOT EXISTS metrics (
    run_id INTEGER NOT NULL, name TEXT NOT NULL, value REAL, PRIMARY KEY (run_id, name)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS history (
    run_id INTEGER NOT NULL, point INTEGER NOT NULL, nfev INTEGER NOT NULL, best REAL,
    PRIMARY KEY (run_id, point)
) WITHOUT ROWID;
CREATE VIEW IF NOT EXISTS history_rows AS
    SELECT r.problem, r.solver, r.run, h.point, h.nfev, h.best
    FROM history h JOIN runs r ON r.id = h.run_id;
CREATE VIEW IF NOT EXISTS metric_rows AS
    SELECT r.problem, r.solver, r.run, m.name, m.value
    FROM metrics m JOIN runs r ON r.id = m.run_id;
CREATE TABLE IF NOT EXISTS tracking (
    problem TEXT NOT NULL, solver TEXT NOT NULL, run INTEGER NOT NULL, spawn INTEGER NOT NULL,
    row TEXT NOT NULL, PRIMARY KEY (problem, solver, run, spawn)
);
"""
    + CLAIMS_SQL
)

#: Entries a store may lack: tables added after format 2 began (the writer adds them,
#: a reader reads them as empty) and the views (conveniences for other tools: we never
#: read them).
_OPTIONAL_TABLES = {"claims", "claim_amendments"}

#: SQLite's own statistics (``ANALYZE``): data for its query planner, never SQL, and
#: only with the SQL SQLite itself gives them (a forged one could hold a default or be a
#: virtual table).
_SQLITE_OWN = {
    ("table", "sqlite_stat1"): "CREATE TABLE sqlite_stat1(tbl,idx,stat)",
    ("table", "sqlite_stat4"): "CREATE TABLE sqlite_stat4(tbl,idx,neq,nlt,ndlt,sample)",
}

Entries = dict[tuple[str, str], tuple[str, str | None]]


def _entries(con: sqlite3.Connection) -> Entries:
    """``(type, name) -> (table, SQL with its whitespace collapsed)`` of ``sqlite_master``."""
    rows = con.execute("SELECT type, name, tbl_name, sql FROM sqlite_master")
    return {(t, n): (tbl, sql and " ".join(sql.split())) for t, n, tbl, sql in rows}


@functools.cache
def _ours() -> Entries:
    """The entries :data:`SCHEMA_SQL` creates in an empty database."""
    with closing(sqlite3.connect(":memory:")) as mem:
        mem.executescript(SCHEMA_SQL)
        return _entries(mem)


def _what(kind: str, name: str, table: str, sql: str | None) -> str:
    if kind == "table" and (sql or "").upper().startswith("CREATE VIRTUAL"):
        kind = "virtual table"
    on = f" on table {shown(table)}" if kind in ("index", "trigger") else ""
    article = "an" if kind[0] in "aeiou" else "a"
    return f"{article} {kind} {shown(name)}{on}"


def _check_schema(entries: Entries, path: Any) -> None:
    """Refuse an entry we do not create, or create with other SQL, and a missing table."""
    ours = _ours()
    for key, (table, sql) in entries.items():
        if key in _SQLITE_OWN and sql == _SQLITE_OWN[key] and table == key[1]:
            continue
        mine = ours.get(key)
        if mine is None:
            what = _what(*key, table, sql)
            raise InputError(
                f"--db {path}: not a readable study store ({what}, which swarmpath never "
                "creates: a store's own SQL never runs)"
            )
        if mine != (table, sql):
            raise InputError(
                f"--db {path}: not a readable study store ({key[0]} {shown(key[1])} is not "
                "the one swarmpath creates: its SQL differs, and a store's own SQL never runs)"
            )
    for (kind, name), (table, _) in ours.items():
        if (kind, name) not in entries and kind != "view" and table not in _OPTIONAL_TABLES:
            raise InputError(f"--db {path}: not a readable study store (it has no {kind} {name})")


def check_store(con: sqlite3.Connection, path: Any) -> set[str]:
    """Refuse an SQLite file that is not a swarmpath store of this format, or whose schema
    is not exactly ours, before anything else is read or written (one line).

    Returns
    -------
    set of str
        The optional tables the store lacks (a reader reads them as empty).
    """
    entries = _entries(con)
    if ("table", "meta") not in entries:
        tables = sorted(n for t, n in entries if t == "table")
        what = f"it has tables {', '.join(tables)}" if tables else "it is empty"
        raise InputError(f"--db {path}: not a swarmpath study store ({what})")
    if entries["table", "meta"] != _ours()["table", "meta"]:
        raise InputError(f"--db {path}: not a swarmpath study store (a foreign meta table)")
    meta = dict(con.execute("SELECT key, value FROM meta"))
    schema = meta.get("schema")
    ours = isinstance(schema, str) and schema.startswith("swarmpath-store-")
    if schema is None and not {"config_hash", "swarmpath_version"} & set(meta):
        raise InputError(
            f"--db {path}: not a swarmpath study store (a foreign meta table, without a "
            "swarmpath store format)"
        )
    if schema != SCHEMA and not ours and schema is not None:
        raise InputError(
            f"--db {path}: not a swarmpath study store (a foreign meta table, store format "
            f"{shown(schema)})"
        )
    if schema != SCHEMA:
        raise InputError(
            f"--db {path}: written by another swarmpath (store format {schema or '1'}, this "
            f"is {SCHEMA}); run the study into a new --db"
        )
    _check_schema(entries, path)
    return {n for t, n in _ours() if t == "table" and ("table", n) not in entries}


#: SQLite's codes for a statement stopped (Ctrl-C, the CPU bound) and for a lock another
#: connection holds (a writer in another process: BUSY; in this one: LOCKED).
_STOPPED_OR_LOCKED = (sqlite3.SQLITE_INTERRUPT, sqlite3.SQLITE_BUSY, sqlite3.SQLITE_LOCKED)
_LOCKED = (sqlite3.SQLITE_BUSY, sqlite3.SQLITE_LOCKED)

#: Seconds a reader waits for a lock another process holds on a store before it says so.
READ_LOCK_WAIT_S = 10.0


def connect_read(path: Path) -> BoundedConnection:
    """A read-only connection to a checked store; a read-only file or folder that a
    writer left in WAL mode (no ``-shm`` can be made beside it) is read as immutable."""
    con = connect(f"file:{path}?mode=ro", uri=True, timeout=READ_LOCK_WAIT_S)
    try:
        check_store(con, path)
        return con
    except sqlite3.OperationalError as exc:
        con.close()
        # Ctrl-C, or another process holds the file: never read past its lock
        if sqlite_code(exc) in _STOPPED_OR_LOCKED:
            raise
    except BaseException:
        con.close()
        raise
    con = connect(f"file:{path}?mode=ro&immutable=1", uri=True)
    try:
        check_store(con, path)
    except BaseException:
        con.close()
        raise
    return con


def open_read(path: str | Path) -> BoundedConnection:
    """A read-only connection to the store ``path``, its schema checked (one line if it
    is not a store, not ours, locked or damaged)."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"--db {path}: is a directory")
    if path.exists() and not path.is_file():
        raise InputError(f"--db {path}: not a regular file")
    if not path.is_file():
        raise InputError(f"--db {shown(str(path))}: no such study store")
    try:
        con = connect_read(path)
    except sqlite3.DatabaseError as exc:
        if sqlite_code(exc) in _LOCKED:
            raise InputError(f"--db {path}: the store is locked by a writer; retry") from None
        raise damaged(path, exc) from None
    try:
        con.execute("SELECT count(*) FROM runs").fetchone()
    except sqlite3.DatabaseError as exc:
        con.close()
        raise damaged(path, exc) from None
    return con
