"""Acceptance tests: Ctrl-C (SIGINT) stops a command at once, and a study's store keeps
only correct runs; stored results do not depend on the executor.

The interrupts are real signals to ``swarmpath`` subprocesses. To land a signal inside an
IPOPT solve, IPOPT prints its iterations (``print_level = 5``) unbuffered (``stdbuf``)
and the signal is sent when they appear; to land one inside the imports of start-up, it
is sent when a package's extension module appears in the process's memory map
(``/proc/PID/maps``). No test asserts how long anything took: the timeouts only catch a
hang (the measured latencies are in docs/security.md).
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from contextlib import closing
from pathlib import Path

import pandas as pd
import pytest

from analysis.harness import load_study, read_history, read_runs, run_study
from tests._procs import STDBUF, Output, start

ROOT = Path(__file__).resolve().parents[2]
needs_stdbuf = pytest.mark.skipif(STDBUF is None, reason="needs stdbuf to see IPOPT's output")

#: Two runs of a polished path on a cluttered map, IPOPT printing its iterations.
PATH_STUDY = """
name = "interrupted-paths"
seed = 5
runs = 2
[[problems]]
scenario = "cluttered"
[[solvers]]
name = "vpso+ipopt"
particles = 10
iterations = 5
routes = 1
graph_routes = 0  # one start: run 0's IPOPT solves are its polish_rounds
retry_finer = 1  # and no retry on more splines
ipopt_options = {print_level = 5}
"""

#: Function runs long enough (~0.1 s each) that a signal lands mid-study.
FUNCTION_STUDY = """
name = "interrupted-functions"
seed = 3
runs = 8
[[problems]]
function = "sphere"
dim = 5
[[problems]]
function = "rastrigin"
dim = 4
[[solvers]]
name = "pso"
particles = 10
iterations = 2500
"""


def _swarmpath(*argv: str, unbuffered: bool = False, start_new_session: bool = False):
    return start(list(argv), ROOT, unbuffered=unbuffered, session=start_new_session)


def _in_ipopt_after(exits: int):
    """True once IPOPT iterates after ``exits`` finished solves (``EXIT:`` lines)."""

    def ready(text: bytes) -> bool:
        parts = text.split(b"EXIT:")
        return len(parts) > exits and b"iter    objective" in parts[exits]

    return ready


def _interrupt(proc: subprocess.Popen, *, group: bool = False) -> tuple[int, str, float]:
    t0 = time.monotonic()
    if group:  # Ctrl-C at a terminal: the whole process group gets SIGINT
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    return proc.returncode, proc.stderr.read().decode(), time.monotonic() - t0


def _untimed(extra: dict) -> dict:
    """A run's extra without the times (``*_time_s``, ``polish_build_s``)."""
    return {k: v for k, v in extra.items() if not k.endswith(("time_s", "build_s"))}


def _comparable(df: pd.DataFrame) -> pd.DataFrame:
    """Stored runs without what depends on the clock."""
    return (
        df.drop(columns=["wall_time_s"])
        .assign(extra=df["extra"].map(_untimed))
        .sort_values(["problem", "solver", "run"])
        .reset_index(drop=True)
    )


def _assert_only_correct_runs(db: Path, whole: Path) -> int:
    """Every run in ``db`` equals that run in ``whole``; returns how many there are."""
    part, full = _comparable(read_runs(db)), _comparable(read_runs(whole))
    key = ["problem", "solver", "run"]
    assert not part.duplicated(key).any()
    same = full.merge(part[key], on=key)
    pd.testing.assert_frame_equal(part, same)
    return len(part)


