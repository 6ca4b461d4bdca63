"""A local polish after any solver: ``Polished(base, settings)``, the shape of scipy's
``differential_evolution(polish=True)``.

The polish itself is a *capability of the problem*: a problem that can be polished has a
method ``polish(x0, settings) -> Polish`` (for example the spline path problem, whose
polish is an IPOPT solve of a smooth model with certified clearance). This module knows
nothing of splines; it runs the base solver, hands its best point to the problem's
polish, and applies scipy's acceptance rule (``differential_evolution(polish=True)``):

    keep the polished point only if the polish succeeded, the point lies in the bounds,
    and its objective value (one evaluation of ``problem.evaluate``) is strictly lower
    than the base solver's.

Otherwise the base result is kept and the reason recorded. Strictly: a polished point of
the same value is not kept, since nothing is gained by it; the polish's certification
(``Polish.success``) is no reason either, as the base's point is measured exactly by the
problem's own metrics whichever point is kept (a path polish always moves the path, so a
tie is a coincidence, not a certificate).

Multi-start is a capability too (:class:`planners.MultiStart`): a problem that can tell
kinds of points apart (route classes) says how many starts its polish settings ask for and
picks them among the base's best and its ``population``. A base that returned no population
(``de``, ``cmaes``, an OMPL planner) is polished from its best only, and the result's
``polish_reason`` says so: starts the base did not find (a route graph's) would make
``NAME+ipopt`` measure the graph instead of ``NAME`` (``graph+ipopt`` is that solver).

Global starts are a capability as well (:class:`GlobalStarts`): a problem that can name good
starts of its own (a path problem: the visibility graph's shortest routes of distinct classes,
``IpoptSettings.graph_routes`` of them) adds them after a base that returned a population (a
swarm), so the swarm's route is never the only one polished. ``polish_start`` says which
start won (``"swarm"``: one of the base's; a problem's label; None: none kept), ``polish_offered``
how many the problem added, beside its figures about the base (``swarm_route_optimal``).

The polish's own evaluations (for IPOPT, its evaluations of the model's objective) are
counted: ``nfev`` is the base's, the polish's (with the value of a point of a finer problem)
and one evaluation of each polished point; the history gains the best after it, at ``nfev``.

A base solver with an evaluation budget (``max_nfev``) leaves the polish what it did not
spend: the polish is skipped when fewer than 2 evaluations are left, is handed its settings
capped to what is left (:func:`_capped`), and one that spent more anyway is rejected, so a
study never stores more than its budget (the harness cuts a run at it).

Bounds prune the starts (:class:`StartBounds`): a problem that bounds from below what a
polish from a start can reach (a path: its route class's exact shortest length) has its starts
polished best bound first, and one whose bound is not below the best value accepted so far
(or the base's) is skipped, counted in ``polish_pruned``: it cannot win.

Refinement is a capability too (:class:`Refinable`): a problem that can represent a point
more finely (a path: more splines) refines the best accepted point when the settings ask for
it (``IpoptSettings.segments``). The result's ``x`` is then a point of the finer problem the
refinement names, its value that problem's, and the problem's figures (``polish_segments``)
say how a consumer finds it; the refinement's evaluations are the polish's own.

A polish method is registered by name with its settings class
(:func:`planners.register_polisher`); ``NAME+METHOD`` then builds
``Polished(make_solver(NAME), settings)`` for every registered solver ``NAME``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ._problem import MultiStart, Problem, check_problem
from ._result import OptimizeResult
from ._solver import params_of, solve_batch
from ._stepping import Callback, capabilities
from .validation import InputError

__all__ = ["GlobalStarts", "Polish", "Polishable", "Polished", "Refinable", "StartBounds"]


@dataclass(frozen=True)
class Polish:
    """What a problem's ``polish`` returns.

    Attributes
    ----------
    x : ndarray, shape (dim,)
        The polished point (meaningful when ``success``).
    success : bool
        Whether the polish converged *and* the problem vouches for the point (a path
        problem: the clearance is certified).
    nfev : int
        Evaluations the polish spent on its own model of the objective.
    nit : int
        Iterations of the local method.
    message : str
        Why it succeeded or failed (one line).
    extra : dict
        Problem-specific scalars (flattened into the result's ``extra`` with the prefix
        ``polish_``).
    problem : object, optional
        The problem ``x`` is a point of when it is not the one polished (a finer one: a
        refinement, :class:`Refinable`, or a polish that moved there to succeed; its value
        and bounds count); None: the problem polished.
    """

    x: np.ndarray
    success: bool
    nfev: int
    nit: int
    message: str
    extra: dict[str, Any] = field(default_factory=dict)
    problem: Any = None


@runtime_checkable
class Polishable(Protocol):
    """A problem that offers a local polish (the capability :class:`Polished` uses)."""

    def polish(self, x0: np.ndarray, settings: Any) -> Polish: ...


@runtime_checkable
class GlobalStarts(Protocol):
    """A problem that can name starts of its own for its polish, beyond the base's (for a
    path: the visibility graph's shortest routes of other classes), the capability
    :class:`Polished` composes for a base that returned a population.

    ``global_starts(settings, chosen)`` gets the base's starts ``(m, dim)`` (its best first)
    and returns labelled starts ``[(label, x, cover), ...]`` (none when the settings ask for
    none), ``cover`` the index in ``chosen`` of a start of the same kind or None, and a dict
    of scalars about the base's best (kept in the result's ``extra``). Of two starts of one
    kind the second polished (the base's first, or the problem's when bounds put it first,
    :class:`StartBounds`) is polished only when the first failed: a kind is not polished
    twice, and a start that IPOPT cannot certify does not lose its kind.
    """

    def global_starts(
        self, settings: Any, chosen: np.ndarray
    ) -> tuple[list[tuple[str, np.ndarray, int | None]], dict[str, Any]]: ...


@runtime_checkable
class StartBounds(Protocol):
    """A problem that bounds from below the value a polish from each start can reach (for a
    path: the exact shortest length of the start's route class), the capability
    :class:`Polished` uses to polish its starts best bound first and to skip those that
    cannot win.

    ``start_bounds(settings, X)`` returns ``(m,)`` lower bounds, for the starts ``X`` ``(m,
    dim)``, on the value of any point the polish accepts from each; ``-inf``: unknown.
    """

    def start_bounds(self, settings: Any, X: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class Refinable(Protocol):
    """A problem that can refine a polished point in a finer representation of its own (a
    path: more splines), the capability :class:`Polished` applies to its best accepted point.

    ``refine(x, settings)`` returns None when the settings ask for no refinement, else a
    :class:`Polish` whose ``problem`` is the finer problem its ``x`` belongs to (None: ``x``
    is the problem's own, the refinement kept nothing) and whose ``nfev`` counts its own
    evaluations. The result's ``x`` is then a point of that finer problem: the problem says
    in ``extra`` how a consumer finds it (a path problem: ``for_path(x)``).
    """

    def refine(self, x: np.ndarray, settings: Any) -> Polish | None: ...


@dataclass(frozen=True)
class Polished:
    """Any solver followed by the problem's polish, with scipy's acceptance rule.

    Parameters
    ----------
    base : Solver
        The global stage (any object with ``name`` and ``solve``; ``solve_many`` is used
        when present).
    settings : frozen dataclass
        The settings of a registered polish method (``settings.method`` names it, e.g.
        ``"ipopt"``); handed to ``problem.polish``.

    Notes
    -----
    On a problem without ``polish`` the base result is returned unchanged, except its
    ``solver`` name and ``extra["polish_reason"]``. The result's ``extra`` holds
    ``polish_accepted``, ``polish_reason``, ``polish_nfev``, ``polish_nit``,
    ``polish_time_s``, ``polish_starts``, ``base_fun``, ``base_time_s`` and the problem's own
    polish figures (of the kept polish).

    On a :class:`~planners.MultiStart` problem whose ``polish_starts(settings)`` is
    ``k > 1`` (for paths: ``IpoptSettings.routes``), the polish runs from the best point of
    each of the ``k`` best distinct kinds (route classes) among the base's best and its
    final population, and the best accepted point is kept: a local polish then reaches
    more than the base's one route. A base without a population is polished from its best
    only (``polish_reason`` says why).

    On a :class:`GlobalStarts` problem, after a base that returned a population, the
    problem's own starts follow the base's (``polish_start`` names the winner).
    """

    base: Any
    settings: Any

    supports_ask_tell = False  # the polish is not a step of the base's loop

    @property
    def name(self) -> str:
        return f"{self.base.name}+{self.settings.method}"

    @property
    def supports_callback(self) -> bool:
        """The base's: a callback is passed to the base solver."""
        return capabilities(self.base).callback

    @property
    def stopping_rules(self) -> tuple[str, ...]:
        """The base's stopping rules."""
        return capabilities(self.base).stopping_rules

    def params(self) -> dict[str, Any]:
        """The base solver's parameters and the polish settings, as one flat dict."""
        return {**params_of(self.base), **dataclasses.asdict(self.settings)}

    def solve(
        self,
        problem: Problem,
        *,
        rng: int | np.random.Generator | None = None,
        callback: Callback | None = None,
    ) -> OptimizeResult:
        """Run the base solver, then polish its best point (same seed, same result).

        ``callback`` goes to the base solver (when it declares ``supports_callback``); a
        base run it stops is still polished, as scipy's ``differential_evolution`` polishes
        after its callback stops it.
        """
        return self.solve_many(problem, [rng], callback=callback)[0]

    def solve_many(
        self,
        problem: Problem,
        seeds: Sequence[int | np.random.Generator | None],
        *,
        callback: Callback | None = None,
    ) -> list[OptimizeResult]:
        """The base solver's batch (``solve_many`` when it has one), then one polish per run."""
        if callback is not None and not self.supports_callback:
            raise InputError(f"{self.name}: the base solver {self.base.name!r} takes no callback")
        runs = solve_batch(self.base, problem, seeds, callback=callback)
        return [self._polish(problem, run) for run in runs]

    def _budget(self) -> int | None:
        """The base's evaluation budget, when it declares one (``max_nfev``): the polish
        gets what the base left of it (see :func:`_capped`) and is skipped when nothing
        is left."""
        if "max_nfev" not in capabilities(self.base).stopping_rules:
            return None
        budget = self.base.max_nfev
        return None if budget is None else int(budget)

    def _starts(self, problem: Any, run: OptimizeResult) -> tuple[list[np.ndarray], str]:
        """Where to polish from, and a note for the reason when it is not what was asked.

        The base's best point; on a :class:`MultiStart` problem asking for ``k > 1``
        starts, the best point of each of the ``k`` best distinct kinds among the base's
        best and its population (the base's best first).
        """
        best = np.asarray(run.x, dtype=float)
        if not isinstance(problem, MultiStart):
            return [best], ""
        k = int(problem.polish_starts(self.settings))
        if k <= 1:
            return [best], ""
        if run.population is None:
            why = f"{self.base.name} returned no population"
            return [best], f"{why}: polished its best only, not {k} starts"
        X = np.concatenate([best[None, :], np.asarray(run.population, dtype=float)])
        f = np.concatenate([[-np.inf], np.asarray(run.population_fun, dtype=float)])  # best leads
        return [X[i] for i in problem.select_starts(X, f, k)], ""

    def _labelled_starts(
        self, problem: Any, run: OptimizeResult
    ) -> tuple[list[tuple[str, np.ndarray, int | None]], str, dict[str, Any]]:
        """The base's starts (``"swarm"``), then a :class:`GlobalStarts` problem's own (after
        a base with a population only: a planner's path is polished as it is), the note, and
        the problem's figures about the base."""
        starts, note = self._starts(problem, run)
        labelled = [("swarm", x, None) for x in starts]
        if not isinstance(problem, GlobalStarts):
            return labelled, note, {}
        more, info = problem.global_starts(self.settings, np.stack(starts))
        if run.population is None:
            more = []  # the base's own path only (module docstring)
        return labelled + list(more), note, dict(info) | {"polish_offered": len(more)}

    def _polish(self, problem: Problem, run: OptimizeResult) -> OptimizeResult:
        extra = {**run.extra, "base_fun": run.fun, "base_time_s": run.wall_time_s}
        budget = self._budget()
        left = None if budget is None else budget - run.nfev  # for the polish
        if not isinstance(problem, Polishable) or (left is not None and left < 2):
            return self._skipped(problem, run, extra, left, budget)
        t0 = time.perf_counter()
        starts, note, info = self._labelled_starts(problem, run)
        starts, bounds = self._ordered(problem, starts)
        best, first, reasons, spent = self._run_starts(problem, run, starts, bounds, left, budget)
        nfev, nit, evaluated, last, n, pruned = spent
        if best is not None and isinstance(problem, Refinable):
            room = None if left is None else left - nfev - evaluated
            best, more = self._refine(problem, best, room)
            nfev, nit = nfev + more[0], nit + more[1]
        elapsed = time.perf_counter() - t0
        total = run.nfev + nfev + evaluated
        accepted = best is not None
        if accepted:
            x, fun, pol, k = best[:4]
            of = f" (start {k + 1} of {len(starts)})" if len(starts) > 1 else ""
            reason, label = pol.message + of, starts[k][0]
        else:
            x, fun, pol, label = np.asarray(run.x, dtype=float), run.fun, first, None
            reason = "; ".join(dict.fromkeys(reasons)) or "nothing to polish"
        if note:
            reason = f"{reason}; {note}"
        extra |= {f"polish_{k2}": v for k2, v in (pol.extra if pol else {}).items()} | info
        if accepted and len(best) > 4:  # the refinement's figures (Refinable)
            extra |= {f"polish_{k2}": v for k2, v in best[4].extra.items()}
        extra |= {"polish_accepted": accepted, "polish_reason": reason, "polish_nfev": nfev}
        extra |= {"polish_nit": nit, "polish_time_s": elapsed, "polish_starts": n}
        extra["polish_pruned"] = pruned
        if info:  # a problem that names starts of its own says which one won
            extra["polish_start"] = label
        word = "polished" if accepted else "polish rejected"
        history, axis = run.history, run.history_nfev
        if total > run.nfev:
            history = np.append(history, min(fun, history[-1]))
            axis = np.append(axis, total)
        return dataclasses.replace(
            run, x=x, fun=float(fun), nfev=total, history=history, history_nfev=axis,
            wall_time_s=run.wall_time_s + elapsed, last_fun=last,
            solver=self.name, message=f"{run.message}; {word}: {reason}", extra=extra,
        )  # fmt: skip

    def _ordered(self, problem: Any, starts: list) -> tuple[list, np.ndarray]:
        """The starts best bound first, and their bounds (:class:`StartBounds`, else
        ``-inf`` and the order kept), ``cover`` following. Of equal bounds the problem's own
        start (a class's shortest path) goes before the base's: it converges sooner."""
        if not isinstance(problem, StartBounds) or len(starts) < 2:
            return starts, np.full(len(starts), -np.inf)
        X = np.stack([np.asarray(x0, dtype=float) for _, x0, _ in starts])
        bounds = np.asarray(problem.start_bounds(self.settings, X), dtype=float)
        bounds = np.where(np.isnan(bounds), -np.inf, bounds)  # NaN: nothing known
        base = np.array([label == "swarm" for label, _, _ in starts])
        if not np.isfinite(bounds).any():
            return starts, bounds
        order = np.lexsort((np.arange(len(starts)), base, bounds))
        where = np.empty_like(order)
        where[order] = np.arange(order.size)
        moved = [starts[i] for i in order]
        moved = [(a, x0, None if c is None else int(where[c])) for a, x0, c in moved]
        return moved, bounds[order]

    def _run_starts(self, problem, run, starts, bounds, left, budget) -> tuple:
        """Polish from each start within the budget: the best accepted ``(x, fun, polish,
        index)`` or None, the first polish, the reasons of the rejections, and ``(nfev, nit,
        evaluated, last value, starts polished, starts pruned)`` spent."""
        lower, upper = check_problem(problem)
        best, first, reasons, last = None, None, [], run.last_fun
        nfev, nit, evaluated, certified, skipped, pruned = 0, 0, 0, set(), 0, 0
        covers = {c: k for k, (_, _, c) in enumerate(starts) if c is not None}
        for k, (_, x0, cover) in enumerate(starts):
            if (cover is not None and cover in certified) or covers.get(k) in certified:
                skipped += 1
                continue  # its kind is polished already (GlobalStarts)
            if not bounds[k] < min(run.fun, np.inf if best is None else best[1]):
                skipped, pruned = skipped + 1, pruned + 1
                if best is None:
                    reasons.append(f"no start's bound is below the base's value {run.fun:.6g}")
                continue  # it cannot win (StartBounds)
            room = None if left is None else left - nfev - evaluated - 1  # 1: the point
            if room is not None and room < 1:
                reasons.append(f"no evaluations left of the budget of {budget}")
                break
            pol = problem.polish(x0, _capped(self.settings, room))
            first = first or pol
            nfev, nit = nfev + int(pol.nfev), nit + int(pol.nit)
            if room is not None and pol.nfev > room:  # an iteration cap bounds it loosely
                reasons.append(f"polish spent {pol.nfev} evaluations, over the budget")
                break
            if not pol.success:
                reasons.append(pol.message)
                continue
            certified.add(k)
            x = np.asarray(pol.x, dtype=float)
            owner = problem if pol.problem is None else pol.problem  # a finer one: its value,
            fun = last = float(owner.evaluate(x[None, :])[0])  # then the polish's own evaluation
            evaluated, nfev = (evaluated + 1, nfev) if owner is problem else (evaluated, nfev + 1)
            lo, hi = (lower, upper) if owner is problem else check_problem(owner)
            if not np.all((x >= lo) & (x <= hi)):
                reasons.append("polished point outside the bounds")
            elif not fun < run.fun:  # scipy's rule: strictly better (module docstring)
                reasons.append(f"polished value {fun:.6g} not better than {run.fun:.6g}")
            elif best is None or fun < best[1]:
                best = (x, fun, pol, k)
        return best, first, reasons, (nfev, nit, evaluated, last, len(starts) - skipped, pruned)

    def _refine(self, problem: Any, best: tuple, room: int | None) -> tuple[tuple, tuple]:
        """The best accepted ``(x, fun, polish, index)`` refined (:class:`Refinable`), with
        the refinement appended, and its ``(nfev, nit)``. A refinement is kept when it is
        in a finer problem and its value there (one evaluation, counted as the polish's
        own: the problem seen is the coarse one) is not above the point's; a refinement over
        ``room`` evaluations is dropped."""
        x, fun, pol, k = best
        ref = problem.refine(x, _capped(self.settings, None if room is None else room - 1))
        if ref is None:
            return best, (0, 0)
        spent = int(ref.nfev) + (ref.problem is not None)
        if room is not None and spent > room:
            return best, (int(ref.nfev), int(ref.nit))
        if ref.success and ref.problem is not None:
            x2 = np.asarray(ref.x, dtype=float)
            fun2 = float(ref.problem.evaluate(x2[None, :])[0])
            if fun2 <= fun:
                return (x2, fun2, pol, k, ref), (spent, int(ref.nit))
            return best, (spent, int(ref.nit))  # its figures would describe the finer x
        return (x, fun, pol, k, ref), (spent, int(ref.nit))

    def _skipped(self, problem, run, extra, left, budget) -> OptimizeResult:
        """The base result, unpolished: the problem offers no polish or the budget is spent."""
        extra |= {"polish_accepted": False, "polish_nfev": 0, "polish_nit": 0}
        reason = f"skipped: problem {problem.name!r} offers no polish"
        if isinstance(problem, Polishable):
            reason = f"skipped: {max(left, 0)} evaluations left of the budget of {budget}"
        extra |= {"polish_time_s": 0.0, "polish_reason": reason, "polish_starts": 0}
        return dataclasses.replace(run, solver=self.name, extra=extra)


def _capped(settings: Any, room: int | None) -> Any:
    """``settings`` with the polish's own budget no higher than ``room`` evaluations: its
    evaluation cap when it declares one (a field ``max_nfev``), else its iteration cap
    (``max_iter``; an iteration costs at least one evaluation, so this bounds it loosely and
    :class:`Polished` rejects a polish that spent more)."""
    if room is None or not dataclasses.is_dataclass(settings):
        return settings
    names = {f.name for f in dataclasses.fields(settings)}
    for key in ("max_nfev", "max_iter"):
        if key in names:
            value = getattr(settings, key)
            if value is None or value > room:
                return dataclasses.replace(settings, **{key: room})
            return settings
    return settings
