"""COCO-style analysis of a benchmark suite: runtimes to targets, ERT with bootstrap
intervals, runtime ECDFs per BBOB function group, fixed-budget errors and the ranking of
solvers with functions as blocks.

Everything is computed from a store's finished runs and their evaluation-exact
best-so-far histories (:func:`suite_data`), in *error* space (``best - f_opt``, the value
the IOH export writes as ``raw_y``), so a number here equals the one a tool computes from
``swarmpath export --format ioh`` (``tests/analysis/test_coco_ioh.py`` checks
``iohinspector`` to 1e-12).

- Targets: COCO's 51 error targets ``10**[2, 1.8, ..., -8]`` (:data:`TARGETS`); the
  tables show :data:`TABLE_TARGETS`.
- Runtime to a target: the evaluation count of the first history point whose error is
  ``<= target`` (``inf`` if never; :func:`hitting_times`, built on
  :func:`~._runtime.runtime_ecdf`).
- ERT (COCO's average runtime): the evaluations of all runs, an unsuccessful run counting
  its own total evaluations (``nfev``), divided by the number of successful runs. The
  instances of a function are pooled as runs, as COCO does. Interval: a *percentile
  bootstrap over runs* (runs resampled with replacement within each function, dimension
  and solver, ``n_boot`` resamples, a generator seeded by the cell (:func:`cell_rng`);
  the 2.5 and 97.5 percentiles,
  ``inf`` where the resamples have no success), not COCO's simulated restarts.
- Runtime ECDF (:func:`ecdf_table`): the share of (problem, run, target) triples reached
  within a budget, over all functions and per BBOB group (:data:`GROUPS`).
  :func:`log_target_share` is its limit for a continuum of log-uniform targets, which is
  what ``iohinspector.metrics.get_data_ecdf`` computes.
- Fixed budget (:func:`fixed_budget_table`): each run's error after ``b`` evaluations.
- Ranking (:func:`suite_ranking`): functions (x dimension) are the blocks; a run's
  scale-free score is ``log10`` of its final error clipped at the final target, and a
  run that reached the final target scores below every run that did not, earlier runs
  lower (``log10(target) - 1 + evals/nfev``); solvers are ranked on the median score per
  block, Friedman with the Nemenyi CD (:func:`~._ranking.ranking_table`).
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes

from planners.validation import InputError

from ..harness import suite_metadata
from ._drawing import color_of, ecdf_axes, ecdf_step, new_axes, solver_colors
from ._ranking import ranking_table
from ._runtime import runtime_ecdf

__all__ = [
    "TARGETS",
    "TABLE_TARGETS",
    "GROUPS",
    "suite_data",
    "hitting_times",
    "ert_table",
    "ecdf_table",
    "log_target_share",
    "errors_at",
    "fixed_budget_table",
    "suite_ranking",
    "suite_ecdf_plot",
    "budget_grid",
    "cell_rng",
]

#: 10^(-k/5) for k = 0..4, each the double nearest the exact value.
_FIFTHS = (1.0, 0.6309573444801932, 0.39810717055349726, 0.251188643150958, 0.15848931924611134)
#: COCO's 51 error targets, 10^2 down to 10^-8 in steps of 10^0.2 (easiest first): a decade
#: times a fifth, both exact doubles and one correctly rounded product, so the grid is the
#: same on every machine. (``10.0 ** np.linspace(2, -8, 51)`` is not: numpy 2.4's power
#: gives 10^-5 one ulp low, which dropped 1e-5 from the :data:`TABLE_TARGETS` lookups.)
TARGETS = np.array([float(f"1e{2 - k // 5}") * _FIFTHS[k % 5] for k in range(51)])
#: The targets a table shows.
TABLE_TARGETS = (1e1, 1e-1, 1e-3, 1e-5, 1e-8)
#: BBOB's five function groups (COCO's names) -> their function ids.
GROUPS = {
    "separable": (1, 2, 3, 4, 5),
    "low or moderate conditioning": (6, 7, 8, 9),
    "high conditioning, unimodal": (10, 11, 12, 13, 14),
    "multimodal, adequate global structure": (15, 16, 17, 18, 19),
    "multimodal, weak global structure": (20, 21, 22, 23, 24),
}
_KEYS = ["problem", "solver", "run"]
_CELL = ["function_id", "function_name", "dim", "solver"]


def _group_of(suite: pd.Series, fid: pd.Series) -> pd.Series:
    by_id = {f: g for g, ids in GROUPS.items() for f in ids}
    return pd.Series(
        [
            by_id.get(int(f), "other") if s == "BBOB" else "other"
            for s, f in zip(suite, fid, strict=True)
        ],
        index=fid.index,
    )


def suite_data(results: Any) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The finished runs of problems with a known optimum, with their suite identity, and
    their best-so-far error histories.

    Parameters
    ----------
    results : analysis.harness.Results
        What :func:`analysis.harness.load_results` gives (history included).

    Returns
    -------
    runs : DataFrame
        ``problem, solver, run, suite, function_id, function_name, dim, instance, group,
        nfev, budget, error`` (``group``: the BBOB group, ``"other"`` elsewhere).
    history : DataFrame
        ``problem, solver, run, nfev, error``: ``best - f_opt``, best so far, sorted.

    Raises
    ------
    InputError
        If no finished run has a known optimum.
    """
    runs = results.runs
    ok = runs[(runs["status"].astype(str) == "ok") & runs["f_opt"].notna()]
    if ok.empty:
        raise InputError("suite: no finished run of a problem with a known optimum (f_opt)")
    meta = suite_metadata(results).drop_duplicates("problem")
    cols = [*_KEYS, "nfev", "budget", "f_opt", "error"]
    ok = ok[cols].merge(meta, on="problem", how="inner")
    ok = ok.assign(group=_group_of(ok["suite"], ok["function_id"]), nfev=ok["nfev"].astype(float))
    h = results.history.merge(ok[[*_KEYS, "f_opt"]], on=_KEYS, how="inner")
    h = h.sort_values([*_KEYS, "nfev"], kind="stable")
    best = pd.to_numeric(h["best"], errors="coerce").fillna(np.inf).to_numpy(float)
    h = h.assign(error=best - h["f_opt"].to_numpy(float))  # as the IOH export subtracts
    h["error"] = h.groupby(_KEYS, sort=False)["error"].cummin()
    hist = h[[*_KEYS, "nfev", "error"]].reset_index(drop=True)
    order = [*_KEYS, "suite", "function_id", "function_name", "dim", "instance", "group"]
    return ok[[*order, "nfev", "budget", "error"]].reset_index(drop=True), hist


