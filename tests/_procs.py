"""Processes for the tests that signal real commands: start ``swarmpath`` as a user would,
read what it prints as it prints it, find its descendants in ``/proc`` and tell when they
are gone (Linux)."""

from __future__ import annotations

import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from contextlib import closing
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


#: ``stdbuf``, to see what IPOPT prints (C++ output) the moment it prints it.
STDBUF = shutil.which("stdbuf")


def start(
    argv: list[str],
    cwd: Path,
    *,
    module: bool = True,
    unbuffered: bool = False,
    session: bool = True,
) -> subprocess.Popen:
    """``python -m analysis.cli ARGV`` (or the installed ``swarmpath`` script) in ``cwd``,
    its output piped; with ``unbuffered`` under ``stdbuf -o0``; with ``session`` in a
    session of its own (so that a test can signal or clean up its whole group)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    if unbuffered:
        env["PYTHONUNBUFFERED"] = "1"
    script = Path(sys.executable).with_name("swarmpath")
    cmd = [sys.executable, "-m", "analysis.cli", *argv] if module else [str(script), *argv]
    if unbuffered:
        cmd = [STDBUF, "-o0", *cmd]
    return subprocess.Popen(
        cmd,
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=session,
    )


def stored_runs(db: Path) -> int:
    """How many runs a store being written holds (0 before it exists)."""
    try:
        with closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1)) as con:
            return con.execute("SELECT count(*) FROM runs").fetchone()[0]
    except sqlite3.Error:
        return 0


def _parents() -> dict[int, int]:
    out = {}
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            stat = Path(entry.path, "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if fields[0] != "Z":
            out[int(entry.name)] = int(fields[1])
    return out


def descendants(pid: int) -> set[int]:
    """The live (not zombie) descendants of ``pid``."""
    parents = _parents()
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - found
        found |= frontier
    return found


def alive(pids: set[int]) -> set[int]:
    """Those of ``pids`` that still run (zombies are dead)."""
    live = _parents()
    return {p for p in pids if p in live}


def wait_gone(pids: set[int], timeout: float) -> tuple[set[int], float]:
    """Poll until ``pids`` are gone or ``timeout`` passes: the survivors and the seconds."""
    t0 = time.monotonic()
    left = alive(pids)
    while left and time.monotonic() - t0 < timeout:
        time.sleep(0.05)
        left = alive(left)
    return left, time.monotonic() - t0


def cleanup(proc: subprocess.Popen, pids: set[int] = frozenset()) -> None:
    """Kill what a test left: the process's session and any recorded pid."""
    for p in {proc.pid, *pids}:
        try:
            os.kill(p, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.wait()


class Output:
    """A process's stdout, read in a thread; :meth:`wait_for` a condition on what came."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.text = b""
        self._changed = threading.Condition()
        self._thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._thread.start()

    def _read(self, proc: subprocess.Popen) -> None:
        while chunk := proc.stdout.read1(65536):
            with self._changed:
                self.text += chunk
                self._changed.notify_all()
        with self._changed:
            self._changed.notify_all()

    def wait_for(self, ready: Callable[[bytes], bool], timeout: float = 120.0) -> bool:
        deadline = time.monotonic() + timeout
        with self._changed:
            while not ready(self.text):
                left = deadline - time.monotonic()
                if left <= 0 or not self._thread.is_alive():
                    return ready(self.text)
                self._changed.wait(left)
        return True
