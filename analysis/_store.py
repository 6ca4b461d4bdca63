"""The study store: one SQLite file per study (stdlib ``sqlite3``, WAL mode).

Schema
------
``meta(key, value)``
    ``config`` (the canonical configuration as JSON), ``config_hash``, ``name``,
    ``created``, ``swarmpath_version``.
``runs``
    One row per finished run, primary key ``(problem, solver, run)``: ``seed``,
    ``fun``, ``nfev``, ``nit``, ``wall_time_s``, ``status`` (``"ok"`` or
    ``"failed: ..."``), ``message``, ``success``, ``f_opt``, the path metrics
    ``length``, ``clearance``, ``feasible``, ``optimality_gap`` (NULL for functions),
    ``extra`` (JSON of any other scalars the solver reported) and ``x`` (the best
    position as a JSON list: for a path, its spline parameters).
``history``
    The convergence history of each run, same key: ``nfev`` and ``best`` as
    little-endian int64 / float64 arrays (BLOBs), one entry per iteration
    (``best[0]`` after the initial swarm). :func:`read_history` returns it in
    long form, one row per iteration.

Writes come from one process (the study driver); every finished batch of runs is
one transaction, so a killed study loses at most the runs in flight.
"""

from __future__ import annotations

import json
import logging
import math
import sqlite3
import time
from collections.abc import Iterable
from contextlib import closing
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from planners import InputError

__all__ = ["Store", "read_runs", "read_history", "read_meta", "RUN_COLUMNS"]

log = logging.getLogger(__name__)

RUN_COLUMNS = [
    "problem",
    "solver",
    "run",
    "seed",
    "fun",
    "nfev",
    "nit",
    "wall_time_s",
    "status",
    "message",
    "success",
    "f_opt",
    "length",
    "clearance",
    "feasible",
    "optimality_gap",
    "extra",
    "x",
]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    problem TEXT NOT NULL, solver TEXT NOT NULL, run INTEGER NOT NULL, seed INTEGER NOT NULL,
    fun REAL, nfev INTEGER, nit INTEGER, wall_time_s REAL, status TEXT NOT NULL, message TEXT,
    success INTEGER, f_opt REAL, length REAL, clearance REAL, feasible INTEGER,
    optimality_gap REAL, extra TEXT, x TEXT,
    PRIMARY KEY (problem, solver, run)
);
CREATE TABLE IF NOT EXISTS history (
    problem TEXT NOT NULL, solver TEXT NOT NULL, run INTEGER NOT NULL,
    nfev BLOB NOT NULL, best BLOB NOT NULL,
    PRIMARY KEY (problem, solver, run)
);
"""


def _connect(path: Path) -> sqlite3.Connection:
    con = sqlite3.connect(path, timeout=30.0)
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA synchronous=NORMAL")  # WAL + NORMAL: durable at each checkpoint
    return con


def _sql_value(v: Any) -> Any:
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


class Store:
    """Write side of a study store (the driver process owns it).

    Parameters
    ----------
    path : path-like
        The SQLite file; created if absent.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise InputError(f"--db {self.path}: is a directory")
        if not self.path.parent.is_dir():
            raise InputError(f"--db {self.path}: directory {self.path.parent} does not exist")
        try:
            self._con = _connect(self.path)
            self._con.executescript(_SCHEMA)
        except sqlite3.DatabaseError as exc:
            raise InputError(f"--db {self.path}: not a study store ({exc})") from None
        _check_schema(self._con, self.path)

    def close(self) -> None:
        self._con.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def bind(self, config: dict[str, Any], config_hash: str, version: str) -> None:
        """Tie the store to one configuration, or refuse a different one."""
        meta = dict(self._con.execute("SELECT key, value FROM meta"))
        if "config_hash" in meta:
            stored_version = meta.get("swarmpath_version")
            if stored_version != version:
                log.warning(
                    "%s was written by swarmpath %s, this is %s: resumed runs may differ from "
                    "the stored ones if the algorithms changed",
                    self.path,
                    stored_version,
                    version,
                )
            if meta["config_hash"] != config_hash:
                raise InputError(
                    f"--db {self.path}: holds study {meta.get('name')!r} with configuration "
                    f"hash {meta['config_hash']}, but this configuration hashes to "
                    f"{config_hash}; use another --db file to run a changed study"
                )
            return
        with self._con:
            self._con.executemany(
                "INSERT INTO meta VALUES (?, ?)",
                [
                    ("config", json.dumps(config, sort_keys=True)),
                    ("config_hash", config_hash),
                    ("name", config["name"]),
                    ("created", time.strftime("%Y-%m-%dT%H:%M:%S%z")),
                    ("swarmpath_version", version),
                ],
            )

    def done(self) -> set[tuple[str, str, int]]:
        """Keys ``(problem, solver, run)`` of the runs stored as finished (``status = 'ok'``).

        Failed runs are not done: a resumed study runs them again (and replaces them)."""
        return set(self._con.execute("SELECT problem, solver, run FROM runs WHERE status = 'ok'"))

    def write(self, records: Iterable[dict[str, Any]]) -> int:
        """Store finished runs (one transaction). Each record is a row plus
        ``history_nfev`` and ``history_best`` arrays. Returns the number stored."""
        rows, hist = [], []
        for rec in records:
            rows.append(tuple(_sql_value(rec.get(c)) for c in RUN_COLUMNS))
            key = (rec["problem"], rec["solver"], rec["run"])
            nfev = np.asarray(rec.get("history_nfev", []), dtype="<i8").tobytes()
            best = np.asarray(rec.get("history_best", []), dtype="<f8").tobytes()
            hist.append((*key, nfev, best))
        marks = ", ".join("?" * len(RUN_COLUMNS))
        with self._con:
            self._con.executemany(f"INSERT OR REPLACE INTO runs VALUES ({marks})", rows)
            self._con.executemany("INSERT OR REPLACE INTO history VALUES (?, ?, ?, ?, ?)", hist)
        return len(rows)


