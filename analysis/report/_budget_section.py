"""The anytime claim over budgets: the faster claim's measure at several evaluation budgets.

The ``faster`` claim of ``paper-functions`` is judged at one budget (1000 iterations of 20
particles, the inertia schedule 0.9 -> 0.4 spread over exactly those): a *fixed-horizon*
comparison. An algorithm whose schedule is tied to its horizon can look faster at that
horizon and slower at another, so the ``paper-budgets`` study gives every run a budget of
its own (``max_nfev``: 10^2, 10^3, 10^4 x dim) with the schedule fitted to it
(:meth:`planners.PSO._schedule`: the iterations the budget allows, the schedule spread over
them), and this section judges the claim's measure at each budget separately:

- the measure: each run's ECDF area over log evaluations up to *its* budget
  (:func:`analysis.report.ecdf_area`, the claim's own function), with the claim's targets per
  problem (:func:`analysis.evidence.default_targets`: 21 precisions from the median initial
  error down to 1e-8; the initial swarms depend only on the problem and the run, so the targets
  are the same at every budget);
- the verdict: :func:`analysis.report._claims.compare` (pooled A12 that VPSO is better with a
  95 % bootstrap interval, paired Wilcoxon with Holm over the problems), VPSO against each
  control at each budget.

Labels in the study are ``SOLVER-bN`` (``N`` the budget in evaluations); the solver part
names the role (``vpso`` the treatment, the others controls).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from planners import InputError

from ..evidence import default_targets, solver_colors, to_csv, to_markdown
from ._claims import compare, ecdf_area
from ._figures import save
from ._inputs import ReportInputs, StudyRun, words
from ._sections import Rendered

__all__ = ["BudgetsSection", "budget_labels", "budget_values", "budget_table"]

_SHOWN = ("budget", "per_dim", "evaluations", "control", "a12", "interval", "better", "worse")
_SHOWN += ("verdict",)
_LABEL = re.compile(r"^(?P<solver>.+)-b(?P<budget>[0-9]+)$")


def budget_labels(labels: Sequence[str]) -> dict[str, tuple[str, int]]:
    """``label -> (solver, budget)`` for the labels written ``SOLVER-bN``; others are left out.

    >>> budget_labels(["vpso-b1000", "pso-vmatch-b100", "de"])
    {'vpso-b1000': ('vpso', 1000), 'pso-vmatch-b100': ('pso-vmatch', 100)}
    """
    out = {}
    for label in labels:
        m = _LABEL.match(str(label))
        if m:
            out[str(label)] = (m["solver"], int(m["budget"]))
    return out


def budget_values(runs: pd.DataFrame, history: pd.DataFrame) -> pd.DataFrame:
    """Each run's ECDF area up to its own budget: ``problem, solver, budget, evaluations,
    run, value`` (``solver`` the role, without the budget suffix; ``evaluations`` the most
    any run of that budget spent, the area's horizon: the budget unless the iterations
    capped the runs below it, as ``--quick`` does)."""
    ok = runs[runs["status"] == "ok"]
    roles = budget_labels(list(dict.fromkeys(ok["solver"])))
    ok = ok[ok["solver"].isin(list(roles))]
    hist = history.merge(ok[["problem", "solver", "run"]], on=["problem", "solver", "run"])
    problems = list(dict.fromkeys(hist["problem"]))
    targets = {p: default_targets(ok, hist, p) for p in problems}
    parts = []
    for budget in sorted({b for _, b in roles.values()}):
        labels = [k for k, (_, b) in roles.items() if b == budget]
        h = hist[hist["solver"].isin(labels)]
        spent = float(h["nfev"].max())  # the budget, or less where iterations capped it
        area = ecdf_area(h, targets, dict.fromkeys(problems, spent))
        area["solver"] = area["solver"].map(lambda s: roles[s][0])
        parts.append(area.assign(budget=budget, evaluations=int(spent)))
    cols = ["problem", "solver", "budget", "evaluations", "run", "value"]
    if not parts:
        return pd.DataFrame(columns=cols)
    return pd.concat(parts, ignore_index=True)[cols]


def budget_table(
    values: pd.DataFrame, treatment: str = "vpso", dim: int | None = None, n_boot: int = 1000
) -> pd.DataFrame:
    """Per budget and control, the claim's comparison (:func:`compare`, larger area better):
    ``budget, per_dim, evaluations, control, a12, lo, hi, better, worse, problems, verdict``."""
    rows = []
    controls = sorted(set(values["solver"]) - {treatment})
    for budget, v in values.groupby("budget", sort=True):
        family = sorted(set(v["problem"]))
        for control in controls:
            c = compare(
                v, treatment, control, family, measure="auc", higher_is_better=True,
                n_boot=n_boot, rng=0,
            )  # fmt: skip
            rows.append(
                {
                    "budget": int(budget),
                    "per_dim": int(budget) // dim if dim else np.nan,
                    "evaluations": int(v["evaluations"].max()),
                    "control": control,
                    "a12": c.effect,
                    "lo": c.ci[0],
                    "hi": c.ci[1],
                    "better": c.wins,
                    "worse": c.losses,
                    "problems": c.n,
                    "verdict": c.verdict,
                }
            )
    return pd.DataFrame(rows)


def budget_figure(table: pd.DataFrame, treatment: str, out: Path) -> str:
    """A12 (VPSO better) against the budget, one line per control in its solver colour,
    the bootstrap interval as a band; log budget axis."""
    fig = Figure(figsize=(5.5, 3.4))
    ax = fig.add_subplot()
    colors = solver_colors([treatment, *table["control"]])
    for control, t in table.groupby("control", sort=True):
        b = t["budget"].to_numpy(float)
        ax.plot(b, t["a12"], "o-", color=colors[control], label=f"{treatment} vs {control}")
        ax.fill_between(b, t["lo"], t["hi"], color=colors[control], alpha=0.2)
    ax.axhline(0.5, color="0.5", lw=0.8, ls="--")
    ax.set_xscale("log")
    ax.set_xlabel("budget (evaluations per run; schedule fitted to it)")
    ax.set_ylabel("A12 of the ECDF area (VPSO better)")
    ax.set_ylim(0.0, 1.0)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save(fig, out / "budgets_a12.png")


@dataclass(frozen=True)
class BudgetsSection:
    """The faster claim's measure per budget (``paper-budgets``; module docstring)."""

    study: str = "paper-budgets"
    treatment: str = "vpso"
    horizon_study: str = "paper-functions"
    name: str = "budgets"

    def render(self, inputs: ReportInputs) -> Rendered:
        run = inputs.study(self.study)
        if run is None:
            return Rendered("")
        values = budget_values(run.data.runs, run.data.history)
        if values.empty:
            return Rendered("")
        dims = {int(i.get("dim", 0)) for i in run.data.identities().values()}
        dim = dims.pop() if len(dims) == 1 else None
        table = budget_table(values, self.treatment, dim)
        csv = inputs.out / "budgets_claim.csv"
        to_csv(table, csv)
        figure = budget_figure(table, self.treatment, inputs.out)
        lines = ["## The anytime claim over budgets", "", self._text(inputs, run, table), ""]
        pairs = zip(table["lo"], table["hi"], strict=True)
        shown = table.assign(interval=[f"[{lo:.2f}, {hi:.2f}]" for lo, hi in pairs])
        shown = shown[[*_SHOWN]]
        lines += [to_markdown(shown.rename(columns={"per_dim": "x dim"}), "%.2f"), ""]
        lines += [f"![A12 against the budget]({figure})", "", f"Table: `{csv.name}`.", ""]
        return Rendered("\n".join(lines), (csv, inputs.out / figure))

    def _horizon(self, inputs: ReportInputs) -> str:
        """`` (I iterations of P particles)``: the horizon study's treatment, when stored."""
        horizon = inputs.study(self.horizon_study)
        if horizon is None:
            return ""
        label = next((s.label for s in horizon.config.solvers if s.name == self.treatment), None)
        try:
            p = horizon.data.params(label) if label else {}
        except InputError:
            return ""
        if "iterations" not in p or "particles" not in p:
            return ""
        return f" ({p['iterations']} iterations of {p['particles']} particles)"

    def _text(self, inputs: ReportInputs, run: StudyRun, table: pd.DataFrame) -> str:
        problems = len(run.config.problems)
        budgets = sorted(set(table["budget"]))
        per = {
            c: words([f"{v} at {b}" for b, v in zip(t["budget"], t["verdict"], strict=True)])
            for c, t in table.groupby("control", sort=True)
        }
        robust = [c for c, t in table.groupby("control") if set(t["verdict"]) == {"supported"}]
        fixed = "fixed-horizon" + self._horizon(inputs)
        quick = " (quick: iterations capped, so the runs stop before the larger budgets)"
        text = (
            f"The faster claim above is {fixed}: every run has the same budget and its inertia "
            f"schedule is fitted to it. Here the claim's measure (the ECDF area over log "
            f"evaluations up to the run's own budget) is judged at {len(budgets)} budgets "
            f"({words([str(b) for b in budgets])} evaluations), each run's schedule fitted to "
            f"its budget, on {problems} problems with {run.config.runs} paired runs each"
            f"{quick if inputs.quick else ''}. VPSO against "
            + "; against ".join(f"{c}: {v}" for c, v in per.items())
            + ". "
        )
        if robust:
            text += f"Supported at every budget against {words(robust)}: an anytime result. "
        else:
            text += (
                "Against no control is it supported at every budget: at these budgets the "
                "faster claim is not an anytime result. "
            )
        return text
