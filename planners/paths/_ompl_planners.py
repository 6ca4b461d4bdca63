"""OMPL's optimal sampling planners as solvers: ``ompl-bitstar``, ``ompl-rrtstar``,
``ompl-informedrrtstar``, ``ompl-prmstar`` (:func:`~planners.paths.ompl_plan` on the path
problem's scene: disks inflated by ``d_safe``, the map's bounds, a point robot), with a
time budget and the run's seed. Their answer is a polyline (``OptimizeResult.solution``),
measured exactly like a spline path (:func:`scenarios.polyline_metrics`); ``x`` is a spline
fitted to it (the start of a polish: ``ompl-bitstar+ipopt`` polishes and certifies it),
``fun`` the polyline's length. :func:`scenarios.result_polyline` says which of the two a
result's answer is.

They evaluate the problem's fitness nowhere, so their ``nfev`` is honest: 0, their budget
is time. That is also why they build their result themselves rather than on the driver
(:class:`planners.Driven` counts every value told as an evaluation, and its verdict puts
"no finite objective value" before a method's own reason, where these report OMPL's status).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from planners import OptimizeResult, resolve_rng
from planners.validation import InputError, boolean, choice, integer, real
from scenarios import fit_spline, polyline_metrics

from ._graph import path_scene
from ._ompl import CLOCKS, MAX_TIME, PLANNERS, ompl_plan

__all__ = ["OMPLPlanner", "OMPL_SOLVERS", "BITstar", "RRTstar", "InformedRRTstar", "PRMstar"]


@dataclass(frozen=True)
class OMPLPlanner:
    """One of OMPL's optimal sampling planners, on the path problem's scene.

    Parameters
    ----------
    planner : {"bitstar", "rrtstar", "informedrrtstar", "prmstar"}, default "bitstar"
    time_limit : float, default 1.0
        The time budget of one plan, seconds on ``clock`` (wall by default: then the plan
        depends on the machine's load).
    simplify : bool, default False
        Run OMPL's path simplifier on the solution.
    iterations : int, optional
        Also stop after this many planner iterations (with a long enough ``time_limit``
        the run is then reproducible from its seed; not for PRM*).
    clock : {"wall", "cpu"}, default "wall"
        What ``time_limit`` measures (:func:`~planners.paths.ompl_plan`; ``"cpu"`` not for
        PRM*); ``extra`` holds both the wall (``ompl_time_s``) and the CPU seconds
        (``ompl_cpu_s``) of the plan.
    """

    planner: str = "bitstar"
    time_limit: float = 1.0
    simplify: bool = False
    iterations: int | None = None
    clock: str = "wall"

    def __post_init__(self) -> None:
        n = f"ompl-{self.planner}"
        choice(self.planner, PLANNERS, n, "planner")
        real(self.time_limit, n, "time_limit", minimum=0.0, strict=True, maximum=MAX_TIME)
        boolean(self.simplify, n, "simplify")
        choice(self.clock, CLOCKS, n, "clock")
        if self.clock == "cpu" and self.planner == "prmstar":  # it hung (planners.paths._ompl)
            raise InputError(f"{n}: clock: 'cpu' is not for PRM* (it plans in two threads)")
        if self.iterations is not None:
            integer(self.iterations, n, "iterations", minimum=1, maximum=10**9)

    @property
    def name(self) -> str:
        return f"ompl-{self.planner}"

    def params(self) -> dict[str, Any]:
        return asdict(self)

    def solve(self, problem: Any, *, rng: int | np.random.Generator | None = None):
        """Plan once; ``fun`` is the polyline's exact length (``inf`` without a feasible
        path), ``solution`` the polyline, ``x`` a spline fitted to it."""
        gen, seed = resolve_rng(rng)
        scenario = path_scene(problem, self.name)
        ompl_seed = int(gen.integers(0, 2**31 - 1))
        t0 = time.perf_counter()
        path = ompl_plan(
            scenario, self.planner, self.time_limit, ompl_seed, self.simplify,
            iterations=self.iterations, clock=self.clock,
        )  # fmt: skip
        m = polyline_metrics(scenario, path.points)
        ok = path.solved and m["feasible"]
        fun = float(m["length"]) if ok else float("inf")
        x = (
            fit_spline(problem, path.points)
            if path.points.shape[0] >= 2
            else problem.straight_line()
        )
        return OptimizeResult(
            x=x, fun=fun, nfev=0, nit=0, history=np.array([fun]), history_nfev=np.array([0]),
            wall_time_s=time.perf_counter() - t0, solver=self.name, problem=str(problem.name),
            success=bool(ok), message=path.status,
            seed=seed, solution=path.points,
            extra={"ompl_time_s": path.time_s, "ompl_cpu_s": path.cpu_time_s,
                   "ompl_exact": bool(path.exact)},
        )  # fmt: skip


def _planner(name: str, planner: str, what: str) -> type[OMPLPlanner]:
    """The solver class ``name``: :class:`OMPLPlanner` with ``planner`` as its default (the
    same fields, so the same parameters and hashes; a class of this module, so it pickles)."""
    cls = dataclasses.make_dataclass(
        name,
        [("planner", str, dataclasses.field(default=planner))],
        bases=(OMPLPlanner,),
        frozen=True,
        namespace={"__doc__": f"OMPL's {what} on the path problem's scene."},
    )
    cls.__module__ = __name__
    return cls


BITstar = _planner("BITstar", "bitstar", "BIT* (batch informed trees)")
RRTstar = _planner("RRTstar", "rrtstar", "RRT*")
InformedRRTstar = _planner("InformedRRTstar", "informedrrtstar", "Informed RRT*")
PRMstar = _planner("PRMstar", "prmstar", "PRM* (not reproducible: it plans in a thread)")

#: Registered name -> factory of each OMPL planner.
OMPL_SOLVERS = {
    "ompl-bitstar": BITstar,
    "ompl-rrtstar": RRTstar,
    "ompl-informedrrtstar": InformedRRTstar,
    "ompl-prmstar": PRMstar,
}
