"""The paper report: run the shipped paper studies and write ``DIR/README.md``.

Experiment and analysis are separate. The report runs the studies through the harness
into stores inside ``DIR`` (an interrupted report resumes), then only reads them:

1. ``paper-tuning``: the calibration, PSO over a Vmax grid beside VPSO on separate
   instances; its equivalence claim picks the matched control (``_calibration.py``);
2. ``paper-functions``: PSO, VPSO and the step-size controls under three boundary modes,
   with the matched control added as cells of the same store;
3. ``paper-paths``: the path planners on the shipped scenes, OMPL beside them;
4. ``paper-tracking``: robots flying along the refined paths (a study stage);
5. ``paper-scenes``: "a path is found" per planner over the shipped and generated scenes;
6. ``baselines-10d``: PSO and VPSO beside DE, CMA-ES, random search and Nelder-Mead on
   the four functions (its section follows the function section);
7. ``paper-bbob``: the COCO-style BBOB section (needs ``ioh``; skipped by ``--quick``,
   and the section says so).
8. ``paper-budgets``: the anytime claim's measure at several budgets (``_budget_section``);
9. ``paper-anytime``: path planners' gap against CPU time and evaluations, a task per run.

Each study's store records when its claims were fixed (their digest, the time, the first
run); a study whose claims changed after results existed is refused unless
``amend_claims`` is given, and then its verdicts say when the claims were amended.

Each claim is judged by the primary measure its study file fixes before the runs, looked
up in the measure registry (``_registry.MEASURES``); then the sections of ``SECTIONS``
render in order, each reading its studies' stores and writing its figures and CSV tables
beside the Markdown (``_sections.py``: the protocol).
"""

from __future__ import annotations

import importlib.util
import logging
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from planners import InputError

from ..harness import (
    Executor,
    StudyConfig,
    claims_digest,
    executor_for,
    load_study,
    read_claims,
    run_study,
)
from ._budget_section import AnytimeSection, BudgetsSection, anytime_study, budgets_study
from ._calibration import MATCHED, Calibration
from ._function_sections import FunctionsSection, StabilitySection
from ._inputs import ReportInputs, StudyRun
from ._measures import judge_claims
from ._path_sections import PathsSection
from ._scenes_section import ScenesSection, quick_scenes
from ._sections import (
    ClaimsSection,
    HeaderSection,
    ReproducibilitySection,
    Section,
    claim_rows,
    render_sections,
)
from ._suite_section import BaselinesSection, SuiteSection
from ._text import Claim
from ._tracking_section import TrackingSection

__all__ = ["build_report", "QUICK", "Claim", "ReportOutcome", "SECTIONS", "MATCHED"]

log = logging.getLogger(__name__)

#: --quick: runs per cell and solver parameters for each study (paper-bbob is skipped).
QUICK = {
    "paper-tuning": (2, {"iterations": 60}),
    "paper-functions": (2, {"iterations": 60}),
    "paper-paths": (2, {"iterations": 30, "routes": 1, "k": 1, "time_limit": 0.1}),
    "paper-tracking": (
        1,
        {"iterations": 30, "routes": 1, "time_limit": 0.1, "tracking": {"spawn_seeds": 2}},
    ),
    "paper-scenes": (1, {"iterations": 30, "routes": 1, "k": 1, "time_limit": 0.1}),  # 2 scenes
    "baselines-10d": (2, {"max_nfev": 500}),
    "paper-budgets": (2, {"iterations": 30}),
    "paper-anytime": (1, {"iterations": 10, "routes": 1, "time_limit": 0.03}),
}

#: --quick also keeps only the problems whose identity has these values (a smoke test of
#: every stage in about a minute): one tuning instance, the tracking study's first scenes.
QUICK_PROBLEMS: dict[str, dict[str, tuple[Any, ...]]] = {
    "paper-tuning": {"instance": (11,)},
    "paper-tracking": {"scenario": ("paper", "single-disk")},
}


def _quick_problems(cfg: StudyConfig) -> StudyConfig:
    keep = QUICK_PROBLEMS.get(cfg.name)
    if not keep:
        return cfg
    problems = tuple(
        p
        for p in cfg.problems
        if all(p.identity().get(key) in values for key, values in keep.items())
    )
    return replace(cfg, problems=problems)


#: The report's sections, in order: ``build_report`` renders these.
SECTIONS: tuple[Section, ...] = (
    HeaderSection(),
    ClaimsSection(),
    StabilitySection(study="paper-functions"),
    FunctionsSection(study="paper-functions", tuning="paper-tuning", matched=MATCHED),
    BaselinesSection(study="baselines-10d"),
    BudgetsSection(study="paper-budgets"),
    PathsSection(study="paper-paths", tracking="paper-tracking"),
    AnytimeSection(study="paper-anytime", paths="paper-paths", pipeline="vpso+ipopt"),
    TrackingSection(study="paper-tracking"),
    ScenesSection(study="paper-scenes"),
    SuiteSection(study="paper-bbob"),
    ReproducibilitySection(),
)


@dataclass(frozen=True)
class ReportOutcome:
    """What :func:`build_report` wrote, and what each study computed or found stored."""

    readme: Path
    claims: tuple[Claim, ...]
    studies: tuple[tuple[str, int, int], ...]  # (study name, runs computed, runs already stored)
    files: tuple[Path, ...] = ()  # every figure and table the sections wrote


