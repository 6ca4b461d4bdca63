"""Report sections: each reads its studies' stores and returns Markdown and the files it
wrote. The report is the registered sections rendered in order (``_plan.SECTIONS``).

A section is any object with a ``name``, the ``studies`` it reads and
``render(inputs) -> Rendered`` (:class:`Section`); it writes its figures and CSV tables
into ``inputs.out``. Whatever a section quotes (labels, particles, iterations, runs) it
reads from the study file (``inputs.study(name).config``) or the store (``.data``), never
from its own text.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from importlib import metadata
from pathlib import Path
from typing import Protocol, runtime_checkable

from ._inputs import ReportInputs, StudyRun, plural
from ._measures import FunctionClaim
from ._registry import measure
from ._text import Claim, claims_table

__all__ = [
    "Section",
    "Rendered",
    "render_sections",
    "claim_rows",
    "HeaderSection",
    "ClaimsSection",
    "ReproducibilitySection",
]


@dataclass(frozen=True)
class Rendered:
    """A section's Markdown and the files it wrote (figures, CSV) into ``inputs.out``."""

    markdown: str
    files: tuple[Path, ...] = field(default=())


@runtime_checkable
class Section(Protocol):
    """One part of the report: reads ``inputs`` (stores through the harness readers),
    among them the studies it names in ``studies`` (the report runs those)."""

    name: str

    @property
    def studies(self) -> tuple[str, ...]: ...

    def render(self, inputs: ReportInputs) -> Rendered: ...


def render_sections(sections: Sequence[Section], inputs: ReportInputs) -> tuple[str, list[Path]]:
    """The Markdown of the sections in order, and every file they wrote."""
    parts, files = [], []
    for section in sections:
        r = section.render(inputs)
        if r.markdown:
            parts.append(r.markdown)
        files += r.files
    return "\n".join(parts), files


def claim_rows(inputs: ReportInputs) -> list[Claim]:
    """Every judged claim as a row, described by its registered measure; the verdict of a
    claim amended after results existed says when."""
    rows = []
    for study in inputs.studies:
        at = study.amended_at
        for j in inputs.judged.get(study.config.name, ()):
            row = j.row(measure(j.spec.measure).description)
            if at is not None:
                row = replace(row, verdict=f"{row.verdict} {amendment_note(at)}")
            rows.append(row)
    return rows


def amendment_note(at: str) -> str:
    """The note beside a verdict whose claims were amended at ``at``."""
    return f"(claims amended at {at} after results existed)"


def record_line(study: StudyRun) -> str:
    """When the study's claims were fixed, as its store records it."""
    name, rec = study.config.name, study.record
    if rec is None:
        return f"- `{name}`: no claims record in its store"
    digest = f"digest {rec.digest[:8]}" if rec.digest else "digest of no claims"
    if rec.after_results:
        line = f"- `{name}`: claims recorded at {rec.recorded_at} ({digest}), after results "
        line += "existed (the store predates the record; first run not on record)"
    else:
        first = rec.first_run_at or "not yet"
        line = f"- `{name}`: claims fixed at {rec.recorded_at} ({digest}), first run at {first}"
    if study.amended:
        now = rec.amendments[-1][0][:8] if rec.amendments else "?"
        line += f"; amended at {study.amended_at} (digest {now or 'none'}) after results "
        line += "existed: its verdicts are judged on the amended claims (`--amend-claims`)"
    return line


def _paired(inputs: ReportInputs) -> list[FunctionClaim]:
    return [j for j in inputs.all_judged() if isinstance(j, FunctionClaim)]


@dataclass(frozen=True)
class HeaderSection:
    """The title, how the report was made, and where the model is described."""

    title: str = (
        "Reproducing *Path Planning and Tracking for Multi-Robot System Based on Improved PSO*"
    )
    model: str = "docs/model.md"
    name: str = "header"

    @property
    def studies(self) -> tuple[str, ...]:
        """The studies this section reads."""
        return ()

    def render(self, inputs: ReportInputs) -> Rendered:
        quick = "**Quick report** (few runs and iterations: a smoke test, not evidence). "
        made = (
            f"Made by `{inputs.command}`. Everything below is read from the study stores that "
            "command writes into this folder (`*.db`, not committed: the same command makes "
            "them again, and resumes them when interrupted); tables are also saved as CSV "
            f"beside this file. The model and its readings of the paper are in `{self.model}`."
        )
        return Rendered(
            "\n".join([f"# {self.title}", "", (quick if inputs.quick else "") + made, ""])
        )


