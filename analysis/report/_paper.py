"""The paper report's studies and sections, each registered once (``_plan.py``).

The studies are declared in the order the report lists them (claims, records, the
reproducibility lines); each section names the studies it reads. What a study needs from
another is the calibration: ``paper-tuning``'s equivalence claim picks the Vmax of the
matched control (``_calibration.py``) that ``paper-functions`` adds per boundary mode and
``paper-bbob`` and ``paper-budgets`` put in place of their ``pso-vmatch`` solvers.
"""

from __future__ import annotations

from dataclasses import replace

from ..harness import StudyConfig
from ._budget_section import AnytimeSection, BudgetsSection
from ._calibration import MATCHED
from ._function_sections import FunctionsSection, StabilitySection
from ._path_sections import PathsSection
from ._plan import Prior, QuickCut, ReportStudy, register_section, register_study
from ._scenes_section import QUICK_SCENES, ScenesSection
from ._sections import ClaimsSection, HeaderSection, ReproducibilitySection
from ._suite_section import BaselinesSection, SuiteSection
from ._tracking_section import TrackingSection

__all__ = ["with_matched", "matched_per_mode", "PAPER_STUDIES"]


def matched_per_mode(cfg: StudyConfig, prior: Prior) -> StudyConfig:
    """``cfg`` with one matched control per boundary mode of the calibration
    (``pso-matched-MODE``, PSO at that mode's calibrated Vmax)."""
    cal = prior.calibration("paper-tuning")
    for mode, value in sorted(cal.vmax.items()):
        cfg = cfg.with_solver("pso", f"{MATCHED}-{mode}", boundary=mode, vmax=value)
    return cfg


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


def matched_reflect(cfg: StudyConfig, prior: Prior) -> StudyConfig:
    """:func:`with_matched` at the Vmax calibrated under ``reflect``."""
    return with_matched(cfg, prior.calibration("paper-tuning").vmax["reflect"])


_PATHS = {"iterations": 30, "routes": 1, "k": 1, "time_limit": 0.1}
_TUNED = ("paper-tuning",)

#: The paper's studies, in the order the report lists them.
PAPER_STUDIES = (
    # --quick: one tuning instance; the tracking study's first scenes.
    ReportStudy("paper-tuning", QuickCut(2, {"iterations": 60}, keep={"instance": (11,)})),
    ReportStudy(
        "paper-functions", QuickCut(2, {"iterations": 60}), needs=_TUNED, prepare=matched_per_mode
    ),
    ReportStudy("paper-paths", QuickCut(2, _PATHS)),
    ReportStudy(
        "paper-tracking",
        QuickCut(
            1,
            {"iterations": 30, "routes": 1, "time_limit": 0.1, "tracking": {"spawn_seeds": 2}},
            keep={"scenario": ("paper", "single-disk")},
        ),
    ),
    ReportStudy("paper-scenes", QuickCut(1, _PATHS, first=QUICK_SCENES)),
    ReportStudy("baselines-10d", QuickCut(2, {"max_nfev": 500})),
    ReportStudy("paper-bbob", None, needs=_TUNED, prepare=matched_reflect, requires=("ioh",)),
    ReportStudy(
        "paper-budgets",
        QuickCut(2, {"iterations": 30}, one_per="function"),
        needs=_TUNED,
        prepare=matched_reflect,
    ),
    ReportStudy(
        "paper-anytime",
        QuickCut(1, {"iterations": 10, "routes": 1, "time_limit": 0.03}, first=1),
        options={"batch": 1},  # each run its own task: its CPU time is its own
    ),
)

for _study in PAPER_STUDIES:
    register_study(_study)

# The sections in the order the report renders them.
for _section in (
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
):
    register_section(_section, before=None)
