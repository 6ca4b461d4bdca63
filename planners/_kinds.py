"""Problem kinds: how a study file names a problem, how a worker builds it, what is measured.

A *problem kind* (benchmark function, obstacle scenario, BBOB, a user's own) is one object
registered under its name (:func:`planners.register_problem_kind`, or the entry-point group
``swarmpath.problems``). The study file, the store and the tables dispatch through it and
nothing else, so adding a kind touches one file plus its registration:

- ``key``: the study-file key that selects the kind (``function = "rastrigin"``,
  ``scenario = "paper"``); ``kind = NAME`` selects it explicitly, and a value
  ``"NAME:rest"`` of any kind's key hands ``rest`` to kind ``NAME`` (``function =
  "bbob:f3"``).
- :meth:`ProblemKind.parse` validates a study entry into self-contained options: plain,
  hashable values that rebuild the same problem in any process (a scenario's file content
  travels with them, never only its path).
- :meth:`ProblemKind.build` builds the problem from those options.
- ``metrics`` declares what :meth:`ProblemKind.measure` reports for a finished run (name,
  type, direction); the store keeps them in a generic table and the tables choose them by
  name.
- :meth:`ProblemKind.kept` is what the store keeps of a run's answer beside ``x`` (in its
  ``extra``, as JSON data): a path kind keeps a sampling planner's polyline.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from ._problem import Problem
from ._result import OptimizeResult

__all__ = ["Metric", "ProblemKind", "METRIC_TYPES"]

#: Types a metric may have (stored in one column, with its type restored on reading).
METRIC_TYPES = ("float", "int", "bool", "str")


@dataclass(frozen=True)
class Metric:
    """A figure a problem kind reports for every finished run.

    Attributes
    ----------
    name : str
        Column name in ``read_runs`` and the tables.
    type : {"float", "int", "bool", "str"}
    lower_is_better : bool or None
        Direction for comparisons; None when it has none (a count, a class).
    description : str
        One line for tables and ``--help``.
    """

    name: str
    type: str = "float"
    lower_is_better: bool | None = True
    description: str = ""

    def __post_init__(self) -> None:
        if self.type not in METRIC_TYPES:
            raise ValueError(f"metric {self.name!r}: type must be one of {METRIC_TYPES}")


class ProblemKind:
    """Base class of a problem kind (see the module docstring).

    Subclasses set ``name``, ``key``, ``keys`` (every study-file key the kind accepts,
    ``key`` included) and ``metrics``, and implement :meth:`parse` and :meth:`build`.
    """

    name: ClassVar[str] = ""
    key: ClassVar[str] = ""
    keys: ClassVar[frozenset[str]] = frozenset()
    metrics: ClassVar[tuple[Metric, ...]] = ()

    def parse(self, entry: dict[str, Any], where: str, base: Path) -> dict[str, Any]:
        """Validated, self-contained options of a study entry (``where`` names the entry
        in errors, ``base`` resolves relative file names)."""
        raise NotImplementedError

    def build(self, options: dict[str, Any]) -> Problem:
        """The problem the options describe."""
        raise NotImplementedError

    def identity(self, options: dict[str, Any]) -> dict[str, Any]:
        """What identifies the problem in a store's configuration (default: the options)."""
        return dict(options)

    def measure(self, problem: Problem, result: OptimizeResult) -> dict[str, Any]:
        """The declared metrics of a finished run (missing ones are stored as NULL)."""
        return {}

    def kept(self, problem: Problem, result: OptimizeResult) -> dict[str, Any]:
        """JSON-ready data of the run's answer kept in its ``extra`` beside ``x`` (read
        back as data, never run; default: none)."""
        return {}

    def suite_entry(self, options: dict[str, Any]) -> dict[str, Any]:
        """The problem as a benchmark suite names it, for exports (IOHprofiler): ``suite``,
        ``function_id``, ``function_name``, ``dim``, ``instance``, from the options alone;
        None where the kind has no such notion (the exporter then takes suite
        ``swarmpath-KIND``, an id hashed from the problem's identity and its name)."""
        return {
            "function_id": None,
            "function_name": None,
            "dim": options.get("dim"),
            "instance": options.get("instance", 0),
        }

    def metric(self, name: str) -> Metric | None:
        """The declared metric ``name``, if any."""
        return next((m for m in self.metrics if m.name == name), None)
