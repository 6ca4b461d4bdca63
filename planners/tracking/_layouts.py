"""One flight from several spawn layouts at once: :func:`simulate_layouts`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ._integrate import block_size
from ._metrics import TrackingResult, obstacles
from ._model import TrackingParams
from ._reference import PathReference, Reference, sample_reference
from ._simulate import (
    _bounds,
    _check_size,
    _default_bound,
    _error_bound,
    _evaluate,
    _forcing,
    _initial_state,
    _integrate,
    _n_steps,
    _settings,
    simulate,
)
from ._stability import check_step

__all__ = ["simulate_layouts"]


def simulate_layouts(
    reference: Reference,
    seeds: Sequence[int | np.random.Generator | None],
    *,
    robots: int | None = None,
    dt: float = 0.02,
    method: str = "rk4",
    params: TrackingParams | None = None,
    t_end: float | None = None,
    centers: np.ndarray | None = None,
    radii: np.ndarray | float | None = None,
    error_bound: float | None = None,
    bounds: tuple[Any, Any] | None = None,
    required_clearance: float = 0.0,
) -> tuple[TrackingResult, ...]:
    """:func:`simulate` from the spawn layout of each of ``seeds``, integrated together.

    The swarms fly side by side without interacting (:func:`._integrate.make_layouts_rhs`),
    so each result equals ``simulate(reference, rng=seed, ...)`` to rounding (the same
    arithmetic on a larger array), while a step costs about as many numpy calls as one
    swarm's: ten layouts of six robots cost about twice one flight. With a custom
    interaction or a swarm too large for one block of pairs, the layouts are flown one by
    one. The keywords are those of :func:`simulate`.
    """
    kw = {"robots": robots, "dt": dt, "method": method, "params": params, "t_end": t_end,
          "centers": centers, "radii": radii, "error_bound": error_bound, "bounds": bounds,
          "required_clearance": required_clearance}  # fmt: skip
    p = TrackingParams() if params is None else params
    M = 6 if robots is None else int(robots)
    if len(seeds) < 2 or not p.default_interaction or block_size(M * len(seeds)) is not None:
        return tuple(simulate(reference, rng=s, **kw) for s in seeds)
    dt, t_end, duration = _settings(reference, dt, method, t_end, p)
    bound = _error_bound(error_bound)
    C, r = obstacles(centers, radii)
    start, _ = sample_reference(reference, np.zeros(1))
    box = _bounds(bounds)
    states = [_initial_state(start[0], robots, s, None, None, p, box) for s in seeds]
    check_step(dt, p, M, method)
    n = _n_steps(t_end, dt)
    _check_size(n, M * len(seeds), t_end, dt)
    ref, F = _forcing(reference, p, method, dt, n)
    X0 = np.concatenate([X for X, _, _ in states])
    positions, velocities = _integrate(p, X0, np.zeros_like(X0), F, dt, n, method, len(seeds))
    times = dt * np.arange(n + 1)
    goal = np.asarray(reference.position(duration), dtype=float).reshape(2)
    path = reference.points if isinstance(reference, PathReference) else ref
    safety = {"bounds": box, "path": path, "required_clearance": required_clearance}
    out = []
    for k, (X, _, seed) in enumerate(states):
        P = np.ascontiguousarray(positions[:, k * M : (k + 1) * M])
        V = np.ascontiguousarray(velocities[:, k * M : (k + 1) * M])
        limit = _default_bound(ref, X, C, r) if bound is None else bound
        metrics = _evaluate(P, ref, goal, times, C, r, p, limit, **safety)
        out.append(TrackingResult(times=times, positions=P, velocities=V, centre=P.mean(axis=1),
                                  reference=ref, metrics=metrics, method=method, dt=dt, params=p,
                                  seed=seed))  # fmt: skip
    return tuple(out)