@dataclass(frozen=True)
class ClaimsSection:
    """Every claim of every study with its measure, effect, robustness and verdict."""

    name: str = "claims"

    @property
    def studies(self) -> tuple[str, ...]:
        """The studies this section reads."""
        return ()

    def render(self, inputs: ReportInputs) -> Rendered:
        paired = _paired(inputs)
        specs = [fc.spec for fc in paired]
        treatment = specs[0].treatment.upper() if specs else "the treatment"
        control = "/".join(dict.fromkeys(s.control_name for s in specs)) or "the control"
        alpha = specs[0].alpha if specs else 0.05
        intro = (
            "Each claim is judged by one primary measure fixed in its study file before the "
            f"runs. Against one control it is *supported* when the probability that {treatment}"
            " does better (A12, averaged over the family's problems; the paired probability of"
            " superiority beside it) has a 95% interval over problems above 0.5 (hierarchical "
            "bootstrap: function groups, then instances, then paired runs; the interval over "
            f"runs only beside it) and no problem of the family shows {treatment} worse (paired"
            f" Wilcoxon at raw p < {alpha:g}; paired runs share their initial swarm; wins count "
            "after Holm "
            "over the family's problems); it is *contradicted on F* where a function F of the "
            "family is significantly worse, whatever the pooled effect. A function claim holds"
            f" only if it is supported against {control} under every boundary mode and against"
            " the matched control (the control whose Vmax the calibration found equivalent to "
            f"{treatment}); not against it, it is *explained by step size* if the calibration "
            "found it equivalent, *step size not excluded* if not; supported under some modes "
            "only, *not robust*."
        )
        table = claims_table(claim_rows(inputs), control)
        record = [
            "Claims on record (each store keeps the digest of its study's claims and "
            "when they were fixed; a change after results is kept beside the first):",
            "",
        ]
        record += [record_line(s) for s in inputs.studies]
        return Rendered("\n".join(["## Claims", "", intro, "", *table, "", *record, ""]))


def _cpu_seconds() -> float | None:
    """User + system seconds of this process and of its finished child processes (the
    workers of a process pool; a Dask cluster's are not counted); None where the platform
    has no ``resource`` module."""
    try:
        import resource
    except ImportError:  # Windows
        return None
    own, children = (
        resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
    )
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _versions(packages: Sequence[str]) -> str:
    out = {"python": platform.python_version()}
    for pkg in packages:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return ", ".join(f"{a} {b}" for a, b in out.items())


@dataclass(frozen=True)
class ReproducibilitySection:
    """The command, versions, machine, and each study's seed, runs and store (last: its
    total wall time is the report's)."""

    packages: tuple[str, ...] = (
        "swarmpath", "numpy", "scipy", "pandas", "matplotlib", "casadi", "ompl", "ioh",
    )  # fmt: skip
    name: str = "reproducibility"

    @property
    def studies(self) -> tuple[str, ...]:
        """The studies this section reads."""
        return ()

    def render(self, inputs: ReportInputs) -> Rendered:
        lines = ["## Reproducibility", "", f"- command: `{inputs.command}`"]
        lines += [f"- versions: {_versions(self.packages)}", f"- machine: {platform.platform()}"]
        for r in inputs.studies:
            lines.append(
                f"- study `{r.config.name}`: master seed {r.config.seed}, "
                f"{plural(r.config.runs, 'run')} per cell, store `{r.db.name}` (not committed), "
                f"{r.ran} runs computed and "
                f"{r.skipped} already stored in {r.wall:.1f} s"
            )
        wall = time.perf_counter() - inputs.started
        cpu = _cpu_seconds()
        cpu_text = "" if cpu is None else f", CPU time {cpu:.0f} s (this process and its workers)"
        lines += [f"- total wall time: {wall:.1f} s{cpu_text}", ""]
        return Rendered("\n".join(lines))
