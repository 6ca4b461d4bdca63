"""Tests of the swarm tracking model, integrators and metrics (planners/tracking/)."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from planners.tracking import (
    MAX_TRAJECTORY_BYTES,
    PathReference,
    Reference,
    TrackingParams,
    _model,
    accelerations,
    equilibrium_spacing,
    formation_margin,
    interaction_forces,
    pd_control,
    simulate,
    spawn_disc,
    tracking_metrics,
)
from planners.tracking._integrate import make_rhs
from planners.validation import InputError

COORD = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)


def positions(max_robots: int = 8) -> st.SearchStrategy[np.ndarray]:
    return st.integers(1, max_robots).flatmap(lambda m: arrays(float, (m, 2), elements=COORD))


@dataclass(frozen=True)
class LineReference:
    """x_d(t) = p0 + u t for every t (no start or stop): smooth, analytic."""

    p0: np.ndarray
    u: np.ndarray
    duration: float = 10.0

    def position(self, t):
        return self.p0 + np.asarray(t, dtype=float)[..., None] * self.u

    def velocity(self, t):
        return np.broadcast_to(self.u, np.shape(t) + (2,)).copy()


def loop_accelerations(X, V, xd, vd, p: TrackingParams) -> np.ndarray:
    """The model written out with loops over robots and pairs, any g_a, g_r."""
    g_a = p.g_a or (lambda y: p.a)
    g_r = p.g_r or (lambda y: p.b_r * math.exp(-(y**2) / p.c))
    out = np.zeros_like(X)
    for i in range(len(X)):
        u = -p.k_p * (X[i] - xd) - p.k_d * (V[i] - vd) - p.b * V[i]
        for j in range(len(X)):
            if j != i:
                y = math.dist(X[i], X[j])
                u = u - (g_a(y) - g_r(y)) * (X[i] - X[j])
        out[i] = u / p.mass
    return out


CUSTOM = TrackingParams(g_a=lambda y: 0.5 + 0.1 * y, g_r=lambda y: 2.0 / (1.0 + y**2))


# --------------------------------------------------------------------------- kernels


@settings(max_examples=60, deadline=None)
@given(X=positions(10), custom=st.booleans())
def test_interaction_forces_sum_to_zero(X, custom):
    F = interaction_forces(X, CUSTOM if custom else None)
    assert F.shape == X.shape
    scale = 1.0 + np.abs(F).sum()
    np.testing.assert_allclose(F.sum(axis=0), 0.0, atol=1e-12 * scale)


@settings(max_examples=40, deadline=None)
@given(
    X=positions(6),
    data=st.data(),
    custom=st.booleans(),
)
def test_accelerations_match_loop(X, data, custom):
    p = CUSTOM if custom else TrackingParams(b=0.3, mass=2.0)
    V = data.draw(arrays(float, X.shape, elements=COORD))
    xd = data.draw(arrays(float, (2,), elements=COORD))
    vd = data.draw(arrays(float, (2,), elements=COORD))
    np.testing.assert_allclose(
        accelerations(X, V, xd, vd, p), loop_accelerations(X, V, xd, vd, p), atol=1e-12
    )


@settings(max_examples=40, deadline=None)
@given(X=positions(8), data=st.data(), custom=st.booleans())
def test_integrator_rhs_matches_public_kernel(X, data, custom):
    # The coordinate-major hot path computes the same derivative as accelerations().
    p = CUSTOM if custom else TrackingParams(b=0.5)
    V = data.draw(arrays(float, X.shape, elements=COORD))
    xd = data.draw(arrays(float, (2,), elements=COORD))
    vd = data.draw(arrays(float, (2,), elements=COORD))
    F = np.zeros((4, 1))
    F[2:, 0] = (p.k_p * xd + p.k_d * vd) / p.mass
    D = make_rhs(p)(np.concatenate([X.T, V.T]), F)
    np.testing.assert_allclose(D[:2].T, V, atol=0)
    np.testing.assert_allclose(D[2:].T, accelerations(X, V, xd, vd, p), atol=1e-12)


def test_interaction_forces_batched():
    X = np.random.default_rng(1).normal(size=(3, 5, 2))
    F = interaction_forces(X)
    for k in range(3):
        np.testing.assert_allclose(F[k], interaction_forces(X[k]), atol=1e-14)


@pytest.mark.parametrize(
    "params",
    [
        TrackingParams(),
        TrackingParams(g_a=lambda y: 1.0 / y, g_r=lambda y: 0.1 / y**2),  # singular at 0
        TrackingParams(g_r=lambda y: np.log(y)),  # -inf at 0
    ],
)
def test_coincident_robots_give_finite_forces(params):
    X = np.array([[1.0, 2.0], [1.0, 2.0], [1.0, 2.0], [0.5, 2.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        F = interaction_forces(X, params)
        free = replace(params, k_p=0.0, k_d=0.0)  # interaction only
        D = make_rhs(free)(np.concatenate([X.T, np.zeros((2, 4))]), np.zeros((4, 1)))
    assert np.all(np.isfinite(F)) and np.all(np.isfinite(D))
    # The coincident three feel each other not at all; only the fourth robot acts.
    np.testing.assert_allclose(F[0], F[1])
    np.testing.assert_allclose(F.sum(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(D[2:].T, F / params.mass, atol=1e-12)


def test_all_robots_at_one_point_feel_nothing():
    np.testing.assert_array_equal(interaction_forces(np.ones((5, 2))), 0.0)


def test_pd_control_closed_form():
    X = np.array([[1.0, 0.0], [0.0, 2.0]])
    V = np.array([[0.0, 1.0], [1.0, 1.0]])
    u = pd_control(X, V, np.array([1.0, 1.0]), np.array([1.0, 0.0]), k_p=2.0, k_d=3.0)
    np.testing.assert_allclose(u, [[0.0 + 3.0, 2.0 - 3.0], [2.0 - 0.0, -2.0 - 3.0]])


def test_equilibrium_spacing_closed_form():
    p = TrackingParams(a=2.0, b_r=20.0, c=0.5)
    assert equilibrium_spacing(p) == pytest.approx(math.sqrt(0.5 * math.log(10.0)))
    with pytest.raises(InputError):
        equilibrium_spacing(TrackingParams(a=2.0, b_r=1.0))
    with pytest.raises(InputError):
        equilibrium_spacing(CUSTOM)


# --------------------------------------------------------------------------- reference


def test_path_reference_constant_speed_by_arc_length():
    # An L: 3 along x, then 4 along y; length 7, at speed 2 it takes 3.5 s.
    ref = PathReference.from_points([[0, 0], [3, 0], [3, 0], [3, 4]], speed=2.0)
    assert isinstance(ref, Reference)
    assert ref.length == pytest.approx(7.0) and ref.duration == pytest.approx(3.5)
    assert len(ref.points) == 3  # the duplicate vertex is dropped
    t = np.array([[-1.0, 0.0, 0.5], [1.5, 2.0, 3.5], [10.0, 3.49, 1.0]])
    pos, vel = ref.position(t), ref.velocity(t)
    assert pos.shape == vel.shape == (3, 3, 2)
    expected = [[[0, 0], [0, 0], [1, 0]], [[3, 0], [3, 1], [3, 4]], [[3, 4], [3, 3.98], [2, 0]]]
    np.testing.assert_allclose(pos, expected, atol=1e-12)
    expected_v = [[[0, 0], [2, 0], [2, 0]], [[0, 2], [0, 2], [0, 0]], [[0, 0], [0, 2], [2, 0]]]
    np.testing.assert_allclose(vel, expected_v, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(t=st.floats(0.0, 0.999), turns=st.floats(0.2, 3.0))
def test_path_reference_on_dense_circle(t, turns):
    # A dense sampling of a circle arc of radius 2: position and speed close to exact.
    theta = np.linspace(0.0, 2 * np.pi * turns / 3, 4001)
    ref = PathReference.from_points(2 * np.stack([np.cos(theta), np.sin(theta)], 1), total_time=1)
    angle = theta[-1] * t
    np.testing.assert_allclose(
        ref.position(t), 2 * np.array([np.cos(angle), np.sin(angle)]), atol=1e-5
    )
    assert np.linalg.norm(ref.velocity(t)) == pytest.approx(ref.length, rel=1e-9)


def test_path_reference_single_point_holds():
    ref = PathReference.from_points([[1.0, 2.0], [1.0, 2.0]], total_time=3.0)
    assert ref.duration == 0.0
    np.testing.assert_array_equal(ref.position(np.array([-1.0, 0.0, 5.0])), [[1, 2]] * 3)
    np.testing.assert_array_equal(ref.velocity(2.0), [0.0, 0.0])


@pytest.mark.parametrize(
    "points, kwargs",
    [
        (np.zeros((3, 3)), {"speed": 1.0}),
        (np.zeros((0, 2)), {"speed": 1.0}),
        ([[0, 0], [np.nan, 1]], {"speed": 1.0}),
        ([[0, 0], [1, 1]], {}),
        ([[0, 0], [1, 1]], {"speed": 1.0, "total_time": 1.0}),
        ([[0, 0], [1, 1]], {"speed": -1.0}),
        ([[0, 0], [1, 1]], {"total_time": 0.0}),
    ],
)
def test_path_reference_rejects_bad_input(points, kwargs):
    with pytest.raises(InputError, match="PathReference"):
        PathReference.from_points(points, **kwargs)


# --------------------------------------------------------------------------- dynamics


def centre_closed_form(ref: LineReference, p: TrackingParams, c0, w0, times) -> np.ndarray:
    """Centre of m x'' + (k_d + b) x' + k_p x = k_p x_d + k_d x_d', x_d = p0 + u t, by expm.

    Per coordinate the state (x, v, t, 1) is linear and autonomous, so
    z(t) = expm(A t) z(0) is exact.
    """
    out = np.empty((len(times), 2))
    for k in range(2):
        A = np.zeros((4, 4))
        A[0, 1] = 1.0
        A[1] = [-p.k_p, -(p.k_d + p.b), p.k_p * ref.u[k], p.k_p * ref.p0[k] + p.k_d * ref.u[k]]
        A[1] /= p.mass
        A[2, 3] = 1.0
        z0 = np.array([c0[k], w0[k], 0.0, 1.0])
        out[:, k] = [(scipy.linalg.expm(A * t) @ z0)[0] for t in times]
    return out


@pytest.mark.parametrize("b", [0.0, 0.7])
def test_centre_follows_closed_form_rk4(b):
    rng = np.random.default_rng(3)
    ref = LineReference(p0=np.array([1.0, -2.0]), u=np.array([0.8, 0.3]))
    p = TrackingParams(b=b, mass=1.5)
    x0 = rng.normal(scale=0.5, size=(7, 2)) + [3.0, 1.0]  # start off the line
    v0 = rng.normal(size=(7, 2))
    res = simulate(ref, x0=x0, v0=v0, params=p, t_end=6.0)
    sel = np.arange(0, len(res.times), 25)
    exact = centre_closed_form(ref, p, x0.mean(0), v0.mean(0), res.times[sel])
    np.testing.assert_allclose(res.centre[sel], exact, atol=1e-6, rtol=0)
    np.testing.assert_allclose(res.reference, ref.position(res.times), atol=1e-12)


def test_centre_follows_closed_form_euler_roughly():
    # Semi-implicit Euler is only first order, but the centre still obeys the linear ODE.
    ref = LineReference(p0=np.zeros(2), u=np.array([1.0, 0.0]))
    x0 = spawn_disc(6, 0.3, np.random.default_rng(0)) + [0.0, 1.0]
    res = simulate(ref, x0=x0, method="euler", t_end=4.0, dt=0.005)
    exact = centre_closed_form(ref, TrackingParams(), x0.mean(0), np.zeros(2), res.times[-1:])
    np.testing.assert_allclose(res.centre[-1], exact[0], atol=5e-3)


def test_two_robots_settle_at_equilibrium_spacing():
    p = TrackingParams(k_p=0.0, k_d=0.0, b=2.0)
    hold = PathReference.from_points([[0.0, 0.0]], speed=1.0)
    x0 = np.array([[0.1, 0.2], [0.25, 0.3]])
    res = simulate(hold, x0=x0, params=p, t_end=25.0)
    gap = np.linalg.norm(res.positions[-1, 0] - res.positions[-1, 1])
    assert gap == pytest.approx(math.sqrt(p.c * math.log(p.b_r / p.a)), abs=1e-6)
    np.testing.assert_allclose(
        res.centre, np.broadcast_to(x0.mean(0), res.centre.shape), atol=1e-12
    )
    np.testing.assert_allclose(res.velocities[-1], 0.0, atol=1e-6)


SOFT = TrackingParams(k_p=4.0, k_d=4.0, a=1.0, b_r=5.0, c=0.2, b=0.2)


def final_state(method: str, dt: float) -> np.ndarray:
    ref = LineReference(p0=np.zeros(2), u=np.array([1.0, 0.5]))
    x0 = np.array([[0.3, 0.0], [0.0, 0.4], [-0.2, -0.1], [0.5, 0.5]])
    v0 = np.array([[0.0, 1.0], [-1.0, 0.0], [0.5, 0.5], [0.0, 0.0]])
    res = simulate(ref, x0=x0, v0=v0, dt=dt, method=method, params=SOFT, t_end=2.0)
    assert res.times[-1] == pytest.approx(2.0)
    return np.concatenate([res.positions[-1], res.velocities[-1]])


@pytest.mark.parametrize(
    "method, order, dts", [("euler", 1, (0.02, 0.01, 0.005)), ("rk4", 4, (0.1, 0.05, 0.025))]
)
def test_observed_order_of_convergence(method, order, dts):
    fine = final_state("rk4", 0.00125)
    errors = [np.abs(final_state(method, dt) - fine).max() for dt in dts]
    observed = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(observed, order, atol=0.15)


def test_one_step_matches_hand_written_integrators():
    ref = LineReference(p0=np.array([0.5, 0.0]), u=np.array([1.0, -1.0]))
    rng = np.random.default_rng(5)
    x0, v0, dt, p = rng.normal(size=(5, 2)), rng.normal(size=(5, 2)), 0.05, TrackingParams(b=0.4)

    def f(t, X, V):
        return V, accelerations(X, V, ref.position(t), ref.velocity(t), p)

    k1 = f(0.0, x0, v0)
    k2 = f(dt / 2, x0 + dt / 2 * k1[0], v0 + dt / 2 * k1[1])
    k3 = f(dt / 2, x0 + dt / 2 * k2[0], v0 + dt / 2 * k2[1])
    k4 = f(dt, x0 + dt * k3[0], v0 + dt * k3[1])
    x1 = x0 + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
    v1 = v0 + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    res = simulate(ref, x0=x0, v0=v0, dt=dt, params=p, t_end=dt)
    np.testing.assert_allclose(res.positions[1], x1, atol=1e-13)
    np.testing.assert_allclose(res.velocities[1], v1, atol=1e-13)

    ve = v0 + dt * k1[1]
    res = simulate(ref, x0=x0, v0=v0, dt=dt, params=p, t_end=dt, method="euler")
    np.testing.assert_allclose(res.velocities[1], ve, atol=1e-13)
    np.testing.assert_allclose(res.positions[1], x0 + dt * ve, atol=1e-13)


# --------------------------------------------------------------------------- runs, metrics


def test_same_seed_same_result():
    ref = PathReference.from_points([[0.0, 0.0], [4.0, 1.0], [6.0, 0.0]], speed=1.5)
    a = simulate(ref, robots=8, rng=11, t_end=3.0)
    b = simulate(ref, robots=8, rng=np.random.default_rng(11), t_end=3.0)
    c = simulate(ref, robots=8, rng=12, t_end=3.0)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.velocities, b.velocities)
    assert a.metrics == b.metrics
    assert a.seed == 11 and b.seed is None
    assert not np.array_equal(a.positions, c.positions)


@settings(max_examples=30, deadline=None)
@given(robots=st.integers(1, 40), radius=st.floats(0.05, 2.0), seed=st.integers(0, 2**32 - 1))
def test_spawn_disc_is_spread_over_the_disc(robots, radius, seed):
    X = spawn_disc(robots, radius, np.random.default_rng(seed))
    assert X.shape == (robots, 2)
    assert np.hypot(*X.T).max() <= radius * (1 + 0.25 / math.sqrt(robots)) + 1e-12
    if robots > 1:
        d = np.hypot(*(X[:, None] - X[None]).transpose(2, 0, 1))
        d[np.diag_indices(robots)] = np.inf
        assert d.min() > 0.6 * radius / math.sqrt(robots)


def test_default_swarm_tracks_a_path_safely():
    # An S-shaped path through a corridor of obstacles kept about 1.0 away from it.
    s = np.linspace(0.0, 1.0, 3000)
    path = np.stack([10 * s, 2 * np.sin(2 * np.pi * s)], axis=1)
    centers = np.array([[2.5, 3.6], [2.5, 0.4], [7.5, -3.6], [7.5, -0.4], [5.0, 1.5]])
    radii = np.array([0.6, 0.6, 0.6, 0.6, 0.5])
    ref = PathReference.from_points(path, speed=1.0)
    for robots in (6, 10):
        res = simulate(ref, robots=robots, rng=2, centers=centers, radii=radii)
        m = res.metrics
        assert m.collision_free and m.robots_separated and m.reached_goal
        assert m.min_pair_distance > 0.1
        assert m.max_swarm_radius < 0.4
        assert m.centre_max_error < 0.25
        assert m.goal_time <= ref.duration + 1.0
        assert m.final_goal_error < 0.01
    row = res.to_row()
    assert row["robots"] == 10 and row["method"] == "rk4" and row["k_p"] == 9.0
    assert all(np.isscalar(v) or v is None for v in row.values())
    custom = simulate(ref, robots=3, rng=0, params=CUSTOM, t_end=0.1).to_row()
    assert custom["interaction"] == "custom" and "g_a" not in custom


def test_metrics_against_brute_force():
    rng = np.random.default_rng(8)
    N, M = 30, 4
    P = rng.normal(size=(N, M, 2))
    R = rng.normal(size=(N, 2))
    times = 0.1 * np.arange(N)
    centers, radii = rng.normal(size=(3, 2)), np.array([0.1, 0.2, 0.3])
    goal = P.mean(1)[17] + [0.05, 0.0]
    m = tracking_metrics(P, R, goal, times=times, centers=centers, radii=radii, goal_tol=0.06)
    centre = P.mean(1)
    err = [math.dist(centre[n], R[n]) for n in range(N)]
    assert m.centre_rms_error == pytest.approx(math.sqrt(np.mean(np.square(err))))
    assert m.centre_max_error == pytest.approx(max(err))
    pairs = [math.dist(P[n, i], P[n, j]) for n in range(N) for i in range(M) for j in range(i)]
    assert m.min_pair_distance == pytest.approx(min(pairs))
    clear = [
        math.dist(P[n, i], c) - r
        for n in range(N)
        for i in range(M)
        for c, r in zip(centers, radii, strict=True)
    ]
    assert m.min_clearance == pytest.approx(min(clear))
    assert m.collision_free == (min(clear) > 0)
    radius = [math.dist(P[n, i], centre[n]) for n in range(N) for i in range(M)]
    assert m.max_swarm_radius == pytest.approx(max(radius))
    assert m.final_swarm_radius == pytest.approx(max(radius[-M:]))
    # Point robots (radius 0): today's rule, centres more than min_separation apart.
    assert m.robots_separated == (min(pairs) > 0.05)
    first = next(n for n in range(N) if math.dist(centre[n], goal) <= 0.06)
    assert m.goal_time == pytest.approx(times[first])


def test_failing_run_says_so():
    ref = PathReference.from_points([[0.0, 0.0], [5.0, 0.0]], speed=1.0)
    # An obstacle on the path, a separation nobody meets, and too little time to arrive.
    p = TrackingParams(min_separation=5.0)
    res = simulate(ref, robots=6, rng=0, params=p, t_end=2.0, centers=[[1.0, 0.0]], radii=0.3)
    m = res.metrics
    assert not m.collision_free and m.min_clearance < 0
    assert not m.robots_separated
    assert not m.reached_goal and m.goal_time == math.inf
    one = simulate(ref, robots=1, rng=0, t_end=1.0)
    assert one.metrics.min_pair_distance == math.inf and one.metrics.robots_separated
    assert one.metrics.min_clearance == math.inf and one.metrics.collision_free


def test_default_t_end_and_grid():
    ref = PathReference.from_points([[0.0, 0.0], [1.0, 0.0]], total_time=1.3)
    res = simulate(ref, robots=2, rng=0, params=TrackingParams(settle_time=0.7))
    assert len(res.times) == 101 and res.times[-1] == pytest.approx(2.0)
    res = simulate(ref, robots=2, rng=0, t_end=0.05)
    assert res.times[-1] == pytest.approx(0.06)  # first multiple of dt not before t_end


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"dt": 0.0}, "dt"),
        ({"method": "rk2"}, "method"),
        ({"t_end": -1.0}, "t_end"),
        ({"robots": 0}, "robots"),
        ({"x0": np.zeros((3, 3))}, "x0"),
        ({"x0": np.zeros((3, 2)), "robots": 4}, "robots"),
        ({"x0": np.zeros((3, 2)), "v0": np.zeros((2, 2))}, "v0"),
        ({"centers": [[0.0, 0.0]]}, "obstacles"),
        ({"centers": [[0.0, 0.0]], "radii": [1.0, 2.0]}, "radii"),
        ({"centers": [[0.0, 0.0]], "radii": -1.0}, "radii"),
    ],
)
def test_simulate_rejects_bad_input(kwargs, match):
    ref = PathReference.from_points([[0.0, 0.0], [1.0, 0.0]], speed=1.0)
    with pytest.raises(InputError, match=match):
        simulate(ref, rng=0, **kwargs)


def test_simulate_rejects_bad_reference_shape():
    @dataclass(frozen=True)
    class Flat:
        duration: float = 1.0

        def position(self, t):
            return np.zeros(np.shape(t))

        def velocity(self, t):
            return np.zeros(np.shape(t) + (2,))

    with pytest.raises(InputError, match="reference.position"):
        simulate(Flat(), rng=0)


@pytest.mark.parametrize(
    "field, value", [("mass", 0.0), ("c", -1.0), ("k_p", -1.0), ("b", math.nan)]
)
def test_params_reject_bad_values(field, value):
    with pytest.raises(InputError, match=field):
        TrackingParams(**{field: value})


def test_diverging_run_raises():
    # A step beyond the stability limit is refused before the flight
    # (tests/planners/test_tracking_stability.py has the flights that diverge anyway).
    ref = PathReference.from_points([[0.0, 0.0], [1.0, 0.0]], speed=1.0)
    with pytest.raises(InputError, match="stability limit"):
        simulate(ref, rng=0, dt=0.5, params=TrackingParams(k_p=4000.0), t_end=50.0)


def test_default_gains_keep_robots_safe_on_every_shipped_scenario():
    """The documented promise: on every shipped scenario with a refined path, six robots
    tracking it with the default parameters keep apart and stay out of the obstacles."""
    from analysis.harness import track
    from planners import make_solver
    from scenarios import SplinePathProblem, list_scenarios, load_scenario

    solver = make_solver("vpso+ipopt")
    for name in list_scenarios():
        problem = SplinePathProblem(load_scenario(name))
        res = solver.solve(problem, rng=0)
        path = problem.for_path(res.x)  # 10 splines where the polish needed them (corridor)
        if not path.metrics(res.x)["feasible"]:
            continue
        _, tr = track(path, res.x, robots=6, seed=0)
        assert tr.metrics.collision_free and tr.metrics.robots_separated, (name, tr.metrics)
        assert tr.metrics.reached_goal


# --------------------------------------------------------------------------- robot bodies


def two_samples(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A two-sample trajectory holding the positions ``X``: (positions, reference, times)."""
    P = np.stack([X, X])
    return P, P.mean(axis=1), np.array([0.0, 0.1])


