"""Tests of the exact shortest path with clearance (tangent visibility graph)."""

from __future__ import annotations

import time

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from planners.validation import InputError
from scenarios._optimum import polyline_clearance, scenario_optimum, shortest_path
from scenarios._scenario import list_scenarios, load_scenario

ARC_STEP = 0.02


def tangent_arc_length(start, goal, center, R):
    """Closed form around one disk: two tangents plus the arc, or the straight line if clear."""
    u, v = np.subtract(start, center), np.subtract(goal, center)
    d1, d2 = np.linalg.norm(u), np.linalg.norm(v)
    phi = np.arccos(np.clip(u @ v / (d1 * d2), -1.0, 1.0))  # angle start-centre-goal
    b1, b2 = np.arccos(R / d1), np.arccos(R / d2)  # half-angles of the caps seen from each end
    if phi <= b1 + b2:
        return float(np.linalg.norm(np.subtract(goal, start)))
    return float(np.sqrt(d1**2 - R**2) + np.sqrt(d2**2 - R**2) + R * (phi - b1 - b2))


def sampled_reference(start, goal, C, r, d_safe, lower=None, upper=None, n=96):
    """Slow independent reference: shortest feasible polyline through points sampled around
    every inflated circle (on a circumscribed n-gon, so its sides keep the clearance).

    Every path it finds is feasible, so its length is an upper bound of the optimum that
    tends to it as n grows.
    """
    C, r = np.asarray(C, float).reshape(-1, 2), np.asarray(r, float)
    R = r + d_safe
    th = 2 * np.pi * np.arange(n) / n
    rho = R / np.cos(np.pi / n) * (1 + 1e-9)
    ring = C[:, None, :] + rho[:, None, None] * np.stack([np.cos(th), np.sin(th)], axis=1)
    nodes = np.vstack([start, goal, ring.reshape(-1, 2)])
    ok = np.all(np.linalg.norm(nodes[:, None] - C, axis=-1) >= R, axis=1)
    if lower is not None:
        ok &= np.all((nodes >= lower) & (nodes <= upper), axis=1)
    if not ok[:2].all():
        return np.inf
    nodes = nodes[ok]
    i, j = np.triu_indices(len(nodes), k=1)
    segs = np.stack([nodes[i], nodes[j]], axis=1)
    free = polyline_clearance(segs, C, r) >= d_safe
    w = np.linalg.norm(nodes[j] - nodes[i], axis=1)
    graph = sp.csr_matrix((w[free], (i[free], j[free])), shape=(len(nodes),) * 2)
    return float(dijkstra(graph, directed=False, indices=0)[1])


def path_clearance_ok(res, C, r, d_safe):
    """The dense polyline's vertices keep d_safe; its chords within the arcs' sagitta."""
    C, r = np.asarray(C, float).reshape(-1, 2), np.asarray(r, float)
    if C.shape[0] == 0:
        return True
    vert = np.min(np.linalg.norm(res.points[:, None] - C, axis=-1) - r, axis=1)
    sagitta = np.max(r + d_safe) * ARC_STEP**2 / 8
    chords = polyline_clearance(res.points, C, r)
    return bool(np.all(vert >= d_safe - 1e-9) and chords >= d_safe - sagitta - 1e-9)


def polyline_length(points):
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


# ----------------------------------------------------------------------------- closed forms


def test_no_obstacles_is_straight_line():
    res = shortest_path([0.5, 0.5], [9.5, 3.0], np.empty((0, 2)), np.empty(0), 0.6)
    assert res.length == pytest.approx(np.hypot(9.0, 2.5), rel=1e-14)
    np.testing.assert_allclose(res.points, [[0.5, 0.5], [9.5, 3.0]])
    assert list(res.arc_of) == [-1]


def test_obstacle_off_the_line_is_straight_line():
    res = shortest_path([0, 0], [10, 0], [[5.0, 2.0], [3.0, -1.7]], [1.0, 0.5], 0.6)
    assert res.length == pytest.approx(10.0, rel=1e-14)


def test_obstacle_touching_the_line_is_allowed():
    # The line y = 0 is at distance exactly r + d_safe = 1.6 from the centre.
    res = shortest_path([0, 0], [10, 0], [[5.0, 1.6]], [1.0], 0.6)
    assert res.length == pytest.approx(10.0, rel=1e-14)


