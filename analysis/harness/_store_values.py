"""The kinds of value every column of a store may hold, checked by SQL before anything is
read: a hand-edited store (text where a count belongs, two rows of one key) is refused in
one line naming the store, the table, the column, the row and the value. A run's history
is held to the store's limits (:data:`MAX_HISTORY_ROWS`, nfev from 0, non-decreasing, not
beyond the run's own) on write and on read."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from planners.validation import InputError, shown

__all__ = ["MAX_COUNT", "MAX_HISTORY_ROWS", "MAX_LABEL", "check_history"]


#: The largest count a store may hold (evaluations, iterations, run and point numbers):
#: 2**53, the largest integer every float holds exactly.
MAX_COUNT = 2**53

#: The most history rows one run may have. A history is kept at the improvements of the
#: best so far (plus its first and last point), so it has at most ``nfev + 1`` rows; the
#: largest budget of a shipped study is 100,000 evaluations, and a million strict
#: improvements in one run is beyond any study we know. Figures and tables read whole
#: histories, so this bounds what one run can make them do.
MAX_HISTORY_ROWS = 1_000_000

#: Most characters of a problem or solver name (a label is drawn in every figure: its
#: cost must not grow with a crafted name; the study file refuses longer ones too).
MAX_LABEL = 200

#: A UTC time as the claims record writes it (YYYY-MM-DDTHH:MM:SSZ).
_TIME = "[0-9][0-9][0-9][0-9]-[01][0-9]-[0-3][0-9]T[0-2][0-9]:[0-5][0-9]:[0-6][0-9]Z"

#: What each value kind of a column must be, as an SQL condition that selects a bad value
#: (``{c}`` is the column) and the words of the refusal.
_KINDS = {
    "text": ("typeof({c}) != 'text'", "expected text"),
    "label": (
        f"typeof({{c}}) != 'text' OR length({{c}}) NOT BETWEEN 1 AND {MAX_LABEL}",
        f"expected a name of 1 to {MAX_LABEL} characters",
    ),
    "text?": ("typeof({c}) NOT IN ('text', 'null')", "expected text or NULL"),
    "count": (
        f"typeof({{c}}) != 'integer' OR {{c}} < 0 OR {{c}} > {MAX_COUNT}",
        "expected an integer from 0 to 2**53",
    ),
    "count?": (
        f"typeof({{c}}) NOT IN ('integer', 'null') OR {{c}} < 0 OR {{c}} > {MAX_COUNT}",
        "expected NULL or an integer from 0 to 2**53",
    ),
    "real?": ("typeof({c}) NOT IN ('real', 'integer', 'null')", "expected a number or NULL"),
    "finite?": (
        "typeof({c}) NOT IN ('real', 'integer', 'null') OR {c} IN (9e999, -9e999)",
        "expected a finite number or NULL",
    ),
    "flag?": (
        "typeof({c}) NOT IN ('integer', 'null') OR ({c} IS NOT NULL AND {c} NOT IN (0, 1))",
        "expected 0, 1 or NULL",
    ),
    "seed": (
        "NOT ((typeof({c}) = 'text' AND length({c}) BETWEEN 1 AND 40 "
        "AND {c} NOT GLOB '*[^0-9]*') OR (typeof({c}) = 'integer' AND {c} >= 0))",
        "expected a seed (decimal digits, at most 40)",
    ),
    "status": (
        "typeof({c}) != 'text' OR ({c} != 'ok' AND {c} NOT LIKE 'failed%')",
        "expected 'ok' or 'failed: ...'",
    ),
    "value": ("typeof({c}) = 'blob'", "expected a number, text or NULL"),
    "digest": (
        "typeof({c}) != 'text' OR NOT ({c} = '' OR (length({c}) = 64 "
        "AND {c} NOT GLOB '*[^0-9a-f]*'))",
        "expected a sha256 digest (64 hex digits) or ''",
    ),
    "time": (f"typeof({{c}}) != 'text' OR {{c}} NOT GLOB '{_TIME}'", "expected a UTC time"),
    "time?": (
        f"typeof({{c}}) NOT IN ('text', 'null') OR {{c}} NOT GLOB '{_TIME}'",
        "expected a UTC time or NULL",
    ),
    "flag": ("typeof({c}) != 'integer' OR {c} NOT IN (0, 1)", "expected 0 or 1"),
}

#: Per table: the columns that name a row in a refusal, and each column's value kind.
_COLUMNS: dict[str, tuple[str, dict[str, str]]] = {
    "meta": ("key", {"key": "text", "value": "text"}),
    "cells": (
        "rowid",
        {
            **{k: "label" for k in ("problem", "solver")},
            **{k: "text" for k in ("hash", "kind", "config", "metrics")},
        },
    ),
    "runs": (
        "id",
        {
            "problem": "label",
            "solver": "label",
            "run": "count",
            "seed": "seed",
            "status": "status",
            "fun": "real?",
            "f_opt": "finite?",
            "nfev": "count?",
            "nit": "count?",
            "budget": "count?",
            "wall_time_s": "finite?",
            "success": "flag?",
            "message": "text?",
            "x": "text?",
            "extra": "text?",
            "initial": "text?",
            "code": "text?",
        },
    ),
    "metrics": ("run_id, name", {"run_id": "count", "name": "text", "value": "value"}),
    "history": (
        "run_id, point",
        {"run_id": "count", "point": "count", "nfev": "count", "best": "real?"},
    ),
    "tracking": (
        "rowid",
        {"problem": "label", "solver": "label", "run": "count", "spawn": "count", "row": "text"},
    ),
    "claims": (
        "study",
        {
            "study": "text",
            "digest": "digest",
            "recorded_at": "time",
            "first_run_at": "time?",
            "after_results": "flag",
        },
    ),
    "claim_amendments": (
        "rowid",
        {"study": "text", "digest": "digest", "amended_at": "time"},
    ),
}

#: Tables a store may lack (it was written before them): absent, they are not checked.
_OPTIONAL = {"claims", "claim_amendments"}

#: Per table: the columns no two rows may share (SQLite's keys hold them in a store that
#: swarmpath wrote; a hand-made table may lack the key).
_KEYS = {
    "cells": "problem, solver",
    "runs": "problem, solver, run",
    "metrics": "run_id, name",
    "tracking": "problem, solver, run, spawn",
    "claims": "study",
}


def _bad(path: Any, table: str, column: str, row: str, problem: str, value: Any) -> InputError:
    """The one-line refusal of a stored value."""
    return InputError(
        f"--db {path}: table {table}, column {column}, row {row}: {problem}, got {shown(value)}"
    )


def _row(key: str, values: Sequence[Any]) -> str:
    return ", ".join(f"{k}={shown(v)}" for k, v in zip(key.split(", "), values, strict=True))


def _check_values(con: Any, path: Any) -> None:
    """Refuse a store with a value of the wrong kind in any column, or two rows of one key
    (one line naming the store, table, column, row and value)."""
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    for table, (key, columns) in _COLUMNS.items():
        if table in _OPTIONAL and table not in tables:
            continue
        bad = {c: _KINDS[k][0].format(c=c) for c, k in columns.items()}
        where = " OR ".join(f"({b})" for b in bad.values())
        cols = ", ".join(columns)
        row = con.execute(f"SELECT {key}, {cols} FROM {table} WHERE {where} LIMIT 1").fetchone()
        if row is not None:
            nkey = len(key.split(", "))
            for i, (c, kind) in enumerate(columns.items()):
                value = row[nkey + i]
                one = con.execute(f"SELECT {bad[c]} FROM (SELECT ? AS {c})", (value,))
                if one.fetchone()[0]:
                    raise _bad(path, table, c, _row(key, row[:nkey]), _KINDS[kind][1], value)
            raise _bad(path, table, "?", _row(key, row[:nkey]), "a bad value", row[nkey:])
    for table, key in _KEYS.items():
        if table in _OPTIONAL and table not in tables:
            continue
        row = con.execute(
            f"SELECT {key} FROM {table} GROUP BY {key} HAVING count(*) > 1 LIMIT 1"
        ).fetchone()
        if row is not None:
            raise _bad(path, table, key, _row(key, row), "two rows of one key", row)
    _check_histories(con, path)


def _history_problem(nfev: np.ndarray, run_nfev: Any) -> str | None:
    """What is wrong with a history's evaluation counts, or None."""
    if nfev.size > MAX_HISTORY_ROWS:
        return f"{nfev.size:,} history rows, more than the store's limit of {MAX_HISTORY_ROWS:,}"
    if not nfev.size:
        return None
    if nfev[0] < 0 or np.any(np.diff(nfev) < 0):
        return "history nfev must be non-decreasing from 0"
    if run_nfev is None:
        return "a history without the run's nfev"
    if nfev[-1] > run_nfev:
        return f"the history reaches nfev = {int(nfev[-1])}, beyond the run's nfev = {run_nfev}"
    return None


