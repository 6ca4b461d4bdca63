"""Path planning as a box-bounded problem: a particle is a string of Ferguson splines.

Particle layout
---------------
The paper's Figure 2 (the layout) is not in the text; this is ours. For ``S`` splines a
particle has ``dim = 4 S`` components::

    x = [k_1x, k_1y, ..., k_{S-1}x, k_{S-1}y,  t_0x, t_0y, ..., t_Sx, t_Sy]

the ``S - 1`` interior knots, then the ``S + 1`` tangents (one per knot, start and goal
included). Start and goal are fixed knots. Knot bounds are the map; every tangent
component lies in ``[-tau * L / S, tau * L / S]`` with ``L`` the straight start-goal
distance and ``tau = tangent_scale`` (default 2: a segment of chord ``L / S`` is then
free to leave its end at up to twice its natural speed in any direction).

Fitness
-------
``"paper"`` (``docs/model.md``, section 4): ``f = f1 * f2`` with ``f2`` the path length and
``f1 = 1`` if ``d_min > d_safe`` else ``exp((d_safe + 1) / (d_min + 1))``, where ``d_min``
is the exact clearance (distance to the nearest obstacle surface). The paper's obstacles
are points, so ``d_min >= 0``; for a path inside a disk (``d_min < 0``) we continue with
``exp(d_safe + 1) * (1 - d_min)``, continuous at 0 and growing with the depth.

``"penalty"`` (stricter): ``f = length + [v > 0] * L * (1 + 10 v / d_safe)`` with the
violation ``v = max(0, d_safe - d_min)`` (and, likewise, the depth by which the path
leaves the map): any unsafe path costs at least ``L`` more than its length, so a
short grazing path never beats a safe detour less than ``L`` longer.

``"feasible-first"`` (constraint domination, Deb's rule as one number): a feasible path
scores its length; an infeasible one ``INFEASIBLE * L + v / d_safe``, more than any
feasible path (whose length is far below ``INFEASIBLE * L``) and ranked by its violation
alone. Inside the ``d_safe`` band the paper's fitness barely changes (it gives the swarm no
direction out of the band); this one points straight at feasibility.

Feasibility is reported exactly, whatever the fitness said: a path is feasible when its
exact clearance is ``>= d_safe - FEASIBILITY_TOL`` and it stays inside the map.

Polish
------
The problem offers the capabilities a polished solver (:class:`planners.Polished`,
``NAME+ipopt``) composes: ``polish`` (:class:`planners.Polishable`: IPOPT on a smooth model
of the path, certified), ``select_starts`` (:class:`planners.MultiStart`: ``routes``
distinct route classes of the base's answer), ``global_starts``
(:class:`planners.GlobalStarts`: the visibility graph's ``graph_routes`` shortest routes,
the ``graph`` solver's answer) and ``start_bounds`` (:class:`planners.StartBounds`: no
path of a class is shorter than its exact shortest path, so a start that cannot win is
skipped). The polish itself is in ``planners.paths``, a layer above: the problem hands it
to the settings it is given (:class:`PathPolish`, ``planners.paths.IpoptSettings``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from planners import Polish, PolishBudget, polisher
from planners.validation import InputError, integer

from . import _clearance, _spline
from ._optimum import scenario_optimum
from ._route_graph import fit_spline, k_shortest_routes, problem_routes
from ._routes import spline_route
from ._scenario import FEASIBILITY_TOL, MAX_SPLINES, Scenario
from ._spline import _outside_depth, map_clearance

__all__ = ["PathPolish", "PathProblem", "SplinePathProblem", "FITNESSES", "FEASIBILITY_TOL"]
__all__ += ["map_clearance"]

FITNESSES = ("paper", "penalty", "feasible-first")
#: ``feasible-first``: an infeasible path scores at least this many start-goal distances.
INFEASIBLE = 1e3
#: ``route_particles``: how many route classes the swarms' ``init_routes`` seeds, and the
#: jitter of each component as a fraction of its bound range.
ROUTE_CLASSES, ROUTE_JITTER = 4, 0.005


@runtime_checkable
class PathProblem(Protocol):
    """What the path-only solvers (``graph``, ``ompl-*``) and the tracking stage need of a
    path problem (:class:`SplinePathProblem` declares it): its scene, the particle of a
    path and back, the straight line, the graph's routes, dense points along a path."""

    scenario: Scenario

    def decode(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def encode(self, K: np.ndarray, T: np.ndarray) -> np.ndarray: ...

    def straight_line(self) -> np.ndarray: ...

    def split(self, x: np.ndarray, k: int = 2) -> tuple[SplinePathProblem, np.ndarray]:
        """The same curve on ``k`` times the splines: the finer problem and ``x`` in it
        (exact; :meth:`SplinePathProblem.split`)."""
        ...

    def route_starts(self, k: int) -> np.ndarray: ...

    def sample(self, x: np.ndarray, points_per_segment: int = 100) -> np.ndarray: ...


@runtime_checkable
class PathPolish(Protocol):
    """A polish method of a spline path (``planners.paths.IpoptSettings``, the method
    ``ipopt``): what :class:`SplinePathProblem` hands its polish capabilities to, so this
    package holds none of the polish (it lives in ``planners.paths``, a layer above)."""

    method: str

    def polish_path(self, problem: Any, x0: np.ndarray, budget: PolishBudget | None) -> Polish:
        """The polished, certified path from ``x0`` (retried on more splines if due)."""
        ...

    def refine_path(self, problem: Any, x: np.ndarray) -> Polish | None:
        """The certified ``x`` refined on more splines, or None when none is asked for."""
        ...

    def path_starts(
        self, problem: Any, chosen: np.ndarray
    ) -> tuple[list[tuple[str, np.ndarray, int | None]], dict[str, Any]]:
        """Polish starts beyond the base's ``chosen`` ones, and figures about the base."""
        ...

    def path_bounds(self, problem: Any, X: np.ndarray) -> np.ndarray:
        """Lower bounds ``(m,)`` on what a polish from each start in ``X`` can reach."""
        ...


@runtime_checkable
class _Named(Protocol):
    """A polish method's settings: its name (``method``), as every registered one has."""

    method: str


def _method(problem: Any, settings: Any) -> PathPolish:
    """``settings`` (default: the ``ipopt`` method's, found by name) as a path's polish
    method; one line when it is no polish method of a path."""
    settings = polisher("ipopt")() if settings is None else settings
    if not isinstance(settings, PathPolish):
        name = settings.method if isinstance(settings, _Named) else type(settings).__name__
        raise InputError(f"{problem.name}: no polish method {name!r} (only 'ipopt')")
    return settings


@dataclass(frozen=True, eq=False)
class SplinePathProblem:
    """Plan a path through a :class:`Scenario` as a string of Ferguson splines.

    Implements the :class:`planners.Problem` protocol, so every solver solves it
    unchanged. See the module docstring for the particle layout and the fitnesses.

    Parameters
    ----------
    scenario : Scenario
    fitness : {"paper", "penalty"}, default "paper"
    tangent_scale : float, default 2.0
        Tangent bounds are ``+-tangent_scale * L / n_splines`` per component.
    segments : int, optional
        Splines of the path (1 to ``MAX_SPLINES``); default the scenario's ``n_splines``.
        Given, ``scenario`` becomes the scenario with ``n_splines = segments``, so every
        consumer of the scene (the NLP, the route fits, plan files) sees one count.
    """

    scenario: Scenario
    fitness: str | None = "paper"
    tangent_scale: float = 2.0
    segments: int | None = None
    lower: np.ndarray = field(init=False, repr=False)
    upper: np.ndarray = field(init=False, repr=False)
    optimal_length: float = field(init=False)
    f_opt: None = field(init=False, default=None)
    #: How many route classes the swarms' ``init_routes``, the polish's bounds and its retry
    #: take from the graph.
    route_classes: ClassVar[int] = ROUTE_CLASSES

    def __post_init__(self) -> None:
        fitness = self.fitness or "paper"
        if fitness not in FITNESSES:
            raise InputError(f"unknown fitness {fitness!r}; choose from {', '.join(FITNESSES)}")
        if not (math.isfinite(self.tangent_scale) and self.tangent_scale > 0):
            raise InputError(f"tangent_scale must be > 0, got {self.tangent_scale}")
        object.__setattr__(self, "fitness", fitness)
        if self.segments is not None:
            S = integer(
                self.segments, self.scenario.name, "segments", minimum=1, maximum=MAX_SPLINES
            )
            object.__setattr__(self, "segments", S)
            if S != self.scenario.n_splines:
                object.__setattr__(self, "scenario", replace(self.scenario, n_splines=S))
        scn, S = self.scenario, self.scenario.n_splines
        span = self.tangent_scale * float(np.linalg.norm(scn.goal - scn.start)) / S
        lower = np.concatenate([np.tile(scn.lower, S - 1), np.full(2 * (S + 1), -span)])
        upper = np.concatenate([np.tile(scn.upper, S - 1), np.full(2 * (S + 1), span)])
        for a in (lower, upper):
            a.setflags(write=False)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "optimal_length", float(scenario_optimum(scn).length))

    @property
    def name(self) -> str:
        suffix = "" if self.fitness == "paper" else f"-{self.fitness}"
        return f"{self.scenario.name}{suffix}"

    @property
    def dim(self) -> int:
        return 4 * self.scenario.n_splines

    @property
    def n_splines(self) -> int:
        return self.scenario.n_splines

    def decode(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Knots and tangents ``(..., S + 1, 2)`` of particles ``(..., dim)``."""
        X = np.asarray(X, dtype=float)
        S, scn = self.n_splines, self.scenario
        batch = X.shape[:-1]
        inner = X[..., : 2 * (S - 1)].reshape(*batch, S - 1, 2)
        ends = np.broadcast_to(scn.start, (*batch, 1, 2)), np.broadcast_to(scn.goal, (*batch, 1, 2))
        K = np.concatenate([ends[0], inner, ends[1]], axis=-2)
        T = X[..., 2 * (S - 1) :].reshape(*batch, S + 1, 2)
        return K, T

    def encode(self, K: np.ndarray, T: np.ndarray) -> np.ndarray:
        """The particle of a path (inverse of :meth:`decode`)."""
        K, T = np.asarray(K, dtype=float), np.asarray(T, dtype=float)
        batch = K.shape[:-2]
        return np.concatenate([K[..., 1:-1, :].reshape(*batch, -1), T.reshape(*batch, -1)], axis=-1)

    def straight_line(self) -> np.ndarray:
        """The particle of the straight start-goal path (even knots, chord tangents)."""
        S, scn = self.n_splines, self.scenario
        s = np.linspace(0.0, 1.0, S + 1)[:, None]
        K = scn.start + s * (scn.goal - scn.start)
        T = np.broadcast_to((scn.goal - scn.start) / S, (S + 1, 2))
        return self.encode(K, T)

    def length_and_clearance(self, K: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Length and exact obstacle clearance of paths ``(..., S + 1, 2)`` (the hot call)."""
        scn = self.scenario
        return _clearance.length_and_clearance(K, T, scn.centers, scn.radii)

    def geometry(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Length, exact obstacle clearance and exact map clearance of particles ``(..., dim)``."""
        K, T = self.decode(X)
        scn = self.scenario
        length, clear = self.length_and_clearance(K, T)
        inside = map_clearance(K, T, scn.lower, scn.upper)
        return length, clear, inside

    def evaluate(self, X: np.ndarray) -> np.ndarray:
        """Fitness of a batch ``(n, dim)`` -> ``(n,)`` (see the module docstring)."""
        K, T = self.decode(X)
        scn = self.scenario
        length, clear = self.length_and_clearance(K, T)
        outside = _outside_depth(K, T, scn.lower, scn.upper)
        d_safe = scn.d_safe
        if self.fitness == "paper":
            with np.errstate(over="ignore"):
                f1 = np.where(
                    clear > d_safe,
                    1.0,
                    np.where(
                        clear >= 0,
                        np.exp((d_safe + 1.0) / (np.maximum(clear, 0.0) + 1.0)),
                        math.exp(d_safe + 1.0) * (1.0 - clear),
                    ),
                )
            # Leaving the map is outside the paper's model; it costs like a violation.
            f1 = f1 * np.where(outside > 0, math.exp(d_safe + 1.0) * (1.0 + outside), 1.0)
            return f1 * length
        L = float(np.linalg.norm(self.scenario.goal - self.scenario.start))
        scale = d_safe if d_safe > 0 else 1.0
        if self.fitness == "feasible-first":
            v = np.maximum(d_safe - FEASIBILITY_TOL - clear, 0.0) + outside
            return np.where(v > 0, INFEASIBLE * L + v / scale, length)
        v = np.maximum(d_safe - clear, 0.0) + outside
        return length + (v > 0) * L * (1.0 + 10.0 * v / scale)

    def polish(
        self, x0: np.ndarray, settings: Any = None, budget: PolishBudget | None = None
    ) -> Polish:
        """Polish the path ``x0`` with IPOPT and certify its clearance, retried on more
        splines when it fails (:class:`planners.Polishable`): handed to ``settings``
        (:class:`PathPolish`; by default the ``ipopt`` method's), ``budget`` what the
        polish may spend (:class:`planners.Polished` caps ``settings`` to it; None:
        unbounded)."""
        return _method(self, settings).polish_path(self, x0, budget)

    def refine(self, x: np.ndarray, settings: Any = None) -> Polish | None:
        """The certified path ``x`` refined on more splines (:class:`planners.Refinable`)
        as ``settings.segments`` asks; None when it asks for none (a count not above the
        problem's own splines, or, for a path ``x`` with more splines than the problem's, a
        polish retried on more, a count not above or not a multiple of its own). The
        polish's ``problem`` is the finer problem when a finer path was kept; ``extra`` has
        ``segments`` (the splines of its ``x``) and ``segments_tried`` (the counts polished,
        e.g. ``"5 20"``). Handed to ``settings`` (:class:`PathPolish`)."""
        return _method(self, settings).refine_path(self, x)

    def for_path(self, x: np.ndarray) -> SplinePathProblem:
        """The problem whose particle ``x`` is: this one, or the same scene with
        ``len(x) / 4`` splines (a refined polish's result, :mod:`planners.paths._ipopt_refine`),
        chosen by the length of ``x`` alone (cached per problem and count)."""
        n = int(np.shape(x)[-1])
        if n == self.dim:
            return self
        if n % 4 or not 1 <= n // 4 <= MAX_SPLINES:
            raise InputError(
                f"{self.name}: a path of {n} numbers is no particle of a spline path "
                f"(4 numbers per spline, 1 to {MAX_SPLINES} splines)"
            )
        key = (id(self), n // 4)
        cached = _FINER.get(key)
        if cached is None or cached[0] is not self:
            if len(_FINER) >= 64:
                _FINER.clear()
            cached = _FINER[key] = (self, replace(self, segments=n // 4))
        return cached[1]

    def problem_of(self, x: np.ndarray) -> SplinePathProblem:
        """The problem the point ``x`` belongs to, :meth:`for_path` (what
        :class:`planners.FinerPoints` asks: the harness checks a result's ``fun`` on it)."""
        return self.for_path(x)

    def polish_starts(self, settings: Any) -> int:
        """How many route classes the polish starts from: ``settings.routes``."""
        return int(settings.routes)

    def select_starts(self, X: np.ndarray, f: np.ndarray, k: int) -> list[int]:
        """Indices of the best particle of each of the ``k`` best distinct route classes
        among ``X`` (values ``f``), best first: where a polish should start from so that it
        is not confined to one route (``planners.Polished``, setting ``routes``)."""
        order = np.argsort(np.asarray(f, dtype=float), kind="stable")
        routes = spline_route(self, np.asarray(X)[order])
        picked, seen = [], set()
        for i, route in zip(order, routes, strict=True):
            if route not in seen:
                seen.add(route)
                picked.append(int(i))
                if len(picked) == k:
                    break
        return picked

    def global_starts(
        self, settings: Any, chosen: np.ndarray
    ) -> tuple[list[tuple[str, np.ndarray, int | None]], dict[str, Any]]:
        """Starts of the polish beyond the base's ``chosen`` ones: the graph's
        ``settings.graph_routes`` shortest routes, fitted, and figures about the base
        (:class:`planners.GlobalStarts`; handed to ``settings``, :class:`PathPolish`)."""
        return _method(self, settings).path_starts(self, chosen)

    def start_bounds(self, settings: Any, X: np.ndarray) -> np.ndarray:
        """Lower bounds ``(m,)`` on the length a certified polish from each start in ``X``
        can reach, its class's shortest length (:class:`planners.StartBounds`; handed to
        ``settings``, :class:`PathPolish`)."""
        return _method(self, settings).path_bounds(self, X)

    def split(self, x: np.ndarray, k: int = 2) -> tuple[SplinePathProblem, np.ndarray]:
        """The same curve as a path of ``k`` times the splines: the problem with
        ``segments = k S`` and the particle of ``x`` in it.

        Exact: segment ``i`` is cut at ``t = j / k``; each piece's knots are the curve's
        points there and its tangents the curve's derivatives divided by ``k`` (the piece
        runs over ``1 / k`` of the parameter), so each piece is the cubic ``r_i`` on its
        interval reparametrised to ``[0, 1]``. Every segment is cut alike because
        consecutive segments share their knot tangent: a lone segment cut in two would
        need a halved tangent its neighbour does not have. The particle may lie outside
        the finer problem's box where the curve leaves the map or runs faster than the
        tangent bound mid-segment; a certified path stays inside the map.
        """
        k = integer(k, self.name, "split", minimum=1, maximum=MAX_SPLINES // self.n_splines)
        K, T = self.decode(np.asarray(x, dtype=float))
        t = np.arange(k) / k
        P = _spline.evaluate(K, T, t)  # (S, k, 2)
        D = _spline.evaluate(K, T, t, der=1) / k
        K2 = np.concatenate([P.reshape(-1, 2), K[-1:]])
        T2 = np.concatenate([D.reshape(-1, 2), T[-1:] / k])
        fine = replace(self, segments=k * self.n_splines)
        return fine, fine.encode(K2, T2)

    def route_starts(self, k: int) -> np.ndarray:
        """Splines fitted to the ``k`` shortest routes of distinct classes of the tangent
        visibility graph, shortest first: ``(m, dim)`` with ``m <= k`` (0 when start and
        goal are separated); the ``graph`` solver's candidates."""
        routes = k_shortest_routes(self.scenario, k)
        if not routes:
            return np.zeros((0, self.dim))
        return np.stack([fit_spline(self, r.points) for r in routes])

    def route_particles(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` particles on the route classes (:class:`planners.RouteParticles`, the swarms'
        ``init_routes``): particle ``i`` is the spline fitted to the ``i mod m``-th of the
        graph's ``m <= ROUTE_CLASSES`` shortest routes of distinct classes, each component
        moved by ``U(-1, 1) * ROUTE_JITTER`` of its bound range; uniform in the box where
        start and goal are separated (no route)."""
        base = self.route_starts_cached()
        span = self.upper - self.lower
        if base.shape[0] == 0:
            return self.lower + rng.random((n, self.dim)) * span
        jitter = (2.0 * rng.random((n, self.dim)) - 1.0) * (ROUTE_JITTER * span)
        return np.clip(base[np.arange(n) % base.shape[0]] + jitter, self.lower, self.upper)

    def route_starts_cached(self) -> np.ndarray:
        """:meth:`route_starts` of the :data:`ROUTE_CLASSES` shortest classes, the routes
        cached per problem (``problem_routes``)."""
        routes = problem_routes(self, ROUTE_CLASSES)
        if not routes:
            return np.zeros((0, self.dim))
        return np.stack([fit_spline(self, r.points) for r in routes])

    def route(self, x: np.ndarray) -> str:
        """The route (homotopy) class of the path ``x`` (``scenarios._routes``)."""
        return spline_route(self, np.asarray(x, dtype=float))[0]

    def metrics(self, x: np.ndarray) -> dict[str, Any]:
        """Exact figures of one path: length, clearance, feasibility, optimality gap, curvature."""
        x = np.asarray(x, dtype=float)
        K, T = self.decode(x)
        length, clear, inside = (float(v) for v in self.geometry(x))
        feasible = bool(clear >= self.scenario.d_safe - FEASIBILITY_TOL and inside >= -1e-12)
        opt = self.optimal_length
        return {
            "length": length,
            "clearance": clear,
            "map_clearance": inside,
            "feasible": feasible,
            "fitness": float(self.evaluate(x[None, :])[0]),
            "optimal_length": opt,
            "optimality_gap": length / opt - 1.0 if math.isfinite(opt) else math.nan,
            "max_curvature": float(_spline.max_curvature(K, T)),
            "bending_energy": float(_spline.bending_energy(K, T)),
        }

    def sample(self, x: np.ndarray, points_per_segment: int = 100) -> np.ndarray:
        """Dense points ``(..., S * points_per_segment + 1, 2)`` along path(s) (for plots)."""
        K, T = self.decode(x)
        t = np.linspace(0.0, 1.0, points_per_segment + 1)
        P = _spline.evaluate(K, T, t)  # (..., S, m+1, 2)
        body = P[..., :, :-1, :].reshape(*P.shape[:-3], -1, 2)
        return np.concatenate([body, P[..., -1:, -1, :]], axis=-2)


#: :meth:`SplinePathProblem.for_path`'s problems: (id, splines) -> (problem, finer problem).
_FINER: dict[tuple[int, int], tuple[Any, Any]] = {}
