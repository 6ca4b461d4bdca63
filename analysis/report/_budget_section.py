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

from ..evidence import anytime_figure, default_targets, solver_colors, to_csv, to_markdown
from ._claims import compare, ecdf_area
from ._figures import save
from ._inputs import ReportInputs, StudyRun, words
from ._sections import Rendered

__all__ = ["BudgetsSection", "budget_labels", "budget_values", "budget_table"]
__all__ += ["AnytimeSection", "anytime_points"]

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

    @property
    def studies(self) -> tuple[str, ...]:
        """The studies this section reads."""
        return (self.study, self.horizon_study)

    def render(self, inputs: ReportInputs) -> Rendered:
        run = inputs.study(self.study)
        if run is None:
            return Rendered("")
        values = budget_values(run.data.runs, run.data.history)
        if values.empty:
            return Rendered("")
        dims = {int(i.get("dim", 0)) for i in run.data.identities().values()}
        dim = dims.pop() if len(dims) == 1 else None
        table = budget_table(values, self.treatment, dim, n_boot=200 if inputs.quick else 1000)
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


# ----------------------------------------------------------------------------- path planners

#: ``FAMILY-itN`` (iterations) or ``FAMILY-cpuT`` (CPU seconds): one planner at one budget.
_BUDGETED = re.compile(r"^(?P<planner>.+?)-(?:it|cpu)(?P<budget>[0-9.]+)$")