def hitting_times(
    runs: pd.DataFrame, history: pd.DataFrame, targets: Sequence[float] = TARGETS
) -> pd.DataFrame:
    """Each run's evaluations to each error target (``inf``: never reached), with the
    run's identity and its total ``nfev``: one row per (run, target)."""
    t = np.asarray(targets, dtype=float)
    hist = history.rename(columns={"error": "best"})
    first = runtime_ecdf(hist, {p: t for p in pd.unique(runs["problem"])})
    return first.merge(runs.drop(columns=["error", "budget"]), on=_KEYS, how="inner")


def ert_table(
    hits: pd.DataFrame, *, n_boot: int = 1000, seed: int = 2026, level: float = 0.95
) -> pd.DataFrame:
    """ERT per (function, dimension, solver, target), instances pooled as runs, with a
    percentile-bootstrap interval over the runs.

    Returns
    -------
    DataFrame
        ``function_id, function_name, dim, solver, target, runs, successes, ert,
        ert_low, ert_high`` (``inf`` where no run, or no resample, succeeded).
    """
    if not 0 < level < 1:
        raise InputError(f"ert_table: level must be in (0, 1), got {level!r}")
    q = ((1 - level) / 2, (1 + level) / 2)
    parts = []
    for key, g in hits.groupby(_CELL, sort=True):
        wide = g.pivot_table(index=_KEYS, columns="target", values="evaluations", aggfunc="first")
        nfev = g.drop_duplicates(_KEYS).set_index(_KEYS)["nfev"].reindex(wide.index)
        evals = wide.to_numpy(float)
        ok = np.isfinite(evals)
        charged = np.where(ok, evals, nfev.to_numpy(float)[:, None])
        n = len(evals)
        idx = cell_rng(seed, key).integers(0, n, size=(n_boot, n))
        with np.errstate(divide="ignore", invalid="ignore"):
            ert = np.where(ok.any(0), charged.sum(0) / ok.sum(0), np.inf)
            boot = charged[idx].sum(1) / ok[idx].sum(1)  # (n_boot, targets); x/0 = inf
        lo = np.quantile(boot, q[0], axis=0, method="lower")
        hi = np.quantile(boot, q[1], axis=0, method="higher")
        part = pd.DataFrame({"target": wide.columns.to_numpy(float), "runs": n})
        part = part.assign(successes=ok.sum(0), ert=ert, ert_low=lo, ert_high=hi)
        parts.append(part.assign(**dict(zip(_CELL, key, strict=True))))
    cols = [*_CELL, "target", "runs", "successes", "ert", "ert_low", "ert_high"]
    out = pd.concat(parts, ignore_index=True)[cols]
    order = [True, True, True, True, False]  # hardest target last
    return out.sort_values([*_CELL[:3], "solver", "target"], ascending=order)


