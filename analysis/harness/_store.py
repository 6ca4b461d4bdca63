"""The study store: one SQLite file that grows cell by cell (stdlib ``sqlite3``).

Schema (every table readable with ``sqlite3`` or pandas alone; the SQL is
``_store_schema.SCHEMA_SQL``, and a store must hold exactly it: see below)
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
    best-so-far at any evaluation count is the row at or before it. Limits, refused on
    write (naming the run) and on read (naming store, table, run): at most
    ``MAX_HISTORY_ROWS`` (10**6) rows a run, ``point`` from 0 to rows - 1, ``nfev`` from
    0, non-decreasing and never beyond the run's own ``nfev`` (``_store_values``).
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
files are left beside it and read-only copies can be read. A store on read-only media
is opened read-only: ``study`` on it runs nothing, and says so, when every run is stored.

A store is data for writers too: before anything is read or written, every entry of its
``sqlite_master`` must be one ``SCHEMA_SQL`` creates, with the same SQL (no trigger, view,
index, virtual or other table of its own; a store lacking the claims tables or the views
is one an older writer made). Every connection denies, through SQLite's authorizer, what
a trigger or a view would do, and bounds each statement's CPU time (``_store_connect``).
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

from planners.validation import InputError, json_scalar, sql_value

from ._claims_record import mark_first_run, read_claim_records, record_claims
from ._store_connect import connect
from ._store_errors import check_integrity, damaged, store_errors
from ._store_schema import SCHEMA, SCHEMA_SQL, check_store, connect_read
from ._store_values import check_history

__all__ = ["Store", "SCHEMA", "RUN_COLUMNS"]

log = logging.getLogger(__name__)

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


def _writable(path: Path) -> bool:
    """Whether the file and its folder (where SQLite puts its journal) can be written."""
    return os.access(path, os.W_OK) and os.access(path.parent, os.W_OK)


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
        # defined before anything can fail: _release and close read them, never probe
        self._con: sqlite3.Connection | None = None
        self._lock: int | None = None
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
        #: A store on read-only media, or a read-only file or folder: read, never written
        #: (a study on it runs only if every run is stored).
        self.read_only = existed and not _writable(self.path)
        self._lock = self._take_lock(wait)
        try:
            self._con = self._connect(existed)
        except sqlite3.DatabaseError as exc:
            self._release()
            raise damaged(self.path, exc) from None
        except BaseException:
            self._release()
            raise

    def _take_lock(self, wait: bool) -> int:
        """Open the file and lock it: exclusively to write; shared to read a read-only one
        (no writer can hold it meanwhile)."""
        flags = os.O_RDONLY if self.read_only else os.O_RDWR | os.O_CREAT
        try:
            fd = os.open(self.path, flags, 0o644)
        except OSError as exc:
            raise InputError(f"--db {self.path}: cannot open ({exc.strerror})") from None
        kind = fcntl.LOCK_SH if self.read_only else fcntl.LOCK_EX
        try:
            fcntl.flock(fd, kind | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            os.close(fd)
            raise InputError(
                f"--db {self.path}: another swarmpath study is writing to this store; "
                "wait for it to finish (its runs will be kept) or use another --db"
            ) from None
        return fd

    def _connect(self, existed: bool) -> Any:
        """The store's connection, its schema and pages checked before anything else."""
        if self.read_only:
            con = connect_read(self.path)
            check_integrity(con, self.path)
            return con
        con = self._con = connect(str(self.path))
        if existed:
            check_store(con, self.path)
            check_integrity(con, self.path)  # a damaged file: refused, not grown
        con.execute("PRAGMA journal_mode=WAL")
        con.execute("PRAGMA synchronous=NORMAL")  # WAL + NORMAL: durable at checkpoints
        con.executescript(SCHEMA_SQL)
        if not existed:
            self._set_meta({"schema": SCHEMA, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        return con

    def _release(self) -> None:
        if self._con is not None:
            self._con.close()
            self._con = None
        if self._lock is not None:
            os.close(self._lock)  # releases the flock
            self._lock = None

    def close(self, *, failing: bool = False) -> None:
        """Checkpoint, leave WAL mode (no ``-wal``/``-shm`` files remain) and unlock.

        With ``failing`` (the study is ending on an error, which says what went wrong: a
        full disk, say), a checkpoint that fails too is not reported a second time.
        """
        if self._con is not None and not self.read_only:
            try:
                self._con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
                self._con.execute("PRAGMA journal_mode=DELETE")
            except sqlite3.DatabaseError as exc:  # disk trouble at exit, or Ctrl-C
                if isinstance(damaged(self.path, exc), KeyboardInterrupt):
                    self._release()
                    raise KeyboardInterrupt from None
                report = log.debug if failing else log.warning
                report("%s: could not leave WAL mode: %s", self.path, _describe(exc))
        self._release()

    def _refuse_read_only(self, what: str) -> InputError:
        return InputError(
            f"--db {self.path}: the store is read-only, and {what} to be stored: copy it "
            "where it can be written, or use another --db"
        )

    def expect_runs(self, n: int) -> None:
        """Refuse, before anything runs, ``n > 0`` runs a read-only store cannot take."""
        if n and self.read_only:
            raise self._refuse_read_only(f"{n} runs of this study are left")

    def __enter__(self) -> Store:
        return self

    def __exit__(self, kind: object, *exc: object) -> None:
        self.close(failing=kind is not None)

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
        if self.read_only:
            if new:
                raise self._refuse_read_only(f"the study has {len(new)} new cells")
            return 0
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
        self._study = name
        if not self.read_only:
            record_claims(self._con, name, digest)
            return
        old = read_claim_records(self._con).get(name)
        if old is None or old.current != digest:
            log.warning("--db %s: read-only: the claims record of study %s is not updated",
                        self.path, name)  # fmt: skip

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
        records = list(records)
        if records and self.read_only:
            raise self._refuse_read_only(f"{len(records)} runs are")
        histories = [_history(self.path, rec) for rec in records]  # refused before writing
        marks = ", ".join("?" * len(RUN_COLUMNS))
        insert = f"INSERT INTO runs ({', '.join(RUN_COLUMNS)}) VALUES ({marks})"
        n = 0
        with self._con:
            con = self._con
            for rec, (nfev, best) in zip(records, histories, strict=True):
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
        if not data:
            return
        if self.read_only:
            raise self._refuse_read_only(f"{len(data)} tracking rows are")
        with self._con:
            self._con.executemany("INSERT OR REPLACE INTO tracking VALUES (?, ?, ?, ?, ?)", data)


def _history(path: Path, rec: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """A record's history ``(nfev, best)``, refused (one line naming the run) beyond the
    store's limits (``_store_values.check_history``)."""
    nfev = np.asarray(rec.get("history_nfev", []), dtype=np.int64)
    best = np.asarray(rec.get("history_best", []), dtype=float)
    if nfev.shape != best.shape:
        raise InputError(
            f"--db {path}: run {rec['run']} of ({rec['problem']!r}, {rec['solver']!r}): "
            f"{nfev.size} history nfev for {best.size} values"
        )
    check_history(path, (rec["problem"], rec["solver"], rec["run"]), nfev, rec.get("nfev"))
    return nfev, best
