"""Claims as a study file fixes them before the runs (its ``[[claims]]`` tables).

A family (or contrast) is a table of filters on the problems' identities in the store:
each key names an identity key of the problems' kind (``bbob = [1, 2]``, ``fitness =
["paper"]``), ``problems`` names problems, and the plural aliases of :data:`FAMILY_ALIASES`
(``instances``, ``functions``, ``dims``) read the identity keys they list. A problem
belongs when its value of every key is listed.

A paired claim may name ``clusters`` (the identity keys whose values form the top level of
its interval over problems; default ``["function"]``) and ``matched`` (the one of its
``controls`` a calibration matched to the treatment). A calibration claim (``measure =
"equivalence"``) names the ``measures`` it tests and its equivalence ``margin`` on A12
(default ``[0.44, 0.56]``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from planners.validation import check_keys, choice, fail, real, real_pair, string

from ._registry import MEASURES

__all__ = ["ClaimSpec", "parse_claims", "study_claims", "FAMILY_ALIASES", "DEFAULT_APART"]

#: Family keys as study files write them -> the identity keys they read (first present).
#: Data, not code: any other key of a family table is an identity key itself.
FAMILY_ALIASES: dict[str, tuple[str, ...]] = {
    "instances": ("instance",),
    "functions": ("function", "scenario"),
    "dims": ("dim",),
}
#: Problems a paired claim reports apart when its study file names none (``apart``).
DEFAULT_APART: tuple[tuple[str, tuple], ...] = (("instances", (0,)),)

_CLAIM_KEYS = {
    "id", "text", "measure", "treatment", "control", "controls", "boundaries", "family",
    "contrast", "alpha", "min_share", "threshold", "solver", "control_text", "apart",
    "clusters", "matched", "measures", "margin",
}  # fmt: skip
_FILTERS = ("family", "contrast", "apart")
Filters = tuple[tuple[str, tuple], ...]


def family_value(identity: Mapping[str, object], problem: str, key: str) -> object:
    """The value a family key reads from a problem (its identity and name); None if none."""
    if key == "problems":
        return problem
    return next((identity[k] for k in FAMILY_ALIASES.get(key, (key,)) if k in identity), None)


@dataclass(frozen=True)
class ClaimSpec:
    """A claim as a study file fixes it before the runs (see the module docstring).

    ``control_text`` names the control in sentences (``plain PSO``; its label otherwise);
    ``apart`` selects problems whose comparison is reported apart (not judged);
    ``clusters``, ``matched``, ``measures`` and ``margin``: see the module docstring.
    """

    id: str
    text: str
    measure: str
    treatment: str = "vpso"
    control: str = "pso"
    controls: tuple[str, ...] = ()
    boundaries: tuple[str, ...] = ()
    family: Filters = ()
    contrast: Filters | None = None
    alpha: float = 0.05
    min_share: float = 0.0
    threshold: float | None = None
    control_text: str = ""
    apart: Filters = DEFAULT_APART
    clusters: tuple[str, ...] = ("function",)
    matched: str = ""
    measures: tuple[str, ...] = ()
    margin: tuple[float, float] = (0.44, 0.56)

    @property
    def control_name(self) -> str:
        """How sentences name the control."""
        return self.control_text or self.control

    def label(self, solver: str, boundary: str | None) -> str:
        """The study's solver label of ``solver`` under ``boundary`` (``NAME-MODE``)."""
        return f"{solver}-{boundary}" if boundary else solver

    def filters(self, which: str = "family") -> Filters:
        """The filters of ``family``, ``contrast`` or ``apart``."""
        return {"family": self.family, "contrast": self.contrast or (), "apart": self.apart}[which]

    def selects(self, identity: Mapping[str, object], problem: str, which: str = "family"):
        """Whether a problem (its cell identity and name) belongs to the family, contrast or
        the problems reported apart."""
        return all(family_value(identity, problem, k) in v for k, v in self.filters(which))


def study_claims(config: Any) -> tuple[ClaimSpec, ...]:
    """The claims of a study (its ``[[claims]]`` tables, kept verbatim by the harness),
    validated: one line per error, naming the study file."""
    if not config.claims:
        return ()
    claims = parse_claims(json.loads(config.claims), config.source)
    _check_claim_solvers(claims, [s.label for s in config.solvers], config.source)
    return claims