def check_history(path: Any, key: tuple[str, str, int], nfev: np.ndarray, run_nfev: Any) -> None:
    """Refuse to store a run ``key`` (problem, solver, run) whose history's evaluation
    counts ``nfev`` are beyond the store's limits, in one line naming the run."""
    problem = _history_problem(nfev, run_nfev)
    if problem is not None:
        p, s, r = key
        raise InputError(f"--db {path}: run {r} of ({shown(p)}, {shown(s)}): {problem}; not stored")


#: Per run: its history's rows, first and last point and largest nfev, beside the run's
#: own nfev; the first run beyond the limits (one pass over the history).
_HISTORY_RUNS = (
    "SELECT h.run_id, h.n, h.lo, h.hi, h.top, r.id, r.nfev FROM (SELECT run_id, "
    "count(*) AS n, min(point) AS lo, max(point) AS hi, max(nfev) AS top FROM history "
    "GROUP BY run_id) h LEFT JOIN runs r ON r.id = h.run_id WHERE h.n > ? OR h.lo != 0 "
    "OR h.hi != h.n - 1 OR r.id IS NULL OR r.nfev IS NULL OR h.top > r.nfev LIMIT 1"
)

#: A point whose nfev is below the one before it; points are 0 to n - 1 (checked by
#: ``_HISTORY_RUNS`` first), so each row meets the next through the key.
_HISTORY_ORDER = (
    "SELECT a.run_id, b.point, b.nfev, a.nfev FROM history a JOIN history b "
    "ON b.run_id = a.run_id AND b.point = a.point + 1 WHERE b.nfev < a.nfev LIMIT 1"
)


