"""The tracking section: every planner's paths flown, judged at d_safe, and the formation
margin measured from the flights beside the clearances it predicts.

The robots, controller, runs and spawn layouts are read from the study file and the
stored flights; the judgement is the tracking stage's (:mod:`._tracking_measures`).
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from ..evidence import to_csv, to_markdown
from ._inputs import ReportInputs, StudyRun, number_word, words
from ._sections import Rendered
from ._tracking_measures import _flag, formation_margin_measured, predicted_clearance

__all__ = ["TrackingSection"]

#: How the prose names a tracking stage's interaction and integration method.
_NAMES = {"gazi-passino": "Gazi-Passino", "rk4": "RK4"}


def _first(flights: pd.DataFrame, key: str) -> str:
    v = flights[key].dropna().iloc[0]
    return _NAMES.get(v, v) if isinstance(v, str) else f"{v:g}"


def _flights_table(flights: pd.DataFrame) -> pd.DataFrame:
    """Per problem and planner: the shares of the judgement and the worst figures."""
    f = flights.assign(**{k: _flag(flights, k) for k in ("flown", "path_feasible", "safe")})
    f = f.assign(passed=_flag(flights, "passed"))
    g = f.groupby(["problem", "solver"], sort=False)
    path = g["path_type"].first() if "path_type" in f else None  # older rows: not stored
    return pd.DataFrame(
        {
            **({} if path is None else {"path": path}),
            "flights": g.size(),
            "plan_feasible": g["path_feasible"].mean(),
            "safe": g["safe"].mean(),
            "passed": g["passed"].mean(),
            "d_safe": g["d_safe"].first(),
            "min_body_clearance": g["min_clearance"].min(),
            "min_map_clearance": g["min_map_clearance"].min(),
            "max_excursion": g["max_excursion"].max(),
            "centre_off_path_max": g["centre_path_error"].max(),
            "centre_rms_max": g["centre_rms_error"].max(),
        }
    ).reset_index()


def _margin_table(flights: pd.DataFrame, margin: float) -> pd.DataFrame:
    """Per problem: the predicted (plan clearance minus the measured margin) and the flown
    body clearance, and the share of flights that flew at least their prediction."""
    f = flights[_flag(flights, "flown")]
    f = f.assign(predicted=predicted_clearance(f, margin))
    f = f.assign(covered=f["min_clearance"] >= f["predicted"])
    g = f.groupby("problem", sort=False)
    return pd.DataFrame(
        {
            "planned_margin": g["planned_margin"].first(),
            "flights": g.size(),
            "max_excursion": g["max_excursion"].max(),
            "predicted_min_clearance": g["predicted"].min(),
            "flown_min_clearance": g["min_clearance"].min(),
            "covered": g["covered"].mean(),
            "d_safe": g["d_safe"].first(),
            "kept_d_safe": g["min_clearance"].min() >= g["d_safe"].first(),
        }
    ).reset_index()


def _polylines(flights: pd.DataFrame) -> str:
    """Which planners' paths were flown as polylines (their own answer, not a spline)."""
    if "path_type" not in flights:
        return ""
    poly = flights.loc[flights["path_type"] == "polyline", "solver"].unique()
    if not len(poly):
        return ""
    names = words([f"`{s}`" for s in poly])
    return (
        f" ({names}: the planner's polyline itself, its reference turning at each "
        "waypoint, as `swarmpath track --path` flies a polyline plan; `path` in the table)"
    )


def _where(flights: pd.DataFrame) -> str:
    """Where the largest excursions happened: after the reference stopped, or before."""
    f = flights[_flag(flights, "flown")]
    if not {"excursion_time", "t_end", "settle_time"} <= set(f):
        return ""
    late = int((f["excursion_time"] >= f["t_end"] - f["settle_time"]).sum())
    return (
        f" The largest excursion of {late} of {len(f)} flights came after the reference "
        "stopped at the goal (the swarm overshoots it), of the others while it moved (turns, "
        "spawn layout)."
    )


