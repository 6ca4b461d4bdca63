"""The IPOPT polish of a spline path: a smooth NLP with CasADi, and certified clearance.

This is the ``polish`` capability of :class:`scenarios.SplinePathProblem` (the method
``"ipopt"``, settings :class:`IpoptSettings`), which :class:`planners.Polished` composes
with any solver: ``pso+ipopt``, ``vpso+ipopt``, ``de+ipopt``, ``NAME+ipopt``.

A global search (PSO, VPSO, ...) finds a route, the homotopy class around the obstacles;
it rarely finds the shortest path of that class to better than a few percent. The polish
takes the search's best particle as the starting point of a smooth nonlinear program over
the same spline parameters and solves it with IPOPT (exact derivatives from CasADi).

The nonlinear program
---------------------
Variables: the particle itself (interior knots and tangents, :mod:`scenarios._path_problem`),
within the problem's box (knots in the map, tangents within their bounds).

Objective::

    sum over segments of  sum_q w_q sqrt(|r'(t_q)|^2 + eps)          (Gauss-Legendre length)
    + smoothness * S * sum over segments of  integral |r'(t)|^2 dt / L

with ``eps = (1e-6 L / S)^2`` (a square root of zero has no derivative; the bias is below
1e-6 of the length) and ``L`` the start-goal distance. The second term is a convex quadratic
in the parameters, ``>= length^2 / L`` with equality at constant speed over the whole path.

Why ``smoothness`` defaults to 1, not to something small: the length alone is degenerate in
this parametrisation. A knot slides freely along a straight stretch and a tangent can shrink
to zero at a bend (a corner costs no length), so the minimisers form valleys and IPOPT hit its
iteration limit on most VPSO seeds of the ``paper`` scenario with weights 0 to 1e-2. The
speed term fixes the parametrisation (even knots, chord-sized tangents); at weight 1 IPOPT
converged from every seed tried, in 15-40 iterations, and the paths were longer than those of
weight 0.01 by about 3e-4 of their length (``single-disk``: 0.04 % above the exact optimum).

Constraints, with ``R_o = radius_o + d_safe`` and ``m`` the margin::

    |r_i(t_j) - c_o|^2 >= (R_o + m)^2       segment i, sample t_j, obstacle o
    |r(t_k) - c_k|^2   >= (R_k + m)^2       the certification points k (see below)
    lower + m <= r_i(t_j) <= upper - m      the path in the map at the samples (keep_inside)

The samples are ``t = 1/M, ..., M/M`` on every segment (so every interior knot), the goal
left out: start and goal are fixed.

Constraints only where they can bind
------------------------------------
IPOPT's time per iteration grows with the number of constraints (about 5 us each here:
the 1330 rows of ``cluttered`` cost 6 ms an iteration), and most pairs are far from binding.
So a solve carries every sample of segment ``s`` against obstacle ``o`` only when the inflated
disk (plus the margin) is within ``reach * L / S`` of the segment at the point the solve
starts from (the exact clearance of the segment, :func:`scenarios.clearance`), and against a
map edge near one of its samples. After each solve every omitted pair is checked; violated
ones, and the pairs within reach there, are added and IPOPT solves again
(:mod:`scenarios._path_polish`). A point accepted satisfies *every* constraint above, the
omitted ones inactive: a KKT point of the full program, and the exact clearance check that
certifies it is unchanged. From a far start the path IPOPT takes can differ, and so can the
local optimum (``tests/scenarios/test_path_nlp.py`` pins the fixed starts where it does
not). ``reach=1e9`` carries every pair.

The NLP's shape
---------------
Every constraint is a *slot*: a point ``r_s(t)`` of segment ``s`` (``t`` a parameter) and
``g = w |r_s(t) - c|^2 - (1 - w) 2 c . r_s(t)``, with ``w, c`` parameters too: ``w = 1`` a
disk (centre ``c``), ``w = 0`` a half-plane (a map edge, ``c`` half its inward normal); an
unused slot has the bounds ``(-inf, inf)``. Start, goal, ``1/L`` and ``eps`` are parameters
as well, so the symbolic program depends only on the number of splines, the slots per
segment (from ``_nlp_shape.CAPACITIES``, the smallest that holds the constraints) and the
settings that enter the expressions: its IPOPT solvers (:mod:`scenarios._nlp_shape`) are
built once per such *shape* and process (0.08-0.2 s each) and serve every scene and every
certification round. The graph is CasADi ``SX`` (scalar expressions): nothing to ``expand``.

Certification and acceptance: :mod:`scenarios._path_polish`.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from planners.validation import InputError, boolean, integer, real

from ._ipopt_guard import ipopt_options
from ._nlp_shape import (
    _SLOT,
    _SPEED_EPS,
    CAPACITIES,
    NLPShape,
    capacity_for,
    coefficients,
    nlp_shape,
)
from ._scenario import MAX_SPLINES

__all__ = ["IpoptSettings", "PathNLP", "path_nlp"]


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
        Refine the polished result on more splines (:func:`scenarios.refine_polish`, after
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
        the polish (``scenarios._path_starts.retry_due``; a lower ``max_iter`` of one's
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


# ----------------------------------------------------------------------------- the NLP


@dataclass(frozen=True, eq=False)
class PathNLP:
    """The nonlinear program of one scene and settings (see the module docstring): its
    data, the sample points, and its IPOPT solvers by capacity (:meth:`shape`).

    Attributes
    ----------
    settings : IpoptSettings
        The settings (``margin``, ``rounds`` and ``routes`` set to 0, 0, 1: they only enter
        the bounds and the loops).
    n_splines, n_samples, n_obstacles : int
    head : ndarray, shape (6,)
        The parameters ``start, goal, 1/L, eps``.
    centers, inflated, lower, upper : ndarray
        Obstacle centres ``(O, 2)``, ``radius + d_safe`` ``(O,)``, the map ``(2,)`` each.
    sample_segment, sample_t : ndarray, shape (n_samples,)
        Where the fixed samples are.
    coefficients : ndarray, shape (4S, 2(S + 1))
        Knots and tangents (start, knots, goal, tangents) to power coefficients.
    """

    settings: IpoptSettings
    n_splines: int
    n_samples: int
    n_obstacles: int
    head: np.ndarray
    centers: np.ndarray
    inflated: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    sample_segment: np.ndarray
    sample_t: np.ndarray
    coefficients: np.ndarray

    def shape(self, capacity: int) -> NLPShape:
        """The solvers with ``capacity`` slots per segment (built, or loaded, once)."""
        return nlp_shape(self.n_splines, capacity_for(capacity), _shape_settings(self.settings))

    def power(self, x: np.ndarray) -> np.ndarray:
        """The power coefficients ``(S, 4, 2)`` of the path ``x``."""
        S = self.n_splines
        x = np.asarray(x, dtype=float).ravel()
        knots = x[: 2 * (S - 1)].reshape(S - 1, 2)
        Z = np.vstack([self.head[0:2], knots, self.head[2:4], x[2 * (S - 1) :].reshape(S + 1, 2)])
        return (self.coefficients @ Z).reshape(S, 4, 2)

    def sample_points(self, x: np.ndarray) -> np.ndarray:
        """The fixed sample points ``(n_samples, 2)`` of the path ``x``."""
        C = self.power(x)[self.sample_segment]
        return np.einsum("nk,nkd->nd", self.sample_t[:, None] ** np.arange(4.0), C)

    def slack(self, x: np.ndarray, margin: float) -> np.ndarray:
        """``(n_samples, O + 4)``: how far each sample is inside the allowed region of each
        constraint (``sqrt(d^2) - (R + m)`` per obstacle, then the edges ``x >= lo + m``,
        ``x <= hi - m``, ``y >= lo + m``, ``y <= hi - m``); negative when violated."""
        P = self.sample_points(x)
        d = np.sqrt(((P[:, None, :] - self.centers) ** 2).sum(axis=-1)) - (self.inflated + margin)
        lo, hi = self.lower + margin, self.upper - margin
        edges = np.stack([P[:, 0] - lo[0], hi[0] - P[:, 0], P[:, 1] - lo[1], hi[1] - P[:, 1]], 1)
        if not self.settings.keep_inside:
            edges = np.full_like(edges, np.inf)
        return np.concatenate([d, edges], axis=1)

    def length(self, x: np.ndarray) -> float:
        """The quadrature length (with ``eps``) of the path ``x``, from the CasADi graph."""
        shape = self.shape(CAPACITIES[0])
        p = np.concatenate([self.head, np.zeros(_SLOT * self.n_splines * shape.capacity)])
        return float(shape.evaluate(x, p)[1])


def _fingerprint(problem: Any) -> tuple:
    """A hashable key of everything the NLP depends on (the scenario's geometry)."""
    scn = problem.scenario
    arrays = (scn.start, scn.goal, scn.lower, scn.upper, scn.centers, scn.radii)
    return (
        tuple(tuple(np.asarray(a, dtype=float).ravel().tolist()) for a in arrays),
        float(scn.d_safe),
        int(scn.n_splines),
    )


def path_nlp(problem: Any, settings: IpoptSettings | None = None) -> PathNLP:
    """The (cached) :class:`PathNLP` of a :class:`~scenarios._path_problem.SplinePathProblem`.

    Made on first use for a scenario geometry and settings, then reused (an LRU cache of
    32). The fields ``IpoptSettings.NLP_FREE`` (``margin``, ``rounds``, ``routes``,
    ``graph_routes``, ``segments``, ``prune``, ``retry_finer``) only enter the bounds and the
    loops, so they share one (``PathNLP.settings`` holds them as ``NLP_FREE`` gives them).
    The solvers of a shape are built when a solve first needs it (0.08-0.2 s each; a polish
    usually needs one or two), and the build is reported apart (``polish_build_s``).
    """
    settings = dataclasses.replace(settings or IpoptSettings(), **IpoptSettings.NLP_FREE)
    return _scene(_fingerprint(problem), settings)


@functools.lru_cache(maxsize=32)
def _scene(key: tuple, settings: IpoptSettings) -> PathNLP:
    (start, goal, lower, upper, centers, radii), d_safe, S = key
    start, goal = np.array(start), np.array(goal)
    centers, radii = np.array(centers).reshape(-1, 2), np.array(radii)
    L = float(np.linalg.norm(goal - start))
    M = settings.samples_per_segment
    sseg, st = np.repeat(np.arange(S), M), np.tile(np.arange(1, M + 1) / M, S)
    head = np.concatenate([start, goal, [1.0 / L, (_SPEED_EPS * L / S) ** 2]])
    return PathNLP(
        settings=settings, n_splines=int(S), n_samples=int(sseg.size - 1),
        n_obstacles=int(radii.size), head=head, centers=centers, inflated=radii + d_safe,
        lower=np.array(lower), upper=np.array(upper),
        sample_segment=sseg[:-1], sample_t=st[:-1],  # the goal is fixed
        coefficients=coefficients(S),
    )  # fmt: skip


def _shape_settings(settings: IpoptSettings) -> IpoptSettings:
    """The settings with only the fields that enter the solvers left as given."""
    return dataclasses.replace(
        settings, margin=0.0, rounds=0, routes=1, graph_routes=0, capacity=1, samples_per_segment=1,
        keep_inside=True, reach=0.0, prune=True, retry_finer=1,
    )  # fmt: skip