def _check_schema(con: sqlite3.Connection, path: Path) -> None:
    """Refuse an SQLite file whose tables are not a study store's."""
    want = {
        "runs": set(RUN_COLUMNS),
        "history": {"problem", "solver", "run", "nfev", "best"},
        "meta": {"key", "value"},
    }
    for table, cols in want.items():
        have = {row[1] for row in con.execute(f"PRAGMA table_info({table})")}
        if not cols <= have:
            missing = sorted(cols - have)
            raise InputError(
                f"--db {path}: not a study store (table {table} lacks {', '.join(missing)})"
            )


def _open_read(path: str | Path) -> sqlite3.Connection:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"--db {path}: no such study store")
    if path.is_dir():
        raise InputError(f"--db {path}: is a directory")
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=30.0)
        con.execute("SELECT 1 FROM runs LIMIT 1")
    except sqlite3.DatabaseError as exc:
        raise InputError(f"--db {path}: not a study store ({exc})") from None
    _check_schema(con, path)
    return con


def read_meta(path: str | Path) -> dict[str, Any]:
    """The store's metadata; ``config`` is parsed from JSON."""
    with closing(_open_read(path)) as con:
        meta = dict(con.execute("SELECT key, value FROM meta"))
    if "config" in meta:
        meta["config"] = json.loads(meta["config"])
    return meta


def read_runs(path: str | Path) -> pd.DataFrame:
    """The ``runs`` table, sorted by problem, solver and run, in study order."""
    with closing(_open_read(path)) as con:
        df = pd.read_sql_query("SELECT * FROM runs ORDER BY rowid", con)
    for col in ("success", "feasible"):
        df[col] = df[col].astype("float")
    for col in ("fun", "f_opt", "length", "clearance", "optimality_gap", "wall_time_s"):
        df[col] = df[col].astype(float)
    return _study_order(df, path).reset_index(drop=True)


def _study_order(df: pd.DataFrame, path: str | Path) -> pd.DataFrame:
    """Sort by the configuration's problem and solver order, then run."""
    cfg = read_meta(path).get("config", {})
    solvers = [s["label"] for s in cfg.get("solvers", [])]
    problems = list(dict.fromkeys(df["problem"]))
    problems = cfg.get("problem_names", problems)
    prank = {p: i for i, p in enumerate(problems)}
    srank = {s: i for i, s in enumerate(solvers)}
    key = df["problem"].map(prank).fillna(len(prank)).astype(int) * 10_000 + df["solver"].map(
        srank
    ).fillna(len(srank)).astype(int)
    return df.assign(_k=key).sort_values(["_k", "run"], kind="stable").drop(columns="_k")


def read_history(path: str | Path) -> pd.DataFrame:
    """The convergence histories in long form: problem, solver, run, iteration, nfev, best."""
    frames = []
    with closing(_open_read(path)) as con:
        for problem, solver, run, nfev_b, best_b in con.execute(
            "SELECT problem, solver, run, nfev, best FROM history ORDER BY rowid"
        ):
            best = np.frombuffer(best_b, dtype="<f8")
            nfev = np.frombuffer(nfev_b, dtype="<i8")
            frames.append(
                pd.DataFrame(
                    {
                        "problem": problem,
                        "solver": solver,
                        "run": run,
                        "iteration": np.arange(best.size),
                        "nfev": nfev,
                        "best": best,
                    }
                )
            )
    if not frames:
        return pd.DataFrame(columns=["problem", "solver", "run", "iteration", "nfev", "best"])
    return pd.concat(frames, ignore_index=True)
