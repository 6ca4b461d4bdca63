"""Safety of a flight at d_safe: the body excursion from the centre path (closed forms and
a slow reference), the map edges, the spawn fitted inside the map, and ``safe``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planners.tracking import (
    EXCURSION_STEP,
    PathReference,
    TrackingParams,
    fit_spawn,
    path_distance,
    simulate,
    simulate_layouts,
    spawn_disc,
    tracking_metrics,
)


def _metrics(P: np.ndarray, path: np.ndarray, **kw):
    N = len(P)
    return tracking_metrics(
        P, P.mean(axis=1), P[-1].mean(axis=0), times=0.1 * np.arange(N), path=path, **kw
    )


def test_excursion_of_robots_displaced_from_a_straight_path_is_exact():
    # A straight path along y = 0; three robots at known offsets across it, moving along.
    path = np.array([[0.0, 0.0], [10.0, 0.0]])
    x = np.linspace(1.0, 9.0, 7)
    offsets = np.array([0.3, -0.2, 0.05])
    P = np.stack([np.stack([x, np.full_like(x, o)], axis=1) for o in offsets], axis=1)
    P[4, 0, 1] = 0.4137  # the largest excursion, at sample 4 (t = 0.4)
    m = _metrics(P, path, robot_radius=0.05)
    assert m.max_excursion == pytest.approx(0.4137 + 0.05, abs=1e-12)
    assert m.excursion_time == pytest.approx(0.4)
    assert m.centre_path_error == pytest.approx((0.4137 - 0.2 + 0.05) / 3, abs=1e-12)
    # Beyond the path's end the distance is to the end point (an overshoot at the goal).
    P[6, 2] = [10.3, 0.4]
    assert _metrics(P, path).max_excursion == pytest.approx(0.5, abs=1e-12)


def test_excursion_bounds_the_body_clearance_from_the_path_clearance():
    # The triangle inequality the planning margin rests on: c_body >= c_path - excursion.
    rng = np.random.default_rng(3)
    path = np.array([[0.0, 0.0], [4.0, 0.0]])
    P = np.stack([np.linspace(0, 4, 50), np.zeros(50)], axis=1)[:, None] + rng.normal(
        0, 0.2, (50, 6, 2)
    )
    centers, radii = np.array([[2.0, 1.5]]), np.array([0.5])
    m = _metrics(P, path, centers=centers, radii=radii, robot_radius=0.05)
    path_clearance = 1.5 - 0.5  # the segment's distance to the disk
    assert m.min_clearance >= path_clearance - m.max_excursion - 1e-12


def _slow_distance(Q: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Exact distance of each point to the polyline, segment by segment."""
    best = np.full(len(Q), np.inf)
    for a, b in zip(V[:-1], V[1:], strict=True):
        ab = b - a
        for i, q in enumerate(Q):
            t = np.clip(np.dot(q - a, ab) / np.dot(ab, ab), 0.0, 1.0)
            best[i] = min(best[i], float(np.hypot(*(q - a - t * ab))))
    return best


def test_path_distance_matches_a_slow_reference_within_its_stated_bound():
    rng = np.random.default_rng(0)
    V = np.cumsum(rng.normal(0, 0.3, (30, 2)), axis=0)
    Q = V[rng.integers(0, 30, 200)] + rng.normal(0, 0.4, (200, 2))
    exact = _slow_distance(Q, V)
    fast = path_distance(Q, V)
    bound = np.sqrt(exact**2 + EXCURSION_STEP**2 / 4) - exact
    assert np.all(fast >= exact - 1e-12) and np.all(fast <= exact + bound + 1e-12)