@pytest.mark.parametrize(("d", "R"), [(4.0, 2.1), (3.0, 2.9), (10.0, 0.5), (2.0, 2.0)])
def test_single_disk_centred_on_the_line(d, R):
    # Start and goal at distance d on opposite sides of the centre. The tangent from each end
    # touches at angle arccos(R/d) from that end's direction, so the arc spans pi - 2 arccos(R/d).
    expected = 2 * np.sqrt(d**2 - R**2) + R * (np.pi - 2 * np.arccos(R / d))
    res = shortest_path([-d, 0.0], [d, 0.0], [[0.0, 0.0]], [0.6 * R], 0.4 * R)
    assert res.length == pytest.approx(expected, rel=1e-12)
    assert list(res.arc_of) in ([-1, 0, -1], [0])  # [0]: start and goal on the circle


def test_single_disk_library_scenario():
    scn = load_scenario("single-disk")
    R = scn.radii[0] + scn.d_safe
    d = np.linalg.norm(scn.start - scn.centers[0])
    expected = 2 * np.sqrt(d**2 - R**2) + R * (np.pi - 2 * np.arccos(R / d))
    assert scenario_optimum(scn).length == pytest.approx(expected, rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    a1=st.floats(0, 2 * np.pi),
    a2=st.floats(0, 2 * np.pi),
    d1=st.floats(1.01, 8.0),
    d2=st.floats(1.01, 8.0),
    R=st.floats(0.1, 3.0),
)
def test_single_disk_any_position_matches_closed_form(a1, a2, d1, d2, R):
    center = np.array([0.3, -0.2])
    s = center + d1 * R * np.array([np.cos(a1), np.sin(a1)])
    g = center + d2 * R * np.array([np.cos(a2), np.sin(a2)])
    res = shortest_path(s, g, [center], [R / 2], R / 2)
    assert res.length == pytest.approx(tangent_arc_length(s, g, center, R), rel=1e-9, abs=1e-9)


def test_point_obstacles_inflate_to_d_safe():
    C = [[3.0, 3.2], [6.0, 6.5]]
    a = shortest_path([0.5, 0.5], [9.5, 9.5], C, [0.0, 0.0], 0.8)
    b = shortest_path([0.5, 0.5], [9.5, 9.5], C, [0.8, 0.8], 0.0)
    assert a.length == pytest.approx(b.length, rel=1e-14)
    assert a.length > np.hypot(9, 9)


def test_two_overlapping_disks_go_round_the_union():
    # Disks of radius R at (0, +-a), a < R: the union blocks the x axis. Going over the top
    # disk: tangents from (-x0, 0) and (x0, 0), at distance d, and the arc over the top, of
    # angle 2 pi - phi - 2 arccos(R/d) where phi = 2 atan(x0 / a) is the angle at the centre
    # between the two ends. The lower tangent points lie inside the other disk.
    a, R, x0 = 0.8, 1.5, 4.0
    d = np.hypot(x0, a)
    phi = 2 * np.arctan(x0 / a)
    expected = 2 * np.sqrt(d**2 - R**2) + R * (2 * np.pi - phi - 2 * np.arccos(R / d))
    res = shortest_path([-x0, 0], [x0, 0], [[0, a], [0, -a]], [R - 0.5, R - 0.5], 0.5)
    assert res.length == pytest.approx(expected, rel=1e-12)
    assert path_clearance_ok(res, [[0, a], [0, -a]], [R - 0.5, R - 0.5], 0.5)
    # Ignoring the lower disk would give the much shorter single-disk path.
    single = tangent_arc_length([-x0, 0], [x0, 0], [0, a], R)
    assert single < expected - 1.0


def test_disk_inside_another_changes_nothing():
    C, r = [[5.0, 5.0], [5.3, 4.9]], [2.0, 0.5]
    a = shortest_path([0, 5], [10, 5], C, r, 0.3)
    b = shortest_path([0, 5], [10, 5], C[:1], r[:1], 0.3)
    assert a.length == pytest.approx(b.length, rel=1e-14)


# ----------------------------------------------------------------------------- infeasible


def test_start_inside_inflated_disk_has_no_path():
    res = shortest_path([0.5, 0.5], [9, 9], [[1.0, 1.0]], [0.2], 0.6)
    assert res.length == np.inf and not res.feasible
    assert res.points.shape == (0, 2)


