"""Reading study stores: runs with typed metrics, histories, cells and flights, from one
store or several (matched by problem, solver label and run key).

The schema is described in ``_store``; these functions only read (read-only connections
whose schema was checked first, ``_store_schema``), so ``table``, ``plot``, ``export`` and
the report never change a store, and no SQL of a store's own runs.
"""

from __future__ import annotations

import json
import math
import sqlite3
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from planners.validation import InputError

from ._claims_record import ClaimsRecord, read_claim_records
from ._store import RUN_COLUMNS
from ._store_errors import check_integrity, damaged, reading
from ._store_schema import open_read
from ._store_values import _bad, _check_values, _row

__all__ = ["read_runs", "read_history", "read_meta", "read_cells", "read_tracking"]
__all__ += ["metric_types", "read_claims"]


#: The long tables, as the store's views ``metric_rows`` and ``history_rows`` define them,
#: spelled out here: a view is SQL a store brings along, and reading runs none of it.
_METRIC_ROWS = (
    "SELECT r.problem, r.solver, r.run, m.name, m.value "
    "FROM metrics m JOIN runs r ON r.id = m.run_id"
)
_HISTORY_ROWS = (
    "SELECT r.problem, r.solver, r.run, h.point, h.nfev, h.best "
    "FROM history h JOIN runs r ON r.id = h.run_id "
    "ORDER BY r.problem, r.solver, r.run, h.point"
)

#: Stores already checked in this process: the path and the version (see _version).
_CHECKED: set[tuple[Any, ...]] = set()


def _version(path: Path) -> tuple[int, ...]:
    """Size and modification time of the file and of its write-ahead log (a study that
    writes in WAL mode changes only the log until it checkpoints)."""
    out: tuple[int, ...] = ()
    for f in (path, path.with_name(path.name + "-wal")):
        try:
            st = f.stat()
        except FileNotFoundError:
            out += (-1, -1)
        else:
            out += (st.st_size, st.st_mtime_ns)
    return out


def _open(path: str | Path) -> Any:
    """A read-only connection to a store whose pages and values were checked (once per
    process and version of the file): a damaged page is refused as ``study`` refuses it."""
    con = open_read(path)
    try:
        seen = (str(Path(path).resolve()), *_version(Path(path)))
        if seen not in _CHECKED:
            check_integrity(con, path)
            _check_values(con, path)
            _CHECKED.add(seen)
    except sqlite3.DatabaseError as exc:
        con.close()
        raise damaged(path, exc) from None
    except BaseException:
        con.close()
        raise
    return con


def _loads(text: str, where: tuple[Any, str, str, str], expect: str, ok: Any) -> Any:
    """``text`` parsed as JSON and accepted by ``ok``, or one line naming ``where``
    (store, table, column, row)."""
    try:
        value = json.loads(text)
    except (ValueError, RecursionError):
        raise _bad(*where, f"expected {expect} (JSON)", text) from None
    try:
        good = ok(value)
    except (TypeError, ValueError, RecursionError):
        good = False
    if not good:
        raise _bad(*where, f"expected {expect}", text)
    return value


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _numbers(v: Any) -> bool:
    """A flat JSON list of numbers (null for a non-finite one, as the store writes it)."""
    return isinstance(v, list) and all(x is None or _is_number(x) for x in v)


def _swarm(v: Any) -> bool:
    """A JSON list of equally long lists of numbers (an initial swarm)."""
    return isinstance(v, list) and all(_numbers(r) for r in v) and len({len(r) for r in v}) <= 1


def _extra(v: Any) -> bool:
    """A run's ``extra``: an object; its ``polyline``, if any, a list of ``[x, y]`` pairs of
    finite numbers (empty when the planner found no path)."""
    if not isinstance(v, dict):
        return False
    line = v.get("polyline", [])
    return isinstance(line, list) and all(
        isinstance(p, list) and len(p) == 2 and all(_is_number(c) and math.isfinite(c) for c in p)
        for p in line
    )


def _flight(v: Any) -> bool:
    """A tracking row: an object of scalars, and the flight's sampled ``trajectory`` (an
    object of arrays, for the report's figure)."""
    scalar = (str, int, float, bool, type(None))

    def ok(key: str, x: Any) -> bool:
        if key == "trajectory":
            return isinstance(x, dict) and all(isinstance(a, list) for a in x.values())
        return isinstance(x, scalar)

    return isinstance(v, dict) and all(ok(k, x) for k, x in v.items())


_METRIC_TYPES = ("bool", "int", "float", "str")

#: Names a metric may not take (the columns of the runs it becomes one of).
_RESERVED = {"id", *RUN_COLUMNS}


def _metric_decls(v: Any) -> bool:
    return isinstance(v, list) and all(
        isinstance(m, dict)
        and isinstance(m.get("name"), str)
        and m["name"].isidentifier()
        and not m["name"].startswith("_")
        and m["name"] not in _RESERVED
        and m.get("type") in _METRIC_TYPES
        and m.get("lower_is_better") in (True, False, None)
        for m in v
    )


