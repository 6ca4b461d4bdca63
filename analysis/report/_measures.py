"""The claim measures and the evidence they compute from the stores only: the function
claims (with their controls, the matched one judged by the calibration of
``_calibration.py``, and boundary modes), the rates, and the former tuning rule.

Everything here is a pure function of stored runs and the study's pre-specified claims
(:class:`analysis.report.ClaimSpec`); the report renders what it returns. The built-in
measures are registered at the end of this module (:func:`register_measure`): a
:class:`PairedMeasure` gives a value per run, judged in pairs against the controls; a
:class:`RateMeasure` judges a share of runs or flights.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pandas as pd

from planners.validation import InputError

from ..evidence import default_targets
from ._calibration import Calibration
from ._claims import Comparison, Judgement, compare, ecdf_area
from ._claims import judge as judge_claim
from ._effects import Effects, cluster_labels, effects, interval
from ._inputs import StudyData
from ._registry import measure, register_measure
from ._spec import ClaimSpec, family_value
from ._text import Claim, family_text

__all__ = [
    "PairedMeasure",
    "RateMeasure",
    "judge_claims",
    "tuned_vmax",
    "claim_values",
    "FunctionClaim",
    "function_claim",
    "stability_range",
    "wilson",
    "RateClaim",
    "feasible_rate_claim",
]

_TUNED = re.compile(r"^pso-v(?P<vmax>[0-9.]+)-(?P<mode>\w+)$")


def _vmax_by_mode(labels: list[str], cells: pd.DataFrame | None) -> dict[str, list]:
    """Mode -> [(Vmax, label)]: from each label's recorded parameters (``boundary``,
    ``vmax``) when the cells are given, else from labels ``pso-v{VMAX}-{MODE}``."""
    by_mode: dict[str, list[tuple[float, str]]] = {}
    if cells is not None:
        data = StudyData(cells=cells)
        for label in labels:
            params = data.params(label)
            if "vmax" in params and "boundary" in params:
                by_mode.setdefault(params["boundary"], []).append((float(params["vmax"]), label))
        return by_mode
    for label in labels:
        m = _TUNED.match(label)
        if m:
            by_mode.setdefault(m["mode"], []).append((float(m["vmax"]), label))
    return by_mode


def tuned_vmax(runs: pd.DataFrame, cells: pd.DataFrame | None = None) -> dict[str, float]:
    """The former tuning rule (the report now matches the control by calibration,
    :func:`analysis.report.calibrate`): per boundary mode, the Vmax whose median final
    error has the best mean rank over the tuning problems (ties: the smaller Vmax). Each
    solver's mode and Vmax are read from its stored parameters (``cells``), or without them
    from labels ``pso-v{VMAX}-{MODE}``."""
    ok = runs[runs["status"] == "ok"]
    med = ok.groupby(["problem", "solver"])["error"].median().unstack("solver")
    by_mode = _vmax_by_mode(list(med.columns), cells)
    if not by_mode:
        raise InputError("tuning: no solver with a boundary mode and a Vmax")
    out: dict[str, float] = {}
    for mode, items in by_mode.items():
        ranks = med[[label for _, label in items]].rank(axis=1).mean()
        best = min(items, key=lambda item: (round(float(ranks[item[1]]), 12), item[0]))
        out[mode] = best[0]
    return out


def _final(spec: ClaimSpec, runs: pd.DataFrame, history: pd.DataFrame) -> pd.DataFrame:
    """The stored ``error`` (``fun - f*``) of every run."""
    ok = runs[runs["status"] == "ok"]
    return ok[["problem", "solver", "run"]].assign(value=ok["error"].astype(float))


def _auc(spec: ClaimSpec, runs: pd.DataFrame, history: pd.DataFrame) -> pd.DataFrame:
    """The ECDF area of each run (:func:`analysis.report.ecdf_area`) with the default
    targets per problem (21 precisions from the median initial error down to 1e-8: the
    initial swarms are the same for every solver, so the targets are too) and the largest
    budget on the problem."""
    ok = runs[runs["status"] == "ok"]
    hist = history.merge(ok[["problem", "solver", "run"]], on=["problem", "solver", "run"])
    problems = hist["problem"].drop_duplicates().tolist()
    targets = {p: default_targets(ok, hist, p) for p in problems}
    budget = hist.groupby("problem")["nfev"].max().to_dict()
    return ecdf_area(hist, targets, budget)


def claim_values(
    spec: ClaimSpec, runs: pd.DataFrame, history: pd.DataFrame
) -> tuple[pd.DataFrame, bool]:
    """The primary measure of every run (``problem, solver, run, value``) and whether
    larger values are better, by the claim's registered :class:`PairedMeasure`."""
    m = measure(spec.measure)
    if not isinstance(m, PairedMeasure):
        raise InputError(f"claim {spec.id!r}: measure {spec.measure!r} is not a paired measure")
    return m.values(spec, runs, history), m.higher_is_better


