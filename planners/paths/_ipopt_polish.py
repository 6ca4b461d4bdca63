"""The IPOPT polish of a spline path, certified: solve the NLP of :mod:`planners.paths._ipopt_nlp`
from a start, check the exact clearance, add certification points, solve again.

Certification
-------------
Between samples a path may cut into an inflated disk (by about 2e-3 on ``paper`` with the
default 12 samples per segment). After each IPOPT solve the exact clearance per obstacle
(:func:`scenarios.clearance_where`) is computed; every obstacle whose clearance is not
above ``d_safe`` gets a constraint point at its closest point on the path (segment and
parameter) and the problem is solved again, warm-started from the last primal-dual solution,
at most ``rounds`` times (an exchange method for the semi-infinite constraint). From the
second re-solve on (or when the path leaves the map, or the capacity is full) the margin is
also raised by the largest violation. A refined path is certified when its exact clearance is
strictly above ``d_safe`` (so the paper's fitness factor is 1) and it stays inside the map.

Acceptance
----------
The polish succeeds only if IPOPT converged and the path is certified; an IPOPT failure
(exception, NaN, iteration limit, infeasibility) never raises, it is a failed polish with
the reason. :class:`planners.Polished` then keeps the polished path only if its fitness is
strictly below the seed's (scipy's polish rule; a certified path's fitness is its length).
The polish's evaluations are IPOPT's evaluations of the NLP objective.

Omitted constraints
-------------------
A solve carries only the sample constraints within reach (:mod:`planners.paths._ipopt_nlp`):
every sample of a segment against each obstacle whose inflated disk is within
``reach * L / S`` of the segment (its exact clearance) and each map edge near one of its
samples. After each solve all omitted sample constraints are checked; if one is violated,
the pairs within reach at the new point (and the violated ones) are added and IPOPT starts
afresh from where that solve started (where every added pair holds; at most 8 times per
polish), before the certification above. Continuing from the solution instead, inside an
obstacle, failed on feasible starts. Measured on the
fixed starts of ``tests/benchmarks/bench_polish_speed.py`` (4 graph routes and 5 VPSO results
per scene): ``reach`` 0.2 certified the same starts as every pair (``reach=1e9``) at 1/2 of
its CPU time on ``paper`` and 1/10 on ``cluttered``; on 51 starts of 8 generated scenes and
``corridor``, all 51 certified either way, at 1/3.

More segments: :mod:`planners.paths._ipopt_refine`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planners import Polish
from planners.validation import InputError
from scenarios import clearance, clearance_where, map_clearance

from ._ipopt_guard import interruptible
from ._ipopt_nlp import PathNLP, default_settings, path_nlp
from ._nlp_shape import build_seconds, capacity_for

__all__ = ["polish_path"]


def polish_path(problem: Any, x0: np.ndarray, settings: Any = None) -> Polish:
    """Polish the spline path ``x0`` of ``problem`` with IPOPT and certify it.

    Parameters
    ----------
    problem : SplinePathProblem
        The path problem (anything with ``scenario``, ``decode``, ``lower``, ``upper``).
    x0 : ndarray, shape (dim,)
        The seed particle.
    settings : planners.paths.IpoptSettings, optional

    Returns
    -------
    planners.Polish
        ``success`` when IPOPT converged and the path is certified; ``nfev`` counts IPOPT's
        evaluations of the NLP objective, ``nit`` its iterations; ``extra`` has
        ``ipopt_status``, ``rounds`` (IPOPT solves) and ``build_s`` (the seconds this call
        spent building NLP shapes).

    Raises
    ------
    InputError
        If ``x0`` has the wrong shape.
    """
    settings = settings or default_settings()
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (problem.dim,):
        raise InputError(f"ipopt polish: x0 must have shape ({problem.dim},), got {x0.shape}")
    paid = build_seconds()
    # Ctrl-C anywhere in the polish (a build's CasADi code checks for it too, and would
    # swallow it) stops the polish and the program: no next solve, start or retry.
    with interruptible():
        nlp = path_nlp(problem, settings)
        x, status, iters, nfev, solves, reason = _certified_solve(problem, nlp, x0, settings)
    extra = {"ipopt_status": status, "rounds": solves, "build_s": build_seconds() - paid}
    if x is None:
        return Polish(x=x0.copy(), success=False, nfev=nfev, nit=iters, message=reason, extra=extra)
    return Polish(x=x, success=True, nfev=nfev, nit=iters, message=reason, extra=extra)


def _certified_solve(problem: Any, nlp: PathNLP, x0: np.ndarray, s: Any):
    """IPOPT, then the omitted constraints and the exact clearance checked, and re-solves
    with the violated pairs and certification points added.

    Returns ``(x or None, status, iterations, objective evaluations, solves, reason)``.
    """
    scn = problem.scenario
    if s.keep_inside and np.any(scn.lower + s.margin > scn.upper - s.margin):
        return None, "not run", 0, 0, 0, f"the margin {s.margin:g} leaves no room in the map"
    box = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
    rho = s.reach * float(np.linalg.norm(scn.goal - scn.start)) / scn.n_splines
    slots = _Slots(nlp)
    x, margin, extra_margin = x0, s.margin, s.margin
    slots.add_samples(_near(problem, nlp, x, margin, rho))
    status, iters, nfev, solves, exchanges, warm = "not run", 0, 0, 0, 0, False
    for rnd in range(s.rounds + 1):
        while True:
            out = _solve_once(nlp, x, box, slots, margin, extra_margin, solves + 1, warm)
            solves, warm = solves + 1, True
            status, iters, nfev = out.status or status, iters + out.iters, nfev + out.nfev
            if out.failure is not None:
                return None, status, iters, nfev, solves, out.failure
            # An omitted sample constraint violated (the path went through an obstacle it
            # did not see): add it and the pairs within reach there, and solve again from
            # where this solve started, where every added pair holds.
            violated = nlp.slack(out.x, margin) < 0
            if exchanges >= _MAX_EXCHANGES or not slots.violates(violated):
                break
            slots.add_samples(_near(problem, nlp, out.x, margin, rho) | violated)
            exchanges, warm = exchanges + 1, False
        x = out.x
        K, T = problem.decode(x)
        cw = clearance_where(K, T, scn.centers, scn.radii, per_obstacle=True)
        inside = float(map_clearance(K, T, scn.lower, scn.upper))
        bad = np.flatnonzero(~(cw.value > scn.d_safe))
        if not len(bad) and inside >= 0.0:
            return x, status, iters, nfev, solves, f"certified after {solves} solve(s)"
        if rnd == s.rounds:
            break
        # Exchange step: constrain the closest point of every violating obstacle.
        bad = bad[np.argsort(cw.value[bad])][: s.capacity - slots.n_certification]
        slots.add_certification(cw.segment[bad], cw.t[bad], bad)
        if rnd >= 1 or inside < 0.0 or not len(bad):
            worst = max(scn.d_safe - float(cw.value.min()), -inside, 0.0)
            margin += worst + s.margin
            extra_margin += worst
    clear = float(cw.value.min())
    reason = (
        f"not certified after {solves} solves (clearance {clear:.3g} vs d_safe "
        f"{scn.d_safe:g}, map clearance {inside:.3g})"
    )
    return None, status, iters, nfev, solves, reason


def _near(problem: Any, nlp: PathNLP, x: np.ndarray, margin: float, rho: float) -> np.ndarray:
    """``(n_samples, O + 4)``: the (sample, obstacle or edge) pairs within reach: every
    sample of a segment against each obstacle whose inflated disk (plus the margin) is
    within ``rho`` of the segment (the exact clearance of the segment), and against each
    map edge within ``rho`` of one of the segment's samples."""
    scn, S = problem.scenario, nlp.n_splines
    K, T = problem.decode(x)
    pieces = np.arange(S)[:, None] + np.arange(2)  # each segment as a one-segment path
    near = clearance(K[pieces], T[pieces], scn.centers, scn.radii, per_obstacle=True)
    near = near - (scn.d_safe + margin) <= rho  # (S, O)
    edges = nlp.slack(x, margin)[:, nlp.n_obstacles :]
    close = np.zeros((S, 4), dtype=bool)
    np.logical_or.at(close, nlp.sample_segment, edges <= rho)
    return np.concatenate([near, close], axis=1)[nlp.sample_segment]


