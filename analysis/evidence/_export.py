"""Export runs and convergence histories for other tools: IOHprofiler folders, tidy CSV.

Both functions are pure with respect to the store: they take the ``runs`` and ``history``
frames (as the store's readers return them, or built by hand) and write files, nothing
else.

IOHprofiler format
------------------
:func:`export_ioh` writes what ``ioh.logger.Analyzer`` writes and what IOHanalyzer and
``iohinspector.DataManager.add_folder`` read, one folder per solver::

    OUT/SOLVER/IOHprofiler_f3_Rastrigin.json              meta data of (solver, function)
    OUT/SOLVER/data_f3_Rastrigin/IOHprofiler_f3_DIM10.dat  one block per run

``SOLVER`` is the solver's label made file-safe (``analysis.evidence._output_paths.slug``: ASCII
letters, digits and ``._+-``, never ``.`` or ``..``), distinct per solver (``_2``, ...):
every file lies under ``OUT``, whatever a store names its solvers.

The JSON file lists, per dimension (a *scenario*), every run's instance, evaluations and
best value, in the order of the blocks in the ``.dat`` file. Each block is the header line
``evaluations raw_y`` and one row per improvement of the best-so-far value, at the
evaluation that made it (the solvers' histories are exact to the evaluation, so the first
row is the first evaluation's value), plus a row at the run's last evaluation when that was
no improvement: with the value of that evaluation (the run's ``extra["last_fun"]``) when the
store knows it, as ``ioh``'s logger writes it, else the best so far. Like ``ioh``'s logger,
``raw_y`` is the value *minus* the problem's ``f_opt`` when it is known (its precision; the
raw value otherwise). The same runs logged by ``ioh.logger.Analyzer`` give the same rows
(``tests/analysis/test_ioh_golden.py``).

Readers split the blocks of a ``.dat`` file at ``evaluations == 1`` (iohinspector) or at
the header lines (IOHanalyzer). Only a history that does not start at the first evaluation
(a store written before the histories were exact, a user's solver reporting after each
batch) gets a first row ``1 Inf`` (nothing reached yet), so its block is still split there
and no target counts as reached before the solver reported it.

Problem identity
----------------
A problem's ``suite`` and ``function_id`` (:func:`analysis.harness.suite_metadata`, from
its kind's ``suite_entry``) depend on the problem alone, never on store order or on what
else is exported. IOHanalyzer and iohinspector group data by function id alone (the
``suite`` field is kept beside it), so the suites' id ranges are disjoint, and below 2**16
(iohinspector keeps ids as 16-bit integers):

- ``BBOB``, 1..24: COCO's function ids, as ``ioh`` logs its own suite.
- ``swarmpath-functions``, 101..104: sphere 101, rosenbrock 102, rastrigin 103, griewank
  104; ``instance`` and ``dim`` as the study gives them.
- ``swarmpath-scenarios``, 1010..1042: a shipped scene with its shipped content and no
  margin, by name (paper 1010, single-disk 1020, corridor 1030, cluttered 1040) plus 0, 1,
  2 for the fitness ``paper``, ``penalty``, ``feasible-first``.
- ``swarmpath-scenarios``, 2000..59999: any other scene, ``2000 + sha256(identity) %
  58000`` of its name, content digest, fitness and margin.
- ``swarmpath-KIND``, 60000..64999: a kind without its own ids, ``60000 +
  sha256(identity) % 5000``.

Two different problems that would share ``(suite, function_id, dim, instance)`` (a hash
collision) are refused, never merged. Each suite's files lie beside the others' in a
solver's folder and name their suite in the JSON ``suite`` field.

CSV format
----------
:func:`export_csv` writes one row per history point with the columns ``CSV_COLUMNS``:
the problem's ``suite, function_id, function_name, instance, dim``, the run's
``problem, solver, run, budget`` (the study's ``max_nfev``), and ``evaluations, best``
(the best-so-far value), ``f_opt`` and ``error = best - f_opt`` (empty where the optimum
is unknown).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from planners.validation import InputError, json_scalar, shown

from ._output_paths import inside, slug, unique_slugs

__all__ = ["export_ioh", "export_csv", "IOH_VERSION", "CSV_COLUMNS"]

#: The ``ioh`` version whose ``Analyzer`` output :func:`export_ioh` reproduces.
IOH_VERSION = "0.4.2"

RUN_KEYS = ["problem", "solver", "run"]
_RUN_COLUMNS = ("problem", "solver", "run", "fun", "f_opt", "status")
_META_COLUMNS = ("function_id", "function_name", "dim", "instance")
#: Columns a run may have; absent, the export writes its default (see export_ioh).
_OPTIONAL_COLUMNS = ("nfev", "x", "extra")
_HISTORY_COLUMNS = ("problem", "solver", "run", "nfev", "best")
_CSV_RUN = ("dim", "suite", "function_id", "function_name", "instance", "f_opt", "budget")

#: The columns of :func:`export_csv`, one row per history point.
CSV_COLUMNS = (
    "suite", "function_id", "function_name", "instance", "dim", "problem",
    "solver", "run", "budget", "evaluations", "best", "f_opt", "error",
)  # fmt: skip


def _require(frame: Any, columns: tuple[str, ...], what: str) -> None:
    if not isinstance(frame, pd.DataFrame):
        raise InputError(f"{what}: must be a pandas DataFrame, got {type(frame).__name__}")
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise InputError(
            f"{what}: missing column(s) {', '.join(missing)} (has {shown(list(frame.columns))})"
        )


def _safe(text: str) -> str:
    """A file-name-safe form of a solver or function name (ASCII letters, digits and
    ``._+-``; never ``.``, ``..``, a separator or a control character)."""
    return slug(str(text), keep="+", default="unnamed")


def _ok_runs(runs: pd.DataFrame, columns: tuple[str, ...]) -> pd.DataFrame:
    """The finished runs (``status == "ok"``), checked for duplicate keys."""
    _require(runs, columns, "runs")
    ok = runs[runs["status"].astype(str) == "ok"].copy()
    dup = ok.duplicated(RUN_KEYS)
    if dup.any():
        key = tuple(ok.loc[dup, RUN_KEYS].iloc[0])
        raise InputError(f"runs: duplicate run {shown(key)} (problem, solver, run)")
    return ok


def _history(history: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """The history of the given runs, sorted by run and evaluations, best-so-far enforced."""
    _require(history, _HISTORY_COLUMNS, "history")
    h = history.loc[:, list(_HISTORY_COLUMNS)].merge(runs[RUN_KEYS], on=RUN_KEYS, how="inner")
    h = h.sort_values([*RUN_KEYS, "nfev"], kind="stable").reset_index(drop=True)
    nfev = h["nfev"].to_numpy()
    if h.empty:
        return h.assign(nfev=nfev.astype(np.int64))
    if not np.all(np.isfinite(nfev.astype(float))) or np.any(nfev < 1):
        raise InputError("history: nfev must be evaluation counts >= 1")
    h["nfev"] = nfev.astype(np.int64)
    # The format wants best-so-far values (a history of current values is made one); NaN,
    # no value found, ranks worst as in the solvers.
    h["best"] = pd.to_numeric(h["best"], errors="coerce").fillna(np.inf)
    h["best"] = h.groupby(RUN_KEYS, sort=False)["best"].cummin()
    have = set(map(tuple, h[RUN_KEYS].drop_duplicates().itertuples(index=False)))
    lacking = [k for k in map(tuple, runs[RUN_KEYS].itertuples(index=False)) if k not in have]
    if lacking:
        raise InputError(f"history: no points for the run {shown(lacking[0])}")
    return h


def _unfit_cells(ok: pd.DataFrame, history: pd.DataFrame) -> dict[tuple[Any, Any], str]:
    """The cells (problem, solver) of ``ok`` the format cannot hold, with the reason: a
    history point at fewer than 1 evaluation (or none counted), or a run without history."""
    h = history.loc[:, list(_HISTORY_COLUMNS)].merge(ok[RUN_KEYS], on=RUN_KEYS, how="inner")
    nfev = pd.to_numeric(h["nfev"], errors="coerce").to_numpy(float)
    bad = h[~(np.isfinite(nfev) & (nfev >= 1))]
    unfit = {
        (p, s): "history points at fewer than 1 evaluation"
        for p, s in bad[["problem", "solver"]].drop_duplicates().itertuples(index=False)
    }
    have = set(map(tuple, h[RUN_KEYS].drop_duplicates().itertuples(index=False)))
    for p, s, r in ok[RUN_KEYS].itertuples(index=False):
        if (p, s, r) not in have:
            unfit.setdefault((p, s), f"run {r} has no history")
    return unfit


def _block(evals: np.ndarray, y: np.ndarray, end: int, last: float | None = None) -> str:
    """One run's block, as ioh writes it: the header, ``1 Inf`` only if the history starts
    later, a row per improvement, and a row at the run's last evaluation ``end`` when that
    was none (its value ``last`` when known, else the best so far)."""
    keep = np.ones(evals.size, dtype=bool)
    keep[1:] = y[1:] < y[:-1]  # the rows where the best-so-far improves
    rows = ["evaluations raw_y"]
    if evals[0] > 1:
        rows.append("1 Inf")
    rows += [f"{int(e)} {_number(v)}" for e, v in zip(evals[keep], y[keep], strict=True)]
    if end > evals[keep][-1]:
        rows.append(f"{end} {_number(y[-1] if last is None else last)}")
    return "\n".join(rows) + "\n"


def _last(row: Any) -> float | None:
    """The value of the run's last evaluation, when the store has it (``extra``)."""
    extra = row.extra
    if isinstance(extra, str):
        try:
            extra = json.loads(extra)
        except ValueError:
            return None
    value = extra.get("last_fun") if isinstance(extra, Mapping) else None
    try:
        return None if value is None else float(value)
    except (TypeError, ValueError):
        return None