@dataclass(frozen=True)
class FunctionClaim:
    """A function claim's judgement, its comparisons, the contrast (``especially``: mode ->
    (family minus contrast A12, lo, hi)) and the family's functions that carry it (mode ->
    names whose own A12 exceeds the contrast's, interval of the difference above 0)."""

    spec: ClaimSpec
    judgement: Judgement
    primary: dict[str, Comparison]
    controls: dict[str, dict[str, Comparison]]
    contrast: dict[str, tuple[float, float, float]]  # mode -> (difference, lo, hi)
    textbook: Comparison | None  # on the problems the claim reports apart
    carriers: dict[str, tuple[str, ...]] = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        return self.judgement.verdict

    def row(self, description: str) -> Claim:
        """The claim's row of the claims table (``description``: its measure's)."""
        spec, j = self.spec, self.judgement
        main = j.primary
        (lo, hi), (rlo, rhi), (plo, phi) = main.ci, main.ci_runs, main.ps_ci
        effect = f"A12 {main.effect:.2f} [{lo:.2f}, {hi:.2f}] over problems ([{rlo:.2f}, "
        effect += f"{rhi:.2f}] over runs), paired PS {main.ps:.2f} [{plo:.2f}, {phi:.2f}]; "
        effect += f"better on {main.wins} (Holm), worse on {main.raw_losses} (raw p) of {main.n}"
        if main.contradicted_on:
            effect += f"; {main.worse_text()}"
        if self.contrast:
            mode, (d, dlo, dhi) = next(iter(self.contrast.items()))
            effect += f"; A12 on the family minus on the contrast {d:+.2f} [{dlo:+.2f}, {dhi:+.2f}]"
            effect += f", carried by {', '.join(self.carriers.get(mode, ())) or 'no function'}"
        boundaries = ", ".join(f"{m}: {v}" for m, v in j.boundaries.items())
        controls = (
            "; ".join(f"{c}: {v}" if ":" not in v else f"{c} ({v})" for c, v in j.controls.items())
            or "-"
        )
        text = f"{description} ({family_text(spec.family)})"
        return Claim(spec.text, text, effect, boundaries, controls, j.verdict, j.reason)


def _family(spec: ClaimSpec, identities: dict[str, dict], which: str = "family") -> list[str]:
    """The stored problems a claim's filters select; a filter key that no stored problem
    has is an error (a misspelt identity key would otherwise select nothing silently)."""
    for key, _ in spec.filters(which):
        if all(family_value(i, p, key) is None for p, i in identities.items()):
            raise InputError(f"claim {spec.id!r}: {which} key {key!r} is no identity key of "
                             "the stored problems")  # fmt: skip
    return [p for p, ident in identities.items() if spec.selects(ident, p, which)]


