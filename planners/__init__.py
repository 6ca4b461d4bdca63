"""Solvers and the problem interface."""

from ._errors import InputError
from ._problem import Problem, check_problem
from ._pso import (
    BOUNDARY_MODES,
    PSO,
    VPSO,
    apply_bounds,
    clamp_velocity,
    reset_velocity,
    velocity_update,
)
from ._refine import PSOIpopt, RefineSettings, VPSOIpopt, refine_path
from ._registry import SOLVERS, Solver, make_solver, register_solver, solver_names
from ._result import OptimizeResult
from ._tracking import (
    METHODS,
    PathReference,
    Reference,
    TrackingMetrics,
    TrackingParams,
    TrackingResult,
    accelerations,
    equilibrium_spacing,
    interaction_forces,
    pd_control,
    simulate,
    spawn_disc,
    tracking_metrics,
)

__all__ = [
    "PSOIpopt",
    "RefineSettings",
    "VPSOIpopt",
    "refine_path",
    "METHODS",
    "PathReference",
    "Reference",
    "TrackingMetrics",
    "TrackingParams",
    "TrackingResult",
    "accelerations",
    "equilibrium_spacing",
    "interaction_forces",
    "pd_control",
    "simulate",
    "spawn_disc",
    "tracking_metrics",
    "BOUNDARY_MODES",
    "InputError",
    "OptimizeResult",
    "PSO",
    "Problem",
    "SOLVERS",
    "Solver",
    "VPSO",
    "apply_bounds",
    "check_problem",
    "clamp_velocity",
    "make_solver",
    "register_solver",
    "reset_velocity",
    "solver_names",
    "velocity_update",
]