def _number(v: float) -> str:
    """A value as IOHanalyzer (R) and iohinspector (polars) both read it, exactly."""
    v = float(v)
    if math.isfinite(v):
        return repr(v)
    return "NaN" if math.isnan(v) else ("Inf" if v > 0 else "-Inf")


def _position(x: Any) -> list[Any]:
    """The best position as a JSON list (``[]`` when unknown)."""
    if isinstance(x, str):
        try:
            x = json.loads(x)
        except ValueError:
            return []
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return []
    return [json_scalar(float(v)) for v in np.ravel(np.asarray(x, dtype=float))]


def _info(algorithm_info: str | Mapping[str, str] | None, solver: str) -> str:
    if algorithm_info is None:
        return f"swarmpath {solver}"
    if isinstance(algorithm_info, str):
        return algorithm_info
    return str(algorithm_info.get(solver, f"swarmpath {solver}"))


def _check_meta(ok: pd.DataFrame, suite: str) -> None:
    """Make the runs' ``function_id, dim, instance`` integers and ``suite`` text (``suite``
    where missing; in place), and check that no solver gives one function id two names and
    that no function id is in two suites."""
    for col in ("function_id", "dim", "instance"):
        values = pd.to_numeric(ok[col], errors="coerce")
        if values.isna().any() or (values != values.round()).any():
            raise InputError(f"runs: {col} must be integers, got {shown(ok[col].tolist())}")
        ok[col] = values.astype(np.int64)
    given = ok["suite"] if "suite" in ok.columns else pd.Series(pd.NA, index=ok.index)
    ok["suite"] = given.where(given.notna() & (given.astype(str) != ""), suite).astype(str)
    for col, what in (("function_name", "more than one name"), ("suite", "in two suites")):
        many = ok.groupby(["solver", "function_id"])[col].nunique()
        if (many > 1).any():
            solver, fid = many[many > 1].index[0]
            raise InputError(f"runs: solver {solver!r}, function_id {fid}: {what}")


