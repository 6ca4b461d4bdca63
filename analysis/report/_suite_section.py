"""The COCO-style suite report: runtime ECDFs over all functions and per BBOB group, ERT
per target with bootstrap intervals, errors at fixed budgets and the ranking with its
Nemenyi critical difference (the numbers of :mod:`analysis.evidence._coco`).

- :func:`suite_report`: ``swarmpath report bbob --db STORE ... --out DIR`` writes
  ``DIR/README.md``, the figures and the CSV tables for every solver in the stores.
- :class:`SuiteSection`: the paper report's BBOB section (the ``paper-bbob`` study).
- :class:`BaselinesSection`: the function baselines (``baselines-10d``) after the function
  section: final errors, ERT and the ranking on the four functions.

Every CSV is one rectangular table (``pandas.read_csv`` reads it back).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from planners.validation import InputError

from ..evidence import (
    GROUPS,
    TABLE_TARGETS,
    TARGETS,
    budget_grid,
    critical_difference_plot,
    ecdf_table,
    ert_table,
    fixed_budget_table,
    hitting_times,
    ranking_frame,
    solver_colors,
    suite_data,
    suite_ecdf_plot,
    suite_ranking,
    to_csv,
    to_markdown,
)
from ..harness import Results, load_results
from ._figures import save
from ._inputs import ReportInputs, StudyRun, span, words
from ._sections import Rendered

__all__ = ["SuiteSection", "BaselinesSection", "suite_report", "SuiteEvidence"]


@dataclass(frozen=True)
class SuiteEvidence:
    """Every table of a suite report, computed once from the stores' frames."""

    runs: pd.DataFrame
    history: pd.DataFrame
    hits: pd.DataFrame
    ert: pd.DataFrame
    ecdf: pd.DataFrame
    fixed: pd.DataFrame
    ranking: pd.DataFrame
    left_out: tuple[str, ...]

    @classmethod
    def of(cls, results: Results, *, n_boot: int = 1000, seed: int = 2026) -> SuiteEvidence:
        runs, hist = suite_data(results)
        runs, hist, left = _complete(runs, hist)
        hits = hitting_times(runs, hist, TARGETS)
        top = float(runs["nfev"].max())
        budgets = [b for b in (runs["dim"].max() * 10.0 ** np.arange(1, 7)) if b < top]
        fixed = fixed_budget_table(runs, hist, [*map(int, budgets), int(top)])
        return cls(
            runs, hist, hits,
            ert=ert_table(hits, n_boot=n_boot, seed=seed),
            ecdf=ecdf_table(hits, budget_grid(top)),
            fixed=fixed,
            ranking=suite_ranking(runs, hist),
            left_out=tuple(left),
        )  # fmt: skip


def _complete(runs: pd.DataFrame, hist: pd.DataFrame) -> tuple[Any, Any, list[str]]:
    """Only the problems on which every solver has runs (the ECDF and the ranking need a
    complete design); the others are named."""
    solvers = set(runs["solver"])
    have = runs.groupby("problem")["solver"].agg(set)
    full = have[have.map(lambda s: s == solvers)].index
    left = [
        f"{p} (no run of {', '.join(sorted(solvers - have[p]))})"
        for p in have.index
        if p not in full
    ]
    if len(full) == 0:
        raise InputError("suite report: no problem has runs of every solver")
    return runs[runs["problem"].isin(full)], hist[hist["problem"].isin(full)], left