#: Re-solves for violated omitted constraints, at most, per polish (each adds pairs).
_MAX_EXCHANGES = 8
#: Slots kept free per segment, so that certification points rarely need a larger shape.
_ROOM = 2
_DISK, _EDGE = 1.0, 0.0  # the slot weight w of a disk and of a half-plane
#: Per map edge (x >= lo, x <= hi, y >= lo, y <= hi): the slot centre c (half the inward
#: normal, so that g = -2 c . r is the coordinate, signed) and the axis.
_EDGES = np.array([[-0.5, 0.0], [0.5, 0.0], [0.0, -0.5], [0.0, 0.5]])


class _Slots:
    """The constraints of one polish: per slot a segment, parameter, kind and what it keeps
    away from (an obstacle, or an edge ``O + e``), and its last multiplier."""

    def __init__(self, nlp: PathNLP) -> None:
        self.nlp = nlp
        self.seg, self.t = np.zeros(0, dtype=int), np.zeros(0)
        self.what, self.cert = np.zeros(0, dtype=int), np.zeros(0, dtype=bool)
        self.lam, self.lam_x = np.zeros(0), np.zeros(nlp.n_splines * 4)
        self.carried = np.zeros((nlp.n_samples, nlp.n_obstacles + 4), dtype=bool)

    @property
    def n_certification(self) -> int:
        return int(self.cert.sum())

    def _append(self, seg, t, what, cert: bool) -> None:
        self.seg = np.concatenate([self.seg, seg])
        self.t = np.concatenate([self.t, t])
        self.what = np.concatenate([self.what, what])
        self.cert = np.concatenate([self.cert, np.full(len(seg), cert)])
        self.lam = np.concatenate([self.lam, np.zeros(len(seg))])

    def violates(self, violated: np.ndarray) -> bool:
        """Whether a (sample, obstacle or edge) pair marked ``violated`` is not carried."""
        return bool((violated & ~self.carried).any())

    def add_samples(self, near: np.ndarray) -> None:
        """Carry the (sample, obstacle or edge) pairs ``near`` not carried yet."""
        i, j = np.nonzero(near & ~self.carried)
        self.carried[i, j] = True
        self._append(self.nlp.sample_segment[i], self.nlp.sample_t[i], j, False)

    def add_certification(self, seg: np.ndarray, t: np.ndarray, obstacles: np.ndarray) -> None:
        self._append(seg, t, obstacles, True)

    def arrays(self, margin: float, extra_margin: float):
        """The capacity per segment, the parameters ``p``, the bounds ``lbg, ubg`` and the
        multipliers ``lam_g``; slot ``j`` of segment ``s`` is constraint ``s * cap + j``."""
        nlp, S, n_obs = self.nlp, self.nlp.n_splines, self.nlp.n_obstacles
        counts = np.bincount(self.seg, minlength=S)
        cap = capacity_for(int(counts.max()) + _ROOM)
        index = np.zeros(len(self.seg), dtype=int)
        for s in range(S):
            at = np.flatnonzero(self.seg == s)
            index[at] = s * cap + np.arange(len(at))
        Q = np.zeros((S * cap, 4))
        lbg, ubg, lam = np.full(S * cap, -np.inf), np.full(S * cap, np.inf), np.zeros(S * cap)
        disk = self.what < n_obs
        Q[index, 0], Q[index, 1] = self.t, np.where(disk, _DISK, _EDGE)
        obs, edge = self.what[disk], self.what[~disk] - n_obs
        Q[index[disk], 2:], Q[index[~disk], 2:] = nlp.centers[obs], _EDGES[edge]
        m = np.where(self.cert[disk], extra_margin, margin)
        lbg[index[disk]] = (nlp.inflated[obs] + m) ** 2
        lo, hi = nlp.lower + margin, nlp.upper - margin
        lbg[index[~disk]] = np.array([lo[0], -hi[0], lo[1], -hi[1]])[edge]
        lam[index] = self.lam
        return cap, index, np.concatenate([nlp.head, Q.ravel()]), lbg, ubg, lam