def test_robot_radius_counts_in_the_obstacle_clearance():
    # Centres 0.1 from the surface of an obstacle of radius 1 at the origin.
    P, R, times = two_samples(np.array([[1.1, 0.0], [0.0, 1.6], [-2.0, 0.0]]))
    kw = {"times": times, "centers": [[0.0, 0.0]], "radii": 1.0}
    point = tracking_metrics(P, R, R[-1], **kw)
    assert point.min_clearance == pytest.approx(0.1) and point.collision_free
    body = tracking_metrics(P, R, R[-1], robot_radius=0.2, **kw)
    assert body.min_clearance == pytest.approx(0.1 - 0.2) and not body.collision_free
    assert tracking_metrics(P, R, R[-1], robot_radius=0.09, **kw).collision_free
    assert tracking_metrics(P, R, R[-1], robot_radius=0.2, times=times).collision_free
    with pytest.raises(InputError, match="robot_radius"):
        tracking_metrics(P, R, R[-1], robot_radius=-0.1, **kw)


def test_robot_radius_counts_in_the_separation():
    # Two robots 0.5 apart, min_separation 0.05: the bodies' gap must exceed it.
    P, R, times = two_samples(np.array([[0.0, 0.0], [0.5, 0.0]]))
    for radius, separated in ((0.0, True), (0.2, True), (0.23, False), (0.25, False)):
        m = tracking_metrics(P, R, R[-1], times=times, robot_radius=radius)
        assert m.min_pair_distance == 0.5  # between centres, whatever the radius
        assert m.robots_separated is separated, radius


