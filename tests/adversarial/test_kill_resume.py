"""A study killed at any point resumes to the store an uninterrupted study writes: the same
runs, values and histories, bit for bit on this machine (the runs' seeds come from their
keys, not from the order, the batch or the executor).

Twenty kill points drawn from a seeded generator (replayable), half on a serial study and
half on two workers: a point is "after k runs were stored, plus a short delay". The killed
driver is this test process forked (it has imported everything already: a fresh
interpreter would only add a second of start-up to each case); its pool workers are spawned
as ``swarmpath study`` spawns them.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time

import numpy as np
import pandas as pd
import pytest

from analysis.harness import load_study, read_history, read_runs, run_study
from tests._procs import descendants, stored_runs, wait_gone

STUDY = """
name = "resumed"
seed = 5
runs = 6
[[problems]]
function = "sphere"
dim = 4
[[problems]]
function = "rastrigin"
dim = 3
[[solvers]]
name = "pso"
particles = 8
iterations = 3000
[[solvers]]
name = "vpso"
particles = 8
iterations = 3000
"""
TOTAL = 24  # 2 problems x 2 solvers x 6 runs


def _points() -> list[tuple[int, int, float]]:
    """(workers, runs stored before the kill, extra delay in seconds): 10 serial, 10 on 2."""
    rng = np.random.default_rng(20261225)
    return [
        (1 if i < 10 else 2, int(rng.integers(0, TOTAL - 6)), float(rng.uniform(0.0, 0.15)))
        for i in range(20)
    ]


def _untimed(extra) -> dict:
    return {k: v for k, v in (extra or {}).items() if not k.endswith(("time_s", "build_s"))}


def _content(db) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The store without what the clock decides."""
    runs = read_runs(db)
    runs = runs.drop(columns=["wall_time_s"]).assign(extra=runs["extra"].map(_untimed))
    keys = ["problem", "solver", "run"]
    hist = read_history(db).sort_values([*keys, "nfev"]).reset_index(drop=True)
    return runs.sort_values(keys).reset_index(drop=True), hist


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reference")
    (folder / "s.toml").write_text(STUDY)
    run_study(load_study(folder / "s.toml"), folder / "s.db", workers=1, progress=False)
    return _content(folder / "s.db")


def _drive(study: str, db: str, workers: int) -> None:
    """The killed driver: the study, as ``swarmpath study`` runs it."""
    run_study(load_study(study), db, workers=workers, progress=False)
    os._exit(0)


@pytest.mark.parametrize(("workers", "after", "delay"), _points())
def test_kill_resume(workers, after, delay, reference, tmp_path, cli, capsys):
    study, db = tmp_path / "s.toml", tmp_path / "s.db"
    study.write_text(STUDY)
    driver = multiprocessing.get_context("fork").Process(
        target=_drive, args=(str(study), str(db), workers)
    )
    driver.start()
    kids: set[int] = set()
    try:
        t0 = time.monotonic()
        while stored_runs(db) < after and driver.is_alive() and time.monotonic() - t0 < 120:
            time.sleep(0.01)
        time.sleep(delay)
        kids = descendants(driver.pid)
        os.kill(driver.pid, signal.SIGKILL)
        driver.join(30)
        left, _ = wait_gone(kids, 30)
        assert not left, "workers outlived the killed study"
    finally:
        for pid in kids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    killed_at = stored_runs(db)
    argv = ["study", str(study), "--db", str(db), "--workers", "1", "--quiet"]
    assert cli(argv) == 0, capsys.readouterr().err
    runs, hist = _content(db)
    print(f"killed after {killed_at} of {TOTAL} runs (workers {workers}); resumed identical")
    pd.testing.assert_frame_equal(runs, reference[0])
    pd.testing.assert_frame_equal(hist, reference[1])
