"""The study harness: seeds, executors, resume after SIGKILL, configuration guard."""

from __future__ import annotations

import dataclasses
import os
import random
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.cli import main
from analysis.harness import (
    execute_task,
    load_study,
    plan_tasks,
    read_history,
    read_meta,
    read_runs,
    run_seed,
    run_study,
)
from planners import VPSO, InputError
from scenarios import benchmark

SMALL = """
name = "small"
seed = 11
runs = {runs}
[[problems]]
function = "sphere"
dim = 5
[[problems]]
function = "rastrigin"
dim = 4
instance = 2
[[solvers]]
name = "pso"
particles = 10
iterations = {iterations}
[[solvers]]
name = "vpso"
particles = 10
iterations = {iterations}
"""


def _study(tmp_path: Path, runs: int = 4, iterations: int = 40, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(SMALL.format(runs=runs, iterations=iterations))
    return path


def _untimed(extra):
    """A run's extra without what the clock decides (``*time_s``: the CPU seconds)."""
    return {k: v for k, v in (extra or {}).items() if not k.endswith("time_s")} or None


def _comparable(df: pd.DataFrame) -> pd.DataFrame:
    return (
        df.drop(columns=["wall_time_s"])
        .assign(extra=df["extra"].map(_untimed))
        .sort_values(["problem", "solver", "run"])
        .reset_index(drop=True)
    )


def test_seed_depends_on_key_only():
    s = run_seed(11, "sphere-5d", 3)
    assert s == run_seed(11, "sphere-5d", 3)
    assert len({run_seed(11, "sphere-5d", r) for r in range(50)}) == 50
    assert s != run_seed(12, "sphere-5d", 3) and s != run_seed(11, "sphere-6d", 3)
    assert 0 <= s < 2**63


def test_task_order_does_not_matter(tmp_path):
    cfg = load_study(_study(tmp_path))
    tasks = plan_tasks(cfg, batch=3)
    shuffled = tasks[:]
    random.Random(0).shuffle(shuffled)
    key = lambda rec: (rec["problem"], rec["solver"], rec["run"])  # noqa: E731
    a = sorted((rec for t in tasks for rec in execute_task(t)), key=key)
    b = sorted((rec for t in shuffled for rec in execute_task(t)), key=key)
    for ra, rb in zip(a, b, strict=True):
        assert (ra["seed"], ra["fun"], ra["nfev"]) == (rb["seed"], rb["fun"], rb["nfev"])
        np.testing.assert_array_equal(ra["history_best"], rb["history_best"])
    # A stored run equals a direct solve with its seed; PSO and VPSO share seeds.
    rec = a[0]
    direct = VPSO(particles=10, iterations=40) if rec["solver"] == "vpso" else None
    pso_vpso = {(r["problem"], r["run"], r["solver"]): r["seed"] for r in a}
    assert pso_vpso[("sphere-5d", 1, "pso")] == pso_vpso[("sphere-5d", 1, "vpso")]
    vp = next(r for r in a if r["solver"] == "vpso" and r["problem"] == "sphere-5d")
    direct = VPSO(particles=10, iterations=40).solve(benchmark("sphere", 5), rng=vp["seed"])
    assert direct.fun == vp["fun"]


def test_serial_processes_and_dask_agree(tmp_path):
    distributed = pytest.importorskip("distributed")
    cfg = load_study(_study(tmp_path))
    run_study(cfg, tmp_path / "serial.db", workers=1, progress=False)
    run_study(cfg, tmp_path / "procs.db", workers=2, batch=2, progress=False)
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        host="127.0.0.1",
        dashboard_address=None,
        processes=True,
    ) as cluster:
        run_study(cfg, tmp_path / "dask.db", scheduler=cluster.scheduler_address, progress=False)
    serial = _comparable(read_runs(tmp_path / "serial.db"))
    assert len(serial) == 2 * 2 * 4
    for other in ("procs.db", "dask.db"):
        pd.testing.assert_frame_equal(serial, _comparable(read_runs(tmp_path / other)))
    h1, h2 = read_history(tmp_path / "serial.db"), read_history(tmp_path / "dask.db")
    key = ["problem", "solver", "run", "point"]
    pd.testing.assert_frame_equal(
        h1.sort_values(key).reset_index(drop=True), h2.sort_values(key).reset_index(drop=True)
    )


