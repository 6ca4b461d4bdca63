"""More segments for the IPOPT polish: refine a certified path on a finer string of splines.

Five splines leave a floor near 0.15 % above the exact optimum (a cubic cannot follow a
tangent-arc-tangent stretch). :func:`refine_polish` polishes, then cuts every segment at its
midpoint (:meth:`SplinePathProblem.split`: the same curve, so the next polish starts at the
last optimum) and polishes the finer path, keeping it only when certified and shorter: a
fixed ``segments`` count, or ``"adaptive"``: when some segment's clearance constraint is
active (within ``2 margin + 1e-4 L``) over an arc of ``arc * L / S`` or more, the largest
multiple of ``S`` up to ``max_segments`` (then, if that fails, twice ``S``); the tolerance
grows by the path's own excess clearance over ``d_safe`` (up to ``1e-2 L / S``), since a
certification round may have raised the margin (on ``hard-12`` the path keeps 4e-3 more and
no arc was active within ``2 margin + 1e-4 L``, yet 20 splines cut its gap 0.41 % -> 0.04 %).
Every segment is cut, not only the active ones: consecutive segments share their knot
tangent, so a lone segment cannot be cut exactly. One jump measured cheaper than doubling
twice (5 -> 20: 2.8x the 5-segment polish, 5 -> 10 -> 20: 4.4x, the same paths), and the
finer polish samples 6 points per segment, not 12 (:func:`_finer`): 2.4x, median gap
0.016 % on 16 scenes (``tests/benchmarks/bench_segments.py``).

In a planner
------------
The IPOPT setting ``segments`` (:class:`IpoptSettings`) asks ``NAME+ipopt`` to refine its
result: after the starts are polished on the problem's own splines, the best certified path
is split and polished once more (:func:`refine_certified`, no second polish of the same
path), and kept when certified and shorter. The result's ``x`` is then a point of the finer
problem (``4 N`` numbers for ``N`` splines, the start and goal fixed as ever), and its
``extra["polish_segments"]`` is ``N``: a stored run describes its own path, and every
consumer measures it on ``problem.for_path(x)`` (:meth:`SplinePathProblem.for_path`: the
same scene with ``N`` splines, chosen by the length of ``x``, nothing imported or run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from planners import Polish
from planners.validation import InputError, integer, real
from scenarios import evaluate

from ._ipopt_nlp import default_settings
from ._ipopt_polish import polish_path

__all__ = ["RefinedPolish", "active_arcs", "refine_certified", "refine_polish"]


@dataclass(frozen=True)
class RefinedPolish:
    """What :func:`refine_polish` returns: the polish and the problem its point belongs to
    (``problem.n_splines`` the segments it ended with); ``polish.extra`` adds ``segments``
    (the counts polished, in order) and ``lengths`` (the length kept after each)."""

    problem: Any
    polish: Polish


def _refine_options(problem: Any, segments: Any, max_segments: int, arc: float):
    """The checked options of :func:`refine_polish` (one line naming the bad one)."""
    where, S = f"{problem.name}: refine_polish", problem.n_splines
    if segments != "adaptive":
        if isinstance(segments, str):
            raise InputError(
                f"{where}: segments must be 'adaptive' or an integer, got {segments!r}"
            )
        segments = integer(segments, where, "segments", minimum=S, maximum=_MAX_SEGMENTS)
        if segments % S:
            raise InputError(f"{where}: segments must be a multiple of {S}, got {segments}")
    max_segments = integer(max_segments, where, "max_segments", minimum=S, maximum=_MAX_SEGMENTS)
    return segments, max_segments, real(arc, where, "arc", minimum=0.0)


_MAX_SEGMENTS = 50  # the scenarios' MAX_SPLINES


def refine_polish(
    problem: Any,
    x0: np.ndarray,
    settings: Any = None,
    *,
    segments: int | str = "adaptive",
    max_segments: int = 20,
    arc: float = 0.02,
) -> RefinedPolish:
    """Polish ``x0``, then polish once more on a finer path (module docstring).

    Parameters
    ----------
    problem : SplinePathProblem
    x0 : ndarray, shape (dim,)
    settings : planners.paths.IpoptSettings, optional
    segments : int or "adaptive", default "adaptive"
        A count (a multiple of the problem's splines ``S``: one split, one more polish), or
        ``"adaptive"``: when some segment's clearance constraint is active over an arc of
        ``arc * L / S`` or more (:func:`active_arcs`), split to the largest multiple of
        ``S`` up to ``max_segments`` and polish; if that is not certified or not shorter,
        try twice the splines instead.
    max_segments : int, default 20
    arc : float, default 0.02
        ``"adaptive"``: the active arc that calls for a split, in ``L / S`` (``L`` the
        start-goal distance).

    Returns
    -------
    RefinedPolish
        Never worse than the first polish: a finer path is kept only when it is certified
        and strictly shorter. ``nfev`` and ``nit`` are the sums over every polish.
    """
    settings = settings or default_settings()
    segments, cap, arc = _refine_options(problem, segments, max_segments, arc)
    first = polish_path(problem, x0, settings)
    if not first.success:
        return RefinedPolish(problem, _with_levels(first, [problem.n_splines], [math.nan]))
    return _refine(problem, first, settings, segments, cap, arc)


def refine_certified(
    problem: Any,
    x: np.ndarray,
    settings: Any = None,
    *,
    segments: int | str = "adaptive",
    max_segments: int = 20,
    arc: float = 0.02,
) -> RefinedPolish:
    """:func:`refine_polish` of a path ``x`` that is already polished and certified (the
    planner's result, module docstring): the finer polishes only, so ``nfev`` and ``nit``
    count those alone; a finer path that is not certified or not shorter leaves ``x``."""
    settings = settings or default_settings()
    segments, cap, arc = _refine_options(problem, segments, max_segments, arc)
    x = np.asarray(x, dtype=float)
    done = Polish(x=x.copy(), success=True, nfev=0, nit=0, message="kept", extra={})
    return _refine(problem, done, settings, segments, cap, arc)


def _refine(problem, first: Polish, settings, segments, cap: int, arc: float) -> RefinedPolish:
    """The finer polishes after the certified ``first`` (the first certified and shorter
    one is kept), the counts and lengths recorded."""
    S = problem.n_splines
    length = float(problem.metrics(first.x)["length"])
    best_problem, best = problem, first
    counts, lengths, nfev, nit = [S], [length], first.nfev, first.nit
    for k in _factors(problem, first.x, segments, cap, arc, settings):
        finer, x = problem.split(first.x, k)
        pol = polish_path(finer, x, _finer(settings, k))
        counts.append(finer.n_splines)
        nfev, nit = nfev + pol.nfev, nit + pol.nit
        new = float(finer.metrics(pol.x)["length"]) if pol.success else math.inf
        lengths.append(min(new, length))
        if new < length:
            best_problem, best = finer, pol
            break
    best = replace(best, nfev=nfev, nit=nit)
    return RefinedPolish(best_problem, _with_levels(best, counts, lengths))


def _finer(settings: Any, k: int) -> Any:
    """The settings of a polish on ``k`` times the splines: the samples per segment cut to
    keep about as many in all, but at least half of them (``M = 12``: 6 at 10 and 20 splines;
    on 4 scenes 6 took 0.3-1x the time of 12 for the same gaps, 3 lost up to 0.02 %)."""
    M = settings.samples_per_segment
    return replace(settings, samples_per_segment=max(math.ceil(M / 2), math.ceil(M / k)))


def _with_levels(pol: Polish, counts: list[int], lengths: list[float]) -> Polish:
    return replace(pol, extra={**pol.extra, "segments": counts, "lengths": lengths})


def _factors(problem, x, segments, cap: int, arc: float, s: Any) -> list[int]:
    """The split factors to try in turn (the first certified and shorter one is kept):
    ``segments / S``, or for ``"adaptive"`` (when a long arc is active) ``cap // S``, then 2."""
    S = problem.n_splines
    if segments != "adaptive":
        return [] if segments == S else [segments // S]
    L = float(np.linalg.norm(problem.scenario.goal - problem.scenario.start))
    # Active: within the tolerance of the path's own closest approach, when that is near
    # d_safe (a certification round may have raised the margin: hard-12 keeps 4e-3).
    excess = float(problem.geometry(x)[1]) - problem.scenario.d_safe
    tol = 2 * s.margin + 1e-4 * L + min(max(excess, 0.0), 1e-2 * L / S)
    if cap < 2 * S or active_arcs(problem, x, tol).max() < arc * L / S:
        return []
    return list(dict.fromkeys([cap // S, 2]))


def active_arcs(problem: Any, x: np.ndarray, tol: float, samples: int = 64) -> np.ndarray:
    """``(S,)``: per segment, the length of its arc where the clearance is within ``tol`` of
    ``d_safe`` (from ``samples`` points per segment: the chords between active ones)."""
    scn = problem.scenario
    K, T = problem.decode(np.asarray(x, dtype=float))
    P = evaluate(K, T, np.linspace(0.0, 1.0, samples + 1))  # (S, m + 1, 2)
    d = np.linalg.norm(P[..., None, :] - scn.centers, axis=-1) - scn.radii - scn.d_safe
    active = d.min(axis=-1, initial=np.inf) <= tol  # (S, m + 1)
    chords = np.linalg.norm(np.diff(P, axis=-2), axis=-1)
    return (chords * (active[:, 1:] & active[:, :-1])).sum(axis=-1)
