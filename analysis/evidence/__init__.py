"""Evidence: anything computed from stores.

Statistics (``a12``, ``holm``, ``mann_whitney``, ``wilcoxon``, runtimes to targets), the
COCO-style suite analysis (ERT with bootstrap intervals, ECDFs per BBOB group), tables
(summary, comparison, ranking with Friedman and post-hoc tests), figures (convergence, ECDF, box
plots, critical differences, maps and flights) and exports (IOHprofiler, tidy CSV). Every
function here reads data frames the harness gives (``analysis.harness.read_runs``); none
runs a study. It imports the harness, never the report.
"""

from ._bootstrap import hierarchical_means, paired_superiority, tost
from ._cd_diagram import critical_difference_plot
from ._coco import (
    GROUPS,
    TABLE_TARGETS,
    TARGETS,
    budget_grid,
    cell_rng,
    ecdf_table,
    errors_at,
    ert_table,
    fixed_budget_table,
    hitting_times,
    log_target_share,
    suite_data,
    suite_ecdf_plot,
    suite_ranking,
)
from ._drawing import (
    LOG_SPAN,
    color_of,
    ecdf_axes,
    ecdf_step,
    gap_values,
    log_values,
    new_axes,
    outside_legend,
    solver_colors,
)
from ._export import CSV_COLUMNS, IOH_VERSION, export_csv, export_ioh
from ._output_paths import MAX_SLUG, inside, slug, unique_slugs
from ._pathplots import (
    PlannedRun,
    animate_tracking,
    anytime_figure,
    map_figsize,
    plan_plot,
    plan_title,
    scene_axes,
    tracking_plot,
)
from ._plots import (
    box_plot,
    convergence_plot,
    default_targets,
    ecdf_plot,
    save_figures,
    summary_figures,
)
from ._ranking import POSTHOC, Posthoc, left_out, ranking_frame, ranking_table
from ._runtime import aggregated_ecdf, ecdf_coverage, runtime_ecdf
from ._stats import (
    MannWhitney,
    Wilcoxon,
    a12,
    average_runtime,
    critical_difference,
    evals_to_target,
    friedman_from_ranks,
    holm,
    iman_davenport,
    mann_whitney,
    nemenyi_q,
    wilcoxon,
)
from ._tables import comparison_table, resolve_targets, summary_table, to_csv, to_latex, to_markdown

__all__ = [
    "hierarchical_means",
    "paired_superiority",
    "tost",
    "MannWhitney",
    "Wilcoxon",
    "a12",
    "average_runtime",
    "critical_difference",
    "evals_to_target",
    "friedman_from_ranks",
    "holm",
    "iman_davenport",
    "nemenyi_q",
    "mann_whitney",
    "wilcoxon",
    "comparison_table",
    "resolve_targets",
    "summary_table",
    "to_csv",
    "to_latex",
    "to_markdown",
    "POSTHOC",
    "Posthoc",
    "left_out",
    "ranking_frame",
    "ranking_table",
    "box_plot",
    "convergence_plot",
    "default_targets",
    "ecdf_plot",
    "save_figures",
    "summary_figures",
    "scene_axes",
    "plan_plot",
    "PlannedRun",
    "plan_title",
    "tracking_plot",
    "animate_tracking",
    "map_figsize",
    "export_ioh",
    "export_csv",
    "IOH_VERSION",
    "CSV_COLUMNS",
    "slug",
    "unique_slugs",
    "inside",
    "MAX_SLUG",
    "new_axes",
    "outside_legend",
    "ecdf_step",
    "ecdf_axes",
    "solver_colors",
    "anytime_figure",
    "color_of",
    "log_values",
    "gap_values",
    "LOG_SPAN",
    "critical_difference_plot",
    "aggregated_ecdf",
    "runtime_ecdf",
    "ecdf_coverage",
    "TARGETS",
    "TABLE_TARGETS",
    "GROUPS",
    "suite_data",
    "hitting_times",
    "ert_table",
    "ecdf_table",
    "log_target_share",
    "errors_at",
    "fixed_budget_table",
    "suite_ranking",
    "suite_ecdf_plot",
    "budget_grid",
    "cell_rng",
]