def test_map_edge_check_on_a_body_placed_outside():
    path = np.array([[0.0, 0.0], [10.0, 10.0]])
    P = np.array([[[0.5, 0.5], [2.0, 2.0]], [[3.0, 3.0], [-0.01, 4.0]]])  # robot 1 outside
    bounds = (np.zeros(2), np.full(2, 10.0))
    m = _metrics(P, path, bounds=bounds, robot_radius=0.05, min_separation=0.0)
    assert m.min_map_clearance == pytest.approx(-0.06, abs=1e-12)
    assert m.robots_separated and not m.safe  # only the map edge fails it
    P[1, 1, 0] = 0.06  # the body touches nothing: 0.01 inside
    m = _metrics(P, path, bounds=bounds, robot_radius=0.05, min_separation=0.0)
    assert m.min_map_clearance == pytest.approx(0.01, abs=1e-12) and m.safe


def test_safe_needs_the_required_clearance():
    path = np.array([[0.0, 0.0], [4.0, 0.0]])
    P = np.array([[[1.0, 0.0], [1.0, 0.4]], [[2.0, 0.0], [2.0, 0.4]]])
    kw = {"centers": [[2.0, -1.0]], "radii": 0.5, "min_separation": 0.0}
    assert _metrics(P, path, **kw).min_clearance == pytest.approx(0.5)
    assert _metrics(P, path, required_clearance=0.5, **kw).safe
    assert not _metrics(P, path, required_clearance=0.5 + 1e-9, **kw).safe


def test_spawn_is_fitted_inside_the_map():
    # The start 0.5 from two edges and a spawn disc of 0.5: unfitted, bodies leave the map.
    start, body = np.array([0.5, 0.5]), 0.05
    p = TrackingParams(robot_radius=body, spawn_radius=0.5)
    offsets = spawn_disc(6, 0.5, np.random.default_rng(0))
    assert (start + offsets - body).min() < 0  # the former defect
    X = fit_spawn(start, offsets, np.zeros(2), np.full(2, 10.0), body)
    assert (X - body).min() >= 0 and (X - body).min() < 1e-6  # shrunk just enough
    np.testing.assert_allclose((X - start) / offsets, (X - start)[0, 0] / offsets[0, 0])
    ref = PathReference.from_points([[0.5, 0.5], [9.5, 9.5]], speed=1.0)
    run = simulate(ref, rng=0, params=p, t_end=1.0, bounds=([0, 0], [10, 10]))
    assert run.metrics.min_map_clearance >= 0
    np.testing.assert_allclose(run.positions[0], X)
    with pytest.raises(Exception, match="bounds"):
        simulate(ref, rng=0, params=p, t_end=1.0, bounds=([0, 0], [0, 10]))


def test_simulated_excursion_of_a_still_formation_is_its_radius():
    # A reference that holds still (a zero-length path): the excursion is the largest
    # distance of a body from that point over the flight, start included.
    ref = PathReference.from_points([[5.0, 5.0], [5.0 + 1e-9, 5.0]], speed=1.0)
    run = simulate(ref, rng=1, t_end=2.0, params=TrackingParams(robot_radius=0.05))
    d = np.hypot(*(run.positions - [5.0, 5.0]).transpose(2, 0, 1))
    assert run.metrics.max_excursion == pytest.approx(d.max() + 0.05, abs=1e-8)
    assert math.isfinite(run.metrics.excursion_time)


@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_layouts_flown_together_match_each_flown_alone(method):
    ref = PathReference.from_points([[0.5, 0.5], [4.0, 1.0], [5.0, 4.0]], speed=1.0)
    kw = {"t_end": 3.0, "method": method, "params": TrackingParams(robot_radius=0.05),
          "centers": [[3.0, 2.0]], "radii": 0.4, "bounds": ([0, 0], [10, 10]),
          "required_clearance": 0.1}  # fmt: skip
    seeds = [0, 7, 123]
    together = simulate_layouts(ref, seeds, **kw)
    for seed, run in zip(seeds, together, strict=True):
        alone = simulate(ref, rng=seed, **kw)
        assert run.seed == seed
        np.testing.assert_allclose(run.positions, alone.positions, rtol=0, atol=1e-12)
        np.testing.assert_allclose(run.velocities, alone.velocities, rtol=0, atol=1e-12)
        for name, value in vars(alone.metrics).items():
            assert getattr(run.metrics, name) == pytest.approx(value, abs=1e-12), name