@needs_stdbuf
def test_ctrl_c_during_ipopt_stops_plan(tmp_path):
    argv = ["plan", "cluttered", "--solver", "vpso+ipopt", "--iterations", "5"]
    argv += ["--particles", "10", "--set", "routes=1", "--set", "max_iter=3000"]
    argv += ["--set", "samples_per_segment=40", "--set", "ipopt_options={print_level=5}"]
    proc = _swarmpath(*argv, "--json", str(tmp_path / "p.json"), unbuffered=True)
    out = Output(proc)
    assert out.wait_for(_in_ipopt_after(0)), out.text[-500:]
    rc, err, _ = _interrupt(proc)
    assert rc == 130, err
    assert err == "swarmpath plan: interrupted\n"
    assert b"vpso+ipopt on cluttered" not in out.text  # no result printed as if normal
    assert not (tmp_path / "p.json").exists()


@needs_stdbuf
@pytest.mark.parametrize("solves", [0, 4, 8])
def test_ctrl_c_in_the_polish_of_vpso_ipopt_stops_it(tmp_path, solves):
    # Issue 29 group 5: `plan cluttered --solver vpso+ipopt --seed 1 --set prune=false`
    # ran to the end after SIGINT, wrote its JSON and exited 0. Here the signal lands in
    # the IPOPT solve after `solves` finished ones (the polish makes 11: 6 starts, re-solves).
    argv = ["plan", "cluttered", "--solver", "vpso+ipopt", "--seed", "1", "--set", "prune=false"]
    argv += ["--set", "ipopt_options={print_level=5}", "--json", str(tmp_path / "p.json")]
    proc = _swarmpath(*argv, unbuffered=True)
    out = Output(proc)
    assert out.wait_for(_in_ipopt_after(solves)), out.text[-500:]
    rc, err, _ = _interrupt(proc)
    assert rc == 130, err
    assert err == "swarmpath plan: interrupted\n"
    assert out.text.count(b"EXIT:") <= solves + 1  # no further start, retry or re-solve
    assert b"vpso+ipopt on cluttered" not in out.text
    assert not list(tmp_path.iterdir())  # no JSON, and no part of one


@needs_stdbuf
def test_ctrl_c_during_ipopt_in_a_serial_study(tmp_path):
    study = tmp_path / "paths.toml"
    study.write_text(PATH_STUDY)
    whole = tmp_path / "whole.db"
    run_study(load_study(study), whole, workers=1, progress=False)
    first = read_runs(whole).set_index("run")
    solves = int(first.loc[0, "extra"]["polish_rounds"])  # IPOPT solves of run 0

    db = tmp_path / "interrupted.db"
    proc = _swarmpath("study", str(study), "--db", str(db), "--workers", "1", "--quiet",
                      unbuffered=True)  # fmt: skip
    out = Output(proc)
    assert out.wait_for(_in_ipopt_after(solves)), out.text[-500:]  # run 1 is in IPOPT
    rc, err, _ = _interrupt(proc)
    assert rc == 130 and len(err.splitlines()) == 1 and "interrupted" in err, err
    assert _assert_only_correct_runs(db, whole) == 1  # run 0 kept, run 1 not stored
    again = run_study(load_study(study), db, workers=1, progress=False)
    assert again.skipped == 1 and again.ran == 1
    assert _assert_only_correct_runs(db, whole) == 2


def _stored(db: Path) -> int:
    try:  # closed at once: an open reader would keep the writer from leaving WAL mode
        with closing(sqlite3.connect(db, timeout=1)) as con:
            return con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    except sqlite3.Error:
        return 0


def test_ctrl_c_in_a_parallel_study(tmp_path):
    study = tmp_path / "functions.toml"
    study.write_text(FUNCTION_STUDY)
    db = tmp_path / "interrupted.db"
    argv = ["study", str(study), "--db", str(db), "--workers", "2", "--batch", "1", "--quiet"]
    proc = _swarmpath(*argv, start_new_session=True)
    deadline = time.monotonic() + 60
    while _stored(db) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, "the study should still be running"
    rc, err, _ = _interrupt(proc, group=True)
    assert rc == 130, err
    assert len(err.splitlines()) == 1 and "interrupted" in err and "Traceback" not in err, err
    whole = tmp_path / "whole.db"
    run_study(load_study(study), whole, workers=1, progress=False)
    kept = _assert_only_correct_runs(db, whole)
    assert 2 <= kept < 16
    again = run_study(load_study(study), db, workers=2, progress=False)
    assert again.skipped == kept and again.ran == 16 - kept
    assert _assert_only_correct_runs(db, whole) == 16


