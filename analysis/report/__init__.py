"""The paper report: claims, their pre-specified measures, verdicts, and the sections.

``build_report`` runs the studies its sections read through the harness, judges each claim of
their study files (``study_claims``) by its registered measure (``MEASURES``), then renders
the registered sections (``SECTIONS``) in order: each reads its stores and returns Markdown
and the figures and CSV tables it wrote. It may import the harness and the evidence
layer; neither imports it.

Where things go: a claim measure is one :func:`register_measure` (``_measures.py`` has the
built-ins); a section is a class with ``name``, ``studies`` and ``render(inputs) ->
Rendered``, added by one :func:`register_section` with the declarations of its own studies
(:class:`ReportStudy`; ``_plan.py``; the paper's in ``_paper.py``).
"""

from ._budget_section import (
    AnytimeSection,
    BudgetsSection,
    anytime_points,
    budget_table,
    budget_values,
)
from ._build import ReportOutcome, build_report
from ._calibration import MATCHED, Calibration, EquivalenceMeasure, calibrate, grid_labels
from ._claims import CONTRADICTED_ON, VERDICTS, Comparison, Judgement, compare, ecdf_area, judge
from ._effects import (
    Effects,
    better_a12,
    bootstrap_pooled_a12,
    effects,
    function_table,
    paired_table,
    pooled_a12_samples,
)
from ._figures import convergence_figure, ecdf_figure, figure3, save
from ._function_sections import BOUNDS_TEXT, PARAM_NAMES, FunctionsSection, StabilitySection
from ._inputs import ReportInputs, StudyData, StudyRun, number_word, span, words
from ._measures import (
    FunctionClaim,
    PairedMeasure,
    RateClaim,
    RateMeasure,
    claim_values,
    feasible_rate_claim,
    function_claim,
    judge_claims,
    stability_range,
    tuned_vmax,
    wilson,
)
from ._mechanism import PHASES, mechanism_summary, mechanism_trace
from ._path_sections import FITNESS_TEXT, SOLVER_NOTES, PathsSection
from ._plan import (
    SECTIONS,
    STUDIES,
    Prior,
    QuickCut,
    ReportStudy,
    planned,
    register_section,
    register_study,
)
from ._registry import MEASURES, Measure, measure, register_measure
from ._scenes_section import ScenesSection, scenes_table
from ._sections import (
    ClaimsSection,
    HeaderSection,
    Rendered,
    ReproducibilitySection,
    Section,
    claim_rows,
    render_sections,
)
from ._spec import DEFAULT_APART, FAMILY_ALIASES, ClaimSpec, parse_claims, study_claims
from ._suite_section import BaselinesSection, SuiteSection, suite_report
from ._text import Claim, claims_table, family_text
from ._tracking_measures import tracking_claim
from ._tracking_section import TrackingSection

__all__ = [
    "Comparison",
    "Judgement",
    "paired_table",
    "compare",
    "judge",
    "ecdf_area",
    "better_a12",
    "bootstrap_pooled_a12",
    "pooled_a12_samples",
    "VERDICTS",
    "CONTRADICTED_ON",
    "Effects",
    "effects",
    "function_table",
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
    "tracking_claim",
    "build_report",
    "ReportOutcome",
    "SECTIONS",
    "STUDIES",
    "ReportStudy",
    "QuickCut",
    "Prior",
    "planned",
    "register_section",
    "register_study",
    "save",
    "convergence_figure",
    "ecdf_figure",
    "figure3",
    "Claim",
    "family_text",
    "claims_table",
    "StabilitySection",
    "FunctionsSection",
    "PARAM_NAMES",
    "BOUNDS_TEXT",
    "MATCHED",
    "Calibration",
    "EquivalenceMeasure",
    "calibrate",
    "grid_labels",
    "StudyData",
    "StudyRun",
    "ReportInputs",
    "words",
    "span",
    "number_word",
    "PathsSection",
    "TrackingSection",
    "ScenesSection",
    "scenes_table",
    "SuiteSection",
    "BaselinesSection",
    "suite_report",
    "SOLVER_NOTES",
    "FITNESS_TEXT",
    "Measure",
    "MEASURES",
    "register_measure",
    "measure",
    "Section",
    "Rendered",
    "render_sections",
    "claim_rows",
    "HeaderSection",
    "ClaimsSection",
    "ReproducibilitySection",
    "ClaimSpec",
    "parse_claims",
    "study_claims",
    "FAMILY_ALIASES",
    "DEFAULT_APART",
    "BudgetsSection",
    "AnytimeSection",
    "anytime_points",
    "budget_table",
    "budget_values",
    "PHASES",
    "mechanism_trace",
    "mechanism_summary",
]
