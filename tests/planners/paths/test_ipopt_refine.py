"""More segments: the exact split, the adaptive polish never worse, nonsense refused."""

from __future__ import annotations

import numpy as np
import pytest

from planners.paths import polish_path, refine_polish
from planners.validation import InputError
from scenarios import SplinePathProblem, evaluate, load_scenario, segment_coefficients


@pytest.fixture(scope="module")
def paper():
    return SplinePathProblem(load_scenario("paper"))


def test_segments_set_the_splines_of_the_problem(paper):
    fine = SplinePathProblem(load_scenario("paper"), segments=8)
    assert fine.n_splines == fine.scenario.n_splines == 8 and fine.dim == 32
    assert SplinePathProblem(load_scenario("paper"), segments=5).scenario == paper.scenario
    for bad in (0, 51, 2.5, "ten", True):
        with pytest.raises(InputError) as err:
            SplinePathProblem(load_scenario("paper"), segments=bad)
        assert "\n" not in str(err.value) and "segments" in str(err.value)


@pytest.mark.parametrize("k", [2, 3])
def test_the_split_is_the_same_curve(paper, k):
    """Piece j of segment i, at u, is segment i at (j + u) / k: points and (scaled)
    derivatives agree to 1e-12 at random parameters; the length and the clearance too."""
    rng = np.random.default_rng(7)
    x = paper.lower + rng.random(paper.dim) * (paper.upper - paper.lower)
    fine, y = paper.split(x, k)
    assert fine.n_splines == k * paper.n_splines and y.shape == (fine.dim,)
    u = rng.random(9)
    K, T = paper.decode(x)
    K2, T2 = fine.decode(y)
    S = paper.n_splines
    coarse = evaluate(K, T, ((np.arange(k)[:, None] + u) / k).ravel())  # (S, k * 9, 2)
    pieces = evaluate(K2, T2, u).reshape(S, k * u.size, 2)  # piece-major within a segment
    assert np.abs(pieces - coarse).max() <= 1e-12 * np.abs(coarse).max()
    d1 = evaluate(K, T, ((np.arange(k)[:, None] + u) / k).ravel(), der=1) / k
    assert np.allclose(evaluate(K2, T2, u, der=1).reshape(S, -1, 2), d1, rtol=0, atol=1e-12)
    g, g2 = paper.geometry(x), fine.geometry(y)
    assert abs(g[0] - g2[0]) <= 1e-9 * g[0] and abs(g[1] - g2[1]) <= 1e-9
    assert segment_coefficients(K2, T2).shape == (k * S, 4, 2)


def test_the_adaptive_polish_is_never_longer_and_stays_certified(paper):
    x0 = paper.route_starts(1)[0]
    first = polish_path(paper, x0)
    ref = refine_polish(paper, x0, segments="adaptive", max_segments=10)
    assert first.success and ref.polish.success
    m, m0 = ref.problem.metrics(ref.polish.x), paper.metrics(first.x)
    assert m["feasible"] and m["length"] <= m0["length"]
    assert ref.polish.extra["segments"][0] == 5 and ref.problem.n_splines <= 10
    assert ref.polish.extra["lengths"][0] == pytest.approx(m0["length"], rel=1e-12)
    assert ref.polish.nfev > first.nfev  # every polish's evaluations are counted
    fine, y = paper.split(first.x, 2)  # a certified path splits inside the finer box
    assert np.all((y >= fine.lower) & (y <= fine.upper))
    # On paper the 10-spline path is shorter (0.07 % above L* against 0.16 %).
    assert ref.problem.n_splines == 10 and m["optimality_gap"] < 0.6 * m0["optimality_gap"]
    assert ref.polish.extra["segments"] == [5, 10]


def test_a_fixed_count_without_split_is_the_plain_polish(paper):
    x0 = paper.route_starts(1)[0]
    ref = refine_polish(paper, x0, segments=5)
    np.testing.assert_array_equal(ref.polish.x, polish_path(paper, x0).x)
    assert ref.problem is paper and ref.polish.extra["segments"] == [5]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"segments": "many"},
        {"segments": 7},
        {"segments": 3},
        {"segments": 500},
        {"max_segments": 0},
        {"arc": -1.0},
        {"arc": float("nan")},
    ],
)
def test_nonsense_is_one_line(paper, kwargs):
    with pytest.raises(InputError) as err:
        refine_polish(paper, paper.straight_line(), **kwargs)
    assert "\n" not in str(err.value)