def _check_claim_solvers(claims: Sequence[Any], labels: list[str], where: str) -> None:
    """Refuse a claim naming a solver the study does not run (under each of its
    boundary modes): its treatment, and the control of a comparison. (Its step-size
    ``controls`` may be added by the report, as ``pso-matched`` is, so they are not checked.)"""
    for i, claim in enumerate(claims):
        compared = claim.measure in ("auc", "final")
        for key, names in (("treatment", [claim.treatment]), ("control", [claim.control])):
            if key == "control" and not compared:
                continue
            for name in names:
                for boundary in claim.boundaries or (None,):
                    label = claim.label(name, boundary)
                    if label not in labels:
                        fail(
                            where,
                            f"claims[{i}].{key}",
                            f"names solver {label!r}, which the study does not run (it runs "
                            f"{', '.join(labels)})",
                            name,
                        )


def _strings(entry: dict, key: str, where: str, at: str) -> tuple[str, ...]:
    value = entry.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        fail(where, at + key, "must be a list of strings", value)
    return tuple(value)


def _filters(entry: dict, where: str, at: str) -> dict[str, Filters]:
    out = {}
    for key in _FILTERS:
        if key not in entry:
            continue
        table = entry[key]
        if not isinstance(table, dict):
            fail(where, at + key, "must be a table of filters", table)
        for k, v in table.items():
            if not isinstance(v, list) or not v:
                fail(where, f"{at}{key}.{k}", "must be a non-empty list", v)
        out[key] = tuple(sorted((k, tuple(v)) for k, v in table.items()))
    return out


def _claim(entry: dict, where: str, at: str) -> ClaimSpec:
    check_keys(entry, _CLAIM_KEYS, ("id", "text", "measure"), where, at)
    filters = _filters(entry, where, at)
    threshold = entry.get("threshold")
    if threshold is not None:
        threshold = real(threshold, where, at + "threshold", minimum=0, maximum=1)
    control_text = entry.get("control_text")
    if control_text is not None:
        control_text = string(control_text, where, at + "control_text")
    treatment = entry.get("treatment", entry.get("solver", "vpso"))
    controls = _strings(entry, "controls", where, at)
    matched = entry.get("matched", "")
    if matched and matched not in controls:
        fail(where, at + "matched", "must be one of the claim's controls", matched)
    margin = real_pair(entry.get("margin", [0.44, 0.56]), where, at + "margin", minimum=0)
    if not margin[0] < 0.5 < margin[1] <= 1:
        fail(where, at + "margin", "must be [low, high] with low < 0.5 < high <= 1", margin)
    measures = _strings(entry, "measures", where, at)
    for k, m in enumerate(measures):
        choice(m, MEASURES, where, f"{at}measures[{k}]")
    clusters = _strings(entry, "clusters", where, at) if "clusters" in entry else ("function",)
    if not clusters:
        fail(where, at + "clusters", "must name at least one identity key", [])
    return ClaimSpec(
        id=string(entry["id"], where, at + "id"),
        text=string(entry["text"], where, at + "text"),
        measure=choice(entry["measure"], MEASURES, where, at + "measure"),
        treatment=string(treatment, where, at + "treatment"),
        control=string(entry.get("control", "pso"), where, at + "control"),
        controls=controls,
        boundaries=_strings(entry, "boundaries", where, at),
        family=filters.get("family", ()),
        contrast=filters.get("contrast"),
        alpha=real(
            entry.get("alpha", 0.05), where, at + "alpha", minimum=0.0, maximum=0.5, strict=True
        ),  # fmt: skip
        min_share=real(
            entry.get("min_share", 0.0), where, at + "min_share", minimum=0.0, maximum=1.0
        ),
        threshold=threshold,
        control_text=control_text or "",
        apart=filters.get("apart", DEFAULT_APART),
        clusters=clusters,
        matched=matched,
        measures=measures,
        margin=margin,
    )


def parse_claims(data: object, where: str) -> tuple[ClaimSpec, ...]:
    """Validate the ``[[claims]]`` tables of a study file (one line per error)."""
    if not isinstance(data, list):
        fail(where, "claims", "must be an array of tables ([[claims]])", data)
    out = [_claim(entry, where, f"claims[{i}].") for i, entry in enumerate(data)]
    ids = [c.id for c in out]
    for i, cid in enumerate(ids):
        if cid in ids[:i]:
            fail(where, f"claims[{i}].id", "duplicates an earlier claim", cid)
    return tuple(out)
