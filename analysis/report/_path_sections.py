"""The sections on path planning (tracking: ``_tracking_section``; the BBOB section:
``_suite_section``).

Labels, runs, particles, iterations, splines, fitnesses, robots and the controller's gains
are read from the study files and the stores; the sentences describing what a solver
does are keyed by its registered name (:data:`SOLVER_NOTES`), the labels shown are the
study's.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from ..evidence import to_csv, to_markdown
from ._figures import figure3
from ._inputs import ReportInputs, StudyRun, plural, words
from ._sections import Rendered

__all__ = ["PathsSection", "SOLVER_NOTES", "FITNESS_TEXT"]

#: What a solver (by registered name) does, in the paths section; ``{labels}``: its labels.
SOLVER_NOTES = {
    "vpso+ipopt": "{labels} polishes with IPOPT from the best particle of the best route "
    "classes of the swarm and from the visibility graph's 4 shortest routes, shortest class "
    "first, skipping starts whose class's exact shortest length cannot beat the best "
    "certified path (`swarm_start_won`: the share of runs whose kept path came from a swarm "
    "start)",
    "graph+ipopt": "{labels} from the shortest routes of the tangent visibility graph",
    "ompl-bitstar": "BIT* (OMPL: {labels}) plans on the disks inflated by d_safe",
}
#: How the prose names a path fitness.
FITNESS_TEXT = {"paper": "the paper's fitness f1 * f2"}


def _labels(run: StudyRun, name: str) -> list[str]:
    return [s.label for s in run.config.solvers if s.name == name]


def _setting(run: StudyRun, labels: list[str], key: str) -> str:
    """A parameter of some solvers as recorded in the store: one value if they share it."""
    values = {label: run.data.params(label).get(key) for label in labels}
    if len(set(map(str, values.values()))) == 1:
        return f"{next(iter(values.values()))}"
    return ", ".join(f"{v} ({k})" for k, v in values.items())


@dataclass(frozen=True)
class PathsSection:
    """Per scene and planner: feasibility, gap, route; the route classes of the swarm and
    of its refined paths on the claim's scene; Figure 3 on that scene.

    The scene is the first problem of the study's first claim's family, the swarm its
    treatment, the refined solver the one the ``tracking`` study flies along; ``swarms``
    names the solvers whose swarm setting the text quotes.
    """

    study: str = "paper-paths"
    tracking: str = "paper-tracking"
    swarms: tuple[str, ...] = ("pso", "vpso")
    notes: Mapping[str, str] = field(default_factory=lambda: dict(SOLVER_NOTES))
    name: str = "paths"

    @property
    def studies(self) -> tuple[str, ...]:
        """The studies this section reads."""
        return (self.study, self.tracking)

    def render(self, inputs: ReportInputs) -> Rendered:
        run = inputs.study(self.study)
        if run is None:
            return Rendered("")
        scene, swarm, refined = self._roles(inputs, run)
        ok = run.data.runs[run.data.runs["status"] == "ok"].copy()
        ok["feasible"] = ok["feasible"].fillna(False).astype(bool)
        ok["gap_pct"] = 100 * ok["optimality_gap"].where(ok["feasible"])
        ok["swarm_won"] = ok["extra"].map(_swarm_won)
        table, by_route = _summary(ok), _routes(ok, scene, [swarm, refined])
        to_csv(table, inputs.out / "paths_summary.csv")
        to_csv(by_route, inputs.out / "paths_routes.csv")
        problem = next(p for p in run.config.problems if p.name == scene).build()
        flights = inputs.study(self.tracking)
        flights = pd.DataFrame() if flights is None else flights.data.flights
        fig3 = figure3(problem, run.data.runs, flights, inputs.out, swarm=swarm, refined=refined)
        lines = ["## Path planning", "", self._text(run, problem), "", to_markdown(table), ""]
        lines += [
            f"Route classes of the {swarm.upper()} and refined paths on `{scene}` "
            "(`paths_routes.csv`): the gap is discrete, one value per class, so the swarm's "
            "choice of route decides it.",
            "",
            to_markdown(by_route),
            "",
            f"![Figure 3]({fig3})",
            "",
            f"*Figure 3 (the paper's Figure 3) on `{scene}`, run 0: left, the initial swarm "
            f"(thin, grey) and {swarm.upper()}'s best path (dotted: the exact optimum; dashed "
            "rings: d_safe); middle, the path refined by IPOPT; each path in its solver's "
            "colour; right, the robots tracking a refined path, one colour per robot.*",
            "",
        ]
        files = ("paths_summary.csv", "paths_routes.csv", fig3)
        return Rendered("\n".join(lines), tuple(inputs.out / f for f in files))

    def _roles(self, inputs: ReportInputs, run: StudyRun) -> tuple[str, str, str]:
        spec = run.claims[0] if run.claims else None
        named = list(dict(spec.family).get("problems", ())) if spec else []
        scene = named[0] if named else run.config.problem_names[0]
        swarm = spec.treatment if spec else run.config.solvers[0].label
        tracking = inputs.study(self.tracking)
        stage = None if tracking is None else tracking.config.tracking
        return scene, swarm, swarm if stage is None else stage.solver

    def _text(self, run: StudyRun, problem: Any) -> str:
        swarm = [lab for name in self.swarms for lab in _labels(run, name)]
        ids = run.data.identities()
        fitness = pd.Series({p: i.get("fitness") for p, i in ids.items()})
        usual = fitness.mode().iloc[0] if len(fitness) else None
        other = [f"`{p}`: the {f} fitness" for p, f in fitness.items() if f != usual]
        fit = FITNESS_TEXT.get(usual, f"the {usual} fitness")
        fit += f" (and {words(other)})" if other else ""
        notes = []
        for name, note in self.notes.items():
            labels = _labels(run, name)
            if labels:
                notes.append(note.format(labels=words([f"`{lab}`" for lab in labels])))
        return (
            f"{plural(run.config.runs, 'run')} per scenario and planner. "
            f"{words([s.upper() for s in swarm])}: {_setting(run, swarm, 'particles')} particles, "
            f"{_setting(run, swarm, 'iterations')} iterations, {problem.n_splines} splines, "
            f"{fit}. {'; '.join(notes)}. Feasible: exact clearance >= d_safe and inside the "
            "map; a run without a feasible path is a search failure and its gap is not "
            "counted. Gap: length / exact optimum - 1. Optimal route: the path is in the "
            "optimum's homotopy class; routes visited: distinct classes among the swarm's "
            "initial and final particles."
        )


def _summary(ok: pd.DataFrame) -> pd.DataFrame:
    g = ok.groupby(["problem", "solver"], sort=False)
    return pd.DataFrame(
        {
            "runs": g.size(),
            "feasible_rate": g["feasible"].mean(),
            "gap_median_pct": g["gap_pct"].median(),
            "gap_worst_pct": g["gap_pct"].max(),
            "optimal_route_rate": g["optimal_route"].mean(),
            "routes_visited_median": g["routes_visited"].median(),
            "swarm_start_won": g["swarm_won"].mean(),
            "time_median_s": g["wall_time_s"].median(),
        }
    ).reset_index()


def _swarm_won(extra: Any) -> float:
    """1 when a polish to which the problem added starts of its own kept a swarm start's
    path, 0 when another start's (or none), NaN when the problem added none (``graph+ipopt``,
    an OMPL planner: ``polish_offered`` 0 or absent)."""
    if not isinstance(extra, dict) or not extra.get("polish_offered"):
        return float("nan")
    return float(extra["polish_start"] == "swarm")


def _routes(ok: pd.DataFrame, scene: str, solvers: list[str]) -> pd.DataFrame:
    routes = ok[ok["problem"].eq(scene) & ok["solver"].isin(solvers)]
    return (
        routes.groupby(["solver", "route"], sort=False)
        .agg(runs=("run", "size"), gap_median_pct=("gap_pct", "median"))
        .reset_index()
        .sort_values(["solver", "gap_median_pct"])
    )

    def render(self, inputs: ReportInputs) -> Rendered:
        run = inputs.study(self.study)
        if run is None:
            return Rendered("")
