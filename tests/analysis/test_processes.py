"""Acceptance tests: no process of ours outlives its command, and ``python -m analysis.cli``
finds modules as the installed ``swarmpath`` does.

The processes of a command are found in ``/proc`` (its descendants, each by pid and start
time, so a reused pid is not mistaken for one of them). A worker that holds the
interpreter in C code is a solver whose ``solve`` runs a regular expression with
exponential backtracking (``re`` keeps the GIL): a thread in that worker never runs.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")

#: A solver that tells it started (a file named by its pid), then never returns while
#: holding the GIL: a thread in its worker never runs.
STUCK_SOLVER = """
import os, re
from dataclasses import dataclass
from pathlib import Path

@dataclass(frozen=True)
class Stuck:
    name = "stuck"

    def solve(self, problem, *, rng=None):
        Path(os.environ["STUCK_DIR"], str(os.getpid())).write_text("busy")
        re.match(r"(a+)+$", "a" * 64 + "b")  # 2**64 steps, in C
        raise AssertionError("unreachable")
"""

STUCK_STUDY = """
name = "stuck"
seed = 1
runs = 4
solver_path = ["."]
[[problems]]
function = "sphere"
dim = 2
[[solvers]]
name = "stuckmod:Stuck"
"""


def _stat(pid: int) -> list[str] | None:
    """``/proc/PID/stat`` after the command name, or None if there is no such process."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2 :].split()


def _descendants(pid: int) -> set[tuple[int, str]]:
    """Every process below ``pid``, as (pid, start time)."""
    parents: dict[int, list[tuple[int, str]]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (fields := _stat(int(entry))) is not None:
            parents.setdefault(int(fields[1]), []).append((int(entry), fields[19]))
    found, todo = set(), [pid]
    while todo:
        for child in parents.get(todo.pop(), []):
            found.add(child)
            todo.append(child[0])
    return found


def _alive(procs: set[tuple[int, str]]) -> set[tuple[int, str]]:
    """Those of ``procs`` that still run (the same start time, not a zombie)."""
    out = set()
    for pid, start in procs:
        fields = _stat(pid)
        if fields is not None and fields[19] == start and fields[0] != "Z":
            out.add((pid, start))
    return out


def _wait_gone(procs: set[tuple[int, str]], timeout: float) -> tuple[set, float]:
    """Poll until none of ``procs`` runs or ``timeout`` passes: those left, seconds taken."""
    t0 = time.monotonic()
    while (left := _alive(procs)) and time.monotonic() - t0 < timeout:
        time.sleep(0.02)
    return left, time.monotonic() - t0


def _kill_all(procs: set[tuple[int, str]]) -> None:
    for pid, _ in _alive(procs):
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


def _stuck_study(tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    """A 2-worker study whose two workers are stuck in C code, once they are."""
    (tmp_path / "stuckmod.py").write_text(STUCK_SOLVER)
    (tmp_path / "stuck.toml").write_text(STUCK_STUDY)
    busy = tmp_path / "busy"
    busy.mkdir()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "STUCK_DIR": str(busy)}
    argv = ["study", "stuck.toml", "--db", "s.db", "--workers", "2", "--batch", "1", "--quiet"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "analysis.cli", *argv],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,  # its own process group, as a terminal's job
    )
    deadline = time.monotonic() + 60
    while len(list(busy.iterdir())) < 2 and proc.poll() is None:
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError("the workers never started their tasks")
        time.sleep(0.02)
    return proc, busy


@needs_proc
@pytest.mark.parametrize("how", ["SIGKILL", "Ctrl-C"])
def test_no_process_outlives_a_two_worker_study(tmp_path, how):
    # Issue 29 group 7: workers busy in C code (an IPOPT solve) outlived a SIGKILLed
    # `report --quick` by 16 minutes; their parent-watching thread never ran.
    proc, busy = _stuck_study(tmp_path)
    procs: set[tuple[int, str]] = set()
    try:
        procs = _descendants(proc.pid)
        workers = {int(p.name) for p in busy.iterdir()}
        assert workers <= {pid for pid, _ in procs}
        assert len(procs) >= 2  # the two workers (and multiprocessing's resource tracker)
        if how == "SIGKILL":
            proc.kill()
        else:  # Ctrl-C at a terminal: the whole process group gets SIGINT
            os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=30) == (-signal.SIGKILL if how == "SIGKILL" else 130)
        # A generous limit that only catches processes left for good; the measured time
        # (a few hundredths of a second) is in docs/security.md.
        left, _ = _wait_gone(procs, timeout=30)
        assert not left, f"processes alive after the driver ended: {sorted(left)}"
        if how == "Ctrl-C":
            assert len(proc.stderr.read().decode().splitlines()) == 1
    finally:
        proc.kill()
        _kill_all(procs)


def test_python_m_does_not_import_a_stray_module(tmp_path):
    # Issue 29 group 8: `python -m` puts the current directory first on the module search
    # path; a stray cma.py there was imported (and failed) where swarmpath did not.
    marker = tmp_path / "imported"
    for name in ("cma", "typing"):
        (tmp_path / f"{name}.py").write_text(
            f"import pathlib\npathlib.Path({str(marker)!r}).write_text({name!r})\n"
            f"raise SystemExit('stray {name}.py imported')\n"
        )
    argv = ["optimize", "--function", "sphere", "--dim", "2", "--solver", "cmaes"]
    argv += ["--seed", "1", "--iterations", "3"]
    out = subprocess.run(
        [sys.executable, "-m", "analysis.cli", *argv],
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert not marker.exists(), marker.read_text()
    assert "cmaes on sphere-2d" in out.stdout


@pytest.mark.parametrize("where", ["source tree", "elsewhere"])
def test_python_m_drops_the_current_directory_unless_it_holds_the_package(tmp_path, where):
    # Run from the repository root (a source tree, perhaps not installed), the current
    # directory stays first: the sibling packages (planners, scenarios) are found there.
    cwd = ROOT if where == "source tree" else tmp_path
    code = "import sys; sys.argv[0] = '-m'; import analysis.cli; print(repr(sys.path[0]))"
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=cwd,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    first = eval(out.stdout)  # a repr of a str
    if where == "source tree":
        assert first == ""  # python -c puts "" (the current directory) first
    else:
        assert first == str(ROOT)  # the PYTHONPATH entry is first now


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_worker_asks_to_die_with_its_parent_before_it_imports_swarmpath():
    # A worker killed with its driver while it still imports (most of a second) must not
    # finish its imports first: the request is its first act.
    from analysis.harness._workers import pool_initializer

    initializer, (source, names) = pool_initializer()
    check = (
        "import ctypes, os, signal, sys\n"
        f"names = {names!r}\n"
        "names['parent'] = os.getppid()\n"
        f"exec({source!r}, names)\n"
        "got = ctypes.c_int()\n"
        "ctypes.CDLL(None).prctl(2, ctypes.byref(got), 0, 0, 0)  # PR_GET_PDEATHSIG\n"
        "print(got.value == signal.SIGKILL, signal.getsignal(signal.SIGINT) is signal.SIG_IGN,"
        " sorted(m for m in sys.modules if m.split('.')[0] in ('analysis', 'numpy')))\n"
    )
    assert initializer is exec
    out = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split(" ", 2) == ["True", "True", "[]\n"]
