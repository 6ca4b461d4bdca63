"""Benchmark: swarm tracking simulation, vectorised against a plain Python loop.

10 robots, 2000 RK4 steps of dt = 0.02 along a dense polyline (target <= 0.1 s), and 40
robots for 500 steps to show the scaling. The baseline integrates
the same dynamics with Python loops over robots and pairs (floats and ``math``), in
the same run, from the same initial state and the same sampled reference; the two
trajectories are compared so the figures are for equal work.

Run: ``cd /work/main && .venv/bin/python tests/benchmarks/bench_tracking.py``
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from planners.tracking import PathReference, TrackingParams, simulate  # noqa: E402

ROBOTS, STEPS, DT = 10, 2000, 0.02
TARGET_S = 0.1


def loop_accelerations(X, V, xd, vd, p: TrackingParams):
    """Accelerations with loops over robots and pairs: the baseline's kernel."""
    out = []
    for i, (xi, yi) in enumerate(X):
        fx = -p.k_p * (xi - xd[0]) - p.k_d * (V[i][0] - vd[0]) - p.b * V[i][0]
        fy = -p.k_p * (yi - xd[1]) - p.k_d * (V[i][1] - vd[1]) - p.b * V[i][1]
        for j, (xj, yj) in enumerate(X):
            if j == i:
                continue
            dx, dy = xi - xj, yi - yj
            w = p.a - p.b_r * math.exp(-(dx * dx + dy * dy) / p.c)
            fx -= w * dx
            fy -= w * dy
        out.append((fx / p.mass, fy / p.mass))
    return out


def loop_rk4(X0, V0, xd, vd, p: TrackingParams, dt: float, steps: int):
    """RK4 with per-robot loops; ``xd, vd`` sampled on the half-step grid."""
    X = [tuple(x) for x in X0.tolist()]
    V = [tuple(v) for v in V0.tolist()]
    out = [X]
    h = 0.5 * dt

    def shift(Y, K, s):
        return [(y[0] + s * k[0], y[1] + s * k[1]) for y, k in zip(Y, K, strict=True)]

    for k in range(steps):
        a0, a1, a2 = 2 * k, 2 * k + 1, 2 * k + 2
        kx1, kv1 = V, loop_accelerations(X, V, xd[a0], vd[a0], p)
        X2, V2 = shift(X, kx1, h), shift(V, kv1, h)
        kx2, kv2 = V2, loop_accelerations(X2, V2, xd[a1], vd[a1], p)
        X3, V3 = shift(X, kx2, h), shift(V, kv2, h)
        kx3, kv3 = V3, loop_accelerations(X3, V3, xd[a1], vd[a1], p)
        X4, V4 = shift(X, kx3, dt), shift(V, kv3, dt)
        kx4, kv4 = V4, loop_accelerations(X4, V4, xd[a2], vd[a2], p)
        X = [
            tuple(x[c] + dt / 6 * (k1[c] + 2 * k2[c] + 2 * k3[c] + k4[c]) for c in (0, 1))
            for x, k1, k2, k3, k4 in zip(X, kx1, kx2, kx3, kx4, strict=True)
        ]
        V = [
            tuple(v[c] + dt / 6 * (k1[c] + 2 * k2[c] + 2 * k3[c] + k4[c]) for c in (0, 1))
            for v, k1, k2, k3, k4 in zip(V, kv1, kv2, kv3, kv4, strict=True)
        ]
        out.append(X)
    return np.array(out)


def best_of(fn, repeat: int) -> tuple[float, object]:
    best, value = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        value = fn()
        best = min(best, time.perf_counter() - t0)
    return best, value


def compare(ref: PathReference, robots: int, steps: int, loop_repeat: int) -> float:
    """Time simulate (rk4, euler) and the loop baseline; print the figures."""
    p = TrackingParams()
    t_end = steps * DT

    def run(method: str):
        return simulate(ref, robots=robots, rng=0, dt=DT, method=method, params=p, t_end=t_end)

    t_vec, res = best_of(lambda: run("rk4"), 7)
    t_euler, _ = best_of(lambda: run("euler"), 7)
    assert len(res.times) == steps + 1
    half = 0.5 * DT * np.arange(2 * steps + 1)
    xd, vd = ref.position(half).tolist(), ref.velocity(half).tolist()
    X0, V0 = res.positions[0], res.velocities[0]
    t_loop, P_loop = best_of(lambda: loop_rk4(X0, V0, xd, vd, p, DT, steps), loop_repeat)
    diff = float(np.abs(P_loop - res.positions).max())

    print(f"swarm tracking: {robots} robots, {steps} steps, dt = {DT} (best of several runs)")
    print(f"  vectorised simulate (rk4):   {t_vec:.4f} s   ({1e6 * t_vec / steps:.1f} us/step)")
    print(f"  vectorised simulate (euler): {t_euler:.4f} s")
    print(f"  python loop baseline (rk4):  {t_loop:.4f} s")
    print(f"  ratio loop / vectorised:     {t_loop / t_vec:.1f}x")
    print(f"  max |position difference|:   {diff:.2e}")
    return t_vec


def main() -> None:
    s = np.linspace(0.0, 1.0, 5000)
    points = np.stack([30.0 * s, 3.0 * np.sin(4 * np.pi * s)], axis=1)
    ref = PathReference.from_points(points, speed=1.0)
    t_vec = compare(ref, ROBOTS, STEPS, loop_repeat=2)
    print(f"  target <= {TARGET_S} s met: {t_vec <= TARGET_S}")
    compare(ref, 40, 500, loop_repeat=1)  # scaling: the loop grows with M^2


if __name__ == "__main__":
    main()
