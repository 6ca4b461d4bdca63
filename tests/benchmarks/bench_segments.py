"""Benchmark: more segments for the polish, against the 5-segment polish in the same run.

Per scene (the 4 shipped ones, 8 generated ``generate_scenario(n, 100 + i)``, 4 harder ones
as in ``bench_global_polish.py``): ``graph+ipopt`` plans (5 segments, its best of the graph's
routes); from that plan's path, the plain polish again (5 segments: the yardstick) and
:func:`planners.paths.refine_polish` with ``segments`` 10, 20 and ``"adaptive"``. Printed: the gap
to the exact optimum, the CPU seconds (``time.process_time``; wall beside it), and each time
as a ratio to the 5-segment polish of the same start and to the whole 5-segment plan.

Every call runs twice; the first pass builds the NLP shapes (not timed), the second is timed.
The machine is shared: read the ratios, measured in the same run.

Target (issue 21): median gap <= 0.05 % with adaptive segments at <= 2x the 5-segment time.

Run: ``.venv/bin/python tests/benchmarks/bench_segments.py [--quick]``
"""

from __future__ import annotations

import argparse
import statistics
import time

from planners import make_solver
from planners.paths import polish_path, refine_polish
from scenarios import SplinePathProblem, generate_scenario, load_scenario

SHIPPED = ("paper", "cluttered", "single-disk", "corridor")
GENERATED = (8, 12, 16, 20, 8, 12, 16, 20)
HARD = ((24, (0.3, 1.0)), (28, (0.2, 1.2)), (30, (0.4, 0.9)), (30, (0.1, 1.4)))
MODES = (10, 20, "adaptive")


def scenes(quick: bool) -> list[SplinePathProblem]:
    out = [SplinePathProblem(load_scenario(name)) for name in SHIPPED]
    if quick:
        return out[:2]
    for i, n in enumerate(GENERATED):
        out.append(SplinePathProblem(generate_scenario(n, 100 + i, name=f"gen-{n}-{i}")))
    for i, (n, r) in enumerate(HARD):
        out.append(
            SplinePathProblem(generate_scenario(n, 200 + i, radius_range=r, name=f"hard-{i}"))
        )
    return out


def _timed(fn):
    """``fn()`` once to build what it needs, then again: the result, CPU and wall seconds."""
    fn()
    c, w = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c, time.perf_counter() - w


def measure(problem: SplinePathProblem) -> dict:
    plan, plan_cpu, _ = _timed(lambda: make_solver("graph+ipopt").solve(problem, rng=0))
    x0 = plan.x
    base, base_cpu, base_wall = _timed(lambda: polish_path(problem, x0))
    row = {
        "scene": problem.name,
        "plan_cpu": plan_cpu,
        "5": 100 * problem.metrics(base.x if base.success else x0)["optimality_gap"],
        "5_cpu": base_cpu,
        "5_wall": base_wall,
    }
    for mode in MODES:
        ref, cpu, wall = _timed(lambda m=mode: refine_polish(problem, x0, segments=m))
        x = ref.polish.x if ref.polish.success else x0
        m = ref.problem.metrics(x)
        row[str(mode)] = 100 * m["optimality_gap"] if m["feasible"] else float("nan")
        row[f"{mode}_cpu"], row[f"{mode}_wall"] = cpu, wall
        row[f"{mode}_segments"] = ref.problem.n_splines
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="paper and cluttered only")
    args = ap.parse_args()
    rows = []
    head = f"{'scene':<12}{'gap 5':>9}" + "".join(f"{'gap ' + str(m):>13}" for m in MODES)
    print(head + f"{'S':>4}{'x polish':>10}{'x plan':>8}{'cpu 5':>8}{'cpu ad':>8}{'wall ad':>8}")
    for problem in scenes(args.quick):
        r = measure(problem)
        rows.append(r)
        gaps = "".join(f"{r[str(m)]:>12.4f}%" for m in MODES)
        ratio = r["adaptive_cpu"] / r["5_cpu"]
        plan = (r["plan_cpu"] + r["adaptive_cpu"] - r["5_cpu"]) / r["plan_cpu"]
        print(
            f"{r['scene']:<12}{r['5']:>8.4f}%{gaps}{r['adaptive_segments']:>4}{ratio:>10.2f}"
            f"{plan:>8.2f}{r['5_cpu']:>8.3f}{r['adaptive_cpu']:>8.3f}{r['adaptive_wall']:>8.3f}",
            flush=True,
        )
    print()
    print("median over scenes (gap %; CPU time ratio to the 5-segment polish of the same start;")
    print("'x plan': graph+ipopt with the refine in place of its last polish, over the plain plan)")
    for key in ("5", *map(str, MODES)):
        gaps = [r[key] for r in rows]
        worst = max(g for g in gaps if g == g) if any(g == g for g in gaps) else float("nan")
        line = f"  segments {key:>8}: gap median {statistics.median(gaps):.4f}%, worst {worst:.4f}%"
        if key != "5":
            ratios = [r[f"{key}_cpu"] / r["5_cpu"] for r in rows]
            plans = [(r["plan_cpu"] + r[f"{key}_cpu"] - r["5_cpu"]) / r["plan_cpu"] for r in rows]
            line += (
                f", x polish {statistics.median(ratios):.2f}, x plan {statistics.median(plans):.2f}"
            )
        print(line)


if __name__ == "__main__":
    main()
