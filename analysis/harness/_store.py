"""The study store: one SQLite file that grows cell by cell (stdlib ``sqlite3``).

Schema (every table readable with ``sqlite3`` or pandas alone)
------------------------------------------------------------
``meta(key, value)``
    ``schema`` (= ``swarmpath-store-2``), ``name`` (of the study that created it),
    ``created``, ``swarmpath_version``.
``cells(problem, solver, hash, kind, config, metrics)``
    One row per (problem, solver label) cell: the hash of its configuration, the problem
    kind, the configuration as JSON (problem identity, solver name and every parameter,
    master seed, budget) and the kind's declared metrics as JSON
    (``[{"name", "type", "lower_is_better"}, ...]``). A study adds cells; a cell whose
    configuration changed is refused.
``runs``
    One row per finished run, with an integer ``id`` and the unique key
    ``(problem, solver, run)``: ``seed``, ``status``
    (``"ok"`` or ``"failed: ..."``), ``fun``, ``f_opt``, ``nfev``, ``nit``, ``budget``
    (the study's ``max_nfev``, NULL if none), ``wall_time_s``, ``success``, ``message``,
    ``x`` (JSON list), ``extra`` (JSON object of the solver's other scalars, and what the
    problem kind keeps of the answer: a sampling planner's ``polyline``, a list of
    ``[x, y]``), ``initial``
    (JSON, the initial swarm of run 0, for figures) and ``code`` (fingerprint of the code
    that computed the run: version and source digests; see ``_study.code_fingerprint``).
``metrics(run_id, name, value)``
    The problem kind's metrics of each run (``run_id`` is ``runs.id``; booleans as 0/1);
    :func:`read_runs` restores their types and puts them in columns.
``history(run_id, point, nfev, best)``
    The convergence history of each run: evaluations spent and best value so far, one
    row per point at which the best improved (plus the first and the last point), so the
    best-so-far at any evaluation count is the row at or before it.
Views ``history_rows`` and ``metric_rows`` show the last two with ``problem``, ``solver``
and ``run`` spelled out: ``SELECT * FROM history_rows`` is the long table.
``tracking(problem, solver, run, spawn, row)``
    The tracking stage: one row per (path, spawn seed), the metrics as JSON.
``claims``, ``claim_amendments``
    When each study's claims were fixed (their digest), when its first run was stored,
    and every change of the digest after results existed (``_claims_record``).

Writes come from one process (the study driver, which holds an exclusive lock on the
file while it runs); every finished batch of runs is one transaction, so a killed study
loses at most the runs in flight. The file is in WAL mode while a study writes and is
switched back to a plain rollback journal when the writer closes, so no ``-wal``/``-shm``
files are left beside it and read-only copies can be read.
"""

from __future__ import annotations

import fcntl
import json
import logging
import os
import sqlite3
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from planners.validation import InputError, json_scalar, shown, sql_value

from ._claims_record import CLAIMS_SQL, mark_first_run, record_claims
from ._store_errors import check_integrity, store_errors

__all__ = ["Store", "SCHEMA", "RUN_COLUMNS"]

log = logging.getLogger(__name__)

SCHEMA = "swarmpath-store-2"

RUN_COLUMNS = [
    "problem",
    "solver",
    "run",
    "seed",
    "status",
    "fun",
    "f_opt",
    "nfev",
    "nit",
    "budget",
    "wall_time_s",
    "success",
    "message",
    "x",
    "extra",
    "initial",
    "code",
]

