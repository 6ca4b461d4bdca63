"""Random solvable scenes: obstacles drawn on a square map, the whole set redrawn until the
exact shortest path finds a way from start to goal.

- :func:`generate_scenario`: obstacles uniform on the map (points and disks);
- :func:`generate_hard_scenario`: two walls of disks with narrow gaps across the start-goal
  diagonal, a near-tied second route, tiny and large radii mixed (issue 21's hard scenes);
- the problem kind ``generated`` (:data:`GENERATED`): a study names a shipped hard scene
  (``[[problems]] generated = "hard-03"``), whose TOML (``scenarios/generated/``) is
  ``generate_hard_scenario(3, name="hard-03")`` written by :func:`write_hard_scenes`; the
  files are data, so reading a study never runs the generator.
"""

from __future__ import annotations

import hashlib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from planners.validation import InputError, check_keys, choice, integer, real, string
from planners.validation import fail as _fail

from ._kinds import FITNESSES, ScenarioKind, _segments
from ._optimum import shortest_path
from ._route_graph import k_shortest_routes
from ._scenario import Scenario, scenario_to_toml

__all__ = [
    "generate_scenario",
    "generate_hard_scenario",
    "write_hard_scenes",
    "hard_scenes",
    "GeneratedKind",
    "GENERATED",
    "MAX_GENERATED",
    "HARD_DISKS",
    "HARD_GAPS",
    "HARD_TIE",
]

#: generate_scenario: more obstacles on its 10 x 10 map are rarely solvable.
MAX_GENERATED = 100


def _draw_obstacles(rng, n: int, ends, size: float, d_safe: float, radius_range, point_fraction):
    """Obstacles ``(centers, radii)`` with none crowding start or goal, or None if the
    centres kept landing there."""
    r_lo, r_hi = radius_range
    radii = np.where(rng.random(n) < point_fraction, 0.0, rng.uniform(r_lo, r_hi, n))
    centers = rng.uniform(0.0, size, (n, 2))
    for _ in range(1000):  # redraw only the centres that crowd start or goal
        gap = np.linalg.norm(centers[:, None] - ends, axis=-1)
        near = np.any(gap < (radii + d_safe + 0.1)[:, None], axis=1)
        if not np.any(near):
            return centers, radii
        centers[near] = rng.uniform(0.0, size, (int(near.sum()), 2))
    return None


def generate_scenario(
    n_obstacles: int,
    rng: np.random.Generator | int | None,
    *,
    name: str | None = None,
    size: float = 10.0,
    d_safe: float = 0.6,
    radius_range: tuple[float, float] = (0.2, 0.8),
    point_fraction: float = 0.3,
    n_splines: int = 5,
    max_attempts: int = 100,
) -> Scenario:
    """A random solvable scene on a ``size`` x ``size`` map.

    Start is drawn in ``[0.5, 1.5]^2``, goal in ``[size - 1.5, size - 0.5]^2`` (near opposite
    corners). Each obstacle is a point (radius 0) with probability ``point_fraction``, else a
    disk with radius uniform in ``radius_range``; centres are uniform on the map and redrawn
    while closer than ``radius + d_safe + 0.1`` to start or goal. The whole set is redrawn until
    :func:`~scenarios._optimum.shortest_path` (inside the bounds) finds a feasible path.

    Parameters
    ----------
    n_obstacles : int
        Number of obstacles, ``>= 0``.
    rng : numpy.random.Generator or int or None
        Source of randomness (normalised with ``numpy.random.default_rng``); the same seed
        gives the same scenario.
    name : str, optional
        Default ``"random-{n_obstacles}"``.
    size, d_safe, radius_range, point_fraction, n_splines
        Map size and scene parameters, see above.
    max_attempts : int, optional
        Draws of the obstacle set before giving up.

    Raises
    ------
    InputError
        Bad parameters, or no solvable scene within ``max_attempts`` draws.
    """
    rng = np.random.default_rng(rng)
    where = "generate_scenario"
    integer(n_obstacles, where, "n_obstacles", minimum=0, maximum=MAX_GENERATED)
    r_lo, r_hi = radius_range
    if not (0 <= r_lo <= r_hi) or not (0 <= point_fraction <= 1) or not size > 3:
        _fail(
            where,
            "radius_range/point_fraction/size",
            "out of range",
            (radius_range, point_fraction, size),
        )
    real(d_safe, where, "d_safe", minimum=0.0)
    lower, upper = np.zeros(2), np.full(2, float(size))
    start = rng.uniform(0.5, 1.5, 2)
    goal = rng.uniform(size - 1.5, size - 0.5, 2)
    ends = np.stack([start, goal])
    for _ in range(max_attempts):
        drawn = _draw_obstacles(rng, n_obstacles, ends, size, d_safe, radius_range, point_fraction)
        if drawn is None:
            continue
        centers, radii = drawn
        if shortest_path(start, goal, centers, radii, d_safe, lower, upper).feasible:
            return Scenario(
                name=name or f"random-{n_obstacles}",
                description=f"random scene, {n_obstacles} obstacles (generate_scenario)",
                lower=lower,
                upper=upper,
                start=start,
                goal=goal,
                d_safe=float(d_safe),
                n_splines=n_splines,
                centers=centers,
                radii=radii,
                source="generated",
            )
    raise InputError(
        f"{where}: no solvable scene with n_obstacles={n_obstacles}, radius_range={radius_range},"
        f" d_safe={d_safe} in {max_attempts} attempts; use fewer or smaller obstacles"
    )