def _raw_blocks(ok: pd.DataFrame, hist: pd.DataFrame) -> dict[Any, pd.DataFrame]:
    """Each run's history with ``raw_y`` (best-so-far minus the known ``f_opt``), by run key;
    the runs get their shift as the column ``ioh_shift`` (in place)."""
    f_opt = pd.to_numeric(ok["f_opt"], errors="coerce").to_numpy(dtype=float)
    ok["ioh_shift"] = np.where(np.isfinite(f_opt), f_opt, 0.0)
    hist = hist.merge(ok[[*RUN_KEYS, "ioh_shift"]], on=RUN_KEYS, how="left")
    hist["raw_y"] = hist["best"].to_numpy(dtype=float) - hist["ioh_shift"].to_numpy()
    return {k: g for k, g in hist.groupby(RUN_KEYS, sort=False)}


def _run_block(row: Any, g: pd.DataFrame) -> tuple[str, dict[str, Any]]:
    """One run's ``.dat`` block and its entry in the JSON file's ``runs``."""
    evals = g["nfev"].to_numpy()
    y = g["raw_y"].to_numpy(dtype=float)
    n_evals = pd.to_numeric(row.nfev, errors="coerce")  # None: not given
    n_evals = int(evals[-1]) if pd.isna(n_evals) else max(int(n_evals), evals[-1])
    last = _last(row)
    block = _block(evals, y, n_evals, None if last is None else last - float(row.ioh_shift))
    best_y = float(row.fun) - float(row.ioh_shift)
    hit = np.flatnonzero(y <= best_y)
    meta = {
        "instance": int(row.instance),
        "evals": int(n_evals),
        "best": {
            "evals": int(evals[hit[0]] if hit.size else evals[-1]),
            "y": json_scalar(best_y),
            "x": _position(row.x),
        },
    }
    return block, meta


