"""The paper report: run the studies its sections read and write ``DIR/README.md``.

Experiment and analysis are separate. The report runs the studies through the harness
into stores inside ``DIR`` (an interrupted report resumes), then only reads them. Which
studies run, in which order and how (``--quick`` or full) is derived from the registered
sections and the studies they declare (``_plan.py``; the paper's in ``_paper.py``):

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
up in the measure registry (``_registry.MEASURES``), with the calibration judged before it
(the one of ``paper-tuning``); then the sections render in order, each reading its
studies' stores and writing its figures and CSV tables beside the Markdown
(``_sections.py``: the protocol).
"""

from __future__ import annotations

import logging
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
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
from . import _paper, _plan  # noqa: F401  (_paper registers the paper's studies, sections)
from ._calibration import MATCHED
from ._inputs import ReportInputs, StudyRun
from ._measures import judge_claims
from ._plan import SECTIONS, Prior, ReportStudy, planned
from ._sections import Section, claim_rows, render_sections
from ._text import Claim

__all__ = ["build_report", "Claim", "ReportOutcome", "SECTIONS", "MATCHED"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ReportOutcome:
    """What :func:`build_report` wrote, and what each study computed or found stored."""

    readme: Path
    claims: tuple[Claim, ...]
    studies: tuple[tuple[str, int, int], ...]  # (study name, runs computed, runs already stored)
    files: tuple[Path, ...] = ()  # every figure and table the sections wrote


def _run(
    study: ReportStudy, prior: Prior, out: Path, quick: bool, amend_claims: bool, **kw: Any
) -> StudyRun:
    """Run ``study`` into its store in ``out`` as its declaration says (``--quick``: its
    problems cut, then prepared from the studies it needs, then its runs and settings)."""
    cfg = load_study(study.source or study.name)
    if cfg.name != study.name:
        raise InputError(f"report study {study.name}: its file {cfg.source} names {cfg.name}")
    if quick:
        cfg = study.quick.problems(cfg)
    if study.prepare is not None:
        cfg = study.prepare(cfg, prior)
    if quick:
        cfg = study.quick.settings(cfg)
    db = out / f"{cfg.name}{'-quick' if quick else ''}.db"
    if not amend_claims and db.is_file():  # refused before computing (the store untouched)
        _refuse_amended(StudyRun(cfg, db, record=_record(cfg, db)))
    res = run_study(cfg, db, **kw, **study.options)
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


def build_report(
    out: str | Path = "reports/paper",
    *,
    quick: bool = False,
    executor: Executor | None = None,
    progress: bool = True,
    command: str | None = None,
    sections: Sequence[Section] | None = None,
    amend_claims: bool = False,
) -> ReportOutcome:
    """Run the studies the ``sections`` read (default: the registered :data:`SECTIONS`;
    resuming what is stored in ``out``), judge every study's claims by their registered
    measures, and render the sections in order.

    A study whose claims changed after its store held results is refused (one line)
    unless ``amend_claims``; then its verdicts are marked with the time of the amendment.

    Returns the path of ``out/README.md``, the claims, what each study computed and the
    files the sections wrote.
    """
    t0 = time.perf_counter()
    out = Path(out)
    sections = tuple(_plan.SECTIONS if sections is None else sections)  # as registered now
    plan = planned(sections, quick)  # a section without a declared study: refused first
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot create ({exc.strerror})") from None
    kw = {"executor": executor or executor_for(), "progress": progress}
    prior = Prior()
    for study in plan:
        run = _run(study, prior, out, quick, amend_claims, **kw)
        # judged with the calibration of the studies before it (paper-tuning's: none)
        judged = judge_claims(run.claims, run.data, prior.calibration())
        prior = Prior({**prior.runs, study.name: run}, {**prior.judged, study.name: judged})
    cal = prior.calibration()
    inputs = ReportInputs(
        out=out,
        studies=tuple(prior.runs.values()),
        quick=quick,
        command=command or shlex.join(["swarmpath", *sys.argv[1:]]),
        started=t0,
        vmax={} if cal is None else cal.vmax,
        judged=dict(prior.judged),
        amend_claims=amend_claims,
    )
    text, files = render_sections(sections, inputs)
    readme = out / "README.md"
    readme.write_text(text)
    studies = tuple((r.config.name, r.ran, r.skipped) for r in inputs.studies)
    return ReportOutcome(readme, tuple(claim_rows(inputs)), studies, tuple(files))