def _config(v: Any) -> bool:
    if not isinstance(v, dict):
        return False
    solver = v.get("solver")
    return (
        isinstance(v.get("problem"), dict)
        and isinstance(solver, dict)
        and isinstance(solver.get("name"), str)
        and isinstance(solver.get("params"), dict)
    )


def _paths(paths: str | Path | Sequence[str | Path]) -> list[Path]:
    if isinstance(paths, str | Path):
        return [Path(paths)]
    return [Path(p) for p in paths]


def read_meta(path: str | Path) -> dict[str, Any]:
    """The store's metadata (``meta`` as a dict) and its cells under ``cells``."""
    with reading(_open, path) as con:
        meta = dict(con.execute("SELECT key, value FROM meta"))
    meta["cells"] = read_cells(path)
    return meta


def read_claims(path: str | Path) -> dict[str, ClaimsRecord]:
    """Study name -> when its claims were fixed (:class:`ClaimsRecord`); empty for a store
    written before the record existed."""
    with reading(_open, path) as con:
        return read_claim_records(con)


def read_cells(paths: str | Path | Sequence[str | Path]) -> pd.DataFrame:
    """The cells of one or more stores: problem, solver, hash, kind, config (dict),
    metrics (list of dicts); one row per cell (the first store's, if several hold it)."""
    frames = []
    for path in _paths(paths):
        with reading(_open, path) as con:
            cells = pd.read_sql_query("SELECT rowid AS _row, * FROM cells ORDER BY rowid", con)
        for col, expect, ok in (
            ("config", "an object with problem and solver", _config),
            ("metrics", "a list of metric declarations", _metric_decls),
        ):
            cells[col] = [
                _loads(text, (path, "cells", col, f"rowid={r}"), expect, ok)
                for r, text in zip(cells["_row"], cells[col], strict=True)
            ]
        frames.append(cells.drop(columns="_row"))
    cells = pd.concat(frames, ignore_index=True).drop_duplicates(["problem", "solver"])
    return cells.reset_index(drop=True)


def metric_types(cells: pd.DataFrame) -> dict[str, dict[str, Any]]:
    """Metric name -> its declaration (type, lower_is_better) over the given cells."""
    out: dict[str, dict[str, Any]] = {}
    for decl in cells["metrics"]:
        for m in decl:
            out.setdefault(m["name"], m)
    return out


def read_runs(paths: str | Path | Sequence[str | Path]) -> pd.DataFrame:
    """The runs of one or more stores with their metrics as typed columns, in study order.

    ``success`` is boolean, ``x`` an array, ``extra`` a dict, ``seed`` an integer, and each
    declared metric a column of its type (``bool`` as pandas' nullable boolean). Runs held
    by several stores are kept once if they agree and refused with one line if they differ.
    """
    frames = []
    for path in _paths(paths):
        store_cells = read_cells(path)
        declared = metric_types(store_cells)
        with reading(_open, path) as con:
            runs = pd.read_sql_query("SELECT * FROM runs ORDER BY id", con)
            metrics = pd.read_sql_query(_METRIC_ROWS, con)
            rows = con.execute("SELECT run_id, name, value FROM metrics")
            for run_id, name, value in rows:
                _check_metric(path, run_id, name, value, declared.get(name))
        _check_cells(path, runs, store_cells)
        for col, expect, ok in _RUN_JSON:
            runs[col] = [
                _loads(text, (path, "runs", col, f"id={i}"), expect, ok)
                if isinstance(text, str)
                else None
                for i, text in zip(runs["id"], runs[col], strict=True)
            ]
        runs = runs.drop(columns="id")
        metrics = metrics[metrics["name"].isin(list(declared))]
        if len(metrics):
            wide = metrics.pivot(index=["problem", "solver", "run"], columns="name", values="value")
            wide.columns.name = None
            runs = runs.merge(wide.reset_index(), on=["problem", "solver", "run"], how="left")
        frames.append(runs.assign(_store=str(path)))
    runs = _merge(frames)
    cells = read_cells(paths)
    declared = metric_types(cells)
    # Metric columns in their declared order, whichever metrics the stores happen to hold.
    runs = runs.reindex(columns=[c for c in runs.columns if c not in declared] + list(declared))
    for name, decl in declared.items():
        if decl["type"] == "str":
            runs[name] = runs[name].map(lambda v: v if isinstance(v, str) else None)
            continue
        col = pd.to_numeric(runs[name], errors="coerce").astype(float)
        if decl["type"] == "bool":
            runs[name] = col.map(lambda v: pd.NA if math.isnan(v) else bool(v)).astype("boolean")
        elif decl["type"] == "int":
            runs[name] = col.astype("Int64")
        else:
            runs[name] = col
    runs["success"] = runs["success"].fillna(0).astype(bool)
    runs["seed"] = runs["seed"].map(int)
    for col in ("fun", "f_opt", "wall_time_s"):
        runs[col] = runs[col].astype(float)
    runs["x"] = runs["x"].map(lambda v: None if v is None else np.array(v, dtype=float))
    runs["extra"] = runs["extra"].map(lambda v: {} if v is None else v)
    runs["initial"] = runs["initial"].map(lambda v: None if v is None else np.array(v, dtype=float))
    return _study_order(runs, cells).reset_index(drop=True)