def _write_scenario(
    folder: Path, rel: str, dim: int, scen: pd.DataFrame, blocks: dict[Any, pd.DataFrame]
) -> tuple[Path, dict[str, Any]]:
    """Write the ``.dat`` file of one (solver, function, dimension); its path and its
    scenario entry in the JSON file."""
    text, meta_runs = [], []
    for row in scen.itertuples(index=False):
        block, meta = _run_block(row, blocks[(row.problem, row.solver, row.run)])
        text.append(block)
        meta_runs.append(meta)
    path = folder / rel
    path.write_text("".join(text), encoding="utf-8")
    return path, {"dimension": dim, "path": rel, "runs": meta_runs}


def export_ioh(
    runs: pd.DataFrame,
    history: pd.DataFrame,
    out_dir: str | Path,
    *,
    algorithm_info: str | Mapping[str, str] | None = None,
    suite: str = "unknown_suite",
    skipped: list[str] | None = None,
) -> list[Path]:
    """Write runs and histories as IOHprofiler data (see the module docstring).

    Parameters
    ----------
    runs : DataFrame
        One row per run: ``problem, solver, run, fun, f_opt, status`` and the problem's
        ``function_id`` (int), ``function_name`` (str), ``dim`` (int), ``instance`` (int);
        optional ``nfev`` (the run's evaluations; default: its history's last point) and
        ``x`` (the best position; default ``[]``) and ``suite`` (default: ``suite``). The
        ids of :func:`analysis.harness.suite_metadata` are stable (see the module
        docstring). Only runs with ``status == "ok"`` are written.
    history : DataFrame
        ``problem, solver, run, nfev, best``: the best-so-far value after ``nfev``
        evaluations, at least one point per written run.
    out_dir : path-like
        Created if needed; one sub-folder per solver (files there are overwritten).
    algorithm_info : str or mapping solver -> str, optional
        The ``algorithm.info`` field (default ``"swarmpath SOLVER"``).
    suite : str, default "unknown_suite"
        The ``suite`` field of runs without a ``suite`` (``ioh`` writes
        ``"unknown_suite"`` for a problem outside a suite).
    skipped : list of str, optional
        If given, a cell (problem, solver) the format cannot hold (a run without history,
        a history point at fewer than 1 evaluation) is left out and named here, one entry
        per cell, instead of refusing the export.

    Returns
    -------
    list of Path
        The files written, JSON files first.

    Raises
    ------
    InputError
        On a missing column, a duplicate run, a run without history, a function id with two
        names or in two suites for one solver, or bad evaluation counts.
    """
    ok = _ok_runs(runs, _RUN_COLUMNS + _META_COLUMNS)
    ok = ok.assign(**{c: None for c in _OPTIONAL_COLUMNS if c not in ok.columns})
    if skipped is not None:
        _require(history, _HISTORY_COLUMNS, "history")
        unfit = _unfit_cells(ok, history)
        skipped += [f"solver {shown(s)} on {shown(p)}: {why}" for (p, s), why in unfit.items()]
        cell = pd.Series(list(zip(ok["problem"], ok["solver"], strict=True)), index=ok.index)
        ok = ok[~cell.isin(list(unfit))]
    hist = _history(history, ok)
    out = Path(out_dir)
    _check_meta(ok, suite)
    blocks = _raw_blocks(ok, hist)

    written_json: list[Path] = []
    written_dat: list[Path] = []
    ok = ok.sort_values(["solver", "function_id", "dim", "instance", "problem", "run"])
    folders = unique_slugs(pd.unique(ok["solver"].astype(str)), make=_safe)
    for (solver, fid), cell in ok.groupby(["solver", "function_id"], sort=False):
        fname = str(cell["function_name"].iloc[0])
        stem = f"f{fid}_{_safe(fname)}"
        folder = inside(out, out / folders[str(solver)])  # a solver's own folder, in out
        (folder / f"data_{stem}").mkdir(parents=True, exist_ok=True)
        scenarios = []
        for dim, scen in cell.groupby("dim", sort=True):
            rel = f"data_{stem}/IOHprofiler_f{fid}_DIM{dim}.dat"
            path, scenario = _write_scenario(folder, rel, int(dim), scen, blocks)
            written_dat.append(path)
            scenarios.append(scenario)
        meta = {
            "version": IOH_VERSION,
            "suite": str(cell["suite"].iloc[0]),
            "function_id": int(fid),
            "function_name": fname,
            "maximization": False,
            "algorithm": {"name": str(solver), "info": _info(algorithm_info, str(solver))},
            "attributes": ["evaluations", "raw_y"],
            "scenarios": scenarios,
        }
        path = folder / f"IOHprofiler_{stem}.json"
        path.write_text(json.dumps(meta, indent="\t"), encoding="utf-8")
        written_json.append(path)
    return written_json + written_dat


