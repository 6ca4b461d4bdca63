"""Ctrl-C always stops, no process outlives its command, and ``python -m analysis.cli``
imports nothing from the current directory (groups 5 to 8), with real signals to real
``swarmpath`` processes.

No case asserts how fast: a generous timeout catches a hang; the latencies measured are
printed (``pytest -s``) for the record.
"""

from __future__ import annotations

import re
import signal
import time
from pathlib import Path

import pytest

from tests._procs import (
    ROOT,
    STDBUF,
    Output,
    cleanup,
    descendants,
    start,
    stored_runs,
    wait_gone,
)

#: A command that runs for a while in the swarm (and imports numpy, scipy, pandas, cma).
LONG_OPTIMIZE = ["optimize", "--function", "sphere", "--dim", "2", "--solver", "cmaes"]
LONG_OPTIMIZE += ["--seed", "1", "--max-nfev", "40"]
SWARM = ["optimize", "--function", "rastrigin", "--dim", "30", "--solver", "pso", "--seed", "1"]
SWARM += ["--iterations", "200000"]

#: Seconds within which an interrupted or killed command must be gone (a hang bound).
GONE_S = 30.0


def _stop(proc, sig, wait: float = GONE_S) -> tuple[int | None, str, float]:
    t0 = time.monotonic()
    proc.send_signal(sig)
    try:
        proc.wait(timeout=wait)
    except Exception:
        cleanup(proc)
        return None, "", time.monotonic() - t0
    return proc.returncode, proc.stderr.read().decode(), time.monotonic() - t0


#: Where a SIGINT may land before ``console()`` arms its handler: the module-level imports
#: of the entry modules (docs/security.md, "What these checks do not cover").
_ENTRY = ("analysis/__init__.py", "analysis/cli/__init__.py", "analysis/cli/_entry.py")


def _before_our_code(status, err: str) -> bool:
    """The signal came while the interpreter itself started (its ``site`` import, ``runpy``
    locating the module) or while the entry modules were imported, before ``console()``
    handles SIGINT: death by SIGINT, or a traceback whose frames of this repository are
    only those module-level imports. Anything later must give 130 and one line."""
    if status == -signal.SIGINT and not err:
        return True
    frames = re.findall(r'File "([^"]+)", line \d+, in (\S+)', err)
    ours = [ROOT / package for package in ("analysis", "planners", "scenarios")]
    entry = {(ROOT / e).resolve() for e in _ENTRY}
    mine = [
        (Path(f).resolve(), where)
        for f, where in frames
        if f[0] != "<" and any(Path(f).resolve().is_relative_to(p) for p in ours)
    ]
    return (
        status in (1, -signal.SIGINT)
        and "Traceback" in err
        and all(f in entry and where == "<module>" for f, where in mine)
    )


def _interrupted(status, err: str, seconds: float) -> None:
    """Exit 130 with one line (unless the signal came before any code of ours ran)."""
    print(f"SIGINT -> exit {status} in {seconds:.2f} s")
    if _before_our_code(status, err):
        return
    assert status == 130, err
    lines = err.strip().splitlines()
    assert "Traceback" not in err and len(lines) == 1, err


# ----------------------------------------------------------------------------- stray modules
STRAYS = {
    "cma": LONG_OPTIMIZE,
    "numpy": LONG_OPTIMIZE,
    "scipy": LONG_OPTIMIZE,
    "pandas": LONG_OPTIMIZE,
    "matplotlib": LONG_OPTIMIZE,
    "casadi": ["plan", "paper", "--solver", "pso+ipopt", "--seed", "1", "--iterations", "3"],
}


@pytest.mark.parametrize("name", STRAYS, ids=str)
def test_stray_module(name, tmp_path):
    """A ``NAME.py`` beside the user's data is never imported: the command runs as it
    would elsewhere and the stray module's mark is not left."""
    mark = tmp_path / "imported"
    (tmp_path / f"{name}.py").write_text(
        f"open({str(mark)!r}, 'w').write('x')\nraise SystemExit(97)\n"
    )
    proc = start(STRAYS[name], tmp_path)
    try:
        out, err = proc.communicate(timeout=120)
    finally:
        cleanup(proc)
    assert proc.returncode == 0, err.decode()
    assert not mark.exists()


# ----------------------------------------------------------------------------- Ctrl-C
@pytest.mark.parametrize("delay", [0.0, 0.05, 0.2, 0.5, 1.0, 2.0], ids=lambda d: f"{d}s")
@pytest.mark.parametrize("module", [True, False], ids=["python-m", "script"])
def test_ctrl_c_start_up(delay, module, tmp_path):
    """SIGINT at any moment of start-up (the imports) or of the swarm: 130, one line."""
    proc = start(SWARM, tmp_path, module=module)
    time.sleep(delay)
    _interrupted(*_stop(proc, signal.SIGINT))


@pytest.mark.skipif(STDBUF is None, reason="needs stdbuf to see IPOPT's output")
@pytest.mark.parametrize("solves", [1, 2, 3, 5])
def test_ctrl_c_polish(solves, tmp_path):
    """SIGINT in a ``vpso+ipopt`` plan the moment its IPOPT solve number ``solves`` ends
    (the polish is then in Python: checking the path, choosing the next start or a
    re-solve): 130, one line, no further solve, no JSON written."""
    out = tmp_path / "plan.json"
    argv = ["plan", "cluttered", "--solver", "vpso+ipopt", "--seed", "1", "--set", "prune=false"]
    argv += ["--set", "ipopt_options={print_level=5}", "--json", str(out)]
    proc = start(argv, tmp_path, unbuffered=True)
    try:
        output = Output(proc)
        assert output.wait_for(lambda text: text.count(b"EXIT:") >= solves), output.text[-300:]
        _interrupted(*_stop(proc, signal.SIGINT))
    finally:
        cleanup(proc)
    assert output.text.count(b"EXIT:") <= solves + 1 and not out.exists()


# ----------------------------------------------------------------------------- kills
STUDY = """
name = "killed"
seed = 11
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
iterations = 1500
"""


def _start_study(tmp_path, workers: int):
    study = tmp_path / "s.toml"
    study.write_text(STUDY)
    db = tmp_path / "s.db"
    argv = ["study", str(study), "--db", str(db), "--workers", str(workers), "--quiet"]
    return start(argv, tmp_path), study, db


def _wait_for(proc, ready, timeout: float = 120.0) -> bool:
    t0 = time.monotonic()
    while not ready():
        if proc.poll() is not None or time.monotonic() - t0 > timeout:
            return False
        time.sleep(0.02)
    return True


@pytest.mark.parametrize("stored", [0, 3, 9], ids=lambda k: f"after-{k}-runs")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT], ids=str)
def test_no_process_outlives_its_command(stored, sig, tmp_path):
    """A two-worker study signalled while its workers run: every process it started is
    gone soon after (the workers die with the driver, SIGKILL included)."""
    proc, _, db = _start_study(tmp_path, workers=2)
    kids: set[int] = set()
    try:
        assert _wait_for(proc, lambda: len(descendants(proc.pid)) >= 2), "no workers started"
        assert _wait_for(proc, lambda: stored_runs(db) >= stored), "the study ended early"
        kids = descendants(proc.pid)
        proc.send_signal(sig)
        proc.wait(timeout=GONE_S)
        left, seconds = wait_gone(kids, GONE_S)
        print(f"{sig.name} after {stored} runs: {len(kids)} processes gone in {seconds:.2f} s")
        assert not left, f"{len(left)} of {len(kids)} processes outlived the command"
    finally:
        cleanup(proc, kids)