@dataclass(frozen=True)
class TrackingSection:
    """The flights along every tracked planner's paths (``tracking.csv``) and the formation
    margin measured from them beside the clearances it predicts (``tracking_margin.csv``)."""

    study: str = "paper-tracking"
    name: str = "tracking"

    @property
    def studies(self) -> tuple[str, ...]:
        """The studies this section reads."""
        return (self.study,)

    def render(self, inputs: ReportInputs) -> Rendered:
        run = inputs.study(self.study)
        if run is None:
            return Rendered("")
        flights = run.data.flights
        if flights.empty or "passed" not in flights:
            why = "No flight stored." if flights.empty else "The flights predate this report."
            return Rendered("\n".join(["## Tracking", "", why, ""]))
        table = _flights_table(flights)
        margin = formation_margin_measured(flights)
        margins = _margin_table(flights, margin)
        to_csv(table, inputs.out / "tracking.csv")
        to_csv(margins, inputs.out / "tracking_margin.csv")
        lines = ["## Tracking", "", self._text(run, flights), "", to_markdown(table), ""]
        lines += [self._margin_text(run, flights, margin, margins), "", to_markdown(margins), ""]
        files = (inputs.out / "tracking.csv", inputs.out / "tracking_margin.csv")
        return Rendered("\n".join(lines), files)

    @staticmethod
    def _text(run: StudyRun, flights: pd.DataFrame) -> str:
        stage = run.config.tracking
        flown = flights[_flag(flights, "flown")]
        robots = number_word(int(flown["robots"].iloc[0]), capital=True)
        runs = int(flights.groupby(["problem", "solver"])["run"].nunique().max())
        layouts = int(flights["spawn"].nunique())
        each = f"{runs} run{'s' if runs != 1 else ''} per problem"
        fraction = stage.safety_fraction
        need = "d_safe" if fraction == 1 else f"{fraction:g} x d_safe"
        return (
            f"{robots} robots of radius {_first(flown, 'robot_radius')} under PD control "
            f"(k_p = {_first(flown, 'k_p')}, k_d = {_first(flown, 'k_d')}) with "
            f"{_first(flown, 'interaction')} attraction/repulsion, {_first(flown, 'method')} at "
            f"dt = {_first(flown, 'dt')}, follow the centre path at speed {stage.speed:g}. "
            f"The paths of {each} of each planner "
            f"({words([f'`{s}`' for s in stage.solvers])}) are all flown{_polylines(flights)}, "
            f"each from {layouts} "
            f"spawn layouts: {runs * layouts} flights per problem and planner, {len(flights)} "
            "in all "
            f"(`tracking.csv`; shares over the flights). A flight is safe when every body keeps "
            f"{need} (the scenario's own, not the planning margin) from every obstacle's "
            "surface, stays inside the map and the robots keep apart; it passes when it is "
            "safe along a feasible plan with a centre RMS error below d_safe / 4: a flight "
            "along an infeasible plan fails. `max_excursion`: the largest distance of a body "
            "(centre plus radius) from the centre path, over the robots and the flight (the "
            "formation's extent, the spawn layout, the overshoot at the goal and the lag in "
            "turns); `centre_off_path_max`: the swarm centre's own largest distance from it."
        )

    @staticmethod
    def _margin_text(run: StudyRun, flights: pd.DataFrame, margin: float, t: pd.DataFrame) -> str:
        declared = sorted({round(m, 9) for m in flights["planned_margin"].dropna() if m > 0})
        own = flights[flights["planned_margin"].fillna(0) == 0]
        covered = (t["covered"] * t["flights"]).sum()
        text = (
            f"The formation margin measured from the {len(own)} flights planned at d_safe: "
            f"the largest body excursion, {margin:.3f}; so a path planned with d_safe + "
            f"{margin:.3f} keeps every body d_safe clear when its flight's excursion is no "
            "larger. Predicted clearance of a flight: its plan's exact clearance minus "
            f"{margin:.3f} (`tracking_margin.csv`); {int(covered)} of {int(t['flights'].sum())}"
            f" flights flew at least their prediction.{_where(flights)}"
        )
        for m in declared:
            planned = flights[flights["planned_margin"].round(9) == m]
            feasible = int(_flag(planned, "path_feasible").sum())
            excursion = planned["max_excursion"]
            within = (excursion <= margin).sum(), (excursion <= m).sum()
            text += (
                f" The study planned with d_safe + {m:g} (declared before the runs; "
                f"{'it covers' if m >= margin else 'short of'} the measured margin): "
                f"{feasible} of {len(planned)} of those flights follow a feasible plan (a "
                "scene too narrow for the formation has none); the excursion of "
                f"{int(within[0])} of them stayed within the measured {margin:.3f}, of "
                f"{int(within[1])} within {m:g}."
            )
        return text