_SCHEMA_SQL = (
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

_TABLES = {
    "meta": {"key", "value"},
    "cells": {"problem", "solver", "hash", "kind", "config", "metrics"},
    "runs": {"id", *RUN_COLUMNS},
    "metrics": {"run_id", "name", "value"},
    "history": {"run_id", "point", "nfev", "best"},
    "tracking": {"problem", "solver", "run", "spawn", "row"},
}


def _json(value: Any) -> str | None:
    if value is None:
        return None
    return json.dumps(value, sort_keys=True, default=json_scalar, allow_nan=False)


def _jsonable(value: Any) -> Any:
    """Plain JSON data: arrays to lists, numpy scalars and non-finite floats via json_scalar."""
    if isinstance(value, np.ndarray):
        return [_jsonable(v) for v in value.tolist()]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return json_scalar(value)


def _metric_value(v: Any) -> Any:
    """A metric as stored: text for a string metric, else a number (booleans 0/1)."""
    if v is None or isinstance(v, str):
        return v
    return sql_value(float(v))


def _describe(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


class Store:
    """Write side of a study store (the study driver owns it, holding a lock).

    Parameters
    ----------
    path : path-like
        The SQLite file; created if absent. A file that is not a swarmpath store (another
        application's SQLite database, a corrupt file) is refused untouched.
    wait : bool
        If another process holds the store, wait for it (True) or refuse at once (False).
    """

    def __init__(self, path: str | Path, *, wait: bool = False) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise InputError(f"--db {self.path}: is a directory")
        if not self.path.parent.is_dir():
            raise InputError(f"--db {self.path}: directory {self.path.parent} does not exist")
        if self.path.exists() and not self.path.is_file():
            # a device or a pipe (/dev/null): SQLite would leave a journal beside it
            raise InputError(f"--db {self.path}: not a regular file")
        existed = self.path.exists() and self.path.stat().st_size > 0
        self._study: str | None = None  # whose claims record the first run completes
        try:
            self._lock = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise InputError(f"--db {self.path}: cannot open ({exc.strerror})") from None
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            os.close(self._lock)
            raise InputError(
                f"--db {self.path}: another swarmpath study is writing to this store; "
                "wait for it to finish (its runs will be kept) or use another --db"
            ) from None
        try:
            self._con = sqlite3.connect(self.path, timeout=30.0)
            if existed:
                _check_store(self._con, self.path)
                check_integrity(self._con, self.path)  # a damaged file: refused, not grown
            self._con.execute("PRAGMA journal_mode=WAL")
            self._con.execute("PRAGMA synchronous=NORMAL")  # WAL + NORMAL: durable at checkpoints
            self._con.executescript(_SCHEMA_SQL)
            if not existed:
                self._set_meta({"schema": SCHEMA, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        except sqlite3.DatabaseError as exc:
            self._release()
            raise InputError(f"--db {self.path}: not a study store ({_describe(exc)})") from None
        except InputError:
            self._release()
            raise

    def _release(self) -> None:
        con = getattr(self, "_con", None)
        if con is not None:
            con.close()
            self._con = None
        if self._lock is not None:
            os.close(self._lock)  # releases the flock
            self._lock = None

    def close(self) -> None:
        """Checkpoint, leave WAL mode (no ``-wal``/``-shm`` files remain) and unlock."""
        if getattr(self, "_con", None) is not None:
            try:
                self._con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
                self._con.execute("PRAGMA journal_mode=DELETE")
            except sqlite3.DatabaseError as exc:  # pragma: no cover - disk trouble at exit
                log.warning("%s: could not leave WAL mode: %s", self.path, _describe(exc))
        self._release()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _set_meta(self, items: dict[str, str]) -> None:
        with self._con:
            self._con.executemany("INSERT OR REPLACE INTO meta VALUES (?, ?)", items.items())

    @store_errors
    def bind(self, name: str, cells: Sequence[Any], kinds: dict[str, Any], version: str) -> int:
        """Add the study's cells, refusing one whose configuration changed.

        Parameters
        ----------
        name : str
            The study's name (recorded once, when the store is new).
        cells : sequence of :class:`analysis.harness._studyfile.Cell`
        kinds : dict
            Problem name -> its problem kind (for the declared metrics).
        version : str
            The swarmpath version (recorded; a store keeps growing across versions, the
            code fingerprint of each run tells which rows are stale).

        Returns
        -------
        int
            How many cells were new.
        """
        stored = {
            (p, s): h for p, s, h in self._con.execute("SELECT problem, solver, hash FROM cells")
        }
        new = []
        for cell in cells:
            old = stored.get((cell.problem, cell.solver))
            if old is None:
                kind = kinds[cell.problem]
                metrics = [
                    {"name": m.name, "type": m.type, "lower_is_better": m.lower_is_better}
                    for m in kind.metrics
                ]
                row = (cell.problem, cell.solver, cell.hash, kind.name)
                new.append((*row, _json(cell.config), _json(metrics)))
            elif old != cell.hash:
                raise InputError(
                    f"--db {self.path}: cell (problem {cell.problem!r}, solver {cell.solver!r}) "
                    f"is stored with another configuration (hash {old}, now {cell.hash}); give "
                    "the changed solver a new label, or use another --db"
                )
        meta = {"swarmpath_version": version}
        if not self._con.execute("SELECT 1 FROM meta WHERE key = 'name'").fetchone():
            meta["name"] = name
        with self._con:
            self._con.executemany("INSERT INTO cells VALUES (?, ?, ?, ?, ?, ?)", new)
            self._con.executemany("INSERT OR REPLACE INTO meta VALUES (?, ?)", meta.items())
        return len(new)

    @store_errors
    def record_claims(self, name: str, digest: str) -> None:
        """Record study ``name``'s claims digest (``""`` for none): kept once results
        exist, a later change recorded beside it as an amendment (``_claims_record``)."""
        record_claims(self._con, name, digest)
        self._study = name

    @store_errors
    def done(self, *, stale_codes: dict[tuple[str, str], str] | None = None) -> set:
        """Keys ``(problem, solver, run)`` of the runs stored as finished (``status = 'ok'``).

        Failed runs are not done (a resumed study runs them again). With ``stale_codes``
        (cell -> the current code fingerprint) runs computed by other code are not done
        either (``--recompute-stale``).
        """
        rows = self._con.execute("SELECT problem, solver, run, code FROM runs WHERE status = 'ok'")
        if stale_codes is None:
            return {(p, s, r) for p, s, r, _ in rows}
        return {(p, s, r) for p, s, r, c in rows if stale_codes.get((p, s), c) == c}

    @store_errors
    def write(self, records: Iterable[dict[str, Any]]) -> int:
        """Store finished runs (one transaction), replacing earlier rows of the same key.
        Each record is a ``runs`` row plus ``metrics`` (dict) and ``history_nfev`` /
        ``history_best`` arrays."""
        marks = ", ".join("?" * len(RUN_COLUMNS))
        insert = f"INSERT INTO runs ({', '.join(RUN_COLUMNS)}) VALUES ({marks})"
        n = 0
        with self._con:
            con = self._con
            for rec in records:
                key = (rec["problem"], rec["solver"], int(rec["run"]))
                old = con.execute(
                    "SELECT id FROM runs WHERE problem = ? AND solver = ? AND run = ?", key
                ).fetchone()
                if old is not None:
                    for table in ("history", "metrics"):
                        con.execute(f"DELETE FROM {table} WHERE run_id = ?", old)
                    con.execute("DELETE FROM runs WHERE id = ?", old)
                row = dict(rec)
                for col in ("x", "extra", "initial"):
                    value = row.get(col)
                    row[col] = None if value is None else _json(_jsonable(value))
                row["seed"] = str(row["seed"])
                rid = con.execute(insert, [sql_value(row.get(c)) for c in RUN_COLUMNS]).lastrowid
                metrics = rec.get("metrics") or {}
                con.executemany(
                    "INSERT INTO metrics VALUES (?, ?, ?)",
                    [(rid, k, _metric_value(v)) for k, v in metrics.items()],
                )
                nfev = np.asarray(rec.get("history_nfev", []), dtype=np.int64)
                best = np.asarray(rec.get("history_best", []), dtype=float)
                con.executemany(
                    "INSERT INTO history VALUES (?, ?, ?, ?)",
                    [
                        (rid, i, int(a), sql_value(float(b)))
                        for i, (a, b) in enumerate(zip(nfev, best, strict=True))
                    ],
                )
                n += 1
            if n:
                mark_first_run(con, self._study)
        return n

    @store_errors
    def tracked(self) -> set[tuple[str, str, int, int]]:
        """Keys of the stored tracking rows."""
        return set(self._con.execute("SELECT problem, solver, run, spawn FROM tracking"))

    @store_errors
    def write_tracking(self, rows: Iterable[tuple[str, str, int, int, dict]]) -> None:
        """Store tracking rows ``(problem, solver, run, spawn, metrics)`` (one transaction)."""
        data = [(*key, _json(_jsonable(row))) for *key, row in rows]
        with self._con:
            self._con.executemany("INSERT OR REPLACE INTO tracking VALUES (?, ?, ?, ?, ?)", data)


# ----------------------------------------------------------------------------- checks
# (the readers are in ``_reading``)
def _check_store(con: sqlite3.Connection, path: Path) -> None:
    """Refuse an SQLite file that is not a swarmpath store, before writing anything."""
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    if "meta" not in tables:
        what = f"it has tables {', '.join(sorted(tables))}" if tables else "it is empty"
        raise InputError(f"--db {path}: not a swarmpath study store ({what})")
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
    for table, cols in _TABLES.items():
        have = {row[1] for row in con.execute(f"PRAGMA table_info({table})")}
        if not cols <= have:
            missing = ", ".join(sorted(cols - have))
            raise InputError(f"--db {path}: not a study store (table {table} lacks {missing})")


def _open_read(path: str | Path) -> sqlite3.Connection:
    path = Path(path)
    if path.is_dir():
        raise InputError(f"--db {path}: is a directory")
    if path.exists() and not path.is_file():
        raise InputError(f"--db {path}: not a regular file")
    if not path.is_file():
        raise InputError(f"--db {shown(str(path))}: no such study store")
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=30.0)
        try:
            _check_store(con, path)
        except sqlite3.OperationalError:
            # A read-only file or folder that a writer left in WAL mode: read it as immutable.
            con.close()
            con = sqlite3.connect(f"file:{path}?mode=ro&immutable=1", uri=True)
            _check_store(con, path)
        con.execute("SELECT count(*) FROM runs").fetchone()
    except sqlite3.DatabaseError as exc:
        reason = _describe(exc)
        if "locked" in reason:
            raise InputError(f"--db {path}: the store is locked by a writer; retry") from None
        raise InputError(f"--db {path}: not a readable study store ({reason})") from None
    return con