def _check_histories(con: Any, path: Any) -> None:
    """Refuse a history beyond the store's limits (one line naming store, table, run)."""
    row = con.execute(_HISTORY_RUNS, (MAX_HISTORY_ROWS,)).fetchone()
    if row is not None:
        run_id, n, lo, hi, top, rid, nfev = row
        if n > MAX_HISTORY_ROWS:
            problem = f"{n:,} rows, more than the store's limit of {MAX_HISTORY_ROWS:,}"
        elif lo != 0 or hi != n - 1:
            problem = f"points must be 0 to {n} - 1, got {lo} to {hi}"
        else:
            problem = f"nfev reaches {top}, beyond the run's nfev ({nfev})"
        raise _bad_history(con, path, run_id, problem)
    row = con.execute(_HISTORY_ORDER).fetchone()
    if row is not None:
        run_id, point, nfev, before = row
        problem = f"nfev must be non-decreasing, got {before} then {nfev} at point {point}"
        raise _bad_history(con, path, run_id, problem)


def _bad_history(con: Any, path: Any, run_id: int, problem: str) -> InputError:
    """The one-line refusal of run ``run_id``'s history."""
    key = con.execute("SELECT problem, solver, run FROM runs WHERE id = ?", (run_id,)).fetchone()
    which = "no such run" if key is None else f"run {key[2]} of ({shown(key[0])}, {shown(key[1])})"
    return InputError(f"--db {path}: table history, run_id={run_id} ({which}): {problem}")