def export_csv(runs: pd.DataFrame, history: pd.DataFrame, path: str | Path) -> pd.DataFrame:
    """Write the histories as one tidy CSV, a row per history point (see ``CSV_COLUMNS``).

    Parameters
    ----------
    runs : DataFrame
        ``problem, solver, run, status, dim`` and, optionally, the problem's ``suite``,
        ``function_id``, ``function_name``, ``instance`` (as
        :func:`analysis.harness.suite_metadata` gives them), ``f_opt`` and ``budget`` (empty
        where missing); only runs with ``status == "ok"`` are written.
    history : DataFrame
        ``problem, solver, run, nfev, best`` (best-so-far value after ``nfev`` evaluations).
    path : path-like
        The CSV file (overwritten).

    Returns
    -------
    DataFrame
        What was written: the columns ``CSV_COLUMNS``, ``error = best - f_opt`` where
        ``f_opt`` is known (empty otherwise).
    """
    ok = _ok_runs(runs, ("problem", "solver", "run", "status", "dim"))
    ok = ok.assign(**{c: pd.NA for c in _CSV_RUN if c not in ok.columns})
    _require(history, _HISTORY_COLUMNS, "history")
    h = history.loc[:, list(_HISTORY_COLUMNS)].merge(
        ok[[*RUN_KEYS, *_CSV_RUN]], on=RUN_KEYS, how="inner"
    )
    h = h.sort_values([*RUN_KEYS, "nfev"], kind="stable").rename(columns={"nfev": "evaluations"})
    f_opt = pd.to_numeric(h["f_opt"], errors="coerce")
    h["f_opt"] = f_opt.where(np.isfinite(f_opt.astype(float)))
    h["error"] = pd.to_numeric(h["best"], errors="coerce") - h["f_opt"]
    for col in ("function_id", "instance", "budget"):
        h[col] = pd.to_numeric(h[col], errors="coerce").astype("Int64")
    tidy = h[list(CSV_COLUMNS)].reset_index(drop=True)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    tidy.to_csv(path, index=False, float_format=None)
    return tidy