def test_robot_radius_changes_the_verdicts_not_the_dynamics():
    ref = PathReference.from_points([[0.0, 0.0], [5.0, 0.0]], speed=1.0)
    obstacle = {"centers": [[2.5, 1.0]], "radii": 0.4}
    point = simulate(ref, robots=6, rng=0, **obstacle)
    assert point.metrics.collision_free and point.metrics.robots_separated
    m = point.metrics
    below = 0.99 * min(m.min_clearance, (m.min_pair_distance - 0.05) / 2)
    fits = simulate(ref, robots=6, rng=0, params=TrackingParams(robot_radius=below), **obstacle)
    assert fits.metrics.collision_free and fits.metrics.robots_separated
    radius = 1.01 * max(m.min_clearance, m.min_pair_distance / 2)
    body = simulate(ref, robots=6, rng=0, params=TrackingParams(robot_radius=radius), **obstacle)
    np.testing.assert_array_equal(body.positions, point.positions)
    assert body.metrics.min_clearance == pytest.approx(m.min_clearance - radius)
    assert body.metrics.min_pair_distance == m.min_pair_distance
    assert not body.metrics.collision_free and not body.metrics.robots_separated
    assert body.to_row()["robot_radius"] == radius and point.to_row()["robot_radius"] == 0.0