def _ecdf_figure(ev: SuiteEvidence, out: Path, name: str) -> str:
    groups = ["all functions", *[g for g in GROUPS if g in set(ev.runs["group"])]]
    cols = 3 if len(groups) > 2 else len(groups)
    rows = -(-len(groups) // cols)
    fig = Figure(figsize=(5.2 * cols, 3.6 * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    colors = solver_colors(sorted(set(ev.runs["solver"])))
    for ax, group in zip(axes.flat, groups, strict=False):
        suite_ecdf_plot(ev.hits, group, ax=ax, colors=colors)
        if ax is not axes.flat[0]:
            ax.get_legend().remove()
        ax.title.set_fontsize("medium")
    for ax in list(axes.flat)[len(groups) :]:
        ax.set_visible(False)
    return save(fig, out / name)


def _cd_figure(ev: SuiteEvidence, out: Path, name: str) -> str:
    return save(critical_difference_plot(ev.ranking).figure, out / name)


def _cell(row: Any) -> str:
    if not np.isfinite(row.ert):
        return f"inf (0/{row.runs})"
    lo, hi = (f"{v:.3g}" if np.isfinite(v) else "inf" for v in (row.ert_low, row.ert_high))
    tail = "" if row.successes == row.runs else f" ({row.successes}/{row.runs})"
    return f"{row.ert:.3g} [{lo}, {hi}]{tail}"


def _ert_markdown(ert: pd.DataFrame, targets: Sequence[float]) -> pd.DataFrame:
    sel = ert[np.isin(ert["target"], targets)].copy()
    sel["function"] = "f" + sel["function_id"].astype(str) + " " + sel["function_name"].astype(str)
    sel["cell"] = [_cell(r) for r in sel.itertuples(index=False)]
    wide = sel.pivot_table(
        index=["function_id", "function", "dim", "solver"], columns="target", values="cell",
        aggfunc="first",
    )  # fmt: skip
    wide = wide[sorted(wide.columns, reverse=True)]
    wide.columns = [f"ERT to 1e{np.log10(t):+.0f}" for t in wide.columns]
    return wide.reset_index().drop(columns="function_id")


def _fixed_markdown(fixed: pd.DataFrame) -> pd.DataFrame:
    last = fixed[fixed["budget"] == fixed["budget"].max()].copy()
    last["function"] = "f" + last["function_id"].astype(str) + " " + last["function_name"]
    wide = last.pivot_table(index=["function_id", "function", "dim"], columns="solver",
                            values="error_median", aggfunc="first")  # fmt: skip
    return wide.reset_index().drop(columns="function_id").rename_axis(columns=None)


def _protocol(ev: SuiteEvidence) -> str:
    r = ev.runs
    per = r.groupby(["function_id", "dim", "solver"]).size()
    inst = span(r["instance"].astype(int).tolist())
    dims = words([f"{d}-D" for d in sorted(r["dim"].unique())])
    budget = int(r["budget"].max()) if r["budget"].notna().any() else int(r["nfev"].max())
    return (
        f"{words([f'`{s}`' for s in sorted(r['solver'].unique())])} on "
        f"{r['function_id'].nunique()} functions at {dims}, "
        f"instance{'s' if r['instance'].nunique() > 1 else ''} {inst}; "
        f"{per.min()}{'' if per.min() == per.max() else f'-{per.max()}'} runs per function "
        f"(instances pooled as runs), budget {budget:,} evaluations per run."
    )


def suite_markdown(ev: SuiteEvidence, out: Path, prefix: str, level: int = 2) -> Rendered:
    """The suite's Markdown, figures and CSVs (file names start with ``prefix``)."""
    h = "#" * level
    names = {k: f"{prefix}_{k}.csv" for k in ("ert", "ecdf", "fixed_budget", "ranking")}
    to_csv(ev.ert, out / names["ert"])
    to_csv(ev.ecdf, out / names["ecdf"])
    to_csv(ev.fixed, out / names["fixed_budget"])
    to_csv(ranking_frame(ev.ranking), out / names["ranking"])
    pw = ev.ranking.attrs["pairwise"].copy()
    pw.attrs = {}
    names["pairwise"] = f"{prefix}_ranking_pairwise.csv"
    to_csv(pw, out / names["pairwise"])
    fig_ecdf = _ecdf_figure(ev, out, f"{prefix}_ecdf.png")
    fig_cd = _cd_figure(ev, out, f"{prefix}_cd.png")
    test, attrs = ev.ranking.attrs["test"], ev.ranking.attrs
    ranks = ranking_frame(ev.ranking)[["solver", "mean_rank", "not_different_from"]]
    lines = [
        f"{h}# Runtime ECDFs",
        "",
        "Share of (problem, run, target) triples reached against evaluations, for COCO's "
        f"51 error targets 10^2 ... 10^-8, over all functions and per BBOB group "
        f"(`{names['ecdf']}`).",
        "",
        f"![runtime ECDFs]({fig_ecdf})",
        "",
        f"{h}# ERT",
        "",
        "Average runtime (COCO's ERT: all evaluations, an unsuccessful run counting its own, "
        "over the successful runs) with a 95% percentile-bootstrap interval over the runs "
        f"(1000 resamples); `(k/n)`: successful runs. All 51 targets: `{names['ert']}`.",
        "",
        to_markdown(_ert_markdown(ev.ert, TABLE_TARGETS)),
        f"{h}# Fixed budget",
        "",
        f"Median error at the final budget; quartiles and smaller budgets: "
        f"`{names['fixed_budget']}`.",
        "",
        to_markdown(_fixed_markdown(ev.fixed)),
        f"{h}# Ranking",
        "",
        f"Functions as blocks ({test['n_problems']} blocks): a run scores log10 of its final "
        "error clipped at 1e-8, a run that reached 1e-8 scores below it, earlier lower; "
        f"solvers ranked on the median score per block. Friedman p = {test['pvalue']:.3g}; "
        f"Nemenyi CD = {attrs['cd']:.3g} at alpha = {attrs['alpha']:g} "
        f"(`{names['ranking']}`, pairs: `{names['pairwise']}`).",
        "",
        to_markdown(ranks),
        f"![critical difference]({fig_cd})",
        "",
    ]
    if ev.left_out:
        lines += [f"Left out (no complete design): {'; '.join(ev.left_out)}.", ""]
    files = [out / n for n in (*names.values(), fig_ecdf, fig_cd)]
    return Rendered("\n".join(lines), tuple(files))


def suite_report(stores: Sequence[str | Path], out: str | Path, *, n_boot: int = 1000) -> Path:
    """``swarmpath report bbob``: the suite report of every solver in ``stores``, written
    into ``out`` (``README.md``, ``suite_*.csv``, ``suite_*.png``); returns the README."""
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = load_results(list(stores))
    ev = SuiteEvidence.of(results, n_boot=n_boot)
    body = suite_markdown(ev, out, "suite", level=1)
    head = [
        "# Suite report (COCO style)",
        "",
        f"Stores: {', '.join(f'`{Path(s).name}`' for s in results.stores)}. {_protocol(ev)}",
        "",
    ]
    readme = out / "README.md"
    tail = ["", f"*Rendered in {time.perf_counter() - t0:.1f} s.*", ""]
    readme.write_text("\n".join([*head, body.markdown, *tail]))
    return readme


def _results(run: StudyRun) -> Results:
    d = run.data
    return Results(d.runs, d.history, d.cells, (run.db,))


@dataclass(frozen=True)
class SuiteSection:
    """The paper's BBOB section, COCO-style (absent when the report did not run it)."""

    study: str = "paper-bbob"
    name: str = "bbob"

    @property
    def studies(self) -> tuple[str, ...]:
        """The studies this section reads."""
        return (self.study,)

    def render(self, inputs: ReportInputs) -> Rendered:
        run = inputs.study(self.study)
        if run is None:
            why = "`--quick`" if inputs.quick else "`ioh` is not installed (swarmpath[suites])"
            text = f"## BBOB\n\nThe BBOB study (`{self.study}`) was not run: {why}.\n"
            return Rendered(text)
        ev = SuiteEvidence.of(_results(run))
        body = suite_markdown(ev, inputs.out, "bbob", level=2)
        head = ["## BBOB (COCO style)", "", f"`{self.study}`: {_protocol(ev)}", ""]
        head += [run.config.description.split("\n\n")[0].replace("\n", " "), ""]
        return Rendered("\n".join([*head, body.markdown]), body.files)


@dataclass(frozen=True)
class BaselinesSection:
    """PSO and VPSO beside DE, CMA-ES, random search and Nelder-Mead on the four functions
    (the ``baselines-10d`` study): final errors, ERT to three targets and the ranking."""

    study: str = "baselines-10d"
    name: str = "baselines"

    @property
    def studies(self) -> tuple[str, ...]:
        """The studies this section reads."""
        return (self.study,)

    def render(self, inputs: ReportInputs) -> Rendered:
        run = inputs.study(self.study)
        if run is None:
            return Rendered("")
        ev = SuiteEvidence.of(_results(run), n_boot=1000)
        out = inputs.out
        to_csv(ev.ert, out / "baselines_ert.csv")
        to_csv(ev.fixed, out / "baselines_fixed_budget.csv")
        to_csv(ranking_frame(ev.ranking), out / "baselines_ranking.csv")
        test = ev.ranking.attrs["test"]
        ranks = ranking_frame(ev.ranking)[["solver", "mean_rank", "not_different_from"]]
        lines = [
            "## Baselines on the functions",
            "",
            f"`{self.study}`: {_protocol(ev)} ERT with 95% bootstrap intervals "
            "(`baselines_ert.csv`), median final errors (`baselines_fixed_budget.csv`), and "
            f"the ranking over the {test['n_problems']} functions (too few blocks for a "
            f"strong test: Friedman p = {test['pvalue']:.3g}, Nemenyi CD = "
            f"{ev.ranking.attrs['cd']:.3g}; `baselines_ranking.csv`).",
            "",
            to_markdown(_fixed_markdown(ev.fixed)),
            to_markdown(_ert_markdown(ev.ert, (1e1, 1e-1, 1e-8))),
            to_markdown(ranks),
        ]
        names = ("baselines_ert.csv", "baselines_fixed_budget.csv", "baselines_ranking.csv")
        return Rendered("\n".join(lines), tuple(out / n for n in names))