def cell_rng(seed: int, key: tuple[Any, ...]) -> np.random.Generator:
    """The bootstrap generator of one (function_id, function_name, dim, solver) cell: from
    ``seed`` and the cell alone, so an interval never depends on the other cells."""
    fid, _, dim, solver = key
    return np.random.default_rng([int(seed), int(fid), int(dim), zlib.crc32(str(solver).encode())])


def budget_grid(top: float, per_decade: int = 10) -> np.ndarray:
    """Integer evaluation counts from 1 to ``top``, log-spaced (``per_decade`` a decade)."""
    n = max(int(np.ceil(np.log10(max(top, 1.0)) * per_decade)) + 1, 2)
    return np.unique(np.append(np.logspace(0.0, np.log10(max(top, 1.0)), n).astype(int), int(top)))


def _groups(frame: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """``("all functions", frame)``, then each BBOB group present."""
    out = [("all functions", frame)]
    present = set(frame["group"])
    return out + [(g, frame[frame["group"] == g]) for g in GROUPS if g in present]


def ecdf_table(hits: pd.DataFrame, budgets: Sequence[float]) -> pd.DataFrame:
    """Runtime ECDF: per (group, solver, budget) the share of (problem, run, target)
    triples whose target was reached within ``budget`` evaluations.

    Returns
    -------
    DataFrame
        ``group, solver, budget, share, triples``; ``group`` is ``"all functions"`` or a
        BBOB group.
    """
    b = np.asarray(budgets, dtype=float)
    parts = []
    for name, frame in _groups(hits):
        for solver, g in frame.groupby("solver", sort=True):
            e = np.sort(g["evaluations"].to_numpy(float))
            share = np.searchsorted(e, b, side="right") / max(e.size, 1)
            parts.append(
                pd.DataFrame({"group": name, "solver": solver, "budget": b, "share": share}).assign(
                    triples=e.size
                )
            )
    return pd.concat(parts, ignore_index=True)


def errors_at(runs: pd.DataFrame, history: pd.DataFrame, budgets: Sequence[int]) -> pd.DataFrame:
    """Each run's best-so-far error after each budget (``inf`` before its first point):
    ``runs``' columns (``error`` the final one) plus ``at`` and ``error_at``."""
    keys = runs[_KEYS]
    parts = []
    for b in budgets:
        h = history[history["nfev"] <= b]
        best = h.groupby(_KEYS, sort=False)["error"].min()
        got = best.reindex(pd.MultiIndex.from_frame(keys)).to_numpy(float)
        parts.append(runs.assign(at=int(b), error_at=np.where(np.isnan(got), np.inf, got)))
    return pd.concat(parts, ignore_index=True)


def log_target_share(
    runs: pd.DataFrame,
    history: pd.DataFrame,
    budgets: Sequence[int],
    lo: float = 1e-8,
    hi: float = 1e2,
) -> pd.DataFrame:
    """The runtime ECDF for a continuum of log-uniform targets in ``[lo, hi]``: per
    (solver, budget) the mean over runs of ``1 - clip((log10 e - log10 lo) / (log10 hi -
    log10 lo), 0, 1)``, ``e`` the run's error after ``budget`` evaluations (what
    ``iohinspector.metrics.get_data_ecdf`` computes with ``f_min=lo, f_max=hi``)."""
    at = errors_at(runs, history, budgets)
    with np.errstate(divide="ignore"):
        x = (np.log10(at["error_at"].to_numpy(float)) - np.log10(lo)) / np.log10(hi / lo)
    at = at.assign(share=1.0 - np.clip(x, 0.0, 1.0))
    g = at.groupby(["solver", "at"], sort=True)["share"].mean()
    return g.rename_axis(["solver", "budget"]).reset_index()


def fixed_budget_table(
    runs: pd.DataFrame, history: pd.DataFrame, budgets: Sequence[int]
) -> pd.DataFrame:
    """Error at fixed budgets per (function, dimension, solver, budget): ``runs``, the
    median and the quartiles of the runs' errors (instances pooled), ``solved_share``
    (error <= 1e-8)."""
    at = errors_at(runs, history, budgets)
    g = at.groupby([*_CELL, "at"], sort=True)["error_at"]
    out = pd.DataFrame(
        {
            "runs": g.size(),
            "error_median": g.median(),
            "error_q25": g.quantile(0.25),
            "error_q75": g.quantile(0.75),
            "solved_share": g.apply(lambda e: float((e <= TARGETS[-1]).mean())),
        }
    ).reset_index()
    return out.rename(columns={"at": "budget"})


def suite_ranking(
    runs: pd.DataFrame, history: pd.DataFrame, *, target: float = TARGETS[-1], alpha: float = 0.05
) -> pd.DataFrame:
    """:func:`~._ranking.ranking_table` with functions (x dimension) as blocks on the
    scale-free score of the module's docstring (lower is better); ``attrs["scores"]``
    holds each run's score."""
    first = hitting_times(runs, history, [target])
    reached = first["evaluations"].to_numpy(float)
    final = runs.set_index(_KEYS)["error"].reindex(pd.MultiIndex.from_frame(first[_KEYS]))
    clipped = np.log10(np.maximum(final.to_numpy(float), target))
    done = np.isfinite(reached)
    score = np.where(
        done, np.log10(target) - 1.0 + reached / first["nfev"].to_numpy(float), clipped
    )
    block = first["function_name"].astype(str)
    block = "f" + first["function_id"].astype(str) + " " + block + " " + first["dim"].astype(str)
    scores = first[["solver", "run", "instance"]].assign(problem=block + "-D", score=score)
    table = ranking_table(scores, "score", alpha=alpha, posthoc="nemenyi")
    table.attrs["scores"] = scores
    return table


def suite_ecdf_plot(
    hits: pd.DataFrame,
    group: str = "all functions",
    ax: Axes | None = None,
    *,
    colors: Mapping[str, str] | None = None,
) -> Axes:
    """The runtime ECDF of ``group`` (``"all functions"`` or a BBOB group): one step line
    per solver over its (problem, run, target) triples, from 1 to the largest budget."""
    frame = dict(_groups(hits)).get(group)
    if frame is None or frame.empty:
        raise InputError(f"suite_ecdf_plot: no runs in group {group!r}")
    ax = new_axes(ax)
    colors = solver_colors(pd.unique(hits["solver"])) if colors is None else colors
    top = float(hits["nfev"].max())
    for solver, g in frame.groupby("solver", sort=True):
        ecdf_step(
            ax, g["evaluations"].to_numpy(float), 1.0, top, str(solver), color_of(colors, solver)
        )
    n = frame["function_id"].nunique()
    title = f"{group}: {n} functions, {frame['target'].nunique()} targets"
    return ecdf_axes(ax, "share of (problem, run, target) triples", title)
