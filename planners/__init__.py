"""Solvers and the problem interface.

- the problem protocol (:class:`Problem`), problem kinds (:class:`ProblemKind`,
  :class:`Metric`) and the result type (:class:`OptimizeResult`);
- the swarms (:class:`PSO`, :class:`VPSO`) and their kernels, the baselines
  (random search, differential evolution, CMA-ES, Nelder-Mead), and the composite
  :class:`Polished` (any solver, then the problem's polish: ``NAME+ipopt``);
- stepping a solver: ``solve(..., callback=f)`` with :class:`IntermediateResult`, the
  ask/tell runs (``solver.ask_tell(problem, rng=...)``; the swarms' :class:`SwarmRun`),
  declared :func:`capabilities`;
- the one run loop (:func:`drive` over a solver's :class:`Run`, stepped as :class:`Driven`),
  termination criteria as data (:class:`MaxIterations`, :class:`MaxEvaluations`,
  :class:`Target`, :class:`Stall`, :class:`Time`; one :func:`verdict`) and
  :class:`DrivenSolver`, the base of a solver that writes only its ``begin`` (a ``Run``)
  and its ``termination``, and :class:`AskTellSolver`, one that writes only its ``ask``;
- the contract every result meets (:func:`check_result`) and the problem wrappers that
  count evaluations (:class:`Counted`) and record the evaluation-exact history
  (:class:`Recorded`, through which a wrapped library needs no history code);
- registries of solvers, polish methods and problem kinds (:func:`make_solver`, ...);
- input validation (:mod:`planners.validation`) and the robot swarm
  (:mod:`planners.tracking`).

This package imports nothing from ``scenarios`` or ``analysis``.
"""

from ._ask_tell import AskTellSolver
from ._baselines import RandomSearch
from ._cmaes import CMAES
from ._contract import (
    FUN_RTOL,
    Counted,
    FinerPoints,
    KnownOptimum,
    Recorded,
    check_fun,
    check_result,
    fun_tolerance,
    known_optimum,
    recorded_history,
    solve_checked,
)
from ._driver import Driven, Run, drive
from ._kernels import (
    BOUNDARY_MODES,
    apply_bounds,
    clamp_velocity,
    reset_velocity,
    velocity_update,
)
from ._kinds import Metric, ProblemKind
from ._polish import GlobalStarts, Polish, Polishable, Polished, Refinable, StartBounds
from ._polish_records import Budget, PolishBudget
from ._problem import MultiStart, Named, Problem, check_problem, name_of, resolve_rng
from ._pso import PSO, VPSO
from ._registry import (
    Parameter,
    Solver,
    add_solver_path,
    broken_solvers,
    compose,
    make_solver,
    polisher,
    problem_kind,
    problem_kinds,
    register_polisher,
    register_problem_kind,
    register_solver,
    solver_description,
    solver_factory,
    solver_names,
    solver_origin,
    solver_parameters,
    unregister_solver,
)
from ._result import OptimizeResult
from ._scipy_baselines import DifferentialEvolution, NelderMead
from ._solver import (
    BatchSolver,
    Capabilities,
    Configurable,
    Declares,
    DrivenSolver,
    Terminates,
    capabilities,
    params_of,
    solve_batch,
)
from ._stepping import STOPPED_BY_CALLBACK, IntermediateResult
from ._swarm import RouteParticles, SwarmRun
from ._termination import (
    MaxEvaluations,
    MaxIterations,
    Stall,
    Stop,
    Target,
    Termination,
    Time,
    any_of,
    rules,
    verdict,
)
from .validation import InputError

__all__ = [
    "AskTellSolver",
    "Budget",
    "Declares",
    "KnownOptimum",
    "Named",
    "known_optimum",
    "name_of",
    "Driven",
    "DrivenSolver",
    "Terminates",
    "rules",
    "MaxEvaluations",
    "MaxIterations",
    "Run",
    "Stall",
    "Stop",
    "Target",
    "Termination",
    "Time",
    "any_of",
    "drive",
    "verdict",
    "BOUNDARY_MODES",
    "BatchSolver",
    "Configurable",
    "CMAES",
    "Capabilities",
    "Counted",
    "DifferentialEvolution",
    "FUN_RTOL",
    "FinerPoints",
    "GlobalStarts",
    "InputError",
    "IntermediateResult",
    "Metric",
    "MultiStart",
    "NelderMead",
    "OptimizeResult",
    "PSO",
    "Parameter",
    "Polish",
    "Polishable",
    "Refinable",
    "Polished",
    "PolishBudget",
    "Problem",
    "ProblemKind",
    "RandomSearch",
    "Recorded",
    "RouteParticles",
    "STOPPED_BY_CALLBACK",
    "StartBounds",
    "Solver",
    "SwarmRun",
    "VPSO",
    "apply_bounds",
    "capabilities",
    "check_fun",
    "check_problem",
    "check_result",
    "fun_tolerance",
    "recorded_history",
    "solve_batch",
    "solve_checked",
    "params_of",
    "clamp_velocity",
    "compose",
    "make_solver",
    "add_solver_path",
    "broken_solvers",
    "solver_factory",
    "solver_origin",
    "polisher",
    "problem_kind",
    "problem_kinds",
    "register_polisher",
    "register_problem_kind",
    "register_solver",
    "reset_velocity",
    "resolve_rng",
    "solver_description",
    "solver_names",
    "solver_parameters",
    "unregister_solver",
    "velocity_update",
]

register_solver("pso", PSO)
register_solver("vpso", VPSO)
# The paper's path experiment: 100 iterations (the swarms' own default is 1000); the polish
# also starts from the graph's 4 shortest routes (``graph_routes`` of a path problem's ipopt
# polish), shortest class first, and skips every start whose class cannot beat the best
# certified path (``prune``): a route the first cannot certify is not lost, and the others
# cost nothing when it can (tests/benchmarks/bench_scenes.py).
register_solver(
    "pso+ipopt",
    compose("pso", "ipopt"),
    description="PSO, then IPOPT from its best paths and the graph's routes, certified",
    defaults={"iterations": 100, "graph_routes": 4},
)
register_solver(
    "vpso+ipopt",
    compose("vpso", "ipopt"),
    description="VPSO, then IPOPT from its best paths and the graph's routes, certified",
    defaults={"iterations": 100, "graph_routes": 4},
)
register_solver("random-search", RandomSearch)
register_solver("de", DifferentialEvolution)
register_solver("cmaes", CMAES)
register_solver("nelder-mead", NelderMead)