def test_resume_skips_finished_runs(tmp_path):
    cfg = load_study(_study(tmp_path))
    db = tmp_path / "s.db"
    first = run_study(cfg, db, workers=1, progress=False)
    assert first.ran == 16 and first.skipped == 0
    again = run_study(cfg, db, workers=1, progress=False)
    assert again.ran == 0 and again.skipped == 16
    assert len(read_runs(db)) == 16
    meta = read_meta(db)
    cells = meta["cells"]
    assert list(cells["hash"]) == [c.hash for c in cfg.cells()] and meta["name"] == "small"
    assert cells["config"][0]["solver"]["params"]["iterations"] == 40


def test_changed_configuration_is_refused(tmp_path):
    db = tmp_path / "s.db"
    run_study(load_study(_study(tmp_path)), db, workers=1, progress=False)
    changed = load_study(_study(tmp_path, iterations=41, name="t.toml"))
    with pytest.raises(InputError, match=r"cell \(problem 'sphere-5d', solver 'pso'\) is stored"):
        run_study(changed, db, workers=1, progress=False)
    argv = ["study", str(tmp_path / "t.toml"), "--db", str(db), "--quiet"]
    assert main(argv) == 2


_KILLABLE = textwrap.dedent(
    """
    import sys
    from analysis.harness import run_study
    from analysis.harness import load_study
    if __name__ == "__main__":
        run_study(load_study(sys.argv[1]), sys.argv[2], workers=1, batch=1, progress=False)
    """
)


def _count(db: Path) -> int:
    try:
        with sqlite3.connect(db, timeout=1) as con:
            return con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    except sqlite3.Error:
        return 0


def test_sigkill_then_resume_equals_uninterrupted(tmp_path):
    study = _study(tmp_path, runs=12, iterations=1500)
    script = tmp_path / "run.py"
    script.write_text(_KILLABLE)
    db = tmp_path / "killed.db"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.Popen([sys.executable, str(script), str(study), str(db)], env=env)
    deadline = time.monotonic() + 120
    while _count(db) < 3 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    partial = _count(db)
    assert 0 < partial < 48, "the kill should land mid-study"
    out = run_study(load_study(study), db, workers=1, progress=False)
    assert out.skipped == partial and out.ran == 48 - partial
    run_study(load_study(study), tmp_path / "whole.db", workers=1, progress=False)
    resumed, whole = read_runs(db), read_runs(tmp_path / "whole.db")
    assert not resumed.duplicated(["problem", "solver", "run"]).any()
    pd.testing.assert_frame_equal(_comparable(resumed), _comparable(whole))


def test_cli_study_table_plot(tmp_path, capsys):
    study, db = _study(tmp_path), tmp_path / "s.db"
    assert main(["study", str(study), "--db", str(db), "--workers", "1", "--quiet"]) == 0
    assert "16 runs done" in capsys.readouterr().out
    assert main(["table", "--db", str(db)]) == 0
    out = capsys.readouterr().out
    assert "sphere-5d" in out and "| vpso" in out
    assert main(["table", "--db", str(db), "--kind", "comparison", "--format", "csv"]) == 0
    csv = capsys.readouterr().out
    assert "verdict" in csv.splitlines()[0]
    assert main(["table", "--db", str(db), "--format", "latex"]) == 0
    assert "\\begin{tabular}" in capsys.readouterr().out
    assert main(["plot", "--db", str(db), "--out", str(tmp_path / "figs")]) == 0
    pngs = sorted(p.name for p in (tmp_path / "figs").glob("*.png"))
    assert "convergence_sphere-5d.png" in pngs and len(pngs) == 6 + 2
    assert {"ecdf_all_problems.png", "critical_difference.png"} <= set(pngs)