def test_enclosed_goal_has_no_path():
    # A ring of overlapping disks around the goal.
    th = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    C = np.array([5.0, 5.0]) + 3.0 * np.stack([np.cos(th), np.sin(th)], axis=1)
    res = shortest_path([0.5, 0.5], [5.0, 5.0], C, np.full(12, 0.5), 0.5)
    assert res.length == np.inf


def test_wall_to_the_map_edges_blocks_only_with_bounds():
    C = np.stack([np.full(6, 5.0), np.linspace(0.0, 10.0, 6)], axis=1)
    args = ([1.0, 5.0], [9.0, 5.0], C, np.full(6, 1.0), 0.3)
    assert shortest_path(*args, [0, 0], [10, 10]).length == np.inf
    free = shortest_path(*args)  # round the end of the wall, outside the map
    assert np.isfinite(free.length) and np.max(np.abs(free.points[:, 1] - 5)) > 5


def test_bounds_keep_the_path_in_the_box():
    # The inflated disk reaches below the map: going under it is shorter but leaves the box.
    r, lo, hi = [2.0], np.array([0.0, 0.0]), np.array([10.0, 10.0])
    C2 = [[5.0, 2.0]]
    free = shortest_path([0.5, 0.5], [9.5, 0.5], C2, r, 0.5)
    boxed = shortest_path([0.5, 0.5], [9.5, 0.5], C2, r, 0.5, lo, hi)
    assert boxed.length > free.length + 1.0
    assert np.all(boxed.points >= lo - 1e-9) and np.all(boxed.points <= hi + 1e-9)
    assert np.min(free.points[:, 1]) < 0
    ref = sampled_reference([0.5, 0.5], [9.5, 0.5], C2, r, 0.5, lo, hi)
    assert boxed.length <= ref + 1e-9 and ref <= boxed.length * (1 + 1e-3)


def test_start_outside_bounds_has_no_path():
    res = shortest_path([-1.0, 0.5], [9, 9], np.empty((0, 2)), [], 0.6, [0, 0], [10, 10])
    assert res.length == np.inf


# ----------------------------------------------------------------------------- properties


def random_scene(rng, n_disks, overlap=True):
    C = rng.uniform(2.0, 8.0, (n_disks, 2))
    r = rng.uniform(0.3, 1.6 if overlap else 0.8, n_disks) * rng.choice(
        [0.0, 1.0], n_disks, p=[0.2, 0.8]
    )
    s = rng.uniform(0.0, 2.0, 2)
    g = rng.uniform(8.0, 10.0, 2)
    return s, g, C, r


@pytest.mark.parametrize("bounded", [False, True])
def test_matches_sampled_reference_on_random_overlapping_scenes(bounded):
    rng = np.random.default_rng(12345 + bounded)
    lo, hi = (np.zeros(2), np.full(2, 10.0)) if bounded else (None, None)
    compared = 0
    for _ in range(25):
        s, g, C, r = random_scene(rng, int(rng.integers(2, 7)))
        d_safe = 0.3
        res = shortest_path(s, g, C, r, d_safe, lo, hi)
        ref = sampled_reference(s, g, C, r, d_safe, lo, hi)
        if not np.isfinite(res.length):
            assert ref == np.inf
            continue
        assert path_clearance_ok(res, C, r, d_safe)
        assert res.length <= ref + 1e-9  # never above a feasible path
        if np.isfinite(ref):  # inf: a gap too narrow for the circumscribed polygons
            compared += 1
            assert ref <= res.length * (1 + 1e-3)
    assert compared >= 15


def test_never_above_random_feasible_polylines():
    rng = np.random.default_rng(7)
    s, g = np.array([0.5, 0.5]), np.array([9.5, 9.5])
    C = np.array([[4.0, 4.5], [5.2, 5.5], [7.5, 6.0]])
    r = np.array([1.0, 0.8, 0.0])
    d_safe = 0.5
    res = shortest_path(s, g, C, r, d_safe)
    kept = 0
    for k in (1, 2, 3):
        # Broad random polylines, and near-optimal ones: the optimum's samples jittered.
        via = rng.uniform(0, 10, (4000, k, 2))
        idx = np.sort(rng.integers(1, len(res.points) - 1, (4000, k)), axis=1)
        near = res.points[idx] + rng.normal(0, 0.15, (4000, k, 2))
        for v in (via, near):
            ends_s = np.broadcast_to(s, (len(v), 1, 2))
            ends_g = np.broadcast_to(g, (len(v), 1, 2))
            lines = np.concatenate([ends_s, v, ends_g], axis=1)
            feasible = polyline_clearance(lines, C, r) >= d_safe
            lengths = np.sum(np.linalg.norm(np.diff(lines[feasible], axis=1), axis=-1), axis=1)
            kept += int(feasible.sum())
            assert np.all(lengths >= res.length - 1e-9)
    assert kept > 1000


