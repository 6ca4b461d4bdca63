"""The harness: study files into stores, and reading stores back.

Study files (``load_study``), seeds and tasks, execution on one of the executors (this
process, local processes, Dask), the SQLite store (``Store``) and reading one or many
stores (``read_runs``, ``load_results``), code fingerprints, and the single plan / track
runs of the command line. The harness knows no paper and no claim: a study file's
``[[claims]]`` tables are kept verbatim for the report. It imports nothing from
``analysis.evidence`` or ``analysis.report``.
"""

from ._claims_record import ClaimsRecord, claims_digest
from ._executor_registry import (
    EXECUTOR_GROUP,
    ExecutorOptions,
    executor_names,
    make_executor,
    register_executor,
    unregister_executor,
)
from ._executors import (
    CONNECT_TIMEOUT_S,
    MAX_WORKERS,
    NO_WORKER_TIMEOUT_S,
    Dask,
    Executor,
    Processes,
    Serial,
    WorkerLost,
    executor_for,
)
from ._fingerprint import code_fingerprint, current_fingerprint, swarmpath_version
from ._plan import (
    TRACK_DT,
    TRACK_MARGIN,
    TRACK_METHOD,
    TRACK_ROBOTS,
    TRACK_SPEED,
    PlanOutcome,
    check_track,
    flight_failure,
    map_diagonal,
    plan,
    plan_record,
    track,
    track_layouts,
    track_margin,
)
from ._planfile import (
    MAX_PLAN_BYTES,
    MAX_WAYPOINTS,
    PATH_TYPES,
    LoadedPlan,
    load_plan,
    read_plan,
    scenario_digest,
)
from ._reading import (
    metric_types,
    read_cells,
    read_claims,
    read_history,
    read_meta,
    read_runs,
    read_tracking,
)
from ._results import Results, expand_stores, load_results, stale_mask, suite_metadata
from ._stages import TRAJECTORY_SAMPLES, flight_row, run_tracking_stage, spawn_seed
from ._store import RUN_COLUMNS, SCHEMA, Store
from ._store_errors import check_integrity, damaged, reading, store_errors
from ._store_values import MAX_COUNT
from ._study import (
    StudyOutcome,
    Task,
    execute_task,
    plan_tasks,
    run_seed,
    run_study,
)
from ._studyfile import (
    MAX_RUNS,
    Cell,
    ProblemSpec,
    SolverSpec,
    StudyConfig,
    TrackingStage,
    list_studies,
    load_study,
    parse_study,
)
from ._trajectories import TRAJECTORY_FORMAT, track_record, trajectory_path, write_trajectories

__all__ = [
    "StudyConfig",
    "ProblemSpec",
    "SolverSpec",
    "TrackingStage",
    "Cell",
    "load_study",
    "list_studies",
    "parse_study",
    "MAX_RUNS",
    "run_seed",
    "Task",
    "plan_tasks",
    "execute_task",
    "run_study",
    "StudyOutcome",
    "WorkerLost",
    "Executor",
    "Serial",
    "Processes",
    "Dask",
    "executor_for",
    "EXECUTOR_GROUP",
    "ExecutorOptions",
    "executor_names",
    "make_executor",
    "register_executor",
    "unregister_executor",
    "MAX_WORKERS",
    "CONNECT_TIMEOUT_S",
    "NO_WORKER_TIMEOUT_S",
    "run_tracking_stage",
    "flight_row",
    "track_margin",
    "track_layouts",
    "TRACK_MARGIN",
    "spawn_seed",
    "TRAJECTORY_SAMPLES",
    "Store",
    "SCHEMA",
    "RUN_COLUMNS",
    "damaged",
    "store_errors",
    "reading",
    "check_integrity",
    "read_runs",
    "read_history",
    "read_meta",
    "read_cells",
    "read_tracking",
    "read_claims",
    "ClaimsRecord",
    "claims_digest",
    "metric_types",
    "Results",
    "load_results",
    "expand_stores",
    "stale_mask",
    "suite_metadata",
    "code_fingerprint",
    "current_fingerprint",
    "swarmpath_version",
    "PlanOutcome",
    "plan",
    "plan_record",
    "track",
    "TRACK_SPEED",
    "check_track",
    "flight_failure",
    "map_diagonal",
    "TRACK_ROBOTS",
    "TRACK_METHOD",
    "TRACK_DT",
    "LoadedPlan",
    "read_plan",
    "load_plan",
    "scenario_digest",
    "PATH_TYPES",
    "MAX_WAYPOINTS",
    "MAX_PLAN_BYTES",
    "MAX_COUNT",
    "TRAJECTORY_FORMAT",
    "track_record",
    "trajectory_path",
    "write_trajectories",
]
