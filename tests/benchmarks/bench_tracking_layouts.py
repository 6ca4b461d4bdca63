"""Benchmark: one flight from 10 spawn layouts, flown one by one (``simulate``) against
flown together (``simulate_layouts``, the tracking stage's way), on the same path.

Six robots of radius 0.05 along an S-shaped path, RK4 at dt = 0.02, metrics included. The
two give the same flights (to 1e-12, checked here); the figure is the ratio of their
times, CPU (process) beside wall, measured in the same run.

Run: ``cd /work/main && .venv/bin/python tests/benchmarks/bench_tracking_layouts.py``
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from planners.tracking import (  # noqa: E402
    PathReference,
    TrackingParams,
    simulate,
    simulate_layouts,
)

LAYOUTS, REPEATS = 10, 3


def main() -> None:
    t = np.linspace(0, 1, 2000)
    path = np.stack([0.5 + 9 * t, 5 + 3 * np.sin(2 * np.pi * t)], axis=1)
    ref = PathReference.from_points(path, speed=1.0)
    kw = {"params": TrackingParams(robot_radius=0.05, spawn_radius=0.35),
          "centers": [[5.0, 2.0]], "radii": 0.5, "bounds": ([0, 0], [10, 10])}  # fmt: skip
    seeds = list(range(LAYOUTS))
    simulate_layouts(ref, seeds[:2], **kw)  # warm up
    cpu = {"alone": [], "together": []}
    wall = {"alone": [], "together": []}
    results: dict[str, list] = {}
    for _ in range(REPEATS):
        for name in ("alone", "together"):
            c0, w0 = time.process_time(), time.perf_counter()
            if name == "alone":
                results[name] = [simulate(ref, rng=s, **kw) for s in seeds]
            else:
                results[name] = list(simulate_layouts(ref, seeds, **kw))
            cpu[name].append(time.process_time() - c0)
            wall[name].append(time.perf_counter() - w0)
    pairs = zip(results["alone"], results["together"], strict=True)
    gap = max(float(np.abs(a.positions - b.positions).max()) for a, b in pairs)
    runs = results["alone"]
    c = {k: min(v) for k, v in cpu.items()}
    w = {k: min(v) for k, v in wall.items()}
    print(f"{LAYOUTS} layouts, {len(runs[0].times) - 1} steps, 6 robots (best of {REPEATS})")
    print(f"  one by one: CPU {c['alone']:.3f} s, wall {w['alone']:.3f} s")
    print(f"  together:   CPU {c['together']:.3f} s, wall {w['together']:.3f} s")
    print(
        f"  ratio (one by one / together): CPU {c['alone'] / c['together']:.2f}x, "
        f"wall {w['alone'] / w['together']:.2f}x; largest position difference {gap:.1e}"
    )


if __name__ == "__main__":
    main()