def test_formation_margin_of_a_pair_in_closed_form():
    # Two robots pulled to the reference settle where k_p y / 2 = (b_r e^{-y^2/c} - a) y.
    p = TrackingParams()
    y = math.sqrt(p.c * math.log(p.b_r / (p.a + p.k_p / 2)))
    assert formation_margin(p, 2) == pytest.approx(y / 2, rel=1e-9)
    # Free robots (no tracking force) settle at the equilibrium spacing.
    free = TrackingParams(k_p=0.0, k_d=0.0, b=2.0, robot_radius=0.05)
    assert formation_margin(free, 2) == pytest.approx(equilibrium_spacing(free) / 2 + 0.05)
    assert formation_margin(TrackingParams(robot_radius=0.3), 1) == 0.3


def test_formation_margin_is_the_steady_radius_of_a_tracking_run():
    s = np.linspace(0.0, 1.0, 3000)
    ref = PathReference.from_points(np.stack([10 * s, 2 * np.sin(2 * np.pi * s)], 1), speed=1)
    for robots in (6, 10):
        p = TrackingParams(robot_radius=0.04)
        res = simulate(ref, robots=robots, rng=2, params=p)
        m = res.metrics
        steady = formation_margin(p, robots, rng=2, min_time=res.times[-1]) - 0.04
        assert steady == pytest.approx(m.final_swarm_radius, rel=1e-3)
        assert formation_margin(p, robots, rng=2) - 0.04 == pytest.approx(steady, rel=1e-2)
        assert m.final_swarm_radius < m.max_swarm_radius  # the start transient is wider


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"robots": 0}, "robots"),
        ({"robots": 2.5}, "robots"),
        ({"dt": 0.0}, "dt"),
        ({"min_time": -1.0}, "min_time"),
        ({"min_time": 5.0, "max_time": 1.0}, "max_time"),
    ],
)
def test_formation_margin_rejects_bad_input(kwargs, match):
    with pytest.raises(InputError, match=match):
        formation_margin(**kwargs)