def function_claim(
    spec: ClaimSpec,
    runs: pd.DataFrame,
    history: pd.DataFrame,
    cells: pd.DataFrame,
    *,
    rng=0,
    calibration: Calibration | None = None,
) -> FunctionClaim:
    """Judge a function claim: the primary comparison under every boundary mode, against
    every step-size control (the claim's ``matched`` one judged with the ``calibration``'s
    equivalence per mode), and for an ``especially`` claim (``contrast``) the A12 on the
    family must exceed the contrast's (an interval over problems of the difference above
    0), naming the family's functions that carry the difference."""
    values, higher = claim_values(spec, runs, history)
    ids = StudyData(cells=cells).identities()
    family = _family(spec, ids)
    if not family:
        raise InputError(f"claim {spec.id!r}: no stored problem in its family")
    modes = spec.boundaries or (None,)
    kw = {"higher_is_better": higher, "alpha": spec.alpha, "min_share": spec.min_share}
    kw |= {"measure": spec.measure, "rng": rng, "identity": ids, "clusters": spec.clusters}
    t = {m: spec.label(spec.treatment, m) for m in modes}
    primary = {m or "-": compare(values, t[m], spec.label(spec.control, m), family, **kw)
               for m in modes}  # fmt: skip
    controls = {
        c: {m or "-": compare(values, t[m], spec.label(c, m), family, **kw) for m in modes}
        for c in spec.controls
    }
    contrast: dict[str, tuple[float, float, float]] = {}
    carriers: dict[str, tuple[str, ...]] = {}
    if spec.contrast is not None:
        other = _family(spec, ids, "contrast")
        for m in modes:
            e = effects(values[values["problem"].isin([*family, *other])], t[m],
                        spec.label(spec.control, m), higher_is_better=higher, rng=rng)  # fmt: skip
            diff, carriers[m or "-"] = _especially(e, family, other, ids, spec.clusters, rng)
            contrast[m or "-"] = diff
            if primary[m or "-"].verdict == "supported" and not diff[1] > 0:
                primary[m or "-"] = _demote(primary[m or "-"])
    default = modes[0] or "-"
    textbook = None
    book = [p for p, ident in ids.items() if spec.selects(ident, p, "apart")] if spec.apart else []
    if book:
        textbook = compare(values, t[modes[0]], spec.label(spec.control, modes[0]), book, **kw)
    equivalent = dict(calibration.equivalent) if calibration is not None else {}
    judgement = judge_claim(primary, controls, default=default, control=spec.control_name,
                            matched=spec.matched or None, equivalent=equivalent)  # fmt: skip
    return FunctionClaim(spec, judgement, primary, controls, contrast, textbook, carriers)


def _demote(c: Comparison) -> Comparison:
    """A comparison that is supported on the family but not *especially* there."""
    return replace(c, verdict="not supported")


def _especially(e: Effects, family, other, ids, clusters, rng):
    """Pooled A12 on ``family`` minus on ``other`` with an interval over problems (the two
    sets are disjoint, so their resamples are independent), and the family's functions
    whose own A12 (dimensions as strata) minus the contrast's has an interval above 0."""
    gen = np.random.default_rng(rng)
    fam, oth = e.subset(family), e.subset(other)
    if not (fam.problems and oth.problems):
        return (math.nan, math.nan, math.nan), ()
    sb = oth.over_problems(cluster_labels(oth.problems, ids, clusters), rng=gen)
    sa = fam.over_problems(cluster_labels(fam.problems, ids, clusters), rng=gen)
    carriers = []
    for f in dict.fromkeys(ids[p].get("function") for p in fam.problems):
        sub = fam.subset([p for p in fam.problems if ids[p].get("function") == f])
        dims = [ids[p].get("dim") for p in sub.problems]
        sf = sub.over_problems(dims, rng=gen, resample=False)
        if f is not None and interval(sf - sb)[0] > 0:
            carriers.append(str(f))
    return (fam.point() - oth.point(), *interval(sa - sb)), tuple(carriers)


def stability_range(c1: float, c2: float) -> tuple[float, float] | None:
    """The inertia weights ``w`` for which PSO with these coefficients is order-2 stable
    (Poli's condition ``c1 + c2 < 24 (1 - w^2) / (7 - 5 w)``), or None if there are none.

    ``24 (1 - w^2) = (c1 + c2)(7 - 5 w)`` is the quadratic ``24 w^2 - 5 c w + 7 c - 24 = 0``
    in ``w`` with ``c = c1 + c2``; the stable weights lie between its roots (within
    ``(-1, 1)``).
    """
    c = c1 + c2
    disc = (5 * c) ** 2 - 4 * 24 * (7 * c - 24)
    if disc < 0:
        return None
    r = math.sqrt(disc)
    lo, hi = (5 * c - r) / 48, (5 * c + r) / 48
    lo, hi = max(lo, -1.0), min(hi, 1.0)
    return (lo, hi) if lo < hi else None


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval of a share ``k / n`` (95% by default)."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (centre - half, centre + half)