@pytest.mark.parametrize("name", ["paper", "cluttered", "corridor"])
def test_optimal_polyline_is_feasible_and_has_the_length(name):
    scn = load_scenario(name)
    res = scenario_optimum(scn, arc_step=ARC_STEP)
    assert path_clearance_ok(res, scn.centers, scn.radii, scn.d_safe)
    np.testing.assert_array_equal(res.points[0], scn.start)
    np.testing.assert_array_equal(res.points[-1], scn.goal)
    # Chords are a little shorter than arcs: relative deficit at most arc_step^2 / 24.
    L = polyline_length(res.points)
    assert res.length * (1 - ARC_STEP**2 / 24) - 1e-9 <= L <= res.length + 1e-9
    # Exact length from the pieces: segments plus arcs (angle summed along the samples).
    assert len(res.arc_of) == len(res.waypoints) - 1
    fine = scenario_optimum(scn, arc_step=1e-4)
    assert polyline_length(fine.points) == pytest.approx(res.length, rel=1e-8)


def test_polyline_clearance_matches_slow_loop():
    rng = np.random.default_rng(3)
    P = rng.uniform(0, 10, (20, 5, 2))
    C = rng.uniform(0, 10, (4, 2))
    r = rng.uniform(0, 1, 4)
    got = polyline_clearance(P, C, r)
    for b in range(20):
        best = np.inf
        for k in range(4):
            for m in range(4):
                a, e = P[b, m], P[b, m + 1]
                ts = np.linspace(0, 1, 20001)
                dist = np.min(np.linalg.norm(a + ts[:, None] * (e - a) - C[k], axis=1))
                best = min(best, dist - r[k])
        # Sampling only overestimates the distance.
        assert best - 1e-5 <= got[b] <= best + 1e-12


# ----------------------------------------------------------------------------- library, speed


@pytest.mark.parametrize("name", ["paper", "single-disk", "corridor", "cluttered"])
def test_library_scenarios_are_solvable_and_the_straight_line_is_not(name):
    assert name in list_scenarios()
    scn = load_scenario(name)
    res = scenario_optimum(scn)
    assert res.feasible
    straight = polyline_clearance(np.stack([scn.start, scn.goal]), scn.centers, scn.radii)
    assert straight < scn.d_safe
    assert res.length > np.linalg.norm(scn.goal - scn.start)


def test_paper_scenario_is_seven_points_with_competing_routes():
    scn = load_scenario("paper")
    assert scn.n_obstacles == 7 and np.all(scn.radii == 0) and 0.6 <= scn.d_safe <= 1.0
    best = scenario_optimum(scn).length
    # Forcing the path through a point between obstacles 2 and 3 (another route: the
    # optimum passes beside obstacle 5) costs less than 2 %.
    via = np.array([4.75, 4.75])
    a = shortest_path(scn.start, via, scn.centers, scn.radii, scn.d_safe)
    b = shortest_path(via, scn.goal, scn.centers, scn.radii, scn.d_safe)
    assert best < a.length + b.length < 1.02 * best


def test_cluttered_is_fast():
    scn = load_scenario("cluttered")
    assert 15 <= scn.n_obstacles <= 25 and len(set(scn.radii.tolist())) > 5
    times = []
    for _ in range(3):  # CPU seconds: the bound holds with the other core busy
        t0 = time.process_time()
        scenario_optimum(scn)
        times.append(time.process_time() - t0)
    assert min(times) < 0.5


def test_bad_input_raises_input_error():
    with pytest.raises(InputError, match="start"):
        shortest_path([np.nan, 0], [1, 1], np.empty((0, 2)), [], 0.5)
    with pytest.raises(InputError, match="centers"):
        shortest_path([0, 0], [1, 1], [[1, 2, 3]], [1.0], 0.5)
    with pytest.raises(InputError, match="d_safe"):
        shortest_path([0, 0], [1, 1], [[1, 2]], [1.0], -0.5)
    with pytest.raises(InputError, match="lower"):
        shortest_path([0, 0], [1, 1], [[1, 2]], [1.0], 0.5, [0, 0], None)