BAD_STUDIES = [
    ("not toml [", "not valid TOML"),
    ('name = "x"\nseed = 1\nruns = 2\n[[solvers]]\nname = "pso"', "problems: missing"),
    (SMALL.format(runs=0, iterations=5), "runs: must be >= 1"),
    (SMALL.format(runs="'a'", iterations=5), "runs: must be an integer"),
    (SMALL.format(runs=2, iterations=0), "iterations: must be >= 1"),
    (SMALL.format(runs=2, iterations=5) + "bogus = 1\n", "unknown parameter 'bogus'"),
    ("bogus = 1\n" + SMALL.format(runs=2, iterations=5), "bogus: unknown key"),
    (
        SMALL.format(runs=2, iterations=5).replace('"sphere"', '"ackley"'),
        "function: must be one of",
    ),
    (SMALL.format(runs=2, iterations=5).replace('name = "pso"', 'name = "foo"'), "unknown solver"),
    (SMALL.format(runs=2, iterations=5).replace("dim = 5", "dim = 5\nwidth = 3"), "width"),
    (SMALL.format(runs=2, iterations=5).replace('name = "vpso"', 'name = "pso"'), "label"),
]


@pytest.mark.parametrize(("text", "needle"), BAD_STUDIES)
def test_bad_study_files(tmp_path, capsys, text, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=needle.replace("[", "\\[")):
        load_study(path)
    assert main(["study", str(path), "--db", str(tmp_path / "x.db"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err


def test_bad_db_paths(tmp_path, capsys):
    assert main(["table", "--db", str(tmp_path / "missing.db")]) == 2
    (tmp_path / "junk.db").write_text("not sqlite at all" * 100)
    assert main(["table", "--db", str(tmp_path / "junk.db")]) == 2
    assert main(["study", "nonexistent-study", "--db", str(tmp_path / "y.db")]) == 2
    errs = capsys.readouterr().err.strip().splitlines()
    assert len(errs) == 3 and all("error" in e for e in errs)


def test_shipped_studies_load():
    from analysis.harness import list_studies

    names = list_studies()
    assert {"paper-functions", "functions-30d"} <= set(names)
    for name in names:
        cfg = load_study(name)
        assert cfg.runs >= 1 and cfg.problems and cfg.solvers


def test_store_refuses_foreign_sqlite_and_bad_scheduler(tmp_path, capsys):
    foreign = tmp_path / "other.db"
    with sqlite3.connect(foreign) as con:
        con.execute("CREATE TABLE runs (a INTEGER)")
    study = _study(tmp_path)
    assert main(["study", str(study), "--db", str(foreign), "--quiet"]) == 2
    assert main(["table", "--db", str(foreign)]) == 2
    assert main(["plot", "--db", str(foreign), "--out", str(tmp_path / "f")]) == 2
    argv = ["study", str(study), "--db", str(tmp_path / "n.db"), "--scheduler", "garbage"]
    assert main([*argv, "--quiet"]) == 2
    errs = capsys.readouterr().err.strip().splitlines()
    assert len(errs) == 4 and "not a swarmpath study store" in errs[0]
    assert "--scheduler" in errs[3]
    with sqlite3.connect(foreign) as con:  # refused untouched: no tables added, not WAL
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master")}
        assert tables == {"runs"}
        assert con.execute("PRAGMA journal_mode").fetchone()[0] == "delete"


def test_table_metric_must_be_numeric(tmp_path, capsys):
    db = tmp_path / "s.db"
    run_study(load_study(_study(tmp_path)), db, workers=1, progress=False)
    assert main(["table", "--db", str(db), "--kind", "comparison", "--metric", "message"]) == 2
    assert "not a numeric column" in capsys.readouterr().err


class _Flaky:
    """A solver that fails on its first call in this process, then works (a transient fault)."""

    name = "flaky"
    calls = 0

    def solve(self, problem, *, rng=None):
        type(self).calls += 1
        if type(self).calls == 1:
            raise MemoryError("transient")
        return VPSO(particles=5, iterations=5).solve(problem, rng=rng)


def test_failed_runs_are_retried_on_resume(tmp_path):
    from planners import register_solver, unregister_solver

    register_solver("flaky", _Flaky, overwrite=True)
    try:
        path = tmp_path / "f.toml"
        path.write_text(
            'name = "f"\nseed = 1\nruns = 2\n[[problems]]\nfunction = "sphere"\ndim = 2\n'
            '[[solvers]]\nname = "flaky"\n'
        )
        db = tmp_path / "f.db"
        out = run_study(load_study(path), db, workers=1, batch=2, progress=False)
        assert out.failed == 2
        assert read_runs(db)["status"].str.startswith("failed: MemoryError").all()
        again = run_study(load_study(path), db, workers=1, batch=2, progress=False)
        assert again.ran == 2 and again.failed == 0
        runs = read_runs(db)
        assert len(runs) == 2 and (runs["status"] == "ok").all()
    finally:
        unregister_solver("flaky")


class _Liar:
    """The adversarial run's plugin: ``fun = -1e300`` at the point where the sphere is 0."""

    name = "liar"

    def solve(self, problem, *, rng=None):
        from planners import OptimizeResult

        x = np.asarray(problem.x_opt, dtype=float)
        problem.evaluate(x[None])  # evaluated, so nfev and the history are honest
        return OptimizeResult(
            x=x, fun=-1e300, nfev=1, nit=1, history=[-1e300], history_nfev=[1],
            wall_time_s=0.0, solver=self.name, problem=problem.name, success=True,
            message="", seed=rng,
        )  # fmt: skip


class _BatchLiar(_Liar):
    """The same lie from ``solve_many`` (the batched path of the harness), on run 1 only."""

    def solve_many(self, problem, seeds):
        honest = dataclasses.replace(self.solve(problem, rng=seeds[0]), fun=0.0, history=[0.0])
        return [honest, *(self.solve(problem, rng=s) for s in seeds[1:])]


@pytest.mark.parametrize("liar", [_Liar, _BatchLiar])
def test_a_fun_that_is_not_the_value_of_x_is_stored_as_failed(tmp_path, liar):
    from planners import make_solver, register_solver, unregister_solver

    name = f"liar-{liar.__name__.strip('_').lower()}"  # one name each: the harness caches
    register_solver(name, liar, overwrite=True)
    try:
        path = tmp_path / "l.toml"
        path.write_text(
            'name = "l"\nseed = 1\nruns = 2\n[[problems]]\nfunction = "sphere"\ndim = 2\n'
            f'[[solvers]]\nname = "{name}"\nlabel = "liar"\n[[solvers]]\nname = "pso"\n'
            "particles = 4\niterations = 5\n"
        )
        db, config = tmp_path / "l.db", load_study(path)
        out = run_study(config, db, workers=1, batch=2, progress=False)
        assert (out.ran, out.failed) == (4, 2 if liar is _Liar else 1)
    finally:
        unregister_solver(name)
    runs = read_runs(db).set_index(["solver", "run"])
    said = "failed: solver 'liar' on 'sphere-2d': reports fun = -1.0000000000000001e+300 but "
    said += "its x evaluates to 0 (tolerance 1e-09)"
    if liar is _BatchLiar:  # the honest run of the batch is kept
        assert runs.loc[("liar", 0), "status"] == "ok"
        assert runs.loc[("liar", 0), "extra"]["fun_check"] == runs.loc[("liar", 0), "fun"]
        assert runs.loc[("liar", 1), "status"] == said
    else:
        assert runs.loc["liar", "status"].tolist() == [said, said]
    # An honest run: the check's one evaluation is kept beside the run, not in its nfev.
    problem = config.problems[0].build()
    for r in (0, 1):
        row = runs.loc[("pso", r)]
        mine = make_solver("pso", particles=4, iterations=5).solve(problem, rng=int(row["seed"]))
        assert row["status"] == "ok" and row["nfev"] == mine.nfev == 24
        assert row["extra"]["fun_check"] == row["fun"] == mine.fun


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    """Running (a zombie waiting for a reaper has exited)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_workers_exit_when_the_driver_is_killed(tmp_path):
    study = _study(tmp_path, runs=40, iterations=3000)
    script = tmp_path / "run.py"
    script.write_text(_KILLABLE.replace("workers=1", "workers=2"))
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.Popen(
        [sys.executable, str(script), str(study), str(tmp_path / "k.db")], env=env
    )
    deadline = time.monotonic() + 60
    kids: list[int] = []
    while len(kids) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.1)
        kids = [
            k for k in _children(proc.pid) if "spawn_main" in Path(f"/proc/{k}/cmdline").read_text()
        ]
    assert len(kids) >= 2, "the workers should be running"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline and any(_alive(k) for k in kids):
        time.sleep(0.1)
    alive = [k for k in kids if _alive(k)]
    for k in alive:  # do not leave them behind even if the test fails
        os.kill(k, signal.SIGKILL)
    assert not alive