# ----------------------------------------------------------------------------- hard scenes
#: generate_hard_scenario: the properties every hard scene has (checked when drawn).
HARD_DISKS = (16, 30)  # disks of positive radius
HARD_GAPS = (0.03, 0.17)  # free width of a wall's gaps between inflated disks
HARD_TIE = (0.0005, 0.02)  # second-shortest class's length / shortest - 1
#: Radii of the hard scenes' disks: tiny ones and large ones, mixed.
_TINY, _LARGE = (0.05, 0.15), (0.4, 0.9)


def _radii(rng, n: int) -> np.ndarray:
    """``n`` radii, a third tiny and the rest large (each drawn independently)."""
    tiny = rng.random(n) < 1 / 3
    return np.where(tiny, rng.uniform(*_TINY, n), rng.uniform(*_LARGE, n))


def _wall(rng, through, normal, size: float, d_safe: float):
    """Disks along the line through ``through`` with direction ``normal``: a splitter disk
    on ``through`` with a narrow gap on each side (the two near-tied routes), then disks
    whose inflated circles overlap, out to the map's edge. ``(centers, radii, gaps)``."""
    centers, radii, gaps = [np.asarray(through)], [rng.uniform(*_LARGE)], []
    for side in (1.0, -1.0):
        c, r = centers[0], radii[0]
        for j in range(12):
            r_next = float(_radii(rng, 1)[0])
            gap = rng.uniform(*HARD_GAPS) if j == 0 else -0.05  # < 0: closed joint
            c = c + side * normal * (r + r_next + 2 * d_safe + gap)
            if np.any(c < 0.0) or np.any(c > size):
                break
            centers.append(c)
            radii.append(r_next)
            gaps += [gap] if gap > 0 else []
            r = r_next
    return np.array(centers), np.array(radii), gaps


def generate_hard_scenario(
    rng: np.random.Generator | int | None,
    *,
    name: str | None = None,
    size: float = 10.0,
    d_safe: float = 0.4,
    n_splines: int = 5,
    max_attempts: int = 200,
) -> Scenario:
    """A hard random scene: walls with narrow gaps, a near-tied second route, mixed radii.

    Two walls cross the start-goal diagonal (at 30-45% and 55-70% of it, tilted up to 25
    degrees from its normal). Each wall is a splitter disk on the diagonal with a gap of free
    width ``U(HARD_GAPS)`` between inflated disks on either side of it, then disks whose
    inflated circles overlap (by 0.05) out to the map's edge. Free disks fill the scene up
    to ``U{HARD_DISKS}`` disks in all, plus 0-3 points. Radii are mixed: a third tiny
    (``U(0.05, 0.15)``), the rest large (``U(0.4, 0.9)``). Start is drawn in
    ``[0.5, 1.5]^2``, goal in ``[size - 1.5, size - 0.5]^2``, and nothing crowds them.
    The whole scene is redrawn until it is solvable and the shortest route of the
    second-best class is within ``HARD_TIE`` (0.05% to 2%) of the shortest
    (:func:`~scenarios._route_graph.k_shortest_routes`, exact lengths).

    Parameters
    ----------
    rng : numpy.random.Generator or int or None
        The same seed gives the same scene.
    name : str, optional
        Default ``"hard"``.
    size, d_safe, n_splines
        Map size, safe distance, splines of a path.
    max_attempts : int, optional
        Draws of the scene before giving up (InputError).
    """
    rng = np.random.default_rng(rng)
    real(d_safe, "generate_hard_scenario", "d_safe", minimum=0.0, strict=True)
    start = rng.uniform(0.5, 1.5, 2)
    goal = rng.uniform(size - 1.5, size - 0.5, 2)
    ends = np.stack([start, goal])
    for _ in range(max_attempts):
        scn = _draw_hard(rng, ends, size, d_safe, n_splines, name or "hard")
        if scn is None:
            continue
        routes = k_shortest_routes(scn, 2)
        if (
            len(routes) == 2
            and HARD_TIE[0] <= routes[1].length / routes[0].length - 1 <= HARD_TIE[1]
        ):
            return scn
    raise InputError(
        f"generate_hard_scenario: no scene with a near-tied route in {max_attempts} draws"
    )


