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

A base solver with an evaluation budget (a :class:`~planners.MaxEvaluations` in its declared
termination, ``max_nfev``) leaves the polish what it did not spend, one :class:`Budget`
handed to each start's polish, the refinement and (through the polish) its retry: the
polish is skipped when fewer than 2 evaluations are left, is handed its settings capped to
what is left, and one that spent more anyway is rejected, so
a study never stores more than its budget. The result's ``polish_nfev`` (a field) is what
the problem itself did not see; :class:`Spent` records whether the budget stopped it.
Records (a start, the budget, the spending, the best): :mod:`planners._polish_records`.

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
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._polish_protocols import GlobalStarts, Polishable, Refinable, StartBounds
from ._polish_records import Best, Budget, Polish, Spent, Start, rejection
from ._polish_starts import labelled_starts, ordered
from ._problem import Problem, check_problem
from ._result import OptimizeResult
from ._solver import OneOfMany, capabilities, params_of, solve_batch
from ._stepping import Callback
from ._termination import Termination
from .validation import InputError

__all__ = ["GlobalStarts", "Polish", "Polishable", "Polished", "Refinable", "StartBounds"]


@dataclass(frozen=True)
class Polished(OneOfMany):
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

    On a :class:`~planners.MultiStart`, :class:`GlobalStarts`, :class:`StartBounds` or
    :class:`Refinable` problem the polish composes that capability (module docstring).
    """

    base: Any
    settings: Any

    supports_ask_tell = False  # the polish is not a step of the base's loop

    @property
    def name(self) -> str:
        return f"{self.base.name}+{self.settings.method}"

    @property
    def supports_callback(self) -> bool:
        """The base's: a callback is passed to the base solver (a base run it stops is still
        polished, as scipy's ``differential_evolution`` polishes after its callback)."""
        return capabilities(self.base).callback

    def termination(self) -> Termination | None:
        """The base's stopping rules (what the polish may spend is what they leave)."""
        return capabilities(self.base).termination

    def params(self) -> dict[str, Any]:
        """The base solver's parameters and the polish settings, as one flat dict."""
        return {**params_of(self.base), **dataclasses.asdict(self.settings)}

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

    def _polish(self, problem: Problem, run: OptimizeResult) -> OptimizeResult:
        extra = {**run.extra, "base_fun": run.fun, "base_time_s": run.wall_time_s}
        budget = Budget.after_run(self.termination(), run.nfev)
        if not isinstance(problem, Polishable) or not budget.allows(2):
            return self._skipped(problem, run, extra, budget)
        t0 = time.perf_counter()
        starts, note, info = labelled_starts(self.base.name, self.settings, problem, run)
        starts, bounds = ordered(self.settings, problem, starts)
        best, first, reasons, spent = self._run_starts(problem, run, starts, bounds, budget)
        if best is not None and isinstance(problem, Refinable):
            best, spent = self._refine(problem, best, spent, budget.left(spent.total))
        elapsed = time.perf_counter() - t0
        total = run.nfev + spent.total
        if best is not None:
            x, fun, pol, label = best.x, best.fun, best.polish, starts[best.start].label
            of = f" (start {best.start + 1} of {len(starts)})" if len(starts) > 1 else ""
            reason = pol.message + of
        else:
            x, fun, pol, label = np.asarray(run.x, dtype=float), run.fun, first, None
            reason = "; ".join(dict.fromkeys(reasons)) or "nothing to polish"
        if note:
            reason = f"{reason}; {note}"
        extra |= {f"polish_{k}": v for k, v in (pol.extra if pol else {}).items()} | info
        if best is not None and best.refined is not None:  # the refinement's figures
            extra |= {f"polish_{k}": v for k, v in best.refined.extra.items()}
        extra |= _figures(best is not None, reason, spent, elapsed)
        if info:  # a problem that names starts of its own says which one won
            extra["polish_start"] = label
        word = "polished" if best is not None else "polish rejected"
        history, axis = run.history, run.history_nfev
        if total > run.nfev:
            history = np.append(history, min(fun, history[-1]))
            axis = np.append(axis, total)
        return dataclasses.replace(
            run, x=x, fun=float(fun), nfev=total, history=history, history_nfev=axis,
            wall_time_s=run.wall_time_s + elapsed, last_fun=spent.last, solver=self.name,
            message=f"{run.message}; {word}: {reason}", extra=extra, polish_nfev=spent.nfev,
        )  # fmt: skip

    def _run_starts(
        self, problem: Any, run: OptimizeResult, starts: list[Start], bounds, budget
    ) -> tuple[Best | None, Polish | None, list[str], Spent]:
        """Polish from each start within the budget: the best accepted, the first polish,
        the reasons of the rejections, and what was spent."""
        box = check_problem(problem)
        best, first, reasons, spent = None, None, [], Spent(last=run.last_fun)
        certified, skipped, pruned = set(), 0, 0
        covers = {s.cover: k for k, s in enumerate(starts) if s.cover is not None}
        for k, start in enumerate(starts):
            if start.cover in certified or covers.get(k) in certified:
                skipped += 1
                continue  # its kind is polished already (GlobalStarts)
            if not bounds[k] < min(run.fun, np.inf if best is None else best.fun):
                skipped, pruned = skipped + 1, pruned + 1
                if best is None:
                    reasons.append(f"no start's bound is below the base's value {run.fun:.6g}")
                continue  # it cannot win (StartBounds)
            room = budget.left(spent.total, 1)  # 1: the polished point's evaluation
            if not room.allows(1):
                reasons.append(f"no evaluations left of the budget of {budget.of}")
                spent = dataclasses.replace(spent, stopped=True)
                break
            settings, room = room.cap(self.settings)
            # No budget: the call a two-argument polish (an earlier protocol) takes too.
            args = (start.x, settings, room) if room.bounded else (start.x, settings)
            pol = problem.polish(*args)
            first = first or pol
            spent = spent.plus(int(pol.nfev), int(pol.nit))
            spent = dataclasses.replace(spent, stopped=spent.stopped or room.capped)
            if not room.allows(pol.nfev):  # an iteration cap bounds it loosely
                reasons.append(f"polish spent {pol.nfev} evaluations, over the budget")
                spent = dataclasses.replace(spent, stopped=True)
                break
            if not pol.success:
                reasons.append(pol.message)
                continue
            certified.add(k)
            x = np.asarray(pol.x, dtype=float)
            owner = problem if pol.problem is None else pol.problem  # a finer one: its value,
            fun = float(owner.evaluate(x[None, :])[0])  # then the polish's own evaluation
            mine = owner is problem
            spent = dataclasses.replace(spent.plus(0 if mine else 1, 0, int(mine)), last=fun)
            why = rejection(x, fun, run.fun, box if mine else check_problem(owner))
            if why is not None:
                reasons.append(why)
            elif best is None or fun < best.fun:
                best = Best(x, fun, pol, k)
        counted = dataclasses.replace(spent, starts=len(starts) - skipped, pruned=pruned)
        return best, first, reasons, counted

    def _refine(self, problem: Any, best: Best, spent: Spent, room: Budget) -> tuple[Best, Spent]:
        """The best accepted point refined (:class:`Refinable`), and the spending with the
        refinement's. A refinement is kept when it is in a finer problem and its value
        there (one evaluation, counted as the polish's own: the problem seen is the coarse
        one) is not above the point's; a refinement over ``room`` evaluations is dropped,
        and none is tried with fewer than 2 left (1 for its point's value)."""
        if not room.allows(2):
            return best, dataclasses.replace(spent, stopped=True)
        settings, _ = room.left(0, 1).cap(self.settings)
        ref = problem.refine(best.x, settings)
        if ref is None:
            return best, spent
        cost = int(ref.nfev) + (ref.problem is not None)
        if not room.allows(cost):
            return best, spent.plus(int(ref.nfev), int(ref.nit))
        spent = spent.plus(cost, int(ref.nit))
        if ref.success and ref.problem is not None:
            x2 = np.asarray(ref.x, dtype=float)
            fun2 = float(ref.problem.evaluate(x2[None, :])[0])
            if fun2 <= best.fun:
                return Best(x2, fun2, best.polish, best.start, ref), spent
            return best, spent  # its figures would describe the finer x
        return dataclasses.replace(best, refined=ref), spent

    def _skipped(self, problem, run, extra, budget: Budget) -> OptimizeResult:
        """The base result, unpolished: the problem offers no polish or the budget is spent."""
        extra |= {"polish_accepted": False, "polish_nfev": 0, "polish_nit": 0}
        reason = f"skipped: problem {problem.name!r} offers no polish"
        if isinstance(problem, Polishable):
            left = max(budget.evaluations, 0)
            reason = f"skipped: {left} evaluations left of the budget of {budget.of}"
        extra |= {"polish_time_s": 0.0, "polish_reason": reason, "polish_starts": 0}
        return dataclasses.replace(run, solver=self.name, extra=extra)


def _figures(accepted: bool, reason: str, spent: Spent, elapsed: float) -> dict[str, Any]:
    """The polish's figures in the result's ``extra`` (the keys stores have always held)."""
    return {
        "polish_accepted": accepted, "polish_reason": reason, "polish_nfev": spent.nfev,
        "polish_nit": spent.nit, "polish_time_s": elapsed, "polish_starts": spent.starts,
        "polish_pruned": spent.pruned,
    }  # fmt: skip