@dataclass(frozen=True)
class RateClaim:
    """A claim judged by a share of runs or flights (paths, tracking)."""

    spec: ClaimSpec
    verdict: str
    effect: str
    reason: str

    def row(self, description: str) -> Claim:
        """The claim's row of the claims table (``description``: its measure's)."""
        text = f"{description} ({family_text(self.spec.family)})"
        return Claim(self.spec.text, text, self.effect, "-", "-", self.verdict, self.reason)


def feasible_rate_claim(
    spec: ClaimSpec, runs: pd.DataFrame, problems: list[str] | None = None
) -> RateClaim:
    """Share of the solver's runs on the family's problems whose path is feasible (exact
    clearance >= d_safe, inside the map): supported if its Wilson interval lies above the
    pre-specified threshold, contradicted if below, otherwise not supported.
    ``problems``: the family (by default the problems its ``problems`` key names)."""
    family = _named(spec) if problems is None else problems
    sel = runs[runs["solver"].eq(spec.treatment) & runs["problem"].isin(family)]
    n = len(sel)
    k = int((sel["feasible"].fillna(False).astype(bool) & sel["status"].eq("ok")).sum())
    lo, hi = wilson(k, n)
    t = spec.threshold if spec.threshold is not None else 0.5
    verdict = "supported" if lo > t else "contradicted" if hi < t else "not supported"
    effect = (
        f"{k} of {n} runs feasible: {100 * k / max(n, 1):.0f}% [{100 * lo:.0f}, {100 * hi:.0f}]"
    )
    reason = f"the 95% Wilson interval against the pre-specified {100 * t:.0f}%"
    return RateClaim(spec, verdict, effect, reason)


def _named(spec: ClaimSpec) -> list[str]:
    return list(dict(spec.family).get("problems", ()))


@dataclass(frozen=True)
class PairedMeasure:
    """A value per run (``values(spec, runs, history)``: ``problem, solver, run, value``),
    judged in pairs against the claim's control and step-size controls under its boundary
    modes (:func:`function_claim`)."""

    name: str
    description: str
    higher_is_better: bool
    values: Callable[[ClaimSpec, pd.DataFrame, pd.DataFrame], pd.DataFrame]

    def judge(
        self, spec: ClaimSpec, data: StudyData, calibration: Calibration | None = None
    ) -> FunctionClaim:
        return function_claim(spec, data.runs, data.history, data.cells, calibration=calibration)


@dataclass(frozen=True)
class RateMeasure:
    """A share of runs or flights against a threshold (``rate(spec, data)``)."""

    name: str
    description: str
    rate: Callable[[ClaimSpec, StudyData], RateClaim]
    higher_is_better: bool = True

    def judge(self, spec: ClaimSpec, data: StudyData) -> RateClaim:
        return self.rate(spec, data)


def judge_claims(
    specs: tuple[ClaimSpec, ...], data: StudyData, calibration: Calibration | None = None
) -> tuple[Any, ...]:
    """Every claim of a study judged by its registered measure, in the file's order (a
    paired claim's matched control judged with the ``calibration``'s equivalence)."""
    out = []
    for s in specs:
        m = measure(s.measure)
        paired = isinstance(m, PairedMeasure)
        out.append(m.judge(s, data, calibration) if paired else m.judge(s, data))
    return tuple(out)


# The built-in measures: one registration each.
register_measure(PairedMeasure("auc", "area under each run's ECDF over log evaluations "
                               "(21 targets per problem)", True, _auc))  # fmt: skip
register_measure(PairedMeasure("final", "final error f - f*", False, _final))
register_measure(RateMeasure(
    "feasible-rate", "share of runs whose best path keeps d_safe (exact clearance)",
    lambda spec, data: feasible_rate_claim(spec, data.runs, _family(spec, data.identities())),
))  # fmt: skip
