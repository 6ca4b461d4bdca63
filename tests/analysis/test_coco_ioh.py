"""The COCO-style numbers of ``analysis.evidence._coco`` against ``iohinspector`` on the
data ``swarmpath export --format ioh`` writes from the same store: ERT per target (and
its success counts), the target-based runtime ECDF and iohinspector's own ECDF (a
continuum of log-uniform targets), each to 1e-12."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import polars as pl
import pytest

iohinspector = pytest.importorskip("iohinspector")
pytest.importorskip("ioh")

from iohinspector.align import align_data  # noqa: E402
from iohinspector.metrics import aggregate_running_time, get_data_ecdf  # noqa: E402
from iohinspector.metrics.utils import get_sequence  # noqa: E402

from analysis.cli import main  # noqa: E402
from analysis.evidence._coco import (  # noqa: E402
    TARGETS,
    ecdf_table,
    ert_table,
    hitting_times,
    log_target_share,
    suite_data,
)
from analysis.harness import load_results, load_study, run_study  # noqa: E402

STUDY = """
name = "coco-small"
seed = 4
runs = 2
max_nfev = 400
{problems}
[[solvers]]
name = "pso"
particles = 10
[[solvers]]
name = "vpso"
particles = 10
[[solvers]]
name = "cmaes"
"""
PROBLEMS = "".join(
    f'[[problems]]\nbbob = "f{f}"\ndim = 3\ninstance = {i}\n' for f in (1, 3, 8) for i in (1, 2)
)
BUDGET = 400
BUDGETS = [1, 2, 5, 10, 33, 100, 250, 399, 400]


def load_ioh_folders(folders: list[Path]) -> tuple[object, pd.DataFrame]:
    """iohinspector's data (polars) and overview (pandas) of exported or logged folders
    (each holding one folder per algorithm)."""
    dm = iohinspector.DataManager()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a file iohinspector skips warns: fail instead
        for folder in folders:
            for sub in sorted(p for p in folder.iterdir() if p.is_dir()):
                dm.add_folder(str(sub))
    return dm.load(monotonic=True, include_meta_data=True), dm.overview.to_pandas()


def first_hits(data, targets) -> pd.DataFrame:
    """iohinspector's fixed-target alignment: per run (data_id) and target the first
    evaluation with raw_y <= target (inf: never)."""
    cols = ["data_id", "algorithm_name", "function_id", "dimension"]
    aligned = align_data(
        data, np.sort(targets), group_cols=cols, x_col="raw_y", y_col="evaluations"
    )
    return aligned.select([*cols, "raw_y", "evaluations"]).to_pandas()


def check_against_iohinspector(results, folder: Path, budget: int, suffix: str = "") -> int:
    """Every comparison of the module docstring; returns the number of values compared.
    iohinspector's algorithms are the stores' solver labels followed by ``suffix``."""
    runs, hist = suite_data(results)
    data, over = load_ioh_folders([folder])
    if suffix:
        name = pl.col("algorithm_name").str.strip_suffix(suffix)
        data = data.with_columns(name)
        over = over.assign(algorithm_name=over["algorithm_name"].str.removesuffix(suffix))
    assert len(over) == len(runs) and over["data_id"].is_unique
    compared = 0
    # ERT at iohinspector's own 50 targets: every solver through the alignment and each
    # run's evaluations; solvers that spent every run's budget also through its ERT.
    seq = get_sequence(1e-8, 1e2, 50, scale_log=True)
    ert = ert_table(hitting_times(runs, hist, seq), n_boot=10)
    key = ["solver", "function_id", "dim", "target"]
    ours = ert.set_index(key).sort_index()
    al = first_hits(data, seq).merge(over[["data_id", "evals"]], on="data_id")
    al = al.assign(ok=np.isfinite(al["evaluations"]))
    al["charged"] = np.where(al["ok"], al["evaluations"], al["evals"])
    g = al.groupby(["algorithm_name", "function_id", "dimension", "raw_y"])
    ref = pd.DataFrame({"s": g["charged"].sum(), "k": g["ok"].sum()})
    ref = (ref["s"] / ref["k"]).where(ref["k"] > 0, np.inf).rename_axis(key).sort_index()
    assert (
        len(ref) == len(ours) == len(seq) * runs.groupby(["solver", "function_id", "dim"]).ngroups
    )
    np.testing.assert_allclose(ours["ert"], ref.reindex(ours.index), rtol=1e-12, atol=0)
    compared += len(ref)
    full = runs.groupby("solver")["nfev"].min().eq(budget)
    assert full.sum() >= 2  # pso and vpso spend the whole budget
    ioh = (
        aggregate_running_time(
            data,
            free_vars=["algorithm_name", "function_id", "dimension"],
            f_min=1e-8,
            f_max=1e2,
            eval_max=budget,
        )
        .set_index(["algorithm_name", "function_id", "dimension", "raw_y"])
        .rename_axis(key)
    )
    for solver in full[full].index:
        mine = ours.loc[solver]
        theirs = ioh.loc[solver].reindex(mine.index)
        np.testing.assert_allclose(mine["ert"], theirs["ERT"], rtol=1e-12, atol=0)
        np.testing.assert_array_equal(mine["successes"], theirs["success_count"])
        compared += len(mine)
    # The runtime ECDF over COCO's 51 targets, at fixed budgets, per solver.
    hits = hitting_times(runs, hist, TARGETS)
    ecdf = ecdf_table(hits, BUDGETS)
    ecdf = ecdf[ecdf["group"] == "all functions"].set_index(["solver", "budget"])["share"]
    al = first_hits(data, TARGETS)
    want = {
        (s, float(b)): float((g["evaluations"].to_numpy() <= b).mean())
        for s, g in al.groupby("algorithm_name")
        for b in BUDGETS
    }
    np.testing.assert_allclose(ecdf.to_numpy(), [want[k] for k in ecdf.index], rtol=0, atol=1e-12)
    compared += len(want)
    # iohinspector's ECDF: the limit for a continuum of log-uniform targets in [1e-8, 1e2].
    share = log_target_share(runs, hist, BUDGETS).set_index(["solver", "budget"])["share"]
    plain = data.select(["data_id", "algorithm_name", "evaluations", "raw_y"])
    theirs = get_data_ecdf(plain, eval_values=BUDGETS, f_min=1e-8, f_max=1e2)
    theirs = theirs.set_index(["algorithm_name", "evaluations"])["eaf"]
    np.testing.assert_allclose(share.to_numpy(), theirs.reindex(share.index), rtol=0, atol=1e-12)
    return compared + len(share)


def test_ert_and_ecdf_equal_iohinspectors(tmp_path):
    study = tmp_path / "coco.toml"
    study.write_text(STUDY.format(problems=PROBLEMS))
    db = tmp_path / "coco.db"
    assert run_study(load_study(study), db, workers=1, progress=False).failed == 0
    out = tmp_path / "ioh"
    assert main(["export", "--db", str(db), "--format", "ioh", "--out", str(out)]) == 0
    results = load_results([str(db)])
    assert check_against_iohinspector(results, out, BUDGET) > 600
    # Reached targets and failures both occur, so neither branch is vacuous.
    hits = hitting_times(*suite_data(results), TARGETS)
    assert 0.1 < np.isfinite(hits["evaluations"]).mean() < 0.9


@pytest.mark.slow
def test_the_done_when_store(tmp_path):
    """``tests/benchmarks/bench_coco.py`` on f1-f24 x 3 instances at 10-D (one run each,
    a small budget): both folders equal iohinspector's numbers, the report within 2 CPU-min."""
    root = Path(__file__).resolve().parents[2]
    cmd = [sys.executable, str(root / "tests/benchmarks/bench_coco.py"), "--runs", "1"]
    cmd += ["--budget", "400", "--workers", "1", "--dir", str(tmp_path)]
    env = {**os.environ, "PYTHONPATH": str(root)}
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=1800)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.count("equal to 1e-12") == 2 and "unique data ids" in done.stdout
    # The report's CPU seconds (a wall-clock bound would fail with the other core busy).
    cpu = float(re.search(r"suite report: [\d.]+ s wall, ([\d.]+) CPU-s", done.stdout).group(1))
    assert cpu < 120
