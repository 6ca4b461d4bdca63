"""The path planners: solvers that only a path problem (:class:`scenarios.PathProblem`) can
use, on ``scenarios``' geometry.

- ``graph`` (:class:`GraphRoutes`): the shortest routes of the tangent visibility graph,
  fitted to splines; ``graph+ipopt``, the IPOPT polish from each of them;
- ``ompl-bitstar``, ``ompl-rrtstar``, ``ompl-informedrrtstar``, ``ompl-prmstar``
  (:class:`OMPLPlanner`, :data:`OMPL_SOLVERS`): OMPL's optimal sampling planners
  (:func:`ompl_plan`, the optional ``ompl`` package, imported when a plan is made);
- the IPOPT polish of a spline path, the polish method ``ipopt`` (:class:`IpoptSettings`,
  which a :class:`scenarios.SplinePathProblem` hands its polish to; the NLP
  :func:`path_nlp`, a certified solve :func:`polish_path`, the refinement on more splines
  :func:`refine_polish`); CasADi is imported when a polish first runs.

A layer above ``scenarios``: it imports ``planners`` and ``scenarios``; ``import planners``
does not import it, nor does ``scenarios`` (``tests/test_architecture.py``). Its solvers are
published as entry points (``pyproject.toml``), so ``planners.make_solver("graph")`` finds
them by name; importing this package also registers ``graph+ipopt``.
"""

from planners import compose, register_polisher, register_solver

from ._graph import GraphRoutes, Planned, path_scene
from ._ipopt_nlp import PathNLP, path_nlp
from ._ipopt_polish import polish_path
from ._ipopt_refine import RefinedPolish, refine_certified, refine_polish
from ._ipopt_settings import IpoptSettings
from ._ompl import CLOCKS, PLANNER_LABELS, PLANNERS, OMPLPath, ompl_plan
from ._ompl_planners import (
    OMPL_SOLVERS,
    BITstar,
    InformedRRTstar,
    OMPLPlanner,
    PRMstar,
    RRTstar,
)

__all__ = [
    "BITstar",
    "CLOCKS",
    "GraphRoutes",
    "InformedRRTstar",
    "IpoptSettings",
    "OMPLPath",
    "OMPLPlanner",
    "OMPL_SOLVERS",
    "PathNLP",
    "PLANNERS",
    "PLANNER_LABELS",
    "PRMstar",
    "Planned",
    "RRTstar",
    "RefinedPolish",
    "ompl_plan",
    "path_nlp",
    "path_scene",
    "polish_path",
    "refine_certified",
    "refine_polish",
]

register_polisher("ipopt", IpoptSettings)
register_solver(
    "graph+ipopt",
    compose("graph", "ipopt"),
    description="IPOPT from each of the k shortest visibility-graph routes (deterministic)",
    defaults={"k": 4, "routes": 4},  # polish every route: their fitted splines rank poorly
)