def anytime_points(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per scene, planner and budget: ``scene, planner, label, budget, runs,
    feasible, cpu_s, nfev, gap_pct, gap_q1, gap_q3``: medians over the runs of the CPU
    seconds (``cpu_time_s``, the run's process time), the evaluations (``nfev``: for a
    polished planner the base's and IPOPT's) and the gap of the feasible paths (quartiles)."""
    ok = runs[runs["status"] == "ok"].copy()
    ok["cpu_s"] = ok["extra"].map(lambda e: (e or {}).get("cpu_time_s", np.nan)).astype(float)
    ok["feasible"] = ok["feasible"].fillna(False).astype(bool)
    ok["gap"] = 100 * ok["optimality_gap"].astype(float).where(ok["feasible"])
    rows = []
    for (scene, label), g in ok.groupby(["problem", "solver"], sort=False):
        m = _BUDGETED.match(str(label))
        gap = g["gap"].dropna()
        rows.append(
            {
                "scene": scene,
                "planner": m["planner"] if m else str(label),
                "label": str(label),
                "budget": float(m["budget"]) if m else np.nan,
                "runs": len(g),
                "feasible": float(g["feasible"].mean()),
                "cpu_s": float(g["cpu_s"].median()),
                "nfev": float(g["nfev"].median()),
                "gap_pct": float(gap.median()) if len(gap) else np.nan,
                "gap_q1": float(gap.quantile(0.25)) if len(gap) else np.nan,
                "gap_q3": float(gap.quantile(0.75)) if len(gap) else np.nan,
            }
        )
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class AnytimeSection:
    """Path planners on anytime curves (``paper-anytime``): gap against CPU time and
    evaluations, BIT* budgeted in CPU seconds; and the load dependence of the path table's
    wall-budgeted BIT* rows (``paths``)."""

    study: str = "paper-anytime"
    paths: str = "paper-paths"
    pipeline: str = ""  # the planner BIT* is set against (the report: vpso+ipopt)
    sampler: str = "bitstar"
    name: str = "anytime"

    @property
    def studies(self) -> tuple[str, ...]:
        """The studies this section reads."""
        return (self.study, self.paths)

    def render(self, inputs: ReportInputs) -> Rendered:
        run = inputs.study(self.study)
        if run is None:
            return Rendered("")
        points = anytime_points(run.data.runs)
        if points.empty:
            return Rendered("")
        csv = inputs.out / "paths_anytime.csv"
        to_csv(points, csv)
        fig = anytime_figure(points, solver_colors(points["planner"]))
        figure = save(fig, inputs.out / "paths_anytime.png")
        shown = points[["scene", "label", "feasible", "cpu_s", "nfev", "gap_pct"]]
        lines = ["### Anytime: gap against CPU time and evaluations", ""]
        lines += [self._text(run, points), "", to_markdown(shown, "%.3g"), ""]
        lines += [f"![gap against CPU time and evaluations]({figure})", ""]
        lines += [f"Table: `{csv.name}`. {self._wall_note(inputs)}", ""]
        return Rendered("\n".join(lines), (csv, inputs.out / figure))

    def _text(self, run: StudyRun, points: pd.DataFrame) -> str:
        text = (
            f"Each planner at several budgets on {words(list(dict.fromkeys(points['scene'])))}, "
            f"{run.config.runs} run{'s' if run.config.runs != 1 else ''} each: CPU seconds are "
            "each run's own process time "
            "(`cpu_time_s`, never wall time with other work), evaluations count the swarm's "
            "fitness evaluations and IPOPT's evaluations of the NLP objective; BIT* has no "
            "evaluations (its budget is time) and is budgeted in CPU seconds (OMPL stopped by "
            "the process clock), so it is drawn on the CPU axis at the times the pipeline takes. "
        )
        for scene, p in points.groupby("scene", sort=False):
            text += self._versus(scene, p)
        return text

    def _versus(self, scene: str, p: pd.DataFrame) -> str:
        """Where BIT* needs more CPU than the pipeline's longest budget to match its gap."""
        if not self.pipeline:
            return ""
        pipe = p[p["planner"] == self.pipeline].sort_values("budget")
        bit = p[p["planner"] == self.sampler].sort_values("cpu_s")
        if pipe.empty or bit.empty or not np.isfinite(pipe["gap_pct"].iloc[-1]):
            return ""
        top = pipe.iloc[-1]
        same = bit[bit["cpu_s"] <= top["cpu_s"] * 1.5]
        at = same.iloc[-1] if len(same) else bit.iloc[0]
        if not np.isfinite(at["gap_pct"]):
            return f"On {scene}, BIT* at {at['cpu_s']:.2g} CPU-s found no feasible path. "
        better = bit[bit["gap_pct"] <= top["gap_pct"]]
        wins = (
            f"BIT* reaches that gap from {better['cpu_s'].iloc[0]:.2g} CPU-s"
            if len(better)
            else "BIT* does not reach that gap within its largest budget"
        )
        return (
            f"On {scene}, {top['label']}: median gap {top['gap_pct']:.3g} % at "
            f"{top['cpu_s']:.2g} CPU-s; BIT* at {at['cpu_s']:.2g} CPU-s: {at['gap_pct']:.3g} %; "
            f"{wins}. "
        )

    def _wall_note(self, inputs: ReportInputs) -> str:
        """The path table's BIT* rows are budgeted in wall seconds: say so, with their CPU."""
        run = inputs.study(self.paths)
        words_ = (
            "The path table's BIT* rows are budgeted in wall seconds (OMPL's own time limit), "
            "so they depend on the machine's load"
        )
        if run is None:
            return words_ + "."
        ok = run.data.runs[run.data.runs["status"] == "ok"]
        bits = ok[ok["solver"].str.contains(self.sampler)]
        cpu = bits["extra"].map(lambda e: (e or {}).get("ompl_cpu_s", np.nan)).astype(float)
        wall = bits["extra"].map(lambda e: (e or {}).get("ompl_time_s", np.nan)).astype(float)
        if not cpu.notna().any():
            return words_ + " (their CPU seconds were not recorded in this store)."
        parts = [
            f"{label}: median {wall[g.index].median():.3g} s wall, {cpu[g.index].median():.3g} "
            "s CPU"
            for label, g in bits.groupby("solver", sort=True)
        ]
        return f"{words_}; their CPU seconds, recorded beside: {words(parts)}."
