"""The tracking claim: every flight along every planner's path, judged at d_safe.

A flight passes (the tracking stage's ``passed``, :func:`analysis.harness.flight_row`)
when its plan was feasible, every robot body kept the declared share of the scenario's
d_safe (``[tracking] safety_fraction``) from every obstacle and stayed inside the map, the
robots kept apart, and the centre's RMS error stayed below d_safe / 4. A flight along an
infeasible plan, or a run that left no path to fly, fails: nothing is excluded. The
measured formation margin (the largest body excursion from the centre path) and what it
predicts are computed here too, for the claim and for the tracking section.
"""

from __future__ import annotations

import math

import pandas as pd

from ._measures import RateClaim, RateMeasure, _family
from ._registry import register_measure
from ._spec import ClaimSpec

__all__ = ["tracking_claim", "formation_margin_measured", "predicted_clearance"]


def _flag(flights: pd.DataFrame, key: str) -> pd.Series:
    """A stored boolean column, missing values false (a flight not flown)."""
    if key not in flights:
        return pd.Series(False, index=flights.index)
    return flights[key].astype("boolean").fillna(False).astype(bool)


def formation_margin_measured(flights: pd.DataFrame) -> float:
    """The formation margin measured from the flights planned at d_safe (no planning
    margin): the largest body excursion from the centre path over them (nan if none)."""
    if "max_excursion" not in flights or "planned_margin" not in flights:
        return math.nan
    own = flights[flights["planned_margin"].fillna(0) == 0]
    return float(own["max_excursion"].max()) if len(own) else math.nan


def predicted_clearance(flights: pd.DataFrame, margin: float) -> pd.Series:
    """Each flight's predicted body clearance: its plan's clearance minus ``margin`` (the
    triangle inequality: every body within ``margin`` of a path with clearance ``c`` keeps
    ``c - margin`` from the obstacles)."""
    return flights["path_clearance"] - margin


def _effect(sel: pd.DataFrame, passed: pd.Series) -> str:
    per = sel.assign(passed=passed).groupby("solver", sort=False)["passed"]
    planners = ", ".join(f"{s} {int(v.sum())}/{len(v)}" for s, v in per)
    flown = sel[_flag(sel, "flown")]
    text = (
        f"{int(passed.sum())} of {len(sel)} flights pass ({sel['problem'].nunique()} scenarios, "
        f"{sel['solver'].nunique()} planners, {sel['spawn'].nunique()} spawn layouts per path; "
        f"{planners}); plans feasible {int(_flag(sel, 'path_feasible').sum())}, bodies kept "
        f"d_safe {int(_flag(sel, 'safe').sum())}"
    )
    if len(flown):
        worst = flown.loc[(flown["min_clearance"] - flown["required_clearance"]).idxmin()]
        text += (
            f"; worst body clearance {worst['min_clearance']:.3f} against "
            f"{worst['required_clearance']:g} ({worst['problem']}, {worst['solver']})"
        )
    return text


def tracking_claim(
    spec: ClaimSpec, flights: pd.DataFrame, problems: list[str] | None = None
) -> RateClaim:
    """Every flight of every planner on the family's problems passes (module docstring).
    Supported if all do, contradicted if none does, otherwise not supported, with the
    counts per planner and the worst body clearance against the required one.
    ``problems``: the family (by default the problems its ``problems`` key names)."""
    named = list(dict(spec.family).get("problems", ())) if problems is None else problems
    sel = flights[flights["problem"].isin(named)] if len(flights) else flights
    if sel.empty:
        return RateClaim(spec, "not supported", "no flight stored", "the tracking stage is empty")
    if "passed" not in sel:
        return RateClaim(spec, "not supported", f"{len(sel)} flights stored",
                         "the flights predate the judgement at d_safe: fly them again")  # fmt: skip
    passed = _flag(sel, "passed")
    k, n = int(passed.sum()), len(sel)
    verdict = "supported" if k == n else "contradicted" if k == 0 else "not supported"
    reason = "every flight must pass; one along an infeasible plan fails (worst case reported)"
    return RateClaim(spec, verdict, _effect(sel, passed), reason)


register_measure(RateMeasure(
    "tracking",
    "every flight of every planner's path: the plan feasible, every body keeps d_safe from "
    "every obstacle and stays in the map, robots apart, centre RMS < d_safe/4",
    lambda spec, data: tracking_claim(spec, data.flights, _family(spec, data.identities())),
))  # fmt: skip