def _run(
    cfg: StudyConfig, out: Path, quick: bool, amend_claims: bool = False, **kw: Any
) -> StudyRun:
    if quick:
        runs, params = QUICK[cfg.name]
        cfg = _quick_problems(cfg).with_overrides(runs=runs, **params)
    db = out / f"{cfg.name}{'-quick' if quick else ''}.db"
    if not amend_claims and db.is_file():  # refused before computing (the store untouched)
        _refuse_amended(StudyRun(cfg, db, record=_record(cfg, db)))
    res = run_study(cfg, db, **kw)
    log.info("%s: %d runs computed, %d already stored", cfg.name, res.ran, res.skipped)
    run = StudyRun(cfg, db, res.ran, res.skipped, res.wall_time_s, record=_record(cfg, db))
    if not amend_claims:
        _refuse_amended(run)
    return run


def _record(cfg: StudyConfig, db: Path) -> Any:
    """The study's claims record in its store (None in a store made before the record)."""
    return read_claims(db).get(cfg.name)


def _refuse_amended(run: StudyRun) -> None:
    """One line if the study's claims differ from the ones its store fixed before results."""
    rec = run.record
    if rec is None or not run.amended:
        return
    if rec.first_run_at is None and not rec.after_results and not rec.amendments:
        return  # no result yet: the claims are still being fixed
    digest = claims_digest(run.config.claims)
    since = rec.amended_at(digest)
    raise InputError(
        f"report: the claims of study {run.config.name} changed after results existed (fixed "
        f"at {rec.recorded_at} as digest {rec.digest[:8] or 'none'}, now {digest[:8] or 'none'}"
        f"{f' since {since}' if since else ''}, store {run.db}); not judged: restore the "
        "claims or pass --amend-claims to judge the amended ones"
    )


def _functions(out: Path, quick: bool, kw: dict[str, Any]):
    """The calibration study and its judged claims, then the functions study with the
    matched control (one cell per mode at the calibrated Vmax)."""
    tuning = _run(load_study("paper-tuning"), out, quick, **kw)
    judged = judge_claims(tuning.claims, tuning.data)
    cal = next((j for j in judged if isinstance(j, Calibration)), None)
    if cal is None:
        raise InputError('report: paper-tuning has no calibration claim (measure = "equivalence")')
    cfg = load_study("paper-functions")
    for mode, value in sorted(cal.vmax.items()):
        cfg = cfg.with_solver("pso", f"{MATCHED}-{mode}", boundary=mode, vmax=value)
    return tuning, _run(cfg, out, quick, **kw), cal, judged


def with_matched(cfg: StudyConfig, vmax: float, mode: str = "reflect") -> StudyConfig:
    """``cfg`` with its step-size control at the calibrated Vmax: every PSO labelled
    ``pso-vmatch[-SUFFIX]`` becomes ``pso-matched[-SUFFIX]``, its other parameters kept."""
    kept, add = [], []
    for s in cfg.solvers:
        if s.label.startswith("pso-vmatch"):
            params = {k: v for k, v in s.params if k not in ("vmax", "boundary")}
            add.append((s.label.replace("pso-vmatch", MATCHED, 1), params))
        else:
            kept.append(s)
    cfg = replace(cfg, solvers=tuple(kept))
    for label, params in add:
        cfg = cfg.with_solver("pso", label, boundary=mode, vmax=vmax, **params)
    return cfg


def _bbob(out: Path, quick: bool, kw: dict[str, Any], vmax: float) -> StudyRun | None:
    if quick or importlib.util.find_spec("ioh") is None:
        return None
    return _run(with_matched(load_study("paper-bbob"), vmax), out, quick, **kw)


def build_report(
    out: str | Path = "reports/paper",
    *,
    quick: bool = False,
    executor: Executor | None = None,
    progress: bool = True,
    command: str | None = None,
    sections: Sequence[Section] = SECTIONS,
    amend_claims: bool = False,
) -> ReportOutcome:
    """Run the paper studies (resuming what is stored in ``out``), judge every study's
    claims by their registered measures, and render ``sections`` in order.

    A study whose claims changed after its store held results is refused (one line)
    unless ``amend_claims``; then its verdicts are marked with the time of the amendment.

    Returns the path of ``out/README.md``, the claims, what each study computed and the
    files the sections wrote.
    """
    t0 = time.perf_counter()
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot create ({exc.strerror})") from None
    kw = {"executor": executor or executor_for(), "progress": progress}
    kw["amend_claims"] = amend_claims
    tuning, functions, cal, tuning_judged = _functions(out, quick, kw)
    paths = _run(load_study("paper-paths"), out, quick, **kw)
    tracking = _run(load_study("paper-tracking"), out, quick, **kw)
    scenes = _run(quick_scenes(load_study("paper-scenes"), quick), out, quick, **kw)
    baselines = _run(load_study("baselines-10d"), out, quick, **kw)
    bbob = _bbob(out, quick, kw, cal.vmax["reflect"])
    ran = (tuning, functions, paths, tracking, scenes, baselines, bbob)
    budgets = _run(with_matched(budgets_study(quick), cal.vmax["reflect"]), out, quick, **kw)
    anytime = _run(anytime_study(quick), out, quick, **kw, batch=1)  # each run's own CPU
    ran = (*ran, budgets, anytime)
    ran = tuple(r for r in ran if r is not None)
    inputs = ReportInputs(
        out=out,
        studies=ran,
        quick=quick,
        command=command or shlex.join(["swarmpath", *sys.argv[1:]]),
        started=t0,
        vmax=cal.vmax,
        judged={
            r.config.name: tuning_judged if r is tuning else judge_claims(r.claims, r.data, cal)
            for r in ran
        },  # fmt: skip
        amend_claims=amend_claims,
    )
    text, files = render_sections(sections, inputs)
    readme = out / "README.md"
    readme.write_text(text)
    studies = tuple((r.config.name, r.ran, r.skipped) for r in ran)
    return ReportOutcome(readme, tuple(claim_rows(inputs)), studies, tuple(files))
