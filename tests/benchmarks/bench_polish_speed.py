"""Benchmark: how fast the certified IPOPT polish is, per plan, against BIT* and the code before.

On ``paper`` and ``cluttered`` (or ``--scenes``), in one process:

- ``graph+ipopt`` (the 4 shortest visibility-graph routes) and ``vpso+ipopt`` (VPSO, 100
  iterations, then the polish from its ``routes=2`` starts and the graph's 4 routes), both
  shortest class first with the starts that cannot win skipped (``prune``), for seeds 0..4:
  the whole plan, and the polish part of it;
- the polish alone from fixed starts: the 4 graph routes and the VPSO results of seeds 0..4
  (IPOPT iterations, solves, time per iteration, certified or not, length);
- OMPL BIT* with a 0.1 s budget (seeds 0..4): the yardstick every figure is divided by.

Every plan runs twice; the first pass builds what the NLP needs (reported apart as "build",
CPU and wall; the NLP shapes are built when a polish first needs them), the second is timed.

Measured (this machine, the test suite running on the other core): ``graph+ipopt`` 0.062
CPU-s per plan on ``paper`` (0.60x BIT* 0.1 s) and 0.077 on ``cluttered`` (0.72x);
``vpso+ipopt`` 0.148 and 0.155 (1.42x, 1.45x); gaps 0.16% and 0.18% (BIT* 0.1 s: 0.77%,
0.66%); one NLP shape, 0.17 s wall, serves both scenes. Times are CPU
(``time.process_time``) and wall; the machine is shared, so read the ratios to BIT* 0.1 s
measured in the same run.

With ``--reference REV`` (default: the commit before the fast polish, ``fdcd3be``) the same
measurement runs in a subprocess on that revision's code (``git archive`` into a temporary
directory), and each figure is also shown as a ratio to it (new / old).

Targets (issue 21, per plan on one idle core, NLP build excluded): ``graph+ipopt`` <= 0.1 s on
``paper`` and <= 0.2 s on ``cluttered``; ``vpso+ipopt`` <= 0.3 s; the NLP build <= 0.2 s.

Run: ``.venv/bin/python tests/benchmarks/bench_polish_speed.py [--reference REV | --no-reference]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SEEDS = list(range(5))


def _clock(fn):
    """``fn()`` with its CPU and wall seconds."""
    c, w = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c, time.perf_counter() - w


def _twice(fn):
    """Run ``fn`` once to build what it needs (timed as build), then again, timed."""
    _, cpu0, wall0 = _clock(fn)
    out, cpu, wall = _clock(fn)
    return out, cpu, wall, cpu0 - cpu, wall0 - wall


def measure(name: str) -> dict:
    """Every figure of one scene (plain numbers: JSON for the reference subprocess)."""
    from planners import make_solver
    from planners.paths import path_nlp, polish_path
    from scenarios import SplinePathProblem, load_scenario

    problem = SplinePathProblem(load_scenario(name))
    try:  # NLP shapes are built when a polish first needs them (since the pruned polish)
        from planners.paths._nlp_shape import build_seconds, nlp_shape
    except ImportError:  # an older revision (--reference): path_nlp built them
        build_seconds, nlp_shape = None, None
    _, build_cpu, build_wall = _clock(lambda: path_nlp(problem))
    paid, shapes = (build_seconds(), nlp_shape.cache_info().currsize) if nlp_shape else (0, 0)
    out = {"build_cpu": build_cpu, "build_wall": build_wall, "plans": {}, "starts": []}
    planners = {"graph+ipopt": make_solver("graph+ipopt"), "vpso+ipopt": make_solver("vpso+ipopt")}
    planners["bitstar-0.1s"] = make_solver("ompl-bitstar", time_limit=0.1)
    for label, solver in planners.items():
        rows = []
        for seed in SEEDS[:1] if label == "graph+ipopt" else SEEDS:
            run, cpu, wall, bc, bw = _twice(lambda s=solver, k=seed: s.solve(problem, rng=k))
            if label == "bitstar-0.1s":
                from scenarios import polyline_metrics

                m = polyline_metrics(problem.scenario, run.solution)
            else:
                m = problem.for_path(run.x).metrics(run.x)
            rows.append({
                "cpu": cpu, "wall": wall, "build_cpu": max(bc, 0.0), "build_wall": max(bw, 0.0),
                "polish_wall": run.extra.get("polish_time_s", 0.0),
                "nit": run.extra.get("polish_nit", 0), "fun": run.fun,
                "certified": bool(run.extra.get("polish_accepted", run.success)),
                "length": m["length"], "gap": m["optimality_gap"], "feasible": m["feasible"],
            })  # fmt: skip
        out["plans"][label] = rows
    if nlp_shape is not None:  # the shapes the plans built (wall seconds, as built)
        out["build_wall"] += build_seconds() - paid
        out["build_cpu"] = out["build_wall"]
        out["shapes"] = nlp_shape.cache_info().currsize - shapes
    starts = list(make_solver("graph", k=4).solve(problem, rng=0).population)
    starts += [make_solver("vpso", iterations=100).solve(problem, rng=s).x for s in SEEDS]
    for x0 in starts:
        pol, cpu, wall, _, _ = _twice(lambda x=x0: polish_path(problem, x))
        out["starts"].append({
            "cpu": cpu, "wall": wall, "nit": pol.nit, "solves": pol.extra["rounds"],
            "certified": bool(pol.success), "length": problem.metrics(pol.x)["length"],
        })  # fmt: skip
    return out


def reference(rev: str, scenes: list[str]) -> dict | None:
    """The same figures on the code of ``rev`` (a subprocess), or None if that fails."""
    with tempfile.TemporaryDirectory(prefix="bench-polish-") as tmp:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True)
        if archive.returncode != 0:
            print(f"reference {rev}: git archive failed: {archive.stderr.decode().strip()}")
            return None
        subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
        env = os.environ | {"PYTHONPATH": tmp}
        cmd = [sys.executable, __file__, "--json", "--no-reference", "--scenes", *scenes]
        done = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True)
        if done.returncode != 0:
            print(f"reference {rev}: failed: {done.stderr.strip()[-400:]}")
            return None
        return json.loads(done.stdout.strip().splitlines()[-1])


def _med(rows: list[dict], key: str) -> float:
    return float(statistics.median(r[key] for r in rows))


def _ratio(a: float, b: float | None) -> str:
    return f"{a / b:7.2f}" if b else "      -"


def report(name: str, new: dict, old: dict | None) -> None:
    bit = new["plans"]["bitstar-0.1s"]
    bit_cpu, bit_wall = _med(bit, "cpu"), _med(bit, "wall")
    print(f"\n== {name}: BIT* 0.1 s per plan: CPU {bit_cpu:.3f} s, wall {bit_wall:.3f} s")
    shapes = (
        f" for {new['shapes']} NLP shape(s), built when first needed" if "shapes" in new else ""
    )
    print(
        f"NLP build: wall {new['build_wall']:.3f} s{shapes}"
        + (f"  (before: CPU {old['build_cpu']:.3f} s)" if old else "")
    )
    head = f"{'planner':14}{'CPU s':>8}{'wall s':>8}{'/BIT* cpu':>10}{'/before':>8}"
    print(head + f"{'polish s':>9}{'IPOPT it':>9}{'ms/it':>7}{'cert':>6}{'build s':>8}{'gap':>8}")
    print("  (polish s: wall; ms/it: polish wall per IPOPT iteration; cert: certified or, for")
    print("   BIT*, feasible; build s: first pass less the second, worst plan; gap: median")
    print("   optimality gap against the exact shortest path)")
    for label, rows in new["plans"].items():
        cpu, wall, nit = _med(rows, "cpu"), _med(rows, "wall"), _med(rows, "nit")
        before = _med(old["plans"][label], "cpu") if old else None
        cert = sum(r["certified"] and r["feasible"] for r in rows)
        per_it = 1e3 * _med(rows, "polish_wall") / nit if nit else float("nan")
        print(
            f"{label:14}{cpu:8.3f}{wall:8.3f}{cpu / bit_cpu:10.2f}{_ratio(cpu, before):>8}"
            f"{_med(rows, 'polish_wall'):9.3f}{nit:9.0f}{per_it:7.2f}{cert:>3}/{len(rows):<2}"
            f"{max(r['build_cpu'] for r in rows):8.3f}{100 * _med(rows, 'gap'):7.2f}%"
        )
    print("polish alone from fixed starts (4 graph routes, VPSO seeds 0-4):")
    for k, r in enumerate(new["starts"]):
        o = old["starts"][k] if old else None
        vs = (
            f"  before: CPU {o['cpu']:.3f} s ({r['cpu'] / o['cpu']:.2f}x), {o['nit']} it, "
            f"length {o['length']:.6f}{'' if o['certified'] else ' (not certified)'}"
            if o
            else ""
        )
        print(
            f"  start {k}: CPU {r['cpu']:.3f} s, wall {r['wall']:.3f} s, {r['nit']} it in "
            f"{r['solves']} solves ({1e3 * r['cpu'] / max(r['nit'], 1):.2f} ms/it), length "
            f"{r['length']:.6f}{'' if r['certified'] else ' (not certified)'}{vs}"
        )
    total = sum(r["cpu"] for r in new["starts"])
    if old:
        before = sum(r["cpu"] for r in old["starts"])
        print(f"  all starts: CPU {total:.3f} s, before {before:.3f} s ({total / before:.2f}x)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=["paper", "cluttered"])
    ap.add_argument("--reference", default="fdcd3be", help="git revision to compare with")
    ap.add_argument("--no-reference", action="store_true")
    ap.add_argument("--json", action="store_true", help="print the figures as one JSON line")
    args = ap.parse_args()
    sys.path.insert(0, os.environ.get("PYTHONPATH") or str(ROOT))
    new = {name: measure(name) for name in args.scenes}
    if args.json:
        print(json.dumps(new, default=float))
        return
    old = None if args.no_reference else reference(args.reference, args.scenes)
    np.set_printoptions(precision=4)
    for name in args.scenes:
        report(name, new[name], old[name] if old else None)


if __name__ == "__main__":
    main()