# ----------------------------------------------------------------------------- determinism
DET_FUNCTIONS = """
name = "det-functions"
seed = 7
runs = 3
[[problems]]
function = "rastrigin"
dim = 4
[[solvers]]
name = "pso"
particles = 8
iterations = 30
[[solvers]]
name = "vpso"
particles = 8
iterations = 30
"""

DET_PATHS = """
name = "det-paths"
seed = 7
runs = 3
[[problems]]
scenario = "single-disk"
[[solvers]]
name = "pso"
particles = 8
iterations = 15
[[solvers]]
name = "vpso"
particles = 8
iterations = 15
"""


def _stored_results(db: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    runs = _comparable(read_runs(db))
    hist = read_history(db).sort_values(["problem", "solver", "run", "point"])
    return runs, hist.reset_index(drop=True)


def _executors_agree(tmp_path: Path, text: str) -> None:
    distributed = pytest.importorskip("distributed")
    study = tmp_path / "det.toml"
    study.write_text(text)
    cfg = load_study(study)
    dbs = {
        "serial": dict(workers=1),
        "procs-batch-1": dict(workers=2, batch=1),
        "procs-default": dict(workers=2),
    }
    for name, kwargs in dbs.items():
        run_study(cfg, tmp_path / f"{name}.db", progress=False, **kwargs)
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        host="127.0.0.1",
        dashboard_address=None,
        processes=True,
    ) as cluster:
        run_study(cfg, tmp_path / "dask.db", scheduler=cluster.scheduler_address, progress=False)
    runs, hist = _stored_results(tmp_path / "serial.db")
    assert len(runs) == 2 * 3 and len(hist)
    for name in [*list(dbs)[1:], "dask"]:
        other_runs, other_hist = _stored_results(tmp_path / f"{name}.db")
        pd.testing.assert_frame_equal(runs, other_runs, check_exact=True, obj=name)
        pd.testing.assert_frame_equal(hist, other_hist, check_exact=True, obj=name)


def test_function_study_is_the_same_on_every_executor(tmp_path):
    _executors_agree(tmp_path, DET_FUNCTIONS)


def test_path_study_is_the_same_on_every_executor(tmp_path):
    _executors_agree(tmp_path, DET_PATHS)


def _mapped(pid: int, library: str) -> bool:
    """Whether ``library`` (part of a file name) is in the memory map of process ``pid``."""
    try:
        return library in Path(f"/proc/{pid}/maps").read_text()
    except OSError:  # the process has ended
        return False


