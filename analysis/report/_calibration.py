"""The calibration stage: which PSO Vmax moves like VPSO, by an equivalence test.

A calibration claim (``measure = "equivalence"`` in a study file, fixed before the runs)
names the treatment (``vpso``), the control solver whose Vmax grid the study runs
(``pso``, one label per Vmax and boundary mode), the paired measures compared
(``measures``: ``auc``, ``final``) and the margin on A12 (``margin``, e.g. [0.44, 0.56]).
Per boundary mode and Vmax of the grid, on every measure:

- the A12 that the treatment is better, averaged over the problems, with a 95% interval
  from a stratified hierarchical bootstrap (the claim's ``clusters``, by default functions,
  are kept, since the test instances have the same functions and dimensions; problems
  within a cluster and paired runs are resampled);
- the TOST p-value of equivalence within the margin (:func:`analysis.evidence.tost`, on the
  bootstrap's standard error).

The rule: the matched Vmax of a mode is the grid value whose larger TOST p over the
measures is smallest (ties: the A12 closer to 0.5, then the smaller Vmax); it is
*equivalent* when that p is below ``alpha`` on every measure, otherwise it is only the
closest and the verdict says no grid value is equivalent.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from planners.validation import InputError

from ..evidence import tost
from ._effects import cluster_labels, effects, interval
from ._inputs import StudyData
from ._registry import measure, register_measure
from ._spec import ClaimSpec
from ._text import Claim, family_text

__all__ = ["Calibration", "calibrate", "grid_labels", "EquivalenceMeasure", "MATCHED"]

#: The label of the matched control the report adds to the functions study (``-MODE``).
MATCHED = "pso-matched"


@dataclass(frozen=True)
class Calibration:
    """A calibration claim's table (``boundary, vmax, label, measure, a12, lo, hi, se,
    p_tost, equivalent``), the matched Vmax per mode and whether it is equivalent."""

    spec: ClaimSpec
    table: pd.DataFrame = field(repr=False)
    vmax: dict[str, float]
    equivalent: dict[str, bool]

    @property
    def verdict(self) -> str:
        return "supported" if self.equivalent and all(self.equivalent.values()) else "not supported"

    def row(self, description: str) -> Claim:
        """The calibration's row of the claims table."""
        spec = self.spec
        found = ", ".join(
            f"{m}: Vmax {v:g} {'equivalent' if self.equivalent[m] else 'closest, not equivalent'}"
            for m, v in self.vmax.items()
        )
        lo, hi = spec.margin
        text = f"{description} ({family_text(spec.family)})"
        effect = f"matched {found} (TOST on A12 within [{lo:g}, {hi:g}], alpha {spec.alpha:g})"
        missing = [m for m, ok in self.equivalent.items() if not ok]
        reason = (
            "a Vmax of the grid is equivalent on every measure under every mode"
            if not missing
            else f"no Vmax of the grid is equivalent under {', '.join(missing)}"
        )
        return Claim(spec.text, text, effect, "-", "-", self.verdict, reason)


def grid_labels(spec: ClaimSpec, cells: pd.DataFrame) -> dict[str, list[tuple[float, str]]]:
    """Mode -> [(Vmax, label)] of the control solver's cells (their recorded parameters)."""
    out: dict[str, list[tuple[float, str]]] = {}
    for c in cells.drop_duplicates("solver").itertuples(index=False):
        solver = c.config["solver"]
        params = solver.get("params", {})
        if solver.get("name") == spec.control and "vmax" in params and "boundary" in params:
            out.setdefault(params["boundary"], []).append((float(params["vmax"]), c.solver))
    return {m: sorted(v) for m, v in out.items()}


def calibrate(spec: ClaimSpec, data: StudyData, *, n_boot: int = 1000, rng: int = 0) -> Calibration:
    """The calibration table and the matched Vmax per mode (see the module docstring)."""
    ids = data.identities()
    family = [p for p, i in ids.items() if spec.selects(i, p)]
    grid = grid_labels(spec, data.cells)
    modes = spec.boundaries or tuple(grid)
    if not family or not all(grid.get(m) for m in modes) or not spec.measures:
        raise InputError(f"claim {spec.id!r}: no grid of {spec.control} Vmax on its family")
    gen = np.random.default_rng(rng)
    rows = []
    for name in spec.measures:
        m = measure(name)
        values = m.values(spec, data.runs, data.history)
        values = values[values["problem"].isin(family)]
        for mode in modes:
            t = spec.label(spec.treatment, mode)
            for vmax, label in grid[mode]:
                row = _row(spec, values, t, label, m.higher_is_better, ids, n_boot, gen)
                rows.append(row | {"boundary": mode, "vmax": vmax, "label": label, "measure": name})
    table = pd.DataFrame(rows)[["boundary", "vmax", "label", "measure", "a12", "lo", "hi", "se",
                                "p_tost", "equivalent"]]  # fmt: skip
    vmax, equivalent = {}, {}
    for mode in modes:
        per = table[table["boundary"] == mode].groupby("vmax")
        worst = per["p_tost"].max()
        dist = per["a12"].apply(lambda a: float(np.max(np.abs(a - 0.5))))
        best = min(worst.index, key=lambda v: (worst[v], dist[v], v))
        vmax[mode], equivalent[mode] = float(best), bool(worst[best] < spec.alpha)
    return Calibration(spec, table, vmax, equivalent)


def _row(spec, values, treatment, control, higher, ids, n_boot, gen) -> dict:
    eff = effects(values, treatment, control, higher_is_better=higher, n_boot=n_boot, rng=gen)
    labels = cluster_labels(eff.problems, ids, spec.clusters)
    boot = eff.over_problems(labels, n_boot=n_boot, rng=gen, resample=False)
    a, se = eff.point(), float(np.std(boot, ddof=1)) if boot.size > 1 else np.nan
    lo, hi = interval(boot)
    p = tost(a, se, *spec.margin)
    return {"a12": a, "lo": lo, "hi": hi, "se": se, "p_tost": p, "equivalent": p < spec.alpha}


@dataclass(frozen=True)
class EquivalenceMeasure:
    """The calibration claim's measure (:func:`calibrate`)."""

    name: str = "equivalence"
    description: str = "TOST of PSO(Vmax) against the treatment on A12, per Vmax of a grid"
    higher_is_better: bool = True

    def judge(self, spec: ClaimSpec, data: StudyData) -> Calibration:
        return calibrate(spec, data)


register_measure(EquivalenceMeasure())
