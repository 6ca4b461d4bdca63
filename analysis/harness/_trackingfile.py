"""The optional ``[tracking]`` table of a study file: robots fly along stored paths."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from planners.validation import check_keys, fail, integer, real, string

__all__ = ["TrackingStage", "parse_tracking"]

_TRACKING = {"solver", "runs", "spawn_seeds", "robots", "speed", "robot_radius", "spawn_radius"}
_TRACKING |= {"solvers", "safety_fraction"}


@dataclass(frozen=True)
class TrackingStage:
    """The optional tracking stage: robots fly along the stored paths of the study's
    solvers ``solvers`` (``solver`` first); the defaults are the study file's."""

    solver: str
    runs: int = 1
    spawn_seeds: int = 10
    robots: int = 6
    speed: float = 1.0
    robot_radius: float = 0.0
    spawn_radius: float | None = None
    solvers: tuple[str, ...] = ()  # every label flown, ``solver`` first
    safety_fraction: float = 1.0

    def __post_init__(self) -> None:
        if not self.solvers:
            object.__setattr__(self, "solvers", (self.solver,))


def _given(data: Any, key: str) -> Any:
    """The file's value of ``key``, else :class:`TrackingStage`'s default."""
    return data.get(key, TrackingStage.__dataclass_fields__[key].default)


def parse_tracking(data: Any, where: str, labels: list[str]) -> TrackingStage:
    check_keys(data, _TRACKING, ("solver",), where, "tracking.")
    solver = string(data["solver"], where, "tracking.solver")
    if solver not in labels:
        fail(
            where,
            "tracking.solver",
            f"is not a solver label of the study ({', '.join(labels)})",
            solver,
        )
    return TrackingStage(
        solver=solver,
        runs=integer(_given(data, "runs"), where, "tracking.runs", minimum=1, maximum=1000),
        spawn_seeds=integer(
            _given(data, "spawn_seeds"), where, "tracking.spawn_seeds", minimum=1, maximum=1000
        ),
        robots=integer(_given(data, "robots"), where, "tracking.robots", minimum=1, maximum=200),
        speed=real(
            _given(data, "speed"), where, "tracking.speed", minimum=0.0, strict=True, maximum=100.0
        ),  # fmt: skip
        robot_radius=real(
            _given(data, "robot_radius"),
            where,
            "tracking.robot_radius",
            minimum=0.0,
            maximum=100.0,
        ),  # fmt: skip
        spawn_radius=_spawn_radius(data, where),
        solvers=_tracked_solvers(data, solver, where, labels),
        safety_fraction=real(
            _given(data, "safety_fraction"),
            where,
            "tracking.safety_fraction",
            minimum=0.0,
            maximum=10.0,
        ),  # fmt: skip
    )


def _tracked_solvers(data: dict[str, Any], first: str, where: str, labels: list[str]) -> tuple:
    more = data.get("solvers", [])
    if not isinstance(more, list) or not all(isinstance(s, str) for s in more):
        fail(where, "tracking.solvers", "must be an array of solver labels", more)
    for s in more:
        if s not in labels:
            fail(where, "tracking.solvers", f"names no solver label ({', '.join(labels)})", s)
    return tuple(dict.fromkeys([first, *more]))


def _spawn_radius(data: dict[str, Any], where: str) -> float | None:
    if "spawn_radius" not in data:
        return None
    key = "tracking.spawn_radius"
    return real(data["spawn_radius"], where, key, minimum=0.0, strict=True, maximum=100.0)
