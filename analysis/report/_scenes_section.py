"""The multi-scene path claim (``paper-scenes``): is a collision-free path found, per planner,
over the shipped scenes and the generated hard ones?

Each planner's claim is the registered ``feasible-rate`` measure (a 95% Wilson interval of its
feasible share against the threshold its study file fixes); this section shows, per planner,
the feasible runs ``k / n``, that interval, and the median and worst gap to the exact optimum
L* over its feasible runs, and writes the same per scene (``scenes_by_scene.csv``). What the
text quotes (scenes, runs, iterations, the hybrid's share) it reads from the study file and
the store. ``--quick`` runs its first :data:`QUICK_SCENES` scenes (``_paper.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from ..evidence import to_csv, to_markdown
from ..harness import StudyConfig
from ._inputs import ReportInputs, StudyRun, plural
from ._measures import wilson
from ._sections import Rendered

__all__ = ["ScenesSection", "longest_planner_wins", "scenes_table", "QUICK_SCENES"]

#: Scenes of the ``paper-scenes`` study that ``--quick`` keeps (the first ones in the file).
QUICK_SCENES = 2


def _runs(runs: pd.DataFrame) -> pd.DataFrame:
    """Every stored run (a failed run counts as infeasible) with ``feasible`` and ``gap_pct``
    (the gap of a feasible path, in percent)."""
    out = runs.copy()
    out["feasible"] = out["feasible"].fillna(False).astype(bool) & out["status"].eq("ok")
    out["gap_pct"] = 100 * out["optimality_gap"].astype(float).where(out["feasible"])
    extra = out["extra"] if "extra" in out else pd.Series([None] * len(out), index=out.index)
    out["cpu_s"] = extra.map(lambda e: (e or {}).get("cpu_time_s", float("nan"))).astype(float)
    return out


def scenes_table(runs: pd.DataFrame, solvers: list[str]) -> pd.DataFrame:
    """Per planner (in ``solvers`` order): runs, feasible runs, the feasible share with its
    95% Wilson interval, the median and worst gap to L* (feasible runs, percent), and the
    scenes on which some run ended without a feasible path."""
    ok = _runs(runs)
    rows = []
    for s in solvers:
        sel = ok[ok["solver"].eq(s)]
        k, n = int(sel["feasible"].sum()), len(sel)
        lo, hi = wilson(k, n)
        missed = sel.groupby("problem", sort=False)["feasible"].all()
        rows.append(
            {
                "planner": s,
                "feasible": f"{k}/{n}",
                "feasible_rate": k / n if n else float("nan"),
                "wilson_low": lo,
                "wilson_high": hi,
                "gap_median_pct": sel["gap_pct"].median(),
                "gap_worst_pct": sel["gap_pct"].max(),
                "cpu_median_s": sel["cpu_s"].median(),
                "scenes_missed": int((~missed).sum()),
            }
        )
    return pd.DataFrame(rows)


def _by_scene(runs: pd.DataFrame) -> pd.DataFrame:
    g = _runs(runs).groupby(["problem", "solver"], sort=False)
    return pd.DataFrame(
        {
            "runs": g.size(),
            "feasible_rate": g["feasible"].mean(),
            "gap_median_pct": g["gap_pct"].median(),
            "gap_worst_pct": g["gap_pct"].max(),
            "cpu_median_s": g["cpu_s"].median(),
        }
    ).reset_index()


def longest_planner_wins(by_scene: pd.DataFrame, config: StudyConfig) -> str:
    """Where the OMPL planner with the largest ``time_limit`` still has a lower median gap
    than another planner: per planner, the scenes (``by_scene`` from :func:`_by_scene`),
    one sentence; empty without an OMPL planner."""
    ompl = [s for s in config.solvers if s.name.startswith("ompl-")]
    if not ompl:
        return ""
    top = max(ompl, key=lambda s: float(dict(s.params).get("time_limit", 0.0)))
    gaps = by_scene.pivot(index="problem", columns="solver", values="gap_median_pct")
    if top.label not in gaps:
        return ""
    parts = []
    for s in config.solvers:
        if s.label == top.label or s.label not in gaps:
            continue
        wins = gaps.index[(gaps[top.label] < gaps[s.label]).to_numpy()].tolist()
        named = f": {', '.join(wins)}" if 0 < len(wins) <= 5 else ""
        parts.append(f"`{s.label}` on {len(wins)} of {len(gaps)} scenes{named}")
    return (
        f"Where `{top.label}` (the longest OMPL budget) still has the lower median gap: "
        + "; ".join(parts)
        + " (a scene where a planner found no feasible path is not counted)."
    )


@dataclass(frozen=True)
class ScenesSection:
    """The table of :func:`scenes_table` for the study's planners, after a paragraph saying
    what was run and the verdicts of the study's claims."""

    study: str = "paper-scenes"
    name: str = "scenes"

    @property
    def studies(self) -> tuple[str, ...]:
        """The studies this section reads."""
        return (self.study,)

    def render(self, inputs: ReportInputs) -> Rendered:
        run = inputs.study(self.study)
        if run is None:
            return Rendered("")
        labels = [s.label for s in run.config.solvers]
        table = scenes_table(run.data.runs, labels)
        by_scene = _by_scene(run.data.runs)
        to_csv(table, inputs.out / "scenes_summary.csv")
        to_csv(by_scene, inputs.out / "scenes_by_scene.csv")
        lines = ["## A path is found: many scenes", "", self._text(run, inputs), ""]
        lines += [to_markdown(table), ""]
        wins = longest_planner_wins(by_scene, run.config)
        if wins:
            lines += [wins + " `cpu_median_s`: each run's own process time.", ""]
        files = (inputs.out / "scenes_summary.csv", inputs.out / "scenes_by_scene.csv")
        return Rendered("\n".join(lines), files)

    def _text(self, run: StudyRun, inputs: ReportInputs) -> str:
        kinds = pd.Series([p.kind for p in run.config.problems])
        generated, shipped = int(kinds.eq("generated").sum()), int(kinds.ne("generated").sum())
        hybrid = [
            f"`{s.label}` has {dict(s.params)['init_routes']:g} of its initial particles on the "
            "visibility graph's route classes (`init_routes`)"
            for s in run.config.solvers
            if dict(s.params).get("init_routes")
        ]
        judged = inputs.judged.get(self.study, ())
        verdicts = "; ".join(f"`{j.spec.treatment}` {j.verdict}" for j in judged)
        threshold = {j.spec.threshold for j in judged if j.spec.threshold is not None}
        thr = ", ".join(f"{100 * t:.0f}%" for t in sorted(threshold)) or "-"
        return (
            f"{shipped} shipped and {generated} generated scenes (`generate_hard_scenario`: two "
            "walls of disks with narrow gaps, a near-tied second route, tiny and large radii), "
            f"{plural(run.config.runs, 'run')} per scene and planner; "
            f"{'; '.join(hybrid) or 'no hybrid'}. "
            "Feasible: exact clearance >= d_safe and inside the map (a failed run counts as "
            "infeasible); gap: length / L* - 1 over the feasible runs, L* the exact optimum. "
            f"The claim, fixed in the study file before the runs: the 95% Wilson interval of "
            f"each planner's feasible share lies above {thr}. Verdicts: {verdicts or '-'} "
            "(`scenes_summary.csv`; per scene: `scenes_by_scene.csv`)."
        )