def _draw_hard(rng, ends, size: float, d_safe: float, n_splines: int, name: str):
    """One draw of a hard scene (see :func:`generate_hard_scenario`), None if the ends are
    crowded or the disks are out of :data:`HARD_DISKS`."""
    axis = (ends[1] - ends[0]) / np.linalg.norm(ends[1] - ends[0])
    parts, gaps = [], []
    for lo, hi in ((0.30, 0.45), (0.55, 0.70)):
        a = rng.uniform(-25, 25) * np.pi / 180
        rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        normal = rot @ np.array([-axis[1], axis[0]])
        c, r, g = _wall(
            rng, ends[0] + rng.uniform(lo, hi) * (ends[1] - ends[0]), normal, size, d_safe
        )
        parts.append((c, r))
        gaps += g
    n_wall = sum(len(r) for _, r in parts)
    n_free = int(rng.integers(*HARD_DISKS, endpoint=True)) - n_wall
    n_points = int(rng.integers(0, 4))
    if n_free < 0 or len(gaps) < 4:
        return None
    free_r = np.r_[_radii(rng, n_free), np.zeros(n_points)]
    parts.append((rng.uniform(0.0, size, (n_free + n_points, 2)), free_r))
    centers = np.vstack([c for c, _ in parts])
    radii = np.concatenate([r for _, r in parts])
    near = np.linalg.norm(centers[:, None] - ends, axis=-1) < (radii + d_safe + 0.1)[:, None]
    if np.any(near):
        return None
    lower, upper = np.zeros(2), np.full(2, float(size))
    if not shortest_path(ends[0], ends[1], centers, radii, d_safe, lower, upper).feasible:
        return None
    return Scenario(
        name=name,
        description=f"hard scene: 2 walls with gaps {min(gaps):.3f}-{max(gaps):.3f}, "
        f"{int(np.sum(radii > 0))} disks, {n_points} points (generate_hard_scenario)",
        lower=lower,
        upper=upper,
        start=ends[0],
        goal=ends[1],
        d_safe=float(d_safe),
        n_splines=n_splines,
        centers=centers,
        radii=radii,
        source="generated",
    )


# ----------------------------------------------------------------------------- the kind
def _shipped() -> Any:
    return resources.files("scenarios").joinpath("generated")


def hard_scenes() -> list[str]:
    """Names of the shipped hard scenes (``hard-NN``: ``generate_hard_scenario(NN)``), sorted."""
    return sorted(p.name[:-5] for p in _shipped().iterdir() if p.name.endswith(".toml"))


def write_hard_scenes(directory: str | Path, seeds) -> list[Path]:
    """Write ``generate_hard_scenario(seed, name="hard-NN")`` as ``directory/hard-NN.toml``
    for each seed (how ``scenarios/generated/`` was made: seeds 0-19)."""
    out = []
    for seed in seeds:
        name = f"hard-{int(seed):02d}"
        path = Path(directory) / f"{name}.toml"
        path.write_text(scenario_to_toml(generate_hard_scenario(int(seed), name=name)))
        out.append(path)
    return out


class GeneratedKind(ScenarioKind):
    """A shipped generated scene (:func:`hard_scenes`), planned like any scenario: the same
    metrics, measures and identity (its name and the digest of its TOML) as ``scenario``."""

    name = "generated"
    key = "generated"
    keys = frozenset({"generated", "fitness", "margin", "segments"})

    def parse(self, entry: dict[str, Any], where: str, base: Path) -> dict[str, Any]:
        check_keys(entry, self.keys, ("generated",), where)
        name = choice(
            string(entry["generated"], where, "generated"), hard_scenes(), where, "generated"
        )
        text = _shipped().joinpath(f"{name}.toml").read_text(encoding="utf-8")
        fitness = choice(entry.get("fitness", "paper"), FITNESSES, where, "fitness")
        margin = real(entry.get("margin", 0.0), where, "margin", minimum=0.0, maximum=1e3)
        digest = hashlib.sha256(text.encode()).hexdigest()[:16]
        options = {"scenario": name, "source": "generated", "toml": text, "digest": digest}
        options |= {"fitness": fitness, "margin": margin}
        if "segments" in entry:
            options["segments"] = _segments(entry["segments"], where)
        return options


GENERATED = GeneratedKind()