#: Where start-up imports an extension module: a SIGINT sent when it appears lands in
#: that package's import (numpy turned it into an ImportError: a traceback, exit 1).
IMPORTS = {
    "numpy": "_multiarray_umath",
    "pandas": "hashtable.cpython",
    "scipy": "_arpacklib",
    "casadi": "_casadi.so",
}


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc")
@pytest.mark.parametrize("package", list(IMPORTS))
@pytest.mark.parametrize("entry", ["module", "script"])
def test_ctrl_c_inside_the_imports_of_start_up_is_one_line(tmp_path, package, entry):
    # Issue 29 group 6: SIGINT 1 s or 4 s after start (inside the imports) printed a
    # traceback and exited 1.
    script = Path(sys.executable).with_name("swarmpath")
    if entry == "script" and not script.exists():
        pytest.skip("swarmpath is not installed beside this Python")
    argv = ["plan", "cluttered", "--solver", "vpso+ipopt", "--seed", "1"]
    argv += ["--json", str(tmp_path / "p.json")]
    if entry == "module":
        proc = _swarmpath(*argv)
    else:
        proc = subprocess.Popen([script, *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not _mapped(proc.pid, IMPORTS[package]) and proc.poll() is None:
        assert time.monotonic() < deadline, f"{package} was never imported"
        time.sleep(0.001)
    assert proc.poll() is None, proc.stderr.read()
    rc, err, _ = _interrupt(proc)
    proc.stdout.close()
    assert rc == 130, (rc, err)
    assert err == "swarmpath: interrupted\n" or err == "swarmpath plan: interrupted\n", err
    assert not list(tmp_path.iterdir())


# ----------------------------------------------------------------------------- the guard
def _swallowed() -> None:
    """What CasADi does with a KeyboardInterrupt raised in its C++ code: catch it."""
    try:
        signal.raise_signal(signal.SIGINT)
    except KeyboardInterrupt:
        pass


def _converted() -> None:
    """What CasADi's wrapper may do instead: return with the exception set, which Python
    reports as a SystemError."""
    try:
        signal.raise_signal(signal.SIGINT)
    except KeyboardInterrupt:
        message = "<built-in function nlpsol> returned a result with an exception set"
        raise SystemError(message) from None


@pytest.mark.parametrize("casadi", [_swallowed, _converted])
def test_the_ipopt_guard_gives_back_an_interrupt_casadi_took(casadi):
    from planners.paths._ipopt_guard import interruptible

    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    after = []
    with pytest.raises(KeyboardInterrupt):
        with interruptible():
            with interruptible():  # nested, as a polish's solves are in the polish
                casadi()
                after.append("the rest of the block runs: CasADi's call returned")
    assert len(after) == (casadi is _swallowed)  # the interrupt comes when the block ends
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_the_ipopt_guard_keeps_other_errors():
    from planners.paths._ipopt_guard import interruptible

    with pytest.raises(SystemError, match="not an interrupt"):
        with interruptible():
            raise SystemError("not an interrupt")


# ----------------------------------------------------------------------------- the command
#: Solvers that do with Ctrl-C what libraries do: swallow it, or make another error of it.
TAKERS = """
import signal, time
from dataclasses import dataclass

@dataclass(frozen=True)
class Swallow:
    name = "swallow"

    def solve(self, problem, *, rng=None):
        # A library loop that catches every KeyboardInterrupt. The test signals when it
        # reads "solving": the signal may land as print returns, so print is inside too.
        while True:
            try:
                print("solving", flush=True)
                while True:
                    time.sleep(0.01)
            except KeyboardInterrupt:
                pass

@dataclass(frozen=True)
class Convert:
    name = "convert"

    def solve(self, problem, *, rng=None):
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            raise RuntimeError("returned a result with an exception set") from None
"""


def test_an_interrupt_a_library_made_another_error_is_an_interrupt(tmp_path, capsys):
    from analysis.cli import main

    (tmp_path / "takers.py").write_text(TAKERS)
    argv = ["--solver-path", str(tmp_path), "optimize", "--function", "sphere", "--dim", "2"]
    status = main([*argv, "--solver", "takers:Convert", "--seed", "1"])
    assert status == 130
    assert capsys.readouterr().err == "swarmpath optimize: interrupted\n"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # given back


def test_an_interrupt_a_library_swallows_still_ends_the_command(tmp_path):
    (tmp_path / "takers.py").write_text(TAKERS)
    argv = ["--solver-path", str(tmp_path), "optimize", "--function", "sphere", "--dim", "2"]
    proc = _swarmpath(*argv, "--solver", "takers:Swallow", "--seed", "1")
    out = Output(proc)
    assert out.wait_for(lambda text: b"solving" in text), out.text[-500:]
    rc, err, _ = _interrupt(proc)  # ended by the deadline after the first SIGINT
    assert rc == 130, err
    assert err == "swarmpath: interrupted\n"