#: The JSON columns of ``runs``: what each holds, and its test.
_RUN_JSON = (
    ("x", "a list of numbers", _numbers),
    ("extra", "an object (its polyline a list of [x, y] pairs of finite numbers)", _extra),
    ("initial", "a list of equally long lists of numbers", _swarm),
)


def _check_metric(path: Any, run_id: int, name: str, value: Any, decl: Any) -> None:
    """Refuse a stored metric whose value is not of its declared type (an undeclared
    metric is not read)."""
    if decl is None or value is None:
        return
    kind = decl["type"]
    if kind == "str":
        # SQLite's REAL affinity stores a signature that reads as a number ("0.5") as one.
        good, expect = isinstance(value, str) or _is_number(value), "text (a str metric)"
    elif kind == "bool":
        good, expect = _is_number(value) and value in (0, 1), "0 or 1 (a bool metric)"
    elif kind == "int":
        good = _is_number(value) and math.isfinite(value) and float(value).is_integer()
        expect = "an integer (an int metric)"
    else:
        good, expect = _is_number(value), "a number (a float metric)"
    if not good:
        row = _row("run_id, name", (run_id, name))
        raise _bad(path, "metrics", "value", row, f"expected {expect}", value)


def _check_cells(path: Any, runs: pd.DataFrame, cells: pd.DataFrame) -> None:
    """Refuse a run of a cell the store does not have."""
    known = set(zip(cells["problem"], cells["solver"], strict=True))
    for i, p, s in zip(runs["id"], runs["problem"], runs["solver"], strict=True):
        if (p, s) not in known:
            raise _bad(path, "runs", "problem, solver", f"id={i}", "no such cell", (p, s))


def _merge(frames: list[pd.DataFrame]) -> pd.DataFrame:
    """Concatenate the runs of several stores; identical duplicates kept once."""
    runs = pd.concat(frames, ignore_index=True)
    if len(frames) == 1:
        return runs.drop(columns="_store")
    key = ["problem", "solver", "run"]
    dup = runs.duplicated(key, keep=False)
    if dup.any():
        for _, group in runs[dup].groupby(key, sort=False):
            a, b = group.iloc[0], group.iloc[1:]
            same = (b["seed"] == a["seed"]) & (
                b["fun"].fillna(np.inf) == np.nan_to_num(a["fun"], nan=np.inf)
            )
            if not same.all():
                p, s, r = a[key]
                raise InputError(
                    f"--db: run {r} of ({p!r}, {s!r}) differs between {a['_store']} and "
                    f"{b['_store'].iloc[0]}; read them separately"
                )
        runs = runs.drop_duplicates(key, keep="first")
    return runs.drop(columns="_store")


def _study_order(df: pd.DataFrame, cells: pd.DataFrame, *last: str) -> pd.DataFrame:
    """Sort by the cells' order (problems, then solvers, as first stored), then run (and
    the columns ``last``)."""
    problems = list(dict.fromkeys(cells["problem"]))
    solvers = list(dict.fromkeys(cells["solver"]))
    prank = {p: i for i, p in enumerate(problems)}
    srank = {s: i for i, s in enumerate(solvers)}
    pk = df["problem"].map(prank).fillna(len(prank)).astype(int)
    sk = df["solver"].map(srank).fillna(len(srank)).astype(int)
    return (
        df.assign(_p=pk, _s=sk)
        .sort_values(["_p", "_s", "run"], kind="stable")
        .drop(columns=["_p", "_s"])
    )


def read_history(paths: str | Path | Sequence[str | Path]) -> pd.DataFrame:
    """The convergence histories in long form: problem, solver, run, point (its index in
    the stored history), nfev (evaluations spent) and best (best value so far; stored at
    the points where it improved, so it holds until the next row)."""
    frames = []
    for path in _paths(paths):
        with reading(_open, path) as con:
            frames.append(
                pd.read_sql_query(
                    _HISTORY_ROWS,
                    con,
                )
            )
    hist = pd.concat(frames, ignore_index=True)
    if len(frames) > 1:
        hist = hist.drop_duplicates(["problem", "solver", "run", "point"])
    hist["best"] = hist["best"].astype(float)
    return _study_order(hist, read_cells(paths), "point").reset_index(drop=True)


def read_tracking(paths: str | Path | Sequence[str | Path]) -> pd.DataFrame:
    """The tracking stage's rows: problem, solver, run, spawn and the stored metrics."""
    rows = []
    for path in _paths(paths):
        with reading(_open, path) as con:
            for i, p, s, r, k, row in con.execute(
                "SELECT rowid, problem, solver, run, spawn, row FROM tracking ORDER BY rowid"
            ):
                where = (path, "tracking", "row", f"rowid={i}")
                flight = _loads(row, where, "an object of metrics", _flight)
                rows.append({"problem": p, "solver": s, "run": r, "spawn": k, **flight})
    return pd.DataFrame(rows)
