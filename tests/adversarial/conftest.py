"""The standing adversarial suite: hostile stores, files, signals, kills and solvers.

Every case is replayable: the inputs are built from fixed text and seeded generators, so
``pytest tests/adversarial`` runs the same cases each time and ends with one count line per
group of the failures it guards against (see ``tests/adversarial/README.md``).
"""

from __future__ import annotations

import hashlib
import shutil
import sqlite3
import threading
from collections import Counter
from collections.abc import Callable
from contextlib import closing
from pathlib import Path
from typing import Any

import pytest

from analysis.cli import main

#: A study small enough to run in a tenth of a second: two runs, appended to three.
STUDY = """
name = "hostile"
seed = 7
runs = {runs}
[[problems]]
function = "sphere"
dim = 2
[[solvers]]
name = "pso"
particles = 4
iterations = 5
"""

#: Seconds a case may take before it counts as a hang (a bound on hangs, not a timing).
HANG_S = 90.0


@pytest.fixture(scope="session")
def base_store(tmp_path_factory) -> Path:
    """A store of the two-run study, written by ``swarmpath study``."""
    folder = tmp_path_factory.mktemp("base")
    study = folder / "s.toml"
    study.write_text(STUDY.format(runs=2))
    assert (
        _cli(["study", str(study), "--db", str(folder / "s.db"), "--workers", "1", "--quiet"]) == 0
    )
    return folder / "s.db"


@pytest.fixture
def crafted(base_store, tmp_path) -> Callable[[str], Path]:
    """A copy of the base store with ``sql`` run on it (as a hostile sharer would)."""

    def make(sql: str) -> Path:
        db = tmp_path / "crafted.db"
        shutil.copy(base_store, db)
        with closing(sqlite3.connect(db)) as con:
            con.executescript(sql)
        return db

    return make


@pytest.fixture
def append_study(tmp_path) -> Path:
    """The study file with one run more than the base store holds."""
    path = tmp_path / "append.toml"
    path.write_text(STUDY.format(runs=3))
    return path


def _cli(argv: list[str]) -> int:
    """``swarmpath ARGV`` in this process; its exit status (argparse's too)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def _bounded(call: Callable[[], Any], timeout: float = HANG_S) -> Any:
    """``call()`` in a thread; a call still running after ``timeout`` seconds fails the
    test as a hang (the thread is a daemon, so a hung case cannot hold up the suite)."""
    out: dict[str, Any] = {}

    def target() -> None:
        try:
            out["value"] = call()
        except BaseException as exc:  # re-raised in the test's thread
            out["error"] = exc

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(timeout)
    if thread.is_alive():
        pytest.fail(f"still running after {timeout:.0f} s: a hang")
    if "error" in out:
        raise out["error"]
    return out["value"]


def _digest(path: Path) -> str:
    """SHA-256 of a file's bytes: a refused write leaves a store byte for byte as it was."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def cli() -> Callable[[list[str]], int]:
    """``swarmpath ARGV`` in this process, returning its exit status."""
    return _cli


@pytest.fixture
def bounded() -> Callable[..., Any]:
    """Run a call in a thread; fail as a hang if it outlives :data:`HANG_S`."""
    return _bounded


@pytest.fixture
def digest() -> Callable[[Path], str]:
    """A file's SHA-256."""
    return _digest


@pytest.fixture
def refused(capsys) -> Callable[[int], str]:
    """Check a command was refused (status 2, one line on stderr, no traceback); the line."""

    def check(status: int) -> str:
        err = capsys.readouterr().err
        lines = err.strip().splitlines()
        assert status == 2, err
        assert len(lines) == 1 and "Traceback" not in err, err
        return lines[0]

    return check


# ----------------------------------------------------------------------------- counts
_COUNTS: Counter = Counter()


def _group(nodeid: str) -> str | None:
    if "tests/adversarial/" not in nodeid.replace("\\", "/"):
        return None
    name = nodeid.rsplit("::", 1)[-1].split("[", 1)[0]
    return name.removeprefix("test_")


def pytest_runtest_logreport(report) -> None:
    group = _group(report.nodeid)
    if group is None:
        return
    if report.when == "call" or (report.when == "setup" and report.outcome != "passed"):
        _COUNTS[group, report.outcome] += 1


def pytest_terminal_summary(terminalreporter) -> None:
    groups = sorted({g for g, _ in _COUNTS})
    if not groups:
        return
    write = terminalreporter.write_line
    write("adversarial cases (group: passed / failed / skipped):")
    total = Counter()
    for g in groups:
        p, f, s = (_COUNTS[g, o] for o in ("passed", "failed", "skipped"))
        total.update(passed=p, failed=f, skipped=s)
        write(f"  {g}: {p} / {f} / {s}")
    write(f"  all: {total['passed']} / {total['failed']} / {total['skipped']}")
