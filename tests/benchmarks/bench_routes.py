"""Benchmark: multi-route IPOPT refinement (``vpso+ipopt``, ``routes=k``) against BIT* and VPSO.

Scenes: the shipped scenarios and 20 generated ones (``generate_scenario(k, rng)``, ``k`` drawn
in 3..15 from ``np.random.default_rng(2024)``, as ``bench_refine.py``); 10 seeds each. In one
run, on the same scenes and seeds:

1. ``vpso+ipopt`` (VPSO, 100 iterations, then the certified IPOPT polish) with ``routes`` =
   1, 2, 3, 4, 8: the best particle of each of the ``routes`` best distinct route classes among
   the swarm's final personal bests and initial swarm is polished, the shortest certified
   path kept. Every ``routes`` value polishes the *same* VPSO runs (the swarm runs once per
   seed; a replaying base solver hands them to ``Polished``), so the comparison is paired.
   ``graph+ipopt`` (``k=4``, ``routes=4``; deterministic, so run on ``--graph-seeds`` seeds).
2. OMPL BIT* at 0.1 s and 1 s budgets and plain VPSO (100 iterations).
3. VPSO with ``fitness="feasible-first"`` and with the paper's fitness on ``cluttered``
   (30 seeds) and on every shipped scene.

Figures over the runs on scenes where a feasible path exists (all of them, by construction):
the feasible rate (exact clearance, in the map), the certified rate (the polish was accepted:
clearance strictly above ``d_safe``), the median, 90th percentile and worst optimality gap
against the exact optimum (tangent visibility graph) over the feasible final paths, and the
time per plan. A plan is timed alone (``solve`` with one seed, not a batch: what a caller
waits for), excluding the one-off NLP build (``path_nlp`` is called before any timing). The
machine is shared: the times are noisy, medians are the figures to read.

Diagnostics of the route classes (why a polish misses the optimum): how many distinct classes
the population (final personal bests and initial swarm) holds, how often an optimal class
(ties count) is among them, among the ``k`` best the polish starts from, and VPSO's best.

Run: ``cd /work/main && .venv/bin/python tests/benchmarks/bench_routes.py [--quick]``
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from planners import make_solver  # noqa: E402
from planners.paths import IpoptSettings, path_nlp  # noqa: E402
from scenarios import (  # noqa: E402
    SplinePathProblem,
    generate_scenario,
    list_scenarios,
    load_scenario,
    polyline_metrics,
)
from scenarios._route_graph import k_shortest_routes  # noqa: E402
from scenarios._routes import spline_route  # noqa: E402

ITERATIONS = 100  # the paper's VPSO budget


def scenes(n_generated: int, seed: int = 2024) -> list:
    """The shipped scenarios, then ``n_generated`` random ones (as ``bench_refine.py``)."""
    rng = np.random.default_rng(seed)
    out = [load_scenario(name) for name in list_scenarios()]
    for i, k in enumerate(rng.integers(3, 16, n_generated)):
        out.append(generate_scenario(int(k), rng, name=f"gen{i:02d}-{k}"))
    return out


@dataclass(frozen=True)
class Replay:
    """A base solver that hands back VPSO runs made beforehand (in seed order), so that every
    ``routes`` setting of ``Polished`` polishes the same swarm runs."""

    runs: tuple
    name: str = "vpso"

    def solve_many(self, problem: Any, seeds: list) -> list:
        assert [r.seed for r in self.runs] == list(seeds), "replayed runs out of order"
        return list(self.runs)


@dataclass
class Row:
    """One plan: exact figures of its answer."""

    feasible: bool
    certified: bool
    gap: float
    time_s: float
    note: str = ""


def spline_row(problem: SplinePathProblem, result: Any, certified: bool | None = None) -> Row:
    m = problem.for_path(result.x).metrics(result.x)
    cert = m["feasible"] if certified is None else bool(certified and m["feasible"])
    return Row(m["feasible"], cert, m["optimality_gap"], result.wall_time_s)


def ompl_row(problem: SplinePathProblem, result: Any) -> Row:
    m = polyline_metrics(problem.scenario, result.solution)
    return Row(m["feasible"], m["feasible"], m["optimality_gap"], result.wall_time_s)


def optimal_signatures(scn: Any) -> set[str]:
    """Route classes of the shortest path (several when the shortest classes tie)."""
    best = k_shortest_routes(scn, 4)
    return {r.signature for r in best if r.length <= best[0].length * (1 + 1e-9)}


def classes_in_order(problem: SplinePathProblem, run: Any, particles: int) -> list[tuple]:
    """Distinct route classes of VPSO's best, then of its population by value: the order in
    which ``Polished`` picks its starts (``select_starts``). Each is ``(signature, origin,
    point)`` with the origin ``"best"``, ``"pbest"`` (a final personal best) or ``"init"``
    (a particle of the initial swarm: the population is the personal bests, then those)."""
    X = np.concatenate([run.x[None, :], run.population])
    f = np.concatenate([[-np.inf], run.population_fun])
    order = np.argsort(f, kind="stable")
    seen: dict[str, tuple] = {}
    for i, sig in zip(order, spline_route(problem, X[order]), strict=True):
        if sig not in seen:
            origin = "best" if i == 0 else "pbest" if i <= particles else "init"
            seen[sig] = (sig, origin, X[i])
    return list(seen.values())


def diagnose(problem: SplinePathProblem, x0: np.ndarray, settings: IpoptSettings) -> str:
    """What the polish does from one start alone (an optimal-class start of a missed run)."""
    pol = problem.polish(x0, settings)
    if not pol.success:
        return pol.message.split("(")[0].strip()
    gap = problem.metrics(pol.x)["optimality_gap"]
    return "certified, gap <= 0.2%" if gap <= 2e-3 else "certified, gap > 0.2%"


def run_scene(scn: Any, seeds: list[int], args: argparse.Namespace) -> dict[str, Any]:
    problem = SplinePathProblem(scn)
    out: dict[str, Any] = {"name": scn.name, "O": scn.n_obstacles}
    out["solvable"] = math.isfinite(problem.optimal_length)
    t0 = time.perf_counter()
    path_nlp(problem, IpoptSettings())  # the one-off NLP build, outside every plan's time
    out["build_s"] = time.perf_counter() - t0

    vpso = make_solver("vpso", iterations=ITERATIONS)
    runs = [vpso.solve(problem, rng=s) for s in seeds]  # one plan at a time: honest latency
    out["vpso"] = [spline_row(problem, r) for r in runs]

    sigs = optimal_signatures(scn)
    classes = [classes_in_order(problem, r, vpso.particles) for r in runs]
    out["n_classes"] = [len(c) for c in classes]
    out["n_classes_pbest"] = [sum(o != "init" for _, o, _ in c) for c in classes]
    out["opt_in_pop"] = [any(g in sigs for g, _, _ in c) for c in classes]
    out["opt_in_pbest"] = [any(g in sigs and o != "init" for g, o, _ in c) for c in classes]
    out["opt_in_first"] = {
        k: [any(g in sigs for g, _, _ in c[:k]) for c in classes] for k in args.routes
    }
    out["init_starts"] = {
        k: [sum(o == "init" for _, o, _ in c[:k]) for c in classes] for k in args.routes
    }
    out["vpso_opt"] = [c[0][0] in sigs for c in classes]

    for k in args.routes:
        # graph_routes=0: the swarm's own route classes only (bench_global_polish.py: the graph's)
        solver = make_solver("vpso+ipopt", iterations=ITERATIONS, routes=k, graph_routes=0)
        replayed = dataclasses.replace(solver, base=Replay(tuple(runs)))
        results = replayed.solve_many(problem, seeds)
        out[f"r{k}"] = [spline_row(problem, r, r.extra["polish_accepted"]) for r in results]
        out[f"r{k}_starts"] = [r.extra["polish_starts"] for r in results]
        both = zip(out[f"r{k}"], results, runs, out["vpso"], classes, strict=True)
        for row, r, run, base, c in both:
            kept = re.search(r"start (\d+) of", r.extra["polish_reason"])
            j = int(kept.group(1)) if kept else 1
            how = f"polished from start {j} ({c[j - 1][1]})"
            if not r.extra["polish_accepted"]:
                how = "polish rejected, VPSO's path kept"
            vp = f"feasible, gap {pct(base.gap)}" if base.feasible else "infeasible"
            row.note = f"{scn.name} seed {run.seed}: VPSO best {vp}; {how}"

    # Runs of the default that missed although an optimal class was among their starts:
    # polish that start alone to see why.
    settings = IpoptSettings(routes=args.default)
    out["missed"] = []
    for row, c in zip(out[f"r{args.default}"], classes, strict=True):
        hits = [(o, x) for g, o, x in c[: args.default] if g in sigs]
        if hits and not (row.certified and row.gap <= 2e-3):
            out["missed"].append((hits[0][0], diagnose(problem, hits[0][1], settings)))

    graph = make_solver("graph+ipopt", k=4, routes=4)
    path_nlp(problem, graph.settings)
    out["graph"] = [
        spline_row(problem, r, r.extra["polish_accepted"])
        for r in (graph.solve(problem, rng=s) for s in seeds[: args.graph_seeds])
    ]
    for budget in args.budgets:
        bit = make_solver("ompl-bitstar", time_limit=budget)
        out[f"bit{budget:g}"] = [ompl_row(problem, bit.solve(problem, rng=s)) for s in seeds]
    return out


# ----------------------------------------------------------------------------- tables


def pct(x: float, digits: int = 2) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{100 * x:.{digits}f}%"


def summary(rows: list[Row]) -> dict[str, float]:
    gaps = [r.gap for r in rows if r.feasible]
    times = [r.time_s for r in rows]
    nan = math.nan
    return {
        "n": len(rows),
        "feasible": float(np.mean([r.feasible for r in rows])) if rows else nan,
        "certified": float(np.mean([r.certified for r in rows])) if rows else nan,
        "gap_med": statistics.median(gaps) if gaps else nan,
        "gap_p90": float(np.percentile(gaps, 90)) if gaps else nan,
        "gap_max": max(gaps) if gaps else nan,
        "within_0.2": float(np.mean([r.feasible and r.gap <= 2e-3 for r in rows])) if rows else nan,
        "within_2": float(np.mean([r.feasible and r.gap <= 2e-2 for r in rows])) if rows else nan,
        "t_med": statistics.median(times) if times else nan,
        "t_p90": float(np.percentile(times, 90)) if times else nan,
        "t_max": max(times) if times else nan,
    }


def cols(cells: list[str], widths: list[int]) -> str:
    """Cells right-aligned in their widths (left-aligned for a negative width)."""
    return "".join(
        f"{c:<{-w}}" if w < 0 else f"{c:>{w}}" for c, w in zip(cells, widths, strict=True)
    )


def table(head: list[str], widths: list[int], rows: list[list[str]]) -> None:
    line = cols(head, widths)
    print(line)
    print("-" * len(line))
    for cells in rows:
        print(cols(cells, widths), flush=True)


def method_keys(args: argparse.Namespace) -> list[tuple[str, str]]:
    keys = [(f"r{k}", f"vpso+ipopt r={k}") for k in args.routes]
    keys += [("graph", "graph+ipopt k=4 r=4"), ("vpso", f"vpso ({ITERATIONS} it)")]
    keys += [(f"bit{b:g}", f"BIT* {b:g} s") for b in args.budgets]
    return keys


def scene_line(res: dict[str, Any], args: argparse.Namespace) -> list[str]:
    cells = [res["name"][:14], str(res["O"])]
    for key in [f"r{k}" for k in args.routes] + ["graph", "vpso"]:
        s = summary(res[key])
        cells += [f"{s['certified' if key != 'vpso' else 'feasible']:.0%}", pct(s["gap_med"])]
    s = summary(res[f"bit{args.budgets[-1]:g}"])
    cells += [f"{s['feasible']:.0%}", pct(s["gap_med"])]
    cells += [f"{statistics.median(res['n_classes']):.0f}", f"{np.mean(res['opt_in_pop']):.0%}"]
    cells += [f"{np.mean(res['vpso_opt']):.0%}"]
    cells += [pct(summary(res[f"r{args.default}"])["gap_max"])]
    cells += [f"{statistics.median(r.time_s for r in res[f'r{args.default}']):.2f}"]
    return cells


def feasible_first(seeds: int, names: list[str]) -> dict[str, dict[str, list[Row]]]:
    """VPSO with the paper's and the feasible-first fitness on the shipped scenes."""
    vpso = make_solver("vpso", iterations=ITERATIONS)
    out: dict[str, dict[str, list[Row]]] = {}
    for name in names:
        scn = load_scenario(name)
        out[name] = {}
        for fitness in ("paper", "feasible-first"):
            problem = SplinePathProblem(scn, fitness=fitness)
            runs = vpso.solve_many(problem, list(range(seeds)))
            out[name][fitness] = [spline_row(problem, r) for r in runs]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 generated scenes, 3 seeds")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--generated", type=int, default=20)
    ap.add_argument("--routes", type=int, nargs="+", default=[1, 2, 3, 4, 8])
    ap.add_argument("--graph-seeds", type=int, default=3, help="graph+ipopt is deterministic")
    ap.add_argument("--budgets", type=float, nargs="+", default=[0.1, 1.0])
    ap.add_argument("--ff-seeds", type=int, default=30, help="seeds of the fitness study")
    args = ap.parse_args()
    if args.quick:
        args.seeds, args.generated, args.ff_seeds = 3, 4, 10
    args.default = IpoptSettings().routes
    if args.default not in args.routes:
        args.routes = sorted({*args.routes, args.default})
    seeds = list(range(args.seeds))
    all_scenes = scenes(args.generated)
    print(
        f"{len(all_scenes)} scenes x {len(seeds)} seeds; VPSO {ITERATIONS} iterations; "
        f"IpoptSettings().routes = {args.default}; routes tried {args.routes}; "
        f"graph+ipopt on {min(args.graph_seeds, len(seeds))} seed(s); BIT* {args.budgets} s"
    )
    print()
    print(
        "Per scene: 'ok' = certified (polish accepted and feasible) for the polished solvers, "
        "feasible for VPSO and BIT*; 'gap' = median optimality gap of feasible runs; "
        "'cls' = median distinct route classes in VPSO's population; 'opt@pop' = runs whose "
        "population holds an optimal class; 'opt@best' = runs whose VPSO best is in one; "
        f"'max r{args.default}' = worst gap and "
        f"'t r={args.default}' = median seconds per plan of vpso+ipopt r={args.default}."
    )
    head = ["scene", "O"]
    widths = [-14, 3]
    for k in args.routes:
        head += [f"ok r{k}", f"gap r{k}"]
        widths += [7, 8]
    head += ["ok gr", "gap gr", "ok vp", "gap vp", "ok bit", "gap bit", "cls", "opt@pop"]
    widths += [7, 8, 7, 8, 7, 8, 5, 8]
    head += ["opt@best", f"max r{args.default}", f"t r={args.default}"]
    widths += [9, 8, 7]
    results = []
    line = cols(head, widths)
    print(line)
    print("-" * len(line))
    t_all = time.perf_counter()
    for scn in all_scenes:
        res = run_scene(scn, seeds, args)
        results.append(res)
        cells = scene_line(res, args)
        print(cols(cells, widths), flush=True)
    solvable = [res for res in results if res["solvable"]]
    builds = [res["build_s"] for res in results]
    print(
        f"(scenes with a feasible path: {len(solvable)} of {len(results)}; NLP build once per "
        f"scene, median {statistics.median(builds):.2f} s, not in the plan times; "
        f"{time.perf_counter() - t_all:.0f} s in all)"
    )

    print()
    print("All runs on scenes with a feasible path (gaps over feasible runs; times per plan):")
    rows_of = {key: [r for res in solvable for r in res[key]] for key, _ in method_keys(args)}
    cells = []
    for key, label in method_keys(args):
        s = summary(rows_of[key])
        cells.append(
            [label, str(s["n"]), pct(s["feasible"], 1), pct(s["certified"], 1)]
            + [pct(s["gap_med"], 3), pct(s["gap_p90"]), pct(s["gap_max"])]
            + [pct(s["within_0.2"], 1), pct(s["within_2"], 1)]
            + [f"{s['t_med']:.3f}", f"{s['t_p90']:.3f}", f"{s['t_max']:.2f}"]
        )
    table(
        ["method", "runs", "feasible", "certified", "gap med", "gap p90", "gap max"]
        + ["<=0.2%", "<=2%", "t med s", "t p90 s", "t max s"],
        [-22, 6, 10, 10, 10, 9, 9, 8, 8, 9, 9, 9],
        cells,
    )
    print("('<=0.2%', '<=2%': runs, of all, that are feasible and within that gap)")
    worst = sorted((r for r in rows_of[f"r{args.default}"] if r.feasible), key=lambda r: -r.gap)
    print(f"Worst feasible runs of vpso+ipopt r={args.default}:")
    for r in worst[:6]:
        print(f"  gap {pct(r.gap):>7}  {r.note}")

    print()
    print("Route classes: how often the optimal class was within reach of the polish")
    n_cls = [n for res in solvable for n in res["n_classes"]]
    print(
        f"distinct classes in VPSO's population (40 points): median {statistics.median(n_cls):.0f}"
        f", min {min(n_cls)}, max {max(n_cls)}; runs with 1 class {np.mean(np.equal(n_cls, 1)):.0%}"
        f", <= 2 classes {np.mean(np.less_equal(n_cls, 2)):.0%}"
    )
    opt_pop = np.mean([v for res in solvable for v in res["opt_in_pop"]])
    opt_best = np.mean([v for res in solvable for v in res["vpso_opt"]])
    cells = []
    for k in args.routes:
        reach = np.mean([v for res in solvable for v in res["opt_in_first"][k]])
        rows = rows_of[f"r{k}"]
        near = np.mean([r.certified and r.gap <= 2e-3 for r in rows])
        starts = statistics.mean(n for res in solvable for n in res[f"r{k}_starts"])
        cells.append([f"r={k}", f"{starts:.2f}", f"{reach:.0%}", f"{near:.0%}"])
    opt_pbest = np.mean([v for res in solvable for v in res["opt_in_pbest"]])
    n_pb = [n for res in solvable for n in res["n_classes_pbest"]]
    print(
        f"distinct classes among VPSO's best and final personal bests: median "
        f"{statistics.median(n_pb):.0f}, max {max(n_pb)}; runs with 1 class "
        f"{np.mean(np.equal(n_pb, 1)):.0%}, <= 2 classes {np.mean(np.less_equal(n_pb, 2)):.0%}"
    )
    print(
        f"optimal class in the population: {opt_pop:.0%} of runs; among the best and personal "
        f"bests: {opt_pbest:.0%}; VPSO's best in it: {opt_best:.0%}"
    )
    for k in args.routes:
        n_init = sum(n for res in solvable for n in res["init_starts"][k])
        n_all = sum(n for res in solvable for n in res[f"r{k}_starts"])
        cells[args.routes.index(k)].append(f"{n_init / n_all:.0%}")
    table(
        ["routes", "starts", "opt class in starts", "certified, gap <= 0.2%", "from init"],
        [-8, 8, 21, 24, 11],
        cells,
    )
    missed = [m for res in solvable for m in res["missed"]]
    print(
        f"r={args.default} runs that missed 0.2% with an optimal class among their starts: "
        f"{len(missed)}; that start polished alone gives:"
    )
    tally: dict[tuple, int] = {}
    for m in missed:
        tally[m] = tally.get(m, 0) + 1
    for (origin, what), n in sorted(tally.items(), key=lambda kv: -kv[1]):
        print(f"  {n:3d} x start from {origin:5s}: {what}")

    names = list_scenarios()
    print()
    print(f"Fitness: VPSO ({ITERATIONS} iterations), {args.ff_seeds} seeds, feasible rate (exact)")
    ff = feasible_first(args.ff_seeds, names)
    cells = []
    for name in names:
        p, f = summary(ff[name]["paper"]), summary(ff[name]["feasible-first"])
        cells.append(
            [name, pct(p["feasible"], 0), pct(p["gap_med"]), pct(f["feasible"], 0)]
            + [pct(f["gap_med"])]
        )
    table(["scene", "paper ok", "paper gap", "ff ok", "ff gap"], [-14, 10, 11, 10, 10], cells)

    # ------------------------------------------------------------------ targets
    d = summary(rows_of[f"r{args.default}"])
    b1 = summary(rows_of[f"bit{args.budgets[-1]:g}"])
    ffc = summary(ff["cluttered"]["feasible-first"]) if "cluttered" in ff else None
    targets = [
        (f"vpso+ipopt r={args.default}: certified where a path exists", ">= 98%",
         pct(d["certified"], 1), d["certified"] >= 0.98),
        (f"vpso+ipopt r={args.default}: median gap", "<= 0.2%", pct(d["gap_med"], 3),
         d["gap_med"] <= 2e-3),
        (f"vpso+ipopt r={args.default}: worst gap", "<= 2%", pct(d["gap_max"]),
         d["gap_max"] <= 2e-2),
        (f"vpso+ipopt r={args.default}: median time per plan", "<= 0.5 s",
         f"{d['t_med']:.3f} s", d["t_med"] <= 0.5),
        (f"beat BIT* {args.budgets[-1]:g} s on median gap", f"< {pct(b1['gap_med'], 3)}",
         pct(d["gap_med"], 3), d["gap_med"] < b1["gap_med"]),
        (f"beat BIT* {args.budgets[-1]:g} s on median time", f"< {b1['t_med']:.3f} s",
         f"{d['t_med']:.3f} s", d["t_med"] < b1["t_med"]),
    ]  # fmt: skip
    if ffc is not None:
        targets.append(
            ("feasible-first VPSO on cluttered: feasible", ">= 95%", pct(ffc["feasible"], 1),
             ffc["feasible"] >= 0.95)
        )  # fmt: skip
    print()
    print("Summary of the targets")
    table(
        ["target", "wanted", "measured", "status"],
        [-52, 12, 12, 8],
        [[t, w, m, "met" if ok else "MISSED"] for t, w, m, ok in targets],
    )


if __name__ == "__main__":
    main()