def test_formation_margin_says_when_it_does_not_settle():
    with pytest.raises(InputError, match="did not settle"):
        # Repulsion only, no damping: the robots drift apart for ever.
        formation_margin(TrackingParams(k_p=0.0, k_d=0.0, a=0.0), 6, max_time=30.0, min_time=5.0)


# --------------------------------------------------------------------------- memory


def test_trajectory_too_large_for_memory_is_refused_up_front():
    ref = PathReference.from_points([[0.0, 0.0], [1.0, 0.0]], speed=1.0)
    with pytest.raises(InputError, match="GiB limit; use fewer robots") as err:
        simulate(ref, robots=2000, rng=0, dt=0.02, t_end=0.02 * 1_000_000)
    assert "\n" not in str(err.value)
    # The smallest refused run: one sample more than fits (2000 x 32 bytes a sample).
    samples = MAX_TRAJECTORY_BYTES // (2000 * 32) + 1
    with pytest.raises(InputError, match=f"{samples} samples x 2000 robots"):
        simulate(ref, robots=2000, rng=0, dt=0.02, t_end=0.02 * (samples - 1))


@pytest.mark.parametrize("params", [TrackingParams(b=0.3), CUSTOM])
def test_chunked_forces_equal_unchunked(params):
    rng = np.random.default_rng(4)
    X = rng.normal(scale=0.5, size=(53, 2))
    whole = interaction_forces(X, params, chunk=53)
    np.testing.assert_array_equal(whole, interaction_forces(X, params))  # one block
    for chunk in (1, 7, 52):
        np.testing.assert_allclose(interaction_forces(X, params, chunk=chunk), whole, atol=1e-12)
    batch = rng.normal(size=(3, 20, 2))
    np.testing.assert_allclose(
        interaction_forces(batch, params, chunk=6), interaction_forces(batch, params), atol=1e-12
    )
    S = np.concatenate([X.T, rng.normal(size=(2, 53))])
    F = rng.normal(size=(4, 1))
    D = make_rhs(params)(S, F)
    for chunk in (1, 7, 52):
        np.testing.assert_allclose(make_rhs(params, chunk)(S, F), D, atol=1e-12)
    with pytest.raises(InputError, match="chunk"):
        interaction_forces(X, params, chunk=0)


