"""What the report runs: the studies its sections declare, in one place.

A section names the studies it reads (``studies``); each study is declared once
(:class:`ReportStudy`: its study file, how ``--quick`` cuts it, the studies whose results
it needs, how it is prepared from them, options of its run). The build derives from the
sections alone which studies run, in which order (what a study needs first, otherwise the
order of registration, which is the order the report lists them in) and how, quick or
full. A section with a study of its own is one file and one :func:`register_section`::

    register_section(ToySection(), ReportStudy("toy", QuickCut(1, {"iterations": 5})))
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from planners.validation import InputError

from ..harness import StudyConfig
from ._calibration import Calibration
from ._inputs import StudyRun
from ._sections import Section

__all__ = [
    "QuickCut",
    "ReportStudy",
    "Prior",
    "STUDIES",
    "SECTIONS",
    "register_study",
    "register_section",
    "planned",
]


@dataclass(frozen=True)
class QuickCut:
    """How ``--quick`` runs a study: ``runs`` per cell, solver ``params`` (as
    :meth:`StudyConfig.with_overrides` takes them) and which problems it keeps: those
    whose identity has one of the ``keep`` values, the ``first`` ones, or the first of
    each value of the identity key ``one_per`` (in the study file's order)."""

    runs: int
    params: Mapping[str, Any] = field(default_factory=dict)
    keep: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)
    first: int | None = None
    one_per: str | None = None

    def problems(self, cfg: StudyConfig) -> StudyConfig:
        """``cfg`` with only the problems ``--quick`` keeps."""
        kept = tuple(
            p
            for p in cfg.problems
            if all(p.identity().get(key) in values for key, values in self.keep.items())
        )
        if self.one_per is not None:
            seen: set[Any] = set()
            kept = tuple(
                p
                for p in kept
                if (v := p.identity().get(self.one_per)) not in seen and not seen.add(v)
            )
        return replace(cfg, problems=kept[: self.first])

    def settings(self, cfg: StudyConfig) -> StudyConfig:
        """``cfg`` with the runs and solver parameters of ``--quick``."""
        return cfg.with_overrides(runs=self.runs, **self.params)


@dataclass(frozen=True)
class ReportStudy:
    """How the report runs one study.

    ``quick`` None: ``--quick`` does not run it. ``source``: a shipped study's name or a
    study file (default: ``name``). ``needs``: the studies whose results ``prepare(cfg,
    prior)`` reads (they run first). ``options``: keywords of its ``run_study`` (such as
    ``batch=1``). ``requires``: modules without which it is not run (its section says so).
    """

    name: str
    quick: QuickCut | None
    source: str | Path | None = None
    needs: tuple[str, ...] = ()
    prepare: Callable[[StudyConfig, Prior], StudyConfig] | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    requires: tuple[str, ...] = ()

    def runs(self, quick: bool) -> bool:
        """Whether the report runs this study (``quick`` or full)."""
        if quick and self.quick is None:
            return False
        return all(importlib.util.find_spec(m) is not None for m in self.requires)


@dataclass(frozen=True)
class Prior:
    """What the studies already run offer to the next one's ``prepare``: each one's run
    and its judged claims, in the order they ran."""

    runs: Mapping[str, StudyRun] = field(default_factory=dict)
    judged: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)

    def calibration(self, study: str | None = None) -> Calibration | None:
        """The first judged calibration claim (of ``study``; then one line if it has none,
        e.g. ``measure = "equivalence"`` missing); None when no study gave one."""
        names = [study] if study is not None else list(self.judged)
        found = (j for n in names for j in self.judged.get(n, ()) if isinstance(j, Calibration))
        cal = next(found, None)
        if cal is None and study is not None:
            raise InputError(f'report: {study} has no calibration claim (measure = "equivalence")')
        return cal


#: name -> declaration, in the order the report lists them (:func:`register_study`).
STUDIES: dict[str, ReportStudy] = {}

#: The report's sections in the order it renders them (:func:`register_section`).
SECTIONS: list[Section] = []


def register_study(study: ReportStudy) -> ReportStudy:
    """Declare how the report runs ``study.name`` (the same declaration again is a no-op);
    returns it."""
    if not isinstance(study, ReportStudy):
        raise InputError(f"report study {study!r}: not a ReportStudy")
    old = STUDIES.setdefault(study.name, study)
    if old != study:
        raise InputError(f"report study {study.name!r} is already declared otherwise")
    return study


def register_section(
    section: Section, *studies: ReportStudy, before: str | None = "reproducibility"
) -> Section:
    """Add ``section`` to the report before the section named ``before`` (at the end when
    there is none, or with None), with the declarations of the studies it reads that are
    not declared yet; returns it."""
    if not isinstance(section, Section):
        raise InputError(f"report section {section!r}: needs name, studies and render()")
    if any(s.name == section.name for s in SECTIONS):
        raise InputError(f"report section {section.name!r} is already registered")
    for study in studies:
        register_study(study)
    names = [s.name for s in SECTIONS]
    SECTIONS.insert(names.index(before) if before in names else len(names), section)
    return section


def planned(sections: Sequence[Section], quick: bool) -> tuple[ReportStudy, ...]:
    """The studies ``sections`` read and the ones they need, each after what it needs and
    otherwise in the order of :data:`STUDIES`; those the report does not run (``--quick``,
    a module missing) left out."""
    rank = {name: i for i, name in enumerate(STUDIES)}
    order: dict[str, ReportStudy] = {}

    def visit(name: str, path: tuple[str, ...]) -> None:
        if name in path:
            raise InputError(f"report: studies needing each other: {' -> '.join((*path, name))}")
        if name in order:
            return
        study = STUDIES.get(name)
        if study is None:
            raise InputError(f"report: no declaration of study {name!r} (register_study)")
        for need in sorted(study.needs, key=lambda n: rank.get(n, len(rank))):
            visit(need, (*path, name))
        order[name] = study

    wanted = {name for s in sections for name in s.studies}
    for name in sorted(wanted, key=lambda n: rank.get(n, len(rank))):
        visit(name, ())
    out = tuple(s for s in order.values() if s.runs(quick))
    ran = {s.name for s in out}
    for s in out:
        missing = [n for n in s.needs if n not in ran]
        if missing:
            raise InputError(f"report: study {s.name} needs {', '.join(missing)}, not run here")
    return out
