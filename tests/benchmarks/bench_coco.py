"""The done-when store of the COCO-style suite report: PSO, VPSO and CMA-ES on BBOB
f1-f24 x 3 instances at 10-D, exported to IOH and CSV, loaded into iohinspector beside
an ``ioh``-logged folder of the same runs (the same seeds replayed with
``ioh.logger.Analyzer`` attached), with unique data ids; the ERT and ECDFs of
``analysis.evidence._coco`` equal iohinspector's on both folders (1e-12); then the time
of ``swarmpath report bbob`` on the store (target: under 2 minutes).

Run: ``PYTHONPATH=. .venv/bin/python tests/benchmarks/bench_coco.py [--runs 3]
[--budget 2000] [--workers 2] [--dir DIR]`` (a store in DIR is resumed). Times: wall and
process CPU (the suite report runs in this process); the machine may be loaded.
"""

from __future__ import annotations

import argparse
import importlib.util
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
STUDY = """
name = "coco-bench"
seed = 2026
runs = {runs}
max_nfev = {budget}
{problems}
[[solvers]]
name = "pso"
iterations = {iterations}
[[solvers]]
name = "vpso"
iterations = {iterations}
[[solvers]]
name = "cmaes"
"""


def _checker():
    """The comparisons of ``tests/analysis/test_coco_ioh.py`` (loaded by path)."""
    spec = importlib.util.spec_from_file_location(
        "coco_ioh", HERE.parent / "analysis/test_coco_ioh.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _replay_with_ioh(config, runs: pd.DataFrame, out: Path) -> None:
    """Every stored run again from its seed, ``ioh``'s own logger on the problem; the
    algorithm is named ``LABEL@ioh`` so both folders load side by side."""
    import ioh

    from scenarios._bbob import BBOBProblem, _ioh_problem

    saved = BBOBProblem.__dict__["_call"]
    BBOBProblem._call = staticmethod(lambda p, X: np.array(p(X), dtype=float))  # no reset
    try:
        problems = [(spec, spec.build()) for spec in config.problems]
        for spec in config.solvers:
            solver, name = spec.build(), f"{spec.label}@ioh"
            logger = ioh.logger.Analyzer(root=str(out), folder_name=name, algorithm_name=name)
            for pspec, problem in problems:
                p = _ioh_problem(problem.function_id, problem.instance, problem.dim)
                p.reset()  # building the problem evaluated it (unlogged)
                p.attach_logger(logger)
                mine = runs[(runs["problem"] == pspec.name) & (runs["solver"] == spec.label)]
                for seed in mine.sort_values("run")["seed"]:
                    solver.solve(problem, rng=int(seed))
                    p.reset()
                p.detach_logger()
            logger.close()
    finally:
        BBOBProblem._call = saved


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--budget", type=int, default=2000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--dir", type=Path, default=None)
    args = ap.parse_args()
    from analysis.cli import main as cli
    from analysis.harness import load_results, load_study, read_runs, run_study

    work = args.dir or Path(tempfile.mkdtemp(prefix="bench-coco-"))
    work.mkdir(parents=True, exist_ok=True)
    problems = "".join(
        f'[[problems]]\nbbob = "f{f}"\ndim = 10\ninstance = {i}\n'
        for f in range(1, 25)
        for i in (1, 2, 3)
    )
    text = STUDY.format(runs=args.runs, budget=args.budget, problems=problems,
                        iterations=args.budget // 20 - 1)  # fmt: skip
    (work / "study.toml").write_text(text)
    config, db = load_study(work / "study.toml"), work / "store.db"
    t0, c0 = time.perf_counter(), time.process_time()
    res = run_study(config, db, workers=args.workers, progress=False)
    print(
        f"study: {res.ran} runs computed, {res.skipped} stored, "
        f"{time.perf_counter() - t0:.1f} s wall"
    )
    for fmt, out in (("ioh", work / "ours"), ("csv", work / "runs.csv")):
        assert cli(["export", "--db", str(db), "--format", fmt, "--out", str(out)]) == 0
    csv = pd.read_csv(work / "runs.csv")
    print(f"CSV export: {len(csv)} rows, columns {', '.join(csv.columns)}")
    ioh_dir = work / "ioh"
    if not ioh_dir.exists():
        t1 = time.perf_counter()
        _replay_with_ioh(config, read_runs(db), ioh_dir)
        print(f"ioh-logged replay: {time.perf_counter() - t1:.1f} s wall")
    check = _checker()
    results = load_results([str(db)])
    n = check.check_against_iohinspector(results, work / "ours", args.budget)
    print(f"ours vs iohinspector on the export: {n} values equal to 1e-12")
    # The same runs as ioh logged them: our folder's numbers under the @ioh names.
    n = check.check_against_iohinspector(results, ioh_dir, args.budget, suffix="@ioh")
    print(f"ours vs iohinspector on the ioh-logged folder: {n} values equal to 1e-12")
    both, over = check.load_ioh_folders([work / "ours", ioh_dir])
    assert over["data_id"].is_unique and len(over) == 2 * len(results.runs)
    print(f"both folders in one DataManager: {len(over)} runs, unique data ids")
    t2, c2 = time.perf_counter(), time.process_time()
    assert cli(["report", "bbob", "--db", str(db), "--out", str(work / "report")]) == 0
    wall, cpu = time.perf_counter() - t2, time.process_time() - c2
    print(f"suite report: {wall:.1f} s wall, {cpu:.1f} CPU-s (target < 120 s); in {work}")
    print(
        f"total: {time.perf_counter() - t0:.1f} s wall, {time.process_time() - c0:.1f} CPU-s here"
    )


if __name__ == "__main__":
    main()
