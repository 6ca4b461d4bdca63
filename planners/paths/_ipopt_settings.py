"""The settings of the IPOPT polish of a spline path, the polish method ``ipopt``.

:class:`IpoptSettings` is what ``NAME+ipopt`` is configured with (a frozen dataclass: its
fields are a solver's parameters, hashed into stores) and what carries the polish out: a
spline path (:class:`scenarios.SplinePathProblem`) offers the polish capabilities of
:mod:`planners` (``polish``, ``refine``, ``global_starts``, ``start_bounds``) and hands each
to the settings it is given (:class:`scenarios.PathPolish`), so ``scenarios`` needs none of
this layer. The NLP is in :mod:`planners.paths._ipopt_nlp`, a solve and its certification in
:mod:`planners.paths._ipopt_polish`, the starts and the retry in
:mod:`planners.paths._ipopt_starts`, the refinement in :mod:`planners.paths._ipopt_refine`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from planners import Polish, PolishBudget
from planners.validation import InputError, boolean, integer, real
from scenarios import MAX_SPLINES

from ._ipopt_guard import ipopt_options
from ._ipopt_polish import polish_path
from ._ipopt_refine import refine_certified
from ._ipopt_starts import graph_starts, retry_due, retry_finer, start_bounds

__all__ = ["IpoptSettings", "segments_setting"]


@dataclass(frozen=True)
class IpoptSettings:
    """Settings of the IPOPT polish of a path (hashable: part of the cache key of the NLP).

    Parameters
    ----------
    max_iter : int, default 200
        IPOPT iterations per solve.
    margin : float, default 1e-3
        Extra distance (scenario units) the sample points keep beyond ``radius + d_safe``,
        and from the map's edges.
    rounds : int, default 4
        Certification re-solves at most (so at most ``rounds + 1`` IPOPT solves).
    samples_per_segment : int, default 12
        Constraint samples ``M`` per segment.
    length_nodes : int, default 16
        Gauss-Legendre nodes per segment of the length objective.
    smoothness : float, default 1.0
        Weight of the speed term ``S integral |r'|^2 dt / L`` in the objective (see the
        module docstring for why it is not small).
    capacity : int, default 32
        Most certification points per polish.
    reach : float, default 0.2
        Constraints only where they can bind: a segment's samples are constrained against
        an obstacle (a map edge) within ``reach * L / S`` of the segment (``L`` the
        start-goal distance, ``S`` the splines) at the start of a solve, or once a solve
        violates one (module docstring). ``1e9``: every pair, always.
    keep_inside : bool, default True
        Constrain the sample points to the map.
    tol : float, default 1e-9
        IPOPT's convergence tolerance.
    ipopt_options : tuple of (str, value) pairs, default ()
        Further IPOPT options, e.g. ``(("mu_strategy", "adaptive"),)`` (a dict is accepted),
        from an allow-list of algorithmic options (``_ipopt_guard.ALLOWED_OPTIONS``):

        - tolerances: ``tol``, ``dual_inf_tol``, ``constr_viol_tol``, ``compl_inf_tol``,
          ``acceptable_tol``, ``acceptable_iter``, ``acceptable_dual_inf_tol``,
          ``acceptable_constr_viol_tol``, ``acceptable_compl_inf_tol``,
          ``acceptable_obj_change_tol``, ``diverging_iterates_tol``, ``mu_target``;
        - limits: ``max_iter`` (<= 100000), ``max_cpu_time`` and ``max_wall_time``
          (<= 3600 s);
        - output: ``print_level`` (<= 5, a line per iteration), ``print_frequency_iter``;
        - linear algebra: ``linear_solver`` (``mumps``, ``spral``: in CasADi), ``mumps_pivtol``;
        - Hessian: ``hessian_approximation``, ``limited_memory_max_history``,
          ``limited_memory_update_type``;
        - barrier: ``mu_strategy``, ``mu_oracle``, ``fixed_mu_oracle``, ``mu_init``,
          ``mu_max``, ``mu_min``, ``barrier_tol_factor``, ``mu_linear_decrease_factor``,
          ``mu_superlinear_decrease_power``, ``mehrotra_algorithm``;
        - scaling: ``nlp_scaling_method`` (``none``, ``gradient-based``),
          ``nlp_scaling_max_gradient``, ``obj_scaling_factor`` (> 0);
        - start and bounds: ``bound_push``, ``bound_frac``, ``slack_bound_push``,
          ``slack_bound_frac``, ``bound_mult_init_val``, ``constr_mult_init_max``,
          ``bound_relax_factor``, ``honor_original_bounds``, ``fixed_variable_treatment``;
        - line search: ``max_soc``, ``accept_every_trial_step``, ``alpha_for_y``,
          ``watchdog_shortened_iter_trigger``, ``expect_infeasible_problem``,
          ``check_derivatives_for_naninf``;
        - warm start: ``warm_start_init_point``, ``warm_start_bound_push``,
          ``warm_start_bound_frac``, ``warm_start_slack_bound_push``,
          ``warm_start_slack_bound_frac``, ``warm_start_mult_bound_push``.

        Any other option is one :class:`InputError` line naming it and the allowed ones,
        above all those naming a file (``output_file``, ``option_file_name``, ``hsllib``)
        or widening output (``print_options_documentation``, ``derivative_test``): study
        files are shared. Values are checked against IPOPT's ranges, then by one IPOPT
        solve of a one-variable problem, when the settings are made.
    routes : int, default 2
        Route classes to polish: the best point of each of the ``routes`` best distinct
        route classes among the base solver's best, its final personal bests and its
        initial swarm (``planners.Polished``; a base without a population: its best only,
        and the reason says so); the shortest certified result is kept. 1 polishes the
        base's best only. 2 measured best within 0.5 s per plan
        (``tests/benchmarks/bench_routes.py``).
    graph_routes : int, default 0
        The visibility graph's shortest routes of distinct classes, fitted to splines, that
        join the polish's starts (``planners.Polished`` with the problem's
        ``global_starts``): the ``graph_routes`` shortest classes (a class a base's start
        covers is polished twice only when its first polish failed; with ``prune``, of one
        class the graph's route goes first). Only after a base that returned a population
        (a swarm): an OMPL planner's path is polished as it is. 0: the base's starts only
        (the plain polish). ``pso+ipopt`` and ``vpso+ipopt`` are registered with 4: with
        pruning the routes after the first certified one cost nothing, and one that IPOPT
        cannot certify is not the last tried (``tests/benchmarks/bench_scenes.py``).
    segments : int or "adaptive", default 5
        Refine the polished result on more splines (:func:`~planners.paths.refine_polish`, after
        the starts: the best certified path only): an integer, a multiple of the problem's
        splines ``S`` (a count not above ``S``, as the default 5, is off), or
        ``"adaptive"`` (split to 20 splines where a clearance constraint is active over a
        long arc). The result's ``x`` is then a point of that finer problem and its
        ``extra["polish_segments"]`` says how many splines it has.
    retry_finer : int, default 2
        A polish that fails (IPOPT fails, or the path is not certified) is tried once more
        on ``retry_finer`` times the splines, from the shortest path of the start's route
        class (the graph's, fitted) when the graph lists that class, else from the start's
        own curve split: a narrow gap that no path of ``S`` cubic segments passes at
        ``d_safe`` (IPOPT then ends a hair inside a disk, or finds the problem infeasible)
        is passed by a finer one. The result's ``x`` is then a point of that finer problem
        (``extra["polish_segments"]``). 1: no retry; nor when an evaluation budget stopped
        the polish (``planners.paths._ipopt_starts.retry_due``; a lower ``max_iter`` of one's
        own keeps it).
    prune : bool, default True
        Polish the starts shortest route class first and skip a start whose class's
        shortest path (the graph's, exact) is not shorter than the best certified path so
        far: it cannot win (:class:`planners.StartBounds`). Off: every start is polished,
        in the order given (``tests/benchmarks/bench_scenes.py`` compares the two).
    """

    method: ClassVar[str] = "ipopt"
    #: The fields that enter only the bounds and the loops, not the symbolic NLP, with the
    #: values one cached build holds for them (:func:`path_nlp`).
    NLP_FREE: ClassVar[dict[str, Any]] = {
        "margin": 0.0,
        "rounds": 0,
        "routes": 1,
        "graph_routes": 0,
        "segments": 5,
        "prune": True,
        "retry_finer": 1,
    }

    max_iter: int = 200
    margin: float = 1e-3
    rounds: int = 4
    samples_per_segment: int = 12
    length_nodes: int = 16
    smoothness: float = 1.0
    capacity: int = 32
    keep_inside: bool = True
    tol: float = 1e-9
    ipopt_options: tuple[tuple[str, Any], ...] = ()
    routes: int = 2
    reach: float = 0.2
    graph_routes: int = 0
    segments: int | str = 5
    prune: bool = True
    retry_finer: int = 2

    def __post_init__(self) -> None:
        n = "ipopt"
        ints = {
            "max_iter": integer(self.max_iter, n, "max_iter", minimum=1, maximum=100_000),
            "rounds": integer(self.rounds, n, "rounds", minimum=0, maximum=100),
            "samples_per_segment": integer(
                self.samples_per_segment, n, "samples_per_segment", minimum=1, maximum=1000
            ),
            "length_nodes": integer(self.length_nodes, n, "length_nodes", minimum=1, maximum=200),
            "capacity": integer(self.capacity, n, "capacity", minimum=1, maximum=10_000),
            "routes": integer(self.routes, n, "routes", minimum=1, maximum=64),
            "graph_routes": integer(self.graph_routes, n, "graph_routes", minimum=0, maximum=64),
            "retry_finer": integer(
                self.retry_finer, n, "retry_finer", minimum=1, maximum=MAX_SPLINES
            ),
        }
        floats = {
            "margin": real(self.margin, n, "margin", minimum=0.0),
            "smoothness": real(self.smoothness, n, "smoothness", minimum=0.0),
            "tol": real(self.tol, n, "tol", minimum=0.0, strict=True),
            "reach": real(self.reach, n, "reach", minimum=0.0),
        }
        for key, value in (ints | floats).items():
            object.__setattr__(self, key, value)
        object.__setattr__(self, "keep_inside", boolean(self.keep_inside, n, "keep_inside"))
        object.__setattr__(self, "prune", boolean(self.prune, n, "prune"))
        object.__setattr__(self, "ipopt_options", ipopt_options(self.ipopt_options))
        object.__setattr__(self, "segments", segments_setting(self.segments, n))

    # -- the capabilities a spline path hands to its polish method (scenarios.PathPolish)
    def polish_path(self, problem: Any, x0: np.ndarray, budget: PolishBudget | None) -> Polish:
        """Polish the path ``x0`` of ``problem`` and certify it (:func:`polish_path`),
        retried on more splines when it fails (:func:`~planners.paths._ipopt_starts.retry_due`
        decides, ``budget`` being what the polish may spend; None: unbounded)."""
        pol = polish_path(problem, x0, self)
        again = retry_due(pol, self, problem.n_splines, budget)
        if again is None:
            return pol
        x0 = np.asarray(x0, dtype=float)
        return retry_finer(problem, pol, x0, again, self.retry_finer, problem.route_classes)

    def refine_path(self, problem: Any, x: np.ndarray) -> Polish | None:
        """The certified path ``x`` refined on more splines as ``segments`` asks, or None
        (see :meth:`scenarios.SplinePathProblem.refine`)."""
        S, segments = problem.n_splines, self.segments
        if segments != "adaptive" and segments <= S:
            return None  # the problem's own splines (the default 5 on a finer problem too)
        if segments != "adaptive" and segments % S:
            raise InputError(
                f"{problem.name}: ipopt: segments: must be 'adaptive' or a multiple of the "
                f"problem's {S} splines, got {segments}"
            )
        owner = problem.for_path(x)  # a polish retried on more splines returns a finer path
        n = owner.n_splines
        if segments != "adaptive" and (segments <= n or segments % n):
            return None  # it has as many already, or no whole split of it reaches the count
        ref = refine_certified(owner, x, self, segments=segments)
        pol, fine = ref.polish, ref.problem
        tried = " ".join(str(n) for n in pol.extra.get("segments", [n]))
        extra = {"segments": fine.n_splines, "segments_tried": tried}
        return dataclasses.replace(pol, extra=extra, problem=None if fine is owner else fine)

    def path_starts(
        self, problem: Any, chosen: np.ndarray
    ) -> tuple[list[tuple[str, np.ndarray, int | None]], dict[str, Any]]:
        """The graph's ``graph_routes`` shortest routes as polish starts beyond ``chosen``
        (:func:`~planners.paths._ipopt_starts.graph_starts`)."""
        return graph_starts(problem, self, chosen)

    def path_bounds(self, problem: Any, X: np.ndarray) -> np.ndarray:
        """Lower bounds on what a polish from each start in ``X`` can reach
        (:func:`~planners.paths._ipopt_starts.start_bounds`)."""
        return start_bounds(problem, self, X, problem.route_classes)


def segments_setting(value: Any, where: str) -> int | str:
    """The ``segments`` setting: ``"adaptive"`` or an integer from 1 to ``MAX_SPLINES``
    (one line naming the bad value)."""
    if isinstance(value, str):
        if value.strip().lower() == "adaptive":
            return "adaptive"
        raise InputError(
            f"{where}: segments: must be 'adaptive' or an integer from 1 to {MAX_SPLINES}, "
            f"got {value!r}"
        )
    return integer(value, where, "segments", minimum=1, maximum=MAX_SPLINES)
