"""What ``table``, ``plot`` and ``export`` read: the runs of one or more stores, with the
metrics their problem kinds declare, which rows are stale, and suite metadata.

The commands stay thin; this module is the library side they call.
"""

from __future__ import annotations

import glob
import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from planners import problem_kind
from planners.validation import InputError, shown

from ._fingerprint import current_fingerprint
from ._reading import metric_types, read_cells, read_history, read_runs

__all__ = ["Results", "load_results", "expand_stores", "stale_mask", "suite_metadata"]


def expand_stores(patterns: Sequence[str | Path]) -> list[Path]:
    """Store paths from ``--db`` values: plain paths, or glob patterns (``runs/*.db``)."""
    out: list[Path] = []
    for pattern in patterns:
        text = str(pattern)
        if any(ch in text for ch in "*?["):
            found = sorted(glob.glob(text))
            if not found:
                raise InputError(f"--db {shown(text)}: no store matches the pattern")
            out += [Path(f) for f in found]
        else:
            out.append(Path(text))
    return list(dict.fromkeys(out))


@dataclass(frozen=True)
class Results:
    """Runs, histories and cells of one or more stores (see :func:`load_results`)."""

    runs: pd.DataFrame
    history: pd.DataFrame
    cells: pd.DataFrame
    stores: tuple[Path, ...]

    @property
    def metrics(self) -> dict[str, dict[str, Any]]:
        """Declared metrics: name -> ``{"type", "lower_is_better"}``."""
        return metric_types(self.cells)

    def lower_is_better(self, metric: str) -> bool:
        """The direction of ``metric``: declared by its problem kind, ``fun`` lower."""
        decl = self.metrics.get(metric)
        if decl is None or decl.get("lower_is_better") is None:
            return True
        return bool(decl["lower_is_better"])


def load_results(patterns: Sequence[str | Path], *, history: bool = True) -> Results:
    """Read the stores named by ``patterns`` (see :func:`expand_stores`).

    Raises
    ------
    InputError
        No finished run, an unreadable store, or conflicting duplicate runs.
    """
    stores = expand_stores(patterns)
    runs = read_runs(stores)
    if runs.empty:
        raise InputError(f"--db {', '.join(map(str, stores))}: holds no finished runs")
    hist = read_history(stores) if history else pd.DataFrame()
    return Results(runs, hist, read_cells(stores), tuple(stores))


def stale_mask(results: Results) -> pd.Series:
    """Which stored runs were computed by code other than today's: their ``code``
    fingerprint differs from the one today's source of the packages it names gives.

    Nothing the store names is imported or built (see :mod:`analysis.harness._fingerprint`): a
    fingerprint this version cannot recompute (another format, a package no longer
    installed) leaves its runs unmarked.
    """
    codes = results.runs["code"]
    today = {c: current_fingerprint(c) for c in codes.dropna().unique() if isinstance(c, str)}
    now = codes.map(lambda c: today.get(c) if isinstance(c, str) else None)
    ok = results.runs["status"].eq("ok")
    return ok & now.notna() & (now != codes)


def suite_metadata(results: Results) -> pd.DataFrame:
    """Per problem: ``suite``, ``function_id``, ``function_name``, ``dim``, ``instance`` as
    its kind names them for suites (``suite_entry``).

    Ids never depend on store order or on what else is in the stores: a kind without its
    own ids gets suite ``swarmpath-KIND`` and ``60000 + sha256(identity) % 5000`` (names
    default to the problem's, dimensions to the length of ``x``).

    Raises
    ------
    InputError
        Two different problems with one ``(suite, function_id, dim, instance)``.
    """
    # The problem's own dimension: the shortest x (a refined polish's x is longer).
    x_dim = results.runs.groupby("problem")["x"].agg(
        lambda xs: min((len(v) for v in xs if v is not None), default=None)
    )
    rows = []
    for cell in results.cells.drop_duplicates("problem").itertuples(index=False):
        ident = {k: v for k, v in cell.config["problem"].items() if k != "kind"}
        try:
            entry = problem_kind(cell.kind).suite_entry(ident)
        except (InputError, KeyError):
            entry = {}
        n = x_dim.get(cell.problem)
        text = json.dumps({"kind": cell.kind, **ident}, sort_keys=True, default=str)
        rows.append(
            {
                "problem": cell.problem,
                "suite": entry.get("suite") or f"swarmpath-{cell.kind}",
                "function_id": entry.get("function_id") or _hashed_id(text),
                "function_name": entry.get("function_name") or cell.problem,
                "dim": entry.get("dim") or (int(n) if n is not None and n == n else 0),
                "instance": entry.get("instance") or 0,
                "identity": text,
            }
        )
    meta = pd.DataFrame(rows)
    key = ["suite", "function_id", "dim", "instance"]
    clash = meta.groupby(key)["identity"].transform("nunique") > 1
    if clash.any():
        a, b = meta.loc[clash, "problem"].iloc[:2]
        raise InputError(f"problems {a!r} and {b!r} differ but get one suite id {key}")
    return meta.drop(columns="identity").assign(function_id=meta["function_id"].astype(np.int64))


def _hashed_id(identity: str) -> int:
    """A stable id from a problem's identity, above every kind's own ids (below 2**16)."""
    return 60000 + int(hashlib.sha256(identity.encode()).hexdigest(), 16) % 5000