@dataclass(frozen=True)
class _Solve:
    """One IPOPT solve: its point, or why it failed."""

    x: np.ndarray | None
    status: str
    iters: int
    nfev: int
    failure: str | None = None


def _solve_once(nlp, x, box, slots: _Slots, margin, extra_margin, n, warm: bool) -> _Solve:
    """One IPOPT solve from ``x`` with the slots so far (warm-started from their last
    multipliers after the first solve); an IPOPT failure (an exception, no success, a
    non-finite point) is returned, never raised; ``n`` numbers the solve in the message."""
    lbx, ubx = box
    cap, index, p, lbg, ubg, lam_g = slots.arrays(margin, extra_margin)
    shape = nlp.shape(cap)
    start = {"lam_x0": slots.lam_x, "lam_g0": lam_g} if warm else {}
    solver = shape.warm_solver if warm else shape.solver
    try:
        with interruptible():  # Ctrl-C stops the program, not only this solve
            sol = solver(x0=x, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **start)
        stats = solver.stats()
    except Exception as exc:  # CasADi raises RuntimeError, among others: never crash a run
        message = (str(exc).strip().splitlines() or [""])[-1]
        reason = f"ipopt raised {type(exc).__name__}: {message}"
        return _Solve(None, f"exception: {type(exc).__name__}", 0, 0, reason)
    status = str(stats.get("return_status", "unknown"))
    iters, nfev = int(stats.get("iter_count", 0)), int(stats.get("n_call_nlp_f", 0))
    x_new = np.asarray(sol["x"], dtype=float).ravel()
    if not stats.get("success", False):
        return _Solve(None, status, iters, nfev, f"ipopt failed: {status} (solve {n})")
    if not np.all(np.isfinite(x_new)):
        return _Solve(None, status, iters, nfev, "ipopt returned a non-finite point")
    slots.lam = np.asarray(sol["lam_g"], dtype=float).ravel()[index]
    slots.lam_x = np.asarray(sol["lam_x"], dtype=float).ravel()
    # IPOPT relaxes bounds by ~1e-8: bring the point back into the box.
    return _Solve(np.clip(x_new, lbx, ubx), status, iters, nfev)