def test_runs_in_small_blocks_match_runs_in_one_block(monkeypatch):
    ref = PathReference.from_points([[0.0, 0.0], [3.0, 1.0]], speed=1.0)
    kw = {"robots": 30, "rng": 1, "t_end": 1.0, "centers": [[1.0, 1.0]], "radii": 0.3}
    whole = simulate(ref, **kw)
    # 12 floats x 8 bytes x 30 x 4 pairs: blocks of 4 robots, 2 samples in the metrics.
    monkeypatch.setattr(_model, "PAIR_BLOCK_BYTES", 96 * 30 * 4)
    assert _model.block_rows(30) == 4
    blocks = simulate(ref, **kw)
    np.testing.assert_allclose(blocks.positions, whole.positions, atol=1e-12)
    np.testing.assert_allclose(blocks.velocities, whole.velocities, atol=1e-12)
    same = tracking_metrics(
        whole.positions,
        whole.reference,
        ref.position(ref.duration),
        times=whole.times,
        centers=kw["centers"],
        radii=kw["radii"],
        error_bound=whole.metrics.error_bound,
        path=ref.points,
    )
    assert same == whole.metrics  # minima and maxima do not depend on the blocks


def test_pairwise_temporaries_stay_bounded():
    import tracemalloc

    X = np.random.default_rng(0).normal(size=(2000, 2))
    ref = PathReference.from_points([[0.0, 0.0], [1.0, 0.0]], speed=1.0)
    tracemalloc.start()
    try:
        interaction_forces(X)
        simulate(ref, robots=2000, rng=0, t_end=0.04, centers=[[3.0, 0.0]], radii=0.5)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 200 * 2**20  # one (M, M, 2) array alone would take 64 MB, four 256 MB
