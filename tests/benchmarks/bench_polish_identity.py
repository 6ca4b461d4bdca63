"""Polished plans before and after a change of the polish, compared bit for bit.

``python tests/benchmarks/bench_polish_identity.py write OUT.json`` stores ``x``, ``fun``,
``nfev``, ``nit`` and the ``extra`` of a set of polished plans (scenes ``paper``,
``cluttered``, ``single-disk`` and the generated ``hard-17``; ``vpso+ipopt`` on seeds 0-2,
``pso+ipopt`` and ``graph+ipopt`` on seed 0, and budgets that cap the polish);
``... compare OUT.json`` runs them again and lists every difference (``*_time_s`` and
``build_s`` keys, wall clocks, are ignored). Run it with the code before a change, then after.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from planners import make_solver
from scenarios import SplinePathProblem, load_scenario

SCENES = {
    "paper": "paper",
    "cluttered": "cluttered",
    "single-disk": "single-disk",
    "hard-17": str(Path(__file__).parents[2] / "scenarios" / "generated" / "hard-17.toml"),
}

#: (label, solver name, parameters, scenes, seeds)
CASES = [
    ("vpso+ipopt", "vpso+ipopt", {}, list(SCENES), [0, 1, 2]),
    ("pso+ipopt", "pso+ipopt", {}, list(SCENES), [0]),
    ("graph+ipopt", "graph+ipopt", {}, list(SCENES), [0]),
    ("vpso+ipopt plain", "vpso+ipopt", {"graph_routes": 0}, list(SCENES), [0, 1, 2]),
    # The swarm spends 2020: what is left caps IPOPT's max_iter below its 200.
    ("vpso+ipopt budget 2060", "vpso+ipopt", {"max_nfev": 2060}, ["paper", "cluttered"], [0]),
    ("vpso+ipopt budget 2300", "vpso+ipopt", {"max_nfev": 2300}, ["hard-17", "paper"], [0, 1]),
    (
        "vpso+ipopt budget 2100",
        "vpso+ipopt",
        {"max_nfev": 2100, "graph_routes": 0},
        ["paper", "hard-17", "single-disk"],
        [1],
    ),
    # a user's lower max_iter (no budget): the retry on more splines is the case in point.
    ("vpso+ipopt max_iter=30", "vpso+ipopt", {"max_iter": 30}, ["hard-17", "paper"], [0]),
]


def _ignored(key: str) -> bool:
    return key.endswith("time_s") or key.endswith("build_s")


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return repr(value)
    return value


def run() -> dict[str, dict]:
    """Every case's figures, by ``label scene seed``."""
    out = {}
    for label, name, params, scenes, seeds in CASES:
        solver = make_solver(name, **params)
        for scene in scenes:
            problem = SplinePathProblem(load_scenario(SCENES[scene]))
            for seed in seeds:
                t0, c0 = time.perf_counter(), time.process_time()
                try:
                    r = solver.solve(problem, rng=seed)
                except Exception as exc:  # a failure is a figure too
                    out[f"{label} {scene} {seed}"] = {"error": f"{type(exc).__name__}: {exc}"}
                    print(f"{label} {scene} {seed}: {type(exc).__name__}: {exc}", flush=True)
                    continue
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                extra = {k: _plain(v) for k, v in r.extra.items() if not _ignored(k)}
                out[f"{label} {scene} {seed}"] = {
                    "x": [float(v).hex() for v in np.asarray(r.x)],
                    "fun": float(r.fun).hex(),
                    "nfev": int(r.nfev),
                    "nit": int(r.nit),
                    "extra": extra,
                    "_cpu_s": cpu,
                    "_wall_s": wall,
                }
                print(f"{label} {scene} {seed}: fun {r.fun:.9g} nfev {r.nfev} cpu {cpu:.2f}s "
                      f"wall {wall:.2f}s", flush=True)  # fmt: skip
    return out


def compare(before: dict, after: dict) -> list[str]:
    """Every difference between two runs (timings aside)."""
    diffs = []
    for key in sorted(set(before) | set(after)):
        a, b = before.get(key), after.get(key)
        if a is None or b is None:
            diffs.append(f"{key}: only {'after' if a is None else 'before'}")
            continue
        for field in ("error", "x", "fun", "nfev", "nit"):
            if a.get(field) != b.get(field):
                diffs.append(f"{key}: {field} {a.get(field)} -> {b.get(field)}")
        ea, eb = a.get("extra", {}), json.loads(json.dumps(b.get("extra", {})))
        for k in sorted(set(ea) | set(eb)):
            if ea.get(k, "<absent>") != eb.get(k, "<absent>"):
                diffs.append(f"{key}: extra[{k!r}] {ea.get(k, '<absent>')!r} -> "
                             f"{eb.get(k, '<absent>')!r}")  # fmt: skip
    return diffs


if __name__ == "__main__":
    mode, path = sys.argv[1], Path(sys.argv[2])
    figures = run()
    if mode == "write":
        path.write_text(json.dumps(figures, indent=1))
    else:
        found = compare(json.loads(path.read_text()), figures)
        print("\n".join(found) or f"identical: {len(figures)} plans")
        cpu = sum(v.get("_cpu_s", 0.0) for v in figures.values())
        old = sum(v.get("_cpu_s", 0.0) for v in json.loads(path.read_text()).values())
        print(f"CPU s: before {old:.2f}, after {cpu:.2f}")
